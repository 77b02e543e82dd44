//! Young's modulus of a bonded simple-cubic lattice, checked against a hand derivation from the
//! published spring formulas (not from the code's own `bond.kn` / `ContactModel::kn`).
//!
//! # Set-up
//!
//! n × n × m equal spheres of radius R = 1 mm on a simple-cubic lattice of spacing 2R (touching),
//! every nearest-neighbour pair bonded with λ̄ = 1 (R̄ = R). The bottom layer is held still and the
//! top layer is moved along z (both velocity-controlled), in a slow ramp, then held while local
//! damping (α = 0.7) removes the kinetic energy; the m − 2 layers between are free. The axial
//! stress is the z force on the top layer over the lattice's cross-section (n·2R)², the strain the
//! change of the distance between the end layers' centres over its initial value (m − 1)·2R.
//!
//! # Expected modulus, by hand
//!
//! * Parallel bond (Potyondy & Cundall 2004, eq. for k̄n): normal stiffness per unit area
//!   k̄n = Ē/(R_A + R_B) = Ē/(2R), bond area Ā = πR̄² = πR², so the bond spring is
//!   k̄n·Ā = πRĒ/2 = π·1e-3·7.2e9/2 = 1.130 97e7 N/m (Ē = 7.2 GPa).
//! * Linear contact (PFC "deformability" form): kn = A·E_c/L with A = π·min(R)² = πR²,
//!   L = R_A + R_B = 2R, so kn = πRE_c/2 = π·1e-3·14.4e9/2 = 2.261 95e7 N/m (E_c = 14.4 GPa).
//!   (Different moduli for bond and contact, so a swap or a factor 2 in either shows.)
//! * Along z the lattice is n² independent columns (the lateral bonds and contacts join spheres
//!   that all move alike, so they are not loaded: the simple-cubic lattice has no Poisson coupling).
//!   Each column has m − 1 pair springs in series; a pair spring is k_b = k̄n·Ā alone in tension
//!   (the contact carries no tension: the spheres separate) and k_b + kn in compression.
//! * E = (n²·k_pair/(m − 1))·((m − 1)·2R)/((2nR)²) = k_pair/(2R), for any n and m:
//!   - compression: E = (πRĒ/2 + πRE_c/2)/(2R) = π(Ē + E_c)/4 = π·21.6e9/4 = 16.965 GPa;
//!   - tension:     E = πĒ/4 = π·7.2e9/4 = 5.655 GPa.
//!
//! # Tolerance
//!
//! Both springs are exactly linear along the axis (the contact force is kn × overlap, the bond's
//! normal force the sum of k̄nĀ × the normal displacement increments, which for a motion purely
//! along the line of centres add up exactly to the change of distance), so geometry adds nothing
//! at any strain. What is left is the residual motion after relaxation: the damped ramp-and-hold
//! brings the unbalanced force on the free layers down to ~1e-16 of the load (measured), and the
//! measured moduli agree with the hand values to 4e-10 (compression) and 1e-9 (tension)
//! relative (printed; round-off of the strain, a 6e-7 m change of a 6e-3 m distance, and of ~10⁴
//! force increments). The assertion is 1e-6
//! relative: loose against round-off, still a million times tighter than the factor-2 errors the
//! test is written to catch.
mod common;
use common::*;
use demae::engine::*;

const R: f64 = 1.0e-3;
const E_C: f64 = 14.4e9;
const E_B: f64 = 7.2e9;

/// Build the lattice; returns the engine and the indices of the bottom and top layers.
fn lattice(n: usize, m: usize) -> (Engine, Vec<usize>, Vec<usize>) {
    let mut p = Particles::new();
    let idx = |i: usize, j: usize, k: usize| (k * n + j) * n + i;
    for k in 0..m {
        for j in 0..n {
            for i in 0..n {
                let x = Vec3::new(i as f64, j as f64, k as f64) * (2.0 * R);
                p.add_sphere(x, R, T2.rho);
            }
        }
    }
    let mut model = bond_model();
    model.modulus = E_B;
    model.radius_multiplier = 1.0;
    let strong = 1e6 * T2.sigma_c;
    let mut bonds = Vec::new();
    for k in 0..m {
        for j in 0..n {
            for i in 0..n {
                let a = idx(i, j, k) as u32;
                for (di, dj, dk) in [(1, 0, 0), (0, 1, 0), (0, 0, 1)] {
                    let (ii, jj, kk) = (i + di, j + dj, k + dk);
                    if ii < n && jj < n && kk < m {
                        let b = idx(ii, jj, kk) as u32;
                        bonds.push(Bond::new(a, b, R, R, &model, strong, strong));
                    }
                }
            }
        }
    }
    let bottom: Vec<usize> = (0..n * n).collect();
    let top: Vec<usize> = (0..n * n).map(|q| (m - 1) * n * n + q).collect();
    for &q in bottom.iter().chain(&top) {
        p.fixed[q] = true;
    }
    let mut cm = contact_model(0.5);
    cm.modulus = E_C;
    let mut cfg = EngineConfig::new(cm);
    cfg.damping = 0.7;
    cfg.threads = Some(1);
    let e = Engine::new(p, bonds, vec![], cfg).unwrap();
    (e, bottom, top)
}

