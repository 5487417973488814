//! Variable-step, variable-order (1–5) BDF integrator (Gear's method) for stiff systems.
//!
//! # Formulation and why
//!
//! The method is the quasi-constant-step BDF in backward-difference form of Shampine & Reichelt,
//! "The MATLAB ODE Suite" (SIAM J. Sci. Comput. 18, 1997), the form behind `ode15s` (with the NDF
//! coefficients set to zero, i.e. plain BDF) and SciPy's `BDF`. The state carries the modified
//! divided differences `D[j] = ∇ʲ y_n` of the interpolating polynomial on an equally spaced grid
//! `t_n, t_n − h, …, t_n − k h`. A step of size `h` at order `k` solves
//!
//! ```text
//!     y_{n+1} = y_pred + d,     d = (h/α_k) f(t_{n+1}, y_{n+1}) − ψ,
//!     y_pred = Σ_{j≤k} D[j],    ψ = (1/α_k) Σ_{1≤j≤k} γ_j D[j],    γ_j = Σ_{i≤j} 1/i,  α_k = γ_k
//! ```
//!
//! by a simplified Newton iteration with the iteration matrix `I − (h/α_k) J`, and estimates the
//! local error as `d / (k + 1)`. When `h` changes by a factor `ρ`, the differences are mapped to
//! the new grid by the `(R(ρ) U)ᵀ` transform (`U = R(1)`), which keeps the interpolating
//! polynomial and hence the accuracy of the history.
//!
//! Why this form rather than the fixed-leading-coefficient Nordsieck form of CVODE/LSODE:
//! * the differences *are* the interpolating polynomial, so the dense output (needed here for
//!   event location and for the observer) is exact Newton interpolation with no extra storage;
//! * the error estimates at orders `k − 1, k, k + 1` come for free from `D[k]` and `D[k + 2]`,
//!   which makes order selection simple and robust;
//! * a step size change is a small `(k+1)²` linear map of the differences, cheap for the small
//!   systems this crate integrates (14 states for the gear model); and the step changes only
//!   after `k + 1` equal steps or on a failure, which keeps the method close to the constant-step
//!   BDF whose stability is well understood.
//!
//! # Linear algebra
//!
//! The iteration matrix is factorised with faer's partial-pivoting LU (`Par::Seq`) into a buffer
//! allocated in [`Bdf::new`]; the solves are a plain forward/back substitution on those packed
//! factors (faer's general solve costs more in set-up than in arithmetic at 14 states). The
//! factorisation is reused across steps until `h/α_k` drifts by more than 30 % (the correction
//! is then rescaled, as in CVODE, to compensate for the stale coefficient). The Jacobian comes
//! from [`Model::jacobian`], or forward differences when the model has none. When Newton fails
//! to converge, the matrix is first refactorised with the current `h/α_k` (for stiff components
//! a stale coefficient, not a stale Jacobian, is what slows convergence), and only if it fails
//! again with a Jacobian from an earlier step is the Jacobian re-evaluated. `set_state` keeps
//! the Jacobian (a Lyapunov run renormalises its tangent vectors every period).
//!
//! When the Jacobian is exactly a repeated diagonal block `diag(B, …, B)` (the Lyapunov
//! wrapper's: the model's `J` once for the state and once per tangent vector), only `I − c B`
//! is factorised and the solves go block by block: the same factors (pivoting never leaves a
//! block), at `b³` instead of `(mb)³` per factorisation and `m b²` instead of `(mb)²` per solve.
//!
//! # Renormalising a linear tail without restarting
//!
//! [`Stepper::transform_tail`] applies a linear map to components `offset..` of every
//! difference row: the rows are linear combinations of past states, so they become the
//! differences of the transformed trajectory and the method continues at its order and step
//! (the Lyapunov run's `V ← V R⁻¹`, exact because the variational equation is linear in `V`).
//!
//! # Landing, events and restarts
//!
//! * `advance_to(t_end)` lands exactly on `t_end`. To avoid a tiny final step (whose history
//!   would have to be stretched by a large factor afterwards, amplifying rounding in the high
//!   differences), the last two steps before `t_end` are evened out when the remainder is less
//!   than two steps. The error-controlled proposal is kept for the next call.
//! * After every accepted step the event functions are compared at the step ends; the earliest
//!   root is located on the step's interpolating polynomial (Illinois method) and the step is
//!   redone from its start to end on the root, repeatedly until the root of the redone step's
//!   own polynomial coincides with its end (to a few ulps in time). So the state at an event is
//!   on the surface to rounding, and no step straddles a kink.
//! * Within a step the right-hand side is evaluated with the switching sides frozen at those of
//!   the step's start ([`Model::rhs_on_sides`]), so the Newton iterations of a step that
//!   overshoots a surface see a smooth field, and so do its redos.
//! * After an event the integrator restarts at order 1 with a fresh starting step: the history
//!   polynomial spans the kink and would otherwise feed the wrong side's derivatives into the
//!   next steps (a multistep method's analogue of straddling the kink). On the dead-zone test
//!   this is also cheaper than carrying the history across (fewer steps and rejections).
//!
//! Nothing in the step loop allocates.

use super::{DenseOutput, Method, Settings, Stats, Stepper, StopReason};
use crate::model::Model;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::factor as lu_factor;
use faer::{MatMut, Par};

/// Highest order supported.
pub const MAX_ORDER: usize = 5;
/// Rows of the difference array: orders up to `MAX_ORDER`, plus the two extra differences used
/// by the order-`k + 1` error estimate.
const ROWS: usize = MAX_ORDER + 3;
/// `γ_k = Σ_{i=1..k} 1/i`; for plain BDF `α_k = γ_k`.
const GAMMA: [f64; MAX_ORDER + 1] = [0.0, 1.0, 1.5, 11.0 / 6.0, 25.0 / 12.0, 137.0 / 60.0];
const NEWTON_MAXITER: usize = 4;
/// Step size factor bounds after a rejection / an order selection.
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;
/// Refactorise when `h/α_k` differs from the factorised one by more than this (relative).
const REFACTOR_DRIFT: f64 = 0.3;
/// Redo a step to land on an event at most this many times before taking the end as the event.
const MAX_EVENT_REDOS: u32 = 8;
/// When a step redone onto an event falls just short of the surface, the root is searched this
/// far (as a fraction of the step) beyond its end, on the step's own polynomial.
const EVENT_EXTENSION: f64 = 0.02;
/// Consecutive non-finite Newton failures before giving up with [`StopReason::NonFinite`].
const MAX_NONFINITE_FAILURES: u32 = 10;
/// A step ending within this factor of the remaining distance lands on it (stretching by 1 %).
const LANDING_STRETCH: f64 = 1.01;

