//! What the demo leaves in its directory: `summary.json` (the simulator's key names where
//! they mean the same), `metrics.csv`, and the simulator's figures (`fig3-metrics`,
//! `fig4-trajectories`, `fig4-snapshot`, and `fig4-snapshot-spread` before the hot spots;
//! SVG + PNG each), plus the summary as a text table.

use std::fmt::Write as _;
use std::path::PathBuf;

use cinedome_coverage::density::DensityField;
use cinedome_sim::controller::Snapshot;
use cinedome_sim::plot::projection::Orthographic;
use cinedome_sim::plot::render;
use cinedome_sim::plot::snapshot::SnapshotFigure;
use cinedome_sim::plot::timeseries::{Curve, MetricsFigure};
use cinedome_sim::plot::trajectories::TrajectoryFigure;
use cinedome_wire::Mode;
use serde::Serialize;

use crate::config::DemoConfig;
use crate::recorder::{AIRBORNE, DemoSample, Recorder};
use crate::{DemoError, Result};

/// An agent within this distance (m) of the dome counts as on it.
pub const ON_DOME: f64 = 1.5;
/// A returned agent counts as back in the swarm only above this height (m): on its pad
/// it is near the dome's rim but not flying.
pub const REJOIN_ALTITUDE: f64 = 1.0;

/// Counts kept by the operator's script.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Tally {
    pub commands_sent: u64,
    pub commands_refused: u64,
    pub acks_missing: u64,
    pub density_updates: u64,
    pub target_messages: u64,
    pub garbage_published: u64,
}

/// Faults the system met and handled.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Faults {
    /// The dropped agent vanished from every neighbour list.
    pub dropouts_detected: u64,
    /// The returned agent was back on the dome and listed by a neighbour.
    pub rejoins_absorbed: u64,
    /// Payloads the agents refused (Σ of their `health.rejected` at the end).
    pub payloads_rejected: u64,
    /// Agent states the recorder could not decode.
    pub states_undecodable: u64,
    /// `swarm` commands refused (e.g. start before the first position), then retried.
    pub commands_refused: u64,
    pub acks_missing: u64,
    /// Link watchdog actions (the dropped agent's vehicle landed by its link).
    pub link_watchdog_actions: u64,
    pub link_losses: u64,
    /// Non-finite setpoints stopped in the links.
    pub setpoints_non_finite: u64,
    /// Setpoints the simulated vehicles refused (must stay 0).
    pub vehicle_rejected_setpoints: u64,
}

/// The agent that dropped out, and when (s after start, or after the event).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct DropoutReport {
    pub agent: u32,
    pub left_at_s: Option<f64>,
    pub detected_after_s: Option<f64>,
    pub returned_at_s: Option<f64>,
    pub absorbed_after_s: Option<f64>,
}

/// One agent at the end of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AgentFinal {
    pub id: u32,
    /// None: no fresh state.
    pub mode: Option<Mode>,
    pub airborne: bool,
    /// |‖x − o‖ − r| (m).
    pub off_surface_m: Option<f64>,
    pub neighbours: Vec<u32>,
}

/// A dome snapshot and the density it was taken under.
#[derive(Debug, Clone)]
pub struct SnapshotAt {
    pub snapshot: Snapshot,
    pub density: DensityField,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemoSummary {
    pub law: String,
    pub n: usize,
    /// Scripted time after `swarm start` (s).
    pub duration_s: f64,
    /// Wall time of the whole demo, set-up and files included (s).
    pub wall_s: f64,
    pub samples: usize,
    /// Time means of E_S/N and E_CVT/N (N = active agents of each sample), m.
    pub mean_es_per_uav: f64,
    pub mean_ecvt_per_uav: f64,
    /// The same over the second half of the run.
    pub late_mean_es_per_uav: f64,
    pub late_mean_ecvt_per_uav: f64,
    pub final_es_per_uav: f64,
    pub final_ecvt_per_uav: f64,
    /// E_CVT/N as the agents reported it from their own cells, second half.
    pub late_mean_ecvt_reported_per_uav: f64,
    /// Smallest distance between two airborne vehicles over the run (m).
    pub min_separation_m: f64,
    pub max_speed_commanded: f64,
    pub commands_sent: u64,
    pub density_updates: u64,
    pub target_messages: u64,
    pub faults_handled: Faults,
    pub dropout: DropoutReport,
    pub agents: Vec<AgentFinal>,
    pub files: Vec<String>,
}

fn mean<'a>(xs: impl Iterator<Item = &'a DemoSample>, pick: fn(&DemoSample) -> f64) -> f64 {
    let (s, k) = xs
        .filter(|x| x.n_active > 0)
        .fold((0.0, 0usize), |(s, k), x| (s + pick(x) / x.n_active as f64, k + 1));
    if k == 0 { 0.0 } else { s / k as f64 }
}

