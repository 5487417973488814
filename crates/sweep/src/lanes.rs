//! The batched execution path: each worker thread runs one
//! [`LaneAnalyzer`](gearsweep_solver::batch::LaneAnalyzer), whose point slots take the points
//! of the worker's chains, taking the next chain from a shared queue when they have no point
//! ready. A chain's next point starts as soon as its predecessor hands over its final state
//! (for most points the end of the first record; `PointSource::handed_over`), so one chain has
//! several points in flight: its front in the plain batch (transient and record), the points
//! before it in the variational batch (their Lyapunov runs). Only final states are handed
//! over here (no provisional starts), so nothing is ever redone. Provisional starts, as the
//! scalar path makes them, were measured slower wherever lanes are used: with 24 slots a
//! chain ran up to 14 points ahead of a chaotic point's Lyapunov run, all redone when its
//! transient was retried, and even one point of speculation per chain cost 9 % with 8 chains
//! and 14 % with 32 (docs/performance.md, section 4).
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

use gearsweep_solver::batch::{LaneAnalyzer, Offer, PlainLanes, PointSource, POINTS};
use gearsweep_solver::classify::Handover;
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::model::family::BevelFamily;
use gearsweep_solver::report::PointReport;

use crate::chain::{run_chain, ChainRun};
use crate::error::SweepError;
use crate::output::Status;
use crate::plan::Plan;
use crate::progress::Progress;
use crate::solver::AnalyzerSolver;

/// Test hook: the batch panics whenever it is handed a point whose ω_h has these bits
/// (`u64::MAX`, a NaN no plan produces: never), to exercise the recovery in [`work`];
/// [`PANICS`] counts the panics.
#[cfg(test)]
pub(crate) static PANIC_AT_OMEGA: AtomicU64 = AtomicU64::new(u64::MAX);
#[cfg(test)]
pub(crate) static PANICS: AtomicUsize = AtomicUsize::new(0);
/// Test hook: the most points of one chain a worker has had in flight at once.
#[cfg(test)]
pub(crate) static MAX_IN_FLIGHT: AtomicUsize = AtomicUsize::new(0);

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
    /// Chains a worker works on at once, at most: the chains spread over the workers (a
    /// worker with them all would leave the others idle).
    pub(crate) per_worker: usize,
    /// The width of each worker's plain batch ([`plain_lanes`]).
    pub(crate) plain: PlainLanes,
}

/// Continuation chains per worker from which the plain batch has four lanes, not one.
pub(crate) const FOUR_PLAIN_FROM: usize = 8;
/// Continuation chains per worker from which the plain batch is full.
pub(crate) const FULL_PLAIN_FROM: usize = 32;

