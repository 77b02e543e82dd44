//! The scene names what is built: typed sections, checked once, each error naming the key and
//! the value; a run builds only the observers its scene names.
use demae::run::{run_triaxial, RunOptions};
use demae::scene::{McapColor, Scene};
use demae::units::Stress;

const SCENE: &str = "specimens/argillaceous-sandstone-table2.toml";

fn text() -> String {
    std::fs::read_to_string(SCENE).unwrap()
}

fn parse(t: &str) -> Result<Scene, String> {
    Scene::from_toml(t, SCENE).map_err(|e| e.to_string())
}

#[test]
fn the_shipped_scene_names_ae_sensors_lab_and_its_servo() {
    let s = parse(&text()).unwrap();
    let ae = s.ae.expect("[ae]");
    assert_eq!(ae.crack_speed_fraction, 0.5);
    assert_eq!(ae.shear_wave_young, 21.34e9);
    let sn = s.sensors.expect("[sensors]");
    assert!(sn.array.ends_with("paper-six.toml") && sn.array.exists());
    assert_eq!(sn.vp, None);
    assert_eq!(sn.pick_sigma, 0.2e-6);
    assert_eq!(s.servo, demae::scene::ServoSettings::default());
    assert_eq!(s.confining, vec![Stress::from_mpa(2.0)]);
    assert_eq!(s.membrane_contact_modulus, 1.0e9);
    assert!(s.output.mcap.is_none() && s.output.plots);
    // Table 1 means at 2 MPa, by hand: q (20.97 + 21.02 + 20.14)/3 = 20.71, E (20.64 + 19.87 +
    // 20.24)/3 = 20.25, ν (0.204 + 0.174 + 0.210)/3 = 0.196
    let lab = s.lab.expect("[lab]");
    let m = lab.means_at(Stress::from_mpa(2.0)).unwrap();
    assert_eq!(m.n, 3);
    assert!((m.q_peak_mpa - 20.71).abs() < 1e-12);
    assert!((m.e_gpa - 20.25).abs() < 1e-12);
    assert!((m.nu - 0.196).abs() < 1e-12);
    assert!(lab.means_at(Stress::from_mpa(3.0)).is_none());
}

#[test]
fn sections_are_optional_and_absent_means_not_built() {
    let t = text();
    // the text without one section (from its header line to the next header)
    let cut = |t: &str, section: &str| {
        let i = t.find(&format!("\n{section}")).unwrap() + 1;
        let j = t[i..].find("\n[").map_or(t.len(), |k| i + k + 1);
        format!("{}{}", &t[..i], &t[j..])
    };
    let no_sensors = cut(&t, "[sensors]");
    let s = parse(&no_sensors).unwrap();
    assert!(s.sensors.is_none() && s.ae.is_some());
    let none = cut(&cut(&no_sensors, "[ae]"), "[servo]");
    let s = parse(&none).unwrap();
    assert!(s.ae.is_none() && s.sensors.is_none());
    assert_eq!(s.servo, demae::scene::ServoSettings::default());
    // sensors without the AE model they locate: refused
    let e = parse(&cut(&t, "[ae]")).unwrap_err();
    assert!(e.contains("sensors") && e.contains("[ae]"), "{e}");
}

