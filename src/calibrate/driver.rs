//! The calibration driver: evaluations through the run layer (in parallel, recorded, reused on
//! resume, or emitted as self-contained jobs and collected), and the outputs.
//!
//! Files in the calibration folder `DIR`:
//! * `runs.csv`: every evaluation (iteration, label, parameters, resolution, per σ3 q_peak, E, ν,
//!   tensile and shear crack counts, the residuals, wall time), rewritten atomically after each
//!   run. On start, a point whose parameters and resolution are already in it is not run again.
//! * `state.json`: the iteration state (iterates, Jacobian, targets) and the hash of the scene
//!   and lab files; a folder holding another scene's calibration is refused.
//! * `jobs.txt` and `jobs/<label>.json` (`--emit-jobs`, `--collect`).
//! * `calibrated.toml` and `calibration.md` once the iteration ends.

use super::{
    apply, residuals, scene_text, solve, CalibrateError, Method, Outcome, Params, Point,
    PressureResult, Residuals, Targets, Vector, M, N,
};
use crate::output::files::save;
use crate::run::{build_specimen, run_test, RunOptions};
use crate::scene::{LabResults, Scene};
use crate::units::Stress;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// A progress message.
pub type Progress = Arc<dyn Fn(&str) + Send + Sync>;

/// How to calibrate.
#[derive(Clone)]
pub struct Options {
    /// Calibration folder (created).
    pub out: PathBuf,
    /// Lab file (None: the scene's `[lab]`).
    pub lab: Option<PathBuf>,
    /// Resolution scale of every evaluation.
    pub resolution: f64,
    /// Newton steps after the design.
    pub max_iterations: usize,
    /// Evaluations run at the same time (each with one thread when more than one).
    pub jobs: usize,
    /// Threads of each evaluation when `jobs` is 1 (None: all cores).
    pub threads: Option<usize>,
    /// Tensile:shear target (None: the lab file's `crack_ratio` column, else 2.25).
    pub crack_ratio: Option<f64>,
    /// Write the missing runs to `jobs.txt` instead of running them.
    pub emit_jobs: bool,
    /// Read `jobs/*.json` into `runs.csv` first (and emit the next runs, if any).
    pub collect: bool,
    /// The `demae` executable the emitted commands call.
    pub program: PathBuf,
    /// An earlier calibration's folder: start from its best point with its Jacobian (no design).
    pub start: Option<PathBuf>,
    pub progress: Option<Progress>,
    /// How often each running evaluation writes a checkpoint (into `out/work`).
    pub checkpoint_every: std::time::Duration,
}

impl Options {
    pub fn new(out: PathBuf) -> Options {
        Options {
            out,
            lab: None,
            resolution: 2.0,
            max_iterations: 4,
            jobs: 1,
            threads: None,
            crack_ratio: None,
            emit_jobs: false,
            collect: false,
            program: PathBuf::from("demae"),
            start: None,
            progress: None,
            checkpoint_every: CHECKPOINT_EVERY,
        }
    }
}

/// One evaluation as a job writes it (`calibrate-run`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobResult {
    pub iteration: usize,
    pub label: String,
    pub params: Params,
    pub resolution: f64,
    pub per: Vec<PressureResult>,
    pub wall_time_s: f64,
}

/// One row of `runs.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    pub job: JobResult,
    pub residuals: Residuals,
}

/// What a calibration did.
#[derive(Debug, Clone)]
pub struct Calibration {
    pub targets: Targets,
    pub outcome: Outcome,
    /// Evaluations run by this call, and found in `runs.csv` instead.
    pub runs_made: usize,
    pub runs_reused: usize,
    /// Commands written to `jobs.txt` (pending outcome).
    pub jobs_emitted: usize,
    /// `calibrated.toml` and `calibration.md` (None while pending).
    pub calibrated: Option<PathBuf>,
    pub report: Option<PathBuf>,
    pub wall_time_s: f64,
}

/// How often an evaluation with a work folder writes a checkpoint of each running test, unless
/// told otherwise ([`Options::checkpoint_every`]).
pub const CHECKPOINT_EVERY: std::time::Duration = std::time::Duration::from_secs(60);

