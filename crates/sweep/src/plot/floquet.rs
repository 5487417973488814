//! The figure of one periodic orbit (`gearsweep orbit --plot`): its Floquet multipliers in the
//! complex plane with the unit circle, and the orbit in the phase plane (x_n, ẋ_n) with its
//! section points, one per forcing period.
//!
//! The multiplier panel has the same scale on both axes (its plotting area is square and both
//! ranges are `−R..R` with `R = max(1.1, 1.1·max|μ|)`), so the unit circle looks round.
//! Multipliers outside the unit circle (|μ| > 1, the orbit's instability) are drawn in
//! [`OUTSIDE_RGB`], the others in [`INSIDE_RGB`].

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::point_figure::{layout_of, panel, titled, PanelLayout};
use super::{
    colour, drawing, finite_range, font_px, padded, Figure, PixelRect, PlotError, Raster, Target,
};

/// One periodic orbit with its Floquet multipliers.
#[derive(Debug, Clone)]
pub struct FloquetFigure {
    /// The line across the top, e.g. "paper preset, ω_h = 1.5000: period-1, stable".
    pub caption: String,
    /// The Floquet multipliers `(re, im)`.
    pub multipliers: Vec<(f64, f64)>,
    /// `(x_n, ẋ_n)` samples along the orbit (at least 2); drawn as a closed curve.
    pub phase: Vec<(f64, f64)>,
    /// `(x_n, ẋ_n)` at the section times, one per forcing period (may be empty).
    pub section: Vec<(f64, f64)>,
    /// Period in forcing periods (at least 1).
    pub period: usize,
    /// Names of the phase plane's axes (default `x_n` and `dx_n/dτ`).
    pub axes: (String, String),
    pub width: u32,
    pub height: u32,
}

impl FloquetFigure {
    /// A 1200×560 figure.
    pub fn new(
        caption: &str,
        multipliers: Vec<(f64, f64)>,
        phase: Vec<(f64, f64)>,
        section: Vec<(f64, f64)>,
        period: usize,
    ) -> Self {
        FloquetFigure {
            caption: caption.to_string(),
            multipliers,
            phase,
            section,
            period,
            axes: ("x_n".into(), "dx_n/dτ".into()),
            width: 1200,
            height: 560,
        }
    }

    /// The same figure with the phase plane's axes named `x` and `y` (a model's own state
    /// names).
    pub fn with_axes(mut self, x: &str, y: &str) -> Self {
        self.axes = (x.into(), y.into());
        self
    }
}

/// Where things landed in the picture (pixel coordinates from the top-left corner).
#[derive(Debug, Clone, PartialEq)]
pub struct FloquetLayout {
    /// The complex plane, named "multipliers": x is Re μ, y is Im μ. Its plotting area is
    /// square and both ranges are `(−R, R)`, so [`PanelLayout::to_pixel`] has equal scales.
    pub multipliers: PanelLayout,
    /// The phase plane, named "phase": x is x_n, y is ẋ_n.
    pub phase: PanelLayout,
    /// The largest multiplier modulus.
    pub max_modulus: f64,
    /// Multipliers drawn outside the unit circle (|μ| > 1).
    pub outside: usize,
}

/// Render into memory (for tests and for embedding).
pub fn render_floquet_figure(fig: &FloquetFigure) -> Result<(Raster, FloquetLayout), PlotError> {
    super::render(fig)
}

/// Write as PNG or SVG, by the extension of `path`.
pub fn write_floquet_figure(fig: &FloquetFigure, path: &Path) -> Result<FloquetLayout, PlotError> {
    super::write(fig, path)
}

/// The unit circle.
pub const UNIT_CIRCLE_RGB: [u8; 3] = [120, 120, 120];
/// Multipliers with |μ| > 1.
pub const OUTSIDE_RGB: [u8; 3] = [200, 30, 30];
/// Multipliers with |μ| ≤ 1.
pub const INSIDE_RGB: [u8; 3] = [0, 114, 178];
/// The orbit's curve in the phase plane.
pub const ORBIT_RGB: [u8; 3] = [0, 70, 140];
/// The orbit's section points.
pub const SECTION_RGB: [u8; 3] = [213, 94, 0];

/// Half-size in pixels of a multiplier marker and of a section dot.
const MULTIPLIER_RADIUS: i32 = 5;
const SECTION_RADIUS: i32 = 4;
/// Phase curves beyond this many samples are thinned by a stride, so SVG output stays small.
const MAX_PHASE_SAMPLES: usize = 20_000;

