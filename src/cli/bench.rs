//! `demae bench`: engine throughput on a scene's specimen (the paper's by default) compressed
//! between its platens, in two phases: **intact** (the platens at the scene's loading velocity:
//! the bonds hold during the timed steps) and **failure** (`--platen-velocity-m-s`, fast enough
//! that thousands of bonds break during them); and, with `--full-run`, the scene's whole
//! triaxial test at its first confining pressure (consolidation, loading past the peak, the AE
//! and sensor layers; no files). The criterion benchmark (`benches/engine.rs`) times the failure
//! phase.

use demae::engine::{Engine, EngineError, PhaseTimes, Vec3};
use demae::procedure::triaxial::platens;
use demae::run::Specimen;
use demae::scene::Scene;
use serde::Serialize;

/// Which part of a test a run measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// The engine step with the bonds intact (platens at the scene's velocity).
    Intact,
    /// The engine step while bonds break (platens at `--platen-velocity-m-s`).
    Failure,
}

/// One measured run.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    pub phase: String,
    pub threads: usize,
    pub particles: usize,
    /// Intact bonds at the end of the timed steps.
    pub bonds: usize,
    pub contacts: usize,
    pub steps: u64,
    pub wall_time_s: f64,
    pub particle_steps_per_s: f64,
    /// Wall time per step [ms].
    pub ms_per_step: f64,
    pub cracks: usize,
    pub rebuilds: u64,
    pub timestep_s: f64,
    pub track_energy: bool,
    /// Wall time per pass of the step during the timed steps [s] (the engine's own steps).
    pub phases: PhaseTimes,
    /// A fingerprint of the final positions (sum of coordinates): equal across thread counts.
    pub checksum: f64,
}

/// Compress the specimen between the scene's platens closing at `platen_velocity` [m/s] each;
/// `warmup` steps load it, then `steps` are timed.
#[allow(clippy::too_many_arguments)]
pub fn run(
    scene: &Scene,
    sp: &Specimen,
    phase: Phase,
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
        phase: format!("{phase:?}").to_lowercase(),
        threads,
        particles: n,
        bonds: e.intact_bonds(),
        contacts: e.contact_count(),
        steps,
        wall_time_s: wall,
        particle_steps_per_s: (n as f64 * steps as f64) / wall,
        ms_per_step: wall / steps as f64 * 1e3,
        cracks,
        rebuilds: e.rebuilds() - r0,
        timestep_s: e.dt(),
        track_energy,
        phases: e.phase_times().since(&p0),
        checksum: e.particles.pos.iter().map(|x| x.x + x.y + x.z).sum(),
    })
}

/// The scene's whole test at its first confining pressure, as `demae triaxial` runs it (AE and
/// sensors as the scene says, no files, the pack given): wall time and steps.
pub fn full_run(scene: &Scene, sp: &Specimen, threads: usize) -> anyhow::Result<BenchResult> {
    let s3 = *scene
        .confining
        .first()
        .ok_or_else(|| anyhow::anyhow!("the scene has no confining pressure"))?;
    let opts = demae::run::RunOptions {
        threads: Some(threads),
        ..Default::default()
    };
    let t0 = std::time::Instant::now();
    let t = demae::run::run_test(scene, sp, s3, &opts, None)?;
    let wall = t0.elapsed().as_secs_f64();
    let s = &t.output.summary;
    let n = sp.particles.len();
    Ok(BenchResult {
        phase: "full_run".into(),
        threads,
        particles: n,
        bonds: sp.bonds.len() - s.tensile_cracks - s.shear_cracks,
        contacts: 0,
        steps: s.steps,
        wall_time_s: wall,
        particle_steps_per_s: n as f64 * s.steps as f64 / wall,
        ms_per_step: wall / s.steps as f64 * 1e3,
        cracks: s.tensile_cracks + s.shear_cracks,
        rebuilds: 0,
        timestep_s: s.timestep_s,
        track_energy: scene.energy_books,
        phases: PhaseTimes::default(),
        checksum: s.peak_deviatoric_mpa,
    })
}
