//! The cylinder pack: reproducible by seed, inside the cylinder, dense, and cached.
use demae::specimen::cache::{cache_path, cached_pack};
use demae::specimen::pack::{cylinder_pack, CylinderPackSpec, Genesis, Placement};

fn small_spec(seed: u64) -> CylinderPackSpec {
    CylinderPackSpec {
        radius: 0.010,
        height: 0.040,
        rmin: 1.5e-3,
        ratio: 1.67,
        density: 2800.0,
        modulus: 14.4e9,
        stiffness_ratio: 2.5,
        porosity_guess: 0.37,
        target_stress: 0.1e6,
        seed,
        genesis: Genesis::Mould,
        placement: Placement::Drawn,
    }
}

#[test]
fn same_seed_same_pack_and_inside_the_cylinder() {
    let s = small_spec(3);
    let (a, ra) = cylinder_pack(&s, Some(1)).unwrap();
    let (b, _) = cylinder_pack(&s, Some(2)).unwrap();
    let (c, _) = cylinder_pack(&small_spec(4), Some(2)).unwrap();
    assert!(a.len() > 150, "{} spheres", a.len());
    assert!(a.pos == b.pos, "same seed, any thread count: the same pack");
    assert!(a.radius == b.radius);
    assert!(a.pos != c.pos);
    // inside the mould, up to the overlap a 0.1 MPa contact force makes: δ = F/kn with F ≈ σ·(2r)²
    // and kn = π·r·E, i.e. δ/r ≈ 4σ/(πE) ≈ 1e-5: allow 1e-4 of the radius
    for i in 0..a.len() {
        let x = a.pos[i];
        let r = a.radius[i];
        assert!(
            (x.x * x.x + x.y * x.y).sqrt() + r <= s.radius + 1e-4 * r,
            "sphere {i} outside"
        );
        assert!(
            x.z - r >= -1e-4 * r && x.z + r <= s.height + 1e-4 * r,
            "sphere {i} outside the ends"
        );
        assert!(r >= s.rmin * 0.5 && r <= s.rmin * s.ratio * 1.5);
    }
    // radii keep the ratio: uniform in [Rmin, 1.67 Rmin] times one common growth factor
    let rmin = a.radius.iter().cloned().fold(f64::MAX, f64::min);
    let rmax = a.radius.iter().cloned().fold(0.0, f64::max);
    assert!(rmax / rmin <= 1.67 + 1e-9 && rmax / rmin > 1.4);
    // dense and at the target stress
    assert!(ra.porosity < 0.45, "porosity {}", ra.porosity);
    assert!(
        (ra.final_stress / s.target_stress - 1.0).abs() < 0.2,
        "stress {}",
        ra.final_stress
    );
}

