//! Numerical stability at the extremes of what a scene allows (issue 12's fast cases, on the
//! small φ24×40 mm specimen of the Table 2 scene, without AE or sensors): a membrane 10⁻⁶ and 1
//! times as stiff as the rock at σ3 = 2 MPa, radius ratios 1 (monodisperse) and 5 in unconfined
//! compression. Each run ends either in a result that is one (consolidation converged, no sphere
//! outside the membrane at any check, a positive finite peak and modulus) or in an error that
//! says what went wrong; never in a panic or a summary that only looks like a result. Measured:
//! the membrane 10⁻⁶ as stiff is pushed through the surface spheres as the pressure rises and
//! turns inside out (the error says so), one as stiff as the rock carries the pressure itself and
//! consolidation does not converge (the error says so); both radius ratios give results.
mod common;
use demae::run::{run_triaxial, RunError, RunOptions};
use demae::scene::Scene;
use demae::units::Stress;

const SCENE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/specimens/argillaceous-sandstone-table2.toml"
);

fn small(extra: &[(&str, &str)]) -> Scene {
    let mut t = common::small_specimen_text().replace("record_every = 50", "record_every = 20");
    for (a, b) in extra {
        assert!(t.contains(a), "{a}");
        t = t.replace(a, b);
    }
    let mut s = Scene::from_toml(&t, SCENE).unwrap();
    s.ae = None;
    s.sensors = None;
    s
}

/// The run's outcome, checked: Ok(q_peak MPa) for a result that is one, Err(message) for an
/// error that says why.
fn outcome(scene: &Scene, s3_mpa: f64) -> Result<f64, String> {
    let mut scene = scene.clone();
    scene.confining = vec![Stress::from_mpa(s3_mpa)];
    let opts = RunOptions {
        cache: Some(std::env::temp_dir().join("demae-test-packs")),
        ..Default::default()
    };
    match run_triaxial(&scene, &opts) {
        Ok(r) => {
            let s = &r.tests[0].output.summary;
            assert!(s.consolidation_converged, "{s:?}");
            assert_eq!((s.spheres_outside, s.breached_at_step), (0, None));
            assert!(s.peak_deviatoric_mpa > 0.0 && s.peak_deviatoric_mpa.is_finite());
            assert!(s.young_modulus_gpa > 0.0 && s.young_modulus_gpa.is_finite());
            assert!(!s.interrupted);
            Ok(s.peak_deviatoric_mpa)
        }
        Err(e @ (RunError::TestFailed { .. } | RunError::Engine(_))) => Err(e.to_string()),
        Err(e) => panic!("an error of the wrong kind: {e}"),
    }
}

#[test]
fn membrane_to_rock_stiffness_contrast_of_1e_minus_6_and_1() {
    // the rock: E_c = 14.4 GPa; the rubber 1.4 MPa (10⁻⁴) in the scene
    for (label, mpa) in [("1e-6", "0.0144"), ("1", "14400.0")] {
        let scene = small(&[(
            "membrane_modulus_mpa = 1.4 ",
            &format!("membrane_modulus_mpa = {mpa} "),
        )]);
        // measured: neither is a result, and the error says why
        let e = outcome(&scene, 2.0).expect_err(label);
        println!("contrast {label}: {e}");
        let why = if label == "1" {
            "consolidation did not converge"
        } else {
            "the membrane turned inside out"
        };
        assert!(e.contains("went wrong") && e.contains(why), "{e}");
    }
}

#[test]
fn radius_ratios_1_and_5_in_unconfined_compression() {
    for (ratio, rmin) in [("1.0", "1.5"), ("5.0", "0.6")] {
        let scene = small(&[
            ("radius_ratio = 1.67 ", &format!("radius_ratio = {ratio} ")),
            ("radius_min_mm = 1.5 ", &format!("radius_min_mm = {rmin} ")),
        ]);
        let q = outcome(&scene, 0.0).unwrap_or_else(|e| panic!("ratio {ratio}: {e}"));
        println!("radius ratio {ratio}: q_peak {q:.2} MPa");
    }
}

