//! The Rust side of `scripts/compare-peers.sh`: the same workload (N transient + M recorded
//! forcing periods of the `paper` preset from the zero state, stroboscopic points at τ_k = k·T)
//! integrated by
//!
//! - `gearsweep`: gearsweep's own DOP853 driven by its stroboscopic sampler (`Strobe`), which
//!   lands each step sequence exactly on τ_k;
//! - `ode_solvers`: the `ode_solvers` crate's `Dop853` with the same right-hand side
//!   (`BevelGear::rhs`), asked for its dense output every `dx = T`, with the step controller set to
//!   gearsweep's constants (safety 0.9, β = 0.04, factors 0.333..6) so both take comparable steps.
//!   ode_solvers 0.6.2 evaluates DOP853's 12th stage at `t` instead of `t + h` (its node table has
//!   `c_12 = 0`; upstream pull request srenevey/ode-solvers#42), which silently ruins the method
//!   for any non-autonomous system: on this model it takes ~1,600 times the steps. So the peer
//!   integrates the autonomous form (time appended as a 15th state component, `t' = 1`), the
//!   standard workaround a user would find; `--raw` runs the crate as-is on the 14-component form
//!   for the record (slow: seconds per point). It also ends 1e-6 past the last section time, since
//!   the crate extrapolates its last output when that output falls within 1e-9 of the end.
//!   On that form the tolerances are scaled by `sqrt(14/15)` (`--nominal-tolerance` turns this
//!   off): DOP853's error norm is the root mean square over the components, the time component's
//!   error estimate is zero, so over 15 components the same rtol/atol would judge each step by
//!   `sqrt(14/15)` times gearsweep's norm of the same 14 errors, a tolerance 3.5 % looser. With the
//!   scaled tolerances both controllers see the same error for the same step and choose the
//!   same step sequence (`--free-run` shows it),
//!
//! timed side by side in this one process (best of `--repeat` runs each, alternating). Prints
//! one JSON object per line: a `model` line (the parameters and the fitted backlash polynomial the
//! Python peer needs), then one line per (implementation, ω_h) with the time, counters and the M
//! recorded points.
//!
//! ```text
//! ode_solvers_peer --omega 1.5,1.96 --transient 200 --record 64 --rtol 1e-10 --atol 1e-10
//!                  [--repeat 3] [--only gearsweep|ode_solvers] [--no-points] [--raw] [--baseline]
//!                  [--nominal-tolerance] [--free-run]
//! ```
//! `--only gearsweep` is also what the instruction counts of `docs/performance.md` run;
//! `--baseline` makes gearsweep use its baseline x86-64 step loop instead of the AVX2 copy.
//! `--free-run` adds a `gearsweep_free` line: gearsweep's DOP853 over the whole interval in one
//! call, without landing on the section times (step counts only, no points; run once, after
//! the timed runs), the step sequence to hold against `ode_solvers`' (which reads its sections
//! from the dense output).

use std::fmt::Write as _;
use std::process::ExitCode;
use std::time::Instant;

use gearsweep_solver::integrate::{dop853::Dop853 as GsDop853, Settings, Stepper, StopReason};
use gearsweep_solver::model::bevel::{BevelGear, DIM};
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::Model;
use gearsweep_solver::section::Strobe;
use ode_solvers::dop853::Dop853 as OsDop853;
use ode_solvers::{OutputType, SVector, System};

type State = SVector<f64, DIM>;
/// The autonomous form: the state with the time appended.
type StateT = SVector<f64, { DIM + 1 }>;

/// `BevelGear::rhs` compiled for AVX2 + FMA, as gearsweep's step loops compile it. The model
/// uses fused multiply-adds (`mul_add`), which in this peer's default (baseline x86-64) build
/// would each be a library call: several times the cost, a handicap no user's own right-hand
/// side would have. So ode_solvers' loop is built as a user builds it and the model it calls
/// costs what it costs inside gearsweep (plus one call, as it cannot be inlined across the
/// target-feature boundary).
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rhs_fma(model: &BevelGear, t: f64, y: &[f64], dy: &mut [f64]) {
    model.rhs(t, y, dy)
}

/// The model's right-hand side through [`rhs_fma`] where the CPU has AVX2 and FMA.
#[inline(always)]
fn model_rhs(model: &BevelGear, wide: bool, t: f64, y: &[f64], dy: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if wide {
        // SAFETY: `wide` is set only when AVX2 and FMA were detected (`fma_available`).
        return unsafe { rhs_fma(model, t, y, dy) };
    }
    let _ = wide;
    model.rhs(t, y, dy)
}

