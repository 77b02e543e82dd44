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
    /// Unit normal (from i towards j) at the break; zero while the bond holds (it is written
    /// when the bond breaks, for the crack record, not in every step).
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

/// The failure test of P&C 2004 as [`Bond::sigma`], [`Bond::tau`] and [`Bond::tau_c`] evaluate
/// it: tensile when σ ≥ σ_c, else shear when τ ≥ τ_c (a NaN breaks nothing).
#[inline]
pub(crate) fn failure(b: &Bond) -> BondEvent {
    if b.sigma() >= b.sigma_c {
        BondEvent::Tensile
    } else if b.tau() >= b.tau_c() {
        BondEvent::Shear
    } else {
        BondEvent::None
    }
}

/// Constants of a bond's failure test, derived from its own fields, that let the step decide
/// "intact" without the test's four divisions and two square roots: 1/Ā, (β̄R̄/Ī)² and β̄R̄/J̄.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct BondCheck {
    inv_a: f64,
    cs2: f64,
    ct: f64,
}

/// Relative margin of [`BondCheck::surely_intact`]: far above the rounding of either form of the
/// test (each term within ~10 ulp, 2e-15 relative, of the exact evaluation's).
const CHECK_MARGIN: f64 = 1e-12;

impl BondCheck {
    pub(crate) fn of(b: &Bond) -> Self {
        let cs = b.moment_factor * b.radius / b.inertia();
        BondCheck {
            inv_a: 1.0 / b.area(),
            cs2: cs * cs,
            ct: b.moment_factor * b.radius / b.polar(),
        }
    }

    /// True only when [`failure`] would find the bond intact: σ and τ below their strengths by
    /// more than [`CHECK_MARGIN`] of the terms, compared through products and squares. Near
    /// the strengths, or with a NaN, it says false and the exact test decides, so the decision
    /// is always [`failure`]'s, bit for bit.
    #[inline]
    pub(crate) fn surely_intact(&self, b: &Bond) -> bool {
        let s1 = b.fn_ * self.inv_a;
        // tension: σ = F̄n/Ā + β̄|M̄b|R̄/Ī < σ_c ⇔ (β̄R̄/Ī)²|M̄b|² < (σ_c − F̄n/Ā)², the bracket > 0;
        // every term is below |σ_c| + |F̄n/Ā| when the test passes
        let ys = b.sigma_c - s1 - CHECK_MARGIN * (b.sigma_c.abs() + s1.abs());
        if !(ys > 0.0 && self.cs2 * b.mb.norm_squared() < ys * ys) {
            return false;
        }
        // shear: τ = |F̄s|/Ā + β̄|M̄t|R̄/J̄ < τ_c = c̄ − (F̄n/Ā)·tan φ̄, every term below |c̄| + |F̄n/Ā·tan φ̄|
        let st = s1 * b.tan_phi;
        let w =
            b.cohesion - st - CHECK_MARGIN * (b.cohesion.abs() + st.abs()) - self.ct * b.mt.abs();
        w > 0.0 && b.fs.norm_squared() * (self.inv_a * self.inv_a) < w * w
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
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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
    check: &BondCheck,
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
    let event = if check.surely_intact(b) {
        BondEvent::None
    } else {
        failure(b)
    };
    if !matches!(event, BondEvent::None) {
        b.broken = true;
        b.normal = n;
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::Xoshiro256PlusPlus;
    use rand::{RngExt, SeedableRng};

    /// The step's decision: the fast test, then the exact one where it cannot tell.
    fn decided(b: &Bond) -> BondEvent {
        if BondCheck::of(b).surely_intact(b) {
            BondEvent::None
        } else {
            failure(b)
        }
    }

    fn bond(rng: &mut Xoshiro256PlusPlus, beta: f64, phi: Option<f64>) -> Bond {
        let model = BondModel {
            modulus: 20e9,
            stiffness_ratio: 2.5,
            radius_multiplier: 1.0,
            tensile_strength: (10e6, 2e6),
            cohesion: (30e6, 5e6),
            friction_angle: phi,
            moment_factor: beta,
        };
        let (ri, rj) = (
            rng.random_range(1e-3..1.67e-3),
            rng.random_range(1e-3..1.67e-3),
        );
        let mut b = Bond::new(
            0,
            1,
            ri,
            rj,
            &model,
            rng.random_range(5e6..15e6),
            rng.random_range(20e6..40e6),
        );
        // forces and moments of either sign, from unloaded to about twice what breaks the bond
        let (a, i, j) = (b.area(), b.inertia(), b.polar());
        let load = rng.random_range(0.0..1.0f64).powi(2);
        let s =
            |rng: &mut Xoshiro256PlusPlus, scale: f64| rng.random_range(-1.0..1.0) * load * scale;
        b.fn_ = s(rng, 15e6 * a);
        b.fs = Vec3::new(s(rng, 30e6 * a), s(rng, 30e6 * a), s(rng, 30e6 * a));
        b.mt = s(rng, 30e6 * j / b.radius);
        b.mb = Vec3::new(
            s(rng, 15e6 * i / b.radius),
            s(rng, 15e6 * i / b.radius),
            s(rng, 15e6 * i / b.radius),
        );
        b
    }

    /// The fast "surely intact" test never changes the failure decision of P&C's exact test:
    /// on random bonds from unloaded to twice their strength, with and without the moment terms
    /// and the bond friction angle; on bonds whose σ or τ equals its strength to the last bit
    /// and one ulp either side; and on NaN and infinite forces. It must also decide most
    /// clearly intact bonds on its own, or the step saves nothing.
    #[test]
    fn the_fast_failure_test_decides_as_the_exact_one() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let (mut intact, mut fast) = (0, 0);
        for k in 0..200_000 {
            let beta = [1.0, 0.0, 0.35][k % 3];
            let phi = [None, Some(0.5)][k % 2];
            let mut b = bond(&mut rng, beta, phi);
            match k % 10 {
                // σ exactly at σ_c, then one ulp below and above (tensile, then not)
                7 => b.sigma_c = [b.sigma(), b.sigma().next_down(), b.sigma().next_up()][k % 3],
                // τ exactly at τ_c: move the cohesion so that τ_c = τ, and one ulp around
                8 => {
                    let t = b.tau();
                    b.cohesion = t + b.fn_ / b.area() * b.tan_phi;
                    b.cohesion = [b.cohesion, b.cohesion.next_down(), b.cohesion.next_up()][k % 3];
                    b.sigma_c = 1e12;
                }
                9 => {
                    let v = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][k % 3];
                    match k % 4 {
                        0 => b.fn_ = v,
                        1 => b.fs.y = v,
                        2 => b.mt = v,
                        _ => b.mb.z = v,
                    }
                }
                _ => {}
            }
            let exact = failure(&b);
            assert_eq!(decided(&b), exact, "bond {k}: {b:?}");
            if exact == BondEvent::None && k % 10 < 7 {
                intact += 1;
                fast += BondCheck::of(&b).surely_intact(&b) as usize;
            }
        }
        // the random bonds (7 in 10) that hold: most, and the fast test must decide nearly all
        // (it defers only within 1e-12 of a strength, which random loads almost never reach)
        assert!(intact > 70_000, "{intact} intact random bonds of 140,000");
        assert!(
            fast as f64 >= 0.9999 * intact as f64,
            "the fast test decided {fast} of {intact}"
        );
    }
}
