//! Speed ranges to avoid, read from a run's `regimes.parquet`.
//!
//! A point is *flagged* when its response is not period-1 (another period, quasi-periodic,
//! chaotic, unbounded, unconverged, or not analysed at all: a point we know nothing about is
//! no safe speed), or when the teeth separate (contact label other than `no-impact`). A
//! [`Zone`] is a maximal run of consecutive flagged points along the speed axis, for one
//! branch (and, in a 2-D sweep, one value of the other axes), with the regimes and contact
//! labels it contains. Its edges are the first and last flagged values; the true boundary lies
//! between them and the neighbouring clear points, reported as `clear_below`/`clear_above`.
//!
//! The speed axis is `omega_h` when swept, else `rpm` or `n_1`, else the first axis. Values
//! are converted to pinion rpm and mesh frequency when the run was physical: from an `rpm`
//! column of the file, from the metadata keys [`META_OMEGA_N`] (ω_n in rad/s) and
//! [`META_Z1`] (pinion teeth), or from a [`SpeedScale`] given by the caller.

use std::collections::HashMap;
use std::fmt;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::arrow::array::{
    Array, ArrayRef, Float64Array, Float64Builder, StringArray, StringBuilder, UInt32Array,
    UInt64Builder,
};
use crate::arrow::datatypes::{DataType, Field, Schema};
use crate::arrow::record_batch::RecordBatch;
use gearsweep_solver::model::physical::SpeedScale;

use crate::error::SweepError;
use crate::output::{write_file, writer_properties, OpenedFile};

/// Metadata key of ω_n [rad/s] in a physical run's Parquet files (decimal text).
pub const META_OMEGA_N: &str = "gearsweep.physical.omega_n";
/// Metadata key of the pinion tooth number z_1 (decimal text).
pub const META_Z1: &str = "gearsweep.physical.z_1";

/// Why the zones of a run cannot be computed or written.
#[derive(Debug, thiserror::Error)]
pub enum ZoneError {
    #[error(
        "{}: no regimes.parquet (a sharded run? merge it first: `gearsweep merge DIR`)",
        .0.display()
    )]
    NotFound(PathBuf),
    #[error(transparent)]
    Sweep(#[from] SweepError),
    #[error("{}: column `{column}`: {problem}", path.display())]
    Column {
        path: PathBuf,
        column: String,
        problem: String,
    },
    #[error("{}: metadata `{key}` = `{value}`: {problem}", path.display())]
    Metadata {
        path: PathBuf,
        key: String,
        value: String,
        problem: String,
    },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// A position along the speed axis, in the axis's units and, when known, in machine units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Speed {
    /// Value of the speed axis (e.g. ω_h).
    pub axis: f64,
    /// Pinion speed [rpm].
    pub rpm: Option<f64>,
    /// Mesh frequency [Hz].
    pub mesh_hz: Option<f64>,
}

/// A maximal run of consecutive flagged points of one branch (and row of a 2-D sweep).
#[derive(Debug, Clone, PartialEq)]
pub struct Zone {
    pub branch: String,
    /// Name of the speed axis.
    pub axis: String,
    /// Values of the other axes on this line of a 2-D sweep (empty for 1-D).
    pub fixed: Vec<(String, f64)>,
    /// First and last flagged point (ascending axis order).
    pub from: Speed,
    pub to: Speed,
    /// The nearest clear points outside the zone; `None` at the end of the sweep.
    pub clear_below: Option<Speed>,
    pub clear_above: Option<Speed>,
    /// Points in the zone, those not period-1, and those where the teeth separate.
    pub points: usize,
    pub not_period1: usize,
    pub separating: usize,
    /// Regime labels (`period-N`, `quasi-periodic`, `chaotic`, …, or the status of a point
    /// that was not analysed) with their point counts, in order of first appearance.
    pub regimes: Vec<(String, usize)>,
    /// Contact labels with their point counts, in order of first appearance.
    pub contacts: Vec<(String, usize)>,
    /// With a basin survey next to the sweep (`attractors.parquet`, `mode = "basins"`): the
    /// smallest and largest share, over the zone's points, of starts that end on an attractor
    /// that is not period-1 or whose teeth separate: the risk that a start-up or disturbance
    /// lands there.
    pub risk: Option<(f64, f64)>,
    /// With located bifurcations next to the sweep (`bifurcations.parquet`, `mode = "orbits"`):
    /// those between the nearest clear point and the zone's first (last) point, which place the
    /// zone's lower (upper) edge exactly instead of to the grid step.
    pub edges_below: Vec<Edge>,
    pub edges_above: Vec<Edge>,
}

