//! Once running, steps that do not rebuild the neighbour list allocate nothing, on any thread:
//! counted with a global allocator (all threads, atomically). `Engine::run` enters the thread pool
//! once for all its steps; a bare `step()` per call enters it once, and rayon's job injector then
//! allocates one block per 63 entries.
mod common;
use common::*;
use demae::engine::*;
use demae::specimen::{bonding::install_bonds, pack::jittered_lattice};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_without_rebuild_do_not_allocate() {
    // no jitter: no initial overlaps; small random velocities load bonds and contacts
    let mut p = jittered_lattice(8, 8, 8, 1e-3, 1.67, T2.rho, 0.0, 3);
    for (k, v) in p.vel.iter_mut().enumerate() {
        let s = (k as f64 * 0.7).sin();
        *v = Vec3::new(s, -s, 0.5 * s) * 0.01;
    }
    let b = install_bonds(&p, &bond_model(), 1.5, 3);
    let zmax = p.pos.iter().map(|x| x.z).fold(f64::MIN, f64::max) + 1.67e-3;
    let mut top = Wall::plane(Vec3::new(0.0, 0.0, zmax), -Vec3::z(), 0.3);
    top.velocity = Vec3::new(0.0, 0.0, -0.01);
    let bottom = Wall::plane(Vec3::zeros(), Vec3::z(), 0.3);
    let mut c = config(0.7, Timestep::Auto { safety: 0.8 });
    c.threads = Some(2);
    c.skin = 1e-4;
    let mut e = Engine::new(p, b, vec![top, bottom], c).unwrap();
    e.run(20).unwrap(); // first steps size the scratch buffers
    let rebuilds = e.rebuilds();
    let mut counts = vec![];
    for _ in 0..4 {
        let before = ALLOCS.load(Ordering::Relaxed);
        e.run(100).unwrap();
        counts.push(ALLOCS.load(Ordering::Relaxed) - before);
    }
    let (before, after) = (0, counts.iter().sum::<usize>());
    assert_eq!(
        e.rebuilds(),
        rebuilds,
        "the platen moved too far: a rebuild happened (max speed {})",
        e.particles.vel.iter().map(|v| v.norm()).fold(0.0, f64::max)
    );
    assert_eq!(
        after - before,
        0,
        "{} allocations in 200 steps",
        after - before
    );
}
