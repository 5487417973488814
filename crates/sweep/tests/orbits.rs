//! `mode = "orbits"` end to end: a sweep, its periodic attractors followed as branches, and
//! `orbits.parquet` and `bifurcations.parquet` with their metadata.

use std::fs;
use std::path::PathBuf;

use gearsweep_sweep::arrow::array::{
    Array, BooleanArray, Float64Array, ListArray, StringArray, UInt32Array,
};
use gearsweep_sweep::execute::{run_plan, RunOptions};
use gearsweep_sweep::output::{column, OpenedFile};
use gearsweep_sweep::plan::Plan;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearsweep-orbits-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

/// The two-well Duffing oscillator over γ ∈ [0.18, 0.30] (Jordan & Smith's cascade).
pub(crate) const DUFFING: &str = r#"
[model]
family = "duffing"
preset = "two-well"

[[axis]]
name = "gamma"
linspace = [0.18, 0.30, 13]

[run]
mode = "orbits"
initial_state = [1.0, 0.0]

[orbits]
depth = 2
"#;

fn run(text: &str, out: &std::path::Path, threads: usize) -> gearsweep_sweep::RunSummary {
    let plan = Plan::from_text(text, "orbits.toml", "orbits").unwrap();
    let opts = RunOptions {
        out: Some(out.to_path_buf()),
        threads: Some(threads),
        progress: false,
        ..RunOptions::default()
    };
    run_plan(&plan, &opts).unwrap()
}

