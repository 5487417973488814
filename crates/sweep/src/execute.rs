//! Running a plan: chains in parallel on a rayon pool, part files as chains finish, resume,
//! shards, and the final merge in plan order.
//!
//! Layout of a run folder `DIR`:
//! - while running: `DIR/parts/chain-CCCCCC-KKKKK.{poincare,regimes}.parquet`, the segments of
//!   each chain, a pair committed atomically at every checkpoint (every
//!   [`RunOptions::checkpoint`] points or seconds) and at the chain's end, the regimes file
//!   last and holding where the chain goes on ([`crate::checkpoint`]). A kill loses at most one
//!   checkpoint interval of each chain in flight.
//! - unsharded result: `DIR/regimes.parquet` and `DIR/poincare.parquet`.
//! - shard k of n: `DIR/regimes/part-0000k-of-0000n.parquet` and `DIR/poincare/part-…`; a
//!   folder per dataset, so pyarrow, DuckDB or Spark read `DIR/regimes/` as one table.
//!   [`merge`] turns a complete set into `DIR/regimes.parquet` and `DIR/poincare.parquet`.
//!
//! Determinism: a chain's computation depends only on the plan (start states, order of its
//! points), never on which thread runs it or when; results are written in plan order. So the
//! files are the same for any thread count, and a resumed run writes the same files as an
//! uninterrupted one (the final files are always merged from the per-chain segments, re-cut into
//! batches of a fixed size, so where a chain was checkpointed does not show).

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;

use gearsweep_solver::model::family::{Built, BEVEL};

use crate::chain::{ChainRun, ChainSink};
use crate::checkpoint::{self, ChainState, CheckpointEvery, Rebatch};
use crate::error::SweepError;
use crate::output::{writer_properties, AtomicParquet, Layout, OpenedFile};
use crate::plan::{self, Plan, SpecSource};
use crate::progress::Progress;
use crate::solver::{AnalyzerSolver, PointSolver};
use crate::summary::{RunSummary, SummaryBuilder};

/// How to run a spec. `Default` is: the spec's folder, all cores, fresh start, unsharded, quiet.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Output folder; overrides the spec's `[output] dir`.
    pub out: Option<PathBuf>,
    /// Worker threads; `None` for one per core.
    pub threads: Option<usize>,
    /// Keep finished chains of an earlier, interrupted run of the same spec.
    pub resume: bool,
    /// `Some((k, n))`: run only shard `k` (1-based) of `n`.
    pub shard: Option<(usize, usize)>,
    /// Show a progress bar (terminal) or log lines (otherwise) on stderr.
    pub progress: bool,
    /// Set to `true` (e.g. from a Ctrl-C handler, see [`interrupt_flag`]) to stop: chains in
    /// flight are dropped, finished ones kept, and the run returns [`SweepError::Interrupted`].
    pub cancel: Option<Arc<AtomicBool>>,
    /// Stop after computing this many chains in this invocation (then as if interrupted):
    /// splits a long sweep into sessions, and lets tests interrupt at a known point.
    pub max_chains: Option<usize>,
    /// `mode = "basins"`: stop after surveying this many points in this invocation (then as if
    /// interrupted; finished points are kept for `resume`).
    pub max_basin_points: Option<usize>,
    /// Whether the points are analysed in SIMD-lane batches ([`gearsweep_solver::batch`]): the
    /// same rows bit for bit either way, so this is only about speed.
    pub lanes: Lanes,
    /// How often a chain checkpoints its rows and hand-over state, so that a killed run
    /// resumes inside its chains.
    pub checkpoint: CheckpointEvery,
}

/// When a run analyses its points in SIMD-lane batches ([`RunOptions::lanes`]).
///
/// A batch fills its lanes with the points of several chains, so it pays only when there are
/// more chains than lanes: a 1-D continuation (two chains, each with its front point and one
/// or two before it in their Lyapunov runs) keeps 2 of 8 plain lanes busy and runs 1.6×
/// slower than point by point; from 4 continuation chains per worker it breaks even, from 8
/// it gains 1.6× (`scripts/bench-continuation-lanes.sh`, docs/performance.md). Batching
/// needs DOP853 and at most one Lyapunov exponent ([`gearsweep_solver::batch::batchable`]);
/// other settings always run point by point.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Lanes {
    /// Batched when the settings allow it, every worker has at least
    /// [`Lanes::AUTO_CHAINS_PER_LANE`] independent chains per lane (or
    /// [`Lanes::AUTO_CONTINUED_CHAINS_PER_WORKER`] continuation chains per worker) to compute, and
    /// the CPU has the batch's vector copies (AVX2 + FMA at least: without them a batch only
    /// adds bookkeeping).
    #[default]
    Auto,
    /// Batched whenever the settings allow it.
    On,
    /// Never batched.
    Off,
}

impl Lanes {
    /// Chains per lane and worker from which [`Lanes::Auto`] batches: with 4 refills per lane,
    /// the lanes that idle while the last chains drain cost at most about a quarter of the run.
    pub const AUTO_CHAINS_PER_LANE: usize = 4;
    /// Continuation chains (`continuation`, `orbits` and `basins` modes) per worker from which
    /// [`Lanes::Auto`] batches. A chain's front holds one plain lane for many points and the
    /// points behind it fill the variational batch, and the plain batch is as wide as the
    /// fronts need (`lanes::plain_lanes`). Measured (`scripts/bench-continuation-lanes.sh`, 640
    /// rows on 2 threads, against point by point): 1 chain per worker 0.66×, 2 per worker
    /// 0.95×, 4 per worker 1.28×, 8 per worker 1.75×, 16 or 32 per worker 2.1–2.3×.
    pub const AUTO_CONTINUED_CHAINS_PER_WORKER: usize = 4;

    /// The mode named `auto`, `on` or `off`.
    pub fn parse(s: &str) -> Result<Lanes, String> {
        match s {
            "auto" => Ok(Lanes::Auto),
            "on" => Ok(Lanes::On),
            "off" => Ok(Lanes::Off),
            _ => Err(format!("`{s}`: expected auto, on or off")),
        }
    }
}

/// Run a spec to its output files.
pub fn run(spec: &SpecSource, opts: &RunOptions) -> Result<RunSummary, SweepError> {
    let plan = plan::load(spec)?;
    run_plan(&plan, opts)
}

/// Run a checked plan.
pub fn run_plan(plan: &Plan, opts: &RunOptions) -> Result<RunSummary, SweepError> {
    let describe = format!("{:?}", plan.analysis);
    run_with(plan, opts, &describe, true, || AnalyzerSolver::new(plan))
}

/// The shard file of shard `k` of `n` for dataset `set`.
pub fn shard_path(dir: &Path, set: &str, k: usize, n: usize) -> PathBuf {
    dir.join(set).join(format!("part-{k:05}-of-{n:05}.parquet"))
}

