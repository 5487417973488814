//! Dormand–Prince 8(5,3): the explicit 12-stage 8th-order Runge–Kutta method of Hairer, Nørsett
//! and Wanner (Solving Ordinary Differential Equations I, 2nd ed., Sect. II.5 and II.10; the
//! DOP853 code).
//!
//! - Error estimate: the 5th- and 3rd-order embedded estimators combined as in DOP853,
//!   `err = |h|·E5² / sqrt(n·(E5² + 0.01·E3²))` with `E_q² = Σ_i (e_q,i / sc_i)²` and
//!   `sc_i = atol + rtol·max(|y0_i|, |y1_i|)`, so the estimate behaves like an 8th-order one.
//! - Step control: PI ("Lund") stabilisation as in DOP853: `fac = err^(1/8 − 0.2β) / err_old^β`
//!   with `β = 0.04`, safety `0.9`, new step within `[h/3, 6h]`; no growth right after a
//!   rejection. The powers are `control::pow_pos` (faithfully rounded, the same bits on every
//!   machine and in every lane of [`super::lanes`]), not libm's `pow`.
//! - First step: Hairer's `hinit` (an explicit Euler probe of the second derivative).
//! - FSAL: the last stage `f(t + h, y1)` is the next step's first.
//! - Dense output: the 7th-order continuous extension of DOP853 (3 extra stages). The extra
//!   stages are computed lazily, the first time the step's dense output is evaluated, so steps
//!   nobody interpolates cost 12 right-hand sides, not 15.
//! - Layout: all vectors live at a padded `stride` (whole blocks of 8), the stages in one buffer,
//!   and each tableau row is a fixed-length combination compiled with its coefficients as
//!   constants, so the stage, update and error loops are straight-line packed code without
//!   per-element bounds checks, in blocks of 4 components (baseline and AVX2 copies) or 8 (the
//!   AVX-512 copy, [`Kernels`]). Sums keep the tableau's order: the results are those of the
//!   plain loops, bit for bit, in every copy.
//! - Landing steps (clipped to a requested time) keep the previous proposal and leave the PI
//!   memory alone, so sampling does not change the step sequence beyond the landing steps.
//!
//! Landing on requested times and switching events follow the module docs of
//! [`super`](crate::integrate) and [`super::events`].

use std::cell::RefCell;

use super::aligned::LineBuf;
use super::control::pow_pos;
use super::events::{stage_rhs, EventLocator, StepVerdict};
use super::{DenseOutput, Kernels, Settings, Stats, Stepper, StopReason};
use crate::model::Model;

/// The DOP853 coefficients (facts from Hairer's published `dop853.f`, digits as printed there and
/// in SciPy's `dop853_coefficients.py`).
#[allow(clippy::excessive_precision)]
pub mod tableau {
    /// Nodes `c_i` (stages 0..11 of the method, 12 = the FSAL stage at `t + h`, 13..15 dense output).
    pub const C: [f64; 16] = [
        0.0,
        0.526001519587677318785587544488e-01,
        0.789002279381515978178381316732e-01,
        0.118350341907227396726757197510,
        0.281649658092772603273242802490,
        0.333333333333333333333333333333,
        0.25,
        0.307692307692307692307692307692,
        0.651282051282051282051282051282,
        0.6,
        0.857142857142857142857142857142,
        1.0,
        1.0,
        0.1,
        0.2,
        0.777777777777777777777777777778,
    ];
    /// Stage coefficients `a_ij`, nonzero entries `(j, a_ij)` of row `i` (row 12 is the weights `b`).
    pub const A: [&[(usize, f64)]; 16] = [
        &[],
        &[(0, 5.26001519587677318785587544488e-2)],
        &[
            (0, 1.97250569845378994544595329183e-2),
            (1, 5.91751709536136983633785987549e-2),
        ],
        &[
            (0, 2.95875854768068491816892993775e-2),
            (2, 8.87627564304205475450678981324e-2),
        ],
        &[
            (0, 2.41365134159266685502369798665e-1),
            (2, -8.84549479328286085344864962717e-1),
            (3, 9.24834003261792003115737966543e-1),
        ],
        &[
            (0, 3.7037037037037037037037037037e-2),
            (3, 1.70828608729473871279604482173e-1),
            (4, 1.25467687566822425016691814123e-1),
        ],
        &[
            (0, 3.7109375e-2),
            (3, 1.70252211019544039314978060272e-1),
            (4, 6.02165389804559606850219397283e-2),
            (5, -1.7578125e-2),
        ],
        &[
            (0, 3.70920001185047927108779319836e-2),
            (3, 1.70383925712239993810214054705e-1),
            (4, 1.07262030446373284651809199168e-1),
            (5, -1.53194377486244017527936158236e-2),
            (6, 8.27378916381402288758473766002e-3),
        ],
        &[
            (0, 6.24110958716075717114429577812e-1),
            (3, -3.36089262944694129406857109825),
            (4, -8.68219346841726006818189891453e-1),
            (5, 2.75920996994467083049415600797e1),
            (6, 2.01540675504778934086186788979e1),
            (7, -4.34898841810699588477366255144e1),
        ],
        &[
            (0, 4.77662536438264365890433908527e-1),
            (3, -2.48811461997166764192642586468),
            (4, -5.90290826836842996371446475743e-1),
            (5, 2.12300514481811942347288949897e1),
            (6, 1.52792336328824235832596922938e1),
            (7, -3.32882109689848629194453265587e1),
            (8, -2.03312017085086261358222928593e-2),
        ],
        &[
            (0, -9.3714243008598732571704021658e-1),
            (3, 5.18637242884406370830023853209),
            (4, 1.09143734899672957818500254654),
            (5, -8.14978701074692612513997267357),
            (6, -1.85200656599969598641566180701e1),
            (7, 2.27394870993505042818970056734e1),
            (8, 2.49360555267965238987089396762),
            (9, -3.0467644718982195003823669022),
        ],
        &[
            (0, 2.27331014751653820792359768449),
            (3, -1.05344954667372501984066689879e1),
            (4, -2.00087205822486249909675718444),
            (5, -1.79589318631187989172765950534e1),
            (6, 2.79488845294199600508499808837e1),
            (7, -2.85899827713502369474065508674),
            (8, -8.87285693353062954433549289258),
            (9, 1.23605671757943030647266201528e1),
            (10, 6.43392746015763530355970484046e-1),
        ],
        &[
            (0, 5.42937341165687622380535766363e-2),
            (5, 4.45031289275240888144113950566),
            (6, 1.89151789931450038304281599044),
            (7, -5.8012039600105847814672114227),
            (8, 3.1116436695781989440891606237e-1),
            (9, -1.52160949662516078556178806805e-1),
            (10, 2.01365400804030348374776537501e-1),
            (11, 4.47106157277725905176885569043e-2),
        ],
        &[
            (0, 5.61675022830479523392909219681e-2),
            (6, 2.53500210216624811088794765333e-1),
            (7, -2.46239037470802489917441475441e-1),
            (8, -1.24191423263816360469010140626e-1),
            (9, 1.5329179827876569731206322685e-1),
            (10, 8.20105229563468988491666602057e-3),
            (11, 7.56789766054569976138603589584e-3),
            (12, -8.298e-3),
        ],
        &[
            (0, 3.18346481635021405060768473261e-2),
            (5, 2.83009096723667755288322961402e-2),
            (6, 5.35419883074385676223797384372e-2),
            (7, -5.49237485713909884646569340306e-2),
            (10, -1.08347328697249322858509316994e-4),
            (11, 3.82571090835658412954920192323e-4),
            (12, -3.40465008687404560802977114492e-4),
            (13, 1.41312443674632500278074618366e-1),
        ],
        &[
            (0, -4.28896301583791923408573538692e-1),
            (5, -4.69762141536116384314449447206),
            (6, 7.68342119606259904184240953878),
            (7, 4.06898981839711007970213554331),
            (8, 3.56727187455281109270669543021e-1),
            (12, -1.39902416515901462129418009734e-3),
            (13, 2.9475147891527723389556272149),
            (14, -9.15095847217987001081870187138),
        ],
    ];
    /// 5th-order error estimator `(j, e_j)`.
    pub const E5: [(usize, f64); 8] = [
        (0, 0.1312004499419488073250102996e-1),
        (5, -0.1225156446376204440720569753e1),
        (6, -0.4957589496572501915214079952),
        (7, 0.1664377182454986536961530415e1),
        (8, -0.3503288487499736816886487290),
        (9, 0.3341791187130174790297318841),
        (10, 0.8192320648511571246570742613e-1),
        (11, -0.2235530786388629525884427845e-1),
    ];
    /// Dense output coefficients `d_4..d_7`, nonzero entries `(j, d_ij)` over the 16 stages.
    pub const D: [[(usize, f64); 12]; 4] = [
        [
            (0, -0.84289382761090128651353491142e1),
            (5, 0.56671495351937776962531783590),
            (6, -0.30689499459498916912797304727e1),
            (7, 0.23846676565120698287728149680e1),
            (8, 0.21170345824450282767155149946e1),
            (9, -0.87139158377797299206789907490),
            (10, 0.22404374302607882758541771650e1),
            (11, 0.63157877876946881815570249290),
            (12, -0.88990336451333310820698117400e-1),
            (13, 0.18148505520854727256656404962e2),
            (14, -0.91946323924783554000451984436e1),
            (15, -0.44360363875948939664310572000e1),
        ],
        [
            (0, 0.10427508642579134603413151009e2),
            (5, 0.24228349177525818288430175319e3),
            (6, 0.16520045171727028198505394887e3),
            (7, -0.37454675472269020279518312152e3),
            (8, -0.22113666853125306036270938578e2),
            (9, 0.77334326684722638389603898808e1),
            (10, -0.30674084731089398182061213626e2),
            (11, -0.93321305264302278729567221706e1),
            (12, 0.15697238121770843886131091075e2),
            (13, -0.31139403219565177677282850411e2),
            (14, -0.93529243588444783865713862664e1),
            (15, 0.35816841486394083752465898540e2),
        ],
        [
            (0, 0.19985053242002433820987653617e2),
            (5, -0.38703730874935176555105901742e3),
            (6, -0.18917813819516756882830838328e3),
            (7, 0.52780815920542364900561016686e3),
            (8, -0.11573902539959630126141871134e2),
            (9, 0.68812326946963000169666922661e1),
            (10, -0.10006050966910838403183860980e1),
            (11, 0.77771377980534432092869265740),
            (12, -0.27782057523535084065932004339e1),
            (13, -0.60196695231264120758267380846e2),
            (14, 0.84320405506677161018159903784e2),
            (15, 0.11992291136182789328035130030e2),
        ],
        [
            (0, -0.25693933462703749003312586129e2),
            (5, -0.15418974869023643374053993627e3),
            (6, -0.23152937917604549567536039109e3),
            (7, 0.35763911791061412378285349910e3),
            (8, 0.93405324183624310003907691704e2),
            (9, -0.37458323136451633156875139351e2),
            (10, 0.10409964950896230045147246184e3),
            (11, 0.29840293426660503123344363579e2),
            (12, -0.43533456590011143754432175058e2),
            (13, 0.96324553959188282948394950600e2),
            (14, -0.39177261675615439165231486172e2),
            (15, -0.14972683625798562581422125276e3),
        ],
    ];
    /// The 3rd-order weights `bhh` at stages 0, 8 and 11; `b − bhh` is the 3rd-order estimator.
    pub const BHH: [(usize, f64); 3] = [
        (0, 0.244094488188976377952755905512),
        (8, 0.733846688281611857341361741547),
        (11, 0.220588235294117647058823529412e-1),
    ];
    /// Stages of the method proper.
    pub const STAGES: usize = 12;
    /// Row of `A` holding the weights `b`.
    pub const B_ROW: usize = 12;
}

