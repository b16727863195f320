//! `cinedome-operator`: the operator's console (see `--help` and crates/operator/README.md).
#![allow(clippy::print_stdout, clippy::print_stderr)] // the binary prints its results

mod cli;

use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use cinedome_operator::edit::{self, Edit};
use cinedome_operator::net::{self, NetOptions};
use cinedome_operator::shots::ShotLibrary;
use cinedome_operator::status::{DEFAULT_STALE_AFTER, SwarmTracker, render};
use cinedome_operator::{command, holder, live, record, relay, runner};
use cinedome_sim::plot::timeseries::{Curve, MetricsFigure};
use cinedome_wire::Keys;
use clap::Parser;
use tracing_subscriber::EnvFilter;

use crate::cli::{Cli, Command, HotspotCommand};

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    // Everything the user typed is checked before a session is opened.
    let plan = Plan::new(&cli)?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the runtime")?;
    rt.block_on(run(cli, plan))
}

/// The validated work of one invocation.
enum Plan {
    Serve,
    Target(cli::TargetSource, cinedome_operator::runner::TargetOptions, Option<f64>),
    Edit(Edit),
    List { json: bool },
    ShotList(ShotLibrary),
    Swarm,
    Status,
    Record,
    Replay(Vec<record::Recorded>),
}

impl Plan {
    fn new(cli: &Cli) -> Result<Plan> {
        Keys::new(&cli.swarm)?;
        Ok(match &cli.command {
            Command::Serve => Plan::Serve,
            Command::Target(t) => Plan::Target(t.source()?, t.options()?, t.duration),
            Command::Hotspot(h) => match h {
                HotspotCommand::Add(v) => Plan::Edit(Edit::Add(v.spec()?)),
                HotspotCommand::Move { id, values } => {
                    Plan::Edit(Edit::Change(*id, values.change()))
                }
                HotspotCommand::Remove { id } => Plan::Edit(Edit::Remove(*id)),
                HotspotCommand::List { json } => Plan::List { json: *json },
                HotspotCommand::Clear => Plan::Edit(Edit::Clear),
            },
            Command::Shot(s) => {
                let mut lib = ShotLibrary::shipped()?;
                if let Some(dir) = &s.shots_dir {
                    lib.add_dir(dir)?;
                }
                match &s.name {
                    Some(name) if !s.list => Plan::Edit(Edit::Shot(lib.get(name)?.clone())),
                    _ => Plan::ShotList(lib),
                }
            }
            Command::Swarm(_) => Plan::Swarm,
            Command::Status(_) => Plan::Status,
            Command::Record(_) => Plan::Record,
            Command::Replay(r) => Plan::Replay(record::read(&r.file)?),
        })
    }
}

/// `replay --out DIR`: the summary, the metrics over time and their plot (the simulator's
/// E_S / E_CVT figure).
fn write_replay(
    dir: &std::path::Path,
    summary: &str,
    series: &record::Series,
    file: &std::path::Path,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    std::fs::write(dir.join("summary.json"), summary).context("writing summary.json")?;
    std::fs::write(dir.join("metrics.csv"), series.csv()).context("writing metrics.csv")?;
    let floor = |v: &[f64]| v.iter().map(|x| x.max(1e-12)).collect::<Vec<_>>();
    let fig = MetricsFigure {
        title: format!("replay of {}", file.display()),
        curves: vec![Curve {
            label: "recorded swarm".into(),
            t: series.t.clone(),
            e_s: floor(&series.e_s),
            e_cvt: floor(&series.e_cvt),
        }],
    };
    let files = cinedome_sim::plot::render(&fig, dir, "metrics")?;
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}

/// How long a command keeps its session open after its work.
const LINGER: Duration = Duration::from_millis(300);

