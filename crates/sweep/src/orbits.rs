//! `mode = "orbits"`: after the continuation sweep, the periodic orbits it found are followed
//! through the axis' range by pseudo-arclength continuation ([`gearsweep_solver::continuation`]),
//! stable and unstable alike, and their bifurcations located.
//!
//! **Seeds.** Without `[orbits] starts`, every run of consecutive rows of one chain (up or
//! down) labelled periodic with the same period, confirmed by a stable refined orbit, gives one
//! seed: its middle row's last Poincaré point. Shorter periods go first (so that a doubled
//! branch is reached from its parent's doubling), and longer runs within a period. A seed whose
//! orbit (refined
//! at its parameter) already lies on a branch followed before, of the same period, up to a
//! cyclic shift of its points (1e-6, relative), is skipped, so each branch is followed once; at
//! most `max_branches` seeds are followed. With `starts`, each `{ at, period }` is the attractor
//! that the regular analysis finds at `at` from `run.initial_state`.
//!
//! **Output.** `orbits.parquet`, one row per branch point:
//!
//! | column | type | meaning |
//! | --- | --- | --- |
//! | `branch` | u32 | branch id (0, 1, … in the order followed) |
//! | `parent` | u32, null | for a branch switched onto at a period doubling, the branch it doubles |
//! | `index` | u32 | position along the branch, by arclength |
//! | *axis name* | f64 | the parameter |
//! | `period` | u32 | in forcing periods |
//! | `stable` | bool | every multiplier inside the unit circle |
//! | `floquet_max` | f64 | largest multiplier modulus |
//! | `multiplier_modulus`, `multiplier_argument` | list\<f64\> | every multiplier, by decreasing modulus; argument in radians |
//! | `arclength` | f64 | signed, from the branch's seed |
//! | `residual` | f64 | relative residual of the orbit |
//! | `xn_min`, `xn_max` | f64, null | the mesh displacement's range over the orbit (models with a mesh) |
//! | `contact_label` | utf8, null | `no-impact`, `single-sided-impact`, `double-sided-impact` from that range |
//! | *state names* | f64 | the orbit's point at τ = 0 |
//! | `section_points` | list\<f64\> | all `period` points at τ = kT, `period × dim` values, row-major |
//!
//! `bifurcations.parquet`, one row per located bifurcation: `branch`, `type` (`fold`,
//! `branch-point`, `period-doubling`, `neimark-sacker`, `grazing`), the axis column (the
//! parameter where it lies), `error` (its estimate), `period`, `critical_modulus` and
//! `critical_argument` (list\<f64\>: the critical multipliers), `floquet_max`, `arclength`,
//! `detail` (grazing: which extreme meets which surface; a doubling followed: its child
//! branch), `child` (u32, null: the branch a doubling continues on, followed or rejoined),
//! `xn_min`, `xn_max`, for a grazing `floquet_max_below`/`floquet_max_above` (the largest
//! multiplier modulus a small step to either side in the parameter) and
//! `monodromy_order_below`/`_above` (how the monodromy changes there: ≈ 1/2 on the side where
//! the orbit crosses the surface; `continuation::GrazingSides`; null for the other types), and
//! the orbit's point at τ = 0 under the state names. Both files carry the run's metadata.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::output::list_field;
use gearsweep_solver::contact::contact_shares;
use gearsweep_solver::continuation::{Bifurcation, Branch, Continuation};
use gearsweep_solver::model::family::Built;
use gearsweep_solver::model::Model;
use gearsweep_solver::orbit::{same_cycle, Shooting};
use gearsweep_solver::report::Regime;

use crate::arrow::array::{
    Array, ArrayRef, BooleanBuilder, Float64Array, Float64Builder, ListBuilder, StringArray,
    StringBuilder, UInt32Array, UInt32Builder,
};
use crate::arrow::datatypes::{DataType, Field, Schema};
use crate::arrow::record_batch::RecordBatch;
use crate::error::SweepError;
use crate::output::{column, write_file, writer_properties, AtomicParquet, OpenedFile};
use crate::plan::{OrbitsPlan, Plan};
use crate::solver::{AnalyzerSolver, PointSolver};

/// What the orbit stage found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OrbitsSummary {
    /// Branches followed (seeded ones and those switched onto).
    pub branches: usize,
    /// Points over all branches.
    pub points: usize,
    /// (type, parameter, period) of every located bifurcation, by branch then arclength.
    pub bifurcations: Vec<(String, f64, usize)>,
    /// Seeds that could not be followed, and why.
    pub skipped: Vec<String>,
    pub files: Vec<PathBuf>,
}

