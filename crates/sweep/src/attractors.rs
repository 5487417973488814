//! `mode = "basins"`: after the continuation sweep, the coexisting attractors of every point and
//! their basin fractions, with attractors matched between neighbouring points so that one keeps
//! its id along the sweep (global continuation).
//!
//! - **Starts** (`[basins]`): `starts` per point, either random in a `box` of state components
//!   (the others at `run.initial_state`) or a `disturbance` of the attractor reached from
//!   `run.initial_state` (the design operating state; it is attractor 0 of the point, and its
//!   fraction is the basin stability). Start `s` of point `p` is drawn from SplitMix64 seeded by
//!   `seed`, `p` and `s` alone, so the starts do not depend on the thread count.
//! - **Attractors** of a point: [`gearsweep_solver::attractor::survey`], as for a basin image.
//! - **Matching** (the documented rule): each point is compared with its neighbour, the
//!   previous point along the first axis (for the first point of a line of a 2-D sweep, the
//!   first point of the previous line). An attractor with section points matches one of the
//!   neighbour's when the modified Hausdorff distance of their points is at most
//!   `match_tolerance · max(1, size, size′)`; unbounded and unconverged pseudo-attractors
//!   match their own kind. Pairs are taken closest first, each attractor at most once; an
//!   attractor without a match gets a new id (a birth), one of the neighbour's left without a
//!   match has died there. Periods may differ: a period-doubled orbit keeps its parent's id.
//! - **Output**: `attractors.parquet` (point, axis values, `attractor` (global id), `local`,
//!   regime, period, λ, contact, `fraction`, `fraction_error`, `starts`, `match_distance`,
//!   `state`) and `starts.parquet` (point, axis values, start, `initial_state`, `attractor`,
//!   `via`, `periods`), with the run's metadata. Every finished point is a part file in
//!   `parts/`, so a killed run resumes point by point.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::arrow::array::{
    Array, ArrayRef, BooleanArray, Float64Array, Float64Builder, ListArray, ListBuilder,
    StringArray, UInt32Array, UInt64Array,
};
use crate::arrow::datatypes::{DataType, Field, Schema};
use crate::arrow::record_batch::RecordBatch;

use gearsweep_solver::attractor::{
    cloud_distance, fractions, settle_by_shooting_built, survey_from, Attractor, Catalogue,
    Outcome, Via,
};
use gearsweep_solver::classify::Analyzer;
use gearsweep_solver::orbit::{OrbitSettings, Shooting};
use gearsweep_solver::random::SplitMix64;
use gearsweep_solver::report::{ContactLabel, Regime};

use crate::basins::{attractor_label, PoolWorkers};
use crate::error::SweepError;
use crate::output::{column, list_field, writer_properties, OpenedFile};
use crate::plan::{BasinStarts, BasinsPlan, Plan};
use crate::progress::Progress;

/// What the basin stage found, for the run summary.
#[derive(Debug, Clone, Default)]
pub struct BasinsSummary {
    pub points: usize,
    /// Distinct attractors along the sweep (global ids).
    pub attractors: usize,
    /// `(id, label, axis values)` of each attractor born after the first point, and of each
    /// that dies before the last (the last point it is seen at).
    pub births: Vec<(usize, String, Vec<f64>)>,
    pub deaths: Vec<(usize, String, Vec<f64>)>,
    /// Points whose model could not be built, with the reason.
    pub failed: Vec<String>,
    pub points_reused: usize,
    pub files: Vec<PathBuf>,
}

/// One surveyed point.
struct PointSurvey {
    attractors: Vec<Attractor>,
    outcomes: Vec<Outcome>,
    starts: Vec<Vec<f64>>,
}