/// Key-value metadata shared by every file of a plan.
pub(crate) fn provenance(plan: &Plan, analysis: &str) -> Vec<(String, String)> {
    let params: serde_json::Map<String, serde_json::Value> = plan
        .base
        .entries()
        .into_iter()
        .map(|(k, v)| (k, serde_json::Value::String(v)))
        .collect();
    let axes: Vec<serde_json::Value> = plan
        .axes
        .iter()
        .map(|a| {
            serde_json::json!({
                "name": a.name,
                "n": a.values.len(),
                "first": a.values.first(),
                "last": a.values.last(),
            })
        })
        .collect();
    let i = &plan.integrator;
    let (method, h) = match i.method {
        gearsweep_solver::integrate::Method::Dop853 => ("dop853", None),
        gearsweep_solver::integrate::Method::Rk4 { h } => ("rk4", Some(h)),
        gearsweep_solver::integrate::Method::Bdf { .. } => ("bdf", None),
    };
    let max_order = match i.method {
        gearsweep_solver::integrate::Method::Bdf { max_order } => Some(max_order),
        _ => None,
    };
    let integrator = serde_json::json!({
        "method": method, "h": h, "max_order": max_order, "rtol": i.rtol, "atol": i.atol,
        "h_max": if i.h_max.is_finite() { Some(i.h_max) } else { None },
        "h_init": i.h_init, "max_steps": i.max_steps, "locate_events": i.locate_events,
        "grazing_events": i.grazing_events,
    });
    let run = serde_json::json!({
        "mode": plan.mode.as_str(),
        "directions": format!("{:?}", plan.directions).to_lowercase(),
        "starts": plan.starts, "seed": plan.seed, "spread": plan.spread,
        "initial_state": plan.initial_state,
    });
    let mut meta: Vec<(String, String)> = vec![
        ("gearsweep.version".into(), env!("CARGO_PKG_VERSION").into()),
        ("gearsweep.fingerprint".into(), plan.fingerprint()),
        ("gearsweep.spec_source".into(), plan.source.clone()),
        ("gearsweep.spec".into(), plan.text.clone()),
        ("gearsweep.preset".into(), plan.preset.clone()),
        (
            "gearsweep.parameters".into(),
            serde_json::Value::Object(params).to_string(),
        ),
        (
            "gearsweep.axes".into(),
            serde_json::Value::Array(axes).to_string(),
        ),
        ("gearsweep.run".into(), run.to_string()),
        ("gearsweep.integrator".into(), integrator.to_string()),
        ("gearsweep.analysis".into(), analysis.to_string()),
        (
            "gearsweep.state_columns".into(),
            plan.family.state_names().join(","),
        ),
    ];
    // Absent means the default family, so bevel-7dof files stay as they were.
    if plan.family.name() != BEVEL {
        meta.insert(
            4,
            ("gearsweep.family".into(), plan.family.name().to_string()),
        );
    }
    meta
}

/// Metadata of a result file covering chains `range` of `total` (shard `k` of `n`).
fn result_metadata(
    base: &[(String, String)],
    range: &std::ops::Range<usize>,
    total: usize,
    shard: (usize, usize),
) -> Vec<(String, String)> {
    let mut m = base.to_vec();
    m.push(("gearsweep.shard".into(), format!("{}/{}", shard.0, shard.1)));
    m.push((
        "gearsweep.chains".into(),
        format!("{}..{}", range.start, range.end),
    ));
    m.push(("gearsweep.n_chains".into(), total.to_string()));
    m
}

pub(crate) fn check_fingerprint(
    file: &OpenedFile,
    path: &Path,
    what: &'static str,
    expected: &str,
) -> Result<(), SweepError> {
    let found = file.meta("gearsweep.fingerprint").unwrap_or("none");
    if found != expected {
        return Err(SweepError::Mismatch {
            path: path.to_path_buf(),
            what,
            found: found.to_string(),
            expected: expected.to_string(),
        });
    }
    Ok(())
}