/// A seed: parameter, a state on the orbit at τ = 0, period, and where it came from.
struct Seed {
    parameter: f64,
    state: Vec<f64>,
    period: usize,
    origin: String,
}

/// Runs the orbit stage of `plan` on the finished sweep in `out` and writes its two files;
/// `progress` prints a line per seed followed.
pub fn run(
    plan: &Plan,
    out: &Path,
    metadata: &[(String, String)],
    progress: bool,
) -> Result<OrbitsSummary, SweepError> {
    let Some(op) = &plan.orbits else {
        return Ok(OrbitsSummary::default());
    };
    let axis = plan.axes[0].name.clone();
    let mut build = |v: f64| -> Result<Built, String> {
        let params = plan.params_with(&[v]).map_err(|e| e.to_string())?;
        plan.family
            .build(params.as_ref())
            .map_err(|e| e.to_string())
    };
    let mut summary = OrbitsSummary::default();
    let seeds = if op.starts.is_empty() {
        seeds_from_sweep(out, &axis, plan.family.state_names().len())?
    } else {
        given_seeds(plan, op, &mut summary.skipped)
    };

    let mut branches: Vec<Branch> = Vec::new();
    let mut followed = 0;
    let mut shooting: Option<Shooting> = None;
    for seed in seeds {
        if followed == op.max_branches {
            break;
        }
        if seed.period > op.settings.max_period {
            summary.skipped.push(format!(
                "{}: period above orbits.max_period = {}",
                seed.origin, op.settings.max_period
            ));
            continue;
        }
        let model = match build(seed.parameter) {
            Ok(m) => m,
            Err(e) => {
                summary.skipped.push(format!("{}: {e}", seed.origin));
                continue;
            }
        };
        let sh = match &mut shooting {
            Some(s) => s,
            None => shooting.insert(
                Shooting::new(&op.settings.orbit, model.dim(), model.n_events())
                    .map_err(|e| SweepError::Option(e.to_string()))?,
            ),
        };
        let orbit = match sh.refine_built(&model, 0.0, &seed.state, seed.period) {
            Ok(o) if o.converged() => o,
            Ok(o) => {
                summary.skipped.push(format!(
                    "{}: shooting {} (residual {:.1e})",
                    seed.origin,
                    o.status.name(),
                    o.residual
                ));
                continue;
            }
            Err(e) => {
                summary.skipped.push(format!("{}: {e}", seed.origin));
                continue;
            }
        };
        if covered(
            sh,
            &mut build,
            &branches,
            seed.parameter,
            &orbit.points,
            seed.period,
        ) {
            continue;
        }
        let mut c = Continuation::new(&op.settings, model.dim(), model.n_events(), model.mesh())
            .map_err(|e| SweepError::Option(e.to_string()))?;
        let t = std::time::Instant::now();
        let result = c.follow(
            &mut build,
            op.range,
            seed.parameter,
            orbit.point(0),
            seed.period,
        );
        if progress {
            match &result {
                Ok(found) => eprintln!(
                    "gearsweep: {}: {} branches, {} points, {} bifurcations ({:.1} s)",
                    seed.origin,
                    found.len(),
                    found.iter().map(|b| b.points.len()).sum::<usize>(),
                    found.iter().map(|b| b.bifurcations.len()).sum::<usize>(),
                    t.elapsed().as_secs_f64()
                ),
                Err(e) => eprintln!("gearsweep: {}: not followed: {e}", seed.origin),
            }
        }
        match result {
            Ok(found) => {
                let offset = branches.len();
                for mut b in found {
                    b.parent = b.parent.map(|p| p + offset);
                    for f in &mut b.bifurcations {
                        // A follow numbers its branches from 0; the run from `offset`.
                        if let Some(sw) = f.switch {
                            let sw = sw.offset(offset);
                            f.switch = Some(sw);
                            f.detail = sw.text(f.period);
                        }
                    }
                    branches.push(b);
                }
                followed += 1;
            }
            Err(e) => summary.skipped.push(format!("{}: {e}", seed.origin)),
        }
    }

    let names = plan.family.state_names();
    let mesh = build(op.range.0).ok().and_then(|m| m.mesh());
    let half_backlash = mesh.map(|m| m.half_backlash);
    let props = || writer_properties(metadata, plan.row_group_rows);
    // One batch per branch, so the Arrow arrays never hold more than one branch's rows.
    let orbits_path = out.join("orbits.parquet");
    let empty = orbits_batch(&[], 0, &axis, &names, half_backlash)?;
    let mut file = AtomicParquet::create(&orbits_path, empty.schema(), props())?;
    for (id, b) in branches.iter().enumerate() {
        file.write(&orbits_batch(
            std::slice::from_ref(b),
            id,
            &axis,
            &names,
            half_backlash,
        )?)?;
    }
    file.commit()?;
    let bif_path = out.join("bifurcations.parquet");
    write_file(
        &bif_path,
        &bifurcations_batch(&branches, &axis, &names)?,
        props(),
    )?;
    summary.files = vec![orbits_path, bif_path];
    summary.branches = branches.len();
    summary.points = branches.iter().map(|b| b.points.len()).sum();
    for b in &branches {
        for f in &b.bifurcations {
            summary
                .bifurcations
                .push((f.kind.name().to_string(), f.parameter, f.period));
        }
    }
    Ok(summary)
}

