//! Forward model: P-wave velocity, arrival times, amplitudes, record threshold and pick noise.
//!
//! Everything here is SI: m, s, Pa, kg/m³, N·m. Amplitudes are in dB ref 1 µV at the sensor, the
//! convention of commercial AE systems (e.g. MISTRAS "dB_AE", before the preamplifier gain),
//! from the event's moment tensor ([`PhysicalAmplitude`]).

use super::array::SensorArray;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use thiserror::Error;

/// Errors of the forward model; each names the field and the value.
#[derive(Debug, Error, PartialEq)]
pub enum TravelError {
    #[error("field `{field}` = {value} is not valid: {why}")]
    BadParameter {
        field: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("event {id}: field `{field}` = {value} is not a finite number")]
    BadEvent {
        id: u64,
        field: &'static str,
        value: String,
    },
}

fn check(field: &'static str, value: f64, ok: bool, why: &'static str) -> Result<(), TravelError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(TravelError::BadParameter { field, value, why })
    }
}

/// P-wave velocity of an isotropic elastic solid \[m/s\]:
///
/// vp = sqrt( E (1 − ν) / ( ρ (1 + ν) (1 − 2ν) ) ) = sqrt(M/ρ), M the P-wave (oedometric) modulus.
///
/// `e_pa`: Young's modulus \[Pa\]; `nu`: Poisson's ratio (−1 < ν < 0.5); `density_kg_m3`: bulk
/// density of the specimen \[kg/m³\] (for a DEM specimen: particle density × (1 − porosity)).
///
/// Note: lab "E" from the stress–strain slope (the paper's Table 1) is a static modulus; the dynamic
/// modulus of a sandstone is usually larger, so this vp tends to be low for real rock.
pub fn vp_from_elastic(e_pa: f64, nu: f64, density_kg_m3: f64) -> Result<f64, TravelError> {
    check("e_pa", e_pa, e_pa > 0.0, "Young's modulus must be > 0")?;
    check(
        "nu",
        nu,
        nu > -1.0 && nu < 0.5,
        "Poisson's ratio must be in (-1, 0.5)",
    )?;
    check(
        "density_kg_m3",
        density_kg_m3,
        density_kg_m3 > 0.0,
        "density must be > 0",
    )?;
    Ok((e_pa * (1.0 - nu) / (density_kg_m3 * (1.0 + nu) * (1.0 - 2.0 * nu))).sqrt())
}

/// Default Young's modulus \[Pa\]: 21.34 GPa, the paper's average over Table 1 (section 3.1).
pub const DEFAULT_E_PA: f64 = 21.34e9;
/// Default Poisson's ratio: 0.208, the mean of the twelve values in the paper's Table 1.
pub const DEFAULT_NU: f64 = 0.208;
/// Default bulk density \[kg/m³\]: 2500. **Our assumption** (a typical argillaceous sandstone); the
/// paper gives only the DEM particle density (2800 kg/m³, Table 2), not the core's bulk density.
pub const DEFAULT_DENSITY_KG_M3: f64 = 2500.0;

/// The default vp \[m/s\] from [`DEFAULT_E_PA`], [`DEFAULT_NU`], [`DEFAULT_DENSITY_KG_M3`]
/// (about 3096 m/s).
pub fn default_vp() -> f64 {
    vp_from_elastic(DEFAULT_E_PA, DEFAULT_NU, DEFAULT_DENSITY_KG_M3).unwrap_or(3000.0)
}

/// First-order sensitivity β of vp to crack density for dry, randomly oriented penny-shaped cracks
/// in the dilute (non-interacting) limit, so that vp ≈ vp0 (1 − β ε), ε = N⟨a³⟩/V.
///
/// From the dilute moduli of Budiansky & O'Connell (1976, Int. J. Solids Struct. 12, 81–97), as
/// also given in Sadd, *Elasticity* (Example 14-10):
/// K/K0 = 1 − (16/9)(1 − ν²)/(1 − 2ν) ε,  G/G0 = 1 − (32/45)(1 − ν)(5 − ν)/(2 − ν) ε.
/// With M = K + 4G/3 and vp ∝ √M, to first order
/// β = ½ \[ (16/9)(1 − ν²)/(1 − 2ν) · K0/M0 + (32/45)(1 − ν)(5 − ν)/(2 − ν) · (4/3)G0/M0 \],
/// K0/M0 = (1 + ν)/(3(1 − ν)), (4/3)G0/M0 = 2(1 − 2ν)/(3(1 − ν)). β(0.208) ≈ 1.11, β(0.25) ≈ 1.07.
pub fn beta_dry_penny_cracks(nu: f64) -> f64 {
    let a = 16.0 / 9.0 * (1.0 - nu * nu) / (1.0 - 2.0 * nu);
    let b = 32.0 / 45.0 * (1.0 - nu) * (5.0 - nu) / (2.0 - nu);
    let k_over_m = (1.0 + nu) / (3.0 * (1.0 - nu));
    let g_over_m = 2.0 * (1.0 - 2.0 * nu) / (3.0 * (1.0 - nu));
    0.5 * (a * k_over_m + b * g_over_m)
}

