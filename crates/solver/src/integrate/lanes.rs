//! DOP853 on `L` independent lanes in lockstep: one vector instruction per `L` operating points.
//!
//! Why: one point's 12-stage step is a dependency chain (stage `s` needs `f` of stage `s − 1`),
//! which leaves most of a core's floating-point units idle (docs/performance.md, section 3).
//! Integrating `L` points at once — one per SIMD lane, e.g. 8 doubles in an AVX-512 register —
//! fills them: every stage combination and every model evaluation ([`LaneModel::rhs_lanes`])
//! serves all lanes with the same instructions.
//!
//! The promise: every lane follows, bit for bit, what the scalar [`Dop853`](super::dop853::Dop853)
//! does on that lane's model without switching events — the same step sizes, accept/reject
//! decisions, states, counters ([`Stats`]), stop reasons, landing on requested times (the
//! stretch rule, clipped steps and the PI memory rules), step budget per request and failure
//! rules. Rust never contracts `a·b + c` into an FMA, so doing the same IEEE operations in the
//! same order per lane is enough; the three compiled copies of the step loop ([`Kernels`])
//! differ only in register width. This is what lets a sweep write byte-identical results
//! whether or not its points were batched.
//!
//! Layout: component-major (structure of arrays) as [`LaneModel`]: the state is `y[i][l]`
//! (component `i`, lane `l`), the stages `k[s·dim + i][l]`. The stage states
//! `y + h Σ a_sj k_j` are loops over components × lanes with a per-lane `h[l]` and stage times
//! `t[l] + c_s h[l]`. The step control's two powers, `err^−EXPO` and `err_old^BETA`, are taken
//! for all lanes in one vectorised pass (`control::pow_pos_lanes`, bit for bit the scalar
//! integrator's `pow_pos`); the rest of it (step choice, clipping, accept/reject, PI memory)
//! runs per lane, in scalar code, after each vectorised attempt. The FSAL stage is evaluated for
//! all lanes (only accepted lanes commit it). Lanes without a request, or whose request stopped,
//! go through the vector step with `h = 0` on their own state and are ignored. The first step,
//! the start and the dense output are per-lane work through [`LaneModel::rhs_lane`], with the
//! formulas of the scalar integrator.
//!
//! Codegen: the row loops hide their index from the optimiser (`std::hint::black_box`);
//! otherwise LLVM vectorises them across rows with gathers instead of taking each `[f64; L]`
//! row as one vector. The error terms, whose two divisions per row are the slowest
//! instructions of the step, are computed only for rows some lane's step control sees.
//!
//! The step loop is compiled three times ([`Kernels`]); a model's `rhs_lanes` benefits from the
//! wider copies only if it is inlined into them, so lane models should mark it
//! `#[inline(always)]` (a separately compiled `rhs_lanes` runs at the baseline width: on a
//! Lorenz lane model that cost about 20% of the step).
//!
//! A lane may carry components that take no part in its step control (e.g. tangent vectors of
//! a variational system): with `err_dim < dim` the error norm, the first-step norms and the
//! finiteness checks of that lane see only its first `err_dim` components, so it follows a
//! scalar DOP853 of dimension `err_dim` exactly (the others are masked by a select, so a NaN
//! there cannot leak into the norm). This presumes, as any such split does, that the first
//! `err_dim` components of `f` do not depend on the others; the dense output of such a lane
//! covers only those components (its build is half the work for a state with one tangent).

use std::cell::RefCell;

use super::aligned::LineRows;
use super::control::pow_pos_lanes;
use super::dop853::tableau::{C, STAGES};
use super::dop853::{
    accepted_proposal, initial_choice, initial_trial, rejected_proposal, Row, BETA, ERR_OLD_MIN,
    EXPO, K_FSAL, K_MAIN, LAND_STRETCH, MAX_NONFINITE_TRIALS, R1, R10, R11, R13, R14, R15, R2, R3,
    R4, R5, R6, R7, R8, R9, RB, RBHH, RD, RE5, UROUND,
};
pub use super::Kernels;
use super::{DenseOutput, Settings, Stats, StopReason};
use crate::model::LaneModel;

/// Where a lane is in its current request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Request {
    /// No target: the lane is ignored by [`Dop853Lanes::run`].
    Idle,
    /// A target was set; the checks and the start of `advance_to` have not run yet.
    Pending,
    /// Stepping towards the target.
    Running,
}

/// The per-lane integrator state: what the scalar `Dop853` keeps between and within calls.
#[derive(Debug, Clone, Copy)]
struct LaneControl {
    t: f64,
    /// Error-controlled proposal for the next step (`0`: none yet).
    h_prop: f64,
    /// Error of the last accepted step (PI memory).
    err_old: f64,
    rejected_last: bool,
    /// `k_0` belongs to the current state.
    started: bool,
    /// Components that enter the error norm and the finiteness checks (`1..=dim`).
    err_dim: usize,
    stats: Stats,
    /// The requested time of the current request.
    target: f64,
    request: Request,
    /// Steps spent on the current request (its `max_steps` budget).
    steps: u64,
    /// Consecutive non-finite trials in the current request.
    nonfinite_trials: u32,
}

impl LaneControl {
    fn new(err_dim: usize) -> Self {
        LaneControl {
            t: 0.0,
            h_prop: 0.0,
            err_old: ERR_OLD_MIN,
            rejected_last: false,
            started: false,
            err_dim,
            stats: Stats::default(),
            target: 0.0,
            request: Request::Idle,
            steps: 0,
            nonfinite_trials: 0,
        }
    }
}

/// One lane's whole integrator state, to park a lane and continue it later exactly where it
/// was ([`Dop853Lanes::save_lane`], [`Dop853Lanes::restore_lane`]).
#[derive(Debug, Clone)]
pub struct LaneSnapshot {
    control: LaneControl,
    y: Vec<f64>,
    /// `k_0 = f(t, y)` (the FSAL stage of the last accepted step).
    k0: Vec<f64>,
}

impl LaneSnapshot {
    /// An empty snapshot for lanes of `dim` components (storage allocated here).
    pub fn new(dim: usize) -> Self {
        LaneSnapshot {
            control: LaneControl::new(dim),
            y: vec![0.0; dim],
            k0: vec![0.0; dim],
        }
    }

    /// Components per lane.
    pub fn dim(&self) -> usize {
        self.y.len()
    }
}

