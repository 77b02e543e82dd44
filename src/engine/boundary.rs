//! Boundaries the engine steps with the spheres: deformable or moving confinements with a state
//! of their own (the flexible membrane, [`super::membrane::Membrane`]).
//!
//! A boundary adds forces on the spheres into an engine-owned buffer and advances its own state by
//! one timestep; it also gives an upper bound of the stiffness it presents to each sphere, which the
//! engine's critical timestep adds to that of the bonds, contacts and walls.
//!
//! # When the engine steps a boundary
//!
//! Once in [`super::Engine::add_boundary`], and then at the end of every engine step, after the
//! particles have moved and the walls have advanced: each call computes the forces that the *next*
//! step applies, from the positions and walls that step starts from, and advances the boundary by
//! the timestep of the step just taken (a rebuild at the start of the next step may change the
//! timestep; the boundary sees the new one from the following call). Between steps, a boundary's
//! state is therefore the one the next step uses: what a procedure reads in `after_step`
//! (transmitted stress, enclosed volume) belongs to the forces about to be applied. A procedure that
//! moves particles or walls by hand between steps does so after those forces were computed.
//!
//! The engine calls [`Boundary::step`] inside its thread pool: a boundary may use rayon, and must
//! then keep its results the same for any number of threads.

use super::{Particles, Vec3, Wall};

/// A boundary stepped by the engine (see the module docs).
pub trait Boundary: Send + Sync + std::any::Any {
    /// Add the boundary's forces on the spheres [N] into `force` (one entry per particle; the engine
    /// zeroes it before the first boundary and sums all boundaries into it, in the order they were
    /// added) and advance the boundary's own state by `dt`. `walls` are the engine's walls in
    /// their current position (a membrane follows the platens).
    fn step(&mut self, particles: &Particles, walls: &[Wall], dt: f64, force: &mut [Vec3]);

    /// Upper bounds of the translational [N/m] and rotational [N·m/rad] stiffness the boundary
    /// presents to particle `i`, valid until the next neighbour-list rebuild: it must count every
    /// part of the boundary within `skin` of the sphere's surface, touching or not (as the engine
    /// counts walls), with the terms of the Gershgorin bound of [`super::Engine::critical_timestep`].
    /// Called for every particle, in parallel, at every rebuild and when a boundary is added.
    fn stiffness_bound(&self, i: usize, particles: &Particles, skin: f64) -> (f64, f64);

    fn as_any(&self) -> &dyn std::any::Any;
    fn as_any_mut(&mut self) -> &mut dyn std::any::Any;
}

/// Handle of a boundary added to an engine ([`super::Engine::add_boundary`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BoundaryId(pub(crate) usize);
