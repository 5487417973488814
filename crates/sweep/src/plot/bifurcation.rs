//! The bifurcation diagram: Poincaré x_n against the swept parameter, coloured by regime, with
//! one regime strip per sweep direction under the x axis.
//!
//! Up-sweep points are small filled squares, down-sweep points diagonal crosses, so that the two
//! branches of a hysteresis loop can be told apart where they differ. Markers are translucent:
//! a period-1 column (all points on one pixel) saturates, a chaotic band shows its density.

use std::collections::HashMap;
use std::path::Path;

use gearsweep_solver::report::Regime;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::{
    cell_edges, colour, drawing, finite_range, font_px, map_axis, padded, Category, Figure,
    PixelRect, PlotError, Raster, RegimeClass, Target,
};

/// The direction of a continuation sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Branch {
    Up,
    Down,
}

impl Branch {
    pub fn label(self) -> &'static str {
        match self {
            Branch::Up => "up",
            Branch::Down => "down",
        }
    }
}

/// One operating point of the sweep: its parameter value and its recorded Poincaré x_n.
#[derive(Debug, Clone, Copy)]
pub struct BifurcationColumn<'a> {
    pub param: f64,
    pub branch: Branch,
    pub regime: Regime,
    /// Period in forcing periods, when periodic.
    pub period: Option<u32>,
    /// The x_n components of the recorded Poincaré points.
    pub xn: &'a [f64],
}

impl BifurcationColumn<'_> {
    pub fn class(&self) -> RegimeClass {
        RegimeClass::classify(self.regime, self.period)
    }
}

/// A continued branch of periodic orbits to draw over the diagram: one curve per point of the
/// orbit's section (a period-p orbit has p), solid where stable, dashed where unstable.
#[derive(Debug, Clone, PartialEq)]
pub struct OrbitCurve {
    pub period: usize,
    /// Along the branch: (parameter, the plotted state at each of the `period` section points,
    /// stable).
    pub points: Vec<(f64, Vec<f64>, bool)>,
}

/// A located bifurcation to mark: its type (`fold`, `period-doubling`, `neimark-sacker`,
/// `grazing`, `branch-point`), parameter and the plotted state there.
#[derive(Debug, Clone, PartialEq)]
pub struct BifurcationMark {
    pub kind: String,
    pub param: f64,
    pub value: f64,
}

/// A bifurcation diagram to draw.
#[derive(Debug, Clone)]
pub struct BifurcationPlot<'a> {
    pub columns: &'a [BifurcationColumn<'a>],
    /// Continued branches drawn over the points (`mode = "orbits"`); empty: none.
    pub curves: &'a [OrbitCurve],
    /// Located bifurcations marked on them.
    pub marks: &'a [BifurcationMark],
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Half backlash b: dashed lines at x_n = ±b mark where the teeth separate.
    pub backlash: Option<f64>,
    /// The plotted state's name, for the label of those lines (`x_n`).
    pub state: String,
    pub width: u32,
    pub height: u32,
}

impl<'a> BifurcationPlot<'a> {
    /// A 1200×800 diagram over the mesh frequency with the default labels.
    pub fn new(columns: &'a [BifurcationColumn<'a>]) -> Self {
        BifurcationPlot {
            columns,
            curves: &[],
            marks: &[],
            title: "Bifurcation diagram".to_string(),
            x_label: "ω_h (mesh frequency / ω_n)".to_string(),
            y_label: "x_n at τ = kT (units of b_m)".to_string(),
            backlash: None,
            state: "x_n".to_string(),
            width: 1200,
            height: 800,
        }
    }
}

/// Where things landed in the picture (pixel coordinates from the top-left corner).
#[derive(Debug, Clone, PartialEq)]
pub struct BifurcationLayout {
    /// The plotting area of the diagram; see [`PixelRect`] for the mapping.
    pub plot_area: PixelRect,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    /// One regime strip per branch present, top to bottom, spanning `plot_area`'s columns.
    pub strips: Vec<(Branch, PixelRect)>,
    /// Opacity of the markers and their half-size in pixels (a marker covers
    /// `2·marker_radius + 1` pixels across).
    pub marker_alpha: f64,
    pub marker_radius: i32,
    /// Markers drawn, and Poincaré values left out (non-finite, or of unbounded points).
    pub points_drawn: usize,
    pub points_skipped: usize,
}

impl BifurcationLayout {
    /// The pixel where the point (param, x_n) is drawn.
    pub fn to_pixel(&self, param: f64, xn: f64) -> (i32, i32) {
        self.plot_area.map(self.x_range, self.y_range, param, xn)
    }
}

