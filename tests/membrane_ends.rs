//! The end rings follow the platens when they move.

use demae::engine::membrane::{EndRings, Membrane, MembraneSpec};
use demae::engine::Particles;

/// One membrane step without an engine; its forces on the spheres go into `p.ext_force`.
fn step_alone(m: &mut Membrane, p: &mut Particles, dt: f64, zb: f64, zt: f64) {
    let mut f = std::mem::take(&mut p.ext_force);
    f.iter_mut().for_each(|x| *x = demae::engine::Vec3::zeros());
    m.step_with(p, dt, zb, zt, &mut f);
    p.ext_force = f;
}

fn spec(ends: EndRings) -> MembraneSpec {
    MembraneSpec {
        radius: 0.025,
        // a small internal overpressure keeps the sheet taut: a membrane has no bending stiffness
        // and wrinkles under any compression
        pressure: -50.0,
        edge_length: 4.0e-3,
        contact_modulus: 1.0, // no spheres
        ends,
        // z free, so that the even spacing below is the elastic equilibrium, not the kinematics
        affine_z: false,
        ..MembraneSpec::default()
    }
}

/// Move the bottom platen down by 1 mm and the top one up by 2 mm (10 % axial stretch of a
/// 30 mm membrane) over 2000 steps, then hold.
fn run(ends: EndRings) -> (Membrane, Vec<demae::engine::Vec3>) {
    let mut m = Membrane::new(&spec(ends), 0.0, 0.03).unwrap();
    let x0 = m.vertices().to_vec();
    let (n, rings) = m.grid_size();
    let mut parts = Particles::new();
    for k in 0..60_000 {
        let s = (k as f64 / 2000.0).min(1.0);
        let (zb, zt) = (-1e-3 * s, 0.03 + 2e-3 * s);
        step_alone(&mut m, &mut parts, 1e-6, zb, zt);
        let v = m.vertices();
        // exact: the end rings are placed at the platens' z every step
        for i in 0..n {
            assert_eq!(v[i].z, zb);
            assert_eq!(v[(rings - 1) * n + i].z, zt);
        }
        // every node stays between the platens and the rings stay ordered
        for j in 1..rings {
            for i in 0..n {
                assert!(v[j * n + i].z > v[(j - 1) * n + i].z);
            }
        }
    }
    (m, x0)
}

#[test]
fn radially_free_ends_follow_the_platens_and_the_rings_stay_evenly_spaced() {
    let (m, _) = run(EndRings::RadiallyFree);
    let (n, rings) = m.grid_size();
    let v = m.vertices();
    // uniform axial strain is the equilibrium: the rings end evenly spaced between the platens.
    // 1e-3 of the spacing: the end rings' half fans perturb the neighbouring rings slightly.
    let (zb, zt) = (-1e-3, 0.032);
    let dz = (zt - zb) / (rings - 1) as f64;
    for j in 0..rings {
        let z = v[j * n..(j + 1) * n].iter().map(|x| x.z).sum::<f64>() / n as f64;
        let want = zb + dz * j as f64;
        assert!((z - want).abs() < 1e-3 * dz, "ring {j}: z {z}, want {want}");
    }
}

#[test]
fn fixed_ends_keep_their_x_y() {
    let (m, x0) = run(EndRings::Fixed);
    let (n, rings) = m.grid_size();
    let v = m.vertices();
    for i in (0..n).chain((rings - 1) * n..rings * n) {
        assert_eq!((v[i].x, v[i].y), (x0[i].x, x0[i].y));
    }
}
