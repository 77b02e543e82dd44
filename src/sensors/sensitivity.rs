//! The sensor sensitivity from lab data: the shift that makes the synthetic hit amplitudes
//! distributed as a lab AE system's.
//!
//! Changing the sensitivity by Δ dB moves every synthetic amplitude by Δ (the amplitude is
//! 20 log10 of a voltage proportional to it), which also changes which hits pass the threshold
//! and which clip at full scale. [`fit_sensitivity`] finds the Δ for which the recorded synthetic
//! amplitudes and the lab's recorded amplitudes are closest in distribution: the two-sample
//! Kolmogorov–Smirnov distance D = max |F_syn − F_lab| (of the amplitudes above threshold),
//! minimised over Δ on a 0.05 dB grid in ±80 dB (D is a step function of Δ: a grid is the honest
//! minimiser; 0.05 dB is below a lab system's 1 dB amplitude resolution).

/// The result of [`fit_sensitivity`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SensitivityFit {
    /// Add this to the sensitivity the synthetic hits were made with \[dB\].
    pub shift_db: f64,
    /// KS distance at the shift, and at no shift.
    pub ks_distance: f64,
    pub ks_distance_unshifted: f64,
    /// Synthetic hits recorded at the shift, of all synthetic hits; lab hits used.
    pub synthetic_recorded: usize,
    pub synthetic_hits: usize,
    pub lab_hits: usize,
}

/// Two-sample KS distance of two sorted samples (1 if either is empty).
fn ks(a: &[f64], b: &[f64]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return 1.0;
    }
    let (mut i, mut j, mut d) = (0usize, 0usize, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    d
}

/// The recorded amplitudes of `synthetic` (unclipped amplitude, threshold) pairs shifted by
/// `shift`, clipped at `full_scale_db`, sorted.
fn recorded(synthetic: &[(f64, f64)], shift: f64, full_scale_db: f64, out: &mut Vec<f64>) {
    out.clear();
    out.extend(
        synthetic
            .iter()
            .filter(|(a, t)| a + shift >= *t)
            .map(|(a, _)| (a + shift).min(full_scale_db)),
    );
    out.sort_by(f64::total_cmp);
}

/// The sensitivity shift (see the module doc). `synthetic`: (unclipped amplitude \[dB\], the
/// sensor's threshold \[dB\]) of every synthetic (event, sensor) pair, recorded or not; `lab`: the
/// lab's recorded amplitudes \[dB\]. Errors if either has no finite value.
pub fn fit_sensitivity(
    synthetic: &[(f64, f64)],
    lab: &[f64],
    full_scale_db: f64,
) -> Result<SensitivityFit, String> {
    let syn: Vec<(f64, f64)> = synthetic
        .iter()
        .copied()
        .filter(|(a, t)| a.is_finite() && t.is_finite())
        .collect();
    let mut lab: Vec<f64> = lab.iter().copied().filter(|a| a.is_finite()).collect();
    if syn.is_empty() {
        return Err("no synthetic hit has a finite amplitude (amplitude_unclipped_db)".into());
    }
    if lab.is_empty() {
        return Err("the lab picks have no amplitude_db values".into());
    }
    lab.sort_by(f64::total_cmp);
    let mut buf = Vec::with_capacity(syn.len());
    let at = |shift: f64, buf: &mut Vec<f64>| {
        recorded(&syn, shift, full_scale_db, buf);
        ks(buf, &lab)
    };
    let d0 = at(0.0, &mut buf);
    let (mut best, mut best_d) = (0.0, d0);
    for k in -1600..=1600 {
        let shift = k as f64 * 0.05;
        let d = at(shift, &mut buf);
        // the smallest |shift| among equal distances: no change without evidence
        if d < best_d - 1e-12 || (d <= best_d + 1e-12 && shift.abs() < f64::abs(best)) {
            best = shift;
            best_d = d;
        }
    }
    recorded(&syn, best, full_scale_db, &mut buf);
    Ok(SensitivityFit {
        shift_db: best,
        ks_distance: best_d,
        ks_distance_unshifted: d0,
        synthetic_recorded: buf.len(),
        synthetic_hits: syn.len(),
        lab_hits: lab.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lab amplitudes that are the synthetic ones 12 dB weaker (the same hits, threshold 40 dB,
    /// full scale 100 dB): the fit finds −12 dB (on the 0.05 dB grid, exactly −12.00 up to the
    /// float sum of the grid step) with a KS distance of 0.
    #[test]
    fn a_known_shift_is_found() {
        let syn: Vec<(f64, f64)> = (0..400).map(|k| (30.0 + 0.2 * k as f64, 40.0)).collect();
        let lab: Vec<f64> = syn
            .iter()
            .map(|(a, _)| a - 12.0)
            .filter(|a| *a >= 40.0)
            .map(|a| a.min(100.0))
            .collect();
        let f = fit_sensitivity(&syn, &lab, 100.0).unwrap();
        assert!((f.shift_db + 12.0).abs() < 1e-9, "{f:?}");
        assert!(f.ks_distance < 1e-12 && f.ks_distance_unshifted > 0.1);
        assert_eq!(f.synthetic_recorded, lab.len());
        assert!(fit_sensitivity(&syn, &[], 100.0).is_err());
    }
}