/// The cascade's first doublings are located where the solver's own continuation puts them
/// (crates/solver/tests/continuation.rs: γ = 0.2655818, 0.2866932), each followed onto its
/// child branch; every row's `stable` and `floquet_max` agree with its multipliers; both files
/// carry the run's metadata; and the results do not depend on the thread count.
#[test]
fn duffing_orbits_locate_the_cascade_and_write_both_files() {
    let out = tmp("duffing");
    let s = run(DUFFING, &out, 2);
    let o = s.orbits.as_ref().expect("the orbit stage ran");
    assert!(o.skipped.is_empty(), "{:?}", o.skipped);
    for f in ["orbits.parquet", "bifurcations.parquet"] {
        let file = OpenedFile::open(&out.join(f)).unwrap();
        assert_eq!(file.meta("gearsweep.family"), Some("duffing"), "{f}");
        assert!(file
            .meta("gearsweep.spec")
            .unwrap()
            .contains("mode = \"orbits\""));
        assert!(file.meta("gearsweep.fingerprint").is_some());
    }

    let b = OpenedFile::open(&out.join("bifurcations.parquet"))
        .unwrap()
        .read_all()
        .unwrap();
    let kind = column::<StringArray>(&b, "type").unwrap();
    let gamma = column::<Float64Array>(&b, "gamma").unwrap();
    let period = column::<UInt32Array>(&b, "period").unwrap();
    let detail = column::<StringArray>(&b, "detail").unwrap();
    let error = column::<Float64Array>(&b, "error").unwrap();
    let mut doublings: Vec<(u32, f64, String)> = (0..b.num_rows())
        .filter(|&i| kind.value(i) == "period-doubling")
        .map(|i| (period.value(i), gamma.value(i), detail.value(i).to_string()))
        .collect();
    doublings.sort_by(|a, b| a.1.total_cmp(&b.1));
    doublings.dedup_by(|a, b| a.0 == b.0 && (a.1 - b.1).abs() < 1e-7);
    assert!(doublings.len() >= 2, "{doublings:?}");
    assert_eq!(doublings[0].0, 1);
    assert!((doublings[0].1 - 0.2655818).abs() < 1e-6, "{doublings:?}");
    assert!(
        doublings[0].2.starts_with("followed on branch"),
        "{doublings:?}"
    );
    assert_eq!(doublings[1].0, 2);
    assert!((doublings[1].1 - 0.2866932).abs() < 1e-6, "{doublings:?}");
    for i in 0..b.num_rows() {
        assert!(error.value(i) < 1e-8, "row {i}: {}", error.value(i));
    }

    let r = OpenedFile::open(&out.join("orbits.parquet"))
        .unwrap()
        .read_all()
        .unwrap();
    let stable = column::<BooleanArray>(&r, "stable").unwrap();
    let fmax = column::<Float64Array>(&r, "floquet_max").unwrap();
    let modulus = column::<ListArray>(&r, "multiplier_modulus").unwrap();
    let section = column::<ListArray>(&r, "section_points").unwrap();
    let period = column::<UInt32Array>(&r, "period").unwrap();
    let branch = column::<UInt32Array>(&r, "branch").unwrap();
    let parent = column::<UInt32Array>(&r, "parent").unwrap();
    let x = column::<Float64Array>(&r, "x").unwrap();
    assert!(r.num_rows() > 20, "{} rows", r.num_rows());
    // A followed doubling's `child` is the branch of twice its period whose parent it is, and
    // its `detail` says so.
    let child = column::<UInt32Array>(&b, "child").unwrap();
    let bif_branch = column::<UInt32Array>(&b, "branch").unwrap();
    let mut followed = 0;
    for i in (0..b.num_rows()).filter(|&i| child.is_valid(i)) {
        assert_eq!(kind.value(i), "period-doubling", "row {i}");
        let c = child.value(i);
        let p2 = 2 * column::<UInt32Array>(&b, "period").unwrap().value(i);
        let new_branch = detail.value(i) == format!("followed on branch {c} (period {p2})");
        assert!(
            new_branch || detail.value(i) == format!("rejoined by branch {c} (period {p2})"),
            "{}",
            detail.value(i)
        );
        let rows: Vec<usize> = (0..r.num_rows())
            .filter(|&j| branch.value(j) == c)
            .collect();
        assert!(!rows.is_empty(), "branch {c}");
        for j in rows {
            assert_eq!(period.value(j), p2, "branch {c}'s period");
            if new_branch {
                assert_eq!(parent.value(j), bif_branch.value(i), "branch {c}'s parent");
            }
        }
        followed += usize::from(new_branch);
    }
    assert!(followed >= 2, "{followed} doublings followed");
    for i in 0..r.num_rows() {
        let m = modulus.value(i);
        let m = m.as_any().downcast_ref::<Float64Array>().unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(fmax.value(i), m.value(0));
        assert_eq!(stable.value(i), m.value(0) < 1.0);
        let pts = section.value(i);
        let pts = pts.as_any().downcast_ref::<Float64Array>().unwrap();
        assert_eq!(pts.len(), 2 * period.value(i) as usize);
        assert_eq!(pts.value(0), x.value(i));
        if period.value(i) == 2 {
            assert!(parent.is_valid(i), "a doubled branch names its parent");
            assert!(parent.value(i) < branch.value(i));
        }
    }

    // Same numbers on one thread.
    let one = tmp("duffing-1");
    run(DUFFING, &one, 1);
    for f in ["orbits.parquet", "bifurcations.parquet"] {
        let a = OpenedFile::open(&out.join(f)).unwrap().read_all().unwrap();
        let b = OpenedFile::open(&one.join(f)).unwrap().read_all().unwrap();
        assert_eq!(a, b, "{f}");
    }

    // The speed ranges to avoid start at the located doubling, not at the grid point after it:
    // the sweep leaves period 1 between γ = 0.26 and 0.27, the doubling sits at 0.2655818.
    let zones = gearsweep_sweep::zones::zones(&out).unwrap();
    let up = zones
        .iter()
        .find(|z| z.branch == "up")
        .expect("an up-sweep zone");
    assert!((up.from.axis - 0.27).abs() < 1e-12, "{up:?}");
    let pd: Vec<_> = up
        .edges_below
        .iter()
        .filter(|e| e.kind == "period-doubling" && e.period == 1)
        .collect();
    assert_eq!(pd.len(), 1, "{:?}", up.edges_below);
    assert!((pd[0].at - 0.2655818).abs() < 2e-7, "{:?}", pd[0]);
    let table = gearsweep_sweep::zones::ZoneTable(&zones).to_string();
    assert!(
        table.contains("located edge from: period-doubling (period 1) at 0.26558"),
        "{table}"
    );
    let csv = out.join("zones.csv");
    gearsweep_sweep::zones::write_csv(&zones, &csv).unwrap();
    let text = fs::read_to_string(&csv).unwrap();
    assert!(
        text.lines()
            .next()
            .unwrap()
            .ends_with(",edge_below,edge_above"),
        "{text}"
    );
    assert!(
        text.contains("period-doubling (period 1) at 0.2655818"),
        "{text}"
    );
    let _ = fs::remove_dir_all(&out);
    let _ = fs::remove_dir_all(&one);
}