use tableau::{A, BHH, B_ROW, C, D, E5, STAGES};

/// Safety factor of the step-size proposal.
const SAFETY: f64 = 0.9;
/// PI stabilisation exponent (Hairer's `beta`).
pub(crate) const BETA: f64 = 0.04;
/// Exponent of the current error in the proposal.
pub(crate) const EXPO: f64 = 1.0 / 8.0 - BETA * 0.2;
/// Smallest ratio `h_new / h`.
const FAC_MIN: f64 = 0.333;
/// Largest ratio `h_new / h`.
const FAC_MAX: f64 = 6.0;
/// Floor of the remembered error (keeps the PI term bounded after tiny errors).
pub(crate) const ERR_OLD_MIN: f64 = 1e-4;
/// A step is too small when `0.1·h ≤ UROUND·|t|` (Hairer's test).
pub(crate) const UROUND: f64 = f64::EPSILON;
/// The last step towards a requested time may be stretched by up to 1% to avoid a sliver step.
pub(crate) const LAND_STRETCH: f64 = 1.01;
/// Consecutive trials with a non-finite result (each shrinking `h` fourfold) before giving up.
pub(crate) const MAX_NONFINITE_TRIALS: u32 = 8;
/// Stage vectors kept per step: the 12 stages and the FSAL stage `f(t + h, y1)` (index 12).
pub(crate) const K_MAIN: usize = 13;
/// Index of the FSAL stage.
pub(crate) const K_FSAL: usize = 12;

/// Scratch of the lazily built dense output of the current step.
/// Scratch of the lazily built dense output of the current step (also one lane's, in
/// [`super::lanes`]): built on the first evaluation after a step.
#[derive(Debug, Clone)]
pub(crate) struct DenseWork {
    /// Whether `cont` holds the current step's coefficients.
    pub(crate) ready: bool,
    /// The three extra stages (13, 14, 15), one row of components each.
    pub(crate) extra: LineBuf,
    /// `h·Σ d_4j k_j … h·Σ d_7j k_j`, one row of components each.
    pub(crate) cont: LineBuf,
    pub(crate) ytmp: LineBuf,
    /// Right-hand side evaluations spent building, not yet added to the stats.
    pub(crate) evals: u64,
}

