//! The model families: each family's Jacobian against central differences, its events
//! located at the method's order, its parameters validated by name, the finite-difference
//! fallback against the analytic Jacobian, and the frozen-side Jacobian on a kinked model.

use gearsweep_solver::classify::{AnalysisSettings, Analyzer, OrbitCheck};
use gearsweep_solver::integrate::{AnyStepper, Settings, Stepper};
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::model::family::{builtin, BevelFamily, Built, Family, Params};
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::reference::Duffing;
use gearsweep_solver::model::spur::SpurFamily;
use gearsweep_solver::model::{finite_difference_jacobian, has_jacobian, Model};
use gearsweep_solver::random::SplitMix64;
use gearsweep_solver::report::Regime;
use gearsweep_solver::section::Strobe;

fn family(name: &str) -> Box<dyn Family> {
    builtin().into_iter().find(|f| f.name() == name).unwrap()
}

fn built(name: &str, preset: &str, sets: &[(&str, f64)]) -> Built {
    let f = family(name);
    let mut p = f.preset(preset).unwrap();
    for &(n, v) in sets {
        p.set_f64(n, v).unwrap();
    }
    f.build(p.as_ref()).unwrap()
}

/// Central differences with a fixed step, independent of the library's own fallback.
fn central(m: &dyn Model, t: f64, y: &[f64], sides: &[i8]) -> Vec<f64> {
    let n = m.dim();
    let h = 1e-6;
    let mut jac = vec![0.0; n * n];
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    for j in 0..n {
        let mut yp = y.to_vec();
        yp[j] += h;
        m.rhs_on_sides(t, &yp, sides, &mut fp);
        yp[j] -= 2.0 * h;
        m.rhs_on_sides(t, &yp, sides, &mut fm);
        for i in 0..n {
            jac[i * n + j] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    jac
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Every built-in family's analytic Jacobian equals central differences of its right-hand
/// side at seeded random states (away from the kinks, where both are smooth), and on frozen
/// sides it is the Jacobian of the frozen branch, also across the surface.
#[test]
fn every_family_jacobian_matches_central_differences() {
    let mut rng = SplitMix64::new(21);
    for (name, preset) in [
        ("spur-1dof", "kahraman-singh-1991"),
        ("spur-1dof", "kahraman-singh-1990"),
        ("duffing", "two-well"),
        ("bevel-7dof", "paper-deadzone"),
        ("bevel-7dof", "paper"),
    ] {
        let b = built(name, preset, &[]);
        let m = b.model();
        let n = m.dim();
        let mut jac = vec![0.0; n * n];
        for _ in 0..20 {
            let y: Vec<f64> = (0..n).map(|_| 4.0 * rng.next_f64() - 2.0).collect();
            let t = 10.0 * rng.next_f64();
            assert!(m.jacobian(t, &y, &mut jac), "{name}");
            let d = max_diff(&jac, &central(m, t, &y, &[]));
            assert!(d < 1e-6, "{name}/{preset}: {d:e}");
            if m.n_events() == 2 {
                // Frozen on the contact side x > b while the state sits inside the gap.
                let mut y_in = y.clone();
                let xn = m.mesh().unwrap().displacement;
                y_in[xn] = 0.0;
                assert!(m.jacobian_on_sides(t, &y_in, &[1, 1], &mut jac));
                let d = max_diff(&jac, &central(m, t, &y_in, &[1, 1]));
                assert!(d < 1e-6, "{name}/{preset} frozen: {d:e}");
                let mut open = vec![0.0; n * n];
                m.jacobian(t, &y_in, &mut open);
                assert!(
                    max_diff(&jac, &open) > 0.5,
                    "the frozen branch is the contact one"
                );
            }
        }
    }
}

/// The library's finite-difference Jacobian (the fallback for models without an analytic one)
/// agrees with the analytic Jacobians to 1e-8 relative, on the spur and bevel families.
#[test]
fn finite_difference_jacobian_matches_the_analytic_one() {
    let mut rng = SplitMix64::new(5);
    for (name, preset) in [
        ("spur-1dof", "kahraman-singh-1991"),
        ("bevel-7dof", "paper"),
    ] {
        let b = built(name, preset, &[]);
        let m = b.model();
        let n = m.dim();
        let (mut exact, mut fd) = (vec![0.0; n * n], vec![0.0; n * n]);
        for _ in 0..10 {
            let y: Vec<f64> = (0..n).map(|_| 4.0 * rng.next_f64() - 2.0).collect();
            m.jacobian(1.3, &y, &mut exact);
            assert!(finite_difference_jacobian(m, 1.3, &y, &[], &mut fd));
            let scale = exact.iter().fold(1.0f64, |a, v| a.max(v.abs()));
            let d = max_diff(&exact, &fd) / scale;
            assert!(d < 1e-8, "{name}: {d:e}");
        }
    }
}

/// A Duffing oscillator written without a Jacobian: exactly `Duffing`'s right-hand side.
struct NoJacobian(Duffing);

impl Model for NoJacobian {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        self.0.rhs(t, y, dydt)
    }
    fn forcing_period(&self) -> Option<f64> {
        self.0.forcing_period()
    }
}

/// A model without an analytic Jacobian still gets its exponent (central differences in the
/// variational equation) and the same label: periodic at γ = 0.28 and chaotic at 0.5 on the
/// two-well Duffing oscillator, with λ within 1e-6 of the analytic-Jacobian run on the
/// periodic orbit and within the estimates' errors on the chaotic attractor.
#[test]
fn a_model_without_jacobian_gets_exponents_by_finite_differences() {
    let settings = AnalysisSettings::default();
    let integration = Settings::default();
    for gamma in [0.28, 0.5] {
        let exact = Duffing::jordan_smith(gamma);
        let fd = NoJacobian(exact);
        assert!(!has_jacobian(&fd, 0.0, &[1.0, 0.0]));
        let mut a = Analyzer::new(&settings, &integration, 2, 0).unwrap();
        let r_exact = a.analyze(&exact, &[1.0, 0.0]);
        let r_fd = a.analyze(&fd, &[1.0, 0.0]);
        assert_eq!(r_fd.regime, r_exact.regime, "γ = {gamma}: {:?}", r_fd.note);
        assert_eq!(r_fd.period, r_exact.period);
        assert!(r_fd.lyapunov_max.is_finite());
        let d = (r_fd.lyapunov_max - r_exact.lyapunov_max).abs();
        // On the chaotic attractor the tangents' share of the step control moves the steps,
        // the trajectories part, and the two finite-time estimates agree to their errors.
        let tol = match r_exact.regime {
            Regime::Chaotic => 3.0 * (r_fd.lyapunov_error + r_exact.lyapunov_error),
            _ => 1e-6,
        };
        assert!(
            d < tol,
            "γ = {gamma}: λ {} ± {} vs {} ± {}",
            r_fd.lyapunov_max,
            r_fd.lyapunov_error,
            r_exact.lyapunov_max,
            r_exact.lyapunov_error
        );
    }
}

fn poincare(m: &dyn Model, s: &Settings, y0: &[f64], periods: usize) -> (Vec<f64>, u64, u64) {
    let n = m.dim();
    let mut st = AnyStepper::new(s, n, m.n_events());
    st.reset(0.0, y0);
    let mut strobe = Strobe::for_model(m, 0.0).unwrap();
    let mut pts = Vec::new();
    strobe.run(&mut st, m, periods, &mut pts, None);
    assert_eq!(pts.len(), periods * n);
    (
        pts[(periods - 1) * n..].to_vec(),
        st.stats().rhs_evals,
        st.stats().events,
    )
}

/// The spur pair's kinks are located: with events the error of the Poincaré point tracks the
/// tolerance over five decades (log-log slope 1, err/tol within a factor 5), without them the
/// error is larger at equal tolerance. Double-sided impacts from a large start at Ω = 0.6,
/// against a reference at 1e-14.
#[test]
fn spur_events_keep_the_order_across_the_kinks() {
    let b = built(
        "spur-1dof",
        "kahraman-singh-1990",
        &[("omega_h", 0.6), ("f_a1", 0.3)],
    );
    let m = b.model();
    let y0 = [3.0, 0.0];
    let at = |tol: f64, locate: bool| {
        let s = Settings {
            rtol: tol,
            atol: tol,
            locate_events: locate,
            ..Settings::default()
        };
        poincare(m, &s, &y0, 10)
    };
    let (reference, _, events) = at(1e-14, true);
    assert!(events >= 10, "expected kink crossings, got {events}");
    let mut out = Vec::new();
    for locate in [true, false] {
        let mut logs = Vec::new();
        for e in 6..=10 {
            let tol = 10f64.powi(-e);
            let err = max_diff(&at(tol, locate).0, &reference).max(1e-16);
            logs.push((tol.log10(), err.log10()));
        }
        let n = logs.len() as f64;
        let (mx, my) = logs
            .iter()
            .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x / n, b + y / n));
        let slope = logs.iter().map(|&(x, y)| (x - mx) * (y - my)).sum::<f64>()
            / logs.iter().map(|&(x, _)| (x - mx).powi(2)).sum::<f64>();
        let ratios: Vec<f64> = logs.iter().map(|&(x, y)| 10f64.powf(y - x)).collect();
        println!("locate={locate}: slope {slope:.2}, err/tol {ratios:.2?}");
        out.push((slope, ratios));
    }
    let (slope, with) = &out[0];
    assert!((0.85..1.15).contains(slope), "with events: slope {slope}");
    let (lo, hi) = with
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    assert!(hi / lo < 5.0, "with events err/tol {with:?}");
    let sum = |v: &[f64]| v.iter().sum::<f64>();
    assert!(
        sum(&out[1].1) > 3.0 * sum(with),
        "without events: {:?}",
        out[1].1
    );
}

