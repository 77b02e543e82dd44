//! Energy conservation of a free bonded cluster, the critical timestep, neighbour lists and
//! contact history, and bit-for-bit determinism across thread counts.
mod common;
use common::*;
use demae::engine::*;
use demae::specimen::{bonding::install_bonds, pack::jittered_lattice};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

fn bonded_cluster(n: usize, seed: u64) -> (Particles, Vec<Bond>) {
    let p = jittered_lattice(n, n, n, 1e-3, 1.67, T2.rho, 0.05, seed);
    let mut m = bond_model();
    m.tensile_strength = (1e12, 0.0);
    m.cohesion = (1e12, 0.0);
    let b = install_bonds(&p, &m, 1.5, seed);
    (p, b)
}

fn kick(p: &mut Particles, v: f64, seed: u64) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    for i in 0..p.len() {
        p.vel[i] = Vec3::new(
            rng.random_range(-v..v),
            rng.random_range(-v..v),
            rng.random_range(-v..v),
        );
        p.angvel[i] = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ) * (v / 1e-3);
    }
}

#[test]
fn free_bonded_cluster_keeps_its_energy_over_1e5_steps() {
    let (mut p, b) = bonded_cluster(3, 5);
    assert!(b.len() >= 40, "{} bonds", b.len());
    kick(&mut p, 0.01, 9);
    let mut e = Engine::new(p, b, vec![], config(0.0, Timestep::Auto { safety: 0.1 })).unwrap();
    // the fastest mode has ω ≤ ω_bound = 2/dt_crit, so ω·dt ≤ 2·0.1
    let wdt = 2.0 / e.dt_critical() * e.dt();
    e.step().unwrap();
    let e0 = e.energy().balance();
    let mut worst: f64 = 0.0;
    for _ in 0..100_000 {
        e.step().unwrap();
        worst = worst.max((e.energy().balance() - e0).abs());
    }
    // central differences conserve a shadow energy; the energy we compute (with half-step mean
    // velocities) oscillates about it by a fraction ≈ (ω·dt)²/4 and does not drift
    let bound = wdt * wdt / 4.0;
    assert!(
        worst / e0 < bound,
        "worst relative deviation {} vs bound {bound}",
        worst / e0
    );
    assert!(
        e.energy().kinetic > 0.0 && e.energy().strain_bonds > 0.0,
        "energy moves between forms"
    );
}

#[test]
fn critical_timestep_is_a_lower_bound_of_the_pair_stability_limit() {
    let (p, b) = bonded_pair(1e-3, 1e-5, 1e12, 1e12);
    let m_eff = p.mass[0] / 2.0;
    let i_eff = p.inertia[0] / 2.0;
    let e = Engine::new(
        p,
        b.clone(),
        vec![],
        config(0.0, Timestep::Auto { safety: 1.0 }),
    )
    .unwrap();
    let bb = &b[0];
    // the pair's modes: axial, shear–rotation, twisting, bending; central differences are
    // stable for dt < 2/ω of the fastest
    let w_axial = (bb.kn * bb.area() / m_eff).sqrt();
    let w_twist = (bb.ks * bb.polar() / i_eff).sqrt();
    let w_bend = (bb.kn * bb.inertia() / i_eff).sqrt();
    let fastest = w_axial.max(w_twist).max(w_bend);
    assert!(
        e.dt_critical() < 2.0 / fastest,
        "{} vs {}",
        e.dt_critical(),
        2.0 / fastest
    );
    // and not uselessly small: within a factor 5 of the axial limit
    assert!(e.dt_critical() > 0.2 * 2.0 / w_axial);
}

#[test]
fn timestep_above_critical_is_refused_and_just_below_stays_bounded() {
    let (mut p, b) = bonded_cluster(5, 3);
    kick(&mut p, 0.05, 4);
    let probe = Engine::new(
        p.clone(),
        b.clone(),
        vec![],
        config(0.0, Timestep::Auto { safety: 1.0 }),
    )
    .unwrap();
    let crit = probe.dt_critical();
    let err = Engine::new(
        p.clone(),
        b.clone(),
        vec![],
        config(0.0, Timestep::Fixed(crit * 1.001)),
    )
    .err()
    .expect("refused");
    match &err {
        EngineError::TimestepAboveCritical {
            requested,
            critical,
        } => {
            assert_eq!(*critical, crit);
            assert_eq!(*requested, crit * 1.001);
        }
        other => panic!("wrong error {other}"),
    }
    assert!(err.to_string().contains("critical timestep"));
    let mut e = Engine::new(p, b, vec![], config(0.0, Timestep::Fixed(crit * 0.999))).unwrap();
    e.step().unwrap();
    let e0 = e.energy().balance();
    for _ in 0..20_000 {
        e.step().unwrap();
    }
    let en = e.energy();
    // bounded: no energy created beyond the O((ω·dt)²) oscillation of the computed energy, which
    // at ω·dt ≤ 2 is at most of the order of the energy itself
    assert!(
        en.balance() < 2.0 * e0,
        "energy grew from {e0} to {}",
        en.balance()
    );
    assert!(e
        .particles
        .pos
        .iter()
        .all(|x| x.iter().all(|c| c.is_finite())));
    // and set_timestep refuses it too, keeping the old one
    let dt = e.dt();
    assert!(e.set_timestep(Timestep::Fixed(10.0 * crit)).is_err());
    assert_eq!(e.dt(), dt);
}