/// A located bifurcation at a zone's edge.
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    /// `fold`, `period-doubling`, `neimark-sacker`, `grazing`, `branch-point`.
    pub kind: String,
    /// Period of the orbit it is located on.
    pub period: u32,
    /// Where, on the speed axis.
    pub at: f64,
}

impl Edge {
    pub fn text(&self) -> String {
        format!("{} (period {}) at {:.7}", self.kind, self.period, self.at)
    }
}

/// Edges as one text: `fold (period 1) at 1.8702400; grazing (period 1) at 1.8573194`.
pub fn edges_text(edges: &[Edge]) -> String {
    edges.iter().map(Edge::text).collect::<Vec<_>>().join("; ")
}

fn joined(v: &[(String, usize)]) -> String {
    v.iter()
        .map(|(l, n)| format!("{l} ×{n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

impl Zone {
    /// `period-2 ×3, chaotic ×5`.
    pub fn regime_summary(&self) -> String {
        joined(&self.regimes)
    }
    /// `double-sided-impact ×8`.
    pub fn contact_summary(&self) -> String {
        joined(&self.contacts)
    }
    fn fixed_text(&self) -> String {
        self.fixed
            .iter()
            .map(|(n, v)| format!("{n}={v}"))
            .collect::<Vec<_>>()
            .join(";")
    }
}

/// One row of `regimes.parquet`, reduced to what the zones need.
struct Row {
    axis: f64,
    rpm: Option<f64>,
    label: String,
    contact: Option<String>,
    flagged_regime: bool,
    flagged_contact: bool,
}

/// The zones of the run in `dir` (a run folder, or a `regimes.parquet` path), converting to
/// rpm from the file's own `rpm` column or metadata when it has them.
pub fn zones(dir: &Path) -> Result<Vec<Zone>, ZoneError> {
    zones_with(dir, None)
}

/// As [`zones`], with a speed conversion to use when the file carries none (the file's own
/// conversion wins: it was written with the run).
pub fn zones_with(dir: &Path, scale: Option<SpeedScale>) -> Result<Vec<Zone>, ZoneError> {
    let path = if dir.is_dir() {
        dir.join("regimes.parquet")
    } else {
        dir.to_path_buf()
    };
    if !path.is_file() {
        return Err(ZoneError::NotFound(dir.to_path_buf()));
    }
    let mut file = OpenedFile::open(&path)?;
    let scale = match scale_from_metadata(&file, &path)? {
        Some(s) => Some(s),
        None => scale,
    };

    // Axis columns sit between `point` and `branch` (output.rs).
    let names: Vec<String> = file
        .schema
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .collect();
    let (Some(p0), Some(b0)) = (
        names.iter().position(|n| n == "point"),
        names.iter().position(|n| n == "branch"),
    ) else {
        return Err(ZoneError::Column {
            path,
            column: "point/branch".into(),
            problem: "missing: not a gearsweep regimes file".into(),
        });
    };
    let axes: Vec<String> = names[p0 + 1..b0.max(p0 + 1)].to_vec();
    let speed = ["omega_h", "rpm", "n_1"]
        .iter()
        .find_map(|s| axes.iter().position(|a| a == s))
        .unwrap_or(0);
    let Some(axis_name) = axes.get(speed).cloned() else {
        return Err(ZoneError::Column {
            path,
            column: "axis".into(),
            problem: "the file has no axis column".into(),
        });
    };
    let axis_is_rpm = axis_name == "rpm" || axis_name == "n_1";
    let rpm_column = names.iter().any(|n| n == "rpm") && !axis_is_rpm;

    // Lines of the sweep: (branch, other axis values) in order of first appearance.
    let mut lines: Vec<(String, Vec<f64>, Vec<Row>)> = Vec::new();
    let mut index: HashMap<(String, Vec<u64>), usize> = HashMap::new();
    while let Some(batch) = file.next_batch()? {
        let axis_cols: Vec<&Float64Array> = axes
            .iter()
            .map(|a| f64_col(&batch, a, &path))
            .collect::<Result<_, _>>()?;
        let branch = str_col(&batch, "branch", &path)?;
        let regime = str_col(&batch, "regime", &path)?;
        let period = u32_col(&batch, "period", &path)?;
        let contact = str_col(&batch, "contact_label", &path)?;
        let status = str_col(&batch, "status", &path)?;
        let rpm = if rpm_column {
            Some(f64_col(&batch, "rpm", &path)?)
        } else {
            None
        };
        for i in 0..batch.num_rows() {
            let others: Vec<f64> = (0..axes.len())
                .filter(|&k| k != speed)
                .map(|k| axis_cols[k].value(i))
                .collect();
            let key = (
                branch.value(i).to_string(),
                others.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            );
            let at = *index.entry(key).or_insert_with(|| {
                lines.push((branch.value(i).to_string(), others, Vec::new()));
                lines.len() - 1
            });
            let (label, period1) = if regime.is_null(i) {
                (status.value(i).to_string(), false)
            } else if regime.value(i) == "periodic" && !period.is_null(i) {
                let p = period.value(i);
                (format!("period-{p}"), p == 1)
            } else {
                (regime.value(i).to_string(), false)
            };
            let contact_label = (!contact.is_null(i)).then(|| contact.value(i).to_string());
            lines[at].2.push(Row {
                axis: axis_cols[speed].value(i),
                rpm: rpm.and_then(|c| (!c.is_null(i)).then(|| c.value(i))),
                flagged_regime: !period1,
                // No contact analysis says nothing about separation: not flagged for it.
                flagged_contact: contact_label.as_deref().is_some_and(|c| c != "no-impact"),
                label,
                contact: contact_label,
            });
        }
    }

    let other_names: Vec<String> = (0..axes.len())
        .filter(|&k| k != speed)
        .map(|k| axes[k].clone())
        .collect();
    let speed_of = |r: &Row| -> Speed {
        let rpm = if axis_is_rpm {
            Some(r.axis)
        } else if r.rpm.is_some() {
            r.rpm
        } else if axis_name == "omega_h" {
            scale.map(|s| s.rpm_from_omega_h(r.axis))
        } else {
            None
        };
        let mesh_hz = match (axis_name == "omega_h", scale, rpm) {
            (true, Some(s), _) => Some(s.mesh_hz_from_omega_h(r.axis)),
            (_, Some(s), Some(n)) => Some(s.mesh_hz_from_rpm(n)),
            _ => None,
        };
        Speed {
            axis: r.axis,
            rpm,
            mesh_hz,
        }
    };

    let mut out = Vec::new();
    for (branch, others, mut rows) in lines {
        rows.sort_by(|a, b| a.axis.total_cmp(&b.axis));
        let fixed: Vec<(String, f64)> = other_names.iter().cloned().zip(others).collect();
        let mut k = 0;
        while k < rows.len() {
            let flagged = |r: &Row| r.flagged_regime || r.flagged_contact;
            if !flagged(&rows[k]) {
                k += 1;
                continue;
            }
            let start = k;
            while k < rows.len() && flagged(&rows[k]) {
                k += 1;
            }
            let run = &rows[start..k];
            let mut regimes: Vec<(String, usize)> = Vec::new();
            let mut contacts: Vec<(String, usize)> = Vec::new();
            for r in run {
                count(&mut regimes, &r.label);
                if let Some(c) = &r.contact {
                    count(&mut contacts, c);
                }
            }
            out.push(Zone {
                branch: branch.clone(),
                axis: axis_name.clone(),
                fixed: fixed.clone(),
                from: speed_of(&run[0]),
                to: speed_of(&run[run.len() - 1]),
                clear_below: start.checked_sub(1).map(|j| speed_of(&rows[j])),
                clear_above: rows.get(k).map(speed_of),
                points: run.len(),
                not_period1: run.iter().filter(|r| r.flagged_regime).count(),
                separating: run.iter().filter(|r| r.flagged_contact).count(),
                regimes,
                contacts,
                risk: None,
                edges_below: Vec::new(),
                edges_above: Vec::new(),
            });
        }
    }
    if let Some(located) = located_bifurcations(dir, &axis_name)? {
        let between = |keep: &dyn Fn(f64) -> bool| -> Vec<Edge> {
            let mut v: Vec<Edge> = located.iter().filter(|e| keep(e.at)).cloned().collect();
            v.sort_by(|a, b| a.at.total_cmp(&b.at));
            v
        };
        for z in &mut out {
            if let Some(b) = z.clear_below {
                z.edges_below = between(&|x| x > b.axis && x <= z.from.axis);
            }
            if let Some(a) = z.clear_above {
                z.edges_above = between(&|x| x >= z.to.axis && x < a.axis);
            }
        }
    }
    if let Some(risk) = basin_risk(dir, &axes)? {
        for z in &mut out {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for (values, r) in &risk {
                let on_line = z.fixed.iter().all(|(n, v)| {
                    axes.iter()
                        .position(|a| a == n)
                        .is_some_and(|k| values[k] == *v)
                });
                let x = values[speed];
                if on_line && x >= z.from.axis && x <= z.to.axis {
                    lo = lo.min(*r);
                    hi = hi.max(*r);
                }
            }
            z.risk = (lo <= hi).then_some((lo, hi));
        }
    }
    Ok(out)
}

/// The bifurcations located along `axis` in `dir/bifurcations.parquet` (1-D `mode = "orbits"`
/// runs), or `None` without that file.
fn located_bifurcations(dir: &Path, axis: &str) -> Result<Option<Vec<Edge>>, ZoneError> {
    let path = dir.join("bifurcations.parquet");
    if !dir.is_dir() || !path.is_file() {
        return Ok(None);
    }
    let mut file = OpenedFile::open(&path)?;
    let mut out = Vec::new();
    while let Some(batch) = file.next_batch()? {
        let kind = str_col(&batch, "type", &path)?;
        let period = u32_col(&batch, "period", &path)?;
        let at = f64_col(&batch, axis, &path)?;
        for i in 0..batch.num_rows() {
            out.push(Edge {
                kind: kind.value(i).to_string(),
                period: period.value(i),
                at: at.value(i),
            });
        }
    }
    Ok(Some(out))
}

/// A surveyed point's axis values and its risk.
type PointRisk = (Vec<f64>, f64);

/// Per surveyed point (its axis values, in `axes` order): the share of starts ending on an
/// attractor that is not period-1 or separates the teeth, from `attractors.parquet` in `dir`.
fn basin_risk(dir: &Path, axes: &[String]) -> Result<Option<Vec<PointRisk>>, ZoneError> {
    let path = dir.join("attractors.parquet");
    if !dir.is_dir() || !path.is_file() {
        return Ok(None);
    }
    let mut file = OpenedFile::open(&path)?;
    let mut out: Vec<PointRisk> = Vec::new();
    let mut index: HashMap<Vec<u64>, usize> = HashMap::new();
    while let Some(batch) = file.next_batch()? {
        let cols: Vec<&Float64Array> = axes
            .iter()
            .map(|a| f64_col(&batch, a, &path))
            .collect::<Result<_, _>>()?;
        let regime = str_col(&batch, "regime", &path)?;
        let period = u32_col(&batch, "period", &path)?;
        let contact = str_col(&batch, "contact_label", &path)?;
        let fraction = f64_col(&batch, "fraction", &path)?;
        for i in 0..batch.num_rows() {
            let values: Vec<f64> = cols.iter().map(|c| c.value(i)).collect();
            let at = *index
                .entry(values.iter().map(|v| v.to_bits()).collect())
                .or_insert_with(|| {
                    out.push((values, 0.0));
                    out.len() - 1
                });
            let period1 =
                regime.value(i) == "periodic" && !period.is_null(i) && period.value(i) == 1;
            let separates = !contact.is_null(i) && contact.value(i) != "no-impact";
            if !period1 || separates {
                out[at].1 += fraction.value(i);
            }
        }
    }
    Ok(Some(out))
}

fn count(v: &mut Vec<(String, usize)>, label: &str) {
    match v.iter_mut().find(|(l, _)| l == label) {
        Some((_, n)) => *n += 1,
        None => v.push((label.to_string(), 1)),
    }
}

fn scale_from_metadata(file: &OpenedFile, path: &Path) -> Result<Option<SpeedScale>, ZoneError> {
    let (Some(w), Some(z)) = (file.meta(META_OMEGA_N), file.meta(META_Z1)) else {
        return Ok(None);
    };
    let bad = |key: &str, value: &str, problem: String| ZoneError::Metadata {
        path: path.to_path_buf(),
        key: key.to_string(),
        value: value.to_string(),
        problem,
    };
    let omega_n: f64 = w
        .trim()
        .parse()
        .map_err(|_| bad(META_OMEGA_N, w, "not a number".into()))?;
    let z_1: u32 = z
        .trim()
        .parse()
        .map_err(|_| bad(META_Z1, z, "not a whole number".into()))?;
    SpeedScale::new(omega_n, z_1)
        .map(Some)
        .map_err(|e| bad(META_OMEGA_N, w, e.to_string()))
}

fn column<'a, T: 'static>(
    batch: &'a RecordBatch,
    name: &str,
    path: &Path,
    ty: &str,
) -> Result<&'a T, ZoneError> {
    let c = batch
        .column_by_name(name)
        .ok_or_else(|| ZoneError::Column {
            path: path.to_path_buf(),
            column: name.to_string(),
            problem: "missing".into(),
        })?;
    c.as_any()
        .downcast_ref::<T>()
        .ok_or_else(|| ZoneError::Column {
            path: path.to_path_buf(),
            column: name.to_string(),
            problem: format!("expected {ty}, found {}", c.data_type()),
        })
}

fn f64_col<'a>(b: &'a RecordBatch, n: &str, p: &Path) -> Result<&'a Float64Array, ZoneError> {
    column(b, n, p, "f64")
}
fn str_col<'a>(b: &'a RecordBatch, n: &str, p: &Path) -> Result<&'a StringArray, ZoneError> {
    column(b, n, p, "utf8")
}
fn u32_col<'a>(b: &'a RecordBatch, n: &str, p: &Path) -> Result<&'a UInt32Array, ZoneError> {
    column(b, n, p, "u32")
}