/// The DOP853 integrator: state, scratch and step-control memory.
#[derive(Debug, Clone)]
pub struct Dop853 {
    dim: usize,
    /// `dim` rounded up to whole blocks: the length of `y`, `y_new`, `ytmp` and of each stage.
    stride: usize,
    rtol: f64,
    atol: f64,
    h_max: f64,
    h_init: f64,
    max_steps: u64,
    t: f64,
    y: LineBuf,
    y_new: LineBuf,
    ytmp: LineBuf,
    /// The scaled error terms `e5_i / sc_i` (first `stride`) and `e3_i / sc_i` of the last attempt.
    err_terms: LineBuf,
    /// Stages `k_0 … k_12`, `stride` each; `k_0 = f(t, y)` between steps.
    k: LineBuf,
    dense: RefCell<DenseWork>,
    events: EventLocator,
    /// The event sides at the start of the current step (frozen for its stages).
    sides: Vec<i8>,
    /// Whether stages use the frozen sides (events are located).
    freeze: bool,
    stats: Stats,
    /// `k_0` and the event sides belong to the current state.
    started: bool,
    /// Error-controlled proposal for the next step (`0`: none yet).
    h_prop: f64,
    /// Error of the last accepted step (PI memory).
    err_old: f64,
    rejected_last: bool,
    /// The compiled copy of the step loop that runs (one the CPU can execute).
    kernels: Kernels,
}

/// The continuous extension of one DOP853 step, borrowing the integrator's buffers.
struct StepDense<'a, M: ?Sized> {
    model: &'a M,
    dim: usize,
    stride: usize,
    t0: f64,
    t1: f64,
    h: f64,
    /// The step's start and end states and its stages, `stride` long each.
    y0: &'a [f64],
    y1: &'a [f64],
    k: &'a [f64],
    sides: Option<&'a [i8]>,
    work: &'a RefCell<DenseWork>,
    /// Evaluate with this copy (the integrator's step loop's).
    kernels: Kernels,
}

/// The nonzero entries of one tableau row as fixed-length arrays: the stage indices `j` and the
/// coefficients `a`, so that each row's combination is compiled with its length and indices as
/// constants (no inner branch, no per-entry bounds check).
pub(crate) struct Row<const N: usize> {
    pub(crate) j: [usize; N],
    pub(crate) a: [f64; N],
}

/// `entries` (one row of [`tableau`]) as a [`Row`]; a length mismatch fails at compile time.
const fn row<const N: usize>(entries: &[(usize, f64)]) -> Row<N> {
    assert!(entries.len() == N);
    let mut j = [0; N];
    let mut a = [0.0; N];
    let mut m = 0;
    while m < N {
        j[m] = entries[m].0;
        a[m] = entries[m].1;
        m += 1;
    }
    Row { j, a }
}

/// Rows 1..11 of `A` (the stages), the weights `b`, the estimators and the dense-output rows.
pub(crate) const R1: Row<1> = row(A[1]);
pub(crate) const R2: Row<2> = row(A[2]);
pub(crate) const R3: Row<2> = row(A[3]);
pub(crate) const R4: Row<3> = row(A[4]);
pub(crate) const R5: Row<3> = row(A[5]);
pub(crate) const R6: Row<4> = row(A[6]);
pub(crate) const R7: Row<5> = row(A[7]);
pub(crate) const R8: Row<6> = row(A[8]);
pub(crate) const R9: Row<7> = row(A[9]);
pub(crate) const R10: Row<8> = row(A[10]);
pub(crate) const R11: Row<9> = row(A[11]);
pub(crate) const RB: Row<8> = row(A[B_ROW]);
pub(crate) const RE5: Row<8> = row(&E5);
pub(crate) const RBHH: Row<3> = row(&BHH);
pub(crate) const R13: Row<8> = row(A[13]);
pub(crate) const R14: Row<8> = row(A[14]);
pub(crate) const R15: Row<8> = row(A[15]);
pub(crate) const RD: [Row<12>; 4] = [row(&D[0]), row(&D[1]), row(&D[2]), row(&D[3])];

/// Components combined per block: `B`, a const parameter of the loops below, is [`NARROW`] in
/// the baseline and AVX2 copies (one or two registers per block) and [`WIDE`] in the AVX-512 copy
/// (one register). The combinations run over whole blocks only: fixed-length straight-line code
/// that the compiler packs into vector arithmetic, with one bounds check per stage and block.
/// Every buffer holds its vectors at a `stride` that is `dim` rounded up to whole blocks of
/// [`WIDE`] (the padding stays zero), so either width fits; a loop of width `B` covers the
/// first [`span`]`::<B>(dim)` components only (a blocked 28-component state is 28 long in
/// blocks of 4, not 32). The AVX2 copy with blocks of 8 ran the paper sweep 6–30 % slower
/// (docs/performance.md, section 5).
const NARROW: usize = 4;
/// See [`NARROW`].
const WIDE: usize = 8;

/// `dim` rounded up to whole blocks of [`WIDE`]: the buffers' stride.
fn padded(dim: usize) -> usize {
    span::<WIDE>(dim)
}

/// `dim` rounded up to whole blocks of `B`: the components a loop of width `B` covers.
#[inline(always)]
const fn span<const B: usize>(dim: usize) -> usize {
    dim.div_ceil(B) * B
}

/// Stage `j` (`stride` long): from `k_main` for `j < K_MAIN`, else from `k_extra` (the
/// dense-output stages). Inlined with a constant `j`, so the branch folds away.
#[inline(always)]
fn stage_vec<'a>(k_main: &'a [f64], k_extra: &'a [f64], j: usize, stride: usize) -> &'a [f64] {
    if j < K_MAIN {
        &k_main[j * stride..(j + 1) * stride]
    } else {
        &k_extra[(j - K_MAIN) * stride..(j - K_MAIN + 1) * stride]
    }
}

/// The stage vectors named by a row's indices `j`. A plain loop rather than `array::from_fn`,
/// whose (fallible) closure was not always inlined and then cost a call per stage.
#[inline(always)]
fn stage_vecs<'a, const N: usize>(
    k_main: &'a [f64],
    k_extra: &'a [f64],
    j: &[usize; N],
    stride: usize,
) -> [&'a [f64]; N] {
    let mut ks: [&[f64]; N] = [&[]; N];
    for m in 0..N {
        ks[m] = stage_vec(k_main, k_extra, j[m], stride);
    }
    ks
}

/// Block `b` of each of `vs` (a plain loop, as in [`stage_vecs`]).
#[inline(always)]
fn blocks<'a, const B: usize, const N: usize>(vs: &[&'a [f64]; N], b: usize) -> [&'a [f64; B]; N] {
    let mut out: [&[f64; B]; N] = [&[0.0; B]; N];
    for m in 0..N {
        out[m] = block(vs[m], b);
    }
    out
}

/// Block `b` of `v`.
#[inline(always)]
fn block<const B: usize>(v: &[f64], b: usize) -> &[f64; B] {
    v[b * B..(b + 1) * B]
        .try_into()
        .expect("a range of B elements")
}

/// `Σ_m a_m·k_{j_m}` over block `b`, summed in the row's order (the rounding of a plain loop).
/// All stage blocks are fetched (and bounds-checked) first, so the arithmetic is one basic
/// block.
#[inline(always)]
fn block_sum<const B: usize, const N: usize>(ks: &[&[f64]; N], a: &[f64; N], b: usize) -> [f64; B] {
    let kb = blocks::<B, N>(ks, b);
    let mut s = [0.0; B];
    for l in 0..B {
        s[l] = a[0] * kb[0][l];
    }
    for m in 1..N {
        for l in 0..B {
            s[l] = a[m].mul_add(kb[m][l], s[l]);
        }
    }
    s
}

