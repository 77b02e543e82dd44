//! A flexible membrane around the specimen: the rubber sleeve that applies the confining pressure
//! in a triaxial test.
//!
//! # Model
//!
//! * **Mesh.** A triangulated cylinder of `n_around × n_rings` nodes. The rings are staggered by
//!   half a cell every other ring, so that the triangles are nearly equilateral with edge
//!   ≈ [`MembraneSpec::edge_length`]: `n_around = round(2πR/ℓ)`, ring spacing `H/round(H/(ℓ·√3/2))`.
//!   Triangles are oriented with their normal pointing **outwards** (away from the axis).
//! * **Elasticity.** Constant-strain triangles (CST) with a Saint-Venant–Kirchhoff law in plane
//!   stress, so that large rotations (bulging, shear bands) produce no spurious stress:
//!   `F = D_s·D_m⁻¹` (3×2), Green strain `E = ½(FᵀF − I)`,
//!   `S = Y/(1−ν²)·[(1−ν)·E + ν·tr(E)·I]`, nodal forces `[f₁ f₂] = −A₀·t·F·S·D_m⁻ᵀ`, `f₀ = −f₁ − f₂`
//!   (Y the rubber modulus, t the thickness, A₀ the rest area of the triangle). No bending stiffness:
//!   it is a membrane. For small strains this is the linear plane-stress law
//!   `σ = Y/(1−ν²)·(ε₁ + ν·ε₂)`, and a cylinder of fixed length under a pressure difference p has the
//!   hoop strain `ε_θ = (1−ν²)·p·R/(Y·t)` (axial strain held at 0 by the platens).
//! * **Pressure.** On each triangle, along its current outward normal: `f = −p·a` with
//!   `a = ½(x₁−x₀)×(x₂−x₀)` the current area vector, split equally (a third) to its three nodes.
//!   `p > 0` is a confining pressure (pushes inwards); `p < 0` is an internal overpressure.
//! * **Contacts** with the spheres: linear, frictionless penalty, `F = k·δ·n` with
//!   `k = π·R·E_c` (the engine's [`crate::engine::ContactModel::kn_wall`] law with
//!   `E_c` = [`MembraneSpec::contact_modulus`]), δ = R − d the overlap of the sphere with the
//!   triangle (d the distance from its centre to the closest point of the triangle), n from that point
//!   to the centre. The reaction −F goes to the three nodes with the barycentric weights of the
//!   closest point. A sphere near a node or an edge overlaps several facets at once (the facets of
//!   a cylinder are concave seen from inside, so the neighbours of the touched facet come even
//!   closer); summing them would make the stiffness jump 1×–6× with the position. So the contacts of
//!   one sphere are taken deepest first and a contact whose normal is within 25.8° (cos > 0.9) of an
//!   already accepted one is dropped as the same touch seen by a neighbouring facet; contacts in
//!   clearly different directions (a membrane folded around a sphere) all count. The force is then
//!   continuous in magnitude as a sphere crosses an edge (the two overlaps are equal there). The
//!   contact is unsigned (as LIGGGHTS' mesh walls): a sphere must not pass through, which the
//!   penalty keeps true by a wide margin (δ ≈ 10 µm at 6 MPa).
//! * **Candidates.** A sphere–triangle pair is tested every step only if, at the last rebuild, the
//!   centre was within `R + skin` of the triangle. Rebuild when the largest node displacement plus
//!   the largest sphere displacement since the last rebuild exceeds the skin (no pair can then have
//!   closed a gap of the skin), or when the particle count changes. Candidates are found with a
//!   uniform grid of the triangles (cell ≥ R_max + skin) and the hand-written closest point on a
//!   triangle (Ericson, *Real-Time Collision Detection*, §5.1.5), about 8× cheaper than
//!   `parry3d_f64::query::contact` (crate notes); parry is the oracle in `tests/membrane_contact.rs`.
//! * **Ends.** The bottom and top rings sit at the platens' z at every step (their z velocity is
//!   zero; the platens are the engine's plane walls [`MembraneSpec::bottom_wall`] and
//!   [`MembraneSpec::top_wall`]); by default they are free radially and tangentially (the membrane slides on lubricated
//!   platens, and no pressure is lost to a radial ring reaction), or held at their initial x, y with
//!   [`EndRings::Fixed`] (a sleeve clamped on end caps of the specimen's diameter). When the platens
//!   move, all nodes are first mapped affinely in z (`z ← z_b + (z − z_b⁰)·H/H⁰`): the membrane is
//!   frictionless and its axial stiffness negligible, so it follows the specimen axially, and the
//!   elasticity then only resolves the non-uniform part. By default ([`MembraneSpec::affine_z`])
//!   the nodes keep that affine z and move only in x, y.
//! * **Integration.** Explicit central differences with the caller's dt, with PFC's local
//!   non-viscous damping `F_d = −α·|F|·sign(v)` per component (α = [`MembraneSpec::damping`]); at
//!   equilibrium it vanishes, so it does not bias the quasi-static state. The node mass is
//!   **scaled** so that dt is half the critical step: `m = K·(dt/(2·0.5))² = K·dt²` with the upper
//!   bound of a node's stiffness `K = 4·π·R_max·E_c + 8·Y·t/(1−ν²) + 2·|p|·ℓ` (contacts, CST
//!   triangles around the node, pressure follower term). The membrane's inertia is irrelevant in a
//!   quasi-static test, so any mass that makes it stable is fine.
//!
//! * **Parallel contacts.** The candidate spheres' contacts are found in parallel (rayon, one task
//!   per sphere writing only its own slots of flat buffers sized at the candidate rebuild); the
//!   reactions are then scattered to the nodes in one serial pass, in sphere order and, for each
//!   sphere, in the order its contacts were accepted: the floating-point sums are those of a serial
//!   loop, the same bits for any number of threads. The rest of the step (elasticity, pressure,
//!   integration) is serial in a fixed order. The buffers are reused, so a step does not allocate
//!   once the candidate list has reached its size.
//!
//! # Use
//!
//! The membrane is a [`Boundary`] that the engine steps (module [`super::boundary`]):
//!
//! ```ignore
//! let spec = MembraneSpec { pressure: 2e6, bottom_wall: 0, top_wall: 1, ..MembraneSpec::default() };
//! let id = engine.add_boundary(Box::new(Membrane::new(&spec, zb, zt)?))?;
//! engine.run_with(n, |e| {
//!     let m = e.boundary::<Membrane>(id).unwrap();
//!     let sigma3 = m.transmitted_stress();
//!     let eps_v = 1.0 - m.enclosed_volume() / v0;
//!     true
//! })?;
//! ```
//!
//! Its stiffness bound for the engine's critical timestep ([`Boundary::stiffness_bound`]): a sphere
//! with n facets within the skin of its surface gets `kt = 2·n·π·R·E_c`, `kr = 0` (see
//! [`Membrane::stiffness_of`]), so a stiff penalty shortens the engine's timestep instead of making
//! it unstable. [`Membrane::step_with`] steps it without an engine (tests, tools).
//!
//! Notes for the caller:
//! * The contact force has no damping and no friction (a lubricated latex sleeve); the sphere
//!   velocities are not used.
//! * A membrane has no bending stiffness: with no pressure and no spheres it wrinkles under any
//!   compression, as a real one does.

