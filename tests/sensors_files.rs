//! Sensor files, picks files, output CSV and the `locate` command, through the public API.

use demae::output::sensor_files::hits_csv;
use demae::sensors::picks::{parse_origins_mm, parse_picks, parse_points_mm};
use demae::sensors::{
    synthesize_hits, PhysicalAmplitude, SensorArray, SourceEvent, Specimen, SynthConfig,
    VelocityModel,
};
use nalgebra::Vector3;
use std::path::PathBuf;

fn paper_file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sensors/paper-six.toml")
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("demae-sensors-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The shipped file holds the paper's six sensors (section 3.1): positions exact to the paper's
/// digits, 40 dB, radial outward normals (the file's normals are rounded to 3 digits, so they
/// agree with the exact radial direction to 1e-4).
#[test]
fn paper_six_file_matches_the_paper() {
    let a = SensorArray::from_file(&paper_file(), &Specimen::PAPER).unwrap();
    let b = SensorArray::paper_six();
    assert_eq!(a.sensors.len(), 6);
    for (s, t) in a.sensors.iter().zip(&b.sensors) {
        assert_eq!(s.id, t.id);
        assert!((s.position - t.position).norm() < 1e-15);
        assert!((s.normal - t.normal).norm() < 1e-4);
        assert_eq!(s.threshold_db, 40.0);
    }
    assert!((a.sensors[2].position - Vector3::new(12.5e-3, -21.65e-3, 50e-3)).norm() < 1e-15);
}

fn sensor(id: &str, p: &str, n: &str) -> String {
    format!("[[sensor]]\nid = \"{id}\"\nposition_mm = {p}\nnormal = {n}\nthreshold_db = 40.0\n\n")
}

fn four_good() -> String {
    sensor("A", "[25.0, 0.0, 20.0]", "[1.0, 0.0, 0.0]")
        + &sensor("B", "[-25.0, 0.0, 40.0]", "[-1.0, 0.0, 0.0]")
        + &sensor("C", "[0.0, 25.0, 60.0]", "[0.0, 1.0, 0.0]")
        + &sensor("D", "[0.0, 0.0, 100.0]", "[0.0, 0.0, 1.0]")
}

fn err_of(text: &str) -> String {
    SensorArray::from_toml_str(text, &Specimen::PAPER)
        .unwrap_err()
        .to_string()
}

/// Each validation error names the field and the value.
#[test]
fn sensor_file_errors_name_field_and_value() {
    assert!(SensorArray::from_toml_str(&four_good(), &Specimen::PAPER).is_ok());
    // Outside the specimen (on the hydraulic cell, 35 mm out) is allowed.
    let outside = four_good() + &sensor("E", "[35.0, 0.0, 50.0]", "[1.0, 0.0, 0.0]");
    assert!(SensorArray::from_toml_str(&outside, &Specimen::PAPER).is_ok());

    let e = err_of(&(four_good() + &sensor("E", "[10.0, 0.0, 50.0]", "[1.0, 0.0, 0.0]")));
    assert!(
        e.contains("`E`") && e.contains("position_mm") && e.contains("[10, 0, 50]"),
        "{e}"
    );
    assert!(e.contains("inside"), "{e}");

    let e = err_of(&(four_good() + &sensor("A", "[-25.0, 0.0, 80.0]", "[-1.0, 0.0, 0.0]")));
    assert!(e.contains("duplicate") && e.contains("`A`"), "{e}");

    let three = sensor("A", "[25.0, 0.0, 20.0]", "[1.0, 0.0, 0.0]")
        + &sensor("B", "[-25.0, 0.0, 40.0]", "[-1.0, 0.0, 0.0]")
        + &sensor("C", "[0.0, 25.0, 60.0]", "[0.0, 1.0, 0.0]");
    let e = err_of(&three);
    assert!(e.contains("at least 4") && e.contains("found 3"), "{e}");

    let e = err_of(&(four_good() + &sensor("E", "[nan, 0.0, 50.0]", "[1.0, 0.0, 0.0]")));
    assert!(e.contains("position_mm") && e.contains("NaN"), "{e}");

    let e = err_of(&(four_good() + &sensor("E", "[25.0, 0.0, 50.0]", "[0.0, 0.0, 0.0]")));
    assert!(
        e.contains("`normal`") && e.contains("zero") && e.contains("[0, 0, 0]"),
        "{e}"
    );

    let e = err_of(&(four_good() + &sensor("E", "[25.0, 0.0, 50.0]", "[-1.0, 0.0, 0.0]")));
    assert!(
        e.contains("`normal`") && e.contains("[-1, 0, 0]") && e.contains("into"),
        "{e}"
    );

    let e = err_of(&four_good().replace(
        "threshold_db = 40.0\n\n[[sensor]]\nid = \"B\"",
        "threshold_db = inf\n\n[[sensor]]\nid = \"B\"",
    ));
    assert!(e.contains("threshold_db") && e.contains("inf"), "{e}");

    // Unknown key (unit missing from the name) and a missing key: the TOML error names the key.
    let e = err_of(&four_good().replacen("threshold_db", "threshold", 1));
    assert!(e.contains("threshold"), "{e}");
    let e = err_of(&four_good().replacen("position_mm = [25.0, 0.0, 20.0]\n", "", 1));
    assert!(e.contains("position_mm"), "{e}");

    let e = Specimen::from_mm(-25.0, 100.0).unwrap_err().to_string();
    assert!(e.contains("radius_mm") && e.contains("-25"), "{e}");
}

const GOOD: &str = "\
# exported by the lab AE system
event_id,sensor_id,arrival_s,amplitude_db
1,S1,1.0000e-5,55.0
1,S2,1.1e-5,
1,S3,1.2e-5,48.5
2,S4,2.0e-5,61
";

/// The parser reads the lab form and rejects bad rows with the row (line) number, field, value.
#[test]
fn picks_parser_accepts_good_and_names_bad_rows() {
    let array = SensorArray::paper_six();
    let h = parse_picks(GOOD, &array).unwrap();
    assert_eq!(h.len(), 4);
    assert_eq!(h[1].amplitude_db, None);
    assert_eq!(h[2].amplitude_db, Some(48.5));
    assert_eq!(h[3].event_id, 2);

    let bad = |text: &str| parse_picks(text, &array).unwrap_err().to_string();
    // Line numbers count from 1 and include the comment line.
    let e = bad(&GOOD.replace("1,S3,1.2e-5", "1,S3,1.2e-5x"));
    assert!(
        e.contains("row 5") && e.contains("arrival_s") && e.contains("1.2e-5x"),
        "{e}"
    );
    let e = bad(&GOOD.replace("1,S2,1.1e-5", "1,S9,1.1e-5"));
    assert!(
        e.contains("row 4") && e.contains("sensor_id") && e.contains("S9"),
        "{e}"
    );
    let e = bad(&GOOD.replace("2,S4,2.0e-5,61", "2,S4,2.0e-5,loud"));
    assert!(
        e.contains("row 6") && e.contains("amplitude_db") && e.contains("loud"),
        "{e}"
    );
    let e = bad(&GOOD.replace("2,S4,2.0e-5,61", "2,S4,NaN,61"));
    assert!(
        e.contains("row 6") && e.contains("arrival_s") && e.contains("finite"),
        "{e}"
    );
    let e = bad(&GOOD.replace("2,S4,2.0e-5,61", "2,S4,2.0e-5"));
    assert!(e.contains("row 6") && e.contains("found 3"), "{e}");
    let e = bad(&GOOD.replace("2,S4,2.0e-5,61", "1,S1,2.0e-5,61"));
    assert!(
        e.contains("row 6") && e.contains("row 3") && e.contains("S1"),
        "{e}"
    );
    let e = bad(&GOOD.replace("1,S1,1.0000e-5,55.0", ",S1,1.0000e-5,55.0"));
    assert!(e.contains("row 3") && e.contains("event_id"), "{e}");
    let e = bad(&GOOD.replace("arrival_s", "arrival_us"));
    assert!(e.contains("arrival_s") && e.contains("arrival_us"), "{e}");
    let e = bad("# nothing\n");
    assert!(e.contains("header"), "{e}");
}

/// An event id is a non-negative integer (`u64`): anything else is refused with the row, the
/// field and the value, in picks and in origins files.
#[test]
fn event_ids_must_be_non_negative_integers() {
    let array = SensorArray::paper_six();
    for bad_id in ["-1", "1.5", "A7", "1e3", "+2", "18446744073709551616"] {
        let text = GOOD.replace("2,S4,2.0e-5,61", &format!("{bad_id},S4,2.0e-5,61"));
        let e = parse_picks(&text, &array).unwrap_err().to_string();
        assert!(
            e.contains("row 6") && e.contains("`event_id`") && e.contains(&format!("`{bad_id}`")),
            "{bad_id}: {e}"
        );
    }
    let h = parse_picks(&GOOD.replace("2,S4", "18446744073709551615,S4"), &array).unwrap();
    assert_eq!(h[3].event_id, u64::MAX);
    let e = parse_points_mm("event_id,x_mm,y_mm,z_mm\n7,3,-8,61\nE8,-12,10,12\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("row 3") && e.contains("`event_id`") && e.contains("`E8`"),
        "{e}"
    );
    let p = parse_points_mm("event_id,x_mm,y_mm,z_mm\n7,3,-8,61\n").unwrap();
    assert_eq!(p[0].0, Some(7));
}

/// Known origins come in a lab's format (`event_id`) or as a run's own events.csv (`id`, its
/// positions the events' DEM origins), in mm; without either column, with an id given twice or
/// one that is not a non-negative integer, the error names the column, the rows and the value.
#[test]
fn origins_read_a_lab_file_and_a_runs_events_csv() {
    let lab = parse_origins_mm("event_id,x_mm,y_mm,z_mm\n7,3,-8,61\n").unwrap();
    // mm to m as the reader converts: x · 1e-3
    assert_eq!(lab, vec![(7, Vector3::new(3.0, -8.0, 61.0) * 1e-3)]);
    // the head of a run's events.csv (other columns around the four it reads)
    let events =
        "id,start_time_s,x_mm,y_mm,z_mm,n_cracks\n0,5.4e-6,-22.5,9.25,53.5,1\n1,6.1e-6,1,2,3,2\n";
    let o = parse_origins_mm(events).unwrap();
    assert_eq!(o.len(), 2);
    assert_eq!(o[0], (0, Vector3::new(-22.5, 9.25, 53.5) * 1e-3));
    assert_eq!(o[1].0, 1);
    let err = |text: &str| parse_origins_mm(text).unwrap_err().to_string();
    let e = err("x_mm,y_mm,z_mm\n1,2,3\n");
    assert!(
        e.contains("`event_id` or `id`") && e.contains("x_mm,y_mm,z_mm"),
        "{e}"
    );
    let e = err("event_id,x_mm,y_mm,z_mm\n7,1,2,3\n8,1,2,3\n7,4,5,6\n");
    assert!(
        e.contains("row 4") && e.contains("`7`") && e.contains("row 2"),
        "{e}"
    );
    let e = err("id,x_mm,y_mm,z_mm\nX1,2,3,4\n");
    assert!(
        e.contains("row 2") && e.contains("`id`") && e.contains("`X1`"),
        "{e}"
    );
}

/// hits.csv reads back as the recorded picks it contains (unrecorded rows are skipped), with
/// arrivals to the 13 significant digits written (relative 5e-13).
#[test]
fn hits_csv_round_trips_through_the_picks_parser() {
    let array = SensorArray::paper_six();
    let events = vec![
        SourceEvent::new(1, 0.001, Vector3::new(0.0, 0.0, 0.05), 10.0),
        SourceEvent::new(2, 0.002, Vector3::new(0.01, 0.0, 0.02), 1e-4),
    ];
    let cfg = SynthConfig::default();
    let hits = synthesize_hits(&events, &array, &cfg).unwrap();
    let back = parse_picks(&hits_csv(&hits), &array).unwrap();
    let rec: Vec<_> = hits.iter().filter(|h| h.recorded).collect();
    assert!(
        rec.len() < hits.len(),
        "the small event must be partly unrecorded"
    );
    assert_eq!(back.len(), rec.len());
    for (a, b) in back.iter().zip(rec) {
        assert_eq!((&a.event_id, &a.sensor_id), (&b.event_id, &b.sensor_id));
        assert!((a.arrival_s - b.arrival_s).abs() <= 5e-13 * b.arrival_s.abs());
        assert!((a.amplitude_db.unwrap() - b.amplitude_db.unwrap()).abs() <= 5e-4);
    }
}

/// The flags of `demae locate`, run as the user runs it (the binary).
struct LocateArgs {
    sensors: std::path::PathBuf,
    picks: Option<std::path::PathBuf>,
    out: std::path::PathBuf,
    vp_m_s: Option<f64>,
    e_gpa: f64,
    nu: f64,
    density_kg_m3: f64,
    radius_mm: f64,
    height_mm: f64,
    pick_sigma_us: f64,
    origins: Option<std::path::PathBuf>,
    known_sources: Option<String>,
    grid_spacing_mm: f64,
    trials: usize,
    seed: u64,
    vp_vertical_m_s: Option<f64>,
    fit_velocity: Option<String>,
    max_semi_axis_mm: f64,
    blunder_guard_us: f64,
    no_reject: bool,
}

fn args(dir: &std::path::Path) -> LocateArgs {
    LocateArgs {
        sensors: paper_file(),
        picks: None,
        out: dir.join("located.csv"),
        vp_m_s: Some(3100.0),
        e_gpa: 21.34,
        nu: 0.208,
        density_kg_m3: 2500.0,
        radius_mm: 25.0,
        height_mm: 100.0,
        pick_sigma_us: 0.2,
        origins: None,
        known_sources: None,
        grid_spacing_mm: 5.0,
        trials: 10,
        seed: 1,
        vp_vertical_m_s: None,
        fit_velocity: None,
        max_semi_axis_mm: 3.0,
        blunder_guard_us: 5.0,
        no_reject: false,
    }
}

/// Run `demae locate` with these flags: Ok, or Err with what it printed on stderr (and it must
/// then exit non-zero without a panic).
fn run(a: &LocateArgs) -> Result<(), String> {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_demae"));
    c.arg("locate").arg("--sensors").arg(&a.sensors);
    c.arg("--out").arg(&a.out);
    if let Some(p) = &a.picks {
        c.arg("--picks").arg(p);
    }
    if let Some(v) = a.vp_m_s {
        c.arg("--vp-m-s").arg(v.to_string());
    }
    for (flag, v) in [
        ("--e-gpa", a.e_gpa),
        ("--nu", a.nu),
        ("--density-kg-m3", a.density_kg_m3),
        ("--radius-mm", a.radius_mm),
        ("--height-mm", a.height_mm),
        ("--pick-sigma-us", a.pick_sigma_us),
        ("--grid-spacing-mm", a.grid_spacing_mm),
        ("--max-semi-axis-mm", a.max_semi_axis_mm),
        ("--blunder-guard-us", a.blunder_guard_us),
    ] {
        c.arg(flag).arg(v.to_string());
    }
    if let Some(o) = &a.origins {
        c.arg("--origins").arg(o);
    }
    if let Some(k) = &a.known_sources {
        c.arg("--known-sources").arg(k);
    }
    if let Some(v) = a.vp_vertical_m_s {
        c.arg("--vp-vertical-m-s").arg(v.to_string());
    }
    if let Some(m) = &a.fit_velocity {
        c.arg("--fit-velocity").arg(m);
    }
    if a.no_reject {
        c.arg("--no-reject");
    }
    c.arg("--trials").arg(a.trials.to_string());
    c.arg("--seed").arg(a.seed.to_string());
    let out = c.output().expect("run demae locate");
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!err.contains("panicked"), "{err}");
    if out.status.success() {
        Ok(())
    } else {
        Err(err)
    }
}