/// `out = y + h·Σ_m a_m·k_{j_m}` for one tableau row (`y = None`: `out = h·Σ …`), over the
/// first [`span`]`::<B>(dim)` components of `out` (whose length is the stride).
#[inline(always)]
fn combine<const B: usize, const N: usize>(
    out: &mut [f64],
    y: Option<&[f64]>,
    h: f64,
    row: &Row<N>,
    k_main: &[f64],
    k_extra: &[f64],
    dim: usize,
) {
    let stride = out.len();
    let ks = stage_vecs(k_main, k_extra, &row.j, stride);
    let out = &mut out[..span::<B>(dim)];
    let len = out.len();
    match y {
        Some(y) => {
            for (b, (o, yb)) in out
                .chunks_exact_mut(B)
                .zip(y[..len].chunks_exact(B))
                .enumerate()
            {
                // All loads before the store: the packing must not depend on `out` and `y`
                // being distinct (the compiler cannot see that once this is inlined).
                let s = block_sum::<B, N>(&ks, &row.a, b);
                let yb = block::<B>(yb, 0);
                let mut r = [0.0; B];
                for l in 0..B {
                    r[l] = h.mul_add(s[l], yb[l]);
                }
                o.copy_from_slice(&r);
            }
        }
        None => {
            for (b, o) in out.chunks_exact_mut(B).enumerate() {
                let s = block_sum::<B, N>(&ks, &row.a, b);
                let mut r = [0.0; B];
                for l in 0..B {
                    r[l] = h * s[l];
                }
                o.copy_from_slice(&r);
            }
        }
    }
}

/// One stage of a step: its state from the stages before it (`row`), then `f` into stage `s`.
/// `y`, `ytmp` and the stages are `stride` long; the model sees the first `dim` components.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn eval_stage<M: Model + ?Sized, const B: usize, const N: usize>(
    model: &M,
    sides: Option<&[i8]>,
    t: f64,
    h: f64,
    y: &[f64],
    k: &mut [f64],
    ytmp: &mut [f64],
    dim: usize,
    s: usize,
    row: &Row<N>,
) {
    let stride = ytmp.len();
    let (done, rest) = k.split_at_mut(s * stride);
    combine::<B, N>(ytmp, Some(y), h, row, done, &[], dim);
    stage_rhs(model, sides, t + C[s] * h, &ytmp[..dim], &mut rest[..dim]);
}

impl<M: Model + ?Sized> StepDense<'_, M> {
    /// The three extra stages and the coefficients of the 7th-order interpolant.
    #[inline(always)]
    fn build<const B: usize>(&self, w: &mut DenseWork) {
        let (dim, stride) = (self.dim, self.stride);
        let DenseWork {
            extra, cont, ytmp, ..
        } = w;
        let (t0, h, y0, k) = (self.t0, self.h, self.y0, self.k);
        let (model, sides) = (self.model, self.sides);
        combine::<B, 8>(ytmp, Some(y0), h, &R13, k, extra, dim);
        stage_rhs(
            model,
            sides,
            t0 + C[13] * h,
            &ytmp[..dim],
            &mut extra[..dim],
        );
        combine::<B, 8>(ytmp, Some(y0), h, &R14, k, extra, dim);
        let e = &mut extra[stride..stride + dim];
        stage_rhs(model, sides, t0 + C[14] * h, &ytmp[..dim], e);
        combine::<B, 8>(ytmp, Some(y0), h, &R15, k, extra, dim);
        let e = &mut extra[2 * stride..2 * stride + dim];
        stage_rhs(model, sides, t0 + C[15] * h, &ytmp[..dim], e);
        for (c, rd) in cont.chunks_exact_mut(stride).zip(&RD) {
            combine::<B, 12>(c, None, h, rd, k, extra, dim);
        }
        w.evals += 3;
        w.ready = true;
    }
}

impl<M: Model + ?Sized> DenseOutput for StepDense<'_, M> {
    fn t_start(&self) -> f64 {
        self.t0
    }
    fn t_end(&self) -> f64 {
        self.t1
    }
    fn eval(&self, t: f64, y: &mut [f64]) {
        // SAFETY (both): `kernels` is copied from the integrator, which sets it only through
        // `Kernels::usable`, i.e. to a copy the running CPU can execute.
        #[cfg(target_arch = "x86_64")]
        match self.kernels {
            Kernels::Avx512 => return unsafe { self.eval_avx512(t, y) },
            Kernels::Avx2 => return unsafe { self.eval_avx2(t, y) },
            Kernels::Baseline => {}
        }
        self.eval_at::<NARROW>(t, y)
    }
    fn ends(&self) -> Option<[&[f64]; 4]> {
        let (dim, stride) = (self.dim, self.stride);
        Some([
            &self.y0[..dim],
            &self.k[..dim],
            &self.y1[..dim],
            &self.k[K_FSAL * stride..K_FSAL * stride + dim],
        ])
    }
    fn eval_component(&self, t: f64, c: usize, _y: &mut [f64]) -> f64 {
        // SAFETY (both): as in `eval`.
        #[cfg(target_arch = "x86_64")]
        match self.kernels {
            Kernels::Avx512 => return unsafe { self.component_avx512(t, c) },
            Kernels::Avx2 => return unsafe { self.component_avx2(t, c) },
            Kernels::Baseline => {}
        }
        self.component_at::<NARROW>(t, c)
    }
}

impl<M: Model + ?Sized> StepDense<'_, M> {
    /// [`StepDense::eval_at`] (and the lazy build) compiled for AVX2 + FMA: the same numbers,
    /// as for [`Dop853::advance_avx2`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn eval_avx2(&self, t: f64, y: &mut [f64]) {
        self.eval_at::<NARROW>(t, y)
    }

    /// [`StepDense::eval_at`] compiled for AVX-512, in blocks of [`WIDE`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    fn eval_avx512(&self, t: f64, y: &mut [f64]) {
        self.eval_at::<WIDE>(t, y)
    }

    /// [`StepDense::component_at`] compiled as [`StepDense::eval_avx2`] is.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn component_avx2(&self, t: f64, c: usize) -> f64 {
        self.component_at::<NARROW>(t, c)
    }

    /// [`StepDense::component_at`] compiled as [`StepDense::eval_avx512`] is.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    fn component_avx512(&self, t: f64, c: usize) -> f64 {
        self.component_at::<WIDE>(t, c)
    }

    /// Component `c` of the interpolant at `t`: [`StepDense::eval_at`]'s formula for one
    /// component, operation for operation, so the same number.
    #[inline(always)]
    fn component_at<const B: usize>(&self, t: f64, c: usize) -> f64 {
        let mut w = self.work.borrow_mut();
        if !w.ready {
            self.build::<B>(&mut w);
        }
        let (h, stride) = (self.h, self.stride);
        let s = (t - self.t0) / h;
        let s1 = 1.0 - s;
        let cc = &w.cont;
        let (y0, y1) = (self.y0[c], self.y1[c]);
        let (k0, kf) = (self.k[c], self.k[K_FSAL * stride + c]);
        let cont = [
            cc[c],
            cc[stride + c],
            cc[2 * stride + c],
            cc[3 * stride + c],
        ];
        contd8(y0, y1, k0, kf, cont, h, s, s1)
    }

    /// The interpolant at `t`, block by block (Hairer's `contd8` formula per component).
    #[inline(always)]
    fn eval_at<const B: usize>(&self, t: f64, y: &mut [f64]) {
        let mut w = self.work.borrow_mut();
        if !w.ready {
            self.build::<B>(&mut w);
        }
        let (dim, stride) = (self.dim, self.stride);
        let h = self.h;
        let s = (t - self.t0) / h;
        let s1 = 1.0 - s;
        let c = &w.cont[..4 * stride];
        let (y0, y1) = (&self.y0[..stride], &self.y1[..stride]);
        let k0 = &self.k[..stride];
        let kf = &self.k[K_FSAL * stride..(K_FSAL + 1) * stride];
        for (b, out) in y[..dim].chunks_mut(B).enumerate() {
            let (y0b, y1b) = (block::<B>(y0, b), block::<B>(y1, b));
            let (k0b, kfb) = (block::<B>(k0, b), block::<B>(kf, b));
            let cb = [
                block::<B>(c, b),
                block::<B>(&c[stride..], b),
                block::<B>(&c[2 * stride..], b),
                block::<B>(&c[3 * stride..], b),
            ];
            let mut r = [0.0; B];
            for l in 0..B {
                let c = [cb[0][l], cb[1][l], cb[2][l], cb[3][l]];
                r[l] = contd8(y0b[l], y1b[l], k0b[l], kfb[l], c, h, s, s1);
            }
            out.copy_from_slice(&r[..out.len()]);
        }
    }
}

