//! The engine with the real solver: Parquet files read back against direct `Analyzer` calls,
//! thread-count determinism, kill-and-resume, and shards. Tiny budgets keep it to seconds.

use std::fs;
use std::path::{Path, PathBuf};

use gearsweep_solver::classify::Analyzer;
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::model::Model;
use gearsweep_solver::orbit::{verify_periodic_bevel, OrbitSettings, Shooting};
use gearsweep_solver::report::PointReport;
use gearsweep_sweep::arrow::array::{Array, BooleanArray, Float64Array, StringArray, UInt32Array};
use gearsweep_sweep::arrow::record_batch::RecordBatch;
use gearsweep_sweep::execute::{merge, run, run_plan, Lanes, RunOptions};
use gearsweep_sweep::output::{column, read_metadata, OpenedFile, STATE_COLUMNS};
use gearsweep_sweep::plan::{Plan, SpecSource};
use gearsweep_sweep::SweepError;

/// A continuation over three ω_h values with budgets of a few periods.
const TINY: &str = r#"# tiny continuation for tests
[model]
preset = "paper"
[[axis]]
name = "omega_h"
values = [1.5, 1.96, 2.5]
[run]
mode = "continuation"
[analysis]
transient_block = 50
max_transient_periods = 400
record_periods = 32
p_max = 16
lyapunov = true
lyapunov_blocks = 4
lyapunov_block_periods = 8
[integrator]
rtol = 1e-8
atol = 1e-8
"#;

/// A 2-D independent map, 3 × 2 points.
const MAP: &str = r#"# tiny map for tests
[[axis]]
name = "omega_h"
values = [1.5, 2.0, 2.5]
[[axis]]
name = "b"
values = [0.26, 0.4]
[analysis]
transient_block = 4
max_transient_periods = 8
record_periods = 8
p_max = 4
lyapunov = false
[integrator]
rtol = 1e-6
atol = 1e-6
"#;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearsweep-engine-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

fn plan(text: &str) -> Plan {
    Plan::from_text(text, "tiny.toml", "tiny").expect("valid")
}

fn opts(out: &Path) -> RunOptions {
    RunOptions {
        out: Some(out.to_path_buf()),
        ..Default::default()
    }
}

fn read_all(path: &Path) -> RecordBatch {
    OpenedFile::open(path)
        .and_then(OpenedFile::read_all)
        .expect("readable")
}

fn col<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> &'a T {
    column(b, name).unwrap_or_else(|| panic!("column {name} of the expected type"))
}

/// What the engine should have produced for one chain, computed here with the solver alone.
fn direct_chain(p: &Plan, points: &[usize]) -> Vec<PointReport> {
    let mut y = p.initial_state.clone();
    let mut out = Vec::new();
    for &pt in points {
        let model = BevelGear::new(&p.bevel_at(pt).unwrap()).unwrap();
        let mut a = Analyzer::new(&p.analysis, &p.integrator, model.dim(), model.n_events())
            .expect("valid settings");
        let r = a.analyze(&model, &y);
        y = r.final_state.clone();
        out.push(r);
    }
    out
}

