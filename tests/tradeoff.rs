//! The speed/accuracy study's bookkeeping (`demae::tradeoff`), with known answers: the study's
//! settings (one reference per group, each run changing one thing), the Pareto front, the
//! fastest setting within a tolerance. The study itself is `demae tradeoff` (docs/tradeoff.md).
use demae::scene::Scene;
use demae::tradeoff::{fastest_within, pareto, settings, Outcome};

const SCENE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/specimens/argillaceous-sandstone.toml"
);

#[test]
fn the_study_changes_one_setting_at_a_time_with_one_reference_per_group() {
    let base = Scene::from_file(std::path::Path::new(SCENE)).unwrap();
    let list = settings(&base, false, 5).unwrap();
    let count = |g: &str| list.iter().filter(|s| s.group == g).count();
    let refs = |g: &str| list.iter().filter(|s| s.group == g && s.reference).count();
    for (g, n) in [
        ("resolution", 6),
        ("timestep", 4),
        ("platen_velocity", 5),
        ("damping", 3),
        ("membrane_facet", 4),
        ("feature", 6),
        ("preset", 4),
        ("seed", 5),
        ("seed_recommended", 5),
    ] {
        assert_eq!((count(g), refs(g)), (n, 1), "{g}");
    }
    // the references are the most accurate values: the finest spheres, the smallest timestep,
    // the slowest platens; and each run differs from the scene in its own setting only
    let r = |g: &str| list.iter().find(|s| s.group == g && s.reference).unwrap();
    assert!((r("resolution").scene.rmin - 0.5e-3).abs() < 1e-12);
    assert_eq!(r("timestep").scene.timestep_safety, 0.5);
    assert!((r("platen_velocity").scene.platen_velocity - 5e-3).abs() < 1e-12);
    // the finest membrane: facets of half the mean sphere diameter (R_min·(1 + ratio))
    let mean_d = base.rmin * (1.0 + base.ratio);
    assert!((r("membrane_facet").scene.membrane_facet.unwrap() - 0.5 * mean_d).abs() < 1e-12);
    let books: Vec<bool> = list
        .iter()
        .filter(|s| s.group == "feature")
        .map(|s| s.scene.energy_books)
        .collect();
    assert_eq!(books, [false, false, false, false, true, false]);
    // the last feature is the rigid lateral wall in place of the membrane
    let walls: Vec<bool> = list
        .iter()
        .filter(|s| s.group == "feature")
        .map(|s| s.scene.lateral == demae::scene::Lateral::RigidWall)
        .collect();
    assert_eq!(walls, [false, false, false, false, false, true]);
    // the presets' reference is `fine`; the recommended seeds run at the recommended preset
    assert_eq!(r("preset").label, "fine");
    assert_eq!(r("preset").scene.timestep_safety, 0.5);
    let rec = base
        .clone()
        .with_preset(demae::tradeoff::RECOMMENDED)
        .unwrap();
    for s in list.iter().filter(|s| s.group == "seed_recommended") {
        assert_eq!(s.scene.timestep_safety, rec.timestep_safety);
        assert_eq!(s.scene.platen_velocity, rec.platen_velocity);
        assert_eq!(s.scene.fast_start, rec.fast_start);
        assert_eq!(s.scene.membrane_facet, rec.membrane_facet);
    }
    for s in list.iter().filter(|s| s.group == "timestep") {
        assert_eq!(s.scene.rmin, base.rmin);
        assert_eq!(s.scene.platen_velocity, base.platen_velocity);
        assert_eq!(s.scene.damping, base.damping);
    }
    for g in ["seed", "seed_recommended"] {
        let seeds: Vec<u64> = list
            .iter()
            .filter(|s| s.group == g)
            .map(|s| s.scene.seed)
            .collect();
        assert_eq!(seeds, (base.seed..base.seed + 5).collect::<Vec<_>>(), "{g}");
    }
}

#[test]
fn the_pareto_front_keeps_what_nothing_beats() {
    // (cost, error): (3, 4) is beaten by (2, 3); (2, 3) and (2, 3.5): the second is beaten
    let pts = [(1.0, 5.0), (2.0, 3.0), (3.0, 4.0), (4.0, 1.0), (2.0, 3.5)];
    assert_eq!(pareto(&pts), vec![true, true, false, true, false]);
}

fn outcome(group: &str, label: &str, reference: bool, wall: f64, q: f64, e: f64) -> Outcome {
    Outcome {
        group: group.into(),
        label: label.into(),
        reference,
        wall_time_s: wall,
        particles: 1,
        steps: 1,
        particle_steps: 1.0,
        q_peak_mpa: q,
        e_gpa: e,
        nu: 0.2,
        strain_at_peak: 1e-3,
        tensile: 1,
        shear: 1,
        platen_imbalance_mean: 0.0,
        single_crack_share: None,
        mw_mean: None,
        b_value: None,
        located_share: None,
    }
}

#[test]
fn the_fastest_within_the_tolerance_is_chosen() {
    let all = [
        outcome("g", "ref", true, 100.0, 20.0, 20.0),
        outcome("g", "fast but q 4 % off", false, 10.0, 20.8, 20.0),
        outcome("g", "E 2.9 % off", false, 30.0, 20.0, 20.58),
        outcome("g", "close", false, 50.0, 20.1, 20.1),
        outcome("h", "another group", false, 1.0, 20.0, 20.0),
    ];
    assert_eq!(fastest_within(&all, "g", 3.0).unwrap().label, "E 2.9 % off");
    assert_eq!(fastest_within(&all, "g", 1.0).unwrap().label, "close");
    assert!(fastest_within(&all, "h", 3.0).is_none(), "no reference");
}

/// A study run again keeps the runs it has, but which run is its group's reference is the
/// study's: kept files that all say "reference" (as a group's old finest value does when a finer
/// one is added) give one reference per group, the setting's own.
#[test]
fn kept_runs_take_their_reference_from_the_study() {
    let base = Scene::from_file(std::path::Path::new(SCENE)).unwrap();
    let list = settings(&base, true, 2).unwrap();
    let dir = std::env::temp_dir().join(format!("demae-tradeoff-kept-{}", std::process::id()));
    let runs = dir.join("runs");
    std::fs::create_dir_all(&runs).unwrap();
    for s in &list {
        let o = outcome(s.group, &s.label, true, 1.0, 20.0, 20.0);
        let text = serde_json::to_string(&o).unwrap();
        std::fs::write(runs.join(format!("{}.json", s.id())), text).unwrap();
    }
    let all = demae::tradeoff::run_study(&list, &dir, None, Some(1), &|_| {}).unwrap();
    assert_eq!(all.len(), list.len());
    for (o, s) in all.iter().zip(&list) {
        assert_eq!(
            (&o.group[..], &o.label, o.reference),
            (s.group, &s.label, s.reference)
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
