//! `record FILE`: everything on the swarm's keys (and liveliness changes) into an MCAP
//! file; `replay FILE`: read it back, summarize it with the same tracker as `status`,
//! or publish it again with its original timing.
//!
//! File layout: one MCAP channel per Zenoh key (topic = key expression, message encoding
//! `json`, no schema), log time = reception time (UNIX ns), publish time = the same.
//! Liveliness changes are stored on the token's key (`…/alive/<id>`, channel metadata
//! `kind = liveliness`) as `{"alive":true|false}`. Foxglove opens the file as is.

use std::collections::{BTreeMap, HashMap};
use std::future::Future;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use cinedome_wire::{AgentState, Keys, decode};
use serde::Serialize;
use zenoh::Session;
use zenoh::sample::SampleKind;

use crate::error::{OperatorError, Result};
use crate::live::{feed, liveliness_payload};
use crate::net;
use crate::status::{DEFAULT_STALE_AFTER, StatusSnapshot, SwarmTracker};

/// One recorded sample.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recorded {
    pub key: String,
    /// Reception time, UNIX nanoseconds.
    pub log_time: u64,
    pub payload: Vec<u8>,
}

/// Writes samples into an MCAP file.
pub struct Recorder<W: Write + Seek> {
    path: PathBuf,
    writer: mcap::Writer<W>,
    channels: HashMap<String, u16>,
    sequence: u32,
}

impl<W: Write + Seek> std::fmt::Debug for Recorder<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("messages", &self.sequence)
            .finish()
    }
}

impl Recorder<BufWriter<std::fs::File>> {
    /// Create (or truncate) `path`.
    pub fn create(path: &Path) -> Result<Self> {
        let file = std::fs::File::create(path)
            .map_err(|source| OperatorError::Io { path: path.to_path_buf(), source })?;
        Recorder::new(path, BufWriter::new(file))
    }
}

impl<W: Write + Seek> Recorder<W> {
    fn err(path: &Path, e: impl std::fmt::Display) -> OperatorError {
        OperatorError::Recording { path: path.to_path_buf(), reason: e.to_string() }
    }

    /// Record into `writer` (`path` names it in errors).
    pub fn new(path: &Path, writer: W) -> Result<Self> {
        let opts = mcap::WriteOptions::new().profile("cinedome").library("cinedome-operator");
        let writer = opts.create(writer).map_err(|e| Self::err(path, e))?;
        Ok(Recorder { path: path.to_path_buf(), writer, channels: HashMap::new(), sequence: 0 })
    }

    /// Append one sample.
    pub fn write(
        &mut self,
        key: &str,
        log_time: u64,
        payload: &[u8],
        liveliness: bool,
    ) -> Result<()> {
        let channel = match self.channels.get(key) {
            Some(c) => *c,
            None => {
                let mut meta = BTreeMap::new();
                meta.insert(
                    "kind".to_string(),
                    if liveliness { "liveliness" } else { "sample" }.to_string(),
                );
                let c = self
                    .writer
                    .add_channel(0, key, "json", &meta)
                    .map_err(|e| Self::err(&self.path, e))?;
                self.channels.insert(key.to_string(), c);
                c
            }
        };
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.writer.write_to_known_channel(&header, payload).map_err(|e| Self::err(&self.path, e))
    }

    /// Write the summary and footer; returns the number of messages.
    pub fn finish(mut self) -> Result<u64> {
        self.writer.finish().map_err(|e| Self::err(&self.path, e))?;
        Ok(u64::from(self.sequence))
    }
}

