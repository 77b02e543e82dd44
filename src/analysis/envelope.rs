//! The strength envelope of a set of triaxial tests.
//!
//! The paper (section 3.1, eqs. 12–13) fits a least-squares line y = k·σ3 + b through the peaks
//! and computes the friction angle and cohesion as
//!
//! ```text
//! φ = arcsin((k − 1)/(k + 1)),   c = b (1 − sin φ) / (2 cos φ)
//! ```
//!
//! These are the Mohr–Coulomb relations for the line of **σ1** against σ3 (σ1 = k σ3 + b with
//! k = (1 + sin φ)/(1 − sin φ) and b = 2c cos φ/(1 − sin φ)). The paper applied them to its line of
//! the peak **deviatoric** stress q = σ1 − σ3 against σ3 (Fig. 8), which gives its 19.36° and
//! 6.13 MPa for the lab cores; on the σ1 line the same cores give 29.9° and 5.00 MPa. Both are
//! computed here ([`Envelopes`]), each labelled by [`EnvelopeKind`].

use thiserror::Error;

/// Why an envelope could not be computed.
#[derive(Debug, Clone, PartialEq, Error, serde::Serialize)]
pub enum EnvelopeError {
    #[error("a line needs at least two points, got {0}")]
    TooFewPoints(usize),
    #[error("all points have the same σ3 = {0} MPa: the slope is undefined")]
    OneAbscissa(f64),
    #[error("point {index} is not finite: ({x}, {y})")]
    NotFinite { index: usize, x: f64, y: f64 },
    #[error("slope k = {0:.4} ≤ 1: eqs. 12–13 give no positive friction angle")]
    SlopeTooSmall(f64),
    #[error("intercept b = {0:.3} MPa < 0: eqs. 12–13 give a negative cohesion")]
    NegativeIntercept(f64),
}

/// A least-squares line y = slope·x + intercept.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LineFit {
    pub slope: f64,
    pub intercept: f64,
    /// Standard error of the slope (None with two points: no residual degree of freedom).
    pub slope_se: Option<f64>,
    /// Standard error of the intercept (None with two points).
    pub intercept_se: Option<f64>,
    /// Coefficient of determination (1 when every point is on the line).
    pub r_squared: f64,
    /// Number of points.
    pub n: usize,
}

/// Ordinary least squares through `points` (x, y), with the standard errors of the slope and the
/// intercept from the residual variance s² = Σr²/(n − 2).
pub fn fit_line(points: &[(f64, f64)]) -> Result<LineFit, EnvelopeError> {
    let n = points.len();
    if n < 2 {
        return Err(EnvelopeError::TooFewPoints(n));
    }
    if let Some((index, &(x, y))) = points
        .iter()
        .enumerate()
        .find(|(_, (x, y))| !(x.is_finite() && y.is_finite()))
    {
        return Err(EnvelopeError::NotFinite { index, x, y });
    }
    let nf = n as f64;
    let xm = points.iter().map(|p| p.0).sum::<f64>() / nf;
    let ym = points.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = points.iter().map(|p| (p.0 - xm).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - xm) * (p.1 - ym)).sum();
    let syy: f64 = points.iter().map(|p| (p.1 - ym).powi(2)).sum();
    if sxx <= f64::EPSILON * xm.abs().max(1.0).powi(2) * nf {
        return Err(EnvelopeError::OneAbscissa(points[0].0));
    }
    let slope = sxy / sxx;
    let intercept = ym - slope * xm;
    let ssr: f64 = points
        .iter()
        .map(|p| (p.1 - (slope * p.0 + intercept)).powi(2))
        .sum();
    let r_squared = if syy > 0.0 { 1.0 - ssr / syy } else { 1.0 };
    let (slope_se, intercept_se) = if n > 2 {
        let s2 = ssr / (nf - 2.0);
        (
            Some((s2 / sxx).sqrt()),
            Some((s2 * (1.0 / nf + xm * xm / sxx)).sqrt()),
        )
    } else {
        (None, None)
    };
    Ok(LineFit {
        slope,
        intercept,
        slope_se,
        intercept_se,
        r_squared,
        n,
    })
}

/// Friction angle and cohesion.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MohrCoulomb {
    pub phi_deg: f64,
    pub cohesion_mpa: f64,
}

