//! The batched DOP853 ([`Dop853Lanes`]) against the scalar [`Dop853`], lane by lane, bit for bit.
//!
//! The reference is a second implementation: each lane's model is also a scalar [`Model`], and a
//! scalar `Dop853` runs the same requests on it. After every request the stop reason, the time,
//! every state component (`to_bits`) and the counters must be identical, and so must every
//! dense-output sample taken by the observer. The test models are chosen so that agreement is
//! not cheap: a chaotic Duffing lane and chaotic Lorenz lanes amplify a one-ulp difference to
//! O(1) within the runs (checked in `chaos_makes_bit_identity_a_sharp_test`), and the lanes of a
//! batch sit in different regimes, so their step sequences and stopping calls differ.
//!
//! Run optimised: `cargo test --release -p gearsweep-solver --test lanes_integrator`. Timing
//! lives in `benches/lanes.rs`.

use std::f64::consts::PI;

use gearsweep_solver::integrate::dop853::Dop853;
use gearsweep_solver::integrate::lanes::{Dop853Lanes, Kernels, LaneSnapshot};
use gearsweep_solver::integrate::{DenseOutput, Settings, Stats, Stepper, StopReason};
use gearsweep_solver::model::{LaneModel, Model};

use crate::counting_alloc::allocations;

// ---------------------------------------------------------------------------------------------
// Test models: each a scalar `Model` with its own parameters, and `Lanes<P, L>` holding one per
// lane. `rhs_lanes` is written separately, as lane arithmetic on whole rows (what a real lane
// model does), with the scalar formula's operations in the same order; `rhs_lane` is the scalar
// model itself.

/// `L` scalar models, one per lane.
struct Lanes<P, const L: usize>([P; L]);

/// Forced Duffing oscillator `x'' + d x' + a x + b x³ = g cos(w t)`, state `(x, x')`.
#[derive(Debug, Clone, Copy)]
struct Duffing {
    d: f64,
    a: f64,
    b: f64,
    g: f64,
    w: f64,
}

impl Duffing {
    #[inline(always)]
    fn accel(&self, t: f64, x: f64, v: f64) -> f64 {
        self.g * (self.w * t).cos() - self.d * v - self.a * x - self.b * (x * x * x)
    }
}

impl Model for Duffing {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], f: &mut [f64]) {
        f[0] = y[1];
        f[1] = self.accel(t, y[0], y[1]);
    }
}

impl<const L: usize> LaneModel<L> for Lanes<Duffing, L> {
    fn dim(&self) -> usize {
        2
    }
    #[inline(always)]
    fn rhs_lanes(&self, t: &[f64; L], y: &[[f64; L]], f: &mut [[f64; L]]) {
        let mut force = [0.0; L];
        for l in 0..L {
            let p = &self.0[l];
            force[l] = p.g * (p.w * t[l]).cos();
        }
        let (x, v) = (y[0], y[1]);
        let mut acc = [0.0; L];
        for l in 0..L {
            let p = &self.0[l];
            acc[l] = force[l] - p.d * v[l] - p.a * x[l] - p.b * (x[l] * x[l] * x[l]);
        }
        f[0] = v;
        f[1] = acc;
    }
    fn rhs_lane(&self, lane: usize, t: f64, y: &[f64], f: &mut [f64]) {
        self.0[lane].rhs(t, y, f)
    }
}

/// The Duffing oscillator with its tangent dynamics appended (`dim` 4): components 2, 3 are a
/// tangent vector `(δx, δx')` that takes no part in the step control (`err_dim = 2`).
struct DuffingTangent<const L: usize>([Duffing; L]);

impl<const L: usize> LaneModel<L> for DuffingTangent<L> {
    fn dim(&self) -> usize {
        4
    }
    #[inline(always)]
    fn rhs_lanes(&self, t: &[f64; L], y: &[[f64; L]], f: &mut [[f64; L]]) {
        for l in 0..L {
            let p = &self.0[l];
            let (x, v, dx, dv) = (y[0][l], y[1][l], y[2][l], y[3][l]);
            f[0][l] = v;
            f[1][l] = p.accel(t[l], x, v);
            f[2][l] = dv;
            f[3][l] = -(p.a + 3.0 * p.b * x * x) * dx - p.d * dv;
        }
    }
    fn rhs_lane(&self, lane: usize, t: f64, y: &[f64], f: &mut [f64]) {
        let p = &self.0[lane];
        f[0] = y[1];
        f[1] = p.accel(t, y[0], y[1]);
        f[2] = y[3];
        f[3] = -(p.a + 3.0 * p.b * y[0] * y[0]) * y[2] - p.d * y[3];
    }
}

/// Lorenz system `x' = σ(y − x)`, `y' = x(ρ − z) − y`, `z' = xy − βz`.
#[derive(Debug, Clone, Copy)]
struct Lorenz {
    sigma: f64,
    rho: f64,
    beta: f64,
}

fn lorenz(rho: f64) -> Lorenz {
    Lorenz {
        sigma: 10.0,
        rho,
        beta: 8.0 / 3.0,
    }
}

impl Model for Lorenz {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&self, _t: f64, y: &[f64], f: &mut [f64]) {
        f[0] = self.sigma * (y[1] - y[0]);
        f[1] = y[0] * (self.rho - y[2]) - y[1];
        f[2] = y[0] * y[1] - self.beta * y[2];
    }
}