/// The engine behind [`run_plan`], generic over the point solver so the plumbing can be tested
/// with a cheap stand-in.
/// `lanes`: whether the batched analysis may replace `make_solver`'s solvers (only for the real
/// analysis; see [`use_lanes`]).
pub(crate) fn run_with<S, F>(
    plan: &Plan,
    opts: &RunOptions,
    analysis_text: &str,
    lanes: bool,
    make_solver: F,
) -> Result<RunSummary, SweepError>
where
    S: PointSolver,
    F: Fn() -> S + Sync,
{
    let started = Instant::now();
    let out = opts.out.clone().unwrap_or_else(|| plan.out_dir.clone());
    if let Some((k, n)) = opts.shard {
        if n == 0 || k == 0 || k > n {
            return Err(SweepError::Option(format!(
                "shard {k}/{n}: need 1 ≤ k ≤ n (k is 1-based)"
            )));
        }
    }
    if opts.threads == Some(0) {
        return Err(SweepError::Option("threads must be ≥ 1".into()));
    }
    let total = plan.n_chains();
    let range = match opts.shard {
        Some((k, n)) => plan.shard_range(k, n),
        None => 0..total,
    };
    // Where the result goes.
    let (dest_r, dest_p, shard) = match opts.shard {
        Some((k, n)) => {
            for set in ["regimes", "poincare"] {
                let d = out.join(set);
                fs::create_dir_all(&d).map_err(|e| SweepError::io(&d, e))?;
            }
            (
                shard_path(&out, "regimes", k, n),
                shard_path(&out, "poincare", k, n),
                (k, n),
            )
        }
        None => (
            out.join("regimes.parquet"),
            out.join("poincare.parquet"),
            (1, 1),
        ),
    };
    let parts = out.join("parts");
    let fingerprint = plan.fingerprint();
    let mut base_meta = provenance(plan, analysis_text);
    base_meta.extend(crate::output::physical_metadata(plan));
    let layout = Layout::for_plan(plan);
    if let Some(ph) = &plan.physical {
        progress_note(opts, &ph.derived.to_string());
    }
    if let Ok(Built::Dyn(m)) = plan.family.build(plan.base.as_ref()) {
        let y0 = &plan.initial_state;
        if !gearsweep_solver::model::has_jacobian(m.as_ref(), 0.0, y0) {
            progress_note(
                opts,
                &format!(
                    "warning: family {} has no analytic Jacobian: its Lyapunov exponents and \
                     orbit checks use central differences",
                    plan.family.name()
                ),
            );
        }
    }
    let chains_meta = format!("{}..{}", range.start, range.end);

    // Resuming a run that already finished (e.g. a requeued cluster task): nothing to compute.
    if opts.resume && dest_r.exists() && dest_p.exists() {
        let f = OpenedFile::open(&dest_r)?;
        if f.meta("gearsweep.fingerprint") == Some(fingerprint.as_str())
            && f.meta("gearsweep.chains") == Some(chains_meta.as_str())
        {
            let mut summary = SummaryBuilder::new(
                layout.axis_names(),
                plan.row_len(),
                RunSummary {
                    spec: plan.source.clone(),
                    out_dir: out.clone(),
                    chains: range.len(),
                    chains_reused: range.len(),
                    shard: opts.shard,
                    plan_chains: total,
                    ..RunSummary::default()
                },
            );
            let mut f = f;
            while let Some(b) = f.next_batch()? {
                summary.add(&b);
            }
            let mut s = summary.finish();
            s.poincare_rows = OpenedFile::open(&dest_p)?.rows;
            s.files = vec![dest_r, dest_p];
            // A run killed in its basin stage: the sweep is done, the survey resumes.
            if let (Some(bp), None) = (&plan.basins, opts.shard) {
                if !out.join("attractors.parquet").exists() {
                    let meta = result_metadata(&base_meta, &range, total, shard);
                    progress_note(opts, "resuming the attractor survey (mode = \"basins\")");
                    let b = crate::attractors::run(plan, bp, &out, &meta, opts)?;
                    s.files.extend(b.files.iter().cloned());
                    s.basins = Some(b);
                    s.files.extend(crate::pictures::write_all_or_warn(&out));
                    s.elapsed = started.elapsed();
                    return Ok(s);
                }
            }
            s.elapsed = started.elapsed();
            progress_note(opts, "already complete: nothing to resume");
            return Ok(s);
        }
    }
    fs::create_dir_all(&parts).map_err(|e| SweepError::io(&parts, e))?;

    // Where each chain stands (resume: from its checkpoints), and a clean slate otherwise.
    let found = checkpoint::inventory(&parts)?;
    let mut states = Vec::with_capacity(range.len());
    for c in range.clone() {
        let files = found.get(&c).map_or(&[][..], Vec::as_slice);
        if opts.resume {
            states.push(checkpoint::resume_state(files, &fingerprint)?);
        } else {
            for (_, _, path) in files {
                fs::remove_file(path).map_err(|e| SweepError::io(path, e))?;
            }
            states.push(ChainState::default());
        }
    }
    let todo: Vec<usize> = range
        .clone()
        .zip(&states)
        .filter(|(_, s)| !s.done)
        .map(|(c, _)| c)
        .collect();
    let reused = range.len() - todo.len();
    let total_points: u64 = range.clone().map(|c| plan.tasks(c).len() as u64).sum();
    let reused_points: u64 = range
        .clone()
        .zip(&states)
        .map(|(c, s)| {
            if s.done {
                plan.tasks(c).len() as u64
            } else {
                s.next as u64
            }
        })
        .sum();
    let points_resumed: u64 = states
        .iter()
        .filter(|s| !s.done)
        .map(|s| s.next as u64)
        .sum();

    let progress = Progress::new(opts.progress, total_points, reused_points);
    if reused > 0 || points_resumed > 0 {
        progress.message(&format!(
            "resuming: {reused} of {} chains already done, {points_resumed} points of \
             unfinished chains from their checkpoints",
            range.len()
        ));
    }
    let part_props = writer_properties(
        &[
            ("gearsweep.fingerprint".to_string(), fingerprint.clone()),
            ("gearsweep.version".into(), env!("CARGO_PKG_VERSION").into()),
        ],
        plan.row_group_rows,
    );

    let never = AtomicBool::new(false);
    let cancel: &AtomicBool = opts.cancel.as_deref().unwrap_or(&never);
    let begun = AtomicUsize::new(0);
    let computed = AtomicUsize::new(0);
    let budget = opts.max_chains.unwrap_or(usize::MAX);

    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = opts.threads {
        builder = builder.num_threads(t);
    }
    let pool = builder.build()?;
    let open = |c: usize| -> Result<ChainRun, SweepError> {
        // (The folder is made again in case a finishing run of another shard found it empty
        // and removed it.)
        fs::create_dir_all(&parts).map_err(|e| SweepError::io(&parts, e))?;
        let state = &states[c - range.start];
        let sink = ChainSink::new(
            &layout,
            &parts,
            c,
            state,
            part_props.clone(),
            opts.checkpoint,
        );
        Ok(ChainRun::new(plan, c, sink, state))
    };
    let mut times = crate::chain::RunTimes::default();
    let batched = lanes && use_lanes(plan, opts.lanes, todo.len(), pool.current_num_threads());
    if batched {
        let per_worker = todo
            .len()
            .div_ceil(pool.current_num_threads().max(1))
            .max(1);
        let queue = crate::lanes::Queue {
            plan,
            todo: &todo,
            next: AtomicUsize::new(0),
            cancel,
            begun: &begun,
            budget,
            computed: &computed,
            progress: &progress,
            open: &open,
            per_worker,
            plain: crate::lanes::plain_lanes(plan, per_worker),
        };
        for outcome in pool.broadcast(|_| crate::lanes::work(&queue)) {
            outcome?;
        }
    } else {
        let threads = pool.current_num_threads();
        times = pool.install(|| {
            crate::chain::run_chains(
                threads,
                &todo,
                &open,
                &make_solver,
                cancel,
                &begun,
                budget,
                &computed,
                &progress,
            )
        })?;
    }
    progress.finish();

    let computed = computed.into_inner();
    if reused + computed < range.len() {
        return Err(SweepError::Interrupted {
            unit: "chains",
            done: reused + computed,
            total: range.len(),
            dir: parts,
        });
    }

    // Every chain of the range is in a part: merge them in plan order.
    let meta = result_metadata(&base_meta, &range, total, shard);
    let props = writer_properties(&meta, plan.row_group_rows);
    let mut summary = SummaryBuilder::new(
        layout.axis_names(),
        plan.row_len(),
        RunSummary {
            spec: plan.source.clone(),
            out_dir: out.clone(),
            chains: range.len(),
            chains_computed: computed,
            chains_reused: reused,
            shard: opts.shard,
            plan_chains: total,
            batched,
            work: times.work,
            critical_path: times.critical_path,
            redone: times.wasted,
            ..RunSummary::default()
        },
    );
    let mut wr = AtomicParquet::create(&dest_r, layout.regimes_schema(), props.clone())?;
    let mut wp = AtomicParquet::create(&dest_p, layout.poincare_schema(), props)?;
    let mut poincare_rows = 0u64;
    let found = checkpoint::inventory(&parts)?;
    for c in range.clone() {
        let files = found.get(&c).map_or(&[][..], Vec::as_slice);
        for (set, w) in [("regimes", &mut wr), ("poincare", &mut wp)] {
            let schema = if set == "regimes" {
                layout.regimes_schema()
            } else {
                layout.poincare_schema()
            };
            let mut cut = Rebatch::new(schema, MERGE_BATCH_ROWS);
            let mut write =
                |b: &crate::arrow::record_batch::RecordBatch| -> Result<(), SweepError> {
                    if set == "regimes" {
                        summary.add(b);
                    } else {
                        poincare_rows += b.num_rows() as u64;
                    }
                    w.write(b)
                };
            for (_, _, path) in files.iter().filter(|(_, s, _)| s == set) {
                let mut f = OpenedFile::open(path)?;
                check_fingerprint(&f, path, "part file", &fingerprint)?;
                while let Some(b) = f.next_batch()? {
                    for b in cut.push(b)? {
                        write(&b)?;
                    }
                }
            }
            if let Some(b) = cut.finish()? {
                write(&b)?;
            }
        }
    }
    let files = vec![wr.commit()?, wp.commit()?];
    for c in range.clone() {
        for (_, _, path) in found.get(&c).map_or(&[][..], Vec::as_slice) {
            fs::remove_file(path).map_err(|e| SweepError::io(path, e))?;
        }
    }
    // Other shards may be writing into the folder right now: only an unsharded run removes
    // it (when empty); `merge` tidies up after shards.
    if opts.shard.is_none() {
        remove_stale_tmp(&parts);
        let _ = fs::remove_dir(&parts);
    }

    let mut s = summary.finish();
    s.poincare_rows = poincare_rows;
    s.points_resumed = points_resumed;
    s.files = files;
    if opts.shard.is_none() {
        after_sweep(plan, &out, &meta, opts, &mut s)?;
        s.files.extend(crate::pictures::write_all_or_warn(&out));
    }
    s.elapsed = started.elapsed();
    Ok(s)
}

/// The stages that read the whole sweep (`mode = "orbits"`: branches from its periodic
/// attractors; `mode = "basins"`: the attractors of every point), after an unsharded run or
/// after the merge of a sharded one; their files and summaries go into `s`.
fn after_sweep(
    plan: &Plan,
    out: &Path,
    meta: &[(String, String)],
    opts: &RunOptions,
    s: &mut RunSummary,
) -> Result<(), SweepError> {
    if plan.orbits.is_some() {
        progress_note(opts, "following the periodic orbits (mode = \"orbits\")");
        let o = crate::orbits::run(plan, out, meta, opts.progress)?;
        s.files.extend(o.files.iter().cloned());
        s.orbits = Some(o);
    }
    if let Some(bp) = &plan.basins {
        progress_note(
            opts,
            "surveying the attractors of every point (mode = \"basins\")",
        );
        let b = crate::attractors::run(plan, bp, out, meta, opts)?;
        s.files.extend(b.files.iter().cloned());
        s.basins = Some(b);
    }
    Ok(())
}

/// Whether a run takes the batched analysis ([`gearsweep_solver::batch`]) for `chains` chains
/// on `threads` workers: its settings allow it (points the batch cannot take are still
/// analysed one by one inside it) and `mode` asks for it.
fn use_lanes(plan: &Plan, mode: Lanes, chains: usize, threads: usize) -> bool {
    let per_worker = if plan.continues() {
        Lanes::AUTO_CONTINUED_CHAINS_PER_WORKER
    } else {
        Lanes::AUTO_CHAINS_PER_LANE * gearsweep_solver::batch::LANES
    };
    let enough = chains >= per_worker * threads;
    // Only families with a SIMD-lane model batch (`Family::batches`: the bevel pair); the
    // others run point by point whatever `--lanes` says.
    plan.family.batches()
        && gearsweep_solver::batch::batchable(&plan.analysis, &plan.integrator)
        && match mode {
            Lanes::Auto => enough && simd_lanes(),
            Lanes::On => true,
            Lanes::Off => false,
        }
}

