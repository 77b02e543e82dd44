//! The MCAP writer as an observer of the test: a frame of the specimen, the membrane, the platens,
//! the new cracks and AE events and the test's state at every record of the loading stage, into
//! `run.mcap` and/or the live server of `--live` (the same messages to both).

use super::{live::LiveServer, McapOptions, McapSummary, OutputError, ParticleView, TestState};
use super::{CrackGlyph, EventGlyph, LocatedGlyph, LogLevel, McapError, McapLogger, SensorGlyph};
use crate::ae::AeEvent;
use crate::engine::membrane::Membrane;
use crate::engine::{CrackKind, Engine, Vec3};
use crate::procedure::triaxial::Record;
use crate::scene::{McapColor, McapSettings};
use crate::units::Stress;
use std::path::{Path, PathBuf};

/// Streams one test into `run.mcap` (written as `run.mcap.partial` until
/// [`McapObserver::finish`]) and/or to the live server.
pub struct McapObserver {
    logger: McapLogger,
    path: Option<PathBuf>,
    /// Wall time spent logging [s].
    pub wall_time_s: f64,
    error: Option<String>,
    pending: Vec<CrackGlyph>,
    /// Cracks seen so far: a crack's id is its row in cracks.csv, as everywhere.
    cracks_seen: u64,
    events_logged: usize,
    initial: Vec<Vec3>,
    radius: f64,
    target: Stress,
    started: bool,
    color: McapColor,
    last_event_count: (f64, usize),
}

/// What the finished file holds.
pub struct McapFile {
    pub path: PathBuf,
    pub bytes: u64,
    pub wall_time_s: f64,
    pub summary: McapSummary,
}

impl McapObserver {
    /// Open `path` (as `path.partial`; None: no file) with `live` (None: no server) as a second
    /// sink, and log the start of consolidation and the sensors. With `--live-wait`, the first
    /// test waits here for a client (`stop` ends the wait).
    #[allow(clippy::too_many_arguments)]
    pub fn create(
        path: Option<&Path>,
        live: Option<&LiveServer>,
        stop: Option<&std::sync::atomic::AtomicUsize>,
        settings: &McapSettings,
        initial: &[Vec3],
        specimen_radius: f64,
        target: Stress,
        sensors: &[SensorGlyph],
    ) -> Result<McapObserver, McapError> {
        let opts = McapOptions {
            particle_view: if settings.all_particles {
                ParticleView::All
            } else {
                McapOptions::default().particle_view
            },
            ..Default::default()
        };
        let partial = path.map(|p| p.with_extension("mcap.partial"));
        let mut logger =
            McapLogger::create_in(partial.as_deref(), opts, live.map(LiveServer::context))?;
        if let Some(l) = live {
            l.wait_for_subscriber(stop);
        }
        logger.log_message(
            0.0,
            LogLevel::Info,
            &format!("consolidation to σ3 = {} MPa", target.mpa()),
        )?;
        if !sensors.is_empty() {
            logger.log_sensors(0.0, sensors)?;
        }
        Ok(McapObserver {
            logger,
            path: path.map(Path::to_path_buf),
            wall_time_s: 0.0,
            error: None,
            pending: Vec::new(),
            cracks_seen: 0,
            events_logged: 0,
            initial: initial.to_vec(),
            radius: specimen_radius,
            target,
            started: false,
            color: settings.color,
            last_event_count: (0.0, 0),
        })
    }

    /// After every step of both stages (the crack ids count consolidation's cracks too): keep
    /// the step's cracks for the next record.
    pub fn on_step(&mut self, e: &Engine) {
        for c in e.cracks() {
            let id = self.cracks_seen;
            self.cracks_seen += 1;
            self.pending.push(CrackGlyph {
                id,
                position: [c.position.x, c.position.y, c.position.z],
                normal: [c.normal.x, c.normal.y, c.normal.z],
                radius: c.bond_radius,
                tensile: c.kind == CrackKind::Tensile,
            });
        }
    }

    /// At every record; `closed` holds the AE events closed so far (empty without AE). An
    /// error stops the logging (the run goes on) and is returned by [`McapObserver::finish`].
    pub fn on_record(
        &mut self,
        e: &Engine,
        membrane: Option<&Membrane>,
        r: &Record,
        closed: &[AeEvent],
    ) {
        if self.error.is_some() {
            return;
        }
        let t = std::time::Instant::now();
        if let Err(err) = self.record(e, membrane, r, closed) {
            self.error = Some(err.to_string());
        }
        self.wall_time_s += t.elapsed().as_secs_f64();
    }

