//! Batched analysis: [`LANES`] operating points of the bevel gear model at once, one per SIMD
//! lane, with exactly the numbers [`Analyzer::analyze`] gives each of them alone.
//!
//! One point's DOP853 step is a dependency chain (stage s needs f of stage s − 1), so a single
//! point keeps a fraction of a core's vector units busy (`docs/performance.md`, section 3).
//! [`LaneAnalyzer`] runs the same analysis for up to `LANES` points in lockstep: their states
//! live component-major in one [`Dop853Lanes`] batch (the model evaluated for all lanes by
//! [`BevelLanes`]), and each lane walks through the phases of [`Analyzer::analyze`] — transient
//! blocks, record, Lyapunov run (and its longer repeat), the retried transient — as a small
//! state machine. A lane whose point is finished takes the next point from a [`PointSource`]
//! at once, so lanes do not wait for each other.
//!
//! **Same numbers.** Every lane follows its own step sequence bit for bit as the scalar
//! integrator would (the promise of [`Dop853Lanes`] and [`BevelLanes`]), and the judgements
//! between integrations are the scalar analysis's own code ([`crate::classify`]'s `Evidence`,
//! [`crate::section`]'s `StrobeRun`, [`crate::lyapunov`]'s `Benettin`). So a report does not
//! depend on which lane a point ran in, next to which other points, or whether it was batched
//! at all (test `crates/solver/tests/batch.rs`).
//!
//! With Lyapunov exponents on, the batch integrates the state with one tangent vector (28
//! components per lane): a lane in its transient or record carries a zero tangent that takes no
//! part in its error norm (`err_dim` 14), and the plain integration is parked ([`LaneSnapshot`])
//! while the same lane runs the Lyapunov integration. Without them it integrates the 14
//! components of the state alone. Points the batch cannot take — another integrator, more than one
//! exponent, the dead-zone backlash (switching events), a model whose structure differs from the
//! batch's (number of harmonics, `f_pv`, support modulation) — are analysed by a scalar
//! [`Analyzer`] on the spot, with the same result as everywhere else.

use crate::classify::{
    check_stretch, AnalysisError, AnalysisSettings, Analyzer, Evidence, Failure,
};
use crate::integrate::lanes::{Dop853Lanes, LaneSnapshot};
use crate::integrate::{DenseOutput, Method, Settings, Stats, StopReason};
use crate::lyapunov::{Benettin, LyapunovError, LyapunovSettings};
use crate::model::bevel::BevelGear;
use crate::model::lanes::{compatible, BevelLanes};
use crate::model::Model;
use crate::report::{PointReport, Regime, SpectralPeak};
use crate::section::{Strobe, StrobeRun, TimeSeries};
use crate::spectrum::Spectrum;

/// Points per batch: one AVX-512 register of doubles.
pub const LANES: usize = 8;

/// State dimension of the bevel gear model.
const N: usize = 14;
/// The batch's components per lane with Lyapunov exponents: the state and one tangent vector.
const NV: usize = 2 * N;

/// Where a [`LaneAnalyzer`] takes its points from and gives its reports to.
pub trait PointSource {
    /// The next point for `lane`: its model and initial state (at τ = 0), or `None` when no
    /// work is left for that lane. Called again for the same lane right after
    /// [`PointSource::finished`], so a continuation can keep a chain of points on one lane.
    fn next(&mut self, lane: usize) -> Option<(BevelGear, Vec<f64>)>;
    /// The report of the point `lane` last took.
    fn finished(&mut self, lane: usize, report: PointReport);
}

/// Whether points analysed with these settings can be batched at all.
pub fn batchable(settings: &AnalysisSettings, integration: &Settings) -> bool {
    integration.method == Method::Dop853 && (!settings.lyapunov || settings.lyapunov_exponents == 1)
}

/// Where a lane is in the analysis of its point.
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

