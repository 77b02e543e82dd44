//! Statistics of an AE catalogue: the paper's Figs. 9, 16 and 17, event timing against the
//! stress history, and the Gutenberg–Richter b-value.

use super::catalogue::{AeCatalogue, AeEvent};
use super::config::AeError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Bin width of the magnitude histogram of the paper's Fig. 16.
pub const FIG16_BIN_WIDTH: f64 = 0.25;
/// Default magnitude resolution for the b-value (a usual catalogue resolution).
pub const DEFAULT_B_BIN_WIDTH: f64 = 0.1;

fn invalid(field: &'static str, reason: impl Into<String>) -> AeError {
    AeError::InvalidInput {
        field,
        reason: reason.into(),
    }
}

/// One bin `[lower, upper)` of a histogram.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistogramBin {
    pub lower: f64,
    pub upper: f64,
    pub count: usize,
}

/// Histogram of magnitudes in bins `[k w, (k+1) w)` (edges on multiples of `width`, as the
/// paper's Fig. 16 with `w = 0.25`: −5.25 to −5.0, ...), contiguous from the lowest to the highest
/// occupied bin. Non-finite magnitudes are ignored.
pub fn magnitude_histogram(mags: &[f64], width: f64) -> Result<Vec<HistogramBin>, AeError> {
    if !(width > 0.0 && width.is_finite()) {
        return Err(invalid(
            "width",
            format!("bin width = {width}, must be > 0"),
        ));
    }
    let keys: Vec<i64> = mags
        .iter()
        .filter(|m| m.is_finite())
        .map(|m| (m / width).floor() as i64)
        .collect();
    let (Some(&lo), Some(&hi)) = (keys.iter().min(), keys.iter().max()) else {
        return Ok(Vec::new());
    };
    let mut bins: Vec<HistogramBin> = (lo..=hi)
        .map(|k| HistogramBin {
            lower: k as f64 * width,
            upper: (k + 1) as f64 * width,
            count: 0,
        })
        .collect();
    for k in keys {
        bins[(k - lo) as usize].count += 1;
    }
    Ok(bins)
}

/// Number of events with a given number of cracks (paper Fig. 17).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CracksPerEvent {
    pub n_cracks: usize,
    pub n_events: usize,
}

/// Events per number of cracks, for every count from 1 to the largest (zeros included).
pub fn cracks_per_event(events: &[AeEvent]) -> Vec<CracksPerEvent> {
    let max = events.iter().map(|e| e.n_cracks()).max().unwrap_or(0);
    let mut out: Vec<CracksPerEvent> = (1..=max)
        .map(|n| CracksPerEvent {
            n_cracks: n,
            n_events: 0,
        })
        .collect();
    for e in events {
        if e.n_cracks() > 0 {
            out[e.n_cracks() - 1].n_events += 1;
        }
    }
    out
}

/// Cumulative fraction of events against the axial strain at their start (paper Fig. 9):
/// `(strain_i, (i+1)/N)` for the events in order of start time.
pub fn cumulative_fraction_vs_strain(events: &[AeEvent]) -> Vec<(f64, f64)> {
    let mut ev: Vec<&AeEvent> = events.iter().collect();
    ev.sort_by(|a, b| a.start_time.total_cmp(&b.start_time));
    let n = ev.len() as f64;
    ev.iter()
        .enumerate()
        .map(|(i, e)| (e.axial_strain_start, (i + 1) as f64 / n))
        .collect()
}

/// When the events happened relative to the stress history (paper Figs. 9, 12–15).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimingFractions {
    /// Time of the peak as passed by the caller \[s\].
    pub peak_time: f64,
    /// Peak stress: the largest stress of the history up to `peak_time` \[Pa\].
    pub peak_stress: f64,
    /// First time the stress reached half the peak (linear interpolation between samples) \[s\].
    pub half_peak_time: f64,
    /// Fraction of all events that started before `half_peak_time`.
    pub before_half_peak: f64,
    /// Fraction of all events that started at or before the peak.
    pub by_peak: f64,
    /// Fraction of all events that started after the peak (`1 − by_peak`).
    pub after_peak: f64,
    pub n_events: usize,
}

