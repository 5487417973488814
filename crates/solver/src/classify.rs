//! Regime analysis of one operating point: from an initial state to a [`PointReport`].
//!
//! An [`Analyzer`] holds every buffer the analysis needs (integrators, FFT plan, QR scratch,
//! point buffers); a worker thread creates one and reuses it for many points. The pipeline of
//! [`Analyzer::analyze`] (its phases and decisions are one state machine, `crate::pipeline`,
//! which the batched [`crate::batch::LaneAnalyzer`] drives too):
//!
//! 1. **Transient**, judged from the data: integrate blocks of `transient_block` section periods
//!    (the forcing period `T`, or `unforced_interval` for unforced models) and compare each block
//!    with the previous one, with the repeat tolerance `tol = max(rel · size, abs)` of
//!    [`crate::period`], where `rel = period_factor · rtol` and `abs = period_factor · atol` are
//!    tied to the integration tolerances. Two blocks agree when
//!    - both have the same period `p` and every point of the two blocks repeats after the
//!      whole-block lag `p·⌊B/p⌋` (so a slow drift across a block is caught, not only from one
//!      period to the next), or
//!    - neither has a period and, component by component, the block means and standard
//!      deviations differ by at most `stat_tolerance` times the larger standard deviation of
//!      the attractor (a decaying transient shrinks its spread block after block; a chaotic or
//!      quasi-periodic attractor keeps it).
//!
//!    At least two blocks are always integrated. If no two successive blocks agree within
//!    `max_transient_periods`, the point is not settled. If the record (below) then shows no
//!    period while λ < −band, the aperiodic test stopped a slowly contracting transient too
//!    early: the transient goes on within the remaining budget, now waiting for a repeating
//!    sequence, and the record and λ are redone (`transient_periods` counts the first record).
//! 2. **Record** `record_periods` periods: Poincaré points and `samples_per_period` samples per
//!    period of the mesh displacement `x_n` (component 0 for models without a mesh).
//! 3. **Period**: the smallest `p ≤ p_max` with which the recorded points repeat.
//! 4. **Orbit check** ([`OrbitCheck`], default `Exponents`): a settled record with a period `p`
//!    (of a forced model) has its orbit refined by multiple shooting from its last Poincaré
//!    point. Where the orbit confirms the record (converged, stable, within
//!    [`crate::orbit::VERIFY_DISTANCE`] of it) its Floquet multipliers give the exponents
//!    exactly, `λ_i = ln |μ_i| / (pT)` with `lyapunov_error` 0, and step 5 is skipped (41 % of
//!    the evaluations of the paper's period-1 point at ω_h = 1.5). After the label the check goes into the report
//!    (`floquet_max`, `orbit_residual`, a revised period, a note where it does not confirm).
//! 5. **Largest Lyapunov exponent** (or the first `lyapunov_exponents`), Benettin's method from
//!    the end of the record, renormalised every section period: the second, independent piece
//!    of evidence. When it is inconclusive — no period repeats and λ lies inside its zero band,
//!    which is either a torus or chaos measured too briefly — the run goes on
//!    `lyapunov_extend` times longer from where it ended and that longer estimate decides. Weak
//!    chaos (λ ≈ 0.015 per τ at the paper's ω_h = 2.5) needs ~1,000 periods to leave the band;
//!    periodic points, most of a sweep, keep the short run.
//! 6. **Spectrum** of `x_n`: its strongest lines in units of the section frequency `2π/T`
//!    (`ω_h` for the gear model).
//! 7. **Contact** shares of `x_n` (gear models).
//! 8. **Label**, with `band = max(lyapunov_band · err, lyapunov_floor / T)` (`T` the section
//!    period, so the floor is a bound on λ·T, the exponent per period):
//!    - `unbounded`: the state became non-finite or `|y|_∞` exceeded `bound` (at a section point,
//!      in the dense series, or during the Lyapunov run);
//!    - `unconverged`: the integrator gave up (step budget, step too small), the transient did
//!      not settle within its budget, or the evidence disagrees: a period was found but
//!      `λ > band`, or no period was found but `λ < −band` (contracting yet not repeating:
//!      a slow transient or a period above `p_max`), or no period and no exponent to decide;
//!    - `periodic` (period `p`): a period `p ≤ p_max` repeats and `λ ≤ band` (or λ is off);
//!    - `chaotic`: no period and `λ > band`;
//!    - `quasi-periodic`: no period and `|λ| ≤ band`.
//!
//! `PointReport::stats` sums the counters of every integration of the point: transient and
//! record (including the dense-output stages), the orbit check's shooting, the Lyapunov run,
//! and the retried transient, on every exit path. Work done outside `analyze` (e.g. the CLI re-simulating a window for its
//! plot) is not part of it.