/// One evaluation: the scene with `p` at `resolution`, at each of `pressures` [MPa], without
/// the AE model, sensors, MCAP or result files (the crack counts come from the procedure). The
/// pack is read from (or written to) `cache`; with `parallel` > 1 the pressures run that many at
/// a time, one thread each, on the same specimen (the results are those of one thread after
/// another: a run's results do not depend on its thread count). With `work` (a folder, an
/// interval), each test streams its records and writes a checkpoint that often into `cp<σ3>` of
/// the folder, and goes on
/// from a checkpoint it finds there (a killed calibration resumes its unfinished runs); the
/// folder is removed when the test has finished. A test that went wrong
/// ([`crate::run::integrity`]) is an error.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    scene: &Scene,
    p: &Params,
    pressures: &[f64],
    resolution: f64,
    threads: Option<usize>,
    cache: Option<&Path>,
    parallel: usize,
    work: Option<(&Path, std::time::Duration)>,
) -> Result<(Vec<PressureResult>, f64), CalibrateError> {
    let t0 = Instant::now();
    let mut scene = scene
        .clone()
        .with_resolution(resolution)
        .map_err(|e| CalibrateError::Invalid(format!("--resolution: {e}")))?;
    scene.confining = pressures.iter().map(|&s| Stress::from_mpa(s)).collect();
    scene.ae = None;
    scene.sensors = None;
    scene.output.mcap = None;
    scene.output.vtk = None;
    scene.output.plots = false;
    let parallel = parallel.clamp(1, pressures.len().max(1));
    let opts = RunOptions {
        threads: if parallel > 1 { Some(1) } else { threads },
        cache: cache.map(Path::to_path_buf),
        resume: work.is_some(),
        checkpoint_every: work.map(|w| w.1),
        ..Default::default()
    };
    let failed = |source| CalibrateError::Run {
        label: format!("{p:?}"),
        source,
    };
    let specimen = build_specimen(&scene, &opts).map_err(failed)?;
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<Result<PressureResult, crate::run::RunError>>>> =
        pressures.iter().map(|_| Mutex::new(None)).collect();
    std::thread::scope(|sc| {
        for _ in 0..parallel {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                let Some(&s3) = pressures.get(i) else { return };
                let res = evaluate_one(&scene, &specimen, s3, &opts, work.map(|w| w.0));
                *slots[i].lock().expect("slot") = Some(res);
            });
        }
    });
    if let Some((w, _)) = work {
        let _ = std::fs::remove_dir(w); // its test folders are gone when they all finished
    }
    let mut per = Vec::new();
    for slot in slots {
        match slot.into_inner().expect("slot") {
            Some(Ok(r)) => per.push(r),
            Some(Err(e)) => return Err(failed(e)),
            None => unreachable!("every pressure ran"),
        }
    }
    Ok((per, t0.elapsed().as_secs_f64()))
}

/// One test of an evaluation (see [`evaluate`]).
fn evaluate_one(
    scene: &Scene,
    specimen: &crate::run::Specimen,
    s3: f64,
    opts: &RunOptions,
    work: Option<&Path>,
) -> Result<PressureResult, crate::run::RunError> {
    let dir = work.map(|w| w.join(format!("cp{s3}")));
    if let Some(d) = &dir {
        // a checkpoint that is not this run's (an older calibration's point of the same label)
        // is left behind, not trusted: the test starts afresh
        let hash = crate::run::scene_hash(scene)?;
        if crate::run::checkpoint::read(d, &hash, Stress::from_mpa(s3).pa()).is_err() {
            let _ = std::fs::remove_dir_all(d);
        }
        std::fs::create_dir_all(d).map_err(|source| crate::run::RunError::Folder {
            path: d.clone(),
            source,
        })?;
    }
    let t = run_test(scene, specimen, Stress::from_mpa(s3), opts, dir.as_deref())?;
    let s = &t.output.summary;
    if let Err(reason) = crate::run::integrity(scene, s) {
        return Err(crate::run::RunError::TestFailed {
            sigma3_mpa: s3,
            reason,
            dir: None,
        });
    }
    if let Some(d) = &dir {
        let _ = std::fs::remove_dir_all(d);
    }
    Ok(PressureResult {
        sigma3_mpa: s3,
        q_peak_mpa: s.peak_deviatoric_mpa,
        e_gpa: s.young_modulus_gpa,
        nu: s.poisson_ratio,
        tensile: s.tensile_cracks,
        shear: s.shear_cracks,
    })
}

/// `calibrate-run`: one evaluation written as a [`JobResult`] JSON file (atomically).
#[allow(clippy::too_many_arguments)]
pub fn run_job(
    scene_path: &Path,
    params: &Params,
    pressures: &[f64],
    resolution: f64,
    iteration: usize,
    label: &str,
    threads: Option<usize>,
    cache: Option<&Path>,
    out: &Path,
) -> Result<JobResult, CalibrateError> {
    let text = read(scene_path)?;
    let base = Scene::from_file(scene_path)?;
    let scene = calibrated_scene(&text, scene_path, &base, params)?;
    // the job's own work folder beside its result file: a killed job run again goes on
    let work = out.with_extension("work");
    let (per, wall) = evaluate(
        &scene,
        params,
        pressures,
        resolution,
        threads,
        cache,
        1,
        Some((&work, CHECKPOINT_EVERY)),
    )?;
    let _ = std::fs::remove_dir_all(&work);
    let job = JobResult {
        iteration,
        label: label.to_string(),
        params: *params,
        resolution,
        per,
        wall_time_s: wall,
    };
    if let Some(d) = out.parent() {
        mkdir(d)?;
    }
    save(out, &to_json(&job)?)?;
    Ok(job)
}

fn to_json<T: Serialize>(v: &T) -> Result<Vec<u8>, CalibrateError> {
    serde_json::to_vec_pretty(v).map_err(|e| {
        CalibrateError::Output(crate::output::OutputError::Encode {
            what: "calibration JSON",
            message: e.to_string(),
        })
    })
}

