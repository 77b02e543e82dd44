//! 3D linear parallel bond (Potyondy & Cundall 2004; PFC3D's linear parallel bond).
//!
//! A bond is a cylinder of cement of radius R̄ = λ·min(R_A, R_B) between two spheres, acting in
//! parallel with the linear contact. Its cross-section has area Ā = πR̄², moment of inertia
//! Ī = πR̄⁴/4 and polar moment J̄ = πR̄⁴/2. The bond stiffnesses per unit area are
//! k̄n = Ē/L with L = R_A + R_B and k̄s = k̄n/κ̄ (κ̄ the normal-to-shear stiffness ratio).
//! Forces and moments are incremental, from the relative motion at the contact point:
//!
//! * ΔF̄n = k̄n·Ā·Δδn (tension positive, Δδn the increase of the gap),
//! * ΔF̄s = −k̄s·Ā·Δδs (Δδs the shear displacement of B relative to A at the contact point),
//! * ΔM̄t = −k̄s·J̄·Δθt, ΔM̄b = −k̄n·Ī·Δθb (twist and bend of B relative to A),
//!
//! and the stored shear force and bending moment are rotated with the contact frame every step.
//! The largest stresses at the bond periphery are
//! σ = F̄n/Ā + β̄·|M̄b|·R̄/Ī (tension positive) and τ = |F̄s|/Ā + β̄·|M̄t|·R̄/J̄, with β̄ ∈ [0, 1] the
//! moment-contribution factor (PFC's `pb_mcf`; β̄ = 1 is Potyondy & Cundall 2004's form, β̄ = 0
//! lets the bond fail through its forces only).
//! The bond breaks in tension when σ ≥ σ_c, else in shear when τ ≥ τ_c, with
//! τ_c = c̄ − σ̄·tan φ̄ where σ̄ = F̄n/Ā (PFC3D's definition: the average normal stress, compression
//! raising the shear strength) when a bond friction angle φ̄ is given, else τ_c = c̄.

use super::Vec3;
use std::f64::consts::PI;

/// Parameters that define the parallel bonds of a specimen (SI units).
#[derive(Debug, Clone, PartialEq)]
pub struct BondModel {
    /// Bond modulus Ē [Pa].
    pub modulus: f64,
    /// Normal-to-shear stiffness ratio κ̄ = k̄n/k̄s.
    pub stiffness_ratio: f64,
    /// Radius multiplier λ̄: R̄ = λ̄·min(R_A, R_B).
    pub radius_multiplier: f64,
    /// Tensile strength σ_c: mean and standard deviation [Pa].
    pub tensile_strength: (f64, f64),
    /// Cohesion c̄ (the shear strength when no friction angle is given): mean and std [Pa].
    pub cohesion: (f64, f64),
    /// Bond friction angle φ̄ [rad], or None for τ_c = c̄.
    pub friction_angle: Option<f64>,
    /// Moment-contribution factor β̄ ∈ [0, 1] (PFC's `pb_mcf`): the weight of the bending and
    /// twisting moments in the failure stresses. 1.0 = Potyondy & Cundall 2004.
    pub moment_factor: f64,
}

/// One parallel bond: its constants and its state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bond {
    pub i: u32,
    pub j: u32,
    /// Normal stiffness per unit area k̄n [Pa/m].
    pub kn: f64,
    /// Shear stiffness per unit area k̄s [Pa/m].
    pub ks: f64,
    /// Bond radius R̄ [m].
    pub radius: f64,
    /// Section constants Ā = πR̄², Ī = πR̄⁴/4, J̄ = πR̄⁴/2 (kept to save work in the step).
    pub a: f64,
    pub i_sec: f64,
    pub j_sec: f64,
    /// Tensile strength σ_c [Pa].
    pub sigma_c: f64,
    /// Cohesion c̄ [Pa].
    pub cohesion: f64,
    /// tan φ̄ (0 when no friction angle is given).
    pub tan_phi: f64,
    /// Moment-contribution factor β̄ (from [`BondModel::moment_factor`]).
    pub moment_factor: f64,
    /// Normal force F̄n [N], tension positive.
    pub fn_: f64,
    /// Shear force on particle j [N], in the contact plane.
    pub fs: Vec3,
    /// Twisting moment on j about the normal [N·m].
    pub mt: f64,
    /// Bending moment on j [N·m], in the contact plane.
    pub mb: Vec3,
    /// Unit normal (from i towards j) at the last update.
    pub normal: Vec3,
    pub broken: bool,
}