/// One lane's analysis state and buffers (allocated once per lane, reused for every point).
struct Lane {
    phase: Phase,
    report: PointReport,
    strobe: Strobe,
    run: Option<StrobeRun>,
    used: u32,
    periodic_only: bool,
    /// Counters of the Lyapunov runs of this point, and of the run in progress.
    lyapunov_stats: Stats,
    run_stats: Stats,
    /// The plain integration, parked while the lane runs a Lyapunov integration.
    main: LaneSnapshot,
    parked: bool,
    /// The parked integration's counters.
    main_stats: Stats,
    previous: Vec<f64>,
    current: Vec<f64>,
    joint: Vec<f64>,
    record: Vec<f64>,
    series: TimeSeries,
    short: Benettin,
    long: Option<Benettin>,
    /// State and tangent of the Lyapunov run.
    tangent: Vec<f64>,
    /// The point's model (for the record's judgements).
    model: Option<BevelGear>,
}

/// The batched analysis with all its scratch: build once per worker, feed it points through a
/// [`PointSource`].
pub struct LaneAnalyzer {
    settings: AnalysisSettings,
    integration: Settings,
    rel: f64,
    abs: f64,
    stepper: Dop853Lanes<LANES>,
    /// Components per lane: `NV` with Lyapunov exponents, `N` without.
    nv: usize,
    model: Option<BevelLanes<LANES>>,
    lanes: Vec<Lane>,
    /// Reports of lanes that finished during the last batch call, handed out afterwards.
    done: Vec<Option<PointReport>>,
    exhausted: [bool; LANES],
    spectrum: Spectrum,
    peaks: Vec<SpectralPeak>,
    y: Vec<f64>,
    f: Vec<f64>,
    /// For points the batch cannot take, built on first use (dimension, events, analyzer).
    scalar: Option<(usize, usize, Analyzer)>,
    batched: u64,
    unbatched: u64,
}

impl std::fmt::Debug for LaneAnalyzer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LaneAnalyzer")
            .field("settings", &self.settings)
            .field("batched", &self.batched)
            .field("unbatched", &self.unbatched)
            .finish()
    }
}

impl LaneAnalyzer {
    /// Scratch for [`LANES`] lanes. The settings are checked as by [`Analyzer::new`]; settings
    /// the batch cannot serve ([`batchable`]) are an error here, so callers choose the scalar
    /// path for them.
    pub fn new(settings: &AnalysisSettings, integration: &Settings) -> Result<Self, AnalysisError> {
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
        let block = s.transient_block as usize * N;
        let nv = if s.lyapunov { NV } else { N };
        let mut lanes = Vec::with_capacity(LANES);
        for _ in 0..LANES {
            let period = 1.0;
            lanes.push(Lane {
                phase: Phase::Idle,
                report: PointReport::starting(N, &[0.0; N]),
                strobe: Strobe::new(0.0, period).expect("a unit period is valid"),
                run: None,
                used: 0,
                periodic_only: false,
                lyapunov_stats: Stats::default(),
                run_stats: Stats::default(),
                main: LaneSnapshot::new(nv),
                parked: false,
                main_stats: Stats::default(),
                previous: Vec::with_capacity(block),
                current: Vec::with_capacity(block),
                joint: Vec::with_capacity(2 * block),
                record: Vec::with_capacity(s.record_periods as usize * N),
                series: TimeSeries::new(N, s.samples_per_period as usize, &[MESH_X], &[])
                    .map_err(|_| AnalysisError::Settings("samples_per_period must be positive"))?,
                short: Benettin::new(&ls(s.lyapunov_block_periods), N, 1),
                long: (s.lyapunov && s.lyapunov_extend > 1).then(|| {
                    Benettin::new(&ls(s.lyapunov_block_periods * s.lyapunov_extend), N, 1)
                }),
                tangent: vec![0.0; nv],
                model: None,
            });
        }
        Ok(LaneAnalyzer {
            settings: *s,
            integration: *integration,
            rel: s.period_factor * integration.rtol,
            abs: s.period_factor * integration.atol,
            stepper: Dop853Lanes::new(integration, nv),
            nv,
            model: None,
            lanes,
            done: (0..LANES).map(|_| None).collect(),
            exhausted: [false; LANES],
            spectrum: Spectrum::new(samples)?,
            peaks: Vec::with_capacity(s.spectrum_peaks),
            y: vec![0.0; nv],
            f: vec![0.0; nv],
            scalar: Some((N, 0, check)),
            batched: 0,
            unbatched: 0,
        })
    }

