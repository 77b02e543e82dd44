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
use serde::Serialize;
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
}

/// An observer that does nothing.
pub struct NoObserver;
impl Observer for NoObserver {}

/// One row of `stress_strain.csv`.
#[derive(Debug, Clone, Copy, Serialize)]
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
#[derive(Debug, Clone, Copy)]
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
    pub stop_reason: String,
    /// The test was stopped on request (a signal) before its end: the stage it was in
    /// (`consolidation` or `loading`) and the step; its figures are those of the records so far.
    pub interrupted: bool,
    pub interrupted_stage: Option<String>,
    pub consolidation_converged: bool,
    /// Volume inside the confinement (or of the specimen's envelope) and platen separation at
    /// the end of consolidation [m³], [m].
    pub consolidated_volume_m3: f64,
    pub consolidated_height_m: f64,
    /// Mean outer radius of the surface spheres at the end of consolidation [m]: the specimen's
    /// own envelope, free of membrane penetration.
    pub consolidated_surface_radius_m: f64,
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
/// Loading steps allowed beyond those the strain limit needs (× the servo's margin).
const LOADING_EXTRA_STEPS: u64 = 1000;

/// The cell around the engine: platen area, the platens' contact stiffness for the servo, the
/// lateral-surface spheres and the membrane, if any.
struct Cell {
    area: f64,
    kn_wall: f64,
    /// Spheres on the lateral surface (their envelope is the radius free of membrane penetration).
    surface: Vec<usize>,
    membrane: Option<BoundaryId>,
}

impl Cell {
    fn new(scene: &Scene, particles: &Particles, membrane: Option<BoundaryId>) -> Cell {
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
            membrane,
        }
    }
    fn membrane<'e>(&self, e: &'e Engine) -> Option<&'e Membrane> {
        self.membrane.and_then(|id| e.boundary::<Membrane>(id))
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
#[derive(Default)]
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

