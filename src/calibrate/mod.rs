//! Automatic calibration of the micro-parameters against lab cores (`demae calibrate`).
//!
//! The free parameters are a typed vector, [`Params`]: the modulus (contact and bond moduli scaled
//! together, their ratio kept), the bond tensile strength σ̄c (its std scaled with it), the
//! cohesion-to-tension ratio c̄/σ̄c (c̄'s std scaled with c̄), the bond friction angle φ̄ and the
//! stiffness ratio κ = kn/ks (the contacts' κ and the bonds' κ̄ scaled together) and the
//! particle friction coefficient μ (it carries the load once the bonds break: the main lever of
//! the strength's rise with σ3, measured in `calibration-notes.md`).
//! [`apply`] puts them into a [`Scene`].
//!
//! The targets ([`Targets`]) come from a lab file in the form of Table 1: the lab means of E,
//! q_peak and ν at each calibration pressure, the slope of the line of the mean q_peak against σ3
//! (by [`crate::analysis::envelope::fit_line`]) and the tensile:shear crack ratio (default 2.25,
//! the paper's 2–2.5, which it reports at every pressure: "tensile cracks always played a dominant
//! role"). The residual vector ([`residuals`]) has [`M`] entries:
//!
//! | i | residual | |
//! |---|---|---|
//! | 0 | E level | stepped |
//! | 1 | q_peak level | stepped |
//! | 2 | k/k_t − 1 (q–σ3 slope) | stepped |
//! | 3 | crack-ratio level: mid-range of ln(ratio_i/ratio_t) | stepped |
//! | 4 | crack-ratio trend: ln ratio at the highest σ3 − at the lowest | stepped |
//! | 5 | ν level: median of ν_i − ν_lab,i | stepped |
//! | 6 | worst \|q_peak_i/q_lab,i − 1\| | checked |
//! | 7 | worst \|E_i/E_lab,i − 1\| | checked |
//! | 8, 9 | smallest and largest ln(ratio_i/ratio_t) | checked |
//! | 10 | worst \|ν_i − ν_lab,i\| | checked |
//!
//! A level is the mid-range (max + min)/2 of the per-pressure errors, zero when they are balanced,
//! so that hitting it makes the worst pressure's error as small as the shape of the curve allows
//! (the lab's q_peak–σ3 curve is convex and its E rises with σ3; the model's are straighter); ν's
//! is a median (one test's lateral strain can be spoiled by a late membrane settling). The ratio
//! needs a trend as well as a level: with a high bond friction angle the shear cracks die out as
//! σ3 rises and the ratio climbs (2.1 → 3.3 from 0.5 to 6 MPa at φ̄ = 60°, μ = 0.25); the particle
//! friction and φ̄ turn it. The Newton steps use the first [`M_STEP`]; converged means every entry
//! within tolerance ([`Tolerances`]): every pressure's q_peak and E within 5 % of the lab's, every
//! pressure's ratio in the band and ν within 0.03.
//!
//! The method ([`solve`]) is a trust-region quasi-Newton iteration on a local linear response
//! surface:
//! 1. a one-factor design of experiments (the start point, and one run per parameter with that
//!    parameter perturbed: +20 %, φ̄ +10°) gives the initial Jacobian by finite differences; or
//!    the start comes from an earlier calibration (`--start`, e.g. a coarse one continued at full
//!    resolution): its best point, and the response surface fitted through its runs;
//! 2. after every run the Jacobian is refitted through all the points evaluated so far (weighted
//!    least squares around the best point, each point weighted 1/(1 + d²/4) by its distance d in
//!    design perturbations, with a small ridge towards the initial Jacobian,
//!    [`fit_jacobian`]): unlike Broyden's rank-one update it uses every run, so a noisy or
//!    far step cannot spoil what the others established;
//! 3. Newton steps `J·Δx = −r` (least squares, least norm in scaled parameters through the SVD)
//!    from the best point; once every target is within twice its tolerance ([`BAND_MODE`]),
//!    steps that minimise the worst target's predicted distance from its band instead
//!    ([`band_step`]: every target of the convergence test, each over its tolerance, the Newton
//!    step among the candidates), judged by that distance ([`Tolerances::band_score`]); steps at most `trust` design perturbations long (the trust radius, doubled
//!    after a better point, halved after a worse one), each parameter clamped to ×2 (÷2) per
//!    step for the positive parameters and ±15° for φ̄, then to the physical bounds (moduli and
//!    strengths > 0, c̄/σ̄c in [0.3, 5], φ̄ in [0, 60°]), a parameter pushed through its bound
//!    being held there (an active set);
//! 4. a step that does not lower the scaled residual norm (each residual over its tolerance) is
//!    not taken: its run still enters the fit, and the next step starts again from the best point.
//!
//! The E row is exact in the modulus: E is linear in the moduli at fixed stiffness ratios, radius
//! multiplier and pack (`calibration-notes.md`), so `∂(E/E_t − 1)/∂M = (1 + r_E)/M`, and it does
//! not depend on the strengths before the peak; those entries of J are set after every fit
//! (the κ and μ entries are learnt). The iteration stops when every residual is within
//! its tolerance or after the maximum number of steps.
//!
//! [`driver`] runs the evaluations (in parallel, resumable, recorded in `runs.csv`, or emitted as
//! self-contained jobs) and writes the calibrated scene and the report.

