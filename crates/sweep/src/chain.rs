//! One chain of a plan in progress, and the runner that keeps every core busy with chains.
//!
//! A chain's points are started in order, each from the state the previous point handed over
//! ([`PointReport::handover`]: the end of its first record), and its rows are written in order.
//! The two are decoupled: [`ChainRun::issue`] hands out the next point as soon as the previous
//! one has handed over ([`ChainRun::hand_over`]), and [`ChainRun::finish`] takes a finished
//! point's outcome in any order and writes the rows that are then complete.
//!
//! [`run_chains`] uses this to pipeline a chain: a point's analysis calls back when its first
//! record is judged, the next point is spawned onto the pool right then, and the rest of the
//! point (its Lyapunov run, label, orbit check) goes on concurrently on the worker that began
//! it. Every point's numbers depend only on its parameters and start state, and a start state
//! only on the previous point's hand-over, so the rows are the same whatever the thread count
//! and whichever worker ran which point.

use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use gearsweep_solver::classify::Handover;
use gearsweep_solver::model::family::Params;
use gearsweep_solver::report::PointReport;
use parquet::file::properties::WriterProperties;

use crate::checkpoint::{self, ChainState, CheckpointEvery};
use crate::error::SweepError;
use crate::output::{AtomicParquet, Layout, PointRecord, Status};
use crate::plan::{self, Plan};
use crate::progress::Progress;
use crate::solver::PointSolver;

/// The segment files of one chain, written point by point as the chain runs (so memory does
/// not grow with the chain's length) and committed at every checkpoint.
pub(crate) struct ChainSink<'a> {
    layout: &'a Layout,
    parts: &'a Path,
    chain: usize,
    /// Index of the segment being written.
    segment: usize,
    props: WriterProperties,
    every: CheckpointEvery,
    /// The open segment's regimes and Poincaré files (opened at its first row).
    open: Option<(AtomicParquet, AtomicParquet)>,
    /// Points written and time since the last checkpoint.
    since_points: usize,
    since: Instant,
}

impl<'a> ChainSink<'a> {
    /// The sink of chain `c`, whose segments `0..state.segments` are already written.
    pub(crate) fn new(
        layout: &'a Layout,
        parts: &'a Path,
        c: usize,
        state: &ChainState,
        props: WriterProperties,
        every: CheckpointEvery,
    ) -> Self {
        ChainSink {
            layout,
            parts,
            chain: c,
            segment: state.segments,
            props,
            every,
            open: None,
            since_points: 0,
            since: Instant::now(),
        }
    }

    fn segment_files(&self) -> Result<(AtomicParquet, AtomicParquet), SweepError> {
        let at = |set: &str| checkpoint::segment_path(self.parts, self.chain, self.segment, set);
        Ok((
            AtomicParquet::create(
                &at("regimes"),
                self.layout.regimes_schema(),
                self.props.clone(),
            )?,
            AtomicParquet::create(
                &at("poincare"),
                self.layout.poincare_schema(),
                self.props.clone(),
            )?,
        ))
    }

    fn push(&mut self, record: &PointRecord) -> Result<(), SweepError> {
        if self.open.is_none() {
            self.open = Some(self.segment_files()?);
        }
        let (r, p) = self.layout.encode(std::slice::from_ref(record))?;
        let (wr, wp) = self.open.as_mut().expect("opened above");
        wr.write(&r)?;
        wp.write(&p)?;
        self.since_points += 1;
        Ok(())
    }

    fn due(&self) -> bool {
        self.every.due(self.since_points, self.since.elapsed())
    }

    /// Close the open segment (an empty one if no row came since the last checkpoint) with the
    /// chain's next point and hand-over state: Poincaré file first, since the regimes file
    /// marks the segment complete.
    fn checkpoint(
        &mut self,
        next: usize,
        carry: Option<&[f64]>,
        done: bool,
    ) -> Result<(), SweepError> {
        let (wr, wp) = match self.open.take() {
            Some(files) => files,
            None => self.segment_files()?,
        };
        wp.commit()?;
        wr.commit_with(&checkpoint::checkpoint_metadata(next, carry, done))?;
        self.segment += 1;
        self.since_points = 0;
        self.since = Instant::now();
        Ok(())
    }
}

