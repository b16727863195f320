//! The operator's editable scene: hot spots as the user typed them (some relative to
//! the subject's heading), resolved into the world-frame [`DensityField`] the agents use.
//!
//! Heading frame: azimuth 0 is straight ahead of the subject (along its horizontal
//! velocity), +90° is its left (counter-clockwise seen from above, as the dome's
//! azimuth), polar is unchanged. Resolving at heading ψ with heading rate ψ̇ gives the
//! world hot spot azimuth = azimuth_rel + ψ and azimuth_rate = azimuth_rate_rel + ψ̇,
//! which stays exact for as long as the subject turns at a constant rate (a circle,
//! a line); for other paths the state holder re-resolves when the heading drifts
//! (see [`Scene::needs_refresh`]).

use cinedome_coverage::density::{DensityField, Hotspot};
use serde::{Deserialize, Serialize};

use crate::error::{OperatorError, Result};
use crate::parse::{check_finite, check_non_negative, check_positive};
use crate::trajectory::wrap_pi;

/// Heading drift (radians) beyond which a scene with heading-relative hot spots is
/// re-resolved.
pub const REFRESH_HEADING: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// Which frame a hot spot's azimuth counts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Frame {
    /// Azimuth from world +x (east) toward +y (north).
    #[default]
    World,
    /// Azimuth from the subject's heading.
    Heading,
}

impl std::str::FromStr for Frame {
    type Err = OperatorError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "world" => Ok(Frame::World),
            "heading" | "subject" => Ok(Frame::Heading),
            other => Err(OperatorError::invalid(
                "frame",
                format!("{other:?} is neither \"world\" nor \"heading\""),
            )),
        }
    }
}

/// One hot spot as the operator edits it. Angles in radians, rates in rad/s,
/// sigma in metres of geodesic distance on the dome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HotspotSpec {
    pub id: u32,
    #[serde(default)]
    pub frame: Frame,
    pub polar: f64,
    pub azimuth: f64,
    #[serde(default)]
    pub polar_rate: f64,
    #[serde(default)]
    pub azimuth_rate: f64,
    pub sigma: f64,
    pub amplitude: f64,
    /// Pulsing depth a of A(t) = (a+1) + a sin(2πft); 0 = constant amplitude.
    #[serde(default)]
    pub a: f64,
    /// Pulsing frequency, Hz.
    #[serde(default)]
    pub f: f64,
}

impl HotspotSpec {
    /// Check every value; the message names it.
    pub fn validate(&self) -> Result<()> {
        let polar = check_finite("polar", self.polar)?;
        if !(0.0..=std::f64::consts::FRAC_PI_2).contains(&polar) {
            return Err(OperatorError::invalid(
                "polar",
                format!(
                    "must be within [0°, 90°] (0 = overhead, 90 = horizon), got {:.3}°",
                    polar.to_degrees()
                ),
            ));
        }
        check_finite("azimuth", self.azimuth)?;
        check_finite("polar-rate", self.polar_rate)?;
        check_finite("azimuth-rate", self.azimuth_rate)?;
        check_positive("sigma", self.sigma)?;
        check_positive("amplitude", self.amplitude)?;
        check_non_negative("pulse amplitude a", self.a)?;
        check_non_negative("pulse frequency f", self.f)?;
        Ok(())
    }

    /// The world-frame hot spot whose epoch is `elapsed` seconds ago, for a subject whose
    /// heading is ψ now and turns at ψ̇: the hot spot's own motion and pulsing keep
    /// counting from the epoch, and its azimuth at the epoch is set so that it is at
    /// `azimuth + azimuth_rate·elapsed` from the heading now.
    pub fn resolve(&self, heading: f64, heading_rate: f64, elapsed: f64) -> Hotspot {
        let (azimuth, azimuth_rate) = match self.frame {
            Frame::World => (self.azimuth, self.azimuth_rate),
            Frame::Heading => (
                wrap_pi(self.azimuth + heading - heading_rate * elapsed),
                self.azimuth_rate + heading_rate,
            ),
        };
        Hotspot {
            polar: self.polar,
            azimuth,
            polar_rate: self.polar_rate,
            azimuth_rate,
            sigma: self.sigma,
            amplitude: self.amplitude,
            a: self.a,
            f: self.f,
        }
    }
}

/// A partial change to a hot spot (`hotspot move`): only the given fields change.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HotspotChange {
    pub frame: Option<Frame>,
    pub polar: Option<f64>,
    pub azimuth: Option<f64>,
    pub polar_rate: Option<f64>,
    pub azimuth_rate: Option<f64>,
    pub sigma: Option<f64>,
    pub amplitude: Option<f64>,
    pub a: Option<f64>,
    pub f: Option<f64>,
}

