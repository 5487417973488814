//! Parquet output: the two datasets of a run, their columns, and atomic streaming writes.
//!
//! A run writes two datasets (plus, while it runs, one part file per chain of each):
//!
//! `regimes.parquet`, one row per (point, branch):
//!
//! | column | type | meaning |
//! | --- | --- | --- |
//! | `point` | u32 | index of the point in the plan (first axis fastest) |
//! | *axis names* (e.g. `omega_h`, `b`) | f64 | the swept values at this point |
//! | `branch` | utf8 | `up` / `down` (continuation) or the start index `0`, `1`, … |
//! | `omega_h`, `rpm`, `mesh_hz` | f64 | physical runs only (`[physical]`): meshing frequency ω_h, pinion speed n_1 [rpm] and mesh frequency [Hz] at this point; a speed that is an axis is not repeated |
//! | `regime` | utf8, null | `periodic`, `quasi-periodic`, `chaotic`, `unbounded`, `unconverged`; null when not analysed |
//! | `period` | u32, null | period in forcing periods when periodic |
//! | `floquet_max`, `orbit_residual` | f64, null | for a periodic row, its orbit refined by shooting: the largest Floquet multiplier modulus (< 1: stable) and the relative residual (≤ 1e-10 when converged); a period that the orbit does not confirm says so in `note` |
//! | `lyapunov_max`, `lyapunov_error` | f64, null | largest exponent per unit τ and its error; for a periodic row whose refined orbit confirms the record (`[analysis] orbit_check = "exponents"`, the default), `ln floquet_max / (period · T)` with error 0; null when not computed |
//! | `lyapunov_band` | f64, null | half-width of the zero band that decided the label, per unit τ: `max(lyapunov_band · error, lyapunov_floor / T)`, the floor a bound on λ·T per forcing period T |
//! | `transient_periods` | u32, null | forcing periods integrated before recording |
//! | `settled` | bool, null | whether the stroboscopic sequence settled within the budget |
//! | `xn_min`, `xn_max`, `xn_rms` | f64, null | range and RMS of the mesh displacement `x_n` |
//! | `contact_drive`, `contact_separation`, `contact_back` | f64, null | shares of recorded time with `x_n > b`, `|x_n| ≤ b`, `x_n < −b` |
//! | `contact_label` | utf8, null | `no-impact`, `single-sided-impact`, `double-sided-impact` |
//! | `peak1_freq`, `peak1_amp` … `peak3_*` | f64, null | dominant lines of the `x_n` spectrum, frequency in units of ω_h |
//! | `steps`, `rhs_evals` | u64, null | integrator work for the point |
//! | `status` | utf8 | `ok`, `unbounded`, `unconverged`, `invalid-params`, `solver-panic` |
//! | `note` | utf8, null | why, when the status is not `ok`, or how the start state was chosen |
//!
//! `poincare.parquet`, one row per recorded stroboscopic point: `point`, the axis columns,
//! `branch`, the physical speed columns (as above, physical runs only), `sample` (u32,
//! 0-based within the point), then the 14 state components in the
//! order of MODEL.md, named [`STATE_COLUMNS`]: `x_p y_p z_p x_g y_g z_g x_n` (displacements)
//! and `v_xp v_yp v_zp v_xg v_yg v_zg v_n` (their τ-derivatives).
//!
//! Every file carries its provenance as key-value metadata (keys `gearsweep.*`: the spec
//! text, the resolved base parameters, the engine version, the integrator and analysis
//! settings; for physical runs [`physical_metadata`]: ω_n and z_1 under the keys that
//! [`crate::zones`] reads, and the conversion's report). Files are written as hidden `.NAME.tmp` files beside their destination, synced,
//! then renamed, so a reader never sees a half-written file; writers stream in row groups.

use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::arrow::array::{
    ArrayRef, BooleanBuilder, Float64Builder, StringBuilder, UInt32Builder, UInt64Builder,
};
use crate::arrow::datatypes::{DataType, Field, Schema, SchemaRef};
use crate::arrow::record_batch::RecordBatch;
use gearsweep_solver::report::{PointReport, Regime};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::schema::types::ColumnPath;

