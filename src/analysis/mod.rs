//! Analysis of finished runs: numbers computed from the results of several tests, which the
//! output layer reports ([`crate::output::report`]). It reads plain numbers and writes no files.
//!
//! * [`envelope`]: the strength envelope, a least-squares line through the peaks of tests at
//!   several confining pressures, and the friction angle and cohesion from it (the paper's
//!   eqs. 12–13), fitted both on q against σ3 (as the paper did) and on σ1 against σ3 (the
//!   Mohr–Coulomb line those equations are written for).

pub mod envelope;