fn check_finite(what: &str, pts: &[(f64, f64)]) -> Result<(), PlotError> {
    if let Some((i, p)) = pts
        .iter()
        .enumerate()
        .find(|(_, p)| !(p.0.is_finite() && p.1.is_finite()))
    {
        return Err(PlotError::InvalidData(format!(
            "{what} {i} is not finite: ({}, {})",
            p.0, p.1
        )));
    }
    Ok(())
}

/// A modulus for a title: three decimals, or three significant digits in exponent form when
/// that would hide it.
fn modulus_text(m: f64) -> String {
    if m != 0.0 && !(1e-3..1e4).contains(&m) {
        format!("{m:.3e}")
    } else {
        format!("{m:.3}")
    }
}

/// The complex plane: a square plotting area centred in `cell`, the unit circle, the
/// multipliers and a key in the top-left corner (which no multiplier reaches: the corner is
/// at modulus √2·R, every multiplier within R/1.1).
fn multiplier_panel<DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    mu: &[(f64, f64)],
    fs: f64,
) -> Result<(PanelLayout, f64, usize), PlotError> {
    let max_mod = mu.iter().map(|m| m.0.hypot(m.1)).fold(0.0, f64::max);
    let r = (1.1 * max_mod).max(1.1);
    let range = (-r, r);

    let framed = cell.margin(8, 8, 8, 8);
    let below = framed
        .titled(
            &format!("Floquet multipliers (max |μ| = {})", modulus_text(max_mod)),
            ("sans-serif", fs * 1.05),
        )
        .map_err(drawing)?;
    // Equal aspect: shrink the area so that what the label areas leave is a square.
    let x_label = (fs * 2.7) as i32;
    let y_label = (fs * 4.4) as i32;
    let (bw, bh) = below.dim_in_pixel();
    let (pw, ph) = (bw as i32 - y_label, bh as i32 - x_label);
    let side = pw.min(ph).max(1);
    let (ex, ey) = ((pw - side).max(0), (ph - side).max(0));
    let square = below.margin(ey / 2, ey - ey / 2, ex / 2, ex - ex / 2);

    let mut chart = ChartBuilder::on(&square)
        .x_label_area_size(x_label)
        .y_label_area_size(y_label)
        .build_cartesian_2d(range.0..range.1, range.0..range.1)
        .map_err(drawing)?;
    // No grid: the unit circle is the guide, and the origin stays background.
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("Re μ")
        .y_desc("Im μ")
        .x_labels(5)
        .y_labels(5)
        .label_style(("sans-serif", fs * 0.8))
        .axis_desc_style(("sans-serif", fs * 0.9))
        .draw()
        .map_err(drawing)?;

    let circle: Vec<(f64, f64)> = (0..=720)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 720.0;
            (a.cos(), a.sin())
        })
        .collect();
    chart
        .draw_series(std::iter::once(PathElement::new(
            circle,
            ShapeStyle::from(&colour(UNIT_CIRCLE_RGB)).stroke_width(2),
        )))
        .map_err(drawing)?;

    // Inside first, so that an unstable multiplier is never hidden under a stable one.
    let outside = mu.iter().filter(|m| m.0.hypot(m.1) > 1.0).count();
    for (is_out, rgb) in [(false, INSIDE_RGB), (true, OUTSIDE_RGB)] {
        chart
            .draw_series(
                mu.iter()
                    .filter(|m| (m.0.hypot(m.1) > 1.0) == is_out)
                    .map(|m| Circle::new(*m, MULTIPLIER_RADIUS, colour(rgb).filled())),
            )
            .map_err(drawing)?;
    }

    let area = PixelRect::from_area(chart.plotting_area());
    let key_font = ("sans-serif", fs * 0.8)
        .into_font()
        .color(&RGBColor(40, 40, 40));
    let row_h = (fs * 1.2).round() as i32;
    for (row, (rgb, label)) in [(OUTSIDE_RGB, "|μ| > 1"), (INSIDE_RGB, "|μ| ≤ 1")]
        .into_iter()
        .enumerate()
    {
        let y = area.y0 + 8 + row as i32 * row_h;
        let cx = area.x0 + 8 + MULTIPLIER_RADIUS;
        cell.draw(&Circle::new(
            (
                cx - cell.get_base_pixel().0,
                y + row_h / 2 - cell.get_base_pixel().1,
            ),
            MULTIPLIER_RADIUS,
            colour(rgb).filled(),
        ))
        .map_err(drawing)?;
        cell.draw(&Text::new(
            label,
            (
                cx + MULTIPLIER_RADIUS + 6 - cell.get_base_pixel().0,
                y + (row_h - fs as i32) / 2 - cell.get_base_pixel().1,
            ),
            key_font.clone(),
        ))
        .map_err(drawing)?;
    }

    Ok((
        layout_of("multipliers", &chart, range, range),
        max_mod,
        outside,
    ))
}

