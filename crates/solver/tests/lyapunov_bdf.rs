//! The Lyapunov computation under BDF: the history-preserving renormalisation
//! (`Stepper::transform_tail`) and the variational Jacobian, each against an independent
//! reference: an exact floating-point identity (power-of-two scaling), the matrix exponential
//! of a linear system, published Lyapunov spectra (Sprott), the eigenvalues of a linear
//! oscillator, the divergence identity Σλ = ⟨tr J⟩, and DOP853 on the stiff gear preset.
//!
//! `cargo test --release -p gearsweep-solver --test lyapunov_bdf -- --nocapture` prints the
//! measured numbers.

use gearsweep_solver::integrate::bdf::Bdf;
use gearsweep_solver::integrate::{DenseOutput, Method, Settings, Stepper, StopReason};
use gearsweep_solver::lyapunov::{lyapunov_spectrum, Lyapunov, LyapunovSettings};
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::reference::{DampedRotation, LinearOscillator, Lorenz};
use gearsweep_solver::model::Model;

fn bdf_settings(rtol: f64, atol: f64) -> Settings {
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

/// A stiff cooperative system with its tangent vector, `y = (x₁, x₂, v₁, v₂)`:
/// `x₁' = −x₁ + x₂`, `x₂' = −1000 (x₂ − x₁²)`, `v' = J(x) v`. From positive data every component
/// stays positive (the Jacobian is Metzler for `x₁ > 0`), so a purely relative error weight
/// (`atol = 0`) is well defined throughout. The Jacobian given to the integrator is the block
/// diagonal `diag(J, J)`, as the Lyapunov wrapper's.
struct StiffTangent;

impl StiffTangent {
    fn j(x1: f64) -> [f64; 4] {
        [-1.0, 1.0, 2000.0 * x1, -1000.0]
    }
}

impl Model for StiffTangent {
    fn dim(&self) -> usize {
        4
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        let j = Self::j(y[0]);
        d[0] = -y[0] + y[1];
        d[1] = -1000.0 * (y[1] - y[0] * y[0]);
        d[2] = j[0] * y[2] + j[1] * y[3];
        d[3] = j[2] * y[2] + j[3] * y[3];
    }
    fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) -> bool {
        let j = Self::j(y[0]);
        jac.fill(0.0);
        for b in 0..2 {
            jac[(2 * b) * 4 + 2 * b] = j[0];
            jac[(2 * b) * 4 + 2 * b + 1] = j[1];
            jac[(2 * b + 1) * 4 + 2 * b] = j[2];
            jac[(2 * b + 1) * 4 + 2 * b + 1] = j[3];
        }
        true
    }
}

/// Exact identity. With `atol = 0` every error weight is relative, and scaling the tangent
/// block by a power of two commutes with every floating-point operation of the method (the
/// tangent equation is linear, the Jacobian block diagonal), so a run from `(x₀, 2ᵐ v₀)` is
/// bit for bit `2ᵐ` times the run from `(x₀, v₀)`. Hence: run A to `t₁`, `transform_tail` by
/// `2ᵐ` (history included), continue to `t₂`; run B from `(x₀, 2ᵐ v₀)` straight to `t₂` (in
/// the same two calls). The two must agree bit for bit, step counts included, and A must keep
/// its order and step proposal through the transform. A `set_state` restart instead costs
/// extra steps after `t₁`.
#[test]
fn transform_tail_continues_bit_for_bit_as_the_run_from_the_transformed_state() {
    let model = StiffTangent;
    let settings = bdf_settings(1e-8, 0.0);
    let y0 = [1.0, 0.5, 1.0, 0.25];
    let scale = 2f64.powi(-20);
    let (t1, t2) = (3.0, 6.0);

    let mut a = Bdf::new(&settings, 4, 0);
    a.reset(0.0, &y0);
    assert_eq!(
        a.advance_to(&model, t1, &mut no_observer()),
        StopReason::Reached
    );
    let (order, proposal) = (a.order(), a.step_proposal());
    assert!(
        order > 1,
        "the test needs a run past its start: order {order}"
    );
    let mut y = a.y().to_vec();
    y[2] *= scale;
    y[3] *= scale;
    a.transform_tail(&y, 2, &mut |w: &mut [f64]| {
        w.iter_mut().for_each(|v| *v *= scale)
    });
    assert_eq!(a.order(), order, "transform_tail restarted the order");
    assert_eq!(
        a.step_proposal(),
        proposal,
        "transform_tail changed the step"
    );
    assert_eq!(a.y(), &y[..]);
    assert_eq!(
        a.advance_to(&model, t2, &mut no_observer()),
        StopReason::Reached
    );
    let steps_after = a.stats();

    let mut b = Bdf::new(&settings, 4, 0);
    let mut yb = y0;
    yb[2] *= scale;
    yb[3] *= scale;
    b.reset(0.0, &yb);
    assert_eq!(
        b.advance_to(&model, t1, &mut no_observer()),
        StopReason::Reached
    );
    let mut b_from_t1 = b.stats();
    assert_eq!(
        b.advance_to(&model, t2, &mut no_observer()),
        StopReason::Reached
    );
    let b_total = b.stats();
    b_from_t1.accepted = b_total.accepted - b_from_t1.accepted;
    b_from_t1.rejected = b_total.rejected - b_from_t1.rejected;
    assert_eq!(a.y(), b.y(), "not bit for bit");
    assert_eq!(
        (steps_after.accepted, steps_after.rejected),
        (b_from_t1.accepted, b_from_t1.rejected)
    );

    // The restart it replaces.
    let mut c = Bdf::new(&settings, 4, 0);
    c.reset(0.0, &y0);
    c.advance_to(&model, t1, &mut no_observer());
    c.set_state(&y);
    assert_eq!(c.order(), 1);
    assert_eq!(
        c.advance_to(&model, t2, &mut no_observer()),
        StopReason::Reached
    );
    eprintln!(
        "t ∈ [{t1}, {t2}] after the transform: {} accepted + {} rejected steps (run from the \
         transformed state: the same); after a set_state restart {} + {}",
        steps_after.accepted,
        steps_after.rejected,
        c.stats().accepted,
        c.stats().rejected
    );
    assert!(c.stats().accepted > steps_after.accepted);
    let rel = (c.y()[2] - a.y()[2]).abs() / a.y()[2];
    assert!(rel < 1e-5, "restart and transform disagree by {rel:e}");
}

