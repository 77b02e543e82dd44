//! The `demae` command line: flag parsing and printing only; the library does the work.
pub mod bench;
pub mod calibrate;
pub mod locate;
pub mod report;
pub mod sensitivity;
pub mod tradeoff;
pub mod triaxial;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "demae",
    version,
    about = "3D DEM triaxial tests of bonded-particle rock cores, with acoustic emission"
)]
struct Cli {
    /// Print the diagnostics of the pack and the consolidation servo (`-v`: info, `-vv`: debug);
    /// RUST_LOG=demae=debug does the same.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Engine throughput on the paper's specimen (~12,000 bonded spheres) compressed until bonds
    /// break: particle-steps per second for each thread count.
    Bench(BenchArgs),
    /// A triaxial (or unconfined) compression test of a scene's specimen: stress–strain curve,
    /// microcracks, AE events; outputs in the run folder.
    Triaxial(triaxial::TriaxialArgs),
    /// Locate AE events from arrival-time picks (a lab AE system's export, or demae's hits.csv),
    /// or map the array's location error with known sources.
    Locate(crate::cli::locate::LocateArgs),
    /// report.md and a self-contained report.html of a finished run folder: the tests against
    /// the lab's Table 1, the strength envelope fitted both ways, the plots of all pressures.
    Report(report::ReportArgs),
    /// Calibrate the micro-parameters (moduli, bond strengths, c̄/σ̄c, φ̄) against lab cores:
    /// a design of experiments, then trust-region Newton steps on a response surface refitted
    /// through every run; resumable; jobs can be emitted.
    Calibrate(calibrate::CalibrateArgs),
    /// The sensor sensitivity that makes a run's synthetic hit amplitudes distributed as a lab
    /// AE system's recorded ones (a picks file with amplitudes): prints the [sensors] line.
    Sensitivity(sensitivity::SensitivityArgs),
    /// The speed/accuracy study: the test run over the settings that cost time (resolution,
    /// timestep, platen speed, damping), each against its most accurate value, the cost of each
    /// optional feature and the seed spread: tradeoff.csv, tradeoff.md, tradeoff.png.
    Tradeoff(tradeoff::TradeoffArgs),
    /// One run of a calibration (the commands `demae calibrate --emit-jobs` writes).
    #[command(hide = true)]
    CalibrateRun(calibrate::CalibrateRunArgs),
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Thread counts to measure, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<usize>,
    /// Timed steps per run.
    #[arg(long, default_value_t = 2000)]
    steps: u64,
    /// Untimed steps that load the specimen before timing.
    #[arg(long, default_value_t = 500)]
    warmup: u64,
    /// Scene whose specimen and engine settings are measured.
    #[arg(long, default_value = "specimens/argillaceous-sandstone.toml")]
    scene: std::path::PathBuf,
    /// Smallest particle radius [mm] (1.0 = the paper's resolution, ~12,000 spheres).
    #[arg(long, default_value_t = 1.0)]
    radius_min_mm: f64,
    /// Phases to measure: intact (the platens at the scene's loading velocity: no bond breaks
    /// in the timed steps) and failure (at --platen-velocity-m-s: thousands break).
    #[arg(long, value_delimiter = ',', default_value = "intact,failure")]
    phase: Vec<bench::Phase>,
    /// Speed of each platen in the failure phase [m/s] (fast, so that bonds break within the timed steps).
    #[arg(long, default_value_t = 0.5)]
    platen_velocity_m_s: f64,
    /// Keep the full energy books, as a scene with `[engine] energy_books = true` does (a run
    /// without them keeps only the one-sided energy guard, as by default).
    #[arg(long)]
    energy_books: bool,
    /// Also time the scene's whole test at its first confining pressure (as `demae triaxial`
    /// runs it, without files) for each thread count: the main job's figure.
    #[arg(long)]
    full_run: bool,
    /// Seed of the pack and the bond strengths (default: the scene's).
    #[arg(long)]
    seed: Option<u64>,
    /// The spheres' numbering while the pack grows, `drawn` or `spatial` (default: the scene's
    /// `[specimen] placement`): `spatial` packs faster, another realisation of the same pack.
    #[arg(long)]
    placement: Option<demae::specimen::pack::Placement>,
    /// Folder of pack caches (as `demae triaxial` keeps in `cache/`): a specimen packed before
    /// is read from it instead of packed again. Without it the specimen is packed anew and the
    /// pack's wall time is measured (the `pack` line of `--json`).
    #[arg(long)]
    cache: Option<std::path::PathBuf>,
    /// Print one JSON object per run instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn main() -> i32 {
    let cli = Cli::parse();
    let level = match cli.verbose {
        0 => log::LevelFilter::Warn,
        1 => log::LevelFilter::Info,
        _ => log::LevelFilter::Debug,
    };
    env_logger::Builder::new()
        .filter_level(level)
        .parse_default_env()
        .init();
    let res = match cli.command {
        Command::Bench(a) => bench(a),
        Command::Triaxial(a) => triaxial::run(&a),
        Command::Locate(a) => crate::cli::locate::run(&a),
        Command::Report(a) => report::run(&a),
        Command::Calibrate(a) => calibrate::run(&a),
        Command::CalibrateRun(a) => calibrate::run_job(&a),
        Command::Sensitivity(a) => sensitivity::run(&a),
        Command::Tradeoff(a) => tradeoff::run(&a),
    };
    match res {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e:#}");
            // a run stopped by a signal exits as the shell reports a signal: 128 + its number
            // (130 for SIGINT, 143 for SIGTERM)
            match e.downcast_ref::<demae::run::RunError>() {
                Some(
                    demae::run::RunError::Interrupted { signal, .. }
                    | demae::run::RunError::InterruptedBefore { signal, .. },
                ) if *signal > 0 => 128 + *signal as i32,
                _ => 1,
            }
        }
    }
}

