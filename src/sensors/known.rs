//! Known-source check: the array's resolution map.
//!
//! Sources are placed at known positions (a grid through the specimen, or a list), arrivals are
//! made at every sensor (t = |s − x|/v, plus Gaussian pick noise), located, and the error
//! |x_located − x_true| is reported per position. Every sensor is assumed to record every source
//! (the map is about geometry and timing, not amplitude). The map shows where the array sees a
//! point badly: for the paper's six sensors (all at 20 ≤ z ≤ 80 mm) near the end faces. Its CSV
//! and PNG: `crate::output::sensor_files`.

use super::array::{SensorArray, Specimen};
use super::locate::{Failure, Locator, Observation};
use super::stats::{median, quantile};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// Grid of sources through the specimen: x, y on a square lattice of `spacing_m` through the axis
/// (points with r ≤ R, so lattice points on the lateral surface are included) and z at
/// spacing/2, 3·spacing/2, … < H (so the layers nearest the end faces are spacing/2 inside them,
/// and, for a spacing that divides 20 mm, no source coincides with a sensor of the paper's array).
pub fn grid_sources(specimen: &Specimen, spacing_m: f64) -> Vec<Vector3<f64>> {
    let mut out = Vec::new();
    if !spacing_m.is_finite() || spacing_m <= 0.0 {
        return out;
    }
    let r = specimen.radius_m;
    let n = (r / spacing_m + 1e-9).floor() as i64;
    let nz = (specimen.height_m / spacing_m + 1e-9).floor() as i64;
    for k in 0..nz.max(1) {
        let z = (k as f64 + 0.5) * spacing_m;
        if z >= specimen.height_m {
            break;
        }
        for i in -n..=n {
            for j in -n..=n {
                let (x, y) = (i as f64 * spacing_m, j as f64 * spacing_m);
                if x * x + y * y <= r * r * (1.0 + 1e-9) {
                    out.push(Vector3::new(x, y, z));
                }
            }
        }
    }
    out
}

/// The result at one known position.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownPoint {
    pub position: Vector3<f64>,
    /// Trials that gave a converged position (whatever its quality status).
    pub n_converged: usize,
    pub n_trials: usize,
    /// RMS over the converged trials of |x_located − x_true| \[m\] (NaN if none converged).
    pub rms_error_m: f64,
    /// Largest 95 % semi-axis predicted by the locator's covariance at the true position \[m\].
    pub predicted_semi_axis_m: Option<f64>,
}

/// The resolution map and its summary.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolutionMap {
    pub points: Vec<KnownPoint>,
    pub pick_sigma_s: f64,
    pub vp_m_s: f64,
    /// Median over positions of `rms_error_m` \[m\].
    pub median_error_m: f64,
    /// 90th percentile over positions of `rms_error_m` \[m\] (type-7 quantile).
    pub p90_error_m: f64,
    /// Share of all trials that converged.
    pub share_converged: f64,
}

/// Locate `trials` noisy realisations of each source. Noise: N(0, σ²) per arrival from
/// Xoshiro256PlusPlus seeded with `seed`, drawn in source → trial → sensor order. With σ = 0 one
/// trial is made whatever `trials` says (all would be the same).
pub fn resolution_map(
    sources: &[Vector3<f64>],
    array: &SensorArray,
    locator: &Locator,
    pick_sigma_s: f64,
    trials: usize,
    seed: u64,
) -> ResolutionMap {
    let vp = locator.config.vp_m_s;
    let sigma = if pick_sigma_s.is_finite() && pick_sigma_s > 0.0 {
        pick_sigma_s
    } else {
        0.0
    };
    let trials = if sigma == 0.0 { 1 } else { trials.max(1) };
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
    let normal = Normal::new(0.0, sigma.max(f64::MIN_POSITIVE)).ok();
    let mut points = Vec::with_capacity(sources.len());
    let mut converged_total = 0usize;
    for x in sources {
        let exact: Vec<Observation> = array
            .sensors
            .iter()
            .map(|s| Observation {
                sensor: s.position,
                arrival_s: (s.position - x).norm() / vp,
            })
            .collect();
        let mut sum2 = 0.0;
        let mut nconv = 0usize;
        let mut obs = exact.clone();
        for _ in 0..trials {
            for (o, e) in obs.iter_mut().zip(&exact) {
                let noise = match (&normal, sigma > 0.0) {
                    (Some(nd), true) => nd.sample(&mut rng),
                    _ => 0.0,
                };
                o.arrival_s = e.arrival_s + noise;
            }
            let loc = locator.locate(&obs);
            // Converged: a position, whatever the quality flags say (the map is about the
            // estimator's error, flagged or not).
            if !matches!(
                loc.failure,
                Some(Failure::TooFewHits | Failure::NonFiniteInput | Failure::DidNotConverge)
            ) {
                if let Some(p) = loc.position {
                    sum2 += (p - x).norm_squared();
                    nconv += 1;
                }
            }
        }
        converged_total += nconv;
        // Prediction: covariance at the true position with the a-priori σ (linearised).
        let predicted = if sigma > 0.0 {
            predicted_semi_axis(&exact, x, vp, sigma)
        } else {
            Some(0.0)
        };
        points.push(KnownPoint {
            position: *x,
            n_converged: nconv,
            n_trials: trials,
            rms_error_m: if nconv > 0 {
                (sum2 / nconv as f64).sqrt()
            } else {
                f64::NAN
            },
            predicted_semi_axis_m: predicted,
        });
    }
    let errs: Vec<f64> = points
        .iter()
        .map(|p| p.rms_error_m)
        .filter(|e| e.is_finite())
        .collect();
    ResolutionMap {
        pick_sigma_s: sigma,
        vp_m_s: vp,
        median_error_m: median(&errs).unwrap_or(f64::NAN),
        p90_error_m: quantile(&errs, 0.9).unwrap_or(f64::NAN),
        share_converged: converged_total as f64 / (sources.len() * trials).max(1) as f64,
        points,
    }
}

fn predicted_semi_axis(obs: &[Observation], x: &Vector3<f64>, vp: f64, sigma: f64) -> Option<f64> {
    let mut jtj = nalgebra::Matrix4::<f64>::zeros();
    for o in obs {
        let d = x - o.sensor;
        let r = d.norm().max(1e-12);
        let row = nalgebra::Vector4::new(d.x / (vp * r), d.y / (vp * r), d.z / (vp * r), 1.0);
        jtj += row * row.transpose();
    }
    let cov = jtj.try_inverse()? * (sigma * sigma);
    super::locate::ellipsoid_of(&cov).map(|e| e.semi_axes_m[0])
}
