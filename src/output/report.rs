//! `report.md` and `report.html` of a run folder: the tests against the lab's Table 1, the
//! strength envelope fitted both ways ([`crate::analysis::envelope`]), and the plots of all
//! pressures together (the analogs of the paper's Figs. 8, 9, 11, 16 and 17) beside the values
//! the paper reports.
//!
//! It reads only the files of the folder (`summary.json` and `stress_strain.csv` of each test,
//! in the folder itself or in its `cp*` sub-folders) and the lab file, so it runs on any finished
//! run, at the end of a multi-pressure run or later (`demae report RUN_DIR`). The HTML is one
//! self-contained file: the PNGs (also written beside it as `report_*.png`, which `report.md`
//! links) are inlined as base64 data URIs. Every file is written atomically.

use super::files::{draw_atomic, save};
use super::OutputError;
use crate::analysis::envelope::{envelopes, Envelope, EnvelopeError, Envelopes, LineFit};
use crate::scene::{LabCore, LabResults};
use crate::units::Stress;
use plotters::prelude::*;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The figures of one test that the report reads from its `summary.json`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct TestFigures {
    pub confining_mpa: f64,
    pub peak_deviatoric_mpa: f64,
    /// None when the fit failed (written as `null`).
    pub young_modulus_gpa: Option<f64>,
    pub poisson_ratio: Option<f64>,
    pub tensile_cracks: usize,
    pub shear_cracks: usize,
    pub axial_strain_at_peak: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct MagnitudeBin {
    pub lower: f64,
    pub upper: f64,
    pub count: usize,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EventSize {
    pub n_cracks: usize,
    pub n_events: usize,
}

/// Fractions of the events (0–1) before half the peak stress, by the peak and after it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct Timing {
    pub before_half_peak: f64,
    pub by_peak: f64,
    pub after_peak: f64,
}

/// The AE statistics of one test (`summary.json` `ae`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct AeFigures {
    pub n_events: usize,
    pub single_crack_fraction: f64,
    pub max_cracks_per_event: usize,
    pub mw_min: Option<f64>,
    pub mw_max: Option<f64>,
    #[serde(default)]
    pub magnitude_histogram: Vec<MagnitudeBin>,
    /// The 2D-equivalent magnitudes (absent in runs of earlier versions).
    #[serde(default)]
    pub mw_2d_min: Option<f64>,
    #[serde(default)]
    pub mw_2d_max: Option<f64>,
    #[serde(default)]
    pub magnitude_histogram_2d: Vec<MagnitudeBin>,
    #[serde(default)]
    pub cracks_per_event: Vec<EventSize>,
    pub timing: Option<Timing>,
}

impl AeFigures {
    /// The most populated magnitude bin.
    pub fn mode_bin(&self) -> Option<&MagnitudeBin> {
        self.magnitude_histogram.iter().max_by_key(|b| b.count)
    }

    /// The histogram set beside the paper's (2D) magnitudes: the 2D-equivalent one if the run
    /// has it, else the 3D one.
    pub fn paper_comparable_histogram(&self) -> &[MagnitudeBin] {
        if self.magnitude_histogram_2d.is_empty() {
            &self.magnitude_histogram
        } else {
            &self.magnitude_histogram_2d
        }
    }
}

#[derive(Debug, Deserialize)]
struct LabEcho {
    file: PathBuf,
    #[serde(default)]
    cores: Vec<LabCore>,
}

#[derive(Debug, Deserialize)]
struct SceneEcho {
    lab: Option<LabEcho>,
}

#[derive(Debug, Deserialize)]
struct SummaryFile {
    /// A test stopped by a signal: not a result, left out of the report.
    #[serde(default)]
    interrupted: bool,
    test: TestFigures,
    ae: Option<AeFigures>,
    scene: Option<SceneEcho>,
}

/// One test of the run folder.
#[derive(Debug, Clone)]
pub struct ReportTest {
    /// Its folder.
    pub dir: PathBuf,
    pub test: TestFigures,
    pub ae: Option<AeFigures>,
    /// (axial strain, q [MPa]) of every record of `stress_strain.csv`.
    pub curve: Vec<(f64, f64)>,
}

/// Everything the report shows, read from a run folder.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub dir: PathBuf,
    /// The tests, by confining pressure.
    pub tests: Vec<ReportTest>,
    pub lab: Option<LabResults>,
    /// Where the lab results came from (or why there are none).
    pub lab_source: String,
    /// demae's envelopes (an error with fewer than two pressures).
    pub envelopes: Result<Envelopes, EnvelopeError>,
    /// The lab cores' envelopes.
    pub lab_envelopes: Option<Result<Envelopes, EnvelopeError>>,
}

/// The files [`write_report`] wrote.
#[derive(Debug, Clone)]
pub struct ReportFiles {
    pub markdown: PathBuf,
    pub html: PathBuf,
    pub plots: Vec<PathBuf>,
}

