//! The membrane pressed on a rigid bundle of spheres: the confining stress transmitted through the
//! contacts matches the applied pressure within 2 % once equilibrated (the figure).

use demae::engine::membrane::{Membrane, MembraneSpec};
use demae::engine::{Particles, Vec3};

/// One membrane step without an engine; its forces on the spheres go into `p.ext_force`.
fn step_alone(m: &mut Membrane, p: &mut Particles, dt: f64, zb: f64, zt: f64) {
    let mut f = std::mem::take(&mut p.ext_force);
    f.iter_mut().for_each(|x| *x = demae::engine::Vec3::zeros());
    m.step_with(p, dt, zb, zt, &mut f);
    p.ext_force = f;
}

/// SplitMix64 in [0, 1).
fn rnd(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// The outer shell of a specimen of radius `rad` and height `h`, held fixed (velocity-controlled):
/// layers of spheres with radii 1.0–1.67 mm, the bottom one resting on z = 0 and the top one on
/// z = h; in each layer three staggered rings, the outer one touching the cylinder r = rad from
/// inside, the two behind it blocking the holes of the outer one (as the inner spheres of a
/// specimen do), so that the membrane can sink into the surface voids but not through them.
fn bundle(rad: f64, h: f64, seed: u64) -> Particles {
    let mut s = seed;
    let mut p = Particles::new();
    let n_layers = 9;
    for layer in 0..n_layers {
        for ring in 0..3 {
            let mut th = 0.37 * layer as f64 + 0.5 * ring as f64;
            let end = th + 2.0 * std::f64::consts::PI;
            let base = rad - 1.35e-3 - 2.4e-3 * ring as f64;
            let mut r_prev = 0.0;
            loop {
                let r = 1.0e-3 + 0.67e-3 * rnd(&mut s);
                th += (r_prev + r) / base;
                if th + r / base > end {
                    break;
                }
                let rho = if ring == 0 { rad - r } else { base };
                let z = if layer == 0 {
                    r
                } else if layer == n_layers - 1 {
                    h - r
                } else {
                    h * layer as f64 / (n_layers - 1) as f64
                };
                let i = p.add_sphere(Vec3::new(rho * th.cos(), rho * th.sin(), z), r, 2650.0);
                p.fixed[i as usize] = true;
                r_prev = r;
            }
        }
    }
    p
}

fn transmitted_after(p_conf: f64) -> (f64, f64, f64, usize) {
    let (rad, h) = (0.025, 0.02);
    let spec = MembraneSpec {
        radius: rad,
        pressure: p_conf,
        ..MembraneSpec::default()
    };
    let mut m = Membrane::new(&spec, 0.0, h).unwrap();
    let mut parts = bundle(rad, h, 7);
    let mut hist = Vec::new();
    for _ in 0..6000 {
        for f in parts.ext_force.iter_mut() {
            *f = Vec3::zeros();
        }
        step_alone(&mut m, &mut parts, 1e-7, 0.0, h);
        hist.push(m.transmitted_stress());
    }
    let mean = |w: &[f64]| w.iter().sum::<f64>() / w.len() as f64;
    let last = &hist[hist.len() - 500..];
    let before = &hist[hist.len() - 1000..hist.len() - 500];
    let drift = (mean(last) - mean(before)).abs();
    let worst = last.iter().map(|x| (x - p_conf).abs()).fold(0.0, f64::max);
    (mean(last), drift, worst, m.contacts())
}

#[test]
fn transmitted_stress_matches_pressure_within_2_percent() {
    for p in [0.5e6, 6.0e6] {
        let (s, drift, worst, n) = transmitted_after(p);
        println!(
            "p = {p:.3e} Pa: transmitted {s:.4e} Pa (ratio {:.5}), drift {drift:.2e}, worst step {worst:.2e}, {n} contacts",
            s / p
        );
        // equilibrated: the mean of the last 500 steps differs from that of the 500 before by
        // less than 0.2 % of p (what is left is the chatter of contacts switching between facets)
        assert!(drift < 2e-3 * p, "not settled: drift {drift}");
        // and every one of the last 500 steps is within the 2 % on its own
        assert!(worst < 0.02 * p, "worst step off by {worst}");
        // 2 %: the acceptance figure. What can differ from p: the hoop tension of the rubber
        // (Y·t·ε/R ≈ 10 Pa here) and the angle between the radial directions at the spheres and at
        // the triangles (≈ (ℓ/2R)² ≈ 0.3 %).
        assert!((s / p - 1.0).abs() < 0.02, "ratio {}", s / p);
    }
}

/// Same inputs, same bits: contacts, merge rule and rebuilds run in a fixed order.
#[test]
fn deterministic_with_contacts() {
    let run = || {
        let spec = MembraneSpec {
            pressure: 2e6,
            ..MembraneSpec::default()
        };
        let mut m = Membrane::new(&spec, 0.0, 0.02).unwrap();
        let mut parts = bundle(0.025, 0.02, 9);
        for _ in 0..500 {
            for f in parts.ext_force.iter_mut() {
                *f = Vec3::zeros();
            }
            step_alone(&mut m, &mut parts, 1e-7, 0.0, 0.02);
        }
        (
            m.vertices().to_vec(),
            parts.ext_force.clone(),
            m.transmitted_stress(),
        )
    };
    assert_eq!(run(), run());
}