/// Every agent's final view from the recorder.
pub fn final_agents(recorder: &Recorder, n: usize) -> Vec<AgentFinal> {
    (0..n as u32)
        .map(|id| match recorder.fresh_state(id) {
            Some(s) => AgentFinal {
                id,
                mode: Some(s.mode),
                airborne: s.position.z > AIRBORNE,
                off_surface_m: recorder.off_surface(&s.position),
                neighbours: s.neighbours,
            },
            None => AgentFinal {
                id,
                mode: None,
                airborne: false,
                off_surface_m: None,
                neighbours: Vec::new(),
            },
        })
        .collect()
}

impl DemoSummary {
    /// Summarize a finished run.
    pub fn build(
        cfg: &DemoConfig,
        recorder: &Recorder,
        tally: &Tally,
        faults: Faults,
        dropout: DropoutReport,
        agents: Vec<AgentFinal>,
        wall_s: f64,
    ) -> DemoSummary {
        let s = &recorder.samples;
        let late = || s.iter().filter(|x| x.t >= cfg.duration / 2.0);
        let last = s.iter().rev().find(|x| x.n_active > 0);
        let per = |v: f64, x: &DemoSample| v / x.n_active.max(1) as f64;
        DemoSummary {
            law: cfg.law.to_string(),
            n: cfg.n,
            duration_s: cfg.duration,
            wall_s,
            samples: s.len(),
            mean_es_per_uav: mean(s.iter(), |x| x.e_s),
            mean_ecvt_per_uav: mean(s.iter(), |x| x.e_cvt),
            late_mean_es_per_uav: mean(late(), |x| x.e_s),
            late_mean_ecvt_per_uav: mean(late(), |x| x.e_cvt),
            final_es_per_uav: last.map_or(0.0, |x| per(x.e_s, x)),
            final_ecvt_per_uav: last.map_or(0.0, |x| per(x.e_cvt, x)),
            late_mean_ecvt_reported_per_uav: mean(late(), |x| x.e_cvt_reported),
            min_separation_m: s.iter().map(|x| x.min_separation).fold(f64::INFINITY, f64::min),
            max_speed_commanded: s.iter().map(|x| x.max_speed_commanded).fold(0.0, f64::max),
            commands_sent: tally.commands_sent,
            density_updates: tally.density_updates,
            target_messages: tally.target_messages,
            faults_handled: faults,
            dropout,
            agents,
            files: Vec::new(),
        }
    }

    /// The same summary with the files it was written to.
    pub fn with_files(mut self, files: Vec<PathBuf>) -> Self {
        self.files = files.iter().map(|p| p.display().to_string()).collect();
        self
    }

