//! `cinedome-sim vehicles`: N simulated PX4-like multicopters on UDP loopback.
//!
//! Vehicle i (0-based) has system id i+1, spawns `spacing` metres east of vehicle i−1,
//! and sends to 127.0.0.1:(base-port + i), like PX4 SITL instance i sends to 14540+i.
//! Fly it with `cinedome-agent --mavlink udpin:127.0.0.1:<base-port + i>` (world offset
//! `[i · spacing, 0, 0]`, or the geodetic origin `--home`).

use anyhow::{Context, Result, bail};
use cinedome_mav::frames::Geodetic;
use cinedome_sitl::{FleetConfig, SimConfig, spawn_fleet};
use clap::Args;
use tokio_util::sync::CancellationToken;

/// Arguments of `cinedome-sim vehicles`.
#[derive(Debug, Args)]
pub struct VehiclesArgs {
    /// Number of vehicles (system ids 1..=N).
    #[arg(long, default_value_t = 1)]
    pub n: u8,
    /// Vehicle i sends to 127.0.0.1:(base-port + i).
    #[arg(long, default_value_t = 14540)]
    pub base_port: u16,
    /// Home of vehicle 0 as LAT,LON,ALT (degrees, degrees, metres AMSL).
    #[arg(long, default_value = "47.397742,8.545594,488.0")]
    pub home: String,
    /// Distance between neighbouring vehicles along east, metres.
    #[arg(long, default_value_t = 3.0)]
    pub spacing: f64,
    /// Offboard-loss action: hold, land or return.
    #[arg(long, default_value = "hold")]
    pub offboard_loss: String,
}

fn parse_home(s: &str) -> Result<Geodetic> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [lat, lon, alt] = parts.as_slice() else {
        bail!("--home {s:?}: expected LAT,LON,ALT");
    };
    let f = |v: &str, what: &str| {
        v.parse::<f64>().with_context(|| format!("--home: {what} {v:?} is not a number"))
    };
    Ok(Geodetic {
        lat_deg: f(lat, "latitude")?,
        lon_deg: f(lon, "longitude")?,
        alt_m: f(alt, "altitude")?,
    })
}

/// Run the fleet until Ctrl-C.
pub fn run(args: VehiclesArgs) -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    if args.n == 0 {
        bail!("--n must be at least 1");
    }
    let action = match args.offboard_loss.as_str() {
        "hold" => cinedome_sitl::OffboardLossAction::Hold,
        "land" => cinedome_sitl::OffboardLossAction::Land,
        "return" => cinedome_sitl::OffboardLossAction::Return,
        other => bail!("--offboard-loss {other:?}: expected hold, land or return"),
    };
    let fleet = FleetConfig {
        n: args.n,
        base_port: args.base_port,
        home: parse_home(&args.home)?,
        spacing: args.spacing,
        template: SimConfig { offboard_loss_action: action, ..SimConfig::default() },
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    runtime.block_on(async {
        let shutdown = CancellationToken::new();
        let vehicles = spawn_fleet(&fleet, &shutdown).await?;
        for v in &vehicles {
            println!(
                "vehicle system-id {} on {} -> {} (fly with udpin:{})",
                v.system_id, v.local_addr, v.target, v.target
            );
        }
        tokio::signal::ctrl_c().await.context("waiting for Ctrl-C")?;
        shutdown.cancel();
        for v in &vehicles {
            v.kill().await;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn home_parses_and_rejects() {
        let h = parse_home("47.1, 8.5,400").expect("valid home");
        assert_eq!((h.lat_deg, h.lon_deg, h.alt_m), (47.1, 8.5, 400.0));
        assert!(parse_home("47.1,8.5").is_err());
        assert!(parse_home("a,b,c").is_err());
    }
}
