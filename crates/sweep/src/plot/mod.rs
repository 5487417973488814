//! Pictures of a sweep and of one operating point, drawn with plotters (pure Rust).
//!
//! Everything here takes plain data (slices, labels, [`Regime`]) so that it does not depend on how
//! results are stored. Each figure can be written as PNG or SVG (chosen by the file extension), or
//! rendered into an in-memory RGB [`Raster`] together with its pixel layout, which is what the
//! tests look at. Text uses DejaVu Sans, embedded in the binary, so no system fonts are needed.
//!
//! - [`bifurcation`]: Poincaré x_n against the swept parameter, with a regime strip.
//! - [`basins`]: a basin image, each start's cell coloured by its attractor.
//! - [`regime_map`]: categorical heat maps (regime with period, contact label) for 2-D sweeps.
//! - [`point_figure`]: the paper's per-point panels and the support displacements.
//! - [`fractions`]: stacked basin fractions against the swept parameter.
//! - [`floquet`]: a periodic orbit's Floquet multipliers with the unit circle, and its phase plane.
//! - [`html`]: the one-page static HTML report.

pub mod basins;
pub mod bifurcation;
pub mod floquet;
pub mod fractions;
pub mod html;
pub mod point_figure;
pub mod regime_map;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use gearsweep_solver::report::{ContactLabel, Regime};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

pub use basins::{render_basins, write_basins, BasinLayout, BasinPlot};
pub use bifurcation::{
    render_bifurcation, write_bifurcation, BifurcationColumn, BifurcationLayout, BifurcationMark,
    BifurcationPlot, Branch, OrbitCurve,
};
pub use floquet::{render_floquet_figure, write_floquet_figure, FloquetFigure, FloquetLayout};
pub use fractions::{render_fractions, write_fractions, FractionsLayout, FractionsPlot, Share};
pub use html::{render_html, write_html, HtmlReport, ImageSource, ReportFigure, Table};
pub use point_figure::{
    render_point_figure, render_support_figure, write_point_figure, write_support_figure,
    PanelLayout, PointFigure, PointNames, PointSeries, SupportFigure,
};
pub use regime_map::{render_category_map, write_category_map, CategoryGrid, MapLayout, MapPlot};

/// The font family name under which the embedded font is registered (plotters' default family,
/// so every default text style finds it).
const FONT_FAMILY: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("nothing to plot: {0}")]
    Empty(&'static str),
    #[error("invalid plot data: {0}")]
    InvalidData(String),
    #[error("cannot tell the picture format of {path:?}: use a .png or .svg file name")]
    UnsupportedFormat { path: PathBuf },
    #[error("drawing failed: {0}")]
    Drawing(String),
    #[error("cannot write {path:?}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the embedded font could not be loaded")]
    Font,
}

/// Turn a plotters error (any backend) into ours.
pub(crate) fn drawing<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Drawing(e.to_string())
}

/// Register the embedded font once per process.
pub(crate) fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

/// The picture format, from a file name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Png,
    Svg,
}

impl Format {
    pub fn from_path(path: &Path) -> Result<Format, PlotError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            _ => Err(PlotError::UnsupportedFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// An RGB picture in memory (3 bytes per pixel, rows top to bottom), as plotters drew it.
#[derive(Debug, Clone)]
pub struct Raster {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

impl Raster {
    /// The colour at pixel (x, y), or None outside the picture.
    pub fn pixel(&self, x: i32, y: i32) -> Option<[u8; 3]> {
        if x < 0 || y < 0 || x as u32 >= self.width || y as u32 >= self.height {
            return None;
        }
        let i = 3 * (y as usize * self.width as usize + x as usize);
        Some([self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]])
    }

    /// Encode as PNG into `path`, with the best zlib compression (these pictures are mostly flat
    /// colour: ~5× smaller than the fast setting), written aside and renamed so a reader never
    /// sees half a file.
    pub fn write_png(&self, path: &Path) -> Result<(), PlotError> {
        let io = |source: std::io::Error| PlotError::Io {
            path: path.to_path_buf(),
            source,
        };
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("picture.png");
        // A name of its own per write: two writers of one picture never share a temporary file.
        static SEQ: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let seq = SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let tmp = path.with_file_name(format!(".{name}.{}.{seq}.tmp", std::process::id()));
        let file = std::fs::File::create(&tmp).map_err(io)?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut w = enc
            .write_header()
            .map_err(|e| io(std::io::Error::other(e.to_string())))?;
        w.write_image_data(&self.rgb)
            .map_err(|e| io(std::io::Error::other(e.to_string())))?;
        w.finish()
            .map_err(|e| io(std::io::Error::other(e.to_string())))?;
        std::fs::rename(&tmp, path).map_err(io)
    }
}

/// Whether a figure is drawn into pixels or into vector shapes. Vector output merges markers
/// that land on the same pixel, which keeps SVG files small for dense diagrams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Target {
    Raster,
    Vector,
}

/// A figure that can be drawn on any plotters backend.
pub(crate) trait Figure {
    type Layout;
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        target: Target,
    ) -> Result<Self::Layout, PlotError>;
}