fn fma_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The gear model seen through `ode_solvers`' trait: the very same `rhs` (and whether to call
/// its AVX2 + FMA copy).
struct Peer<'a>(&'a BevelGear, bool);

impl System<f64, State> for Peer<'_> {
    fn system(&self, t: f64, y: &State, dy: &mut State) {
        model_rhs(self.0, self.1, t, y.as_slice(), dy.as_mut_slice());
    }
}

/// The autonomous form `(y, t)' = (f(t, y), 1)`: the time the model sees comes from the state,
/// so a wrong stage node cannot reach it.
struct PeerAutonomous<'a>(&'a BevelGear, bool);

impl System<f64, StateT> for PeerAutonomous<'_> {
    fn system(&self, _t: f64, y: &StateT, dy: &mut StateT) {
        let (y, t) = y.as_slice().split_at(DIM);
        let (dy, dt) = dy.as_mut_slice().split_at_mut(DIM);
        model_rhs(self.0, self.1, t[0], y, dy);
        dt[0] = 1.0;
    }
}

struct Args {
    omegas: Vec<f64>,
    transient: usize,
    record: usize,
    rtol: f64,
    atol: f64,
    repeat: usize,
    only: Option<String>,
    points: bool,
    raw: bool,
    /// gearsweep's baseline x86-64 step loop instead of its AVX2 copy.
    baseline: bool,
    /// ode_solvers' autonomous form at the nominal rtol/atol instead of the matched ones.
    nominal: bool,
    /// Also gearsweep over the whole interval in one call (counts only).
    free_run: bool,
}

/// The factor on rtol and atol that gives `ode_solvers` on the autonomous form (`DIM + 1`
/// components) gearsweep's error norm on `DIM`: DOP853 judges a step by
/// `sqrt(Σ_i (e_i/sc_i)² / n)` (HNW I, eq. (4.11)), and the time component's error estimate is
/// zero (every estimator's weights sum to zero and `t' = 1`), so the sum is the same 14 terms
/// and only `n` differs. Scaling every `sc_i` by `sqrt(DIM/(DIM+1))` makes the two norms equal.
fn matched_tolerance_factor() -> f64 {
    (DIM as f64 / (DIM + 1) as f64).sqrt()
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        omegas: vec![1.5],
        transient: 200,
        record: 64,
        rtol: 1e-10,
        atol: 1e-10,
        repeat: 1,
        only: None,
        points: true,
        raw: false,
        baseline: false,
        nominal: false,
        free_run: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let switches = [
            "--no-points",
            "--raw",
            "--baseline",
            "--nominal-tolerance",
            "--free-run",
        ];
        if switches.contains(&flag.as_str()) {
            a.points &= flag != "--no-points";
            a.raw |= flag == "--raw";
            a.baseline |= flag == "--baseline";
            a.nominal |= flag == "--nominal-tolerance";
            a.free_run |= flag == "--free-run";
            continue;
        }
        let val = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        let num = |v: &str| v.parse::<f64>().map_err(|e| format!("{flag} {v}: {e}"));
        let int = |v: &str| v.parse::<usize>().map_err(|e| format!("{flag} {v}: {e}"));
        match flag.as_str() {
            "--omega" => a.omegas = val.split(',').map(num).collect::<Result<_, _>>()?,
            "--transient" => a.transient = int(&val)?,
            "--record" => a.record = int(&val)?,
            "--rtol" => a.rtol = num(&val)?,
            "--atol" => a.atol = num(&val)?,
            "--repeat" => a.repeat = int(&val)?.max(1),
            "--only" if val == "gearsweep" || val == "ode_solvers" => a.only = Some(val),
            _ => return Err(format!("unknown option {flag} {val}")),
        }
    }
    if a.record == 0 {
        return Err("--record must be at least 1".into());
    }
    Ok(a)
}

/// What one run of one implementation produced.
struct Run {
    seconds: f64,
    accepted: u64,
    rejected: u64,
    rhs_evals: u64,
    points: Vec<f64>,
    /// The factor applied to rtol and atol (1 but on ode_solvers' autonomous form).
    tol_factor: f64,
}

