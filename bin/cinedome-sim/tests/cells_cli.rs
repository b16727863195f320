//! `cinedome-sim cells` end to end: the documented input schema in, the report out;
//! bad input gives a clear error and a non-zero exit, never a panic.

#![allow(clippy::unwrap_used)]

use std::process::Command;

fn run(input: &str) -> std::process::Output {
    let dir = std::env::temp_dir().join(format!("cinedome-cells-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("in-{}.json", input.len()));
    std::fs::write(&path, input).unwrap();
    Command::new(env!("CARGO_BIN_EXE_cinedome-sim"))
        .args(["cells", "--input"])
        .arg(&path)
        .output()
        .unwrap()
}

#[test]
fn prints_the_report_for_the_documented_schema() {
    let out = run(r#"{"center":[1,2,0], "radius":8, "t":1.5,
        "agents":[[1,2,8],[5,2,6],[-3,2,6],[1,6,6],[1,-2,6]],
        "density":{"floor":0.05, "hotspots":[{"polar":0.785, "azimuth":-0.785, "polar_rate":0,
          "azimuth_rate":-0.314, "sigma":2.2, "amplitude":10, "a":0, "f":0}]}}"#);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let agents = v["agents"].as_array().unwrap();
    assert_eq!(agents.len(), 5);
    let area: f64 = agents.iter().map(|a| a["area"].as_f64().unwrap()).sum();
    assert!((area - 2.0 * std::f64::consts::PI * 64.0).abs() < 1e-8);
    for a in agents {
        for key in ["p", "mass", "sigma", "centroid", "dc_dt"] {
            assert!(a[key].is_number() || a[key].is_array(), "{key}: {a}");
        }
        assert!(!a["neighbours"].as_array().unwrap().is_empty());
    }
    assert!(v["cost"].as_f64().unwrap() > 0.0);
}

#[test]
fn bad_input_is_refused_with_a_message() {
    for (input, needle) in [
        (r#"{"center":[0,0,0],"radius":-2,"agents":[[0,0,1]],"density":{"floor":1}}"#, "radius"),
        (r#"{"center":[0,0,0],"radius":2,"agents":[],"density":{"floor":1}}"#, "empty"),
        (
            r#"{"center":[0,0,0],"radius":2,"agents":[[0,0,2],[0,0,2]],"density":{"floor":1}}"#,
            "same point",
        ),
        (
            r#"{"center":[0,0,0],"radius":2,"agents":[[0,0,-2]],"density":{"floor":1}}"#,
            "below the equator",
        ),
        (
            r#"{"center":[0,0,0],"radius":2,"agents":[[0,0,2]],"density":{"hotspots":[{"polar":0,"azimuth":0,"sigma":0}]}}"#,
            "sigma",
        ),
        (r#"{"center":[0,0,0],"radius":2,"agents":[[0,0,2]]"#, "not a valid cells input"),
    ] {
        let out = run(input);
        assert!(!out.status.success(), "accepted: {input}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{input}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
