//! Scene files: the user's specimen and test, in mm, MPa and GPa with the unit in each key,
//! parsed and validated once here and converted to SI. Every error names the key and the value.

use crate::units::Stress;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum SceneError {
    /// A file that cannot be read: the scene file itself, or one it names (`what` says which).
    #[error("cannot read {what} {path}: {err}")]
    Read {
        what: &'static str,
        path: String,
        err: std::io::Error,
    },
    #[error("scene file {path}: {message}")]
    Parse { path: String, message: String },
    #[error("scene file {path}: `{key}` = {value}: {why}")]
    Invalid {
        path: String,
        key: String,
        value: String,
        why: String,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub name: String,
    #[serde(default = "one")]
    pub seed: u64,
    pub specimen: SpecimenSection,
    pub contact: ContactSection,
    pub bond: BondSection,
    #[serde(default)]
    pub engine: EngineSection,
    #[serde(default)]
    pub cell: CellSection,
    #[serde(default)]
    pub test: TestSection,
    #[serde(default)]
    pub servo: ServoSection,
    /// The lab's results for this rock (absent: no lab columns in the tables).
    pub lab: Option<LabSection>,
    /// The AE model (absent: no AE observer is built).
    pub ae: Option<AeSection>,
    /// The synthetic sensor layer (absent: none is built).
    pub sensors: Option<SensorsSection>,
    #[serde(default)]
    pub output: OutputSection,
}

fn one() -> u64 {
    1
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecimenSection {
    pub diameter_mm: f64,
    pub height_mm: f64,
    pub radius_min_mm: f64,
    pub radius_ratio: f64,
    /// The particle density; or give `bulk_density_kg_m3` (one of the two).
    #[serde(default)]
    pub density_kg_m3: Option<f64>,
    /// The specimen's bulk density: the particle density is then set from the pack's porosity.
    #[serde(default)]
    pub bulk_density_kg_m3: Option<f64>,
    /// The contact modulus and stiffness ratio the pack is made with (absent: the [contact] ones).
    #[serde(default)]
    pub pack_modulus_gpa: Option<f64>,
    #[serde(default)]
    pub pack_stiffness_ratio: Option<f64>,
    #[serde(default = "f_one")]
    pub resolution_scale: f64,
    #[serde(default = "pack_stress")]
    pub pack_stress_mpa: f64,
    #[serde(default = "porosity")]
    pub porosity_guess: f64,
    /// "carved" (a larger vessel packed, the cylinder carved out) or "mould" (grown in the mould).
    #[serde(default = "genesis")]
    pub genesis: String,
    /// "drawn" (the spheres numbered as their places were drawn) or "spatial" (along the cells of
    /// space: a faster pack, another realisation of it).
    #[serde(default = "placement")]
    pub placement: String,
}
fn placement() -> String {
    "drawn".into()
}
fn genesis() -> String {
    "mould".into()
}
fn f_one() -> f64 {
    1.0
}
fn pack_stress() -> f64 {
    0.1
}
fn porosity() -> f64 {
    0.37
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSection {
    pub modulus_gpa: f64,
    pub stiffness_ratio: f64,
    pub friction: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondSection {
    pub modulus_gpa: f64,
    pub stiffness_ratio: f64,
    #[serde(default = "f_one")]
    pub radius_multiplier: f64,
    pub tensile_strength_mean_mpa: f64,
    #[serde(default)]
    pub tensile_strength_std_mpa: f64,
    pub cohesion_mean_mpa: f64,
    #[serde(default)]
    pub cohesion_std_mpa: f64,
    pub friction_angle_deg: Option<f64>,
    /// Moment-contribution factor β̄ (PFC's `pb_mcf`), in [0, 1]; 1 = Potyondy & Cundall 2004.
    #[serde(default = "f_one")]
    pub moment_factor: f64,
    #[serde(default)]
    pub gap_ratio: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EngineSection {
    pub damping: f64,
    pub timestep_safety: f64,
    pub skin_mm: f64,
    /// Keep the full energy books (and watch their balance); without them (the default) a
    /// one-sided guard watches that kinetic + strain energy never exceeds the work put in.
    pub energy_books: bool,
    /// The guard's limit: unaccounted energy in % of the energy that has passed through the specimen.
    pub energy_guard_pct: f64,
}
impl Default for EngineSection {
    fn default() -> Self {
        EngineSection {
            damping: 0.7,
            timestep_safety: 0.8,
            skin_mm: 0.1,
            energy_books: false,
            energy_guard_pct: DEFAULT_ENERGY_GUARD_PCT,
        }
    }
}

/// The energy balance's default limit [%] ([`crate::engine::EnergyGuard`]).
pub const DEFAULT_ENERGY_GUARD_PCT: f64 = 5.0;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CellSection {
    pub platen_friction: f64,
    pub membrane_modulus_mpa: f64,
    pub membrane_thickness_mm: f64,
    /// Modulus of the sphere–membrane penalty contact (k = π·R·E) [GPa].
    pub membrane_contact_modulus_gpa: f64,
    /// Edge of the membrane's triangles [mm]; default the mean sphere diameter.
    pub membrane_facet_mm: Option<f64>,
    /// Edge of the membrane's triangles in mean sphere diameters (R_min·(1 + ratio)): it follows
    /// the resolution; default 1. Not with `membrane_facet_mm`.
    pub membrane_facet_diameters: Option<f64>,
    /// What holds σ3 on the specimen's side: "membrane" or "rigid_wall" ([`Lateral`]).
    pub lateral: String,
}
impl Default for CellSection {
    fn default() -> Self {
        CellSection {
            platen_friction: 0.0,
            membrane_modulus_mpa: 1.4,
            membrane_thickness_mm: 0.5,
            membrane_contact_modulus_gpa: 1.0,
            membrane_facet_mm: None,
            membrane_facet_diameters: None,
            lateral: "membrane".into(),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TestSection {
    pub confining_mpa: Vec<f64>,
    pub platen_velocity_mm_s: f64,
    pub stop_fraction: f64,
    pub strain_limit: f64,
    /// Window of q/q_peak (before the peak) over which E and ν are fitted.
    pub modulus_window: [f64; 2],
    /// Load at this platen speed [mm/s] while the specimen is elastic, until
    /// `fast_start_until_cracks_pct` % of its bonds have broken in loading, then at
    /// `platen_velocity_mm_s` ([`FastStart`]); none: one speed throughout.
    pub fast_start_mm_s: Option<f64>,
    pub fast_start_until_cracks_pct: f64,
}
impl Default for TestSection {
    fn default() -> Self {
        TestSection {
            confining_mpa: vec![2.0],
            platen_velocity_mm_s: 20.0,
            stop_fraction: 0.7,
            strain_limit: 0.02,
            modulus_window: [0.4, 0.6],
            fast_start_mm_s: None,
            fast_start_until_cracks_pct: 0.1,
        }
    }
}

/// The consolidation servo and the stop rule of the loading stage. Every key is optional; the
/// defaults are [`ServoSettings::default`].
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServoSection {
    pub gain: f64,
    pub max_velocity_mm_s: f64,
    pub min_wall_contacts: usize,
    pub smoothing: f64,
    pub stress_tolerance: f64,
    pub membrane_tolerance: f64,
    pub volume_tolerance: f64,
    pub volume_window_steps: u64,
    pub hold_steps: u64,
    pub max_consolidation_steps: u64,
    pub pressure_ramp_mpa_per_ms: f64,
    pub peak_min_mpa: f64,
    pub post_peak_records: usize,
    pub loading_step_margin: f64,
}
impl Default for ServoSection {
    fn default() -> Self {
        let d = ServoSettings::default();
        ServoSection {
            gain: d.gain,
            max_velocity_mm_s: d.max_velocity * 1e3,
            min_wall_contacts: d.min_wall_contacts,
            smoothing: d.smoothing,
            stress_tolerance: d.stress_tolerance,
            membrane_tolerance: d.membrane_tolerance,
            volume_tolerance: d.volume_tolerance,
            volume_window_steps: d.volume_window_steps,
            hold_steps: d.hold_steps,
            max_consolidation_steps: d.max_consolidation_steps,
            pressure_ramp_mpa_per_ms: d.pressure_ramp_rate * 1e-9,
            peak_min_mpa: d.peak_min.mpa(),
            post_peak_records: d.post_peak_records,
            loading_step_margin: d.loading_step_margin,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabSection {
    /// Lab results in the form of the paper's Table 1 (relative to the scene file).
    pub results_csv: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AeSection {
    pub crack_speed_fraction: f64,
    pub mw_constant: f64,
    pub same_event_rule: String,
    pub shear_wave_young_gpa: f64,
    pub shear_wave_poisson: f64,
}
impl Default for AeSection {
    fn default() -> Self {
        AeSection {
            crack_speed_fraction: crate::ae::config::DEFAULT_CRACK_SPEED_FRACTION,
            mw_constant: crate::ae::moment::MW_CONSTANT_PAPER,
            same_event_rule: "contacts".into(),
            shear_wave_young_gpa: 21.34,
            shear_wave_poisson: 0.208,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsSection {
    /// Sensor array file, relative to the scene file.
    pub array: String,
    /// `"measured"` (from the run's own E, ν and bulk density) or a P-wave speed in m/s.
    #[serde(default)]
    pub vp_m_s: Option<f64>,
    #[serde(default = "pick_sigma")]
    pub pick_sigma_us: f64,
    /// `"constant"` or `"crack_density"` (the forward model's vp falls with the crack density;
    /// the locator keeps the constant one, as a lab system does).
    #[serde(default = "velocity_constant")]
    pub velocity: String,
    #[serde(default = "amp_q")]
    pub quality_factor: f64,
    #[serde(default = "amp_sensitivity")]
    pub sensitivity_db_ref_v_per_m_s: f64,
    #[serde(default = "amp_gain")]
    pub preamp_gain_db: f64,
    #[serde(default = "amp_full_scale")]
    pub full_scale_v: f64,
    /// The locator's poorly-constrained limit on the largest 95 % semi-axis, mm.
    #[serde(default = "max_semi_axis")]
    pub max_semi_axis_mm: f64,
    /// The locator's blunder guard, µs (0: none; synthetic picks have no gross errors).
    #[serde(default)]
    pub blunder_guard_us: f64,
}
fn max_semi_axis() -> f64 {
    3.0
}
fn pick_sigma() -> f64 {
    crate::sensors::travel::DEFAULT_PICK_SIGMA_S * 1e6
}
fn velocity_constant() -> String {
    "constant".into()
}
fn amp_q() -> f64 {
    crate::sensors::travel::PhysicalAmplitude::DEFAULT_Q
}
fn amp_sensitivity() -> f64 {
    crate::sensors::travel::PhysicalAmplitude::DEFAULT_SENSITIVITY_DB
}
fn amp_gain() -> f64 {
    crate::sensors::travel::PhysicalAmplitude::DEFAULT_PREAMP_GAIN_DB
}
fn amp_full_scale() -> f64 {
    crate::sensors::travel::PhysicalAmplitude::DEFAULT_FULL_SCALE_V
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSection {
    pub record_every: u64,
    pub plots: bool,
    pub mcap: bool,
    pub mcap_all_particles: bool,
    pub mcap_color: String,
    pub vtk: bool,
    pub vtk_every: u64,
}
impl Default for OutputSection {
    fn default() -> Self {
        OutputSection {
            record_every: 50,
            plots: true,
            mcap: false,
            mcap_all_particles: false,
            mcap_color: "displacement".into(),
            vtk: false,
            vtk_every: VtkSettings::DEFAULT_EVERY,
        }
    }
}

/// The consolidation servo and the stop rule, in SI (see the scene's `[servo]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ServoSettings {
    /// Fraction of a platen's stress error closed per step: v = gain·A/(n_c·k_n·dt)·(σ3 − σ).
    pub gain: f64,
    /// Largest platen speed of the servo [m/s].
    pub max_velocity: f64,
    /// The servo counts at least this many contacts on a platen (a soft start).
    pub min_wall_contacts: usize,
    /// Exponential smoothing factor per step of the measured stresses.
    pub smoothing: f64,
    /// Mean platen stress within this fraction of σ3.
    pub stress_tolerance: f64,
    /// The membrane's transmitted stress within this fraction of σ3.
    pub membrane_tolerance: f64,
    /// The enclosed volume changes by less than this fraction per volume window.
    pub volume_tolerance: f64,
    pub volume_window_steps: u64,
    /// Steps all criteria must hold together for consolidation to end.
    pub hold_steps: u64,
    /// Consolidation that has not converged after this many steps (counted from the end of the
    /// pressure ramp) fails.
    pub max_consolidation_steps: u64,
    /// The confining pressure and the platens' target rise from 0 to σ3 at this rate [Pa/s]
    /// (a ramp, not a shock: a step of pressure sends a stress wave through the specimen);
    /// infinite (the scene's `pressure_ramp_mpa_per_ms = 0`): σ3 at once from the first step.
    pub pressure_ramp_rate: f64,
    /// The post-peak stop rule applies once q has passed this (and a tenth of σ3).
    pub peak_min: Stress,
    /// ... and this many records have passed since the peak.
    pub post_peak_records: usize,
    /// Loading steps allowed: this × the steps the strain limit needs, plus 1000.
    pub loading_step_margin: f64,
}
impl Default for ServoSettings {
    fn default() -> Self {
        ServoSettings {
            gain: 0.3,
            max_velocity: 0.2,
            min_wall_contacts: 10,
            smoothing: 0.02,
            stress_tolerance: 0.01,
            membrane_tolerance: 0.02,
            volume_tolerance: SETTLED_VOLUME,
            volume_window_steps: 200,
            hold_steps: 200,
            max_consolidation_steps: 40_000,
            pressure_ramp_rate: 50e9,
            peak_min: Stress::from_pa(0.5e6),
            post_peak_records: 20,
            loading_step_margin: 1.2,
        }
    }
}

/// The AE model's settings (the scene's `[ae]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AeSettings {
    pub same_event_rule: crate::ae::config::SameEventRule,
    pub crack_speed_fraction: f64,
    pub mw_constant: f64,
    /// The elastic constants the AE model's shear-wave speed comes from [Pa], [-].
    pub shear_wave_young: f64,
    pub shear_wave_poisson: f64,
}

/// The synthetic sensor layer's settings (the scene's `[sensors]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SensorSettings {
    pub array: std::path::PathBuf,
    /// None: from the run's measured E, ν and bulk density.
    pub vp: Option<f64>,
    pub pick_sigma: f64,
    /// Whether the forward model's vp falls with the crack density.
    pub damage_velocity: bool,
    pub quality_factor: f64,
    pub sensitivity_db: f64,
    pub preamp_gain_db: f64,
    pub full_scale_v: f64,
    /// The locator's limit on the largest 95 % semi-axis \[m\].
    pub max_semi_axis: f64,
    /// The locator's blunder guard \[s\] (0: none).
    pub blunder_guard: f64,
}

/// What a run writes besides its CSV files and summary (the scene's `[output]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OutputSettings {
    pub record_every: u64,
    pub plots: bool,
    /// None: no MCAP file (and no MCAP state is kept).
    pub mcap: Option<McapSettings>,
    /// None: no ParaView files (left out of the scene's hash then, so that the hash of a scene
    /// without them is what it was before they existed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vtk: Option<VtkSettings>,
}

/// The ParaView files (`[output] vtk`, `--vtk`): a frame every `every` records of the loading
/// stage (and one at its last record).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct VtkSettings {
    pub every: u64,
}

impl VtkSettings {
    /// Every 5th record: at the default record interval (50 steps) about 100 frames for the
    /// main job (495 records).
    pub const DEFAULT_EVERY: u64 = 5;
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct McapSettings {
    pub all_particles: bool,
    pub color: McapColor,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum McapColor {
    Displacement,
    Bonded,
}

impl std::str::FromStr for McapColor {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "displacement" => Ok(McapColor::Displacement),
            "bonded" => Ok(McapColor::Bonded),
            _ => Err("must be \"displacement\" or \"bonded\"".into()),
        }
    }
}

/// The named numerical settings of [`Scene::with_preset`]: `fine` is the speed/accuracy study's
/// reference (safety 0.5, platens at 5 mm/s throughout); `paper` the scene's own; `fast` safety 0.95;
/// `balanced` safety 0.95, platens at 12.5 mm/s after a fast start at 40 mm/s until 0.1 % of
/// the bonds have broken, membrane facets of 1.5 mean sphere diameters; `balanced` and `fine`
/// consolidate until the volume has settled to [`SETTLED_VOLUME`].
pub const PRESETS: [&str; 4] = ["fast", "paper", "balanced", "fine"];

/// The consolidation's volume tolerance (relative change per volume window) of the `balanced` and
/// `fine` presets, at most: the servo's default, as the study measured them (a scene may settle
/// more loosely: the shipped scene's 5·10⁻⁵, measured in the README).
pub const SETTLED_VOLUME: f64 = 1e-5;

/// A fast start of the loading: the platens at `velocity` [m/s] (each) while the specimen is
/// elastic, then at the scene's platen velocity from the step at which the bonds broken since
/// loading began reach `until_broken` of the specimen's bonds. The rate effect on the peak comes
/// from the cracking near it; the elastic part, where E is fitted, hardly feels the rate (the
/// speed/accuracy study measures both).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FastStart {
    pub velocity: f64,
    pub until_broken: f64,
}

/// What applies the confining pressure on the specimen's side (at σ3 > 0; an unconfined test
/// has neither).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Lateral {
    /// The flexible membrane ([`crate::engine::membrane`]): the pressure on a triangulated
    /// rubber sleeve that follows the specimen's bulging.
    Membrane,
    /// A rigid, frictionless cylinder whose radius a servo moves to hold σ3 (PFC's classic
    /// triaxial cell): no bulging, but it cannot be pushed through at any pressure.
    RigidWall,
}

impl Lateral {
    pub fn is_membrane(&self) -> bool {
        *self == Lateral::Membrane
    }
    pub fn name(self) -> &'static str {
        match self {
            Lateral::Membrane => "membrane",
            Lateral::RigidWall => "rigid_wall",
        }
    }
}

impl std::str::FromStr for Lateral {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "membrane" => Ok(Lateral::Membrane),
            "rigid_wall" => Ok(Lateral::RigidWall),
            _ => Err("must be \"membrane\" or \"rigid_wall\"".into()),
        }
    }
}

/// A validated scene in SI units.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Scene {
    pub name: String,
    pub seed: u64,
    pub radius: f64,
    pub height: f64,
    /// R_min after the resolution scale [m].
    pub rmin: f64,
    pub ratio: f64,
    /// Particle density the pack is made with [kg/m³] (with `bulk_density`: that over
    /// 1 − `porosity_guess`, corrected once the pack's porosity is known).
    pub density: f64,
    /// Target bulk density [kg/m³]: the particle density becomes bulk / (1 − pack porosity).
    pub bulk_density: Option<f64>,
    /// The contact modulus [Pa] and stiffness ratio the pack is made with (None: the contact
    /// model's). A calibration pins them, so that every run it makes has the same pack.
    pub pack_modulus: Option<f64>,
    pub pack_stiffness_ratio: Option<f64>,
    pub resolution_scale: f64,
    pub pack_stress: f64,
    pub porosity_guess: f64,
    pub genesis: crate::specimen::pack::Genesis,
    /// `[specimen] placement`: the spheres' numbering while they grow (left out of the echo
    /// when `drawn`, the default).
    #[serde(skip_serializing_if = "crate::specimen::pack::Placement::is_drawn")]
    pub placement: crate::specimen::pack::Placement,
    pub contact: crate::engine::ContactModel,
    pub bond: crate::engine::BondModel,
    pub gap_ratio: f64,
    pub damping: f64,
    pub timestep_safety: f64,
    pub skin: f64,
    /// Keep the energy books in every run (`[engine] energy_books`), and the limit of their
    /// balance's drift (a fraction; `energy_guard_pct`).
    pub energy_books: bool,
    pub energy_guard: f64,
    pub platen_friction: f64,
    pub membrane_modulus: f64,
    pub membrane_thickness: f64,
    pub membrane_contact_modulus: f64,
    /// Edge of the membrane's triangles [m]; None: [`Scene::membrane_facet_diameters`] mean
    /// sphere diameters (it follows the resolution).
    pub membrane_facet: Option<f64>,
    /// `[cell] membrane_facet_diameters`: the edge in mean sphere diameters R_min·(1 + ratio)
    /// when no `membrane_facet` is given; None: 1. Left out of the scene's encoding when absent
    /// (a scene's hash is the one it had before the key existed).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub membrane_facet_diameters: Option<f64>,
    /// What holds σ3 on the specimen's side (`[cell] lateral`). Left out of the scene's
    /// encoding when it is the membrane, so that a scene's hash (its checkpoints) is the one it
    /// had before the key existed.
    #[serde(skip_serializing_if = "Lateral::is_membrane")]
    pub lateral: Lateral,
    pub confining: Vec<Stress>,
    pub platen_velocity: f64,
    pub stop_fraction: f64,
    pub strain_limit: f64,
    /// q/q_peak window of the E and ν fit.
    pub modulus_window: [f64; 2],
    /// The loading's fast start, if any (left out of the scene's encoding when none: a scene's
    /// hash is the one it had before the key existed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fast_start: Option<FastStart>,
    pub servo: ServoSettings,
    /// The lab's results for this rock, if the scene names them.
    pub lab: Option<LabResults>,
    /// The AE model, if the scene has `[ae]`.
    pub ae: Option<AeSettings>,
    /// The sensor layer, if the scene has `[sensors]` (needs `[ae]`).
    pub sensors: Option<SensorSettings>,
    pub output: OutputSettings,
}

/// One lab core of a results file in the form of the paper's Table 1.
#[derive(Debug, Clone, PartialEq, serde::Serialize, Deserialize)]
pub struct LabCore {
    pub specimen: String,
    pub sigma3_mpa: f64,
    pub q_peak_mpa: f64,
    pub e_gpa: f64,
    pub nu: f64,
}

/// Lab results: one row per core (`specimen,sigma3_mpa,q_peak_mpa,e_gpa,nu`; lines starting
/// with `#` are comments).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LabResults {
    pub file: PathBuf,
    pub cores: Vec<LabCore>,
}

/// The lab's means at one confining pressure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabMeans {
    pub q_peak_mpa: f64,
    pub e_gpa: f64,
    pub nu: f64,
    pub n: usize,
}

impl LabResults {
    pub fn from_file(path: &Path) -> Result<LabResults, SceneError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|err| SceneError::Read {
            what: "the lab results file ([lab] results_csv)",
            path: p.clone(),
            err,
        })?;
        let mut rd = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let mut cores = Vec::new();
        for (k, row) in rd.deserialize::<LabCore>().enumerate() {
            let core = row.map_err(|e| SceneError::Parse {
                path: p.clone(),
                message: format!("row {}: {e}", k + 1),
            })?;
            let bad = |key: &str, v: f64| SceneError::Invalid {
                path: p.clone(),
                key: format!("row {} ({}): {key}", k + 1, core.specimen),
                value: v.to_string(),
                why: "must be a finite number in range".into(),
            };
            if !(core.sigma3_mpa >= 0.0 && core.sigma3_mpa.is_finite()) {
                return Err(bad("sigma3_mpa", core.sigma3_mpa));
            }
            if !(core.q_peak_mpa > 0.0 && core.q_peak_mpa.is_finite()) {
                return Err(bad("q_peak_mpa", core.q_peak_mpa));
            }
            if !(core.e_gpa > 0.0 && core.e_gpa.is_finite()) {
                return Err(bad("e_gpa", core.e_gpa));
            }
            if !(core.nu > -1.0 && core.nu < 0.5) {
                return Err(bad("nu", core.nu));
            }
            cores.push(core);
        }
        if cores.is_empty() {
            return Err(SceneError::Parse {
                path: p,
                message: "no lab results in the file".into(),
            });
        }
        Ok(LabResults {
            file: path.to_path_buf(),
            cores,
        })
    }

    /// Means of the cores tested at `sigma3` (within 1 kPa), if any.
    pub fn means_at(&self, sigma3: Stress) -> Option<LabMeans> {
        let rows: Vec<&LabCore> = self
            .cores
            .iter()
            .filter(|c| (c.sigma3_mpa - sigma3.mpa()).abs() < 1e-3)
            .collect();
        if rows.is_empty() {
            return None;
        }
        let n = rows.len() as f64;
        let mean = |f: fn(&LabCore) -> f64| rows.iter().map(|c| f(c)).sum::<f64>() / n;
        Some(LabMeans {
            q_peak_mpa: mean(|c| c.q_peak_mpa),
            e_gpa: mean(|c| c.e_gpa),
            nu: mean(|c| c.nu),
            n: rows.len(),
        })
    }
}

impl serde::Serialize for crate::engine::ContactModel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("ContactModel", 3)?;
        st.serialize_field("modulus_pa", &self.modulus)?;
        st.serialize_field("stiffness_ratio", &self.stiffness_ratio)?;
        st.serialize_field("friction", &self.friction)?;
        st.end()
    }
}

