//! The run report: a small two-pressure run writes report.md and a self-contained report.html
//! at its end; the envelope numbers are those of `analysis::envelope` on the tests' summaries;
//! `demae report` on a folder that is not a run fails naming it.
mod common;
use demae::analysis::envelope::envelopes;
use demae::output::report::{envelope_cells, write_report};
use demae::run::{run_triaxial, RunOptions};
use demae::scene::Scene;
use demae::units::Stress;
use std::path::{Path, PathBuf};

const SCENE: &str = "specimens/argillaceous-sandstone-table2.toml";

/// φ24×40 mm, R_min 1.5 mm (~250 spheres), a short loading, no sensor layer.
fn small_scene() -> Scene {
    let t = common::small_specimen_text().replace("strain_limit = 0.02", "strain_limit = 0.004");
    let mut s = Scene::from_toml(&t, SCENE).unwrap();
    s.confining = vec![Stress::from_mpa(0.5), Stress::from_mpa(2.0)];
    s.sensors = None;
    s.output.plots = false;
    s
}

fn fresh(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn peak(summary: &Path) -> (f64, f64) {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap();
    (
        v["test"]["confining_mpa"].as_f64().unwrap(),
        v["test"]["peak_deviatoric_mpa"].as_f64().unwrap(),
    )
}

#[test]
fn a_multi_pressure_run_ends_with_its_report() {
    let out = fresh("report-run");
    let opts = RunOptions {
        threads: Some(2),
        cache: Some(std::env::temp_dir().join("demae-test-packs")),
        out: Some(out.clone()),
        ..Default::default()
    };
    run_triaxial(&small_scene(), &opts).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");

    // self-contained: every image inline, nothing fetched
    assert!(html.contains("data:image/png;base64,"));
    for external in ["src=\"http", "href=\"http", "<link", "<script", "url("] {
        assert!(!html.contains(external), "{external}");
    }
    assert!(html.matches("<img").count() >= 6, "six plots with AE");
    assert!(md.contains("](report_envelope.png)") && out.join("report_envelope.png").is_file());

    // the table: both pressures, demae beside the lab mean, each core and the error
    for s3 in ["0.5", "2"] {
        assert!(md.contains(&format!("| {s3} | demae |")), "{s3}");
        assert!(
            md.contains(&format!("| {s3} | lab mean (3 cores) |")),
            "{s3}"
        );
        assert!(
            md.contains(&format!("| {s3} | error vs lab mean |")),
            "{s3}"
        );
    }
    assert!(md.contains("| 0.5 | lab II-1 | 18.86 | 20.70 | 0.216 |"));

    // the envelopes: the numbers of analysis::envelope on the summaries, both lines labelled
    let peaks = [
        peak(&out.join("cp0.5/summary.json")),
        peak(&out.join("cp2/summary.json")),
    ];
    let ours = envelopes(&peaks).unwrap();
    for env in ours.both() {
        let row = format!(
            "| demae | {} | {} |",
            env.kind.label(),
            envelope_cells(env).join(" | ")
        );
        assert!(md.contains(&row), "{row}\n{md}");
    }
    // the lab's twelve cores: 19.35° / 6.13 MPa on the q–σ3 line, 29.93° / 5.00 MPa on σ1–σ3
    let q_row = md
        .lines()
        .find(|l| l.starts_with("| lab | q–σ3 line (the paper's eqs. 12–13 applied to it) |"))
        .expect("lab q–σ3 row");
    assert!(q_row.contains("| 19.35 | 6.13"), "{q_row}");
    let s1_row = md
        .lines()
        .find(|l| l.starts_with("| lab | σ1–σ3 line (Mohr–Coulomb) |"))
        .expect("lab σ1–σ3 row");
    assert!(s1_row.contains("| 29.93 | 5.00"), "{s1_row}");
    // the paper's values beside the AE figures
    assert!(md.contains("mode in −5.25…−5.0") && md.contains("70–80 % after"));

    // one pressure: no envelope of demae's, and it says why
    let single = fresh("report-single");
    for f in ["summary.json", "stress_strain.csv"] {
        std::fs::copy(out.join("cp2").join(f), single.join(f)).unwrap();
    }
    write_report(&single, None).unwrap();
    let md1 = std::fs::read_to_string(single.join("report.md")).unwrap();
    assert!(md1.contains("needs at least two pressures"), "{md1}");
    assert!(md1.contains("| 2 | demae |") && !md1.contains("| demae | q–σ3"));

    // a bad CSV is named
    std::fs::write(
        single.join("stress_strain.csv"),
        "axial_strain,deviatoric_stress_mpa\nnot-a-number,1.0\n",
    )
    .unwrap();
    let e = write_report(&single, None).unwrap_err().to_string();
    assert!(
        e.contains("stress_strain.csv") && e.contains("row 1"),
        "{e}"
    );
}

#[test]
fn demae_report_on_an_empty_folder_fails_naming_it() {
    let empty = fresh("report-empty");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_demae"))
        .arg("report")
        .arg(&empty)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&empty.display().to_string()), "{err}");
    assert!(
        err.contains("summary.json") && !err.contains("panicked"),
        "{err}"
    );
}
