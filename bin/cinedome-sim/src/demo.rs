//! `cinedome-sim demo`: the whole system on one machine (see crates/demo).

use std::path::PathBuf;

use anyhow::{Context, Result};
use cinedome_agent::AgentLaw;
use cinedome_demo::DemoConfig;
use clap::Args;

/// Arguments of `cinedome-sim demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Number of simulated vehicles and agents.
    #[arg(long, default_value_t = 6)]
    pub n: usize,
    /// Scripted time after `swarm start`, seconds (≥ 15).
    #[arg(long, default_value_t = 75.0)]
    pub duration: f64,
    /// Output directory: summary.json, summary.txt, metrics.csv, figures.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Control law of the agents: lloyd, tvd-d0, tvd-d1, tvd-d1-tangent.
    #[arg(long, default_value = "tvd-d1-tangent")]
    pub law: String,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
}

/// Run the demo, print the summary table.
pub fn run(args: DemoArgs) -> Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(
            |_| tracing_subscriber::EnvFilter::new("info,zenoh=warn,cinedome_agent=warn"),
        ))
        .init();
    let law: AgentLaw = args.law.parse().map_err(|e: String| anyhow::anyhow!("--law: {e}"))?;
    let config = DemoConfig {
        n: args.n,
        duration: args.duration,
        out: args.out,
        law,
        plots: !args.no_plots,
        ..DemoConfig::default()
    };
    config.validate().context("invalid demo settings")?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    let summary = runtime.block_on(cinedome_demo::run(config)).context("demo failed")?;
    print!("{}", summary.table());
    println!("written: {}", summary.files.join(", "));
    Ok(())
}
