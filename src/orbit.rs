//! `gearsweep orbit`: a periodic orbit of one operating point, refined by shooting, with its
//! Floquet multipliers.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use gearsweep_solver::classify::{AnalysisSettings, Analyzer};
use gearsweep_solver::integrate::{AnyStepper, Stepper};
use gearsweep_solver::model::bevel::{BevelGear, DIM, STATE_NAMES, VN, XN};
use gearsweep_solver::model::Model;
use gearsweep_solver::orbit::{Orbit, OrbitSettings, Shooting, MAX_PERIOD};
use gearsweep_solver::report::Regime;
use serde_json::{json, Value};

use crate::cli::OrbitArgs;
use crate::point::{finite, parameters};

/// Where the start of the refinement came from.
struct Guess {
    state: Vec<f64>,
    period: usize,
    from: String,
}

pub fn run(a: &OrbitArgs) -> Result<ExitCode> {
    if a.period == Some(0) {
        bail!("--period 0: the period is a whole number of forcing periods in 1..={MAX_PERIOD}");
    }
    if let Some(p) = a.period.filter(|&p| p > MAX_PERIOD) {
        bail!("--period {p}: at most {MAX_PERIOD} forcing periods");
    }
    let params = parameters(&a.preset, &a.set, Some(a.omega))?;
    let gear = BevelGear::new(&params).context("invalid model parameters")?;
    for w in gear.warnings() {
        eprintln!("warning: {w}");
    }
    let mut settings = OrbitSettings::default();
    if let Some(t) = a.tol {
        if !(t.is_finite() && t > 0.0 && t < 1e-3) {
            bail!("--tol {t}: the integration tolerance must be in (0, 1e-3)");
        }
        settings.integrator.rtol = t;
        settings.integrator.atol = t;
    }

    let guess = match &a.guess {
        Some(path) => guess_from_file(path, a.period)?,
        None => guess_from_attractor(&gear, a.period)?,
    };
    let mut shooting = Shooting::new(&settings, DIM, gear.n_events())?;
    let orbit = shooting.refine_bevel(&gear, 0.0, &guess.state, guess.period)?;

    if let Some(path) = &a.plot {
        plot(path, &gear, &orbit, &settings, &a.preset)?;
    }
    if a.json {
        let v = json_orbit(&gear, &orbit, &a.preset, &guess.from);
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_summary(&gear, &orbit, &a.preset, &guess.from);
    }
    Ok(if orbit.converged() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The attractor the regular analysis finds from rest: its last Poincaré point, and its period
/// (or the one asked for, e.g. to look for an unstable orbit from a chaotic attractor).
fn guess_from_attractor(gear: &BevelGear, period: Option<usize>) -> Result<Guess> {
    let settings = AnalysisSettings::default();
    let integration = gearsweep_solver::integrate::Settings::default();
    let mut analyzer = Analyzer::new(&settings, &integration, DIM, gear.n_events())?;
    let r = analyzer.analyze_bevel(gear, &[0.0; DIM]);
    let n = r.poincare.len() / DIM;
    if n == 0 || !r.poincare.iter().all(|v| v.is_finite()) {
        bail!(
            "the response from rest is {} ({}): no Poincaré point to start from; give --guess FILE",
            r.regime.as_str(),
            r.note.as_deref().unwrap_or("no note")
        );
    }
    let state = r.poincare[(n - 1) * DIM..].to_vec();
    let p = match (period, r.regime, r.period) {
        (Some(p), _, _) => p,
        (None, Regime::Periodic, Some(p)) => p as usize,
        (None, regime, _) => bail!(
            "the attractor from rest is {}, not periodic: give --period P to look for a \
             period-P orbit from its last Poincaré point, or --guess FILE",
            regime.as_str()
        ),
    };
    Ok(Guess {
        state,
        period: p,
        from: format!(
            "the attractor from rest ({}{})",
            r.regime.as_str(),
            r.period
                .map(|p| format!(", period {p}"))
                .unwrap_or_default()
        ),
    })
}

/// A start state from a JSON file: the output of `orbit --json` (its first point and period),
/// of `point --json` (its last Poincaré point and period), or a bare array of the 14 state
/// components.
fn guess_from_file(path: &Path, period: Option<usize>) -> Result<Guess> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("--guess {}", path.display()))?;
    let v: Value = serde_json::from_str(&text)
        .with_context(|| format!("--guess {}: not JSON", path.display()))?;
    let bad = |what: &str| {
        anyhow::anyhow!(
            "--guess {}: {what}; expected the output of `orbit --json` or `point --json`, or an \
             array of {DIM} numbers (the state {})",
            path.display(),
            STATE_NAMES.join(", ")
        )
    };
    let state_of = |s: &Value| -> Result<Vec<f64>> {
        let arr = s.as_array().ok_or_else(|| bad("a state is not an array"))?;
        let x: Option<Vec<f64>> = arr.iter().map(Value::as_f64).collect();
        match x {
            Some(x) if x.len() == DIM && x.iter().all(|v| v.is_finite()) => Ok(x),
            _ => Err(bad(&format!("a state must be {DIM} finite numbers"))),
        }
    };
    let file_period = v["period"].as_u64().map(|p| p as usize);
    let state = if v.is_array() {
        state_of(&v)?
    } else if let Some(points) = v["points"].as_array() {
        state_of(points.first().ok_or_else(|| bad("`points` is empty"))?)?
    } else if let Some(points) = v["poincare"].as_array() {
        state_of(points.last().ok_or_else(|| bad("`poincare` is empty"))?)?
    } else {
        return Err(bad("no `points`, no `poincare`"));
    };
    Ok(Guess {
        state,
        period: period.or(file_period).unwrap_or(1),
        from: format!("{}", path.display()),
    })
}

