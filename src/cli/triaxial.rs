//! `demae triaxial`: flags onto the scene, the run layer, and what it prints.

use anyhow::{bail, Context};
use demae::output::live::{self, LiveServer};
use demae::run::{run_triaxial, RunEvent, RunOptions};
use demae::scene::{McapColor, McapSettings, Scene, VtkSettings};
use demae::units::Stress;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(clap::Args)]
pub struct TriaxialArgs {
    /// Scene file (TOML), e.g. specimens/argillaceous-sandstone.toml.
    pub scene: PathBuf,
    /// Confining pressure(s) in MPa, comma-separated (0 = unconfined compression, no membrane).
    /// Several run in turn on the same pack and write a summary table. Default: the scene's.
    #[arg(long, value_delimiter = ',')]
    pub confining_mpa: Option<Vec<f64>>,
    /// Run folder (created; one sub-folder per pressure when there are several).
    #[arg(long, default_value = "runs/triaxial")]
    pub out: PathBuf,
    /// Multiplies R_min (overrides the scene's resolution_scale): 2 = ~8× fewer spheres, for quick work.
    #[arg(long)]
    pub resolution: Option<f64>,
    /// Numerical settings measured by `demae tradeoff` (README, "Speed against accuracy"):
    /// `fast` = timestep safety 0.95 (the shipped scene has it), `paper` = the scene's own,
    /// `balanced` = safety 0.95, platens at 12.5 mm/s after a fast start at 40 mm/s until 0.1 %
    /// of the bonds have broken, membrane facets of 1.5 sphere diameters (the recommended setting
    /// for studies of the model, within 1 % of `fine`), `fine` = safety 0.5 and platens at 5 mm/s
    /// throughout (the study's reference); these two consolidate until the volume settles to
    /// 1e-5 per window (the servo's default; the shipped scene stops at 5e-5). The resolution is
    /// not in a preset: the calibration holds at its own resolution only.
    #[arg(long, value_parser = demae::scene::PRESETS)]
    pub preset: Option<String>,
    /// What holds σ3 on the specimen's side (overrides the scene's `[cell] lateral`): the
    /// flexible `membrane`, or a servo-controlled `rigid_wall` (PFC's classic cell: no bulging,
    /// but it holds any pressure; the membrane is pushed through the spheres above ~25 MPa).
    #[arg(long, value_parser = ["membrane", "rigid_wall"])]
    pub lateral: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Skip the AE model (and the sensor layer, which locates its events), whatever the scene says.
    #[arg(long)]
    pub no_ae: bool,
    /// Skip the sensor layer, whatever the scene says.
    #[arg(long)]
    pub no_sensors: bool,
    /// Folder of cached packs.
    #[arg(long, default_value = "cache")]
    pub cache: PathBuf,
    /// Refuse a scene whose estimated sphere count exceeds this, before packing.
    #[arg(long, default_value_t = demae::run::DEFAULT_MAX_SPHERES)]
    pub max_spheres: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Run into an --out folder that holds another run's outputs (a different scene or
    /// settings): they are removed first (only the files and cp folders a run writes); without
    /// it such a folder is refused (no silent mixing).
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Continue a stopped or killed run in DIR (same scene and settings, as its folder's marker
    /// says): the pressures it finished are kept, the others run from their start.
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// Write a checkpoint of the running test every N minutes (the test's whole state, in its
    /// folder's checkpoint.bin; one is always written at a graceful stop): --resume then goes on
    /// from it instead of from the test's start.
    #[arg(long, value_name = "N")]
    pub checkpoint_every_min: Option<f64>,
    /// Also write run.mcap for Foxglove (3D specimen, cracks, AE events, membrane, plots).
    #[arg(long)]
    pub mcap: bool,
    /// With --mcap: draw every sphere, not only the surface skin.
    #[arg(long)]
    pub mcap_all_particles: bool,
    /// With --mcap: colour the spheres by `displacement` (m) or `bonded` (fraction of each
    /// sphere's bonds still intact). Default: the scene's.
    #[arg(long, value_parser = ["displacement", "bonded"])]
    pub mcap_color: Option<String>,
    /// Also write ParaView files in vtk/ (particles, cracks and membrane as .vtu frames; open
    /// vtk/run.pvd).
    #[arg(long)]
    pub vtk: bool,
    /// With --vtk (implies it): a ParaView frame every N records of the loading stage (and one
    /// at its last). Default: the scene's `[output] vtk_every` (5 when it has none).
    #[arg(long, value_name = "N")]
    pub vtk_every: Option<u64>,
    /// Watch the run in Foxglove as it goes: a Foxglove WebSocket server on ADDR (HOST:PORT,
    /// default 127.0.0.1:8765; port 0 picks a free one, printed) with the channels of run.mcap.
    /// Works with or without --mcap. In Foxglove: Open connection → Foxglove WebSocket.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = demae::output::live::DEFAULT_ADDR)]
    pub live: Option<String>,
    /// With --live: hold the first test (after the pack) until a client has subscribed, at most
    /// SECONDS, so that the viewer sees it from its first frame.
    #[arg(long, value_name = "SECONDS", requires = "live")]
    pub live_wait: Option<f64>,
}

/// The scene with the flags applied.
fn scene_for(a: &TriaxialArgs) -> anyhow::Result<Scene> {
    let mut scene = Scene::from_file(&a.scene)?;
    if let Some(r) = a.resolution {
        scene = scene
            .with_resolution(r)
            .map_err(|e| anyhow::anyhow!("--resolution: {e}"))?;
    }
    if let Some(p) = &a.preset {
        scene = scene
            .with_preset(p)
            .map_err(|e| anyhow::anyhow!("--preset: {e}"))?;
    }
    if let Some(c) = &a.confining_mpa {
        if c.is_empty() || c.iter().any(|p| !(p.is_finite() && *p >= 0.0)) {
            bail!("--confining-mpa = {c:?}: each pressure must be zero or positive");
        }
        scene.confining = c.iter().map(|&p| Stress::from_mpa(p)).collect();
    }
    if let Some(l) = &a.lateral {
        scene.lateral = l.parse().map_err(|e| anyhow::anyhow!("--lateral: {e}"))?;
    }
    if a.no_ae {
        scene.ae = None;
        scene.sensors = None;
    }
    if a.no_sensors {
        scene.sensors = None;
    }
    let color = match &a.mcap_color {
        Some(c) => Some(
            c.parse::<McapColor>()
                .map_err(|e| anyhow::anyhow!("--mcap-color: {e}"))?,
        ),
        None => None,
    };
    if a.mcap || a.mcap_all_particles || color.is_some() {
        let m = scene.output.mcap.get_or_insert(McapSettings {
            all_particles: false,
            color: McapColor::Displacement,
        });
        m.all_particles |= a.mcap_all_particles;
        if let Some(c) = color {
            m.color = c;
        }
    }
    if a.vtk_every == Some(0) {
        bail!("--vtk-every = 0: must be at least 1 (a ParaView frame every N records)");
    }
    if a.vtk || a.vtk_every.is_some() {
        let v = scene.output.vtk.get_or_insert(VtkSettings {
            every: VtkSettings::DEFAULT_EVERY,
        });
        if let Some(n) = a.vtk_every {
            v.every = n;
        }
    }
    Ok(scene)
}

pub fn run(a: &TriaxialArgs) -> anyhow::Result<()> {
    let scene = scene_for(a)?;
    if a.threads == Some(0) {
        bail!("--threads = 0: at least one thread is needed");
    }
    let checkpoint_every = match a.checkpoint_every_min {
        Some(m) if m.is_finite() && m > 0.0 && m * 60.0 < 1e9 => {
            Some(std::time::Duration::from_secs_f64(m * 60.0))
        }
        Some(m) => bail!("--checkpoint-every-min = {m}: must be a positive number of minutes"),
        None => None,
    };
    let out = a.resume.clone().unwrap_or_else(|| a.out.clone());
    claim_folder(&out, &scene, a.force, a.resume.is_some())?;
    let live = start_live(a)?;
    let bar = Arc::new(Mutex::new(None::<ProgressBar>));
    let quiet = a.quiet;
    let on_event = {
        let bar = bar.clone();
        move |ev: &RunEvent| on_event(ev, quiet, &bar)
    };
    let opts = RunOptions {
        threads: a.threads,
        cache: Some(a.cache.clone()),
        out: Some(out.clone()),
        on_event: Some(Arc::new(on_event)),
        max_spheres: Some(a.max_spheres),
        stop: Some(graceful_stop()?),
        resume: a.resume.is_some(),
        checkpoint_every,
        live: live.clone(),
    };
    let results = run_triaxial(&scene, &opts);
    if let Some(l) = &live {
        l.stop();
    }
    if let Some(b) = bar.lock().unwrap_or_else(|e| e.into_inner()).take() {
        b.finish_and_clear();
    }
    let results = results?;
    if let Some(md) = &results.table_md {
        eprintln!("{md}");
        eprintln!("report: {}", out.join("report.html").display());
    }
    Ok(())
}

/// The `--live` server, started before the run (its address printed, whatever `--quiet`).
fn start_live(a: &TriaxialArgs) -> anyhow::Result<Option<LiveServer>> {
    let Some(addr) = &a.live else {
        return Ok(None);
    };
    let wait = a.live_wait.map(live::wait_duration).transpose()?;
    let server = LiveServer::start(addr, wait)?;
    eprintln!(
        "live: {} (Foxglove: Open connection → Foxglove WebSocket){}",
        server.url(),
        match wait {
            Some(w) => format!(
                "; the test waits up to {:.0} s for a client",
                w.as_secs_f64()
            ),
            None => String::new(),
        }
    );
    Ok(Some(server))
}

fn new_bar(s3: Stress) -> ProgressBar {
    let b = ProgressBar::new(1000);
    b.set_style(
        ProgressStyle::with_template("σ3 {prefix} MPa [{bar:30}] {msg} ({elapsed}, ~{eta} left)")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    b.set_prefix(format!("{}", s3.mpa()));
    b
}

fn on_event(ev: &RunEvent, quiet: bool, bar: &Mutex<Option<ProgressBar>>) {
    if quiet {
        return;
    }
    let mut bar = bar.lock().unwrap_or_else(|e| e.into_inner());
    match ev {
        RunEvent::Kept { confining, dir } => eprintln!(
            "σ3 {} MPa: finished before, kept ({})",
            confining.mpa(),
            dir.display()
        ),
        RunEvent::Resumed {
            confining,
            stage,
            step,
        } => eprintln!(
            "σ3 {} MPa: going on from its checkpoint ({stage}, step {step})",
            confining.mpa()
        ),
        RunEvent::Checkpointed {
            stage,
            step,
            bytes,
            seconds,
        } => {
            let msg = format!(
                "checkpoint written ({stage}, step {step}): {:.1} MB in {:.2} s",
                *bytes as f64 / 1e6,
                seconds
            );
            // above the bar (a hidden bar, stderr not a terminal, would swallow its println)
            match bar.as_ref() {
                Some(b) => b.suspend(|| eprintln!("{msg}")),
                None => eprintln!("{msg}"),
            }
        }
        RunEvent::Specimen(sp) => eprintln!(
            "specimen: {} spheres, {} bonds, porosity {:.3} ({} in {:.1} s)",
            sp.particles.len(),
            sp.bonds.len(),
            sp.pack.porosity,
            if sp.cached { "cached pack" } else { "packed" },
            sp.wall_time_s
        ),
        RunEvent::Progress {
            confining,
            stage,
            axial_strain,
            deviatoric,
            tensile,
            shear,
            fraction,
        } => {
            let b = bar.get_or_insert_with(|| new_bar(*confining));
            b.set_position((fraction * 1000.0) as u64);
            b.set_message(format!(
                "{stage}: axial strain {:.3} %, q {:.2} MPa, cracks {tensile} tensile / {shear} shear",
                axial_strain * 100.0,
                deviatoric.mpa()
            ));
        }
        RunEvent::TestDone { results, dir } => {
            if let Some(b) = bar.take() {
                b.finish_and_clear();
            }
            let s = &results.output.summary;
            eprintln!(
                "σ3 {} MPa: q_peak {:.2} MPa at {:.3} % strain, E {:.2} GPa, ν {:.3}, cracks {} tensile / {} shear, {} steps in {:.1} s ({}); wrote {}",
                results.confining.mpa(),
                s.peak_deviatoric_mpa,
                s.axial_strain_at_peak * 100.0,
                s.young_modulus_gpa,
                s.poisson_ratio,
                s.tensile_cracks,
                s.shear_cracks,
                s.steps,
                s.wall_time_s,
                s.stop_reason,
                dir.map_or("nothing".into(), |d| d.display().to_string())
            );
        }
    }
}

/// SIGINT and SIGTERM: the first stores its number in the returned flag (the run stops at the
/// next step and writes what it has); a second one exits at once with 128 + its number.
fn graceful_stop() -> anyhow::Result<Arc<std::sync::atomic::AtomicUsize>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    use std::sync::atomic::{AtomicBool, AtomicUsize};
    let which = Arc::new(AtomicUsize::new(0));
    let armed = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        // the order matters: the exit is checked before the first signal arms it
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, armed.clone())
            .context("installing the signal handlers")?;
        signal_hook::flag::register(sig, armed.clone())
            .context("installing the signal handlers")?;
        signal_hook::flag::register_usize(sig, which.clone(), sig as usize)
            .context("installing the signal handlers")?;
    }
    Ok(which)
}

