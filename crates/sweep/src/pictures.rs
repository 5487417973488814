//! The pictures and the one-page report every completed run leaves next to its Parquet files.
//!
//! [`write_all`] reads `regimes.parquet` (and, for a 1-D sweep, the `x_n` column of
//! `poincare.parquet`) back and writes:
//! - 1-D sweeps: `bifurcation.png` and `bifurcation.svg`;
//! - 2-D sweeps: `regime-map.png` and `contact-map.png` (one pair per continuation direction:
//!   the second direction's maps are `regime-map-down.png`, `contact-map-down.png`);
//! - always: `report.html` (spec, summary table, pictures, speed ranges to avoid).
//!
//! It works from the files alone (their `gearsweep.*` metadata carries the spec and the base
//! parameters), so a run, a resumed run and a merge of shards draw the same pictures. The
//! steps are split — [`load`], [`render`], then encoding — so that tests can look at exactly
//! the pixels that are written.
//!
//! Branches: `up`/`down` are drawn as the two continuation directions. Start indices of a
//! multistart sweep are all drawn with one marker; where one value of the strip or one map
//! cell must stand for several starts, it shows the class most starts reached (ties go to the
//! class later in legend order, i.e. the less benign one).

use std::collections::HashMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};

use crate::arrow::array::{Array, BooleanArray, Float64Array, ListArray, StringArray, UInt32Array};
use crate::arrow::record_batch::RecordBatch;
use gearsweep_solver::report::{ContactLabel, Regime};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ProjectionMask;

use crate::error::SweepError;
use crate::output::OpenedFile;
use crate::plot::html::{write_html, HtmlReport, ImageSource, ReportFigure, Table};
use crate::plot::{
    render_bifurcation, render_category_map, write_bifurcation, BifurcationColumn,
    BifurcationLayout, BifurcationMark, BifurcationPlot, Branch, Category, CategoryGrid, MapLayout,
    MapPlot, OrbitCurve, PlotError, Raster, RegimeClass,
};
use crate::plot::{write_fractions, FractionsPlot, Share};
use crate::summary::{Interval, RunSummary, SummaryBuilder};
use crate::zones::{zones, Zone, ZoneError};

