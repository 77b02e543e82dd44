//! Known-source resolution map of the paper's six sensors, and the catalogue pipeline.
//!
//! `cargo test --test sensors_known -- --nocapture` prints the map's median and 90th percentile.

use demae::sensors::known::grid_sources;
use demae::sensors::travel::{default_vp, DEFAULT_PICK_SIGMA_S};
use demae::sensors::{
    process_catalogue, resolution_map, Failure, LocateConfig, LocateStatus, LocationVelocity,
    Locator, SensorArray, SourceEvent, Specimen, SynthConfig, VelocityModel,
};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};

fn locator(sigma: f64) -> Locator {
    let mut cfg = LocateConfig::new(default_vp(), Specimen::PAPER);
    cfg.pick_sigma_s = Some(sigma).filter(|s| *s > 0.0);
    Locator::new(cfg).unwrap()
}

/// The 5 mm grid through the core: with exact arrivals every position is recovered to 1e-3 mm
/// (the exact-arrival requirement). With the default pick noise (0.2 µs, 10 trials per position)
/// the error is larger near the end faces (z < 20 mm or z > 80 mm, outside the sensor levels)
/// than between the sensor levels, as the geometry says it must be.
#[test]
fn resolution_map_of_the_paper_array() {
    let array = SensorArray::paper_six();
    let sources = grid_sources(&Specimen::PAPER, 5e-3);
    assert!(sources.iter().all(|x| Specimen::PAPER.contains(x, 1e-12)));

    let exact = resolution_map(&sources, &array, &locator(0.0), 0.0, 1, 1);
    println!(
        "known sources, {} positions, pick noise 0: median {:.3e} mm, p90 {:.3e} mm",
        exact.points.len(),
        exact.median_error_m * 1e3,
        exact.p90_error_m * 1e3
    );
    assert_eq!(exact.share_converged, 1.0);
    assert!(exact.points.iter().all(|p| p.rms_error_m < 1e-6));

    let sigma = DEFAULT_PICK_SIGMA_S;
    let noisy = resolution_map(&sources, &array, &locator(sigma), sigma, 10, 1);
    println!(
        "known sources, {} positions x 10 trials, pick noise {:.2} us: median {:.3} mm, \
         p90 {:.3} mm, converged {:.2} %",
        noisy.points.len(),
        sigma * 1e6,
        noisy.median_error_m * 1e3,
        noisy.p90_error_m * 1e3,
        noisy.share_converged * 100.0
    );
    // Every noisy trial converges (to a point inside or just outside the core). Plain
    // Gauss–Newton did not at (−15, 20, 87.5) mm, 8 mm from sensor S6: it crept for 200 iterations
    // on a large-residual valley; the full-Hessian step fixed it.
    assert_eq!(noisy.share_converged, 1.0);
    let zone = |lo: f64, hi: f64| -> f64 {
        let v: Vec<f64> = noisy
            .points
            .iter()
            .filter(|p| p.position.z >= lo && p.position.z < hi)
            .map(|p| p.rms_error_m)
            .collect();
        demae::sensors::stats::median(&v).unwrap()
    };
    let (bottom, middle, top) = (zone(0.0, 0.02), zone(0.02, 0.08), zone(0.08, 0.1));
    println!(
        "median RMS error by zone: z < 20 mm {:.3} mm, 20-80 mm {:.3} mm, z > 80 mm {:.3} mm",
        bottom * 1e3,
        middle * 1e3,
        top * 1e3
    );
    assert!(bottom > middle && top > middle);
    assert!(noisy.p90_error_m >= noisy.median_error_m && noisy.median_error_m > 0.0);

    // Write the map for a look: CSV + PNG in the temp directory.
    let dir = std::env::temp_dir().join(format!("demae-sensors-map-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("resolution.csv"),
        demae::output::sensor_files::resolution_csv(&noisy),
    )
    .unwrap();
    demae::output::sensor_files::plot_resolution_png(
        &dir.join("resolution.png"),
        &noisy,
        &array,
        &Specimen::PAPER,
    )
    .unwrap();
    println!("wrote {}", dir.join("resolution.png").display());
}

/// The catalogue pipeline: hits for every (event, sensor), location, distance to the DEM origin.
///
/// 300 events uniform in the core, M0 log-uniform over 1e-8..1e-3 N·m: the weakest are heard by
/// fewer than 4 sensors and come back as too few hits. With exact arrivals and the forward
/// velocity every located event is within 1e-3 mm of its origin. With a velocity that falls with
/// crack density (ε = 0.1, β = 1.11: vp 11 % lower) a locator that keeps the intact vp (as a lab
/// system does) is biased: its median error is far above 1e-3 mm.
#[test]
fn catalogue_pipeline_reports_share_and_errors() {
    let array = SensorArray::paper_six();
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(3);
    let mut events = Vec::new();
    let mut id = 0;
    while events.len() < 300 {
        let x: f64 = rng.random_range(-0.025..0.025);
        let y: f64 = rng.random_range(-0.025..0.025);
        if x * x + y * y > 0.025 * 0.025 {
            continue;
        }
        let z = rng.random_range(0.0..0.1);
        // small enough that the weakest fall below 40 dB at the far sensors
        let m0 = 10f64.powf(rng.random_range(-8.0..-3.0));
        let mut ev = SourceEvent::new(id, id as f64 * 1e-3, Vector3::new(x, y, z), m0);
        ev.crack_density = 0.1;
        events.push(ev);
        id += 1;
    }
    let vp0 = default_vp();
    let synth = SynthConfig {
        velocity: VelocityModel::CrackDensity {
            vp0_m_s: vp0,
            beta: 1.11,
        },
        pick_sigma_s: 0.0,
        ..SynthConfig::default()
    };
    let cfg = LocateConfig::new(vp0, Specimen::PAPER);
    let rep = process_catalogue(
        &events,
        &array,
        &synth,
        &cfg,
        LocationVelocity::SameAsForward,
    )
    .unwrap();
    assert_eq!(rep.hits.len(), 6 * events.len());
    assert_eq!(rep.located.len(), events.len());
    let few = rep
        .located
        .iter()
        .filter(|e| e.location.failure == Some(Failure::TooFewHits))
        .count();
    assert!(few > 0 && rep.n_located + few <= events.len());
    // Every event has exactly one status.
    let by: Vec<usize> = LocateStatus::ALL
        .iter()
        .map(|st| rep.located.iter().filter(|e| e.status() == *st).count())
        .collect();
    assert_eq!(by.iter().sum::<usize>(), events.len());
    println!(
        "statuses {:?}: {by:?}",
        LocateStatus::ALL.map(|s| s.as_str())
    );
    assert!((rep.share_located - rep.n_located as f64 / 300.0).abs() < 1e-15);
    // Each too-few event has fewer than 4 recorded hits.
    for e in rep
        .located
        .iter()
        .filter(|e| e.location.failure == Some(Failure::TooFewHits))
    {
        let n = rep
            .hits
            .iter()
            .filter(|h| h.event_id == e.event_id && h.recorded)
            .count();
        assert!(n < 4 && e.location.position.is_none());
    }
    assert!(rep.error_p90_m.unwrap() < 1e-6);
    println!(
        "pipeline: {} of 300 located ({:.1} %), median error {:.2e} mm",
        rep.n_located,
        rep.share_located * 100.0,
        rep.error_median_m.unwrap() * 1e3
    );

    let biased =
        process_catalogue(&events, &array, &synth, &cfg, LocationVelocity::Configured).unwrap();
    println!(
        "same catalogue located with the intact vp: median error {:.2} mm, p90 {:.2} mm, share {:.2}",
        biased.error_median_m.unwrap() * 1e3,
        biased.error_p90_m.unwrap() * 1e3,
        biased.share_located
    );
    assert!(biased.error_median_m.unwrap() > 1e-5);

    let dir = std::env::temp_dir().join(format!("demae-sensors-pipe-{}", std::process::id()));
    demae::output::sensor_files::save_catalogue_report(&dir, &rep).unwrap();
    let hits = std::fs::read_to_string(dir.join("hits.csv")).unwrap();
    assert!(hits.starts_with(
        "event_id,sensor_id,arrival_s,amplitude_db,recorded,amplitude_unclipped_db\n"
    ));
    assert_eq!(hits.lines().count(), 1 + 6 * 300);

    let mut dup = events[..2].to_vec();
    dup[1].id = dup[0].id;
    let e = process_catalogue(&dup, &array, &synth, &cfg, LocationVelocity::Configured)
        .unwrap_err()
        .to_string();
    assert!(e.contains("id") && e.contains('0'), "{e}");
}