/// Parameters are validated by name: a value out of its range, an unknown name, a reversing
/// mesh stiffness, an unknown preset, and another family's parameters each give an error that
/// names the parameter (or preset) and the allowed values.
#[test]
fn family_parameters_are_validated_with_clear_errors() {
    let spur = SpurFamily;
    let mut p = spur.preset("kahraman-singh-1990").unwrap();
    let e = p.set_f64("zeta", -0.1).unwrap_err().to_string();
    assert!(e.contains("`zeta`") && e.contains("≥ 0"), "{e}");
    let e = p.set("omega", "0").unwrap_err().to_string();
    assert!(e.contains("`omega`"), "{e}");
    let e = p.set("zeta2", "1").unwrap_err().to_string();
    assert!(e.contains("`zeta2`") && e.contains("kappa1"), "{e}");
    p.set_f64("kappa1", 0.7).unwrap();
    p.set_f64("kappa2", 0.4).unwrap();
    let e = spur.build(p.as_ref()).unwrap_err().to_string();
    assert!(e.contains("`kappa1`") && e.contains("Σ|κ_j|"), "{e}");
    let e = spur.preset("kahraman").unwrap_err().to_string();
    assert!(
        e.contains("kahraman-singh-1990, kahraman-singh-1991"),
        "{e}"
    );
    let e = spur
        .build(&BevelParams::paper() as &dyn Params)
        .unwrap_err()
        .to_string();
    assert!(e.contains("spur-1dof"), "{e}");
    let duffing = family("duffing");
    let mut d = duffing.preset("two-well").unwrap();
    let e = d.set_f64("omega", -1.0).unwrap_err().to_string();
    assert!(e.contains("`omega`"), "{e}");
    // Negative α and β are valid: two wells and softening.
    d.set_f64("alpha", -2.0).unwrap();
    d.set_f64("beta", -0.5).unwrap();
    duffing.build(d.as_ref()).unwrap();
}

