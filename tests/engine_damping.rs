//! PFC's local (non-viscous) damping on a linear oscillator, against the closed-form decay.
//!
//! # Set-up
//!
//! Two spheres of radius R = 1 mm bonded across a gap of R/10 (so the contact never engages and
//! the only spring is the bond's, k = k̄n·Ā, linear in both directions); sphere 0 is held still,
//! sphere 1 is launched along the bond axis at v0 and oscillates about its start with local
//! damping α. Only the x components move, so the per-component damping is the scalar one.
//!
//! # Expected decay, by hand
//!
//! Local damping adds F_d = −α·|F|·sign(v) to the unbalanced force F = −k·x (x from equilibrium).
//! * Moving away from equilibrium (x·v > 0), F opposes v, so F_d = −α|F|sign(v) = αF: the force is
//!   (1 + α)F, an effective stiffness (1 + α)k. Kinetic energy ½mv² at x = 0 becomes the peak
//!   ½(1 + α)k·A².
//! * Moving back (x·v < 0), F is along v, F_d = −αF: effective stiffness (1 − α)k, and the peak
//!   ½kA² (as ½(1 − α)kA² of "effective" energy) returns ½(1 − α)kA² of kinetic energy at x = 0.
//! * So from one peak to the next (half a cycle, opposite sides): (1 + α)k·A_{n+1}² = (1 − α)k·A_n²,
//!   A_{n+1}/A_n = √((1 − α)/(1 + α)), and the strain energy at the peaks W = ½kA² drops by the
//!   factor (1 − α)/(1 + α) per half cycle; per full cycle the amplitude ratio is (1 − α)/(1 + α)
//!   and ΔW/W = 1 − ((1 − α)/(1 + α))² = 4α/(1 + α)² (≈ 4α for small α; a viscous oscillator
//!   loses 4πζ, whence PFC's equivalence α ≈ πζ).
//!   (Note: the per-*half*-cycle amplitude ratio is the square root; (1 − α)/(1 + α) is the
//!   amplitude ratio per full cycle, or the energy ratio per half cycle.)
//!
//! # Tolerance
//!
//! Central differences evaluate sign(v) with the half-step velocity, so near each turning point
//! the damping force can have the wrong sign for one step, while |F| ≈ kA there and the velocity
//! is only ~ω²A·dt: a work error ~αkA·(ω²A dt)·dt, i.e. O((ω dt)²) of the energy. The discrete peak
//! (the largest |x| among the steps) misses the true one by ≤ (ω dt)²/8 relative, and the scheme's
//! frequency error is also O((ω dt)²). With ω dt = 0.02, (ω dt)² = 4e-4; measured worst errors
//! are 0.7–3 (ω dt)² (largest for α = 0.7, whose stiffer outward quarters have ω√(1+α)); the
//! assertion allows 4(ω dt)² = 1.6e-3 relative on each ratio. A second run at twice the step
//! checks that the error grows with dt (measured ×4–5, as O(dt²) predicts) — the tolerance is the
//! scheme's, not slack, and a wrong formula (e.g. (1 − α)/(1 + α) per half cycle: 0.82 vs 0.90
//! at α = 0.1) is off by far more.
mod common;
use common::*;
use demae::engine::*;

const R: f64 = 1.0e-3;

/// Oscillate with damping `alpha` and `w_dt` = ω·dt for `half_cycles` half cycles; returns the
/// peak amplitudes |x| and the bond strain energy at each peak step.
fn peaks(alpha: f64, w_dt: f64, half_cycles: usize) -> (Vec<f64>, Vec<f64>) {
    let (mut p, b) = bonded_pair(R, 0.1 * R, 1e6 * T2.sigma_c, 1e6 * T2.cohesion);
    p.fixed[0] = true;
    // k = k̄n·Ā = (Ē/2R)·πR² = πRĒ/2 (the literature formula, not the code's)
    let k = std::f64::consts::PI * R * T2.e_bond / 2.0;
    let m = p.mass[1];
    let omega = (k / m).sqrt();
    let dt = w_dt / omega;
    let amp = 1e-8; // 0.1 µm: well inside the 100 µm gap
    p.vel[1] = Vec3::new(amp * omega, 0.0, 0.0);
    let mut e = Engine::new(p, b, vec![], config(alpha, Timestep::Fixed(dt))).unwrap();
    // The engine's velocities are half-step ones: v moved the sphere from x − v·dt to x, and the
    // bond (incremental) counts that step in its first update. So the bond is unloaded at
    // x − v0·dt, the centre of the oscillation.
    let x0 = e.particles.pos[1].x - amp * omega * dt;
    let mut out = Vec::new();
    let mut energies = Vec::new();
    let (mut best, mut best_e) = (0.0f64, 0.0);
    let mut last_sign = 1.0;
    let steps =
        ((half_cycles as f64 + 0.6) * std::f64::consts::PI / w_dt / (1.0 - alpha).sqrt()) as u64;
    for _ in 0..steps {
        e.step().unwrap();
        let x = e.particles.pos[1].x - x0;
        // a half cycle runs between two crossings of the equilibrium position
        let s = x.signum();
        if s != last_sign && s != 0.0 {
            out.push(best);
            energies.push(best_e);
            best = 0.0;
            last_sign = s;
        }
        if x.abs() > best {
            best = x.abs();
            best_e = e.energy().strain_bonds;
        }
        if out.len() == half_cycles {
            break;
        }
    }
    assert_eq!(out.len(), half_cycles, "not enough half cycles");
    assert_eq!(e.intact_bonds(), 1);
    (out, energies)
}