/// What a point is solved from: its parameters and its start state.
pub(crate) type PointInput = (Box<dyn Params>, Vec<f64>);

/// A point handed out and not yet written: what it started from, for its row and for a
/// checkpoint taken just before it.
struct Issued {
    /// Tells this issue of the point from an earlier one that was revoked (and from every
    /// issue of other chains).
    gen: u64,
    /// The hand-over it started from (`None`: restarted from the initial state).
    carry: Option<Vec<f64>>,
    note: Option<String>,
    dim: usize,
    /// Whether it started from a final hand-over (or from a provisional one since confirmed).
    /// Its row is written once it is finished, this holds, and the row before it is written.
    start_final: bool,
    /// The provisional state it handed its successor, until its final hand-over.
    provisional: Option<Vec<f64>>,
    /// Whether its provisional hand-over was confirmed by its final one.
    early: bool,
    /// Its outcome, once finished.
    outcome: Option<Outcome>,
    timing: Option<Timing>,
}

/// A finished point: status, report, and why (a note).
type Outcome = (Status, Option<PointReport>, Option<String>);

/// When a point handed over and finished, from its start (the pipelined path measures them).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Timing {
    pub(crate) provisional: Option<std::time::Duration>,
    pub(crate) final_at: std::time::Duration,
    pub(crate) total: std::time::Duration,
}

/// Work and critical path of the points written (pipelined path; zero otherwise), and the work
/// of points analysed from a provisional hand-over that was then revoked.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ChainTimes {
    pub(crate) work: std::time::Duration,
    pub(crate) span: std::time::Duration,
    pub(crate) wasted: std::time::Duration,
}

/// One chain in progress: its points in order, the state handed from point to point, and its
/// segment files. The point-by-point path ([`run_chain`]), the pipelined one ([`run_chains`])
/// and the batched one ([`crate::lanes`]) all walk a chain with it, so they write the same rows.
pub(crate) struct ChainRun<'a> {
    plan: &'a Plan,
    tasks: Vec<plan::Task>,
    /// Index of the next point to hand out, and the state handed over for it.
    issued: usize,
    carry: Option<Vec<f64>>,
    /// Whether `carry` is final (not provisional).
    carry_final: bool,
    /// Whether the last point handed out has handed over (so the next one can start).
    handed: bool,
    /// Index of the next row to write.
    written: usize,
    /// Points handed out and not yet written, by index.
    flight: BTreeMap<usize, Issued>,
    next_gen: u64,
    /// The point last handed out by [`ChainRun::next_point`].
    pending: Option<(usize, u64)>,
    pub(crate) times: ChainTimes,
    sink: ChainSink<'a>,
}

impl<'a> ChainRun<'a> {
    /// Chain `c` from where `state` says it stands (the start for a fresh chain).
    pub(crate) fn new(plan: &'a Plan, c: usize, sink: ChainSink<'a>, state: &ChainState) -> Self {
        ChainRun {
            plan,
            tasks: plan.tasks(c),
            issued: state.next,
            carry: state.carry.clone(),
            carry_final: true,
            handed: true,
            written: state.next,
            flight: BTreeMap::new(),
            // Issue numbers unique across chains: a revoked analysis may still be running
            // when its chain completes and another chain takes its slot (`run_chains`).
            next_gen: (c as u64) << 32,
            pending: None,
            times: ChainTimes::default(),
            sink,
        }
    }

    /// Whether every row is written.
    pub(crate) fn complete(&self) -> bool {
        self.written == self.tasks.len()
    }

    /// Whether the issue `gen` of point `k` is still wanted (not revoked, not written).
    fn live(&self, k: usize, gen: u64) -> bool {
        self.flight.get(&k).is_some_and(|i| i.gen == gen)
    }

