//! Regime analysis against independent references: published Lyapunov spectra and bifurcation
//! sequences, closed-form exponents, and exact identities.

use std::time::Instant;

use gearsweep_solver::classify::{AnalysisSettings, Analyzer, Handover, HandoverRule, OrbitCheck};
use gearsweep_solver::integrate::Settings;
use gearsweep_solver::lyapunov::{lyapunov_spectrum, LyapunovSettings};
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::reference::{Duffing, LinearOscillator, Lorenz};
use gearsweep_solver::model::Model;
use gearsweep_solver::random::SplitMix64;
use gearsweep_solver::report::{PointReport, Regime};

fn analyzer_for<M: Model>(model: &M, settings: &AnalysisSettings) -> Analyzer {
    Analyzer::new(
        settings,
        &Settings::default(),
        model.dim(),
        model.n_events(),
    )
    .unwrap()
}

/// Every reported line lies at a multiple of `1/p` of the forcing frequency (within `tol`
/// bins of the record), and for `p > 1` one line is a genuine `m/p` subharmonic (`m` coprime
/// to `p`), so the spectrum confirms the period independently of the Poincaré points.
fn assert_lines_at_multiples_of(r: &PointReport, p: u32, record_periods: u32) {
    let bin = 1.0 / record_periods as f64;
    let gcd = |mut a: u64, mut b: u64| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    assert!(!r.spectral_peaks.is_empty());
    let mut subharmonic = p == 1;
    for line in &r.spectral_peaks {
        let m = (line.frequency * p as f64).round();
        assert!(
            (line.frequency - m / p as f64).abs() < 0.05 * bin,
            "line {line:?} is not at m/{p}"
        );
        subharmonic |= gcd(m as u64, p as u64) == 1;
    }
    assert!(
        subharmonic,
        "no m/{p} subharmonic among {:?}",
        r.spectral_peaks
    );
}

/// Lorenz σ = 10, ρ = 28, β = 8/3: spectrum (0.9056, 0, −14.5723) per unit time (J. C. Sprott,
/// *Chaos and Time-Series Analysis*, Oxford University Press, 2003, appendix A); the sum equals
/// the constant divergence −(σ + 1 + β) exactly.
#[test]
fn lorenz_spectrum_matches_sprott() {
    let m = Lorenz::classic();
    let settings = LyapunovSettings {
        exponents: 3,
        interval: Some(0.5),
        settle_intervals: 100,
        blocks: 10,
        intervals_per_block: 400,
        ..Default::default()
    };
    let t = std::time::Instant::now();
    let est =
        lyapunov_spectrum(&m, &Settings::default(), &settings, 0.0, &[1.0, 1.0, 1.0]).unwrap();
    eprintln!(
        "lorenz: {:?} ± {:?} in {:?}, {:?}",
        est.exponents,
        est.errors,
        t.elapsed(),
        est.stats
    );
    let l = &est.exponents;
    assert!((l[0] - 0.9056).abs() < 0.03 * 0.9056, "λ1 = {}", l[0]);
    assert!(l[1].abs() < 0.01, "λ2 = {}", l[1]);
    assert!((l[2] + 14.5723).abs() < 0.01 * 14.5723, "λ3 = {}", l[2]);
    let divergence = -(m.sigma + 1.0 + m.beta);
    assert!(
        (est.sum() - divergence).abs() < 1e-6 * divergence.abs(),
        "sum {} vs {divergence}",
        est.sum()
    );
}

/// x'' + 2ζω₀x' + ω₀²x = 0: both exponents are the real parts of the eigenvalues
/// −ζω₀ ± ω₀√(ζ² − 1), i.e. both −ζω₀ when underdamped; their sum is the trace −2ζω₀.
#[test]
fn linear_oscillator_exponents_are_the_eigenvalue_real_parts() {
    for (zeta, omega0) in [(0.1, 2.0), (2.0, 1.0), (0.5, 0.7)] {
        let m = LinearOscillator::free(zeta, omega0);
        let settings = LyapunovSettings {
            exponents: 2,
            interval: Some(1.0),
            ..Default::default()
        };
        let est = lyapunov_spectrum(&m, &Settings::default(), &settings, 0.0, &[1.0, 0.0]).unwrap();
        let exact = m.exponents();
        eprintln!(
            "ζ={zeta}: {:?} ± {:?}, exact {exact:?}",
            est.exponents, est.errors
        );
        for (got, want) in est.exponents.iter().zip(exact) {
            // Underdamped: the finite-time estimate carries a bounded oscillating factor of
            // the tangent growth, O(ln(cond)/T) with T = 336 here.
            assert!(
                (got - want).abs() < 5e-3 * (1.0 + want.abs()),
                "{got} vs {want}"
            );
        }
        let trace = -2.0 * zeta * omega0;
        assert!(
            (est.sum() - trace).abs() < 1e-7,
            "sum {} vs {trace}",
            est.sum()
        );
    }
}