/// Per-lane vectors for the scalar parts (start, first step).
#[derive(Debug, Clone)]
struct LaneVectors {
    y: Vec<f64>,
    f0: Vec<f64>,
    f1: Vec<f64>,
    ytmp: Vec<f64>,
}

/// DOP853 on `L` lanes in lockstep; see the module docs. All scratch is allocated in
/// [`Dop853Lanes::new`]; the step loop allocates nothing.
#[derive(Debug, Clone)]
pub struct Dop853Lanes<const L: usize> {
    dim: usize,
    rtol: f64,
    atol: f64,
    h_max: f64,
    h_init: f64,
    max_steps: u64,
    lanes: [LaneControl; L],
    /// State `y[i][l]`.
    y: LineRows<L>,
    y_new: LineRows<L>,
    ytmp: LineRows<L>,
    /// Stages `k_0 … k_12`, `dim` rows each; `k_0 = f(t, y)` between steps.
    k: LineRows<L>,
    vectors: LaneVectors,
    /// The dense output of the current batch step, built for all lanes at once on the first
    /// evaluation any lane's observer asks for.
    dense: RefCell<DenseLanes<L>>,
    kernels: Kernels,
}

/// Scratch of the dense output of one batch step, for every lane at once: the three extra stages
/// and the interpolant's coefficients, component-major like the stages. Built lazily (the
/// first lane to evaluate builds all lanes, which costs three batched right-hand sides instead
/// of three scalar ones per lane); each lane that evaluates is charged its 3 evaluations, as
/// the scalar integrator charges a build.
#[derive(Debug, Clone)]
struct DenseLanes<const L: usize> {
    /// Components built (a requesting lane's `err_dim`); 0: not built for this step.
    built: usize,
    /// Lanes charged for the build in this step.
    charged: [bool; L],
    /// Each lane's step start and size in this step.
    t0: [f64; L],
    h: [f64; L],
    /// Stages 13, 14, 15, `dim` rows each.
    extra: LineRows<L>,
    /// `h·Σ d_4j k_j … h·Σ d_7j k_j`, `dim` rows each.
    cont: LineRows<L>,
    ytmp: LineRows<L>,
    /// Evaluations charged and not yet added to the lane's stats.
    evals: u64,
}

/// Outcome of one vectorised attempt, per lane.
struct Trials<const L: usize> {
    err: [f64; L],
    finite: [bool; L],
    /// The FSAL stage `f(t_new, y_new)` is finite (over the lane's `err_dim` components).
    fsal_finite: [bool; L],
}

/// `x` where `keep` is all ones, `+0.0` where it is zero: a select on the bits, so that the
/// compiler emits an `and` instead of a branch or a masked store.
#[inline(always)]
fn masked(x: f64, keep: u64) -> f64 {
    f64::from_bits(x.to_bits() & keep)
}

/// `0` for a finite `x`, NaN for ±∞ and NaN: summed over components, a finiteness test
/// without a branch per component.
#[inline(always)]
#[allow(clippy::eq_op)]
fn zero_if_finite(x: f64) -> f64 {
    x - x
}

/// All ones for the components `i < err_dim` a lane's step control sees, else zero.
#[inline(always)]
fn seen(i: usize, err_dim: usize) -> u64 {
    if i < err_dim {
        u64::MAX
    } else {
        0
    }
}

/// The row index `i`, hidden from the optimiser. Why: left visible, LLVM's loop vectoriser
/// vectorises the loops over rows *across* rows (an interleaved access of stride `L`, done
/// with gathers: hundreds of `vgatherqpd` in the AVX-512 copy) instead of taking each
/// `[f64; L]` row as the vector it is; an opaque index forbids that at the cost of one spill
/// per row.
#[inline(always)]
fn opaque(i: usize) -> usize {
    std::hint::black_box(i)
}

/// The stages named by `j` as slices of exactly `dim` rows each (stage `j` is rows
/// `j·dim .. (j + 1)·dim` of `k`). Their lengths are the same value `dim`, so that one bounds
/// check of a row index serves every stage.
#[inline(always)]
fn stage_rows<'a, const L: usize, const N: usize>(
    k: &'a [[f64; L]],
    j: &[usize; N],
    dim: usize,
) -> [&'a [[f64; L]]; N] {
    let mut ks: [&[[f64; L]]; N] = [&[]; N];
    for m in 0..N {
        ks[m] = &k[j[m] * dim..][..dim];
    }
    ks
}

/// `Σ_m a_m·k_{j_m}` at row `i` for every lane, summed in the row's order (`a_0·k_0` first,
/// then `+ a_1·k_1` …: the order of the scalar integrator's sums).
#[inline(always)]
fn row_sum<const L: usize, const N: usize>(
    ks: &[&[[f64; L]]; N],
    a: &[f64; N],
    i: usize,
) -> [f64; L] {
    let mut s = [0.0; L];
    let k0 = &ks[0][i];
    for l in 0..L {
        s[l] = a[0] * k0[l];
    }
    for m in 1..N {
        let km = &ks[m][i];
        for l in 0..L {
            s[l] = a[m].mul_add(km[l], s[l]);
        }
    }
    s
}

/// A stage state's row: `y + h·sum` per lane.
#[inline(always)]
fn stage_state<const L: usize>(out: &mut [f64; L], y: &[f64; L], h: &[f64; L], sum: &[f64; L]) {
    let mut r = [0.0; L];
    for l in 0..L {
        r[l] = h[l].mul_add(sum[l], y[l]);
    }
    *out = r;
}

/// One stage: `ytmp = y + h·Σ a_sj k_j` (per-lane `h`), then `f` at `t + c_s·h` into stage `s`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn eval_stage<M: LaneModel<L> + ?Sized, const L: usize, const N: usize>(
    model: &M,
    t: &[f64; L],
    h: &[f64; L],
    y: &[[f64; L]],
    k: &mut [[f64; L]],
    ytmp: &mut [[f64; L]],
    dim: usize,
    s: usize,
    row: &Row<N>,
) {
    let (done, rest) = k.split_at_mut(s * dim);
    let ks = stage_rows(done, &row.j, dim);
    let (y, out) = (&y[..dim], &mut ytmp[..dim]);
    // Two rows per iteration: each row's sum is a chain of dependent additions (its order is
    // fixed), so two independent chains side by side keep the adders busy.
    let pairs = dim / 2;
    for p in 0..pairs {
        let i = opaque(2 * p);
        let (s0, s1) = (row_sum(&ks, &row.a, i), row_sum(&ks, &row.a, i + 1));
        stage_state(&mut out[i], &y[i], h, &s0);
        stage_state(&mut out[i + 1], &y[i + 1], h, &s1);
    }
    if dim % 2 == 1 {
        let i = dim - 1;
        let sum = row_sum(&ks, &row.a, i);
        stage_state(&mut out[i], &y[i], h, &sum);
    }
    let mut ts = [0.0; L];
    for l in 0..L {
        ts[l] = t[l] + C[s] * h[l];
    }
    model.rhs_lanes(&ts, &ytmp[..dim], &mut rest[..dim]);
}