/// Whether the batched step loop has a vector copy on this CPU (AVX2 + FMA or AVX-512). Without
/// one it runs the baseline copy, where the model's fused multiply-adds are library calls as in
/// the point-by-point path, so batching gains nothing.
pub(crate) fn simd_lanes() -> bool {
    use gearsweep_solver::integrate::lanes::Kernels;
    Kernels::widest() != Kernels::Baseline
}

/// Remove temporaries a killed run left in `parts` (only when no other process writes there).
fn remove_stale_tmp(parts: &Path) {
    let Ok(entries) = fs::read_dir(parts) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with(".chain-") && name.ends_with(".tmp") {
            let _ = fs::remove_file(e.path());
        }
    }
}

fn progress_note(opts: &RunOptions, text: &str) {
    if opts.progress {
        eprintln!("gearsweep: {text}");
    }
}

/// Rows per batch of the merged files (the batch size the part files are read with): the
/// merge re-cuts every chain's rows into batches of this size ([`Rebatch`]).
const MERGE_BATCH_ROWS: usize = 8192;

/// Merge a complete set of shards in `dir` into `dir/regimes.parquet` and `dir/poincare.parquet`.
///
/// Checks that the shard files of both datasets agree on `n`, on the spec fingerprint, that
/// every `k` in `1..=n` is present, and that their chain ranges tile `0..n_chains` in order;
/// a missing shard is reported by number ([`SweepError::MissingShards`]).
pub fn merge(dir: &Path) -> Result<RunSummary, SweepError> {
    merge_with(dir, &RunOptions::default())
}

/// [`merge`], then the stages a sharded run leaves to the merge (`mode = "orbits"` and
/// `"basins"`: they read the whole sweep), run with `opts`' threads, lanes and progress, from
/// the spec the shards carry in their metadata (`gearsweep.spec`, builtin families).
pub fn merge_with(dir: &Path, opts: &RunOptions) -> Result<RunSummary, SweepError> {
    let started = Instant::now();
    let bad = |message: String| SweepError::BadShards {
        dir: dir.to_path_buf(),
        message,
    };
    // Find n from the file names of the regimes dataset.
    let listing = |set: &str| -> Result<Vec<(usize, usize)>, SweepError> {
        let d = dir.join(set);
        let mut v = Vec::new();
        let entries = fs::read_dir(&d).map_err(|e| SweepError::io(&d, e))?;
        for e in entries {
            let e = e.map_err(|e| SweepError::io(&d, e))?;
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(rest) = name
                .strip_prefix("part-")
                .and_then(|r| r.strip_suffix(".parquet"))
            else {
                continue;
            };
            let Some((k, n)) = rest.split_once("-of-") else {
                continue;
            };
            if let (Ok(k), Ok(n)) = (k.parse::<usize>(), n.parse::<usize>()) {
                v.push((k, n));
            }
        }
        v.sort();
        Ok(v)
    };
    let found_r = listing("regimes")?;
    let found_p = listing("poincare").unwrap_or_default();
    let ns: std::collections::BTreeSet<usize> = found_r.iter().map(|(_, n)| *n).collect();
    let n = match ns.len() {
        0 => return Err(bad("no shard files in regimes/".into())),
        1 => *ns.iter().next().expect("one element"),
        _ => {
            return Err(bad(format!(
                "shard files of different shard counts: {ns:?}; remove the stale ones"
            )))
        }
    };
    let missing: Vec<usize> = (1..=n)
        .filter(|k| !found_r.contains(&(*k, n)) || !found_p.contains(&(*k, n)))
        .collect();
    if !missing.is_empty() {
        return Err(SweepError::MissingShards {
            dir: dir.to_path_buf(),
            n,
            missing,
        });
    }

    // Check the set is one run, and that the chain ranges tile.
    let first = OpenedFile::open(&shard_path(dir, "regimes", 1, n))?;
    let fingerprint = first
        .meta("gearsweep.fingerprint")
        .unwrap_or("")
        .to_string();
    let schema_r = first.schema.clone();
    let mut meta: Vec<(String, String)> = first
        .metadata
        .iter()
        .filter(|(k, _)| {
            k.starts_with("gearsweep.")
                && !matches!(k.as_str(), "gearsweep.shard" | "gearsweep.chains")
        })
        .cloned()
        .collect();
    let n_chains: usize = first
        .meta("gearsweep.n_chains")
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| bad("shard 1 has no gearsweep.n_chains metadata".into()))?;
    drop(first);
    let mut next = 0usize;
    for k in 1..=n {
        for set in ["regimes", "poincare"] {
            let path = shard_path(dir, set, k, n);
            let f = OpenedFile::open(&path)?;
            check_fingerprint(&f, &path, "shard", &fingerprint)?;
            let chains = f.meta("gearsweep.chains").unwrap_or("");
            let range = chains
                .split_once("..")
                .and_then(|(a, b)| Some((a.parse::<usize>().ok()?, b.parse::<usize>().ok()?)));
            match range {
                Some((a, b)) if a == next => {
                    if set == "poincare" {
                        next = b;
                    }
                }
                _ => {
                    return Err(bad(format!(
                        "{}: chain range `{chains}` does not follow chain {next}",
                        path.display()
                    )))
                }
            }
            if f.meta("gearsweep.shard") != Some(format!("{k}/{n}").as_str()) {
                return Err(bad(format!("{}: not shard {k}/{n}", path.display())));
            }
        }
    }
    if next != n_chains {
        return Err(bad(format!(
            "the shards cover chains 0..{next} of {n_chains}"
        )));
    }
    meta.push(("gearsweep.shard".into(), "1/1".into()));
    meta.push(("gearsweep.chains".into(), format!("0..{n_chains}")));
    meta.push(("gearsweep.merged_from".into(), format!("{n} shards")));

    let axes: Vec<String> = axis_names_of(&schema_r);
    let row_len = row_len_of(&meta);
    let row_group_rows = 65_536;
    let props = writer_properties(&meta, row_group_rows);
    let mut summary = SummaryBuilder::new(
        &axes,
        row_len,
        RunSummary {
            spec: meta
                .iter()
                .find(|(k, _)| k == "gearsweep.spec_source")
                .map(|(_, v)| v.clone())
                .unwrap_or_default(),
            out_dir: dir.to_path_buf(),
            chains: n_chains,
            ..RunSummary::default()
        },
    );
    let mut files = Vec::new();
    let mut poincare_rows = 0;
    for set in ["regimes", "poincare"] {
        let schema = OpenedFile::open(&shard_path(dir, set, 1, n))?.schema;
        let mut w =
            AtomicParquet::create(&dir.join(format!("{set}.parquet")), schema, props.clone())?;
        for k in 1..=n {
            let mut f = OpenedFile::open(&shard_path(dir, set, k, n))?;
            while let Some(b) = f.next_batch()? {
                if set == "regimes" {
                    summary.add(&b);
                } else {
                    poincare_rows += b.num_rows() as u64;
                }
                w.write(&b)?;
            }
        }
        files.push(w.commit()?);
    }
    // The shards' shared working folder: every shard is done, so what is left is debris.
    remove_stale_tmp(&dir.join("parts"));
    let _ = fs::remove_dir(dir.join("parts"));
    let mut s = summary.finish();
    s.poincare_rows = poincare_rows;
    s.files = files;
    let spec = meta.iter().find(|(k, _)| k == "gearsweep.spec");
    if let Some((_, text)) = spec {
        let name = Path::new(&s.spec)
            .file_stem()
            .and_then(|n| n.to_str())
            .unwrap_or("spec")
            .to_string();
        // (A spec whose family the builtin set lacks, a library user's own, cannot be read
        // back here: its run has no stage after the sweep to do unless it is one of these.)
        match Plan::from_text(text, &s.spec, &name) {
            Ok(plan) if plan.orbits.is_some() || plan.basins.is_some() => {
                if plan.fingerprint() != fingerprint {
                    return Err(bad(format!(
                        "the spec in the shards' metadata gives fingerprint {} against their {fingerprint} (shards of another gearsweep version?): its orbits or basins stage needs the spec run unsharded",
                        plan.fingerprint()
                    )));
                }
                let opts = RunOptions {
                    shard: None,
                    ..opts.clone()
                };
                after_sweep(&plan, dir, &meta, &opts, &mut s)?;
            }
            Ok(_) => {}
            Err(e) => {
                // Only a run whose stage after the sweep is left undone needs the spec here.
                let run = meta.iter().find(|(k, _)| k == "gearsweep.run");
                let mode = run
                    .and_then(|(_, v)| serde_json::from_str::<serde_json::Value>(v).ok())
                    .and_then(|v| v.get("mode")?.as_str().map(str::to_string));
                let staged = matches!(mode.as_deref(), Some("orbits" | "basins"));
                if staged {
                    return Err(bad(format!(
                        "regimes.parquet and poincare.parquet are merged, but the orbits or basins stage cannot run: the spec in the shards' metadata does not read back ({e}; a family this build lacks?)"
                    )));
                }
            }
        }
    }
    s.files.extend(crate::pictures::write_all_or_warn(dir));
    s.elapsed = started.elapsed();
    Ok(s)
}