/// Whether the period-`p` orbit `points` at `lambda` lies on a branch already followed: shooting
/// at `lambda` from that branch's nearest point lands on it, up to a cyclic shift.
fn covered(
    sh: &mut Shooting,
    build: &mut dyn FnMut(f64) -> Result<Built, String>,
    branches: &[Branch],
    lambda: f64,
    points: &[f64],
    p: usize,
) -> bool {
    let n = points.len() / p;
    let Ok(model) = build(lambda) else {
        return false;
    };
    for b in branches.iter().filter(|b| b.period == p) {
        for w in b.points.windows(2) {
            let (a, c) = (w[0].parameter, w[1].parameter);
            if !(a.min(c) <= lambda && lambda <= a.max(c)) {
                continue;
            }
            let near = if (a - lambda).abs() <= (c - lambda).abs() {
                &w[0]
            } else {
                &w[1]
            };
            let Ok(o) = sh.refine_built(&model, 0.0, &near.points[..n], p) else {
                continue;
            };
            if o.converged() && (0..p).any(|k| same_cycle(&o.points, points, n, k, 1e-6)) {
                return true;
            }
        }
    }
    false
}

/// Seeds from the confirmed periodic runs of the sweep's chains, longest first.
fn seeds_from_sweep(out: &Path, axis: &str, dim: usize) -> Result<Vec<Seed>, SweepError> {
    // One row per point: read whole. The Poincaré points (a record's worth per point) are
    // streamed, keeping the last of each point.
    let regimes = OpenedFile::open(&out.join("regimes.parquet"))?.read_all()?;
    let mut poincare_file = OpenedFile::open(&out.join("poincare.parquet"))?;
    let missing = |name: &str| SweepError::Option(format!("regimes.parquet has no column {name}"));
    let point = column::<UInt32Array>(&regimes, "point").ok_or_else(|| missing("point"))?;
    let value = column::<Float64Array>(&regimes, axis).ok_or_else(|| missing(axis))?;
    let branch = column::<StringArray>(&regimes, "branch").ok_or_else(|| missing("branch"))?;
    let regime = column::<StringArray>(&regimes, "regime").ok_or_else(|| missing("regime"))?;
    let period = column::<UInt32Array>(&regimes, "period").ok_or_else(|| missing("period"))?;
    let floquet =
        column::<Float64Array>(&regimes, "floquet_max").ok_or_else(|| missing("floquet_max"))?;
    let note = column::<StringArray>(&regimes, "note").ok_or_else(|| missing("note"))?;

    // The last Poincaré point of each (point, branch).
    let mut last: HashMap<(u32, String), (u32, Vec<f64>)> = HashMap::new();
    while let Some(poincare) = poincare_file.next_batch()? {
        let p_point = column::<UInt32Array>(&poincare, "point").ok_or_else(|| missing("point"))?;
        let p_branch =
            column::<StringArray>(&poincare, "branch").ok_or_else(|| missing("branch"))?;
        let sample = column::<UInt32Array>(&poincare, "sample").ok_or_else(|| missing("sample"))?;
        let first_state = poincare.num_columns() - dim;
        let states: Vec<&Float64Array> = (first_state..poincare.num_columns())
            .filter_map(|c| poincare.column(c).as_any().downcast_ref::<Float64Array>())
            .collect();
        if states.len() != dim {
            return Err(SweepError::Option(
                "poincare.parquet's state columns do not match the family".into(),
            ));
        }
        for r in 0..poincare.num_rows() {
            let key = (p_point.value(r), p_branch.value(r).to_string());
            let s = sample.value(r);
            let entry = last.entry(key).or_insert((0, Vec::new()));
            if entry.1.is_empty() || s >= entry.0 {
                *entry = (s, states.iter().map(|c| c.value(r)).collect());
            }
        }
    }

    // Runs of confirmed rows with one period, per chain, in file order.
    let periodic = Regime::Periodic.as_str();
    let confirmed = |r: usize| {
        regime.is_valid(r)
            && regime.value(r) == periodic
            && period.is_valid(r)
            && floquet.is_valid(r)
            && floquet.value(r) < 1.0
            && !(note.is_valid(r) && note.value(r).contains("not confirmed"))
    };
    let mut runs: Vec<Vec<usize>> = Vec::new();
    for r in 0..regimes.num_rows() {
        let continues = r > 0
            && confirmed(r - 1)
            && confirmed(r)
            && branch.value(r) == branch.value(r - 1)
            && period.value(r) == period.value(r - 1);
        match (confirmed(r), continues) {
            (true, true) => runs.last_mut().expect("a run is open").push(r),
            (true, false) => runs.push(vec![r]),
            _ => {}
        }
    }
    // Shortest period first (a doubled branch is then reached from its parent's doubling, not
    // seeded on its own), longest run first within a period; ties in file order (a stable sort).
    runs.sort_by_key(|run| (period.value(run[0]), std::cmp::Reverse(run.len())));
    Ok(runs
        .into_iter()
        .filter_map(|run| {
            let r = run[run.len() / 2];
            let key = (point.value(r), branch.value(r).to_string());
            let (_, state) = last.get(&key)?;
            Some(Seed {
                parameter: value.value(r),
                state: state.clone(),
                period: period.value(r) as usize,
                origin: format!(
                    "seed {axis} = {} ({} branch, period {})",
                    short(value.value(r)),
                    branch.value(r),
                    period.value(r)
                ),
            })
        })
        .collect())
}