/// The P-wave velocity the forward model uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VelocityModel {
    /// One velocity for all events \[m/s\].
    Constant { vp_m_s: f64 },
    /// vp = vp0 · max(1 − β ε, 0.05), ε the crack density at the event's time (dimensionless,
    /// ε = N⟨a³⟩/V; [`SourceEvent::crack_density`]). Linear, isotropic, homogeneous: a damaged
    /// zone is smeared over the whole specimen. Valid for small βε (dilute cracks); the floor at
    /// 5 % of vp0 only keeps the velocity positive. Default β: [`beta_dry_penny_cracks`].
    CrackDensity { vp0_m_s: f64, beta: f64 },
}

impl VelocityModel {
    /// vp \[m/s\] at crack density `crack_density`.
    pub fn vp_at(&self, crack_density: f64) -> f64 {
        match *self {
            VelocityModel::Constant { vp_m_s } => vp_m_s,
            VelocityModel::CrackDensity { vp0_m_s, beta } => {
                vp0_m_s * (1.0 - beta * crack_density.max(0.0)).max(0.05)
            }
        }
    }

    fn validate(&self) -> Result<(), TravelError> {
        match *self {
            VelocityModel::Constant { vp_m_s } => {
                check("vp_m_s", vp_m_s, vp_m_s > 0.0, "velocity must be > 0")
            }
            VelocityModel::CrackDensity { vp0_m_s, beta } => {
                check("vp0_m_s", vp0_m_s, vp0_m_s > 0.0, "velocity must be > 0")?;
                check("beta", beta, beta >= 0.0, "beta must be >= 0")
            }
        }
    }
}

/// Reference voltage of the dB scale: 1 µV at the sensor.
pub const DB_REF_V: f64 = 1e-6;

/// Amplitude model: the far-field P wave of the event's moment tensor at each sensor, as the
/// sensor and its preamplifier record it. Each part and its source:
///
/// 1. **Radiation and spreading** (Aki & Richards 2002, *Quantitative Seismology*, eq. 4.29): the
///    far-field P displacement of a point moment-tensor source in an unbounded homogeneous
///    isotropic solid is `u(x, t) = γ (γᵀ Ṁ(t − r/vp) γ) / (4π ρ vp³ r)`, γ the unit vector from
///    source to receiver, r the distance, ρ the density. `γᵀMγ` is the radiation pattern: for a
///    double couple of fault normal n and slip s, `2 M0 (γ·n)(γ·s)` = M0 sin 2θ cos φ; for a
///    tensile crack of area A opening by u along n, M = uA(λI + 2μ nnᵀ) and
///    `γᵀMγ = uA (λ + 2μ (γ·n)²)` (tests: `tests/sensors_amplitude.rs`).
/// 2. **Source time function**: M(t) = M·S(t), S a raised-cosine ramp from 0 to 1 over the
///    event's duration τ (the time its cracks take to run across its zone: [`SourceEvent::duration_s`],
///    so it is tied to the event's size), S(t) = (1 − cos(πt/τ))/2. The peak particle velocity is
///    then `v = π |γᵀMγ| / (8 ρ vp³ r τ²)` (S̈ peaks at π²/(2τ²)).
/// 3. **Attenuation**: `exp(−π f r / (Q vp))` at the pulse's dominant frequency f = 1/τ, Q the P
///    quality factor (scene value; default [`PhysicalAmplitude::DEFAULT_Q`]).
/// 4. **Sensor orientation**: the sensor measures the motion along its face normal n_s, and a P
///    wave moves the ground along γ: factor |γ·n_s| (no free-surface amplification, no aperture
///    effect: an 8 mm Nano30 face is smaller than the ~1 cm wavelength).
/// 5. **Sensitivity and gain**: V = S·v_n with S in V/(m/s) (a resonant sensor's peak
///    sensitivity: the pulse's energy is taken to lie in the sensor's band, 125–750 kHz for a
///    Nano30, where a 1–5 µs pulse puts it); the amplitude in dB ref 1 µV at the sensor
///    (`dB_AE`, the convention of commercial AE systems: the preamplifier gain is removed), and
///    clipped at the digitiser's full scale referred to the sensor, `20 log10(V_fs / G / 1 µV)`
///    (10 V full scale behind a 40 dB preamp: 100 dB).
///
/// Events without a moment tensor (a known-source map, lab catalogues) radiate with the rms P
/// radiation of a double couple over the focal sphere, sqrt(4/15) M0 (Aki & Richards, 4.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicalAmplitude {
    /// Density of the specimen \[kg/m³\] (for a DEM specimen its bulk density).
    pub density_kg_m3: f64,
    /// P-wave quality factor Q.
    pub quality_factor: f64,
    /// Sensor sensitivity \[dB ref 1 V/(m/s)\].
    pub sensitivity_db: f64,
    /// Preamplifier gain \[dB\].
    pub preamp_gain_db: f64,
    /// Digitiser full scale \[V\] (after the preamplifier).
    pub full_scale_v: f64,
}