/// Why the pictures or the report of a run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    #[error(transparent)]
    Sweep(#[from] SweepError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error(transparent)]
    Zones(#[from] ZoneError),
    #[error("{}: column `{column}`: {problem}", path.display())]
    Column {
        path: PathBuf,
        column: String,
        problem: String,
    },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// One row of `regimes.parquet`, reduced to what the pictures need.
#[derive(Debug, Clone, PartialEq)]
pub struct RegimeRow {
    pub point: u32,
    /// Axis values, in the order of [`RunData::axes`].
    pub axis: Vec<f64>,
    pub branch: String,
    /// `None` when the point was not analysed (invalid parameters, solver panic).
    pub regime: Option<Regime>,
    pub period: Option<u32>,
    pub contact: Option<ContactLabel>,
    pub status: String,
}

impl RegimeRow {
    /// The regime with its period as the pictures colour it; `None` without an analysis.
    pub fn class(&self) -> Option<RegimeClass> {
        self.regime.map(|r| RegimeClass::classify(r, self.period))
    }
}

/// What a run folder holds, as read back for the pictures.
#[derive(Debug, Clone)]
pub struct RunData {
    pub dir: PathBuf,
    pub axes: Vec<String>,
    /// Key-value metadata of `regimes.parquet`.
    pub metadata: Vec<(String, String)>,
    /// Rows in file order (plan order).
    pub rows: Vec<RegimeRow>,
    /// Poincaré `x_n` values of each row (same index as `rows`); read for 1-D sweeps only.
    pub xn: Vec<Vec<f64>>,
    /// The state those values are of: `x_n` for the bevel pair, else the family's first state.
    pub state: String,
    /// The end-of-run summary, rebuilt from the rows.
    pub summary: RunSummary,
    /// `mode = "orbits"`: the continued branches (`orbits.parquet`) and the located
    /// bifurcations (`bifurcations.parquet`), in the plotted state; empty otherwise.
    pub curves: Vec<OrbitCurve>,
    pub marks: Vec<BifurcationMark>,
    /// The located bifurcations as report lines, by parameter.
    pub bifurcation_lines: Vec<String>,
}

impl RunData {
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// The spec's short name (file name of its source), for titles.
    pub fn spec_name(&self) -> String {
        let src = self.meta("gearsweep.spec_source").unwrap_or("run");
        let src = src
            .trim_start_matches('<')
            .trim_end_matches('>')
            .trim_start_matches("embedded ");
        Path::new(src)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| src.to_string())
    }

    /// The base value of parameter `name` (from `gearsweep.parameters`), when it is not swept.
    pub fn constant(&self, name: &str) -> Option<f64> {
        if self.axes.iter().any(|a| a == name) {
            return None;
        }
        let v: serde_json::Value = serde_json::from_str(self.meta("gearsweep.parameters")?).ok()?;
        match v.get(name)? {
            serde_json::Value::String(s) => s.trim().parse().ok(),
            serde_json::Value::Number(n) => n.as_f64(),
            _ => None,
        }
    }

    /// Whether the branches are start indices (multistart or independent) rather than
    /// continuation directions.
    fn starts_are_branches(&self) -> bool {
        self.rows
            .iter()
            .all(|r| r.branch != "up" && r.branch != "down")
    }

    /// Whether some point has rows of several starts (a multistart sweep).
    pub fn several_starts(&self) -> bool {
        self.starts_are_branches() && group_by_point(&self.rows).iter().any(|g| g.len() > 1)
    }

    /// The diagram's columns. For start-index branches with several starts per point, the
    /// row standing for the point in the regime strip is put last among its point's rows
    /// (the strip keeps the last column of a repeated parameter).
    pub fn bifurcation_columns(&self) -> Vec<BifurcationColumn<'_>> {
        let column = |i: usize| {
            let r = &self.rows[i];
            BifurcationColumn {
                param: r.axis.first().copied().unwrap_or(f64::NAN),
                branch: if r.branch == "down" {
                    Branch::Down
                } else {
                    Branch::Up
                },
                // Not analysed: drawn as unconverged (no analysis to show), without markers.
                regime: r.regime.unwrap_or(Regime::Unconverged),
                period: r.period,
                xn: &self.xn[i],
            }
        };
        if !self.starts_are_branches() {
            return (0..self.rows.len()).map(column).collect();
        }
        let mut order: Vec<usize> = Vec::with_capacity(self.rows.len());
        for group in group_by_point(&self.rows) {
            let rep = majority(
                group.iter().map(|&i| self.rows[i].class()),
                RegimeClass::all(),
            );
            let k = group
                .iter()
                .position(|&i| self.rows[i].class() == rep)
                .unwrap_or(0);
            order.extend(
                group
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != k)
                    .map(|p| *p.1),
            );
            order.push(group[k]);
        }
        order.into_iter().map(column).collect()
    }

    /// The diagram of `columns` with this run's labels and backlash lines, and its continued
    /// branches and bifurcations when it has them.
    pub fn bifurcation_plot<'a>(
        &'a self,
        columns: &'a [BifurcationColumn<'a>],
    ) -> BifurcationPlot<'a> {
        let mut plot = BifurcationPlot::new(columns);
        plot.curves = &self.curves;
        plot.marks = &self.marks;
        plot.title = format!("Bifurcation diagram — {}", self.spec_name());
        plot.x_label = axis_label(self.axes.first().map_or("", String::as_str));
        plot.backlash = self.constant("b");
        if self.state != "x_n" {
            plot.y_label = format!("{} at τ = kT", self.state);
            plot.state = self.state.clone();
        }
        plot
    }

    /// The maps of a 2-D run: per continuation direction, or one map over all starts.
    pub fn maps(&self) -> Vec<MapData> {
        if self.axes.len() != 2 {
            return Vec::new();
        }
        let mut x: Vec<f64> = self.rows.iter().map(|r| r.axis[0]).collect();
        let mut y: Vec<f64> = self.rows.iter().map(|r| r.axis[1]).collect();
        for v in [&mut x, &mut y] {
            v.retain(|a| a.is_finite());
            v.sort_by(f64::total_cmp);
            v.dedup();
        }
        let xi: HashMap<u64, usize> = x
            .iter()
            .enumerate()
            .map(|(i, v)| (v.to_bits(), i))
            .collect();
        let yi: HashMap<u64, usize> = y
            .iter()
            .enumerate()
            .map(|(i, v)| (v.to_bits(), i))
            .collect();
        // Which rows belong to which map: one per direction, or all of them.
        let mut groups: Vec<(Option<String>, Vec<usize>)> = Vec::new();
        if self.starts_are_branches() {
            groups.push((None, (0..self.rows.len()).collect()));
        } else {
            for (i, r) in self.rows.iter().enumerate() {
                match groups
                    .iter_mut()
                    .find(|g| g.0.as_deref() == Some(&r.branch))
                {
                    Some(g) => g.1.push(i),
                    None => groups.push((Some(r.branch.clone()), vec![i])),
                }
            }
        }
        let n = x.len() * y.len();
        let mut out = Vec::new();
        for (k, (branch, idx)) in groups.into_iter().enumerate() {
            let mut cells: Vec<Vec<usize>> = vec![Vec::new(); n];
            for i in idx {
                let r = &self.rows[i];
                if let (Some(&a), Some(&b)) =
                    (xi.get(&r.axis[0].to_bits()), yi.get(&r.axis[1].to_bits()))
                {
                    cells[b * x.len() + a].push(i);
                }
            }
            let regime = cells
                .iter()
                .map(|c| majority(c.iter().map(|&i| self.rows[i].class()), RegimeClass::all()))
                .collect();
            let contact = cells
                .iter()
                .map(|c| majority(c.iter().map(|&i| self.rows[i].contact), ContactLabel::all()))
                .collect();
            let suffix = match (&branch, k) {
                (Some(b), k) if k > 0 => format!("-{}", file_safe(b)),
                _ => String::new(),
            };
            out.push(MapData {
                branch,
                x: x.clone(),
                y: y.clone(),
                regime,
                contact,
                regime_file: format!("regime-map{suffix}.png"),
                contact_file: format!("contact-map{suffix}.png"),
            });
        }
        out
    }

    fn map_plot<'a, T>(
        &self,
        grid: CategoryGrid<'a, T>,
        what: &str,
        branch: &Option<String>,
    ) -> MapPlot<'a, T> {
        let branch = branch
            .as_ref()
            .map_or(String::new(), |b| format!(" ({b}-sweep)"));
        MapPlot::new(
            grid,
            &format!("{what} — {}{branch}", self.spec_name()),
            &axis_label(&self.axes[0]),
            &axis_label(&self.axes[1]),
        )
    }

    /// The regime map of `m` (regime with period classes).
    pub fn regime_map_plot<'a>(&self, m: &'a MapData) -> MapPlot<'a, RegimeClass> {
        self.map_plot(m.regime_grid(), "Regime map", &m.branch)
    }

    /// The contact map of `m`.
    pub fn contact_map_plot<'a>(&self, m: &'a MapData) -> MapPlot<'a, ContactLabel> {
        self.map_plot(m.contact_grid(), "Contact map", &m.branch)
    }
}

