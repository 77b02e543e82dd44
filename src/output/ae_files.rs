//! The AE catalogue's CSV files: `events.csv` and `crack_id,event_id`.

use super::files::{save, OutputError};
use crate::ae::AeCatalogue;
use std::fmt::Write as _;
use std::path::Path;

/// Header of `events.csv`. Positions in mm, times in s, moments in N·m.
pub const EVENTS_CSV_HEADER: &str =
    "id,start_time_s,end_time_s,peak_time_s,axial_strain_start,x_mm,y_mm,z_mm,\
n_cracks,n_tensile,n_shear,m0_nm,mw,m_xx_nm,m_yy_nm,m_zz_nm,m_xy_nm,m_xz_nm,m_yz_nm,\
eig1_nm,eig2_nm,eig3_nm,iso_pct,dc_pct,clvd_pct,truncated,mw_2d,source_diameter_mm,late_baselines";

/// The `events.csv` text (header [`EVENTS_CSV_HEADER`], one row per event).
pub fn events_csv(cat: &AeCatalogue) -> String {
    let mut s = String::with_capacity(300 * (cat.events.len() + 1));
    let _ = writeln!(s, "{EVENTS_CSV_HEADER}");
    for e in &cat.events {
        let t = &e.tensor;
        let d = &e.decomposition;
        let _ = writeln!(
            s,
            "{},{:e},{:e},{:e},{:e},{:.6},{:.6},{:.6},{},{},{},{:e},{:.4},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:.3},{:.3},{:.3},{},{:.4},{:.4},{}",
            e.id,
            e.start_time,
            e.end_time,
            e.peak_time,
            e.axial_strain_start,
            e.centre[0] * 1e3,
            e.centre[1] * 1e3,
            e.centre[2] * 1e3,
            e.n_cracks(),
            e.n_tensile,
            e.n_shear,
            e.m0,
            e.mw,
            t.m_xx,
            t.m_yy,
            t.m_zz,
            t.m_xy,
            t.m_xz,
            t.m_yz,
            e.eigenvalues[0],
            e.eigenvalues[1],
            e.eigenvalues[2],
            d.iso_pct,
            d.dc_pct,
            d.clvd_pct,
            e.truncated,
            e.mw_2d,
            e.source_diameter_m * 1e3,
            e.late_baselines
        );
    }
    s
}

/// The `crack_id,event_id` text, one row per crack.
pub fn crack_events_csv(cat: &AeCatalogue) -> String {
    let mut s = String::from("crack_id,event_id\n");
    for (c, e) in cat.crack_event.iter().enumerate() {
        let _ = writeln!(s, "{c},{e}");
    }
    s
}

/// [`events_csv`] into `path` (atomically).
pub fn save_events_csv(path: &Path, cat: &AeCatalogue) -> Result<(), OutputError> {
    save(path, events_csv(cat).as_bytes())
}
