//! The phases of one point's analysis, decided in one place for both drivers: the scalar
//! [`crate::classify::Analyzer`] (one point, integrated at once) and the batched
//! [`crate::batch::LaneAnalyzer`] (many points in SIMD lanes, each integrated when its batch
//! runs).
//!
//! A [`Pipeline`] is the analysis of one point as a state machine. A driver integrates what
//! the pipeline asks for ([`Next`]: a transient block, the record, the short or the long
//! Lyapunov run) and tells it how that ended; the pipeline judges the result (through
//! [`Evidence`]) and says what comes next, until [`Next::Done`]. So the order of the phases,
//! the bookkeeping between them (transient periods used, the retried transient, the hand-over
//! of a continuation's state, the orbit check, the label) and every decision exist once, and
//! the two drivers differ only in how they integrate. The pipeline owns the point's buffers
//! (transient blocks, record, the transient's end), allocated once and reused.

use crate::classify::{
    apply_orbit, check_stretch, exponents_from_orbit, handover_state, record_orbit, unforced_label,
    AnalysisSettings, Evidence, Failure, Handover, HandoverRule,
};
use crate::integrate::{Stats, StopReason};
use crate::lyapunov::LyapunovError;
use crate::model::Model;
use crate::orbit::{RecordOrbit, Shooting};
use crate::report::{PointReport, Regime, SpectralPeak};
use crate::section::Strobe;
use crate::spectrum::Spectrum;

/// What a driver integrates next for a [`Pipeline`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Next {
    /// A transient block of `transient_block` section periods, from the current state; its
    /// section points into [`Pipeline::current`], then [`Pipeline::block_done`].
    Block,
    /// The record of `record_periods` periods, on from the transient's end; its section
    /// points into [`Pipeline::record`] (and the dense `x_n` series), then
    /// [`Pipeline::record_done`].
    Record,
    /// The Lyapunov run from the record's end, then [`Pipeline::lyapunov_done`].
    Lyapunov,
    /// Its longer repeat (`lyapunov_extend`), on from where the short run ended, then
    /// [`Pipeline::long_done`].
    LongLyapunov,
    /// The report is complete (label, or the failure's regime and note); the driver adds the
    /// integration counters.
    Done,
}

/// The analysis of one point as a state machine (module doc), with its buffers.
pub(crate) struct Pipeline {
    /// Transient periods integrated so far (including a first record before a retry).
    used: u32,
    /// The retried transient: it ends only on a repeating sequence.
    periodic_only: bool,
    /// Whether the model is forced (an unforced one gets [`unforced_label`]).
    forced: bool,
    /// Counters of the orbit check and of the Lyapunov runs the driver reports
    /// ([`Pipeline::add_stats`]); the driver adds those of its main integration.
    side_stats: Stats,
    /// The previous and the current transient block's section points (the driver fills
    /// `current`), and scratch for both.
    previous: Vec<f64>,
    pub(crate) current: Vec<f64>,
    joint: Vec<f64>,
    /// The record's section points.
    pub(crate) record: Vec<f64>,
    /// The state at the end of the last transient (`PointReport::handover` under
    /// [`HandoverRule::TransientEnd`]).
    transient_end: Vec<f64>,
    /// The orbit check of the record, written into the report after the label.
    orbit: Option<RecordOrbit>,
}

impl Pipeline {
    /// Buffers for points of dimension `dim` analysed with `settings`.
    pub(crate) fn new(settings: &AnalysisSettings, dim: usize) -> Self {
        let block = settings.transient_block as usize * dim;
        Pipeline {
            used: 0,
            periodic_only: false,
            forced: true,
            side_stats: Stats::default(),
            previous: Vec::with_capacity(block),
            current: Vec::with_capacity(block),
            joint: Vec::with_capacity(2 * block),
            record: Vec::with_capacity(settings.record_periods as usize * dim),
            transient_end: Vec::with_capacity(dim),
            orbit: None,
        }
    }

    /// A new point (its report just made by [`PointReport::starting`]): the transient's first
    /// block comes first.
    pub(crate) fn start(&mut self, report: &mut PointReport, forced: bool) -> Next {
        self.used = 0;
        self.periodic_only = false;
        self.forced = forced;
        self.side_stats = Stats::default();
        self.orbit = None;
        self.begin_transient(report)
    }

