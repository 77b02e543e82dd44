//! The `demae triaxial` command end to end on a small, coarse specimen: outputs written and
//! well-formed, bad inputs refused with a message naming the field and the value.
mod common;
use std::path::PathBuf;
use std::process::Command;

fn demae() -> Command {
    Command::new(env!("CARGO_BIN_EXE_demae"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("demae-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run `demae triaxial` on the small scene with `extra` flags, quietly, with the test's own pack
/// cache; it must succeed.
fn run_small(d: &std::path::Path, scene: &std::path::Path, out: &std::path::Path, extra: &[&str]) {
    let st = demae()
        .arg("triaxial")
        .arg(scene)
        .args(extra)
        .arg("--quiet")
        .arg("--out")
        .arg(out)
        .arg("--cache")
        .arg(d.join("cache"))
        .status()
        .unwrap();
    assert!(st.success());
}

/// A small scene: φ24×40 mm, R_min 1.5 mm (~250 spheres).
fn small_scene(dir: &std::path::Path) -> PathBuf {
    let text = common::small_specimen_text()
        .replace("record_every = 50", "record_every = 20")
        .replace(
            "results_csv = \"argillaceous-sandstone.lab.csv\"",
            &format!(
                "results_csv = \"{}/specimens/argillaceous-sandstone.lab.csv\"",
                env!("CARGO_MANIFEST_DIR")
            ),
        )
        .replace(
            "array = \"../sensors/paper-six.toml\"",
            &format!(
                "array = \"{}/sensors/paper-six.toml\"",
                env!("CARGO_MANIFEST_DIR")
            ),
        );
    let p = dir.join("small.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn unconfined_test_writes_its_outputs() {
    let d = tmp("ucs");
    let scene = small_scene(&d);
    let out = d.join("run");
    run_small(&d, &scene, &out, &["--confining-mpa", "0"]);
    for f in [
        "stress_strain.csv",
        "cracks.csv",
        "summary.json",
        "stress_strain.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let t = &s["test"];
    assert!(t["peak_deviatoric_mpa"].as_f64().unwrap() > 1.0);
    assert!(t["young_modulus_gpa"].as_f64().unwrap() > 1.0);
    // unconfined compression builds no membrane: no confining figure
    assert!(t["confining_max_deviation_pct"].is_null());
    assert!(t["tensile_cracks"].as_u64().unwrap() + t["shear_cracks"].as_u64().unwrap() > 0);
    let csv = std::fs::read_to_string(out.join("stress_strain.csv")).unwrap();
    assert!(csv.lines().count() > 20);
    let cracks = std::fs::read_to_string(out.join("cracks.csv")).unwrap();
    assert!(cracks.starts_with("id,time_s,step,axial_strain,x_mm"));

    // `demae sensitivity`: lab picks that are this run's hits 10 dB weaker (thresholded at the
    // array's 40 dB and clipped at 100 dB as the lab system would) give back the scene's 62 dB
    // less 10 (the fit's 0.05 dB grid holds −10 exactly up to float sums: printed to 0.01)
    let hits = std::fs::read_to_string(out.join("hits.csv")).unwrap();
    let mut lab = String::from("event_id,sensor_id,arrival_s,amplitude_db\n");
    for line in hits.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if let Ok(a) = f[5].parse::<f64>() {
            if a - 10.0 >= 40.0 {
                lab.push_str(&format!(
                    "{},{},{},{}\n",
                    f[0],
                    f[1],
                    f[2],
                    (a - 10.0).min(100.0)
                ));
            }
        }
    }
    assert!(lab.lines().count() > 20, "{lab}");
    std::fs::write(d.join("lab.csv"), lab).unwrap();
    let o = demae()
        .arg("sensitivity")
        .arg(&out)
        .arg("--lab-picks")
        .arg(d.join("lab.csv"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        text.contains("sensitivity_db_ref_v_per_m_s = 52.00"),
        "{text}"
    );
    let o = demae()
        .arg("sensitivity")
        .arg(d.join("no-such-run"))
        .arg("--lab-picks")
        .arg(d.join("lab.csv"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no-such-run"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_scene_values_are_refused_naming_the_key_and_value() {
    let d = tmp("bad");
    let scene = small_scene(&d);
    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("friction = 0.55", "friction = -0.5");
    std::fs::write(&scene, text).unwrap();
    let o = demae()
        .args(["triaxial", scene.to_str().unwrap(), "--quiet", "--out"])
        .arg(d.join("run"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("contact.friction") && err.contains("-0.5"),
        "{err}"
    );
    assert!(
        !d.join("run").join("summary.json").exists(),
        "no partial output"
    );
    let o = demae()
        .args(["triaxial", "no/such/file.toml", "--quiet"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no/such/file.toml"));
    let o = demae()
        .args([
            "triaxial",
            "specimens/argillaceous-sandstone-table2.toml",
            "--confining-mpa=-1",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--confining-mpa"));
    // a pack cache "folder" that is a file: refused before packing, naming the flag and the path,
    // by the triaxial test and by the bench
    let file = d.join("not-a-folder");
    std::fs::write(&file, "x").unwrap();
    let good = small_scene(&tmp("bad-cache"));
    let s = good.to_str().unwrap();
    let triaxial = demae()
        .args(["triaxial", s, "--quiet", "--cache"])
        .arg(&file)
        .arg("--out")
        .arg(d.join("run2"))
        .output()
        .unwrap();
    let bench = demae()
        .args(["bench", "--scene", s, "--radius-min-mm", "1.5", "--cache"])
        .arg(&file)
        .output()
        .unwrap();
    for o in [triaxial, bench] {
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("--cache") && err.contains("not-a-folder"),
            "{err}"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn several_pressures_write_the_summary_table() {
    let d = tmp("table");
    let scene = small_scene(&d);
    let out = d.join("run");
    run_small(&d, &scene, &out, &["--confining-mpa", "0,2"]);
    let table = std::fs::read_to_string(out.join("table.csv")).unwrap();
    let rows: Vec<&str> = table.lines().collect();
    assert_eq!(rows.len(), 3, "{table}");
    assert!(rows[2].starts_with("2,"));
    // the paper's Table 1 mean for 2 MPa sits beside ours
    assert!(rows[2].contains(",20.71,20.25,0.196,"), "{}", rows[2]);
    for sub in ["cp0", "cp2"] {
        assert!(out.join(sub).join("summary.json").exists());
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("cp2/summary.json")).unwrap())
            .unwrap();
    let dev = s["test"]["confining_max_deviation_pct"]
        .as_f64()
        .expect("a membrane at 2 MPa");
    assert!(dev < 2.0, "confining stress off by {dev} %");
    assert!(out.join("table.md").exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_small_run_writes_an_mcap_that_reads_back() {
    let d = tmp("mcap");
    let scene = small_scene(&d);
    let out = d.join("run");
    run_small(&d, &scene, &out, &["--confining-mpa", "2", "--mcap"]);
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    assert!(!out.join("run.mcap.partial").exists());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let expected = s["mcap"]["messages_per_topic"].as_object().unwrap().clone();
    let mut counts = std::collections::BTreeMap::<String, u64>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        // the SDK's well-known schemas in protobuf, our dem.TestState in JSON
        if m.channel.topic == "/test/state" {
            assert_eq!(schema.encoding, "jsonschema");
            let v: serde_json::Value = serde_json::from_slice(&m.data).expect("the state is JSON");
            assert!(v.is_object());
        } else {
            assert_eq!(schema.encoding, "protobuf", "{}", m.channel.topic);
            assert_eq!(m.channel.message_encoding, "protobuf");
        }
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
    }
    for topic in [
        "/specimen/particles",
        "/specimen/cracks",
        "/specimen/platens",
        "/specimen/membrane",
        "/ae/events",
        "/ae/sensors",
        "/ae/located",
        "/test/state",
        "/log",
        "/tf",
    ] {
        assert!(
            counts.get(topic).copied().unwrap_or(0) > 0,
            "no messages on {topic}: {counts:?}"
        );
    }
    for (topic, n) in &expected {
        assert_eq!(counts.get(topic).copied(), n.as_u64(), "count on {topic}");
    }
    // one identity per event and per crack across the files: events.csv's ids are 0..n in
    // order; every event id in cracks.csv, located.csv and the MCAP events is one of them; a
    // crack's id is its row
    let col = |file: &str, name: &str| -> Vec<String> {
        let text = std::fs::read_to_string(out.join(file)).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let k = header.iter().position(|h| *h == name).unwrap();
        lines
            .map(|l| l.split(',').nth(k).unwrap().to_string())
            .collect()
    };
    let ids: Vec<u64> = col("events.csv", "id")
        .iter()
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(!ids.is_empty());
    assert!(ids.iter().enumerate().all(|(k, &id)| id == k as u64));
    let known = |v: &str| {
        v.parse::<u64>()
            .map(|id| id < ids.len() as u64)
            .unwrap_or(false)
    };
    assert!(col("cracks.csv", "event_id").iter().all(|v| known(v)));
    assert!(col("located.csv", "event_id").iter().all(|v| known(v)));
    let rows = col("cracks.csv", "id");
    assert!(rows.iter().enumerate().all(|(k, v)| *v == k.to_string()));
    let mut mcap_events = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/ae/events" {
            continue;
        }
        let v = <foxglove::messages::SceneUpdate as foxglove::Decode>::decode(&m.data[..]).unwrap();
        for e in &v.entities {
            for kv in &e.metadata {
                if kv.key == "event_id" {
                    assert!(known(&kv.value), "{kv:?}");
                    mcap_events += 1;
                }
            }
        }
    }
    assert!(mcap_events > 0);
    let _ = std::fs::remove_dir_all(&d);
}

/// A test that went wrong is an error, not a result: at σ3 = 100 MPa (ramped) the small
/// specimen's membrane is pushed through its surface spheres and turns inside out during
/// consolidation (issue 12's case). The run exits non-zero, says why, and leaves its records
/// with failed.json but no summary.json.
#[test]
fn a_consolidation_that_went_wrong_is_an_error() {
    let d = tmp("p100");
    let scene = small_scene(&d);
    let out = d.join("run");
    let o = demae()
        .arg("triaxial")
        .arg(&scene)
        .args(["--confining-mpa", "100", "--quiet", "--no-ae"])
        .arg("--out")
        .arg(&out)
        .arg("--cache")
        .arg(d.join("cache"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("σ3 = 100 MPa went wrong") && err.contains("the membrane turned inside out"),
        "{err}"
    );
    assert!(out.join("failed.json").exists() && out.join("stress_strain.csv").exists());
    assert!(!out.join("summary.json").exists());
    let f: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("failed.json")).unwrap()).unwrap();
    assert!(f["failed"].as_str().unwrap().contains("inside out"));
    assert_eq!(f["test"]["consolidation_converged"], false);
    let _ = std::fs::remove_dir_all(&d);
}

/// `--preset`: `fine` sets the timestep safety 0.5 and the platens at 5 mm/s, `balanced` 0.95,
/// 12.5 mm/s after a fast start at 40 mm/s until 0.1 % of the bonds have broken, and membrane
/// facets of 1.5 mean sphere diameters, these two a consolidation settled to a volume change of
/// 1e-5 per window at most (the scene here allows 5e-5, as the shipped one), `fast` the safety
/// 0.95, on top of the scene (the run's summary.json echoes the scene it ran); an unknown preset
/// is refused by name.
#[test]
fn presets_set_the_timestep_and_platen_speed() {
    let d = tmp("preset");
    let scene = small_scene(&d);
    let text = std::fs::read_to_string(&scene).unwrap();
    let loose = text.replace("volume_tolerance = 1e-5 ", "volume_tolerance = 5e-5 ");
    assert_ne!(loose, text);
    std::fs::write(&scene, loose).unwrap();
    for (preset, safety, speed, volume) in [
        ("fine", 0.5, 5e-3, 1e-5),
        ("balanced", 0.95, 12.5e-3, 1e-5),
        ("fast", 0.95, 20e-3, 5e-5),
    ] {
        let out = d.join(preset);
        let o = demae()
            .arg("triaxial")
            .arg(&scene)
            .args([
                "--preset",
                preset,
                "--confining-mpa",
                "0",
                "--quiet",
                "--no-ae",
            ])
            .arg("--out")
            .arg(&out)
            .arg("--cache")
            .arg(d.join("cache"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(s["scene"]["timestep_safety"], safety, "{preset}");
        assert_eq!(s["scene"]["platen_velocity"], speed, "{preset}");
        assert_eq!(s["scene"]["servo"]["volume_tolerance"], volume, "{preset}");
        let sc = &s["scene"];
        if preset == "balanced" {
            assert_eq!(sc["fast_start"]["velocity"], 0.04);
            assert_eq!(sc["fast_start"]["until_broken"], 1e-3);
            // 1.5 mean diameters, R_min·(1 + ratio), in the preset's order of operations
            let (rmin, ratio) = (sc["rmin"].as_f64().unwrap(), sc["ratio"].as_f64().unwrap());
            assert_eq!(
                sc["membrane_facet"].as_f64().unwrap(),
                1.5 * rmin * (1.0 + ratio)
            );
        } else {
            assert!(sc.get("fast_start").is_none(), "{preset}");
            assert!(sc["membrane_facet"].is_null(), "{preset}");
        }
    }
    let o = demae()
        .arg("triaxial")
        .arg(&scene)
        .args(["--preset", "turbo"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("turbo"));
}
