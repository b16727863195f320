//! The state that outlives one-shot commands, and the rules for keeping the latest.
//!
//! Three values make up the operator's state: the subject's [`Target`], the world
//! [`DensityUpdate`] the agents use, and the editable [`SceneState`] (hot spots as typed,
//! some relative to the subject's heading) on the operator's own key
//! `cinedome/<swarm>/operator/scene`. Holders (`cinedome-operator serve`, and the running
//! `target` command for the target) answer queries on these keys with the latest value.

use cinedome_wire::{DensityUpdate, Keys, SCHEMA_VERSION, Target};
use serde::{Deserialize, Serialize};

use crate::error::{OperatorError, Result};
use crate::scene::Scene;
use crate::trajectory::{heading_of, wrap_pi};

/// Schema version of [`SceneState`] (follows the wire's).
pub const SCENE_SCHEMA: u32 = SCHEMA_VERSION;

/// The operator's key for the editable scene.
pub fn scene_key(keys: &Keys) -> String {
    format!("{}/operator/scene", keys.prefix())
}

/// The editable scene and how it was last resolved into the world density.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneState {
    pub schema: u32,
    /// Shared-clock time of this state.
    pub stamp: f64,
    /// t₀ of the density resolved from it.
    pub epoch: f64,
    /// Subject heading (radians) and its rate (rad/s) used to resolve, at `stamp`.
    pub heading: f64,
    pub heading_rate: f64,
    pub scene: Scene,
}

impl SceneState {
    /// The world density of this scene, as published at `stamp`.
    pub fn density(&self) -> DensityUpdate {
        DensityUpdate {
            schema: SCHEMA_VERSION,
            version: self.scene.version,
            epoch: self.epoch,
            field: self.scene.resolve(self.heading, self.heading_rate, self.stamp - self.epoch),
        }
    }

    /// JSON.
    pub fn encode(&self) -> Vec<u8> {
        serde_json::to_vec(self).unwrap_or_default()
    }

    /// Strict decoding: schema, fields, then the scene's validation.
    pub fn decode(bytes: &[u8]) -> Result<Self> {
        let s: SceneState = serde_json::from_slice(bytes)
            .map_err(|e| OperatorError::Encoding(format!("scene: {e}")))?;
        if s.schema != SCENE_SCHEMA {
            return Err(OperatorError::Encoding(format!(
                "scene: schema {} (this build reads {SCENE_SCHEMA})",
                s.schema
            )));
        }
        for (name, v) in [
            ("stamp", s.stamp),
            ("epoch", s.epoch),
            ("heading", s.heading),
            ("heading_rate", s.heading_rate),
        ] {
            if !v.is_finite() {
                return Err(OperatorError::Encoding(format!("scene: {name} is not finite")));
            }
        }
        s.scene.validate()?;
        Ok(s)
    }
}

/// The subject's heading (radians) and heading rate (rad/s) from a target message:
/// the heading of its velocity, the rate from its prediction's first and last samples.
/// `None` when the subject stands still.
pub fn target_heading(t: &Target) -> Option<(f64, f64)> {
    let h = heading_of(&t.velocity)?;
    let rate = match (t.prediction.first(), t.prediction.last()) {
        (Some(a), Some(b)) if b.t > a.t => match (heading_of(&a.velocity), heading_of(&b.velocity))
        {
            (Some(ha), Some(hb)) => wrap_pi(hb - ha) / (b.t - a.t),
            _ => 0.0,
        },
        _ => 0.0,
    };
    Some((h, rate))
}

/// Version for the next edit: one more than any version seen (scene or density); with
/// nothing seen, the clock in milliseconds (so that agents that kept an older density
/// from an earlier session still switch).
pub fn next_version(scene: Option<&SceneState>, density: Option<&DensityUpdate>, now: f64) -> u64 {
    let seen = scene.map(|s| s.scene.version).into_iter().chain(density.map(|d| d.version)).max();
    match seen {
        Some(v) => v + 1,
        None => (now * 1000.0).max(1.0) as u64,
    }
}

/// The latest values, as a holder keeps them.
#[derive(Debug, Clone, Default)]
pub struct Latest {
    pub target: Option<Target>,
    pub density: Option<DensityUpdate>,
    pub scene: Option<SceneState>,
}

impl Latest {
    /// Keep the target with the latest stamp.
    pub fn on_target(&mut self, t: Target) -> bool {
        if self.target.as_ref().is_none_or(|o| t.stamp >= o.stamp) {
            self.target = Some(t);
            true
        } else {
            false
        }
    }

    /// Keep the density with the highest version.
    pub fn on_density(&mut self, d: DensityUpdate) -> bool {
        if self.density.as_ref().is_none_or(|o| d.version >= o.version) {
            self.density = Some(d);
            true
        } else {
            false
        }
    }

    /// Keep the scene with the highest version.
    pub fn on_scene(&mut self, s: SceneState) -> bool {
        if self.scene.as_ref().is_none_or(|o| s.scene.version >= o.scene.version) {
            self.scene = Some(s);
            true
        } else {
            false
        }
    }

