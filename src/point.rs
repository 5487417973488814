//! `gearsweep point` and `gearsweep presets`: one operating point, simulated and classified.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::{anyhow, bail, Context, Result};
use gearsweep_solver::classify::{AnalysisSettings, Analyzer};
use gearsweep_solver::integrate::{AnyStepper, Method, Settings, Stepper};
use gearsweep_solver::model::bevel::{BevelGear, DIM, STATE_NAMES, VN, XN};
use gearsweep_solver::model::family::{BevelFamily, Built, Params, BEVEL};
use gearsweep_solver::model::params::{Backlash, BevelParams, NAMES};
use gearsweep_solver::model::{has_jacobian, Model};
use gearsweep_solver::report::PointReport;
use gearsweep_solver::section::{Strobe, TimeSeries};
use gearsweep_solver::spectrum::Spectrum;
use gearsweep_sweep::families::FamilyRef;
use serde_json::{json, Value};

use crate::cli::{IntegratorName, PointArgs, PresetsArgs};

/// Parameters from a preset, `--set name=value` overrides and ω_h.
pub fn parameters(preset: &str, sets: &[String], omega: Option<f64>) -> Result<BevelParams> {
    let mut p = BevelParams::preset(preset)?;
    apply_sets(&mut p, sets)?;
    if let Some(w) = omega {
        p.omega_h = w;
    }
    Ok(p)
}

/// Apply `--set name=value` overrides, in order.
fn apply_sets(p: &mut BevelParams, sets: &[String]) -> Result<()> {
    for s in sets {
        let (name, value) = s.split_once('=').ok_or_else(|| {
            anyhow!(
                "--set `{s}`: expected NAME=VALUE; valid names: {}",
                NAMES.join(", ")
            )
        })?;
        p.set(name.trim(), value.trim())
            .with_context(|| format!("--set {s}"))?;
    }
    Ok(())
}

/// Integrator settings from the command line.
pub fn integrator(name: IntegratorName, tol: Option<f64>, h: Option<f64>) -> Result<Settings> {
    let mut s = Settings::default();
    if let Some(t) = tol {
        if !(t.is_finite() && t > 0.0 && t < 1.0) {
            bail!("--tol {t}: must be in (0, 1)");
        }
        s.rtol = t;
        s.atol = t;
    }
    s.method = match name {
        IntegratorName::Dop853 => Method::Dop853,
        IntegratorName::Rk4 => {
            let h = h.unwrap_or(0.005);
            if !(h.is_finite() && h > 0.0) {
                bail!("--h {h}: the RK4 step must be positive");
            }
            Method::Rk4 { h }
        }
        IntegratorName::Bdf => Method::Bdf { max_order: 5 },
    };
    Ok(s)
}

/// Every parameter as JSON: numbers as numbers, the choices as words.
pub fn parameters_json(p: &BevelParams) -> Value {
    let mut map = serde_json::Map::new();
    for (name, text) in p.entries() {
        let v = match p.get(name) {
            Some(x) => json!(x),
            None => json!(text),
        };
        map.insert(name.to_string(), v);
    }
    Value::Object(map)
}

/// Samples per period of the re-simulated window: smooth phase-plane curves in the figure.
const WINDOW_SPP: usize = 128;
const COL_XN: usize = 0;
const COL_VN: usize = 1;

/// The recorded attractor re-simulated from the final state with a dense series (for the
/// figure and the fit-range share): the displacement, its velocity and the components
/// `extra` (the bevel pair's six supports), and the velocity's derivative.
struct Window {
    series: TimeSeries,
    /// Poincaré points, `dim` components each.
    poincare: Vec<f64>,
    dim: usize,
}

fn window(
    model: &Built,
    (x, v): (usize, usize),
    extra: &[usize],
    settings: &Settings,
    report: &PointReport,
    periods: usize,
) -> Result<Window> {
    let dim = model.dim();
    let comps: Vec<usize> = [x, v].iter().chain(extra).copied().collect();
    let mut series = TimeSeries::new(dim, WINDOW_SPP, &comps, &[v])?;
    let mut strobe = Strobe::for_model(model.model(), 0.0)?;
    let mut st = AnyStepper::new(settings, dim, model.n_events());
    st.reset(0.0, &report.final_state);
    let mut poincare = Vec::new();
    strobe.run_built(&mut st, model, periods, &mut poincare, Some(&mut series));
    Ok(Window {
        series,
        poincare,
        dim,
    })
}

