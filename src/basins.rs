//! `gearsweep basins`: a basin image of one operating point (the work is in
//! `gearsweep_sweep::basins`).

use std::process::ExitCode;

use anyhow::{anyhow, bail, Context, Result};
use gearsweep_solver::attractor::AttractorSettings;
use gearsweep_solver::classify::AnalysisSettings;
use gearsweep_solver::integrate::Settings;
use gearsweep_sweep::basins::{parse_state, run_basins, BasinJob, BasinOptions, GridAxis};
use gearsweep_sweep::progress::format_duration;

use crate::cli::BasinsArgs;
use crate::point::family;

pub fn run(a: &BasinsArgs) -> Result<ExitCode> {
    let family = family(&a.family)?;
    let preset = a.preset.as_deref().unwrap_or(family.default_preset());
    let mut params = family
        .preset(preset)
        .with_context(|| format!("--preset {preset}"))?;
    for s in &a.set {
        let (name, value) = s
            .split_once('=')
            .ok_or_else(|| anyhow!("--set `{s}`: expected NAME=VALUE"))?;
        params
            .set(name.trim(), value.trim())
            .with_context(|| format!("--set {s}"))?;
    }
    let freq = family
        .frequency()
        .ok_or_else(|| anyhow!("--omega: family {} has no frequency parameter", a.family))?;
    params
        .set_f64(freq, a.omega)
        .with_context(|| format!("--omega {}", a.omega))?;
    let names = family.state_names();
    if a.grid.len() != 2 {
        bail!(
            "--grid: give exactly two axes (x then y), got {}",
            a.grid.len()
        );
    }
    let grid = [
        GridAxis::parse(&a.grid[0], &names)?,
        GridAxis::parse(&a.grid[1], &names)?,
    ];
    let mut state = vec![0.0; names.len()];
    for s in &a.state {
        let (i, v) = parse_state(s, &names)?;
        state[i] = v;
    }
    let mut integrator = Settings {
        rtol: 1e-9,
        atol: 1e-9,
        ..Settings::default()
    };
    if let Some(t) = a.tol {
        if !(t.is_finite() && t > 0.0 && t < 1e-3) {
            bail!("--tol {t}: the integration tolerance must be in (0, 1e-3)");
        }
        (integrator.rtol, integrator.atol) = (t, t);
    }
    if a.chunk == 0 {
        bail!("--chunk 0: need at least 1 start per checkpoint");
    }
    let mut analysis = AnalysisSettings::default();
    if let Some(n) = a.transient {
        analysis.max_transient_periods = n;
    }
    let mut attractors = AttractorSettings::default();
    if let Some(n) = a.max_periods {
        if n == 0 {
            bail!("--max-periods 0: need at least 1");
        }
        attractors.max_periods = n;
    }
    let job = BasinJob {
        family,
        params,
        analysis,
        integrator,
        attractors,
        grid,
        state,
        out: a.out.clone(),
    };
    let opts = BasinOptions {
        threads: a.threads,
        resume: a.resume,
        progress: !a.quiet,
        lanes: a.lanes,
        chunk: a.chunk,
        ..BasinOptions::default()
    };
    let s = run_basins(&job, &opts)?;
    println!(
        "{} starts: {} placed early (mean {:.0} periods each), {} analysed in full; {}{}",
        s.starts,
        s.placed,
        s.mean_periods,
        s.analysed,
        format_duration(s.elapsed),
        if s.chunks_reused > 0 {
            format!(" ({} chunks resumed)", s.chunks_reused)
        } else {
            String::new()
        }
    );
    for l in &s.attractors {
        println!(
            "  attractor {}: {} — {} starts, fraction {:.4} ± {:.4}",
            l.id, l.label, l.starts, l.fraction, l.fraction_error
        );
    }
    for f in &s.files {
        println!("  wrote {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