/// Fractions of events before 50 % of the peak stress, by the peak, and after it.
///
/// `stress_history`: `(time \[s\], stress \[Pa\])` samples in time order (e.g. the deviatoric stress);
/// `peak_time`: the time of the peak (the caller decides what "peak" is).
pub fn timing_fractions(
    events: &[AeEvent],
    stress_history: &[(f64, f64)],
    peak_time: f64,
) -> Result<TimingFractions, AeError> {
    if events.is_empty() {
        return Err(invalid("events", "no events"));
    }
    let pre: Vec<(f64, f64)> = stress_history
        .iter()
        .copied()
        .filter(|(t, _)| *t <= peak_time)
        .collect();
    let peak_stress = pre.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    if pre.is_empty() || peak_stress.is_nan() || peak_stress <= 0.0 {
        return Err(invalid(
            "stress_history",
            format!("no positive stress at or before peak_time = {peak_time} s"),
        ));
    }
    let half = 0.5 * peak_stress;
    let mut half_peak_time = pre[0].0;
    if pre[0].1 < half {
        for w in pre.windows(2) {
            let ((t0, s0), (t1, s1)) = (w[0], w[1]);
            if s1 >= half {
                half_peak_time = if s1 > s0 {
                    t0 + (half - s0) / (s1 - s0) * (t1 - t0)
                } else {
                    t1
                };
                break;
            }
        }
    }
    let n = events.len() as f64;
    let count =
        |f: &dyn Fn(f64) -> bool| events.iter().filter(|e| f(e.start_time)).count() as f64 / n;
    let by_peak = count(&|t| t <= peak_time);
    Ok(TimingFractions {
        peak_time,
        peak_stress,
        half_peak_time,
        before_half_peak: count(&|t| t < half_peak_time),
        by_peak,
        after_peak: 1.0 - by_peak,
        n_events: events.len(),
    })
}

/// A b-value estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BValue {
    /// Aki–Utsu maximum-likelihood b.
    pub b: f64,
    /// Standard error of Shi & Bolt (1982): `2.30 b² sqrt(Σ(Mi − M̄)² / (n(n−1)))`.
    pub sigma_shi_bolt: f64,
    /// Aki's (1965) standard error `b / sqrt(n)`.
    pub sigma_aki: f64,
    /// Completeness magnitude used.
    pub mc: f64,
    /// Magnitude bin width ΔM (0 = unbinned magnitudes).
    pub bin_width: f64,
    /// Number of events with M ≥ Mc.
    pub n: usize,
    /// Their mean magnitude (after rounding to ΔM).
    pub mean_magnitude: f64,
}

fn round_to(m: f64, dm: f64) -> f64 {
    if dm > 0.0 {
        (m / dm).round() * dm
    } else {
        m
    }
}

/// Completeness magnitude by maximum curvature (Wiemer & Wyss 2000): the magnitude (bin centre,
/// magnitudes rounded to multiples of `dm`) with the most events in the non-cumulative
/// frequency–magnitude distribution; ties go to the smaller magnitude. Woessner & Wiemer (2005)
/// note it underestimates Mc for gradually curved distributions and suggest adding ≈ 0.2; pass
/// that to [`b_value_max_curvature`] as `mc_correction` if wanted.
pub fn mc_max_curvature(mags: &[f64], dm: f64) -> Result<f64, AeError> {
    if !(dm > 0.0 && dm.is_finite()) {
        return Err(invalid("dm", format!("bin width = {dm}, must be > 0")));
    }
    let mut counts: BTreeMap<i64, usize> = BTreeMap::new();
    for m in mags.iter().filter(|m| m.is_finite()) {
        *counts.entry((m / dm).round() as i64).or_default() += 1;
    }
    let mut best: Option<(i64, usize)> = None;
    for (&k, &c) in &counts {
        if best.is_none_or(|(_, bc)| c > bc) {
            best = Some((k, c));
        }
    }
    best.map(|(k, _)| k as f64 * dm)
        .ok_or_else(|| invalid("mags", "no finite magnitudes"))
}