#[test]
fn bad_section_values_name_the_key_and_the_value() {
    let t = text();
    for (from, to, key, value) in [
        ("gain = 0.3", "gain = 2.0", "servo.gain", "2"),
        (
            "pressure_ramp_mpa_per_ms = 50.0 ",
            "pressure_ramp_mpa_per_ms = -5.0 ",
            "servo.pressure_ramp_mpa_per_ms",
            "-5",
        ),
        (
            "skin_mm = 0.1 ",
            "energy_guard_pct = 0.0\nskin_mm = 0.1 ",
            "engine.energy_guard_pct",
            "0",
        ),
        (
            "membrane_thickness_mm = 0.5 ",
            "membrane_facet_mm = 30.0\nmembrane_thickness_mm = 0.5 ",
            "cell.membrane_facet_mm",
            "30",
        ),
        (
            "hold_steps = 200",
            "hold_steps = 0",
            "servo.hold_steps",
            "0",
        ),
        (
            "same_event_rule = \"contacts\"",
            "same_event_rule = \"nearby\"",
            "ae.same_event_rule",
            "nearby",
        ),
        (
            "quality_factor = 50.0",
            "quality_factor = -1.0",
            "sensors.quality_factor",
            "-1",
        ),
        (
            "crack_speed_fraction = 0.5",
            "crack_speed_fraction = -1.0",
            "ae.crack_speed_fraction",
            "-1",
        ),
        (
            "pick_sigma_us = 0.2",
            "pick_sigma_us = -0.2",
            "sensors.pick_sigma_us",
            "-0.2",
        ),
        (
            "mcap_color = \"displacement\"",
            "mcap_color = \"red\"",
            "output.mcap_color",
            "red",
        ),
        (
            "record_every = 50",
            "record_every = 0",
            "output.record_every",
            "0",
        ),
        (
            "modulus_window = [0.4, 0.6]",
            "modulus_window = [0.6, 0.4]",
            "test.modulus_window",
            "0.6",
        ),
        (
            "membrane_contact_modulus_gpa = 1.0",
            "membrane_contact_modulus_gpa = 0.0",
            "cell.membrane_contact_modulus_gpa",
            "0",
        ),
        (
            "membrane_thickness_mm = 0.5 ",
            "membrane_facet_diameters = 0.0\nmembrane_thickness_mm = 0.5 ",
            "cell.membrane_facet_diameters",
            "0",
        ),
        // 10 mean diameters (R_min 1 mm, ratio 1.67: 26.7 mm) is past the radius (25 mm)
        (
            "membrane_thickness_mm = 0.5 ",
            "membrane_facet_diameters = 10.0\nmembrane_thickness_mm = 0.5 ",
            "cell.membrane_facet_diameters",
            "10",
        ),
        (
            "membrane_thickness_mm = 0.5 ",
            "membrane_facet_diameters = 1.5\nmembrane_facet_mm = 4.0\nmembrane_thickness_mm = 0.5 ",
            "cell.membrane_facet_mm",
            "1.5",
        ),
    ] {
        assert!(t.contains(from), "{from}");
        let e = parse(&t.replace(from, to)).unwrap_err();
        assert!(e.contains(key) && e.contains(value), "{key}: {e}");
    }
    let e = parse(&t.replace("\"argillaceous-sandstone.lab.csv\"", "\"no-such.csv\"")).unwrap_err();
    assert!(e.contains("no-such.csv"), "{e}");
    let e = parse(&t.replace("[servo]", "[servo]\nspeed = 1")).unwrap_err();
    assert!(e.contains("speed"), "{e}");
}

#[test]
fn a_bad_lab_row_names_its_row_and_field() {
    let dir = std::env::temp_dir().join(format!("demae-lab-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("lab.csv"),
        "specimen,sigma3_mpa,q_peak_mpa,e_gpa,nu\nA,0.5,18.0,20.0,0.2\nB,2.0,20.0,20.0,0.7\n",
    )
    .unwrap();
    let t = text().replace(
        "\"argillaceous-sandstone.lab.csv\"",
        &format!("\"{}\"", dir.join("lab.csv").display()),
    );
    let e = parse(&t).unwrap_err();
    assert!(
        e.contains("row 2") && e.contains("nu") && e.contains("0.7"),
        "{e}"
    );
}

/// A small scene (φ24×40 mm, ~250 spheres) without [sensors]: the run has AE results and no
/// sensor results; without [ae] either, neither. No output folder: nothing is written.
#[test]
fn a_run_builds_only_the_observers_its_scene_names() {
    let t = text()
        .replace("diameter_mm = 50.0", "diameter_mm = 24.0")
        .replace("height_mm = 100.0", "height_mm = 40.0")
        .replace("radius_min_mm = 1.0 ", "radius_min_mm = 1.5 ")
        .replace("strain_limit = 0.02", "strain_limit = 0.004");
    let mut scene = parse(&t).unwrap();
    scene.confining = vec![Stress::ZERO];
    scene.sensors = None;
    let opts = RunOptions {
        threads: Some(2),
        cache: Some(std::env::temp_dir().join("demae-test-packs")),
        ..Default::default()
    };
    let r = run_triaxial(&scene, &opts).unwrap();
    let t0 = &r.tests[0];
    assert!(t0.ae.is_some() && t0.sensors.is_none() && t0.mcap.is_none());
    // the size guard's estimate against the pack it made: the packs' porosity is 0.38–0.41
    // (the wall skin weighs more in a small cylinder), so the estimate at a solid fraction of
    // 0.62 is within 10 % of the count
    let n = r.specimen.particles.len() as f64;
    let est = demae::run::estimated_spheres(&scene);
    assert!(
        (est / n - 1.0).abs() < 0.10,
        "estimate {est} vs {n} spheres"
    );
    // and a scene far beyond the limit is refused before packing, with the estimate and the limit
    let mut huge = scene.clone();
    huge.rmin = 1e-5;
    let e = run_triaxial(&huge, &opts)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("--max-spheres") && e.contains("2000000") && e.contains("e"),
        "{e}"
    );
    assert!(r.table_md.is_none());
    scene.ae = None;
    let r2 = run_triaxial(&scene, &opts).unwrap();
    assert!(r2.tests[0].ae.is_none());
    // the AE observer reads the engine and never changes it: the mechanics are the same
    assert_eq!(
        r2.tests[0].output.summary.peak_deviatoric_mpa,
        t0.output.summary.peak_deviatoric_mpa
    );
    assert_eq!(r2.tests[0].output.cracks.len(), t0.output.cracks.len());
    // an MCAP file needs a folder to go to
    scene.output.mcap = Some(demae::scene::McapSettings {
        all_particles: false,
        color: McapColor::Displacement,
    });
    let e = run_triaxial(&scene, &opts)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("MCAP") && e.contains("folder"), "{e}");
}

