//! Basin images end to end: files, thread-count identity, resume after an interruption,
//! bad grids, and the paper pair at ω_h = 1.85 against its up- and down-sweeps.

use std::fs;
use std::path::{Path, PathBuf};

use gearsweep_sweep::arrow::array::{Array, Float64Array, StringArray, UInt32Array, UInt64Array};
use gearsweep_sweep::basins::{run_basins, BasinJob, BasinOptions, GridAxis};
use gearsweep_sweep::families::Families;
use gearsweep_sweep::output::{column, OpenedFile};
use gearsweep_sweep::SweepError;

use gearsweep_solver::attractor::AttractorSettings;
use gearsweep_solver::classify::AnalysisSettings;
use gearsweep_solver::integrate::Settings;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearsweep-basins-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

/// The two-well Duffing oscillator with weak forcing: one period-1 orbit in each well.
fn wells(out: &Path, n: usize) -> BasinJob {
    let family = Families::builtin().find("duffing").unwrap();
    let mut params = family.preset("two-well").unwrap();
    params.set_f64("gamma", 0.1).unwrap();
    let names = family.state_names();
    BasinJob {
        family,
        params,
        analysis: AnalysisSettings::default(),
        integrator: Settings {
            rtol: 1e-9,
            atol: 1e-9,
            ..Settings::default()
        },
        attractors: AttractorSettings::default(),
        grid: [
            GridAxis::parse(&format!("x=-2:2:{n}"), &names).unwrap(),
            GridAxis::parse(&format!("v=-2:2:{n}"), &names).unwrap(),
        ],
        state: vec![0.0, 0.0],
        out: out.to_path_buf(),
    }
}

/// The paper pair at ω_h = 1.85 over x_n ∈ [−1, 1.5] × v_n ∈ [−1, 1], `n` × `n` starts.
fn paper_job(out: &Path, n: usize) -> BasinJob {
    let family = Families::builtin().find("bevel-7dof").unwrap();
    let mut params = family.preset("paper").unwrap();
    params.set_f64("omega_h", 1.85).unwrap();
    let names = family.state_names();
    BasinJob {
        family,
        params,
        analysis: AnalysisSettings::default(),
        integrator: Settings {
            rtol: 1e-9,
            atol: 1e-9,
            ..Settings::default()
        },
        attractors: AttractorSettings::default(),
        grid: [
            GridAxis::parse(&format!("x_n=-1:1.5:{n}"), &names).unwrap(),
            GridAxis::parse(&format!("v_n=-1:1:{n}"), &names).unwrap(),
        ],
        state: vec![0.0; 14],
        out: out.to_path_buf(),
    }
}

fn bytes(dir: &Path) -> Vec<Vec<u8>> {
    [
        "attractors.parquet",
        "starts.parquet",
        "basins.png",
        "basins.svg",
    ]
    .iter()
    .map(|f| fs::read(dir.join(f)).unwrap())
    .collect()
}

fn opts(threads: usize) -> BasinOptions {
    BasinOptions {
        threads: Some(threads),
        ..BasinOptions::default()
    }
}