/// Whether a file or folder name in a run folder is one a run writes: the outputs of a test
/// (CSV, JSON, PNG, MCAP, checkpoint, the ParaView folder `vtk`), of a multi-pressure run
/// (table, report), and the `cp<σ3>` folders of its tests.
fn is_output(n: &str) -> bool {
    const FILES: [&str; 12] = [
        "summary.json",
        "failed.json",
        "stress_strain.csv",
        "cracks.csv",
        "events.csv",
        "hits.csv",
        "located.csv",
        "table.md",
        "table.csv",
        "report.md",
        "report.html",
        "checkpoint.bin",
    ];
    let plot = n == "stress_strain.png"
        || (n.ends_with(".png")
            && ["ae_", "located_", "report_"]
                .iter()
                .any(|p| n.starts_with(p)));
    FILES.contains(&n)
        || n == "run.mcap"
        || n == "run.mcap.partial"
        || n == demae::output::vtk::FOLDER
        || plot
        || n.strip_prefix("cp")
            .is_some_and(|p| p.parse::<f64>().is_ok())
}

/// Whether `out` or one of its test folders holds a checkpoint (a stopped run that could go on).
fn has_checkpoint(out: &std::path::Path) -> bool {
    let name = demae::run::checkpoint::FILE;
    out.join(name).exists()
        || std::fs::read_dir(out).is_ok_and(|d| {
            d.flatten().any(|e| {
                let n = e.file_name().to_string_lossy().to_string();
                is_output(&n) && n.starts_with("cp") && e.path().join(name).exists()
            })
        })
}