impl<const L: usize> LaneModel<L> for Lanes<Lorenz, L> {
    fn dim(&self) -> usize {
        3
    }
    #[inline(always)]
    fn rhs_lanes(&self, _t: &[f64; L], y: &[[f64; L]], f: &mut [[f64; L]]) {
        let (sigma, rho, beta) = (
            self.0.map(|p| p.sigma),
            self.0.map(|p| p.rho),
            self.0.map(|p| p.beta),
        );
        for l in 0..L {
            f[0][l] = sigma[l] * (y[1][l] - y[0][l]);
            f[1][l] = y[0][l] * (rho[l] - y[2][l]) - y[1][l];
            f[2][l] = y[0][l] * y[1][l] - beta[l] * y[2][l];
        }
    }
    fn rhs_lane(&self, lane: usize, t: f64, y: &[f64], f: &mut [f64]) {
        self.0[lane].rhs(t, y, f)
    }
}

/// `y' = c y²` (blows up at `t = 1/(c y0)` for `c y0 > 0`, decays as `y0/(1 − c y0 t)` for
/// `c y0 < 0`), and `f = NaN` once `t > t_nan` (a vector field that fails at a time).
#[derive(Debug, Clone, Copy)]
struct Riccati {
    c: f64,
    t_nan: f64,
}

impl Model for Riccati {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, t: f64, y: &[f64], f: &mut [f64]) {
        f[0] = if t > self.t_nan {
            f64::NAN
        } else {
            self.c * (y[0] * y[0])
        };
    }
}

impl<const L: usize> LaneModel<L> for Lanes<Riccati, L> {
    fn dim(&self) -> usize {
        1
    }
    #[inline(always)]
    fn rhs_lanes(&self, t: &[f64; L], y: &[[f64; L]], f: &mut [[f64; L]]) {
        for l in 0..L {
            let p = &self.0[l];
            let v = p.c * (y[0][l] * y[0][l]);
            f[0][l] = if t[l] > p.t_nan { f64::NAN } else { v };
        }
    }
    fn rhs_lane(&self, lane: usize, t: f64, y: &[f64], f: &mut [f64]) {
        self.0[lane].rhs(t, y, f)
    }
}

/// `y' = 1 + y/10`, with `f = NaN` once `y ≥ y_star` (a vector field that fails at a state).
#[derive(Debug, Clone, Copy)]
struct Ramp {
    y_star: f64,
}

impl Model for Ramp {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], f: &mut [f64]) {
        f[0] = if y[0] >= self.y_star {
            f64::NAN
        } else {
            1.0 + 0.1 * y[0]
        };
    }
}

impl<const L: usize> LaneModel<L> for Lanes<Ramp, L> {
    fn dim(&self) -> usize {
        1
    }
    #[inline(always)]
    fn rhs_lanes(&self, _t: &[f64; L], y: &[[f64; L]], f: &mut [[f64; L]]) {
        for l in 0..L {
            let v = 1.0 + 0.1 * y[0][l];
            f[0][l] = if y[0][l] >= self.0[l].y_star {
                f64::NAN
            } else {
                v
            };
        }
    }
    fn rhs_lane(&self, lane: usize, t: f64, y: &[f64], f: &mut [f64]) {
        self.0[lane].rhs(t, y, f)
    }
}

// ---------------------------------------------------------------------------------------------
// Plans, records and the two drivers (scalar reference, lanes).

/// One step of a lane's plan: a restart, or one `advance_to` request.
#[derive(Debug, Clone)]
enum Act {
    Reset { t0: f64, y0: Vec<f64> },
    To(f64),
}

/// What a lane does, and how many leading components its scalar twin has (`err_dim`).
#[derive(Debug, Clone)]
struct Plan {
    acts: Vec<Act>,
    err_dim: usize,
    /// Dense-output sampling interval (`None`: the observer does not evaluate).
    sample_dt: Option<f64>,
}

/// The result of one request, as bits.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Rec {
    reason: StopReason,
    t: u64,
    y: Vec<u64>,
    stats: Stats,
}

fn rec(reason: StopReason, t: f64, y: &[f64], stats: Stats) -> Rec {
    Rec {
        reason,
        t: t.to_bits(),
        y: y.iter().map(|v| v.to_bits()).collect(),
        stats,
    }
}

/// Dense-output samples at `t0 + j·dt`, `j = 1, 2, …`, as bits `(t, first n components)`.
struct Sampler {
    dt: Option<f64>,
    t0: f64,
    next: u64,
    n: usize,
    buf: Vec<f64>,
    out: Vec<(u64, Vec<u64>)>,
}

impl Sampler {
    fn new(dt: Option<f64>, n: usize, buf_len: usize) -> Self {
        Sampler {
            dt,
            t0: 0.0,
            next: 1,
            n,
            buf: vec![0.0; buf_len],
            out: Vec::new(),
        }
    }
    fn restart(&mut self, t0: f64) {
        self.t0 = t0;
        self.next = 1;
    }
    fn observe(&mut self, d: &dyn DenseOutput) {
        let Some(dt) = self.dt else { return };
        loop {
            let ts = self.t0 + self.next as f64 * dt;
            if ts > d.t_end() {
                break;
            }
            d.eval(ts, &mut self.buf);
            let bits = self.buf[..self.n].iter().map(|v| v.to_bits()).collect();
            self.out.push((ts.to_bits(), bits));
            self.next += 1;
        }
    }
}

