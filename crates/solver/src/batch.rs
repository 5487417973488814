//! Batched analysis: operating points of the bevel gear model analysed [`LANES`] at a time, one
//! per SIMD lane, with exactly the numbers [`Analyzer::analyze`] gives each of them alone.
//!
//! One point's DOP853 step is a dependency chain (stage s needs f of stage s − 1), so a single
//! point keeps a fraction of a core's vector units busy (`docs/performance.md`, section 3).
//! [`LaneAnalyzer`] runs the same analysis for many points in lockstep: their states live
//! component-major in a [`Dop853Lanes`] batch (the model evaluated for all lanes by
//! [`BevelLanes`]), and each point walks through the phases of [`Analyzer::analyze`] —
//! transient blocks, record, Lyapunov run (and its longer repeat), the retried transient —
//! each driven by its own instance of the scalar analysis's state machine (`crate::pipeline`):
//! the batch only integrates what that asks for, in its lanes.
//!
//! **Two batches.** With Lyapunov exponents on, a point's transient and record integrate the 14
//! state components, its Lyapunov run 28 (the state and one tangent vector). One batch of 28
//! would make a lane in its transient or record, more than half of a point's steps, carry a
//! tangent it does not use: a 14-component lane-step costs about 261 ns, a 28-component one
//! about 465 ns (`cargo bench --bench lanes`, AVX-512 copy). So the analyzer owns a *plain*
//! batch of 14 components for transients and records and a *variational* batch of 28 for the
//! Lyapunov runs; without Lyapunov exponents only the plain batch exists.
//!
//! **Plain width.** The variational batch has [`LANES`] lanes; the plain one [`LANES`], or one
//! or four ([`PlainLanes`]) for a few continuation chains per worker: each chain has one point
//! in its transient or record at a time and the points behind it in their Lyapunov runs, so
//! their fronts would leave most of a full plain batch empty while the points behind still
//! fill the variational one. Which batch runs next weighs the occupied lanes by each batch's
//! width.
//!
//! **Points, not lanes.** Up to [`POINTS`] points are in flight, each in a *slot* (its analysis
//! state and buffers, allocated once); a point holds a lane only while it integrates:
//! - a new point starts in a free plain lane;
//! - at the end of its record it parks its plain integration ([`LaneSnapshot`], lane-agnostic:
//!   the integrator's per-lane control, state and `k_0`, no lane index), frees the plain lane
//!   and queues for a variational lane;
//! - the retried transient after a Lyapunov run frees the variational lane and queues for a
//!   plain lane, where the snapshot is restored (into whichever plain lane is free).
//!
//! **Chains.** A continuation's next point starts from its predecessor's hand-over, which
//! most points know once their first record is judged, long before their Lyapunov run ends,
//! and points whose transient may still be retried (chaos, tori) know provisionally then.
//! The analyzer tells the source at once ([`PointSource::handed_over`], the calls of
//! [`Analyzer::analyze_with`]), so the next point can take a slot while its predecessor is
//! still in the variational batch (the engine's source takes the final states only); a
//! source with nothing ready yet answers [`Offer::Later`] and is asked again after the next
//! hand-over or report.
//!
//! Each round places the queued points (first in, first out; before any new point), refills
//! free plain lanes from the [`PointSource`] while slots are free, then runs *one* batch until
//! one of its lanes stops: the batch with the larger share of its lanes occupied (ties
//! alternate), never an empty one. This cannot deadlock: a point queues for a batch only when
//! all its lanes are occupied, and occupied lanes always have a request, so the batch a point
//! waits for is non-empty and runs whenever the other is not fuller, and the other cannot stay
//! fuller for ever: each of its points leaves it after finitely many runs (budgets of
//! transient, record, Lyapunov intervals and steps per request), and the only way to keep the
//! plain batch full without feeding the variational one is a stream of points that fail before
//! their Lyapunov run, which the finite source ends. With all `POINTS` slots taken, the plain batch cannot be refilled, so the
//! variational batch (full, with its queue behind it) runs and drains.
//!
//! **Same numbers.** Every lane follows its own step sequence bit for bit as the scalar
//! integrator would (the promise of [`Dop853Lanes`] and [`BevelLanes`]; a parked integration
//! continues exactly, in any lane), and the phases, their order and the judgements between
//! integrations are the scalar analysis's own code (`crate::pipeline`'s `Pipeline`,
//! [`crate::classify`]'s `Evidence`, [`crate::section`]'s `StrobeRun`, [`crate::lyapunov`]'s
//! `Benettin`). So a report does not depend on which lanes a point ran
//! in, next to which other points, when it waited, or whether it was batched at all (test
//! `crates/solver/tests/batch.rs`). Points the batch cannot take — another integrator, more
//! than one exponent, the dead-zone backlash (switching events), a model whose structure
//! differs from the batch's (number of harmonics, `f_pv`, support modulation) — are analysed
//! by a scalar [`Analyzer`] on the spot, with the same result as everywhere else.

use std::collections::VecDeque;

use crate::classify::{
    orbit_shooting, AnalysisError, AnalysisSettings, Analyzer, Evidence, Handover,
};
use crate::integrate::lanes::{Dop853Lanes, LaneSnapshot};
use crate::integrate::{DenseOutput, Method, Settings, Stats, StopReason};
use crate::lyapunov::{Benettin, LyapunovError, LyapunovSettings};
use crate::model::bevel::BevelGear;
use crate::model::lanes::{compatible, BevelLanes};
use crate::model::Model;
use crate::orbit::Shooting;
use crate::pipeline::{section, Next, Pipeline};
use crate::report::{PointReport, SpectralPeak};
use crate::section::{Strobe, StrobeRun, TimeSeries};
use crate::spectrum::Spectrum;

