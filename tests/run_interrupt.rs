//! Runs that survive interruption: SIGTERM stops a test at the next step and writes what it has
//! (exit 143, `"interrupted": true`), SIGKILL leaves the streamed CSV files readable up to their
//! last flush, and a run folder holding another run's outputs is refused without `--force`.
//! (CI also reads the partial files of a real run with the Python `mcap` and `csv` readers.)
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("demae-int-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small, slow scene: φ24×40 mm, R_min 1.5 mm (~250 spheres), platens at 1 mm/s (a test of
/// some tens of thousands of steps), a record every 10 steps.
fn slow_scene(dir: &Path, velocity_mm_s: &str) -> PathBuf {
    let root = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!(
        "{root}/specimens/argillaceous-sandstone-table2.toml"
    ))
    .unwrap()
    .replace("diameter_mm = 50.0", "diameter_mm = 24.0")
    .replace("height_mm = 100.0", "height_mm = 40.0")
    .replace("radius_min_mm = 1.0 ", "radius_min_mm = 1.5 ")
    .replace("record_every = 50", "record_every = 10")
    .replace(
        "platen_velocity_mm_s = 20.0",
        &format!("platen_velocity_mm_s = {velocity_mm_s}"),
    )
    .replace(
        "results_csv = \"argillaceous-sandstone.lab.csv\"",
        &format!("results_csv = \"{root}/specimens/argillaceous-sandstone.lab.csv\""),
    )
    .replace(
        "array = \"../sensors/paper-six.toml\"",
        &format!("array = \"{root}/sensors/paper-six.toml\""),
    );
    assert!(text.contains(&format!("platen_velocity_mm_s = {velocity_mm_s}")));
    let p = dir.join(format!("slow-{velocity_mm_s}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn start(scene: &Path, out: &Path, cache: &Path, extra: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_demae"))
        .arg("triaxial")
        .arg(scene)
        .args(["--quiet", "--out"])
        .arg(out)
        .arg("--cache")
        .arg(cache)
        .args(extra)
        .spawn()
        .unwrap()
}

/// Data rows of a streamed stress_strain.csv (0 if it is not there yet).
fn rows(out: &Path) -> usize {
    std::fs::read_to_string(out.join("stress_strain.csv"))
        .map_or(0, |t| t.lines().count().saturating_sub(1))
}

/// Wait until the streamed file has `n` rows (the loading stage is under way and streamed).
fn wait_rows(child: &mut Child, out: &Path, n: usize) {
    let t0 = Instant::now();
    while rows(out) < n {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it was interrupted"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "no rows streamed in 10 minutes"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn signal(child: &Child, sig: &str) {
    let st = Command::new("kill")
        .arg(sig)
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(st.success());
}

/// Every line of a CSV file has the header's number of fields, and the numbers parse.
fn check_csv(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let n = lines.next().unwrap().split(',').count();
    let mut k = 0;
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f.len(), n, "{}: a broken row: {l}", path.display());
        assert!(f[1].parse::<f64>().is_ok(), "{l}");
        k += 1;
    }
    k
}

