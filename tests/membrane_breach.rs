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
