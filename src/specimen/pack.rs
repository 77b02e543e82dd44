//! Sphere packings.

use crate::engine::{Particles, Vec3};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// A box of spheres on a jittered simple-cubic lattice: `nx × ny × nz` sites at spacing
/// `spacing` [m], radii uniform in [rmin, rmin·ratio] scaled so that the largest radius is
/// `0.5·spacing·(1 + overlap)`; each centre is jittered by up to `jitter`·spacing. A quick,
/// reproducible, bonded-pack stand-in for tests and benchmarks; the specimen builder makes the
/// real random dense packing.
#[allow(clippy::too_many_arguments)]
pub fn jittered_lattice(
    nx: usize,
    ny: usize,
    nz: usize,
    rmin: f64,
    ratio: f64,
    density: f64,
    jitter: f64,
    seed: u64,
) -> Particles {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let rmax = rmin * ratio;
    let spacing = 2.0 * rmax;
    let mut p = Particles::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let r = rng.random_range(rmin..=rmax);
                let jit = Vec3::new(
                    rng.random_range(-1.0..=1.0),
                    rng.random_range(-1.0..=1.0),
                    rng.random_range(-1.0..=1.0),
                ) * (jitter * spacing);
                let c = Vec3::new(i as f64, j as f64, k as f64) * spacing
                    + Vec3::new(rmax, rmax, rmax)
                    + jit;
                p.add_sphere(c, r, density);
            }
        }
    }
    p
}

use crate::engine::{ContactModel, Engine, EngineConfig, EngineError, Timestep, Wall};
use serde::{Deserialize, Serialize};

/// Settings of the cylinder packing (SI units).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CylinderPackSpec {
    /// Specimen radius [m] and height [m].
    pub radius: f64,
    pub height: f64,
    /// Smallest sphere radius [m] and the ratio R_max/R_min (radii uniform in between).
    pub rmin: f64,
    pub ratio: f64,
    /// Particle density [kg/m³] and modulus [Pa] (the real ones: the pack relaxes with them).
    pub density: f64,
    pub modulus: f64,
    pub stiffness_ratio: f64,
    /// Porosity assumed to choose the number of spheres (the final one results from the packing).
    pub porosity_guess: f64,
    /// Isotropic stress at which the radius expansion stops [Pa] (small: low locked-in stress).
    pub target_stress: f64,
    pub seed: u64,
}

/// What the packing produced, for the run's summary (its `pack` object) and the pack cache.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackReport {
    pub particles: usize,
    pub porosity: f64,
    pub mean_coordination: f64,
    /// Mean coordination number in five slices along the height (bottom first).
    pub coordination_by_height: Vec<f64>,
    /// Mean coordination number in four rings from the axis out.
    pub coordination_by_radius: Vec<f64>,
    /// Porosity in five slices along the height.
    pub porosity_by_height: Vec<f64>,
    /// Spheres with fewer than 3 contacts.
    pub floaters: usize,
    /// Isotropic stress on the mould at the end [Pa].
    pub final_stress: f64,
    pub steps: u64,
    pub wall_time_s: f64,
}

