//! Sensor arrays: read from TOML (mm in the file, m inside), validated against the specimen.
//!
//! File form (see `sensors/paper-six.toml`):
//!
//! ```toml
//! name = "paper-six"
//! [[sensor]]
//! id = "S1"
//! position_mm = [25.0, 0.0, 20.0]
//! normal = [1.0, 0.0, 0.0]      # outward normal of the sensor face, any length > 0
//! threshold_db = 40.0           # record threshold, dB ref 1 µV at the sensor
//! ```
//!
//! Unknown keys are rejected (a misspelt `threshold_dB` must not silently fall back to nothing).

use nalgebra::Vector3;
use serde::Deserialize;
use std::collections::HashMap;
use thiserror::Error;

/// Distance tolerance for "on the specimen surface" \[m\]: 0.05 mm.
///
/// The paper's coordinates are rounded to 0.01 mm (e.g. (12.5, −21.65) has r = 24.9994 mm), so the
/// tolerance must exceed ~1e-3 mm; 0.05 mm is well below a sensor's face (Nano30: 8 mm diameter).
pub const SURFACE_TOLERANCE_M: f64 = 5.0e-5;

/// The cylindrical specimen in the specimen frame: origin at the centre of the bottom face, z up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Specimen {
    /// Radius \[m\].
    pub radius_m: f64,
    /// Height \[m\].
    pub height_m: f64,
}

impl Specimen {
    /// The paper's φ50×100 mm core (section 3.1, ISRM standard size).
    pub const PAPER: Specimen = Specimen {
        radius_m: 0.025,
        height_m: 0.100,
    };

    /// A specimen from its size in mm, checked (finite and > 0).
    pub fn from_mm(radius_mm: f64, height_mm: f64) -> Result<Specimen, ArrayError> {
        for (field, value) in [("radius_mm", radius_mm), ("height_mm", height_mm)] {
            if !value.is_finite() || value <= 0.0 {
                return Err(ArrayError::BadSpecimen {
                    field,
                    value: value.to_string(),
                });
            }
        }
        Ok(Specimen {
            radius_m: radius_mm * 1e-3,
            height_m: height_mm * 1e-3,
        })
    }

    /// How far `p` lies outside the specimen \[m\] (0 inside or on the surface).
    fn distance_outside(&self, p: &Vector3<f64>) -> f64 {
        let r = (p.x * p.x + p.y * p.y).sqrt();
        let dr = (r - self.radius_m).max(0.0);
        let dz = (-p.z).max(p.z - self.height_m).max(0.0);
        (dr * dr + dz * dz).sqrt()
    }

    /// Whether `p` lies inside the specimen or within `tol` \[m\] of it.
    pub fn contains(&self, p: &Vector3<f64>, tol: f64) -> bool {
        self.distance_outside(p) <= tol
    }

    /// Volume \[m³\].
    pub fn volume_m3(&self) -> f64 {
        std::f64::consts::PI * self.radius_m * self.radius_m * self.height_m
    }
}

/// One AE sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    pub id: String,
    /// Position of the sensor face centre in the specimen frame \[m\].
    pub position: Vector3<f64>,
    /// Outward unit normal of the sensor face (kept for directivity models; not used by the
    /// amplitude model, which is omnidirectional).
    pub normal: Vector3<f64>,
    /// Record threshold \[dB ref 1 µV at the sensor\].
    pub threshold_db: f64,
}

/// A validated sensor array: at least 4 sensors, unique ids, all on or outside the specimen.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorArray {
    pub name: String,
    pub sensors: Vec<Sensor>,
}

