//! The MCAP logger: a `run.mcap` that opens in Foxglove with no set-up.
//!
//! [`McapLogger`] takes plain data (slices of positions, radii, glyph structs) and logs
//! Foxglove's well-known schemas through the official SDK (the `foxglove` crate): typed structs
//! encoded as protobuf, each channel carrying its schema's FileDescriptorSet, into a chunked,
//! zstd-compressed MCAP file with a summary section, message and chunk indexes and statistics
//! (the SDK's MCAP sink, on the `mcap` crate's writer), so that Foxglove opens it quickly and
//! seeks. Our own `/test/state` stays JSON with its JSON schema. The logger logs into an SDK
//! [`Context`]: a private one for a file alone, or the live server's ([`super::live`]), whose
//! WebSocket sink then gets the same messages as the file (or alone: a live-only run).
//!
//! # Topics
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/specimen/particles` | `foxglove.SceneUpdate` | spheres, coloured by a scalar field ([`McapLogger::log_particles`]) |
//! | `/specimen/cracks` | `foxglove.SceneUpdate` | each new microcrack once, kept (lifetime 0): discs, tensile red, shear blue; batched every [`McapOptions::crack_batch_interval_s`] |
//! | `/specimen/cracks_snapshot` | `foxglove.SceneUpdate` | all cracks so far, every [`McapOptions::crack_snapshot_interval_s`]: right after a seek |
//! | `/specimen/platens` | `foxglove.SceneUpdate` | the two platens as thin cylinders |
//! | `/specimen/membrane` | `foxglove.SceneUpdate` | the membrane as a triangle list (+ wireframe) |
//! | `/ae/events` | `foxglove.SceneUpdate` | AE events at their DEM centre, sized by magnitude |
//! | `/ae/located` | `foxglove.SceneUpdate` | located events (status "located" only), with a line to the DEM origin |
//! | `/ae/sensors` | `foxglove.SceneUpdate` | sensors: discs with their normals and labels |
//! | `/test/state` | `dem.TestState` (ours) | numbers for the Plot panel |
//! | `/log` | `foxglove.Log` | stage changes and warnings |
//! | `/tf` | `foxglove.FrameTransform` | `world` → `specimen` (identity) |
//!
//! A channel is created when its first message is written, so a run without a sensor layer has
//! no `/ae/located` channel.
//!
//! # Units and frames
//!
//! Lengths in the file are metres (times [`McapOptions::display_scale`], 1 by default), in the
//! frame `specimen` (origin at the centre of the bottom face, z along the axis), child of `world`.
//! Positions are rounded to [`McapOptions::position_resolution_m`] (1 µm): messages that
//! compress far better, and far below what a screen shows. `/test/state` gives stresses in
//! MPa and energies in J (the unit is in each field name), converted from the SI [`TestState`].
//!
//! # Time mapping
//!
//! A simulated test lasts milliseconds, so simulated time is stretched into log time:
//!
//! `log_time_ns = start_time_ns + round(sim_t × time_scale × 10⁹)`
//!
//! with [`McapOptions::time_scale`] = 1000 by default (1 ms simulated = 1 s in Foxglove's
//! timeline) and `start_time_ns` = 0. [`McapOptions::with_playback`] instead picks the scale that
//! makes a test of a given simulated length last a given number of seconds (e.g. 60 s). Every
//! message's header `timestamp` is its log time; the simulated time is kept as well: the field
//! `sim_time_s` of `/test/state`, the metadata key `sim_time_s` of every scene entity, and a
//! `[t = … ms]` prefix on `/log` messages. The mapping is also written to the file's metadata
//! record `demae`.
//!
//! # Size
//!
//! Particles dominate. Scene frames (particles, membrane) are written at most every
//! [`McapOptions::scene_interval_s`] of simulated time (0.2 ms by default = 5 frames per second of
//! playback); after every [`McapOptions::scene_frames_per_doubling`] frames (250) the interval
//! doubles and a warning goes to `/log`, so a test longer than planned costs time resolution, not
//! disk. By default only the particles on the specimen's surface are drawn
//! ([`ParticleView::Surface`]).
//!
//! Measured (test `tests/mcap_size.rs`, 12,000 spheres of mean radius 1.33 mm, defaults, zstd,
//! protobuf through the SDK): about **27 B per drawn sphere per frame** after compression; the
//! surface view draws ~2,500 of the 12,000 (~68 kB a frame, ~350 kB for the full set); about
//! **750 B per crack**, nearly all of it the periodic snapshots (the increment alone ~41 B);
//! ~175 B per AE event with its located event; ~190 B per state sample; ~24 kB per membrane
//! frame (3,200 vertices with wireframe) with platens. A paper-resolution test at the defaults —
//! 500 scene frames (what the first 150 ms of simulated time give: 250 frames at 0.2 ms, then
//! 250 at 0.4 ms), 10,000 cracks, 3,000 events, 5,000 state samples — comes to about **55 MB**
//! (60 MB with the former hand-written JSON); with [`ParticleView::All`] about 196 MB (178 MB).
//!
//! # Bad input
//!
//! Nothing panics. Length mismatches, a negative or non-finite simulated time, out-of-range mesh
//! indices or non-finite mesh vertices are rejected with an [`McapError`] naming what failed, and
//! nothing is written for that call. A single bad glyph (a particle, crack, event or sensor with a
//! NaN/infinite coordinate or a non-positive size, a crack with a zero normal) is **skipped**: it
//! is counted in [`McapSummary::skipped`] and the first such skip of each kind writes a warning
//! on `/log`.

use super::foxglove::{
    self as fg, round_to, ArrowPrimitive, Color, ColorMap, CylinderPrimitive, FrameTransform,
    LinePrimitive, LineType, Log, LogLevel, Point3, SceneEntity, SceneUpdate, SpherePrimitive,
    TextPrimitive, TriangleListPrimitive, Vector3,
};
use foxglove::{
    Channel, Context, Encode, FoxgloveError, McapCompression, McapWriteOptions, McapWriterHandle,
    PartialMetadata, RawChannel, Schema,
};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Topic of the particles.
pub const TOPIC_PARTICLES: &str = "/specimen/particles";
/// Topic of the microcracks (each once, accumulating).
pub const TOPIC_CRACKS: &str = "/specimen/cracks";
/// Topic of the periodic snapshots of all cracks so far.
pub const TOPIC_CRACKS_SNAPSHOT: &str = "/specimen/cracks_snapshot";
/// Topic of the platens.
pub const TOPIC_PLATENS: &str = "/specimen/platens";
/// Topic of the membrane mesh.
pub const TOPIC_MEMBRANE: &str = "/specimen/membrane";
/// Topic of the AE events at their DEM centres.
pub const TOPIC_EVENTS: &str = "/ae/events";
/// Topic of the located AE events.
pub const TOPIC_LOCATED: &str = "/ae/located";
/// Topic of the AE sensors.
pub const TOPIC_SENSORS: &str = "/ae/sensors";
/// Topic of the numeric test state (`dem.TestState`).
pub const TOPIC_STATE: &str = "/test/state";
/// Topic of the log messages (`foxglove.Log`).
pub const TOPIC_LOG: &str = "/log";
/// Topic of the frame transforms (`foxglove.FrameTransform`).
pub const TOPIC_TF: &str = "/tf";
/// Frame of all geometry: origin at the centre of the bottom face, z along the axis.
pub const FRAME_SPECIMEN: &str = "specimen";
/// Parent of [`FRAME_SPECIMEN`].
pub const FRAME_WORLD: &str = "world";

/// What went wrong, naming the file or the input that failed.
#[derive(Debug, thiserror::Error)]
pub enum McapError {
    #[error("cannot create MCAP file {path}: {source}")]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("MCAP write failed ({what}): {source}")]
    Write { what: String, source: FoxgloveError },
    #[error("cannot finish MCAP file {path}: {source}")]
    Flush {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("JSON encoding of a {what} message failed: {source}")]
    Json {
        what: &'static str,
        source: serde_json::Error,
    },
    #[error("{what}: expected {expected} values, got {got}")]
    LengthMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error(
        "{what}: simulated time {sim_t} s is negative, not finite or beyond the log-time range"
    )]
    BadTime { what: &'static str, sim_t: f64 },
    #[error("{what}: {detail}")]
    InvalidInput { what: &'static str, detail: String },
    #[error("invalid option {name} = {value}: {why}")]
    InvalidOption {
        name: &'static str,
        value: String,
        why: &'static str,
    },
}

/// Result of the logger's calls.
pub type Result<T> = std::result::Result<T, McapError>;

/// Which particles `/specimen/particles` draws.
///
/// The selection is made on the first frame (by particle index) and kept, so the same particles
/// are drawn in every frame (no flicker as particles move); it is redone only if the number of
/// particles changes.
#[derive(Debug, Clone, PartialEq)]
pub enum ParticleView {
    /// Every particle.
    All,
    /// Every n-th particle by index (n ≥ 1).
    Stride(usize),
    /// The particles within `shell_m` of the lateral surface or the end faces of the bounding
    /// cylinder of the first frame (axis through the centroid, along z). `None`: one mean
    /// particle diameter, which gives a closed skin of roughly one particle layer.
    Surface { shell_m: Option<f64> },
    /// The particles with these indices (out-of-range indices are ignored).
    Indices(Vec<u32>),
}

impl Default for ParticleView {
    fn default() -> Self {
        ParticleView::Surface { shell_m: None }
    }
}

/// How AE events are sized: diameter `d = ref_diameter_m · 10^(0.5 (Mw − ref_magnitude))`,
/// clamped to [`min_diameter_m`, `max_diameter_m`]. At constant stress drop the source radius
/// scales as M0^(1/3) ∝ 10^(0.5 Mw), so the glyph is to scale with the source size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventSizing {
    pub ref_magnitude: f64,
    pub ref_diameter_m: f64,
    pub min_diameter_m: f64,
    pub max_diameter_m: f64,
}

impl Default for EventSizing {
    fn default() -> Self {
        EventSizing {
            ref_magnitude: -7.0,
            ref_diameter_m: 2e-3,
            min_diameter_m: 0.5e-3,
            max_diameter_m: 10e-3,
        }
    }
}

impl EventSizing {
    /// Glyph diameter [m] of an event of moment magnitude `mw` (NaN → `ref_diameter_m`).
    pub fn diameter(&self, mw: f64) -> f64 {
        if !mw.is_finite() {
            return self.ref_diameter_m;
        }
        (self.ref_diameter_m * 10f64.powf(0.5 * (mw - self.ref_magnitude)))
            .clamp(self.min_diameter_m, self.max_diameter_m)
    }
}

/// Settings of a [`McapLogger`]. `McapOptions::default()` is the tuned default.
#[derive(Debug, Clone, PartialEq)]
pub struct McapOptions {
    /// Seconds of log time per second of simulated time (default 1000: 1 ms → 1 s).
    pub time_scale: f64,
    /// Log time of simulated time 0 [ns] (default 0).
    pub start_time_ns: u64,
    /// Least simulated time between two particle frames, and between two membrane frames [s]
    /// (default 0.2 ms). 0 writes every call.
    pub scene_interval_s: f64,
    /// After this many particle (or membrane) frames the interval doubles (default 250; 0 = never).
    pub scene_frames_per_doubling: u32,
    /// Which particles are drawn (default: the surface).
    pub particle_view: ParticleView,
    /// Colour map of the particle field (default viridis).
    pub colormap: ColorMap,
    /// Fixed field range for the colour map. `None` (default): the range grows to cover every
    /// value seen so far, so colours never flicker between frames.
    pub field_range: Option<(f64, f64)>,
    /// Opacity of the particles, 0–1 (default 1).
    pub particle_alpha: f64,
    /// Least simulated time between two snapshots of all cracks on
    /// `/specimen/cracks_snapshot` [s] (default 1 ms); `None`: no snapshots (only the final one
    /// at [`McapLogger::finish`] is also skipped).
    pub crack_snapshot_interval_s: Option<f64>,
    /// Least simulated time between two crack batches on `/specimen/cracks` [s] (default
    /// 50 µs = 50 ms of playback); cracks in between wait in a buffer. 0 writes every call.
    pub crack_batch_interval_s: f64,
    /// Crack disc thickness as a fraction of its diameter (default 0.2).
    pub crack_thickness_ratio: f64,
    /// How long an AE event stays visible, in **log-time** seconds (default 1 s, i.e. 1 ms of
    /// simulated time at the default scale); 0 keeps events forever.
    pub event_lifetime_s: f64,
    /// Glyph size of AE events.
    pub event_sizing: EventSizing,
    /// Also draw the membrane's edges as lines (default true).
    pub membrane_wireframe: bool,
    /// Factor on every length written (default 1: metres). 100 gives centimetres, which suits
    /// Foxglove's default camera; the metadata record says which was used.
    pub display_scale: f64,
    /// Resolution of positions and sizes in the file [m] (default 1 µm).
    pub position_resolution_m: f64,
    /// zstd level (0 = the library default, 3); `None`: no compression.
    pub zstd_level: Option<u32>,
    /// Target uncompressed chunk size [bytes] (default 1 MiB: a run killed outright leaves a
    /// file that the standard stream readers read up to its last complete chunk).
    pub chunk_size: u64,
}

impl Default for McapOptions {
    fn default() -> Self {
        McapOptions {
            time_scale: 1000.0,
            start_time_ns: 0,
            scene_interval_s: 2e-4,
            scene_frames_per_doubling: 250,
            particle_view: ParticleView::default(),
            colormap: ColorMap::Viridis,
            field_range: None,
            particle_alpha: 1.0,
            crack_snapshot_interval_s: Some(1e-3),
            crack_batch_interval_s: 5e-5,
            crack_thickness_ratio: 0.2,
            event_lifetime_s: 1.0,
            event_sizing: EventSizing::default(),
            membrane_wireframe: true,
            display_scale: 1.0,
            position_resolution_m: 1e-6,
            zstd_level: Some(0),
            chunk_size: 1024 * 1024,
        }
    }
}

impl McapOptions {
    /// Options for a test expected to last `expected_sim_s` of simulated time, played back in
    /// `playback_s` seconds of log time (e.g. 60): sets `time_scale` = playback/expected, about
    /// 300 scene frames (`scene_interval_s` = expected/300), a crack snapshot every 1/60 of the
    /// test, crack batches every 50 ms of playback, and events visible for 1 s of playback. Non-positive or non-finite arguments leave
    /// the defaults.
    pub fn with_playback(mut self, expected_sim_s: f64, playback_s: f64) -> Self {
        if expected_sim_s.is_finite()
            && expected_sim_s > 0.0
            && playback_s.is_finite()
            && playback_s > 0.0
        {
            self.time_scale = playback_s / expected_sim_s;
            self.scene_interval_s = expected_sim_s / 300.0;
            self.crack_snapshot_interval_s = Some(expected_sim_s / 60.0);
            self.crack_batch_interval_s = 0.05 / self.time_scale;
            self.event_lifetime_s = 1.0;
        }
        self
    }

    fn validate(&self) -> Result<()> {
        fn bad(name: &'static str, value: impl ToString, why: &'static str) -> Result<()> {
            Err(McapError::InvalidOption {
                name,
                value: value.to_string(),
                why,
            })
        }
        if !(self.time_scale.is_finite() && self.time_scale > 0.0) {
            return bad("time_scale", self.time_scale, "must be finite and > 0");
        }
        if !(self.scene_interval_s.is_finite() && self.scene_interval_s >= 0.0) {
            return bad(
                "scene_interval_s",
                self.scene_interval_s,
                "must be finite and >= 0",
            );
        }
        if let Some(s) = self.crack_snapshot_interval_s {
            if !(s.is_finite() && s > 0.0) {
                return bad("crack_snapshot_interval_s", s, "must be finite and > 0");
            }
        }
        if !(self.particle_alpha.is_finite() && (0.0..=1.0).contains(&self.particle_alpha)) {
            return bad("particle_alpha", self.particle_alpha, "must be in [0, 1]");
        }
        if !(self.crack_batch_interval_s.is_finite() && self.crack_batch_interval_s >= 0.0) {
            return bad(
                "crack_batch_interval_s",
                self.crack_batch_interval_s,
                "must be finite and >= 0",
            );
        }
        if !(self.crack_thickness_ratio.is_finite() && self.crack_thickness_ratio > 0.0) {
            return bad(
                "crack_thickness_ratio",
                self.crack_thickness_ratio,
                "must be > 0",
            );
        }
        if !(self.event_lifetime_s.is_finite() && self.event_lifetime_s >= 0.0) {
            return bad(
                "event_lifetime_s",
                self.event_lifetime_s,
                "must be finite and >= 0",
            );
        }
        let es = &self.event_sizing;
        if !(es.ref_magnitude.is_finite()
            && es.ref_diameter_m > 0.0
            && es.min_diameter_m > 0.0
            && es.min_diameter_m <= es.max_diameter_m
            && es.max_diameter_m.is_finite())
        {
            return bad(
                "event_sizing",
                format!("{es:?}"),
                "needs 0 < min <= max, ref > 0",
            );
        }
        if !(self.display_scale.is_finite() && self.display_scale > 0.0) {
            return bad(
                "display_scale",
                self.display_scale,
                "must be finite and > 0",
            );
        }
        if !(self.position_resolution_m.is_finite() && self.position_resolution_m > 0.0) {
            return bad(
                "position_resolution_m",
                self.position_resolution_m,
                "must be > 0",
            );
        }
        if let Some((lo, hi)) = self.field_range {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return bad(
                    "field_range",
                    format!("({lo}, {hi})"),
                    "needs finite lo < hi",
                );
            }
        }
        if let ParticleView::Stride(0) = self.particle_view {
            return bad("particle_view", "Stride(0)", "stride must be >= 1");
        }
        if let ParticleView::Surface { shell_m: Some(s) } = self.particle_view {
            if !(s.is_finite() && s > 0.0) {
                return bad(
                    "particle_view",
                    format!("Surface({s})"),
                    "shell must be > 0",
                );
            }
        }
        if self.chunk_size == 0 {
            return bad("chunk_size", 0, "must be > 0");
        }
        Ok(())
    }
}

/// One microcrack to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrackGlyph {
    /// Unique id (in a run: the crack's row in cracks.csv); a crack whose id was already logged is skipped.
    pub id: u64,
    /// Bond contact point [m].
    pub position: [f64; 3],
    /// Bond normal (need not be unit; zero is skipped).
    pub normal: [f64; 3],
    /// Parallel-bond radius R̄ [m]: the disc radius.
    pub radius: f64,
    /// Tensile (red) or shear (blue).
    pub tensile: bool,
}

/// One AE event at its DEM centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventGlyph {
    pub id: u64,
    /// Event centre [m].
    pub position: [f64; 3],
    /// Moment magnitude Mw (sets the size, see [`EventSizing`]).
    pub magnitude: f64,
}

/// One located AE event, with the DEM event it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocatedGlyph {
    pub id: u64,
    /// Located hypocentre [m].
    pub located: [f64; 3],
    /// The DEM event centre [m] (the line is drawn from `located` to here).
    pub origin: [f64; 3],
    pub magnitude: f64,
}

/// One AE sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorGlyph {
    /// Label drawn beside it.
    pub label: String,
    /// Position of the sensor face [m].
    pub position: [f64; 3],
    /// Normal of the sensor face, into the specimen (need not be unit).
    pub normal: [f64; 3],
    /// Face diameter [m].
    pub diameter: f64,
}

/// One sample of the test, in SI. Floats left NaN (the [`Default`]) are "not measured" and are
/// left out of the message; counts default to 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestState {
    pub step: u64,
    /// Stage code (see the `dem.TestState` schema); the stage names go to `/log`.
    pub stage: u32,
    /// Axial strain [-], compression positive.
    pub axial_strain: f64,
    /// Lateral strain [-], compression positive.
    pub lateral_strain: f64,
    /// Volumetric strain [-], compression positive.
    pub volumetric_strain: f64,
    /// σ1 [Pa].
    pub axial_stress: f64,
    /// σ3 achieved [Pa].
    pub confining_stress: f64,
    /// σ3 target [Pa].
    pub confining_target: f64,
    /// q = σ1 − σ3 [Pa].
    pub deviatoric_stress: f64,
    pub tensile_cracks: u64,
    pub shear_cracks: u64,
    pub ae_events: u64,
    /// AE events per simulated second [1/s].
    pub ae_rate: f64,
    /// Elastic energy in contacts [J].
    pub strain_energy: f64,
    /// Elastic energy in bonds [J].
    pub bond_energy: f64,
    /// Kinetic energy [J].
    pub kinetic_energy: f64,
    /// Dissipated by friction so far [J].
    pub friction_work: f64,
    /// Dissipated by damping so far [J].
    pub damping_work: f64,
    /// Work of the boundaries so far [J].
    pub boundary_work: f64,
    /// Energy released by broken bonds so far [J].
    pub released_bond_energy: f64,
}

impl Default for TestState {
    fn default() -> Self {
        let n = f64::NAN;
        TestState {
            step: 0,
            stage: 0,
            axial_strain: n,
            lateral_strain: n,
            volumetric_strain: n,
            axial_stress: n,
            confining_stress: n,
            confining_target: n,
            deviatoric_stress: n,
            tensile_cracks: 0,
            shear_cracks: 0,
            ae_events: 0,
            ae_rate: n,
            strain_energy: n,
            bond_energy: n,
            kinetic_energy: n,
            friction_work: n,
            damping_work: n,
            boundary_work: n,
            released_bond_energy: n,
        }
    }
}

/// Glyphs skipped as bad input, and frames dropped by the scene interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SkipCounts {
    /// Particles with a non-finite position or a non-positive / non-finite radius.
    pub particles: u64,
    /// Cracks, events, located events and sensors with non-finite or degenerate data.
    pub glyphs: u64,
    /// Cracks whose id had been logged already.
    pub duplicate_cracks: u64,
    /// Particle and membrane frames not written because they came within the scene interval.
    pub scene_frames: u64,
}

/// What [`McapLogger::finish`] reports.
#[derive(Debug, Clone, PartialEq)]
pub struct McapSummary {
    /// The file written (None for a logger on a plain writer).
    pub path: Option<PathBuf>,
    /// Size of the file [bytes] (None for a logger on a plain writer).
    pub file_bytes: Option<u64>,
    /// All messages.
    pub message_count: u64,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
    /// Uncompressed message bytes per topic (protobuf, or JSON for `/test/state`).
    pub payload_bytes: BTreeMap<String, u64>,
    /// Log time of the first and last message [ns].
    pub log_time_range_ns: (u64, u64),
    pub skipped: SkipCounts,
    /// Scene interval in force at the end (after any doublings) [s].
    pub final_scene_interval_s: f64,
    /// Cracks logged.
    pub cracks: u64,
}

/// Rate limit of one heavy scene topic.
#[derive(Debug, Clone)]
struct Throttle {
    interval: f64,
    last: Option<f64>,
    frames: u32,
}

impl Throttle {
    fn new(interval: f64) -> Self {
        Throttle {
            interval,
            last: None,
            frames: 0,
        }
    }
    fn due(&self, sim_t: f64) -> bool {
        match self.last {
            None => true,
            // A small tolerance so that frames requested every `interval` are all taken.
            Some(l) => sim_t - l >= self.interval * (1.0 - 1e-9),
        }
    }
    /// Record a written frame; true if the interval just doubled.
    fn taken(&mut self, sim_t: f64, per_doubling: u32) -> bool {
        self.last = Some(sim_t);
        self.frames += 1;
        if per_doubling > 0 && self.frames.is_multiple_of(per_doubling) && self.interval > 0.0 {
            self.interval *= 2.0;
            true
        } else {
            false
        }
    }
}

/// The selection of drawn particles, made on the first frame.
#[derive(Debug, Clone)]
struct Selection {
    n: usize,
    indices: Vec<u32>,
}

/// Writes one `run.mcap`. See the [module documentation](self) for topics, units, the time
/// mapping and the size budget.
///
/// ```no_run
/// use demae::output::mcap::{McapLogger, McapOptions, CrackGlyph, TestState};
/// use demae::output::foxglove::LogLevel;
/// let mut log = McapLogger::create("run.mcap", McapOptions::default())?;
/// log.log_message(0.0, LogLevel::Info, "stage: consolidation")?;
/// log.log_particles(0.0, &[[0.0, 0.0, 0.05]], &[1.3e-3], &[0.0], "displacement_m")?;
/// log.log_cracks(1e-4, &[CrackGlyph { id: 7, position: [0.0, 0.0, 0.05],
///     normal: [0.0, 0.0, 1.0], radius: 1e-3, tensile: true }])?;
/// log.log_state(1e-4, &TestState { axial_strain: 1e-4, ..TestState::default() })?;
/// let summary = log.finish()?;
/// println!("{:?} bytes", summary.file_bytes);
/// # Ok::<(), demae::output::mcap::McapError>(())
/// ```
pub struct McapLogger<W: Write + Seek + Send + 'static = BufWriter<File>> {
    /// The SDK's context: the MCAP file and, with `--live`, the WebSocket server are its sinks.
    ctx: Arc<Context>,
    /// The MCAP file (None: live only).
    file: Option<McapWriterHandle<W>>,
    opts: McapOptions,
    path: Option<PathBuf>,
    scene: HashMap<&'static str, Channel<SceneUpdate>>,
    tf: Channel<FrameTransform>,
    log: Channel<Log>,
    state: Arc<RawChannel>,
    messages: BTreeMap<String, u64>,
    payload_bytes: BTreeMap<String, u64>,
    /// Decimal places of lengths in the file.
    decimals: i32,
    particles: Throttle,
    membrane: Throttle,
    selection: Option<Selection>,
    field_seen: Option<(f64, f64)>,
    crack_ids: HashSet<u64>,
    cracks_all: Vec<CylinderPrimitive>,
    pending_cracks: Vec<CylinderPrimitive>,
    pending_tensile: usize,
    last_crack_flush: Option<f64>,
    tensile_count: u64,
    crack_batches: u64,
    cracks_since_snapshot: u64,
    last_snapshot: f64,
    event_batches: u64,
    located_batches: u64,
    skipped: SkipCounts,
    warned: HashSet<&'static str>,
    last_sim_t: f64,
    log_range: Option<(u64, u64)>,
}

