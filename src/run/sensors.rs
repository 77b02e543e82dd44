//! The synthetic sensor layer applied to a run's AE catalogue: arrivals at the array, picks with
//! noise, location, the error against the DEM origin.

use super::RunError;
use crate::ae::AeCatalogue;
use crate::output::LocatedGlyph;
use crate::procedure::triaxial::TestSummary;
use crate::scene::{Scene, SensorSettings};
use crate::sensors::{
    process_catalogue, vp_from_elastic, AmplitudeModel, CatalogueReport, LocateConfig,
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
    pub report: CatalogueReport,
}

/// The specimen's array file, checked against its geometry.
pub fn load_array(scene: &Scene, path: &Path) -> Result<SensorArray, RunError> {
    let spec = Specimen::from_mm(scene.radius * 1e3, scene.height * 1e3)
        .map_err(|e| RunError::Sensors(e.to_string()))?;
    SensorArray::from_file(path, &spec).map_err(|e| RunError::Sensors(e.to_string()))
}

/// Arrivals, picks and locations of the catalogue's events at the scene's array.
pub fn apply(
    scene: &Scene,
    settings: &SensorSettings,
    array: &SensorArray,
    cat: &AeCatalogue,
    s: &TestSummary,
    bulk_density: f64,
) -> Result<SensorResults, RunError> {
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
    let events: Vec<SourceEvent> = cat
        .events
        .iter()
        .filter(|ev| ev.m0 > 0.0)
        .map(|ev| {
            SourceEvent::new(
                ev.id,
                ev.start_time,
                crate::engine::Vec3::from(ev.centre),
                ev.m0,
            )
        })
        .collect();
    let synth = SynthConfig {
        velocity: VelocityModel::Constant { vp_m_s: vp },
        amplitude: AmplitudeModel {
            k_v_m_per_nm: settings.amplitude_k,
            alpha_np_per_m: settings.attenuation_np_per_m,
        },
        pick_sigma_s: settings.pick_sigma,
        seed: scene.seed,
    };
    let report = process_catalogue(
        &events,
        array,
        &synth,
        &LocateConfig::new(vp, spec),
        LocationVelocity::Configured,
    )
    .map_err(|e| err(&e))?;
    Ok(SensorResults {
        array: settings.array.clone(),
        vp_m_s: vp,
        vp_source,
        pick_sigma_s: synth.pick_sigma_s,
        report,
    })
}

/// Located events with their DEM origin and magnitude, for the MCAP view.
pub fn located_glyphs(report: &CatalogueReport, cat: &AeCatalogue) -> Vec<LocatedGlyph> {
    let mw: std::collections::HashMap<u64, f64> = cat.events.iter().map(|e| (e.id, e.mw)).collect();
    report
        .located
        .iter()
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
