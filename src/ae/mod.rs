//! # The DEM-AE model: microcracks → acoustic-emission events
//!
//! After the paper's section 2.2 (eqs. 8–11, Figs. 3–5), itself after Hazzard & Young (2002,
//! "Moment tensors and micromechanical models", Tectonophysics 356, 181–197):
//!
//! * the two particles of a broken bond are the crack's **source particles**;
//! * the **moment tensor** of an event is `M_ij = Σ ΔF_i L_j` over all interactions of its source
//!   particles, `ΔF` the change of the force since just before the crack, `L` the arm from the
//!   event centre ([`moment`], sign convention there);
//! * `M0 = sqrt(Σ λ²/2)` (eq. 10), `Mw = (2/3) log10 M0 − 6` (eq. 11; Hanks–Kanamori's constant is
//!   6.07, settable);
//! * cracks close in **space and time** (and mechanically linked) form one event ([`cluster`]);
//! * each event's tensor is the one at the step of largest `M0` within the event's duration and
//!   is split into ISO, DC and CLVD parts ([`mod@decompose`]);
//! * [`stats`] gives the data of the paper's Figs. 9, 16 and 17 and a b-value (the plots and the
//!   CSV files are drawn and written by `crate::output::ae_plots` and `crate::output::ae_files`:
//!   this module writes no files).
//!
//! The module is an observer: it reads the engine through the [`ForceProbe`] trait and never
//! changes it. Use:
//!
//! ```no_run
//! # use demae::ae::*;
//! # fn run(probe: &impl ForceProbe, steps: &[(Vec<demae::engine::Crack>, f64)]) -> Result<(), AeError> {
//! let config = AeConfig::new(ShearWaveSpeed::Elastic { young_pa: 21.34e9, poisson: 0.21, density_kg_m3: 2400.0 });
//! let mut monitor = AeMonitor::new(config)?;
//! for (new_cracks, axial_strain) in steps {
//!     // ... engine.step() ...
//!     monitor.on_step(probe, new_cracks, *axial_strain);
//! }
//! let catalogue = monitor.finish();
//! let csv = demae::output::ae_files::events_csv(&catalogue);
//! # let _ = csv;
//! # Ok(()) }
//! ```

//! ## What the engine must provide ([`ForceProbe`])
//!
//! * `interactions(p)` and `interactions_prev(p)` in O(number of interactions of p) (e.g. a CSR
//!   slice), without scanning all contacts: the monitor asks only for source particles;
//! * `interactions_prev` = the forces at the end of the step before the last one. The engine must
//!   keep one previous snapshot of the forces of (at least) the particles it asks about, including
//!   the bond that broke in the last step;
//! * equal and opposite forces on the two particles of an interaction (Newton's third law).
//!
//! ## Defaults and why
//!
//! * crack speed = 0.5 vs (Hazzard & Young 2002; the paper's "two times as fast" is read as a slip,
//!   see [`config::DEFAULT_CRACK_SPEED_FRACTION`]);
//! * `Mw` constant 6.0 (the paper's eq. 11; Hanks–Kanamori 6.07 available);
//! * zone radius = diameter of the larger source particle (the paper, section 2.2.1);
//! * a crack fitting two open events joins the earliest ([`cluster`]);
//! * contacts between two source particles are internal and skipped ([`cluster`]);
//! * b-value: Mc by maximum curvature, ΔM = 0.1, Shi & Bolt (1982) error ([`stats`]).
//!
//! ## Cost
//!
//! Idle steps (no open event, no crack) cost two comparisons and no probe query. Each open event
//! costs per step one `interactions` query and a sort of ~10 entries per source particle (2 for a
//! one-crack event). With, say, 100 open events of 3 source particles, that is ~3,000 interaction
//! reads per step, against ~10⁵ contact evaluations of a DEM step of 12,000 spheres: a few %.
//! Steady-state steps allocate nothing (tested in `tests/ae_alloc.rs`).

pub mod catalogue;
pub mod cluster;
pub mod config;
pub mod decompose;
pub mod engine_probe;
pub mod moment;
pub mod monitor;
pub mod probe;
pub mod stats;

pub use catalogue::{AeCatalogue, AeEvent};
pub use config::{AeConfig, AeError, ShearWaveSpeed};
pub use decompose::{decompose, decompose_eigenvalues, Decomposition};
pub use moment::{moment_magnitude, MomentTensor, TensorComponents};
pub use monitor::{AeMonitor, AeMonitorState};
pub use probe::{ForceProbe, Interaction, InteractionKey};
