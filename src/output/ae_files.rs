//! The AE catalogue's CSV files: `events.csv` and `crack_id,event_id` (written by `csv::Writer`
//! from fields formatted here: `files::CsvText`).

use super::files::{save, CsvText, OutputError};
use crate::ae::AeCatalogue;
use std::path::Path;

/// Header of `events.csv`. Positions in mm, times in s, moments in N·m.
pub const EVENTS_CSV_HEADER: &str =
    "id,start_time_s,end_time_s,peak_time_s,axial_strain_start,x_mm,y_mm,z_mm,\
n_cracks,n_tensile,n_shear,m0_nm,mw,m_xx_nm,m_yy_nm,m_zz_nm,m_xy_nm,m_xz_nm,m_yz_nm,\
eig1_nm,eig2_nm,eig3_nm,iso_pct,dc_pct,clvd_pct,truncated,mw_2d,source_diameter_mm,late_baselines";

/// The `events.csv` text (header [`EVENTS_CSV_HEADER`], one row per event).
pub fn events_csv(cat: &AeCatalogue) -> String {
    let mut s = CsvText::new("", EVENTS_CSV_HEADER);
    for e in &cat.events {
        let t = &e.tensor;
        let d = &e.decomposition;
        s.row([
            e.id.to_string(),
            format!("{:e}", e.start_time),
            format!("{:e}", e.end_time),
            format!("{:e}", e.peak_time),
            format!("{:e}", e.axial_strain_start),
            format!("{:.6}", e.centre[0] * 1e3),
            format!("{:.6}", e.centre[1] * 1e3),
            format!("{:.6}", e.centre[2] * 1e3),
            e.n_cracks().to_string(),
            e.n_tensile.to_string(),
            e.n_shear.to_string(),
            format!("{:e}", e.m0),
            format!("{:.4}", e.mw),
            format!("{:e}", t.m_xx),
            format!("{:e}", t.m_yy),
            format!("{:e}", t.m_zz),
            format!("{:e}", t.m_xy),
            format!("{:e}", t.m_xz),
            format!("{:e}", t.m_yz),
            format!("{:e}", e.eigenvalues[0]),
            format!("{:e}", e.eigenvalues[1]),
            format!("{:e}", e.eigenvalues[2]),
            format!("{:.3}", d.iso_pct),
            format!("{:.3}", d.dc_pct),
            format!("{:.3}", d.clvd_pct),
            e.truncated.to_string(),
            format!("{:.4}", e.mw_2d),
            format!("{:.4}", e.source_diameter_m * 1e3),
            e.late_baselines.to_string(),
        ]);
    }
    s.finish()
}

/// The `crack_id,event_id` text, one row per crack.
pub fn crack_events_csv(cat: &AeCatalogue) -> String {
    let mut s = CsvText::new("", "crack_id,event_id");
    for (c, e) in cat.crack_event.iter().enumerate() {
        s.row([c.to_string(), e.to_string()]);
    }
    s.finish()
}

/// [`events_csv`] into `path` (atomically).
pub fn save_events_csv(path: &Path, cat: &AeCatalogue) -> Result<(), OutputError> {
    save(path, events_csv(cat).as_bytes())
}
