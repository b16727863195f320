//! `cinedome-sim`: the swarm simulator, simulated vehicles and the one-machine demo.
//!
//! Thin clap front end: every subcommand's work lives in a library crate.

#![allow(clippy::print_stdout)] // a CLI prints its results

use anyhow::Result;
use clap::{Parser, Subcommand};

mod cells;
mod demo;
mod run;
mod vehicles;

#[derive(Debug, Parser)]
#[command(
    name = "cinedome-sim",
    version,
    about = "cinedome swarm simulator, simulated vehicles and demo"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// One evaluation of the coverage math: cells, masses, centroids, dc/dt, cost (JSON out).
    Cells(cells::CellsArgs),
    /// Simulated PX4-like multicopters on UDP loopback (vehicle i sends to 127.0.0.1:BASE+i).
    Vehicles(vehicles::VehiclesArgs),
    /// Simulate a scenario (configs/scenarios/*.toml): metrics.csv, summary.json, figures.
    Run(run::RunArgs),
    /// The whole system on one machine: simulated vehicles, agents, a scripted operator.
    Demo(demo::DemoArgs),
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Cells(args) => cells::run(&args),
        Command::Vehicles(args) => vehicles::run(args),
        Command::Run(args) => run::run(args),
        Command::Demo(args) => demo::run(args),
    }
}