impl Default for PhysicalAmplitude {
    fn default() -> Self {
        PhysicalAmplitude {
            density_kg_m3: DEFAULT_DENSITY_KG_M3,
            quality_factor: Self::DEFAULT_Q,
            sensitivity_db: Self::DEFAULT_SENSITIVITY_DB,
            preamp_gain_db: Self::DEFAULT_PREAMP_GAIN_DB,
            full_scale_v: Self::DEFAULT_FULL_SCALE_V,
        }
    }
}

/// rms of the P radiation pattern of a double couple over the focal sphere, sqrt(4/15).
pub const RMS_DC_P_RADIATION: f64 = 0.516_397_779_494_322_2;

/// What an amplitude is made of, for one (event, sensor) pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AmplitudeParts {
    /// γᵀMγ \[N·m\] (signed: positive for a compressional first motion).
    pub radiation_nm: f64,
    /// Peak particle velocity along γ at the sensor, after attenuation \[m/s\].
    pub velocity_m_s: f64,
    /// |γ·n_s|.
    pub incidence: f64,
    /// Amplitude \[dB ref 1 µV at the sensor\], clipped at full scale.
    pub db: f64,
    /// Whether it was clipped, and the value before.
    pub clipped: bool,
    pub unclipped_db: f64,
}

impl PhysicalAmplitude {
    /// Default Q: 50. **Our assumption**: an order of magnitude for dry sandstone at ultrasonic
    /// frequencies (Toksöz, Johnston & Timur 1979, Geophysics 44, 681–690, give Q of tens for dry
    /// sandstones; the exact value for this rock is not known).
    pub const DEFAULT_Q: f64 = 50.0;
    /// Default sensitivity: 62 dB ref 1 V/(m/s) (≈ 1,260 V/(m/s)): the peak sensitivity of a
    /// PAC (MISTRAS) Nano30 as we recall its product data sheet (not checked against a copy
    /// here; set yours, or fit it to lab amplitudes: `demae sensitivity`).
    pub const DEFAULT_SENSITIVITY_DB: f64 = 62.0;
    /// Default preamplifier gain: 40 dB (PAC 2/4/6 set to 40 dB, the common setting, and the
    /// reference of the paper's 40 dB threshold in dB_AE).
    pub const DEFAULT_PREAMP_GAIN_DB: f64 = 40.0;
    /// Default digitiser full scale: 10 V (±10 V input of PAC PCI-2 / Micro-II boards), i.e.
    /// 100 dB_AE behind the 40 dB preamp.
    pub const DEFAULT_FULL_SCALE_V: f64 = 10.0;
    /// Distances below this are treated as this \[m\] (1 mm).
    pub const R_MIN_M: f64 = 1e-3;

    /// The largest amplitude the system records \[dB ref 1 µV at the sensor\].
    pub fn full_scale_db(&self) -> f64 {
        20.0 * (self.full_scale_v / DB_REF_V).log10() - self.preamp_gain_db
    }

