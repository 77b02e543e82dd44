//! Moment tensors from contact-force changes, scalar moment and moment magnitude
//! (the paper's eqs. 9–11, after Hazzard & Young 2002).
//!
//! # Sign convention
//!
//! The paper's eq. (9) is `M_ij = Σ ΔF_i L_j`, summed over the contacts of the source particles,
//! with `L` the arm from the event centre to the contact point. The sign of `ΔF` decides whether
//! an opening crack comes out explosive (positive isotropic part) or implosive. We use the
//! force-equivalent definition of the moment tensor (Burridge & Knopoff 1964; Aki & Richards
//! 2002, §3.3): `M_ij = Σ f_i x_j` over the equivalent body forces `f` that the *source* exerts on the
//! *surrounding medium* at positions `x`. The probe reports forces *on* the source particle, so
//!
//! ```text
//! M_ij = − Σ_{source p} Σ_{c ∈ contacts(p)} ΔF_i^(on p, c) · L_j^(c),    L = x_c − x_centre,
//! ```
//!
//! then symmetrised, `M ← (M + Mᵀ)/2`. With this sign a tensile opening (the source pushes its
//! neighbours outwards) has a positive trace, as it must.

use crate::engine::Vec3;
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

/// Default constant `c` of `Mw = (2/3)·log10(M0) − c` (M0 in N·m): 6.0, the paper's eq. (11)
/// (also used by Hazzard & Young 2002).
///
/// The Hanks & Kanamori (1979) scale is commonly quoted as `Mw = (2/3)·log10(M0) − 6.07`
/// (the IASPEI 2013 standard form `(log10 M0 − 9.1)/1.5`); their original `− 10.7` with M0 in
/// dyne·cm converts to `− 6.03` in N·m. Set [`super::AeConfig::mw_constant`] to compare.
pub const MW_CONSTANT_PAPER: f64 = 6.0;
/// `Mw` constant of the Hanks–Kanamori scale in its IASPEI form, `9.1/1.5 = 6.0667`.
pub const MW_CONSTANT_HANKS_KANAMORI: f64 = 9.1 / 1.5;

/// A (symmetric, once [`MomentTensor::symmetrised`]) seismic moment tensor \[N·m\].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MomentTensor(pub Matrix3<f64>);

impl Default for MomentTensor {
    fn default() -> Self {
        Self::zero()
    }
}

impl MomentTensor {
    pub fn zero() -> Self {
        MomentTensor(Matrix3::zeros())
    }

    /// Builds a symmetric tensor from its six independent components
    /// `[m_xx, m_yy, m_zz, m_xy, m_xz, m_yz]`.
    pub fn from_components(c: [f64; 6]) -> Self {
        let [xx, yy, zz, xy, xz, yz] = c;
        MomentTensor(Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz))
    }

    /// Adds one equivalent body force `f_on_medium` acting at arm `arm` from the centre:
    /// `M_ij += f_i · L_j`.
    #[inline]
    pub fn add_force(&mut self, f_on_medium: &Vec3, arm: &Vec3) {
        self.0 += f_on_medium * arm.transpose();
    }

    /// `(M + Mᵀ)/2`.
    pub fn symmetrised(&self) -> Self {
        MomentTensor((self.0 + self.0.transpose()) * 0.5)
    }

    /// The six independent components `[m_xx, m_yy, m_zz, m_xy, m_xz, m_yz]` \[N·m\].
    pub fn components(&self) -> [f64; 6] {
        let m = &self.0;
        [
            m[(0, 0)],
            m[(1, 1)],
            m[(2, 2)],
            m[(0, 1)],
            m[(0, 2)],
            m[(1, 2)],
        ]
    }

    /// Eigenvalues sorted in decreasing order, `λ1 ≥ λ2 ≥ λ3` \[N·m\] (of the symmetric part).
    pub fn eigenvalues(&self) -> [f64; 3] {
        let e = self.symmetrised().0.symmetric_eigenvalues();
        let mut v = [e[0], e[1], e[2]];
        v.sort_by(|a, b| b.total_cmp(a));
        v
    }

    /// Scalar moment, the paper's eq. (10): `M0 = sqrt(Σ_k λ_k² / 2)` over the eigenvalues of the
    /// symmetric tensor \[N·m\]. For a symmetric tensor `Σ λ_k² = Σ_ij M_ij²` (the Frobenius norm is
    /// invariant under rotation), which is what is evaluated: no eigen-solve per step.
    /// A pure double couple `diag(m, 0, −m)` gives `M0 = m`.
    #[inline]
    pub fn scalar_moment(&self) -> f64 {
        let s = self.symmetrised();
        (s.0.norm_squared() / 2.0).sqrt()
    }
}

