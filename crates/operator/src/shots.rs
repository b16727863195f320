//! Shot presets: densities relative to the subject's heading, one TOML file per shot in
//! `configs/shots/` (the file stem is the shot's name). The shipped presets are built
//! into the binary; a user directory adds shots or overrides shipped ones.
//!
//! ```toml
//! description = "Cameras ahead of the subject, looking back at it"
//! floor = 0.05                # optional, default 0.05
//! [[hotspot]]
//! frame = "heading"           # optional: "heading" (default) or "world"
//! polar = 60                  # degrees from overhead (a number) or "1.05rad"
//! azimuth = 0                 # degrees from the subject's heading, + = its left
//! sigma = 2.2                 # metres of geodesic distance
//! amplitude = 10              # optional, default 1
//! polar_rate = 0              # optional, degrees/s (or "0.1rad" = rad/s)
//! azimuth_rate = 0            # optional
//! a = 0                       # optional pulsing depth of A(t) = (a+1) + a sin(2πft)
//! f = 0                       # optional pulsing frequency, Hz
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::error::{OperatorError, Result};
use crate::parse;
use crate::scene::{Frame, HotspotSpec};

/// The shot used when none is chosen: a spread multi-view (uniform density).
pub const DEFAULT_SHOT: &str = "spread";

/// The shipped presets (configs/shots), compiled in.
pub const SHIPPED: &[(&str, &str)] = &[
    ("chase", include_str!("../../../configs/shots/chase.toml")),
    ("elevator", include_str!("../../../configs/shots/elevator.toml")),
    ("establish", include_str!("../../../configs/shots/establish.toml")),
    ("flyby", include_str!("../../../configs/shots/flyby.toml")),
    ("lateral", include_str!("../../../configs/shots/lateral.toml")),
    ("lead", include_str!("../../../configs/shots/lead.toml")),
    ("orbit", include_str!("../../../configs/shots/orbit.toml")),
    ("overhead", include_str!("../../../configs/shots/overhead.toml")),
    ("spread", include_str!("../../../configs/shots/spread.toml")),
];

/// An angle in a shot file: a number of degrees, or a string with an optional `rad`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum AngleValue {
    Degrees(f64),
    Text(String),
}

impl AngleValue {
    fn radians(&self, name: &str) -> Result<f64> {
        match self {
            AngleValue::Degrees(d) => Ok(parse::check_finite(name, *d)?.to_radians()),
            AngleValue::Text(t) => parse::angle(name, t),
        }
    }
}

fn zero() -> AngleValue {
    AngleValue::Degrees(0.0)
}

fn one() -> f64 {
    1.0
}

