//! The run folder of a triaxial test: stress_strain.csv, cracks.csv, summary.json and a plot.
//! Files are written to a temporary name and renamed, so a folder never holds a half file.

use super::files::CsvText;
use crate::procedure::triaxial::{CrackRow, Record};
use plotters::prelude::*;
use std::io::Write;
use std::path::Path;

/// Write `bytes` to `path` atomically (temporary file, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// The `stress_strain.csv` text: the header [`STRESS_STRAIN_HEADER`], one row per record.
pub fn stress_strain_csv(records: &[Record]) -> String {
    let mut t = CsvText::new("", STRESS_STRAIN_HEADER);
    for r in records {
        t.row(stress_strain_row(r));
    }
    t.finish()
}

/// The columns of `stress_strain.csv`.
pub const STRESS_STRAIN_HEADER: &str = "step,time_s,stage,axial_strain,axial_stress_mpa,deviatoric_stress_mpa,confining_stress_mpa,lateral_strain,volumetric_strain,lateral_strain_envelope,tensile_cracks,shear_cracks,platen_imbalance";

/// The fields of one row of `stress_strain.csv` (the streamed file and the final one share it).
pub fn stress_strain_row(r: &Record) -> [String; 13] {
    [
        r.step.to_string(),
        format!("{:.9e}", r.time_s),
        r.stage.to_string(),
        format!("{:.6e}", r.axial_strain),
        format!("{:.6}", r.axial_stress_mpa),
        format!("{:.6}", r.deviatoric_stress_mpa),
        format!("{:.6}", r.confining_stress_mpa),
        format!("{:.6e}", r.lateral_strain),
        format!("{:.6e}", r.volumetric_strain),
        format!("{:.6e}", r.lateral_strain_envelope),
        r.tensile_cracks.to_string(),
        r.shear_cracks.to_string(),
        format!("{:.4e}", r.platen_imbalance),
    ]
}

/// The columns of `cracks.csv`.
pub const CRACKS_HEADER: &str = "id,time_s,step,axial_strain,x_mm,y_mm,z_mm,nx,ny,nz,bond_radius_mm,kind,particle_a,particle_b,event_id";

/// The fields of one row of `cracks.csv`: crack `k`, its AE event (empty when none or not known
/// yet).
pub fn crack_row(k: usize, c: &CrackRow, event: Option<u64>) -> [String; 15] {
    let cr = &c.crack;
    [
        k.to_string(),
        format!("{:.9e}", cr.time),
        cr.step.to_string(),
        format!("{:.6e}", c.axial_strain),
        format!("{:.4}", cr.position.x * 1e3),
        format!("{:.4}", cr.position.y * 1e3),
        format!("{:.4}", cr.position.z * 1e3),
        format!("{:.5}", cr.normal.x),
        format!("{:.5}", cr.normal.y),
        format!("{:.5}", cr.normal.z),
        format!("{:.4}", cr.bond_radius * 1e3),
        cr.kind.as_str().to_string(),
        cr.particles[0].to_string(),
        cr.particles[1].to_string(),
        event.map_or(String::new(), |v| v.to_string()),
    ]
}

/// The `cracks.csv` text; `event` holds the AE event id of each crack when the AE model ran.
pub fn cracks_csv(cracks: &[CrackRow], event: Option<&[Option<u64>]>) -> String {
    let mut t = CsvText::new("", CRACKS_HEADER);
    for (k, c) in cracks.iter().enumerate() {
        t.row(crack_row(
            k,
            c,
            event.and_then(|e| e.get(k).copied().flatten()),
        ));
    }
    t.finish()
}

/// Deviatoric stress and volumetric strain against axial strain (PNG).
pub fn plot_stress_strain(path: &Path, records: &[Record], title: &str) -> anyhow::Result<()> {
    crate::output::fonts();
    let root = BitMapBackend::new(path, (1000, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(500);
    let xmax = records
        .iter()
        .map(|r| r.axial_strain * 100.0)
        .fold(1e-6, f64::max);
    let qmax = records
        .iter()
        .map(|r| r.deviatoric_stress_mpa)
        .fold(1e-6, f64::max)
        * 1.1;
    let mut c = ChartBuilder::on(&left)
        .caption(format!("{title}: q vs axial strain"), ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..xmax, 0.0..qmax)?;
    c.configure_mesh()
        .x_desc("axial strain [%]")
        .y_desc("q = σ1 − σ3 [MPa]")
        .draw()?;
    c.draw_series(LineSeries::new(
        records
            .iter()
            .map(|r| (r.axial_strain * 100.0, r.deviatoric_stress_mpa)),
        &RED,
    ))?;
    let vmin = records
        .iter()
        .map(|r| r.volumetric_strain * 100.0)
        .fold(0.0, f64::min);
    let vmax = records
        .iter()
        .map(|r| r.volumetric_strain * 100.0)
        .fold(1e-6, f64::max);
    let pad = 0.1 * (vmax - vmin).max(1e-6);
    let mut c2 = ChartBuilder::on(&right)
        .caption("volumetric strain (compression +)", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..xmax, (vmin - pad)..(vmax + pad))?;
    c2.configure_mesh()
        .x_desc("axial strain [%]")
        .y_desc("volumetric strain [%]")
        .draw()?;
    c2.draw_series(LineSeries::new(
        records
            .iter()
            .map(|r| (r.axial_strain * 100.0, r.volumetric_strain * 100.0)),
        &BLUE,
    ))?;
    root.present()?;
    Ok(())
}
