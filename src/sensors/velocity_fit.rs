//! The P-wave velocity from the picks themselves, for a lab user who has no velocity
//! measurement: a joint fit over many events (joint hypocentre–velocity determination).
//!
//! S = Σ_events Σ_i (t_i − t0_e − T_i(x_e; u))² \[s²\] is minimised over every event's position
//! and origin time and the slowness u = 1/v (isotropic) or (1/v_h, 1/v_z) (elliptical anisotropy
//! about the core axis) together: Gauss–Newton with the event blocks eliminated (the Schur
//! complement, as in joint hypocentre determination), started from each event located by the
//! [`Locator`] at the starting velocity, with step halving on S.
//!
//! Events: only those with five or more picks carry information on the velocity (four picks fit
//! any velocity exactly). A first fit uses all their picks; then the events are located at that
//! velocity with the full locator (outlier rejection, consistency test), the rejected picks and
//! the inconsistent events are left out, and the fit is repeated on what remains.
//!
//! Uncertainty: cov(u) = σ̂² N⁻¹, N the reduced normal matrix of the slownesses at the solution,
//! σ̂² = S_min/dof the a-posteriori pick variance (dof = Σ(n_e − 4) − dim u), so that a model
//! error shows as a larger σ̂ rather than hiding; σ_v/v = σ_u/u (first order). The ratio σ̂/σ to the a-priori pick σ is
//! reported: well above 1, the picks scatter more than that σ says.

use super::locate::{LocateConfig, LocateError, LocateStatus, Locator, Observation};
use nalgebra::{Matrix2, Matrix4, Vector2, Vector3, Vector4};
use thiserror::Error;

/// Which velocity model is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitModel {
    Isotropic,
    /// v_h (normal to the axis) and v_z (along it).
    Elliptical,
}

/// Errors of [`fit_velocity`].
#[derive(Debug, Error, PartialEq)]
pub enum VelocityFitError {
    #[error(transparent)]
    Locate(#[from] LocateError),
    #[error(
        "velocity fit: {usable} event(s) with five or more consistent picks; the fit needs at \
         least {need}"
    )]
    TooFewEvents { usable: usize, need: usize },
    #[error("velocity fit: did not converge (last v_h = {vh:.1} m/s)")]
    NoConvergence { vh: f64 },
}

/// The fitted velocity and its uncertainty.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VelocityFit {
    /// Isotropic (or horizontal) P-wave velocity \[m/s\] and its standard deviation.
    pub vp_m_s: f64,
    pub vp_sigma_m_s: f64,
    /// Vertical P-wave velocity \[m/s\] and its standard deviation (elliptical model).
    pub vp_vertical_m_s: Option<f64>,
    pub vp_vertical_sigma_m_s: Option<f64>,
    /// Correlation of ln v_h and ln v_z (elliptical model).
    pub correlation: Option<f64>,
    pub n_events: usize,
    pub n_picks: usize,
    pub dof: usize,
    /// A-posteriori pick σ \[s\].
    pub pick_sigma_posterior_s: f64,
    /// σ̂ / a-priori σ (`None` without an a-priori σ).
    pub sigma_ratio: Option<f64>,
    pub iterations: usize,
}

/// Travel time and its derivatives in an elliptical medium with slownesses (u_h, u_z): returns
/// (T, ∂T/∂x, ∂T/∂(u_h, u_z)).
fn travel(
    x: &Vector3<f64>,
    s: &Vector3<f64>,
    u: &Vector2<f64>,
) -> (f64, Vector3<f64>, Vector2<f64>) {
    let d = x - s;
    let h2 = d.x * d.x + d.y * d.y;
    let t = (u[0] * u[0] * h2 + u[1] * u[1] * d.z * d.z)
        .sqrt()
        .max(1e-300);
    let dx = Vector3::new(u[0] * u[0] * d.x, u[0] * u[0] * d.y, u[1] * u[1] * d.z) / t;
    let du = Vector2::new(u[0] * h2, u[1] * d.z * d.z) / t;
    (t, dx, du)
}

/// One event's unknowns: position \[m\] and origin time \[s\] relative to its first pick.
#[derive(Clone, Copy)]
struct EventState {
    x: Vector3<f64>,
    t0: f64,
    t_ref: f64,
}

/// Σ r² \[s²\] of all events at slownesses `u`.
fn total_cost(events: &[Vec<Observation>], st: &[EventState], u: &Vector2<f64>) -> f64 {
    events
        .iter()
        .zip(st)
        .map(|(obs, e)| {
            obs.iter()
                .map(|o| {
                    let r = o.arrival_s - e.t_ref - e.t0 - travel(&e.x, &o.sensor, u).0;
                    r * r
                })
                .sum::<f64>()
        })
        .sum()
}

