//! BDF against DOP853 through the sweep engine: a coarse subset of the paper sweep
//! (`sweeps/paper.toml`'s model, budgets and tolerance), twelve ω_h points inside the clean
//! periodic intervals of the full sweep (period-1 on 1.5–1.795, period-4 on 1.89–1.93 and
//! 2.0–2.02, period-8 on 1.94–1.99; docs/integrators.md), run once with
//! each method at rtol = atol = 1e-9. In clean periodic intervals two correct integrators must
//! give the same labels and the same Poincaré points (to what the tolerance allows).

use std::fs;
use std::path::{Path, PathBuf};

use gearsweep_sweep::arrow::array::{Array, Float64Array, StringArray, UInt32Array};
use gearsweep_sweep::arrow::record_batch::RecordBatch;
use gearsweep_sweep::execute::{run, RunOptions};
use gearsweep_sweep::output::{column, OpenedFile, STATE_COLUMNS};
use gearsweep_sweep::plan::SpecSource;

const TOL: f64 = 1e-9;

/// The paper sweep's model, analysis budgets and tolerance; independent points from rest.
fn spec(method: &str) -> String {
    format!(
        r#"# BDF vs DOP853 on clean periodic points of the paper sweep (test)
[model]
preset = "paper"
[[axis]]
name = "omega_h"
values = [1.5, 1.56, 1.62, 1.68, 1.74, 1.79, 1.9, 1.92, 1.96, 1.98, 2.005, 2.015]
[run]
mode = "independent"
[analysis]
transient_block = 100
max_transient_periods = 3000
record_periods = 64
p_max = 16
lyapunov = true
[integrator]
method = "{method}"
rtol = {TOL:e}
atol = {TOL:e}
"#
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearsweep-bdf-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

fn read_all(path: &Path) -> RecordBatch {
    OpenedFile::open(path)
        .and_then(OpenedFile::read_all)
        .expect("readable")
}

fn col<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> &'a T {
    column(b, name).unwrap_or_else(|| panic!("column {name} of the expected type"))
}

/// One run's rows: (ω_h, label, recorded Poincaré points, 14 states each).
fn run_method(method: &str) -> Vec<(f64, String, Vec<[f64; 14]>)> {
    let out = tmp(method);
    run(
        &SpecSource::Text {
            name: format!("bdf-sweep-{method}.toml"),
            text: spec(method),
        },
        &RunOptions {
            out: Some(out.clone()),
            ..Default::default()
        },
    )
    .expect("runs");
    let r = read_all(&out.join("regimes.parquet"));
    let q = read_all(&out.join("poincare.parquet"));
    let omega = col::<Float64Array>(&r, "omega_h");
    let regime = col::<StringArray>(&r, "regime");
    let period = col::<UInt32Array>(&r, "period");
    let point = col::<UInt32Array>(&r, "point");
    let q_point = col::<UInt32Array>(&q, "point");
    let states: Vec<&Float64Array> = STATE_COLUMNS
        .iter()
        .map(|c| col::<Float64Array>(&q, c))
        .collect();
    let mut rows = Vec::new();
    for i in 0..r.num_rows() {
        let label = if period.is_null(i) {
            regime.value(i).to_string()
        } else {
            format!("period-{}", period.value(i))
        };
        let pts: Vec<[f64; 14]> = (0..q.num_rows())
            .filter(|&j| q_point.value(j) == point.value(i))
            .map(|j| std::array::from_fn(|c| states[c].value(j)))
            .collect();
        rows.push((omega.value(i), label, pts));
    }
    let _ = fs::remove_dir_all(&out);
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    rows
}

/// Largest distance (max norm) from a point of `a` to the nearest point of `b`: the two runs
/// may enter the same p-cycle at different phases if their transients end in different blocks.
fn cycle_deviation(a: &[[f64; 14]], b: &[[f64; 14]]) -> f64 {
    a.iter()
        .map(|x| {
            b.iter()
                .map(|y| {
                    x.iter()
                        .zip(y)
                        .map(|(u, v)| (u - v).abs())
                        .fold(0.0, f64::max)
                })
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

#[test]
fn bdf_and_dop853_agree_on_clean_periodic_points_of_the_paper_sweep() {
    let dop = run_method("dop853");
    let bdf = run_method("bdf");
    assert_eq!(dop.len(), 12);
    assert_eq!(bdf.len(), dop.len());
    let mut worst = 0.0f64;
    for ((w, la, pa), (wb, lb, pb)) in dop.iter().zip(&bdf) {
        assert_eq!(w, wb);
        let dev = cycle_deviation(pa, pb).max(cycle_deviation(pb, pa));
        println!("ω_h = {w}: DOP853 {la}, BDF {lb}, Poincaré deviation {dev:.2e}");
        assert_eq!(la, lb, "labels differ at ω_h = {w}");
        assert!(
            la.starts_with("period-"),
            "ω_h = {w} is {la}: not a clean periodic point"
        );
        assert!(!pa.is_empty() && !pb.is_empty());
        worst = worst.max(dev);
    }
    // Bound: both runs follow the same trajectory from rest, so the deviation is the two
    // methods' global error: local errors of ~TOL per step, accumulated over the memory of the
    // stable orbit (perturbations decay with the slowest support mode, λ ≈ −0.008 per τ, i.e.
    // over ~125 τ ≈ 40 periods, 10³–10⁴ steps). Measured at ω_h = 1.96 (`gearsweep point
    // --omega 1.96 --record 64 --json`, BDF vs DOP853): 2.3e-7 at tol 1e-9 and 2.9e-9 at 1e-11,
    // so it scales with the tolerance (it is integration error, not residual transient, which
    // is ~1e-6 at 1e-9 and the same for both methods). Hence 10³·TOL.
    println!("largest Poincaré deviation: {worst:.2e} (tolerance {TOL:e})");
    assert!(worst < 1e3 * TOL, "{worst:e}");
}