/// Running sums of the update pass ([`update_row`]), per lane.
struct ErrorSums<const L: usize> {
    /// `Σ (err5_i / sc_i)²` and `Σ (err3_i / sc_i)²` over the lane's `err_dim` components.
    e5sq: [f64; L],
    e3sq: [f64; L],
    /// `Σ (y1_i − y1_i)` over the same components: `0` while every `y1_i` is finite, NaN once
    /// one is not (the test without a branch per component).
    nonfinite: [f64; L],
}

/// The stages of the update pass: those of `y_new`, of the 5th-order error and of the
/// 3rd-order error's correction.
type UpdateStages<'a, const L: usize> = (
    [&'a [[f64; L]]; 8],
    [&'a [[f64; L]]; 8],
    [&'a [[f64; L]]; 3],
);

/// Row `i` of the update pass: `y_new = y + h·Σ b_j k_j`, both error estimators, and their
/// scaled squares added to the per-lane sums in component order (as in the scalar
/// integrator). Components past a lane's `err_dim` add an exact `+0.0`: the term's bits are
/// and-ed with a zero mask (a select without a branch or a masked store), so a NaN there stays
/// out.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn update_row<const L: usize>(
    y_new: &mut [f64; L],
    y0: &[f64; L],
    h: &[f64; L],
    ks: &UpdateStages<'_, L>,
    tol: (f64, f64),
    ed: &[usize; L],
    i: usize,
    sums: &mut ErrorSums<L>,
) {
    let (atol, rtol) = tol;
    let sb = row_sum(&ks.0, &RB.a, i);
    let s5 = row_sum(&ks.1, &RE5.a, i);
    let mut e3 = sb;
    for (km, &a) in ks.2.iter().zip(&RBHH.a) {
        let km = &km[i];
        for l in 0..L {
            e3[l] = (-a).mul_add(km[l], e3[l]);
        }
    }
    let mut y1 = [0.0; L];
    for l in 0..L {
        y1[l] = h[l].mul_add(sb[l], y0[l]);
        let sc = (atol + rtol * y0[l].abs().max(y1[l].abs())).max(f64::MIN_POSITIVE);
        let r5 = s5[l] / sc;
        let r3 = e3[l] / sc;
        let keep = seen(i, ed[l]);
        sums.e5sq[l] += masked(r5 * r5, keep);
        sums.e3sq[l] += masked(r3 * r3, keep);
        sums.nonfinite[l] += zero_if_finite(masked(y1[l], keep));
    }
    *y_new = y1;
}

/// The continuous extension of one lane's accepted step, borrowing the integrator's buffers;
/// the batch step's dense output is built on the first evaluation (of any lane).
struct LaneDense<'a, M: ?Sized, const L: usize> {
    model: &'a M,
    lane: usize,
    dim: usize,
    /// The lane's `err_dim`: the components the interpolant covers.
    n: usize,
    t0: f64,
    t1: f64,
    h: f64,
    y0: &'a [[f64; L]],
    y1: &'a [[f64; L]],
    k: &'a [[f64; L]],
    work: &'a RefCell<DenseLanes<L>>,
    kernels: Kernels,
}

/// Stage `j` at component row `i` (`j ≥ 13`: the dense-output stages in `extra`).
#[inline(always)]
fn stage_row<'a, const L: usize>(
    k: &'a [[f64; L]],
    extra: &'a [[f64; L]],
    dim: usize,
    j: usize,
    i: usize,
) -> &'a [f64; L] {
    if j < K_MAIN {
        &k[j * dim + i]
    } else {
        &extra[(j - K_MAIN) * dim + i]
    }
}

/// `Σ_m a_m·k_{j_m}` at component row `i` for every lane, in the row's order.
#[inline(always)]
fn stage_sum<const L: usize, const N: usize>(
    k: &[[f64; L]],
    extra: &[[f64; L]],
    dim: usize,
    row: &Row<N>,
    i: usize,
) -> [f64; L] {
    let first = stage_row(k, extra, dim, row.j[0], i);
    let mut s = [0.0; L];
    for l in 0..L {
        s[l] = row.a[0] * first[l];
    }
    for m in 1..N {
        let r = stage_row(k, extra, dim, row.j[m], i);
        for l in 0..L {
            s[l] = row.a[m].mul_add(r[l], s[l]);
        }
    }
    s
}

/// The three extra stages and the interpolant's coefficients of every lane (the scalar
/// `build`, per lane the same operations), over the first `n` components: interpolation is
/// component-wise, and those components of `f` do not depend on the others (what lets a lane
/// follow a scalar DOP853 of dimension `err_dim`). The model still gets whole states, their
/// other components taken from the step's start (their derivatives are not used).
#[inline(always)]
fn build_lanes<M: LaneModel<L> + ?Sized, const L: usize>(
    model: &M,
    w: &mut DenseLanes<L>,
    y0: &[[f64; L]],
    k: &[[f64; L]],
    dim: usize,
    n: usize,
) {
    let DenseLanes {
        extra,
        cont,
        ytmp,
        t0,
        h,
        ..
    } = w;
    ytmp[n..dim].copy_from_slice(&y0[n..dim]);
    for (s, row) in [(13, &R13), (14, &R14), (15, &R15)] {
        for i in 0..n {
            let i = opaque(i);
            let sum = stage_sum(k, extra, dim, row, i);
            let mut r = [0.0; L];
            for l in 0..L {
                r[l] = h[l].mul_add(sum[l], y0[i][l]);
            }
            ytmp[i] = r;
        }
        let mut ts = [0.0; L];
        for l in 0..L {
            ts[l] = t0[l] + C[s] * h[l];
        }
        let (_, rest) = extra.split_at_mut((s - K_MAIN) * dim);
        model.rhs_lanes(&ts, &ytmp[..dim], &mut rest[..dim]);
    }
    for (r, rd) in RD.iter().enumerate() {
        for i in 0..n {
            let i = opaque(i);
            let sum = stage_sum(k, extra, dim, rd, i);
            let mut c = [0.0; L];
            for l in 0..L {
                c[l] = h[l] * sum[l];
            }
            cont[r * dim + i] = c;
        }
    }
}

