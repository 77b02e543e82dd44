//! The triaxial test: isotropic consolidation to σ3 with servo-controlled platens, then axial
//! loading at a constant platen velocity with the confinement holding σ3, until the deviatoric
//! stress has fallen after its peak to a set fraction of it (or a strain limit). Measures what a
//! rock lab measures.

use crate::engine::membrane::Membrane;
use crate::engine::{
    Bond, BoundaryId, Crack, CrackKind, Engine, EngineError, Particles, Vec3, Wall,
};
use crate::scene::{Scene, ServoSettings};
use crate::units::Stress;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Watches a test: AE model, loggers. Called after every engine step and at every record.
pub trait Observer: Send {
    /// After every step (consolidation: strain 0); the step's new cracks are in `e.cracks()`.
    fn on_step(&mut self, _e: &Engine, _axial_strain: f64) {}
    /// At every record of the loading stage.
    fn on_record(&mut self, _e: &Engine, _membrane: Option<&Membrane>, _r: &Record) {}
    /// Asked after every step: true stops the test there (a graceful stop: the test ends as
    /// interrupted, with what it has).
    fn stop_requested(&self) -> bool {
        false
    }
    /// Asked at the end of every step, once the test's own state is complete (the servo set, the
    /// record taken): true makes the test hand its state to [`Observer::checkpoint`] now.
    fn checkpoint_due(&mut self) -> bool {
        false
    }
    /// A checkpoint: the engine and the test's state at the end of a step (when
    /// [`Observer::checkpoint_due`] asked, and at a graceful stop). From them
    /// [`resume_test`] goes on as this test would.
    fn checkpoint(&mut self, _e: &Engine, _state: &TestState) {}
}

/// An observer that does nothing.
pub struct NoObserver;
impl Observer for NoObserver {}

/// One row of `stress_strain.csv`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Record {
    pub step: u64,
    pub time_s: f64,
    /// 0 = consolidation, 1 = axial loading.
    pub stage: u8,
    pub axial_strain: f64,
    pub axial_stress_mpa: f64,
    pub deviatoric_stress_mpa: f64,
    pub confining_stress_mpa: f64,
    pub lateral_strain: f64,
    pub volumetric_strain: f64,
    /// Lateral strain of the surface spheres' envelope (no membrane penetration in it).
    pub lateral_strain_envelope: f64,
    pub tensile_cracks: usize,
    pub shear_cracks: usize,
    /// |σ_top − σ_bottom| / mean: the quasi-static check.
    pub platen_imbalance: f64,
}

/// One row of `cracks.csv`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct CrackRow {
    pub crack: Crack,
    pub axial_strain: f64,
}

/// The figures of one test (read back from `summary.json` by a resumed run).
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct TestSummary {
    pub confining_mpa: f64,
    pub particles: usize,
    pub bonds: usize,
    pub timestep_s: f64,
    pub steps: u64,
    pub steps_consolidation: u64,
    pub wall_time_s: f64,
    pub peak_deviatoric_mpa: f64,
    pub axial_strain_at_peak: f64,
    /// Tangent Young's modulus at 50 % of the peak: slope of q against axial strain by least
    /// squares over the pre-peak records with q between 40 % and 60 % of the peak (the lab's E_slope).
    pub young_modulus_gpa: f64,
    /// −(slope of lateral strain against axial strain) over the same records, with the lateral
    /// strain of the surface spheres' envelope (the membrane's own radius also follows the rubber
    /// sinking into the surface voids).
    pub poisson_ratio: f64,
    pub tensile_cracks: usize,
    pub shear_cracks: usize,
    /// Largest |σ3 achieved / σ3 − 1| from the end of consolidation to the end of the test, in %
    /// (null without confinement).
    pub confining_max_deviation_pct: Option<f64>,
    /// Mean of |σ_top − σ_bottom| / mean over the loading records up to the peak (quasi-static
    /// when small), and its value at the peak.
    pub platen_imbalance_mean: f64,
    pub platen_imbalance_at_peak: f64,
    /// With a fast start (`[test] fast_start_mm_s`): the axial strain at which the platens
    /// slowed to the scene's velocity (null: no fast start, or it never ended).
    #[serde(default)]
    pub fast_start_ended_at_strain: Option<f64>,
    pub stop_reason: String,
    /// The test was stopped on request (a signal) before its end: the stage it was in
    /// (`consolidation` or `loading`) and the step; its figures are those of the records so far.
    pub interrupted: bool,
    pub interrupted_stage: Option<String>,
    pub consolidation_converged: bool,
    /// At the end of consolidation: the mean platen stress and the membrane's transmitted stress
    /// (with `[cell] lateral = "rigid_wall"`: the stress on the lateral wall) [MPa] (smoothed as
    /// the servo sees them; null unconfined).
    #[serde(default)]
    pub consolidated_platen_mpa: Option<f64>,
    #[serde(default)]
    pub consolidated_membrane_mpa: Option<f64>,
    /// Volume inside the confinement (or of the specimen's envelope) and platen separation at
    /// the end of consolidation [m³], [m].
    pub consolidated_volume_m3: f64,
    pub consolidated_height_m: f64,
    /// Mean outer radius of the surface spheres at the end of consolidation [m]: the specimen's
    /// own envelope, free of membrane penetration.
    pub consolidated_surface_radius_m: f64,
    /// Spheres found outside the membrane (checked every 200 steps of consolidation and at every
    /// record), and the step: 0 and null in a test whose membrane held. A breach ends the test.
    #[serde(default)]
    pub spheres_outside: usize,
    #[serde(default)]
    pub breached_at_step: Option<u64>,
    /// The energy at the end of the test and the guard's largest excursion: the full books with
    /// `[engine] energy_books = true`, else the work put in and the state energy of the last check
    /// (null when no guard watched: no energy was summed).
    #[serde(default)]
    pub energy: Option<EnergySummary>,
    /// Where this process spent the test's wall time [s] (a resumed test: since it resumed).
    #[serde(default)]
    pub time_spent: Option<TimeSpent>,
}