/// Error constant of the order-`k` BDF: local error ≈ `∇^{k+1} y / (k + 1)`.
fn error_const(k: usize) -> f64 {
    1.0 / (k as f64 + 1.0)
}

fn rms_scaled(v: &[f64], scale: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let s: f64 = v.iter().zip(scale).map(|(x, s)| (x / s) * (x / s)).sum();
    (s / v.len() as f64).sqrt()
}

fn fill_scale(scale: &mut [f64], y: &[f64], atol: f64, rtol: f64) {
    for (s, y) in scale.iter_mut().zip(y) {
        *s = (atol + rtol * y.abs()).max(f64::MIN_POSITIVE);
    }
}

/// The side of a surface an event value puts the state on (0: on it, or NaN).
fn side_of(g: f64) -> i8 {
    if g > 0.0 {
        1
    } else if g < 0.0 {
        -1
    } else {
        0
    }
}

/// The right-hand side, with the switching sides frozen when events are located. Always
/// inlined, as are the corrector and Newton loops around it, so that the model is compiled into
/// [`Bdf`]'s AVX2 + FMA copy of the step loop.
#[inline(always)]
fn eval_rhs<M: Model + ?Sized>(
    model: &M,
    sides: Option<&[i8]>,
    t: f64,
    y: &[f64],
    dydt: &mut [f64],
) {
    match sides {
        Some(sides) => model.rhs_on_sides(t, y, sides, dydt),
        None => model.rhs(t, y, dydt),
    }
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Smallest step resolvable at time `t`.
fn min_step(t: f64) -> f64 {
    (10.0 * t.abs() * f64::EPSILON).max(f64::MIN_POSITIVE)
}

/// The size `b` of the smallest block `B` such that the `n × n` row-major `jac` is exactly
/// `diag(B, …, B)` (`n` itself when there is none). Then `I − c J` is `diag(I − c B, …)` and
/// its LU is the block's, repeated: partial pivoting never leaves a block, since the other
/// entries of each column are zero. This is what the Lyapunov wrapper's Jacobian looks like
/// (the model's `J` once per tangent vector); factorising `b × b` instead of `n × n` and
/// solving block by block gives the same factors for a fraction of the work. The check is
/// exact (no tolerance) and runs only when the Jacobian is evaluated.
fn repeated_block_size(jac: &[f64], n: usize) -> usize {
    (1..n)
        .filter(|b| n.is_multiple_of(*b))
        .find(|&b| {
            (0..n).all(|i| {
                let row = &jac[i * n..(i + 1) * n];
                let block_row = i / b;
                let pattern = &jac[(i % b) * n..(i % b) * n + b];
                row.chunks_exact(b).enumerate().all(|(bj, chunk)| {
                    if bj == block_row {
                        chunk == pattern
                    } else {
                        chunk.iter().all(|&v| v == 0.0)
                    }
                })
            })
        })
        .unwrap_or(n)
}

/// `(R(ρ) U)` of Shampine & Reichelt, for orders `0..=order`: maps the differences on a grid of
/// spacing `h` to those of spacing `ρ h`, through `D_new[j] = Σ_i RU[i][j] D[i]`.
fn change_matrix(order: usize, rho: f64) -> [[f64; MAX_ORDER + 1]; MAX_ORDER + 1] {
    let mut r = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    // U = R(1) has exact integer entries (−1)^i C(j, i); built exactly so that D[0] never leaks
    // into the higher differences through rounding.
    let mut u = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for j in 0..=order {
        r[0][j] = 1.0;
        let mut binom: i64 = 1;
        u[0][j] = 1.0;
        for i in 1..=order {
            r[i][j] = r[i - 1][j] * ((i as f64 - 1.0) - rho * j as f64) / i as f64;
            binom = binom * (j as i64 - i as i64 + 1) / i as i64;
            u[i][j] = if i % 2 == 0 {
                binom as f64
            } else {
                -(binom as f64)
            };
        }
    }
    let mut ru = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for i in 0..=order {
        for j in 0..=order {
            ru[i][j] = (0..=order).map(|l| r[i][l] * u[l][j]).sum();
        }
    }
    ru
}

/// Rescales the differences `diffs` (rows `0..=order` of length `dim`) from spacing `h` to `ρ h`.
fn rescale_differences(diffs: &mut [f64], tmp: &mut [f64], dim: usize, order: usize, rho: f64) {
    let ru = change_matrix(order, rho);
    for j in 0..=order {
        let out = &mut tmp[j * dim..(j + 1) * dim];
        out.fill(0.0);
        for (i, ru_row) in ru.iter().enumerate().take(order + 1) {
            let w = ru_row[j];
            if w != 0.0 {
                for (o, d) in out.iter_mut().zip(&diffs[i * dim..(i + 1) * dim]) {
                    *o += w * d;
                }
            }
        }
    }
    diffs[..(order + 1) * dim].copy_from_slice(&tmp[..(order + 1) * dim]);
}

/// The interpolating polynomial of one step in Newton backward form: through the grid
/// `t_grid − j h`, `j = 0..=order`, with differences `d` (row-major, `dim` per row).
struct StepPolynomial<'a> {
    t_start: f64,
    t_end: f64,
    t_grid: f64,
    h: f64,
    order: usize,
    dim: usize,
    d: &'a [f64],
}

impl DenseOutput for StepPolynomial<'_> {
    fn t_start(&self) -> f64 {
        self.t_start
    }
    fn t_end(&self) -> f64 {
        self.t_end
    }
    fn eval(&self, t: f64, y: &mut [f64]) {
        let n = self.dim;
        y[..n].copy_from_slice(&self.d[..n]);
        let mut p = 1.0;
        for j in 0..self.order {
            p *= (t - (self.t_grid - j as f64 * self.h)) / ((j as f64 + 1.0) * self.h);
            for (yi, di) in y[..n].iter_mut().zip(&self.d[(j + 1) * n..(j + 2) * n]) {
                *yi += p * di;
            }
        }
    }
}

/// Illinois (modified regula falsi) on `[a, b]` for the event component `comp` along `poly`:
/// `fa` has the pre-crossing sign, `fb` the crossed sign (or is zero). Returns a time on the
/// crossed side of the root (or on it), within `tol` of it.
#[allow(clippy::too_many_arguments)]
fn locate_root<M: Model + ?Sized>(
    model: &M,
    poly: &StepPolynomial<'_>,
    comp: usize,
    mut a: f64,
    mut fa: f64,
    mut b: f64,
    mut fb: f64,
    tol: f64,
    y_tmp: &mut [f64],
    g_tmp: &mut [f64],
) -> f64 {
    // Which end was replaced last: halving the other end's value keeps both ends moving.
    let mut last: i8 = 0;
    for _ in 0..200 {
        if fb == 0.0 || b - a <= tol {
            break;
        }
        let mut c = b - fb * (b - a) / (fb - fa);
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
            if !(c > a && c < b) {
                break;
            }
        }
        poly.eval(c, y_tmp);
        model.events(c, y_tmp, g_tmp);
        let fc = g_tmp[comp];
        if fc == 0.0 {
            return c;
        }
        if (fc > 0.0) == (fa > 0.0) {
            a = c;
            fa = fc;
            if last == -1 {
                fb *= 0.5;
            }
            last = -1;
        } else {
            b = c;
            fb = fc;
            if last == 1 {
                fa *= 0.5;
            }
            last = 1;
        }
    }
    b
}