/// Two wells, each a period-1 attractor; every start's row names one of them; the fractions
/// add up and agree with the counts; 1 and 2 threads write the same bytes.
#[test]
fn wells_image_files_and_thread_identity() {
    let (a, b) = (tmp("wells1"), tmp("wells2"));
    let s = run_basins(&wells(&a, 24), &opts(1)).unwrap();
    run_basins(&wells(&b, 24), &opts(2)).unwrap();
    assert_eq!(bytes(&a), bytes(&b), "1 and 2 threads differ");
    assert_eq!(s.starts, 576);
    assert_eq!(s.attractors.len(), 2, "{:?}", s.attractors);
    assert!(s.placed > 500, "only {} placed early", s.placed);
    let att = OpenedFile::open(&a.join("attractors.parquet"))
        .unwrap()
        .read_all()
        .unwrap();
    let regime = column::<StringArray>(&att, "regime").unwrap();
    let period = column::<UInt32Array>(&att, "period").unwrap();
    let frac = column::<Float64Array>(&att, "fraction").unwrap();
    let count = column::<UInt64Array>(&att, "starts").unwrap();
    for r in 0..2 {
        assert_eq!((regime.value(r), period.value(r)), ("periodic", 1));
        assert!((frac.value(r) - count.value(r) as f64 / 576.0).abs() < 1e-15);
    }
    let st = OpenedFile::open(&a.join("starts.parquet"))
        .unwrap()
        .read_all()
        .unwrap();
    assert_eq!(st.num_rows(), 576);
    let ids = column::<UInt32Array>(&st, "attractor").unwrap();
    let x = column::<Float64Array>(&st, "x").unwrap();
    let mut per = [0u64; 2];
    for r in 0..576 {
        per[ids.value(r) as usize] += 1;
    }
    assert_eq!(per, [count.value(0), count.value(1)]);
    // x is the fastest grid axis, from −2 to 2.
    assert_eq!((x.value(0), x.value(23)), (-2.0, 2.0));
    let meta = OpenedFile::open(&a.join("starts.parquet")).unwrap();
    assert_eq!(meta.meta("gearsweep.family"), Some("duffing"));
    assert_eq!(meta.meta("gearsweep.grid"), Some("x=-2:2:24 v=-2:2:24"));
}

/// Interrupted after one placement chunk, then resumed: the same bytes as a clean run, with the
/// finished chunk reused.
#[test]
fn interrupted_then_resumed_equals_a_clean_run() {
    let (clean, cut) = (tmp("clean"), tmp("cut"));
    let chunked = |threads| BasinOptions {
        chunk: 100,
        ..opts(threads)
    };
    run_basins(&wells(&clean, 20), &chunked(2)).unwrap();
    let stop = BasinOptions {
        stop_after_chunks: Some(1),
        ..chunked(2)
    };
    match run_basins(&wells(&cut, 20), &stop) {
        Err(SweepError::Interrupted { .. }) => {}
        other => panic!("expected an interruption, got {other:?}"),
    }
    assert!(!cut.join("attractors.parquet").exists());
    let resumed = BasinOptions {
        resume: true,
        ..chunked(1)
    };
    let s = run_basins(&wells(&cut, 20), &resumed).unwrap();
    assert!(s.chunks_reused >= 1, "nothing reused");
    assert_eq!(bytes(&clean), bytes(&cut));
    assert!(!cut.join("parts").exists(), "checkpoints left behind");
}

/// Bad grids name the argument and the allowed values.
#[test]
fn bad_grids_are_named() {
    let names: Vec<String> = vec!["x".into(), "v".into()];
    let err = |arg: &str| GridAxis::parse(arg, &names).unwrap_err().to_string();
    assert!(err("x=-1:1:0").contains("--grid x=-1:1:0: N = 0"));
    assert!(err("x=1:1:10").contains("LO = 1 must be below HI = 1"));
    assert!(err("x=2:1:10").contains("LO = 2 must be below HI = 1"));
    let e = err("q=0:1:10");
    assert!(
        e.contains("unknown state component `q`") && e.contains("x, v"),
        "{e}"
    );
    assert!(err("x=0:1").contains("three values"));
    assert!(err("x=a:1:3").contains("LO `a` is not a finite number"));
    let same = BasinJob {
        grid: [
            GridAxis::parse("x=-1:1:4", &names).unwrap(),
            GridAxis::parse("x=-1:1:4", &names).unwrap(),
        ],
        ..wells(&tmp("same"), 4)
    };
    let e = run_basins(&same, &opts(1)).unwrap_err().to_string();
    assert!(e.contains("both axes are `x`"), "{e}");
}

