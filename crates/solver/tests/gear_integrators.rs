//! The integrators on the bevel gear model itself: DOP853 against fixed-step RK4 on Poincaré
//! points of both backlash forms, and what event location buys on the dead zone.

use gearsweep_solver::integrate::{AnyStepper, Method, Settings, Stepper};
use gearsweep_solver::model::bevel::{BevelGear, DIM, VN, XN};
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::Model;
use gearsweep_solver::section::{Strobe, TimeSeries};

fn poincare(gear: &BevelGear, settings: &Settings, periods: usize) -> (Vec<f64>, u64, u64) {
    let mut st = AnyStepper::new(settings, DIM, gear.n_events());
    st.reset(0.0, &[0.0; DIM]);
    let mut strobe = Strobe::for_model(gear, 0.0).unwrap();
    let mut pts = Vec::new();
    strobe.run(&mut st, gear, periods, &mut pts, None);
    assert_eq!(pts.len(), periods * DIM);
    (pts, st.stats().rhs_evals, st.stats().events)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// DOP853 and RK4 with a small fixed step agree on the Poincaré points of the
/// dead-zone and polynomial models at ω_h = 1.5 to 1e-8. Two methods of different order and
/// step control agreeing is the check; RK4's error at h = T/4000 is ~1e-11 here.
#[test]
fn dop853_and_rk4_agree_on_poincare_points() {
    for preset in ["paper", "paper-deadzone"] {
        let mut p = BevelParams::preset(preset).unwrap();
        p.omega_h = 1.5;
        let gear = BevelGear::new(&p).unwrap();
        let t = gear.forcing_period().unwrap();
        let dop = Settings {
            rtol: 1e-13,
            atol: 1e-13,
            ..Settings::default()
        };
        let rk4 = Settings {
            method: Method::Rk4 { h: t / 4000.0 },
            ..Settings::default()
        };
        let (a, _, ev_a) = poincare(&gear, &dop, 40);
        let (b, _, ev_b) = poincare(&gear, &rk4, 40);
        if preset == "paper-deadzone" {
            // From the zero state x_n starts inside the clearance: kinks are crossed.
            assert!(ev_a > 0 && ev_a == ev_b, "events {ev_a} vs {ev_b}");
        }
        let d = max_diff(&a, &b);
        assert!(d < 1e-8, "{preset}: DOP853 vs RK4 differ by {d:e}");
        // Not a trivial agreement: the motion is of order 0.1 and moves between sections.
        assert!(a.iter().map(|v| v.abs()).fold(0.0, f64::max) > 0.1);
    }
}

/// on the dead-zone model, with event location the error of the Poincaré point tracks
/// the tolerance (what local error control promises when the method keeps its order): over six
/// decades of tolerance the log-log slope is 1 and err/tol stays within a factor of 3. Without
/// event location, steps that straddle a kink lose the method's order and the controller cannot
/// see it: the error is erratic and about 20× larger at equal tolerance (median over the
/// tolerances), while costing more evaluations. Measured at ω_h = 1.96, where the teeth
/// separate and hit back sides during the transient, against a reference at tolerance 1e-14.
///
/// The ratio of medians is the robust statistic: the error without events depends on where the
/// steps happen to fall relative to the kinks, so its slope between two tolerances varies from
/// 0.7 to 1.0 with the last bits of the arithmetic (measured at ω_h = 1.95 … 2.2 and over 12 or
/// 13 periods, docs/integrators.md), while err/tol was 10–250 without events and 0.3–2 with.
#[test]
fn event_location_keeps_high_order_on_the_dead_zone() {
    let mut p = BevelParams::preset("paper-deadzone").unwrap();
    p.omega_h = 1.96;
    let gear = BevelGear::new(&p).unwrap();
    let periods = 12;
    let at = |tol: f64, locate: bool| {
        let s = Settings {
            rtol: tol,
            atol: tol,
            locate_events: locate,
            ..Settings::default()
        };
        let (pts, nfev, events) = poincare(&gear, &s, periods);
        (pts[(periods - 1) * DIM..].to_vec(), nfev, events)
    };
    let (reference, _, events) = at(1e-14, true);
    assert!(events >= 10, "expected kink crossings, got {events}");
    let tols: Vec<f64> = (6..=11).map(|e| 10f64.powi(-e)).collect();
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        0.5 * (v[v.len() / 2 - 1] + v[v.len() / 2])
    };
    let mut out = Vec::new();
    for locate in [true, false] {
        let (mut ratios, mut logs, mut evals) = (Vec::new(), Vec::new(), 0);
        for &tol in &tols {
            let (q, n, _) = at(tol, locate);
            let err = max_diff(&q, &reference).max(1e-16);
            ratios.push(err / tol);
            logs.push((tol.log10(), err.log10()));
            evals += n;
        }
        let n = logs.len() as f64;
        let (mx, my) = logs
            .iter()
            .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x / n, b + y / n));
        let slope = logs.iter().map(|&(x, y)| (x - mx) * (y - my)).sum::<f64>()
            / logs.iter().map(|&(x, _)| (x - mx).powi(2)).sum::<f64>();
        println!(
            "locate_events={locate}: slope {slope:.2}, err/tol {:?}, {evals} evaluations in all",
            ratios.iter().map(|r| format!("{r:.1}")).collect::<Vec<_>>()
        );
        out.push((slope, ratios, evals));
    }
    let (slope, with, evals_with) = &out[0];
    let (_, without, evals_without) = &out[1];
    assert!((0.9..1.1).contains(slope), "with events: slope {slope}");
    let (lo, hi) = with
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    assert!(hi / lo < 3.0 && hi < 5.0, "with events err/tol {with:?}");
    let gain = median(without.clone()) / median(with.clone());
    assert!(
        gain > 5.0,
        "without events only {gain:.1}× the error: {without:?}"
    );
    assert!(
        evals_without > evals_with,
        "{evals_without} vs {evals_with} evaluations"
    );
}