/// Bad `[orbits]` input names the field and the allowed range.
#[test]
fn orbits_spec_errors_name_the_field() {
    let bad = |text: &str, field: &str, needle: &str| {
        let e = Plan::from_text(text, "bad.toml", "bad").unwrap_err();
        assert_eq!(e.field, field, "{e}");
        assert!(e.to_string().contains(needle), "{e}");
        assert!(e.to_string().contains("bad.toml"), "{e}");
    };
    bad(
        &DUFFING.replace("depth = 2", "depth = -1"),
        "orbits.depth",
        "≥ 0",
    );
    bad(
        &DUFFING.replace("depth = 2", "step = 0.0"),
        "orbits.step",
        "> 0",
    );
    bad(
        &DUFFING.replace("depth = 2", "starts = [{ at = 0.5 }]"),
        "orbits.starts[0].at",
        "[0.18, 0.3]",
    );
    bad(
        &DUFFING.replace("depth = 2", "starts = [{ at = 0.2, period = 0 }]"),
        "orbits.starts[0].period",
        "1..=",
    );
    bad(
        &DUFFING.replace("mode = \"orbits\"", "mode = \"independent\""),
        "orbits",
        "only allowed",
    );
    let two = DUFFING.replace(
        "[run]",
        "[[axis]]\nname = \"delta\"\nvalues = [0.3, 0.4]\n\n[run]",
    );
    bad(&two, "axis", "one [[axis]]");
}

/// Given starts seed only from there: the period-1 attractor at γ = 0.2.
#[test]
fn given_starts_seed_the_branches() {
    let out = tmp("starts");
    let text = DUFFING.replace("depth = 2", "depth = 0\nstarts = [{ at = 0.2 }]");
    let s = run(&text, &out, 2);
    let o = s.orbits.as_ref().unwrap();
    assert_eq!(o.branches, 1, "{o:?}");
    assert!(o
        .bifurcations
        .iter()
        .any(|b| b.0 == "period-doubling" && (b.1 - 0.2655818).abs() < 1e-6));
    let _ = fs::remove_dir_all(&out);
}

