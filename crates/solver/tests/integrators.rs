//! Integrators, event location and stroboscopic sampling, each against an independent reference:
//! closed-form solutions (harmonic and forced linear oscillators, Kepler's equation, the
//! piecewise solution of a dead-zone oscillator), a published orbit (Arenstorf), measured
//! convergence orders, and a second method.
//!
//! Run optimised: `cargo test --release -p gearsweep-solver --test integrators -- --nocapture`
//! (the measured slopes and step counts are printed).

use std::f64::consts::PI;

use gearsweep_solver::integrate::dop853::Dop853;
use gearsweep_solver::integrate::rk4::Rk4;
use gearsweep_solver::integrate::{DenseOutput, Method, Settings, Stepper, StopReason};
use gearsweep_solver::model::Model;
use gearsweep_solver::section::{Strobe, TimeSeries};

use crate::counting_alloc::allocations;

// ---------------------------------------------------------------------------------------------
// Test models.

/// `x'' = −x`, state `(x, x')`; exact `(cos t, −sin t)` from `(1, 0)`.
struct Harmonic;
impl Model for Harmonic {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        d[0] = y[1];
        d[1] = -y[0];
    }
}

/// Kepler problem `q'' = −q/|q|³` (μ = 1, a = 1, period 2π), state `(q1, q2, p1, p2)`.
struct Kepler;
impl Model for Kepler {
    fn dim(&self) -> usize {
        4
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        let r2 = y[0] * y[0] + y[1] * y[1];
        let r3 = r2 * r2.sqrt();
        d[0] = y[2];
        d[1] = y[3];
        d[2] = -y[0] / r3;
        d[3] = -y[1] / r3;
    }
}

/// Exact Kepler orbit of eccentricity `e` with perihelion at `t = 0`, from Kepler's equation
/// `E − e sin E = t` (solved by Newton's method to rounding).
fn kepler_exact(t: f64, e: f64) -> [f64; 4] {
    let mut ea = t;
    for _ in 0..60 {
        let d = (ea - e * ea.sin() - t) / (1.0 - e * ea.cos());
        ea -= d;
        if d.abs() < 1e-16 * (1.0 + ea.abs()) {
            break;
        }
    }
    let (s, c) = ea.sin_cos();
    let w = 1.0 - e * c;
    let r = (1.0 - e * e).sqrt();
    [c - e, r * s, -s / w, r * c / w]
}

/// The restricted three-body problem of the Arenstorf orbit (Hairer–Nørsett–Wanner, Solving
/// ODEs I, 2nd ed., Sect. II.0, eq. (0.1)), state `(y1, y2, y1', y2')`.
struct Arenstorf;
const AR_MU: f64 = 0.012277471;
/// Initial values and period, HNW I eq. (0.2) (digits as published).
#[allow(clippy::excessive_precision)]
const AR_Y0: [f64; 4] = [0.994, 0.0, 0.0, -2.00158510637908252240537862224];
#[allow(clippy::excessive_precision)]
const AR_PERIOD: f64 = 17.0652165601579625588917206249;
impl Model for Arenstorf {
    fn dim(&self) -> usize {
        4
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        let mu = AR_MU;
        let mup = 1.0 - mu;
        let d1 = ((y[0] + mu).powi(2) + y[1] * y[1]).powf(1.5);
        let d2 = ((y[0] - mup).powi(2) + y[1] * y[1]).powf(1.5);
        d[0] = y[2];
        d[1] = y[3];
        d[2] = y[0] + 2.0 * y[3] - mup * (y[0] + mu) / d1 - mu * (y[0] - mup) / d2;
        d[3] = y[1] - 2.0 * y[2] - mup * y[1] / d1 - mu * y[1] / d2;
    }
}

/// Dead-zone oscillator `x'' = −ω² g(x)`, `g` the dead zone of half-width `b` (free flight for
/// `|x| ≤ b`, harmonic outside). The vector field is continuous with a slope jump at `x = ±b`.
struct DeadZone {
    b: f64,
    omega: f64,
}
impl Model for DeadZone {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        d[0] = y[1];
        d[1] = -self.omega * self.omega * self.g(y[0]);
    }
    /// The branch of the sides the step started on, continued across the surfaces.
    fn rhs_on_sides(&self, _t: f64, y: &[f64], sides: &[i8], d: &mut [f64]) {
        let x = y[0];
        let g = if sides[0] > 0 {
            x - self.b
        } else if sides[1] < 0 {
            x + self.b
        } else if sides[0] < 0 && sides[1] > 0 {
            0.0
        } else {
            // Unknown side (started on a surface): the actual branch.
            self.g(x)
        };
        d[0] = y[1];
        d[1] = -self.omega * self.omega * g;
    }
    fn n_events(&self) -> usize {
        2
    }
    fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
        g[0] = y[0] - self.b;
        g[1] = y[0] + self.b;
    }
}

impl DeadZone {
    fn g(&self, x: f64) -> f64 {
        if x > self.b {
            x - self.b
        } else if x < -self.b {
            x + self.b
        } else {
            0.0
        }
    }

    /// Exact solution from `(0, v0)`, `v0 > 0`, derived piecewise: free flight to `b` (time
    /// `b/v0`), half a harmonic oscillation outside (`π/ω`, leaving with `−v0`), free flight to
    /// `−b` (`2b/v0`), the mirror half oscillation, free flight back to 0. Period `4b/v0 + 2π/ω`.
    fn exact(&self, t: f64, v0: f64) -> [f64; 2] {
        let (b, w) = (self.b, self.omega);
        let tf = b / v0;
        let th = PI / w;
        let period = 4.0 * tf + 2.0 * th;
        let s = t.rem_euclid(period);
        if s < tf {
            [v0 * s, v0]
        } else if s < tf + th {
            let u = w * (s - tf);
            [b + v0 / w * u.sin(), v0 * u.cos()]
        } else if s < 3.0 * tf + th {
            [b - v0 * (s - tf - th), -v0]
        } else if s < 3.0 * tf + 2.0 * th {
            let u = w * (s - 3.0 * tf - th);
            [-b - v0 / w * u.sin(), -v0 * u.cos()]
        } else {
            [-b + v0 * (s - 3.0 * tf - 2.0 * th), v0]
        }
    }

    fn period(&self, v0: f64) -> f64 {
        4.0 * self.b / v0 + 2.0 * PI / self.omega
    }
}

/// Forced damped linear oscillator `x'' + 2ζx' + x = F cos(Ωt)`.
struct Forced {
    zeta: f64,
    force: f64,
    big_omega: f64,
}
impl Model for Forced {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
        d[0] = y[1];
        d[1] = self.force * (self.big_omega * t).cos() - 2.0 * self.zeta * y[1] - y[0];
    }
    fn forcing_period(&self) -> Option<f64> {
        Some(2.0 * PI / self.big_omega)
    }
}

