//! Shooting and Floquet multipliers (`orbit`), each against an independent reference:
//! central differences of the map (with and without kinks crossed), Liouville's formula, the
//! analytic multipliers of linear systems, the Mathieu equation's first instability tongue
//! (DLMF §28.6), and the brute-force attractor of the same point.

use gearsweep_solver::classify::{AnalysisSettings, Analyzer, OrbitCheck};
use gearsweep_solver::integrate::{AnyStepper, Settings, Stepper, StopReason};
use gearsweep_solver::model::bevel::{BevelGear, DIM, XN};
use gearsweep_solver::model::params::{Backlash, BevelParams};
use gearsweep_solver::model::reference::{Duffing, LinearOscillator};
use gearsweep_solver::model::Model;
use gearsweep_solver::orbit::{Instability, OrbitError, OrbitSettings, OrbitStatus, Shooting};
use gearsweep_solver::report::Regime;

fn tight() -> Settings {
    Settings {
        rtol: 1e-13,
        atol: 1e-13,
        ..Settings::default()
    }
}

/// `P^periods(y)` by a plain integration of the state alone (no tangents), so the map is
/// computed independently of the variational integration under test.
fn map<M: Model>(model: &M, t0: f64, y: &[f64], periods: usize) -> Vec<f64> {
    let t = model.forcing_period().unwrap();
    let mut s = AnyStepper::new(&tight(), model.dim(), model.n_events());
    s.reset(t0, y);
    let r = s.advance_to(model, t0 + periods as f64 * t, &mut |_| {});
    assert_eq!(r, StopReason::Reached);
    s.y().to_vec()
}

/// A state on the attractor the regular analysis finds from rest, with its period.
fn attractor(gear: &BevelGear) -> (Vec<f64>, usize) {
    let settings = AnalysisSettings::default();
    let mut a = Analyzer::new(&settings, &Settings::default(), DIM, gear.n_events()).unwrap();
    let r = a.analyze(gear, &[0.0; DIM]);
    assert_eq!(r.regime, Regime::Periodic, "{:?}", r.note);
    let n = r.poincare.len() / DIM;
    (
        r.poincare[(n - 1) * DIM..].to_vec(),
        r.period.unwrap() as usize,
    )
}

fn gear(preset: &str, omega: f64) -> BevelGear {
    let mut p = BevelParams::preset(preset).unwrap();
    p.omega_h = omega;
    BevelGear::new(&p).unwrap()
}

/// Largest |a − b| over the largest |b|.
fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// The monodromy from the variational equation against central differences of the map, column
/// by column: on the polynomial backlash (smooth) and on the exact dead zone with an orbit whose
/// x_n crosses the kinks at ±b within the period (where the field is continuous but its
/// derivative jumps: the variational equation with no saltation must still be the derivative).
#[test]
fn monodromy_matches_central_differences_of_the_map() {
    // At ω_h = 1.0 the dead-zone model runs period 2 with single-sided impacts: x_n in about
    // [−0.03, 0.81] against b = 0.26, so the teeth separate and re-engage every orbit.
    for (preset, omega, must_cross) in [("paper", 1.5, false), ("paper-deadzone", 1.0, true)] {
        let g = gear(preset, omega);
        let (y, p) = attractor(&g);
        if must_cross {
            // The orbit crosses a kink: x_n passes through +b or −b.
            let xs = trajectory_xn(&g, &y, p);
            let b = g.mesh().unwrap().half_backlash;
            let (lo, hi) = xs
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
            assert!(
                (lo < b && hi > b) || (lo < -b && hi > -b),
                "{preset}: x_n in [{lo}, {hi}] does not cross ±{b}"
            );
        }
        let settings = OrbitSettings {
            integrator: tight(),
            ..OrbitSettings::default()
        };
        let mut sh = Shooting::new(&settings, DIM, g.n_events()).unwrap();
        let (end, m) = sh.monodromy(&g, 0.0, &y, p).unwrap();
        assert!(rel_diff(&end, &map(&g, 0.0, &y, p)) < 1e-10);
        let mut fd = vec![0.0; DIM * DIM];
        for j in 0..DIM {
            let h = 1e-5 * y[j].abs().max(1e-2);
            let (mut yp, mut ym) = (y.clone(), y.clone());
            yp[j] += h;
            ym[j] -= h;
            let (pp, pm) = (map(&g, 0.0, &yp, p), map(&g, 0.0, &ym, p));
            for i in 0..DIM {
                fd[i * DIM + j] = (pp[i] - pm[i]) / (2.0 * h);
            }
        }
        let err = rel_diff(&m, &fd);
        assert!(
            err < 1e-6,
            "{preset}: monodromy vs central differences {err:e}"
        );
    }
}