    /// The amplitude of `ev` at a sensor at `sensor` with face normal `normal` (unit), for the
    /// P-wave speed `vp`. An event with zero moment gives −∞ dB.
    pub fn parts(
        &self,
        ev: &SourceEvent,
        sensor: &Vector3<f64>,
        normal: &Vector3<f64>,
        vp: f64,
    ) -> AmplitudeParts {
        let d = sensor - ev.position;
        let r = d.norm().max(Self::R_MIN_M);
        let g = if d.norm() > 0.0 {
            d / d.norm()
        } else {
            *normal
        };
        let radiation = match &ev.tensor {
            Some(m) => (g.transpose() * m * g)[(0, 0)],
            None => RMS_DC_P_RADIATION * ev.m0,
        };
        let tau = ev.duration_s.max(1e-9);
        let v0 = std::f64::consts::PI * radiation.abs()
            / (8.0 * self.density_kg_m3 * vp.powi(3) * r * tau * tau);
        let att = (-std::f64::consts::PI * r / (tau * self.quality_factor * vp)).exp();
        let v = v0 * att;
        let incidence = g.dot(normal).abs();
        let volts = 10f64.powf(self.sensitivity_db / 20.0) * v * incidence;
        let raw = if volts > 0.0 {
            20.0 * (volts / DB_REF_V).log10()
        } else {
            f64::NEG_INFINITY
        };
        let top = self.full_scale_db();
        AmplitudeParts {
            radiation_nm: radiation,
            velocity_m_s: v,
            incidence,
            db: raw.min(top),
            clipped: raw > top,
            unclipped_db: raw,
        }
    }

    fn validate(&self) -> Result<(), TravelError> {
        check(
            "density_kg_m3",
            self.density_kg_m3,
            self.density_kg_m3 > 0.0,
            "density must be > 0",
        )?;
        check(
            "quality_factor",
            self.quality_factor,
            self.quality_factor > 0.0,
            "Q must be > 0",
        )?;
        check(
            "sensitivity_db",
            self.sensitivity_db,
            true,
            "must be finite",
        )?;
        check(
            "preamp_gain_db",
            self.preamp_gain_db,
            true,
            "must be finite",
        )?;
        check(
            "full_scale_v",
            self.full_scale_v,
            self.full_scale_v > 0.0,
            "must be > 0",
        )
    }
}

/// Default pick-noise standard deviation \[s\]: 0.2 µs, two samples at 10 MHz. This is the upper
/// end of the 0.1–0.2 µs usually quoted for AIC onset pickers on laboratory AE at 10 MHz sampling
/// (our reading of the literature, e.g. Kurz et al. 2005, Ultrasonics 43, 538–546, who compare
/// AIC with manual picks; the exact figure there was not checked).
pub const DEFAULT_PICK_SIGMA_S: f64 = 0.2e-6;

/// Source duration of an event that does not give one \[s\]: 3.5 µs, that of one crack between
/// two 1.67 mm spheres in this specimen (zone 3.3 mm at half the shear-wave speed, ~1,900 m/s).
pub const DEFAULT_SOURCE_DURATION_S: f64 = 3.5e-6;

/// One source in an event catalogue (DEM or otherwise). SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceEvent {
    pub id: u64,
    /// Origin time \[s\].
    pub time_s: f64,
    /// Hypocentre in the specimen frame \[m\].
    pub position: Vector3<f64>,
    /// Scalar seismic moment M0 \[N·m\].
    pub m0: f64,
    /// Crack density ε = N⟨a³⟩/V at the event's time (for [`VelocityModel::CrackDensity`]); 0 if
    /// unknown.
    pub crack_density: f64,
    /// The moment tensor \[N·m\] (None: unknown; the amplitude then uses a double couple's
    /// rms radiation).
    pub tensor: Option<nalgebra::Matrix3<f64>>,
    /// Duration of the source \[s\] (the rise of its moment; [`PhysicalAmplitude`]).
    pub duration_s: f64,
}

impl SourceEvent {
    /// An event with zero crack density, no tensor and a source duration of
    /// [`DEFAULT_SOURCE_DURATION_S`].
    pub fn new(id: u64, time_s: f64, position: Vector3<f64>, m0: f64) -> SourceEvent {
        SourceEvent {
            id,
            time_s,
            position,
            m0,
            crack_density: 0.0,
            tensor: None,
            duration_s: DEFAULT_SOURCE_DURATION_S,
        }
    }