/// A grid value as the spec would write it (no binary-to-decimal noise such as 1.9100000000000001).
fn short(v: f64) -> String {
    let s = format!("{v:.9}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Seeds from `[orbits] starts`: the attractor at each from the initial state.
fn given_seeds(plan: &Plan, op: &OrbitsPlan, skipped: &mut Vec<String>) -> Vec<Seed> {
    let mut solver = AnalyzerSolver::new(plan);
    let mut seeds = Vec::new();
    for &(at, period) in &op.starts {
        let origin = format!("start {} = {at}", plan.axes[0].name);
        let report = plan
            .params_with(&[at])
            .map_err(|e| e.to_string())
            .and_then(|p| solver.analyze(p.as_ref(), &plan.initial_state));
        let report = match report {
            Ok(r) => r,
            Err(e) => {
                skipped.push(format!("{origin}: {e}"));
                continue;
            }
        };
        let n = report.dim;
        let samples = report.poincare.len() / n.max(1);
        let p = match (period, report.regime, report.period) {
            (Some(p), _, _) => p as usize,
            (None, Regime::Periodic, Some(p)) => p as usize,
            (None, regime, _) => {
                skipped.push(format!(
                    "{origin}: the attractor there is {} (give a period to shoot anyway)",
                    regime.as_str()
                ));
                continue;
            }
        };
        if samples == 0 {
            skipped.push(format!("{origin}: the analysis recorded no Poincaré point"));
            continue;
        }
        seeds.push(Seed {
            parameter: at,
            state: report.poincare[(samples - 1) * n..samples * n].to_vec(),
            period: p,
            origin,
        });
    }
    seeds
}

/// The contact label of an orbit whose mesh displacement spans `[lo, hi]`: the label of those
/// two samples, which is the orbit's (it is continuous, so it crosses every surface between
/// them; the label asks only whether some sample separates or hits the back side).
fn contact_label(lo: f64, hi: f64, b: f64) -> Option<&'static str> {
    contact_shares(&[lo, hi], b).map(|c| c.label.as_str())
}

/// The rows of `branches`, numbered from branch `first`.
fn orbits_batch(
    branches: &[Branch],
    first: usize,
    axis: &str,
    names: &[String],
    half_backlash: Option<f64>,
) -> Result<RecordBatch, SweepError> {
    let mut fields = vec![
        Field::new("branch", DataType::UInt32, false),
        Field::new("parent", DataType::UInt32, true),
        Field::new("index", DataType::UInt32, false),
        Field::new(axis, DataType::Float64, false),
        Field::new("period", DataType::UInt32, false),
        Field::new("stable", DataType::Boolean, false),
        Field::new("floquet_max", DataType::Float64, true),
        list_field("multiplier_modulus"),
        list_field("multiplier_argument"),
        Field::new("arclength", DataType::Float64, false),
        Field::new("residual", DataType::Float64, false),
        Field::new("xn_min", DataType::Float64, true),
        Field::new("xn_max", DataType::Float64, true),
        Field::new("contact_label", DataType::Utf8, true),
    ];
    fields.extend(
        names
            .iter()
            .map(|n| Field::new(n, DataType::Float64, false)),
    );
    fields.push(list_field("section_points"));

    let (mut branch, mut parent, mut index, mut period) = (
        UInt32Builder::new(),
        UInt32Builder::new(),
        UInt32Builder::new(),
        UInt32Builder::new(),
    );
    let mut value = Float64Builder::new();
    let mut stable = BooleanBuilder::new();
    let mut fmax = Float64Builder::new();
    let mut modulus = ListBuilder::new(Float64Builder::new());
    let mut argument = ListBuilder::new(Float64Builder::new());
    let mut arclength = Float64Builder::new();
    let mut residual = Float64Builder::new();
    let (mut lo, mut hi) = (Float64Builder::new(), Float64Builder::new());
    let mut contact = StringBuilder::new();
    let mut states: Vec<Float64Builder> = names.iter().map(|_| Float64Builder::new()).collect();
    let mut section = ListBuilder::new(Float64Builder::new());
    for (id, b) in (first..).zip(branches) {
        for (k, p) in b.points.iter().enumerate() {
            branch.append_value(id as u32);
            parent.append_option(b.parent.map(|v| v as u32));
            index.append_value(k as u32);
            value.append_value(p.parameter);
            period.append_value(b.period as u32);
            stable.append_value(p.stable());
            let m = p.max_multiplier();
            fmax.append_option(m.is_finite().then_some(m));
            for &(re, im) in &p.multipliers {
                modulus.values().append_value(re.hypot(im));
                argument.values().append_value(im.atan2(re));
            }
            modulus.append(true);
            argument.append(true);
            arclength.append_value(p.arclength);
            residual.append_value(p.residual);
            let range = p.mesh_range;
            lo.append_option(range.map(|r| r.0));
            hi.append_option(range.map(|r| r.1));
            contact.append_option(
                range
                    .zip(half_backlash)
                    .and_then(|((l, h), b)| contact_label(l, h, b)),
            );
            for (i, s) in states.iter_mut().enumerate() {
                s.append_value(p.points[i]);
            }
            section.values().append_slice(&p.points);
            section.append(true);
        }
    }
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(branch.finish()),
        Arc::new(parent.finish()),
        Arc::new(index.finish()),
        Arc::new(value.finish()),
        Arc::new(period.finish()),
        Arc::new(stable.finish()),
        Arc::new(fmax.finish()),
        Arc::new(modulus.finish()),
        Arc::new(argument.finish()),
        Arc::new(arclength.finish()),
        Arc::new(residual.finish()),
        Arc::new(lo.finish()),
        Arc::new(hi.finish()),
        Arc::new(contact.finish()),
    ];
    columns.extend(states.iter_mut().map(|s| Arc::new(s.finish()) as ArrayRef));
    columns.push(Arc::new(section.finish()));
    Ok(RecordBatch::try_new(
        Arc::new(Schema::new(fields)),
        columns,
    )?)
}