    /// The next point to solve, `(index, issue, input)`, once the point before it has handed
    /// over (provisionally or finally); `None` when all are handed out or the last one has not
    /// handed over yet. Points whose parameters are invalid become `invalid-params` outcomes on
    /// the way (their rows are written in order by [`ChainRun::flush`]).
    pub(crate) fn issue(&mut self) -> Option<(usize, u64, PointInput)> {
        while self.issued < self.tasks.len() && self.handed {
            let k = self.issued;
            let task = self.tasks[k];
            let carry = self.carry.take();
            let start_final = self.carry_final;
            let mut note = None;
            let y0 = match (task.continued, &carry) {
                (true, Some(y)) => y.clone(),
                (true, None) => {
                    note = Some(
                        "restarted from the initial state: the previous point left no usable state"
                            .to_string(),
                    );
                    self.plan.start_state(task.point, task.branch)
                }
                (false, _) => self.plan.start_state(task.point, task.branch),
            };
            self.issued += 1;
            self.next_gen += 1;
            let gen = self.next_gen;
            let mut issued = Issued {
                gen,
                carry,
                note,
                dim: y0.len(),
                start_final,
                provisional: None,
                early: false,
                outcome: None,
                timing: None,
            };
            match self.plan.params_at(task.point) {
                Err(e) => {
                    issued.outcome = Some((Status::InvalidParams, None, Some(e.to_string())));
                    self.flight.insert(k, issued);
                    // Nothing is handed over: the next point restarts.
                    self.carry = None;
                    self.carry_final = true;
                    self.handed = true;
                }
                Ok(params) => {
                    self.flight.insert(k, issued);
                    self.handed = false;
                    return Some((k, gen, (params, y0)));
                }
            }
        }
        None
    }

    /// Issue `gen` of point `k` hands over `h`; `false` if that issue was revoked meanwhile
    /// (then nothing changes). A final state that differs from the provisional one handed
    /// before revokes every point after `k` (they started from the provisional state): they are
    /// issued again from the final one.
    pub(crate) fn hand_over(&mut self, k: usize, gen: u64, h: Handover<'_>) -> bool {
        if !self.live(k, gen) {
            return false;
        }
        let i = self.flight.get_mut(&k).expect("live");
        let dim = i.dim;
        let fit = |y: &[f64]| (y.len() == dim).then(|| y.to_vec());
        match h {
            Handover::Provisional(y) => {
                i.provisional = fit(y);
                self.carry = i.provisional.clone();
                self.carry_final = false;
                self.handed = true;
            }
            Handover::Final(y) => {
                let y = y.and_then(fit);
                let provisional = i.provisional.take();
                let started_early = k + 1 < self.issued;
                let bits = |v: &Option<Vec<f64>>| {
                    v.as_ref()
                        .map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
                };
                let confirmed = provisional.is_some() && bits(&provisional) == bits(&y);
                // (The critical path counts a confirmed provisional hand-over as the point's
                // lead, whether or not a worker was free to start the successor then.)
                i.early = confirmed;
                if started_early && confirmed {
                    // The successor started from exactly this state.
                    if let Some(next) = self.flight.get_mut(&(k + 1)) {
                        next.start_final = true;
                    }
                } else {
                    if started_early {
                        // Revoked: everything after `k` is redone from the final state.
                        let stale: Vec<usize> =
                            self.flight.range(k + 1..).map(|(&j, _)| j).collect();
                        for j in stale {
                            if let Some(t) = self.flight.remove(&j).and_then(|s| s.timing) {
                                self.times.wasted += t.total;
                            }
                        }
                        self.issued = k + 1;
                    }
                    self.carry = y;
                    self.carry_final = true;
                    self.handed = true;
                }
            }
        }
        true
    }