/// The scene topics (all `foxglove.SceneUpdate`).
const SCENE_TOPICS: [&str; 8] = [
    TOPIC_PARTICLES,
    TOPIC_CRACKS,
    TOPIC_CRACKS_SNAPSHOT,
    TOPIC_PLATENS,
    TOPIC_MEMBRANE,
    TOPIC_EVENTS,
    TOPIC_LOCATED,
    TOPIC_SENSORS,
];

impl McapLogger<BufWriter<File>> {
    /// Create (truncate) `path` and start a run file.
    pub fn create(path: impl AsRef<Path>, opts: McapOptions) -> Result<Self> {
        Self::create_in(Some(path.as_ref()), opts, None)
    }

    /// Log into `ctx` (the live server's context, whose sinks already include the WebSocket
    /// server) and, if `path` is given, also into that MCAP file; with neither a file nor a
    /// context nothing would be seen, so `ctx` None gives a private context.
    pub fn create_in(
        path: Option<&Path>,
        opts: McapOptions,
        ctx: Option<Arc<Context>>,
    ) -> Result<Self> {
        opts.validate()?;
        let file = match path {
            Some(p) => Some(BufWriter::new(File::create(p).map_err(|source| {
                McapError::Create {
                    path: p.to_path_buf(),
                    source,
                }
            })?)),
            None => None,
        };
        let mut logger = Self::open(file, opts, ctx)?;
        logger.path = path.map(Path::to_path_buf);
        Ok(logger)
    }

