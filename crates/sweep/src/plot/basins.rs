//! The basin image: a 2-D slice of initial conditions, each cell coloured by the attractor its
//! start reached, with a legend per attractor (its regime, period and basin fraction).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::regime_map::{draw_cells, Frame};
use super::{Figure, PixelRect, PlotError, Target};

/// Colours of attractors 0, 1, …, in order (then repeating): distinct hues that stay apart in
/// grey scale too.
pub const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

/// The colour of attractor `id`.
pub fn attractor_rgb(id: usize) -> [u8; 3] {
    PALETTE[id % PALETTE.len()]
}

/// A basin image to draw: `cells[iy * x.len() + ix]` is the attractor id of the start at
/// `(x[ix], y[iy])`, `labels[id]` its legend text.
#[derive(Debug, Clone)]
pub struct BasinPlot<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub cells: &'a [usize],
    pub labels: Vec<String>,
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub width: u32,
    pub height: u32,
}

/// Where things landed: the plotting area, axis ranges, and a swatch per attractor.
#[derive(Debug, Clone, PartialEq)]
pub struct BasinLayout {
    pub plot_area: PixelRect,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    pub legend: Vec<(PixelRect, String)>,
}

impl BasinLayout {
    pub fn to_pixel(&self, x: f64, y: f64) -> (i32, i32) {
        self.plot_area.map(self.x_range, self.y_range, x, y)
    }
}

impl Figure for BasinPlot<'_> {
    type Layout = BasinLayout;

    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _target: Target,
    ) -> Result<BasinLayout, PlotError> {
        if let Some(bad) = self.cells.iter().find(|&&c| c >= self.labels.len()) {
            return Err(PlotError::InvalidData(format!(
                "attractor {bad} has no legend label ({} labels)",
                self.labels.len()
            )));
        }
        let cells: Vec<[u8; 3]> = self.cells.iter().map(|&c| attractor_rgb(c)).collect();
        let colours: Vec<[u8; 3]> = (0..self.labels.len()).map(attractor_rgb).collect();
        let frame = Frame {
            width: self.width,
            height: self.height,
            title: &self.title,
            x_label: &self.x_label,
            y_label: &self.y_label,
        };
        let (plot_area, x_range, y_range, swatches) =
            draw_cells(root, &frame, self.x, self.y, &cells, &colours, &self.labels)?;
        Ok(BasinLayout {
            plot_area,
            x_range,
            y_range,
            legend: swatches
                .into_iter()
                .zip(self.labels.iter().cloned())
                .collect(),
        })
    }
}

pub fn render_basins(plot: &BasinPlot<'_>) -> Result<(super::Raster, BasinLayout), PlotError> {
    super::render(plot)
}

/// Write as PNG or SVG, by the extension of `path`.
pub fn write_basins(
    plot: &BasinPlot<'_>,
    path: &std::path::Path,
) -> Result<BasinLayout, PlotError> {
    super::write(plot, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each cell's pixel has its attractor's colour, and the legend has one swatch per attractor
    /// in that colour.
    #[test]
    fn cells_and_legend_carry_the_attractor_colours() {
        let x = [0.0, 1.0, 2.0];
        let y = [0.0, 1.0];
        let cells = [0, 1, 1, 2, 0, 1];
        let plot = BasinPlot {
            x: &x,
            y: &y,
            cells: &cells,
            labels: vec!["a".into(), "b".into(), "c".into()],
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            width: 400,
            height: 300,
        };
        let (r, layout) = render_basins(&plot).unwrap();
        for (i, &c) in cells.iter().enumerate() {
            let (px, py) = layout.to_pixel(x[i % 3], y[i / 3]);
            assert_eq!(r.pixel(px, py), Some(attractor_rgb(c)), "cell {i}");
        }
        assert_eq!(layout.legend.len(), 3);
        for (id, (sw, _)) in layout.legend.iter().enumerate() {
            let (cx, cy) = ((sw.x0 + sw.x1) / 2, (sw.y0 + sw.y1) / 2);
            assert_eq!(r.pixel(cx, cy), Some(attractor_rgb(id)));
        }
        let bad = BasinPlot {
            cells: &[0, 3, 0, 0, 0, 0],
            ..plot.clone()
        };
        assert!(render_basins(&bad).is_err());
    }
}