use crate::error::SweepError;
use crate::plan::{Plan, RPM_AXIS};
use crate::zones::{META_OMEGA_N, META_Z1};
use gearsweep_solver::model::physical::SpeedScale;

/// Names of the 14 state columns of `poincare.parquet`, in state order (MODEL.md).
pub const STATE_COLUMNS: [&str; 14] = [
    "x_p", "y_p", "z_p", "x_g", "y_g", "z_g", "x_n", "v_xp", "v_yp", "v_zp", "v_xg", "v_yg",
    "v_zg", "v_n",
];

/// A non-null list-of-f64 column (states, multipliers): what pandas and polars read as lists.
pub(crate) fn list_field(name: &str) -> Field {
    Field::new(
        name,
        DataType::List(Arc::new(Field::new("item", DataType::Float64, true))),
        false,
    )
}

/// Number of spectral peaks written per row.
pub const N_PEAKS: usize = 3;

/// What became of one point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Analysed and classified periodic, quasi-periodic or chaotic.
    Ok,
    /// The response grew past the bound or became non-finite.
    Unbounded,
    /// The transient budget ran out, or the evidence disagreed.
    Unconverged,
    /// The parameters at this point do not make a valid model.
    InvalidParams,
    /// The solver panicked (a bug): the point is recorded, the sweep goes on.
    SolverPanic,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Unbounded => "unbounded",
            Status::Unconverged => "unconverged",
            Status::InvalidParams => "invalid-params",
            Status::SolverPanic => "solver-panic",
        }
    }

    /// The status that goes with an analysed regime.
    pub fn of_regime(regime: Regime) -> Status {
        match regime {
            Regime::Unbounded => Status::Unbounded,
            Regime::Unconverged => Status::Unconverged,
            _ => Status::Ok,
        }
    }
}

/// One row of `regimes.parquet` and its Poincaré points, before encoding.
#[derive(Debug, Clone)]
pub struct PointRecord {
    pub point: u32,
    pub axis_values: Vec<f64>,
    pub branch: String,
    pub status: Status,
    pub note: Option<String>,
    /// The analysis, when the point could be analysed.
    pub report: Option<PointReport>,
}

/// Where the speed of a point comes from in a physical run.
#[derive(Debug, Clone, Copy, PartialEq)]
enum SpeedSource {
    /// The axis of this index is `omega_h`.
    OmegaAxis(usize),
    /// The axis of this index is `rpm`.
    RpmAxis(usize),
    /// No speed axis: every point runs at this ω_h.
    Fixed(f64),
}

/// The physical speed columns of a run: `omega_h`, `rpm` and `mesh_hz`, each unless it is an
/// axis already.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedColumns {
    scale: SpeedScale,
    source: SpeedSource,
}

impl SpeedColumns {
    /// The columns of a run over `axis_names` with conversions `scale`; `base_omega_h` is the
    /// speed when no axis is `omega_h` or `rpm`.
    pub fn new(axis_names: &[String], scale: SpeedScale, base_omega_h: f64) -> SpeedColumns {
        let at = |n: &str| axis_names.iter().position(|a| a == n);
        let source = match (at("omega_h"), at(RPM_AXIS)) {
            (Some(i), _) => SpeedSource::OmegaAxis(i),
            (None, Some(i)) => SpeedSource::RpmAxis(i),
            (None, None) => SpeedSource::Fixed(base_omega_h),
        };
        SpeedColumns { scale, source }
    }

