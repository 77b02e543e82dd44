//! The engine seen through [`ForceProbe`]: the AE layer depends on the engine, never the reverse.

use super::probe::{ForceProbe, Interaction, InteractionKey, NOT_A_PARTICLE};
use crate::engine::{Engine, Vec3};

fn collect(e: &Engine, p: u32, previous: bool, out: &mut Vec<Interaction>) {
    out.clear();
    e.for_each_interaction(
        p as usize,
        previous,
        |other, is_bond, index, point, force| {
            let key = if is_bond {
                InteractionKey::Bond(index)
            } else {
                InteractionKey::Contact(p.min(other), p.max(other))
            };
            out.push(Interaction {
                key,
                other,
                point,
                force_on_particle: force,
            });
        },
    );
    e.for_each_external(p as usize, previous, |wall, point, force| {
        out.push(Interaction {
            key: wall.map_or(InteractionKey::Boundary, InteractionKey::Wall),
            other: NOT_A_PARTICLE,
            point,
            force_on_particle: force,
        });
    });
}

impl ForceProbe for Engine {
    fn time(&self) -> f64 {
        Engine::time(self)
    }
    fn radius(&self, p: u32) -> f64 {
        self.particles.radius[p as usize]
    }
    fn position(&self, p: u32) -> Vec3 {
        self.particles.pos[p as usize]
    }
    fn interactions(&self, p: u32, out: &mut Vec<Interaction>) {
        collect(self, p, false, out)
    }
    fn interactions_prev(&self, p: u32, out: &mut Vec<Interaction>) {
        collect(self, p, true, out)
    }
}