impl Forced {
    /// Steady-state amplitudes `(A, B)` of `x_ss = A cos Ωt + B sin Ωt`.
    fn steady_coefficients(&self) -> (f64, f64) {
        let w2 = self.big_omega * self.big_omega;
        let damp = 2.0 * self.zeta * self.big_omega;
        let den = (1.0 - w2).powi(2) + damp * damp;
        (self.force * (1.0 - w2) / den, self.force * damp / den)
    }

    fn steady(&self, t: f64) -> [f64; 2] {
        let (a, b) = self.steady_coefficients();
        let (s, c) = (self.big_omega * t).sin_cos();
        let w = self.big_omega;
        [a * c + b * s, w * (-a * s + b * c)]
    }

    /// Full solution from `(x0, v0)` at `t = 0`: steady state plus the damped free oscillation
    /// `e^{−ζt}(c1 cos ω_d t + c2 sin ω_d t)`, `ω_d = sqrt(1 − ζ²)`; returns `(x, x', x'')`.
    fn exact(&self, t: f64, x0: f64, v0: f64) -> [f64; 3] {
        let z = self.zeta;
        let wd = (1.0 - z * z).sqrt();
        let ss0 = self.steady(0.0);
        let c1 = x0 - ss0[0];
        let c2 = (v0 - ss0[1] + z * c1) / wd;
        let e = (-z * t).exp();
        let (s, c) = (wd * t).sin_cos();
        let ss = self.steady(t);
        let x = e * (c1 * c + c2 * s) + ss[0];
        let v = e * ((-z * c1 + wd * c2) * c + (-z * c2 - wd * c1) * s) + ss[1];
        let a = self.force * (self.big_omega * t).cos() - 2.0 * z * v - x;
        [x, v, a]
    }
}

/// `y' = y²`, `y(0) = 1`: blows up at `t = 1`.
struct BlowUp;
impl Model for BlowUp {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        d[0] = y[0] * y[0];
    }
}

/// Van der Pol oscillator, μ = 1 (smooth, nonlinear).
struct VanDerPol;
impl Model for VanDerPol {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        d[0] = y[1];
        d[1] = (1.0 - y[0] * y[0]) * y[1] - y[0];
    }
}

// ---------------------------------------------------------------------------------------------
// Helpers.

fn adaptive(tol: f64) -> Settings {
    Settings {
        rtol: tol,
        atol: tol,
        ..Settings::default()
    }
}

/// DOP853 with constant steps `h`: tolerances so loose that every step is accepted and the
/// controller always proposes `6h`, clipped to `h_max = h`.
fn fixed(h: f64) -> Settings {
    Settings {
        rtol: 1e30,
        atol: 1e30,
        h_init: h,
        h_max: h,
        ..Settings::default()
    }
}

fn no_observer() -> impl FnMut(&dyn DenseOutput) {
    |_: &dyn DenseOutput| {}
}

/// A list of numbers in scientific notation.
fn sci(v: &[f64], digits: usize) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:.digits$e}")).collect();
    format!("[{}]", items.join(", "))
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Least-squares slope of `log(err)` against `log(x)`.
fn log_slope(x: &[f64], err: &[f64]) -> f64 {
    let n = x.len() as f64;
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = err.iter().map(|v| v.ln()).collect();
    let mx = lx.iter().sum::<f64>() / n;
    let my = ly.iter().sum::<f64>() / n;
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx).powi(2)).sum();
    sxy / sxx
}

fn run_to<S: Stepper, M: Model>(s: &mut S, m: &M, t0: f64, y0: &[f64], t1: f64) -> StopReason {
    s.reset(t0, y0);
    s.advance_to(m, t1, &mut no_observer())
}

// ---------------------------------------------------------------------------------------------
// Smooth problems: accuracy and orders.

/// Arenstorf orbit: after one period (HNW I eq. (0.2)) the state returns to its initial value.
/// The global error follows the tolerance (slope ≈ 1 in log-log: "tolerance proportionality").
#[test]
fn dop853_arenstorf_error_follows_tolerance() {
    let tols = [1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12];
    let mut errs = Vec::new();
    for &tol in &tols {
        let mut s = Dop853::new(&adaptive(tol), 4, 0);
        assert_eq!(
            run_to(&mut s, &Arenstorf, 0.0, &AR_Y0, AR_PERIOD),
            StopReason::Reached
        );
        let e = max_diff(s.y(), &AR_Y0);
        println!(
            "arenstorf tol {tol:.0e}: error {e:.3e}, {} accepted, {} rejected",
            s.stats().accepted,
            s.stats().rejected
        );
        errs.push(e);
    }
    let slope = log_slope(&tols, &errs);
    // How strongly the orbit amplifies a perturbation over one period: the largest response
    // |Δy(T)| / |Δy(0)| to a perturbation of one initial component (tight tolerance).
    let mut base = Dop853::new(&adaptive(1e-13), 4, 0);
    assert_eq!(
        run_to(&mut base, &Arenstorf, 0.0, &AR_Y0, AR_PERIOD),
        StopReason::Reached
    );
    let mut amplification: f64 = 0.0;
    for j in 0..4 {
        let mut y0 = AR_Y0;
        y0[j] += 1e-7;
        let mut s = Dop853::new(&adaptive(1e-13), 4, 0);
        assert_eq!(
            run_to(&mut s, &Arenstorf, 0.0, &y0, AR_PERIOD),
            StopReason::Reached
        );
        amplification = amplification.max(max_diff(s.y(), base.y()) / 1e-7);
    }
    println!(
        "arenstorf: slope of error vs tolerance {slope:.3}; perturbation amplification over one \
         period {amplification:.3e}"
    );
    assert!((0.8..=1.2).contains(&slope), "slope {slope}");
    for (e, tol) in errs.iter().zip(&tols) {
        // Each step's local error is held near `tol` (scaled by 1 + |y| ≤ ~3 here); each is
        // amplified at most like a perturbation of the initial state (the close approach to
        // the Earth comes at the end of the orbit).
        assert!(*e < 3.0 * amplification * tol, "error {e} at tol {tol}");
    }
}

