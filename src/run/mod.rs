//! The run layer: one triaxial run assembled from a validated [`Scene`].
//!
//! [`run_triaxial`] builds the specimen (pack and bonds, the pack cached by its parameters), then
//! for each confining pressure of the scene runs the procedure with exactly the observers the
//! scene names (the AE model for `[ae]`, the MCAP writer for `[output] mcap`), applies the sensor
//! layer to the AE catalogue when the scene has `[sensors]`, and hands each finished test to the
//! output layer (when [`RunOptions::out`] is set) before the next pressure starts, so a long
//! multi-pressure run never loses a finished test. The CLI, the calibration, sweeps and the
//! examples all call it.
//!
//! ```no_run
//! use demae::{run::{run_triaxial, RunOptions}, scene::Scene, units::Stress};
//! let mut scene = Scene::from_file("specimens/argillaceous-sandstone.toml".as_ref())?
//!     .with_resolution(2.0)?;
//! scene.confining = vec![Stress::from_mpa(2.0)];
//! let results = run_triaxial(&scene, &RunOptions::default())?;
//! println!("q_peak = {:.2} MPa", results.tests[0].output.summary.peak_deviatoric_mpa);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod checkpoint;
pub mod observers;
pub mod sensors;

use crate::ae::{stats, AeCatalogue, AeConfig, AeError, AeMonitor, ShearWaveSpeed};
use crate::engine::membrane::{Membrane, MembraneSpec};
use crate::engine::{Bond, EngineError, Particles};
use crate::output::{McapFile, McapObserver, OutputError, SensorGlyph, VtkFiles, VtkObserver};
use crate::procedure::triaxial::Confinement;
use crate::procedure::triaxial::TestOutput;
use crate::procedure::triaxial::TestSummary;
use crate::scene::Scene;
use crate::specimen::{bonding::install_bonds, cache::cached_pack, pack::PackReport};
use crate::units::Stress;
use observers::{AeObserver, RunObservers};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A listener for [`RunEvent`]s.
pub type EventSink = Arc<dyn Fn(&RunEvent) + Send + Sync>;

/// How to run (what the scene does not say: machine and folders).
#[derive(Clone, Default)]
pub struct RunOptions {
    /// Worker threads (None: all cores). Results are the same for any count.
    pub threads: Option<usize>,
    /// Folder of cached packs (None: pack every time, cache nothing).
    pub cache: Option<PathBuf>,
    /// Run folder: each test's files are written there as soon as it ends (one sub-folder per
    /// pressure when there are several). None: nothing is written, results are only returned
    /// (a scene asking for an MCAP file then needs a folder and is refused).
    pub out: Option<PathBuf>,
    /// Called with progress and milestones (the CLI's progress bar and messages).
    pub on_event: Option<EventSink>,
    /// Refuse a scene whose estimated sphere count exceeds this (None: [`DEFAULT_MAX_SPHERES`]).
    pub max_spheres: Option<usize>,
    /// A graceful stop: when this holds a non-zero value (the CLI stores the number of the
    /// signal that asked), the test ends at the next step, its outputs are written with
    /// `"interrupted": true`, no further pressure starts, and the run returns
    /// [`RunError::Interrupted`].
    pub stop: Option<Arc<std::sync::atomic::AtomicUsize>>,
    /// Resume a run in `out`: a pressure whose folder holds a finished test's `summary.json` is
    /// kept and skipped; one with a checkpoint goes on from it; the others run (again) from
    /// their start. The caller makes sure the folder is this scene's.
    pub resume: bool,
    /// Write a checkpoint of the running test this often (and at a graceful stop, always, when
    /// there is a folder); with `resume`, a test with a checkpoint goes on from it.
    pub checkpoint_every: Option<std::time::Duration>,
    /// `--live`: every test also logs its Foxglove channels to this WebSocket server (with or
    /// without an MCAP file).
    pub live: Option<crate::output::live::LiveServer>,
}

/// The default size guard: 2,000,000 spheres (the engine's flat arrays, neighbour and bond
/// lists take of the order of 1–2 kB per sphere: a few GB, the size of a workstation).
pub const DEFAULT_MAX_SPHERES: usize = 2_000_000;

