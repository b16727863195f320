//! The operator's timeline (fractions of the scripted duration D after `swarm start`):
//!
//! | when | what |
//! | --- | --- |
//! | before | state holder and target (a circle) running, shot `spread`, vehicles and agents up |
//! | 0 | `swarm start`: every agent arms, takes off and spreads over the dome |
//! | 0.30 D | `hotspot add`: a hot spot circling the subject (world frame, 12°/s) |
//! | 0.35 D | agent `dropout-agent` dies; its link's watchdog lands its vehicle |
//! | 0.45 D | garbage on the density key (must be counted and ignored) |
//! | 0.55 D | `shot lateral` replaces the scene |
//! | 0.60 D | the agent restarts and `swarm start --id` sends it back up |
//! | D | the recorder's last sample; agents stop; files are written |

use std::time::{Duration, Instant};

use cinedome_operator::edit::{self, Edit};
use cinedome_operator::net::{self, NetOptions};
use cinedome_operator::scene::{Frame, HotspotSpec};
use cinedome_operator::shots::ShotLibrary;
use cinedome_operator::trajectory::Trajectory;
use cinedome_operator::{command, holder, runner};
use cinedome_wire::{CommandKind, Keys};
use tokio_util::sync::CancellationToken;
use zenoh::Session;

use crate::config::DemoConfig;
use crate::fleet::Fleet;
use crate::output::{self, DemoSummary, DropoutReport, Faults, Tally};
use crate::recorder::Recorder;
use crate::{DemoError, Result};

const QUERY: Duration = Duration::from_millis(500);
const ACK: Duration = Duration::from_secs(3);

/// Everything the timeline needs.
struct Run {
    session: Session,
    keys: Keys,
    tally: Tally,
}

impl Run {
    async fn shot(&mut self, name: &str) -> Result<()> {
        let shot = ShotLibrary::shipped()?.get(name)?.clone();
        let (_, density, _, _) =
            edit::run(&self.session, &self.keys, &Edit::Shot(shot), QUERY).await?;
        self.tally.density_updates += 1;
        tracing::info!(shot = name, version = density.version, "shot preset published");
        Ok(())
    }

    async fn moving_hotspot(&mut self) -> Result<()> {
        let spec = HotspotSpec {
            id: 0,
            frame: Frame::World,
            polar: 50f64.to_radians(),
            azimuth: 0.0,
            polar_rate: 0.0,
            azimuth_rate: 12f64.to_radians(),
            sigma: 2.5,
            amplitude: 10.0,
            a: 0.0,
            f: 0.0,
        };
        let (_, density, id, _) =
            edit::run(&self.session, &self.keys, &Edit::Add(spec), QUERY).await?;
        self.tally.density_updates += 1;
        tracing::info!(?id, version = density.version, "moving hot spot added");
        Ok(())
    }

    /// `swarm CMD [--id]`; returns the ids that accepted.
    async fn command(&mut self, kind: CommandKind, id: Option<u32>) -> Result<Vec<u32>> {
        let report = command::send(&self.session, &self.keys, kind, id, ACK).await?;
        self.tally.commands_sent += 1;
        let accepted: Vec<u32> =
            report.acks.values().filter(|a| a.accepted).map(|a| a.id).collect();
        self.tally.commands_refused += report.acks.values().filter(|a| !a.accepted).count() as u64;
        self.tally.acks_missing += report.missing.len() as u64;
        for line in report.lines() {
            tracing::info!(command = ?kind, "{line}");
        }
        Ok(accepted)
    }

    /// Start every id in `ids`, retrying the ones that refuse (no position yet) or miss.
    async fn start(&mut self, ids: &[u32], deadline: Instant) -> Result<()> {
        let mut pending: Vec<u32> = ids.to_vec();
        let all = pending.len() > 1;
        let mut first = true;
        while !pending.is_empty() {
            if Instant::now() >= deadline {
                return Err(DemoError::Setup(format!("agents {pending:?} never accepted start")));
            }
            if first && all {
                let ok = self.command(CommandKind::Start, None).await?;
                pending.retain(|id| !ok.contains(id));
            } else {
                let id = pending[0];
                if self.command(CommandKind::Start, Some(id)).await?.contains(&id) {
                    pending.remove(0);
                } else {
                    tokio::time::sleep(Duration::from_millis(300)).await;
                }
            }
            first = false;
        }
        Ok(())
    }

    async fn garbage(&mut self) -> Result<()> {
        let density = self.keys.density();
        for bytes in [&b"\x00\xffnot json"[..], br#"{"schema":1,"version":1e999}"#, b""] {
            net::put_bytes(&self.session, &density, bytes.to_vec()).await?;
            self.tally.garbage_published += 1;
        }
        tracing::info!("garbage published on the density key");
        Ok(())
    }
}