/// Lanes per batch: one AVX-512 register of doubles.
pub const LANES: usize = 8;

/// Points a [`LaneAnalyzer`] holds in flight (its slots): a plain batch's worth, a variational
/// batch's worth, and as many waiting for a lane, so that neither batch runs short of points
/// while the other's are moving over.
pub const POINTS: usize = 3 * LANES;

/// State dimension of the bevel gear model.
const N: usize = 14;
/// The variational batch's components per lane: the state and one tangent vector.
const NV: usize = 2 * N;

/// What a [`PointSource`] offers a free slot.
#[derive(Debug, Clone)]
pub enum Offer {
    /// A point: its model and initial state (at τ = 0).
    Point(Box<BevelGear>, Vec<f64>),
    /// Nothing yet: a point in flight must first hand over (a continuation's next point
    /// starts from its predecessor's final state). The slot is asked again after the next
    /// [`PointSource::handed_over`] or [`PointSource::finished`]. Only a source with a point in
    /// flight may say so.
    Later,
    /// Nothing for this slot in this [`LaneAnalyzer::run`]: it is not asked again.
    Never,
}

/// Where a [`LaneAnalyzer`] takes its points from and gives its reports to.
pub trait PointSource {
    /// What point slot `slot` (`0..POINTS`) takes next. A slot is asked again after its
    /// [`PointSource::finished`] (as soon as a plain lane is free, before any slot that has
    /// not had a point yet), and `run` returns only once every slot has answered
    /// [`Offer::Never`] and no point is in flight, so a continuation always sees its end.
    fn next(&mut self, slot: usize) -> Offer;
    /// The point in `slot` hands over a state for a successor before the rest of its
    /// analysis, exactly as [`Analyzer::analyze_with`] calls its callback for the point alone:
    /// at most one [`Handover::Provisional`] (a state the successor may start from, to be
    /// redone if the final one differs), then [`Handover::Final`] with the state
    /// [`PointReport::handover`] of its report will carry (`None`: it has none, e.g. it blew
    /// up). The final state comes as soon as it is known: for most points once the record is
    /// judged, for a point whose transient may still be retried once λ has decided, just
    /// before its report; a point that fails gets no final call, only its report. The calls
    /// come after the batch run in which they arose. The default ignores them.
    fn handed_over(&mut self, slot: usize, handover: Handover<'_>) {
        let _ = (slot, handover);
    }
    /// The report of the point `slot` last took.
    fn finished(&mut self, slot: usize, report: PointReport);
}

/// Whether points analysed with these settings can be batched at all.
pub fn batchable(settings: &AnalysisSettings, integration: &Settings) -> bool {
    integration.method == Method::Dop853 && (!settings.lyapunov || settings.lyapunov_exponents == 1)
}

/// What one batch did: counted from its lanes' step attempts (accepted + rejected steps).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BatchCounters {
    /// Calls of the batch's `run` (each until one of its lanes stops).
    pub runs: u64,
    /// Vector steps: attempts of the whole batch (in one `run` every running lane attempts
    /// every step, so this is the largest lane count of each run, summed).
    pub steps: u64,
    /// Lane-steps: attempts summed over the lanes.
    pub lane_steps: u64,
}

impl BatchCounters {
    /// Running lanes per vector step (`LANES` at best); NaN before any step.
    pub fn occupancy(&self) -> f64 {
        self.lane_steps as f64 / self.steps as f64
    }
}

/// What the scheduling of a [`LaneAnalyzer`] did, summed over its runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LaneCounters {
    /// The batch of 14 components (transients and records).
    pub plain: BatchCounters,
    /// The batch of 28 components (Lyapunov runs).
    pub variational: BatchCounters,
    /// Points that queued for a variational lane and waited through at least one batch run.
    pub waited_variational: u64,
    /// Points that queued for a plain lane (the retried transient) and waited through at
    /// least one batch run.
    pub waited_plain: u64,
    /// Parked plain integrations restored into a plain lane after a Lyapunov run.
    pub returns: u64,
    /// Restores into another plain lane than the one the integration was parked from.
    pub moved_returns: u64,
}

/// Where a slot's point is in its analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Idle,
    Transient,
    Record,
    /// The Lyapunov run (`long`: its longer repeat), at interval `i` of the run from `t0`.
    Lyapunov {
        long: bool,
        i: usize,
        t0: f64,
        dt: f64,
    },
}

/// Which lane a slot's point holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Place {
    /// No point, or a point queued for a lane (a transient for a plain one, a Lyapunov run for
    /// a variational one).
    Off,
    Plain(usize),
    Variational(usize),
}

/// One point slot's analysis state and buffers (allocated once, reused for every point).
struct Slot {
    phase: Phase,
    place: Place,
    /// The slot waited through a batch run in its current queue.
    waited: bool,
    report: PointReport,
    strobe: Strobe,
    run: Option<StrobeRun>,
    /// The point's phases, decisions and point buffers (shared with the scalar analysis).
    pipeline: Pipeline,
    /// Counters of the Lyapunov run in progress.
    run_stats: Stats,
    /// The plain integration, parked while the point is out of its plain lane (`place` is not
    /// `Plain`: queued, or in a Lyapunov run).
    main: LaneSnapshot,
    /// The plain lane the integration was parked from.
    parked_from: usize,
    /// The parked integration's counters.
    main_stats: Stats,
    series: TimeSeries,
    short: Benettin,
    long: Option<Benettin>,
    /// State and tangent of the Lyapunov run.
    tangent: Vec<f64>,
    /// The point's model (for the record's judgements, and for the lanes it moves to).
    model: Option<BevelGear>,
    /// The state of the point's provisional hand-over, kept for the source until the batch
    /// call ends.
    provisional: Vec<f64>,
}

