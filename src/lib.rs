//! # demae: DEM triaxial tests of bonded-particle rock cores, with acoustic emission
//!
//! The data flows one way:
//! scene → specimen → engine → procedure → observers → results → sensor layer → analysis and output.
//!
//! * [`engine`] is mechanics only: spheres, linear contacts with Coulomb friction, 3D parallel bonds
//!   (Potyondy & Cundall 2004) that break into [`engine::Crack`]s, local non-viscous damping,
//!   explicit central-difference integration, Verlet neighbour lists fed by a cell grid,
//!   rayon parallelism that is bit-for-bit independent of the thread count.
//! * The engine knows nothing of AE, sensors or files; observers read it through its query API.
//! * [`run`] assembles a run from a validated [`scene::Scene`]: the specimen, the procedure
//!   ([`procedure`]), exactly the observers the scene names (the AE model of [`ae`], the MCAP
//!   writer), the sensor layer ([`sensors`]) on the AE catalogue, and hands the results to
//!   [`output`], which writes every file. The `demae` command only parses flags and prints.
//!
//! Units are SI everywhere inside the library. Scene files use mm, MPa and GPa, with the unit in the
//! key name; conversion happens once, where the scene is read.

pub mod ae;
pub mod analysis;
pub mod calibrate;
pub mod engine;
pub mod hash;
pub mod output;
pub mod procedure;
pub mod run;
pub mod scene;
pub mod sensors;
pub mod specimen;
pub mod tradeoff;
pub mod units;
