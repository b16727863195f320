//! `cinedome-agent`: one agent per drone.
//!
//! ```text
//! cinedome-agent --id 3 [--config configs/agent.toml] [--swarm NAME]
//!                [-l/--listen ENDPOINT]… [-e/--connect ENDPOINT]… [--law LAW]
//!                [--vehicle kinematic] [--start X,Y,Z] [--auto-start]
//! ```

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use cinedome_agent::config::AgentConfig;
use cinedome_agent::{AgentLaw, KinematicVehicle, Vehicle, driver};
use cinedome_coverage::geometry::Vec3;
use clap::{Parser, ValueEnum};
use tokio_util::sync::CancellationToken;

#[derive(Debug, Clone, Copy, ValueEnum)]
enum VehicleKind {
    /// An in-process single integrator (no autopilot needed).
    Kinematic,
}

/// One cinedome agent: covers its geodesic Voronoi cell of the dome around the subject.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// This agent's id, unique in the swarm.
    #[arg(long)]
    id: u32,
    /// Agent configuration (TOML).
    #[arg(long, default_value = "configs/agent.toml")]
    config: PathBuf,
    /// Swarm name (overrides the config).
    #[arg(long)]
    swarm: Option<String>,
    /// Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (replaces the config's list).
    #[arg(short = 'l', long = "listen")]
    listen: Vec<String>,
    /// Zenoh endpoint to connect to (replaces the config's list).
    #[arg(short = 'e', long = "connect")]
    connect: Vec<String>,
    /// Zenoh mode: peer, client or router (overrides the config).
    #[arg(long)]
    mode: Option<String>,
    /// Control law: lloyd, tvd-d0, tvd-d1, tvd-d1-tangent (overrides the config).
    #[arg(long)]
    law: Option<AgentLaw>,
    /// Vehicle to fly.
    #[arg(long, value_enum, default_value = "kinematic")]
    vehicle: VehicleKind,
    /// Start position of the kinematic vehicle, world ENU metres: X,Y,Z.
    #[arg(long, value_parser = parse_vec3)]
    start: Option<Vec3>,
    /// Start coverage without waiting for the operator's `swarm start`.
    #[arg(long)]
    auto_start: bool,
}

fn parse_vec3(s: &str) -> Result<Vec3, String> {
    let parts: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match parts.as_slice() {
        [x, y, z] if parts.iter().all(|c| c.is_finite()) => Ok(Vec3::new(*x, *y, *z)),
        _ => Err(format!("expected three finite numbers X,Y,Z, got {s:?}")),
    }
}

fn load(cli: &Cli) -> Result<AgentConfig> {
    let mut cfg = AgentConfig::load(&cli.config)?;
    if let Some(s) = &cli.swarm {
        cfg.swarm.clone_from(s);
    }
    if !cli.listen.is_empty() {
        cfg.zenoh.listen.clone_from(&cli.listen);
    }
    if !cli.connect.is_empty() {
        cfg.zenoh.connect.clone_from(&cli.connect);
    }
    if let Some(m) = &cli.mode {
        cfg.zenoh.mode.clone_from(m);
    }
    if let Some(l) = cli.law {
        cfg.law = l;
    }
    cfg.auto_start |= cli.auto_start;
    cfg.validate().context("after applying the command-line options")?;
    Ok(cfg)
}

#[tokio::main]
async fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        )
        .init();
    let cli = Cli::parse();
    let cfg = load(&cli)?;
    let start = cli.start.unwrap_or_else(|| {
        // Spread default start points a little so that agents never coincide.
        let a = f64::from(cli.id) * 2.399;
        Vec3::new(2.0 * a.cos(), 2.0 * a.sin(), cfg.dome.radius * 0.8)
    });
    let vehicle: Box<dyn Vehicle> = match cli.vehicle {
        VehicleKind::Kinematic => {
            let mut v = KinematicVehicle::new(start);
            v.max_speed = cfg.limits.max_speed;
            Box::new(v)
        }
    };
    let stop = CancellationToken::new();
    let on_signal = stop.clone();
    tokio::spawn(async move {
        match tokio::signal::ctrl_c().await {
            Ok(()) => {
                tracing::info!("Ctrl-C: stopping");
                on_signal.cancel();
            }
            Err(e) => tracing::warn!(error = %e, "cannot listen for Ctrl-C; stop with SIGTERM"),
        }
    });
    let report = driver::run(cli.id, cfg, vehicle, stop).await?;
    if report.counters.rejected_total() > 0 {
        tracing::warn!(
            rejected = report.counters.rejected_total(),
            "payloads were refused during the run"
        );
    }
    if report.ticks == 0 {
        bail!("the agent never ticked");
    }
    Ok(())
}