use super::boundary::Boundary;
use super::{sign, Particles, Vec3, Wall};
use rayon::prelude::*;
use std::f64::consts::PI;
use std::time::Instant;
use thiserror::Error;

/// Wall time spent in each part of [`Membrane::step`] since the membrane was built [s].
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MembraneTimes {
    /// Rebuild check and rebuilds of the candidate list.
    pub candidates: f64,
    pub elastic_pressure: f64,
    pub contacts: f64,
    pub integrate: f64,
}

/// A bad membrane setting: names the field and the value.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MembraneError {
    #[error("invalid membrane setting {field} = {value}: {why}")]
    InvalidSetting {
        field: &'static str,
        value: f64,
        why: &'static str,
    },
}

/// How the end rings of nodes are held (their z always follows the platens).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum EndRings {
    /// Free in x and y: the ring slides radially on the platen (default).
    #[default]
    RadiallyFree,
    /// Held at their initial x and y.
    Fixed,
}

/// Membrane settings, SI units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MembraneSpec {
    /// Initial radius of the membrane [m] (the specimen's radius): the facets' mid-lines lie on it,
    /// the nodes on the circumscribed circle `radius / cos(π/n_around)` (0.14 % further out for
    /// n = 59), so that spheres touching the cylinder of this radius do not start overlapping the
    /// facets.
    pub radius: f64,
    /// Young's modulus of the rubber Y [Pa].
    pub modulus: f64,
    /// Thickness t [m].
    pub thickness: f64,
    /// Poisson's ratio ν of the rubber, in [0, 0.5].
    pub poisson: f64,
    /// Confining pressure p [Pa] (> 0 pushes inwards).
    pub pressure: f64,
    /// Contact modulus E_c [Pa] of the sphere–membrane penalty, k = π·R·E_c.
    pub contact_modulus: f64,
    /// Target edge length ℓ of the triangles [m].
    pub edge_length: f64,
    /// Local damping coefficient α of the node motion, in [0, 1).
    pub damping: f64,
    /// Verlet skin of the sphere–triangle candidate list [m].
    pub skin: f64,
    /// How the end rings are held radially.
    pub ends: EndRings,
    /// Nodes keep the affine z of the platens (`z = z_b + ζ·(z_t − z_b)`, ζ their rest fraction of
    /// the height) and move only in x and y (default `true`). The membrane is frictionless and its
    /// tangential stiffness Y·t is tiny against p·ℓ, so with free z the nodes slide along a barrel-
    /// shaped specimen towards the ends and the mesh bunches up; a real sleeve is held by friction
    /// and moves with the specimen. `false` lets z move under the forces.
    pub affine_z: bool,
    /// Index among the engine's walls of the bottom platen (a plane wall), whose z the bottom ring
    /// follows when the engine steps the membrane.
    pub bottom_wall: usize,
    /// Index of the top platen (a plane wall).
    pub top_wall: usize,
}

impl Default for MembraneSpec {
    /// A latex sleeve on a φ50 mm core at 1 MPa:
    /// * `modulus` 1.4 MPa: the Young's modulus of latex that ASTM D4767 (consolidated-undrained
    ///   triaxial test) uses in its membrane correction, 1400 kPa (cited from memory, not checked
    ///   against the standard's text here);
    /// * `thickness` 0.5 mm: ASTM D4767 asks for a membrane thickness of at most 1 % of the specimen
    ///   diameter, 0.5 mm at 50 mm (same caveat); rock-core sleeves of neoprene or urethane
    ///   (Hoek cells) are several mm thick and stiffer: set both fields for them;
    /// * `poisson` 0.49: rubber is nearly incompressible;
    /// * `contact_modulus` 1 GPa: a numerical penalty, not the rubber's stiffness (which would let
    ///   the spheres sink millimetres into the sleeve). With R = 1.33 mm, k = 4.2 MN/m and a contact
    ///   carrying p·(2.7 mm)² = 44 N at 6 MPa overlaps 10 µm (0.8 % of R). Keep it at most the engine's
    ///   `ContactModel::modulus` to keep the engine's timestep: the engine's critical timestep counts
    ///   the membrane's stiffness bound ([`Membrane::stiffness_of`]);
    /// * `edge_length` 2.67 mm: the mean sphere diameter for radii 1.0–1.67 mm;
    /// * `damping` 0.7: PFC's default local damping, as the engine;
    /// * `skin` 0.4 mm (≈ 0.3·R_min).
    fn default() -> Self {
        MembraneSpec {
            radius: 0.025,
            modulus: 1.4e6,
            thickness: 0.5e-3,
            poisson: 0.49,
            pressure: 1.0e6,
            contact_modulus: 1.0e9,
            edge_length: 2.67e-3,
            damping: 0.7,
            skin: 0.4e-3,
            ends: EndRings::RadiallyFree,
            affine_z: true,
            bottom_wall: 0,
            top_wall: 1,
        }
    }
}

impl MembraneSpec {
    /// Check every field; the error names the field and its value.
    pub fn validate(&self) -> Result<(), MembraneError> {
        let bad = |field, value, why| Err(MembraneError::InvalidSetting { field, value, why });
        let pos = |x: f64| x > 0.0 && x.is_finite();
        if !pos(self.radius) {
            return bad("radius", self.radius, "must be positive and finite");
        }
        if !pos(self.modulus) {
            return bad("modulus", self.modulus, "must be positive and finite");
        }
        if !pos(self.thickness) {
            return bad("thickness", self.thickness, "must be positive and finite");
        }
        if self.thickness >= self.radius {
            return bad(
                "thickness",
                self.thickness,
                "must be smaller than the radius (a thin membrane)",
            );
        }
        if !(0.0..=0.5).contains(&self.poisson) {
            return bad("poisson", self.poisson, "must be in [0, 0.5]");
        }
        if !self.pressure.is_finite() {
            return bad("pressure", self.pressure, "must be finite");
        }
        if !pos(self.contact_modulus) {
            return bad(
                "contact_modulus",
                self.contact_modulus,
                "must be positive and finite",
            );
        }
        if !pos(self.edge_length) {
            return bad(
                "edge_length",
                self.edge_length,
                "must be positive and finite",
            );
        }
        if self.edge_length > self.radius {
            return bad(
                "edge_length",
                self.edge_length,
                "must not exceed the radius (at least 6 nodes around)",
            );
        }
        if !(0.0..1.0).contains(&self.damping) {
            return bad("damping", self.damping, "must be in [0, 1)");
        }
        if !pos(self.skin) {
            return bad("skin", self.skin, "must be positive and finite");
        }
        Ok(())
    }
}

