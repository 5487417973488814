//! Sweeps of the other model families through the whole engine: a researcher's own model (the
//! `own_model` example), the spur pair with its own state columns, thread-count determinism,
//! and the spec errors that name the family's parameters.

use std::fs;
use std::path::PathBuf;

use gearsweep_sweep::arrow::array::{Array, Float64Array, StringArray, UInt32Array};
use gearsweep_sweep::execute::{run_plan, RunOptions};
use gearsweep_sweep::output::{column, OpenedFile};
use gearsweep_sweep::plan::Plan;

#[path = "../examples/own_model.rs"]
mod own_model;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearsweep-family-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

fn names(path: &std::path::Path) -> Vec<String> {
    let f = OpenedFile::open(path).unwrap();
    f.schema.fields().iter().map(|f| f.name().clone()).collect()
}

/// The example's own 2-DOF model (no analytic Jacobian: central differences) runs a spec and
/// writes the same files as a built-in family: regimes with one row per point, Poincaré points
/// under the family's state names, the family in the metadata, pictures and the report.
#[test]
fn a_users_own_family_writes_the_same_files_pictures_and_report() {
    let out = tmp("own");
    let summary = own_model::run(&out).expect("the example runs");
    assert_eq!(summary.regime_rows, 25);
    for f in [
        "regimes.parquet",
        "poincare.parquet",
        "report.html",
        "bifurcation.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing: {:?}", summary.files);
    }
    let p = names(&out.join("poincare.parquet"));
    assert_eq!(&p[p.len() - 4..], &["x", "y", "v_x", "v_y"]);
    let f = OpenedFile::open(&out.join("regimes.parquet")).unwrap();
    assert_eq!(f.meta("gearsweep.family"), Some("two-dof"));
    assert_eq!(f.meta("gearsweep.state_columns"), Some("x,y,v_x,v_y"));
    let batch = f.read_all().unwrap();
    let status = column::<StringArray>(&batch, "status").unwrap();
    let regime = column::<StringArray>(&batch, "regime").unwrap();
    let lam = column::<Float64Array>(&batch, "lyapunov_max").unwrap();
    for i in 0..batch.num_rows() {
        assert_eq!(status.value(i), "ok", "row {i}");
        // Every point got an exponent although the model has no Jacobian.
        assert!(lam.value(i).is_finite() && !lam.is_null(i), "row {i}");
        assert_ne!(regime.value(i), "unconverged", "row {i}");
    }
    let _ = fs::remove_dir_all(&out);
}

const SPUR: &str = r#"
[model]
family = "spur-1dof"
set = { zeta = 0.025, f_a1 = 0.2 }
[[axis]]
name = "omega_h"
linspace = [0.5, 2.5, 9]
[run]
mode = "continuation"
[analysis]
max_transient_periods = 600
lyapunov_block_periods = 16
"#;

/// A spur sweep writes `x, v` Poincaré columns and the same bytes on one thread and on two.
#[test]
fn spur_sweep_has_its_state_columns_and_is_deterministic() {
    let plan = Plan::from_text(SPUR, "spur.toml", "spur").unwrap();
    assert_eq!(plan.family.name(), "spur-1dof");
    assert_eq!(plan.initial_state, vec![0.0, 0.0]);
    let mut bytes = Vec::new();
    for threads in [1, 2] {
        let out = tmp(&format!("spur{threads}"));
        let opts = RunOptions {
            out: Some(out.clone()),
            threads: Some(threads),
            ..RunOptions::default()
        };
        let s = run_plan(&plan, &opts).unwrap();
        assert_eq!(s.regime_rows, 18);
        let p = names(&out.join("poincare.parquet"));
        assert_eq!(&p[p.len() - 2..], &["x", "v"]);
        // The band column is the one the label was decided with.
        let batch = OpenedFile::open(&out.join("regimes.parquet"))
            .unwrap()
            .read_all()
            .unwrap();
        let regime = column::<StringArray>(&batch, "regime").unwrap();
        let lam = column::<Float64Array>(&batch, "lyapunov_max").unwrap();
        let band = column::<Float64Array>(&batch, "lyapunov_band").unwrap();
        let mut chaotic = 0;
        for i in 0..batch.num_rows() {
            let (l, b) = (lam.value(i), band.value(i));
            assert!(b > 0.0 && !band.is_null(i), "row {i}");
            match regime.value(i) {
                "chaotic" => {
                    chaotic += 1;
                    assert!(l > b, "row {i}: chaotic with λ {l} ≤ band {b}");
                }
                "quasi-periodic" => assert!(l.abs() <= b, "row {i}"),
                "periodic" => assert!(l <= b, "row {i}"),
                other => panic!("row {i}: {other}"),
            }
        }
        assert!(
            chaotic > 0,
            "the sweep crosses the chaotic window at Ω = 0.75-1.0"
        );
        bytes.push((
            fs::read(out.join("regimes.parquet")).unwrap(),
            fs::read(out.join("poincare.parquet")).unwrap(),
        ));
        let _ = fs::remove_dir_all(&out);
    }
    assert!(bytes[0] == bytes[1], "thread count changed the files");
}