/// DOP853's AVX2 and AVX-512 copies of the step loop give the same numbers as the baseline
/// x86-64 copy, bit for bit. Rust never fuses `a·b + c` on its own, so the wider packing (blocks
/// of 4 components in the AVX2 copy, of 8 in the AVX-512 one) changes no rounding, and the fused
/// multiply-adds the code asks for (`mul_add`: the stage sums, the model's support accelerations
/// and polynomials) are one instruction in the wide copies and an exactly rounded library call
/// in the baseline one, so they round alike too: the polynomial model and the dead zone with
/// events and frozen sides, over hundreds of steps from the zero state. (The tangent-vector
/// stepper of `lyapunov` is the same `Dop853`, compared at 28 components in `dop853.rs`.)
#[test]
fn wide_and_baseline_step_loops_agree_bit_for_bit() {
    use gearsweep_solver::integrate::dop853::Dop853;
    use gearsweep_solver::integrate::Kernels;
    let copies: Vec<Kernels> = [Kernels::Baseline, Kernels::Avx2, Kernels::Avx512]
        .into_iter()
        .filter(|k| k.available())
        .collect();
    if copies.len() == 1 {
        eprintln!("this CPU has no AVX2 + FMA: only the baseline step loop exists here");
        return;
    }
    for preset in ["paper", "paper-deadzone"] {
        let mut p = BevelParams::preset(preset).unwrap();
        p.omega_h = 1.96;
        let gear = BevelGear::new(&p).unwrap();
        let run = |kernels: Kernels| {
            let mut st = Dop853::new(&Settings::default(), DIM, gear.n_events());
            assert_eq!(st.set_kernels(kernels), kernels);
            st.reset(0.0, &[0.0; DIM]);
            let mut strobe = Strobe::for_model(&gear, 0.0).unwrap();
            // A dense series too, so the interpolant's own copies are compared as well.
            let mut series = TimeSeries::new(DIM, 32, &[XN, VN], &[VN]).unwrap();
            let mut pts = Vec::new();
            strobe.run(&mut st, &gear, 60, &mut pts, Some(&mut series));
            let dense = [series.column(0), series.column(1), series.derivative(0)].concat();
            (pts, dense, st.stats())
        };
        let bits = |u: &[f64], v: &[f64]| {
            u.len() == v.len() && u.iter().zip(v).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        let (b, db, sb) = run(Kernels::Baseline);
        assert!(sb.accepted > 500, "{preset}: too short a test ({sb:?})");
        assert_eq!(db.len(), 3 * 60 * 32);
        for &k in &copies[1..] {
            let (a, da, sa) = run(k);
            assert_eq!(sa, sb, "{preset}, {k:?}: step counters differ");
            assert!(bits(&a, &b), "{preset}, {k:?}: Poincaré points differ");
            assert!(bits(&da, &db), "{preset}, {k:?}: dense output differs");
        }
    }
}

/// `periods` forcing periods of `gear` from the zero state: the Poincaré points and the counters.
fn strobe_from_rest<S: Stepper>(
    mut st: S,
    gear: &BevelGear,
    periods: usize,
) -> (Vec<f64>, gearsweep_solver::integrate::Stats) {
    st.reset(0.0, &[0.0; DIM]);
    let mut pts = Vec::new();
    Strobe::for_model(gear, 0.0)
        .unwrap()
        .run(&mut st, gear, periods, &mut pts, None);
    (pts, st.stats())
}

/// The same for the RK4 and BDF step loops, which have AVX2 + FMA copies so that the model's
/// `mul_add`s are instructions there too: the polynomial model and the dead zone with events,
/// from the zero state, Poincaré points and step counters bit for bit.
#[test]
fn rk4_and_bdf_wide_and_baseline_copies_agree_bit_for_bit() {
    use gearsweep_solver::integrate::{bdf::Bdf, rk4::Rk4};
    if !Rk4::new(&Settings::default(), 0.01, DIM, 0).set_wide_kernels(true) {
        eprintln!("this CPU has no AVX2 + FMA: only the baseline step loops exist here");
        return;
    }
    let bits = |u: &[f64], v: &[f64]| {
        u.len() == v.len() && u.iter().zip(v).all(|(x, y)| x.to_bits() == y.to_bits())
    };
    for preset in ["paper", "paper-deadzone"] {
        let mut p = BevelParams::preset(preset).unwrap();
        p.omega_h = 1.96;
        let gear = BevelGear::new(&p).unwrap();
        let tp = gear.forcing_period().unwrap();
        let run_rk4 = |wide: bool| {
            let mut st = Rk4::new(&Settings::default(), tp / 64.0, DIM, gear.n_events());
            assert_eq!(st.set_wide_kernels(wide), wide);
            strobe_from_rest(st, &gear, 20)
        };
        let settings = Settings {
            method: Method::Bdf { max_order: 5 },
            rtol: 1e-8,
            atol: 1e-8,
            ..Settings::default()
        };
        let run_bdf = |wide: bool| {
            let mut st = Bdf::new(&settings, DIM, gear.n_events());
            assert_eq!(st.set_wide_kernels(wide), wide);
            strobe_from_rest(st, &gear, 20)
        };
        let ((a, sa), (b, sb)) = (run_rk4(true), run_rk4(false));
        assert_eq!(sa, sb, "{preset}: RK4 step counters differ");
        assert_eq!(a.len(), 20 * DIM, "{preset}: RK4 stopped early");
        assert!(bits(&a, &b), "{preset}: RK4 Poincaré points differ");
        let ((a, sa), (b, sb)) = (run_bdf(true), run_bdf(false));
        assert_eq!(sa, sb, "{preset}: BDF step counters differ");
        assert!(sa.accepted > 200, "{preset}: too short a test ({sa:?})");
        assert_eq!(a.len(), 20 * DIM, "{preset}: BDF stopped early");
        assert!(bits(&a, &b), "{preset}: BDF Poincaré points differ");
    }
}
