//! Forward model: velocity, pick noise, bad inputs (amplitudes: `sensors_amplitude.rs`).

use demae::sensors::travel::{beta_dry_penny_cracks, default_vp, DEFAULT_PICK_SIGMA_S};
use demae::sensors::{
    synthesize_hits, vp_from_elastic, SensorArray, SourceEvent, SynthConfig, VelocityModel,
};
use nalgebra::Vector3;

/// vp from E, ν, ρ equals sqrt((λ + 2μ)/ρ) from the Lamé constants (an independent route; the two
/// differ only by rounding, 1e-14 relative), and sqrt(E/ρ) at ν = 0.
#[test]
fn vp_from_elastic_constants() {
    let (e, nu, rho): (f64, f64, f64) = (21.34e9, 0.208, 2500.0);
    let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let mu = e / (2.0 * (1.0 + nu));
    let lame = ((lambda + 2.0 * mu) / rho).sqrt();
    let vp = vp_from_elastic(e, nu, rho).unwrap();
    assert!((vp - lame).abs() < 1e-14 * lame);
    assert!((vp_from_elastic(e, 0.0, rho).unwrap() - (e / rho).sqrt()).abs() < 1e-9);
    assert!((default_vp() - vp).abs() < 1e-9);
    println!("default vp = {vp:.2} m/s");
    for (e, nu, rho, field) in [
        (-1.0, 0.2, 2500.0, "e_pa"),
        (1e10, 0.5, 2500.0, "nu"),
        (1e10, 0.2, f64::NAN, "density_kg_m3"),
    ] {
        let msg = vp_from_elastic(e, nu, rho).unwrap_err().to_string();
        assert!(msg.contains(field), "{msg}");
    }
}

/// β is the first-order slope of the dilute dry-crack velocity: finite difference of vp computed
/// from the dilute E and μ (Sadd, Example 14-10; Budiansky & O'Connell 1976) at ε = 1e-7.
/// Truncation error O(ε) ~ 1e-7 relative, rounding ~1e-16/1e-7 = 1e-9: tolerance 1e-5.
#[test]
fn crack_density_beta_is_the_dilute_slope() {
    for nu in [0.1, 0.208, 0.25, 0.3] {
        let eps = 1e-7;
        let e_ratio = 45.0 * (2.0 - nu)
            / (45.0 * (2.0 - nu) + 16.0 * (1.0 - nu * nu) * (10.0 - 3.0 * nu) * eps);
        let g_ratio =
            45.0 * (2.0 - nu) / (45.0 * (2.0 - nu) + 32.0 * (1.0 - nu) * (5.0 - nu) * eps);
        let (e0, g0) = (1.0, 1.0 / (2.0 * (1.0 + nu)));
        let (e1, g1) = (e0 * e_ratio, g0 * g_ratio);
        let nu1 = e1 / (2.0 * g1) - 1.0;
        let m = |e: f64, n: f64| e * (1.0 - n) / ((1.0 + n) * (1.0 - 2.0 * n));
        let slope = -((m(e1, nu1) / m(e0, nu)).sqrt() - 1.0) / eps;
        let beta = beta_dry_penny_cracks(nu);
        assert!(
            (slope - beta).abs() < 1e-5 * beta,
            "nu {nu}: {slope} vs {beta}"
        );
    }
    let v = VelocityModel::CrackDensity {
        vp0_m_s: 3000.0,
        beta: 1.1,
    };
    assert!((v.vp_at(0.1) - 3000.0 * 0.89).abs() < 1e-9);
}

/// Pick noise: deterministic for a seed, different for another seed, and with the set standard
/// deviation. 600 events × 6 sensors = 3600 draws: the sample σ has standard error σ/sqrt(2N) =
/// 1.2 % of σ; 5 standard errors allowed (6 %). The sample mean: standard error σ/sqrt(N); 5 allowed.
#[test]
fn pick_noise_is_seeded_gaussian() {
    let array = SensorArray::paper_six();
    let events: Vec<SourceEvent> = (0..600)
        .map(|i| {
            let z = 0.005 + 0.09 * (i as f64 / 600.0);
            SourceEvent::new(i, i as f64 * 1e-3, Vector3::new(0.001, -0.002, z), 10.0)
        })
        .collect();
    let cfg = SynthConfig {
        seed: 42,
        ..SynthConfig::default()
    };
    assert_eq!(cfg.pick_sigma_s, DEFAULT_PICK_SIGMA_S);
    let a = synthesize_hits(&events, &array, &cfg).unwrap();
    let b = synthesize_hits(&events, &array, &cfg).unwrap();
    assert_eq!(a, b);
    let c = synthesize_hits(&events, &array, &SynthConfig { seed: 43, ..cfg }).unwrap();
    assert_ne!(a, c);
    let exact = synthesize_hits(
        &events,
        &array,
        &SynthConfig {
            pick_sigma_s: 0.0,
            ..cfg
        },
    )
    .unwrap();
    let dev: Vec<f64> = a
        .iter()
        .zip(&exact)
        .map(|(h, e)| h.arrival_s - e.arrival_s)
        .collect();
    let n = dev.len() as f64;
    let mean = dev.iter().sum::<f64>() / n;
    let sd = (dev.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let s = cfg.pick_sigma_s;
    assert!((sd - s).abs() < 5.0 * s / (2.0 * n).sqrt(), "sd {sd}");
    assert!(mean.abs() < 5.0 * s / n.sqrt(), "mean {mean}");
    // Exact arrivals are t0 + r/vp.
    let h = &exact[0];
    let r = (array.sensors[0].position - events[0].position).norm();
    assert!((h.arrival_s - (events[0].time_s + r / default_vp())).abs() < 1e-18);
}

/// Bad events and settings are errors naming the field, never panics.
#[test]
fn bad_inputs_are_errors() {
    let array = SensorArray::paper_six();
    let ev = vec![SourceEvent::new(
        5,
        0.0,
        Vector3::new(f64::NAN, 0.0, 0.05),
        1.0,
    )];
    let e = synthesize_hits(&ev, &array, &SynthConfig::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("event 5") && e.contains("position") && e.contains("NaN"),
        "{e}"
    );
    let cfg = SynthConfig {
        pick_sigma_s: -1.0,
        ..SynthConfig::default()
    };
    let e = synthesize_hits(&[], &array, &cfg).unwrap_err().to_string();
    assert!(e.contains("pick_sigma_s") && e.contains("-1"), "{e}");
}