/// The six-panel figure of a window: time histories, phase plane, Poincaré map and the
/// displacement's spectrum, its axes named `names`.
fn point_figure(
    path: &std::path::Path,
    w: &Window,
    (x, v): (usize, usize),
    title: &str,
    report: &PointReport,
    backlash: Option<f64>,
    names: gearsweep_sweep::plot::PointNames,
) -> Result<()> {
    use gearsweep_sweep::plot::{write_point_figure, PointFigure, PointSeries, RegimeClass};
    let s = &w.series;
    let xn = s.column(COL_XN);
    let mut fft = Spectrum::new(xn.len())?;
    // Lines above 4× the forcing frequency are negligible for these gears; the panel shows
    // the range that matters.
    let mut amp = fft.amplitudes(xn)?.to_vec();
    amp.truncate(4 * xn.len() / WINDOW_SPP + 1);
    let freq: Vec<f64> = (0..amp.len())
        .map(|j| j as f64 * WINDOW_SPP as f64 / xn.len() as f64)
        .collect();
    let dim = w.dim;
    let px: Vec<f64> = w.poincare.chunks(dim).map(|r| r[x]).collect();
    let pv: Vec<f64> = w.poincare.chunks(dim).map(|r| r[v]).collect();
    let label = match report.period {
        Some(p) => format!("{} (period {p})", report.regime.as_str()),
        None => report.regime.as_str().to_string(),
    };
    let mut fig = PointFigure::new(
        PointSeries {
            t: s.t(),
            xn,
            vn: s.column(COL_VN),
            an: s.derivative(0),
            poincare_xn: &px,
            poincare_vn: &pv,
            freq: &freq,
            amp: &amp,
        },
        &format!("{title}: {label}"),
    );
    fig.regime = Some(RegimeClass::classify(report.regime, report.period));
    fig.backlash = backlash;
    fig.names = names;
    write_point_figure(&fig, path)?;
    Ok(())
}

/// `--physical SPEC --rpm N`: the spec's family and its parameters at that speed (before
/// `--set`), the conversion printed to stderr; `None` without `--physical`.
fn physical(a: &PointArgs) -> Result<Option<(FamilyRef, Box<dyn Params>)>> {
    let (Some(spec), Some(rpm)) = (&a.physical, a.rpm) else {
        return Ok(None);
    };
    let (family, params, derived) = gearsweep_sweep::plan::physical_family_point(spec, rpm)?;
    if a.family != BEVEL && a.family != family.name() {
        bail!(
            "--family {}: {} is a spec of family {}",
            a.family,
            spec.display(),
            family.name()
        );
    }
    let w = if family.name() == BEVEL {
        "ω_h"
    } else {
        "omega_h"
    };
    eprintln!("{derived}");
    eprintln!(
        "{rpm} rpm: {w} = {:.6}, mesh frequency {:.2} Hz",
        params.get("omega_h").unwrap_or(f64::NAN),
        derived.scale.mesh_hz_from_rpm(rpm)
    );
    Ok(Some((family, params)))
}

pub fn run(a: &PointArgs) -> Result<ExitCode> {
    let physical = physical(a)?;
    if a.family != BEVEL || physical.as_ref().is_some_and(|(f, _)| f.name() != BEVEL) {
        return run_family(a, physical);
    }
    let params = match (physical, a.rpm) {
        (Some((_, base)), _) => {
            let mut p = BevelFamily::params(base.as_ref())?.clone();
            apply_sets(&mut p, &a.set)?;
            p
        }
        (None, Some(_)) => bail!("--rpm needs --physical SPEC (a spec with a [physical] table)"),
        (None, None) if a.omega.is_none() => {
            bail!("--omega W is required (or --physical SPEC --rpm N)")
        }
        _ => parameters(a.preset.as_deref().unwrap_or("paper"), &a.set, a.omega)?,
    };
    let gear = BevelGear::new(&params).context("invalid model parameters")?;
    for w in gear.warnings() {
        eprintln!("warning: {w}");
    }
    let settings = integrator(a.integrator, a.tol, a.h)?;
    let analysis = analysis_settings(a, DIM)?;
    let mut analyzer = Analyzer::new(&analysis, &settings, DIM, gear.n_events())?;
    let start = Instant::now();
    // A periodic label comes back checked against its refined orbit (the analysis's orbit
    // phase), as in every sweep.
    let report = analyzer.analyze_bevel(&gear, &[0.0; DIM]);
    let elapsed = start.elapsed().as_secs_f64();

    // The fit range only matters for the polynomial backlash: how much of the recorded motion
    // lies where the polynomial is no dead zone any more.
    let needs_window = a.plot.is_some() || params.backlash == Backlash::Polynomial;
    let win = if needs_window && report.final_state.iter().all(|v| v.is_finite()) {
        Some(window(
            &Built::Bevel(gear.clone()),
            (XN, VN),
            &[0, 1, 2, 3, 4, 5],
            &settings,
            &report,
            analysis.record_periods as usize,
        )?)
    } else {
        None
    };
    let outside_fit = match (&win, params.backlash) {
        (Some(w), Backlash::Polynomial) => {
            let lim = params.fit_range * params.b;
            let xn = w.series.column(COL_XN);
            Some(xn.iter().filter(|x| x.abs() > lim).count() as f64 / xn.len().max(1) as f64)
        }
        _ => None,
    };

    if let (Some(path), Some(w)) = (&a.plot, &win) {
        plot(path, &gear, &report, w)?;
    }

    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json_report(
                &params,
                &gear,
                &report,
                &settings,
                elapsed,
                outside_fit
            ))?
        );
    } else {
        print_summary(&params, &gear, &report, elapsed, outside_fit);
    }
    Ok(ExitCode::SUCCESS)
}