impl serde::Serialize for crate::engine::BondModel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("BondModel", 7)?;
        st.serialize_field("modulus_pa", &self.modulus)?;
        st.serialize_field("stiffness_ratio", &self.stiffness_ratio)?;
        st.serialize_field("radius_multiplier", &self.radius_multiplier)?;
        st.serialize_field("tensile_strength_pa", &self.tensile_strength)?;
        st.serialize_field("cohesion_pa", &self.cohesion)?;
        st.serialize_field("friction_angle_rad", &self.friction_angle)?;
        st.serialize_field("moment_factor", &self.moment_factor)?;
        st.end()
    }
}

impl Scene {
    /// Read and validate a scene file; paths in it are relative to its folder.
    pub fn from_file(path: &Path) -> Result<Scene, SceneError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|err| SceneError::Read {
            what: "scene file",
            path: p.clone(),
            err,
        })?;
        Self::from_toml(&text, &p)
    }

    /// Parse and validate scene text; `path` names it in errors, and the files it names are
    /// looked for relative to `path`'s folder.
    pub fn from_toml(text: &str, path: &str) -> Result<Scene, SceneError> {
        let f: SceneFile = toml::from_str(text).map_err(|e| SceneError::Parse {
            path: path.to_string(),
            message: e.to_string(),
        })?;
        let base = Path::new(path).parent().unwrap_or(Path::new("."));
        Self::from_parsed(f, path, base)
    }

    fn from_parsed(f: SceneFile, path: &str, base: &Path) -> Result<Scene, SceneError> {
        let bad = |key: &str, value: f64, why: &str| SceneError::Invalid {
            path: path.to_string(),
            key: key.to_string(),
            value: value.to_string(),
            why: why.to_string(),
        };
        let pos = |key: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(bad(key, v, "must be a positive number"))
            }
        };
        let nonneg = |key: &str, v: f64| {
            if v >= 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(bad(key, v, "must be zero or positive"))
            }
        };
        let s = &f.specimen;
        let d = pos("specimen.diameter_mm", s.diameter_mm)?;
        let h = pos("specimen.height_mm", s.height_mm)?;
        let rmin = pos("specimen.radius_min_mm", s.radius_min_mm)?;
        let scale = pos("specimen.resolution_scale", s.resolution_scale)?;
        if s.radius_ratio < 1.0 || !s.radius_ratio.is_finite() {
            return Err(bad(
                "specimen.radius_ratio",
                s.radius_ratio,
                "must be at least 1",
            ));
        }
        let rmax = rmin * scale * s.radius_ratio;
        if 2.0 * rmax > 0.25 * d.min(h) {
            return Err(bad(
                "specimen.radius_min_mm",
                s.radius_min_mm,
                "spheres too large for the specimen (the largest diameter must be under a quarter of its diameter and height)",
            ));
        }
        if !(0.3..0.6).contains(&s.porosity_guess) {
            return Err(bad(
                "specimen.porosity_guess",
                s.porosity_guess,
                "must be in [0.3, 0.6)",
            ));
        }
        let genesis = named(path, "specimen.genesis", &s.genesis)?;
        let placement = named(path, "specimen.placement", &s.placement)?;
        let c = &f.contact;
        let b = &f.bond;
        let e = &f.engine;
        if !(0.0..1.0).contains(&e.damping) {
            return Err(bad("engine.damping", e.damping, "must be in [0, 1)"));
        }
        if !(e.timestep_safety > 0.0 && e.timestep_safety <= 1.0) {
            return Err(bad(
                "engine.timestep_safety",
                e.timestep_safety,
                "must be in (0, 1]",
            ));
        }
        let t = &f.test;
        let confining = test_checks(t, path)?;
        let servo = servo_settings(&f.servo, &bad)?;
        let resolve = |rel: &str| {
            let q = Path::new(rel);
            if q.is_relative() {
                base.join(q)
            } else {
                q.to_path_buf()
            }
        };
        let lab = match &f.lab {
            Some(l) => Some(LabResults::from_file(&resolve(&l.results_csv))?),
            None => None,
        };
        let ae = f.ae.as_ref().map(|a| ae_settings(a, path)).transpose()?;
        let sensors =
            match &f.sensors {
                Some(sn) if ae.is_none() => return Err(SceneError::Invalid {
                    path: path.to_string(),
                    key: "sensors".into(),
                    value: format!("{:?}", sn.array),
                    why: "the sensor layer locates AE events: the scene needs an [ae] section too"
                        .into(),
                }),
                Some(sn) => Some(sensor_settings(sn, resolve(&sn.array), path)?),
                None => None,
            };
        let output = output_settings(&f.output, path)?;
        let (density, bulk_density) = densities(s, path)?;
        let facet = facets(&f.cell, d, rmin * scale * (1.0 + s.radius_ratio), path)?;
        Ok(Scene {
            name: f.name.clone(),
            seed: f.seed,
            radius: d / 2.0 * 1e-3,
            height: h * 1e-3,
            rmin: rmin * scale * 1e-3,
            ratio: s.radius_ratio,
            density,
            bulk_density,
            pack_modulus: optional_positive(path, "specimen.pack_modulus_gpa", s.pack_modulus_gpa)?
                .map(|v| v * 1e9),
            pack_stiffness_ratio: optional_positive(
                path,
                "specimen.pack_stiffness_ratio",
                s.pack_stiffness_ratio,
            )?,
            resolution_scale: scale,
            pack_stress: pos("specimen.pack_stress_mpa", s.pack_stress_mpa)? * 1e6,
            porosity_guess: s.porosity_guess,
            genesis,
            placement,
            contact: contact_model(c, path)?,
            bond: bond_model(b, path)?,
            gap_ratio: nonneg("bond.gap_ratio", b.gap_ratio)?,
            damping: e.damping,
            timestep_safety: e.timestep_safety,
            skin: pos("engine.skin_mm", e.skin_mm)? * 1e-3,
            energy_books: e.energy_books,
            energy_guard: pos("engine.energy_guard_pct", e.energy_guard_pct)? * 1e-2,
            platen_friction: nonneg("cell.platen_friction", f.cell.platen_friction)?,
            membrane_modulus: pos("cell.membrane_modulus_mpa", f.cell.membrane_modulus_mpa)? * 1e6,
            membrane_thickness: pos("cell.membrane_thickness_mm", f.cell.membrane_thickness_mm)?
                * 1e-3,
            membrane_contact_modulus: pos(
                "cell.membrane_contact_modulus_gpa",
                f.cell.membrane_contact_modulus_gpa,
            )? * 1e9,
            membrane_facet: facet.0,
            membrane_facet_diameters: facet.1,
            lateral: lateral(&f.cell.lateral, path)?,
            confining,
            platen_velocity: pos("test.platen_velocity_mm_s", t.platen_velocity_mm_s)? * 1e-3,
            stop_fraction: t.stop_fraction,
            strain_limit: pos("test.strain_limit", t.strain_limit)?,
            modulus_window: t.modulus_window,
            fast_start: fast_start(t, path)?,
            servo,
            lab,
            ae,
            sensors,
            output,
        })
    }

    /// The engine settings of this scene (the one place an [`crate::engine::EngineConfig`] is
    /// made from a scene).
    pub fn engine_config(
        &self,
        threads: Option<usize>,
        track_energy: bool,
    ) -> crate::engine::EngineConfig {
        let mut cfg = crate::engine::EngineConfig::new(self.contact);
        cfg.damping = self.damping;
        cfg.timestep = crate::engine::Timestep::Auto {
            safety: self.timestep_safety,
        };
        cfg.skin = self.skin;
        cfg.threads = threads;
        cfg.track_energy = track_energy;
        cfg.energy_guard = Some(self.energy_guard);
        cfg.energy_guard_floor = self.energy_scale();
        cfg
    }

    /// The energy scale of this scene's tests [J], the energy guard's floor: s²·V/E_c with s the
    /// larger of the mean bond strength σ̄c and the highest confining pressure (twice the strain
    /// energy an elastic specimen of the contact modulus holds at that stress all round: the order
    /// of what a test puts in). Below it the first steps' transients (a pack's contacts let go, a
    /// pressure applied at once) are not read as a broken balance.
    pub fn energy_scale(&self) -> f64 {
        let s = self
            .confining
            .iter()
            .map(|c| c.pa())
            .fold(self.bond.tensile_strength.0, f64::max);
        let v = std::f64::consts::PI * self.radius * self.radius * self.height;
        s * s * v / self.contact.modulus
    }

    /// The scene with a named preset's numerical settings ([`PRESETS`]), measured by `demae
    /// tradeoff` against `fine` (README, "Speed against accuracy"). The resolution is not in a
    /// preset: the calibration holds at its own resolution only.
    pub fn with_preset(mut self, name: &str) -> Result<Scene, String> {
        match name {
            "paper" => {}
            "fast" => self.timestep_safety = 0.95,
            "balanced" => {
                self.timestep_safety = 0.95;
                self.platen_velocity = 12.5e-3;
                self.fast_start = Some(FastStart {
                    velocity: 40e-3,
                    until_broken: 1e-3,
                });
                self.membrane_facet = Some(1.5 * self.rmin * (1.0 + self.ratio));
                self.servo.volume_tolerance = self.servo.volume_tolerance.min(SETTLED_VOLUME);
            }
            "fine" => {
                self.timestep_safety = 0.5;
                self.platen_velocity = 5e-3;
                self.fast_start = None;
                self.servo.volume_tolerance = self.servo.volume_tolerance.min(SETTLED_VOLUME);
            }
            _ => {
                return Err(format!(
                    "preset {name:?}: must be one of {}",
                    PRESETS.join(", ")
                ))
            }
        }
        Ok(self)
    }

    /// Edge of the membrane's triangles [m]: `membrane_facet`, else `membrane_facet_diameters`
    /// (default 1) mean sphere diameters R_min·(1 + ratio) (1 × R_min is R_min to the bit).
    pub fn membrane_edge(&self) -> f64 {
        self.membrane_facet.unwrap_or_else(|| {
            self.membrane_facet_diameters.unwrap_or(1.0) * self.rmin * (1.0 + self.ratio)
        })
    }

    /// The same scene at another resolution scale (R_min = scene R_min / its scale × `scale`).
    pub fn with_resolution(mut self, scale: f64) -> Result<Scene, String> {
        if !(scale > 0.0 && scale.is_finite()) {
            return Err(format!(
                "resolution scale = {scale}: must be a positive number"
            ));
        }
        let rmin = self.rmin / self.resolution_scale * scale;
        if 2.0 * rmin * self.ratio > 0.25 * (2.0 * self.radius).min(self.height) {
            return Err(format!(
                "resolution scale = {scale}: spheres too large for the specimen"
            ));
        }
        self.rmin = rmin;
        self.resolution_scale = scale;
        Ok(self)
    }

    /// The packing settings this scene implies.
    pub fn pack_spec(&self) -> crate::specimen::pack::CylinderPackSpec {
        crate::specimen::pack::CylinderPackSpec {
            radius: self.radius,
            height: self.height,
            rmin: self.rmin,
            ratio: self.ratio,
            density: self.density,
            modulus: self.pack_modulus.unwrap_or(self.contact.modulus),
            stiffness_ratio: self
                .pack_stiffness_ratio
                .unwrap_or(self.contact.stiffness_ratio),
            porosity_guess: self.porosity_guess,
            target_stress: self.pack_stress,
            seed: self.seed,
            genesis: self.genesis,
            placement: self.placement,
        }
    }
}