/// `bulk_density_kg_m3` instead of the particle density: the spheres' total mass over the
/// cylinder's volume is the bulk density asked for (to float rounding: a sum of ~200 masses,
/// 1e-12 relative), and giving both, or neither, is refused naming the key.
#[test]
fn a_bulk_density_sets_the_particle_density_from_the_pack() {
    let t = text().replace("resolution_scale = 1.0", "resolution_scale = 3.0");
    let d = "density_kg_m3 = 2800.0";
    assert!(t.contains(d));
    let s = parse(&t.replace(d, "bulk_density_kg_m3 = 2500.0")).unwrap();
    assert_eq!(s.bulk_density, Some(2500.0));
    let sp = demae::run::build_specimen(&s, &RunOptions::default()).unwrap();
    let mass: f64 = sp.particles.mass.iter().sum();
    let vol = std::f64::consts::PI * s.radius * s.radius * s.height;
    approx::assert_relative_eq!(mass / vol, 2500.0, max_relative = 1e-12);
    approx::assert_relative_eq!(sp.pack.bulk_density_kg_m3, 2500.0, max_relative = 1e-12);
    approx::assert_relative_eq!(
        sp.pack.particle_density_kg_m3,
        2500.0 / (1.0 - sp.pack.porosity),
        max_relative = 1e-12
    );
    // the moments of inertia follow the masses: I = 2/5 m r² for every sphere
    for i in 0..sp.particles.len() {
        let r = sp.particles.radius[i];
        approx::assert_relative_eq!(
            sp.particles.inertia[i],
            0.4 * sp.particles.mass[i] * r * r,
            max_relative = 1e-12
        );
    }
    let both = parse(&t.replace(d, &format!("{d}\nbulk_density_kg_m3 = 2500.0"))).unwrap_err();
    assert!(
        both.contains("specimen.density_kg_m3") && both.contains("bulk_density"),
        "{both}"
    );
    let neither = parse(&t.replace(d, "")).unwrap_err();
    assert!(neither.contains("specimen.density_kg_m3"), "{neither}");
    let bad = parse(&t.replace(d, "bulk_density_kg_m3 = -1.0")).unwrap_err();
    assert!(
        bad.contains("specimen.bulk_density_kg_m3") && bad.contains("-1"),
        "{bad}"
    );
}

