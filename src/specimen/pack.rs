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

use crate::engine::{ContactModel, Engine, EngineConfig, EngineError, Timestep, Wall, WallShape};
use serde::{Deserialize, Serialize};

/// How the specimen's material is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Genesis {
    /// PFC practice: pack a larger vessel, keep the spheres whose centres lie inside the specimen
    /// cylinder, then press the few that stick out into the rigid mould. The cut has no skin;
    /// the pressing so far brings one back (measured: skin/core porosity 0.486/0.368 at full
    /// resolution, the mould's 0.482/0.372), so it is not the default yet.
    Carved,
    /// Grown against the rigid mould itself (an ordered, looser skin about a diameter thick).
    #[default]
    Mould,
}

impl Genesis {
    pub fn as_str(self) -> &'static str {
        match self {
            Genesis::Carved => "carved",
            Genesis::Mould => "mould",
        }
    }
}

impl std::str::FromStr for Genesis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "carved" => Ok(Genesis::Carved),
            "mould" => Ok(Genesis::Mould),
            _ => Err("must be \"carved\" or \"mould\"".into()),
        }
    }
}

/// The order the spheres are numbered in while they grow: the order their places were drawn
/// (`drawn`, the default, the packs every calibration so far was made on) or along the cells of
/// space (`spatial`: neighbours close in memory, so the growth's passes read them from cache: the
/// 95k-sphere specimen packs 1.5-1.7x faster). The same spheres at the same places either way; the
/// forces are then summed in another order, so the growth ends in another realisation of the same
/// pack (measured on the paper's specimen: porosity 0.3933 against 0.3931, q_peak 2.4-3.5 % higher
/// at each of the four pressures, within the 2.9 % seed-to-seed spread). The finished pack is
/// numbered in space either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    #[default]
    Drawn,
    Spatial,
}

impl Placement {
    /// The default (so that a spec, its cache key and the scene echo leave it out).
    pub fn is_drawn(&self) -> bool {
        *self == Placement::Drawn
    }
}

impl std::str::FromStr for Placement {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "drawn" => Ok(Placement::Drawn),
            "spatial" => Ok(Placement::Spatial),
            _ => Err("must be \"drawn\" or \"spatial\"".into()),
        }
    }
}

/// Margin of the carved genesis's vessel beyond the specimen, on the side and at each end, in
/// largest sphere diameters: the layering a rigid wall imposes on a random pack decays within
/// about three diameters, so the material carved from ≥ 3 d_max inside the vessel has none.
pub const VESSEL_MARGIN_DIAMETERS: f64 = 3.0;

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
    /// Carved from a larger vessel (default) or grown in the mould.
    pub genesis: Genesis,
    /// The spheres' numbering while they grow (left out of the cache key when `drawn`, so that
    /// the packs cached before the option keep their keys).
    #[serde(skip_serializing_if = "Placement::is_drawn")]
    pub placement: Placement,
}