use crate::contact::contact_shares;
use crate::integrate::{AnyStepper, Settings, Stepper, StopReason};
use crate::lyapunov::{Lyapunov, LyapunovError, LyapunovSettings};
use crate::model::bevel::BevelGear;
use crate::model::family::Built;
use crate::model::Model;
use crate::orbit::{OrbitSettings, RecordOrbit, Shooting};
use crate::period::{detect_period, repeat_error, tolerance};
use crate::pipeline::{section, Next, Pipeline};
use crate::report::{PointReport, Regime, SpectralPeak};
use crate::section::TimeSeries;
use crate::spectrum::{Spectrum, SpectrumError};

/// A state handed to the next point of a continuation by [`Analyzer::analyze_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Handover<'a> {
    /// A state the next point may start from before it is final, to be redone if the
    /// [`Handover::Final`] that follows differs. At most once per analysis: under
    /// [`HandoverRule::Final`] the end of the first record of a point whose transient may
    /// still be retried; under [`HandoverRule::TransientEnd`] the end of the first transient,
    /// as soon as it has settled (revoked if the record fails or the transient is retried).
    Provisional(&'a [f64]),
    /// The state the next point starts from ([`PointReport::handover`]; `None`: no usable
    /// state). Exactly once per analysis, and last.
    Final(Option<&'a [f64]>),
}

/// Settings of the regime analysis. All counts are in section periods.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalysisSettings {
    /// Periods per transient block (default 32).
    pub transient_block: u32,
    /// Largest number of transient periods before giving up (default 2048).
    pub max_transient_periods: u32,
    /// Periods recorded after the transient, `M` (default 128; at least `2 · p_max` is needed
    /// to confirm a period `p_max`).
    pub record_periods: u32,
    /// Largest period searched for (default 64).
    pub p_max: u32,
    /// Samples per period of the dense `x_n` series (default 32); the spectrum has
    /// `record_periods · samples_per_period` points.
    pub samples_per_period: u32,
    /// Compute Lyapunov exponents (default true).
    pub lyapunov: bool,
    /// How many exponents: 1 = the largest (default), the state dimension = all.
    pub lyapunov_exponents: usize,
    /// Periods discarded at the start of the Lyapunov run (default 16).
    pub lyapunov_settle_periods: usize,
    /// Blocks of the Lyapunov error estimate (default 10).
    pub lyapunov_blocks: usize,
    /// Periods per Lyapunov block (default 32).
    pub lyapunov_block_periods: usize,
    /// When no period repeats and λ is inside its zero band, run again this many times longer
    /// (default 4; 0 or 1: never).
    pub lyapunov_extend: usize,
    /// Number of spectral lines reported (default 8).
    pub spectrum_peaks: usize,
    /// Lines weaker than this share of the strongest are not reported (default 1e-4).
    pub spectrum_floor: f64,
    /// Repeat tolerance in units of the integration tolerances: `rel = factor · rtol`,
    /// `abs = factor · atol` (default 1e4, i.e. 1e-6 for the default 1e-10 tolerances).
    pub period_factor: f64,
    /// Relative agreement of block statistics for aperiodic transients (default 0.35).
    pub stat_tolerance: f64,
    /// Width of the zero band of λ in units of its error estimate (default 3).
    pub lyapunov_band: f64,
    /// Smallest half-width of the zero band of λ·T, per forcing period (default 3e-3): the
    /// finite-time bias of a zero exponent, about ln(C)/N over N periods, is a per-period
    /// quantity, and so the label does not depend on the model's time unit.
    pub lyapunov_floor: f64,
    /// `|y|_∞` beyond which the response counts as unbounded (default 1e6).
    pub bound: f64,
    /// Section period for unforced models, τ (default 1).
    pub unforced_interval: f64,
    /// What the analysis does with the orbit of a periodic record (default
    /// [`OrbitCheck::Exponents`]).
    pub orbit_check: OrbitCheck,
    /// Which state a continuation's next point starts from (default
    /// [`HandoverRule::Final`], the rule of MODEL.md).
    pub handover: HandoverRule,
}

/// Which state of a point a continuation's next point starts from
/// ([`PointReport::handover`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HandoverRule {
    /// The point's final state: the end of its last record (MODEL.md: "Continuation sweeps
    /// start each point from the previous point's final state"). Known once the record is
    /// judged, so the next point waits for the transient and the record.
    #[default]
    Final,
    /// The end of the point's last transient, where its last record begins: a state on the
    /// attractor the record then measures, 128 periods (`record_periods`) earlier. Handed over
    /// provisionally as soon as the transient has settled, so the next point of the chain runs
    /// while this one records; the record's end is then not followed. Not MODEL.md's rule:
    /// where the predecessor is chaotic or near the end of its branch the chain can land on
    /// another of coexisting attractors (README, "Continuation on every core").
    TransientEnd,
}

