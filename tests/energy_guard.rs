//! The energy balance's watch ([`EnergyGuard`], `EngineConfig::energy_guard`), on the bonded pair
//! of `engine_damping.rs`: sphere 0 held, sphere 1 oscillating along the bond with no damping, so
//! kinetic + bond strain − work is constant up to the scheme's error.
//!
//! * Undamped, ω·dt = 0.02: the books hold. The leap-frog scheme conserves a modified energy;
//!   the books' kinetic energy uses the mean of the two half-step velocities, which differs from
//!   the exact one by O((ω dt)²) of the energy (the mean of v(t ± dt/2) is v(t)·cos(ω dt/2)). So
//!   the drift stays below (ω dt)² = 4e-4 over a thousand cycles: it does not grow.
//! * Energy put in that no force did (sphere 1's speed raised by hand between two steps): the next
//!   step's drift is that energy over the energy in the system, as the books say; above the limit
//!   it stops the engine with `EngineError::EnergyBalance`, below it does not.
mod common;
use common::*;
use demae::engine::*;

const R: f64 = 1.0e-3;

/// An undamped oscillating bonded pair with the guard at `limit`; (engine, ω).
fn pair(limit: f64, w_dt: f64) -> (Engine, f64) {
    let (mut p, b) = bonded_pair(R, 0.1 * R, 1e6 * T2.sigma_c, 1e6 * T2.cohesion);
    p.fixed[0] = true;
    let k = std::f64::consts::PI * R * T2.e_bond / 2.0;
    let omega = (k / p.mass[1]).sqrt();
    p.vel[1] = Vec3::new(1e-8 * omega, 0.0, 0.0);
    let mut c = config(0.0, Timestep::Fixed(w_dt / omega));
    c.track_energy = true;
    c.energy_guard = Some(limit);
    (Engine::new(p, b, vec![], c).unwrap(), omega)
}

#[test]
fn the_books_of_an_undamped_oscillator_hold_within_the_schemes_error() {
    let w_dt = 0.02;
    let (mut e, _) = pair(0.05, w_dt);
    // a thousand cycles: 2π/ω·1000 = 1000·2π/w_dt steps
    let steps = (1000.0 * 2.0 * std::f64::consts::PI / w_dt) as u64;
    for _ in 0..steps {
        e.step().unwrap();
    }
    let d = e.energy_guard().drift_max;
    assert!(d > 0.0 && d < w_dt * w_dt, "drift {d:.3e}");
    // it does not grow: the last cycle's drift is as large as the first's
    let (mut e2, _) = pair(0.05, w_dt);
    for _ in 0..(2.0 * std::f64::consts::PI / w_dt) as u64 {
        e2.step().unwrap();
    }
    let first = e2.energy_guard().drift_max;
    assert!(
        d < 1.5 * first,
        "drift {d:.3e} after 1000 cycles, {first:.3e} after one"
    );
}

/// Raise sphere 1's speed by the factor `f` between two steps and take one more.
fn kick(f: f64) -> (Result<(), EngineError>, f64) {
    let (mut e, _) = pair(0.05, 0.02);
    // 100 steps = 2 rad of phase on: a sixth of the energy is kinetic (cos² 2 = 0.17)
    for _ in 0..100 {
        e.step().unwrap();
    }
    let before = e.energy();
    let held = before.kinetic + before.strain_bonds;
    let m = e.particles.mass[1];
    let v = e.particles.vel[1];
    e.particles.vel[1] = v * f;
    // the energy put in, as the books will count it (their kinetic energy is that of the mean of
    // the velocities before and after the step, which the kick shifts by (f − 1)·v on both sides)
    let put_in = 0.5 * m * v.norm_squared() * (f * f - 1.0);
    let r = e.step();
    (r, put_in / held)
}

#[test]
fn energy_no_force_did_stops_the_engine_above_the_limit() {
    // kicks whose energy is plainly above (×1.5 the speed: 1.25 × 0.17 ≈ 21 % of the whole) and
    // below (×1.01: 0.3 %) the 5 % limit
    let (r, share) = kick(1.5);
    assert!(share > 0.15, "share {share}");
    match r {
        Err(EngineError::EnergyBalance { pct, limit_pct, .. }) => {
            assert_eq!(limit_pct, 5.0);
            // the drift the guard measured is the energy put in over the energy in the system
            // (which now holds it too), to within O(ω dt) = 2 %: the books' kinetic energy is that
            // of the mean of the velocities before and after the step, a·dt apart
            let expected = share / (1.0 + share);
            assert!(
                (pct / 100.0 - expected).abs() < 3.0 * 0.02 * expected,
                "{pct} % vs {expected}"
            );
        }
        other => panic!("expected an energy balance error, got {other:?}"),
    }
    let (r, share) = kick(1.01);
    assert!(share < 0.02, "share {share}");
    assert!(r.is_ok(), "{r:?}");
}

