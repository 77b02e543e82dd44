//! The breach count of the membrane (`Membrane::spheres_outside`), on a membrane at rest around
//! the z axis (radius 25 mm, height 0–100 mm, its nodes on the circumscribed circle
//! 25/cos(π/n) mm): spheres whose centres are plainly inside, plainly outside (radially, below
//! the bottom ring, above the top ring) are counted as the geometry says.

use demae::engine::membrane::{Membrane, MembraneSpec};
use demae::engine::{Particles, Vec3};

fn membrane() -> Membrane {
    let spec = MembraneSpec {
        radius: 0.025,
        edge_length: 4.0e-3,
        ..MembraneSpec::default()
    };
    Membrane::new(&spec, 0.0, 0.1).unwrap()
}

fn spheres(at: &[[f64; 3]]) -> Particles {
    let mut p = Particles::new();
    for c in at {
        p.add_sphere(Vec3::new(c[0], c[1], c[2]), 1e-3, 2500.0);
    }
    p
}

#[test]
fn spheres_outside_are_counted_as_the_geometry_says() {
    let m = membrane();
    // inside: the axis, 24 mm out (within the facets' mid-lines at 25 mm), near both ends
    let inside = spheres(&[
        [0.0, 0.0, 0.05],
        [0.024, 0.0, 0.05],
        [0.0, -0.024, 0.001],
        [0.0, 0.0, 0.099],
    ]);
    assert_eq!(m.spheres_outside(&inside), 0);
    // outside: 26 mm out (beyond every node: 25/cos(π/39) = 25.08 mm at most), below the bottom
    // and above the top ring
    let outside = spheres(&[
        [0.026, 0.0, 0.05],
        [-0.0184, 0.0184, 0.07],
        [0.0, 0.0, -0.001],
        [0.0, 0.0, 0.1005],
    ]);
    assert_eq!(m.spheres_outside(&outside), 4);
}

/// A dent: the nodes within ±0.3 rad of the x axis and ±8 mm of mid-height pushed in to 20 mm
/// from the axis, as a membrane pushed between the surface spheres is. A centre 23 mm out on the
/// x axis is then outside the rubber, though well inside every ring's circle; one 15 mm out is
/// inside (its ray crosses the dent once); one 23 mm out on the far side (−x) is inside.
#[test]
fn a_sphere_beyond_a_dent_in_the_membrane_is_outside() {
    let mut m = membrane();
    let moved: Vec<(usize, Vec3)> = m
        .vertices()
        .iter()
        .enumerate()
        .filter(|(_, p)| p.y.atan2(p.x).abs() < 0.3 && (p.z - 0.05).abs() < 0.008)
        .map(|(i, p)| {
            let th = p.y.atan2(p.x);
            (i, Vec3::new(0.020 * th.cos(), 0.020 * th.sin(), p.z))
        })
        .collect();
    assert!(moved.len() >= 6, "the dent moves {} nodes", moved.len());
    for (i, x) in moved {
        m.set_vertex(i, x);
    }
    let beyond = spheres(&[[0.023, 0.0, 0.05]]);
    assert_eq!(m.spheres_outside(&beyond), 1);
    let inside = spheres(&[[0.015, 0.0, 0.05], [-0.023, 0.0, 0.05], [0.023, 0.0, 0.03]]);
    assert_eq!(m.spheres_outside(&inside), 0);
}