/// What one driver produced for one lane.
#[derive(Debug, Default)]
struct LaneLog {
    recs: Vec<Rec>,
    samples: Vec<(u64, Vec<u64>)>,
}

/// The reference: a scalar `Dop853` running `plan` on the lane's scalar model.
fn scalar_reference<M: Model>(model: &M, settings: &Settings, plan: &Plan) -> LaneLog {
    let n = model.dim();
    assert_eq!(n, plan.err_dim);
    let mut s = Dop853::new(settings, n, 0);
    let mut smp = Sampler::new(plan.sample_dt, n, n);
    let mut log = LaneLog::default();
    for act in &plan.acts {
        match act {
            Act::Reset { t0, y0 } => {
                s.reset(*t0, &y0[..n]);
                smp.restart(*t0);
            }
            Act::To(t_end) => {
                let r = s.advance_to(model, *t_end, &mut |d| smp.observe(d));
                log.recs.push(rec(r, s.t(), s.y(), s.stats()));
            }
        }
    }
    log.samples = smp.out;
    log
}

/// How a lanes run went, besides the per-lane logs.
#[derive(Debug, Default)]
struct Drive {
    lanes: Vec<LaneLog>,
    /// `run` calls.
    calls: usize,
    /// Calls after which some lane stopped while another was left in the middle of its request.
    staggered: usize,
}

/// Give lane `l` its next actions up to and including its next request.
fn feed<const L: usize>(
    eng: &mut Dop853Lanes<L>,
    l: usize,
    plan: &Plan,
    cur: &mut usize,
    smp: &mut Sampler,
) {
    while let Some(act) = plan.acts.get(*cur) {
        *cur += 1;
        match act {
            Act::Reset { t0, y0 } => {
                eng.reset_lane(l, *t0, y0, plan.err_dim);
                smp.restart(*t0);
            }
            Act::To(t_end) => {
                eng.set_target(l, *t_end);
                return;
            }
        }
    }
}

/// Run every lane's plan on the batched integrator; a lane gets its next request as soon as
/// its previous one stops, while the others are mid-request.
fn drive_lanes<const L: usize, M: LaneModel<L>>(
    eng: &mut Dop853Lanes<L>,
    model: &M,
    plans: &[Plan; L],
) -> Drive {
    let dim = eng.dim();
    let mut smp: Vec<Sampler> = plans
        .iter()
        .map(|p| Sampler::new(p.sample_dt, p.err_dim, dim))
        .collect();
    let mut cur = [0usize; L];
    let mut drive = Drive {
        lanes: (0..L).map(|_| LaneLog::default()).collect(),
        ..Drive::default()
    };
    for l in 0..L {
        feed(eng, l, &plans[l], &mut cur[l], &mut smp[l]);
    }
    let mut y = vec![0.0; dim];
    while (0..L).any(|l| eng.is_active(l)) {
        let res = eng.run(model, &mut |l, d| smp[l].observe(d));
        drive.calls += 1;
        assert!(
            res.iter().any(|r| r.is_some()),
            "run returned with no lane stopped"
        );
        if (0..L).any(|l| res[l].is_none() && eng.is_active(l)) {
            drive.staggered += 1;
        }
        for l in 0..L {
            let Some(r) = res[l] else { continue };
            assert!(!eng.is_active(l));
            eng.y_into(l, &mut y);
            let n = plans[l].err_dim;
            drive.lanes[l]
                .recs
                .push(rec(r, eng.t(l), &y[..n], eng.stats(l)));
            feed(eng, l, &plans[l], &mut cur[l], &mut smp[l]);
        }
    }
    for (log, s) in drive.lanes.iter_mut().zip(smp) {
        log.samples = s.out;
    }
    drive
}

/// The first difference between two lane logs, readably.
fn assert_same(what: &str, lanes: &LaneLog, scalar: &LaneLog) {
    for (i, (a, b)) in lanes.recs.iter().zip(&scalar.recs).enumerate() {
        assert_eq!(
            a, b,
            "{what}: request {i} differs (lanes left, scalar right)"
        );
    }
    assert_eq!(
        lanes.recs.len(),
        scalar.recs.len(),
        "{what}: number of requests"
    );
    for (i, (a, b)) in lanes.samples.iter().zip(&scalar.samples).enumerate() {
        assert_eq!(a, b, "{what}: dense sample {i} differs");
    }
    assert_eq!(
        lanes.samples.len(),
        scalar.samples.len(),
        "{what}: number of samples"
    );
}

const ALL_KERNELS: [Kernels; 3] = [Kernels::Baseline, Kernels::Avx2, Kernels::Avx512];

