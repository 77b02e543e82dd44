//! The synthetic sensor layer applied to a run's AE catalogue: arrivals at the array, picks with
//! noise, location, the error against the DEM origin.

use super::RunError;
use crate::ae::AeCatalogue;
use crate::output::LocatedGlyph;
use crate::procedure::triaxial::{CrackRow, TestOutput};
use crate::scene::{Scene, SensorSettings};
use crate::sensors::stats::{detection_magnitude, located_by_magnitude, LocatedBin};
use crate::sensors::{
    process_catalogue, travel::PhysicalAmplitude, vp_from_elastic, CatalogueReport, LocateConfig,
    LocationVelocity, SensorArray, SourceEvent, Specimen, SynthConfig, VelocityModel,
};
use std::path::{Path, PathBuf};

/// The located catalogue and how it was made.
pub struct SensorResults {
    pub array: PathBuf,
    pub vp_m_s: f64,
    /// Where the P-wave speed came from, in words.
    pub vp_source: String,
    pub pick_sigma_s: f64,
    /// The locator's semi-axis limit \[m\] and blunder guard \[s\].
    pub max_semi_axis_m: f64,
    pub blunder_guard_s: f64,
    pub report: CatalogueReport,
    /// Located share per 0.25-wide bin of the (3D) magnitude.
    pub by_magnitude: Vec<LocatedBin>,
    /// The magnitude above which 95 % of the events are located.
    pub detection_mw: Option<f64>,
    /// Median and 90th percentile of the located-vs-origin distance of the located events at
    /// or above the detection magnitude \[m\].
    pub error_above_detection_m: Option<(f64, f64)>,
    /// Whether vp fell with the crack density in the forward model.
    pub damage_velocity: bool,
    /// The largest amplitude the system records \[dB\], and the hits clipped there.
    pub full_scale_db: f64,
    pub clipped_hits: usize,
}

/// The share of the events above the detection magnitude that must be located.
pub const DETECTION_SHARE: f64 = 0.95;

/// The events at or above the detection magnitude there must be at least: with fewer, the share
/// is that of a handful of the largest events (a run's largest event located alone gave 100 %).
pub const DETECTION_MIN_EVENTS: usize = 20;

/// The specimen's array file, checked against its geometry.
pub fn load_array(scene: &Scene, path: &Path) -> Result<SensorArray, RunError> {
    let spec = Specimen::from_mm(scene.radius * 1e3, scene.height * 1e3)
        .map_err(|e| RunError::Sensors(e.to_string()))?;
    SensorArray::from_file(path, &spec).map_err(|e| RunError::Sensors(e.to_string()))
}

/// The catalogue's events as sources: position, origin time (the event's start: the first motion
/// a picker detects is the onset of the first crack's slip, not the later peak of the moment),
/// moment tensor, duration (start to end: the time its cracks take to run across its zone) and,
/// if `cracks` is given, the crack density ε = Σa³/V of the cracks formed up to its start (a the
/// bond radius, V the specimen's volume).
pub fn source_events(cat: &AeCatalogue, cracks: Option<(&[CrackRow], f64)>) -> Vec<SourceEvent> {
    let mut k = 0;
    let mut a3 = 0.0;
    cat.events
        .iter()
        .filter(|ev| ev.m0 > 0.0)
        .map(|ev| {
            let mut src = SourceEvent::new(
                ev.id,
                ev.start_time,
                crate::engine::Vec3::from(ev.centre),
                ev.m0,
            );
            let t = &ev.tensor;
            src.tensor = Some(nalgebra::Matrix3::new(
                t.m_xx, t.m_xy, t.m_xz, t.m_xy, t.m_yy, t.m_yz, t.m_xz, t.m_yz, t.m_zz,
            ));
            src.duration_s = (ev.end_time - ev.start_time).max(f64::MIN_POSITIVE);
            if let Some((rows, volume)) = cracks {
                while k < rows.len() && rows[k].crack.time <= ev.start_time {
                    a3 += rows[k].crack.bond_radius.powi(3);
                    k += 1;
                }
                src.crack_density = a3 / volume;
            }
            src
        })
        .collect()
}