/// The axis columns of a regimes schema: those between `point` and `branch`.
fn axis_names_of(schema: &crate::arrow::datatypes::Schema) -> Vec<String> {
    schema
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .skip_while(|n| n == "point")
        .take_while(|n| n != "branch")
        .collect()
}

/// Points per row, from the `gearsweep.axes` metadata (the first axis's `n`).
fn row_len_of(meta: &[(String, String)]) -> usize {
    meta.iter()
        .find(|(k, _)| k == "gearsweep.axes")
        .and_then(|(_, v)| serde_json::from_str::<serde_json::Value>(v).ok())
        .and_then(|v| v.get(0)?.get("n")?.as_u64())
        .unwrap_or(1) as usize
}

/// A flag set by Ctrl-C, for [`RunOptions::cancel`]. The first Ctrl-C asks the run to stop
/// (finished chains are kept for `--resume`); a second one exits at once with status 130.
///
/// Installs a process-wide handler (the `ctrlc` crate: portable, and it runs the handler on
/// its own thread, so no async-signal-safety concerns here); call it once, from a binary.
pub fn interrupt_flag() -> Result<Arc<AtomicBool>, SweepError> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || {
        if f.swap(true, Ordering::SeqCst) {
            eprintln!("gearsweep: interrupted again, exiting");
            std::process::exit(130);
        }
        eprintln!(
            "gearsweep: interrupt: stopping; finished chains are kept (run again with --resume); \
             press Ctrl-C again to quit at once"
        );
    })
    .map_err(|e| SweepError::Option(format!("cannot install the Ctrl-C handler: {e}")))?;
    Ok(flag)
}

#[cfg(test)]
mod tests {
    //! The plumbing (chains, parts, resume, shards, merge, failures) with a cheap stand-in
    //! solver whose answers are exact functions of the parameters and the start state, so
    //! every expectation below is computed independently of the engine.
    use super::*;
    use crate::arrow::array::{Float64Array, StringArray, UInt32Array};
    use crate::arrow::record_batch::RecordBatch;
    use crate::plan::Plan;
    use gearsweep_solver::integrate::Stats;
    use gearsweep_solver::model::family::Params;
    use gearsweep_solver::report::{PointReport, Regime};

    /// Regime from ω_h, final state = y0/2 + ω_h, two Poincaré rows from y0; panics at ω_h = 2.0
    /// and refuses b > 0.45, to exercise both failure paths.
    struct Fake;

    impl PointSolver for Fake {
        fn analyze(&mut self, p: &dyn Params, y0: &[f64]) -> Result<PointReport, String> {
            let p = gearsweep_solver::model::family::BevelFamily::params(p).unwrap();
            if p.omega_h == 2.0 {
                panic!("fake solver bug at omega_h = 2");
            }
            if p.b > 0.45 {
                return Err("fake: b too large".into());
            }
            let period = 1 + ((p.omega_h * 4.0).round() as u32) % 2;
            let mut poincare = Vec::new();
            for k in 0..2 {
                poincare.extend(y0.iter().map(|y| y + k as f64 + p.b));
            }
            Ok(PointReport {
                regime: Regime::Periodic,
                period: Some(period),
                lyapunov_max: -p.omega_h,
                lyapunov_error: f64::NAN,
                lyapunov_band: f64::NAN,
                section_period: f64::NAN,
                lyapunov_spectrum: None,
                transient_periods: 10,
                settled: true,
                contact: None,
                spectral_peaks: vec![],
                xn_min: y0[6],
                xn_max: y0[6] + 1.0,
                xn_rms: 0.5,
                poincare,
                dim: y0.len(),
                final_state: y0.iter().map(|y| y / 2.0 + p.omega_h).collect(),
                handover: Some(y0.iter().map(|y| y / 2.0 + p.omega_h).collect()),
                stats: Stats::default(),
                note: None,
                floquet_max: None,
                orbit_residual: None,
                orbit_checked: false,
            })
        }
        fn reset(&mut self) {}
    }

    /// `Lanes::Auto` batches from 4 independent chains per lane and worker (4 continuation
    /// chains per worker) on, `On` whenever the settings allow it, `Off` never; settings the
    /// batch cannot serve (BDF) never batch. The plain batch is one lane wide for fewer than 8
    /// continuation chains per worker, four for fewer than 32, full otherwise and for
    /// independent points.
    #[test]
    fn lanes_auto_batches_only_with_enough_chains() {
        let dop = plan("[[axis]]\nname = \"omega_h\"\nvalues = [1.5]\n");
        let bdf =
            plan("[[axis]]\nname = \"omega_h\"\nvalues = [1.5]\n[integrator]\nmethod = \"bdf\"\n");
        let chained = plan(
            "[[axis]]\nname = \"omega_h\"\nvalues = [1.5, 1.6]\n[run]\nmode = \"continuation\"\n",
        );
        let per_worker = Lanes::AUTO_CHAINS_PER_LANE * gearsweep_solver::batch::LANES;
        let chained_per_worker = Lanes::AUTO_CONTINUED_CHAINS_PER_WORKER;
        assert!(chained_per_worker < per_worker);
        use crate::lanes::{plain_lanes, FOUR_PLAIN_FROM, FULL_PLAIN_FROM};
        use gearsweep_solver::batch::PlainLanes;
        for (n, want) in [
            (1, PlainLanes::One),
            (FOUR_PLAIN_FROM - 1, PlainLanes::One),
            (FOUR_PLAIN_FROM, PlainLanes::Four),
            (FULL_PLAIN_FROM - 1, PlainLanes::Four),
            (FULL_PLAIN_FROM, PlainLanes::Full),
        ] {
            assert_eq!(plain_lanes(&chained, n), want, "{n} chains per worker");
            assert_eq!(plain_lanes(&dop, n), PlainLanes::Full);
        }
        for threads in [1, 2, 5] {
            let enough = per_worker * threads;
            // On a CPU without AVX2 + FMA, `auto` never batches.
            assert_eq!(use_lanes(&dop, Lanes::Auto, enough, threads), simd_lanes());
            assert!(!use_lanes(&dop, Lanes::Auto, enough - 1, threads));
            let chains = chained_per_worker * threads;
            assert_eq!(
                use_lanes(&chained, Lanes::Auto, chains, threads),
                simd_lanes()
            );
            assert!(!use_lanes(&chained, Lanes::Auto, chains - 1, threads));
            assert!(use_lanes(&dop, Lanes::On, 1, threads));
            assert!(!use_lanes(&dop, Lanes::Off, enough, threads));
            for mode in [Lanes::Auto, Lanes::On, Lanes::Off] {
                assert!(!use_lanes(&bdf, mode, enough, threads));
            }
        }
        assert_eq!(Lanes::parse("auto"), Ok(Lanes::Auto));
        assert_eq!(Lanes::parse("on"), Ok(Lanes::On));
        assert_eq!(Lanes::parse("off"), Ok(Lanes::Off));
        assert!(Lanes::parse("yes").is_err());
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("gearsweep-exec-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        d
    }

    fn plan(text: &str) -> Plan {
        Plan::from_text(text, "test.toml", "test").expect("valid test spec")
    }

    const CONT: &str = r#"
        [[axis]]
        name = "omega_h"
        linspace = [1.5, 2.5, 5]
        [run]
        mode = "continuation"
    "#;

    const MAP: &str = r#"
        [[axis]]
        name = "omega_h"
        values = [1.5, 1.75, 2.25]
        [[axis]]
        name = "b"
        values = [0.2, 0.3, 0.5, 0.4]
    "#;

    fn go(p: &Plan, out: &Path, opts: RunOptions) -> Result<RunSummary, SweepError> {
        let opts = RunOptions {
            out: Some(out.to_path_buf()),
            ..opts
        };
        run_with(p, &opts, "fake", false, || Fake)
    }

    fn read_all(path: &Path) -> RecordBatch {
        OpenedFile::open(path)
            .and_then(OpenedFile::read_all)
            .expect("readable")
    }

    fn col<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> &'a T {
        b.column_by_name(name)
            .and_then(|c| c.as_any().downcast_ref::<T>())
            .unwrap_or_else(|| panic!("column {name}"))
    }