/// The cells of a 2-D run's maps: `cells[iy * x.len() + ix]`, `None` without a result.
#[derive(Debug, Clone, PartialEq)]
pub struct MapData {
    /// The continuation direction of this map; `None` when it covers every row.
    pub branch: Option<String>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub regime: Vec<Option<RegimeClass>>,
    pub contact: Vec<Option<ContactLabel>>,
    pub regime_file: String,
    pub contact_file: String,
}

impl MapData {
    pub fn regime_grid(&self) -> CategoryGrid<'_, RegimeClass> {
        CategoryGrid {
            x: &self.x,
            y: &self.y,
            cells: &self.regime,
        }
    }
    pub fn contact_grid(&self) -> CategoryGrid<'_, ContactLabel> {
        CategoryGrid {
            x: &self.x,
            y: &self.y,
            cells: &self.contact,
        }
    }
}

/// A map as drawn.
#[derive(Debug, Clone)]
pub struct RenderedMap {
    pub file: String,
    pub caption: String,
    pub raster: Raster,
    pub layout: MapLayout,
}

/// The pictures of a run, drawn in memory: exactly what [`write_all`] encodes.
#[derive(Debug, Clone, Default)]
pub struct Pictures {
    /// 1-D sweeps.
    pub bifurcation: Option<(Raster, BifurcationLayout)>,
    /// 2-D sweeps: regime and contact maps, in file order.
    pub maps: Vec<RenderedMap>,
}

/// Indices of consecutive rows with the same point.
fn group_by_point(rows: &[RegimeRow]) -> Vec<Vec<usize>> {
    let mut index: HashMap<u32, usize> = HashMap::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        let g = *index.entry(r.point).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        groups[g].push(i);
    }
    groups
}

/// The most frequent present value; ties go to the value later in `order`. `None` if no value
/// is present.
fn majority<T: Copy + PartialEq>(
    values: impl Iterator<Item = Option<T>>,
    order: &[T],
) -> Option<T> {
    let mut counts = vec![0usize; order.len()];
    for v in values.flatten() {
        if let Some(k) = order.iter().position(|o| *o == v) {
            counts[k] += 1;
        }
    }
    let (k, &n) = counts.iter().enumerate().max_by_key(|&(k, &n)| (n, k))?;
    (n > 0).then_some(order[k])
}

fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The axis label of a parameter name: symbol and what it is in units of.
pub fn axis_label(name: &str) -> String {
    let fixed = match name {
        "omega_h" => Some("ω_h (mesh frequency / ω_n)"),
        "b" => Some("b (half backlash / b_m)"),
        "f_pm" => Some("f_pm (mean load / (k_m b_m))"),
        "f_pv" => Some("f_pv (load fluctuation / (k_m b_m))"),
        "omega_f" => Some("ω_F (load frequency / ω_n)"),
        "zeta_h" => Some("ζ_h (mesh damping ratio)"),
        "zeta_hp" => Some("ζ_hp (mesh damping ratio, pinion supports)"),
        "zeta_hg" => Some("ζ_hg (mesh damping ratio, gear supports)"),
        "k_hp" => Some("k_hp (mesh stiffness / (m_p ω_n²))"),
        "k_hg" => Some("k_hg (mesh stiffness / (m_g ω_n²))"),
        "fit_range" => Some("L (backlash fit range / b_m)"),
        "rpm" | "n_1" => Some("n_1 (pinion speed, rpm)"),
        _ => None,
    };
    if let Some(s) = fixed {
        return s.to_string();
    }
    let harmonic = |prefix: &str| {
        name.strip_prefix(prefix)
            .filter(|k| k.len() == 1 && k.chars().all(|c| c.is_ascii_digit()))
    };
    if let Some(k) = harmonic("kappa") {
        return format!("κ_{k} (mesh stiffness harmonic {k} / k_m)");
    }
    if let Some(k) = harmonic("phi_e") {
        return format!("φ_e{k} (transmission error phase {k}, rad)");
    }
    if let Some(k) = harmonic("phi") {
        return format!("φ_{k} (mesh stiffness phase {k}, rad)");
    }
    if let Some(k) = harmonic("epsilon") {
        return format!("ε_{k} (transmission error harmonic {k} / b_m)");
    }
    if let Some(k) = harmonic("c") {
        return format!("c_{k} (geometric coefficient)");
    }
    if let Some(k) = harmonic("a") {
        return format!("a_{k} (backlash polynomial coefficient)");
    }
    if let Some(dof) = name.strip_prefix("zeta_") {
        return format!("ζ_{dof} (support damping ratio)");
    }
    if let Some(dof) = name.strip_prefix("k_") {
        let mass = if dof.ends_with('p') { "m_p" } else { "m_g" };
        return format!("k_{dof} (support stiffness / ({mass} ω_n²))");
    }
    name.to_string()
}