/// Forced Duffing x'' + 0.3x' − x + x³ = γ cos 1.2t from (1, 0): period 1 at γ = 0.20, period 2
/// at 0.28, period 4 at 0.29, period 5 at 0.37, chaos at 0.50 (D. W. Jordan & P. Smith,
/// *Nonlinear Ordinary Differential Equations*, 4th ed., Oxford 2007, ch. 13, the double-well
/// Duffing oscillator's period-doubling sequence). Each label is checked by independent means:
/// the Poincaré period, the sign of λ_max, and the spectral lines at m·ω/p.
#[test]
fn duffing_sequence_matches_jordan_smith() {
    let settings = AnalysisSettings::default();
    let mut a = analyzer_for(&Duffing::jordan_smith(0.2), &settings);
    for (gamma, period) in [(0.20, 1), (0.28, 2), (0.29, 4), (0.37, 5)] {
        let m = Duffing::jordan_smith(gamma);
        let t = Instant::now();
        let r = a.analyze(&m, &[1.0, 0.0]);
        eprintln!(
            "γ={gamma}: {:?} p={:?} λ={:.5}±{:.5} transient {} in {:?}, {} steps",
            r.regime,
            r.period,
            r.lyapunov_max,
            r.lyapunov_error,
            r.transient_periods,
            t.elapsed(),
            r.stats.accepted
        );
        assert_eq!(r.regime, Regime::Periodic, "γ = {gamma}: {:?}", r.note);
        assert_eq!(r.period, Some(period), "γ = {gamma}");
        assert!(r.settled);
        assert!(
            r.lyapunov_max + 3.0 * r.lyapunov_error < -0.01,
            "γ = {gamma}: λ = {} ± {}",
            r.lyapunov_max,
            r.lyapunov_error
        );
        assert_lines_at_multiples_of(&r, period, settings.record_periods);
        assert_eq!(r.poincare.len(), 2 * settings.record_periods as usize);
        assert!(r.contact.is_none());
    }
    let r = a.analyze(&Duffing::jordan_smith(0.5), &[1.0, 0.0]);
    eprintln!(
        "γ=0.5: {:?} λ={:.5}±{:.5}",
        r.regime, r.lyapunov_max, r.lyapunov_error
    );
    assert_eq!(r.regime, Regime::Chaotic, "{:?}", r.note);
    assert_eq!(r.period, None);
    assert!(r.lyapunov_max > 3.0 * r.lyapunov_error && r.lyapunov_max > 0.05);
}

/// The exponent sum of the forced Duffing oscillator equals its constant divergence −δ
/// (an exact identity, here on the chaotic attractor at γ = 0.5).
#[test]
fn duffing_exponent_sum_is_the_divergence() {
    let m = Duffing::jordan_smith(0.5);
    let settings = AnalysisSettings {
        lyapunov_exponents: 2,
        ..Default::default()
    };
    let r = analyzer_for(&m, &settings).analyze(&m, &[1.0, 0.0]);
    let spectrum = r.lyapunov_spectrum.expect("full spectrum requested");
    let sum: f64 = spectrum.iter().sum();
    assert!((sum + m.delta).abs() < 1e-7, "sum {sum} vs {}", -m.delta);
    assert_eq!(spectrum[0], r.lyapunov_max);
    assert_eq!(r.regime, Regime::Chaotic);
}

/// x'' + 2ζx' + x = F cos Ωt settles on the closed-form steady state: period 1, one line at Ω
/// with amplitude F/√((1 − Ω²)² + (2ζΩ)²), RMS A/√2, λ_max = −ζ.
#[test]
fn forced_linear_oscillator_matches_closed_form() {
    let m = LinearOscillator {
        zeta: 0.05,
        omega0: 1.0,
        force: 0.5,
        omega: 1.3,
    };
    let amp = m.steady_amplitude();
    let settings = AnalysisSettings::default();
    let r = analyzer_for(&m, &settings).analyze(&m, &[0.0, 0.0]);
    assert_eq!(r.regime, Regime::Periodic, "{:?}", r.note);
    assert_eq!(r.period, Some(1));
    let line = r.spectral_peaks[0];
    assert!((line.frequency - 1.0).abs() < 1e-9, "{line:?}");
    assert!(
        (line.amplitude - amp).abs() < 1e-6 * amp,
        "{line:?} vs {amp}"
    );
    assert!((r.xn_rms - amp / 2f64.sqrt()).abs() < 1e-6 * amp);
    assert!(r.xn_max <= amp * (1.0 + 1e-6) && r.xn_max > amp * (std::f64::consts::PI / 32.0).cos());
    assert!(
        (r.lyapunov_max + 0.05).abs() < 2e-3,
        "λ = {}",
        r.lyapunov_max
    );
}

/// x'' − 0.1x' + x = 0 grows like e^{0.05τ}: labelled unbounded, not a panic; so is a
/// finite-time blow-up x' = x² (x → ∞ at τ = 1).
#[test]
fn growing_responses_are_unbounded() {
    let m = LinearOscillator::free(-0.05, 1.0);
    let r = analyzer_for(&m, &AnalysisSettings::default()).analyze(&m, &[1.0, 0.0]);
    assert_eq!(r.regime, Regime::Unbounded);
    assert!(r.note.is_some());
    // e^{0.05 τ} reaches the bound 1e6 near τ = 276 (sections every 1 τ).
    assert!(
        r.transient_periods >= 256 && r.transient_periods <= 320,
        "{}",
        r.transient_periods
    );

    struct BlowUp;
    impl Model for BlowUp {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, y: &[f64], dydt: &mut [f64]) {
            dydt[0] = y[0] * y[0];
        }
        fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) -> bool {
            jac[0] = 2.0 * y[0];
            true
        }
    }
    let r = analyzer_for(&BlowUp, &AnalysisSettings::default()).analyze(&BlowUp, &[1.0]);
    assert_eq!(r.regime, Regime::Unbounded, "{:?}", r.note);

    // Blowing up towards −∞ (x' = −x² from x = −1, x = −1/(1 − τ)): the note states a
    // modulus, which is positive.
    struct BlowDown;
    impl Model for BlowDown {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, y: &[f64], dydt: &mut [f64]) {
            dydt[0] = -y[0] * y[0];
        }
        fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) -> bool {
            jac[0] = -2.0 * y[0];
            true
        }
    }
    let r = analyzer_for(&BlowDown, &AnalysisSettings::default()).analyze(&BlowDown, &[-1.0]);
    assert_eq!(r.regime, Regime::Unbounded, "{:?}", r.note);
    let note = r.note.expect("an unbounded point says why");
    let rest = note.split("|y| reached ").nth(1).expect(&note);
    let v: f64 = rest.split_whitespace().next().unwrap().parse().unwrap();
    assert!(v > 1e5, "a modulus, positive and past the bound: {note}");
}