/// A general (mixing) `V ← V R⁻¹` mid-run, with the usual mixed tolerances, against the
/// matrix exponential: the continued tangents are `e^{A t₂} V₀ R⁻¹` to the tolerance, with no
/// restart (order kept, the steps after the transform as many as without it, within a few).
#[test]
fn a_mixing_renormalisation_mid_run_follows_the_matrix_exponential() {
    let model = DampedRotation {
        a: 0.2,
        w: 1.5,
        copies: 3,
    };
    let settings = bdf_settings(1e-9, 1e-9);
    let y0 = [1.0, 0.0, 1.0, 0.0, 0.3, 0.8];
    // V R⁻¹ with R = [[2, 0.7], [0, 0.5]]: x₁ = v₁/2, x₂ = (v₂ − 0.7 x₁)/0.5.
    let (r11, r12, r22) = (2.0, 0.7, 0.5);
    let mut map = |w: &mut [f64]| {
        w[0] /= r11;
        w[1] /= r11;
        w[2] = (w[2] - r12 * w[0]) / r22;
        w[3] = (w[3] - r12 * w[1]) / r22;
    };
    let (t1, t2) = (5.0, 12.0);

    // The run from the transformed initial tangents (what the transform should reproduce; its
    // error weights after t₁ are those of the transformed run), and a set_state restart.
    let mut y0_mapped = y0;
    map(&mut y0_mapped[2..]);
    let mut fresh = Bdf::new(&settings, 6, 0);
    fresh.reset(0.0, &y0_mapped);
    fresh.advance_to(&model, t1, &mut no_observer());
    let fresh_before = fresh.stats().accepted;
    fresh.advance_to(&model, t2, &mut no_observer());
    let fresh_after = fresh.stats().accepted - fresh_before;
    let mut restarted = Bdf::new(&settings, 6, 0);
    restarted.reset(0.0, &y0);
    restarted.advance_to(&model, t1, &mut no_observer());
    let mut y_restart = restarted.y().to_vec();
    map(&mut y_restart[2..]);
    restarted.set_state(&y_restart);
    restarted.advance_to(&model, t2, &mut no_observer());
    let restart_after = restarted.stats().accepted;

    let mut bdf = Bdf::new(&settings, 6, 0);
    bdf.reset(0.0, &y0);
    assert_eq!(
        bdf.advance_to(&model, t1, &mut no_observer()),
        StopReason::Reached
    );
    let order = bdf.order();
    let mut y = bdf.y().to_vec();
    map(&mut y[2..]);
    bdf.transform_tail(&y, 2, &mut map);
    assert_eq!(bdf.order(), order);
    assert_eq!(
        bdf.advance_to(&model, t2, &mut no_observer()),
        StopReason::Reached
    );
    let after = bdf.stats().accepted;
    let restart_err = restarted
        .y()
        .iter()
        .zip(bdf.y())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);

    // Exact: columns of e^{A t₂} V₀ R⁻¹.
    let v1 = model.exact(t2, [y0[2] / r11, y0[3] / r11]);
    let v2 = model.exact(
        t2,
        [
            (y0[4] - r12 * y0[2] / r11) / r22,
            (y0[5] - r12 * y0[3] / r11) / r22,
        ],
    );
    let x = model.exact(t2, [y0[0], y0[1]]);
    let exact = [x[0], x[1], v1[0], v1[1], v2[0], v2[1]];
    let err = bdf
        .y()
        .iter()
        .zip(&exact)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "mixing transform at τ = {t1}: error at {t2} {err:.2e}; steps after it {after} (run \
         from the transformed data {fresh_after}, set_state restart {restart_after})"
    );
    assert!(err < 1e-7, "{err:e}");
    assert!(restart_err < 1e-7, "{restart_err:e}");
    assert!(
        after.abs_diff(fresh_after) * 50 <= fresh_after,
        "{after} steps after the transform vs {fresh_after} from the transformed data"
    );
    assert!(after < restart_after, "{after} vs restart {restart_after}");
}

