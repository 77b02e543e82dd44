//! The calibration: the trust-region Newton core on a synthetic model with a known answer (no DEM),
//! `apply` on a scene, and on a tiny DEM scene: resume without re-running, emit → run → collect
//! giving the rows an in-process calibration gives, the calibrated scene reading back with the
//! input's comments.
mod common;
use demae::calibrate::{
    apply, design, driver, solve, Method, Params, Point, Residuals, Start, Tolerances, Vector, M,
};
use demae::scene::Scene;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A synthetic response of the six parameters (E_c, σ̄c, c̄/σ̄c, φ̄, κ, μ): linear in places,
/// mildly nonlinear (powers, products, logarithms) in others, with a root at X_STAR (six
/// parameters, six stepped residuals: E level, q level, slope, ratio level, ratio trend, ν level);
/// residual 0 is exactly proportional to x₀ (like E to the modulus), and depends on κ as E does.
const X_STAR: Vector = [20.0, 10.0, 2.0, 30.0, 3.0, 0.8];
fn model(x: &Vector) -> Residuals {
    let r = [
        x[0] / 20.0 * (1.0 - 0.1 * (x[4] / 3.0 - 1.0)) - 1.0,
        (x[1] / 10.0).powf(1.1) * (1.0 + 0.2 * (x[3] - 30.0) / 30.0) - 1.0
            + 0.05 * (x[0] / 20.0 - 1.0),
        (x[3] / 30.0) * (1.0 + 0.1 * (x[2] / 2.0 - 1.0)) * (x[5] / 0.8).sqrt() - 1.0,
        (x[2] / 2.0).ln() - 0.3 * (x[1] / 10.0).ln() - 0.2 * (x[5] / 0.8).ln(),
        0.5 * (x[3] / 30.0 - 1.0) - 0.3 * (x[5] / 0.8).ln(),
        0.05 * (x[4] / 3.0).ln(),
    ];
    // the checked-only entries, as the worst per-pressure values would be: a line's level and
    // slope errors combined, E's, the ratios at the two ends of the trend, and ν's
    let worst_q = (r[1].abs() + 0.5 * r[2].abs()).max(r[1].abs());
    let half = 0.5 * r[4].abs();
    [
        r[0],
        r[1],
        r[2],
        r[3],
        r[4],
        r[5],
        worst_q,
        r[0].abs(),
        r[3] - half,
        r[3] + half,
        r[5].abs(),
    ]
}

/// A residual vector, zero but for the given entries.
fn res(entries: &[(usize, f64)]) -> Residuals {
    let mut r = [0.0; M];
    for &(i, v) in entries {
        r[i] = v;
    }
    r
}

/// The length of the step a → b in design perturbations (as the trust radius measures it).
fn scaled_length(a: &Vector, b: &Vector, m: &Method) -> f64 {
    (0..6)
        .map(|k| {
            let s = if m.absolute[k] {
                m.perturbation[k]
            } else {
                a[k] * m.perturbation[k]
            };
            ((b[k] - a[k]) / s).powi(2)
        })
        .sum::<f64>()
        .sqrt()
}

