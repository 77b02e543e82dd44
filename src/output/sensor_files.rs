//! The sensor layer's files: `hits.csv`, `located.csv`, the known-source resolution map (CSV
//! and PNG). Text builders return the file's text (written by `csv::Writer` from fields formatted
//! here: `files::CsvText`); the `save_*` functions write it atomically.
//! Reading picks files is input parsing and stays in `crate::sensors::picks`.

use super::files::{draw_atomic, save, CsvText, OutputError};
use crate::sensors::stats::quantile;
use crate::sensors::{CatalogueReport, Hit, LocatedEvent, ResolutionMap, SensorArray, Specimen};
use std::path::Path;

/// The `hits.csv` text: `event_id,sensor_id,arrival_s,amplitude_db,recorded,
/// amplitude_unclipped_db` (the last: before the digitiser's full scale; empty if not known).
pub fn hits_csv(hits: &[Hit]) -> String {
    let mut s = CsvText::new(
        "",
        "event_id,sensor_id,arrival_s,amplitude_db,recorded,amplitude_unclipped_db",
    );
    let db = |v: Option<f64>| {
        v.filter(|a| a.is_finite())
            .map(|a| format!("{a:.3}"))
            .unwrap_or_default()
    };
    for h in hits {
        s.row([
            h.event_id.to_string(),
            h.sensor_id.clone(),
            format!("{:.12e}", h.arrival_s),
            db(h.amplitude_db),
            h.recorded.to_string(),
            db(h.unclipped_db),
        ]);
    }
    s.finish()
}

/// The `located.csv` text. Columns: `event_id,status,x_mm,y_mm,z_mm,t0_s,rms_s,n_hits,
/// semi_axis1_95_mm,semi_axis2_95_mm,semi_axis3_95_mm` (semi-axes of the 95 % error ellipsoid,
/// largest first), `origin_x_mm,origin_y_mm,origin_z_mm,distance_mm` (empty when no origin is
/// known), `vp_m_s`, the velocity the locator used (the horizontal one with anisotropy), then
/// `reason` (why an event failed, is ambiguous or poorly constrained), `n_picks` (given; `n_hits`
/// is those used), `rejected_picks` (`;`-separated `sensor:residual_us:sigmas:rule`, residual
/// positive when the pick was late), `chi2` (Σr²/σ² of the picks used), `alt_x_mm,alt_y_mm,
/// alt_z_mm` (the second solution of an ambiguous event) and `vp_vertical_m_s`. Empty fields
/// where a value does not exist (e.g. too few hits).
fn located_csv(events: &[LocatedEvent]) -> String {
    let mut s = CsvText::new(
        "",
        "event_id,status,x_mm,y_mm,z_mm,t0_s,rms_s,n_hits,semi_axis1_95_mm,semi_axis2_95_mm,\
         semi_axis3_95_mm,origin_x_mm,origin_y_mm,origin_z_mm,distance_mm,vp_m_s,reason,n_picks,\
         rejected_picks,chi2,alt_x_mm,alt_y_mm,alt_z_mm,vp_vertical_m_s",
    );
    let mm = |v: Option<f64>| v.map(|v| format!("{:.4}", v * 1e3)).unwrap_or_default();
    let sci = |v: Option<f64>| v.map(|v| format!("{v:.9e}")).unwrap_or_default();
    for e in events {
        let l = &e.location;
        let p = l.position;
        let ax = l.ellipsoid.map(|el| el.semi_axes_m);
        let o = e.origin;
        let a = l.alternative;
        let rejected: Vec<String> = l
            .rejected
            .iter()
            .map(|r| {
                format!(
                    "{}:{:+.3}:{:.1}:{}",
                    r.sensor_id
                        .clone()
                        .unwrap_or_else(|| format!("#{}", r.index)),
                    r.residual_s * 1e6,
                    r.sigmas,
                    r.rule.as_str()
                )
            })
            .collect();
        s.row([
            e.event_id.to_string(),
            l.status.as_str().to_string(),
            mm(p.map(|p| p.x)),
            mm(p.map(|p| p.y)),
            mm(p.map(|p| p.z)),
            sci(l.origin_time_s),
            sci(l.rms_s),
            l.n_hits.to_string(),
            mm(ax.map(|a| a[0])),
            mm(ax.map(|a| a[1])),
            mm(ax.map(|a| a[2])),
            mm(o.map(|o| o.x)),
            mm(o.map(|o| o.y)),
            mm(o.map(|o| o.z)),
            mm(e.distance_to_origin_m),
            Some(l.vp_m_s)
                .filter(|v| v.is_finite())
                .map(|v| format!("{v:.2}"))
                .unwrap_or_default(),
            l.reason(),
            l.n_picks.to_string(),
            rejected.join(";"),
            l.chi2.map(|c| format!("{c:.3}")).unwrap_or_default(),
            mm(a.map(|p| p.x)),
            mm(a.map(|p| p.y)),
            mm(a.map(|p| p.z)),
            l.vp_vertical_m_s
                .map(|v| format!("{v:.2}"))
                .unwrap_or_default(),
        ]);
    }
    s.finish()
}