/// Run one triaxial (σ3 > 0, with `membrane`, stepped by the engine as a boundary whose bottom
/// and top walls are the platens 0 and 1) or unconfined (σ3 = 0, none) test.
#[allow(clippy::too_many_arguments)]
pub fn run_test(
    scene: &Scene,
    particles: &Particles,
    bonds: &[Bond],
    confining: Stress,
    membrane: Option<Membrane>,
    threads: Option<usize>,
    progress: Progress,
    observer: &mut dyn Observer,
    track_energy: bool,
) -> Result<TestOutput, EngineError> {
    let t0 = std::time::Instant::now();
    let cfg = scene.engine_config(threads, track_energy);
    let mut e = Engine::new(particles.clone(), bonds.to_vec(), platens(scene), cfg)?;
    // the membrane, at σ3 before the engine steps it a first time (in add_boundary)
    let mem_id: Option<BoundaryId> = match membrane {
        Some(mut m) => {
            m.set_pressure(confining.pa());
            Some(e.add_boundary(Box::new(m))?)
        }
        None => None,
    };
    let cell = Cell::new(scene, particles, mem_id);
    let mut cracks = Cracks::default();
    let (steps_consolidation, converged, stopped) = match mem_id {
        Some(_) => consolidate(
            &mut e,
            &cell,
            confining.pa(),
            &scene.servo,
            &mut cracks,
            observer,
            progress,
        )?,
        None => (0, true, false),
    };
    let load = if stopped {
        Loading::interrupted_before(&e, &cell)
    } else {
        load(
            &mut e,
            &cell,
            scene,
            confining.pa(),
            &mut cracks,
            observer,
            progress,
        )?
    };
    let interrupted_stage = if stopped {
        Some("consolidation".to_string())
    } else if load.interrupted {
        Some("loading".to_string())
    } else {
        None
    };
    let records = load.records;
    let peak = load.peak;
    let (young, poisson, imb_mean) = figures(&records, peak, scene.modulus_window);
    let summary = TestSummary {
        confining_mpa: confining.mpa(),
        particles: e.particles.len(),
        bonds: bonds.len(),
        timestep_s: e.dt(),
        steps: e.steps(),
        steps_consolidation,
        wall_time_s: t0.elapsed().as_secs_f64(),
        peak_deviatoric_mpa: peak.0 * 1e-6,
        axial_strain_at_peak: peak.1,
        young_modulus_gpa: young,
        poisson_ratio: poisson,
        tensile_cracks: cracks.tensile,
        shear_cracks: cracks.shear,
        confining_max_deviation_pct: load.confining_dev,
        platen_imbalance_mean: imb_mean,
        platen_imbalance_at_peak: records.get(peak.2).map_or(0.0, |r| r.platen_imbalance),
        stop_reason: load.stop_reason,
        interrupted: interrupted_stage.is_some(),
        interrupted_stage,
        consolidation_converged: converged,
        consolidated_volume_m3: load.v0,
        consolidated_height_m: load.h0,
        consolidated_surface_radius_m: load.r_surface0,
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
/// `hold_steps` steps in a row. Returns the steps taken, whether it converged and whether it was
/// interrupted ([`Observer::stop_requested`]).
fn consolidate(
    e: &mut Engine,
    cell: &Cell,
    confining: f64,
    servo: &ServoSettings,
    cracks: &mut Cracks,
    observer: &mut dyn Observer,
    progress: Progress,
) -> Result<(u64, bool, bool), EngineError> {
    let c = cell.membrane(e).expect("consolidation needs a membrane");
    let max_steps = servo.max_consolidation_steps;
    let window = servo.volume_window_steps;
    let mut ok_for = 0u64;
    let (mut sm_b, mut sm_t, mut sm_c) = (0.0, 0.0, 0.0);
    let mut k = 0u64;
    // the membrane keeps wrapping round the surface spheres after the stresses are right:
    // steady also means the enclosed volume changes by less than the tolerance per window
    let mut vol_ref = c.enclosed_volume();
    // the engine steps the membrane at the end of each step, for the next one: after step k it
    // transmits the stress of step k + 1; the platen stresses are those of step k, so the
    // membrane's stress of step k is the one it had before
    let mut sm_c_lag = c.transmitted_stress();
    let mut vol_steady = false;
    let a = servo.smoothing;
    let mut interrupted = false;
    let taken = e.run_with(max_steps, |e| {
        k += 1;
        cracks.take(e, 0.0);
        observer.on_step(e, 0.0);
        if observer.stop_requested() {
            interrupted = true;
            return false;
        }
        let (sb, st) = cell.platen_stress(e);
        sm_b += (sb - sm_b) * a;
        sm_t += (st - sm_t) * a;
        let mem = cell.membrane(e).expect("a membrane");
        sm_c += (sm_c_lag - sm_c) * a;
        sm_c_lag = mem.transmitted_stress();
        let v_now = mem.enclosed_volume();
        // servo: move each platen so that its stress approaches σ3
        let dt = e.dt();
        for (w, s, sign) in [(0usize, sb, 1.0), (1usize, st, -1.0)] {
            let nc = e.walls()[w].contacts.max(servo.min_wall_contacts) as f64;
            let gain = servo.gain * cell.area / (nc * cell.kn_wall * dt);
            let v = (gain * (confining - s)).clamp(-servo.max_velocity, servo.max_velocity);
            e.walls_mut()[w].velocity = Vec3::new(0.0, 0.0, sign * v);
        }
        if k.is_multiple_of(window) {
            let v = v_now;
            vol_steady = ((v - vol_ref) / vol_ref).abs() < servo.volume_tolerance;
            if k.is_multiple_of(DEBUG_EVERY) {
                log::debug!(
                    "consolidation step {k}: bottom {sm_b:.4e} top {sm_t:.4e} membrane {sm_c:.4e} Pa, dV/V {:.2e}",
                    (v - vol_ref) / vol_ref
                );
            }
            vol_ref = v;
        }
        // steady: mean platen stress within its tolerance of σ3, the membrane's transmitted
        // stress within its own (it carries a little of the pressure as hoop tension where it
        // wraps round the surface spheres), the volume settled
        if k > window
            && vol_steady
            && (0.5 * (sm_b + sm_t) / confining - 1.0).abs() < servo.stress_tolerance
            && (sm_c / confining - 1.0).abs() < servo.membrane_tolerance
        {
            ok_for += 1;
        } else {
            ok_for = 0;
        }
        if k.is_multiple_of(PROGRESS_EVERY) {
            progress(
                "consolidation",
                0.0,
                0.0,
                0,
                0,
                (k as f64 / max_steps as f64).min(1.0),
            );
        }
        ok_for < servo.hold_steps
    })?;
    Ok((taken, taken < max_steps && !interrupted, interrupted))
}

/// What the loading stage measured.
struct Loading {
    records: Vec<Record>,
    /// (q [Pa], axial strain, record index) at the peak.
    peak: (f64, f64, usize),
    stop_reason: String,
    confining_dev: Option<f64>,
    /// Platen separation, volume and surface radius at the start of loading.
    h0: f64,
    v0: f64,
    r_surface0: f64,
    /// Stopped on request.
    interrupted: bool,
}

impl Loading {
    /// No loading: the test was interrupted during consolidation (the geometry is the state
    /// reached).
    fn interrupted_before(e: &Engine, cell: &Cell) -> Loading {
        let h0 = Cell::z_of(e, 1) - Cell::z_of(e, 0);
        let r_surface0 = cell.surface_radius(e);
        let v0 = cell
            .membrane(e)
            .map_or(PI * r_surface0 * r_surface0 * h0, |c| c.enclosed_volume());
        Loading {
            records: Vec::new(),
            peak: (0.0, 0.0, 0),
            stop_reason: "interrupted during consolidation".into(),
            confining_dev: None,
            h0,
            v0,
            r_surface0,
            interrupted: true,
        }
    }
}

/// Stage 2: axial loading at constant platen velocity, a record every `record_every` steps,
/// until q has fallen past the peak to the stop fraction or the strain limit is reached.
fn load(
    e: &mut Engine,
    cell: &Cell,
    scene: &Scene,
    confining: f64,
    cracks: &mut Cracks,
    observer: &mut dyn Observer,
    progress: Progress,
) -> Result<Loading, EngineError> {
    let servo = &scene.servo;
    let v = scene.platen_velocity;
    e.walls_mut()[0].velocity = Vec3::new(0.0, 0.0, v);
    e.walls_mut()[1].velocity = Vec3::new(0.0, 0.0, -v);
    let h0 = Cell::z_of(e, 1) - Cell::z_of(e, 0);
    let r_surface0 = cell.surface_radius(e);
    let r0 = match cell.membrane(e) {
        Some(c) => c.mean_radius(),
        None => cell.surface_radius(e),
    };
    let v0 = match cell.membrane(e) {
        Some(c) => c.enclosed_volume(),
        None => PI * r0 * r0 * h0,
    };
    let mut records = Vec::new();
    let mut peak = (0.0f64, 0.0f64, 0usize);
    let mut stop_reason = String::from("step limit");
    let mut confining_dev: Option<f64> = cell.membrane.map(|_| 0.0);
    let strain_limit = scene.strain_limit;
    let stop_fraction = scene.stop_fraction;
    let record_every = scene.output.record_every;
    let dt = e.dt();
    let max_steps = ((strain_limit * h0 / (2.0 * v)) / dt * servo.loading_step_margin) as u64
        + LOADING_EXTRA_STEPS;
    let mut k = 0u64;
    let mut interrupted = false;
    e.run_with(max_steps, |e| {
        k += 1;
        let zb = Cell::z_of(e, 0);
        let zt = Cell::z_of(e, 1);
        let strain = (h0 - (zt - zb)) / h0;
        cracks.take(e, strain);
        observer.on_step(e, strain);
        if observer.stop_requested() {
            stop_reason = "interrupted".into();
            interrupted = true;
            return false;
        }
        if !k.is_multiple_of(record_every) {
            return true;
        }
        let (sb, st) = cell.platen_stress(e);
        let s1 = 0.5 * (sb + st);
        let (s3, radius, vol) = match cell.membrane(e) {
            Some(c) => (c.transmitted_stress(), c.mean_radius(), c.enclosed_volume()),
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
        records.push(Record {
            step: e.steps(),
            time_s: e.time(),
            stage: 1,
            axial_strain: strain,
            axial_stress_mpa: s1 * 1e-6,
            deviatoric_stress_mpa: q * 1e-6,
            confining_stress_mpa: s3 * 1e-6,
            lateral_strain: (r0 - radius) / r0,
            volumetric_strain: (v0 - vol) / v0,
            lateral_strain_envelope: (r_surface0 - cell.surface_radius(e)) / r_surface0,
            tensile_cracks: cracks.tensile,
            shear_cracks: cracks.shear,
            platen_imbalance: imbalance,
        });
        observer.on_record(e, cell.membrane(e), records.last().expect("just pushed"));
        if let Some(d) = confining_dev.as_mut() {
            *d = d.max((s3 / confining - 1.0).abs() * 100.0);
        }
        if q > peak.0 {
            peak = (q, strain, records.len() - 1);
        }
        if records.len() % PROGRESS_RECORDS == 0 {
            progress(
                "loading",
                strain,
                q,
                cracks.tensile,
                cracks.shear,
                (strain / strain_limit).min(1.0),
            );
        }
        if peak.0 > servo.peak_min.pa()
            && records.len() > peak.2 + servo.post_peak_records
            && q < stop_fraction * peak.0
        {
            stop_reason = format!(
                "deviatoric stress fell to {:.0} % of its peak",
                stop_fraction * 100.0
            );
            return false;
        }
        if strain >= strain_limit {
            stop_reason = format!("axial strain limit {strain_limit}");
            return false;
        }
        true
    })?;
    Ok(Loading {
        records,
        peak,
        stop_reason,
        confining_dev,
        h0,
        v0,
        r_surface0,
        interrupted,
    })
}

/// E [GPa] and ν: least-squares slopes of q and of the envelope's lateral strain against axial
/// strain over the pre-peak records with q in `window` × the peak; and the mean platen imbalance
/// up to the peak.
fn figures(records: &[Record], peak: (f64, f64, usize), window: [f64; 2]) -> (f64, f64, f64) {
    let pre: Vec<&Record> = records[..=peak.2.min(records.len().saturating_sub(1))]
        .iter()
        .collect();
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