/// Every lane of `plans` on every available kernel copy against its scalar reference; returns
/// the references and the drive of the widest copy.
fn check_all_kernels<const L: usize, LM: LaneModel<L>, SM: Model>(
    settings: &Settings,
    lane_model: &LM,
    scalar: &[SM; L],
    plans: &[Plan; L],
) -> (Vec<LaneLog>, Drive) {
    let refs: Vec<LaneLog> = (0..L)
        .map(|l| scalar_reference(&scalar[l], settings, &plans[l]))
        .collect();
    let mut last = None;
    for k in ALL_KERNELS {
        if !k.available() {
            eprintln!("kernel copy {k:?} not available on this CPU: skipped");
            continue;
        }
        let mut eng = Dop853Lanes::<L>::new(settings, lane_model.dim());
        assert_eq!(eng.set_kernels(k), k);
        let drive = drive_lanes(&mut eng, lane_model, plans);
        for (l, (log, r)) in drive.lanes.iter().zip(&refs).enumerate() {
            assert_same(&format!("L = {L}, {k:?}, lane {l}"), log, r);
        }
        last = Some(drive);
    }
    (refs, last.expect("the baseline copy is always available"))
}

fn strobe_plan(t0: f64, y0: &[f64], period: f64, n: usize) -> Plan {
    let mut acts = vec![Act::Reset {
        t0,
        y0: y0.to_vec(),
    }];
    acts.extend((1..=n).map(|k| Act::To(t0 + k as f64 * period)));
    Plan {
        acts,
        err_dim: y0.len(),
        sample_dt: None,
    }
}

/// Duffing lanes in different regimes. Lane 0 is Holmes' chaotic oscillator (δ = 0.3, α = −1,
/// β = 1, γ = 0.5, ω = 1.2; Guckenheimer & Holmes, Nonlinear Oscillations, Sect. 2.2); the
/// others vary the forcing amplitude and frequency, and some are hardening (α, β > 0).
fn duffing_lanes<const L: usize>() -> [Duffing; L] {
    std::array::from_fn(|l| {
        let lf = l as f64;
        if l % 3 == 2 {
            Duffing {
                d: 0.1,
                a: 1.0,
                b: 0.2 + 0.05 * lf,
                g: 0.3 + 0.2 * lf,
                w: 0.8 + 0.1 * lf,
            }
        } else {
            Duffing {
                d: 0.3,
                a: -1.0,
                b: 1.0,
                g: 0.5 - 0.04 * lf,
                w: 1.2 + 0.03 * lf,
            }
        }
    })
}

// ---------------------------------------------------------------------------------------------
// Tests.

/// Stroboscopic sections `t_k = k·T_l` (per-lane forcing period), lanes with different numbers
/// of sections, so they stop at different calls and are re-targeted while the others run.
fn duffing_strobe<const L: usize>() {
    let p = duffing_lanes::<L>();
    let plans: [Plan; L] = std::array::from_fn(|l| {
        let y0 = [0.1 * l as f64 - 0.2, 0.05];
        strobe_plan(0.0, &y0, 2.0 * PI / p[l].w, 12 + 3 * l)
    });
    let (refs, drive) = check_all_kernels(&Settings::default(), &Lanes(p), &p, &plans);
    // The batch really staggered: lanes stopped at different calls, mid-request for others.
    assert!(drive.staggered > 10, "{drive:?}");
    let steps: Vec<u64> = refs
        .iter()
        .map(|r| r.recs.last().unwrap().stats.accepted)
        .collect();
    eprintln!(
        "L = {L}: {} run calls, {} staggered, accepted steps per lane {steps:?}",
        drive.calls, drive.staggered
    );
    assert!(refs
        .iter()
        .all(|r| r.recs.iter().all(|x| x.reason == StopReason::Reached)));
}

#[test]
fn duffing_stroboscope_matches_scalar_l4() {
    duffing_strobe::<4>();
}

#[test]
fn duffing_stroboscope_matches_scalar_l8() {
    duffing_strobe::<8>();
}

/// Lorenz lanes from the stable origin (ρ = 0.5) through the stable foci (ρ = 10) to the chaotic
/// attractor (ρ = 28) and the periodic windows at large ρ, with per-lane section times and the
/// observer sampling the dense output at per-lane fixed rates (so some steps build the dense
/// output and some do not: the counters must still agree).
fn lorenz_dense<const L: usize>(settings: &Settings) {
    const RHO: [f64; 8] = [0.5, 10.0, 28.0, 24.0, 28.0, 99.65, 160.0, 350.0];
    let p: [Lorenz; L] = std::array::from_fn(|l| lorenz(RHO[l]));
    let plans: [Plan; L] = std::array::from_fn(|l| {
        let y0 = [1.0 + 0.1 * l as f64, 1.0, 20.0 - l as f64];
        let mut plan = strobe_plan(0.0, &y0, 0.7 + 0.11 * l as f64, 10 + 2 * l);
        plan.sample_dt = Some(0.013 * (1 + l % 3) as f64);
        plan
    });
    let (refs, drive) = check_all_kernels(settings, &Lanes(p), &p, &plans);
    assert!(drive.staggered > 5, "{drive:?}");
    for r in &refs {
        assert!(r.samples.len() > 100);
        assert!(r.recs.iter().all(|x| x.reason == StopReason::Reached));
    }
}

#[test]
fn lorenz_dense_output_matches_scalar_l4() {
    lorenz_dense::<4>(&Settings::default());
}

#[test]
fn lorenz_dense_output_matches_scalar_l8() {
    lorenz_dense::<8>(&Settings::default());
}