/// Write `hits.csv` ([`hits_csv`]) and `located.csv` (`located_csv`) of a report into `dir`
/// (created if missing).
pub fn save_catalogue_report(dir: &Path, report: &CatalogueReport) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(OutputError::io(dir))?;
    save(&dir.join("hits.csv"), hits_csv(&report.hits).as_bytes())?;
    save(
        &dir.join("located.csv"),
        located_csv(&report.located).as_bytes(),
    )
}

/// Write `located.csv` (`located_csv`) to `path`.
pub fn save_located_csv(path: &Path, events: &[LocatedEvent]) -> Result<(), OutputError> {
    save(path, located_csv(events).as_bytes())
}

/// Write the resolution map's CSV ([`resolution_csv`]) to `path`.
pub fn save_resolution_csv(path: &Path, map: &ResolutionMap) -> Result<(), OutputError> {
    save(path, resolution_csv(map).as_bytes())
}

/// CSV text of the map: `x_mm,y_mm,z_mm,rms_error_mm,predicted_semi_axis95_mm,n_converged,n_trials`.
pub fn resolution_csv(map: &ResolutionMap) -> String {
    let comment = format!(
        "# known-source resolution map: vp = {:.1} m/s, pick sigma = {:.3} us; \
         median error = {:.6} mm, p90 = {:.6} mm\n",
        map.vp_m_s,
        map.pick_sigma_s * 1e6,
        map.median_error_m * 1e3,
        map.p90_error_m * 1e3
    );
    let mut s = CsvText::new(
        &comment,
        "x_mm,y_mm,z_mm,rms_error_mm,predicted_semi_axis95_mm,n_converged,n_trials",
    );
    for p in &map.points {
        s.row([
            format!("{:.3}", p.position.x * 1e3),
            format!("{:.3}", p.position.y * 1e3),
            format!("{:.3}", p.position.z * 1e3),
            format!("{:.6e}", p.rms_error_m * 1e3),
            p.predicted_semi_axis_m
                .map(|a| format!("{:.6e}", a * 1e3))
                .unwrap_or_default(),
            p.n_converged.to_string(),
            p.n_trials.to_string(),
        ]);
    }
    s.finish()
}

/// Colour for t in \[0, 1\]: dark blue → green → yellow → red.
fn ramp(t: f64) -> plotters::style::RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        1.0
    };
    let stops = [
        (0.0, (40.0, 30.0, 120.0)),
        (0.35, (30.0, 150.0, 140.0)),
        (0.7, (240.0, 220.0, 40.0)),
        (1.0, (210.0, 30.0, 30.0)),
    ];
    for w in stops.windows(2) {
        let (t0, c0) = w[0];
        let (t1, c1) = w[1];
        if t <= t1 {
            let u = (t - t0) / (t1 - t0);
            let f = |a: f64, b: f64| (a + u * (b - a)).round() as u8;
            return plotters::style::RGBColor(f(c0.0, c1.0), f(c0.1, c1.1), f(c0.2, c1.2));
        }
    }
    plotters::style::RGBColor(210, 30, 30)
}

