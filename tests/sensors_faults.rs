//! Lab-grade location: known sources, picks with the faults a lab AE system produces (a missed
//! sensor, a pick 5 µs late), and an anisotropic core. 150 sources per case, uniform in the
//! central region of the core (r ≤ 15 mm, 20 ≤ z ≤ 80 mm: between the sensor levels), the
//! paper's six sensors, Gaussian pick noise σ = 0.1 µs, the locator told that σ.
//!
//! `cargo test --release --test sensors_faults -- --nocapture` prints the table of each case:
//! events per status, the median error of the located ones, and how many located ones are more
//! than 5 mm off.

use demae::sensors::travel::default_vp;
use demae::sensors::{
    LocateConfig, LocateStatus, Location, Locator, Observation, SensorArray, Specimen,
};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};

const N: usize = 150;
const SIGMA: f64 = 0.1e-6;

fn sources(seed: u64) -> Vec<Vector3<f64>> {
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut out = Vec::new();
    while out.len() < N {
        let x: f64 = rng.random_range(-0.015..0.015);
        let y: f64 = rng.random_range(-0.015..0.015);
        if x * x + y * y <= 0.015 * 0.015 {
            out.push(Vector3::new(x, y, rng.random_range(0.02..0.08)));
        }
    }
    out
}

/// Travel time in an elliptically anisotropic medium (v_h horizontal, v_z along the axis).
fn travel(x: &Vector3<f64>, s: &Vector3<f64>, vh: f64, vz: f64) -> f64 {
    let d = x - s;
    ((d.x * d.x + d.y * d.y) / (vh * vh) + d.z * d.z / (vz * vz)).sqrt()
}

/// What one case gave.
#[derive(Default, Debug)]
struct Tally {
    by_status: [usize; 5],
    located_errors: Vec<f64>,
    /// Errors of every event with a position, whatever its status.
    all_errors: Vec<f64>,
    located_over_5mm: usize,
    /// Events with a late pick whose late pick was the one rejected (alone).
    bad_pick_found: usize,
    /// Events whose rejected picks include a good one.
    good_pick_rejected: usize,
}

impl Tally {
    fn add(&mut self, l: &Location, truth: &Vector3<f64>) {
        let k = LocateStatus::ALL
            .iter()
            .position(|s| *s == l.status)
            .unwrap();
        self.by_status[k] += 1;
        if let Some(p) = l.position {
            self.all_errors.push((p - truth).norm());
        }
        if l.status == LocateStatus::Located {
            let e = (l.position.unwrap() - truth).norm();
            self.located_errors.push(e);
            if e > 5e-3 {
                self.located_over_5mm += 1;
            }
        }
    }
    fn median_mm(&self) -> f64 {
        demae::sensors::stats::median(&self.located_errors).unwrap_or(f64::NAN) * 1e3
    }
    fn median_all_mm(&self) -> f64 {
        demae::sensors::stats::median(&self.all_errors).unwrap_or(f64::NAN) * 1e3
    }
    fn print(&self, case: &str) {
        println!(
            "{case:<34} | {:>3} {:>3} {:>3} {:>3} {:>3} | median {:.3} mm (all: {:.3}) | located > 5 mm off: {}",
            self.by_status[0],
            self.by_status[1],
            self.by_status[2],
            self.by_status[3],
            self.by_status[4],
            self.median_mm(),
            self.median_all_mm(),
            self.located_over_5mm
        );
    }
}

/// Picks of each source at the sensors `keep(i)`, with noise, one of them delayed by `late` when
/// given, in a medium of (v_h, v_z).
struct Case {
    drop: usize,
    late_s: f64,
    vh: f64,
    vz: f64,
}

fn run_case(case: &Case, locator: &Locator, seed: u64) -> Tally {
    let array = SensorArray::paper_six();
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
    let noise = Normal::new(0.0, SIGMA).unwrap();
    let mut t = Tally::default();
    for (e, x) in sources(seed).iter().enumerate() {
        let t0 = 1e-3 * e as f64;
        let mut obs: Vec<Observation> = array
            .sensors
            .iter()
            .map(|s| Observation {
                sensor: s.position,
                arrival_s: t0 + travel(x, &s.position, case.vh, case.vz) + noise.sample(&mut rng),
            })
            .collect();
        for _ in 0..case.drop {
            let k = rng.random_range(0..obs.len());
            obs.remove(k);
        }
        let late = if case.late_s > 0.0 {
            let k = rng.random_range(0..obs.len());
            obs[k].arrival_s += case.late_s;
            Some(k)
        } else {
            None
        };
        let l = locator.locate(&obs);
        t.add(&l, x);
        if let Some(k) = late {
            if l.rejected.len() == 1 && l.rejected[0].index == k {
                t.bad_pick_found += 1;
            }
        }
        if l.rejected.iter().any(|r| Some(r.index) != late) {
            t.good_pick_rejected += 1;
        }
    }
    t
}

