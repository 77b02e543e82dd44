//! One bond broken by the real engine, seen through the real AE probe (`impl ForceProbe for
//! Engine`), not the mock: the tensile break must come out as one event with a positive
//! isotropic part and a scalar moment of the order of the bond force times its lever arm.
//!
//! # Set-up
//!
//! A column of four spheres of radius R = 1 mm along z, touching, bonded 0–1, 1–2, 2–3 (λ̄ = 1).
//! Bond 1–2 has a tensile strength σ_c/10 (set on the bond after `Bond::new`), the others 1000 σ_c.
//! Sphere 0 is held still, sphere 3 pulled up slowly (velocity-controlled); spheres 1 and 2 are
//! free, with the engine's default local damping α = 0.7. Once the weak bond breaks the pull
//! stops and the run goes on until the AE event's duration has passed. The monitor is driven
//! exactly as the run layer does (`monitor.on_step(&engine, engine.cracks(), strain)` after every
//! step, `src/run/observers.rs`).
//!
//! # Expected event, by hand
//!
//! Sign convention (`src/ae/moment.rs`): M_ij = −Σ_p Σ_c ΔF_i^(on p) L_j, the equivalent body
//! forces the source exerts on the medium, so a tensile opening (source pushing its surroundings
//! outwards) has a positive trace.
//! The source particles are 1 and 2 (their mutual bond is internal and skipped). Just before the
//! break the column carries the tension F = |F̄n| of the weak bond: bond 0–1 pulls sphere 1 down
//! with F and bond 2–3 pulls sphere 2 up with F. After the break both relax: ΔF on sphere 1 is
//! +F·ẑ at the 0–1 bond point, arm L = −2R·ẑ from the crack (sphere 1's centre is R below the crack,
//! its bond point another R); ΔF on sphere 2 is −F·ẑ at arm +2R·ẑ. So at full release
//! M_zz = −[(+F)(−2R) + (−F)(+2R)] = 4RF, every other component 0: trace 4RF > 0, and
//! M0 = √(Σλ²/2) = 4RF/√2 = √2·F·(2R). The lever arm is 2R: the paper's M_ij = Σ ΔF_i L_j pairs
//! the two equal and opposite force changes, which sit 2R from the crack on either side (4R
//! apart), but measured as a dipole of force F the natural arm is the distance between the
//! source particles' centres, 2R, and the tensor's norm convention adds the √2.
//! The event's tensor is the one of largest M0 over its duration (2R/(0.5 v_s) ≈ 2 µs here). The
//! released spheres swing past their new rest positions (with α = 0.7 a free swing overshoots by
//! √((1 − α)/(1 + α)) ≈ 0.42 of the release), so the peak can reach ≈ 1.42 × full release, i.e.
//! M0 ≈ 2.0·F·2R; measured: 2.03·F·2R (printed). The test asserts M0 within a factor 3 of F·2R,
//! and the tensor's shape tightly: M_zz alone, positive, and then M0 = M_zz/√2.
mod common;
use common::*;
use demae::ae::{AeConfig, AeMonitor, ShearWaveSpeed};
use demae::engine::*;

const R: f64 = 1.0e-3;

#[test]
fn one_tensile_break_through_the_real_probe_gives_one_explosive_event() {
    let mut p = Particles::new();
    for k in 0..4 {
        p.add_sphere(Vec3::new(0.0, 0.0, 2.0 * R * k as f64), R, T2.rho);
    }
    let model = bond_model();
    let strong = 1e3 * T2.sigma_c;
    let mut bonds: Vec<Bond> = (0..3)
        .map(|k| Bond::new(k, k + 1, R, R, &model, strong, strong))
        .collect();
    let weak = 1;
    bonds[weak].sigma_c = T2.sigma_c / 10.0;
    p.fixed[0] = true;
    p.fixed[3] = true;
    let v = 1e-3; // m/s: ~1e-6 of the wave speed
    p.vel[3] = Vec3::new(0.0, 0.0, v);
    let mut cfg = EngineConfig::new(contact_model(0.5));
    cfg.threads = Some(1);
    let mut e = Engine::new(p, bonds, vec![], cfg).unwrap();
    let height = 6.0 * R;
    let z3 = e.particles.pos[3].z;

    let ae = AeConfig::new(ShearWaveSpeed::Elastic {
        young_pa: 21.34e9,
        poisson: 0.21,
        density_kg_m3: 2400.0,
    });
    let mut monitor = AeMonitor::new(ae).unwrap();
    let mut cracks = Vec::new();
    let mut f_break = 0.0;
    let mut after = None;
    for s in 0..100_000u64 {
        e.step().unwrap();
        let strain = (e.particles.pos[3].z - z3) / height;
        monitor.on_step(&e, e.cracks(), strain);
        if let Some(c) = e.cracks().first().copied() {
            cracks.extend_from_slice(e.cracks());
            f_break = c.force.norm();
            e.particles.vel[3] = Vec3::zeros();
            after = Some(s);
        }
        if let Some(b) = after {
            if s > b + 400 {
                break;
            }
        }
    }
    assert!(after.is_some(), "the weak bond never broke");
    assert_eq!(cracks.len(), 1, "exactly one bond must break");
    let c = cracks[0];
    assert_eq!(c.bond as usize, weak);
    assert_eq!(c.kind, CrackKind::Tensile);
    assert_eq!(c.particles, [1, 2]);
    // the weak bond broke at its strength: F = σ_c/10 · πR² (within one step's increment)
    let f_expected = T2.sigma_c / 10.0 * std::f64::consts::PI * R * R;
    assert!((f_break / f_expected - 1.0).abs() < 1e-3, "F = {f_break}");

    let cat = monitor.finish();
    assert_eq!(cat.events.len(), 1);
    let ev = &cat.events[0];
    assert!(!ev.truncated);
    assert_eq!((ev.n_tensile, ev.n_shear, ev.n_source_particles), (1, 0, 2));
    let t = &ev.tensor;
    let trace = t.m_xx + t.m_yy + t.m_zz;
    let lever = 2.0 * R;
    println!(
        "F = {f_break:.4} N, F·2R = {:.4e} N·m, M0 = {:.4e} N·m (ratio {:.3}), trace = {trace:.4e}, \
         M = [{:.3e} {:.3e} {:.3e}; {:.3e} {:.3e} {:.3e}], steps evaluated {}",
        f_break * lever,
        ev.m0,
        ev.m0 / (f_break * lever),
        t.m_xx,
        t.m_yy,
        t.m_zz,
        t.m_xy,
        t.m_xz,
        t.m_yz,
        ev.steps_evaluated
    );
    assert!(trace > 0.0, "a tensile opening must have a positive trace");
    let ratio = ev.m0 / (f_break * lever);
    assert!((1.0 / 3.0..3.0).contains(&ratio), "M0/(F·2R) = {ratio}");
    // the tensor is a uniaxial dipole along the column: M_zz alone (to round-off)
    let off = t.m_xx.abs() + t.m_yy.abs() + t.m_xy.abs() + t.m_xz.abs() + t.m_yz.abs();
    assert!(off < 1e-9 * t.m_zz, "off-axis components {off:e}");
    // and then M0 = M_zz/√2 exactly
    assert!((ev.m0 / (t.m_zz / 2f64.sqrt()) - 1.0).abs() < 1e-12);
}