/// The shipped main scene is the Table 2 scene calibrated: it differs from it only in the keys
/// `demae calibrate` sets (moduli, stiffness ratios, particle friction, bond strengths, φ̄, the
/// pinned pack), in the density given as the core's bulk density and in four numerical settings
/// (timestep safety, fast start, membrane facets, the consolidation's volume tolerance);
/// everything else (geometry, cell, servo, test, AE, sensors) is the same.
#[test]
fn the_main_scene_is_the_table2_scene_calibrated() {
    let main = Scene::from_file("specimens/argillaceous-sandstone.toml".as_ref()).unwrap();
    let t2 = parse(&text()).unwrap();
    assert_eq!(main.bulk_density, Some(2500.0));
    assert_eq!(main.pack_modulus, Some(t2.contact.modulus));
    assert_eq!(main.pack_stiffness_ratio, Some(t2.contact.stiffness_ratio));
    assert!(main.bond.friction_angle.is_some());
    assert!(main.ae.is_some() && main.sensors.is_some() && main.lab.is_some());
    let mut m = serde_json::to_value(&main).unwrap();
    let t = serde_json::to_value(&t2).unwrap();
    for k in [
        "bulk_density",
        "density",
        "pack_modulus",
        "pack_stiffness_ratio",
    ] {
        m[k] = t[k].clone();
    }
    for k in ["modulus_pa", "stiffness_ratio", "friction"] {
        m["contact"][k] = t["contact"][k].clone();
    }
    // the calibrated scene applies σ3 at once, as it was calibrated (null: an infinite rate)
    m["servo"]["pressure_ramp_rate"] = t["servo"]["pressure_ramp_rate"].clone();
    // it runs the faster numerical settings measured against the lab after the calibration
    // (README, "Speed against accuracy"): the timestep safety, the fast start, the membrane's
    // facets, the consolidation's volume tolerance; the platens' speed after the fast start is
    // the calibration's
    assert_eq!(m["timestep_safety"], 0.95);
    assert_eq!(m["fast_start"]["velocity"], 0.08);
    assert_eq!(m["fast_start"]["until_broken"], 0.004);
    assert_eq!(m["platen_velocity"], t["platen_velocity"]);
    assert_eq!(m["servo"]["volume_tolerance"], 5e-5);
    m["servo"]["volume_tolerance"] = t["servo"]["volume_tolerance"].clone();
    for k in ["timestep_safety", "fast_start", "membrane_facet_diameters"] {
        match t.get(k) {
            Some(v) => m[k] = v.clone(),
            None => {
                m.as_object_mut().unwrap().remove(k);
            }
        }
    }
    // the AE model's elastic constants: the calibrated specimen's own E and ν
    for k in ["shear_wave_young", "shear_wave_poisson"] {
        m["ae"][k] = t["ae"][k].clone();
    }
    for k in [
        "modulus_pa",
        "stiffness_ratio",
        "tensile_strength_pa",
        "cohesion_pa",
        "friction_angle_rad",
    ] {
        m["bond"][k] = t["bond"][k].clone();
    }
    // the two files name their lab and sensor files relative to the same folder
    assert_eq!(m, t);
}

/// `[cell] membrane_facet_diameters`: the membrane's edge in mean sphere diameters R_min·(1 +
/// ratio), so that it follows `--resolution`; absent, one diameter and the scene's encoding (its
/// hash) as before the key; `membrane_facet_mm` is an edge that stays put.
#[test]
fn the_membrane_facet_in_sphere_diameters_follows_the_resolution() {
    let t = text();
    let plain = parse(&t).unwrap();
    let mean_d = plain.rmin * (1.0 + plain.ratio);
    assert_eq!(plain.membrane_edge(), mean_d);
    assert!(serde_json::to_value(&plain)
        .unwrap()
        .get("membrane_facet_diameters")
        .is_none());
    let k = parse(&t.replace(
        "membrane_thickness_mm = 0.5 ",
        "membrane_facet_diameters = 1.5\nmembrane_thickness_mm = 0.5 ",
    ))
    .unwrap();
    // the same expression as the `balanced` preset's facet: the same edge to the bit
    assert_eq!(k.membrane_edge(), 1.5 * k.rmin * (1.0 + k.ratio));
    let coarse = k.clone().with_resolution(2.0).unwrap();
    assert_eq!(coarse.rmin, 2.0 * k.rmin);
    assert_eq!(
        coarse.membrane_edge(),
        1.5 * coarse.rmin * (1.0 + coarse.ratio)
    );
    let mm = parse(&t.replace(
        "membrane_thickness_mm = 0.5 ",
        "membrane_facet_mm = 4.0\nmembrane_thickness_mm = 0.5 ",
    ))
    .unwrap();
    assert_eq!(mm.membrane_edge(), 4.0e-3);
    assert_eq!(mm.with_resolution(2.0).unwrap().membrane_edge(), 4.0e-3);
    // the main scene runs 1.5 diameters
    let main = Scene::from_file("specimens/argillaceous-sandstone.toml".as_ref()).unwrap();
    assert_eq!(main.membrane_facet_diameters, Some(1.5));
    assert_eq!(main.membrane_facet, None);
}
