//! `demae triaxial`: the paper's test from a scene file, one or several confining pressures.

use crate::ae::{stats, AeConfig, AeMonitor, ShearWaveSpeed};
use crate::engine::membrane::{Membrane, MembraneSpec};
use crate::output::results::{cracks_csv, plot_stress_strain, stress_strain_csv, write_atomic};
use crate::procedure::triaxial::{run_test, TestOutput, TestSummary};
use crate::scene::Scene;
use crate::specimen::{bonding::install_bonds, cache::cached_pack};
use anyhow::{bail, Context};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::PathBuf;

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
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Skip the AE model.
    #[arg(long)]
    pub no_ae: bool,
    /// Folder of cached packs.
    #[arg(long, default_value = "cache")]
    pub cache: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Also write run.mcap for Foxglove (3D specimen, cracks, AE events, membrane, plots).
    #[arg(long)]
    pub mcap: bool,
    /// With --mcap: draw every sphere, not only the surface skin.
    #[arg(long)]
    pub mcap_all_particles: bool,
    /// With --mcap: colour the spheres by `displacement` (m) or `bonded` (fraction of each
    /// sphere's bonds still intact).
    #[arg(long, default_value = "displacement", value_parser = ["displacement", "bonded"])]
    pub mcap_color: String,
}

/// The run's observer: the AE model after every step, the MCAP logger at every record.
struct RunObserver {
    ae: Option<AeMonitor>,
    ae_time: f64,
    mcap: Option<crate::output::McapLogger>,
    mcap_time: f64,
    mcap_error: Option<String>,
    pending: Vec<crate::output::CrackGlyph>,
    events_logged: usize,
    initial: Vec<crate::engine::Vec3>,
    radius: f64,
    target: f64,
    started: bool,
    color_bonded: bool,
    last_event_count: (f64, usize),
}

impl RunObserver {
    fn mcap_record(
        &mut self,
        e: &crate::engine::Engine,
        conf: Option<&Membrane>,
        r: &crate::procedure::triaxial::Record,
    ) -> Result<(), crate::output::McapError> {
        use crate::output::{EventGlyph, LogLevel, TestState};
        let Some(m) = self.mcap.as_mut() else {
            return Ok(());
        };
        let t = e.time();
        if !self.started {
            self.started = true;
            m.log_message(t, LogLevel::Info, "axial loading starts")?;
        }
        if m.particles_due(t) {
            let p = &e.particles;
            let pos: Vec<[f64; 3]> = p.pos.iter().map(|x| [x.x, x.y, x.z]).collect();
            if self.color_bonded {
                let mut total = vec![0u32; p.len()];
                let mut intact = vec![0u32; p.len()];
                for b in e.bonds() {
                    for q in [b.i as usize, b.j as usize] {
                        total[q] += 1;
                        intact[q] += (!b.broken) as u32;
                    }
                }
                let f: Vec<f64> = total
                    .iter()
                    .zip(&intact)
                    .map(|(&t, &i)| if t > 0 { i as f64 / t as f64 } else { 0.0 })
                    .collect();
                m.log_particles(t, &pos, &p.radius, &f, "bonded_fraction")?;
            } else {
                let disp: Vec<f64> = p
                    .pos
                    .iter()
                    .zip(&self.initial)
                    .map(|(a, b)| (a - b).norm())
                    .collect();
                m.log_particles(t, &pos, &p.radius, &disp, "displacement_m")?;
            }
        }
        if let Some((v, tri)) = conf.map(|c| (c.vertices(), c.triangles())) {
            if m.membrane_due(t) {
                let verts: Vec<[f64; 3]> = v.iter().map(|x| [x.x, x.y, x.z]).collect();
                m.log_membrane(t, &verts, tri)?;
            }
        }
        let zb = e.walls()[0].plane_z().unwrap_or(0.0);
        let zt = e.walls()[1].plane_z().unwrap_or(0.0);
        m.log_platens(t, zb, zt, self.radius)?;
        if !self.pending.is_empty() {
            m.log_cracks(t, &self.pending)?;
            self.pending.clear();
        }
        let mut n_events = 0;
        if let Some(ae) = &self.ae {
            let closed = ae.closed_events();
            n_events = closed.len();
            if closed.len() > self.events_logged {
                let glyphs: Vec<EventGlyph> = closed[self.events_logged..]
                    .iter()
                    .map(|ev| EventGlyph {
                        id: ev.id as u64,
                        position: ev.centre,
                        magnitude: ev.mw,
                    })
                    .collect();
                m.log_events(t, &glyphs)?;
                self.events_logged = closed.len();
            }
        }
        let en = e.energy();
        // AE event rate over the last record interval [1/s of simulated time]
        let (t_last, n_last) = self.last_event_count;
        let ae_rate = if t > t_last {
            (n_events - n_last.min(n_events)) as f64 / (t - t_last)
        } else {
            0.0
        };
        self.last_event_count = (t, n_events);
        m.log_state(
            t,
            &TestState {
                step: r.step,
                stage: r.stage as u32,
                axial_strain: r.axial_strain,
                lateral_strain: r.lateral_strain,
                volumetric_strain: r.volumetric_strain,
                axial_stress: r.axial_stress_mpa * 1e6,
                confining_stress: r.confining_stress_mpa * 1e6,
                confining_target: self.target,
                deviatoric_stress: r.deviatoric_stress_mpa * 1e6,
                tensile_cracks: r.tensile_cracks as u64,
                shear_cracks: r.shear_cracks as u64,
                ae_events: n_events as u64,
                ae_rate,
                strain_energy: en.strain_contacts,
                bond_energy: en.strain_bonds,
                kinetic_energy: en.kinetic,
                friction_work: en.dissipated_friction,
                damping_work: en.dissipated_damping,
                boundary_work: en.work_external,
                released_bond_energy: en.released_breakage,
            },
        )?;
        Ok(())
    }
}

