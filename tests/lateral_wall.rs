//! The rigid lateral wall (`[cell] lateral = "rigid_wall"`, a frictionless cylinder whose radius
//! a servo moves to hold σ3) against the membrane, on the small φ24×40 mm specimen of the Table 2
//! scene at σ3 = 2 MPa, without AE. Both put the same stress σ3 on the specimen's side; while
//! the specimen is elastic its deformation is near-uniform, so the elastic figures must agree:
//! E and ν are fitted over 40–60 % of each run's own peak, where the two specimens have cracked
//! differently little (the wall, which keeps the side a cylinder, delays the localisation and
//! raises the peak), so they agree to the curvature of the curve over that window: E within
//! 3 %, ν within 0.02 (the fit's scatter between seeds is 2.2 % and 0.004 on the full specimen,
//! docs/tradeoff.md; a coarse specimen scatters more). The rubber's own hoop stiffness,
//! E_m·t/R = 1.4 MPa × 0.5 mm / 12 mm ≈ 0.06 MPa per unit strain, is 10⁻⁶ of the rock's: no
//! part of the difference. What differs is the peak, higher with the wall (measured, printed).
mod common;
use demae::run::{run_triaxial, RunOptions};
use demae::scene::{Lateral, Scene};
use demae::units::Stress;

const SCENE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/specimens/argillaceous-sandstone-table2.toml"
);

#[test]
fn at_2_mpa_the_rigid_wall_and_the_membrane_give_the_same_elastic_figures() {
    let mut scene = Scene::from_toml(&common::small_specimen_text(), SCENE).unwrap();
    scene.ae = None;
    scene.sensors = None;
    scene.confining = vec![Stress::from_mpa(2.0)];
    let opts = RunOptions {
        cache: Some(std::env::temp_dir().join("demae-test-packs")),
        ..Default::default()
    };
    let mut figs = Vec::new();
    for lateral in [Lateral::Membrane, Lateral::RigidWall] {
        scene.lateral = lateral;
        let r = run_triaxial(&scene, &opts).unwrap_or_else(|e| panic!("{lateral:?}: {e}"));
        let s = r.tests[0].output.summary.clone();
        println!(
            "{lateral:?}: E {:.3} GPa, ν {:.4}, q_peak {:.2} MPa, {:.1} s",
            s.young_modulus_gpa, s.poisson_ratio, s.peak_deviatoric_mpa, s.wall_time_s
        );
        assert!(s.consolidation_converged);
        assert_eq!(s.spheres_outside, 0);
        figs.push(s);
    }
    let (m, w) = (&figs[0], &figs[1]);
    let de = w.young_modulus_gpa / m.young_modulus_gpa - 1.0;
    assert!(de.abs() < 0.03, "E: {de:+.4}");
    let dnu = w.poisson_ratio - m.poisson_ratio;
    assert!(dnu.abs() < 0.02, "ν: {dnu:+.4}");
}
