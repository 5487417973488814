//! `gearsweep orbit`: a periodic orbit of one operating point, refined by shooting, with its
//! Floquet multipliers, for any model family (`--family`; the bevel pair by default).

use std::path::Path;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use gearsweep_solver::classify::{AnalysisSettings, Analyzer};
use gearsweep_solver::integrate::{AnyStepper, Stepper};
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::model::family::{Built, BEVEL};
use gearsweep_solver::orbit::{Orbit, OrbitSettings, Shooting, MAX_PERIOD};
use gearsweep_solver::report::Regime;
use serde_json::{json, Value};

use crate::cli::OrbitArgs;
use crate::point::{family_params, finite, parameters, params_json};

/// The model of the point, with what the output says about it.
struct Point {
    built: Built,
    family: String,
    preset: String,
    state_names: Vec<String>,
    /// The bevel pair's ω_h (its JSON and summary keep their `omega_h`).
    omega_h: Option<f64>,
    /// Other families: their parameters, for the JSON, and the frequency for the summary.
    parameters: Option<Value>,
    frequency: Option<(String, f64)>,
}

impl Point {
    fn dim(&self) -> usize {
        self.built.model().dim()
    }

    /// "paper preset, ω_h = 1.5" or "duffing (two-well preset), omega = 1.2".
    fn describe(&self) -> String {
        match (self.omega_h, &self.frequency) {
            (Some(w), _) => format!("{} preset, ω_h = {w}", self.preset),
            (None, Some((name, w))) => {
                format!("{} ({} preset), {name} = {w}", self.family, self.preset)
            }
            (None, None) => format!("{} ({} preset)", self.family, self.preset),
        }
    }

    /// The phase plane drawn and printed: the mesh displacement and its velocity where the
    /// model has a mesh, else its first two state components.
    fn phase(&self) -> (usize, usize) {
        match self.built.model().mesh() {
            Some(m) => (m.displacement, m.velocity),
            None => (0, 1.min(self.dim().saturating_sub(1))),
        }
    }
}