fn column<'a, T: 'static>(
    batch: &'a RecordBatch,
    name: &str,
    path: &Path,
) -> Result<&'a T, PictureError> {
    batch
        .column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| PictureError::Column {
            path: path.to_path_buf(),
            column: name.to_string(),
            problem: "missing or of an unexpected type".into(),
        })
}

fn parse_contact(s: &str) -> Option<ContactLabel> {
    ContactLabel::all()
        .iter()
        .copied()
        .find(|c| c.as_str() == s)
}

/// Points per row of the plan, from the `gearsweep.axes` metadata (the first axis's `n`).
fn row_len(meta: &[(String, String)]) -> usize {
    meta.iter()
        .find(|(k, _)| k == "gearsweep.axes")
        .and_then(|(_, v)| serde_json::from_str::<serde_json::Value>(v).ok())
        .and_then(|v| v.get(0)?.get("n")?.as_u64())
        .unwrap_or(1) as usize
}

/// The axis names of the `gearsweep.axes` metadata, in order.
fn axes_of(meta: &[(String, String)]) -> Option<Vec<String>> {
    let (_, v) = meta.iter().find(|(k, _)| k == "gearsweep.axes")?;
    let v: serde_json::Value = serde_json::from_str(v).ok()?;
    v.as_array()?
        .iter()
        .map(|a| a.get("name")?.as_str().map(str::to_string))
        .collect()
}

/// Read a run folder back: every row of `regimes.parquet` and, for a 1-D sweep, the `x_n`
/// values of `poincare.parquet` (only the columns needed are decoded).
pub fn load(dir: &Path) -> Result<RunData, PictureError> {
    let rpath = dir.join("regimes.parquet");
    let mut file = OpenedFile::open(&rpath)?;
    let names: Vec<String> = file
        .schema
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .collect();
    let metadata = file.metadata.clone();
    // The swept axes by name from the run's metadata (derived columns such as a physical
    // run's speed may sit beside them); else the columns between `point` and `branch`.
    let axes: Vec<String> = match axes_of(&metadata) {
        Some(a) if a.iter().all(|n| names.contains(n)) => a,
        _ => names
            .iter()
            .skip_while(|n| *n != "point")
            .skip(1)
            .take_while(|n| *n != "branch")
            .cloned()
            .collect(),
    };
    let mut summary = SummaryBuilder::new(
        &axes,
        row_len(&metadata),
        RunSummary {
            spec: metadata
                .iter()
                .find(|(k, _)| k == "gearsweep.spec_source")
                .map(|(_, v)| v.clone())
                .unwrap_or_default(),
            out_dir: dir.to_path_buf(),
            ..RunSummary::default()
        },
    );
    let mut rows = Vec::with_capacity(file.rows as usize);
    while let Some(b) = file.next_batch()? {
        summary.add(&b);
        let point = column::<UInt32Array>(&b, "point", &rpath)?;
        let axis_cols: Vec<&Float64Array> = axes
            .iter()
            .map(|a| column::<Float64Array>(&b, a, &rpath))
            .collect::<Result<_, _>>()?;
        let branch = column::<StringArray>(&b, "branch", &rpath)?;
        let regime = column::<StringArray>(&b, "regime", &rpath)?;
        let period = column::<UInt32Array>(&b, "period", &rpath)?;
        let contact = column::<StringArray>(&b, "contact_label", &rpath)?;
        let status = column::<StringArray>(&b, "status", &rpath)?;
        for i in 0..b.num_rows() {
            rows.push(RegimeRow {
                point: point.value(i),
                axis: axis_cols.iter().map(|c| c.value(i)).collect(),
                branch: branch.value(i).to_string(),
                regime: (!regime.is_null(i))
                    .then(|| Regime::parse(regime.value(i)))
                    .flatten(),
                period: (!period.is_null(i)).then(|| period.value(i)),
                contact: (!contact.is_null(i))
                    .then(|| parse_contact(contact.value(i)))
                    .flatten(),
                status: status.value(i).to_string(),
            });
        }
    }
    let mut xn = vec![Vec::new(); rows.len()];
    let state = poincare_column(&metadata);
    if axes.len() == 1 {
        read_xn(&dir.join("poincare.parquet"), &state, &rows, &mut xn)?;
    }
    let (curves, marks, bifurcation_lines) = if axes.len() == 1 {
        read_orbits(dir, &axes[0], &state)?
    } else {
        Default::default()
    };
    Ok(RunData {
        dir: dir.to_path_buf(),
        axes,
        metadata,
        rows,
        xn,
        state,
        summary: summary.finish(),
        curves,
        marks,
        bifurcation_lines,
    })
}