impl crate::procedure::triaxial::Observer for RunObserver {
    fn on_step(&mut self, e: &crate::engine::Engine, strain: f64) {
        if let Some(m) = self.ae.as_mut() {
            let t = std::time::Instant::now();
            m.on_step(e, e.cracks(), strain);
            self.ae_time += t.elapsed().as_secs_f64();
        }
        if self.mcap.is_some() {
            for c in e.cracks() {
                self.pending.push(crate::output::CrackGlyph {
                    id: c.bond as u64,
                    position: [c.position.x, c.position.y, c.position.z],
                    normal: [c.normal.x, c.normal.y, c.normal.z],
                    radius: c.bond_radius,
                    tensile: c.kind == crate::engine::CrackKind::Tensile,
                });
            }
        }
    }
    fn on_record(
        &mut self,
        e: &crate::engine::Engine,
        conf: Option<&Membrane>,
        r: &crate::procedure::triaxial::Record,
    ) {
        if self.mcap.is_none() {
            return;
        }
        let t = std::time::Instant::now();
        if let Err(err) = self.mcap_record(e, conf, r) {
            // stop logging, keep the run; the error is reported and the file is not passed off as complete
            self.mcap_error = Some(err.to_string());
            self.mcap = None;
        }
        self.mcap_time += t.elapsed().as_secs_f64();
    }
}

/// The paper's Table 1 means (three cores per pressure): σ3, q_peak [MPa], E [GPa], ν.
pub const PAPER_TABLE1_MEANS: [(f64, f64, f64, f64); 4] = [
    (0.5, 18.88, 20.83, 0.215),
    (2.0, 20.71, 20.25, 0.196),
    (4.0, 24.79, 21.82, 0.207),
    (6.0, 29.70, 22.05, 0.213),
];

