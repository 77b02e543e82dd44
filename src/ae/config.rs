//! Settings of the AE model and its errors.

use serde::{Deserialize, Serialize};

/// Errors of the AE module. Messages name the field and the offending value.
#[derive(Debug, thiserror::Error)]
pub enum AeError {
    #[error("invalid AE setting `{field}` = {value}: {reason}")]
    InvalidConfig {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("invalid input `{field}`: {reason}")]
    InvalidInput { field: &'static str, reason: String },
}

fn check(field: &'static str, value: f64, ok: bool, reason: &'static str) -> Result<(), AeError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(AeError::InvalidConfig {
            field,
            value,
            reason,
        })
    }
}

/// Where the shear-wave speed of the specimen comes from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ShearWaveSpeed {
    /// From the specimen's (macroscopic) elastic properties: `vs = sqrt(G/ρ)`,
    /// `G = E / (2 (1 + ν))`. Use the specimen's bulk density (mass of the assembly over its
    /// volume), not the particle density, and E, ν of the assembly (e.g. measured in the run's
    /// elastic stage, or the lab values of Table 1).
    Elastic {
        young_pa: f64,
        poisson: f64,
        density_kg_m3: f64,
    },
    /// A measured or otherwise known value \[m/s\].
    Measured { vs_m_s: f64 },
}

impl ShearWaveSpeed {
    /// The speed \[m/s\], after checking the inputs.
    pub fn value(&self) -> Result<f64, AeError> {
        match *self {
            ShearWaveSpeed::Elastic {
                young_pa,
                poisson,
                density_kg_m3,
            } => {
                check(
                    "shear_wave.young_pa",
                    young_pa,
                    young_pa > 0.0,
                    "must be > 0",
                )?;
                check(
                    "shear_wave.poisson",
                    poisson,
                    poisson > -1.0 && poisson < 0.5,
                    "must be in (-1, 0.5)",
                )?;
                check(
                    "shear_wave.density_kg_m3",
                    density_kg_m3,
                    density_kg_m3 > 0.0,
                    "must be > 0",
                )?;
                let g = young_pa / (2.0 * (1.0 + poisson));
                Ok((g / density_kg_m3).sqrt())
            }
            ShearWaveSpeed::Measured { vs_m_s } => {
                check("shear_wave.vs_m_s", vs_m_s, vs_m_s > 0.0, "must be > 0")?;
                Ok(vs_m_s)
            }
        }
    }

    /// One line for the run's output saying where vs came from.
    pub fn describe(&self) -> String {
        match *self {
            ShearWaveSpeed::Elastic {
                young_pa,
                poisson,
                density_kg_m3,
            } => format!(
                "vs = sqrt(G/rho), G = E/(2(1+nu)), from E = {:.4} GPa, nu = {:.4}, rho = {:.1} kg/m3",
                young_pa / 1e9,
                poisson,
                density_kg_m3
            ),
            ShearWaveSpeed::Measured { vs_m_s } => format!("vs = {vs_m_s:.1} m/s (measured)"),
        }
    }
}

/// Which cracks join an open event (paper section 2.2.2; [`super::cluster`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SameEventRule {
    /// The paper's: a crack within the event's duration and zone joins it only when it occurs
    /// at another contact point of the event's source particles (one of its two particles is a
    /// source particle).
    #[default]
    Contacts,
    /// Wider: also when one of its particles touches a source particle (a neighbour).
    Neighbours,
}

impl SameEventRule {
    /// The scene's spelling.
    pub fn name(self) -> &'static str {
        match self {
            SameEventRule::Contacts => "contacts",
            SameEventRule::Neighbours => "neighbours",
        }
    }
}

/// Default crack speed as a fraction of the shear-wave speed: 0.5.
///
/// Hazzard & Young (2002) set an event's duration as the time a crack running at half the
/// shear-wave speed needs to reach the edge of the source zone. The paper (section 2.2.2, citing
/// them) says the crack runs "two times as fast as" the shear wave; a crack cannot outrun the
/// Rayleigh wave (≈ 0.92 vs), so we read that as a slip for "half as fast" and keep
/// Hazzard & Young's 0.5. Set [`AeConfig::crack_speed_fraction`] = 2.0 to follow the text literally
/// (shorter durations, fewer multi-crack events).
pub const DEFAULT_CRACK_SPEED_FRACTION: f64 = 0.5;

/// Settings of the AE model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AeConfig {
    /// Shear-wave speed of the specimen.
    pub shear_wave: ShearWaveSpeed,
    /// Crack speed / shear-wave speed (> 0). Default [`DEFAULT_CRACK_SPEED_FRACTION`] = 0.5.
    pub crack_speed_fraction: f64,
    /// Constant `c` in `Mw = (2/3) log10(M0) − c`. Default 6.0, the paper's eq. (11);
    /// Hanks–Kanamori's is 6.07 ([`super::moment::MW_CONSTANT_HANKS_KANAMORI`]).
    pub mw_constant: f64,
    /// Which cracks join an open event. Default [`SameEventRule::Contacts`], the paper's.
    pub same_event_rule: SameEventRule,
}

impl AeConfig {
    /// The defaults with the given shear-wave speed.
    pub fn new(shear_wave: ShearWaveSpeed) -> Self {
        AeConfig {
            shear_wave,
            crack_speed_fraction: DEFAULT_CRACK_SPEED_FRACTION,
            mw_constant: super::moment::MW_CONSTANT_PAPER,
            same_event_rule: SameEventRule::Contacts,
        }
    }

    /// Checks every field; returns the crack speed \[m/s\].
    pub fn validate(&self) -> Result<f64, AeError> {
        let vs = self.shear_wave.value()?;
        check(
            "crack_speed_fraction",
            self.crack_speed_fraction,
            self.crack_speed_fraction > 0.0,
            "must be > 0 (crack speed as a fraction of the shear-wave speed)",
        )?;
        check(
            "mw_constant",
            self.mw_constant,
            true,
            "must be a finite number",
        )?;
        Ok(vs * self.crack_speed_fraction)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elastic_shear_wave_speed() {
        // E = 20 GPa, ν = 0.25 → G = 8 GPa; ρ = 2000 → vs = 2000 m/s exactly (sqrt of 4e6).
        let vs = ShearWaveSpeed::Elastic {
            young_pa: 20e9,
            poisson: 0.25,
            density_kg_m3: 2000.0,
        }
        .value()
        .unwrap();
        assert!((vs - 2000.0).abs() < 1e-9);
    }

    #[test]
    fn bad_fraction_is_named() {
        let mut c = AeConfig::new(ShearWaveSpeed::Measured { vs_m_s: 1000.0 });
        c.crack_speed_fraction = 0.0;
        let msg = c.validate().unwrap_err().to_string();
        assert!(
            msg.contains("crack_speed_fraction") && msg.contains("= 0"),
            "{msg}"
        );
        let bad = ShearWaveSpeed::Elastic {
            young_pa: 1e9,
            poisson: 0.5,
            density_kg_m3: 1.0,
        };
        let msg = bad.value().unwrap_err().to_string();
        assert!(
            msg.contains("shear_wave.poisson") && msg.contains("0.5"),
            "{msg}"
        );
    }
}
