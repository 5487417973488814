//! The paper's figures for one operating point: time histories of x_n, ẋ_n, ẍ_n against τ,
//! the phase plane (x_n, ẋ_n), the Poincaré map and the amplitude spectrum over frequency in
//! units of ω_h (Figures 4, 6–9); and the six support displacements against τ (Figure 5).

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::{
    colour, drawing, finite_range, font_px, padded, Category, Figure, PixelRect, PlotError, Raster,
    RegimeClass, Target,
};

/// The recorded signals of one operating point.
#[derive(Debug, Clone, Copy)]
pub struct PointSeries<'a> {
    /// Dimensionless time τ of the samples.
    pub t: &'a [f64],
    pub xn: &'a [f64],
    pub vn: &'a [f64],
    pub an: &'a [f64],
    /// Poincaré points (x_n, ẋ_n at τ = kT).
    pub poincare_xn: &'a [f64],
    pub poincare_vn: &'a [f64],
    /// Spectrum of x_n: frequencies in units of ω_h, single-sided amplitudes.
    pub freq: &'a [f64],
    pub amp: &'a [f64],
}

/// The six-panel point figure.
#[derive(Debug, Clone)]
pub struct PointFigure<'a> {
    pub data: PointSeries<'a>,
    pub title: String,
    /// Colours the Poincaré points (and is named in no label: put it in the title).
    pub regime: Option<RegimeClass>,
    /// Half backlash b: dashed lines at x_n = ±b.
    pub backlash: Option<f64>,
    /// Names of the displacement, its velocity and its acceleration (default `x_n`, `ẋ_n`,
    /// `ẍ_n`), and of the forcing frequency the spectrum is scaled by (default `ω_h`).
    pub names: PointNames,
    pub width: u32,
    pub height: u32,
}

/// What a [`PointFigure`]'s axes call the plotted signals: a model's own state names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointNames {
    pub displacement: String,
    pub velocity: String,
    pub acceleration: String,
    pub frequency: String,
    /// The time axis.
    pub time: String,
}

/// The bevel pair's time axis.
const BEVEL_TIME: &str = "τ (dimensionless time ω_n t)";

impl Default for PointNames {
    fn default() -> Self {
        PointNames {
            displacement: "x_n".into(),
            velocity: "ẋ_n".into(),
            acceleration: "ẍ_n".into(),
            frequency: "ω_h".into(),
            time: BEVEL_TIME.into(),
        }
    }
}

impl PointNames {
    /// A displacement `x` and its velocity `v` by their state names, the acceleration as
    /// d`v`/dτ, the spectrum in units of the forcing frequency `frequency`, time as τ.
    pub fn of_states(x: &str, v: &str, frequency: &str) -> Self {
        PointNames {
            displacement: x.into(),
            velocity: v.into(),
            acceleration: format!("d{v}/dτ"),
            frequency: frequency.into(),
            time: "τ".into(),
        }
    }
}

impl<'a> PointFigure<'a> {
    pub fn new(data: PointSeries<'a>, title: &str) -> Self {
        PointFigure {
            data,
            title: title.to_string(),
            regime: None,
            backlash: None,
            names: PointNames::default(),
            width: 1500,
            height: 900,
        }
    }
}

/// The support displacements x_p, y_p, z_p (pinion) and x_g, y_g, z_g (gear) against τ.
#[derive(Debug, Clone)]
pub struct SupportFigure<'a> {
    pub t: &'a [f64],
    /// In state order: x_p, y_p, z_p, x_g, y_g, z_g.
    pub supports: [&'a [f64]; 6],
    pub title: String,
    pub width: u32,
    pub height: u32,
}

impl<'a> SupportFigure<'a> {
    pub fn new(t: &'a [f64], supports: [&'a [f64]; 6], title: &str) -> Self {
        SupportFigure {
            t,
            supports,
            title: title.to_string(),
            width: 1400,
            height: 1000,
        }
    }
}

/// One panel of a figure: its name and its plotting area (see [`PixelRect`] for the mapping).
#[derive(Debug, Clone, PartialEq)]
pub struct PanelLayout {
    pub name: &'static str,
    pub plot_area: PixelRect,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
}

impl PanelLayout {
    pub fn to_pixel(&self, x: f64, y: f64) -> (i32, i32) {
        self.plot_area.map(self.x_range, self.y_range, x, y)
    }
}