fn read_err(path: &Path, message: impl std::fmt::Display) -> OutputError {
    OutputError::Read {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

fn read_summary(path: &Path) -> Result<SummaryFile, OutputError> {
    let text = std::fs::read_to_string(path).map_err(|e| read_err(path, e))?;
    serde_json::from_str(&text).map_err(|e| read_err(path, e))
}

#[derive(Deserialize)]
struct CurveRow {
    axial_strain: f64,
    deviatoric_stress_mpa: f64,
}

fn read_curve(path: &Path) -> Result<Vec<(f64, f64)>, OutputError> {
    let mut rd = csv::Reader::from_path(path).map_err(|e| read_err(path, e))?;
    rd.deserialize::<CurveRow>()
        .enumerate()
        .map(|(k, r)| {
            r.map(|r| (r.axial_strain, r.deviatoric_stress_mpa))
                .map_err(|e| read_err(path, format!("row {}: {e}", k + 1)))
        })
        .collect()
}

/// The test folders of a run: the folder itself if it holds `summary.json`, else its
/// sub-folders that do (`cp0.5`, `cp2`, ...).
fn test_dirs(dir: &Path) -> Result<Vec<PathBuf>, OutputError> {
    if dir.join("summary.json").is_file() {
        return Ok(vec![dir.to_path_buf()]);
    }
    let entries = std::fs::read_dir(dir).map_err(|e| read_err(dir, e))?;
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("summary.json").is_file())
        .collect();
    if dirs.is_empty() {
        return Err(read_err(
            dir,
            "no summary.json in the folder nor in any sub-folder (cp0.5, cp2, ...): not a run folder",
        ));
    }
    dirs.sort();
    Ok(dirs)
}

/// Read a run folder and the lab results: `lab` if given, else the file the run's scene named
/// (its `summary.json` echo; the echoed cores if that file is gone).
pub fn read_run(dir: &Path, lab: Option<&Path>) -> Result<RunReport, OutputError> {
    let mut tests = Vec::new();
    let mut echo: Option<LabEcho> = None;
    for d in test_dirs(dir)? {
        let s = read_summary(&d.join("summary.json"))?;
        if s.interrupted {
            continue;
        }
        if echo.is_none() {
            echo = s.scene.and_then(|s| s.lab);
        }
        let curve = read_curve(&d.join("stress_strain.csv"))?;
        tests.push(ReportTest {
            dir: d,
            test: s.test,
            ae: s.ae,
            curve,
        });
    }
    if tests.is_empty() {
        return Err(read_err(
            dir,
            "every test in the folder was interrupted (summary.json: \"interrupted\": true): no result to report",
        ));
    }
    tests.sort_by(|a, b| a.test.confining_mpa.total_cmp(&b.test.confining_mpa));
    let (lab, lab_source) = match (lab, echo) {
        (Some(f), _) => {
            let l = LabResults::from_file(f).map_err(|e| read_err(f, e))?;
            (Some(l), format!("`{}` (--lab)", f.display()))
        }
        (None, Some(e)) => match LabResults::from_file(&e.file) {
            Ok(l) => (
                Some(l),
                format!("`{}` (named by the run's scene)", e.file.display()),
            ),
            Err(err) if !e.cores.is_empty() => (
                Some(LabResults {
                    file: e.file.clone(),
                    cores: e.cores,
                }),
                format!(
                    "the cores echoed in summary.json (the scene's `{}` cannot be read now: {err})",
                    e.file.display()
                ),
            ),
            Err(err) => return Err(read_err(&e.file, err)),
        },
        (None, None) => (
            None,
            "none (the scene names no [lab] file; use --lab FILE)".into(),
        ),
    };
    let peaks: Vec<(f64, f64)> = tests
        .iter()
        .map(|t| (t.test.confining_mpa, t.test.peak_deviatoric_mpa))
        .collect();
    let lab_envelopes = lab.as_ref().map(|l| {
        let p: Vec<(f64, f64)> = l
            .cores
            .iter()
            .map(|c| (c.sigma3_mpa, c.q_peak_mpa))
            .collect();
        envelopes(&p)
    });
    Ok(RunReport {
        dir: dir.to_path_buf(),
        envelopes: envelopes(&peaks),
        tests,
        lab,
        lab_source,
        lab_envelopes,
    })
}

/// Read the run folder `dir` and write `report.md`, `report.html` and the `report_*.png` plots
/// into it. `lab`: the lab results file (None: the one the run's scene named, if any).
pub fn write_report(dir: &Path, lab: Option<&Path>) -> Result<ReportFiles, OutputError> {
    let run = read_run(dir, lab)?;
    let plots = draw_plots(&run)?;
    let doc = document(&run, &plots);
    let markdown = dir.join("report.md");
    save(&markdown, render_markdown(&doc).as_bytes())?;
    let html = dir.join("report.html");
    save(&html, render_html(&doc)?.as_bytes())?;
    Ok(ReportFiles {
        markdown,
        html,
        plots: plots.into_iter().map(|p| p.path).collect(),
    })
}

// ---------------------------------------------------------------------------------------------
// Numbers as text

/// The envelope numbers as the report prints them (the tests compare these strings).
pub fn envelope_cells(e: &Envelope) -> [String; 7] {
    let f = &e.fit;
    let se = |v: Option<f64>, d: usize| v.map_or("—".into(), |x| format!("{x:.d$}"));
    let (phi, c) = match &e.strength {
        Ok(mc) => (
            format!("{:.2}", mc.phi_deg),
            format!("{:.3}", mc.cohesion_mpa),
        ),
        Err(err) => (format!("— ({err})"), "—".into()),
    };
    [
        format!("{:.4}", f.slope),
        se(f.slope_se, 4),
        format!("{:.3}", f.intercept),
        se(f.intercept_se, 3),
        format!("{:.4}", f.r_squared),
        phi,
        c,
    ]
}

fn opt(v: Option<f64>, d: usize) -> String {
    v.map_or("—".into(), |x| format!("{x:.d$}"))
}

fn ratio(t: usize, s: usize) -> String {
    if s == 0 {
        "—".into()
    } else {
        format!("{:.2}", t as f64 / s as f64)
    }
}

fn pct_err(v: Option<f64>, lab: f64) -> String {
    v.map_or("—".into(), |x| {
        format!("{:+.1} %", (x - lab) / lab * 100.0)
    })
}

// ---------------------------------------------------------------------------------------------
// The document, rendered to Markdown and to HTML

enum Block {
    Heading(u8, String),
    Para(String),
    List(Vec<String>),
    Table(Vec<String>, Vec<Vec<String>>),
    /// A plot with the values beside it.
    Figure {
        png: PathBuf,
        caption: String,
        aside: Vec<String>,
    },
}

struct Plot {
    path: PathBuf,
    caption: String,
}

const PAPER_CRACKS: &str =
    "Paper (2D PFC, Fig. 11): tensile microcracks 2–2.5× the shear ones; the count rises with σ3.";
const PAPER_MW: &str = "Paper (Fig. 16, 0.25-wide bins): Mw mostly −6.0…−4.5, roughly normal, mode in −5.25…−5.0, shifting to larger magnitudes as σ3 rises.";
const PAPER_SIZE: &str = "Paper (Fig. 17): single-crack events >90 % at 0.5 MPa, falling with σ3 but staying >85 %; largest event 8 microcracks at 0.5 MPa to 15 at 6 MPa; the count falls roughly exponentially with the cracks per event.";
const PAPER_TIMING: &str = "Paper (Figs. 9, 12–15): ~0 % of the DEM events before ½ peak (7–10 % in the lab), 20–35 % by the peak, 70–80 % after it.";

fn document(run: &RunReport, plots: &[Plot]) -> Vec<Block> {
    use Block::*;
    let mut doc = vec![Heading(1, format!("demae report: {}", run.dir.display()))];
    let pressures: Vec<String> = run
        .tests
        .iter()
        .map(|t| format!("{}", t.test.confining_mpa))
        .collect();
    doc.push(Para(format!(
        "{} test(s) at σ3 = {} MPa. Lab results: {}.",
        run.tests.len(),
        pressures.join(", "),
        run.lab_source
    )));

    lab_table(run, &mut doc);
    envelope_section(run, &mut doc);
    figures_section(run, plots, &mut doc);
    doc
}

fn lab_table(run: &RunReport, doc: &mut Vec<Block>) {
    use Block::*;
    // the table against Table 1
    doc.push(Heading(2, "Tests against the lab (Table 1)".into()));
    doc.push(Para("Per confining pressure: demae's test, the lab mean and each lab core, and the error of demae's value against the lab mean (q_peak and E in %, ν as the absolute difference). Cracks: demae only (T/S: tensile over shear).".into()));
    let header: Vec<String> = [
        "σ3 (MPa)",
        "",
        "q_peak (MPa)",
        "E (GPa)",
        "ν",
        "tensile",
        "shear",
        "T/S",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let mut rows = Vec::new();
    for t in &run.tests {
        let f = &t.test;
        let s3 = format!("{}", f.confining_mpa);
        rows.push(vec![
            s3.clone(),
            "demae".into(),
            format!("{:.2}", f.peak_deviatoric_mpa),
            opt(f.young_modulus_gpa, 2),
            opt(f.poisson_ratio, 3),
            f.tensile_cracks.to_string(),
            f.shear_cracks.to_string(),
            ratio(f.tensile_cracks, f.shear_cracks),
        ]);
        let Some(lab) = &run.lab else { continue };
        let Some(m) = lab.means_at(Stress::from_mpa(f.confining_mpa)) else {
            rows.push(vec![s3, "lab".into(), "no lab cores at this σ3".into()]);
            continue;
        };
        rows.push(vec![
            s3.clone(),
            format!("lab mean ({} cores)", m.n),
            format!("{:.2}", m.q_peak_mpa),
            format!("{:.2}", m.e_gpa),
            format!("{:.3}", m.nu),
        ]);
        for c in lab
            .cores
            .iter()
            .filter(|c| (c.sigma3_mpa - f.confining_mpa).abs() < 1e-3)
        {
            rows.push(vec![
                s3.clone(),
                format!("lab {}", c.specimen),
                format!("{:.2}", c.q_peak_mpa),
                format!("{:.2}", c.e_gpa),
                format!("{:.3}", c.nu),
            ]);
        }
        rows.push(vec![
            s3,
            "error vs lab mean".into(),
            pct_err(Some(f.peak_deviatoric_mpa), m.q_peak_mpa),
            pct_err(f.young_modulus_gpa, m.e_gpa),
            f.poisson_ratio
                .map_or("—".into(), |v| format!("{:+.3}", v - m.nu)),
        ]);
    }
    let w = header.len();
    for r in &mut rows {
        r.resize(w, String::new());
    }
    doc.push(Table(header, rows));
}

fn envelope_section(run: &RunReport, doc: &mut Vec<Block>) {
    use Block::*;
    // the envelopes
    doc.push(Heading(2, "Strength envelope".into()));
    doc.push(Para("Least-squares lines through the peaks (one point per test, one per lab core), each with the paper's eqs. 12–13 applied to it: sin φ = (k − 1)/(k + 1), c = b (1 − sin φ)/(2 cos φ). These are the Mohr–Coulomb relations for the σ1–σ3 line; the paper applied them to its q–σ3 line (Fig. 8), which is how it got 19.36° and 6.13 MPa for the lab cores (29.9° and 5.00 MPa on the σ1–σ3 line). ± is the standard error (none with two points).".into()));
    let eh: Vec<String> = [
        "data",
        "line",
        "slope k",
        "± k",
        "intercept b (MPa)",
        "± b",
        "R²",
        "φ (°)",
        "c (MPa)",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let mut erows = Vec::new();
    let mut add = |who: &str, e: &Envelopes| {
        for env in e.both() {
            let mut r = vec![who.to_string(), env.kind.label().to_string()];
            r.extend(envelope_cells(env));
            erows.push(r);
        }
    };
    let mut notes = Vec::new();
    match &run.envelopes {
        Ok(e) => add("demae", e),
        Err(err) => notes.push(format!(
            "demae: the envelope needs at least two pressures ({err})."
        )),
    }
    match &run.lab_envelopes {
        Some(Ok(e)) => add("lab", e),
        Some(Err(err)) => notes.push(format!("lab: no envelope ({err}).")),
        None => notes.push("lab: no lab results.".into()),
    }
    if !erows.is_empty() {
        doc.push(Table(eh, erows));
    }
    if !notes.is_empty() {
        doc.push(List(notes));
    }
}

fn figures_section(run: &RunReport, plots: &[Plot], doc: &mut Vec<Block>) {
    use Block::*;
    // the figures
    doc.push(Heading(2, "Figures".into()));
    let by = |s: &str| plots.iter().find(|p| p.path.ends_with(s));
    let per_test = |f: &dyn Fn(&ReportTest) -> Option<String>| -> Vec<String> {
        run.tests
            .iter()
            .filter_map(|t| f(t).map(|s| format!("σ3 = {} MPa: {s}", t.test.confining_mpa)))
            .collect()
    };
    let mut fig = |png: &str, aside: Vec<String>| {
        if let Some(p) = by(png) {
            doc.push(Figure {
                png: p.path.clone(),
                caption: p.caption.clone(),
                aside,
            });
        }
    };
    let q_aside = per_test(&|t| {
        Some(format!(
            "q_peak {:.2} MPa at {} axial strain",
            t.test.peak_deviatoric_mpa,
            t.test
                .axial_strain_at_peak
                .map_or("—".into(), |e| format!("{:.3} %", e * 100.0))
        ))
    });
    fig("report_stress_strain.png", q_aside);
    let mut env_aside = Vec::new();
    for (who, e) in [
        ("demae", run.envelopes.as_ref().ok()),
        (
            "lab",
            run.lab_envelopes.as_ref().and_then(|e| e.as_ref().ok()),
        ),
    ] {
        if let Some(e) = e {
            for env in e.both() {
                if let Ok(mc) = &env.strength {
                    env_aside.push(format!(
                        "{who}, {}: φ = {:.2}°, c = {:.3} MPa",
                        env.kind.label(),
                        mc.phi_deg,
                        mc.cohesion_mpa
                    ));
                }
            }
        }
    }
    env_aside.push("Paper: φ = 19.36°, c = 6.13 MPa (its eqs. 12–13 on the q–σ3 line).".into());
    fig("report_envelope.png", env_aside);
    let mut cr = per_test(&|t| {
        Some(format!(
            "{} tensile, {} shear, T/S {}",
            t.test.tensile_cracks,
            t.test.shear_cracks,
            ratio(t.test.tensile_cracks, t.test.shear_cracks)
        ))
    });
    cr.push(PAPER_CRACKS.into());
    fig("report_cracks.png", cr);
    let mut mw = per_test(&|t| {
        let a = t.ae.as_ref()?;
        let mode2 = a
            .magnitude_histogram_2d
            .iter()
            .max_by_key(|b| b.count)
            .map_or("—".into(), |b| format!("{:.2}…{:.2}", b.lower, b.upper));
        Some(format!(
            "{} events, Mw (3D) {}…{}, mode bin {}; 2D-equivalent Mw {}…{}, mode bin {mode2}",
            a.n_events,
            opt(a.mw_min, 2),
            opt(a.mw_max, 2),
            a.mode_bin()
                .map_or("—".into(), |b| format!("{:.2}…{:.2}", b.lower, b.upper)),
            opt(a.mw_2d_min, 2),
            opt(a.mw_2d_max, 2),
        ))
    });
    mw.push(PAPER_MW.into());
    fig("report_magnitudes.png", mw);
    let mut sz = per_test(&|t| {
        let a = t.ae.as_ref()?;
        Some(format!(
            "single-crack events {:.1} %, largest event {} cracks",
            a.single_crack_fraction * 100.0,
            a.max_cracks_per_event
        ))
    });
    sz.push(PAPER_SIZE.into());
    fig("report_cracks_per_event.png", sz);
    let mut tm = per_test(&|t| {
        let tm = t.ae.as_ref()?.timing?;
        Some(format!(
            "before ½ peak {:.1} %, by the peak {:.1} %, after it {:.1} %",
            tm.before_half_peak * 100.0,
            tm.by_peak * 100.0,
            tm.after_peak * 100.0
        ))
    });
    tm.push(PAPER_TIMING.into());
    fig("report_ae_timing.png", tm);
    if run.tests.iter().all(|t| t.ae.is_none()) {
        doc.push(Para(
            "No AE results in this run (the scene has no [ae] section, or --no-ae): no AE figures."
                .into(),
        ));
    }
}

fn render_markdown(doc: &[Block]) -> String {
    let mut s = String::new();
    for b in doc {
        match b {
            Block::Heading(l, t) => s.push_str(&format!("{} {t}\n\n", "#".repeat(*l as usize))),
            Block::Para(t) => s.push_str(&format!("{t}\n\n")),
            Block::List(items) => {
                for i in items {
                    s.push_str(&format!("- {i}\n"));
                }
                s.push('\n');
            }
            Block::Table(h, rows) => {
                s.push_str(&format!("| {} |\n", h.join(" | ")));
                s.push_str(&format!("|{}\n", "---|".repeat(h.len())));
                for r in rows {
                    s.push_str(&format!("| {} |\n", r.join(" | ")));
                }
                s.push('\n');
            }
            Block::Figure {
                png,
                caption,
                aside,
            } => {
                let name = png
                    .file_name()
                    .map_or(String::new(), |n| n.to_string_lossy().into());
                s.push_str(&format!("### {caption}\n\n![{caption}]({name})\n\n"));
                for a in aside {
                    s.push_str(&format!("- {a}\n"));
                }
                s.push('\n');
            }
        }
    }
    s
}

fn esc(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Inline `code` spans of the Markdown text as `<code>`, the rest escaped.
fn inline(t: &str) -> String {
    t.split('`')
        .enumerate()
        .map(|(k, part)| {
            if k % 2 == 1 {
                format!("<code>{}</code>", esc(part))
            } else {
                esc(part)
            }
        })
        .collect()
}

const CSS: &str =
    "body{font-family:sans-serif;max-width:1250px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:14px}\
th,td{border:1px solid #bbb;padding:3px 8px;text-align:right}\
th{background:#eee}td:nth-child(-n+2){text-align:left}\
figure{display:flex;gap:1.5em;align-items:flex-start;margin:1.5em 0}\
figure img{max-width:800px;border:1px solid #ddd}\
figcaption{font-weight:bold;margin-bottom:.5em}\
aside{font-size:14px;max-width:400px}aside li{margin-bottom:.4em}\
code{background:#f4f4f4;padding:0 3px}";

fn render_html(doc: &[Block]) -> Result<String, OutputError> {
    let title = doc
        .iter()
        .find_map(|b| match b {
            Block::Heading(1, t) => Some(t.clone()),
            _ => None,
        })
        .unwrap_or_default();
    let mut s = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{CSS}</style></head><body>\n",
        esc(&title)
    );
    for b in doc {
        match b {
            Block::Heading(l, t) => s.push_str(&format!("<h{l}>{}</h{l}>\n", inline(t))),
            Block::Para(t) => s.push_str(&format!("<p>{}</p>\n", inline(t))),
            Block::List(items) => {
                s.push_str("<ul>");
                for i in items {
                    s.push_str(&format!("<li>{}</li>", inline(i)));
                }
                s.push_str("</ul>\n");
            }
            Block::Table(h, rows) => {
                s.push_str("<table><tr>");
                for c in h {
                    s.push_str(&format!("<th>{}</th>", inline(c)));
                }
                s.push_str("</tr>\n");
                for r in rows {
                    s.push_str("<tr>");
                    for c in r {
                        s.push_str(&format!("<td>{}</td>", inline(c)));
                    }
                    s.push_str("</tr>\n");
                }
                s.push_str("</table>\n");
            }
            Block::Figure {
                png,
                caption,
                aside,
            } => {
                let bytes = std::fs::read(png).map_err(OutputError::io(png))?;
                s.push_str(&format!(
                    "<figure><img alt=\"{}\" src=\"data:image/png;base64,{}\"><aside><figcaption>{}</figcaption><ul>",
                    esc(caption),
                    base64(&bytes),
                    inline(caption)
                ));
                for a in aside {
                    s.push_str(&format!("<li>{}</li>", inline(a)));
                }
                s.push_str("</ul></aside></figure>\n");
            }
        }
    }
    s.push_str("</body></html>\n");
    Ok(s)
}

/// Standard base64 (RFC 4648, with padding).
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for ch in bytes.chunks(3) {
        let b = [ch[0], *ch.get(1).unwrap_or(&0), *ch.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= ch.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

// ---------------------------------------------------------------------------------------------
// Plots

const SIZE: (u32, u32) = (800, 520);

fn plot(
    path: PathBuf,
    caption: &str,
    f: impl FnOnce(&Path) -> anyhow::Result<()>,
) -> Result<Plot, OutputError> {
    super::fonts();
    draw_atomic(&path, |tmp| f(tmp).map_err(|e| format!("{e:#}")))?;
    Ok(Plot {
        path,
        caption: caption.into(),
    })
}

fn color(k: usize) -> RGBColor {
    const C: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
    C[k % C.len()]
}

fn sigma3_range(run: &RunReport) -> (f64, f64) {
    let mut hi = run
        .tests
        .iter()
        .map(|t| t.test.confining_mpa)
        .fold(0.0, f64::max);
    if let Some(l) = &run.lab {
        hi = l.cores.iter().map(|c| c.sigma3_mpa).fold(hi, f64::max);
    }
    (0.0, hi * 1.1 + 0.5)
}

fn draw_plots(run: &RunReport) -> Result<Vec<Plot>, OutputError> {
    let d = &run.dir;
    let mut out = vec![
        plot(
            d.join("report_stress_strain.png"),
            "Stress–strain curves of all pressures (Fig. 8 analog)",
            |p| stress_strain(p, run),
        )?,
        plot(
            d.join("report_envelope.png"),
            "Peak strength against σ3 with the fitted lines (Fig. 8 analog)",
            |p| envelope_plot(p, run),
        )?,
        plot(
            d.join("report_cracks.png"),
            "Microcracks by type against σ3 (Fig. 11 analog)",
            |p| cracks_plot(p, run),
        )?,
    ];
    if run.tests.iter().any(|t| t.ae.is_some()) {
        out.push(plot(
            d.join("report_magnitudes.png"),
            "AE magnitude histograms (Fig. 16 analog)",
            |p| magnitudes_plot(p, run),
        )?);
        out.push(plot(
            d.join("report_cracks_per_event.png"),
            "Events by cracks per event (Fig. 17 analog)",
            |p| sizes_plot(p, run),
        )?);
        out.push(plot(
            d.join("report_ae_timing.png"),
            "AE timing against the peak (Fig. 9 analog)",
            |p| timing_plot(p, run),
        )?);
    }
    Ok(out)
}

fn stress_strain(path: &Path, run: &RunReport) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let pts = run.tests.iter().flat_map(|t| t.curve.iter());
    let (xmax, qmax) = pts.fold((1e-6f64, 1e-6f64), |(x, q), &(e, s)| {
        (x.max(e * 100.0), q.max(s))
    });
    let mut c = ChartBuilder::on(&root)
        .caption("q against axial strain, all pressures", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..xmax, 0.0..qmax * 1.1)?;
    c.configure_mesh()
        .x_desc("axial strain [%]")
        .y_desc("q = σ1 − σ3 [MPa]")
        .draw()?;
    for (k, t) in run.tests.iter().enumerate() {
        let col = color(k);
        c.draw_series(LineSeries::new(
            t.curve.iter().map(|&(e, q)| (e * 100.0, q)),
            col.stroke_width(2),
        ))?
        .label(format!("σ3 = {} MPa", t.test.confining_mpa))
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], col.stroke_width(2)));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()?;
    root.present()?;
    Ok(())
}

fn envelope_plot(path: &Path, run: &RunReport) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, (1000, 480)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 2));
    let (x0, x1) = sigma3_range(run);
    let demae: Vec<(f64, f64)> = run
        .tests
        .iter()
        .map(|t| (t.test.confining_mpa, t.test.peak_deviatoric_mpa))
        .collect();
    let lab: Vec<(f64, f64)> = run
        .lab
        .iter()
        .flat_map(|l| l.cores.iter().map(|c| (c.sigma3_mpa, c.q_peak_mpa)))
        .collect();
    let demae_red = RGBColor(214, 39, 40);
    let lab_blue = RGBColor(31, 119, 180);
    for (panel, sigma1) in panels.iter().zip([false, true]) {
        let y = |&(s3, q): &(f64, f64)| if sigma1 { (s3, q + s3) } else { (s3, q) };
        let dp: Vec<(f64, f64)> = demae.iter().map(y).collect();
        let lp: Vec<(f64, f64)> = lab.iter().map(y).collect();
        let pick = |e: &Envelopes| -> LineFit {
            if sigma1 {
                e.sigma1_sigma3.fit
            } else {
                e.q_sigma3.fit
            }
        };
        let dl = run.envelopes.as_ref().ok().map(pick);
        let ll = run
            .lab_envelopes
            .as_ref()
            .and_then(|e| e.as_ref().ok())
            .map(pick);
        let line_y = |f: &LineFit, x: f64| f.slope * x + f.intercept;
        let ymax = dp
            .iter()
            .chain(&lp)
            .map(|p| p.1)
            .chain(dl.iter().chain(&ll).map(|f| line_y(f, x1)))
            .fold(1e-6, f64::max)
            * 1.1;
        let (title, ydesc) = if sigma1 {
            ("σ1–σ3 line (Mohr–Coulomb)", "σ1 at peak [MPa]")
        } else {
            ("q–σ3 line (the paper's eqs. 12–13 applied)", "q_peak [MPa]")
        };
        let mut c = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 17))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1, 0.0..ymax)?;
        c.configure_mesh().x_desc("σ3 [MPa]").y_desc(ydesc).draw()?;
        if let Some(f) = ll {
            c.draw_series(LineSeries::new(
                [(x0, line_y(&f, x0)), (x1, line_y(&f, x1))],
                lab_blue.stroke_width(1),
            ))?;
        }
        if let Some(f) = dl {
            c.draw_series(LineSeries::new(
                [(x0, line_y(&f, x0)), (x1, line_y(&f, x1))],
                demae_red.stroke_width(2),
            ))?;
        }
        c.draw_series(
            lp.iter()
                .map(|&p| TriangleMarker::new(p, 5, lab_blue.filled())),
        )?
        .label("lab cores")
        .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 5, lab_blue.filled()));
        c.draw_series(dp.iter().map(|&p| Circle::new(p, 5, demae_red.filled())))?
            .label("demae")
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, demae_red.filled()));
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