/// `locate` end to end: picks in (exact arrivals), located.csv out with the origin distance
/// below 1e-3 mm (the exact-arrival requirement), and the too-few-hits event without numbers.
#[test]
fn locate_command_writes_located_csv() {
    let dir = tmp_dir("cli");
    let array = SensorArray::paper_six();
    let events = vec![
        SourceEvent::new(7, 0.5, Vector3::new(0.003, -0.008, 0.061), 10.0),
        SourceEvent::new(8, 0.6, Vector3::new(-0.012, 0.01, 0.012), 10.0),
    ];
    let cfg = SynthConfig {
        velocity: VelocityModel::Constant { vp_m_s: 3100.0 },
        amplitude: PhysicalAmplitude::default(),
        pick_sigma_s: 0.0,
        seed: 1,
    };
    let mut text = hits_csv(&synthesize_hits(&events, &array, &cfg).unwrap());
    text.push_str("9,S1,0.7,50,true,\n9,S2,0.70001,50,true,\n9,S3,0.70002,30,false,\n");
    std::fs::write(dir.join("picks.csv"), text).unwrap();
    std::fs::write(
        dir.join("origins.csv"),
        "event_id,x_mm,y_mm,z_mm\n7,3,-8,61\n8,-12,10,12\n",
    )
    .unwrap();
    let mut a = args(&dir);
    a.picks = Some(dir.join("picks.csv"));
    a.origins = Some(dir.join("origins.csv"));
    // Exact synthetic arrivals: no blunders to guard against; event 8 (z = 12 mm, below the
    // sensor levels) has a 95 % ellipsoid at 0.2 µs beyond the default 3 mm limit, so the limit
    // is raised here: this test is about the file, the flags are tested in sensors_faults.rs.
    a.blunder_guard_us = 0.0;
    a.max_semi_axis_mm = 20.0;
    run(&a).unwrap();
    let out = std::fs::read_to_string(dir.join("located.csv")).unwrap();
    let lines: Vec<&str> = out.lines().collect();
    assert!(
        lines[0].starts_with("event_id,status,x_mm,y_mm,z_mm,t0_s,rms_s,n_hits,semi_axis1_95_mm")
    );
    assert_eq!(lines.len(), 4);
    for l in &lines[1..3] {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f[1], "located");
        let dist: f64 = f[14].parse().unwrap();
        assert!(dist < 1e-3, "{l}");
        assert_eq!(f[15], "3100.00");
    }
    let f: Vec<&str> = lines[3].split(',').collect();
    assert_eq!((f[0], f[1], f[2], f[7]), ("9", "failed", "", "2"));

    // A bad row in the picks file makes the command fail with the row in the message.
    std::fs::write(
        dir.join("bad.csv"),
        "event_id,sensor_id,arrival_s\n1,S1,soon\n",
    )
    .unwrap();
    a.picks = Some(dir.join("bad.csv"));
    let e = run(&a).unwrap_err();
    assert!(e.contains("row 2") && e.contains("soon"), "{e}");
}

