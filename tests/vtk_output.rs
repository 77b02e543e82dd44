//! The ParaView files (`--vtk`) of a small confined run, read back with `vtkio`'s reader against
//! the run's own results: a frame every N records and at the last record, the collections naming
//! exactly the frame files there are at the records' times, the spheres' count, ids and radii
//! those of the specimen, the displacements the points' moves from the specimen as built, the
//! broken bonds the bonded fractions imply twice the cracks, the cracks those of cracks.csv with
//! their AE events, the membrane triangles; a stopped test resumed to the same files; errors that
//! name the file, the key or the flag.
mod common;
use demae::output::vtk::{frame_file, frame_index, COLLECTION, FOLDER, PARTS};
use demae::run::{run_triaxial, RunEvent, RunOptions, RunResults};
use demae::scene::{Scene, VtkSettings};
use demae::units::Stress;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use vtkio::model::{Attribute, CellType, DataSet, IOBuffer, UnstructuredGridPiece, Vtk};

const SCENE: &str = "specimens/argillaceous-sandstone-table2.toml";
const EVERY: u64 = 4;

/// φ24×40 mm, R_min 1.5 mm (~250 spheres), a record every 20 steps, σ3 = 2 MPa, the AE model
/// without the sensor layer, a ParaView frame every `EVERY` records.
fn small_scene() -> Scene {
    let t = common::small_specimen_text().replace("record_every = 50", "record_every = 20");
    let mut s = Scene::from_toml(&t, SCENE).unwrap();
    s.confining = vec![Stress::from_mpa(2.0)];
    s.sensors = None;
    s.output.plots = false;
    s.output.vtk = Some(VtkSettings { every: EVERY });
    s
}