/// The branches and bifurcations of a `mode = "orbits"` run in `dir`, if it wrote them: the
/// plotted state `state` at every section point, and one report line per bifurcation.
#[allow(clippy::type_complexity)]
fn read_orbits(
    dir: &Path,
    axis: &str,
    state: &str,
) -> Result<(Vec<OrbitCurve>, Vec<BifurcationMark>, Vec<String>), PictureError> {
    let (op, bp) = (dir.join("orbits.parquet"), dir.join("bifurcations.parquet"));
    if !(op.is_file() && bp.is_file()) {
        return Ok(Default::default());
    }
    let file = OpenedFile::open(&op)?;
    let states: Vec<String> = file
        .meta("gearsweep.state_columns")
        .unwrap_or("")
        .split(',')
        .map(str::to_string)
        .collect();
    let (Some(k), dim) = (states.iter().position(|s| s == state), states.len()) else {
        return Ok(Default::default());
    };
    let o = file.read_all()?;
    let branch = column::<UInt32Array>(&o, "branch", &op)?;
    let period = column::<UInt32Array>(&o, "period", &op)?;
    let param = column::<Float64Array>(&o, axis, &op)?;
    let stable = column::<BooleanArray>(&o, "stable", &op)?;
    let section = column::<ListArray>(&o, "section_points", &op)?;
    let mut curves: Vec<OrbitCurve> = Vec::new();
    for i in 0..o.num_rows() {
        let b = branch.value(i) as usize;
        if curves.len() <= b {
            curves.resize(
                b + 1,
                OrbitCurve {
                    period: 0,
                    points: Vec::new(),
                },
            );
        }
        let p = period.value(i) as usize;
        let pts = section.value(i);
        let Some(pts) = pts.as_any().downcast_ref::<Float64Array>() else {
            continue;
        };
        let ys: Vec<f64> = (0..p)
            .filter(|&j| j * dim + k < pts.len())
            .map(|j| pts.value(j * dim + k))
            .collect();
        curves[b].period = p;
        curves[b].points.push((param.value(i), ys, stable.value(i)));
    }
    let f = OpenedFile::open(&bp)?.read_all()?;
    let kind = column::<StringArray>(&f, "type", &bp)?;
    let at = column::<Float64Array>(&f, axis, &bp)?;
    let err = column::<Float64Array>(&f, "error", &bp)?;
    let fp = column::<UInt32Array>(&f, "period", &bp)?;
    let fb = column::<UInt32Array>(&f, "branch", &bp)?;
    let detail = column::<StringArray>(&f, "detail", &bp)?;
    let value = column::<Float64Array>(&f, state, &bp).ok();
    let mut marks = Vec::new();
    let mut lines: Vec<(f64, String)> = Vec::new();
    for i in 0..f.num_rows() {
        marks.push(BifurcationMark {
            kind: kind.value(i).to_string(),
            param: at.value(i),
            value: value.map_or(f64::NAN, |v| v.value(i)),
        });
        let d = detail.value(i);
        lines.push((
            at.value(i),
            format!(
                "{} at {axis} = {:.10} (± {:.0e}), period {}, branch {}{}",
                kind.value(i),
                at.value(i),
                err.value(i),
                fp.value(i),
                fb.value(i),
                if d.is_empty() {
                    String::new()
                } else {
                    format!(": {d}")
                }
            ),
        ));
    }
    lines.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok((curves, marks, lines.into_iter().map(|l| l.1).collect()))
}

/// The state the bifurcation diagram plots: the bevel pair's mesh displacement `x_n`, else the
/// first state column of the run's family (its displacement, for the built-in families).
fn poincare_column(metadata: &[(String, String)]) -> String {
    let states = metadata
        .iter()
        .find(|(k, _)| k == "gearsweep.state_columns")
        .map(|(_, v)| v.split(',').map(str::to_string).collect::<Vec<_>>())
        .unwrap_or_default();
    if states.is_empty() || states.iter().any(|s| s == "x_n") {
        "x_n".into()
    } else {
        states[0].clone()
    }
}

/// Stream the `point`, `branch` and `state` columns of `poincare.parquet` into `xn` (by row
/// of `rows`, matched on point and branch).
fn read_xn(
    path: &Path,
    state: &str,
    rows: &[RegimeRow],
    xn: &mut [Vec<f64>],
) -> Result<(), PictureError> {
    let mut index: HashMap<(u32, &str), usize> = HashMap::with_capacity(rows.len());
    for (i, r) in rows.iter().enumerate() {
        index.insert((r.point, r.branch.as_str()), i);
    }
    let file = File::open(path).map_err(|e| SweepError::io(path, e))?;
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| SweepError::parquet(path, e))?;
    let mask = ProjectionMask::columns(builder.parquet_schema(), ["point", "branch", state]);
    let reader = builder
        .with_projection(mask)
        .with_batch_size(8192)
        .build()
        .map_err(|e| SweepError::parquet(path, e))?;
    for b in reader {
        let b = b.map_err(|e| SweepError::Arrow {
            path: path.to_path_buf(),
            source: e,
        })?;
        let point = column::<UInt32Array>(&b, "point", path)?;
        let branch = column::<StringArray>(&b, "branch", path)?;
        let x = column::<Float64Array>(&b, state, path)?;
        // Samples of one (point, branch) are consecutive: look the row up once per run.
        let mut last: Option<(u32, usize, Option<usize>)> = None;
        for i in 0..b.num_rows() {
            let p = point.value(i);
            let row = match last {
                Some((lp, start, row)) if lp == p && branch.value(start) == branch.value(i) => row,
                _ => {
                    let row = index.get(&(p, branch.value(i))).copied();
                    last = Some((p, i, row));
                    row
                }
            };
            if let Some(r) = row {
                xn[r].push(x.value(i));
            }
        }
    }
    Ok(())
}

