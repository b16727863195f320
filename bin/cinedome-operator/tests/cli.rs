//! The binary refuses bad values with a message naming the problem and publishes nothing;
//! a valid edit is published (the positive control that shows the check can fail).

use std::process::{Command, Output};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_cinedome-operator");

fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    l.local_addr().expect("addr").port()
}

fn run(endpoint: &str, swarm: &str, args: &[&str]) -> Output {
    Command::new(BIN)
        .args(["--swarm", swarm, "-e", endpoint, "--query-timeout", "0.3"])
        .args(args)
        .output()
        .expect("run cinedome-operator")
}

async fn listener(endpoint: &str) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("scouting/multicast/enabled", "false").expect("config");
    c.insert_json5("listen/endpoints", &format!("[\"{endpoint}\"]")).expect("config");
    zenoh::open(c).await.expect("open")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_values_are_refused_and_nothing_is_published() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let session = listener(&endpoint).await;
    let swarm = "clitest";
    let sub = session.declare_subscriber(format!("cinedome/{swarm}/**")).await.expect("subscriber");
    let shots = tempfile::tempdir().expect("tempdir");
    std::fs::write(
        shots.path().join("broken.toml"),
        "description = \"x\"\n[[hotspot]]\npolar = 45\n",
    )
    .expect("write");
    let waypoints = tempfile::Builder::new().suffix(".csv").tempfile().expect("tempfile");
    std::fs::write(waypoints.path(), "0,0,0,0\n1,nope,0,0\n").expect("write");
    let shots_dir = shots.path().to_str().expect("utf-8");
    let wp = waypoints.path().to_str().expect("utf-8");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["hotspot", "add", "--polar", "45", "--azimuth", "-45", "--sigma", "0"], "sigma"),
        (vec!["hotspot", "add", "--polar", "45", "--azimuth", "-45", "--sigma", "-2"], "sigma"),
        (vec!["hotspot", "add", "--polar", "NaN", "--azimuth", "-45", "--sigma", "2"], "polar"),
        (vec!["hotspot", "add", "--polar", "95", "--azimuth", "0", "--sigma", "2"], "polar"),
        (vec!["hotspot", "move", "1", "--sigma", "nan"], "sigma"),
        (vec!["shot", "dolly-zoom"], "unknown shot"),
        (vec!["shot", "lead", "--shots-dir", shots_dir], "broken.toml"),
        (vec!["target", "waypoints", wp], "not a number"),
        (
            vec!["target", "circle", "--center", "0,0,0", "--radius", "-3", "--period", "10"],
            "radius",
        ),
    ];
    for (args, expect) in &cases {
        let out = run(&endpoint, swarm, args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        assert!(stderr.contains(expect), "{args:?}: stderr does not name {expect:?}: {stderr}");
    }
    let out = run(&endpoint, "a/b", &["shot", "lead"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("swarm name"));
    tokio::time::sleep(Duration::from_millis(300)).await;
    let got = sub.try_recv().expect("subscriber alive");
    assert!(
        got.is_none(),
        "a refused command published {:?}",
        got.map(|s| s.key_expr().to_string())
    );

    // positive control: a valid edit reaches the same subscriber
    let out = run(
        &endpoint,
        swarm,
        &[
            "hotspot",
            "add",
            "--polar",
            "45",
            "--azimuth",
            "-45",
            "--sigma",
            "2.2",
            "--amplitude",
            "10",
        ],
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("added hot spot 1"), "{stdout}");
    let mut keys = Vec::new();
    while let Ok(Ok(s)) = tokio::time::timeout(Duration::from_secs(2), sub.recv_async()).await {
        keys.push(s.key_expr().to_string());
        if keys.iter().any(|k| k.ends_with("/density")) {
            break;
        }
    }
    assert!(keys.contains(&format!("cinedome/{swarm}/density")), "{keys:?}");
    session.close().await.expect("close");
}

#[test]
fn shot_list_needs_no_network() {
    let out = Command::new(BIN).args(["shot", "--list"]).output().expect("run");
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    for name in [
        "lead",
        "chase",
        "lateral",
        "orbit",
        "flyby",
        "elevator",
        "establish",
        "overhead",
        "spread",
    ] {
        assert!(stdout.contains(name), "{name} missing from {stdout}");
    }
}
