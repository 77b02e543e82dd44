//! Statistics: b-value on synthetic Gutenberg–Richter samples, completeness magnitude, event
//! timing against a stress history, Fig. 17 counts, the JSON summary, and the PNG plots.

use demae::ae::decompose::Decomposition;
use demae::ae::stats::*;
use demae::ae::{AeCatalogue, AeEvent, TensorComponents};
use rand::rngs::Xoshiro256PlusPlus;
use rand::SeedableRng;
use rand_distr::{Distribution, Exp};

/// A Gutenberg–Richter sample: magnitudes `M = Mmin + X`, `X ~ Exp(β = b ln 10)`, with
/// `Mmin = Mc − ΔM/2` so that magnitudes rounded to ΔM are complete from Mc on.
fn gr_sample(b: f64, mc: f64, dm: f64, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let exp = Exp::new(b * std::f64::consts::LN_10).unwrap();
    (0..n)
        .map(|_| mc - dm / 2.0 + exp.sample(&mut rng))
        .collect()
}

/// b = 1, Mc = −6.0 (about the paper's DEM magnitudes), ΔM = 0.1, N = 5000, one seed.
///
/// Allowed: |b̂ − b| ≤ 3σ (σ = Shi & Bolt). For a correct estimator a fixed seed lands outside
/// 3σ with probability 0.27 %, so this bound does not depend on a lucky seed (2σ would fail for
/// 1 seed in 22), while any real bias larger than 3σ ≈ 0.04 (e.g. forgetting the ΔM/2 bin
/// correction, which shifts b by ~12 % here) fails it. The remaining Utsu-correction bias for
/// ΔM·b = 0.1 is −0.4 %, well inside.
#[test]
fn b_value_of_a_synthetic_gutenberg_richter_sample() {
    let (b, mc, dm) = (1.0, -6.0, 0.1);
    let mags = gr_sample(b, mc, dm, 5000, 2024);
    let est = b_value_aki_utsu(&mags, mc, dm).unwrap();
    assert_eq!(est.n, 5000);
    assert!((est.b - b).abs() <= 3.0 * est.sigma_shi_bolt, "{est:?}");
    // For an exponential sample the Shi–Bolt error equals Aki's b/√N up to sampling noise of
    // the standard deviation (relative ~1/√(2N) = 1 %); allow 5 %.
    assert!(
        (est.sigma_shi_bolt / est.sigma_aki - 1.0).abs() < 0.05,
        "{est:?}"
    );
    // Maximum curvature finds Mc = −6.0 (the first, fullest bin of a decreasing distribution).
    let auto = b_value_max_curvature(&mags, dm, 0.0).unwrap();
    assert!((auto.mc - mc).abs() < 1e-9, "{auto:?}");
    assert_eq!(auto.b, est.b);
    // Without the bin correction the estimate is off by far more than 3σ: the test has teeth.
    let naive = std::f64::consts::LOG10_E / (est.mean_magnitude - mc);
    assert!((naive - b).abs() > 3.0 * est.sigma_shi_bolt);
}

/// The quoted standard error means what it says: over 400 seeded samples of N = 400 (b = 1.3),
/// the fraction of estimates within ±1σ of the true b is 68.3 % for a correct error. With 400
/// trials the binomial spread of that fraction is sqrt(0.683·0.317/400) = 2.3 %; the band
/// [0.60, 0.77] is ±3.6 spreads, i.e. a false failure in ~3e-4 of seed choices.
#[test]
fn b_value_error_has_the_stated_coverage() {
    let (b, mc, dm) = (1.3, -5.5, 0.1);
    let trials = 400;
    let inside = (0..trials)
        .filter(|&s| {
            let est = b_value_aki_utsu(&gr_sample(b, mc, dm, 400, 1000 + s), mc, dm).unwrap();
            (est.b - b).abs() <= est.sigma_shi_bolt
        })
        .count();
    let frac = inside as f64 / trials as f64;
    assert!((0.60..=0.77).contains(&frac), "coverage {frac}");
}

#[test]
fn b_value_rejects_bad_input_with_named_field() {
    let e = b_value_aki_utsu(&[-5.0], -5.0, 0.1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("mags") && e.contains("need at least 2"), "{e}");
    let e = mc_max_curvature(&[-5.0, -4.0], 0.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("dm") && e.contains("0"), "{e}");
}

fn event(id: u64, start: f64, strain: f64, mw: f64, n_cracks: usize) -> AeEvent {
    AeEvent {
        id,
        start_time: start,
        end_time: start + 1e-6,
        peak_time: start,
        axial_strain_start: strain,
        centre: [0.0; 3],
        crack_ids: (0..n_cracks as u32).collect(),
        n_tensile: n_cracks as u32,
        n_shear: 0,
        n_source_particles: 2,
        m0: 10f64.powf(1.5 * (mw + 6.0)),
        mw,
        source_diameter_m: 2.7e-3,
        mw_2d: demae::ae::moment::moment_magnitude_2d(10f64.powf(1.5 * (mw + 6.0)), 2.7e-3, 6.0),
        late_baselines: 0,
        tensor: TensorComponents {
            m_xx: 1.0,
            m_yy: 0.0,
            m_zz: 0.0,
            m_xy: 0.0,
            m_xz: 0.0,
            m_yz: 0.0,
        },
        eigenvalues: [1.0, 0.0, 0.0],
        decomposition: Decomposition {
            iso_pct: 33.3,
            dc_pct: 0.0,
            clvd_pct: 66.7,
        },
        steps_evaluated: 10,
        truncated: false,
    }
}

