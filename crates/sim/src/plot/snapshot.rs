//! Fig. 4-style snapshot of the dome seen from above (Lambert azimuthal equal-area
//! projection; the rim is the equator): the density φ(q, t) as a heat map (ln scale),
//! the geodesic Voronoi cells' arcs (eq 2), the sites p_i (dots) and the segments from p_i
//! toward the generalized centroids c_i (eq 15, red).

use cinedome_coverage::density::{Density, DensityField};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::projection::{azimuthal, azimuthal_inverse, great_arc};
use super::{FONT, Figure, colors, err};
use crate::controller::Snapshot;

/// Heat-map resolution (cells per side).
const GRID: usize = 90;
/// Largest dynamic range of the heat map (nats of φ below its maximum).
const LN_RANGE: f64 = 12.0;
/// Above this many agents the cells' arcs are not drawn (the figure would be a blur).
const MAX_CELLS_DRAWN: usize = 3000;

/// One or more snapshots side by side.
#[derive(Debug, Clone)]
pub struct SnapshotFigure {
    pub title: String,
    pub density: DensityField,
    pub panels: Vec<Snapshot>,
}

impl SnapshotFigure {
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        snap: &Snapshot,
    ) -> Result<(), String> {
        let n = snap.sites.len();
        let caption = format!("t = {:.2} s, N = {n}", snap.t);
        let lim = 1.5;
        let mut chart = ChartBuilder::on(area)
            .margin(14)
            .caption(caption, (FONT, 16))
            .build_cartesian_2d(-lim..lim, -lim..lim)
            .map_err(err)?;
        // heat map of ln φ
        let r = snap.dome.radius;
        let step = 2.0 * std::f64::consts::SQRT_2 / GRID as f64;
        let origin = -std::f64::consts::SQRT_2;
        let mut cells = Vec::with_capacity(GRID * GRID);
        for iy in 0..GRID {
            for ix in 0..GRID {
                let (x, y) = (origin + (ix as f64 + 0.5) * step, origin + (iy as f64 + 0.5) * step);
                if let Some(u) = azimuthal_inverse(x, y) {
                    let phi = self.density.phi(r, &u, snap.t);
                    cells.push((x, y, if phi > 0.0 { phi.ln() } else { f64::NEG_INFINITY }));
                }
            }
        }
        let top = cells.iter().map(|c| c.2).fold(f64::NEG_INFINITY, f64::max);
        let bottom = cells.iter().map(|c| c.2).fold(f64::INFINITY, f64::min).max(top - LN_RANGE);
        let span = (top - bottom).max(1e-9);
        chart
            .draw_series(cells.iter().map(|&(x, y, ln_phi)| {
                let s = if top.is_finite() { (ln_phi - bottom) / span } else { 0.0 };
                let h = step / 2.0;
                Rectangle::new([(x - h, y - h), (x + h, y + h)], colors::ramp(s).filled())
            }))
            .map_err(err)?;
        // equator
        let rim: Vec<(f64, f64)> = (0..=180)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 180.0;
                (std::f64::consts::SQRT_2 * a.cos(), std::f64::consts::SQRT_2 * a.sin())
            })
            .collect();
        chart.draw_series(LineSeries::new(rim, BLACK.stroke_width(2))).map_err(err)?;
        if n <= MAX_CELLS_DRAWN {
            let arcs = snap.cells.iter().flat_map(|verts| {
                (0..verts.len()).map(move |k| {
                    let pts = great_arc(&verts[k], &verts[(k + 1) % verts.len()], 12);
                    PathElement::new(
                        pts.iter().map(azimuthal).collect::<Vec<_>>(),
                        WHITE.mix(0.9).stroke_width(1),
                    )
                })
            });
            chart.draw_series(arcs).map_err(err)?;
        }
        if n <= 500 {
            let to_centroid = snap.sites.iter().zip(&snap.centroids).filter_map(|(u, c)| {
                let d = c - snap.dome.center;
                (d.norm() > 0.0).then(|| {
                    PathElement::new(
                        vec![azimuthal(u), azimuthal(&d.normalize())],
                        RED.stroke_width(2),
                    )
                })
            });
            chart.draw_series(to_centroid).map_err(err)?;
        }
        let dot = if n <= 200 {
            4
        } else if n <= 3000 {
            2
        } else {
            1
        };
        chart
            .draw_series(snap.sites.iter().map(|u| Circle::new(azimuthal(u), dot, BLACK.filled())))
            .map_err(err)?;
        Ok(())
    }
}

impl Figure for SnapshotFigure {
    fn size(&self) -> (u32, u32) {
        (640 * self.panels.len().max(1) as u32, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let root = root.titled(&self.title, (FONT, 20)).map_err(err)?;
        let (root, legend) = root.split_vertically(root.dim_in_pixel().1.saturating_sub(28));
        legend
            .draw_text(
                "top-down equal-area view, rim = equator; colour = ln φ (min to max, at most 12 nats); \
                 white = cell arcs; black = p_i; red = toward c_i",
                &(FONT, 13).into_text_style(&legend),
                (14, 6),
            )
            .map_err(err)?;
        let panels = root.split_evenly((1, self.panels.len().max(1)));
        for (area, snap) in panels.iter().zip(&self.panels) {
            self.panel(area, snap)?;
        }
        Ok(())
    }
}