/// The bevel family builds today's model: the same right-hand side, bit for bit, and its
/// analysis through `Built` gives the same report as `analyze_bevel`.
#[test]
fn bevel_family_is_the_bevel_gear_bit_for_bit() {
    let mut params = BevelParams::paper();
    params.omega_h = 1.5;
    let via = BevelFamily.build(&params).unwrap();
    let direct = BevelGear::new(&params).unwrap();
    let y: Vec<f64> = (0..14).map(|i| 0.1 * i as f64 - 0.5).collect();
    let (mut a, mut b) = ([0.0; 14], [0.0; 14]);
    via.model().rhs(0.7, &y, &mut a);
    direct.rhs(0.7, &y, &mut b);
    assert_eq!(a, b);
    let mut an = Analyzer::new(
        &AnalysisSettings::default(),
        &Settings::default(),
        14,
        direct.n_events(),
    )
    .unwrap();
    let r1 = an.analyze_built(&via, &[0.0; 14]);
    let r2 = an.analyze_bevel(&direct, &[0.0; 14]);
    assert_eq!(r1.poincare, r2.poincare);
    assert_eq!(r1.lyapunov_max.to_bits(), r2.lyapunov_max.to_bits());
    assert_eq!((r1.regime, r1.period), (Regime::Periodic, Some(1)));
}