#[test]
fn newton_on_the_refitted_surface_finds_a_root_of_a_synthetic_model() {
    assert!(model(&X_STAR).iter().all(|r| r.abs() < 1e-12));
    let x0 = [14.4, 14.7, 0.63, 5.0, 2.5, 0.55];
    let m = Method {
        max_iterations: 12,
        ..Default::default()
    };
    let mut evaluations = 0;
    let out = solve(&x0, &m, None, |pts: &[Point]| {
        evaluations += pts.len();
        Ok(Some(pts.iter().map(|p| model(&p.x)).collect()))
    })
    .unwrap();
    assert!(out.converged, "not converged: {:#?}", out.iterates);
    let last = out.iterates.last().unwrap();
    assert!(last.iteration <= 10, "{} steps", last.iteration);
    assert!(m.tolerances.met(&last.r));
    assert_eq!(last.r, model(&last.x));
    assert_eq!(evaluations, 7 + last.iteration);
    // every step stays in the bounds and changes a positive parameter by at most ×2, φ̄ by ≤ 15°,
    // and is at most the largest trust radius long from the best point before it (1e-9: the
    // radius scales a vector, rounding aside exactly)
    let tol = Tolerances::default();
    for (i, w) in out.iterates.windows(2).enumerate() {
        let (a, b) = (&w[0].x, &w[1].x);
        let from = out.iterates[..=i]
            .iter()
            .min_by(|p, q| tol.scaled_norm(&p.r).total_cmp(&tol.scaled_norm(&q.r)))
            .unwrap();
        assert!(scaled_length(&from.x, b, &m) <= m.trust.1 + 1e-9);
        for k in [0, 1, 2, 4, 5] {
            assert!(b[k] <= 2.0 * a[k] + 1e-12 && b[k] >= a[k] / 2.0 - 1e-12);
        }
        assert!((b[3] - a[3]).abs() <= 15.0 + 1e-12 && (0.0..=60.0).contains(&b[3]));
        assert!((0.3..=5.0).contains(&b[2]));
    }
    // the same from a given Jacobian (`--start`): no design, one evaluation per step
    let start = Start {
        x0,
        jacobian: out.jacobian.unwrap(),
        points: Vec::new(),
    };
    let mut evaluations = 0;
    let again = solve(&x0, &m, Some(&start), |pts: &[Point]| {
        evaluations += pts.len();
        Ok(Some(pts.iter().map(|p| model(&p.x)).collect()))
    })
    .unwrap();
    assert!(again.converged, "{:#?}", again.iterates);
    assert_eq!(evaluations, 1 + again.iterates.last().unwrap().iteration);
}

/// A step that makes things worse is not taken: the next one starts from the best point.
#[test]
fn a_worse_step_is_not_taken() {
    let x0 = [14.4, 14.7, 0.63, 5.0, 2.5, 0.55];
    let m = Method {
        max_iterations: 3,
        ..Default::default()
    };
    let mut calls = 0;
    // the design sees the smooth model; the first step is answered with a far worse residual
    let out = solve(&x0, &m, None, |pts: &[Point]| {
        calls += 1;
        Ok(Some(
            pts.iter()
                .map(|p| if calls == 2 { [5.0; M] } else { model(&p.x) })
                .collect(),
        ))
    })
    .unwrap();
    let it = &out.iterates;
    assert_eq!(it[1].r, [5.0; M]);
    // step 2 was taken from x₀, not from the bad point: it differs from x₀ by at most one
    // clamped step (×2 / ±15°), which it would not from it[1] in general, and it is not it[1]
    assert_ne!(it[2].x, it[1].x);
    for k in [0, 1, 2, 4, 5] {
        assert!(it[2].x[k] <= 2.0 * x0[k] + 1e-12 && it[2].x[k] >= x0[k] / 2.0 - 1e-12);
    }
    assert!((it[2].x[3] - x0[3]).abs() <= 15.0 + 1e-12);
    let tol = Tolerances::default();
    assert!(tol.scaled_norm(&it[2].r) < tol.scaled_norm(&it[1].r));
}

#[test]
fn an_evaluator_without_results_leaves_the_iteration_pending() {
    let x0 = [14.4, 14.7, 0.63, 5.0, 2.5, 0.55];
    let m = Method::default();
    let out = solve(&x0, &m, None, |_pts: &[Point]| Ok(None)).unwrap();
    assert!(out.pending && out.iterates.is_empty());
    let d = design(&x0, &m);
    assert_eq!(d.len(), 7);
    assert_eq!(d[4].x[3], 15.0);
    assert!((d[1].x[0] - 14.4 * 1.2).abs() < 1e-12);
    assert!((d[5].x[4] - 2.5 * 1.4).abs() < 1e-12);
    assert!((d[6].x[5] - 0.55 * 1.3).abs() < 1e-12);
    // every pressure's crack ratio in [2, 2.5] around 2.25 (entries 8, 9: the smallest and
    // largest ln(ratio/2.25)); ν within 0.03 (5: the median error, 10: the worst)
    let t = Tolerances::default();
    let ln = |x: f64| (x / 2.25).ln();
    assert!(t.met(&res(&[(8, ln(2.01)), (9, ln(2.49))])));
    assert!(!t.met(&res(&[(8, ln(1.99)), (9, ln(2.2))])));
    assert!(!t.met(&res(&[(8, ln(2.2)), (9, ln(2.51))])));
    assert!(!t.met(&res(&[(0, 0.051)])));
    assert!(t.met(&res(&[(5, -0.029), (10, 0.029)])));
    assert!(!t.met(&res(&[(5, 0.031), (10, 0.031)])));
    assert!(!t.met(&res(&[(10, 0.031)])));
    // every pressure's q_peak and E within 5 % of the lab mean at that σ3
    assert!(t.met(&res(&[(6, 0.049), (7, 0.049)])));
    assert!(!t.met(&res(&[(6, 0.051)])));
    assert!(!t.met(&res(&[(7, 0.051)])));
}