#[test]
fn the_guard_measures_against_the_energy_that_passed_through() {
    let mut g = EnergyGuard::default();
    let mut e = Energy {
        strain_contacts: 2.0,
        ..Energy::default()
    };
    // the first watch sets the reference: no drift
    assert_eq!(g.watch(&e, 0.0), (0.0, 2.0, 0.0));
    // 10 J of work, 9 J of it in the books: 1 J drift of 10 J passed through
    e.work_external = 10.0;
    e.strain_bonds = 5.0;
    e.dissipated_damping = 4.0;
    let (drift, scale, rel) = g.watch(&e, 0.0);
    assert_eq!((drift, scale), (1.0, 11.0_f64.max(10.0)));
    assert!((rel - 1.0 / 11.0).abs() < 1e-15);
    assert_eq!(g.drift_max, rel);
    // an empty system: 1 nJ floor
    let mut g = EnergyGuard::default();
    assert_eq!(g.watch(&Energy::default(), 0.0).1, 1e-9);
}

/// The pair of [`pair`] without the books: the one-sided guard alone.
fn pair_no_books(limit: f64, w_dt: f64) -> Engine {
    let (e, _) = pair(limit, w_dt);
    let mut c = e.config().clone();
    c.track_energy = false;
    let (mut p, b) = bonded_pair(R, 0.1 * R, 1e6 * T2.sigma_c, 1e6 * T2.cohesion);
    p.fixed[0] = true;
    p.vel[1] = e.particles.vel[1];
    Engine::new(p, b, vec![], c).unwrap()
}

#[test]
fn without_the_books_energy_no_force_did_is_caught_at_the_next_check() {
    // The one-sided guard: every STATE_CHECK_EVERY steps, kinetic + strain must not exceed its
    // value after the first step plus the work put in (none here: sphere 0 is held still). Its
    // kinetic energy is that of the half-step velocities, which differs from the conserved one
    // by O(ω dt) = 2 % of the energy, below the 5 % limit: an undamped pair runs a hundred
    // checks without an error.
    let w_dt = 0.02;
    let mut e = pair_no_books(0.05, w_dt);
    let checks = 100;
    e.run(checks * STATE_CHECK_EVERY).unwrap();
    let d = e.energy_guard().drift_max;
    assert!(d < 3.0 * w_dt, "excess {d:.3e} of the energy");
    // the state energy is the books' kinetic and strain terms: the bond's strain equal to the
    // bit (the same sum), the kinetic energy that of the half-step velocity
    let state = e.state_energy();
    let en = e.energy();
    let ke = 0.5 * e.particles.mass[1] * e.particles.vel[1].norm_squared();
    assert_eq!(en.kinetic, ke);
    assert_eq!(state, ke + en.strain_bonds);
    assert_eq!(en.strain_bonds, e.bonds()[0].strain_energy());
    // a kick that raises the speed 1.5× puts in about a fifth of the energy: the next check
    // stops the engine with EnergyExcess, naming the excess, within O(ω dt) of the energy put in
    let mut e = pair_no_books(0.05, w_dt);
    e.run(STATE_CHECK_EVERY).unwrap();
    let m = e.particles.mass[1];
    let v = e.particles.vel[1];
    let held = e.state_energy();
    e.particles.vel[1] = v * 1.5;
    let put_in = 0.5 * m * v.norm_squared() * (1.5 * 1.5 - 1.0);
    let mut taken = 0;
    let r = e.run_with(2 * STATE_CHECK_EVERY, |_| {
        taken += 1;
        true
    });
    match r {
        Err(EngineError::EnergyExcess {
            step,
            excess_j,
            pct,
            limit_pct,
            ..
        }) => {
            assert_eq!(step, 2 * STATE_CHECK_EVERY);
            assert_eq!(limit_pct, 5.0);
            assert!(
                (excess_j - put_in).abs() < 3.0 * w_dt * (held + put_in),
                "excess {excess_j:.4e} J, put in {put_in:.4e} J"
            );
            assert!(pct > 5.0);
        }
        other => panic!("expected an energy excess error, got {other:?} after {taken} steps"),
    }
    // a kick of 1 % in speed (0.3 % of the energy) passes
    let mut e = pair_no_books(0.05, w_dt);
    e.run(STATE_CHECK_EVERY).unwrap();
    e.particles.vel[1] *= 1.01;
    e.run(10 * STATE_CHECK_EVERY).unwrap();
}