    /// Points analysed in lanes and by the scalar fallback so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.batched, self.unbatched)
    }

    /// Analyse every point `source` hands out, until it has none left for any lane.
    pub fn run<S: PointSource + ?Sized>(&mut self, source: &mut S) {
        self.exhausted = [false; LANES];
        loop {
            for l in 0..LANES {
                if self.lanes[l].phase == Phase::Idle && !self.exhausted[l] {
                    self.refill(l, source);
                }
            }
            if self.lanes.iter().all(|lane| lane.phase == Phase::Idle) {
                return;
            }
            let stops = {
                let model = self.model.as_ref().expect("a busy lane has a model");
                let (lanes, y, f) = (&mut self.lanes, &mut self.y, &mut self.f);
                self.stepper
                    .run(model, &mut |l: usize, dense: &dyn DenseOutput| {
                        let lane = &mut lanes[l];
                        if lane.phase != Phase::Record {
                            return;
                        }
                        if let (Some(run), Some(m)) = (lane.run.as_mut(), lane.model.as_ref()) {
                            run.observe(dense, &mut lane.series, m, y, f);
                        }
                    })
            };
            for (l, stop) in stops.iter().enumerate() {
                if let Some(reason) = *stop {
                    self.on_stop(l, reason);
                }
            }
            for l in 0..LANES {
                if let Some(report) = self.done[l].take() {
                    source.finished(l, report);
                }
            }
        }
    }

    /// Give lane `l` its next point: a batchable one starts in the lane, others are analysed
    /// by the scalar analyzer at once.
    fn refill<S: PointSource + ?Sized>(&mut self, l: usize, source: &mut S) {
        loop {
            let Some((gear, y0)) = source.next(l) else {
                self.exhausted[l] = true;
                return;
            };
            let fits = y0.len() == N
                && y0.iter().all(|v| v.is_finite())
                && match &self.model {
                    Some(m) => compatible(m.model(0), &gear),
                    None => true,
                };
            let placed = fits
                && match self.model.as_mut() {
                    Some(m) => m.set_lane(l, &gear).is_ok(),
                    None => match BevelLanes::new(&gear, self.nv == NV) {
                        Ok(m) => {
                            self.model = Some(m);
                            true
                        }
                        Err(_) => false,
                    },
                };
            if placed {
                self.start(l, gear, &y0);
                if self.lanes[l].phase != Phase::Idle {
                    self.batched += 1;
                    return;
                }
                if let Some(report) = self.done[l].take() {
                    self.batched += 1;
                    source.finished(l, report);
                }
                continue;
            }
            self.unbatched += 1;
            let report = self.analyze_scalar(&gear, &y0);
            source.finished(l, report);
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

    fn evidence(&self) -> Evidence<'_> {
        Evidence::new(&self.settings, N, self.rel, self.abs)
    }

    /// Start lane `l` on a point (its model already in the batch), as `Analyzer::analyze`
    /// begins.
    fn start(&mut self, l: usize, gear: BevelGear, y0: &[f64]) {
        let lane = &mut self.lanes[l];
        lane.report = PointReport::starting(N, y0);
        lane.model = None;
        let period = gear
            .forcing_period()
            .unwrap_or(self.settings.unforced_interval);
        match Strobe::new(0.0, period) {
            Ok(s) => lane.strobe = s,
            Err(e) => {
                lane.report.note = Some(format!("bad section period: {e}"));
                let report = std::mem::replace(&mut lane.report, PointReport::starting(N, y0));
                self.done[l] = Some(report);
                return;
            }
        }
        lane.model = Some(gear);
        lane.used = 0;
        lane.periodic_only = false;
        lane.lyapunov_stats = Stats::default();
        lane.parked = false;
        let state = &mut lane.tangent;
        state.fill(0.0);
        state[..N].copy_from_slice(y0);
        self.stepper.reset_lane(l, 0.0, state, N);
        self.begin_transient(l);
    }

    /// The plain integration's state (the first `N` components) of lane `l` into `self.y`.
    fn load_state(&mut self, l: usize) {
        self.stepper.y_into(l, &mut self.y);
    }

    fn begin_transient(&mut self, l: usize) {
        let lane = &mut self.lanes[l];
        lane.phase = Phase::Transient;
        lane.report.settled = false;
        lane.previous.clear();
        self.begin_block(l);
    }

    fn begin_block(&mut self, l: usize) {
        let t = self.stepper.t(l);
        let block = self.settings.transient_block as usize;
        let lane = &mut self.lanes[l];
        lane.current.clear();
        lane.run = Some(lane.strobe.begin(N, t, block, &mut lane.current, None));
        self.next_target(l);
    }

    fn begin_record(&mut self, l: usize) {
        let t = self.stepper.t(l);
        let periods = self.settings.record_periods as usize;
        let lane = &mut self.lanes[l];
        lane.phase = Phase::Record;
        lane.series.clear();
        lane.record.clear();
        lane.run = Some(
            lane.strobe
                .begin(N, t, periods, &mut lane.record, Some(&mut lane.series)),
        );
        self.next_target(l);
    }

    /// Request the strobe's next section time, or end the stretch when all are done.
    fn next_target(&mut self, l: usize) {
        match self.lanes[l].run.as_ref().and_then(|r| r.target()) {
            Some(t) => self.stepper.set_target(l, t),
            None => self.stretch_done(l, StopReason::Reached),
        }
    }

    /// Lane `l`'s request ended with `reason`.
    fn on_stop(&mut self, l: usize, reason: StopReason) {
        match self.lanes[l].phase {
            Phase::Idle => {}
            Phase::Transient | Phase::Record => {
                if reason != StopReason::Reached {
                    self.stretch_done(l, reason);
                    return;
                }
                self.load_state(l);
                let lane = &mut self.lanes[l];
                let points = if lane.phase == Phase::Record {
                    &mut lane.record
                } else {
                    &mut lane.current
                };
                if let Some(run) = lane.run.as_mut() {
                    run.reached(&self.y[..N], points);
                }
                self.next_target(l);
            }
            Phase::Lyapunov { long, i, t0, dt } => {
                self.lyapunov_interval(l, reason, long, i, t0, dt)
            }
        }
    }

    /// A transient block or the record ended (all periods done, or the integration stopped).
    fn stretch_done(&mut self, l: usize, reason: StopReason) {
        self.load_state(l);
        let t = self.stepper.t(l);
        let s = self.settings;
        let bound = s.bound;
        match self.lanes[l].phase {
            Phase::Transient => {
                let block = s.transient_block;
                let lane = &mut self.lanes[l];
                lane.used += block;
                lane.report.transient_periods = lane.used;
                if let Err(f) = check_stretch(reason, &lane.current, &self.y[..N], bound, t) {
                    return self.fail(l, f);
                }
                let evidence = Evidence::new(&self.settings, N, self.rel, self.abs);
                let lane = &mut self.lanes[l];
                if !lane.previous.is_empty()
                    && evidence.blocks_agree(
                        &lane.previous,
                        &lane.current,
                        &mut lane.joint,
                        lane.periodic_only,
                    )
                {
                    lane.report.settled = true;
                    return self.begin_record(l);
                }
                if lane.used + block > s.max_transient_periods {
                    return self.begin_record(l);
                }
                std::mem::swap(&mut lane.previous, &mut lane.current);
                self.begin_block(l);
            }
            Phase::Record => {
                let lane = &mut self.lanes[l];
                if let Err(f) = check_stretch(reason, &lane.record, &self.y[..N], bound, t) {
                    return self.fail(l, f);
                }
                let evidence = Evidence::new(&self.settings, N, self.rel, self.abs);
                let Some(model) = lane.model.as_ref() else {
                    return;
                };
                let outcome = evidence.finish_record(
                    model,
                    &lane.record,
                    lane.series.column(0),
                    &self.y[..N],
                    t,
                    &mut self.spectrum,
                    &mut self.peaks,
                    &mut lane.report,
                );
                if let Err(f) = outcome {
                    return self.fail(l, f);
                }
                if self.settings.lyapunov {
                    self.begin_lyapunov(l, false);
                } else {
                    self.decide(l, None);
                }
            }
            _ => {}
        }
    }

    /// A transient or record failure: the point ends `unbounded` or `unconverged`.
    fn fail(&mut self, l: usize, f: Failure) {
        self.load_state(l);
        let stats = self.stepper.stats(l);
        let lane = &mut self.lanes[l];
        let mut report = std::mem::replace(&mut lane.report, PointReport::starting(N, &[0.0; N]));
        report.stats = stats;
        report.stats += lane.lyapunov_stats;
        let (regime, note) = match f {
            Failure::Unbounded(n) => (Regime::Unbounded, n),
            Failure::Unconverged(n) => (Regime::Unconverged, n),
        };
        report.regime = regime;
        report.note = Some(note);
        report.final_state = self.y[..N].to_vec();
        self.finish(l, report);
    }

    /// Start a Lyapunov run (the short one, or its longer repeat) from where the lane is: the
    /// plain integration's end (short) or the short run's end (long). As `Lyapunov::run`.
    fn begin_lyapunov(&mut self, l: usize, long: bool) {
        let lane = &mut self.lanes[l];
        let (t0, dt) = if long {
            // From the short run's final state and time (`Lyapunov::final_state`/`final_time`).
            let t0 = self.stepper.t(l);
            self.y[..N].copy_from_slice(&lane.tangent[..N]);
            (t0, lane.strobe.period())
        } else {
            self.stepper.save_lane(l, &mut lane.main);
            lane.main_stats = self.stepper.stats(l);
            lane.parked = true;
            self.stepper.y_into(l, &mut self.y);
            (self.stepper.t(l), lane.strobe.period())
        };
        lane.run_stats = Stats::default();
        let benettin = if long {
            lane.long.as_mut().expect("a long run is configured")
        } else {
            &mut lane.short
        };
        benettin.begin(&mut lane.tangent, &self.y[..N]);
        self.stepper.reset_lane(l, t0, &lane.tangent, NV);
        lane.phase = Phase::Lyapunov { long, i: 0, t0, dt };
        self.stepper.set_target(l, t0 + dt);
    }

    /// The end of Lyapunov interval `i`: the checks and the renormalisation of
    /// `Lyapunov::run`, then the next interval or the run's result.
    fn lyapunov_interval(
        &mut self,
        l: usize,
        reason: StopReason,
        long: bool,
        i: usize,
        t0: f64,
        dt: f64,
    ) {
        let stats = self.stepper.stats(l);
        let t = self.stepper.t(l);
        let bound = self.settings.bound;
        let t_end = t0 + (i + 1) as f64 * dt;
        let lane = &mut self.lanes[l];
        if reason != StopReason::Reached {
            lane.run_stats += stats;
            return self.lyapunov_done(l, long, Err(LyapunovError::Integration { reason, t }));
        }
        self.stepper.y_into(l, &mut lane.tangent);
        if lane.tangent[..N]
            .iter()
            .any(|v| v.is_nan() || v.abs() > bound)
        {
            lane.run_stats += stats;
            return self.lyapunov_done(l, long, Err(LyapunovError::Unbounded { bound, t: t_end }));
        }
        // `Lyapunov::renormalise`: counters first, then the QR.
        lane.run_stats += stats;
        let benettin = if long {
            lane.long.as_mut().expect("a long run is configured")
        } else {
            &mut lane.short
        };
        if let Err(e) = benettin.renormalise(&mut lane.tangent, i, dt, t_end) {
            return self.lyapunov_done(l, long, Err(e));
        }
        // DOP853 continues from (y, Q) as from a restart (`Stepper::transform_tail`'s default).
        self.stepper.reset_lane(l, t_end, &lane.tangent, NV);
        if i + 1 < benettin.intervals() {
            lane.phase = Phase::Lyapunov {
                long,
                i: i + 1,
                t0,
                dt,
            };
            self.stepper.set_target(l, t0 + (i + 2) as f64 * dt);
        } else {
            benettin.finish();
            self.lyapunov_done(l, long, Ok(()));
        }
    }

    /// A Lyapunov run ended: the exponent into the report, as `Analyzer::analyze` step (d).
    fn lyapunov_done(&mut self, l: usize, long: bool, result: Result<(), LyapunovError>) {
        let band_of = |s: &AnalysisSettings, e: f64| (s.lyapunov_band * e).max(s.lyapunov_floor);
        let s = self.settings;
        let lane = &mut self.lanes[l];
        lane.lyapunov_stats += lane.run_stats;
        lane.run_stats = Stats::default();
        if long {
            if result.is_ok() {
                let b = lane.long.as_ref().expect("a long run is configured");
                lane.report.lyapunov_max = b.exponents()[0];
                lane.report.lyapunov_error = b.errors()[0];
            }
            return self.decide(l, None);
        }
        match result {
            Ok(()) => {
                lane.report.lyapunov_max = lane.short.exponents()[0];
                lane.report.lyapunov_error = lane.short.errors()[0];
                let band = band_of(&s, lane.report.lyapunov_error);
                if lane.long.is_some()
                    && lane.report.period.is_none()
                    && lane.report.lyapunov_max.abs() <= band
                {
                    return self.begin_lyapunov(l, true);
                }
                self.decide(l, None)
            }
            Err(e @ LyapunovError::Unbounded { .. })
            | Err(
                e @ LyapunovError::Integration {
                    reason: StopReason::NonFinite,
                    ..
                },
            ) => {
                let mut report =
                    std::mem::replace(&mut lane.report, PointReport::starting(N, &[0.0; N]));
                report.stats = self.main_stats(l);
                report.stats += self.lanes[l].lyapunov_stats;
                report.regime = Regime::Unbounded;
                report.note = Some(format!("during the Lyapunov run: {e}"));
                self.finish(l, report);
            }
            Err(e) => self.decide(l, Some(format!("no Lyapunov exponent: {e}"))),
        }
    }

    /// The plain integration's counters of lane `l` (parked or live).
    fn main_stats(&self, l: usize) -> Stats {
        if self.lanes[l].parked {
            self.lanes[l].main_stats
        } else {
            self.stepper.stats(l)
        }
    }

    /// After the evidence is in: retry a contracting but not repeating transient, or label.
    fn decide(&mut self, l: usize, lyapunov_note: Option<String>) {
        let s = self.settings;
        let band = self.evidence().band(self.lanes[l].report.lyapunov_error);
        let lane = &mut self.lanes[l];
        let room = lane.used + s.record_periods + 2 * s.transient_block <= s.max_transient_periods;
        if !lane.periodic_only
            && lane.report.settled
            && lane.report.period.is_none()
            && lane.report.lyapunov_max < -band
            && room
        {
            lane.used += s.record_periods;
            lane.periodic_only = true;
            lane.report.lyapunov_max = f64::NAN;
            lane.report.lyapunov_error = f64::NAN;
            lane.report.lyapunov_spectrum = None;
            if lane.parked {
                self.stepper.restore_lane(l, &lane.main);
                lane.parked = false;
            }
            return self.begin_transient(l);
        }
        let stats = self.main_stats(l);
        let lane = &mut self.lanes[l];
        let mut report = std::mem::replace(&mut lane.report, PointReport::starting(N, &[0.0; N]));
        report.stats = stats;
        report.stats += lane.lyapunov_stats;
        self.evidence().label(&mut report, lyapunov_note);
        self.finish(l, report);
    }

    fn finish(&mut self, l: usize, report: PointReport) {
        let lane = &mut self.lanes[l];
        lane.phase = Phase::Idle;
        lane.run = None;
        lane.model = None;
        lane.parked = false;
        self.done[l] = Some(report);
    }
}

/// Index of `x_n` in the state (the recorded component).
const MESH_X: usize = 6;
