//! Typed physical quantities that cross layers. A value is held in SI inside its type and read in
//! the unit the reader needs, so a stress is never passed on as a bare number in MPa in one place
//! and Pa in the next.

use serde::{Deserialize, Serialize};

/// A stress or pressure, held in pascals.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Stress(f64);

impl Stress {
    pub const ZERO: Stress = Stress(0.0);
    pub fn from_pa(pa: f64) -> Stress {
        Stress(pa)
    }
    pub fn from_mpa(mpa: f64) -> Stress {
        Stress(mpa * 1e6)
    }
    pub fn pa(self) -> f64 {
        self.0
    }
    pub fn mpa(self) -> f64 {
        self.0 * 1e-6
    }
    pub fn is_zero(self) -> bool {
        self.0 == 0.0
    }
}

impl std::fmt::Display for Stress {
    /// In MPa, as rock mechanics writes it (`2 MPa`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} MPa", self.mpa())
    }
}
