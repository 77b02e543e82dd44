//! The same-event rule (paper Figs. 4 and 5), its three criteria separately, the two-event case,
//! the idle cost, finish(), and events.csv.

mod common;
use common::ae_mock::MockProbe;
use demae::ae::config::SameEventRule;
use demae::ae::{AeCatalogue, AeConfig, AeMonitor, ForceProbe, InteractionKey, ShearWaveSpeed};
use demae::engine::{Crack, CrackKind, Vec3};

const MM: f64 = 1e-3;
const US: f64 = 1e-6;
/// Step length. Event ends below are never within 0.05 µs of a step time, so the float sums of
/// step times cannot move a crack across an end.
const DT: f64 = 0.1 * US;

fn mm(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z) * MM
}

/// vs = 2000 m/s, crack speed 1000 m/s: a crack between 1 mm spheres (zone radius = diameter
/// = 2 mm) lasts 2 µs.
fn monitor(rule: SameEventRule) -> AeMonitor {
    let mut c = AeConfig::new(ShearWaveSpeed::Measured { vs_m_s: 2000.0 });
    c.same_event_rule = rule;
    AeMonitor::new(c).unwrap()
}

/// A mock specimen of 1 mm spheres and the bonds between given pairs (bond index = position in
/// `bonds`, bond point = midpoint, 1 N tension).
struct Scene {
    probe: MockProbe,
    bonds: Vec<(u32, u32)>,
}

impl Scene {
    fn new(centres_mm: &[(f64, f64, f64)], bonds: &[(u32, u32)]) -> Self {
        let mut probe = MockProbe::new();
        for &(x, y, z) in centres_mm {
            probe.add_particle(mm(x, y, z), MM);
        }
        for (k, &(a, b)) in bonds.iter().enumerate() {
            let mid = (probe.position(a) + probe.position(b)) / 2.0;
            let n = (probe.position(b) - probe.position(a)).normalize();
            probe.set_pair(InteractionKey::Bond(k as u32), a, b, mid, n);
        }
        probe.settle();
        Scene {
            probe,
            bonds: bonds.to_vec(),
        }
    }

    /// Adds a contact (zero force) between `a` and `b` in both snapshots.
    fn touch(&mut self, a: u32, b: u32) {
        let mid = (self.probe.position(a) + self.probe.position(b)) / 2.0;
        self.probe.set_pair(
            InteractionKey::Contact(a.min(b), a.max(b)),
            a,
            b,
            mid,
            Vec3::zeros(),
        );
        self.probe.settle();
    }

    fn midpoint(&self, bond: u32) -> Vec3 {
        let (a, b) = self.bonds[bond as usize];
        (self.probe.position(a) + self.probe.position(b)) / 2.0
    }

    /// Steps the scene `n_steps` times; at step `k` breaks the bonds scheduled for `k`.
    /// Returns the catalogue and the crack ids in the order the cracks were made.
    fn run(self, schedule: &[(usize, u32)], n_steps: usize) -> AeCatalogue {
        self.run_with(SameEventRule::default(), schedule, n_steps)
    }

    fn run_with(
        mut self,
        rule: SameEventRule,
        schedule: &[(usize, u32)],
        n_steps: usize,
    ) -> AeCatalogue {
        let mut m = monitor(rule);
        for k in 1..=n_steps {
            self.probe.step(DT);
            let mut cracks = Vec::new();
            for &(_, bond) in schedule.iter().filter(|(s, _)| *s == k) {
                let (a, b) = self.bonds[bond as usize];
                self.probe.remove(InteractionKey::Bond(bond));
                cracks.push(Crack {
                    time: self.probe.time(),
                    step: k as u64,
                    position: self.midpoint(bond),
                    normal: (self.probe.position(b) - self.probe.position(a)).normalize(),
                    bond_radius: MM,
                    kind: if bond % 2 == 0 {
                        CrackKind::Tensile
                    } else {
                        CrackKind::Shear
                    },
                    particles: [a, b],
                    bond,
                    force: Vec3::zeros(),
                    moment: Vec3::zeros(),
                });
            }
            // axial strain proxy: 1e-3 per µs
            m.on_step(&self.probe, &cracks, self.probe.time() / US * 1e-3);
        }
        m.finish()
    }
}

