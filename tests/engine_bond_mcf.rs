//! The moment-contribution factor β̄ (PFC's `pb_mcf`) in the parallel-bond failure stresses
//! σ̄ = F̄n/Ā + β̄|M̄b|R̄/Ī and τ̄ = |F̄s|/Ā + β̄|M̄t|R̄/J̄, with known answers as in
//! `engine_bond_failure.rs`: a pair bent (or twisted) at a constant rate by velocity-controlled
//! spheres, whose moment grows by a fixed increment per step, so it breaks at the first step at
//! which the stress reaches the strength: the moment at failure lies in [M_c, M_c + one increment]
//! (plus 1e-12 relative for the round-off of the summed increments).
//!
//! * Pure bend, F̄n = 0: σ̄ = β̄·M·R̄/Ī = σ_c → M_break = σ_c·Ī/(β̄·R̄). With R̄ = R = 1 mm,
//!   Ī = πR⁴/4 = 7.854e-13 m⁴, σ_c = 14.7 MPa: 1.1545e-2 N·m at β̄ = 1, twice that (2.3091e-2 N·m)
//!   at β̄ = 0.5.
//! * Pure twist: τ̄ = β̄·M_t·R̄/J̄ = c̄ → M_t,break = c̄·J̄/(β̄·R̄), J̄ = πR⁴/2: 1.4451e-2 N·m at β̄ = 1,
//!   2.8903e-2 N·m at β̄ = 0.5.
//! * β̄ = 0: a pure bend never breaks the bond (σ̄ = F̄n/Ā = 0 whatever the moment); pulled while
//!   bent far past the β̄ = 1 strength, it breaks in tension at F̄n = σ_c·Ā exactly, as an unbent
//!   bond would.
mod common;
use common::*;
use demae::engine::*;
use std::f64::consts::PI;

const R: f64 = 1.0e-3;
const DT: f64 = 2.0e-8;

fn pair(beta: f64, sigma_c: f64, cohesion: f64) -> Engine {
    let mut model = bond_model();
    model.moment_factor = beta;
    let mut p = Particles::new();
    p.add_sphere(Vec3::zeros(), R, T2.rho);
    p.add_sphere(Vec3::new(2.0 * R, 0.0, 0.0), R, T2.rho);
    p.fixed = vec![true, true];
    let b = vec![Bond::new(0, 1, R, R, &model, sigma_c, cohesion)];
    assert_eq!(b[0].moment_factor, beta);
    Engine::new(p, b, vec![], config(0.0, Timestep::Fixed(DT))).unwrap()
}

fn run_to_crack(e: &mut Engine, max: u64) -> Crack {
    for _ in 0..max {
        e.step().unwrap();
        if let Some(c) = e.cracks().first() {
            return *c;
        }
    }
    panic!("no crack in {max} steps");
}

/// Bend at ±w about y until the bond breaks; returns the bending moment at failure and the
/// per-step increment.
fn bend_to_failure(beta: f64) -> (f64, f64, CrackKind) {
    let mut e = pair(beta, T2.sigma_c, 1e3 * T2.cohesion);
    let w = 10.0;
    e.particles.angvel[0] = Vec3::new(0.0, -w, 0.0);
    e.particles.angvel[1] = Vec3::new(0.0, w, 0.0);
    let c = run_to_crack(&mut e, 1_000_000);
    let mb = (c.moment - c.normal * c.moment.dot(&c.normal)).norm();
    let inc = e.bonds()[0].kn * e.bonds()[0].inertia() * 2.0 * w * DT;
    (mb, inc, c.kind)
}

fn twist_to_failure(beta: f64) -> (f64, f64, CrackKind) {
    let mut e = pair(beta, 1e3 * T2.sigma_c, T2.cohesion);
    let w = 20.0;
    e.particles.angvel[1] = Vec3::new(w, 0.0, 0.0);
    let c = run_to_crack(&mut e, 1_000_000);
    let mt = c.moment.dot(&c.normal).abs();
    let inc = e.bonds()[0].ks * e.bonds()[0].polar() * w * DT;
    (mt, inc, c.kind)
}

#[test]
fn half_moment_factor_doubles_the_breaking_bending_moment() {
    let i = PI * R.powi(4) / 4.0;
    for beta in [1.0, 0.5] {
        let (mb, inc, kind) = bend_to_failure(beta);
        let expected = T2.sigma_c * i / (beta * R);
        println!("β̄ = {beta}: M_b at failure {mb:.6e} N·m, expected σc·Ī/(β̄R̄) = {expected:.6e}");
        assert_eq!(kind, CrackKind::Tensile);
        assert!(
            mb >= expected * (1.0 - 1e-12),
            "Mb = {mb}, expected {expected}"
        );
        assert!(
            mb - inc < expected * (1.0 + 1e-12),
            "broke a step late: Mb = {mb}"
        );
    }
    let (m1, inc, _) = bend_to_failure(1.0);
    let (m05, _, _) = bend_to_failure(0.5);
    assert!(
        (m05 / m1 - 2.0).abs() < 2.0 * inc / m1,
        "ratio {}",
        m05 / m1
    );
}