fn config(vh: f64, vz: Option<f64>, guard: bool) -> LocateConfig {
    let mut cfg = LocateConfig::new(vh, Specimen::PAPER);
    cfg.pick_sigma_s = Some(SIGMA);
    cfg.vp_vertical_m_s = vz;
    if !guard {
        cfg.blunder_s = 0.0;
    }
    cfg
}

fn locator(vh: f64, vz: Option<f64>, guard: bool) -> Locator {
    Locator::new(config(vh, vz, guard)).unwrap()
}

fn iso(drop: usize, late_s: f64) -> Case {
    let v = default_vp();
    Case {
        drop,
        late_s,
        vh: v,
        vz: v,
    }
}

fn header() {
    println!(
        "{:<34} | loc amb poo out fai |",
        format!("case ({N} sources, σ {:.1} µs)", SIGMA * 1e6)
    );
}

/// Six clean picks. Without the blunder guard nearly all are located, sub-millimetre; with it
/// (the default) the events that rest on one weakly checked pick are flagged instead.
///
/// Bounds: a good event fails the χ² test at 0.999 with probability 1e-3 (≤ 2 of 150 with
/// probability > 99.9 %); with the 3 mm semi-axis limit a located event is more than 5 mm off
/// with probability < 1e-4 (see `LocateConfig::max_semi_axis_m`), so none of 150 is allowed.
#[test]
fn six_clean_picks() {
    header();
    let off = run_case(&iso(0, 0.0), &locator(default_vp(), None, false), 11);
    off.print("six picks, no blunder guard");
    let on = run_case(&iso(0, 0.0), &locator(default_vp(), None, true), 11);
    on.print("six picks, 5 µs blunder guard");
    assert!(off.by_status[0] >= N - 2, "{off:?}");
    assert!(off.median_mm() < 1.0);
    assert_eq!(off.located_over_5mm + on.located_over_5mm, 0);
    assert_eq!(off.good_pick_rejected, 0);
}

/// One pick 5 µs late among six (the case): the robust fit and leave-one-out find it,
/// and no located event is more than 5 mm off. Requirements of the issue: median error ≤ 1 mm,
/// the bad pick identified in ≥ 95 % of the events, none more than 5 mm off called located.
#[test]
fn one_late_pick_among_six() {
    header();
    for guard in [true, false] {
        let t = run_case(&iso(0, 5e-6), &locator(default_vp(), None, guard), 11);
        t.print(if guard {
            "six, one 5 µs late (guard)"
        } else {
            "six, one 5 µs late (no guard)"
        });
        println!(
            "  bad pick identified in {} of {N}; events with a good pick rejected: {}",
            t.bad_pick_found, t.good_pick_rejected
        );
        assert!(t.bad_pick_found as f64 >= 0.95 * N as f64, "{t:?}");
        assert!(t.median_mm() <= 1.0);
        if guard {
            assert_eq!(t.located_over_5mm, 0, "{t:?}");
        }
    }
}

/// Four and five of six picks (a sensor or two missed the event): none more than 5 mm off is
/// called located, with or without the blunder guard; the ambiguous ones are flagged.
#[test]
fn four_and_five_picks() {
    header();
    for (drop, name) in [(1, "five of six"), (2, "four of six")] {
        for guard in [true, false] {
            let t = run_case(&iso(drop, 0.0), &locator(default_vp(), None, guard), 11);
            t.print(&format!("{name}{}", if guard { " (guard)" } else { "" }));
            assert_eq!(t.located_over_5mm, 0, "{name} guard {guard}: {t:?}");
        }
    }
}