/// Where a test's wall time went [s]: the engine's passes (the membrane's step among them, as
/// `boundaries`, and broken down in `membrane`), and the rest (`outside_engine_s`: the procedure's
/// servo and records, the AE and sensor observers, writing).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct TimeSpent {
    pub engine: crate::engine::PhaseTimes,
    pub membrane: Option<crate::engine::membrane::MembraneTimes>,
    pub outside_engine_s: f64,
}

/// The energy at the end of a test [J] ([`crate::engine::Energy`]): the work the platens and
/// the membrane did on the specimen and where it is. With the full books (`books: true`): where
/// it all went and the balance's largest drift over the test in % of the energy that had passed
/// through the specimen. Without them (the default): the kinetic and strain energy of the
/// one-sided guard's last check (every [`crate::engine::STATE_CHECK_EVERY`] steps), the
/// dissipated terms null, and the largest excess of kinetic + strain over the work put in.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct EnergySummary {
    #[serde(default = "yes")]
    pub books: bool,
    pub work_external_j: f64,
    pub kinetic_j: f64,
    pub strain_contacts_j: f64,
    pub strain_bonds_j: f64,
    pub dissipated_damping_j: Option<f64>,
    pub dissipated_friction_j: Option<f64>,
    pub released_breakage_j: Option<f64>,
    pub balance_drift_max_pct: Option<f64>,
    #[serde(default)]
    pub excess_max_pct: Option<f64>,
}

fn yes() -> bool {
    true
}

impl EnergySummary {
    fn of(e: &Engine) -> Option<EnergySummary> {
        let b = e.energy();
        let books = e.config().track_energy;
        if !books && e.config().energy_guard.is_none() {
            return None;
        }
        let full = |x: f64| books.then_some(x);
        let watch = e.energy_guard().drift_max * 100.0;
        Some(EnergySummary {
            books,
            work_external_j: b.work_external,
            kinetic_j: b.kinetic,
            strain_contacts_j: b.strain_contacts,
            strain_bonds_j: b.strain_bonds,
            dissipated_damping_j: full(b.dissipated_damping),
            dissipated_friction_j: full(b.dissipated_friction),
            released_breakage_j: full(b.released_breakage),
            balance_drift_max_pct: full(watch),
            excess_max_pct: (!books).then_some(watch),
        })
    }
}

pub struct TestOutput {
    pub records: Vec<Record>,
    pub cracks: Vec<CrackRow>,
    pub summary: TestSummary,
}

impl TestOutput {
    /// Index of the record of largest deviatoric stress (the last of equal ones; 0 if none).
    pub fn peak_record(&self) -> usize {
        self.records
            .iter()
            .enumerate()
            .max_by(|x, y| {
                x.1.deviatoric_stress_mpa
                    .total_cmp(&y.1.deviatoric_stress_mpa)
            })
            .map_or(0, |(i, _)| i)
    }
}

/// The two platens of the scene's cell: rigid planes at the specimen's ends, facing inwards,
/// with the scene's platen friction (index 0 the bottom, 1 the top).
pub fn platens(scene: &Scene) -> Vec<Wall> {
    vec![
        Wall::plane(Vec3::zeros(), Vec3::z(), scene.platen_friction),
        Wall::plane(
            Vec3::new(0.0, 0.0, scene.height),
            -Vec3::z(),
            scene.platen_friction,
        ),
    ]
}

/// Append the cracks of the last step to the catalogue and count them by kind.
fn take_cracks(
    e: &Engine,
    strain: f64,
    cracks: &mut Vec<CrackRow>,
    nt: &mut usize,
    ns: &mut usize,
) {
    for c in e.cracks() {
        match c.kind {
            CrackKind::Tensile => *nt += 1,
            CrackKind::Shear => *ns += 1,
        }
        cracks.push(CrackRow {
            crack: *c,
            axial_strain: strain,
        });
    }
}

/// A callback for progress: (stage, axial strain, q [Pa], tensile, shear, fraction done).
pub type Progress<'a> = &'a (dyn Fn(&str, f64, f64, usize, usize, f64) + Sync);

/// Steps between two progress reports of consolidation, and between two servo diagnostics.
const PROGRESS_EVERY: u64 = 200;
const DEBUG_EVERY: u64 = 2000;
/// Records between two progress reports of loading.
const PROGRESS_RECORDS: usize = 20;
/// The post-peak stop rule applies once q has passed this fraction of σ3 (and the servo's
/// `peak_min`).
const PEAK_MIN_OF_CONFINING: f64 = 0.1;
/// Loading steps allowed beyond those the strain limit needs (× the servo's margin).
const LOADING_EXTRA_STEPS: u64 = 1000;

/// What holds σ3 on the side of a test: given to [`run_test`].
pub enum Confinement {
    /// Unconfined compression (σ3 = 0).
    None,
    /// The flexible membrane, at σ3.
    Membrane(Box<Membrane>),
    /// A rigid, frictionless cylinder of the specimen's radius, servo-controlled to σ3.
    RigidWall,
}

/// The confinement in the engine: the membrane (a boundary) or the rigid wall (the engine's
/// third wall), if any.
#[derive(Debug, Clone, Copy)]
enum Side {
    None,
    Membrane(BoundaryId),
    Wall(usize),
}

/// The index of the rigid lateral wall among the engine's walls (after the two platens).
const LATERAL_WALL: usize = 2;

/// The cell around the engine: platen area, the platens' contact stiffness for the servo, the
/// lateral-surface spheres and the confinement.
struct Cell {
    area: f64,
    kn_wall: f64,
    /// Spheres on the lateral surface (their envelope is the radius free of membrane penetration).
    surface: Vec<usize>,
    side: Side,
}