/// Aki–Utsu maximum-likelihood b-value with the bin correction (Aki 1965; Utsu 1966):
///
/// ```text
/// b = log10(e) / (M̄ − (Mc − ΔM/2)),     M̄ = mean of the magnitudes (rounded to ΔM) ≥ Mc
/// ```
///
/// with the Shi & Bolt (1982) standard error (the one to quote; it accounts for the spread of
/// the sample) and Aki's `b/√n` beside it. `dm = 0` treats magnitudes as continuous
/// (`b = log10 e / (M̄ − Mc)`). Needs at least 2 events above Mc.
pub fn b_value_aki_utsu(mags: &[f64], mc: f64, dm: f64) -> Result<BValue, AeError> {
    if !(dm >= 0.0 && dm.is_finite()) {
        return Err(invalid("dm", format!("bin width = {dm}, must be >= 0")));
    }
    if !mc.is_finite() {
        return Err(invalid("mc", format!("Mc = {mc}, must be finite")));
    }
    // Compare in units of the bin to avoid 1e-16 misses at the threshold.
    let above: Vec<f64> = mags
        .iter()
        .filter(|m| m.is_finite())
        .map(|&m| round_to(m, dm))
        .filter(|&m| {
            if dm > 0.0 {
                (m / dm).round() >= (mc / dm).round()
            } else {
                m >= mc
            }
        })
        .collect();
    let n = above.len();
    if n < 2 {
        return Err(invalid(
            "mags",
            format!("{n} magnitudes >= Mc = {mc}, need at least 2"),
        ));
    }
    let mean = above.iter().sum::<f64>() / n as f64;
    let excess = mean - (mc - dm / 2.0);
    if excess.is_nan() || excess <= 0.0 {
        return Err(invalid(
            "mags",
            format!("mean magnitude {mean} is not above Mc - dM/2"),
        ));
    }
    let b = std::f64::consts::LOG10_E / excess;
    let ss: f64 = above.iter().map(|m| (m - mean).powi(2)).sum();
    let sigma_shi_bolt = 2.30 * b * b * (ss / (n as f64 * (n as f64 - 1.0))).sqrt();
    Ok(BValue {
        b,
        sigma_shi_bolt,
        sigma_aki: b / (n as f64).sqrt(),
        mc,
        bin_width: dm,
        n,
        mean_magnitude: mean,
    })
}

/// b-value with Mc from maximum curvature (plus `mc_correction`, 0 for plain MAXC).
pub fn b_value_max_curvature(mags: &[f64], dm: f64, mc_correction: f64) -> Result<BValue, AeError> {
    let mc = round_to(mc_max_curvature(mags, dm)? + mc_correction, dm);
    b_value_aki_utsu(mags, mc, dm)
}

/// The AE part of a run's summary (serialisable, e.g. into `summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AeSummary {
    pub n_events: usize,
    pub n_cracks: usize,
    pub n_tensile: usize,
    pub n_shear: usize,
    /// Fraction of events made of one crack.
    pub single_crack_fraction: f64,
    pub max_cracks_per_event: usize,
    pub mw_min: Option<f64>,
    pub mw_max: Option<f64>,
    pub mw_mean: Option<f64>,
    /// Sum of the events' scalar moments \[N·m\].
    pub m0_total: f64,
    /// Mean ISO / DC / CLVD % of events whose cracks are all tensile, and all shear.
    pub mean_decomposition_tensile_events: Option<[f64; 3]>,
    pub mean_decomposition_shear_events: Option<[f64; 3]>,
    /// Fig. 16 histogram (0.25 bins) of the 3D (physical) Mw.
    pub magnitude_histogram: Vec<HistogramBin>,
    /// The magnitudes a unit-thickness 2D model would give the same events
    /// ([`super::moment::moment_magnitude_2d`]), for setting beside 2D-PFC studies.
    pub mw_2d_min: Option<f64>,
    pub mw_2d_max: Option<f64>,
    pub mw_2d_mean: Option<f64>,
    pub magnitude_histogram_2d: Vec<HistogramBin>,
    /// The same-event rule the events were grouped by.
    pub same_event_rule: super::config::SameEventRule,
    /// Source particles measured from later than their event's start, over all source particles.
    pub late_baseline_fraction: f64,
    /// Fig. 17.
    pub cracks_per_event: Vec<CracksPerEvent>,
    /// b-value (MAXC Mc, ΔM = 0.1), or why there is none.
    pub b_value: Option<BValue>,
    pub b_value_error: Option<String>,
    /// Timing against the stress history, if the caller supplied it.
    pub timing: Option<TimingFractions>,
    pub shear_wave_speed: f64,
    pub shear_wave_source: String,
    pub crack_speed: f64,
    pub crack_speed_fraction: f64,
    pub mw_constant: f64,
    pub ambiguous_cracks: u32,
}

fn mean_decomposition<'a>(events: impl Iterator<Item = &'a AeEvent>) -> Option<[f64; 3]> {
    let mut s = [0.0; 3];
    let mut n = 0usize;
    for e in events.filter(|e| e.m0 > 0.0) {
        s[0] += e.decomposition.iso_pct;
        s[1] += e.decomposition.dc_pct;
        s[2] += e.decomposition.clvd_pct;
        n += 1;
    }
    (n > 0).then(|| s.map(|v| v / n as f64))
}

