//! Locator behaviour through the public API: exact recovery, covariance against the scatter of
//! noisy locations, status for too few hits / outside / no convergence.

use demae::sensors::{
    Failure, LocateConfig, LocateStatus, Locator, Observation, SensorArray, Specimen,
};
use nalgebra::{Matrix3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};

const VP: f64 = 3100.0;

fn exact_obs(array: &SensorArray, x: &Vector3<f64>, t0: f64) -> Vec<Observation> {
    array
        .sensors
        .iter()
        .map(|s| Observation {
            sensor: s.position,
            arrival_s: t0 + (s.position - x).norm() / VP,
        })
        .collect()
}

/// The estimator alone: no semi-axis limit and no blunder guard, so that a converged position
/// inside the core is "located" wherever the geometry is weak (the quality flags have their own
/// tests in `sensors_faults.rs`).
fn locator() -> Locator {
    let mut cfg = LocateConfig::new(VP, Specimen::PAPER);
    cfg.max_semi_axis_m = f64::INFINITY;
    cfg.blunder_s = 0.0;
    Locator::new(cfg).unwrap()
}

/// Positions all over the specimen: the axis, near both end faces, on the lateral surface, close
/// to sensors, and 300 uniform random points (seeded).
fn test_positions() -> Vec<Vector3<f64>> {
    let mm = |x: f64, y: f64, z: f64| Vector3::new(x, y, z) * 1e-3;
    let mut p = vec![
        mm(0.0, 0.0, 50.0),
        mm(0.0, 0.0, 0.5),
        mm(0.0, 0.0, 99.5),
        mm(0.0, 0.0, 0.0),
        mm(0.0, 0.0, 100.0),
        mm(24.0, 0.0, 0.5),
        mm(-17.0, 17.0, 99.5),
        mm(3.0, -4.0, 10.0),
        mm(-5.0, 2.0, 92.0),
        mm(24.0, 0.0, 20.0),    // 1 mm inside sensor S1
        mm(-12.0, 20.78, 80.0), // ~0.6 mm inside sensor S6
    ];
    for k in 0..12 {
        let th = k as f64 * std::f64::consts::PI / 6.0 + 0.1;
        for z in [1.0, 15.0, 35.0, 65.0, 85.0, 99.0] {
            p.push(mm(25.0 * th.cos(), 25.0 * th.sin(), z)); // on the lateral surface
        }
    }
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(7);
    while p.len() < 400 {
        let x: f64 = rng.random_range(-0.025..0.025);
        let y: f64 = rng.random_range(-0.025..0.025);
        if x * x + y * y <= 0.025 * 0.025 {
            p.push(Vector3::new(x, y, rng.random_range(0.0..0.1)));
        }
    }
    p
}

/// With exact arrivals the locator returns the source to within 1e-3 mm everywhere.
///
/// Tolerance 1e-3 mm is the requirement; the numerics allow much less: the iteration stops at a
/// step < 1e-12 m, and rounding in the arrivals (~1e-16 relative of ~3e-5 s, i.e. ~1e-17 m of
/// path) is amplified by the geometric dilution (< 1e3 here), so errors of order 1e-9 mm are
/// expected; the test prints the largest one.
#[test]
fn exact_arrivals_recover_the_source_anywhere() {
    let array = SensorArray::paper_six();
    let loc = locator();
    let mut worst: f64 = 0.0;
    for (i, x) in test_positions().iter().enumerate() {
        let t0 = 1.234e-3 + i as f64 * 1e-4;
        let l = loc.locate(&exact_obs(&array, x, t0));
        // Ambiguous is allowed: with exact picks the best solution is exact, but where a second
        // one fits within the stated pick σ (near a sensor, e.g. 1 mm inside S1) the flag is
        // right; the position reported is still the best one, checked below.
        assert!(
            matches!(l.status, LocateStatus::Located | LocateStatus::Ambiguous),
            "source {x:?}: {:?}",
            l.status
        );
        let err = (l.position.unwrap() - x).norm();
        worst = worst.max(err);
        assert!(
            err < 1e-6,
            "source {:?} mm: error {} mm",
            x * 1e3,
            err * 1e3
        );
        // Origin time: 1e-6 m of position is 3e-10 s of travel time at 3100 m/s.
        assert!((l.origin_time_s.unwrap() - t0).abs() < 1e-9);
        assert_eq!(l.n_hits, 6);
    }
    println!("largest error with exact arrivals: {:.3e} mm", worst * 1e3);
}