impl HandoverRule {
    /// `final` or `transient`.
    pub fn name(self) -> &'static str {
        match self {
            HandoverRule::Final => "final",
            HandoverRule::TransientEnd => "transient",
        }
    }
}

/// The orbit check of the analysis: a settled record with a period `p` (of a forced model) has
/// its orbit refined by multiple shooting from its last Poincaré point
/// ([`crate::orbit::RecordOrbit`], the rules of [`crate::orbit::verify_periodic`]) once the
/// record is judged, before λ and the label.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OrbitCheck {
    /// No shooting in the analysis (a caller may check periodic labels afterwards with
    /// [`crate::orbit::verify_periodic`]).
    Off,
    /// Periodic labels are backed by the refined orbit (`floquet_max`, `orbit_residual`, a
    /// revised period, a note where it does not confirm the record); λ comes from the Benettin
    /// run at every point.
    Verify,
    /// As [`OrbitCheck::Verify`], and where the orbit confirms the record (converged, stable,
    /// on the record) λ comes from its Floquet multipliers, `λ_i = ln |μ_i| / (p T)`, with
    /// `lyapunov_error` 0: exact for the orbit, where a Benettin run only converges to it. The
    /// Benettin run (41 % of the evaluations of the paper's period-1 point at ω_h = 1.5) is
    /// skipped there; everywhere else λ comes from it as with `Verify`.
    Exponents,
}

impl OrbitCheck {
    /// `off`, `verify` or `exponents`.
    pub fn name(self) -> &'static str {
        match self {
            OrbitCheck::Off => "off",
            OrbitCheck::Verify => "verify",
            OrbitCheck::Exponents => "exponents",
        }
    }
}

impl Default for AnalysisSettings {
    fn default() -> Self {
        AnalysisSettings {
            transient_block: 32,
            max_transient_periods: 2048,
            record_periods: 128,
            p_max: 64,
            samples_per_period: 32,
            lyapunov: true,
            lyapunov_exponents: 1,
            lyapunov_settle_periods: 16,
            lyapunov_blocks: 10,
            lyapunov_block_periods: 32,
            lyapunov_extend: 4,
            spectrum_peaks: 8,
            spectrum_floor: 1e-4,
            period_factor: 1e4,
            stat_tolerance: 0.35,
            lyapunov_band: 3.0,
            lyapunov_floor: 3e-3,
            bound: 1e6,
            unforced_interval: 1.0,
            orbit_check: OrbitCheck::Exponents,
            handover: HandoverRule::Final,
        }
    }
}

impl AnalysisSettings {
    /// Half-width of the zero band of λ (per τ) for an exponent measured with standard error
    /// `error` on a section of period `period`: the one formula of the scalar and the batched
    /// analysis.
    pub fn zero_band(&self, error: f64, period: f64) -> f64 {
        (self.lyapunov_band * error).max(self.lyapunov_floor / period)
    }
}

/// Invalid analysis settings.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    #[error("invalid analysis settings: {0}")]
    Settings(&'static str),
    #[error(transparent)]
    Lyapunov(#[from] LyapunovError),
    #[error(transparent)]
    Spectrum(#[from] SpectrumError),
}

/// All scratch of the analysis, for models of one dimension and number of events.
pub struct Analyzer {
    settings: AnalysisSettings,
    dim: usize,
    n_events: usize,
    stepper: AnyStepper,
    lyapunov: Option<Lyapunov>,
    /// The longer run for inconclusive points (`lyapunov_extend`), and its start state.
    lyapunov_long: Option<Lyapunov>,
    long_start: Vec<f64>,
    /// The point's phases, decisions and point buffers (shared with the batched analysis).
    pipeline: Pipeline,
    spectrum: Spectrum,
    series: Option<TimeSeries>,
    peaks: Vec<SpectralPeak>,
    /// The orbit check's shooting scratch (`None`: [`OrbitCheck::Off`], or a model shape
    /// shooting cannot take), and its exponents.
    shooting: Option<Shooting>,
    exponents: Vec<f64>,
    rel: f64,
    abs: f64,
}

impl std::fmt::Debug for Analyzer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Analyzer")
            .field("settings", &self.settings)
            .field("dim", &self.dim)
            .field("n_events", &self.n_events)
            .finish()
    }
}

/// What ended an integration stretch early.
pub(crate) enum Failure {
    Unbounded(String),
    Unconverged(String),
}