/// Lorenz σ = 10, ρ = 28, β = 8/3 under BDF: spectrum (0.9056, 0, −14.5723) per unit time
/// (J. C. Sprott, *Chaos and Time-Series Analysis*, Oxford University Press, 2003, appendix A,
/// as in `tests/analysis.rs`); the sum equals the constant divergence −(σ + 1 + β). And it
/// agrees with DOP853 on the same settings.
#[test]
fn lorenz_spectrum_under_bdf_matches_sprott_and_dop853() {
    let m = Lorenz::classic();
    let settings = LyapunovSettings {
        exponents: 3,
        interval: Some(0.5),
        settle_intervals: 100,
        blocks: 10,
        intervals_per_block: 100,
        ..Default::default()
    };
    let t = std::time::Instant::now();
    let bdf = lyapunov_spectrum(
        &m,
        &bdf_settings(1e-10, 1e-10),
        &settings,
        0.0,
        &[1.0, 1.0, 1.0],
    )
    .unwrap();
    let bdf_time = t.elapsed();
    let dop =
        lyapunov_spectrum(&m, &Settings::default(), &settings, 0.0, &[1.0, 1.0, 1.0]).unwrap();
    eprintln!(
        "lorenz BDF: {:?} ± {:?} in {bdf_time:?}, {:?}\n       DOP853: {:?} ± {:?}",
        bdf.exponents, bdf.errors, bdf.stats, dop.exponents, dop.errors
    );
    let l = &bdf.exponents;
    assert!((l[0] - 0.9056).abs() < 0.05 * 0.9056, "λ1 = {}", l[0]);
    assert!(l[1].abs() < 0.02, "λ2 = {}", l[1]);
    assert!((l[2] + 14.5723).abs() < 0.01 * 14.5723, "λ3 = {}", l[2]);
    for e in 0..3 {
        let band = 4.0 * bdf.errors[e].hypot(dop.errors[e]);
        assert!(
            (bdf.exponents[e] - dop.exponents[e]).abs() < band,
            "λ{} BDF {} vs DOP853 {} (band {band})",
            e + 1,
            bdf.exponents[e],
            dop.exponents[e]
        );
    }
    let divergence = -(m.sigma + 1.0 + m.beta);
    assert!(
        (bdf.sum() - divergence).abs() < 1e-6 * divergence.abs(),
        "sum {} vs {divergence}",
        bdf.sum()
    );
}