/// One batch of `W` lanes and which slot occupies each lane.
struct Batch<const W: usize> {
    stepper: Dop853Lanes<W>,
    model: Option<BevelLanes<W>>,
    owner: [Option<usize>; W],
    counters: BatchCounters,
}

impl<const W: usize> Batch<W> {
    fn new(integration: &Settings, dim: usize) -> Self {
        Batch {
            stepper: Dop853Lanes::new(integration, dim),
            model: None,
            owner: [None; W],
            counters: BatchCounters::default(),
        }
    }

    fn free_lane(&self) -> Option<usize> {
        self.owner.iter().position(|o| o.is_none())
    }

    fn occupied(&self) -> usize {
        self.owner.iter().filter(|o| o.is_some()).count()
    }

    /// Put `gear` into lane `l` of the model, building the model on first use.
    fn set_model(&mut self, l: usize, gear: &BevelGear, tangent: bool) -> bool {
        match self.model.as_mut() {
            Some(m) => m.set_lane(l, gear).is_ok(),
            None => match BevelLanes::new(gear, tangent) {
                Ok(m) => {
                    self.model = Some(m);
                    true
                }
                Err(_) => false,
            },
        }
    }

    /// Step attempts of every lane so far (to count a run's steps).
    fn attempts(&self) -> [u64; W] {
        std::array::from_fn(|l| {
            let s = self.stepper.stats(l);
            s.accepted + s.rejected
        })
    }

    /// Count one run from the attempts before it.
    fn count(&mut self, before: &[u64; W]) {
        let after = self.attempts();
        let mut most = 0;
        for (a, b) in after.iter().zip(before) {
            let d = a.saturating_sub(*b);
            self.counters.lane_steps += d;
            most = most.max(d);
        }
        self.counters.steps += most;
        self.counters.runs += 1;
    }
}

/// How many lanes the plain batch (transients and records) of a [`LaneAnalyzer`] has; the
/// variational batch (Lyapunov runs) always has [`LANES`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum PlainLanes {
    /// [`LANES`]: for independent points and for many continuation chains per worker.
    #[default]
    Full,
    /// One: for a few continuation chains per worker. A chain has one point in its transient
    /// or record at a time (its front) and the points behind it in their Lyapunov runs, so a
    /// full plain batch would step empty lanes beside the fronts (a vector step costs about
    /// the same with one lane busy as with eight), while the Lyapunov runs of the points
    /// behind still fill the variational batch.
    One,
    /// Four: for a moderate number of continuation chains per worker (the same reasoning).
    Four,
}

/// The batched analysis with all its scratch: build once per worker, feed it points through a
/// [`PointSource`]. See the module docs for how points move between its two batches and why.
pub struct LaneAnalyzer(Width);

/// The analysis for each plain-batch width (each compiled here, once).
enum Width {
    Full(Box<Lanes<LANES>>),
    One(Box<Lanes<1>>),
    Four(Box<Lanes<4>>),
}

/// The batched analysis with a plain batch of `P` lanes.
struct Lanes<const P: usize> {
    settings: AnalysisSettings,
    integration: Settings,
    rel: f64,
    abs: f64,
    /// Transients and records: 14 components per lane.
    plain: Batch<P>,
    /// Lyapunov runs: 28 components per lane (only with Lyapunov exponents).
    variational: Option<Batch<LANES>>,
    slots: Vec<Slot>,
    /// Free slots, the next one to ask first (a slot that just finished goes to the front).
    free: VecDeque<usize>,
    /// Slots queued for a plain lane (retried transient) and for a variational lane.
    wait_plain: VecDeque<usize>,
    wait_variational: VecDeque<usize>,
    /// Reports of slots that finished during the last batch call, handed out afterwards.
    done: Vec<Option<PointReport>>,
    /// Slots whose point handed over during the last batch call, in order, and whether the
    /// state was provisional (then it is in the slot's `provisional`).
    handed: Vec<(usize, bool)>,
    /// The variational batch ran last (ties alternate).
    ran_variational: bool,
    spectrum: Spectrum,
    peaks: Vec<SpectralPeak>,
    y: Vec<f64>,
    f: Vec<f64>,
    /// The orbit check's shooting scratch (scalar: one orbit at a time, between batch runs)
    /// and its exponents.
    shooting: Option<Shooting>,
    exponents: Vec<f64>,
    /// For points the batch cannot take, built on first use (dimension, events, analyzer).
    scalar: Option<(usize, usize, Analyzer)>,
    batched: u64,
    unbatched: u64,
    counters: LaneCounters,
}

/// `$body` with `$a` bound to the analysis of whichever plain width `$width` holds.
macro_rules! on_width {
    ($width:expr, $a:ident => $body:expr) => {
        match $width {
            Width::Full($a) => $body,
            Width::One($a) => $body,
            Width::Four($a) => $body,
        }
    };
}

impl std::fmt::Debug for LaneAnalyzer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let settings = on_width!(&self.0, a => a.settings);
        f.debug_struct("LaneAnalyzer")
            .field("settings", &settings)
            .field("plain", &self.plain())
            .field("counts", &self.counts())
            .field("counters", &self.lane_counters())
            .finish()
    }
}