pub fn run(a: &TriaxialArgs) -> anyhow::Result<()> {
    let mut scene = Scene::from_file(&a.scene)?;
    if let Some(r) = a.resolution {
        scene = scene
            .with_resolution(r)
            .map_err(|e| anyhow::anyhow!("--resolution: {e}"))?;
    }
    if let Some(c) = &a.confining_mpa {
        if c.is_empty() || c.iter().any(|p| !(p.is_finite() && *p >= 0.0)) {
            bail!("--confining-mpa = {c:?}: each pressure must be zero or positive");
        }
        scene.confining = c.iter().map(|p| p * 1e6).collect();
    }
    if a.threads == Some(0) {
        bail!("--threads = 0: at least one thread is needed");
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create run folder {}", a.out.display()))?;
    let t0 = std::time::Instant::now();
    let spec = scene.pack_spec();
    let (particles, pack_report, cached) = cached_pack(&spec, &a.cache, a.threads)?;
    let bonds = install_bonds(
        &particles,
        &scene.bond,
        scene.gap_ratio,
        scene.seed ^ 0x5eed_b0d5,
    );
    if !a.quiet {
        eprintln!(
            "specimen: {} spheres, {} bonds, porosity {:.3} ({} in {:.1} s)",
            particles.len(),
            bonds.len(),
            pack_report["porosity"].as_f64().unwrap_or(f64::NAN),
            if cached { "cached pack" } else { "packed" },
            t0.elapsed().as_secs_f64()
        );
    }
    let several = scene.confining.len() > 1;
    let mut table = Vec::new();
    for &s3 in &scene.confining.clone() {
        let dir = if several {
            a.out.join(format!("cp{}", s3 * 1e-6))
        } else {
            a.out.clone()
        };
        std::fs::create_dir_all(&dir)?;
        let row = one_test(a, &scene, &particles, &bonds, s3, &pack_report, &dir)?;
        table.push(row);
    }
    if several {
        write_table(&a.out, &table)?;
    }
    Ok(())
}

/// The confinement a test needs: a flexible membrane for σ3 > 0, nothing for unconfined
/// compression (a run builds only what its scene needs).
pub fn make_confinement(scene: &Scene, s3: f64) -> anyhow::Result<Option<Membrane>> {
    if s3 == 0.0 {
        return Ok(None);
    }
    let mean_d = scene.rmin * (1.0 + scene.ratio);
    let spec = MembraneSpec {
        radius: scene.radius,
        modulus: scene.membrane_modulus,
        thickness: scene.membrane_thickness,
        pressure: s3,
        // the engine's critical timestep counts this penalty's stiffness
        contact_modulus: scene.membrane_contact_modulus,
        edge_length: mean_d,
        skin: 0.3 * scene.rmin,
        ..Default::default()
    };
    // its ends follow the platens, walls 0 (bottom) and 1 (top) of run_test
    let m =
        Membrane::new(&spec, 0.0, scene.height).map_err(|e| anyhow::anyhow!("membrane: {e}"))?;
    Ok(Some(m))
}

#[allow(clippy::too_many_arguments)]
fn one_test(
    a: &TriaxialArgs,
    scene: &Scene,
    particles: &crate::engine::Particles,
    bonds: &[crate::engine::Bond],
    s3: f64,
    pack_report: &serde_json::Value,
    dir: &std::path::Path,
) -> anyhow::Result<(TestSummary, Option<crate::ae::stats::AeSummary>)> {
    let confinement = make_confinement(scene, s3)?;
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template(
                "σ3 {prefix} MPa [{bar:30}] {msg} ({elapsed}, ~{eta} left)",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b.set_prefix(format!("{}", s3 * 1e-6));
        b
    };
    let progress = |stage: &str, strain: f64, q: f64, nt: usize, ns: usize, frac: f64| {
        bar.set_position((frac * 1000.0) as u64);
        bar.set_message(format!(
            "{stage}: axial strain {:.3} %, q {:.2} MPa, cracks {nt} tensile / {ns} shear",
            strain * 100.0,
            q * 1e-6
        ));
    };
    let porosity = pack_report["porosity"].as_f64().unwrap_or(0.4);
    // The AE model needs the specimen's shear-wave speed before the test: from the paper's lab
    // modulus (21.34 GPa) and Poisson's ratio (0.208), with the pack's bulk density.
    let ae_cfg = AeConfig::new(ShearWaveSpeed::Elastic {
        young_pa: 21.34e9,
        poisson: 0.208,
        density_kg_m3: scene.density * (1.0 - porosity),
    });
    let monitor = if a.no_ae {
        None
    } else {
        Some(AeMonitor::new(ae_cfg)?)
    };
    let mcap_path = dir.join("run.mcap");
    let mcap = if a.mcap {
        let opts = crate::output::McapOptions {
            particle_view: if a.mcap_all_particles {
                crate::output::ParticleView::All
            } else {
                crate::output::McapOptions::default().particle_view
            },
            ..Default::default()
        };
        let mut m =
            crate::output::McapLogger::create(mcap_path.with_extension("mcap.partial"), opts)?;
        m.log_message(
            0.0,
            crate::output::LogLevel::Info,
            &format!("consolidation to σ3 = {} MPa", s3 * 1e-6),
        )?;
        if let Some(path) = &scene.sensors {
            let spec = crate::sensors::Specimen::from_mm(scene.radius * 1e3, scene.height * 1e3)?;
            let array = crate::sensors::SensorArray::from_file(path, &spec)?;
            let glyphs: Vec<crate::output::SensorGlyph> = array
                .sensors
                .iter()
                .map(|s| crate::output::SensorGlyph {
                    label: s.id.clone(),
                    position: [s.position.x, s.position.y, s.position.z],
                    normal: [s.normal.x, s.normal.y, s.normal.z],
                    diameter: 8e-3,
                })
                .collect();
            m.log_sensors(0.0, &glyphs)?;
        }
        Some(m)
    } else {
        None
    };
    let mut obs = RunObserver {
        ae: monitor,
        ae_time: 0.0,
        mcap,
        mcap_time: 0.0,
        mcap_error: None,
        pending: Vec::new(),
        events_logged: 0,
        initial: particles.pos.clone(),
        radius: scene.radius,
        target: s3,
        started: false,
        color_bonded: a.mcap_color == "bonded",
        last_event_count: (0.0, 0),
    };
    let out: TestOutput = run_test(
        scene,
        particles,
        bonds,
        s3,
        confinement,
        a.threads,
        &progress,
        &mut obs,
        a.mcap,
    )?;
    bar.finish_and_clear();
    let s = &out.summary;
    let mut summary = json!({
        "scene": scene,
        "seed": scene.seed,
        "pack": pack_report,
        "test": s,
    });
    let mut crack_event: Option<Vec<Option<u64>>> = None;
    let mut ae_row = None;
    let ae_time = obs.ae_time;
    let mut mcap = obs.mcap.take();
    if let Some(err) = &obs.mcap_error {
        bail!("writing {} failed: {err}", mcap_path.display());
    }
    if let Some(m) = obs.ae.take() {
        let cat = m.finish();
        cat.save_events_csv(&dir.join("events.csv"))?;
        crack_event = Some(cat.crack_event.iter().map(|&e| Some(e as u64)).collect());
        let peak_idx = out
            .records
            .iter()
            .enumerate()
            .max_by(|x, y| {
                x.1.deviatoric_stress_mpa
                    .total_cmp(&y.1.deviatoric_stress_mpa)
            })
            .map_or(0, |(i, _)| i);
        let peak_time = out.records.get(peak_idx).map_or(0.0, |r| r.time_s);
        let hist: Vec<(f64, f64)> = out
            .records
            .iter()
            .map(|r| (r.time_s, r.deviatoric_stress_mpa * 1e6))
            .collect();
        let timing = stats::timing_fractions(&cat.events, &hist, peak_time).ok();
        let ae_summary = stats::summarise(&cat, timing);
        summary["ae"] = serde_json::to_value(&ae_summary)?;
        ae_row = Some(ae_summary);
        summary["ae"]["wall_time_fraction"] = json!(ae_time / s.wall_time_s.max(1e-9));
        if let Some(path) = &scene.sensors {
            let times = [0.5, 1.0].map(|f| {
                // first record at which q reaches f × peak (before the peak), and the end
                out.records[..=peak_idx]
                    .iter()
                    .find(|r| r.deviatoric_stress_mpa >= f * s.peak_deviatoric_mpa)
                    .map_or(peak_time, |r| r.time_s)
            });
            let stage_times = [
                times[0],
                times[1],
                out.records.last().map_or(peak_time, |r| r.time_s),
            ];
            let (sv, located) = sensor_layer(scene, path, &cat, s, porosity, dir, &stage_times)?;
            summary["sensors"] = sv;
            if let Some(m) = mcap.as_mut() {
                let t = out.records.last().map_or(0.0, |r| r.time_s);
                let mw: std::collections::HashMap<String, f64> = cat
                    .events
                    .iter()
                    .map(|e| (e.id.to_string(), e.mw))
                    .collect();
                let glyphs: Vec<crate::output::LocatedGlyph> = located
                    .iter()
                    .filter_map(|l| {
                        let p = l.location.position?;
                        let o = l.origin?;
                        Some(crate::output::LocatedGlyph {
                            id: l.event_id.parse().unwrap_or(0),
                            located: [p.x, p.y, p.z],
                            origin: [o.x, o.y, o.z],
                            magnitude: mw.get(&l.event_id).copied().unwrap_or(f64::NAN),
                        })
                    })
                    .collect();
                m.log_located(t, &glyphs)?;
            }
        }
        let title = format!("σ3 = {} MPa", s3 * 1e-6);
        if !cat.events.is_empty() {
            crate::ae::plots::plot_magnitude_histogram(
                &dir.join("ae_magnitudes.png"),
                &cat.events,
                stats::FIG16_BIN_WIDTH,
                &title,
            )?;
            crate::ae::plots::plot_cracks_per_event(
                &dir.join("ae_cracks_per_event.png"),
                &cat.events,
                &title,
            )?;
            let ss: Vec<(f64, f64)> = out
                .records
                .iter()
                .map(|r| (r.axial_strain, r.deviatoric_stress_mpa * 1e6))
                .collect();
            crate::ae::plots::plot_cumulative_ae(
                &dir.join("ae_cumulative.png"),
                &cat.events,
                &ss,
                &title,
            )?;
        }
    }
    write_atomic(
        &dir.join("stress_strain.csv"),
        stress_strain_csv(&out.records).as_bytes(),
    )?;
    write_atomic(
        &dir.join("cracks.csv"),
        cracks_csv(&out.cracks, crack_event.as_deref()).as_bytes(),
    )?;
    plot_stress_strain(
        &dir.join("stress_strain.png"),
        &out.records,
        &format!("σ3 = {} MPa", s3 * 1e-6),
    )?;
    if let Some(mut m) = mcap {
        let t = out.records.last().map_or(0.0, |r| r.time_s);
        m.log_message(
            t,
            crate::output::LogLevel::Info,
            &format!("test ends: {}", s.stop_reason),
        )?;
        let written = m.finish()?;
        std::fs::rename(mcap_path.with_extension("mcap.partial"), &mcap_path)?;
        summary["mcap"] = json!({
            "file": mcap_path.display().to_string(),
            "bytes": std::fs::metadata(&mcap_path).map(|m| m.len()).unwrap_or(0),
            "write_time_fraction": obs.mcap_time / s.wall_time_s.max(1e-9),
            "messages": written.message_count,
            "messages_per_topic": written.messages,
            "time_mapping": "log time = simulated time × 1000 (1 ms simulated = 1 s on the timeline)",
        });
    }
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if !a.quiet {
        eprintln!(
            "σ3 {} MPa: q_peak {:.2} MPa at {:.3} % strain, E {:.2} GPa, ν {:.3}, cracks {} tensile / {} shear, {} steps in {:.1} s ({}); wrote {}",
            s3 * 1e-6,
            s.peak_deviatoric_mpa,
            s.axial_strain_at_peak * 100.0,
            s.young_modulus_gpa,
            s.poisson_ratio,
            s.tensile_cracks,
            s.shear_cracks,
            s.steps,
            s.wall_time_s,
            s.stop_reason,
            dir.display()
        );
    }
    Ok((out.summary, ae_row))
}

/// The synthetic sensor layer on the run's events: arrivals at the array, picks with noise,
/// location, the error against the DEM origin; hits.csv, located.csv and three-view plots.
fn sensor_layer(
    scene: &Scene,
    path: &std::path::Path,
    cat: &crate::ae::AeCatalogue,
    s: &TestSummary,
    porosity: f64,
    dir: &std::path::Path,
    stage_times: &[f64; 3],
) -> anyhow::Result<(serde_json::Value, Vec<crate::sensors::LocatedEvent>)> {
    use crate::sensors::{
        process_catalogue, vp_from_elastic, LocateConfig, LocationVelocity, SensorArray,
        SourceEvent, Specimen, SynthConfig, VelocityModel,
    };
    let spec = Specimen::from_mm(scene.radius * 1e3, scene.height * 1e3)?;
    let array = SensorArray::from_file(path, &spec)?;
    let rho = scene.density * (1.0 - porosity);
    // the specimen's own P-wave speed, from its measured E and ν and its bulk density
    let (e, nu) =
        if s.young_modulus_gpa.is_finite() && s.poisson_ratio > 0.0 && s.poisson_ratio < 0.5 {
            (s.young_modulus_gpa * 1e9, s.poisson_ratio)
        } else {
            (21.34e9, 0.208)
        };
    let vp = vp_from_elastic(e, nu, rho)?;
    let events: Vec<SourceEvent> = cat
        .events
        .iter()
        .filter(|ev| ev.m0 > 0.0)
        .map(|ev| {
            SourceEvent::new(
                ev.id as u64,
                ev.start_time,
                crate::engine::Vec3::from(ev.centre),
                ev.m0,
            )
        })
        .collect();
    let synth = SynthConfig {
        velocity: VelocityModel::Constant { vp_m_s: vp },
        seed: scene.seed,
        ..SynthConfig::default()
    };
    let report = process_catalogue(
        &events,
        &array,
        &synth,
        &LocateConfig::new(vp, spec),
        LocationVelocity::Configured,
    )?;
    report.write(dir)?;
    plot_located(dir, cat, &report, stage_times)?;
    let located = report.located.clone();
    Ok((
        json!({
            "array": path.display().to_string(),
            "vp_m_s": vp,
            "vp_source": format!("vp = sqrt(E(1-nu)/(rho(1+nu)(1-2nu))) with the measured E = {:.2} GPa, nu = {:.3} and bulk density {:.0} kg/m3", e * 1e-9, nu, rho),
            "pick_sigma_s": synth.pick_sigma_s,
            "events": report.n_events,
            "located": report.n_located,
            "share_located": report.share_located,
            "error_median_mm": report.error_median_m.map(|v| v * 1e3),
            "error_p90_mm": report.error_p90_m.map(|v| v * 1e3),
        }),
        located,
    ))
}

/// Located (blue) and DEM-origin (red) events in three views, for the events up to 50 % of the
/// peak, up to the peak and up to the end (the paper's Figs. 12–15 show the lab's in this form).
fn plot_located(
    dir: &std::path::Path,
    cat: &crate::ae::AeCatalogue,
    report: &crate::sensors::CatalogueReport,
    stage_times: &[f64; 3],
) -> anyhow::Result<()> {
    use plotters::prelude::*;
    crate::output::fonts();
    let start: std::collections::HashMap<String, f64> = cat
        .events
        .iter()
        .map(|e| (e.id.to_string(), e.start_time))
        .collect();
    for (name, &t) in ["half_peak", "peak", "post_peak"].iter().zip(stage_times) {
        let path = dir.join(format!("located_{name}.png"));
        let root = BitMapBackend::new(&path, (1200, 480)).into_drawing_area();
        root.fill(&WHITE)?;
        let panels = root.split_evenly((1, 3));
        let views: [(&str, usize, usize, (f64, f64)); 3] = [
            ("x–z", 0, 2, (0.0, 100.0)),
            ("y–z", 1, 2, (0.0, 100.0)),
            ("x–y", 0, 1, (-25.0, 25.0)),
        ];
        for (panel, (label, a, b, yr)) in panels.iter().zip(views) {
            let mut c = ChartBuilder::on(panel)
                .caption(
                    format!("{label}, t ≤ {:.2} ms ({name})", t * 1e3),
                    ("sans-serif", 15),
                )
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(35)
                .build_cartesian_2d(-25.0..25.0, yr.0..yr.1)?;
            c.configure_mesh().x_desc("mm").y_desc("mm").draw()?;
            let shown = report
                .located
                .iter()
                .filter(|l| start.get(&l.event_id).is_some_and(|&s| s <= t));
            c.draw_series(
                shown
                    .clone()
                    .filter_map(|l| l.origin)
                    .map(|o| Circle::new((o[a] * 1e3, o[b] * 1e3), 2, RED.filled())),
            )?;
            c.draw_series(
                shown
                    .filter_map(|l| l.location.position)
                    .map(|p| Circle::new((p[a] * 1e3, p[b] * 1e3), 2, BLUE.filled())),
            )?;
        }
        root.present()?;
    }
    Ok(())
}

fn write_table(
    out: &std::path::Path,
    rows: &[(TestSummary, Option<crate::ae::stats::AeSummary>)],
) -> anyhow::Result<()> {
    let mut csv = String::from("sigma3_mpa,q_peak_mpa,e_gpa,nu,tensile_cracks,shear_cracks,paper_q_peak_mpa,paper_e_gpa,paper_nu,ae_events,single_crack_pct,largest_event_cracks,mw_min,mw_max,mw_mode_bin,events_before_half_peak_pct,events_by_peak_pct,events_after_peak_pct\n");
    let mut md = String::from("| σ3 (MPa) | q_peak (MPa) | E (GPa) | ν | cracks T/S | paper q_peak | paper E | paper ν | AE events | single-crack % | largest | Mw range | Mw mode | before ½ peak % | by peak % | after peak % |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (r, ae) in rows {
        let paper = PAPER_TABLE1_MEANS
            .iter()
            .find(|p| (p.0 - r.confining_mpa).abs() < 1e-9);
        let (pq, pe, pn) = paper.map_or((String::new(), String::new(), String::new()), |p| {
            (
                format!("{:.2}", p.1),
                format!("{:.2}", p.2),
                format!("{:.3}", p.3),
            )
        });
        let f = |v: Option<f64>, d: usize| v.map_or(String::new(), |x| format!("{x:.d$}"));
        let (n, single, largest, mwmin, mwmax, mode, before, by, after) = match ae {
            Some(a) => {
                let mode = a
                    .magnitude_histogram
                    .iter()
                    .max_by_key(|b| b.count)
                    .map(|b| format!("{:.2}..{:.2}", b.lower, b.upper))
                    .unwrap_or_default();
                let t = a.timing.as_ref();
                (
                    a.n_events.to_string(),
                    f(Some(a.single_crack_fraction * 100.0), 1),
                    a.max_cracks_per_event.to_string(),
                    f(a.mw_min, 2),
                    f(a.mw_max, 2),
                    mode,
                    f(t.map(|t| t.before_half_peak * 100.0), 1),
                    f(t.map(|t| t.by_peak * 100.0), 1),
                    f(t.map(|t| t.after_peak * 100.0), 1),
                )
            }
            None => Default::default(),
        };
        csv.push_str(&format!(
            "{},{:.3},{:.3},{:.4},{},{},{pq},{pe},{pn},{n},{single},{largest},{mwmin},{mwmax},{mode},{before},{by},{after}\n",
            r.confining_mpa, r.peak_deviatoric_mpa, r.young_modulus_gpa, r.poisson_ratio, r.tensile_cracks, r.shear_cracks
        ));
        md.push_str(&format!(
            "| {} | {:.2} | {:.2} | {:.3} | {}/{} | {pq} | {pe} | {pn} | {n} | {single} | {largest} | {mwmin}..{mwmax} | {mode} | {before} | {by} | {after} |\n",
            r.confining_mpa, r.peak_deviatoric_mpa, r.young_modulus_gpa, r.poisson_ratio, r.tensile_cracks, r.shear_cracks
        ));
    }
    md.push_str("\nPaper (2D PFC DEM-AE): tensile cracks 2–2.5× shear; >85–90 % single-crack events; largest event 8 (0.5 MPa) to 15 (6 MPa) cracks; Mw mostly −6.0..−4.5, mode −5.25..−5.0; ~0 % before ½ peak, 20–35 % by the peak, 70–80 % after.\n");
    write_atomic(&out.join("table.csv"), csv.as_bytes())?;
    write_atomic(&out.join("table.md"), md.as_bytes())?;
    eprintln!("{md}");
    Ok(())
}