fn mkdir(d: &Path) -> Result<(), CalibrateError> {
    std::fs::create_dir_all(d).map_err(|e| CalibrateError::File {
        path: d.display().to_string(),
        message: e.to_string(),
    })
}

fn read(path: &Path) -> Result<String, CalibrateError> {
    std::fs::read_to_string(path).map_err(|e| CalibrateError::File {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// FNV-1a 64-bit.
fn fnv(text: &str) -> String {
    crate::hash::fnv_hex(text.as_bytes())
}

/// The iteration state (`state.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct State {
    /// Hash of the scene file's and the lab file's text.
    pub scene_hash: String,
    pub scene: PathBuf,
    pub resolution: f64,
    pub targets: Targets,
    pub outcome: Outcome,
}

/// The records of `runs.csv`.
struct Store {
    path: PathBuf,
    pressures: Vec<f64>,
    rows: Vec<RunRecord>,
}

const RES_NAMES: [&str; M] = [
    "r_e",
    "r_q_level",
    "r_slope",
    "r_ratio_level",
    "r_ratio_trend",
    "r_nu",
    "worst_q_error",
    "worst_e_error",
    "ln_ratio_min",
    "ln_ratio_max",
    "worst_nu_error",
];
const PER_NAMES: [&str; 5] = ["q_peak_mpa", "e_gpa", "nu", "tensile", "shear"];

impl Store {
    fn header(&self) -> Vec<String> {
        let mut h = vec!["iteration".to_string(), "label".into()];
        h.extend(Params::NAMES.iter().map(|s| s.to_string()));
        h.push("resolution".into());
        for p in &self.pressures {
            h.extend(PER_NAMES.iter().map(|n| format!("{n}@{p}")));
        }
        h.extend(RES_NAMES.iter().map(|s| s.to_string()));
        h.push("wall_time_s".into());
        h
    }

    /// The records of `path` (none if it does not exist). The residual columns are computed
    /// again from the per-pressure results against `targets`, so a folder written by a version
    /// with other residuals (the same parameters and pressures) still loads.
    fn load(path: PathBuf, targets: &Targets) -> Result<Store, CalibrateError> {
        let pressures = &targets.pressures_mpa;
        let mut st = Store {
            path,
            pressures: pressures.to_vec(),
            rows: Vec::new(),
        };
        if !st.path.exists() {
            return Ok(st);
        }
        let bad = |m: String| CalibrateError::File {
            path: st.path.display().to_string(),
            message: m,
        };
        let text = read(&st.path)?;
        let mut rd = csv::Reader::from_reader(text.as_bytes());
        let h: Vec<String> = rd
            .headers()
            .map_err(|e| bad(e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        let want = st.header();
        let fixed = 3 + N + 5 * pressures.len();
        if h.len() < fixed + 1 || h[..fixed] != want[..fixed] || h.last() != want.last() {
            return Err(bad(format!(
                "its columns {h:?} are not those of this calibration ({want:?}): another lab file or pressures; use another --out"
            )));
        }
        for (k, row) in rd.records().enumerate() {
            let row = row.map_err(|e| bad(e.to_string()))?;
            let f = |i: usize| -> Result<f64, CalibrateError> {
                row.get(i)
                    .and_then(|v| v.parse::<f64>().ok())
                    .ok_or_else(|| bad(format!("row {}: column {} is not a number", k + 1, h[i])))
            };
            let mut i = 2;
            let mut x = [0.0; N];
            for v in x.iter_mut() {
                *v = f(i)?;
                i += 1;
            }
            let resolution = f(i)?;
            i += 1;
            let mut per = Vec::new();
            for &p in pressures {
                per.push(PressureResult {
                    sigma3_mpa: p,
                    q_peak_mpa: f(i)?,
                    e_gpa: f(i + 1)?,
                    nu: f(i + 2)?,
                    tensile: f(i + 3)? as usize,
                    shear: f(i + 4)? as usize,
                });
                i += 5;
            }
            let r = residuals(&per, targets).map_err(|e| bad(format!("row {}: {e}", k + 1)))?;
            let i = h.len() - 1;
            st.rows.push(RunRecord {
                job: JobResult {
                    iteration: f(0)? as usize,
                    label: row.get(1).unwrap_or("").to_string(),
                    params: Params::from_vec(x),
                    resolution,
                    per,
                    wall_time_s: f(i)?,
                },
                residuals: r,
            });
        }
        Ok(st)
    }

    fn find(&self, p: &Params, resolution: f64) -> Option<&RunRecord> {
        self.rows
            .iter()
            .find(|r| r.job.params == *p && r.job.resolution == resolution)
    }

    fn push(&mut self, rec: RunRecord) -> Result<(), CalibrateError> {
        self.rows.push(rec);
        self.rows
            .sort_by(|a, b| (a.job.iteration, &a.job.label).cmp(&(b.job.iteration, &b.job.label)));
        self.save()
    }

    fn save(&self) -> Result<(), CalibrateError> {
        let mut w = csv::Writer::from_writer(Vec::new());
        let enc = |e: csv::Error| CalibrateError::File {
            path: self.path.display().to_string(),
            message: e.to_string(),
        };
        w.write_record(self.header()).map_err(enc)?;
        for r in &self.rows {
            let mut v = vec![r.job.iteration.to_string(), r.job.label.clone()];
            v.extend(r.job.params.to_vec().iter().map(|x| format!("{x}")));
            v.push(format!("{}", r.job.resolution));
            for p in &r.job.per {
                v.push(format!("{}", p.q_peak_mpa));
                v.push(format!("{}", p.e_gpa));
                v.push(format!("{}", p.nu));
                v.push(p.tensile.to_string());
                v.push(p.shear.to_string());
            }
            v.extend(r.residuals.iter().map(|x| format!("{x}")));
            v.push(format!("{:.3}", r.job.wall_time_s));
            w.write_record(&v).map_err(enc)?;
        }
        let bytes = w.into_inner().map_err(|e| CalibrateError::File {
            path: self.path.display().to_string(),
            message: e.to_string(),
        })?;
        save(&self.path, &bytes)?;
        Ok(())
    }
}

/// Shell quoting for the emitted commands.
fn sh(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=,:+@".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    })
}

/// Check that the folder's state (if any) belongs to this scene and lab file, or put this one's
/// hash on record.
fn open_state(
    state_path: &Path,
    hash: &str,
    scene_path: &Path,
    o: &Options,
    targets: &Targets,
) -> Result<(), CalibrateError> {
    if state_path.exists() {
        let st: State =
            serde_json::from_str(&read(state_path)?).map_err(|e| CalibrateError::File {
                path: state_path.display().to_string(),
                message: e.to_string(),
            })?;
        if st.scene_hash != hash {
            return Err(CalibrateError::Invalid(format!(
                "--out {}: holds the calibration of another scene or lab file (hash {} ≠ {}); use another folder",
                o.out.display(),
                st.scene_hash,
                hash
            )));
        }
    } else {
        // the hash is on record from the first call on, so that a killed calibration's folder
        // is not taken for another scene's
        let st = State {
            scene_hash: hash.to_string(),
            scene: absolute(scene_path),
            resolution: o.resolution,
            targets: targets.clone(),
            outcome: Outcome {
                iterates: Vec::new(),
                jacobian: None,
                converged: false,
                pending: true,
            },
        };
        save(state_path, &to_json(&st)?)?;
    }
    Ok(())
}

/// Calibrate the scene at `scene_path` (see the module doc and [`super::solve`]).
pub fn calibrate(scene_path: &Path, o: &Options) -> Result<Calibration, CalibrateError> {
    let t0 = Instant::now();
    if !(o.resolution > 0.0 && o.resolution.is_finite()) {
        return Err(CalibrateError::Invalid(format!(
            "--resolution = {}: must be a positive number",
            o.resolution
        )));
    }
    if o.jobs == 0 {
        return Err(CalibrateError::Invalid(
            "--jobs = 0: at least one evaluation must run at a time".into(),
        ));
    }
    let text = read(scene_path)?;
    let base = Scene::from_file(scene_path)?;
    base.clone()
        .with_resolution(o.resolution)
        .map_err(|e| CalibrateError::Invalid(format!("--resolution: {e}")))?;
    let lab = match (&o.lab, &base.lab) {
        (Some(p), _) => LabResults::from_file(p)
            .map_err(|e| CalibrateError::Invalid(format!("--lab = {}: {e}", p.display())))?,
        (None, Some(l)) => l.clone(),
        (None, None) => {
            return Err(CalibrateError::Invalid(format!(
                "scene {} has no [lab] section: give the lab results with --lab LAB.csv",
                scene_path.display()
            )))
        }
    };
    let targets = Targets::from_lab(&lab, o.crack_ratio)?;
    let method = Method {
        max_iterations: o.max_iterations,
        ..Default::default()
    };
    let start = match &o.start {
        Some(d) => Some(start_from(d, &method, &targets, o.resolution)?),
        None => None,
    };
    let hash = fnv(&format!(
        "{text}\0{}\0{}\0{}",
        read(&lab.file)?,
        serde_json::to_string(&targets).unwrap_or_default(),
        serde_json::to_string(&start).unwrap_or_default()
    ));
    mkdir(&o.out)?;
    let state_path = o.out.join("state.json");
    open_state(&state_path, &hash, scene_path, o, &targets)?;
    let store = Mutex::new(open_store(o, &targets)?);
    if o.collect {
        collect(&o.out.join("jobs"), &store, &targets)?;
    }
    let emit = o.emit_jobs || o.collect;
    let x0 = match &start {
        Some(s) => s.x0,
        None => Params::from_scene(&base).to_vec(),
    };
    let mut made = 0usize;
    let mut reused = 0usize;
    let mut emitted = 0usize;
    let say = |m: &str| {
        if let Some(f) = &o.progress {
            f(m);
        }
    };
    let outcome = solve(&x0, &method, start.as_ref(), |pts: &[Point]| {
        let mut missing = Vec::new();
        {
            let st = store.lock().expect("store");
            for p in pts {
                match st.find(&Params::from_vec(p.x), o.resolution) {
                    Some(_) => reused += 1,
                    None => missing.push(p.clone()),
                }
            }
        }
        if !missing.is_empty() {
            if emit {
                emitted = emit_jobs(scene_path, &o.out, o, &targets, &missing)?;
                return Ok(None);
            }
            made += missing.len();
            let make = |p: &Params| calibrated_scene(&text, scene_path, &base, p);
            run_points(&make, &missing, o, &targets, &store, &say)?;
        }
        let st = store.lock().expect("store");
        Ok(Some(
            pts.iter()
                .map(|p| {
                    st.find(&Params::from_vec(p.x), o.resolution)
                        .expect("evaluated")
                        .residuals
                })
                .collect(),
        ))
    })?;
    let state = State {
        scene_hash: hash,
        scene: absolute(scene_path),
        resolution: o.resolution,
        targets: targets.clone(),
        outcome: outcome.clone(),
    };
    save(&state_path, &to_json(&state)?)?;
    let mut cal = Calibration {
        targets,
        outcome,
        runs_made: made,
        runs_reused: reused,
        jobs_emitted: emitted,
        calibrated: None,
        report: None,
        wall_time_s: 0.0,
    };
    if !cal.outcome.pending {
        let best = cal
            .outcome
            .best(&method.tolerances)
            .expect("the design gives an iterate")
            .clone();
        let p = Params::from_vec(best.x);
        let st = store.lock().expect("store");
        let mut toml = calibrated_text(&text, scene_path, &base, &p)?;
        if let (Some(_), Some(row)) = (
            &base.ae,
            st.rows.iter().find(|r| r.job.params.to_vec() == best.x),
        ) {
            toml = with_measured_elastic(&toml, &row.job.per);
        }
        let path = o.out.join("calibrated.toml");
        save(&path, toml.as_bytes())?;
        cal.wall_time_s = t0.elapsed().as_secs_f64();
        let md = report_md(scene_path, &lab, &cal, &method, &best, &st.rows, o);
        let rp = o.out.join("calibration.md");
        save(&rp, md.as_bytes())?;
        cal.calibrated = Some(path);
        cal.report = Some(rp);
    } else {
        let _ = std::fs::remove_file(o.out.join("calibrated.toml"));
    }
    cal.wall_time_s = t0.elapsed().as_secs_f64();
    Ok(cal)
}

/// `DIR/runs.csv`, with the runs of the `--start` calibration at this resolution added (they are
/// this calibration's too: not run again).
fn open_store(o: &Options, targets: &Targets) -> Result<Store, CalibrateError> {
    let mut store = Store::load(o.out.join("runs.csv"), targets)?;
    if let Some(d) = &o.start {
        let from = Store::load(d.join("runs.csv"), targets)?;
        for r in from
            .rows
            .into_iter()
            .filter(|r| r.job.resolution == o.resolution)
        {
            if store.find(&r.job.params, r.job.resolution).is_none() {
                store.rows.push(r);
            }
        }
        store.save()?;
    }
    Ok(store)
}

/// Where the calibration in `dir` leaves off (`--start`): its runs (`runs.csv`, residuals against
/// this calibration's targets) at the resolution of its last run, the best of them, and the
/// response surface fitted through them there ([`super::fit_jacobian`], no prior); its runs
/// enter this calibration's fits if it is at the same resolution.
fn start_from(
    dir: &Path,
    m: &Method,
    targets: &Targets,
    resolution: f64,
) -> Result<super::Start, CalibrateError> {
    let path = dir.join("runs.csv");
    if !path.exists() {
        return Err(CalibrateError::Invalid(format!(
            "--start {}: no runs.csv there (not a calibration folder)",
            dir.display()
        )));
    }
    let st = Store::load(path, targets)?;
    let res = st
        .rows
        .iter()
        .max_by_key(|r| r.job.iteration)
        .map(|r| r.job.resolution);
    let pts: Vec<(Vector, Residuals)> = st
        .rows
        .iter()
        .filter(|r| Some(r.job.resolution) == res)
        .map(|r| (r.job.params.to_vec(), r.residuals))
        .collect();
    if pts.len() < N + 1 {
        return Err(CalibrateError::Invalid(format!(
            "--start {}: {} runs at its resolution; a response surface in {N} parameters needs at least {}",
            dir.display(),
            pts.len(),
            N + 1
        )));
    }
    let tol = &m.tolerances;
    let best = (0..pts.len())
        .min_by(|&a, &b| {
            tol.scaled_norm(&pts[a].1)
                .total_cmp(&tol.scaled_norm(&pts[b].1))
        })
        .expect("points");
    // no prior: the points alone (the ridge then only keeps unspanned directions at zero)
    let jacobian = super::fit_jacobian(&pts, best, &[[0.0; N]; M], m);
    Ok(super::Start {
        x0: pts[best].0,
        jacobian,
        points: if res == Some(resolution) {
            pts.clone()
        } else {
            Vec::new()
        },
    })
}

/// Run the missing points, `o.jobs` at a time, each recorded as soon as it ends.
fn run_points(
    make: &(dyn Fn(&Params) -> Result<Scene, CalibrateError> + Sync),
    pts: &[Point],
    o: &Options,
    targets: &Targets,
    store: &Mutex<Store>,
    say: &(dyn Fn(&str) + Sync),
) -> Result<(), CalibrateError> {
    let workers = o.jobs.min(pts.len()).max(1);
    let threads = if workers > 1 { Some(1) } else { o.threads };
    // one point with several jobs allowed: its pressures run side by side
    let parallel = if workers == 1 { o.jobs } else { 1 };
    let next = std::sync::atomic::AtomicUsize::new(0);
    let first_error: Mutex<Option<CalibrateError>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                if first_error.lock().expect("error").is_some() {
                    return;
                }
                let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                let Some(p) = pts.get(i) else { return };
                let params = Params::from_vec(p.x);
                let cache = o.out.join("packs");
                let work = o.out.join("work").join(&p.label);
                let res = make(&params)
                    .and_then(|scene| {
                        evaluate(
                            &scene,
                            &params,
                            &targets.pressures_mpa,
                            o.resolution,
                            threads,
                            Some(&cache),
                            parallel,
                            Some((&work, o.checkpoint_every)),
                        )
                    })
                    .map_err(|e| match e {
                        CalibrateError::Run { source, .. } => CalibrateError::Run {
                            label: p.label.clone(),
                            source,
                        },
                        e => e,
                    })
                    .and_then(|(per, wall)| {
                        let r = residuals(&per, targets)?;
                        say(&format!(
                            "{}: {:?} → residuals {:?} ({wall:.1} s)",
                            p.label,
                            params.to_vec(),
                            r
                        ));
                        store.lock().expect("store").push(RunRecord {
                            job: JobResult {
                                iteration: p.iteration,
                                label: p.label.clone(),
                                params,
                                resolution: o.resolution,
                                per,
                                wall_time_s: wall,
                            },
                            residuals: r,
                        })
                    });
                if let Err(e) = res {
                    first_error.lock().expect("error").get_or_insert(e);
                    return;
                }
            });
        }
    });
    match first_error.into_inner().expect("error") {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Write `jobs.txt`: one self-contained command per missing point. Returns how many.
fn emit_jobs(
    scene_path: &Path,
    dir: &Path,
    o: &Options,
    targets: &Targets,
    pts: &[Point],
) -> Result<usize, CalibrateError> {
    let scene = absolute(scene_path);
    let dir = absolute(dir);
    let pressures: Vec<String> = targets
        .pressures_mpa
        .iter()
        .map(|p| format!("{p}"))
        .collect();
    let mut text = String::new();
    for p in pts {
        let params = serde_json::to_string(&Params::from_vec(p.x)).unwrap_or_default();
        let out = dir.join("jobs").join(format!("{}.json", p.label));
        text.push_str(&format!(
            "{} calibrate-run {} --params {} --resolution {} --pressures {} --iteration {} --label {} --threads 1 --cache {} --out {}\n",
            sh(&o.program.display().to_string()),
            sh(&scene.display().to_string()),
            sh(&params),
            o.resolution,
            pressures.join(","),
            p.iteration,
            sh(&p.label),
            sh(&dir.join("packs").display().to_string()),
            sh(&out.display().to_string()),
        ));
    }
    mkdir(&dir.join("jobs"))?;
    save(&dir.join("jobs.txt"), text.as_bytes())?;
    Ok(pts.len())
}

/// Read every `jobs/*.json` into the store (those not in it yet).
fn collect(jobs: &Path, store: &Mutex<Store>, targets: &Targets) -> Result<(), CalibrateError> {
    let Ok(entries) = std::fs::read_dir(jobs) else {
        return Ok(());
    };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    let mut st = store.lock().expect("store");
    for f in files {
        let job: JobResult =
            serde_json::from_str(&read(&f)?).map_err(|e| CalibrateError::File {
                path: f.display().to_string(),
                message: e.to_string(),
            })?;
        let same_pressures = job.per.len() == targets.pressures_mpa.len()
            && job
                .per
                .iter()
                .zip(&targets.pressures_mpa)
                .all(|(a, b)| (a.sigma3_mpa - b).abs() < 1e-9);
        if !same_pressures {
            return Err(CalibrateError::File {
                path: f.display().to_string(),
                message: format!(
                    "its pressures are not the calibration's {:?} MPa",
                    targets.pressures_mpa
                ),
            });
        }
        if st.find(&job.params, job.resolution).is_some() {
            continue;
        }
        let r = residuals(&job.per, targets)?;
        st.push(RunRecord { job, residuals: r })?;
    }
    Ok(())
}

/// The AE model's elastic constants set to the calibrated specimen's own: E the mean over the
/// pressures, ν the median (the shear-wave speed that sets the events' durations then comes from
/// the specimen, not from the lab). Changes nothing the calibration measured (it runs without AE).
fn with_measured_elastic(toml: &str, per: &[super::PressureResult]) -> String {
    let e = per.iter().map(|p| p.e_gpa).sum::<f64>() / per.len().max(1) as f64;
    let nu = super::median_nu(per);
    if !(e > 0.0 && nu > 0.0 && nu < 0.5) {
        return toml.to_string();
    }
    let t = scene_text::set_key(toml, "ae", "shear_wave_young_gpa", &scene_text::float(e));
    scene_text::set_key(&t, "ae", "shear_wave_poisson", &scene_text::float(nu))
}

/// The scene a run of the calibration evaluates: `calibrated_text` read back, so that it is
/// exactly the scene the calibrated file gives (the keys through their file units; computing
/// them in SI with [`apply`] can differ in the last bit, and a DEM run is chaotic enough for
/// such a difference to move q_peak by a percent or two at full resolution).
pub fn calibrated_scene(
    text: &str,
    scene_path: &Path,
    base: &Scene,
    p: &Params,
) -> Result<Scene, CalibrateError> {
    let t = calibrated_text(text, scene_path, base, p)?;
    Scene::from_toml(&t, &scene_path.display().to_string()).map_err(|e| {
        CalibrateError::Invalid(format!("the calibrated scene does not read back: {e}"))
    })
}

/// The input scene text with the calibrated keys replaced (comments kept), and its relative
/// file paths made absolute (the file is written in another folder).
pub fn calibrated_text(
    text: &str,
    scene_path: &Path,
    base: &Scene,
    p: &Params,
) -> Result<String, CalibrateError> {
    let s = apply(p, base);
    let f = scene_text::float;
    let mut t = text.to_string();
    let keys = [
        ("contact", "modulus_gpa", s.contact.modulus * 1e-9),
        ("bond", "modulus_gpa", s.bond.modulus * 1e-9),
        (
            "bond",
            "tensile_strength_mean_mpa",
            s.bond.tensile_strength.0 * 1e-6,
        ),
        (
            "bond",
            "tensile_strength_std_mpa",
            s.bond.tensile_strength.1 * 1e-6,
        ),
        ("bond", "cohesion_mean_mpa", s.bond.cohesion.0 * 1e-6),
        ("bond", "cohesion_std_mpa", s.bond.cohesion.1 * 1e-6),
        ("bond", "friction_angle_deg", p.friction_angle_deg),
        ("contact", "stiffness_ratio", s.contact.stiffness_ratio),
        ("bond", "stiffness_ratio", s.bond.stiffness_ratio),
        ("contact", "friction", s.contact.friction),
        (
            "specimen",
            "pack_modulus_gpa",
            s.pack_modulus.unwrap_or(s.contact.modulus) * 1e-9,
        ),
        (
            "specimen",
            "pack_stiffness_ratio",
            s.pack_stiffness_ratio.unwrap_or(s.contact.stiffness_ratio),
        ),
    ];
    for (sec, key, v) in keys {
        t = scene_text::set_key(&t, sec, key, &f(v));
    }
    let parsed: crate::scene::SceneFile =
        toml::from_str(text).map_err(|e| CalibrateError::File {
            path: scene_path.display().to_string(),
            message: e.to_string(),
        })?;
    let folder = scene_path.parent().unwrap_or(Path::new("."));
    let abs = |rel: &str| {
        let q = Path::new(rel);
        if q.is_relative() {
            Some(absolute(&folder.join(q)).display().to_string())
        } else {
            None
        }
    };
    if let Some(a) = parsed.lab.as_ref().and_then(|l| abs(&l.results_csv)) {
        t = scene_text::set_key(&t, "lab", "results_csv", &scene_text::string(&a));
    }
    if let Some(a) = parsed.sensors.as_ref().and_then(|l| abs(&l.array)) {
        t = scene_text::set_key(&t, "sensors", "array", &scene_text::string(&a));
    }
    let t = format!(
        "# Calibrated by `demae calibrate` from {} (see calibration.md): [contact] and [bond]\n\
         # modulus_gpa, stiffness_ratio and friction, [specimen] pack_* (the pack every run of the\n\
         # calibration used), [bond] tensile_strength_*, cohesion_* and friction_angle_deg are the\n\
         # calibration's; the [paper]/[ours] tags on those lines are the input's. File paths made absolute.\n{t}",
        scene_path.display()
    );
    Scene::from_toml(&t, "calibrated.toml").map_err(|e| {
        CalibrateError::Invalid(format!("the calibrated scene does not read back: {e}"))
    })?;
    Ok(t)
}

fn report_md(
    scene_path: &Path,
    lab: &LabResults,
    cal: &Calibration,
    m: &Method,
    best: &super::Iterate,
    rows: &[RunRecord],
    o: &Options,
) -> String {
    let t = &cal.targets;
    let tol = &m.tolerances;
    let mut s = String::new();
    s.push_str("# Calibration report\n\n");
    s.push_str(&format!(
        "Scene `{}`, lab file `{}`, resolution scale {}, pressures {:?} MPa.\n\n",
        scene_path.display(),
        lab.file.display(),
        o.resolution,
        t.pressures_mpa
    ));
    s.push_str("## Targets\n\n| target | lab | tolerance |\n|---|---|---|\n");
    s.push_str(&format!(
        "| E: mid-range of its per-σ3 errors (lab mean {:.3} GPa) | 0 | ±{:.0} % |\n",
        t.e_mean_gpa,
        tol.e * 100.0
    ));
    s.push_str(&format!(
        "| q_peak: mid-range of its per-σ3 errors (lab line intercept {:.3} MPa) | 0 | ±{:.0} % |\n",
        t.intercept_mpa,
        tol.q_level * 100.0
    ));
    s.push_str(&format!(
        "| q–σ3 slope | {:.4} | ±{:.0} % |\n",
        t.slope,
        tol.slope * 100.0
    ));
    s.push_str(&format!(
        "| tensile : shear cracks at every σ3 | {:.3} | [{:.3}, {:.3}] |\n",
        t.crack_ratio,
        t.crack_ratio * tol.ratio_band.0,
        t.crack_ratio * tol.ratio_band.1
    ));
    s.push_str(&format!(
        "| ν at every σ3 (the lab means {:?}; level: the median error) | {:.3} (mean) | ±{:.3} |\n",
        t.nu_per_pressure, t.nu, tol.nu
    ));
    s.push_str(&format!(
        "| q_peak and E at each σ3 | the lab means {:?} MPa, {:?} GPa | ±{:.0} % |\n\n",
        t.q_peak_mpa,
        t.e_gpa,
        tol.per_pressure * 100.0
    ));
    s.push_str(&match &o.start {
        None => "## Method\n\nA one-factor design (the start point; +20 % on the modulus, σ̄c and c̄/σ̄c; +10° on φ̄; +40 % on κ; +30 % on μ) gives the initial Jacobian; then trust-region Newton steps on a linear response surface refitted through every run so far, clamped to ×2 per step (φ̄ ±15°) and to the physical bounds, each from the best point so far; the E row is exact in the modulus (E ∝ modulus).\n\n".to_string(),
        Some(d) => format!("## Method\n\nStarted from the best run of the calibration in `{}` and the response surface fitted through its runs (its runs at this resolution are reused); then trust-region Newton steps on the surface refitted through every run so far, clamped to ×2 per step (φ̄ ±15°) and to the physical bounds, each from the best point so far; the E row is exact in the modulus.\n\n", d.display()),
    });
    s.push_str(&format!(
        "## Iterations\n\n{}\n\n| iteration | E_c (GPa) | σ̄c (MPa) | c̄/σ̄c | φ̄ (°) | κ | μ | E level | q level | r_slope | ratio level | ratio trend | ν level | worst q | worst E | ln ratio min, max | worst ν | within tolerance |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        if cal.outcome.converged {
            "Converged."
        } else {
            "Not converged within --max-iterations: the calibrated scene is the best iterate (smallest scaled residual)."
        }
    ));
    for it in &cal.outcome.iterates {
        s.push_str(&format!(
            "| {} | {:.4} | {:.4} | {:.4} | {:.3} | {:.3} | {:.3} | {:+.4} | {:+.4} | {:+.4} | {:+.4} | {:+.4} | {:+.4} | {:.4} | {:.4} | {:+.3}, {:+.3} | {:.3} | {} |\n",
            it.iteration,
            it.x[0],
            it.x[1],
            it.x[2],
            it.x[3],
            it.x[4],
            it.x[5],
            it.r[0],
            it.r[1],
            it.r[2],
            it.r[3],
            it.r[4],
            it.r[5],
            it.r[6],
            it.r[7],
            it.r[8],
            it.r[9],
            it.r[10],
            if it.converged { "yes" } else { "no" }
        ));
    }
    s.push_str(&format!(
        "\nCalibrated (iteration {}): E_c = {:.4} GPa, σ̄c = {:.4} MPa, c̄/σ̄c = {:.4}, φ̄ = {:.3}°, κ = {:.3}, μ = {:.3} → `calibrated.toml`.\n\n",
        best.iteration, best.x[0], best.x[1], best.x[2], best.x[3], best.x[4], best.x[5]
    ));
    if let Some(row) = rows.iter().find(|r| r.job.params.to_vec() == best.x) {
        s.push_str("| σ3 (MPa) | q_peak (MPa) | lab q_peak | E (GPa) | lab E | ν | tensile | shear |\n|---|---|---|---|---|---|---|---|\n");
        for (k, p) in row.job.per.iter().enumerate() {
            s.push_str(&format!(
                "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} |\n",
                p.sigma3_mpa,
                p.q_peak_mpa,
                t.q_peak_mpa[k],
                p.e_gpa,
                t.e_gpa[k],
                p.nu,
                p.tensile,
                p.shear
            ));
        }
        s.push('\n');
    }
    let total: f64 = rows.iter().map(|r| r.job.wall_time_s).sum();
    s.push_str(&format!(
        "## Runs\n\n{} evaluations recorded in `runs.csv` ({:.1} s of run wall time in all); this call ran {} and reused {}; its wall time {:.1} s.\n",
        rows.len(),
        total,
        cal.runs_made,
        cal.runs_reused,
        cal.wall_time_s
    ));
    s
}
