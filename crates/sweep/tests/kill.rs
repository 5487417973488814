//! A real interruption: a child process runs a sweep and is killed (SIGKILL) or interrupted
//! (SIGINT, the Ctrl-C path) mid-way; resuming must give the same files, byte for byte, as an
//! uninterrupted run. The child is this test binary itself, re-run with an environment variable.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use gearsweep_sweep::{interrupt_flag, run_plan, Lanes, Plan, RunOptions, SweepError};

/// 24 independent chains of some tens of milliseconds each.
const SPEC: &str = r#"# kill test
[[axis]]
name = "omega_h"
linspace = [1.5, 2.5, 12]
[[axis]]
name = "b"
values = [0.26, 0.3]
[analysis]
transient_block = 20
max_transient_periods = 200
record_periods = 32
p_max = 16
lyapunov = false
[integrator]
rtol = 1e-8
atol = 1e-8
"#;

const CHILD_ENV: &str = "GEARSWEEP_KILL_TEST_OUT";
/// Set for a child that runs the batched analysis (`RunOptions::lanes`).
const LANES_ENV: &str = "GEARSWEEP_KILL_TEST_LANES";

fn plan() -> Plan {
    Plan::from_text(SPEC, "kill.toml", "kill").expect("valid")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearsweep-kill-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

/// Not a test on its own: the body of the child process (a no-op unless the parent set the
/// variable). One thread, so chains finish one by one.
#[test]
fn child_process_body() {
    let Some(out) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let cancel = interrupt_flag().expect("handler");
    let opts = RunOptions {
        out: Some(PathBuf::from(out)),
        threads: Some(1),
        cancel: Some(cancel),
        lanes: if std::env::var_os(LANES_ENV).is_some() {
            Lanes::On
        } else {
            Lanes::Off
        },
        ..Default::default()
    };
    match run_plan(&plan(), &opts) {
        Err(SweepError::Interrupted { .. }) => std::process::exit(3),
        Err(e) => panic!("{e}"),
        Ok(_) => {}
    }
}

fn spawn_child(out: &Path) -> Child {
    spawn_child_with(out, false)
}

fn spawn_child_with(out: &Path, lanes: bool) -> Child {
    let mut c = Command::new(std::env::current_exe().expect("test binary"));
    if lanes {
        c.env(LANES_ENV, "1");
    }
    c.args([
        "--exact",
        // Its name in the package's one test binary, where this file is the module `kill`.
        "kill::child_process_body",
        "--nocapture",
        "--test-threads",
        "1",
    ])
    .env(CHILD_ENV, out)
    .spawn()
    .expect("spawn child")
}

fn finished_parts(out: &Path) -> usize {
    fs::read_dir(out.join("parts"))
        .map(|d| {
            d.flatten()
                .filter(|e| {
                    e.file_name()
                        .to_string_lossy()
                        .ends_with(".regimes.parquet")
                })
                .count()
        })
        .unwrap_or(0)
}

/// Wait until the child has finished `n` chains (or give up after a while).
fn wait_for_parts(child: &mut Child, out: &Path, n: usize) {
    let start = Instant::now();
    while finished_parts(out) < n {
        assert!(
            child.try_wait().expect("child state").is_none(),
            "the child ended before it could be interrupted"
        );
        assert!(start.elapsed() < Duration::from_secs(60), "child too slow");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn assert_same_files(a: &Path, b: &Path) {
    for f in ["regimes.parquet", "poincare.parquet"] {
        assert_eq!(
            fs::read(a.join(f)).unwrap(),
            fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
}

/// A clean default run; a child killed (SIGKILL) after 3 finished chains; the resumed run must
/// keep what the child finished and end with the clean run's bytes. `lanes`: the child and the
/// resume use the batched analysis (8 chains in flight per worker).
fn kill_then_resume(name: &str, lanes: bool) {
    let p = plan();
    let (clean, cut) = (tmp(&format!("clean-{name}")), tmp(&format!("cut-{name}")));
    run_plan(
        &p,
        &RunOptions {
            out: Some(clean.clone()),
            lanes: Lanes::Off,
            ..Default::default()
        },
    )
    .expect("clean");

    let mut child = spawn_child_with(&cut, lanes);
    wait_for_parts(&mut child, &cut, 3);
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    let kept = finished_parts(&cut);
    assert!((3..24).contains(&kept), "{kept} chains kept");
    assert!(
        !cut.join("regimes.parquet").exists(),
        "no final file from a killed run"
    );

    let s = run_plan(
        &p,
        &RunOptions {
            out: Some(cut.clone()),
            resume: true,
            lanes: if lanes { Lanes::On } else { Lanes::Off },
            ..Default::default()
        },
    )
    .expect("resume");
    assert_eq!(s.chains_reused, kept);
    assert_eq!(s.chains_reused + s.chains_computed, 24);
    assert_same_files(&clean, &cut);
    let _ = (fs::remove_dir_all(&clean), fs::remove_dir_all(&cut));
}

#[test]
fn sigkill_mid_run_then_resume_equals_clean_run() {
    kill_then_resume("scalar", false);
}

#[test]
fn sigkill_mid_batched_run_then_resume_equals_clean_run() {
    kill_then_resume("lanes", true);
}

#[test]
fn ctrl_c_stops_gracefully_and_resume_finishes() {
    let p = plan();
    let (clean, cut) = (tmp("clean-int"), tmp("cut-int"));
    run_plan(
        &p,
        &RunOptions {
            out: Some(clean.clone()),
            ..Default::default()
        },
    )
    .expect("clean");

    let mut child = spawn_child(&cut);
    wait_for_parts(&mut child, &cut, 2);
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill -INT");
    assert!(status.success());
    let code = child.wait().expect("child exits").code();
    // Exit code 3: the run returned `Interrupted` (not killed by the signal).
    assert_eq!(code, Some(3), "child exit");
    let kept = finished_parts(&cut);
    assert!((2..24).contains(&kept), "{kept}");
    let leftovers: Vec<_> = fs::read_dir(cut.join("parts"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(
        leftovers.is_empty(),
        "a graceful stop leaves no temporaries: {leftovers:?}"
    );

    run_plan(
        &p,
        &RunOptions {
            out: Some(cut.clone()),
            resume: true,
            ..Default::default()
        },
    )
    .expect("resume");
    assert_same_files(&clean, &cut);
    let _ = (fs::remove_dir_all(&clean), fs::remove_dir_all(&cut));
}
