//! Waypoint files: the subject's path as timestamped points, linearly interpolated.
//!
//! TOML (`*.toml`):
//! ```toml
//! repeat = false          # optional: start over after the last waypoint
//! [[waypoint]]
//! t = 0.0                 # seconds from the start, strictly increasing, first = 0
//! at = [0.0, 0.0, 0.0]    # world ENU, metres
//! [[waypoint]]
//! t = 10.0
//! at = [20.0, 0.0, 0.0]
//! ```
//! CSV (any other extension): one `t,x,y,z` line per waypoint; a header line
//! starting with a letter, blank lines and `#` comments are skipped.
//!
//! After the last waypoint the subject holds there (velocity 0), unless `repeat`.

use std::path::Path;

use cinedome_coverage::geometry::Vec3;
use serde::Deserialize;

use crate::error::{OperatorError, Result};

/// One waypoint.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    pub t: f64,
    pub at: [f64; 3],
}

/// A validated piecewise-linear path.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointPath {
    #[serde(default)]
    pub repeat: bool,
    #[serde(rename = "waypoint")]
    pub waypoints: Vec<Waypoint>,
}

impl WaypointPath {
    /// Check: at least two waypoints, finite, first t = 0, times strictly increasing.
    pub fn validate(&self) -> Result<()> {
        if self.waypoints.len() < 2 {
            return Err(OperatorError::invalid(
                "waypoints",
                format!("need at least 2 waypoints, got {}", self.waypoints.len()),
            ));
        }
        for (i, w) in self.waypoints.iter().enumerate() {
            if !(w.t.is_finite() && w.at.iter().all(|c| c.is_finite())) {
                return Err(OperatorError::invalid(
                    format!("waypoint[{i}]"),
                    "t and position must be finite",
                ));
            }
        }
        if self.waypoints[0].t != 0.0 {
            return Err(OperatorError::invalid(
                "waypoint[0].t",
                "the first waypoint must be at t = 0",
            ));
        }
        for (i, pair) in self.waypoints.windows(2).enumerate() {
            if pair[1].t <= pair[0].t {
                return Err(OperatorError::invalid(
                    format!("waypoint[{}].t", i + 1),
                    format!("times must increase strictly ({} after {})", pair[1].t, pair[0].t),
                ));
            }
        }
        Ok(())
    }

    /// Duration of one pass.
    pub fn duration(&self) -> f64 {
        self.waypoints.last().map_or(0.0, |w| w.t)
    }

    /// Position and velocity at `t` (path must be valid).
    pub fn at(&self, t: f64) -> (Vec3, Vec3) {
        let end = self.duration();
        let t = if self.repeat && end > 0.0 { t.rem_euclid(end) } else { t.max(0.0) };
        let Some(last) = self.waypoints.last() else {
            return (Vec3::zeros(), Vec3::zeros());
        };
        if t >= end {
            return (Vec3::from(last.at), Vec3::zeros());
        }
        let k = self.waypoints.partition_point(|w| w.t <= t).saturating_sub(1);
        let (a, b) = (self.waypoints[k], self.waypoints[(k + 1).min(self.waypoints.len() - 1)]);
        let (pa, pb) = (Vec3::from(a.at), Vec3::from(b.at));
        let dt = b.t - a.t;
        if dt <= 0.0 {
            return (pa, Vec3::zeros());
        }
        let v = (pb - pa) / dt;
        (pa + v * (t - a.t), v)
    }

    /// Read a TOML or CSV waypoint file and validate it.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| OperatorError::Io { path: path.to_path_buf(), source })?;
        let parsed = if path.extension().is_some_and(|e| e == "toml") {
            toml::from_str::<WaypointPath>(&text).map_err(|e| e.to_string())
        } else {
            parse_csv(&text)
        };
        let wp = parsed
            .map_err(|reason| OperatorError::Malformed { path: path.to_path_buf(), reason })?;
        wp.validate().map_err(|e| OperatorError::Malformed {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        Ok(wp)
    }
}

fn parse_csv(text: &str) -> std::result::Result<WaypointPath, String> {
    let mut waypoints = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if waypoints.is_empty() && line.starts_with(|c: char| c.is_ascii_alphabetic()) {
            continue; // header
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != 4 {
            return Err(format!("line {}: expected t,x,y,z, got {line:?}", n + 1));
        }
        let mut v = [0.0; 4];
        for (k, f) in fields.iter().enumerate() {
            v[k] =
                f.parse::<f64>().map_err(|_| format!("line {}: {f:?} is not a number", n + 1))?;
        }
        waypoints.push(Waypoint { t: v[0], at: [v[1], v[2], v[3]] });
    }
    Ok(WaypointPath { repeat: false, waypoints })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn file(ext: &str, text: &str) -> tempfile::NamedTempFile {
        let mut f = tempfile::Builder::new().suffix(ext).tempfile().unwrap();
        f.write_all(text.as_bytes()).unwrap();
        f
    }

    #[test]
    fn toml_file_interpolates() {
        let f = file(
            ".toml",
            "[[waypoint]]\nt = 0.0\nat = [0.0, 0.0, 0.0]\n[[waypoint]]\nt = 10.0\nat = [20.0, 0.0, 0.0]\n\
             [[waypoint]]\nt = 15.0\nat = [20.0, 10.0, 0.0]\n",
        );
        let p = WaypointPath::load(f.path()).unwrap();
        let (x, v) = p.at(5.0);
        assert!((x - Vec3::new(10.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((v - Vec3::new(2.0, 0.0, 0.0)).norm() < 1e-12);
        let (x, v) = p.at(12.5);
        assert!((x - Vec3::new(20.0, 5.0, 0.0)).norm() < 1e-12);
        assert!((v - Vec3::new(0.0, 2.0, 0.0)).norm() < 1e-12);
        let (x, v) = p.at(100.0);
        assert!((x - Vec3::new(20.0, 10.0, 0.0)).norm() < 1e-12);
        assert_eq!(v, Vec3::zeros());
    }

    #[test]
    fn csv_file_with_header_and_repeat_wraps() {
        let f = file(".csv", "t,x,y,z\n# comment\n0,0,0,0\n4,4,0,0\n");
        let mut p = WaypointPath::load(f.path()).unwrap();
        assert_eq!(p.waypoints.len(), 2);
        p.repeat = true;
        let (x, _) = p.at(5.0);
        assert!((x - Vec3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn malformed_files_are_refused_with_the_reason() {
        let cases = [
            (".csv", "0,0,0\n1,1,1\n", "expected t,x,y,z"),
            (".csv", "0,0,0,0\n1,x,1,1\n", "not a number"),
            (".csv", "0,0,0,0\n", "at least 2"),
            (".csv", "0,0,0,0\n2,1,1,1\n1,1,1,1\n", "increase"),
            (".csv", "1,0,0,0\n2,1,1,1\n", "t = 0"),
            (".csv", "0,0,0,0\n1,NaN,1,1\n", "finite"),
            (".toml", "[[waypoint]]\nt = 0.0\n", "at"),
            (".toml", "[[waypoint]]\nt = 0.0\nat = [0.0, 0.0, 0.0]\nspeed = 3\n", "speed"),
        ];
        for (ext, text, expect) in cases {
            let f = file(ext, text);
            let e = WaypointPath::load(f.path()).unwrap_err();
            assert!(matches!(e, OperatorError::Malformed { .. }), "{e}");
            let msg = e.to_string();
            assert!(msg.contains(expect) && msg.contains("malformed"), "{text:?}: {msg}");
        }
        let e = WaypointPath::load(Path::new("/nonexistent/wp.csv")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/wp.csv"));
    }
}