fn default_floor() -> f64 {
    0.05
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ShotHotspot {
    #[serde(default = "heading")]
    frame: Frame,
    polar: AngleValue,
    azimuth: AngleValue,
    #[serde(default = "zero")]
    polar_rate: AngleValue,
    #[serde(default = "zero")]
    azimuth_rate: AngleValue,
    sigma: f64,
    #[serde(default = "one")]
    amplitude: f64,
    #[serde(default)]
    a: f64,
    #[serde(default)]
    f: f64,
}

fn heading() -> Frame {
    Frame::Heading
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ShotFile {
    description: String,
    #[serde(default = "default_floor")]
    floor: f64,
    #[serde(default, rename = "hotspot")]
    hotspots: Vec<ShotHotspot>,
}

/// One validated shot preset.
#[derive(Debug, Clone, PartialEq)]
pub struct Shot {
    pub name: String,
    pub description: String,
    pub floor: f64,
    pub hotspots: Vec<HotspotSpec>,
}

impl Shot {
    /// Parse and validate one shot file's text.
    pub fn parse(name: &str, text: &str) -> Result<Shot> {
        let file: ShotFile = toml::from_str(text).map_err(|e| OperatorError::Malformed {
            path: format!("shot {name}").into(),
            reason: e.to_string(),
        })?;
        let mut hotspots = Vec::with_capacity(file.hotspots.len());
        for (i, h) in file.hotspots.iter().enumerate() {
            let spec = HotspotSpec {
                id: i as u32 + 1,
                frame: h.frame,
                polar: h.polar.radians("polar")?,
                azimuth: h.azimuth.radians("azimuth")?,
                polar_rate: h.polar_rate.radians("polar_rate")?,
                azimuth_rate: h.azimuth_rate.radians("azimuth_rate")?,
                sigma: h.sigma,
                amplitude: h.amplitude,
                a: h.a,
                f: h.f,
            };
            spec.validate().map_err(|e| {
                OperatorError::invalid(format!("shot {name}, hotspot[{i}]"), e.to_string())
            })?;
            hotspots.push(spec);
        }
        parse::check_non_negative(&format!("shot {name}, floor"), file.floor)?;
        if file.floor == 0.0 && hotspots.is_empty() {
            return Err(OperatorError::invalid(
                format!("shot {name}"),
                "zero density: give a floor > 0 or a hot spot",
            ));
        }
        Ok(Shot {
            name: name.to_string(),
            description: file.description,
            floor: file.floor,
            hotspots,
        })
    }
}

/// All known shots by name.
#[derive(Debug, Clone, Default)]
pub struct ShotLibrary {
    shots: BTreeMap<String, Shot>,
}

impl ShotLibrary {
    /// The shipped presets.
    pub fn shipped() -> Result<Self> {
        let mut lib = ShotLibrary::default();
        for (name, text) in SHIPPED {
            lib.shots.insert((*name).to_string(), Shot::parse(name, text)?);
        }
        Ok(lib)
    }

    /// Add every `*.toml` in `dir` (overriding shots of the same name). A malformed
    /// file is an error naming it.
    pub fn add_dir(&mut self, dir: &Path) -> Result<()> {
        let entries = std::fs::read_dir(dir)
            .map_err(|source| OperatorError::Io { path: dir.to_path_buf(), source })?;
        let mut paths: Vec<_> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        paths.sort();
        for path in paths {
            let Some(name) = path.file_stem().and_then(|s| s.to_str()).map(str::to_string) else {
                continue;
            };
            let text = std::fs::read_to_string(&path)
                .map_err(|source| OperatorError::Io { path: path.clone(), source })?;
            let shot = Shot::parse(&name, &text).map_err(|e| OperatorError::Malformed {
                path: path.clone(),
                reason: e.to_string(),
            })?;
            tracing::debug!(shot = %name, path = %path.display(), "loaded shot");
            self.shots.insert(name, shot);
        }
        Ok(())
    }

    /// The shot called `name`, or an error listing the known ones.
    pub fn get(&self, name: &str) -> Result<&Shot> {
        self.shots.get(name).ok_or_else(|| OperatorError::UnknownShot {
            name: name.to_string(),
            known: self.names().join(", "),
        })
    }

    /// Known shot names, sorted.
    pub fn names(&self) -> Vec<String> {
        self.shots.keys().cloned().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    #[test]
    fn every_shipped_shot_file_parses_and_validates() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/shots");
        let mut from_disk = ShotLibrary::default();
        from_disk.add_dir(&dir).unwrap();
        let names = from_disk.names();
        for required in [
            "lead",
            "chase",
            "lateral",
            "orbit",
            "flyby",
            "elevator",
            "establish",
            "overhead",
            "spread",
        ] {
            assert!(names.iter().any(|n| n == required), "missing shot {required}: {names:?}");
        }
        let shipped = ShotLibrary::shipped().unwrap();
        assert_eq!(shipped.names(), names, "SHIPPED lists every file in configs/shots");
        for name in &names {
            let shot = from_disk.get(name).unwrap();
            assert!(!shot.description.is_empty(), "{name} has a description");
            let mut scene = Scene::default();
            scene.apply_shot(name, shot.floor, shot.hotspots.clone());
            scene.validate().unwrap();
            scene.resolve(1.0, 0.1, 3.0).validate().unwrap();
        }
    }

    #[test]
    fn lead_is_ahead_and_chase_behind() {
        let lib = ShotLibrary::shipped().unwrap();
        let lead = &lib.get("lead").unwrap().hotspots[0];
        let chase = &lib.get("chase").unwrap().hotspots[0];
        assert_eq!(lead.frame, Frame::Heading);
        assert!(lead.azimuth.abs() < 1e-9);
        assert!((chase.azimuth.abs() - std::f64::consts::PI).abs() < 1e-9);
        assert!(lib.get(DEFAULT_SHOT).unwrap().hotspots.is_empty());
    }

    #[test]
    fn unknown_shot_lists_the_known_ones() {
        let lib = ShotLibrary::shipped().unwrap();
        let e = lib.get("dolly-zoom").unwrap_err().to_string();
        assert!(e.contains("dolly-zoom") && e.contains("orbit"), "{e}");
    }

    #[test]
    fn malformed_user_shots_are_refused() {
        for (text, expect) in [
            ("description = \"x\"\n[[hotspot]]\npolar = 45\nazimuth = 0\nsigma = 0\n", "sigma"),
            (
                "description = \"x\"\n[[hotspot]]\npolar = \"abc\"\nazimuth = 0\nsigma = 1\n",
                "polar",
            ),
            (
                "description = \"x\"\n[[hotspot]]\npolar = 45\nazimuth = 0\nsigma = 1\nsize = 2\n",
                "size",
            ),
            ("description = \"x\"\nfloor = 0\n", "zero density"),
            ("floor = 1\n", "description"),
        ] {
            let dir = tempfile::tempdir().unwrap();
            std::fs::write(dir.path().join("mine.toml"), text).unwrap();
            let mut lib = ShotLibrary::shipped().unwrap();
            let e = lib.add_dir(dir.path()).unwrap_err().to_string();
            assert!(e.contains("mine.toml") && e.contains(expect), "{text:?}: {e}");
        }
    }

    #[test]
    fn user_shots_add_and_accept_radians() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("low.toml"),
            "description = \"low side\"\n[[hotspot]]\npolar = \"1.2rad\"\nazimuth = -90\nsigma = 1.5\n",
        )
        .unwrap();
        let mut lib = ShotLibrary::shipped().unwrap();
        lib.add_dir(dir.path()).unwrap();
        let h = &lib.get("low").unwrap().hotspots[0];
        assert!((h.polar - 1.2).abs() < 1e-15);
        assert!((h.azimuth + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }
}
