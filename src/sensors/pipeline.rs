//! From a DEM (or any) event catalogue to located events: the function the triaxial run calls.

use super::array::SensorArray;
use super::locate::{LocateConfig, LocateError, LocateStatus, Locator};
use super::picks::{group_by_event, LocatedEvent};
use super::stats::{median, quantile};
use super::travel::{synthesize_hits, Hit, SourceEvent, SynthConfig, TravelError};
use std::collections::HashMap;
use thiserror::Error;

/// Which velocity the locator uses for each event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LocationVelocity {
    /// The constant `LocateConfig::vp_m_s`, as a lab AE system does (with a damage-dependent
    /// forward model this shows the bias of ignoring the velocity drop).
    Configured,
    /// The forward model's velocity at each event's crack density (the velocity is known).
    SameAsForward,
}

/// Errors of [`process_catalogue`].
#[derive(Debug, Error, PartialEq)]
pub enum PipelineError {
    #[error(transparent)]
    Travel(#[from] TravelError),
    #[error(transparent)]
    Locate(#[from] LocateError),
    #[error("event catalogue: field `id` = {0} appears more than once")]
    DuplicateEventId(u64),
}

/// What [`process_catalogue`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct CatalogueReport {
    /// Every (event, sensor) pair, recorded or not (written by
    /// `crate::output::sensor_files::save_catalogue_report`).
    pub hits: Vec<Hit>,
    /// One per input event, in catalogue order, with the distance to the DEM origin.
    pub located: Vec<LocatedEvent>,
    pub n_events: usize,
    /// Events with status [`LocateStatus::Located`].
    pub n_located: usize,
    /// n_located / n_events (0 for an empty catalogue).
    pub share_located: f64,
    /// Median of the location error over located events \[m\] (`None` if none located).
    pub error_median_m: Option<f64>,
    /// 90th percentile (type-7 quantile) of the location error over located events \[m\].
    pub error_p90_m: Option<f64>,
}

/// Make hits for a catalogue ([`synthesize_hits`]: straight rays, amplitude and threshold, pick
/// noise), locate each event from its recorded hits, and compare with the DEM origin.
pub fn process_catalogue(
    events: &[SourceEvent],
    array: &SensorArray,
    synth: &SynthConfig,
    locate: &LocateConfig,
    velocity: LocationVelocity,
) -> Result<CatalogueReport, PipelineError> {
    let mut ids = std::collections::HashSet::new();
    for ev in events {
        if !ids.insert(ev.id) {
            return Err(PipelineError::DuplicateEventId(ev.id));
        }
    }
    let hits = synthesize_hits(events, array, synth)?;
    let locator = Locator::new(*locate)?;
    let groups: HashMap<u64, Vec<Hit>> = group_by_event(&hits).into_iter().collect();
    let mut located = Vec::with_capacity(events.len());
    for ev in events {
        let vp = match velocity {
            LocationVelocity::Configured => locate.vp_m_s,
            LocationVelocity::SameAsForward => synth.velocity.vp_at(ev.crack_density),
        };
        let h = groups.get(&ev.id).map(Vec::as_slice).unwrap_or(&[]);
        let loc = locator.locate_hits_with_vp(h, array, vp);
        located.push(LocatedEvent::new(ev.id, loc, Some(ev.position)));
    }
    let errs: Vec<f64> = located
        .iter()
        .filter(|e| e.status() == LocateStatus::Located)
        .filter_map(|e| e.distance_to_origin_m)
        .collect();
    let n_events = events.len();
    let n_located = errs.len();
    Ok(CatalogueReport {
        hits,
        n_events,
        n_located,
        share_located: if n_events > 0 {
            n_located as f64 / n_events as f64
        } else {
            0.0
        },
        error_median_m: median(&errs),
        error_p90_m: quantile(&errs, 0.9),
        located,
    })
}
