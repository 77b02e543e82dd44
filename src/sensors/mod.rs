//! # Sensor layer: synthetic AE arrivals and event location
//!
//! Works from an event catalogue and a sensor array only, so it runs the same on DEM events and on
//! picks exported by a lab AE system. It does not depend on the engine.
//!
//! * [`array`]: sensor arrays from TOML (`sensors/paper-six.toml`: the paper's six sensors),
//!   validated against the specimen ([`Specimen`]).
//! * [`travel`]: forward model. Arrival t = t0 + r/vp (straight rays, one velocity;
//!   [`vp_from_elastic`] from E, ν, ρ; optional crack-density velocity drop); amplitude in dB ref
//!   1 µV at the sensor from the far-field P wave of the event's moment tensor, its duration,
//!   spreading, Q, the sensor's orientation, sensitivity and full scale
//!   ([`travel::PhysicalAmplitude`]); record threshold; Gaussian pick noise from a seed.
//! * [`sensitivity`]: the sensitivity that makes synthetic amplitudes distributed as a lab's.
//! * [`locate`]: Geiger's method with Levenberg–Marquardt damping from grid-search starts, robust
//!   rejection of bad picks (Tukey IRLS, leave-one-out), a χ² consistency test, second-solution
//!   search, optional elliptical anisotropy; a quality status (located / ambiguous / poorly
//!   constrained / outside specimen / failed), RMS residual, covariance and the 95 % ellipsoid.
//! * [`velocity_fit`]: the velocity (isotropic or elliptical) fitted jointly from many events'
//!   picks, with its uncertainty, when the lab has no measurement.
//! * [`picks`]: picks CSV in (`event_id,sensor_id,arrival_s,amplitude_db`; `event_id` a
//!   non-negative integer, the `u64` event id used everywhere).
//! * [`known`]: known-source check (the array's resolution map).
//! * [`pipeline`]: [`process_catalogue`], catalogue → hits → located events with errors.
//!
//! The layer writes no files: `hits.csv`, `located.csv` and the resolution map's CSV and PNG are
//! written by `crate::output::sensor_files`; the `demae locate` command is `crate::cli::locate`.
//!
//! SI units inside (m, s, Pa, N·m); mm in files, with the unit in the key or column name.

pub mod array;
pub mod known;
pub mod locate;
pub mod picks;
pub mod pipeline;
pub mod sensitivity;
pub mod stats;
pub mod travel;
pub mod velocity_fit;

pub use array::{ArrayError, Sensor, SensorArray, Specimen};
pub use known::{grid_sources, resolution_map, KnownPoint, ResolutionMap};
pub use locate::{
    ErrorEllipsoid, Failure, LocateConfig, LocateError, LocateStatus, Location, Locator,
    Observation, RejectRule, RejectedPick, UnguardedPick,
};
pub use picks::{parse_picks, CsvError, LocatedEvent};
pub use pipeline::{process_catalogue, CatalogueReport, LocationVelocity, PipelineError};
pub use travel::{
    arrival_time, synthesize_hits, vp_from_elastic, Hit, PhysicalAmplitude, SourceEvent,
    SynthConfig, TravelError, VelocityModel,
};
pub use velocity_fit::{fit_velocity, FitModel, VelocityFit, VelocityFitError};
