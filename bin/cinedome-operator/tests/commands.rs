//! The binary's long-running and reporting commands end to end over real Zenoh on
//! 127.0.0.1: `serve` holds what one-shot commands set, `status --json --once` shows a
//! publishing agent, `record` then `replay` summarizes what was on the keys.

use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use cinedome_coverage::geometry::Vec3;
use cinedome_wire::{AgentState, Bin, Health, InputHealth, Keys, Mode, SCHEMA_VERSION, encode};

const BIN: &str = env!("CARGO_BIN_EXE_cinedome-operator");

fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    l.local_addr().expect("addr").port()
}

fn base(endpoint: &str, swarm: &str) -> Command {
    let mut c = Command::new(BIN);
    c.args(["--swarm", swarm, "-e", endpoint, "--query-timeout", "1"]);
    c
}

/// Run to completion on a blocking thread (the runtime keeps serving the hub meanwhile).
async fn run(endpoint: &str, swarm: &str, args: &[&str]) -> Output {
    let mut cmd = base(endpoint, swarm);
    cmd.args(args);
    tokio::task::spawn_blocking(move || cmd.output().expect("run cinedome-operator"))
        .await
        .expect("join")
}

fn spawn(endpoint: &str, swarm: &str, args: &[&str]) -> Child {
    base(endpoint, swarm)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn cinedome-operator")
}

async fn hub(endpoint: &str) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("scouting/multicast/enabled", "false").expect("config");
    c.insert_json5("listen/endpoints", &format!("[\"{endpoint}\"]")).expect("config");
    zenoh::open(c).await.expect("open")
}

fn state(id: u32, seq: u64) -> AgentState {
    AgentState {
        schema: SCHEMA_VERSION,
        id,
        seq,
        stamp: 0.0,
        mode: Mode::Active,
        health: Health {
            vehicle: InputHealth::Fresh,
            target: InputHealth::Fresh,
            density: InputHealth::Fresh,
            rejected: 0,
        },
        position: Vec3::new(8.0, 0.0, 0.0),
        velocity: Vec3::zeros(),
        projection: Vec3::new(8.0, 0.0, 0.0),
        centroid: Vec3::new(7.0, 0.0, 0.0),
        dc_dt: Vec3::zeros(),
        tracking: Vec3::zeros(),
        radius: 8.0,
        mass: 1.0,
        degenerate: false,
        neighbours: vec![6],
        density_version: 0,
    }
}