impl Cell {
    fn new(scene: &Scene, particles: &Particles, side: Side) -> Cell {
        let rmax = scene.rmin * scene.ratio;
        let surface = (0..particles.len())
            .filter(|&i| {
                let x = &particles.pos[i];
                (x.x * x.x + x.y * x.y).sqrt() + particles.radius[i] > scene.radius - 1.5 * rmax
            })
            .collect();
        Cell {
            area: PI * scene.radius * scene.radius,
            kn_wall: scene.contact.kn_wall(0.5 * (scene.rmin + rmax)),
            surface,
            side,
        }
    }
    fn membrane<'e>(&self, e: &'e Engine) -> Option<&'e Membrane> {
        match self.side {
            Side::Membrane(id) => e.boundary::<Membrane>(id),
            _ => None,
        }
    }
    fn has_confinement(&self) -> bool {
        !matches!(self.side, Side::None)
    }
    /// The rigid lateral wall's radius [m], its height between the platens [m] and the stress
    /// on it [Pa]: its outward radial force over its area there, 2πR·h.
    fn wall_state(e: &Engine, w: usize) -> (f64, f64, f64) {
        let wall = &e.walls()[w];
        let r = match wall.shape {
            crate::engine::WallShape::Cylinder { radius, .. } => radius,
            crate::engine::WallShape::Plane { .. } => f64::NAN,
        };
        let h = Cell::z_of(e, 1) - Cell::z_of(e, 0);
        (r, h, wall.radial_force / (2.0 * PI * r * h))
    }
    /// The confinement's stress on the specimen now [Pa] (the membrane's transmitted stress, the
    /// lateral wall's) and the volume it encloses [m³]; None unconfined.
    fn stress_and_volume(&self, e: &Engine) -> Option<(f64, f64)> {
        match self.side {
            Side::None => None,
            Side::Membrane(id) => e
                .boundary::<Membrane>(id)
                .map(|m| (m.transmitted_stress(), m.enclosed_volume())),
            Side::Wall(w) => {
                let (r, h, s) = Cell::wall_state(e, w);
                Some((s, PI * r * r * h))
            }
        }
    }
    /// [`Cell::stress_and_volume`] and the confinement's mean radius [m] between them (the
    /// membrane's nodes' mean distance from the axis, the wall's radius).
    fn lateral(&self, e: &Engine) -> Option<(f64, f64, f64)> {
        let (s, v) = self.stress_and_volume(e)?;
        let r = match self.side {
            Side::Wall(w) => Cell::wall_state(e, w).0,
            _ => self.membrane(e)?.mean_radius(),
        };
        Some((s, r, v))
    }
    /// Spheres outside the confinement: centres beyond the membrane's surface, or beyond the
    /// rigid wall.
    fn outside(&self, e: &Engine) -> usize {
        match self.side {
            Side::None => 0,
            Side::Membrane(_) => self
                .membrane(e)
                .map_or(0, |m| m.spheres_outside(&e.particles)),
            Side::Wall(w) => {
                let r = Cell::wall_state(e, w).0;
                e.particles
                    .pos
                    .iter()
                    .filter(|x| x.x * x.x + x.y * x.y > r * r)
                    .count()
            }
        }
    }
    /// The lateral wall's servo (if the test has one): its radius moves so that the stress on
    /// it approaches `target`, with the platens' gain rule (PFC's): v = G·(σ − σ_target),
    /// G = gain·A/(n_c·k_n·dt), A = 2πR·h, clamped to the servo's largest velocity.
    fn servo_wall(&self, e: &mut Engine, target: f64, servo: &ServoSettings) {
        let Side::Wall(w) = self.side else {
            return;
        };
        let (r, h, s) = Cell::wall_state(e, w);
        let nc = e.walls()[w].contacts.max(servo.min_wall_contacts) as f64;
        let gain = servo.gain * 2.0 * PI * r * h / (nc * self.kn_wall * e.dt());
        e.walls_mut()[w].radial_velocity =
            (gain * (s - target)).clamp(-servo.max_velocity, servo.max_velocity);
    }
    fn z_of(e: &Engine, k: usize) -> f64 {
        e.walls()[k].plane_z().unwrap_or(0.0)
    }
    /// Compressive stress on the bottom and the top platen [Pa].
    fn platen_stress(&self, e: &Engine) -> (f64, f64) {
        (
            -e.walls()[0].force.z / self.area,
            e.walls()[1].force.z / self.area,
        )
    }
    /// Mean outer radius of the surface spheres [m].
    fn surface_radius(&self, e: &Engine) -> f64 {
        let p = &e.particles;
        let s: f64 = self
            .surface
            .iter()
            .map(|&i| (p.pos[i].x.powi(2) + p.pos[i].y.powi(2)).sqrt() + p.radius[i])
            .sum();
        s / self.surface.len().max(1) as f64
    }
}

/// The crack catalogue of a test and its counts by kind.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Cracks {
    rows: Vec<CrackRow>,
    tensile: usize,
    shear: usize,
}

impl Cracks {
    /// Append the cracks of the last step.
    fn take(&mut self, e: &Engine, strain: f64) {
        take_cracks(
            e,
            strain,
            &mut self.rows,
            &mut self.tensile,
            &mut self.shear,
        );
    }
}

/// Where a test is between two steps, besides the engine: what a checkpoint saves of it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TestState {
    stage: Stage,
    cracks: Cracks,
    steps_consolidation: u64,
    converged: bool,
    /// The smoothed mean platen stress and the membrane's transmitted stress at the end of
    /// consolidation [Pa] (None: no membrane).
    #[serde(default)]
    consolidated_stress: Option<(f64, f64)>,
    /// Wall time of the test before this session (a resumed test) [s].
    wall_time_before_s: f64,
}