/// The paper's eqs. 12–13 applied to a line of slope `k` and intercept `b` [MPa]:
/// sin φ = (k − 1)/(k + 1), c = b (1 − sin φ)/(2 cos φ). Exact for a σ1–σ3 line.
pub fn mohr_coulomb(k: f64, b: f64) -> Result<MohrCoulomb, EnvelopeError> {
    if k.is_nan() || k <= 1.0 {
        return Err(EnvelopeError::SlopeTooSmall(k));
    }
    if b < 0.0 {
        return Err(EnvelopeError::NegativeIntercept(b));
    }
    let sin = (k - 1.0) / (k + 1.0);
    let phi = sin.asin();
    Ok(MohrCoulomb {
        phi_deg: phi.to_degrees(),
        cohesion_mpa: b * (1.0 - sin) / (2.0 * phi.cos()),
    })
}

/// The inverse of [`mohr_coulomb`]: the σ1–σ3 line (k, b) of a friction angle and a cohesion.
pub fn sigma1_line(mc: MohrCoulomb) -> (f64, f64) {
    let phi = mc.phi_deg.to_radians();
    let k = (1.0 + phi.sin()) / (1.0 - phi.sin());
    (k, 2.0 * mc.cohesion_mpa * phi.cos() / (1.0 - phi.sin()))
}

/// Which line the envelope's φ and c come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum EnvelopeKind {
    /// The peak deviatoric stress q = σ1 − σ3 against σ3, with eqs. 12–13 applied to it, as the
    /// paper did (its 19.36°, 6.13 MPa).
    QSigma3,
    /// The peak axial stress σ1 against σ3: the Mohr–Coulomb line eqs. 12–13 are written for.
    Sigma1Sigma3,
}

impl EnvelopeKind {
    /// The label every report gives this envelope.
    pub fn label(self) -> &'static str {
        match self {
            EnvelopeKind::QSigma3 => "q–σ3 line (the paper's eqs. 12–13 applied to it)",
            EnvelopeKind::Sigma1Sigma3 => "σ1–σ3 line (Mohr–Coulomb)",
        }
    }
}

/// One fitted envelope: the line and the φ, c of eqs. 12–13 applied to it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Envelope {
    pub kind: EnvelopeKind,
    pub fit: LineFit,
    /// φ and c, or why eqs. 12–13 give none for this line (slope ≤ 1, negative intercept).
    pub strength: Result<MohrCoulomb, EnvelopeError>,
}

impl Envelope {
    fn new(kind: EnvelopeKind, fit: LineFit) -> Envelope {
        Envelope {
            kind,
            fit,
            strength: mohr_coulomb(fit.slope, fit.intercept),
        }
    }
}

/// Both envelopes of one set of peaks.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Envelopes {
    pub q_sigma3: Envelope,
    pub sigma1_sigma3: Envelope,
}

/// Both envelopes of the peaks `(σ3, q_peak)` in MPa (one point per test or core): the q–σ3
/// line and the σ1–σ3 line (σ1 = q + σ3), each with eqs. 12–13 applied to it.
pub fn envelopes(peaks: &[(f64, f64)]) -> Result<Envelopes, EnvelopeError> {
    let q = fit_line(peaks)?;
    let s1: Vec<(f64, f64)> = peaks.iter().map(|&(s3, q)| (s3, q + s3)).collect();
    let s1 = fit_line(&s1)?;
    Ok(Envelopes {
        q_sigma3: Envelope::new(EnvelopeKind::QSigma3, q),
        sigma1_sigma3: Envelope::new(EnvelopeKind::Sigma1Sigma3, s1),
    })
}

