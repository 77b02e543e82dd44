//! The engine benchmark: the paper's specimen (φ50×100 mm, radii 1.0–1.67 mm, Table 2 parameters)
//! as a dense bonded pack, compressed between platens fast enough that bonds break during the
//! measurement. Used by `demae bench` and by `benches/engine.rs`.

use crate::engine::{
    BondModel, ContactModel, Engine, EngineConfig, EngineError, Particles, Timestep, Vec3, Wall,
};
use crate::specimen::{bonding::install_bonds, pack};
use serde::Serialize;

/// Table 2 of the paper, SI (stiffness ratio and damping are our choices, see the specimen file).
pub fn table2_bond_model() -> BondModel {
    BondModel {
        modulus: 14.4e9,
        stiffness_ratio: 2.5,
        radius_multiplier: 1.0,
        tensile_strength: (14.7e6, 3.6e6),
        cohesion: (9.2e6, 2.4e6),
        friction_angle: None,
    }
}

pub fn table2_contact_model() -> ContactModel {
    ContactModel {
        modulus: 14.4e9,
        stiffness_ratio: 2.5,
        friction: 0.55,
    }
}

pub fn table2_pack_spec(rmin: f64, seed: u64) -> pack::CylinderPackSpec {
    pack::CylinderPackSpec {
        radius: 0.025,
        height: 0.1,
        rmin,
        ratio: 1.67,
        density: 2800.0,
        modulus: 14.4e9,
        stiffness_ratio: 2.5,
        porosity_guess: 0.37,
        target_stress: 0.1e6,
        seed,
    }
}

/// A bonded specimen ready to be compressed.
pub struct BenchSpecimen {
    pub particles: Particles,
    pub bonds: Vec<crate::engine::Bond>,
    pub pack: pack::PackReport,
}

pub fn build_specimen(rmin: f64, seed: u64) -> Result<BenchSpecimen, EngineError> {
    let spec = table2_pack_spec(rmin, seed);
    let (particles, report) = pack::cylinder_pack(&spec, None)?;
    let bonds = install_bonds(&particles, &table2_bond_model(), 0.05, seed ^ 0x5eed);
    Ok(BenchSpecimen {
        particles,
        bonds,
        pack: report,
    })
}

/// One measured run.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    pub threads: usize,
    pub particles: usize,
    pub bonds: usize,
    pub contacts: usize,
    pub steps: u64,
    pub wall_time_s: f64,
    pub particle_steps_per_s: f64,
    pub cracks: usize,
    pub rebuilds: u64,
    pub timestep_s: f64,
    pub track_energy: bool,
    /// Wall time per pass of the step during the timed steps [s].
    pub phases: crate::engine::PhaseTimes,
    /// A fingerprint of the final positions (sum of coordinates): equal across thread counts.
    pub checksum: f64,
}

/// Compress the specimen between platens closing at `platen_velocity` [m/s] each; `warmup` steps
/// load it, then `steps` are timed.
pub fn run(
    sp: &BenchSpecimen,
    threads: usize,
    warmup: u64,
    steps: u64,
    platen_velocity: f64,
    track_energy: bool,
) -> Result<BenchResult, EngineError> {
    let mut bottom = Wall::plane(Vec3::zeros(), Vec3::z(), 0.0);
    bottom.velocity = Vec3::new(0.0, 0.0, platen_velocity);
    let mut top = Wall::plane(Vec3::new(0.0, 0.0, 0.1), -Vec3::z(), 0.0);
    top.velocity = Vec3::new(0.0, 0.0, -platen_velocity);
    let mut cfg = EngineConfig::new(table2_contact_model());
    cfg.threads = Some(threads);
    cfg.timestep = Timestep::Auto { safety: 0.8 };
    cfg.skin = 0.1e-3;
    cfg.track_energy = track_energy;
    let mut e = Engine::new(
        sp.particles.clone(),
        sp.bonds.clone(),
        vec![bottom, top],
        cfg,
    )?;
    let mut cracks = 0;
    e.run(warmup)?;
    let r0 = e.rebuilds();
    let p0 = e.phase_times();
    let t0 = std::time::Instant::now();
    e.run_with(steps, |e| {
        cracks += e.cracks().len();
        true
    })?;
    let wall = t0.elapsed().as_secs_f64();
    let n = e.particles.len();
    Ok(BenchResult {
        threads,
        particles: n,
        bonds: e.intact_bonds(),
        contacts: e.contact_count(),
        steps,
        wall_time_s: wall,
        particle_steps_per_s: (n as f64 * steps as f64) / wall,
        cracks,
        rebuilds: e.rebuilds() - r0,
        timestep_s: e.dt(),
        track_energy,
        phases: {
            let p1 = e.phase_times();
            crate::engine::PhaseTimes {
                rebuild: p1.rebuild - p0.rebuild,
                bonds: p1.bonds - p0.bonds,
                contacts: p1.contacts - p0.contacts,
                particles: p1.particles - p0.particles,
                cracks_and_walls: p1.cracks_and_walls - p0.cracks_and_walls,
                energy: p1.energy - p0.energy,
                boundaries: p1.boundaries - p0.boundaries,
            }
        },
        checksum: e.particles.pos.iter().map(|x| x.x + x.y + x.z).sum(),
    })
}