impl TestState {
    /// The loading records so far.
    pub fn records(&self) -> &[Record] {
        match &self.stage {
            Stage::Loading(l) => &l.records,
            Stage::Consolidation(_) => &[],
        }
    }
    /// The cracks so far.
    pub fn crack_rows(&self) -> &[CrackRow] {
        &self.cracks.rows
    }
    /// The stage the state is in: `consolidation` or `loading`.
    pub fn stage_name(&self) -> &'static str {
        match self.stage {
            Stage::Consolidation(_) => "consolidation",
            Stage::Loading(_) => "loading",
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
enum Stage {
    Consolidation(Consolidation),
    Loading(Loading),
}

/// The consolidation servo's state ([`consolidate`]).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Consolidation {
    /// Steps taken.
    k: u64,
    /// Steps in a row within the tolerances.
    ok_for: u64,
    /// Smoothed bottom, top and membrane stresses [Pa].
    sm_b: f64,
    sm_t: f64,
    sm_c: f64,
    /// The membrane's transmitted stress one step back [Pa].
    sm_c_lag: f64,
    /// Enclosed volume at the last window's start [m³], and whether it had settled.
    vol_ref: f64,
    vol_steady: bool,
    /// The step at which spheres were found outside the membrane, and how many.
    breach: Option<(u64, usize)>,
    /// The enclosed volume at the start [m³], and the step at which it had grown past
    /// [`FLEW_APART`] times that or was no longer positive (the specimen flew apart, or the
    /// mesh turned inside out: consolidation stops there).
    vol0: f64,
    flew_apart: Option<u64>,
}

/// Consolidation stops when the enclosed volume has grown past this many times its start (or is
/// no longer positive: the mesh turned inside out): a specimen does not swell so under a
/// confining pressure unless it has flown apart.
pub const FLEW_APART: f64 = 1.5;

/// What the loading stage measures as it goes ([`load`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Loading {
    /// Steps taken, and allowed.
    k: u64,
    max_steps: u64,
    records: Vec<Record>,
    /// (q [Pa], axial strain, record index) at the peak.
    peak: (f64, f64, usize),
    stop_reason: String,
    confining_dev: Option<f64>,
    /// Platen separation, volume, surface radius and confinement radius at the start of loading.
    h0: f64,
    v0: f64,
    r_surface0: f64,
    r0: f64,
    /// Stopped on request.
    interrupted: bool,
    /// The step at which spheres were found outside the membrane, and how many.
    breach: Option<(u64, usize)>,
    /// During a fast start ([`crate::scene::FastStart`]): the crack count at which the platens
    /// slow to the scene's velocity; None once they have (or without one).
    #[serde(default)]
    fast_until: Option<usize>,
    /// The axial strain at which the fast start ended.
    #[serde(default)]
    fast_ended_at: Option<f64>,
}

impl Loading {
    /// The start of loading from the consolidated state: the platens set moving, the reference
    /// geometry taken, the step allowance from the strain limit.
    /// `cracks`: the cracks of consolidation (a fast start counts those of loading).
    fn start(e: &mut Engine, cell: &Cell, scene: &Scene, cracks: usize) -> Loading {
        let v = scene.platen_velocity;
        let fast_until = scene
            .fast_start
            .map(|f| cracks + (f.until_broken * e.bonds().len() as f64).ceil() as usize);
        set_platen_speed(e, scene.fast_start.map_or(v, |f| f.velocity));
        let (h0, r_surface0, r0, v0) = Loading::geometry(e, cell);
        let max_steps = ((scene.strain_limit * h0 / (2.0 * v)) / e.dt()
            * scene.servo.loading_step_margin) as u64
            + LOADING_EXTRA_STEPS;
        Loading {
            k: 0,
            max_steps,
            records: Vec::new(),
            peak: (0.0, 0.0, 0),
            stop_reason: String::from("step limit"),
            confining_dev: cell.has_confinement().then_some(0.0),
            h0,
            v0,
            r_surface0,
            r0,
            interrupted: false,
            breach: None,
            fast_until,
            fast_ended_at: None,
        }
    }

    /// The reference geometry of loading, now: platen separation, the surface spheres' mean outer
    /// radius, the confinement's mean radius and the volume it encloses (the specimen's envelope
    /// without a membrane).
    fn geometry(e: &Engine, cell: &Cell) -> (f64, f64, f64, f64) {
        let h0 = Cell::z_of(e, 1) - Cell::z_of(e, 0);
        let r_surface0 = cell.surface_radius(e);
        let (r0, v0) = match cell.lateral(e) {
            Some((_, r, v)) => (r, v),
            None => (r_surface0, PI * r_surface0 * r_surface0 * h0),
        };
        (h0, r_surface0, r0, v0)
    }

    /// No loading: the test ended during consolidation, interrupted or breached (the geometry
    /// is the state reached).
    fn not_loaded(e: &Engine, cell: &Cell, why: NotLoaded) -> Loading {
        let (h0, r_surface0, r0, v0) = Loading::geometry(e, cell);
        let breach = match why {
            NotLoaded::Breach(k, n) => Some((k, n)),
            _ => None,
        };
        Loading {
            k: 0,
            max_steps: 0,
            records: Vec::new(),
            peak: (0.0, 0.0, 0),
            stop_reason: match why {
                NotLoaded::Breach(k, n) => breached(cell, k, n),
                NotLoaded::FlewApart(k) => format!(
                    "the specimen flew apart during consolidation (enclosed volume beyond {FLEW_APART}× its start or not positive at step {k})"
                ),
                NotLoaded::Interrupted => "interrupted during consolidation".into(),
            },
            confining_dev: None,
            h0,
            v0,
            r_surface0,
            r0,
            interrupted: matches!(why, NotLoaded::Interrupted),
            breach,
            fast_until: None,
            fast_ended_at: None,
        }
    }
}