/// Move the top layer by `delta` along z (negative = compression) in a ramp of `ramp` steps, hold
/// for `hold` steps; returns (axial stress [Pa], axial strain, largest unbalanced force on a free
/// particle relative to the top-layer load).
fn load(n: usize, m: usize, delta: f64, ramp: u64, hold: u64) -> (f64, f64, f64) {
    let (mut e, bottom, top) = lattice(n, m);
    let dt = e.dt();
    let v = delta / (ramp as f64 * dt);
    let z0 = e.particles.pos[top[0]].z - e.particles.pos[bottom[0]].z;
    for &q in &top {
        e.particles.vel[q] = Vec3::new(0.0, 0.0, v);
    }
    e.run(ramp).unwrap();
    for &q in &top {
        e.particles.vel[q] = Vec3::zeros();
    }
    e.run(hold).unwrap();
    assert_eq!(e.dt(), dt, "the timestep must not change");
    assert_eq!(e.intact_bonds(), e.bonds().len());
    let z1 = e.particles.pos[top[0]].z - e.particles.pos[bottom[0]].z;
    let strain = (z1 - z0) / z0;
    // force of the lattice on the top layer, along z (tension: pulls it down, negative)
    let f_top: f64 = top.iter().map(|&q| e.resultant(q).0.z).sum();
    let f_bot: f64 = bottom.iter().map(|&q| e.resultant(q).0.z).sum();
    assert!(
        (f_top + f_bot).abs() < 1e-6 * f_top.abs(),
        "end reactions must balance: {f_top} vs {f_bot}"
    );
    let worst = (0..e.particles.len())
        .filter(|&q| !e.particles.fixed[q])
        .map(|q| e.resultant(q).0.norm())
        .fold(0.0, f64::max);
    let area = (2.0 * R * n as f64).powi(2);
    // stress: compression negative like the strain
    (-f_top / area, strain, worst / f_top.abs())
}

fn expected(compression: bool) -> f64 {
    let pi = std::f64::consts::PI;
    let bond = pi * R * E_B / 2.0; // k̄n·Ā = (Ē/2R)·πR²
    let contact = pi * R * E_C / 2.0; // kn = πR²·E_c/(2R)
    let k_pair = if compression { bond + contact } else { bond };
    k_pair / (2.0 * R)
}

#[test]
fn compressed_lattice_modulus_is_bond_plus_contact_springs() {
    let e_hand = std::f64::consts::PI * (E_B + E_C) / 4.0;
    assert!((expected(true) / e_hand - 1.0).abs() < 1e-14);
    let (stress, strain, resid) = load(2, 4, -6e-7, 2000, 3000);
    let e_meas = stress / strain;
    println!("compression: strain {strain:.4e}, stress {stress:.4e} Pa, E = {e_meas:.6e} Pa (hand {e_hand:.6e}, rel. diff {:.1e}), residual {resid:.2e}", e_meas / e_hand - 1.0);
    assert!(strain < 0.0 && stress < 0.0);
    assert!(
        (e_meas / e_hand - 1.0).abs() < 1e-6,
        "E = {e_meas}, expected π(Ē+E_c)/4 = {e_hand}"
    );
}

#[test]
fn stretched_lattice_modulus_is_bond_springs_alone() {
    let e_hand = std::f64::consts::PI * E_B / 4.0;
    assert!((expected(false) / e_hand - 1.0).abs() < 1e-14);
    let (stress, strain, resid) = load(2, 4, 6e-7, 2000, 3000);
    let e_meas = stress / strain;
    println!("tension: strain {strain:.4e}, stress {stress:.4e} Pa, E = {e_meas:.6e} Pa (hand {e_hand:.6e}, rel. diff {:.1e}), residual {resid:.2e}", e_meas / e_hand - 1.0);
    assert!(strain > 0.0 && stress > 0.0);
    assert!(
        (e_meas / e_hand - 1.0).abs() < 1e-6,
        "E = {e_meas}, expected πĒ/4 = {e_hand}"
    );
}
