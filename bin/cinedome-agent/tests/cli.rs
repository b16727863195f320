//! `cinedome-agent` refuses bad vehicle settings with a message naming them, before it
//! opens any session or link.

#![allow(clippy::unwrap_used)]

use std::process::Command;

fn agent(args: &[&str]) -> std::process::Output {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/agent.toml");
    Command::new(env!("CARGO_BIN_EXE_cinedome-agent"))
        .args(["--id", "1", "--config", config])
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn bad_mavlink_settings_are_refused_by_name() {
    for (args, needle) in [
        (vec!["--mavlink", "carrier-pigeon:1234"], "carrier-pigeon"),
        (vec!["--mavlink", "udpin:127.0.0.1:notaport"], "notaport"),
        (vec!["--mavlink", "udpin:127.0.0.1:14540", "--takeoff-altitude=-3"], "takeoff-altitude"),
        (
            vec!["--mavlink", "udpin:127.0.0.1:14540", "--vehicle-config", "/nonexistent.toml"],
            "nonexistent",
        ),
        (vec!["--mavlink", "udpin:127.0.0.1:14540", "--offset", "1,2"], "three finite numbers"),
    ] {
        let out = agent(&args);
        assert!(!out.status.success(), "accepted {args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
