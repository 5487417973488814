//! `gearsweep check`: run a regression spec's operating points and compare their labels with
//! the expected ones, so a user's CI fails when a change moves a known period-1, period-8 or
//! chaotic point.
//!
//! Each point is planned through the sweep-spec rules (a one-point independent sweep of its
//! preset, overrides, and the file's shared `[analysis]` and `[integrator]` tables), so a
//! regression spec accepts exactly what a sweep spec accepts. The points run in parallel, one
//! analyzer per worker; the result does not depend on the thread count.

use std::fmt;
use std::path::Path;

use gearsweep_solver::classify::Analyzer;
use gearsweep_solver::report::{PointReport, Regime};
use rayon::prelude::*;
use toml::Spanned;

use crate::error::{SpecError, SweepError};
use crate::families::Families;
use crate::plan::Plan;
use crate::spec::{self, CheckPoint};

/// The sign expected of λ_max.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sign {
    /// Below zero beyond its error band.
    Negative,
    /// Zero within its error band.
    Zero,
    /// Above zero beyond its error band.
    Positive,
}

/// What one point is expected to do.
#[derive(Debug, Clone, PartialEq)]
pub struct Expectation {
    pub regime: Regime,
    pub period: Option<u32>,
    pub lyapunov: Option<Sign>,
    pub lyapunov_min: Option<f64>,
    pub lyapunov_max: Option<f64>,
}

/// One planned point of a regression spec.
#[derive(Debug, Clone)]
pub struct CheckCase {
    pub name: String,
    pub preset: String,
    /// The family's forcing-frequency parameter (`omega_h`, `omega`) and its value here.
    pub frequency: (String, f64),
    pub plan: Plan,
    pub expect: Expectation,
}

/// The outcome of one point.
#[derive(Debug, Clone)]
pub struct CaseResult {
    pub case: CheckCase,
    pub report: PointReport,
    /// Why it failed; empty when it passed.
    pub failures: Vec<String>,
}

/// The outcome of a regression spec.
#[derive(Debug, Clone)]
pub struct CheckOutcome {
    pub file: String,
    pub results: Vec<CaseResult>,
}

impl CheckOutcome {
    /// Number of points whose label or exponent differs from the expectation.
    pub fn failed(&self) -> usize {
        self.results
            .iter()
            .filter(|r| !r.failures.is_empty())
            .count()
    }
}

fn err(
    file: &str,
    text: &str,
    span: Option<std::ops::Range<usize>>,
    field: &str,
    message: String,
) -> SpecError {
    let line = span.map(|s| {
        text.as_bytes()[..s.start.min(text.len())]
            .iter()
            .filter(|&&c| c == b'\n')
            .count()
            + 1
    });
    SpecError {
        file: file.to_string(),
        line,
        field: field.to_string(),
        message,
    }
}

/// Read and plan a regression spec.
pub fn load(path: &Path) -> Result<Vec<CheckCase>, SpecError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| SpecError {
        file: file.clone(),
        line: None,
        field: "(file)".into(),
        message: format!("cannot read: {e}"),
    })?;
    from_text(&text, &file)
}

