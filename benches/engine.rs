//! Criterion benchmark of the engine step on the paper's specimen: ~12,000 bonded spheres
//! (radii 1.0–1.67 mm, the specimen file's parameters) compressed between its platens while
//! bonds break. `cargo bench --bench engine`; particle-steps/s = particles × steps / time.
//! `demae bench` measures the same scenario and prints the figures directly.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use demae::engine::{Engine, Vec3};
use demae::procedure::triaxial::platens;
use demae::run::{build_specimen, RunOptions};
use demae::scene::Scene;

fn engine_step(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/specimens/argillaceous-sandstone-table2.toml"
    );
    let scene = Scene::from_file(path.as_ref()).expect("scene");
    let sp = build_specimen(&scene, &RunOptions::default()).expect("specimen");
    let n = sp.particles.len() as u64;
    let mut group = c.benchmark_group("engine_step_12k_bonded");
    group.sample_size(10);
    group.measurement_time(std::time::Duration::from_secs(15));
    const STEPS: u64 = 20;
    group.throughput(Throughput::Elements(n * STEPS));
    for threads in [1usize, 2] {
        let mut walls = platens(&scene);
        walls[0].velocity = Vec3::new(0.0, 0.0, 0.5);
        walls[1].velocity = Vec3::new(0.0, 0.0, -0.5);
        let cfg = scene.engine_config(Some(threads), true);
        let mut e = Engine::new(sp.particles.clone(), sp.bonds.clone(), walls, cfg).unwrap();
        e.run(300).unwrap(); // load the specimen
        group.bench_function(format!("threads_{threads}"), |b| {
            b.iter(|| e.run(STEPS).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, engine_step);
criterion_main!(benches);
