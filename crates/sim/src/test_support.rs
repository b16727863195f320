//! Helpers for the crate's tests: a stand-in controller with real cells, temp dirs.

use std::path::PathBuf;

use cinedome_coverage::cell::GeodesicCell;
use cinedome_coverage::geometry::{Hemisphere, Vec3};

use crate::controller::{ControlStep, Controller, Snapshot, clamp_to_dome};
use crate::error::SimError;

/// No tangential term: only the normal term (eq 18) and u_o; the snapshot has the true
/// geodesic Voronoi cells and uses the sites as "centroids".
pub(crate) struct NormalOnly {
    pub kappa_n: f64,
    pub last: Option<Snapshot>,
}

impl NormalOnly {
    pub fn new(kappa_n: f64) -> Self {
        NormalOnly { kappa_n, last: None }
    }
}

impl Controller for NormalOnly {
    fn step(
        &mut self,
        dome: &Hemisphere,
        positions: &[Vec3],
        t: f64,
        u_o: Vec3,
    ) -> Result<ControlStep, SimError> {
        let mut eval = Vec::new();
        let clamped = clamp_to_dome(dome, positions, &mut eval);
        let commands = positions
            .iter()
            .map(|x| {
                let d = x - dome.center;
                -self.kappa_n * (d.norm() - dome.radius) * d.normalize() + u_o
            })
            .collect();
        let e_s = positions.iter().map(|x| dome.off_surface(x)).sum();
        let candidates: Vec<(u32, Vec3)> =
            eval.iter().enumerate().map(|(i, x)| (i as u32, *x)).collect();
        let cells = eval
            .iter()
            .enumerate()
            .map(|(i, x)| GeodesicCell::build(dome, i as u32, x, &candidates))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|source| SimError::Coverage { t, source })?;
        self.last = Some(Snapshot {
            t,
            dome: *dome,
            sites: cells.iter().map(|c| *c.site()).collect(),
            cells: cells.iter().map(|c| c.vertices().to_vec()).collect(),
            centroids: eval.iter().filter_map(|x| dome.project(x)).collect(),
        });
        Ok(ControlStep { commands, e_s, e_cvt: 0.1 * e_s, cost: 1.0, clamped })
    }

    fn snapshot(&self) -> Option<Snapshot> {
        self.last.clone()
    }
}

/// A fresh, empty directory under the system temp dir.
pub(crate) fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cinedome-sim-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