/// Plan a regression spec from its text; `file` names it in errors.
pub fn from_text(text: &str, file: &str) -> Result<Vec<CheckCase>, SpecError> {
    let raw = spec::parse_check(text).map_err(|e| {
        err(
            file,
            text,
            e.span(),
            "(syntax)",
            e.message().trim().to_string(),
        )
    })?;
    if raw.points.is_empty() {
        return Err(err(
            file,
            text,
            None,
            "point",
            "no [[point]] to check: add at least one".into(),
        ));
    }
    let mut shared = toml::Table::new();
    if let Some(a) = &raw.analysis {
        shared.insert("analysis".into(), toml::Value::Table(a.get_ref().clone()));
    }
    if let Some(i) = &raw.integrator {
        shared.insert("integrator".into(), toml::Value::Table(i.get_ref().clone()));
    }
    let families = Families::builtin();
    let mut cases = Vec::with_capacity(raw.points.len());
    for (k, sp) in raw.points.iter().enumerate() {
        let p: &CheckPoint = sp.get_ref();
        let field = |f: &str| format!("point[{k}].{f}");
        let family = match &p.family {
            None => families.default_family(),
            Some(f) => families.find(f.get_ref()).ok_or_else(|| {
                err(
                    file,
                    text,
                    Some(f.span()),
                    &field("family"),
                    format!(
                        "unknown family `{}`; allowed values: {}",
                        f.get_ref(),
                        families.names()
                    ),
                )
            })?,
        };
        let preset = p
            .preset
            .as_ref()
            .map(|s| s.get_ref().clone())
            .unwrap_or_else(|| family.default_preset().to_string());
        // The point is labelled by the family's frequency: `omega_h` as given (the bevel
        // pair), else the value `set` gives it or the preset's.
        let freq = family.frequency().unwrap_or("omega_h").to_string();
        let w = match &p.omega_h {
            Some(w) if freq != "omega_h" => {
                return Err(err(
                    file,
                    text,
                    Some(w.span()),
                    &field("omega_h"),
                    format!(
                        "family {} has no omega_h: give its parameters (its frequency is                          `{freq}`) in set",
                        family.name()
                    ),
                ))
            }
            Some(w) => {
                let v = *w.get_ref();
                if !(v.is_finite() && v > 0.0) {
                    return Err(err(
                        file,
                        text,
                        Some(w.span()),
                        &field("omega_h"),
                        format!("{v}: must be a finite number > 0"),
                    ));
                }
                v
            }
            None => {
                let given = p.set.as_ref().and_then(|s| s.get(&freq)).and_then(|v| {
                    v.as_float().or(v.as_integer().map(|i| i as f64))
                });
                let preset_value = family
                    .preset(&preset)
                    .ok()
                    .and_then(|b| b.get(&freq));
                match given.or(preset_value) {
                    Some(v) => v,
                    None => {
                        return Err(err(
                            file,
                            text,
                            Some(sp.span()),
                            &field("omega_h"),
                            format!("needs the meshing frequency `{freq}`"),
                        ))
                    }
                }
            }
        };
        let expect = expectation(file, text, p, &field)?;
        // A one-point independent sweep of this point, planned by the sweep-spec rules.
        let mut t = shared.clone();
        let mut model = toml::Table::new();
        model.insert("family".into(), family.name().into());
        model.insert("preset".into(), toml::Value::String(preset.clone()));
        if let Some(set) = &p.set {
            model.insert("set".into(), toml::Value::Table(set.clone()));
        }
        t.insert("model".into(), toml::Value::Table(model));
        let mut axis = toml::Table::new();
        axis.insert("name".into(), freq.clone().into());
        axis.insert("values".into(), toml::Value::Array(vec![w.into()]));
        t.insert(
            "axis".into(),
            toml::Value::Array(vec![toml::Value::Table(axis)]),
        );
        let mut run = toml::Table::new();
        run.insert("mode".into(), "independent".into());
        if let Some(y0) = &p.initial_state {
            let v = y0.iter().map(|&x| toml::Value::Float(x)).collect();
            run.insert("initial_state".into(), toml::Value::Array(v));
        }
        t.insert("run".into(), toml::Value::Table(run));
        let synth = toml::to_string(&t)
            .map_err(|e| err(file, text, Some(sp.span()), &field("(all)"), e.to_string()))?;
        let plan = Plan::from_text(&synth, file, "check").map_err(|e| {
            // Errors of the shared tables or of the overrides, told in the regression spec's
            // terms: the field keeps its name, the line is the point's.
            let f = if e.field.starts_with("model.") {
                field(e.field.trim_start_matches("model."))
            } else {
                e.field.clone()
            };
            let span = if e.field.starts_with("analysis") {
                raw.analysis.as_ref().map(|a| a.span())
            } else if e.field.starts_with("integrator") {
                raw.integrator.as_ref().map(|a| a.span())
            } else {
                Some(sp.span())
            };
            err(file, text, span, &f, e.message)
        })?;
        cases.push(CheckCase {
            name: p
                .name
                .clone()
                .unwrap_or_else(|| format!("{preset} {freq}={w}")),
            preset,
            frequency: (freq, w),
            plan,
            expect,
        });
    }
    Ok(cases)
}