/// Read every message of a recording, in file order.
pub fn read(path: &Path) -> Result<Vec<Recorded>> {
    let bytes = std::fs::read(path)
        .map_err(|source| OperatorError::Io { path: path.to_path_buf(), source })?;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| OperatorError::Recording {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let mut out = Vec::new();
    for m in stream {
        let m = m.map_err(|e| OperatorError::Recording {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        out.push(Recorded {
            key: m.channel.topic.clone(),
            log_time: m.log_time,
            payload: m.data.into_owned(),
        });
    }
    Ok(out)
}

fn unix_ns() -> u64 {
    (net::now() * 1e9) as u64
}

/// Record everything under `cinedome/<swarm>/` until `stop`; returns the message count.
pub async fn record(
    session: &Session,
    keys: &Keys,
    path: &Path,
    stop: impl Future<Output = ()>,
) -> Result<u64> {
    let mut rec = Recorder::create(path)?;
    let (sub, live) = crate::net::subscribe_swarm(session, keys).await?;
    tracing::info!(path = %path.display(), prefix = keys.prefix(), "recording");
    tokio::pin!(stop);
    loop {
        tokio::select! {
            () = &mut stop => break,
            Ok(s) = sub.recv_async() => {
                rec.write(s.key_expr().as_str(), unix_ns(), &s.payload().to_bytes(), false)?;
            }
            Ok(s) = live.recv_async() => {
                let payload = liveliness_payload(s.kind() == SampleKind::Put);
                rec.write(s.key_expr().as_str(), unix_ns(), &payload, true)?;
            }
        }
    }
    rec.finish()
}

/// Publish a recording again, keeping its timing scaled by 1/`speed` (liveliness
/// records are skipped: tokens belong to live agents). Returns the count published.
pub async fn republish(session: &Session, recs: &[Recorded], speed: f64) -> Result<u64> {
    let speed = crate::parse::check_positive("speed", speed)?;
    if !(1e-3..=1e3).contains(&speed) {
        return Err(OperatorError::invalid(
            "speed",
            format!("must be within [0.001, 1000], got {speed}"),
        ));
    }
    let Some(first) = recs.first().map(|r| r.log_time) else {
        return Ok(0);
    };
    let start = tokio::time::Instant::now();
    let mut n = 0;
    for r in recs {
        if r.key.contains("/alive/") {
            continue;
        }
        let offset = r.log_time.saturating_sub(first) as f64 / 1e9 / speed;
        tokio::time::sleep_until(start + Duration::from_secs_f64(offset)).await;
        net::put_bytes(session, &r.key, r.payload.clone()).await?;
        n += 1;
    }
    Ok(n)
}

/// Per-agent figures of a recording.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct AgentSummary {
    pub states: u64,
    /// Mean of ‖p_i − c_i‖ over the agent's states.
    pub mean_ecvt: f64,
    /// Mean of |‖x_i − o‖ − r_i| over the states received after a target.
    pub mean_es: Option<f64>,
}

/// What a recording contains (`replay` prints it as JSON).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplaySummary {
    pub messages: u64,
    /// Seconds from the first to the last message.
    pub duration: f64,
    /// Messages by key kind (`state`, `target`, `density`, `cmd`, `ack`, `scene`, `alive`, `other`).
    pub by_kind: BTreeMap<String, u64>,
    pub agents: BTreeMap<u32, AgentSummary>,
    pub density_versions: Vec<u64>,
    /// The status view at the end of the recording.
    pub last: StatusSnapshot,
}

fn kind_of(keys: &Keys, key: &str) -> &'static str {
    let rest = key.strip_prefix(keys.prefix()).and_then(|r| r.strip_prefix('/')).unwrap_or("");
    match rest.split('/').next().unwrap_or("") {
        "bin" => "state",
        "target" => "target",
        "density" => "density",
        "cmd" => "cmd",
        "ack" => "ack",
        "operator" => "scene",
        "alive" => "alive",
        _ => "other",
    }
}

