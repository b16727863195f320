//! Figures in the style of the paper's Fig. 3 and Fig. 4, each written as SVG and PNG.
//!
//! PNG text is rendered with the bundled DejaVu Sans (`assets/DejaVuSans.ttf`, Bitstream
//! Vera licence in `assets/DejaVuSans-LICENSE.txt`), so the figures come out the same on
//! any machine without system fonts.

pub mod colors;
pub mod projection;
pub mod snapshot;
pub mod timeseries;
pub mod trajectories;

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::SimError;

/// The font family every figure uses.
pub const FONT: &str = "sans-serif";

static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_err() {
            tracing::warn!("the bundled font failed to load: PNG figures will lack text");
        }
    });
}

/// A figure that can be drawn on any plotters backend.
pub trait Figure {
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    /// Draw onto `root` (already filled white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Convert a plotters error to text.
pub(crate) fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Write `dir/stem.svg` and `dir/stem.png`; returns both paths.
pub fn render(fig: &impl Figure, dir: &Path, stem: &str) -> Result<Vec<PathBuf>, SimError> {
    register_font();
    let size = fig.size();
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    let plot_err = |path: &Path, message: String| SimError::Plot { path: path.to_owned(), message };
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(&svg, err(e)))?;
        fig.draw(&root).map_err(|m| plot_err(&svg, m))?;
        root.present().map_err(|e| plot_err(&svg, err(e)))?;
    }
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(&png, err(e)))?;
        fig.draw(&root).map_err(|m| plot_err(&png, m))?;
        root.present().map_err(|e| plot_err(&png, err(e)))?;
    }
    Ok(vec![svg, png])
}