/// The seed of start `s` at point `p`.
fn start_seed(seed: u64, p: usize, s: usize) -> u64 {
    let mut r = SplitMix64::new(seed ^ 0x6261_7369_6e73_0000);
    let a = r.next_u64();
    a ^ (p as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (s as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)
}

/// The neighbour point attractors are matched against, if any (see the module's rule).
fn neighbour(plan: &Plan, p: usize) -> Option<usize> {
    let n0 = plan.row_len();
    if !p.is_multiple_of(n0) {
        Some(p - 1)
    } else if p >= n0 {
        Some(p - n0)
    } else {
        None
    }
}

pub(crate) fn run(
    plan: &Plan,
    bp: &BasinsPlan,
    out: &Path,
    meta: &[(String, String)],
    opts: &crate::execute::RunOptions,
) -> Result<BasinsSummary, SweepError> {
    let (resume, show_progress) = (opts.resume, opts.progress);
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = opts.threads {
        builder = builder.num_threads(t);
    }
    let pool = builder.build()?;
    let parts = out.join("parts");
    fs::create_dir_all(&parts).map_err(|e| SweepError::io(&parts, e))?;
    let fingerprint = plan.fingerprint();
    let n = plan.n_points();
    let progress = Progress::new(show_progress, (n * bp.starts) as u64, 0);
    let dim = plan.family.state_names().len();
    let mut surveys: Vec<Option<PointSurvey>> = Vec::with_capacity(n);
    let mut summary = BasinsSummary {
        points: n,
        ..BasinsSummary::default()
    };
    let budget = opts.max_basin_points.unwrap_or(usize::MAX);
    let mut computed = 0usize;
    for p in 0..n {
        let part = parts.join(format!("basins-{p:06}.parquet"));
        if resume {
            if let Some(s) = load_part(&part, &fingerprint, dim) {
                progress.inc(bp.starts as u64);
                summary.points_reused += 1;
                surveys.push(Some(s));
                continue;
            }
        }
        let cancelled = opts
            .cancel
            .as_ref()
            .is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed));
        if cancelled || computed >= budget {
            progress.finish();
            return Err(SweepError::Interrupted {
                unit: "points",
                done: p,
                total: n,
                dir: parts,
            });
        }
        computed += 1;
        let model = match plan
            .params_at(p)
            .and_then(|q| plan.family.build(q.as_ref()))
        {
            Ok(m) => m,
            Err(e) => {
                summary
                    .failed
                    .push(format!("point {p} ({:?}): {e}", plan.axis_values(p)));
                progress.inc(bp.starts as u64);
                surveys.push(None);
                continue;
            }
        };
        let (mdim, n_events) = (model.model().dim(), model.model().n_events());
        let analyzer_ok = Analyzer::new(&plan.analysis, &plan.integrator, mdim, n_events);
        if let Err(e) = analyzer_ok {
            summary.failed.push(format!("point {p}: {e}"));
            progress.inc(bp.starts as u64);
            surveys.push(None);
            continue;
        }
        let mut catalogue = Catalogue::new(bp.settings, mdim);
        let starts: Vec<Vec<f64>> = match &bp.source {
            BasinStarts::Box(list) => (0..bp.starts)
                .map(|s| {
                    let mut r = SplitMix64::new(start_seed(bp.seed, p, s));
                    let mut y = plan.initial_state.clone();
                    for &(i, lo, hi) in list {
                        y[i] = lo + (hi - lo) * r.next_f64();
                    }
                    y
                })
                .collect(),
            BasinStarts::Disturbance { size, components } => {
                // The design attractor: the one reached from the initial state, attractor 0.
                let mut a = Analyzer::new(&plan.analysis, &plan.integrator, mdim, n_events)
                    .expect("checked above");
                let mut sh = Shooting::new(&OrbitSettings::default(), mdim, n_events)
                    .expect("default orbit settings are valid");
                let mut r = a.analyze_built(&model, &plan.initial_state);
                settle_by_shooting_built(&mut sh, &model, &mut r);
                catalogue.identify(&r, usize::MAX);
                let design = catalogue.attractors()[0].clone();
                let centre = if design.has_points() {
                    design.state(mdim).to_vec()
                } else {
                    plan.initial_state.clone()
                };
                (0..bp.starts)
                    .map(|s| {
                        let mut r = SplitMix64::new(start_seed(bp.seed, p, s));
                        let mut y = centre.clone();
                        for &i in components {
                            y[i] += size * r.symmetric();
                        }
                        y
                    })
                    .collect()
            }
        };
        let mut workers = PoolWorkers::new(
            &pool,
            &model,
            &starts,
            &plan.analysis,
            &plan.integrator,
            &bp.settings,
            &progress,
        );
        workers.lanes = match opts.lanes {
            crate::execute::Lanes::Auto => crate::execute::simd_lanes(),
            crate::execute::Lanes::On => true,
            crate::execute::Lanes::Off => false,
        };
        let (catalogue, outcomes) = survey_from(catalogue, starts.len(), &workers);
        let s = PointSurvey {
            attractors: catalogue.attractors().to_vec(),
            outcomes,
            starts,
        };
        save_part(&part, &fingerprint, &s, plan.row_group_rows)?;
        surveys.push(Some(s));
    }
    progress.finish();

    // Global ids, point by point against the neighbour.
    let mut ids: Vec<Vec<usize>> = Vec::with_capacity(n);
    let mut dist: Vec<Vec<f64>> = Vec::with_capacity(n);
    let mut next = 0usize;
    for p in 0..n {
        let Some(cur) = &surveys[p] else {
            ids.push(Vec::new());
            dist.push(Vec::new());
            continue;
        };
        let prev = neighbour(plan, p).filter(|&q| surveys[q].is_some());
        let mut mine = vec![usize::MAX; cur.attractors.len()];
        let mut d_of = vec![f64::NAN; cur.attractors.len()];
        if let Some(q) = prev {
            let old = &surveys[q].as_ref().expect("filtered").attractors;
            let mut pairs = Vec::new();
            for (j, b) in cur.attractors.iter().enumerate() {
                for (i, a) in old.iter().enumerate() {
                    if let Some(d) = distance(a, b, dim, bp.match_tolerance) {
                        pairs.push((d, i, j));
                    }
                }
            }
            pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
            let mut used = vec![false; old.len()];
            for (d, i, j) in pairs {
                if !used[i] && mine[j] == usize::MAX {
                    used[i] = true;
                    mine[j] = ids[q][i];
                    d_of[j] = d;
                }
            }
        }
        for m in mine.iter_mut() {
            if *m == usize::MAX {
                *m = next;
                next += 1;
            }
        }
        ids.push(mine);
        dist.push(d_of);
    }
    summary.attractors = next;
    let axis = |p: usize| plan.axis_values(p);
    let mut first = vec![usize::MAX; next];
    let mut last = vec![0usize; next];
    let mut label = vec![String::new(); next];
    for p in 0..n {
        let Some(s) = &surveys[p] else { continue };
        let fr = fractions(&s.outcomes, s.attractors.len());
        for (j, &g) in ids[p].iter().enumerate() {
            if first[g] == usize::MAX {
                first[g] = p;
                label[g] = attractor_label(&s.attractors[j], fr[j].1);
            }
            last[g] = p;
        }
    }
    let first_point = (0..n).find(|&p| surveys[p].is_some()).unwrap_or(0);
    let last_point = (0..n).rev().find(|&p| surveys[p].is_some()).unwrap_or(0);
    for g in 0..next {
        if first[g] != first_point {
            summary.births.push((g, label[g].clone(), axis(first[g])));
        }
        if last[g] != last_point {
            summary.deaths.push((g, label[g].clone(), axis(last[g])));
        }
    }

    let mut meta = meta.to_vec();
    meta.push((
        "gearsweep.basins".into(),
        format!(
            "starts={} seed={} source={:?} match_tolerance={} settings={:?}",
            bp.starts, bp.seed, bp.source, bp.match_tolerance, bp.settings
        ),
    ));
    meta.push((
        "gearsweep.state_names".into(),
        plan.family.state_names().join(","),
    ));
    let names: Vec<String> = plan.axes.iter().map(|a| a.name.clone()).collect();
    let files = vec![
        write_attractors(
            &out.join("attractors.parquet"),
            &meta,
            plan,
            &names,
            &surveys,
            &ids,
            &dist,
        )?,
        write_starts(
            &out.join("starts.parquet"),
            &meta,
            plan,
            &names,
            &surveys,
            &ids,
        )?,
    ];
    for p in 0..n {
        let part = parts.join(format!("basins-{p:06}.parquet"));
        if part.exists() {
            fs::remove_file(&part).map_err(|e| SweepError::io(&part, e))?;
        }
    }
    let _ = fs::remove_dir(&parts);
    summary.files = files;
    Ok(summary)
}