/// A transversely isotropic core (v_h = 3500 m/s in the bedding, v_z = 3000 m/s across it):
/// the elliptical model recovers the sources as the isotropic one does in an isotropic core;
/// the isotropic model (with v_h, or with the mean) is biased, and the test prints by how much
/// (the "all" median: every event with a position, whatever its status).
#[test]
fn anisotropic_velocity() {
    let (vh, vz) = (3500.0, 3000.0);
    let case = Case {
        drop: 0,
        late_s: 0.0,
        vh,
        vz,
    };
    header();
    let ell = run_case(&case, &locator(vh, Some(vz), false), 5);
    ell.print("anisotropic picks, elliptical model");
    let iso_h = run_case(&case, &locator(vh, None, false), 5);
    iso_h.print("same picks, isotropic v_h");
    let mut cfg = config(0.5 * (vh + vz), None, false);
    cfg.pick_sigma_s = None; // no test: show the bias of every event
    let iso_mean = run_case(&case, &Locator::new(cfg).unwrap(), 5);
    iso_mean.print("same picks, isotropic mean, no test");
    assert!(
        ell.by_status[0] >= N - 2 && ell.median_mm() < 1.0,
        "{ell:?}"
    );
    assert_eq!(ell.located_over_5mm, 0);
    // The isotropic model cannot fit these picks to 0.1 µs: most events fail its test, and with
    // no test their positions are biased well beyond the elliptical model's error.
    assert!(iso_h.by_status[0] < N / 2, "{iso_h:?}");
    assert!(
        iso_mean.median_all_mm() > 2.0 * ell.median_mm(),
        "{iso_mean:?}"
    );
}

/// Picks of `n` sources in a medium (v_h, v_z), 10 % of them with one pick 5 µs late.
fn picks_for_fit(vh: f64, vz: f64, seed: u64) -> Vec<Vec<Observation>> {
    let array = SensorArray::paper_six();
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
    let noise = Normal::new(0.0, SIGMA).unwrap();
    sources(seed)
        .iter()
        .enumerate()
        .map(|(e, x)| {
            let mut obs: Vec<Observation> = array
                .sensors
                .iter()
                .map(|s| Observation {
                    sensor: s.position,
                    arrival_s: 1e-3 * e as f64
                        + travel(x, &s.position, vh, vz)
                        + noise.sample(&mut rng),
                })
                .collect();
            if e % 10 == 3 {
                let k = rng.random_range(0..obs.len());
                obs[k].arrival_s += 5e-6;
            }
            obs
        })
        .collect()
}

/// The velocity fitted from the picks alone, started 10 % off: within 3 σ of the truth (σ the
/// fit's own a-posteriori standard deviation), with σ under 1 % of v; the elliptical fit,
/// started at 3250 m/s for both, recovers both speeds within 3 σ. The late picks must not bias it (they are screened out).
#[test]
fn velocity_fitted_from_the_picks() {
    use demae::sensors::{fit_velocity, FitModel};
    let v = default_vp();
    let events = picks_for_fit(v, v, 21);
    let start = config(0.9 * v, None, true);
    let f = fit_velocity(&start, &events, FitModel::Isotropic).unwrap();
    println!(
        "isotropic: true {v:.1} m/s, fitted {:.1} ± {:.1} m/s from {} events ({} picks),          σ̂/σ {:.3}, {} Gauss–Newton iterations",
        f.vp_m_s,
        f.vp_sigma_m_s,
        f.n_events,
        f.n_picks,
        f.sigma_ratio.unwrap(),
        f.iterations
    );
    assert!((f.vp_m_s - v).abs() < 3.0 * f.vp_sigma_m_s, "{f:?}");
    assert!(f.vp_sigma_m_s < 0.01 * v);
    // Screening worked: the a-posteriori σ is the pick noise's (a late pick left in would
    // inflate it several-fold); a χ² ratio of 1 has a spread of ~sqrt(2/dof) ≈ 0.06 here.
    assert!((f.sigma_ratio.unwrap() - 1.0).abs() < 0.25, "{f:?}");

    let (vh, vz) = (3500.0, 3000.0);
    let events = picks_for_fit(vh, vz, 22);
    let mut start = config(3250.0, Some(3250.0), true);
    start.vp_vertical_m_s = Some(3250.0);
    let f = fit_velocity(&start, &events, FitModel::Elliptical).unwrap();
    let (fz, sz) = (f.vp_vertical_m_s.unwrap(), f.vp_vertical_sigma_m_s.unwrap());
    println!(
        "elliptical: true {vh:.0} / {vz:.0} m/s, fitted {:.1} ± {:.1} / {fz:.1} ± {sz:.1} m/s          (correlation {:.2}), σ̂/σ {:.3}",
        f.vp_m_s,
        f.vp_sigma_m_s,
        f.correlation.unwrap(),
        f.sigma_ratio.unwrap()
    );
    assert!((f.vp_m_s - vh).abs() < 3.0 * f.vp_sigma_m_s, "{f:?}");
    assert!((fz - vz).abs() < 3.0 * sz, "{f:?}");
    // Informative: the 7 % wrong start is excluded at more than 2 σ (v_h is the weaker one:
    // the six sensors' horizontal paths are short).
    assert!(250.0 > 2.0 * f.vp_sigma_m_s && 250.0 > 2.0 * sz, "{f:?}");
}