/// The plain batch for `per_worker` chains per worker. A continuation chain has one point in
/// its transient or record at a time (its front), so a worker's chains fill that many plain
/// lanes, while the points behind the fronts fill the variational batch. Measured
/// (`scripts/bench-continuation-lanes.sh`, 640 rows on 2 threads, the same bytes each way):
/// with 4 chains per worker one plain lane ran 8.1 s, four 8.6–9.2 s, eight 10.3–10.5 s;
/// with 8, four lanes 6.0–6.2 s, one 6.3–6.8 s, eight 7.2 s; with 16, four 4.6–4.8 s and eight
/// 4.8–4.9 s; with 32, eight 4.3–4.5 s and four 4.6–4.7 s. Independent points fill a full
/// batch.
pub(crate) fn plain_lanes(plan: &Plan, per_worker: usize) -> PlainLanes {
    if !plan.continues() || per_worker >= FULL_PLAIN_FROM {
        PlainLanes::Full
    } else if per_worker >= FOUR_PLAIN_FROM {
        PlainLanes::Four
    } else {
        PlainLanes::One
    }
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

/// A point of this worker in a slot: its chain (index into `Feeder::chains`), its index and
/// issue in that chain, and whether it has handed over already.
struct InFlight {
    chain: usize,
    k: usize,
    gen: u64,
    handed: bool,
}

/// One worker's point slots ([`POINTS`] of them, more than the SIMD lanes: points wait between
/// the batch's two integrations) and the chains they work on. A slot takes the next point of
/// any of the worker's chains whose previous point has handed over its final state, so one
/// chain has several points in flight (its front in a transient or record, the points before
/// it in their Lyapunov runs); with no point ready it begins another chain, up to
/// `Queue::per_worker`, and otherwise waits ([`Offer::Later`]).
struct Feeder<'q, 'a> {
    queue: &'q Queue<'a>,
    /// The chains this worker has begun and not committed (`None`: a free entry).
    chains: Vec<Option<ChainRun<'a>>>,
    slots: Vec<Option<InFlight>>,
    error: Option<SweepError>,
}

impl<'a> Feeder<'_, 'a> {
    fn active(&self) -> usize {
        self.chains.iter().filter(|c| c.is_some()).count()
    }

    /// Chain `i` has written every row: make its files visible.
    fn commit(&mut self, i: usize) {
        if let Some(chain) = self.chains[i].take() {
            match chain.commit() {
                Ok(()) => {
                    self.queue.computed.fetch_add(1, Ordering::Relaxed);
                }
                Err(e) => self.error = Some(e),
            }
        }
    }

    /// After chain `i` wrote rows: an error is kept, a complete chain committed.
    fn settle(&mut self, i: usize, written: Result<(), SweepError>) {
        match written {
            Err(e) => self.error = Some(e),
            Ok(()) => {
                if self.chains[i].as_ref().is_some_and(ChainRun::complete) {
                    self.commit(i);
                }
            }
        }
    }

    /// The next point of chain `i` that can start now, with its model; invalid points are
    /// written as `invalid-params` rows on the way.
    fn ready(&mut self, i: usize) -> Option<(usize, u64, BevelGear, Vec<f64>)> {
        loop {
            let chain = self.chains[i].as_mut()?;
            let issued = chain.issue();
            let progress = self.queue.progress;
            let written = chain.flush(progress);
            self.settle(i, written);
            let (k, gen, (params, y0)) = issued?;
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
            // Only the bevel family batches (`Family::batches`, checked when the run chose
            // this path).
            match BevelFamily::params(params.as_ref()).and_then(BevelGear::new) {
                Ok(gear) => return Some((k, gen, gear, y0)),
                Err(e) => {
                    let chain = self.chains[i].as_mut()?;
                    chain.hand_over(k, gen, Handover::Final(None));
                    let outcome = (Status::InvalidParams, None, Some(e.to_string()));
                    let written = chain.finish(k, gen, outcome, None, self.queue.progress);
                    self.settle(i, written);
                }
            }
        }
    }
}

impl PointSource for Feeder<'_, '_> {
    fn next(&mut self, slot: usize) -> Offer {
        loop {
            // After an error or a cancel, no new points: the lanes drain, and unfinished
            // chains are dropped (their temporaries removed) as on the scalar path.
            if self.error.is_some() || self.queue.cancel.load(Ordering::Relaxed) {
                return Offer::Never;
            }
            for i in 0..self.chains.len() {
                if let Some((k, gen, gear, y0)) = self.ready(i) {
                    #[cfg(test)]
                    {
                        let n = 1 + self.slots.iter().flatten().filter(|f| f.chain == i).count();
                        MAX_IN_FLIGHT.fetch_max(n, Ordering::Relaxed);
                    }
                    self.slots[slot] = Some(InFlight {
                        chain: i,
                        k,
                        gen,
                        handed: false,
                    });
                    return Offer::Point(Box::new(gear), y0);
                }
            }
            if self.error.is_some() {
                continue;
            }
            let active = self.active();
            if active < self.queue.per_worker {
                match self.queue.take() {
                    Some(Ok(chain)) => {
                        match self.chains.iter().position(Option::is_none) {
                            Some(i) => self.chains[i] = Some(chain),
                            None => self.chains.push(Some(chain)),
                        }
                        continue;
                    }
                    Some(Err(e)) => {
                        self.error = Some(e);
                        continue;
                    }
                    None => {}
                }
            }
            // Every chain left has a point in flight, whose hand-over or report comes first.
            return if active > 0 {
                Offer::Later
            } else {
                Offer::Never
            };
        }
    }

    fn handed_over(&mut self, slot: usize, handover: Handover<'_>) {
        // Final states only (module doc): starting from provisional ones was slower here.
        let Handover::Final(state) = handover else {
            return;
        };
        let Some(f) = self.slots[slot].as_mut() else {
            return;
        };
        f.handed = true;
        if let Some(chain) = self.chains[f.chain].as_mut() {
            chain.hand_over(f.k, f.gen, Handover::Final(state));
        }
    }