/// The `h_init` and `h_max` paths of the step choice, and a loose tolerance (more rejections).
#[test]
fn lorenz_with_h_max_and_h_init_matches_scalar() {
    let settings = Settings {
        rtol: 1e-6,
        atol: 1e-8,
        h_max: 0.02,
        h_init: 1e-3,
        ..Settings::default()
    };
    lorenz_dense::<8>(&settings);
    let settings = Settings {
        rtol: 1e-4,
        atol: 1e-4,
        ..Settings::default()
    };
    lorenz_dense::<4>(&settings);
}

/// A one-ulp change of the initial state moves the chaotic lanes' end states by far more than
/// rounding: so the bit comparisons above would catch any reordering of operations.
#[test]
fn chaos_makes_bit_identity_a_sharp_test() {
    let settings = Settings::default();
    let run = |m: &dyn Fn(&mut Dop853) -> f64| {
        let mut s = Dop853::new(&settings, 3, 0);
        m(&mut s)
    };
    let lz = lorenz(28.0);
    let end = |y0: f64| {
        run(&|s: &mut Dop853| {
            s.reset(0.0, &[y0, 1.0, 17.0]);
            assert_eq!(s.advance_to(&lz, 40.0, &mut |_| {}), StopReason::Reached);
            s.y()[0]
        })
    };
    let (a, b) = (end(1.2), end(f64::from_bits(1.2f64.to_bits() + 1)));
    assert!((a - b).abs() > 1e-2, "{a} vs {b}");

    let du = duffing_lanes::<1>()[0];
    let mut s = Dop853::new(&settings, 2, 0);
    let mut end = |x0: f64| {
        s.reset(0.0, &[x0, 0.05]);
        let t_end = 120.0 * 2.0 * PI / du.w;
        assert_eq!(s.advance_to(&du, t_end, &mut |_| {}), StopReason::Reached);
        s.y()[0]
    };
    let (a, b) = (end(-0.2), end(f64::from_bits((-0.2f64).to_bits() + 1)));
    assert!((a - b).abs() > 1e-3, "{a} vs {b}");
}

/// `reset_lane` in the middle of a lane's plan (others running), and lanes that carry extra
/// components outside the step control (`err_dim = 2` of 4: a tangent vector, in one lane
/// started as NaN) against scalar Duffing oscillators of dimension 2.
fn reset_and_err_dim<const L: usize>() {
    let p = duffing_lanes::<L>();
    let plans: [Plan; L] = std::array::from_fn(|l| {
        let tangent = if l == 1 {
            [f64::NAN, 0.0]
        } else {
            [1.0, -0.5 * l as f64]
        };
        let t0 = 0.25 * l as f64;
        let period = 2.0 * PI / p[l].w;
        let mut acts = vec![Act::Reset {
            t0,
            y0: vec![0.3, -0.1 * l as f64, tangent[0], tangent[1]],
        }];
        acts.extend((1..=4 + l).map(|k| Act::To(t0 + k as f64 * period)));
        // Restart mid-plan at another time and state (the PI memory and proposal are
        // forgotten, counters cleared), then a few more sections.
        let t1 = 3.0 + l as f64;
        acts.push(Act::Reset {
            t0: t1,
            y0: vec![-0.5, 0.2, 0.0, 1.0],
        });
        acts.extend((1..=3 + (L - l)).map(|k| Act::To(t1 + k as f64 * 0.9 * period)));
        Plan {
            acts,
            err_dim: 2,
            sample_dt: (l % 2 == 0).then_some(0.05),
        }
    });
    let (_, drive) = check_all_kernels(&Settings::default(), &DuffingTangent(p), &p, &plans);
    assert!(drive.staggered > 3, "{drive:?}");
}

#[test]
fn reset_lane_and_err_dim_match_scalar_l4() {
    reset_and_err_dim::<4>();
}

#[test]
fn reset_lane_and_err_dim_match_scalar_l8() {
    reset_and_err_dim::<8>();
}

/// The tangent components of an `err_dim` lane are integrated, not just carried: at the end
/// they agree with a scalar `Dop853` on the full 4-dimensional system to the tolerance (that
/// scalar controls its steps on all 4 components, so only closeness, not bits, is expected).
#[test]
fn extra_components_are_integrated() {
    let p = duffing_lanes::<4>();
    let settings = Settings::default();
    let mut eng = Dop853Lanes::<4>::new(&settings, 4);
    let t_end = 10.0;
    for l in 0..4 {
        eng.reset_lane(l, 0.0, &[0.3, 0.0, 1.0, 0.0], 2);
        eng.set_target(l, t_end);
    }
    let lm = DuffingTangent(p);
    let mut done = 0;
    while done < 4 {
        let r = eng.run(&lm, &mut |_, _| {});
        done += r
            .iter()
            .filter(|r| **r == Some(StopReason::Reached))
            .count();
    }
    struct Full(Duffing);
    impl Model for Full {
        fn dim(&self) -> usize {
            4
        }
        fn rhs(&self, t: f64, y: &[f64], f: &mut [f64]) {
            let p = &self.0;
            f[0] = y[1];
            f[1] = p.accel(t, y[0], y[1]);
            f[2] = y[3];
            f[3] = -(p.a + 3.0 * p.b * y[0] * y[0]) * y[2] - p.d * y[3];
        }
    }
    for (l, pl) in p.iter().enumerate() {
        let mut s = Dop853::new(&settings, 4, 0);
        s.reset(0.0, &[0.3, 0.0, 1.0, 0.0]);
        assert_eq!(
            s.advance_to(&Full(*pl), t_end, &mut |_| {}),
            StopReason::Reached
        );
        for i in 0..4 {
            let (a, b) = (eng.y_at(l, i), s.y()[i]);
            assert!(
                (a - b).abs() < 1e-7 * (1.0 + b.abs()),
                "lane {l} comp {i}: {a} vs {b}"
            );
        }
    }
}

