//! A coarse triaxial test of the paper's specimen from Rust: `cargo run --release --example triaxial`.
//! The scene file names what is built; the run layer builds it, runs it and returns the results.
use demae::run::{run_triaxial, RunOptions};
use demae::scene::Scene;
use demae::units::Stress;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/specimens/argillaceous-sandstone.toml"
    );
    let mut scene = Scene::from_file(path.as_ref())?.with_resolution(2.0)?; // ~1,500 spheres
    scene.confining = vec![Stress::from_mpa(2.0)];
    scene.sensors = None; // no sensor layer: only the AE catalogue
    let opts = RunOptions {
        cache: Some("cache".into()),
        ..Default::default()
    };
    let results = run_triaxial(&scene, &opts)?;
    let t = &results.tests[0];
    let s = &t.output.summary;
    println!(
        "σ3 = {}: q_peak {:.2} MPa, E {:.2} GPa, ν {:.3}",
        t.confining, s.peak_deviatoric_mpa, s.young_modulus_gpa, s.poisson_ratio
    );
    println!(
        "cracks: {} tensile, {} shear",
        s.tensile_cracks, s.shear_cracks
    );
    if let Some(ae) = &t.ae {
        println!(
            "AE events: {}, single-crack share {:.1} %",
            ae.summary.n_events,
            100.0 * ae.summary.single_crack_fraction
        );
    }
    Ok(())
}