fn fresh(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("vtk-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn options(out: &Path) -> RunOptions {
    RunOptions {
        out: Some(out.to_path_buf()),
        cache: Some(Path::new(env!("CARGO_TARGET_TMPDIR")).join("vtk-cache")),
        ..Default::default()
    }
}

/// The `(timestep, part, file)` entries of a collection.
fn collection(path: &Path) -> Vec<(f64, usize, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let attr = |line: &str, key: &str| -> String {
        let from = line.find(&format!("{key}=\"")).unwrap() + key.len() + 2;
        line[from..].split('"').next().unwrap().to_string()
    };
    text.lines()
        .filter(|l| l.trim_start().starts_with("<DataSet "))
        .map(|l| {
            (
                attr(l, "timestep").parse().unwrap(),
                attr(l, "part").parse().unwrap(),
                attr(l, "file"),
            )
        })
        .collect()
}

fn piece(path: &Path) -> UnstructuredGridPiece {
    let vtk = Vtk::import(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    match vtk.data {
        DataSet::UnstructuredGrid { pieces, .. } => {
            assert_eq!(pieces.len(), 1);
            pieces
                .into_iter()
                .next()
                .unwrap()
                .into_loaded_piece_data(None)
                .unwrap()
        }
        other => panic!("{}: not an unstructured grid: {other:?}", path.display()),
    }
}

fn point_array<'a>(p: &'a UnstructuredGridPiece, name: &str) -> &'a IOBuffer {
    p.data
        .point
        .iter()
        .find_map(|a| match a {
            Attribute::DataArray(d) if d.name == name => Some(&d.data),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no point array {name}"))
}

fn f64s(b: &IOBuffer) -> Vec<f64> {
    match b {
        IOBuffer::F64(v) => v.clone(),
        IOBuffer::F32(v) => v.iter().map(|&x| x as f64).collect(),
        other => panic!("not floats: {:?}", other.scalar_type()),
    }
}

/// The frame times a run of `records` records must have: the records 1, 1 + EVERY, … and the last.
fn expected_times(r: &RunResults) -> Vec<f64> {
    let records = &r.tests[0].output.records;
    let mut t: Vec<f64> = records
        .iter()
        .step_by(EVERY as usize)
        .map(|r| r.time_s)
        .collect();
    if !(records.len() - 1).is_multiple_of(EVERY as usize) {
        t.push(records.last().unwrap().time_s);
    }
    t
}

/// The error of a run that must fail.
fn failure(scene: &Scene, o: &RunOptions) -> String {
    match run_triaxial(scene, o) {
        Ok(_) => panic!("the run succeeded"),
        Err(e) => e.to_string(),
    }
}

/// Every file of a folder, by name, with its bytes.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| {
            (
                e.file_name().to_string_lossy().to_string(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn a_run_writes_frames_that_read_back_as_the_run() {
    let out = fresh("run");
    let r = run_triaxial(&small_scene(), &options(&out)).unwrap();
    let t = &r.tests[0];
    let dir = out.join(FOLDER);
    let times = expected_times(&r);
    assert!(times.len() >= 5, "{} frames", times.len());
    assert_eq!(t.vtk.as_ref().unwrap().frames, times.len());

    // the collection names exactly the frame files in the folder, three per frame, at the
    // records' times; each kind's own collection names its files
    let all = collection(&dir.join(COLLECTION));
    assert_eq!(all.len(), 3 * times.len());
    let named: BTreeSet<String> = all.iter().map(|e| e.2.clone()).collect();
    let there: BTreeSet<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| frame_index(n).is_some())
        .collect();
    assert_eq!(named, there);
    for (k, (time, part, file)) in all.iter().enumerate() {
        let (frame, p) = (k / 3, k % 3);
        assert_eq!(*part, p);
        assert_eq!(*file, frame_file(PARTS[p], frame));
        assert!((time - times[frame]).abs() <= 1e-9 * times[frame], "{time}");
    }
    for (p, part) in PARTS.iter().enumerate() {
        let one = collection(&dir.join(format!("{part}.pvd")));
        let want: Vec<String> = all
            .iter()
            .filter(|e| e.1 == p)
            .map(|e| e.2.clone())
            .collect();
        assert_eq!(one.iter().map(|e| e.2.clone()).collect::<Vec<_>>(), want);
    }

    // the last frame: the specimen's spheres, its radii exactly, ids in order, displacements the
    // points' moves from the specimen as built (f32)
    let last = times.len() - 1;
    let sp = &r.specimen.particles;
    let n = sp.len();
    let parts = piece(&dir.join(frame_file("particles", last)));
    assert_eq!(parts.num_points(), n);
    assert_eq!(parts.cells.types, vec![CellType::Vertex; n]);
    assert_eq!(
        point_array(&parts, "radius"),
        &IOBuffer::F64(sp.radius.clone())
    );
    assert_eq!(
        point_array(&parts, "id"),
        &IOBuffer::U32((0..n as u32).collect())
    );
    let pos = f64s(&parts.points);
    let disp = f64s(point_array(&parts, "displacement"));
    let mut moved = 0.0f64;
    for i in 0..n {
        for k in 0..3 {
            let d = pos[3 * i + k] - sp.pos[i][k];
            assert!((disp[3 * i + k] - d).abs() <= 1e-7 * d.abs() + 1e-12);
            moved = moved.max(d.abs());
        }
    }
    assert!(moved > 1e-6, "the spheres moved {moved} m");
    assert_eq!(f64s(point_array(&parts, "velocity")).len(), 3 * n);

    // the bonded fractions imply two broken bond ends per crack
    let mut bonds = vec![0u32; n];
    for b in &r.specimen.bonds {
        bonds[b.i as usize] += 1;
        bonds[b.j as usize] += 1;
    }
    let fraction = f64s(point_array(&parts, "bonded_fraction"));
    let broken_ends: f64 = (0..n).map(|i| bonds[i] as f64 * (1.0 - fraction[i])).sum();
    let cracks = &t.output.cracks;
    assert!(!cracks.is_empty());
    assert!(
        (broken_ends - 2.0 * cracks.len() as f64).abs() < 0.01,
        "{broken_ends}"
    );

    // the last frame's cracks are cracks.csv's rows, with their AE events
    let c = piece(&dir.join(frame_file("cracks", last)));
    let csv = std::fs::read_to_string(out.join("cracks.csv")).unwrap();
    assert_eq!(c.num_points(), csv.lines().count() - 1);
    assert_eq!(c.num_points(), cracks.len());
    let events = &t.ae.as_ref().unwrap().catalogue.crack_event;
    let want: Vec<i32> = events.iter().map(|&e| e as i32).collect();
    assert_eq!(point_array(&c, "event_id"), &IOBuffer::I32(want));
    let kinds: Vec<u8> = cracks
        .iter()
        .map(|r| (r.crack.kind == demae::engine::CrackKind::Shear) as u8)
        .collect();
    assert!(kinds.contains(&0) && kinds.contains(&1));
    assert_eq!(point_array(&c, "type"), &IOBuffer::U8(kinds));
    let time: Vec<f64> = cracks.iter().map(|r| r.crack.time).collect();
    assert_eq!(point_array(&c, "time"), &IOBuffer::F64(time));
    let cp: Vec<f64> = cracks
        .iter()
        .flat_map(|r| [r.crack.position.x, r.crack.position.y, r.crack.position.z])
        .collect();
    assert_eq!(c.points, IOBuffer::F64(cp));

    // the first frame: the cracks up to the first record only
    let first = piece(&dir.join(frame_file("cracks", 0)));
    let rec0 = &t.output.records[0];
    assert_eq!(first.num_points(), rec0.tensile_cracks + rec0.shear_cracks);

    // the membrane: triangles on its nodes
    let m = piece(&dir.join(frame_file("membrane", last)));
    assert!(m.num_points() > 100);
    assert!(m.cells.types.iter().all(|&t| t == CellType::Triangle));
    let (conn, _) = m.cells.cell_verts.clone().into_xml();
    assert_eq!(conn.len(), 3 * m.cells.types.len());
    assert!(conn.iter().all(|&v| (v as usize) < m.num_points()));
}

#[test]
fn an_unconfined_test_has_no_membrane_files() {
    let out = fresh("unconfined");
    // a confined test's files first: the unconfined one replaces them all
    run_triaxial(&small_scene(), &options(&out)).unwrap();
    let mut scene = small_scene();
    scene.confining = vec![Stress::from_mpa(0.0)];
    let r = run_triaxial(&scene, &options(&out)).unwrap();
    let dir = out.join(FOLDER);
    let frames = expected_times(&r).len();
    let all = collection(&dir.join(COLLECTION));
    assert_eq!(all.len(), 2 * frames);
    assert!(all.iter().all(|e| e.1 < 2));
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    let mut want: Vec<String> = (0..frames)
        .flat_map(|i| [frame_file("particles", i), frame_file("cracks", i)])
        .chain(["cracks.pvd", "particles.pvd", COLLECTION].map(String::from))
        .collect();
    want.sort();
    assert_eq!(names, want);
    let last = piece(&dir.join(frame_file("particles", frames - 1)));
    assert_eq!(last.num_points(), r.specimen.particles.len());
}

#[test]
fn a_stopped_test_resumes_to_the_same_files() {
    let reference = fresh("reference");
    run_triaxial(&small_scene(), &options(&reference)).unwrap();
    let want = files(&reference.join(FOLDER));

    // stopped at its second progress report of the loading stage (record 40), as by SIGTERM
    let out = fresh("stopped");
    let mut o = options(&out);
    stop_after_reports(&mut o, 1);
    let err = failure(&small_scene(), &o);
    assert!(err.contains("interrupted"), "{err}");
    let partial = collection(&out.join(FOLDER).join(COLLECTION));
    let frames = collection(&reference.join(FOLDER).join(COLLECTION)).len() / 3;
    assert!(partial.len() / 3 < frames - 2, "the stop came too late");
    for (_, _, f) in &partial {
        assert!(out.join(FOLDER).join(f).is_file(), "{f}");
    }

    assert!(resume(&out), "the test went on from its checkpoint");
    assert!(files(&out.join(FOLDER)) == want, "resumed files differ");

    // a frame the stopped test had written is gone: the test runs from its start instead
    let out = fresh("stopped-lost");
    let mut o = options(&out);
    stop_after_reports(&mut o, 0);
    failure(&small_scene(), &o);
    std::fs::remove_file(out.join(FOLDER).join(frame_file("particles", 1))).unwrap();
    assert!(!resume(&out), "the test ran from its start");
    assert!(
        files(&out.join(FOLDER)) == want,
        "files after a run from the start differ"
    );
}

/// Resume the run in `out`; whether its test went on from a checkpoint.
fn resume(out: &Path) -> bool {
    let resumed = Arc::new(AtomicUsize::new(0));
    let r = resumed.clone();
    let mut o = options(out);
    o.resume = true;
    o.on_event = Some(Arc::new(move |ev: &RunEvent| {
        if let RunEvent::Resumed { .. } = ev {
            r.fetch_add(1, Ordering::Relaxed);
        }
    }));
    run_triaxial(&small_scene(), &o).unwrap();
    resumed.load(Ordering::Relaxed) == 1
}

/// Make `o` stop its test at the loading stage's progress report number `k` (0 = the first).
fn stop_after_reports(o: &mut RunOptions, k: usize) {
    let stop = Arc::new(AtomicUsize::new(0));
    let reports = Arc::new(AtomicUsize::new(0));
    let s = stop.clone();
    o.stop = Some(stop);
    o.on_event = Some(Arc::new(move |ev: &RunEvent| {
        if let RunEvent::Progress {
            stage: "loading", ..
        } = ev
        {
            if reports.fetch_add(1, Ordering::Relaxed) == k {
                s.store(15, Ordering::Relaxed);
            }
        }
    }));
}

#[test]
fn a_frame_that_cannot_be_written_stops_the_run_naming_it() {
    // a folder where frame 2's temporary file goes: frames 0 and 1 are written, then the error
    let out = fresh("unwritable");
    let vtk = out.join(FOLDER);
    std::fs::create_dir_all(vtk.join("particles_0002.vtu.tmp")).unwrap();
    let msg = failure(&small_scene(), &options(&out));
    assert!(msg.contains("particles_0002.vtu"), "{msg}");
    assert_eq!(collection(&vtk.join(COLLECTION)).len(), 2 * 3);
    assert!(!out.join("summary.json").exists());

    // the folder itself cannot be made: a file is in its place
    let out = fresh("not-a-folder");
    std::fs::write(out.join(FOLDER), "in the way").unwrap();
    let msg = failure(&small_scene(), &options(&out));
    assert!(
        msg.contains(&out.join(FOLDER).display().to_string()),
        "{msg}"
    );

    // no output folder at all
    let msg = failure(&small_scene(), &RunOptions::default());
    assert!(msg.contains("[output] vtk"), "{msg}");
}

#[test]
fn bad_settings_are_refused_naming_the_key_or_flag() {
    let t = std::fs::read_to_string(SCENE)
        .unwrap()
        .replace("vtk_every = 5", "vtk_every = 0");
    let msg = Scene::from_toml(&t, SCENE).unwrap_err().to_string();
    assert!(
        msg.contains("output.vtk_every") && msg.contains('0'),
        "{msg}"
    );
    let t = std::fs::read_to_string(SCENE)
        .unwrap()
        .replace("vtk = false", "vtk = \"yes\"");
    let msg = Scene::from_toml(&t, SCENE).unwrap_err().to_string();
    assert!(msg.contains("vtk"), "{msg}");
    let scene = Scene::from_toml(&std::fs::read_to_string(SCENE).unwrap(), SCENE).unwrap();
    assert_eq!(scene.output.vtk, None);

    let out = fresh("cli");
    for (value, says) in [
        ("0", "--vtk-every = 0"),
        ("-3", "--vtk-every"),
        ("x", "--vtk-every"),
    ] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_demae"))
            .args([
                "triaxial",
                SCENE,
                "--quiet",
                &format!("--vtk-every={value}"),
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            o.status.code(),
            Some(if value == "0" { 1 } else { 2 }),
            "{err}"
        );
        assert!(err.contains(says), "{value}: {err}");
    }
}