/// Joint Gauss–Newton on all events' (x, t0) and the slownesses, the event blocks eliminated
/// (Schur complement); `q` = 1 ties u_z to u_h. Returns (u, reduced normal matrix, S, iterations).
fn joint_gauss_newton(
    events: &[Vec<Observation>],
    st: &mut [EventState],
    mut u: Vector2<f64>,
    q: usize,
) -> Result<(Vector2<f64>, Matrix2<f64>, f64, usize), VelocityFitError> {
    // Slowness derivatives as used: q = 1 → one column (∂/∂u_h + ∂/∂u_z).
    let k_of = |du: Vector2<f64>| -> Vector2<f64> {
        if q == 1 {
            Vector2::new(du[0] + du[1], 0.0)
        } else {
            du
        }
    };
    let mut cost = total_cost(events, st, &u);
    for it in 1..=50 {
        let mut n_red = Matrix2::zeros();
        let mut b_red = Vector2::zeros();
        let mut blocks = Vec::with_capacity(events.len());
        for (obs, e) in events.iter().zip(st.iter()) {
            let mut jtj = Matrix4::zeros();
            let mut jtk = nalgebra::Matrix4x2::zeros();
            let mut ktk = Matrix2::zeros();
            let mut jtr = Vector4::zeros();
            let mut ktr = Vector2::zeros();
            // Position columns in metres of travel (× v_h): all columns of order one.
            let sc = 1.0 / u[0];
            for o in obs {
                let (t, dx, du) = travel(&e.x, &o.sensor, &u);
                let r = o.arrival_s - e.t_ref - e.t0 - t;
                let j = Vector4::new(dx.x * sc, dx.y * sc, dx.z * sc, 1.0);
                let k = k_of(du);
                jtj += j * j.transpose();
                jtk += j * k.transpose();
                ktk += k * k.transpose();
                jtr += j * r;
                ktr += k * r;
            }
            // A tiny damping (1e-9 of the unit-order diagonal) keeps an event whose geometry is
            // nearly singular from drifting along its null direction; its bias is negligible.
            let inv = (jtj + Matrix4::identity() * 1e-9)
                .cholesky()
                .map(|c| c.inverse())
                .unwrap_or_else(Matrix4::zeros);
            n_red += ktk - jtk.transpose() * inv * jtk;
            b_red += ktr - jtk.transpose() * inv * jtr;
            blocks.push((inv, jtk, jtr));
        }
        if q == 1 {
            n_red[(1, 1)] = 1.0;
            n_red[(0, 1)] = 0.0;
            n_red[(1, 0)] = 0.0;
            b_red[1] = 0.0;
        }
        let Some(du) = n_red.lu().solve(&b_red) else {
            return Err(VelocityFitError::NoConvergence { vh: 1.0 / u[0] });
        };
        let du_full = if q == 1 {
            Vector2::new(du[0], du[0])
        } else {
            du
        };
        let steps: Vec<Vector4<f64>> = blocks
            .iter()
            .map(|(inv, jtk, jtr)| inv * (jtr - jtk * du))
            .collect();
        // Step halving on the total cost.
        let mut t = 1.0;
        loop {
            let trial_u = u + du_full * t;
            let trial: Vec<EventState> = st
                .iter()
                .zip(&steps)
                .map(|(e, d)| EventState {
                    x: e.x + Vector3::new(d[0], d[1], d[2]) * (t / u[0]),
                    t0: e.t0 + d[3] * t,
                    t_ref: e.t_ref,
                })
                .collect();
            let c = total_cost(events, &trial, &trial_u);
            // T depends on u² only: a step through u = 0 would fit as well with the sign of a
            // speed flipped, so the slownesses are kept positive
            let positive = trial_u.iter().all(|&v| v > 0.0);
            if positive && c.is_finite() && c <= cost * (1.0 + 1e-12) {
                let rel = (du_full * t).norm() / u.norm();
                u = trial_u;
                st.copy_from_slice(&trial);
                let done = rel < 1e-10 || (cost - c) <= 1e-12 * cost;
                cost = c;
                if done {
                    return Ok((u, n_red, cost, it));
                }
                break;
            }
            t *= 0.5;
            if t < 1e-6 {
                // no step along the Gauss–Newton direction lowers the cost: a minimum to
                // rounding (the gradient there is at the level of the float error)
                return Ok((u, n_red, cost, it));
            }
        }
    }
    Err(VelocityFitError::NoConvergence { vh: 1.0 / u[0] })
}

/// Start states: each event located at the velocities of `cfg` (no tests); `None` for one that
/// did not converge inside the specimen (it is left out of the fit).
fn start_states(
    cfg: &LocateConfig,
    events: &[Vec<Observation>],
) -> Result<Vec<Option<EventState>>, VelocityFitError> {
    let mut c = *cfg;
    c.pick_sigma_s = None;
    c.reject_outliers = false;
    let loc = Locator::new(c)?;
    Ok(events
        .iter()
        .map(|obs| {
            let l = loc.locate(obs);
            let t_ref = obs
                .iter()
                .map(|o| o.arrival_s)
                .fold(f64::INFINITY, f64::min);
            let inside = !matches!(
                l.status,
                LocateStatus::Failed | LocateStatus::OutsideSpecimen
            );
            match (l.position, l.origin_time_s) {
                (Some(x), Some(t0)) if inside => Some(EventState {
                    x,
                    t0: t0 - t_ref,
                    t_ref,
                }),
                _ => None,
            }
        })
        .collect())
}

