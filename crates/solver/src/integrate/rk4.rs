//! Classical fixed-step Runge–Kutta of order 4: the cross-check of the adaptive integrators.
//!
//! - Steps of exactly `h`; a call to `advance_to(t_end)` shortens only its last step to land on
//!   `t_end` (a last step within a relative `1e-9` of `h` is taken as is, to avoid a sliver).
//! - Dense output: the cubic Hermite interpolant of `(y0, f0)` and `(y1, f1)` at the step's ends.
//!   `f1 = f(t + h, y1)` is the next step's first stage, so it costs nothing. Its interpolation
//!   error is `O(h⁴)` uniformly in the step, the same order as the method's global error, so
//!   the dense output is 4th-order accurate.
//! - Events: as in DOP853 (see [`super::events`]): the step that crosses a surface is redone as
//!   a shortened step ending on the root, then stepping continues with `h`.
//! - `h` must be finite and positive; otherwise `advance_to` reports
//!   [`StopReason::StepTooSmall`] without stepping.

use super::events::{stage_rhs, EventLocator, StepVerdict};
use super::{wide_kernels_available, DenseOutput, Kernels, Settings, Stats, Stepper, StopReason};
use crate::model::Model;

/// Relative slack within which the last step towards `t_end` is taken at full length.
const LAND_SLACK: f64 = 1e-9;

/// The RK4 integrator: state and stage scratch.
#[derive(Debug, Clone)]
pub struct Rk4 {
    h: f64,
    max_steps: u64,
    t: f64,
    y: Vec<f64>,
    y_new: Vec<f64>,
    ytmp: Vec<f64>,
    /// `f(t, y)` at the current state (valid when `started`).
    f0: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    /// `f(t + h, y_new)`.
    f1: Vec<f64>,
    events: EventLocator,
    /// The event sides at the start of the current step (frozen for its stages).
    sides: Vec<i8>,
    /// Whether stages use the frozen sides (events are located).
    freeze: bool,
    stats: Stats,
    started: bool,
    /// Whether the step loop runs its AVX2 + FMA copy (the CPU has both).
    wide: bool,
}

/// Cubic Hermite interpolant on one step.
struct HermiteDense<'a> {
    t0: f64,
    t1: f64,
    y0: &'a [f64],
    f0: &'a [f64],
    y1: &'a [f64],
    f1: &'a [f64],
}

impl DenseOutput for HermiteDense<'_> {
    fn t_start(&self) -> f64 {
        self.t0
    }
    fn t_end(&self) -> f64 {
        self.t1
    }
    fn eval(&self, t: f64, y: &mut [f64]) {
        let h = self.t1 - self.t0;
        let s = (t - self.t0) / h;
        let s1 = 1.0 - s;
        let w_y0 = (1.0 + 2.0 * s) * s1 * s1;
        let w_f0 = s * s1 * s1 * h;
        let w_y1 = s * s * (3.0 - 2.0 * s);
        let w_f1 = -s * s * s1 * h;
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = w_y0 * self.y0[i] + w_f0 * self.f0[i] + w_y1 * self.y1[i] + w_f1 * self.f1[i];
        }
    }
    fn ends(&self) -> Option<[&[f64]; 4]> {
        Some([self.y0, self.f0, self.y1, self.f1])
    }
}

impl Rk4 {
    /// A fixed-step integrator with step `h` for `dim` components and `n_events` event
    /// functions; all scratch is allocated here. Only `max_steps` and `locate_events` are taken
    /// from `settings`.
    pub fn new(settings: &Settings, h: f64, dim: usize, n_events: usize) -> Self {
        Rk4 {
            h,
            max_steps: settings.max_steps,
            t: 0.0,
            y: vec![0.0; dim],
            y_new: vec![0.0; dim],
            ytmp: vec![0.0; dim],
            f0: vec![0.0; dim],
            k2: vec![0.0; dim],
            k3: vec![0.0; dim],
            k4: vec![0.0; dim],
            f1: vec![0.0; dim],
            events: EventLocator::new(dim, n_events, settings.locate_events)
                .with_dips(settings.grazing_events),
            sides: vec![0; n_events],
            freeze: settings.locate_events && n_events > 0,
            stats: Stats::default(),
            started: false,
            // The AVX2 copy unless `Kernels::limit` capped the copies at the baseline.
            wide: Kernels::widest() != Kernels::Baseline,
        }
    }

    /// Choose the AVX2 + FMA copy of the step loop (`true`, the default where the CPU has both)
    /// or the baseline x86-64 one; returns whether the AVX2 copy is now in use. Both give the
    /// same numbers bit for bit (as `Dop853::set_wide_kernels`).
    pub fn set_wide_kernels(&mut self, on: bool) -> bool {
        self.wide = on && wide_kernels_available();
        self.wide
    }