/// x_n along `periods` forcing periods from `y`, finely sampled.
fn trajectory_xn(g: &BevelGear, y: &[f64], periods: usize) -> Vec<f64> {
    let t = g.forcing_period().unwrap() * periods as f64;
    let mut s = AnyStepper::new(&Settings::default(), DIM, g.n_events());
    s.reset(0.0, y);
    let mut xs = vec![y[XN]];
    for k in 1..=400 {
        s.advance_to(g, t * k as f64 / 400.0, &mut |_| {});
        xs.push(s.y()[XN]);
    }
    xs
}

/// Liouville's formula: det M = exp(∫ div f dτ) over the orbit. The bevel model's divergence is
/// constant (its damping), so ln|det M| = div · T, and det M is the product of the multipliers.
#[test]
fn liouville_determinant_of_the_monodromy() {
    for preset in ["paper", "paper-deadzone"] {
        let g = gear(preset, 1.5);
        let (y, p) = attractor(&g);
        let mut sh = Shooting::new(&OrbitSettings::default(), DIM, g.n_events()).unwrap();
        let orbit = sh.refine(&g, 0.0, &y, p).unwrap();
        assert!(orbit.converged(), "{preset}: {:?}", orbit.status);
        let ln_det: f64 = orbit
            .multipliers
            .iter()
            .map(|&(re, im)| re.hypot(im).ln())
            .sum();
        let want = g.divergence() * g.forcing_period().unwrap() * p as f64;
        assert!(
            ((ln_det - want) / want).abs() < 1e-8,
            "{preset}: ln det {ln_det} vs ∫div {want}"
        );
    }
}

/// The damped linear oscillator: the orbit is the steady harmonic response, and the multipliers
/// are exp(λT) for the eigenvalues λ = −ζω₀ ± iω₀√(1 − ζ²).
#[test]
fn linear_oscillator_multipliers_are_exp_lambda_t() {
    let m = LinearOscillator {
        zeta: 0.05,
        omega0: 1.0,
        force: 0.3,
        omega: 1.3,
    };
    let t = m.forcing_period().unwrap();
    let mut sh = Shooting::new(&OrbitSettings::default(), 2, 0).unwrap();
    let orbit = sh.refine(&m, 0.0, &[0.0, 0.0], 1).unwrap();
    assert!(orbit.converged(), "{:?}", orbit.status);
    assert!(orbit.residual <= 1e-10);
    // The steady state x = A cos(Ωt − φ): its amplitude is the analytic one.
    let x0 = orbit.point(0);
    let amp = (x0[0] * x0[0] + (x0[1] / m.omega).powi(2)).sqrt();
    assert!((amp - m.steady_amplitude()).abs() < 1e-9 * amp, "{amp}");
    let (re, im) = (
        -m.zeta * m.omega0,
        m.omega0 * (1.0 - m.zeta * m.zeta).sqrt(),
    );
    let (mr, mi) = (
        (re * t).exp() * (im * t).cos(),
        (re * t).exp() * (im * t).sin(),
    );
    for &(a, b) in &orbit.multipliers {
        assert!(
            (a - mr).abs() < 1e-10 && (b.abs() - mi.abs()).abs() < 1e-10,
            "μ = {a} + {b}i, want {mr} ± {mi}i"
        );
    }
    assert!(orbit.stable());
}

