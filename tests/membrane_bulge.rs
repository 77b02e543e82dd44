//! The membrane deforms with the specimen: spheres pushed out into a barrel (bulging) carry the
//! membrane with them, ring by ring.

use demae::engine::membrane::{Membrane, MembraneSpec};
use demae::engine::{Particles, Vec3};

/// One membrane step without an engine; its forces on the spheres go into `p.ext_force`.
fn step_alone(m: &mut Membrane, p: &mut Particles, dt: f64, zb: f64, zt: f64) {
    let mut f = std::mem::take(&mut p.ext_force);
    f.iter_mut().for_each(|x| *x = demae::engine::Vec3::zeros());
    m.step_with(p, dt, zb, zt, &mut f);
    p.ext_force = f;
}

/// SplitMix64 in [0, 1).
fn rnd(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// The outer shell of a specimen of radius `rad` and height `h`, held fixed (velocity-controlled):
/// layers of spheres with radii 1.0–1.67 mm, the bottom one resting on z = 0 and the top one on
/// z = h; in each layer three staggered rings, the outer one touching the cylinder r = rad from
/// inside, the two behind it blocking the holes of the outer one (as the inner spheres of a
/// specimen do), so that the membrane can sink into the surface voids but not through them.
fn bundle(rad: f64, h: f64, seed: u64) -> Particles {
    let mut s = seed;
    let mut p = Particles::new();
    let n_layers = 9;
    for layer in 0..n_layers {
        for ring in 0..3 {
            let mut th = 0.37 * layer as f64 + 0.5 * ring as f64;
            let end = th + 2.0 * std::f64::consts::PI;
            let base = rad - 1.35e-3 - 2.4e-3 * ring as f64;
            let mut r_prev = 0.0;
            loop {
                let r = 1.0e-3 + 0.67e-3 * rnd(&mut s);
                th += (r_prev + r) / base;
                if th + r / base > end {
                    break;
                }
                let rho = if ring == 0 { rad - r } else { base };
                let z = if layer == 0 {
                    r
                } else if layer == n_layers - 1 {
                    h - r
                } else {
                    h * layer as f64 / (n_layers - 1) as f64
                };
                let i = p.add_sphere(Vec3::new(rho * th.cos(), rho * th.sin(), z), r, 2650.0);
                p.fixed[i as usize] = true;
                r_prev = r;
            }
        }
    }
    p
}

#[test]
fn membrane_follows_a_bulging_specimen() {
    let (rad, h, bulge) = (0.025, 0.02, 1.0e-3);
    let spec = MembraneSpec {
        radius: rad,
        pressure: 1e6,
        ..MembraneSpec::default()
    };
    let mut m = Membrane::new(&spec, 0.0, h).unwrap();
    let mut parts = bundle(rad, h, 3);
    let start = parts.pos.clone();
    let v0 = m.enclosed_volume();
    let profile = |z: f64| bulge * (std::f64::consts::PI * z / h).sin();
    let ramp = 3000;
    for k in 0..6000 {
        // push every sphere radially outwards by bulge·sin(πz/H), ramped over 3000 steps
        let s = (k as f64 / ramp as f64).min(1.0);
        for (x, x0) in parts.pos.iter_mut().zip(&start) {
            let rho = x0.x.hypot(x0.y);
            let d = s * profile(x0.z);
            *x = Vec3::new(x0.x * (rho + d) / rho, x0.y * (rho + d) / rho, x0.z);
        }
        for f in parts.ext_force.iter_mut() {
            *f = Vec3::zeros();
        }
        step_alone(&mut m, &mut parts, 1e-7, 0.0, h);
    }
    let (n, rings) = m.grid_size();
    let z_of = |j: usize| m.vertices()[j * n].z;
    // every ring sits on the envelope r = rad + bulge(z) of the outer spheres. 0.1 mm (10 % of the
    // bulge): the facets are flat between nodes 2.7 mm apart and sink into the surface voids
    // between spheres (about 0.05 mm in the flat bundle), and the contact overlap is ~1 µm.
    // The end rings are free radially and tuck into the corner under the bottom and top spheres
    // (0.1 mm at 1 MPa): they are checked separately below.
    for j in 1..rings - 1 {
        let want = rad + profile(z_of(j));
        let got = m.ring_radius(j);
        assert!(
            (got - want).abs() < 1e-4,
            "ring {j} at z {:.4}: r {got:.5}, envelope {want:.5}",
            z_of(j)
        );
    }
    // the middle bulges out by the imposed amount relative to the ends
    let bulged = m.ring_radius(rings / 2) - 0.5 * (m.ring_radius(0) + m.ring_radius(rings - 1));
    assert!(
        (bulged / (profile(z_of(rings / 2)) - profile(0.0)) - 1.0).abs() < 0.1,
        "bulge {bulged}"
    );
    // and encloses more volume
    assert!(
        m.enclosed_volume() > v0 * 1.04,
        "V/V0 = {}",
        m.enclosed_volume() / v0
    );
    assert!((m.transmitted_stress() / 1e6 - 1.0).abs() < 0.02);
}

/// A shear band across the middle: the upper half of the specimen slides sideways by 0.5 mm; the
/// rings above the band follow it (pressure pushes the membrane after the spheres that move away),
/// those below stay.
#[test]
fn membrane_follows_a_shear_offset() {
    let (rad, h, off) = (0.025, 0.02, 0.5e-3);
    let spec = MembraneSpec {
        radius: rad,
        pressure: 1e6,
        ..MembraneSpec::default()
    };
    let mut m = Membrane::new(&spec, 0.0, h).unwrap();
    let mut parts = bundle(rad, h, 5);
    let start = parts.pos.clone();
    for k in 0..6000 {
        let s = (k as f64 / 3000.0).min(1.0);
        for (x, x0) in parts.pos.iter_mut().zip(&start) {
            // smooth step over a band 4 mm wide at mid-height
            let t = ((x0.z - 0.5 * h) / 2e-3).clamp(-1.0, 1.0);
            x.x = x0.x + s * off * 0.5 * (1.0 + t);
        }
        for f in parts.ext_force.iter_mut() {
            *f = Vec3::zeros();
        }
        step_alone(&mut m, &mut parts, 1e-7, 0.0, h);
    }
    let (n, rings) = m.grid_size();
    // the centre of ring j in x: the mean x of its nodes within 20° of +x and of −x, averaged.
    // Only the two sides facing the motion: on the ±y sides the frictionless sleeve can only slide
    // tangentially (slowly, and irrelevant for the stress), and a mean over the whole ring mixes
    // in single nodes sunk into surface voids.
    let cx = |j: usize| {
        let side = |sgn: f64| {
            let (mut s, mut c) = (0.0, 0.0);
            for x in &m.vertices()[j * n..(j + 1) * n] {
                if sgn * x.x > 0.0 && (x.y / x.x).abs() < 20f64.to_radians().tan() {
                    s += x.x;
                    c += 1.0;
                }
            }
            s / c
        };
        0.5 * (side(1.0) + side(-1.0))
    };
    // 0.1 mm (20 % of the offset): the centre of a sagging, faceted membrane. Left out:
    // the end rings (free radially, tucked under the end spheres) and their neighbours (pulled in
    // by them: 0.1 mm off), and the rings within the band
    // (within 2 mm + R_max of mid-height), where the layers of spheres 2.5 mm apart make the
    // envelope a staircase rather than the smooth step; there the centre only has to increase.
    for j in 2..rings - 2 {
        let z = m.vertices()[j * n].z;
        if (z - 0.5 * h).abs() < 2e-3 + 1.67e-3 {
            assert!(
                cx(j) >= cx(j - 1) - 2e-5,
                "ring {j}: {} after {}",
                cx(j),
                cx(j - 1)
            );
            continue;
        }
        let t = ((z - 0.5 * h) / 2e-3).clamp(-1.0, 1.0);
        let want = off * 0.5 * (1.0 + t);
        assert!(
            (cx(j) - want).abs() < 1e-4,
            "ring {j} at z {z:.4}: centre x {:.5}, spheres {want:.5}",
            cx(j)
        );
    }
    assert!(cx(rings - 3) - cx(2) > 0.8 * off);
}