/// Why a test ended before loading.
#[derive(Debug, Clone, Copy)]
enum NotLoaded {
    Interrupted,
    /// (step, spheres outside the membrane).
    Breach(u64, usize),
    /// At this consolidation step.
    FlewApart(u64),
}

/// Both platens moving towards each other at `v` [m/s] each (loading).
fn set_platen_speed(e: &mut Engine, v: f64) {
    e.walls_mut()[0].velocity = Vec3::new(0.0, 0.0, v);
    e.walls_mut()[1].velocity = Vec3::new(0.0, 0.0, -v);
}

/// The stop reason of a breach.
fn breached(cell: &Cell, step: u64, n: usize) -> String {
    match cell.side {
        Side::Wall(_) => format!("{n} spheres outside the rigid lateral wall at step {step}"),
        _ => format!("membrane breached: {n} spheres outside the cell at step {step}"),
    }
}

/// Spheres outside the confinement now, if any: (step, count).
fn breach(e: &Engine, cell: &Cell) -> Option<(u64, usize)> {
    let n = cell.outside(e);
    (n > 0).then(|| (e.steps(), n))
}

/// The end of a step whose state is complete: a graceful stop (with a checkpoint: false, stop)
/// or a checkpoint if one is due (true, go on).
fn step_end(observer: &mut dyn Observer, e: &Engine, state: impl FnOnce() -> TestState) -> bool {
    if observer.stop_requested() {
        observer.checkpoint(e, &state());
        return false;
    }
    if observer.checkpoint_due() {
        observer.checkpoint(e, &state());
    }
    true
}

/// Run one triaxial (σ3 > 0, with a membrane, stepped by the engine as a boundary whose bottom
/// and top walls are the platens 0 and 1, or a rigid lateral wall, the engine's wall 2) or
/// unconfined (σ3 = 0, no confinement) test.
#[allow(clippy::too_many_arguments)]
pub fn run_test(
    scene: &Scene,
    particles: &Particles,
    bonds: &[Bond],
    confining: Stress,
    confinement: Confinement,
    threads: Option<usize>,
    progress: Progress,
    observer: &mut dyn Observer,
    track_energy: bool,
) -> Result<TestOutput, EngineError> {
    let t0 = std::time::Instant::now();
    let cfg = scene.engine_config(threads, track_energy);
    let mut walls = platens(scene);
    if matches!(confinement, Confinement::RigidWall) {
        walls.push(Wall::cylinder(0.0, 0.0, scene.radius, 0.0));
    }
    let mut e = Engine::new(particles.clone(), bonds.to_vec(), walls, cfg)?;
    // the membrane, at σ3 before the engine steps it a first time (in add_boundary)
    let side = match confinement {
        Confinement::Membrane(mut m) => {
            // the first step's pressure: the ramp's first value ([`ramp_pressure`])
            let dt = e.dt();
            m.set_pressure(ramp_pressure(&scene.servo, confining.pa(), dt, 1));
            Side::Membrane(e.add_boundary(m)?)
        }
        Confinement::RigidWall => Side::Wall(LATERAL_WALL),
        Confinement::None => Side::None,
    };
    let cell = Cell::new(scene, particles, side);
    let stage = match cell.stress_and_volume(&e) {
        Some((s, v)) => Stage::Consolidation(Consolidation {
            sm_c_lag: s,
            vol_ref: v,
            vol0: v,
            ..Consolidation::default()
        }),
        None => Stage::Loading(Loading::start(&mut e, &cell, scene, 0)),
    };
    let state = TestState {
        stage,
        cracks: Cracks::default(),
        steps_consolidation: 0,
        consolidated_stress: None,
        converged: !cell.has_confinement(),
        wall_time_before_s: 0.0,
    };
    drive(
        scene, &mut e, &cell, confining, state, observer, progress, t0,
    )
}

/// Go on with a test from a checkpoint: the engine rebuilt from its snapshot (with the membrane,
/// if the test has one, as its only boundary) and the test's state. `particles` are the
/// specimen's as built (the cell's surface spheres are chosen from them). The test then runs as
/// the one the checkpoint was taken from would have: the same steps, records and cracks, bit for
/// bit.
#[allow(clippy::too_many_arguments)]
pub fn resume_test(
    scene: &Scene,
    particles: &Particles,
    snapshot: crate::engine::EngineSnapshot,
    membrane: Option<Membrane>,
    state: TestState,
    confining: Stress,
    threads: Option<usize>,
    progress: Progress,
    observer: &mut dyn Observer,
    track_energy: bool,
) -> Result<TestOutput, EngineError> {
    let t0 = std::time::Instant::now();
    let cfg = scene.engine_config(threads, track_energy);
    let has_membrane = membrane.is_some();
    let boundaries: Vec<Box<dyn crate::engine::Boundary>> = membrane
        .into_iter()
        .map(|m| Box::new(m) as Box<dyn crate::engine::Boundary>)
        .collect();
    let mut e = Engine::from_snapshot(snapshot, cfg, boundaries)?;
    if e.particles.len() != particles.len() {
        return Err(EngineError::InvalidSetting {
            field: "checkpoint",
            value: format!("{} particles", e.particles.len()),
            why: "not the specimen's particle count: a checkpoint of another specimen",
        });
    }
    // the rigid lateral wall is in the snapshot's walls, after the platens
    let side = if has_membrane {
        Side::Membrane(BoundaryId(0))
    } else if e.walls().len() > LATERAL_WALL {
        Side::Wall(LATERAL_WALL)
    } else {
        Side::None
    };
    let cell = Cell::new(scene, particles, side);
    drive(
        scene, &mut e, &cell, confining, state, observer, progress, t0,
    )
}