/// Hairer's `contd8` for one component at `s = (t − t0)/h` (`s1 = 1 − s`): the step's ends
/// `y0`, `y1`, their slopes `k0`, `kf` and the four interpolation coefficients `c`. One formula
/// for the whole-state and the one-component evaluation, so they agree bit for bit.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn contd8(y0: f64, y1: f64, k0: f64, kf: f64, c: [f64; 4], h: f64, s: f64, s1: f64) -> f64 {
    let r2 = y1 - y0;
    let r3 = h * k0 - r2;
    let r4 = r2 - h * kf - r3;
    let conpar = c[0] + s * (c[1] + s1 * (c[2] + s * c[3]));
    y0 + s * (r2 + s1 * (r3 + s * (r4 + s1 * conpar)))
}

/// The step control shared by [`Dop853`] and the lane batch ([`super::lanes`]), so that the two
/// cannot drift apart: after a rejected step of size `h` with `inv_fac = err^−EXPO`, the step
/// to try next (shrink at most threefold, no PI memory update). Hairer's
/// `h / min(1/FAC_MIN, err^EXPO/SAFETY)` as a product with the power of `−EXPO`: the scalar
/// step waits for this value, and a multiplication has a third of a division's latency.
#[inline(always)]
pub(crate) fn rejected_proposal(h: f64, inv_fac: f64) -> f64 {
    h * FAC_MIN.max(SAFETY * inv_fac)
}

/// After an accepted step of size `h` with error `err` (`inv_fac = err^−EXPO`, `err_old_beta =
/// err_old^BETA`, both by [`pow_pos`], which the lane batch takes for all lanes at once): the
/// next proposal and the new PI memory. The ratio `h_new/h = SAFETY·err^−EXPO·err_old^BETA`
/// clamped to `[FAC_MIN, FAC_MAX]` (Hairer's `1/fac`), in products for the reason given at
/// [`rejected_proposal`]: only `inv_fac` comes from this step, so one multiplication, the
/// clamp and the product with `h` stand between the error and the next step (three divisions
/// before; the scalar loop ran 4 % faster per point without them).
/// `landing`: the step was shortened to land on a
/// requested time (`h < h_prop`); then the next one tries at least the proposal from before,
/// and the shortened step's (small) error stays out of the PI memory, which keeps that of the
/// last full step.
/// Remembering it disturbed the following steps: on the paper model at ω_h = 1.5 sampled every
/// period, 3 of 18 attempts per period were rejected against 1.9 of 16.4 in one call (test
/// `landing_on_section_times_keeps_the_step_sequence`, tests/integrators.rs).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn accepted_proposal(
    h: f64,
    err: f64,
    inv_fac: f64,
    h_prop: f64,
    err_old: f64,
    err_old_beta: f64,
    rejected_last: bool,
    landing: bool,
    h_max: f64,
) -> (f64, f64) {
    let ratio = (inv_fac * (SAFETY * err_old_beta)).clamp(FAC_MIN, FAC_MAX);
    if landing {
        ((h * ratio).min(h_max).max(h_prop), err_old)
    } else {
        let mut h_next = (h * ratio).min(h_max);
        if rejected_last {
            h_next = h_next.min(h);
        }
        (h_next, err.max(ERR_OLD_MIN))
    }
}

/// Hairer's initial step, first half: the trial `h` with `h·|f| ≈ 0.01·|y|` in the scaled norm
/// (capped by `h_max`), and `|f|²` in that norm, over the components of `y` and `f0`.
pub(crate) fn initial_trial(y: &[f64], f0: &[f64], atol: f64, rtol: f64, h_max: f64) -> (f64, f64) {
    let mut dnf = 0.0;
    let mut dny = 0.0;
    for (&yi, &fi) in y.iter().zip(f0) {
        let sk = atol + rtol * yi.abs();
        dnf += (fi / sk).powi(2);
        dny += (yi / sk).powi(2);
    }
    let h = if dnf <= 1e-10 || dny <= 1e-10 {
        1e-6
    } else {
        (dny / dnf).sqrt() * 0.01
    };
    (h.min(h_max), dnf)
}

/// Hairer's initial step, second half: from `f1 = f(t + h, y + h·f0)` of the trial `h`, the step
/// with `h^8 · max(|f|, |f'|) ≈ 0.01`, over the components of `y`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn initial_choice(
    y: &[f64],
    f0: &[f64],
    f1: &[f64],
    h: f64,
    dnf: f64,
    atol: f64,
    rtol: f64,
    h_max: f64,
) -> f64 {
    let mut der2 = 0.0;
    for i in 0..y.len() {
        let sk = atol + rtol * y[i].abs();
        der2 += ((f1[i] - f0[i]) / sk).powi(2);
    }
    let der2 = der2.sqrt() / h;
    let der12 = der2.max(dnf.sqrt());
    let h1 = if der12.is_finite() && der12 > 1e-15 {
        (0.01 / der12).powf(1.0 / 8.0)
    } else {
        (h * 1e-3).max(1e-6)
    };
    let h = (100.0 * h).min(h1).min(h_max);
    if h.is_finite() && h > 0.0 {
        h
    } else {
        1e-6_f64.min(h_max)
    }
}

/// Outcome of one step attempt.
struct Trial {
    err: f64,
    finite: bool,
}