/// The volume of the scene's cylinder \[m³\].
fn cylinder_volume(scene: &Scene) -> f64 {
    std::f64::consts::PI * scene.radius * scene.radius * scene.height
}

/// The number of spheres a scene's pack will hold, estimated before packing: the cylinder's
/// volume at a solid fraction of 0.62 (the packs' porosity is 0.38–0.39) over the mean sphere
/// volume of radii uniform on [R_min, R_max], ⟨r³⟩ = (R_max⁴ − R_min⁴)/(4 (R_max − R_min)).
pub fn estimated_spheres(scene: &Scene) -> f64 {
    let (a, b) = (scene.rmin, scene.rmin * scene.ratio);
    let r3 = if b > a {
        (b.powi(4) - a.powi(4)) / (4.0 * (b - a))
    } else {
        a.powi(3)
    };
    0.62 * cylinder_volume(scene) / (4.0 / 3.0 * std::f64::consts::PI * r3)
}

/// What a run reports as it goes.
pub enum RunEvent<'a> {
    /// The specimen is ready.
    Specimen(&'a Specimen),
    /// A stage of a test advanced.
    Progress {
        confining: Stress,
        stage: &'a str,
        axial_strain: f64,
        deviatoric: Stress,
        tensile: usize,
        shear: usize,
        fraction: f64,
    },
    /// A resumed run kept the finished test in `dir`.
    Kept { confining: Stress, dir: &'a Path },
    /// A test goes on from its checkpoint (the stage it was in, the step).
    Resumed {
        confining: Stress,
        stage: &'a str,
        step: u64,
    },
    /// A checkpoint was written: the stage and step it holds, its size and the time it took.
    Checkpointed {
        stage: &'a str,
        step: u64,
        bytes: u64,
        seconds: f64,
    },
    /// A test finished (and its files, if any, are written in `dir`).
    TestDone {
        results: &'a TestResults,
        dir: Option<&'a Path>,
    },
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("specimen: {0}")]
    Specimen(String),
    #[error("membrane: {0}")]
    Membrane(String),
    #[error(transparent)]
    Engine(#[from] EngineError),
    #[error("AE model: {0}")]
    Ae(#[from] AeError),
    #[error("sensor layer: {0}")]
    Sensors(String),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error(
        "the scene asks for an MCAP file ([output] mcap = true) but the run has no output folder"
    )]
    McapWithoutFolder,
    #[error(
        "the scene asks for ParaView files ([output] vtk = true) but the run has no output folder"
    )]
    VtkWithoutFolder,
    #[error("the test at σ3 = {sigma3_mpa} MPa went wrong: {reason}{}", match dir { Some(d) => format!(" (its records are kept in {} with failed.json; no summary.json)", d.display()), None => String::new() })]
    TestFailed {
        sigma3_mpa: f64,
        reason: String,
        dir: Option<PathBuf>,
    },
    #[error("interrupted (signal {signal}) during the test at σ3 = {sigma3_mpa} MPa{}", match dir { Some(d) => format!("; what it had is written in {} (summary.json says \"interrupted\": true)", d.display()), None => String::new() })]
    Interrupted {
        signal: usize,
        sigma3_mpa: f64,
        dir: Option<PathBuf>,
    },
    #[error("interrupted (signal {signal}) before the test at σ3 = {sigma3_mpa} MPa began; the tests finished before it are written")]
    InterruptedBefore { signal: usize, sigma3_mpa: f64 },
    #[error("checkpoint {0}")]
    Checkpoint(String),
    #[error("cannot create run folder {path}: {source}")]
    Folder {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The bonded specimen every test of a run starts from.
pub struct Specimen {
    pub particles: Particles,
    pub bonds: Vec<Bond>,
    pub pack: PackReport,
    /// The pack came from the cache.
    pub cached: bool,
    /// Wall time to pack (or read) and bond [s].
    pub wall_time_s: f64,
}

/// One test of a run.
pub struct TestResults {
    pub confining: Stress,
    /// The procedure's records, crack catalogue and figures.
    pub output: TestOutput,
    pub ae: Option<AeResults>,
    pub sensors: Option<sensors::SensorResults>,
    pub mcap: Option<McapFile>,
    /// The ParaView files (`[output] vtk`).
    pub vtk: Option<VtkFiles>,
}

pub struct AeResults {
    pub catalogue: AeCatalogue,
    pub summary: stats::AeSummary,
    /// Wall time of the AE model / wall time of the test.
    pub wall_time_fraction: f64,
}

pub struct RunResults {
    pub specimen: Specimen,
    pub tests: Vec<TestResults>,
    /// The four-pressure table (Markdown) of a multi-pressure run with an output folder.
    pub table_md: Option<String>,
}

/// Build the specimen, run every pressure of the scene, write each test (if `opts.out`).
pub fn run_triaxial(scene: &Scene, opts: &RunOptions) -> Result<RunResults, RunError> {
    if scene.output.mcap.is_some() && opts.out.is_none() {
        return Err(RunError::McapWithoutFolder);
    }
    if scene.output.vtk.is_some() && opts.out.is_none() {
        return Err(RunError::VtkWithoutFolder);
    }
    let specimen = build_specimen(scene, opts)?;
    emit(opts, &RunEvent::Specimen(&specimen));
    let several = scene.confining.len() > 1;
    let mut tests = Vec::new();
    let mut rows = Vec::new();
    for &s3 in &scene.confining {
        // a signal during the pack or the previous test's AE and sensor work: no new test starts
        let signal = stop_signal(opts);
        if signal != 0 {
            return Err(RunError::InterruptedBefore {
                signal,
                sigma3_mpa: s3.mpa(),
            });
        }
        let dir = opts.out.as_ref().map(|o| {
            if several {
                o.join(format!("cp{}", s3.mpa()))
            } else {
                o.clone()
            }
        });
        if let Some(d) = &dir {
            std::fs::create_dir_all(d).map_err(|source| RunError::Folder {
                path: d.clone(),
                source,
            })?;
            if opts.resume {
                if let Some(row) = crate::output::run_files::TableRow::finished_in(d) {
                    emit(
                        opts,
                        &RunEvent::Kept {
                            confining: s3,
                            dir: d,
                        },
                    );
                    rows.push(row);
                    continue;
                }
            }
        }
        let t = run_test(scene, &specimen, s3, opts, dir.as_deref())?;
        if t.output.summary.interrupted {
            if let Some(d) = &dir {
                crate::output::run_files::write_test(d, scene, &specimen.pack, &t)?;
            }
            let signal = stop_signal(opts);
            return Err(RunError::Interrupted {
                signal,
                sigma3_mpa: s3.mpa(),
                dir,
            });
        }
        if let Err(reason) = integrity(scene, &t.output.summary) {
            if let Some(d) = &dir {
                crate::output::run_files::write_failed_test(d, scene, &specimen.pack, &t, &reason)?;
                // a test that went wrong would go wrong again from its checkpoint
                checkpoint::remove(d)?;
            }
            return Err(RunError::TestFailed {
                sigma3_mpa: s3.mpa(),
                reason,
                dir,
            });
        }
        if let Some(d) = &dir {
            crate::output::run_files::write_test(d, scene, &specimen.pack, &t)?;
            // finished: its outputs are the result, the checkpoint has no more use
            checkpoint::remove(d)?;
        }
        emit(
            opts,
            &RunEvent::TestDone {
                results: &t,
                dir: dir.as_deref(),
            },
        );
        rows.push(crate::output::run_files::TableRow::of(&t));
        tests.push(t);
    }
    let table_md = match (&opts.out, several) {
        (Some(o), true) => Some(crate::output::run_files::write_table(
            o,
            &rows,
            scene.lab.as_ref(),
        )?),
        _ => None,
    };
    if let (Some(o), true) = (&opts.out, several) {
        crate::output::report::write_report(o, None)?; // the lab file of the scene's echo
    }
    Ok(RunResults {
        specimen,
        tests,
        table_md,
    })
}

/// The hash of the effective scene (every override applied): what a run folder's marker and a
/// checkpoint name the run by.
pub fn scene_hash(scene: &Scene) -> Result<String, RunError> {
    let json = serde_json::to_string(scene)
        .map_err(|e| RunError::Checkpoint(format!("encoding the scene: {e}")))?;
    Ok(crate::hash::fnv_hex(json.as_bytes()))
}

/// The signal that asked the run to stop, 0 if none.
fn stop_signal(opts: &RunOptions) -> usize {
    opts.stop
        .as_ref()
        .map_or(0, |s| s.load(std::sync::atomic::Ordering::Relaxed))
}

/// Whether a finished test is a result: its consolidation converged, the specimen kept its
/// shape (the consolidated envelope within 1.5× the specimen's radius and height, a positive
/// volume), it reached a peak and its modulus could be fitted. Otherwise why not, in words.
pub fn integrity(scene: &Scene, s: &TestSummary) -> Result<(), String> {
    let rigid = scene.lateral == crate::scene::Lateral::RigidWall;
    if let Some(step) = s.breached_at_step {
        return Err(if rigid {
            format!(
                "{} spheres outside the rigid lateral wall at step {step} (the specimen flew apart or the wall's servo let go)",
                s.spheres_outside
            )
        } else {
            format!(
                "the membrane was breached: {} spheres outside the cell at step {step} (the pressure broke the specimen or pushed spheres through the rubber; [cell] lateral = \"rigid_wall\" holds any pressure)",
                s.spheres_outside
            )
        });
    }
    let v0 = cylinder_volume(scene);
    let kept = (s.consolidated_volume_m3 > 0.0
        && s.consolidated_volume_m3 < crate::procedure::triaxial::FLEW_APART * v0)
        && (s.consolidated_surface_radius_m.is_finite()
            && s.consolidated_surface_radius_m < 1.5 * scene.radius)
        && (s.consolidated_height_m > 0.0 && s.consolidated_height_m < 1.5 * scene.height);
    if s.consolidated_volume_m3 <= 0.0 && !rigid {
        return Err(format!(
            "the membrane turned inside out during consolidation (its enclosed volume {:.3e} m³): the rubber was pushed through the surface spheres (a membrane too soft, or too coarse, for σ3: [cell] membrane_modulus_mpa, membrane_facet_mm, membrane_contact_modulus_gpa; or lateral = \"rigid_wall\", which holds any pressure)",
            s.consolidated_volume_m3
        ));
    }
    if !kept {
        return Err(format!(
            "the specimen lost its integrity: after consolidation its envelope has radius {:.2} mm, height {:.2} mm and volume {:.3e} m³ (the specimen: {:.2} mm, {:.2} mm, {:.3e} m³)",
            s.consolidated_surface_radius_m * 1e3,
            s.consolidated_height_m * 1e3,
            s.consolidated_volume_m3,
            scene.radius * 1e3,
            scene.height * 1e3,
            v0
        ));
    }
    if !s.consolidation_converged {
        let held = match (s.consolidated_platen_mpa, s.consolidated_membrane_mpa) {
            (Some(p), Some(m)) => format!(
                ": at its end the platens held {p:.3} MPa and the {} {m:.3} MPa of σ3 = {} MPa (tolerances {} % and {} %)",
                if rigid { "lateral wall" } else { "membrane transmitted" },
                s.confining_mpa,
                scene.servo.stress_tolerance * 100.0,
                scene.servo.membrane_tolerance * 100.0
            ),
            _ => String::new(),
        };
        return Err(format!(
            "the consolidation did not converge in {} steps (the servo never held the confining stress within its tolerance: [servo]){held}; a pressure that breaks the bonds before loading, or a membrane stiff enough to carry the pressure itself, does this",
            s.steps_consolidation
        ));
    }
    if !(s.peak_deviatoric_mpa > 0.0 && s.peak_deviatoric_mpa.is_finite()) {
        return Err(format!(
            "no peak: the deviatoric stress never rose above {} MPa",
            s.peak_deviatoric_mpa
        ));
    }
    if !s.young_modulus_gpa.is_finite() {
        return Err(format!(
            "E could not be fitted (too few records between {:.0} % and {:.0} % of the peak; [test] modulus_window, [output] record_every)",
            scene.modulus_window[0] * 100.0,
            scene.modulus_window[1] * 100.0
        ));
    }
    Ok(())
}

fn emit(opts: &RunOptions, ev: &RunEvent) {
    if let Some(f) = &opts.on_event {
        f(ev);
    }
}

/// The scene's pack (from the cache when it has it) and its parallel bonds.
pub fn build_specimen(scene: &Scene, opts: &RunOptions) -> Result<Specimen, RunError> {
    let t0 = std::time::Instant::now();
    let limit = opts.max_spheres.unwrap_or(DEFAULT_MAX_SPHERES);
    let n = estimated_spheres(scene);
    // NaN (a degenerate scene) is refused too
    if n.is_nan() || n > limit as f64 {
        return Err(RunError::Specimen(format!(
            "the scene would make about {n:.3e} spheres (cylinder {:.1} × {:.1} mm, radii {:.4}–{:.4} mm), more than the limit of {limit} (--max-spheres)",
            2e3 * scene.radius,
            1e3 * scene.height,
            1e3 * scene.rmin,
            1e3 * scene.rmin * scene.ratio
        )));
    }
    let spec = scene.pack_spec();
    let (mut particles, mut pack, cached) = match &opts.cache {
        Some(dir) => cached_pack(&spec, dir, opts.threads),
        None => crate::specimen::pack::cylinder_pack(&spec, opts.threads)
            .map(|(p, r)| (p, r, false))
            .map_err(anyhow::Error::from),
    }
    .map_err(|e| RunError::Specimen(format!("{e:#}")))?;
    // the spheres' density: the scene's, or that which gives its bulk density at this porosity
    let rho = match scene.bulk_density {
        Some(b) => {
            let rho = b / (1.0 - pack.porosity);
            particles.scale_density(rho / spec.density);
            rho
        }
        None => spec.density,
    };
    pack.particle_density_kg_m3 = rho;
    pack.bulk_density_kg_m3 = rho * (1.0 - pack.porosity);
    let bonds = install_bonds(
        &particles,
        &scene.bond,
        scene.gap_ratio,
        scene.seed ^ 0x5eed_b0d5,
    );
    Ok(Specimen {
        particles,
        bonds,
        pack,
        cached,
        wall_time_s: t0.elapsed().as_secs_f64(),
    })
}

/// The confinement a test needs: for σ3 > 0 a flexible membrane or the rigid lateral wall
/// (`[cell] lateral`), nothing for unconfined compression (a run builds only what its scene
/// needs).
pub fn make_confinement(scene: &Scene, s3: Stress) -> Result<Confinement, RunError> {
    if s3.is_zero() {
        return Ok(Confinement::None);
    }
    if scene.lateral == crate::scene::Lateral::RigidWall {
        return Ok(Confinement::RigidWall);
    }
    let spec = MembraneSpec {
        radius: scene.radius,
        modulus: scene.membrane_modulus,
        thickness: scene.membrane_thickness,
        pressure: s3.pa(),
        contact_modulus: scene.membrane_contact_modulus,
        edge_length: scene.membrane_edge(),
        skin: 0.3 * scene.rmin,
        ..Default::default()
    };
    let m =
        Membrane::new(&spec, 0.0, scene.height).map_err(|e| RunError::Membrane(e.to_string()))?;
    Ok(Confinement::Membrane(Box::new(m)))
}

/// One test at confining pressure `s3` on `specimen`, with the scene's observers; the MCAP file
/// (if the scene asks for one) goes into `dir`.
pub fn run_test(
    scene: &Scene,
    specimen: &Specimen,
    s3: Stress,
    opts: &RunOptions,
    dir: Option<&Path>,
) -> Result<TestResults, RunError> {
    let bulk_density = specimen.pack.bulk_density_kg_m3;
    let hash = scene_hash(scene)?;
    // the MCAP writer's state is not in a checkpoint: a test that writes one runs again from
    // its start, so that its file is whole
    let mut resumed = match (dir, opts.resume, &scene.output.mcap) {
        (Some(d), true, None) => checkpoint::read(d, &hash, s3.pa())?,
        _ => None,
    };
    let mut ae = ae_observer(scene, bulk_density, resumed.as_ref())?;
    let vtk = vtk_observer(scene, specimen, s3, dir, &mut resumed, &mut ae)?;
    // the array is read once, before the test, so that a bad file fails before the long run
    let array = match &scene.sensors {
        Some(s) => Some(sensors::load_array(scene, &s.array)?),
        None => None,
    };
    let mcap = mcap_observer(scene, specimen, s3, dir, array.as_ref(), opts)?;
    let track_energy = scene.energy_books || mcap.is_some();
    let stream = match (dir, &resumed) {
        (Some(d), Some(b)) => Some(crate::output::stream::StreamFiles::resume(
            d,
            b.test.records(),
            b.test.crack_rows(),
        )?),
        (Some(d), None) => Some(crate::output::stream::StreamFiles::create(d)?),
        (None, _) => None,
    };
    let checkpoints = dir.map(|d| observers::Checkpoints {
        dir: d.to_path_buf(),
        scene_hash: hash.clone(),
        confining_pa: s3.pa(),
        every: opts.checkpoint_every,
        last: std::time::Instant::now(),
        on_event: opts.on_event.clone(),
        error: None,
    });
    let mut obs = RunObservers {
        ae,
        mcap,
        vtk,
        stop: opts.stop.clone(),
        stream,
        checkpoints,
    };
    let on_event = opts.on_event.clone();
    let progress = move |stage: &str, strain: f64, q: f64, nt: usize, ns: usize, frac: f64| {
        if let Some(f) = &on_event {
            f(&RunEvent::Progress {
                confining: s3,
                stage,
                axial_strain: strain,
                deviatoric: Stress::from_pa(q),
                tensile: nt,
                shear: ns,
                fraction: frac,
            });
        }
    };
    let out = match resumed {
        Some(b) => {
            emit(
                opts,
                &RunEvent::Resumed {
                    confining: s3,
                    stage: b.test.stage_name(),
                    step: b.engine.steps(),
                },
            );
            crate::procedure::triaxial::resume_test(
                scene,
                &specimen.particles,
                b.engine,
                b.membrane,
                b.test,
                s3,
                opts.threads,
                &progress,
                &mut obs,
                track_energy,
            )?
        }
        None => crate::procedure::triaxial::run_test(
            scene,
            &specimen.particles,
            &specimen.bonds,
            s3,
            make_confinement(scene, s3)?,
            opts.threads,
            &progress,
            &mut obs,
            track_energy,
        )?,
    };
    let RunObservers {
        ae,
        mut mcap,
        vtk,
        stream,
        checkpoints,
        ..
    } = obs;
    if let Some(e) = checkpoints.and_then(|c| c.error) {
        return Err(e);
    }
    if let Some(st) = stream {
        st.finish()?;
    }
    // its last frame; a frame that could not be written stopped the test, and is the error here
    let vtk = vtk.map(VtkObserver::finish).transpose()?;
    let s = &out.summary;
    let ae = ae.map(|a| ae_results(a, &out));
    let sensors = match (&scene.sensors, &array, &ae) {
        (Some(settings), Some(array), Some(a)) => Some(sensors::apply(
            scene,
            settings,
            array,
            &a.catalogue,
            &out,
            bulk_density,
        )?),
        _ => None,
    };
    let end_time = out.records.last().map_or(0.0, |r| r.time_s);
    if let (Some(m), Some(sr), Some(a)) = (mcap.as_mut(), &sensors, &ae) {
        m.log_located(end_time, &sensors::located_glyphs(&sr.report, &a.catalogue))
            .map_err(OutputError::from)?;
    }
    let mcap = match mcap {
        Some(m) => m.finish(end_time, &s.stop_reason)?,
        None => None,
    };
    Ok(TestResults {
        confining: s3,
        output: out,
        ae,
        sensors,
        mcap,
        vtk,
    })
}

/// The ParaView writer the scene asks for (its files in `dir/vtk`). A test resumed from a
/// checkpoint goes on with the frames it had written; if one of them is missing, the test runs
/// from its start instead (`resumed` emptied, the AE model afresh), so that its frames are whole.
fn vtk_observer(
    scene: &Scene,
    specimen: &Specimen,
    s3: Stress,
    dir: Option<&Path>,
    resumed: &mut Option<checkpoint::Body>,
    ae: &mut Option<AeObserver>,
) -> Result<Option<VtkObserver>, RunError> {
    let (settings, d) = match (&scene.output.vtk, dir) {
        (Some(v), Some(d)) => (v, d),
        (Some(_), None) => return Err(RunError::VtkWithoutFolder),
        (None, _) => return Ok(None),
    };
    let confined = !s3.is_zero();
    let initial = &specimen.particles.pos;
    if let Some(b) = resumed.as_ref() {
        let events = ae.as_ref().map_or(&[][..], |a| a.monitor.crack_events());
        let (records, cracks) = (b.test.records(), b.test.crack_rows());
        if let Some(o) =
            VtkObserver::resume(d, settings, initial, confined, records, cracks, events)?
        {
            return Ok(Some(o));
        }
        *resumed = None;
        *ae = ae_observer(scene, specimen.pack.bulk_density_kg_m3, None)?;
    }
    Ok(Some(VtkObserver::create(d, settings, initial, confined)?))
}

/// The MCAP writer the scene asks for (its file in `dir`), and/or the live server's logger.
fn mcap_observer(
    scene: &Scene,
    specimen: &Specimen,
    s3: Stress,
    dir: Option<&Path>,
    array: Option<&crate::sensors::SensorArray>,
    opts: &RunOptions,
) -> Result<Option<McapObserver>, RunError> {
    let path = match (&scene.output.mcap, dir) {
        (Some(_), Some(d)) => Some(d.join("run.mcap")),
        (Some(_), None) => return Err(RunError::McapWithoutFolder),
        (None, _) if opts.live.is_none() => return Ok(None),
        (None, _) => None,
    };
    let settings = scene.output.mcap.unwrap_or(crate::scene::McapSettings {
        all_particles: false,
        color: crate::scene::McapColor::Displacement,
    });
    let glyphs = array.map_or_else(Vec::new, sensor_glyphs);
    Ok(Some(
        McapObserver::create(
            path.as_deref(),
            opts.live.as_ref(),
            opts.stop.as_deref(),
            &settings,
            &specimen.particles.pos,
            scene.radius,
            s3,
            &glyphs,
        )
        .map_err(OutputError::from)?,
    ))
}

/// The AE observer the scene asks for, in the state of the checkpoint `resumed` if there is one.
fn ae_observer(
    scene: &Scene,
    bulk_density: f64,
    resumed: Option<&checkpoint::Body>,
) -> Result<Option<AeObserver>, RunError> {
    let Some(a) = &scene.ae else {
        return Ok(None);
    };
    let mut cfg = AeConfig::new(ShearWaveSpeed::Elastic {
        young_pa: a.shear_wave_young,
        poisson: a.shear_wave_poisson,
        density_kg_m3: bulk_density,
    });
    cfg.crack_speed_fraction = a.crack_speed_fraction;
    cfg.same_event_rule = a.same_event_rule;
    cfg.mw_constant = a.mw_constant;
    let (monitor, wall) = match resumed {
        Some(b) => match &b.ae {
            Some(st) => (AeMonitor::with_state(cfg, st.clone())?, b.ae_wall_time_s),
            None => {
                return Err(RunError::Checkpoint(
                    "holds no AE state, but the scene has an [ae] section".into(),
                ))
            }
        },
        None => (AeMonitor::new(cfg)?, 0.0),
    };
    let mut o = AeObserver::new(monitor);
    o.wall_time_s = wall;
    Ok(Some(o))
}

/// The AE catalogue of a finished test and its statistics.
fn ae_results(a: AeObserver, out: &TestOutput) -> AeResults {
    let wall = a.wall_time_s;
    let catalogue = a.monitor.finish();
    let peak_idx = out.peak_record();
    let peak_time = out.records.get(peak_idx).map_or(0.0, |r| r.time_s);
    let hist: Vec<(f64, f64)> = out
        .records
        .iter()
        .map(|r| (r.time_s, r.deviatoric_stress_mpa * 1e6))
        .collect();
    let timing = stats::timing_fractions(&catalogue.events, &hist, peak_time).ok();
    let summary = stats::summarise(&catalogue, timing);
    AeResults {
        catalogue,
        summary,
        wall_time_fraction: wall / out.summary.wall_time_s.max(1e-9),
    }
}

/// The sensors of the array as MCAP glyphs.
fn sensor_glyphs(array: &crate::sensors::SensorArray) -> Vec<SensorGlyph> {
    array
        .sensors
        .iter()
        .map(|s| SensorGlyph {
            label: s.id.clone(),
            position: [s.position.x, s.position.y, s.position.z],
            normal: [s.normal.x, s.normal.y, s.normal.z],
            diameter: 8e-3,
        })
        .collect()
}
