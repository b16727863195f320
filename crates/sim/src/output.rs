//! What a run leaves in its output directory: `metrics.csv`, `summary.json`, and the
//! figures (`fig3-metrics`, `fig4-trajectories`, `fig4-snapshot`, each `.svg` + `.png`).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::SimError;
use crate::plot::projection::Orthographic;
use crate::plot::render;
use crate::plot::snapshot::SnapshotFigure;
use crate::plot::timeseries::{Curve, MetricsFigure};
use crate::plot::trajectories::TrajectoryFigure;
use crate::runner::{RunResult, Sample};
use crate::scenario::Scenario;

/// The numbers of one run (`summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub law: String,
    pub dynamics: String,
    pub n: usize,
    pub steps: usize,
    pub dt: f64,
    pub duration: f64,
    pub seed: u64,
    pub kappa: f64,
    pub kappa_n: f64,
    pub max_speed: f64,
    /// Wall time of the stepping (s) and the resulting rate.
    pub wall_s: f64,
    pub steps_per_s: f64,
    /// Where the wall time went (s), see [`RunResult::phases`].
    pub phases_s: BTreeMap<String, f64>,
    /// Time means of E_S/N and E_CVT/N over every evaluation, as in the paper's Table I (m).
    pub mean_es_per_uav: f64,
    pub mean_ecvt_per_uav: f64,
    /// The same means over the second half of the run (after the start-up transient).
    pub late_mean_es_per_uav: f64,
    pub late_mean_ecvt_per_uav: f64,
    /// Largest E_S/N and its time.
    pub peak_es_per_uav: f64,
    pub peak_es_t: f64,
    pub final_es_per_uav: f64,
    pub final_ecvt_per_uav: f64,
    pub mean_h: f64,
    pub final_h: f64,
    /// Smallest distance between two drones over the run (m).
    pub min_separation: f64,
    /// Fastest command over the run (m/s).
    pub max_speed_commanded: f64,
    /// Evaluations where some agent was below the equator (and evaluated on it).
    pub clamped_evaluations: usize,
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, k) = xs.fold((0.0, 0usize), |(s, k), x| (s + x, k + 1));
    if k == 0 { 0.0 } else { s / k as f64 }
}

impl Summary {
    /// Summarize a run of `scenario` (with the overrides already applied).
    pub fn of(scenario: &Scenario, run: &RunResult) -> Self {
        let n = run.n as f64;
        let s = &run.samples;
        let half = s.len() / 2;
        let (peak_es, peak_t) =
            s.iter().fold((0.0f64, 0.0), |acc, x| if x.e_s > acc.0 { (x.e_s, x.t) } else { acc });
        let last = s.last().copied().unwrap_or(Sample {
            t: 0.0,
            e_s: 0.0,
            e_cvt: 0.0,
            h: 0.0,
            min_separation: f64::INFINITY,
            max_speed_commanded: 0.0,
            clamped: 0,
        });
        Summary {
            scenario: scenario.name.clone(),
            law: run.law.clone(),
            dynamics: scenario.dynamics.name().to_owned(),
            n: run.n,
            steps: run.steps,
            dt: run.dt,
            duration: run.steps as f64 * run.dt,
            seed: scenario.swarm.seed,
            kappa: scenario.control.kappa,
            kappa_n: scenario.control.kappa_n,
            max_speed: scenario.control.max_speed,
            wall_s: run.wall_s,
            phases_s: run.phases.iter().cloned().collect(),
            steps_per_s: if run.wall_s > 0.0 { run.steps as f64 / run.wall_s } else { 0.0 },
            mean_es_per_uav: mean(s.iter().map(|x| x.e_s)) / n,
            mean_ecvt_per_uav: mean(s.iter().map(|x| x.e_cvt)) / n,
            late_mean_es_per_uav: mean(s[half..].iter().map(|x| x.e_s)) / n,
            late_mean_ecvt_per_uav: mean(s[half..].iter().map(|x| x.e_cvt)) / n,
            peak_es_per_uav: peak_es / n,
            peak_es_t: peak_t,
            final_es_per_uav: last.e_s / n,
            final_ecvt_per_uav: last.e_cvt / n,
            mean_h: mean(s.iter().map(|x| x.h)),
            final_h: last.h,
            min_separation: s.iter().map(|x| x.min_separation).fold(f64::INFINITY, f64::min),
            max_speed_commanded: s.iter().map(|x| x.max_speed_commanded).fold(0.0, f64::max),
            clamped_evaluations: s.iter().filter(|x| x.clamped > 0).count(),
        }
    }
}

/// The CSV text of the metrics, one row every `every` samples (and always the last).
pub fn metrics_csv(samples: &[Sample], n: usize, every: usize) -> String {
    let mut out = String::from(
        "t,e_s,e_cvt,h,min_separation,max_speed_commanded,e_s_per_uav,e_cvt_per_uav,clamped\n",
    );
    let every = every.max(1);
    let n = n.max(1) as f64;
    for (k, s) in samples.iter().enumerate() {
        if k % every != 0 && k + 1 != samples.len() {
            continue;
        }
        let _ = writeln!(
            out,
            "{:.6},{:.9e},{:.9e},{:.9e},{:.9e},{:.6},{:.9e},{:.9e},{}",
            s.t,
            s.e_s,
            s.e_cvt,
            s.h,
            s.min_separation,
            s.max_speed_commanded,
            s.e_s / n,
            s.e_cvt / n,
            s.clamped
        );
    }
    out
}