/// Columns of the zones table (CSV header and Parquet schema, in this order).
pub const ZONE_COLUMNS: [&str; 20] = [
    "branch",
    "fixed",
    "axis",
    "from",
    "to",
    "rpm_from",
    "rpm_to",
    "mesh_hz_from",
    "mesh_hz_to",
    "clear_below",
    "clear_above",
    "rpm_clear_below",
    "rpm_clear_above",
    "points",
    "not_period1",
    "separating",
    "regimes",
    "contacts",
    "first_regime",
    "first_contact",
];

/// Columns added after [`ZONE_COLUMNS`] when the run has a basin survey (`mode = "basins"`):
/// the smallest and largest share of starts at the zone's points that end on a non-period-1
/// or impacting attractor ([`Zone::risk`]).
pub const RISK_COLUMNS: [&str; 2] = ["risk_min", "risk_max"];

/// Columns added (after any [`RISK_COLUMNS`]) when the run has located bifurcations
/// (`mode = "orbits"`): [`Zone::edges_below`] and [`Zone::edges_above`] as text.
pub const EDGE_COLUMNS: [&str; 2] = ["edge_below", "edge_above"];

fn has_edges(zones: &[Zone]) -> bool {
    zones
        .iter()
        .any(|z| !z.edges_below.is_empty() || !z.edges_above.is_empty())
}