    #[test]
    fn continuation_hands_final_states_on_and_failures_become_rows() {
        let p = plan(CONT);
        let out = tmp("cont");
        let s = go(&p, &out, RunOptions::default()).expect("runs");
        let r = read_all(&out.join("regimes.parquet"));
        // 5 points × (up, down), up first, down in descending ω.
        assert_eq!(r.num_rows(), 10);
        let pts: Vec<u32> = col::<UInt32Array>(&r, "point").values().to_vec();
        assert_eq!(pts, vec![0, 1, 2, 3, 4, 4, 3, 2, 1, 0]);
        let status = col::<StringArray>(&r, "status");
        let om = col::<Float64Array>(&r, "omega_h");
        for i in 0..10 {
            let expect = if om.value(i) == 2.0 {
                "solver-panic"
            } else {
                "ok"
            };
            assert_eq!(status.value(i), expect, "row {i}");
        }
        assert_eq!(s.status_counts.get("solver-panic"), Some(&2));
        // The point after the panic restarts from zeros, and says so.
        let note = col::<StringArray>(&r, "note");
        assert!(note.value(3).contains("restarted"), "{}", note.value(3));
        // Poincaré rows: x_p of a point's first sample is its start state plus b. Up branch:
        // 0 at ω = 1.5, then y/2 + ω = 1.5 at 1.75; 2.0 panics (no rows); 2.25 restarts from 0;
        // 2.5 starts from 0/2 + 2.25.
        let q = read_all(&out.join("poincare.parquet"));
        let xp = col::<Float64Array>(&q, "x_p");
        let first: Vec<f64> = (0..q.num_rows()).step_by(2).map(|i| xp.value(i)).collect();
        let b = p.bevel().unwrap().b;
        assert_eq!(&first[..4], &[b, 1.5 + b, b, 2.25 + b]);
        assert_eq!(
            q.num_rows(),
            2 * 8,
            "two samples for each of the 8 analysed rows"
        );
        assert!(
            !out.join("parts").exists(),
            "parts are removed after the merge"
        );
        // Metadata: the full spec and the resolved base parameters.
        let meta = crate::output::read_metadata(&out.join("regimes.parquet")).expect("meta");
        let get = |k: &str| meta.iter().find(|(a, _)| a == k).map(|(_, v)| v.clone());
        assert_eq!(get("gearsweep.spec").as_deref(), Some(CONT));
        assert!(get("gearsweep.parameters")
            .expect("params")
            .contains("\"omega_h\""));
        assert!(get("gearsweep.integrator")
            .expect("integrator")
            .contains("dop853"));
        let _ = fs::remove_dir_all(&out);
    }

    #[test]
    fn thread_count_does_not_change_a_byte() {
        let p = plan(MAP);
        let (a, b) = (tmp("t1"), tmp("t2"));
        go(
            &p,
            &a,
            RunOptions {
                threads: Some(1),
                ..Default::default()
            },
        )
        .expect("1 thread");
        go(
            &p,
            &b,
            RunOptions {
                threads: Some(2),
                ..Default::default()
            },
        )
        .expect("2 threads");
        for f in ["regimes.parquet", "poincare.parquet"] {
            assert_eq!(
                fs::read(a.join(f)).unwrap(),
                fs::read(b.join(f)).unwrap(),
                "{f}"
            );
        }
        let _ = (fs::remove_dir_all(&a), fs::remove_dir_all(&b));
    }

    #[test]
    fn interrupted_then_resumed_equals_clean_run() {
        let p = plan(MAP);
        let (clean, cut) = (tmp("clean"), tmp("cut"));
        go(&p, &clean, RunOptions::default()).expect("clean");
        let e = go(
            &p,
            &cut,
            RunOptions {
                threads: Some(1),
                max_chains: Some(5),
                ..Default::default()
            },
        )
        .expect_err("interrupted");
        assert!(
            matches!(
                e,
                SweepError::Interrupted {
                    done: 5,
                    total: 12,
                    ..
                }
            ),
            "{e}"
        );
        assert!(!cut.join("regimes.parquet").exists());
        // Lose one finished chain as a kill in mid-write would: only its poincare part is left.
        fs::remove_file(checkpoint::segment_path(
            &cut.join("parts"),
            2,
            0,
            "regimes",
        ))
        .unwrap();
        let s = go(
            &p,
            &cut,
            RunOptions {
                resume: true,
                ..Default::default()
            },
        )
        .expect("resume");
        assert_eq!((s.chains_reused, s.chains_computed), (4, 8));
        for f in ["regimes.parquet", "poincare.parquet"] {
            assert_eq!(
                fs::read(clean.join(f)).unwrap(),
                fs::read(cut.join(f)).unwrap(),
                "{f}"
            );
        }
        // Resuming a finished run computes nothing and leaves the files as they are.
        let again = go(
            &p,
            &cut,
            RunOptions {
                resume: true,
                ..Default::default()
            },
        )
        .expect("again");
        assert_eq!((again.chains_reused, again.chains_computed), (12, 0));
        assert_eq!(again.regime_rows, s.regime_rows);
        assert_eq!(again.poincare_rows, s.poincare_rows);
        assert_eq!(again.status_counts, s.status_counts);
        for f in ["regimes.parquet", "poincare.parquet"] {
            assert_eq!(
                fs::read(clean.join(f)).unwrap(),
                fs::read(cut.join(f)).unwrap(),
                "{f}"
            );
        }
        let _ = (fs::remove_dir_all(&clean), fs::remove_dir_all(&cut));
    }

    /// [`Fake`], setting `cancel` as it starts its `limit`-th point: a kill in mid-chain.
    struct CancelAfter {
        calls: Arc<AtomicUsize>,
        limit: usize,
        cancel: Arc<AtomicBool>,
    }