/// This machine as the bench reports it: the CPU model and the logical CPUs.
fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    format!(
        "{model}, {} logical CPUs",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    )
}

/// The `pack` line of `demae bench --json`: how the specimen was made and in what wall time (the
/// pack runs on all the machine's cores; `pack_wall_time_s` is the packing's own, from the cache's
/// report when `cached`).
fn pack_line(sp: &demae::run::Specimen, machine: &str) -> serde_json::Value {
    serde_json::json!({
        "phase": "pack",
        "particles": sp.particles.len(),
        "bonds": sp.bonds.len(),
        "steps": sp.pack.steps,
        "cached": sp.cached,
        "wall_time_s": sp.wall_time_s,
        "pack_wall_time_s": sp.pack.wall_time_s,
        "threads": rayon::current_num_threads(),
        "machine": machine,
    })
}

fn bench(a: BenchArgs) -> anyhow::Result<()> {
    use anyhow::bail;
    if !(a.radius_min_mm > 0.2 && a.radius_min_mm <= 5.0) {
        bail!(
            "--radius-min-mm = {}: must be in (0.2, 5] mm",
            a.radius_min_mm
        );
    }
    if a.threads.is_empty() || a.threads.contains(&0) {
        bail!(
            "--threads = {:?}: each thread count must be at least 1",
            a.threads
        );
    }
    if a.steps == 0 {
        bail!("--steps = 0: at least one timed step is needed");
    }
    if !(a.platen_velocity_m_s.is_finite() && a.platen_velocity_m_s >= 0.0) {
        bail!(
            "--platen-velocity-m-s = {}: must be zero or positive",
            a.platen_velocity_m_s
        );
    }
    let scene = demae::scene::Scene::from_file(&a.scene)?;
    let base_rmin_mm = scene.rmin * 1e3 / scene.resolution_scale;
    let mut scene = scene
        .with_resolution(a.radius_min_mm / base_rmin_mm)
        .map_err(|e| anyhow::anyhow!("--radius-min-mm: {e}"))?;
    if let Some(seed) = a.seed {
        scene.seed = seed;
    }
    if let Some(placement) = a.placement {
        scene.placement = placement;
    }
    let opts = demae::run::RunOptions {
        cache: a.cache.clone(),
        ..Default::default()
    };
    let sp = demae::run::build_specimen(&scene, &opts)?;
    let machine = machine();
    if a.json {
        println!("{}", pack_line(&sp, &machine));
    } else {
        eprintln!(
            "specimen: {} spheres, {} bonds, porosity {:.3}, coordination {:.2}, {} in {:.1} s",
            sp.particles.len(),
            sp.bonds.len(),
            sp.pack.porosity,
            sp.pack.mean_coordination,
            if sp.cached {
                "read from the cache and bonded"
            } else {
                "packed and bonded"
            },
            sp.wall_time_s
        );
        println!(
            "{:>8} {:>7} {:>9} {:>8} {:>7} {:>8} {:>16} {:>7} {:>7}",
            "phase",
            "threads",
            "particles",
            "steps",
            "wall_s",
            "ms/step",
            "particle-steps/s",
            "scaling",
            "cracks"
        );
    }
    let mut one_thread: std::collections::HashMap<String, f64> = Default::default();
    let mut report = |r: bench::BenchResult| -> anyhow::Result<()> {
        let base = *one_thread
            .entry(r.phase.clone())
            .or_insert(r.particle_steps_per_s / r.threads as f64);
        let scaling = r.particle_steps_per_s / base;
        if a.json {
            let mut v = serde_json::to_value(&r)?;
            v["machine"] = serde_json::Value::String(machine.clone());
            v["scaling"] = serde_json::json!(scaling);
            println!("{}", serde_json::to_string(&v)?);
        } else {
            println!(
                "{:>8} {:>7} {:>9} {:>8} {:>7.2} {:>8.3} {:>16.3e} {:>7.2} {:>7}",
                r.phase,
                r.threads,
                r.particles,
                r.steps,
                r.wall_time_s,
                r.ms_per_step,
                r.particle_steps_per_s,
                scaling,
                r.cracks
            );
        }
        Ok(())
    };
    for &phase in &a.phase {
        let v = match phase {
            bench::Phase::Intact => scene.platen_velocity,
            bench::Phase::Failure => a.platen_velocity_m_s,
        };
        for &t in &a.threads {
            report(bench::run(
                &scene,
                &sp,
                phase,
                t,
                a.warmup,
                a.steps,
                v,
                a.energy_books,
            )?)?;
        }
    }
    if a.full_run {
        let mut scene = scene.clone();
        scene.energy_books = a.energy_books;
        for &t in &a.threads {
            report(bench::full_run(&scene, &sp, t)?)?;
        }
    }
    Ok(())
}