/// The operator's state: what `hotspot` and `shot` edit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Incremented on every edit; the density message carries it.
    pub version: u64,
    /// φ floor (> 0 keeps φ positive everywhere).
    pub floor: f64,
    pub hotspots: Vec<HotspotSpec>,
    /// The shot preset this scene came from, if any.
    #[serde(default)]
    pub shot: Option<String>,
}

impl Default for Scene {
    /// Uniform density, version 0.
    fn default() -> Self {
        Scene { version: 0, floor: 1.0, hotspots: Vec::new(), shot: None }
    }
}

impl Scene {
    /// Validate the scene and the density it resolves to.
    pub fn validate(&self) -> Result<()> {
        check_non_negative("floor", self.floor)?;
        for h in &self.hotspots {
            h.validate()
                .map_err(|e| OperatorError::invalid(format!("hotspot {}", h.id), e.to_string()))?;
        }
        self.resolve(0.0, 0.0, 0.0).validate()?;
        Ok(())
    }

    fn next_id(&self) -> u32 {
        self.hotspots.iter().map(|h| h.id + 1).max().unwrap_or(1)
    }

    /// Add a hot spot (its `id` is assigned); returns the id.
    pub fn add(&mut self, mut spec: HotspotSpec) -> Result<u32> {
        spec.validate()?;
        spec.id = self.next_id();
        let id = spec.id;
        self.hotspots.push(spec);
        self.edited();
        Ok(id)
    }

    /// Change some fields of hot spot `id`; the result is validated before it is kept.
    pub fn change(&mut self, id: u32, c: &HotspotChange) -> Result<()> {
        let h = self
            .hotspots
            .iter_mut()
            .find(|h| h.id == id)
            .ok_or(OperatorError::NoSuchHotspot(id))?;
        let mut n = h.clone();
        n.frame = c.frame.unwrap_or(n.frame);
        n.polar = c.polar.unwrap_or(n.polar);
        n.azimuth = c.azimuth.unwrap_or(n.azimuth);
        n.polar_rate = c.polar_rate.unwrap_or(n.polar_rate);
        n.azimuth_rate = c.azimuth_rate.unwrap_or(n.azimuth_rate);
        n.sigma = c.sigma.unwrap_or(n.sigma);
        n.amplitude = c.amplitude.unwrap_or(n.amplitude);
        n.a = c.a.unwrap_or(n.a);
        n.f = c.f.unwrap_or(n.f);
        n.validate()?;
        *h = n;
        self.edited();
        Ok(())
    }

    /// Remove hot spot `id`. Removing the last one with floor 0 restores a uniform
    /// floor, so the density never becomes zero everywhere.
    pub fn remove(&mut self, id: u32) -> Result<()> {
        let before = self.hotspots.len();
        self.hotspots.retain(|h| h.id != id);
        if self.hotspots.len() == before {
            return Err(OperatorError::NoSuchHotspot(id));
        }
        if self.hotspots.is_empty() && self.floor == 0.0 {
            self.floor = 1.0;
        }
        self.edited();
        Ok(())
    }

    /// Remove every hot spot: uniform density.
    pub fn clear(&mut self) {
        self.hotspots.clear();
        self.floor = self.floor.max(1.0);
        self.edited();
    }

    /// Replace the hot spots by a shot preset's.
    pub fn apply_shot(&mut self, name: &str, floor: f64, hotspots: Vec<HotspotSpec>) {
        self.floor = floor;
        self.hotspots = hotspots;
        for (k, h) in self.hotspots.iter_mut().enumerate() {
            h.id = k as u32 + 1;
        }
        self.shot = Some(name.to_string());
        self.edited();
    }

    fn edited(&mut self) {
        self.version += 1;
    }

    /// Whether any hot spot counts from the subject's heading.
    pub fn follows_heading(&self) -> bool {
        self.hotspots.iter().any(|h| h.frame == Frame::Heading)
    }

    /// Whether a density resolved at heading `resolved_at` (predicted forward at
    /// `resolved_rate` for `elapsed` seconds) has drifted from the actual `heading`
    /// by more than [`REFRESH_HEADING`].
    pub fn needs_refresh(
        &self,
        resolved_at: f64,
        resolved_rate: f64,
        elapsed: f64,
        heading: f64,
    ) -> bool {
        self.follows_heading()
            && wrap_pi(resolved_at + resolved_rate * elapsed - heading).abs() > REFRESH_HEADING
    }