    /// Names of the columns written, in order.
    pub fn names(&self) -> Vec<&'static str> {
        match self.source {
            SpeedSource::OmegaAxis(_) => vec![RPM_AXIS, "mesh_hz"],
            SpeedSource::RpmAxis(_) => vec!["omega_h", "mesh_hz"],
            SpeedSource::Fixed(_) => vec!["omega_h", RPM_AXIS, "mesh_hz"],
        }
    }

    /// (ω_h, rpm, mesh Hz) at a point with these axis values.
    pub fn at(&self, axis_values: &[f64]) -> (f64, f64, f64) {
        let value = |i: usize| axis_values.get(i).copied().unwrap_or(f64::NAN);
        let (w, n) = match self.source {
            SpeedSource::OmegaAxis(i) => (value(i), self.scale.rpm_from_omega_h(value(i))),
            SpeedSource::RpmAxis(i) => (self.scale.omega_h_from_rpm(value(i)), value(i)),
            SpeedSource::Fixed(w) => (w, self.scale.rpm_from_omega_h(w)),
        };
        (w, n, self.scale.mesh_hz_from_rpm(n))
    }

    /// The values of [`SpeedColumns::names`] at a point.
    fn values(&self, axis_values: &[f64]) -> Vec<f64> {
        let (w, n, hz) = self.at(axis_values);
        match self.source {
            SpeedSource::OmegaAxis(_) => vec![n, hz],
            SpeedSource::RpmAxis(_) => vec![w, hz],
            SpeedSource::Fixed(_) => vec![w, n, hz],
        }
    }
}

/// Metadata of a physical run (empty for a dimensionless one): ω_n [rad/s] and z_1 under the
/// keys [`crate::zones`] converts with, and the conversion report (`Derived`'s text).
pub fn physical_metadata(plan: &Plan) -> Vec<(String, String)> {
    let Some(ph) = &plan.physical else {
        return Vec::new();
    };
    let scale = ph.scale();
    vec![
        // `{:?}` prints the shortest text that parses back to the same f64.
        (META_OMEGA_N.to_string(), format!("{:?}", scale.omega_n)),
        (META_Z1.to_string(), scale.z_1.to_string()),
        (
            "gearsweep.physical.derived".to_string(),
            ph.derived.to_string(),
        ),
    ]
}

/// The column layout of a run: which axis columns it has, and the physical speed columns.
#[derive(Debug, Clone)]
pub struct Layout {
    axis_names: Vec<String>,
    /// The state columns of `poincare.parquet`: the family's state names.
    state_names: Vec<String>,
    speed: Option<SpeedColumns>,
    regimes: SchemaRef,
    poincare: SchemaRef,
}

impl Layout {
    /// The layout of a plan's run: its axes, and the speed columns when it is physical.
    pub fn for_plan(plan: &Plan) -> Layout {
        let names: Vec<String> = plan.axes.iter().map(|a| a.name.clone()).collect();
        let speed = plan
            .speed_scale()
            .map(|s| SpeedColumns::new(&names, s, plan.base.get("omega_h").unwrap_or(f64::NAN)));
        Layout::with_speed(&names, speed, &plan.family.state_names())
    }

    /// A layout of the bevel pair's states with these axis columns and no speed columns.
    pub fn new(axis_names: &[String]) -> Layout {
        let states: Vec<String> = STATE_COLUMNS.iter().map(|s| s.to_string()).collect();
        Layout::with_speed(axis_names, None, &states)
    }

