//! `demae bench`: engine throughput on a scene's specimen (the paper's by default) compressed
//! between its platens fast enough that bonds break during the measurement. The criterion
//! benchmark (`benches/engine.rs`) times the same scenario.

use demae::engine::{Engine, EngineError, PhaseTimes, Vec3};
use demae::procedure::triaxial::platens;
use demae::run::Specimen;
use demae::scene::Scene;
use serde::Serialize;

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
    pub phases: PhaseTimes,
    /// A fingerprint of the final positions (sum of coordinates): equal across thread counts.
    pub checksum: f64,
}

/// Compress the specimen between the scene's platens closing at `platen_velocity` [m/s] each;
/// `warmup` steps load it, then `steps` are timed.
pub fn run(
    scene: &Scene,
    sp: &Specimen,
    threads: usize,
    warmup: u64,
    steps: u64,
    platen_velocity: f64,
    track_energy: bool,
) -> Result<BenchResult, EngineError> {
    let mut walls = platens(scene);
    walls[0].velocity = Vec3::new(0.0, 0.0, platen_velocity);
    walls[1].velocity = Vec3::new(0.0, 0.0, -platen_velocity);
    let cfg = scene.engine_config(Some(threads), track_energy);
    let mut e = Engine::new(sp.particles.clone(), sp.bonds.clone(), walls, cfg)?;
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
        phases: e.phase_times().since(&p0),
        checksum: e.particles.pos.iter().map(|x| x.x + x.y + x.z).sum(),
    })
}