impl Dop853 {
    /// An integrator for `dim` components and `n_events` event functions, with all scratch
    /// allocated here. Call [`Stepper::reset`] before the first [`Stepper::advance_to`].
    pub fn new(settings: &Settings, dim: usize, n_events: usize) -> Self {
        let stride = padded(dim);
        Dop853 {
            dim,
            stride,
            rtol: settings.rtol,
            atol: settings.atol,
            h_max: if settings.h_max > 0.0 {
                settings.h_max
            } else {
                f64::INFINITY
            },
            h_init: settings.h_init,
            max_steps: settings.max_steps,
            t: 0.0,
            y: LineBuf::zeroed(stride),
            y_new: LineBuf::zeroed(stride),
            ytmp: LineBuf::zeroed(stride),
            err_terms: LineBuf::zeroed(2 * stride),
            k: LineBuf::zeroed(K_MAIN * stride),
            dense: RefCell::new(DenseWork {
                ready: false,
                extra: LineBuf::zeroed(3 * stride),
                cont: LineBuf::zeroed(4 * stride),
                ytmp: LineBuf::zeroed(stride),
                evals: 0,
            }),
            events: EventLocator::new(dim, n_events, settings.locate_events)
                .with_dips(settings.grazing_events),
            sides: vec![0; n_events],
            freeze: settings.locate_events && n_events > 0,
            stats: Stats::default(),
            started: false,
            h_prop: 0.0,
            err_old: ERR_OLD_MIN,
            rejected_last: false,
            kernels: Kernels::widest(),
        }
    }

    /// Choose the widest copy of the step loop the CPU can run (`true`, the default:
    /// [`Kernels::widest`], AVX-512, else AVX2 + FMA, within [`Kernels::limit`]) or the
    /// baseline x86-64 one; returns whether a wide copy is now in use.
    /// All give the same numbers bit for bit: this exists to test that and to measure the
    /// difference.
    pub fn set_wide_kernels(&mut self, on: bool) -> bool {
        let k = if on {
            Kernels::widest()
        } else {
            Kernels::Baseline
        };
        self.set_kernels(k) != Kernels::Baseline
    }

    /// Run the copy `k` of the step loop, or the widest narrower one the CPU can execute;
    /// returns the copy now in use (the same numbers in each, as for `set_wide_kernels`).
    pub fn set_kernels(&mut self, k: Kernels) -> Kernels {
        self.kernels = k.usable();
        self.kernels
    }

    /// The copy of the step loop in use.
    pub fn kernels(&self) -> Kernels {
        self.kernels
    }

    /// The step size the next step will try (before clipping to a requested time); `0` before
    /// the first step.
    pub fn proposed_step(&self) -> f64 {
        self.h_prop
    }

    /// `f(t, y)` into `k_0` and the event sides; `false` if the state or `f` is not finite.
    fn start<M: Model + ?Sized>(&mut self, model: &M) -> bool {
        let dim = self.dim;
        model.rhs(self.t, &self.y[..dim], &mut self.k[..dim]);
        self.stats.rhs_evals += 1;
        if !self.y[..dim]
            .iter()
            .chain(&self.k[..dim])
            .all(|v| v.is_finite())
        {
            return false;
        }
        self.events.start(model, self.t, &self.y[..dim]);
        if self.freeze {
            // `k_0` is on these sides (they are the state's own).
            self.sides.copy_from_slice(self.events.sides());
        }
        self.started = true;
        true
    }

    /// Hairer's initial step: `h` with `h^8 · max(|f|, |f'|) ≈ 0.01` in the scaled norm.
    fn initial_step<M: Model + ?Sized>(&mut self, model: &M) -> f64 {
        let dim = self.dim;
        if self.freeze {
            self.sides.copy_from_slice(self.events.sides());
        }
        let (f0, rest) = self.k.split_at_mut(self.stride);
        let (f0, f1) = (&f0[..dim], &mut rest[..dim]);
        let (atol, rtol, h_max) = (self.atol, self.rtol, self.h_max);
        let (h, dnf) = initial_trial(&self.y[..dim], f0, atol, rtol, h_max);
        for ((yt, &yi), &fi) in self.ytmp.iter_mut().zip(self.y.iter()).zip(f0.iter()) {
            *yt = yi + h * fi;
        }
        let sides = self.freeze.then_some(&self.sides[..]);
        stage_rhs(model, sides, self.t + h, &self.ytmp[..dim], f1);
        self.stats.rhs_evals += 1;
        initial_choice(&self.y[..dim], f0, f1, h, dnf, atol, rtol, h_max)
    }

    /// One step of size `h` from `(t, y)`: stages 1..11, `y_new`, and the error estimate.
    #[inline(always)]
    fn attempt<const B: usize, M: Model + ?Sized>(&mut self, model: &M, h: f64) -> Trial {
        let (dim, stride) = (self.dim, self.stride);
        if self.freeze && self.events.sides() != &self.sides[..] {
            // An event was committed since `k_0` was evaluated (the FSAL stage of a step on
            // the old branch): this step's stages run on the new branch, so its first stage
            // must too. The state's field is continuous at a kink, but a variational system's
            // is not (J jumps there): the old branch's derivative, reused, would be an O(1)
            // inconsistency in the tangents' first stage, an O(h) error estimate, and some
            // twenty rejections down to h ≈ 1e-8 after every event.
            self.sides.copy_from_slice(self.events.sides());
            stage_rhs(
                model,
                Some(&self.sides[..]),
                self.t,
                &self.y[..dim],
                &mut self.k[..dim],
            );
            self.stats.rhs_evals += 1;
        }
        let sides = self.freeze.then_some(&self.sides[..]);
        let (t, y, k, yt) = (self.t, &self.y[..], &mut self.k[..], &mut self.ytmp[..]);
        eval_stage::<M, B, _>(model, sides, t, h, y, k, yt, dim, 1, &R1);
        eval_stage::<M, B, _>(model, sides, t, h, y, k, yt, dim, 2, &R2);
        eval_stage::<M, B, _>(model, sides, t, h, y, k, yt, dim, 3, &R3);
        eval_stage::<M, B, _>(model, sides, t, h, y, k, yt, dim, 4, &R4);
        eval_stage::<M, B, _>(model, sides, t, h, y, k, yt, dim, 5, &R5);
        eval_stage::<M, B, _>(model, sides, t, h, y, k, yt, dim, 6, &R6);
        eval_stage::<M, B, _>(model, sides, t, h, y, k, yt, dim, 7, &R7);
        eval_stage::<M, B, _>(model, sides, t, h, y, k, yt, dim, 8, &R8);
        eval_stage::<M, B, _>(model, sides, t, h, y, k, yt, dim, 9, &R9);
        eval_stage::<M, B, _>(model, sides, t, h, y, k, yt, dim, 10, &R10);
        eval_stage::<M, B, _>(model, sides, t, h, y, k, yt, dim, 11, &R11);
        self.stats.rhs_evals += (STAGES - 1) as u64;

        // The update, both estimators and the scaled error terms in one pass over the blocks
        // (packed); the two sums of squares in a second, scalar pass, so that they are added in
        // component order.
        let k = &self.k[..];
        let kb = stage_vecs(k, &[], &RB.j, stride);
        let ke = stage_vecs(k, &[], &RE5.j, stride);
        let kh = stage_vecs(k, &[], &RBHH.j, stride);
        let (atol, rtol) = (self.atol, self.rtol);
        let (q5, q3) = self.err_terms.split_at_mut(stride);
        let len = span::<B>(dim);
        for (b, ((y1b, y0b), (q5b, q3b))) in self.y_new[..len]
            .chunks_exact_mut(B)
            .zip(self.y[..len].chunks_exact(B))
            .zip(
                q5[..len]
                    .chunks_exact_mut(B)
                    .zip(q3[..len].chunks_exact_mut(B)),
            )
            .enumerate()
        {
            let sb = block_sum::<B, 8>(&kb, &RB.a, b);
            let s5 = block_sum::<B, 8>(&ke, &RE5.a, b);
            let hb = blocks::<B, 3>(&kh, b);
            let mut e3 = sb;
            for (&a, hm) in RBHH.a.iter().zip(&hb) {
                for l in 0..B {
                    e3[l] = (-a).mul_add(hm[l], e3[l]);
                }
            }
            let y0b = block::<B>(y0b, 0);
            let (mut y1, mut r5, mut r3) = ([0.0; B], [0.0; B], [0.0; B]);
            for l in 0..B {
                y1[l] = h.mul_add(sb[l], y0b[l]);
                let sc = (atol + rtol * y0b[l].abs().max(y1[l].abs())).max(f64::MIN_POSITIVE);
                r5[l] = s5[l] / sc;
                r3[l] = e3[l] / sc;
            }
            y1b.copy_from_slice(&y1);
            q5b.copy_from_slice(&r5);
            q3b.copy_from_slice(&r3);
        }
        let mut e5sq = 0.0;
        let mut e3sq = 0.0;
        let mut finite = true;
        for ((&y1, &a5), &a3) in self.y_new[..dim].iter().zip(&q5[..dim]).zip(&q3[..dim]) {
            finite &= y1.is_finite();
            e5sq += a5 * a5;
            e3sq += a3 * a3;
        }
        let deno = e5sq + 0.01 * e3sq;
        let deno = if deno > 0.0 { deno } else { 1.0 };
        let err = h.abs() * e5sq * (1.0 / (dim.max(1) as f64 * deno)).sqrt();
        Trial {
            err,
            finite: finite && err.is_finite(),
        }
    }
}