/// Failures in some lanes while the others continue unharmed: a lane that blows up
/// (`y' = y²`), a lane whose vector field turns NaN at a time, a NaN target, a target before the
/// current time, a target equal to it, a NaN start state; then those lanes are restarted and
/// reach their targets. The decaying lane is also checked against `y = y0/(1 + y0 t)`.
fn failures<const L: usize>() {
    let p: [Riccati; L] = std::array::from_fn(|l| match l % 4 {
        0 => Riccati {
            c: -1.0,
            t_nan: f64::INFINITY,
        },
        1 => Riccati {
            c: 1.0,
            t_nan: f64::INFINITY,
        },
        2 => Riccati {
            c: -0.5,
            t_nan: 1.7 + 0.1 * l as f64,
        },
        _ => Riccati {
            c: -2.0,
            t_nan: f64::INFINITY,
        },
    });
    let reset = |t0: f64, y0: f64| Act::Reset { t0, y0: vec![y0] };
    let plans: [Plan; L] = std::array::from_fn(|l| {
        let acts = match l % 4 {
            0 => (0..=5 + l)
                .map(|k| {
                    if k == 0 {
                        reset(0.0, 1.0)
                    } else {
                        Act::To(k as f64)
                    }
                })
                .collect(),
            // Blows up at t = 1; then a target behind, a restart, and a reachable target.
            1 => vec![
                reset(0.0, 1.0),
                Act::To(2.0),
                Act::To(0.5),
                reset(0.0, -1.0),
                Act::To(3.0),
            ],
            // Turns NaN after t_nan: approached geometrically (each trial across it is
            // non-finite, the next step is shorter) until the step is too small; restarted
            // exactly at t_nan, every stage but the first is NaN: consecutive non-finite
            // trials give up; a last restart reaches its target.
            2 => vec![
                reset(0.0, 2.0),
                Act::To(1.0),
                Act::To(3.0),
                reset(p[l].t_nan, 1.0),
                Act::To(p[l].t_nan + 1.0),
                reset(0.0, 2.0),
                Act::To(1.5),
            ],
            _ => vec![
                reset(0.0, 1.0),
                Act::To(f64::NAN),
                Act::To(0.5),
                Act::To(0.5),
                Act::To(0.25),
                Act::To(f64::INFINITY),
                reset(0.0, f64::NAN),
                Act::To(1.0),
                Act::To(1.0),
                reset(1.0, 1.0),
                Act::To(2.0 + l as f64),
            ],
        };
        Plan {
            acts,
            err_dim: 1,
            sample_dt: (l % 2 == 1).then_some(0.1),
        }
    });
    let (refs, _) = check_all_kernels(&Settings::default(), &Lanes(p), &p, &plans);
    use StopReason::*;
    for (l, r) in refs.iter().enumerate() {
        let reasons: Vec<StopReason> = r.recs.iter().map(|x| x.reason).collect();
        match l % 4 {
            0 => {
                assert!(reasons.iter().all(|&x| x == Reached));
                let y = f64::from_bits(r.recs.last().unwrap().y[0]);
                let t = (5 + l) as f64;
                assert!((y - 1.0 / (1.0 + t)).abs() < 1e-9, "{y}");
            }
            1 => {
                // Stopped at the singularity of y = 1/(1 − t).
                assert_eq!(reasons, [StepTooSmall, StepTooSmall, Reached]);
                let t = f64::from_bits(r.recs[0].t);
                assert!((t - 1.0).abs() < 1e-6, "{t}");
            }
            2 => {
                assert_eq!(reasons, [Reached, StepTooSmall, NonFinite, Reached]);
                let t = f64::from_bits(r.recs[1].t);
                assert!(t <= p[l].t_nan && t > p[l].t_nan - 1e-6, "{t}");
                // 1 + MAX_NONFINITE_TRIALS (8) rejected trials, nothing accepted.
                let st = r.recs[2].stats;
                assert_eq!((st.accepted, st.rejected), (0, 9));
            }
            _ => assert_eq!(
                reasons,
                [
                    NonFinite,
                    Reached,
                    Reached,
                    StepTooSmall,
                    NonFinite,
                    NonFinite,
                    NonFinite,
                    Reached
                ]
            ),
        }
    }
}

#[test]
fn failing_lanes_match_scalar_and_spare_the_others_l4() {
    failures::<4>();
}

#[test]
fn failing_lanes_match_scalar_and_spare_the_others_l8() {
    failures::<8>();
}