/// Errors from reading or validating a sensor array. Each names the field and the value.
#[derive(Debug, Error, PartialEq)]
pub enum ArrayError {
    #[error("cannot read sensor file {path}: {message}")]
    Io { path: String, message: String },
    #[error("sensor file is not valid TOML for a sensor array: {0}")]
    Parse(String),
    #[error("sensor array needs at least 4 sensors (4 unknowns x, y, z, t0); found {found}")]
    TooFewSensors { found: usize },
    #[error("sensor #{index}: field `id` is empty")]
    EmptyId { index: usize },
    #[error("sensor #{index}: field `id` = {id:?} holds {character:?}, which the CSV files and the lists of rejected picks use as separators")]
    IdCharacter {
        index: usize,
        id: String,
        character: char,
    },
    #[error("duplicate sensor id `{id}` (sensors #{first} and #{second})")]
    DuplicateId {
        id: String,
        first: usize,
        second: usize,
    },
    #[error("sensor `{sensor}`: field `{field}` must be a finite number, got {value}")]
    NonFinite {
        sensor: String,
        field: String,
        value: String,
    },
    #[error("sensor `{sensor}`: field `normal` is the zero vector {value}")]
    ZeroNormal { sensor: String, value: String },
    #[error(
        "sensor `{sensor}`: field `position_mm` = {value} is inside the specimen \
         (r = {r_mm:.3} mm, z = {z_mm:.3} mm; radius {radius_mm} mm, height {height_mm} mm); \
         a sensor must be on the surface (within {tol_mm} mm) or outside it"
    )]
    InsideSpecimen {
        sensor: String,
        value: String,
        r_mm: f64,
        z_mm: f64,
        radius_mm: f64,
        height_mm: f64,
        tol_mm: f64,
    },
    #[error(
        "sensor `{sensor}`: field `normal` = {value} points into the specimen \
         (outward surface normal there is {surface})"
    )]
    InwardNormal {
        sensor: String,
        value: String,
        surface: String,
    },
    #[error("specimen: field `{field}` must be a finite number > 0, got {value}")]
    BadSpecimen { field: &'static str, value: String },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ArrayFile {
    #[serde(default)]
    name: String,
    #[serde(default)]
    source: String,
    #[serde(default)]
    sensor: Vec<SensorFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SensorFile {
    id: String,
    position_mm: [f64; 3],
    normal: [f64; 3],
    threshold_db: f64,
}

fn fmt3(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", v[0], v[1], v[2])
}

impl SensorArray {
    /// Read and validate an array file.
    pub fn from_file(
        path: &std::path::Path,
        specimen: &Specimen,
    ) -> Result<SensorArray, ArrayError> {
        let text = std::fs::read_to_string(path).map_err(|e| ArrayError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml_str(&text, specimen)
    }

    /// Parse and validate the TOML text of an array file.
    pub fn from_toml_str(text: &str, specimen: &Specimen) -> Result<SensorArray, ArrayError> {
        let file: ArrayFile = toml::from_str(text).map_err(|e| ArrayError::Parse(e.to_string()))?;
        let _ = &file.source;
        let sensors = file
            .sensor
            .into_iter()
            .map(|s| Sensor {
                id: s.id,
                position: Vector3::from(s.position_mm) * 1e-3,
                normal: Vector3::from(s.normal),
                threshold_db: s.threshold_db,
            })
            .collect();
        Self::new(file.name, sensors, specimen)
    }

    /// Build and validate an array from sensors in SI units. Normals are normalised.
    ///
    /// Checks, in this order per sensor: non-empty unique id, finite position / normal /
    /// threshold, non-zero normal, position on or outside the specimen (within
    /// [`SURFACE_TOLERANCE_M`]), and for a sensor on the surface a normal that does not point
    /// into the specimen. Then at least 4 sensors.
    pub fn new(
        name: String,
        mut sensors: Vec<Sensor>,
        specimen: &Specimen,
    ) -> Result<SensorArray, ArrayError> {
        let mut seen: HashMap<String, usize> = HashMap::new();
        for (index, s) in sensors.iter_mut().enumerate() {
            let index1 = index + 1;
            if s.id.trim().is_empty() {
                return Err(ArrayError::EmptyId { index: index1 });
            }
            if let Some(c) = s.id.chars().find(|c| ",;:\"\n\r".contains(*c)) {
                return Err(ArrayError::IdCharacter {
                    index: index1,
                    id: s.id.clone(),
                    character: c,
                });
            }
            if let Some(&first) = seen.get(&s.id) {
                return Err(ArrayError::DuplicateId {
                    id: s.id.clone(),
                    first,
                    second: index1,
                });
            }
            seen.insert(s.id.clone(), index1);
            let pos_mm = [s.position.x * 1e3, s.position.y * 1e3, s.position.z * 1e3];
            let nrm = [s.normal.x, s.normal.y, s.normal.z];
            let checks: [(&str, &[f64]); 3] = [
                ("position_mm", &pos_mm),
                ("normal", &nrm),
                ("threshold_db", std::slice::from_ref(&s.threshold_db)),
            ];
            for (field, vals) in checks {
                if vals.iter().any(|v| !v.is_finite()) {
                    let value = if vals.len() == 3 {
                        fmt3(&[vals[0], vals[1], vals[2]])
                    } else {
                        vals[0].to_string()
                    };
                    return Err(ArrayError::NonFinite {
                        sensor: s.id.clone(),
                        field: field.to_string(),
                        value,
                    });
                }
            }
            let n = s.normal.norm();
            if n == 0.0 || !n.is_finite() {
                return Err(ArrayError::ZeroNormal {
                    sensor: s.id.clone(),
                    value: fmt3(&nrm),
                });
            }
            s.normal /= n;
            let p = s.position;
            let r = (p.x * p.x + p.y * p.y).sqrt();
            let tol = SURFACE_TOLERANCE_M;
            let inside = r < specimen.radius_m - tol && p.z > tol && p.z < specimen.height_m - tol;
            if inside {
                return Err(ArrayError::InsideSpecimen {
                    sensor: s.id.clone(),
                    value: fmt3(&pos_mm),
                    r_mm: r * 1e3,
                    z_mm: p.z * 1e3,
                    radius_mm: specimen.radius_m * 1e3,
                    height_mm: specimen.height_m * 1e3,
                    tol_mm: tol * 1e3,
                });
            }
            // Outward surface normal where the sensor touches the specimen (if it does).
            let on_lateral = (r - specimen.radius_m).abs() <= tol
                && p.z >= -tol
                && p.z <= specimen.height_m + tol;
            let on_bottom = p.z.abs() <= tol && r <= specimen.radius_m + tol;
            let on_top = (p.z - specimen.height_m).abs() <= tol && r <= specimen.radius_m + tol;
            let surface = if on_lateral && r > 0.0 {
                Some(Vector3::new(p.x / r, p.y / r, 0.0))
            } else if on_bottom {
                Some(-Vector3::z())
            } else if on_top {
                Some(Vector3::z())
            } else {
                None
            };
            if let Some(sn) = surface {
                if s.normal.dot(&sn) <= 0.0 {
                    return Err(ArrayError::InwardNormal {
                        sensor: s.id.clone(),
                        value: fmt3(&nrm),
                        surface: format!("[{:.3}, {:.3}, {:.3}]", sn.x, sn.y, sn.z),
                    });
                }
            }
        }
        if sensors.len() < 4 {
            return Err(ArrayError::TooFewSensors {
                found: sensors.len(),
            });
        }
        Ok(SensorArray { name, sensors })
    }

    /// Index of the sensor with this id.
    pub fn index_of(&self, id: &str) -> Option<usize> {
        self.sensors.iter().position(|s| s.id == id)
    }

    /// The paper's six sensors (section 3.1, Fig. 7), the same as `sensors/paper-six.toml`, with
    /// radial outward normals and the 40 dB threshold.
    pub fn paper_six() -> SensorArray {
        let pos_mm = [
            [25.0, 0.0, 20.0],
            [-25.0, 0.0, 20.0],
            [12.5, -21.65, 50.0],
            [-12.5, 21.65, 50.0],
            [12.5, -21.65, 80.0],
            [-12.5, 21.65, 80.0],
        ];
        let sensors = pos_mm
            .iter()
            .enumerate()
            .map(|(i, p)| Sensor {
                id: format!("S{}", i + 1),
                position: Vector3::from(*p) * 1e-3,
                normal: Vector3::new(p[0], p[1], 0.0) / 25.0,
                threshold_db: 40.0,
            })
            .collect();
        SensorArray::new("paper-six".into(), sensors, &Specimen::PAPER)
            .expect("the paper's array is valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_outside_the_cylinder() {
        let s = Specimen::PAPER;
        let mm = |x: f64, y: f64, z: f64| Vector3::new(x, y, z) * 1e-3;
        assert_eq!(s.distance_outside(&mm(0.0, 0.0, 50.0)), 0.0);
        assert!((s.distance_outside(&mm(30.0, 0.0, 50.0)) - 5e-3).abs() < 1e-15);
        assert!((s.distance_outside(&mm(0.0, 0.0, -2.0)) - 2e-3).abs() < 1e-15);
        // Beyond the rim: the corner distance, sqrt(3² + 4²) = 5 mm.
        assert!((s.distance_outside(&mm(28.0, 0.0, 104.0)) - 5e-3).abs() < 1e-15);
        assert!((s.volume_m3() - std::f64::consts::PI * 0.025 * 0.025 * 0.1).abs() < 1e-18);
    }

    #[test]
    fn paper_six_builds() {
        let a = SensorArray::paper_six();
        assert_eq!(a.sensors.len(), 6);
        assert_eq!(a.index_of("S4"), Some(3));
        assert_eq!(a.index_of("S7"), None);
    }
}
