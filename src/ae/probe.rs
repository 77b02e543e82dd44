//! The read-only view of the engine that the AE model needs.
//!
//! The AE monitor is an observer (the paper's "independent subprogram"): it reads particle
//! radii, positions and the forces of each particle's interactions through [`ForceProbe`] and
//! never changes the engine. The engine implements this trait; tests implement it with
//! a mock probe (`tests/common/ae_mock.rs`).

use crate::engine::Vec3;

/// Which interaction: a parallel bond (by index), a contact between two particles (i < j), a
/// wall (a platen, by index) or the boundaries (the membrane: their forces on a particle summed).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum InteractionKey {
    Bond(u32),
    Contact(u32, u32),
    Wall(u32),
    Boundary,
}

/// [`Interaction::other`] of a wall or boundary interaction.
pub const NOT_A_PARTICLE: u32 = u32::MAX;

/// One active interaction of a particle `p`, as seen from `p`.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct Interaction {
    /// Which bond or contact this is.
    pub key: InteractionKey,
    /// The other particle of the interaction ([`NOT_A_PARTICLE`] for a wall or boundary).
    pub other: u32,
    /// Contact point \[m\] (for a bond, its centre).
    pub point: Vec3,
    /// Force the interaction exerts on `p` \[N\].
    pub force_on_particle: Vec3,
}

/// What the AE monitor reads from the engine after each step.
pub trait ForceProbe {
    /// Simulated time now \[s\].
    fn time(&self) -> f64;
    /// Radius of particle `p` \[m\].
    fn radius(&self, p: u32) -> f64;
    /// Centre of particle `p` \[m\].
    fn position(&self, p: u32) -> Vec3;
    /// Every active interaction of particle p (intact bonds, touching contacts, walls and
    /// boundaries) with its contact point and the force it exerts on p, at the end of the last
    /// step. `out` is cleared first.
    fn interactions(&self, p: u32, out: &mut Vec<Interaction>);
    /// The same at the end of the step before the last one ("just before" the cracks of the last step).
    fn interactions_prev(&self, p: u32, out: &mut Vec<Interaction>);
}