/// The accepted step's FSAL stage as the first non-finite value: `f = NaN` from a state `y*` on
/// (`y' = 1 + y/10`, increasing), with `y*` the end state of a plain run to a target, so the
/// same run with the cliff ends its last step exactly on it. That step's own stages lie below
/// `y*` for some targets (the last stage's weights sum, in floating point, to a little less
/// than the update's), and then only the FSAL stage `f(t_new, y_new)` is NaN: the rule that
/// stops with `NonFinite` without a rejection. The targets where this happens are found with
/// the scalar integrator (the path is recognised by its counters), so the rule is certainly
/// exercised.
#[test]
fn non_finite_fsal_stage_matches_scalar() {
    let settings = Settings::default();
    // With no dense output: rhs = 2 (start, first step) + 11 per attempt + 1 per accepted
    // step; a failing FSAL adds one evaluation to an attempt counted neither way.
    let fsal_failure =
        |st: Stats| st.rhs_evals == 2 + 11 * (st.accepted + st.rejected + 1) + st.accepted + 1;
    let mut found = Vec::new();
    for k in 0..2000 {
        let t_end = 0.5 + 0.00137 * k as f64;
        let mut s = Dop853::new(&settings, 1, 0);
        s.reset(0.0, &[0.0]);
        let plain = Ramp {
            y_star: f64::INFINITY,
        };
        assert_eq!(
            s.advance_to(&plain, t_end, &mut |_| {}),
            StopReason::Reached
        );
        let m = Ramp { y_star: s.y()[0] };
        s.reset(0.0, &[0.0]);
        let r = s.advance_to(&m, t_end, &mut |_| {});
        if r == StopReason::NonFinite && fsal_failure(s.stats()) {
            found.push((m, t_end));
        }
    }
    eprintln!("{} of 2000 targets fail at the FSAL stage", found.len());
    assert!(found.len() >= 4, "no target exercises the FSAL rule");
    let pick: [(Ramp, f64); 4] = std::array::from_fn(|l| found[l * found.len() / 4]);
    let p = pick.map(|(m, _)| m);
    let plans: [Plan; 4] = std::array::from_fn(|l| {
        let t_end = pick[l].1;
        // The failed request leaves the lane where it was: the same request fails the same
        // way; a target short of it is then reached.
        Plan {
            acts: vec![
                Act::Reset {
                    t0: 0.0,
                    y0: vec![0.0],
                },
                Act::To(t_end),
                Act::To(t_end),
                Act::To(0.999 * t_end),
            ],
            err_dim: 1,
            sample_dt: None,
        }
    });
    let (refs, _) = check_all_kernels(&settings, &Lanes(p), &p, &plans);
    for r in &refs {
        assert!(fsal_failure(r.recs[0].stats));
        let reasons: Vec<StopReason> = r.recs.iter().map(|x| x.reason).collect();
        use StopReason::*;
        assert_eq!(reasons, [NonFinite, NonFinite, Reached]);
    }
}

/// The step budget is per request: requests that run out stop with `MaxSteps` (and the next
/// request gets a fresh budget), while a lane with short requests keeps reaching its targets.
#[test]
fn max_steps_budget_matches_scalar() {
    let settings = Settings {
        max_steps: 40,
        ..Settings::default()
    };
    let p: [Lorenz; 4] = std::array::from_fn(|l| lorenz([28.0, 10.0, 28.0, 160.0][l]));
    let plans: [Plan; 4] = std::array::from_fn(|l| {
        let y0 = [1.0, 2.0 - l as f64, 20.0];
        if l == 1 {
            strobe_plan(0.0, &y0, 0.05, 30)
        } else {
            strobe_plan(0.0, &y0, 5.0 + l as f64, 6)
        }
    });
    let (refs, _) = check_all_kernels(&settings, &Lanes(p), &p, &plans);
    assert!(refs[1].recs.iter().all(|r| r.reason == StopReason::Reached));
    for l in [0, 2, 3] {
        let r = &refs[l].recs;
        assert!(
            r.iter().all(|x| x.reason == StopReason::MaxSteps),
            "lane {l}"
        );
        // 40 attempts per request, no more.
        for w in r.windows(2) {
            let d = w[1].stats.accepted + w[1].stats.rejected
                - w[0].stats.accepted
                - w[0].stats.rejected;
            assert_eq!(d, 40);
        }
    }
}

