//! Command-line overrides of a scenario, single runs and `--compare` runs of several laws
//! on the same scenario (one figure, one table).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::controller::Controller;
use crate::error::SimError;
use crate::law::LawChoice;
use crate::output::{Summary, curve, write_run};
use crate::plot::render;
use crate::plot::timeseries::MetricsFigure;
use crate::runner::{Progress, run};
use crate::scenario::Scenario;

/// Values given on the command line that replace the scenario's.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    pub law: Option<LawChoice>,
    pub seed: Option<u64>,
    /// `single-integrator` or `multicopter`.
    pub dynamics: Option<String>,
    pub duration: Option<f64>,
}

impl Overrides {
    /// The scenario with the overrides applied, validated again.
    pub fn apply(&self, scenario: &Scenario) -> Result<Scenario, SimError> {
        let mut s = scenario.clone();
        if let Some(law) = self.law {
            s.control.law = law;
        }
        if let Some(seed) = self.seed {
            s.swarm.seed = seed;
        }
        if let Some(model) = &self.dynamics {
            s.dynamics = s.dynamics.with_model(model)?;
        }
        if let Some(d) = self.duration {
            s.duration = d;
        }
        s.validate()?;
        Ok(s)
    }
}

/// Builds the controller for a scenario (its law, gains and density).
pub type ControllerFactory<'a> =
    &'a mut dyn FnMut(&Scenario) -> Result<Box<dyn Controller>, SimError>;

/// Run one scenario and write its files into `dir`.
pub fn run_one(
    scenario: &Scenario,
    make: ControllerFactory<'_>,
    dir: &Path,
    progress: Progress<'_>,
) -> Result<(Summary, Vec<PathBuf>), SimError> {
    let mut controller = make(scenario)?;
    let result = run(scenario, controller.as_mut(), progress)?;
    write_run(scenario, &result, dir)
}

/// Every law's summary and the shared figure.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub scenario: String,
    pub runs: Vec<Summary>,
    /// Files written (per-law directories, the shared figure, compare.json, compare.md).
    #[serde(skip)]
    pub files: Vec<PathBuf>,
}

/// Run every law of `laws` on `scenario` (same seed, same gains), each into
/// `dir/<law>/`, then draw all of them on `dir/fig3-compare.{svg,png}` and write
/// `dir/compare.json` and the table `dir/compare.md`.
pub fn compare(
    scenario: &Scenario,
    laws: &[LawChoice],
    make: ControllerFactory<'_>,
    dir: &Path,
    progress: &mut dyn FnMut(&LawChoice, usize, usize),
) -> Result<Comparison, SimError> {
    if laws.is_empty() {
        return Err(SimError::Scenario("the list of laws to compare is empty".into()));
    }
    std::fs::create_dir_all(dir).map_err(|e| SimError::io(dir, e))?;
    let mut runs = Vec::new();
    let mut curves = Vec::new();
    let mut files = Vec::new();
    for law in laws {
        let mut s = scenario.clone();
        s.control.law = *law;
        let mut controller = make(&s)?;
        let result = run(&s, controller.as_mut(), &mut |k, total| progress(law, k, total))?;
        tracing::info!(law = %law, wall_s = result.wall_s, "law finished");
        let (summary, written) =
            write_run(&s, &result, &dir.join(law.to_string().replace(':', "-")))?;
        curves.push(curve(&result));
        runs.push(summary);
        files.extend(written);
    }
    let title =
        format!("{} — N = {}, {}", scenario.name, scenario.swarm.n, scenario.dynamics.name());
    files.extend(render(&MetricsFigure { title, curves }, dir, "fig3-compare")?);
    let comparison = Comparison { scenario: scenario.name.clone(), runs, files };
    let json = dir.join("compare.json");
    std::fs::write(&json, serde_json::to_string_pretty(&comparison)?)
        .map_err(|e| SimError::io(&json, e))?;
    let md = dir.join("compare.md");
    std::fs::write(&md, table(&comparison.runs)).map_err(|e| SimError::io(&md, e))?;
    let mut comparison = comparison;
    comparison.files.extend([json, md]);
    Ok(comparison)
}

/// A Markdown table of summaries: per-UAV means, peaks, separation, speed and timing.
pub fn table(runs: &[Summary]) -> String {
    let mut out = String::from(
        "| law | mean E_S/N [m] | mean E_CVT/N [m] | late E_S/N [m] | late E_CVT/N [m] | \
         peak E_S/N [m] (t) | min sep [m] | max cmd [m/s] | steps/s |\n\
         | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
    );
    for r in runs {
        let _ = writeln!(
            out,
            "| {} | {:.4e} | {:.4e} | {:.4e} | {:.4e} | {:.3e} ({:.2} s) | {:.3} | {:.2} | {:.1} |",
            r.law,
            r.mean_es_per_uav,
            r.mean_ecvt_per_uav,
            r.late_mean_es_per_uav,
            r.late_mean_ecvt_per_uav,
            r.peak_es_per_uav,
            r.peak_es_t,
            r.min_separation,
            r.max_speed_commanded,
            r.steps_per_s
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::tests::SMALL;
    use crate::test_support::{NormalOnly, temp_dir};

    #[test]
    fn overrides_replace_and_revalidate() {
        let s = Scenario::from_toml(SMALL).unwrap();
        let o = Overrides {
            law: Some(LawChoice::TvdD1),
            seed: Some(99),
            dynamics: Some("multicopter".into()),
            duration: Some(0.5),
        };
        let t = o.apply(&s).unwrap();
        assert_eq!(t.control.law, LawChoice::TvdD1);
        assert_eq!(t.swarm.seed, 99);
        assert_eq!(t.dynamics.name(), "multicopter");
        assert_eq!(t.steps(), 10);
        let bad = Overrides { duration: Some(-1.0), ..Default::default() };
        assert!(bad.apply(&s).unwrap_err().to_string().contains("scenario.duration"));
        let bad = Overrides { dynamics: Some("rocket".into()), ..Default::default() };
        assert!(bad.apply(&s).is_err());
    }

    #[test]
    fn compare_writes_one_directory_per_law_and_a_shared_figure() {
        let s = Scenario::from_toml(SMALL).unwrap();
        let dir = temp_dir("compare");
        let laws = [LawChoice::Lloyd, LawChoice::TvdDn { hops: 3 }];
        let mut calls = 0;
        let cmp = compare(
            &s,
            &laws,
            &mut |_s: &Scenario| Ok(Box::new(NormalOnly::new(2.0)) as Box<dyn Controller>),
            &dir,
            &mut |_, _, _| calls += 1,
        )
        .unwrap();
        assert_eq!(calls, 2 * s.steps());
        assert_eq!(cmp.runs.len(), 2);
        assert_eq!(cmp.runs[1].law, "tvd-dn:3");
        assert!(dir.join("lloyd/summary.json").exists());
        assert!(dir.join("tvd-dn-3/fig3-metrics.png").exists());
        assert!(dir.join("fig3-compare.svg").exists() && dir.join("fig3-compare.png").exists());
        let md = std::fs::read_to_string(dir.join("compare.md")).unwrap();
        assert_eq!(md.lines().count(), 2 + 2);
        assert!(md.contains("| lloyd |") && md.contains("| tvd-dn:3 |"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