/// What the packing produced, for the run's summary (its `pack` object) and the pack cache.
/// Porosities count each sphere's whole volume in the slice or ring of its centre (a carved
/// sphere sticking out included): the material's density, unbiased by a random cut.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackReport {
    pub particles: usize,
    pub porosity: f64,
    pub mean_coordination: f64,
    /// Mean coordination number in five slices along the height (bottom first).
    pub coordination_by_height: Vec<f64>,
    /// Mean coordination number in four rings of equal area from the axis out.
    pub coordination_by_radius: Vec<f64>,
    /// Porosity in five slices along the height (equal volumes).
    pub porosity_by_height: Vec<f64>,
    /// Porosity in the same four rings as `coordination_by_radius`.
    #[serde(default)]
    pub porosity_by_radius: Vec<f64>,
    /// Porosity of the skin (centres within one largest diameter of a face: the side or an end)
    /// and of the core (centres more than two largest diameters from every face; absent when the
    /// specimen has none).
    #[serde(default)]
    pub porosity_skin_core: Vec<f64>,
    /// The spheres' density and the specimen's bulk density (their mass over the cylinder's
    /// volume) [kg/m³], as the run uses them (0 in caches older than these fields).
    #[serde(default)]
    pub particle_density_kg_m3: f64,
    #[serde(default)]
    pub bulk_density_kg_m3: f64,
    /// Spheres with fewer than 3 contacts.
    pub floaters: usize,
    /// Isotropic stress on the mould at the end [Pa].
    pub final_stress: f64,
    pub steps: u64,
    pub wall_time_s: f64,
    /// "carved" or "mould".
    #[serde(default)]
    pub genesis: Genesis,
    /// "spatial" when the spheres grew numbered in space (absent: "drawn").
    #[serde(default, skip_serializing_if = "Placement::is_drawn")]
    pub placement: Placement,
    /// Carved: the spheres in the vessel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vessel_particles: Option<usize>,
    /// Carved: the coordination of the kept spheres by ring (as `coordination_by_radius`)
    /// counting all their neighbours in the vessel, before the cut: what the cut takes away.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vessel_coordination_by_radius: Option<Vec<f64>>,
    /// Carved: the same by height slice.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vessel_coordination_by_height: Option<Vec<f64>>,
    /// Carved: the vessel's stress at the end of its packing [Pa].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vessel_stress: Option<f64>,
    /// Carved: porosity and coordination by ring and by slice of the cut, the kept spheres at
    /// their vessel positions (contacts inside the specimen only), before the mould is closed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cut_porosity_by_radius: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cut_porosity_by_height: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cut_coordination_by_radius: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cut_porosity_skin_core: Option<Vec<f64>>,
    /// Carved: steps of closing the mould and holding the stress (included in `steps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relax_steps: Option<u64>,
}

/// The packing engine's settings: frictionless, damping 0.7, automatic timestep.
fn pack_config(spec: &CylinderPackSpec, threads: Option<usize>) -> EngineConfig {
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
    cfg
}

/// Rigid frictionless mould: a cylinder of `radius` about the z axis, platens at `z0` and `z1`
/// (index 0 the cylinder, 1 the bottom, 2 the top).
fn mould_walls(radius: f64, z0: f64, z1: f64) -> Vec<Wall> {
    vec![
        Wall::cylinder(0.0, 0.0, radius, 0.0),
        Wall::plane(Vec3::new(0.0, 0.0, z0), Vec3::z(), 0.0),
        Wall::plane(Vec3::new(0.0, 0.0, z1), -Vec3::z(), 0.0),
    ]
}

/// Mean isotropic stress on a mould of `mould_walls`.
fn mould_stress(e: &Engine) -> f64 {
    let w = e.walls();
    let (radius, z0, z1) = mould_geometry(w);
    let a_end = std::f64::consts::PI * radius * radius;
    let a_side = 2.0 * std::f64::consts::PI * radius * (z1 - z0);
    (w[1].force.z.abs() / a_end + w[2].force.z.abs() / a_end + 2.0 * w[0].radial_force / a_side)
        / 4.0
}

fn mould_geometry(w: &[Wall]) -> (f64, f64, f64) {
    let radius = match w[0].shape {
        WallShape::Cylinder { radius, .. } => radius,
        WallShape::Plane { .. } => unreachable!("wall 0 of the mould is the cylinder"),
    };
    (
        radius,
        w[1].plane_z().unwrap_or(0.0),
        w[2].plane_z().unwrap_or(0.0),
    )
}