/// Outcome of the corrector iteration.
enum Corrector {
    Converged { iterations: usize },
    Failed { non_finite: bool },
}

/// What the event check asks the step loop to do.
enum EventOutcome {
    /// No sign change: keep the step.
    None,
    /// Redo the step from its start to end on this time.
    Redo(f64),
    /// The step ends on an event: keep it, then restart.
    AtEnd,
    /// The event is at the step's start: discard the step, restart from its start.
    AtStart,
    /// The event is at the start, which already is a restart point: keep the step.
    AtRestartPoint,
}

/// Variable-step, variable-order BDF stepper (see the module documentation).
pub struct Bdf {
    dim: usize,
    n_events: usize,
    rtol: f64,
    atol: f64,
    h_max: f64,
    h_init: f64,
    max_steps: u64,
    locate_events: bool,
    max_order: usize,
    newton_tol: f64,
    /// Fixed order and step, no error control (order-of-accuracy tests).
    fixed: bool,

    t: f64,
    /// The difference array holds a valid start (order, spacing) for the current state.
    started: bool,
    /// `g_old`/`side` hold the event values at the current state.
    events_ready: bool,
    order: usize,
    /// Spacing of the grid the differences currently refer to.
    h: f64,
    /// Error-controlled proposal for the next step (kept across landings).
    h_prop: f64,
    n_equal: usize,
    /// `D[j]`, row-major, `ROWS × dim`; row 0 is the current state.
    diffs: Vec<f64>,
    rescale_tmp: Vec<f64>,

    // The state before the last accepted step, to redo it onto an event.
    saved_diffs: Vec<f64>,
    saved_h: f64,
    saved_order: usize,
    saved_n_equal: usize,

    event_target: Option<f64>,
    event_redos: u32,
    last_restart_t: f64,
    /// Side (±1, or 0 when unknown) of each event surface the state is on; frozen for the
    /// right-hand side within a step (`Model::rhs_on_sides`) when events are located.
    side: Vec<i8>,
    freeze: bool,
    g_old: Vec<f64>,
    g_new: Vec<f64>,
    g_tmp: Vec<f64>,
    g_ext: Vec<f64>,
    roots: Vec<f64>,
    y_tmp: Vec<f64>,

    y_pred: Vec<f64>,
    psi: Vec<f64>,
    corr: Vec<f64>,
    y_new: Vec<f64>,
    f: Vec<f64>,
    dy: Vec<f64>,
    scale: Vec<f64>,

    /// Jacobian, row-major.
    jac: Vec<f64>,
    /// Size of its repeated diagonal block ([`repeated_block_size`]); the LU is of one block.
    block: usize,
    fd_y: Vec<f64>,
    fd_f0: Vec<f64>,
    /// LU factors of `I − c J`, column-major, and the row permutation.
    lu: Vec<f64>,
    perm_fwd: Vec<usize>,
    perm_inv: Vec<usize>,
    /// Scratch of the triangular solves.
    solve_tmp: Vec<f64>,
    lu_c: f64,
    lu_valid: bool,
    jac_valid: bool,
    /// The Jacobian was evaluated during the current step attempt.
    jac_current: bool,
    mem: MemBuffer,
    stats: Stats,
    /// Whether the step loop runs its AVX2 + FMA copy (the CPU has both).
    wide: bool,
}

impl Bdf {
    /// A BDF stepper for systems of dimension `dim` with `n_events` event functions. The maximum
    /// order comes from `Method::Bdf { max_order }` (clamped to `1..=5`; 5 for other methods).
    /// Tolerances are clamped to `rtol ≥ 100 ε`, `atol ≥ 0`.
    pub fn new(settings: &Settings, dim: usize, n_events: usize) -> Self {
        let max_order = match settings.method {
            Method::Bdf { max_order } => max_order.clamp(1, MAX_ORDER),
            _ => MAX_ORDER,
        };
        let rtol = if settings.rtol.is_finite() {
            settings.rtol.max(100.0 * f64::EPSILON)
        } else {
            1e-6
        };
        let atol = if settings.atol.is_finite() {
            settings.atol.max(0.0)
        } else {
            1e-6
        };
        let h_max = if settings.h_max > 0.0 {
            settings.h_max
        } else {
            f64::INFINITY
        };
        let h_init = if settings.h_init.is_finite() && settings.h_init > 0.0 {
            settings.h_init
        } else {
            0.0
        };
        let req =
            lu_factor::lu_in_place_scratch::<usize, f64>(dim, dim, Par::Seq, Default::default());
        Bdf {
            dim,
            n_events,
            rtol,
            atol,
            h_max,
            h_init,
            max_steps: settings.max_steps,
            locate_events: settings.locate_events,
            max_order,
            newton_tol: (10.0 * f64::EPSILON / rtol).max(rtol.sqrt().min(0.03)),
            fixed: false,
            t: 0.0,
            started: false,
            events_ready: false,
            order: 1,
            h: 0.0,
            h_prop: 0.0,
            n_equal: 0,
            diffs: vec![0.0; ROWS * dim],
            rescale_tmp: vec![0.0; ROWS * dim],
            saved_diffs: vec![0.0; ROWS * dim],
            saved_h: 0.0,
            saved_order: 1,
            saved_n_equal: 0,
            event_target: None,
            event_redos: 0,
            last_restart_t: f64::NAN,
            side: vec![0; n_events],
            freeze: settings.locate_events && n_events > 0,
            g_old: vec![0.0; n_events],
            g_new: vec![0.0; n_events],
            g_tmp: vec![0.0; n_events],
            g_ext: vec![0.0; n_events],
            roots: vec![0.0; n_events],
            y_tmp: vec![0.0; dim],
            y_pred: vec![0.0; dim],
            psi: vec![0.0; dim],
            corr: vec![0.0; dim],
            y_new: vec![0.0; dim],
            f: vec![0.0; dim],
            dy: vec![0.0; dim],
            scale: vec![0.0; dim],
            jac: vec![0.0; dim * dim],
            block: dim,
            fd_y: vec![0.0; dim],
            fd_f0: vec![0.0; dim],
            lu: vec![0.0; dim * dim],
            perm_fwd: vec![0; dim],
            perm_inv: vec![0; dim],
            solve_tmp: vec![0.0; dim],
            lu_c: f64::NAN,
            lu_valid: false,
            jac_valid: false,
            jac_current: false,
            mem: MemBuffer::new(req),
            stats: Stats::default(),
            // The AVX2 copy unless `Kernels::limit` capped the copies at the baseline.
            wide: super::Kernels::widest() != super::Kernels::Baseline,
        }
    }