/// Render into memory (for tests and for embedding).
pub fn render_bifurcation(
    plot: &BifurcationPlot<'_>,
) -> Result<(Raster, BifurcationLayout), PlotError> {
    super::render(plot)
}

/// Write as PNG or SVG, by the extension of `path`.
pub fn write_bifurcation(
    plot: &BifurcationPlot<'_>,
    path: &Path,
) -> Result<BifurcationLayout, PlotError> {
    super::write(plot, path)
}

/// Marker opacity and half-size for a diagram of `n` points: bigger and bolder when sparse.
fn marker_style(n: usize) -> (f64, i32) {
    match n {
        0..=5_000 => (0.75, 2),
        5_001..=50_000 => (0.5, 1),
        _ => (0.35, 1),
    }
}

/// Columns of one branch sorted by parameter (a repeated parameter keeps the last column).
fn branch_columns<'c>(
    columns: &'c [BifurcationColumn<'c>],
    branch: Branch,
) -> Vec<&'c BifurcationColumn<'c>> {
    let mut v: Vec<&BifurcationColumn> = columns.iter().filter(|c| c.branch == branch).collect();
    v.sort_by(|a, b| a.param.total_cmp(&b.param));
    let mut out: Vec<&BifurcationColumn> = Vec::with_capacity(v.len());
    for c in v {
        match out.last_mut() {
            Some(last) if last.param == c.param => *last = c,
            _ => out.push(c),
        }
    }
    out
}