/// Which feature of a triangle a closest point lies on (local vertex numbers 0, 1, 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum TriFeature {
    Face,
    Edge(u8, u8),
    Vertex(u8),
}

/// Closest point of triangle (a, b, c) to p (Ericson, *Real-Time Collision Detection*, §5.1.5),
/// with its barycentric weights (wa, wb, wc; sum 1, all ≥ 0) and the feature it lies on.
#[inline]
pub fn closest_point_on_triangle(
    p: &Vec3,
    a: &Vec3,
    b: &Vec3,
    c: &Vec3,
) -> (Vec3, [f64; 3], TriFeature) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (*a, [1.0, 0.0, 0.0], TriFeature::Vertex(0));
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (*b, [0.0, 1.0, 0.0], TriFeature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, [1.0 - v, v, 0.0], TriFeature::Edge(0, 1));
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (*c, [0.0, 0.0, 1.0], TriFeature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, [1.0 - w, 0.0, w], TriFeature::Edge(0, 2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [0.0, 1.0 - w, w], TriFeature::Edge(1, 2));
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, [1.0 - v - w, v, w], TriFeature::Face)
}

/// A sphere–triangle contact.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TriContact {
    /// Overlap δ = R − d > 0 [m].
    pub overlap: f64,
    /// Unit normal from the contact point on the triangle to the sphere centre.
    pub normal: Vec3,
    /// Closest point of the triangle to the centre.
    pub point: Vec3,
    /// Barycentric weights of `point`.
    pub bary: [f64; 3],
    pub feature: TriFeature,
}

/// Contact of a sphere (centre, radius) with triangle (a, b, c), or None if they do not overlap
/// (or the centre lies exactly on the triangle, where no normal is defined).
#[inline]
pub fn sphere_triangle_contact(
    centre: &Vec3,
    radius: f64,
    a: &Vec3,
    b: &Vec3,
    c: &Vec3,
) -> Option<TriContact> {
    let (q, bary, feature) = closest_point_on_triangle(centre, a, b, c);
    let d = centre - q;
    let d2 = d.norm_squared();
    if d2 >= radius * radius || d2 == 0.0 {
        return None;
    }
    let dist = d2.sqrt();
    Some(TriContact {
        overlap: radius - dist,
        normal: d / dist,
        point: q,
        bary,
        feature,
    })
}

/// Safety factor of the node mass scaling: dt = SAFETY × critical step.
const SAFETY: f64 = 0.5;

/// Two contacts of one sphere whose normals are closer than this cosine (25.8°) are one touch.
const MERGE_COS: f64 = 0.9;

/// One contact found for a candidate sphere.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
struct Pending {
    tri: u32,
    c: TriContact,
}

const NO_PENDING: Pending = Pending {
    tri: 0,
    c: TriContact {
        overlap: 0.0,
        normal: Vec3::new(0.0, 0.0, 0.0),
        point: Vec3::new(0.0, 0.0, 0.0),
        bary: [0.0; 3],
        feature: TriFeature::Face,
    },
};

/// What the parallel contact pass writes per candidate sphere: its accepted contacts (the first
/// `accepted` of its slots in `pending`) and the sum of their forces on the sphere.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
struct SphereOut {
    accepted: u32,
    force: Vec3,
}

/// The flexible membrane. See the module docs for the model.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Membrane {
    spec: MembraneSpec,
    n_around: usize,
    n_rings: usize,
    x: Vec<Vec3>,
    v: Vec<Vec3>,
    f: Vec<Vec3>,
    /// initial positions (x, y used by fixed end rings)
    x0: Vec<Vec3>,
    tris: Vec<[u32; 3]>,
    /// D_m⁻¹ of each triangle, row-major [b00, b01, b10, b11]
    dm_inv: Vec<[f64; 4]>,
    /// rest area A₀
    area0: Vec<f64>,
    z_bottom: f64,
    z_top: f64,
    pressure: f64,
    // candidate list (CSR by sphere)
    cand_sphere: Vec<u32>,
    cand_start: Vec<u32>,
    cand_tri: Vec<u32>,
    ref_nodes: Vec<Vec3>,
    ref_spheres: Vec<Vec3>,
    n_particles: usize,
    r_max: f64,
    rebuilds: u64,
    // grid scratch
    grid_start: Vec<u32>,
    grid_tri: Vec<u32>,
    tri_box: Vec<(Vec3, Vec3)>,
    /// unit outward normals of the triangles in this step
    tri_n: Vec<Vec3>,
    /// `stride` slots per candidate sphere (its contacts found this step, accepted ones first)
    pending: Vec<Pending>,
    /// most candidate triangles of one sphere
    stride: usize,
    sphere_out: Vec<SphereOut>,
    // last-step outputs
    contacts: usize,
    radial_force: f64,
    lateral_area: f64,
    steps: u64,
    times: MembraneTimes,
}