/// DOP853 with constant steps on the Kepler orbit (e = 0.1) over one period, where the exact
/// state is the initial one: the global error falls like h⁸.
#[test]
fn dop853_fixed_step_order_is_eight() {
    // e = 0.1: with larger eccentricities the perihelion passage keeps these step sizes out of
    // the asymptotic range.
    let y0 = kepler_exact(0.0, 0.1);
    let ns = [20.0, 24.0, 32.0, 40.0, 48.0, 64.0];
    let mut hs = Vec::new();
    let mut errs = Vec::new();
    for &n in &ns {
        let h = 2.0 * PI / n;
        let mut s = Dop853::new(&fixed(h), 4, 0);
        assert_eq!(
            run_to(&mut s, &Kepler, 0.0, &y0, 2.0 * PI),
            StopReason::Reached
        );
        let st = s.stats();
        assert_eq!(st.rejected, 0);
        assert!(
            (st.accepted as f64 - n).abs() <= 1.0,
            "{} steps",
            st.accepted
        );
        hs.push(h);
        errs.push(max_diff(s.y(), &y0));
    }
    let slope = log_slope(&hs, &errs);
    let errs_sci = sci(&errs, 3);
    println!("dop853 fixed-step Kepler: errors {errs_sci}, slope {slope:.3}");
    assert!((7.3..=9.0).contains(&slope), "slope {slope}");
}

/// RK4 on the same orbit: global error like h⁴.
#[test]
fn rk4_fixed_step_order_is_four() {
    let y0 = kepler_exact(0.0, 0.5);
    let ns = [400.0, 600.0, 800.0, 1200.0, 1600.0];
    let mut hs = Vec::new();
    let mut errs = Vec::new();
    for &n in &ns {
        let h = 2.0 * PI / n;
        let mut s = Rk4::new(&Settings::default(), h, 4, 0);
        assert_eq!(
            run_to(&mut s, &Kepler, 0.0, &y0, 2.0 * PI),
            StopReason::Reached
        );
        assert!((s.stats().accepted as f64 - n).abs() <= 1.0);
        assert_eq!(s.stats().rhs_evals, 4 * s.stats().accepted + 1);
        hs.push(h);
        errs.push(max_diff(s.y(), &y0));
    }
    let slope = log_slope(&hs, &errs);
    let errs_sci = sci(&errs, 3);
    println!("rk4 fixed-step Kepler: errors {errs_sci}, slope {slope:.3}");
    assert!((3.7..=4.5).contains(&slope), "slope {slope}");
}

/// One DOP853 step of size h from exact data near aphelion: the dense output at the step's middle
/// has local error O(h⁸) (a 7th-order interpolant), the step's end O(h⁹) (8th order).
#[test]
fn dop853_dense_output_local_order_is_seven() {
    let e = 0.5;
    let t0 = PI - 0.6;
    let y0 = kepler_exact(t0, e);
    let hs = [1.2, 1.0, 0.8, 0.65, 0.5];
    let mut mid_errs = Vec::new();
    let mut end_errs = Vec::new();
    let mut y = [0.0; 4];
    for &h in &hs {
        let mut s = Dop853::new(&fixed(h), 4, 0);
        s.reset(t0, &y0);
        let mut mid = f64::NAN;
        let stop = s.advance_to(&Kepler, t0 + h, &mut |d: &dyn DenseOutput| {
            d.eval(t0 + 0.5 * h, &mut y);
            mid = max_diff(&y, &kepler_exact(t0 + 0.5 * h, e));
        });
        assert_eq!(stop, StopReason::Reached);
        assert_eq!(s.stats().accepted, 1);
        mid_errs.push(mid);
        end_errs.push(max_diff(s.y(), &kepler_exact(t0 + h, e)));
    }
    let mid_slope = log_slope(&hs, &mid_errs);
    let end_slope = log_slope(&hs, &end_errs);
    let mid_errs_sci = sci(&mid_errs, 3);
    let end_errs_sci = sci(&end_errs, 3);
    println!(
        "dop853 one step: mid errors {mid_errs_sci} slope {mid_slope:.3} (order {:.2}); \
         end errors {end_errs_sci} slope {end_slope:.3} (order {:.2})",
        mid_slope - 1.0,
        end_slope - 1.0
    );
    assert!((7.3..=9.0).contains(&mid_slope), "mid slope {mid_slope}");
    assert!((8.3..=10.0).contains(&end_slope), "end slope {end_slope}");
}

/// The RK4 Hermite dense output, over a whole orbit: max error at step midpoints falls like h⁴.
#[test]
fn rk4_dense_output_order_is_four() {
    let e = 0.5;
    let y0 = kepler_exact(0.0, e);
    let ns = [400.0, 600.0, 800.0, 1200.0];
    let mut hs = Vec::new();
    let mut errs = Vec::new();
    let mut y = [0.0; 4];
    for &n in &ns {
        let h = 2.0 * PI / n;
        let mut s = Rk4::new(&Settings::default(), h, 4, 0);
        s.reset(0.0, &y0);
        let mut worst: f64 = 0.0;
        let stop = s.advance_to(&Kepler, 2.0 * PI, &mut |d: &dyn DenseOutput| {
            let tm = 0.5 * (d.t_start() + d.t_end());
            d.eval(tm, &mut y);
            worst = worst.max(max_diff(&y, &kepler_exact(tm, e)));
        });
        assert_eq!(stop, StopReason::Reached);
        hs.push(h);
        errs.push(worst);
    }
    let slope = log_slope(&hs, &errs);
    let errs_sci = sci(&errs, 3);
    println!("rk4 Hermite dense output: errors {errs_sci}, slope {slope:.3}");
    assert!((3.7..=4.5).contains(&slope), "slope {slope}");
}

/// Adaptive DOP853 on the Kepler orbit at tol 1e-12: the dense output inside every step is as
/// accurate as the step ends (compared with Kepler's equation at 7 interior points per step).
#[test]
fn dop853_dense_output_matches_exact_inside_steps() {
    let e = 0.5;
    let y0 = kepler_exact(0.0, e);
    let mut s = Dop853::new(&adaptive(1e-12), 4, 0);
    s.reset(0.0, &y0);
    let mut y = [0.0; 4];
    let mut worst_inside: f64 = 0.0;
    let mut worst_end: f64 = 0.0;
    let mut steps = 0;
    let stop = s.advance_to(&Kepler, 6.0 * PI, &mut |d: &dyn DenseOutput| {
        steps += 1;
        let (a, b) = (d.t_start(), d.t_end());
        for j in 1..8 {
            let t = a + (b - a) * j as f64 / 8.0;
            d.eval(t, &mut y);
            worst_inside = worst_inside.max(max_diff(&y, &kepler_exact(t, e)));
        }
        d.eval(b, &mut y);
        worst_end = worst_end.max(max_diff(&y, &kepler_exact(b, e)));
    });
    assert_eq!(stop, StopReason::Reached);
    println!(
        "dense inside steps: {steps} steps, worst inside {worst_inside:.3e}, worst at ends \
         {worst_end:.3e}"
    );
    assert!(worst_end < 1e-9, "{worst_end}");
    assert!(
        worst_inside < 2.0 * worst_end + 1e-12,
        "{worst_inside} vs {worst_end}"
    );
}

