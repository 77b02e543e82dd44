//! An elastic bonded specimen (bonds too strong to break) confined by the membrane and platens:
//! raising the isotropic pressure from p_a to p_b shrinks it by the volumetric strain
//! (p_b − p_a)/K, with K = E/(3(1 − 2ν)) from the E and ν the same specimen shows in axial
//! loading at p_a. Also: the confining stress the membrane transmits matches the target.
mod common;
use demae::procedure::triaxial::TestOutput;
use demae::run::{build_specimen, run_test, RunOptions};
use demae::scene::Scene;
use demae::units::Stress;

fn small_elastic_scene() -> Scene {
    let text = common::small_specimen_text()
        .replace(
            "tensile_strength_mean_mpa = 14.7",
            "tensile_strength_mean_mpa = 1e6",
        )
        .replace("cohesion_mean_mpa = 9.2", "cohesion_mean_mpa = 1e6")
        .replace("record_every = 50", "record_every = 10")
        .replace("strain_limit = 0.02", "strain_limit = 0.002");
    let mut scene = Scene::from_toml(&text, "specimens/small-elastic.toml").unwrap();
    // mechanics only: no AE model, no sensor layer
    scene.ae = None;
    scene.sensors = None;
    scene
}

fn run(scene: &Scene, p: f64) -> TestOutput {
    let opts = RunOptions {
        threads: Some(2),
        cache: Some(std::env::temp_dir().join("demae-test-packs")),
        ..Default::default()
    };
    let specimen = build_specimen(scene, &opts).unwrap();
    run_test(scene, &specimen, Stress::from_pa(p), &opts, None)
        .unwrap()
        .output
}

#[test]
fn isotropic_compression_matches_the_bulk_modulus_of_axial_loading() {
    let scene = small_elastic_scene();
    let (pa, pb) = (1.0e6, 3.0e6);
    let a = run(&scene, pa);
    let mut short = scene.clone();
    short.strain_limit = 1e-6;
    let b = run(&short, pb);
    let sa = &a.summary;
    let sb = &b.summary;
    eprintln!(
        "a: {} steps converged {}; b: {} steps converged {}",
        sa.steps_consolidation,
        sa.consolidation_converged,
        sb.steps_consolidation,
        sb.consolidation_converged
    );
    assert!(sa.consolidation_converged && sb.consolidation_converged);
    assert_eq!(
        sa.tensile_cracks + sa.shear_cracks,
        0,
        "elastic: no bond may break"
    );
    let (e, nu) = (sa.young_modulus_gpa * 1e9, sa.poisson_ratio);
    assert!(e > 1e9 && nu > 0.0 && nu < 0.5, "E {e}, ν {nu}");
    let k_axial = e / (3.0 * (1.0 - 2.0 * nu));
    // the specimen's own volumetric strain, from the platen separation and the surface spheres'
    // envelope (the membrane's enclosed volume also counts the rubber sinking into the surface
    // voids as the pressure rises, the lab's "membrane penetration")
    let ea = 1.0 - sb.consolidated_height_m / sa.consolidated_height_m;
    let er = 1.0 - sb.consolidated_surface_radius_m / sa.consolidated_surface_radius_m;
    let ev = ea + 2.0 * er;
    let ev_membrane =
        (sa.consolidated_volume_m3 - sb.consolidated_volume_m3) / sa.consolidated_volume_m3;
    eprintln!("isotropic: axial {ea:.3e}, radial {er:.3e}, volumetric {ev:.3e} (membrane volume {ev_membrane:.3e})");
    let k_iso = (pb - pa) / ev;
    // Tolerance: ν is measured from a lateral strain of ~1e-4 on a few hundred spheres and K is
    // sensitive to it (dK/K = 2dν/(1 − 2ν) ≈ 3.3·dν at ν ≈ 0.2): a ±0.05 uncertainty in ν is ±17 %
    // in K; the unbonded contacts add a little non-linearity between p_a and p_b. Allow 25 %.
    let rel = (k_iso / k_axial - 1.0).abs();
    eprintln!(
        "K iso {k_iso:.3e} Pa, K from E {e:.3e} and ν {nu:.3} = {k_axial:.3e} Pa ({:.1} %)",
        rel * 100.0
    );
    assert!(rel < 0.25, "K iso {k_iso:.3e} vs K axial {k_axial:.3e}");
    // the membrane transmits the target confining stress within 2 % all through the loading
    let dev = sa
        .confining_max_deviation_pct
        .expect("a membrane was built");
    assert!(dev < 2.0, "confining stress off by {dev} %");
}