/// A slowly decaying forced oscillator with too short a transient budget is unconverged, and
/// with enough budget periodic.
#[test]
fn short_transient_budgets_are_unconverged() {
    let m = |zeta| LinearOscillator {
        zeta,
        omega0: 1.0,
        force: 0.5,
        omega: 1.3,
    };
    // ζ = 0.01: the transient shrinks by e^{−0.01·32·T} ≈ 0.2 per block; 64 periods are not
    // enough to repeat to 1e-6.
    let short = AnalysisSettings {
        max_transient_periods: 64,
        ..Default::default()
    };
    let r = analyzer_for(&m(0.01), &short).analyze(&m(0.01), &[1.0, 0.0]);
    assert_eq!(r.regime, Regime::Unconverged);
    assert!(!r.settled);
    assert_eq!(r.transient_periods, 64);
    // ζ = 0.002: the blocks' statistics agree at once (slow decay), the record does not repeat
    // but contracts (λ = −0.002): the transient goes on, and 256 periods are still too few.
    // With a budget of only 64 periods there is no room to go on: the evidence disagrees.
    let tiny = AnalysisSettings {
        max_transient_periods: 64,
        ..Default::default()
    };
    let r = analyzer_for(&m(0.002), &tiny).analyze(&m(0.002), &[1.0, 0.0]);
    eprintln!(
        "ζ = 0.002, budget 64: {:?}: {:?} λ = {}",
        r.regime, r.note, r.lyapunov_max
    );
    assert_eq!(r.regime, Regime::Unconverged);
    assert!(r.settled && r.note.as_deref().unwrap_or("").contains("disagrees"));
    assert!(
        (r.lyapunov_max + 0.002).abs() < 5e-4,
        "λ = {}",
        r.lyapunov_max
    );
    let budget = AnalysisSettings {
        max_transient_periods: 256,
        ..Default::default()
    };
    let r = analyzer_for(&m(0.002), &budget).analyze(&m(0.002), &[1.0, 0.0]);
    eprintln!(
        "ζ = 0.002, budget 256: {:?} after {} periods: {:?}",
        r.regime, r.transient_periods, r.note
    );
    assert_eq!(r.regime, Regime::Unconverged, "{:?}", r.note);
    assert!(!r.settled);
    // With a budget of 4096 periods (decay e^{−0.002·τ} to 1e-6 needs ≈ 1450 periods) it
    // settles on the closed-form period-1 response.
    let long = AnalysisSettings {
        max_transient_periods: 4096,
        ..Default::default()
    };
    let r = analyzer_for(&m(0.002), &long).analyze(&m(0.002), &[1.0, 0.0]);
    assert_eq!(r.regime, Regime::Periodic, "{:?}", r.note);
    eprintln!(
        "ζ = 0.002, budget 4096: {:?} after {} periods",
        r.regime, r.transient_periods
    );
    assert!(
        r.settled && r.transient_periods > 1000,
        "{}",
        r.transient_periods
    );
    let amp = m(0.002).steady_amplitude();
    assert!((r.spectral_peaks[0].amplitude - amp).abs() < 1e-5 * amp);
}

/// One analyzer reused for many points gives the same report as a fresh one; a model of the
/// wrong dimension is reported, not a panic.
#[test]
fn analyzer_reuse_is_deterministic_and_checks_its_input() {
    let settings = AnalysisSettings::default();
    let mut a = analyzer_for(&Duffing::jordan_smith(0.28), &settings);
    let first = a.analyze(&Duffing::jordan_smith(0.28), &[1.0, 0.0]);
    let _ = a.analyze(&Duffing::jordan_smith(0.5), &[1.0, 0.0]);
    let again = a.analyze(&Duffing::jordan_smith(0.28), &[1.0, 0.0]);
    assert_eq!(first, again);
    let fresh = analyzer_for(&Duffing::jordan_smith(0.28), &settings)
        .analyze(&Duffing::jordan_smith(0.28), &[1.0, 0.0]);
    assert_eq!(first, fresh);

    let r = a.analyze(&Lorenz::classic(), &[1.0, 1.0, 1.0]);
    assert_eq!(r.regime, Regime::Unconverged);
    assert!(r.note.unwrap().contains("dimension"));
    let r = a.analyze(&Duffing::jordan_smith(0.28), &[f64::NAN, 0.0]);
    assert_eq!(r.regime, Regime::Unbounded);
    assert!(Analyzer::new(
        &AnalysisSettings {
            samples_per_period: 0,
            ..settings
        },
        &Settings::default(),
        2,
        0
    )
    .is_err());
}

/// The bevel gear pair, `paper` preset at ω_h = 1.5 from the zero state: period-1 (MODEL.md,
/// the paper's section 4), confirmed by a negative λ_max and a spectrum whose strongest line is
/// at 1·ω_h with all lines at integer multiples of ω_h.
#[test]
fn bevel_gear_is_period_one_at_omega_1_5() {
    let mut params = BevelParams::paper();
    params.omega_h = 1.5;
    let m = BevelGear::new(&params).unwrap();
    let settings = AnalysisSettings::default();
    let t = Instant::now();
    let r = analyzer_for(&m, &settings).analyze(&m, &vec![0.0; m.dim()]);
    eprintln!(
        "bevel 1.5: {:?} p={:?} λ={:.5}±{:.5} transient {} contact {:?} peaks {:?} in {:?}",
        r.regime,
        r.period,
        r.lyapunov_max,
        r.lyapunov_error,
        r.transient_periods,
        r.contact,
        &r.spectral_peaks[..3.min(r.spectral_peaks.len())],
        t.elapsed()
    );
    assert_eq!(r.regime, Regime::Periodic, "{:?}", r.note);
    assert_eq!(r.period, Some(1));
    assert!(r.lyapunov_max + 3.0 * r.lyapunov_error < 0.0);
    assert!((r.spectral_peaks[0].frequency - 1.0).abs() < 1e-6);
    assert_lines_at_multiples_of(&r, 1, settings.record_periods);
    assert!(r.contact.is_some());
}