/// `locate --known-sources grid` writes the map CSV and a PNG.
#[test]
fn known_sources_command_writes_csv_and_png() {
    let dir = tmp_dir("known");
    let mut a = args(&dir);
    a.known_sources = Some("grid".into());
    a.grid_spacing_mm = 10.0;
    a.trials = 2;
    a.out = dir.join("resolution.csv");
    run(&a).unwrap();
    let csv = std::fs::read_to_string(dir.join("resolution.csv")).unwrap();
    assert!(csv
        .lines()
        .nth(1)
        .unwrap()
        .starts_with("x_mm,y_mm,z_mm,rms_error_mm"));
    let png = std::fs::read(dir.join("resolution.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

/// Without --vp-m-s the velocity comes from E, ν, ρ; known sources can come from a CSV; bad flag
/// values are errors naming the flag and value.
#[test]
fn locate_command_default_vp_and_source_csv() {
    let dir = tmp_dir("cli2");
    std::fs::write(
        dir.join("sources.csv"),
        "x_mm,y_mm,z_mm\n0,0,50\n10,-5,8\n20,10,95\n",
    )
    .unwrap();
    let mut a = args(&dir);
    a.vp_m_s = None;
    a.known_sources = Some(dir.join("sources.csv").display().to_string());
    a.out = dir.join("map.csv");
    run(&a).unwrap();
    let csv = std::fs::read_to_string(dir.join("map.csv")).unwrap();
    assert!(
        csv.starts_with("# known-source resolution map: vp = 3095.6 m/s"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 2 + 3);

    a.radius_mm = f64::NAN;
    let e = run(&a).unwrap_err();
    assert!(e.contains("radius_mm") && e.contains("NaN"), "{e}");
    a.radius_mm = 25.0;
    a.nu = 0.6;
    let e = run(&a).unwrap_err();
    assert!(e.contains("nu") && e.contains("0.6"), "{e}");
}

/// `locate --fit-velocity` end to end on a lab-style picks file: 40 events at a velocity the
/// command is not told (it starts 8 % low), 0.1 µs noise, one event with a pick 5 µs late at S3.
/// The fitted velocity is within 3 σ of the truth and written to velocity_fit.json; the late pick
/// is rejected and named in located.csv.
#[test]
fn locate_command_fits_the_velocity_and_rejects_a_late_pick() {
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, Normal};
    let dir = tmp_dir("cli-fit");
    let array = SensorArray::paper_six();
    let v = 3300.0;
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(4);
    let noise = Normal::new(0.0, 0.1e-6).unwrap();
    let mut text = String::from("event_id,sensor_id,arrival_s\n");
    for e in 0..40u64 {
        let (x, y) = (
            rng.random_range(-0.012..0.012),
            rng.random_range(-0.012..0.012),
        );
        let p = Vector3::new(x, y, rng.random_range(0.03..0.07));
        for s in &array.sensors {
            let mut t = 0.01 * e as f64 + (s.position - p).norm() / v + noise.sample(&mut rng);
            if e == 5 && s.id == "S3" {
                t += 5e-6;
            }
            text.push_str(&format!("{e},{},{t:.12e}\n", s.id));
        }
    }
    std::fs::write(dir.join("picks.csv"), text).unwrap();
    let mut a = args(&dir);
    a.picks = Some(dir.join("picks.csv"));
    a.vp_m_s = Some(0.92 * v);
    a.pick_sigma_us = 0.1;
    a.fit_velocity = Some("isotropic".into());
    run(&a).unwrap();
    let fit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("velocity_fit.json")).unwrap())
            .unwrap();
    let (vf, sf) = (
        fit["vp_m_s"].as_f64().unwrap(),
        fit["vp_sigma_m_s"].as_f64().unwrap(),
    );
    assert!((vf - v).abs() < 3.0 * sf && sf < 0.01 * v, "{fit}");
    let out = std::fs::read_to_string(dir.join("located.csv")).unwrap();
    let header: Vec<&str> = out.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let row5: Vec<&str> = out
        .lines()
        .find(|l| l.starts_with("5,"))
        .unwrap()
        .split(',')
        .collect();
    assert!(row5[col("rejected_picks")].starts_with("S3:+"), "{row5:?}");
    assert_eq!(row5[col("n_picks")], "6");
    assert_eq!(row5[col("n_hits")], "5");
}