/// Resolves on Ctrl-C or after `duration` seconds.
async fn stop_after(duration: Option<f64>) {
    match duration {
        Some(s) => {
            tokio::select! {
                () = tokio::time::sleep(Duration::from_secs_f64(s)) => {}
                _ = tokio::signal::ctrl_c() => {}
            }
        }
        None => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

async fn run(cli: Cli, plan: Plan) -> Result<()> {
    let keys = Keys::new(&cli.swarm)?;
    if let Plan::ShotList(lib) = &plan {
        for name in lib.names() {
            let shot = lib.get(&name)?;
            println!("{name:<12} {}", shot.description);
        }
        return Ok(());
    }
    if let (Plan::Replay(recs), Command::Replay(r)) = (&plan, &cli.command)
        && !r.publish
    {
        let summary = record::summarize(&keys, &cli.swarm, recs);
        let json = serde_json::to_string_pretty(&summary)?;
        println!("{json}");
        if let Some(dir) = &r.out {
            write_replay(
                dir,
                &json,
                &record::series(&keys, recs, r.dt, DEFAULT_STALE_AFTER)?,
                &r.file,
            )?;
        }
        return Ok(());
    }
    let opts = NetOptions {
        connect: cli.connect.clone(),
        listen: cli.listen.clone(),
        multicast_scouting: cli.scouting,
    };
    let session = net::open(&opts).await?;
    let query_timeout = Duration::from_secs_f64(cli.query_timeout);
    let result = dispatch(&cli, plan, &session, &keys, query_timeout).await;
    // Let the last publications leave before the session closes (a close right after a
    // put can drop it on the way through a hub).
    tokio::time::sleep(LINGER).await;
    if let Err(e) = session.close().await {
        tracing::debug!(error = %e, "closing the session");
    }
    result
}

async fn dispatch(
    cli: &Cli,
    plan: Plan,
    session: &net::Session,
    keys: &Keys,
    query_timeout: Duration,
) -> Result<()> {
    match (plan, &cli.command) {
        (Plan::Serve, _) => {
            eprintln!("holding the state of swarm {} (Ctrl-C to stop)", cli.swarm);
            holder::serve(session, keys, stop_after(None)).await?;
        }
        (Plan::Target(source, opts, duration), _) => {
            let n = match source {
                cli::TargetSource::Trajectory(traj) => {
                    runner::run(session, keys, &traj, &opts, stop_after(duration)).await?
                }
                cli::TargetSource::Relay { connection, origin, sysid } => {
                    relay::run(
                        session,
                        keys,
                        &connection,
                        &origin,
                        sysid,
                        &opts,
                        stop_after(duration),
                    )
                    .await?
                }
            };
            println!("published {n} target messages");
        }
        (Plan::Edit(e), _) => {
            let (state, density, id, held) = edit::run(session, keys, &e, query_timeout).await?;
            if let Some(id) = id {
                println!("added hot spot {id}");
            }
            println!(
                "density version {} published: floor {}, {} hot spot(s){}",
                density.version,
                density.field.floor,
                density.field.hotspots.len(),
                state.scene.shot.as_ref().map(|s| format!(", shot {s}")).unwrap_or_default()
            );
            if !held {
                println!(
                    "warning: no state holder answered; start `cinedome-operator serve` so late joiners get this density"
                );
            }
        }
        (Plan::List { json }, _) => {
            let current = edit::fetch(session, keys, query_timeout).await?;
            let Some(state) = current.scene else {
                bail!(
                    "no scene holder answered on {}/operator/scene (is `cinedome-operator serve` running?)",
                    keys.prefix()
                );
            };
            if json {
                println!("{}", serde_json::to_string_pretty(&state)?);
            } else {
                println!(
                    "scene version {}, floor {}{}",
                    state.scene.version,
                    state.scene.floor,
                    state.scene.shot.as_ref().map(|s| format!(", shot {s}")).unwrap_or_default()
                );
                for h in &state.scene.hotspots {
                    println!(
                        "{:>3} {:?} polar {:.1}° azimuth {:.1}° sigma {} amplitude {} rates {:.2},{:.2} °/s pulse a={} f={}",
                        h.id,
                        h.frame,
                        h.polar.to_degrees(),
                        h.azimuth.to_degrees(),
                        h.sigma,
                        h.amplitude,
                        h.polar_rate.to_degrees(),
                        h.azimuth_rate.to_degrees(),
                        h.a,
                        h.f
                    );
                }
            }
        }
        (Plan::Swarm, Command::Swarm(s)) => {
            let report = command::send(
                session,
                keys,
                s.verb.into(),
                s.id,
                Duration::from_secs_f64(s.timeout),
            )
            .await?;
            for line in report.lines() {
                println!("{line}");
            }
            if !report.all_accepted() {
                bail!(
                    "not every agent accepted {:?} ({} acked, {} missing)",
                    report.command,
                    report.acks.len(),
                    report.missing.len()
                );
            }
        }
        (Plan::Status, Command::Status(s)) => {
            let tracker = Arc::new(Mutex::new(SwarmTracker::default()));
            let tasks = live::watch(session, keys, tracker.clone()).await?;
            tokio::time::sleep(Duration::from_secs_f64(s.wait)).await;
            loop {
                let snap = tracker
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .snapshot(&cli.swarm, net::now(), s.stale_after);
                if s.json {
                    println!("{}", serde_json::to_string(&snap)?);
                } else {
                    if !s.once {
                        print!("\x1b[2J\x1b[H");
                    }
                    print!("{}", render(&snap));
                }
                if s.once {
                    break;
                }
                tokio::select! {
                    () = tokio::time::sleep(Duration::from_secs_f64(s.interval)) => {}
                    _ = tokio::signal::ctrl_c() => break,
                }
            }
            for t in tasks {
                t.abort();
            }
        }
        (Plan::Record, Command::Record(r)) => {
            let n = record::record(session, keys, &r.file, stop_after(r.duration)).await?;
            println!("recorded {n} messages to {}", r.file.display());
        }
        (Plan::Replay(recs), Command::Replay(r)) => {
            let n = record::republish(session, &recs, r.speed).await?;
            println!("published {n} recorded messages");
        }
        _ => bail!("internal: plan and command disagree"),
    }
    Ok(())
}