impl LaneAnalyzer {
    /// Scratch for [`POINTS`] points and the batches, the plain one [`PlainLanes::Full`]. The
    /// settings are checked as by [`Analyzer::new`]; settings the batch cannot serve
    /// ([`batchable`]) are an error here, so callers choose the scalar path for them.
    pub fn new(settings: &AnalysisSettings, integration: &Settings) -> Result<Self, AnalysisError> {
        Self::with_plain(settings, integration, PlainLanes::Full)
    }

    /// As [`LaneAnalyzer::new`], with a plain batch of `plain` lanes. The reports are the same
    /// whatever the width: only how many points step together differs.
    pub fn with_plain(
        settings: &AnalysisSettings,
        integration: &Settings,
        plain: PlainLanes,
    ) -> Result<Self, AnalysisError> {
        Ok(LaneAnalyzer(match plain {
            PlainLanes::Full => Width::Full(Box::new(Lanes::new(settings, integration)?)),
            PlainLanes::One => Width::One(Box::new(Lanes::new(settings, integration)?)),
            PlainLanes::Four => Width::Four(Box::new(Lanes::new(settings, integration)?)),
        }))
    }

    /// The width of the plain batch.
    pub fn plain(&self) -> PlainLanes {
        match self.0 {
            Width::Full(_) => PlainLanes::Full,
            Width::One(_) => PlainLanes::One,
            Width::Four(_) => PlainLanes::Four,
        }
    }

    /// Points analysed in lanes and by the scalar fallback so far.
    pub fn counts(&self) -> (u64, u64) {
        on_width!(&self.0, a => (a.batched, a.unbatched))
    }

    /// What the scheduling did so far: steps and occupancy of each batch, waits, returns.
    pub fn lane_counters(&self) -> LaneCounters {
        on_width!(&self.0, a => a.lane_counters())
    }

    /// Analyse every point `source` hands out, until it has none left for any slot. Not
    /// generic over the source (it is asked once per point, not per step), so the batched
    /// pipeline is compiled once, here, not again in every crate that runs it.
    pub fn run(&mut self, source: &mut dyn PointSource) {
        on_width!(&mut self.0, a => a.run(source))
    }
}

impl<const P: usize> Lanes<P> {
    fn new(settings: &AnalysisSettings, integration: &Settings) -> Result<Self, AnalysisError> {
        // Validates the settings exactly as the scalar analysis does.
        let check = Analyzer::new(settings, integration, N, 0)?;
        if !batchable(settings, integration) {
            return Err(AnalysisError::Settings(
                "the batched analysis needs DOP853 and at most one Lyapunov exponent",
            ));
        }
        let s = settings;
        let ls = |per_block: usize| LyapunovSettings {
            exponents: 1,
            interval: None,
            settle_intervals: s.lyapunov_settle_periods,
            blocks: s.lyapunov_blocks,
            intervals_per_block: per_block,
            state_bound: s.bound,
        };
        let samples = s.record_periods as usize * s.samples_per_period as usize;
        let mut slots = Vec::with_capacity(POINTS);
        for _ in 0..POINTS {
            let period = 1.0;
            slots.push(Slot {
                phase: Phase::Idle,
                place: Place::Off,
                waited: false,
                report: PointReport::starting(N, &[0.0; N]),
                strobe: Strobe::new(0.0, period).expect("a unit period is valid"),
                run: None,
                pipeline: Pipeline::new(s, N),
                run_stats: Stats::default(),
                main: LaneSnapshot::new(N),
                parked_from: 0,
                main_stats: Stats::default(),
                series: TimeSeries::new(N, s.samples_per_period as usize, &[MESH_X], &[])
                    .map_err(|_| AnalysisError::Settings("samples_per_period must be positive"))?,
                short: Benettin::new(&ls(s.lyapunov_block_periods), N, 1),
                long: (s.lyapunov && s.lyapunov_extend > 1).then(|| {
                    Benettin::new(&ls(s.lyapunov_block_periods * s.lyapunov_extend), N, 1)
                }),
                tangent: vec![0.0; if s.lyapunov { NV } else { N }],
                model: None,
                provisional: Vec::with_capacity(N),
            });
        }
        Ok(Lanes {
            settings: *s,
            integration: *integration,
            rel: s.period_factor * integration.rtol,
            abs: s.period_factor * integration.atol,
            plain: Batch::new(integration, N),
            variational: s.lyapunov.then(|| Batch::new(integration, NV)),
            slots,
            free: VecDeque::with_capacity(POINTS),
            wait_plain: VecDeque::with_capacity(POINTS),
            wait_variational: VecDeque::with_capacity(POINTS),
            done: (0..POINTS).map(|_| None).collect(),
            // A provisional and a final hand-over per slot at most, in one batch call.
            handed: Vec::with_capacity(2 * POINTS),
            ran_variational: false,
            spectrum: Spectrum::new(samples)?,
            peaks: Vec::with_capacity(s.spectrum_peaks),
            y: vec![0.0; N],
            f: vec![0.0; N],
            shooting: orbit_shooting(s, N, 0),
            exponents: Vec::with_capacity(1),
            scalar: Some((N, 0, check)),
            batched: 0,
            unbatched: 0,
            counters: LaneCounters::default(),
        })
    }

    fn lane_counters(&self) -> LaneCounters {
        let mut c = self.counters;
        c.plain = self.plain.counters;
        if let Some(v) = &self.variational {
            c.variational = v.counters;
        }
        c
    }