    /// One RK4 step of size `h` from `(t, y)` into `y_new`, and `f1 = f(t_new, y_new)`.
    /// Returns whether everything stayed finite.
    #[inline(always)]
    fn step<M: Model + ?Sized>(&mut self, model: &M, h: f64, t_new: f64) -> bool {
        let t = self.t;
        let half = 0.5 * h;
        if self.freeze && self.events.sides() != &self.sides[..] {
            // An event was committed since `f0` was evaluated on the old branch: this step
            // runs on the new one, so `f0` must too (as in DOP853, where the reused FSAL stage
            // made a variational system's tangents inconsistent after every event).
            self.sides.copy_from_slice(self.events.sides());
            stage_rhs(model, Some(&self.sides[..]), t, &self.y, &mut self.f0);
            self.stats.rhs_evals += 1;
        }
        let sides = self.freeze.then_some(&self.sides[..]);
        for i in 0..self.y.len() {
            self.ytmp[i] = self.y[i] + half * self.f0[i];
        }
        stage_rhs(model, sides, t + half, &self.ytmp, &mut self.k2);
        for i in 0..self.y.len() {
            self.ytmp[i] = self.y[i] + half * self.k2[i];
        }
        stage_rhs(model, sides, t + half, &self.ytmp, &mut self.k3);
        for i in 0..self.y.len() {
            self.ytmp[i] = self.y[i] + h * self.k3[i];
        }
        stage_rhs(model, sides, t + h, &self.ytmp, &mut self.k4);
        let w = h / 6.0;
        let mut finite = true;
        for i in 0..self.y.len() {
            let v = self.y[i] + w * (self.f0[i] + 2.0 * (self.k2[i] + self.k3[i]) + self.k4[i]);
            finite &= v.is_finite();
            self.y_new[i] = v;
        }
        stage_rhs(model, sides, t_new, &self.y_new, &mut self.f1);
        self.stats.rhs_evals += 4;
        finite && self.f1.iter().all(|v| v.is_finite())
    }
}

impl Stepper for Rk4 {
    fn reset(&mut self, t0: f64, y0: &[f64]) {
        self.t = t0;
        self.y.copy_from_slice(y0);
        self.stats = Stats::default();
        self.started = false;
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn y(&self) -> &[f64] {
        &self.y
    }

    fn stats(&self) -> Stats {
        self.stats
    }

    /// Advance to exactly `t_end`; `t_end` before the current time (or a bad `h`) is reported
    /// as [`StopReason::StepTooSmall`], a non-finite `t_end` as [`StopReason::NonFinite`].
    fn advance_to<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t_end: f64,
        observer: &mut dyn FnMut(&dyn DenseOutput),
    ) -> StopReason {
        if !t_end.is_finite() {
            return StopReason::NonFinite;
        }
        if t_end == self.t {
            return StopReason::Reached;
        }
        if t_end < self.t || !(self.h.is_finite() && self.h > 0.0) {
            return StopReason::StepTooSmall;
        }
        self.advance_chosen(model, t_end, observer)
    }
}

// In the AVX2 + FMA copy the model's fused multiply-adds are instructions, not calls.
wide_step_loop!(Rk4);

impl Rk4 {
    /// The step loop of [`Stepper::advance_to`], after its checks.
    #[inline(always)]
    fn advance<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t_end: f64,
        observer: &mut dyn FnMut(&dyn DenseOutput),
    ) -> StopReason {
        if !self.started {
            model.rhs(self.t, &self.y, &mut self.f0);
            self.stats.rhs_evals += 1;
            if !self.y.iter().chain(&self.f0).all(|v| v.is_finite()) {
                return StopReason::NonFinite;
            }
            self.events.start(model, self.t, &self.y);
            if self.freeze {
                // `f0` is on these sides (they are the state's own).
                self.sides.copy_from_slice(self.events.sides());
            }
            self.started = true;
        }
        let mut steps: u64 = 0;
        let mut redo: Option<f64> = None;
        loop {
            if steps >= self.max_steps {
                return StopReason::MaxSteps;
            }
            let remaining = t_end - self.t;
            let (h, t_new, last) = match redo {
                Some(t_root) => (t_root - self.t, t_root, t_root == t_end),
                None if remaining <= self.h * (1.0 + LAND_SLACK) => (remaining, t_end, true),
                None => (self.h, self.t + self.h, false),
            };
            let is_redo = redo.take().is_some();
            if 0.1 * h <= f64::EPSILON * self.t.abs() && !last && !is_redo {
                return StopReason::StepTooSmall;
            }
            steps += 1;
            if !self.step(model, h, t_new) {
                return StopReason::NonFinite;
            }
            if self.events.is_active() {
                let view = HermiteDense {
                    t0: self.t,
                    t1: t_new,
                    y0: &self.y,
                    f0: &self.f0,
                    y1: &self.y_new,
                    f1: &self.f1,
                };
                if let StepVerdict::Redo { t_root } = self.events.after_step(
                    model,
                    &view,
                    &self.y_new,
                    is_redo,
                    &mut self.stats.events,
                ) {
                    self.stats.rejected += 1;
                    redo = Some(t_root);
                    continue;
                }
            }
            self.stats.accepted += 1;
            observer(&HermiteDense {
                t0: self.t,
                t1: t_new,
                y0: &self.y,
                f0: &self.f0,
                y1: &self.y_new,
                f1: &self.f1,
            });
            std::mem::swap(&mut self.y, &mut self.y_new);
            std::mem::swap(&mut self.f0, &mut self.f1);
            self.t = t_new;
            if last {
                return StopReason::Reached;
            }
        }
    }
}