/// Moment magnitude, the paper's eq. (11): `Mw = (2/3)·log10(M0) − c`, M0 in N·m, `c` the
/// constant ([`MW_CONSTANT_PAPER`] = 6.0 by default; Hanks–Kanamori's is 6.07).
/// `M0 = 0` gives `−∞` (no released moment).
pub fn moment_magnitude(m0: f64, constant: f64) -> f64 {
    if m0 > 0.0 {
        2.0 / 3.0 * m0.log10() - constant
    } else {
        f64::NEG_INFINITY
    }
}

/// The thickness a 2D PFC model gives its discs (PFC2D's default unit thickness) \[m\].
pub const PFC2D_THICKNESS_M: f64 = 1.0;

/// The magnitude a unit-thickness 2D model would assign to a 3D event of moment `m0` whose
/// source particles are `source_diameter_m` across on average.
///
/// A 2D PFC model is a slab of discs `t = 1 m` thick ([`PFC2D_THICKNESS_M`]): its contact forces,
/// and so its moments, are those of a source that extends 1 m out of the plane. A 3D source is
/// only as deep as its particles, about one source-particle diameter `d`. At the same stresses,
/// forces scale with the loaded length out of the plane, so the same event in the 2D model has
/// `M0_2D = M0 · t / d`, and `Mw_2D = (2/3) log10(M0 · t / d) − c = Mw + (2/3) log10(t / d)`.
/// Assumptions: the 2D model carries the same stresses as the 3D one in its plane, the source
/// is as deep as one particle diameter (true for one crack; a many-crack event is deeper, and
/// this then overstates its 2D magnitude slightly), and the 2D model's particles are the 3D ones
/// (same size distribution). For d = 2.7 mm (this specimen's mean sphere) the shift is +1.71.
pub fn moment_magnitude_2d(m0: f64, source_diameter_m: f64, constant: f64) -> f64 {
    if m0 > 0.0 && source_diameter_m > 0.0 {
        moment_magnitude(m0 * PFC2D_THICKNESS_M / source_diameter_m, constant)
    } else {
        f64::NEG_INFINITY
    }
}

/// Scalar moment from a magnitude, the inverse of [`moment_magnitude`]: `M0 = 10^{1.5 (Mw + c)}`.
pub fn scalar_moment_from_magnitude(mw: f64, constant: f64) -> f64 {
    10f64.powf(1.5 * (mw + constant))
}

/// The six components in the order used in catalogues.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TensorComponents {
    pub m_xx: f64,
    pub m_yy: f64,
    pub m_zz: f64,
    pub m_xy: f64,
    pub m_xz: f64,
    pub m_yz: f64,
}

impl From<&MomentTensor> for TensorComponents {
    fn from(m: &MomentTensor) -> Self {
        let [m_xx, m_yy, m_zz, m_xy, m_xz, m_yz] = m.symmetrised().components();
        TensorComponents {
            m_xx,
            m_yy,
            m_zz,
            m_xy,
            m_xz,
            m_yz,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// M0 = 1 N·m from a source 2.5 mm deep: a unit-thickness 2D model carries 1/2.5e-3 = 400
    /// times the force, so Mw_2D = (2/3) log10(400) − 6 = −4.2653; no moment gives −∞.
    #[test]
    fn two_d_equivalent_magnitude_of_a_known_event() {
        let m = moment_magnitude_2d(1.0, 2.5e-3, MW_CONSTANT_PAPER);
        assert!(
            (m - (2.0 / 3.0 * 400f64.log10() - 6.0)).abs() < 1e-12,
            "{m}"
        );
        assert!((m - moment_magnitude(1.0, 6.0) - 2.0 / 3.0 * 400f64.log10()).abs() < 1e-12);
        assert_eq!(moment_magnitude_2d(0.0, 2.5e-3, 6.0), f64::NEG_INFINITY);
    }

    #[test]
    fn double_couple_scalar_moment_is_its_eigenvalue() {
        // diag-free DC: m_xz = m_zx = 3 → eigenvalues (3, 0, −3), M0 = 3 (exact up to rounding).
        let m = MomentTensor::from_components([0.0, 0.0, 0.0, 0.0, 3.0, 0.0]);
        assert!((m.scalar_moment() - 3.0).abs() < 1e-14);
        let e = m.eigenvalues();
        assert!((e[0] - 3.0).abs() < 1e-12 && e[1].abs() < 1e-12 && (e[2] + 3.0).abs() < 1e-12);
    }

    #[test]
    fn magnitude_round_trips() {
        // Mw(1 N·m) = −6 by eq. (11); the inverse recovers M0 to rounding of log/pow (~1e-15 rel.).
        assert_eq!(moment_magnitude(1.0, MW_CONSTANT_PAPER), -6.0);
        let m0 = 3.7e3;
        let back = scalar_moment_from_magnitude(moment_magnitude(m0, 6.0), 6.0);
        assert!((back / m0 - 1.0).abs() < 1e-12);
        assert_eq!(moment_magnitude(0.0, 6.0), f64::NEG_INFINITY);
    }
}