impl Figure for BifurcationPlot<'_> {
    type Layout = BifurcationLayout;

    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        target: Target,
    ) -> Result<BifurcationLayout, PlotError> {
        let cols = self.columns;
        if cols.is_empty() {
            return Err(PlotError::Empty("the bifurcation diagram has no columns"));
        }
        if let Some(c) = cols.iter().find(|c| !c.param.is_finite()) {
            return Err(PlotError::InvalidData(format!(
                "non-finite swept parameter {}",
                c.param
            )));
        }
        let branches: Vec<Branch> = [Branch::Up, Branch::Down]
            .into_iter()
            .filter(|b| cols.iter().any(|c| c.branch == *b))
            .collect();

        // x range: every column owns the interval nearest to it, so strip shares equal
        // parameter shares.
        let mut params: Vec<f64> = cols.iter().map(|c| c.param).collect();
        params.sort_by(f64::total_cmp);
        params.dedup();
        let edges = cell_edges(&params);
        let x_range = (edges[0], edges[edges.len() - 1]);

        let plotted = |c: &&BifurcationColumn| c.regime != Regime::Unbounded;
        let curve_values = self
            .curves
            .iter()
            .flat_map(|c| c.points.iter().flat_map(|p| p.1.iter()));
        let yr = finite_range(
            cols.iter()
                .filter(plotted)
                .flat_map(|c| c.xn.iter())
                .chain(curve_values),
        );
        let (mut ylo, mut yhi) = yr.unwrap_or((-1.0, 1.0));
        if let Some(b) = self.backlash.filter(|b| b.is_finite()) {
            ylo = ylo.min(-b.abs());
            yhi = yhi.max(b.abs());
        }
        let y_range = padded(ylo, yhi, 0.04);

        let (w, h) = (self.width as i32, self.height as i32);
        let fs = font_px(self.height, 19.0);
        let fg = RGBColor(40, 40, 40);
        let label_font = ("sans-serif", fs * 0.8).into_font().color(&fg);
        let lane_h = (fs * 0.9).round() as i32;
        let lane_gap = 3;
        let y_label_w = (fs * 4.6) as i32;

        // Legend entries (regime colours present, then the branch markers), laid out in as
        // many rows as the width needs; measured first so that the bottom band fits them.
        let mut present: Vec<RegimeClass> = cols.iter().map(|c| c.class()).collect();
        present.sort();
        present.dedup();
        let sq = (fs * 0.8) as i32;
        let mut items: Vec<(LegendMark, &'static str, i32)> = Vec::new();
        for cl in present {
            items.push((LegendMark::Swatch(cl), cl.label(), 0));
        }
        if branches.len() > 1 {
            items.push((LegendMark::Up, "up-sweep", 0));
            items.push((LegendMark::Down, "down-sweep", 0));
        }
        if !self.curves.is_empty() {
            items.push((LegendMark::Line(false), "stable orbit", 0));
            items.push((LegendMark::Line(true), "unstable orbit", 0));
        }
        let mut kinds: Vec<&str> = self.marks.iter().map(|m| m.kind.as_str()).collect();
        kinds.sort_by_key(|k| mark_order(k));
        kinds.dedup();
        for k in kinds {
            items.push((LegendMark::Bifurcation(mark_order(k)), mark_label(k), 0));
        }
        for item in &mut items {
            let (tw, _) = root
                .estimate_text_size(item.1, &label_font)
                .map_err(drawing)?;
            item.2 = sq + 6 + tw as i32 + 18;
        }
        let legend_x0 = y_label_w + 12;
        let legend_x1 = w - 12;
        let mut rows = 1;
        let mut x = legend_x0;
        for item in &items {
            if x + item.2 > legend_x1 && x > legend_x0 {
                rows += 1;
                x = legend_x0;
            }
            x += item.2;
        }
        let row_h = (fs * 1.3).round() as i32;
        let legend_h = rows * row_h + 8;
        let bottom_h = branches.len() as i32 * (lane_h + lane_gap) + legend_h + 8;
        let (upper, _) = root.split_vertically(h - bottom_h);

        root.fill(&WHITE).map_err(drawing)?;
        let mut chart = ChartBuilder::on(&upper)
            .caption(&self.title, ("sans-serif", fs * 1.25))
            .margin(12)
            .x_label_area_size((fs * 3.0) as i32)
            .y_label_area_size(y_label_w)
            .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
            .map_err(drawing)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(("sans-serif", fs * 0.9))
            .axis_desc_style(("sans-serif", fs))
            .light_line_style(RGBColor(238, 238, 238))
            .bold_line_style(RGBColor(215, 215, 215))
            .draw()
            .map_err(drawing)?;
        let area = PixelRect::from_area(chart.plotting_area());

        if let Some(b) = self.backlash.filter(|b| b.is_finite() && *b != 0.0) {
            for yb in [b.abs(), -b.abs()] {
                let style = ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(1);
                chart
                    .draw_series(std::iter::once(DashedPathElement::new(
                        vec![(x_range.0, yb), (x_range.1, yb)],
                        6,
                        4,
                        style,
                    )))
                    .map_err(drawing)?;
            }
            let (px, py) = area.map(x_range, y_range, x_range.1, b.abs());
            root.draw(&Text::new(
                format!("{} = ±b", self.state),
                (px - (fs * 5.0) as i32, py - (fs * 1.1) as i32),
                ("sans-serif", fs * 0.8)
                    .into_font()
                    .color(&RGBColor(90, 90, 90)),
            ))
            .map_err(drawing)?;
        }

        // Markers, drawn in pixel space on the root so that plotters' per-element overhead
        // stays small; the mapping is plotters' own (PixelRect::map).
        let total: usize = cols.iter().filter(plotted).map(|c| c.xn.len()).sum();
        let (alpha, r) = marker_style(total);
        let mut drawn = 0usize;
        let mut skipped = 0usize;
        // Vector output: markers falling into the same marker-sized cell merge into one, with
        // the opacity that `count` stacked markers would have had, 1 − (1 − α)^count. This
        // keeps a 64,000-point SVG at a few thousand shapes at the price of ≤ r pixels snap.
        let cell = 2 * r + 1;
        let mut merged: Vec<((i32, i32, RegimeClass, Branch), u32)> = Vec::new();
        let mut index: HashMap<(i32, i32, RegimeClass, Branch), usize> = HashMap::new();
        for c in cols {
            if c.regime == Regime::Unbounded {
                skipped += c.xn.len();
                continue;
            }
            let col = colour(c.class().rgb()).mix(alpha);
            for &x in c.xn {
                if !x.is_finite() {
                    skipped += 1;
                    continue;
                }
                let (px, py) = area.map(x_range, y_range, c.param, x);
                drawn += 1;
                if target == Target::Vector {
                    let key = (
                        px.div_euclid(cell) * cell + r,
                        py.div_euclid(cell) * cell + r,
                        c.class(),
                        c.branch,
                    );
                    let next = merged.len();
                    let i = *index.entry(key).or_insert(next);
                    if i == next {
                        merged.push((key, 0));
                    }
                    merged[i].1 += 1;
                    continue;
                }
                draw_marker(root, (px, py), r, c.branch, col, target)?;
            }
        }
        for ((px, py, class, branch), count) in merged {
            let a = 1.0 - (1.0 - alpha).powi(count.min(1000) as i32);
            draw_marker(
                root,
                (px, py),
                r,
                branch,
                colour(class.rgb()).mix(a),
                target,
            )?;
        }

        // Continued branches over the points, then the bifurcations on them.
        let inside = |x: f64| x >= x_range.0 && x <= x_range.1;
        for curve in self.curves {
            for k in 0..curve.period {
                for w in curve.points.windows(2) {
                    let (a, b) = (&w[0], &w[1]);
                    let (ya, yb) = (a.1.get(k).copied(), b.1.get(k).copied());
                    let (Some(ya), Some(yb)) = (ya, yb) else {
                        continue;
                    };
                    if !(ya.is_finite() && yb.is_finite() && inside(a.0) && inside(b.0)) {
                        continue;
                    }
                    let stable = a.2 && b.2;
                    let style = ShapeStyle::from(&RGBColor(20, 20, 20)).stroke_width(2);
                    let line = vec![(a.0, ya), (b.0, yb)];
                    if stable {
                        chart
                            .draw_series(std::iter::once(PathElement::new(line, style)))
                            .map_err(drawing)?;
                    } else {
                        let thin = ShapeStyle::from(&RGBColor(20, 20, 20)).stroke_width(1);
                        chart
                            .draw_series(std::iter::once(DashedPathElement::new(line, 4, 3, thin)))
                            .map_err(drawing)?;
                    }
                }
            }
        }
        for m in self
            .marks
            .iter()
            .filter(|m| m.value.is_finite() && inside(m.param))
        {
            let (px, py) = area.map(x_range, y_range, m.param, m.value);
            draw_bifurcation_mark(root, (px, py), mark_order(&m.kind), (fs * 0.45) as i32)?;
        }

        // Regime strips: one lane per branch, cells between midpoints of neighbouring params.
        let mut strips = Vec::new();
        let mut y = h - bottom_h + 4;
        for &b in &branches {
            let bc = branch_columns(cols, b);
            let p: Vec<f64> = bc.iter().map(|c| c.param).collect();
            let e = cell_edges(&p);
            let lane = PixelRect {
                x0: area.x0,
                y0: y,
                x1: area.x1,
                y1: y + lane_h,
            };
            for (i, c) in bc.iter().enumerate() {
                let a = map_axis(e[i], x_range, (area.x0, area.x1 - 1));
                // The last cell reaches the far edge (the mapping puts its edge on the last
                // pixel column, and rectangles exclude their right edge).
                let z = if i + 1 == bc.len() {
                    area.x1
                } else {
                    map_axis(e[i + 1], x_range, (area.x0, area.x1 - 1))
                };
                let (a, z) = (a.max(area.x0), z.min(area.x1));
                root.draw(&Rectangle::new(
                    [(a, lane.y0), (z, lane.y1)],
                    colour(c.class().rgb()).filled(),
                ))
                .map_err(drawing)?;
            }
            let name = if branches.len() == 1 {
                "regime"
            } else {
                b.label()
            };
            let (tw, _) = root
                .estimate_text_size(name, &label_font)
                .map_err(drawing)?;
            root.draw(&Text::new(
                name,
                (lane.x0 - tw as i32 - 8, lane.y0 + (lane_h - fs as i32) / 2),
                label_font.clone(),
            ))
            .map_err(drawing)?;
            strips.push((b, lane));
            y += lane_h + lane_gap;
        }

        // Legend rows.
        let mut x = legend_x0;
        let mut ly = y + 6;
        for (mark, label, width) in items {
            if x + width > legend_x1 && x > legend_x0 {
                x = legend_x0;
                ly += row_h;
            }
            let mid = ly + sq / 2;
            match mark {
                LegendMark::Swatch(cl) => root
                    .draw(&Rectangle::new(
                        [(x, ly), (x + sq, ly + sq)],
                        colour(cl.rgb()).filled(),
                    ))
                    .map_err(drawing)?,
                LegendMark::Up => root
                    .draw(&Rectangle::new(
                        [(x + sq / 2 - 2, mid - 2), (x + sq / 2 + 3, mid + 3)],
                        fg.filled(),
                    ))
                    .map_err(drawing)?,
                LegendMark::Down => draw_cross(root, (x + sq / 2, mid), 3, fg.to_rgba(), target)?,
                LegendMark::Line(dashed) => {
                    let line = vec![(x, mid), (x + sq, mid)];
                    if dashed {
                        root.draw(&DashedPathElement::new(
                            line,
                            4,
                            3,
                            ShapeStyle::from(&fg).stroke_width(1),
                        ))
                        .map_err(drawing)?
                    } else {
                        root.draw(&PathElement::new(
                            line,
                            ShapeStyle::from(&fg).stroke_width(2),
                        ))
                        .map_err(drawing)?
                    }
                }
                LegendMark::Bifurcation(k) => {
                    draw_bifurcation_mark(root, (x + sq / 2, mid), k, sq / 2)?
                }
            }
            root.draw(&Text::new(label, (x + sq + 6, ly), label_font.clone()))
                .map_err(drawing)?;
            x += width;
        }

        Ok(BifurcationLayout {
            plot_area: area,
            x_range,
            y_range,
            strips,
            marker_alpha: alpha,
            marker_radius: r,
            points_drawn: drawn,
            points_skipped: skipped,
        })
    }
}