pub(crate) fn render<F: Figure>(fig: &F) -> Result<(Raster, F::Layout), PlotError> {
    ensure_font()?;
    let (w, h) = fig.size();
    if w < 64 || h < 64 || w > 10_000 || h > 10_000 {
        return Err(PlotError::InvalidData(format!(
            "picture size {w}×{h} is outside 64..10000 pixels"
        )));
    }
    let mut rgb = vec![255u8; 3 * w as usize * h as usize];
    let layout = {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        let layout = fig.draw(&root, Target::Raster)?;
        root.present().map_err(drawing)?;
        layout
    };
    Ok((
        Raster {
            width: w,
            height: h,
            rgb,
        },
        layout,
    ))
}

pub(crate) fn write<F: Figure>(fig: &F, path: &Path) -> Result<F::Layout, PlotError> {
    match Format::from_path(path)? {
        Format::Png => {
            let (raster, layout) = render(fig)?;
            raster.write_png(path)?;
            Ok(layout)
        }
        Format::Svg => {
            ensure_font()?;
            let mut svg = String::new();
            let layout = {
                let root = SVGBackend::with_string(&mut svg, fig.size()).into_drawing_area();
                let layout = fig.draw(&root, Target::Vector)?;
                root.present().map_err(drawing)?;
                layout
            };
            std::fs::write(path, svg).map_err(|source| PlotError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            Ok(layout)
        }
    }
}

/// A pixel rectangle, `x0..x1` × `y0..y1` (ends exclusive).
///
/// For a chart's plotting area, plotters maps a data value `v` of the axis range `(lo, hi)` to
/// `x0 + floor((x1 − 1 − x0)·(v − lo)/(hi − lo) + 0.001)` horizontally, and the y axis likewise
/// from `y1 − 1` (at `lo`) up to `y0` (at `hi`); [`PixelRect::map`] does exactly this.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl PixelRect {
    pub fn width(&self) -> i32 {
        self.x1 - self.x0
    }
    pub fn height(&self) -> i32 {
        self.y1 - self.y0
    }
    pub fn contains(&self, x: i32, y: i32) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }
    /// The pixel of data point (x, y) for axis ranges `xr`, `yr` (plotters' mapping).
    pub fn map(&self, xr: (f64, f64), yr: (f64, f64), x: f64, y: f64) -> (i32, i32) {
        (
            map_axis(x, xr, (self.x0, self.x1 - 1)),
            map_axis(y, yr, (self.y1 - 1, self.y0)),
        )
    }
    pub(crate) fn from_area<DB: DrawingBackend, CT: plotters::coord::CoordTranslate>(
        area: &DrawingArea<DB, CT>,
    ) -> PixelRect {
        let (xr, yr) = area.get_pixel_range();
        PixelRect {
            x0: xr.start,
            y0: yr.start,
            x1: xr.end,
            y1: yr.end,
        }
    }
}

/// plotters' linear mapping of a value in `range` onto the pixel interval `limit` (inclusive
/// ends, possibly reversed), reproduced so that shapes drawn in pixel space line up exactly.
pub(crate) fn map_axis(v: f64, range: (f64, f64), limit: (i32, i32)) -> i32 {
    let span = range.1 - range.0;
    if span == 0.0 {
        return (limit.1 - limit.0) / 2;
    }
    let t = (v - range.0) / span;
    let len = (limit.1 - limit.0) as f64;
    if len >= 0.0 {
        limit.0 + (len * t + 1e-3).floor() as i32
    } else {
        limit.0 + (len * t - 1e-3).ceil() as i32
    }
}

/// Something drawn as a flat colour with a legend label: regime classes and contact labels.
pub trait Category: Copy + Eq + 'static {
    fn rgb(self) -> [u8; 3];
    fn label(self) -> &'static str;
    /// All values, in legend order.
    fn all() -> &'static [Self];
}

/// A regime with its period, as the pictures distinguish it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RegimeClass {
    Period1,
    Period2,
    Period4,
    Period8,
    /// Periodic with a period other than 1, 2, 4 or 8 (or a periodic label without a period).
    PeriodOther,
    QuasiPeriodic,
    Chaotic,
    Unbounded,
    Unconverged,
}

impl RegimeClass {
    pub const ALL: [RegimeClass; 9] = [
        RegimeClass::Period1,
        RegimeClass::Period2,
        RegimeClass::Period4,
        RegimeClass::Period8,
        RegimeClass::PeriodOther,
        RegimeClass::QuasiPeriodic,
        RegimeClass::Chaotic,
        RegimeClass::Unbounded,
        RegimeClass::Unconverged,
    ];