/// Numbers of one zone in [`ZONE_COLUMNS`] order 3..=12 (`None` = unknown).
fn numbers(z: &Zone) -> [Option<f64>; 10] {
    [
        Some(z.from.axis),
        Some(z.to.axis),
        z.from.rpm,
        z.to.rpm,
        z.from.mesh_hz,
        z.to.mesh_hz,
        z.clear_below.map(|s| s.axis),
        z.clear_above.map(|s| s.axis),
        z.clear_below.and_then(|s| s.rpm),
        z.clear_above.and_then(|s| s.rpm),
    ]
}

/// Quote a CSV field when it needs it (RFC 4180).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Write the zones as CSV (header [`ZONE_COLUMNS`]; empty fields for unknowns).
pub fn write_csv(zones: &[Zone], path: &Path) -> Result<(), ZoneError> {
    let io = |source| ZoneError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut text = ZONE_COLUMNS.join(",");
    let with_risk = zones.iter().any(|z| z.risk.is_some());
    if with_risk {
        text.push_str(&RISK_COLUMNS.map(|c| format!(",{c}")).concat());
    }
    let with_edges = has_edges(zones);
    if with_edges {
        text.push_str(&EDGE_COLUMNS.map(|c| format!(",{c}")).concat());
    }
    text.push('\n');
    for z in zones {
        let mut f: Vec<String> = vec![
            csv_field(&z.branch),
            csv_field(&z.fixed_text()),
            csv_field(&z.axis),
        ];
        f.extend(
            numbers(z)
                .iter()
                .map(|v| v.map_or(String::new(), |x| format!("{x}"))),
        );
        f.push(z.points.to_string());
        f.push(z.not_period1.to_string());
        f.push(z.separating.to_string());
        f.push(csv_field(&z.regime_summary()));
        f.push(csv_field(&z.contact_summary()));
        f.push(csv_field(z.regimes.first().map_or("", |r| r.0.as_str())));
        f.push(csv_field(z.contacts.first().map_or("", |c| c.0.as_str())));
        if with_risk {
            let (lo, hi) = z.risk.map_or((String::new(), String::new()), |(a, b)| {
                (format!("{a}"), format!("{b}"))
            });
            f.extend([lo, hi]);
        }
        if with_edges {
            f.push(csv_field(&edges_text(&z.edges_below)));
            f.push(csv_field(&edges_text(&z.edges_above)));
        }
        text.push_str(&f.join(","));
        text.push('\n');
    }
    let mut file = fs::File::create(path).map_err(io)?;
    file.write_all(text.as_bytes()).map_err(io)?;
    file.sync_all().map_err(io)
}

