//! Tests of the BDF integrator (`integrate::bdf`), each against an independent reference:
//! exact matrix exponentials, published reference solutions (Hairer & Wanner; the IVP test set of
//! Mazzia & Magherini), and a piecewise-analytic solution of a dead-zone oscillator.
//!
//! Run with `cargo test --release -p gearsweep-solver --test bdf -- --nocapture` to see the
//! measured slopes and step counts.

use gearsweep_solver::integrate::bdf::Bdf;
use gearsweep_solver::integrate::{DenseOutput, Method, Settings, Stats, Stepper, StopReason};
use gearsweep_solver::model::reference::DampedRotation;
use gearsweep_solver::model::Model;

fn settings(rtol: f64, atol: f64) -> Settings {
    Settings {
        method: Method::Bdf { max_order: 5 },
        rtol,
        atol,
        ..Settings::default()
    }
}

fn no_observer() -> impl FnMut(&dyn DenseOutput) {
    |_: &dyn DenseOutput| {}
}

/// Numbers in scientific notation with `digits` digits, for the reports.
fn sci(v: &[f64], digits: usize) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.digits$e}")).collect();
    format!("[{}]", parts.join(", "))
}

/// Least-squares slope of log(err) against log(h).
fn loglog_slope(h: &[f64], err: &[f64]) -> f64 {
    let x: Vec<f64> = h.iter().map(|v| v.ln()).collect();
    let y: Vec<f64> = err.iter().map(|v| v.ln()).collect();
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

#[test]
fn each_fixed_order_converges_at_its_nominal_rate() {
    // Fixed order k and fixed step h from the exact history y(−j h): the global error of BDF-k
    // is O(h^k). Reference: the exact matrix exponential.
    let model = DampedRotation::new(0.3, 2.0);
    let y0 = [1.0, 0.5];
    let t_end = 2.0;
    for k in 1..=5usize {
        let steps: &[usize] = match k {
            1 | 2 => &[200, 400, 800, 1600],
            _ => &[40, 80, 160, 320],
        };
        let mut hs = Vec::new();
        let mut errs = Vec::new();
        for &n_steps in steps {
            let h = t_end / n_steps as f64;
            let mut bdf = Bdf::new(&settings(1e-13, 1e-13), 2, 0);
            bdf.reset(0.0, &y0);
            let mut history = Vec::new();
            for j in 0..=k {
                history.extend_from_slice(&model.exact(-(j as f64) * h, y0));
            }
            bdf.start_fixed_with_history(h, &history);
            let reason = bdf.advance_to(&model, t_end, &mut no_observer());
            assert_eq!(reason, StopReason::Reached);
            assert_eq!(bdf.t(), t_end);
            let st = bdf.stats();
            assert_eq!(st.rejected, 0, "the step must stay fixed");
            assert_eq!(st.accepted as usize, n_steps, "k = {k}: {st:?}");
            assert_eq!(bdf.order(), k);
            let exact = model.exact(t_end, y0);
            let err = (bdf.y()[0] - exact[0]).hypot(bdf.y()[1] - exact[1]);
            hs.push(h);
            errs.push(err);
        }
        let slope = loglog_slope(&hs, &errs);
        println!(
            "BDF{k}: h = {__0}, errors = {__1}, slope = {slope:.3}",
            __0 = sci(&hs, 3),
            __1 = sci(&errs, 3)
        );
        assert!(
            (slope - k as f64).abs() < 0.3,
            "order {k}: measured slope {slope}"
        );
    }
}

#[test]
fn adaptive_error_follows_the_tolerance() {
    // Tolerance proportionality on a problem with an exact solution. The propagator e^{At} is a
    // contraction here (A normal, Re λ < 0), so the global error is at most the sum of the local
    // errors, each at most √2·tol·(1 + |y|) ≤ 3 tol in the RMS-controlled norm.
    let model = DampedRotation::new(0.1, 1.0);
    let y0 = [1.0, 0.0];
    let t_end = 20.0;
    let exact = model.exact(t_end, y0);
    let mut errs = Vec::new();
    for tol in [1e-5, 1e-7, 1e-9] {
        let mut bdf = Bdf::new(&settings(tol, tol), 2, 0);
        bdf.reset(0.0, &y0);
        assert_eq!(
            bdf.advance_to(&model, t_end, &mut no_observer()),
            StopReason::Reached
        );
        let err = (bdf.y()[0] - exact[0]).hypot(bdf.y()[1] - exact[1]);
        println!("tol {tol:e}: error {err:.3e}, {:?}", bdf.stats());
        let bound = 3.0 * tol * bdf.stats().accepted as f64;
        assert!(err < bound, "tol {tol}: error {err}, bound {bound}");
        errs.push(err);
    }
    // Two decades of tolerance buy at least 1.3 decades of error.
    assert!(
        errs[1] < errs[0] / 20.0 && errs[2] < errs[1] / 20.0,
        "{errs:?}"
    );
}

/// Robertson's chemical kinetics (Robertson 1966), the classic stiff test.
struct Robertson {
    analytic_jacobian: bool,
}

impl Model for Robertson {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&self, _t: f64, y: &[f64], dydt: &mut [f64]) {
        let r1 = 0.04 * y[0];
        let r2 = 3e7 * y[1] * y[1];
        let r3 = 1e4 * y[1] * y[2];
        dydt[0] = -r1 + r3;
        dydt[1] = r1 - r2 - r3;
        dydt[2] = r2;
    }
    fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) -> bool {
        if !self.analytic_jacobian {
            return false;
        }
        jac.copy_from_slice(&[
            -0.04,
            1e4 * y[2],
            1e4 * y[1],
            0.04,
            -6e7 * y[1] - 1e4 * y[2],
            -1e4 * y[1],
            0.0,
            6e7 * y[1],
            0.0,
        ]);
        true
    }
}

