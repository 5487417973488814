//! Integrators: tableau data plus one driver each, returning a stop reason and step counters.
//!
//! Every integrator implements [`Stepper`]: it owns its state `(τ, y)` and its scratch (allocated
//! once, in the constructor), and [`Stepper::advance_to`] moves it to exactly the requested time.
//! Landing on a requested time clips only the final step; the error-controlled step proposal is
//! kept for the next call, so a stroboscopic sampler does not shorten the step sequence.
//!
//! Switching surfaces ([`Model::events`]) are located by root-finding on the dense output, and the
//! step is redone to end exactly on the surface, so no step straddles a kink of the vector field.
//!
//! After every accepted step the observer passed to `advance_to` sees that step's dense output
//! ([`DenseOutput`]), which is how time series at fixed sample rates are taken without touching
//! the step sequence.

/// The two compiled copies of an integrator's step loop and the choice between them, written
/// once for RK4 and BDF (DOP853 writes out its three copies, an AVX-512 one besides, in
/// `dop853.rs`). For a type with a `wide: bool` field (true only where the CPU has AVX2 + FMA:
/// [`wide_kernels_available`], or [`Kernels::widest`] above the baseline) and an `#[inline(always)] fn advance(&mut self, model, t_end,
/// observer)`, it defines `advance_wide`, that body compiled with `#[target_feature(enable =
/// "avx2,fma")]`, and `advance_chosen`, which runs that copy where `wide` is set and the
/// baseline one elsewhere. A macro rather than a generic function: a target-feature function
/// must contain the loop itself (inlined into it) for the loop to be compiled with the
/// features, and it cannot take the loop as a closure and be sure of that. Both copies perform
/// the same operations in the same order (Rust never contracts `a·b + c`; an explicit
/// `mul_add` rounds once either way), so they give the same numbers bit for bit.
macro_rules! wide_step_loop {
    ($ty:ty) => {
        impl $ty {
            /// `advance` compiled for AVX2 + FMA (see `integrate::wide_step_loop`).
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma")]
            fn advance_wide<M: Model + ?Sized>(
                &mut self,
                model: &M,
                t_end: f64,
                observer: &mut dyn FnMut(&dyn DenseOutput),
            ) -> StopReason {
                self.advance(model, t_end, observer)
            }

            /// `advance` in the AVX2 + FMA copy where `wide` is set, else the baseline one.
            #[inline]
            fn advance_chosen<M: Model + ?Sized>(
                &mut self,
                model: &M,
                t_end: f64,
                observer: &mut dyn FnMut(&dyn DenseOutput),
            ) -> StopReason {
                #[cfg(target_arch = "x86_64")]
                if self.wide {
                    // SAFETY: `wide` is only ever true where the running CPU reports AVX2 and
                    // FMA (`wide_kernels_available()`, or `Kernels::widest()` above baseline).
                    return unsafe { self.advance_wide(model, t_end, observer) };
                }
                self.advance(model, t_end, observer)
            }
        }
    };
}

pub(crate) mod aligned;
pub mod bdf;
mod control;
pub mod dop853;
pub mod events;
pub mod lanes;
pub mod rk4;

/// Whether this CPU can run the AVX2 + FMA copies of the step loops (DOP853, RK4, BDF and the
/// lane batch's AVX2 kernels; DOP853 and the lane batch have AVX-512 copies too, [`Kernels`]).
/// Checked once per integrator, the check itself a cached CPUID read. Where it cannot, the
/// baseline copies give the same numbers, each `mul_add` a call.
pub(crate) fn wide_kernels_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

use std::sync::atomic::{AtomicU8, Ordering};

use crate::model::Model;

/// The rank of the widest copy [`Kernels::widest`] may choose (AVX-512 unless
/// [`Kernels::limit`] lowered it).
static LIMIT: AtomicU8 = AtomicU8::new(2);

/// Which compiled copy of a step loop runs (DOP853's scalar loop and the lane batch; RK4 and BDF
/// have the baseline and AVX2 copies only). All give the same numbers bit for bit; they differ
/// in the instructions the compiler may use for the arithmetic. Ordered from narrowest to widest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kernels {
    /// Plain x86-64 (SSE2) or the target's default.
    Baseline,
    /// AVX2 + FMA (256-bit registers: 4 lanes per instruction).
    Avx2,
    /// AVX-512 F/DQ/VL (512-bit registers: 8 lanes per instruction).
    Avx512,
}

