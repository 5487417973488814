//! The batched execution path: each worker thread runs one
//! [`LaneAnalyzer`](gearsweep_solver::batch::LaneAnalyzer), whose point slots each work through
//! a chain of the plan, taking the next chain from a shared queue when theirs is done.
//!
//! The rows are those of the scalar path ([`crate::chain`]) bit for bit: the
//! chain bookkeeping is the same [`ChainRun`], and the batched analysis gives every point the
//! scalar analysis's report. Failures stay per point: an invalid model is an `invalid-params`
//! row, and a panic inside the batch (a solver bug) costs nothing but time — the chains that
//! were in flight, and the rest of that worker's share, are finished by the scalar path, where
//! a panic becomes a `solver-panic` row of its one point.

use std::panic::{catch_unwind, AssertUnwindSafe};
#[cfg(test)]
use std::sync::atomic::AtomicU64;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use gearsweep_solver::batch::{LaneAnalyzer, PointSource, POINTS};
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::model::family::{BevelFamily, Built};
use gearsweep_solver::report::PointReport;

use crate::chain::{run_chain, ChainRun};
use crate::error::SweepError;
use crate::output::Status;
use crate::plan::Plan;
use crate::progress::Progress;
use crate::solver::{AnalyzerSolver, OrbitCheck};

/// Test hook: the batch panics whenever it is handed a point whose ω_h has these bits
/// (`u64::MAX`, a NaN no plan produces: never), to exercise the recovery in [`work`];
/// [`PANICS`] counts the panics.
#[cfg(test)]
pub(crate) static PANIC_AT_OMEGA: AtomicU64 = AtomicU64::new(u64::MAX);
#[cfg(test)]
pub(crate) static PANICS: AtomicUsize = AtomicUsize::new(0);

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

/// One worker's point slots ([`POINTS`] of them, more than the SIMD lanes: points wait between
/// the batch's two integrations): the chain each slot is working through.
struct Feeder<'q, 'a> {
    queue: &'q Queue<'a>,
    chains: Vec<Option<ChainRun<'a>>>,
    /// The model of the point each slot holds, for the orbit check of its report.
    models: Vec<Option<Built>>,
    orbits: OrbitCheck,
    error: Option<SweepError>,
}