/// The matching distance of `a` (at the neighbour) and `b`, if they may match.
fn distance(a: &Attractor, b: &Attractor, dim: usize, tol: f64) -> Option<f64> {
    match (a.has_points(), b.has_points()) {
        (false, false) => (a.regime == b.regime).then_some(0.0),
        (true, true) => {
            let d = cloud_distance(&a.points, &b.points, dim);
            (d <= tol * a.size.max(b.size).max(1.0)).then_some(d)
        }
        _ => None,
    }
}

fn write(
    path: &Path,
    meta: &[(String, String)],
    rows: usize,
    batch: RecordBatch,
) -> Result<PathBuf, SweepError> {
    crate::output::write_file(path, &batch, writer_properties(meta, rows))?;
    Ok(path.to_path_buf())
}

fn axis_columns(
    plan: &Plan,
    names: &[String],
    points: &[usize],
    fields: &mut Vec<Field>,
    cols: &mut Vec<ArrayRef>,
) {
    fields.push(Field::new("point", DataType::UInt32, false));
    cols.push(Arc::new(UInt32Array::from_iter_values(
        points.iter().map(|&p| p as u32),
    )));
    for (k, name) in names.iter().enumerate() {
        fields.push(Field::new(name, DataType::Float64, false));
        cols.push(Arc::new(Float64Array::from_iter_values(
            points.iter().map(|&p| plan.axis_values(p)[k]),
        )));
    }
}