/// Open the operator's session as the star's listening peer on a free loopback port.
async fn open_hub() -> Result<(Session, String)> {
    let mut last = String::new();
    for _ in 0..5 {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .map_err(|e| DemoError::Setup(format!("no free loopback port: {e}")))?;
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let opts = NetOptions { listen: vec![endpoint.clone()], ..NetOptions::default() };
        match net::open(&opts).await {
            Ok(s) => return Ok((s, endpoint)),
            Err(e) => last = e.to_string(),
        }
    }
    Err(DemoError::Setup(format!("cannot open the operator's session: {last}")))
}

/// Wait until `cond` holds (polling every 100 ms) or `timeout` passes.
async fn wait_until(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if cond() {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    cond()
}

/// The whole demo.
pub async fn run(cfg: DemoConfig) -> Result<DemoSummary> {
    cfg.validate()?;
    std::fs::create_dir_all(&cfg.out)
        .map_err(|source| DemoError::Io { path: cfg.out.display().to_string(), source })?;
    let wall = Instant::now();
    let shutdown = CancellationToken::new();
    let result = run_inner(&cfg, &shutdown, wall).await;
    shutdown.cancel();
    result
}

async fn run_inner(
    cfg: &DemoConfig,
    shutdown: &CancellationToken,
    wall: Instant,
) -> Result<DemoSummary> {
    let (session, hub) = open_hub().await?;
    let keys = Keys::new(&cfg.swarm).map_err(|e| DemoError::Setup(e.to_string()))?;
    tracing::info!(%hub, swarm = %cfg.swarm, n = cfg.n, duration = cfg.duration, "operator session open");
    let operator_stop = shutdown.child_token();
    let holder_task = {
        let (s, k, stop) = (session.clone(), keys.clone(), operator_stop.clone());
        tokio::spawn(async move { holder::serve(&s, &k, stop.cancelled_owned()).await })
    };
    let target_task = {
        let (s, k, stop) = (session.clone(), keys.clone(), operator_stop.clone());
        let traj = Trajectory::Circle {
            center: cfg.subject_center(),
            radius: cfg.subject_radius,
            period: cfg.subject_period,
            clockwise: false,
        };
        let opts = runner::TargetOptions { radius: Some(cfg.radius), ..Default::default() };
        tokio::spawn(async move { runner::run(&s, &k, &traj, &opts, stop.cancelled_owned()).await })
    };
    let mut recorder = Recorder::new(&session, &keys, cfg.n, cfg.radius).await?;
    let mut run = Run { session: session.clone(), keys: keys.clone(), tally: Tally::default() };
    run.shot("spread").await?;

    let mut fleet = Fleet::start(cfg, &hub, shutdown).await?;
    fleet.wait_connected(Duration::from_secs(15)).await?;
    for i in 0..cfg.n {
        fleet.spawn_agent(i)?;
    }
    let n = cfg.n;
    if !wait_until(Duration::from_secs(40), || recorder.fresh_ids().len() == n).await {
        return Err(DemoError::Setup(format!(
            "only agents {:?} of {n} were heard within 40 s",
            recorder.fresh_ids()
        )));
    }
    let ids: Vec<u32> = (0..n as u32).collect();
    run.start(&ids, Instant::now() + Duration::from_secs(30)).await?;
    tracing::info!(setup_s = wall.elapsed().as_secs_f64(), "swarm started");

    let timeline = timeline(cfg, &mut run, &mut fleet, &mut recorder).await;
    let (dropout, spread_snapshot) = match timeline {
        Ok(v) => v,
        Err(e) => {
            let _ = fleet.stop_all().await;
            fleet.stop_vehicles().await;
            return Err(e);
        }
    };
    let finals = output::final_agents(&recorder, n);
    let (rejected, undecodable) = recorder.rejected();
    let stopped = fleet.stop_all().await;
    operator_stop.cancel();
    let target_messages = match target_task.await {
        Ok(Ok(count)) => count,
        Ok(Err(e)) => return Err(e.into()),
        Err(e) => return Err(DemoError::Setup(format!("target task failed: {e}"))),
    };
    if let Ok(Err(e)) = holder_task.await {
        tracing::warn!(error = %e, "state holder stopped with an error");
    }
    let counters = fleet.counters();
    let sim_rejected = fleet.sim_rejected_setpoints();
    fleet.stop_vehicles().await;
    stopped?;
    run.tally.target_messages = target_messages;
    let faults = Faults {
        dropouts_detected: u64::from(dropout.detected_after_s.is_some()),
        rejoins_absorbed: u64::from(dropout.absorbed_after_s.is_some()),
        payloads_rejected: rejected,
        states_undecodable: undecodable,
        commands_refused: run.tally.commands_refused,
        acks_missing: run.tally.acks_missing,
        link_watchdog_actions: counters.watchdog_actions,
        link_losses: counters.link_losses,
        setpoints_non_finite: counters.setpoints_non_finite,
        vehicle_rejected_setpoints: sim_rejected,
    };
    let summary = DemoSummary::build(
        cfg,
        &recorder,
        &run.tally,
        faults,
        dropout,
        finals,
        wall.elapsed().as_secs_f64(),
    );
    let files = output::write_all(cfg, &summary, &recorder, spread_snapshot)?;
    tracing::info!(files = files.len(), out = %cfg.out.display(), "demo written");
    Ok(summary.with_files(files))
}

/// The scripted part, sampled every `sample-period`.
async fn timeline(
    cfg: &DemoConfig,
    run: &mut Run,
    fleet: &mut Fleet,
    recorder: &mut Recorder,
) -> Result<(DropoutReport, Option<output::SnapshotAt>)> {
    let d = cfg.duration;
    let k = cfg.dropout_agent;
    let ki = k as usize;
    let mut dropout = DropoutReport { agent: k, ..DropoutReport::default() };
    let mut spread_snapshot = None;
    let (mut hotspot_done, mut garbage_done, mut shot_done) = (false, false, false);
    let mut restart_pending = false;
    let start = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_secs_f64(cfg.sample_period));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut next_progress = 0.0;
    loop {
        tick.tick().await;
        let t = start.elapsed().as_secs_f64();
        if t >= d {
            break;
        }
        let sample = recorder.sample(t, &fleet.positions());
        if t >= next_progress {
            next_progress += 5.0;
            if let Some(s) = sample {
                let per = |x: f64| if s.n_active > 0 { x / s.n_active as f64 } else { 0.0 };
                tracing::info!(
                    t = format!("{t:.1}"),
                    active = s.n_active,
                    es_per_uav = format!("{:.3}", per(s.e_s)),
                    ecvt_per_uav = format!("{:.3}", per(s.e_cvt)),
                    min_sep = format!("{:.2}", s.min_separation),
                    "progress"
                );
            }
        }
        for i in 0..cfg.n {
            if i != ki && !fleet.agent_running(i) {
                return Err(DemoError::Setup(format!("agent {i} stopped on its own")));
            }
        }
        if !hotspot_done && t >= 0.30 * d {
            spread_snapshot = recorder.snapshot();
            run.moving_hotspot().await?;
            hotspot_done = true;
        }
        if dropout.left_at_s.is_none() && t >= 0.35 * d {
            tracing::warn!(agent = k, "agent drops out (its task is stopped)");
            fleet.stop_agent(ki).await?;
            dropout.left_at_s = Some(t);
        }
        if let (Some(left), None) = (dropout.left_at_s, dropout.detected_after_s)
            && !restart_pending
            && dropout.returned_at_s.is_none()
            && recorder.fresh_state(k).is_none()
            && !recorder.listed_by_others(k)
        {
            dropout.detected_after_s = Some(t - left);
            tracing::info!(agent = k, after_s = t - left, "dropout detected: no agent lists it");
        }
        if !garbage_done && t >= 0.45 * d {
            run.garbage().await?;
            garbage_done = true;
        }
        if !shot_done && t >= 0.55 * d {
            run.shot("lateral").await?;
            shot_done = true;
        }
        if dropout.returned_at_s.is_none() && !restart_pending && t >= 0.60 * d {
            tracing::info!(agent = k, "agent restarts");
            fleet.spawn_agent(ki)?;
            restart_pending = true;
        }
        if restart_pending
            && recorder.fresh_state(k).is_some()
            && run.command(CommandKind::Start, Some(k)).await?.contains(&k)
        {
            restart_pending = false;
            dropout.returned_at_s = Some(start.elapsed().as_secs_f64());
            tracing::info!(agent = k, "returned agent accepted start");
        }
        if let (Some(back), None) = (dropout.returned_at_s, dropout.absorbed_after_s)
            && let Some(s) = recorder.fresh_state(k)
            && s.mode == cinedome_wire::Mode::Active
            && s.position.z > output::REJOIN_ALTITUDE
            && recorder.off_surface(&s.position).is_some_and(|e| e < output::ON_DOME)
            && recorder.listed_by_others(k)
        {
            dropout.absorbed_after_s = Some(t - back);
            tracing::info!(agent = k, after_s = t - back, "returned agent re-absorbed on the dome");
        }
    }
    Ok((dropout, spread_snapshot))
}