/// Arrivals, picks and locations of the catalogue's events at the scene's array.
pub fn apply(
    scene: &Scene,
    settings: &SensorSettings,
    array: &SensorArray,
    cat: &AeCatalogue,
    out: &TestOutput,
    bulk_density: f64,
) -> Result<SensorResults, RunError> {
    let s = &out.summary;
    let err = |e: &dyn std::fmt::Display| RunError::Sensors(e.to_string());
    let spec = Specimen::from_mm(scene.radius * 1e3, scene.height * 1e3).map_err(|e| err(&e))?;
    let rho = bulk_density;
    let (vp, vp_source) = match settings.vp {
        Some(v) => (
            v,
            format!("vp = {v} m/s, from the scene ([sensors] vp_m_s)"),
        ),
        None => {
            // the specimen's own P-wave speed, from its measured E and ν and its bulk density;
            // the AE model's elastic constants if the run gave no usable E and ν
            let ae = scene.ae.as_ref();
            let measured =
                s.young_modulus_gpa.is_finite() && s.poisson_ratio > 0.0 && s.poisson_ratio < 0.5;
            let (e, nu) =
                match (measured, ae) {
                    (true, _) => (s.young_modulus_gpa * 1e9, s.poisson_ratio),
                    (false, Some(a)) => (a.shear_wave_young, a.shear_wave_poisson),
                    (false, None) => return Err(RunError::Sensors(
                        "the run gave no usable E and ν for the P-wave speed; set [sensors] vp_m_s"
                            .into(),
                    )),
                };
            let vp = vp_from_elastic(e, nu, rho).map_err(|e| err(&e))?;
            (vp, format!("vp = sqrt(E(1-nu)/(rho(1+nu)(1-2nu))) with the measured E = {:.2} GPa, nu = {:.3} and bulk density {:.0} kg/m3", e * 1e-9, nu, rho))
        }
    };
    let volume = spec.volume_m3();
    let events = source_events(
        cat,
        settings
            .damage_velocity
            .then_some((&out.cracks[..], volume)),
    );
    let velocity = if settings.damage_velocity {
        let nu = if s.poisson_ratio > 0.0 && s.poisson_ratio < 0.5 {
            s.poisson_ratio
        } else {
            crate::sensors::travel::DEFAULT_NU
        };
        VelocityModel::CrackDensity {
            vp0_m_s: vp,
            beta: crate::sensors::travel::beta_dry_penny_cracks(nu),
        }
    } else {
        VelocityModel::Constant { vp_m_s: vp }
    };
    let synth = SynthConfig {
        velocity,
        amplitude: PhysicalAmplitude {
            density_kg_m3: rho,
            quality_factor: settings.quality_factor,
            sensitivity_db: settings.sensitivity_db,
            preamp_gain_db: settings.preamp_gain_db,
            full_scale_v: settings.full_scale_v,
        },
        pick_sigma_s: settings.pick_sigma,
        seed: scene.seed,
    };
    let report = process_catalogue(
        &events,
        array,
        &synth,
        &locate_config(vp, spec, settings),
        LocationVelocity::Configured,
    )
    .map_err(|e| err(&e))?;
    let located: std::collections::HashMap<u64, bool> = report
        .located
        .iter()
        .map(|l| {
            (
                l.event_id,
                l.status() == crate::sensors::LocateStatus::Located,
            )
        })
        .collect();
    let pairs: Vec<(f64, bool)> = cat
        .events
        .iter()
        .map(|e| (e.mw, located.get(&e.id).copied().unwrap_or(false)))
        .collect();
    let top = synth.amplitude.full_scale_db();
    let detection_mw = detection_magnitude(&pairs, DETECTION_SHARE, DETECTION_MIN_EVENTS);
    let mw: std::collections::HashMap<u64, f64> = cat.events.iter().map(|e| (e.id, e.mw)).collect();
    let errs: Vec<f64> = report
        .located
        .iter()
        .filter(|l| l.status() == crate::sensors::LocateStatus::Located)
        .filter(|l| detection_mw.is_some_and(|d| mw.get(&l.event_id).is_some_and(|&m| m >= d)))
        .filter_map(|l| l.distance_to_origin_m)
        .collect();
    let error_above_detection_m =
        crate::sensors::stats::median(&errs).zip(crate::sensors::stats::quantile(&errs, 0.9));
    Ok(SensorResults {
        by_magnitude: located_by_magnitude(&pairs, crate::ae::stats::FIG16_BIN_WIDTH),
        detection_mw,
        error_above_detection_m,
        damage_velocity: settings.damage_velocity,
        full_scale_db: top,
        clipped_hits: report
            .hits
            .iter()
            .filter(|h| h.amplitude_db.is_some_and(|a| a >= top))
            .count(),
        array: settings.array.clone(),
        vp_m_s: vp,
        vp_source,
        pick_sigma_s: synth.pick_sigma_s,
        max_semi_axis_m: settings.max_semi_axis,
        blunder_guard_s: settings.blunder_guard,
        report,
    })
}

/// Located events (status "located" only) with their DEM origin and magnitude, for the MCAP
/// view.
pub fn located_glyphs(report: &CatalogueReport, cat: &AeCatalogue) -> Vec<LocatedGlyph> {
    let mw: std::collections::HashMap<u64, f64> = cat.events.iter().map(|e| (e.id, e.mw)).collect();
    report
        .located
        .iter()
        .filter(|l| l.status() == crate::sensors::LocateStatus::Located)
        .filter_map(|l| {
            let p = l.location.position?;
            let o = l.origin?;
            Some(LocatedGlyph {
                id: l.event_id,
                located: [p.x, p.y, p.z],
                origin: [o.x, o.y, o.z],
                magnitude: mw.get(&l.event_id).copied().unwrap_or(f64::NAN),
            })
        })
        .collect()
}

/// The locator of a run: the scene's pick σ (the noise the forward model adds, so the
/// consistency test is the right one), its semi-axis limit and blunder guard.
fn locate_config(
    vp: f64,
    spec: crate::sensors::Specimen,
    settings: &crate::scene::SensorSettings,
) -> LocateConfig {
    let mut cfg = LocateConfig::new(vp, spec);
    cfg.pick_sigma_s = Some(settings.pick_sigma).filter(|s| *s > 0.0);
    cfg.max_semi_axis_m = settings.max_semi_axis;
    cfg.blunder_s = settings.blunder_guard;
    cfg
}