    /// The world-frame density, `elapsed` seconds after its epoch, for a subject heading
    /// ψ now and turning at ψ̇ (see [`HotspotSpec::resolve`]).
    pub fn resolve(&self, heading: f64, heading_rate: f64, elapsed: f64) -> DensityField {
        DensityField {
            floor: self.floor,
            hotspots: self
                .hotspots
                .iter()
                .map(|h| h.resolve(heading, heading_rate, elapsed))
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn spec(frame: Frame, azimuth: f64) -> HotspotSpec {
        HotspotSpec {
            id: 0,
            frame,
            polar: PI / 4.0,
            azimuth,
            polar_rate: 0.0,
            azimuth_rate: 0.0,
            sigma: 2.2,
            amplitude: 10.0,
            a: 0.0,
            f: 0.0,
        }
    }

    #[test]
    fn heading_relative_becomes_world() {
        let h = spec(Frame::Heading, PI / 2.0).resolve(PI / 2.0, 0.1, 0.0);
        assert!((h.azimuth.abs() - PI).abs() < 1e-12, "left of a subject heading north is west");
        assert!((h.azimuth_rate - 0.1).abs() < 1e-15);
        let w = spec(Frame::World, 0.3).resolve(PI / 2.0, 0.1, 0.0);
        assert!((w.azimuth - 0.3).abs() < 1e-15);
        assert!(w.azimuth_rate.abs() < 1e-15);
    }

    #[test]
    fn re_resolving_later_keeps_the_hotspot_where_it_should_be() {
        let mut moving = spec(Frame::Heading, 0.5);
        moving.azimuth_rate = 0.2;
        // resolved at the epoch with heading 1.0 turning at 0.05 rad/s …
        let early = moving.resolve(1.0, 0.05, 0.0);
        // … and re-resolved 10 s later when the heading is 1.5 (as predicted)
        let late = moving.resolve(1.5, 0.05, 10.0);
        let at = |h: &Hotspot, t: f64| wrap_pi(h.center_at(t).azimuth);
        assert!((at(&early, 10.0) - at(&late, 10.0)).abs() < 1e-12);
        assert!((at(&late, 10.0) - wrap_pi(0.5 + 0.2 * 10.0 + 1.5)).abs() < 1e-12);
    }

    #[test]
    fn edits_bump_the_version_and_keep_ids() {
        let mut s = Scene::default();
        let a = s.add(spec(Frame::World, 0.0)).unwrap();
        let b = s.add(spec(Frame::Heading, 1.0)).unwrap();
        assert_ne!(a, b);
        assert_eq!(s.version, 2);
        s.change(b, &HotspotChange { sigma: Some(1.0), ..Default::default() }).unwrap();
        assert!((s.hotspots[1].sigma - 1.0).abs() < 1e-15);
        s.remove(a).unwrap();
        assert_eq!(s.hotspots.len(), 1);
        assert_eq!(s.version, 4);
        assert!(matches!(s.remove(a), Err(OperatorError::NoSuchHotspot(_))));
        let c = s.add(spec(Frame::World, 0.0)).unwrap();
        assert!(c > b, "ids are not reused while higher ones exist");
        s.clear();
        assert!(s.hotspots.is_empty());
        s.validate().unwrap();
    }

    #[test]
    fn bad_values_are_refused_and_the_scene_is_unchanged() {
        let mut s = Scene::default();
        let id = s.add(spec(Frame::World, 0.0)).unwrap();
        let before = s.clone();
        for (c, name) in [
            (HotspotChange { sigma: Some(0.0), ..Default::default() }, "sigma"),
            (HotspotChange { sigma: Some(f64::NAN), ..Default::default() }, "sigma"),
            (HotspotChange { amplitude: Some(-1.0), ..Default::default() }, "amplitude"),
            (HotspotChange { polar: Some(2.0), ..Default::default() }, "polar"),
            (HotspotChange { f: Some(-1.0), ..Default::default() }, "frequency"),
            (
                HotspotChange { azimuth_rate: Some(f64::INFINITY), ..Default::default() },
                "azimuth-rate",
            ),
        ] {
            let e = s.change(id, &c).unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
        assert_eq!(s, before);
        let mut bad = spec(Frame::World, 0.0);
        bad.sigma = -2.0;
        assert!(s.add(bad).unwrap_err().to_string().contains("sigma"));
        assert_eq!(s, before);
    }

    #[test]
    fn removing_the_last_hotspot_keeps_the_density_positive() {
        let mut s = Scene { floor: 0.0, ..Scene::default() };
        let id = s.add(spec(Frame::World, 0.0)).unwrap();
        s.remove(id).unwrap();
        s.validate().unwrap();
    }

    #[test]
    fn refresh_only_when_heading_drifts() {
        let mut s = Scene::default();
        s.add(spec(Frame::World, 0.0)).unwrap();
        assert!(!s.needs_refresh(0.0, 0.0, 10.0, 1.0), "world-only scenes never refresh");
        s.add(spec(Frame::Heading, 0.0)).unwrap();
        assert!(s.needs_refresh(0.0, 0.0, 10.0, 1.0));
        assert!(!s.needs_refresh(0.0, 0.1, 10.0, 1.0), "predicted turn matches");
        assert!(!s.needs_refresh(3.1, 0.0, 1.0, -3.1), "wraps around ±π");
    }

    #[test]
    fn frame_names() {
        assert_eq!("heading".parse::<Frame>().unwrap(), Frame::Heading);
        assert!("north".parse::<Frame>().unwrap_err().to_string().contains("frame"));
    }
}
