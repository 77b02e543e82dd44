//! Moment tensors of single-crack events built on a mock engine with prescribed force changes.

mod common;
use common::ae_mock::MockProbe;
use demae::ae::{AeCatalogue, AeConfig, AeMonitor, InteractionKey, ShearWaveSpeed};
use demae::engine::{Crack, CrackKind, Vec3};

const R: f64 = 1e-3; // particle radius [m]
/// A contact of a source particle: key, source, neighbour, point, force before, ΔF (on the source).
type Contact = (InteractionKey, u32, u32, Vec3, Vec3, Vec3);

const DT: f64 = 0.6e-6; // step [s]; durations (2 µs) do not end on a step boundary

fn v(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z)
}

fn crack(
    time: f64,
    a: u32,
    b: u32,
    position: Vec3,
    normal: Vec3,
    bond: u32,
    kind: CrackKind,
) -> Crack {
    Crack {
        time,
        step: 0,
        position,
        normal,
        bond_radius: R,
        kind,
        particles: [a, b],
        bond,
        force: Vec3::zeros(),
        moment: Vec3::zeros(),
    }
}

/// vs = 2000 m/s, crack speed 0.5 vs = 1000 m/s: a crack between 1 mm particles lasts
/// 2 mm / 1000 m/s = 2 µs, i.e. the crack step and 3 more steps of 0.6 µs.
fn monitor() -> AeMonitor {
    AeMonitor::new(AeConfig::new(ShearWaveSpeed::Measured { vs_m_s: 2000.0 })).unwrap()
}

/// Runs one crack of bond 0 between particles 0 and 1 at the crack point `at`: before the crack
/// every interaction has its `before` force; at the crack step the bond is removed and each
/// listed contact's force on its source particle changes by `scale[k] · ΔF`; then 6 more steps
/// (past the event's end) with the last scale. Returns the catalogue.
fn run(
    probe: &mut MockProbe,
    contacts: &[Contact],
    at: Vec3,
    kind: CrackKind,
    scales: &[f64],
) -> AeCatalogue {
    for &(key, p, q, point, before, _) in contacts {
        probe.set_pair(key, p, q, point, before);
    }
    probe.settle();
    let mut m = monitor();
    for k in 0..4 {
        probe.step(DT);
        m.on_step(&*probe, &[], 0.0);
        assert_eq!(m.open_events(), 0, "no event before the crack (step {k})");
    }
    for (n, &s) in scales
        .iter()
        .chain(std::iter::repeat_n(scales.last().unwrap(), 6))
        .enumerate()
    {
        probe.step(DT);
        let cracks = if n == 0 {
            probe.remove(InteractionKey::Bond(0));
            vec![crack(
                probe_time(probe),
                0,
                1,
                at,
                v(1.0, 0.0, 0.0),
                0,
                kind,
            )]
        } else {
            vec![]
        };
        for &(key, p, q, point, before, df) in contacts {
            probe.set_pair(key, p, q, point, before + df * s);
        }
        m.on_step(&*probe, &cracks, 1e-3);
    }
    m.finish()
}

fn probe_time(p: &MockProbe) -> f64 {
    use demae::ae::ForceProbe;
    p.time()
}

/// Two source particles A (0) and B (1) side by side along x, bonded at the origin, each with two
/// outer contacts. Returns the probe and the contacts.
fn pair() -> (MockProbe, Vec<Contact>) {
    let mut p = MockProbe::new();
    let a = p.add_particle(v(-R, 0.0, 0.0), R);
    let b = p.add_particle(v(R, 0.0, 0.0), R);
    let c = p.add_particle(v(-3.0 * R, 0.0, 0.0), R);
    let d = p.add_particle(v(3.0 * R, 0.0, 0.0), R);
    let e = p.add_particle(v(-R, 2.0 * R, 0.0), R);
    let f = p.add_particle(v(R, 0.0, 2.0 * R), R);
    // The bond pulls A towards B with 10 N (tension); the neighbours hold it.
    p.set_pair(
        InteractionKey::Bond(0),
        a,
        b,
        v(0.0, 0.0, 0.0),
        v(10.0, 0.0, 0.0),
    );
    let contacts = vec![
        (
            InteractionKey::Contact(0, 2),
            a,
            c,
            v(-2.0 * R, 0.0, 0.0),
            v(-10.0, 0.0, 0.0),
            v(3.0, -1.0, 2.0),
        ),
        (
            InteractionKey::Contact(1, 3),
            b,
            d,
            v(2.0 * R, 0.0, 0.0),
            v(10.0, 0.0, 0.0),
            v(-4.0, 0.5, 1.0),
        ),
        (
            InteractionKey::Contact(0, 4),
            a,
            e,
            v(-R, R, 0.0),
            v(0.0, -1.0, 0.0),
            v(0.5, 2.0, -1.0),
        ),
        (
            InteractionKey::Contact(1, 5),
            b,
            f,
            v(R, 0.0, R),
            v(0.0, 0.0, -1.0),
            v(1.0, -2.0, 3.0),
        ),
    ];
    (p, contacts)
}

