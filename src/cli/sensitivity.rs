//! `demae sensitivity`: the sensor sensitivity that makes a run's synthetic hit amplitudes
//! distributed as a lab AE system's.
//!
//! ```text
//! demae sensitivity out/cp2 --lab-picks lab-picks.csv
//! ```

use anyhow::{bail, Context};
use demae::sensors::picks::parse_picks;
use demae::sensors::sensitivity::fit_sensitivity;
use demae::sensors::{SensorArray, Specimen};
use std::collections::HashMap;
use std::path::PathBuf;

/// Arguments of `demae sensitivity`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct SensitivityArgs {
    /// A finished test's folder (with hits.csv and summary.json; for a multi-pressure run, one
    /// of its cp* folders).
    pub run: PathBuf,
    /// The lab's picks CSV (event_id,sensor_id,arrival_s,amplitude_db; the array of the run):
    /// its recorded amplitudes are the target distribution.
    #[arg(long)]
    pub lab_picks: PathBuf,
}

pub fn run(a: &SensitivityArgs) -> anyhow::Result<()> {
    let summary_path = a.run.join("summary.json");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&summary_path)
            .with_context(|| format!("{}: a finished test's folder?", summary_path.display()))?,
    )
    .with_context(|| summary_path.display().to_string())?;
    let field = |path: &[&str]| -> anyhow::Result<serde_json::Value> {
        let mut v = &summary;
        for k in path {
            v = v.get(*k).with_context(|| {
                format!(
                    "{}: no `{}` (was the run made with a [sensors] section?)",
                    summary_path.display(),
                    path.join(".")
                )
            })?;
        }
        Ok(v.clone())
    };
    let array_path = PathBuf::from(
        field(&["sensors", "array"])?
            .as_str()
            .context("sensors.array is not a path")?,
    );
    let sensitivity = field(&["scene", "sensors", "sensitivity_db"])?
        .as_f64()
        .context("scene.sensors.sensitivity_db is not a number")?;
    let full_scale = field(&["sensors", "full_scale_db"])?
        .as_f64()
        .context("sensors.full_scale_db is not a number")?;
    let geom = |k: &str| -> anyhow::Result<f64> {
        field(&["scene", k])?
            .as_f64()
            .with_context(|| format!("scene.{k} is not a number"))
    };
    let spec = Specimen::from_mm(geom("radius")? * 1e3, geom("height")? * 1e3)?;
    let array = SensorArray::from_file(&array_path, &spec)?;
    let thresholds: HashMap<&str, f64> = array
        .sensors
        .iter()
        .map(|s| (s.id.as_str(), s.threshold_db))
        .collect();
    let hits_path = a.run.join("hits.csv");
    let text = std::fs::read_to_string(&hits_path)
        .with_context(|| format!("{}: a run with a sensor layer?", hits_path.display()))?;
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let h = rd.headers()?.clone();
    let col = |name: &str| {
        h.iter()
            .position(|c| c == name)
            .with_context(|| format!("{}: no column `{name}`", hits_path.display()))
    };
    let (cs, ca) = (col("sensor_id")?, col("amplitude_unclipped_db")?);
    let mut synthetic = Vec::new();
    for (k, row) in rd.records().enumerate() {
        let row = row.with_context(|| format!("{} row {}", hits_path.display(), k + 1))?;
        let Some(&t) = thresholds.get(&row[cs]) else {
            bail!(
                "{} row {}: sensor `{}` is not in the array {}",
                hits_path.display(),
                k + 1,
                &row[cs],
                array_path.display()
            );
        };
        // an empty amplitude: a nodal direction (no signal at all)
        let amp = row[ca].parse::<f64>().unwrap_or(f64::NEG_INFINITY);
        synthetic.push((amp, t));
    }
    let lab_text =
        std::fs::read_to_string(&a.lab_picks).with_context(|| a.lab_picks.display().to_string())?;
    let lab: Vec<f64> = parse_picks(&lab_text, &array)
        .with_context(|| a.lab_picks.display().to_string())?
        .iter()
        .filter_map(|h| h.amplitude_db)
        .collect();
    let fit = fit_sensitivity(&synthetic, &lab, full_scale).map_err(anyhow::Error::msg)?;
    println!(
        "KS distance of the recorded amplitudes: {:.3} at the run's sensitivity ({sensitivity:.2} dB ref 1 V/(m/s)), {:.3} at {:+.2} dB",
        fit.ks_distance_unshifted, fit.ks_distance, fit.shift_db
    );
    println!(
        "{} of {} synthetic hits recorded at the fitted sensitivity; {} lab hits",
        fit.synthetic_recorded, fit.synthetic_hits, fit.lab_hits
    );
    println!("[sensors]");
    println!(
        "sensitivity_db_ref_v_per_m_s = {:.2}   # fitted by demae sensitivity to {}",
        sensitivity + fit.shift_db,
        a.lab_picks.display()
    );
    Ok(())
}