pub fn render_point_figure(fig: &PointFigure<'_>) -> Result<(Raster, Vec<PanelLayout>), PlotError> {
    super::render(fig)
}

/// Write as PNG or SVG, by the extension of `path`.
pub fn write_point_figure(
    fig: &PointFigure<'_>,
    path: &Path,
) -> Result<Vec<PanelLayout>, PlotError> {
    super::write(fig, path)
}

pub fn render_support_figure(
    fig: &SupportFigure<'_>,
) -> Result<(Raster, Vec<PanelLayout>), PlotError> {
    super::render(fig)
}

/// Write as PNG or SVG, by the extension of `path`.
pub fn write_support_figure(
    fig: &SupportFigure<'_>,
    path: &Path,
) -> Result<Vec<PanelLayout>, PlotError> {
    super::write(fig, path)
}

const LINE: RGBColor = RGBColor(0, 70, 140);
const GUIDE: RGBColor = RGBColor(130, 130, 130);
/// Phase-plane lines beyond this many samples keep only the most recent ones (the settled
/// motion), so that SVG output stays small.
const MAX_PHASE_SAMPLES: usize = 20_000;

fn same_len(what: &str, a: usize, b: usize) -> Result<(), PlotError> {
    if a != b {
        return Err(PlotError::InvalidData(format!(
            "{what}: lengths {a} and {b} differ"
        )));
    }
    Ok(())
}

/// Pairs (x, y) reduced to at most ~4 per pixel column: in each column the first, minimum,
/// maximum and last sample, in time order, so that a line through them keeps the envelope.
fn envelope(x: &[f64], y: &[f64], xr: (f64, f64), columns: usize) -> Vec<(f64, f64)> {
    let pts = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite());
    if x.len() <= 4 * columns.max(1) {
        return pts.map(|(a, b)| (*a, *b)).collect();
    }
    let scale = columns as f64 / (xr.1 - xr.0);
    let mut out = Vec::with_capacity(4 * columns + 4);
    let mut bucket: Vec<(f64, f64)> = Vec::new();
    let mut current = i64::MIN;
    let flush = |bucket: &mut Vec<(f64, f64)>, out: &mut Vec<(f64, f64)>| {
        if bucket.is_empty() {
            return;
        }
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in bucket.iter().enumerate() {
            if p.1 < bucket[lo].1 {
                lo = i;
            }
            if p.1 > bucket[hi].1 {
                hi = i;
            }
        }
        let mut keep = [0, lo.min(hi), lo.max(hi), bucket.len() - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for k in keep {
            if k != last {
                out.push(bucket[k]);
                last = k;
            }
        }
        bucket.clear();
    };
    for (a, b) in pts {
        let col = ((a - xr.0) * scale).floor() as i64;
        if col != current {
            flush(&mut bucket, &mut out);
            current = col;
        }
        bucket.push((*a, *b));
    }
    flush(&mut bucket, &mut out);
    out
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A framed panel with a caption and axis descriptions.
pub(super) fn panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x_desc: &str,
    y_desc: &str,
    xr: (f64, f64),
    yr: (f64, f64),
    fs: f64,
) -> Result<Chart<'a, DB>, PlotError> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", fs * 1.05))
        .margin(8)
        .x_label_area_size((fs * 2.7) as i32)
        .y_label_area_size((fs * 4.4) as i32)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(drawing)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(6)
        .y_labels(6)
        .label_style(("sans-serif", fs * 0.8))
        .axis_desc_style(("sans-serif", fs * 0.9))
        .light_line_style(RGBColor(245, 245, 245))
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .map_err(drawing)?;
    Ok(chart)
}

pub(super) fn layout_of<DB: DrawingBackend>(
    name: &'static str,
    chart: &Chart<'_, DB>,
    xr: (f64, f64),
    yr: (f64, f64),
) -> PanelLayout {
    PanelLayout {
        name,
        plot_area: PixelRect::from_area(chart.plotting_area()),
        x_range: xr,
        y_range: yr,
    }
}

fn range_of(v: &[f64]) -> (f64, f64) {
    let (lo, hi) = finite_range(v).unwrap_or((-1.0, 1.0));
    padded(lo, hi, 0.05)
}