pub mod driver;
pub mod scene_text;

use crate::analysis::envelope::fit_line;
use crate::scene::{LabResults, Scene};
use crate::units::Stress;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Number of free parameters.
pub const N: usize = 6;
/// A parameter or residual vector.
pub type Vector = [f64; N];
/// Number of residuals (targets).
pub const M: usize = 11;
/// The residuals the Newton step solves for (the others are only checked).
pub const M_STEP: usize = 6;
/// A residual vector.
pub type Residuals = [f64; M];
/// A Jacobian, row i = residual i, column j = parameter j.
pub type Jacobian = [[f64; N]; M];

/// Errors of the calibration. Messages name the flag, the file or the value.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    #[error("{0}")]
    Invalid(String),
    #[error("run {label}: {source}")]
    Run {
        label: String,
        source: crate::run::RunError,
    },
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    #[error("{path}: {message}")]
    File { path: String, message: String },
}

/// The free micro-parameters, in the scene file's units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Contact modulus E_c [GPa]; the bond modulus Ē_c is scaled with it (ratio kept).
    pub modulus_gpa: f64,
    /// Mean bond tensile strength σ̄c [MPa]; its std is scaled with it.
    pub tensile_mpa: f64,
    /// c̄/σ̄c; the cohesion's std is scaled with c̄.
    pub cohesion_ratio: f64,
    /// Bond friction angle φ̄ [°].
    pub friction_angle_deg: f64,
    /// Contact stiffness ratio κ = kn/ks; the bonds' κ̄ is scaled with it.
    pub stiffness_ratio: f64,
    /// Particle friction coefficient μ.
    pub friction: f64,
}

impl Params {
    pub const NAMES: [&'static str; N] = [
        "modulus_gpa",
        "tensile_mpa",
        "cohesion_ratio",
        "friction_angle_deg",
        "stiffness_ratio",
        "friction",
    ];

    /// The scene's own values (no bond friction angle: φ̄ = 0, which is what τc = c̄ means).
    pub fn from_scene(scene: &Scene) -> Params {
        Params {
            modulus_gpa: scene.contact.modulus * 1e-9,
            tensile_mpa: scene.bond.tensile_strength.0 * 1e-6,
            cohesion_ratio: scene.bond.cohesion.0 / scene.bond.tensile_strength.0,
            friction_angle_deg: scene.bond.friction_angle.map_or(0.0, f64::to_degrees),
            stiffness_ratio: scene.contact.stiffness_ratio,
            friction: scene.contact.friction,
        }
    }
    pub fn to_vec(self) -> Vector {
        [
            self.modulus_gpa,
            self.tensile_mpa,
            self.cohesion_ratio,
            self.friction_angle_deg,
            self.stiffness_ratio,
            self.friction,
        ]
    }
    pub fn from_vec(v: Vector) -> Params {
        Params {
            modulus_gpa: v[0],
            tensile_mpa: v[1],
            cohesion_ratio: v[2],
            friction_angle_deg: v[3],
            stiffness_ratio: v[4],
            friction: v[5],
        }
    }
}

/// `scene` with the parameters `p`: contact and bond moduli scaled by the same factor (their
/// ratio kept), σ̄c set and its std scaled by the same factor, c̄ = ratio·σ̄c with its std scaled
/// by c̄'s factor, φ̄ set, κ set and κ̄ scaled by κ's factor, μ set; the pack's modulus and
/// stiffness ratio pinned to the input's. Nothing else changes.
pub fn apply(p: &Params, scene: &Scene) -> Scene {
    // a factor within rounding of 1 leaves a value exactly as it was (no 3.5999999999999996)
    let snap = |new: f64, old: f64| {
        if ((new / old) - 1.0).abs() < 1e-12 {
            old
        } else {
            new
        }
    };
    let mut s = scene.clone();
    // the pack stays the input's whatever the contact stiffness: the runs differ only in the
    // calibrated parameters, not in a repacked geometry (which would add its noise to the slopes)
    s.pack_modulus = Some(scene.pack_modulus.unwrap_or(scene.contact.modulus));
    s.pack_stiffness_ratio = Some(
        scene
            .pack_stiffness_ratio
            .unwrap_or(scene.contact.stiffness_ratio),
    );
    let e = snap(p.modulus_gpa * 1e9, scene.contact.modulus);
    s.contact.modulus = e;
    s.bond.modulus = snap(
        scene.bond.modulus * (e / scene.contact.modulus),
        scene.bond.modulus,
    );
    let (t0, ts0) = scene.bond.tensile_strength;
    let t = snap(p.tensile_mpa * 1e6, t0);
    s.bond.tensile_strength = (t, snap(ts0 * (t / t0), ts0));
    let (c0, cs0) = scene.bond.cohesion;
    let c = snap(p.cohesion_ratio * t, c0);
    s.bond.cohesion = (c, snap(cs0 * (c / c0), cs0));
    s.bond.friction_angle = Some(p.friction_angle_deg.to_radians());
    let k0 = scene.contact.stiffness_ratio;
    let k = snap(p.stiffness_ratio, k0);
    s.contact.stiffness_ratio = k;
    s.bond.stiffness_ratio = snap(
        scene.bond.stiffness_ratio * (k / k0),
        scene.bond.stiffness_ratio,
    );
    s.contact.friction = snap(p.friction, scene.contact.friction);
    s
}

