//! Automatic calibration of the micro-parameters against lab cores (`demae calibrate`).
//!
//! The free parameters are a typed vector, [`Params`]: the modulus (contact and bond moduli scaled
//! together, their ratio kept), the bond tensile strength σ̄c (its std scaled with it), the
//! cohesion-to-tension ratio c̄/σ̄c (c̄'s std scaled with c̄) and the bond friction angle φ̄.
//! [`apply`] puts them into a [`Scene`].
//!
//! The targets ([`Targets`]) come from a lab file in the form of Table 1: the mean E over the
//! calibration pressures, the line of the mean q_peak against σ3 (intercept and slope, by
//! [`crate::analysis::envelope::fit_line`]) and the tensile:shear crack ratio (default 2.25, the
//! paper's 2–2.5). The residual vector ([`residuals`]) is
//! `[E/E_t − 1, b/b_t − 1, k/k_t − 1, ln(ratio/ratio_t)]`.
//!
//! The method ([`solve`]) is a quasi-Newton (Broyden) iteration:
//! 1. a one-factor design of experiments (the start point, and one run per parameter with that
//!    parameter perturbed: +20 %, φ̄ +10°) gives the initial Jacobian by finite differences, a
//!    local linear response surface;
//! 2. Newton steps `J·Δx = −r` (least squares through the SVD if J is singular), each clamped to
//!    at most ×2 (÷2) per step for the positive parameters and ±15° for φ̄, then to the physical
//!    bounds (moduli and strengths > 0, c̄/σ̄c in [0.3, 5], φ̄ in [0, 60°]);
//! 3. after each step, Broyden's rank-one update `J += (Δr − JΔx)Δxᵀ/(ΔxᵀΔx)`.
//!
//! The E row is exact: E is linear in the moduli at fixed stiffness ratios, radius multiplier and
//! pack (`calibration-notes.md`), so `∂(E/E_t − 1)/∂M = (1 + r_E)/M` and it does not depend on the
//! strengths before the peak; that row of J is set to this after every update, and the Newton step
//! alone then rescales the modulus by E_t/E. The iteration stops when every residual is within
//! its tolerance ([`Tolerances`]) or after the maximum number of steps.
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
pub const N: usize = 4;
/// A parameter or residual vector.
pub type Vector = [f64; N];
/// A Jacobian, row i = residual i, column j = parameter j.
pub type Jacobian = [[f64; N]; N];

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
}

impl Params {
    pub const NAMES: [&'static str; N] = [
        "modulus_gpa",
        "tensile_mpa",
        "cohesion_ratio",
        "friction_angle_deg",
    ];

    /// The scene's own values (no bond friction angle: φ̄ = 0, which is what τc = c̄ means).
    pub fn from_scene(scene: &Scene) -> Params {
        Params {
            modulus_gpa: scene.contact.modulus * 1e-9,
            tensile_mpa: scene.bond.tensile_strength.0 * 1e-6,
            cohesion_ratio: scene.bond.cohesion.0 / scene.bond.tensile_strength.0,
            friction_angle_deg: scene.bond.friction_angle.map_or(0.0, f64::to_degrees),
        }
    }
    pub fn to_vec(self) -> Vector {
        [
            self.modulus_gpa,
            self.tensile_mpa,
            self.cohesion_ratio,
            self.friction_angle_deg,
        ]
    }
    pub fn from_vec(v: Vector) -> Params {
        Params {
            modulus_gpa: v[0],
            tensile_mpa: v[1],
            cohesion_ratio: v[2],
            friction_angle_deg: v[3],
        }
    }
}

/// `scene` with the parameters `p`: contact and bond moduli scaled by the same factor (their
/// ratio kept), σ̄c set and its std scaled by the same factor, c̄ = ratio·σ̄c with its std scaled
/// by c̄'s factor, φ̄ set. Nothing else changes.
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

/// The residual vector of one evaluation: relative error of the mean E, of the q–σ3 line's
/// intercept and slope, and ln(crack ratio / target).
pub fn residuals(per: &[PressureResult], t: &Targets) -> Result<Vector, CalibrateError> {
    let e = per.iter().map(|p| p.e_gpa).sum::<f64>() / per.len().max(1) as f64;
    let pts: Vec<(f64, f64)> = per.iter().map(|p| (p.sigma3_mpa, p.q_peak_mpa)).collect();
    let line = fit_line(&pts)
        .map_err(|e| CalibrateError::Invalid(format!("the simulated q–σ3 line: {e}")))?;
    let r = [
        e / t.e_mean_gpa - 1.0,
        line.intercept / t.intercept_mpa - 1.0,
        line.slope / t.slope - 1.0,
        (crack_ratio(per) / t.crack_ratio).ln(),
    ];
    if r.iter().any(|x| !x.is_finite()) {
        return Err(CalibrateError::Invalid(format!(
            "residuals {r:?} are not finite (E = {e} GPa)"
        )));
    }
    Ok(r)
}

