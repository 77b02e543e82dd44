//! The files of a run folder, from the run layer's results: `stress_strain.csv`, `cracks.csv`,
//! `events.csv`, `hits.csv`, `located.csv`, `summary.json`, the plots, and for a multi-pressure
//! run `table.md`/`table.csv`. Every file is written atomically (temporary name, then rename).

use super::files::{draw_atomic, save, CsvText};
use super::results::{cracks_csv, plot_stress_strain, stress_strain_csv};
use super::OutputError;
use crate::run::TestResults;
use crate::scene::{LabResults, Scene};
use crate::specimen::pack::PackReport;
use serde_json::json;
use std::path::{Path, PathBuf};

/// Write `bytes` to `dir/name` atomically.
fn put(dir: &Path, name: &str, bytes: &[u8]) -> Result<PathBuf, OutputError> {
    let path = dir.join(name);
    save(&path, bytes)?;
    Ok(path)
}

/// Draw a plot into `path` atomically with `f(tmp_path)`.
fn plot(path: &Path, f: impl FnOnce(&Path) -> anyhow::Result<()>) -> Result<(), OutputError> {
    draw_atomic(path, |tmp| f(tmp).map_err(|e| format!("{e:#}")))
}

/// Every file of one finished test, into `dir`.
pub fn write_test(
    dir: &Path,
    scene: &Scene,
    pack: &PackReport,
    t: &TestResults,
) -> Result<(), OutputError> {
    let out = &t.output;
    let title = format!("σ3 = {} MPa", t.confining.mpa());
    let mut crack_event: Option<Vec<Option<u64>>> = None;
    if let Some(ae) = &t.ae {
        let cat = &ae.catalogue;
        super::ae_files::save_events_csv(&dir.join("events.csv"), cat)?;
        crack_event = Some(cat.crack_event.iter().map(|&e| Some(e)).collect());
        if scene.output.plots && !cat.events.is_empty() {
            write_ae_plots(dir, t, &title)?;
        }
    }
    if let Some(sr) = &t.sensors {
        let ae =
            t.ae.as_ref()
                .expect("the sensor layer runs on the AE catalogue");
        super::sensor_files::save_catalogue_report(dir, &sr.report)?;
        if scene.output.plots {
            plot_located(dir, &ae.catalogue, &sr.report, &stage_times(t))?;
        }
    }
    put(
        dir,
        "stress_strain.csv",
        stress_strain_csv(&out.records).as_bytes(),
    )?;
    put(
        dir,
        "cracks.csv",
        cracks_csv(&out.cracks, crack_event.as_deref()).as_bytes(),
    )?;
    if scene.output.plots {
        plot(&dir.join("stress_strain.png"), |p| {
            plot_stress_strain(p, &out.records, &title)
        })?;
    }
    let summary = summary_json(scene, pack, t)?;
    let text = serde_json::to_string_pretty(&summary).map_err(|e| OutputError::Encode {
        what: "summary.json",
        message: e.to_string(),
    })?;
    put(dir, "summary.json", text.as_bytes())?;
    Ok(())
}

/// What a test that went wrong leaves: its records and cracks (for diagnosis) and `failed.json`
/// (the reason and the figures as they came out), and no `summary.json`, so that nothing
/// reading the folder takes it for a result.
pub fn write_failed_test(
    dir: &Path,
    scene: &Scene,
    pack: &PackReport,
    t: &TestResults,
    reason: &str,
) -> Result<(), OutputError> {
    let out = &t.output;
    put(
        dir,
        "stress_strain.csv",
        stress_strain_csv(&out.records).as_bytes(),
    )?;
    put(dir, "cracks.csv", cracks_csv(&out.cracks, None).as_bytes())?;
    let mut v = summary_json(scene, pack, t)?;
    v["failed"] = json!(reason);
    let text = serde_json::to_string_pretty(&v).map_err(|e| OutputError::Encode {
        what: "failed.json",
        message: e.to_string(),
    })?;
    put(dir, "failed.json", text.as_bytes())?;
    let _ = std::fs::remove_file(dir.join("summary.json"));
    Ok(())
}

/// One row of the four-pressure table: a test's figures and its AE summary, from a test just run
/// or read back from the `summary.json` of one finished before (a resumed run).
#[derive(Debug, Clone)]
pub struct TableRow {
    pub summary: crate::procedure::triaxial::TestSummary,
    pub ae: Option<crate::ae::stats::AeSummary>,
}

impl TableRow {
    pub fn of(t: &TestResults) -> TableRow {
        TableRow {
            summary: t.output.summary.clone(),
            ae: t.ae.as_ref().map(|a| a.summary.clone()),
        }
    }