/// The exponent sum of the bevel gear equals its divergence (the trace of the Jacobian, which
/// holds only damping terms and so is constant even across the dead zone's kinks), here with
/// the exact dead zone: the variational equation runs through located switching events.
#[test]
fn bevel_gear_exponent_sum_is_the_divergence() {
    let mut params = BevelParams::preset("paper-deadzone").unwrap();
    params.omega_h = 1.5;
    let m = BevelGear::new(&params).unwrap();
    assert!(m.n_events() > 0);
    let settings = LyapunovSettings {
        exponents: m.dim(),
        settle_intervals: 0,
        blocks: 4,
        intervals_per_block: 16,
        ..Default::default()
    };
    let mut y0 = vec![0.0; m.dim()];
    y0[6] = 1.0; // start in drive contact, so the first periods cross the switching surfaces
    let t = Instant::now();
    let est = lyapunov_spectrum(&m, &Settings::default(), &settings, 0.0, &y0).unwrap();
    eprintln!(
        "bevel deadzone: sum {} vs divergence {}, λ1 {}, {} events in {:?}",
        est.sum(),
        m.divergence(),
        est.exponents[0],
        est.stats.events,
        t.elapsed()
    );
    assert!(est.stats.events > 0);
    assert!((est.sum() - m.divergence()).abs() < 1e-6 * m.divergence().abs());
}

// ---------------------------------------------------------------------------------------------
// The fused tangent evaluation and the work counters.

/// The model variants whose Jacobian structure differs: polynomial and dead-zone backlash, the
/// printed coupling with load, and the projected coupling with support modulation, several
/// harmonics and a variable load.
fn bevel_variants() -> Vec<(String, BevelParams)> {
    let mut out: Vec<(String, BevelParams)> = ["paper", "paper-deadzone", "paper-printed-load"]
        .iter()
        .map(|&n| (n.to_string(), BevelParams::preset(n).unwrap()))
        .collect();
    let mut p = BevelParams::paper();
    p.coupling = gearsweep_solver::model::params::Coupling::Projected;
    p.support_modulation = true;
    p.kappa = [0.2, 0.1, 0.05, 0.02, 0.01];
    p.phi = [0.1, 0.2, 0.3, 0.4, 0.5];
    p.epsilon = [0.1, 0.05, 0.0, 0.01, 0.0];
    p.phi_e = [0.3, 0.0, 0.0, 1.0, 0.0];
    p.f_pv = 0.05;
    p.omega_f = 0.7;
    out.push(("projected+modulation".into(), p.clone()));
    p.backlash = gearsweep_solver::model::params::Backlash::DeadZone;
    p.poly = None;
    out.push(("projected+modulation, dead zone".into(), p));
    out
}

/// `rhs_and_tangents` of the bevel gear against the dense analytic Jacobian (`Model::jacobian`)
/// times seeded random vectors, to 1e-13 of the size of the terms, for every variant; its `f`
/// is bit for bit `rhs`. With frozen dead-zone sides and the state overshooting the surface,
/// `f` is that of `rhs_on_sides` and `J·v` is its derivative on that branch, checked against
/// central differences of `rhs_on_sides` (the branch is linear in x_n, so they are exact up to
/// rounding).
#[test]
fn bevel_fused_tangents_match_the_dense_jacobian() {
    const N: usize = 14;
    const K: usize = 3;
    let mut rng = SplitMix64::new(2024);
    for (name, p) in bevel_variants() {
        let m = BevelGear::new(&p).unwrap();
        let mut jac = [0.0; N * N];
        for trial in 0..50 {
            let mut y = [0.0; N];
            y.iter_mut().for_each(|v| *v = 2.0 * rng.symmetric());
            let t = 50.0 * rng.symmetric();
            let mut v = [0.0; K * N];
            v.iter_mut().for_each(|x| *x = rng.symmetric());
            let (mut f, mut dv) = ([0.0; N], [0.0; K * N]);
            assert!(m.rhs_and_tangents(t, &y, &[], &v, K, &mut f, &mut dv));
            let mut f_ref = [0.0; N];
            m.rhs(t, &y, &mut f_ref);
            assert_eq!(f, f_ref, "{name}, trial {trial}: f differs from rhs");
            assert!(m.jacobian(t, &y, &mut jac));
            for j in 0..K {
                for i in 0..N {
                    let terms = (0..N).map(|c| jac[i * N + c] * v[j * N + c]);
                    let want: f64 = terms.clone().sum();
                    let size: f64 = terms.map(f64::abs).sum::<f64>().max(f64::MIN_POSITIVE);
                    let got = dv[j * N + i];
                    assert!(
                        (got - want).abs() <= 1e-13 * size,
                        "{name}, trial {trial}, vector {j}, row {i}: {got} vs {want}"
                    );
                }
            }
        }
        // Bad lengths: refused, nothing written.
        let (mut f, mut dv) = ([7.0; N], [7.0; N]);
        assert!(!m.rhs_and_tangents(0.0, &[0.0; N], &[], &[0.0; 2 * N], 2, &mut f, &mut dv));
        assert!(f.iter().chain(&dv).all(|&x| x == 7.0));
    }

    // Frozen sides with the stage overshooting: drive contact (x > b) frozen while x < b,
    // inside frozen while x > b, back contact (x < −b) frozen while x > −b.
    let p = BevelParams::preset("paper-deadzone").unwrap();
    let m = BevelGear::new(&p).unwrap();
    let b = p.b;
    for (sides, x) in [
        ([1i8, 1], b - 0.01),
        ([-1, 1], b + 0.01),
        ([-1, -1], -b + 0.01),
        ([1, 1], b + 0.3),
    ] {
        let mut y = [0.0; N];
        y.iter_mut().for_each(|v| *v = rng.symmetric());
        y[6] = x;
        let t = 3.7;
        let mut v = [0.0; N];
        v.iter_mut().for_each(|x| *x = rng.symmetric());
        let (mut f, mut dv) = ([0.0; N], [0.0; N]);
        assert!(m.rhs_and_tangents(t, &y, &sides, &v, 1, &mut f, &mut dv));
        let mut f_ref = [0.0; N];
        m.rhs_on_sides(t, &y, &sides, &mut f_ref);
        assert_eq!(f, f_ref, "sides {sides:?}");
        let h = 1e-3; // small enough to stay off the other surface; the branch is linear
        let (mut yp, mut ym) = (y, y);
        for c in 0..N {
            yp[c] += h * v[c];
            ym[c] -= h * v[c];
        }
        let (mut fp, mut fm) = ([0.0; N], [0.0; N]);
        m.rhs_on_sides(t, &yp, &sides, &mut fp);
        m.rhs_on_sides(t, &ym, &sides, &mut fm);
        for i in 0..N {
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            assert!(
                (dv[i] - fd).abs() < 1e-9 * (1.0 + fd.abs()),
                "sides {sides:?}, row {i}: {} vs {fd}",
                dv[i]
            );
        }
    }
}

