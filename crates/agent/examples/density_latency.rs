//! Latency from a density publish to updated commands on all agents: 10 agents, each
//! with its own Zenoh session on 127.0.0.1, kinematic vehicles.
//!
//! `cargo run -p cinedome-agent --example density_latency [-- N ROUNDS]`. An agent ticks
//! at once when a new density arrives, so the latency is transport + one cell evaluation.

// A measuring tool: it prints its results, and a failed setup is a panic with a message.
#![allow(clippy::print_stdout, clippy::unwrap_used)]

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use cinedome_agent::config::{AgentConfig, AgentLaw};

/// The law from `$LAW` (default tvd-d1-tangent).
fn law() -> AgentLaw {
    std::env::var("LAW").ok().and_then(|l| l.parse().ok()).unwrap_or(AgentLaw::TvdD1Tangent)
}
use cinedome_agent::driver::{self, shared_clock_now};
use cinedome_agent::{KinematicVehicle, Vehicle};
use cinedome_coverage::geometry::Spherical;
use cinedome_wire::{AgentState, Keys, decode};
use tokio_util::sync::CancellationToken;
use zenoh::bytes::Encoding;

#[tokio::main]
async fn main() {
    let mut args = std::env::args().skip(1);
    let n: u32 = args.next().and_then(|a| a.parse().ok()).unwrap_or(10);
    let rounds: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(10);
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let mut hub_cfg = zenoh::Config::default();
    hub_cfg.insert_json5("listen/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]")).unwrap();
    hub_cfg.insert_json5("scouting/multicast/enabled", "false").unwrap();
    let hub = zenoh::open(hub_cfg).await.unwrap();
    let keys = Keys::new("latency").unwrap();
    let seen: Arc<Mutex<HashMap<u32, (u64, Instant)>>> = Arc::default();
    let s = seen.clone();
    let _sub = hub
        .declare_subscriber(keys.all_agent_states())
        .callback(move |sample| {
            if let Ok(st) = decode::<AgentState>(&sample.payload().to_bytes()) {
                let mut m = s.lock().unwrap();
                let e = m.entry(st.id).or_insert((st.density_version, Instant::now()));
                if e.0 != st.density_version {
                    *e = (st.density_version, Instant::now());
                }
            }
        })
        .await
        .unwrap();
    let stop = CancellationToken::new();
    let mut tasks = Vec::new();
    for id in 0..n {
        let mut cfg = AgentConfig {
            swarm: "latency".into(),
            law: law(),
            auto_start: true,
            ..AgentConfig::default()
        };
        cfg.zenoh.connect = vec![format!("tcp/127.0.0.1:{port}")];
        cfg.limits.min_altitude = -100.0;
        let x = Spherical { polar: 0.3 + 0.1 * f64::from(id).sqrt(), azimuth: f64::from(id) * 2.4 }
            .unit()
            * cfg.dome.radius;
        let v: Box<dyn Vehicle> = Box::new(KinematicVehicle::new(x));
        tasks.push(tokio::spawn(driver::run(id, cfg, v, stop.clone())));
    }
    while seen.lock().unwrap().len() < n as usize {
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_secs(2)).await;
    let mut latencies = Vec::new();
    for version in 1..=rounds {
        let polar = 0.4 + 0.1 * version as f64;
        let json = format!(
            r#"{{"schema":1,"version":{version},"epoch":{},"field":{{"floor":0.05,"hotspots":[{{"polar":{polar},"azimuth":1.0,"sigma":2.2,"amplitude":10}}]}}}}"#,
            shared_clock_now()
        );
        let sent = Instant::now();
        hub.put(keys.density(), json).encoding(Encoding::APPLICATION_JSON).await.unwrap();
        loop {
            let done = {
                let m = seen.lock().unwrap();
                (m.len() == n as usize && m.values().all(|(v, _)| *v == version)).then(|| {
                    m.values().map(|(_, at)| at.duration_since(sent)).max().unwrap_or_default()
                })
            };
            if let Some(l) = done {
                latencies.push(l);
                break;
            }
            if sent.elapsed() > Duration::from_secs(5) {
                println!("round {version}: not all agents updated within 5 s");
                break;
            }
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
        tokio::time::sleep(Duration::from_millis(300)).await;
    }
    latencies.sort();
    if !latencies.is_empty() {
        println!(
            "density publish -> updated state from all {n} agents, {} rounds: min {:?}, median {:?}, max {:?}",
            latencies.len(),
            latencies[0],
            latencies[latencies.len() / 2],
            latencies[latencies.len() - 1]
        );
    }
    stop.cancel();
    for t in tasks {
        let _ = t.await;
    }
}