/// Run a test from `state` on: what is left of consolidation, then loading.
#[allow(clippy::too_many_arguments)]
fn drive(
    scene: &Scene,
    e: &mut Engine,
    cell: &Cell,
    confining: Stress,
    mut st: TestState,
    observer: &mut dyn Observer,
    progress: Progress,
    t0: std::time::Instant,
) -> Result<TestOutput, EngineError> {
    let mut stopped_in_consolidation = false;
    let stage = std::mem::replace(
        &mut st.stage,
        Stage::Consolidation(Consolidation::default()),
    );
    // what is left of consolidation, then loading (none if the test stopped before it)
    let loading = match stage {
        Stage::Consolidation(c) => {
            let (c, stopped) = consolidate(
                e,
                cell,
                confining.pa(),
                &scene.servo,
                c,
                &mut st,
                observer,
                progress,
                t0,
            )?;
            st.steps_consolidation = c.k;
            st.consolidated_stress = Some((0.5 * (c.sm_b + c.sm_t), c.sm_c));
            // converged: the servo's criteria held for hold_steps in a row (not "fewer steps than
            // allowed": the allowance counts the ramp's steps at the timestep of the moment)
            st.converged = c.ok_for >= scene.servo.hold_steps
                && !stopped
                && c.breach.is_none()
                && c.flew_apart.is_none();
            stopped_in_consolidation = stopped;
            match (stopped, c.breach, c.flew_apart) {
                (_, Some((k, n)), _) => Err(NotLoaded::Breach(k, n)),
                (_, _, Some(k)) => Err(NotLoaded::FlewApart(k)),
                (true, _, _) => Err(NotLoaded::Interrupted),
                (false, None, None) => Ok(Loading::start(
                    e,
                    cell,
                    scene,
                    st.cracks.tensile + st.cracks.shear,
                )),
            }
        }
        Stage::Loading(l) => Ok(l),
    };
    let load = match loading {
        Ok(l) => load(
            e,
            cell,
            confining.pa(),
            l,
            &mut st,
            observer,
            progress,
            t0,
            scene,
        )?,
        Err(why) => Loading::not_loaded(e, cell, why),
    };
    let interrupted_stage = if load.interrupted {
        let stage = if stopped_in_consolidation {
            "consolidation"
        } else {
            "loading"
        };
        Some(stage.to_string())
    } else {
        None
    };
    let records = load.records;
    let peak = load.peak;
    let (young, poisson, imb_mean) = figures(&records, peak, scene.modulus_window);
    let cracks = st.cracks;
    let summary = TestSummary {
        confining_mpa: confining.mpa(),
        particles: e.particles.len(),
        bonds: e.bonds().len(),
        timestep_s: e.dt(),
        steps: e.steps(),
        steps_consolidation: st.steps_consolidation,
        wall_time_s: st.wall_time_before_s + t0.elapsed().as_secs_f64(),
        peak_deviatoric_mpa: peak.0 * 1e-6,
        axial_strain_at_peak: peak.1,
        young_modulus_gpa: young,
        poisson_ratio: poisson,
        tensile_cracks: cracks.tensile,
        shear_cracks: cracks.shear,
        confining_max_deviation_pct: load.confining_dev,
        platen_imbalance_mean: imb_mean,
        platen_imbalance_at_peak: records.get(peak.2).map_or(0.0, |r| r.platen_imbalance),
        fast_start_ended_at_strain: load.fast_ended_at,
        stop_reason: load.stop_reason,
        interrupted: interrupted_stage.is_some(),
        interrupted_stage,
        consolidation_converged: st.converged,
        consolidated_platen_mpa: st.consolidated_stress.map(|c| c.0 * 1e-6),
        consolidated_membrane_mpa: st.consolidated_stress.map(|c| c.1 * 1e-6),
        consolidated_volume_m3: load.v0,
        consolidated_height_m: load.h0,
        consolidated_surface_radius_m: load.r_surface0,
        spheres_outside: load.breach.map_or(0, |b| b.1),
        breached_at_step: load.breach.map(|b| b.0),
        energy: EnergySummary::of(e),
        time_spent: Some(TimeSpent {
            engine: e.phase_times(),
            membrane: cell.membrane(e).map(Membrane::times),
            outside_engine_s: t0.elapsed().as_secs_f64() - e.phase_times().total(),
        }),
    };
    Ok(TestOutput {
        records,
        cracks: cracks.rows,
        summary,
    })
}