#[test]
fn parquet_rows_equal_direct_analyzer_calls() {
    let p = plan(TINY);
    let out = tmp("direct");
    let s = run(
        &SpecSource::Text {
            name: "tiny.toml".into(),
            text: TINY.into(),
        },
        &opts(&out),
    )
    .expect("runs");
    let r = read_all(&out.join("regimes.parquet"));
    let q = read_all(&out.join("poincare.parquet"));

    // Schema: the documented columns, in order.
    let r_schema = r.schema();
    let names: Vec<&str> = r_schema
        .fields()
        .iter()
        .map(|f| f.name().as_str())
        .collect();
    assert_eq!(&names[..4], &["point", "omega_h", "branch", "regime"]);
    for c in [
        "period",
        "lyapunov_max",
        "transient_periods",
        "settled",
        "xn_min",
        "xn_max",
        "xn_rms",
        "contact_drive",
        "contact_separation",
        "contact_back",
        "contact_label",
        "peak1_freq",
        "peak1_amp",
        "peak3_amp",
        "status",
        "note",
    ] {
        assert!(names.contains(&c), "column {c} missing from {names:?}");
    }
    let q_schema = q.schema();
    let qn: Vec<&str> = q_schema
        .fields()
        .iter()
        .map(|f| f.name().as_str())
        .collect();
    assert_eq!(&qn[..4], &["point", "omega_h", "branch", "sample"]);
    assert_eq!(&qn[4..], &STATE_COLUMNS);

    // Rows: 3 points × (up, down).
    assert_eq!(r.num_rows(), 6);
    assert_eq!(s.regime_rows, 6);
    let up = direct_chain(&p, &[0, 1, 2]);
    let down = direct_chain(&p, &[2, 1, 0]);
    let expect: Vec<(&PointReport, &str)> = up
        .iter()
        .map(|x| (x, "up"))
        .chain(down.iter().map(|x| (x, "down")))
        .collect();
    let regime = col::<StringArray>(&r, "regime");
    let branch = col::<StringArray>(&r, "branch");
    let period = col::<UInt32Array>(&r, "period");
    let settled = col::<BooleanArray>(&r, "settled");
    let xn_max = col::<Float64Array>(&r, "xn_max");
    let xn_rms = col::<Float64Array>(&r, "xn_rms");
    let transient = col::<UInt32Array>(&r, "transient_periods");
    let drive = col::<Float64Array>(&r, "contact_drive");
    let peak1 = col::<Float64Array>(&r, "peak1_freq");
    let lyap = col::<Float64Array>(&r, "lyapunov_max");
    let floquet = col::<Float64Array>(&r, "floquet_max");
    let residual = col::<Float64Array>(&r, "orbit_residual");
    // The budgets are big enough for classified rows, so the comparison covers real results.
    assert!(
        expect.iter().any(|(x, _)| x.regime.as_str() == "periodic"),
        "no classified row to compare"
    );
    for (i, (rep, br)) in expect.iter().enumerate() {
        assert_eq!(branch.value(i), *br);
        assert_eq!(regime.value(i), rep.regime.as_str(), "row {i}");
        assert_eq!(period.is_null(i), rep.period.is_none());
        if let Some(pp) = rep.period {
            assert_eq!(period.value(i), pp);
        }
        assert_eq!(settled.value(i), rep.settled);
        assert_eq!(transient.value(i), rep.transient_periods);
        // Bit-identical: same computation, same order.
        assert_eq!(xn_max.value(i).to_bits(), rep.xn_max.to_bits(), "row {i}");
        assert_eq!(xn_rms.value(i).to_bits(), rep.xn_rms.to_bits(), "row {i}");
        assert_eq!(lyap.is_null(i), rep.lyapunov_max.is_nan());
        if !rep.lyapunov_max.is_nan() {
            assert_eq!(
                lyap.value(i).to_bits(),
                rep.lyapunov_max.to_bits(),
                "row {i}"
            );
        }
        if let Some(c) = rep.contact {
            assert_eq!(drive.value(i).to_bits(), c.drive.to_bits());
        }
        // Periodic rows carry their refined orbit: the same numbers as shooting called directly.
        let mut checked = (*rep).clone();
        let g = BevelGear::new(&p.bevel_at(if i < 3 { i } else { 5 - i }).unwrap()).unwrap();
        let mut sh = Shooting::new(&OrbitSettings::default(), g.dim(), g.n_events()).unwrap();
        verify_periodic_bevel(&mut sh, &g, &mut checked);
        assert_eq!(floquet.is_null(i), checked.floquet_max.is_none(), "row {i}");
        if let Some(f) = checked.floquet_max {
            assert_eq!(floquet.value(i).to_bits(), f.to_bits(), "row {i}");
            assert_eq!(
                residual.value(i).to_bits(),
                checked.orbit_residual.unwrap().to_bits()
            );
            assert!(f < 1.0 && residual.value(i) <= 1e-10, "row {i}: {f}");
        }
        if let Some(pk) = rep.spectral_peaks.first() {
            assert_eq!(peak1.value(i).to_bits(), pk.frequency.to_bits());
        }
    }
    // Poincaré rows: every sample of every row, with the state in MODEL.md order.
    let total: usize = expect.iter().map(|(r, _)| r.poincare.len() / r.dim).sum();
    assert_eq!(q.num_rows(), total);
    assert_eq!(s.poincare_rows, total as u64);
    let xn = col::<Float64Array>(&q, "x_n");
    let first = &expect[0].0;
    assert_eq!(xn.value(0).to_bits(), first.poincare[6].to_bits());

    // Metadata: spec, parameters, version, integrator settings, in both files.
    for f in ["regimes.parquet", "poincare.parquet"] {
        let m = read_metadata(&out.join(f)).unwrap();
        let get = |k: &str| m.iter().find(|(a, _)| a == k).map(|(_, v)| v.clone());
        assert_eq!(get("gearsweep.spec").as_deref(), Some(TINY));
        assert!(get("gearsweep.parameters")
            .unwrap()
            .contains("\"f_pm\":\"0.2\""));
        assert_eq!(
            get("gearsweep.version").as_deref(),
            Some(env!("CARGO_PKG_VERSION"))
        );
        assert!(get("gearsweep.integrator")
            .unwrap()
            .contains("\"rtol\":1e-8"));
        assert!(get("gearsweep.analysis").is_some());
    }
    let _ = fs::remove_dir_all(&out);
}

