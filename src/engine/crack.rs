//! Microcracks: the record of one broken parallel bond.

use super::Vec3;
use serde::Serialize;

/// How a parallel bond failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CrackKind {
    /// σ = F̄n/Ā + |M̄b|R̄/Ī reached the tensile strength σ_c.
    Tensile,
    /// τ = |F̄s|/Ā + |M̄t|R̄/J̄ reached the shear strength τ_c.
    Shear,
}

impl CrackKind {
    pub fn as_str(self) -> &'static str {
        match self {
            CrackKind::Tensile => "tensile",
            CrackKind::Shear => "shear",
        }
    }
}

/// One microcrack: a parallel bond that broke during a step.
///
/// Forces and moments are the bond's values in the step it broke (the values that exceeded its
/// strength), acting on particle `particles[1]`; the bond carries nothing afterwards, so these are
/// the forces it released.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Crack {
    /// Simulated time at the end of the step in which the bond broke [s].
    pub time: f64,
    /// Index of that step (0 for the first step).
    pub step: u64,
    /// The bond's contact point [m], midway across the gap (or overlap) between the two spheres.
    pub position: Vec3,
    /// Unit normal of the bond, from `particles[0]` towards `particles[1]`.
    pub normal: Vec3,
    /// Parallel-bond radius R̄ [m].
    pub bond_radius: f64,
    pub kind: CrackKind,
    /// The two bonded particles (the AE model's source particles).
    pub particles: [u32; 2],
    /// Index of the bond in the engine's bond list.
    pub bond: u32,
    /// Bond force on `particles[1]` when it broke [N] (normal and shear parts together).
    pub force: Vec3,
    /// Bond moment on `particles[1]` when it broke [N·m] (twisting and bending together).
    pub moment: Vec3,
}
