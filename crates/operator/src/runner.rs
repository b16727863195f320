//! `cinedome-operator target …`: publish the subject's track at a fixed rate, with its
//! short prediction, and answer queries on the target key with the latest message (an
//! agent that joins between two publications still gets the target at once).

use std::future::Future;
use std::time::Duration;

use cinedome_wire::{Keys, SCHEMA_VERSION, Target, TargetSample, encode};
use zenoh::Session;

use crate::error::{OperatorError, Result};
use crate::holder::reply;
use crate::net;
use crate::parse::check_positive;
use crate::trajectory::Trajectory;

/// Highest publication rate accepted (Hz).
pub const MAX_RATE: f64 = 1000.0;

/// How the track is published.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetOptions {
    /// Publications per second.
    pub rate: f64,
    /// Prediction horizon (s).
    pub horizon: f64,
    /// Prediction step (s).
    pub step: f64,
    /// Dome radius to announce (agents keep their own when `None`).
    pub radius: Option<f64>,
}

impl Default for TargetOptions {
    fn default() -> Self {
        TargetOptions { rate: 10.0, horizon: 2.0, step: 0.2, radius: None }
    }
}

impl TargetOptions {
    /// Check every value; the message names it.
    pub fn validate(&self) -> Result<()> {
        check_positive("rate", self.rate)?;
        if self.rate > MAX_RATE {
            return Err(OperatorError::invalid(
                "rate",
                format!("at most {MAX_RATE} Hz, got {}", self.rate),
            ));
        }
        check_positive("horizon", self.horizon)?;
        check_positive("step", self.step)?;
        if let Some(r) = self.radius {
            check_positive("radius", r)?;
        }
        let n = (self.horizon / self.step).round();
        if !(1.0..=f64::from(cinedome_wire::messages::MAX_PREDICTION as u32)).contains(&n) {
            return Err(OperatorError::invalid(
                "horizon",
                format!(
                    "horizon/step gives {n} prediction samples; need 1..={}",
                    cinedome_wire::messages::MAX_PREDICTION
                ),
            ));
        }
        Ok(())
    }

    fn samples(&self) -> usize {
        (self.horizon / self.step).round().max(1.0) as usize
    }
}

/// The target message `elapsed` seconds into the trajectory, stamped `stamp`
/// (prediction times are shared-clock times after `stamp`).
pub fn target_message(traj: &Trajectory, opts: &TargetOptions, elapsed: f64, stamp: f64) -> Target {
    let now = traj.sample(elapsed);
    let prediction = traj
        .predict(elapsed, opts.step, opts.samples())
        .into_iter()
        .map(|s| TargetSample {
            t: stamp + (s.t - elapsed),
            position: s.position,
            velocity: s.velocity,
        })
        .collect();
    Target {
        schema: SCHEMA_VERSION,
        stamp,
        position: now.position,
        velocity: now.velocity,
        radius: opts.radius,
        prediction,
    }
}

/// Publish the trajectory until `stop` resolves; returns the number of publications.
pub async fn run(
    session: &Session,
    keys: &Keys,
    traj: &Trajectory,
    opts: &TargetOptions,
    stop: impl Future<Output = ()>,
) -> Result<u64> {
    traj.validate()?;
    opts.validate()?;
    let key = keys.target();
    let queryable = session.declare_queryable(&key).await.map_err(OperatorError::zenoh)?;
    let start = net::now();
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / opts.rate));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut latest: Option<Target> = None;
    let mut count = 0u64;
    tokio::pin!(stop);
    loop {
        tokio::select! {
            () = &mut stop => break,
            _ = tick.tick() => {
                let stamp = net::now();
                let msg = target_message(traj, opts, stamp - start, stamp);
                net::put(session, &key, &msg).await?;
                latest = Some(msg);
                count += 1;
            }
            Ok(q) = queryable.recv_async() => {
                reply(&q, &key, latest.as_ref().map(encode)).await;
            }
        }
    }
    tracing::info!(count, "target publishing stopped");
    Ok(count)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cinedome_coverage::geometry::Vec3;
    use cinedome_wire::{WireMessage, decode};

    #[test]
    fn message_is_valid_and_its_prediction_is_timestamped() {
        let traj = Trajectory::Circle {
            center: Vec3::zeros(),
            radius: 5.0,
            period: 30.0,
            clockwise: false,
        };
        let opts = TargetOptions::default();
        let msg = target_message(&traj, &opts, 3.0, 1000.0);
        msg.validate().unwrap();
        assert_eq!(msg.prediction.len(), 10);
        assert!((msg.prediction[0].t - 1000.2).abs() < 1e-9);
        assert!((msg.prediction[9].t - 1002.0).abs() < 1e-9);
        assert!((msg.prediction[9].position - traj.sample(5.0).position).norm() < 1e-12);
        let back: Target = decode(&encode(&msg)).unwrap();
        assert_eq!(back.prediction.len(), msg.prediction.len());
        assert!((back.position - msg.position).norm() < 1e-12);
        assert!((back.prediction[9].position - msg.prediction[9].position).norm() < 1e-12);
    }

    #[test]
    fn bad_options_are_named() {
        for (o, name) in [
            (TargetOptions { rate: 0.0, ..Default::default() }, "rate"),
            (TargetOptions { rate: 1e9, ..Default::default() }, "rate"),
            (TargetOptions { step: f64::NAN, ..Default::default() }, "step"),
            (TargetOptions { horizon: 1000.0, step: 0.1, ..Default::default() }, "horizon"),
            (TargetOptions { radius: Some(-8.0), ..Default::default() }, "radius"),
        ] {
            assert!(o.validate().unwrap_err().to_string().contains(name));
        }
    }
}