impl Stepper for Dop853 {
    fn reset(&mut self, t0: f64, y0: &[f64]) {
        self.t = t0;
        self.y[..self.dim].copy_from_slice(y0);
        self.stats = Stats::default();
        self.started = false;
        self.h_prop = 0.0;
        self.err_old = ERR_OLD_MIN;
        self.rejected_last = false;
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn y(&self) -> &[f64] {
        &self.y[..self.dim]
    }

    fn stats(&self) -> Stats {
        self.stats
    }

    /// Advance to exactly `t_end`. A `t_end` before the current time cannot be reached (the
    /// integrator only steps forward) and is reported as [`StopReason::StepTooSmall`]; a
    /// non-finite `t_end` as [`StopReason::NonFinite`].
    fn advance_to<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t_end: f64,
        observer: &mut dyn FnMut(&dyn DenseOutput),
    ) -> StopReason {
        // SAFETY (both): `kernels` is only ever set through `Kernels::usable`, i.e. to a copy
        // the running CPU can execute.
        #[cfg(target_arch = "x86_64")]
        match self.kernels {
            Kernels::Avx512 => return unsafe { self.advance_avx512(model, t_end, observer) },
            Kernels::Avx2 => return unsafe { self.advance_avx2(model, t_end, observer) },
            Kernels::Baseline => {}
        }
        self.advance::<NARROW, M>(model, t_end, observer)
    }
}

/// The compiled copies of the step loop (`Dop853::advance` inlined into each, so that the loop
/// itself is compiled with the features: see `integrate::wide_step_loop`). Written out here
/// rather than by that macro because the AVX-512 copy also combines in wider blocks.
impl Dop853 {
    /// AVX2 + FMA: a block of 4 components in one register, each `mul_add` one instruction.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn advance_avx2<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t_end: f64,
        observer: &mut dyn FnMut(&dyn DenseOutput),
    ) -> StopReason {
        self.advance::<NARROW, M>(model, t_end, observer)
    }

    /// AVX-512: a block of 8 components in one register (a 14-component state is two blocks,
    /// a state with one tangent four).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    fn advance_avx512<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t_end: f64,
        observer: &mut dyn FnMut(&dyn DenseOutput),
    ) -> StopReason {
        self.advance::<WIDE, M>(model, t_end, observer)
    }
}