    /// Issue `gen` of point `k` is finished: write the rows that are now complete. A revoked
    /// issue's outcome is dropped (its work counted as wasted).
    pub(crate) fn finish(
        &mut self,
        k: usize,
        gen: u64,
        outcome: Outcome,
        timing: Option<Timing>,
        progress: &Progress,
    ) -> Result<(), SweepError> {
        if !self.live(k, gen) {
            if let Some(t) = timing {
                self.times.wasted += t.total;
            }
            return Ok(());
        }
        if let Some(i) = self.flight.get_mut(&k) {
            i.outcome = Some(outcome);
            i.timing = timing;
        }
        self.flush(progress)
    }

    /// Write every row that is complete, in order (a finished point whose start is final, and
    /// the invalid points after it), with the checkpoints that fall due between them.
    pub(crate) fn flush(&mut self, progress: &Progress) -> Result<(), SweepError> {
        while let Some(i) = self.flight.get(&self.written) {
            if i.outcome.is_none() || !i.start_final {
                break;
            }
            let i = self.flight.remove(&self.written).expect("present");
            if let Some(t) = i.timing {
                self.times.work += t.total;
                // The chain waits for this point until it hands over what its successor used.
                let lead = match (i.early, t.provisional) {
                    (true, Some(p)) => p,
                    _ => t.final_at,
                };
                self.times.span += if self.written + 1 == self.tasks.len() {
                    t.total
                } else {
                    lead
                };
            }
            let (status, report, why) = i.outcome.expect("checked");
            let task = self.tasks[self.written];
            let note = match (why, i.note) {
                (Some(a), Some(b)) => Some(format!("{a}; {b}")),
                (a, b) => a.or(b),
            };
            self.sink.push(&PointRecord {
                point: task.point as u32,
                axis_values: self.plan.axis_values(task.point),
                branch: task.branch.label(),
                status,
                note,
                report,
            })?;
            progress.inc(1);
            self.written += 1;
            if !self.complete() && self.sink.due() {
                // The next point starts from what it was (or will be) handed: final now, since
                // the point before it has finished.
                let carry = match self.flight.get(&self.written) {
                    Some(next) => next.carry.clone(),
                    None => self.carry.clone(),
                };
                self.sink
                    .checkpoint(self.written, carry.as_deref(), false)?;
            }
        }
        Ok(())
    }

    /// The next point to solve, one point at a time ([`run_chain`], which takes its index and
    /// issue back from `pending` once it is solved); `None` when the chain is done. Invalid
    /// points' rows are written on the way.
    pub(crate) fn next_point(
        &mut self,
        progress: &Progress,
    ) -> Result<Option<PointInput>, SweepError> {
        let next = self.issue();
        // Invalid points issued on the way are finished: write their rows.
        self.flush(progress)?;
        Ok(next.map(|(k, gen, input)| {
            self.pending = Some((k, gen));
            input
        }))
    }

    /// Forget every point handed out and not finished, and whatever was finished after the
    /// first of them: the chain goes on from its first unfinished point, from the state that
    /// point started from (so a chain whose solver was lost with several points in flight,
    /// e.g. to a panic in a batch, continues with the same rows).
    pub(crate) fn rewind(&mut self) {
        self.pending = None;
        let first = self
            .flight
            .iter()
            .find(|(_, i)| i.outcome.is_none())
            .map(|(&k, _)| k);
        let Some(k) = first else {
            return;
        };
        let dropped = self.flight.split_off(&k);
        let start = dropped.into_values().next().expect("point k is in flight");
        self.issued = k;
        self.carry = start.carry;
        self.carry_final = true;
        self.handed = true;
    }

    /// All points written: the last checkpoint, which marks the chain done.
    pub(crate) fn commit(mut self) -> Result<(), SweepError> {
        let carry = self.carry.take();
        self.sink.checkpoint(self.written, carry.as_deref(), true)
    }
}