    /// A plain-text table for the terminal.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let opt = |v: Option<f64>| v.map_or_else(|| "never".to_owned(), |x| format!("{x:.1} s"));
        let f = &self.faults_handled;
        let rows: Vec<(&str, String)> = vec![
            ("law", self.law.clone()),
            ("agents (N)", self.n.to_string()),
            ("scripted duration", format!("{:.1} s", self.duration_s)),
            ("wall time", format!("{:.1} s", self.wall_s)),
            ("mean E_S per UAV", format!("{:.3} m", self.mean_es_per_uav)),
            ("mean E_CVT per UAV", format!("{:.3} m", self.mean_ecvt_per_uav)),
            ("late mean E_S per UAV", format!("{:.3} m", self.late_mean_es_per_uav)),
            ("late mean E_CVT per UAV", format!("{:.3} m", self.late_mean_ecvt_per_uav)),
            (
                "final E_S / E_CVT per UAV",
                format!("{:.3} / {:.3} m", self.final_es_per_uav, self.final_ecvt_per_uav),
            ),
            ("min separation", format!("{:.2} m", self.min_separation_m)),
            ("commands sent", self.commands_sent.to_string()),
            ("density updates", self.density_updates.to_string()),
            ("target messages", self.target_messages.to_string()),
            ("dropout agent", self.dropout.agent.to_string()),
            ("  detected after", opt(self.dropout.detected_after_s)),
            ("  re-absorbed after", opt(self.dropout.absorbed_after_s)),
            ("payloads rejected", f.payloads_rejected.to_string()),
            (
                "commands refused / acks missing",
                format!("{} / {}", f.commands_refused, f.acks_missing),
            ),
            ("link watchdog actions", f.link_watchdog_actions.to_string()),
            ("vehicle-rejected setpoints", f.vehicle_rejected_setpoints.to_string()),
        ];
        let width = rows.iter().map(|(k, _)| k.chars().count()).max().unwrap_or(0);
        for (k, v) in rows {
            let _ = writeln!(out, "{k:<width$}  {v}");
        }
        for a in &self.agents {
            let _ = writeln!(
                out,
                "agent {:>2}: mode {:<10} airborne {:<5} off-dome {:>6} neighbours {:?}",
                a.id,
                a.mode.map_or_else(|| "-".to_owned(), |m| format!("{m:?}")),
                a.airborne,
                a.off_surface_m.map_or_else(|| "-".to_owned(), |e| format!("{e:.2} m")),
                a.neighbours
            );
        }
        out
    }
}

/// The CSV of the samples: the simulator's columns plus `n_active` and the agents' own E_CVT.
pub fn metrics_csv(samples: &[DemoSample]) -> String {
    let mut out = String::from(
        "t,n_active,e_s,e_cvt,e_cvt_reported,h,min_separation,max_speed_commanded,e_s_per_uav,e_cvt_per_uav,clamped\n",
    );
    for s in samples {
        let n = s.n_active.max(1) as f64;
        let _ = writeln!(
            out,
            "{:.3},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.4},{:.4},{:.6e},{:.6e},{}",
            s.t,
            s.n_active,
            s.e_s,
            s.e_cvt,
            s.e_cvt_reported,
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

fn write(path: PathBuf, text: &str) -> Result<PathBuf> {
    std::fs::write(&path, text)
        .map_err(|source| DemoError::Io { path: path.display().to_string(), source })?;
    Ok(path)
}

/// Write `summary.json` (with the file list), `metrics.csv`, `summary.txt` and the figures.
pub fn write_all(
    cfg: &DemoConfig,
    summary: &DemoSummary,
    recorder: &Recorder,
    spread: Option<SnapshotAt>,
) -> Result<Vec<PathBuf>> {
    let dir = &cfg.out;
    let mut files = vec![write(dir.join("metrics.csv"), &metrics_csv(&recorder.samples))?];
    if cfg.plots && !recorder.samples.is_empty() {
        let title = format!("cinedome demo — {} (N = {})", summary.law, summary.n);
        let s = &recorder.samples;
        let curve = Curve {
            label: summary.law.clone(),
            t: s.iter().map(|x| x.t).collect(),
            e_s: s.iter().map(|x| x.e_s).collect(),
            e_cvt: s.iter().map(|x| x.e_cvt).collect(),
        };
        files.extend(render(
            &MetricsFigure { title: title.clone(), curves: vec![curve] },
            dir,
            "fig3-metrics",
        )?);
        files.extend(render(
            &TrajectoryFigure {
                title: title.clone(),
                radius: cfg.radius,
                trajectories: recorder.trajectories.clone(),
                view: Orthographic::isometric(),
            },
            dir,
            "fig4-trajectories",
        )?);
        let last = recorder.snapshot();
        for (stem, snap) in [("fig4-snapshot-spread", spread), ("fig4-snapshot", last)] {
            if let Some(SnapshotAt { snapshot, density }) = snap {
                let fig = SnapshotFigure { title: title.clone(), density, panels: vec![snapshot] };
                files.extend(render(&fig, dir, stem)?);
            }
        }
    }
    let summary_path = dir.join("summary.json");
    files.push(summary_path.clone());
    files.push(dir.join("summary.txt"));
    let listed = summary.clone().with_files(files.clone());
    let json = serde_json::to_string_pretty(&listed)
        .map_err(|e| DemoError::Setup(format!("summary does not serialize: {e}")))?;
    write(summary_path, &json)?;
    write(dir.join("summary.txt"), &listed.table())?;
    Ok(files)
}
