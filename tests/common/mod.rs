//! Shared set-ups for the engine tests. The material values are the paper's Table 2 as the
//! specimen file holds them (`specimens/argillaceous-sandstone-table2.toml`, read once): they exist in
//! one place.
#![allow(dead_code)]
use demae::engine::*;
use std::sync::LazyLock;

pub mod ae_mock;
pub mod mcap_demo;

/// Table 2 of the paper, SI, from the specimen file.
pub struct Table2 {
    pub e_particle: f64,
    pub e_bond: f64,
    pub rho: f64,
    pub kappa: f64,
    pub sigma_c: f64,
    pub cohesion: f64,
    pub scene: demae::scene::Scene,
}

pub static T2: LazyLock<Table2> = LazyLock::new(|| {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/specimens/argillaceous-sandstone-table2.toml"
    );
    let scene = demae::scene::Scene::from_file(path.as_ref()).expect("the specimen file");
    Table2 {
        e_particle: scene.contact.modulus,
        e_bond: scene.bond.modulus,
        rho: scene.density,
        kappa: scene.contact.stiffness_ratio,
        sigma_c: scene.bond.tensile_strength.0,
        cohesion: scene.bond.cohesion.0,
        scene,
    }
});

pub fn contact_model(mu: f64) -> ContactModel {
    ContactModel {
        modulus: T2.e_particle,
        stiffness_ratio: T2.kappa,
        friction: mu,
    }
}

pub fn bond_model() -> BondModel {
    BondModel {
        modulus: T2.e_bond,
        stiffness_ratio: T2.kappa,
        radius_multiplier: 1.0,
        tensile_strength: (T2.sigma_c, 0.0),
        cohesion: (T2.cohesion, 0.0),
        friction_angle: None,
        moment_factor: 1.0,
    }
}

/// Two spheres of radius `r` on the x axis with centres `2r + gap` apart, bonded.
pub fn bonded_pair(r: f64, gap: f64, sigma_c: f64, cohesion: f64) -> (Particles, Vec<Bond>) {
    let mut p = Particles::new();
    p.add_sphere(Vec3::new(0.0, 0.0, 0.0), r, T2.rho);
    p.add_sphere(Vec3::new(2.0 * r + gap, 0.0, 0.0), r, T2.rho);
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

/// The Table 2 specimen file's text made small for the run tests: φ24×40 mm, R_min 1.5 mm
/// (~250 spheres); each test makes its own further changes to it.
pub fn small_specimen_text() -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/specimens/argillaceous-sandstone-table2.toml"
    );
    std::fs::read_to_string(path)
        .expect("the specimen file")
        .replace("diameter_mm = 50.0", "diameter_mm = 24.0")
        .replace("height_mm = 100.0", "height_mm = 40.0")
        .replace("radius_min_mm = 1.0 ", "radius_min_mm = 1.5 ")
}