/// The model without its fused evaluation: `rhs_and_tangents` keeps the default, so the
/// Lyapunov run takes the dense-Jacobian path.
struct DenseOnly<'a>(&'a BevelGear);

impl Model for DenseOnly<'_> {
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
}

/// Second method: λ_max of the paper model (ω_h = 1.5, on the period-1 attractor reached by
/// a short integration) from the fused evaluation equals that from the dense Jacobian path.
/// The state equations are bit-identical and the tangent products differ by rounding only, so
/// the two estimates agree far inside the error bar.
#[test]
fn fused_and_dense_tangent_paths_give_the_same_exponent() {
    let mut params = BevelParams::paper();
    params.omega_h = 1.5;
    let m = BevelGear::new(&params).unwrap();
    let settings = LyapunovSettings {
        settle_intervals: 8,
        blocks: 4,
        intervals_per_block: 16,
        ..Default::default()
    };
    let mut y0 = vec![0.0; m.dim()];
    y0[6] = 1.0;
    let t = Instant::now();
    let fused = lyapunov_spectrum(&m, &Settings::default(), &settings, 0.0, &y0).unwrap();
    let t_fused = t.elapsed();
    let t = Instant::now();
    let dense =
        lyapunov_spectrum(&DenseOnly(&m), &Settings::default(), &settings, 0.0, &y0).unwrap();
    let t_dense = t.elapsed();
    eprintln!(
        "fused λ = {} ± {} ({:?}, {} rhs); dense λ = {} ± {} ({:?}, {} rhs)",
        fused.exponents[0],
        fused.errors[0],
        t_fused,
        fused.stats.rhs_evals,
        dense.exponents[0],
        dense.errors[0],
        t_dense,
        dense.stats.rhs_evals
    );
    let d = (fused.exponents[0] - dense.exponents[0]).abs();
    assert!(d < 1e-9, "fused {fused:?} vs dense {dense:?}");
    assert!(d < 1e-3 * fused.errors[0]);
    // Same state trajectory: the final states agree to rounding.
    for (a, b) in fused.final_state.iter().zip(&dense.final_state) {
        assert!((a - b).abs() < 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
    }
}

/// Counts every evaluation of the wrapped model's vector field (`rhs`, `rhs_on_sides`, and the
/// fused `rhs_and_tangents`, which integrators call once per stage like `rhs`).
struct Counting<M> {
    model: M,
    calls: std::sync::atomic::AtomicU64,
}

impl<M> Counting<M> {
    fn new(model: M) -> Self {
        Counting {
            model,
            calls: std::sync::atomic::AtomicU64::new(0),
        }
    }
    fn take(&self) -> u64 {
        self.calls.swap(0, std::sync::atomic::Ordering::Relaxed)
    }
    fn count(&self) {
        self.calls
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }
}

impl<M: Model> Model for Counting<M> {
    fn dim(&self) -> usize {
        self.model.dim()
    }
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        self.count();
        self.model.rhs(t, y, dydt)
    }
    fn rhs_on_sides(&self, t: f64, y: &[f64], sides: &[i8], dydt: &mut [f64]) {
        self.count();
        self.model.rhs_on_sides(t, y, sides, dydt)
    }
    fn rhs_and_tangents(
        &self,
        t: f64,
        y: &[f64],
        sides: &[i8],
        v: &[f64],
        k: usize,
        dydt: &mut [f64],
        dv: &mut [f64],
    ) -> bool {
        let done = self.model.rhs_and_tangents(t, y, sides, v, k, dydt, dv);
        if done {
            self.count();
        }
        done
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) -> bool {
        self.model.jacobian(t, y, jac)
    }
    fn forcing_period(&self) -> Option<f64> {
        self.model.forcing_period()
    }
    fn n_events(&self) -> usize {
        self.model.n_events()
    }
    fn events(&self, t: f64, y: &[f64], g: &mut [f64]) {
        self.model.events(t, y, g)
    }
    fn mesh(&self) -> Option<gearsweep_solver::model::MeshInfo> {
        self.model.mesh()
    }
}

/// `PointReport::stats.rhs_evals` is every evaluation of the point, counted by the model
/// itself: transient, record (with its dense-output stages), the Lyapunov run (fused path, and
/// the dense path of a reference model), the dead zone's event redos, the retry of a
/// contracting transient, and the early exits.
#[test]
fn reported_rhs_evaluations_are_every_model_call() {
    let settings = AnalysisSettings::default();
    let check = |name: &str, r: &PointReport, calls: u64| {
        eprintln!(
            "{name}: {:?}, {} transient periods, reported {} rhs, counted {calls}",
            r.regime, r.transient_periods, r.stats.rhs_evals
        );
        assert!(calls > 0, "{name}");
        assert_eq!(r.stats.rhs_evals, calls, "{name}");
    };

    for preset in ["paper", "paper-deadzone"] {
        let mut params = BevelParams::preset(preset).unwrap();
        params.omega_h = 1.5;
        let m = Counting::new(BevelGear::new(&params).unwrap());
        let r = analyzer_for(&m, &settings).analyze(&m, &[0.0; 14]);
        if preset == "paper-deadzone" {
            assert!(r.stats.events > 0);
        }
        check(preset, &r, m.take());
    }

    // Duffing: dense Jacobian path; γ = 0.5 is chaotic.
    let m = Counting::new(Duffing::jordan_smith(0.5));
    let r = analyzer_for(&m, &settings).analyze(&m, &[1.0, 0.0]);
    assert_eq!(r.regime, Regime::Chaotic);
    check("duffing", &r, m.take());

    // The retry: ζ = 0.002 agrees statistically, contracts without repeating, goes on.
    let m = Counting::new(LinearOscillator {
        zeta: 0.002,
        omega0: 1.0,
        force: 0.5,
        omega: 1.3,
    });
    let budget = AnalysisSettings {
        max_transient_periods: 256,
        ..Default::default()
    };
    let r = analyzer_for(&m, &budget).analyze(&m, &[1.0, 0.0]);
    assert!(r.transient_periods > budget.transient_block * 2 + budget.record_periods);
    check("retry", &r, m.take());

    // Early exit: unbounded during the transient.
    let m = Counting::new(LinearOscillator::free(-0.05, 1.0));
    let r = analyzer_for(&m, &settings).analyze(&m, &[1.0, 0.0]);
    assert_eq!(r.regime, Regime::Unbounded);
    check("unbounded", &r, m.take());
}

