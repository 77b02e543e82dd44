//! An empty membrane under an internal overpressure (no spheres): the thin-cylinder answer.
//!
//! The ends are held at their z by the platens (axial strain 0) and free radially, so with the
//! plane-stress law σ = Y/(1−ν²)·(ε₁ + ν·ε₂) the hoop strain is ε_θ = (1−ν²)·p·R/(Y·t) (not p·R/(Y·t):
//! the axial stress ν·σ_θ is carried by the platens). For the membrane's Saint-Venant–Kirchhoff law
//! with the pressure on the current geometry the exact stretch is λ = √(1 + 2·ε_θ).

use demae::engine::membrane::{Membrane, MembraneSpec};
use demae::engine::Particles;

/// One membrane step without an engine; its forces on the spheres go into `p.ext_force`.
fn step_alone(m: &mut Membrane, p: &mut Particles, dt: f64, zb: f64, zt: f64) {
    let mut f = std::mem::take(&mut p.ext_force);
    f.iter_mut().for_each(|x| *x = demae::engine::Vec3::zeros());
    m.step_with(p, dt, zb, zt, &mut f);
    p.ext_force = f;
}

fn spec(p: f64) -> MembraneSpec {
    MembraneSpec {
        radius: 0.025,
        pressure: p,
        edge_length: 4.0e-3,
        contact_modulus: 1.0, // no spheres: keep the node masses set by the rubber alone
        ..MembraneSpec::default()
    }
}

/// Step until the mean radius changes by less than 1e-9 relative over 200 steps.
fn settle(m: &mut Membrane, zb: f64, zt: f64) -> f64 {
    let mut parts = Particles::new();
    let mut last = m.mean_radius();
    for k in 1..=200_000 {
        step_alone(m, &mut parts, 1e-6, zb, zt);
        if k % 200 == 0 {
            let r = m.mean_radius();
            if ((r - last) / r).abs() < 1e-9 {
                return r;
            }
            last = r;
        }
    }
    panic!("membrane did not settle");
}

#[test]
fn hoop_strain_matches_thin_cylinder_under_internal_pressure() {
    let s0 = MembraneSpec::default();
    let r_spec = 0.025;
    // p such that ε_θ ≈ 0.2 %: small strain, where the linear formula holds to ε/2 = 0.1 %
    let eps_target = 0.002;
    let p_in = eps_target * s0.modulus * s0.thickness / ((1.0 - s0.poisson.powi(2)) * r_spec);
    let mut m = Membrane::new(&spec(-p_in), 0.0, 0.02).unwrap();
    // the nodes start on the circumscribed circle of the facets
    let r0 = m.mean_radius();
    let r = settle(&mut m, 0.0, 0.02);
    let eps = r / r0 - 1.0;
    let eps_lin = (1.0 - s0.poisson.powi(2)) * p_in * r0 / (s0.modulus * s0.thickness);
    let lambda_exact = (1.0 + 2.0 * eps_lin).sqrt();
    // Against the model's own exact solution: the CST mesh reproduces a uniform strain exactly,
    // so what remains is the faceting: with the rings staggered, the facets' pressure load acts at
    // the apothem R·cos(π/n) while the strain is read at the nodes, which lowers the strain by
    // 1 − cos(π/n) ≈ (π/n)²/2 (0.32 % for the n = 39 nodes around here; measured: the same to 1e-5).
    let (n, _) = m.grid_size();
    let facet = (std::f64::consts::PI / n as f64).powi(2) / 2.0;
    let rel = (eps / (lambda_exact - 1.0) - 1.0).abs();
    assert!(
        rel < facet + 1e-4,
        "strain off the exact solution by {rel:.3e} (faceting {facet:.3e})"
    );
    // Against the small-strain textbook value: differs by the geometric nonlinearity ε/2 ≈ 0.1 %;
    // 1 % covers it with margin.
    assert!(
        (eps / eps_lin - 1.0).abs() < 0.01,
        "hoop strain {eps:.6e}, thin-cylinder (1-ν²)pR/(Et) = {eps_lin:.6e}"
    );
    // the volume follows the radius: a uniform radial stretch scales it by (r/r0)²; 1e-4 is the
    // non-uniformity of the settled shape (the end rings, half fans) with margin
    let v0 = Membrane::new(&spec(0.0), 0.0, 0.02)
        .unwrap()
        .enclosed_volume();
    let vr = m.enclosed_volume() / v0;
    assert!(
        (vr / (r / r0).powi(2) - 1.0).abs() < 1e-4,
        "V/V0 = {vr}, (r/r0)² = {}",
        (r / r0).powi(2)
    );
}

#[test]
fn deterministic() {
    let run = || {
        let mut m = Membrane::new(&spec(-50.0), 0.0, 0.02).unwrap();
        let mut parts = Particles::new();
        for _ in 0..500 {
            step_alone(&mut m, &mut parts, 1e-6, 0.0, 0.02);
        }
        m.vertices().to_vec()
    };
    assert_eq!(run(), run());
}