/// The pairs (i < j) with |xi − xj| < ri + rj + skin found by an independent search, kiddo's k-d
/// tree (a query of radius ri + R_max + skin, then the same test): the oracle of the grid.
fn kiddo_pairs(pos: &[Vec3], radius: &[f64], skin: f64) -> Vec<(u32, u32)> {
    use kiddo::{ImmutableKdTree, SquaredEuclidean};
    let pts: Vec<[f64; 3]> = pos.iter().map(|p| [p.x, p.y, p.z]).collect();
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&pts).unwrap();
    let rmax = radius.iter().cloned().fold(0.0, f64::max);
    let mut pairs = Vec::new();
    for i in 0..pos.len() {
        let reach = radius[i] + rmax + skin;
        let mut near: Vec<u32> = tree
            .query(&pts[i])
            .within::<SquaredEuclidean<f64>>(reach * reach)
            .unsorted()
            .execute()
            .iter()
            .map(|it| it.item)
            .filter(|&j| {
                let cut = radius[i] + radius[j as usize] + skin;
                j as usize > i && (pos[j as usize] - pos[i]).norm_squared() < cut * cut
            })
            .collect();
        near.sort_unstable();
        pairs.extend(near.iter().map(|&j| (i as u32, j)));
    }
    pairs
}

#[test]
fn the_cell_grid_finds_the_pairs_of_brute_force_and_of_kiddo() {
    // a jittered lattice at three skins
    let p = jittered_lattice(8, 7, 6, 1e-3, 1.67, T2.rho, 0.3, 21);
    for skin in [0.0, 1e-4, 5e-4] {
        let a = neighbors::candidate_pairs(&p.pos, &p.radius, skin);
        assert_eq!(
            a,
            neighbors::brute_force_pairs(&p.pos, &p.radius, skin),
            "skin {skin}"
        );
        assert_eq!(a, kiddo_pairs(&p.pos, &p.radius, skin), "skin {skin}");
    }
    // equal spheres on a cubic lattice whose neighbours are a hair closer than touching (pairs)
    // or exactly touching (not pairs: the test is strict; spacing 1 keeps the coordinates exact),
    // the centres a hair from the faces of the cells (edge 2r·(1 + 1e-9))
    for (gap, expect) in [(-1e-12, 3 * 6 * 6 * 5), (0.0, 0)] {
        let r = 0.5;
        let mut q = Particles::new();
        for k in 0..6 {
            for j in 0..6 {
                for i in 0..6 {
                    let c = Vec3::new(i as f64, j as f64, k as f64) * (2.0 * r * (1.0 + gap));
                    q.add_sphere(c, r, T2.rho);
                }
            }
        }
        let a = neighbors::candidate_pairs(&q.pos, &q.radius, 0.0);
        assert_eq!(a, neighbors::brute_force_pairs(&q.pos, &q.radius, 0.0));
        assert_eq!(a.len(), expect, "gap {gap}");
    }
    // a random cloud of mixed radii with spheres far away, at 40 m and 1e200 m (the grid's box
    // is then centred on the cloud, the far spheres in its edge cells)
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let mut c = Particles::new();
    for _ in 0..3000 {
        let x = Vec3::new(
            rng.random_range(0.0..0.03),
            rng.random_range(0.0..0.03),
            rng.random_range(0.0..0.06),
        );
        c.add_sphere(x, rng.random_range(1e-3..1.67e-3), T2.rho);
    }
    c.add_sphere(Vec3::new(5.0, -3.0, 40.0), 1e-3, T2.rho);
    // its neighbour, a pair far outside the box of cells centred on the cloud
    c.add_sphere(Vec3::new(5.0015, -3.0, 40.0), 1e-3, T2.rho);
    c.add_sphere(Vec3::new(1e200, 0.0, 0.0), 1e-3, T2.rho);
    // and two spheres 1e200 m apart (the cell count must not overflow): no pair
    let mut e = Particles::new();
    e.add_sphere(Vec3::zeros(), 1e-3, T2.rho);
    e.add_sphere(Vec3::new(-1e200, 1e200, 0.0), 1e-3, T2.rho);
    assert!(neighbors::candidate_pairs(&e.pos, &e.radius, 1.0).is_empty());
    for skin in [0.0, 2e-4] {
        let a = neighbors::candidate_pairs(&c.pos, &c.radius, skin);
        // not a vacuous comparison: more than two candidates per sphere on average (~6,300)
        assert!(a.len() > c.len(), "{} pairs", a.len());
        assert_eq!(a, neighbors::brute_force_pairs(&c.pos, &c.radius, skin));
        assert_eq!(a, kiddo_pairs(&c.pos, &c.radius, skin));
        assert!(a.contains(&(3000, 3001)), "the far pair");
    }
}