fn success(out: &Output) -> String {
    assert!(out.status.success(), "failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_holds_what_one_shot_commands_set() {
    // `serve` is the swarm's meeting point here: it listens, the one-shot commands connect
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let swarm = "cmd-serve";
    let log = tempfile::NamedTempFile::new().expect("log");
    let mut serve = Command::new(BIN)
        .args(["--swarm", swarm, "-l", &endpoint, "serve"])
        .env("RUST_LOG", "cinedome_operator=info")
        .stdout(Stdio::null())
        .stderr(log.reopen().expect("log"))
        .spawn()
        .expect("spawn serve");
    let listening = async {
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    };
    tokio::time::timeout(Duration::from_secs(10), listening).await.expect("serve listens");
    let out = success(&run(&endpoint, swarm, &["shot", "lateral"]).await);
    assert!(out.contains("2 hot spot(s), shot lateral"), "{out}");
    assert!(!out.contains("no state holder"), "serve answers even before it holds a scene: {out}");
    let o = run(&endpoint, swarm, &["hotspot", "remove", "1"]).await;
    let serve_log = std::fs::read_to_string(log.path()).unwrap_or_default();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}\nserve: {serve_log}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("1 hot spot(s)") && !out.contains("no state holder"), "{out}");
    let listed = success(&run(&endpoint, swarm, &["hotspot", "list", "--json"]).await);
    let v: serde_json::Value = serde_json::from_str(&listed).expect("json");
    assert_eq!(v["scene"]["shot"], "lateral");
    assert_eq!(v["scene"]["hotspots"].as_array().map(Vec::len), Some(1));
    assert_eq!(v["scene"]["hotspots"][0]["id"], 2);
    serve.kill().expect("kill serve");
    let _ = serve.wait();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn status_once_and_record_then_replay() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let hub = hub(&endpoint).await;
    let swarm = "cmd-status";
    let keys = Keys::new(swarm).expect("keys");
    let token = hub.liveliness().declare_token(keys.alive(5)).await.expect("token");
    let (h2, k2) = (hub.clone(), keys.clone());
    let publisher = tokio::spawn(async move {
        for seq in 0.. {
            let key = k2.agent_state(Bin { ring: 0, sector: 1 }, 5);
            h2.put(key, encode(&state(5, seq))).await.expect("put");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    });
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("run.mcap");
    let file_s = file.to_str().expect("utf-8");
    let recorder = spawn(&endpoint, swarm, &["record", file_s, "--duration", "3"]);

    let out = success(&run(&endpoint, swarm, &["status", "--json", "--once", "--wait", "1"]).await);
    let snap: serde_json::Value = serde_json::from_str(out.trim()).expect("snapshot json");
    let agents = snap["agents"].as_array().expect("agents");
    assert_eq!(agents.len(), 1, "{snap}");
    assert_eq!(agents[0]["id"], 5);
    assert_eq!(agents[0]["mode"], "active");
    assert_eq!(agents[0]["alive"], true);
    assert_eq!(agents[0]["neighbours"][0], 6);
    assert!((agents[0]["e_cvt"].as_f64().expect("e_cvt") - 1.0).abs() < 1e-9);
    let table = success(&run(&endpoint, swarm, &["status", "--once", "--wait", "0.5"]).await);
    assert!(table.contains("active") && table.contains("no target"), "{table}");

    let rec = recorder.wait_with_output().expect("recorder");
    assert!(rec.status.success());
    publisher.abort();
    drop(token);
    let summary = success(
        &Command::new(BIN).args(["--swarm", swarm, "replay", file_s]).output().expect("replay"),
    );
    let s: serde_json::Value = serde_json::from_str(&summary).expect("summary json");
    let states = s["agents"]["5"]["states"].as_u64().expect("states of agent 5");
    assert!(states >= 10, "{s}");
    assert!((s["agents"]["5"]["mean_ecvt"].as_f64().expect("mean") - 1.0).abs() < 1e-9);
    assert_eq!(s["last"]["agents"][0]["id"], 5);

    // the same recording replays to the same summary, metrics and plot, every time
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for out in [&a, &b] {
        let o = Command::new(BIN)
            .args([
                "--swarm",
                swarm,
                "replay",
                file_s,
                "--out",
                out.to_str().expect("utf-8"),
                "--dt",
                "0.25",
            ])
            .output()
            .expect("replay --out");
        success(&o);
    }
    let read = |d: &std::path::Path, f: &str| std::fs::read(d.join(f)).expect(f);
    let csv = String::from_utf8(read(&a, "metrics.csv")).expect("utf-8");
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert!(rows.len() >= 8, "{csv}");
    assert!(rows.iter().any(|r| r.ends_with(",1")), "agent 5 counted: {csv}");
    assert!(
        rows.iter().filter(|r| r.ends_with(",1")).all(|r| r.contains(",1.000000000,")),
        "E_CVT = 1: {csv}"
    );
    assert_eq!(read(&a, "metrics.csv"), read(&b, "metrics.csv"));
    assert_eq!(read(&a, "summary.json"), read(&b, "summary.json"));
    assert_eq!(read(&a, "metrics.svg"), read(&b, "metrics.svg"));
    assert!(read(&a, "metrics.png").len() > 1000);
    hub.close().await.expect("close");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_shot_commands_reach_serve_through_a_hub() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let hub = hub(&endpoint).await;
    let swarm = "cmd-hub";
    let mut serve = spawn(&endpoint, swarm, &["serve"]);
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let out = success(&run(&endpoint, swarm, &["shot", "orbit"]).await);
    assert!(out.contains("shot orbit"), "{out}");
    let out = success(&run(&endpoint, swarm, &["hotspot", "list", "--json"]).await);
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["scene"]["shot"], "orbit");
    serve.kill().expect("kill serve");
    let _ = serve.wait();
    hub.close().await.expect("close");
}
