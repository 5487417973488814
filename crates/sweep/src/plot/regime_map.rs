//! Categorical heat maps over the two axes of a 2-D sweep: the regime (with the period told
//! apart) or the contact label, one flat colour per cell, with a legend.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{
    cell_edges, colour, drawing, font_px, map_axis, Category, Figure, PixelRect, PlotError, Raster,
    Target, MISSING_RGB,
};

/// Grid values: `cells[iy * x.len() + ix]` is the value at `(x[ix], y[iy])`; `None` is a cell
/// without a result. Both axes strictly increasing.
#[derive(Debug, Clone, Copy)]
pub struct CategoryGrid<'a, T> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub cells: &'a [Option<T>],
}

/// A map to draw.
#[derive(Debug, Clone)]
pub struct MapPlot<'a, T> {
    pub grid: CategoryGrid<'a, T>,
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub width: u32,
    pub height: u32,
}

impl<'a, T> MapPlot<'a, T> {
    /// A 1000×800 map with the given axis labels.
    pub fn new(grid: CategoryGrid<'a, T>, title: &str, x_label: &str, y_label: &str) -> Self {
        MapPlot {
            grid,
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            width: 1000,
            height: 800,
        }
    }
}

/// Where things landed (pixel coordinates from the top-left corner).
#[derive(Debug, Clone, PartialEq)]
pub struct MapLayout {
    pub plot_area: PixelRect,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    /// Legend entries in order: swatch rectangle and label.
    pub legend: Vec<(PixelRect, &'static str)>,
}

impl MapLayout {
    pub fn to_pixel(&self, x: f64, y: f64) -> (i32, i32) {
        self.plot_area.map(self.x_range, self.y_range, x, y)
    }
}

pub fn render_category_map<T: Category>(
    plot: &MapPlot<'_, T>,
) -> Result<(Raster, MapLayout), PlotError> {
    super::render(plot)
}

/// Write as PNG or SVG, by the extension of `path`.
pub fn write_category_map<T: Category>(
    plot: &MapPlot<'_, T>,
    path: &Path,
) -> Result<MapLayout, PlotError> {
    super::write(plot, path)
}

fn check_axis(name: &str, v: &[f64]) -> Result<(), PlotError> {
    if v.is_empty() {
        return Err(PlotError::Empty("a map axis has no values"));
    }
    if v.iter().any(|a| !a.is_finite()) || v.windows(2).any(|w| w[1] <= w[0]) {
        return Err(PlotError::InvalidData(format!(
            "map axis {name} must be finite and strictly increasing"
        )));
    }
    Ok(())
}

impl<T: Category> Figure for MapPlot<'_, T> {
    type Layout = MapLayout;

    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _target: Target,
    ) -> Result<MapLayout, PlotError> {
        let g = &self.grid;
        // Legend entries in the category order, only those present.
        let mut entries: Vec<([u8; 3], &'static str)> = T::all()
            .iter()
            .filter(|c| g.cells.contains(&Some(**c)))
            .map(|c| (c.rgb(), c.label()))
            .collect();
        if g.cells.contains(&None) {
            entries.push((MISSING_RGB, "no result"));
        }
        let cells: Vec<[u8; 3]> = g
            .cells
            .iter()
            .map(|c| c.map_or(MISSING_RGB, |c| c.rgb()))
            .collect();
        let labels: Vec<String> = entries.iter().map(|e| e.1.to_string()).collect();
        let colours: Vec<[u8; 3]> = entries.iter().map(|e| e.0).collect();
        let frame = Frame {
            width: self.width,
            height: self.height,
            title: &self.title,
            x_label: &self.x_label,
            y_label: &self.y_label,
        };
        let (plot_area, x_range, y_range, swatches) =
            draw_cells(root, &frame, g.x, g.y, &cells, &colours, &labels)?;
        Ok(MapLayout {
            plot_area,
            x_range,
            y_range,
            legend: swatches
                .into_iter()
                .zip(entries.iter().map(|e| e.1))
                .collect(),
        })
    }
}

/// The text around a map.
pub(crate) struct Frame<'a> {
    pub width: u32,
    pub height: u32,
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
}