/// Stage 1: isotropic consolidation to σ3. The membrane applies σ3 laterally; each platen is
/// servo-controlled towards σ3 until the smoothed mean platen stress and the membrane's
/// transmitted stress are within tolerance and the enclosed volume has settled, for
/// `hold_steps` steps in a row. Returns the servo's state at the end (its `k` the steps taken)
/// and whether the test was interrupted ([`Observer::stop_requested`]).
#[allow(clippy::too_many_arguments)]
fn consolidate(
    e: &mut Engine,
    cell: &Cell,
    confining: f64,
    servo: &ServoSettings,
    mut c: Consolidation,
    st: &mut TestState,
    observer: &mut dyn Observer,
    progress: Progress,
    t0: std::time::Instant,
) -> Result<(Consolidation, bool), EngineError> {
    let max_steps = consolidation_steps_allowed(servo, confining, e.dt());
    let window = servo.volume_window_steps;
    let a = servo.smoothing;
    let mut interrupted = false;
    let cracks = &mut st.cracks;
    let before = st.wall_time_before_s;
    e.run_with(max_steps.saturating_sub(c.k), |e| {
        c.k += 1;
        let k = c.k;
        cracks.take(e, 0.0);
        observer.on_step(e, 0.0);
        // the pressure ramp: this step's target, and the membrane's pressure for the next step
        let dt = e.dt();
        let target = ramp_pressure(servo, confining, dt, k);
        if let Side::Membrane(id) = cell.side {
            if let Some(m) = e.boundary_mut::<Membrane>(id) {
                m.set_pressure(ramp_pressure(servo, confining, dt, k + 1));
            }
        }
        let (sb, st) = cell.platen_stress(e);
        c.sm_b += (sb - c.sm_b) * a;
        c.sm_t += (st - c.sm_t) * a;
        // the engine steps the membrane at the end of each step, for the next one: after step
        // k it transmits the stress of step k + 1; the platen stresses are those of step k, so
        // the membrane's stress of step k is the one it had before. The rigid wall's stress is
        // that of step k, as the platens'.
        // (the stress and volume only: the mean radius is loading's, not wanted every step here)
        let (s_lat, v_now) = cell.stress_and_volume(e).expect("a confinement");
        if let Side::Wall(_) = cell.side {
            c.sm_c_lag = s_lat;
        }
        c.sm_c += (c.sm_c_lag - c.sm_c) * a;
        c.sm_c_lag = s_lat;
        cell.servo_wall(e, target, servo);
        // servo: move each platen so that its stress approaches σ3 (the ramp's value)
        for (w, s, sign) in [(0usize, sb, 1.0), (1usize, st, -1.0)] {
            let nc = e.walls()[w].contacts.max(servo.min_wall_contacts) as f64;
            let gain = servo.gain * cell.area / (nc * cell.kn_wall * dt);
            let v = (gain * (target - s)).clamp(-servo.max_velocity, servo.max_velocity);
            e.walls_mut()[w].velocity = Vec3::new(0.0, 0.0, sign * v);
        }
        // the membrane keeps wrapping round the surface spheres after the stresses are right:
        // steady also means the enclosed volume changes by less than the tolerance per window
        if k.is_multiple_of(window) {
            let dv = (v_now - c.vol_ref) / c.vol_ref;
            c.vol_steady = dv.abs() < servo.volume_tolerance;
            if k.is_multiple_of(DEBUG_EVERY) {
                log::debug!(
                    "consolidation step {k}: bottom {:.4e} top {:.4e} membrane {:.4e} Pa, dV/V {dv:.2e}",
                    c.sm_b, c.sm_t, c.sm_c
                );
            }
            c.vol_ref = v_now;
        }
        // steady: mean platen stress within its tolerance of σ3, the membrane's transmitted
        // stress within its own (it carries a little of the pressure as hoop tension where it
        // wraps round the surface spheres), the volume settled
        if k > window
            && c.vol_steady
            && (0.5 * (c.sm_b + c.sm_t) / confining - 1.0).abs() < servo.stress_tolerance
            && (c.sm_c / confining - 1.0).abs() < servo.membrane_tolerance
        {
            c.ok_for += 1;
        } else {
            c.ok_for = 0;
        }
        if k.is_multiple_of(PROGRESS_EVERY) {
            c.breach = breach(e, cell);
            if c.breach.is_some() {
                return false;
            }
            if !(v_now > 0.0 && v_now < FLEW_APART * c.vol0) {
                log::warn!(
                    "consolidation step {k}: the enclosed volume is {:.2}× its start: the specimen flew apart or the membrane turned inside out",
                    v_now / c.vol0
                );
                c.flew_apart = Some(k);
                return false;
            }
            progress(
                "consolidation",
                0.0,
                0.0,
                0,
                0,
                (k as f64 / max_steps as f64).min(1.0),
            );
        }
        if c.ok_for >= servo.hold_steps {
            return false;
        }
        let go_on = step_end(observer, e, || TestState {
            stage: Stage::Consolidation(c.clone()),
            cracks: cracks.clone(),
            steps_consolidation: 0,
            consolidated_stress: None,
            converged: false,
            wall_time_before_s: before + t0.elapsed().as_secs_f64(),
        });
        interrupted = !go_on;
        go_on
    })?;
    Ok((c, interrupted))
}

/// The confining pressure of consolidation step `k` (1, 2, ...) [Pa]: rising from 0 at the
/// servo's ramp rate to σ3, then σ3.
fn ramp_pressure(servo: &ServoSettings, confining: f64, dt: f64, k: u64) -> f64 {
    (servo.pressure_ramp_rate * dt * k as f64).min(confining)
}

/// Steps consolidation may take: those of the pressure ramp and then the servo's allowance.
fn consolidation_steps_allowed(servo: &ServoSettings, confining: f64, dt: f64) -> u64 {
    let ramp = (confining / (servo.pressure_ramp_rate * dt)).ceil();
    servo.max_consolidation_steps + if ramp.is_finite() { ramp as u64 } else { 0 }
}

/// Stage 2: axial loading at constant platen velocity, a record every `record_every` steps,
/// until q has fallen past the peak to the stop fraction or the strain limit is reached.
#[allow(clippy::too_many_arguments)]
fn load(
    e: &mut Engine,
    cell: &Cell,
    confining: f64,
    mut l: Loading,
    st: &mut TestState,
    observer: &mut dyn Observer,
    progress: Progress,
    t0: std::time::Instant,
    scene: &Scene,
) -> Result<Loading, EngineError> {
    let record_every = scene.output.record_every;
    let (steps_consolidation, converged) = (st.steps_consolidation, st.converged);
    let consolidated_stress = st.consolidated_stress;
    let before = st.wall_time_before_s;
    let cracks = &mut st.cracks;
    let remaining = l.max_steps.saturating_sub(l.k);
    e.run_with(remaining, |e| {
        l.k += 1;
        let zb = Cell::z_of(e, 0);
        let zt = Cell::z_of(e, 1);
        let strain = (l.h0 - (zt - zb)) / l.h0;
        cracks.take(e, strain);
        observer.on_step(e, strain);
        cell.servo_wall(e, confining, &scene.servo);
        if l.fast_until
            .is_some_and(|n| cracks.tensile + cracks.shear >= n)
        {
            set_platen_speed(e, scene.platen_velocity);
            l.fast_until = None;
            l.fast_ended_at = Some(strain);
        }
        if l.k.is_multiple_of(record_every)
            && !record(
                e, cell, &mut l, strain, confining, cracks, observer, progress, scene,
            )
        {
            return false;
        }
        let go_on = step_end(observer, e, || TestState {
            stage: Stage::Loading(l.clone()),
            cracks: cracks.clone(),
            steps_consolidation,
            consolidated_stress,
            converged,
            wall_time_before_s: before + t0.elapsed().as_secs_f64(),
        });
        if !go_on {
            l.stop_reason = "interrupted".into();
            l.interrupted = true;
        }
        go_on
    })?;
    Ok(l)
}

