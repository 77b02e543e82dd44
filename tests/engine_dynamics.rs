//! Dynamics with known answers: vibration periods, collisions, friction, energy conservation.
mod common;
use common::*;
use demae::engine::*;
use std::f64::consts::PI;

const R: f64 = 1.0e-3;

/// Times at which `f` crosses zero going up, by linear interpolation between steps.
fn upward_crossings(e: &mut Engine, steps: u64, f: impl Fn(&Engine) -> f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut prev = f(e);
    let mut tprev = e.time();
    for _ in 0..steps {
        e.step().unwrap();
        let cur = f(e);
        if prev < 0.0 && cur >= 0.0 {
            out.push(tprev + (e.time() - tprev) * (-prev) / (cur - prev));
        }
        prev = cur;
        tprev = e.time();
    }
    out
}

/// Central differences turn ω into ω̃ with sin(ω̃·dt/2) = ω·dt/2 (phase error ≈ (ω·dt)²/24).
fn discrete_period(omega: f64, dt: f64) -> f64 {
    2.0 * PI * dt / (2.0 * (omega * dt / 2.0).asin())
}

/// A pair with a small gap (the contact never closes), no damping, no strength limit.
fn free_pair() -> (Particles, Vec<Bond>) {
    bonded_pair(R, 1e-5, 1e12, 1e12)
}

#[test]
fn axial_vibration_period_of_a_bonded_pair() {
    let (mut p, b) = free_pair();
    let k = b[0].kn * b[0].area();
    let m_eff = p.mass[0] * p.mass[1] / (p.mass[0] + p.mass[1]);
    let omega = (k / m_eff).sqrt();
    let dt = 0.02 / omega;
    p.vel[0] = Vec3::new(-0.01, 0.0, 0.0);
    p.vel[1] = Vec3::new(0.01, 0.0, 0.0);
    let mut e = Engine::new(p, b, vec![], config(0.0, Timestep::Fixed(dt))).unwrap();
    let x = upward_crossings(&mut e, (40.0 * PI / 0.02) as u64, |e| e.bonds()[0].fn_);
    assert!(x.len() >= 15);
    let measured = (x[x.len() - 1] - x[0]) / (x.len() - 1) as f64;
    let analytic = 2.0 * PI * (m_eff / k).sqrt();
    // against the discrete period, only the crossing interpolation error remains: it is
    // O((ω·dt)²) of a step per crossing, spread over ~19 periods: far below 1e-6 relative
    let disc = discrete_period(omega, dt);
    assert!(
        (measured - disc).abs() / disc < 1e-6,
        "{measured} vs {disc}"
    );
    // against the analytic period, the phase error (ω·dt)²/24 = 1.7e-5 of central differences
    assert!((measured - analytic).abs() / analytic < 0.02f64.powi(2) / 24.0 * 1.1 + 1e-6);
}

#[test]
fn bending_and_twisting_vibration_periods_of_a_bonded_pair() {
    for bending in [true, false] {
        let (mut p, b) = free_pair();
        let (k, axis) = if bending {
            (b[0].kn * b[0].inertia(), Vec3::y())
        } else {
            (b[0].ks * b[0].polar(), Vec3::x())
        };
        // antisymmetric rotation: the centres stay still, the contact point does not slide
        let i_eff = p.inertia[0] / 2.0;
        let omega = (k / i_eff).sqrt();
        let dt = 0.02 / omega;
        p.angvel[0] = -axis * 5.0;
        p.angvel[1] = axis * 5.0;
        let mut e = Engine::new(p, b, vec![], config(0.0, Timestep::Fixed(dt))).unwrap();
        let x = upward_crossings(&mut e, (40.0 * PI / 0.02) as u64, |e| {
            let b = &e.bonds()[0];
            if bending {
                b.mb.dot(&Vec3::y())
            } else {
                b.mt
            }
        });
        assert!(x.len() >= 15);
        let measured = (x[x.len() - 1] - x[0]) / (x.len() - 1) as f64;
        let disc = discrete_period(omega, dt);
        let analytic = 2.0 * PI * (i_eff / k).sqrt();
        assert!(
            (measured - disc).abs() / disc < 1e-6,
            "bending {bending}: {measured} vs {disc}"
        );
        assert!((measured - analytic).abs() / analytic < 0.02f64.powi(2) / 24.0 * 1.1 + 1e-6);
        // the centres did not move: the mode is pure
        assert!(e.particles.pos[1].y.abs() < 1e-15 && e.particles.pos[1].z.abs() < 1e-15);
    }
}