fn check(alpha: f64, w_dt: f64) -> f64 {
    check_n(alpha, w_dt, 8)
}

/// [`check`] over `half_cycles` half cycles.
fn check_n(alpha: f64, w_dt: f64, half_cycles: usize) -> f64 {
    let (a, w) = peaks(alpha, w_dt, half_cycles);
    let r_half = ((1.0 - alpha) / (1.0 + alpha)).sqrt();
    let mut worst: f64 = 0.0;
    for n in 1..a.len() {
        let r = a[n] / a[n - 1];
        let rw = w[n] / w[n - 1];
        worst = worst.max((r / r_half - 1.0).abs());
        worst = worst.max(0.5 * (rw / (r_half * r_half) - 1.0).abs());
    }
    let full = a[4] / a[2];
    println!(
        "α = {alpha}: ωdt = {w_dt}, half-cycle ratios {:?}, expected {r_half:.6}; full cycle {full:.6} vs {:.6}; worst rel. error {worst:.2e}",
        a.windows(2).map(|p| p[1] / p[0]).collect::<Vec<_>>(),
        r_half * r_half
    );
    worst
}

#[test]
fn local_damping_decays_each_half_cycle_by_root_of_one_minus_alpha_over_one_plus_alpha() {
    let w_dt = 0.02;
    for alpha in [0.1, 0.3, 0.7] {
        let err = check(alpha, w_dt);
        assert!(
            err < 4.0 * w_dt * w_dt,
            "α = {alpha}: relative error {err:.2e} above 4(ωdt)²"
        );
        let err2 = check(alpha, 2.0 * w_dt);
        println!("α = {alpha}: error ratio for 2dt / dt = {:.2}", err2 / err);
        assert!(
            err2 < 4.0 * (2.0 * w_dt).powi(2),
            "α = {alpha}, 2dt: relative error {err2:.2e}"
        );
        // the error is the scheme's: it grows with dt (≈ ×4 for O(dt²)), it is not round-off
        assert!(err2 > 2.0 * err, "α = {alpha}: error does not grow with dt");
    }
}

/// The extremes: α = 0 conserves the amplitude (ratio 1 per half cycle, to the scheme's O((ωdt)²)),
/// and α = 0.99 (the largest a scene allows is below 1) removes all but √(0.01/1.99) = 7.1 % of
/// it per half cycle and stays finite. At α = 0.99 the deceleration phases are stiff (the force
/// is ×1.99, the acceleration phases ×0.01, switching at each turn) and the error is larger than
/// at moderate α (5.9 % at ωdt = 0.02, measured): it is the scheme's, so it must fall with dt at
/// least as fast as dt itself (halving dt at least halves it; measured: 1.0 % at ωdt = 0.01),
/// over 5 half cycles (after them the amplitude, 0.071⁴ of 0.1 µm, nears the
/// float resolution of a position).
#[test]
fn local_damping_at_its_extremes() {
    let w_dt = 0.02;
    let err = check_n(0.0, w_dt, 8);
    assert!(err < 4.0 * w_dt * w_dt, "α = 0: relative error {err:.2e}");
    let coarse = check_n(0.99, w_dt, 5);
    let fine = check_n(0.99, w_dt / 2.0, 5);
    println!("α = 0.99: error {coarse:.3e} at ωdt = {w_dt}, {fine:.3e} at half of it");
    assert!(
        coarse.is_finite() && fine <= 0.5 * coarse,
        "{coarse} → {fine}"
    );
}