/// [`build_lanes`] compiled for AVX2 (the same operations, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn build_lanes_avx2<M: LaneModel<L> + ?Sized, const L: usize>(
    model: &M,
    w: &mut DenseLanes<L>,
    y0: &[[f64; L]],
    k: &[[f64; L]],
    dim: usize,
    n: usize,
) {
    build_lanes(model, w, y0, k, dim, n)
}

/// [`build_lanes`] compiled for AVX-512 (the same operations, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn build_lanes_avx512<M: LaneModel<L> + ?Sized, const L: usize>(
    model: &M,
    w: &mut DenseLanes<L>,
    y0: &[[f64; L]],
    k: &[[f64; L]],
    dim: usize,
    n: usize,
) {
    build_lanes(model, w, y0, k, dim, n)
}

impl<M: LaneModel<L> + ?Sized, const L: usize> LaneDense<'_, M, L> {
    /// Build the batch step's dense output over the first `n` components (all lanes).
    fn build(&self, w: &mut DenseLanes<L>, n: usize) {
        let (y0, k, dim) = (self.y0, self.k, self.dim);
        match self.kernels {
            // SAFETY: `kernels` is only ever set through `Kernels::usable`, which checks that
            // the running CPU has the copy's features.
            #[cfg(target_arch = "x86_64")]
            Kernels::Avx512 => unsafe { build_lanes_avx512(self.model, w, y0, k, dim, n) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Kernels::Avx2 => unsafe { build_lanes_avx2(self.model, w, y0, k, dim, n) },
            _ => build_lanes(self.model, w, y0, k, dim, n),
        }
        w.built = n;
    }
}

impl<M: LaneModel<L> + ?Sized, const L: usize> DenseOutput for LaneDense<'_, M, L> {
    fn t_start(&self) -> f64 {
        self.t0
    }
    fn t_end(&self) -> f64 {
        self.t1
    }
    /// Hairer's `contd8` per component, as the scalar integrator; writes the first
    /// `min(err_dim, y.len())` components and leaves the rest of `y` untouched.
    fn eval(&self, t: f64, y: &mut [f64]) {
        let mut w = self.work.borrow_mut();
        if w.built < self.n {
            self.build(&mut w, self.n);
        }
        let l = self.lane;
        if !w.charged[l] {
            w.charged[l] = true;
            w.evals += 3;
        }
        let (dim, h) = (self.dim, self.h);
        let s = (t - self.t0) / h;
        let s1 = 1.0 - s;
        let c = &w.cont[..4 * dim];
        for (i, out) in y.iter_mut().take(self.n).enumerate() {
            let (y0, y1) = (self.y0[i][l], self.y1[i][l]);
            let (k0, kf) = (self.k[i][l], self.k[K_FSAL * dim + i][l]);
            let r2 = y1 - y0;
            let r3 = h * k0 - r2;
            let r4 = r2 - h * kf - r3;
            let conpar =
                c[i][l] + s * (c[dim + i][l] + s1 * (c[2 * dim + i][l] + s * c[3 * dim + i][l]));
            *out = y0 + s * (r2 + s1 * (r3 + s * (r4 + s1 * conpar)));
        }
    }
}

impl<const L: usize> Dop853Lanes<L> {
    /// An integrator for `L` lanes of `dim` components, with the rtol, atol, h_max, h_init and
    /// max_steps of `settings` (as `Dop853`; the method and event fields are not used). All
    /// lanes start idle at `t = 0`, `y = 0`, `err_dim = dim`; call
    /// [`Dop853Lanes::reset_lane`] before setting a target.
    pub fn new(settings: &Settings, dim: usize) -> Self {
        Dop853Lanes {
            dim,
            rtol: settings.rtol,
            atol: settings.atol,
            h_max: if settings.h_max > 0.0 {
                settings.h_max
            } else {
                f64::INFINITY
            },
            h_init: settings.h_init,
            max_steps: settings.max_steps,
            lanes: [LaneControl::new(dim); L],
            y: LineRows::zeroed(dim),
            y_new: LineRows::zeroed(dim),
            ytmp: LineRows::zeroed(dim),
            k: LineRows::zeroed(K_MAIN * dim),
            vectors: LaneVectors {
                y: vec![0.0; dim],
                f0: vec![0.0; dim],
                f1: vec![0.0; dim],
                ytmp: vec![0.0; dim],
            },
            dense: RefCell::new(DenseLanes {
                built: 0,
                charged: [false; L],
                t0: [0.0; L],
                h: [0.0; L],
                extra: LineRows::zeroed(3 * dim),
                cont: LineRows::zeroed(4 * dim),
                ytmp: LineRows::zeroed(dim),
                evals: 0,
            }),
            kernels: Kernels::widest(),
        }
    }

    /// Components per lane.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Restart lane `lane` from `(t0, y0)` as `Stepper::reset`: counters cleared, step proposal
    /// and PI memory forgotten. Its error norm, first-step norms and finiteness checks use only
    /// the first `err_dim` components (clamped to `1..=dim`). The lane becomes idle.
    ///
    /// # Panics
    /// If `lane >= L` or `y0.len() != dim` (as `Stepper::reset`).
    pub fn reset_lane(&mut self, lane: usize, t0: f64, y0: &[f64], err_dim: usize) {
        assert_eq!(
            y0.len(),
            self.dim,
            "reset_lane: state of the wrong dimension"
        );
        let mut c = LaneControl::new(err_dim.clamp(self.dim.min(1), self.dim));
        c.t = t0;
        self.lanes[lane] = c;
        for (row, &v) in self.y.iter_mut().zip(y0) {
            row[lane] = v;
        }
    }

    /// Request: advance `lane` to exactly `t_end` (one `Stepper::advance_to` call, with its own
    /// `max_steps` budget). Replaces any request the lane still had.
    pub fn set_target(&mut self, lane: usize, t_end: f64) {
        let c = &mut self.lanes[lane];
        c.target = t_end;
        c.request = Request::Pending;
        c.steps = 0;
        c.nonfinite_trials = 0;
    }