/// Summarize a recording of swarm `swarm` with the status tracker.
pub fn summarize(keys: &Keys, swarm: &str, recs: &[Recorded]) -> ReplaySummary {
    let mut tracker = SwarmTracker::default();
    let mut by_kind = BTreeMap::new();
    let mut sums: BTreeMap<u32, (u64, f64, u64, f64)> = BTreeMap::new();
    let mut density_versions = Vec::new();
    let mut target_pos: Option<cinedome_coverage::geometry::Vec3> = None;
    for r in recs {
        let t = r.log_time as f64 / 1e9;
        let kind = kind_of(keys, &r.key);
        *by_kind.entry(kind.to_string()).or_insert(0) += 1;
        feed(&mut tracker, keys, &r.key, &r.payload, t);
        match kind {
            "state" => {
                if let Ok(s) = decode::<AgentState>(&r.payload) {
                    let e = sums.entry(s.id).or_default();
                    e.0 += 1;
                    e.1 += (s.projection - s.centroid).norm();
                    if let Some(o) = target_pos {
                        e.2 += 1;
                        e.3 += ((s.position - o).norm() - s.radius).abs();
                    }
                }
            }
            "target" => {
                if let Ok(tg) = decode::<cinedome_wire::Target>(&r.payload) {
                    target_pos = Some(tg.position);
                }
            }
            "density" => {
                if let Ok(d) = decode::<cinedome_wire::DensityUpdate>(&r.payload)
                    && density_versions.last() != Some(&d.version)
                {
                    density_versions.push(d.version);
                }
            }
            _ => {}
        }
    }
    let (first, last) =
        (recs.first().map_or(0, |r| r.log_time), recs.last().map_or(0, |r| r.log_time));
    let end = last as f64 / 1e9;
    let agents = sums
        .into_iter()
        .map(|(id, (n, ecvt, ns, es))| {
            let s = AgentSummary {
                states: n,
                mean_ecvt: if n > 0 { ecvt / n as f64 } else { 0.0 },
                mean_es: (ns > 0).then(|| es / ns as f64),
            };
            (id, s)
        })
        .collect();
    ReplaySummary {
        messages: recs.len() as u64,
        duration: last.saturating_sub(first) as f64 / 1e9,
        by_kind,
        agents,
        density_versions,
        last: tracker.snapshot(swarm, end, DEFAULT_STALE_AFTER),
    }
}

/// The swarm's aggregate metrics over time, from a recording: at every `dt`, over the
/// agents heard from in the last `stale_after` seconds, E_S = Σ|‖x_i − o‖ − r_i| (agents
/// after the first target) and E_CVT = Σ‖p_i − c_i‖ (section IV of the paper).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Series {
    /// Seconds since the first message.
    pub t: Vec<f64>,
    pub e_s: Vec<f64>,
    pub e_cvt: Vec<f64>,
    /// Agents counted at each sample.
    pub agents: Vec<usize>,
}

impl Series {
    /// `t,e_s,e_cvt,agents` lines with a header.
    pub fn csv(&self) -> String {
        let mut out = String::from("t,e_s,e_cvt,agents\n");
        for k in 0..self.t.len() {
            out.push_str(&format!(
                "{:.3},{:.9},{:.9},{}\n",
                self.t[k], self.e_s[k], self.e_cvt[k], self.agents[k]
            ));
        }
        out
    }
}

/// Finest sampling period of [`series`] (s).
pub const MIN_DT: f64 = 1e-3;