    /// Finish the file: close the last chunk, write a final crack snapshot, the summary
    /// section and footer, flush, and report what was written.
    pub fn finish(self) -> Result<McapSummary> {
        let path = self.path.clone();
        let (mut summary, buf) = self.finish_into_inner()?;
        let p = path.unwrap_or_default();
        if let Some(buf) = buf {
            let file = buf.into_inner().map_err(|e| McapError::Flush {
                path: p.clone(),
                source: e.into_error(),
            })?;
            file.sync_all().map_err(|source| McapError::Flush {
                path: p.clone(),
                source,
            })?;
            summary.file_bytes = file.metadata().ok().map(|m| m.len());
        }
        Ok(summary)
    }
}

impl<W: Write + Seek + Send + 'static> McapLogger<W> {
    /// Start a run file on any seekable writer (e.g. `std::io::Cursor<Vec<u8>>`), with a
    /// private SDK context.
    pub fn new(w: W, opts: McapOptions) -> Result<Self> {
        Self::open(Some(w), opts, None)
    }

    /// Start logging into `ctx` (a private context if None) and, if `w` is given, into an
    /// MCAP file on it: chunked, zstd, with a summary section, indexes and statistics.
    pub fn open(w: Option<W>, opts: McapOptions, ctx: Option<Arc<Context>>) -> Result<Self> {
        opts.validate()?;
        let ctx = ctx.unwrap_or_else(Context::new);
        let file = match w {
            Some(w) => {
                let wo = McapWriteOptions::new()
                    .profile("")
                    .chunk_size(Some(opts.chunk_size))
                    // 2 shared cores: compress on this thread.
                    .compression_threads(0);
                let wo = match opts.zstd_level {
                    Some(level) => wo
                        .compression(Some(McapCompression::Zstd))
                        .compression_level(level),
                    None => wo.compression(None),
                };
                let h = ctx
                    .mcap_writer_with_options(wo)
                    .create(w)
                    .map_err(|source| McapError::Write {
                        what: "file header".into(),
                        source,
                    })?;
                Some(h)
            }
            None => None,
        };
        // Every channel is made now, so that a live client can subscribe before the first
        // message; the file gets a channel only with its first message.
        let scene = SCENE_TOPICS
            .iter()
            .map(|&t| (t, ctx.channel_builder(t).build::<SceneUpdate>()))
            .collect();
        let tf = ctx.channel_builder(TOPIC_TF).build::<FrameTransform>();
        let log = ctx.channel_builder(TOPIC_LOG).build::<Log>();
        let state = ctx
            .channel_builder(TOPIC_STATE)
            .message_encoding("json")
            .schema(Schema::new(
                "dem.TestState",
                "jsonschema",
                fg::TEST_STATE_SCHEMA.as_bytes().to_vec(),
            ))
            .build_raw()
            .map_err(|source| McapError::Write {
                what: format!("channel {TOPIC_STATE}"),
                source,
            })?;
        let res = opts.position_resolution_m * opts.display_scale;
        let decimals = (-res.log10()).ceil().clamp(0.0, 15.0) as i32;
        let interval = opts.scene_interval_s;
        let mut logger = McapLogger {
            ctx,
            file,
            path: None,
            scene,
            tf,
            log,
            state,
            messages: BTreeMap::new(),
            payload_bytes: BTreeMap::new(),
            decimals,
            particles: Throttle::new(interval),
            membrane: Throttle::new(interval),
            selection: None,
            field_seen: None,
            crack_ids: HashSet::new(),
            cracks_all: Vec::new(),
            pending_cracks: Vec::new(),
            pending_tensile: 0,
            last_crack_flush: None,
            tensile_count: 0,
            crack_batches: 0,
            cracks_since_snapshot: 0,
            last_snapshot: 0.0,
            event_batches: 0,
            located_batches: 0,
            skipped: SkipCounts::default(),
            warned: HashSet::new(),
            last_sim_t: 0.0,
            log_range: None,
            opts,
        };
        logger.write_metadata()?;
        logger.log_transform(0.0)?;
        Ok(logger)
    }

    /// The SDK context this logger logs into.
    pub fn context(&self) -> &Arc<Context> {
        &self.ctx
    }

    /// Log time [ns] of simulated time `sim_t` [s]: `start_time_ns + round(sim_t · time_scale · 1e9)`.
    fn log_time_ns(&self, sim_t: f64) -> Option<u64> {
        if !(sim_t.is_finite() && sim_t >= 0.0) {
            return None;
        }
        let ns = (sim_t * self.opts.time_scale * 1e9).round();
        if ns >= (u64::MAX - self.opts.start_time_ns) as f64 {
            return None;
        }
        Some(self.opts.start_time_ns + ns as u64)
    }

    /// Would a particle frame at `sim_t` be written? Lets the caller skip gathering the data.
    pub fn particles_due(&self, sim_t: f64) -> bool {
        self.particles.due(sim_t)
    }

    /// Would a membrane frame at `sim_t` be written?
    pub fn membrane_due(&self, sim_t: f64) -> bool {
        self.membrane.due(sim_t)
    }

    fn time(&mut self, what: &'static str, sim_t: f64) -> Result<u64> {
        let t = self
            .log_time_ns(sim_t)
            .ok_or(McapError::BadTime { what, sim_t })?;
        self.last_sim_t = self.last_sim_t.max(sim_t);
        Ok(t)
    }

    fn write_metadata(&mut self) -> Result<()> {
        let o = &self.opts;
        let mut m = BTreeMap::new();
        m.insert(
            "generator".into(),
            format!("demae {}", env!("CARGO_PKG_VERSION")),
        );
        m.insert(
            "time_mapping".into(),
            "log_time_ns = start_time_ns + round(sim_time_s * time_scale * 1e9)".into(),
        );
        m.insert("time_scale".into(), o.time_scale.to_string());
        m.insert("start_time_ns".into(), o.start_time_ns.to_string());
        m.insert(
            "length_unit".into(),
            if o.display_scale == 1.0 {
                "m".to_string()
            } else {
                format!("m x {}", o.display_scale)
            },
        );
        m.insert("frame_id".into(), FRAME_SPECIMEN.into());
        m.insert("parent_frame_id".into(), FRAME_WORLD.into());
        m.insert("particle_view".into(), format!("{:?}", o.particle_view));
        m.insert("scene_interval_s".into(), o.scene_interval_s.to_string());
        m.insert(
            "state_units".into(),
            "stress MPa, energy J, strain -, rate 1/s".into(),
        );
        match &self.file {
            Some(f) => f
                .write_metadata("demae", m)
                .map_err(|source| McapError::Write {
                    what: "metadata record".into(),
                    source,
                }),
            None => Ok(()),
        }
    }

    /// Count a message of `bytes` on `topic` at `log_ns`.
    fn count(&mut self, topic: &str, log_ns: u64, bytes: usize) {
        *self.messages.entry(topic.to_string()).or_insert(0) += 1;
        *self.payload_bytes.entry(topic.to_string()).or_insert(0) += bytes as u64;
        self.log_range = Some(match self.log_range {
            None => (log_ns, log_ns),
            Some((a, b)) => (a.min(log_ns), b.max(log_ns)),
        });
    }

    /// Log our own JSON message (`dem.TestState`) at log time `log_ns`.
    fn write_json<T: serde::Serialize>(
        &mut self,
        topic: &'static str,
        log_ns: u64,
        msg: &T,
    ) -> Result<()> {
        let data = serde_json::to_vec(msg).map_err(|source| McapError::Json {
            what: topic,
            source,
        })?;
        self.state
            .log_with_meta(&data, PartialMetadata::with_log_time(log_ns));
        self.count(topic, log_ns, data.len());
        Ok(())
    }

    fn write_entity(
        &mut self,
        topic: &'static str,
        log_ns: u64,
        entity: SceneEntity,
    ) -> Result<()> {
        let update = SceneUpdate {
            deletions: Vec::new(),
            entities: vec![entity],
        };
        let bytes = update.encoded_len().unwrap_or(0);
        if let Some(c) = self.scene.get(topic) {
            c.log_with_time(&update, log_ns);
        }
        self.count(topic, log_ns, bytes);
        Ok(())
    }

    fn entity(&self, log_ns: u64, id: String, lifetime_ns: u64, sim_t: f64) -> SceneEntity {
        let mut e = fg::entity(
            fg::timestamp(log_ns),
            FRAME_SPECIMEN,
            id,
            fg::duration(lifetime_ns),
        );
        e.metadata.push(fg::kv("sim_time_s", sim_t));
        e
    }

    /// A length [m] as written in the file.
    fn len(&self, x: f64) -> f64 {
        round_to(x * self.opts.display_scale, self.decimals)
    }

    fn point(&self, p: [f64; 3]) -> Vector3 {
        fg::v3(self.len(p[0]), self.len(p[1]), self.len(p[2]))
    }

    fn point3(&self, p: [f64; 3]) -> Point3 {
        fg::point3(self.point(p))
    }

    fn skip_warning(&mut self, sim_t: f64, kind: &'static str, detail: String) -> Result<()> {
        if self.warned.insert(kind) {
            self.log_message(
                sim_t,
                LogLevel::Warning,
                &format!("{detail} (skipped; further such skips are only counted)"),
            )?;
        }
        Ok(())
    }

    fn log_transform(&mut self, sim_t: f64) -> Result<()> {
        let t = self.time("frame transform", sim_t)?;
        let tf = FrameTransform {
            timestamp: Some(fg::timestamp(t)),
            parent_frame_id: FRAME_WORLD.into(),
            child_frame_id: FRAME_SPECIMEN.into(),
            translation: Some(fg::splat(0.0)),
            rotation: Some(fg::IDENTITY),
        };
        let bytes = tf.encoded_len().unwrap_or(0);
        self.tf.log_with_time(&tf, t);
        self.count(TOPIC_TF, t, bytes);
        Ok(())
    }

    /// Particles at `sim_t`: spheres of diameter 2·`radii[i]` at `positions[i]` [m], coloured
    /// by `field` (one value per particle, named `field_name`, e.g. `"displacement_m"`; an empty
    /// slice draws them all grey) through [`McapOptions::colormap`]. Only the particles of
    /// [`McapOptions::particle_view`] are drawn; particles with a non-finite position or a bad
    /// radius are skipped. Returns `Ok(false)` if the frame fell within the scene interval and
    /// was not written.
    pub fn log_particles(
        &mut self,
        sim_t: f64,
        positions: &[[f64; 3]],
        radii: &[f64],
        field: &[f64],
        field_name: &str,
    ) -> Result<bool> {
        let n = positions.len();
        if radii.len() != n {
            return Err(McapError::LengthMismatch {
                what: "particle radii",
                expected: n,
                got: radii.len(),
            });
        }
        if !field.is_empty() && field.len() != n {
            return Err(McapError::LengthMismatch {
                what: "particle field",
                expected: n,
                got: field.len(),
            });
        }
        let t = self.time("particles", sim_t)?;
        if !self.particles.due(sim_t) {
            self.skipped.scene_frames += 1;
            return Ok(false);
        }
        if self.selection.as_ref().is_none_or(|s| s.n != n) {
            self.selection = Some(Selection {
                n,
                indices: select(&self.opts.particle_view, positions, radii),
            });
        }
        let indices = self.selection.take().expect("set above");
        // Colour range.
        let (lo, hi) = match self.opts.field_range {
            Some(r) => r,
            None => {
                let mut r = self.field_seen;
                for &i in &indices.indices {
                    if let Some(&v) = field.get(i as usize) {
                        if v.is_finite() {
                            r = Some(match r {
                                None => (v, v),
                                Some((a, b)) => (a.min(v), b.max(v)),
                            });
                        }
                    }
                }
                self.field_seen = r;
                r.unwrap_or((0.0, 1.0))
            }
        };
        let span = if hi > lo { hi - lo } else { 1.0 };
        let alpha = self.opts.particle_alpha;
        let mut e = self.entity(t, "particles".into(), 0, sim_t);
        let mut bad = 0u64;
        e.spheres.reserve(indices.indices.len());
        for &i in &indices.indices {
            let i = i as usize;
            let (p, r) = (positions[i], radii[i]);
            if !(p.iter().all(|c| c.is_finite()) && r.is_finite() && r > 0.0) {
                bad += 1;
                continue;
            }
            let color = if field.is_empty() {
                Color {
                    a: alpha,
                    ..fg::NEUTRAL
                }
            } else {
                self.opts.colormap.color((field[i] - lo) / span, alpha)
            };
            e.spheres.push(SpherePrimitive {
                pose: fg::pose_at(self.point(p)),
                size: Some(fg::splat(self.len(2.0 * r))),
                color: Some(color),
            });
        }
        e.metadata.extend([
            fg::kv("field", field_name),
            fg::kv("field_min", lo),
            fg::kv("field_max", hi),
            fg::kv("colormap", format!("{:?}", self.opts.colormap)),
            fg::kv("shown", e.spheres.len()),
            fg::kv("total", n),
        ]);
        let drawn = indices.indices.len();
        self.selection = Some(indices);
        self.write_entity(TOPIC_PARTICLES, t, e)?;
        if bad > 0 {
            self.skipped.particles += bad;
            self.skip_warning(
                sim_t,
                "particles",
                format!(
                    "{bad} of {drawn} drawn particles had a non-finite position or a bad radius"
                ),
            )?;
        }
        if self
            .particles
            .taken(sim_t, self.opts.scene_frames_per_doubling)
        {
            let iv = self.particles.interval;
            self.log_message(
                sim_t,
                LogLevel::Warning,
                &format!(
                    "{} particle frames written: scene interval doubled to {:.4} ms",
                    self.particles.frames,
                    iv * 1e3
                ),
            )?;
        }
        Ok(true)
    }

    /// New microcracks at `sim_t`, each drawn once as a disc (a short cylinder whose axis is the
    /// crack normal) of radius `radius`, tensile red and shear blue, kept for the rest of the
    /// file (lifetime 0). A crack whose id was logged before, or with non-finite data, is
    /// skipped. Cracks are gathered and written as one entity at most every
    /// [`McapOptions::crack_batch_interval_s`] (so a run that reports cracks step by step does
    /// not make thousands of entities for Foxglove to draw); a snapshot of all cracks goes to
    /// `/specimen/cracks_snapshot` when one is due. Returns the number of cracks accepted.
    /// Calling it with an empty slice lets a pending batch or a snapshot fall due.
    pub fn log_cracks(&mut self, sim_t: f64, cracks: &[CrackGlyph]) -> Result<usize> {
        self.time("cracks", sim_t)?;
        let (mut bad, mut dup, mut accepted) = (0u64, 0u64, 0usize);
        for c in cracks {
            let nn = fg::norm(c.normal);
            let ok = c.position.iter().all(|x| x.is_finite())
                && nn.is_finite()
                && nn > 0.0
                && c.radius.is_finite()
                && c.radius > 0.0;
            if !ok {
                bad += 1;
                continue;
            }
            if !self.crack_ids.insert(c.id) {
                dup += 1;
                continue;
            }
            let n = [c.normal[0] / nn, c.normal[1] / nn, c.normal[2] / nn];
            let d = self.len(2.0 * c.radius);
            let h = self.len(2.0 * c.radius * self.opts.crack_thickness_ratio);
            self.pending_tensile += c.tensile as usize;
            accepted += 1;
            self.pending_cracks.push(CylinderPrimitive {
                pose: fg::pose(self.point(c.position), fg::rounded(fg::z_onto(n), 4)),
                size: Some(fg::v3(d, d, h)),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: if c.tensile {
                    Some(fg::TENSILE)
                } else {
                    Some(fg::SHEAR)
                },
            });
        }
        self.skipped.duplicate_cracks += dup;
        if bad > 0 {
            self.skipped.glyphs += bad;
            self.skip_warning(
                sim_t,
                "cracks",
                format!("{bad} crack(s) with a non-finite position, a zero normal or a bad radius"),
            )?;
        }
        self.flush_cracks(sim_t, false)?;
        self.maybe_snapshot(sim_t, false)?;
        Ok(accepted)
    }

    /// Write the pending cracks as one entity if the batch interval has passed (or `force`).
    fn flush_cracks(&mut self, sim_t: f64, force: bool) -> Result<()> {
        if self.pending_cracks.is_empty() {
            return Ok(());
        }
        let due = force
            || self
                .last_crack_flush
                .is_none_or(|l| sim_t - l >= self.opts.crack_batch_interval_s * (1.0 - 1e-9));
        if !due {
            return Ok(());
        }
        let t = self.time("cracks", sim_t)?;
        let mut e = self.entity(t, format!("cracks/{}", self.crack_batches), 0, sim_t);
        e.cylinders = std::mem::take(&mut self.pending_cracks);
        let (n, tensile) = (e.cylinders.len(), std::mem::take(&mut self.pending_tensile));
        e.metadata
            .extend([fg::kv("tensile", tensile), fg::kv("shear", n - tensile)]);
        self.cracks_all.extend(e.cylinders.iter().cloned());
        self.tensile_count += tensile as u64;
        self.crack_batches += 1;
        self.cracks_since_snapshot += n as u64;
        self.last_crack_flush = Some(sim_t);
        self.write_entity(TOPIC_CRACKS, t, e)
    }

    fn maybe_snapshot(&mut self, sim_t: f64, final_one: bool) -> Result<()> {
        let Some(iv) = self.opts.crack_snapshot_interval_s else {
            return Ok(());
        };
        let new_cracks = self.cracks_since_snapshot > 0 || !self.pending_cracks.is_empty();
        let due = new_cracks && (final_one || sim_t - self.last_snapshot >= iv * (1.0 - 1e-9));
        if !due {
            return Ok(());
        }
        self.flush_cracks(sim_t, true)?;
        let t = self.time("crack snapshot", sim_t)?;
        let mut e = self.entity(t, "cracks/all".into(), 0, sim_t);
        e.cylinders = self.cracks_all.clone();
        e.metadata.extend([
            fg::kv("tensile", self.tensile_count),
            fg::kv("shear", self.cracks_all.len() as u64 - self.tensile_count),
        ]);
        self.write_entity(TOPIC_CRACKS_SNAPSHOT, t, e)?;
        self.last_snapshot = sim_t;
        self.cracks_since_snapshot = 0;
        Ok(())
    }

    fn event_lifetime_ns(&self) -> u64 {
        (self.opts.event_lifetime_s * 1e9).round() as u64
    }

    /// AE events firing at `sim_t`: spheres at their centres, sized by magnitude
    /// ([`EventSizing`]), visible for [`McapOptions::event_lifetime_s`] of log time. Events
    /// with non-finite positions are skipped. Returns the number written.
    pub fn log_events(&mut self, sim_t: f64, events: &[EventGlyph]) -> Result<usize> {
        let t = self.time("events", sim_t)?;
        let life = self.event_lifetime_ns();
        let mut e = self.entity(t, format!("events/{}", self.event_batches), life, sim_t);
        let mut bad = 0u64;
        for ev in events {
            if !ev.position.iter().all(|x| x.is_finite()) {
                bad += 1;
                continue;
            }
            e.spheres.push(SpherePrimitive {
                pose: fg::pose_at(self.point(ev.position)),
                size: Some(fg::splat(
                    self.len(self.opts.event_sizing.diameter(ev.magnitude)),
                )),
                color: Some(fg::rgba(1.0, 0.6, 0.0, 0.85)),
            });
        }
        let n = e.spheres.len();
        if n > 0 {
            if let [ev] = events {
                e.metadata
                    .extend([fg::kv("event_id", ev.id), fg::kv("mw", ev.magnitude)]);
            }
            self.event_batches += 1;
            self.write_entity(TOPIC_EVENTS, t, e)?;
        }
        if bad > 0 {
            self.skipped.glyphs += bad;
            self.skip_warning(
                sim_t,
                "events",
                format!("{bad} AE event(s) with a non-finite position"),
            )?;
        }
        Ok(n)
    }

    /// Located AE events at `sim_t`: a green sphere at each located hypocentre and a line from
    /// it to its DEM origin, visible like the events. Returns the number written.
    pub fn log_located(&mut self, sim_t: f64, located: &[LocatedGlyph]) -> Result<usize> {
        let t = self.time("located events", sim_t)?;
        let life = self.event_lifetime_ns();
        let mut e = self.entity(t, format!("located/{}", self.located_batches), life, sim_t);
        let mut points = Vec::new();
        let mut bad = 0u64;
        for l in located {
            if !(l.located.iter().chain(&l.origin).all(|x| x.is_finite())) {
                bad += 1;
                continue;
            }
            e.spheres.push(SpherePrimitive {
                pose: fg::pose_at(self.point(l.located)),
                size: Some(fg::splat(
                    self.len(self.opts.event_sizing.diameter(l.magnitude)),
                )),
                color: Some(fg::rgba(0.1, 0.85, 0.3, 0.85)),
            });
            points.push(self.point3(l.located));
            points.push(self.point3(l.origin));
        }
        let n = e.spheres.len();
        if n > 0 {
            e.lines.push(LinePrimitive {
                r#type: LineType::LineList as i32,
                pose: fg::pose_identity(),
                thickness: 2.0,
                scale_invariant: true,
                points,
                color: Some(fg::rgba(0.1, 0.85, 0.3, 1.0)),
                colors: Vec::new(),
                indices: Vec::new(),
            });
            if let [l] = located {
                let err = fg::norm([
                    l.located[0] - l.origin[0],
                    l.located[1] - l.origin[1],
                    l.located[2] - l.origin[2],
                ]);
                e.metadata
                    .extend([fg::kv("event_id", l.id), fg::kv("location_error_m", err)]);
            }
            self.located_batches += 1;
            self.write_entity(TOPIC_LOCATED, t, e)?;
        }
        if bad > 0 {
            self.skipped.glyphs += bad;
            self.skip_warning(
                sim_t,
                "located",
                format!("{bad} located event(s) with non-finite coordinates"),
            )?;
        }
        Ok(n)
    }

    /// The AE sensors (usually once, at `sim_t` = 0): a disc on each face, an arrow along its
    /// normal and its label. Replaces any earlier sensor set. Returns the number written.
    pub fn log_sensors(&mut self, sim_t: f64, sensors: &[SensorGlyph]) -> Result<usize> {
        let t = self.time("sensors", sim_t)?;
        let mut e = self.entity(t, "sensors".into(), 0, sim_t);
        let mut bad = 0u64;
        let color = fg::rgba(0.95, 0.8, 0.1, 1.0);
        for s in sensors {
            let nn = fg::norm(s.normal);
            if !(s.position.iter().all(|x| x.is_finite())
                && nn.is_finite()
                && nn > 0.0
                && s.diameter.is_finite()
                && s.diameter > 0.0)
            {
                bad += 1;
                continue;
            }
            let n = [s.normal[0] / nn, s.normal[1] / nn, s.normal[2] / nn];
            let d = s.diameter;
            // The disc sits just outside the face, its axis along the normal.
            let centre = [
                s.position[0] - n[0] * 0.2 * d,
                s.position[1] - n[1] * 0.2 * d,
                s.position[2] - n[2] * 0.2 * d,
            ];
            e.cylinders.push(CylinderPrimitive {
                pose: fg::pose(self.point(centre), fg::rounded(fg::z_onto(n), 6)),
                size: Some(fg::v3(self.len(d), self.len(d), self.len(0.4 * d))),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(color),
            });
            let tail = [
                s.position[0] - n[0] * 2.4 * d,
                s.position[1] - n[1] * 2.4 * d,
                s.position[2] - n[2] * 2.4 * d,
            ];
            e.arrows.push(ArrowPrimitive {
                pose: fg::pose(self.point(tail), fg::rounded(fg::x_onto(n), 6)),
                shaft_length: self.len(1.4 * d),
                shaft_diameter: self.len(0.15 * d),
                head_length: self.len(0.6 * d),
                head_diameter: self.len(0.35 * d),
                color: Some(color),
            });
            e.texts.push(TextPrimitive {
                pose: fg::pose_at(self.point(tail)),
                billboard: true,
                font_size: 14.0,
                scale_invariant: true,
                color: Some(fg::rgba(1.0, 1.0, 1.0, 1.0)),
                text: s.label.clone(),
            });
        }
        let n = e.cylinders.len();
        self.write_entity(TOPIC_SENSORS, t, e)?;
        if bad > 0 {
            self.skipped.glyphs += bad;
            self.skip_warning(
                sim_t,
                "sensors",
                format!("{bad} sensor(s) with non-finite data or a bad size"),
            )?;
        }
        Ok(n)
    }

    /// The platens at `sim_t`: thin grey cylinders below `z_bottom` and above `z_top` [m]
    /// (their faces touch the specimen), of radius 1.1 × `radius`, on the z axis.
    pub fn log_platens(
        &mut self,
        sim_t: f64,
        z_bottom: f64,
        z_top: f64,
        radius: f64,
    ) -> Result<()> {
        if !(z_bottom.is_finite()
            && z_top.is_finite()
            && radius.is_finite()
            && radius > 0.0
            && z_top > z_bottom)
        {
            return Err(McapError::InvalidInput {
                what: "platens",
                detail: format!(
                    "need finite z_bottom < z_top and radius > 0, got z_bottom {z_bottom}, z_top {z_top}, radius {radius}"
                ),
            });
        }
        let t = self.time("platens", sim_t)?;
        let mut e = self.entity(t, "platens".into(), 0, sim_t);
        let th = 0.2 * radius;
        let d = self.len(2.2 * radius);
        for zc in [z_bottom - th / 2.0, z_top + th / 2.0] {
            e.cylinders.push(CylinderPrimitive {
                pose: fg::pose_at(self.point([0.0, 0.0, zc])),
                size: Some(fg::v3(d, d, self.len(th))),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(fg::rgba(0.55, 0.57, 0.6, 0.6)),
            });
        }
        e.metadata
            .extend([fg::kv("z_bottom_m", z_bottom), fg::kv("z_top_m", z_top)]);
        self.write_entity(TOPIC_PLATENS, t, e)
    }

    /// The membrane at `sim_t`: a translucent triangle list over `vertices` [m] with
    /// `triangles` (indices into `vertices`), plus its edges as lines if
    /// [`McapOptions::membrane_wireframe`]. A mesh with a non-finite vertex or an index out of
    /// range is rejected (error, nothing written). Returns `Ok(false)` if the frame fell within
    /// the scene interval.
    pub fn log_membrane(
        &mut self,
        sim_t: f64,
        vertices: &[[f64; 3]],
        triangles: &[[u32; 3]],
    ) -> Result<bool> {
        if let Some(i) = vertices
            .iter()
            .position(|v| !v.iter().all(|x| x.is_finite()))
        {
            return Err(McapError::InvalidInput {
                what: "membrane",
                detail: format!("vertex {i} is not finite: {:?}", vertices[i]),
            });
        }
        if let Some(k) = triangles
            .iter()
            .position(|tri| tri.iter().any(|&i| i as usize >= vertices.len()))
        {
            return Err(McapError::InvalidInput {
                what: "membrane",
                detail: format!(
                    "triangle {k} {:?} indexes past the {} vertices",
                    triangles[k],
                    vertices.len()
                ),
            });
        }
        let t = self.time("membrane", sim_t)?;
        if !self.membrane.due(sim_t) {
            self.skipped.scene_frames += 1;
            return Ok(false);
        }
        let mut e = self.entity(t, "membrane".into(), 0, sim_t);
        let points: Vec<Point3> = vertices.iter().map(|&v| self.point3(v)).collect();
        let indices: Vec<u32> = triangles.iter().flatten().copied().collect();
        if self.opts.membrane_wireframe {
            let mut edges: Vec<(u32, u32)> = triangles
                .iter()
                .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
                .map(|(a, b)| (a.min(b), a.max(b)))
                .collect();
            edges.sort_unstable();
            edges.dedup();
            e.lines.push(LinePrimitive {
                r#type: LineType::LineList as i32,
                pose: fg::pose_identity(),
                thickness: 1.0,
                scale_invariant: true,
                points: points.clone(),
                color: Some(fg::rgba(0.75, 0.85, 1.0, 0.5)),
                colors: Vec::new(),
                indices: edges.into_iter().flat_map(|(a, b)| [a, b]).collect(),
            });
        }
        e.triangles.push(TriangleListPrimitive {
            pose: fg::pose_identity(),
            points,
            color: Some(fg::rgba(0.55, 0.7, 0.95, 0.25)),
            colors: Vec::new(),
            indices,
        });
        self.write_entity(TOPIC_MEMBRANE, t, e)?;
        if self
            .membrane
            .taken(sim_t, self.opts.scene_frames_per_doubling)
        {
            let iv = self.membrane.interval;
            self.log_message(
                sim_t,
                LogLevel::Warning,
                &format!(
                    "{} membrane frames written: membrane interval doubled to {:.4} ms",
                    self.membrane.frames,
                    iv * 1e3
                ),
            )?;
        }
        Ok(true)
    }

    /// One sample of the test on `/test/state` (stresses converted to MPa; NaN fields left
    /// out). Also lets a pending crack batch or a crack snapshot fall due.
    pub fn log_state(&mut self, sim_t: f64, s: &TestState) -> Result<()> {
        let t = self.time("test state", sim_t)?;
        let mut m = serde_json::Map::new();
        let ts = fg::timestamp(t);
        m.insert(
            "timestamp".into(),
            serde_json::json!({"sec": ts.sec(), "nsec": ts.nsec()}),
        );
        m.insert("sim_time_s".into(), sim_t.into());
        m.insert("step".into(), s.step.into());
        m.insert("stage".into(), s.stage.into());
        let mut put = |k: &str, v: f64| {
            if v.is_finite() {
                m.insert(k.into(), v.into());
            }
        };
        const MPA: f64 = 1e-6;
        put("axial_strain", s.axial_strain);
        put("lateral_strain", s.lateral_strain);
        put("volumetric_strain", s.volumetric_strain);
        put("axial_stress_mpa", s.axial_stress * MPA);
        put("confining_stress_mpa", s.confining_stress * MPA);
        put("confining_target_mpa", s.confining_target * MPA);
        put("deviatoric_stress_mpa", s.deviatoric_stress * MPA);
        put("ae_rate_per_s", s.ae_rate);
        put("strain_energy_j", s.strain_energy);
        put("bond_energy_j", s.bond_energy);
        put("kinetic_energy_j", s.kinetic_energy);
        put("friction_work_j", s.friction_work);
        put("damping_work_j", s.damping_work);
        put("boundary_work_j", s.boundary_work);
        put("released_bond_energy_j", s.released_bond_energy);
        m.insert("tensile_cracks".into(), s.tensile_cracks.into());
        m.insert("shear_cracks".into(), s.shear_cracks.into());
        m.insert(
            "cracks_total".into(),
            (s.tensile_cracks.saturating_add(s.shear_cracks)).into(),
        );
        m.insert("ae_events".into(), s.ae_events.into());
        self.write_json(TOPIC_STATE, t, &m)?;
        self.flush_cracks(sim_t, false)?;
        self.maybe_snapshot(sim_t, false)
    }

    /// A log line on `/log` (stage changes, warnings), prefixed with the simulated time.
    pub fn log_message(&mut self, sim_t: f64, level: LogLevel, text: &str) -> Result<()> {
        let t = self.time("log message", sim_t)?;
        let msg = Log {
            timestamp: Some(fg::timestamp(t)),
            level: level as i32,
            message: format!("[t = {:.4} ms] {text}", sim_t * 1e3),
            name: "demae".into(),
            file: String::new(),
            line: 0,
        };
        let bytes = msg.encoded_len().unwrap_or(0);
        self.log.log_with_time(&msg, t);
        self.count(TOPIC_LOG, t, bytes);
        Ok(())
    }

    /// Finish on any writer: final crack snapshot (at the latest simulated time seen), summary
    /// section and footer; gives back the writer (None for a live-only logger). The channels
    /// stay in the context (a live client keeps its subscriptions into the next test).
    pub fn finish_into_inner(mut self) -> Result<(McapSummary, Option<W>)> {
        let last = self.last_sim_t;
        self.flush_cracks(last, true)?;
        self.maybe_snapshot(last, true)?;
        self.log_transform(last)?;
        let inner = match self.file.take() {
            Some(f) => Some(f.close().map_err(|source| McapError::Write {
                what: "summary and footer".into(),
                source,
            })?),
            None => None,
        };
        let summary = McapSummary {
            path: self.path.clone(),
            file_bytes: None,
            message_count: self.messages.values().sum(),
            messages: std::mem::take(&mut self.messages),
            payload_bytes: std::mem::take(&mut self.payload_bytes),
            log_time_range_ns: self.log_range.unwrap_or((0, 0)),
            skipped: self.skipped,
            final_scene_interval_s: self.particles.interval,
            cracks: self.cracks_all.len() as u64,
        };
        Ok((summary, inner))
    }
}