/// gearsweep's DOP853 from rest over the workload: landing on every section time τ_k through
/// `Strobe` (the timed run, as the analysis samples), or (`one_call`) over the whole interval in
/// one call, so the step sequence is the controller's alone (counts only, no points).
fn run_gearsweep(model: &BevelGear, a: &Args, one_call: bool) -> Result<Run, String> {
    let settings = Settings {
        rtol: a.rtol,
        atol: a.atol,
        ..Settings::default()
    };
    let period = model
        .forcing_period()
        .ok_or("model has no forcing period")?;
    let start = Instant::now();
    let mut st = GsDop853::new(&settings, DIM, model.n_events());
    st.set_wide_kernels(!a.baseline);
    st.reset(0.0, &[0.0; DIM]);
    let mut points = Vec::new();
    let reasons = if one_call {
        let t_end = (a.transient + a.record) as f64 * period;
        let r = st.advance_to(model, t_end, &mut |_| {});
        [r, r]
    } else {
        let mut strobe = Strobe::for_model(model, 0.0).map_err(|e| e.to_string())?;
        let mut transient = Vec::with_capacity(a.transient * DIM);
        points.reserve(a.record * DIM);
        [
            strobe.run(&mut st, model, a.transient, &mut transient, None),
            strobe.run(&mut st, model, a.record, &mut points, None),
        ]
    };
    let seconds = start.elapsed().as_secs_f64();
    if reasons.iter().any(|&r| r != StopReason::Reached) {
        let [s1, s2] = reasons;
        return Err(format!("gearsweep DOP853 stopped: {s1:?} / {s2:?}"));
    }
    let s = st.stats();
    Ok(Run {
        seconds,
        accepted: s.accepted,
        rejected: s.rejected,
        rhs_evals: s.rhs_evals,
        points,
        tol_factor: 1.0,
    })
}

/// The `ode_solvers` run: the autonomous form (at the matched tolerances unless `nominal`), or
/// (`raw`) the crate as-is.
fn run_ode_solvers(model: &BevelGear, a: &Args, raw: bool) -> Result<Run, String> {
    let tol_factor = if raw || a.nominal {
        1.0
    } else {
        matched_tolerance_factor()
    };
    let (rtol, atol) = (a.rtol * tol_factor, a.atol * tol_factor);
    let period = model
        .forcing_period()
        .ok_or("model has no forcing period")?;
    // Past the last section time by a hair: ode_solvers 0.6.2 extrapolates the current step's
    // interpolant to `x_end` as soon as the next output time is within 1e-9 of it (wrong values
    // at the last output); ending 1e-6 later keeps every output an interpolation.
    let t_end = (a.transient + a.record) as f64 * period + 1e-6;
    // Controller as gearsweep's: safety 0.9, β = 0.04, step ratio within [0.333, 6]; no step
    // budget and no stiffness test (neither stops gearsweep's integrator).
    macro_rules! solve {
        ($system:expr, $y0:expr) => {{
            let start = Instant::now();
            let mut solver = OsDop853::from_param(
                $system,
                0.0,
                t_end,
                period,
                $y0,
                rtol,
                atol,
                0.9,
                0.04,
                0.333,
                6.0,
                t_end,
                0.0,
                u32::MAX,
                u32::MAX,
                OutputType::Dense,
            );
            let stats = solver.integrate().map_err(|e| e.to_string())?;
            let seconds = start.elapsed().as_secs_f64();
            // Output at τ = 0, T, 2T, …: the recorded points are the last M.
            let ys = solver.y_out();
            let want = a.transient + a.record + 1;
            if ys.len() < want {
                return Err(format!(
                    "ode_solvers gave {} outputs, want {want}",
                    ys.len()
                ));
            }
            let mut points = Vec::with_capacity(a.record * DIM);
            for y in &ys[a.transient + 1..want] {
                points.extend_from_slice(&y.as_slice()[..DIM]);
            }
            Ok(Run {
                seconds,
                accepted: stats.accepted_steps as u64,
                rejected: stats.rejected_steps as u64,
                rhs_evals: stats.num_eval as u64,
                points,
                tol_factor,
            })
        }};
    }
    if raw {
        solve!(Peer(model, fma_available()), State::zeros())
    } else {
        solve!(PeerAutonomous(model, fma_available()), StateT::zeros())
    }
}

fn json_f64s(out: &mut String, v: &[f64]) {
    out.push('[');
    for (i, x) in v.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        // `{:?}` prints the shortest representation that round-trips.
        let _ = write!(out, "{x:?}");
    }
    out.push(']');
}