/// When the iteration stops.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tolerances {
    /// |E/E_t − 1|.
    pub e: f64,
    /// |b/b_t − 1| (the q_peak level).
    pub intercept: f64,
    /// |k/k_t − 1|.
    pub slope: f64,
    /// The crack ratio in [ratio_t·lo, ratio_t·hi] ([2, 2.5] for the default 2.25).
    pub ratio_band: (f64, f64),
}
impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            e: 0.05,
            intercept: 0.05,
            slope: 0.10,
            ratio_band: (2.0 / 2.25, 2.5 / 2.25),
        }
    }
}
impl Tolerances {
    pub fn met(&self, r: &Vector) -> bool {
        r[0].abs() <= self.e
            && r[1].abs() <= self.intercept
            && r[2].abs() <= self.slope
            && r[3] >= self.ratio_band.0.ln()
            && r[3] <= self.ratio_band.1.ln()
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
    pub tolerances: Tolerances,
}
impl Default for Method {
    fn default() -> Self {
        Method {
            max_iterations: 4,
            perturbation: [0.2, 0.2, 0.2, 10.0],
            absolute: [false, false, false, true],
            bounds: [(1e-3, 1e4), (1e-3, 1e4), (0.3, 5.0), (0.0, 60.0)],
            max_absolute_step: 15.0,
            exact_row0: true,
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
    pub r: Vector,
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
        let band = (tol.ratio_band.1 / tol.ratio_band.0).ln() / 2.0;
        let scale = [tol.e, tol.intercept, tol.slope, band];
        let norm = |r: &Vector| (0..N).map(|i| (r[i] / scale[i]).powi(2)).sum::<f64>();
        self.iterates
            .iter()
            .min_by(|a, b| norm(&a.r).total_cmp(&norm(&b.r)))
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

/// The Newton step from `x` with residual `r` and Jacobian `jac`, clamped (see the module doc).
pub fn newton_step(x: &Vector, r: &Vector, jac: &Jacobian, m: &Method) -> Vector {
    let j = SMatrix::<f64, N, N>::from_fn(|i, k| jac[i][k]);
    let rv = SVector::<f64, N>::from_column_slice(r);
    let svd = j.svd(true, true);
    let eps = 1e-12 * svd.singular_values.max();
    let dx = svd
        .solve(&(-rv), eps)
        .unwrap_or_else(|_| SVector::<f64, N>::zeros());
    let mut out = *x;
    for k in 0..N {
        let mut v = x[k] + dx[k];
        if m.absolute[k] {
            v = v.clamp(x[k] - m.max_absolute_step, x[k] + m.max_absolute_step);
        } else {
            v = v.clamp(x[k] / 2.0, x[k] * 2.0);
        }
        if !v.is_finite() {
            v = x[k];
        }
        out[k] = v.clamp(m.bounds[k].0, m.bounds[k].1);
    }
    out
}

/// Broyden's rank-one update of `jac` after the step `dx` changed the residuals by `dr`.
pub fn broyden_update(jac: &mut Jacobian, dx: &Vector, dr: &Vector) {
    let dd: f64 = dx.iter().map(|d| d * d).sum();
    if dd <= 0.0 {
        return;
    }
    for i in 0..N {
        let jdx: f64 = (0..N).map(|k| jac[i][k] * dx[k]).sum();
        let c = (dr[i] - jdx) / dd;
        for k in 0..N {
            jac[i][k] += c * dx[k];
        }
    }
}

fn exact_row0(jac: &mut Jacobian, x: &Vector, r: &Vector) {
    jac[0] = [(1.0 + r[0]) / x[0], 0.0, 0.0, 0.0];
}

/// The quasi-Newton iteration from `x0`. `eval` is given a batch of points (the design's five,
/// then one per step) and returns their residuals in order, or `Ok(None)` when they are not
/// available yet (jobs emitted): the outcome is then `pending`, and calling `solve` again once
/// they are available replays the same points and goes on (the method is deterministic given
/// the residuals).
pub fn solve<E>(x0: &Vector, m: &Method, mut eval: E) -> Result<Outcome, CalibrateError>
where
    E: FnMut(&[Point]) -> Result<Option<Vec<Vector>>, CalibrateError>,
{
    let mut out = Outcome {
        iterates: Vec::new(),
        jacobian: None,
        converged: false,
        pending: false,
    };
    let pts = design(x0, m);
    let Some(rs) = eval(&pts)? else {
        out.pending = true;
        return Ok(out);
    };
    let r0 = rs[0];
    let mut jac: Jacobian = [[0.0; N]; N];
    for k in 0..N {
        let dx = pts[k + 1].x[k] - x0[k];
        for i in 0..N {
            jac[i][k] = (rs[k + 1][i] - r0[i]) / dx;
        }
    }
    if m.exact_row0 {
        exact_row0(&mut jac, x0, &r0);
    }
    let mut x = *x0;
    let mut r = r0;
    let conv = m.tolerances.met(&r);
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
        let xn = newton_step(&x, &r, &jac, m);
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
        let dx: Vector = std::array::from_fn(|k| xn[k] - x[k]);
        let dr: Vector = std::array::from_fn(|k| rn[k] - r[k]);
        broyden_update(&mut jac, &dx, &dr);
        if m.exact_row0 {
            exact_row0(&mut jac, &xn, &rn);
        }
        x = xn;
        r = rn;
        let conv = m.tolerances.met(&r);
        out.iterates.push(Iterate {
            iteration: it,
            x,
            r,
            converged: conv,
        });
        out.jacobian = Some(jac);
        if conv {
            out.converged = true;
            break;
        }
    }
    Ok(out)
}
