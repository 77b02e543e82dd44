//! Event location: Geiger's method (iterative linearised least squares) with Levenberg–Marquardt
//! damping, started from a coarse grid search over the specimen.
//!
//! Each iteration tries the damped Newton step on the full Hessian of ½Σe² (JᵀJ plus the
//! residual-curvature term Σ e_i ∇²e_i, ∇²e_i = −(I − u_i u_iᵀ)/r_i) and falls back to the damped
//! Gauss–Newton (Geiger) step when that matrix is not positive definite. Plain Gauss–Newton
//! converges only linearly when the residuals are large against the curvature, which happens for
//! noisy picks of sources near the surface and the ends of the core.
//!
//! Convergence: an almost undamped (λ ≤ 1) step shorter than 1e-12 m, or a Gauss–Newton predicted
//! decrease of Σe² below its rounding (1e-14 relative). Otherwise, after `max_iterations` or when
//! the damping exceeds 1e12, the status is [`LocateStatus::DidNotConverge`]. Several starts (the
//! best grid nodes at least two grid steps apart) are run and the lowest converged cost wins.
//!
//! Model: t_i = t0 + |x − s_i| / v for the hits i = 1..n at sensors s_i, with a known, constant
//! P-wave velocity v. Unknowns m = (x, y, z, t0). Least squares minimises Σ (t_obs,i − t_i(m))².
//!
//! Internally the origin time is carried as τ = v·(t0 − t_ref) \[m\] (t_ref the earliest pick) so
//! that all four unknowns have the same unit and the normal equations are well scaled.
//!
//! Covariance (linearised, at the solution): C = σ² (Jᵀ J)⁻¹ with J the n×4 Jacobian of the
//! arrival times, ∂t_i/∂x = (x − s_i)/(v |x − s_i|), ∂t_i/∂t0 = 1, and σ the a-priori pick
//! standard deviation ([`LocateConfig::pick_sigma_s`]), or, if that is `None`, the a-posteriori
//! σ̂² = Σ r_i² / (n − 4) (needs n > 4). Valid for Gaussian, independent picks and a locally linear
//! model (true when σ·v is small against the source–sensor distances).

use super::array::{SensorArray, Specimen};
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

/// One arrival used by the locator: the sensor position \[m\] and the picked time \[s\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub sensor: Vector3<f64>,
    pub arrival_s: f64,
}

/// Outcome of locating one event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LocateStatus {
    /// Converged, inside the specimen (within [`LocateConfig::outside_tolerance_m`]).
    Located,
    /// Fewer than 4 hits: no location is computed.
    TooFewHits,
    /// The iteration did not converge; the last iterate is reported.
    DidNotConverge,
    /// Converged, but outside the specimen by more than the tolerance.
    OutsideSpecimen,
}

impl LocateStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            LocateStatus::Located => "located",
            LocateStatus::TooFewHits => "too_few_hits",
            LocateStatus::DidNotConverge => "did_not_converge",
            LocateStatus::OutsideSpecimen => "outside_specimen",
        }
    }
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
    /// Hypocentre \[m\]; `None` only for [`LocateStatus::TooFewHits`].
    pub position: Option<Vector3<f64>>,
    /// Origin time \[s\].
    pub origin_time_s: Option<f64>,
    /// RMS of the time residuals \[s\] (0 for 4 hits: the system is exactly determined).
    pub rms_s: Option<f64>,
    /// Covariance of (x \[m\], y \[m\], z \[m\], t0 \[s\]); `None` if singular or σ unknown.
    pub covariance: Option<Matrix4<f64>>,
    pub ellipsoid: Option<ErrorEllipsoid>,
    /// Number of hits used.
    pub n_hits: usize,
    /// Levenberg–Marquardt iterations of the best start.
    pub iterations: usize,
    /// The P-wave velocity used \[m/s\] (NaN when no location was attempted).
    pub vp_m_s: f64,
}

impl Location {
    fn too_few(n: usize) -> Location {
        Location {
            status: LocateStatus::TooFewHits,
            position: None,
            origin_time_s: None,
            rms_s: None,
            covariance: None,
            ellipsoid: None,
            n_hits: n,
            iterations: 0,
            vp_m_s: f64::NAN,
        }
    }
}

/// Locator settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocateConfig {
    /// P-wave velocity \[m/s\].
    pub vp_m_s: f64,
    pub specimen: Specimen,
    /// A-priori pick standard deviation \[s\] for the covariance; `None`: use the residuals.
    pub pick_sigma_s: Option<f64>,
    /// Spacing of the start grid \[m\] (default 5 mm: ~2000 nodes in the φ50×100 core).
    pub grid_step_m: f64,
    /// How many of the best grid nodes to start Levenberg–Marquardt from (default 3).
    pub starts: usize,
    /// Iteration limit per start (default 200).
    pub max_iterations: usize,
    /// A converged location further than this outside the specimen is flagged (default 1 mm, the
    /// paper's minimum particle radius).
    pub outside_tolerance_m: f64,
}