/// Lab clocks: absolute times of ~1000 s must not cost precision (the locator works relative to
/// the first pick). Same 1e-3 mm requirement.
#[test]
fn large_absolute_times_are_fine() {
    let array = SensorArray::paper_six();
    let x = Vector3::new(0.004, -0.011, 0.031);
    let l = locator().locate(&exact_obs(&array, &x, 1234.5678));
    assert_eq!(l.status, LocateStatus::Located);
    assert!((l.position.unwrap() - x).norm() < 1e-6);
}

fn spatial_block(c: &nalgebra::Matrix4<f64>) -> Matrix3<f64> {
    c.fixed_view::<3, 3>(0, 0).into_owned()
}

/// With pick noise σ, the scatter of located positions matches the locator's covariance.
///
/// For each trial, d² = eᵀ C⁻¹ e (e the location error, C the 3×3 spatial covariance the locator
/// reports for that trial). Under the linear-Gaussian model d² ~ χ²₃: mean 3, variance 6. With
/// N = 500 trials per position the mean of d² has standard error sqrt(6/N) = 0.11; we allow 4
/// standard errors (±0.44). The 95 % ellipsoid must hold the truth in 0.95 ± 4·sqrt(0.95·0.05/N)
/// = 0.95 ± 0.039 of the trials. The residual sum Σr²/σ² ~ χ²_(n−4) = χ²₂ (mean 2, variance 4):
/// mean within 4·sqrt(4/N) = ±0.36 of 2. The noise is seeded, so the test is deterministic; the
/// tolerances are what a correct covariance passes with probability > 99.99 % per check.
#[test]
fn covariance_matches_scatter_chi_square() {
    let array = SensorArray::paper_six();
    let sigma = 0.2e-6;
    let mut cfg = LocateConfig::new(VP, Specimen::PAPER);
    cfg.pick_sigma_s = Some(sigma);
    let loc = Locator::new(cfg).unwrap();
    let normal = Normal::new(0.0, sigma).unwrap();
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(2024);
    let n = 500usize;
    let chi2_95 = demae::sensors::locate::CHI2_3DOF_95;
    for x_mm in [[0.0, 0.0, 50.0], [10.0, -5.0, 8.0], [20.0, 10.0, 65.0]] {
        let x = Vector3::from(x_mm) * 1e-3;
        let exact = exact_obs(&array, &x, 0.0);
        let (mut sum_d2, mut inside, mut sum_res) = (0.0, 0usize, 0.0);
        for _ in 0..n {
            let obs: Vec<Observation> = exact
                .iter()
                .map(|o| Observation {
                    sensor: o.sensor,
                    arrival_s: o.arrival_s + normal.sample(&mut rng),
                })
                .collect();
            let l = loc.locate(&obs);
            assert!(l.position.is_some() && l.failure != Some(Failure::DidNotConverge));
            let e = l.position.unwrap() - x;
            let c = spatial_block(&l.covariance.unwrap());
            let d2 = (e.transpose() * c.try_inverse().unwrap() * e)[(0, 0)];
            sum_d2 += d2;
            if d2 <= chi2_95 {
                inside += 1;
            }
            let rms = l.rms_s.unwrap();
            sum_res += rms * rms * 6.0 / (sigma * sigma);
        }
        let mean_d2 = sum_d2 / n as f64;
        let cover = inside as f64 / n as f64;
        let mean_res = sum_res / n as f64;
        println!(
            "source {x_mm:?} mm: mean d² = {mean_d2:.3} (3 ± 0.44), 95 % coverage = {cover:.3}, \
             mean Σr²/σ² = {mean_res:.3} (2 ± 0.36)"
        );
        assert!(
            (mean_d2 - 3.0).abs() < 4.0 * (6.0 / n as f64).sqrt(),
            "{mean_d2}"
        );
        assert!(
            (cover - 0.95).abs() < 4.0 * (0.95 * 0.05 / n as f64).sqrt(),
            "{cover}"
        );
        assert!(
            (mean_res - 2.0).abs() < 4.0 * (4.0 / n as f64).sqrt(),
            "{mean_res}"
        );
    }
}