/// Compute one chain, one point at a time, into its segment files; `false` when cancelled
/// part-way (the open segment is dropped; the chain resumes from its last checkpoint).
pub(crate) fn run_chain<S: PointSolver>(
    mut chain: ChainRun,
    solver: &mut S,
    cancel: &AtomicBool,
    progress: &Progress,
) -> Result<bool, SweepError> {
    loop {
        if cancel.load(Ordering::Relaxed) {
            return Ok(false);
        }
        let Some((params, y0)) = chain.next_point(progress)? else {
            break;
        };
        // The final state handed over during the analysis, as the pipelined path uses it (a
        // panic after the hand-over keeps it); nothing when the analysis never got there.
        let mut handed = None;
        let outcome = solve_guarded(solver, params.as_ref(), &y0, &mut |h| {
            if let Handover::Final(y) = h {
                handed = Some(y.map(<[f64]>::to_vec));
            }
        });
        let Some((k, gen)) = chain.pending.take() else {
            break;
        };
        chain.hand_over(k, gen, Handover::Final(handed.flatten().as_deref()));
        chain.finish(k, gen, outcome, None, progress)?;
    }
    chain.commit()?;
    Ok(true)
}

/// The one call into the solver, with its failures turned into statuses: an invalid model is
/// `invalid-params`, a panic (a solver bug) is `solver-panic` and costs only this point.
pub(crate) fn solve_guarded<S: PointSolver>(
    solver: &mut S,
    params: &dyn Params,
    y0: &[f64],
    handover: &mut dyn FnMut(Handover<'_>),
) -> Outcome {
    match catch_unwind(AssertUnwindSafe(|| {
        solver.analyze_with(params, y0, handover)
    })) {
        Ok(Ok(r)) => {
            let note = r.note.clone();
            (Status::of_regime(r.regime), Some(r), note)
        }
        Ok(Err(msg)) => (Status::InvalidParams, None, Some(msg)),
        Err(panic) => {
            // The solver's scratch may be half-updated: start it afresh.
            solver.reset();
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            (
                Status::SolverPanic,
                None,
                Some(format!("solver panicked: {msg}")),
            )
        }
    }
}

/// What the tasks of [`run_chains`] share.
struct Shared<'a, S, F> {
    todo: &'a [usize],
    open: &'a (dyn Fn(usize) -> Result<ChainRun<'a>, SweepError> + Sync),
    make_solver: &'a F,
    /// One solver per worker thread, built on first use and reused for every point it runs.
    solvers: Vec<Mutex<Option<S>>>,
    /// The chains in progress, one slot per worker (at most one chain per worker is started at
    /// a time, another in the slot of one that completes), so memory does not grow with the
    /// number of chains. `None`: free.
    chains: Vec<Mutex<Option<ChainRun<'a>>>>,
    next_chain: AtomicUsize,
    cancel: &'a AtomicBool,
    begun: &'a AtomicUsize,
    budget: usize,
    computed: &'a AtomicUsize,
    progress: &'a Progress,
    /// The first error; once set, nothing new starts.
    error: Mutex<Option<SweepError>>,
    failed: AtomicBool,
    /// Work, critical path and wasted work of the chains completed.
    times: Mutex<RunTimes>,
    threads: usize,
    /// Points spawned and not yet started, and points being analysed: a point that would
    /// start from a provisional hand-over is spawned only while a worker would otherwise idle
    /// (none queued, fewer busy than threads), so speculation never delays confirmed work.
    queued: AtomicUsize,
    busy: AtomicUsize,
}

/// Work and critical path of a pipelined run ([`run_chains`]), summed over its chains (the
/// critical path of the run is that of its longest chain).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct RunTimes {
    /// Time spent analysing the points written, on all workers.
    pub(crate) work: std::time::Duration,
    /// The longest chain's critical path: the time each of its points took to hand over what
    /// the next one started from, and its last point's whole analysis.
    pub(crate) critical_path: std::time::Duration,
    /// Analyses from a provisional hand-over that was revoked (redone).
    pub(crate) wasted: std::time::Duration,
}