/// Prescribed ΔF (on the source particle) at known contact points, crack (= event centre) at the
/// origin. By hand, with `M_ij = −Σ ΔF_i L_j` then symmetrised (see `demae::ae::moment`):
///
/// ```text
/// Σ ΔF⊗L = R·[[−13.5, 0.5, 1], [−1, 2, −2], [2, −1, 3]]
/// M      = R·sym([[13.5, −0.5, −1], [1, −2, 2], [−2, 1, −3]])
///        = R·(xx 13.5, yy −2, zz −3, xy 0.25, xz −1.5, yz 1.5)
/// M0     = R·sqrt((13.5² + 2² + 3² + 2(0.25² + 1.5² + 1.5²)) / 2) = R·sqrt(102.1875)
/// Mw     = (2/3) log10 M0 − 6
/// ```
///
/// The forces ramp 0.5, 1.0, 0.8 × ΔF over the event: the event's tensor must be the one of the
/// full ΔF (largest M0). The bond between the two source particles is internal and does not count.
/// Tolerance 1e-12 relative: a few dozen float operations and a 3×3 symmetric eigen-solve, each
/// exact to ~1e-16 relative; nothing statistical.
#[test]
fn prescribed_force_changes_give_the_analytic_tensor() {
    let (mut p, contacts) = pair();
    let cat = run(
        &mut p,
        &contacts,
        v(0.0, 0.0, 0.0),
        CrackKind::Tensile,
        &[0.5, 1.0, 0.8],
    );
    assert_eq!(cat.events.len(), 1);
    let e = &cat.events[0];
    let t = e.tensor;
    let expect = [13.5, -2.0, -3.0, 0.25, -1.5, 1.5].map(|x| x * R);
    let got = [t.m_xx, t.m_yy, t.m_zz, t.m_xy, t.m_xz, t.m_yz];
    for (g, x) in got.iter().zip(expect) {
        assert!((g - x).abs() <= 1e-12 * 13.5 * R, "component {g} vs {x}");
    }
    let m0 = R * 102.1875f64.sqrt();
    assert!((e.m0 / m0 - 1.0).abs() < 1e-12, "M0 {} vs {m0}", e.m0);
    // eq. (10) from the eigenvalues gives the same M0
    let from_eig = (e.eigenvalues.iter().map(|l| l * l).sum::<f64>() / 2.0).sqrt();
    assert!((from_eig / m0 - 1.0).abs() < 1e-12);
    let mw = 2.0 / 3.0 * m0.log10() - 6.0;
    assert!((e.mw - mw).abs() < 1e-12, "Mw {} vs {mw}", e.mw);
    // The peak is the second step of the event (scale 1.0): crack at step 5, peak at step 6
    // (time a sum of six 0.6 µs steps: rounding ~1e-21 s).
    assert!((e.peak_time - 6.0 * DT).abs() < 1e-15);
    assert_eq!(e.n_tensile, 1);
    assert_eq!(e.n_source_particles, 2);
    assert!(!e.truncated);
    // Duration 2 mm / 1000 m/s = 2 µs after the crack (rounding of sums of 0.6 µs: ~1e-21 s).
    assert!((e.end_time - e.start_time - 2e-6).abs() < 1e-15);
    // Evaluated at 3.0, 3.6, 4.2, 4.8 µs; the end is 5.0 µs.
    assert_eq!(e.steps_evaluated, 4);
}

/// A contact between the two source particles (next to their bond) is internal to the source:
/// summed from both sides its change cancels by Newton's third law, and the model skips it. Adding
/// one with a large force change must leave the tensor unchanged (bit for bit: it is skipped, not
/// cancelled numerically).
#[test]
fn internal_contact_between_source_particles_does_not_count() {
    let (mut p, contacts) = pair();
    let base = run(
        &mut p,
        &contacts,
        v(0.0, 0.0, 0.0),
        CrackKind::Tensile,
        &[1.0],
    );
    let (mut p, mut contacts) = pair();
    contacts.push((
        InteractionKey::Contact(0, 1),
        0,
        1,
        v(0.0, 0.3 * R, 0.0),
        v(-1.0, 0.0, 0.0),
        v(-50.0, 20.0, 7.0),
    ));
    let with = run(
        &mut p,
        &contacts,
        v(0.0, 0.0, 0.0),
        CrackKind::Tensile,
        &[1.0],
    );
    assert_eq!(base.events[0].tensor, with.events[0].tensor);
    assert_eq!(base.events[0].m0, with.events[0].m0);
}

