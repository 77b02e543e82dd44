//! Parallel-bond failure with known answers: a bonded pair pulled, sheared, twisted and bent at a
//! constant rate by velocity-controlled particles. The bond's load then grows by a fixed increment
//! per step, so it must break at the first step at which its stress reaches the strength: the
//! load at failure lies in [strength, strength + one increment]. The only other error is the
//! round-off of summing a few thousand increments (relative 1e-12 allowed).
mod common;
use approx::assert_relative_eq;
use common::*;
use demae::engine::*;
use std::f64::consts::PI;

const R: f64 = 1.0e-3;
const DT: f64 = 2.0e-8;

fn engine_with(p: Particles, b: Vec<Bond>) -> Engine {
    Engine::new(p, b, vec![], config(0.0, Timestep::Fixed(DT))).unwrap()
}

fn fix_all(p: &mut Particles) {
    for f in p.fixed.iter_mut() {
        *f = true;
    }
}

/// Step until the first crack; returns it and the number of steps.
fn run_to_crack(e: &mut Engine, max: u64) -> (Crack, u64) {
    for s in 0..max {
        e.step().unwrap();
        if let Some(c) = e.cracks().first() {
            return (*c, s + 1);
        }
    }
    panic!("no crack in {max} steps");
}

#[test]
fn pulled_pair_breaks_in_tension_at_sigma_c_times_area() {
    let (mut p, b) = bonded_pair(R, 0.0, T2.sigma_c, 1e3 * T2.cohesion);
    fix_all(&mut p);
    let v = 0.02;
    p.vel[1] = Vec3::new(v, 0.0, 0.0);
    let bond = b[0].clone();
    let mut e = engine_with(p, b);
    let (c, steps) = run_to_crack(&mut e, 1_000_000);
    let a = PI * R * R;
    let f = -c.force.dot(&c.normal); // tension positive
    let inc = bond.kn * a * v * DT;
    assert_eq!(c.kind, CrackKind::Tensile);
    assert!(
        f >= T2.sigma_c * a * (1.0 - 1e-12),
        "F = {f}, σc·A = {}",
        T2.sigma_c * a
    );
    assert!(
        f - inc < T2.sigma_c * a * (1.0 + 1e-12),
        "broke a step late: F = {f}"
    );
    // the step count agrees with the analytic displacement at failure
    let expected = (T2.sigma_c / (bond.kn * v * DT)).ceil() as u64;
    assert!(
        (steps as i64 - expected as i64).abs() <= 1,
        "{steps} vs {expected}"
    );
    // at the contact point: midway across the (now open) gap, on the axis
    let x1 = e.particles.pos[1].x - v * DT; // centre of particle 1 during the breaking step
    assert_relative_eq!(c.position.x, 0.5 * x1, epsilon = 1e-15);
    assert_relative_eq!(c.position.y, 0.0, epsilon = 1e-18);
    assert_relative_eq!(c.normal, Vec3::x(), epsilon = 1e-15);
    assert_eq!(c.particles, [0, 1]);
    assert_eq!(c.bond_radius, R);
    // after it breaks, the pair interacts through the contact model only: nothing in tension
    e.run(10).unwrap();
    assert_eq!(e.resultant(1).0, Vec3::zeros());
    assert!(e.cracks().is_empty());
}

#[test]
fn sheared_pair_breaks_in_shear_at_tau_c_times_area() {
    let (mut p, b) = bonded_pair(R, 0.0, 1e3 * T2.sigma_c, T2.cohesion);
    fix_all(&mut p);
    let v = 0.02;
    p.vel[1] = Vec3::new(0.0, v, 0.0);
    let bond = b[0].clone();
    let mut e = engine_with(p, b);
    let (c, _) = run_to_crack(&mut e, 1_000_000);
    let a = PI * R * R;
    let fs = (c.force - c.normal * c.force.dot(&c.normal)).norm();
    // the shear displacement per step is v·dt·cos(tilt) ≤ v·dt
    let inc = bond.ks * a * v * DT;
    assert_eq!(c.kind, CrackKind::Shear);
    assert!(fs >= T2.cohesion * a * (1.0 - 1e-12), "Fs = {fs}");
    assert!(
        fs - inc < T2.cohesion * a * (1.0 + 1e-12),
        "broke a step late: Fs = {fs}"
    );
    // the shear force opposes the motion of particle 1
    assert!(c.force.y < 0.0);
}