    pub fn classify(regime: Regime, period: Option<u32>) -> RegimeClass {
        match regime {
            Regime::Periodic => match period {
                Some(1) => RegimeClass::Period1,
                Some(2) => RegimeClass::Period2,
                Some(4) => RegimeClass::Period4,
                Some(8) => RegimeClass::Period8,
                _ => RegimeClass::PeriodOther,
            },
            Regime::QuasiPeriodic => RegimeClass::QuasiPeriodic,
            Regime::Chaotic => RegimeClass::Chaotic,
            Regime::Unbounded => RegimeClass::Unbounded,
            Regime::Unconverged => RegimeClass::Unconverged,
        }
    }
}

impl Category for RegimeClass {
    /// Okabe–Ito-based colours (distinguishable with the common colour-vision deficiencies),
    /// none of them white, black or the grey of the axes.
    fn rgb(self) -> [u8; 3] {
        match self {
            RegimeClass::Period1 => [0, 114, 178],
            RegimeClass::Period2 => [0, 158, 115],
            RegimeClass::Period4 => [230, 159, 0],
            RegimeClass::Period8 => [140, 86, 75],
            RegimeClass::PeriodOther => [204, 121, 167],
            RegimeClass::QuasiPeriodic => [86, 180, 233],
            RegimeClass::Chaotic => [213, 94, 0],
            RegimeClass::Unbounded => [68, 1, 84],
            RegimeClass::Unconverged => [160, 160, 160],
        }
    }
    fn label(self) -> &'static str {
        match self {
            RegimeClass::Period1 => "period-1",
            RegimeClass::Period2 => "period-2",
            RegimeClass::Period4 => "period-4",
            RegimeClass::Period8 => "period-8",
            RegimeClass::PeriodOther => "other periodic",
            RegimeClass::QuasiPeriodic => "quasi-periodic",
            RegimeClass::Chaotic => "chaotic",
            RegimeClass::Unbounded => "unbounded",
            RegimeClass::Unconverged => "unconverged",
        }
    }
    fn all() -> &'static [Self] {
        &RegimeClass::ALL
    }
}

impl Category for ContactLabel {
    fn rgb(self) -> [u8; 3] {
        match self {
            ContactLabel::NoImpact => [0, 158, 115],
            ContactLabel::SingleSided => [230, 159, 0],
            ContactLabel::DoubleSided => [190, 30, 45],
        }
    }
    fn label(self) -> &'static str {
        match self {
            ContactLabel::NoImpact => "no impact",
            ContactLabel::SingleSided => "single-sided impact",
            ContactLabel::DoubleSided => "double-sided impact",
        }
    }
    fn all() -> &'static [Self] {
        const ALL: [ContactLabel; 3] = [
            ContactLabel::NoImpact,
            ContactLabel::SingleSided,
            ContactLabel::DoubleSided,
        ];
        &ALL
    }
}

/// The colour of "no data" cells (not computed, or failed).
pub const MISSING_RGB: [u8; 3] = [225, 225, 225];

pub(crate) fn colour(rgb: [u8; 3]) -> RGBColor {
    RGBColor(rgb[0], rgb[1], rgb[2])
}

/// Font sizes scaled with the picture, so that a small thumbnail and a large print both read.
pub(crate) fn font_px(height: u32, base: f64) -> f64 {
    (base * height as f64 / 800.0).clamp(base * 0.7, base * 2.0)
}

/// Cell edges for sorted axis values: midpoints between neighbours, and half a spacing beyond
/// the ends, so that every value owns the interval nearest to it.
pub(crate) fn cell_edges(values: &[f64]) -> Vec<f64> {
    let n = values.len();
    let mut edges = Vec::with_capacity(n + 1);
    if n == 1 {
        let half = if values[0] == 0.0 {
            0.5
        } else {
            0.05 * values[0].abs()
        };
        edges.push(values[0] - half);
        edges.push(values[0] + half);
        return edges;
    }
    edges.push(values[0] - 0.5 * (values[1] - values[0]));
    for w in values.windows(2) {
        edges.push(0.5 * (w[0] + w[1]));
    }
    edges.push(values[n - 1] + 0.5 * (values[n - 1] - values[n - 2]));
    edges
}

/// A padded range covering `lo..hi`, never empty.
pub(crate) fn padded(lo: f64, hi: f64, share: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * lo.abs().max(hi.abs()).max(1e-300) {
        let half = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - half, hi + half);
    }
    (lo - share * span, hi + share * span)
}

/// Min and max of the finite values, if any.
pub(crate) fn finite_range<'a>(values: impl IntoIterator<Item = &'a f64>) -> Option<(f64, f64)> {
    let mut r: Option<(f64, f64)> = None;
    for &v in values {
        if v.is_finite() {
            r = Some(match r {
                None => (v, v),
                Some((a, b)) => (a.min(v), b.max(v)),
            });
        }
    }
    r
}