/// Checks a stretch: the stop reason and the bound on the new points and the current state
/// (an integrator that gives up on a blowing-up state reports unbounded, not unconverged).
pub(crate) fn check_stretch(
    reason: StopReason,
    points: &[f64],
    state: &[f64],
    bound: f64,
    t: f64,
) -> Result<(), Failure> {
    let outside = |v: &f64| v.is_nan() || v.abs() > bound;
    if reason != StopReason::Reached {
        if let Some(v) = state.iter().find(|v| outside(v)) {
            let v = v.abs();
            return Err(Failure::Unbounded(format!(
                "|y| reached {v:.3e} > bound {bound:.3e} near τ = {t:.6e} ({reason:?})"
            )));
        }
    }
    match reason {
        StopReason::Reached => {}
        StopReason::NonFinite => {
            return Err(Failure::Unbounded(format!(
                "state became non-finite near τ = {t:.6e}"
            )))
        }
        other => {
            return Err(Failure::Unconverged(format!(
                "integration stopped near τ = {t:.6e}: {other:?}"
            )))
        }
    }
    if let Some(v) = points.iter().find(|v| outside(v)) {
        let v = v.abs();
        return Err(Failure::Unbounded(format!(
            "|y| reached {v:.3e} > bound {bound:.3e} by τ = {t:.6e}"
        )));
    }
    Ok(())
}

/// Mean and standard deviation of component `c` of a point block.
fn block_stats(points: &[f64], dim: usize, c: usize) -> (f64, f64) {
    let count = points.len() / dim;
    let mean = (0..count).map(|k| points[k * dim + c]).sum::<f64>() / count as f64;
    let var = (0..count)
        .map(|k| (points[k * dim + c] - mean).powi(2))
        .sum::<f64>()
        / count as f64;
    (mean, var.sqrt())
}

impl Analyzer {
    /// Scratch for models of dimension `dim` with `n_events` switching surfaces.
    pub fn new(
        settings: &AnalysisSettings,
        integration: &Settings,
        dim: usize,
        n_events: usize,
    ) -> Result<Self, AnalysisError> {
        let s = settings;
        if dim == 0 {
            return Err(AnalysisError::Settings("dimension must be positive"));
        }
        if s.transient_block == 0 || s.record_periods == 0 || s.p_max == 0 {
            return Err(AnalysisError::Settings(
                "transient_block, record_periods and p_max must be positive",
            ));
        }
        if s.samples_per_period == 0 {
            return Err(AnalysisError::Settings(
                "samples_per_period must be positive",
            ));
        }
        let bound_ok = s.bound > 0.0 && !s.bound.is_nan();
        let interval_ok = s.unforced_interval.is_finite() && s.unforced_interval > 0.0;
        if !bound_ok || !interval_ok {
            return Err(AnalysisError::Settings(
                "bound and unforced_interval must be positive",
            ));
        }
        let finite_nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !(finite_nonneg(s.period_factor)
            && finite_nonneg(s.stat_tolerance)
            && finite_nonneg(s.lyapunov_band)
            && finite_nonneg(s.lyapunov_floor)
            && finite_nonneg(s.spectrum_floor))
        {
            return Err(AnalysisError::Settings(
                "tolerances and thresholds must be finite and non-negative",
            ));
        }
        let lyapunov = if s.lyapunov {
            let ls = LyapunovSettings {
                exponents: s.lyapunov_exponents,
                interval: None,
                settle_intervals: s.lyapunov_settle_periods,
                blocks: s.lyapunov_blocks,
                intervals_per_block: s.lyapunov_block_periods,
                state_bound: s.bound,
            };
            let mut l = Lyapunov::new(&ls, integration, dim, n_events)?;
            l.set_unforced_interval(s.unforced_interval);
            Some(l)
        } else {
            None
        };
        let lyapunov_long = if s.lyapunov && s.lyapunov_extend > 1 {
            let ls = LyapunovSettings {
                exponents: s.lyapunov_exponents,
                interval: None,
                settle_intervals: s.lyapunov_settle_periods,
                blocks: s.lyapunov_blocks,
                intervals_per_block: s.lyapunov_block_periods * s.lyapunov_extend,
                state_bound: s.bound,
            };
            let mut l = Lyapunov::new(&ls, integration, dim, n_events)?;
            l.set_unforced_interval(s.unforced_interval);
            Some(l)
        } else {
            None
        };
        let samples = s.record_periods as usize * s.samples_per_period as usize;
        Ok(Analyzer {
            settings: *s,
            dim,
            n_events,
            stepper: AnyStepper::new(integration, dim, n_events),
            lyapunov,
            lyapunov_long,
            long_start: Vec::with_capacity(dim * (1 + s.lyapunov_exponents)),
            pipeline: Pipeline::new(s, dim),
            spectrum: Spectrum::new(samples)?,
            series: None,
            peaks: Vec::with_capacity(s.spectrum_peaks),
            shooting: orbit_shooting(s, dim, n_events),
            exponents: Vec::with_capacity(s.lyapunov_exponents),
            rel: s.period_factor * integration.rtol,
            abs: s.period_factor * integration.atol,
        })
    }