/// Summarises a catalogue; `timing` from [`timing_fractions`] if the stress history is known.
pub fn summarise(cat: &AeCatalogue, timing: Option<TimingFractions>) -> AeSummary {
    let ev = &cat.events;
    let mags = cat.magnitudes();
    let n_tensile = ev.iter().map(|e| e.n_tensile as usize).sum();
    let n_shear = ev.iter().map(|e| e.n_shear as usize).sum();
    let (b_value, b_value_error) = match b_value_max_curvature(&mags, DEFAULT_B_BIN_WIDTH, 0.0) {
        Ok(b) => (Some(b), None),
        Err(e) => (None, Some(e.to_string())),
    };
    let fin = |f: fn(f64, f64) -> f64, init: f64| {
        (!mags.is_empty()).then(|| mags.iter().copied().fold(init, f))
    };
    let mags2: Vec<f64> = ev
        .iter()
        .map(|e| e.mw_2d)
        .filter(|m| m.is_finite())
        .collect();
    let fin2 = |f: fn(f64, f64) -> f64, init: f64| {
        (!mags2.is_empty()).then(|| mags2.iter().copied().fold(init, f))
    };
    let sources: u32 = ev.iter().map(|e| e.n_source_particles).sum();
    let late: u32 = ev.iter().map(|e| e.late_baselines).sum();
    AeSummary {
        n_events: ev.len(),
        n_cracks: cat.crack_event.len(),
        n_tensile,
        n_shear,
        single_crack_fraction: if ev.is_empty() {
            0.0
        } else {
            ev.iter().filter(|e| e.n_cracks() == 1).count() as f64 / ev.len() as f64
        },
        max_cracks_per_event: ev.iter().map(|e| e.n_cracks()).max().unwrap_or(0),
        mw_min: fin(f64::min, f64::INFINITY),
        mw_max: fin(f64::max, f64::NEG_INFINITY),
        mw_mean: (!mags.is_empty()).then(|| mags.iter().sum::<f64>() / mags.len() as f64),
        m0_total: ev.iter().map(|e| e.m0).sum(),
        mean_decomposition_tensile_events: mean_decomposition(ev.iter().filter(|e| e.n_shear == 0)),
        mean_decomposition_shear_events: mean_decomposition(ev.iter().filter(|e| e.n_tensile == 0)),
        magnitude_histogram: magnitude_histogram(&mags, FIG16_BIN_WIDTH).unwrap_or_default(),
        mw_2d_min: fin2(f64::min, f64::INFINITY),
        mw_2d_max: fin2(f64::max, f64::NEG_INFINITY),
        mw_2d_mean: (!mags2.is_empty()).then(|| mags2.iter().sum::<f64>() / mags2.len() as f64),
        magnitude_histogram_2d: magnitude_histogram(&mags2, FIG16_BIN_WIDTH).unwrap_or_default(),
        same_event_rule: cat.same_event_rule,
        late_baseline_fraction: if sources > 0 {
            late as f64 / sources as f64
        } else {
            0.0
        },
        cracks_per_event: cracks_per_event(ev),
        b_value,
        b_value_error,
        timing,
        shear_wave_speed: cat.shear_wave_speed,
        shear_wave_source: cat.shear_wave_source.clone(),
        crack_speed: cat.crack_speed,
        crack_speed_fraction: cat.crack_speed_fraction,
        mw_constant: cat.mw_constant,
        ambiguous_cracks: cat.ambiguous_cracks,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_edges_on_quarter_magnitudes() {
        // −5.1 and −5.2 fall in [−5.25, −5.0); −5.0 in [−5.0, −4.75); −4.6 in [−4.75, −4.5).
        // Edges are exact multiples of 0.25 (exactly representable), so exact equality holds.
        let h = magnitude_histogram(&[-5.1, -5.2, -5.0, -4.6, f64::NEG_INFINITY], 0.25).unwrap();
        assert_eq!(h.len(), 3);
        assert_eq!((h[0].lower, h[0].count), (-5.25, 2));
        assert_eq!((h[1].lower, h[1].count), (-5.0, 1));
        assert_eq!((h[2].lower, h[2].upper, h[2].count), (-4.75, -4.5, 1));
    }

    #[test]
    fn max_curvature_picks_the_modal_bin() {
        let m = [-5.0, -5.02, -4.98, -4.9, -4.81, -4.5, -5.3];
        // rounded to 0.1: −5.0 ×3, −4.9, −4.8, −4.5, −5.3 → Mc = −5.0 (to rounding of k·0.1).
        assert!((mc_max_curvature(&m, 0.1).unwrap() + 5.0).abs() < 1e-12);
    }
}