/// The same forced oscillator written in a time unit 300× smaller gets the same label and the
/// same exponent per forcing period λ·T: with s = 300t the two-well Duffing oscillator is again
/// a Duffing oscillator, δ/300, α/300², β/300², γ/300², ω/300, from (x, ẋ/300). The zero band
/// is a bound on λ·T (`lyapunov_floor` per period), so no threshold depends on the unit: with
/// a floor per unit time the slow copy's λ = 0.11/300 fell inside it and came out
/// quasi-periodic.
#[test]
fn labels_and_exponents_per_period_do_not_depend_on_the_time_unit() {
    let settings = AnalysisSettings::default();
    let integration = Settings::default();
    let mut a = Analyzer::new(&settings, &integration, 2, 0).unwrap();
    let k = 300.0;
    for gamma in [0.28, 0.5] {
        let fast = Duffing::jordan_smith(gamma);
        let slow = Duffing {
            delta: fast.delta / k,
            alpha: fast.alpha / (k * k),
            beta: fast.beta / (k * k),
            gamma: fast.gamma / (k * k),
            omega: fast.omega / k,
        };
        let r1 = a.analyze(&fast, &[1.0, 0.0]);
        let r2 = a.analyze(&slow, &[1.0, 0.0]);
        assert_eq!(
            (r1.regime, r1.period),
            (r2.regime, r2.period),
            "γ = {gamma}"
        );
        let t1 = fast.forcing_period().unwrap();
        let t2 = slow.forcing_period().unwrap();
        assert_eq!((r1.section_period, r2.section_period), (t1, t2));
        let (l1, l2) = (r1.lyapunov_max * t1, r2.lyapunov_max * t2);
        let (e1, e2) = (r1.lyapunov_error * t1, r2.lyapunov_error * t2);
        let (b1, b2) = (r1.lyapunov_band * t1, r2.lyapunov_band * t2);
        println!(
            "γ = {gamma}: λT {l1:.5} ± {e1:.5} vs {l2:.5} ± {e2:.5}, band·T {b1:.5} vs {b2:.5}"
        );
        // The two runs take different steps (the slow copy's velocities are 300× smaller
        // against the same absolute tolerance), so the finite-time estimates agree to their
        // errors, not to the last digit; exponents from a periodic orbit's multipliers (error
        // 0) agree to the shooting's accuracy.
        let exact = 1e-9 * l1.abs();
        assert!((l1 - l2).abs() < 3.0 * (e1 + e2) + exact, "λT {l1} vs {l2}");
        // Both bands are at least the floor per period (to the rounding of floor / T · T);
        // above it they are 3 errors wide.
        let floor = settings.lyapunov_floor * (1.0 - 1e-12);
        assert!(b1 >= floor && b2 >= floor, "{b1} {b2}");
        if r1.regime == Regime::Chaotic {
            assert!(l2 > b2, "the slow copy is chaotic beyond its band");
        } else {
            assert_eq!(r1.regime, Regime::Periodic);
        }
    }
}

/// An unforced model gets its exponents (renormalised every `unforced_interval`) and no
/// label the samples cannot back: the Lorenz attractor stays chaotic with λ ≈ 0.906 (Sprott,
/// *Chaos and Time-Series Analysis*, 2003, table A.1), while a damped free oscillator, whose
/// samples repeat at the equilibrium, is `unconverged` with a note that says why and still
/// carries λ = −ζω₀.
#[test]
fn unforced_models_get_exponents_and_an_explicit_status() {
    use gearsweep_solver::model::reference::{LinearOscillator, Lorenz};
    let settings = AnalysisSettings {
        lyapunov_block_periods: 100,
        ..AnalysisSettings::default()
    };
    let integration = Settings::default();
    let lorenz = Lorenz::classic();
    let r = Analyzer::new(&settings, &integration, 3, 0)
        .unwrap()
        .analyze(&lorenz, &[1.0, 1.0, 20.0]);
    assert_eq!(r.regime, Regime::Chaotic, "{:?}", r.note);
    assert!(
        (r.lyapunov_max - 0.906).abs() < 0.05,
        "λ = {}",
        r.lyapunov_max
    );
    let free = LinearOscillator::free(0.1, 1.0);
    let r = Analyzer::new(&settings, &integration, 2, 0)
        .unwrap()
        .analyze(&free, &[1.0, 0.0]);
    assert_eq!(r.regime, Regime::Unconverged);
    let note = r.note.unwrap();
    assert!(
        note.contains("unforced model") && note.contains("forcing period"),
        "{note}"
    );
    assert!(
        (r.lyapunov_max + 0.1).abs() < 5e-3,
        "λ = {}",
        r.lyapunov_max
    );
}

