//! `demae calibrate` and the hidden `demae calibrate-run` (one emitted job).

use anyhow::{bail, Context};
use demae::calibrate::{driver, Params};
use std::path::PathBuf;
use std::sync::Arc;

#[derive(clap::Args)]
pub struct CalibrateArgs {
    /// Scene file (TOML) whose micro-parameters are calibrated.
    pub scene: PathBuf,
    /// Lab results in the form of Table 1 (`specimen,sigma3_mpa,q_peak_mpa,e_gpa,nu`, optional
    /// `crack_ratio`). Default: the scene's [lab] file.
    #[arg(long)]
    pub lab: Option<PathBuf>,
    /// Calibration folder: runs.csv, state.json, jobs, calibrated.toml, calibration.md.
    #[arg(long)]
    pub out: PathBuf,
    /// Resolution scale of every run (multiplies R_min; 2 = ~8× fewer spheres).
    #[arg(long, default_value_t = 2.0)]
    pub resolution: f64,
    /// Newton steps (trust region, on the refitted response surface) after the design of experiments.
    #[arg(long, default_value_t = 4)]
    pub max_iterations: usize,
    /// Runs at the same time (each with one thread when more than one).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Threads of each run when --jobs is 1 (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Target tensile:shear crack ratio (default: the lab file's crack_ratio column, else 2.25).
    #[arg(long)]
    pub crack_ratio: Option<f64>,
    /// Write the next runs to DIR/jobs.txt (one self-contained command each) instead of running them.
    #[arg(long)]
    pub emit_jobs: bool,
    /// Read DIR/jobs/*.json into runs.csv and take the next step (emitting its jobs).
    #[arg(long)]
    pub collect: bool,
    /// Start from the best point and the Jacobian of an earlier calibration folder (no design of
    /// experiments): e.g. a coarse calibration continued at full resolution with --resolution 1.
    #[arg(long, value_name = "DIR")]
    pub start: Option<PathBuf>,
    /// No progress messages.
    #[arg(long)]
    pub quiet: bool,
    /// Each running evaluation writes a checkpoint this often (into DIR/work): a killed
    /// calibration run again goes on from them.
    #[arg(long, value_name = "N", default_value_t = 1.0)]
    pub checkpoint_every_min: f64,
}

#[derive(clap::Args)]
pub struct CalibrateRunArgs {
    pub scene: PathBuf,
    /// The parameters, as JSON ({"modulus_gpa":..,"tensile_mpa":..,"cohesion_ratio":..,"friction_angle_deg":..,"stiffness_ratio":..}).
    #[arg(long)]
    pub params: String,
    #[arg(long)]
    pub resolution: f64,
    /// Confining pressures [MPa], comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pub pressures: Vec<f64>,
    #[arg(long, default_value_t = 0)]
    pub iteration: usize,
    #[arg(long)]
    pub label: String,
    #[arg(long)]
    pub threads: Option<usize>,
    /// Folder of cached packs.
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// The result file (JSON).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(a: &CalibrateArgs) -> anyhow::Result<()> {
    if let Some(r) = a.crack_ratio {
        if !(r > 0.0 && r.is_finite()) {
            bail!("--crack-ratio = {r}: must be a positive number");
        }
    }
    if a.jobs == 0 {
        bail!("--jobs = 0: must be at least 1");
    }
    if a.threads == Some(0) {
        bail!("--threads = 0: must be at least 1");
    }
    if !(a.resolution > 0.0 && a.resolution.is_finite()) {
        bail!("--resolution = {}: must be a positive number", a.resolution);
    }
    if !(a.checkpoint_every_min > 0.0 && a.checkpoint_every_min * 60.0 < 1e9) {
        bail!(
            "--checkpoint-every-min = {}: must be a positive number of minutes",
            a.checkpoint_every_min
        );
    }
    let mut o = driver::Options::new(a.out.clone());
    o.checkpoint_every = std::time::Duration::from_secs_f64(a.checkpoint_every_min * 60.0);
    o.lab = a.lab.clone();
    o.resolution = a.resolution;
    o.max_iterations = a.max_iterations;
    o.jobs = a.jobs;
    o.threads = a.threads;
    o.crack_ratio = a.crack_ratio;
    o.emit_jobs = a.emit_jobs;
    o.collect = a.collect;
    o.start = a.start.clone();
    o.program = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("demae"));
    if !a.quiet {
        o.progress = Some(Arc::new(|m: &str| eprintln!("{m}")));
    }
    let cal = driver::calibrate(&a.scene, &o)?;
    if cal.outcome.pending {
        println!(
            "{} runs written to {}; run them, then: demae calibrate {} --out {} --collect",
            cal.jobs_emitted,
            a.out.join("jobs.txt").display(),
            a.scene.display(),
            a.out.display()
        );
        return Ok(());
    }
    println!(
        "{} ({} runs made, {} reused, {:.1} s)",
        if cal.outcome.converged {
            "converged"
        } else {
            "not converged"
        },
        cal.runs_made,
        cal.runs_reused,
        cal.wall_time_s
    );
    for p in [&cal.calibrated, &cal.report].into_iter().flatten() {
        println!("{}", p.display());
    }
    Ok(())
}

pub fn run_job(a: &CalibrateRunArgs) -> anyhow::Result<()> {
    let params: Params = serde_json::from_str(&a.params)
        .with_context(|| format!("--params = {}: not the parameters' JSON", a.params))?;
    if !(a.resolution > 0.0 && a.resolution.is_finite()) {
        bail!("--resolution = {}: must be a positive number", a.resolution);
    }
    driver::run_job(
        &a.scene,
        &params,
        &a.pressures,
        a.resolution,
        a.iteration,
        &a.label,
        a.threads,
        a.cache.as_deref(),
        &a.out,
    )?;
    Ok(())
}