/// A map of flat-coloured cells (`cells[iy * x.len() + ix]`) with a legend of `labels` in
/// `colours` on the right: the plotting area, the axis ranges and the legend swatches.
#[allow(clippy::type_complexity)]
pub(crate) fn draw_cells<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    frame: &Frame<'_>,
    x: &[f64],
    y: &[f64],
    cells: &[[u8; 3]],
    colours: &[[u8; 3]],
    labels: &[String],
) -> Result<(PixelRect, (f64, f64), (f64, f64), Vec<PixelRect>), PlotError> {
    check_axis("x", x)?;
    check_axis("y", y)?;
    if cells.len() != x.len() * y.len() {
        return Err(PlotError::InvalidData(format!(
            "map has {} cells for a {}×{} grid",
            cells.len(),
            x.len(),
            y.len()
        )));
    }
    let ex = cell_edges(x);
    let ey = cell_edges(y);
    let x_range = (ex[0], ex[ex.len() - 1]);
    let y_range = (ey[0], ey[ey.len() - 1]);

    let fs = font_px(frame.height, 19.0);
    let fg = RGBColor(40, 40, 40);
    let label_font = ("sans-serif", fs * 0.85).into_font().color(&fg);

    // Legend column on the right, sized to the longest label.
    let mut legend_w = 0;
    for l in labels {
        let (tw, _) = root.estimate_text_size(l, &label_font).map_err(drawing)?;
        legend_w = legend_w.max(tw as i32);
    }
    let sq = (fs * 0.9) as i32;
    let legend_w = legend_w + sq + 30;
    let (main, _) = root.split_horizontally(frame.width as i32 - legend_w);

    root.fill(&WHITE).map_err(drawing)?;
    let mut chart = ChartBuilder::on(&main)
        .caption(frame.title, ("sans-serif", fs * 1.25))
        .margin(12)
        .x_label_area_size((fs * 3.0) as i32)
        .y_label_area_size((fs * 4.6) as i32)
        .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
        .map_err(drawing)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(frame.x_label)
        .y_desc(frame.y_label)
        .label_style(("sans-serif", fs * 0.9))
        .axis_desc_style(("sans-serif", fs))
        .draw()
        .map_err(drawing)?;
    let area = PixelRect::from_area(chart.plotting_area());

    // Cells in pixel space, edges mapped once so that neighbours share borders exactly.
    let px: Vec<i32> = ex
        .iter()
        .map(|&e| map_axis(e, x_range, (area.x0, area.x1 - 1)))
        .collect();
    let py: Vec<i32> = ey
        .iter()
        .map(|&e| map_axis(e, y_range, (area.y1 - 1, area.y0)))
        .collect();
    let nx = x.len();
    for iy in 0..y.len() {
        for ix in 0..nx {
            let rgb = cells[iy * nx + ix];
            // The last column/row reaches the far edge of the plotting area.
            let x1 = if ix + 1 == nx { area.x1 } else { px[ix + 1] };
            let y0 = if iy + 1 == y.len() {
                area.y0
            } else {
                py[iy + 1]
            };
            root.draw(&Rectangle::new(
                [(px[ix], y0), (x1, py[iy] + 1)],
                colour(rgb).filled(),
            ))
            .map_err(drawing)?;
        }
    }

    let mut legend = Vec::with_capacity(labels.len());
    let lx = frame.width as i32 - legend_w + 8;
    let mut ly = area.y0;
    for (rgb, label) in colours.iter().zip(labels) {
        let sw = PixelRect {
            x0: lx,
            y0: ly,
            x1: lx + sq,
            y1: ly + sq,
        };
        root.draw(&Rectangle::new(
            [(sw.x0, sw.y0), (sw.x1, sw.y1)],
            colour(*rgb).filled(),
        ))
        .map_err(drawing)?;
        root.draw(&Text::new(
            label.as_str(),
            (lx + sq + 6, ly),
            label_font.clone(),
        ))
        .map_err(drawing)?;
        legend.push(sw);
        ly += sq + 10;
    }
    Ok((area, x_range, y_range, legend))
}