/// Stress rises linearly, σ = t·1 MPa/s up to the peak at t = 10 s, then falls. Half the peak
/// (5 MPa) is reached at t = 5 s exactly (linear interpolation of exact samples). Ten events:
/// 1 before 5 s, 3 by the peak (t ≤ 10), 7 after: exact fractions 0.1, 0.3, 0.7.
#[test]
fn timing_fractions_against_the_stress_history() {
    let history: Vec<(f64, f64)> = (0..=20)
        .map(|k| {
            let t = k as f64;
            (t, if t <= 10.0 { t * 1e6 } else { (20.0 - t) * 1e6 })
        })
        .collect();
    let starts = [4.0, 7.0, 9.5, 10.5, 11.0, 12.0, 13.0, 15.0, 17.0, 19.0];
    let events: Vec<AeEvent> = starts
        .iter()
        .enumerate()
        .map(|(i, &t)| event(i as u64, t, t * 1e-4, -5.0, 1))
        .collect();
    let f = timing_fractions(&events, &history, 10.0).unwrap();
    assert_eq!(f.peak_stress, 10e6);
    assert!((f.half_peak_time - 5.0).abs() < 1e-12);
    assert_eq!(
        (f.before_half_peak, f.by_peak, f.after_peak),
        (0.1, 0.3, 0.7)
    );
    assert!(timing_fractions(&events, &[], 10.0).is_err());
}

/// Fig. 17 counts (with empty sizes kept), the Fig. 9 cumulative curve, and the JSON summary.
#[test]
fn cracks_per_event_cumulative_curve_and_summary() {
    let sizes = [1, 1, 1, 2, 1, 4, 1];
    let events: Vec<AeEvent> = sizes
        .iter()
        .enumerate()
        .map(|(i, &n)| {
            event(
                i as u64,
                i as f64,
                i as f64 * 1e-3,
                -5.6 + 0.1 * i as f64,
                n,
            )
        })
        .collect();
    let h = cracks_per_event(&events);
    let counts: Vec<(usize, usize)> = h.iter().map(|b| (b.n_cracks, b.n_events)).collect();
    assert_eq!(counts, vec![(1, 5), (2, 1), (3, 0), (4, 1)]);
    let cum = cumulative_fraction_vs_strain(&events);
    assert_eq!(cum.len(), 7);
    assert_eq!(cum[6], (6e-3, 1.0));
    assert!((cum[0].1 - 1.0 / 7.0).abs() < 1e-15);

    let cat = AeCatalogue {
        crack_event: vec![0; sizes.iter().sum()],
        events,
        shear_wave_speed: 1800.0,
        shear_wave_source: "vs = 1800.0 m/s (measured)".into(),
        crack_speed: 900.0,
        crack_speed_fraction: 0.5,
        mw_constant: 6.0,
        ambiguous_cracks: 0,
        same_event_rule: Default::default(),
    };
    let s = summarise(&cat, None);
    assert_eq!((s.n_events, s.n_cracks, s.max_cracks_per_event), (7, 11, 4));
    assert!((s.single_crack_fraction - 5.0 / 7.0).abs() < 1e-15);
    assert_eq!(
        s.magnitude_histogram.iter().map(|b| b.count).sum::<usize>(),
        7
    );
    let json = serde_json::to_string(&s).unwrap();
    assert!(
        json.contains("\"shear_wave_speed\":1800.0") && json.contains("\"b_value\""),
        "{json}"
    );
}

/// The three plots are written as PNG files (signature checked) of a plausible size.
#[test]
fn plots_are_written_as_png() {
    let dir = std::env::temp_dir().join(format!("demae-ae-plots-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mags = gr_sample(1.0, -5.8, 0.1, 300, 5);
    let events: Vec<AeEvent> = mags
        .iter()
        .enumerate()
        .map(|(i, &m)| {
            event(
                i as u64,
                i as f64,
                1e-3 + i as f64 * 2e-5,
                m,
                1 + i % 3 / 2 + i % 7 / 6,
            )
        })
        .collect();
    let curve: Vec<(f64, f64)> = (0..=100)
        .map(|k| (k as f64 * 8e-5, 20e6 * (k as f64 * 0.0314).sin()))
        .collect();
    let files = [
        dir.join("mw.png"),
        dir.join("cracks.png"),
        dir.join("cum.png"),
    ];
    demae::output::ae_plots::plot_magnitude_histogram(
        &files[0],
        &events,
        FIG16_BIN_WIDTH,
        "magnitudes",
    )
    .unwrap();
    demae::output::ae_plots::plot_cracks_per_event(&files[1], &events, "cracks per event").unwrap();
    demae::output::ae_plots::plot_cumulative_ae(&files[2], &events, &curve, "cumulative AE")
        .unwrap();
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", f.display());
        assert!(
            bytes.len() > 5_000,
            "{} is only {} bytes",
            f.display(),
            bytes.len()
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
