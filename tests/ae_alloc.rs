//! Steady-state steps of the AE monitor allocate nothing: neither idle steps nor steps that
//! evaluate open events. Counted with a global allocator that counts this thread's allocations.

mod common;
use common::ae_mock::MockProbe;
use demae::ae::{AeConfig, AeMonitor, ForceProbe, InteractionKey, ShearWaveSpeed};
use demae::engine::{Crack, CrackKind, Vec3};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;
thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> usize {
    ALLOCS.with(|c| c.get())
}

/// A probe whose queries do not allocate either (the mock's `step` clones snapshots, so time is
/// advanced with `set_time` only; forces stay as they are after the crack).
#[test]
fn steps_with_and_without_open_events_do_not_allocate() {
    let r = 1e-3;
    let mut p = MockProbe::new();
    let a = p.add_particle(Vec3::new(-r, 0.0, 0.0), r);
    let b = p.add_particle(Vec3::new(r, 0.0, 0.0), r);
    let c = p.add_particle(Vec3::new(-3.0 * r, 0.0, 0.0), r);
    p.set_pair(InteractionKey::Bond(0), a, b, Vec3::zeros(), Vec3::x());
    p.set_pair(
        InteractionKey::Contact(a, c),
        a,
        c,
        Vec3::new(-2.0 * r, 0.0, 0.0),
        -Vec3::x(),
    );
    p.settle();
    let mut m = AeMonitor::new(AeConfig::new(ShearWaveSpeed::Measured { vs_m_s: 2000.0 })).unwrap();
    let dt = 1e-8; // 200 steps per 2 µs event duration
    let mut t = 0.0;
    let before = allocs();
    for _ in 0..1000 {
        t += dt;
        p.set_time(t);
        m.on_step(&p, &[], 0.0);
    }
    assert_eq!(allocs() - before, 0, "idle steps allocated");

    t += dt;
    p.step(0.0);
    p.set_time(t);
    p.remove(InteractionKey::Bond(0));
    p.set_pair(
        InteractionKey::Contact(a, c),
        a,
        c,
        Vec3::new(-2.0 * r, 0.0, 0.0),
        Vec3::x(),
    );
    let crack = Crack {
        time: p.time(),
        step: 0,
        position: Vec3::zeros(),
        normal: Vec3::x(),
        bond_radius: r,
        kind: CrackKind::Tensile,
        particles: [a, b],
        bond: 0,
        force: Vec3::zeros(),
        moment: Vec3::zeros(),
    };
    let pre = allocs();
    m.on_step(&p, &[crack], 0.0);
    assert!(allocs() > pre, "a new event allocates (the counter works)");
    let before = allocs();
    for _ in 0..100 {
        t += dt;
        p.set_time(t);
        m.on_step(&p, &[], 0.0);
    }
    assert_eq!(m.open_events(), 1);
    assert_eq!(allocs() - before, 0, "steps of an open event allocated");
    let cat = m.finish();
    assert!(cat.events[0].m0 > 0.0);
}