    /// Choose the AVX2 + FMA copy of the step loop (`true`, the default where the CPU has both)
    /// or the baseline x86-64 one; returns whether the AVX2 copy is now in use. Both give the
    /// same numbers bit for bit (as `Dop853::set_wide_kernels`).
    pub fn set_wide_kernels(&mut self, on: bool) -> bool {
        self.wide = on && super::wide_kernels_available();
        self.wide
    }

    /// Order used by the next step.
    pub fn order(&self) -> usize {
        self.order
    }

    /// Error-controlled step proposal for the next step (0 before the first step).
    pub fn step_proposal(&self) -> f64 {
        self.h_prop
    }

    /// Testing hook: from the current time `t`, run at the fixed order `k = rows − 1` and the
    /// fixed step `h` with no error control, starting from the exact history
    /// `history[j·dim..(j+1)·dim] = y(t − j h)`, `j = 0..=k` (row 0 replaces the current state).
    /// Newton failures still halve the step (counted as rejections). Cleared by `reset`.
    ///
    /// # Panics
    /// If `history` has fewer than two rows or `h ≤ 0` (a test-only entry point).
    #[doc(hidden)]
    pub fn start_fixed_with_history(&mut self, h: f64, history: &[f64]) {
        let n = self.dim;
        let rows = history.len().checked_div(n).unwrap_or(1);
        let k = rows.saturating_sub(1).clamp(1, MAX_ORDER);
        assert!(
            rows > k && h > 0.0,
            "history needs k + 1 ≥ 2 rows and h > 0"
        );
        self.diffs.fill(0.0);
        self.diffs[..(k + 1) * n].copy_from_slice(&history[..(k + 1) * n]);
        // Backward differences in place: after level l, row j (≥ l) holds ∇^l y_{j−l}.
        for level in 1..=k {
            for j in (level..=k).rev() {
                for i in 0..n {
                    self.diffs[j * n + i] = self.diffs[(j - 1) * n + i] - self.diffs[j * n + i];
                }
            }
        }
        self.order = k;
        self.max_order = k;
        self.h = h;
        self.h_prop = h;
        self.n_equal = 0;
        self.fixed = true;
        self.started = true;
        self.lu_valid = false;
        self.jac_valid = false;
    }

    /// Fresh start at the current state: order 1, `D[1] = h₀ f`, with `h₀` from `h_init` (first
    /// start only) or the starting-step heuristic.
    fn start<M: Model + ?Sized>(&mut self, model: &M, use_h_init: bool) -> Result<(), StopReason> {
        let n = self.dim;
        let t = self.t;
        if !all_finite(&self.diffs[..n]) {
            return Err(StopReason::NonFinite);
        }
        let sides = self.freeze.then_some(&self.side[..]);
        eval_rhs(model, sides, t, &self.diffs[..n], &mut self.f);
        self.stats.rhs_evals += 1;
        if !all_finite(&self.f) {
            return Err(StopReason::NonFinite);
        }
        let h0 = if use_h_init && self.h_init > 0.0 {
            self.h_init
        } else {
            self.starting_step(model)
        }
        .min(self.h_max);
        self.diffs[n..].fill(0.0);
        for i in 0..n {
            self.diffs[n + i] = h0 * self.f[i];
        }
        self.order = 1;
        self.h = h0;
        self.h_prop = h0;
        self.n_equal = 0;
        self.started = true;
        self.last_restart_t = t;
        Ok(())
    }