    fn run(&mut self, source: &mut dyn PointSource) {
        self.free.clear();
        self.free.extend(0..POINTS);
        self.handed.clear();
        loop {
            self.place_waiting();
            // (Reports only if a lane refused a queued point's model, which `compatible` rules
            // out.)
            self.hand_out(source);
            self.refill(source);
            let plain = self.plain.occupied();
            let variational = self.variational.as_ref().map_or(0, Batch::occupied);
            if plain == 0 && variational == 0 {
                // A point queues only behind occupied lanes, so none is left waiting here.
                debug_assert!(self.wait_plain.is_empty() && self.wait_variational.is_empty());
                return;
            }
            // The fuller batch runs, by the fraction of its lanes occupied (ties alternate).
            let (v, p) = (variational * P, plain * LANES);
            let run_variational = v > p || (v == p && !self.ran_variational) || plain == 0;
            self.ran_variational = run_variational;
            if run_variational {
                let (stops, owner) = self.run_variational();
                self.on_stops(&stops, &owner);
            } else {
                let (stops, owner) = self.run_plain();
                self.on_stops(&stops, &owner);
            }
            self.hand_out(source);
        }
    }

    /// Each lane of the batch just run that stopped, in lane order.
    fn on_stops(&mut self, stops: &[Option<StopReason>], owner: &[Option<usize>]) {
        for (l, (stop, owner)) in stops.iter().zip(owner).enumerate() {
            if let (Some(reason), Some(s)) = (*stop, *owner) {
                self.on_stop(s, l, reason);
            }
        }
    }

    /// Early hand-overs, then the reports of finished slots, to the source; the finished
    /// slots become the next ones asked.
    fn hand_out(&mut self, source: &mut dyn PointSource) {
        for (s, provisional) in std::mem::take(&mut self.handed) {
            let handover = if provisional {
                Handover::Provisional(&self.slots[s].provisional)
            } else {
                Handover::Final(match &self.done[s] {
                    Some(r) => r.handover.as_deref(),
                    None => self.slots[s].report.handover.as_deref(),
                })
            };
            source.handed_over(s, handover);
        }
        // Reversed, so that the front of the free list is the lowest finished slot.
        for s in (0..POINTS).rev() {
            if let Some(report) = self.done[s].take() {
                source.finished(s, report);
                self.free.push_front(s);
            }
        }
    }

    /// One run of the plain batch; the record's dense output goes to the slot of each lane.
    fn run_plain(&mut self) -> ([Option<StopReason>; P], [Option<usize>; P]) {
        let owner = self.plain.owner;
        let before = self.plain.attempts();
        let Some(model) = self.plain.model.as_ref() else {
            return ([None; P], owner);
        };
        let (slots, y, f) = (&mut self.slots, &mut self.y, &mut self.f);
        let stops = self
            .plain
            .stepper
            .run(model, &mut |l: usize, dense: &dyn DenseOutput| {
                let Some(s) = owner[l] else {
                    return;
                };
                let slot = &mut slots[s];
                if slot.phase != Phase::Record {
                    return;
                }
                if let (Some(run), Some(m)) = (slot.run.as_mut(), slot.model.as_ref()) {
                    run.observe(dense, &mut slot.series, m, y, f);
                }
            });
        self.plain.count(&before);
        (stops, owner)
    }

    /// One run of the variational batch (no observer: a Lyapunov run looks at interval ends).
    fn run_variational(&mut self) -> ([Option<StopReason>; LANES], [Option<usize>; LANES]) {
        let Some(batch) = self.variational.as_mut() else {
            return ([None; LANES], [None; LANES]);
        };
        let owner = batch.owner;
        let before = batch.attempts();
        let Some(model) = batch.model.as_ref() else {
            return ([None; LANES], owner);
        };
        let stops = batch.stepper.run(model, &mut |_, _| {});
        batch.count(&before);
        (stops, owner)
    }

    /// Queued points into free lanes, first in first out: retried transients into plain lanes
    /// (before any new point takes one), Lyapunov runs into variational lanes.
    fn place_waiting(&mut self) {
        while !self.wait_plain.is_empty() {
            let Some(l) = self.plain.free_lane() else {
                break;
            };
            if let Some(s) = self.wait_plain.pop_front() {
                self.return_to_plain(s, l);
            }
        }
        while !self.wait_variational.is_empty() {
            let Some(l) = self.variational.as_ref().and_then(Batch::free_lane) else {
                break;
            };
            if let Some(s) = self.wait_variational.pop_front() {
                self.enter_variational(s, l);
            }
        }
        // Whoever is still queued waits through the coming run.
        for (queue, waited) in [
            (&self.wait_plain, &mut self.counters.waited_plain),
            (
                &self.wait_variational,
                &mut self.counters.waited_variational,
            ),
        ] {
            for &s in queue {
                let slot = &mut self.slots[s];
                if !slot.waited {
                    slot.waited = true;
                    *waited += 1;
                }
            }
        }
    }

    /// Give free plain lanes new points from free slots: a batchable point starts in a lane,
    /// others are analysed by the scalar analyzer at once (and their slot asked again).
    fn refill(&mut self, source: &mut dyn PointSource) {
        while let Some(l) = self.plain.free_lane() {
            let Some(s) = self.free.pop_front() else {
                return;
            };
            let (gear, y0) = match source.next(s) {
                Offer::Point(gear, y0) => (*gear, y0),
                Offer::Later => {
                    // Asked again after the next hand-over or report.
                    self.free.push_front(s);
                    return;
                }
                // A slot without work leaves the free list for the rest of this run.
                Offer::Never => continue,
            };
            let fits = y0.len() == N
                && y0.iter().all(|v| v.is_finite())
                && match &self.plain.model {
                    Some(m) => compatible(m.model(0), &gear),
                    None => true,
                };
            if fits && self.plain.set_model(l, &gear, false) {
                self.batched += 1;
                self.start(s, l, gear, &y0);
                if let Some(report) = self.done[s].take() {
                    source.finished(s, report);
                    self.free.push_front(s);
                }
                continue;
            }
            self.unbatched += 1;
            let report = self.analyze_scalar(&gear, &y0);
            source.finished(s, report);
            self.free.push_front(s);
        }
    }

