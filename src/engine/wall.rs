//! Rigid walls: planes (platens) and the inside of a cylinder (a rigid mould for packing).
//! Sphere–wall contacts use the linear contact model with PFC's ball–facet stiffness
//! kn = π·R·E* (L = R, Ā = πR²), ks = kn/κ, and Coulomb friction with the wall's own coefficient.
//! The sphere–plane test is a dot product (parry3d's ball/half-space contact has a known depth bug,
//! see crate notes); parry3d serves as the test oracle.

use super::Vec3;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum WallShape {
    /// Infinite plane through `point`, with unit `normal` pointing into the particles' side.
    Plane { point: Vec3, normal: Vec3 },
    /// Inside of a cylinder along z through (cx, cy) with the given radius; particles inside.
    Cylinder { cx: f64, cy: f64, radius: f64 },
}

/// A rigid wall moved kinematically by the procedure.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wall {
    pub shape: WallShape,
    /// Velocity of a plane wall [m/s].
    pub velocity: Vec3,
    /// Rate of change of a cylinder's radius [m/s].
    pub radial_velocity: f64,
    /// Coulomb friction coefficient at the wall (0 = lubricated).
    pub friction: f64,
    /// Total force the particles exert on the wall in the last step [N].
    pub force: Vec3,
    /// For a cylinder: the total outward radial force on it in the last step [N].
    pub radial_force: f64,
    /// Number of particles touching it in the last step.
    pub contacts: usize,
}

impl Wall {
    pub fn plane(point: Vec3, normal: Vec3, friction: f64) -> Self {
        Wall {
            shape: WallShape::Plane {
                point,
                normal: normal.normalize(),
            },
            velocity: Vec3::zeros(),
            radial_velocity: 0.0,
            friction,
            force: Vec3::zeros(),
            radial_force: 0.0,
            contacts: 0,
        }
    }
    pub fn cylinder(cx: f64, cy: f64, radius: f64, friction: f64) -> Self {
        Wall {
            shape: WallShape::Cylinder { cx, cy, radius },
            velocity: Vec3::zeros(),
            radial_velocity: 0.0,
            friction,
            force: Vec3::zeros(),
            radial_force: 0.0,
            contacts: 0,
        }
    }

    /// Height of a plane wall's reference point (a platen's z), None for a cylinder.
    pub fn plane_z(&self) -> Option<f64> {
        match self.shape {
            WallShape::Plane { point, .. } => Some(point.z),
            WallShape::Cylinder { .. } => None,
        }
    }

    /// Gap between the wall and a sphere (negative = overlap), the unit normal from the wall
    /// towards the sphere, and the velocity of the wall surface there.
    #[inline]
    pub(crate) fn probe(&self, x: &Vec3, r: f64) -> (f64, Vec3, Vec3) {
        match self.shape {
            WallShape::Plane { point, normal } => {
                ((x - point).dot(&normal) - r, normal, self.velocity)
            }
            WallShape::Cylinder { cx, cy, radius } => {
                let rx = x.x - cx;
                let ry = x.y - cy;
                let rho = (rx * rx + ry * ry).sqrt();
                let out = if rho > 0.0 {
                    Vec3::new(rx / rho, ry / rho, 0.0)
                } else {
                    Vec3::new(1.0, 0.0, 0.0)
                };
                (radius - rho - r, -out, out * self.radial_velocity)
            }
        }
    }

    /// Move the wall by one step.
    pub(crate) fn advance(&mut self, dt: f64) {
        match &mut self.shape {
            WallShape::Plane { point, .. } => *point += self.velocity * dt,
            WallShape::Cylinder { radius, .. } => *radius += self.radial_velocity * dt,
        }
    }
}