impl Dop853 {
    /// The body of [`Stepper::advance_to`], inlined into every copy, combining in blocks of `B`.
    #[inline(always)]
    fn advance<const B: usize, M: Model + ?Sized>(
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
        if t_end < self.t {
            return StopReason::StepTooSmall;
        }
        if !self.started && !self.start(model) {
            return StopReason::NonFinite;
        }
        if self.h_prop <= 0.0 {
            self.h_prop = if self.h_init > 0.0 {
                self.h_init.min(self.h_max)
            } else {
                self.initial_step(model)
            };
        }
        let (dim, stride) = (self.dim, self.stride);
        let mut steps: u64 = 0;
        let mut nonfinite_trials = 0u32;
        // A pending redo: the step length and the root it must end on.
        let mut redo: Option<(f64, f64)> = None;
        // The controller state of the step that found the event, restored after the redo.
        let mut before_event = (self.h_prop, self.err_old);

        loop {
            if steps >= self.max_steps {
                return StopReason::MaxSteps;
            }
            let remaining = t_end - self.t;
            let (h, t_new, clipped) = match redo {
                Some((h, t_root)) => (h, t_root, t_root == t_end),
                None => {
                    let h = self.h_prop.min(self.h_max);
                    if self.t + LAND_STRETCH * h >= t_end && remaining <= self.h_max * (1.0 + 1e-9)
                    {
                        (remaining, t_end, true)
                    } else {
                        (h, self.t + h, false)
                    }
                }
            };
            if !clipped && redo.is_none() && (0.1 * h <= UROUND * self.t.abs() || h <= 0.0) {
                return StopReason::StepTooSmall;
            }
            steps += 1;
            let trial = self.attempt::<B, M>(model, h);
            // A redo that fails is dropped: the crossing is found again after the next accepted
            // step.
            let is_redo = redo.take().is_some();

            if !trial.finite {
                self.stats.rejected += 1;
                nonfinite_trials += 1;
                if nonfinite_trials > MAX_NONFINITE_TRIALS {
                    return StopReason::NonFinite;
                }
                self.h_prop = 0.25 * h;
                self.rejected_last = true;
                continue;
            }
            nonfinite_trials = 0;
            let err = trial.err;
            let inv_fac = pow_pos(err, -EXPO);

            if err > 1.0 {
                // Rejected: shrink (at most threefold), no PI memory update.
                self.stats.rejected += 1;
                self.h_prop = rejected_proposal(h, inv_fac);
                self.rejected_last = true;
                continue;
            }

            // Accepted. FSAL stage at the step's end.
            let sides = self.freeze.then_some(&self.sides[..]);
            let fsal = &mut self.k[K_FSAL * stride..K_FSAL * stride + dim];
            stage_rhs(model, sides, t_new, &self.y_new[..dim], fsal);
            self.stats.rhs_evals += 1;
            if !fsal.iter().all(|v| v.is_finite()) {
                return StopReason::NonFinite;
            }
            self.dense.get_mut().ready = false;

            let (h_next, err_old) = if is_redo {
                // The proposal from before the event: a step shortened to end on a surface says
                // little about the right step size.
                before_event
            } else {
                accepted_proposal(
                    h,
                    err,
                    inv_fac,
                    self.h_prop,
                    self.err_old,
                    pow_pos(self.err_old, BETA),
                    self.rejected_last,
                    clipped && h < self.h_prop,
                    self.h_max,
                )
            };
            if self.events.is_active() {
                let view = StepDense {
                    model,
                    dim,
                    stride,
                    t0: self.t,
                    t1: t_new,
                    h,
                    y0: &self.y,
                    y1: &self.y_new,
                    k: &self.k,
                    sides: self.freeze.then_some(&self.sides[..]),
                    work: &self.dense,
                    kernels: self.kernels,
                };
                let verdict = self.events.after_step(
                    model,
                    &view,
                    &self.y_new[..dim],
                    is_redo,
                    &mut self.stats.events,
                );
                if let StepVerdict::Redo { t_root } = verdict {
                    let dw = self.dense.get_mut();
                    self.stats.rhs_evals += dw.evals;
                    dw.evals = 0;
                    self.stats.rejected += 1;
                    before_event = (h_next, err_old);
                    redo = Some((t_root - self.t, t_root));
                    continue;
                }
            }
            self.h_prop = h_next;
            self.err_old = err_old;
            self.rejected_last = false;

            self.stats.accepted += 1;
            {
                let view = StepDense {
                    model,
                    dim,
                    stride,
                    t0: self.t,
                    t1: t_new,
                    h,
                    y0: &self.y,
                    y1: &self.y_new,
                    k: &self.k,
                    sides: self.freeze.then_some(&self.sides[..]),
                    work: &self.dense,
                    kernels: self.kernels,
                };
                observer(&view);
            }
            let dw = self.dense.get_mut();
            self.stats.rhs_evals += dw.evals;
            dw.evals = 0;

            std::mem::swap(&mut self.y, &mut self.y_new);
            self.t = t_new;
            self.k
                .copy_within(K_FSAL * stride..(K_FSAL + 1) * stride, 0);
            if clipped {
                return StopReason::Reached;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::tableau::*;

    /// Exact identities of the tableau: row sums are the nodes, the weights integrate
    /// polynomials up to degree 7 exactly, the error estimators annihilate constants.
    #[test]
    fn tableau_identities() {
        for (i, row) in A.iter().enumerate().skip(1) {
            let s: f64 = row.iter().map(|&(_, a)| a).sum();
            let c = if i == B_ROW { 1.0 } else { C[i] };
            assert!((s - c).abs() < 1e-13, "row {i}: {s} vs {c}");
        }
        for q in 0..8 {
            let s: f64 = A[B_ROW].iter().map(|&(j, b)| b * C[j].powi(q)).sum();
            let exact = 1.0 / (q as f64 + 1.0);
            assert!((s - exact).abs() < 1e-13, "b·c^{q} = {s}, want {exact}");
        }
        let e5: f64 = E5.iter().map(|&(_, e)| e).sum();
        assert!(e5.abs() < 1e-13, "{e5}");
        let bhh: f64 = BHH.iter().map(|&(_, b)| b).sum();
        assert!((bhh - 1.0).abs() < 1e-13, "{bhh}");
        // The interpolant's correction coefficients also annihilate constants.
        for row in &D {
            let s: f64 = row.iter().map(|&(_, d)| d).sum();
            assert!(s.abs() < 1e-10, "{s}");
        }
    }

    /// Every vector the step loop streams through starts a cache line (`super::aligned`), also
    /// in a clone: where malloc put them used to decide whether its 32-byte accesses split.
    #[test]
    fn step_buffers_start_on_cache_lines() {
        let st = super::Dop853::new(&super::Settings::default(), 14, 2);
        let check = |st: &super::Dop853| {
            let dense = st.dense.borrow();
            for (name, p) in [
                ("y", st.y.as_ptr()),
                ("y_new", st.y_new.as_ptr()),
                ("ytmp", st.ytmp.as_ptr()),
                ("err_terms", st.err_terms.as_ptr()),
                ("k", st.k.as_ptr()),
                ("dense.extra", dense.extra.as_ptr()),
                ("dense.cont", dense.cont.as_ptr()),
                ("dense.ytmp", dense.ytmp.as_ptr()),
            ] {
                assert!((p as usize).is_multiple_of(64), "{name}");
            }
        };
        check(&st);
        check(&st.clone());
    }

    /// Every copy of the step loop ([`super::Kernels`]) gives the baseline's numbers bit for bit
    /// at dimensions other than the gear's 14 (covered with events and the dense output in
    /// `tests/gear_integrators.rs`): the 28 components of the bevel gear with one tangent vector,
    /// as the Lyapunov runs integrate it (blocks of 4: 7, of 8: 3½, padded to the stride of 32),
    /// and the 3 of the Lorenz system (one partial block either way), with a dense series.
    #[test]
    fn every_copy_agrees_at_other_dimensions() {
        use super::{Dop853, Kernels, Settings, Stepper};
        use crate::lyapunov::Variational;
        use crate::model::bevel::BevelGear;
        use crate::model::params::BevelParams;
        use crate::model::reference::Lorenz;
        use crate::model::Model;

        let copies: Vec<Kernels> = [Kernels::Avx2, Kernels::Avx512]
            .into_iter()
            .filter(|k| k.available())
            .collect();
        if copies.is_empty() {
            eprintln!("this CPU has no AVX2 + FMA: only the baseline step loop exists here");
            return;
        }
        // `periods` intervals of length `dt` from `y0`: the states at their ends, a dense
        // sample in the middle of each, and the counters.
        fn run<M: Model>(
            model: &M,
            y0: &[f64],
            dt: f64,
            periods: usize,
            kernels: Kernels,
        ) -> (Vec<u64>, crate::integrate::Stats) {
            let mut st = Dop853::new(&Settings::default(), model.dim(), 0);
            assert_eq!(st.set_kernels(kernels), kernels);
            st.reset(0.0, y0);
            let mut bits = Vec::new();
            let mut mid = vec![0.0; model.dim()];
            for i in 1..=periods {
                let t_mid = (i as f64 - 0.5) * dt;
                let mut seen = false;
                st.advance_to(model, i as f64 * dt, &mut |d| {
                    if !seen && d.t_start() <= t_mid && t_mid <= d.t_end() {
                        d.eval(t_mid, &mut mid);
                        seen = true;
                    }
                });
                bits.extend(st.y().iter().chain(&mid).map(|v| v.to_bits()));
            }
            (bits, st.stats())
        }

        let mut p = BevelParams::preset("paper").unwrap();
        p.omega_h = 2.25;
        let gear = BevelGear::new(&p).unwrap();
        let tangent = Variational::new(&gear, 14, 1);
        let mut y0 = vec![0.0; 28];
        y0[14] = 1.0;
        let tp = gear.forcing_period().unwrap();
        let lorenz = Lorenz::classic();
        let cases: [(&str, &dyn Fn(Kernels) -> _); 2] = [
            ("bevel + tangent", &|k| run(&tangent, &y0, tp, 40, k)),
            ("lorenz", &|k| run(&lorenz, &[1.0, 1.0, 1.0], 0.5, 40, k)),
        ];
        for (name, case) in cases {
            let (b, sb) = case(Kernels::Baseline);
            assert!(sb.accepted > 400, "{name}: too short a test ({sb:?})");
            for &k in &copies {
                let (a, sa) = case(k);
                assert_eq!(sa, sb, "{name}, {k:?}: step counters differ");
                assert!(a == b, "{name}, {k:?}: states or dense output differ");
            }
        }
    }
}
