//! Cost of a membrane step on a φ50×100 mm specimen with ~2,800 spheres against the membrane
//! (12,000 spheres in all). A timing, not a check: run it in release, on an idle machine:
//! `cargo test --release --test membrane_cost -- --ignored --nocapture`.

use demae::engine::membrane::{Membrane, MembraneSpec};
use demae::engine::{Particles, Vec3};
use std::time::Instant;

/// One membrane step without an engine; its forces on the spheres go into `p.ext_force`.
fn step_alone(m: &mut Membrane, p: &mut Particles, dt: f64, zb: f64, zt: f64) {
    let mut f = std::mem::take(&mut p.ext_force);
    f.iter_mut().for_each(|x| *x = demae::engine::Vec3::zeros());
    m.step_with(p, dt, zb, zt, &mut f);
    p.ext_force = f;
}

fn rnd(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Three staggered rings of spheres (radii 1.0–1.67 mm) per layer, the outer one touching r = rad,
/// then random interior spheres up to `total`.
fn specimen(rad: f64, h: f64, total: usize) -> (Particles, usize) {
    let mut s = 11;
    let mut p = Particles::new();
    let n_layers = 50;
    let mut outer = 0;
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
                let z = (h - 2.0 * r) * layer as f64 / (n_layers - 1) as f64 + r;
                p.add_sphere(Vec3::new(rho * th.cos(), rho * th.sin(), z), r, 2650.0);
                if ring == 0 {
                    outer += 1;
                }
                r_prev = r;
            }
        }
    }
    while p.len() < total {
        let (rho, th, z) = (
            0.017 * rnd(&mut s).sqrt(),
            std::f64::consts::TAU * rnd(&mut s),
            h * rnd(&mut s),
        );
        p.add_sphere(Vec3::new(rho * th.cos(), rho * th.sin(), z), 1.3e-3, 2650.0);
    }
    for f in p.fixed.iter_mut() {
        *f = true;
    }
    (p, outer)
}

#[test]
#[ignore]
fn cost_per_step_phi50x100() {
    // inside a thread pool, as the engine steps it (its contact pass is parallel)
    for threads in [1, 2] {
        println!("{threads} thread(s):");
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(measure);
    }
}

fn measure() {
    let (rad, h) = (0.025, 0.1);
    let (mut parts, outer) = specimen(rad, h, 12_000);
    let spec = MembraneSpec {
        radius: rad,
        pressure: 6e6,
        ..MembraneSpec::default()
    };
    let mut m = Membrane::new(&spec, 0.0, h).unwrap();
    let dt = 1e-7;
    for _ in 0..3000 {
        step_alone(&mut m, &mut parts, dt, 0.0, h);
    }
    let (n, rings) = m.grid_size();
    let steps = 3000;
    let rb0 = m.rebuilds();
    let tm0 = m.times();
    let t = Instant::now();
    for _ in 0..steps {
        step_alone(&mut m, &mut parts, dt, 0.0, h);
    }
    let per = t.elapsed().as_secs_f64() / steps as f64;
    let rebuilt = m.rebuilds() - rb0;
    let tm = m.times();
    println!(
        "per step [ms]: candidates {:.3}, elastic+pressure {:.3}, contacts {:.3}, integrate {:.3}",
        (tm.candidates - tm0.candidates) * 1e3 / steps as f64,
        (tm.elastic_pressure - tm0.elastic_pressure) * 1e3 / steps as f64,
        (tm.contacts - tm0.contacts) * 1e3 / steps as f64,
        (tm.integrate - tm0.integrate) * 1e3 / steps as f64,
    );
    let t = Instant::now();
    for _ in 0..200 {
        m.invalidate_candidates();
        step_alone(&mut m, &mut parts, dt, 0.0, h);
    }
    let with_rebuild = t.elapsed().as_secs_f64() / 200.0;
    println!(
        "{} spheres, {outer} in the outer ring; membrane {n}×{rings} nodes, {} triangles",
        parts.len(),
        m.triangles().len()
    );
    println!(
        "candidates: {} spheres, {} pairs; {} contacts; transmitted/p = {:.4}",
        m.candidate_spheres(),
        m.candidate_pairs(),
        m.contacts(),
        m.transmitted_stress() / 6e6
    );
    println!(
        "step {:.3} ms ({rebuilt} rebuilds in {steps} steps); a step with a rebuild {:.3} ms",
        per * 1e3,
        with_rebuild * 1e3
    );
}
