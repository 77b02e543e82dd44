//! Foxglove's well-known message schemas, from the official SDK (the `foxglove` crate).
//!
//! The scene, transform and log messages are the SDK's typed structs
//! ([`foxglove::messages`]), encoded as **protobuf**: each channel carries the schema's
//! `FileDescriptorSet` (schema encoding `protobuf`), so any reader decodes them from the file
//! alone. Our own `dem.TestState` (the numbers for Foxglove's Plot panel) has no SDK type: it
//! stays JSON with its JSON schema (`src/output/schemas/dem.TestState.json`) on a raw channel.
//!
//! Also here: small constructors for the SDK's `Option`-heavy structs, the quaternions that
//! orient glyphs, the colour maps and number rounding.

pub use foxglove::messages::{
    ArrowPrimitive, Color, CylinderPrimitive, Duration, FrameTransform, KeyValuePair,
    LinePrimitive, Log, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive,
    TextPrimitive, Timestamp, TriangleListPrimitive, Vector3,
};

/// `foxglove.LinePrimitive.Type`.
pub use foxglove::messages::line_primitive::Type as LineType;

/// Our own `dem.TestState` JSON schema (Draft 2020-12): the numbers for Foxglove's Plot panel.
pub const TEST_STATE_SCHEMA: &str = include_str!("schemas/dem.TestState.json");

/// A `foxglove.Timestamp` from nanoseconds (seconds saturate at `u32::MAX`, year 2106).
pub fn timestamp(ns: u64) -> Timestamp {
    let sec = (ns / 1_000_000_000).min(u32::MAX as u64) as u32;
    Timestamp::new(sec, (ns % 1_000_000_000) as u32)
}

/// A `foxglove.Duration` from nanoseconds (seconds saturate at `i32::MAX`).
pub fn duration(ns: u64) -> Duration {
    let sec = (ns / 1_000_000_000).min(i32::MAX as u64) as i32;
    Duration::new(sec, (ns % 1_000_000_000) as u32)
}

/// `foxglove.Vector3`.
pub fn v3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

/// The same value on all three axes (the size of a sphere, for instance).
pub fn splat(v: f64) -> Vector3 {
    v3(v, v, v)
}

/// `foxglove.Point3` of a `Vector3`.
pub fn point3(v: Vector3) -> Point3 {
    Point3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// The identity rotation.
pub const IDENTITY: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

/// A pose at `position`, rotated by `orientation`.
pub fn pose(position: Vector3, orientation: Quaternion) -> Option<Pose> {
    Some(Pose {
        position: Some(position),
        orientation: Some(orientation),
    })
}

/// A pose at `position`, not rotated.
pub fn pose_at(position: Vector3) -> Option<Pose> {
    pose(position, IDENTITY)
}

/// The identity pose.
pub fn pose_identity() -> Option<Pose> {
    pose_at(splat(0.0))
}

/// `foxglove.Color`, components in [0, 1].
pub const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// The paper's convention for tensile cracks.
pub const TENSILE: Color = rgba(0.9, 0.1, 0.1, 1.0);
/// The paper's convention for shear cracks.
pub const SHEAR: Color = rgba(0.1, 0.25, 0.95, 1.0);
/// Particles without a field to colour them by, and NaN field values.
pub const NEUTRAL: Color = rgba(0.6, 0.6, 0.6, 1.0);

/// `foxglove.KeyValuePair`.
pub fn kv(key: &str, value: impl ToString) -> KeyValuePair {
    KeyValuePair {
        key: key.to_string(),
        value: value.to_string(),
    }
}

/// An entity with no primitives yet (lifetime 0: it stays until replaced or deleted).
pub fn entity(timestamp: Timestamp, frame_id: &str, id: String, lifetime: Duration) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp),
        frame_id: frame_id.to_string(),
        id,
        lifetime: Some(lifetime),
        ..Default::default()
    }
}

/// `foxglove.Log.Level`, in our names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    Debug = 1,
    Info = 2,
    Warning = 3,
    Error = 4,
    Fatal = 5,
}

/// The shortest rotation taking the unit vector `from` onto the unit vector `to`.
/// Both must be unit vectors. Antiparallel vectors give a half turn about an axis
/// perpendicular to `from`.
fn rotation_between(from: [f64; 3], to: [f64; 3]) -> Quaternion {
    let d = from[0] * to[0] + from[1] * to[1] + from[2] * to[2];
    if d < -1.0 + 1e-12 {
        // Half turn about any axis perpendicular to `from`.
        let a = if from[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let c = cross(from, a);
        let n = norm(c);
        return Quaternion {
            x: c[0] / n,
            y: c[1] / n,
            z: c[2] / n,
            w: 0.0,
        };
    }
    let c = cross(from, to);
    let w = 1.0 + d;
    let n = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + w * w).sqrt();
    Quaternion {
        x: c[0] / n,
        y: c[1] / n,
        z: c[2] / n,
        w: w / n,
    }
}

/// Rotation taking the cylinder's local z axis onto `normal` (a unit vector).
pub fn z_onto(normal: [f64; 3]) -> Quaternion {
    rotation_between([0.0, 0.0, 1.0], normal)
}