/// `Stepper::set_state` keeps the time and continues from the new state with counters cleared:
/// x'' + x = 0 from (1, 0), replaced at τ = 1 by (0, 1), is x = sin(τ − 1) afterwards.
#[test]
fn set_state_continues_from_the_new_state_at_the_same_time() {
    use gearsweep_solver::integrate::{AnyStepper, Stepper, StopReason};
    let m = LinearOscillator::free(0.0, 1.0);
    let mut st = AnyStepper::new(&Settings::default(), 2, 0);
    st.reset(0.0, &[1.0, 0.0]);
    assert_eq!(st.advance_to(&m, 1.0, &mut |_| {}), StopReason::Reached);
    assert!(st.stats().rhs_evals > 0);
    st.set_state(&[0.0, 1.0]);
    assert_eq!(st.t(), 1.0);
    assert_eq!(st.y(), &[0.0, 1.0]);
    assert_eq!(st.stats().rhs_evals, 0);
    assert_eq!(st.advance_to(&m, 2.0, &mut |_| {}), StopReason::Reached);
    let (s, c) = 1f64.sin_cos();
    assert!(
        (st.y()[0] - s).abs() < 1e-8 && (st.y()[1] - c).abs() < 1e-8,
        "{:?}",
        st.y()
    );
}

/// The paper's five points (section 4: period-1 at 1.5, period-8 at 1.96, quasi-periodic at 2.2
/// and 2.3, chaos at 2.5) on the `paper` preset, from the zero state, with the default analysis
/// settings and a transient budget of 8000 periods (MODEL.md). At 2.5 the short Lyapunov run is
/// inconclusive (λ ≈ 0.005 ± 0.007): the extended run must decide it with a band excluding zero.
#[test]
fn default_settings_label_the_papers_five_points() {
    use gearsweep_solver::model::bevel::DIM;
    let settings = AnalysisSettings {
        max_transient_periods: 8000,
        ..AnalysisSettings::default()
    };
    let mut an = Analyzer::new(&settings, &Settings::default(), DIM, 0).unwrap();
    let expect = [
        (1.5, Regime::Periodic, Some(1)),
        (1.96, Regime::Periodic, Some(8)),
        (2.2, Regime::QuasiPeriodic, None),
        (2.3, Regime::QuasiPeriodic, None),
        (2.5, Regime::Chaotic, None),
    ];
    for (w, regime, period) in expect {
        let mut p = BevelParams::paper();
        p.omega_h = w;
        let gear = BevelGear::new(&p).unwrap();
        let r = an.analyze(&gear, &[0.0; DIM]);
        assert_eq!((r.regime, r.period), (regime, period), "ω_h = {w}: {r:?}");
        if regime == Regime::Chaotic {
            assert!(r.lyapunov_max - 3.0 * r.lyapunov_error > 0.0, "{r:?}");
        }
        if period == Some(8) {
            // The paper: "spectral lines of the FFT spectrum are scattered on the point m·ω_h/8".
            for pk in &r.spectral_peaks {
                let m = pk.frequency * 8.0;
                assert!((m - m.round()).abs() < 0.01, "line at {} ω_h", pk.frequency);
            }
            assert!(r
                .spectral_peaks
                .iter()
                .any(|pk| (pk.frequency * 8.0).round() as i64 % 2 == 1));
        }
    }
}

/// What [`analyse_handing_over`] saw: the report, the final states handed over, the
/// provisional ones with the vector-field evaluations before each, and the evaluations before
/// the first final hand-over and in all.
type Handed = (
    PointReport,
    Vec<Option<Vec<f64>>>,
    Vec<(Vec<f64>, u64)>,
    u64,
    u64,
);

/// Analyse `m` from `y0` through `Analyzer::analyze_with`, recording its hand-overs.
fn analyse_handing_over<M: Model>(
    m: &Counting<M>,
    settings: &AnalysisSettings,
    y0: &[f64],
) -> Handed {
    let mut handed = Vec::new();
    let mut provisional = Vec::new();
    let mut calls_at = None;
    m.take();
    let calls = || m.calls.load(std::sync::atomic::Ordering::Relaxed);
    let r = analyzer_for(m, settings).analyze_with(m, y0, &mut |h| match h {
        Handover::Final(y) => {
            calls_at.get_or_insert(calls());
            handed.push(y.map(<[f64]>::to_vec));
        }
        Handover::Provisional(y) => provisional.push((y.to_vec(), calls())),
    });
    let total = m.take();
    assert!(
        provisional.len() <= 1,
        "{} provisional hand-overs",
        provisional.len()
    );
    (r, handed, provisional, calls_at.unwrap_or(u64::MAX), total)
}

/// `x'' + 2ζω₀x' + ω₀²x = F cos Ωt` from `(x, x') = (1, 0)` at t = 0, exactly (ζ < 1): the
/// steady response `A cos Ωt + B sin Ωt` plus the decaying free one.
fn linear_oscillator_exact(m: &LinearOscillator, t: f64) -> [f64; 2] {
    let (z, w0, f, w) = (m.zeta, m.omega0, m.force, m.omega);
    let d = (w0 * w0 - w * w).powi(2) + (2.0 * z * w0 * w).powi(2);
    let a = f * (w0 * w0 - w * w) / d;
    let b = f * 2.0 * z * w0 * w / d;
    let wd = w0 * (1.0 - z * z).sqrt();
    let c1 = 1.0 - a;
    let c2 = (z * w0 * c1 - w * b) / wd;
    let e = (-z * w0 * t).exp();
    let (sd, cd) = (wd * t).sin_cos();
    let (s, c) = (w * t).sin_cos();
    let x = a * c + b * s + e * (c1 * cd + c2 * sd);
    let v =
        -a * w * s + b * w * c + e * ((-z * w0 * c1 + wd * c2) * cd - (z * w0 * c2 + wd * c1) * sd);
    [x, v]
}