/// What the calibration aims at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Targets {
    /// Calibration pressures [MPa], ascending.
    pub pressures_mpa: Vec<f64>,
    /// Lab mean q_peak at each pressure [MPa].
    pub q_peak_mpa: Vec<f64>,
    /// Lab mean E at each pressure [GPa].
    pub e_gpa: Vec<f64>,
    /// Mean of `e_gpa` [GPa].
    pub e_mean_gpa: f64,
    /// Line of q_peak against σ3 through the lab means: intercept [MPa] and slope.
    pub intercept_mpa: f64,
    pub slope: f64,
    /// Tensile:shear crack ratio.
    pub crack_ratio: f64,
    /// Mean lab ν over the pressures.
    pub nu: f64,
    /// Lab mean ν at each pressure.
    #[serde(default)]
    pub nu_per_pressure: Vec<f64>,
}

/// Default tensile:shear crack ratio target: the middle of the paper's 2–2.5.
pub const DEFAULT_CRACK_RATIO: f64 = 2.25;

impl Targets {
    /// Targets from a lab file, at its distinct σ3 values (at least two: the slope needs them).
    /// The crack ratio is `crack_ratio` if given, else the mean of the file's optional
    /// `crack_ratio` column, else [`DEFAULT_CRACK_RATIO`].
    pub fn from_lab(lab: &LabResults, crack_ratio: Option<f64>) -> Result<Targets, CalibrateError> {
        let mut p: Vec<f64> = lab.cores.iter().map(|c| c.sigma3_mpa).collect();
        p.sort_by(f64::total_cmp);
        p.dedup_by(|a, b| (*a - *b).abs() < 1e-3);
        if p.len() < 2 {
            return Err(CalibrateError::Invalid(format!(
                "lab file {}: {} confining pressure(s) {:?}; the q–σ3 slope needs at least two",
                lab.file.display(),
                p.len(),
                p
            )));
        }
        let means: Vec<_> = p
            .iter()
            .map(|&s| lab.means_at(Stress::from_mpa(s)).expect("σ3 of the file"))
            .collect();
        let q: Vec<f64> = means.iter().map(|m| m.q_peak_mpa).collect();
        let e: Vec<f64> = means.iter().map(|m| m.e_gpa).collect();
        let nu_per: Vec<f64> = means.iter().map(|m| m.nu).collect();
        let nu = nu_per.iter().sum::<f64>() / nu_per.len() as f64;
        let pts: Vec<(f64, f64)> = p.iter().copied().zip(q.iter().copied()).collect();
        let line = fit_line(&pts).map_err(|e| {
            CalibrateError::Invalid(format!("lab file {}: {e}", lab.file.display()))
        })?;
        let ratio = match crack_ratio {
            Some(r) => r,
            None => lab_crack_ratio(&lab.file)?.unwrap_or(DEFAULT_CRACK_RATIO),
        };
        if !(ratio > 0.0 && ratio.is_finite()) {
            return Err(CalibrateError::Invalid(format!(
                "crack ratio = {ratio}: must be a positive number"
            )));
        }
        if !(line.intercept > 0.0 && line.slope.abs() > 1e-9) {
            return Err(CalibrateError::Invalid(format!(
                "lab file {}: the q–σ3 line (intercept {:.3} MPa, slope {:.4}) must have a positive intercept and a nonzero slope (the residuals are relative to them)",
                lab.file.display(), line.intercept, line.slope
            )));
        }
        Ok(Targets {
            e_mean_gpa: e.iter().sum::<f64>() / e.len() as f64,
            pressures_mpa: p,
            q_peak_mpa: q,
            e_gpa: e,
            intercept_mpa: line.intercept,
            slope: line.slope,
            crack_ratio: ratio,
            nu,
            nu_per_pressure: nu_per,
        })
    }
}