    /// The row of the finished test whose `summary.json` is in `dir`; `None` when there is none,
    /// it does not read, or the test was interrupted (a resumed run runs it again).
    pub fn finished_in(dir: &Path) -> Option<TableRow> {
        let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        if v.get("interrupted").is_some_and(|i| i == true) {
            return None;
        }
        let summary = serde_json::from_value(v.get("test")?.clone()).ok()?;
        let ae = match v.get("ae") {
            Some(a) => Some(serde_json::from_value(a.clone()).ok()?),
            None => None,
        };
        Some(TableRow { summary, ae })
    }
}

/// `summary.json`: the scene, the seed, the pack, the test's figures, and one object per
/// observer that ran (`ae`, `sensors`, `mcap`).
pub fn summary_json(
    scene: &Scene,
    pack: &PackReport,
    t: &TestResults,
) -> Result<serde_json::Value, OutputError> {
    let enc = |e: serde_json::Error| OutputError::Encode {
        what: "summary.json",
        message: e.to_string(),
    };
    let s = &t.output.summary;
    let mut summary = json!({
        "scene": scene,
        "seed": scene.seed,
        "pack": pack,
        "test": s,
    });
    if s.interrupted {
        // at the top, where a reader looks first: this is not a finished test
        summary["interrupted"] = json!(true);
        summary["interrupted_stage"] = json!(s.interrupted_stage);
        summary["interrupted_at_step"] = json!(s.steps);
    }
    if let Some(ae) = &t.ae {
        summary["ae"] = serde_json::to_value(&ae.summary).map_err(enc)?;
        summary["ae"]["wall_time_fraction"] = json!(ae.wall_time_fraction);
        // the shear-wave speed this run's own E, ν and bulk density give, beside the one the
        // event durations used (the scene's [ae] constants): a large difference means the scene's
        // constants are not this specimen's
        let (e, nu, rho) = (
            s.young_modulus_gpa * 1e9,
            s.poisson_ratio,
            pack.bulk_density_kg_m3,
        );
        if e > 0.0 && nu > -1.0 && nu < 0.5 && rho > 0.0 {
            let vs = (e / (2.0 * (1.0 + nu)) / rho).sqrt();
            summary["ae"]["shear_wave_speed_from_this_run"] = json!(vs);
            summary["ae"]["shear_wave_speed_used_over_this_run"] =
                json!(ae.summary.shear_wave_speed / vs);
        }
    }
    if let Some(sr) = &t.sensors {
        let r = &sr.report;
        summary["sensors"] = json!({
            "array": sr.array.display().to_string(),
            "vp_m_s": sr.vp_m_s,
            "vp_source": sr.vp_source,
            "pick_sigma_s": sr.pick_sigma_s,
            "events": r.n_events,
            "located": r.n_located,
            "share_located": r.share_located,
            "by_status": crate::sensors::LocateStatus::ALL
                .iter()
                .map(|st| {
                    let n = r.located.iter().filter(|l| l.status() == *st).count();
                    (st.as_str().to_string(), json!({
                        "events": n,
                        "share": if r.n_events > 0 { n as f64 / r.n_events as f64 } else { 0.0 },
                    }))
                })
                .collect::<serde_json::Map<String, serde_json::Value>>(),
            "picks_rejected": r.located.iter().map(|l| l.location.rejected.len()).sum::<usize>(),
            "max_semi_axis_mm": sr.max_semi_axis_m * 1e3,
            "blunder_guard_us": sr.blunder_guard_s * 1e6,
            "error_median_mm": r.error_median_m.map(|v| v * 1e3),
            "error_p90_mm": r.error_p90_m.map(|v| v * 1e3),
            "velocity": if sr.damage_velocity { "crack_density" } else { "constant" },
            "located_by_magnitude": sr.by_magnitude,
            "detection_magnitude": sr.detection_mw,
            "detection_share": crate::run::sensors::DETECTION_SHARE,
            "detection_min_events": crate::run::sensors::DETECTION_MIN_EVENTS,
            "error_above_detection_median_mm": sr.error_above_detection_m.map(|v| v.0 * 1e3),
            "error_above_detection_p90_mm": sr.error_above_detection_m.map(|v| v.1 * 1e3),
            "full_scale_db": sr.full_scale_db,
            "clipped_hits": sr.clipped_hits,
        });
    }
    if let Some(m) = &t.mcap {
        summary["mcap"] = json!({
            "file": m.path.display().to_string(),
            "bytes": m.bytes,
            "write_time_fraction": m.wall_time_s / s.wall_time_s.max(1e-9),
            "messages": m.summary.message_count,
            "messages_per_topic": m.summary.messages,
            "time_mapping": "log time = simulated time × 1000 (1 ms simulated = 1 s on the timeline)",
        });
    }
    if let Some(v) = &t.vtk {
        summary["vtk"] = json!({
            "folder": v.dir.display().to_string(),
            "collection": super::vtk::COLLECTION,
            "frames": v.frames,
            "bytes": v.bytes,
            "write_time_fraction": v.wall_time_s / s.wall_time_s.max(1e-9),
        });
    }
    Ok(summary)
}