    fn finished(&mut self, slot: usize, report: PointReport) {
        let Some(f) = self.slots[slot].take() else {
            return;
        };
        let Some(chain) = self.chains[f.chain].as_mut() else {
            return;
        };
        if !f.handed {
            chain.hand_over(f.k, f.gen, Handover::Final(report.handover.as_deref()));
        }
        let why = report.note.clone();
        let status = Status::of_regime(report.regime);
        let outcome = (status, Some(report), why);
        let written = chain.finish(f.k, f.gen, outcome, None, self.queue.progress);
        self.settle(f.chain, written);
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
        chains: Vec::new(),
        slots: (0..POINTS).map(|_| None).collect(),
        error: None,
    };
    let mut analyzer = LaneAnalyzer::with_plain(&plan.analysis, &plan.integrator, queue.plain)
        .map_err(|e| SweepError::Option(format!("batched analysis: {e}")))?;
    let outcome = catch_unwind(AssertUnwindSafe(|| analyzer.run(&mut feeder)));
    if let Some(e) = feeder.error.take() {
        return Err(e);
    }
    if outcome.is_ok() {
        return Ok(());
    }
    let mut solver = AnalyzerSolver::new(plan);
    // The chains in flight first (each from its first unfinished point), then the rest of
    // the queue.
    for chain in std::mem::take(&mut feeder.chains).into_iter().flatten() {
        let mut chain = chain;
        chain.rewind();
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
    //! The batched path end to end: the rows must be those of a run that never batched, with
    //! several points of a chain in flight and after a panic inside a batch.
    use super::*;
    use crate::execute::{run_plan, Lanes, RunOptions};
    use std::fs;
    use std::path::PathBuf;
    use std::sync::Mutex;

    /// The test hooks are global: the tests that read or set them run one at a time.
    static HOOKS: Mutex<()> = Mutex::new(());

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
        let _hooks = HOOKS.lock().unwrap_or_else(|p| p.into_inner());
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

    /// A 1-D continuation (two chains, fewer than a worker's slots): each chain's next point
    /// starts in the batch as soon as its predecessor hands over, so a chain has several points
    /// in flight (its front in a transient or record, those before it in their Lyapunov runs),
    /// and the files are those of the point-by-point run, byte for byte, on 1 and 2 threads.
    #[test]
    fn a_chain_has_several_points_in_flight_and_the_same_rows() {
        let _hooks = HOOKS.lock().unwrap_or_else(|p| p.into_inner());
        let text = format!(
            "[[axis]]\nname = \"omega_h\"\nlinspace = [1.55, 2.45, 19]\n\
             [run]\nmode = \"continuation\"\ndirections = \"both\"\n{SETTINGS}"
        );
        let plan = Plan::from_text(&text, "test.toml", "test").expect("valid test spec");
        let run = |name: &str, lanes, threads| {
            let out = tmp(name);
            let opts = RunOptions {
                out: Some(out.clone()),
                threads: Some(threads),
                lanes,
                ..Default::default()
            };
            let s = run_plan(&plan, &opts).expect("run");
            assert_eq!(s.batched, lanes == Lanes::On, "{name}");
            assert_eq!(s.chains_computed, 2, "{name}");
            out
        };
        let reference = run("flight-off", Lanes::Off, 2);
        for threads in [1, 2] {
            MAX_IN_FLIGHT.store(0, Ordering::SeqCst);
            let out = run(&format!("flight-on-{threads}"), Lanes::On, threads);
            let most = MAX_IN_FLIGHT.load(Ordering::SeqCst);
            println!("{threads} thread(s): at most {most} points of a chain in flight");
            assert!(
                most >= 2,
                "{threads} threads: at most {most} points of a chain in flight"
            );
            for f in ["regimes.parquet", "poincare.parquet"] {
                let (x, y) = (fs::read(reference.join(f)), fs::read(out.join(f)));
                assert_eq!(x.expect("written"), y.expect("written"), "{threads}: {f}");
            }
            let _ = fs::remove_dir_all(&out);
        }
        let _ = fs::remove_dir_all(&reference);
    }
}
