//! Event location as a lab AE system does it, with the checks a lab user needs: Geiger's method
//! (iterative linearised least squares) with Levenberg–Marquardt damping from grid-search starts,
//! a robust outlier rejection, a consistency test, a second-solution search and an error limit.
//!
//! **Least squares.** Each iteration tries the damped Newton step on the full Hessian of ½Σe²
//! (JᵀJ plus the residual-curvature term Σ e_i ∇²e_i, ∇²e_i = −(I − u_i u_iᵀ)/r_i) and falls back
//! to the damped Gauss–Newton (Geiger) step when that matrix is not positive definite. Convergence:
//! an almost undamped (λ ≤ 1) step shorter than 1e-12 m, or a Gauss–Newton predicted decrease of
//! Σe² below its rounding (1e-14 relative). Starts: the local minima of the least-squares cost on
//! a 5 mm grid through the specimen (origin time eliminated analytically), the best
//! [`LocateConfig::starts`] of them (topped up with the best nodes two grid steps apart when
//! there are fewer); every converged start is kept as a candidate solution.
//!
//! **Model.** t_i = t0 + T(x, s_i): straight rays, T = |x − s_i|/v (isotropic), or, with
//! [`LocateConfig::vp_vertical_m_s`], elliptical anisotropy about the core axis (bedding normal to
//! z): T = sqrt(((x−s)² + (y−s)²)/v_h² + (z−s)²/v_z²), v_h = [`LocateConfig::vp_m_s`]. The
//! elliptical case is the isotropic one in coordinates scaled by (1, 1, v_h/v_z): it is solved
//! there and mapped back. Unknowns m = (x, y, z, t0); internally the origin time is carried as
//! τ = v_h (t0 − t_ref) \[m\] (t_ref the earliest pick) so that all unknowns have one unit.
//!
//! **Consistency.** With an a-priori pick σ ([`LocateConfig::pick_sigma_s`]), χ² = Σ r_i²/σ² of a
//! fit with n picks is tested against the χ² quantile at 0.999 for n − 4 degrees of freedom
//! ([`super::stats::chi2_quantile_999`]).
//!
//! **Outlier rejection** ([`LocateConfig::reject_outliers`], six picks or more, so that five
//! remain and the result can still be tested). When the least-squares fit is inconsistent:
//! 1. a robust fit that a bad pick cannot drag: iteratively reweighted least squares with
//!    Tukey's biweight (c = 4.685 σ at the end), started from the local minima of the L1 cost on
//!    the grid (origin time = the median) with c from the residuals' MAD there, halved stage by
//!    stage down to 4.685 σ; the picks whose residual from that fit exceeds
//!    [`LocateConfig::outlier_sigmas`] σ are dropped (never more than leave five);
//! 2. if the rest is not consistent, leave-one-out: each pick is dropped in turn and the fit of
//!    the rest with the lowest χ² is kept; repeated while six or more picks remain.
//!
//! The rest is re-located by least squares and must pass the consistency test; if no subset
//! does, the event is [`Failure::InconsistentPicks`]. With five picks an inconsistency can be
//! detected but not attributed (every four-pick subset fits exactly), so it is reported as such.
//! Rejected picks are listed in [`Location::rejected`], with the rule and the residual.
//!
//! **Second solution.** The arrival-time problem is hyperbolic: with four picks (or five) it can
//! have two solutions. A candidate other than the best, converged, further from the best than the
//! best's largest 95 % semi-axis (and 1 mm), inside the specimen within its own semi-axis, whose
//! χ² passes the test and exceeds the best's by less than χ²₁(0.999) = 10.83, makes the event
//! [`LocateStatus::Ambiguous`] (both positions are reported).
//!
//! **Covariance** (linearised, at the solution): C = σ² (Jᵀ J)⁻¹ with J the n×4 Jacobian of the
//! arrival times and σ the a-priori pick σ, or, if that is `None`, the a-posteriori
//! σ̂² = Σ r_i² / (n − 4) (needs n > 4). Valid for Gaussian, independent picks and a locally linear
//! model (true when σ·v is small against the source–sensor distances). A largest 95 % semi-axis
//! above [`LocateConfig::max_semi_axis_m`], or no covariance at all, makes the event
//! [`LocateStatus::PoorlyConstrained`].

use super::array::{SensorArray, Specimen};
use super::stats::chi2_quantile_999;
use super::travel::Hit;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use thiserror::Error;

/// A bad locator setting: names the field and the value.
#[derive(Debug, Error, PartialEq)]
pub enum LocateError {
    #[error("locator: field `{field}` = {value} must be a finite number {need}")]
    BadConfig {
        field: &'static str,
        value: f64,
        need: &'static str,
    },
}

/// χ²₃ quantile at 95 %: the spatial error ellipsoid {e : eᵀ C⁻¹ e ≤ 7.8147} holds the true
/// location with 95 % probability under the linear-Gaussian model.
pub const CHI2_3DOF_95: f64 = 7.814_727_903_251_178;
/// The confidence level of [`ErrorEllipsoid::semi_axes_m`].
pub const ELLIPSOID_CONFIDENCE: f64 = 0.95;
/// Tukey's biweight constant (95 % efficiency at the normal distribution), in pick σ.
pub const TUKEY_C: f64 = 4.685;

/// One arrival used by the locator: the sensor position \[m\] and the picked time \[s\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub sensor: Vector3<f64>,
    pub arrival_s: f64,
}

/// What a location means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LocateStatus {
    /// Converged inside the specimen (within [`LocateConfig::outside_tolerance_m`]), the picks
    /// used consistent with the pick σ, no second solution, the 95 % ellipsoid within
    /// [`LocateConfig::max_semi_axis_m`].
    Located,
    /// A second solution as consistent with the picks lies in the specimen
    /// ([`Location::alternative`]): the picks cannot tell the two apart.
    Ambiguous,
    /// The 95 % ellipsoid's largest semi-axis exceeds [`LocateConfig::max_semi_axis_m`], or no
    /// error estimate exists (singular geometry, or four picks without an a-priori σ).
    PoorlyConstrained,
    /// Converged, but outside the specimen by more than the tolerance.
    OutsideSpecimen,
    /// No usable location; [`Location::failure`] says why.
    Failed,
}