#[derive(Clone, Copy)]
enum LegendMark {
    Swatch(RegimeClass),
    Up,
    Down,
    /// A continued branch: solid (stable) or dashed (unstable).
    Line(bool),
    /// A bifurcation type, by [`mark_order`].
    Bifurcation(usize),
}

/// Legend order and shape index of a bifurcation type.
fn mark_order(kind: &str) -> usize {
    match kind {
        "fold" => 0,
        "period-doubling" => 1,
        "neimark-sacker" => 2,
        "grazing" => 3,
        _ => 4,
    }
}

fn mark_label(kind: &str) -> &'static str {
    [
        "fold",
        "period doubling",
        "Neimark–Sacker",
        "grazing",
        "branch point",
    ][mark_order(kind)]
}

/// A bifurcation's mark: fold a red triangle, period doubling a blue square, Neimark–Sacker a
/// green diamond, grazing an orange circle, branch point a grey circle; outlined in black.
fn draw_bifurcation_mark<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    kind: usize,
    r: i32,
) -> Result<(), PlotError> {
    let r = r.max(4);
    let fill = [
        RGBColor(214, 39, 40),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(127, 127, 127),
    ][kind.min(4)];
    let outline = ShapeStyle::from(&BLACK).stroke_width(1);
    let shape: Vec<(i32, i32)> = match kind {
        0 => vec![(x, y - r), (x + r, y + r), (x - r, y + r)],
        1 => vec![
            (x - r, y - r),
            (x + r, y - r),
            (x + r, y + r),
            (x - r, y + r),
        ],
        2 => vec![(x, y - r), (x + r, y), (x, y + r), (x - r, y)],
        _ => {
            root.draw(&Circle::new((x, y), r, fill.filled()))
                .map_err(drawing)?;
            root.draw(&Circle::new((x, y), r, outline))
                .map_err(drawing)?;
            return Ok(());
        }
    };
    root.draw(&Polygon::new(shape.clone(), fill.filled()))
        .map_err(drawing)?;
    let mut closed = shape.clone();
    closed.push(shape[0]);
    root.draw(&PathElement::new(closed, outline))
        .map_err(drawing)?;
    Ok(())
}