/// A sharded `mode = "orbits"` run computes the sweep in its shards and leaves the orbit stage
/// (which reads the whole sweep) to `merge`, which runs it from the spec in the shards'
/// metadata: the merged folder has the same branches and bifurcations as an unsharded run, row
/// for row.
#[test]
fn merging_a_sharded_orbits_run_follows_the_orbits() {
    let (whole, sharded) = (tmp("whole"), tmp("sharded"));
    let s = run(DUFFING, &whole, 2);
    assert!(s.orbits.is_some());
    let plan = Plan::from_text(DUFFING, "orbits.toml", "orbits").unwrap();
    for k in 1..=2 {
        let opts = RunOptions {
            out: Some(sharded.clone()),
            threads: Some(1),
            shard: Some((k, 2)),
            ..RunOptions::default()
        };
        let s = run_plan(&plan, &opts).unwrap();
        assert!(s.orbits.is_none(), "a shard does only the sweep");
        assert!(!sharded.join("orbits.parquet").exists());
    }
    let opts = RunOptions {
        threads: Some(2),
        ..RunOptions::default()
    };
    let m = gearsweep_sweep::merge_with(&sharded, &opts).unwrap();
    let o = m.orbits.as_ref().expect("the merge ran the orbit stage");
    assert_eq!(o.skipped, s.orbits.as_ref().unwrap().skipped);
    for f in [
        "regimes.parquet",
        "poincare.parquet",
        "orbits.parquet",
        "bifurcations.parquet",
    ] {
        let a = OpenedFile::open(&whole.join(f))
            .unwrap()
            .read_all()
            .unwrap();
        let b = OpenedFile::open(&sharded.join(f))
            .unwrap()
            .read_all()
            .unwrap();
        assert!(a.num_rows() > 0, "{f}");
        // (The merged files' metadata also names the shards.)
        assert_eq!(a.schema().fields(), b.schema().fields(), "{f}");
        assert_eq!(a.columns(), b.columns(), "{f}");
    }
    // Without the stage's options the merge still runs it (all cores, quiet).
    let again = tmp("again");
    for k in 1..=2 {
        let opts = RunOptions {
            out: Some(again.clone()),
            shard: Some((k, 2)),
            ..RunOptions::default()
        };
        run_plan(&plan, &opts).unwrap();
    }
    assert!(gearsweep_sweep::merge(&again).unwrap().orbits.is_some());
    for d in [whole, sharded, again] {
        let _ = fs::remove_dir_all(d);
    }
}

/// The Duffing family under another name: a researcher's own family, which the builtin set
/// that `gearsweep merge` reads specs with does not have.
struct OwnDuffing(Box<dyn gearsweep_solver::model::family::Family>);

impl gearsweep_solver::model::family::Family for OwnDuffing {
    fn name(&self) -> &str {
        "own-duffing"
    }
    fn about(&self) -> &str {
        "the Duffing family, renamed"
    }
    fn table(&self) -> &'static [gearsweep_solver::model::family::Parameter] {
        self.0.table()
    }
    fn table_presets(&self) -> &'static [gearsweep_solver::model::family::TablePreset] {
        self.0.table_presets()
    }
    fn state_names(&self) -> Vec<String> {
        self.0.state_names()
    }
    fn build(
        &self,
        p: &dyn gearsweep_solver::model::family::Params,
    ) -> Result<gearsweep_solver::model::family::Built, gearsweep_solver::model::params::ParamError>
    {
        self.0.build(p)
    }
}

/// Shards of an orbits run of a family the merge cannot read back: the merge writes the
/// merged files and then says, as an error, that the orbit stage could not run (instead of
/// finishing quietly without it).
#[test]
fn merging_shards_of_an_unknown_family_says_the_orbit_stage_cannot_run() {
    let duffing = gearsweep_solver::model::family::builtin()
        .into_iter()
        .find(|f| f.name() == "duffing")
        .unwrap();
    let families = gearsweep_sweep::families::Families::builtin().with(OwnDuffing(duffing));
    let text = DUFFING.replace("family = \"duffing\"", "family = \"own-duffing\"");
    let plan = Plan::from_text_with(&text, "own.toml", "own", &families).unwrap();
    let dir = tmp("own-family");
    for k in 1..=2 {
        let opts = RunOptions {
            out: Some(dir.clone()),
            threads: Some(1),
            shard: Some((k, 2)),
            ..RunOptions::default()
        };
        run_plan(&plan, &opts).unwrap();
    }
    let e = gearsweep_sweep::merge(&dir).unwrap_err().to_string();
    assert!(e.contains("orbits or basins stage cannot run"), "{e}");
    assert!(e.contains("own-duffing"), "{e}");
    assert!(dir.join("regimes.parquet").exists() && dir.join("poincare.parquet").exists());
    let _ = fs::remove_dir_all(&dir);
}