/// An 11-component linear ring, y_i' = −0.3 y_i + sin(t) y_{i+1}: more components than one
/// block of the DOP853 loops, none alike.
struct Ring;

impl Model for Ring {
    fn dim(&self) -> usize {
        11
    }
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        for i in 0..11 {
            dydt[i] = -0.3 * y[i] + t.sin() * y[(i + 1) % 11];
        }
    }
}

/// `DenseOutput::eval_component` is `eval`'s component bit for bit, whichever of the two builds
/// the step's interpolant first (DOP853 builds it lazily), for DOP853 and RK4.
#[test]
fn one_component_of_the_dense_output_is_the_whole_evaluation_s() {
    fn check<S: Stepper>(name: &str, s: &mut S) {
        let y0: Vec<f64> = (0..11).map(|i| 1.0 + 0.1 * i as f64).collect();
        s.reset(0.0, &y0);
        let (mut y, mut scratch) = ([0.0; 11], [0.0; 11]);
        let (mut steps, mut checked) = (0usize, 0usize);
        let stop = s.advance_to(&Ring, 3.0, &mut |d: &dyn DenseOutput| {
            steps += 1;
            let (a, b) = (d.t_start(), d.t_end());
            let c = steps % 11;
            let t = a + (b - a) * 0.37;
            // Odd steps: one component first (it builds the interpolant); even: all first.
            let one = if steps % 2 == 1 {
                let v = d.eval_component(t, c, &mut scratch);
                d.eval(t, &mut y);
                v
            } else {
                d.eval(t, &mut y);
                d.eval_component(t, c, &mut scratch)
            };
            assert_eq!(
                one.to_bits(),
                y[c].to_bits(),
                "{name}: step {steps}, component {c}"
            );
            for k in 0..11 {
                let v = d.eval_component(b, k, &mut scratch);
                d.eval(b, &mut y);
                assert_eq!(v.to_bits(), y[k].to_bits(), "{name}: end, component {k}");
                checked += 1;
            }
        });
        assert_eq!(stop, StopReason::Reached, "{name}");
        assert!(steps > 10 && checked == 11 * steps, "{name}: {steps} steps");
    }
    check("dop853", &mut Dop853::new(&adaptive(1e-10), 11, 0));
    check("rk4", &mut Rk4::new(&Settings::default(), 0.05, 11, 0));
}

/// RK4 (h = 1e-3) and DOP853 (tol 1e-13) on Van der Pol agree to 1e-9.
#[test]
fn rk4_and_dop853_agree_on_van_der_pol() {
    let y0 = [2.0, 0.0];
    let mut a = Dop853::new(&adaptive(1e-13), 2, 0);
    let mut b = Rk4::new(&Settings::default(), 1e-3, 2, 0);
    assert_eq!(
        run_to(&mut a, &VanDerPol, 0.0, &y0, 8.0),
        StopReason::Reached
    );
    assert_eq!(
        run_to(&mut b, &VanDerPol, 0.0, &y0, 8.0),
        StopReason::Reached
    );
    let d = max_diff(a.y(), b.y());
    println!("van der pol: |dop853 − rk4| = {d:.3e}, y = {:?}", a.y());
    assert!(d < 1e-9, "{d}");
    // And via the run-time dispatch.
    let set = Settings {
        method: Method::Rk4 { h: 1e-3 },
        ..Settings::default()
    };
    let mut c = gearsweep_solver::integrate::AnyStepper::new(&set, 2, 0);
    assert_eq!(
        run_to(&mut c, &VanDerPol, 0.0, &y0, 8.0),
        StopReason::Reached
    );
    assert_eq!(c.y(), b.y());
}

// ---------------------------------------------------------------------------------------------
// Events.

const DZ: DeadZone = DeadZone { b: 0.5, omega: 2.0 };
const DZ_V0: f64 = 1.0;
/// End time: a little over three periods (12 crossings of ±b), not on a kink.
const DZ_T_END: f64 = 16.9;

/// Number of crossings of ±b in (0, t) for the exact solution.
fn dz_crossings(t: f64) -> u64 {
    let tf = DZ.b / DZ_V0;
    let th = PI / DZ.omega;
    let p = DZ.period(DZ_V0);
    let marks = [tf, tf + th, 3.0 * tf + th, 3.0 * tf + 2.0 * th];
    let full = (t / p).floor();
    let s = t - full * p;
    4 * full as u64 + marks.iter().filter(|&&m| m < s).count() as u64
}

fn dead_zone_error<S: Stepper>(s: &mut S) -> f64 {
    assert_eq!(
        run_to(s, &DZ, 0.0, &[0.0, DZ_V0], DZ_T_END),
        StopReason::Reached
    );
    max_diff(s.y(), &DZ.exact(DZ_T_END, DZ_V0))
}

/// The exact dead-zone solution is consistent: continuous across its pieces and it solves the
/// ODE (finite differences), so it can serve as the reference below.
#[test]
fn dead_zone_reference_is_a_solution() {
    let p = DZ.period(DZ_V0);
    let mut d = [0.0; 2];
    for i in 0..2000 {
        let t = p * i as f64 / 1000.0 + 1e-3;
        let hd = 1e-5;
        let (a, b) = (DZ.exact(t - hd, DZ_V0), DZ.exact(t + hd, DZ_V0));
        let y = DZ.exact(t, DZ_V0);
        DZ.rhs(t, &y, &mut d);
        for k in 0..2 {
            let fd = (b[k] - a[k]) / (2.0 * hd);
            assert!((fd - d[k]).abs() < 1e-6, "t {t}: {fd} vs {}", d[k]);
        }
    }
}

/// The dead-zone model without [`Model::rhs_on_sides`] (the default: stages see the kink).
struct PlainDeadZone(DeadZone);
impl Model for PlainDeadZone {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
        self.0.rhs(t, y, d)
    }
    fn n_events(&self) -> usize {
        2
    }
    fn events(&self, t: f64, y: &[f64], g: &mut [f64]) {
        self.0.events(t, y, g)
    }
}

fn dead_zone_error_of<S: Stepper, M: Model>(s: &mut S, m: &M) -> f64 {
    assert_eq!(
        run_to(s, m, 0.0, &[0.0, DZ_V0], DZ_T_END),
        StopReason::Reached
    );
    max_diff(s.y(), &DZ.exact(DZ_T_END, DZ_V0))
}