impl LocateConfig {
    /// Defaults for velocity `vp_m_s` and `specimen`.
    pub fn new(vp_m_s: f64, specimen: Specimen) -> LocateConfig {
        LocateConfig {
            vp_m_s,
            specimen,
            pick_sigma_s: Some(super::travel::DEFAULT_PICK_SIGMA_S),
            grid_step_m: 5e-3,
            starts: 3,
            max_iterations: 200,
            outside_tolerance_m: 1e-3,
        }
    }
}

/// A locator with its start grid built once.
#[derive(Debug, Clone)]
pub struct Locator {
    pub config: LocateConfig,
    grid: Vec<Vector3<f64>>,
}

/// Convergence: an (almost undamped) step shorter than this \[m\] (1e-12 m = 1e-9 mm).
const STEP_TOL_M: f64 = 1e-12;

impl Locator {
    /// Build the locator. Invalid settings (non-finite, out of range) give an error naming the
    /// field and the value.
    pub fn new(config: LocateConfig) -> Result<Locator, LocateError> {
        let c = &config;
        for (field, v) in [
            ("vp_m_s", c.vp_m_s),
            ("grid_step_m", c.grid_step_m),
            ("radius_m", c.specimen.radius_m),
            ("height_m", c.specimen.height_m),
        ] {
            if !v.is_finite() || v <= 0.0 {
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
        for i in -nr..=nr {
            for j in -nr..=nr {
                let (x, y) = (i as f64 * dr, j as f64 * dr);
                if x * x + y * y > r * r * (1.0 + 1e-12) {
                    continue;
                }
                for k in 0..=nz {
                    grid.push(Vector3::new(x, y, k as f64 * dz));
                }
            }
        }
        Ok(Locator { config, grid })
    }

    /// Locate one event from its observations, with the configured velocity.
    pub fn locate(&self, obs: &[Observation]) -> Location {
        self.locate_with_vp(obs, self.config.vp_m_s)
    }

    /// Locate one event with velocity `vp_m_s` instead of the configured one (a non-finite or
    /// non-positive value falls back to the configured velocity).
    fn locate_with_vp(&self, obs: &[Observation], vp_m_s: f64) -> Location {
        let n = obs.len();
        if n < 4 {
            return Location::too_few(n);
        }
        if obs
            .iter()
            .any(|o| !o.arrival_s.is_finite() || o.sensor.iter().any(|c| !c.is_finite()))
        {
            // Non-finite input cannot be located; report it without a number.
            return Location {
                status: LocateStatus::DidNotConverge,
                ..Location::too_few(n)
            };
        }
        let v = if vp_m_s.is_finite() && vp_m_s > 0.0 {
            vp_m_s
        } else {
            self.config.vp_m_s
        };
        let t_ref = obs
            .iter()
            .map(|o| o.arrival_s)
            .fold(f64::INFINITY, f64::min);
        // Data in metres: d_i = v (t_i − t_ref).
        let d: Vec<f64> = obs.iter().map(|o| v * (o.arrival_s - t_ref)).collect();
        let s: Vec<Vector3<f64>> = obs.iter().map(|o| o.sensor).collect();

        // Coarse grid search; τ eliminated analytically: τ̂ = mean(d_i − |x − s_i|).
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(self.grid.len());
        let mut dist = vec![0.0; n];
        for (gi, g) in self.grid.iter().enumerate() {
            let mut mean = 0.0;
            for i in 0..n {
                dist[i] = d[i] - (g - s[i]).norm();
                mean += dist[i];
            }
            mean /= n as f64;
            let cost: f64 = dist.iter().map(|e| (e - mean) * (e - mean)).sum();
            best.push((cost, gi));
        }
        best.sort_by(|a, b| a.0.total_cmp(&b.0));

        // Starts: the best nodes, at least two grid steps apart from each other.
        let mut starts: Vec<Vector3<f64>> = Vec::new();
        for &(_, gi) in &best {
            let g = self.grid[gi];
            if starts
                .iter()
                .all(|p| (p - g).norm() > 2.0 * self.config.grid_step_m)
            {
                starts.push(g);
                if starts.len() >= self.config.starts.max(1) {
                    break;
                }
            }
        }

        let mut winner: Option<(f64, Vector4<f64>, bool, usize)> = None;
        for x0 in starts {
            let tau0 = (0..n).map(|i| d[i] - (x0 - s[i]).norm()).sum::<f64>() / n as f64;
            let (m, cost, conv, it) = self.lm(&s, &d, Vector4::new(x0.x, x0.y, x0.z, tau0));
            if !m.iter().all(|v| v.is_finite()) {
                continue;
            }
            let better = match &winner {
                None => true,
                Some((c, _, wconv, _)) => (conv && !wconv) || (conv == *wconv && cost < *c),
            };
            if better {
                winner = Some((cost, m, conv, it));
            }
        }
        let Some((cost, m, converged, iterations)) = winner else {
            return Location {
                status: LocateStatus::DidNotConverge,
                ..Location::too_few(n)
            };
        };

        let pos = Vector3::new(m[0], m[1], m[2]);
        let t0 = t_ref + m[3] / v;
        let rms_s = (cost / n as f64).sqrt() / v;

        // Covariance in (x, y, z, t0).
        let mut jtj = Matrix4::zeros();
        for si in &s {
            let diff = pos - si;
            let r = diff.norm().max(1e-12);
            let row = Vector4::new(diff.x / (v * r), diff.y / (v * r), diff.z / (v * r), 1.0);
            jtj += row * row.transpose();
        }
        let sigma2 = match self.config.pick_sigma_s {
            Some(sg) => Some(sg * sg),
            None if n > 4 => Some(cost / (v * v) / (n as f64 - 4.0)),
            None => None,
        };
        let covariance = sigma2.and_then(|s2| jtj.try_inverse().map(|inv| inv * s2));
        let ellipsoid = covariance.and_then(|c| ellipsoid_of(&c));

        let status = if !converged {
            LocateStatus::DidNotConverge
        } else if !self
            .config
            .specimen
            .contains(&pos, self.config.outside_tolerance_m)
        {
            LocateStatus::OutsideSpecimen
        } else {
            LocateStatus::Located
        };
        Location {
            status,
            position: Some(pos),
            origin_time_s: Some(t0),
            rms_s: Some(rms_s),
            covariance,
            ellipsoid,
            n_hits: n,
            iterations,
            vp_m_s: v,
        }
    }

    /// Levenberg–Marquardt on m = (x, y, z, τ), residual ρ_i = d_i − τ − |x − s_i|.
    /// Returns (m, Σρ², converged, iterations).
    fn lm(
        &self,
        s: &[Vector3<f64>],
        d: &[f64],
        mut m: Vector4<f64>,
    ) -> (Vector4<f64>, f64, bool, usize) {
        let cost_of = |m: &Vector4<f64>| -> f64 {
            let x = Vector3::new(m[0], m[1], m[2]);
            s.iter()
                .zip(d)
                .map(|(si, di)| {
                    let e = di - m[3] - (x - si).norm();
                    e * e
                })
                .sum()
        };
        let mut cost = cost_of(&m);
        let mut lambda = 1e-3;
        for it in 1..=self.config.max_iterations {
            let x = Vector3::new(m[0], m[1], m[2]);
            let mut a = Matrix4::zeros();
            let mut g = Vector4::zeros();
            // Second-order part of the Hessian of ½Σe²: Σ e_i ∇²e_i, ∇²e_i = −(I − u uᵀ)/r_i.
            let mut second = Matrix4::zeros();
            for (si, di) in s.iter().zip(d) {
                let diff = x - si;
                let r = diff.norm().max(1e-12);
                let u = diff / r;
                let row = Vector4::new(u.x, u.y, u.z, 1.0);
                let e = di - m[3] - r;
                a += row * row.transpose();
                g += row * e;
                let p = (Matrix3::identity() - u * u.transpose()) * (-e / r);
                let mut block = second.fixed_view_mut::<3, 3>(0, 0);
                block += p;
            }
            let full = a + second;
            // Stop when the Gauss–Newton model predicts a decrease of Σe² below its rounding
            // (gᵀ (JᵀJ)⁻¹ g is that predicted decrease; 1e-14 relative, 1e-32 m² absolute for
            // exact data): further steps cannot be told apart from noise in the cost.
            if let Some(gn) = a.lu().solve(&g) {
                if g.dot(&gn) <= 1e-14 * cost + 1e-32 {
                    return (m, cost, true, it);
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
                        return (m, cost, false, it);
                    }
                    continue;
                };
                let trial = m + step;
                let tcost = cost_of(&trial);
                // A short step means convergence only if it is (almost) undamped; a heavily
                // damped step is short because of the damping.
                let small = step.norm() < STEP_TOL_M && lambda <= 1.0;
                if tcost <= cost {
                    m = trial;
                    cost = tcost;
                    lambda = (lambda / 10.0).max(1e-12);
                    if small {
                        return (m, cost, true, it);
                    }
                    break;
                }
                if small {
                    // At the minimum to rounding: the undamped step no longer lowers the cost.
                    return (m, cost, true, it);
                }
                lambda *= 10.0;
                if lambda > 1e12 {
                    return (m, cost, false, it);
                }
            }
        }
        (m, cost, false, self.config.max_iterations)
    }

    /// Locate one event from its hits: only hits with `recorded == true` whose sensor id is in
    /// `array` are used (a hit at an unknown sensor is skipped; the picks parser rejects those).
    pub fn locate_hits(&self, hits: &[Hit], array: &SensorArray) -> Location {
        self.locate_hits_with_vp(hits, array, self.config.vp_m_s)
    }

    /// [`Locator::locate_hits`] with velocity `vp_m_s`.
    pub fn locate_hits_with_vp(&self, hits: &[Hit], array: &SensorArray, vp_m_s: f64) -> Location {
        let obs: Vec<Observation> = hits
            .iter()
            .filter(|h| h.recorded)
            .filter_map(|h| {
                array.index_of(&h.sensor_id).map(|i| Observation {
                    sensor: array.sensors[i].position,
                    arrival_s: h.arrival_s,
                })
            })
            .collect();
        self.locate_with_vp(&obs, vp_m_s)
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