/// Radius expansion inside a rigid, frictionless cylinder and platens: spheres are placed at
/// random with radii shrunk to a 30 % solid fraction, then grown step by step with the DEM
/// relaxing them (frictionless, damping 0.7) until the isotropic stress on the mould reaches
/// `target_stress`; then held there by a radius servo until the unbalanced force is small.
/// Frictionless growth gives a dense, isotropic pack; stopping at a small stress keeps the
/// locked-in stress low. Same seed, same pack, for any thread count.
pub fn cylinder_pack(
    spec: &CylinderPackSpec,
    threads: Option<usize>,
) -> Result<(Particles, PackReport), EngineError> {
    let t0 = std::time::Instant::now();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(spec.seed);
    let rmax = spec.rmin * spec.ratio;
    let vol = std::f64::consts::PI * spec.radius * spec.radius * spec.height;
    // E[r³] for r uniform in [a, b] = (b⁴ − a⁴)/(4(b − a))
    let er3 = if spec.ratio > 1.0 {
        (rmax.powi(4) - spec.rmin.powi(4)) / (4.0 * (rmax - spec.rmin))
    } else {
        spec.rmin.powi(3)
    };
    let mean_vol = 4.0 / 3.0 * std::f64::consts::PI * er3;
    let n = ((1.0 - spec.porosity_guess) * vol / mean_vol).round() as usize;
    let phi0 = 0.30f64;
    let s0 = (phi0 / (1.0 - spec.porosity_guess)).cbrt();
    let mut p = Particles::new();
    for _ in 0..n {
        let r = rng.random_range(spec.rmin..=rmax) * s0;
        // uniform in the disc by rejection, inset by the radius
        let (x, y) = loop {
            let x = rng.random_range(-1.0..1.0f64);
            let y = rng.random_range(-1.0..1.0f64);
            if x * x + y * y <= 1.0 {
                break (x * (spec.radius - r), y * (spec.radius - r));
            }
        };
        let z = rng.random_range(r..(spec.height - r));
        p.add_sphere(Vec3::new(x, y, z), r, spec.density);
    }
    let walls = vec![
        Wall::cylinder(0.0, 0.0, spec.radius, 0.0),
        Wall::plane(Vec3::zeros(), Vec3::z(), 0.0),
        Wall::plane(Vec3::new(0.0, 0.0, spec.height), -Vec3::z(), 0.0),
    ];
    let mut cfg = EngineConfig::new(ContactModel {
        modulus: spec.modulus,
        stiffness_ratio: spec.stiffness_ratio,
        friction: 0.0,
    });
    cfg.damping = 0.7;
    cfg.timestep = Timestep::Auto { safety: 0.8 };
    cfg.skin = 0.1 * spec.rmin;
    cfg.track_energy = false;
    cfg.threads = threads;
    let mut e = Engine::new(p, vec![], walls, cfg)?;
    let wall_stress = |e: &Engine| {
        let w = e.walls();
        let a_end = std::f64::consts::PI * spec.radius * spec.radius;
        let a_side = 2.0 * std::f64::consts::PI * spec.radius * spec.height;
        (w[1].force.z.abs() / a_end + w[2].force.z.abs() / a_end + 2.0 * w[0].radial_force / a_side)
            / 4.0
    };
    // 1. growth: the solid fraction from 0.30 to the guess in `grow_steps`, whatever the stress
    //    (while the spheres rearrange, the mould stress is mostly collisions);
    // 2. a servo on the radii brings the smoothed mould stress to the target (shrinking them when
    //    the guess over-jammed the pack) and holds it until it has stayed within 5 % for 300 steps.
    let grow_steps = 2000u64;
    let k_grow = (1.0 / s0).powf(1.0 / grow_steps as f64);
    let mut steps = 0u64;
    let max_steps = 12_000u64;
    let mut settled = 0;
    let mut smooth = 0.0;
    while steps < max_steps {
        e.step()?;
        steps += 1;
        let s = wall_stress(&e);
        smooth += (s - smooth) / 50.0;
        if steps.is_multiple_of(250) && log::log_enabled!(log::Level::Debug) {
            let w = e.walls();
            let a_end = std::f64::consts::PI * spec.radius * spec.radius;
            log::debug!(
                "pack step {steps} stress {s:.3e} smooth {smooth:.3e} bottom {:.3e} top {:.3e} side {:.3e}",
                -w[1].force.z / a_end,
                w[2].force.z / a_end,
                w[0].radial_force / (2.0 * std::f64::consts::PI * spec.radius * spec.height)
            );
        }
        if steps <= grow_steps {
            e.scale_radii(k_grow);
            continue;
        }
        // relative radius change per step ∝ the relative stress error (on the larger of the two,
        // so that a large overshoot is undone at the limited rate, not all at once)
        let err = (spec.target_stress - smooth) / spec.target_stress.max(smooth);
        e.scale_radii(1.0 + (err * 2e-5).clamp(-2e-5, 2e-5));
        if err.abs() < 0.05 {
            settled += 1;
        } else {
            settled = 0;
        }
        if settled > 300 {
            break;
        }
    }
    let final_stress = wall_stress(&e);
    let report = pack_report(&e, spec, steps, final_stress, t0.elapsed().as_secs_f64());
    let mut out = e.particles.clone();
    out.sort_spatially(2.0 * rmax);
    for i in 0..out.len() {
        out.vel[i] = Vec3::zeros();
        out.angvel[i] = Vec3::zeros();
    }
    Ok((out, report))
}

fn pack_report(
    e: &Engine,
    spec: &CylinderPackSpec,
    steps: u64,
    final_stress: f64,
    wall: f64,
) -> PackReport {
    let p = &e.particles;
    let n = p.len();
    // coordination from the geometry: every pair that overlaps
    let mut coord = vec![0u32; n];
    for (i, j) in crate::engine::neighbors::candidate_pairs(&p.pos, &p.radius, 0.0) {
        coord[i as usize] += 1;
        coord[j as usize] += 1;
    }
    if log::log_enabled!(log::Level::Debug) {
        let mut engine_count = 0usize;
        e.for_each_contact_pair(|_, _| engine_count += 1);
        log::debug!(
            "geometric contacts {} vs engine contacts {engine_count}",
            coord.iter().map(|&c| c as usize).sum::<usize>() / 2
        );
    }
    let sphere_vol = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let vol = std::f64::consts::PI * spec.radius * spec.radius * spec.height;
    let solid: f64 = p.radius.iter().map(|&r| sphere_vol(r)).sum();
    let mut zc = vec![(0.0, 0usize); 5];
    let mut zs = [0.0; 5];
    let mut rc = vec![(0.0, 0usize); 4];
    #[allow(clippy::needless_range_loop)]
    for i in 0..n {
        let x = &p.pos[i];
        let zb = ((x.z / spec.height * 5.0) as usize).min(4);
        let rho = (x.x * x.x + x.y * x.y).sqrt();
        // rings of equal area
        let rb = (((rho / spec.radius).powi(2) * 4.0) as usize).min(3);
        zc[zb].0 += coord[i] as f64;
        zc[zb].1 += 1;
        zs[zb] += sphere_vol(p.radius[i]);
        rc[rb].0 += coord[i] as f64;
        rc[rb].1 += 1;
    }
    let mean = |v: &[(f64, usize)]| {
        v.iter()
            .map(|(s, c)| if *c > 0 { s / *c as f64 } else { 0.0 })
            .collect()
    };
    PackReport {
        particles: n,
        porosity: 1.0 - solid / vol,
        mean_coordination: coord.iter().map(|&c| c as f64).sum::<f64>() / n as f64,
        coordination_by_height: mean(&zc),
        coordination_by_radius: mean(&rc),
        porosity_by_height: zs.iter().map(|s| 1.0 - s / (vol / 5.0)).collect(),
        floaters: coord.iter().filter(|&&c| c < 3).count(),
        final_stress,
        steps,
        wall_time_s: wall,
    }
}