fn servo_settings(
    s: &ServoSection,
    bad: &dyn Fn(&str, f64, &str) -> SceneError,
) -> Result<ServoSettings, SceneError> {
    let frac = |key: &str, v: f64| {
        if v > 0.0 && v < 1.0 {
            Ok(v)
        } else {
            Err(bad(key, v, "must be in (0, 1)"))
        }
    };
    let posv = |key: &str, v: f64| {
        if v > 0.0 && v.is_finite() {
            Ok(v)
        } else {
            Err(bad(key, v, "must be a positive number"))
        }
    };
    let count = |key: &str, v: u64| {
        if v >= 1 {
            Ok(v)
        } else {
            Err(bad(key, v as f64, "must be at least 1"))
        }
    };
    if s.loading_step_margin < 1.0 || !s.loading_step_margin.is_finite() {
        return Err(bad(
            "servo.loading_step_margin",
            s.loading_step_margin,
            "must be at least 1",
        ));
    }
    Ok(ServoSettings {
        gain: frac("servo.gain", s.gain)?,
        max_velocity: posv("servo.max_velocity_mm_s", s.max_velocity_mm_s)? * 1e-3,
        min_wall_contacts: count("servo.min_wall_contacts", s.min_wall_contacts as u64)? as usize,
        smoothing: frac("servo.smoothing", s.smoothing)?,
        stress_tolerance: frac("servo.stress_tolerance", s.stress_tolerance)?,
        membrane_tolerance: frac("servo.membrane_tolerance", s.membrane_tolerance)?,
        volume_tolerance: frac("servo.volume_tolerance", s.volume_tolerance)?,
        volume_window_steps: count("servo.volume_window_steps", s.volume_window_steps)?,
        hold_steps: count("servo.hold_steps", s.hold_steps)?,
        max_consolidation_steps: count("servo.max_consolidation_steps", s.max_consolidation_steps)?,
        pressure_ramp_rate: if s.pressure_ramp_mpa_per_ms == 0.0 {
            f64::INFINITY
        } else {
            posv("servo.pressure_ramp_mpa_per_ms", s.pressure_ramp_mpa_per_ms)? * 1e9
        },
        peak_min: Stress::from_mpa(posv("servo.peak_min_mpa", s.peak_min_mpa)?),
        post_peak_records: count("servo.post_peak_records", s.post_peak_records as u64)? as usize,
        loading_step_margin: s.loading_step_margin,
    })
}