impl Kernels {
    /// Whether the running CPU can execute this copy (a cached CPUID read).
    pub fn available(self) -> bool {
        match self {
            Kernels::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Kernels::Avx2 => wide_kernels_available(),
            #[cfg(target_arch = "x86_64")]
            Kernels::Avx512 => {
                Kernels::Avx2.available()
                    && std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512dq")
                    && std::arch::is_x86_feature_detected!("avx512vl")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The widest copy the running CPU can execute, at most [`Kernels::limit`]'s: what every
    /// DOP853 integrator and lane batch built from then on runs (RK4 and BDF: their AVX2 copy
    /// unless this is the baseline), and what `--lanes auto` asks for.
    pub fn widest() -> Kernels {
        Kernels::Avx512
            .usable()
            .capped(Kernels::from_rank(LIMIT.load(Ordering::Relaxed)))
    }

    /// Cap the copy [`Kernels::widest`] chooses, for the whole process, at `k` (the command's
    /// `--kernels`): for a CPU that lowers its clock under 512-bit code, where the AVX2 copy
    /// may run faster (not measured here: this machine's two 512-bit FMA units run at full
    /// clock, docs/performance.md), or to measure one copy against another. The numbers do not
    /// change. Integrators built before keep their copy; [`Dop853::set_kernels`] still chooses
    /// any copy the CPU has.
    ///
    /// [`Dop853::set_kernels`]: dop853::Dop853::set_kernels
    pub fn limit(k: Kernels) {
        LIMIT.store(k.rank(), Ordering::Relaxed);
    }

    fn rank(self) -> u8 {
        self as u8
    }

    fn from_rank(r: u8) -> Kernels {
        match r {
            0 => Kernels::Baseline,
            1 => Kernels::Avx2,
            _ => Kernels::Avx512,
        }
    }

    /// `self` (a usable copy), or `cap` (if usable, else the next narrower copy) where `self`
    /// is wider.
    fn capped(self, cap: Kernels) -> Kernels {
        self.min(cap).usable()
    }

    /// `self` if available, else the next narrower copy that is.
    pub(crate) fn usable(self) -> Kernels {
        match self {
            Kernels::Avx512 if Kernels::Avx512.available() => Kernels::Avx512,
            Kernels::Avx512 | Kernels::Avx2 if Kernels::Avx2.available() => Kernels::Avx2,
            _ => Kernels::Baseline,
        }
    }
}

/// Which integrator, with its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Dormand–Prince 8(5,3) with 7th-order dense output and PI step control (the default).
    Dop853,
    /// Classical fixed-step RK4, a cross-check; `h` is the step in τ.
    Rk4 { h: f64 },
    /// Variable-step, variable-order BDF (Gear's method) for stiff systems, orders
    /// `1..=max_order` (`max_order` is clamped to `1..=5`).
    Bdf { max_order: usize },
}

/// Settings shared by the integrators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    pub method: Method,
    /// Relative tolerance of the local error (adaptive methods).
    pub rtol: f64,
    /// Absolute tolerance of the local error (adaptive methods).
    pub atol: f64,
    /// Largest step allowed (τ units); `f64::INFINITY` for none.
    pub h_max: f64,
    /// First step; `0.0` lets the integrator choose.
    pub h_init: f64,
    /// Step budget per `advance_to` call.
    pub max_steps: u64,
    /// Locate switching events (on by default; off only to show what is lost without it).
    pub locate_events: bool,
    /// Also find a surface crossed and left again within one step (a shallow dip next to a
    /// grazing), which leaves equal signs at both ends: `events` module, "Dips". On by
    /// default: without it such a step is integrated wholly on the side it began on. It acts
    /// only on models with switching events (the SIMD lanes take none, so it never changes
    /// what they compute).
    pub grazing_events: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            method: Method::Dop853,
            rtol: 1e-10,
            atol: 1e-10,
            h_max: f64::INFINITY,
            h_init: 0.0,
            max_steps: 10_000_000,
            locate_events: true,
            grazing_events: true,
        }
    }
}