#[test]
fn apply_changes_exactly_the_calibrated_fields() {
    let scene =
        Scene::from_file(Path::new("specimens/argillaceous-sandstone-table2.toml")).unwrap();
    let same = apply(&Params::from_scene(&scene), &scene);
    assert_eq!(same.contact.modulus, scene.contact.modulus);
    assert_eq!(same.bond.modulus, scene.bond.modulus);
    assert_eq!(same.bond.tensile_strength, scene.bond.tensile_strength);
    assert_eq!(same.bond.cohesion, scene.bond.cohesion);
    let p = Params {
        modulus_gpa: 28.8,
        tensile_mpa: 20.0,
        cohesion_ratio: 2.0,
        friction_angle_deg: 30.0,
        stiffness_ratio: 3.5,
        friction: 0.9,
    };
    let mut s = apply(&p, &scene);
    let rel = |a: f64, b: f64| ((a - b) / b).abs() < 1e-12;
    assert!(rel(s.contact.modulus, 28.8e9));
    assert!(rel(
        s.bond.modulus / s.contact.modulus,
        scene.bond.modulus / scene.contact.modulus
    ));
    assert!(rel(s.bond.tensile_strength.0, 20e6));
    assert!(rel(s.bond.tensile_strength.1, 3.6e6 * 20.0 / 14.7));
    assert!(rel(s.bond.cohesion.0, 40e6));
    assert!(rel(s.bond.cohesion.1, 2.4e6 * 40.0 / 9.2));
    assert!(rel(s.bond.friction_angle.unwrap(), 30f64.to_radians()));
    assert!(rel(s.contact.stiffness_ratio, 3.5));
    assert!(rel(
        s.bond.stiffness_ratio,
        scene.bond.stiffness_ratio * 3.5 / scene.contact.stiffness_ratio
    ));
    assert!(rel(s.contact.friction, 0.9));
    // nothing else changed
    s.contact.modulus = scene.contact.modulus;
    s.bond.modulus = scene.bond.modulus;
    s.bond.tensile_strength = scene.bond.tensile_strength;
    s.bond.cohesion = scene.bond.cohesion;
    s.bond.friction_angle = scene.bond.friction_angle;
    s.contact.stiffness_ratio = scene.contact.stiffness_ratio;
    s.bond.stiffness_ratio = scene.bond.stiffness_ratio;
    s.contact.friction = scene.contact.friction;
    // the pack is pinned to the input's stiffness (the same pack for every run)
    assert_eq!(s.pack_modulus, Some(scene.contact.modulus));
    assert_eq!(s.pack_stiffness_ratio, Some(scene.contact.stiffness_ratio));
    assert_eq!(s.pack_spec(), scene.pack_spec());
    s.pack_modulus = None;
    s.pack_stiffness_ratio = None;
    assert_eq!(
        serde_json::to_value(&s).unwrap(),
        serde_json::to_value(&scene).unwrap()
    );
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("demae-cal-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// φ24×40 mm, R_min 1.5 mm (~250 spheres), 0.4 % strain limit, and a made-up two-pressure lab
/// file (0 and 2 MPa: the unconfined test builds no membrane, so it is quick).
fn tiny_scene(dir: &Path) -> PathBuf {
    let text = common::small_specimen_text()
        .replace("record_every = 50", "record_every = 20")
        .replace("strain_limit = 0.02 ", "strain_limit = 0.004")
        .replace(
            "results_csv = \"argillaceous-sandstone.lab.csv\"",
            "results_csv = \"lab.csv\"",
        )
        .replace(
            "array = \"../sensors/paper-six.toml\"",
            &format!(
                "array = \"{}/sensors/paper-six.toml\"",
                env!("CARGO_MANIFEST_DIR")
            ),
        );
    std::fs::write(
        dir.join("lab.csv"),
        "# made up for the test\nspecimen,sigma3_mpa,q_peak_mpa,e_gpa,nu\nA,0,17.0,20.0,0.2\nB,2.0,21.0,20.5,0.2\n",
    )
    .unwrap();
    let p = dir.join("tiny.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// runs.csv without the wall-time column.
fn rows(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("runs.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

#[test]
fn resume_reuses_runs_and_emitted_jobs_give_the_same_rows() {
    let d = tmp("tiny");
    let scene = tiny_scene(&d);
    let a = d.join("in-process");
    let mut o = driver::Options::new(a.clone());
    o.resolution = 1.0;
    o.max_iterations = 0;
    o.jobs = 2;
    let t0 = std::time::Instant::now();
    let c1 = driver::calibrate(&scene, &o).unwrap();
    let first = t0.elapsed().as_secs_f64();
    assert_eq!((c1.runs_made, c1.runs_reused), (7, 0));
    assert!(!c1.outcome.pending);
    let rows1 = rows(&a);
    assert_eq!(rows1.len(), 8, "{rows1:?}");
    let toml1 = std::fs::read_to_string(a.join("calibrated.toml")).unwrap();
    assert!(std::fs::read_to_string(a.join("calibration.md"))
        .unwrap()
        .contains("| 0 | 14.4000 |"));

    // (c) the same folder again: nothing is run, the same outputs
    let t1 = std::time::Instant::now();
    let c2 = driver::calibrate(&scene, &o).unwrap();
    assert_eq!((c2.runs_made, c2.runs_reused), (0, 7));
    assert!(t1.elapsed().as_secs_f64() < first / 2.0);
    assert_eq!(rows(&a), rows1);
    assert_eq!(
        std::fs::read_to_string(a.join("calibrated.toml")).unwrap(),
        toml1
    );

    // (e) calibrated.toml reads as a scene with the best iterate's values and keeps the comments
    let cal = Scene::from_file(&a.join("calibrated.toml")).unwrap();
    let base = Scene::from_file(&scene).unwrap();
    let best = c1.outcome.best(&Tolerances::default()).unwrap();
    let want = apply(&Params::from_vec(best.x), &base);
    let rel = |x: f64, y: f64| ((x - y) / y).abs() < 1e-12;
    assert!(rel(cal.contact.modulus, want.contact.modulus));
    assert!(rel(cal.bond.modulus, want.bond.modulus));
    assert!(rel(
        cal.bond.tensile_strength.0,
        want.bond.tensile_strength.0
    ));
    assert!(rel(cal.bond.cohesion.1, want.bond.cohesion.1));
    assert!(cal.bond.friction_angle.is_some());
    assert!(rel(
        cal.contact.stiffness_ratio,
        want.contact.stiffness_ratio
    ));
    assert!(rel(cal.bond.stiffness_ratio, want.bond.stiffness_ratio));
    assert!(rel(cal.contact.friction, want.contact.friction));
    assert_eq!(cal.lab.as_ref().unwrap().cores.len(), 2);
    let input = std::fs::read_to_string(&scene).unwrap();
    for line in input.lines() {
        if let Some(h) = line.find('#') {
            let comment = &line[h..];
            if !comment.starts_with("# friction_angle_deg") {
                assert!(toml1.contains(comment), "comment lost: {comment}");
            }
        }
    }
    assert!(toml1.contains("friction_angle_deg = 0.0 "));
    assert!(toml1.contains("# [ours] bond friction angle φ̄"));

    // (f) the calibrated file, run by `demae triaxial`, gives exactly the numbers the calibration
    // recorded for its best point (the scene evaluated is the text written, to the last bit)
    assert_eq!(best.iteration, 0);
    let run = d.join("triaxial");
    let st = Command::new(env!("CARGO_BIN_EXE_demae"))
        .arg("triaxial")
        .arg(a.join("calibrated.toml"))
        .args([
            "--resolution",
            "1",
            "--no-ae",
            "--quiet",
            "--confining-mpa",
            "0,2",
        ])
        .arg("--out")
        .arg(&run)
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(a.join("runs.csv")).unwrap();
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let h = rd.headers().unwrap().clone();
    let row = rd
        .records()
        .map(|r| r.unwrap())
        .find(|r| &r[1] == "it0-base")
        .unwrap();
    let col = |name: &str| -> f64 {
        row[h.iter().position(|x| x == name).unwrap()]
            .parse()
            .unwrap()
    };
    for (dir, p) in [("cp0", "0"), ("cp2", "2")] {
        let sum: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(run.join(dir).join("summary.json")).unwrap(),
        )
        .unwrap();
        let t = &sum["test"];
        assert_eq!(
            t["peak_deviatoric_mpa"].as_f64().unwrap(),
            col(&format!("q_peak_mpa@{p}"))
        );
        assert_eq!(
            t["young_modulus_gpa"].as_f64().unwrap(),
            col(&format!("e_gpa@{p}"))
        );
        assert_eq!(
            t["tensile_cracks"].as_f64().unwrap(),
            col(&format!("tensile@{p}"))
        );
    }

    // (d) emit → run each line → collect: the same rows as in-process
    let b = d.join("jobs");
    let exe = env!("CARGO_BIN_EXE_demae");
    let cal_cmd = |extra: &str| {
        let st = Command::new(exe)
            .arg("calibrate")
            .arg(&scene)
            .args(["--resolution", "1", "--max-iterations", "0", "--quiet"])
            .arg("--out")
            .arg(&b)
            .arg(extra)
            .status()
            .unwrap();
        assert!(st.success());
    };
    cal_cmd("--emit-jobs");
    let jobs = std::fs::read_to_string(b.join("jobs.txt")).unwrap();
    let lines: Vec<&str> = jobs.lines().collect();
    assert_eq!(lines.len(), 7);
    assert!(!b.join("calibrated.toml").exists());
    for pair in lines.chunks(2) {
        let kids: Vec<_> = pair
            .iter()
            .map(|l| Command::new("sh").arg("-c").arg(l).spawn().unwrap())
            .collect();
        for mut k in kids {
            assert!(k.wait().unwrap().success());
        }
    }
    cal_cmd("--collect");
    assert_eq!(rows(&b), rows1);
    assert!(b.join("calibrated.toml").exists());
    // a bad flag is refused with its name and value
    let out = Command::new(exe)
        .arg("calibrate")
        .arg(&scene)
        .args(["--out", d.join("bad").to_str().unwrap(), "--jobs", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--jobs = 0"));
}

#[test]
fn scene_text_edits_keep_comments_and_insert_absent_keys() {
    use demae::calibrate::scene_text::{float, set_key};
    let text = "# top\n[bond]\nmodulus_gpa = 14.4   # [paper] E\n# friction_angle_deg = 30.0  # [ours] phi\ngap_ratio = 0.05\n\n[engine]\ndamping = 0.7\n";
    let t = set_key(text, "bond", "modulus_gpa", &float(28.0));
    assert!(t.contains("modulus_gpa = 28.0   # [paper] E\n"), "{t}");
    let t = set_key(&t, "bond", "friction_angle_deg", &float(12.5));
    assert!(
        t.contains("\nfriction_angle_deg = 12.5  # [ours] phi\n"),
        "{t}"
    );
    let t = set_key(&t, "bond", "cohesion_std_mpa", &float(1.25));
    assert!(
        t.contains("gap_ratio = 0.05\ncohesion_std_mpa = 1.25\n\n[engine]"),
        "{t}"
    );
    let t = set_key(&t, "engine", "damping", &float(0.123456789));
    assert!(
        t.starts_with("# top\n") && t.ends_with("damping = 0.123456789\n"),
        "{t}"
    );
    let t = set_key(&t, "cell", "platen_friction", &float(0.0));
    assert!(t.ends_with("\n[cell]\nplaten_friction = 0.0\n"), "{t}");
    let v: toml::Value = toml::from_str(&t).unwrap();
    assert_eq!(v["bond"]["friction_angle_deg"].as_float(), Some(12.5));
}

/// The residuals of a simulated set equal to the lab means (Table 1) are zero where they must
/// be (the line through the same four points is the target line: 1e-12 is float rounding), and
/// one pressure's q_peak 10 % high shows as the worst q error, 0.1; a ratio that climbs with σ3
/// shows as its trend and fails though the four tests' pooled ratio is in the band.
#[test]
fn residuals_of_the_lab_means_themselves() {
    use demae::calibrate::{residuals, PressureResult, Targets};
    let lab =
        demae::scene::LabResults::from_file(Path::new("specimens/argillaceous-sandstone.lab.csv"))
            .unwrap();
    let t = Targets::from_lab(&lab, None).unwrap();
    assert_eq!(t.pressures_mpa, vec![0.5, 2.0, 4.0, 6.0]);
    // Table 1 means (paper-targets.md): ν mean of the four means 0.20775
    approx::assert_relative_eq!(t.nu, (0.215 + 0.196 + 0.207 + 0.213) / 4.0, epsilon = 1e-3);
    let mut per: Vec<PressureResult> = (0..4)
        .map(|k| PressureResult {
            sigma3_mpa: t.pressures_mpa[k],
            q_peak_mpa: t.q_peak_mpa[k],
            e_gpa: t.e_gpa[k],
            nu: t.nu_per_pressure[k],
            tensile: 900,
            shear: 400,
        })
        .collect();
    let r = residuals(&per, &t).unwrap();
    for (k, v) in r.iter().enumerate() {
        let want = if [3, 8, 9].contains(&k) {
            (900.5f64 / 400.5 / 2.25).ln() // (T + ½)/(S + ½) of each test
        } else {
            0.0
        };
        assert!((v - want).abs() < 1e-12, "r[{k}] = {v}, want {want}");
    }
    assert!(Tolerances::default().met(&r));
    per[0].q_peak_mpa *= 1.1;
    let r = residuals(&per, &t).unwrap();
    assert!((r[6] - 0.1).abs() < 1e-12, "{r:?}");
    assert!(!Tolerances::default().met(&r));
    per[0].q_peak_mpa /= 1.1;
    // 2.1 → 3.3 from 0.5 to 6 MPa (what φ̄ = 60°, μ = 0.25 gave): pooled 2.64 ... but per test
    for (p, (tn, sh)) in
        per.iter_mut()
            .zip([(2100, 1000), (2500, 1000), (2900, 1000), (3300, 1000)])
    {
        (p.tensile, p.shear) = (tn, sh);
    }
    let r = residuals(&per, &t).unwrap();
    let lr = |tn: f64| ((tn + 0.5) / 1000.5 / 2.25).ln();
    assert!((r[4] - (lr(3300.0) - lr(2100.0))).abs() < 1e-12, "{r:?}");
    assert!((r[8] - lr(2100.0)).abs() < 1e-12 && (r[9] - lr(3300.0)).abs() < 1e-12);
    assert!((r[3] - 0.5 * (lr(2100.0) + lr(3300.0))).abs() < 1e-12);
    assert!(!Tolerances::default().met(&r));
    // one test's ν 0.04 above its lab mean: the median error stays 0, the worst is 0.04
    for (p, (tn, sh)) in per.iter_mut().zip([(900, 400); 4]) {
        (p.tensile, p.shear) = (tn, sh);
    }
    per[1].nu += 0.04;
    let r = residuals(&per, &t).unwrap();
    assert!(r[5].abs() < 1e-12 && (r[10] - 0.04).abs() < 1e-12, "{r:?}");
    assert!(!Tolerances::default().met(&r));
}

/// The response surface through the points of an exactly linear model is that model's Jacobian,
/// wherever the points are (1e-9: a 6×6 Cholesky solve of well-scaled numbers), with no ridge;
/// with a ridge towards the true Jacobian it is the same; with a ridge towards zero and the points
/// spanning only some directions, the others are left at zero sensitivity.
#[test]
fn the_response_surface_of_a_linear_model_is_its_jacobian() {
    use demae::calibrate::{fit_jacobian, Jacobian, N};
    let a: Jacobian = std::array::from_fn(|i| {
        std::array::from_fn(|k| ((i * 7 + k * 3) % 11) as f64 * 0.01 - 0.05)
    });
    let lin = |x: &Vector| -> Residuals {
        std::array::from_fn(|i| (0..N).map(|k| a[i][k] * x[k]).sum::<f64>() + 0.1 * i as f64)
    };
    let xs: Vec<Vector> = (0..9)
        .map(|p| {
            std::array::from_fn(|k| {
                1.0 + ((p * 5 + k * 7) % 13) as f64 * 0.1 + (p == k) as u8 as f64
            })
        })
        .collect();
    let pts: Vec<(Vector, Residuals)> = xs.iter().map(|x| (*x, lin(x))).collect();
    let mut m = Method {
        ridge: 0.0,
        ..Default::default()
    };
    for (name, ridge, prior) in [
        ("no ridge", 0.0, [[0.0; N]; M]),
        ("ridge to the truth", 0.5, a),
    ] {
        m.ridge = ridge;
        let j = fit_jacobian(&pts, 3, &prior, &m);
        for i in 0..M {
            for k in 0..N {
                assert!(
                    (j[i][k] - a[i][k]).abs() < 1e-9,
                    "{name}: J[{i}][{k}] {} vs {}",
                    j[i][k],
                    a[i][k]
                );
            }
        }
    }
    // two points differing in parameter 0 only: its column is the model's, the rest zero
    m.ridge = 1e-6;
    let mut x1 = xs[0];
    x1[0] *= 1.2;
    let two = [(xs[0], lin(&xs[0])), (x1, lin(&x1))];
    let j = fit_jacobian(&two, 0, &[[0.0; N]; M], &m);
    for i in 0..M {
        // the ridge (1e-6 against a weight 0.8) biases the column by ~1e-6 relative
        assert!((j[i][0] - a[i][0]).abs() <= 1e-5 * a[i][0].abs().max(1e-3));
        assert!(j[i][1..].iter().all(|v| v.abs() < 1e-12));
    }
}

/// A parameter on its bound that the step pushes further is held, and the others take the
/// step in its place: one residual depends on φ̄ (on its 60° bound) and on σ̄c; the least-norm
/// step would move mostly φ̄, which the bound stops; held, σ̄c alone takes the whole step.
#[test]
fn a_parameter_held_at_its_bound_leaves_the_step_to_the_others() {
    use demae::calibrate::{newton_step, Jacobian, M, N};
    let mut m = Method::default();
    m.bounds[3] = (0.0, 60.0);
    // residual 1 depends on φ̄ (x[3]) and σ̄c (x[1])
    let x: Vector = [30.0, 15.0, 1.3, 60.0, 3.2, 0.25];
    let mut jac: Jacobian = [[0.0; N]; M];
    // the other residuals (zero) depend on the other parameters only
    for (i, k) in [(0, 0), (2, 2), (3, 4), (4, 5)] {
        jac[i][k] = 1.0;
    }
    jac[1][3] = 0.01; // per degree
    jac[1][1] = 0.01; // per MPa
    let mut r = [0.0; M];
    r[1] = -0.05; // wants φ̄ up (or σ̄c up)
                  // no trust radius here (the active set is what is tested)
    let step = newton_step(&x, &r, &jac, &m, f64::INFINITY);
    assert_eq!(step[3], 60.0, "φ̄ stays on its bound");
    // σ̄c alone closes the residual: Δσ̄c = 0.05 / 0.01 = 5 MPa (float rounding of an SVD: 1e-9)
    assert!((step[1] - 20.0).abs() < 1e-9, "{step:?}");
}

/// The band step on a linear response with a known answer: only the E level is off (+8 %, E linear
/// in the modulus x₀: r₀ = x₀/20 − 1, and the worst pressure's E error r₇ = r₀ with it); every other
/// target sits at its centre. The band's margin (score ≤ BAND_TARGET = 0.8) means |r₀| ≤ 0.04, so
/// the shortest step is Δx₀ = −0.8 exactly (x₀ 21.6 → 20.8), of scaled length 0.8/(0.2·21.6) =
/// 0.185, half the Newton step's (which zeroes r₀: x₀ → 20). The search is a seeded sample plus a
/// local refinement: its step ends on the band's edge (x₀ = 20.8: a shorter step along x₀ leaves
/// the band, a longer one is not the shortest; measured 20.7993), and moves the parameters that do
/// not matter a little (what the random refinements left: 0.193 long in all, measured), so its
/// length is checked against the shortest with a 10 % allowance and against the Newton step's.
/// Farther out (E +30 %, radius 0.5), no step in the region reaches the band: the step is the one
/// of the lowest predicted score, along −x₀ to the region's edge.
#[test]
fn the_band_step_is_the_shortest_predicted_into_the_band() {
    use demae::calibrate::{band_step, newton_step, Jacobian, BAND_TARGET, M, N};
    let m = Method::default();
    let tol = m.tolerances;
    let mut jac: Jacobian = [[0.0; N]; M];
    jac[0][0] = 1.0 / 20.0;
    jac[7][0] = 1.0 / 20.0;
    let x: Vector = [21.6, 10.0, 1.0, 40.0, 3.0, 0.5];
    let r0 = 21.6 / 20.0 - 1.0;
    // the ratio's ends at the band's centre (in ln), the rest zero
    let centre = 0.5 * (tol.ratio_band.0.ln() + tol.ratio_band.1.ln());
    let r = res(&[(0, r0), (7, r0), (3, centre), (8, centre), (9, centre)]);
    let predicted = |xn: &Vector| {
        let mut rn = r;
        for i in 0..M {
            rn[i] += (0..N).map(|k| jac[i][k] * (xn[k] - x[k])).sum::<f64>();
        }
        tol.band_score(&rn)
    };
    assert!((tol.band_score(&r) - 1.6).abs() < 1e-12);
    let step = band_step(&x, &r, &jac, &m, 1.0);
    let newton = newton_step(&x, &r, &jac, &m, 1.0);
    let (ls, ln) = (scaled_length(&x, &step, &m), scaled_length(&x, &newton, &m));
    assert!(predicted(&step) <= BAND_TARGET + 1e-12, "{step:?}");
    assert!((step[0] - 20.8).abs() < 0.005, "{step:?}");
    let shortest = 0.8 / (0.2 * 21.6);
    assert!(
        ls >= shortest - 1e-9 && ls < 1.1 * shortest,
        "length {ls}, step {step:?}"
    );
    assert!((ln - 2.0 * shortest).abs() < 1e-9, "Newton length {ln}");

    let x2: Vector = [26.0, 10.0, 1.0, 40.0, 3.0, 0.5];
    let r2v = 0.3;
    let r2 = res(&[(0, r2v), (7, r2v), (3, centre), (8, centre), (9, centre)]);
    let step2 = band_step(&x2, &r2, &jac, &m, 0.5);
    // the edge of the region along −x₀: Δx₀ = −0.5 · 0.2 · 26 = −2.6, the score (0.3 − 0.13)/0.05
    assert!(scaled_length(&x2, &step2, &m) <= 0.5 + 1e-9);
    assert!((step2[0] - 23.4).abs() < 0.005, "{step2:?}");
}

/// A calibration killed (SIGKILL) while a run is under way, after that run wrote a checkpoint
/// (`--checkpoint-every-min 0.0005`: every 30 ms), and then called again with the same folder:
/// it keeps the runs it had finished, goes on with the unfinished one from its checkpoint, and
/// ends with the rows of an uninterrupted calibration (wall times aside); the work folder is
/// empty at the end.
#[test]
fn a_killed_calibration_goes_on_from_its_checkpoints() {
    let d = tmp("kill");
    let scene = tiny_scene(&d);
    let reference = d.join("reference");
    let mut o = driver::Options::new(reference.clone());
    o.resolution = 1.0;
    o.max_iterations = 0;
    driver::calibrate(&scene, &o).unwrap();
    let out = d.join("run");
    let cmd = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_demae"));
        c.arg("calibrate")
            .arg(&scene)
            .arg("--out")
            .arg(&out)
            .args(["--resolution", "1", "--max-iterations", "0", "--quiet"])
            .args(["--checkpoint-every-min", "0.0005"]);
        c
    };
    let mut child = cmd().spawn().unwrap();
    // a checkpoint of a run under way, and one run finished before it
    let found = |dir: &Path| -> bool {
        let Ok(points) = std::fs::read_dir(dir.join("work")) else {
            return false;
        };
        points.flatten().any(|p| {
            std::fs::read_dir(p.path()).is_ok_and(|tests| {
                tests
                    .flatten()
                    .any(|t| t.path().join("checkpoint.bin").exists())
            })
        })
    };
    let t0 = std::time::Instant::now();
    while !(found(&out) && rows_or_none(&out).is_some_and(|r| r.len() >= 3)) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the calibration ended first"
        );
        assert!(t0.elapsed().as_secs() < 600, "no checkpoint in 10 minutes");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    Command::new("kill")
        .args(["-KILL", &child.id().to_string()])
        .status()
        .unwrap();
    child.wait().unwrap();
    assert!(found(&out), "a checkpoint to go on from");
    let kept = rows(&out).len();
    assert!(cmd().status().unwrap().success());
    assert_eq!(
        rows(&out),
        rows(&reference),
        "kept {kept} rows before the kill"
    );
    let left: Vec<_> = std::fs::read_dir(out.join("work"))
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "{left:?}");
}

/// runs.csv's rows without the wall-time column, if the file is there.
fn rows_or_none(dir: &Path) -> Option<Vec<String>> {
    dir.join("runs.csv").exists().then(|| rows(dir))
}