impl LocateStatus {
    /// Every status, in the order of the CSV and summary columns.
    pub const ALL: [LocateStatus; 5] = [
        LocateStatus::Located,
        LocateStatus::Ambiguous,
        LocateStatus::PoorlyConstrained,
        LocateStatus::OutsideSpecimen,
        LocateStatus::Failed,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            LocateStatus::Located => "located",
            LocateStatus::Ambiguous => "ambiguous",
            LocateStatus::PoorlyConstrained => "poorly_constrained",
            LocateStatus::OutsideSpecimen => "outside_specimen",
            LocateStatus::Failed => "failed",
        }
    }
}

/// Why a location failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Failure {
    /// Fewer than 4 picks: no location is computed.
    TooFewHits,
    /// A pick time or sensor coordinate is not a finite number.
    NonFiniteInput,
    /// The iteration did not converge; the last iterate is reported.
    DidNotConverge,
    /// No subset of the picks (down to five, or the four or five given) is consistent with the
    /// pick σ; the least-squares position of all picks is reported.
    InconsistentPicks,
}

impl Failure {
    pub fn as_str(self) -> &'static str {
        match self {
            Failure::TooFewHits => "too_few_hits",
            Failure::NonFiniteInput => "non_finite_input",
            Failure::DidNotConverge => "did_not_converge",
            Failure::InconsistentPicks => "inconsistent_picks",
        }
    }
}

/// The rule that rejected a pick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RejectRule {
    /// Its residual from the robust (Tukey) fit exceeded [`LocateConfig::outlier_sigmas`] σ.
    RobustResidual,
    /// Dropping it gave the lowest χ² of all single drops, and the rest passed the test.
    LeaveOneOut,
}

impl RejectRule {
    pub fn as_str(self) -> &'static str {
        match self {
            RejectRule::RobustResidual => "robust_residual",
            RejectRule::LeaveOneOut => "leave_one_out",
        }
    }
}

/// A pick the locator left out.
#[derive(Debug, Clone, PartialEq)]
pub struct RejectedPick {
    /// Index in the observations given to [`Locator::locate`].
    pub index: usize,
    /// The sensor id, when located from hits ([`Locator::locate_hits`]).
    pub sensor_id: Option<String>,
    /// Observed minus predicted arrival \[s\] (positive: late) against the fit that judged it.
    pub residual_s: f64,
    /// |residual| / σ.
    pub sigmas: f64,
    pub rule: RejectRule,
}

/// The pick a poorly constrained event rests on: an error of up to [`LocateConfig::blunder_s`]
/// in it would pass the consistency test and move the event by `shift_m`.
#[derive(Debug, Clone, PartialEq)]
pub struct UnguardedPick {
    /// Index in the observations given to [`Locator::locate`].
    pub index: usize,
    /// The sensor id, when located from hits.
    pub sensor_id: Option<String>,
    /// The largest shift of the position such an error causes \[m\].
    pub shift_m: f64,
}

/// The spatial error ellipsoid at [`ELLIPSOID_CONFIDENCE`] (95 %).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorEllipsoid {
    /// Semi-axes \[m\], largest first: sqrt(χ²₃(0.95) · λ_k), λ_k the eigenvalues of the 3×3
    /// spatial block of the covariance.
    pub semi_axes_m: [f64; 3],
    /// Unit axis directions (columns), in the order of `semi_axes_m`.
    pub axes: Matrix3<f64>,
}

/// A located (or not) event.
#[derive(Debug, Clone, PartialEq)]
pub struct Location {
    pub status: LocateStatus,
    /// Set exactly when `status` is [`LocateStatus::Failed`].
    pub failure: Option<Failure>,
    /// Hypocentre \[m\]; `None` when no position was computed (too few picks, non-finite input).
    pub position: Option<Vector3<f64>>,
    /// Origin time \[s\].
    pub origin_time_s: Option<f64>,
    /// RMS of the time residuals of the picks used \[s\] (0 for 4: exactly determined).
    pub rms_s: Option<f64>,
    /// Σ r²/σ² of the picks used (with an a-priori σ).
    pub chi2: Option<f64>,
    /// Covariance of (x \[m\], y \[m\], z \[m\], t0 \[s\]); `None` if singular or σ unknown.
    pub covariance: Option<Matrix4<f64>>,
    pub ellipsoid: Option<ErrorEllipsoid>,
    /// Number of picks used (given minus rejected).
    pub n_hits: usize,
    /// Number of picks given.
    pub n_picks: usize,
    /// The picks left out, in the order they were rejected.
    pub rejected: Vec<RejectedPick>,
    /// The second solution of an [`LocateStatus::Ambiguous`] event \[m\].
    pub alternative: Option<Vector3<f64>>,
    /// A poorly constrained event whose ellipsoid is small but which rests on one pick that
    /// the consistency test cannot check (see [`LocateConfig::blunder_s`]).
    pub unguarded_pick: Option<UnguardedPick>,
    /// Levenberg–Marquardt iterations of the best start.
    pub iterations: usize,
    /// The (horizontal, with anisotropy) P-wave velocity used \[m/s\] (NaN when no location was
    /// attempted).
    pub vp_m_s: f64,
    /// The vertical P-wave velocity of the elliptical model \[m/s\], if used.
    pub vp_vertical_m_s: Option<f64>,
}

impl Location {
    fn failed(n: usize, failure: Failure) -> Location {
        Location {
            status: LocateStatus::Failed,
            failure: Some(failure),
            position: None,
            origin_time_s: None,
            rms_s: None,
            chi2: None,
            covariance: None,
            ellipsoid: None,
            n_hits: n,
            n_picks: n,
            rejected: Vec::new(),
            alternative: None,
            unguarded_pick: None,
            iterations: 0,
            vp_m_s: f64::NAN,
            vp_vertical_m_s: None,
        }
    }

    /// The reason column of `located.csv`: the failure, or for an ambiguous or poorly constrained
    /// event what made it so; empty for a located one.
    pub fn reason(&self) -> String {
        match self.status {
            LocateStatus::Failed => self.failure.map(|f| f.as_str()).unwrap_or("").to_string(),
            LocateStatus::Ambiguous => "second_solution".to_string(),
            LocateStatus::PoorlyConstrained => match (&self.unguarded_pick, &self.ellipsoid) {
                (Some(u), _) => format!(
                    "unguarded_pick_{}_{:.1}_mm",
                    u.sensor_id
                        .clone()
                        .unwrap_or_else(|| format!("#{}", u.index)),
                    u.shift_m * 1e3
                ),
                (None, Some(e)) => format!("semi_axis_{:.1}_mm", e.semi_axes_m[0] * 1e3),
                (None, None) => "no_error_estimate".to_string(),
            },
            LocateStatus::OutsideSpecimen | LocateStatus::Located => String::new(),
        }
    }
}