/// Spec errors name the family's own terms.
#[test]
fn family_spec_errors_name_the_field_and_the_allowed_values() {
    let e = |text: &str| {
        Plan::from_text(text, "f.toml", "f")
            .unwrap_err()
            .to_string()
    };
    let axis = "[[axis]]\nname = \"omega\"\nvalues = [1.0]\n";
    let spur_axis = "[[axis]]\nname = \"omega_h\"\nvalues = [1.0]\n";
    let m = e(&format!("[model]\nfamily = \"helical\"\n{axis}"));
    assert!(
        m.contains("model.family") && m.contains("bevel-7dof, spur-1dof, duffing"),
        "{m}"
    );
    let m = e(&format!(
        "[model]\nfamily = \"duffing\"\npreset = \"paper\"\n{axis}"
    ));
    assert!(
        m.contains("model.preset") && m.contains("two-well, ueda"),
        "{m}"
    );
    let m = e("[model]\nfamily = \"duffing\"\n[[axis]]\nname = \"omega_h\"\nvalues = [1.0]\n");
    assert!(
        m.contains("axis[0].name") && m.contains("delta, alpha, beta, gamma, omega"),
        "{m}"
    );
    let m = e(&format!(
        "[model]\nfamily = \"duffing\"\nset = {{ delta = -1 }}\n{axis}"
    ));
    assert!(m.contains("model.set.delta") && m.contains("≥ 0"), "{m}");
    let m = e(&format!(
        "[model]\nfamily = \"spur-1dof\"\n{spur_axis}[run]\ninitial_state = [0.0]\n"
    ));
    assert!(
        m.contains("run.initial_state") && m.contains("needs 2") && m.contains("x, v"),
        "{m}"
    );
    let m = e(&format!(
        "[model]\nfamily = \"spur-1dof\"\n[physical]\nm_p = 1.0\n{spur_axis}"
    ));
    assert!(
        m.contains("physical.m_p") && m.contains("j_p [kg m^2]"),
        "{m}"
    );
    let m = e(&format!(
        "[model]\nfamily = \"duffing\"\n[physical]\nm_p = 1.0\n{axis}"
    ));
    assert!(
        m.contains("physical") && m.contains("no physical form"),
        "{m}"
    );
    let m =
        e("[model]\nfamily = \"spur-1dof\"\n[[axis]]\nname = \"omega_h\"\nvalues = [0.5, -1.0]\n");
    assert!(
        m.contains("axis[0].values") && m.contains("omega_h = -1"),
        "{m}"
    );
}

/// A spur pair in SI units: the public reproduction of Kahraman & Singh 1991
/// (github.com/Fraunhofer-SCAI/mrDMD-damage-detection, Workflow_code.m) uses J = 0.00115 kg m²
/// for both gears, base radii 0.05 m, k_h = 3.8e8 N/m, a half backlash of 0.1 mm and 16
/// teeth, and states m_e = 0.23 kg; the conversion gives that m_e, ω_n = √(k_h/m_e), the
/// hand-computed ζ and F_m, and an rpm axis that sets omega_h = π z_p n / 30 / ω_n.
#[test]
fn spur_physical_table_converts_as_the_formulas_say() {
    let text = r#"
[model]
family = "spur-1dof"
[physical]
j_p = 0.00115
j_g = 0.00115
r_p = 0.05
r_g = 0.05
k_h = 3.8e8
c_h = 1000.0
half_backlash = 1.0e-4
t_p = 380.0
z_p = 16
[[axis]]
name = "rpm"
values = [1000.0, 20000.0]
[analysis]
max_transient_periods = 64
record_periods = 16
p_max = 8
lyapunov = false
"#;
    let plan = Plan::from_text(text, "spur-si.toml", "spur-si").unwrap();
    let ph = plan.physical.as_ref().unwrap();
    let m_e = 0.00115 / (2.0 * 0.05 * 0.05);
    assert!((ph.derived.m_e - 0.23).abs() < 1e-12 && (ph.derived.m_e - m_e).abs() < 1e-15);
    let w_n = (3.8e8 / m_e).sqrt();
    assert!((ph.derived.omega_n - w_n).abs() < 1e-9 * w_n);
    let rel = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
    assert!(rel(
        plan.base.get("zeta").unwrap(),
        1000.0 / (2.0 * m_e * w_n)
    ));
    assert!(rel(
        plan.base.get("f_m").unwrap(),
        380.0 / (0.05 * 3.8e8 * 1e-4)
    ));
    assert_eq!(plan.base.get("b"), Some(1.0));
    for (k, rpm) in [1000.0, 20000.0].into_iter().enumerate() {
        let w = plan.params_at(k).unwrap().get("omega_h").unwrap();
        assert!(
            rel(w, std::f64::consts::PI * 16.0 * rpm / 30.0 / w_n),
            "{w}"
        );
    }
    // It runs, with the speed columns of a physical run.
    let out = tmp("spur-si");
    let opts = RunOptions {
        out: Some(out.clone()),
        ..RunOptions::default()
    };
    assert_eq!(run_plan(&plan, &opts).unwrap().regime_rows, 2);
    let r = names(&out.join("regimes.parquet"));
    assert!(
        r.contains(&"omega_h".to_string()) && r.contains(&"mesh_hz".to_string()),
        "{r:?}"
    );
    let _ = fs::remove_dir_all(&out);
}

