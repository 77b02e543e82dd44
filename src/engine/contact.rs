//! Linear contact with Coulomb friction and no tension (PFC's linear model with the
//! "deformability" stiffnesses): kn = Ā·E*/L with Ā = π·min(R_A, R_B)², L = R_A + R_B; ks = kn/κ.
//! The normal force is Fn = kn·δ (δ the overlap, absolute); the shear force is incremental,
//! Fs ← Fs − ks·Δδs, rotated with the contact plane, and capped at μ·Fn (sliding).

use super::bond::{rotate_into_plane, PairOut};
use super::Vec3;
use std::f64::consts::PI;

/// Parameters of the linear contact model (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactModel {
    /// Effective modulus E* [Pa].
    pub modulus: f64,
    /// Normal-to-shear stiffness ratio κ = kn/ks.
    pub stiffness_ratio: f64,
    /// Coulomb friction coefficient μ.
    pub friction: f64,
}

impl ContactModel {
    /// Normal stiffness kn = π·min(Ri, Rj)²·E*/(Ri + Rj) [N/m] between two spheres.
    #[inline]
    pub fn kn(&self, ri: f64, rj: f64) -> f64 {
        let r = ri.min(rj);
        PI * r * r * self.modulus / (ri + rj)
    }
    /// Normal stiffness against a wall: PFC's ball–facet deformability, L = R, Ā = πR²: kn = πR·E*.
    #[inline]
    pub fn kn_wall(&self, r: f64) -> f64 {
        PI * r * self.modulus
    }
}

/// Energy terms of one contact update (only filled when energy is tracked).
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct ContactEnergy {
    pub strain: f64,
    pub friction: f64,
}

/// State kept per contact between steps: the shear force on the second particle (its history) and
/// the normal force of the last step.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ContactState {
    pub fs: Vec3,
    pub fn_: f64,
}

/// Advance a contact between a sphere `j` and a body `i` (another sphere, or a wall with infinite
/// mass): `n` the unit normal from i towards j, `overlap` > 0, `point` the contact point, `vrel` the
/// velocity of j's material relative to i's at the point, `spin` the rotation of the contact plane
/// about n during the step. Returns the force on j.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn update_linear(
    st: &mut ContactState,
    n: &Vec3,
    overlap: f64,
    vrel: &Vec3,
    spin: f64,
    kn: f64,
    ks: f64,
    mu: f64,
    dt: f64,
    energy: Option<&mut ContactEnergy>,
) -> Vec3 {
    let fnm = kn * overlap;
    let vs = vrel - n * vrel.dot(n);
    let fs_old = rotate_into_plane(st.fs, n, spin);
    let trial = fs_old - vs * (ks * dt);
    let cap = mu * fnm;
    let t2 = trial.norm_squared();
    let fs = if t2 > cap * cap {
        let fs = trial * (cap / t2.sqrt());
        if let Some(e) = energy {
            // slip displacement = (Fs_new − Fs_trial)/ks; dissipated work −½(Fs_old + Fs_new)·slip
            let slip = (fs - trial) / ks;
            e.friction = -0.5 * (fs_old + fs).dot(&slip);
            e.strain = fnm * fnm / (2.0 * kn) + fs.norm_squared() / (2.0 * ks);
        }
        fs
    } else {
        if let Some(e) = energy {
            e.friction = 0.0;
            e.strain = fnm * fnm / (2.0 * kn) + t2 / (2.0 * ks);
        }
        trial
    };
    st.fs = fs;
    st.fn_ = fnm;
    n * fnm + fs
}

/// Advance the contact between spheres i and j (i < j); inactive (and history cleared) when they do
/// not overlap.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn update_pair(
    st: &mut ContactState,
    model: &ContactModel,
    xi: &Vec3,
    xj: &Vec3,
    ri: f64,
    rj: f64,
    vi: &Vec3,
    vj: &Vec3,
    wi: &Vec3,
    wj: &Vec3,
    dt: f64,
    energy: Option<&mut ContactEnergy>,
) -> PairOut {
    let d = xj - xi;
    let sum = ri + rj;
    let d2 = d.norm_squared();
    if d2 >= sum * sum {
        *st = ContactState::default();
        if let Some(e) = energy {
            *e = ContactEnergy::default();
        }
        return PairOut::default();
    }
    let dist = d2.sqrt();
    let n = d / dist;
    let overlap = sum - dist;
    let point = xi + n * (ri - 0.5 * overlap);
    let vrel = (vj + wj.cross(&(point - xj))) - (vi + wi.cross(&(point - xi)));
    let spin = 0.5 * (wi + wj).dot(&n) * dt;
    let kn = model.kn(ri, rj);
    let ks = kn / model.stiffness_ratio;
    let f = update_linear(
        st,
        &n,
        overlap,
        &vrel,
        spin,
        kn,
        ks,
        model.friction,
        dt,
        energy,
    );
    PairOut {
        f,
        m: Vec3::zeros(),
        point,
    }
}
