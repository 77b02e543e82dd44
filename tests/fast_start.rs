//! The loading's fast start (`[test] fast_start_mm_s`, `fast_start_until_cracks_pct`): the
//! platens at the fast speed until the bonds broken in loading reach the share, then at the
//! scene's speed. Known answers, on the small φ24×40 mm specimen of the Table 2 scene,
//! unconfined, without AE: the axial strain rate of the records is 2v/h₀ on either side of the
//! switch (the platens are kinematic: their heights are sums of v·dt rounded at the ulp of z,
//! ~7e-18 m at 40 mm, against a travel of ~1e-7 m between two records: ~1e-9 relative, so 1e-6
//! is a bound, not a fit); the switch comes at the first
//! step at which the cracks of loading reach the share; a fast start at the scene's own speed
//! is the test without one, record for record.
mod common;
use demae::run::{run_triaxial, RunOptions};
use demae::scene::{FastStart, Scene};
use demae::units::Stress;

const SCENE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/specimens/argillaceous-sandstone-table2.toml"
);

fn small() -> Scene {
    let mut s = Scene::from_toml(&common::small_specimen_text(), SCENE).unwrap();
    s.ae = None;
    s.sensors = None;
    s.confining = vec![Stress::from_mpa(0.0)];
    s
}

fn opts() -> RunOptions {
    RunOptions {
        cache: Some(std::env::temp_dir().join("demae-test-packs")),
        ..Default::default()
    }
}

#[test]
fn the_platens_run_fast_until_the_cracks_reach_the_share_then_at_the_scene_speed() {
    let mut scene = small();
    let v = scene.platen_velocity;
    scene.fast_start = Some(FastStart {
        velocity: 4.0 * v,
        until_broken: 0.01,
    });
    let r = run_triaxial(&scene, &opts()).unwrap();
    let t = &r.tests[0].output;
    let switch = t
        .summary
        .fast_start_ended_at_strain
        .expect("the fast start ended");
    let h0 = scene.height; // unconfined: loading starts from the specimen as packed
    let bonds = t.summary.bonds as f64;
    let need = (0.01 * bonds).ceil() as usize;
    // the switch: the first record at or after it has at least `need` cracks, the last before
    // it fewer
    let recs = &t.records;
    let before: Vec<_> = recs.iter().filter(|r| r.axial_strain < switch).collect();
    let after: Vec<_> = recs.iter().filter(|r| r.axial_strain > switch).collect();
    assert!(
        before.len() > 3 && after.len() > 3,
        "{} {}",
        before.len(),
        after.len()
    );
    let last = before.last().unwrap();
    assert!(last.tensile_cracks + last.shear_cracks < need);
    let first = after[0];
    assert!(first.tensile_cracks + first.shear_cracks >= need);
    // the strain rate on each side, from consecutive records away from the switch
    let rate = |a: &demae::procedure::triaxial::Record, b: &demae::procedure::triaxial::Record| {
        (b.axial_strain - a.axial_strain) / (b.time_s - a.time_s)
    };
    let fast = rate(before[0], before[1]);
    let slow = rate(after[after.len() - 2], after[after.len() - 1]);
    assert!((fast / (2.0 * 4.0 * v / h0) - 1.0).abs() < 1e-6, "{fast}");
    assert!((slow / (2.0 * v / h0) - 1.0).abs() < 1e-6, "{slow}");
}

#[test]
fn a_fast_start_at_the_scene_speed_is_the_test_without_one() {
    let plain = small();
    let mut same = small();
    same.fast_start = Some(FastStart {
        velocity: plain.platen_velocity,
        until_broken: 0.001,
    });
    let a = run_triaxial(&plain, &opts()).unwrap();
    let b = run_triaxial(&same, &opts()).unwrap();
    let (a, b) = (&a.tests[0].output, &b.tests[0].output);
    assert!(b.summary.fast_start_ended_at_strain.is_some());
    assert_eq!(a.records.len(), b.records.len());
    for (x, y) in a.records.iter().zip(&b.records) {
        assert_eq!(format!("{x:?}"), format!("{y:?}"));
    }
    assert_eq!(a.summary.peak_deviatoric_mpa, b.summary.peak_deviatoric_mpa);
}

#[test]
fn bad_fast_start_values_name_the_key_and_the_value() {
    let text = common::small_specimen_text();
    let key = "platen_velocity_mm_s = 20.0";
    assert!(text.contains(key));
    for (extra, field) in [
        ("fast_start_mm_s = -1.0", "test.fast_start_mm_s"),
        (
            "fast_start_mm_s = 40.0\nfast_start_until_cracks_pct = 0.0",
            "test.fast_start_until_cracks_pct",
        ),
        (
            "fast_start_mm_s = 40.0\nfast_start_until_cracks_pct = 100.0",
            "test.fast_start_until_cracks_pct",
        ),
    ] {
        let t = text.replace(key, &format!("{key}\n{extra}"));
        let err = Scene::from_toml(&t, SCENE).expect_err(extra).to_string();
        let value = extra.rsplit(" = ").next().unwrap();
        assert!(
            err.contains(field) && err.contains(value.trim_end_matches(".0")),
            "{err}"
        );
    }
    let t = text.replace(key, &format!("{key}\nfast_start_mm_s = 40.0"));
    let s = Scene::from_toml(&t, SCENE).unwrap();
    assert_eq!(
        s.fast_start,
        Some(FastStart {
            velocity: 0.04,
            until_broken: 0.001
        })
    );
}