fn cracks_plot(path: &Path, run: &RunReport) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let (x0, x1) = sigma3_range(run);
    let ymax = run
        .tests
        .iter()
        .map(|t| t.test.tensile_cracks.max(t.test.shear_cracks))
        .max()
        .unwrap_or(1)
        .max(1) as f64
        * 1.15;
    let mut c = ChartBuilder::on(&root)
        .caption("microcracks at the end of each test", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, 0.0..ymax)?;
    c.configure_mesh()
        .x_desc("σ3 [MPa]")
        .y_desc("microcracks")
        .y_label_formatter(&|y| format!("{y:.0}"))
        .draw()?;
    for (name, col, f) in [
        (
            "tensile",
            RGBColor(214, 39, 40),
            (|t: &TestFigures| t.tensile_cracks) as fn(&TestFigures) -> usize,
        ),
        ("shear", RGBColor(31, 119, 180), |t: &TestFigures| {
            t.shear_cracks
        }),
    ] {
        let pts: Vec<(f64, f64)> = run
            .tests
            .iter()
            .map(|t| (t.test.confining_mpa, f(&t.test) as f64))
            .collect();
        c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], col.stroke_width(2)));
        c.draw_series(pts.iter().map(|&p| Circle::new(p, 5, col.filled())))?;
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    root.present()?;
    Ok(())
}