#[test]
fn packs_are_cached_by_their_parameters() {
    let dir = std::env::temp_dir().join(format!("demae-pack-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let s = small_spec(5);
    let (a, _, from_cache_a) = cached_pack(&s, &dir, Some(2)).unwrap();
    assert!(!from_cache_a);
    assert!(cache_path(&dir, &s).exists());
    let (b, _, from_cache_b) = cached_pack(&s, &dir, Some(2)).unwrap();
    assert!(from_cache_b);
    assert!(
        a.pos == b.pos,
        "a cached pack is bit-identical to a fresh one"
    );
    assert!(a.radius == b.radius);
    assert!(a.mass == b.mass);
    let mut other = s.clone();
    other.seed = 6;
    assert_ne!(cache_path(&dir, &s), cache_path(&dir, &other));

    // A cache file that still parses but whose numbers changed (one digit of one coordinate)
    // fails its checksum and is rebuilt, bit-identical to the fresh pack; so is a truncated one.
    let path = cache_path(&dir, &s);
    let text = std::fs::read_to_string(&path).unwrap();
    let at = text.find("\"spheres\":[[").unwrap() + 12;
    let digit = text[at..]
        .find(|c: char| c.is_ascii_digit() && c != '0')
        .unwrap()
        + at;
    let mut bytes = text.clone().into_bytes();
    bytes[digit] = if bytes[digit] == b'9' {
        b'8'
    } else {
        bytes[digit] + 1
    };
    std::fs::write(&path, &bytes).unwrap();
    let (c, _, from_cache_c) = cached_pack(&s, &dir, Some(2)).unwrap();
    assert!(!from_cache_c, "a corrupted cache is not trusted");
    assert!(c.pos == a.pos && c.radius == a.radius);
    std::fs::write(&path, &text.as_bytes()[..text.len() / 2]).unwrap();
    let (d, _, from_cache_d) = cached_pack(&s, &dir, Some(2)).unwrap();
    assert!(!from_cache_d, "a truncated cache is not trusted");
    assert!(d.pos == a.pos);
    assert!(
        cached_pack(&s, &dir, Some(2)).unwrap().2,
        "and it was written again"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn carved_spec(seed: u64) -> CylinderPackSpec {
    CylinderPackSpec {
        genesis: Genesis::Carved,
        placement: Placement::Drawn,
        ..small_spec(seed)
    }
}

#[test]
fn carved_pack_is_reproducible_and_its_centres_inside_the_cylinder() {
    let s = carved_spec(3);
    let (a, ra) = cylinder_pack(&s, Some(1)).unwrap();
    let (b, rb) = cylinder_pack(&s, Some(2)).unwrap();
    assert!(
        a.pos == b.pos,
        "same seed, any thread count: the same carved pack"
    );
    assert!(a.radius == b.radius);
    assert_eq!(ra.particles, rb.particles);
    assert_eq!(ra.genesis, Genesis::Carved);
    assert!(a.len() > 150, "{} spheres", a.len());
    // the vessel (3 d_max beyond the specimen on every side) holds many more
    assert!(ra.vessel_particles.unwrap() > 3 * a.len());
    let rmax = s.rmin * s.ratio;
    let (mut out_side, mut out_end) = (0usize, 0usize);
    for i in 0..a.len() {
        let x = a.pos[i];
        let r = a.radius[i];
        let rho = (x.x * x.x + x.y * x.y).sqrt();
        assert!(rho <= s.radius, "sphere {i}: centre outside the cylinder");
        assert!(
            x.z >= 0.0 && x.z <= s.height,
            "sphere {i}: centre beyond an end"
        );
        assert!(r >= s.rmin * 0.5 && r <= rmax * 1.5);
        // a rough cut face: some spheres stick out, never by more than their radius
        if rho + r > s.radius {
            out_side += 1;
        }
        if x.z < r || x.z > s.height - r {
            out_end += 1;
        }
    }
    assert!(out_side > 0 && out_end > 0, "the cut is rough");
    assert!(ra.porosity < 0.45, "porosity {}", ra.porosity);
    assert!(
        (ra.final_stress / s.target_stress - 1.0).abs() < 0.2,
        "vessel stress {}",
        ra.final_stress
    );
}

/// The point of the carved genesis: no skin. A specimen of φ30×40 mm with R = 1–1.67 mm (the
/// paper's sizes; ~1700 spheres, the vessel ~7000), grown in the mould and carved, same seed.
#[test]
fn carved_material_has_no_wall_skin() {
    let spec = |genesis| CylinderPackSpec {
        radius: 0.015,
        height: 0.040,
        rmin: 1.0e-3,
        genesis,
        ..small_spec(7)
    };
    let (_, m) = cylinder_pack(&spec(Genesis::Mould), None).unwrap();
    let (p, c) = cylinder_pack(&spec(Genesis::Carved), None).unwrap();
    let skin = |v: &[f64]| v[0] - v[1];
    let (ms, cs, cut) = (
        skin(&m.porosity_skin_core),
        skin(&c.porosity_skin_core),
        skin(c.cut_porosity_skin_core.as_ref().unwrap()),
    );
    eprintln!(
        "skin minus core porosity: mould {ms:.4}, carved {cs:.4}, the cut before pressing {cut:.4}"
    );
    eprintln!("mould {m:?}\ncarved {c:?}");
    // Skin = centres within d_max = 3.3 mm of a face, core = more than 2·d_max from all. In the
    // mould no centre comes nearer a face than its radius (1–1.67 mm), a third of the skin
    // layer, and the ordered first layer does not make up for it: the skin is looser by ~0.08.
    assert!(ms > 0.05, "the mould's skin, the problem: {ms}");
    // The carved cut keeps the centres where the vessel, 3 d_max away, put them: an unbiased
    // sample of skin-free material; only the sampling noise of ~800 and ~340 spheres remains
    // (±0.02 on the difference). Bound: a quarter of the mould's skin.
    assert!(
        cut.abs() < ms / 4.0,
        "the cut's skin {cut} vs the mould's {ms}"
    );
    // The pressed specimen fits the test's platens and membrane as the mould's does (the same
    // bound as for the mould: the overlap of a 0.1 MPa contact, 1e-4 of the radius); pressing
    // the rough face flat brings the excluded layer back: its skin is printed, not bounded.
    let s = spec(Genesis::Carved);
    for i in 0..p.len() {
        let (x, r) = (p.pos[i], p.radius[i]);
        assert!((x.x * x.x + x.y * x.y).sqrt() + r <= s.radius + 1e-4 * r);
        assert!(x.z - r >= -1e-4 * r && x.z + r <= s.height + 1e-4 * r);
    }
    assert!(cs.is_finite());
    // Coordination of the cut (contacts inside the specimen only) against the same spheres'
    // in the vessel: a sphere at depth d < D ≈ 2·R_mean = 2.7 mm from a cut face loses the part
    // of its neighbour shell past the face, (1 − d/D)/2 of it. Averaged over the outer ring's
    // 2 mm that is ~31 %, plus ~3 % at the ends (D/2H): the outer ring keeps ~2/3. The inner
    // ring (> 7 mm from the side) loses only the ends' ~3 %.
    let vc = c.vessel_coordination_by_radius.as_ref().unwrap();
    let cc = c.cut_coordination_by_radius.as_ref().unwrap();
    let inner = cc[0] / vc[0];
    let outer = cc[3] / vc[3];
    assert!(
        inner > 0.9 && inner <= 1.0,
        "inner ring keeps {inner} of its contacts"
    );
    assert!(
        outer > 0.55 && outer < 0.8,
        "outer ring keeps {outer} of its contacts"
    );
    // and in the vessel, before the cut, the outer ring is as coordinated as the inner ones
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(
        (vc[3] / mean(&vc[..2]) - 1.0).abs() < 0.1,
        "vessel coordination by ring {vc:?}"
    );
}

#[test]
fn the_scene_names_the_genesis_and_refuses_a_bad_one() {
    use demae::scene::Scene;
    let path = "specimens/argillaceous-sandstone-table2.toml";
    let text = std::fs::read_to_string(path).unwrap();
    let s = Scene::from_toml(&text, path).unwrap();
    assert_eq!(s.pack_spec().genesis, Genesis::Mould);
    let carved = text.replace("genesis = \"mould\"", "genesis = \"carved\"");
    assert_ne!(carved, text);
    let m = Scene::from_toml(&carved, path).unwrap();
    assert_eq!(m.pack_spec().genesis, Genesis::Carved);
    // absent: the default, the mould (the carved specimen is pressed back to a skin so far)
    let absent = text.replace("genesis = \"mould\"", "");
    assert_eq!(
        Scene::from_toml(&absent, path).unwrap().pack_spec().genesis,
        Genesis::Mould
    );
    let bad = text.replace("genesis = \"mould\"", "genesis = \"foo\"");
    let e = Scene::from_toml(&bad, path).unwrap_err().to_string();
    assert!(e.contains("specimen.genesis") && e.contains("foo"), "{e}");
    // the genesis is part of the cache key
    let dir = std::path::Path::new("/nonexistent");
    assert_ne!(
        cache_path(dir, &s.pack_spec()),
        cache_path(dir, &m.pack_spec())
    );
}

/// `[specimen] placement = "spatial"` numbers the spheres in space while they grow: the same
/// spheres drawn at the same places, another realisation of the pack. So it is reproducible for
/// any thread count, has as many spheres, all inside the mould, and a porosity from the same
/// distribution as the drawn order's (within three standard deviations of five seeds' packs);
/// the drawn order's cache key is the one it had before the option existed (the spec's JSON
/// leaves the default out), the spatial one has its own; the scene names it and refuses a bad one.
#[test]
fn spatial_placement_is_another_realisation_of_the_same_pack() {
    let spatial = |seed| CylinderPackSpec {
        placement: Placement::Spatial,
        ..small_spec(seed)
    };
    let (a, ra) = cylinder_pack(&spatial(3), Some(1)).unwrap();
    let (b, _) = cylinder_pack(&spatial(3), Some(2)).unwrap();
    assert!(
        a.pos == b.pos && a.radius == b.radius,
        "any thread count: the same pack"
    );
    let (d, rd) = cylinder_pack(&small_spec(3), Some(2)).unwrap();
    assert_eq!(a.len(), d.len(), "the same spheres are drawn");
    assert!(
        a.pos != d.pos,
        "summed in another order: another realisation"
    );
    let r = small_spec(3).radius;
    for i in 0..a.len() {
        let x = a.pos[i];
        assert!((x.x * x.x + x.y * x.y).sqrt() + a.radius[i] <= r + 1e-4 * a.radius[i]);
    }
    let phi: Vec<f64> = (3..8)
        .map(|seed| {
            cylinder_pack(&small_spec(seed), Some(2))
                .unwrap()
                .1
                .porosity
        })
        .collect();
    let mean = phi.iter().sum::<f64>() / 5.0;
    let sd = (phi.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / 4.0).sqrt();
    assert!(
        (ra.porosity - mean).abs() < 3.0 * sd,
        "spatial {} against drawn {mean} ± {sd} ({phi:?}; seed 3 drawn {})",
        ra.porosity,
        rd.porosity
    );
    assert_eq!(ra.placement, Placement::Spatial);
    let json = serde_json::to_string(&small_spec(3)).unwrap();
    assert!(!json.contains("placement"), "{json}");
    let dir = std::path::Path::new("/nonexistent");
    assert_ne!(
        cache_path(dir, &small_spec(3)),
        cache_path(dir, &spatial(3))
    );

    use demae::scene::Scene;
    let path = "specimens/argillaceous-sandstone-table2.toml";
    let text = std::fs::read_to_string(path).unwrap();
    let s = Scene::from_toml(&text, path).unwrap();
    assert_eq!(
        s.pack_spec().placement,
        Placement::Drawn,
        "as the scene says"
    );
    let with = |v: &str| text.replace("placement = \"drawn\"", &format!("placement = \"{v}\""));
    let absent = text.replace("placement = \"drawn\"", "");
    assert_ne!(absent, text);
    let d = Scene::from_toml(&absent, path).unwrap();
    assert_eq!(
        d.pack_spec().placement,
        Placement::Drawn,
        "absent: the default"
    );
    let sp = Scene::from_toml(&with("spatial"), path).unwrap();
    assert_eq!(sp.pack_spec().placement, Placement::Spatial);
    let e = Scene::from_toml(&with("sorted"), path)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("specimen.placement") && e.contains("sorted"),
        "{e}"
    );
}

/// Full resolution, both genesis modes: `cargo test --release --test specimen_pack -- --ignored
/// --nocapture full_resolution_packs` prints the reports (the figures of the calibration note).
#[test]
#[ignore]
fn full_resolution_packs() {
    let rmin: f64 = std::env::var("DEMAE_PACK_RMIN_MM")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1.0);
    for genesis in [Genesis::Carved, Genesis::Mould] {
        let s = CylinderPackSpec {
            radius: 0.025,
            height: 0.100,
            rmin: rmin * 1e-3,
            porosity_guess: 0.37,
            genesis,
            ..small_spec(1)
        };
        let (_, r) = cylinder_pack(&s, Some(2)).unwrap();
        println!("{}", serde_json::to_string_pretty(&r).unwrap());
    }
}