/// Robertson at t = 40, Hairer & Wanner, Solving ODEs II (2nd ed., Sect. IV.10 and the test
/// problem ROBER), to the 10 digits quoted there.
const ROBERTSON_T40: [f64; 3] = [0.7158270687, 9.185534764e-6, 0.2841637457];

fn run_robertson(jac: bool, rtol: f64, atol: f64, t_end: f64) -> ([f64; 3], Stats) {
    let model = Robertson {
        analytic_jacobian: jac,
    };
    let mut bdf = Bdf::new(&settings(rtol, atol), 3, 0);
    bdf.reset(0.0, &[1.0, 0.0, 0.0]);
    assert_eq!(
        bdf.advance_to(&model, t_end, &mut no_observer()),
        StopReason::Reached
    );
    assert_eq!(bdf.t(), t_end);
    let y = bdf.y();
    ([y[0], y[1], y[2]], bdf.stats())
}

#[test]
fn robertson_matches_the_published_values_at_t40() {
    for jac in [true, false] {
        let (y, st) = run_robertson(jac, 1e-6, 1e-10, 40.0);
        let rel: Vec<f64> = (0..3)
            .map(|i| ((y[i] - ROBERTSON_T40[i]) / ROBERTSON_T40[i]).abs())
            .collect();
        println!("Robertson [0, 40], rtol 1e-6, atol 1e-10, analytic J {jac}: y = {__0}, rel err {__1}, {st:?}", __0 = sci(&y, 10), __1 = sci(&rel, 2));
        // The global error of a 1e-6 local tolerance over this stiff transient: a few 1e-5.
        for (i, r) in rel.iter().enumerate() {
            assert!(*r < 5e-5, "component {i}: relative error {r}");
        }
        // Mass conservation is an exact identity of the system (and of any linear multistep
        // method, whose updates are linear combinations of f, which sums to 0).
        assert!((y[0] + y[1] + y[2] - 1.0).abs() < 1e-12);
        // CVODE's cvRoberts_dns example (rtol 1e-4) takes 509 steps to 4e10; at rtol 1e-6 to
        // t = 40 a BDF code takes a few hundred.
        assert!(st.accepted < 500, "{st:?}");
        if jac {
            assert!(st.jac_evals < st.accepted / 3, "Jacobian reuse: {st:?}");
        }
    }
}

#[test]
fn robertson_tightens_with_the_tolerance_and_reaches_1e11() {
    // Convergence against the published t = 40 values: two decades tighter tolerance, at least
    // one decade smaller error.
    let (y_loose, _) = run_robertson(true, 1e-6, 1e-10, 40.0);
    let (y_tight, st) = run_robertson(true, 1e-9, 1e-14, 40.0);
    let err = |y: &[f64; 3]| {
        (0..3)
            .map(|i| ((y[i] - ROBERTSON_T40[i]) / ROBERTSON_T40[i]).abs())
            .fold(0.0, f64::max)
    };
    println!(
        "Robertson t = 40: rtol 1e-6 error {:.2e}, rtol 1e-9 error {:.2e} ({st:?})",
        err(&y_loose),
        err(&y_tight)
    );
    assert!(err(&y_tight) < 2e-8, "{}", err(&y_tight));
    assert!(err(&y_tight) < 0.1 * err(&y_loose));

    // The test set's span [0, 1e11] (Mazzia & Magherini, Test Set for IVP Solvers, problem
    // ROBER): reference y(1e11) = (0.2083340149701255e-7, 0.8333360770334713e-13,
    // 0.9999999791665050).
    let reference = [
        0.2083340149701255e-7,
        0.8333360770334713e-13,
        0.999_999_979_166_505, // published as 0.9999999791665050
    ];
    let (y, st) = run_robertson(true, 1e-8, 1e-20, 1e11);
    let rel: Vec<f64> = (0..3)
        .map(|i| ((y[i] - reference[i]) / reference[i]).abs())
        .collect();
    println!(
        "Robertson [0, 1e11], rtol 1e-8, atol 1e-20: rel err {__0}, {st:?}",
        __0 = sci(&rel, 2)
    );
    for (i, r) in rel.iter().enumerate() {
        assert!(*r < 1e-4, "component {i}: relative error {r}");
    }
}