    /// The scalar analysis of one point (for points the batch cannot take).
    fn analyze_scalar(&mut self, gear: &BevelGear, y0: &[f64]) -> PointReport {
        let (dim, n_events) = (gear.dim(), gear.n_events());
        let fits = matches!(&self.scalar, Some((d, e, _)) if *d == dim && *e == n_events);
        if !fits {
            match Analyzer::new(&self.settings, &self.integration, dim, n_events) {
                Ok(a) => self.scalar = Some((dim, n_events, a)),
                Err(e) => {
                    let mut r = PointReport::starting(N, y0);
                    r.note = Some(e.to_string());
                    return r;
                }
            }
        }
        let (_, _, analyzer) = self.scalar.as_mut().expect("built above");
        analyzer.analyze(gear, y0)
    }

    /// Start slot `s` on a point in plain lane `l` (its model already in the batch), as
    /// `Analyzer::analyze` begins.
    fn start(&mut self, s: usize, l: usize, gear: BevelGear, y0: &[f64]) {
        let slot = &mut self.slots[s];
        slot.report = PointReport::starting(N, y0);
        slot.model = None;
        let forced = gear.forcing_period().is_some();
        match section(&self.settings, gear.forcing_period(), &mut slot.report) {
            Some(st) => slot.strobe = st,
            None => {
                let report = std::mem::replace(&mut slot.report, PointReport::starting(N, y0));
                self.done[s] = Some(report);
                return;
            }
        }
        slot.model = Some(gear);
        slot.place = Place::Plain(l);
        self.plain.owner[l] = Some(s);
        self.plain.stepper.reset_lane(l, 0.0, y0, N);
        let next = slot.pipeline.start(&mut slot.report, forced);
        self.advance(s, next);
    }

    /// Do what slot `s`'s pipeline asks for next, from the lane it holds.
    fn advance(&mut self, s: usize, next: Next) {
        let place = self.slots[s].place;
        match (next, place) {
            (Next::Block, Place::Plain(l)) => self.begin_transient(s, l),
            // The retried transient, after a Lyapunov run: back to a plain lane.
            (Next::Block, _) => {
                self.release_lane(s);
                self.slots[s].phase = Phase::Transient;
                self.queue(s, true);
            }
            (Next::Record, Place::Plain(l)) => self.begin_record(s, l),
            (Next::Lyapunov, Place::Plain(l)) => self.leave_plain(s, l),
            (Next::LongLyapunov, Place::Variational(_)) => self.begin_long(s),
            (Next::Done, _) => {
                let stats = self.main_stats(s);
                let slot = &mut self.slots[s];
                let mut report =
                    std::mem::replace(&mut slot.report, PointReport::starting(N, &[0.0; N]));
                report.stats = stats;
                report.stats += slot.pipeline.side_stats();
                self.finish(s, report);
            }
            // A record or a Lyapunov run asked for from a lane it cannot run in: the pipeline
            // asks for them only after a transient block, a record and a short run, in the
            // lanes those run in.
            (next, place) => {
                let slot = &mut self.slots[s];
                let mut report =
                    std::mem::replace(&mut slot.report, PointReport::starting(N, &[0.0; N]));
                report.note = Some(format!("batched analysis: {next:?} asked for in {place:?}"));
                self.finish(s, report);
            }
        }
    }

    fn begin_transient(&mut self, s: usize, l: usize) {
        self.slots[s].phase = Phase::Transient;
        self.begin_block(s, l);
    }

    fn begin_block(&mut self, s: usize, l: usize) {
        let t = self.plain.stepper.t(l);
        let block = self.settings.transient_block as usize;
        let slot = &mut self.slots[s];
        slot.run = Some(
            slot.strobe
                .begin(N, t, block, &mut slot.pipeline.current, None),
        );
        self.next_target(s, l);
    }

    fn begin_record(&mut self, s: usize, l: usize) {
        let t = self.plain.stepper.t(l);
        let periods = self.settings.record_periods as usize;
        let slot = &mut self.slots[s];
        slot.phase = Phase::Record;
        slot.series.clear();
        slot.run = Some(slot.strobe.begin(
            N,
            t,
            periods,
            &mut slot.pipeline.record,
            Some(&mut slot.series),
        ));
        self.next_target(s, l);
    }

    /// Request the strobe's next section time, or end the stretch when all are done.
    fn next_target(&mut self, s: usize, l: usize) {
        match self.slots[s].run.as_ref().and_then(|r| r.target()) {
            Some(t) => self.plain.stepper.set_target(l, t),
            None => self.stretch_done(s, l, StopReason::Reached),
        }
    }

    /// The request of slot `s` in lane `l` (of the batch its phase runs in) ended with `reason`.
    fn on_stop(&mut self, s: usize, l: usize, reason: StopReason) {
        match self.slots[s].phase {
            Phase::Idle => {}
            Phase::Transient | Phase::Record => {
                if reason != StopReason::Reached {
                    self.stretch_done(s, l, reason);
                    return;
                }
                self.plain.stepper.y_into(l, &mut self.y);
                let slot = &mut self.slots[s];
                let points = if slot.phase == Phase::Record {
                    &mut slot.pipeline.record
                } else {
                    &mut slot.pipeline.current
                };
                if let Some(run) = slot.run.as_mut() {
                    run.reached(&self.y[..N], points);
                }
                self.next_target(s, l);
            }
            Phase::Lyapunov { long, i, t0, dt } => {
                self.lyapunov_interval(s, l, reason, long, i, t0, dt)
            }
        }
    }