/// Shards of a Duffing γ-sweep (a family without lanes, 2 × 5 independent points over γ and ω)
/// merged equal the unsharded run, column by column.
#[test]
fn shards_of_another_family_merge_to_the_unsharded_run() {
    use gearsweep_sweep::execute::merge;
    let text = r#"
[model]
family = "duffing"
[[axis]]
name = "gamma"
values = [0.2, 0.28, 0.29, 0.37, 0.5]
[[axis]]
name = "omega"
values = [1.2, 1.25]
[run]
initial_state = [1.0, 0.0]
[analysis]
lyapunov_block_periods = 8
"#;
    let plan = Plan::from_text(text, "duffing.toml", "duffing").unwrap();
    let (whole, parts) = (tmp("duffing-whole"), tmp("duffing-shards"));
    let opts = |out: &PathBuf, shard| RunOptions {
        out: Some(out.clone()),
        shard,
        ..RunOptions::default()
    };
    run_plan(&plan, &opts(&whole, None)).unwrap();
    for k in 1..=3 {
        run_plan(&plan, &opts(&parts, Some((k, 3)))).unwrap();
    }
    merge(&parts).unwrap();
    for f in ["regimes.parquet", "poincare.parquet"] {
        let a = OpenedFile::open(&whole.join(f))
            .unwrap()
            .read_all()
            .unwrap();
        let b = OpenedFile::open(&parts.join(f))
            .unwrap()
            .read_all()
            .unwrap();
        assert_eq!(a.num_rows(), b.num_rows(), "{f}");
        assert_eq!(a.columns(), b.columns(), "{f}");
    }
    let _ = (fs::remove_dir_all(&whole), fs::remove_dir_all(&parts));
}

/// Near a grazing the spur pair's orbit dips into the gap and back within one step. The down
/// continuation of `scripts/spur-report.sh` at F_a/F_m = 1 (Kahraman & Singh's pair, ζ = 0.05,
/// F_m = F_a = 0.1, b = 1), here from Ω_h = 0.42: at Ω_h = 0.38, rtol = atol = 1e-9, the point
/// gets the label of the same chain at 1e-12 (period 16, whose steps are short enough to see
/// the dips without looking for them) when the dips are found (`grazing_events`, the
/// default), and a wrong one (chaotic) when they are not. The label does not move with the
/// last bits of Ω_h (chains from 0.42, 0.46, 0.5 and 2.5, checked by hand).
#[test]
fn spur_dips_give_the_label_of_a_tight_tolerance() {
    let label_at_038 = |tol: f64, grazing: bool| -> String {
        let text = format!(
            "[model]\nfamily = \"spur-1dof\"\npreset = \"kahraman-singh-1990\"\n\
             set = {{ f_a1 = 0.1 }}\n[[axis]]\nname = \"omega_h\"\n\
             linspace = [0.36, 0.42, 4]\n[run]\nmode = \"continuation\"\n\
             directions = \"down\"\n[analysis]\nmax_transient_periods = 4000\n\
             [integrator]\nrtol = {tol:e}\natol = {tol:e}\ngrazing_events = {grazing}\n"
        );
        let plan = Plan::from_text(&text, "spur-dips.toml", "spur-dips").unwrap();
        let out = tmp(&format!("dips-{tol:e}-{grazing}"));
        let opts = RunOptions {
            out: Some(out.clone()),
            threads: Some(2),
            ..RunOptions::default()
        };
        run_plan(&plan, &opts).unwrap();
        let batch = OpenedFile::open(&out.join("regimes.parquet"))
            .unwrap()
            .read_all()
            .unwrap();
        let omega = column::<Float64Array>(&batch, "omega_h").unwrap();
        let regime = column::<StringArray>(&batch, "regime").unwrap();
        let period = column::<UInt32Array>(&batch, "period").unwrap();
        let i = (0..batch.num_rows())
            .find(|&i| (omega.value(i) - 0.38).abs() < 1e-9)
            .expect("a row at 0.38");
        let _ = fs::remove_dir_all(&out);
        let p = (!period.is_null(i)).then(|| period.value(i));
        format!("{} {p:?}", regime.value(i))
    };
    let reference = label_at_038(1e-12, true);
    assert_eq!(reference, label_at_038(1e-12, false), "the reference");
    assert_eq!(label_at_038(1e-9, true), reference);
    assert_ne!(
        label_at_038(1e-9, false),
        reference,
        "without dips the label is right as well: this test no longer sees them"
    );
}