impl<S, F> Shared<'_, S, F> {
    fn fail(&self, e: SweepError) {
        self.failed.store(true, Ordering::SeqCst);
        let mut slot = lock(&self.error);
        slot.get_or_insert(e);
    }

    fn stopped(&self) -> bool {
        self.failed.load(Ordering::Relaxed) || self.cancel.load(Ordering::Relaxed)
    }

    /// Whether a worker would idle now.
    fn idle_worker(&self) -> bool {
        self.queued.load(Ordering::SeqCst) == 0 && self.busy.load(Ordering::SeqCst) < self.threads
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Run the chains `todo` on the current rayon pool, pipelined: at most one chain per worker
/// is started at first, another whenever one completes, and inside each chain the next point
/// starts as soon as the current one hands over. Chains cancelled part-way are dropped (they
/// resume from their last checkpoint).
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_chains<'a, S, F>(
    threads: usize,
    todo: &'a [usize],
    open: &'a (dyn Fn(usize) -> Result<ChainRun<'a>, SweepError> + Sync),
    make_solver: &'a F,
    cancel: &'a AtomicBool,
    begun: &'a AtomicUsize,
    budget: usize,
    computed: &'a AtomicUsize,
    progress: &'a Progress,
) -> Result<RunTimes, SweepError>
where
    S: PointSolver,
    F: Fn() -> S + Sync,
{
    let shared = Shared {
        todo,
        open,
        make_solver,
        solvers: (0..threads.max(1)).map(|_| Mutex::new(None)).collect(),
        chains: (0..threads.max(1)).map(|_| Mutex::new(None)).collect(),
        next_chain: AtomicUsize::new(0),
        cancel,
        begun,
        budget,
        computed,
        progress,
        error: Mutex::new(None),
        failed: AtomicBool::new(false),
        times: Mutex::new(RunTimes::default()),
        threads: threads.max(1),
        queued: AtomicUsize::new(0),
        busy: AtomicUsize::new(0),
    };
    rayon::scope(|scope| {
        for slot in 0..threads.max(1).min(todo.len()) {
            start_chain(scope, &shared, slot);
        }
    });
    let error = shared.error.into_inner().unwrap_or_else(|p| p.into_inner());
    match error {
        Some(e) => Err(e),
        None => Ok(shared.times.into_inner().unwrap_or_else(|p| p.into_inner())),
    }
}

/// Start the next chain of the queue (if any, and if the run goes on) in the free `slot`.
fn start_chain<'s, 'a: 's, S, F>(
    scope: &rayon::Scope<'s>,
    shared: &'s Shared<'a, S, F>,
    slot: usize,
) where
    S: PointSolver,
    F: Fn() -> S + Sync,
{
    loop {
        if shared.stopped() {
            return;
        }
        let i = shared.next_chain.fetch_add(1, Ordering::Relaxed);
        let Some(&c) = shared.todo.get(i) else {
            return;
        };
        if shared.begun.fetch_add(1, Ordering::Relaxed) >= shared.budget {
            return;
        }
        let mut chain = match (shared.open)(c) {
            Ok(chain) => chain,
            Err(e) => return shared.fail(e),
        };
        let first = chain.issue();
        if let Err(e) = chain.flush(shared.progress) {
            return shared.fail(e);
        }
        let Some((k, gen, input)) = first else {
            // Nothing to solve (every point left was invalid): done.
            match chain.commit() {
                Ok(()) => {
                    shared.computed.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                Err(e) => return shared.fail(e),
            }
        };
        *lock(&shared.chains[slot]) = Some(chain);
        spawn_point(scope, shared, slot, k, gen, input);
        return;
    }
}

/// Hand over `h` from issue `gen` of point `k` of the chain in slot `i`, and spawn the point
/// that can start now, if any.
fn hand_over<'s, 'a: 's, S, F>(
    scope: &rayon::Scope<'s>,
    shared: &'s Shared<'a, S, F>,
    i: usize,
    k: usize,
    gen: u64,
    h: Handover<'_>,
) where
    S: PointSolver,
    F: Fn() -> S + Sync,
{
    let next = {
        let mut guard = lock(&shared.chains[i]);
        let Some(chain) = guard.as_mut() else {
            return;
        };
        if !chain.hand_over(k, gen, h) || shared.stopped() {
            return;
        }
        // A provisional start waits for an idle worker ([`speculate`] starts it then).
        if matches!(h, Handover::Provisional(_)) && !shared.idle_worker() {
            return;
        }
        chain.issue()
    };
    if let Some((k2, gen2, input)) = next {
        spawn_point(scope, shared, i, k2, gen2, input);
    }
}