    fn record(
        &mut self,
        e: &Engine,
        membrane: Option<&Membrane>,
        r: &Record,
        closed: &[AeEvent],
    ) -> Result<(), McapError> {
        let m = &mut self.logger;
        let t = e.time();
        if !self.started {
            self.started = true;
            m.log_message(t, LogLevel::Info, "axial loading starts")?;
        }
        if m.particles_due(t) {
            let p = &e.particles;
            let pos: Vec<[f64; 3]> = p.pos.iter().map(|x| [x.x, x.y, x.z]).collect();
            match self.color {
                McapColor::Bonded => {
                    let f = bonded_fraction(e);
                    m.log_particles(t, &pos, &p.radius, &f, "bonded_fraction")?;
                }
                McapColor::Displacement => {
                    let disp: Vec<f64> = p
                        .pos
                        .iter()
                        .zip(&self.initial)
                        .map(|(a, b)| (a - b).norm())
                        .collect();
                    m.log_particles(t, &pos, &p.radius, &disp, "displacement_m")?;
                }
            }
        }
        if let Some(mem) = membrane {
            if m.membrane_due(t) {
                let verts: Vec<[f64; 3]> = mem.vertices().iter().map(|x| [x.x, x.y, x.z]).collect();
                m.log_membrane(t, &verts, mem.triangles())?;
            }
        }
        let zb = e.walls()[0].plane_z().unwrap_or(0.0);
        let zt = e.walls()[1].plane_z().unwrap_or(0.0);
        m.log_platens(t, zb, zt, self.radius)?;
        if !self.pending.is_empty() {
            m.log_cracks(t, &self.pending)?;
            self.pending.clear();
        }
        let n_events = closed.len();
        if n_events > self.events_logged {
            let glyphs: Vec<EventGlyph> = closed[self.events_logged..]
                .iter()
                .map(|ev| EventGlyph {
                    id: ev.id,
                    position: ev.centre,
                    magnitude: ev.mw,
                })
                .collect();
            m.log_events(t, &glyphs)?;
            self.events_logged = n_events;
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
                confining_target: self.target.pa(),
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

    /// Log the located events (with a line to their DEM origin) at simulated time `t`.
    pub fn log_located(&mut self, t: f64, glyphs: &[LocatedGlyph]) -> Result<(), McapError> {
        self.logger.log_located(t, glyphs).map(|_| ())
    }

    /// Close the file and give it its final name (None for a live-only observer); an error met
    /// while logging is returned here, so a file that stopped early is never passed off as
    /// complete.
    pub fn finish(mut self, t: f64, stop_reason: &str) -> Result<Option<McapFile>, OutputError> {
        if let Some(message) = self.error.take() {
            return Err(OutputError::Mcap {
                path: self
                    .path
                    .as_ref()
                    .map_or("the live server".into(), |p| p.display().to_string()),
                message,
            });
        }
        self.logger
            .log_message(t, LogLevel::Info, &format!("test ends: {stop_reason}"))?;
        let summary = self.logger.finish()?;
        let Some(path) = self.path else {
            return Ok(None);
        };
        let partial = path.with_extension("mcap.partial");
        std::fs::rename(&partial, &path).map_err(OutputError::io(&path))?;
        Ok(Some(McapFile {
            bytes: std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0),
            path,
            wall_time_s: self.wall_time_s,
            summary,
        }))
    }
}

/// Fraction of each sphere's bonds still intact (0 for a sphere that never had one).
pub(crate) fn bonded_fraction(e: &Engine) -> Vec<f64> {
    let n = e.particles.len();
    let mut total = vec![0u32; n];
    let mut intact = vec![0u32; n];
    for b in e.bonds() {
        for q in [b.i as usize, b.j as usize] {
            total[q] += 1;
            intact[q] += (!b.broken) as u32;
        }
    }
    total
        .iter()
        .zip(&intact)
        .map(|(&t, &i)| if t > 0 { i as f64 / t as f64 } else { 0.0 })
        .collect()
}