/// A record of the loading stage: the stresses and strains now, the peak so far, the stop
/// rules. False when the test has ended.
#[allow(clippy::too_many_arguments)]
fn record(
    e: &Engine,
    cell: &Cell,
    l: &mut Loading,
    strain: f64,
    confining: f64,
    cracks: &Cracks,
    observer: &mut dyn Observer,
    progress: Progress,
    scene: &Scene,
) -> bool {
    let servo = &scene.servo;
    if let Some((k, n)) = breach(e, cell) {
        l.breach = Some((k, n));
        l.stop_reason = breached(cell, k, n);
        return false;
    }
    let (zb, zt) = (Cell::z_of(e, 0), Cell::z_of(e, 1));
    let (sb, st) = cell.platen_stress(e);
    let s1 = 0.5 * (sb + st);
    let (s3, radius, vol) = match cell.lateral(e) {
        Some(c) => c,
        None => {
            let r = cell.surface_radius(e);
            (0.0, r, PI * r * r * (zt - zb))
        }
    };
    let q = s1 - confining;
    let imbalance = if s1.abs() > 0.0 {
        (sb - st).abs() / s1.abs()
    } else {
        0.0
    };
    l.records.push(Record {
        step: e.steps(),
        time_s: e.time(),
        stage: 1,
        axial_strain: strain,
        axial_stress_mpa: s1 * 1e-6,
        deviatoric_stress_mpa: q * 1e-6,
        confining_stress_mpa: s3 * 1e-6,
        lateral_strain: (l.r0 - radius) / l.r0,
        volumetric_strain: (l.v0 - vol) / l.v0,
        lateral_strain_envelope: (l.r_surface0 - cell.surface_radius(e)) / l.r_surface0,
        tensile_cracks: cracks.tensile,
        shear_cracks: cracks.shear,
        platen_imbalance: imbalance,
    });
    observer.on_record(e, cell.membrane(e), l.records.last().expect("just pushed"));
    if let Some(d) = l.confining_dev.as_mut() {
        *d = d.max((s3 / confining - 1.0).abs() * 100.0);
    }
    if q > l.peak.0 {
        l.peak = (q, strain, l.records.len() - 1);
    }
    if l.records.len().is_multiple_of(PROGRESS_RECORDS) {
        progress(
            "loading",
            strain,
            q,
            cracks.tensile,
            cracks.shear,
            (strain / scene.strain_limit).min(1.0),
        );
    }
    // a peak below a tenth of σ3 is not the specimen's failure but the settling of one whose
    // bonds the confinement broke (it compacts, q dips, then rises again): the stop rule waits
    if l.peak.0 > servo.peak_min.pa().max(PEAK_MIN_OF_CONFINING * confining)
        && l.records.len() > l.peak.2 + servo.post_peak_records
        && q < scene.stop_fraction * l.peak.0
    {
        l.stop_reason = format!(
            "deviatoric stress fell to {:.0} % of its peak",
            scene.stop_fraction * 100.0
        );
        return false;
    }
    if strain >= scene.strain_limit {
        l.stop_reason = format!("axial strain limit {}", scene.strain_limit);
        return false;
    }
    true
}

/// E [GPa] and ν: least-squares slopes of q and of the envelope's lateral strain against axial
/// strain over the pre-peak records with q in `window` × the peak; and the mean platen imbalance
/// up to the peak.
fn figures(records: &[Record], peak: (f64, f64, usize), window: [f64; 2]) -> (f64, f64, f64) {
    let pre: Vec<&Record> = up_to(records, peak.2).iter().collect();
    let win: Vec<&Record> = pre
        .iter()
        .copied()
        .filter(|r| {
            let q = r.deviatoric_stress_mpa * 1e6;
            q >= window[0] * peak.0 && q <= window[1] * peak.0
        })
        .collect();
    let ea: Vec<f64> = win.iter().map(|r| r.axial_strain).collect();
    let qs: Vec<f64> = win.iter().map(|r| r.deviatoric_stress_mpa * 1e-3).collect();
    let el: Vec<f64> = win.iter().map(|r| r.lateral_strain_envelope).collect();
    let young = slope(&ea, &qs);
    let poisson = -slope(&ea, &el);
    let imb_mean = if pre.is_empty() {
        0.0
    } else {
        pre.iter().map(|r| r.platen_imbalance).sum::<f64>() / pre.len() as f64
    };
    (young, poisson, imb_mean)
}

/// The records up to and including index `k` (all of them if there are fewer; none of none: a test
/// stopped before its first record has no peak).
pub fn up_to(records: &[Record], k: usize) -> &[Record] {
    &records[..records.len().min(k.saturating_add(1))]
}

/// Least-squares slope of y against x (NaN with fewer than two points).
fn slope(xs: &[f64], ys: &[f64]) -> f64 {
    let n = xs.len() as f64;
    if xs.len() < 2 {
        return f64::NAN;
    }
    let mx = xs.iter().sum::<f64>() / n;
    let my = ys.iter().sum::<f64>() / n;
    let sxy: f64 = xs.iter().zip(ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}
