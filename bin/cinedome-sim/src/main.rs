//! `cinedome-sim`: the swarm simulator, simulated vehicles and the one-machine demo.
//!
//! Thin clap front end: every subcommand's work lives in a library crate.

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "cinedome-sim", version, about = "cinedome swarm simulator, simulated vehicles and demo")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// One evaluation of the coverage math: cells, masses, centroids, dc/dt, cost (JSON out).
    Cells(cells::CellsArgs),
}

mod cells;

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Cells(args) => cells::run(&args),
    }
}
