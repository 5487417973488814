//! The command end to end: `point` output, errors on bad input, `presets`, `validate`.

use std::process::Command;

fn gearsweep(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_gearsweep"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `point --json` carries at least omega_h, every parameter by name, and the Poincaré points as
/// 14-element arrays in MODEL.md's state order, plus the analysis fields.
/// `gearsweep` with owned arguments.
fn gearsweep_owned(args: &[String]) -> (i32, String, String) {
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    gearsweep(&refs)
}

/// Files in `dir` whose names end with `suffix` (0 while it does not exist).
fn count_files(dir: &std::path::Path, suffix: &str) -> usize {
    std::fs::read_dir(dir).map_or(0, |d| {
        d.filter_map(Result::ok)
            .filter(|e| e.file_name().to_string_lossy().ends_with(suffix))
            .count()
    })
}

/// Start `gearsweep args` and SIGKILL it as soon as `ready()` holds; `false` if it ended first
/// or `limit_s` seconds passed.
fn kill_when(args: &[String], ready: impl Fn() -> bool, limit_s: u64) -> bool {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gearsweep"))
        .args(args)
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    let killed = loop {
        if ready() {
            child.kill().unwrap();
            break true;
        }
        if child.try_wait().unwrap().is_some() || t0.elapsed().as_secs() > limit_s {
            break false;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    let _ = child.wait();
    killed
}

#[test]
fn point_json_has_the_documented_fields() {
    let (code, out, err) = gearsweep(&["point", "--omega", "1.5", "--json", "--set", "b=0.26"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["omega_h"], 1.5);
    let params = v["parameters"].as_object().unwrap();
    for name in gearsweep_solver::model::params::NAMES {
        assert!(params.contains_key(*name), "parameter {name} missing");
    }
    assert_eq!(params["backlash"], "polynomial");
    let pts = v["poincare"].as_array().unwrap();
    assert!(!pts.is_empty());
    assert!(pts.iter().all(|p| p.as_array().unwrap().len() == 14));
    assert_eq!(v["regime"], "periodic");
    assert_eq!(v["period"], 1);
    // The label is backed by the refined orbit: stable, converged.
    assert!(v["floquet_max"].as_f64().unwrap() < 1.0);
    assert!(v["orbit_residual"].as_f64().unwrap() <= 1e-10);
    assert!(v["lyapunov_max"].as_f64().unwrap() < 0.0);
    assert!(v["transient_periods"].as_u64().unwrap() > 0);
    assert_eq!(v["contact"]["label"], "no-impact");
    assert!((v["spectral_peaks"][0]["frequency"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    // x_n of the last Poincaré point lies in the recorded range.
    let last = pts.last().unwrap().as_array().unwrap()[6].as_f64().unwrap();
    assert!(last >= v["xn_min"].as_f64().unwrap() && last <= v["xn_max"].as_f64().unwrap());
}

/// `--spectrum` gives all 14 exponents, whose sum is the model's constant divergence (an exact
/// identity of the variational equations).
#[test]
fn point_spectrum_sums_to_the_divergence() {
    let (code, out, err) = gearsweep(&["point", "--omega", "1.5", "--json", "--spectrum"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let spec: Vec<f64> = v["lyapunov"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(spec.len(), 14);
    let div = v["divergence"].as_f64().unwrap();
    let sum: f64 = spec.iter().sum();
    assert!(
        (sum - div).abs() < 1e-6 * div.abs(),
        "Σλ = {sum}, divergence {div}"
    );
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let cases: &[(&[&str], &str)] = &[
        (&["point", "--omega", "1.5", "--set", "zeta_q=1"], "zeta_xp"),
        (&["point", "--omega", "1.5", "--set", "b"], "NAME=VALUE"),
        (&["point", "--omega", "1.5", "--set", "b=wide"], "`b`"),
        (
            &["point", "--omega", "1.5", "--set", "zeta_h=-0.1"],
            "zeta_h",
        ),
        (
            &["point", "--omega", "1.5", "--set", "backlash=square"],
            "deadzone",
        ),
        (
            &["point", "--omega", "1.5", "--preset", "nope"],
            "paper-deadzone",
        ),
        (&["point", "--omega=-2"], "omega_h"),
        (&["point", "--omega", "1.5", "--tol", "0"], "--tol"),
        (&["run", "--shard", "5/4"], "1 ≤ K ≤ N"),
        (&["point", "--omega", "1.5", "--rpm", "3000"], "--physical"),
        (
            &["point", "--physical", "sweeps/paper.toml", "--rpm", "3000"],
            "physical",
        ),
        (&["validate", "no/such/spec.toml"], "spec.toml"),
        (&["run", "--lanes", "maybe"], "expected auto, on or off"),
    ];
    for (args, needle) in cases {
        let (code, out, err) = gearsweep(args);
        assert_ne!(code, 0, "{args:?} should fail: {out}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert!(err.contains(needle), "{args:?}: `{needle}` not in: {err}");
    }
}

#[test]
fn presets_lists_every_value_and_validate_accepts_the_shipped_specs() {
    let (code, out, _) = gearsweep(&["presets"]);
    assert_eq!(code, 0);
    for p in ["[paper]", "[paper-deadzone]", "[paper-printed-load]"] {
        assert!(out.contains(p), "{p}");
    }
    assert!(out.contains("f_pm") && out.contains("0.26"));
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps");
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let regression = p
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with("regression-"));
        if p.extension().is_some_and(|x| x == "toml") && !regression {
            let (code, out, err) = gearsweep(&["validate", p.to_str().unwrap()]);
            assert_eq!(code, 0, "{}: {out}{err}", p.display());
        }
    }
}

/// `point --physical SPEC --rpm N` converts the gear pair and says what it derived; the ω_h it
/// runs is the hand formula ω_h = (π z_1 n / 30) / ω_n with ω_n from the derivation.
#[test]
fn point_in_physical_units() {
    let spec = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/sweeps/physical-automotive.toml"
    );
    let (code, out, err) = gearsweep(&["point", "--physical", spec, "--rpm", "3000", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("ω_n") && err.contains("mesh frequency"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let omega_n: f64 = err
        .lines()
        .find_map(|l| l.trim().strip_prefix("ω_n  = "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|x| x.trim_end_matches("rad/s").parse().ok())
        .expect("ω_n line");
    let z1 = 11.0; // sweeps/physical-automotive.toml: an 11:41 pair
    let want = std::f64::consts::PI * z1 * 3000.0 / 30.0 / omega_n;
    let got = v["omega_h"].as_f64().unwrap();
    assert!((got - want).abs() < 1e-6 * want, "{got} vs {want}");
}

/// `run --lanes on|off|auto` and a bare `--lanes`, each also with `--kernels`: the same bytes,
/// and the summary says which path ran (`auto` batches only from 4 chains per lane and thread:
/// not these 9 chains).
#[test]
fn run_lanes_modes_write_the_same_files() {
    let dir = std::env::temp_dir().join(format!("gearsweep-cli-lanes-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("small.toml");
    std::fs::write(
        &spec,
        "[[axis]]\nname = \"omega_h\"\nlinspace = [1.5, 2.5, 9]\n\
         [analysis]\ntransient_block = 4\nmax_transient_periods = 16\nrecord_periods = 8\n\
         p_max = 4\nlyapunov_blocks = 2\nlyapunov_block_periods = 2\n\
         [integrator]\nrtol = 1e-6\natol = 1e-6\n",
    )
    .unwrap();
    let spec = spec.to_str().unwrap();
    let mut files = Vec::new();
    // `--kernels` caps the step loops' copy (DOP853's scalar loop and the lane batch): the same
    // bytes again, and `--lanes auto` never batches in the baseline copy.
    for (mode, batched) in [
        (&["--lanes", "off"][..], false),
        (&["--lanes", "on"][..], true),
        (&["--lanes"][..], true),
        (&[][..], false),
        (&["--lanes", "off", "--kernels", "baseline"][..], false),
        (&["--lanes", "on", "--kernels", "avx2"][..], true),
        (&["--kernels", "avx2", "--lanes", "off"][..], false),
    ] {
        let out = dir.join(format!("out{}", files.len()));
        let out_s = out.to_str().unwrap();
        let mut args = vec!["run", spec, "--out", out_s, "--quiet", "--threads", "2"];
        args.extend_from_slice(mode);
        let (code, stdout, err) = gearsweep(&args);
        assert_eq!(code, 0, "{mode:?}: {err}");
        assert_eq!(
            stdout.contains("in SIMD-lane batches"),
            batched,
            "{mode:?}: {stdout}"
        );
        files.push(std::fs::read(out.join("regimes.parquet")).unwrap());
    }
    assert!(files.windows(2).all(|w| w[0] == w[1]));
    let _ = std::fs::remove_dir_all(&dir);
}

/// An output folder that cannot be created is one clear error naming it, its cause said once.
#[test]
fn unwritable_out_is_named_once() {
    let dir = std::env::temp_dir().join(format!("gearsweep-cli-out-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // A regular file where a folder is needed: no user, not even root, can create `file/out`.
    let file = dir.join("file");
    std::fs::write(&file, "").unwrap();
    let out = file.join("out");
    let spec = concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps/smoke.toml");
    let (code, _, err) = gearsweep(&["run", spec, "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(out.to_str().unwrap()),
        "names the folder: {err}"
    );
    assert_eq!(err.matches("os error").count(), 1, "cause said once: {err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `orbit --json` on the paper's period-1 point: a converged, stable orbit whose point is the
/// attractor `point` reports (to 1e-6), with 14 multipliers inside the unit circle; its own
/// output is a valid `--guess`, from which it converges again at once.
#[test]
fn orbit_json_refines_the_attractor() {
    let (code, out, err) = gearsweep(&["orbit", "--omega", "1.5", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["converged"], true, "{v}");
    assert_eq!(v["period"], 1);
    assert_eq!(v["stable"], true);
    assert!(v["residual"].as_f64().unwrap() <= 1e-10);
    let mu = v["multipliers"].as_array().unwrap();
    assert_eq!(mu.len(), 14);
    let max = v["max_multiplier"].as_f64().unwrap();
    assert!(max > 0.0 && max < 1.0, "{max}");
    for m in mu {
        let (re, im) = (m[0].as_f64().unwrap(), m[1].as_f64().unwrap());
        assert!(re.hypot(im) <= max * (1.0 + 1e-12));
    }
    let orbit_point: Vec<f64> = v["points"][0]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(orbit_point.len(), 14);

    let (code, out, err) = gearsweep(&["point", "--omega", "1.5", "--json"]);
    assert_eq!(code, 0, "{err}");
    let p: serde_json::Value = serde_json::from_str(&out).unwrap();
    let last = p["poincare"].as_array().unwrap().last().unwrap().clone();
    for (a, b) in orbit_point.iter().zip(last.as_array().unwrap()) {
        assert!((a - b.as_f64().unwrap()).abs() < 1e-6, "{a} vs {b}");
    }

    let dir = std::env::temp_dir().join(format!("gearsweep-cli-orbit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let guess = dir.join("orbit.json");
    std::fs::write(&guess, serde_json::to_string(&v).unwrap()).unwrap();
    let png = dir.join("orbit.png");
    let (code, out, err) = gearsweep(&[
        "orbit",
        "--omega",
        "1.5",
        "--json",
        "--guess",
        guess.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let again: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(again["converged"], true);
    assert!(again["iterations"].as_u64().unwrap() <= 1, "{again}");
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Bad `orbit` arguments are clear errors naming the argument, never a panic.
#[test]
fn orbit_bad_input_is_a_clear_error() {
    let cases: &[(&[&str], &str)] = &[
        (&["orbit", "--omega", "1.5", "--period", "0"], "--period 0"),
        (&["orbit", "--omega=-1"], "omega_h"),
        (
            &["orbit", "--omega", "1.5", "--guess", "no/such.json"],
            "--guess",
        ),
        (&["orbit", "--omega", "1.5", "--tol", "0"], "--tol"),
        (&["orbit", "--omega", "1.5", "--set", "b=wide"], "`b`"),
    ];
    for (args, needle) in cases {
        let (code, out, err) = gearsweep(args);
        assert_ne!(code, 0, "{args:?} should fail: {out}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert!(err.contains(needle), "{args:?}: `{needle}` not in: {err}");
    }
}

/// The Duffing family reproduces Jordan & Smith's γ table (periods 1, 2, 4, 5 and chaos; the
/// solver's own test calls the analysis directly) through the command: `gearsweep check` on
/// the shipped regression spec, and `point --family duffing` on one of its points.
#[test]
fn duffing_family_reproduces_the_gamma_table_through_the_command() {
    let spec = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/sweeps/regression-duffing.toml"
    );
    let (code, out, err) = gearsweep(&["check", spec]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("6 points, 0 failed"), "{out}");
    for (gamma, period) in [("0.28", 2), ("0.29", 4)] {
        let (code, out, err) = gearsweep(&[
            "point",
            "--family",
            "duffing",
            "--set",
            &format!("gamma={gamma}"),
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["family"], "duffing");
        assert_eq!(v["state_names"], serde_json::json!(["x", "v"]));
        assert_eq!(
            (v["regime"].as_str(), v["period"].as_u64()),
            (Some("periodic"), Some(period))
        );
        assert!(v["floquet_max"].as_f64().unwrap() < 1.0);
        assert!(v["poincare"][0].as_array().unwrap().len() == 2);
    }
}

/// `presets` lists every family with its parameters' meanings and ranges, `--family` one of
/// them; `point --family` refuses unknown families and out-of-range values by name.
#[test]
fn families_are_listed_and_their_errors_are_clear() {
    let (code, out, _) = gearsweep(&["presets"]);
    assert_eq!(code, 0);
    for f in ["bevel-7dof", "spur-1dof", "duffing"] {
        assert!(out.contains(&format!("# family {f}")), "{f} missing");
    }
    assert!(out.contains("kahraman-singh-1991") && out.contains("mesh damping ratio ζ (≥ 0)"));
    let (code, out, _) = gearsweep(&["presets", "--family", "duffing"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("[two-well]") && !out.contains("[paper]"),
        "{out}"
    );
    let (code, _, err) = gearsweep(&["point", "--family", "helical", "--omega", "1"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("helical") && err.contains("spur-1dof"),
        "{err}"
    );
    let (code, _, err) = gearsweep(&["point", "--family", "spur-1dof", "--set", "zeta=-1"]);
    assert_ne!(code, 0);
    assert!(err.contains("`zeta`") && err.contains("≥ 0"), "{err}");
    let (code, _, err) = gearsweep(&["point"]);
    assert_ne!(code, 0, "{err}");
    assert!(err.contains("--omega"), "{err}");
}

/// `gearsweep basins` killed with SIGKILL after its first checkpoint, then resumed: the same
/// files, byte for byte, as an uninterrupted run; bad grids are errors naming the argument.
#[test]
fn basins_killed_then_resumed_writes_the_same_bytes() {
    let base = std::env::temp_dir().join(format!("gearsweep-cli-basins-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let (clean, cut) = (base.join("clean"), base.join("cut"));
    let args = |out: &std::path::Path| -> Vec<String> {
        [
            "basins",
            "--family",
            "duffing",
            "--preset",
            "two-well",
            "--set",
            "gamma=0.1",
            "--omega",
            "1.2",
            "--grid",
            "x=-2:2:40",
            "--grid",
            "v=-2:2:40",
            "--threads",
            "1",
            "--chunk",
            "100",
            "--quiet",
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([out.display().to_string()])
        .collect()
    };
    let run = gearsweep_owned;
    let (code, _, err) = run(&args(&clean));
    assert_eq!(code, 0, "{err}");
    let parts = cut.join("parts");
    let killed = kill_when(&args(&cut), || count_files(&parts, ".parquet") >= 1, 60);
    if killed {
        assert!(!cut.join("attractors.parquet").exists());
        let mut a = args(&cut);
        a.push("--resume".into());
        let (code, out, err) = run(&a);
        assert_eq!(code, 0, "{err}");
        assert!(out.contains("chunks resumed"), "{out}");
    } else {
        panic!("the run finished before its first checkpoint could be seen");
    }
    for f in [
        "attractors.parquet",
        "starts.parquet",
        "basins.png",
        "basins.svg",
    ] {
        assert_eq!(
            std::fs::read(clean.join(f)).unwrap(),
            std::fs::read(cut.join(f)).unwrap(),
            "{f}"
        );
    }
    for (grid, want) in [
        ("x=-1:1:0", "--grid x=-1:1:0: N = 0"),
        ("x=1:0:5", "LO = 1 must be below HI = 0"),
        ("w=0:1:5", "unknown state component `w`"),
    ] {
        let (code, _, err) = gearsweep(&[
            "basins", "--family", "duffing", "--omega", "1.2", "--grid", grid, "--grid", "v=-1:1:5",
        ]);
        assert_eq!(code, 2);
        assert!(err.contains(want), "{err}");
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// `gearsweep run` of a one-chain continuation killed with SIGKILL in the middle of its chain,
/// then resumed: it continues from the chain's last checkpoint (not from the chain's start) and
/// writes the same files, byte for byte, as an uninterrupted run.
#[test]
fn a_continuation_killed_mid_chain_resumes_from_its_checkpoint() {
    let base = std::env::temp_dir().join(format!("gearsweep-cli-chain-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).unwrap();
    let spec = base.join("one-chain.toml");
    std::fs::write(
        &spec,
        "[[axis]]\nname = \"omega_h\"\nlinspace = [1.6, 2.0, 201]\n\
         [run]\nmode = \"continuation\"\ndirections = \"up\"\n\
         [analysis]\ntransient_block = 20\nmax_transient_periods = 200\nrecord_periods = 64\n\
         p_max = 16\nlyapunov = true\n[integrator]\nrtol = 1e-8\natol = 1e-8\n",
    )
    .unwrap();
    let (clean, cut) = (base.join("clean"), base.join("cut"));
    let args = |out: &std::path::Path| -> Vec<String> {
        [
            "run",
            spec.to_str().unwrap(),
            "--threads",
            "1",
            "--checkpoint-points",
            "5",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let run = gearsweep_owned;
    let (code, _, err) = run(&args(&clean));
    assert_eq!(code, 0, "{err}");
    let parts = cut.join("parts");
    let segments = || count_files(&parts, ".regimes.parquet");
    let killed = kill_when(&args(&cut), || segments() >= 2, 120);
    assert!(
        killed,
        "the chain finished before two checkpoints could be seen"
    );
    assert!(!cut.join("regimes.parquet").exists());
    // Killed in mid-chain: the checkpoints are there, and fewer than the chain's 41.
    let kept = segments();
    assert!((2..41).contains(&kept), "{kept} segments");
    let mut a = args(&cut);
    a.push("--resume".into());
    let (code, out, err) = run(&a);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("0 resumed; ") && out.contains("points of unfinished chains resumed"),
        "{out}"
    );
    for f in ["regimes.parquet", "poincare.parquet"] {
        assert_eq!(
            std::fs::read(clean.join(f)).unwrap(),
            std::fs::read(cut.join(f)).unwrap(),
            "{f}"
        );
    }
    let mut zero = args(&cut);
    zero[5] = "0".into();
    let (code, _, err) = run(&zero);
    assert_ne!(code, 0);
    assert!(err.contains("checkpoint points"), "{err}");
    let _ = std::fs::remove_dir_all(&base);
}

/// `orbit --family`: the two-well Duffing oscillator's period-1 orbit at γ = 0.1, refined and
/// described in the family's own terms; its multipliers' product is det(monodromy) =
/// exp(∫ div f dτ) = exp(−δT) (Liouville: div f = −δ for this family), an identity the
/// shooting does not use. A state of the wrong size in `--guess` and an unknown family are
/// clear errors.
#[test]
fn orbit_of_another_family_obeys_liouville() {
    let args = [
        "orbit",
        "--family",
        "duffing",
        "--preset",
        "two-well",
        "--omega",
        "1.2",
        "--set",
        "gamma=0.1",
        "--json",
    ];
    let (code, out, err) = gearsweep(&args);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["family"], "duffing");
    assert_eq!(v["state_names"], serde_json::json!(["x", "v"]));
    assert!(v["converged"].as_bool().unwrap() && v["stable"].as_bool().unwrap());
    assert!(v.get("omega_h").is_none(), "{v}");
    let delta = v["parameters"]["delta"].as_f64().unwrap();
    let t = v["forcing_period"].as_f64().unwrap();
    assert!((t - 2.0 * std::f64::consts::PI / 1.2).abs() < 1e-12);
    let mu: Vec<(f64, f64)> = v["multipliers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (m[0].as_f64().unwrap(), m[1].as_f64().unwrap()))
        .collect();
    assert_eq!(mu.len(), 2);
    let (re, im) = (
        mu[0].0 * mu[1].0 - mu[0].1 * mu[1].1,
        mu[0].0 * mu[1].1 + mu[0].1 * mu[1].0,
    );
    let want = (-delta * t).exp();
    assert!(
        (re - want).abs() < 1e-8 * want && im.abs() < 1e-10,
        "{re} {im} vs {want}"
    );
    assert_eq!(v["points"][0].as_array().unwrap().len(), 2);

    let dir = std::env::temp_dir().join(format!("gearsweep-cli-orbit-fam-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "[0.1, 0.2, 0.3]").unwrap();
    let (code, _, err) = gearsweep(&[
        "orbit",
        "--family",
        "duffing",
        "--omega",
        "1.2",
        "--guess",
        bad.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("2 finite numbers") && err.contains("x, v"),
        "{err}"
    );
    let (code, _, err) = gearsweep(&["orbit", "--family", "nope", "--omega", "1.2"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("--family nope") && err.contains("duffing"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `point --plot` for a family other than the bevel pair draws the point figure in the
/// family's state names and forcing frequency (no bevel symbol left on it), with the
/// backlash marked where the family has a mesh.
#[test]
fn point_plot_of_another_family_names_its_states() {
    let dir = std::env::temp_dir().join(format!("gearsweep-point-plot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let texts = |path: &std::path::Path| -> Vec<String> {
        let svg = std::fs::read_to_string(path).unwrap();
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                Some(
                    t.split_once('>')?
                        .1
                        .split_once("</text>")?
                        .0
                        .trim()
                        .to_string(),
                )
            })
            .collect()
    };
    let svg = dir.join("duffing.svg");
    let args = [
        "point", "--family", "duffing", "--preset", "two-well", "--plot",
    ];
    let (code, _, err) = gearsweep(&[&args[..], &[svg.to_str().unwrap()]].concat());
    assert_eq!(code, 0, "{err}");
    let t = texts(&svg);
    for want in [
        "duffing, omega = 1.2: chaotic",
        "(f) amplitude spectrum of x",
        "frequency / omega",
        "dv/dτ",
        "|x|",
    ] {
        assert!(t.iter().any(|s| s == want), "{want:?} not among {t:?}");
    }
    assert!(
        !t.iter()
            .any(|s| s.contains("x_n") || s.contains("ω_n") || s.contains("ω_h")),
        "{t:?}"
    );
    // The spur pair has a mesh: its displacement is x, the backlash b = 1 dashed at ±1.
    let svg = dir.join("spur.svg");
    let args = ["point", "--family", "spur-1dof", "--omega", "0.9", "--plot"];
    let (code, _, err) = gearsweep(&[&args[..], &[svg.to_str().unwrap()]].concat());
    assert_eq!(code, 0, "{err}");
    let t = texts(&svg);
    assert!(
        t.iter()
            .any(|s| s == "spur-1dof, omega_h = 0.9: periodic (period 1)"),
        "{t:?}"
    );
    assert!(t.iter().any(|s| s == "frequency / omega_h"), "{t:?}");
    // The dashes of the backlash lines are the figure's only grey (#828282) strokes.
    let guides = |p: &std::path::Path| {
        let text = std::fs::read_to_string(p).unwrap();
        text.matches("stroke=\"#828282\"").count()
    };
    assert!(guides(&svg) > 20, "no dashed backlash lines");
    assert_eq!(
        guides(&dir.join("duffing.svg")),
        0,
        "the Duffing family has no mesh"
    );
    let png = dir.join("spur.png");
    let (code, _, err) = gearsweep(&[&args[..], &[png.to_str().unwrap()]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(std::fs::read(&png)
        .unwrap()
        .starts_with(b"\x89PNG\r\n\x1a\n"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `point --physical SPEC --rpm N` takes the spec's family: the spur pair's `[physical]`
/// table converted at that speed (ω_h proportional to the speed), `--set` applied after the
/// conversion, and a `--family` other than the spec's a clear error.
#[test]
fn point_physical_takes_the_spec_family() {
    let spec = concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps/spur-rpm.toml");
    let json = |rpm: &str, extra: &[&str]| {
        let args = [
            &["point", "--physical", spec, "--rpm", rpm, "--json"][..],
            extra,
        ]
        .concat();
        let (code, out, err) = gearsweep(&args);
        assert_eq!(code, 0, "{err}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap()
    };
    let a = json("30000", &[]);
    assert_eq!(a["family"], "spur-1dof");
    assert_eq!(a["state_names"], serde_json::json!(["x", "v"]));
    let w = a["parameters"]["omega_h"].as_f64().unwrap();
    let b = json("60000", &["--set", "zeta=0.1"]);
    let w2 = b["parameters"]["omega_h"].as_f64().unwrap();
    assert!((w2 / w - 2.0).abs() < 1e-12, "{w} and {w2}");
    assert_eq!(b["parameters"]["zeta"].as_f64(), Some(0.1));
    assert_ne!(a["parameters"]["zeta"].as_f64(), Some(0.1));
    let (code, _, err) = gearsweep(&[
        "point",
        "--physical",
        spec,
        "--rpm",
        "30000",
        "--family",
        "duffing",
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("--family duffing") && err.contains("spur-1dof"),
        "{err}"
    );
}