/// `[cell] membrane_facet_mm` [mm] → [m]: positive, at most the specimen's radius (`d_mm` its
/// diameter).
fn membrane_facet(v: Option<f64>, d_mm: f64, path: &str) -> Result<Option<f64>, SceneError> {
    match v {
        None => Ok(None),
        Some(v) if v > 0.0 && v <= d_mm / 2.0 => Ok(Some(v * 1e-3)),
        Some(v) => Err(invalid(
            path,
            "cell.membrane_facet_mm",
            v,
            "must be positive and at most the specimen's radius",
        )),
    }
}

/// `[cell] membrane_facet_mm` [m] and `membrane_facet_diameters`; `d_mm` the specimen's
/// diameter, `mean_d_mm` the mean sphere diameter R_min·(1 + ratio) [mm].
fn facets(
    c: &CellSection,
    d_mm: f64,
    mean_d_mm: f64,
    path: &str,
) -> Result<(Option<f64>, Option<f64>), SceneError> {
    let mm = membrane_facet(c.membrane_facet_mm, d_mm, path)?;
    Ok((mm, facet_diameters(c, d_mm / 2.0 / mean_d_mm, path)?))
}

/// `[cell] membrane_facet_diameters`: positive, the facet at most the specimen's radius
/// (`limit`: the radius in mean sphere diameters), and not with `membrane_facet_mm`.
fn facet_diameters(c: &CellSection, limit: f64, path: &str) -> Result<Option<f64>, SceneError> {
    let key = "cell.membrane_facet_diameters";
    match c.membrane_facet_diameters {
        None => Ok(None),
        Some(k) if c.membrane_facet_mm.is_some() => Err(invalid(
            path,
            key,
            k,
            "give the facet in mm (cell.membrane_facet_mm) or in mean sphere diameters, not both",
        )),
        Some(k) if k > 0.0 && k <= limit => Ok(Some(k)),
        Some(k) => Err(invalid(
            path,
            key,
            k,
            "must be positive and the facet at most the specimen's radius",
        )),
    }
}