    impl PointSolver for CancelAfter {
        fn analyze(&mut self, p: &dyn Params, y0: &[f64]) -> Result<PointReport, String> {
            if self.calls.fetch_add(1, Ordering::SeqCst) + 1 == self.limit {
                self.cancel.store(true, Ordering::SeqCst);
            }
            Fake.analyze(p, y0)
        }
        fn reset(&mut self) {}
    }

    /// Run `p` into `out`, cancelled as the `limit`-th point starts.
    fn cut_at(p: &Plan, out: &Path, limit: usize, every: CheckpointEvery) -> SweepError {
        let cancel = Arc::new(AtomicBool::new(false));
        let calls = Arc::new(AtomicUsize::new(0));
        let opts = RunOptions {
            out: Some(out.to_path_buf()),
            threads: Some(1),
            cancel: Some(cancel.clone()),
            checkpoint: every,
            ..Default::default()
        };
        run_with(p, &opts, "fake", false, || CancelAfter {
            calls: calls.clone(),
            limit,
            cancel: cancel.clone(),
        })
        .expect_err("cancelled")
    }

    fn segments(parts: &Path, c: usize) -> Vec<(usize, String)> {
        checkpoint::inventory(parts)
            .unwrap()
            .get(&c)
            .map(|v| v.iter().map(|(k, s, _)| (*k, s.clone())).collect())
            .unwrap_or_default()
    }

    /// A chain cancelled part-way keeps the segments of its checkpoints (by point count or by
    /// the clock); the resumed run continues from the last one, with the exact hand-over state
    /// (including "no usable state" after a panic), and writes the clean run's bytes. A
    /// segment left half-committed (Poincaré file without regimes file) is dropped.
    #[test]
    fn a_chain_resumes_from_its_last_checkpoint() {
        // One chain of 9 points; ω = 2.0 (the 5th) panics, so the 6th restarts with a note.
        let p = plan(
            "[[axis]]\nname = \"omega_h\"\nlinspace = [1.5, 2.5, 9]\n\
             [run]\nmode = \"continuation\"\ndirections = \"up\"\n",
        );
        let clean = tmp("ck-clean");
        go(&p, &clean, RunOptions::default()).expect("clean");
        for (name, every, limit, kept_segments, kept_points) in [
            // Every 3 points: cancelled while the 5th point runs, so points 1-3 are kept.
            ("ck-points", CheckpointEvery::new(3, 1e9).unwrap(), 5, 1, 3),
            // Every point (by the clock): the 5th point (the panic) is recorded and kept too.
            (
                "ck-clock",
                CheckpointEvery::new(1000, 1e-9).unwrap(),
                5,
                5,
                5,
            ),
        ] {
            let cut = tmp(name);
            let e = cut_at(&p, &cut, limit, every);
            assert!(matches!(e, SweepError::Interrupted { done: 0, .. }), "{e}");
            let parts = cut.join("parts");
            let segs = segments(&parts, 0);
            assert_eq!(segs.len(), 2 * kept_segments, "{name}: {segs:?}");
            // A kill between the two commits of the next segment.
            fs::copy(
                checkpoint::segment_path(&parts, 0, 0, "poincare"),
                checkpoint::segment_path(&parts, 0, kept_segments, "poincare"),
            )
            .unwrap();
            let s = go(
                &p,
                &cut,
                RunOptions {
                    resume: true,
                    checkpoint: every,
                    ..Default::default()
                },
            )
            .expect("resume");
            assert_eq!(s.points_resumed, kept_points, "{name}");
            assert_eq!((s.chains_reused, s.chains_computed), (0, 1), "{name}");
            for f in ["regimes.parquet", "poincare.parquet"] {
                assert_eq!(
                    fs::read(clean.join(f)).unwrap(),
                    fs::read(cut.join(f)).unwrap(),
                    "{name}: {f}"
                );
            }
            assert!(!parts.exists(), "{name}: segments removed after the merge");
            let _ = fs::remove_dir_all(&cut);
        }
        // A run without --resume starts afresh over old segments.
        let cut = tmp("ck-fresh");
        cut_at(&p, &cut, 5, CheckpointEvery::new(2, 1e9).unwrap());
        let s = go(&p, &cut, RunOptions::default()).expect("fresh");
        assert_eq!(s.points_resumed, 0);
        assert_eq!(
            fs::read(clean.join("regimes.parquet")).unwrap(),
            fs::read(cut.join("regimes.parquet")).unwrap()
        );
        // A checkpoint whose state does not parse is an error naming the file and the key.
        let bad = tmp("ck-bad");
        cut_at(&p, &bad, 5, CheckpointEvery::new(2, 1e9).unwrap());
        let seg = checkpoint::segment_path(&bad.join("parts"), 0, 1, "regimes");
        let batch = read_all(&seg);
        let mut meta = crate::output::read_metadata(&seg).unwrap();
        for (k, v) in meta.iter_mut() {
            if k == "gearsweep.checkpoint.state" {
                *v = "not hex".into();
            }
        }
        crate::output::write_file(&seg, &batch, writer_properties(&meta, 1024)).unwrap();
        let e = go(
            &p,
            &bad,
            RunOptions {
                resume: true,
                ..Default::default()
            },
        )
        .expect_err("bad checkpoint");
        let text = e.to_string();
        assert!(
            text.contains("chain-000000-00001.regimes.parquet")
                && text.contains("gearsweep.checkpoint.state"),
            "{text}"
        );
        let _ = (
            fs::remove_dir_all(&clean),
            fs::remove_dir_all(&cut),
            fs::remove_dir_all(&bad),
        );
    }

    /// [`Fake`]'s reports, handed over as a real analysis does and then lingering, so a chain's
    /// points overlap: odd points (by ω·8) first hand over a provisional state, which even
    /// ones confirm and odd ones revoke (a retried transient) by handing over another final
    /// state: the provisional one plus 1. Records how many points were in flight at once.
    struct Pipelined {
        in_flight: Arc<AtomicUsize>,
        most: Arc<AtomicUsize>,
    }