/// Pure tensile opening across the plane x = 0 (normal x): after the bond breaks, A and B push
/// their outer neighbours away, 3 N along the normal, 1 N sideways (the ratio λ/(λ+2μ) = 1/3 of a
/// Poisson solid, λ = μ). Expected `M = 4R·diag(3, 1, 1)` N·m: positive trace; ISO = 500/9 %,
/// CLVD = 400/9 %, DC = 0 (Vavryčuk 2015 for a tensile crack with λ = μ). Tolerance 1e-9 % on
/// percentages: rounding of the eigen-solve (~1e-16 relative) amplified by at most ~10.
#[test]
fn tensile_opening_has_a_positive_isotropic_part() {
    let mut p = MockProbe::new();
    let a = p.add_particle(v(-R, 0.0, 0.0), R);
    let b = p.add_particle(v(R, 0.0, 0.0), R);
    p.set_pair(
        InteractionKey::Bond(0),
        a,
        b,
        v(0.0, 0.0, 0.0),
        v(10.0, 0.0, 0.0),
    );
    let mut contacts = Vec::new();
    let mut next = 2u32;
    for (src, sx) in [(a, -1.0), (b, 1.0)] {
        // outer contact along the normal, and four lateral contacts (±y, ±z)
        let sides = [
            (v(sx * 2.0 * R, 0.0, 0.0), v(-sx * 3.0, 0.0, 0.0)),
            (v(sx * R, R, 0.0), v(0.0, -1.0, 0.0)),
            (v(sx * R, -R, 0.0), v(0.0, 1.0, 0.0)),
            (v(sx * R, 0.0, R), v(0.0, 0.0, -1.0)),
            (v(sx * R, 0.0, -R), v(0.0, 0.0, 1.0)),
        ];
        for (point, df) in sides {
            let q = p.add_particle(point * 2.0 - p_pos(&p, src), R);
            contacts.push((
                InteractionKey::Contact(src.min(q), src.max(q)),
                src,
                q,
                point,
                Vec3::zeros(),
                df,
            ));
            next += 1;
        }
    }
    assert_eq!(next, 12);
    let cat = run(
        &mut p,
        &contacts,
        v(0.0, 0.0, 0.0),
        CrackKind::Tensile,
        &[1.0],
    );
    let e = &cat.events[0];
    let t = e.tensor;
    for (g, x) in [t.m_xx, t.m_yy, t.m_zz]
        .iter()
        .zip([12.0 * R, 4.0 * R, 4.0 * R])
    {
        assert!((g - x).abs() < 1e-12 * R, "{g} vs {x}");
    }
    assert!(t.m_xy.abs() < 1e-15 && t.m_xz.abs() < 1e-15 && t.m_yz.abs() < 1e-15);
    assert!(t.m_xx + t.m_yy + t.m_zz > 0.0, "opening must be explosive");
    let d = e.decomposition;
    assert!((d.iso_pct - 500.0 / 9.0).abs() < 1e-9, "{d:?}");
    assert!((d.clvd_pct - 400.0 / 9.0).abs() < 1e-9, "{d:?}");
    assert!(d.dc_pct.abs() < 1e-9, "{d:?}");
}

fn p_pos(p: &MockProbe, i: u32) -> Vec3 {
    use demae::ae::ForceProbe;
    p.position(i)
}

/// Pure shear slip on the plane z = 0: A (above) slides +x over B (below); their outer
/// neighbours resist with ∓2 N along x at ±2R. `M_xz = M_zx = 4 N · R` after symmetrising;
/// eigenvalues (4R, 0, −4R) → DC = 100 %, trace 0. Tolerance 1e-9 %: float rounding only.
#[test]
fn shear_slip_is_a_double_couple() {
    let mut p = MockProbe::new();
    let a = p.add_particle(v(0.0, 0.0, R), R);
    let b = p.add_particle(v(0.0, 0.0, -R), R);
    let c = p.add_particle(v(0.0, 0.0, 3.0 * R), R);
    let d = p.add_particle(v(0.0, 0.0, -3.0 * R), R);
    p.set_pair(
        InteractionKey::Bond(0),
        a,
        b,
        v(0.0, 0.0, 0.0),
        v(-5.0, 0.0, 0.0),
    );
    let contacts = vec![
        (
            InteractionKey::Contact(a, c),
            a,
            c,
            v(0.0, 0.0, 2.0 * R),
            v(5.0, 0.0, 0.0),
            v(-2.0, 0.0, 0.0),
        ),
        (
            InteractionKey::Contact(b, d),
            b,
            d,
            v(0.0, 0.0, -2.0 * R),
            v(-5.0, 0.0, 0.0),
            v(2.0, 0.0, 0.0),
        ),
    ];
    let cat = run(
        &mut p,
        &contacts,
        v(0.0, 0.0, 0.0),
        CrackKind::Shear,
        &[1.0],
    );
    let e = &cat.events[0];
    assert!((e.tensor.m_xz - 4.0 * R).abs() < 1e-15, "{:?}", e.tensor);
    assert!((e.m0 - 4.0 * R).abs() < 1e-15);
    assert!((e.eigenvalues[0] - 4.0 * R).abs() < 1e-15 && e.eigenvalues[1].abs() < 1e-15);
    let d = e.decomposition;
    assert!((d.dc_pct - 100.0).abs() < 1e-9, "{d:?}");
    assert!(d.iso_pct.abs() < 1e-9 && d.clvd_pct.abs() < 1e-9, "{d:?}");
    assert_eq!((e.n_shear, e.n_tensile), (1, 0));
}