/// Locator settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocateConfig {
    /// P-wave velocity \[m/s\]; the horizontal one when `vp_vertical_m_s` is set.
    pub vp_m_s: f64,
    /// Vertical (along the core axis) P-wave velocity \[m/s\] of an elliptically anisotropic
    /// medium (transverse isotropy with bedding normal to the axis); `None`: isotropic.
    pub vp_vertical_m_s: Option<f64>,
    pub specimen: Specimen,
    /// A-priori pick standard deviation \[s\] for the covariance and the consistency test;
    /// `None`: the covariance from the residuals, no test and no rejection.
    pub pick_sigma_s: Option<f64>,
    /// Spacing of the start grid \[m\] (default 5 mm: ~2000 nodes in the φ50×100 core).
    pub grid_step_m: f64,
    /// How many grid local minima to start Levenberg–Marquardt from (default 6).
    pub starts: usize,
    /// Iteration limit per start (default 200).
    pub max_iterations: usize,
    /// A converged location further than this outside the specimen is flagged (default 1 mm, the
    /// paper's minimum particle radius).
    pub outside_tolerance_m: f64,
    /// Reject outlying picks (default true; needs `pick_sigma_s` and six picks or more).
    pub reject_outliers: bool,
    /// Residual from the robust fit, in pick σ, beyond which a pick is rejected (default 5:
    /// a Gaussian pick exceeds it with probability 6e-7).
    pub outlier_sigmas: f64,
    /// Largest 95 % semi-axis of a located event \[m\]; beyond it the event is poorly
    /// constrained. Default 3 mm: then, under the linear-Gaussian model, a located event is more
    /// than 5 mm off with probability below 1e-4 (|e| > 5 mm needs eᵀC⁻¹e > 7.81·(5/3)² = 21.7,
    /// P(χ²₃ > 21.7) = 7.5e-5).
    pub max_semi_axis_m: f64,
    /// Blunder guard: the size \[s\] of the gross pick error to guard against (0: none). An
    /// event is poorly constrained when an error of this size in one of its picks would pass the
    /// consistency test and move it by more than `max_blunder_shift_m` (the case of a pick with
    /// little redundancy, and of every pick of a four-pick event). Larger errors are seen more
    /// easily; smaller ones (of a few σ) are the noise the ellipsoid describes, up to the
    /// test's power. Default 5 µs: an S wave
    /// picked as the P over 25 mm of this rock (25 mm × (1/1900 − 1/3200) s/m = 5.3 µs), the
    /// usual gross error of an automatic picker.
    pub blunder_s: f64,
    /// The shift \[m\] an unguarded blunder may cause in a located event (default 5 mm).
    pub max_blunder_shift_m: f64,
}

impl LocateConfig {
    /// Defaults for velocity `vp_m_s` and `specimen`.
    pub fn new(vp_m_s: f64, specimen: Specimen) -> LocateConfig {
        LocateConfig {
            vp_m_s,
            vp_vertical_m_s: None,
            specimen,
            pick_sigma_s: Some(super::travel::DEFAULT_PICK_SIGMA_S),
            grid_step_m: 5e-3,
            starts: 6,
            max_iterations: 200,
            outside_tolerance_m: 1e-3,
            reject_outliers: true,
            outlier_sigmas: 5.0,
            max_semi_axis_m: 3e-3,
            blunder_s: 5e-6,
            max_blunder_shift_m: 5e-3,
        }
    }
}

/// A locator with its start grid built once.
#[derive(Debug, Clone)]
pub struct Locator {
    pub config: LocateConfig,
    /// Grid nodes on a box lattice (index ((i·nj) + j)·nk + k); `inside` marks those in the
    /// specimen.
    grid: Vec<Vector3<f64>>,
    inside: Vec<bool>,
    dims: [usize; 3],
}

/// Convergence: an (almost undamped) step shorter than this \[m\] (1e-12 m = 1e-9 mm).
const STEP_TOL_M: f64 = 1e-12;
/// Two converged candidates closer than this \[m\] are one solution.
const SAME_SOLUTION_M: f64 = 1e-6;
/// An alternative solution must be at least this far from the best \[m\] to count.
const MIN_ALTERNATIVE_M: f64 = 1e-3;

/// What outlier rejection found: the picks kept, those rejected, the fits of the kept ones (best
/// first), and a competing consistent subset's position, if one exists.
struct Rescue {
    keep: Vec<usize>,
    rejected: Vec<RejectedPick>,
    fits: Vec<Fit>,
    rival: Option<Vector3<f64>>,
}

/// A subset tried by outlier rejection: the rejected picks with their residuals \[m\], the rule,
/// the picks kept and their fits (best first).
struct Try(Vec<(usize, f64)>, RejectRule, Vec<usize>, Vec<Fit>);

/// One least-squares solution in the solver's coordinates (scaled for anisotropy).
#[derive(Debug, Clone, Copy)]
struct Fit {
    m: Vector4<f64>,
    /// Σ e² over the picks used \[m²\].
    cost: f64,
    converged: bool,
    iterations: usize,
}

/// The picks of one event in the solver's coordinates: sensors scaled by (1, 1, v_h/v_z), data
/// d_i = v_h (t_i − t_ref) \[m\].
struct Problem {
    s: Vec<Vector3<f64>>,
    d: Vec<f64>,
    /// Scale of z: v_h / v_z (1 for isotropy).
    bz: f64,
    v: f64,
}

impl Problem {
    fn subset(&self, keep: &[usize]) -> (Vec<Vector3<f64>>, Vec<f64>) {
        (
            keep.iter().map(|&i| self.s[i]).collect(),
            keep.iter().map(|&i| self.d[i]).collect(),
        )
    }
    fn to_x(&self, m: &Vector4<f64>) -> Vector3<f64> {
        Vector3::new(m[0], m[1], m[2] / self.bz)
    }
}

fn residual(s: &Vector3<f64>, d: f64, m: &Vector4<f64>) -> f64 {
    d - m[3] - (Vector3::new(m[0], m[1], m[2]) - s).norm()
}