    /// Current time of `lane`.
    pub fn t(&self, lane: usize) -> f64 {
        self.lanes[lane].t
    }

    /// Current state of `lane` into `out` (its first `min(dim, out.len())` components).
    pub fn y_into(&self, lane: usize, out: &mut [f64]) {
        for (o, row) in out.iter_mut().zip(self.y.iter()) {
            *o = row[lane];
        }
    }

    /// Component `i` of the state of `lane`.
    pub fn y_at(&self, lane: usize, i: usize) -> f64 {
        self.y[i][lane]
    }

    /// Counters of `lane` since its last reset.
    pub fn stats(&self, lane: usize) -> Stats {
        self.lanes[lane].stats
    }

    /// Whether `lane` has a request that has not stopped yet.
    pub fn is_active(&self, lane: usize) -> bool {
        self.lanes[lane].request != Request::Idle
    }

    /// The whole state of `lane` into `into` (resized to `dim` if needed): time, state, `k_0`,
    /// step proposal, PI memory, counters, `err_dim`, and the request it is in (if any, with
    /// the steps it has spent), so that [`Dop853Lanes::restore_lane`] continues exactly as if
    /// the lane had never been parked.
    pub fn save_lane(&self, lane: usize, into: &mut LaneSnapshot) {
        into.control = self.lanes[lane];
        into.y.resize(self.dim, 0.0);
        into.k0.resize(self.dim, 0.0);
        for i in 0..self.dim {
            into.y[i] = self.y[i][lane];
            into.k0[i] = self.k[i][lane];
        }
    }

    /// Put a saved lane state into `lane` (any lane of an integrator of the same `dim`).
    ///
    /// # Panics
    /// If `from` was saved from an integrator of another dimension.
    pub fn restore_lane(&mut self, lane: usize, from: &LaneSnapshot) {
        assert_eq!(
            from.dim(),
            self.dim,
            "restore_lane: snapshot of the wrong dimension"
        );
        self.lanes[lane] = from.control;
        for i in 0..self.dim {
            self.y[i][lane] = from.y[i];
            self.k[i][lane] = from.k0[i];
        }
    }

    /// Choose the compiled copy of the step loop; returns the one now in use (the next narrower
    /// one if the CPU lacks the requested features). All give the same numbers bit for bit.
    pub fn set_kernels(&mut self, k: Kernels) -> Kernels {
        self.kernels = k.usable();
        self.kernels
    }

    /// Advance every lane with a request until at least one of them stops (reached its target,
    /// or failed); returns `Some(reason)` for each lane that stopped in this call (they become
    /// idle) and `None` for the others. Lanes whose request stops at once (`t_end == t`,
    /// `t_end < t`, non-finite `t_end` or start state) are returned without any lane stepping.
    /// With no request at all, returns at once.
    ///
    /// `observer(lane, dense)` is called after each accepted step of each lane (lanes in index
    /// order), as `Stepper::advance_to`'s observer; evaluating `dense` builds that lane's dense
    /// output (3 right-hand sides, counted in its stats). The dense output covers the lane's
    /// first `err_dim` components: `eval` writes `min(err_dim, y.len())` values and leaves the
    /// rest of `y` untouched (a tangent outside the step control is not interpolated).
    pub fn run<M: LaneModel<L> + ?Sized>(
        &mut self,
        model: &M,
        observer: &mut dyn FnMut(usize, &dyn DenseOutput),
    ) -> [Option<StopReason>; L] {
        #[cfg(target_arch = "x86_64")]
        match self.kernels {
            // SAFETY: `kernels` is only ever set through `Kernels::usable`, which checks that
            // the running CPU has the copy's features.
            Kernels::Avx512 => return unsafe { self.run_avx512(model, observer) },
            // SAFETY: as above.
            Kernels::Avx2 => return unsafe { self.run_avx2(model, observer) },
            Kernels::Baseline => {}
        }
        self.run_body(model, observer)
    }