/// Draw the pictures of `data` in memory.
pub fn render(data: &RunData) -> Result<Pictures, PictureError> {
    let mut out = Pictures::default();
    if data.rows.is_empty() {
        return Ok(out);
    }
    match data.axes.len() {
        1 => {
            let cols = data.bifurcation_columns();
            out.bifurcation = Some(render_bifurcation(&data.bifurcation_plot(&cols))?);
        }
        2 => {
            for m in data.maps() {
                let side = m
                    .branch
                    .as_ref()
                    .map_or(String::new(), |b| format!(", {b}-sweep"));
                let (raster, layout) = render_category_map(&data.regime_map_plot(&m))?;
                out.maps.push(RenderedMap {
                    file: m.regime_file.clone(),
                    caption: format!(
                        "Regime (with period) over {} and {}{side}",
                        data.axes[0], data.axes[1]
                    ),
                    raster,
                    layout,
                });
                let (raster, layout) = render_category_map(&data.contact_map_plot(&m))?;
                out.maps.push(RenderedMap {
                    file: m.contact_file.clone(),
                    caption: format!(
                        "Tooth contact over {} and {}{side}",
                        data.axes[0], data.axes[1]
                    ),
                    raster,
                    layout,
                });
            }
        }
        _ => {}
    }
    Ok(out)
}

/// Encode a raster as PNG ([`Raster::write_png`]: best compression, written atomically).
pub fn write_png(raster: &Raster, path: &Path) -> Result<(), PictureError> {
    Ok(raster.write_png(path)?)
}

/// The summary table of the report: per branch, intervals of the first axis per regime
/// (1-D), or points per regime (2-D and more).
pub fn summary_table(data: &RunData) -> Table {
    let s = &data.summary;
    let axis = data.axes.first().map_or("x", String::as_str);
    if data.axes.len() == 1 {
        Table {
            header: vec![
                "branch".into(),
                format!("{axis} from"),
                format!("{axis} to"),
                "regime".into(),
                "points".into(),
            ],
            rows: compact_intervals(&s.intervals)
                .iter()
                .map(|iv| {
                    vec![
                        iv.branch.clone(),
                        num(iv.from),
                        num(iv.to),
                        iv.label.clone(),
                        iv.points.to_string(),
                    ]
                })
                .collect(),
        }
    } else {
        let mut totals: HashMap<&str, u64> = HashMap::new();
        for ((b, _), n) in &s.label_counts {
            *totals.entry(b.as_str()).or_default() += n;
        }
        Table {
            header: vec![
                "branch".into(),
                "regime".into(),
                "points".into(),
                "share".into(),
            ],
            rows: s
                .label_counts
                .iter()
                .map(|((b, l), n)| {
                    let t = totals.get(b.as_str()).copied().unwrap_or(1).max(1);
                    vec![
                        b.clone(),
                        l.clone(),
                        n.to_string(),
                        format!("{:.1} %", 100.0 * *n as f64 / t as f64),
                    ]
                })
                .collect(),
        }
    }
}

/// Intervals for the report table. Windows where labels alternate point by point would fill
/// the page: per branch with more than [`MAX_ROWS_PER_BRANCH`] intervals, each run of two or
/// more consecutive intervals of at most two points becomes one `mixed` row counting its
/// labels. (The same rule as the terminal summary; the full list is in the file.)
fn compact_intervals(intervals: &[Interval]) -> Vec<Interval> {
    crate::summary::merge_short_runs(intervals, MAX_ROWS_PER_BRANCH, |run| {
        let mut counts: Vec<(&str, usize)> = Vec::new();
        for iv in run {
            match counts.iter_mut().find(|c| c.0 == iv.label) {
                Some(c) => c.1 += iv.points,
                None => counts.push((&iv.label, iv.points)),
            }
        }
        counts.sort_by_key(|c| std::cmp::Reverse(c.1));
        let labels: Vec<String> = counts.iter().map(|(l, n)| format!("{l} ×{n}")).collect();
        Interval {
            branch: run[0].branch.clone(),
            from: run[0].from,
            to: run[run.len() - 1].to,
            label: format!("mixed: {}", labels.join(", ")),
            points: run.iter().map(|iv| iv.points).sum(),
        }
    })
}

/// Branches with more intervals than this are shown with their short runs merged.
const MAX_ROWS_PER_BRANCH: usize = 12;