impl Bond {
    /// A new, unloaded bond between i and j with radii `ri`, `rj` and the given strengths [Pa].
    pub fn new(
        i: u32,
        j: u32,
        ri: f64,
        rj: f64,
        model: &BondModel,
        sigma_c: f64,
        cohesion: f64,
    ) -> Self {
        let radius = model.radius_multiplier * ri.min(rj);
        let kn = model.modulus / (ri + rj);
        let r4 = radius.powi(4);
        Bond {
            i,
            j,
            kn,
            ks: kn / model.stiffness_ratio,
            radius,
            a: PI * radius * radius,
            i_sec: PI * r4 / 4.0,
            j_sec: PI * r4 / 2.0,
            sigma_c,
            cohesion,
            tan_phi: model.friction_angle.map_or(0.0, f64::tan),
            moment_factor: model.moment_factor,
            fn_: 0.0,
            fs: Vec3::zeros(),
            mt: 0.0,
            mb: Vec3::zeros(),
            normal: Vec3::zeros(),
            broken: false,
        }
    }
    /// Ā = πR̄².
    #[inline]
    pub fn area(&self) -> f64 {
        self.a
    }
    /// Ī = πR̄⁴/4.
    #[inline]
    pub fn inertia(&self) -> f64 {
        self.i_sec
    }
    /// J̄ = πR̄⁴/2.
    #[inline]
    pub fn polar(&self) -> f64 {
        self.j_sec
    }
    /// Maximum tensile stress σ = F̄n/Ā + β̄|M̄b|R̄/Ī [Pa].
    #[inline]
    pub fn sigma(&self) -> f64 {
        self.fn_ / self.area() + self.moment_factor * self.mb.norm() * self.radius / self.inertia()
    }
    /// Maximum shear stress τ = |F̄s|/Ā + β̄|M̄t|R̄/J̄ [Pa].
    #[inline]
    pub fn tau(&self) -> f64 {
        self.fs.norm() / self.area()
            + self.moment_factor * self.mt.abs() * self.radius / self.polar()
    }
    /// Shear strength τ_c = c̄ − (F̄n/Ā)·tan φ̄ [Pa].
    #[inline]
    pub fn tau_c(&self) -> f64 {
        self.cohesion - self.fn_ / self.area() * self.tan_phi
    }
    /// Strain energy stored in the bond [J].
    pub fn strain_energy(&self) -> f64 {
        if self.broken {
            return 0.0;
        }
        self.stored_energy()
    }
    /// Strain energy of the bond's current forces, whether or not it has just broken [J].
    pub fn stored_energy(&self) -> f64 {
        let a = self.area();
        self.fn_ * self.fn_ / (2.0 * self.kn * a)
            + self.fs.norm_squared() / (2.0 * self.ks * a)
            + self.mt * self.mt / (2.0 * self.ks * self.polar())
            + self.mb.norm_squared() / (2.0 * self.kn * self.inertia())
    }
}

/// Rotate a vector lying in the old contact plane into the plane of the new normal `n`, keeping its
/// length, and spin it about `n` by the small angle `spin` (the mean rotation of the two particles
/// about the normal during the step): PFC3D's frame update of the shear force. Both rotations are
/// applied to first order (v − (v·n)n + spin·n × v) and the length is then restored, which is exact
/// for the length and accurate to O(angle²) per step in direction, the order of the scheme.
#[inline]
pub(crate) fn rotate_into_plane(v: Vec3, n: &Vec3, spin: f64) -> Vec3 {
    let len2 = v.norm_squared();
    if len2 == 0.0 {
        return v;
    }
    let p = v - n * n.dot(&v) + n.cross(&v) * spin;
    let p2 = p.norm_squared();
    if p2 > 0.0 {
        p * (len2 / p2).sqrt()
    } else {
        p
    }
}

/// What a bond did in one step: its force and moment on particle j and the contact point.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PairOut {
    /// Force on particle j [N]; particle i gets the opposite.
    pub f: Vec3,
    /// Moment (couple) on particle j [N·m]; particle i gets the opposite.
    pub m: Vec3,
    /// Contact point [m].
    pub point: Vec3,
}

/// Result of a bond update.
pub(crate) enum BondEvent {
    None,
    Tensile,
    Shear,
}

/// Advance one bond by one step from the particle states; returns what it exerts and whether it broke.
/// If it broke, the bond keeps the forces that broke it (for the crack record) and exerts nothing.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn update_bond(
    b: &mut Bond,
    xi: &Vec3,
    xj: &Vec3,
    ri: f64,
    rj: f64,
    vi: &Vec3,
    vj: &Vec3,
    wi: &Vec3,
    wj: &Vec3,
    dt: f64,
) -> (PairOut, BondEvent) {
    let d = xj - xi;
    let dist = d.norm();
    let n = d / dist;
    // contact point: midway across the gap (or overlap) along the line of centres
    let point = xi + n * (ri + 0.5 * (dist - ri - rj));
    b.normal = n;
    let ci = point - xi;
    let cj = point - xj;
    let vrel = (vj + wj.cross(&cj)) - (vi + wi.cross(&ci));
    let vn = vrel.dot(&n);
    let vs = vrel - n * vn;
    let wrel = wj - wi;
    let spin = 0.5 * (wi + wj).dot(&n) * dt;
    let a = b.area();
    let inertia = b.inertia();
    let polar = b.polar();
    b.fs = rotate_into_plane(b.fs, &n, spin);
    b.mb = rotate_into_plane(b.mb, &n, spin);
    b.fn_ += b.kn * a * vn * dt;
    b.fs -= vs * (b.ks * a * dt);
    let wt = wrel.dot(&n);
    b.mt -= b.ks * polar * wt * dt;
    b.mb -= (wrel - n * wt) * (b.kn * inertia * dt);
    let event = if b.sigma() >= b.sigma_c {
        BondEvent::Tensile
    } else if b.tau() >= b.tau_c() {
        BondEvent::Shear
    } else {
        BondEvent::None
    };
    if !matches!(event, BondEvent::None) {
        b.broken = true;
        return (
            PairOut {
                f: Vec3::zeros(),
                m: Vec3::zeros(),
                point,
            },
            event,
        );
    }
    (
        PairOut {
            f: n * (-b.fn_) + b.fs,
            m: n * b.mt + b.mb,
            point,
        },
        BondEvent::None,
    )
}