/// The spur pair without its frozen-side Jacobian: everything else forwarded, so the tangent
/// dynamics inside a step take the Jacobian of wherever each stage lands.
struct SidesIgnored<'a>(&'a dyn Model);

impl Model for SidesIgnored<'_> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        self.0.rhs(t, y, dydt)
    }
    fn rhs_on_sides(&self, t: f64, y: &[f64], sides: &[i8], dydt: &mut [f64]) {
        self.0.rhs_on_sides(t, y, sides, dydt)
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) -> bool {
        self.0.jacobian(t, y, jac)
    }
    fn forcing_period(&self) -> Option<f64> {
        self.0.forcing_period()
    }
    fn n_events(&self) -> usize {
        self.0.n_events()
    }
    fn events(&self, t: f64, y: &[f64], g: &mut [f64]) {
        self.0.events(t, y, g)
    }
    fn mesh(&self) -> Option<gearsweep_solver::model::MeshInfo> {
        self.0.mesh()
    }
}

/// On a kinked model the Jacobian on the step's frozen side keeps the tangent dynamics smooth
/// inside each step, as the state's are: the Lyapunov runs of the impacting spur pair take
/// fewer steps than with the Jacobian of wherever a stage lands, and give the same exponent
/// to its error.
#[test]
fn frozen_side_jacobian_saves_steps_on_a_kinked_model() {
    let b = built(
        "spur-1dof",
        "kahraman-singh-1990",
        &[("omega_h", 1.8), ("zeta", 0.025)],
    );
    // The Benettin runs are what is compared (λ from the orbit would skip them).
    let settings = AnalysisSettings {
        orbit_check: OrbitCheck::Verify,
        ..AnalysisSettings::default()
    };
    let mut a = Analyzer::new(&settings, &Settings::default(), 2, 2).unwrap();
    let frozen = a.analyze(b.model(), &[0.0, 0.0]);
    let ignored = a.analyze(&SidesIgnored(b.model()), &[0.0, 0.0]);
    assert_eq!((frozen.regime, frozen.period), (Regime::Periodic, Some(2)));
    assert_eq!(
        (ignored.regime, ignored.period),
        (frozen.regime, frozen.period)
    );
    assert!(
        frozen.contact.unwrap().separation > 0.1,
        "the orbit impacts"
    );
    let (s1, s2) = (frozen.stats.accepted, ignored.stats.accepted);
    println!(
        "steps {s1} (frozen side) vs {s2} (sides ignored): +{:.0} %",
        100.0 * (s2 as f64 / s1 as f64 - 1.0)
    );
    assert!(s2 > s1, "{s2} vs {s1}");
    let d = (frozen.lyapunov_max - ignored.lyapunov_max).abs();
    assert!(
        d < 3.0 * (frozen.lyapunov_error + ignored.lyapunov_error),
        "Δλ {d}"
    );
}

/// The spur pair with one tangent vector, `(x, v, δx, δv)`, written here from the model's
/// public `rhs_on_sides` and `jacobian_on_sides`, independently of the library's Lyapunov code:
/// `δy' = J(y) δy` on the step's frozen side.
struct WithTangent<'a>(&'a dyn Model);

impl Model for WithTangent<'_> {
    fn dim(&self) -> usize {
        4
    }
    fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
        let mut sides = [0i8; 2];
        let mut g = [0.0; 2];
        self.0.events(t, &y[..2], &mut g);
        for (s, g) in sides.iter_mut().zip(g) {
            *s = if g < 0.0 { -1 } else { 1 };
        }
        self.rhs_on_sides(t, y, &sides, d)
    }
    fn rhs_on_sides(&self, t: f64, y: &[f64], sides: &[i8], d: &mut [f64]) {
        let (state, tangent) = d.split_at_mut(2);
        self.0.rhs_on_sides(t, &y[..2], sides, state);
        let mut j = [0.0; 4];
        assert!(self.0.jacobian_on_sides(t, &y[..2], sides, &mut j));
        tangent[0] = j[0] * y[2] + j[1] * y[3];
        tangent[1] = j[2] * y[2] + j[3] * y[3];
    }
    fn forcing_period(&self) -> Option<f64> {
        self.0.forcing_period()
    }
    fn n_events(&self) -> usize {
        self.0.n_events()
    }
    fn events(&self, t: f64, y: &[f64], g: &mut [f64]) {
        self.0.events(t, &y[..2], g)
    }
}