fn write_attractors(
    path: &Path,
    meta: &[(String, String)],
    plan: &Plan,
    names: &[String],
    surveys: &[Option<PointSurvey>],
    ids: &[Vec<usize>],
    dist: &[Vec<f64>],
) -> Result<PathBuf, SweepError> {
    let dim = plan.family.state_names().len();
    let mut points = Vec::new();
    // (attractor, global id, local id, (starts, fraction, error), match distance)
    type Row<'a> = (&'a Attractor, usize, usize, (usize, f64, f64), f64);
    let mut rows: Vec<Row> = Vec::new();
    for (p, s) in surveys.iter().enumerate() {
        let Some(s) = s else { continue };
        let fr = fractions(&s.outcomes, s.attractors.len());
        for (j, a) in s.attractors.iter().enumerate() {
            points.push(p);
            rows.push((a, ids[p][j], j, fr[j], dist[p][j]));
        }
    }
    let mut fields = Vec::new();
    let mut cols: Vec<ArrayRef> = Vec::new();
    axis_columns(plan, names, &points, &mut fields, &mut cols);
    fields.extend([
        Field::new("attractor", DataType::UInt32, false),
        Field::new("local", DataType::UInt32, false),
    ]);
    cols.extend([
        Arc::new(UInt32Array::from_iter_values(
            rows.iter().map(|r| r.1 as u32),
        )) as ArrayRef,
        Arc::new(UInt32Array::from_iter_values(
            rows.iter().map(|r| r.2 as u32),
        )),
    ]);
    let atts: Vec<&Attractor> = rows.iter().map(|r| r.0).collect();
    let fr: Vec<(usize, f64, f64)> = rows.iter().map(|r| r.3).collect();
    for (f, c) in crate::basins::attractor_columns(&atts, &fr, dim) {
        fields.push(f);
        cols.push(c);
    }
    fields.push(Field::new("match_distance", DataType::Float64, false));
    cols.push(Arc::new(Float64Array::from_iter_values(
        rows.iter().map(|r| r.4),
    )));
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), cols)?;
    write(path, meta, plan.row_group_rows, batch)
}