/// DOP853 with constant steps on the dead-zone oscillator. With event location every kink is
/// a step boundary and the error falls like h⁸; without it every step across a kink makes an
/// O(h²) error and the order collapses. (Also printed: location with a model that does not
/// freeze its branch inside a step, where Runge–Kutta stage values land across the surface.)
#[test]
fn dop853_events_keep_the_order_across_kinks() {
    let hs = [0.32, 0.25, 0.2, 0.16, 0.125];
    let mut with = Vec::new();
    let mut plain = Vec::new();
    let mut without = Vec::new();
    let mut redos = Vec::new();
    for &h in &hs {
        let mut s = Dop853::new(&fixed(h), 2, 2);
        with.push(dead_zone_error(&mut s));
        assert_eq!(s.stats().events, dz_crossings(DZ_T_END));
        redos.push(s.stats().rejected);
        let mut s = Dop853::new(&fixed(h), 2, 2);
        plain.push(dead_zone_error_of(&mut s, &PlainDeadZone(DZ)));
        assert_eq!(s.stats().events, dz_crossings(DZ_T_END));
        let mut s = Dop853::new(
            &Settings {
                locate_events: false,
                ..fixed(h)
            },
            2,
            2,
        );
        without.push(dead_zone_error(&mut s));
        assert_eq!(s.stats().events, 0);
    }
    let slope_with = log_slope(&hs, &with);
    let slope_plain = log_slope(&hs, &plain);
    let slope_without = log_slope(&hs, &without);
    let with_sci = sci(&with, 3);
    let plain_sci = sci(&plain, 3);
    let without_sci = sci(&without, 3);
    println!(
        "dead zone, DOP853 fixed h {hs:?}, {} events",
        dz_crossings(DZ_T_END)
    );
    println!(
        "  events, frozen branches: errors {with_sci}, slope {slope_with:.3}, redos {redos:?}"
    );
    println!("  events, plain rhs:       errors {plain_sci}, slope {slope_plain:.3}");
    println!("  no event location:       errors {without_sci}, slope {slope_without:.3}");
    assert!((7.3..=9.0).contains(&slope_with), "{slope_with}");
    assert!(slope_without < slope_with - 3.0, "{slope_without}");
    for (w, wo) in with.iter().zip(&without) {
        assert!(*w < 1e-3 * wo, "{w} vs {wo}");
    }
}

/// Adaptive DOP853 on the dead-zone oscillator: with events the global error follows the
/// tolerance (a small multiple of it, from ~100 steps); without, the error estimator does not
/// see the kinks reliably, the error is larger at every tolerance, and it costs more work.
#[test]
fn dop853_adaptive_with_and_without_events() {
    let tols = [1e-6, 1e-8, 1e-10, 1e-12];
    let mut with = Vec::new();
    let mut without = Vec::new();
    let mut work_with = Vec::new();
    let mut work_without = Vec::new();
    for &tol in &tols {
        let mut s = Dop853::new(&adaptive(tol), 2, 2);
        with.push(dead_zone_error(&mut s));
        work_with.push(s.stats().rhs_evals as f64);
        assert_eq!(s.stats().events, dz_crossings(DZ_T_END));
        let mut s = Dop853::new(
            &Settings {
                locate_events: false,
                ..adaptive(tol)
            },
            2,
            2,
        );
        without.push(dead_zone_error(&mut s));
        work_without.push(s.stats().rhs_evals as f64);
    }
    let slope_with = log_slope(&tols, &with);
    let slope_without = log_slope(&tols, &without);
    let with_sci = sci(&with, 3);
    let without_sci = sci(&without, 3);
    println!("dead zone, DOP853 adaptive, tol {tols:?}");
    println!("  with events:    errors {with_sci}, rhs {work_with:?}, err~tol^{slope_with:.2}");
    println!(
        "  without events: errors {without_sci}, rhs {work_without:?}, err~tol^{slope_without:.2}"
    );
    assert!((0.9..=1.1).contains(&slope_with), "{slope_with}");
    for i in 0..tols.len() {
        assert!(
            with[i] < 20.0 * tols[i],
            "error {} at tol {}",
            with[i],
            tols[i]
        );
        assert!(without[i] > 3.0 * with[i]);
        assert!(work_without[i] > work_with[i]);
    }
}

/// RK4 with events: 4th order across kinks (shortened steps end on each kink).
#[test]
fn rk4_events_keep_the_order_across_kinks() {
    let hs = [0.1, 0.08, 0.064, 0.05, 0.04];
    let mut with = Vec::new();
    let mut without = Vec::new();
    for &h in &hs {
        let mut s = Rk4::new(&Settings::default(), h, 2, 2);
        with.push(dead_zone_error(&mut s));
        assert_eq!(s.stats().events, dz_crossings(DZ_T_END));
        let set = Settings {
            locate_events: false,
            ..Settings::default()
        };
        let mut s = Rk4::new(&set, h, 2, 2);
        without.push(dead_zone_error(&mut s));
    }
    let slope_with = log_slope(&hs, &with);
    let slope_without = log_slope(&hs, &without);
    println!("dead zone, RK4 h {hs:?}");
    let with_sci = sci(&with, 3);
    println!("  with events:    errors {with_sci}, slope {slope_with:.3}");
    let without_sci = sci(&without, 3);
    println!("  without events: errors {without_sci}, slope {slope_without:.3}");
    assert!((3.7..=4.6).contains(&slope_with), "{slope_with}");
    assert!(with[hs.len() - 1] < 0.1 * without[hs.len() - 1]);
}

/// Starting exactly on a surface (x = b) and stopping on one must not double-count crossings.
#[test]
fn start_on_a_surface_and_restart_after_an_event() {
    let tf = DZ.b / DZ_V0;
    let th = PI / DZ.omega;
    // Land just after the first crossing (t = tf), then continue.
    let mut s = Dop853::new(&adaptive(1e-12), 2, 2);
    s.reset(0.0, &[0.0, DZ_V0]);
    for t in [tf + 1e-9, tf + th, DZ_T_END] {
        assert_eq!(
            s.advance_to(&DZ, t, &mut no_observer()),
            StopReason::Reached
        );
    }
    assert_eq!(s.stats().events, dz_crossings(DZ_T_END));
    let err = max_diff(s.y(), &DZ.exact(DZ_T_END, DZ_V0));
    assert!(err < 1e-10, "{err}");
    // Start on the surface x = b itself, moving outwards.
    let y_b = DZ.exact(tf, DZ_V0);
    let mut s = Dop853::new(&adaptive(1e-12), 2, 2);
    s.reset(tf, &[DZ.b, y_b[1]]);
    assert_eq!(
        s.advance_to(&DZ, DZ_T_END, &mut no_observer()),
        StopReason::Reached
    );
    assert_eq!(s.stats().events, dz_crossings(DZ_T_END) - 1);
    let err = max_diff(s.y(), &DZ.exact(DZ_T_END, DZ_V0));
    assert!(err < 1e-10, "{err}");
}