    /// The settings this was built with.
    pub fn settings(&self) -> &AnalysisSettings {
        &self.settings
    }

    /// [`Analyzer::analyze`] for the bevel gear pair, compiled once in this crate: callers in
    /// other crates call it instead of instantiating the generic pipeline (and its step loops)
    /// again in their own code, which would cost their build that compile time again.
    pub fn analyze_bevel(&mut self, model: &BevelGear, y0: &[f64]) -> PointReport {
        self.analyze_bevel_with(model, y0, &mut |_| {})
    }

    /// [`Analyzer::analyze_with`] for the bevel gear pair, compiled once in this crate.
    #[inline(never)]
    pub fn analyze_bevel_with(
        &mut self,
        model: &BevelGear,
        y0: &[f64],
        handover: &mut dyn FnMut(Handover<'_>),
    ) -> PointReport {
        self.analyze_with(model, y0, handover)
    }

    /// [`Analyzer::analyze`] for any built family model: the bevel pair through
    /// [`Analyzer::analyze_bevel`], every other model through the pipeline compiled once for
    /// `dyn Model`.
    pub fn analyze_built(&mut self, model: &Built, y0: &[f64]) -> PointReport {
        self.analyze_built_with(model, y0, &mut |_| {})
    }

    /// [`Analyzer::analyze_with`] for any built family model (see [`Analyzer::analyze_built`]).
    #[inline(never)]
    pub fn analyze_built_with(
        &mut self,
        model: &Built,
        y0: &[f64],
        handover: &mut dyn FnMut(Handover<'_>),
    ) -> PointReport {
        match model {
            Built::Bevel(g) => self.analyze_bevel_with(g, y0, handover),
            Built::Dyn(m) => self.analyze_with(m.as_ref(), y0, handover),
        }
    }

    /// Analyse the response of `model` from `y0` at τ = 0. Never panics on a bad model or
    /// state: mismatches and failures come back as `unconverged`/`unbounded` with a note.
    pub fn analyze<M: Model + ?Sized>(&mut self, model: &M, y0: &[f64]) -> PointReport {
        self.analyze_with(model, y0, &mut |_| {})
    }

    /// [`Analyzer::analyze`], handing `handover` the state the next point of a continuation
    /// starts from ([`PointReport::handover`], by [`AnalysisSettings::handover`]) as soon as
    /// it is known, as [`Handover::Final`], exactly once, from this thread, before this
    /// returns: once the record is judged, before the Lyapunov run, where the transient cannot
    /// be retried, and once λ has decided where it may be (no period after an aperiodic
    /// settling). Before that a [`Handover::Provisional`] state may come: the first record's
    /// end of a point that may be retried ([`HandoverRule::Final`]), or the first transient's
    /// end as soon as it has settled ([`HandoverRule::TransientEnd`]). So a chain can start
    /// its next point while this one finishes.
    pub fn analyze_with<M: Model + ?Sized>(
        &mut self,
        model: &M,
        y0: &[f64],
        handover: &mut dyn FnMut(Handover<'_>),
    ) -> PointReport {
        let mut given = false;
        let mut report = self.analysis(model, y0, &mut |h: Handover<'_>| {
            given |= matches!(h, Handover::Final(_));
            handover(h)
        });
        if report.handover.is_none() {
            report.handover = report.usable_final_state();
        }
        if !given {
            handover(Handover::Final(report.handover.as_deref()));
        }
        report
    }

    /// The pipeline of [`Analyzer::analyze_with`], driven by integrating at once what the
    /// point's [`Pipeline`] asks for; `handover` gets at most one final state, and the caller
    /// hands over the final state if it did not.
    fn analysis<M: Model + ?Sized>(
        &mut self,
        model: &M,
        y0: &[f64],
        handover: &mut dyn FnMut(Handover<'_>),
    ) -> PointReport {
        let mut report = PointReport::starting(self.dim, y0);
        if model.dim() != self.dim || model.n_events() != self.n_events || y0.len() != self.dim {
            report.note = Some(format!(
                "analyzer built for dimension {} with {} events; model has {} with {}, state has {}",
                self.dim,
                self.n_events,
                model.dim(),
                model.n_events(),
                y0.len()
            ));
            return report;
        }
        if y0.iter().any(|v| !v.is_finite()) {
            report.regime = Regime::Unbounded;
            report.note = Some("initial state is not finite".into());
            return report;
        }
        let Some(mut strobe) = section(&self.settings, model.forcing_period(), &mut report) else {
            return report;
        };
        self.stepper.reset(0.0, y0);
        let settings = self.settings;
        let post = Evidence::new(&settings, self.dim, self.rel, self.abs);
        let pipeline = &mut self.pipeline;
        let mut next = pipeline.start(&mut report, model.forcing_period().is_some());
        loop {
            next = match next {
                Next::Block => {
                    let block = settings.transient_block as usize;
                    let reason =
                        strobe.run(&mut self.stepper, model, block, &mut pipeline.current, None);
                    let (y, t) = (self.stepper.y(), self.stepper.t());
                    pipeline
                        .block_done(&post, &mut report, reason, y, t, handover)
                        .unwrap_or_else(|f| {
                            pipeline.fail(&mut report, f, y);
                            Next::Done
                        })
                }
                Next::Record => {
                    let component = model.mesh().map_or(0, |m| m.displacement);
                    let fits = self
                        .series
                        .as_ref()
                        .is_some_and(|ts| ts.components() == [component]);
                    if !fits {
                        match TimeSeries::new(
                            self.dim,
                            settings.samples_per_period as usize,
                            &[component],
                            &[],
                        ) {
                            Ok(ts) => self.series = Some(ts),
                            Err(e) => {
                                let f = Failure::Unconverged(format!("time series: {e}"));
                                pipeline.fail(&mut report, f, self.stepper.y());
                                break;
                            }
                        }
                    }
                    let series = self.series.as_mut().expect("built above");
                    series.clear();
                    let reason = strobe.run(
                        &mut self.stepper,
                        model,
                        settings.record_periods as usize,
                        &mut pipeline.record,
                        Some(series),
                    );
                    let (y, t) = (self.stepper.y(), self.stepper.t());
                    pipeline
                        .record_done(
                            &post,
                            model,
                            &mut report,
                            reason,
                            series.column(0),
                            y,
                            t,
                            &mut self.spectrum,
                            &mut self.peaks,
                            self.shooting.as_mut(),
                            &mut self.exponents,
                            handover,
                        )
                        .unwrap_or_else(|f| {
                            pipeline.fail(&mut report, f, y);
                            Next::Done
                        })
                }
                // (The runs exist whenever the pipeline asks for them: a Lyapunov run only
                // with λ on, a longer one only with `lyapunov_extend` > 1; without one the
                // point is decided without λ.)
                Next::Lyapunov => match self.lyapunov.as_mut() {
                    Some(l) => {
                        let result = l.run(model, self.stepper.t(), self.stepper.y());
                        pipeline.add_stats(l.stats());
                        let result = result.map(|()| (l.exponents(), l.errors()));
                        pipeline.lyapunov_done(&post, &mut report, result, handover)
                    }
                    None => pipeline.long_done(&post, &mut report, None, handover),
                },
                Next::LongLyapunov => match (self.lyapunov.as_ref(), self.lyapunov_long.as_mut()) {
                    (Some(l), Some(long)) => {
                        // On from where the short run ended.
                        self.long_start.clear();
                        self.long_start.extend_from_slice(l.final_state());
                        let r = long.run(model, l.final_time(), &self.long_start[..self.dim]);
                        pipeline.add_stats(long.stats());
                        let result = r.ok().map(|()| (long.exponents(), long.errors()));
                        pipeline.long_done(&post, &mut report, result, handover)
                    }
                    _ => pipeline.long_done(&post, &mut report, None, handover),
                },
                Next::Done => break,
            };
        }
        report.stats = self.stepper.stats();
        report.stats += pipeline.side_stats();
        report
    }
}

/// What a continuation's next point starts from once a point's record is judged
/// ([`PointReport::handover`], by [`AnalysisSettings::handover`]): its usable final state, or
/// the state at the end of its last transient if finite. (A point that failed hands over its
/// usable final state under either rule, `None` after a blow-up.)
pub(crate) fn handover_state(
    settings: &AnalysisSettings,
    report: &PointReport,
    transient_end: &[f64],
) -> Option<Vec<f64>> {
    match settings.handover {
        HandoverRule::Final => report.usable_final_state(),
        HandoverRule::TransientEnd => (report.regime != Regime::Unbounded
            && transient_end.iter().all(|x| x.is_finite()))
        .then(|| transient_end.to_vec()),
    }
}

/// The orbit check's shooting scratch for models of this shape (`None` where the settings turn
/// the check off, or shooting cannot take the shape: then no orbit is checked).
pub(crate) fn orbit_shooting(
    settings: &AnalysisSettings,
    dim: usize,
    n_events: usize,
) -> Option<Shooting> {
    (settings.orbit_check != OrbitCheck::Off)
        .then(|| Shooting::new(&OrbitSettings::default(), dim, n_events).ok())
        .flatten()
}

/// The orbit check of a judged record (see [`OrbitCheck`]): its orbit refined where the
/// settings ask for it and the record is settled with a period, of a forced model. One copy,
/// for [`Analyzer`] and the batched analysis.
pub(crate) fn record_orbit<M: Model + ?Sized>(
    settings: &AnalysisSettings,
    shooting: Option<&mut Shooting>,
    model: &M,
    report: &PointReport,
) -> Option<RecordOrbit> {
    let wanted = settings.orbit_check != OrbitCheck::Off
        && report.settled
        && report.period.is_some()
        && model.forcing_period().is_some();
    if !wanted {
        return None;
    }
    RecordOrbit::check(shooting?, model, report)
}

/// λ (and the spectrum, for more than one exponent) from the orbit's multipliers into `report`
/// where [`OrbitCheck::Exponents`] asks for it and the orbit confirms the record; whether it
/// did (then the Benettin run is skipped). `scratch` holds the exponents.
pub(crate) fn exponents_from_orbit(
    settings: &AnalysisSettings,
    orbit: Option<&RecordOrbit>,
    report: &mut PointReport,
    scratch: &mut Vec<f64>,
) -> bool {
    let k = settings.lyapunov_exponents;
    let wanted = settings.orbit_check == OrbitCheck::Exponents && settings.lyapunov && k > 0;
    let Some(orbit) = orbit.filter(|_| wanted) else {
        return false;
    };
    if !orbit.exponents(k, scratch) {
        return false;
    }
    report.lyapunov_max = scratch[0];
    report.lyapunov_error = 0.0;
    if k > 1 {
        report.lyapunov_spectrum = Some(scratch.clone());
    }
    true
}

/// After the label: the orbit check into the report (a periodic one gets its
/// `floquet_max`, `orbit_residual`, revised period or note), and the report marked checked
/// wherever the check is on.
pub(crate) fn apply_orbit(
    settings: &AnalysisSettings,
    orbit: Option<RecordOrbit>,
    report: &mut PointReport,
) {
    match orbit {
        Some(o) => o.apply(report),
        None => report.orbit_checked = settings.orbit_check != OrbitCheck::Off,
    }
}

/// The label of an unforced model. Its samples every `unforced_interval` are no Poincaré
/// section: a limit cycle walks along itself and looks quasi-periodic, an equilibrium repeats
/// and looks like period 1. Chaos (λ above its band) and blow-up are still what they are; any
/// other label becomes `unconverged` with a note saying what is missing and what was measured.
pub(crate) fn unforced_label(report: &mut PointReport) {
    if matches!(report.regime, Regime::Periodic | Regime::QuasiPeriodic) {
        report.note = Some(format!(
            "unforced model: samples every {} τ are no Poincaré section, so periodic and \
             quasi-periodic motion are not told apart (they looked {}; λ_max = {:.4e} ± {:.1e}); \
             a forcing period is needed for a label",
            report.section_period,
            match report.period {
                Some(p) => format!("periodic with period {p}"),
                None => report.regime.as_str().to_string(),
            },
            report.lyapunov_max,
            report.lyapunov_error
        ));
        report.regime = Regime::Unconverged;
        report.period = None;
    }
}

/// The judgements of the analysis that do not integrate: whether two transient blocks agree,
/// what a record shows, and the label. One copy, used by [`Analyzer`] and by the batched
/// analysis ([`crate::batch`]), so both decide alike.
pub(crate) struct Evidence<'a> {
    pub(crate) settings: &'a AnalysisSettings,
    pub(crate) dim: usize,
    pub(crate) rel: f64,
    pub(crate) abs: f64,
}

impl<'a> Evidence<'a> {
    pub(crate) fn new(settings: &'a AnalysisSettings, dim: usize, rel: f64, abs: f64) -> Self {
        Evidence {
            settings,
            dim,
            rel,
            abs,
        }
    }

    /// Whether the transient of a point whose record `report` has just been judged may still be
    /// retried ([`Evidence::retries`], once λ is known): it settled by the aperiodic test, shows
    /// no period, and the budget has room for another record. `used`: transient periods so
    /// far; `periodic_only`: whether this is the retry already.
    pub(crate) fn may_retry(&self, report: &PointReport, used: u32, periodic_only: bool) -> bool {
        let s = self.settings;
        !periodic_only
            && report.settled
            && report.period.is_none()
            && used + s.record_periods + 2 * s.transient_block <= s.max_transient_periods
    }

    /// Whether the transient is retried, now that λ is known: it may be
    /// ([`Evidence::may_retry`]) and λ < −band (contracting, yet not repeating: the aperiodic
    /// agreement test stopped a slow transient too early).
    pub(crate) fn retries(&self, report: &PointReport, used: u32, periodic_only: bool) -> bool {
        self.may_retry(report, used, periodic_only) && report.lyapunov_max < -self.band(report)
    }

    /// Half-width of the zero band of λ of `report` ([`AnalysisSettings::zero_band`]).
    pub(crate) fn band(&self, report: &PointReport) -> f64 {
        self.settings
            .zero_band(report.lyapunov_error, report.section_period)
    }

    /// Whether the transient blocks `previous` and `current` agree (see the module doc); with
    /// `periodic_only` only by repeating. `joint` is scratch.
    pub(crate) fn blocks_agree(
        &self,
        previous: &[f64],
        current: &[f64],
        joint: &mut Vec<f64>,
        periodic_only: bool,
    ) -> bool {
        let dim = self.dim;
        let p_max = self.settings.p_max as usize;
        joint.clear();
        joint.extend_from_slice(previous);
        joint.extend_from_slice(current);
        let tol = tolerance(joint, dim, self.rel, self.abs);
        let p_prev = detect_period(previous, dim, p_max, tol);
        let p_cur = detect_period(current, dim, p_max, tol);
        match (p_prev, p_cur) {
            (Some(a), Some(b)) if a == b => {
                let block = current.len() / dim;
                let lag = a * (block / a);
                repeat_error(joint, dim, lag) <= tol
            }
            (None, None) if !periodic_only => {
                let stats = |pts: &[f64], c| block_stats(pts, dim, c);
                let scale = (0..dim)
                    .map(|c| stats(previous, c).1.max(stats(current, c).1))
                    .fold(0.0, f64::max);
                let limit = self.settings.stat_tolerance * scale;
                (0..dim).all(|c| {
                    let (m0, s0) = stats(previous, c);
                    let (m1, s1) = stats(current, c);
                    (m0 - m1).abs() <= limit && (s0 - s1).abs() <= limit
                })
            }
            _ => false,
        }
    }

    /// (c) period, (e) spectrum, (f) contact and ranges of a finished record: the Poincaré
    /// points `record`, the dense mesh displacement `xn`, the state `state` at time `t` at its
    /// end.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn finish_record<M: Model + ?Sized>(
        &self,
        model: &M,
        record: &[f64],
        xn: &[f64],
        state: &[f64],
        t: f64,
        spectrum: &mut Spectrum,
        peaks: &mut Vec<SpectralPeak>,
        report: &mut PointReport,
    ) -> Result<(), Failure> {
        let s = self.settings;
        let dim = self.dim;
        check_stretch(StopReason::Reached, xn, &[], s.bound, t)?;
        report.poincare.clear();
        report.poincare.extend_from_slice(record);
        report.final_state = state.to_vec();

        let tol = tolerance(record, dim, self.rel, self.abs);
        report.period = detect_period(record, dim, s.p_max as usize, tol).map(|p| p as u32);

        match spectrum.peaks(
            xn,
            s.samples_per_period as f64,
            s.spectrum_peaks,
            s.spectrum_floor,
            peaks,
        ) {
            Ok(()) => report.spectral_peaks = peaks.clone(),
            Err(e) => return Err(Failure::Unconverged(format!("spectrum: {e}"))),
        }
        report.contact = model
            .mesh()
            .and_then(|m| contact_shares(xn, m.half_backlash));
        report.xn_min = xn.iter().copied().fold(f64::INFINITY, f64::min);
        report.xn_max = xn.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        report.xn_rms = (xn.iter().map(|v| v * v).sum::<f64>() / xn.len() as f64).sqrt();
        Ok(())
    }

    /// The label from the evidence (rule in the module doc).
    pub(crate) fn label(&self, report: &mut PointReport, lyapunov_note: Option<String>) {
        let s = &self.settings;
        if !report.settled {
            report.regime = Regime::Unconverged;
            report.note = Some(format!(
                "transient did not settle within {} periods",
                report.transient_periods
            ));
            return;
        }
        let lambda = report.lyapunov_max;
        let band = self.band(report);
        let known = lambda.is_finite() && report.lyapunov_error.is_finite();
        if known {
            report.lyapunov_band = band;
        }
        match (report.period, known) {
            (Some(p), true) if lambda > band => {
                report.regime = Regime::Unconverged;
                report.note = Some(format!(
                    "evidence disagrees: period {p} but λ_max = {lambda:.4e} > {band:.1e}"
                ));
            }
            (Some(_), _) => {
                report.regime = Regime::Periodic;
                report.note = lyapunov_note;
            }
            (None, false) => {
                report.regime = Regime::Unconverged;
                report.note = Some(lyapunov_note.unwrap_or_else(|| {
                    "no period and no Lyapunov exponent: chaos and quasi-periodicity not told apart"
                        .into()
                }));
            }
            (None, true) if lambda > band => report.regime = Regime::Chaotic,
            (None, true) if lambda >= -band => report.regime = Regime::QuasiPeriodic,
            (None, true) => {
                report.regime = Regime::Unconverged;
                report.note = Some(format!(
                    "evidence disagrees: no period ≤ {} but λ_max = {lambda:.4e} < −{band:.1e}",
                    s.p_max
                ));
            }
        }
    }
}