/// A worker is free: start a point waiting on a provisional hand-over, if one is and no
/// confirmed work is queued.
fn speculate<'s, 'a: 's, S, F>(scope: &rayon::Scope<'s>, shared: &'s Shared<'a, S, F>)
where
    S: PointSolver,
    F: Fn() -> S + Sync,
{
    if shared.stopped() || !shared.idle_worker() {
        return;
    }
    for i in 0..shared.chains.len() {
        let next = lock(&shared.chains[i]).as_mut().and_then(ChainRun::issue);
        if let Some((k, gen, input)) = next {
            return spawn_point(scope, shared, i, k, gen, input);
        }
    }
}

/// Analyse issue `gen` of point `k` of the chain in slot `i` on whichever worker takes it; it
/// hands over to the next point (spawned then) and writes what its finish completes.
fn spawn_point<'s, 'a: 's, S, F>(
    scope: &rayon::Scope<'s>,
    shared: &'s Shared<'a, S, F>,
    i: usize,
    k: usize,
    gen: u64,
    (params, y0): PointInput,
) where
    S: PointSolver,
    F: Fn() -> S + Sync,
{
    shared.queued.fetch_add(1, Ordering::SeqCst);
    scope.spawn(move |scope| {
        shared.busy.fetch_add(1, Ordering::SeqCst);
        shared.queued.fetch_sub(1, Ordering::SeqCst);
        run_point(scope, shared, i, k, gen, params, y0);
        shared.busy.fetch_sub(1, Ordering::SeqCst);
        speculate(scope, shared);
    });
}

/// The task of [`spawn_point`].
fn run_point<'s, 'a: 's, S, F>(
    scope: &rayon::Scope<'s>,
    shared: &'s Shared<'a, S, F>,
    i: usize,
    k: usize,
    gen: u64,
    params: Box<dyn Params>,
    y0: Vec<f64>,
) where
    S: PointSolver,
    F: Fn() -> S + Sync,
{
    {
        let w = rayon::current_thread_index().unwrap_or(0) % shared.solvers.len();
        let mut timing = Timing::default();
        let mut handed = false;
        let (outcome, start) = {
            let mut solver = lock(&shared.solvers[w]);
            let solver = solver.get_or_insert_with(shared.make_solver);
            let start = Instant::now();
            let outcome = solve_guarded(solver, params.as_ref(), &y0, &mut |h| {
                match h {
                    Handover::Provisional(_) => timing.provisional = Some(start.elapsed()),
                    Handover::Final(_) => {
                        timing.final_at = start.elapsed();
                        handed = true;
                    }
                }
                hand_over(scope, shared, i, k, gen, h);
            });
            (outcome, start)
        };
        if !handed {
            // Failed before its final hand-over (invalid model, panic): its successor restarts.
            timing.final_at = start.elapsed();
            hand_over(scope, shared, i, k, gen, Handover::Final(None));
        }
        timing.total = start.elapsed();
        let mut guard = lock(&shared.chains[i]);
        let Some(chain) = guard.as_mut() else {
            return;
        };
        if let Err(e) = chain.finish(k, gen, outcome, Some(timing), shared.progress) {
            *guard = None;
            return shared.fail(e);
        }
        if !chain.complete() {
            return;
        }
        let chain = guard.take().expect("present");
        drop(guard);
        {
            let mut t = lock(&shared.times);
            t.work += chain.times.work;
            t.wasted += chain.times.wasted;
            t.critical_path = t.critical_path.max(chain.times.span);
        }
        match chain.commit() {
            Ok(()) => {
                shared.computed.fetch_add(1, Ordering::Relaxed);
                start_chain(scope, shared, i);
            }
            Err(e) => shared.fail(e),
        }
    }
}