/// The mean of the optional `crack_ratio` column of a lab file (None: no such column or no value).
fn lab_crack_ratio(path: &std::path::Path) -> Result<Option<f64>, CalibrateError> {
    let bad = |message: String| CalibrateError::File {
        path: path.display().to_string(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let mut rd = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let headers = rd.headers().map_err(|e| bad(e.to_string()))?.clone();
    let Some(col) = headers.iter().position(|h| h == "crack_ratio") else {
        return Ok(None);
    };
    let mut vals = Vec::new();
    for (k, row) in rd.records().enumerate() {
        let row = row.map_err(|e| bad(e.to_string()))?;
        match row.get(col).map(str::trim) {
            None | Some("") => {}
            Some(v) => {
                let x: f64 = v
                    .parse()
                    .ok()
                    .filter(|x: &f64| *x > 0.0 && x.is_finite())
                    .ok_or_else(|| {
                        bad(format!(
                            "row {}: crack_ratio = {v}: must be a positive number",
                            k + 1
                        ))
                    })?;
                vals.push(x);
            }
        }
    }
    Ok((!vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64))
}

/// One pressure of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PressureResult {
    pub sigma3_mpa: f64,
    pub q_peak_mpa: f64,
    pub e_gpa: f64,
    pub nu: f64,
    pub tensile: usize,
    pub shear: usize,
}

/// The simulated tensile:shear ratio of a set of tests, (T + ½)/(S + ½) over all pressures (the
/// ½ keeps the logarithm finite when a count is zero).
pub fn crack_ratio(per: &[PressureResult]) -> f64 {
    let t: usize = per.iter().map(|p| p.tensile).sum();
    let s: usize = per.iter().map(|p| p.shear).sum();
    (t as f64 + 0.5) / (s as f64 + 0.5)
}

/// The index in `t` of the pressure σ3 of a result.
fn lab_index(t: &Targets, sigma3_mpa: f64) -> Result<usize, CalibrateError> {
    t.pressures_mpa
        .iter()
        .position(|&s| (s - sigma3_mpa).abs() < 1e-3)
        .ok_or_else(|| {
            CalibrateError::Invalid(format!(
                "σ3 = {sigma3_mpa} MPa is not a pressure of the lab file"
            ))
        })
}

/// value/lab − 1 at each pressure, each against the lab mean at its σ3.
fn relative_errors(
    per: &[PressureResult],
    t: &Targets,
    f: impl Fn(&PressureResult) -> f64,
    lab: &[f64],
) -> Result<Vec<f64>, CalibrateError> {
    per.iter()
        .map(|p| Ok(f(p) / lab[lab_index(t, p.sigma3_mpa)?] - 1.0))
        .collect()
}

fn range(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        })
}

fn largest_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The median ν over the pressures.
pub fn median_nu(per: &[PressureResult]) -> f64 {
    median(per.iter().map(|p| p.nu).collect())
}

/// ln of one test's tensile:shear ratio over the target, (T + ½)/(S + ½) (the ½ keeps the
/// logarithm finite when a count is zero).
fn ln_ratio(p: &PressureResult, target: f64) -> f64 {
    ((p.tensile as f64 + 0.5) / (p.shear as f64 + 0.5) / target).ln()
}

/// The residual vector of one evaluation (the table in the module doc). Its E level, the
/// mid-range of the per-pressure relative errors of E, is exactly proportional to the modulus,
/// as E is.
pub fn residuals(per: &[PressureResult], t: &Targets) -> Result<Residuals, CalibrateError> {
    let ee = relative_errors(per, t, |p| p.e_gpa, &t.e_gpa)?;
    let eq = relative_errors(per, t, |p| p.q_peak_mpa, &t.q_peak_mpa)?;
    let (lo, hi) = range(&ee);
    let (q_lo, q_hi) = range(&eq);
    let pts: Vec<(f64, f64)> = per.iter().map(|p| (p.sigma3_mpa, p.q_peak_mpa)).collect();
    let line = fit_line(&pts)
        .map_err(|e| CalibrateError::Invalid(format!("the simulated q–σ3 line: {e}")))?;
    let lr: Vec<f64> = per.iter().map(|p| ln_ratio(p, t.crack_ratio)).collect();
    let (r_lo, r_hi) = range(&lr);
    let by_sigma = |a: &&PressureResult, b: &&PressureResult| a.sigma3_mpa.total_cmp(&b.sigma3_mpa);
    let trend = match (per.iter().min_by(by_sigma), per.iter().max_by(by_sigma)) {
        (Some(a), Some(b)) => ln_ratio(b, t.crack_ratio) - ln_ratio(a, t.crack_ratio),
        _ => f64::NAN,
    };
    let dnu: Vec<f64> = per
        .iter()
        .map(|p| {
            let k = lab_index(t, p.sigma3_mpa)?;
            Ok(p.nu - t.nu_per_pressure.get(k).copied().unwrap_or(t.nu))
        })
        .collect::<Result<_, CalibrateError>>()?;
    let r = [
        0.5 * (lo + hi),
        0.5 * (q_lo + q_hi),
        line.slope / t.slope - 1.0,
        0.5 * (r_lo + r_hi),
        trend,
        median(dnu.clone()),
        largest_abs(&eq),
        largest_abs(&ee),
        r_lo,
        r_hi,
        largest_abs(&dnu),
    ];
    if r.iter().any(|x| !x.is_finite()) {
        return Err(CalibrateError::Invalid(format!(
            "residuals {r:?} are not finite (E errors {ee:?})"
        )));
    }
    Ok(r)
}