/// The zones as a report table; the rpm and mesh-frequency columns only when known.
pub fn zones_table(zones: &[Zone]) -> Table {
    let physical = zones.iter().any(|z| z.from.rpm.is_some());
    let axis = zones.first().map_or("axis", |z| z.axis.as_str());
    let mut header = vec![
        "branch".to_string(),
        format!("{axis} from"),
        format!("{axis} to"),
        "clear below".into(),
        "clear above".into(),
    ];
    if physical {
        header.extend(["rpm".into(), "mesh Hz".into()]);
    }
    let with_risk = zones.iter().any(|z| z.risk.is_some());
    header.extend(["points".into(), "regimes".into(), "contact".into()]);
    if with_risk {
        header.push("risk (starts)".into());
    }
    let with_edges = zones
        .iter()
        .any(|z| !z.edges_below.is_empty() || !z.edges_above.is_empty());
    if with_edges {
        header.push("located edges".into());
    }
    let span = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => format!("{a:.0}–{b:.0}"),
        _ => "-".to_string(),
    };
    let rows = zones
        .iter()
        .map(|z| {
            let mut branch = z.branch.clone();
            for (n, v) in &z.fixed {
                branch.push_str(&format!(" {n}={}", num(*v)));
            }
            let mut r = vec![
                branch,
                num(z.from.axis),
                num(z.to.axis),
                z.clear_below.map_or("start".into(), |s| num(s.axis)),
                z.clear_above.map_or("end".into(), |s| num(s.axis)),
            ];
            if physical {
                r.push(span(z.from.rpm, z.to.rpm));
                r.push(span(z.from.mesh_hz, z.to.mesh_hz));
            }
            r.push(z.points.to_string());
            r.push(z.regime_summary());
            r.push(if z.contacts.is_empty() {
                "-".into()
            } else {
                z.contact_summary()
            });
            if with_risk {
                r.push(z.risk.map_or("-".into(), crate::zones::risk_text));
            }
            if with_edges {
                let side = |name: &str, e: &[crate::zones::Edge]| {
                    (!e.is_empty()).then(|| format!("{name}: {}", crate::zones::edges_text(e)))
                };
                let parts: Vec<String> = [side("from", &z.edges_below), side("to", &z.edges_above)]
                    .into_iter()
                    .flatten()
                    .collect();
                r.push(if parts.is_empty() {
                    "-".into()
                } else {
                    parts.join("; ")
                });
            }
            r
        })
        .collect();
    Table { header, rows }
}