/// Counters, accumulated since the last [`Stepper::reset`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps (including steps that end on an event or a requested time).
    pub accepted: u64,
    /// Rejected steps (error too large, or redone to end on an event).
    pub rejected: u64,
    /// Right-hand side evaluations.
    pub rhs_evals: u64,
    /// Jacobian evaluations.
    pub jac_evals: u64,
    /// LU factorisations (implicit methods).
    pub lu_decomps: u64,
    /// Switching events located.
    pub events: u64,
}

impl std::ops::AddAssign for Stats {
    fn add_assign(&mut self, o: Stats) {
        self.accepted += o.accepted;
        self.rejected += o.rejected;
        self.rhs_evals += o.rhs_evals;
        self.jac_evals += o.jac_evals;
        self.lu_decomps += o.lu_decomps;
        self.events += o.events;
    }
}

/// Why `advance_to` returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The requested time was reached exactly.
    Reached,
    /// The step budget ran out first.
    MaxSteps,
    /// The step size fell below what floating point can resolve.
    StepTooSmall,
    /// The state or the right-hand side became non-finite.
    NonFinite,
}

/// The continuous extension of one accepted step, valid on `[t_start, t_end]`.
pub trait DenseOutput {
    fn t_start(&self) -> f64;
    fn t_end(&self) -> f64;
    /// The interpolated state at `t` (all components) written into `y`.
    fn eval(&self, t: f64, y: &mut [f64]);
    /// Component `c` of the interpolated state at `t`, the same number as `eval`'s `y[c]`. `y`
    /// is scratch of the full dimension; the default evaluates every component into it, an
    /// integrator may evaluate `c` alone (an orbit's range of one coordinate over a variational
    /// run, 210 components, samples one).
    fn eval_component(&self, t: f64, c: usize, y: &mut [f64]) -> f64 {
        self.eval(t, y);
        y[c]
    }
    /// The step's ends, `[y0, f(y0), y1, f(y1)]` (first `dim` components), where the
    /// integrator has them without extra work; `None` otherwise (no dip search then).
    fn ends(&self) -> Option<[&[f64]; 4]> {
        None
    }
}

/// An integrator that owns its state and scratch.
pub trait Stepper: Send {
    /// Restart from `(t0, y0)`; clears counters and forgets the step proposal.
    fn reset(&mut self, t0: f64, y0: &[f64]);
    /// Replace the state at the current time by `y` (same dimension), as after a
    /// renormalisation of tangent vectors: counters are cleared as by [`Stepper::reset`], but
    /// an integrator may keep its step-size proposal, which is still a good guess for a state
    /// on the same trajectory. The default is `reset(self.t(), y)`, which forgets it.
    fn set_state(&mut self, y: &[f64]) {
        let t = self.t();
        self.reset(t, y);
    }
    /// Replace the state at the current time by `y`, which differs from the current state only
    /// in the components `offset..`, and there is `map` applied to them: `map` is a *linear* map
    /// of a slice of `len − offset` values, in place. When the equations of those components
    /// are linear in them (and the rest of the system and the event functions do not depend on
    /// them), as for the tangent block `V` of a variational system under the renormalisation
    /// `V ← V R⁻¹`, the solution from the transformed state is the transformed solution; so an
    /// integrator that keeps a history (stored past states, differences, derivatives) may apply
    /// `map` to components `offset..` of each stored vector and continue at its current order
    /// and step size, computing exactly what it would have computed from the transformed
    /// initial state. `y` itself is passed so that the new state is taken as given (e.g. the
    /// orthonormal `Q` of a QR) rather than recomputed through `map`.
    ///
    /// Counters are cleared as by [`Stepper::set_state`]. The default is
    /// [`Stepper::set_state`]`(y)`: right for an integrator without history, and a restart for
    /// one with it.
    fn transform_tail(&mut self, y: &[f64], offset: usize, map: &mut dyn FnMut(&mut [f64])) {
        let _ = (offset, map);
        self.set_state(y);
    }
    /// Current time.
    fn t(&self) -> f64;
    /// Current state.
    fn y(&self) -> &[f64];
    /// Counters since the last reset.
    fn stats(&self) -> Stats;
    /// Advance to exactly `t_end` (> current time). `observer` is called after each accepted
    /// step with that step's dense output.
    fn advance_to<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t_end: f64,
        observer: &mut dyn FnMut(&dyn DenseOutput),
    ) -> StopReason;
}

