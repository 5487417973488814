//! Every shipped spec validates; bad specs are rejected with the file, the line and the field.

use std::path::{Path, PathBuf};

use gearsweep_sweep::plan::{self, Branch, Mode, Plan, SpecSource};
use gearsweep_sweep::SpecError;

fn sweeps_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sweeps")
}

fn check(text: &str) -> Result<Plan, SpecError> {
    Plan::from_text(text, "bad.toml", "bad")
}

fn err(text: &str) -> SpecError {
    match check(text) {
        Ok(_) => panic!("accepted a bad spec:\n{text}"),
        Err(e) => e,
    }
}

const AXIS: &str = "[[axis]]\nname = \"omega_h\"\nlinspace = [1.5, 2.5, 3]\n";

#[test]
fn every_shipped_spec_validates() {
    let mut names = Vec::new();
    for e in std::fs::read_dir(sweeps_dir()).expect("sweeps/ exists") {
        let path = e.expect("entry").path();
        let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
        if path.extension().is_some_and(|x| x == "toml") && stem.starts_with("regression-") {
            // A regression spec for `gearsweep check`, not a sweep: validated by its own rules.
            let cases = gearsweep_sweep::check::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(!cases.is_empty(), "{} has no points", path.display());
            names.push(stem);
        } else if path.extension().is_some_and(|x| x == "toml") {
            let plan = plan::validate(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(plan.n_points() > 0);
            // Each ships a comment header documenting it.
            assert!(
                plan.text.starts_with("# "),
                "{} has no header",
                path.display()
            );
            names.push(path.file_stem().unwrap().to_string_lossy().into_owned());
        }
    }
    names.sort();
    for must in [
        "backlash",
        "map-omega-b",
        "paper",
        "physical-automotive",
        "smoke",
        "wide",
    ] {
        assert!(
            names.iter().any(|n| n == must),
            "sweeps/{must}.toml missing"
        );
    }
}

#[test]
fn the_embedded_default_is_sweeps_paper_toml() {
    let file = std::fs::read_to_string(sweeps_dir().join("paper.toml")).unwrap();
    assert_eq!(plan::DEFAULT_SPEC, file);
    let p = plan::load(&SpecSource::Default).unwrap();
    assert_eq!(p.out_dir, PathBuf::from("gearsweep-out/paper"));
    assert_eq!(p.mode, Mode::Continuation);
    let w = &p.axes[0].values;
    assert_eq!((w.len(), w[0], w[200]), (201, 1.5, 2.5));
    // Fine enough for the cascade near 1.96–2.03: at least 10 points in that window.
    assert!(w.iter().filter(|x| (1.96..=2.03).contains(*x)).count() >= 10);
}

#[test]
fn paper_plan_has_an_up_and_a_down_chain() {
    let p = plan::load(&SpecSource::Default).unwrap();
    assert_eq!(p.n_chains(), 2);
    let up = p.tasks(0);
    let down = p.tasks(1);
    assert_eq!(up.len(), 201);
    assert_eq!(
        (up[0].point, up[0].branch, up[0].continued),
        (0, Branch::Up, false)
    );
    assert!(up[1].continued);
    assert_eq!((down[0].point, down[0].branch), (200, Branch::Down));
    assert_eq!(down[200].point, 0);
}

#[test]
fn two_axes_enumerate_first_axis_fastest() {
    let p = check(&format!(
        "{AXIS}[[axis]]\nname = \"b\"\nvalues = [0.2, 0.3]\n[run]\nmode = \"continuation\"\n"
    ))
    .unwrap();
    assert_eq!(p.n_points(), 6);
    assert_eq!(p.axis_values(4), vec![2.0, 0.3]);
    let params = p.bevel_at(4).unwrap();
    assert_eq!((params.omega_h, params.b), (2.0, 0.3));
    // Rows × directions.
    assert_eq!(p.n_chains(), 4);
    let pts: Vec<usize> = p.tasks(3).iter().map(|t| t.point).collect();
    assert_eq!(pts, vec![5, 4, 3]);
}

#[test]
fn shards_tile_the_chains() {
    let p = check(&format!(
        "{AXIS}[[axis]]\nname = \"b\"\nlinspace = [0.2, 0.3, 7]\n"
    ))
    .unwrap();
    let n = p.n_chains();
    assert_eq!(n, 21);
    let mut next = 0;
    for k in 1..=4 {
        let r = p.shard_range(k, 4);
        assert_eq!(r.start, next);
        assert!(r.len() == 5 || r.len() == 6);
        next = r.end;
    }
    assert_eq!(next, n);
}

#[test]
fn multistart_states_are_seeded_and_start_zero_is_the_initial_state() {
    let text = format!("{AXIS}[run]\nmode = \"multistart\"\nstarts = 3\nseed = 7\nspread = 0.5\n");
    let p = check(&text).unwrap();
    assert_eq!(p.n_chains(), 9);
    assert_eq!(p.start_state(1, Branch::Start(0)), vec![0.0; 14]);
    let a = p.start_state(1, Branch::Start(2));
    assert_eq!(a, check(&text).unwrap().start_state(1, Branch::Start(2)));
    assert_ne!(a, p.start_state(2, Branch::Start(2)));
    assert!(a.iter().all(|x| x.abs() <= 0.5) && a.iter().any(|x| *x != 0.0));
    let other = check(&text.replace("seed = 7", "seed = 8")).unwrap();
    assert_ne!(a, other.start_state(1, Branch::Start(2)));
}

/// `[analysis] orbit_check` chooses the analysis's orbit check, `exponents` by default.
#[test]
fn orbit_check_is_read_from_the_spec() {
    use gearsweep_solver::classify::OrbitCheck;
    let plan = check(AXIS).unwrap();
    assert_eq!(plan.analysis.orbit_check, OrbitCheck::Exponents);
    for (word, want) in [
        ("exponents", OrbitCheck::Exponents),
        ("verify", OrbitCheck::Verify),
        ("off", OrbitCheck::Off),
    ] {
        let plan = check(&format!("{AXIS}[analysis]\norbit_check = \"{word}\"\n")).unwrap();
        assert_eq!(plan.analysis.orbit_check, want, "{word}");
        assert_eq!(want.name(), word);
    }
}

#[test]
fn the_handover_rule_is_read_from_the_spec() {
    use gearsweep_solver::classify::HandoverRule;
    assert_eq!(check(AXIS).unwrap().analysis.handover, HandoverRule::Final);
    for (word, want) in [
        ("final", HandoverRule::Final),
        ("transient", HandoverRule::TransientEnd),
    ] {
        let plan = check(&format!("{AXIS}[analysis]\nhandover = \"{word}\"\n")).unwrap();
        assert_eq!(plan.analysis.handover, want, "{word}");
        assert_eq!(want.name(), word);
    }
    let e = check(&format!("{AXIS}[analysis]\nhandover = \"early\"\n"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("analysis.handover") && e.contains("transient"),
        "{e}"
    );
}

#[test]
fn logspace_and_values() {
    let p = check("[[axis]]\nname = \"zeta_h\"\nlogspace = [0.01, 1.0, 3]\n").unwrap();
    let v = &p.axes[0].values;
    assert_eq!((v[0], v[2]), (0.01, 1.0));
    assert!((v[1] - 0.1).abs() < 1e-15);
}

/// Bad specs: (text, field named, words that must appear, line).
#[test]
fn bad_specs_name_the_field_and_line() {
    let cases: Vec<(String, &str, &[&str], Option<usize>)> = vec![
        (
            format!("{AXIS}[run]\nmode = \"continuation\"\nbogus = 1\n"),
            "bogus",
            &["unknown field"],
            Some(6),
        ),
        (
            "[[axis]]\nname = \"omega_h\"\nlinspace = [1.5, 2.5, 0]\n".into(),
            "axis[0].linspace",
            &["empty range"],
            Some(3),
        ),
        (
            "[[axis]]\nname = \"omega_h\"\nlinspace = [1.5, 2.5, 100000000000]\n".into(),
            "axis[0].linspace",
            &["too many values", "n = 100000000000", "1..=10000000"],
            Some(3),
        ),
        (
            "[[axis]]\nname = \"omega_h\"\nvalues = []\n".into(),
            "axis[0].values",
            &["empty range"],
            Some(3),
        ),
        (
            "[[axis]]\nname = \"omega_h\"\nlinspace = [2.0, 2.0, 5]\n".into(),
            "axis[0].linspace",
            &["empty range"],
            Some(3),
        ),
        (
            format!("{AXIS}[integrator]\nrtol = -1e-9\n"),
            "integrator.rtol",
            &["> 0"],
            Some(5),
        ),
        (
            format!("{AXIS}[integrator]\natol = 0.0\n"),
            "integrator.atol",
            &["> 0"],
            Some(5),
        ),
        (
            "[[axis]]\nname = \"omegah\"\nlinspace = [1.5, 2.5, 3]\n".into(),
            "axis[0].name",
            &["omegah", "valid names", "omega_h", "kappa1"],
            Some(2),
        ),
        (
            "[[axis]]\nname = \"backlash\"\nvalues = [1.0]\n".into(),
            "axis[0].name",
            &["not a numeric"],
            Some(2),
        ),
        (
            format!("{AXIS}[run]\nmode = \"sideways\"\n"),
            "run.mode",
            &["independent", "continuation", "multistart"],
            Some(5),
        ),
        (
            format!("{AXIS}[integrator]\nmethod = \"euler\"\n"),
            "integrator.method",
            &["dop853", "rk4", "bdf"],
            Some(5),
        ),
        (
            format!("{AXIS}[analysis]\norbit_check = \"floquet\"\n"),
            "analysis.orbit_check",
            &["floquet", "exponents", "verify", "off"],
            Some(5),
        ),
        (
            format!("{AXIS}[integrator]\nmethod = \"rk4\"\n"),
            "integrator.h",
            &["needs a fixed step"],
            Some(5),
        ),
        (
            format!("[model]\npreset = \"nope\"\n{AXIS}"),
            "model.preset",
            &["paper", "paper-deadzone"],
            Some(2),
        ),
        (
            format!("[model]\nset = {{ b = -1.0 }}\n{AXIS}"),
            "model.set.b",
            &["b"],
            Some(2),
        ),
        (
            format!("[model]\nset = {{ zeta_q = 1.0 }}\n{AXIS}"),
            "model.set.zeta_q",
            &["unknown parameter", "valid names"],
            Some(2),
        ),
        (
            "[[axis]]\nname = \"omega_h\"\nlinspace = [-1.0, 2.5, 3]\n".into(),
            "axis[0].linspace",
            &["omega_h = -1", "invalid model"],
            Some(3),
        ),
        (
            format!("{AXIS}[run]\nstarts = 4\n"),
            "run.starts",
            &["multistart"],
            Some(5),
        ),
        (
            format!("{AXIS}[run]\ninitial_state = [1.0, 2.0]\n"),
            "run.initial_state",
            &["14"],
            Some(5),
        ),
        (
            format!("{AXIS}[analysis]\nrecord_periods = 0\n"),
            "analysis.record_periods",
            &["≥ 1"],
            Some(5),
        ),
        (
            format!("{AXIS}[analysis]\nrecord_periods = 10\np_max = 8\n"),
            "analysis.record_periods",
            &["2·p_max = 16"],
            Some(5),
        ),
        (
            format!("{AXIS}[analysis]\nstat_tolerance = -0.1\n"),
            "analysis.stat_tolerance",
            &["≥ 0"],
            Some(5),
        ),
        (
            "[run]\nmode = \"independent\"\n".into(),
            "axis",
            &["one or two"],
            None,
        ),
        (
            format!("{AXIS}[output]\ndir = \"\"\n"),
            "output.dir",
            &["empty"],
            Some(5),
        ),
    ];
    for (text, field, words, line) in cases {
        let e = err(&text);
        assert_eq!(e.field, field, "{e}\n--- spec:\n{text}");
        assert_eq!(e.file, "bad.toml");
        for w in words {
            assert!(e.to_string().contains(w), "`{w}` not in: {e}");
        }
        assert_eq!(e.line, line, "{e}\n--- spec:\n{text}");
    }
}

#[test]
fn an_unreadable_file_is_an_error_not_a_panic() {
    let e = plan::validate(Path::new("/nonexistent/x.toml")).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/x.toml"));
}