/// When the iteration stops.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tolerances {
    /// |E/E_t − 1|.
    pub e: f64,
    /// |mid-range of the per-σ3 q_peak errors| (the q_peak level).
    pub q_level: f64,
    /// |k/k_t − 1|.
    pub slope: f64,
    /// Every pressure's crack ratio in [ratio_t·lo, ratio_t·hi] ([2, 2.5] for the default 2.25).
    pub ratio_band: (f64, f64),
    /// |ν − ν_t| at every pressure (and so of the median).
    pub nu: f64,
    /// Every pressure's q_peak and E within this relative error of the lab mean at that σ3.
    pub per_pressure: f64,
}
impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            e: 0.05,
            q_level: 0.05,
            slope: 0.10,
            ratio_band: (2.0 / 2.25, 2.5 / 2.25),
            nu: 0.03,
            per_pressure: 0.05,
        }
    }
}
impl Tolerances {
    pub fn met(&self, r: &Residuals) -> bool {
        r[0].abs() <= self.e
            && r[1].abs() <= self.q_level
            && r[2].abs() <= self.slope
            && r[8] >= self.ratio_band.0.ln()
            && r[9] <= self.ratio_band.1.ln()
            && r[5].abs() <= self.nu
            && r[6] <= self.per_pressure
            && r[7] <= self.per_pressure
            && r[10] <= self.nu
    }

    /// The worst target over its tolerance: ≤ 1 exactly when [`Tolerances::met`]. The ratio's
    /// smallest and largest entries are measured from the band's centre (in ln) over half its
    /// width. The measure the steps' predictions are judged by ([`band_step`]).
    pub fn band_score(&self, r: &Residuals) -> f64 {
        let (lo, hi) = (self.ratio_band.0.ln(), self.ratio_band.1.ln());
        let (c, h) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        [
            r[0].abs() / self.e,
            r[1].abs() / self.q_level,
            r[2].abs() / self.slope,
            r[5].abs() / self.nu,
            r[6] / self.per_pressure,
            r[7] / self.per_pressure,
            r[10] / self.nu,
            (r[9] - c) / h,
            (c - r[8]) / h,
        ]
        .into_iter()
        .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Σ (r_i / tolerance_i)² over the stepped residuals and the worst q, E and ν: the measure
    /// the iteration lowers. The ratio level is measured from the band's centre (in ln) over half
    /// its width, the trend over the whole width (a trend that wide leaves no room for the level).
    pub fn scaled_norm(&self, r: &Residuals) -> f64 {
        let width = (self.ratio_band.1 / self.ratio_band.0).ln();
        let centre = (self.ratio_band.1 * self.ratio_band.0).sqrt().ln();
        let scaled = [
            r[0] / self.e,
            r[1] / self.q_level,
            r[2] / self.slope,
            (r[3] - centre) / (width / 2.0),
            r[4] / width,
            r[5] / self.nu,
            r[6] / self.per_pressure,
            r[7] / self.per_pressure,
            r[10] / self.nu,
        ];
        scaled.iter().map(|x| x * x).sum()
    }
}

/// The settings of [`solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Method {
    /// Newton steps after the design.
    pub max_iterations: usize,
    /// Perturbation of each parameter in the design: relative (×(1 + f)) for the positive ones,
    /// `absolute[j]` added for those flagged absolute.
    pub perturbation: [f64; N],
    pub absolute: [bool; N],
    /// Physical bounds of each parameter.
    pub bounds: [(f64, f64); N],
    /// Largest step of an absolute parameter (a relative one changes by at most ×2 or ÷2).
    pub max_absolute_step: f64,
    /// Residual 0 is r = c·x₀ − 1 exactly (E linear in the modulus): keep that row of J exact.
    pub exact_row0: bool,
    /// Initial and largest trust radius: the length of a step in design perturbations (each
    /// parameter over its perturbation, relative ones at the point it steps from).
    pub trust: (f64, f64),
    /// Weight of the initial Jacobian in the refits ([`fit_jacobian`]), against points of
    /// weight ≤ 1.
    pub ridge: f64,
    pub tolerances: Tolerances,
}
impl Default for Method {
    fn default() -> Self {
        Method {
            max_iterations: 4,
            perturbation: [0.2, 0.2, 0.2, 10.0, 0.4, 0.3],
            absolute: [false, false, false, true, false, false],
            bounds: [
                (1e-3, 1e4),
                (1e-3, 1e4),
                (0.3, 5.0),
                (0.0, 60.0),
                (1.0, 10.0),
                (0.05, 3.0),
            ],
            max_absolute_step: 15.0,
            exact_row0: true,
            trust: (1.0, 4.0),
            ridge: 0.05,
            tolerances: Tolerances::default(),
        }
    }
}

/// A point the method asks to evaluate: its label (`it0-base`, `it0-modulus_gpa`, ..., `it3`),
/// the iteration it belongs to, and the parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub iteration: usize,
    pub label: String,
    pub x: Vector,
}

/// One iterate of [`solve`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Iterate {
    pub iteration: usize,
    pub x: Vector,
    pub r: Residuals,
    pub converged: bool,
}