/// `[cell] lateral`: "membrane" or "rigid_wall".
fn lateral(v: &str, path: &str) -> Result<Lateral, SceneError> {
    v.parse()
        .map_err(|why: String| invalid(path, "cell.lateral", format!("{v:?}"), &why))
}

/// `[test] fast_start_mm_s` [mm/s] → [m/s] and `fast_start_until_cracks_pct` [%] → a fraction.
fn fast_start(t: &TestSection, path: &str) -> Result<Option<FastStart>, SceneError> {
    let Some(v) = t.fast_start_mm_s else {
        return Ok(None);
    };
    if !(v > 0.0 && v.is_finite()) {
        return Err(invalid(path, "test.fast_start_mm_s", v, "must be positive"));
    }
    let c = t.fast_start_until_cracks_pct;
    if !(c > 0.0 && c < 100.0) {
        return Err(invalid(
            path,
            "test.fast_start_until_cracks_pct",
            c,
            "must be in (0, 100)",
        ));
    }
    Ok(Some(FastStart {
        velocity: v * 1e-3,
        until_broken: c * 1e-2,
    }))
}

fn invalid(path: &str, key: &str, value: impl std::fmt::Display, why: &str) -> SceneError {
    SceneError::Invalid {
        path: path.to_string(),
        key: key.to_string(),
        value: value.to_string(),
        why: why.to_string(),
    }
}

