//! Scene files: the user's specimen and test, in mm, MPa and GPa with the unit in each key,
//! parsed and validated once here and converted to SI. Every error names the key and the value.

use serde::Deserialize;
use std::path::Path;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum SceneError {
    #[error("cannot read scene file {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("scene file {path}: {message}")]
    Parse { path: String, message: String },
    #[error("scene file {path}: `{key}` = {value}: {why}")]
    Invalid {
        path: String,
        key: String,
        value: String,
        why: String,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub name: String,
    #[serde(default = "one")]
    pub seed: u64,
    pub specimen: SpecimenSection,
    pub contact: ContactSection,
    pub bond: BondSection,
    #[serde(default)]
    pub engine: EngineSection,
    #[serde(default)]
    pub cell: CellSection,
    #[serde(default)]
    pub test: TestSection,
    /// Sensor array file for the synthetic AE sensors, relative to the scene file (absent: no
    /// sensor layer).
    pub sensors: Option<String>,
}

fn one() -> u64 {
    1
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecimenSection {
    pub diameter_mm: f64,
    pub height_mm: f64,
    pub radius_min_mm: f64,
    pub radius_ratio: f64,
    pub density_kg_m3: f64,
    #[serde(default = "f_one")]
    pub resolution_scale: f64,
    #[serde(default = "pack_stress")]
    pub pack_stress_mpa: f64,
    #[serde(default = "porosity")]
    pub porosity_guess: f64,
}
fn f_one() -> f64 {
    1.0
}
fn pack_stress() -> f64 {
    0.1
}
fn porosity() -> f64 {
    0.37
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSection {
    pub modulus_gpa: f64,
    pub stiffness_ratio: f64,
    pub friction: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondSection {
    pub modulus_gpa: f64,
    pub stiffness_ratio: f64,
    #[serde(default = "f_one")]
    pub radius_multiplier: f64,
    pub tensile_strength_mean_mpa: f64,
    #[serde(default)]
    pub tensile_strength_std_mpa: f64,
    pub cohesion_mean_mpa: f64,
    #[serde(default)]
    pub cohesion_std_mpa: f64,
    pub friction_angle_deg: Option<f64>,
    #[serde(default)]
    pub gap_ratio: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineSection {
    pub damping: f64,
    pub timestep_safety: f64,
    pub skin_mm: f64,
}
impl Default for EngineSection {
    fn default() -> Self {
        EngineSection {
            damping: 0.7,
            timestep_safety: 0.8,
            skin_mm: 0.1,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellSection {
    pub platen_friction: f64,
    pub membrane_modulus_mpa: f64,
    pub membrane_thickness_mm: f64,
    /// Sphere–membrane penalty modulus E_c [GPa] (k = π·R·E_c); the engine's timestep counts it.
    /// Absent: 1.0 (the value the CLI used before it was a key).
    #[serde(default = "default_membrane_contact_modulus_gpa")]
    pub membrane_contact_modulus_gpa: f64,
}
fn default_membrane_contact_modulus_gpa() -> f64 {
    1.0
}
impl Default for CellSection {
    fn default() -> Self {
        CellSection {
            platen_friction: 0.0,
            membrane_modulus_mpa: 1.4,
            membrane_thickness_mm: 0.5,
            membrane_contact_modulus_gpa: default_membrane_contact_modulus_gpa(),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TestSection {
    pub confining_mpa: Vec<f64>,
    pub platen_velocity_mm_s: f64,
    pub stop_fraction: f64,
    pub strain_limit: f64,
    pub record_every: u64,
}
impl Default for TestSection {
    fn default() -> Self {
        TestSection {
            confining_mpa: vec![2.0],
            platen_velocity_mm_s: 20.0,
            stop_fraction: 0.7,
            strain_limit: 0.02,
            record_every: 50,
        }
    }
}

/// A validated scene in SI units.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Scene {
    pub name: String,
    pub seed: u64,
    pub radius: f64,
    pub height: f64,
    /// R_min after the resolution scale [m].
    pub rmin: f64,
    pub ratio: f64,
    pub density: f64,
    pub resolution_scale: f64,
    pub pack_stress: f64,
    pub porosity_guess: f64,
    pub contact: crate::engine::ContactModel,
    pub bond: crate::engine::BondModel,
    pub gap_ratio: f64,
    pub damping: f64,
    pub timestep_safety: f64,
    pub skin: f64,
    pub platen_friction: f64,
    pub membrane_modulus: f64,
    pub membrane_thickness: f64,
    /// Sphere–membrane penalty modulus [Pa].
    pub membrane_contact_modulus: f64,
    pub confining: Vec<f64>,
    pub platen_velocity: f64,
    pub stop_fraction: f64,
    pub strain_limit: f64,
    pub record_every: u64,
    /// Sensor array file (resolved against the scene file's folder), if any.
    pub sensors: Option<std::path::PathBuf>,
}

impl serde::Serialize for crate::engine::ContactModel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("ContactModel", 3)?;
        st.serialize_field("modulus_pa", &self.modulus)?;
        st.serialize_field("stiffness_ratio", &self.stiffness_ratio)?;
        st.serialize_field("friction", &self.friction)?;
        st.end()
    }
}

impl serde::Serialize for crate::engine::BondModel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("BondModel", 6)?;
        st.serialize_field("modulus_pa", &self.modulus)?;
        st.serialize_field("stiffness_ratio", &self.stiffness_ratio)?;
        st.serialize_field("radius_multiplier", &self.radius_multiplier)?;
        st.serialize_field("tensile_strength_pa", &self.tensile_strength)?;
        st.serialize_field("cohesion_pa", &self.cohesion)?;
        st.serialize_field("friction_angle_rad", &self.friction_angle)?;
        st.end()
    }
}

impl Scene {
    pub fn from_file(path: &Path) -> Result<Scene, SceneError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
            path: p.clone(),
            source,
        })?;
        let mut scene = Self::from_toml(&text, &p)?;
        if let Some(s) = &scene.sensors {
            if s.is_relative() {
                let base = path.parent().unwrap_or(Path::new("."));
                scene.sensors = Some(base.join(s));
            }
        }
        Ok(scene)
    }

    pub fn from_toml(text: &str, path: &str) -> Result<Scene, SceneError> {
        let f: SceneFile = toml::from_str(text).map_err(|e| SceneError::Parse {
            path: path.to_string(),
            message: e.to_string(),
        })?;
        Self::from_parsed(f, path)
    }

    fn from_parsed(f: SceneFile, path: &str) -> Result<Scene, SceneError> {
        let bad = |key: &str, value: f64, why: &str| SceneError::Invalid {
            path: path.to_string(),
            key: key.to_string(),
            value: value.to_string(),
            why: why.to_string(),
        };
        let pos = |key: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(bad(key, v, "must be a positive number"))
            }
        };
        let nonneg = |key: &str, v: f64| {
            if v >= 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(bad(key, v, "must be zero or positive"))
            }
        };
        let s = &f.specimen;
        let d = pos("specimen.diameter_mm", s.diameter_mm)?;
        let h = pos("specimen.height_mm", s.height_mm)?;
        let rmin = pos("specimen.radius_min_mm", s.radius_min_mm)?;
        let scale = pos("specimen.resolution_scale", s.resolution_scale)?;
        if s.radius_ratio < 1.0 || !s.radius_ratio.is_finite() {
            return Err(bad(
                "specimen.radius_ratio",
                s.radius_ratio,
                "must be at least 1",
            ));
        }
        let rmax = rmin * scale * s.radius_ratio;
        if 2.0 * rmax > 0.25 * d.min(h) {
            return Err(bad(
                "specimen.radius_min_mm",
                s.radius_min_mm,
                "spheres too large for the specimen (the largest diameter must be under a quarter of its diameter and height)",
            ));
        }
        if !(0.3..0.6).contains(&s.porosity_guess) {
            return Err(bad(
                "specimen.porosity_guess",
                s.porosity_guess,
                "must be in [0.3, 0.6)",
            ));
        }
        let c = &f.contact;
        let b = &f.bond;
        if let Some(phi) = b.friction_angle_deg {
            if !(0.0..90.0).contains(&phi) {
                return Err(bad("bond.friction_angle_deg", phi, "must be in [0, 90)"));
            }
        }
        let e = &f.engine;
        if !(0.0..1.0).contains(&e.damping) {
            return Err(bad("engine.damping", e.damping, "must be in [0, 1)"));
        }
        if !(e.timestep_safety > 0.0 && e.timestep_safety <= 1.0) {
            return Err(bad(
                "engine.timestep_safety",
                e.timestep_safety,
                "must be in (0, 1]",
            ));
        }
        let t = &f.test;
        if t.confining_mpa.is_empty() {
            return Err(bad(
                "test.confining_mpa",
                0.0,
                "needs at least one pressure",
            ));
        }
        let mut confining = Vec::new();
        for &p in &t.confining_mpa {
            confining.push(nonneg("test.confining_mpa", p)? * 1e6);
        }
        if !(t.stop_fraction > 0.0 && t.stop_fraction < 1.0) {
            return Err(bad(
                "test.stop_fraction",
                t.stop_fraction,
                "must be in (0, 1)",
            ));
        }
        if t.record_every == 0 {
            return Err(bad("test.record_every", 0.0, "must be at least 1"));
        }
        Ok(Scene {
            name: f.name.clone(),
            seed: f.seed,
            radius: d / 2.0 * 1e-3,
            height: h * 1e-3,
            rmin: rmin * scale * 1e-3,
            ratio: s.radius_ratio,
            density: pos("specimen.density_kg_m3", s.density_kg_m3)?,
            resolution_scale: scale,
            pack_stress: pos("specimen.pack_stress_mpa", s.pack_stress_mpa)? * 1e6,
            porosity_guess: s.porosity_guess,
            contact: crate::engine::ContactModel {
                modulus: pos("contact.modulus_gpa", c.modulus_gpa)? * 1e9,
                stiffness_ratio: pos("contact.stiffness_ratio", c.stiffness_ratio)?,
                friction: nonneg("contact.friction", c.friction)?,
            },
            bond: crate::engine::BondModel {
                modulus: pos("bond.modulus_gpa", b.modulus_gpa)? * 1e9,
                stiffness_ratio: pos("bond.stiffness_ratio", b.stiffness_ratio)?,
                radius_multiplier: pos("bond.radius_multiplier", b.radius_multiplier)?,
                tensile_strength: (
                    pos(
                        "bond.tensile_strength_mean_mpa",
                        b.tensile_strength_mean_mpa,
                    )? * 1e6,
                    nonneg("bond.tensile_strength_std_mpa", b.tensile_strength_std_mpa)? * 1e6,
                ),
                cohesion: (
                    pos("bond.cohesion_mean_mpa", b.cohesion_mean_mpa)? * 1e6,
                    nonneg("bond.cohesion_std_mpa", b.cohesion_std_mpa)? * 1e6,
                ),
                friction_angle: b.friction_angle_deg.map(f64::to_radians),
            },
            gap_ratio: nonneg("bond.gap_ratio", b.gap_ratio)?,
            damping: e.damping,
            timestep_safety: e.timestep_safety,
            skin: pos("engine.skin_mm", e.skin_mm)? * 1e-3,
            platen_friction: nonneg("cell.platen_friction", f.cell.platen_friction)?,
            membrane_modulus: pos("cell.membrane_modulus_mpa", f.cell.membrane_modulus_mpa)? * 1e6,
            membrane_thickness: pos("cell.membrane_thickness_mm", f.cell.membrane_thickness_mm)?
                * 1e-3,
            membrane_contact_modulus: pos(
                "cell.membrane_contact_modulus_gpa",
                f.cell.membrane_contact_modulus_gpa,
            )? * 1e9,
            confining,
            platen_velocity: pos("test.platen_velocity_mm_s", t.platen_velocity_mm_s)? * 1e-3,
            stop_fraction: t.stop_fraction,
            strain_limit: pos("test.strain_limit", t.strain_limit)?,
            record_every: t.record_every,
            sensors: f.sensors.as_ref().map(std::path::PathBuf::from),
        })
    }

    /// The same scene at another resolution scale (R_min = scene R_min / its scale × `scale`).
    pub fn with_resolution(mut self, scale: f64) -> Result<Scene, String> {
        if !(scale > 0.0 && scale.is_finite()) {
            return Err(format!(
                "resolution scale = {scale}: must be a positive number"
            ));
        }
        let rmin = self.rmin / self.resolution_scale * scale;
        if 2.0 * rmin * self.ratio > 0.25 * (2.0 * self.radius).min(self.height) {
            return Err(format!(
                "resolution scale = {scale}: spheres too large for the specimen"
            ));
        }
        self.rmin = rmin;
        self.resolution_scale = scale;
        Ok(self)
    }

    /// The packing settings this scene implies.
    pub fn pack_spec(&self) -> crate::specimen::pack::CylinderPackSpec {
        crate::specimen::pack::CylinderPackSpec {
            radius: self.radius,
            height: self.height,
            rmin: self.rmin,
            ratio: self.ratio,
            density: self.density,
            modulus: self.contact.modulus,
            stiffness_ratio: self.contact.stiffness_ratio,
            porosity_guess: self.porosity_guess,
            target_stress: self.pack_stress,
            seed: self.seed,
        }
    }
}