    /// Starting step for order 1 (Hairer, Nørsett & Wanner I, II.4): from the sizes of `y`, `f`
    /// and a difference estimate of `f'`. Expects `f = f(t, y)`.
    fn starting_step<M: Model + ?Sized>(&mut self, model: &M) -> f64 {
        let n = self.dim;
        let t = self.t;
        fill_scale(&mut self.scale, &self.diffs[..n], self.atol, self.rtol);
        let d0 = rms_scaled(&self.diffs[..n], &self.scale);
        let d1 = rms_scaled(&self.f, &self.scale);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        }
        .min(self.h_max);
        for i in 0..n {
            self.y_tmp[i] = self.diffs[i] + h0 * self.f[i];
        }
        let sides = self.freeze.then_some(&self.side[..]);
        eval_rhs(model, sides, t + h0, &self.y_tmp, &mut self.dy);
        self.stats.rhs_evals += 1;
        for i in 0..n {
            self.dy[i] -= self.f[i];
        }
        let d2 = rms_scaled(&self.dy, &self.scale) / h0;
        let h1 = if !d2.is_finite() {
            h0
        } else if d1.max(d2) <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).sqrt()
        };
        let h = (100.0 * h0).min(h1);
        if h.is_finite() && h > 0.0 {
            h.max(min_step(t))
        } else {
            1e-6
        }
    }

    fn init_events<M: Model + ?Sized>(&mut self, model: &M) {
        if self.n_events > 0 {
            model.events(self.t, &self.diffs[..self.dim], &mut self.g_old);
            for (s, g) in self.side.iter_mut().zip(&self.g_old) {
                *s = side_of(*g);
            }
        }
        self.events_ready = true;
    }

    /// Jacobian at `(t, y_pred)`: the model's, or forward differences.
    fn update_jacobian<M: Model + ?Sized>(&mut self, model: &M, t: f64) {
        let n = self.dim;
        self.stats.jac_evals += 1;
        if !model.jacobian(t, &self.y_pred, &mut self.jac) {
            let sides = self.freeze.then_some(&self.side[..]);
            eval_rhs(model, sides, t, &self.y_pred, &mut self.fd_f0);
            self.stats.rhs_evals += 1;
            self.fd_y.copy_from_slice(&self.y_pred);
            let floor = self.atol / self.rtol;
            for j in 0..n {
                let yj = self.y_pred[j];
                let mut delta = f64::EPSILON.sqrt() * yj.abs().max(floor);
                if delta == 0.0 || !delta.is_finite() {
                    delta = f64::EPSILON.sqrt();
                }
                self.fd_y[j] = yj + delta;
                // The perturbation actually represented.
                let delta = self.fd_y[j] - yj;
                eval_rhs(model, sides, t, &self.fd_y, &mut self.y_tmp);
                self.stats.rhs_evals += 1;
                for i in 0..n {
                    self.jac[i * n + j] = (self.y_tmp[i] - self.fd_f0[i]) / delta;
                }
                self.fd_y[j] = yj;
            }
        }
        self.block = repeated_block_size(&self.jac, n);
        self.jac_valid = true;
        self.jac_current = true;
        self.lu_valid = false;
    }

    /// LU of `I − c B` into the preallocated buffer, `B` the Jacobian's repeated diagonal
    /// block (the whole Jacobian when it has no such structure, see [`repeated_block_size`]).
    fn factorize(&mut self, c: f64) {
        let (n, b) = (self.dim, self.block);
        for j in 0..b {
            for i in 0..b {
                let delta = if i == j { 1.0 } else { 0.0 };
                self.lu[j * b + i] = delta - c * self.jac[i * n + j];
            }
        }
        let a = MatMut::from_column_major_slice_mut(&mut self.lu[..b * b], b, b);
        lu_factor::lu_in_place(
            a,
            &mut self.perm_fwd[..b],
            &mut self.perm_inv[..b],
            Par::Seq,
            MemStack::new(&mut self.mem),
            Default::default(),
        );
        self.stats.lu_decomps += 1;
        self.lu_c = c;
        self.lu_valid = true;
    }

    /// Solves `(I − c_lu J) x = dy` in place, by substitution on faer's packed factors
    /// (`P A = L U`, `(P b)_i = b_{perm_fwd[i]}`, L unit lower, column-major), block by block
    /// when the Jacobian is a repeated diagonal block. Written out rather than through faer's
    /// general solve, whose per-call set-up cost several times the arithmetic at these sizes
    /// (14 states for the gear model): the solve runs once per Newton iteration, the
    /// factorisation only on refactorisation.
    fn solve_in_place(&mut self) {
        let b = self.block;
        let x = &mut self.solve_tmp[..b];
        for rhs in self.dy.chunks_exact_mut(b) {
            for (xi, &p) in x.iter_mut().zip(&self.perm_fwd[..b]) {
                *xi = rhs[p];
            }
            for j in 0..b {
                let xj = x[j];
                if xj != 0.0 {
                    let col = &self.lu[j * b..(j + 1) * b];
                    for (xi, l) in x[j + 1..].iter_mut().zip(&col[j + 1..]) {
                        *xi -= l * xj;
                    }
                }
            }
            for j in (0..b).rev() {
                let col = &self.lu[j * b..(j + 1) * b];
                x[j] /= col[j];
                let xj = x[j];
                if xj != 0.0 {
                    for (xi, u) in x[..j].iter_mut().zip(&col[..j]) {
                        *xi -= u * xj;
                    }
                }
            }
            rhs.copy_from_slice(x);
        }
    }

    /// Predictor and corrector of one step of size `self.h` at `self.order`, ending at `t_new`.
    /// On success `y_new`, `corr` hold the result.
    #[inline(always)]
    fn solve_corrector<M: Model + ?Sized>(&mut self, model: &M, t_new: f64) -> Corrector {
        let n = self.dim;
        let k = self.order;
        self.y_pred.fill(0.0);
        self.psi.fill(0.0);
        for (j, gamma) in GAMMA.iter().enumerate().take(k + 1) {
            let row = &self.diffs[j * n..(j + 1) * n];
            for ((yp, ps), d) in self.y_pred.iter_mut().zip(self.psi.iter_mut()).zip(row) {
                *yp += d;
                *ps += gamma * d;
            }
        }
        let alpha = GAMMA[k];
        for p in self.psi.iter_mut() {
            *p /= alpha;
        }
        if !all_finite(&self.y_pred) {
            return Corrector::Failed { non_finite: true };
        }
        let c = self.h / alpha;
        fill_scale(&mut self.scale, &self.y_pred, self.atol, self.rtol);
        if !self.jac_valid {
            self.update_jacobian(model, t_new);
        }
        loop {
            if !self.lu_valid || ((c / self.lu_c) - 1.0).abs() > REFACTOR_DRIFT {
                self.factorize(c);
            }
            match self.newton(model, t_new, c) {
                Ok(iterations) => return Corrector::Converged { iterations },
                Err(true) => return Corrector::Failed { non_finite: true },
                // A factorisation for a stale h/α_k slows the stiff components' convergence to
                // |1 − r|/(1 + r) (r the ratio of the coefficients); on the stiff gear preset that
                // is the usual cause of a failure, while the Jacobian itself barely changes over a
                // period. So refactorise first (cheap), re-evaluate the Jacobian only if that
                // does not help.
                Err(false) if self.lu_c != c => self.factorize(c),
                Err(false) if !self.jac_current => self.update_jacobian(model, t_new),
                Err(false) => return Corrector::Failed { non_finite: false },
            }
        }
    }

    /// Simplified Newton on `d = c f(t_new, y_pred + d) − ψ`. `Err(non_finite)` on failure.
    #[inline(always)]
    fn newton<M: Model + ?Sized>(&mut self, model: &M, t_new: f64, c: f64) -> Result<usize, bool> {
        let n = self.dim;
        self.corr.fill(0.0);
        self.y_new.copy_from_slice(&self.y_pred);
        // A factorisation made for c_lu ≠ c under-/over-corrects the stiff components by
        // c_lu/c; this compromise factor (CVODE's) restores most of the convergence rate.
        let stale = 2.0 / (1.0 + c / self.lu_c);
        let mut norm_old = f64::NAN;
        for it in 0..NEWTON_MAXITER {
            let sides = self.freeze.then_some(&self.side[..]);
            eval_rhs(model, sides, t_new, &self.y_new, &mut self.f);
            self.stats.rhs_evals += 1;
            if !all_finite(&self.f) {
                return Err(true);
            }
            for i in 0..n {
                self.dy[i] = c * self.f[i] - self.psi[i] - self.corr[i];
            }
            self.solve_in_place();
            if stale != 1.0 {
                for d in self.dy.iter_mut() {
                    *d *= stale;
                }
            }
            let norm = rms_scaled(&self.dy, &self.scale);
            if !norm.is_finite() {
                return Err(true);
            }
            let rate = norm / norm_old; // NaN on the first iteration
            if rate.is_finite()
                && (rate >= 1.0
                    || rate.powi((NEWTON_MAXITER - it) as i32) / (1.0 - rate) * norm
                        > self.newton_tol)
            {
                return Err(false);
            }
            for i in 0..n {
                self.y_new[i] += self.dy[i];
                self.corr[i] += self.dy[i];
            }
            if norm == 0.0 || (rate.is_finite() && rate / (1.0 - rate) * norm < self.newton_tol) {
                return Ok(it + 1);
            }
            norm_old = norm;
        }
        Err(false)
    }

    fn save_step_start(&mut self) {
        self.saved_diffs.copy_from_slice(&self.diffs);
        self.saved_h = self.h;
        self.saved_order = self.order;
        self.saved_n_equal = self.n_equal;
    }

    fn restore_step_start(&mut self, t0: f64) {
        self.diffs.copy_from_slice(&self.saved_diffs);
        self.h = self.saved_h;
        self.order = self.saved_order;
        self.n_equal = self.saved_n_equal;
        self.t = t0;
    }

    /// Compares the event signs over the step just taken `[t0, self.t]` (differences already
    /// updated, polynomial of order `k` and spacing `h`) and decides what to do. `redone` says
    /// the step was aimed at an event root; `t_end` bounds the search beyond the step.
    fn check_events<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t0: f64,
        k: usize,
        h: f64,
        redone: bool,
        t_end: f64,
    ) -> EventOutcome {
        let n = self.dim;
        let t1 = self.t;
        model.events(t1, &self.diffs[..n], &mut self.g_new);
        let eps_t = 8.0 * f64::EPSILON * t0.abs().max(t1.abs()).max(t1 - t0);
        let poly = StepPolynomial {
            t_start: t0,
            t_end: t1,
            t_grid: t1,
            h,
            order: k,
            dim: n,
            d: &self.diffs,
        };
        let mut earliest = f64::INFINITY;
        for i in 0..self.n_events {
            self.roots[i] = f64::INFINITY;
            let s = f64::from(self.side[i]);
            let gb = self.g_new[i];
            if s == 0.0 {
                // Started exactly on the surface: the side is whatever the step went to.
                self.side[i] = side_of(gb);
                continue;
            }
            if gb * s > 0.0 || gb.is_nan() {
                continue;
            }
            let root = if gb == 0.0 {
                t1
            } else {
                // The start is on side s by bookkeeping; after an event its value may be a
                // rounding-level number of either sign.
                let ga = if self.g_old[i] * s > 0.0 {
                    self.g_old[i]
                } else {
                    s * f64::MIN_POSITIVE
                };
                let tol = 2.0 * f64::EPSILON * t0.abs().max(t1.abs()).max(t1 - t0);
                locate_root(
                    model,
                    &poly,
                    i,
                    t0,
                    ga,
                    t1,
                    gb,
                    tol,
                    &mut self.y_tmp,
                    &mut self.g_tmp,
                )
            };
            self.roots[i] = root;
            earliest = earliest.min(root);
        }
        if earliest == f64::INFINITY {
            if !redone {
                return EventOutcome::None;
            }
            // A step redone onto a root ends a local error away from it, possibly just short:
            // look a little beyond the end on this step's polynomial (an accurate predictor
            // there), rather than take a full step and come back.
            let t_ext = (t1 + EVENT_EXTENSION * (t1 - t0)).min(t_end);
            if t_ext <= t1 {
                return EventOutcome::None;
            }
            poly.eval(t_ext, &mut self.y_tmp);
            model.events(t_ext, &self.y_tmp, &mut self.g_ext);
            for i in 0..self.n_events {
                let s = f64::from(self.side[i]);
                let (ga, gb) = (self.g_new[i], self.g_ext[i]);
                if s == 0.0 || gb * s > 0.0 || gb.is_nan() {
                    continue;
                }
                let tol = 2.0 * f64::EPSILON * t_ext.abs().max(t_ext - t0);
                let root = if gb == 0.0 {
                    t_ext
                } else {
                    locate_root(
                        model,
                        &poly,
                        i,
                        t1,
                        ga,
                        t_ext,
                        gb,
                        tol,
                        &mut self.y_tmp,
                        &mut self.g_tmp,
                    )
                };
                self.roots[i] = root;
                earliest = earliest.min(root);
            }
            if earliest == f64::INFINITY {
                return EventOutcome::None;
            }
            if earliest - t1 <= eps_t || self.event_redos >= MAX_EVENT_REDOS {
                let mut count = 0;
                for i in 0..self.n_events {
                    if self.roots[i] <= earliest + eps_t {
                        self.side[i] = -self.side[i];
                        count += 1;
                    }
                }
                self.stats.events += count;
                return EventOutcome::AtEnd;
            }
            return if earliest < t_end {
                EventOutcome::Redo(earliest)
            } else {
                EventOutcome::None
            };
        }
        if earliest - t0 <= eps_t {
            // Flip the surfaces crossed right at the start.
            let mut count = 0;
            for i in 0..self.n_events {
                if self.roots[i] - t0 <= eps_t {
                    self.side[i] = -self.side[i];
                    count += 1;
                }
            }
            self.stats.events += count;
            return if t0 == self.last_restart_t {
                EventOutcome::AtRestartPoint
            } else {
                EventOutcome::AtStart
            };
        }
        if t1 - earliest <= eps_t || self.event_redos >= MAX_EVENT_REDOS {
            let mut count = 0;
            for i in 0..self.n_events {
                if self.roots[i] <= earliest + eps_t {
                    self.side[i] = -self.side[i];
                    count += 1;
                }
            }
            self.stats.events += count;
            return EventOutcome::AtEnd;
        }
        EventOutcome::Redo(earliest)
    }

    /// Order and step selection after `n_equal ≥ k + 1` equal steps, from the error estimates
    /// at orders `k − 1, k, k + 1` (`scale` holds the weights of the accepted state).
    fn select_order_and_step(&mut self, err_norm: f64, safety: f64) {
        let n = self.dim;
        let k = self.order;
        if self.fixed || self.n_equal < k + 1 {
            return;
        }
        let err_m = if k > 1 {
            error_const(k - 1) * rms_scaled(&self.diffs[k * n..(k + 1) * n], &self.scale)
        } else {
            f64::INFINITY
        };
        let err_p = if k < self.max_order {
            error_const(k + 1) * rms_scaled(&self.diffs[(k + 2) * n..(k + 3) * n], &self.scale)
        } else {
            f64::INFINITY
        };
        let f_m = err_m.powf(-1.0 / k as f64);
        let f_0 = err_norm.powf(-1.0 / (k as f64 + 1.0));
        let f_p = err_p.powf(-1.0 / (k as f64 + 2.0));
        let (mut best, mut new_order) = (f_0, k);
        if f_m > best {
            best = f_m;
            new_order = k - 1;
        }
        if f_p > best {
            best = f_p;
            new_order = k + 1;
        }
        self.order = new_order;
        self.h_prop = self.h * (safety * best).min(MAX_FACTOR);
        self.n_equal = 0;
    }
}