/// A key whose value is one of a few names (its type's `FromStr` says which): the error names
/// the key, the value as written and the names allowed.
fn named<T: std::str::FromStr<Err = String>>(
    path: &str,
    key: &str,
    value: &str,
) -> Result<T, SceneError> {
    value
        .parse()
        .map_err(|why: String| invalid(path, key, format!("{value:?}"), &why))
}

fn finite(path: &str, key: &str, v: f64) -> Result<f64, SceneError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(path, key, v, "must be a finite number"))
    }
}

fn positive(path: &str, key: &str, v: f64) -> Result<f64, SceneError> {
    if v > 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(path, key, v, "must be a positive number"))
    }
}

fn ae_settings(a: &AeSection, path: &str) -> Result<AeSettings, SceneError> {
    let rule = match a.same_event_rule.as_str() {
        "contacts" => crate::ae::config::SameEventRule::Contacts,
        "neighbours" => crate::ae::config::SameEventRule::Neighbours,
        _ => return Err(invalid(
            path,
            "ae.same_event_rule",
            format!("{:?}", a.same_event_rule),
            "must be \"contacts\" (the paper's: a crack joins an open event when it occurs at a contact of one of the event's source particles) or \"neighbours\" (also when one of its particles touches a source particle)",
        )),
    };
    if !a.mw_constant.is_finite() {
        return Err(invalid(
            path,
            "ae.mw_constant",
            a.mw_constant,
            "must be finite",
        ));
    }
    if !(a.shear_wave_poisson > -1.0 && a.shear_wave_poisson < 0.5) {
        return Err(invalid(
            path,
            "ae.shear_wave_poisson",
            a.shear_wave_poisson,
            "must be in (-1, 0.5)",
        ));
    }
    Ok(AeSettings {
        same_event_rule: rule,
        crack_speed_fraction: positive(path, "ae.crack_speed_fraction", a.crack_speed_fraction)?,
        mw_constant: a.mw_constant,
        shear_wave_young: positive(path, "ae.shear_wave_young_gpa", a.shear_wave_young_gpa)? * 1e9,
        shear_wave_poisson: a.shear_wave_poisson,
    })
}