#[test]
fn compressed_bond_with_friction_angle_has_higher_shear_strength() {
    // τc = c − σ̄·tan φ̄ with σ̄ = F̄n/Ā < 0 in compression: the bond holds until |Fs|/A reaches it.
    let phi = 30f64.to_radians();
    let mut model = bond_model();
    model.friction_angle = Some(phi);
    let mut p = Particles::new();
    p.add_sphere(Vec3::zeros(), R, T2.rho);
    p.add_sphere(Vec3::new(2.0 * R, 0.0, 0.0), R, T2.rho);
    fix_all(&mut p);
    let b = vec![Bond::new(0, 1, R, R, &model, 1e3 * T2.sigma_c, T2.cohesion)];
    let mut e = engine_with(p, b);
    // compress by 1 µm (σ̄ = −k̄n·δ = −7.2 MPa), then shear
    let v = 0.02;
    e.particles.vel[1] = Vec3::new(-v, 0.0, 0.0);
    let n_comp = (1e-6 / (v * DT)).round() as u64;
    e.run(n_comp).unwrap();
    e.particles.vel[1] = Vec3::new(0.0, v, 0.0);
    let (c, _) = run_to_crack(&mut e, 1_000_000);
    let bond = &e.bonds()[0];
    let a = bond.area();
    let fnn = -c.force.dot(&c.normal);
    let sigma_n = fnn / a;
    assert!(
        sigma_n < -6e6,
        "bond should be in compression, σ̄ = {sigma_n}"
    );
    let tau_c = T2.cohesion - sigma_n * phi.tan();
    let fs = (c.force + c.normal * fnn).norm();
    let inc = bond.ks * a * v * DT;
    assert_eq!(c.kind, CrackKind::Shear);
    assert!(fs / a >= tau_c * (1.0 - 1e-12));
    assert!((fs - inc) / a < tau_c * (1.0 + 1e-9));
    assert!(
        fs / a > 1.4 * T2.cohesion,
        "the friction angle must raise the strength"
    );
}

#[test]
fn twisted_pair_breaks_at_the_torque_of_the_polar_term() {
    let (mut p, b) = bonded_pair(R, 0.0, 1e3 * T2.sigma_c, T2.cohesion);
    fix_all(&mut p);
    let w = 20.0; // rad/s about the bond axis
    p.angvel[1] = Vec3::new(w, 0.0, 0.0);
    let bond = b[0].clone();
    let mut e = engine_with(p, b);
    let (c, _) = run_to_crack(&mut e, 1_000_000);
    let j = PI * R.powi(4) / 2.0;
    let mt = c.moment.dot(&c.normal).abs();
    let expected = T2.cohesion * j / R; // τ = |Mt|·R̄/J reaches c̄
    let inc = bond.ks * j * w * DT;
    assert_eq!(c.kind, CrackKind::Shear);
    assert!(
        mt >= expected * (1.0 - 1e-12),
        "Mt = {mt}, expected {expected}"
    );
    assert!(mt - inc < expected * (1.0 + 1e-12));
    // a pure twist: no shear force, no bending moment
    assert!((c.force - c.normal * c.force.dot(&c.normal)).norm() < 1e-12 * mt / R);
}

#[test]
fn bent_pair_breaks_at_the_moment_of_the_bending_term() {
    // equal and opposite rotations about y: pure bending, no shear at the contact point
    let (mut p, b) = bonded_pair(R, 0.0, T2.sigma_c, 1e3 * T2.cohesion);
    fix_all(&mut p);
    let w = 10.0;
    p.angvel[0] = Vec3::new(0.0, -w, 0.0);
    p.angvel[1] = Vec3::new(0.0, w, 0.0);
    let bond = b[0].clone();
    let mut e = engine_with(p, b);
    let (c, _) = run_to_crack(&mut e, 1_000_000);
    let i = PI * R.powi(4) / 4.0;
    let mb = (c.moment - c.normal * c.moment.dot(&c.normal)).norm();
    let expected = T2.sigma_c * i / R; // σ = |Mb|·R̄/I reaches σc
    let inc = bond.kn * i * 2.0 * w * DT;
    assert_eq!(c.kind, CrackKind::Tensile);
    assert!(
        mb >= expected * (1.0 - 1e-12),
        "Mb = {mb}, expected {expected}"
    );
    assert!(mb - inc < expected * (1.0 + 1e-12));
    assert!(
        c.force.norm() < 1e-9 * mb / R,
        "pure bending carries no force"
    );
}

#[test]
fn strengths_are_drawn_per_bond_from_the_seed_and_stay_positive() {
    use demae::specimen::{bonding::install_bonds, pack::jittered_lattice};
    let p = jittered_lattice(6, 6, 6, 1e-3, 1.67, T2.rho, 0.05, 7);
    // the specimen file's distributions (Table 2: σc 14.7 ± 3.6 MPa, c 9.2 ± 2.4 MPa)
    let m = T2.scene.bond.clone();
    let (sc_mean, sc_std) = m.tensile_strength;
    let a = install_bonds(&p, &m, 0.8, 11);
    let b = install_bonds(&p, &m, 0.8, 11);
    let c = install_bonds(&p, &m, 0.8, 12);
    assert!(a.len() > 300);
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!(a.iter().all(|b| b.sigma_c > 0.0 && b.cohesion > 0.0));
    // sample mean within 4 standard errors of the mean (truncation at 0 is 4σ away: negligible)
    let n = a.len() as f64;
    let mean = a.iter().map(|b| b.sigma_c).sum::<f64>() / n;
    assert!(
        (mean - sc_mean).abs() < 4.0 * sc_std / n.sqrt(),
        "mean {mean}"
    );
}