/// Sample the aggregate metrics of a recording every `dt` seconds.
pub fn series(keys: &Keys, recs: &[Recorded], dt: f64, stale_after: f64) -> Result<Series> {
    let dt = crate::parse::check_positive("dt", dt)?;
    if dt < MIN_DT {
        return Err(OperatorError::invalid("dt", format!("at least {MIN_DT} s, got {dt}")));
    }
    let mut out = Series::default();
    let Some(first) = recs.first().map(|r| r.log_time) else {
        return Ok(out);
    };
    let mut latest: BTreeMap<u32, (AgentState, f64)> = BTreeMap::new();
    let mut target: Option<cinedome_coverage::geometry::Vec3> = None;
    let mut next = 0.0;
    let sample = |now: f64,
                  latest: &BTreeMap<u32, (AgentState, f64)>,
                  target: Option<cinedome_coverage::geometry::Vec3>,
                  out: &mut Series| {
        let live: Vec<&AgentState> =
            latest.values().filter(|(_, at)| now - at <= stale_after).map(|(s, _)| s).collect();
        out.t.push(now);
        out.e_cvt.push(live.iter().map(|s| (s.projection - s.centroid).norm()).sum());
        out.e_s.push(target.map_or(0.0, |o| {
            live.iter().map(|s| ((s.position - o).norm() - s.radius).abs()).sum()
        }));
        out.agents.push(live.len());
    };
    for r in recs {
        let now = r.log_time.saturating_sub(first) as f64 / 1e9;
        while now >= next + dt {
            next += dt;
            sample(next, &latest, target, &mut out);
        }
        match kind_of(keys, &r.key) {
            "state" => {
                if let Ok(s) = decode::<AgentState>(&r.payload) {
                    latest.insert(s.id, (s, now));
                }
            }
            "target" => {
                if let Ok(t) = decode::<cinedome_wire::Target>(&r.payload) {
                    target = Some(t.position);
                }
            }
            _ => {}
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status::tests::state;
    use cinedome_coverage::geometry::Vec3;
    use cinedome_wire::encode;

    #[test]
    fn recording_round_trips_and_summarizes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let keys = Keys::new("t").unwrap();
        let s1 = state(1, Vec3::new(0.0, 8.0, 0.0), Vec3::new(0.0, 7.0, 0.0));
        let key1 = keys.agent_state(cinedome_wire::Bin { ring: 0, sector: 0 }, 1);
        let input = vec![
            Recorded {
                key: keys.alive(1),
                log_time: 1_000_000_000,
                payload: liveliness_payload(true),
            },
            Recorded { key: key1.clone(), log_time: 1_100_000_000, payload: encode(&s1) },
            Recorded { key: key1, log_time: 1_600_000_000, payload: encode(&s1) },
            Recorded { key: keys.command(), log_time: 2_000_000_000, payload: b"{}".to_vec() },
        ];
        let mut rec = Recorder::create(&path).unwrap();
        for r in &input {
            rec.write(&r.key, r.log_time, &r.payload, r.key.contains("/alive/")).unwrap();
        }
        assert_eq!(rec.finish().unwrap(), 4);
        let back = read(&path).unwrap();
        assert_eq!(back, input);
        let sum = summarize(&keys, "t", &back);
        assert_eq!(sum.messages, 4);
        assert!((sum.duration - 1.0).abs() < 1e-9);
        assert_eq!(sum.by_kind["state"], 2);
        assert_eq!(sum.by_kind["cmd"], 1);
        assert_eq!(sum.agents[&1].states, 2);
        assert!((sum.agents[&1].mean_ecvt - 1.0).abs() < 1e-12);
        assert_eq!(sum.last.agents.len(), 1);
        assert_eq!(sum.last.agents[0].alive, Some(true));
    }

    #[test]
    fn series_samples_the_aggregate_metrics() {
        let keys = Keys::new("t").unwrap();
        let key = |id| keys.agent_state(cinedome_wire::Bin { ring: 0, sector: 0 }, id);
        let target = cinedome_wire::Target {
            schema: cinedome_wire::SCHEMA_VERSION,
            stamp: 0.0,
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
            radius: None,
            prediction: vec![],
        };
        let a = state(1, Vec3::new(0.0, 9.0, 0.0), Vec3::new(0.0, 8.0, 0.0)); // E_S 1, E_CVT 1
        let b = state(2, Vec3::new(8.0, 0.0, 0.0), Vec3::new(8.0, 0.5, 0.0)); // E_S 0, E_CVT 0.5
        let recs = vec![
            Recorded { key: keys.target(), log_time: 0, payload: encode(&target) },
            Recorded { key: key(1), log_time: 100_000_000, payload: encode(&a) },
            Recorded { key: key(2), log_time: 1_100_000_000, payload: encode(&b) },
            Recorded { key: key(2), log_time: 5_000_000_000, payload: encode(&b) },
        ];
        let s = series(&keys, &recs, 1.0, 2.0).unwrap();
        assert_eq!(s.t.len(), 5);
        assert_eq!(s.agents[..], [1, 2, 1, 0, 0]);
        assert!((s.e_cvt[1] - 1.5).abs() < 1e-12 && (s.e_s[1] - 1.0).abs() < 1e-12);
        assert!((s.e_cvt[2] - 0.5).abs() < 1e-12, "agent 1 is stale by t = 3");
        assert!(s.csv().starts_with("t,e_s,e_cvt,agents\n1.000,"));
        assert!(series(&keys, &recs, 0.0, 2.0).is_err());
        assert!(series(&keys, &recs, 1e-9, 2.0).unwrap_err().to_string().contains("dt"));
    }

    #[test]
    fn a_truncated_or_missing_file_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.mcap");
        std::fs::write(&path, b"\x89MCAP0\r\nnot really").unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("bad.mcap"), "{e}");
        assert!(read(&dir.path().join("none.mcap")).unwrap_err().to_string().contains("none.mcap"));
    }
}