// ---------------------------------------------------------------------------------------------
// Landing, budgets, blow-up, allocation.

/// `advance_to(t)` lands on `t` bit for bit; sampling every period costs (almost) no extra steps.
#[test]
fn exact_landing_and_sampling_does_not_shorten_steps() {
    let targets = [0.1, 1.0 / 3.0, 2.0, 2.0 + 1e-12, 7.123456789, 50.0];
    for method in [Method::Dop853, Method::Rk4 { h: 0.01 }] {
        let set = Settings {
            method,
            ..adaptive(1e-10)
        };
        let mut s = gearsweep_solver::integrate::AnyStepper::new(&set, 2, 0);
        s.reset(0.0, &[1.0, 0.0]);
        for &t in &targets {
            assert_eq!(
                s.advance_to(&Harmonic, t, &mut no_observer()),
                StopReason::Reached
            );
            assert_eq!(s.t().to_bits(), t.to_bits(), "{method:?} at {t}");
            let e = max_diff(s.y(), &[t.cos(), -t.sin()]);
            assert!(e < 1e-8, "{method:?} at {t}: {e}");
        }
    }

    let periods = 200;
    let tp = 2.0 * PI;
    let mut one = Dop853::new(&adaptive(1e-10), 2, 0);
    assert_eq!(
        run_to(&mut one, &Harmonic, 0.0, &[1.0, 0.0], periods as f64 * tp),
        StopReason::Reached
    );
    let mut sampled = Dop853::new(&adaptive(1e-10), 2, 0);
    sampled.reset(0.0, &[1.0, 0.0]);
    for k in 1..=periods {
        assert_eq!(
            sampled.advance_to(&Harmonic, k as f64 * tp, &mut no_observer()),
            StopReason::Reached
        );
    }
    let (a, b) = (one.stats(), sampled.stats());
    let per_period = a.accepted as f64 / periods as f64;
    println!(
        "harmonic, rtol=atol=1e-10: one call {} accepted / {} rejected ({per_period:.2} steps per \
         period, {:.1} rhs per period); sampled every period {} accepted / {} rejected",
        a.accepted,
        a.rejected,
        a.rhs_evals as f64 / periods as f64,
        b.accepted,
        b.rejected
    );
    let rel = (b.accepted as f64 - a.accepted as f64) / a.accepted as f64;
    assert!(rel.abs() < 0.05, "{rel}");
    let e = max_diff(sampled.y(), &[1.0, 0.0]);
    assert!(e < 1e-7, "{e}");
}

#[test]
fn blow_up_is_reported_not_panicked() {
    for method in [Method::Dop853, Method::Rk4 { h: 1e-3 }] {
        let set = Settings {
            method,
            ..adaptive(1e-10)
        };
        let mut s = gearsweep_solver::integrate::AnyStepper::new(&set, 1, 0);
        let stop = run_to(&mut s, &BlowUp, 0.0, &[1.0], 2.0);
        println!("y' = y²: {method:?} stops with {stop:?} at t = {}", s.t());
        assert!(
            matches!(stop, StopReason::NonFinite | StopReason::StepTooSmall),
            "{stop:?}"
        );
        assert!(s.t() < 1.01, "{}", s.t());
    }
}

#[test]
fn step_budget_and_bad_requests() {
    let set = Settings {
        max_steps: 10,
        ..adaptive(1e-10)
    };
    let mut s = Dop853::new(&set, 2, 0);
    assert_eq!(
        run_to(&mut s, &Harmonic, 0.0, &[1.0, 0.0], 100.0),
        StopReason::MaxSteps
    );
    assert!(s.t() > 0.0 && s.t() < 100.0);
    // Continuing gives another budget.
    assert_eq!(
        s.advance_to(&Harmonic, s.t() + 0.1, &mut no_observer()),
        StopReason::Reached
    );
    assert_eq!(
        s.advance_to(&Harmonic, f64::NAN, &mut no_observer()),
        StopReason::NonFinite
    );
    assert_eq!(
        s.advance_to(&Harmonic, s.t() - 1.0, &mut no_observer()),
        StopReason::StepTooSmall
    );
    let mut r = Rk4::new(&Settings::default(), 0.0, 2, 0);
    assert_eq!(
        run_to(&mut r, &Harmonic, 0.0, &[1.0, 0.0], 1.0),
        StopReason::StepTooSmall
    );
    let mut d = Dop853::new(&adaptive(1e-8), 2, 0);
    assert_eq!(
        run_to(&mut d, &Harmonic, 0.0, &[f64::NAN, 0.0], 1.0),
        StopReason::NonFinite
    );
}

/// After warm-up, stepping (with events, dense output and the sampler with a time series) does
/// not allocate.
#[test]
fn the_step_loop_does_not_allocate() {
    let mut s = Dop853::new(&adaptive(1e-10), 2, 2);
    s.reset(0.0, &[0.0, DZ_V0]);
    let mut y = [0.0; 2];
    let mut obs = |d: &dyn DenseOutput| d.eval(0.5 * (d.t_start() + d.t_end()), &mut y);
    assert_eq!(s.advance_to(&DZ, 1.0, &mut obs), StopReason::Reached);
    let before = allocations();
    assert_eq!(s.advance_to(&DZ, 20.0, &mut obs), StopReason::Reached);
    assert_eq!(allocations() - before, 0);
    assert!(s.stats().events > 4);

    let mut r = Rk4::new(&Settings::default(), 0.01, 2, 2);
    r.reset(0.0, &[0.0, DZ_V0]);
    assert_eq!(r.advance_to(&DZ, 1.0, &mut obs), StopReason::Reached);
    let before = allocations();
    assert_eq!(r.advance_to(&DZ, 20.0, &mut obs), StopReason::Reached);
    assert_eq!(allocations() - before, 0);

    let model = Forced {
        zeta: 0.05,
        force: 0.5,
        big_omega: 1.3,
    };
    let mut strobe = Strobe::for_model(&model, 0.2).unwrap();
    let mut ts = TimeSeries::new(2, 32, &[0, 1], &[1]).unwrap();
    let mut pts = Vec::new();
    let mut s = Dop853::new(&adaptive(1e-10), 2, 0);
    s.reset(0.0, &[0.0, 0.0]);
    assert_eq!(
        strobe.run(&mut s, &model, 10, &mut pts, Some(&mut ts)),
        StopReason::Reached
    );
    pts.clear();
    ts.clear();
    let before = allocations();
    assert_eq!(
        strobe.run(&mut s, &model, 10, &mut pts, Some(&mut ts)),
        StopReason::Reached
    );
    assert_eq!(allocations() - before, 0);
    assert_eq!(ts.len(), 10 * 32);
}