/// Van der Pol, `y1' = y2`, `y2' = μ (1 − y1²) y2 − y1`, μ = 1000: problem VDPOL of the IVP test
/// set (Mazzia & Magherini), y(0) = (2, 0) on [0, 2000].
struct VanDerPol {
    mu: f64,
}

impl Model for VanDerPol {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], dydt: &mut [f64]) {
        dydt[0] = y[1];
        dydt[1] = self.mu * (1.0 - y[0] * y[0]) * y[1] - y[0];
    }
    fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) -> bool {
        jac.copy_from_slice(&[
            0.0,
            1.0,
            -2.0 * self.mu * y[0] * y[1] - 1.0,
            self.mu * (1.0 - y[0] * y[0]),
        ]);
        true
    }
}

#[test]
fn van_der_pol_mu_1000_matches_the_test_set_reference() {
    // Reference y(2000) from the IVP test set (problem VDPOL).
    let reference = [1.706167732170469, -0.8928097010248125e-3];
    let model = VanDerPol { mu: 1000.0 };
    let mut errs = Vec::new();
    for tol in [1e-6, 1e-8] {
        let mut bdf = Bdf::new(&settings(tol, tol), 2, 0);
        bdf.reset(0.0, &[2.0, 0.0]);
        assert_eq!(
            bdf.advance_to(&model, 2000.0, &mut no_observer()),
            StopReason::Reached
        );
        let y = bdf.y();
        // The test set's "mixed" error measure, relative with atol/rtol = 1 as floor.
        let err = (0..2)
            .map(|i| ((y[i] - reference[i]) / (1.0 + reference[i].abs())).abs())
            .fold(0.0, f64::max);
        println!(
            "VDPOL rtol = atol = {tol:e}: y = {__0}, mixed error {err:.2e}, {:?}",
            bdf.stats(),
            __0 = sci(y, 10)
        );
        assert!(bdf.stats().accepted < 5000, "{:?}", bdf.stats());
        errs.push(err);
    }
    assert!(errs[0] < 1e-3, "{errs:?}");
    assert!(errs[1] < 2e-5, "{errs:?}");
    assert!(errs[1] < 0.1 * errs[0], "{errs:?}");
}

/// Dead-zone oscillator `x'' + c x' + k g(x) = 0`, `g(x) = x − b` for `x > b`, `x + b` for
/// `x < −b`, `0` in between: the restoring force has kinks at `x = ±b`.
struct DeadZone {
    k: f64,
    c: f64,
    b: f64,
}

impl DeadZone {
    fn force(&self, x: f64) -> f64 {
        if x > self.b {
            x - self.b
        } else if x < -self.b {
            x + self.b
        } else {
            0.0
        }
    }

    /// Closed-form solution of the phase containing `(x0, v0)` (the side given by `zone`),
    /// after time `s`: free decay in the dead zone, a damped oscillator about `±b` outside.
    fn phase(&self, zone: i32, x0: f64, v0: f64, s: f64) -> (f64, f64) {
        if zone == 0 {
            let e = (-self.c * s).exp();
            (x0 + v0 * (1.0 - e) / self.c, v0 * e)
        } else {
            let centre = zone as f64 * self.b;
            let u0 = x0 - centre;
            let sigma = 0.5 * self.c;
            let wd = (self.k - sigma * sigma).sqrt();
            let (sn, cs) = (wd * s).sin_cos();
            let e = (-sigma * s).exp();
            let b1 = (v0 + sigma * u0) / wd;
            let u = e * (u0 * cs + b1 * sn);
            let v = e * ((-sigma * u0 + wd * b1) * cs + (-sigma * b1 - wd * u0) * sn);
            (centre + u, v)
        }
    }

    /// Piecewise-analytic reference: the state at `t_end` and the crossing times of `x = ±b`.
    fn reference(&self, x0: f64, v0: f64, t_end: f64) -> ((f64, f64), Vec<f64>) {
        let zone_of = |x: f64| {
            if x > self.b {
                1
            } else if x < -self.b {
                -1
            } else {
                0
            }
        };
        let (mut t, mut x, mut v) = (0.0, x0, v0);
        let mut zone = zone_of(x0);
        let mut crossings = Vec::new();
        let dt = 1e-3;
        loop {
            // Scan the phase for the first exit, then bisect to machine precision.
            let exit = |s: f64, zone: i32| {
                let (xs, _) = self.phase(zone, x, v, s);
                match zone {
                    1 => xs - self.b,
                    -1 => -(xs + self.b),
                    _ => self.b - xs.abs(),
                }
            };
            let mut s = 0.0;
            let mut found = None;
            while t + s < t_end {
                let s_next = (s + dt).min(t_end - t);
                if exit(s_next, zone) < 0.0 {
                    let (mut lo, mut hi) = (s, s_next);
                    for _ in 0..200 {
                        let mid = 0.5 * (lo + hi);
                        if mid <= lo || mid >= hi {
                            break;
                        }
                        if exit(mid, zone) < 0.0 {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    found = Some(hi);
                    break;
                }
                s = s_next;
            }
            match found {
                None => return (self.phase(zone, x, v, t_end - t), crossings),
                Some(s) => {
                    let (xs, vs) = self.phase(zone, x, v, s);
                    t += s;
                    crossings.push(t);
                    // On the surface exactly; the new zone follows the velocity.
                    x = if xs > 0.0 { self.b } else { -self.b };
                    v = vs;
                    zone = if zone != 0 {
                        0
                    } else if v > 0.0 {
                        1
                    } else {
                        -1
                    };
                }
            }
        }
    }
}

impl Model for DeadZone {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], dydt: &mut [f64]) {
        dydt[0] = y[1];
        dydt[1] = -self.c * y[1] - self.k * self.force(y[0]);
    }
    fn rhs_on_sides(&self, _t: f64, y: &[f64], sides: &[i8], dydt: &mut [f64]) {
        // The branch of the side the step started on, continued across the surface.
        let force = match (sides[0], sides[1]) {
            (1, _) => y[0] - self.b,
            (_, -1) => y[0] + self.b,
            (-1, 1) => 0.0,
            _ => self.force(y[0]),
        };
        dydt[0] = y[1];
        dydt[1] = -self.c * y[1] - self.k * force;
    }
    fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) -> bool {
        let slope = if y[0].abs() > self.b { self.k } else { 0.0 };
        jac.copy_from_slice(&[0.0, 1.0, -slope, -self.c]);
        true
    }
    fn n_events(&self) -> usize {
        2
    }
    fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
        g[0] = y[0] - self.b;
        g[1] = y[0] + self.b;
    }
}

