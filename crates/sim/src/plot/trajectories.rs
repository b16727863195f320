//! Fig. 4(i) of the paper: trajectories of a few agents in 3D (orthographic view from
//! the south-west), with the dome's wireframe at its first and last position and the
//! subject's path.

use cinedome_coverage::geometry::{Spherical, Vec3};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::projection::Orthographic;
use super::{FONT, Figure, colors, err};
use crate::runner::Trajectories;

/// Trajectories on the dome.
#[derive(Debug, Clone)]
pub struct TrajectoryFigure {
    pub title: String,
    pub radius: f64,
    pub trajectories: Trajectories,
    pub view: Orthographic,
}

/// Wireframe of the dome centred at `o`: parallels every 30° and meridians every 30°.
fn wireframe(o: &Vec3, r: f64) -> Vec<Vec<Vec3>> {
    let mut lines = Vec::new();
    for polar_deg in [30.0f64, 60.0, 90.0] {
        let polar = polar_deg.to_radians();
        lines.push(
            (0..=72)
                .map(|k| {
                    let azimuth = k as f64 * std::f64::consts::TAU / 72.0;
                    o + r * Spherical { polar, azimuth }.unit()
                })
                .collect(),
        );
    }
    for m in 0..12 {
        let azimuth = m as f64 * std::f64::consts::TAU / 12.0;
        lines.push(
            (0..=24)
                .map(|k| {
                    let polar = k as f64 * std::f64::consts::FRAC_PI_2 / 24.0;
                    o + r * Spherical { polar, azimuth }.unit()
                })
                .collect(),
        );
    }
    lines
}

impl Figure for TrajectoryFigure {
    fn size(&self) -> (u32, u32) {
        (900, 760)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let tr = &self.trajectories;
        let (Some(o_first), Some(o_last)) = (tr.subject.first(), tr.subject.last()) else {
            return Err("no trajectory samples".into());
        };
        let view = self.view;
        let mut frames = vec![wireframe(o_last, self.radius)];
        if (o_first - o_last).norm() > 1e-6 * self.radius {
            frames.insert(0, wireframe(o_first, self.radius));
        }
        // bounds of everything drawn, then padded to the drawing area's aspect ratio
        let all = frames
            .iter()
            .flatten()
            .flatten()
            .chain(tr.subject.iter())
            .chain(tr.positions.iter().flatten())
            .map(|p| view.project(p));
        let (mut x0, mut x1, mut y0, mut y1) =
            (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for (x, y) in all.filter(|(x, y)| x.is_finite() && y.is_finite()) {
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
        if !(x1 > x0 && y1 > y0) {
            return Err("degenerate trajectory bounds".into());
        }
        let (w, h) = self.size();
        let aspect = (w as f64 - 40.0) / (h as f64 - 90.0);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let (mut hw, mut hh) = ((x1 - x0) / 2.0 * 1.05, (y1 - y0) / 2.0 * 1.05);
        if hw / hh > aspect {
            hh = hw / aspect;
        } else {
            hw = hh * aspect;
        }

        let root = root.titled(&self.title, (FONT, 22)).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(20)
            .caption(
                "(i) trajectories (orthographic view from the south-west; o = start, ● = end)",
                (FONT, 15),
            )
            .build_cartesian_2d(cx - hw..cx + hw, cy - hh..cy + hh)
            .map_err(err)?;
        for (k, frame) in frames.iter().enumerate() {
            let shade = if k + 1 == frames.len() { 170 } else { 215 };
            let grey = RGBColor(shade, shade, shade);
            for line in frame {
                chart
                    .draw_series(LineSeries::new(line.iter().map(|p| view.project(p)), grey))
                    .map_err(err)?;
            }
        }
        chart
            .draw_series(LineSeries::new(
                tr.subject.iter().map(|p| view.project(p)),
                BLACK.stroke_width(2),
            ))
            .map_err(err)?
            .label("subject")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        for (a, &agent) in tr.agents.iter().enumerate() {
            let color = colors::curve(a);
            let path: Vec<(f64, f64)> =
                tr.positions.iter().filter_map(|f| f.get(a)).map(|p| view.project(p)).collect();
            chart
                .draw_series(LineSeries::new(path.iter().copied(), color.stroke_width(2)))
                .map_err(err)?
                .label(format!("UAV {agent}"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            if let (Some(&start), Some(&end)) = (path.first(), path.last()) {
                chart
                    .draw_series([
                        Circle::new(start, 5, color.stroke_width(2)),
                        Circle::new(end, 5, color.filled()),
                    ])
                    .map_err(err)?;
            }
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wireframe_lies_on_the_dome() {
        let o = Vec3::new(1.0, 2.0, 0.5);
        for line in wireframe(&o, 3.0) {
            for p in line {
                assert!(((p - o).norm() - 3.0).abs() < 1e-12 && p.z >= o.z - 1e-12);
            }
        }
    }
}