// ---------------------------------------------------------------------------------------------
// Stroboscopic sampling.

/// Forced linear oscillator: the Poincaré points equal the analytic solution (transient plus
/// steady state) at every τ_k, and the analytic steady state once the transient has decayed; the
/// dense series of x, x', x'' matches the analytic ones; blocks join seamlessly.
#[test]
fn strobe_on_a_forced_linear_oscillator() {
    let model = Forced {
        zeta: 0.1,
        force: 0.7,
        big_omega: 1.3,
    };
    let (x0, v0) = (0.3, -0.2);
    let tau0 = 0.4;
    let period = model.forcing_period().unwrap();
    let spp = 16;
    let n = 60;

    let mut strobe = Strobe::for_model(&model, tau0).unwrap();
    let mut s = Dop853::new(&adaptive(1e-11), 2, 0);
    s.reset(0.0, &[x0, v0]);
    let mut pts = Vec::new();
    let mut ts = TimeSeries::new(2, spp, &[0, 1], &[1]).unwrap();
    assert_eq!(
        strobe.run(&mut s, &model, n, &mut pts, Some(&mut ts)),
        StopReason::Reached
    );
    assert_eq!(pts.len(), 2 * n);
    // τ_0 = 0.4 lies after the start: the points are at τ_0 … τ_{n−1}.
    assert_eq!(s.t(), strobe.section_time(n as i64 - 1));

    let mut worst: f64 = 0.0;
    for (k, p) in pts.chunks(2).enumerate() {
        let tk = tau0 + k as f64 * period;
        let ex = model.exact(tk, x0, v0);
        worst = worst.max(max_diff(p, &ex[..2]));
    }
    // After 40 periods the transient is below e^{−0.1·40·2π/1.3} ≈ 4e-9 of its size.
    let mut worst_ss: f64 = 0.0;
    for (k, p) in pts.chunks(2).enumerate().skip(45) {
        let tk = tau0 + k as f64 * period;
        worst_ss = worst_ss.max(max_diff(p, &model.steady(tk)));
    }
    println!("forced oscillator: Poincaré error {worst:.3e}, vs steady state {worst_ss:.3e}");
    assert!(worst < 1e-9, "{worst}");
    assert!(worst_ss < 1e-9, "{worst_ss}");
    // Successive late points coincide (period-1 response).
    let last = &pts[2 * (n - 1)..];
    let prev = &pts[2 * (n - 2)..2 * (n - 1)];
    assert!(max_diff(last, prev) < 1e-9);

    // The dense series: n·S evenly spaced samples in (0, τ_{n−1}], the last on the section.
    // The first call starts at 0, before τ_0: the grid points of (0, τ_0] come first.
    let head = (tau0 / (period / spp as f64)).ceil() as usize;
    assert_eq!(ts.len(), (n - 1) * spp + head);
    let first = ts.t()[0];
    assert!(first > 0.0 && first <= period / spp as f64, "{first}");
    assert_eq!(*ts.t().last().unwrap(), strobe.section_time(n as i64 - 1));
    let mut worst_series: [f64; 3] = [0.0; 3];
    for (i, &t) in ts.t().iter().enumerate() {
        let ex = model.exact(t, x0, v0);
        let got = [ts.column(0)[i], ts.column(1)[i], ts.derivative(0)[i]];
        for c in 0..3 {
            worst_series[c] = worst_series[c].max((got[c] - ex[c]).abs());
        }
        if i > 0 {
            let dt = t - ts.t()[i - 1];
            assert!((dt - period / spp as f64).abs() < 1e-12, "spacing {dt}");
        }
    }
    let worst_series_sci = sci(&worst_series, 3);
    println!("forced oscillator series errors (x, x', x''): {worst_series_sci}");
    for w in worst_series {
        assert!(w < 1e-9, "{w}");
    }

    // Blocks: 3 × 20 periods give the same points and series, bit for bit.
    let mut s2 = Dop853::new(&adaptive(1e-11), 2, 0);
    s2.reset(0.0, &[x0, v0]);
    let mut pts2 = Vec::new();
    let mut ts2 = TimeSeries::new(2, spp, &[0, 1], &[1]).unwrap();
    let mut all_t = Vec::new();
    for _ in 0..3 {
        ts2.clear();
        assert_eq!(
            strobe.run(&mut s2, &model, 20, &mut pts2, Some(&mut ts2)),
            StopReason::Reached
        );
        all_t.extend_from_slice(ts2.t());
    }
    assert_eq!(pts2, pts);
    assert_eq!(all_t, ts.t());
    assert_eq!(ts2.column(0), &ts.column(0)[ts.len() - 20 * spp..]);

    // The same with RK4: agrees with the DOP853 points to RK4 accuracy, which falls like h⁴.
    let mut dev = Vec::new();
    for steps_per_period in [100.0, 200.0] {
        let mut r = Rk4::new(&Settings::default(), period / steps_per_period, 2, 0);
        r.reset(0.0, &[x0, v0]);
        let mut pr = Vec::new();
        assert_eq!(
            strobe.run(&mut r, &model, n, &mut pr, None),
            StopReason::Reached
        );
        dev.push(max_diff(&pr, &pts));
    }
    let ratio = dev[0] / dev[1];
    println!("forced oscillator: RK4 (T/100, T/200) vs DOP853 Poincaré points {:.3e} {:.3e}, ratio {ratio:.2}", dev[0], dev[1]);
    assert!((12.0..=20.0).contains(&ratio), "{ratio}");
    assert!(dev[1] < 1e-7, "{}", dev[1]);
}