fn magnitudes_plot(path: &Path, run: &RunReport) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let bins = run
        .tests
        .iter()
        .filter_map(|t| t.ae.as_ref())
        .flat_map(|a| a.paper_comparable_histogram().iter());
    let (lo, hi) = bins.fold((-6.25f64, -4.25f64), |(l, h), b| {
        (l.min(b.lower), h.max(b.upper))
    });
    let share = |a: &AeFigures, b: &MagnitudeBin| b.count as f64 / a.n_events.max(1) as f64 * 100.0;
    let ymax = run
        .tests
        .iter()
        .filter_map(|t| t.ae.as_ref())
        .flat_map(|a| {
            a.paper_comparable_histogram()
                .iter()
                .map(move |b| share(a, b))
        })
        .fold(1.0, f64::max)
        * 1.15;
    let mut c = ChartBuilder::on(&root)
        .caption(
            "events per 0.25 bin of the 2D-equivalent Mw (grey: the paper's range and mode)",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((lo - 0.25)..(hi + 0.25), 0.0..ymax)?;
    c.configure_mesh()
        .x_desc("2D-equivalent moment magnitude (unit thickness; events.csv mw_2d)")
        .y_desc("share of the events [%]")
        .draw()?;
    c.draw_series([
        Rectangle::new(
            [(-6.0, 0.0), (-4.5, ymax)],
            RGBColor(200, 200, 200).mix(0.35).filled(),
        ),
        Rectangle::new(
            [(-5.25, 0.0), (-5.0, ymax)],
            RGBColor(150, 150, 150).mix(0.45).filled(),
        ),
    ])?;
    for (k, t) in run.tests.iter().enumerate() {
        let Some(a) = &t.ae else { continue };
        let col = color(k);
        let pts: Vec<(f64, f64)> = a
            .paper_comparable_histogram()
            .iter()
            .map(|b| ((b.lower + b.upper) / 2.0, share(a, b)))
            .collect();
        c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))?
            .label(format!(
                "σ3 = {} MPa ({} events)",
                t.test.confining_mpa, a.n_events
            ))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], col.stroke_width(2)));
        c.draw_series(pts.iter().map(|&p| Circle::new(p, 3, col.filled())))?;
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