/// Rotation taking the arrow's local x axis onto `dir` (a unit vector).
pub fn x_onto(dir: [f64; 3]) -> Quaternion {
    rotation_between([1.0, 0.0, 0.0], dir)
}

/// Components rounded to `decimals` decimal places (better compression).
pub fn rounded(q: Quaternion, decimals: i32) -> Quaternion {
    Quaternion {
        x: round_to(q.x, decimals),
        y: round_to(q.y, decimals),
        z: round_to(q.z, decimals),
        w: round_to(q.w, decimals),
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Euclidean length of a 3-vector.
pub fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// `x` rounded to `decimals` decimal places.
///
/// Dividing the rounded integer by a power of ten gives the double nearest to the decimal, so
/// serde_json (shortest round-trip formatting) prints it with at most `decimals` digits.
pub fn round_to(x: f64, decimals: i32) -> f64 {
    let s = 10f64.powi(decimals);
    let r = (x * s).round() / s;
    if r == 0.0 {
        0.0 // no "-0.0"
    } else {
        r
    }
}

/// A colour map for scalar fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorMap {
    /// Perceptually uniform, dark purple → yellow (matplotlib's viridis).
    #[default]
    Viridis,
    /// Diverging blue → grey → red (Moreland's cool–warm), for signed fields.
    CoolWarm,
    /// Dark grey → white.
    Grey,
}

const VIRIDIS: [[f64; 3]; 9] = [
    [0.267004, 0.004874, 0.329415],
    [0.275191, 0.194905, 0.496005],
    [0.212395, 0.359683, 0.551710],
    [0.153364, 0.497000, 0.557724],
    [0.122312, 0.633153, 0.530398],
    [0.288921, 0.758394, 0.428426],
    [0.626579, 0.854645, 0.223353],
    [0.762373, 0.876424, 0.137064],
    [0.993248, 0.906157, 0.143936],
];
const COOLWARM: [[f64; 3]; 5] = [
    [0.230, 0.299, 0.754],
    [0.552, 0.690, 0.996],
    [0.866, 0.866, 0.866],
    [0.956, 0.604, 0.486],
    [0.706, 0.016, 0.150],
];
const GREY: [[f64; 3]; 2] = [[0.15, 0.15, 0.15], [1.0, 1.0, 1.0]];

impl ColorMap {
    /// Colour of `t` in [0, 1] (clamped), quantised to 256 levels and 3 decimals so that
    /// equal colours compress well. NaN gives [`NEUTRAL`].
    pub fn color(self, t: f64, alpha: f64) -> Color {
        if t.is_nan() {
            return Color {
                a: alpha,
                ..NEUTRAL
            };
        }
        let t = (t.clamp(0.0, 1.0) * 255.0).round() / 255.0;
        let table: &[[f64; 3]] = match self {
            ColorMap::Viridis => &VIRIDIS,
            ColorMap::CoolWarm => &COOLWARM,
            ColorMap::Grey => &GREY,
        };
        let x = t * (table.len() - 1) as f64;
        let i = (x.floor() as usize).min(table.len() - 2);
        let f = x - i as f64;
        let c = |k: usize| round_to(table[i][k] + f * (table[i + 1][k] - table[i][k]), 3);
        Color {
            r: c(0),
            g: c(1),
            b: c(2),
            a: alpha,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotate(q: Quaternion, v: [f64; 3]) -> [f64; 3] {
        // v' = v + 2w (u × v) + 2 u × (u × v)
        let u = [q.x, q.y, q.z];
        let t = cross(u, v);
        let t = [2.0 * t[0], 2.0 * t[1], 2.0 * t[2]];
        let ut = cross(u, t);
        [
            v[0] + q.w * t[0] + ut[0],
            v[1] + q.w * t[1] + ut[1],
            v[2] + q.w * t[2] + ut[2],
        ]
    }

    #[test]
    fn z_onto_normal_rotates_z_onto_it() {
        let s = 1.0 / 3f64.sqrt();
        for n in [
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
            [s, s, -s],
        ] {
            let r = rotate(z_onto(n), [0.0, 0.0, 1.0]);
            for k in 0..3 {
                assert!((r[k] - n[k]).abs() < 1e-12, "{n:?} -> {r:?}");
            }
            let r = rotate(x_onto(n), [1.0, 0.0, 0.0]);
            for k in 0..3 {
                assert!((r[k] - n[k]).abs() < 1e-12, "{n:?} -> {r:?}");
            }
        }
    }

    #[test]
    fn rounding_prints_short() {
        assert_eq!(
            serde_json::to_string(&round_to(0.0123456789, 6)).unwrap(),
            "0.012346"
        );
        assert_eq!(serde_json::to_string(&round_to(-1e-9, 6)).unwrap(), "0.0");
    }

    #[test]
    fn colormap_ends_and_nan() {
        assert_eq!(ColorMap::Viridis.color(0.0, 1.0).r, 0.267);
        assert_eq!(ColorMap::Viridis.color(2.0, 1.0).g, 0.906);
        assert_eq!(ColorMap::Grey.color(f64::NAN, 0.5).a, 0.5);
    }
}
