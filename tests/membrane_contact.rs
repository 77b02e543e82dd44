//! The hand-written sphere–triangle contact against parry3d's `query::contact` (the oracle), on
//! random cases; and the contact seen through the membrane: one contact per shared feature.

use demae::engine::membrane::{sphere_triangle_contact, Membrane, MembraneSpec, TriFeature};
use demae::engine::{Particles, Vec3};
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{Ball, Triangle};

/// One membrane step without an engine; its forces on the spheres go into `p.ext_force`.
fn step_alone(m: &mut Membrane, p: &mut Particles, dt: f64, zb: f64, zt: f64) {
    let mut f = std::mem::take(&mut p.ext_force);
    f.iter_mut().for_each(|x| *x = demae::engine::Vec3::zeros());
    m.step_with(p, dt, zb, zt, &mut f);
    p.ext_force = f;
}

/// SplitMix64: a fixed, dependency-free sequence.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn v(&mut self, s: f64) -> Vec3 {
        Vec3::new(self.next() - 0.5, self.next() - 0.5, self.next() - 0.5) * s
    }
}

fn g(v: &Vec3) -> Vector {
    (*v).into()
}

#[test]
fn sphere_triangle_contact_matches_parry() {
    let mut rng = Rng(42);
    let (mut hits, mut faces, mut edges, mut verts) = (0, 0, 0, 0);
    for _ in 0..20_000 {
        // a membrane-sized triangle (mm) and a sphere of radius 1.0–1.67 mm near it
        let a = rng.v(4e-3);
        let b = a + rng.v(4e-3);
        let c = a + rng.v(4e-3);
        let r = 1.0e-3 + 0.67e-3 * rng.next();
        let x = (a + b + c) / 3.0 + rng.v(6e-3);
        let mine = sphere_triangle_contact(&x, r, &a, &b, &c);
        let tri = Triangle::new(g(&a), g(&b), g(&c));
        let theirs = query::contact(
            &Pose::from_translation(g(&x)),
            &Ball::new(r),
            &Pose::IDENTITY,
            &tri,
            0.0,
        )
        .unwrap();
        // parry's distance differs from ours by rounding only (both are exact closest points);
        // skip grazing cases where the two may disagree on touching at all
        let dist = tri.distance_to_local_point(g(&x), true);
        if (dist - r).abs() < 1e-12 {
            continue;
        }
        match (mine, theirs) {
            (None, None) => {}
            (Some(m), Some(t)) => {
                hits += 1;
                match m.feature {
                    TriFeature::Face => faces += 1,
                    TriFeature::Edge(..) => edges += 1,
                    TriFeature::Vertex(_) => verts += 1,
                }
                // 1e-12 m = 1e-9 of the sizes: double-precision rounding of different formulas
                assert!(
                    (m.overlap + t.dist).abs() < 1e-12,
                    "{} vs {}",
                    m.overlap,
                    -t.dist
                );
                let n: Vec3 = t.normal1.into();
                assert!((m.normal + n).norm() < 1e-8, "{:?} vs {:?}", m.normal, -n);
                let p2: Vec3 = t.point2.into();
                assert!((m.point - p2).norm() < 1e-12);
                let from_bary = a * m.bary[0] + b * m.bary[1] + c * m.bary[2];
                assert!((from_bary - m.point).norm() < 1e-12);
            }
            (m, t) => panic!("disagree: mine {m:?}, parry {t:?}, dist {dist}, r {r}"),
        }
    }
    // the random cases cover every feature of the triangle
    assert!(
        hits > 2000 && faces > 100 && edges > 100 && verts > 100,
        "{hits} {faces} {edges} {verts}"
    );
}

/// A sphere pushed onto the membrane at a node (shared by six triangles), at an edge midpoint (two)
/// and at a face centre gets one contact with force k·δ in every case.
#[test]
fn one_contact_per_touch_at_vertex_edge_and_face() {
    // R = 1 m: facets 2.67 mm wide turn by 2.7 mrad, so the concave fan comes closer than the
    // touched point by only (r·θ²/8 ≈ 1e-9 m) against δ = 5 µm: 2.5e-4 of the force at most.
    let spec = MembraneSpec {
        radius: 1.0,
        pressure: 0.0,
        ..MembraneSpec::default()
    };
    let m0 = Membrane::new(&spec, 0.0, 0.02).unwrap();
    let (n, _) = m0.grid_size();
    let v = m0.vertices();
    let node = v[3 * n + 7];
    let tri = m0.triangles()[2 * n * 3 + 14];
    let [a, b, c] = tri.map(|i| v[i as usize]);
    let face_c = (a + b + c) / 3.0;
    let edge_m = (a + b) * 0.5;
    let r = 1.3e-3;
    let delta = 5e-6;
    for (target, what) in [(node, "vertex"), (edge_m, "edge"), (face_c, "face")] {
        let mut m = Membrane::new(&spec, 0.0, 0.02).unwrap();
        let rho = (target.x * target.x + target.y * target.y).sqrt();
        let inward = Vec3::new(-target.x / rho, -target.y / rho, 0.0);
        let mut p = Particles::new();
        p.add_sphere(target + inward * (r - delta), r, 2650.0);
        step_alone(&mut m, &mut p, 1e-7, 0.0, 0.02);
        let k = std::f64::consts::PI * r * spec.contact_modulus;
        assert_eq!(m.contacts(), 1, "{what}");
        let f = p.ext_force[0].norm();
        // the facet normal is the radial direction only up to half a facet angle (1.3 mrad):
        // δ is off by r·(1 − cos) ≈ 1e-9 m, plus the fan term above: 1e-3 covers both
        assert!(
            (f / (k * delta) - 1.0).abs() < 1e-3,
            "{what}: {f} vs {}",
            k * delta
        );
    }
}