/// Where [`solve`] ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub iterates: Vec<Iterate>,
    /// The Jacobian at the last iterate (None before the design is complete).
    pub jacobian: Option<Jacobian>,
    pub converged: bool,
    /// The evaluator could not give every point (jobs emitted): the iteration is to be resumed.
    pub pending: bool,
}
impl Outcome {
    /// The best iterate: the converged one, else the one of smallest scaled residual norm.
    pub fn best(&self, tol: &Tolerances) -> Option<&Iterate> {
        if let Some(i) = self.iterates.iter().find(|i| i.converged) {
            return Some(i);
        }
        self.iterates
            .iter()
            .min_by(|a, b| tol.scaled_norm(&a.r).total_cmp(&tol.scaled_norm(&b.r)))
    }
}

/// The design of experiments at `x0`: the base point and one point per parameter perturbed.
pub fn design(x0: &Vector, m: &Method) -> Vec<Point> {
    let mut pts = vec![Point {
        iteration: 0,
        label: "it0-base".into(),
        x: *x0,
    }];
    for j in 0..N {
        let mut x = *x0;
        x[j] = if m.absolute[j] {
            x[j] + m.perturbation[j]
        } else {
            x[j] * (1.0 + m.perturbation[j])
        };
        pts.push(Point {
            iteration: 0,
            label: format!("it0-{}", Params::NAMES[j]),
            x,
        });
    }
    pts
}

/// Each parameter's unit in the scaled coordinates at `x`: its design perturbation (relative
/// ones times x, φ̄ in degrees).
fn scales(x: &Vector, m: &Method) -> Vector {
    std::array::from_fn(|k| {
        if m.absolute[k] {
            m.perturbation[k]
        } else {
            x[k].abs().max(1e-12) * m.perturbation[k]
        }
    })
}

/// The Newton step from `x` with residual `r` and Jacobian `jac`, at most `radius` long in
/// scaled parameters, clamped (see the module doc). The step is the least-squares, least-norm
/// solution in scaled parameters (each over its design perturbation: relative ones ×x, φ̄ in
/// degrees), so that no parameter moves by more than the residuals ask for because of its unit.
pub fn newton_step(x: &Vector, r: &Residuals, jac: &Jacobian, m: &Method, radius: f64) -> Vector {
    let scale = scales(x, m);
    let rv = SVector::<f64, M_STEP>::from_column_slice(&r[..M_STEP]);
    // a parameter the step would push through one of its physical bounds is held there and the
    // step solved again for the others (an active set): otherwise clamping it would throw away
    // the part of the step the others were to take in its place
    let mut held = [false; N];
    loop {
        let j =
            SMatrix::<f64, M_STEP, N>::from_fn(
                |i, k| {
                    if held[k] {
                        0.0
                    } else {
                        jac[i][k] * scale[k]
                    }
                },
            );
        let svd = j.svd(true, true);
        let eps = 1e-9 * svd.singular_values.max();
        let mut dz = svd
            .solve(&(-rv), eps)
            .unwrap_or_else(|_| SVector::<f64, N>::zeros());
        let len = dz.norm();
        if len > radius && len.is_finite() {
            dz *= radius / len;
        }
        let mut out = *x;
        let mut newly_held = false;
        for k in 0..N {
            let mut v = if held[k] {
                x[k]
            } else {
                x[k] + dz[k] * scale[k]
            };
            if m.absolute[k] {
                v = v.clamp(x[k] - m.max_absolute_step, x[k] + m.max_absolute_step);
            } else {
                v = v.clamp(x[k] / 2.0, x[k] * 2.0);
            }
            if !v.is_finite() {
                v = x[k];
            }
            let (lo, hi) = m.bounds[k];
            if !held[k] && ((v <= lo && x[k] <= lo) || (v >= hi && x[k] >= hi)) {
                // already on the bound and pushed further: hold it
                held[k] = true;
                newly_held = true;
            }
            out[k] = v.clamp(lo, hi);
        }
        if !newly_held {
            return out;
        }
    }
}

/// The parameters `x + dz·S` clamped as a step is: ×2 (÷2) for a relative parameter, ±
/// `max_absolute_step` for an absolute one, then to the physical bounds.
fn clamped(x: &Vector, dz: &SVector<f64, N>, scale: &Vector, m: &Method) -> Vector {
    std::array::from_fn(|k| {
        let mut v = x[k] + dz[k] * scale[k];
        v = if m.absolute[k] {
            v.clamp(x[k] - m.max_absolute_step, x[k] + m.max_absolute_step)
        } else {
            v.clamp(x[k] / 2.0, x[k] * 2.0)
        };
        if !v.is_finite() {
            v = x[k];
        }
        v.clamp(m.bounds[k].0, m.bounds[k].1)
    })
}

/// Below this [`Tolerances::band_score`] (every target within twice its tolerance) the
/// iteration takes [`band_step`]s and judges them by the band score.
pub const BAND_MODE: f64 = 2.0;

/// The predicted band score a [`band_step`] aims at: 0.8, a fifth of every tolerance kept for
/// the response surface's error.
pub const BAND_TARGET: f64 = 0.8;