/// A stepper of any of the methods, chosen at run time (what the analysis and the sweep hold).
pub enum AnyStepper {
    Dop853(dop853::Dop853),
    Rk4(rk4::Rk4),
    /// Boxed: the BDF stepper's scratch handles make it several times larger than the others.
    Bdf(Box<bdf::Bdf>),
}

impl AnyStepper {
    /// A stepper for systems of dimension `dim` with `n_events` event functions.
    pub fn new(settings: &Settings, dim: usize, n_events: usize) -> Self {
        match settings.method {
            Method::Dop853 => AnyStepper::Dop853(dop853::Dop853::new(settings, dim, n_events)),
            Method::Rk4 { h } => AnyStepper::Rk4(rk4::Rk4::new(settings, h, dim, n_events)),
            Method::Bdf { .. } => AnyStepper::Bdf(Box::new(bdf::Bdf::new(settings, dim, n_events))),
        }
    }
}

impl Stepper for AnyStepper {
    fn reset(&mut self, t0: f64, y0: &[f64]) {
        match self {
            AnyStepper::Dop853(s) => s.reset(t0, y0),
            AnyStepper::Rk4(s) => s.reset(t0, y0),
            AnyStepper::Bdf(s) => s.reset(t0, y0),
        }
    }
    fn set_state(&mut self, y: &[f64]) {
        match self {
            AnyStepper::Dop853(s) => s.set_state(y),
            AnyStepper::Rk4(s) => s.set_state(y),
            AnyStepper::Bdf(s) => s.set_state(y),
        }
    }
    fn transform_tail(&mut self, y: &[f64], offset: usize, map: &mut dyn FnMut(&mut [f64])) {
        match self {
            AnyStepper::Dop853(s) => s.transform_tail(y, offset, map),
            AnyStepper::Rk4(s) => s.transform_tail(y, offset, map),
            AnyStepper::Bdf(s) => s.transform_tail(y, offset, map),
        }
    }
    fn t(&self) -> f64 {
        match self {
            AnyStepper::Dop853(s) => s.t(),
            AnyStepper::Rk4(s) => s.t(),
            AnyStepper::Bdf(s) => s.t(),
        }
    }
    fn y(&self) -> &[f64] {
        match self {
            AnyStepper::Dop853(s) => s.y(),
            AnyStepper::Rk4(s) => s.y(),
            AnyStepper::Bdf(s) => s.y(),
        }
    }
    fn stats(&self) -> Stats {
        match self {
            AnyStepper::Dop853(s) => s.stats(),
            AnyStepper::Rk4(s) => s.stats(),
            AnyStepper::Bdf(s) => s.stats(),
        }
    }
    fn advance_to<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t_end: f64,
        observer: &mut dyn FnMut(&dyn DenseOutput),
    ) -> StopReason {
        match self {
            AnyStepper::Dop853(s) => s.advance_to(model, t_end, observer),
            AnyStepper::Rk4(s) => s.advance_to(model, t_end, observer),
            AnyStepper::Bdf(s) => s.advance_to(model, t_end, observer),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Kernels;

    /// The cap of `Kernels::limit` never widens a copy and falls back to what the CPU has (the
    /// process-wide limit itself is left alone here: other tests build integrators meanwhile).
    #[test]
    fn a_limit_only_narrows_the_copy() {
        let all = [Kernels::Baseline, Kernels::Avx2, Kernels::Avx512];
        for k in all {
            for cap in all {
                let c = k.usable().capped(cap);
                assert!(
                    c.rank() <= k.usable().rank(),
                    "{k:?} capped at {cap:?}: {c:?}"
                );
                assert!(c.rank() <= cap.rank(), "{k:?} capped at {cap:?}: {c:?}");
                assert!(
                    c.available(),
                    "{k:?} capped at {cap:?}: {c:?} not available"
                );
                if cap.rank() >= k.rank() {
                    assert_eq!(c, k.usable(), "{k:?} capped at {cap:?}");
                }
            }
            assert_eq!(Kernels::from_rank(k.rank()), k);
        }
        assert_eq!(
            Kernels::Avx512.usable().capped(Kernels::Baseline),
            Kernels::Baseline
        );
    }
}
