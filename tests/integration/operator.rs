//! The operator over real Zenoh on 127.0.0.1: what a plain subscriber receives, how a
//! late joiner gets the current state from the holder, swarm command acks, and a
//! recording that replays to the same messages.

use std::future::Future;
use std::time::Duration;

use cinedome_coverage::geometry::Vec3;
use cinedome_operator::edit::{self, Edit};
use cinedome_operator::net::{self, NetOptions, Session};
use cinedome_operator::runner::{self, TargetOptions};
use cinedome_operator::scene::{Frame, HotspotSpec};
use cinedome_operator::shots::ShotLibrary;
use cinedome_operator::state::{SceneState, scene_key};
use cinedome_operator::trajectory::Trajectory;
use cinedome_operator::{command, holder, record, relay};
use cinedome_wire::{
    AgentState, Bin, CommandAck, CommandKind, DensityUpdate, Health, InputHealth, Keys, Mode,
    SCHEMA_VERSION, SwarmCommand, Target, decode, encode,
};
use tokio::sync::oneshot;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("no free loopback port")
}

async fn within<T>(secs: f64, what: &str, fut: impl Future<Output = T>) -> T {
    match tokio::time::timeout(Duration::from_secs_f64(secs), fut).await {
        Ok(v) => v,
        Err(_) => panic!("timed out after {secs} s: {what}"),
    }
}

/// A hub listening on a free loopback port, and the options to reach it.
async fn hub() -> (Session, NetOptions) {
    let port = free_port();
    let opts = NetOptions {
        connect: vec![],
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        multicast_scouting: false,
    };
    let hub = within(10.0, "open hub", net::open(&opts)).await.expect("hub");
    let peer = NetOptions {
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        listen: vec!["tcp/127.0.0.1:0".into()],
        multicast_scouting: false,
    };
    (hub, peer)
}

async fn peer(opts: &NetOptions) -> Session {
    let s = within(10.0, "open peer", net::open(opts)).await.expect("peer");
    // let the transport and declarations settle
    tokio::time::sleep(Duration::from_millis(400)).await;
    s
}

fn stopper() -> (oneshot::Sender<()>, impl Future<Output = ()>) {
    let (tx, rx) = oneshot::channel::<()>();
    (tx, async move {
        let _ = rx.await;
    })
}