    /// When the scene follows the subject's heading and the heading has drifted from
    /// the one predicted at the last resolution, the re-resolved scene (next version,
    /// same epoch) and its density.
    pub fn refresh(&self, now: f64) -> Option<SceneState> {
        let scene = self.scene.as_ref()?;
        let (heading, rate) = target_heading(self.target.as_ref()?)?;
        let elapsed = now - scene.stamp;
        if !scene.scene.needs_refresh(scene.heading, scene.heading_rate, elapsed, heading) {
            return None;
        }
        let mut next = scene.clone();
        next.scene.version = next_version(Some(scene), self.density.as_ref(), now);
        next.stamp = now;
        next.heading = heading;
        next.heading_rate = rate;
        Some(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Frame, HotspotSpec};
    use cinedome_coverage::geometry::Vec3;
    use cinedome_wire::TargetSample;

    fn scene_state(frame: Frame) -> SceneState {
        let mut scene = Scene::default();
        scene
            .add(HotspotSpec {
                id: 0,
                frame,
                polar: 1.0,
                azimuth: 0.0,
                polar_rate: 0.0,
                azimuth_rate: 0.0,
                sigma: 2.0,
                amplitude: 10.0,
                a: 0.0,
                f: 0.0,
            })
            .unwrap();
        SceneState {
            schema: SCENE_SCHEMA,
            stamp: 100.0,
            epoch: 100.0,
            heading: 0.0,
            heading_rate: 0.0,
            scene,
        }
    }

    fn target(stamp: f64, velocity: Vec3) -> Target {
        Target {
            schema: SCHEMA_VERSION,
            stamp,
            position: Vec3::zeros(),
            velocity,
            radius: None,
            prediction: vec![
                TargetSample { t: stamp + 0.5, position: Vec3::zeros(), velocity },
                TargetSample { t: stamp + 1.0, position: Vec3::zeros(), velocity },
            ],
        }
    }

    #[test]
    fn scene_state_round_trips_and_is_validated() {
        let s = scene_state(Frame::Heading);
        assert_eq!(SceneState::decode(&s.encode()).unwrap(), s);
        let mut bad = s.clone();
        bad.scene.hotspots[0].sigma = -1.0;
        assert!(SceneState::decode(&bad.encode()).unwrap_err().to_string().contains("sigma"));
        let text = String::from_utf8(s.encode()).unwrap().replace("\"schema\":1", "\"schema\":9");
        assert!(SceneState::decode(text.as_bytes()).is_err());
        assert!(SceneState::decode(b"{").is_err());
    }

    #[test]
    fn density_carries_the_scene_version_and_epoch() {
        let s = scene_state(Frame::Heading);
        let d = s.density();
        assert_eq!(d.version, s.scene.version);
        assert!((d.epoch - 100.0).abs() < 1e-12);
        assert_eq!(d.field.hotspots.len(), 1);
    }

    #[test]
    fn versions_increase() {
        let s = scene_state(Frame::World);
        assert_eq!(next_version(Some(&s), None, 5.0), s.scene.version + 1);
        let mut d = s.density();
        d.version = 40;
        assert_eq!(next_version(Some(&s), Some(&d), 5.0), 41);
        assert_eq!(next_version(None, None, 1234.5678), 1_234_567);
    }

    #[test]
    fn latest_keeps_the_newest() {
        let mut l = Latest::default();
        assert!(l.on_target(target(10.0, Vec3::x())));
        assert!(!l.on_target(target(9.0, Vec3::x())));
        let mut d = scene_state(Frame::World).density();
        d.version = 3;
        assert!(l.on_density(d.clone()));
        d.version = 2;
        assert!(!l.on_density(d));
        assert_eq!(l.density.as_ref().map(|d| d.version), Some(3));
    }

    #[test]
    fn heading_drift_triggers_a_refresh_only_for_heading_scenes() {
        let mut l = Latest::default();
        l.on_scene(scene_state(Frame::Heading));
        l.on_target(target(101.0, Vec3::new(0.0, 1.0, 0.0))); // now heading north
        let next = l.refresh(101.0).unwrap();
        assert!((next.heading - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(next.scene.version > l.scene.as_ref().unwrap().scene.version);
        assert!((next.epoch - 100.0).abs() < 1e-12, "the epoch is kept");
        l.on_scene(next);
        assert!(l.refresh(101.5).is_none(), "no drift since");
        let mut w = Latest::default();
        w.on_scene(scene_state(Frame::World));
        w.on_target(target(101.0, Vec3::new(0.0, 1.0, 0.0)));
        assert!(w.refresh(101.0).is_none());
    }

    #[test]
    fn heading_from_target() {
        assert!(target_heading(&target(0.0, Vec3::zeros())).is_none());
        let (h, r) = target_heading(&target(0.0, Vec3::new(-1.0, 0.0, 0.0))).unwrap();
        assert!((h.abs() - std::f64::consts::PI).abs() < 1e-12);
        assert!(r.abs() < 1e-12);
    }
}