fn bits(y: &[f64]) -> Vec<u64> {
    y.iter().map(|v| v.to_bits()).collect()
}

/// One final hand-over, the state the report carries, bit for bit.
fn handed_once(r: &PointReport, handed: &[Option<Vec<f64>>], name: &str) {
    assert_eq!(
        handed.len(),
        1,
        "{name}: handed over {} times",
        handed.len()
    );
    let b = |y: &Option<Vec<f64>>| y.as_deref().map(bits);
    assert_eq!(b(&handed[0]), b(&r.handover), "{name}");
}

/// The paper's period-1 point (ω_h = 1.5), counted, and `settings` with λ from the Benettin
/// run (`OrbitCheck::Verify`).
fn period_one(settings: &AnalysisSettings) -> (Counting<BevelGear>, AnalysisSettings) {
    let mut params = BevelParams::paper();
    params.omega_h = 1.5;
    let m = Counting::new(BevelGear::new(&params).unwrap());
    let benettin = AnalysisSettings {
        orbit_check: OrbitCheck::Verify,
        ..*settings
    };
    (m, benettin)
}

/// The period-1 point `m` with λ from its orbit's multipliers (`settings`, whose orbit check
/// is `OrbitCheck::Exponents`), against the same point's run with the Benettin run (`benettin`:
/// the evaluations before its final hand-over and in all): λ exact, and far fewer evaluations
/// after the final hand-over, the Benettin run skipped.
fn from_the_orbit(
    m: &Counting<BevelGear>,
    settings: &AnalysisSettings,
    benettin: (u64, u64),
) -> Handed {
    let (at, total) = benettin;
    let handed = analyse_handing_over(m, settings, &[0.0; 14]);
    let (r, _, _, at2, total2) = &handed;
    assert_eq!(r.lyapunov_error, 0.0, "λ from the multipliers");
    eprintln!(
        "period 1, λ from the orbit: {} evaluations after the final hand-over, against {}",
        total2 - at2,
        total - at
    );
    assert!(total2 - at2 < (total - at) / 4);
    handed
}

/// Duffing γ = 0.5 from (1, 0): chaos, so one provisional hand-over and the final one only once
/// λ has decided, at the analysis' end.
fn duffing_chaos(settings: &AnalysisSettings) -> Handed {
    let m = Counting::new(Duffing::jordan_smith(0.5));
    let handed = analyse_handing_over(&m, settings, &[1.0, 0.0]);
    let (r, _, provisional, at, total) = &handed;
    assert_eq!(r.regime, Regime::Chaotic);
    assert_eq!(at, total, "the final hand-over waits for λ");
    assert_eq!(provisional.len(), 1);
    handed
}

/// What a continuation's next point starts from (`Analyzer::analyze_with`'s hand-over): one
/// final hand-over, the state at the end of the point's last record (the final state), or
/// nothing for a response that blew up, bit for bit. Where the transient cannot be retried it
/// comes before the Lyapunov run (what lets a chain start its next point while this one
/// measures λ). Where it may be (no period after an aperiodic settling), the first record's end
/// comes first as a provisional hand-over and λ decides: chaos confirms it, a retried point
/// hands over its second record's end instead.
#[test]
fn the_handover_is_the_final_state_and_comes_early_where_it_can() {
    let settings = AnalysisSettings::default();
    let same = |r: &PointReport, handed: &[Option<Vec<f64>>], name: &str| {
        handed_once(r, handed, name);
        let b = |y: &Option<Vec<f64>>| y.as_deref().map(bits);
        assert_eq!(b(&handed[0]), b(&r.usable_final_state()), "{name}");
    };

    // Period 1: handed over after transient and record, before the Lyapunov run (λ from the
    // Benettin run: `OrbitCheck::Verify`).
    let (m, benettin) = period_one(&settings);
    let (r, handed, provisional, at, total) = analyse_handing_over(&m, &benettin, &[0.0; 14]);
    assert_eq!((r.regime, r.period), (Regime::Periodic, Some(1)));
    same(&r, &handed, "period 1");
    assert!(provisional.is_empty());
    eprintln!("period 1: handed over after {at} of {total} evaluations");
    // The Lyapunov run (336 periods of the fused tangent system) comes after: over a third of
    // the point's evaluations from this long transient (41 % measured).
    assert!(
        total - at > total / 3,
        "handed over after {at} of {total} evaluations"
    );
    // With λ from the orbit's multipliers (the default) the hand-over comes at the same
    // evaluation, and only the orbit's refinement follows it: no Benettin run.
    let (r2, handed2, _, at2, _) = from_the_orbit(&m, &settings, (at, total));
    same(&r2, &handed2, "period 1, λ from the orbit");
    assert_eq!(at2, at, "the same hand-over");

    // Chaos (Duffing γ = 0.5): provisional at the first record's end, confirmed once λ > 0.
    let (r, handed, provisional, _, _) = duffing_chaos(&settings);
    same(&r, &handed, "chaos");
    assert_eq!(bits(&provisional[0].0), bits(&r.final_state), "confirmed");

    // The retry (ζ = 0.002 contracts without repeating): the second record's end, not the
    // provisional first one.
    let m = Counting::new(LinearOscillator {
        zeta: 0.002,
        omega0: 1.0,
        force: 0.5,
        omega: 1.3,
    });
    let budget = AnalysisSettings {
        max_transient_periods: 256,
        ..Default::default()
    };
    let (r, handed, provisional, _, _) = analyse_handing_over(&m, &budget, &[1.0, 0.0]);
    assert!(r.transient_periods > budget.transient_block * 2 + budget.record_periods);
    same(&r, &handed, "retry");
    assert_eq!(provisional.len(), 1);
    assert_ne!(bits(&provisional[0].0), bits(&r.final_state), "revoked");

    // Unbounded: nothing to hand over.
    let m = Counting::new(LinearOscillator::free(-0.05, 1.0));
    let (r, handed, provisional, _, _) = analyse_handing_over(&m, &settings, &[1.0, 0.0]);
    assert_eq!(r.regime, Regime::Unbounded);
    same(&r, &handed, "unbounded");
    assert_eq!(handed[0], None);
    assert!(provisional.is_empty());
}