/// x_n and ẋ_n along the orbit, `spp` samples per forcing period, from its first point, with
/// the integrator the orbit was refined with.
fn phase_curve(
    gear: &BevelGear,
    orbit: &Orbit,
    settings: &OrbitSettings,
    spp: usize,
) -> Vec<(f64, f64)> {
    let t = orbit.forcing_period;
    let mut st = AnyStepper::new(&settings.integrator, DIM, gear.n_events());
    st.reset(orbit.t0, orbit.point(0));
    let mut out = vec![(orbit.point(0)[XN], orbit.point(0)[VN])];
    let n = spp * orbit.period;
    let Ok(mut strobe) = gearsweep_solver::section::Strobe::new(orbit.t0, t / spp as f64) else {
        return out;
    };
    let mut pts = Vec::new();
    strobe.run_bevel(&mut st, gear, n, &mut pts, None);
    out.extend(pts.chunks_exact(DIM).map(|y| (y[XN], y[VN])));
    out
}

fn plot(
    path: &Path,
    gear: &BevelGear,
    orbit: &Orbit,
    settings: &OrbitSettings,
    preset: &str,
) -> Result<()> {
    use gearsweep_sweep::plot::{write_floquet_figure, FloquetFigure};
    let caption = format!(
        "{preset} preset, ω_h = {:.4}: period-{} orbit, {}",
        gear.params().omega_h,
        orbit.period,
        stability_word(orbit)
    );
    let section = (0..orbit.period)
        .map(|k| (orbit.point(k)[XN], orbit.point(k)[VN]))
        .collect();
    let fig = FloquetFigure::new(
        &caption,
        orbit.multipliers.clone(),
        phase_curve(gear, orbit, settings, 200),
        section,
        orbit.period,
    );
    write_floquet_figure(&fig, path).with_context(|| format!("--plot {}", path.display()))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

fn stability_word(o: &Orbit) -> String {
    match (o.converged(), o.stable(), o.instability()) {
        (false, _, _) => format!("not converged ({})", o.status.name()),
        (true, true, _) => "stable".into(),
        (true, false, Some(k)) => format!("unstable ({} side)", k.name()),
        (true, false, None) => "on the unit circle".into(),
    }
}

fn json_orbit(gear: &BevelGear, o: &Orbit, preset: &str, from: &str) -> Value {
    let status_note = match &o.status {
        gearsweep_solver::orbit::OrbitStatus::Integration(m) => Some(m.clone()),
        _ => None,
    };
    json!({
        "omega_h": gear.params().omega_h,
        "preset": preset,
        "period": o.period,
        "converged": o.converged(),
        "status": o.status.name(),
        "note": status_note,
        "residual": finite(o.residual),
        "iterations": o.iterations,
        "multipliers": o.multipliers.iter().map(|&(re, im)| json!([re, im])).collect::<Vec<_>>(),
        "max_multiplier": finite(o.max_multiplier()),
        "stable": o.stable(),
        "instability": o.instability().map(|k| k.name()),
        "forcing_period": o.forcing_period,
        "t0": o.t0,
        "state_names": STATE_NAMES,
        "points": (0..o.period).map(|k| o.point(k).to_vec()).collect::<Vec<_>>(),
        "guess": from,
        "steps": o.stats.accepted + o.stats.rejected,
        "rhs_evals": o.stats.rhs_evals,
    })
}

fn print_summary(gear: &BevelGear, o: &Orbit, preset: &str, from: &str) {
    println!(
        "{preset} preset, ω_h = {}: period-{} orbit from {from}",
        gear.params().omega_h,
        o.period
    );
    println!(
        "  {}: residual {:.2e} after {} Newton iterations ({} steps)",
        o.status.name(),
        o.residual,
        o.iterations,
        o.stats.accepted + o.stats.rejected
    );
    if let gearsweep_solver::orbit::OrbitStatus::Integration(m) = &o.status {
        println!("  {m}");
    }
    println!(
        "  {}; max |μ| = {:.6}",
        stability_word(o),
        o.max_multiplier()
    );
    println!("  Floquet multipliers (|μ|, arg μ / π):");
    for &(re, im) in &o.multipliers {
        println!(
            "    {:>12.8} {:+.8}i   |μ| = {:.8}  arg/π = {:+.5}",
            re,
            im,
            re.hypot(im),
            im.atan2(re) / std::f64::consts::PI
        );
    }
    println!("  points at τ = kT (x_n, ẋ_n):");
    for k in 0..o.period {
        let y = o.point(k);
        println!("    k = {k}: {:.10} {:+.10}", y[XN], y[VN]);
    }
}