impl Feeder<'_, '_> {
    /// Chain of `slot` is done: make its files visible.
    fn commit(&mut self, slot: usize) {
        if let Some(chain) = self.chains[slot].take() {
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
    fn next(&mut self, slot: usize) -> Option<(BevelGear, Vec<f64>)> {
        loop {
            // After an error or a cancel, no new points: the lanes drain, and unfinished
            // chains are dropped (their temporaries removed) as on the scalar path.
            if self.error.is_some() || self.queue.cancel.load(Ordering::Relaxed) {
                return None;
            }
            if self.chains[slot].is_none() {
                match self.queue.take()? {
                    Ok(chain) => self.chains[slot] = Some(chain),
                    Err(e) => {
                        self.error = Some(e);
                        return None;
                    }
                }
            }
            let chain = self.chains[slot].as_mut()?;
            match chain.next_point(self.queue.progress) {
                Err(e) => self.error = Some(e),
                Ok(None) => self.commit(slot),
                Ok(Some((params, y0))) => {
                    #[cfg(test)]
                    if PANIC_AT_OMEGA.load(Ordering::SeqCst)
                        == params.get("omega_h").unwrap_or(0.0).to_bits()
                    {
                        PANICS.fetch_add(1, Ordering::SeqCst);
                        panic!(
                            "injected: a bug in the batch at omega_h = {:?}",
                            params.get("omega_h")
                        );
                    }
                    // Only the bevel family batches (`Family::batches`, checked when the run
                    // chose this path).
                    let gear = BevelFamily::params(params.as_ref()).and_then(BevelGear::new);
                    match gear {
                        Ok(gear) => {
                            self.models[slot] = Some(Built::Bevel(gear.clone()));
                            return Some((gear, y0));
                        }
                        Err(e) => {
                            let why = Some(e.to_string());
                            let progress = self.queue.progress;
                            if let Err(e) = chain.record(Status::InvalidParams, None, why, progress)
                            {
                                self.error = Some(e);
                            }
                        }
                    }
                }
            }
        }
    }

    fn finished(&mut self, slot: usize, mut report: PointReport) {
        if let Some(model) = self.models[slot].take() {
            self.orbits.verify(&model, &mut report);
        }
        if let Some(chain) = self.chains[slot].as_mut() {
            let why = report.note.clone();
            let status = Status::of_regime(report.regime);
            if let Err(e) = chain.record(status, Some(report), why, self.queue.progress) {
                self.error = Some(e);
            }
        }
    }
}

/// One worker: its slots fed from `queue` until it is empty.
///
/// A panic inside the batch (a solver bug) costs time, not rows: the chains in flight are
/// finished one point at a time (each pending point again from its start state), and so is the
/// rest of this worker's share of the queue. It does not batch again: a bug that strikes
/// before any chain makes progress would otherwise panic and restart forever.
pub(crate) fn work(queue: &Queue) -> Result<(), SweepError> {
    let plan = queue.plan;
    let mut feeder = Feeder {
        queue,
        chains: (0..POINTS).map(|_| None).collect(),
        models: (0..POINTS).map(|_| None).collect(),
        orbits: OrbitCheck::default(),
        error: None,
    };
    let mut analyzer = LaneAnalyzer::new(&plan.analysis, &plan.integrator)
        .map_err(|e| SweepError::Option(format!("batched analysis: {e}")))?;
    let outcome = catch_unwind(AssertUnwindSafe(|| analyzer.run(&mut feeder)));
    if let Some(e) = feeder.error.take() {
        return Err(e);
    }
    if outcome.is_ok() {
        return Ok(());
    }
    let mut solver = AnalyzerSolver::new(plan);
    // The chains in flight first (each from its pending point), then the rest of the queue.
    for slot in 0..POINTS {
        let Some(chain) = feeder.chains[slot].take() else {
            continue;
        };
        if !run_chain(chain, &mut solver, queue.cancel, queue.progress)? {
            return Ok(());
        }
        queue.computed.fetch_add(1, Ordering::Relaxed);
    }
    while let Some(chain) = queue.take() {
        if !run_chain(chain?, &mut solver, queue.cancel, queue.progress)? {
            break;
        }
        queue.computed.fetch_add(1, Ordering::Relaxed);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    //! The recovery from a panic inside a batch, end to end: the rows must be those of a run
    //! that never batched.
    use super::*;
    use crate::execute::{run_plan, Lanes, RunOptions};
    use std::fs;
    use std::path::PathBuf;

    /// Quick budgets, Lyapunov exponents on (the batch's 28-component path).
    const SETTINGS: &str = r#"
        [analysis]
        transient_block = 4
        max_transient_periods = 16
        record_periods = 8
        p_max = 4
        lyapunov = true
        lyapunov_settle_periods = 1
        lyapunov_blocks = 2
        lyapunov_block_periods = 2
        lyapunov_extend = 2
        [integrator]
        rtol = 1e-6
        atol = 1e-6
    "#;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("gearsweep-lanes-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        d
    }

    /// Independent points (32 ω_h, so slots are refilled before and after the panic) and a
    /// 2-D continuation (64 chains of 3 points, more than the workers' slots, the panic in the
    /// middle of each, so a pending point must restart from the previous point's final state,
    /// and a worker must not batch again after a panic, or it would meet the bug again). ω_h = 1.8125 is on both
    /// grids and on no other test's.
    #[test]
    fn a_panic_in_the_batch_loses_nothing_and_changes_no_byte() {
        let omega = 1.8125_f64;
        let independent =
            format!("[[axis]]\nname = \"omega_h\"\nlinspace = [1.5, 2.46875, 32]\n{SETTINGS}");
        let continuation = format!(
            "[[axis]]\nname = \"omega_h\"\nlinspace = [1.65625, 1.96875, 3]\n\
             [[axis]]\nname = \"b\"\nlinspace = [0.2, 0.4, 64]\n\
             [run]\nmode = \"continuation\"\n{SETTINGS}"
        );
        for (name, text) in [("independent", independent), ("continuation", continuation)] {
            let plan = Plan::from_text(&text, "test.toml", "test").expect("valid test spec");
            assert!(
                (0..plan.n_points()).any(|i| plan
                    .bevel_at(i)
                    .is_ok_and(|p| p.omega_h.to_bits() == omega.to_bits())),
                "{name}: ω_h = {omega} is a point of the plan"
            );
            let (a, b) = (tmp(&format!("{name}-off")), tmp(&format!("{name}-on")));
            let opts = |out: &PathBuf, lanes| RunOptions {
                out: Some(out.clone()),
                threads: Some(2),
                lanes,
                ..Default::default()
            };
            let s = run_plan(&plan, &opts(&a, Lanes::Off)).expect("run without the batch");
            assert!(!s.batched, "{name}");
            PANICS.store(0, Ordering::SeqCst);
            PANIC_AT_OMEGA.store(omega.to_bits(), Ordering::SeqCst);
            let s = run_plan(&plan, &opts(&b, Lanes::On));
            PANIC_AT_OMEGA.store(u64::MAX, Ordering::SeqCst);
            let s = s.expect("batched run");
            // The bug strikes at that ω_h in every chain that has it; a worker stops batching
            // after its first panic, so there are at most as many panics as workers.
            let panics = PANICS.load(Ordering::SeqCst);
            assert!((1..=2).contains(&panics), "{name}: {panics} panics");
            assert!(s.batched, "{name}");
            assert_eq!(s.chains_computed, plan.n_chains(), "{name}");
            for f in ["regimes.parquet", "poincare.parquet"] {
                let (x, y) = (fs::read(a.join(f)), fs::read(b.join(f)));
                assert_eq!(x.expect("written"), y.expect("written"), "{name}: {f}");
            }
            let _ = (fs::remove_dir_all(&a), fs::remove_dir_all(&b));
        }
    }
}