    impl PointSolver for Pipelined {
        fn analyze(&mut self, p: &dyn Params, y0: &[f64]) -> Result<PointReport, String> {
            Fake.analyze(p, y0)
        }
        fn analyze_with(
            &mut self,
            p: &dyn Params,
            y0: &[f64],
            handover: &mut dyn FnMut(gearsweep_solver::classify::Handover<'_>),
        ) -> Result<PointReport, String> {
            use gearsweep_solver::classify::Handover;
            // Counted out on every exit, the panic of `Fake` included.
            struct Out<'a>(&'a AtomicUsize);
            impl Drop for Out<'_> {
                fn drop(&mut self) {
                    self.0.fetch_sub(1, Ordering::SeqCst);
                }
            }
            let now = self.in_flight.fetch_add(1, Ordering::SeqCst) + 1;
            let _out = Out(&self.in_flight);
            self.most.fetch_max(now, Ordering::SeqCst);
            let mut r = Fake.analyze(p, y0);
            if let Ok(r) = &mut r {
                let w = p.get("omega_h").unwrap_or(0.0);
                let fin = r.final_state.clone();
                match (w * 8.0).round() as i64 % 4 {
                    // Final at once.
                    0 => handover(Handover::Final(Some(&fin))),
                    // Provisional, confirmed later.
                    1 | 2 => handover(Handover::Provisional(&fin)),
                    // Provisional, then revoked by another final state.
                    _ => {
                        let other: Vec<f64> = fin.iter().map(|v| v - 1.0).collect();
                        handover(Handover::Provisional(&other));
                    }
                }
                std::thread::sleep(std::time::Duration::from_millis(30));
                handover(Handover::Final(Some(&fin)));
                r.handover = Some(fin);
            }
            r
        }
        fn reset(&mut self) {}
    }

    /// A chain pipelined over several workers (points handed over early, provisional hand-overs
    /// confirmed and revoked, failures on the way) writes the rows of the same chain run one
    /// point at a time, byte for byte, on any thread count; and its points did overlap.
    #[test]
    fn pipelined_chains_write_the_point_by_point_rows() {
        // ω = 1.5 … 2.5 by 1/16: every case of `Pipelined` and the panic at ω = 2.
        let p = plan(
            "[[axis]]\nname = \"omega_h\"\nlinspace = [1.5, 2.5, 17]\n\
             [run]\nmode = \"continuation\"\n",
        );
        let reference = tmp("pipe-ref");
        go(&p, &reference, RunOptions::default()).expect("point by point");
        for threads in [1, 2, 4] {
            let out = tmp(&format!("pipe-{threads}"));
            let (in_flight, most) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
            let opts = RunOptions {
                out: Some(out.clone()),
                threads: Some(threads),
                ..Default::default()
            };
            let s = run_with(&p, &opts, "fake", false, || Pipelined {
                in_flight: in_flight.clone(),
                most: most.clone(),
            })
            .expect("pipelined");
            for f in ["regimes.parquet", "poincare.parquet"] {
                assert_eq!(
                    fs::read(reference.join(f)).unwrap(),
                    fs::read(out.join(f)).unwrap(),
                    "{threads} threads: {f}"
                );
            }
            let most = most.load(Ordering::SeqCst);
            match threads {
                1 => assert_eq!(most, 1),
                // Two chains, and a chain's next point runs while its current one lingers.
                4 => assert!(most > 2, "{threads} threads: at most {most} points at once"),
                _ => {}
            }
            assert!(!s.work.is_zero() && s.critical_path < s.work / 2, "{s:?}");
            let _ = fs::remove_dir_all(&out);
        }
        let _ = fs::remove_dir_all(&reference);
    }

    /// The real analysis through the pipelined runner: the rows of a one-chain continuation
    /// on 1 and 3 threads are the same bytes, and every point's label, period and λ are those
    /// of the solver crate's `Analyzer` run by hand along the chain (each point from the
    /// previous one's final state, the rule of a chain run one point at a time).
    #[test]
    fn real_chains_follow_the_final_states_on_any_thread_count() {
        let text = "[[axis]]\nname = \"omega_h\"\nlinspace = [1.8, 1.95, 7]\n\
                    [run]\nmode = \"continuation\"\ndirections = \"up\"\n\
                    [analysis]\ntransient_block = 20\nmax_transient_periods = 400\n\
                    record_periods = 64\np_max = 16\n\
                    [integrator]\nrtol = 1e-8\natol = 1e-8\n";
        let p = plan(text);
        let mut files = Vec::new();
        for threads in [1, 3] {
            let out = tmp(&format!("real-{threads}"));
            let opts = RunOptions {
                out: Some(out.clone()),
                threads: Some(threads),
                ..Default::default()
            };
            run_with(&p, &opts, "real", false, || AnalyzerSolver::new(&p)).expect("runs");
            files.push(
                ["regimes.parquet", "poincare.parquet"].map(|f| fs::read(out.join(f)).unwrap()),
            );
            if threads == 3 {
                let r = read_all(&out.join("regimes.parquet"));
                let lam = col::<Float64Array>(&r, "lyapunov_max");
                let transient = col::<UInt32Array>(&r, "transient_periods");
                let mut analyzer =
                    gearsweep_solver::classify::Analyzer::new(&p.analysis, &p.integrator, 14, 0)
                        .unwrap();
                let mut y = p.initial_state.clone();
                for (row, task) in p.tasks(0).iter().enumerate() {
                    let model = p
                        .family
                        .build(p.params_at(task.point).unwrap().as_ref())
                        .unwrap();
                    let want = analyzer.analyze_built(&model, &y);
                    // (The label may be revised by the orbit check after the analysis.)
                    assert_eq!(transient.value(row), want.transient_periods, "row {row}");
                    assert_eq!(
                        lam.value(row).to_bits(),
                        want.lyapunov_max.to_bits(),
                        "row {row}"
                    );
                    y = want.usable_final_state().expect("bounded");
                }
            }
            let _ = fs::remove_dir_all(&out);
        }
        assert!(files[0] == files[1], "1 and 3 threads differ");
    }

    #[test]
    fn resume_refuses_parts_of_another_spec() {
        let out = tmp("mismatch");
        go(
            &plan(MAP),
            &out,
            RunOptions {
                threads: Some(1),
                max_chains: Some(2),
                ..Default::default()
            },
        )
        .expect_err("interrupted");
        let other = plan(&MAP.replace("2.25", "2.3"));
        let e = go(
            &other,
            &out,
            RunOptions {
                resume: true,
                ..Default::default()
            },
        )
        .expect_err("mismatch");
        assert!(matches!(e, SweepError::Mismatch { .. }), "{e}");
        let _ = fs::remove_dir_all(&out);
    }

    #[test]
    fn four_shards_merge_to_the_unsharded_rows() {
        for text in [CONT, MAP] {
            let p = plan(text);
            let (whole, sharded) = (tmp("whole"), tmp("sharded"));
            go(&p, &whole, RunOptions::default()).expect("whole");
            for k in [3, 1, 4] {
                go(
                    &p,
                    &sharded,
                    RunOptions {
                        shard: Some((k, 4)),
                        ..Default::default()
                    },
                )
                .expect("shard");
            }
            match merge(&sharded) {
                Err(SweepError::MissingShards { n: 4, missing, .. }) => {
                    assert_eq!(missing, vec![2])
                }
                other => panic!("expected a missing shard, got {other:?}"),
            }
            go(
                &p,
                &sharded,
                RunOptions {
                    shard: Some((2, 4)),
                    ..Default::default()
                },
            )
            .expect("shard 2");
            assert!(shard_path(&sharded, "regimes", 2, 4).exists());
            let s = merge(&sharded).expect("merge");
            assert_eq!(
                s.regime_rows,
                p.n_points() as u64 * if text == CONT { 2 } else { 1 }
            );
            for f in ["regimes.parquet", "poincare.parquet"] {
                let (a, b) = (read_all(&whole.join(f)), read_all(&sharded.join(f)));
                assert_eq!(a.schema().fields(), b.schema().fields(), "{f}");
                assert_eq!(a.columns(), b.columns(), "{f}");
            }
            let _ = (fs::remove_dir_all(&whole), fs::remove_dir_all(&sharded));
        }
    }

    #[test]
    fn bad_options_are_errors() {
        let p = plan(CONT);
        let out = tmp("opts");
        for o in [
            RunOptions {
                shard: Some((0, 4)),
                ..Default::default()
            },
            RunOptions {
                shard: Some((5, 4)),
                ..Default::default()
            },
            RunOptions {
                threads: Some(0),
                ..Default::default()
            },
        ] {
            assert!(matches!(go(&p, &out, o), Err(SweepError::Option(_))));
        }
        let _ = fs::remove_dir_all(&out);
    }

    #[test]
    fn summary_lists_intervals_per_branch() {
        let p = plan(CONT);
        let out = tmp("summary");
        let s = go(&p, &out, RunOptions::default()).expect("runs");
        // ω = 1.5, 1.75 → period 1+ (6,7)%2 = 1, 2; 2.0 panics; 2.25 → 2, 2.5 → 1.
        let up: Vec<(f64, f64, &str)> = s
            .intervals
            .iter()
            .filter(|i| i.branch == "up")
            .map(|i| (i.from, i.to, i.label.as_str()))
            .collect();
        assert_eq!(
            up,
            vec![
                (1.5, 1.5, "period-1"),
                (1.75, 1.75, "period-2"),
                (2.0, 2.0, "solver-panic"),
                (2.25, 2.25, "period-2"),
                (2.5, 2.5, "period-1"),
            ]
        );
        let text = s.to_string();
        assert!(
            text.contains("  1.75 ") && text.contains("period-2 (up)") && text.contains("(down)"),
            "{text}"
        );
        let _ = fs::remove_dir_all(&out);
    }
}