fn heading_spot() -> HotspotSpec {
    HotspotSpec {
        id: 0,
        frame: Frame::Heading,
        polar: 1.0,
        azimuth: 0.0,
        polar_rate: 0.0,
        azimuth_rate: 0.0,
        sigma: 2.2,
        amplitude: 10.0,
        a: 0.0,
        f: 0.0,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn operator_plain_subscriber_gets_target_and_density_as_json() {
    let (hub, opts) = hub().await;
    let keys = Keys::new("op-plain").expect("keys");
    let sub_target = hub.declare_subscriber(keys.target()).await.expect("sub");
    let sub_density = hub.declare_subscriber(keys.density()).await.expect("sub");
    let op = peer(&opts).await;

    // a subject circling counter-clockwise starts at (r, 0) heading north (+y)
    let traj = Trajectory::Circle {
        center: Vec3::new(1.0, 2.0, 0.0),
        radius: 5.0,
        period: 40.0,
        clockwise: false,
    };
    let (stop, stopped) = stopper();
    let op2 = op.clone();
    let keys2 = keys.clone();
    let runner = tokio::spawn(async move {
        runner::run(&op2, &keys2, &traj, &TargetOptions::default(), stopped).await
    });
    let sample = within(5.0, "first target", sub_target.recv_async()).await.expect("target sample");
    assert_eq!(sample.encoding().to_string(), "application/json");
    let target: Target = decode(&sample.payload().to_bytes()).expect("target decodes");
    assert_eq!(target.prediction.len(), 10);
    assert!(target.prediction[0].t > target.stamp);
    assert!(((target.position - Vec3::new(1.0, 2.0, 0.0)).norm() - 5.0).abs() < 1e-9);

    // a heading-relative hot spot straight ahead resolves to the subject's heading
    let _ = within(5.0, "more targets", sub_target.recv_async()).await;
    let (state, published, id, held) =
        edit::run(&op, &keys, &Edit::Add(heading_spot()), Duration::from_millis(500))
            .await
            .expect("edit");
    assert_eq!(id, Some(1));
    assert!(!held, "no holder runs in this test");
    let sample = within(5.0, "density", sub_density.recv_async()).await.expect("density sample");
    assert_eq!(sample.encoding().to_string(), "application/json");
    let density: DensityUpdate = decode(&sample.payload().to_bytes()).expect("density decodes");
    assert_eq!(density.version, state.scene.version);
    assert_eq!(density, published);
    let h = &density.field.hotspots[0];
    let heading = target.velocity.y.atan2(target.velocity.x);
    let drift = (h.center_at(density.epoch - density.epoch).azimuth - heading).abs();
    assert!(drift < 0.2, "hot spot azimuth {} vs heading {heading}", h.azimuth);
    assert!((h.azimuth_rate - std::f64::consts::TAU / 40.0).abs() < 1e-3, "turns with the subject");

    stop.send(()).expect("stop runner");
    let n = within(5.0, "runner stops", runner).await.expect("join").expect("runner ok");
    assert!(n >= 2);
    op.close().await.expect("close");
    hub.close().await.expect("close");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn operator_late_joiner_gets_the_current_state_from_the_holder() {
    let (hub, opts) = hub().await;
    let keys = Keys::new("op-late").expect("keys");
    let holder_session = peer(&opts).await;
    let (stop_holder, holder_stopped) = stopper();
    let (hs, hk) = (holder_session.clone(), keys.clone());
    let holder = tokio::spawn(async move { holder::serve(&hs, &hk, holder_stopped).await });
    tokio::time::sleep(Duration::from_millis(300)).await;

    // one-shot commands, each from its own short-lived session
    let lead = ShotLibrary::shipped().expect("shots").get("lead").expect("lead").clone();
    let first = {
        let s = peer(&opts).await;
        let (st, d, _, _) = edit::run(&s, &keys, &Edit::Shot(lead), Duration::from_millis(500))
            .await
            .expect("shot");
        s.close().await.expect("close");
        assert_eq!(d.version, st.scene.version);
        st
    };
    tokio::time::sleep(Duration::from_millis(300)).await;
    let second = {
        let s = peer(&opts).await;
        let (st, _, id, held) =
            edit::run(&s, &keys, &Edit::Add(heading_spot()), Duration::from_millis(800))
                .await
                .expect("add");
        s.close().await.expect("close");
        assert!(held, "the holder answered");
        assert_eq!(id, Some(2), "the lead shot's hot spot is kept, ids continue");
        st
    };
    assert_eq!(
        second.scene.version,
        first.scene.version + 1,
        "versions continue through the holder"
    );
    assert_eq!(second.scene.hotspots.len(), 2);
    tokio::time::sleep(Duration::from_millis(300)).await;

    // a target published once, then its publisher gone
    {
        let s = peer(&opts).await;
        let t = Target {
            schema: SCHEMA_VERSION,
            stamp: net::now(),
            position: Vec3::new(3.0, 4.0, 0.0),
            velocity: Vec3::zeros(),
            radius: Some(8.0),
            prediction: vec![],
        };
        net::put(&s, &keys.target(), &t).await.expect("put target");
        tokio::time::sleep(Duration::from_millis(300)).await;
        s.close().await.expect("close");
    }

    // the late joiner asks
    let late = peer(&opts).await;
    let densities =
        net::query_messages::<DensityUpdate>(&late, &keys.density(), Duration::from_secs(1))
            .await
            .expect("query");
    assert_eq!(densities.len(), 1, "the holder answers");
    assert_eq!(densities[0].version, second.scene.version);
    assert_eq!(densities[0].field.hotspots.len(), 2);
    let targets = net::query_messages::<Target>(&late, &keys.target(), Duration::from_secs(1))
        .await
        .expect("query");
    assert_eq!(targets.len(), 1);
    assert!((targets[0].position - Vec3::new(3.0, 4.0, 0.0)).norm() < 1e-12);
    let scenes =
        net::query_all(&late, &scene_key(&keys), Duration::from_secs(1), SceneState::decode)
            .await
            .expect("query");
    assert_eq!(scenes.len(), 1);
    assert_eq!(scenes[0].scene.shot.as_deref(), Some("lead"));

    stop_holder.send(()).expect("stop");
    within(5.0, "holder stops", holder).await.expect("join").expect("holder ok");
    late.close().await.expect("close");
    holder_session.close().await.expect("close");
    hub.close().await.expect("close");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn operator_swarm_command_reports_who_acked() {
    let (hub, opts) = hub().await;
    let keys = Keys::new("op-cmd").expect("keys");
    // three fake agents: 1 accepts, 2 refuses, 3 is alive but never answers
    let agents = peer(&opts).await;
    let mut tokens = Vec::new();
    for id in [1u32, 2, 3] {
        tokens.push(agents.liveliness().declare_token(keys.alive(id)).await.expect("token"));
    }
    let cmds = agents.declare_subscriber(keys.command()).await.expect("sub");
    let (a2, k2) = (agents.clone(), keys.clone());
    let responder = tokio::spawn(async move {
        while let Ok(s) = cmds.recv_async().await {
            let Ok(cmd) = decode::<SwarmCommand>(&s.payload().to_bytes()) else { continue };
            for (id, accepted) in [(1u32, true), (2, false)] {
                let ack = CommandAck {
                    schema: SCHEMA_VERSION,
                    id,
                    seq: cmd.seq,
                    command: cmd.command,
                    accepted,
                    mode: if accepted { Mode::Landing } else { Mode::Idle },
                    reason: (!accepted).then(|| "vehicle not ready".to_string()),
                    stamp: net::now(),
                };
                if cmd.target.is_none_or(|t| t == id) {
                    net::put(&a2, &k2.ack(id), &ack).await.expect("ack");
                }
            }
        }
    });
    let op = peer(&opts).await;
    let report = command::send(&op, &keys, CommandKind::Land, None, Duration::from_millis(1500))
        .await
        .expect("send");
    assert_eq!(report.expected, vec![1, 2, 3]);
    assert!(report.acks[&1].accepted);
    assert!(!report.acks[&2].accepted);
    assert_eq!(report.missing, vec![3]);
    assert!(!report.all_accepted());
    assert!(
        report.lines().iter().any(|l| l.contains("agent 2") && l.contains("vehicle not ready"))
    );

    let one = command::send(&op, &keys, CommandKind::Hold, Some(1), Duration::from_millis(1500))
        .await
        .expect("send");
    assert_eq!(one.expected, vec![1]);
    assert!(one.all_accepted(), "{:?}", one.lines());

    responder.abort();
    drop(tokens);
    op.close().await.expect("close");
    agents.close().await.expect("close");
    hub.close().await.expect("close");
}

fn agent_state(id: u32, seq: u64) -> AgentState {
    AgentState {
        schema: SCHEMA_VERSION,
        id,
        seq,
        stamp: net::now(),
        mode: Mode::Active,
        health: Health {
            vehicle: InputHealth::Fresh,
            target: InputHealth::Fresh,
            density: InputHealth::Fresh,
            rejected: 0,
        },
        position: Vec3::new(0.0, 8.0, 0.0),
        velocity: Vec3::zeros(),
        projection: Vec3::new(0.0, 8.0, 0.0),
        centroid: Vec3::new(0.0, 7.5, 0.0),
        dc_dt: Vec3::zeros(),
        tracking: Vec3::zeros(),
        radius: 8.0,
        mass: 1.0,
        degenerate: false,
        neighbours: vec![],
        density_version: 0,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn operator_recording_replays_to_the_same_messages() {
    let (hub, opts) = hub().await;
    let keys = Keys::new("op-rec").expect("keys");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("swarm.mcap");
    let rec_session = peer(&opts).await;
    let (stop, stopped) = stopper();
    let (rs, rk, rp) = (rec_session.clone(), keys.clone(), path.clone());
    let recorder = tokio::spawn(async move { record::record(&rs, &rk, &rp, stopped).await });
    tokio::time::sleep(Duration::from_millis(300)).await;

    let src = peer(&opts).await;
    let token = src.liveliness().declare_token(keys.alive(7)).await.expect("token");
    let mut sent: Vec<(String, Vec<u8>)> = Vec::new();
    for seq in 0..5u64 {
        let key = keys.agent_state(Bin { ring: 1, sector: 2 }, 7);
        let bytes = encode(&agent_state(7, seq));
        sent.push((key.clone(), bytes.clone()));
        net::put_bytes(&src, &key, bytes).await.expect("put");
        let t = Target {
            schema: SCHEMA_VERSION,
            stamp: net::now(),
            position: Vec3::zeros(),
            velocity: Vec3::x(),
            radius: None,
            prediction: vec![],
        };
        let bytes = encode(&t);
        sent.push((keys.target(), bytes.clone()));
        net::put_bytes(&src, &keys.target(), bytes).await.expect("put");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    stop.send(()).expect("stop");
    let n = within(5.0, "recorder stops", recorder).await.expect("join").expect("record ok");

    let recs = record::read(&path).expect("read");
    assert_eq!(n, recs.len() as u64);
    let samples: Vec<(String, Vec<u8>)> = recs
        .iter()
        .filter(|r| !r.key.contains("/alive/"))
        .map(|r| (r.key.clone(), r.payload.clone()))
        .collect();
    assert_eq!(samples, sent, "the file holds exactly what was published, in order");
    assert!(recs.iter().any(|r| r.key == keys.alive(7)), "liveliness is recorded");
    assert!(recs.windows(2).all(|w| w[0].log_time <= w[1].log_time));

    let summary = record::summarize(&keys, "op-rec", &recs);
    assert_eq!(summary.agents[&7].states, 5);
    assert!((summary.agents[&7].mean_ecvt - 0.5).abs() < 1e-9);
    assert_eq!(summary.by_kind["target"], 5);
    assert_eq!(summary.last.agents[0].alive, Some(true));

    // publishing the recording again gives a subscriber the same messages
    let listener = peer(&opts).await;
    let sub = listener.declare_subscriber(format!("{}/**", keys.prefix())).await.expect("sub");
    tokio::time::sleep(Duration::from_millis(300)).await;
    let replayer = peer(&opts).await;
    let published = record::republish(&replayer, &recs, 4.0).await.expect("republish");
    assert_eq!(published, sent.len() as u64);
    let mut again = Vec::new();
    while again.len() < sent.len() {
        let s = within(5.0, "replayed sample", sub.recv_async()).await.expect("sample");
        again.push((s.key_expr().to_string(), s.payload().to_bytes().into_owned()));
    }
    assert_eq!(again, sent);
    assert_eq!(record::summarize(&keys, "op-rec", &recs).agents, summary.agents);

    drop(token);
    for s in [listener, replayer, src, rec_session, hub] {
        s.close().await.expect("close");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn operator_relays_a_mavlink_tracker_as_the_target() {
    use cinedome_mav::mavlink::MavHeader;
    use cinedome_mav::mavlink::dialects::ardupilotmega::{GLOBAL_POSITION_INT_DATA, MavMessage};

    let (hub, opts) = hub().await;
    let keys = Keys::new("op-relay").expect("keys");
    let sub = hub.declare_subscriber(keys.target()).await.expect("sub");
    let op = peer(&opts).await;
    let port =
        std::net::UdpSocket::bind("127.0.0.1:0").and_then(|s| s.local_addr()).expect("udp").port();
    let address = relay::connection(&format!("udpin:127.0.0.1:{port}")).expect("address");
    let origin = relay::origin("47.397742,8.545594,488.0").expect("origin");
    let (stop, stopped) = stopper();
    let (o2, k2) = (op.clone(), keys.clone());
    let task = tokio::spawn(async move {
        relay::run(&o2, &k2, &address, &origin, Some(1), &TargetOptions::default(), stopped).await
    });

    let fix = |enu: [f64; 3]| {
        let at = origin.offset_by_enu(enu);
        GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 0,
            lat: (at.lat_deg * 1e7).round() as i32,
            lon: (at.lon_deg * 1e7).round() as i32,
            alt: (at.alt_m * 1e3).round() as i32,
            relative_alt: 0,
            vx: 150, // north 1.5 m/s
            vy: 0,
            vz: 0,
            hdg: 0,
        }
    };
    let frame = |sysid: u32, enu: [f64; 3]| {
        cinedome_mav::codec::encode_v2(
            MavHeader { system_id: sysid, component_id: 1, sequence: 0 },
            &MavMessage::GLOBAL_POSITION_INT(fix(enu)),
        )
    };
    let tracker = tokio::net::UdpSocket::bind("127.0.0.1:0").await.expect("tracker socket");
    let got = within(10.0, "relayed target", async {
        loop {
            // another system's fix first: it must be ignored
            tracker
                .send_to(&frame(9, [-50.0, -50.0, 0.0]), ("127.0.0.1", port))
                .await
                .expect("send");
            tracker.send_to(&frame(1, [12.0, 7.0, 3.0]), ("127.0.0.1", port)).await.expect("send");
            if let Ok(Ok(s)) =
                tokio::time::timeout(Duration::from_millis(200), sub.recv_async()).await
            {
                break decode::<Target>(&s.payload().to_bytes()).expect("target decodes");
            }
        }
    })
    .await;
    assert!((got.position - Vec3::new(12.0, 7.0, 3.0)).norm() < 0.05, "{:?}", got.position);
    assert!((got.velocity - Vec3::new(0.0, 1.5, 0.0)).norm() < 1e-9);
    assert!(!got.prediction.is_empty());
    // a late joiner asks the relay for the latest fix
    let answers = net::query_messages::<Target>(&hub, &keys.target(), Duration::from_secs(1))
        .await
        .expect("query");
    assert!(
        answers.iter().all(|t| (t.position - Vec3::new(12.0, 7.0, 3.0)).norm() < 0.05),
        "{answers:?}"
    );
    assert!(!answers.is_empty());

    stop.send(()).expect("stop");
    let n = within(5.0, "relay stops", task).await.expect("join").expect("relay ok");
    assert!(n >= 1);
    op.close().await.expect("close");
    hub.close().await.expect("close");
}