/// After an event the integrators' first stage is evaluated on the new side. The state's
/// field is continuous at the kink, the tangent's (J·δy) is not: DOP853 reusing the old side's
/// last stage made an O(1) inconsistency in the tangent's first stage, an error estimate
/// proportional to h, and some twenty rejections per event (2,864 rejected against 2,293
/// accepted steps on the orbit below, where the state alone takes 249). So:
/// - DOP853 integrates state and tangent across the impacts with no more rejections than the
///   state alone plus one per event (the redo that lands on it);
/// - fixed-step RK4 keeps its 4th order in the tangent across them (the error against a
///   1e-13 DOP853 reference falls ≥ 12× per halving of h; an O(1) first stage at each of the
///   100 events would cost it orders).
#[test]
fn tangents_cross_the_kinks_at_the_cost_and_order_of_the_state() {
    // The spur pair at Ω_h = 0.5 impacts twice per period (single-sided).
    let b = built("spur-1dof", "kahraman-singh-1990", &[("omega_h", 0.5)]);
    let m = b.model();
    let t = m.forcing_period().unwrap();
    let mut st = AnyStepper::new(&Settings::default(), 2, 2);
    st.reset(0.0, &[0.0, 0.0]);
    st.advance_to(m, 200.0 * t, &mut |_| {});
    let y = st.y().to_vec();
    let v = WithTangent(m);
    let periods = 50;
    let run = |s: &Settings, model: &dyn Model, y0: &[f64]| {
        let mut st = AnyStepper::new(s, model.dim(), 2);
        st.reset(0.0, y0);
        assert_eq!(
            st.advance_to(model, periods as f64 * t, &mut |_| {}),
            gearsweep_solver::integrate::StopReason::Reached
        );
        (st.y().to_vec(), st.stats())
    };
    let s = Settings::default();
    let (_, plain) = run(&s, m, &y);
    let (end, var) = run(&s, &v, &[y[0], y[1], 1.0, 0.0]);
    println!(
        "state alone: {} accepted, {} rejected; with tangent: {} accepted, {} rejected; {} events",
        plain.accepted, plain.rejected, var.accepted, var.rejected, var.events
    );
    assert_eq!(var.events, plain.events);
    assert!(var.events >= 2 * periods as u64, "{} events", var.events);
    assert!(
        var.rejected <= plain.rejected + var.events,
        "{} rejected with the tangent, {} without",
        var.rejected,
        plain.rejected
    );
    assert!(var.accepted as f64 <= 1.3 * plain.accepted as f64);

    // RK4's order in the tangent, against a tight DOP853 reference.
    // The tangent decays to about 1e-14 over the 50 periods: an absolute tolerance far below
    // that keeps its error controlled (relative), so the reference stays below RK4's errors.
    let tight = Settings {
        rtol: 1e-13,
        atol: 1e-30,
        ..Settings::default()
    };
    let (reference, _) = run(&tight, &v, &[y[0], y[1], 1.0, 0.0]);
    assert!((end[2] - reference[2]).abs() < 1e-6 * reference[2].abs().max(1e-3));
    let rk4_error = |h: f64| {
        let s = Settings {
            method: gearsweep_solver::integrate::Method::Rk4 { h },
            ..Settings::default()
        };
        let (e, _) = run(&s, &v, &[y[0], y[1], 1.0, 0.0]);
        ((e[2] - reference[2]).powi(2) + (e[3] - reference[3]).powi(2)).sqrt()
    };
    let errors: Vec<f64> = [0.02, 0.01, 0.005].iter().map(|&h| rk4_error(h)).collect();
    println!(
        "RK4 tangent errors at h = 0.02, 0.01, 0.005: {errors:?} (tangent {:.2e})",
        reference[2].hypot(reference[3])
    );
    for w in errors.windows(2) {
        assert!(w[0] / w[1] > 12.0, "RK4 tangent errors {errors:?}");
    }
}