/// x'' + 2ζω₀x' + ω₀²x = 0 under BDF: both exponents are the real parts of the eigenvalues
/// −ζω₀ ± ω₀√(ζ² − 1), their sum the trace −2ζω₀ (as in `tests/analysis.rs` for DOP853). The
/// overdamped case ζ = 50 is stiff (eigenvalues ≈ −0.01 and −100).
#[test]
fn linear_oscillator_exponents_under_bdf_are_the_eigenvalue_real_parts() {
    // The interval must keep e^{(λ₂ − λ₁)Δ} well above the tolerance, or the second column of
    // V is lost in the integration error of the first direction: Δ = 0.05 for ζ = 50.
    for (zeta, omega0, interval) in [(0.1, 2.0, 1.0), (2.0, 1.0, 1.0), (50.0, 1.0, 0.05)] {
        let m = LinearOscillator::free(zeta, omega0);
        let settings = LyapunovSettings {
            exponents: 2,
            interval: Some(interval),
            ..Default::default()
        };
        let est = lyapunov_spectrum(&m, &bdf_settings(1e-10, 1e-10), &settings, 0.0, &[1.0, 0.0])
            .unwrap();
        let exact = m.exponents();
        eprintln!(
            "ζ = {zeta}: {:?} ± {:?}, exact {exact:?}, {:?}",
            est.exponents, est.errors, est.stats
        );
        for (got, want) in est.exponents.iter().zip(exact) {
            // The finite-time estimate of the underdamped case carries a bounded oscillating
            // factor, O(ln(cond)/T), T = 336 (the bound of the DOP853 test).
            assert!(
                (got - want).abs() < 5e-3 * (1.0 + want.abs()),
                "ζ = {zeta}: {got} vs {want}"
            );
        }
        let trace = -2.0 * zeta * omega0;
        assert!(
            (est.sum() - trace).abs() < 1e-6 * trace.abs(),
            "sum {} vs {trace}",
            est.sum()
        );
    }
}

/// The paper-stiff point (ω_h = 1.5, tol 1e-8): BDF's largest exponent agrees with DOP853's
/// within their error estimates, and renormalising every period costs BDF about as many steps
/// as renormalising every other period over the same span: measured 119.0 vs 117.9 steps per
/// period, where the former restart per renormalisation (`set_state`) gave 134.2 vs 125.5
/// (+7 %, ≈ 15 steps per restart). Longer intervals are no fair comparison: the decaying
/// tangent then weighs less in the error control.
#[test]
fn paper_stiff_lyapunov_under_bdf_matches_dop853_without_restarts() {
    let mut params = BevelParams::preset("paper-stiff").unwrap();
    params.omega_h = 1.5;
    let m = BevelGear::new(&params).unwrap();
    let period = m.forcing_period().unwrap();
    let tol = 1e-8;
    let dop_settings = Settings {
        rtol: tol,
        atol: tol,
        ..Settings::default()
    };
    // Onto the attractor first (the periodic orbit), with DOP853.
    let mut stepper = gearsweep_solver::integrate::AnyStepper::new(&dop_settings, m.dim(), 0);
    stepper.reset(0.0, &vec![0.0; m.dim()]);
    assert_eq!(
        stepper.advance_to(&m, 128.0 * period, &mut no_observer()),
        StopReason::Reached
    );
    let y0 = stepper.y().to_vec();
    let t0 = stepper.t();

    let every_period = LyapunovSettings::default();
    let periods =
        every_period.settle_intervals + every_period.blocks * every_period.intervals_per_block;
    let every_other = LyapunovSettings {
        interval: Some(2.0 * period),
        settle_intervals: every_period.settle_intervals / 2,
        intervals_per_block: every_period.intervals_per_block / 2,
        ..every_period
    };
    let run = |settings: &LyapunovSettings, method: Method| {
        let s = Settings {
            method,
            ..dop_settings
        };
        let mut l = Lyapunov::new(settings, &s, m.dim(), m.n_events()).unwrap();
        let t = std::time::Instant::now();
        l.run(&m, t0, &y0).unwrap();
        (l.exponents()[0], l.errors()[0], l.stats(), t.elapsed())
    };
    let bdf = Method::Bdf { max_order: 5 };
    let (l_bdf, e_bdf, s_bdf, t_bdf) = run(&every_period, bdf);
    let (l_dop, e_dop, s_dop, t_dop) = run(&every_period, Method::Dop853);
    let (l_other, _, s_other, _) = run(&every_other, bdf);
    let per_period = |s: gearsweep_solver::integrate::Stats| s.accepted as f64 / periods as f64;
    eprintln!(
        "paper-stiff λ: BDF {l_bdf:.6} ± {e_bdf:.1e} ({:.1} steps/period, {s_bdf:?}, {t_bdf:?}), \
         DOP853 {l_dop:.6} ± {e_dop:.1e} ({:.1} steps/period, {t_dop:?}); BDF renormalising \
         every other period: {:.1} steps/period, λ {l_other:.6}",
        per_period(s_bdf),
        per_period(s_dop),
        per_period(s_other),
    );
    assert!(
        (l_bdf - l_dop).abs() < 3.0 * e_bdf.hypot(e_dop),
        "BDF {l_bdf} vs DOP853 {l_dop}"
    );
    assert!(l_bdf < 0.0 && l_dop < 0.0, "a stable periodic orbit");
    assert!(
        per_period(s_bdf) < 1.03 * per_period(s_other),
        "renormalising every period {} vs every other {} steps per period",
        per_period(s_bdf),
        per_period(s_other)
    );
}