fn sizes_plot(path: &Path, run: &RunReport) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let ae = || run.tests.iter().filter_map(|t| t.ae.as_ref());
    let nmax = ae()
        .map(|a| a.max_cracks_per_event)
        .max()
        .unwrap_or(1)
        .max(15) as f64
        + 1.0;
    let ymax = ae().map(|a| a.n_events).max().unwrap_or(1).max(1) as f64 * 2.0;
    let mut c = ChartBuilder::on(&root)
        .caption("events against cracks per event", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..nmax, (0.5..ymax).log_scale())?;
    c.configure_mesh()
        .x_desc("microcracks per event")
        .y_desc("events")
        .y_label_formatter(&|y| format!("{y:.0}"))
        .draw()?;
    for (k, t) in run.tests.iter().enumerate() {
        let Some(a) = &t.ae else { continue };
        let col = color(k);
        let pts: Vec<(f64, f64)> = a
            .cracks_per_event
            .iter()
            .filter(|b| b.n_events > 0)
            .map(|b| (b.n_cracks as f64, b.n_events as f64))
            .collect();
        c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))?
            .label(format!("σ3 = {} MPa", t.test.confining_mpa))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], col.stroke_width(2)));
        c.draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))?;
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

fn timing_plot(path: &Path, run: &RunReport) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let (x0, x1) = sigma3_range(run);
    let mut c = ChartBuilder::on(&root)
        .caption(
            "share of the AE events (bands: the paper's ranges)",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, 0.0..100.0)?;
    c.configure_mesh()
        .x_desc("σ3 [MPa]")
        .y_desc("events [%]")
        .draw()?;
    type Pick = fn(&Timing) -> f64;
    let series: [(&str, RGBColor, Pick, (f64, f64)); 3] = [
        (
            "before ½ peak",
            RGBColor(44, 160, 44),
            |t| t.before_half_peak,
            (0.0, 2.0),
        ),
        (
            "by the peak",
            RGBColor(255, 127, 14),
            |t| t.by_peak,
            (20.0, 35.0),
        ),
        (
            "after the peak",
            RGBColor(148, 103, 189),
            |t| t.after_peak,
            (70.0, 80.0),
        ),
    ];
    for (name, col, f, band) in series {
        c.draw_series([Rectangle::new(
            [(x0, band.0), (x1, band.1)],
            col.mix(0.18).filled(),
        )])?;
        let pts: Vec<(f64, f64)> = run
            .tests
            .iter()
            .filter_map(|t| Some((t.test.confining_mpa, f(&t.ae.as_ref()?.timing?) * 100.0)))
            .collect();
        c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], col.stroke_width(2)));
        c.draw_series(pts.iter().map(|&p| Circle::new(p, 5, col.filled())))?;
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_of_the_rfc_4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
        assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
    }

    #[test]
    fn html_escapes_and_code_spans() {
        assert_eq!(
            inline("a <b> & `x<y`"),
            "a &lt;b&gt; &amp; <code>x&lt;y</code>"
        );
    }
}