fn num(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// The stacked basin fractions of a 1-D `mode = "basins"` run: per point (ascending axis
/// value) its attractors' shares, and the number of attractors along the sweep; `None` without
/// `attractors.parquet` or for other than one axis.
#[allow(clippy::type_complexity)]
fn basin_fractions(
    dir: &Path,
    axes: &[String],
) -> Result<Option<(Vec<f64>, Vec<Vec<Share>>, usize)>, PictureError> {
    let path = dir.join("attractors.parquet");
    if axes.len() != 1 || !path.is_file() {
        return Ok(None);
    }
    let b = crate::output::OpenedFile::open(&path)?.read_all()?;
    let bad = |c: &str| PictureError::Column {
        path: path.clone(),
        column: c.to_string(),
        problem: "missing or of an unexpected type".into(),
    };
    let x = crate::output::column::<Float64Array>(&b, &axes[0]).ok_or_else(|| bad(&axes[0]))?;
    let id =
        crate::output::column::<UInt32Array>(&b, "attractor").ok_or_else(|| bad("attractor"))?;
    let regime = crate::output::column::<StringArray>(&b, "regime").ok_or_else(|| bad("regime"))?;
    let period = crate::output::column::<UInt32Array>(&b, "period").ok_or_else(|| bad("period"))?;
    let frac =
        crate::output::column::<Float64Array>(&b, "fraction").ok_or_else(|| bad("fraction"))?;
    let mut by: Vec<(f64, Vec<Share>)> = Vec::new();
    let mut n_att = 0;
    for r in 0..b.num_rows() {
        let class = RegimeClass::classify(
            Regime::parse(regime.value(r)).unwrap_or(Regime::Unconverged),
            (!period.is_null(r)).then(|| period.value(r)),
        );
        let share = Share {
            attractor: id.value(r),
            fraction: frac.value(r),
            class,
        };
        n_att = n_att.max(id.value(r) as usize + 1);
        match by.iter_mut().find(|(v, _)| *v == x.value(r)) {
            Some((_, list)) => list.push(share),
            None => by.push((x.value(r), vec![share])),
        }
    }
    by.sort_by(|a, b| a.0.total_cmp(&b.0));
    if by.is_empty() {
        return Ok(None);
    }
    let (xs, shares) = by.into_iter().unzip();
    Ok(Some((xs, shares, n_att)))
}

/// Write the pictures and `report.html` of the run in `dir` next to its Parquet files;
/// returns the files written, in order.
pub fn write_all(dir: &Path) -> Result<Vec<PathBuf>, PictureError> {
    let data = load(dir)?;
    let pics = render(&data)?;
    let mut files = Vec::new();
    let mut figures = Vec::new();
    if let Some((raster, _)) = &pics.bifurcation {
        let png = dir.join("bifurcation.png");
        write_png(raster, &png)?;
        // The vector version is drawn again (vector output merges coincident markers).
        let cols = data.bifurcation_columns();
        let svg = dir.join("bifurcation.svg");
        write_bifurcation(&data.bifurcation_plot(&cols), &svg)?;
        figures.push(ReportFigure {
            caption: format!(
                "Bifurcation diagram: Poincaré {} against {}, coloured by regime; the strip \
                 under the axis shows the regime of each point{}",
                data.state,
                data.axes[0],
                if data.several_starts() {
                    " (the one most starts reached)"
                } else {
                    " per sweep direction"
                }
            ),
            source: ImageSource::Embed(png.clone()),
        });
        files.extend([png, svg]);
    }
    for m in &pics.maps {
        let path = dir.join(&m.file);
        write_png(&m.raster, &path)?;
        figures.push(ReportFigure {
            caption: m.caption.clone(),
            source: ImageSource::Embed(path.clone()),
        });
        files.push(path);
    }
    if let Some((plot_x, shares, n_att)) = basin_fractions(dir, &data.axes)? {
        let plot = FractionsPlot {
            x: &plot_x,
            shares: &shares,
            title: format!("Basin fractions against {}", data.axes[0]),
            x_label: data.axes[0].clone(),
            width: 1100,
            height: 600,
        };
        let png = dir.join("fractions.png");
        let svg = dir.join("fractions.svg");
        write_fractions(&plot, &png)?;
        write_fractions(&plot, &svg)?;
        figures.push(ReportFigure {
            caption: format!(
                "Basin fractions: at each {} the share of random starts reaching each of the \
                 {n_att} attractors along the sweep (attractors.parquet), stacked in attractor \
                 order (an attractor keeps its place along the sweep), coloured by its regime",
                data.axes[0]
            ),
            source: ImageSource::Embed(png.clone()),
        });
        files.extend([png, svg]);
    }
    let found = zones(dir)?;
    let mut notes = vec![format!(
        "{} rows over {}; engine {}.",
        data.rows.len(),
        if data.axes.is_empty() {
            "no axis".to_string()
        } else {
            data.axes.join(" × ")
        },
        data.meta("gearsweep.version").unwrap_or("?")
    )];
    if data.axes.len() > 2 {
        notes.push("Pictures are drawn for 1-D and 2-D sweeps only.".into());
    }
    if !data.curves.is_empty() {
        notes.push(format!(
            "{} branches of periodic orbits are drawn over the diagram (solid: stable, dashed: \
             unstable; orbits.parquet), with {} located bifurcations (bifurcations.parquet):",
            data.curves.len(),
            data.bifurcation_lines.len()
        ));
        notes.extend(data.bifurcation_lines.iter().cloned());
    }
    if !found.iter().any(|z| z.from.rpm.is_some()) && !found.is_empty() {
        notes.push(format!(
            "Speed ranges are in units of {}: the spec gives no physical gear data for rpm.",
            found[0].axis
        ));
    }
    let report = HtmlReport {
        title: format!("gearsweep run: {}", data.spec_name()),
        spec_text: data.meta("gearsweep.spec").unwrap_or("").to_string(),
        summary: summary_table(&data),
        figures,
        zones: Some(zones_table(&found)),
        notes,
    };
    let html = dir.join("report.html");
    write_html(&report, &html)?;
    files.push(html);
    Ok(files)
}

/// [`write_all`] for the end of a run: a failure is a warning on stderr, never a failed run
/// (the data files are written and matter more). Returns the files written.
pub(crate) fn write_all_or_warn(dir: &Path) -> Vec<PathBuf> {
    match write_all(dir) {
        Ok(files) => files,
        Err(e) => {
            eprintln!("gearsweep: warning: pictures and report not written: {e}");
            // Leave no half-set behind that could be mistaken for this run's pictures.
            let _ = fs::remove_file(dir.join("report.html"));
            Vec::new()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn majority_prefers_counts_then_later_order() {
        let order = RegimeClass::all();
        let p1 = Some(RegimeClass::Period1);
        let ch = Some(RegimeClass::Chaotic);
        assert_eq!(majority([p1, p1, ch].into_iter(), order), p1);
        assert_eq!(majority([p1, ch].into_iter(), order), ch);
        assert_eq!(majority([None, None].into_iter(), order), None);
        assert_eq!(majority([None, p1].into_iter(), order), p1);
    }

    #[test]
    fn short_intervals_of_a_long_branch_become_one_mixed_row() {
        let iv = |b: &str, from: f64, label: &str, points: usize| Interval {
            branch: b.into(),
            from,
            to: from + 0.01 * (points as f64 - 1.0),
            label: label.into(),
            points,
        };
        let mut v = vec![iv("up", 1.0, "period-1", 20)];
        for k in 0..12 {
            let label = if k % 3 == 0 {
                "chaotic"
            } else {
                "quasi-periodic"
            };
            v.push(iv("up", 2.0 + 0.01 * k as f64, label, 1));
        }
        v.push(iv("up", 3.0, "period-2", 5));
        v.push(iv("down", 3.0, "period-2", 1));
        v.push(iv("down", 2.9, "chaotic", 1));
        let c = compact_intervals(&v);
        assert_eq!(c.len(), 5);
        assert_eq!(c[0], v[0]);
        assert_eq!(c[1].label, "mixed: quasi-periodic ×8, chaotic ×4");
        assert_eq!((c[1].from, c[1].to, c[1].points), (2.0, v[12].to, 12));
        assert_eq!(c[2], v[13]);
        // A short branch is left as it is.
        assert_eq!(&c[3..], &v[14..]);
    }

    #[test]
    fn axis_labels_name_symbol_and_unit() {
        assert_eq!(axis_label("omega_h"), "ω_h (mesh frequency / ω_n)");
        assert_eq!(axis_label("b"), "b (half backlash / b_m)");
        assert_eq!(
            axis_label("kappa1"),
            "κ_1 (mesh stiffness harmonic 1 / k_m)"
        );
        assert_eq!(
            axis_label("phi_e2"),
            "φ_e2 (transmission error phase 2, rad)"
        );
        assert_eq!(axis_label("zeta_xp"), "ζ_xp (support damping ratio)");
        assert_eq!(axis_label("k_yg"), "k_yg (support stiffness / (m_g ω_n²))");
        assert_eq!(axis_label("something"), "something");
    }
}
