//! `cinedome-sim demo` end to end in a short form: 4 simulated PX4-like vehicles over
//! MAVLink UDP on loopback, 4 agents with their own Zenoh sessions, the scripted operator
//! (circle, shot presets, a moving hot spot, garbage on the density key, one agent
//! dropping out and coming back), and the recorder's summary against stated bounds.
//!
//! Bounds, against what was measured in a debug build on the 2-core machine (N = 4, 36 s,
//! three runs; see crates/demo/README.md): every agent active, airborne and within 1.5 m
//! of the dome at the end (measured ≤ 0.25 m); late mean E_CVT per UAV < 2.0 m (measured
//! 0.96–1.15 m); late mean E_S per UAV < 0.6 m (measured 0.16–0.18 m); min separation
//! above 1.0 m (measured 1.9–2.7 m, lowest while the returned agent climbs back into the
//! swarm); the dropped agent vanishes from every neighbour list within 3 s (measured
//! 1.0–1.2 s) and is back on the dome, airborne and listed by a neighbour, after its
//! restart (measured 3.1–3.4 s after its start).

use cinedome_demo::{DemoConfig, DemoSummary};
use cinedome_tests::zenoh_loopback::one_swarm_at_a_time;
use cinedome_wire::Mode;

const N: usize = 4;
const DURATION: f64 = 36.0;

fn check(s: &DemoSummary) {
    assert_eq!(s.n, N);
    assert_eq!(s.law, "tvd-d1-tangent");
    for a in &s.agents {
        assert_eq!(a.mode, Some(Mode::Active), "agent {} not active at the end: {a:?}", a.id);
        assert!(a.airborne, "agent {} on the ground at the end", a.id);
        let off = a.off_surface_m.expect("subject known");
        assert!(off < 1.5, "agent {} is {off:.2} m off the dome", a.id);
        assert!(!a.neighbours.is_empty(), "agent {} has no neighbour", a.id);
    }
    assert!(s.late_mean_ecvt_per_uav < 2.0, "late E_CVT/N {}", s.late_mean_ecvt_per_uav);
    assert!(s.late_mean_es_per_uav < 0.6, "late E_S/N {}", s.late_mean_es_per_uav);
    assert!(s.mean_es_per_uav.is_finite() && s.mean_ecvt_per_uav.is_finite());
    assert!(s.min_separation_m > 1.0, "min separation {}", s.min_separation_m);
    assert!(s.max_speed_commanded <= 3.0 + 1e-9, "speed {}", s.max_speed_commanded);
    let d = &s.dropout;
    assert!(d.left_at_s.is_some(), "no dropout happened");
    let detected = d.detected_after_s.expect("the dropout was never detected");
    assert!(detected < 3.0, "dropout detected after {detected} s");
    assert!(d.returned_at_s.is_some(), "the dropped agent never accepted start again");
    assert!(d.absorbed_after_s.is_some(), "the returned agent was not re-absorbed");
    let f = &s.faults_handled;
    assert_eq!((f.dropouts_detected, f.rejoins_absorbed), (1, 1));
    assert!(f.payloads_rejected >= 3 * (N as u64 - 1), "rejected {}", f.payloads_rejected);
    assert!(f.link_watchdog_actions >= 1, "the dropped agent's vehicle was not landed");
    assert_eq!(f.vehicle_rejected_setpoints, 0);
    assert!(s.commands_sent >= 2, "start and start --id");
    assert_eq!(s.density_updates, 3, "spread, the moving hot spot, lateral");
    assert!(s.target_messages as f64 > 5.0 * DURATION, "target at 10 Hz: {}", s.target_messages);
    assert!(s.wall_s < DURATION + 60.0, "wall time {}", s.wall_s);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_demo_runs_end_to_end_and_its_summary_meets_the_bounds() {
    let _serial = one_swarm_at_a_time().await;
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("demo");
    let cfg = DemoConfig {
        n: N,
        duration: DURATION,
        out: out.clone(),
        swarm: "demo-test".into(),
        ..DemoConfig::default()
    };
    let run = tokio::time::timeout(
        std::time::Duration::from_secs_f64(DURATION + 120.0),
        cinedome_demo::run(cfg),
    )
    .await
    .expect("the demo hung");
    let summary = run.expect("the demo failed");
    eprintln!("{}", summary.table());
    check(&summary);
    // Files: the summary with the simulator's key names, the CSV, both formats of every figure.
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    let json: serde_json::Value = serde_json::from_str(&text).expect("summary.json parses");
    for key in [
        "law",
        "n",
        "duration_s",
        "wall_s",
        "mean_es_per_uav",
        "mean_ecvt_per_uav",
        "min_separation_m",
        "commands_sent",
        "faults_handled",
    ] {
        assert!(json.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(json["n"], N);
    let csv = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    assert!(csv.starts_with("t,n_active,e_s,e_cvt"));
    let rows = csv.lines().count() - 1;
    assert!(rows as f64 > 0.5 * DURATION / 0.2, "{rows} samples");
    for stem in ["fig3-metrics", "fig4-trajectories", "fig4-snapshot", "fig4-snapshot-spread"] {
        let png = std::fs::read(out.join(format!("{stem}.png"))).expect("png written");
        assert_eq!(&png[1..4], b"PNG", "{stem}.png");
        let svg = std::fs::read_to_string(out.join(format!("{stem}.svg"))).expect("svg written");
        assert!(svg.contains("<svg"), "{stem}.svg");
    }
}

#[tokio::test]
async fn bad_demo_settings_are_refused_with_the_setting_named() {
    for (cfg, field) in [
        (DemoConfig { n: 1, ..DemoConfig::default() }, "n"),
        (DemoConfig { duration: f64::NAN, ..DemoConfig::default() }, "duration"),
        (DemoConfig { dropout_agent: 9, ..DemoConfig::default() }, "dropout-agent"),
        (DemoConfig { spawn_radius: 20.0, ..DemoConfig::default() }, "spawn-radius"),
    ] {
        let e = cinedome_demo::run(cfg).await.expect_err("refused").to_string();
        assert!(e.contains(&format!("setting {field}:")), "{e:?} does not name {field}");
    }
}