#[test]
fn half_moment_factor_doubles_the_breaking_twisting_moment() {
    let j = PI * R.powi(4) / 2.0;
    for beta in [1.0, 0.5] {
        let (mt, inc, kind) = twist_to_failure(beta);
        let expected = T2.cohesion * j / (beta * R);
        println!("β̄ = {beta}: M_t at failure {mt:.6e} N·m, expected c̄·J̄/(β̄R̄) = {expected:.6e}");
        assert_eq!(kind, CrackKind::Shear);
        assert!(
            mt >= expected * (1.0 - 1e-12),
            "Mt = {mt}, expected {expected}"
        );
        assert!(
            mt - inc < expected * (1.0 + 1e-12),
            "broke a step late: Mt = {mt}"
        );
    }
}

#[test]
fn zero_moment_factor_bend_never_breaks_and_force_failure_is_unchanged() {
    let mut e = pair(0.0, T2.sigma_c, 1e3 * T2.cohesion);
    let w = 100.0;
    e.particles.angvel[0] = Vec3::new(0.0, -w, 0.0);
    e.particles.angvel[1] = Vec3::new(0.0, w, 0.0);
    // bend to 10× the β̄ = 1 breaking moment
    let m_break_1 = T2.sigma_c * PI * R.powi(4) / 4.0 / R;
    let inc = e.bonds()[0].kn * e.bonds()[0].inertia() * 2.0 * w * DT;
    let n = (10.0 * m_break_1 / inc).ceil() as u64;
    e.run(n).unwrap();
    assert_eq!(
        e.intact_bonds(),
        1,
        "β̄ = 0: a pure bend must not break the bond"
    );
    let mb = e.bonds()[0].mb.norm();
    assert!(mb > 9.99 * m_break_1, "Mb = {mb}");
    // hold the bend, pull: it breaks in tension at F̄n = σc·Ā, the moment not counting
    e.particles.angvel = vec![Vec3::zeros(); 2];
    let v = 0.02;
    e.particles.vel[1] = Vec3::new(v, 0.0, 0.0);
    let c = run_to_crack(&mut e, 1_000_000);
    let a = PI * R * R;
    let f = -c.force.dot(&c.normal);
    let finc = e.bonds()[0].kn * a * v * DT;
    println!(
        "β̄ = 0: bent to Mb = {mb:.4e} N·m (10× the β̄ = 1 strength), broke at F̄n = {f:.6e} N vs σc·Ā = {:.6e}",
        T2.sigma_c * a
    );
    assert_eq!(c.kind, CrackKind::Tensile);
    assert!(f >= T2.sigma_c * a * (1.0 - 1e-12), "F = {f}");
    assert!(
        f - finc < T2.sigma_c * a * (1.0 + 1e-12),
        "broke a step late: F = {f}"
    );
    assert!(
        (c.moment.norm() - mb).abs() < 1e-9 * mb,
        "the bend was held"
    );
}

/// The scene key `bond.moment_factor`: 1 when absent, read when given, refused outside [0, 1],
/// and written out with the bond model.
#[test]
fn scene_reads_validates_and_writes_the_moment_factor() {
    use demae::scene::Scene;
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/specimens/argillaceous-sandstone-table2.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains("\nmoment_factor = 1.0 "));
    let with = |v: &str| text.replace("\nmoment_factor = 1.0 ", &format!("\nmoment_factor = {v} "));
    assert_eq!(
        Scene::from_toml(&text, path).unwrap().bond.moment_factor,
        1.0
    );
    let s = Scene::from_toml(&with("0.5"), path).unwrap();
    assert_eq!(s.bond.moment_factor, 0.5);
    assert_eq!(
        Scene::from_toml(&with("0.0"), path)
            .unwrap()
            .bond
            .moment_factor,
        0.0
    );
    for bad in ["1.5", "-0.1"] {
        let err = Scene::from_toml(&with(bad), path).unwrap_err().to_string();
        assert!(err.contains("bond.moment_factor"), "{err}");
    }
    let json = serde_json::to_string(&s.bond).unwrap();
    assert!(json.contains("\"moment_factor\":0.5"), "{json}");
}
