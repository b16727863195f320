//! Fig. 3 of the paper: (i) the aggregate off-surface error E_S and (ii) the aggregate
//! CVT error E_CVT against time, one curve per law (log scale).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{FONT, Figure, colors, err};

/// One law's metrics over time.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub label: String,
    pub t: Vec<f64>,
    pub e_s: Vec<f64>,
    pub e_cvt: Vec<f64>,
}

/// E_S and E_CVT against t for several laws.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsFigure {
    pub title: String,
    pub curves: Vec<Curve>,
}

/// Most points drawn per curve.
const MAX_POINTS: usize = 3000;

/// Smallest value shown on a log axis.
const LOG_FLOOR: f64 = 1e-12;

fn log_range<'a>(values: impl Iterator<Item = &'a f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && **v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    if hi <= 0.0 {
        return (LOG_FLOOR, 1.0);
    }
    // a start exactly on the dome (E_S = 0) must not stretch the axis over 12 decades
    let lo = lo.max(LOG_FLOOR).max(hi * 1e-7);
    (lo / 2.0, hi * 2.0)
}

impl MetricsFigure {
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        caption: &str,
        y_label: &str,
        pick: fn(&Curve) -> &[f64],
    ) -> Result<(), String> {
        let t_max =
            self.curves.iter().filter_map(|c| c.t.last().copied()).fold(0.0f64, f64::max).max(1e-9);
        let (lo, hi) = log_range(self.curves.iter().flat_map(|c| pick(c).iter()));
        let mut chart = ChartBuilder::on(area)
            .caption(caption, (FONT, 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t_max, (lo..hi).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc(y_label)
            .label_style((FONT, 13))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()
            .map_err(err)?;
        for (k, c) in self.curves.iter().enumerate() {
            let color = colors::curve(k);
            let ys = pick(c);
            let stride = c.t.len().div_ceil(MAX_POINTS).max(1);
            let points =
                c.t.iter()
                    .zip(ys)
                    .step_by(stride)
                    .map(|(&t, &y)| (t, if y.is_finite() { y.max(lo) } else { hi }));
            chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))
                .map_err(err)?
                .label(c.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
        Ok(())
    }
}

impl Figure for MetricsFigure {
    fn size(&self) -> (u32, u32) {
        (900, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let root = root.titled(&self.title, (FONT, 22)).map_err(err)?;
        let panels = root.split_evenly((2, 1));
        self.panel(&panels[0], "(i) aggregate off-surface error E_S vs t", "E_S [m]", |c| &c.e_s)?;
        self.panel(&panels[1], "(ii) aggregate CVT error E_CVT vs t", "E_CVT [m]", |c| &c.e_cvt)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_range_skips_zeros_and_nans() {
        let v = [0.0, 1e-3, f64::NAN, 5.0, -1.0];
        let (lo, hi) = log_range(v.iter());
        assert!((lo - 5e-4).abs() < 1e-12 && (hi - 10.0).abs() < 1e-12);
        let (lo, _) = log_range([1e-30, 1.0].iter());
        assert!((lo - 0.5e-7).abs() < 1e-20, "at most 7 decades below the top: {lo}");
        assert_eq!(log_range([0.0].iter()), (LOG_FLOOR, 1.0));
    }
}