fn write_starts(
    path: &Path,
    meta: &[(String, String)],
    plan: &Plan,
    names: &[String],
    surveys: &[Option<PointSurvey>],
    ids: &[Vec<usize>],
) -> Result<PathBuf, SweepError> {
    let mut points = Vec::new();
    let mut rows: Vec<(usize, &Vec<f64>, usize, &Outcome)> = Vec::new();
    for (p, s) in surveys.iter().enumerate() {
        let Some(s) = s else { continue };
        for (k, (y, o)) in s.starts.iter().zip(&s.outcomes).enumerate() {
            points.push(p);
            rows.push((k, y, ids[p][o.attractor], o));
        }
    }
    let mut fields = Vec::new();
    let mut cols: Vec<ArrayRef> = Vec::new();
    axis_columns(plan, names, &points, &mut fields, &mut cols);
    let mut init = ListBuilder::new(Float64Builder::new());
    for r in &rows {
        init.values().append_slice(r.1);
        init.append(true);
    }
    fields.extend([
        Field::new("start", DataType::UInt32, false),
        list_field("initial_state"),
        Field::new("attractor", DataType::UInt32, false),
        Field::new("via", DataType::Utf8, false),
        Field::new("periods", DataType::UInt32, false),
    ]);
    cols.extend([
        Arc::new(UInt32Array::from_iter_values(
            rows.iter().map(|r| r.0 as u32),
        )) as ArrayRef,
        Arc::new(init.finish()),
        Arc::new(UInt32Array::from_iter_values(
            rows.iter().map(|r| r.2 as u32),
        )),
        Arc::new(StringArray::from_iter_values(
            rows.iter().map(|r| r.3.via.as_str()),
        )),
        Arc::new(UInt32Array::from_iter_values(
            rows.iter().map(|r| r.3.periods),
        )),
    ]);
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), cols)?;
    write(path, meta, plan.row_group_rows, batch)
}

/// A finished point as one part file: one row per start (its state, attractor, how, periods)
/// and, in the rows of the first starts, the attractors (one per row, in id order) with every
/// field and their points, so that resuming reproduces the point exactly.
fn save_part(
    path: &Path,
    fingerprint: &str,
    s: &PointSurvey,
    rows: usize,
) -> Result<(), SweepError> {
    let n = s.starts.len().max(s.attractors.len());
    let atts = &s.attractors;
    let get = |k: usize| atts.get(k);
    let mut init = ListBuilder::new(Float64Builder::new());
    let mut pts = ListBuilder::new(Float64Builder::new());
    for k in 0..n {
        match s.starts.get(k) {
            Some(y) => {
                init.values().append_slice(y);
                init.append(true);
            }
            None => init.append(false),
        }
        match get(k) {
            Some(a) => {
                pts.values().append_slice(&a.points);
                pts.append(true);
            }
            None => pts.append(false),
        }
    }
    let o = |k: usize| s.outcomes.get(k);
    let nullable_list = |name: &str| {
        Field::new(
            name,
            DataType::List(Arc::new(Field::new("item", DataType::Float64, true))),
            true,
        )
    };
    let fields = vec![
        nullable_list("initial_state"),
        Field::new("attractor", DataType::UInt64, true),
        Field::new("placed", DataType::Boolean, true),
        Field::new("periods", DataType::UInt32, true),
        Field::new("a_regime", DataType::Utf8, true),
        Field::new("a_period", DataType::UInt32, true),
        Field::new("a_lyapunov", DataType::Float64, true),
        Field::new("a_lyapunov_per_period", DataType::Float64, true),
        Field::new("a_floquet", DataType::Float64, true),
        Field::new("a_contact", DataType::Utf8, true),
        Field::new("a_xn_min", DataType::Float64, true),
        Field::new("a_xn_max", DataType::Float64, true),
        Field::new("a_size", DataType::Float64, true),
        Field::new("a_first", DataType::UInt64, true),
        nullable_list("a_points"),
    ];
    let cols: Vec<ArrayRef> = vec![
        Arc::new(init.finish()),
        Arc::new(UInt64Array::from_iter(
            (0..n).map(|k| o(k).map(|o| o.attractor as u64)),
        )),
        Arc::new(BooleanArray::from_iter(
            (0..n).map(|k| o(k).map(|o| o.via == Via::Placed)),
        )),
        Arc::new(UInt32Array::from_iter(
            (0..n).map(|k| o(k).map(|o| o.periods)),
        )),
        Arc::new(StringArray::from_iter(
            (0..n).map(|k| get(k).map(|a| a.regime.as_str())),
        )),
        Arc::new(UInt32Array::from_iter(
            (0..n).map(|k| get(k).and_then(|a| a.period)),
        )),
        Arc::new(Float64Array::from_iter(
            (0..n).map(|k| get(k).map(|a| a.lyapunov_max)),
        )),
        Arc::new(Float64Array::from_iter(
            (0..n).map(|k| get(k).map(|a| a.lyapunov_per_period)),
        )),
        Arc::new(Float64Array::from_iter(
            (0..n).map(|k| get(k).and_then(|a| a.floquet_max)),
        )),
        Arc::new(StringArray::from_iter(
            (0..n).map(|k| get(k).and_then(|a| a.contact).map(|c| c.as_str())),
        )),
        Arc::new(Float64Array::from_iter(
            (0..n).map(|k| get(k).map(|a| a.xn_min)),
        )),
        Arc::new(Float64Array::from_iter(
            (0..n).map(|k| get(k).map(|a| a.xn_max)),
        )),
        Arc::new(Float64Array::from_iter(
            (0..n).map(|k| get(k).map(|a| a.size)),
        )),
        Arc::new(UInt64Array::from_iter(
            (0..n).map(|k| get(k).map(|a| a.first_start as u64)),
        )),
        Arc::new(pts.finish()),
    ];
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), cols)?;
    let meta = vec![
        ("gearsweep.fingerprint".to_string(), fingerprint.to_string()),
        ("gearsweep.starts".to_string(), s.starts.len().to_string()),
        ("gearsweep.attractors".to_string(), atts.len().to_string()),
    ];
    write(path, &meta, rows, batch).map(|_| ())
}

