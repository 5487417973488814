//! `gearsweep run`, `validate` and `merge`: glue to the sweep engine.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use gearsweep_sweep::{RunOptions, SpecSource, SweepError};

use crate::cli::RunArgs;

pub fn run(a: &RunArgs) -> Result<ExitCode> {
    let source = match &a.spec {
        Some(p) => SpecSource::Path(p.clone()),
        None => SpecSource::Default,
    };
    let opts = RunOptions {
        out: a.out.clone(),
        threads: a.threads,
        resume: a.resume,
        shard: a.shard,
        progress: !a.quiet,
        cancel: Some(gearsweep_sweep::interrupt_flag()?),
        max_chains: None,
        max_basin_points: None,
        lanes: a.lanes,
        checkpoint: gearsweep_sweep::CheckpointEvery::new(
            a.checkpoint_points,
            a.checkpoint_seconds,
        )
        .map_err(anyhow::Error::msg)?,
    };
    match gearsweep_sweep::run(&source, &opts) {
        Ok(summary) => {
            println!("{summary}");
            Ok(ExitCode::SUCCESS)
        }
        Err(SweepError::Interrupted { .. }) => {
            eprintln!("interrupted: finished work is kept; run again with --resume to finish");
            Ok(ExitCode::from(130))
        }
        Err(e) => Err(e.into()),
    }
}

pub fn validate(spec: &Path) -> Result<ExitCode> {
    let plan = gearsweep_sweep::validate(spec)?;
    let axes: Vec<String> = plan
        .axes
        .iter()
        .map(|a| format!("{} ({} values)", a.name, a.values.len()))
        .collect();
    println!(
        "{}: ok — preset `{}`, {:?} mode, axes: {}",
        spec.display(),
        plan.preset,
        plan.mode,
        axes.join(" × ")
    );
    Ok(ExitCode::SUCCESS)
}

pub fn merge(dir: &Path, threads: Option<usize>, quiet: bool) -> Result<ExitCode> {
    if threads == Some(0) {
        anyhow::bail!("--threads 0: must be at least 1");
    }
    let opts = RunOptions {
        threads,
        progress: !quiet,
        ..RunOptions::default()
    };
    let summary = gearsweep_sweep::merge_with(dir, &opts)
        .with_context(|| format!("merging {}", dir.display()))?;
    println!("{summary}");
    Ok(ExitCode::SUCCESS)
}

pub fn zones(dir: &Path) -> Result<ExitCode> {
    use gearsweep_sweep::zones;
    let found = zones::zones(dir).with_context(|| format!("reading {}", dir.display()))?;
    print!("{}", zones::ZoneTable(&found));
    let folder = if dir.is_dir() {
        dir.to_path_buf()
    } else {
        dir.parent().unwrap_or(Path::new(".")).to_path_buf()
    };
    let csv = folder.join("zones.csv");
    let pq = folder.join("zones.parquet");
    zones::write_csv(&found, &csv)?;
    zones::write_parquet(&found, &pq)?;
    eprintln!("wrote {} and {}", csv.display(), pq.display());
    Ok(ExitCode::SUCCESS)
}

pub fn check(spec: &Path, threads: Option<usize>) -> Result<ExitCode> {
    let outcome = gearsweep_sweep::check::check(spec, threads)?;
    print!("{outcome}");
    Ok(if outcome.failed() == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