    /// A transient block or the record of slot `s` (plain lane `l`) ended (all periods done, or
    /// the integration stopped): judged by its pipeline.
    fn stretch_done(&mut self, s: usize, l: usize, reason: StopReason) {
        self.plain.stepper.y_into(l, &mut self.y);
        let t = self.plain.stepper.t(l);
        let settings = self.settings;
        let post = Evidence::new(&settings, N, self.rel, self.abs);
        let slot = &mut self.slots[s];
        let y = &self.y[..N];
        // The source hears of hand-overs after this batch call (`hand_out`).
        let mut on_handover = note_handover(s, &mut self.handed, &mut slot.provisional);
        let result = match slot.phase {
            Phase::Transient => {
                slot.pipeline
                    .block_done(&post, &mut slot.report, reason, y, t, &mut on_handover)
            }
            Phase::Record => {
                let Some(model) = slot.model.as_ref() else {
                    return;
                };
                slot.pipeline.record_done(
                    &post,
                    model,
                    &mut slot.report,
                    reason,
                    slot.series.column(0),
                    y,
                    t,
                    &mut self.spectrum,
                    &mut self.peaks,
                    self.shooting.as_mut(),
                    &mut self.exponents,
                    &mut on_handover,
                )
            }
            _ => return,
        };
        let next = result.unwrap_or_else(|f| {
            slot.pipeline.fail(&mut slot.report, f, y);
            Next::Done
        });
        drop(on_handover);
        self.advance(s, next);
    }

    /// The record of slot `s` is judged: park its plain integration (lane `l`), free the lane,
    /// and queue the short Lyapunov run, prepared as `Lyapunov::run` begins: from the plain
    /// integration's end.
    fn leave_plain(&mut self, s: usize, l: usize) {
        let slot = &mut self.slots[s];
        let stepper = &self.plain.stepper;
        stepper.save_lane(l, &mut slot.main);
        slot.main_stats = stepper.stats(l);
        slot.parked_from = l;
        stepper.y_into(l, &mut self.y);
        let (t0, dt) = (stepper.t(l), slot.strobe.period());
        slot.run_stats = Stats::default();
        slot.short.begin(&mut slot.tangent, &self.y[..N]);
        slot.phase = Phase::Lyapunov {
            long: false,
            i: 0,
            t0,
            dt,
        };
        self.plain.owner[l] = None;
        self.queue(s, false);
    }

    /// Queue slot `s` for a lane of the plain or the variational batch.
    fn queue(&mut self, s: usize, plain: bool) {
        let slot = &mut self.slots[s];
        slot.place = Place::Off;
        slot.waited = false;
        if plain {
            self.wait_plain.push_back(s);
        } else {
            self.wait_variational.push_back(s);
        }
    }

    /// Slot `s`, queued with its Lyapunov run prepared, into variational lane `l`.
    fn enter_variational(&mut self, s: usize, l: usize) {
        let Some(batch) = self.variational.as_mut() else {
            return;
        };
        let slot = &mut self.slots[s];
        let Phase::Lyapunov { i, t0, dt, .. } = slot.phase else {
            return;
        };
        // The point passed `compatible` against the plain batch, whose structure the
        // variational one shares (built from the same first point's shape), so this holds.
        let placed = slot
            .model
            .as_ref()
            .is_some_and(|g| batch.set_model(l, g, true));
        if !placed {
            let mut report =
                std::mem::replace(&mut slot.report, PointReport::starting(N, &[0.0; N]));
            report.note = Some("the variational batch refused the point's model".into());
            self.finish(s, report);
            return;
        }
        batch.owner[l] = Some(s);
        slot.place = Place::Variational(l);
        batch.stepper.reset_lane(l, t0, &slot.tangent, NV);
        batch.stepper.set_target(l, t0 + (i + 1) as f64 * dt);
    }

    /// Slot `s`, queued for its retried transient, into plain lane `l`: its parked integration
    /// restored there (whichever lane it was parked from).
    fn return_to_plain(&mut self, s: usize, l: usize) {
        let slot = &mut self.slots[s];
        let placed = slot
            .model
            .as_ref()
            .is_some_and(|g| self.plain.set_model(l, g, false));
        if !placed {
            let mut report =
                std::mem::replace(&mut slot.report, PointReport::starting(N, &[0.0; N]));
            report.note = Some("the plain batch refused the point's model".into());
            self.finish(s, report);
            return;
        }
        self.plain.stepper.restore_lane(l, &slot.main);
        self.counters.returns += 1;
        if slot.parked_from != l {
            self.counters.moved_returns += 1;
        }
        self.plain.owner[l] = Some(s);
        slot.place = Place::Plain(l);
        self.begin_transient(s, l);
    }