/// The step that the response surface predicts to bring every target into its band: the
/// shortest step (in scaled parameters) whose predicted [`Tolerances::band_score`] of r + J·Δx
/// is at most [`BAND_TARGET`], or, if no step in the trust region reaches that, the one of the
/// lowest predicted score; at most `radius` long, clamped as the Newton step, the Newton step
/// among the candidates. The search is a fixed, seeded sample of 4,000 points in the region
/// (uniform directions, radii with the density of a 6-ball), then 200 refinements around the
/// best one, so it is deterministic. Where the Newton step solves the stepped levels in least
/// squares, this one looks at every target the convergence test looks at, the worst pressure's
/// q, E and ν and both ends of the ratio's band among them: the one that found the calibrated
/// scene (the Newton steps stalled with the ratio's rise with σ3 out of the band).
pub fn band_step(x: &Vector, r: &Residuals, jac: &Jacobian, m: &Method, radius: f64) -> Vector {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal, Uniform};
    let scale = scales(x, m);
    let predict = |xn: &Vector| -> f64 {
        let mut rn = *r;
        for (i, row) in jac.iter().enumerate() {
            rn[i] += (0..N).map(|k| row[k] * (xn[k] - x[k])).sum::<f64>();
        }
        m.tolerances.band_score(&rn)
    };
    let length = |xn: &Vector| -> f64 {
        (0..N)
            .map(|k| ((xn[k] - x[k]) / scale[k]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    // the order of preference: predicted inside the band with a margin (score ≤ BAND_TARGET),
    // the shortest such step; else the lowest predicted score
    let key = |xn: &Vector| -> (bool, f64) {
        let p = predict(xn);
        if p <= BAND_TARGET {
            (true, length(xn))
        } else {
            (false, p)
        }
    };
    let better = |a: (bool, f64), b: (bool, f64)| (a.0 && !b.0) || (a.0 == b.0 && a.1 < b.1);
    let newton = newton_step(x, r, jac, m, radius);
    let mut best = (key(&newton), newton);
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(0xba9d);
    let unit = Uniform::new(0.0f64, 1.0).expect("a valid range");
    let sample = |rng: &mut rand::rngs::Xoshiro256PlusPlus, len: f64| -> SVector<f64, N> {
        let d = SVector::<f64, N>::from_fn(|_, _| StandardNormal.sample(rng));
        d / d.norm().max(1e-300) * len
    };
    let r_max = if radius.is_finite() { radius } else { 4.0 };
    for _ in 0..4000 {
        let len = r_max * unit.sample(&mut rng).powf(1.0 / N as f64);
        let xn = clamped(x, &sample(&mut rng, len), &scale, m);
        let k = key(&xn);
        if better(k, best.0) {
            best = (k, xn);
        }
    }
    let mut spread = 0.25 * r_max;
    for _ in 0..200 {
        let z0 = SVector::<f64, N>::from_fn(|k, _| (best.1[k] - x[k]) / scale[k]);
        let len = spread * unit.sample(&mut rng);
        let mut z = z0 + sample(&mut rng, len);
        if z.norm() > r_max {
            z *= r_max / z.norm();
        }
        let xn = clamped(x, &z, &scale, m);
        let k = key(&xn);
        if better(k, best.0) {
            best = (k, xn);
        } else {
            spread = (spread * 0.98).max(1e-3 * r_max);
        }
    }
    best.1
}

/// The local linear response surface through the evaluated points `pts` around `pts[centre]`:
/// each row of J minimises Σ_p w_p (r_p − r_c − J·(x_p − x_c))² + λ |(J − J₀)·S|², in scaled
/// coordinates z = (x − x_c)/S (S = [`scales`] at x_c), with w_p = 1/(1 + |z_p|²/4) (the
/// response is nonlinear: far points count less) and λ = `m.ridge` towards the initial Jacobian
/// J₀ (it settles the directions the points do not span).
pub fn fit_jacobian(
    pts: &[(Vector, Residuals)],
    centre: usize,
    prior: &Jacobian,
    m: &Method,
) -> Jacobian {
    let (xc, rc) = pts[centre];
    let s = scales(&xc, m);
    let mut a = SMatrix::<f64, N, N>::identity() * m.ridge;
    let mut rhs = SMatrix::<f64, N, M>::zeros();
    for k in 0..N {
        for i in 0..M {
            rhs[(k, i)] = m.ridge * prior[i][k] * s[k];
        }
    }
    for (x, r) in pts {
        let z: SVector<f64, N> = SVector::from_fn(|k, _| (x[k] - xc[k]) / s[k]);
        let w = 1.0 / (1.0 + z.norm_squared() / 4.0);
        a += z * z.transpose() * w;
        for i in 0..M {
            let dr = r[i] - rc[i];
            for k in 0..N {
                rhs[(k, i)] += w * z[k] * dr;
            }
        }
    }
    let g = a
        .cholesky()
        .map(|c| c.solve(&rhs))
        .unwrap_or_else(|| SMatrix::<f64, N, M>::from_fn(|k, i| prior[i][k] * s[k]));
    std::array::from_fn(|i| std::array::from_fn(|k| g[(k, i)] / s[k]))
}

fn exact_row0(jac: &mut Jacobian, x: &Vector, r: &Residuals) {
    jac[0][0] = (1.0 + r[0]) / x[0];
    // E before the peak does not depend on the strengths (σ̄c, c̄/σ̄c, φ̄); κ and μ are learnt
    jac[0][1..4].fill(0.0);
}

/// Where a continued calibration starts (`--start`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Start {
    /// The earlier calibration's best point.
    pub x0: Vector,
    /// Its response surface there (the initial Jacobian of this one).
    pub jacobian: Jacobian,
    /// Its runs at this calibration's resolution (empty at another): they enter the fits.
    pub points: Vec<(Vector, Residuals)>,
}

/// The quasi-Newton iteration from `x0` (the module doc). `eval` is given a batch of points (the
/// design's N + 1, or x₀ alone when `start` is given, then one per step) and returns their
/// residuals in order, or `Ok(None)` when they are not available yet (jobs emitted): the outcome
/// is then `pending`, and calling `solve` again once they are available replays the same points
/// and goes on (the method is deterministic given the residuals).
///
/// Each step goes from the best point so far (lowest [`Tolerances::scaled_norm`]); a step that
/// is worse is recorded (its iterate is kept, and the refit learns from it) but the next step
/// starts again from the best point, with a halved trust radius.
pub fn solve<E>(
    x0: &Vector,
    m: &Method,
    start: Option<&Start>,
    mut eval: E,
) -> Result<Outcome, CalibrateError>
where
    E: FnMut(&[Point]) -> Result<Option<Vec<Residuals>>, CalibrateError>,
{
    let mut out = Outcome {
        iterates: Vec::new(),
        jacobian: None,
        converged: false,
        pending: false,
    };
    let pts = match start {
        Some(_) => vec![Point {
            iteration: 0,
            label: "it0-start".into(),
            x: *x0,
        }],
        None => design(x0, m),
    };
    let Some(rs) = eval(&pts)? else {
        out.pending = true;
        return Ok(out);
    };
    let r0 = rs[0];
    let prior: Jacobian = match start {
        Some(s) => s.jacobian,
        None => std::array::from_fn(|i| {
            std::array::from_fn(|k| (rs[k + 1][i] - r0[i]) / (pts[k + 1].x[k] - x0[k]))
        }),
    };
    let mut data: Vec<(Vector, Residuals)> = Vec::new();
    let add = |data: &mut Vec<(Vector, Residuals)>, x: Vector, r: Residuals| match data
        .iter()
        .position(|d| d.0 == x)
    {
        Some(i) => data[i].1 = r,
        None => data.push((x, r)),
    };
    for &(x, r) in start.map_or(&[][..], |s| &s.points[..]) {
        add(&mut data, x, r);
    }
    for (p, r) in pts.iter().zip(&rs) {
        add(&mut data, p.x, *r);
    }
    let refit = |data: &[(Vector, Residuals)], x: &Vector, r: &Residuals| {
        let c = data
            .iter()
            .position(|d| d.0 == *x)
            .expect("the centre is a point");
        let mut j = fit_jacobian(data, c, &prior, m);
        if m.exact_row0 {
            exact_row0(&mut j, x, r);
        }
        j
    };
    let tol = &m.tolerances;
    let (mut x, mut r) = (*x0, r0);
    let mut jac = refit(&data, &x, &r);
    let mut radius = m.trust.0;
    let conv = tol.met(&r);
    out.iterates.push(Iterate {
        iteration: 0,
        x,
        r,
        converged: conv,
    });
    out.jacobian = Some(jac);
    if conv {
        out.converged = true;
        return Ok(out);
    }
    for it in 1..=m.max_iterations {
        // near the band (every target within BAND_MODE × its tolerance) the band step and the
        // band score; farther out the Newton step on the levels and the scaled norm, which
        // lead there more surely (a minimax on a linear surface far from its validity wanders)
        let near = tol.band_score(&r) <= BAND_MODE;
        let xn = if near {
            band_step(&x, &r, &jac, m, radius)
        } else {
            newton_step(&x, &r, &jac, m, radius)
        };
        let p = Point {
            iteration: it,
            label: format!("it{it}"),
            x: xn,
        };
        let Some(rn) = eval(std::slice::from_ref(&p))? else {
            out.pending = true;
            return Ok(out);
        };
        let rn = rn[0];
        add(&mut data, xn, rn);
        let conv = tol.met(&rn);
        out.iterates.push(Iterate {
            iteration: it,
            x: xn,
            r: rn,
            converged: conv,
        });
        let better = if near {
            tol.band_score(&rn) < tol.band_score(&r)
        } else {
            tol.scaled_norm(&rn) < tol.scaled_norm(&r)
        };
        if better || conv {
            x = xn;
            r = rn;
            radius = (2.0 * radius).min(m.trust.1);
        } else {
            radius /= 2.0;
        }
        jac = refit(&data, &x, &r);
        out.jacobian = Some(jac);
        if conv {
            out.converged = true;
            break;
        }
    }
    Ok(out)
}
