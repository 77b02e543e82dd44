//! Forward model: P-wave velocity, arrival times, amplitudes, record threshold and pick noise.
//!
//! Everything here is SI: m, s, Pa, kg/m³, N·m. Amplitudes are in dB ref 1 µV at the sensor, the
//! convention of commercial AE systems (e.g. MISTRAS "dB_AE", before the preamplifier gain).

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

/// Amplitude model: a point source whose peak voltage at the sensor falls off as 1/r with
/// exponential (anelastic) attenuation,
///
/// V(r) = K · M0 · exp(−α r) / r,   A_dB = 20 log10( V / 1 µV ),
///
/// r the straight-ray source–sensor distance \[m\] (floored at [`AmplitudeModel::R_MIN_M`]),
/// M0 the scalar seismic moment \[N·m\], α \[Np/m\] and K \[V·m/(N·m)\] a calibration constant.
///
/// What it assumes: far-field body-wave spreading in an unbounded medium (no free-surface or
/// cylinder reflections, no near field, although r is only a few cm against wavelengths of
/// ~1–2 cm); an isotropic radiation pattern and an omnidirectional sensor (no focal mechanism, no
/// incidence angle); a sensor whose peak output is proportional to M0 (no corner-frequency or
/// sensor-response shaping, so large and small events have the same spectrum). It is a ranking
/// model for "which sensors record an event", not a physical prediction of volts.
///
/// Calibration of K (**our choice**, not from the paper): K = 1e-5 V·m/(N·m) makes an event of
/// M0 = 1 N·m (magnitude −6.0 by the paper's eq. (11), M = (2/3) lg M0 − 6, the small end of its
/// Fig. 16) reach exactly 40 dB at r = 100 mm without attenuation, and an M = −4.5 event at 20 mm
/// about 99 dB, so the paper's DEM magnitude range maps into the 40–100 dB window of a
/// MISTRAS-type system. For lab comparison K should be fitted to recorded amplitudes.
///
/// Attenuation α (**our assumption**): α = π f / (Q vp) with f = 150 kHz (the resonance region of a
/// PAC Nano30; not checked against its data sheet), Qp = 50 (order of magnitude for dry sandstone
/// at ultrasonic frequencies, e.g. Toksöz, Johnston & Timur 1979, Geophysics 44, 681–690; value
/// not checked) and vp ≈ 3100 m/s: α ≈ 3.0 Np/m ≈ 26 dB/m, i.e. ≤ 2.5 dB across the core.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AmplitudeModel {
    /// Calibration constant K \[V·m/(N·m)\].
    pub k_v_m_per_nm: f64,
    /// Attenuation coefficient α \[Np/m\] (1 Np/m = 8.686 dB/m).
    pub alpha_np_per_m: f64,
}

impl Default for AmplitudeModel {
    fn default() -> Self {
        AmplitudeModel {
            k_v_m_per_nm: Self::DEFAULT_K,
            alpha_np_per_m: Self::DEFAULT_ALPHA_NP_PER_M,
        }
    }
}

impl AmplitudeModel {
    /// Default K \[V·m/(N·m)\]; see the type's documentation.
    pub const DEFAULT_K: f64 = 1e-5;
    /// Default α \[Np/m\]; see the type's documentation.
    pub const DEFAULT_ALPHA_NP_PER_M: f64 = 3.0;
    /// Distances below this are treated as this \[m\] (1 mm; a Nano30 face is 8 mm across).
    pub const R_MIN_M: f64 = 1e-3;

    /// Amplitude \[dB ref 1 µV\] of an event of moment `m0` \[N·m\] at distance `r_m` \[m\].
    /// −∞ for m0 ≤ 0.
    pub fn amplitude_db(&self, m0: f64, r_m: f64) -> f64 {
        if m0 <= 0.0 {
            return f64::NEG_INFINITY;
        }
        let r = r_m.max(Self::R_MIN_M);
        20.0 * (self.k_v_m_per_nm * m0 / (r * DB_REF_V)).log10()
            - 20.0 * std::f64::consts::LOG10_E * self.alpha_np_per_m * r
    }

    /// The distance \[m\] at which an event of moment `m0` falls to `threshold_db`:
    /// solve K M0 e^(−α r)/r = V_th, i.e. r e^(α r) = q with q = K M0 / V_th, so
    /// r = W0(α q)/α (Lambert W, principal branch), r = q when α = 0.
    /// Beyond this distance the sensor does not record the event. (Ignores the R_MIN_M floor:
    /// the result is meaningful when it exceeds R_MIN_M.)
    pub fn threshold_distance_m(&self, m0: f64, threshold_db: f64) -> f64 {
        if m0 <= 0.0 {
            return 0.0;
        }
        let v_th = DB_REF_V * 10f64.powf(threshold_db / 20.0);
        let q = self.k_v_m_per_nm * m0 / v_th;
        if self.alpha_np_per_m == 0.0 {
            q
        } else {
            lambert_w0(self.alpha_np_per_m * q) / self.alpha_np_per_m
        }
    }

    fn validate(&self) -> Result<(), TravelError> {
        let k = self.k_v_m_per_nm;
        let a = self.alpha_np_per_m;
        check(
            "k_v_m_per_nm",
            k,
            k > 0.0,
            "calibration constant must be > 0",
        )?;
        check("alpha_np_per_m", a, a >= 0.0, "attenuation must be >= 0")
    }
}

/// Lambert W, principal branch, for x ≥ 0 (Halley iteration; converges to machine precision).
pub fn lambert_w0(x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let mut w = if x < 1.0 {
        x * (1.0 - x)
    } else {
        x.ln() - x.ln().ln().max(0.0)
    };
    if x < 1.0 && w <= 0.0 {
        w = x / 2.0;
    }
    for _ in 0..100 {
        let ew = w.exp();
        let f = w * ew - x;
        let wp1 = w + 1.0;
        let dw = f / (ew * wp1 - (w + 2.0) * f / (2.0 * wp1));
        w -= dw;
        if dw.abs() <= 1e-15 * (1.0 + w.abs()) {
            break;
        }
    }
    w
}

/// Default pick-noise standard deviation \[s\]: 0.2 µs, two samples at 10 MHz. This is the upper
/// end of the 0.1–0.2 µs usually quoted for AIC onset pickers on laboratory AE at 10 MHz sampling
/// (our reading of the literature, e.g. Kurz et al. 2005, Ultrasonics 43, 538–546, who compare
/// AIC with manual picks; the exact figure there was not checked).
pub const DEFAULT_PICK_SIGMA_S: f64 = 0.2e-6;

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
}

impl SourceEvent {
    /// An event with zero crack density.
    pub fn new(id: u64, time_s: f64, position: Vector3<f64>, m0: f64) -> SourceEvent {
        SourceEvent {
            id,
            time_s,
            position,
            m0,
            crack_density: 0.0,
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
    /// Peak amplitude \[dB ref 1 µV\], if known.
    pub amplitude_db: Option<f64>,
    /// Whether the sensor recorded it (amplitude ≥ threshold). Picks from a file are recorded.
    pub recorded: bool,
}

/// Settings of the synthetic sensor layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SynthConfig {
    pub velocity: VelocityModel,
    pub amplitude: AmplitudeModel,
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
            amplitude: AmplitudeModel::default(),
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
/// depend on which hits are recorded), amplitude from [`AmplitudeModel::amplitude_db`], and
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
            let amp = cfg.amplitude.amplitude_db(ev.m0, r);
            hits.push(Hit {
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