/// Remove what [`is_output`] names from `out` (nothing else: a user's own files stay).
fn clear_outputs(out: &std::path::Path) -> anyhow::Result<()> {
    let entries =
        std::fs::read_dir(out).with_context(|| format!("cannot read {}", out.display()))?;
    for e in entries.flatten() {
        if !is_output(&e.file_name().to_string_lossy()) {
            continue;
        }
        let p = e.path();
        let res = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        res.with_context(|| format!("cannot remove {} (an earlier run's output)", p.display()))?;
    }
    Ok(())
}

/// The marker a run leaves in its folder: what ran there (a hash of the effective scene, with
/// every override applied).
const MARKER: &str = ".demae-run.json";

/// Make `out` this run's folder. A folder that holds another run's outputs (another scene or
/// other settings, or outputs without a marker) is refused unless `force`; the same run again
/// may overwrite its own outputs.
fn claim_folder(
    out: &std::path::Path,
    scene: &Scene,
    force: bool,
    resume: bool,
) -> anyhow::Result<()> {
    let hash = demae::run::scene_hash(scene)?;
    let marker = out.join(MARKER);
    let outputs = std::fs::read_dir(out).is_ok_and(|d| {
        d.flatten()
            .any(|e| is_output(&e.file_name().to_string_lossy()))
    });
    let theirs = std::fs::read_to_string(&marker)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["scene_hash"].as_str().map(str::to_string));
    if resume && theirs.as_deref() != Some(hash.as_str()) {
        bail!(
            "--resume {}: {}; resume with the scene and settings the run was started with",
            out.display(),
            match theirs {
                Some(_) => "the run there was started with another scene or other settings",
                None => "no run of this version was started there",
            }
        );
    }
    if outputs && !force && theirs.as_deref() != Some(hash.as_str()) {
        bail!(
            "--out {} holds the outputs of another run ({}); choose another --out, or add --force to replace them",
            out.display(),
            match theirs {
                Some(_) => "another scene or other settings",
                None => "not marked as a demae run of this version",
            }
        );
    }
    if outputs && !resume && !force && has_checkpoint(out) {
        bail!(
            "--out {} holds a stopped run with a checkpoint; --resume {} goes on with it, --force starts afresh (removing it)",
            out.display(),
            out.display()
        );
    }
    if outputs && !resume {
        // a new run (forced, or the same run again) starts from an empty folder: an earlier run's
        // pressures or plots must not mix with this one's (its report reads every cp folder)
        clear_outputs(out)?;
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create run folder {}", out.display()))?;
    let text = serde_json::json!({ "scene_hash": hash, "scene": scene.name, "demae": env!("CARGO_PKG_VERSION") });
    std::fs::write(&marker, text.to_string())
        .with_context(|| format!("cannot write {}", marker.display()))?;
    Ok(())
}
