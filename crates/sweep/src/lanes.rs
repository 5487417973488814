//! The batched execution path: each worker thread runs one
//! [`LaneAnalyzer`](gearsweep_solver::batch::LaneAnalyzer), whose lanes each work through a
//! chain of the plan, taking the next chain from a shared queue when theirs is done.
//!
//! The rows are those of the scalar path ([`crate::execute`]'s `run_chain`) bit for bit: the
//! chain bookkeeping is the same [`ChainRun`], and the batched analysis gives every point the
//! scalar analysis's report. Failures stay per point: an invalid model is an `invalid-params`
//! row, and a panic inside the batch (a solver bug) costs nothing but time — the chains that
//! were in flight are finished by the scalar path, where a panic becomes a `solver-panic` row
//! of its one point.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use gearsweep_solver::batch::{LaneAnalyzer, PointSource, LANES};
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::report::PointReport;

use crate::error::SweepError;
use crate::execute::{solve_guarded, ChainRun};
use crate::output::Status;
use crate::plan::Plan;
use crate::progress::Progress;
use crate::solver::AnalyzerSolver;

/// What the workers share: the queue of chains still to compute and the run's flags.
pub(crate) struct Queue<'a> {
    pub(crate) plan: &'a Plan,
    /// Chains to compute, in plan order; `next` indexes it.
    pub(crate) todo: &'a [usize],
    pub(crate) next: AtomicUsize,
    pub(crate) cancel: &'a AtomicBool,
    /// Chains begun in this invocation, against `budget` (`RunOptions::max_chains`).
    pub(crate) begun: &'a AtomicUsize,
    pub(crate) budget: usize,
    pub(crate) computed: &'a AtomicUsize,
    pub(crate) progress: &'a Progress,
    /// Opens the part files of chain `c`.
    pub(crate) open: &'a (dyn Fn(usize) -> Result<ChainRun<'a>, SweepError> + Sync),
}

impl<'a> Queue<'a> {
    /// The next chain to compute, `None` when the queue is empty, the run cancelled or the
    /// chain budget spent.
    fn take(&self) -> Option<Result<ChainRun<'a>, SweepError>> {
        if self.cancel.load(Ordering::Relaxed) {
            return None;
        }
        let i = self.next.fetch_add(1, Ordering::Relaxed);
        let &c = self.todo.get(i)?;
        if self.begun.fetch_add(1, Ordering::Relaxed) >= self.budget {
            return None;
        }
        Some((self.open)(c))
    }
}

/// One worker's lanes: the chain each lane is working through.
struct Feeder<'q, 'a> {
    queue: &'q Queue<'a>,
    chains: Vec<Option<ChainRun<'a>>>,
    error: Option<SweepError>,
}

impl Feeder<'_, '_> {
    /// Chain `lane` is done: make its files visible.
    fn commit(&mut self, lane: usize) {
        if let Some(chain) = self.chains[lane].take() {
            match chain.commit() {
                Ok(()) => {
                    self.queue.computed.fetch_add(1, Ordering::Relaxed);
                }
                Err(e) => self.error = Some(e),
            }
        }
    }
}

impl PointSource for Feeder<'_, '_> {
    fn next(&mut self, lane: usize) -> Option<(BevelGear, Vec<f64>)> {
        loop {
            // After an error or a cancel, no new points: the lanes drain, and unfinished
            // chains are dropped (their temporaries removed) as on the scalar path.
            if self.error.is_some() || self.queue.cancel.load(Ordering::Relaxed) {
                return None;
            }
            if self.chains[lane].is_none() {
                match self.queue.take()? {
                    Ok(chain) => self.chains[lane] = Some(chain),
                    Err(e) => {
                        self.error = Some(e);
                        return None;
                    }
                }
            }
            let chain = self.chains[lane].as_mut()?;
            match chain.next_point(self.queue.progress) {
                Err(e) => self.error = Some(e),
                Ok(None) => self.commit(lane),
                Ok(Some((params, y0))) => match BevelGear::new(&params) {
                    Ok(gear) => return Some((gear, y0)),
                    Err(e) => {
                        let why = Some(e.to_string());
                        let progress = self.queue.progress;
                        if let Err(e) = chain.record(Status::InvalidParams, None, why, progress) {
                            self.error = Some(e);
                        }
                    }
                },
            }
        }
    }

    fn finished(&mut self, lane: usize, report: PointReport) {
        if let Some(chain) = self.chains[lane].as_mut() {
            let why = report.note.clone();
            let status = Status::of_regime(report.regime);
            if let Err(e) = chain.record(status, Some(report), why, self.queue.progress) {
                self.error = Some(e);
            }
        }
    }
}

/// One worker: lanes fed from `queue` until it is empty.
pub(crate) fn work(queue: &Queue) -> Result<(), SweepError> {
    let plan = queue.plan;
    let mut feeder = Feeder {
        queue,
        chains: (0..LANES).map(|_| None).collect(),
        error: None,
    };
    loop {
        let mut analyzer = LaneAnalyzer::new(&plan.analysis, &plan.integrator)
            .map_err(|e| SweepError::Option(format!("batched analysis: {e}")))?;
        let outcome = catch_unwind(AssertUnwindSafe(|| analyzer.run(&mut feeder)));
        if let Some(e) = feeder.error.take() {
            return Err(e);
        }
        if outcome.is_ok() {
            return Ok(());
        }
        // A panic in the batch: finish the chains in flight one point at a time (their pending
        // points again from their start states), then go on batched with a fresh analyzer.
        let mut solver = AnalyzerSolver::new(plan);
        for lane in 0..LANES {
            let Some(chain) = feeder.chains[lane].as_mut() else {
                continue;
            };
            let mut point = chain.pending_point();
            loop {
                if queue.cancel.load(Ordering::Relaxed) {
                    break;
                }
                let Some((params, y0)) = point.take() else {
                    match chain.next_point(queue.progress)? {
                        Some(p) => {
                            point = Some(p);
                            continue;
                        }
                        None => break,
                    }
                };
                let (status, report, why) = solve_guarded(&mut solver, &params, &y0);
                chain.record(status, report, why, queue.progress)?;
            }
            if queue.cancel.load(Ordering::Relaxed) {
                feeder.chains[lane] = None;
            } else {
                feeder.commit(lane);
            }
            if let Some(e) = feeder.error.take() {
                return Err(e);
            }
        }
    }
}