fn plot(path: &std::path::Path, gear: &BevelGear, report: &PointReport, w: &Window) -> Result<()> {
    use gearsweep_sweep::plot::{write_support_figure, PointNames, SupportFigure};
    let omega = gear.params().omega_h;
    let b = Some(gear.params().b);
    let title = format!("ω_h = {omega}");
    point_figure(path, w, (XN, VN), &title, report, b, PointNames::default())?;
    let s = &w.series;
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("point");
    let ext = path.extension().and_then(|s| s.to_str()).unwrap_or("png");
    let sup_path = path.with_file_name(format!("{stem}-supports.{ext}"));
    // Columns 2.. of the window are the six supports.
    let sup = SupportFigure::new(
        s.t(),
        [
            s.column(2),
            s.column(3),
            s.column(4),
            s.column(5),
            s.column(6),
            s.column(7),
        ],
        &format!("ω_h = {omega}: support displacements"),
    );
    write_support_figure(&sup, &sup_path)?;
    eprintln!("wrote {} and {}", path.display(), sup_path.display());
    Ok(())
}

fn json_report(
    p: &BevelParams,
    gear: &BevelGear,
    r: &PointReport,
    s: &Settings,
    elapsed: f64,
    outside_fit: Option<f64>,
) -> Value {
    let poincare: Vec<Value> = r
        .poincare
        .chunks(r.dim.max(1))
        .map(|row| json!(row))
        .collect();
    json!({
        "omega_h": p.omega_h,
        "parameters": parameters_json(p),
        "state_names": STATE_NAMES,
        "regime": r.regime.as_str(),
        "period": r.period,
        "floquet_max": r.floquet_max,
        "orbit_residual": r.orbit_residual,
        "lyapunov_max": finite(r.lyapunov_max),
        "lyapunov_error": finite(r.lyapunov_error),
        "lyapunov": r.lyapunov_spectrum.as_ref().map(|v| v.iter().map(|&x| finite(x)).collect::<Vec<_>>()),
        "divergence": gear.divergence(),
        "transient_periods": r.transient_periods,
        "settled": r.settled,
        "contact": r.contact.map(|c| json!({
            "drive": c.drive, "separation": c.separation, "back": c.back, "label": c.label.as_str(),
        })),
        "spectral_peaks": r.spectral_peaks.iter().map(|pk| json!({"frequency": pk.frequency, "amplitude": pk.amplitude})).collect::<Vec<_>>(),
        "xn_min": finite(r.xn_min),
        "xn_max": finite(r.xn_max),
        "xn_rms": finite(r.xn_rms),
        "poincare": poincare,
        "final_state": r.final_state.iter().map(|&x| finite(x)).collect::<Vec<_>>(),
        "polynomial": gear.polynomial().map(|a| json!({"a1": a[0], "a3": a[1], "a5": a[2], "a7": a[3]})),
        "fit_rms_residual": gear.fit().map(|f| f.rms_residual),
        "outside_fit_share": outside_fit,
        "warnings": gear.warnings(),
        "note": r.note,
        "integrator": {
            "method": format!("{:?}", s.method), "rtol": s.rtol, "atol": s.atol,
            "accepted_steps": r.stats.accepted, "rejected_steps": r.stats.rejected,
            "rhs_evals": r.stats.rhs_evals, "events": r.stats.events,
        },
        "elapsed_s": elapsed,
    })
}