fn model_line(model: &BevelGear) -> String {
    let p = model.params();
    let mut s = String::from("{\"kind\":\"model\",\"preset\":\"paper\"");
    let _ = write!(
        s,
        ",\"zeta\":{:?},\"zeta_hp\":{:?},\"zeta_hg\":{:?},\"zeta_h\":{:?},\"k\":{:?},\
         \"k_hp\":{:?},\"k_hg\":{:?},\"c\":{:?},\"kappa\":{:?},\"phi\":{:?},\"epsilon\":{:?},\
         \"phi_e\":{:?},\"f_pm\":{:?},\"f_pv\":{:?},\"omega_f\":{:?},\"b\":{:?}",
        p.zeta,
        p.zeta_hp,
        p.zeta_hg,
        p.zeta_h,
        p.k,
        p.k_hp,
        p.k_hg,
        p.c,
        p.kappa,
        p.phi,
        p.epsilon,
        p.phi_e,
        p.f_pm,
        p.f_pv,
        p.omega_f,
        p.b
    );
    s.push_str(",\"poly\":");
    match model.polynomial() {
        Some(a) => json_f64s(&mut s, &a),
        None => s.push_str("null"),
    }
    s.push('}');
    s
}

fn main() -> ExitCode {
    let a = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("ode_solvers_peer: {e}");
            return ExitCode::from(2);
        }
    };
    let mut first = true;
    for &omega in &a.omegas {
        let mut params = BevelParams::paper();
        params.omega_h = omega;
        let model = match BevelGear::new(&params) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("ode_solvers_peer: ω_h = {omega}: {e}");
                return ExitCode::from(2);
            }
        };
        if first {
            println!("{}", model_line(&model));
            first = false;
        }
        let mut best: [Option<Run>; 4] = [None, None, None, None];
        let names = [
            "gearsweep",
            "ode_solvers",
            "ode_solvers_raw",
            "gearsweep_free",
        ];
        for _ in 0..a.repeat {
            // Alternate the two so drift of the shared machine hits both alike.
            for (i, name) in names.iter().enumerate() {
                let wanted = match a.only.as_deref() {
                    Some(o) => name.starts_with(o),
                    None => true,
                };
                // The one-call run is for its step counts, once after the timed runs: inside the
                // alternation it would warm gearsweep's next run (measured 3-10 % faster).
                if !wanted || (i == 2 && !a.raw) || i == 3 {
                    continue;
                }
                let r = match i {
                    0 => run_gearsweep(&model, &a, false),
                    _ => run_ode_solvers(&model, &a, i == 2),
                };
                match r {
                    Ok(r) => {
                        if best[i].as_ref().is_none_or(|b| r.seconds < b.seconds) {
                            best[i] = Some(r);
                        }
                    }
                    Err(e) => {
                        eprintln!("ode_solvers_peer: ω_h = {omega}, {name}: {e}");
                        return ExitCode::from(1);
                    }
                }
            }
        }
        if a.free_run && a.only.as_deref() != Some("ode_solvers") {
            match run_gearsweep(&model, &a, true) {
                Ok(r) => best[3] = Some(r),
                Err(e) => {
                    eprintln!("ode_solvers_peer: ω_h = {omega}, gearsweep_free: {e}");
                    return ExitCode::from(1);
                }
            }
        }
        for (name, r) in names.iter().zip(&best) {
            let Some(r) = r else { continue };
            let mut s = String::new();
            let _ = write!(
                s,
                "{{\"kind\":\"run\",\"impl\":\"{name}\",\"omega_h\":{omega:?},\"transient\":{},\
                 \"record\":{},\"rtol\":{:?},\"atol\":{:?},\"seconds\":{:?},\"accepted\":{},\
                 \"rejected\":{},\"rhs_evals\":{},\"tol_factor\":{:?},\"dim\":{DIM},\"points\":",
                a.transient,
                a.record,
                a.rtol,
                a.atol,
                r.seconds,
                r.accepted,
                r.rejected,
                r.rhs_evals,
                r.tol_factor
            );
            if a.points && !r.points.is_empty() {
                json_f64s(&mut s, &r.points);
            } else {
                s.push_str("null");
            }
            s.push('}');
            println!("{s}");
        }
    }
    ExitCode::SUCCESS
}