/// Indices of the particles that `view` draws.
fn select(view: &ParticleView, positions: &[[f64; 3]], radii: &[f64]) -> Vec<u32> {
    let n = positions.len().min(u32::MAX as usize);
    match view {
        ParticleView::All => (0..n as u32).collect(),
        ParticleView::Stride(s) => (0..n as u32).step_by((*s).max(1)).collect(),
        ParticleView::Indices(ix) => ix.iter().copied().filter(|&i| (i as usize) < n).collect(),
        ParticleView::Surface { shell_m } => {
            let ok = |i: usize| {
                positions[i].iter().all(|c| c.is_finite()) && radii[i].is_finite() && radii[i] > 0.0
            };
            let good: Vec<usize> = (0..n).filter(|&i| ok(i)).collect();
            if good.is_empty() {
                return (0..n as u32).collect();
            }
            let m = good.len() as f64;
            let cx = good.iter().map(|&i| positions[i][0]).sum::<f64>() / m;
            let cy = good.iter().map(|&i| positions[i][1]).sum::<f64>() / m;
            let mean_r = good.iter().map(|&i| radii[i]).sum::<f64>() / m;
            let shell = shell_m.unwrap_or(2.0 * mean_r);
            let rho =
                |i: usize| ((positions[i][0] - cx).powi(2) + (positions[i][1] - cy).powi(2)).sqrt();
            let r_out = good
                .iter()
                .map(|&i| rho(i) + radii[i])
                .fold(f64::MIN, f64::max);
            let z_lo = good
                .iter()
                .map(|&i| positions[i][2] - radii[i])
                .fold(f64::MAX, f64::min);
            let z_hi = good
                .iter()
                .map(|&i| positions[i][2] + radii[i])
                .fold(f64::MIN, f64::max);
            (0..n)
                .filter(|&i| {
                    // Particles that are bad now stay in the selection (skipped while bad).
                    !ok(i)
                        || rho(i) + radii[i] >= r_out - shell
                        || positions[i][2] - radii[i] <= z_lo + shell
                        || positions[i][2] + radii[i] >= z_hi - shell
                })
                .map(|i| i as u32)
                .collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_mapping_default_and_playback() {
        let log =
            McapLogger::new(std::io::Cursor::new(Vec::new()), McapOptions::default()).unwrap();
        assert_eq!(log.log_time_ns(1e-3), Some(1_000_000_000)); // 1 ms → 1 s
        assert_eq!(log.log_time_ns(-1e-9), None);
        assert_eq!(log.log_time_ns(f64::INFINITY), None);
        let o = McapOptions::default().with_playback(0.05, 60.0);
        assert!((o.time_scale - 1200.0).abs() < 1e-9);
        assert!((o.scene_interval_s - 0.05 / 300.0).abs() < 1e-15);
    }

    #[test]
    fn cracks_reported_step_by_step_are_batched() {
        let mut log =
            McapLogger::new(std::io::Cursor::new(Vec::new()), McapOptions::default()).unwrap();
        for k in 0..1000u64 {
            let c = CrackGlyph {
                id: k,
                position: [0.0, 0.0, 0.05],
                normal: [0.0, 1.0, 0.0],
                radius: 1e-3,
                tensile: k % 2 == 0,
            };
            assert_eq!(log.log_cracks(k as f64 * 1e-6, &[c]).unwrap(), 1);
        }
        let (s, _) = log.finish_into_inner().unwrap();
        assert_eq!(s.cracks, 1000);
        // One batch per 50 µs over 1 ms (+ the first and the last, flushed at the end).
        let batches = s.messages[TOPIC_CRACKS];
        assert!((20..=22).contains(&batches), "{batches} batches");
        assert_eq!(s.messages[TOPIC_CRACKS_SNAPSHOT], 1, "the final snapshot");
    }

    #[test]
    fn throttle_doubles_after_n_frames() {
        let mut th = Throttle::new(1.0);
        let mut t = 0.0;
        for _ in 0..3 {
            assert!(th.due(t));
            assert!(!th.taken(t, 4));
            t += 1.0;
        }
        assert!(th.taken(t, 4));
        assert_eq!(th.interval, 2.0);
        assert!(!th.due(t + 1.0) && th.due(t + 2.0));
    }

    #[test]
    fn event_size_scales_with_source_size_and_clamps() {
        let s = EventSizing::default();
        assert!((s.diameter(-7.0) - 2e-3).abs() < 1e-15);
        assert!((s.diameter(-6.0) / s.diameter(-7.0) - 10f64.sqrt()).abs() < 1e-9);
        assert_eq!(s.diameter(0.0), 10e-3);
        assert_eq!(s.diameter(-20.0), 0.5e-3);
    }

    #[test]
    fn surface_view_keeps_the_skin_and_drops_the_core() {
        let pos = [
            [0.0, 0.0, 0.05],
            [0.024, 0.0, 0.05],
            [0.0, 0.0, 0.001],
            [-0.024, 0.0, 0.05],
            [0.0, 0.0, 0.099],
        ];
        let r = [1e-3; 5];
        assert_eq!(select(&ParticleView::default(), &pos, &r), vec![1, 2, 3, 4]);
        assert_eq!(select(&ParticleView::Stride(2), &pos, &r), vec![0, 2, 4]);
        assert_eq!(
            select(&ParticleView::Indices(vec![4, 9]), &pos, &r),
            vec![4]
        );
    }
}