fn write(path: PathBuf, text: &str) -> Result<PathBuf, SimError> {
    std::fs::write(&path, text).map_err(|e| SimError::io(&path, e))?;
    Ok(path)
}

/// The curve of one run for Fig. 3.
pub fn curve(run: &RunResult) -> Curve {
    Curve {
        label: run.law.clone(),
        t: run.samples.iter().map(|s| s.t).collect(),
        e_s: run.samples.iter().map(|s| s.e_s).collect(),
        e_cvt: run.samples.iter().map(|s| s.e_cvt).collect(),
    }
}

/// Write everything of one run into `dir` (created if missing); returns the files.
pub fn write_run(
    scenario: &Scenario,
    run: &RunResult,
    dir: &Path,
) -> Result<(Summary, Vec<PathBuf>), SimError> {
    std::fs::create_dir_all(dir).map_err(|e| SimError::io(dir, e))?;
    let summary = Summary::of(scenario, run);
    let mut files = vec![
        write(dir.join("metrics.csv"), &metrics_csv(&run.samples, run.n, scenario.record_every))?,
        write(dir.join("summary.json"), &serde_json::to_string_pretty(&summary)?)?,
    ];
    let title = format!("{} — {} (N = {})", scenario.name, run.law, run.n);
    files.extend(render(
        &MetricsFigure { title: title.clone(), curves: vec![curve(run)] },
        dir,
        "fig3-metrics",
    )?);
    files.extend(render(
        &TrajectoryFigure {
            title: title.clone(),
            radius: scenario.dome.radius,
            trajectories: run.trajectories.clone(),
            view: Orthographic::isometric(),
        },
        dir,
        "fig4-trajectories",
    )?);
    let panels: Vec<_> = run.first.iter().chain(run.last.iter()).cloned().collect();
    if !panels.is_empty() {
        files.extend(render(
            &SnapshotFigure { title, density: scenario.density.to_field(), panels },
            dir,
            "fig4-snapshot",
        )?);
    }
    Ok((summary, files))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, e_s: f64) -> Sample {
        Sample {
            t,
            e_s,
            e_cvt: 2.0 * e_s,
            h: 1.0,
            min_separation: 3.0 - t,
            max_speed_commanded: t,
            clamped: 0,
        }
    }

    #[test]
    fn csv_has_a_header_and_every_kth_row_plus_the_last() {
        let s: Vec<Sample> = (0..10).map(|k| sample(k as f64 * 0.1, k as f64)).collect();
        let csv = metrics_csv(&s, 2, 4);
        let rows: Vec<&str> = csv.lines().collect();
        assert!(rows[0].starts_with("t,e_s,e_cvt,h,min_separation"));
        assert_eq!(rows.len(), 1 + 3 + 1, "rows 0, 4, 8 and the last");
        let last: Vec<f64> = rows[4].split(',').map(|x| x.parse().unwrap()).collect();
        assert!((last[0] - 0.9).abs() < 1e-9 && (last[6] - 4.5).abs() < 1e-9);
    }
}

#[cfg(test)]
mod files_tests {
    use super::*;
    use crate::runner::run;
    use crate::scenario::tests::SMALL;
    use crate::test_support::{NormalOnly, temp_dir};

    #[test]
    fn a_run_writes_csv_summary_and_both_formats_of_every_figure() {
        let s = Scenario::from_toml(SMALL).unwrap();
        let res = run(&s, &mut NormalOnly::new(3.0), &mut |_, _| {}).unwrap();
        let dir = temp_dir("write-run");
        let (summary, files) = write_run(&s, &res, &dir).unwrap();
        assert_eq!(files.len(), 2 + 3 * 2);
        for f in &files {
            let len = std::fs::metadata(f).unwrap().len();
            assert!(len > 500, "{} is {len} bytes", f.display());
        }
        let png = std::fs::read(dir.join("fig3-metrics.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg = std::fs::read_to_string(dir.join("fig4-snapshot.svg")).unwrap();
        assert!(svg.contains("<svg") && svg.contains("t = 1.00 s"), "snapshot at the end");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        for key in [
            "law",
            "n",
            "steps",
            "wall_s",
            "mean_es_per_uav",
            "mean_ecvt_per_uav",
            "min_separation",
            "max_speed_commanded",
        ] {
            assert!(json.get(key).is_some(), "summary.json lacks {key}");
        }
        assert_eq!(json["n"], 4);
        assert_eq!(json["steps"], 20);
        assert_eq!(summary.law, "tvd-d0");
        assert!(summary.min_separation > 0.0 && summary.min_separation.is_finite());
        let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 21);
        if std::env::var_os("CINEDOME_KEEP_TEST_OUTPUT").is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
}