/// NaN and infinities are not JSON numbers: they become null.
pub fn finite(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

fn print_summary(
    p: &BevelParams,
    gear: &BevelGear,
    r: &PointReport,
    elapsed: f64,
    outside_fit: Option<f64>,
) {
    println!(
        "ω_h = {}   backlash {:?}, b = {}, f_pm = {}",
        p.omega_h, p.backlash, p.b, p.f_pm
    );
    print_label(r, gear.forcing_period().unwrap_or(f64::NAN));
    if let Some(spec) = &r.lyapunov_spectrum {
        let sum: f64 = spec.iter().sum();
        println!("spectrum:   {spec:.4?}");
        println!(
            "            Σλ = {sum:.6}, divergence = {:.6}",
            gear.divergence()
        );
    }
    println!(
        "transient:  {} periods ({})",
        r.transient_periods,
        if r.settled { "settled" } else { "not settled" }
    );
    println!(
        "x_n:        min {:.5}, max {:.5}, rms {:.5}",
        r.xn_min, r.xn_max, r.xn_rms
    );
    print_contact(r);
    let lines: Vec<String> = r
        .spectral_peaks
        .iter()
        .take(6)
        .map(|pk| format!("{:.4}·ω_h ({:.3e})", pk.frequency, pk.amplitude))
        .collect();
    println!("spectrum:   {}", lines.join(", "));
    if let Some(a) = gear.polynomial() {
        print!(
            "polynomial: a1 = {:.6}, a3 = {:.6}, a5 = {:.7}, a7 = {:.8}",
            a[0], a[1], a[2], a[3]
        );
        if let Some(f) = gear.fit() {
            print!(
                " (fitted on [−{}, {}], rms residual {:.2e})",
                f.range, f.range, f.rms_residual
            );
        }
        println!();
        if let Some(s) = outside_fit {
            println!("            {:.1} % of the recorded motion lies outside the fit range |x_n| ≤ {}·b", 100.0 * s, p.fit_range);
        }
    }
    let n = r.poincare.len() / r.dim.max(1);
    println!("last Poincaré points (x_n, ẋ_n), {n} recorded:");
    for row in r.poincare.chunks(r.dim.max(1)).skip(n.saturating_sub(8)) {
        println!("            {:+.8}  {:+.8}", row[XN], row[VN]);
    }
    print_steps(r, elapsed);
}

/// The label lines of a summary: regime, refined orbit, note, λ per τ and per period `t`.
fn print_label(r: &PointReport, t: f64) {
    let label = match r.period {
        Some(n) => format!("{} (period {n})", r.regime.as_str()),
        None => r.regime.as_str().to_string(),
    };
    println!("regime:     {label}");
    if let (Some(m), Some(res)) = (r.floquet_max, r.orbit_residual) {
        println!("orbit:      max |μ| = {m:.6}, residual {res:.1e} (refined by shooting)");
    }
    if let Some(n) = &r.note {
        println!("note:       {n}");
    }
    // An error of exactly 0 marks λ from the refined orbit's multipliers (no Benettin run).
    if r.lyapunov_error == 0.0 && r.floquet_max.is_some() {
        println!(
            "λ_max:      {:.5} per unit τ ({:.5} per forcing period), ln max |μ| / (period · T)",
            r.lyapunov_max,
            r.lyapunov_max * t
        );
    } else {
        println!(
            "λ_max:      {:.5} ± {:.5} per unit τ ({:.5} per forcing period)",
            r.lyapunov_max,
            r.lyapunov_error,
            r.lyapunov_max * t
        );
    }
}

/// The contact shares, for models with a mesh.
fn print_contact(r: &PointReport) {
    if let Some(c) = r.contact {
        println!(
            "contact:    {} (drive {:.1} %, separated {:.1} %, back side {:.1} %)",
            c.label.as_str(),
            100.0 * c.drive,
            100.0 * c.separation,
            100.0 * c.back
        );
    }
}

/// The integrator's counters and the time taken.
fn print_steps(r: &PointReport, elapsed: f64) {
    println!(
        "steps:      {} accepted, {} rejected, {} rhs evaluations, {} events; {:.3} s",
        r.stats.accepted, r.stats.rejected, r.stats.rhs_evals, r.stats.events, elapsed
    );
}

/// The family named `name`, or an error listing the families.
pub fn family(name: &str) -> Result<gearsweep_sweep::families::FamilyRef> {
    let families = gearsweep_sweep::families::Families::builtin();
    families.find(name).ok_or_else(|| {
        anyhow!(
            "--family {name}: unknown family; allowed values: {}",
            families.names()
        )
    })
}

/// Analysis settings from the command line's budgets, for a model of dimension `dim`.
fn analysis_settings(a: &PointArgs, dim: usize) -> Result<AnalysisSettings> {
    let mut analysis = AnalysisSettings::default();
    if let Some(n) = a.transient {
        analysis.max_transient_periods = u32::try_from(n).context("--transient")?;
    }
    if let Some(m) = a.record {
        analysis.record_periods = u32::try_from(m).context("--record")?;
    }
    if let Some(n) = a.lyapunov_periods {
        if n < 20 {
            bail!("--lyapunov-periods {n}: need at least 20 (10 blocks of 2)");
        }
        analysis.lyapunov_block_periods = n / analysis.lyapunov_blocks.max(1);
    }
    if a.spectrum {
        analysis.lyapunov_exponents = dim;
    }
    Ok(analysis)
}

/// The parameters of family `name`: its preset (default: the family's), then `--set NAME=VALUE`
/// overrides, then `--omega` on the family's frequency parameter.
pub fn family_params(
    name: &str,
    preset: Option<&str>,
    sets: &[String],
    omega: Option<f64>,
) -> Result<(
    gearsweep_sweep::families::FamilyRef,
    String,
    Box<dyn Params>,
)> {
    let family = family(name)?;
    let preset = preset.unwrap_or(family.default_preset()).to_string();
    let mut params = family.preset(&preset)?;
    apply_family_sets(params.as_mut(), sets)?;
    if let Some(w) = omega {
        let f = family
            .frequency()
            .ok_or_else(|| anyhow!("--omega: family {name} has no frequency parameter"))?;
        params
            .set_f64(f, w)
            .with_context(|| format!("--omega {w}"))?;
    }
    Ok((family, preset, params))
}

/// `--set NAME=VALUE` overrides on a family's parameters.
fn apply_family_sets(params: &mut dyn Params, sets: &[String]) -> Result<()> {
    for s in sets {
        let (n, value) = s.split_once('=').ok_or_else(|| {
            anyhow!(
                "--set `{s}`: expected NAME=VALUE; valid names: {}",
                params.names().join(", ")
            )
        })?;
        params
            .set(n.trim(), value.trim())
            .with_context(|| format!("--set {s}"))?;
    }
    Ok(())
}

/// `point` for a family other than the bevel pair: the same analysis and orbit check, a
/// summary in the family's own state names.
fn run_family(a: &PointArgs, physical: Option<(FamilyRef, Box<dyn Params>)>) -> Result<ExitCode> {
    let (family, preset, params) = match physical {
        Some((family, mut params)) => {
            apply_family_sets(params.as_mut(), &a.set)?;
            (family, "physical".to_string(), params)
        }
        None => family_params(&a.family, a.preset.as_deref(), &a.set, a.omega)?,
    };
    let preset = preset.as_str();
    let built = family
        .build(params.as_ref())
        .context("invalid model parameters")?;
    let model = built.model();
    let (dim, n_events) = (model.dim(), model.n_events());
    let names = family.state_names();
    let y0 = vec![0.0; dim];
    if !has_jacobian(model, 0.0, &y0) {
        eprintln!(
            "warning: the model has no analytic Jacobian: its exponents use central differences"
        );
    }
    let settings = integrator(a.integrator, a.tol, a.h)?;
    let analysis = analysis_settings(a, dim)?;
    let mut analyzer = Analyzer::new(&analysis, &settings, dim, n_events)?;
    let start = Instant::now();
    let report = analyzer.analyze_built(&built, &y0);
    let elapsed = start.elapsed().as_secs_f64();
    let period = model.forcing_period().unwrap_or(f64::NAN);
    if let Some(path) = &a.plot {
        let p = params.as_ref();
        family_plot(
            path,
            &family,
            p,
            &built,
            &settings,
            &report,
            analysis.record_periods,
        )?;
    }
    if a.json {
        let v = json!({
            "family": family.name(),
            "preset": preset,
            "parameters": params_json(params.as_ref()),
            "state_names": names,
            "regime": report.regime.as_str(),
            "period": report.period,
            "floquet_max": report.floquet_max,
            "orbit_residual": report.orbit_residual,
            "lyapunov_max": finite(report.lyapunov_max),
            "lyapunov_error": finite(report.lyapunov_error),
            "lyapunov_per_period": finite(report.lyapunov_max * period),
            "lyapunov": report.lyapunov_spectrum.as_ref().map(|v| v.iter().map(|&x| finite(x)).collect::<Vec<_>>()),
            "transient_periods": report.transient_periods,
            "settled": report.settled,
            "contact": report.contact.map(|c| json!({
                "drive": c.drive, "separation": c.separation, "back": c.back, "label": c.label.as_str(),
            })),
            "poincare": report.poincare.chunks(dim.max(1)).map(|row| json!(row)).collect::<Vec<_>>(),
            "final_state": report.final_state.iter().map(|&x| finite(x)).collect::<Vec<_>>(),
            "note": report.note,
            "elapsed_s": elapsed,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    if preset == "physical" {
        println!("family:     {} (from a [physical] table)", family.name());
    } else {
        println!("family:     {} (preset {preset})", family.name());
    }
    print_label(&report, period);
    print_contact(&report);
    let n = report.poincare.len() / dim.max(1);
    println!("last Poincaré points ({}), {n} recorded:", names.join(", "));
    for row in report.poincare.chunks(dim.max(1)).skip(n.saturating_sub(8)) {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:+.8}")).collect();
        println!("            {}", cells.join("  "));
    }
    print_steps(&report, elapsed);
    Ok(ExitCode::SUCCESS)
}

/// `point --plot` for a family: the point figure in the family's state names, on its phase
/// plane (the mesh displacement and velocity where it has a mesh, else its first two
/// components), the backlash marked where it has one.
fn family_plot(
    path: &std::path::Path,
    family: &gearsweep_sweep::families::FamilyRef,
    params_of: &dyn Params,
    built: &Built,
    settings: &Settings,
    report: &PointReport,
    record_periods: u32,
) -> Result<()> {
    let model = built.model();
    let dim = model.dim();
    if model.forcing_period().is_none() {
        bail!(
            "--plot draws the motion at the forcing period's section; family {} is not periodically forced",
            family.name()
        );
    }
    if dim < 2 {
        bail!(
            "--plot needs a displacement and a velocity; family {} has {dim} state component",
            family.name()
        );
    }
    if !report.final_state.iter().all(|v| v.is_finite()) {
        bail!(
            "--plot: the point left no finite state to draw ({})",
            report.regime.as_str()
        );
    }
    let (xv, b) = match model.mesh() {
        Some(m) => ((m.displacement, m.velocity), Some(m.half_backlash)),
        None => ((0, 1), None),
    };
    let names = family.state_names();
    let frequency = family.frequency().unwrap_or("the forcing frequency");
    let w = window(built, xv, &[], settings, report, record_periods as usize)?;
    let title = match family
        .frequency()
        .and_then(|f| Some((f, params_of.get(f)?)))
    {
        Some((f, w)) => format!("{}, {f} = {w}", family.name()),
        None => family.name().to_string(),
    };
    let axes = gearsweep_sweep::plot::PointNames::of_states(&names[xv.0], &names[xv.1], frequency);
    point_figure(path, &w, xv, &title, report, b, axes)?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// A family's parameters as JSON numbers (words stay text).
pub fn params_json(p: &dyn Params) -> Value {
    let mut map = serde_json::Map::new();
    for (name, text) in p.entries() {
        let v = p.get(&name).map_or(json!(text), |x| json!(x));
        map.insert(name, v);
    }
    Value::Object(map)
}

/// `gearsweep presets`: per family, its parameters (meaning, range) and its presets' values.
pub fn presets(a: &PresetsArgs) -> Result<ExitCode> {
    let all = gearsweep_sweep::families::Families::builtin();
    let chosen: Vec<_> = match &a.family {
        Some(name) => vec![family(name)?],
        None => all.iter().cloned().collect(),
    };
    for f in chosen {
        println!("# family {}: {}", f.name(), f.about());
        println!("#   state: {}", f.state_names().join(", "));
        println!("#   parameters:");
        for p in f.parameters() {
            println!("#     {:<20} {} ({})", p.name, p.meaning, p.range());
        }
        for pr in f.presets() {
            let p = f.preset(pr.name)?;
            println!("[{}]  # {}", pr.name, pr.about);
            for (n, v) in p.entries() {
                println!("  {n:<20} {v}");
            }
            println!();
        }
    }
    Ok(ExitCode::SUCCESS)
}
