//! Bad settings are refused with an error that names the field and the value.

use demae::engine::membrane::{Membrane, MembraneSpec};

#[test]
fn bad_values_name_field_and_value() {
    let ok = MembraneSpec::default();
    assert!(Membrane::new(&ok, 0.0, 0.1).is_ok());
    let cases: Vec<(&str, f64, MembraneSpec)> = vec![
        (
            "radius",
            -0.025,
            MembraneSpec {
                radius: -0.025,
                ..ok
            },
        ),
        ("modulus", 0.0, MembraneSpec { modulus: 0.0, ..ok }),
        (
            "thickness",
            -0.0005,
            MembraneSpec {
                thickness: -0.0005,
                ..ok
            },
        ),
        (
            "thickness",
            0.03,
            MembraneSpec {
                thickness: 0.03,
                ..ok
            },
        ),
        ("poisson", 0.7, MembraneSpec { poisson: 0.7, ..ok }),
        (
            "pressure",
            f64::NAN,
            MembraneSpec {
                pressure: f64::NAN,
                ..ok
            },
        ),
        (
            "contact_modulus",
            -1e9,
            MembraneSpec {
                contact_modulus: -1e9,
                ..ok
            },
        ),
        (
            "edge_length",
            0.0,
            MembraneSpec {
                edge_length: 0.0,
                ..ok
            },
        ),
        (
            "edge_length",
            0.05,
            MembraneSpec {
                edge_length: 0.05,
                ..ok
            },
        ),
        ("damping", 1.0, MembraneSpec { damping: 1.0, ..ok }),
        (
            "skin",
            f64::INFINITY,
            MembraneSpec {
                skin: f64::INFINITY,
                ..ok
            },
        ),
    ];
    for (field, value, spec) in cases {
        let msg = match Membrane::new(&spec, 0.0, 0.1) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{field} = {value} accepted"),
        };
        assert!(msg.contains(field), "{msg}");
        assert!(msg.contains(&value.to_string()), "{msg}");
    }
    let msg = Membrane::new(&ok, 0.1, 0.05).err().unwrap().to_string();
    assert!(
        msg.contains("z_top - z_bottom") && msg.contains("-0.05"),
        "{msg}"
    );
}
