//! Small statistics helpers.

/// The p-quantile (0 ≤ p ≤ 1) of `values` by linear interpolation between order statistics
/// (Hyndman & Fan 1996, type 7, the default of R and NumPy). `None` for an empty slice or if any
/// value is NaN.
pub fn quantile(values: &[f64], p: f64) -> Option<f64> {
    if values.is_empty() || values.iter().any(|v| v.is_nan()) || !(0.0..=1.0).contains(&p) {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let h = (v.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    Some(v[lo] + (h - lo as f64) * (v[hi] - v[lo]))
}

/// Median (type-7 quantile at 0.5).
pub fn median(values: &[f64]) -> Option<f64> {
    quantile(values, 0.5)
}

/// Located share of the events in one magnitude bin.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LocatedBin {
    /// Lower edge of the bin (a multiple of the width).
    pub mw_from: f64,
    pub events: usize,
    pub located: usize,
    pub share: f64,
}

/// The located share per magnitude bin of `width` (`(mw, located)` pairs; non-finite
/// magnitudes are left out), bins in increasing magnitude, empty ones omitted.
pub fn located_by_magnitude(events: &[(f64, bool)], width: f64) -> Vec<LocatedBin> {
    let mut bins: Vec<LocatedBin> = Vec::new();
    let mut v: Vec<(f64, bool)> = events.iter().copied().filter(|e| e.0.is_finite()).collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (m, loc) in v {
        let from = (m / width).floor() * width;
        match bins.last_mut() {
            Some(b) if b.mw_from == from => {
                b.events += 1;
                b.located += loc as usize;
            }
            _ => bins.push(LocatedBin {
                mw_from: from,
                events: 1,
                located: loc as usize,
                share: 0.0,
            }),
        }
    }
    for b in &mut bins {
        b.share = b.located as f64 / b.events as f64;
    }
    bins
}

/// The array's detection magnitude: the smallest magnitude M of an event such that, of all the
/// events of magnitude ≥ M, at least `share` are located and there are at least `min_events`
/// of them (a share of the few largest events, or of the largest alone, is not the array's).
/// None if no such M (or no events).
pub fn detection_magnitude(events: &[(f64, bool)], share: f64, min_events: usize) -> Option<f64> {
    let mut v: Vec<(f64, bool)> = events.iter().copied().filter(|e| e.0.is_finite()).collect();
    v.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (mut n, mut located) = (0usize, 0usize);
    let mut best = None;
    for (m, loc) in v {
        n += 1;
        located += loc as usize;
        if n >= min_events && located as f64 >= share * n as f64 {
            best = Some(m);
        }
    }
    best
}

/// Significance of the locator's consistency test: a fit whose Σr²/σ² exceeds the χ²
/// quantile at 1 − α for its degrees of freedom is called inconsistent with the pick σ.
pub const CONSISTENCY_ALPHA: f64 = 1e-3;

/// χ² quantiles at 1 − [`CONSISTENCY_ALPHA`] (0.999) for 1–30 degrees of freedom (standard
/// tables, e.g. Abramowitz & Stegun table 26.8; the 2-dof value is −2 ln 0.001 = 13.8155).
const CHI2_999: [f64; 30] = [
    10.828, 13.816, 16.266, 18.467, 20.515, 22.458, 24.322, 26.124, 27.877, 29.588, 31.264, 32.909,
    34.528, 36.123, 37.697, 39.252, 40.790, 42.312, 43.820, 45.315, 46.797, 48.268, 49.728, 51.179,
    52.620, 54.052, 55.476, 56.892, 58.301, 59.703,
];

/// The χ² quantile at 0.999 for `dof` degrees of freedom (`dof` 0 is taken as 1): the table to
/// 30, the Wilson–Hilferty cube-root approximation beyond (error under 0.2 % there).
pub fn chi2_quantile_999(dof: usize) -> f64 {
    let k = dof.max(1);
    if k <= CHI2_999.len() {
        return CHI2_999[k - 1];
    }
    // z at 0.999 of the standard normal.
    let z = 3.090_232_306_167_813;
    let kf = k as f64;
    let a = 2.0 / (9.0 * kf);
    kf * (1.0 - a + z * a.sqrt()).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_known_sets() {
        // 1..=10: type 7 gives median 5.5 and p90 = 1 + 0.9·9 = 9.1, exactly representable
        // up to one rounding of 0.9·9.
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(median(&v), Some(5.5));
        assert!((quantile(&v, 0.9).unwrap() - 9.1).abs() < 1e-12);
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(quantile(&[1.0, f64::NAN], 0.5), None);
    }

    /// Ten events −7.0 … −6.1 by 0.1; the four smallest are not located. Of the events ≥ −6.6
    /// all six are located; ≥ −6.7: 6 of 7 = 86 %; so at 95 % the detection magnitude is −6.6, at
    /// 80 % it is −6.7 (6/7 ≥ 0.8; 6/8 < 0.8). Bins of 0.5: [−7, −6.5) holds 5 (1 located),
    /// [−6.5, −6) holds 5 (all located). With at least 7 events above it, 95 % is reached
    /// nowhere (6 events ≥ −6.6 are too few, 6 of 7 ≥ −6.7 too few located) and 80 % at −6.7;
    /// the largest event located alone is no detection magnitude once more than one is asked.
    #[test]
    fn detection_magnitude_and_bins_of_a_known_set() {
        let ev: Vec<(f64, bool)> = (0..10).map(|k| (-7.0 + 0.1 * k as f64, k >= 4)).collect();
        let d = detection_magnitude(&ev, 0.95, 1).unwrap();
        assert!((d + 6.6).abs() < 1e-12, "{d}");
        assert!((detection_magnitude(&ev, 0.8, 1).unwrap() + 6.7).abs() < 1e-12);
        assert_eq!(detection_magnitude(&ev, 0.95, 7), None);
        assert!((detection_magnitude(&ev, 0.8, 7).unwrap() + 6.7).abs() < 1e-12);
        assert_eq!(detection_magnitude(&ev, 0.8, 11), None);
        assert_eq!(detection_magnitude(&[(-6.0, false)], 0.95, 1), None);
        let largest_alone = [(-5.0, true), (-6.0, false), (-6.1, false)];
        assert_eq!(detection_magnitude(&largest_alone, 0.95, 1), Some(-5.0));
        assert_eq!(detection_magnitude(&largest_alone, 0.95, 2), None);
        let b = located_by_magnitude(&ev, 0.5);
        assert_eq!(b.len(), 2);
        assert_eq!((b[0].mw_from, b[0].events, b[0].located), (-7.0, 5, 1));
        assert_eq!((b[1].mw_from, b[1].events, b[1].located), (-6.5, 5, 5));
    }

    /// The table's 2-dof entry is exact (−2 ln α); beyond the table Wilson–Hilferty joins it
    /// within its stated 0.2 % (30 → 31 dof steps by ~1.4, the table's own increments).
    #[test]
    fn chi2_quantiles() {
        assert!((super::chi2_quantile_999(2) + 2.0 * 1e-3f64.ln()).abs() < 1e-3);
        assert_eq!(super::chi2_quantile_999(0), super::chi2_quantile_999(1));
        let (a, b) = (super::chi2_quantile_999(30), super::chi2_quantile_999(31));
        assert!(b > a && b - a < 1.5 && b - a > 1.3, "{a} {b}");
    }
}
