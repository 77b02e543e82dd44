//! The membrane as a boundary that the engine steps: the same bits as the old side channel
//! (membrane stepped by hand, its forces put in `ext_force`), the same bits for 1 and 2 threads,
//! and a critical timestep that follows the membrane's contact stiffness.
mod common;
use common::*;
use demae::engine::membrane::{closest_point_on_triangle, Membrane, MembraneSpec};
use demae::engine::*;
use demae::specimen::{bonding::install_bonds, pack::jittered_lattice};
use std::f64::consts::PI;

/// A bonded cylinder of spheres (radii 1.0–1.67 mm) between two platens at z = 0 and z = h,
/// and the radius of a membrane whose facets overlap the outermost spheres by about 5 µm.
fn pack() -> (Particles, Vec<Bond>, Vec<Wall>, f64, f64) {
    let (n, nz) = (8, 5);
    let lat = jittered_lattice(n, n, nz, 1e-3, 1.67, T2.rho, 0.05, 11);
    let spacing = 2.0 * 1.67e-3;
    let c = 0.5 * n as f64 * spacing;
    let rc = c - 0.2 * spacing;
    let mut p = Particles::new();
    let mut rmax: f64 = 0.0;
    for i in 0..lat.len() {
        let x = lat.pos[i] - Vec3::new(c, c, 0.0);
        let rho = x.x.hypot(x.y) + lat.radius[i];
        if rho < rc {
            p.add_sphere(x, lat.radius[i], T2.rho);
            rmax = rmax.max(rho);
        }
    }
    let b = install_bonds(&p, &bond_model(), 1.5, 11);
    let h = nz as f64 * spacing;
    let walls = vec![
        Wall::plane(Vec3::zeros(), Vec3::z(), 0.0),
        Wall::plane(Vec3::new(0.0, 0.0, h), -Vec3::z(), 0.0),
    ];
    (p, b, walls, rmax - 5e-6, h)
}

fn spec(radius: f64) -> MembraneSpec {
    MembraneSpec {
        radius,
        pressure: 2e6,
        ..MembraneSpec::default()
    }
}

struct Run {
    pos: Vec<Vec3>,
    vertices: Vec<Vec3>,
    energy: Energy,
    contacts: usize,
}

/// `steps` steps with the membrane added as a boundary.
fn run_boundary(threads: usize, ts: Timestep, steps: u64) -> Run {
    let (p, b, walls, rm, h) = pack();
    let mut cfg = config(0.7, ts);
    cfg.threads = Some(threads);
    let mut e = Engine::new(p, b, walls, cfg).unwrap();
    let id = e
        .add_boundary(Box::new(Membrane::new(&spec(rm), 0.0, h).unwrap()))
        .unwrap();
    let mut contacts = 0;
    e.run_with(steps, |e| {
        contacts = contacts.max(e.boundary::<Membrane>(id).unwrap().contacts());
        true
    })
    .unwrap();
    let m = e.boundary::<Membrane>(id).unwrap();
    Run {
        pos: e.particles.pos.clone(),
        vertices: m.vertices().to_vec(),
        energy: e.energy(),
        contacts,
    }
}

/// The same with the membrane stepped by hand after every step, its forces in `ext_force`: what
/// the triaxial procedure did before the membrane was a boundary.
fn run_side_channel(ts: Timestep, steps: u64) -> Run {
    let (p, b, walls, rm, h) = pack();
    let mut e = Engine::new(p, b, walls, config(0.7, ts)).unwrap();
    let mut m = Membrane::new(&spec(rm), 0.0, h).unwrap();
    let step_membrane = |e: &mut Engine, m: &mut Membrane| {
        let zb = e.walls()[0].plane_z().unwrap();
        let zt = e.walls()[1].plane_z().unwrap();
        let mut f = std::mem::take(&mut e.particles.ext_force);
        f.iter_mut().for_each(|x| *x = Vec3::zeros());
        m.step_with(&e.particles, e.dt(), zb, zt, &mut f);
        e.particles.ext_force = f;
    };
    step_membrane(&mut e, &mut m);
    let mut contacts = 0;
    e.run_with(steps, |e| {
        step_membrane(e, &mut m);
        contacts = contacts.max(m.contacts());
        true
    })
    .unwrap();
    Run {
        pos: e.particles.pos.clone(),
        vertices: m.vertices().to_vec(),
        energy: e.energy(),
        contacts,
    }
}

#[test]
fn boundary_is_bit_identical_for_1_and_2_threads_and_to_the_side_channel() {
    let steps = 400;
    let auto = Timestep::Auto { safety: 0.8 };
    let one = run_boundary(1, auto, steps);
    let two = run_boundary(2, auto, steps);
    assert!(
        one.contacts > 20,
        "the membrane presses the pack ({} contacts)",
        one.contacts
    );
    assert!(one.pos.len() > 150, "{} spheres", one.pos.len());
    assert_eq!(one.pos, two.pos, "positions, 1 vs 2 threads");
    assert_eq!(one.vertices, two.vertices, "membrane nodes, 1 vs 2 threads");
    assert_eq!(one.energy, two.energy, "energy books, 1 vs 2 threads");

    // with one fixed timestep for both (the side channel's engine does not know the membrane's
    // stiffness, so its automatic timestep would differ), the boundary reproduces the side channel
    // bit for bit: same forces in the same order, and its work booked as external work
    let dt = {
        let (p, b, walls, rm, h) = pack();
        let mut e = Engine::new(p, b, walls, config(0.7, auto)).unwrap();
        e.add_boundary(Box::new(Membrane::new(&spec(rm), 0.0, h).unwrap()))
            .unwrap();
        0.5 * e.dt_critical()
    };
    let a = run_boundary(2, Timestep::Fixed(dt), steps);
    let b = run_side_channel(Timestep::Fixed(dt), steps);
    assert!(a.contacts > 20);
    assert_eq!(a.pos, b.pos, "positions, boundary vs side channel");
    assert_eq!(
        a.vertices, b.vertices,
        "membrane nodes, boundary vs side channel"
    );
    assert_eq!(a.energy, b.energy, "energy books, boundary vs side channel");
    assert!(
        a.energy.work_external != 0.0,
        "the membrane does work on the spheres"
    );
}