fn write_ae_plots(dir: &Path, t: &TestResults, title: &str) -> Result<(), OutputError> {
    use super::ae_plots::{plot_cracks_per_event, plot_cumulative_ae, plot_magnitude_histogram};
    let ae = t.ae.as_ref().expect("called with AE results");
    let ev = &ae.catalogue.events;
    let width = crate::ae::stats::FIG16_BIN_WIDTH;
    plot_magnitude_histogram(&dir.join("ae_magnitudes.png"), ev, width, title)?;
    plot_cracks_per_event(&dir.join("ae_cracks_per_event.png"), ev, title)?;
    let ss: Vec<(f64, f64)> = t
        .output
        .records
        .iter()
        .map(|r| (r.axial_strain, r.deviatoric_stress_mpa * 1e6))
        .collect();
    plot_cumulative_ae(&dir.join("ae_cumulative.png"), ev, &ss, title)?;
    Ok(())
}

/// Simulated times of the three located-event views: the first record at which q reaches 50 %
/// and 100 % of the peak (before the peak), and the end of the test.
fn stage_times(t: &TestResults) -> [f64; 3] {
    let out = &t.output;
    let peak_idx = out.peak_record();
    let peak_time = out.records.get(peak_idx).map_or(0.0, |r| r.time_s);
    let q_peak = out.summary.peak_deviatoric_mpa;
    let at = |f: f64| {
        crate::procedure::triaxial::up_to(&out.records, peak_idx)
            .iter()
            .find(|r| r.deviatoric_stress_mpa >= f * q_peak)
            .map_or(peak_time, |r| r.time_s)
    };
    [
        at(0.5),
        at(1.0),
        out.records.last().map_or(peak_time, |r| r.time_s),
    ]
}

/// Located (blue) and DEM-origin (red) events in three views, for the events up to 50 % of the
/// peak, up to the peak and up to the end (the paper's Figs. 12–15 show the lab's in this form).
fn plot_located(
    dir: &Path,
    cat: &crate::ae::AeCatalogue,
    report: &crate::sensors::CatalogueReport,
    stage_times: &[f64; 3],
) -> Result<(), OutputError> {
    for (name, &t) in ["half_peak", "peak", "post_peak"].iter().zip(stage_times) {
        plot(&dir.join(format!("located_{name}.png")), |p| {
            plot_located_one(p, name, t, cat, report)
        })?;
    }
    Ok(())
}

fn plot_located_one(
    path: &Path,
    name: &str,
    t: f64,
    cat: &crate::ae::AeCatalogue,
    report: &crate::sensors::CatalogueReport,
) -> anyhow::Result<()> {
    use plotters::prelude::*;
    super::fonts();
    let start: std::collections::HashMap<u64, f64> =
        cat.events.iter().map(|e| (e.id, e.start_time)).collect();
    let root = BitMapBackend::new(path, (1200, 480)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 3));
    let views: [(&str, usize, usize, (f64, f64)); 3] = [
        ("x–z", 0, 2, (0.0, 100.0)),
        ("y–z", 1, 2, (0.0, 100.0)),
        ("x–y", 0, 1, (-25.0, 25.0)),
    ];
    for (panel, (label, a, b, yr)) in panels.iter().zip(views) {
        let mut c = ChartBuilder::on(panel)
            .caption(
                format!("{label}, t ≤ {:.2} ms ({name})", t * 1e3),
                ("sans-serif", 15),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(35)
            .build_cartesian_2d(-25.0..25.0, yr.0..yr.1)?;
        c.configure_mesh().x_desc("mm").y_desc("mm").draw()?;
        let shown = report
            .located
            .iter()
            .filter(|l| start.get(&l.event_id).is_some_and(|&s| s <= t));
        c.draw_series(
            shown
                .clone()
                .filter_map(|l| l.origin)
                .map(|o| Circle::new((o[a] * 1e3, o[b] * 1e3), 2, RED.filled())),
        )?;
        // Only events with status "located" are drawn as located (blue); the DEM origins of
        // all events are drawn (red).
        c.draw_series(
            shown
                .filter(|l| l.status() == crate::sensors::LocateStatus::Located)
                .filter_map(|l| l.location.position)
                .map(|p| Circle::new((p[a] * 1e3, p[b] * 1e3), 2, BLUE.filled())),
        )?;
    }
    root.present()?;
    Ok(())
}