/// Radius expansion inside a rigid, frictionless cylinder of `radius` × `height` with platens:
/// spheres are placed at random with radii shrunk to a 30 % solid fraction, then grown step by
/// step with the DEM relaxing them (frictionless, damping 0.7) until the isotropic stress on the
/// mould reaches `target_stress`; then held there by a radius servo until the unbalanced force
/// is small. Returns the engine (for the report) and the steps taken.
fn grow_in_mould(
    spec: &CylinderPackSpec,
    radius: f64,
    height: f64,
    threads: Option<usize>,
) -> Result<(Engine, u64), EngineError> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(spec.seed);
    let rmax = spec.rmin * spec.ratio;
    let vol = std::f64::consts::PI * radius * radius * height;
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
                break (x * (radius - r), y * (radius - r));
            }
        };
        let z = rng.random_range(r..(height - r));
        p.add_sphere(Vec3::new(x, y, z), r, spec.density);
    }
    if spec.placement == Placement::Spatial {
        // numbered in space rather than in the order they were drawn, so that the growth's
        // passes read neighbours from cache (the rebuild keeps no order of its own)
        p.sort_spatially(2.0 * rmax * s0);
    }
    let mut e = Engine::new(
        p,
        vec![],
        mould_walls(radius, 0.0, height),
        pack_config(spec, threads),
    )?;
    // 1. growth: the solid fraction from 0.30 to the guess in `grow_steps`, whatever the stress
    //    (while the spheres rearrange, the mould stress is mostly collisions);
    // 2. a servo on the radii brings the smoothed mould stress to the target (shrinking them when
    //    the guess over-jammed the pack) and holds it until it has stayed within 5 % for 300 steps.
    let grow_steps = 2000u64;
    let k_grow = (1.0 / s0).powf(1.0 / grow_steps as f64);
    let max_steps = 12_000u64;
    let mut servo = RadiusServo::new(spec.target_stress);
    // all the steps in one entry into the engine's thread pool (as a test runs), the radius
    // changes included: stepping one at a time from outside wakes the pool every step
    let steps = e.run_with(max_steps, |e| {
        let steps = e.steps();
        let s = mould_stress(e);
        servo.observe(s);
        if steps.is_multiple_of(250) && log::log_enabled!(log::Level::Debug) {
            let w = e.walls();
            let a_end = std::f64::consts::PI * radius * radius;
            log::debug!(
                "pack step {steps} rebuilds {} dt {:.3e} stress {s:.3e} smooth {:.3e} bottom {:.3e} top {:.3e} side {:.3e}",
                e.rebuilds(),
                e.dt(),
                servo.smooth,
                -w[1].force.z / a_end,
                w[2].force.z / a_end,
                w[0].radial_force / (2.0 * std::f64::consts::PI * radius * height)
            );
        }
        if steps <= grow_steps {
            e.scale_radii(k_grow);
            return true;
        }
        !servo.hold(e, false)
    })?;
    log::debug!(
        "pack: {steps} steps, {} rebuilds, engine passes {:?}",
        e.rebuilds(),
        e.phase_times()
    );
    Ok((e, steps))
}

/// The stress servo on the radii: a relative radius change per step ∝ the relative error of the
/// smoothed mould stress (on the larger of the two, so that a large overshoot is undone at the
/// limited rate, not all at once); settled when within 5 % for 300 steps in a row.
struct RadiusServo {
    target: f64,
    smooth: f64,
    settled: u32,
}

impl RadiusServo {
    fn new(target: f64) -> Self {
        RadiusServo {
            target,
            smooth: 0.0,
            settled: 0,
        }
    }
    fn observe(&mut self, s: f64) {
        self.smooth += (s - self.smooth) / 50.0;
    }
    /// One servo step; `shrink_only` while the mould is still closing. True once settled.
    fn hold(&mut self, e: &mut Engine, shrink_only: bool) -> bool {
        let err = (self.target - self.smooth) / self.target.max(self.smooth);
        let mut k = (err * 2e-5).clamp(-2e-5, 2e-5);
        if shrink_only {
            k = k.min(0.0);
        }
        e.scale_radii(1.0 + k);
        if err.abs() < 0.05 && !shrink_only {
            self.settled += 1;
        } else {
            self.settled = 0;
        }
        self.settled > 300
    }
}