fn contact_of(s: &str) -> Option<ContactLabel> {
    [
        ContactLabel::NoImpact,
        ContactLabel::SingleSided,
        ContactLabel::DoubleSided,
    ]
    .into_iter()
    .find(|c| c.as_str() == s)
}

/// A part file written by [`save_part`] for this plan, or `None` (then the point is redone).
fn load_part(path: &Path, fingerprint: &str, dim: usize) -> Option<PointSurvey> {
    let f = OpenedFile::open(path).ok()?;
    if f.meta("gearsweep.fingerprint") != Some(fingerprint) {
        return None;
    }
    let n_starts: usize = f.meta("gearsweep.starts")?.parse().ok()?;
    let n_att: usize = f.meta("gearsweep.attractors")?.parse().ok()?;
    let b = f.read_all().ok()?;
    let list = |name: &str, k: usize| -> Option<Vec<f64>> {
        let l = column::<ListArray>(&b, name)?;
        let v = l.value(k);
        Some(v.as_any().downcast_ref::<Float64Array>()?.values().to_vec())
    };
    let init = column::<UInt64Array>(&b, "attractor")?;
    let placed = column::<BooleanArray>(&b, "placed")?;
    let periods = column::<UInt32Array>(&b, "periods")?;
    let mut starts = Vec::with_capacity(n_starts);
    let mut outcomes = Vec::with_capacity(n_starts);
    for k in 0..n_starts {
        let y = list("initial_state", k)?;
        if y.len() != dim {
            return None;
        }
        starts.push(y);
        outcomes.push(Outcome {
            attractor: init.value(k) as usize,
            via: if placed.value(k) {
                Via::Placed
            } else {
                Via::Analysis
            },
            periods: periods.value(k),
        });
    }
    let regime = column::<StringArray>(&b, "a_regime")?;
    let period = column::<UInt32Array>(&b, "a_period")?;
    let lyap = column::<Float64Array>(&b, "a_lyapunov")?;
    let lyap_t = column::<Float64Array>(&b, "a_lyapunov_per_period")?;
    let floq = column::<Float64Array>(&b, "a_floquet")?;
    let contact = column::<StringArray>(&b, "a_contact")?;
    let xmin = column::<Float64Array>(&b, "a_xn_min")?;
    let xmax = column::<Float64Array>(&b, "a_xn_max")?;
    let size = column::<Float64Array>(&b, "a_size")?;
    let first = column::<UInt64Array>(&b, "a_first")?;
    let mut attractors = Vec::with_capacity(n_att);
    for k in 0..n_att {
        attractors.push(Attractor {
            regime: Regime::parse(regime.value(k))?,
            period: period.is_valid(k).then(|| period.value(k)),
            lyapunov_max: lyap.value(k),
            lyapunov_per_period: lyap_t.value(k),
            floquet_max: floq.is_valid(k).then(|| floq.value(k)),
            contact: if contact.is_valid(k) {
                contact_of(contact.value(k))
            } else {
                None
            },
            xn_min: xmin.value(k),
            xn_max: xmax.value(k),
            points: list("a_points", k)?,
            size: size.value(k),
            first_start: first.value(k) as usize,
        });
    }
    Some(PointSurvey {
        attractors,
        outcomes,
        starts,
    })
}