/// The events that have a start state, with their states; an error below three events.
fn with_starts(
    cfg: &LocateConfig,
    events: Vec<Vec<Observation>>,
) -> Result<(Vec<Vec<Observation>>, Vec<EventState>), VelocityFitError> {
    let states = start_states(cfg, &events)?;
    let (ev, st): (Vec<_>, Vec<_>) = events
        .into_iter()
        .zip(states)
        .filter_map(|(e, s)| s.map(|s| (e, s)))
        .unzip();
    if ev.len() < MIN_EVENTS {
        return Err(VelocityFitError::TooFewEvents {
            usable: ev.len(),
            need: MIN_EVENTS,
        });
    }
    Ok((ev, st))
}

/// The fewest events a fit is made from.
const MIN_EVENTS: usize = 3;

/// Fit the velocity of `model` to the picks of `events` (each the observations of one event),
/// starting from the velocities of `config`, which also gives the specimen, the grid and the
/// a-priori pick σ used to screen picks (see the module documentation).
pub fn fit_velocity(
    config: &LocateConfig,
    events: &[Vec<Observation>],
    model: FitModel,
) -> Result<VelocityFit, VelocityFitError> {
    Locator::new(*config)?;
    let need = MIN_EVENTS;
    let usable: Vec<Vec<Observation>> = events.iter().filter(|e| e.len() >= 5).cloned().collect();
    if usable.len() < need {
        return Err(VelocityFitError::TooFewEvents {
            usable: usable.len(),
            need,
        });
    }
    let q = if model == FitModel::Isotropic { 1 } else { 2 };
    let vz0 = config.vp_vertical_m_s.unwrap_or(config.vp_m_s);
    let u0 = Vector2::new(
        1.0 / config.vp_m_s,
        if q == 1 {
            1.0 / config.vp_m_s
        } else {
            1.0 / vz0
        },
    );
    let (mut usable, mut st) = with_starts(config, usable)?;
    let mut result = joint_gauss_newton(&usable, &mut st, u0, q)?;
    // Screen at the first fit's velocity: drop rejected picks and inconsistent events.
    if config.pick_sigma_s.is_some_and(|s| s > 0.0) {
        let mut cfg = *config;
        let u = result.0;
        cfg.vp_m_s = 1.0 / u[0];
        cfg.vp_vertical_m_s = (q == 2).then(|| 1.0 / u[1]);
        let loc = Locator::new(cfg)?;
        usable = usable
            .iter()
            .filter_map(|obs| {
                let l = loc.locate(obs);
                if l.status == LocateStatus::Failed {
                    return None;
                }
                let kept: Vec<Observation> = obs
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| l.rejected.iter().all(|r| r.index != *i))
                    .map(|(_, o)| *o)
                    .collect();
                (kept.len() >= 5).then_some(kept)
            })
            .collect();
        if usable.len() < need {
            return Err(VelocityFitError::TooFewEvents {
                usable: usable.len(),
                need,
            });
        }
        let (kept, mut st) = with_starts(&cfg, usable)?;
        usable = kept;
        result = joint_gauss_newton(&usable, &mut st, u, q)?;
    }
    let (u, n_red, s_min, iterations) = result;
    let dim = q;
    let n_picks: usize = usable.iter().map(|e| e.len()).sum();
    let dof = (n_picks - 4 * usable.len()).saturating_sub(dim).max(1);
    let s2 = s_min / dof as f64;
    // cov(u) = σ̂² N⁻¹; v = 1/u, so σ_v/v = σ_u/u.
    let cov_u = n_red
        .try_inverse()
        .map(|i| i * s2)
        .unwrap_or(Matrix2::from_element(f64::NAN));
    let cov = Matrix2::new(
        cov_u[(0, 0)] / (u[0] * u[0]),
        cov_u[(0, 1)] / (u[0] * u[1]),
        cov_u[(1, 0)] / (u[0] * u[1]),
        cov_u[(1, 1)] / (u[1] * u[1]),
    );
    let vh = 1.0 / u[0];
    let vz = 1.0 / u[1];
    Ok(VelocityFit {
        vp_m_s: vh,
        vp_sigma_m_s: vh * cov[(0, 0)].sqrt(),
        vp_vertical_m_s: (dim == 2).then_some(vz),
        vp_vertical_sigma_m_s: (dim == 2).then(|| vz * cov[(1, 1)].sqrt()),
        correlation: (dim == 2).then(|| cov[(0, 1)] / (cov[(0, 0)] * cov[(1, 1)]).sqrt()),
        n_events: usable.len(),
        n_picks,
        dof,
        pick_sigma_posterior_s: s2.sqrt(),
        sigma_ratio: config
            .pick_sigma_s
            .filter(|s| *s > 0.0)
            .map(|s| s2.sqrt() / s),
        iterations,
    })
}
