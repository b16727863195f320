//! `cinedome-sim run SCENARIO.toml [--law LAW] [--hops N] [--seed S] [--compare LAWS]
//! [--dynamics MODEL] [--duration S] --out DIR`: simulate a scenario and write
//! metrics.csv, summary.json and the figures (see `cinedome_sim::output`).

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, Result};
use cinedome_sim::compare::{Overrides, compare, run_one, table};
use cinedome_sim::coverage_law::CoverageController;
use cinedome_sim::law::{LawChoice, parse_list};
use cinedome_sim::scenario::Scenario;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Arguments of `cinedome-sim run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML), e.g. configs/scenarios/paper-30-circle.toml.
    pub scenario: PathBuf,
    /// Control law: lloyd, tvd-d0, tvd-d1, tvd-dn (see --hops), tvd-c, tvd-d1-tangent.
    #[arg(long)]
    pub law: Option<String>,
    /// Hops of tvd-dn (Neumann series terms, eq 20).
    #[arg(long)]
    pub hops: Option<u32>,
    /// Seed of the initial positions and of the vehicle noise.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run several laws on the same scenario, e.g. lloyd,tvd-d0,tvd-d1.
    #[arg(long, conflicts_with = "law")]
    pub compare: Option<String>,
    /// Vehicle model.
    #[arg(long, value_parser = ["single-integrator", "multicopter"])]
    pub dynamics: Option<String>,
    /// Simulated time in seconds (replaces the scenario's).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Show a progress bar even when stderr is not a terminal.
    #[arg(long)]
    pub progress: bool,
}

fn progress_bar(show: bool, total: usize, label: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::stderr());
    if !show {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    let style = ProgressStyle::with_template(
        "{prefix:>16} [{bar:40}] {pos}/{len} steps {per_sec} eta {eta}",
    )
    .map(|s| s.progress_chars("=> "))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_prefix(label.to_owned());
    bar
}

/// Run the subcommand.
pub fn run(args: RunArgs) -> Result<()> {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .try_init();
    let base = Scenario::load(&args.scenario)?;
    let law = match (&args.law, args.hops) {
        (Some(name), hops) => Some(LawChoice::parse_with_hops(name, hops)?),
        // with --compare, --hops goes to the compared tvd-dn
        (None, Some(_)) if args.compare.is_some() => None,
        (None, Some(hops)) => match base.control.law {
            LawChoice::TvdDn { .. } => Some(LawChoice::TvdDn { hops }),
            other => anyhow::bail!("--hops applies to tvd-dn, but the law is {other}"),
        },
        (None, None) => None,
    };
    let overrides = Overrides {
        law,
        seed: args.seed,
        dynamics: args.dynamics.clone(),
        duration: args.duration,
    };
    let scenario = overrides.apply(&base)?;
    let show = args.progress || std::io::stderr().is_terminal();
    let steps = scenario.steps() as u64;

    if let Some(list) = &args.compare {
        let laws = parse_list(list, args.hops)?;
        let bar = progress_bar(show, scenario.steps(), "");
        let mut current = String::new();
        let cmp = compare(
            &scenario,
            &laws,
            &mut CoverageController::boxed,
            &args.out,
            &mut |law, k, _| {
                let name = law.to_string();
                if name != current {
                    bar.reset();
                    bar.set_length(steps);
                    bar.set_prefix(name.clone());
                    current = name;
                }
                bar.set_position(k as u64);
            },
        )
        .with_context(|| format!("comparing laws on {}", args.scenario.display()))?;
        bar.finish_and_clear();
        println!(
            "{} — N = {}, {} steps of {} s\n",
            scenario.name, scenario.swarm.n, steps, scenario.dt
        );
        print!("{}", table(&cmp.runs));
        println!("\nwrote {} files under {}", cmp.files.len(), args.out.display());
    } else {
        let bar = progress_bar(show, scenario.steps(), &scenario.control.law.to_string());
        let (summary, files) =
            run_one(&scenario, &mut CoverageController::boxed, &args.out, &mut |k, _| {
                bar.set_position(k as u64)
            })
            .with_context(|| format!("running {}", args.scenario.display()))?;
        bar.finish_and_clear();
        println!(
            "{} — N = {}, {} steps of {} s\n",
            scenario.name, summary.n, summary.steps, summary.dt
        );
        print!("{}", table(std::slice::from_ref(&summary)));
        println!("\nwrote {} files under {}", files.len(), args.out.display());
    }
    Ok(())
}