/// SIGTERM in the loading stage: exit 143, every file written, the summary says interrupted
/// (stage and step), the stress–strain file holds at least the rows streamed before the signal.
#[test]
fn sigterm_stops_gracefully_and_writes_everything() {
    let d = tmp("term");
    let scene = slow_scene(&d, "1.0");
    let out = d.join("run");
    let mut child = start(&scene, &out, &d.join("cache"), &[]);
    wait_rows(&mut child, &out, 30);
    let seen = rows(&out);
    signal(&child, "-TERM");
    let st = child.wait().unwrap();
    assert_eq!(st.code(), Some(143), "exit status {st:?}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["interrupted"], true);
    assert_eq!(s["interrupted_stage"], "loading");
    assert_eq!(s["test"]["stop_reason"], "interrupted");
    assert!(s["interrupted_at_step"].as_u64().unwrap() > 0);
    for f in [
        "stress_strain.csv",
        "cracks.csv",
        "events.csv",
        "hits.csv",
        "located.csv",
        "stress_strain.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    assert!(check_csv(&out.join("stress_strain.csv")) >= seen);
    check_csv(&out.join("cracks.csv"));
}

/// SIGKILL (no chance to write anything at the end): the streamed files are readable, row by
/// row, up to their last flush (at most 2 s old), and there is no summary.json.
#[test]
fn sigkill_leaves_readable_streamed_files() {
    let d = tmp("kill");
    let scene = slow_scene(&d, "1.0");
    let out = d.join("run");
    let mut child = start(&scene, &out, &d.join("cache"), &[]);
    wait_rows(&mut child, &out, 30);
    signal(&child, "-KILL");
    let st = child.wait().unwrap();
    assert_eq!(st.code(), None, "killed by a signal");
    assert!(check_csv(&out.join("stress_strain.csv")) >= 30);
    check_csv(&out.join("cracks.csv"));
    assert!(!out.join("summary.json").exists());
}

/// No silent mixing: another scene into a folder with outputs is refused (naming --force), the
/// same scene again is not, and --force replaces.
#[test]
fn a_folder_with_another_runs_outputs_is_refused() {
    let d = tmp("mix");
    let a = slow_scene(&d, "40.0");
    let b = slow_scene(&d, "50.0");
    let out = d.join("run");
    let cache = d.join("cache");
    assert!(start(&a, &out, &cache, &[]).wait().unwrap().success());
    assert!(
        start(&a, &out, &cache, &[]).wait().unwrap().success(),
        "the same run again"
    );
    let o = Command::new(env!("CARGO_BIN_EXE_demae"))
        .arg("triaxial")
        .arg(&b)
        .args(["--quiet", "--out"])
        .arg(&out)
        .arg("--cache")
        .arg(&cache)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--force") && err.contains("another run"),
        "{err}"
    );
    assert!(start(&b, &out, &cache, &["--force"])
        .wait()
        .unwrap()
        .success());
}

/// `summary.json` without what depends on the machine (wall times).
fn summary_without_times(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v["test"]["wall_time_s"] = serde_json::Value::Null;
    // where the time went: wall times too (a resumed test counts from where it resumed)
    v["test"]["time_spent"] = serde_json::Value::Null;
    if v.get("ae").is_some() {
        v["ae"]["wall_time_fraction"] = serde_json::Value::Null;
    }
    if v.get("pack").is_some() {
        v["pack"]["wall_time_s"] = serde_json::Value::Null;
    }
    v
}

/// A two-pressure run stopped by SIGTERM during its second test and resumed (`--resume`) gives
/// the outputs of an uninterrupted run: the first test is kept (not run again), the second goes
/// on from the checkpoint the stop wrote (and removes it when it has finished), and every CSV
/// file and the table are byte-identical, the summaries equal but for wall times.
#[test]
fn an_interrupted_run_resumes_to_the_same_outputs() {
    let d = tmp("resume");
    let scene = slow_scene(&d, "5.0");
    let cache = d.join("cache");
    let two = ["--confining-mpa", "1,2"];
    let reference = d.join("reference");
    assert!(start(&scene, &reference, &cache, &two)
        .wait()
        .unwrap()
        .success());

    let out = d.join("run");
    let mut child = start(&scene, &out, &cache, &two);
    wait_rows(&mut child, &out.join("cp2"), 5);
    let first = std::fs::metadata(out.join("cp1/summary.json"))
        .unwrap()
        .modified()
        .unwrap();
    signal(&child, "-TERM");
    assert_eq!(child.wait().unwrap().code(), Some(143));
    assert_eq!(
        summary_without_times(&out.join("cp2/summary.json"))["interrupted"],
        true
    );
    assert!(
        out.join("cp2/checkpoint.bin").exists(),
        "a graceful stop writes a checkpoint"
    );

    let st = Command::new(env!("CARGO_BIN_EXE_demae"))
        .arg("triaxial")
        .arg(&scene)
        .args(two)
        .args(["--quiet", "--resume"])
        .arg(&out)
        .arg("--cache")
        .arg(&cache)
        .status()
        .unwrap();
    assert!(st.success());
    let again = std::fs::metadata(out.join("cp1/summary.json"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(first, again, "the finished test was kept, not run again");
    assert!(!out.join("cp2/checkpoint.bin").exists());
    for p in ["cp1", "cp2"] {
        for f in [
            "stress_strain.csv",
            "cracks.csv",
            "events.csv",
            "hits.csv",
            "located.csv",
        ] {
            let a = std::fs::read(reference.join(p).join(f)).unwrap();
            let b = std::fs::read(out.join(p).join(f)).unwrap();
            assert!(a == b, "{p}/{f} differs from the uninterrupted run's");
        }
        assert_eq!(
            summary_without_times(&reference.join(p).join("summary.json")),
            summary_without_times(&out.join(p).join("summary.json")),
            "{p}/summary.json"
        );
    }
    assert_eq!(
        std::fs::read(reference.join("table.csv")).unwrap(),
        std::fs::read(out.join("table.csv")).unwrap()
    );

    // resuming with another scene is refused
    let other = slow_scene(&d, "6.0");
    let o = Command::new(env!("CARGO_BIN_EXE_demae"))
        .arg("triaxial")
        .arg(&other)
        .args(two)
        .args(["--quiet", "--resume"])
        .arg(&out)
        .arg("--cache")
        .arg(&cache)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another scene"));
}

/// The CSV files a test writes, and its summary without wall times, are those of `reference`.
fn same_outputs(reference: &Path, out: &Path) {
    for f in [
        "stress_strain.csv",
        "cracks.csv",
        "events.csv",
        "hits.csv",
        "located.csv",
    ] {
        let a = std::fs::read(reference.join(f)).unwrap();
        let b = std::fs::read(out.join(f)).unwrap();
        assert!(a == b, "{f} differs from the uninterrupted run's");
    }
    assert_eq!(
        summary_without_times(&reference.join("summary.json")),
        summary_without_times(&out.join("summary.json")),
    );
}

fn resume(scene: &Path, out: &Path, cache: &Path) -> std::process::ExitStatus {
    Command::new(env!("CARGO_BIN_EXE_demae"))
        .arg("triaxial")
        .arg(scene)
        .args(["--quiet", "--resume"])
        .arg(out)
        .arg("--cache")
        .arg(cache)
        .status()
        .unwrap()
}

/// SIGKILL half way through loading, with periodic checkpoints (`--checkpoint-every-min 0.001`:
/// every 60 ms, so that several are written before the kill): `--resume` goes on from the last
/// one (the streamed files cut back to where they stood then) and every output is
/// byte-identical to an uninterrupted run's, the summary equal but for wall times; the
/// checkpoints themselves change nothing (the uninterrupted run writes none).
#[test]
fn a_killed_test_resumes_from_its_last_checkpoint() {
    let d = tmp("ckpt-kill");
    let scene = slow_scene(&d, "5.0");
    let cache = d.join("cache");
    let reference = d.join("reference");
    assert!(start(&scene, &reference, &cache, &[])
        .wait()
        .unwrap()
        .success());
    let total = rows(&reference);
    assert!(total > 20, "{total} records");
    let out = d.join("run");
    let mut child = start(&scene, &out, &cache, &["--checkpoint-every-min", "0.001"]);
    wait_rows(&mut child, &out, total / 2);
    signal(&child, "-KILL");
    assert_eq!(child.wait().unwrap().code(), None);
    assert!(out.join("checkpoint.bin").exists());
    assert!(!out.join("summary.json").exists());
    assert!(resume(&scene, &out, &cache).success());
    same_outputs(&reference, &out);
    assert!(!out.join("checkpoint.bin").exists());
}

/// SIGTERM during consolidation (a scene whose servo holds for 3,000 steps, so that it lasts):
/// exit 143, the summary says the stage, nothing is lost (no record yet: the figures are NaN, no
/// panic), and `--resume` goes on from the checkpoint of the stop to the outputs of an
/// uninterrupted run. A truncated checkpoint is refused, naming the reason.
#[test]
fn a_test_stopped_in_consolidation_resumes_to_the_same_outputs() {
    let d = tmp("ckpt-consol");
    let text = std::fs::read_to_string(slow_scene(&d, "20.0"))
        .unwrap()
        .replace("hold_steps = 200 ", "hold_steps = 3000 ");
    assert!(text.contains("hold_steps = 3000 "));
    let scene = d.join("long-consolidation.toml");
    std::fs::write(&scene, text).unwrap();
    let cache = d.join("cache");
    let reference = d.join("reference");
    assert!(start(&scene, &reference, &cache, &[])
        .wait()
        .unwrap()
        .success());
    let out = d.join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_demae"))
        .arg("triaxial")
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .arg("--cache")
        .arg(&cache)
        .args(["--checkpoint-every-min", "0.0005"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
    loop {
        let l = lines.next().expect("the run ended").unwrap();
        assert!(
            !l.contains("checkpoint written (loading"),
            "consolidation ended before its first checkpoint"
        );
        if l.contains("checkpoint written (consolidation") {
            break;
        }
    }
    signal(&child, "-TERM");
    lines.for_each(drop);
    assert_eq!(child.wait().unwrap().code(), Some(143));
    let s = summary_without_times(&out.join("summary.json"));
    assert_eq!(s["interrupted"], true);
    assert_eq!(s["interrupted_stage"], "consolidation");
    assert!(out.join("checkpoint.bin").exists());

    // a truncated checkpoint: refused with the reason, and nothing is run
    let good = std::fs::read(out.join("checkpoint.bin")).unwrap();
    std::fs::write(out.join("checkpoint.bin"), &good[..good.len() / 2]).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_demae"))
        .arg("triaxial")
        .arg(&scene)
        .args(["--quiet", "--resume"])
        .arg(&out)
        .arg("--cache")
        .arg(&cache)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("checkpoint") && err.contains("unreadable"),
        "{err}"
    );
    std::fs::write(out.join("checkpoint.bin"), &good).unwrap();

    assert!(resume(&scene, &out, &cache).success());
    same_outputs(&reference, &out);
}

/// A full disk and an unwritable folder are clear errors. The disk: the checkpoint's temporary
/// file is a link to /dev/full, where every write fails with ENOSPC, as on a full disk: the run
/// stops at once with exit 1 and an error that names the file and the cause (no panic, no
/// summary.json; the streamed files keep what was written). The folder: an --out below a file.
#[test]
fn a_full_disk_and_an_unwritable_folder_are_clear_errors() {
    let d = tmp("full");
    let scene = slow_scene(&d, "5.0");
    let out = d.join("run");
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink("/dev/full", out.join("checkpoint.bin.tmp")).unwrap();
    let run = |out: &Path| {
        Command::new(env!("CARGO_BIN_EXE_demae"))
            .arg("triaxial")
            .arg(&scene)
            .args(["--quiet", "--out"])
            .arg(out)
            .arg("--cache")
            .arg(d.join("cache"))
            .args(["--checkpoint-every-min", "0.0005"])
            .output()
            .unwrap()
    };
    let o = run(&out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("checkpoint.bin.tmp") && err.contains("No space left on device"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.join("summary.json").exists());
    check_csv(&out.join("stress_strain.csv"));

    let o = run(&scene.join("run"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot create run folder"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}
