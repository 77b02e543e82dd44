//! The catalogue of AE events a run produces (its files: `crate::output::ae_files`).

use super::decompose::Decomposition;
use super::moment::TensorComponents;
use serde::{Deserialize, Serialize};

/// One AE event: one or more microcracks that the same-event rule grouped together.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AeEvent {
    /// Event id, in order of the event's first crack (0-based).
    pub id: u64,
    /// Time of the first crack \[s\].
    pub start_time: f64,
    /// End of the event's duration \[s\] (max over its cracks of crack time + crack duration).
    pub end_time: f64,
    /// Time of the step at which the scalar moment was largest \[s\].
    pub peak_time: f64,
    /// Axial strain when the event started, as passed by the caller \[-\].
    pub axial_strain_start: f64,
    /// Geometric centre of the event's cracks \[m\].
    pub centre: [f64; 3],
    /// Ids of the event's cracks (their order of arrival at the monitor, 0-based).
    pub crack_ids: Vec<u32>,
    pub n_tensile: u32,
    pub n_shear: u32,
    /// Number of distinct source particles.
    pub n_source_particles: u32,
    /// Scalar moment of the event's tensor, `sqrt(Σ λ²/2)` \[N·m\].
    pub m0: f64,
    /// Moment magnitude `(2/3) log10(M0) − c` (−∞ if M0 = 0): the physical, 3D value.
    pub mw: f64,
    /// Mean diameter of the source particles \[m\].
    pub source_diameter_m: f64,
    /// The magnitude a unit-thickness 2D model would give the same event
    /// ([`super::moment::moment_magnitude_2d`]): for comparison with 2D-PFC studies only.
    pub mw_2d: f64,
    /// Source particles measured from later than the event's start ([`super::cluster`]).
    pub late_baselines: u32,
    /// The moment tensor at the step of largest M0 \[N·m\].
    pub tensor: TensorComponents,
    /// Its eigenvalues, decreasing \[N·m\].
    pub eigenvalues: [f64; 3],
    /// ISO / DC / CLVD percentages (Vavryčuk 2015).
    pub decomposition: Decomposition,
    /// Number of steps over which the moment tensor was evaluated.
    pub steps_evaluated: u32,
    /// True when the run ended (`finish`) before the event's duration did.
    pub truncated: bool,
}

impl AeEvent {
    pub fn n_cracks(&self) -> usize {
        self.crack_ids.len()
    }
}

/// Everything the AE monitor produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AeCatalogue {
    /// Events sorted by id (= by start time).
    pub events: Vec<AeEvent>,
    /// Event id of each crack, indexed by crack id.
    pub crack_event: Vec<u64>,
    /// Shear-wave speed used \[m/s\] and where it came from.
    pub shear_wave_speed: f64,
    pub shear_wave_source: String,
    /// Crack speed used for event durations \[m/s\] and its fraction of vs.
    pub crack_speed: f64,
    pub crack_speed_fraction: f64,
    /// Constant of `Mw = (2/3) log10 M0 − c`.
    pub mw_constant: f64,
    /// Cracks that fitted more than one open event (they joined the earliest).
    pub ambiguous_cracks: u32,
    /// The same-event rule the events were grouped by.
    pub same_event_rule: super::config::SameEventRule,
}

impl AeCatalogue {
    /// Magnitudes of the events with a finite Mw (M0 > 0).
    pub fn magnitudes(&self) -> Vec<f64> {
        self.events
            .iter()
            .map(|e| e.mw)
            .filter(|m| m.is_finite())
            .collect()
    }
}