impl Stepper for Bdf {
    fn reset(&mut self, t0: f64, y0: &[f64]) {
        assert_eq!(
            y0.len(),
            self.dim,
            "state length differs from the stepper dimension"
        );
        self.t = t0;
        self.diffs.fill(0.0);
        self.diffs[..self.dim].copy_from_slice(y0);
        self.started = false;
        self.events_ready = false;
        self.fixed = false;
        self.order = 1;
        self.h = 0.0;
        self.h_prop = 0.0;
        self.n_equal = 0;
        self.event_target = None;
        self.event_redos = 0;
        self.last_restart_t = f64::NAN;
        self.lu_valid = false;
        self.jac_valid = false;
        self.jac_current = false;
        self.stats = Stats::default();
    }

    /// Restart from `y` at the current time (the history refers to the old state, so the
    /// method restarts at order 1), keeping the Jacobian and its factorisation: a state on the
    /// same trajectory (a renormalised tangent vector) has nearly the same Jacobian, and a stale
    /// one only costs Newton iterations, never accuracy. Saves the Jacobian (by differences for
    /// a variational system) and the LU at every renormalisation of a Lyapunov run.
    fn set_state(&mut self, y: &[f64]) {
        let (jac_valid, lu_valid) = (self.jac_valid, self.lu_valid);
        let t = self.t;
        self.reset(t, y);
        self.jac_valid = jac_valid;
        self.lu_valid = lu_valid;
    }

