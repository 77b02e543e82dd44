//! Shared set-ups for the tests: Table 2 material values (SI), the AE mock probe ([`ae_mock`]) and
//! the synthetic MCAP run ([`mcap_demo`]).
#![allow(dead_code)]

pub mod ae_mock;
pub mod mcap_demo;
use demae::engine::*;

pub const E_PARTICLE: f64 = 14.4e9;
pub const E_BOND: f64 = 14.4e9;
pub const RHO: f64 = 2800.0;
pub const KAPPA: f64 = 2.5;
pub const SIGMA_C: f64 = 14.7e6;
pub const COHESION: f64 = 9.2e6;

pub fn contact_model(mu: f64) -> ContactModel {
    ContactModel {
        modulus: E_PARTICLE,
        stiffness_ratio: KAPPA,
        friction: mu,
    }
}

pub fn bond_model() -> BondModel {
    BondModel {
        modulus: E_BOND,
        stiffness_ratio: KAPPA,
        radius_multiplier: 1.0,
        tensile_strength: (SIGMA_C, 0.0),
        cohesion: (COHESION, 0.0),
        friction_angle: None,
        moment_factor: 1.0,
    }
}

/// Two spheres of radius `r` on the x axis with centres `2r + gap` apart, bonded.
pub fn bonded_pair(r: f64, gap: f64, sigma_c: f64, cohesion: f64) -> (Particles, Vec<Bond>) {
    let mut p = Particles::new();
    p.add_sphere(Vec3::new(0.0, 0.0, 0.0), r, RHO);
    p.add_sphere(Vec3::new(2.0 * r + gap, 0.0, 0.0), r, RHO);
    let b = Bond::new(0, 1, r, r, &bond_model(), sigma_c, cohesion);
    (p, vec![b])
}

pub fn config(damping: f64, ts: Timestep) -> EngineConfig {
    let mut c = EngineConfig::new(contact_model(0.0));
    c.damping = damping;
    c.timestep = ts;
    c.threads = Some(1);
    c
}