fn sensor_settings(
    sn: &SensorsSection,
    array: PathBuf,
    path: &str,
) -> Result<SensorSettings, SceneError> {
    let vp = match sn.vp_m_s {
        Some(v) => Some(positive(path, "sensors.vp_m_s", v)?),
        None => None,
    };
    let nonneg = |key: &str, v: f64| {
        if v >= 0.0 && v.is_finite() {
            Ok(v)
        } else {
            Err(invalid(path, key, v, "must be zero or positive"))
        }
    };
    Ok(SensorSettings {
        array,
        vp,
        pick_sigma: nonneg("sensors.pick_sigma_us", sn.pick_sigma_us)? * 1e-6,
        damage_velocity: match sn.velocity.as_str() {
            "constant" => false,
            "crack_density" => true,
            other => {
                return Err(invalid(
                    path,
                    "sensors.velocity",
                    format!("{other:?}"),
                    "must be \"constant\" or \"crack_density\" (vp falling with the crack density in the forward model)",
                ))
            }
        },
        quality_factor: positive(path, "sensors.quality_factor", sn.quality_factor)?,
        sensitivity_db: finite(path, "sensors.sensitivity_db_ref_v_per_m_s", sn.sensitivity_db_ref_v_per_m_s)?,
        preamp_gain_db: finite(path, "sensors.preamp_gain_db", sn.preamp_gain_db)?,
        full_scale_v: positive(path, "sensors.full_scale_v", sn.full_scale_v)?,
        max_semi_axis: positive(path, "sensors.max_semi_axis_mm", sn.max_semi_axis_mm)? * 1e-3,
        blunder_guard: nonneg("sensors.blunder_guard_us", sn.blunder_guard_us)? * 1e-6,
    })
}