    /// Applies `map` to components `offset..` of every difference row, keeping the order, the
    /// step, the step proposal, the Jacobian, its factorisation and the event state: no restart.
    ///
    /// Why that is exact: each row `D[j] = ∇ʲ y_n` (including the two rows `D[k+1]`, `D[k+2]`
    /// kept for the error estimates) is a fixed linear combination of past states, so a linear
    /// map of the tail commutes with it, and the new rows are the differences of the transformed
    /// trajectory. Row 0 takes `y` as given. The error weights are recomputed from the state in
    /// every step, so nothing stale remains; the saved step start (`saved_diffs`) is only read
    /// within the step that wrote it. The Jacobian is kept as by `set_state`: for a variational
    /// system whose Jacobian is the block diagonal `diag(J(x), …)` it does not depend on the
    /// tangent block at all.
    fn transform_tail(&mut self, y: &[f64], offset: usize, map: &mut dyn FnMut(&mut [f64])) {
        let n = self.dim;
        assert!(
            y.len() == n && offset <= n,
            "state length differs from the stepper dimension, or offset beyond it"
        );
        if !self.started {
            // No history yet: the plain replacement.
            self.set_state(y);
            return;
        }
        self.diffs[offset..n].copy_from_slice(&y[offset..]);
        for row in self.diffs[n..].chunks_exact_mut(n) {
            map(&mut row[offset..]);
        }
        self.stats = Stats::default();
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn y(&self) -> &[f64] {
        &self.diffs[..self.dim]
    }

    fn stats(&self) -> Stats {
        self.stats
    }

    /// A request at the current time returns [`StopReason::Reached`]; one before it
    /// [`StopReason::StepTooSmall`] (backward integration is not supported) and a non-finite
    /// one [`StopReason::NonFinite`], all without stepping (as `Dop853` does).
    fn advance_to<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t_end: f64,
        observer: &mut dyn FnMut(&dyn DenseOutput),
    ) -> StopReason {
        self.advance_chosen(model, t_end, observer)
    }
}

// In the AVX2 + FMA copy the model's fused multiply-adds are instructions, not calls.
wide_step_loop!(Bdf);