    /// Counters of an integration outside the main one (a Lyapunov run), for the report.
    pub(crate) fn add_stats(&mut self, stats: Stats) {
        self.side_stats += stats;
    }

    /// The orbit check's and the Lyapunov runs' counters so far: the report's counters are the
    /// main integration's plus these.
    pub(crate) fn side_stats(&self) -> Stats {
        self.side_stats
    }

    fn begin_transient(&mut self, report: &mut PointReport) -> Next {
        report.settled = false;
        self.previous.clear();
        self.current.clear();
        Next::Block
    }

    /// A transient block ended with `reason` at time `t` in state `y`: the next block, or the
    /// record once two successive blocks agree or the budget is spent. Under
    /// [`HandoverRule::TransientEnd`] the transient's end is handed over provisionally then
    /// (the first transient only).
    pub(crate) fn block_done(
        &mut self,
        post: &Evidence<'_>,
        report: &mut PointReport,
        reason: StopReason,
        y: &[f64],
        t: f64,
        handover: &mut dyn FnMut(Handover<'_>),
    ) -> Result<Next, Failure> {
        let s = post.settings;
        self.used += s.transient_block;
        report.transient_periods = self.used;
        check_stretch(reason, &self.current, y, s.bound, t)?;
        let settled = !self.previous.is_empty()
            && post.blocks_agree(
                &self.previous,
                &self.current,
                &mut self.joint,
                self.periodic_only,
            );
        if settled || self.used + s.transient_block > s.max_transient_periods {
            report.settled = settled;
            self.transient_end.clear();
            self.transient_end.extend_from_slice(y);
            if s.handover == HandoverRule::TransientEnd && !self.periodic_only {
                handover(Handover::Provisional(&self.transient_end));
            }
            self.record.clear();
            return Ok(Next::Record);
        }
        std::mem::swap(&mut self.previous, &mut self.current);
        self.current.clear();
        Ok(Next::Block)
    }

    /// The record ended with `reason` at time `t` in state `y`, `xn` its dense mesh
    /// displacement: judged, the hand-over (final, unless the transient may still be retried),
    /// the orbit check, then the Lyapunov run unless the orbit's multipliers gave λ or λ is
    /// off.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn record_done<M: Model + ?Sized>(
        &mut self,
        post: &Evidence<'_>,
        model: &M,
        report: &mut PointReport,
        reason: StopReason,
        xn: &[f64],
        y: &[f64],
        t: f64,
        spectrum: &mut Spectrum,
        peaks: &mut Vec<SpectralPeak>,
        shooting: Option<&mut Shooting>,
        exponents: &mut Vec<f64>,
        handover: &mut dyn FnMut(Handover<'_>),
    ) -> Result<Next, Failure> {
        let s = post.settings;
        check_stretch(reason, &self.record, y, s.bound, t)?;
        post.finish_record(model, &self.record, xn, y, t, spectrum, peaks, report)?;
        // Unless the transient may still be retried (which only λ decides), the state the next
        // point starts from is final: hand it over, so the next point can start while this one
        // measures λ. Most points that may be retried are not (chaos, tori): the next point may
        // start from their state already, provisionally, at the risk of being redone.
        if !post.may_retry(report, self.used, self.periodic_only) {
            report.handover = handover_state(s, report, &self.transient_end);
            handover(Handover::Final(report.handover.as_deref()));
        } else if s.handover == HandoverRule::Final {
            handover(Handover::Provisional(&report.final_state));
        }
        self.orbit = record_orbit(s, shooting, model, report);
        if let Some(o) = &self.orbit {
            self.side_stats += o.stats();
        }
        let from_orbit = exponents_from_orbit(s, self.orbit.as_ref(), report, exponents);
        if from_orbit || !s.lyapunov {
            return Ok(self.decide(post, report, None, handover));
        }
        Ok(Next::Lyapunov)
    }

    /// The short Lyapunov run ended: `Ok((exponents, errors))`, or its error. Inconclusive (no
    /// period, λ inside its band), the longer run follows.
    pub(crate) fn lyapunov_done(
        &mut self,
        post: &Evidence<'_>,
        report: &mut PointReport,
        result: Result<(&[f64], &[f64]), LyapunovError>,
        handover: &mut dyn FnMut(Handover<'_>),
    ) -> Next {
        match result {
            Ok((exponents, errors)) => {
                set_exponents(report, exponents, errors);
                let long = post.settings.lyapunov_extend > 1;
                if long && report.period.is_none() && report.lyapunov_max.abs() <= post.band(report)
                {
                    return Next::LongLyapunov;
                }
                self.decide(post, report, None, handover)
            }
            Err(e @ LyapunovError::Unbounded { .. })
            | Err(
                e @ LyapunovError::Integration {
                    reason: StopReason::NonFinite,
                    ..
                },
            ) => {
                report.regime = Regime::Unbounded;
                report.note = Some(format!("during the Lyapunov run: {e}"));
                Next::Done
            }
            Err(e) => self.decide(
                post,
                report,
                Some(format!("no Lyapunov exponent: {e}")),
                handover,
            ),
        }
    }

    /// The longer Lyapunov run ended: its estimate replaces the short one's where it succeeded.
    pub(crate) fn long_done(
        &mut self,
        post: &Evidence<'_>,
        report: &mut PointReport,
        result: Option<(&[f64], &[f64])>,
        handover: &mut dyn FnMut(Handover<'_>),
    ) -> Next {
        if let Some((exponents, errors)) = result {
            set_exponents(report, exponents, errors);
        }
        self.decide(post, report, None, handover)
    }

    /// A transient block or the record failed: the point ends `unbounded` or `unconverged` in
    /// state `y`.
    pub(crate) fn fail(&self, report: &mut PointReport, failure: Failure, y: &[f64]) {
        let (regime, note) = match failure {
            Failure::Unbounded(n) => (Regime::Unbounded, n),
            Failure::Unconverged(n) => (Regime::Unconverged, n),
        };
        report.regime = regime;
        report.note = Some(note);
        report.final_state = y.to_vec();
    }

    /// After the evidence is in: retry a contracting but not repeating transient (on from the
    /// record's end), or hand over what is not handed yet and label.
    fn decide(
        &mut self,
        post: &Evidence<'_>,
        report: &mut PointReport,
        lyapunov_note: Option<String>,
        handover: &mut dyn FnMut(Handover<'_>),
    ) -> Next {
        let s = post.settings;
        if post.retries(report, self.used, self.periodic_only) {
            self.used += s.record_periods;
            self.periodic_only = true;
            report.lyapunov_max = f64::NAN;
            report.lyapunov_error = f64::NAN;
            report.lyapunov_spectrum = None;
            return self.begin_transient(report);
        }
        if report.handover.is_none() {
            // Not retried: the state is final now.
            report.handover = handover_state(s, report, &self.transient_end);
            handover(Handover::Final(report.handover.as_deref()));
        }
        post.label(report, lyapunov_note);
        if !self.forced {
            unforced_label(report);
        }
        apply_orbit(s, self.orbit.take(), report);
        Next::Done
    }
}

/// The stroboscopic section of a new point whose model has forcing period `forcing` (`None`:
/// unforced, sampled every `unforced_interval`): its period into the report, or `None` with a
/// note there where no section can have that period.
pub(crate) fn section(
    settings: &AnalysisSettings,
    forcing: Option<f64>,
    report: &mut PointReport,
) -> Option<Strobe> {
    let period = forcing.unwrap_or(settings.unforced_interval);
    report.section_period = period;
    Strobe::new(0.0, period)
        .map_err(|e| report.note = Some(format!("bad section period: {e}")))
        .ok()
}

/// A Lyapunov run's exponents and errors into the report (the spectrum where there are more).
fn set_exponents(report: &mut PointReport, exponents: &[f64], errors: &[f64]) {
    report.lyapunov_max = exponents[0];
    report.lyapunov_error = errors[0];
    if exponents.len() > 1 {
        report.lyapunov_spectrum = Some(exponents.to_vec());
    }
}

#[cfg(test)]
mod tests {
    //! The state machine alone, fed made-up section points and Lyapunov results (no
    //! integration), so each request and hand-over it makes is checked against the rule in
    //! `classify`'s module doc. The drivers are tested against each other in `tests/batch.rs`
    //! and against reference systems in `tests/analysis.rs`.
    use super::*;
    use crate::classify::OrbitCheck;
    use crate::model::reference::Duffing;

    const BLOCK: u32 = 6;
    const RECORD: u32 = 12;
    const SAMPLES: u32 = 4;

    struct Fixture {
        settings: AnalysisSettings,
        model: Duffing,
        spectrum: Spectrum,
        peaks: Vec<SpectralPeak>,
        exponents: Vec<f64>,
        pipeline: Pipeline,
        report: PointReport,
        /// The hand-overs so far: `(provisional, state)`.
        handed: Vec<(bool, Option<Vec<f64>>)>,
    }

    impl Fixture {
        fn new(handover: HandoverRule) -> Self {
            let settings = AnalysisSettings {
                transient_block: BLOCK,
                max_transient_periods: 60,
                record_periods: RECORD,
                p_max: 2,
                samples_per_period: SAMPLES,
                orbit_check: OrbitCheck::Off,
                handover,
                ..AnalysisSettings::default()
            };
            Fixture {
                settings,
                model: Duffing::jordan_smith(0.3),
                spectrum: Spectrum::new((RECORD * SAMPLES) as usize).unwrap(),
                peaks: Vec::new(),
                exponents: Vec::new(),
                pipeline: Pipeline::new(&settings, 2),
                report: PointReport::starting(2, &[0.0, 0.0]),
                handed: Vec::new(),
            }
        }

        /// `n` section points cycling through `values` (component 0; component 1 is zero).
        fn points(values: &[f64], n: u32) -> Vec<f64> {
            (0..n as usize)
                .flat_map(|k| [values[k % values.len()], 0.0])
                .collect()
        }

        fn block(&mut self, values: &[f64], reason: StopReason) -> Result<Next, Failure> {
            let settings = self.settings;
            let post = Evidence::new(&settings, 2, 1e-6, 1e-6);
            self.pipeline.current = Self::points(values, BLOCK);
            let y = [values[0], 0.0];
            let mut log = logger(&mut self.handed);
            self.pipeline
                .block_done(&post, &mut self.report, reason, &y, 1.0, &mut log)
        }

        fn record(&mut self, values: &[f64]) -> Next {
            let settings = self.settings;
            let post = Evidence::new(&settings, 2, 1e-6, 1e-6);
            self.pipeline.record = Self::points(values, RECORD);
            let xn: Vec<f64> = (0..RECORD * SAMPLES).map(|k| (k as f64).sin()).collect();
            let y = [values[0], 0.0];
            let mut log = logger(&mut self.handed);
            let next = self.pipeline.record_done(
                &post,
                &self.model,
                &mut self.report,
                StopReason::Reached,
                &xn,
                &y,
                2.0,
                &mut self.spectrum,
                &mut self.peaks,
                None,
                &mut self.exponents,
                &mut log,
            );
            next.unwrap_or_else(|_| panic!("the record fails"))
        }

        fn lyapunov(&mut self, lambda: f64, long: bool) -> Next {
            let settings = self.settings;
            let post = Evidence::new(&settings, 2, 1e-6, 1e-6);
            let mut cb = logger(&mut self.handed);
            let estimate = (&[lambda][..], &[0.01][..]);
            if long {
                self.pipeline
                    .long_done(&post, &mut self.report, Some(estimate), &mut cb)
            } else {
                self.pipeline
                    .lyapunov_done(&post, &mut self.report, Ok(estimate), &mut cb)
            }
        }
    }

    /// A hand-over callback that logs each call: `(provisional, state)`.
    fn logger(handed: &mut Vec<(bool, Option<Vec<f64>>)>) -> impl FnMut(Handover<'_>) + '_ {
        move |h| {
            handed.push(match h {
                Handover::Provisional(s) => (true, Some(s.to_vec())),
                Handover::Final(s) => (false, s.map(<[f64]>::to_vec)),
            })
        }
    }

    #[test]
    fn a_repeating_sequence_settles_after_two_blocks_and_hands_over_once_its_record_is_judged() {
        let mut f = Fixture::new(HandoverRule::Final);
        assert_eq!(f.pipeline.start(&mut f.report, true), Next::Block);
        // At least two blocks, then the record once they agree.
        assert_eq!(f.block(&[1.0], StopReason::Reached).ok(), Some(Next::Block));
        assert_eq!(
            f.block(&[1.0], StopReason::Reached).ok(),
            Some(Next::Record)
        );
        assert!(f.report.settled && f.handed.is_empty());
        // Period 1 cannot be retried: the final state goes at once, before λ.
        assert_eq!(f.record(&[1.0]), Next::Lyapunov);
        assert_eq!(f.handed, vec![(false, Some(vec![1.0, 0.0]))]);
        assert_eq!(f.lyapunov(-0.5, false), Next::Done);
        assert_eq!(f.handed.len(), 1, "exactly one final hand-over");
        assert_eq!(
            (f.report.regime, f.report.period),
            (Regime::Periodic, Some(1))
        );
        assert_eq!(f.report.transient_periods, 2 * BLOCK);
    }

    #[test]
    fn a_contracting_record_without_a_period_retries_the_transient_until_it_repeats() {
        let mut f = Fixture::new(HandoverRule::Final);
        f.pipeline.start(&mut f.report, true);
        // Period 3 > p_max: the blocks agree by their statistics only.
        let three = [0.0, 1.0, 2.0];
        assert_eq!(f.block(&three, StopReason::Reached).ok(), Some(Next::Block));
        assert_eq!(
            f.block(&three, StopReason::Reached).ok(),
            Some(Next::Record)
        );
        // No period, budget left: the state may still change, so only provisionally.
        assert_eq!(f.record(&three), Next::Lyapunov);
        assert_eq!(f.handed, vec![(true, Some(vec![0.0, 0.0]))]);
        // λ well below its band: contracting, not repeating, so the transient goes on.
        assert_eq!(f.lyapunov(-1.0, false), Next::Block);
        assert!(f.report.lyapunov_max.is_nan() && !f.report.settled);
        // Now only a repeating sequence ends it: equal statistics no longer do.
        assert_eq!(f.block(&three, StopReason::Reached).ok(), Some(Next::Block));
        assert_eq!(f.block(&three, StopReason::Reached).ok(), Some(Next::Block));
        assert_eq!(f.block(&[4.0], StopReason::Reached).ok(), Some(Next::Block));
        assert_eq!(
            f.block(&[4.0], StopReason::Reached).ok(),
            Some(Next::Record)
        );
        assert_eq!(f.record(&[4.0]), Next::Lyapunov);
        assert_eq!(f.handed[1], (false, Some(vec![4.0, 0.0])));
        assert_eq!(f.lyapunov(-1.0, false), Next::Done);
        assert_eq!(
            (f.report.regime, f.report.period),
            (Regime::Periodic, Some(1))
        );
        // Two blocks, the first record, four blocks.
        assert_eq!(f.report.transient_periods, 6 * BLOCK + RECORD);
    }

    #[test]
    fn lambda_inside_its_band_without_a_period_asks_for_the_longer_run() {
        let mut f = Fixture::new(HandoverRule::Final);
        f.pipeline.start(&mut f.report, true);
        let three = [0.0, 1.0, 2.0];
        f.block(&three, StopReason::Reached).ok();
        f.block(&three, StopReason::Reached).ok();
        assert_eq!(f.record(&three), Next::Lyapunov);
        // |λ| ≤ band (3 · 0.01): inconclusive, measured longer; that estimate decides.
        assert_eq!(f.lyapunov(0.001, false), Next::LongLyapunov);
        assert_eq!(f.lyapunov(0.5, true), Next::Done);
        assert_eq!(f.report.regime, Regime::Chaotic);
        assert_eq!(f.report.lyapunov_max, 0.5);
        // The provisional state became final at the end, once.
        assert_eq!(f.handed.iter().filter(|(p, _)| !p).count(), 1);
    }

    #[test]
    fn the_transient_end_rule_hands_over_before_the_record_and_a_failure_ends_the_point() {
        let mut f = Fixture::new(HandoverRule::TransientEnd);
        f.pipeline.start(&mut f.report, true);
        f.block(&[1.0], StopReason::Reached).ok();
        assert_eq!(
            f.block(&[1.0], StopReason::Reached).ok(),
            Some(Next::Record)
        );
        assert_eq!(f.handed, vec![(true, Some(vec![1.0, 0.0]))]);

        let mut f = Fixture::new(HandoverRule::Final);
        f.pipeline.start(&mut f.report, true);
        let failed = f.block(&[1.0], StopReason::StepTooSmall);
        let Err(failure) = failed else {
            panic!("a block that stopped early is a failure")
        };
        f.pipeline.fail(&mut f.report, failure, &[1.0, 0.0]);
        assert_eq!(f.report.regime, Regime::Unconverged);
        assert!(f.handed.is_empty());
    }
}