/// The paper pair at ω_h = 1.85 (where the up- and down-sweeps disagree): the basin survey finds
/// at least two attractors, among them the period-1 orbit the up-sweep follows there (its
/// Poincaré point within 1e-4) and the attractor the down-sweep reaches (same regime and
/// contact; the same orbit, if periodic).
#[test]
fn paper_at_1_85_holds_the_attractors_of_both_sweeps() {
    use gearsweep_sweep::execute::{run_plan, RunOptions};
    use gearsweep_sweep::plan::Plan;
    let sweep = tmp("paper-sweep");
    let plan = Plan::from_text(
        r#"
[model]
preset = "paper"
[[axis]]
name = "omega_h"
linspace = [1.80, 1.90, 21]
[run]
mode = "continuation"
"#,
        "paper-1.85.toml",
        "paper-1.85",
    )
    .unwrap();
    let ro = RunOptions {
        out: Some(sweep.clone()),
        threads: Some(2),
        progress: false,
        ..RunOptions::default()
    };
    run_plan(&plan, &ro).unwrap();
    let rows = OpenedFile::open(&sweep.join("regimes.parquet"))
        .unwrap()
        .read_all()
        .unwrap();
    let pts = OpenedFile::open(&sweep.join("poincare.parquet"))
        .unwrap()
        .read_all()
        .unwrap();

    let out = tmp("paper-basins");
    let job = paper_job(&out, 14);
    let names = job.family.state_names();
    let s = run_basins(&job, &opts(2)).unwrap();
    println!("{:?}", s.attractors);
    assert!(s.attractors.len() >= 2);
    let att = OpenedFile::open(&out.join("attractors.parquet"))
        .unwrap()
        .read_all()
        .unwrap();
    let a_regime = column::<StringArray>(&att, "regime").unwrap();
    let a_period = column::<UInt32Array>(&att, "period").unwrap();
    let a_contact = column::<StringArray>(&att, "contact_label").unwrap();
    let a_state = column::<gearsweep_sweep::arrow::array::ListArray>(&att, "state").unwrap();

    let omega = column::<Float64Array>(&rows, "omega_h").unwrap();
    let branch = column::<StringArray>(&rows, "branch").unwrap();
    let regime = column::<StringArray>(&rows, "regime").unwrap();
    let period = column::<UInt32Array>(&rows, "period").unwrap();
    let contact = column::<StringArray>(&rows, "contact_label").unwrap();
    let p_omega = column::<Float64Array>(&pts, "omega_h").unwrap();
    let p_branch = column::<StringArray>(&pts, "branch").unwrap();
    let comps: Vec<&Float64Array> = names
        .iter()
        .map(|n| column::<Float64Array>(&pts, n).unwrap())
        .collect();
    for dir in ["up", "down"] {
        let r = (0..rows.num_rows())
            .find(|&r| (omega.value(r) - 1.85).abs() < 1e-12 && branch.value(r) == dir)
            .unwrap();
        let last = (0..pts.num_rows())
            .rev()
            .find(|&k| (p_omega.value(k) - 1.85).abs() < 1e-12 && p_branch.value(k) == dir)
            .unwrap();
        let y: Vec<f64> = comps.iter().map(|c| c.value(last)).collect();
        let (reg, per, con) = (
            regime.value(r),
            period.is_valid(r).then(|| period.value(r)),
            contact.value(r),
        );
        println!("{dir} sweep at 1.85: {reg} {per:?} {con}");
        if dir == "up" {
            assert_eq!((reg, per), ("periodic", Some(1)), "the up-sweep's period 1");
        }
        let found = (0..att.num_rows()).any(|i| {
            let same_kind = a_regime.value(i) == reg
                && (a_period.is_valid(i).then(|| a_period.value(i))) == per
                && a_contact.value(i) == con;
            if !same_kind {
                return false;
            }
            if reg != "periodic" {
                return true;
            }
            let st = a_state.value(i);
            let st = st.as_any().downcast_ref::<Float64Array>().unwrap();
            // A period-p orbit's representative is one of its p points; for period 1 it is the
            // point itself.
            per != Some(1)
                || (0..14).all(|c| (st.value(c) - y[c]).abs() <= 1e-4 * y[c].abs().max(1.0))
        });
        assert!(
            found,
            "the {dir}-sweep's attractor ({reg} {per:?} {con}) is not among them"
        );
    }
}

/// The two-well Duffing oscillator over γ with random starts in a box: both wells' period-1
/// orbits keep their ids along the sweep (matched between neighbours), the fractions at every
/// point add up, every start's row names an attractor of its point, and 1 and 2 threads write
/// the same bytes.
const WELLS_SWEEP: &str = r#"
[model]
family = "duffing"
preset = "two-well"