fn output_settings(o: &OutputSection, path: &str) -> Result<OutputSettings, SceneError> {
    if o.record_every == 0 {
        return Err(invalid(
            path,
            "output.record_every",
            0,
            "must be at least 1",
        ));
    }
    if o.vtk_every == 0 {
        return Err(invalid(
            path,
            "output.vtk_every",
            0,
            "must be at least 1 (a ParaView frame every N records)",
        ));
    }
    let color: McapColor = named(path, "output.mcap_color", &o.mcap_color)?;
    Ok(OutputSettings {
        record_every: o.record_every,
        plots: o.plots,
        mcap: o.mcap.then_some(McapSettings {
            all_particles: o.mcap_all_particles,
            color,
        }),
        vtk: o.vtk.then_some(VtkSettings { every: o.vtk_every }),
    })
}

/// The particle density the pack is made with and the bulk density asked for (if any): exactly
/// one of `density_kg_m3` and `bulk_density_kg_m3`; with the bulk density, the pack starts from
/// bulk / (1 − porosity_guess) and the run corrects it to the pack's porosity.
fn densities(s: &SpecimenSection, path: &str) -> Result<(f64, Option<f64>), SceneError> {
    match (s.density_kg_m3, s.bulk_density_kg_m3) {
        (Some(d), None) => Ok((positive(path, "specimen.density_kg_m3", d)?, None)),
        (None, Some(b)) => {
            let b = positive(path, "specimen.bulk_density_kg_m3", b)?;
            Ok((b / (1.0 - s.porosity_guess), Some(b)))
        }
        (Some(d), Some(_)) => Err(invalid(
            path,
            "specimen.density_kg_m3",
            d,
            "give the particle density or specimen.bulk_density_kg_m3, not both",
        )),
        (None, None) => Err(invalid(
            path,
            "specimen.density_kg_m3",
            "(missing)",
            "give the particle density, or specimen.bulk_density_kg_m3 for the specimen's bulk density",
        )),
    }
}

fn optional_positive(path: &str, key: &str, v: Option<f64>) -> Result<Option<f64>, SceneError> {
    v.map(|v| positive(path, key, v)).transpose()
}

fn nonnegative(path: &str, key: &str, v: f64) -> Result<f64, SceneError> {
    if v >= 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(path, key, v, "must be zero or positive"))
    }
}

fn contact_model(
    c: &ContactSection,
    path: &str,
) -> Result<crate::engine::ContactModel, SceneError> {
    Ok(crate::engine::ContactModel {
        modulus: positive(path, "contact.modulus_gpa", c.modulus_gpa)? * 1e9,
        stiffness_ratio: positive(path, "contact.stiffness_ratio", c.stiffness_ratio)?,
        friction: nonnegative(path, "contact.friction", c.friction)?,
    })
}

fn bond_model(b: &BondSection, path: &str) -> Result<crate::engine::BondModel, SceneError> {
    if let Some(phi) = b.friction_angle_deg {
        if !(0.0..90.0).contains(&phi) {
            return Err(invalid(
                path,
                "bond.friction_angle_deg",
                phi,
                "must be in [0, 90)",
            ));
        }
    }
    if !(0.0..=1.0).contains(&b.moment_factor) {
        return Err(invalid(
            path,
            "bond.moment_factor",
            b.moment_factor,
            "must be in [0, 1]",
        ));
    }
    let pos = |key: &str, v: f64| positive(path, key, v);
    let nonneg = |key: &str, v: f64| nonnegative(path, key, v);
    Ok(crate::engine::BondModel {
        modulus: pos("bond.modulus_gpa", b.modulus_gpa)? * 1e9,
        stiffness_ratio: pos("bond.stiffness_ratio", b.stiffness_ratio)?,
        radius_multiplier: pos("bond.radius_multiplier", b.radius_multiplier)?,
        tensile_strength: (
            pos(
                "bond.tensile_strength_mean_mpa",
                b.tensile_strength_mean_mpa,
            )? * 1e6,
            nonneg("bond.tensile_strength_std_mpa", b.tensile_strength_std_mpa)? * 1e6,
        ),
        cohesion: (
            pos("bond.cohesion_mean_mpa", b.cohesion_mean_mpa)? * 1e6,
            nonneg("bond.cohesion_std_mpa", b.cohesion_std_mpa)? * 1e6,
        ),
        friction_angle: b.friction_angle_deg.map(f64::to_radians),
        moment_factor: b.moment_factor,
    })
}

/// The test section's pressures (in SI), after its checks.
fn test_checks(t: &TestSection, path: &str) -> Result<Vec<Stress>, SceneError> {
    if t.confining_mpa.is_empty() {
        return Err(invalid(
            path,
            "test.confining_mpa",
            "[]",
            "needs at least one pressure",
        ));
    }
    let [w0, w1] = t.modulus_window;
    if !(0.0 <= w0 && w0 < w1 && w1 < 1.0) {
        return Err(invalid(
            path,
            "test.modulus_window",
            format!("{:?}", t.modulus_window),
            "must be two fractions of the peak, 0 <= low < high < 1",
        ));
    }
    if !(t.stop_fraction > 0.0 && t.stop_fraction < 1.0) {
        return Err(invalid(
            path,
            "test.stop_fraction",
            t.stop_fraction,
            "must be in (0, 1)",
        ));
    }
    t.confining_mpa
        .iter()
        .map(|&p| nonnegative(path, "test.confining_mpa", p).map(Stress::from_mpa))
        .collect()
}