impl Membrane {
    /// Build the membrane at rest (unstrained) on a cylinder of `spec.radius` around the z axis
    /// through x = y = 0, from `z_bottom` to `z_top`.
    pub fn new(spec: &MembraneSpec, z_bottom: f64, z_top: f64) -> Result<Self, MembraneError> {
        spec.validate()?;
        let h = z_top - z_bottom;
        if !(h > 0.0 && h.is_finite() && z_bottom.is_finite()) {
            return Err(MembraneError::InvalidSetting {
                field: "z_top - z_bottom",
                value: h,
                why: "the height must be positive and finite",
            });
        }
        let n_around = ((2.0 * PI * spec.radius / spec.edge_length).round() as usize).max(6);
        // nodes on the circumscribed circle, so that the facets' mid-lines lie on r = radius
        let r = spec.radius / (PI / n_around as f64).cos();
        let n_seg = ((h / (spec.edge_length * 3f64.sqrt() / 2.0)).round() as usize).max(1);
        let n_rings = n_seg + 1;
        let mut x = Vec::with_capacity(n_around * n_rings);
        for j in 0..n_rings {
            let z = z_bottom + h * j as f64 / n_seg as f64;
            let shift = 0.5 * (j % 2) as f64;
            for i in 0..n_around {
                let th = 2.0 * PI * (i as f64 + shift) / n_around as f64;
                x.push(Vec3::new(r * th.cos(), r * th.sin(), z));
            }
        }
        let id = |j: usize, i: usize| (j * n_around + i % n_around) as u32;
        let mut tris = Vec::with_capacity(2 * n_around * n_seg);
        for j in 0..n_seg {
            for i in 0..n_around {
                if j % 2 == 0 {
                    tris.push([id(j, i), id(j, i + 1), id(j + 1, i)]);
                    tris.push([id(j, i + 1), id(j + 1, i + 1), id(j + 1, i)]);
                } else {
                    tris.push([id(j, i), id(j + 1, i + 1), id(j + 1, i)]);
                    tris.push([id(j, i), id(j, i + 1), id(j + 1, i + 1)]);
                }
            }
        }
        let mut dm_inv = Vec::with_capacity(tris.len());
        let mut area0 = Vec::with_capacity(tris.len());
        for t in tris.iter_mut() {
            let (a, b, c) = (x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]);
            let n = (b - a).cross(&(c - a));
            let centre = (a + b + c) / 3.0;
            if n.x * centre.x + n.y * centre.y < 0.0 {
                t.swap(1, 2);
            }
            let (a, b, c) = (x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]);
            let d1 = b - a;
            let d2 = c - a;
            let n = d1.cross(&d2);
            let e1 = d1.normalize();
            let e2 = n.normalize().cross(&e1);
            // D_m = [[|d1|, d2·e1], [0, d2·e2]]
            let (m00, m01, m11) = (d1.norm(), d2.dot(&e1), d2.dot(&e2));
            dm_inv.push([1.0 / m00, -m01 / (m00 * m11), 0.0, 1.0 / m11]);
            area0.push(0.5 * n.norm());
        }
        let nn = x.len();
        let ntri = tris.len();
        Ok(Membrane {
            spec: *spec,
            n_around,
            n_rings,
            v: vec![Vec3::zeros(); nn],
            f: vec![Vec3::zeros(); nn],
            x0: x.clone(),
            ref_nodes: x.clone(),
            x,
            tris,
            dm_inv,
            area0,
            z_bottom,
            z_top,
            pressure: spec.pressure,
            cand_sphere: Vec::new(),
            cand_start: vec![0],
            cand_tri: Vec::new(),
            ref_spheres: Vec::new(),
            n_particles: usize::MAX,
            r_max: 0.0,
            rebuilds: 0,
            grid_start: Vec::new(),
            grid_tri: Vec::new(),
            tri_box: Vec::new(),
            tri_n: vec![Vec3::zeros(); ntri],
            pending: Vec::new(),
            stride: 0,
            sphere_out: Vec::new(),
            contacts: 0,
            radial_force: 0.0,
            lateral_area: 2.0 * PI * r * h,
            steps: 0,
            times: MembraneTimes::default(),
        })
    }

    /// Set the confining pressure p [Pa] (> 0 inwards).
    pub fn set_pressure(&mut self, p: f64) {
        self.pressure = p;
    }
    /// The confining pressure p [Pa].
    pub fn pressure(&self) -> f64 {
        self.pressure
    }
    pub fn spec(&self) -> &MembraneSpec {
        &self.spec
    }
    /// Nodes around and rings along: node (ring j, k) is `j·n_around + k`, ring 0 at the bottom.
    pub fn grid_size(&self) -> (usize, usize) {
        (self.n_around, self.n_rings)
    }

    /// Node mass [kg] used with timestep dt: `m = K·(dt/(2·SAFETY))²` (module docs).
    pub fn node_mass(&self, dt: f64) -> f64 {
        let s = &self.spec;
        let k = 4.0 * PI * self.r_max * s.contact_modulus
            + 8.0 * s.modulus * s.thickness / (1.0 - s.poisson * s.poisson)
            + 2.0 * self.pressure.abs() * s.edge_length;
        k * (dt / (2.0 * SAFETY)).powi(2)
    }

    /// One membrane step: contact forces between the membrane and the spheres are **added** into
    /// `force` (one entry per particle), their reactions go to the nodes with the pressure and the
    /// elastic forces, and the nodes take one explicit step of `dt`; the end rings follow
    /// `z_bottom` and `z_top`. The engine calls it through [`Boundary::step`] with the platens' z;
    /// call it directly to step a membrane without an engine.
    pub fn step_with(
        &mut self,
        particles: &Particles,
        dt: f64,
        z_bottom: f64,
        z_top: f64,
        force: &mut [Vec3],
    ) {
        self.steps += 1;
        // 1. follow the platens: affine map in z
        if z_bottom != self.z_bottom || z_top != self.z_top {
            let s = (z_top - z_bottom) / (self.z_top - self.z_bottom);
            let zb0 = self.z_bottom;
            for x in self.x.iter_mut() {
                x.z = z_bottom + (x.z - zb0) * s;
            }
            self.z_bottom = z_bottom;
            self.z_top = z_top;
        }
        let nn = self.x.len();
        let top0 = nn - self.n_around;
        for k in 0..self.n_around {
            self.x[k].z = z_bottom;
            self.x[top0 + k].z = z_top;
        }
        // 2. candidates
        let t0 = Instant::now();
        if self.needs_rebuild(particles) {
            self.rebuild(particles);
        }
        let t1 = Instant::now();
        // 3. elasticity and pressure
        for f in self.f.iter_mut() {
            *f = Vec3::zeros();
        }
        self.elastic_and_pressure();
        let t2 = Instant::now();
        // 4. contacts
        self.contact_forces(particles, force);
        let t3 = Instant::now();
        // 5. integrate the nodes
        let m = self.node_mass(dt);
        let alpha = self.spec.damping;
        let fixed_ends = self.spec.ends == EndRings::Fixed;
        let affine_z = self.spec.affine_z;
        for k in 0..nn {
            let ring = k / self.n_around;
            let end = ring == 0 || ring + 1 == self.n_rings;
            let f = self.f[k];
            let v = &mut self.v[k];
            for c in 0..3 {
                let fd = -alpha * f[c].abs() * sign(v[c]);
                v[c] += (f[c] + fd) * dt / m;
            }
            if end || affine_z {
                v.z = 0.0;
            }
            if end && fixed_ends {
                *v = Vec3::zeros();
            }
            self.x[k] += *v * dt;
            if end && fixed_ends {
                self.x[k].x = self.x0[k].x;
                self.x[k].y = self.x0[k].y;
            }
        }
        let t4 = Instant::now();
        let tm = &mut self.times;
        tm.candidates += (t1 - t0).as_secs_f64();
        tm.elastic_pressure += (t2 - t1).as_secs_f64();
        tm.contacts += (t3 - t2).as_secs_f64();
        tm.integrate += (t4 - t3).as_secs_f64();
    }

    fn needs_rebuild(&self, p: &Particles) -> bool {
        if p.len() != self.n_particles {
            return true;
        }
        let dn = self
            .x
            .iter()
            .zip(&self.ref_nodes)
            .map(|(a, b)| (a - b).norm_squared())
            .fold(0.0, f64::max);
        let ds = p
            .pos
            .iter()
            .zip(&self.ref_spheres)
            .map(|(a, b)| (a - b).norm_squared())
            .fold(0.0, f64::max);
        dn.sqrt() + ds.sqrt() > self.spec.skin
    }

    /// Rebuild the candidate pairs: a uniform grid of the triangles, each inserted in every cell
    /// its box (grown by R_max + skin) overlaps; each sphere tests the triangles of its cell.
    fn rebuild(&mut self, p: &Particles) {
        self.rebuilds += 1;
        self.n_particles = p.len();
        self.ref_nodes.clear();
        self.ref_nodes.extend_from_slice(&self.x);
        self.ref_spheres.clear();
        self.ref_spheres.extend_from_slice(&p.pos);
        self.cand_sphere.clear();
        self.cand_tri.clear();
        self.cand_start.clear();
        self.cand_start.push(0);
        self.r_max = p.radius.iter().copied().fold(0.0, f64::max);
        if p.is_empty() {
            self.size_contact_buffers();
            return;
        }
        let skin = self.spec.skin;
        let margin = self.r_max + skin;
        let mut lo = Vec3::repeat(f64::MAX);
        let mut hi = Vec3::repeat(f64::MIN);
        for x in &self.x {
            lo = lo.inf(x);
            hi = hi.sup(x);
        }
        lo -= Vec3::repeat(margin);
        hi += Vec3::repeat(margin);
        let ext = hi - lo;
        let mut cell = (2.0 * margin).max(1.5 * self.spec.edge_length);
        // at most ~1e6 cells
        while (ext.x / cell).ceil() * (ext.y / cell).ceil() * (ext.z / cell).ceil() > 1e6 {
            cell *= 1.5;
        }
        let dims = [
            ((ext.x / cell).ceil() as usize).max(1),
            ((ext.y / cell).ceil() as usize).max(1),
            ((ext.z / cell).ceil() as usize).max(1),
        ];
        let ncell = dims[0] * dims[1] * dims[2];
        let cidx = |v: f64, lo: f64, d: usize| {
            (((v - lo) / cell) as isize).clamp(0, d as isize - 1) as usize
        };
        // counting sort of triangles into cells
        self.grid_start.clear();
        self.grid_start.resize(ncell + 1, 0);
        self.tri_box.clear();
        for tri in &self.tris {
            let (a, b, c) = (
                self.x[tri[0] as usize],
                self.x[tri[1] as usize],
                self.x[tri[2] as usize],
            );
            self.tri_box.push((a.inf(&b).inf(&c), a.sup(&b).sup(&c)));
        }
        for pass in 0..2 {
            if pass == 1 {
                let mut acc = 0u32;
                for s in self.grid_start.iter_mut() {
                    let c = *s;
                    *s = acc;
                    acc += c;
                }
                self.grid_tri.clear();
                self.grid_tri.resize(acc as usize, 0);
            }
            for (t, &(blo, bhi)) in self.tri_box.iter().enumerate() {
                let tlo = blo - Vec3::repeat(margin);
                let thi = bhi + Vec3::repeat(margin);
                let (i0, i1) = (cidx(tlo.x, lo.x, dims[0]), cidx(thi.x, lo.x, dims[0]));
                let (j0, j1) = (cidx(tlo.y, lo.y, dims[1]), cidx(thi.y, lo.y, dims[1]));
                let (k0, k1) = (cidx(tlo.z, lo.z, dims[2]), cidx(thi.z, lo.z, dims[2]));
                for k in k0..=k1 {
                    for j in j0..=j1 {
                        for i in i0..=i1 {
                            let cid = (k * dims[1] + j) * dims[0] + i;
                            if pass == 0 {
                                self.grid_start[cid + 1] += 1;
                            } else {
                                let slot = self.grid_start[cid + 1];
                                self.grid_tri[slot as usize] = t as u32;
                                self.grid_start[cid + 1] += 1;
                            }
                        }
                    }
                }
            }
        }
        // after pass 1, grid_start[c+1] is the end of cell c and grid_start[c] its start
        for (s, xs) in p.pos.iter().enumerate() {
            let r = p.radius[s];
            if xs.x < lo.x
                || xs.y < lo.y
                || xs.z < lo.z
                || xs.x > hi.x
                || xs.y > hi.y
                || xs.z > hi.z
            {
                continue;
            }
            let cid = (cidx(xs.z, lo.z, dims[2]) * dims[1] + cidx(xs.y, lo.y, dims[1])) * dims[0]
                + cidx(xs.x, lo.x, dims[0]);
            let (a0, a1) = (self.grid_start[cid], self.grid_start[cid + 1]);
            let before = self.cand_tri.len();
            let reach = (r + skin) * (r + skin);
            for &t in &self.grid_tri[a0 as usize..a1 as usize] {
                // cheap cull: distance from the centre to the triangle's box
                let (blo, bhi) = self.tri_box[t as usize];
                let gap = (blo - xs).sup(&(xs - bhi)).sup(&Vec3::zeros());
                if gap.norm_squared() >= reach {
                    continue;
                }
                let tri = self.tris[t as usize];
                let (q, _, _) = closest_point_on_triangle(
                    xs,
                    &self.x[tri[0] as usize],
                    &self.x[tri[1] as usize],
                    &self.x[tri[2] as usize],
                );
                if (xs - q).norm_squared() < reach {
                    self.cand_tri.push(t);
                }
            }
            if self.cand_tri.len() > before {
                self.cand_sphere.push(s as u32);
                self.cand_start.push(self.cand_tri.len() as u32);
            }
        }
        self.size_contact_buffers();
    }

    /// Size the contact pass's per-sphere buffers to the candidate list.
    fn size_contact_buffers(&mut self) {
        self.stride = self
            .cand_start
            .windows(2)
            .map(|w| (w[1] - w[0]) as usize)
            .max()
            .unwrap_or(0);
        let ns = self.cand_sphere.len();
        self.pending.clear();
        self.pending.resize(ns * self.stride, NO_PENDING);
        self.sphere_out.clear();
        self.sphere_out.resize(ns, SphereOut::default());
    }

    /// CST Saint-Venant–Kirchhoff forces and the pressure on every triangle; also the radially
    /// projected lateral area Σ a·ê_r.
    fn elastic_and_pressure(&mut self) {
        let s = &self.spec;
        let yc = s.modulus / (1.0 - s.poisson * s.poisson);
        let nu = s.poisson;
        let p3 = self.pressure / 3.0;
        let mut lat = 0.0;
        for (t, tri) in self.tris.iter().enumerate() {
            let [i0, i1, i2] = tri.map(|i| i as usize);
            let (x0, x1, x2) = (self.x[i0], self.x[i1], self.x[i2]);
            let d1 = x1 - x0;
            let d2 = x2 - x0;
            let [b00, b01, b10, b11] = self.dm_inv[t];
            // F = [d1 d2]·B
            let fc1 = d1 * b00 + d2 * b10;
            let fc2 = d1 * b01 + d2 * b11;
            let e11 = 0.5 * (fc1.dot(&fc1) - 1.0);
            let e22 = 0.5 * (fc2.dot(&fc2) - 1.0);
            let e12 = 0.5 * fc1.dot(&fc2);
            let s11 = yc * (e11 + nu * e22);
            let s22 = yc * (e22 + nu * e11);
            let s12 = yc * (1.0 - nu) * e12;
            let p1 = fc1 * s11 + fc2 * s12;
            let p2 = fc1 * s12 + fc2 * s22;
            let w = -self.area0[t] * s.thickness;
            let h1 = (p1 * b00 + p2 * b01) * w;
            let h2 = (p1 * b10 + p2 * b11) * w;
            // pressure along the current area vector
            let a = d1.cross(&d2) * 0.5;
            let an = a.norm();
            self.tri_n[t] = if an > 0.0 { a / an } else { Vec3::zeros() };
            let fp = a * (-p3);
            self.f[i0] += fp - h1 - h2;
            self.f[i1] += fp + h1;
            self.f[i2] += fp + h2;
            let c = (x0 + x1 + x2) / 3.0;
            let rho = (c.x * c.x + c.y * c.y).sqrt();
            if rho > 0.0 {
                lat += (a.x * c.x + a.y * c.y) / rho;
            }
        }
        self.lateral_area = lat;
    }

    /// Contacts of the candidate spheres: found in parallel, one task per sphere writing only its
    /// own slots; then the reactions go to the nodes in one serial pass, in sphere order and in the
    /// order each sphere's contacts were accepted (the sums of a serial loop, bit for bit).
    fn contact_forces(&mut self, particles: &Particles, force: &mut [Vec3]) {
        let e_c = self.spec.contact_modulus;
        let stride = self.stride.max(1);
        let (tris, x, tri_n) = (&self.tris, &self.x, &self.tri_n);
        let (cand_sphere, cand_start, cand_tri) =
            (&self.cand_sphere, &self.cand_start, &self.cand_tri);
        self.pending
            .par_chunks_mut(stride)
            .zip(self.sphere_out.par_iter_mut())
            .enumerate()
            .with_min_len(32)
            .for_each(|(ci, (slots, out))| {
                let s = cand_sphere[ci] as usize;
                let (a0, a1) = (cand_start[ci] as usize, cand_start[ci + 1] as usize);
                *out = sphere_contacts(
                    &particles.pos[s],
                    particles.radius[s],
                    e_c,
                    &cand_tri[a0..a1],
                    tris,
                    x,
                    tri_n,
                    slots,
                );
            });
        let mut count = 0usize;
        let mut radial = 0.0;
        for (ci, &s) in self.cand_sphere.iter().enumerate() {
            let out = self.sphere_out[ci];
            if out.accepted == 0 {
                continue;
            }
            let s = s as usize;
            let xs = particles.pos[s];
            let r = particles.radius[s];
            let base = ci * stride;
            for pk in &self.pending[base..base + out.accepted as usize] {
                let fc = pk.c.normal * (PI * r * e_c * pk.c.overlap);
                let tri = self.tris[pk.tri as usize];
                for (n, w) in tri.iter().zip(pk.c.bary) {
                    self.f[*n as usize] -= fc * w;
                }
                count += 1;
            }
            force[s] += out.force;
            let rho = (xs.x * xs.x + xs.y * xs.y).sqrt();
            if rho > 0.0 {
                radial -= (out.force.x * xs.x + out.force.y * xs.y) / rho;
            }
        }
        self.contacts = count;
        self.radial_force = radial;
    }

    /// Upper bound of the translational stiffness [N/m] the membrane presents to sphere `i` until
    /// the spheres or the membrane have moved by `skin`: `kt = 2·n·k`, with k = π·R·E_c a contact's
    /// normal stiffness and n the number of facets within `skin` of the sphere's surface now.
    ///
    /// * Each accepted contact is one of those n facets, and merging only removes contacts: n
    ///   counts as if none merged, so it holds for a membrane folded round the sphere as for a
    ///   sphere over a node (where up to 6 facets are near but only one contact is kept).
    /// * A contact's energy ½k·δ² has the Hessian k·n̂n̂ᵀ + (k·δ/d)·(I − n̂n̂ᵀ) in the sphere's
    ///   displacement (d = R − δ the distance to the closest point, the second term for an edge or
    ///   vertex contact whose normal turns with the sphere): its largest eigenvalue is k while
    ///   δ ≤ R/2 (δ ≈ 1 % of R at 6 MPa).
    /// * The nodes are movable, so a contact is a spring between two bodies: k(Δu·n̂)² ≤
    ///   2k(|u_s|² + |u_node|²), the sphere's share being 2k, as for a sphere–sphere pair in
    ///   [`super::Engine::critical_timestep`] (the nodes' own stability comes from their mass
    ///   scaling).
    /// * Frictionless and through the centre: no torque, kr = 0.
    ///
    /// The facets are those of the candidate list (within R + [`MembraneSpec::skin`] at its last
    /// rebuild), or all of them before the first step. As for the engine's moving walls, a
    /// membrane moving towards a sphere by more than the skin before the next rebuild can touch a
    /// sphere that was not counted.
    pub fn stiffness_of(&self, i: usize, particles: &Particles, skin: f64) -> f64 {
        let xs = particles.pos[i];
        let r = particles.radius[i];
        let reach = (r + skin) * (r + skin);
        let near = |t: u32| {
            let tri = self.tris[t as usize];
            let (q, _, _) = closest_point_on_triangle(
                &xs,
                &self.x[tri[0] as usize],
                &self.x[tri[1] as usize],
                &self.x[tri[2] as usize],
            );
            (xs - q).norm_squared() < reach
        };
        let n = if particles.len() == self.n_particles {
            match self.cand_sphere.binary_search(&(i as u32)) {
                Ok(ci) => {
                    let (a0, a1) = (
                        self.cand_start[ci] as usize,
                        self.cand_start[ci + 1] as usize,
                    );
                    self.cand_tri[a0..a1].iter().filter(|&&t| near(t)).count()
                }
                Err(_) => 0,
            }
        } else {
            (0..self.tris.len() as u32).filter(|&t| near(t)).count()
        };
        2.0 * n as f64 * PI * r * self.spec.contact_modulus
    }

    /// Confining stress transmitted to the spheres in the last step [Pa]: the inward radial
    /// components of the contact forces on the spheres, summed, over the current lateral area
    /// (the radially projected area Σ a·ê_r of the triangles, on which p acts radially; so that
    /// `transmitted_stress() / pressure()` is the share of the pressure that reaches the specimen).
    pub fn transmitted_stress(&self) -> f64 {
        if self.lateral_area > 0.0 {
            self.radial_force / self.lateral_area
        } else {
            0.0
        }
    }
    /// Total inward radial contact force on the spheres in the last step [N].
    pub fn radial_force(&self) -> f64 {
        self.radial_force
    }
    /// Radially projected lateral area Σ a·ê_r of the membrane in the last step [m²].
    pub fn lateral_area(&self) -> f64 {
        self.lateral_area
    }
    /// Volume inside the membrane between the platens [m³], by the divergence theorem with the
    /// field (x, y, 0)/2 (zero flux through the flat ends): `V = Σ ½·(c_x·a_x + c_y·a_y)` over the
    /// triangles (c centroid, a outward area vector); exact for the faceted surface.
    pub fn enclosed_volume(&self) -> f64 {
        let mut v = 0.0;
        for tri in &self.tris {
            let (a, b, c) = (
                self.x[tri[0] as usize],
                self.x[tri[1] as usize],
                self.x[tri[2] as usize],
            );
            let ar = (b - a).cross(&(c - a)) * 0.5;
            let ce = (a + b + c) / 3.0;
            v += 0.5 * (ce.x * ar.x + ce.y * ar.y);
        }
        v
    }
    /// Mean distance of the nodes from the axis [m] (for the lateral strain).
    pub fn mean_radius(&self) -> f64 {
        let s: f64 = self.x.iter().map(|x| (x.x * x.x + x.y * x.y).sqrt()).sum();
        s / self.x.len() as f64
    }
    /// Mean distance from the axis of the nodes of ring j (0 = bottom) [m]: the bulge profile.
    pub fn ring_radius(&self, j: usize) -> f64 {
        let r = &self.x[j * self.n_around..(j + 1) * self.n_around];
        r.iter()
            .map(|x| (x.x * x.x + x.y * x.y).sqrt())
            .sum::<f64>()
            / self.n_around as f64
    }
    /// How many of `particles` have their centre outside the membrane: below its bottom ring or
    /// above its top ring (beyond the platens it spans), or outside the tube its triangles make.
    /// The last is decided by parity, as for any closed surface: a horizontal ray from the centre
    /// radially outwards crosses the tube an odd number of times from inside, an even number
    /// (0, or 2 where the rubber has folded round the sphere) from outside. So it holds for a
    /// dented, folded or tangled mesh, where a sphere has passed between nodes pushed into the
    /// specimen. Cost O(spheres + triangles): the triangles are binned by angle and height.
    pub fn spheres_outside(&self, particles: &Particles) -> usize {
        let n = self.n_around;
        let ring_z =
            |j: usize| self.x[j * n..(j + 1) * n].iter().map(|p| p.z).sum::<f64>() / n as f64;
        let (z_lo, z_hi) = (ring_z(0), ring_z(self.n_rings - 1));
        let bins = TriangleBins::new(&self.x, &self.tris, n, self.n_rings - 1, z_lo, z_hi);
        particles
            .pos
            .iter()
            .filter(|p| {
                if !(p.z >= z_lo && p.z <= z_hi) {
                    return true;
                }
                // the ray's direction: radial, or along x on the axis; nudged off the exact
                // angle of the mesh's nodes so that it does not run through a vertex
                let th = p.y.atan2(p.x) + 1e-7;
                let d = Vec3::new(th.cos(), th.sin(), 0.0);
                let hits = bins
                    .near(th, p.z)
                    .filter(|&&t| {
                        let [a, b, c] = self.tris[t as usize].map(|i| self.x[i as usize]);
                        ray_hits_triangle(p, &d, &a, &b, &c)
                    })
                    .count();
                hits % 2 == 0
            })
            .count()
    }
    /// Move node `i` to `x` (tools and tests: a dented or folded membrane); the contact
    /// candidates are rebuilt at the next step.
    pub fn set_vertex(&mut self, i: usize, x: Vec3) {
        self.x[i] = x;
        self.invalidate_candidates();
    }
    pub fn vertices(&self) -> &[Vec3] {
        &self.x
    }
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.tris
    }
    /// Node velocities [m/s].
    pub fn velocities(&self) -> &[Vec3] {
        &self.v
    }
    /// Sphere–triangle contacts in the last step.
    pub fn contacts(&self) -> usize {
        self.contacts
    }
    /// Spheres in the candidate list (those near the membrane).
    pub fn candidate_spheres(&self) -> usize {
        self.cand_sphere.len()
    }
    /// Sphere–triangle pairs in the candidate list.
    pub fn candidate_pairs(&self) -> usize {
        self.cand_tri.len()
    }
    /// Wall time per part of the step so far.
    pub fn times(&self) -> MembraneTimes {
        self.times
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Make the next step rebuild the candidate list (e.g. after spheres were moved or removed
    /// from outside the engine).
    pub fn invalidate_candidates(&mut self) {
        self.n_particles = usize::MAX;
    }
    /// Candidate-list rebuilds so far.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }
}

/// The contacts of one sphere with its candidate triangles: deepest first (ties by triangle
/// index: deterministic); a contact whose normal is within MERGE_COS of an accepted one is the
/// same touch seen by a neighbouring facet. The accepted contacts end up first in `slots`, in the
/// order they were accepted; returns how many and the sum of their forces on the sphere.
#[allow(clippy::too_many_arguments)]
#[inline]
fn sphere_contacts(
    xs: &Vec3,
    r: f64,
    e_c: f64,
    cands: &[u32],
    tris: &[[u32; 3]],
    x: &[Vec3],
    tri_n: &[Vec3],
    slots: &mut [Pending],
) -> SphereOut {
    let mut np = 0;
    for &t in cands {
        let tri = tris[t as usize];
        // cheap cull: farther than R from the triangle's plane means no contact
        let x0 = &x[tri[0] as usize];
        if tri_n[t as usize].dot(&(xs - x0)).abs() >= r {
            continue;
        }
        let Some(c) = sphere_triangle_contact(
            xs,
            r,
            &x[tri[0] as usize],
            &x[tri[1] as usize],
            &x[tri[2] as usize],
        ) else {
            continue;
        };
        slots[np] = Pending { tri: t, c };
        np += 1;
    }
    let pending = &mut slots[..np];
    pending.sort_unstable_by(|a, b| b.c.overlap.total_cmp(&a.c.overlap).then(a.tri.cmp(&b.tri)));
    let mut fsum = Vec3::zeros();
    let mut n_acc = 0usize;
    for k in 0..pending.len() {
        let pk = pending[k];
        if pending[..n_acc]
            .iter()
            .any(|q| q.c.normal.dot(&pk.c.normal) > MERGE_COS)
        {
            continue;
        }
        pending.swap(n_acc, k);
        n_acc += 1;
        fsum += pk.c.normal * (PI * r * e_c * pk.c.overlap);
    }
    SphereOut {
        accepted: n_acc as u32,
        force: fsum,
    }
}

impl Boundary for Membrane {
    /// Follows the platens (the plane walls [`MembraneSpec::bottom_wall`] and
    /// [`MembraneSpec::top_wall`]) and takes one [`Membrane::step_with`].
    fn step(&mut self, particles: &Particles, walls: &[Wall], dt: f64, force: &mut [Vec3]) {
        let z = |k: usize| {
            walls.get(k).and_then(Wall::plane_z).unwrap_or_else(|| {
                panic!("membrane: wall {k} is not one of the engine's plane walls (its platens)")
            })
        };
        let (zb, zt) = (z(self.spec.bottom_wall), z(self.spec.top_wall));
        self.step_with(particles, dt, zb, zt, force);
    }
    /// `(`[`Membrane::stiffness_of`]`, 0)`.
    fn stiffness_bound(&self, i: usize, particles: &Particles, skin: f64) -> (f64, f64) {
        (self.stiffness_of(i, particles, skin), 0.0)
    }
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

/// The membrane's triangles binned by angle about the axis and height, for
/// [`Membrane::spheres_outside`]: a triangle goes into every bin its (angle, z) extent touches;
/// one that spans more than half a turn (near the axis, or tangled) into a list every query sees.
struct TriangleBins {
    n_th: usize,
    n_z: usize,
    z_lo: f64,
    dz: f64,
    /// CSR: the triangles of bin (i_th, i_z) are items[start[b]..start[b + 1]], b = i_z·n_th + i_th.
    start: Vec<usize>,
    items: Vec<u32>,
    wide: Vec<u32>,
}

impl TriangleBins {
    fn new(x: &[Vec3], tris: &[[u32; 3]], n_th: usize, n_z: usize, z_lo: f64, z_hi: f64) -> Self {
        let (n_th, n_z) = (n_th.max(1), n_z.max(1));
        let dz = ((z_hi - z_lo) / n_z as f64).max(f64::MIN_POSITIVE);
        let tau = 2.0 * PI;
        let dth = tau / n_th as f64;
        let mut pairs: Vec<(usize, u32)> = Vec::new();
        let mut wide = Vec::new();
        for (t, tri) in tris.iter().enumerate() {
            let p = tri.map(|i| x[i as usize]);
            // angles unwrapped about the first node's
            let t0 = p[0].y.atan2(p[0].x);
            let th = p.map(|q| {
                let mut a = q.y.atan2(q.x) - t0;
                a -= tau * (a / tau).round();
                t0 + a
            });
            let (lo, hi) = (
                th.iter().cloned().fold(f64::MAX, f64::min),
                th.iter().cloned().fold(f64::MIN, f64::max),
            );
            if hi - lo > PI || p.iter().any(|q| q.x.hypot(q.y) < 1e-9) {
                wide.push(t as u32);
                continue;
            }
            let zs = p.map(|q| q.z);
            let z0 = ((zs.iter().cloned().fold(f64::MAX, f64::min) - z_lo) / dz).floor();
            let z1 = ((zs.iter().cloned().fold(f64::MIN, f64::max) - z_lo) / dz).floor();
            let (z0, z1) = (
                z0.clamp(0.0, (n_z - 1) as f64) as usize,
                z1.clamp(0.0, (n_z - 1) as f64) as usize,
            );
            let (a0, a1) = ((lo / dth).floor() as i64, (hi / dth).floor() as i64);
            for iz in z0..=z1 {
                for ia in a0..=a1 {
                    let ith = ia.rem_euclid(n_th as i64) as usize;
                    pairs.push((iz * n_th + ith, t as u32));
                }
            }
        }
        let nb = n_th * n_z;
        let mut start = vec![0usize; nb + 1];
        for &(b, _) in &pairs {
            start[b + 1] += 1;
        }
        for b in 0..nb {
            start[b + 1] += start[b];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; pairs.len()];
        for &(b, t) in &pairs {
            items[fill[b]] = t;
            fill[b] += 1;
        }
        TriangleBins {
            n_th,
            n_z,
            z_lo,
            dz,
            start,
            items,
            wide,
        }
    }

    /// The triangles a horizontal ray at angle `th` [rad] and height `z` can cross.
    fn near(&self, th: f64, z: f64) -> impl Iterator<Item = &u32> {
        let dth = 2.0 * PI / self.n_th as f64;
        let ith = ((th / dth).floor() as i64).rem_euclid(self.n_th as i64) as usize;
        let iz = (((z - self.z_lo) / self.dz).floor().max(0.0) as usize).min(self.n_z - 1);
        let b = iz * self.n_th + ith;
        self.items[self.start[b]..self.start[b + 1]]
            .iter()
            .chain(self.wide.iter())
    }
}

/// Whether the ray from `o` along `d` (t > 0) crosses triangle abc (Möller–Trumbore).
fn ray_hits_triangle(o: &Vec3, d: &Vec3, a: &Vec3, b: &Vec3, c: &Vec3) -> bool {
    let (e1, e2) = (b - a, c - a);
    let h = d.cross(&e2);
    let det = e1.dot(&h);
    if det.abs() < 1e-30 {
        return false;
    }
    let f = 1.0 / det;
    let s = o - a;
    let u = f * s.dot(&h);
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = s.cross(&e1);
    let v = f * d.dot(&q);
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    f * e2.dot(&q) > 0.0
}