#[test]
fn head_on_collision_conserves_momentum_and_energy() {
    let mut p = Particles::new();
    p.add_sphere(Vec3::new(0.0, 0.0, 0.0), R, T2.rho);
    p.add_sphere(Vec3::new(2.6 * R, 0.0, 0.0), 1.4 * R, T2.rho);
    p.vel[0] = Vec3::new(0.5, 0.0, 0.0);
    p.vel[1] = Vec3::new(-0.3, 0.0, 0.0);
    let m = (p.mass[0], p.mass[1]);
    let mom0 = p.momentum();
    let ke0 = 0.5 * (m.0 * 0.25 + m.1 * 0.09);
    let cm = contact_model(0.5);
    let kn = cm.kn(R, 1.4 * R);
    let m_eff = m.0 * m.1 / (m.0 + m.1);
    let omega = (kn / m_eff).sqrt();
    let mut c = config(0.0, Timestep::Auto { safety: 0.5 });
    c.contact = cm;
    let mut e = Engine::new(p, vec![], vec![], c).unwrap();
    let wdt = omega * e.dt();
    // run until well apart again
    for _ in 0..20_000 {
        e.step().unwrap();
    }
    let p = &e.particles;
    assert!(p.vel[0].x < 0.0 && p.vel[1].x > 0.0, "they bounced");
    let mom = p.momentum();
    // momentum: each step adds +F·dt and −F·dt; the only error is the rounding of v += F·dt/m
    assert!(
        (mom - mom0).norm() <= 1e-14 * (m.0 * 0.5 + m.1 * 0.3),
        "{mom} vs {mom0}"
    );
    let ke = 0.5 * (m.0 * p.vel[0].norm_squared() + m.1 * p.vel[1].norm_squared());
    // energy: the contact opens and closes between steps; at each end the spring acts for a
    // whole step from an overlap of at most v·dt, an energy error of at most kn·(v·dt)², that is
    // 2(ω·dt)² of ½·m_eff·v²; both ends together: 4(ω·dt)²
    let rel = (ke - ke0).abs() / ke0;
    let bound = 4.0 * wdt * wdt;
    assert!(
        rel < bound,
        "KE {ke} vs {ke0}: relative {rel}, 4(ω·dt)² = {bound}"
    );
    // the books balance: kinetic + strain − work is what it was
    let en = e.energy();
    assert!((en.balance() - ke0).abs() / ke0 < bound);
    assert_eq!(en.dissipated_friction, 0.0, "head-on: no sliding");
}

#[test]
fn sliding_contact_dissipates_mu_fn_times_slip() {
    // a sphere pressed into a plane wall by a fixed overlap, dragged at constant velocity
    let mu = 0.4;
    let overlap = 1e-6;
    let v = 0.05;
    let mut p = Particles::new();
    p.add_sphere(Vec3::new(0.0, 0.0, R - overlap), R, T2.rho);
    p.fixed[0] = true;
    p.vel[0] = Vec3::new(v, 0.0, 0.0);
    let wall = Wall::plane(Vec3::zeros(), Vec3::z(), mu);
    let cm = contact_model(0.0);
    let mut c = config(0.0, Timestep::Fixed(1e-8));
    c.contact = cm;
    let mut e = Engine::new(p, vec![], vec![wall], c).unwrap();
    let kn = cm.kn_wall(R);
    let ks = kn / cm.stiffness_ratio;
    let fnm = kn * overlap;
    // elastic stage: the shear force builds up over μ·Fn/ks of travel
    let stick = mu * fnm / ks;
    let stick_steps = (stick / (v * 1e-8)).ceil() as u64 + 2;
    e.run(stick_steps).unwrap();
    let d0 = e.energy().dissipated_friction;
    let n = 10_000u64;
    e.run(n).unwrap();
    let d = e.energy().dissipated_friction - d0;
    let slip = v * 1e-8 * n as f64;
    // steady sliding: each step dissipates exactly μ·Fn·v·dt; only summation round-off remains
    assert!(
        (d - mu * fnm * slip).abs() < 1e-10 * d,
        "{d} vs {}",
        mu * fnm * slip
    );
    // the wall's friction force is μ·Fn against the motion
    let fw = e.walls()[0].force;
    assert!((fw.x - mu * fnm).abs() < 1e-12 * fnm, "wall feels {fw}");
    // the agent dragging the sphere did all that work, plus the stored shear energy
    let en = e.energy();
    let stored = fnm * fnm / (2.0 * kn) + (mu * fnm).powi(2) / (2.0 * ks);
    assert!((en.strain_contacts - stored).abs() < 1e-12 * stored);
    // the preset overlap's normal energy was never worked in; the rest was. While sticking, the
    // work −F·v·dt uses the end-of-step force, overestimating each step by ½·ks·(v·dt)²: over the
    // elastic travel `stick` that is ½·ks·v·dt·stick in all
    let worked = en.dissipated_friction + stored - fnm * fnm / (2.0 * kn);
    let bound = 0.5 * ks * v * 1e-8 * stick * 1.01 + 1e-12 * worked;
    assert!(
        (en.work_external - worked).abs() < bound,
        "W {} vs {worked} (bound {bound})",
        en.work_external
    );
}