impl Bdf {
    /// The body of [`Stepper::advance_to`], inlined into both compiled copies.
    #[inline(always)]
    fn advance<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t_end: f64,
        observer: &mut dyn FnMut(&dyn DenseOutput),
    ) -> StopReason {
        assert_eq!(
            model.dim(),
            self.dim,
            "model dimension differs from the stepper's"
        );
        assert_eq!(model.n_events(), self.n_events, "model event count differs");
        if !t_end.is_finite() {
            return StopReason::NonFinite;
        }
        if t_end == self.t {
            return StopReason::Reached;
        }
        if t_end < self.t {
            return StopReason::StepTooSmall;
        }
        if !self.started {
            if let Err(reason) = self.start(model, true) {
                return reason;
            }
        }
        let events_on = self.locate_events && self.n_events > 0;
        if events_on && !self.events_ready {
            self.init_events(model);
        }
        let n = self.dim;
        let mut budget = self.max_steps;
        let mut non_finite_failures = 0;
        loop {
            if self.t >= t_end {
                return StopReason::Reached;
            }
            if budget == 0 {
                return StopReason::MaxSteps;
            }
            budget -= 1;

            // Step size: the proposal, clipped to land on the event being approached or t_end.
            let t0 = self.t;
            let (target, on_event) = match self.event_target {
                Some(te) if te > t0 && te < t_end => (te, true),
                _ => (t_end, false),
            };
            let rem = target - t0;
            let mut h_try = self.h_prop.min(self.h_max).min(MAX_FACTOR * self.h);
            let mut lands = false;
            if on_event {
                if h_try >= rem {
                    h_try = rem;
                    lands = true;
                }
            } else if rem <= LANDING_STRETCH * h_try && rem <= self.h_max {
                h_try = rem;
                lands = true;
            } else if rem < 2.0 * h_try {
                h_try = 0.5 * rem;
            }
            if !lands && h_try < min_step(t0) {
                return StopReason::StepTooSmall;
            }
            if h_try != self.h {
                rescale_differences(
                    &mut self.diffs,
                    &mut self.rescale_tmp,
                    n,
                    self.order,
                    h_try / self.h,
                );
                self.h = h_try;
                self.n_equal = 0;
            }
            let t_new = if lands { target } else { t0 + h_try };

            let iterations = match self.solve_corrector(model, t_new) {
                Corrector::Converged { iterations } => iterations,
                Corrector::Failed { non_finite } => {
                    self.stats.rejected += 1;
                    if non_finite {
                        non_finite_failures += 1;
                        if non_finite_failures >= MAX_NONFINITE_FAILURES {
                            return StopReason::NonFinite;
                        }
                    }
                    self.h_prop = self.h * if non_finite { 0.25 } else { 0.5 };
                    if self.h_prop < min_step(t0) {
                        return if non_finite {
                            StopReason::NonFinite
                        } else {
                            StopReason::StepTooSmall
                        };
                    }
                    continue;
                }
            };
            non_finite_failures = 0;

            // Local error test.
            let k = self.order;
            let safety =
                0.9 * (2 * NEWTON_MAXITER + 1) as f64 / (2 * NEWTON_MAXITER + iterations) as f64;
            fill_scale(&mut self.scale, &self.y_new, self.atol, self.rtol);
            let err_norm = error_const(k) * rms_scaled(&self.corr, &self.scale);
            if !err_norm.is_finite() || !all_finite(&self.y_new) {
                return StopReason::NonFinite;
            }
            if !self.fixed && err_norm > 1.0 {
                self.stats.rejected += 1;
                let factor = (safety * err_norm.powf(-1.0 / (k as f64 + 1.0))).max(MIN_FACTOR);
                self.h_prop = self.h * factor;
                continue;
            }

            // Accept: update the differences (D[k+2] = d − D[k+1], D[k+1] = d, D[i] += D[i+1]).
            self.save_step_start();
            for i in 0..n {
                let d = self.corr[i];
                self.diffs[(k + 2) * n + i] = d - self.diffs[(k + 1) * n + i];
                self.diffs[(k + 1) * n + i] = d;
            }
            for j in (0..=k).rev() {
                for i in 0..n {
                    self.diffs[j * n + i] += self.diffs[(j + 1) * n + i];
                }
            }
            self.t = t_new;
            self.n_equal += 1;
            self.jac_current = false;
            let h_step = self.h;

            let outcome = if events_on {
                self.check_events(model, t0, k, h_step, on_event && lands, t_end)
            } else {
                EventOutcome::None
            };
            match outcome {
                EventOutcome::Redo(t_star) => {
                    self.restore_step_start(t0);
                    self.event_target = Some(t_star);
                    self.event_redos += 1;
                    self.stats.rejected += 1;
                    continue;
                }
                EventOutcome::AtStart => {
                    // The step began on the surface but its history is from the other side.
                    self.restore_step_start(t0);
                    self.stats.rejected += 1;
                    self.event_target = None;
                    self.event_redos = 0;
                    if let Err(reason) = self.start(model, false) {
                        return reason;
                    }
                    continue;
                }
                EventOutcome::None | EventOutcome::AtEnd | EventOutcome::AtRestartPoint => {}
            }

            self.stats.accepted += 1;
            self.event_target = None;
            self.event_redos = 0;
            observer(&StepPolynomial {
                t_start: t0,
                t_end: t_new,
                t_grid: t_new,
                h: h_step,
                order: k,
                dim: n,
                d: &self.diffs,
            });
            if events_on {
                self.g_old.copy_from_slice(&self.g_new);
            }
            if matches!(outcome, EventOutcome::AtEnd) {
                if let Err(reason) = self.start(model, false) {
                    return reason;
                }
            } else {
                self.select_order_and_step(err_norm, safety);
                self.h_prop = self.h_prop.min(self.h_max);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Differences of the cubic p(t) = 1 + 2t − t² + 0.5t³ on the grid t = −j h.
    fn cubic_diffs(h: f64, order: usize) -> Vec<f64> {
        let p = |t: f64| 1.0 + 2.0 * t - t * t + 0.5 * t * t * t;
        let mut d: Vec<f64> = (0..=order).map(|j| p(-(j as f64) * h)).collect();
        for level in 1..=order {
            for j in (level..=order).rev() {
                d[j] = d[j - 1] - d[j];
            }
        }
        d.resize(ROWS, 0.0);
        d
    }

    #[test]
    fn rescaling_keeps_the_interpolating_polynomial() {
        let (h, rho, order) = (0.3, 0.37, 4);
        let mut d = cubic_diffs(h, order);
        let mut tmp = vec![0.0; ROWS];
        rescale_differences(&mut d, &mut tmp, 1, order, rho);
        let expect = cubic_diffs(rho * h, order);
        for j in 0..=order {
            assert!(
                (d[j] - expect[j]).abs() < 1e-14,
                "row {j}: {} vs {}",
                d[j],
                expect[j]
            );
        }
        // And the dense polynomial reproduces the cubic off the grid.
        let poly = StepPolynomial {
            t_start: -rho * h,
            t_end: 0.0,
            t_grid: 0.0,
            h: rho * h,
            order,
            dim: 1,
            d: &d,
        };
        let mut y = [0.0];
        for t in [-0.7, -0.2, 0.05, 0.4] {
            poly.eval(t, &mut y);
            let exact = 1.0 + 2.0 * t - t * t + 0.5 * t * t * t;
            assert!((y[0] - exact).abs() < 1e-13, "t = {t}");
        }
    }

    #[test]
    fn repeated_blocks_are_found_exactly_and_solved_block_by_block() {
        // B needs pivoting; J = diag(B, B, B) (n = 6, b = 2).
        let blk = [0.0, 3.0, -2.0, 1.5];
        let n = 6;
        let mut jac = vec![0.0; n * n];
        for k in 0..3 {
            for i in 0..2 {
                for j in 0..2 {
                    jac[(2 * k + i) * n + 2 * k + j] = blk[i * 2 + j];
                }
            }
        }
        assert_eq!(repeated_block_size(&jac, n), 2);
        // Not repeated, or coupled: the whole matrix.
        let mut other = jac.clone();
        other[5 * n + 5] += 1e-15;
        assert_eq!(repeated_block_size(&other, n), n);
        let mut coupled = jac.clone();
        coupled[4 * n] = 1e-300;
        assert_eq!(repeated_block_size(&coupled, n), n);
        // c·I is a 1×1 block.
        let mut scalar = vec![0.0; 9];
        scalar[0] = -2.0;
        scalar[4] = -2.0;
        scalar[8] = -2.0;
        assert_eq!(repeated_block_size(&scalar, 3), 1);

        // The block solve solves the full system (I − c J) x = b.
        let settings = Settings::default();
        let mut bdf = Bdf::new(&settings, n, 0);
        bdf.jac.copy_from_slice(&jac);
        bdf.block = repeated_block_size(&jac, n);
        let c = 0.7;
        bdf.factorize(c);
        let x = [1.0, -2.0, 0.5, 3.0, -0.25, 4.0];
        for i in 0..n {
            bdf.dy[i] = x[i] - c * (0..n).map(|j| jac[i * n + j] * x[j]).sum::<f64>();
        }
        bdf.solve_in_place();
        for (got, want) in bdf.dy.iter().zip(&x) {
            assert!((got - want).abs() < 1e-14, "{:?}", bdf.dy);
        }
    }

    #[test]
    fn lu_solve_on_the_packed_factors_solves_the_system() {
        let settings = Settings::default();
        let mut bdf = Bdf::new(&settings, 3, 0);
        // J such that I − 0.5 J = [[2, 1, 0], [0, 0, 3], [1, 4, 1]] (needs pivoting).
        let a = [2.0, 1.0, 0.0, 0.0, 0.0, 3.0, 1.0, 4.0, 1.0];
        for i in 0..3 {
            for j in 0..3 {
                let delta = if i == j { 1.0 } else { 0.0 };
                bdf.jac[i * 3 + j] = (delta - a[i * 3 + j]) / 0.5;
            }
        }
        bdf.factorize(0.5);
        let x = [1.0, -2.0, 0.5];
        for (i, b) in bdf.dy.iter_mut().enumerate() {
            *b = (0..3).map(|j| a[i * 3 + j] * x[j]).sum();
        }
        bdf.solve_in_place();
        for (got, want) in bdf.dy.iter().zip(&x) {
            assert!((got - want).abs() < 1e-14, "{:?}", bdf.dy);
        }
    }
}