fn with_backlash(r: (f64, f64), b: Option<f64>) -> (f64, f64) {
    match b.filter(|b| b.is_finite() && *b != 0.0) {
        Some(b) => {
            let lo = r.0.min(-1.05 * b.abs());
            let hi = r.1.max(1.05 * b.abs());
            (lo, hi)
        }
        None => r,
    }
}

fn dashed<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    a: (f64, f64),
    b: (f64, f64),
) -> Result<(), PlotError> {
    chart
        .draw_series(std::iter::once(DashedPathElement::new(
            vec![a, b],
            5,
            4,
            ShapeStyle::from(&GUIDE).stroke_width(1),
        )))
        .map_err(drawing)?;
    Ok(())
}

/// The figure title across the top; returns the area below it.
pub(super) fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    fs: f64,
) -> Result<DrawingArea<DB, Shift>, PlotError> {
    root.fill(&WHITE).map_err(drawing)?;
    let inner = root.margin(8, 0, 0, 0);
    inner
        .titled(title, ("sans-serif", fs * 1.3))
        .map_err(drawing)
}

/// A time-history panel of one signal.
#[allow(clippy::too_many_arguments)]
fn time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    name: &'static str,
    caption: &str,
    (t_desc, y_desc): (&str, &str),
    t: &[f64],
    y: &[f64],
    backlash: Option<f64>,
    fs: f64,
) -> Result<PanelLayout, PlotError> {
    let xr = finite_range(t).unwrap_or((0.0, 1.0));
    let xr = if xr.1 > xr.0 {
        xr
    } else {
        padded(xr.0, xr.1, 0.05)
    };
    let yr = with_backlash(range_of(y), backlash);
    let mut chart = panel(area, caption, t_desc, y_desc, xr, yr, fs)?;
    if let Some(b) = backlash.filter(|b| b.is_finite() && *b != 0.0) {
        for yb in [b.abs(), -b.abs()] {
            dashed(&mut chart, (xr.0, yb), (xr.1, yb))?;
        }
    }
    let columns = PixelRect::from_area(chart.plotting_area()).width().max(1) as usize;
    chart
        .draw_series(LineSeries::new(envelope(t, y, xr, columns), &LINE))
        .map_err(drawing)?;
    Ok(layout_of(name, &chart, xr, yr))
}