/// Fewer than 4 hits: the status, and no number.
#[test]
fn too_few_hits_gives_status_not_a_number() {
    let array = SensorArray::paper_six();
    let obs = exact_obs(&array, &Vector3::new(0.0, 0.0, 0.05), 0.0);
    for k in 0..4 {
        let l = locator().locate(&obs[..k]);
        assert_eq!(l.status, LocateStatus::Failed);
        assert_eq!(l.failure, Some(Failure::TooFewHits));
        assert_eq!(l.n_hits, k);
        assert!(l.position.is_none() && l.origin_time_s.is_none() && l.rms_s.is_none());
        assert!(l.covariance.is_none() && l.ellipsoid.is_none());
    }
    // Exactly 4 hits: located, zero residual (exactly determined: 4 equations, 4 unknowns).
    let l = locator().locate(&obs[..4]);
    assert_eq!(l.status, LocateStatus::Located);
    assert!((l.position.unwrap() - Vector3::new(0.0, 0.0, 0.05)).norm() < 1e-6);
}

/// A source outside the specimen (20 mm below it) is located there and flagged.
#[test]
fn outside_source_is_flagged() {
    let array = SensorArray::paper_six();
    let x = Vector3::new(0.0, 0.0, -0.02);
    let l = locator().locate(&exact_obs(&array, &x, 0.0));
    assert_eq!(l.status, LocateStatus::OutsideSpecimen);
    assert!((l.position.unwrap() - x).norm() < 1e-6);
}

/// An iteration limit of 1 cannot converge from a 5 mm grid start: status says so.
#[test]
fn iteration_limit_gives_did_not_converge() {
    let array = SensorArray::paper_six();
    let mut cfg = LocateConfig::new(VP, Specimen::PAPER);
    cfg.max_iterations = 1;
    let l = Locator::new(cfg).unwrap().locate(&exact_obs(
        &array,
        &Vector3::new(0.0031, 0.0017, 0.0423),
        0.0,
    ));
    assert_eq!(l.status, LocateStatus::Failed);
    assert_eq!(l.failure, Some(Failure::DidNotConverge));
}

/// Bad settings are errors naming the field and the value, not panics.
#[test]
fn bad_locator_settings_are_errors() {
    let mut cfg = LocateConfig::new(f64::NAN, Specimen::PAPER);
    let e = Locator::new(cfg).unwrap_err().to_string();
    assert!(e.contains("vp_m_s") && e.contains("NaN"), "{e}");
    cfg.vp_m_s = VP;
    cfg.grid_step_m = -1.0;
    let e = Locator::new(cfg).unwrap_err().to_string();
    assert!(e.contains("grid_step_m") && e.contains("-1"), "{e}");
    // Non-finite picks: a status, no number, no panic.
    let array = SensorArray::paper_six();
    let mut obs = exact_obs(&array, &Vector3::new(0.0, 0.0, 0.05), 0.0);
    obs[2].arrival_s = f64::NAN;
    let l = locator().locate(&obs);
    assert_eq!(l.status, LocateStatus::Failed);
    assert_eq!(l.failure, Some(Failure::NonFiniteInput));
    assert!(l.position.is_none());
}

/// The ellipsoid semi-axes are sqrt(χ²₃(0.95)·λ) of the spatial covariance, largest first.
#[test]
fn ellipsoid_axes_from_covariance() {
    let array = SensorArray::paper_six();
    let l = locator().locate(&exact_obs(&array, &Vector3::new(0.0, 0.0, 0.01), 0.0));
    let c = spatial_block(&l.covariance.unwrap());
    let el = l.ellipsoid.unwrap();
    let ax = el.semi_axes_m;
    assert!(ax[0] >= ax[1] && ax[1] >= ax[2] && ax[2] > 0.0);
    // Trace identity: Σ a_k² = χ² · trace(C) (to rounding of the eigen-solver, 1e-12 relative).
    let s: f64 = ax.iter().map(|a| a * a).sum();
    let expect = demae::sensors::locate::CHI2_3DOF_95 * c.trace();
    assert!((s - expect).abs() < 1e-12 * expect, "{s} vs {expect}");
    // Near the bottom face (z = 10 mm, all sensors at z ≥ 20 mm) the long axis is mostly along z.
    assert!(el.axes[(2, 0)].abs() > 0.7, "{:?}", el.axes);
}
