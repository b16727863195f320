//! The subject's track as last received: where the dome centre is now, and how fast it moves.

use cinedome_coverage::geometry::Vec3;
use cinedome_wire::{InputHealth, Target};

/// Longest extrapolation beyond the last known point (s): a stale track stops moving.
pub const MAX_EXTRAPOLATION: f64 = 1.0;

/// The latest target message and when it arrived.
#[derive(Debug, Clone, Default)]
pub struct TargetTrack {
    last: Option<(Target, f64)>,
}

/// The subject at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectNow {
    pub position: Vec3,
    pub velocity: Vec3,
    pub radius: Option<f64>,
}

impl TargetTrack {
    /// Keep `msg` if it is newer than the current one; returns whether it was kept.
    pub fn update(&mut self, msg: Target, now: f64) -> bool {
        if let Some((old, _)) = &self.last
            && msg.stamp < old.stamp
        {
            return false;
        }
        self.last = Some((msg, now));
        true
    }

    /// Local time the last target arrived.
    pub fn received_at(&self) -> Option<f64> {
        self.last.as_ref().map(|(_, at)| *at)
    }

    /// Freshness given the timeout.
    pub fn health(&self, now: f64, timeout: f64) -> InputHealth {
        match self.received_at() {
            None => InputHealth::None,
            Some(at) if now - at <= timeout => InputHealth::Fresh,
            Some(_) => InputHealth::Stale,
        }
    }

    /// The subject at shared-clock time `now`: the latest known point of the track
    /// (message or prediction) at or before `now`, extrapolated with its velocity for at
    /// most [`MAX_EXTRAPOLATION`] seconds.
    pub fn at(&self, now: f64) -> Option<SubjectNow> {
        let (msg, _) = self.last.as_ref()?;
        let mut best = (msg.stamp, msg.position, msg.velocity);
        for s in &msg.prediction {
            if s.t <= now && s.t > best.0 {
                best = (s.t, s.position, s.velocity);
            }
        }
        let dt = (now - best.0).clamp(-MAX_EXTRAPOLATION, MAX_EXTRAPOLATION);
        let position = best.1 + best.2 * dt;
        // A track extrapolated to its limit no longer moves the dome.
        let velocity =
            if (now - best.0).abs() > MAX_EXTRAPOLATION { Vec3::zeros() } else { best.2 };
        Some(SubjectNow { position, velocity, radius: msg.radius })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cinedome_wire::{SCHEMA_VERSION, TargetSample};

    fn target(stamp: f64) -> Target {
        Target {
            schema: SCHEMA_VERSION,
            stamp,
            position: Vec3::new(0.0, 0.0, 1.0),
            velocity: Vec3::new(1.0, 0.0, 0.0),
            radius: None,
            prediction: vec![TargetSample {
                t: stamp + 0.5,
                position: Vec3::new(0.5, 1.0, 1.0),
                velocity: Vec3::new(0.0, 2.0, 0.0),
            }],
        }
    }

    #[test]
    fn follows_the_prediction_and_stops_extrapolating() {
        let mut track = TargetTrack::default();
        assert!(track.at(0.0).is_none());
        assert!(track.update(target(10.0), 10.01));
        let s = track.at(10.2).unwrap();
        assert!((s.position - Vec3::new(0.2, 0.0, 1.0)).norm() < 1e-12);
        let s = track.at(10.75).unwrap();
        assert!((s.position - Vec3::new(0.5, 1.5, 1.0)).norm() < 1e-12, "{s:?}");
        let s = track.at(100.0).unwrap();
        assert!((s.position - Vec3::new(0.5, 3.0, 1.0)).norm() < 1e-12);
        assert_eq!(s.velocity, Vec3::zeros());
        assert!(!track.update(target(9.0), 11.0), "older stamp refused");
        assert_eq!(track.health(11.0, 2.0), InputHealth::Fresh);
        assert_eq!(track.health(12.5, 2.0), InputHealth::Stale);
    }
}