/// PNG with two panels: error vs z (all positions, sensor levels marked), and the x–z map of the
/// positions in the plane y ≈ 0 (|y| < half the smallest lattice spacing), coloured by error
/// (scale 0 → the 95th percentile of the errors, above it red).
pub fn plot_resolution_png(
    path: &Path,
    map: &ResolutionMap,
    array: &SensorArray,
    specimen: &Specimen,
) -> Result<(), OutputError> {
    crate::output::fonts();
    draw_atomic(path, |tmp| {
        draw_resolution(tmp, map, array, specimen).map_err(|e| e.to_string())
    })
}

fn draw_resolution(
    path: &Path,
    map: &ResolutionMap,
    array: &SensorArray,
    specimen: &Specimen,
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (1200, 620)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(640);
    let errs_mm: Vec<f64> = map
        .points
        .iter()
        .map(|p| p.rms_error_m * 1e3)
        .filter(|e| e.is_finite())
        .collect();
    let top = quantile(&errs_mm, 0.95).unwrap_or(1.0).max(1e-12);
    let ymax = errs_mm.iter().cloned().fold(0.0, f64::max).max(1e-12) * 1.05;
    let h_mm = specimen.height_m * 1e3;
    let r_mm = specimen.radius_m * 1e3;
    let title = format!(
        "Location error vs z (sigma = {:.2} us, vp = {:.0} m/s)",
        map.pick_sigma_s * 1e6,
        map.vp_m_s
    );
    let mut c = ChartBuilder::on(&left)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..h_mm, 0.0..ymax)?;
    c.configure_mesh()
        .disable_mesh()
        .x_desc("z (mm)")
        .y_desc("RMS error (mm)")
        .draw()?;
    for s in &array.sensors {
        let z = s.position.z * 1e3;
        c.draw_series(LineSeries::new(
            vec![(z, 0.0), (z, ymax)],
            RGBColor(150, 150, 150).stroke_width(2),
        ))?;
    }
    c.draw_series(
        map.points
            .iter()
            .filter(|p| p.rms_error_m.is_finite())
            .map(|p| Circle::new((p.position.z * 1e3, p.rms_error_m * 1e3), 2, BLUE.filled())),
    )?;
    let summary = format!(
        "median {:.4} mm, p90 {:.4} mm (grey: sensor levels)",
        map.median_error_m * 1e3,
        map.p90_error_m * 1e3
    );
    left.draw(&Text::new(summary, (80, 45), ("sans-serif", 15)))?;

    // x–z map at y ≈ 0.
    let mut ys: Vec<f64> = map.points.iter().map(|p| p.position.y.abs()).collect();
    ys.sort_by(|a, b| a.total_cmp(b));
    let dy = ys
        .iter()
        .find(|&&y| y > 1e-9)
        .copied()
        .unwrap_or(specimen.radius_m);
    let mut c2 = ChartBuilder::on(&right)
        .caption(
            format!("x-z map at y = 0 (colour 0 to {top:.2} mm; sensors projected)"),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-r_mm * 1.3..r_mm * 1.3, 0.0..h_mm)?;
    c2.configure_mesh()
        .disable_mesh()
        .x_desc("x (mm)")
        .y_desc("z (mm)")
        .draw()?;
    let half = dy * 1e3 / 2.0;
    c2.draw_series(
        map.points
            .iter()
            .filter(|p| p.position.y.abs() < dy / 2.0 && p.rms_error_m.is_finite())
            .map(|p| {
                let (x, z) = (p.position.x * 1e3, p.position.z * 1e3);
                Rectangle::new(
                    [(x - half, z - half), (x + half, z + half)],
                    ramp(p.rms_error_m * 1e3 / top).filled(),
                )
            }),
    )?;
    c2.draw_series(LineSeries::new(
        vec![
            (-r_mm, 0.0),
            (r_mm, 0.0),
            (r_mm, h_mm),
            (-r_mm, h_mm),
            (-r_mm, 0.0),
        ],
        BLACK,
    ))?;
    c2.draw_series(array.sensors.iter().map(|s| {
        TriangleMarker::new((s.position.x * 1e3, s.position.z * 1e3), 6, BLACK.filled())
    }))?;
    root.present()?;
    Ok(())
}