/// The bevel model's linear limit (exact dead zone at b = 0, κ = 0: a constant Jacobian A):
/// its 14 multipliers are exp(λT) for the 14 eigenvalues λ of A, computed separately.
#[test]
fn bevel_linear_limit_multipliers_are_exp_lambda_t() {
    let mut p = BevelParams::preset("paper").unwrap();
    p.backlash = Backlash::DeadZone;
    p.b = 0.0;
    p.kappa = [0.0; 5];
    p.omega_h = 1.7;
    let g = BevelGear::new(&p).unwrap();
    let t = g.forcing_period().unwrap();
    let mut jac = vec![0.0; DIM * DIM];
    assert!(g.jacobian(0.0, &[0.3; DIM], &mut jac));
    let a = faer::Mat::<f64>::from_fn(DIM, DIM, |i, j| jac[i * DIM + j]);
    let want: Vec<(f64, f64)> = a
        .eigenvalues()
        .unwrap()
        .iter()
        .map(|l| {
            let r = (l.re * t).exp();
            (r * (l.im * t).cos(), r * (l.im * t).sin())
        })
        .collect();
    let mut sh = Shooting::new(&OrbitSettings::default(), DIM, g.n_events()).unwrap();
    let orbit = sh.refine(&g, 0.0, &[0.0; DIM], 1).unwrap();
    assert!(orbit.converged(), "{:?}", orbit.status);
    assert_eq!(orbit.multipliers.len(), DIM);
    // Every computed multiplier has an analytic partner, and the partners are all used.
    let mut used = [false; DIM];
    for &(re, im) in &orbit.multipliers {
        let (k, d) = want
            .iter()
            .enumerate()
            .filter(|(k, _)| !used[*k])
            .map(|(k, w)| (k, (w.0 - re).hypot(w.1 - im)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        used[k] = true;
        assert!(
            d < 1e-9,
            "μ = {re} + {im}i: nearest exp(λT) {:?} at {d:e}",
            want[k]
        );
    }
}

/// The Mathieu equation `x'' + (a + 2q cos 2t) x = 0` (period π).
struct Mathieu {
    a: f64,
    q: f64,
}

impl Model for Mathieu {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        dydt[0] = y[1];
        dydt[1] = -(self.a + 2.0 * self.q * (2.0 * t).cos()) * y[0];
    }
    fn jacobian(&self, t: f64, _y: &[f64], jac: &mut [f64]) -> bool {
        jac[0] = 0.0;
        jac[1] = 1.0;
        jac[2] = -(self.a + 2.0 * self.q * (2.0 * t).cos());
        jac[3] = 0.0;
        true
    }
    fn forcing_period(&self) -> Option<f64> {
        Some(std::f64::consts::PI)
    }
}

/// The first instability tongue of the Mathieu equation, bounded by the characteristic values
/// b₁(q) < a < a₁(q) where a multiplier passes −1 (tr M = −2). Found by bisection on the trace
/// of the Floquet code's monodromy, against the power series of DLMF §28.6(i) (eqs. 28.6.3 and
/// 28.6.4; Abramowitz & Stegun 20.2.25), whose next terms are below 1e-11 at q = 0.2.
#[test]
fn mathieu_first_tongue_matches_the_dlmf_series() {
    let settings = OrbitSettings {
        integrator: tight(),
        ..OrbitSettings::default()
    };
    let mut sh = Shooting::new(&settings, 2, 0).unwrap();
    for q in [0.1f64, 0.2] {
        let mut trace_plus_2 = |a: f64| {
            let (_, m) = sh
                .monodromy(&Mathieu { a, q }, 0.0, &[0.0, 0.0], 1)
                .unwrap();
            m[0] + m[3] + 2.0
        };
        let mut bisect = |mut lo: f64, mut hi: f64| {
            let flo = trace_plus_2(lo);
            assert!(
                flo * trace_plus_2(hi) < 0.0,
                "no sign change in [{lo}, {hi}]"
            );
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if trace_plus_2(mid) * flo > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        let a1 = bisect(1.0, 1.0 + 2.0 * q);
        let b1 = bisect(1.0 - 2.0 * q, 1.0);
        let (q2, q3, q4, q5, q6, q7) =
            (q * q, q.powi(3), q.powi(4), q.powi(5), q.powi(6), q.powi(7));
        let a1_series = 1.0 + q - q2 / 8.0 - q3 / 64.0 - q4 / 1536.0
            + 11.0 * q5 / 36864.0
            + 49.0 * q6 / 589824.0
            - 55.0 * q7 / 9437184.0;
        let b1_series = 1.0 - q - q2 / 8.0 + q3 / 64.0 - q4 / 1536.0 - 11.0 * q5 / 36864.0
            + 49.0 * q6 / 589824.0
            + 55.0 * q7 / 9437184.0;
        assert!(
            (a1 - a1_series).abs() < 1e-9,
            "q = {q}: a1 {a1} vs {a1_series}"
        );
        assert!(
            (b1 - b1_series).abs() < 1e-9,
            "q = {q}: b1 {b1} vs {b1_series}"
        );
        // Inside the tongue the trivial solution is unstable through −1.
        let mid = Mathieu {
            a: 0.5 * (a1 + b1),
            q,
        };
        let orbit = sh.refine(&mid, 0.0, &[0.0, 0.0], 1).unwrap();
        assert!(orbit.converged());
        assert_eq!(orbit.instability(), Some(Instability::PeriodDoubling));
    }
}

/// On the paper's period-1 point the refined orbit is the brute-force attractor's Poincaré point
/// (to 1e-6), converged to a relative residual ≤ 1e-10, stable, and its point really returns
/// after one period under an independent plain integration.
#[test]
fn paper_period_1_orbit_is_the_attractor() {
    let g = gear("paper", 1.5);
    let (y, p) = attractor(&g);
    assert_eq!(p, 1);
    let mut sh = Shooting::new(&OrbitSettings::default(), DIM, g.n_events()).unwrap();
    let orbit = sh.refine(&g, 0.0, &y, 1).unwrap();
    assert!(orbit.converged(), "{:?}", orbit.status);
    assert!(orbit.residual <= 1e-10, "{}", orbit.residual);
    assert!(rel_diff(orbit.point(0), &y) < 1e-6);
    assert!(rel_diff(&map(&g, 0.0, orbit.point(0), 1), orbit.point(0)) < 1e-9);
    assert!(orbit.stable() && orbit.instability().is_none());
    assert!(orbit.max_multiplier() > 0.0 && orbit.max_multiplier() < 1.0);
}

/// The two-well Duffing oscillator at γ = 0.28 runs a stable period-2 orbit (Jordan & Smith, as
/// in the analysis tests): multiple shooting over two segments converges on it, and its two
/// points map onto each other. At γ = 0.1 an unstable period-1 orbit circles the hilltop x = 0:
/// shooting from x = 0 finds it, with a real multiplier beyond +1 (a saddle).
#[test]
fn duffing_period_2_and_unstable_orbits() {
    let m = Duffing::jordan_smith(0.28);
    let settings = AnalysisSettings::default();
    let mut a = Analyzer::new(&settings, &Settings::default(), 2, 0).unwrap();
    let r = a.analyze(&m, &[1.0, 0.0]);
    assert_eq!(r.period, Some(2));
    let y = r.poincare[r.poincare.len() - 2..].to_vec();
    let mut sh = Shooting::new(&OrbitSettings::default(), 2, 0).unwrap();
    let orbit = sh.refine(&m, 0.0, &y, 2).unwrap();
    assert!(orbit.converged(), "{:?}", orbit.status);
    assert!(rel_diff(&map(&m, 0.0, orbit.point(0), 1), orbit.point(1)) < 1e-9);
    assert!(rel_diff(&map(&m, 0.0, orbit.point(1), 1), orbit.point(0)) < 1e-9);
    assert!(
        rel_diff(orbit.point(0), orbit.point(1)) > 1e-3,
        "a true period 2"
    );
    assert!(orbit.stable());

    // The guess: the response of the equation linearised at the hilltop,
    // x'' + 0.3x' − x = γ cos 1.2t, x = A cos 1.2t + B sin 1.2t.
    let m = Duffing::jordan_smith(0.1);
    let (w, d) = (1.2, 0.3);
    let (re, im) = (-w * w - 1.0, d * w); // (−ω² − 1) + i δω acting on A − iB
    let den = re * re + im * im;
    let (a, b) = (m.gamma * re / den, m.gamma * im / den);
    let orbit = sh.refine(&m, 0.0, &[a, w * b], 1).unwrap();
    assert!(orbit.converged(), "{:?}", orbit.status);
    assert!(
        orbit.point(0)[0].abs() < 0.2,
        "the hilltop orbit: {:?}",
        orbit.point(0)
    );
    assert!(!orbit.stable());
    assert_eq!(orbit.instability(), Some(Instability::Fold));
    // A saddle: one multiplier outside, one inside (their product is e^{−δT}).
    assert!(orbit.multipliers[1].0.hypot(orbit.multipliers[1].1) < 1.0);
}

/// Bad requests are errors, a hopeless guess is a status: never a panic.
#[test]
fn failures_are_statuses_or_errors() {
    let g = gear("paper", 1.5);
    let mut sh = Shooting::new(&OrbitSettings::default(), DIM, g.n_events()).unwrap();
    assert_eq!(
        sh.refine(&g, 0.0, &[0.0; DIM], 0).unwrap_err(),
        OrbitError::Period(0)
    );
    assert!(matches!(
        sh.refine(&g, 0.0, &[0.0; 3], 1).unwrap_err(),
        OrbitError::StateLength { .. }
    ));
    let free = LinearOscillator::free(0.1, 1.0);
    let mut sh2 = Shooting::new(&OrbitSettings::default(), 2, 0).unwrap();
    assert_eq!(
        sh2.refine(&free, 0.0, &[1.0, 0.0], 1).unwrap_err(),
        OrbitError::Unforced
    );
    // A softening spring started beyond its potential's hilltop escapes to infinity within one
    // period: the refinement ends with an integration status that says so.
    let escape = Duffing {
        delta: 0.1,
        alpha: 1.0,
        beta: -1.0,
        gamma: 0.1,
        omega: 1.0,
    };
    let orbit = sh2.refine(&escape, 0.0, &[3.0, 0.0], 1).unwrap();
    assert!(!orbit.converged());
    assert!(
        matches!(&orbit.status, OrbitStatus::Integration(m) if m.contains("bound") || m.contains("stopped")),
        "{:?}",
        orbit.status
    );
}

/// Stability from the multipliers against a second method, direct simulation. At ω_h = 2.5 the
/// response from rest is chaotic, yet shooting from its last Poincaré point finds a period-1
/// orbit with every multiplier inside the unit circle: a stable orbit coexisting with the chaotic
/// attractor. A start 1e-3 away from it must then return to it, its distance shrinking per period
/// like max |μ| (0.975: about 3e-6 of the start after 500 periods).
#[test]
fn stable_orbit_in_the_chaotic_range_attracts_a_perturbed_start() {
    let g = gear("paper", 2.5);
    let settings = AnalysisSettings::default();
    let mut a = Analyzer::new(&settings, &Settings::default(), DIM, g.n_events()).unwrap();
    let r = a.analyze(&g, &[0.0; DIM]);
    assert_eq!(r.regime, Regime::Chaotic, "{:?}", r.note);
    let n = r.poincare.len() / DIM;
    let y = r.poincare[(n - 1) * DIM..].to_vec();
    let mut sh = Shooting::new(&OrbitSettings::default(), DIM, g.n_events()).unwrap();
    let orbit = sh.refine(&g, 0.0, &y, 1).unwrap();
    assert!(orbit.converged(), "{:?}", orbit.status);
    assert!(orbit.stable(), "max |μ| = {}", orbit.max_multiplier());
    let p = orbit.point(0).to_vec();
    let start: Vec<f64> = p.iter().map(|v| v + 1e-3).collect();
    let d0 = rel_diff(&start, &p);
    let end = map(&g, 0.0, &start, 500);
    let d = rel_diff(&end, &p);
    let predicted = d0 * orbit.max_multiplier().powi(500);
    assert!(
        d < 100.0 * predicted && d < 1e-4,
        "after 500 periods {d:e} from the orbit (started {d0:e}, predicted ~{predicted:e})"
    );
}

/// The orbit check of periodic labels (`verify_periodic_bevel`): the paper's period-1 and
/// period-8 points are confirmed (converged, stable, on the record); a period-1 attractor
/// labelled period 2, as a detector reading lag 2 would, is revised to 1 with the period-1
/// orbit's own multipliers; the chaotic point at 2.5 labelled period 1 is not confirmed, since
/// shooting from its record converges to the stable period-1 orbit far from it.
#[test]
fn verified_labels_confirm_revise_or_flag() {
    use gearsweep_solver::orbit::verify_periodic_bevel;
    // The check applied to the reports afterwards, so the analysis does not check them itself.
    let settings = AnalysisSettings {
        orbit_check: OrbitCheck::Off,
        ..AnalysisSettings::default()
    };
    for (omega, p) in [(1.5, 1), (1.96, 8)] {
        let g = gear("paper", omega);
        let mut a = Analyzer::new(&settings, &Settings::default(), DIM, g.n_events()).unwrap();
        let mut r = a.analyze(&g, &[0.0; DIM]);
        assert_eq!(r.period, Some(p));
        let mut sh = Shooting::new(&OrbitSettings::default(), DIM, g.n_events()).unwrap();
        verify_periodic_bevel(&mut sh, &g, &mut r);
        assert_eq!(r.period, Some(p), "{:?}", r.note);
        assert!(r.floquet_max.unwrap() < 1.0 && r.orbit_residual.unwrap() <= 1e-10);
        assert!(r.note.is_none(), "{:?}", r.note);

        if p == 1 {
            let mut wrong = r.clone();
            wrong.period = Some(2);
            wrong.floquet_max = None;
            wrong.orbit_checked = false;
            verify_periodic_bevel(&mut sh, &g, &mut wrong);
            assert_eq!(wrong.period, Some(1), "{:?}", wrong.note);
            assert!(wrong.note.as_deref().unwrap().contains("revised to 1"));
            assert!((wrong.floquet_max.unwrap() - r.floquet_max.unwrap()).abs() < 1e-9);
        }
    }
    let g = gear("paper", 2.5);
    let mut a = Analyzer::new(&settings, &Settings::default(), DIM, g.n_events()).unwrap();
    let mut r = a.analyze(&g, &[0.0; DIM]);
    assert_eq!(r.regime, Regime::Chaotic);
    r.regime = Regime::Periodic;
    r.period = Some(1);
    let mut sh = Shooting::new(&OrbitSettings::default(), DIM, g.n_events()).unwrap();
    verify_periodic_bevel(&mut sh, &g, &mut r);
    assert!(
        r.note.as_deref().unwrap_or("").contains("not confirmed"),
        "{:?}",
        r.note
    );
}

/// Near a period doubling the surviving period-1 orbit has a multiplier near −1, its record
/// alternates slowly, and a fixed-threshold detector can read period 2. On the two-well Duffing
/// oscillator (period 1 at γ = 0.20, period 2 at 0.28: Jordan & Smith) the doubling is located by
/// following the period-1 orbit in γ until its most negative multiplier passes −1; just before
/// it, a record labelled period 2 is revised to the orbit's true period 1.
#[test]
fn near_a_doubling_the_verified_period_is_p() {
    let mut sh = Shooting::new(&OrbitSettings::default(), 2, 0).unwrap();
    let m0 = Duffing::jordan_smith(0.20);
    let settings = AnalysisSettings::default();
    let mut a = Analyzer::new(&settings, &Settings::default(), 2, 0).unwrap();
    let r0 = a.analyze(&m0, &[1.0, 0.0]);
    assert_eq!(r0.period, Some(1));
    let mut y = r0.poincare[r0.poincare.len() - 2..].to_vec();
    let mut last_stable = None;
    let mut gamma = 0.20;
    while gamma < 0.30 {
        let o = sh
            .refine(&Duffing::jordan_smith(gamma), 0.0, &y, 1)
            .unwrap();
        assert!(o.converged(), "γ = {gamma}: {:?}", o.status);
        let most_negative = o.multipliers.iter().map(|m| m.0).fold(f64::MAX, f64::min);
        if most_negative < -1.0 {
            break;
        }
        y = o.point(0).to_vec();
        last_stable = Some((gamma, y.clone(), most_negative));
        gamma += 0.0025;
    }
    let (gamma, y, mu) = last_stable.expect("stable below the doubling");
    assert!(gamma > 0.2 && gamma < 0.28, "doubling near γ = {gamma}");
    assert!(mu < -0.8, "a multiplier near −1 before the doubling: {mu}");
    // A record on that orbit, labelled period 2.
    let m = Duffing::jordan_smith(gamma);
    let mut record = y.clone();
    record.extend(map(&m, 0.0, &y, 1));
    let mut report = gearsweep_solver::report::PointReport::starting(2, &y);
    report.regime = Regime::Periodic;
    report.period = Some(2);
    report.poincare = record;
    gearsweep_solver::orbit::verify_periodic(&mut sh, &m, &mut report);
    assert_eq!(report.period, Some(1), "{:?}", report.note);
}

/// A report's text without its integration counters (which differ by the work skipped or
/// added) and with the orbit check marked done, so reports of different settings compare.
fn without_stats(r: &gearsweep_solver::report::PointReport) -> String {
    let mut r = r.clone();
    r.stats = Default::default();
    r.orbit_checked = true;
    format!("{r:?}")
}

/// The analysis's own orbit check (`OrbitCheck::Verify`) gives the report the check after the
/// analysis gives (`OrbitCheck::Off` and `verify_periodic`), bit for bit, at period 1, at the
/// period-8 point, the quasi-periodic and the chaotic one; its counters add the shooting's.
#[test]
fn the_check_inside_the_analysis_is_the_check_after_it() {
    use gearsweep_solver::orbit::verify_periodic;
    let with = |check| AnalysisSettings {
        orbit_check: check,
        ..AnalysisSettings::default()
    };
    let (off, verify) = (with(OrbitCheck::Off), with(OrbitCheck::Verify));
    let mut sh = Shooting::new(&OrbitSettings::default(), DIM, 0).unwrap();
    for omega in [1.5, 1.96, 2.2, 2.5] {
        let g = gear("paper", omega);
        let mut a = Analyzer::new(&off, &Settings::default(), DIM, 0).unwrap();
        let mut after = a.analyze(&g, &[0.0; DIM]);
        assert!(!after.orbit_checked);
        verify_periodic(&mut sh, &g, &mut after);
        let mut b = Analyzer::new(&verify, &Settings::default(), DIM, 0).unwrap();
        let inside = b.analyze(&g, &[0.0; DIM]);
        assert!(inside.orbit_checked);
        assert_eq!(
            without_stats(&inside),
            without_stats(&after),
            "ω_h = {omega}"
        );
        if after.regime == Regime::Periodic {
            assert!(
                inside.stats.rhs_evals > after.stats.rhs_evals,
                "ω_h = {omega}"
            );
        }
        // Checking again changes nothing.
        let mut again = inside.clone();
        verify_periodic(&mut sh, &g, &mut again);
        assert_eq!(format!("{again:?}"), format!("{inside:?}"));
    }
}

/// λ from a periodic orbit's Floquet multipliers (`OrbitCheck::Exponents`, the default) against
/// the second method, Benettin's: at the paper's period-1 point (ω_h = 1.5), its period-8 point
/// (1.96) and the two-well Duffing oscillator's period-1 orbit (γ = 0.20), the Benettin
/// estimate converges to `ln max|μ| / (pT)` as its run lengthens: its deviation falls at least
/// 4× from a run of 320 periods to one of 2,560 (a finite-time bias ~ 1/N), to below 2 % of λ.
/// Everything else in the report (label, period, orbit, hand-over) is the Benettin analysis's,
/// and the Benettin run is skipped.
#[test]
fn periodic_exponents_from_the_multipliers_agree_with_benettin_runs() {
    let exponents = AnalysisSettings::default();
    assert_eq!(exponents.orbit_check, OrbitCheck::Exponents);
    let benettin = |block_periods| AnalysisSettings {
        orbit_check: OrbitCheck::Verify,
        lyapunov_block_periods: block_periods,
        ..AnalysisSettings::default()
    };
    let check = |name: &str, m: &dyn Model, y0: &[f64], p: u32| {
        let (dim, events) = (m.dim(), m.n_events());
        let run = |s: &AnalysisSettings| {
            let mut a = Analyzer::new(s, &Settings::default(), dim, events).unwrap();
            a.analyze(m, y0)
        };
        let exact = run(&exponents);
        let short = run(&benettin(32));
        let long = run(&benettin(256));
        assert_eq!(
            (exact.regime, exact.period),
            (Regime::Periodic, Some(p)),
            "{name}"
        );
        // The exponent is the multipliers' (an identity) and exact: no error bar.
        let t = exact.section_period;
        let from_mu = exact.floquet_max.unwrap().ln() / (p as f64 * t);
        assert!(
            (exact.lyapunov_max - from_mu).abs() <= 1e-14 * from_mu.abs(),
            "{name}"
        );
        assert_eq!(exact.lyapunov_error, 0.0, "{name}");
        assert!(exact.lyapunov_max < 0.0, "{name}");
        let (d_short, d_long) = (
            (short.lyapunov_max - exact.lyapunov_max).abs(),
            (long.lyapunov_max - exact.lyapunov_max).abs(),
        );
        eprintln!(
            "{name}: λ = {:.6e} from μ; Benettin {:.6e} ± {:.1e} over 320 periods (off by {:.1e}), \
             {:.6e} ± {:.1e} over 2,560 (off by {:.1e}); evaluations {} against {}",
            exact.lyapunov_max,
            short.lyapunov_max,
            short.lyapunov_error,
            d_short,
            long.lyapunov_max,
            long.lyapunov_error,
            d_long,
            exact.stats.rhs_evals,
            short.stats.rhs_evals
        );
        assert!(
            d_long < 0.02 * exact.lyapunov_max.abs(),
            "{name}: off by {d_long:e}"
        );
        assert!(
            d_long * 4.0 < d_short.max(1e-3 * exact.lyapunov_max.abs()),
            "{name}"
        );
        // The rest of the report is the Benettin analysis's; the Benettin run is skipped.
        let masked = |r: &gearsweep_solver::report::PointReport| {
            let mut r = r.clone();
            r.lyapunov_max = 0.0;
            r.lyapunov_error = 0.0;
            r.lyapunov_band = 0.0;
            without_stats(&r)
        };
        assert_eq!(masked(&exact), masked(&short), "{name}");
        assert!(exact.stats.rhs_evals < short.stats.rhs_evals, "{name}");
    };
    check("ω_h = 1.5", &gear("paper", 1.5), &[0.0; DIM], 1);
    check("ω_h = 1.96", &gear("paper", 1.96), &[0.0; DIM], 8);
    check(
        "Duffing γ = 0.20",
        &Duffing::jordan_smith(0.20),
        &[1.0, 0.0],
        1,
    );
}

/// A record the orbit does not confirm keeps the Benettin exponent: the chaotic point at
/// ω_h = 2.5 read as period 1 refines to the stable period-1 orbit far from the record, so
/// `RecordOrbit` gives no exponents.
#[test]
fn an_orbit_that_does_not_confirm_the_record_gives_no_exponents() {
    use gearsweep_solver::orbit::RecordOrbit;
    let g = gear("paper", 2.5);
    let mut a = Analyzer::new(&AnalysisSettings::default(), &Settings::default(), DIM, 0).unwrap();
    let mut r = a.analyze(&g, &[0.0; DIM]);
    assert_eq!(r.regime, Regime::Chaotic);
    assert!(r.lyapunov_error > 0.0, "a Benettin exponent");
    r.period = Some(1);
    let mut sh = Shooting::new(&OrbitSettings::default(), DIM, 0).unwrap();
    let orbit = RecordOrbit::check(&mut sh, &g, &r).expect("a period to refine");
    assert!(
        orbit.orbit().is_some_and(|o| o.stable()),
        "a stable orbit elsewhere"
    );
    assert!(!orbit.confirmed());
    let mut out = vec![1.0];
    assert!(!orbit.exponents(1, &mut out) && out.is_empty());
    // The first multiplier's exponent, where the record is the orbit's own (ω_h = 1.5).
    let g = gear("paper", 1.5);
    let r = a.analyze(&g, &[0.0; DIM]);
    let orbit = RecordOrbit::check(&mut sh, &g, &r).unwrap();
    assert!(orbit.confirmed());
    assert!(orbit.exponents(3, &mut out) && out.len() == 3);
    assert!(out[0] >= out[1] && out[1] >= out[2], "{out:?}");
    assert_eq!(out[0], r.lyapunov_max);
}