/// Write the zones as Parquet (columns [`ZONE_COLUMNS`]; nulls for unknowns), atomically.
pub fn write_parquet(zones: &[Zone], path: &Path) -> Result<(), ZoneError> {
    let mut fields = vec![
        Field::new("branch", DataType::Utf8, false),
        Field::new("fixed", DataType::Utf8, false),
        Field::new("axis", DataType::Utf8, false),
    ];
    for (k, name) in ZONE_COLUMNS[3..13].iter().enumerate() {
        fields.push(Field::new(*name, DataType::Float64, k >= 2));
    }
    for name in &ZONE_COLUMNS[13..16] {
        fields.push(Field::new(*name, DataType::UInt64, false));
    }
    for name in &ZONE_COLUMNS[16..] {
        fields.push(Field::new(*name, DataType::Utf8, false));
    }
    let with_risk = zones.iter().any(|z| z.risk.is_some());
    if with_risk {
        for name in RISK_COLUMNS {
            fields.push(Field::new(name, DataType::Float64, true));
        }
    }
    let with_edges = has_edges(zones);
    if with_edges {
        for name in EDGE_COLUMNS {
            fields.push(Field::new(name, DataType::Utf8, false));
        }
    }
    let schema = Arc::new(Schema::new(fields));

    let mut text: Vec<StringBuilder> = (0..3).map(|_| StringBuilder::new()).collect();
    let mut nums: Vec<Float64Builder> = (0..10).map(|_| Float64Builder::new()).collect();
    let mut counts: Vec<UInt64Builder> = (0..3).map(|_| UInt64Builder::new()).collect();
    let mut labels: Vec<StringBuilder> = (0..4).map(|_| StringBuilder::new()).collect();
    for z in zones {
        text[0].append_value(&z.branch);
        text[1].append_value(z.fixed_text());
        text[2].append_value(&z.axis);
        for (b, v) in nums.iter_mut().zip(numbers(z)) {
            b.append_option(v);
        }
        counts[0].append_value(z.points as u64);
        counts[1].append_value(z.not_period1 as u64);
        counts[2].append_value(z.separating as u64);
        labels[0].append_value(z.regime_summary());
        labels[1].append_value(z.contact_summary());
        labels[2].append_value(z.regimes.first().map_or("", |r| r.0.as_str()));
        labels[3].append_value(z.contacts.first().map_or("", |c| c.0.as_str()));
    }
    let mut cols: Vec<ArrayRef> = Vec::new();
    cols.extend(text.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
    cols.extend(nums.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
    cols.extend(counts.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
    cols.extend(labels.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
    if with_risk {
        cols.push(Arc::new(Float64Array::from_iter(
            zones.iter().map(|z| z.risk.map(|r| r.0)),
        )));
        cols.push(Arc::new(Float64Array::from_iter(
            zones.iter().map(|z| z.risk.map(|r| r.1)),
        )));
    }
    if with_edges {
        cols.push(Arc::new(StringArray::from_iter_values(
            zones.iter().map(|z| edges_text(&z.edges_below)),
        )));
        cols.push(Arc::new(StringArray::from_iter_values(
            zones.iter().map(|z| edges_text(&z.edges_above)),
        )));
    }
    let batch = RecordBatch::try_new(schema, cols).map_err(SweepError::Encode)?;
    let meta = vec![(
        "gearsweep.zones".to_string(),
        "maximal runs of points per branch that are not period-1 or where the teeth separate"
            .to_string(),
    )];
    write_file(path, &batch, writer_properties(&meta, zones.len().max(1)))?;
    Ok(())
}

/// The zones as a text table, for the terminal.
pub struct ZoneTable<'a>(pub &'a [Zone]);

/// A risk range as percentages: `12–40 %`, or `12 %` when both ends agree.
pub fn risk_text((lo, hi): (f64, f64)) -> String {
    if (hi - lo).abs() < 0.0005 {
        format!("{:.1} %", 100.0 * lo)
    } else {
        format!("{:.1}–{:.1} %", 100.0 * lo, 100.0 * hi)
    }
}

fn num(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

fn span(a: Option<f64>, b: Option<f64>, digits: usize) -> String {
    match (a, b) {
        (Some(a), Some(b)) => format!("{a:.digits$}–{b:.digits$}"),
        _ => "-".to_string(),
    }
}

impl fmt::Display for ZoneTable<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Some(first) = self.0.first() else {
            return writeln!(
                f,
                "no speed range to avoid: every point is period-1 with the teeth in contact"
            );
        };
        writeln!(
            f,
            "speed ranges to avoid (not period-1, or teeth separate): {} zone{}",
            self.0.len(),
            if self.0.len() == 1 { "" } else { "s" }
        )?;
        let axis = &first.axis;
        let with_risk = self.0.iter().any(|z| z.risk.is_some());
        writeln!(
            f,
            "{:<8} {:<20} {:<17} {:<15} {:>6}  {}regimes; contact",
            "branch",
            format!("{axis} (clear..)"),
            "rpm",
            "mesh Hz",
            "points",
            if with_risk { "risk; " } else { "" }
        )?;
        for z in self.0 {
            let lo = z.clear_below.map_or("start".into(), |s| num(s.axis));
            let hi = z.clear_above.map_or("end".into(), |s| num(s.axis));
            let branch = if z.fixed.is_empty() {
                z.branch.clone()
            } else {
                format!("{} {}", z.branch, z.fixed_text())
            };
            let risk = match (with_risk, z.risk) {
                (false, _) => String::new(),
                (true, Some(r)) => format!("{}; ", risk_text(r)),
                (true, None) => "-; ".into(),
            };
            writeln!(
                f,
                "{:<8} {:<20} {:<17} {:<15} {:>6}  {risk}{}; {}",
                branch,
                format!("{}–{} ({lo}..{hi})", num(z.from.axis), num(z.to.axis)),
                span(z.from.rpm, z.to.rpm, 0),
                span(z.from.mesh_hz, z.to.mesh_hz, 0),
                z.points,
                z.regime_summary(),
                if z.contacts.is_empty() {
                    "-".to_string()
                } else {
                    z.contact_summary()
                }
            )?;
            for (side, e) in [("from", &z.edges_below), ("to", &z.edges_above)] {
                if !e.is_empty() {
                    writeln!(f, "         located edge {side}: {}", edges_text(e))?;
                }
            }
        }
        Ok(())
    }
}