    /// A layout with these axis columns, when given physical speed columns, and these state
    /// columns.
    pub fn with_speed(
        axis_names: &[String],
        speed: Option<SpeedColumns>,
        state_names: &[String],
    ) -> Layout {
        let speed_fields = || {
            speed
                .iter()
                .flat_map(|s| s.names())
                .map(|n| Field::new(n, DataType::Float64, false))
                .collect::<Vec<_>>()
        };
        let axes = || {
            axis_names
                .iter()
                .map(|n| Field::new(n, DataType::Float64, false))
        };
        let f64n = |n: &str| Field::new(n, DataType::Float64, true);

        let mut r = vec![Field::new("point", DataType::UInt32, false)];
        r.extend(axes());
        r.push(Field::new("branch", DataType::Utf8, false));
        r.extend(speed_fields());
        r.push(Field::new("regime", DataType::Utf8, true));
        r.push(Field::new("period", DataType::UInt32, true));
        r.push(f64n("floquet_max"));
        r.push(f64n("orbit_residual"));
        r.push(f64n("lyapunov_max"));
        r.push(f64n("lyapunov_error"));
        r.push(f64n("lyapunov_band"));
        r.push(Field::new("transient_periods", DataType::UInt32, true));
        r.push(Field::new("settled", DataType::Boolean, true));
        for n in ["xn_min", "xn_max", "xn_rms"] {
            r.push(f64n(n));
        }
        for n in ["contact_drive", "contact_separation", "contact_back"] {
            r.push(f64n(n));
        }
        r.push(Field::new("contact_label", DataType::Utf8, true));
        for k in 1..=N_PEAKS {
            r.push(f64n(&format!("peak{k}_freq")));
            r.push(f64n(&format!("peak{k}_amp")));
        }
        r.push(Field::new("steps", DataType::UInt64, true));
        r.push(Field::new("rhs_evals", DataType::UInt64, true));
        r.push(Field::new("status", DataType::Utf8, false));
        r.push(Field::new("note", DataType::Utf8, true));

        let mut p = vec![Field::new("point", DataType::UInt32, false)];
        p.extend(axes());
        p.push(Field::new("branch", DataType::Utf8, false));
        p.extend(speed_fields());
        p.push(Field::new("sample", DataType::UInt32, false));
        p.extend(
            state_names
                .iter()
                .map(|n| Field::new(n, DataType::Float64, false)),
        );

        Layout {
            axis_names: axis_names.to_vec(),
            state_names: state_names.to_vec(),
            speed,
            regimes: Arc::new(Schema::new(r)),
            poincare: Arc::new(Schema::new(p)),
        }
    }

    pub fn axis_names(&self) -> &[String] {
        &self.axis_names
    }
    /// The physical speed columns, when the run is physical.
    pub fn speed_columns(&self) -> Option<&SpeedColumns> {
        self.speed.as_ref()
    }
    fn speed_builders(&self, n: usize) -> Vec<Float64Builder> {
        self.speed
            .iter()
            .flat_map(|s| s.names())
            .map(|_| Float64Builder::with_capacity(n))
            .collect()
    }
    pub fn regimes_schema(&self) -> SchemaRef {
        self.regimes.clone()
    }
    pub fn poincare_schema(&self) -> SchemaRef {
        self.poincare.clone()
    }

    /// Encode the records of one chain as one batch per dataset.
    pub fn encode(
        &self,
        records: &[PointRecord],
    ) -> Result<(RecordBatch, RecordBatch), SweepError> {
        Ok((
            self.encode_regimes(records)?,
            self.encode_poincare(records)?,
        ))
    }