fn bifurcations_batch(
    branches: &[Branch],
    axis: &str,
    names: &[String],
) -> Result<RecordBatch, SweepError> {
    let mut fields = vec![
        Field::new("branch", DataType::UInt32, false),
        Field::new("type", DataType::Utf8, false),
        Field::new(axis, DataType::Float64, false),
        Field::new("error", DataType::Float64, false),
        Field::new("period", DataType::UInt32, false),
        list_field("critical_modulus"),
        list_field("critical_argument"),
        Field::new("floquet_max", DataType::Float64, true),
        Field::new("arclength", DataType::Float64, false),
        Field::new("detail", DataType::Utf8, false),
        Field::new("child", DataType::UInt32, true),
        Field::new("xn_min", DataType::Float64, true),
        Field::new("xn_max", DataType::Float64, true),
        Field::new("floquet_max_below", DataType::Float64, true),
        Field::new("floquet_max_above", DataType::Float64, true),
        Field::new("monodromy_order_below", DataType::Float64, true),
        Field::new("monodromy_order_above", DataType::Float64, true),
    ];
    fields.extend(
        names
            .iter()
            .map(|n| Field::new(n, DataType::Float64, false)),
    );
    let mut branch = UInt32Builder::new();
    let mut sides: [Float64Builder; 4] = std::array::from_fn(|_| Float64Builder::new());
    let mut kind = StringBuilder::new();
    let mut value = Float64Builder::new();
    let mut error = Float64Builder::new();
    let mut period = UInt32Builder::new();
    let mut modulus = ListBuilder::new(Float64Builder::new());
    let mut argument = ListBuilder::new(Float64Builder::new());
    let mut fmax = Float64Builder::new();
    let mut arclength = Float64Builder::new();
    let mut detail = StringBuilder::new();
    let mut child = UInt32Builder::new();
    let (mut lo, mut hi) = (Float64Builder::new(), Float64Builder::new());
    let mut states: Vec<Float64Builder> = names.iter().map(|_| Float64Builder::new()).collect();
    let all: Vec<(usize, &Bifurcation)> = branches
        .iter()
        .enumerate()
        .flat_map(|(i, b)| b.bifurcations.iter().map(move |f| (i, f)))
        .collect();
    for (i, f) in all {
        branch.append_value(i as u32);
        kind.append_value(f.kind.name());
        value.append_value(f.parameter);
        error.append_value(f.error);
        period.append_value(f.period as u32);
        for &(re, im) in &f.critical {
            modulus.values().append_value(re.hypot(im));
            argument.values().append_value(im.atan2(re));
        }
        modulus.append(true);
        argument.append(true);
        let m = f.orbit.max_multiplier();
        fmax.append_option(m.is_finite().then_some(m));
        arclength.append_value(f.orbit.arclength);
        detail.append_value(&f.detail);
        child.append_option(f.switch.and_then(|s| s.child()).map(|c| c as u32));
        lo.append_option(f.orbit.mesh_range.map(|r| r.0));
        hi.append_option(f.orbit.mesh_range.map(|r| r.1));
        let g = f.sides;
        sides[0].append_option(g.and_then(|g| g.below));
        sides[1].append_option(g.and_then(|g| g.above));
        sides[2].append_option(g.and_then(|g| g.order_below));
        sides[3].append_option(g.and_then(|g| g.order_above));
        for (j, s) in states.iter_mut().enumerate() {
            s.append_value(f.orbit.points[j]);
        }
    }
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(branch.finish()),
        Arc::new(kind.finish()),
        Arc::new(value.finish()),
        Arc::new(error.finish()),
        Arc::new(period.finish()),
        Arc::new(modulus.finish()),
        Arc::new(argument.finish()),
        Arc::new(fmax.finish()),
        Arc::new(arclength.finish()),
        Arc::new(detail.finish()),
        Arc::new(child.finish()),
        Arc::new(lo.finish()),
        Arc::new(hi.finish()),
    ];
    columns.extend(sides.iter_mut().map(|s| Arc::new(s.finish()) as ArrayRef));
    columns.extend(states.iter_mut().map(|s| Arc::new(s.finish()) as ArrayRef));
    Ok(RecordBatch::try_new(
        Arc::new(Schema::new(fields)),
        columns,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_labels_from_the_range() {
        assert_eq!(contact_label(1.2, 2.0, 1.0), Some("no-impact"));
        assert_eq!(contact_label(0.5, 2.0, 1.0), Some("single-sided-impact"));
        assert_eq!(contact_label(-1.5, 2.0, 1.0), Some("double-sided-impact"));
        let a = [1.0, 2.0, 3.0, 4.0];
        let b = [3.0, 4.0, 1.0, 2.0];
        assert!(same_cycle(&a, &b, 2, 1, 1e-6) && !same_cycle(&a, &b, 2, 0, 1e-6));
    }
}
