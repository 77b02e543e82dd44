//! Foxglove's well-known message schemas, written as JSON.
//!
//! The structs below serialise (serde) to exactly the JSON that the official Foxglove JSON
//! schemas accept. Those schemas come from the npm package `@foxglove/schemas` **2.1.0**
//! (`require("@foxglove/schemas/jsonschema")`), vendored unchanged in `src/output/schemas/`
//! and embedded in every file we write, so that any reader can validate the messages.
//!
//! The official schemas mark *every* field of a `SceneEntity` and of each primitive as required,
//! so unused primitive lists are always written as `[]`: the structs have no optional fields.
//!
//! Also here: the quaternions that orient glyphs, the colour maps and number rounding.

use serde::Serialize;

/// Official `foxglove.SceneUpdate` JSON schema (`@foxglove/schemas` 2.1.0).
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("schemas/foxglove.SceneUpdate.json");
/// Official `foxglove.FrameTransform` JSON schema (`@foxglove/schemas` 2.1.0).
pub const FRAME_TRANSFORM_SCHEMA: &str = include_str!("schemas/foxglove.FrameTransform.json");
/// Official `foxglove.Log` JSON schema (`@foxglove/schemas` 2.1.0).
pub const LOG_SCHEMA: &str = include_str!("schemas/foxglove.Log.json");
/// Our own `dem.TestState` JSON schema (Draft 2020-12): the numbers for Foxglove's Plot panel.
pub const TEST_STATE_SCHEMA: &str = include_str!("schemas/dem.TestState.json");

/// `time` in Foxglove messages: seconds and nanoseconds since the log-time origin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Timestamp {
    pub sec: u64,
    pub nsec: u32,
}

impl Timestamp {
    /// From nanoseconds.
    pub fn from_ns(ns: u64) -> Self {
        Timestamp {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `foxglove.Vector3` (also used for `foxglove.Point3`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Vector3 {
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Vector3 { x, y, z }
    }
    /// The same value on all three axes (the size of a sphere, for instance).
    pub fn splat(v: f64) -> Self {
        Vector3 { x: v, y: v, z: v }
    }
}

/// `foxglove.Quaternion` (x, y, z, w).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// The shortest rotation taking the unit vector `from` onto the unit vector `to`.
    /// Both must be unit vectors. Antiparallel vectors give a half turn about an axis
    /// perpendicular to `from`.
    fn rotation_between(from: [f64; 3], to: [f64; 3]) -> Self {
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
    pub fn z_onto(normal: [f64; 3]) -> Self {
        Self::rotation_between([0.0, 0.0, 1.0], normal)
    }

    /// Rotation taking the arrow's local x axis onto `dir` (a unit vector).
    pub fn x_onto(dir: [f64; 3]) -> Self {
        Self::rotation_between([1.0, 0.0, 0.0], dir)
    }

    /// Components rounded to `decimals` decimal places (smaller JSON, better compression).
    pub fn rounded(self, decimals: i32) -> Self {
        Quaternion {
            x: round_to(self.x, decimals),
            y: round_to(self.y, decimals),
            z: round_to(self.z, decimals),
            w: round_to(self.w, decimals),
        }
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

/// `foxglove.Color`, components in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    pub const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Self {
        Color { r, g, b, a }
    }
    /// The paper's convention for tensile cracks.
    pub const TENSILE: Color = Color::rgba(0.9, 0.1, 0.1, 1.0);
    /// The paper's convention for shear cracks.
    pub const SHEAR: Color = Color::rgba(0.1, 0.25, 0.95, 1.0);
    /// Particles without a field to colour them by, and NaN field values.
    pub const NEUTRAL: Color = Color::rgba(0.6, 0.6, 0.6, 1.0);
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        position: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
        orientation: Quaternion::IDENTITY,
    };
    /// At `position`, not rotated.
    pub fn at(position: Vector3) -> Self {
        Pose {
            position,
            orientation: Quaternion::IDENTITY,
        }
    }
}

/// `foxglove.SpherePrimitive`: `size` is the diameter on each axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpherePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.CubePrimitive`: `size` is the edge length on each axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CubePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.CylinderPrimitive`: axis along local z; `size` = (diameter x, diameter y, height).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CylinderPrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

/// `foxglove.ArrowPrimitive`: points along local +x.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArrowPrimitive {
    pub pose: Pose,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

/// `foxglove.LineType`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineType {
    LineStrip = 0,
    LineLoop = 1,
    LineList = 2,
}

impl Serialize for LineType {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(*self as u8)
    }
}

/// `foxglove.LinePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub kind: LineType,
    pub pose: Pose,
    /// Pixels if `scale_invariant`, else metres.
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Vector3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// `foxglove.TriangleListPrimitive`: with `indices`, `points` is a vertex buffer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TriangleListPrimitive {
    pub pose: Pose,
    pub points: Vec<Vector3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextPrimitive {
    pub pose: Pose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

impl KeyValuePair {
    pub fn new(key: &str, value: impl ToString) -> Self {
        KeyValuePair {
            key: key.to_string(),
            value: value.to_string(),
        }
    }
}

/// `foxglove.SceneEntity`. Every list is required by the official schema, so all are present.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    pub timestamp: Timestamp,
    pub frame_id: String,
    pub id: String,
    /// Zero: the entity stays until replaced (same `id`) or deleted.
    pub lifetime: Timestamp,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: Vec<ArrowPrimitive>,
    pub cubes: Vec<CubePrimitive>,
    pub spheres: Vec<SpherePrimitive>,
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: Vec<TriangleListPrimitive>,
    pub texts: Vec<TextPrimitive>,
    /// Always empty: we never ship 3D models.
    pub models: [u8; 0],
}

impl SceneEntity {
    /// An entity with no primitives yet.
    pub fn new(timestamp: Timestamp, frame_id: &str, id: String, lifetime: Timestamp) -> Self {
        SceneEntity {
            timestamp,
            frame_id: frame_id.to_string(),
            id,
            lifetime,
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: [],
        }
    }
}

/// `foxglove.SceneEntityDeletionType`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeletionType {
    MatchingId = 0,
    All = 1,
}

impl Serialize for DeletionType {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(*self as u8)
    }
}

/// `foxglove.SceneEntityDeletion`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntityDeletion {
    pub timestamp: Timestamp,
    #[serde(rename = "type")]
    pub kind: DeletionType,
    pub id: String,
}

/// `foxglove.SceneUpdate`: both lists are required.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneUpdate {
    pub deletions: Vec<SceneEntityDeletion>,
    pub entities: Vec<SceneEntity>,
}

/// `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    pub timestamp: Timestamp,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `foxglove.LogLevel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    Debug = 1,
    Info = 2,
    Warning = 3,
    Error = 4,
    Fatal = 5,
}

impl Serialize for LogLevel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(*self as u8)
    }
}

/// `foxglove.Log`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Log {
    pub timestamp: Timestamp,
    pub level: LogLevel,
    pub message: String,
    pub name: String,
    pub file: String,
    pub line: u32,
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
    /// equal colours compress well. NaN gives [`Color::NEUTRAL`].
    pub fn color(self, t: f64, alpha: f64) -> Color {
        if t.is_nan() {
            return Color {
                a: alpha,
                ..Color::NEUTRAL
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
            let r = rotate(Quaternion::z_onto(n), [0.0, 0.0, 1.0]);
            for k in 0..3 {
                assert!((r[k] - n[k]).abs() < 1e-12, "{n:?} -> {r:?}");
            }
            let r = rotate(Quaternion::x_onto(n), [1.0, 0.0, 0.0]);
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