    /// [`Dop853Lanes::run_body`] compiled for AVX2 + FMA (the same operations, so the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn run_avx2<M: LaneModel<L> + ?Sized>(
        &mut self,
        model: &M,
        observer: &mut dyn FnMut(usize, &dyn DenseOutput),
    ) -> [Option<StopReason>; L] {
        self.run_body(model, observer)
    }

    /// [`Dop853Lanes::run_body`] compiled for AVX-512 (the same operations, so the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    fn run_avx512<M: LaneModel<L> + ?Sized>(
        &mut self,
        model: &M,
        observer: &mut dyn FnMut(usize, &dyn DenseOutput),
    ) -> [Option<StopReason>; L] {
        self.run_body(model, observer)
    }

    /// The body of [`Dop853Lanes::run`], inlined into each compiled copy: the scalar
    /// `Dop853::advance` per lane, with the attempt vectorised across lanes.
    #[inline(always)]
    fn run_body<M: LaneModel<L> + ?Sized>(
        &mut self,
        model: &M,
        observer: &mut dyn FnMut(usize, &dyn DenseOutput),
    ) -> [Option<StopReason>; L] {
        let mut out = [None; L];
        // The checks and the start of each new request, as at the top of `advance`.
        let mut stopped = false;
        for (l, o) in out.iter_mut().enumerate() {
            if self.lanes[l].request != Request::Pending {
                continue;
            }
            if let Some(r) = self.begin_request(model, l) {
                self.lanes[l].request = Request::Idle;
                *o = Some(r);
                stopped = true;
            }
        }
        if stopped {
            return out;
        }

        let dim = self.dim;
        loop {
            // Per lane: budget, step choice (landing on the target), too-small test.
            let mut h = [0.0; L];
            let mut t_new = [0.0; L];
            let mut clipped = [false; L];
            let mut stepping = [false; L];
            for l in 0..L {
                let c = &mut self.lanes[l];
                t_new[l] = c.t;
                if c.request != Request::Running {
                    continue;
                }
                if c.steps >= self.max_steps {
                    c.request = Request::Idle;
                    out[l] = Some(StopReason::MaxSteps);
                    stopped = true;
                    continue;
                }
                let remaining = c.target - c.t;
                let hp = c.h_prop.min(self.h_max);
                let (hl, tn, cl) = if c.t + LAND_STRETCH * hp >= c.target
                    && remaining <= self.h_max * (1.0 + 1e-9)
                {
                    (remaining, c.target, true)
                } else {
                    (hp, c.t + hp, false)
                };
                if !cl && (0.1 * hl <= UROUND * c.t.abs() || hl <= 0.0) {
                    c.request = Request::Idle;
                    out[l] = Some(StopReason::StepTooSmall);
                    stopped = true;
                    continue;
                }
                c.steps += 1;
                (h[l], t_new[l], clipped[l], stepping[l]) = (hl, tn, cl, true);
            }
            if !stepping.iter().any(|&s| s) {
                return out;
            }

            let trials = self.attempt(model, &h, &t_new);

            let Dop853Lanes {
                lanes,
                y,
                y_new,
                k,
                dense,
                h_max,
                kernels,
                ..
            } = &mut *self;
            let mut commit = [false; L];
            {
                // This step's dense output is not built yet; it starts from each lane's `t`.
                let d = dense.get_mut();
                d.built = 0;
                d.charged = [false; L];
                d.h = h;
                for (t0, c) in d.t0.iter_mut().zip(lanes.iter()) {
                    *t0 = c.t;
                }
            }
            let kernels = *kernels;
            // Both powers of the step control for all lanes in one vectorisable pass. Idle
            // lanes and non-finite trials (whose powers are not used) take 1, which keeps them
            // off the library path.
            let err_in: [f64; L] = std::array::from_fn(|l| {
                if stepping[l] & trials.finite[l] {
                    trials.err[l]
                } else {
                    1.0
                }
            });
            let inv_facs = pow_pos_lanes(&err_in, -EXPO);
            let err_olds: [f64; L] = std::array::from_fn(|l| lanes[l].err_old);
            let err_old_betas = pow_pos_lanes(&err_olds, BETA);
            for l in 0..L {
                if !stepping[l] {
                    continue;
                }
                let c = &mut lanes[l];
                let hl = h[l];
                c.stats.rhs_evals += (STAGES - 1) as u64;
                if !trials.finite[l] {
                    c.stats.rejected += 1;
                    c.nonfinite_trials += 1;
                    if c.nonfinite_trials > MAX_NONFINITE_TRIALS {
                        c.request = Request::Idle;
                        out[l] = Some(StopReason::NonFinite);
                        stopped = true;
                        continue;
                    }
                    c.h_prop = 0.25 * hl;
                    c.rejected_last = true;
                    continue;
                }
                c.nonfinite_trials = 0;
                let err = trials.err[l];
                let inv_fac = inv_facs[l];
                if err > 1.0 {
                    c.stats.rejected += 1;
                    c.h_prop = rejected_proposal(hl, inv_fac);
                    c.rejected_last = true;
                    continue;
                }

                // Accepted: the FSAL stage (already evaluated for every lane) must be finite.
                c.stats.rhs_evals += 1;
                if !trials.fsal_finite[l] {
                    c.request = Request::Idle;
                    out[l] = Some(StopReason::NonFinite);
                    stopped = true;
                    continue;
                }
                let (h_next, err_old) = accepted_proposal(
                    hl,
                    err,
                    inv_fac,
                    c.h_prop,
                    c.err_old,
                    err_old_betas[l],
                    c.rejected_last,
                    clipped[l] && hl < c.h_prop,
                    *h_max,
                );
                c.h_prop = h_next;
                c.err_old = err_old;
                c.rejected_last = false;
                c.stats.accepted += 1;

                {
                    let view = LaneDense {
                        model,
                        lane: l,
                        dim,
                        n: c.err_dim,
                        t0: c.t,
                        t1: t_new[l],
                        h: hl,
                        y0: &y[..],
                        y1: &y_new[..],
                        k: &k[..],
                        work: &*dense,
                        kernels,
                    };
                    observer(l, &view);
                }
                let dw = dense.get_mut();
                c.stats.rhs_evals += dw.evals;
                dw.evals = 0;

                // The state and `k_0` move on after the loop, for all accepted lanes at once
                // (each observer reads only its own lane, so the order does not matter).
                commit[l] = true;
                c.t = t_new[l];
                if clipped[l] {
                    c.request = Request::Idle;
                    out[l] = Some(StopReason::Reached);
                    stopped = true;
                }
            }
            if commit.iter().any(|&m| m) {
                let (k0, kf) = k.split_at_mut(K_FSAL * dim);
                let (y, y1, k0, kf) = (&mut y[..dim], &y_new[..dim], &mut k0[..dim], &kf[..dim]);
                for i in 0..dim {
                    let i = opaque(i);
                    let (yr, y1r, k0r, kfr) = (&mut y[i], &y1[i], &mut k0[i], &kf[i]);
                    for l in 0..L {
                        yr[l] = if commit[l] { y1r[l] } else { yr[l] };
                        k0r[l] = if commit[l] { kfr[l] } else { k0r[l] };
                    }
                }
            }
            if stopped {
                return out;
            }
        }
    }

    /// The top of `Dop853::advance` for lane `l`: the target checks, the start (`k_0`) and the
    /// first step. `Some(reason)` if the request stops here; else the lane is running.
    fn begin_request<M: LaneModel<L> + ?Sized>(
        &mut self,
        model: &M,
        l: usize,
    ) -> Option<StopReason> {
        let (t, t_end) = (self.lanes[l].t, self.lanes[l].target);
        if !t_end.is_finite() {
            return Some(StopReason::NonFinite);
        }
        if t_end == t {
            return Some(StopReason::Reached);
        }
        if t_end < t {
            return Some(StopReason::StepTooSmall);
        }
        if !self.lanes[l].started && !self.start_lane(model, l) {
            return Some(StopReason::NonFinite);
        }
        if self.lanes[l].h_prop <= 0.0 {
            self.lanes[l].h_prop = if self.h_init > 0.0 {
                self.h_init.min(self.h_max)
            } else {
                self.initial_step(model, l)
            };
        }
        let c = &mut self.lanes[l];
        c.request = Request::Running;
        c.steps = 0;
        c.nonfinite_trials = 0;
        None
    }

    /// `k_0 = f(t, y)` of lane `l`; `false` if the state or `f` is not finite.
    fn start_lane<M: LaneModel<L> + ?Sized>(&mut self, model: &M, l: usize) -> bool {
        let dim = self.dim;
        let v = &mut self.vectors;
        for (yi, row) in v.y.iter_mut().zip(self.y.iter()) {
            *yi = row[l];
        }
        let c = &mut self.lanes[l];
        model.rhs_lane(l, c.t, &v.y, &mut v.f0);
        c.stats.rhs_evals += 1;
        for (row, &f) in self.k[..dim].iter_mut().zip(&v.f0) {
            row[l] = f;
        }
        let ed = c.err_dim;
        if !v.y[..ed].iter().chain(&v.f0[..ed]).all(|x| x.is_finite()) {
            return false;
        }
        c.started = true;
        true
    }

    /// Hairer's initial step for lane `l` (the scalar `Dop853::initial_step`, norms over the
    /// first `err_dim` components).
    fn initial_step<M: LaneModel<L> + ?Sized>(&mut self, model: &M, l: usize) -> f64 {
        let (atol, rtol, h_max) = (self.atol, self.rtol, self.h_max);
        let v = &mut self.vectors;
        for (yi, row) in v.y.iter_mut().zip(self.y.iter()) {
            *yi = row[l];
        }
        for (fi, row) in v.f0.iter_mut().zip(self.k.iter()) {
            *fi = row[l];
        }
        let c = &mut self.lanes[l];
        let ed = c.err_dim;
        let (h, dnf) = initial_trial(&v.y[..ed], &v.f0[..ed], atol, rtol, h_max);
        for ((yt, &yi), &fi) in v.ytmp.iter_mut().zip(&v.y).zip(&v.f0) {
            *yt = yi + h * fi;
        }
        model.rhs_lane(l, c.t + h, &v.ytmp, &mut v.f1);
        c.stats.rhs_evals += 1;
        initial_choice(
            &v.y[..ed],
            &v.f0[..ed],
            &v.f1[..ed],
            h,
            dnf,
            atol,
            rtol,
            h_max,
        )
    }

    /// One step of per-lane size `h` from every lane's `(t, y)`: stages 1..11, `y_new`, the
    /// error estimate, and the FSAL stage `f(t_new, y_new)` into stage 12.
    #[inline(always)]
    fn attempt<M: LaneModel<L> + ?Sized>(
        &mut self,
        model: &M,
        h: &[f64; L],
        t_new: &[f64; L],
    ) -> Trials<L> {
        let dim = self.dim;
        let mut t = [0.0; L];
        let mut ed = [0usize; L];
        for l in 0..L {
            t[l] = self.lanes[l].t;
            ed[l] = self.lanes[l].err_dim;
        }
        let (y, k, yt) = (&self.y[..], &mut self.k[..], &mut self.ytmp[..]);
        eval_stage(model, &t, h, y, k, yt, dim, 1, &R1);
        eval_stage(model, &t, h, y, k, yt, dim, 2, &R2);
        eval_stage(model, &t, h, y, k, yt, dim, 3, &R3);
        eval_stage(model, &t, h, y, k, yt, dim, 4, &R4);
        eval_stage(model, &t, h, y, k, yt, dim, 5, &R5);
        eval_stage(model, &t, h, y, k, yt, dim, 6, &R6);
        eval_stage(model, &t, h, y, k, yt, dim, 7, &R7);
        eval_stage(model, &t, h, y, k, yt, dim, 8, &R8);
        eval_stage(model, &t, h, y, k, yt, dim, 9, &R9);
        eval_stage(model, &t, h, y, k, yt, dim, 10, &R10);
        eval_stage(model, &t, h, y, k, yt, dim, 11, &R11);

        // The update, both estimators and the sums of squares in one pass over the rows.
        let tol = (self.atol, self.rtol);
        let ks = (
            stage_rows(k, &RB.j, dim),
            stage_rows(k, &RE5.j, dim),
            stage_rows(k, &RBHH.j, dim),
        );
        let mut sums = ErrorSums {
            e5sq: [0.0; L],
            e3sq: [0.0; L],
            nonfinite: [0.0; L],
        };
        let (y0, y_new) = (&y[..dim], &mut self.y_new[..dim]);
        // Rows no lane's step control sees need only the update (their error terms would be
        // masked out): this saves the two divisions per row, the slowest instructions here.
        let seen_rows = ed.iter().copied().max().unwrap_or(0).min(dim);
        for i in 0..seen_rows {
            let i = opaque(i);
            update_row(&mut y_new[i], &y0[i], h, &ks, tol, &ed, i, &mut sums);
        }
        for i in seen_rows..dim {
            let i = opaque(i);
            let sb = row_sum(&ks.0, &RB.a, i);
            let (yi, out) = (&y0[i], &mut y_new[i]);
            for l in 0..L {
                out[l] = h[l].mul_add(sb[l], yi[l]);
            }
        }
        let ErrorSums {
            e5sq,
            e3sq,
            nonfinite,
        } = sums;
        let mut finite = [true; L];
        for l in 0..L {
            finite[l] = nonfinite[l] == 0.0;
        }
        model.rhs_lanes(
            t_new,
            &self.y_new[..dim],
            &mut k[K_FSAL * dim..K_MAIN * dim],
        );
        // The FSAL stage's finiteness for every lane at once (only accepted lanes look).
        let fsal = &k[K_FSAL * dim..][..seen_rows];
        let mut fsal_bad = [0.0; L];
        for i in 0..seen_rows {
            let i = opaque(i);
            for l in 0..L {
                fsal_bad[l] += zero_if_finite(masked(fsal[i][l], seen(i, ed[l])));
            }
        }
        let mut fsal_finite = [true; L];
        for l in 0..L {
            fsal_finite[l] = fsal_bad[l] == 0.0;
        }

        let mut err = [0.0; L];
        for l in 0..L {
            let deno = e5sq[l] + 0.01 * e3sq[l];
            let deno = if deno > 0.0 { deno } else { 1.0 };
            err[l] = h[l].abs() * e5sq[l] * (1.0 / (ed[l].max(1) as f64 * deno)).sqrt();
            finite[l] = finite[l] && err[l].is_finite();
        }
        Trials {
            err,
            finite,
            fsal_finite,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::bevel::BevelGear;
    use crate::model::lanes::BevelLanes;
    use crate::model::params::BevelParams;
    use crate::model::Model;

    /// 8 lanes of the paper model (ω_h = 1.5 … 1.85) from rest, as `benches/lanes.rs`.
    fn paper_lanes(tangent: bool) -> (Vec<BevelGear>, BevelLanes<8>) {
        let gears: Vec<BevelGear> = (0..8)
            .map(|i| {
                let mut p = BevelParams::preset("paper").unwrap();
                p.omega_h = 1.5 + 0.05 * i as f64;
                BevelGear::new(&p).unwrap()
            })
            .collect();
        let mut model = BevelLanes::<8>::new(&gears[0], tangent).unwrap();
        for (l, g) in gears.iter().enumerate() {
            model.set_lane(l, g).unwrap();
        }
        (gears, model)
    }

    /// Dense output of lanes with `err_dim` 14 of 28 (state plus a tangent outside the step
    /// control, as the batched analysis records): the samples equal, bit for bit, a scalar
    /// `Dop853` of dimension 14 on each lane's `BevelGear`, and `eval` leaves the components
    /// past `err_dim` of its buffer untouched.
    #[test]
    fn dense_output_over_err_dim_matches_scalar() {
        use crate::integrate::dop853::Dop853;
        use crate::integrate::Stepper;
        let settings = Settings::default();
        let (gears, model) = paper_lanes(true);
        let periods = 3;
        let samples_per_period = 7;
        // Scalar reference: samples at t = (j − ½)·T/7 of each lane's forcing period T (never
        // on a step's end, where rounding could put a sample in either step).
        let at = |j: usize, tp: f64| (j as f64 - 0.5) * tp / samples_per_period as f64;
        let mut want: Vec<Vec<Vec<u64>>> = Vec::new();
        for g in &gears {
            let tp = g.forcing_period().unwrap();
            let mut st = Dop853::new(&settings, 14, 0);
            st.reset(0.0, &[0.0; 14]);
            let mut out = Vec::new();
            let mut j = 1;
            let mut buf = [0.0; 14];
            for p in 1..=periods {
                st.advance_to(g, p as f64 * tp, &mut |d| {
                    while at(j, tp) <= d.t_end() {
                        d.eval(at(j, tp), &mut buf);
                        out.push(buf.iter().map(|v| v.to_bits()).collect());
                        j += 1;
                    }
                });
            }
            want.push(out);
        }
        let mut b = Dop853Lanes::<8>::new(&settings, 28);
        let mut y0 = [0.0; 28];
        y0[14] = 1.0;
        for kernels in [Kernels::Baseline, Kernels::Avx2, Kernels::Avx512] {
            b.set_kernels(kernels);
            let mut got: Vec<Vec<Vec<u64>>> = vec![Vec::new(); 8];
            let mut next = [1usize; 8];
            let mut k = [1usize; 8];
            for (l, g) in gears.iter().enumerate() {
                b.reset_lane(l, 0.0, &y0, 14);
                b.set_target(l, g.forcing_period().unwrap());
            }
            let mut live = 8;
            let mut buf = [f64::NAN; 28];
            while live > 0 {
                let stops = b.run(&model, &mut |l, d| {
                    let tp = gears[l].forcing_period().unwrap();
                    while at(next[l], tp) <= d.t_end() {
                        buf[14..].fill(-7.5);
                        d.eval(at(next[l], tp), &mut buf);
                        assert!(buf[14..].iter().all(|&v| v == -7.5), "past err_dim written");
                        got[l].push(buf[..14].iter().map(|v| v.to_bits()).collect());
                        next[l] += 1;
                    }
                });
                for (l, stop) in stops.iter().enumerate() {
                    if stop.is_some() {
                        if k[l] < periods {
                            k[l] += 1;
                            let tp = gears[l].forcing_period().unwrap();
                            b.set_target(l, k[l] as f64 * tp);
                        } else {
                            live -= 1;
                        }
                    }
                }
            }
            for l in 0..8 {
                assert_eq!(got[l].len(), periods * samples_per_period, "lane {l}");
                assert_eq!(got[l], want[l], "{kernels:?}, lane {l}");
            }
        }
    }

    /// Profiling driver, not a check: 8 paper lanes of 28 components (err_dim 14) for 50
    /// periods on the AVX2 copy (valgrind has no AVX-512). Prints the lane-steps, to divide
    /// callgrind's instruction count of `run_avx2` by:
    /// `valgrind --tool=callgrind --callgrind-out-file=/tmp/cg <lib test binary>
    /// integrate::lanes::tests::profile_driver --ignored --exact`.
    #[test]
    #[ignore]
    fn profile_driver() {
        let (gears, model) = paper_lanes(true);
        let mut b = Dop853Lanes::<8>::new(&Settings::default(), 28);
        b.set_kernels(Kernels::Avx2);
        let mut y0 = [0.0; 28];
        y0[14] = 1.0;
        let mut k = [1usize; 8];
        for (l, g) in gears.iter().enumerate() {
            b.reset_lane(l, 0.0, &y0, 14);
            b.set_target(l, g.forcing_period().unwrap());
        }
        let mut live = 8;
        while live > 0 {
            let stops = b.run(&model, &mut |_, _| {});
            for (l, stop) in stops.iter().enumerate() {
                if stop.is_some() {
                    if k[l] < 50 {
                        k[l] += 1;
                        b.set_target(l, k[l] as f64 * gears[l].forcing_period().unwrap());
                    } else {
                        live -= 1;
                    }
                }
            }
        }
        let steps: u64 = (0..8)
            .map(|l| b.stats(l).accepted + b.stats(l).rejected)
            .sum();
        println!("lane-steps: {steps}");
    }

    /// Every row buffer of the batch starts a cache line (`super::aligned`), also in a clone:
    /// with 8 lanes each row is then one line, and no AVX-512 access splits.
    #[test]
    fn lane_rows_start_on_cache_lines() {
        let b = Dop853Lanes::<8>::new(&Settings::default(), 14);
        let check = |b: &Dop853Lanes<8>| {
            let dense = b.dense.borrow();
            for (name, p) in [
                ("y", b.y.as_ptr()),
                ("y_new", b.y_new.as_ptr()),
                ("ytmp", b.ytmp.as_ptr()),
                ("k", b.k.as_ptr()),
                ("dense.extra", dense.extra.as_ptr()),
                ("dense.cont", dense.cont.as_ptr()),
                ("dense.ytmp", dense.ytmp.as_ptr()),
            ] {
                assert!((p as usize).is_multiple_of(64), "{name}");
            }
        };
        check(&b);
        check(&b.clone());
    }
}