fn point_of(a: &OrbitArgs) -> Result<Point> {
    if a.family == BEVEL {
        let preset = a.preset.clone().unwrap_or_else(|| "paper".into());
        let params = parameters(&preset, &a.set, Some(a.omega))?;
        let gear = BevelGear::new(&params).context("invalid model parameters")?;
        for w in gear.warnings() {
            eprintln!("warning: {w}");
        }
        return Ok(Point {
            omega_h: Some(gear.params().omega_h),
            built: Built::Bevel(gear),
            family: BEVEL.into(),
            preset,
            state_names: gearsweep_solver::model::bevel::STATE_NAMES
                .iter()
                .map(|s| s.to_string())
                .collect(),
            parameters: None,
            frequency: None,
        });
    }
    let (family, preset, params) =
        family_params(&a.family, a.preset.as_deref(), &a.set, Some(a.omega))?;
    let built = family
        .build(params.as_ref())
        .context("invalid model parameters")?;
    if built.model().forcing_period().is_none() {
        bail!(
            "family {}: the model is not periodically forced, so it has no stroboscopic map to              shoot on",
            family.name()
        );
    }
    let frequency = family
        .frequency()
        .and_then(|f| params.get(f).map(|v| (f.to_string(), v)));
    Ok(Point {
        built,
        family: family.name().to_string(),
        preset,
        state_names: family.state_names(),
        omega_h: None,
        parameters: Some(params_json(params.as_ref())),
        frequency,
    })
}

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
    let point = point_of(a)?;
    let mut settings = OrbitSettings::default();
    if let Some(t) = a.tol {
        if !(t.is_finite() && t > 0.0 && t < 1e-3) {
            bail!("--tol {t}: the integration tolerance must be in (0, 1e-3)");
        }
        settings.integrator.rtol = t;
        settings.integrator.atol = t;
    }

    let guess = match &a.guess {
        Some(path) => guess_from_file(path, a.period, &point.state_names)?,
        None => guess_from_attractor(&point.built, a.period)?,
    };
    let model = point.built.model();
    let mut shooting = Shooting::new(&settings, model.dim(), model.n_events())?;
    let orbit = shooting.refine_built(&point.built, 0.0, &guess.state, guess.period)?;

    if let Some(path) = &a.plot {
        plot(path, &point, &orbit, &settings)?;
    }
    if a.json {
        let v = json_orbit(&point, &orbit, &guess.from);
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_summary(&point, &orbit, &guess.from);
    }
    Ok(if orbit.converged() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The attractor the regular analysis finds from rest: its last Poincaré point, and its period
/// (or the one asked for, e.g. to look for an unstable orbit from a chaotic attractor).
fn guess_from_attractor(built: &Built, period: Option<usize>) -> Result<Guess> {
    let settings = AnalysisSettings::default();
    let integration = gearsweep_solver::integrate::Settings::default();
    let (dim, n_events) = (built.model().dim(), built.model().n_events());
    let mut analyzer = Analyzer::new(&settings, &integration, dim, n_events)?;
    let r = analyzer.analyze_built(built, &vec![0.0; dim]);
    let n = r.poincare.len() / dim;
    if n == 0 || !r.poincare.iter().all(|v| v.is_finite()) {
        bail!(
            "the response from rest is {} ({}): no Poincaré point to start from; give --guess FILE",
            r.regime.as_str(),
            r.note.as_deref().unwrap_or("no note")
        );
    }
    let state = r.poincare[(n - 1) * dim..].to_vec();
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
/// of `point --json` (its last Poincaré point and period), or a bare array of the state
/// components (`names`).
fn guess_from_file(path: &Path, period: Option<usize>, names: &[String]) -> Result<Guess> {
    let dim = names.len();
    let text =
        std::fs::read_to_string(path).with_context(|| format!("--guess {}", path.display()))?;
    let v: Value = serde_json::from_str(&text)
        .with_context(|| format!("--guess {}: not JSON", path.display()))?;
    let bad = |what: &str| {
        anyhow::anyhow!(
            "--guess {}: {what}; expected the output of `orbit --json` or `point --json`, or an \
             array of {dim} numbers (the state {})",
            path.display(),
            names.join(", ")
        )
    };
    let state_of = |s: &Value| -> Result<Vec<f64>> {
        let arr = s.as_array().ok_or_else(|| bad("a state is not an array"))?;
        let x: Option<Vec<f64>> = arr.iter().map(Value::as_f64).collect();
        match x {
            Some(x) if x.len() == dim && x.iter().all(|v| v.is_finite()) => Ok(x),
            _ => Err(bad(&format!("a state must be {dim} finite numbers"))),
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

/// The phase-plane components along the orbit, `spp` samples per forcing period, from its
/// first point, with the integrator the orbit was refined with.
fn phase_curve(
    point: &Point,
    orbit: &Orbit,
    settings: &OrbitSettings,
    spp: usize,
) -> Vec<(f64, f64)> {
    let (x, v) = point.phase();
    let model = point.built.model();
    let t = orbit.forcing_period;
    let mut st = AnyStepper::new(&settings.integrator, model.dim(), model.n_events());
    st.reset(orbit.t0, orbit.point(0));
    let mut out = vec![(orbit.point(0)[x], orbit.point(0)[v])];
    let n = spp * orbit.period;
    let Ok(mut strobe) = gearsweep_solver::section::Strobe::new(orbit.t0, t / spp as f64) else {
        return out;
    };
    let mut pts = Vec::new();
    strobe.run_built(&mut st, &point.built, n, &mut pts, None);
    out.extend(pts.chunks_exact(model.dim()).map(|y| (y[x], y[v])));
    out
}

fn plot(path: &Path, point: &Point, orbit: &Orbit, settings: &OrbitSettings) -> Result<()> {
    use gearsweep_sweep::plot::{write_floquet_figure, FloquetFigure};
    let caption = format!(
        "{}: period-{} orbit, {}",
        point.describe(),
        orbit.period,
        stability_word(orbit)
    );
    let (x, v) = point.phase();
    let section = (0..orbit.period)
        .map(|k| (orbit.point(k)[x], orbit.point(k)[v]))
        .collect();
    let mut fig = FloquetFigure::new(
        &caption,
        orbit.multipliers.clone(),
        phase_curve(point, orbit, settings, 200),
        section,
        orbit.period,
    );
    if point.omega_h.is_none() {
        fig = fig.with_axes(&point.state_names[x], &point.state_names[v]);
    }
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

fn json_orbit(point: &Point, o: &Orbit, from: &str) -> Value {
    let status_note = match &o.status {
        gearsweep_solver::orbit::OrbitStatus::Integration(m) => Some(m.clone()),
        _ => None,
    };
    let mut v = json!({
        "family": point.family,
        "preset": point.preset,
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
        "state_names": point.state_names,
        "points": (0..o.period).map(|k| o.point(k).to_vec()).collect::<Vec<_>>(),
        "guess": from,
        "steps": o.stats.accepted + o.stats.rejected,
        "rhs_evals": o.stats.rhs_evals,
    });
    if let Some(w) = point.omega_h {
        v["omega_h"] = json!(w);
    }
    if let Some(p) = &point.parameters {
        v["parameters"] = p.clone();
    }
    v
}

fn print_summary(point: &Point, o: &Orbit, from: &str) {
    println!(
        "{}: period-{} orbit from {from}",
        point.describe(),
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
    let (x, v) = point.phase();
    let names = if point.omega_h.is_some() {
        ("x_n".to_string(), "ẋ_n".to_string())
    } else {
        (point.state_names[x].clone(), point.state_names[v].clone())
    };
    println!("  points at τ = kT ({}, {}):", names.0, names.1);
    for k in 0..o.period {
        let y = o.point(k);
        println!("    k = {k}: {:.10} {:+.10}", y[x], y[v]);
    }
}