    fn validate(&self) -> Result<(), TravelError> {
        let bad = |field, value: String| TravelError::BadEvent {
            id: self.id,
            field,
            value,
        };
        if !self.time_s.is_finite() {
            return Err(bad("time_s", self.time_s.to_string()));
        }
        if self.position.iter().any(|v| !v.is_finite()) {
            return Err(bad("position", format!("{:?}", self.position.as_slice())));
        }
        if !self.m0.is_finite() {
            return Err(bad("m0", self.m0.to_string()));
        }
        if !self.crack_density.is_finite() {
            return Err(bad("crack_density", self.crack_density.to_string()));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(bad("duration_s", self.duration_s.to_string()));
        }
        if let Some(m) = &self.tensor {
            if m.iter().any(|v| !v.is_finite()) {
                return Err(bad("tensor", format!("{:?}", m.as_slice())));
            }
        }
        Ok(())
    }
}

/// One hit: an event's arrival at one sensor. From the forward model or from a lab picks file.
#[derive(Debug, Clone, PartialEq)]
pub struct Hit {
    pub event_id: u64,
    pub sensor_id: String,
    /// Picked arrival time \[s\] (with pick noise for synthetic hits).
    pub arrival_s: f64,
    /// Peak amplitude \[dB ref 1 µV\], if known (as recorded: clipped at full scale).
    pub amplitude_db: Option<f64>,
    /// The amplitude before clipping (synthetic hits only).
    pub unclipped_db: Option<f64>,
    /// Whether the sensor recorded it (amplitude ≥ threshold). Picks from a file are recorded.
    pub recorded: bool,
}

/// Settings of the synthetic sensor layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SynthConfig {
    pub velocity: VelocityModel,
    pub amplitude: PhysicalAmplitude,
    /// Standard deviation of the Gaussian pick noise \[s\] (0: exact arrivals).
    pub pick_sigma_s: f64,
    /// Seed of the noise generator (Xoshiro256PlusPlus).
    pub seed: u64,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            velocity: VelocityModel::Constant {
                vp_m_s: default_vp(),
            },
            amplitude: PhysicalAmplitude::default(),
            pick_sigma_s: DEFAULT_PICK_SIGMA_S,
            seed: 1,
        }
    }
}

impl SynthConfig {
    /// Check every parameter (finite, in range).
    pub fn validate(&self) -> Result<(), TravelError> {
        self.velocity.validate()?;
        self.amplitude.validate()?;
        let s = self.pick_sigma_s;
        check("pick_sigma_s", s, s >= 0.0, "pick noise must be >= 0")
    }
}

/// Arrival time \[s\] at `sensor` of a P wave from `source` at `t0`: t0 + |sensor − source| / vp.
pub fn arrival_time(t0: f64, source: &Vector3<f64>, sensor: &Vector3<f64>, vp: f64) -> f64 {
    t0 + (sensor - source).norm() / vp
}

/// Hits of every event at every sensor of the array, in catalogue order then array order.
///
/// For each (event, sensor): r = |sensor − source|, vp from the velocity model at the event's
/// crack density, arrival = t0 + r/vp + n with n ~ N(0, σ²) (one draw per pair, in this order,
/// from Xoshiro256PlusPlus seeded with `cfg.seed`, so the result is deterministic and does not
/// depend on which hits are recorded), amplitude from [`PhysicalAmplitude::parts`] (its clipped `db`), and
/// recorded = amplitude ≥ the sensor's threshold.
pub fn synthesize_hits(
    events: &[SourceEvent],
    array: &SensorArray,
    cfg: &SynthConfig,
) -> Result<Vec<Hit>, TravelError> {
    cfg.validate()?;
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(cfg.seed);
    let normal = Normal::new(0.0, cfg.pick_sigma_s.max(f64::MIN_POSITIVE)).map_err(|_| {
        TravelError::BadParameter {
            field: "pick_sigma_s",
            value: cfg.pick_sigma_s,
            why: "pick noise must be >= 0",
        }
    })?;
    let mut hits = Vec::with_capacity(events.len() * array.sensors.len());
    for ev in events {
        ev.validate()?;
        let vp = cfg.velocity.vp_at(ev.crack_density);
        for s in &array.sensors {
            let r = (s.position - ev.position).norm();
            let noise = if cfg.pick_sigma_s > 0.0 {
                normal.sample(&mut rng)
            } else {
                0.0
            };
            let parts = cfg.amplitude.parts(ev, &s.position, &s.normal, vp);
            let amp = parts.db;
            hits.push(Hit {
                unclipped_db: Some(parts.unclipped_db),
                event_id: ev.id,
                sensor_id: s.id.clone(),
                arrival_s: ev.time_s + r / vp + noise,
                amplitude_db: Some(amp),
                recorded: amp >= s.threshold_db,
            });
        }
    }
    Ok(hits)
}