    fn encode_regimes(&self, records: &[PointRecord]) -> Result<RecordBatch, SweepError> {
        let n = records.len();
        let mut point = UInt32Builder::with_capacity(n);
        let mut axes: Vec<Float64Builder> = (0..self.axis_names.len())
            .map(|_| Float64Builder::with_capacity(n))
            .collect();
        let mut branch = StringBuilder::new();
        let mut speed = self.speed_builders(n);
        let mut regime = StringBuilder::new();
        let mut period = UInt32Builder::with_capacity(n);
        let mut floquet = Float64Builder::with_capacity(n);
        let mut orbit_res = Float64Builder::with_capacity(n);
        let mut lyap = Float64Builder::with_capacity(n);
        let mut lyap_err = Float64Builder::with_capacity(n);
        let mut lyap_band = Float64Builder::with_capacity(n);
        let mut transient = UInt32Builder::with_capacity(n);
        let mut settled = BooleanBuilder::with_capacity(n);
        let mut xn = [(); 3].map(|_| Float64Builder::with_capacity(n));
        let mut contact = [(); 3].map(|_| Float64Builder::with_capacity(n));
        let mut contact_label = StringBuilder::new();
        let mut peaks: Vec<Float64Builder> = (0..2 * N_PEAKS)
            .map(|_| Float64Builder::with_capacity(n))
            .collect();
        let mut steps = UInt64Builder::with_capacity(n);
        let mut rhs = UInt64Builder::with_capacity(n);
        let mut status = StringBuilder::new();
        let mut note = StringBuilder::new();

        // NaN means "not computed" in the report; null says so to every reader.
        let finite = |x: f64| if x.is_nan() { None } else { Some(x) };

        for rec in records {
            point.append_value(rec.point);
            for (b, v) in axes.iter_mut().zip(&rec.axis_values) {
                b.append_value(*v);
            }
            branch.append_value(&rec.branch);
            if let Some(s) = &self.speed {
                for (b, v) in speed.iter_mut().zip(s.values(&rec.axis_values)) {
                    b.append_value(v);
                }
            }
            status.append_value(rec.status.as_str());
            note.append_option(rec.note.as_deref());
            match &rec.report {
                Some(r) => {
                    regime.append_value(r.regime.as_str());
                    period.append_option(r.period);
                    floquet.append_option(r.floquet_max);
                    orbit_res.append_option(r.orbit_residual);
                    lyap.append_option(finite(r.lyapunov_max));
                    lyap_err.append_option(finite(r.lyapunov_error));
                    lyap_band.append_option(finite(r.lyapunov_band));
                    transient.append_value(r.transient_periods);
                    settled.append_value(r.settled);
                    xn[0].append_option(finite(r.xn_min));
                    xn[1].append_option(finite(r.xn_max));
                    xn[2].append_option(finite(r.xn_rms));
                    match &r.contact {
                        Some(c) => {
                            contact[0].append_value(c.drive);
                            contact[1].append_value(c.separation);
                            contact[2].append_value(c.back);
                            contact_label.append_value(c.label.as_str());
                        }
                        None => {
                            contact.iter_mut().for_each(|b| b.append_null());
                            contact_label.append_null();
                        }
                    }
                    for k in 0..N_PEAKS {
                        let pk = r.spectral_peaks.get(k);
                        peaks[2 * k].append_option(pk.map(|p| p.frequency));
                        peaks[2 * k + 1].append_option(pk.map(|p| p.amplitude));
                    }
                    steps.append_value(r.stats.accepted);
                    rhs.append_value(r.stats.rhs_evals);
                }
                None => {
                    regime.append_null();
                    period.append_null();
                    floquet.append_null();
                    orbit_res.append_null();
                    lyap.append_null();
                    lyap_err.append_null();
                    lyap_band.append_null();
                    transient.append_null();
                    settled.append_null();
                    xn.iter_mut().for_each(|b| b.append_null());
                    contact.iter_mut().for_each(|b| b.append_null());
                    contact_label.append_null();
                    peaks.iter_mut().for_each(|b| b.append_null());
                    steps.append_null();
                    rhs.append_null();
                }
            }
        }

        let mut cols: Vec<ArrayRef> = vec![Arc::new(point.finish())];
        cols.extend(axes.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        cols.push(Arc::new(branch.finish()));
        cols.extend(speed.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        cols.push(Arc::new(regime.finish()));
        cols.push(Arc::new(period.finish()));
        cols.push(Arc::new(floquet.finish()));
        cols.push(Arc::new(orbit_res.finish()));
        cols.push(Arc::new(lyap.finish()));
        cols.push(Arc::new(lyap_err.finish()));
        cols.push(Arc::new(lyap_band.finish()));
        cols.push(Arc::new(transient.finish()));
        cols.push(Arc::new(settled.finish()));
        cols.extend(xn.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        cols.extend(contact.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        cols.push(Arc::new(contact_label.finish()));
        cols.extend(peaks.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        cols.push(Arc::new(steps.finish()));
        cols.push(Arc::new(rhs.finish()));
        cols.push(Arc::new(status.finish()));
        cols.push(Arc::new(note.finish()));
        Ok(RecordBatch::try_new(self.regimes.clone(), cols)?)
    }

    fn encode_poincare(&self, records: &[PointRecord]) -> Result<RecordBatch, SweepError> {
        let mut point = UInt32Builder::new();
        let mut axes: Vec<Float64Builder> = (0..self.axis_names.len())
            .map(|_| Float64Builder::new())
            .collect();
        let mut branch = StringBuilder::new();
        let mut speed = self.speed_builders(0);
        let mut sample = UInt32Builder::new();
        let mut state: Vec<Float64Builder> = (0..self.state_names.len())
            .map(|_| Float64Builder::new())
            .collect();
        for rec in records {
            let Some(r) = &rec.report else { continue };
            // Reports of another dimension cannot be named by these columns; a family's
            // models all have its dimension, so this only guards against a mismatched model.
            if r.dim != self.state_names.len() {
                continue;
            }
            let speed_values = self
                .speed
                .map(|s| s.values(&rec.axis_values))
                .unwrap_or_default();
            for (k, row) in r.poincare.chunks_exact(r.dim).enumerate() {
                point.append_value(rec.point);
                for (b, v) in axes.iter_mut().zip(&rec.axis_values) {
                    b.append_value(*v);
                }
                branch.append_value(&rec.branch);
                for (b, v) in speed.iter_mut().zip(&speed_values) {
                    b.append_value(*v);
                }
                sample.append_value(k as u32);
                for (b, v) in state.iter_mut().zip(row) {
                    b.append_value(*v);
                }
            }
        }
        let mut cols: Vec<ArrayRef> = vec![Arc::new(point.finish())];
        cols.extend(axes.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        cols.push(Arc::new(branch.finish()));
        cols.extend(speed.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        cols.push(Arc::new(sample.finish()));
        cols.extend(state.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        Ok(RecordBatch::try_new(self.poincare.clone(), cols)?)
    }
}

/// Writer settings shared by every file of a run.
pub fn writer_properties(metadata: &[(String, String)], row_group_rows: usize) -> WriterProperties {
    let mut b = WriterProperties::builder()
        // Dictionaries pay only for the few-valued text columns; for the floats (all distinct)
        // they would cost memory and time before falling back to plain encoding.
        .set_dictionary_enabled(false);
    for c in ["branch", "regime", "contact_label", "status", "note"] {
        b = b.set_column_dictionary_enabled(ColumnPath::from(c), true);
    }
    b.set_compression(Compression::SNAPPY)
        .set_max_row_group_row_count(Some(row_group_rows.max(1)))
        .set_key_value_metadata(Some(
            metadata
                .iter()
                .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
                .collect(),
        ))
        .build()
}

/// The hidden temporary name beside `path` (readers of a dataset folder skip dot-files).
fn tmp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp"))
}

/// A Parquet file being written aside; it appears under its name only on [`commit`].
///
/// [`commit`]: AtomicParquet::commit
pub struct AtomicParquet {
    writer: Option<ArrowWriter<File>>,
    tmp: PathBuf,
    path: PathBuf,
}

impl AtomicParquet {
    pub fn create(
        path: &Path,
        schema: SchemaRef,
        props: WriterProperties,
    ) -> Result<AtomicParquet, SweepError> {
        let tmp = tmp_path(path);
        let file = File::create(&tmp).map_err(|e| SweepError::io(&tmp, e))?;
        let writer = ArrowWriter::try_new(file, schema, Some(props))
            .map_err(|e| SweepError::parquet(&tmp, e))?;
        Ok(AtomicParquet {
            writer: Some(writer),
            tmp,
            path: path.to_path_buf(),
        })
    }

    pub fn write(&mut self, batch: &RecordBatch) -> Result<(), SweepError> {
        if let Some(w) = self.writer.as_mut() {
            w.write(batch)
                .map_err(|e| SweepError::parquet(&self.tmp, e))?;
        }
        Ok(())
    }

    /// Finish the file, sync it to disk, and rename it into place.
    pub fn commit(self) -> Result<PathBuf, SweepError> {
        self.commit_with(&[])
    }

    /// [`AtomicParquet::commit`], adding key-value metadata known only at the end (a chain's
    /// checkpoint: where it goes on).
    pub fn commit_with(mut self, extra: &[(String, String)]) -> Result<PathBuf, SweepError> {
        let mut writer = self.writer.take().expect("commit is called once");
        for (k, v) in extra {
            writer.append_key_value_metadata(KeyValue::new(k.clone(), v.clone()));
        }
        let file = writer
            .into_inner()
            .map_err(|e| SweepError::parquet(&self.tmp, e))?;
        file.sync_all().map_err(|e| SweepError::io(&self.tmp, e))?;
        drop(file);
        fs::rename(&self.tmp, &self.path).map_err(|e| SweepError::io(&self.path, e))?;
        sync_dir(&self.path);
        Ok(self.path.clone())
    }
}

impl Drop for AtomicParquet {
    fn drop(&mut self) {
        // Not committed (an error or a panic on the way): leave no temporary behind.
        if self.writer.take().is_some() {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// Make a rename durable by syncing its directory (best effort: not every platform allows it).
fn sync_dir(path: &Path) {
    if let Some(dir) = path.parent() {
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
}

/// Write `batch` alone into `path`, atomically.
pub fn write_file(
    path: &Path,
    batch: &RecordBatch,
    props: WriterProperties,
) -> Result<(), SweepError> {
    let mut w = AtomicParquet::create(path, batch.schema(), props)?;
    w.write(batch)?;
    w.commit()?;
    Ok(())
}

/// The `gearsweep.*` (and any other) key-value metadata of a Parquet file.
pub fn read_metadata(path: &Path) -> Result<Vec<(String, String)>, SweepError> {
    let file = File::open(path).map_err(|e| SweepError::io(path, e))?;
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| SweepError::parquet(path, e))?;
    Ok(kv_of(&builder))
}

fn kv_of<T>(
    builder: &parquet::arrow::arrow_reader::ArrowReaderBuilder<T>,
) -> Vec<(String, String)> {
    builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .map(|kv| {
            kv.iter()
                .map(|e| (e.key.clone(), e.value.clone().unwrap_or_default()))
                .collect()
        })
        .unwrap_or_default()
}

/// Column `name` of `batch` as the array type `T` (`None` if missing or of another type).
pub fn column<'a, T: 'static>(batch: &'a RecordBatch, name: &str) -> Option<&'a T> {
    batch
        .column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
}

/// A Parquet file opened for streaming reads, with its metadata.
pub struct OpenedFile {
    pub metadata: Vec<(String, String)>,
    pub schema: SchemaRef,
    pub rows: u64,
    reader: parquet::arrow::arrow_reader::ParquetRecordBatchReader,
    path: PathBuf,
}

impl OpenedFile {
    pub fn open(path: &Path) -> Result<OpenedFile, SweepError> {
        let file = File::open(path).map_err(|e| SweepError::io(path, e))?;
        let builder = ParquetRecordBatchReaderBuilder::try_new(file)
            .map_err(|e| SweepError::parquet(path, e))?;
        let metadata = kv_of(&builder);
        let schema = builder.schema().clone();
        let rows = builder.metadata().file_metadata().num_rows().max(0) as u64;
        let reader = builder
            .with_batch_size(8192)
            .build()
            .map_err(|e| SweepError::parquet(path, e))?;
        Ok(OpenedFile {
            metadata,
            schema,
            rows,
            reader,
            path: path.to_path_buf(),
        })
    }

    /// The value of metadata key `key`.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// The rest of the file as one batch (small files: tests, scripts, modest sweeps).
    pub fn read_all(mut self) -> Result<RecordBatch, SweepError> {
        let mut batches = Vec::new();
        while let Some(b) = self.next_batch()? {
            batches.push(b);
        }
        crate::arrow::compute::concat_batches(&self.schema, &batches).map_err(|e| {
            SweepError::Arrow {
                path: self.path.clone(),
                source: e,
            }
        })
    }

    /// The next batch, or `None` at the end.
    pub fn next_batch(&mut self) -> Result<Option<RecordBatch>, SweepError> {
        match self.reader.next() {
            None => Ok(None),
            Some(Ok(b)) => Ok(Some(b)),
            Some(Err(e)) => Err(SweepError::Arrow {
                path: self.path.clone(),
                source: e,
            }),
        }
    }
}