/// `save_lane` / `restore_lane`: a lane parked between requests, and a lane parked in the middle
/// of a request, while its slot integrates something else, continue exactly as an
/// uninterrupted scalar run.
#[test]
fn parked_lanes_continue_exactly() {
    let settings = Settings::default();
    let p: [Lorenz; 4] = std::array::from_fn(|l| lorenz([28.0, 24.0, 28.0, 99.65][l]));
    let lm = Lanes(p);
    let y0 = |l: usize| [1.0 + l as f64, 1.0, 25.0];
    // Lane 0: short requests (stops often). Lane 1: one long request, parked mid-way.
    // Lane 2: requests of 1.0, parked between requests. Lane 3: one long request.
    let targets: [Vec<f64>; 4] = [
        (1..=40).map(|k| 0.1 * k as f64).collect(),
        vec![6.0],
        (1..=5).map(|k| k as f64).collect(),
        vec![8.0],
    ];
    let refs: Vec<LaneLog> = (0..4)
        .map(|l| {
            let mut acts = vec![Act::Reset {
                t0: 0.0,
                y0: y0(l).to_vec(),
            }];
            acts.extend(targets[l].iter().map(|&t| Act::To(t)));
            scalar_reference(
                &p[l],
                &settings,
                &Plan {
                    acts,
                    err_dim: 3,
                    sample_dt: None,
                },
            )
        })
        .collect();

    for k in ALL_KERNELS.into_iter().filter(|k| k.available()) {
        let mut eng = Dop853Lanes::<4>::new(&settings, 3);
        eng.set_kernels(k);
        let mut logs: Vec<Vec<Rec>> = vec![Vec::new(); 4];
        let mut next = [0usize; 4];
        for l in 0..4 {
            eng.reset_lane(l, 0.0, &y0(l), 3);
            eng.set_target(l, targets[l][0]);
            next[l] = 1;
        }
        let mut snap1 = LaneSnapshot::new(3);
        let mut snap2 = LaneSnapshot::new(3);
        let mut parked1 = false;
        let mut parked2 = false;
        let mut y = [0.0; 3];
        let mut calls = 0;
        loop {
            let res = eng.run(&lm, &mut |_, _| {});
            calls += 1;
            for l in 0..4 {
                let Some(r) = res[l] else { continue };
                eng.y_into(l, &mut y);
                let is_guest = (l == 1 && parked1) || (l == 2 && parked2);
                if is_guest {
                    // A guest problem in the parked slot finished: bring the owner back.
                    let snap = if l == 1 { &snap1 } else { &snap2 };
                    eng.restore_lane(l, snap);
                    if l == 1 {
                        parked1 = false;
                        assert!(eng.is_active(1), "a lane parked mid-request resumes it");
                    } else {
                        parked2 = false;
                        assert!(!eng.is_active(2));
                        eng.set_target(2, targets[2][next[2]]);
                        next[2] += 1;
                    }
                    continue;
                }
                logs[l].push(rec(r, eng.t(l), &y, eng.stats(l)));
                if l == 2 && next[2] == 3 && !parked2 {
                    // Park lane 2 between requests; run a guest in its slot.
                    eng.save_lane(2, &mut snap2);
                    eng.reset_lane(2, 0.0, &[-3.0, 2.0, 10.0], 3);
                    eng.set_target(2, 1.3);
                    parked2 = true;
                    continue;
                }
                if let Some(&t) = targets[l].get(next[l]) {
                    eng.set_target(l, t);
                    next[l] += 1;
                }
            }
            if calls == 7 && !parked1 {
                // Park lane 1 in the middle of its long request; a guest runs in its slot.
                assert!(eng.is_active(1) && eng.t(1) > 0.0 && eng.t(1) < 6.0);
                eng.save_lane(1, &mut snap1);
                eng.reset_lane(1, 0.5, &[2.0, -1.0, 30.0], 3);
                eng.set_target(1, 2.0);
                parked1 = true;
            }
            if !(0..4).any(|l| eng.is_active(l)) {
                break;
            }
        }
        for l in 0..4 {
            let lanes = LaneLog {
                recs: logs[l].clone(),
                samples: Vec::new(),
            };
            assert_same(&format!("{k:?}, lane {l}"), &lanes, &refs[l]);
        }
    }
}

/// Kernel selection: what is reported in use is what the CPU has, falling back to narrower.
#[test]
fn kernel_selection_falls_back() {
    let mut eng = Dop853Lanes::<4>::new(&Settings::default(), 2);
    assert_eq!(eng.set_kernels(Kernels::Baseline), Kernels::Baseline);
    let avx2 = Kernels::Avx2.available();
    let avx512 = Kernels::Avx512.available();
    let want = if avx2 {
        Kernels::Avx2
    } else {
        Kernels::Baseline
    };
    assert_eq!(eng.set_kernels(Kernels::Avx2), want);
    let want = if avx512 { Kernels::Avx512 } else { want };
    assert_eq!(eng.set_kernels(Kernels::Avx512), want);
    assert_eq!(Kernels::widest(), want);
}

/// The step loop allocates nothing: a warm `run` with a non-allocating observer that
/// evaluates the dense output.
#[test]
fn step_loop_allocates_nothing() {
    let p = duffing_lanes::<8>();
    let lm = Lanes(p);
    for k in ALL_KERNELS.into_iter().filter(|k| k.available()) {
        let mut eng = Dop853Lanes::<8>::new(&Settings::default(), 2);
        eng.set_kernels(k);
        let mut buf = [0.0; 2];
        for l in 0..8 {
            eng.reset_lane(l, 0.0, &[0.1, 0.0], 2);
            eng.set_target(l, 1.0 + l as f64);
        }
        let before = allocations();
        let mut stops = 0;
        while stops < 8 {
            let r = eng.run(&lm, &mut |_, d| {
                d.eval(0.5 * (d.t_start() + d.t_end()), &mut buf)
            });
            stops += r.iter().filter(|r| r.is_some()).count();
        }
        assert_eq!(allocations(), before, "{k:?}");
        let mut snap = LaneSnapshot::new(2);
        let before = allocations();
        eng.save_lane(3, &mut snap);
        eng.restore_lane(5, &snap);
        assert_eq!(allocations(), before);
    }
}