/// The specimen pack, made as `spec.genesis` says. Same seed, same pack, for any thread count.
///
/// Mould: radius expansion inside the rigid, frictionless specimen mould (see `grow_in_mould`);
/// frictionless growth gives a dense, isotropic pack, stopping at a small stress keeps the
/// locked-in stress low, but the spheres order against the mould in a looser skin.
///
/// Carved (PFC practice): the same protocol in a vessel larger than the specimen by
/// [`VESSEL_MARGIN_DIAMETERS`] largest diameters on the side and at each end; the spheres whose
/// centres lie inside the specimen cylinder are kept, moved so that the origin is at the centre
/// of the bottom face. The cut is unbiased: the volume of the kept spheres sticking out (by up
/// to a radius) balances that of the removed ones reaching in, so the cut material has no skin
/// (`cut_porosity_*` in the report) and its face is rough like a cut rock's. The contacts across
/// the cut go with the removed spheres, which releases the locked-in stress there. The test's
/// platens and membrane start on the specimen's nominal faces, so what sticks out is then
/// pressed in: a rigid frictionless mould closes from the cut's envelope onto those faces in
/// 1000 steps at fixed radii, and the radius servo brings the mould stress back to
/// `target_stress` and holds it until settled. Pressing the face flat brings back the layer no
/// centre can enter (a radius deep): the pressed specimen's skin is measured, not removed.
pub fn cylinder_pack(
    spec: &CylinderPackSpec,
    threads: Option<usize>,
) -> Result<(Particles, PackReport), EngineError> {
    let t0 = std::time::Instant::now();
    let rmax = spec.rmin * spec.ratio;
    let (mut out, report) = match spec.genesis {
        Genesis::Mould => {
            let (e, steps) = grow_in_mould(spec, spec.radius, spec.height, threads)?;
            let final_stress = mould_stress(&e);
            let coord = coordination(&e.particles.pos, &e.particles.radius);
            let report = pack_report(
                &e.particles,
                &coord,
                spec,
                steps,
                final_stress,
                t0.elapsed().as_secs_f64(),
            );
            log_engine_contacts(&e, &coord);
            (e.particles.clone(), report)
        }
        Genesis::Carved => carved(spec, threads, t0)?,
    };
    out.sort_spatially(2.0 * rmax);
    // the spheres made afresh from their centres and radii, at rest: the growth scaled the masses
    // and inertias step by step (not bit-equal to those of the final radii), and a pack read from
    // the cache is made this way, so a fresh pack and a cached one are bit-identical
    let mut fresh = Particles::new();
    for i in 0..out.len() {
        fresh.add_sphere(out.pos[i], out.radius[i], spec.density);
    }
    Ok((fresh, report))
}

