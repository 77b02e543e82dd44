//! The `[cell]` key `membrane_contact_modulus_gpa`: read in GPa, 1.0 when absent (the value the
//! CLI clamped to before), refused unless positive.
use demae::scene::Scene;

const SPECIMEN: &str = include_str!("../specimens/argillaceous-sandstone-table2.toml");

#[test]
fn membrane_contact_modulus_is_read_defaulted_and_validated() {
    let key = "membrane_contact_modulus_gpa = 1.0";
    assert!(SPECIMEN.contains(key));
    let s = Scene::from_toml(SPECIMEN, "specimens/s.toml").unwrap();
    assert_eq!(s.membrane_contact_modulus, 1.0e9);
    let s = Scene::from_toml(&SPECIMEN.replace(key, ""), "specimens/s.toml").unwrap();
    assert_eq!(s.membrane_contact_modulus, 1.0e9, "absent: the default");
    let s = Scene::from_toml(
        &SPECIMEN.replace(key, "membrane_contact_modulus_gpa = 14.4"),
        "specimens/s.toml",
    )
    .unwrap();
    assert_eq!(s.membrane_contact_modulus, 14.4e9);
    for bad in ["0.0", "-1.0", "nan"] {
        let text = SPECIMEN.replace(key, &format!("membrane_contact_modulus_gpa = {bad}"));
        let err = Scene::from_toml(&text, "specimens/s.toml")
            .expect_err(bad)
            .to_string();
        assert!(err.contains("cell.membrane_contact_modulus_gpa"), "{err}");
    }
}

/// `[cell] lateral`: "membrane" when absent, "rigid_wall" read, anything else refused with the
/// key and the value; the membrane is left out of the scene's encoding (a scene's hash, and so
/// its checkpoints, is the one it had before the key existed), the rigid wall is in it.
#[test]
fn lateral_is_read_defaulted_and_validated() {
    use demae::scene::Lateral;
    let key = "lateral = \"membrane\"";
    assert!(SPECIMEN.contains(key));
    for text in [SPECIMEN.to_string(), SPECIMEN.replace(key, "")] {
        let s = Scene::from_toml(&text, "specimens/s.toml").unwrap();
        assert_eq!(s.lateral, Lateral::Membrane);
        assert!(!serde_json::to_string(&s).unwrap().contains("lateral"));
    }
    let text = SPECIMEN.replace(key, "lateral = \"rigid_wall\"");
    let s = Scene::from_toml(&text, "specimens/s.toml").unwrap();
    assert_eq!(s.lateral, Lateral::RigidWall);
    assert!(serde_json::to_string(&s)
        .unwrap()
        .contains("\"lateral\":\"rigid_wall\""));
    let text = SPECIMEN.replace(key, "lateral = \"rubber\"");
    let err = Scene::from_toml(&text, "specimens/s.toml")
        .expect_err("rubber")
        .to_string();
    assert!(
        err.contains("cell.lateral") && err.contains("rubber"),
        "{err}"
    );
}