impl Envelopes {
    /// The two envelopes, q–σ3 first.
    pub fn both(&self) -> [&Envelope; 2] {
        [&self.q_sigma3, &self.sigma1_sigma3]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table 1 of the paper (`specimens/argillaceous-sandstone.lab.csv`): (σ3, q_peak) in MPa.
    const TABLE1: [(f64, f64); 12] = [
        (0.5, 19.55),
        (0.5, 18.86),
        (0.5, 18.23),
        (2.0, 20.97),
        (2.0, 21.02),
        (2.0, 20.14),
        (4.0, 24.60),
        (4.0, 25.47),
        (4.0, 24.31),
        (6.0, 29.08),
        (6.0, 30.35),
        (6.0, 29.67),
    ];

    #[test]
    fn the_lab_cores_give_the_papers_numbers_on_the_q_line_and_mohr_coulomb_on_the_sigma1_line() {
        let e = envelopes(&TABLE1).unwrap();
        let q = &e.q_sigma3;
        assert_eq!(q.kind, EnvelopeKind::QSigma3);
        assert!((q.fit.slope - 1.991).abs() < 5e-4, "{:?}", q.fit);
        assert!((q.fit.intercept - 17.30).abs() < 5e-3, "{:?}", q.fit);
        let mc = q.strength.clone().unwrap();
        // the paper: 19.36°, 6.13 MPa (paper-targets.md: 19.35° from its own rounded line)
        assert!((mc.phi_deg - 19.35).abs() < 0.01, "{mc:?}");
        assert!((mc.cohesion_mpa - 6.13).abs() < 0.005, "{mc:?}");
        let s1 = &e.sigma1_sigma3;
        assert_eq!(s1.kind, EnvelopeKind::Sigma1Sigma3);
        assert!((s1.fit.slope - 2.991).abs() < 5e-4, "{:?}", s1.fit);
        assert!((s1.fit.intercept - q.fit.intercept).abs() < 1e-12);
        let mc = s1.strength.clone().unwrap();
        assert!((mc.phi_deg - 29.93).abs() < 0.01, "{mc:?}");
        assert!((mc.cohesion_mpa - 5.00).abs() < 0.005, "{mc:?}");
        // same residuals, same standard errors; twelve points spread around the line
        assert!((s1.fit.slope_se.unwrap() - q.fit.slope_se.unwrap()).abs() < 1e-12);
        assert!(q.fit.r_squared > 0.95 && q.fit.r_squared < 1.0);
        assert!(s1.fit.r_squared > q.fit.r_squared);
    }

    #[test]
    fn an_exact_line_recovers_phi_and_c() {
        let truth = MohrCoulomb {
            phi_deg: 31.0,
            cohesion_mpa: 7.5,
        };
        let (k, b) = sigma1_line(truth);
        // σ1 = k σ3 + b exactly, so q = (k − 1) σ3 + b
        let peaks: Vec<(f64, f64)> = [0.5, 2.0, 4.0, 6.0]
            .iter()
            .map(|&s3| (s3, (k - 1.0) * s3 + b))
            .collect();
        let e = envelopes(&peaks).unwrap();
        let mc = e.sigma1_sigma3.strength.clone().unwrap();
        assert!((mc.phi_deg - truth.phi_deg).abs() < 1e-12, "{mc:?}");
        assert!(
            (mc.cohesion_mpa - truth.cohesion_mpa).abs() < 1e-12,
            "{mc:?}"
        );
        assert!((e.sigma1_sigma3.fit.r_squared - 1.0).abs() < 1e-12);
        assert!(e.sigma1_sigma3.fit.slope_se.unwrap() < 1e-12);
        assert!(e.sigma1_sigma3.fit.intercept_se.unwrap() < 1e-12);
        // and eqs. 12–13 are the inverse of the line's
        let mc = mohr_coulomb(k, b).unwrap();
        assert!((mc.phi_deg - 31.0).abs() < 1e-12 && (mc.cohesion_mpa - 7.5).abs() < 1e-12);
    }

    #[test]
    fn standard_errors_by_hand() {
        // (0,0), (1,1), (2,1): slope 0.5, intercept 1/6, residuals −1/6, 1/3, −1/6
        // s² = (1/36 + 4/36 + 1/36)/1 = 1/6, Sxx = 2: se(k) = √(1/12), se(b) = √(1/6·(1/3 + 1/2))
        let f = fit_line(&[(0.0, 0.0), (1.0, 1.0), (2.0, 1.0)]).unwrap();
        assert!((f.slope - 0.5).abs() < 1e-15);
        assert!((f.intercept - 1.0 / 6.0).abs() < 1e-15);
        assert!((f.slope_se.unwrap() - (1.0f64 / 12.0).sqrt()).abs() < 1e-15);
        assert!((f.intercept_se.unwrap() - (5.0f64 / 36.0).sqrt()).abs() < 1e-15);
        assert!((f.r_squared - 0.75).abs() < 1e-15);
        let two = fit_line(&[(0.5, 18.0), (2.0, 21.0)]).unwrap();
        assert!((two.slope - 2.0).abs() < 1e-12 && two.slope_se.is_none());
    }

    #[test]
    fn degenerate_inputs_are_refused() {
        assert_eq!(fit_line(&[(1.0, 2.0)]), Err(EnvelopeError::TooFewPoints(1)));
        assert!(matches!(
            fit_line(&[(2.0, 1.0), (2.0, 3.0)]),
            Err(EnvelopeError::OneAbscissa(_))
        ));
        assert!(matches!(
            fit_line(&[(0.0, f64::NAN), (2.0, 3.0)]),
            Err(EnvelopeError::NotFinite { index: 0, .. })
        ));
        assert!(matches!(
            mohr_coulomb(0.8, 10.0),
            Err(EnvelopeError::SlopeTooSmall(_))
        ));
        let e = envelopes(&[(0.5, 20.0), (2.0, 20.3)]).unwrap();
        assert!(e.q_sigma3.strength.is_err() && e.sigma1_sigma3.strength.is_ok());
    }
}