#[test]
fn one_and_two_threads_write_identical_bytes() {
    let p = plan(MAP);
    let (a, b) = (tmp("th1"), tmp("th2"));
    run_plan(
        &p,
        &RunOptions {
            threads: Some(1),
            ..opts(&a)
        },
    )
    .expect("1 thread");
    run_plan(
        &p,
        &RunOptions {
            threads: Some(2),
            ..opts(&b)
        },
    )
    .expect("2 threads");
    for f in ["regimes.parquet", "poincare.parquet"] {
        assert_eq!(
            fs::read(a.join(f)).unwrap(),
            fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    let _ = (fs::remove_dir_all(&a), fs::remove_dir_all(&b));
}

#[test]
fn interrupted_and_resumed_equals_uninterrupted() {
    let p = plan(MAP);
    let (clean, cut) = (tmp("clean"), tmp("cut"));
    run_plan(&p, &opts(&clean)).expect("clean");
    let e = run_plan(
        &p,
        &RunOptions {
            threads: Some(1),
            max_chains: Some(2),
            ..opts(&cut)
        },
    )
    .expect_err("stopped");
    assert!(
        matches!(
            e,
            SweepError::Interrupted {
                done: 2,
                total: 6,
                ..
            }
        ),
        "{e}"
    );
    let s = run_plan(
        &p,
        &RunOptions {
            resume: true,
            ..opts(&cut)
        },
    )
    .expect("resumed");
    assert_eq!((s.chains_reused, s.chains_computed), (2, 4));
    for f in ["regimes.parquet", "poincare.parquet"] {
        assert_eq!(
            fs::read(clean.join(f)).unwrap(),
            fs::read(cut.join(f)).unwrap(),
            "{f}"
        );
    }
    let _ = (fs::remove_dir_all(&clean), fs::remove_dir_all(&cut));
}

#[test]
fn four_shards_merged_equal_the_unsharded_run() {
    for text in [TINY, MAP] {
        let p = plan(text);
        let (whole, parts) = (tmp("whole"), tmp("shards"));
        run_plan(&p, &opts(&whole)).expect("whole");
        for k in 1..=4 {
            run_plan(
                &p,
                &RunOptions {
                    shard: Some((k, 4)),
                    ..opts(&parts)
                },
            )
            .expect("shard");
        }
        merge(&parts).expect("merge");
        for f in ["regimes.parquet", "poincare.parquet"] {
            let (a, b) = (read_all(&whole.join(f)), read_all(&parts.join(f)));
            assert_eq!(a.num_rows(), b.num_rows(), "{f}");
            assert_eq!(a.columns(), b.columns(), "{f}");
        }
        let _ = (fs::remove_dir_all(&whole), fs::remove_dir_all(&parts));
    }
}

/// A map whose points the batch takes and does not take: `kappa2 = 0` and `kappa2 > 0` are two
/// model structures (one or two stiffness harmonics), so the batch takes one and the other
/// goes to the scalar analysis inside it; `kappa1 + kappa2 ≥ 1` is invalid (the mesh stiffness
/// would change sign), an `invalid-params` row.
const MIXED: &str = r#"# mixed map for the batched path
[[axis]]
name = "kappa1"
values = [0.1, 0.2, 0.3, 0.4, 0.6]
[[axis]]
name = "kappa2"
values = [0.0, 0.2, 0.6]
[analysis]
transient_block = 8
max_transient_periods = 64
record_periods = 32
p_max = 8
lyapunov = true
lyapunov_settle_periods = 2
lyapunov_blocks = 3
lyapunov_block_periods = 4
lyapunov_extend = 2
[integrator]
rtol = 1e-7
atol = 1e-7
"#;

/// `RunOptions::lanes` (the batched analysis) writes the same bytes as the default path, for an
/// independent map with points the batch cannot take and for a continuation.
#[test]
fn lanes_write_the_same_bytes_as_one_point_at_a_time() {
    for (name, text) in [("mixed", MIXED), ("tiny", TINY)] {
        let p = plan(text);
        let (a, b) = (
            tmp(&format!("{name}-scalar")),
            tmp(&format!("{name}-lanes")),
        );
        run_plan(
            &p,
            &RunOptions {
                threads: Some(1),
                lanes: Lanes::Off,
                ..opts(&a)
            },
        )
        .expect("scalar run");
        let summary = run_plan(
            &p,
            &RunOptions {
                threads: Some(2),
                lanes: Lanes::On,
                ..opts(&b)
            },
        )
        .expect("batched run");
        assert_eq!(summary.chains_computed, p.n_chains());
        for f in ["regimes.parquet", "poincare.parquet"] {
            assert_eq!(
                fs::read(a.join(f)).unwrap(),
                fs::read(b.join(f)).unwrap(),
                "{name}: {f}"
            );
        }
        if name == "mixed" {
            let batch = read_all(&a.join("regimes.parquet"));
            let status: &StringArray = col(&batch, "status");
            let statuses: Vec<_> = (0..status.len()).map(|i| status.value(i)).collect();
            assert!(statuses.contains(&"invalid-params"), "{statuses:?}");
            assert_eq!(statuses.len(), 15);
        }
        let _ = (fs::remove_dir_all(&a), fs::remove_dir_all(&b));
    }
}

/// `[analysis] handover = "transient"` is as deterministic as the default rule: one thread,
/// two threads and the batched path write the same bytes; and it is another rule: the chains'
/// later points start elsewhere, so their numbers differ from the default's.
#[test]
fn the_transient_handover_rule_is_deterministic_and_taken() {
    let text = TINY.replace("[analysis]\n", "[analysis]\nhandover = \"transient\"\n");
    let p = plan(&text);
    let runs = [
        ("t1", 1, Lanes::Off),
        ("t2", 2, Lanes::Off),
        ("t2-lanes", 2, Lanes::On),
    ];
    let dirs: Vec<PathBuf> = runs
        .iter()
        .map(|(name, threads, lanes)| {
            let d = tmp(&format!("handover-{name}"));
            run_plan(
                &p,
                &RunOptions {
                    threads: Some(*threads),
                    lanes: *lanes,
                    ..opts(&d)
                },
            )
            .expect("transient rule");
            d
        })
        .collect();
    for d in &dirs[1..] {
        for f in ["regimes.parquet", "poincare.parquet"] {
            assert_eq!(
                fs::read(dirs[0].join(f)).unwrap(),
                fs::read(d.join(f)).unwrap(),
                "{}: {f}",
                d.display()
            );
        }
    }
    let default = tmp("handover-final");
    run_plan(&plan(TINY), &opts(&default)).expect("final rule");
    let rms = |d: &Path| {
        let r = read_all(&d.join("regimes.parquet"));
        let c = col::<Float64Array>(&r, "xn_rms");
        (0..c.len())
            .map(|i| c.value(i).to_bits())
            .collect::<Vec<_>>()
    };
    let (t, f) = (rms(&dirs[0]), rms(&default));
    assert_eq!(t.len(), f.len());
    // Each chain's first point starts from the same initial state under either rule.
    let differ = t.iter().zip(&f).filter(|(a, b)| a != b).count();
    assert!(
        differ > 0 && differ < t.len(),
        "{differ} of {} rows differ",
        t.len()
    );
    for d in dirs.iter().chain([&default]) {
        let _ = fs::remove_dir_all(d);
    }
}
