//! A loaded bonded pair in rigid rotation: the bond force must turn with the pair, keep its
//! magnitude, grow no shear force or moment, and not break.
//!
//! # Set-up
//!
//! Two spheres of radius R = 1 mm bonded across a gap of R/100 (so the contact never engages), on
//! the x axis at ±a (a = R + gap/2), spinning freely (no damping, nothing held) about z at ω. The
//! load is the centripetal one: the bond is pre-loaded in tension with T = m·ω²·a (set on the bond
//! before the engine starts), and the spheres start with v = ω × r and angular velocity ω ẑ, so the
//! exact motion is a rigid rotation with the bond at constant tension T = σ_c·Ā/2 (half its
//! strength). In that motion the relative velocity at the bond's contact point is zero (both
//! spheres move as one rigid body), so a correct objective update produces no increments at all:
//! the normal force stays T along the current axis, shear force and moments stay 0.
//!
//! # Tolerance
//!
//! The bond update pairs the positions x_n with the half-step velocities v_{n−½} = (x_n − x_{n−1})/dt,
//! the chord velocity of the last step. On a circle of radius a the chord ending at x_n has an
//! outward component a(1 − cos θ) per sphere (θ = ω dt), so the incremental normal force reads a
//! spurious stretch 2a(1 − cos θ) ≈ aθ² per step, first order in dt over a fixed angle. Taken
//! alone that would raise T by k̄nĀ·a·θ·φ over an angle φ, i.e. by (ω0 dt)(ω0/ω)φ ≈ 100 % here
//! (ω0 = √(k̄nĀ/m), ω0/ω ≈ 31); the free spheres react (the orbit tightens), and what is left is
//! measured: |ΔF̄n|/T ≈ 0.9·θ·φ (9.2e-4 at 90°, 1.9e-3 at 180° with ω0 dt = 0.02, θ = 6.4e-4),
//! doubling with dt. The non-rigid orbit that this leaves (orbital rate ≠ spin rate, by
//! angular-momentum conservation) shears the contact point a little: |F̄s| + |M|/R ≈ 0.1–0.15·θφ·T.
//! The test asserts force and magnitude errors below 2θφ, shear and moments below θφ/2, and that
//! the magnitude drift doubles (×1.7–2.3) when dt doubles: O(dt), the scheme's order, not a
//! frame-update bug (a missing or wrong rotation of the force would be O(1) after 90°).
mod common;
use common::*;
use demae::engine::*;
use std::f64::consts::PI;

const R: f64 = 1.0e-3;

struct State {
    angle: f64,
    /// |F on 1 + T·n_axis| / T: the bond force against "T along the current axis, pulling in"
    force_err: f64,
    /// |F̄n|/T − 1
    mag_err: f64,
    /// (|F̄s| + (|M̄t| + |M̄b|)/R)/T
    side: f64,
}

/// Returns the states at the `stops` (angles [rad]) and ω·dt.
fn spin(dt_factor: f64, stops: &[f64]) -> (Vec<State>, f64) {
    let gap = 0.01 * R;
    let (mut p, mut b) = bonded_pair(R, gap, T2.sigma_c, T2.cohesion);
    let a = R + 0.5 * gap;
    // centre the pair on the origin
    p.pos[0] = Vec3::new(-a, 0.0, 0.0);
    p.pos[1] = Vec3::new(a, 0.0, 0.0);
    let m = p.mass[0];
    let t = 0.5 * T2.sigma_c * PI * R * R;
    let omega = (t / (m * a)).sqrt();
    b[0].fn_ = t;
    let w = Vec3::new(0.0, 0.0, omega);
    for i in 0..2 {
        p.vel[i] = w.cross(&p.pos[i]);
        p.angvel[i] = w;
    }
    // ω0 = √(k̄nĀ/m) is the pair's stiffest rate; ω0·dt = 0.02·dt_factor
    let k = PI * R * T2.e_bond / 2.0;
    let dt = 0.02 * dt_factor / (k / m).sqrt();
    let mut e = Engine::new(p, b, vec![], config(0.0, Timestep::Fixed(dt))).unwrap();
    let mut out = Vec::new();
    let mut angle = 0.0;
    let mut prev = 0.0f64;
    for &stop in stops {
        while angle < stop {
            e.step().unwrap();
            assert!(e.cracks().is_empty(), "the bond broke");
            let d = e.particles.pos[1] - e.particles.pos[0];
            let raw = d.y.atan2(d.x);
            let mut da = raw - prev;
            if da < -PI {
                da += 2.0 * PI;
            }
            angle += da;
            prev = raw;
        }
        let bond = &e.bonds()[0];
        // the force of the last step was computed with the axis at the start of the step
        let n = bond.normal;
        let mut f1 = Vec3::zeros();
        e.for_each_interaction(1, false, |_, is_bond, _, _, f| {
            assert!(is_bond, "the contact engaged");
            f1 += f;
        });
        out.push(State {
            angle,
            force_err: (f1 + n * t).norm() / t,
            mag_err: bond.fn_ / t - 1.0,
            side: (bond.fs.norm() + (bond.mt.abs() + bond.mb.norm()) / R) / t,
        });
        // the normal is the current axis (to one step of rotation)
        let axis = Vec3::new(angle.cos(), angle.sin(), 0.0);
        assert!(
            (n - axis).norm() < 2.0 * omega * dt + 1e-12,
            "normal {n:?} vs axis {axis:?}"
        );
    }
    assert_eq!(e.intact_bonds(), 1);
    (out, omega * dt)
}

#[test]
fn spinning_loaded_pair_carries_its_bond_force_round_unchanged() {
    let stops = [0.5 * PI, PI];
    let (fine, w_dt) = spin(1.0, &stops);
    let (coarse, _) = spin(2.0, &stops);
    for (f, c) in fine.iter().zip(&coarse) {
        println!(
            "{:.0}°: |F + T n|/T = {:.3e} (2dt: {:.3e}), |F̄n|/T − 1 = {:.3e} (2dt: {:.3e}), side/T = {:.2e} (2dt: {:.2e})",
            f.angle.to_degrees(),
            f.force_err,
            c.force_err,
            f.mag_err,
            c.mag_err,
            f.side,
            c.side
        );
    }
    for (f, c) in fine.iter().zip(&coarse) {
        // bound: the rotation per step times the angle turned (see the module comment)
        let bound = w_dt * f.angle;
        assert!(f.force_err < 2.0 * bound, "force error {:.3e}", f.force_err);
        assert!(
            f.mag_err.abs() < 2.0 * bound,
            "magnitude error {:.3e}",
            f.mag_err
        );
        assert!(f.side < 0.5 * bound, "shear/moments {:.3e}", f.side);
        // first order in dt: doubling the step doubles the drift
        let r = c.mag_err / f.mag_err;
        assert!((1.7..2.3).contains(&r), "drift ratio 2dt/dt = {r}");
    }
}