/// The paper's Figs. 4 and 5, in the plane z = 0 (mm, spheres of radius 1 mm):
///
/// ```text
///   A(-1,0)–B(1,0)   crack 1 at (0,0),        t = 1.0 µs, zone radius 2 mm, T1 ends 3.0 µs
///   J(-1,-6)–K(1,-6) crack 5 at (0,-6),       t = 1.5 µs: within T1, 6 mm away (outside zone)
///   B–G(2,1.732)     crack 2 at (1.5,0.866),  t = 2.0 µs: 1.73 mm from crack 1, B a source
///                                              → joins; the end becomes 2.0 + 2 = 4.0 µs (T0)
///   G–H(4,1.732)     crack 3 at (3,1.732),    t = 3.5 µs: after T1 but within T0; 3.46 mm from
///                                              crack 1 but 1.73 mm from crack 2 (inside the
///                                              union); G a source → joins; end 5.5 µs
///   A–I(-2,-1.732)   crack 4 at (-1.5,-0.866), t = 6.0 µs: 1.73 mm from crack 1, A a source,
///                                              but after the event's end (5.5 µs) → new event
/// ```
///
/// Occurrence order 1, 5, 2, 3, 4. Expected: one event {1, 2, 3}, and separate events {5}, {4}.
#[test]
fn figs_4_and_5_scenario() {
    //               A              B             G                 H                J             K               I
    let centres = [
        (-1.0, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (2.0, 1.732, 0.0),
        (4.0, 1.732, 0.0),
        (-1.0, -6.0, 0.0),
        (1.0, -6.0, 0.0),
        (-2.0, -1.732, 0.0),
    ];
    let (a, b, g, h, j, k, i) = (0, 1, 2, 3, 4, 5, 6);
    // bond indices: 0 = crack 1, 1 = crack 5, 2 = crack 2, 3 = crack 3, 4 = crack 4
    let bonds = [(a, b), (j, k), (b, g), (g, h), (a, i)];
    let scene = Scene::new(&centres, &bonds);

    // Geometry checks, so the test fails loudly if the construction drifts from the figures.
    let c1 = scene.midpoint(0);
    let zone = 2.0 * MM;
    assert!(
        (scene.midpoint(2) - c1).norm() < zone,
        "crack 2 inside crack 1's zone"
    );
    assert!(
        (scene.midpoint(3) - c1).norm() > zone,
        "crack 3 outside crack 1's zone ..."
    );
    assert!(
        (scene.midpoint(3) - scene.midpoint(2)).norm() < zone,
        "... but inside crack 2's"
    );
    assert!(
        (scene.midpoint(4) - c1).norm() < zone,
        "crack 4 inside crack 1's zone"
    );
    assert!(
        (scene.midpoint(1) - c1).norm() > zone,
        "crack 5 outside crack 1's zone"
    );

    // steps of 0.1 µs: crack 1 at 1.0, crack 5 at 1.5, crack 2 at 2.0, crack 3 at 3.5, crack 4 at 6.0 µs
    let schedule = [(10, 0), (15, 1), (20, 2), (35, 3), (60, 4)];
    let mids: Vec<Vec3> = (0..5).map(|k| scene.midpoint(k)).collect();
    let cat = scene.run(&schedule, 90);

    // crack ids are the order of arrival: 0 = crack 1, 1 = crack 5, 2 = crack 2, 3 = crack 3, 4 = crack 4
    assert_eq!(cat.events.len(), 3, "{:#?}", cat.events);
    assert_eq!(
        cat.events[0].crack_ids,
        vec![0, 2, 3],
        "event of cracks 1, 2, 3"
    );
    assert_eq!(cat.events[1].crack_ids, vec![1], "crack 5 alone");
    assert_eq!(cat.events[2].crack_ids, vec![4], "crack 4 alone");
    assert_eq!(cat.crack_event, vec![0, 1, 0, 0, 2]);
    assert_eq!(cat.ambiguous_cracks, 0);

    let e = &cat.events[0];
    // Times are sums of 0.1 µs steps: rounding ~1e-21 s; 1e-12 s is far below a step.
    assert!((e.start_time - 1.0 * US).abs() < 1e-12);
    assert!(
        (e.end_time - 5.5 * US).abs() < 1e-12,
        "T0 covers crack 3's own duration"
    );
    assert!((e.axial_strain_start - 1.0e-3).abs() < 1e-12);
    let centre = (mids[0] + mids[2] + mids[3]) / 3.0;
    for (got, want) in e.centre.iter().zip(centre.iter()) {
        assert!(
            (got - want).abs() < 1e-15,
            "centre is the mean of the cracks"
        );
    }
    assert_eq!(e.n_source_particles, 4); // A, B (crack 1), G (crack 2), H (crack 3)
    assert_eq!((e.n_tensile, e.n_shear), (2, 1));
    assert!(cat.events.iter().all(|e| !e.truncated));
}

/// Rule 3 alone: a crack inside the zone and within the duration, between two particles that are
/// neither source particles nor their neighbours, starts its own event. P(0, 1.8, ±1) are 2.29 mm
/// from A and B (not touching 1 mm spheres); their bond's midpoint is 1.8 mm from crack 1.
#[test]
fn a_crack_not_linked_to_the_source_particles_starts_its_own_event() {
    let centres = [
        (-1.0, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (0.0, 1.8, 1.0),
        (0.0, 1.8, -1.0),
    ];
    let scene = Scene::new(&centres, &[(0, 1), (2, 3)]);
    assert!((scene.midpoint(1) - scene.midpoint(0)).norm() < 2.0 * MM);
    let cat = scene.run(&[(10, 0), (12, 1)], 60);
    assert_eq!(cat.crack_event, vec![0, 1]);
}

/// Same geometry, but P is a neighbour of source particle B (a contact between them): under the
/// paper's rule (the default, `contacts`) the crack P–P' is not at a contact of A or B, so it
/// starts its own event; under the wider `neighbours` rule it joins.
#[test]
fn a_crack_at_a_neighbour_of_a_source_particle_joins_only_under_the_wider_rule() {
    let centres = [
        (-1.0, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (0.0, 1.8, 1.0),
        (0.0, 1.8, -1.0),
    ];
    let make = || {
        let mut scene = Scene::new(&centres, &[(0, 1), (2, 3)]);
        scene.touch(1, 2);
        scene
    };
    let cat = make().run(&[(10, 0), (12, 1)], 60);
    assert_eq!(cat.same_event_rule, SameEventRule::Contacts);
    assert_eq!(cat.crack_event, vec![0, 1]);
    let cat = make().run_with(SameEventRule::Neighbours, &[(10, 0), (12, 1)], 60);
    assert_eq!(cat.crack_event, vec![0, 0]);
    assert_eq!(cat.events[0].n_source_particles, 4);
}

/// A crack that fits two open events joins the earliest one (lowest id) and is counted as
/// ambiguous. E0: crack A–B at the origin (t = 1.0 µs); E1: crack C–D at (2.5, 0, 0) (t = 1.5 µs,
/// 2.5 mm from E0's crack: its own event). The crack B–C at (1.75, −0.5, 0) (t = 2.0 µs) is 1.82 mm
/// from E0's crack and 0.90 mm from E1's, and involves a source particle of each.
#[test]
fn a_crack_fitting_two_events_joins_the_earliest() {
    let centres = [
        (-1.0, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (2.5, -1.0, 0.0),
        (2.5, 1.0, 0.0),
    ];
    let scene = Scene::new(&centres, &[(0, 1), (2, 3), (1, 2)]);
    let cat = scene.run(&[(10, 0), (15, 1), (20, 2)], 60);
    assert_eq!(cat.crack_event, vec![0, 1, 0]);
    assert_eq!(cat.ambiguous_cracks, 1);
    assert_eq!(cat.events[0].crack_ids, vec![0, 2]);
}

/// With no open event, `on_step` must not query the engine at all (the cost target of < 10 % of
/// a DEM step is met trivially: two comparisons). After an event has closed, idle steps are free
/// again.
#[test]
fn idle_steps_do_not_query_the_engine() {
    let centres = [(-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)];
    let mut scene = Scene::new(&centres, &[(0, 1)]);
    let mut m = monitor(SameEventRule::default());
    for _ in 0..100 {
        scene.probe.step(DT);
        m.on_step(&scene.probe, &[], 0.0);
    }
    assert_eq!(scene.probe.query_count(), 0);
    scene.probe.step(DT);
    scene.probe.remove(InteractionKey::Bond(0));
    let c = Crack {
        time: scene.probe.time(),
        step: 101,
        position: Vec3::zeros(),
        normal: Vec3::x(),
        bond_radius: MM,
        kind: CrackKind::Tensile,
        particles: [0, 1],
        bond: 0,
        force: Vec3::zeros(),
        moment: Vec3::zeros(),
    };
    m.on_step(&scene.probe, &[c], 0.0);
    assert_eq!(m.open_events(), 1);
    for _ in 0..30 {
        // 3 µs > the 2 µs duration
        scene.probe.step(DT);
        m.on_step(&scene.probe, &[], 0.0);
    }
    assert_eq!(m.open_events(), 0);
    let after_close = scene.probe.query_count();
    assert!(after_close > 0);
    for _ in 0..100 {
        scene.probe.step(DT);
        m.on_step(&scene.probe, &[], 0.0);
    }
    assert_eq!(scene.probe.query_count(), after_close);
    let cat = m.finish();
    assert_eq!(cat.events.len(), 1);
    assert!(!cat.events[0].truncated);
}

/// `finish` closes an event whose duration has not ended and marks it truncated.
#[test]
fn finish_closes_open_events_as_truncated() {
    let scene = Scene::new(&[(-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)], &[(0, 1)]);
    let cat = scene.run(&[(10, 0)], 12); // 0.2 µs after the crack, of 2 µs
    assert_eq!(cat.events.len(), 1);
    assert!(cat.events[0].truncated);
}

/// events.csv: the header, one row per event, 26 columns, positions in mm.
#[test]
fn events_csv_has_one_row_per_event_in_mm() {
    let centres = [
        (-1.0, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (0.0, 1.8, 1.0),
        (0.0, 1.8, -1.0),
    ];
    let scene = Scene::new(&centres, &[(0, 1), (2, 3)]);
    let cat = scene.run(&[(10, 0), (12, 1)], 60);
    let text = demae::output::ae_files::events_csv(&cat);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], demae::output::ae_files::EVENTS_CSV_HEADER);
    assert_eq!(lines.len(), 1 + cat.events.len());
    let cols: Vec<&str> = lines[2].split(',').collect();
    assert_eq!(cols.len(), lines[0].split(',').count());
    assert_eq!(cols.len(), 29);
    // the internal bonds are skipped: no moment, so both magnitudes are −∞ (the 2D conversion's
    // known answer is tested in `ae::moment`); the source diameter is the spheres' 2 mm
    assert_eq!((cols[12], cols[26]), ("-inf", "-inf"));
    assert_eq!(cols[27], "2.0000");
    // event 1 is the crack P–Q at (0, 1.8, 0) mm; printed with 6 decimals
    let y_mm: f64 = cols[6].parse().unwrap();
    assert!((y_mm - 1.8).abs() < 1e-6);
    assert_eq!(cols[8], "1"); // n_cracks
    assert_eq!(
        demae::output::ae_files::crack_events_csv(&cat),
        "crack_id,event_id\n0,0\n1,1\n"
    );
}