    /// The end of Lyapunov interval `i` of slot `s` (variational lane `l`): the checks and the
    /// renormalisation of `Lyapunov::run`, then the next interval or the run's result.
    #[allow(clippy::too_many_arguments)]
    fn lyapunov_interval(
        &mut self,
        s: usize,
        l: usize,
        reason: StopReason,
        long: bool,
        i: usize,
        t0: f64,
        dt: f64,
    ) {
        let Some(batch) = self.variational.as_mut() else {
            return;
        };
        let stepper = &mut batch.stepper;
        let stats = stepper.stats(l);
        let t = stepper.t(l);
        let bound = self.settings.bound;
        let t_end = t0 + (i + 1) as f64 * dt;
        let slot = &mut self.slots[s];
        if reason != StopReason::Reached {
            slot.run_stats += stats;
            return self.lyapunov_done(s, long, Err(LyapunovError::Integration { reason, t }));
        }
        stepper.y_into(l, &mut slot.tangent);
        if slot.tangent[..N]
            .iter()
            .any(|v| v.is_nan() || v.abs() > bound)
        {
            slot.run_stats += stats;
            return self.lyapunov_done(s, long, Err(LyapunovError::Unbounded { bound, t: t_end }));
        }
        // `Lyapunov::renormalise`: counters first, then the QR.
        slot.run_stats += stats;
        let benettin = if long {
            slot.long.as_mut().expect("a long run is configured")
        } else {
            &mut slot.short
        };
        if let Err(e) = benettin.renormalise(&mut slot.tangent, i, dt, t_end) {
            return self.lyapunov_done(s, long, Err(e));
        }
        // DOP853 continues from (y, Q) as from a restart (`Stepper::transform_tail`'s default).
        stepper.reset_lane(l, t_end, &slot.tangent, NV);
        if i + 1 < benettin.intervals() {
            slot.phase = Phase::Lyapunov {
                long,
                i: i + 1,
                t0,
                dt,
            };
            stepper.set_target(l, t0 + (i + 2) as f64 * dt);
        } else {
            benettin.finish();
            self.lyapunov_done(s, long, Ok(()));
        }
    }

    /// The longer repeat of the Lyapunov run, in the same variational lane: from the short
    /// run's final state and time (`Lyapunov::final_state`/`final_time`).
    fn begin_long(&mut self, s: usize) {
        let Some(batch) = self.variational.as_mut() else {
            return;
        };
        let slot = &mut self.slots[s];
        let Place::Variational(l) = slot.place else {
            return;
        };
        let t0 = batch.stepper.t(l);
        let dt = slot.strobe.period();
        self.y[..N].copy_from_slice(&slot.tangent[..N]);
        slot.run_stats = Stats::default();
        let benettin = slot.long.as_mut().expect("a long run is configured");
        benettin.begin(&mut slot.tangent, &self.y[..N]);
        batch.stepper.reset_lane(l, t0, &slot.tangent, NV);
        slot.phase = Phase::Lyapunov {
            long: true,
            i: 0,
            t0,
            dt,
        };
        batch.stepper.set_target(l, t0 + dt);
    }

    /// A Lyapunov run of slot `s` ended (`long`: the longer repeat): judged by its pipeline.
    fn lyapunov_done(&mut self, s: usize, long: bool, result: Result<(), LyapunovError>) {
        let settings = self.settings;
        let post = Evidence::new(&settings, N, self.rel, self.abs);
        let slot = &mut self.slots[s];
        slot.pipeline.add_stats(slot.run_stats);
        slot.run_stats = Stats::default();
        let mut on_handover = note_handover(s, &mut self.handed, &mut slot.provisional);
        let next = if long {
            let estimate = result
                .ok()
                .and(slot.long.as_ref())
                .map(|b| (b.exponents(), b.errors()));
            slot.pipeline
                .long_done(&post, &mut slot.report, estimate, &mut on_handover)
        } else {
            let short = &slot.short;
            let result = result.map(|()| (short.exponents(), short.errors()));
            slot.pipeline
                .lyapunov_done(&post, &mut slot.report, result, &mut on_handover)
        };
        drop(on_handover);
        self.advance(s, next);
    }

    /// The plain integration's counters of slot `s` (parked, or live in its plain lane).
    fn main_stats(&self, s: usize) -> Stats {
        let slot = &self.slots[s];
        match slot.place {
            Place::Plain(l) => self.plain.stepper.stats(l),
            Place::Variational(_) | Place::Off => slot.main_stats,
        }
    }

    /// Slot `s` is done: its lane freed, its report handed out after the batch call.
    fn finish(&mut self, s: usize, mut report: PointReport) {
        if report.handover.is_none() {
            report.handover = report.usable_final_state();
        }
        self.release_lane(s);
        let slot = &mut self.slots[s];
        slot.phase = Phase::Idle;
        slot.run = None;
        slot.model = None;
        self.done[s] = Some(report);
    }

    /// Free the lane slot `s` holds, if any.
    fn release_lane(&mut self, s: usize) {
        match std::mem::replace(&mut self.slots[s].place, Place::Off) {
            Place::Plain(l) => self.plain.owner[l] = None,
            Place::Variational(l) => {
                if let Some(v) = self.variational.as_mut() {
                    v.owner[l] = None;
                }
            }
            Place::Off => {}
        }
    }
}

/// The hand-over callback of slot `s`'s pipeline: each call queued in `handed` for the source
/// (`LaneAnalyzer::hand_out`), a provisional state copied into `provisional` meanwhile.
fn note_handover<'b>(
    s: usize,
    handed: &'b mut Vec<(usize, bool)>,
    provisional: &'b mut Vec<f64>,
) -> impl FnMut(Handover<'_>) + 'b {
    move |h| match h {
        Handover::Provisional(y) => {
            provisional.clear();
            provisional.extend_from_slice(y);
            handed.push((s, true));
        }
        Handover::Final(_) => handed.push((s, false)),
    }
}

/// Index of `x_n` in the state (the recorded component).
const MESH_X: usize = 6;