/// One free sphere of radius r pressed 2 µm into the middle of a facet of a membrane of contact
/// modulus `e_c`, platens far away: its only stiffness is the membrane's.
fn lone_sphere(e_c: f64) -> (Engine, BoundaryId, f64, usize) {
    let h = 0.02;
    let ms = MembraneSpec {
        radius: 0.01,
        pressure: 0.0,
        contact_modulus: e_c,
        ..MembraneSpec::default()
    };
    let m = Membrane::new(&ms, 0.0, h).unwrap();
    // the facet nearest mid-height: sphere centre on its inward normal through the centroid
    let tris = m.triangles();
    let x = m.vertices();
    let t = (0..tris.len())
        .min_by(|&a, &b| {
            let za = (x[tris[a][0] as usize].z - 0.5 * h).abs();
            let zb = (x[tris[b][0] as usize].z - 0.5 * h).abs();
            za.total_cmp(&zb)
        })
        .unwrap();
    let [a, b, c] = tris[t].map(|i| x[i as usize]);
    let n_out = (b - a).cross(&(c - a)).normalize();
    let r = 1.3e-3;
    let centre = (a + b + c) / 3.0 - n_out * (r - 2e-6);
    let mut p = Particles::new();
    p.add_sphere(centre, r, T2.rho);
    let skin = 1e-4;
    // the facets within the skin of the sphere's surface, by brute force
    let near = tris
        .iter()
        .filter(|tri| {
            let [a, b, c] = tri.map(|i| x[i as usize]);
            let (q, _, _) = closest_point_on_triangle(&centre, &a, &b, &c);
            (centre - q).norm() < r + skin
        })
        .count();
    let walls = vec![
        Wall::plane(Vec3::zeros(), Vec3::z(), 0.0),
        Wall::plane(Vec3::new(0.0, 0.0, h), -Vec3::z(), 0.0),
    ];
    let mut cfg = config(0.0, Timestep::Auto { safety: 0.8 });
    cfg.skin = skin;
    let mut e = Engine::new(p, vec![], walls, cfg).unwrap();
    assert!(
        e.dt_critical().is_infinite(),
        "nothing touches the sphere yet"
    );
    let id = e.add_boundary(Box::new(m)).unwrap();
    (e, id, r, near)
}

#[test]
fn critical_timestep_follows_a_stiff_membrane_and_the_run_stays_stable() {
    let (soft, _, r, n_soft) = lone_sphere(T2.e_particle);
    let (mut stiff, id, _, n) = lone_sphere(1000.0 * T2.e_particle);
    assert_eq!(n, n_soft);
    assert!((1..=6).contains(&n), "{n} facets near the sphere");
    let mass = stiff.particles.mass[0];
    // the bound: kt = 2·n·π·R·E_c (each near facet a full spring between two movable bodies)
    for (e, e_c) in [(&soft, T2.e_particle), (&stiff, 1000.0 * T2.e_particle)] {
        let k = 2.0 * n as f64 * PI * r * e_c;
        let want = 2.0 / (k / mass).sqrt();
        // the same formula evaluated in a different order: a few ulps
        assert!(
            (e.dt_critical() / want - 1.0).abs() < 1e-12,
            "dt_crit {} vs 2/√(kt/m) {want}",
            e.dt_critical()
        );
    }
    // 1000× stiffer: √1000 shorter
    let ratio = soft.dt_critical() / stiff.dt_critical();
    assert!((ratio / 1000f64.sqrt() - 1.0).abs() < 1e-12, "{ratio}");
    // the timestep of the soft membrane is refused for the stiff one
    let refused = stiff.set_timestep(Timestep::Fixed(0.8 * soft.dt_critical()));
    assert!(matches!(
        refused,
        Err(EngineError::TimestepAboveCritical { .. })
    ));
    // stable at 0.8 × its own critical step: no damping on the sphere, so its energy can only
    // come from the 2 µm overlap's strain energy ½·k·δ² (the membrane nodes are damped and carry
    // no pressure); the kinetic energy of central differences' half-step velocities exceeds the
    // energy by up to 1/(1 − (ω·dt/2)²), and ω·dt ≤ 0.8·2 here: at most 2.78×. An unstable run
    // grows without bound.
    let k1 = PI * r * 1000.0 * T2.e_particle;
    let e_max = 0.5 * k1 * 2e-6 * 2e-6;
    let mut worst: f64 = 0.0;
    stiff
        .run_with(3000, |e| {
            let v = e.particles.vel[0];
            worst = worst.max(0.5 * mass * v.norm_squared());
            true
        })
        .unwrap();
    let m = stiff.boundary::<Membrane>(id).unwrap();
    assert!(m.steps() > 3000);
    assert!(worst > 0.0, "the membrane pushed the sphere");
    assert!(worst <= 2.78 * e_max, "kinetic {worst:e} vs {e_max:e}");
    assert!(stiff.particles.pos[0].iter().all(|c| c.is_finite()));
}