/// The phase plane: the orbit as a closed line and its section points as dots.
fn phase_panel<DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    fig: &FloquetFigure,
    fs: f64,
) -> Result<PanelLayout, PlotError> {
    let (phase, section, period) = (&fig.phase[..], &fig.section[..], fig.period);
    let all = || phase.iter().chain(section);
    let xr = {
        let r = finite_range(all().map(|p| &p.0)).unwrap_or((-1.0, 1.0));
        padded(r.0, r.1, 0.05)
    };
    let vr = {
        let r = finite_range(all().map(|p| &p.1)).unwrap_or((-1.0, 1.0));
        padded(r.0, r.1, 0.05)
    };
    let caption = format!("orbit, period {period}");
    let mut chart = panel(cell, &caption, &fig.axes.0, &fig.axes.1, xr, vr, fs)?;

    // The closed curve: every stride-th sample, then back to the first.
    let stride = phase.len().div_ceil(MAX_PHASE_SAMPLES).max(1);
    let mut pts: Vec<(f64, f64)> = phase.iter().step_by(stride).copied().collect();
    if let Some(&last) = phase.last() {
        if pts.last() != Some(&last) {
            pts.push(last);
        }
    }
    if pts.len() > 1 && pts.first() != pts.last() {
        pts.push(pts[0]);
    }
    chart
        .draw_series(LineSeries::new(pts, &colour(ORBIT_RGB)))
        .map_err(drawing)?;
    chart
        .draw_series(
            section
                .iter()
                .map(|p| Circle::new(*p, SECTION_RADIUS, colour(SECTION_RGB).filled())),
        )
        .map_err(drawing)?;
    Ok(layout_of("phase", &chart, xr, vr))
}