fn carved(
    spec: &CylinderPackSpec,
    threads: Option<usize>,
    t0: std::time::Instant,
) -> Result<(Particles, PackReport), EngineError> {
    let rmax = spec.rmin * spec.ratio;
    let margin = VESSEL_MARGIN_DIAMETERS * 2.0 * rmax;
    let (ev, vessel_steps) = grow_in_mould(
        spec,
        spec.radius + margin,
        spec.height + 2.0 * margin,
        threads,
    )?;
    let vp = &ev.particles;
    let vessel_coord = coordination(&vp.pos, &vp.radius);
    // the cut: centres inside the specimen cylinder
    let keep: Vec<usize> = (0..vp.len())
        .filter(|&i| {
            let x = vp.pos[i];
            (x.x * x.x + x.y * x.y).sqrt() <= spec.radius
                && x.z >= margin
                && x.z <= margin + spec.height
        })
        .collect();
    let mut p = Particles::new();
    for &i in &keep {
        let x = vp.pos[i];
        p.add_sphere(
            Vec3::new(x.x, x.y, x.z - margin),
            vp.radius[i],
            spec.density,
        );
    }
    let kept_vessel_coord: Vec<u32> = keep.iter().map(|&i| vessel_coord[i]).collect();
    let cut_coord = coordination(&p.pos, &p.radius);
    let vessel_view = pack_report(&p, &kept_vessel_coord, spec, 0, 0.0, 0.0);
    let cut_view = pack_report(&p, &cut_coord, spec, 0, 0.0, 0.0);
    let vessel_particles = vp.len();
    let vessel_stress = mould_stress(&ev);
    drop(ev);
    // press what sticks out into the specimen's mould: the mould closes from the cut's envelope
    // onto the specimen's faces in `press_steps` at fixed radii, then the radius servo brings the
    // mould stress back to the target and holds it there until settled
    let envelope_r = (0..p.len())
        .map(|i| (p.pos[i].x.powi(2) + p.pos[i].y.powi(2)).sqrt() + p.radius[i])
        .fold(spec.radius, f64::max);
    let envelope_z0 = (0..p.len())
        .map(|i| p.pos[i].z - p.radius[i])
        .fold(0.0, f64::min);
    let envelope_z1 = (0..p.len())
        .map(|i| p.pos[i].z + p.radius[i])
        .fold(spec.height, f64::max);
    let mut e = Engine::new(
        p,
        vec![],
        mould_walls(envelope_r, envelope_z0, envelope_z1),
        pack_config(spec, threads),
    )?;
    let press_steps = 1000u64;
    let max_steps = 8000u64;
    let mut servo = RadiusServo::new(spec.target_stress);
    // the mould's walls for the step after `steps` steps (closing during the first `press_steps`)
    let close = |e: &mut Engine, steps: u64| {
        if steps >= press_steps {
            return;
        }
        let f = (steps + 1) as f64 / press_steps as f64;
        let lerp = |a: f64, b: f64| a + (b - a) * f;
        let w = e.walls_mut();
        w[0].shape = WallShape::Cylinder {
            cx: 0.0,
            cy: 0.0,
            radius: lerp(envelope_r, spec.radius),
        };
        w[1].shape = WallShape::Plane {
            point: Vec3::new(0.0, 0.0, lerp(envelope_z0, 0.0)),
            normal: Vec3::z(),
        };
        w[2].shape = WallShape::Plane {
            point: Vec3::new(0.0, 0.0, lerp(envelope_z1, spec.height)),
            normal: -Vec3::z(),
        };
    };
    close(&mut e, 0);
    // all the steps in one entry into the engine's thread pool (see `grow_in_mould`)
    let steps = e.run_with(max_steps, |e| {
        let steps = e.steps();
        servo.observe(mould_stress(e));
        if steps >= press_steps && servo.hold(e, false) {
            return false;
        }
        close(e, steps);
        true
    })?;
    let coord = coordination(&e.particles.pos, &e.particles.radius);
    let mut report = pack_report(
        &e.particles,
        &coord,
        spec,
        vessel_steps + steps,
        mould_stress(&e),
        t0.elapsed().as_secs_f64(),
    );
    log_engine_contacts(&e, &coord);
    report.genesis = Genesis::Carved;
    report.vessel_particles = Some(vessel_particles);
    report.vessel_stress = Some(vessel_stress);
    report.vessel_coordination_by_radius = Some(vessel_view.coordination_by_radius);
    report.vessel_coordination_by_height = Some(vessel_view.coordination_by_height);
    report.cut_porosity_by_radius = Some(cut_view.porosity_by_radius);
    report.cut_porosity_by_height = Some(cut_view.porosity_by_height);
    report.cut_coordination_by_radius = Some(cut_view.coordination_by_radius);
    report.cut_porosity_skin_core = Some(cut_view.porosity_skin_core);
    report.relax_steps = Some(steps);
    Ok((e.particles.clone(), report))
}

/// Coordination from the geometry: every pair that overlaps.
fn coordination(pos: &[Vec3], radius: &[f64]) -> Vec<u32> {
    let mut coord = vec![0u32; pos.len()];
    for (i, j) in crate::engine::neighbors::candidate_pairs(pos, radius, 0.0) {
        coord[i as usize] += 1;
        coord[j as usize] += 1;
    }
    coord
}

fn log_engine_contacts(e: &Engine, coord: &[u32]) {
    if log::log_enabled!(log::Level::Debug) {
        let mut engine_count = 0usize;
        e.for_each_contact_pair(|_, _| engine_count += 1);
        log::debug!(
            "geometric contacts {} vs engine contacts {engine_count}",
            coord.iter().map(|&c| c as usize).sum::<usize>() / 2
        );
    }
}