/// Landing on every section time must cost about what the landing steps themselves cost, no
/// more: on the paper gear model at ω_h = 1.5 (on its period-1 attractor, 200 periods in),
/// 100 periods sampled every period against the same 100 periods in one call from the same
/// state. The sampled run may take about one extra (short) step every other period, and must
/// not reject more steps than the unsampled one beyond a few. Before the fix (the error of the
/// shortened landing step entered the PI memory) it rejected 300 steps against 192.
/// The rejection rate itself (about 12 % here) is the controller's on this problem, not the
/// sampling's: the unsampled run has it too.
#[test]
fn landing_on_section_times_keeps_the_step_sequence() {
    use gearsweep_solver::model::bevel::{BevelGear, DIM};
    use gearsweep_solver::model::params::BevelParams;

    let mut params = BevelParams::preset("paper").expect("the preset exists");
    params.omega_h = 1.5;
    let model = BevelGear::new(&params).expect("the preset is valid");
    let period = model.forcing_period().expect("the model is forced");
    let settings = Settings::default();

    let mut sampled = Dop853::new(&settings, DIM, model.n_events());
    sampled.reset(0.0, &[0.0; DIM]);
    let mut strobe = Strobe::for_model(&model, 0.0).expect("forced");
    let mut points = Vec::new();
    assert_eq!(
        strobe.run(&mut sampled, &model, 200, &mut points, None),
        StopReason::Reached
    );
    let start = sampled.stats();
    let y_start = sampled.y().to_vec();
    assert_eq!(
        strobe.run(&mut sampled, &model, 100, &mut points, None),
        StopReason::Reached
    );
    let s = sampled.stats();
    let (acc_s, rej_s) = (s.accepted - start.accepted, s.rejected - start.rejected);

    let mut one = Dop853::new(&settings, DIM, model.n_events());
    one.reset(200.0 * period, &y_start);
    assert_eq!(
        one.advance_to(&model, 300.0 * period, &mut no_observer()),
        StopReason::Reached
    );
    let u = one.stats();
    println!(
        "paper ω_h = 1.5, 100 periods: sampled {acc_s} accepted / {rej_s} rejected, one call {} \
         / {}",
        u.accepted, u.rejected
    );
    let extra_accepted = (acc_s as f64 - u.accepted as f64) / u.accepted as f64;
    assert!((-0.01..=0.05).contains(&extra_accepted), "{extra_accepted}");
    assert!(
        rej_s as f64 <= 1.1 * u.rejected as f64 + 5.0,
        "{rej_s} rejected sampled vs {} in one call",
        u.rejected
    );
    // Same trajectory: the two end states agree to the tolerance's global error.
    let e = max_diff(sampled.y(), one.y());
    assert!(e < 1e-8, "{e}");
}

// ---------------------------------------------------------------------------------------------
// Dips: a surface crossed and left again within one step.

/// A preloaded contact, `x'' = F − ω² max(x − b, 0)`: harmonic about `x* = b + F/ω²` while in
/// contact (`x > b`), free flight under the constant load `F` in the gap. From rest at
/// `x* + A` with `A` a little above `δ = F/ω²` the orbit leaves contact for a short time once
/// per period, reaching `d = A − δ` into the gap (a shallow dip next to a grazing).
struct Preloaded {
    b: f64,
    omega: f64,
    load: f64,
}
impl Model for Preloaded {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        d[0] = y[1];
        d[1] = self.load - self.omega * self.omega * (y[0] - self.b).max(0.0);
    }
    fn rhs_on_sides(&self, t: f64, y: &[f64], sides: &[i8], d: &mut [f64]) {
        match sides[0] {
            1 => {
                d[0] = y[1];
                d[1] = self.load - self.omega * self.omega * (y[0] - self.b);
            }
            -1 => {
                d[0] = y[1];
                d[1] = self.load;
            }
            _ => self.rhs(t, y, d),
        }
    }
    fn n_events(&self) -> usize {
        1
    }
    fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
        g[0] = y[0] - self.b;
    }
}

impl Preloaded {
    /// Exact solution from rest at `x* + a`, derived piecewise: the harmonic arc down to `b`
    /// (phase `φ = arccos(−δ/a)`, speed `v_b = ω√(a² − δ²)`), free flight under `F` for
    /// `2v_b/F`, the mirror arc back up. Period `2φ/ω + 2v_b/F`.
    fn exact(&self, t: f64, a: f64) -> [f64; 2] {
        let (w, f) = (self.omega, self.load);
        let delta = f / (w * w);
        let centre = self.b + delta;
        let phi = (-delta / a).acos();
        let vb = w * (a * a - delta * delta).sqrt();
        let (arc, gap) = (phi / w, 2.0 * vb / f);
        let s = t.rem_euclid(2.0 * arc + gap);
        if s < arc {
            [centre + a * (w * s).cos(), -a * w * (w * s).sin()]
        } else if s < arc + gap {
            let u = s - arc;
            [self.b - vb * u + 0.5 * f * u * u, -vb + f * u]
        } else {
            let u = s - 2.0 * arc - gap;
            [centre + a * (w * u).cos(), -a * w * (w * u).sin()]
        }
    }
}

/// With `grazing_events` (the default) the integrator finds each dip into the gap that starts
/// and ends inside one step, and follows the exact solution to about the tolerance; without
/// it the dips run on the contact branch and the error grows period by period, far above the
/// tolerance. Here a dip lasts 0.028 (depth 1e-4) against steps of about 0.2.
#[test]
fn dips_within_one_step_are_found_and_followed() {
    let m = Preloaded {
        b: 1.0,
        omega: 1.0,
        load: 1.0,
    };
    let a = 1.0 + 1e-4;
    let y0 = [m.b + 1.0 + a, 0.0];
    // The reference is a solution, continuous across its pieces.
    let mut d = [0.0; 2];
    for i in 1..4000 {
        let t = 0.01 * i as f64 + 1e-4;
        let h = 1e-6;
        let (lo, hi, y) = (m.exact(t - h, a), m.exact(t + h, a), m.exact(t, a));
        m.rhs(t, &y, &mut d);
        for k in 0..2 {
            assert!(((hi[k] - lo[k]) / (2.0 * h) - d[k]).abs() < 1e-5, "t {t}");
        }
    }
    assert_eq!(max_diff(&m.exact(0.0, a), &y0), 0.0);
    let t_end = 60.0;
    let error = |grazing: bool| {
        let settings = Settings {
            rtol: 1e-10,
            atol: 1e-10,
            grazing_events: grazing,
            ..Settings::default()
        };
        let mut s = Dop853::new(&settings, 2, 1);
        assert_eq!(run_to(&mut s, &m, 0.0, &y0, t_end), StopReason::Reached);
        let st = s.stats();
        (max_diff(s.y(), &m.exact(t_end, a)), st.events, st.accepted)
    };
    let (with, events_with, steps) = error(true);
    let (without, events_without, _) = error(false);
    println!(
        "dips: error {with:.2e} with ({events_with} events), {without:.2e} without \
         ({events_without} events), {steps} steps"
    );
    // About nine periods: two crossings per dip.
    assert!(events_with >= 16, "{events_with} crossings found");
    assert!(with < 1e-8, "with dips: error {with:e}");
    assert!(without > 100.0 * with, "without dips: error {without:e}");
}
