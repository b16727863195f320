//! `cinedome-sim cells --input FILE.json`: one evaluation of the coverage math.
//! Schema: `cinedome_coverage::report` and the README.

use std::path::PathBuf;

use anyhow::{Context, Result};
use cinedome_coverage::report::{CellsInput, evaluate_cells};
use clap::Args;

#[derive(Debug, Args)]
pub struct CellsArgs {
    /// Input JSON (dome centre and radius, time, agent positions, density); `-` for stdin.
    #[arg(long, short)]
    input: PathBuf,
    /// Write the report here instead of stdout.
    #[arg(long, short)]
    output: Option<PathBuf>,
}

pub fn run(args: &CellsArgs) -> Result<()> {
    let text = if args.input.as_os_str() == "-" {
        std::io::read_to_string(std::io::stdin()).context("reading stdin")?
    } else {
        std::fs::read_to_string(&args.input)
            .with_context(|| format!("reading {}", args.input.display()))?
    };
    let input: CellsInput = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a valid cells input", args.input.display()))?;
    let report = evaluate_cells(&input).with_context(|| format!("{}", args.input.display()))?;
    let json = serde_json::to_string_pretty(&report)?;
    match &args.output {
        Some(path) => std::fs::write(path, json + "\n")
            .with_context(|| format!("writing {}", path.display()))?,
        None => println!("{json}"),
    }
    Ok(())
}