impl Figure for PointFigure<'_> {
    type Layout = Vec<PanelLayout>;

    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _target: Target,
    ) -> Result<Vec<PanelLayout>, PlotError> {
        let d = &self.data;
        if d.t.len() < 2 {
            return Err(PlotError::Empty(
                "the point figure needs at least 2 samples",
            ));
        }
        same_len("x_n against τ", d.t.len(), d.xn.len())?;
        same_len("ẋ_n against τ", d.t.len(), d.vn.len())?;
        same_len("ẍ_n against τ", d.t.len(), d.an.len())?;
        same_len(
            "Poincaré x_n and ẋ_n",
            d.poincare_xn.len(),
            d.poincare_vn.len(),
        )?;
        same_len(
            "spectrum frequencies and amplitudes",
            d.freq.len(),
            d.amp.len(),
        )?;

        let fs = font_px(self.height, 17.0);
        let body = titled(root, &self.title, fs)?;
        let cells = body.split_evenly((2, 3));
        let b = self.backlash;
        let n = &self.names;
        let (x, v) = (n.displacement.as_str(), n.velocity.as_str());
        let mut out = Vec::with_capacity(6);

        out.push(time_panel(
            &cells[0],
            "xn",
            "(a) displacement",
            (&n.time, x),
            d.t,
            d.xn,
            b,
            fs,
        )?);
        out.push(time_panel(
            &cells[1],
            "vn",
            "(b) velocity",
            (&n.time, v),
            d.t,
            d.vn,
            None,
            fs,
        )?);
        out.push(time_panel(
            &cells[2],
            "an",
            "(c) acceleration",
            (&n.time, &n.acceleration),
            d.t,
            d.an,
            None,
            fs,
        )?);

        // Phase plane: the most recent samples, as a line.
        let start = d.t.len().saturating_sub(MAX_PHASE_SAMPLES);
        let (px, pv) = (&d.xn[start..], &d.vn[start..]);
        let xr = with_backlash(range_of(px), b);
        let vr = range_of(pv);
        let mut chart = panel(&cells[3], "(d) phase plane", x, v, xr, vr, fs)?;
        if let Some(b) = b.filter(|b| b.is_finite() && *b != 0.0) {
            for xb in [b.abs(), -b.abs()] {
                dashed(&mut chart, (xb, vr.0), (xb, vr.1))?;
            }
        }
        let pts = px
            .iter()
            .zip(pv)
            .filter(|(a, c)| a.is_finite() && c.is_finite())
            .map(|(a, c)| (*a, *c));
        chart
            .draw_series(LineSeries::new(pts, &LINE))
            .map_err(drawing)?;
        out.push(layout_of("phase", &chart, xr, vr));

        // Poincaré map, on the phase-plane scale extended to cover the section points.
        let xr2 = {
            let r = finite_range(d.poincare_xn.iter().chain(px)).unwrap_or((-1.0, 1.0));
            with_backlash(padded(r.0, r.1, 0.05), b)
        };
        let vr2 = {
            let r = finite_range(d.poincare_vn.iter().chain(pv)).unwrap_or((-1.0, 1.0));
            padded(r.0, r.1, 0.05)
        };
        let mut chart = panel(&cells[4], "(e) Poincaré map, τ = kT", x, v, xr2, vr2, fs)?;
        let dot = colour(self.regime.map_or([200, 30, 30], |c| c.rgb()));
        let radius = if d.poincare_xn.len() > 2000 { 1 } else { 3 };
        chart
            .draw_series(
                d.poincare_xn
                    .iter()
                    .zip(d.poincare_vn)
                    .filter(|(a, c)| a.is_finite() && c.is_finite())
                    .map(|(a, c)| Circle::new((*a, *c), radius, dot.filled())),
            )
            .map_err(drawing)?;
        out.push(layout_of("poincare", &chart, xr2, vr2));

        // Amplitude spectrum over frequency in units of the forcing frequency.
        let fr = {
            let r = finite_range(d.freq).unwrap_or((0.0, 1.0));
            (r.0.min(0.0), if r.1 > r.0.min(0.0) { r.1 } else { 1.0 })
        };
        let ar = {
            let top = finite_range(d.amp).map_or(1.0, |r| r.1);
            (0.0, if top > 0.0 { 1.05 * top } else { 1.0 })
        };
        let (title, axis) = (
            format!("(f) amplitude spectrum of {x}"),
            format!("frequency / {}", n.frequency),
        );
        let mut chart = panel(&cells[5], &title, &axis, &format!("|{x}|"), fr, ar, fs)?;
        let columns = PixelRect::from_area(chart.plotting_area()).width().max(1) as usize;
        chart
            .draw_series(LineSeries::new(envelope(d.freq, d.amp, fr, columns), &LINE))
            .map_err(drawing)?;
        out.push(layout_of("spectrum", &chart, fr, ar));
        Ok(out)
    }
}

impl Figure for SupportFigure<'_> {
    type Layout = Vec<PanelLayout>;

    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _target: Target,
    ) -> Result<Vec<PanelLayout>, PlotError> {
        if self.t.len() < 2 {
            return Err(PlotError::Empty(
                "the support figure needs at least 2 samples",
            ));
        }
        const NAMES: [(&str, &str, &str); 6] = [
            ("xp", "pinion, x", "x_p"),
            ("yp", "pinion, y", "y_p"),
            ("zp", "pinion, z", "z_p"),
            ("xg", "gear, x", "x_g"),
            ("yg", "gear, y", "y_g"),
            ("zg", "gear, z", "z_g"),
        ];
        for (s, (_, _, sym)) in self.supports.iter().zip(NAMES) {
            same_len(sym, self.t.len(), s.len())?;
        }
        let fs = font_px(self.height, 17.0);
        let body = titled(root, &self.title, fs)?;
        // Pinion in the left column, gear in the right, x/y/z down the rows.
        let cells = body.split_evenly((3, 2));
        let mut out = Vec::with_capacity(6);
        for (i, (name, caption, sym)) in NAMES.into_iter().enumerate() {
            let cell = &cells[(i % 3) * 2 + i / 3];
            out.push(time_panel(
                cell,
                name,
                caption,
                (BEVEL_TIME, sym),
                self.t,
                self.supports[i],
                None,
                fs,
            )?);
        }
        Ok(out)
    }
}
