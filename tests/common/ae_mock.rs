//! An in-memory [`ForceProbe`] for the tests: particles, and two snapshots of their
//! interactions ("now" and "the step before").
//!
//! Typical use: set up particles and interactions, call [`MockProbe::step`] (the current snapshot
//! becomes the previous one and time advances), change forces / remove broken bonds, then call
//! the monitor's `on_step`.

use demae::ae::{ForceProbe, Interaction, InteractionKey};
use demae::engine::Vec3;
use std::cell::Cell;

/// A scripted engine stand-in.
#[derive(Clone, Debug, Default)]
pub struct MockProbe {
    time: f64,
    centres: Vec<Vec3>,
    radii: Vec<f64>,
    now: Vec<Vec<Interaction>>,
    prev: Vec<Vec<Interaction>>,
    queries: Cell<usize>,
}

impl MockProbe {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a particle and returns its index.
    pub fn add_particle(&mut self, centre: Vec3, radius: f64) -> u32 {
        self.centres.push(centre);
        self.radii.push(radius);
        self.now.push(Vec::new());
        self.prev.push(Vec::new());
        (self.centres.len() - 1) as u32
    }

    /// Sets the simulated time.
    pub fn set_time(&mut self, t: f64) {
        self.time = t;
    }

    /// Ends a step: the current interactions become the previous ones and time advances by `dt`.
    pub fn step(&mut self, dt: f64) {
        self.prev.clone_from(&self.now);
        self.time += dt;
    }

    /// Sets (inserts or replaces) an interaction between `a` and `b` in the current snapshot:
    /// `force_on_a` on `a` and, by Newton's third law, `-force_on_a` on `b`, both at `point`.
    pub fn set_pair(&mut self, key: InteractionKey, a: u32, b: u32, point: Vec3, force_on_a: Vec3) {
        self.set_one_sided(key, a, b, point, force_on_a);
        self.set_one_sided(key, b, a, point, -force_on_a);
    }

    /// Sets an interaction only on particle `p` (its partner's view is left alone).
    pub fn set_one_sided(
        &mut self,
        key: InteractionKey,
        p: u32,
        other: u32,
        point: Vec3,
        force: Vec3,
    ) {
        let list = &mut self.now[p as usize];
        let it = Interaction {
            key,
            other,
            point,
            force_on_particle: force,
        };
        match list.iter_mut().find(|i| i.key == key) {
            Some(slot) => *slot = it,
            None => list.push(it),
        }
    }

    /// Removes an interaction (e.g. a bond that broke) from the current snapshot of every particle.
    pub fn remove(&mut self, key: InteractionKey) {
        for list in &mut self.now {
            list.retain(|i| i.key != key);
        }
    }

    /// Makes both snapshots equal to the current one (a state at rest before anything happens).
    pub fn settle(&mut self) {
        self.prev.clone_from(&self.now);
    }

    /// How many times `interactions` or `interactions_prev` has been called.
    pub fn query_count(&self) -> usize {
        self.queries.get()
    }
}

impl ForceProbe for MockProbe {
    fn time(&self) -> f64 {
        self.time
    }
    fn radius(&self, p: u32) -> f64 {
        self.radii[p as usize]
    }
    fn position(&self, p: u32) -> Vec3 {
        self.centres[p as usize]
    }
    fn interactions(&self, p: u32, out: &mut Vec<Interaction>) {
        self.queries.set(self.queries.get() + 1);
        out.clear();
        out.extend_from_slice(&self.now[p as usize]);
    }
    fn interactions_prev(&self, p: u32, out: &mut Vec<Interaction>) {
        self.queries.set(self.queries.get() + 1);
        out.clear();
        out.extend_from_slice(&self.prev[p as usize]);
    }
}