fn expectation(
    file: &str,
    text: &str,
    p: &CheckPoint,
    field: &dyn Fn(&str) -> String,
) -> Result<Expectation, SpecError> {
    let regime = Regime::parse(p.regime.get_ref()).ok_or_else(|| {
        err(
            file,
            text,
            Some(p.regime.span()),
            &field("regime"),
            format!(
                "`{}`: expected one of periodic, quasi-periodic, chaotic, unbounded, unconverged",
                p.regime.get_ref()
            ),
        )
    })?;
    let period = match &p.period {
        None => None,
        Some(s) => {
            let v = *s.get_ref();
            if regime != Regime::Periodic {
                return Err(err(
                    file,
                    text,
                    Some(s.span()),
                    &field("period"),
                    "a period is only expected of a periodic point".into(),
                ));
            }
            if !(1..=100_000).contains(&v) {
                return Err(err(
                    file,
                    text,
                    Some(s.span()),
                    &field("period"),
                    format!("{v}: must be a whole number ≥ 1"),
                ));
            }
            Some(v as u32)
        }
    };
    let lyapunov = match &p.lyapunov {
        None => None,
        Some(s) => Some(match s.get_ref().as_str() {
            "negative" => Sign::Negative,
            "zero" => Sign::Zero,
            "positive" => Sign::Positive,
            other => {
                return Err(err(
                    file,
                    text,
                    Some(s.span()),
                    &field("lyapunov"),
                    format!("`{other}`: expected negative, zero or positive"),
                ))
            }
        }),
    };
    let bound = |v: &Option<Spanned<f64>>, name: &str| -> Result<Option<f64>, SpecError> {
        match v {
            Some(s) if !s.get_ref().is_finite() => Err(err(
                file,
                text,
                Some(s.span()),
                &field(name),
                "must be a finite number".into(),
            )),
            Some(s) => Ok(Some(*s.get_ref())),
            None => Ok(None),
        }
    };
    Ok(Expectation {
        regime,
        period,
        lyapunov,
        lyapunov_min: bound(&p.lyapunov_min, "lyapunov_min")?,
        lyapunov_max: bound(&p.lyapunov_max, "lyapunov_max")?,
    })
}

/// Compare a report with its expectation; `band_factor` is the analysis' λ band in units of its
/// error estimate, `floor` its smallest half-width.
fn compare(e: &Expectation, r: &PointReport, band_factor: f64, floor: f64) -> Vec<String> {
    let mut out = Vec::new();
    if r.regime != e.regime {
        out.push(format!(
            "regime {} instead of {}",
            r.regime.as_str(),
            e.regime.as_str()
        ));
    }
    if let Some(p) = e.period {
        if r.period != Some(p) {
            out.push(format!(
                "period {} instead of {p}",
                r.period.map_or("none".into(), |q| q.to_string())
            ));
        }
    }
    let l = r.lyapunov_max;
    // The band the analysis labelled with, or (no label yet) the same formula.
    let band = if r.lyapunov_band.is_finite() {
        r.lyapunov_band
    } else {
        (band_factor * r.lyapunov_error).max(floor / r.section_period)
    };
    if let Some(s) = e.lyapunov {
        let ok = l.is_finite()
            && match s {
                Sign::Negative => l < -band,
                Sign::Zero => l.abs() <= band,
                Sign::Positive => l > band,
            };
        if !ok {
            out.push(format!(
                "λ_max = {l:.5} ± {:.5} is not {s:?} beyond its band {band:.5}",
                r.lyapunov_error
            ));
        }
    }
    if let Some(m) = e.lyapunov_min {
        if l.is_nan() || l < m {
            out.push(format!("λ_max = {l:.5} below {m}"));
        }
    }
    if let Some(m) = e.lyapunov_max {
        if l.is_nan() || l > m {
            out.push(format!("λ_max = {l:.5} above {m}"));
        }
    }
    out
}