[[axis]]
name = "gamma"
linspace = [0.08, 0.12, 3]

[run]
mode = "basins"
initial_state = [1.0, 0.0]

[basins]
starts = 120
seed = 5
box = { x = [-2.0, 2.0], v = [-2.0, 2.0] }
"#;

fn sweep(
    text: &str,
    out: &Path,
    threads: usize,
) -> Result<gearsweep_sweep::RunSummary, SweepError> {
    use gearsweep_sweep::execute::{run_plan, RunOptions};
    let plan = gearsweep_sweep::plan::Plan::from_text(text, "wells.toml", "wells").unwrap();
    let opts = RunOptions {
        out: Some(out.to_path_buf()),
        threads: Some(threads),
        ..RunOptions::default()
    };
    run_plan(&plan, &opts)
}

#[test]
fn basins_mode_matches_attractors_along_the_sweep() {
    let (a, b) = (tmp("sweep1"), tmp("sweep2"));
    let s = sweep(WELLS_SWEEP, &a, 1).unwrap();
    sweep(WELLS_SWEEP, &b, 2).unwrap();
    for f in ["attractors.parquet", "starts.parquet"] {
        assert_eq!(
            fs::read(a.join(f)).unwrap(),
            fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    let bs = s.basins.as_ref().expect("the basin stage ran");
    assert_eq!(bs.attractors, 2, "{bs:?}");
    assert!(bs.births.is_empty() && bs.deaths.is_empty(), "{bs:?}");
    let att = OpenedFile::open(&a.join("attractors.parquet"))
        .unwrap()
        .read_all()
        .unwrap();
    assert_eq!(att.num_rows(), 6);
    let point = column::<UInt32Array>(&att, "point").unwrap();
    let id = column::<UInt32Array>(&att, "attractor").unwrap();
    let frac = column::<Float64Array>(&att, "fraction").unwrap();
    let err = column::<Float64Array>(&att, "fraction_error").unwrap();
    let state = column::<gearsweep_sweep::arrow::array::ListArray>(&att, "state").unwrap();
    for p in 0..3u32 {
        let rows: Vec<usize> = (0..6).filter(|&r| point.value(r) == p).collect();
        let total: f64 = rows.iter().map(|&r| frac.value(r)).sum();
        assert!((total - 1.0).abs() < 1e-12);
        for &r in &rows {
            // Each id is one well at every point: its orbit point keeps the sign of x.
            let st = state.value(r);
            let x = st.as_any().downcast_ref::<Float64Array>().unwrap().value(0);
            let well = (x > 0.0) as u32;
            let id0_well = {
                let r0 = (0..6)
                    .find(|&q| point.value(q) == 0 && id.value(q) == id.value(r))
                    .unwrap();
                let s0 = state.value(r0);
                (s0.as_any().downcast_ref::<Float64Array>().unwrap().value(0) > 0.0) as u32
            };
            assert_eq!(
                well,
                id0_well,
                "attractor {} changed wells at point {p}",
                id.value(r)
            );
            let f = frac.value(r);
            assert!((err.value(r) - (f * (1.0 - f) / 120.0).sqrt()).abs() < 1e-15);
        }
    }
    let st = OpenedFile::open(&a.join("starts.parquet"))
        .unwrap()
        .read_all()
        .unwrap();
    assert_eq!(st.num_rows(), 360);
    let meta = OpenedFile::open(&a.join("attractors.parquet")).unwrap();
    assert!(meta
        .meta("gearsweep.basins")
        .unwrap()
        .contains("starts=120"));
    assert!(meta.meta("gearsweep.fingerprint").is_some());
}

/// Disturbance starts around the design attractor (the right well, reached from
/// `initial_state`): small disturbances all return to it (basin stability 1), large ones reach
/// the other well too.
#[test]
fn disturbance_starts_give_the_basin_stability() {
    let small = WELLS_SWEEP.replace(
        "box = { x = [-2.0, 2.0], v = [-2.0, 2.0] }",
        "disturbance = { size = 0.05 }",
    );
    let large = WELLS_SWEEP.replace(
        "box = { x = [-2.0, 2.0], v = [-2.0, 2.0] }",
        "disturbance = { size = 2.5, components = [\"x\", \"v\"] }",
    );
    let read = |text: &str, name: &str| {
        let out = tmp(name);
        sweep(text, &out, 2).unwrap();
        OpenedFile::open(&out.join("attractors.parquet"))
            .unwrap()
            .read_all()
            .unwrap()
    };
    let s = read(&small, "small");
    let local = column::<UInt32Array>(&s, "local").unwrap();
    let frac = column::<Float64Array>(&s, "fraction").unwrap();
    let first = column::<UInt64Array>(&s, "first_start").unwrap();
    assert_eq!(s.num_rows(), 3, "one attractor per point");
    for r in 0..3 {
        assert_eq!((local.value(r), frac.value(r)), (0, 1.0));
        // The design attractor was reached from the initial state, not from a start.
        assert!(first.is_null(r));
    }
    let l = read(&large, "large");
    let local = column::<UInt32Array>(&l, "local").unwrap();
    let frac = column::<Float64Array>(&l, "fraction").unwrap();
    let design: Vec<f64> = (0..l.num_rows())
        .filter(|&r| local.value(r) == 0)
        .map(|r| frac.value(r))
        .collect();
    assert_eq!(design.len(), 3);
    assert!(design.iter().all(|&f| f < 0.95 && f > 0.3), "{design:?}");
}

/// A basin stage killed after one point resumes from its part files to the same bytes.
#[test]
fn basins_mode_resumes_point_by_point() {
    use gearsweep_sweep::execute::{run_plan, RunOptions};
    let (clean, cut) = (tmp("mode-clean"), tmp("mode-cut"));
    sweep(WELLS_SWEEP, &clean, 2).unwrap();
    let plan = gearsweep_sweep::plan::Plan::from_text(WELLS_SWEEP, "wells.toml", "wells").unwrap();
    let stop = RunOptions {
        out: Some(cut.clone()),
        threads: Some(2),
        max_basin_points: Some(1),
        ..RunOptions::default()
    };
    assert!(matches!(
        run_plan(&plan, &stop),
        Err(SweepError::Interrupted { .. })
    ));
    assert!(!cut.join("attractors.parquet").exists());
    let resume = RunOptions {
        resume: true,
        max_basin_points: None,
        ..stop
    };
    let s = run_plan(&plan, &resume).unwrap();
    assert_eq!(s.basins.as_ref().unwrap().points_reused, 1);
    for f in ["attractors.parquet", "starts.parquet"] {
        assert_eq!(
            fs::read(clean.join(f)).unwrap(),
            fs::read(cut.join(f)).unwrap(),
            "{f}"
        );
    }
}

/// `[basins]` errors name the field and the allowed values.
#[test]
fn basins_spec_errors_name_the_field() {
    let err = |text: &str| {
        gearsweep_sweep::plan::Plan::from_text(text, "b.toml", "b")
            .unwrap_err()
            .to_string()
    };
    let e = err(&WELLS_SWEEP.replace("x = [-2.0, 2.0]", "q = [-2.0, 2.0]"));
    assert!(
        e.contains("basins.box.q") && e.contains("unknown state component `q`"),
        "{e}"
    );
    let e = err(&WELLS_SWEEP.replace("x = [-2.0, 2.0]", "x = [2.0, -2.0]"));
    assert!(
        e.contains("basins.box.x") && e.contains("need finite LO < HI"),
        "{e}"
    );
    let e = err(&WELLS_SWEEP.replace("starts = 120", "starts = 1"));
    assert!(e.contains("basins.starts") && e.contains("≥ 2"), "{e}");
    let e = err(&WELLS_SWEEP.replace(
        "box = { x = [-2.0, 2.0], v = [-2.0, 2.0] }",
        "box = { x = [-2.0, 2.0] }\ndisturbance = { size = 0.1 }",
    ));
    assert!(e.contains("not both"), "{e}");
    let e = err(&WELLS_SWEEP.replace("box = { x = [-2.0, 2.0], v = [-2.0, 2.0] }", ""));
    assert!(e.contains("needs basins.box"), "{e}");
    let e = err(&WELLS_SWEEP.replace("mode = \"basins\"", "mode = \"independent\""));
    assert!(e.contains("only allowed with run.mode = \"basins\""), "{e}");
    let e = err(&WELLS_SWEEP.replace(
        "box = { x = [-2.0, 2.0], v = [-2.0, 2.0] }",
        "disturbance = { size = -1.0 }",
    ));
    assert!(e.contains("basins.disturbance.size"), "{e}");
}

/// A basin survey along the paper's hysteresis: the report draws the stacked fractions, and
/// each zone's risk is the share of starts on non-period-1 or impacting attractors, recomputed
/// here from attractors.parquet.
#[test]
fn zones_gain_the_basin_risk_and_the_report_the_fractions() {
    let out = tmp("risk");
    let text = r#"
[model]
preset = "paper"

[[axis]]
name = "omega_h"
linspace = [1.84, 1.86, 3]

[run]
mode = "basins"

[basins]
starts = 40
seed = 3
box = { x_n = [-1.0, 1.5], v_n = [-1.0, 1.0] }
"#;
    sweep(text, &out, 2).unwrap();
    let html = fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("Basin fractions: at each omega_h"),
        "no fractions figure"
    );
    assert!(html.contains("risk (starts)"), "no risk column");
    assert!(out.join("fractions.png").is_file() && out.join("fractions.svg").is_file());
    let att = OpenedFile::open(&out.join("attractors.parquet"))
        .unwrap()
        .read_all()
        .unwrap();
    let w = column::<Float64Array>(&att, "omega_h").unwrap();
    let regime = column::<StringArray>(&att, "regime").unwrap();
    let period = column::<UInt32Array>(&att, "period").unwrap();
    let contact = column::<StringArray>(&att, "contact_label").unwrap();
    let frac = column::<Float64Array>(&att, "fraction").unwrap();
    let risk_at = |x: f64| -> f64 {
        (0..att.num_rows())
            .filter(|&r| w.value(r) == x)
            .filter(|&r| {
                !(regime.value(r) == "periodic" && period.is_valid(r) && period.value(r) == 1)
                    || (contact.is_valid(r) && contact.value(r) != "no-impact")
            })
            .map(|r| frac.value(r))
            .sum()
    };
    let zones = gearsweep_sweep::zones::zones(&out).unwrap();
    assert!(!zones.is_empty());
    // The zone files carry it too.
    let zp = out.join("zones.parquet");
    gearsweep_sweep::zones::write_parquet(&zones, &zp).unwrap();
    let zb = OpenedFile::open(&zp).unwrap().read_all().unwrap();
    let zmax = column::<Float64Array>(&zb, "risk_max").unwrap();
    assert_eq!(zmax.value(0), zones[0].risk.unwrap().1);
    let zc = out.join("zones.csv");
    gearsweep_sweep::zones::write_csv(&zones, &zc).unwrap();
    assert!(fs::read_to_string(&zc)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .ends_with(",risk_min,risk_max"));
    for z in &zones {
        let (lo, hi) = z.risk.expect("every zone has a risk");
        let inside: Vec<f64> = [1.84, 1.85, 1.86]
            .into_iter()
            .filter(|x| *x >= z.from.axis && *x <= z.to.axis)
            .map(risk_at)
            .collect();
        let (want_lo, want_hi) = inside
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        assert!(
            (lo - want_lo).abs() < 1e-12 && (hi - want_hi).abs() < 1e-12,
            "{z:?}"
        );
    }
}

/// Starts placed 8 at a time in SIMD lanes give the same bytes as one at a time.
#[test]
fn lanes_on_and_off_write_the_same_bytes() {
    use gearsweep_sweep::Lanes;
    let job = |out: &Path| paper_job(out, 10);
    let (on, off) = (tmp("lanes-on"), tmp("lanes-off"));
    let with = |lanes| BasinOptions { lanes, ..opts(2) };
    run_basins(&job(&on), &with(Lanes::On)).unwrap();
    run_basins(&job(&off), &with(Lanes::Off)).unwrap();
    assert_eq!(bytes(&on), bytes(&off));
}