/// What a continuation's next point starts from under `HandoverRule::TransientEnd`: the
/// state at the end of the point's last transient, where its last record begins, or nothing
/// for a response that blew up, bit for bit. The end of the first transient is handed over
/// provisionally as soon as it has settled, before the record (what lets a chain start its
/// next point while this one records and measures λ); the final hand-over confirms it once the
/// record is judged where the transient cannot be retried (before the Lyapunov run), and once
/// λ has decided where it may be: chaos confirms it, a retried point hands over the end of its
/// second transient instead. The states are checked against the exact solution of a forced
/// linear oscillator.
#[test]
fn the_transient_end_rule_hands_over_the_transients_end_before_the_record() {
    let settings = AnalysisSettings {
        handover: HandoverRule::TransientEnd,
        ..Default::default()
    };
    let once = handed_once;

    // Period 1: provisional at the transient's end, confirmed after the record, before the
    // Lyapunov run (λ from the Benettin run: `OrbitCheck::Verify`).
    let (m, benettin) = period_one(&settings);
    let (r, handed, provisional, at, total) = analyse_handing_over(&m, &benettin, &[0.0; 14]);
    assert_eq!((r.regime, r.period), (Regime::Periodic, Some(1)));
    once(&r, &handed, "period 1");
    assert_eq!(provisional.len(), 1);
    let (early, early_at) = (&provisional[0].0, provisional[0].1);
    assert_eq!(
        Some(bits(early)),
        r.handover.as_deref().map(bits),
        "confirmed"
    );
    // On the period-1 orbit: the record's end is the same section point, to the tolerance.
    let handed_state = r.handover.as_deref().unwrap();
    for (h, f) in handed_state.iter().zip(&r.final_state) {
        assert!((h - f).abs() <= 1e-6 * (1.0 + f.abs()), "{h} against {f}");
    }
    eprintln!("period 1: provisional after {early_at}, final after {at} of {total} evaluations");
    assert!(
        early_at < at,
        "the record comes after the provisional hand-over"
    );
    // The record and the Lyapunov run (336 periods of the fused tangent system) come after:
    // over a third of the point's evaluations from this long transient.
    assert!(
        total - at > total / 3,
        "handed over after {at} of {total} evaluations"
    );
    // With λ from the orbit's multipliers (the default) the hand-overs come at the same
    // evaluations, and only the record and the orbit's refinement follow them.
    let (r2, handed2, provisional2, at2, _) = from_the_orbit(&m, &settings, (at, total));
    once(&r2, &handed2, "period 1, λ from the orbit");
    assert_eq!(
        (provisional2[0].1, at2),
        (early_at, at),
        "the same hand-overs"
    );

    // Chaos (Duffing γ = 0.5): provisional at the transient's end, confirmed once λ > 0; the
    // record goes on from it, so the final state is elsewhere.
    let (r, handed, provisional, _, total) = duffing_chaos(&settings);
    once(&r, &handed, "chaos");
    assert!(provisional[0].1 < total);
    assert_eq!(
        Some(bits(&provisional[0].0)),
        handed[0].as_deref().map(bits)
    );
    assert_ne!(bits(&provisional[0].0), bits(&r.final_state));

    // The retry (ζ = 0.002 contracts without repeating): the second transient's end, not the
    // provisional first one; both where the exact solution is at their times.
    let osc = LinearOscillator {
        zeta: 0.002,
        omega0: 1.0,
        force: 0.5,
        omega: 1.3,
    };
    let m = Counting::new(osc);
    let budget = AnalysisSettings {
        max_transient_periods: 256,
        ..settings
    };
    let (r, handed, provisional, _, _) = analyse_handing_over(&m, &budget, &[1.0, 0.0]);
    assert!(r.transient_periods > budget.transient_block * 2 + budget.record_periods);
    once(&r, &handed, "retry");
    assert_eq!(provisional.len(), 1);
    let last = r.handover.clone().unwrap();
    assert_ne!(bits(&provisional[0].0), bits(&last), "revoked");
    let period = r.section_period;
    let near = |y: &[f64], t: f64| {
        let exact = linear_oscillator_exact(&osc, t);
        y.iter().zip(exact).all(|(a, b)| (a - b).abs() < 1e-6)
    };
    let t_handed = f64::from(r.transient_periods) * period;
    let t_end = f64::from(r.transient_periods + budget.record_periods) * period;
    assert!(near(&last, t_handed), "{last:?} at t = {t_handed}");
    assert!(
        near(&r.final_state, t_end),
        "{:?} at t = {t_end}",
        r.final_state
    );
    // The free response is still there: the two are told apart.
    assert!(!near(&last, t_end) && !near(&r.final_state, t_handed));
    // The first transient's end is the exact state after some whole number of blocks.
    let first_ok = (2..=budget.max_transient_periods / budget.transient_block).any(|k| {
        near(
            &provisional[0].0,
            f64::from(k * budget.transient_block) * period,
        )
    });
    assert!(first_ok, "{:?}", provisional[0].0);

    // Unbounded: nothing to hand over.
    let m = Counting::new(LinearOscillator::free(-0.05, 1.0));
    let (r, handed, provisional, _, _) = analyse_handing_over(&m, &settings, &[1.0, 0.0]);
    assert_eq!(r.regime, Regime::Unbounded);
    once(&r, &handed, "unbounded");
    assert_eq!(handed[0], None);
    assert!(provisional.is_empty());
}
