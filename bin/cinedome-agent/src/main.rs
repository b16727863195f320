//! `cinedome-agent`: one agent per drone.
//!
//! ```text
//! cinedome-agent --id 3 [--config configs/agent.toml] [--swarm NAME]
//!                [-l/--listen ENDPOINT]… [-e/--connect ENDPOINT]… [--law LAW]
//!                [--vehicle kinematic] [--start X,Y,Z] [--auto-start]
//!                [--mavlink CONNECTION [--vehicle-config FILE] [--offset X,Y,Z]
//!                 [--takeoff-altitude M]]
//! ```

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use cinedome_agent::config::AgentConfig;
use cinedome_agent::vehicle_mav::MavlinkVehicle;
use cinedome_agent::{AgentLaw, KinematicVehicle, Vehicle, driver};
use cinedome_coverage::geometry::Vec3;
use cinedome_mav::{VehicleConfig, WorldConfig};
use clap::{Parser, ValueEnum};
use tokio_util::sync::CancellationToken;

#[derive(Debug, Clone, Copy, ValueEnum)]
enum VehicleKind {
    /// An in-process single integrator (no autopilot needed).
    Kinematic,
    /// A PX4 or ArduPilot autopilot over MAVLink (`--mavlink`).
    Mavlink,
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
    /// Start coverage without waiting for the operator's `swarm start` (SITL, demos:
    /// with a MAVLink vehicle this arms and takes off by itself).
    #[arg(long)]
    auto_start: bool,
    /// Fly a MAVLink autopilot (implies `--vehicle mavlink`): `udpin:0.0.0.0:14540` (PX4
    /// SITL instance 0), `udpin:127.0.0.1:P` (`cinedome-sim vehicles`), `tcpout:HOST:5760`
    /// (ArduPilot SITL), `serial:/dev/ttyACM0:921600`.
    #[arg(long, value_name = "CONNECTION")]
    mavlink: Option<String>,
    /// Vehicle link settings: a TOML like configs/vehicle.toml (limits, watchdog, world
    /// frame); `--mavlink` replaces its connection.
    #[arg(long, value_name = "FILE")]
    vehicle_config: Option<PathBuf>,
    /// This vehicle's local origin in the shared world frame, ENU metres (SITL fleets:
    /// its spawn point); replaces the vehicle config's world frame.
    #[arg(long, value_parser = parse_vec3)]
    offset: Option<Vec3>,
    /// Take-off altitude above home for `swarm start`, metres.
    #[arg(long, default_value_t = 3.0)]
    takeoff_altitude: f64,
}

/// The MAVLink link settings from the command line, validated before anything connects.
fn vehicle_config(cli: &Cli) -> Result<VehicleConfig> {
    let mut cfg = match &cli.vehicle_config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            VehicleConfig::from_toml(&text).with_context(|| format!("{}", path.display()))?
        }
        None => VehicleConfig::default(),
    };
    if let Some(c) = &cli.mavlink {
        cfg.connection.clone_from(c);
    }
    if let Some(o) = cli.offset {
        cfg.world = WorldConfig::OffsetEnu([o.x, o.y, o.z]);
    }
    cfg.validate().context("--mavlink / --vehicle-config")?;
    if !(cli.takeoff_altitude.is_finite() && cli.takeoff_altitude > 0.0) {
        bail!(
            "--takeoff-altitude must be a positive number of metres, got {}",
            cli.takeoff_altitude
        );
    }
    Ok(cfg)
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
    let kind = if cli.mavlink.is_some() { VehicleKind::Mavlink } else { cli.vehicle };
    let link = match kind {
        VehicleKind::Mavlink => Some(vehicle_config(&cli)?),
        VehicleKind::Kinematic => None,
    };
    let start = cli.start.unwrap_or_else(|| {
        // Spread default start points a little so that agents never coincide.
        let a = f64::from(cli.id) * 2.399;
        Vec3::new(2.0 * a.cos(), 2.0 * a.sin(), cfg.dome.radius * 0.8)
    });
    let stop = CancellationToken::new();
    let vehicle: Box<dyn Vehicle> = match link {
        Some(link) => {
            tracing::info!(connection = %link.connection, "connecting to the autopilot");
            Box::new(MavlinkVehicle::connect(link, cli.takeoff_altitude, stop.child_token()).await?)
        }
        None => {
            let mut v = KinematicVehicle::new(start);
            v.max_speed = cfg.limits.max_speed;
            Box::new(v)
        }
    };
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