/// `table.md` and `table.csv`: one row per pressure, beside the lab's means (if the scene names
/// its lab results) and the paper's DEM-AE findings.
pub fn write_table(
    out: &Path,
    tests: &[TableRow],
    lab: Option<&LabResults>,
) -> Result<String, OutputError> {
    let mut csv = CsvText::new("", "sigma3_mpa,q_peak_mpa,e_gpa,nu,tensile_cracks,shear_cracks,paper_q_peak_mpa,paper_e_gpa,paper_nu,ae_events,single_crack_pct,largest_event_cracks,mw_min,mw_max,mw_mode_bin,mw_2d_min,mw_2d_max,mw_2d_mode_bin,events_before_half_peak_pct,events_by_peak_pct,events_after_peak_pct");
    let mut md = String::from("| σ3 (MPa) | q_peak (MPa) | E (GPa) | ν | cracks T/S | paper q_peak | paper E | paper ν | AE events | single-crack % | largest | Mw range | Mw mode | 2D-equiv. Mw range | 2D-equiv. mode | before ½ peak % | by peak % | after peak % |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for t in tests {
        let r = &t.summary;
        let paper = lab.and_then(|l| l.means_at(crate::units::Stress::from_mpa(r.confining_mpa)));
        let (pq, pe, pn) = paper.map_or((String::new(), String::new(), String::new()), |p| {
            (
                format!("{:.2}", p.q_peak_mpa),
                format!("{:.2}", p.e_gpa),
                format!("{:.3}", p.nu),
            )
        });
        let f = |v: Option<f64>, d: usize| v.map_or(String::new(), |x| format!("{x:.d$}"));
        let mode_of = |h: &[crate::ae::stats::HistogramBin]| {
            h.iter()
                .max_by_key(|b| b.count)
                .map(|b| format!("{:.2}..{:.2}", b.lower, b.upper))
                .unwrap_or_default()
        };
        let (n, single, largest, mwmin, mwmax, mode, m2, before, by, after) = match &t.ae {
            Some(a) => {
                let mode = mode_of(&a.magnitude_histogram);
                let m2 = [
                    f(a.mw_2d_min, 2),
                    f(a.mw_2d_max, 2),
                    mode_of(&a.magnitude_histogram_2d),
                ];
                let tm = a.timing.as_ref();
                (
                    a.n_events.to_string(),
                    f(Some(a.single_crack_fraction * 100.0), 1),
                    a.max_cracks_per_event.to_string(),
                    f(a.mw_min, 2),
                    f(a.mw_max, 2),
                    mode,
                    m2,
                    f(tm.map(|t| t.before_half_peak * 100.0), 1),
                    f(tm.map(|t| t.by_peak * 100.0), 1),
                    f(tm.map(|t| t.after_peak * 100.0), 1),
                )
            }
            None => Default::default(),
        };
        md.push_str(&format!(
            "| {} | {:.2} | {:.2} | {:.3} | {}/{} | {pq} | {pe} | {pn} | {n} | {single} | {largest} | {mwmin}..{mwmax} | {mode} | {}..{} | {} | {before} | {by} | {after} |\n",
            r.confining_mpa, r.peak_deviatoric_mpa, r.young_modulus_gpa, r.poisson_ratio, r.tensile_cracks, r.shear_cracks, m2[0], m2[1], m2[2]
        ));
        let [m2a, m2b, m2c] = m2;
        csv.row([
            r.confining_mpa.to_string(),
            format!("{:.3}", r.peak_deviatoric_mpa),
            format!("{:.3}", r.young_modulus_gpa),
            format!("{:.4}", r.poisson_ratio),
            r.tensile_cracks.to_string(),
            r.shear_cracks.to_string(),
            pq,
            pe,
            pn,
            n,
            single,
            largest,
            mwmin,
            mwmax,
            mode,
            m2a,
            m2b,
            m2c,
            before,
            by,
            after,
        ]);
    }
    md.push_str("\nPaper (2D PFC DEM-AE): tensile cracks 2–2.5× shear; >85–90 % single-crack events; largest event 8 (0.5 MPa) to 15 (6 MPa) cracks; Mw mostly −6.0..−4.5, mode −5.25..−5.0 (2D magnitudes: compare the 2D-equivalent columns); ~0 % before ½ peak, 20–35 % by the peak, 70–80 % after.\n");
    put(out, "table.csv", csv.finish().as_bytes())?;
    put(out, "table.md", md.as_bytes())?;
    Ok(md)
}