#[test]
fn dead_zone_events_land_on_the_surfaces_and_match_the_piecewise_solution() {
    let dz = DeadZone {
        k: 4.0,
        c: 0.1,
        b: 0.5,
    };
    // With the branch frozen inside steps (`rhs_on_sides`), and with the plain right-hand side.
    check_dead_zone(&dz, &dz, "frozen sides");
    check_dead_zone(&dz, &Unfrozen(&dz), "plain rhs");
}

/// The dead-zone model without `rhs_on_sides` (the trait's default, which ignores the sides).
struct Unfrozen<'a>(&'a DeadZone);

impl Model for Unfrozen<'_> {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        self.0.rhs(t, y, dydt)
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) -> bool {
        self.0.jacobian(t, y, jac)
    }
    fn n_events(&self) -> usize {
        2
    }
    fn events(&self, t: f64, y: &[f64], g: &mut [f64]) {
        self.0.events(t, y, g)
    }
}

fn check_dead_zone(dz: &DeadZone, model: &dyn Model, label: &str) {
    let (x0, v0, t_end) = (2.0, 0.0, 30.0);
    let ((x_ref, v_ref), crossings) = dz.reference(x0, v0, t_end);
    assert!(
        crossings.len() >= 10,
        "reference crossings: {}",
        crossings.len()
    );

    let mut errs = Vec::new();
    let mut offsets = Vec::new();
    for tol in [1e-6, 1e-8, 1e-10, 1e-12] {
        let mut bdf = Bdf::new(&settings(tol, tol), 2, 2);
        bdf.reset(0.0, &[x0, v0]);
        // Each step's signed distances to the two surfaces at its ends.
        let mut steps: Vec<(f64, [f64; 2], [f64; 2])> = Vec::new();
        let mut y = [0.0; 2];
        let mut t_prev = 0.0;
        let mut observer = |d: &dyn DenseOutput| {
            assert_eq!(d.t_start(), t_prev, "dense outputs must tile the interval");
            t_prev = d.t_end();
            d.eval(d.t_start(), &mut y);
            let g_start = [y[0] - dz.b, y[0] + dz.b];
            d.eval(d.t_end(), &mut y);
            steps.push((d.t_end(), g_start, [y[0] - dz.b, y[0] + dz.b]));
        };
        assert_eq!(
            bdf.advance_to(model, t_end, &mut observer),
            StopReason::Reached
        );
        let st = bdf.stats();
        let y = bdf.y();
        let err = (y[0] - x_ref).abs().max((y[1] - v_ref).abs());
        // No step straddles a surface: a sign change between a step's ends is allowed only
        // when one end is on the surface to 1e-12.
        let surface = 1e-12;
        for (t1, ga, gb) in &steps {
            for i in 0..2 {
                let straddles = ga[i] * gb[i] < 0.0 && ga[i].abs().min(gb[i].abs()) > surface;
                assert!(
                    !straddles,
                    "step ending at {t1} straddles surface {i}: {ga:?} -> {gb:?}"
                );
            }
        }
        // Step ends on a surface: one per event, at the reference crossing times.
        let on_surface: Vec<(f64, f64)> = steps
            .iter()
            .map(|(t1, _, gb)| (*t1, gb[0].abs().min(gb[1].abs())))
            .filter(|(_, dist)| *dist <= surface)
            .collect();
        let max_offset = crossings
            .iter()
            .map(|t_ref| {
                on_surface
                    .iter()
                    .map(|(t, _)| (t - t_ref).abs())
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        println!(
            "dead zone ({label}) tol {tol:e}: {} events (reference {}), {} step ends on a surface (max distance {:.1e}), max event time offset {max_offset:.1e}, error at t = {t_end}: {err:.2e}, {st:?}",
            st.events,
            crossings.len(),
            on_surface.len(),
            on_surface.iter().map(|e| e.1).fold(0.0, f64::max),
        );
        assert_eq!(st.events as usize, crossings.len());
        assert_eq!(on_surface.len(), crossings.len(), "{on_surface:?}");
        offsets.push(max_offset);
        errs.push(err);
    }
    // State at the end and event times converge to the piecewise-analytic solution: every two
    // decades of tolerance at least one decade of error. The error is well above the tolerance
    // (≈ 2000× at 1e-8, against ≈ 160× for the linear oscillator of the same frequency over the
    // same span): the dead zone makes the period depend on the amplitude, so amplitude errors
    // turn into a phase drift that grows with time.
    for w in errs.windows(2).chain(offsets.windows(2)) {
        assert!(
            w[1] < 0.1 * w[0],
            "errors {errs:?}, event time offsets {offsets:?}"
        );
    }
    assert!(errs[3] < 1e-7 && offsets[3] < 1e-7, "{errs:?} {offsets:?}");
}

#[test]
fn event_location_can_be_switched_off() {
    // With location off nothing is counted and the kinks are left to the error control; for
    // this kink in the force (y is C¹ across it) the error control alone still converges, to
    // within a small factor of the located run (measured: 5.7e-7 vs 5.5e-7 at tol 1e-10).
    let model = DeadZone {
        k: 4.0,
        c: 0.1,
        b: 0.5,
    };
    let ((x_ref, v_ref), _) = model.reference(2.0, 0.0, 30.0);
    let mut s = settings(1e-10, 1e-10);
    s.locate_events = false;
    let mut bdf = Bdf::new(&s, 2, 2);
    bdf.reset(0.0, &[2.0, 0.0]);
    assert_eq!(
        bdf.advance_to(&model, 30.0, &mut no_observer()),
        StopReason::Reached
    );
    let err = (bdf.y()[0] - x_ref).abs().max((bdf.y()[1] - v_ref).abs());
    println!(
        "dead zone without location, tol 1e-10: error {err:.2e}, {:?}",
        bdf.stats()
    );
    assert_eq!(bdf.stats().events, 0);
    assert!(err < 5e-6, "{err}");
}

#[test]
fn advance_to_lands_exactly_and_keeps_the_step_sequence() {
    let model = DampedRotation::new(0.1, 1.0);
    let y0 = [1.0, 0.0];
    let tol = 1e-8;
    // One call.
    let mut single = Bdf::new(&settings(tol, tol), 2, 0);
    single.reset(0.0, &y0);
    assert_eq!(
        single.advance_to(&model, 50.0, &mut no_observer()),
        StopReason::Reached
    );
    let n_single = single.stats().accepted;

    // 100 stroboscopic landings at non-representable times k·0.5.
    let mut strobe = Bdf::new(&settings(tol, tol), 2, 0);
    strobe.reset(0.0, &y0);
    let mut covered = 0.0;
    let mut last_end = 0.0;
    let mut max_dense_err: f64 = 0.0;
    for i in 1..=100 {
        let t_req = i as f64 * 0.5;
        let mut observer = |d: &dyn DenseOutput| {
            assert_eq!(d.t_start(), last_end);
            last_end = d.t_end();
            covered += d.t_end() - d.t_start();
            let mut y = [0.0; 2];
            let tm = 0.5 * (d.t_start() + d.t_end());
            d.eval(tm, &mut y);
            let ex = model.exact(tm, y0);
            max_dense_err = max_dense_err.max((y[0] - ex[0]).hypot(y[1] - ex[1]));
        };
        assert_eq!(
            strobe.advance_to(&model, t_req, &mut observer),
            StopReason::Reached
        );
        assert_eq!(strobe.t(), t_req, "landed exactly");
        assert_eq!(last_end, t_req);
        let ex = model.exact(t_req, y0);
        let err = (strobe.y()[0] - ex[0]).hypot(strobe.y()[1] - ex[1]);
        // Sum-of-local-errors bound, as in `adaptive_error_follows_the_tolerance`.
        let bound = 3.0 * tol * strobe.stats().accepted as f64;
        assert!(err < bound, "t = {t_req}: error {err}, bound {bound}");
    }
    let n_strobe = strobe.stats().accepted;
    println!(
        "landing: {n_single} steps in one call, {n_strobe} with 100 landings; dense output error {max_dense_err:.2e}"
    );
    assert!((covered - 50.0_f64).abs() < 1e-12);
    assert!(max_dense_err < 3.0 * tol * n_strobe as f64);
    // Both runs solve the same problem to the same tolerance.
    let d = (strobe.y()[0] - single.y()[0]).hypot(strobe.y()[1] - single.y()[1]);
    assert!(
        d < 3.0 * tol * n_single as f64,
        "landed and unlanded runs differ by {d}"
    );
    // Each landing may even out the last two steps but must not restart the step sequence.
    assert!(n_strobe <= n_single + 100, "{n_strobe} vs {n_single}");
    // A request at the current time is a no-op.
    let st = strobe.stats();
    assert_eq!(
        strobe.advance_to(&model, 50.0, &mut no_observer()),
        StopReason::Reached
    );
    assert_eq!(strobe.stats(), st);
}

/// `y' = −y` until `t = 1`, then NaN.
struct PoisonedAfterOne;

impl Model for PoisonedAfterOne {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        dydt[0] = if t > 1.0 { f64::NAN } else { -y[0] };
    }
}

#[test]
fn non_finite_right_hand_side_stops_with_non_finite() {
    let mut bdf = Bdf::new(&settings(1e-8, 1e-8), 1, 0);
    bdf.reset(0.0, &[1.0]);
    assert_eq!(
        bdf.advance_to(&PoisonedAfterOne, 5.0, &mut no_observer()),
        StopReason::NonFinite
    );
    assert!(bdf.t() <= 1.0 && bdf.y()[0].is_finite());
    // And the run up to t = 1 was right (finite-difference Jacobian: the model has none).
    bdf.reset(0.0, &[1.0]);
    assert_eq!(
        bdf.advance_to(&PoisonedAfterOne, 1.0, &mut no_observer()),
        StopReason::Reached
    );
    assert!((bdf.y()[0] - (-1.0f64).exp()).abs() < 1e-6);
    assert!(bdf.stats().jac_evals > 0);
}

#[test]
fn the_step_budget_is_honoured() {
    let model = VanDerPol { mu: 1000.0 };
    let mut s = settings(1e-8, 1e-8);
    s.max_steps = 50;
    let mut bdf = Bdf::new(&s, 2, 0);
    bdf.reset(0.0, &[2.0, 0.0]);
    assert_eq!(
        bdf.advance_to(&model, 2000.0, &mut no_observer()),
        StopReason::MaxSteps
    );
    let st = bdf.stats();
    assert!(st.accepted + st.rejected <= 50);
}

#[test]
fn robertson_step_count_is_in_line_with_cvode() {
    // CVODE's cvRoberts_dns example (SUNDIALS, examples/cvode/serial/cvRoberts_dns.out):
    // rtol 1e-4, atol (1e-8, 1e-14, 1e-6), t to 4e10: nst = 509. Same span and rtol here, with the
    // scalar atol 1e-14 (tighter than CVODE's on y1 and y3).
    let (y, st) = run_robertson(true, 1e-4, 1e-14, 4e10);
    println!(
        "Robertson [0, 4e10], rtol 1e-4, atol 1e-14: y = {}, {st:?}",
        sci(&y, 6)
    );
    // Accuracy check independent of CVODE (whose printed y1(4e10) = 3.63e-8 is itself off at its
    // loose tolerances): for large t, y2 is quasi-steady, y2 ≈ 0.04 y1 / 1e4, so
    // y1' ≈ −3e7 y2² = −4.8e-4 y1², i.e. y1 ≈ 1 / (4.8e-4 t) (consistent with the test set's
    // y1(1e11) = 2.0833e-8).
    let asymptote = 1.0 / (4.8e-4 * 4e10);
    assert!(
        ((y[0] - asymptote) / asymptote).abs() < 1e-3,
        "{y:?} vs {asymptote}"
    );
    assert!((y[0] + y[1] + y[2] - 1.0).abs() < 1e-12);
    assert!(st.accepted < 2 * 509, "{st:?}");
}

#[test]
fn method_bdf_wires_through_any_stepper_and_caps_the_order() {
    use gearsweep_solver::integrate::AnyStepper;
    let model = DampedRotation::new(0.1, 1.0);
    let mut s = settings(1e-9, 1e-9);
    s.method = Method::Bdf { max_order: 2 };
    let mut any = AnyStepper::new(&s, 2, 0);
    any.reset(0.0, &[1.0, 0.0]);
    let mut max_seen = 0;
    for i in 1..=40 {
        assert_eq!(
            any.advance_to(&model, i as f64 * 0.5, &mut no_observer()),
            StopReason::Reached
        );
        if let AnyStepper::Bdf(b) = &any {
            max_seen = max_seen.max(b.order());
        } else {
            panic!("Method::Bdf must build a BDF stepper");
        }
    }
    assert_eq!(max_seen, 2, "the order reaches but never exceeds max_order");
    let ex = model.exact(20.0, [1.0, 0.0]);
    let err = (any.y()[0] - ex[0]).hypot(any.y()[1] - ex[1]);
    assert!(err < 3.0 * 1e-9 * any.stats().accepted as f64, "{err}");
}

/// The `paper-stiff` preset, linearised in contact (`BevelGear::linear_eigenvalues`): all
/// eigenvalues in the left half-plane, a stiffness ratio ≥ 10³, and every fast one real.
/// Independent reference: with the x_n → support coupling removed the Jacobian is block
/// triangular and the supports' eigenvalues are exactly the roots −ζ_i ± √(ζ_i² − k_i) of
/// `q'' + 2ζ_i q' + k_i q = 0`; the coupling (k_h ≈ 0.5 against k_i ≈ 1200) moves them little.
#[test]
fn paper_stiff_is_stiff_with_overdamped_real_fast_modes() {
    use gearsweep_solver::model::bevel::BevelGear;
    use gearsweep_solver::model::params::BevelParams;
    let p = BevelParams::preset("paper-stiff").expect("preset exists");
    let gear = BevelGear::new(&p).expect("valid");
    assert!(gear.warnings().is_empty(), "{:?}", gear.warnings());
    let mut ev = gear.linear_eigenvalues();
    assert_eq!(ev.len(), 14);
    ev.sort_by(|a, b| a.0.hypot(a.1).total_cmp(&b.0.hypot(b.1)));
    for &(re, im) in &ev {
        println!("λ = {re:+.5} {im:+.5}i  |λ| = {:.5}", re.hypot(im));
        assert!(re < 0.0, "unstable eigenvalue {re} {im}");
    }
    let modulus = |z: (f64, f64)| z.0.hypot(z.1);
    let (slowest, fastest) = (ev[0], ev[13]);
    let ratio = modulus(fastest) / modulus(slowest);
    let re_ratio = ev.iter().map(|z| -z.0).fold(0.0, f64::max)
        / ev.iter().map(|z| -z.0).fold(f64::INFINITY, f64::min);
    println!("stiffness ratio |λ|max/|λ|min = {ratio:.1}, max/min |Re λ| = {re_ratio:.1}");
    assert!(ratio >= 1e3, "{ratio}");
    assert!(re_ratio >= 1e3, "{re_ratio}");
    // The slowest pair is the lightly damped mesh mode, complex; everything else is real.
    assert!(slowest.1.abs() > 0.5 && (-slowest.0 / modulus(slowest)) < 0.1);
    let mut uncoupled = Vec::new();
    for i in 0..6 {
        let (z, k) = (p.zeta[i], p.k[i]);
        assert!(
            z / k.sqrt() > 5.0,
            "support {i}: modal damping ratio {}",
            z / k.sqrt()
        );
        let s = (z * z - k).sqrt();
        uncoupled.push(-z - s);
        uncoupled.push(-z + s);
    }
    uncoupled.sort_by(|a, b| b.total_cmp(a));
    let mut worst = 0.0f64;
    for (&(re, im), want) in ev[2..].iter().zip(&uncoupled) {
        assert!(
            im.abs() <= 1e-12 * re.abs(),
            "a support eigenvalue is complex: {re} {im}"
        );
        let rel = ((re - want) / want).abs();
        worst = worst.max(rel);
        assert!(rel < 2e-3, "{re} vs uncoupled root {want} (rel. {rel:.2e})");
    }
    println!("largest relative shift from the uncoupled support roots: {worst:.2e}");
}

/// Stroboscopic points of `periods` periods of `model` from `y0` with `method` at `tol`, and the
/// counters of the run.
fn strobe_run(
    model: &gearsweep_solver::model::bevel::BevelGear,
    method: Method,
    tol: f64,
    y0: &[f64],
    periods: usize,
) -> (Vec<f64>, Stats) {
    use gearsweep_solver::integrate::AnyStepper;
    use gearsweep_solver::section::Strobe;
    let s = Settings {
        method,
        ..settings(tol, tol)
    };
    let mut st = AnyStepper::new(&s, model.dim(), model.n_events());
    st.reset(0.0, y0);
    let mut strobe = Strobe::for_model(model, 0.0).expect("forced model");
    let mut pts = Vec::new();
    assert_eq!(
        strobe.run(&mut st, model, periods, &mut pts, None),
        StopReason::Reached
    );
    (pts, st.stats())
}

/// Where BDF wins, and why: on `paper-stiff` DOP853's step is set by the stability limit of the
/// fast support eigenvalues (|λ| ≈ 1079), so its step count hardly depends on the tolerance and
/// its mean step times |λ|max stays at the size of its stability interval (a few units); on
/// `paper` its steps follow the tolerance. BDF's steps follow the tolerance on both, and on
/// `paper-stiff` are far longer than 1/|λ|max. Both methods give the same Poincaré points (to the
/// tolerance), and BDF needs a Jacobian only rarely and refactorises on few steps.
#[test]
fn dop853_is_stability_limited_on_paper_stiff_and_bdf_is_not() {
    use gearsweep_solver::model::bevel::{BevelGear, DIM};
    use gearsweep_solver::model::params::BevelParams;
    let dop = Method::Dop853;
    let bdf = Method::Bdf { max_order: 5 };
    let periods = 20;
    let gear = |preset: &str| {
        let mut p = BevelParams::preset(preset).expect("preset exists");
        p.omega_h = 1.5;
        BevelGear::new(&p).expect("valid")
    };
    let stiff = gear("paper-stiff");
    let lambda_max = stiff
        .linear_eigenvalues()
        .iter()
        .map(|z| z.0.hypot(z.1))
        .fold(0.0, f64::max);
    let span = periods as f64 * stiff.forcing_period().expect("forced");
    // Onto the attractor first (the mesh mode decays as e^{−0.04 τ}).
    let (pts, _) = strobe_run(&stiff, dop, 1e-10, &[0.0; DIM], 60);
    let y0 = pts[pts.len() - DIM..].to_vec();

    let (reference, d10) = strobe_run(&stiff, dop, 1e-10, &y0, periods);
    let (_, d6) = strobe_run(&stiff, dop, 1e-6, &y0, periods);
    let (b8_pts, b8) = strobe_run(&stiff, bdf, 1e-8, &y0, periods);
    let (_, b6) = strobe_run(&stiff, bdf, 1e-6, &y0, periods);
    let (b10_pts, b10) = strobe_run(&stiff, bdf, 1e-10, &y0, periods);
    let mean_step = |s: &Stats| span / s.accepted as f64;
    println!(
        "paper-stiff, {periods} periods: DOP853 tol 1e-6 {} steps (h·|λ|max = {:.2}), 1e-10 {} \
         steps (h·|λ|max = {:.2}); BDF 1e-6 {} steps (h·|λ|max = {:.1}), 1e-8 {b8:?}, 1e-10 {}",
        d6.accepted,
        mean_step(&d6) * lambda_max,
        d10.accepted,
        mean_step(&d10) * lambda_max,
        b6.accepted,
        mean_step(&b6) * lambda_max,
        b10.accepted,
    );
    // Stability-limited: 10⁴ times tighter costs DOP853 under 1.5 times the steps, and its step
    // stays within its real stability interval (about 6 for DOP853) over |λ|max.
    assert!(d10.accepted < d6.accepted * 3 / 2, "{d6:?} {d10:?}");
    assert!(mean_step(&d6) * lambda_max < 8.0, "{d6:?}");
    // BDF: accuracy-limited (more steps for tighter tolerances), steps far beyond 1/|λ|max.
    assert!(b10.accepted > 2 * b6.accepted, "{b6:?} {b10:?}");
    assert!(mean_step(&b6) * lambda_max > 20.0, "{b6:?}");
    assert!(8 * b6.accepted < d6.accepted, "{b6:?} {d6:?}");
    assert!(2 * b8.accepted < d6.accepted, "{b8:?} {d6:?}");
    // Jacobians only when Newton fails with a fresh factorisation; refactorisations on a
    // minority of the steps.
    assert!(
        b8.jac_evals <= 3 && b8.lu_decomps * 5 < b8.accepted,
        "{b8:?}"
    );

    // On `paper` DOP853 is accuracy-limited: its steps follow the tolerance.
    let paper = gear("paper");
    let (_, p6) = strobe_run(&paper, dop, 1e-6, &y0, periods);
    let (_, p10) = strobe_run(&paper, dop, 1e-10, &y0, periods);
    println!(
        "paper, {periods} periods: DOP853 tol 1e-6 {} steps, 1e-10 {} steps",
        p6.accepted, p10.accepted
    );
    assert!(p10.accepted > 2 * p6.accepted, "{p6:?} {p10:?}");

    // Same Poincaré points: BDF against DOP853 at 1e-10, errors shrinking with the tolerance.
    let dev = |pts: &[f64]| {
        pts.iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let (e8, e10) = (dev(&b8_pts), dev(&b10_pts));
    println!(
        "BDF vs DOP853 (1e-10) Poincaré points: max deviation {e8:.2e} at 1e-8, {e10:.2e} at 1e-10"
    );
    assert!(e8 < 1e-6 && e10 < 1e-8 && e10 < e8 / 10.0, "{e8:e} {e10:e}");
}

/// `set_state` restarts from the new state but keeps the Jacobian: no Jacobian evaluation after
/// it on a linear problem (where the kept one is exact), unlike `reset`, and the solution
/// continues correctly from the new state (exact matrix exponential).
#[test]
fn set_state_keeps_the_jacobian_and_restarts_from_the_new_state() {
    let model = DampedRotation::new(0.2, 1.5);
    let mut bdf = Bdf::new(&settings(1e-9, 1e-9), 2, 0);
    bdf.reset(0.0, &[1.0, 0.0]);
    assert_eq!(
        bdf.advance_to(&model, 1.0, &mut no_observer()),
        StopReason::Reached
    );
    assert_eq!(bdf.stats().jac_evals, 1);
    let y1 = [0.3, -0.7];
    bdf.set_state(&y1);
    assert_eq!(bdf.t(), 1.0);
    assert_eq!(bdf.stats(), Stats::default());
    assert_eq!(
        bdf.advance_to(&model, 3.0, &mut no_observer()),
        StopReason::Reached
    );
    assert_eq!(bdf.stats().jac_evals, 0, "{:?}", bdf.stats());
    let ex = model.exact(2.0, y1);
    let err = (bdf.y()[0] - ex[0]).hypot(bdf.y()[1] - ex[1]);
    assert!(err < 1e-7, "{err}");
    // A reset forgets it.
    bdf.reset(3.0, &y1);
    assert_eq!(
        bdf.advance_to(&model, 4.0, &mut no_observer()),
        StopReason::Reached
    );
    assert_eq!(bdf.stats().jac_evals, 1);
}
