//! The force baseline of a source particle that joins an event later is the event's start: the
//! moment tensor is the change of the forces since the event began.

mod common;
use common::ae_mock::MockProbe;
use demae::ae::{AeConfig, AeMonitor, ForceProbe, InteractionKey, ShearWaveSpeed};
use demae::engine::{Crack, CrackKind, Vec3};

const MM: f64 = 1e-3;
const DT: f64 = 0.1e-6;

fn mm(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z) * MM
}

fn crack(p: &MockProbe, step: u64, a: u32, b: u32, bond: u32) -> Crack {
    let (xa, xb) = (p.position(a), p.position(b));
    Crack {
        time: p.time(),
        step,
        position: (xa + xb) / 2.0,
        normal: (xb - xa).normalize(),
        bond_radius: MM,
        kind: CrackKind::Tensile,
        particles: [a, b],
        bond,
        force: Vec3::zeros(),
        moment: Vec3::zeros(),
    }
}

/// Spheres of radius 1 mm: A(−1, 0), B(1, 0), G(2.9, 0.5) touching B, Q(2.9, 2.5) touching G.
/// Bonds A–B (0) and B–G (1); a contact G–Q carrying 1 N along x. Crack 1 (A–B) at 1.0 µs starts
/// the event; at 1.2 µs the G–Q force changes by ΔF = (0, 1, 0) N on G (stress moving after crack
/// 1); at 1.3 µs crack 2 (B–G, at a contact of source particle B: the paper's rule) joins and G
/// becomes a source particle. Measured from the event's start, G's ΔF counts:
/// M = −sym(ΔF ⊗ L), L = contact point (2.9, 1.5) − event centre (mean of the two cracks,
/// (0.975, 0.125)) = (1.925, 1.375) mm: M_xy = −0.9625e-3, M_yy = −1.375e-3 N·m, the rest 0.
/// Measured from G's own crack, as before, the event would have no moment at all. Every other
/// interaction is internal to the source particles (A–B, B–G) and skipped. 1e-15 N·m: sums of a
/// few products of numbers of order 1e-3 (float rounding).
#[test]
fn a_source_particle_that_joins_later_is_measured_from_the_events_start() {
    let mut p = MockProbe::new();
    let (a, b, g, q) = (
        p.add_particle(mm(-1.0, 0.0, 0.0), MM),
        p.add_particle(mm(1.0, 0.0, 0.0), MM),
        p.add_particle(mm(2.9, 0.5, 0.0), MM),
        p.add_particle(mm(2.9, 2.5, 0.0), MM),
    );
    assert!(
        ((p.position(g) - p.position(b)).norm() - 2.0 * MM) < 0.0,
        "G touches B"
    );
    p.set_pair(
        InteractionKey::Bond(0),
        a,
        b,
        mm(0.0, 0.0, 0.0),
        Vec3::zeros(),
    );
    p.set_pair(
        InteractionKey::Bond(1),
        b,
        g,
        mm(1.95, 0.25, 0.0),
        Vec3::zeros(),
    );
    let gq = InteractionKey::Contact(g, q);
    let point = mm(2.9, 1.5, 0.0);
    p.set_pair(gq, g, q, point, Vec3::new(1.0, 0.0, 0.0));
    p.settle();
    let mut m = AeMonitor::new(AeConfig::new(ShearWaveSpeed::Measured { vs_m_s: 2000.0 })).unwrap();
    for k in 1..=60u64 {
        p.step(DT);
        let mut cracks = Vec::new();
        match k {
            10 => {
                p.remove(InteractionKey::Bond(0));
                cracks.push(crack(&p, k, a, b, 0));
            }
            12 => p.set_pair(gq, g, q, point, Vec3::new(1.0, 1.0, 0.0)),
            13 => {
                p.remove(InteractionKey::Bond(1));
                cracks.push(crack(&p, k, b, g, 1));
            }
            _ => {}
        }
        m.on_step(&p, &cracks, 0.0);
    }
    let cat = m.finish();
    assert_eq!(cat.events.len(), 1, "{:#?}", cat.events);
    let e = &cat.events[0];
    assert_eq!(
        (e.n_cracks(), e.n_source_particles, e.late_baselines),
        (2, 3, 0)
    );
    let t = &e.tensor;
    let tol = 1e-15;
    assert!((t.m_xy + 0.9625e-3).abs() < tol, "{t:?}");
    assert!((t.m_yy + 1.375e-3).abs() < tol, "{t:?}");
    for v in [t.m_xx, t.m_zz, t.m_xz, t.m_yz] {
        assert!(v.abs() < tol, "{t:?}");
    }
}
