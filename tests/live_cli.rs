//! `--live` from the command line: a port in use and a malformed address are refused before
//! anything runs, with the address named and exit code 1; `--live-wait` needs `--live` and a
//! positive number. (Streaming to a client is checked by `.ci/check_live.py`, an independent
//! Python client of the Foxglove WebSocket protocol, in CI.)

use std::net::TcpListener;
use std::process::Command;

fn triaxial(args: &[&str]) -> (i32, String) {
    let out = std::env::temp_dir().join(format!("demae-live-cli-{}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_demae"))
        .args([
            "triaxial",
            "specimens/argillaceous-sandstone.toml",
            "--quiet",
        ])
        .arg("--out")
        .arg(&out)
        .arg("--cache")
        .arg(out.join("cache"))
        .args(args)
        .output()
        .expect("run demae");
    let _ = std::fs::remove_dir_all(&out);
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_port_in_use_is_refused_naming_the_address() {
    let busy = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = format!("127.0.0.1:{}", busy.local_addr().unwrap().port());
    let (code, err) = triaxial(&["--live", &addr]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(&format!("--live {addr}: cannot listen there")),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn malformed_addresses_and_waits_are_refused() {
    let (code, err) = triaxial(&["--live", "127.0.0.1"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("--live 127.0.0.1: no port"), "{err}");
    let (code, err) = triaxial(&["--live", "127.0.0.1:70000"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("127.0.0.1:70000") && err.contains("not a number"),
        "{err}"
    );
    let (code, err) = triaxial(&["--live", "127.0.0.1:0", "--live-wait", "0"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("--live-wait 0: must be a positive number"),
        "{err}"
    );
    // --live-wait without --live: clap refuses it (usage error, exit 2)
    let (code, err) = triaxial(&["--live-wait", "5"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--live"), "{err}");
}