fn median_of(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

impl Locator {
    /// Build the locator. Invalid settings (non-finite, out of range) give an error naming the
    /// field and the value.
    pub fn new(config: LocateConfig) -> Result<Locator, LocateError> {
        let c = &config;
        let positive = [
            ("vp_m_s", c.vp_m_s),
            ("grid_step_m", c.grid_step_m),
            ("radius_m", c.specimen.radius_m),
            ("height_m", c.specimen.height_m),
            ("outlier_sigmas", c.outlier_sigmas),
            ("max_semi_axis_m", c.max_semi_axis_m),
            ("max_blunder_shift_m", c.max_blunder_shift_m),
            ("vp_vertical_m_s", c.vp_vertical_m_s.unwrap_or(1.0)),
        ];
        for (field, v) in positive {
            // max_semi_axis_m may be infinite (no limit).
            let finite = v.is_finite() || (field.starts_with("max_") && v == f64::INFINITY);
            if !finite || v <= 0.0 {
                return Err(LocateError::BadConfig {
                    field,
                    value: v,
                    need: "> 0",
                });
            }
        }
        if let Some(s) = c.pick_sigma_s {
            if !s.is_finite() || s < 0.0 {
                return Err(LocateError::BadConfig {
                    field: "pick_sigma_s",
                    value: s,
                    need: ">= 0",
                });
            }
        }
        if !c.blunder_s.is_finite() || c.blunder_s < 0.0 {
            return Err(LocateError::BadConfig {
                field: "blunder_s",
                value: c.blunder_s,
                need: ">= 0",
            });
        }
        if !c.outside_tolerance_m.is_finite() || c.outside_tolerance_m < 0.0 {
            return Err(LocateError::BadConfig {
                field: "outside_tolerance_m",
                value: c.outside_tolerance_m,
                need: ">= 0",
            });
        }
        let r = c.specimen.radius_m;
        let h = c.specimen.height_m;
        // At most 101 × 101 × 201 nodes (~1.6 M after the circle cut), whatever the step.
        let nr = (r / c.grid_step_m).ceil().clamp(1.0, 50.0) as i64;
        let nz = (h / c.grid_step_m).ceil().clamp(1.0, 200.0) as i64;
        let dr = r / nr as f64;
        let dz = h / nz as f64;
        let mut grid = Vec::new();
        let mut inside = Vec::new();
        for i in -nr..=nr {
            for j in -nr..=nr {
                let (x, y) = (i as f64 * dr, j as f64 * dr);
                let within = x * x + y * y <= r * r * (1.0 + 1e-12);
                for k in 0..=nz {
                    grid.push(Vector3::new(x, y, k as f64 * dz));
                    inside.push(within);
                }
            }
        }
        let side = (2 * nr + 1) as usize;
        Ok(Locator {
            config,
            grid,
            inside,
            dims: [side, side, (nz + 1) as usize],
        })
    }

    /// Locate one event from its observations, with the configured velocity.
    pub fn locate(&self, obs: &[Observation]) -> Location {
        self.locate_with_vp(obs, self.config.vp_m_s)
    }

    /// The pick σ in metres of travel at velocity `v`, when the test can be made.
    fn sigma_m(&self, v: f64) -> Option<f64> {
        self.config.pick_sigma_s.filter(|s| *s > 0.0).map(|s| s * v)
    }

    /// Whether a fit of `n` picks with Σe² = `cost` \[m²\] is consistent with σ \[m\].
    fn consistent(cost: f64, n: usize, sigma_m: f64) -> bool {
        n <= 4 || cost / (sigma_m * sigma_m) <= chi2_quantile_999(n - 4)
    }

    /// Locate one event with velocity `vp_m_s` instead of the configured one (a non-finite or
    /// non-positive value falls back to the configured velocity; the configured anisotropy, if
    /// any, is kept as the ratio v_z/v_h).
    fn locate_with_vp(&self, obs: &[Observation], vp_m_s: f64) -> Location {
        let n = obs.len();
        if n < 4 {
            return Location::failed(n, Failure::TooFewHits);
        }
        if obs
            .iter()
            .any(|o| !o.arrival_s.is_finite() || o.sensor.iter().any(|c| !c.is_finite()))
        {
            return Location::failed(n, Failure::NonFiniteInput);
        }
        let v = if vp_m_s.is_finite() && vp_m_s > 0.0 {
            vp_m_s
        } else {
            self.config.vp_m_s
        };
        let bz = self
            .config
            .vp_vertical_m_s
            .map(|vz| self.config.vp_m_s / vz)
            .unwrap_or(1.0);
        let t_ref = obs
            .iter()
            .map(|o| o.arrival_s)
            .fold(f64::INFINITY, f64::min);
        let pb = Problem {
            s: obs
                .iter()
                .map(|o| Vector3::new(o.sensor.x, o.sensor.y, o.sensor.z * bz))
                .collect(),
            d: obs.iter().map(|o| v * (o.arrival_s - t_ref)).collect(),
            bz,
            v,
        };
        let all: Vec<usize> = (0..n).collect();
        let mut used = all.clone();
        let mut fits = self.fits(&pb, &all);
        let mut rejected = Vec::new();
        let mut inconsistent = false;
        let mut rival = None;
        let sigma_m = self.sigma_m(v);
        if let (Some(sm), Some(best)) = (sigma_m, fits.first()) {
            if best.converged && !Self::consistent(best.cost, n, sm) {
                let rescue = if self.config.reject_outliers && n >= 6 {
                    self.reject(&pb, sm)
                } else {
                    None
                };
                match rescue {
                    Some(r) => {
                        used = r.keep;
                        rejected = r.rejected;
                        fits = r.fits;
                        rival = r.rival;
                    }
                    None => inconsistent = true,
                }
            }
        }
        let Some(best) = fits.first().copied() else {
            return Location {
                vp_m_s: v,
                ..Location::failed(n, Failure::DidNotConverge)
            };
        };
        let (cov, ell) = self.covariance(&pb, &used, &best);
        let pos = pb.to_x(&best.m);
        let nu = used.len();
        let mut loc = Location {
            status: LocateStatus::Located,
            failure: None,
            position: Some(pos),
            origin_time_s: Some(t_ref + best.m[3] / v),
            rms_s: Some((best.cost / nu as f64).sqrt() / v),
            chi2: sigma_m.map(|sm| best.cost / (sm * sm)),
            covariance: cov,
            ellipsoid: ell,
            n_hits: nu,
            n_picks: n,
            rejected,
            alternative: None,
            unguarded_pick: None,
            iterations: best.iterations,
            vp_m_s: v,
            vp_vertical_m_s: self
                .config
                .vp_vertical_m_s
                .map(|vz| vz * v / self.config.vp_m_s),
        };
        let semi = ell.map(|e| e.semi_axes_m[0]);
        let spec = &self.config.specimen;
        if !best.converged {
            loc.status = LocateStatus::Failed;
            loc.failure = Some(Failure::DidNotConverge);
        } else if inconsistent {
            loc.status = LocateStatus::Failed;
            loc.failure = Some(Failure::InconsistentPicks);
        } else if !spec.contains(&pos, self.config.outside_tolerance_m) {
            loc.status = LocateStatus::OutsideSpecimen;
        } else if let Some(alt) =
            rival.or_else(|| self.alternative(&pb, &used, &fits, semi, sigma_m))
        {
            loc.status = LocateStatus::Ambiguous;
            loc.alternative = Some(alt);
        } else if semi.is_none_or(|s| s > self.config.max_semi_axis_m) {
            loc.status = LocateStatus::PoorlyConstrained;
        } else if let Some((k, shift)) = sigma_m
            .filter(|_| self.config.blunder_s > 0.0)
            .and_then(|sm| self.blunder_shift(&pb, &used, &best, sm, self.config.blunder_s * v))
            .filter(|r| r.1 > self.config.max_blunder_shift_m)
        {
            loc.status = LocateStatus::PoorlyConstrained;
            loc.unguarded_pick = Some(UnguardedPick {
                index: used[k],
                sensor_id: None,
                shift_m: shift,
            });
        }
        loc
    }

    /// A second solution among the candidates `fits` (best first) of the picks `used`: see the
    /// module documentation for the rule.
    fn alternative(
        &self,
        pb: &Problem,
        used: &[usize],
        fits: &[Fit],
        best_semi: Option<f64>,
        sigma_m: Option<f64>,
    ) -> Option<Vector3<f64>> {
        let best = fits.first()?;
        let x0 = pb.to_x(&best.m);
        let n = used.len();
        let apart = best_semi.unwrap_or(0.0).max(MIN_ALTERNATIVE_M);
        for f in fits.iter().skip(1).filter(|f| f.converged) {
            let x = pb.to_x(&f.m);
            if (x - x0).norm() <= apart {
                continue;
            }
            let as_good = match sigma_m {
                Some(sm) => {
                    Self::consistent(f.cost, n, sm)
                        && (f.cost - best.cost) / (sm * sm) <= chi2_quantile_999(1)
                }
                // Without σ: as good as the best to rounding (four exact picks).
                None => f.cost <= best.cost + 1e-18,
            };
            if !as_good {
                continue;
            }
            let (_, ell) = self.covariance(pb, used, f);
            let margin = self.config.outside_tolerance_m + ell.map_or(0.0, |e| e.semi_axes_m[0]);
            if self.config.specimen.contains(&x, margin) {
                return Some(x);
            }
        }
        None
    }

    /// Outlier rejection on an inconsistent event of six or more picks. The subsets tried: the
    /// one the robust rule leaves, and each leave-one-out subset; the consistent ones compete:
    /// fewest rejections first, then the lowest χ². If none is consistent and seven or more picks
    /// remain, the best leave-one-out subset is taken and the search repeats on it. Returns the
    /// picks kept, the rejected ones, the fits of the kept ones (best first), and the position
    /// of a competing consistent subset that the picks cannot tell from the chosen one (see
    /// [`Locator::alternative`] for "cannot tell").
    fn reject(&self, pb: &Problem, sigma_m: f64) -> Option<Rescue> {
        let n = pb.s.len();
        let record = |i: usize, e: f64, rule| RejectedPick {
            index: i,
            sensor_id: None,
            residual_s: e / pb.v,
            sigmas: e.abs() / sigma_m,
            rule,
        };
        let mut keep: Vec<usize> = (0..n).collect();
        let mut rej: Vec<RejectedPick> = Vec::new();
        let robust = self.robust_fit(pb, sigma_m);
        while keep.len() >= 6 {
            let mut tries: Vec<Try> = Vec::new();
            if let (Some(m), true) = (robust, rej.is_empty()) {
                let mut flagged: Vec<(usize, f64)> = keep
                    .iter()
                    .map(|&i| (i, residual(&pb.s[i], pb.d[i], &m)))
                    .filter(|(_, e)| e.abs() > self.config.outlier_sigmas * sigma_m)
                    .collect();
                flagged.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
                flagged.truncate(keep.len() - 5);
                if !flagged.is_empty() {
                    let rest: Vec<usize> = keep
                        .iter()
                        .copied()
                        .filter(|i| flagged.iter().all(|f| f.0 != *i))
                        .collect();
                    let fits = self.fits(pb, &rest);
                    tries.push(Try(flagged, RejectRule::RobustResidual, rest, fits));
                }
            }
            for k in 0..keep.len() {
                let mut rest = keep.clone();
                let i = rest.remove(k);
                let fits = self.fits(pb, &rest);
                let e = fits
                    .first()
                    .map_or(f64::NAN, |f| residual(&pb.s[i], pb.d[i], &f.m));
                if tries.iter().any(|t| t.2 == rest) {
                    continue; // the robust rule already tried this subset
                }
                tries.push(Try(vec![(i, e)], RejectRule::LeaveOneOut, rest, fits));
            }
            tries.retain(|t| t.3.first().is_some_and(|f| f.converged));
            let ok = |t: &Try| Self::consistent(t.3[0].cost, t.2.len(), sigma_m);
            let order = |a: &Try, b: &Try| {
                a.0.len()
                    .cmp(&b.0.len())
                    .then(a.3[0].cost.total_cmp(&b.3[0].cost))
            };
            let mut passing: Vec<_> = tries.iter().filter(|t| ok(t)).collect();
            passing.sort_by(|a, b| order(a, b));
            if let Some(&chosen) = passing.first() {
                let (_, ell) = self.covariance(pb, &chosen.2, &chosen.3[0]);
                let x0 = pb.to_x(&chosen.3[0].m);
                let apart = ell.map_or(0.0, |e| e.semi_axes_m[0]).max(MIN_ALTERNATIVE_M);
                let chi0 = chosen.3[0].cost / (sigma_m * sigma_m);
                // a rival subset counts only where it could be: in the specimen (within its own
                // semi-axis), as for the second solution of [`Locator::alternative`]
                let rival = passing.iter().skip(1).find_map(|t| {
                    let x = pb.to_x(&t.3[0].m);
                    let close = t.3[0].cost / (sigma_m * sigma_m) - chi0 <= chi2_quantile_999(1);
                    if (x - x0).norm() <= apart || !close {
                        return None;
                    }
                    let (_, ell) = self.covariance(pb, &t.2, &t.3[0]);
                    let margin =
                        self.config.outside_tolerance_m + ell.map_or(0.0, |e| e.semi_axes_m[0]);
                    self.config.specimen.contains(&x, margin).then_some(x)
                });
                rej.extend(chosen.0.iter().map(|&(i, e)| record(i, e, chosen.1)));
                return Some(Rescue {
                    keep: chosen.2.clone(),
                    rejected: rej,
                    fits: chosen.3.clone(),
                    rival,
                });
            }
            // None consistent: drop the best single pick and go on while seven or more remain.
            let best = tries
                .into_iter()
                .filter(|t| t.1 == RejectRule::LeaveOneOut)
                .min_by(|a, b| a.3[0].cost.total_cmp(&b.3[0].cost))?;
            if best.2.len() < 6 {
                return None;
            }
            rej.extend(
                best.0
                    .iter()
                    .map(|&(i, e)| record(i, e, RejectRule::LeaveOneOut)),
            );
            keep = best.2;
        }
        None
    }

    /// Least-squares cost on the grid (τ eliminated: the mean), or the L1 cost (τ the median)
    /// when `l1`; NaN outside the specimen.
    fn grid_costs(&self, s: &[Vector3<f64>], d: &[f64], bz: f64, l1: bool) -> Vec<f64> {
        let n = s.len();
        let mut e = vec![0.0; n];
        self.grid
            .iter()
            .zip(&self.inside)
            .map(|(g, &inside)| {
                if !inside {
                    return f64::NAN;
                }
                let gy = Vector3::new(g.x, g.y, g.z * bz);
                for i in 0..n {
                    e[i] = d[i] - (gy - s[i]).norm();
                }
                if l1 {
                    let mut sorted = e.clone();
                    let tau = median_of(&mut sorted);
                    e.iter().map(|x| (x - tau).abs()).sum()
                } else {
                    let mean = e.iter().sum::<f64>() / n as f64;
                    e.iter().map(|x| (x - mean) * (x - mean)).sum()
                }
            })
            .collect()
    }

    /// The grid's local minima of `cost` (no inside neighbour of the 26 strictly lower), best
    /// first, at most `k`, topped up to `k` with the best nodes two grid steps apart; as
    /// positions in the solver's coordinates.
    fn local_minima(&self, cost: &[f64], bz: f64, k: usize) -> Vec<Vector3<f64>> {
        let [ni, nj, nk] = self.dims;
        let idx = |i: usize, j: usize, l: usize| (i * nj + j) * nk + l;
        let mut minima: Vec<(f64, usize)> = Vec::new();
        for i in 0..ni {
            for j in 0..nj {
                for l in 0..nk {
                    let c = cost[idx(i, j, l)];
                    if !c.is_finite() {
                        continue;
                    }
                    let mut lowest = true;
                    'n: for di in -1i64..=1 {
                        for dj in -1i64..=1 {
                            for dl in -1i64..=1 {
                                let (a, b, e) = (i as i64 + di, j as i64 + dj, l as i64 + dl);
                                if a < 0 || b < 0 || e < 0 {
                                    continue;
                                }
                                let (a, b, e) = (a as usize, b as usize, e as usize);
                                if a >= ni || b >= nj || e >= nk {
                                    continue;
                                }
                                if cost[idx(a, b, e)] < c {
                                    lowest = false;
                                    break 'n;
                                }
                            }
                        }
                    }
                    if lowest {
                        minima.push((c, idx(i, j, l)));
                    }
                }
            }
        }
        minima.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut chosen: Vec<usize> = minima.iter().take(k.max(1)).map(|m| m.1).collect();
        if chosen.len() < k {
            // Fewer minima than starts: add the best other nodes at least two grid steps from
            // every chosen one (a second start where the first one's iteration creeps).
            let mut order: Vec<usize> = (0..cost.len()).filter(|&i| cost[i].is_finite()).collect();
            order.sort_by(|&a, &b| cost[a].total_cmp(&cost[b]));
            let far = 2.0 * self.config.grid_step_m;
            for gi in order {
                if chosen.len() >= k {
                    break;
                }
                if chosen
                    .iter()
                    .all(|&c| (self.grid[c] - self.grid[gi]).norm() > far)
                {
                    chosen.push(gi);
                }
            }
        }
        chosen
            .iter()
            .map(|&gi| {
                let g = self.grid[gi];
                Vector3::new(g.x, g.y, g.z * bz)
            })
            .collect()
    }

    /// Least-squares solutions of the picks `keep` from the grid's local minima: distinct
    /// candidates, converged ones first, then by cost.
    fn fits(&self, pb: &Problem, keep: &[usize]) -> Vec<Fit> {
        let (s, d) = pb.subset(keep);
        let n = s.len();
        let costs = self.grid_costs(&s, &d, pb.bz, false);
        let w = vec![1.0; n];
        let mut out: Vec<Fit> = Vec::new();
        for y0 in self.local_minima(&costs, pb.bz, self.config.starts) {
            let tau0 = (0..n).map(|i| d[i] - (y0 - s[i]).norm()).sum::<f64>() / n as f64;
            let (m, cost, converged, iterations) =
                self.lm(&s, &d, &w, Vector4::new(y0.x, y0.y, y0.z, tau0));
            if !m.iter().all(|v| v.is_finite()) {
                continue;
            }
            let x = pb.to_x(&m);
            if out
                .iter()
                .any(|f| f.converged == converged && (pb.to_x(&f.m) - x).norm() < SAME_SOLUTION_M)
            {
                continue;
            }
            out.push(Fit {
                m,
                cost,
                converged,
                iterations,
            });
        }
        out.sort_by(|a, b| {
            b.converged
                .cmp(&a.converged)
                .then(a.cost.total_cmp(&b.cost))
        });
        out
    }

    /// The robust fit of all picks (see the module documentation): Tukey-weighted least squares
    /// from the L1 grid minima, c halved from the MAD scale down to 4.685 σ. Returns the fit with
    /// the lowest final Tukey objective.
    fn robust_fit(&self, pb: &Problem, sigma_m: f64) -> Option<Vector4<f64>> {
        let (s, d) = (&pb.s, &pb.d);
        let n = s.len();
        let c_min = TUKEY_C * sigma_m;
        let costs = self.grid_costs(s, d, pb.bz, true);
        let tukey_w = |e: f64, c: f64| {
            let u = e / c;
            if u.abs() < 1.0 {
                (1.0 - u * u) * (1.0 - u * u)
            } else {
                0.0
            }
        };
        let rho = |e: f64, c: f64| {
            let u = (e / c).clamp(-1.0, 1.0);
            1.0 - (1.0 - u * u).powi(3)
        };
        let mut best: Option<(f64, Vector4<f64>)> = None;
        for y0 in self.local_minima(&costs, pb.bz, self.config.starts) {
            let mut e: Vec<f64> = (0..n).map(|i| d[i] - (y0 - s[i]).norm()).collect();
            let tau0 = median_of(&mut e.clone());
            let mut m = Vector4::new(y0.x, y0.y, y0.z, tau0);
            for (i, ei) in e.iter_mut().enumerate() {
                *ei = residual(&s[i], d[i], &m);
            }
            let mut abs: Vec<f64> = e.iter().map(|x| x.abs()).collect();
            let mad = median_of(&mut abs);
            let mut c = (TUKEY_C * 1.4826 * mad).max(c_min);
            loop {
                for _ in 0..10 {
                    let w: Vec<f64> = (0..n)
                        .map(|i| tukey_w(residual(&s[i], d[i], &m), c))
                        .collect();
                    if w.iter().filter(|x| **x > 0.0).count() < 4 {
                        break;
                    }
                    let (m2, _, _, _) = self.lm(s, d, &w, m);
                    if !m2.iter().all(|v| v.is_finite()) {
                        break;
                    }
                    let moved = (m2 - m).norm();
                    m = m2;
                    if moved < 1e-9 {
                        break;
                    }
                }
                if c <= c_min {
                    break;
                }
                c = (c * 0.5).max(c_min);
            }
            let obj: f64 = (0..n).map(|i| rho(residual(&s[i], d[i], &m), c_min)).sum();
            if best.is_none_or(|b| obj < b.0) {
                best = Some((obj, m));
            }
        }
        best.map(|b| b.1)
    }

    /// The blunder guard (external reliability, after Baarda 1968) of the fit `f` of the picks
    /// `keep`: a bias b in pick i adds about r_i b²/σ² to χ² (r_i = 1 − h_ii, its redundancy
    /// number), so a blunder of `blunder_m` is seen with 99 % power when
    /// sqrt(r_i) b/σ > sqrt(q) + 2.33, q the test's quantile, and may go unseen otherwise
    /// (always, for four picks); it then shifts the position by
    /// |[(JᵀJ)⁻¹ J_iᵀ]_xyz| b. Returns the unseen pick (position in `keep`) with the largest
    /// shift, and that shift \[m\]; `None` when every pick's blunder would be seen.
    fn blunder_shift(
        &self,
        pb: &Problem,
        keep: &[usize],
        f: &Fit,
        sigma_m: f64,
        blunder_m: f64,
    ) -> Option<(usize, f64)> {
        let n = keep.len();
        let q = if n > 4 { chi2_quantile_999(n - 4) } else { 0.0 };
        let y = Vector3::new(f.m[0], f.m[1], f.m[2]);
        let rows: Vec<Vector4<f64>> = keep
            .iter()
            .map(|&i| {
                let diff = y - pb.s[i];
                let r = diff.norm().max(1e-12);
                Vector4::new(diff.x / r, diff.y / r, diff.z / r, 1.0)
            })
            .collect();
        let jtj: Matrix4<f64> = rows.iter().map(|r| r * r.transpose()).sum();
        let inv = jtj.try_inverse()?;
        let mut worst: Option<(usize, f64)> = None;
        for (k, row) in rows.iter().enumerate() {
            let g = inv * row; // ∂m/∂d_k
            let red = (1.0 - row.dot(&g)).max(0.0);
            // Seen with 99 % power: the noncentrality sqrt(r_i) b/σ must exceed the test's
            // threshold sqrt(q) by z(0.99) = 2.33 (Baarda's δ0 construction).
            if red.sqrt() * blunder_m > (q.sqrt() + 2.33) * sigma_m && n > 4 {
                continue; // a blunder of this size (or more) in this pick is detected
            }
            let shift = Vector3::new(g[0], g[1], g[2] / pb.bz).norm() * blunder_m;
            if worst.is_none_or(|w| shift > w.1) {
                worst = Some((k, shift));
            }
        }
        worst
    }

    /// Covariance in (x, y, z, t0) and its ellipsoid for the fit `f` of the picks `keep`.
    fn covariance(
        &self,
        pb: &Problem,
        keep: &[usize],
        f: &Fit,
    ) -> (Option<Matrix4<f64>>, Option<ErrorEllipsoid>) {
        let v = pb.v;
        let y = Vector3::new(f.m[0], f.m[1], f.m[2]);
        // Rows in the solver's coordinates and in metres of travel, (u, 1) for (y, τ): all of
        // order one, so that the conditioning test below means something.
        let mut jtj = Matrix4::zeros();
        for &i in keep {
            let diff = y - pb.s[i];
            let r = diff.norm().max(1e-12);
            let row = Vector4::new(diff.x / r, diff.y / r, diff.z / r, 1.0);
            jtj += row * row.transpose();
        }
        // A (near-)singular geometry has no error estimate: an inverse of a matrix with
        // condition number above 1e10 is rounding noise (f64 leaves ~6 digits there), and
        // can even come out indefinite, which would read as a zero error.
        let eig = jtj.symmetric_eigen().eigenvalues;
        let (lo, hi) = eig
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &e| (l.min(e), h.max(e)));
        if lo.is_nan() || lo <= 1e-10 * hi {
            return (None, None);
        }
        let n = keep.len();
        let sigma2 = match self.config.pick_sigma_s {
            Some(sg) if sg > 0.0 => Some(sg * sg),
            Some(_) | None if n > 4 => Some(f.cost / (v * v) / (n as f64 - 4.0)),
            _ => None,
        };
        // (y, τ) in metres to (x [m], t0 [s]): x = diag(1, 1, 1/bz) y, t0 = τ/v; the σ² is in s²,
        // so the metre-unit inverse takes v² (C = σ² v² D (JᵀJ)⁻¹ D, D = diag(1, 1, 1/bz, 1/v)).
        let dm = Matrix4::from_diagonal(&Vector4::new(v, v, v / pb.bz, 1.0));
        let cov = sigma2.and_then(|s2| jtj.try_inverse().map(|inv| dm * inv * dm * s2));
        let ell = cov.as_ref().and_then(ellipsoid_of);
        (cov, ell)
    }

    /// Levenberg–Marquardt on m = (y, τ) minimising Σ w_i ρ_i², ρ_i = d_i − τ − |y − s_i|.
    /// Returns (m, Σρ² unweighted, converged, iterations).
    fn lm(
        &self,
        s: &[Vector3<f64>],
        d: &[f64],
        w: &[f64],
        mut m: Vector4<f64>,
    ) -> (Vector4<f64>, f64, bool, usize) {
        let wcost = |m: &Vector4<f64>| -> f64 {
            s.iter()
                .zip(d)
                .zip(w)
                .map(|((si, di), wi)| {
                    let e = residual(si, *di, m);
                    wi * e * e
                })
                .sum()
        };
        let plain = |m: &Vector4<f64>| -> f64 {
            s.iter()
                .zip(d)
                .map(|(si, di)| residual(si, *di, m).powi(2))
                .sum()
        };
        let mut cost = wcost(&m);
        let mut lambda = 1e-3;
        for it in 1..=self.config.max_iterations {
            let x = Vector3::new(m[0], m[1], m[2]);
            let mut a = Matrix4::zeros();
            let mut g = Vector4::zeros();
            // Second-order part of the Hessian of ½Σwe²: Σ w_i e_i ∇²e_i, ∇²e_i = −(I − u uᵀ)/r_i.
            let mut second = Matrix4::zeros();
            for ((si, di), wi) in s.iter().zip(d).zip(w) {
                let diff = x - si;
                let r = diff.norm().max(1e-12);
                let u = diff / r;
                let row = Vector4::new(u.x, u.y, u.z, 1.0);
                let e = di - m[3] - r;
                a += row * row.transpose() * *wi;
                g += row * (e * wi);
                let p = (Matrix3::identity() - u * u.transpose()) * (-e * wi / r);
                let mut block = second.fixed_view_mut::<3, 3>(0, 0);
                block += p;
            }
            let full = a + second;
            // Stop when the Gauss–Newton model predicts a decrease of Σe² below its rounding
            // (gᵀ (JᵀJ)⁻¹ g is that predicted decrease; 1e-14 relative, 1e-32 m² absolute for
            // exact data): further steps cannot be told apart from noise in the cost.
            if let Some(gn) = a.lu().solve(&g) {
                if g.dot(&gn) <= 1e-14 * cost + 1e-32 {
                    return (m, plain(&m), true, it);
                }
            }
            loop {
                // Newton step on the full Hessian when the damped matrix is positive definite
                // (quadratic convergence also for large residuals, where Gauss–Newton creeps),
                // otherwise the damped Gauss–Newton step.
                let mut damped_full = full;
                let mut damped = a;
                for k in 0..4 {
                    damped_full[(k, k)] += lambda * a[(k, k)].max(1e-12);
                    damped[(k, k)] += lambda * a[(k, k)].max(1e-12);
                }
                let step = match damped_full.cholesky() {
                    Some(ch) => Some(ch.solve(&g)),
                    None => damped.lu().solve(&g),
                };
                let Some(step) = step else {
                    lambda *= 10.0;
                    if lambda > 1e12 {
                        return (m, plain(&m), false, it);
                    }
                    continue;
                };
                let trial = m + step;
                let tcost = wcost(&trial);
                // A short step means convergence only if it is (almost) undamped; a heavily
                // damped step is short because of the damping.
                let small = step.norm() < STEP_TOL_M && lambda <= 1.0;
                if tcost <= cost {
                    m = trial;
                    cost = tcost;
                    lambda = (lambda / 10.0).max(1e-12);
                    if small {
                        return (m, plain(&m), true, it);
                    }
                    break;
                }
                if small {
                    // At the minimum to rounding: the undamped step no longer lowers the cost.
                    return (m, plain(&m), true, it);
                }
                lambda *= 10.0;
                if lambda > 1e12 {
                    return (m, plain(&m), false, it);
                }
            }
        }
        (m, plain(&m), false, self.config.max_iterations)
    }

    /// Locate one event from its hits: only hits with `recorded == true` whose sensor id is in
    /// `array` are used (a hit at an unknown sensor is skipped; the picks parser rejects those).
    pub fn locate_hits(&self, hits: &[Hit], array: &SensorArray) -> Location {
        self.locate_hits_with_vp(hits, array, self.config.vp_m_s)
    }

    /// [`Locator::locate_hits`] with velocity `vp_m_s`; rejected picks carry their sensor id.
    pub fn locate_hits_with_vp(&self, hits: &[Hit], array: &SensorArray, vp_m_s: f64) -> Location {
        let used: Vec<(&str, Observation)> = hits
            .iter()
            .filter(|h| h.recorded)
            .filter_map(|h| {
                array.index_of(&h.sensor_id).map(|i| {
                    (
                        h.sensor_id.as_str(),
                        Observation {
                            sensor: array.sensors[i].position,
                            arrival_s: h.arrival_s,
                        },
                    )
                })
            })
            .collect();
        let obs: Vec<Observation> = used.iter().map(|u| u.1).collect();
        let mut loc = self.locate_with_vp(&obs, vp_m_s);
        for r in &mut loc.rejected {
            r.sensor_id = Some(used[r.index].0.to_string());
        }
        if let Some(u) = &mut loc.unguarded_pick {
            u.sensor_id = Some(used[u.index].0.to_string());
        }
        loc
    }
}

/// The 95 % spatial error ellipsoid of a (x, y, z, t0) covariance.
pub fn ellipsoid_of(cov: &Matrix4<f64>) -> Option<ErrorEllipsoid> {
    let c3: Matrix3<f64> = cov.fixed_view::<3, 3>(0, 0).into_owned();
    if c3.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let eig = c3.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let mut semi = [0.0; 3];
    let mut axes = Matrix3::zeros();
    for (k, &i) in idx.iter().enumerate() {
        semi[k] = (CHI2_3DOF_95 * eig.eigenvalues[i].max(0.0)).sqrt();
        axes.set_column(k, &eig.eigenvectors.column(i));
    }
    Some(ErrorEllipsoid {
        semi_axes_m: semi,
        axes,
    })
}