/// Run every point of a regression spec on `threads` threads (None: one per core).
pub fn run(
    cases: Vec<CheckCase>,
    file: &str,
    threads: Option<usize>,
) -> Result<CheckOutcome, SweepError> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        b = b.num_threads(n.max(1));
    }
    let pool = b.build()?;
    let results = pool.install(|| {
        cases
            .into_par_iter()
            .map(|case| {
                let plan = &case.plan;
                let built = plan
                    .params_at(0)
                    .and_then(|p| plan.family.build(p.as_ref()));
                let report = match built {
                    Err(e) => return Err(SweepError::Option(format!("{}: {e}", case.name))),
                    Ok(gear) => {
                        let mut an = Analyzer::new(
                            &plan.analysis,
                            &plan.integrator,
                            gear.model().dim(),
                            gear.model().n_events(),
                        )
                        .map_err(|e| SweepError::Option(format!("{}: {e}", case.name)))?;
                        // The label a sweep would write: periodic ones checked by shooting
                        // (the analysis's orbit check, `AnalysisSettings::orbit_check`).
                        an.analyze_built(&gear, &plan.initial_state)
                    }
                };
                let failures = compare(
                    &case.expect,
                    &report,
                    plan.analysis.lyapunov_band,
                    plan.analysis.lyapunov_floor,
                );
                Ok(CaseResult {
                    case,
                    report,
                    failures,
                })
            })
            .collect::<Result<Vec<_>, _>>()
    })?;
    Ok(CheckOutcome {
        file: file.to_string(),
        results,
    })
}

/// Plan and run a regression spec file.
pub fn check(path: &Path, threads: Option<usize>) -> Result<CheckOutcome, SweepError> {
    let cases = load(path)?;
    run(cases, &path.display().to_string(), threads)
}

fn label(regime: Regime, period: Option<u32>) -> String {
    match (regime, period) {
        (Regime::Periodic, Some(p)) => format!("period-{p}"),
        (r, _) => r.as_str().to_string(),
    }
}

impl fmt::Display for CheckOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}: {} points, {} failed",
            self.file,
            self.results.len(),
            self.failed()
        )?;
        // The bevel pair's ω_h, or the forcing frequency of the other families.
        let freq = if self.results.iter().all(|r| r.case.frequency.0 == "omega_h") {
            "ω_h"
        } else {
            "ω"
        };
        writeln!(
            f,
            "{:<28} {:>7}  {:<20} {:<16} {:>20}  result",
            "point", freq, "expected", "got", "λ_max (per τ)"
        )?;
        for r in &self.results {
            let e = &r.case.expect;
            let mut exp = label(e.regime, e.period);
            if let Some(s) = e.lyapunov {
                exp.push_str(match s {
                    Sign::Negative => ", λ<0",
                    Sign::Zero => ", λ≈0",
                    Sign::Positive => ", λ>0",
                });
            }
            writeln!(
                f,
                "{:<28} {:>7}  {:<20} {:<16} {:>9.5} ± {:<8.5}  {}",
                r.case.name,
                r.case.frequency.1,
                exp,
                label(r.report.regime, r.report.period),
                r.report.lyapunov_max,
                r.report.lyapunov_error,
                if r.failures.is_empty() {
                    "ok".to_string()
                } else {
                    format!("FAIL: {}", r.failures.join("; "))
                }
            )?;
        }
        Ok(())
    }
}