#[test]
fn contact_history_survives_neighbour_list_rebuilds() {
    // two fixed spheres pressed together; one slides tangentially by much less than the
    // sliding limit. With a tiny skin the list is rebuilt many times on the way; the shear force
    // must keep growing as ks·(travel) as if nothing happened.
    let r = 1e-3;
    let mut p = Particles::new();
    p.add_sphere(Vec3::zeros(), r, T2.rho);
    p.add_sphere(Vec3::new(2.0 * r - 2e-6, 0.0, 0.0), r, T2.rho);
    p.fixed = vec![true, true];
    let v = 0.01;
    p.vel[1] = Vec3::new(0.0, v, 0.0);
    let mut c = config(0.0, Timestep::Fixed(1e-8));
    c.contact = contact_model(0.9);
    c.skin = 2e-9;
    let mut e = Engine::new(p, vec![], vec![], c).unwrap();
    let steps = 500;
    e.run(steps).unwrap();
    assert!(e.rebuilds() > 10, "only {} rebuilds", e.rebuilds());
    let cm = contact_model(0.9);
    let ks = cm.kn(r, r) / cm.stiffness_ratio;
    let travel = v * 1e-8 * steps as f64;
    // shear part of the contact force on sphere 1 (its normal part also has a y component, since
    // the line of centres tilts as it slides)
    let f = e.resultant(1).0;
    let x1 = e.particles.pos[1] - e.particles.vel[1] * 1e-8; // where it was during the last step
    let n = x1.normalize();
    let fs = -(f - n * n.dot(&f)).norm();
    // the normal tilts by travel/(2r) = 2.5e-7 rad: the shear increments are shortened by a
    // relative ~1e-13; round-off over 500 increments is below 1e-12
    assert!(
        (fs + ks * travel).abs() < 1e-9 * ks * travel,
        "Fs {fs} vs {}",
        -ks * travel
    );
}

fn compressed_pack_run(threads: usize) -> (Vec<Vec3>, usize, Energy) {
    let (p, mut b) = bonded_cluster(10, 17);
    // weaker bonds so that some break under the platen
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    for bond in b.iter_mut() {
        bond.sigma_c = rng.random_range(2e6..20e6);
        bond.cohesion = rng.random_range(2e6..20e6);
    }
    let zmax = p.pos.iter().map(|x| x.z).fold(f64::MIN, f64::max) + 1.67e-3;
    let mut top = Wall::plane(Vec3::new(0.0, 0.0, zmax), -Vec3::z(), 0.3);
    top.velocity = Vec3::new(0.0, 0.0, -2.0);
    let bottom = Wall::plane(Vec3::zeros(), Vec3::z(), 0.3);
    let mut c = config(0.7, Timestep::Auto { safety: 0.8 });
    c.contact = contact_model(0.55);
    c.threads = Some(threads);
    c.skin = 2e-5;
    let mut e = Engine::new(p, b, vec![top, bottom], c).unwrap();
    let mut cracks = 0;
    for _ in 0..1000 {
        e.step().unwrap();
        cracks += e.cracks().len();
    }
    (e.particles.pos.clone(), cracks, e.energy())
}

#[test]
fn one_and_two_threads_give_identical_runs() {
    let (a, ca, ea) = compressed_pack_run(1);
    let (b, cb, eb) = compressed_pack_run(2);
    assert!(ca > 0, "the test should break some bonds");
    assert_eq!(ca, cb);
    assert_eq!(ea, eb);
    assert!(
        a.iter().zip(&b).all(|(x, y)| x == y),
        "positions differ between 1 and 2 threads"
    );
    let (c, cc, _) = compressed_pack_run(2);
    assert_eq!(cb, cc);
    assert!(b.iter().zip(&c).all(|(x, y)| x == y), "same seed, same run");
}