impl Figure for FloquetFigure {
    type Layout = FloquetLayout;

    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _target: Target,
    ) -> Result<FloquetLayout, PlotError> {
        if self.multipliers.is_empty() {
            return Err(PlotError::Empty("the orbit has no Floquet multipliers"));
        }
        if self.phase.len() < 2 {
            return Err(PlotError::Empty(
                "the orbit's phase curve needs at least 2 samples",
            ));
        }
        if self.period == 0 {
            return Err(PlotError::InvalidData(
                "the orbit's period is 0 forcing periods".to_string(),
            ));
        }
        check_finite("Floquet multiplier", &self.multipliers)?;
        check_finite("phase sample", &self.phase)?;
        check_finite("section point", &self.section)?;

        let fs = font_px(self.height, 22.0);
        let body = titled(root, &self.caption, fs)?;
        let split = (0.45 * self.width as f64).round() as i32;
        let (left, right) = body.split_horizontally(split);
        let (multipliers, max_modulus, outside) = multiplier_panel(&left, &self.multipliers, fs)?;
        let phase = phase_panel(&right, self, fs)?;
        Ok(FloquetLayout {
            multipliers,
            phase,
            max_modulus,
            outside,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const WHITE_RGB: [u8; 3] = [255, 255, 255];

    /// Whether a pixel within `radius` of (x, y) satisfies `pred`.
    fn near(r: &Raster, (x, y): (i32, i32), radius: i32, pred: impl Fn([u8; 3]) -> bool) -> bool {
        (-radius..=radius)
            .flat_map(|dy| (-radius..=radius).map(move |dx| (dx, dy)))
            .any(|(dx, dy)| r.pixel(x + dx, y + dy).is_some_and(&pred))
    }

    /// Ink of the orbit line, dark blue (0, 70, 140), anti-aliased over white or grid grey:
    /// clearly bluer than red, which no grid, axis or text pixel (all grey) is.
    fn line_ink(p: [u8; 3]) -> bool {
        p[2] as i32 - p[0] as i32 > 35 && p[2] > p[1]
    }

    fn circle_orbit(n: usize) -> Vec<(f64, f64)> {
        (0..n)
            .map(|i| {
                let t = 2.0 * PI * i as f64 / n as f64;
                (t.cos(), t.sin())
            })
            .collect()
    }

    fn figure(multipliers: Vec<(f64, f64)>) -> FloquetFigure {
        FloquetFigure::new(
            "test preset, ω_h = 1.5000: period-1, stable",
            multipliers,
            circle_orbit(256),
            vec![(1.0, 0.0)],
            1,
        )
    }

    #[test]
    fn unit_circle_is_round_and_where_the_axes_say() {
        let fig = figure(vec![(0.3, 0.2), (0.3, -0.2), (-0.1, 0.0)]);
        let (raster, layout) = render_floquet_figure(&fig).expect("render");
        assert_eq!((raster.width, raster.height), (1200, 560));
        let m = &layout.multipliers;
        assert_eq!(m.name, "multipliers");
        // Both axes cover ±1.1 (max |μ| < 1), on a square plotting area.
        assert_eq!(m.x_range, (-1.1, 1.1));
        assert_eq!(m.y_range, (-1.1, 1.1));
        assert_eq!(m.plot_area.width(), m.plot_area.height());
        assert!(m.plot_area.width() > 300, "{:?}", m.plot_area);
        // The two panels do not overlap.
        let (p, q) = (m.plot_area, layout.phase.plot_area);
        assert!(p.x1 <= q.x0, "{p:?} {q:?}");

        for k in 0..12 {
            let a = PI / 6.0 * k as f64 + 0.1;
            let at = m.to_pixel(a.cos(), a.sin());
            assert!(
                near(&raster, at, 1, |c| c == UNIT_CIRCLE_RGB),
                "θ = {a:.2}: no circle at {at:?}"
            );
            // Halfway to the centre and 5 % beyond the circle there is no circle.
            for s in [0.5, 1.05] {
                let off = m.to_pixel(s * a.cos(), s * a.sin());
                assert_eq!(
                    raster.pixel(off.0, off.1),
                    Some(WHITE_RGB),
                    "θ = {a:.2}, ×{s}"
                );
            }
        }
        let c = m.to_pixel(0.0, 0.0);
        assert_eq!(raster.pixel(c.0, c.1), Some(WHITE_RGB));

        // Pixel radii from the centre, rightwards and upwards, to the first circle pixel.
        let radius = |dx: i32, dy: i32| {
            (1..m.plot_area.width())
                .find(|&k| raster.pixel(c.0 + k * dx, c.1 + k * dy) == Some(UNIT_CIRCLE_RGB))
                .expect("circle found")
        };
        let (rx, ry) = (radius(1, 0), radius(0, -1));
        let (lx, ly) = (radius(-1, 0), radius(0, 1));
        assert!((rx - ry).abs() <= 2, "horizontal {rx} px, vertical {ry} px");
        assert!((lx - ly).abs() <= 2, "horizontal {lx} px, vertical {ly} px");
        let want = m.to_pixel(1.0, 0.0).0 - c.0;
        assert!((rx - want).abs() <= 2, "{rx} vs {want}");
        raster
            .write_png(&std::env::temp_dir().join("gearsweep_floquet_circle.png"))
            .ok();
    }

    #[test]
    fn multipliers_are_coloured_by_the_unit_circle() {
        let mu = vec![(-1.5, 0.0), (0.5, 0.3), (0.5, -0.3), (0.05, 0.0)];
        let (raster, layout) = render_floquet_figure(&figure(mu)).expect("render");
        let m = &layout.multipliers;
        // R = 1.1 · 1.5 on both axes.
        assert!((m.x_range.1 - 1.65).abs() < 1e-12 && m.x_range == m.y_range);
        assert_eq!(m.x_range.0, -m.x_range.1);
        assert_eq!(layout.outside, 1);
        assert!((layout.max_modulus - 1.5).abs() < 1e-12);
        let at = |re, im| {
            let p = m.to_pixel(re, im);
            raster.pixel(p.0, p.1)
        };
        assert_eq!(at(-1.5, 0.0), Some(OUTSIDE_RGB));
        assert_eq!(at(0.5, 0.3), Some(INSIDE_RGB));
        assert_eq!(at(0.5, -0.3), Some(INSIDE_RGB));
        assert_eq!(at(0.05, 0.0), Some(INSIDE_RGB));
        // Where there is no multiplier, there is no marker.
        assert_eq!(at(1.5, 0.0), Some(WHITE_RGB));
        assert_eq!(at(-0.5, 0.3), Some(WHITE_RGB));
        // The markers lie inside the plotting area.
        for (re, im) in [(-1.5, 0.0), (0.5, 0.3)] {
            let p = m.to_pixel(re, im);
            assert!(m.plot_area.contains(p.0, p.1));
        }
    }

    #[test]
    fn phase_curve_passes_through_its_samples() {
        let n = 256;
        let fig = FloquetFigure::new(
            "circle",
            vec![(0.9, 0.0)],
            circle_orbit(n),
            vec![(1.0, 0.0), (-1.0, 0.0)],
            2,
        );
        let (raster, layout) = render_floquet_figure(&fig).expect("render");
        let p = &layout.phase;
        assert_eq!(p.name, "phase");
        // The ranges cover the circle, padded by 5 %.
        assert!((p.x_range.0 + 1.1).abs() < 1e-9 && (p.x_range.1 - 1.1).abs() < 1e-9);
        assert!((p.y_range.0 + 1.1).abs() < 1e-9 && (p.y_range.1 - 1.1).abs() < 1e-9);
        let mut checked = 0;
        for i in (0..n).step_by(9) {
            let t = 2.0 * PI * i as f64 / n as f64;
            let at = p.to_pixel(t.cos(), t.sin());
            // Skip the samples under a section dot.
            if t.sin().abs() < 0.15 {
                continue;
            }
            assert!(
                near(&raster, at, 2, line_ink),
                "sample {i} not drawn at {at:?}"
            );
            checked += 1;
        }
        assert!(checked >= 20);
        // Nothing is drawn at the centre, or outside the circle in the corners.
        for (x, v) in [(0.0, 0.0), (0.9, 0.9), (-0.9, -0.9)] {
            let at = p.to_pixel(x, v);
            assert!(!near(&raster, at, 3, line_ink), "ink at ({x}, {v})");
        }
        // The section points are dots at their places.
        for (x, v) in [(1.0, 0.0), (-1.0, 0.0)] {
            let at = p.to_pixel(x, v);
            assert_eq!(raster.pixel(at.0, at.1), Some(SECTION_RGB), "({x}, {v})");
        }
        raster
            .write_png(&std::env::temp_dir().join("gearsweep_floquet_phase.png"))
            .ok();
    }

    #[test]
    fn bad_input_is_an_error_and_files_are_written() {
        let no_mu = figure(vec![]);
        assert!(matches!(
            render_floquet_figure(&no_mu),
            Err(PlotError::Empty(_))
        ));
        let mut no_phase = figure(vec![(0.5, 0.0)]);
        no_phase.phase.clear();
        assert!(matches!(
            render_floquet_figure(&no_phase),
            Err(PlotError::Empty(_))
        ));
        let nan_mu = figure(vec![(0.5, f64::NAN)]);
        assert!(matches!(
            render_floquet_figure(&nan_mu),
            Err(PlotError::InvalidData(_))
        ));
        let mut nan_phase = figure(vec![(0.5, 0.0)]);
        nan_phase.phase[3].0 = f64::INFINITY;
        assert!(matches!(
            render_floquet_figure(&nan_phase),
            Err(PlotError::InvalidData(_))
        ));
        let mut nan_section = figure(vec![(0.5, 0.0)]);
        nan_section.section[0].1 = f64::NAN;
        assert!(matches!(
            render_floquet_figure(&nan_section),
            Err(PlotError::InvalidData(_))
        ));
        let mut zero_period = figure(vec![(0.5, 0.0)]);
        zero_period.period = 0;
        assert!(matches!(
            render_floquet_figure(&zero_period),
            Err(PlotError::InvalidData(_))
        ));

        let dir = std::env::temp_dir().join(format!("gearsweep-floquet-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create a temporary folder");
        let fig = figure(vec![(-1.2, 0.0), (0.4, 0.4), (0.4, -0.4)]);
        assert!(matches!(
            write_floquet_figure(&fig, &dir.join("orbit.jpeg")),
            Err(PlotError::UnsupportedFormat { .. })
        ));
        let png = dir.join("orbit.png");
        let layout = write_floquet_figure(&fig, &png).expect("write png");
        assert_eq!(layout.outside, 1);
        let bytes = std::fs::read(&png).expect("read back");
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"));
        let svg = dir.join("orbit.svg");
        write_floquet_figure(&fig, &svg).expect("write svg");
        let text = std::fs::read_to_string(&svg).expect("read back");
        assert!(text.contains("<svg"));
        assert!(
            text.contains("Floquet multipliers (max |μ| = 1.200)"),
            "title"
        );
        assert!(text.contains("orbit, period 1") && text.contains("ω_h = 1.5000"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