/// σ3 from 0 to 100 MPa on the small specimen, the pressure ramped: each pressure gives a result
/// whose membrane held (no sphere outside at any check, `outcome` asserts it) or an error that
/// names what went wrong, with its numbers. Unconfined compression is a result; above, on this
/// coarse specimen (8 spheres across), the membrane transmits 97.7 % of σ3 at 10 MPa, outside
/// the servo's 2 % tolerance: the consolidation does not converge and the error gives both
/// stresses; at 30 and 100 MPa the rubber is pushed through the surface spheres and its mesh
/// turns inside out (the error says so and names the keys that make a membrane hold).
#[test]
fn confining_pressures_from_0_to_100_mpa_give_a_result_or_say_why_not() {
    let scene = small(&[]);
    for s3 in [0.0, 10.0, 30.0, 100.0] {
        match outcome(&scene, s3) {
            Ok(q) => println!("σ3 = {s3} MPa: q_peak {q:.2} MPa"),
            Err(e) => {
                println!("σ3 = {s3} MPa: {e}");
                assert!(s3 > 0.0, "σ3 = {s3} MPa: {e}");
                if e.contains("did not converge") {
                    assert!(e.contains("the membrane transmitted"), "{e}");
                }
                assert!(
                    e.contains("went wrong")
                        && (e.contains("inside out")
                            || e.contains("breached")
                            || e.contains("lost its integrity")
                            || e.contains("did not converge")),
                    "{e}"
                );
            }
        }
    }
}

/// The rigid lateral wall (`[cell] lateral = "rigid_wall"`) holds what the membrane cannot: at
/// σ3 = 30 and 100 MPa on the same coarse specimen, consolidation converges, no sphere is ever
/// outside the wall, the wall's servo holds σ3 through loading within 5 % (the servo's gain rule
/// lags the lateral expansion by a few steps when the specimen fails), and the strength grows with
/// the confinement, as a frictional material's must.
#[test]
fn the_rigid_lateral_wall_holds_30_and_100_mpa() {
    let mut scene = small(&[]);
    scene.lateral = demae::scene::Lateral::RigidWall;
    let mut last = outcome(&scene, 0.0).expect("unconfined");
    for s3 in [30.0, 100.0] {
        let mut sc = scene.clone();
        sc.confining = vec![Stress::from_mpa(s3)];
        let opts = RunOptions {
            cache: Some(std::env::temp_dir().join("demae-test-packs")),
            ..Default::default()
        };
        let r = run_triaxial(&sc, &opts).unwrap_or_else(|e| panic!("σ3 = {s3} MPa: {e}"));
        let s = &r.tests[0].output.summary;
        println!(
            "σ3 = {s3} MPa: q_peak {:.1} MPa at strain {:.4}, lateral stress within {:.2} %, {}",
            s.peak_deviatoric_mpa,
            s.axial_strain_at_peak,
            s.confining_max_deviation_pct.unwrap(),
            s.stop_reason
        );
        assert!(s.consolidation_converged, "σ3 = {s3}: {s:?}");
        assert_eq!((s.spheres_outside, s.breached_at_step), (0, None));
        let held = s.consolidated_membrane_mpa.unwrap();
        assert!(
            (held / s3 - 1.0).abs() < sc.servo.membrane_tolerance,
            "{held}"
        );
        assert!(s.confining_max_deviation_pct.unwrap() < 5.0, "{s:?}");
        // every record's lateral stress, not only the worst one the summary keeps
        for rec in &r.tests[0].output.records {
            assert!(
                (rec.confining_stress_mpa / s3 - 1.0).abs() < 0.05,
                "{rec:?}"
            );
        }
        assert!(
            s.peak_deviatoric_mpa > last,
            "σ3 = {s3}: {} ≤ {last}",
            s.peak_deviatoric_mpa
        );
        last = s.peak_deviatoric_mpa;
    }
}