/// The report of the spheres `p` in the specimen cylinder with coordination numbers `coord`.
fn pack_report(
    p: &Particles,
    coord: &[u32],
    spec: &CylinderPackSpec,
    steps: u64,
    final_stress: f64,
    wall: f64,
) -> PackReport {
    let n = p.len();
    let sphere_vol = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let vol = std::f64::consts::PI * spec.radius * spec.radius * spec.height;
    let solid: f64 = p.radius.iter().map(|&r| sphere_vol(r)).sum();
    let mut zc = vec![(0.0, 0usize); 5];
    let mut rc = vec![(0.0, 0usize); 4];
    let mut zs = [0.0; 5];
    let mut rs = [0.0; 4];
    #[allow(clippy::needless_range_loop)]
    for i in 0..n {
        let x = &p.pos[i];
        let zb = ((x.z / spec.height * 5.0).max(0.0) as usize).min(4);
        let rho = (x.x * x.x + x.y * x.y).sqrt();
        // rings of equal area
        let rb = (((rho / spec.radius).powi(2) * 4.0) as usize).min(3);
        zc[zb].0 += coord[i] as f64;
        zc[zb].1 += 1;
        zs[zb] += sphere_vol(p.radius[i]);
        rc[rb].0 += coord[i] as f64;
        rc[rb].1 += 1;
        rs[rb] += sphere_vol(p.radius[i]);
    }
    // skin and core
    let dmax = 2.0 * spec.rmin * spec.ratio;
    let cyl = |inset: f64| {
        std::f64::consts::PI
            * (spec.radius - inset).max(0.0).powi(2)
            * (spec.height - 2.0 * inset).max(0.0)
    };
    let (mut skin, mut core) = (0.0, 0.0);
    for i in 0..n {
        let x = &p.pos[i];
        let rho = (x.x * x.x + x.y * x.y).sqrt();
        let depth = (spec.radius - rho).min(x.z).min(spec.height - x.z);
        if depth < dmax {
            skin += sphere_vol(p.radius[i]);
        } else if depth > 2.0 * dmax {
            core += sphere_vol(p.radius[i]);
        }
    }
    let (v_skin, v_core) = (vol - cyl(dmax), cyl(2.0 * dmax));
    // (no core in a specimen under four largest diameters across: the skin alone)
    let mut porosity_skin_core = vec![1.0 - skin / v_skin];
    if v_core > 0.0 {
        porosity_skin_core.push(1.0 - core / v_core);
    }
    let mean = |v: &[(f64, usize)]| {
        v.iter()
            .map(|(s, c)| if *c > 0 { s / *c as f64 } else { 0.0 })
            .collect()
    };
    PackReport {
        particles: n,
        porosity: 1.0 - solid / vol,
        mean_coordination: coord.iter().map(|&c| c as f64).sum::<f64>() / n.max(1) as f64,
        coordination_by_height: mean(&zc),
        coordination_by_radius: mean(&rc),
        porosity_by_height: zs.iter().map(|s| 1.0 - s / (vol / 5.0)).collect(),
        porosity_by_radius: rs.iter().map(|s| 1.0 - s / (vol / 4.0)).collect(),
        porosity_skin_core,
        particle_density_kg_m3: spec.density,
        bulk_density_kg_m3: spec.density * solid / vol,
        floaters: coord.iter().filter(|&&c| c < 3).count(),
        final_stress,
        steps,
        wall_time_s: wall,
        genesis: spec.genesis,
        placement: spec.placement,
        vessel_particles: None,
        vessel_coordination_by_radius: None,
        vessel_coordination_by_height: None,
        vessel_stress: None,
        cut_porosity_by_radius: None,
        cut_porosity_by_height: None,
        cut_coordination_by_radius: None,
        cut_porosity_skin_core: None,
        relax_steps: None,
    }
}
