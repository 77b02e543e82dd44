//! Particle state as a structure of flat arrays.

use super::Vec3;

/// Spheres with translational and rotational degrees of freedom, one entry per particle in each
/// array (structure of arrays, SI units).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Particles {
    /// Centre [m].
    pub pos: Vec<Vec3>,
    /// Velocity [m/s] (at the half step, central-difference scheme).
    pub vel: Vec<Vec3>,
    /// Angular velocity [rad/s].
    pub angvel: Vec<Vec3>,
    /// Radius [m].
    pub radius: Vec<f64>,
    /// Mass [kg].
    pub mass: Vec<f64>,
    /// Moment of inertia about any axis through the centre [kg·m²] (2/5·m·R² for a solid sphere).
    pub inertia: Vec<f64>,
    /// Velocity-controlled particles: forces do not change their velocity or angular velocity,
    /// which stay as set; their position still advances with the velocity.
    pub fixed: Vec<bool>,
    /// External force applied by the procedure (membrane, gravity...) [N]; kept until changed.
    pub ext_force: Vec<Vec3>,
    /// External torque [N·m]; kept until changed.
    pub ext_torque: Vec<Vec3>,
}

impl Particles {
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a solid sphere of radius `r` [m] and density `rho` [kg/m³] at rest; returns its index.
    pub fn add_sphere(&mut self, pos: Vec3, r: f64, rho: f64) -> u32 {
        let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        self.pos.push(pos);
        self.vel.push(Vec3::zeros());
        self.angvel.push(Vec3::zeros());
        self.radius.push(r);
        self.mass.push(m);
        self.inertia.push(0.4 * m * r * r);
        self.fixed.push(false);
        self.ext_force.push(Vec3::zeros());
        self.ext_torque.push(Vec3::zeros());
        (self.pos.len() - 1) as u32
    }

    /// Multiply every density by `k` (masses and inertias by `k`; positions, radii and
    /// velocities unchanged).
    pub fn scale_density(&mut self, k: f64) {
        self.mass.iter_mut().for_each(|m| *m *= k);
        self.inertia.iter_mut().for_each(|i| *i *= k);
    }

    /// Renumber the particles along a space-filling order of cells of edge `cell` [m] (z, then y,
    /// then x), so that particles close in space are close in memory: every pass of the step then
    /// reads neighbours from cache. Returns the permutation (new index → old index).
    pub fn sort_spatially(&mut self, cell: f64) -> Vec<usize> {
        let n = self.len();
        if n == 0 {
            return Vec::new();
        }
        let min = self
            .pos
            .iter()
            .fold(Vec3::repeat(f64::MAX), |m, p| m.inf(p));
        let key = |p: &Vec3| {
            let c = (p - min) / cell;
            ((c.z as u64) << 42) | ((c.y as u64) << 21) | (c.x as u64)
        };
        let mut perm: Vec<usize> = (0..n).collect();
        perm.sort_by_key(|&i| (key(&self.pos[i]), i));
        fn apply<T: Clone>(v: &mut Vec<T>, perm: &[usize]) {
            *v = perm.iter().map(|&i| v[i].clone()).collect();
        }
        apply(&mut self.pos, &perm);
        apply(&mut self.vel, &perm);
        apply(&mut self.angvel, &perm);
        apply(&mut self.radius, &perm);
        apply(&mut self.mass, &perm);
        apply(&mut self.inertia, &perm);
        apply(&mut self.fixed, &perm);
        apply(&mut self.ext_force, &perm);
        apply(&mut self.ext_torque, &perm);
        perm
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Total linear momentum [kg·m/s].
    pub fn momentum(&self) -> Vec3 {
        self.vel
            .iter()
            .zip(&self.mass)
            .fold(Vec3::zeros(), |acc, (v, m)| acc + v * *m)
    }

    /// Check that every array has the same length and every value is physical.
    pub(crate) fn validate(&self) -> Result<(), super::EngineError> {
        use super::EngineError::InvalidParticle as E;
        let n = self.pos.len();
        let lens = [
            self.vel.len(),
            self.angvel.len(),
            self.radius.len(),
            self.mass.len(),
            self.inertia.len(),
            self.fixed.len(),
            self.ext_force.len(),
            self.ext_torque.len(),
        ];
        if lens.iter().any(|&l| l != n) {
            return Err(E {
                index: 0,
                what: format!("particle arrays differ in length ({n} positions, lengths {lens:?})"),
            });
        }
        for i in 0..n {
            let bad = |what: String| Err(E { index: i, what });
            if !(self.radius[i] > 0.0 && self.radius[i].is_finite()) {
                return bad(format!("radius = {} m (must be positive)", self.radius[i]));
            }
            if !(self.mass[i] > 0.0 && self.mass[i].is_finite()) {
                return bad(format!("mass = {} kg (must be positive)", self.mass[i]));
            }
            if !(self.inertia[i] > 0.0 && self.inertia[i].is_finite()) {
                return bad(format!(
                    "inertia = {} kg·m² (must be positive)",
                    self.inertia[i]
                ));
            }
            let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
            if !finite(&self.pos[i]) || !finite(&self.vel[i]) || !finite(&self.angvel[i]) {
                return bad("position, velocity or angular velocity is not finite".into());
            }
        }
        Ok(())
    }
}