/// One marker: a filled square for the up-sweep, a diagonal cross for the down-sweep.
fn draw_marker<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (px, py): (i32, i32),
    r: i32,
    branch: Branch,
    col: RGBAColor,
    target: Target,
) -> Result<(), PlotError> {
    match branch {
        Branch::Up => root
            .draw(&Rectangle::new(
                [(px - r, py - r), (px + r + 1, py + r + 1)],
                col.filled(),
            ))
            .map_err(drawing),
        Branch::Down => draw_cross(root, (px, py), r + 1, col, target),
    }
}

/// A diagonal cross of half-size `arm`, pixel by pixel in rasters (each pixel blended once,
/// so the centre is not darker than the arms), as two strokes in vector output.
fn draw_cross<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (px, py): (i32, i32),
    arm: i32,
    col: RGBAColor,
    target: Target,
) -> Result<(), PlotError> {
    match target {
        Target::Raster => {
            for k in -arm..=arm {
                root.draw(&Rectangle::new(
                    [(px + k, py + k), (px + k + 1, py + k + 1)],
                    col.filled(),
                ))
                .map_err(drawing)?;
                if k != 0 {
                    root.draw(&Rectangle::new(
                        [(px + k, py - k), (px + k + 1, py - k + 1)],
                        col.filled(),
                    ))
                    .map_err(drawing)?;
                }
            }
        }
        Target::Vector => {
            for s in [1, -1] {
                root.draw(&PathElement::new(
                    vec![(px - arm, py - s * arm), (px + arm, py + s * arm)],
                    col.stroke_width(1),
                ))
                .map_err(drawing)?;
            }
        }
    }
    Ok(())
}
