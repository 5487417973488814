//! Speed ranges to avoid: synthetic `regimes.parquet` files written with the engine's own
//! writer (so the schema is the real one), whose intervals are known by construction; CSV and
//! Parquet round trips; and the shipped physical example's [physical] table converted to the
//! numbers its header quotes.

use std::f64::consts::PI;
use std::fs;
use std::path::{Path, PathBuf};

use gearsweep_solver::integrate::Stats;
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::physical::{PhysicalGears, SpeedScale};
use gearsweep_solver::report::{Contact, ContactLabel, PointReport, Regime};
use gearsweep_sweep::arrow::array::{Array, Float64Array, StringArray, UInt64Array};
use gearsweep_sweep::output::{
    write_file, writer_properties, Layout, OpenedFile, PointRecord, Status,
};
use gearsweep_sweep::zones::{
    write_csv, write_parquet, zones, zones_with, Zone, ZoneError, ZoneTable, META_OMEGA_N, META_Z1,
};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearsweep-zones-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// A report with just what the zones read; the rest is plausible filler.
fn report(regime: Regime, period: Option<u32>, contact: Option<ContactLabel>) -> PointReport {
    PointReport {
        regime,
        period,
        lyapunov_max: f64::NAN,
        lyapunov_error: f64::NAN,
        lyapunov_band: f64::NAN,
        section_period: f64::NAN,
        lyapunov_spectrum: None,
        transient_periods: 100,
        settled: true,
        contact: contact.map(|label| Contact {
            drive: 1.0,
            separation: 0.0,
            back: 0.0,
            label,
        }),
        spectral_peaks: Vec::new(),
        xn_min: 0.0,
        xn_max: 1.0,
        xn_rms: 0.5,
        poincare: Vec::new(),
        dim: 14,
        final_state: vec![0.0; 14],
        handover: None,
        stats: Stats::default(),
        note: None,
        floquet_max: None,
        orbit_residual: None,
        orbit_checked: false,
    }
}

use ContactLabel::{DoubleSided as Double, NoImpact as NoI, SingleSided as Single};
use Regime::{Chaotic, Periodic, QuasiPeriodic, Unconverged};

/// (axis values, branch, report or the status of an unanalysed point)
type Spec = (Vec<f64>, &'static str, Result<PointReport, Status>);

fn write_regimes(dir: &Path, axes: &[&str], rows: Vec<Spec>, meta: &[(&str, String)]) {
    let layout = Layout::new(&axes.iter().map(|s| s.to_string()).collect::<Vec<_>>());
    let records: Vec<PointRecord> = rows
        .into_iter()
        .enumerate()
        .map(|(k, (axis_values, branch, r))| {
            let (status, report) = match r {
                Ok(rep) => (Status::of_regime(rep.regime), Some(rep)),
                Err(s) => (s, None),
            };
            PointRecord {
                point: k as u32,
                axis_values,
                branch: branch.to_string(),
                status,
                note: None,
                report,
            }
        })
        .collect();
    let (regimes, _) = layout.encode(&records).expect("encodes");
    let meta: Vec<(String, String)> = meta
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    write_file(
        &dir.join("regimes.parquet"),
        &regimes,
        writer_properties(&meta, 4), // several row groups: zones must read across batches
    )
    .expect("writes");
}

/// The 1-D case: `up` in ascending order, `down` written in descending order (as the engine
/// writes a down branch). ω_h = 1.0, 1.1, …, 2.0.
fn one_d_rows() -> Vec<Spec> {
    let w = |k: usize| 1.0 + 0.1 * k as f64;
    let up: Vec<Result<PointReport, Status>> = vec![
        Ok(report(Periodic, Some(1), Some(NoI))),    // 1.0
        Ok(report(Periodic, Some(1), Some(NoI))),    // 1.1
        Ok(report(Periodic, Some(1), Some(NoI))),    // 1.2
        Ok(report(Periodic, Some(2), Some(NoI))),    // 1.3  zone A: not period-1
        Ok(report(Periodic, Some(2), Some(Single))), // 1.4  zone A
        Ok(report(Chaotic, None, Some(Double))),     // 1.5  zone A
        Ok(report(Periodic, Some(1), Some(NoI))),    // 1.6
        Ok(report(Periodic, Some(1), Some(Single))), // 1.7  zone B: period-1 with separation
        Ok(report(Periodic, Some(1), Some(NoI))),    // 1.8
        Ok(report(Unconverged, None, None)),         // 1.9  zone C: unknown is not safe
        Ok(report(Periodic, Some(1), Some(NoI))),    // 2.0
    ];
    let mut rows: Vec<Spec> = up
        .into_iter()
        .enumerate()
        .map(|(k, r)| (vec![w(k)], "up", r))
        .collect();
    for k in (0..=10).rev() {
        let r = match k {
            0 => Ok(report(QuasiPeriodic, None, Some(Double))), // zone at the lower end
            10 => Err(Status::InvalidParams),                   // zone at the upper end
            _ => Ok(report(Periodic, Some(1), Some(NoI))),
        };
        rows.push((vec![w(k)], "down", r));
    }
    rows
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

fn span(z: &Zone) -> (f64, f64) {
    (z.from.axis, z.to.axis)
}

#[test]
fn intervals_of_a_one_d_sweep_with_rpm_from_metadata() {
    let dir = tmp("one-d");
    // ω_n = 1e4 rad/s, z_1 = 12: rpm = ω_h · 30·1e4/(12π) = ω_h · 25000/π; Hz = ω_h · 1e4/2π.
    write_regimes(
        &dir,
        &["omega_h"],
        one_d_rows(),
        &[(META_OMEGA_N, "10000".into()), (META_Z1, "12".into())],
    );
    let z = zones(&dir).expect("zones");
    assert_eq!(z.len(), 5, "{}", ZoneTable(&z));

    let (a, b, c) = (&z[0], &z[1], &z[2]);
    assert_eq!(a.branch, "up");
    assert_eq!(a.axis, "omega_h");
    assert!(a.fixed.is_empty());
    assert!(close(span(a).0, 1.3) && close(span(a).1, 1.5), "{a:?}");
    assert_eq!((a.points, a.not_period1, a.separating), (3, 3, 2));
    assert_eq!(
        a.regimes,
        vec![("period-2".to_string(), 2), ("chaotic".to_string(), 1)]
    );
    assert_eq!(
        a.contacts,
        vec![
            ("no-impact".to_string(), 1),
            ("single-sided-impact".to_string(), 1),
            ("double-sided-impact".to_string(), 1)
        ]
    );
    assert!(close(a.clear_below.unwrap().axis, 1.2));
    assert!(close(a.clear_above.unwrap().axis, 1.6));
    // Conversion from the metadata.
    assert!(close(a.from.rpm.unwrap(), 1.3 * 25000.0 / PI));
    assert!(close(a.to.rpm.unwrap(), 1.5 * 25000.0 / PI));
    assert!(close(a.from.mesh_hz.unwrap(), 1.3 * 1e4 / (2.0 * PI)));
    assert!(close(
        a.clear_below.unwrap().rpm.unwrap(),
        1.2 * 25000.0 / PI
    ));

    assert!(close(span(b).0, 1.7) && close(span(b).1, 1.7));
    assert_eq!((b.points, b.not_period1, b.separating), (1, 0, 1));
    assert_eq!(b.regimes, vec![("period-1".to_string(), 1)]);

    assert!(close(span(c).0, 1.9) && close(span(c).1, 1.9));
    assert_eq!(c.regimes, vec![("unconverged".to_string(), 1)]);
    assert!(c.contacts.is_empty());

    // The down branch, written 2.0 → 1.0, is read in axis order; its zones sit at the ends.
    let (d, e) = (&z[3], &z[4]);
    assert_eq!((d.branch.as_str(), e.branch.as_str()), ("down", "down"));
    assert!(close(span(d).0, 1.0) && d.clear_below.is_none());
    assert!(close(d.clear_above.unwrap().axis, 1.1));
    assert_eq!(d.regimes, vec![("quasi-periodic".to_string(), 1)]);
    assert!(close(span(e).0, 2.0) && e.clear_above.is_none());
    assert_eq!(e.regimes, vec![("invalid-params".to_string(), 1)]);

    let table = ZoneTable(&z).to_string();
    assert!(table.contains("5 zones"), "{table}");
    assert!(table.contains("1.3–1.5 (1.2..1.6)"), "{table}");
    assert!(table.contains("10345–11937"), "{table}"); // 1.3·25000/π, 1.5·25000/π
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn conversion_given_by_the_caller_and_none() {
    let dir = tmp("no-meta");
    write_regimes(&dir, &["omega_h"], one_d_rows(), &[]);
    let plain = zones(&dir).unwrap();
    assert!(plain
        .iter()
        .all(|z| z.from.rpm.is_none() && z.to.mesh_hz.is_none()));
    let s = SpeedScale::from_rpm_per_omega_h(1000.0, 10).unwrap();
    let conv = zones_with(&dir, Some(s)).unwrap();
    assert_eq!(conv.len(), plain.len());
    assert!(close(conv[0].from.rpm.unwrap(), 1300.0));
    // Mesh Hz two ways: z_1 n_1/60 = 10·1300/60.
    assert!(close(conv[0].from.mesh_hz.unwrap(), 10.0 * 1300.0 / 60.0));
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn two_d_sweep_gives_zones_per_line_along_omega_h() {
    let dir = tmp("two-d");
    // Axes (b, ω_h): ω_h is the speed axis although it is the second axis.
    let p = |n: u32| Ok(report(Periodic, Some(n), Some(NoI)));
    let rows: Vec<Spec> = vec![
        (vec![0.2, 1.0], "0", p(1)),
        (vec![0.4, 1.0], "0", p(2)),
        (vec![0.2, 2.0], "0", p(2)),
        (vec![0.4, 2.0], "0", p(2)),
        (vec![0.2, 3.0], "0", p(1)),
        (vec![0.4, 3.0], "0", p(1)),
    ];
    write_regimes(&dir, &["b", "omega_h"], rows, &[]);
    let z = zones(&dir).unwrap();
    assert_eq!(z.len(), 2, "{}", ZoneTable(&z));
    assert_eq!(z[0].fixed, vec![("b".to_string(), 0.2)]);
    assert_eq!(span(&z[0]), (2.0, 2.0));
    assert_eq!(z[1].fixed, vec![("b".to_string(), 0.4)]);
    assert_eq!(span(&z[1]), (1.0, 2.0));
    assert_eq!(z[1].axis, "omega_h");
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn csv_and_parquet_carry_the_zones() {
    let dir = tmp("write");
    write_regimes(
        &dir,
        &["omega_h"],
        one_d_rows(),
        &[(META_OMEGA_N, "10000".into()), (META_Z1, "12".into())],
    );
    let z = zones(&dir).unwrap();

    let csv = dir.join("zones.csv");
    write_csv(&z, &csv).unwrap();
    let text = fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + z.len());
    assert!(lines[0].starts_with("branch,fixed,axis,from,to,rpm_from,rpm_to,"));
    // The first zone's row: fields split on commas outside quotes.
    let row = split_csv(lines[1]);
    assert_eq!(row[0], "up");
    assert!(close(row[3].parse().unwrap(), 1.3));
    assert!(close(row[5].parse().unwrap(), 1.3 * 25000.0 / PI));
    assert_eq!(row[13], "3");
    assert_eq!(row[16], "period-2 ×2, chaotic ×1");

    let pq = dir.join("zones.parquet");
    write_parquet(&z, &pq).unwrap();
    let mut f = OpenedFile::open(&pq).unwrap();
    let b = f.next_batch().unwrap().unwrap();
    assert_eq!(b.num_rows(), z.len());
    let from = b
        .column_by_name("rpm_from")
        .unwrap()
        .as_any()
        .downcast_ref::<Float64Array>()
        .unwrap();
    let points = b
        .column_by_name("points")
        .unwrap()
        .as_any()
        .downcast_ref::<UInt64Array>()
        .unwrap();
    let regimes = b
        .column_by_name("first_regime")
        .unwrap()
        .as_any()
        .downcast_ref::<StringArray>()
        .unwrap();
    for (k, zone) in z.iter().enumerate() {
        assert!(close(from.value(k), zone.from.rpm.unwrap()));
        assert_eq!(points.value(k), zone.points as u64);
        assert_eq!(regimes.value(k), zone.regimes[0].0);
    }
    // Unknown values are nulls: the lower-end zone of `down` has no clear point below.
    let below = b
        .column_by_name("clear_below")
        .unwrap()
        .as_any()
        .downcast_ref::<Float64Array>()
        .unwrap();
    assert!(below.is_null(3) && !below.is_null(0));
    let _ = fs::remove_dir_all(&dir);
}

fn split_csv(line: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut quoted = false;
    for ch in line.chars() {
        match ch {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(String::new()),
            c => out.last_mut().unwrap().push(c),
        }
    }
    out
}

#[test]
fn missing_file_and_foreign_file_are_errors() {
    let dir = tmp("missing");
    assert!(matches!(zones(&dir), Err(ZoneError::NotFound(_))));
    // A Parquet file that is not a regimes file (here: a zones file) names what is missing.
    write_parquet(&[], &dir.join("zones.parquet")).unwrap();
    let e = zones(&dir.join("zones.parquet")).unwrap_err();
    assert!(matches!(e, ZoneError::Column { .. }), "{e}");
    assert!(
        e.to_string().contains("not a gearsweep regimes file"),
        "{e}"
    );
    let _ = fs::remove_dir_all(&dir);
}

/// The shipped physical example.
fn physical_example() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sweeps/physical-automotive.toml");
    fs::read_to_string(path).expect("sweeps/physical-automotive.toml exists")
}

#[test]
fn physical_example_converts_to_the_numbers_its_header_quotes() {
    let doc: toml::Table = toml::from_str(&physical_example()).expect("TOML");
    let table = doc["physical"].as_table().expect("[physical] table");
    let pairs: Vec<(&str, f64)> = table
        .iter()
        .map(|(k, v)| {
            let x = v
                .as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .unwrap_or_else(|| panic!("{k} is not a number"));
            (k.as_str(), x)
        })
        .collect();
    let g = PhysicalGears::from_pairs(&pairs).expect("the example is valid");
    let base = BevelParams::preset("paper-deadzone").unwrap();
    let (p, d) = g.to_dimensionless(&base).expect("converts");
    // The header's numbers, rounded as printed there (relative 1e-3 or one unit of the last
    // printed digit).
    let near = |name: &str, got: f64, want: f64, tol: f64| {
        assert!((got - want).abs() <= tol, "{name}: {got} vs header {want}");
    };
    near("m_e", d.m_e, 0.833, 5e-4);
    near("omega_n", d.omega_n, 1.898e4, 5.0);
    near("omega_n Hz", d.omega_n / (2.0 * PI), 3020.0, 0.5);
    near("f_pm", p.f_pm, 0.377, 5e-4);
    near("epsilon1", p.epsilon[0], 0.0254, 5e-5);
    near("epsilon2", p.epsilon[1], 0.0085, 5e-5);
    near("k_hp", p.k_hp, 0.417, 5e-4);
    near("k_hg", p.k_hg, 0.185, 5e-4);
    near("zeta_h", p.zeta_h, 0.051, 5e-4);
    near("k_xp", p.k[0], 0.555, 5e-4);
    near("k_zg", p.k[5], 0.617, 5e-4);
    near("b", p.b, 1.0, 0.0);
    near("rpm/omega_h", d.scale.rpm_per_omega_h(), 16474.0, 0.5);
    near("omega_h(500)", d.scale.omega_h_from_rpm(500.0), 0.030, 5e-4);
    near(
        "omega_h(9000)",
        d.scale.omega_h_from_rpm(9000.0),
        0.546,
        5e-4,
    );
    near("Hz(500)", d.scale.mesh_hz_from_rpm(500.0), 92.0, 0.5);
    near("Hz(9000)", d.scale.mesh_hz_from_rpm(9000.0), 1650.0, 0.5);
    // The header's static mesh deflection: F_pm / k_m = 22 µm.
    near("deflection µm", d.f_mesh / g.k_m * 1e6, 22.0, 0.5);
}

/// A real (tiny) continuation run: every zone agrees with the rows of its regimes.parquet.
const REAL: &str = r#"# tiny continuation for the zones test
[model]
preset = "paper"
[[axis]]
name = "omega_h"
values = [1.5, 1.7, 1.96, 2.2, 2.5]
[run]
mode = "continuation"
directions = "both"
[analysis]
transient_block = 50
max_transient_periods = 800
record_periods = 64
p_max = 16
lyapunov = false
[integrator]
rtol = 1e-8
atol = 1e-8
"#;

#[test]
fn zones_of_a_real_run_agree_with_its_regimes_file() {
    use gearsweep_sweep::{run, RunOptions, SpecSource};
    let dir = tmp("real");
    run(
        &SpecSource::Text {
            name: "real.toml".into(),
            text: REAL.into(),
        },
        &RunOptions {
            out: Some(dir.clone()),
            ..Default::default()
        },
    )
    .expect("runs");
    let z = zones(&dir).expect("zones");

    // Read the rows independently and flag them by the documented rule.
    let mut f = OpenedFile::open(&dir.join("regimes.parquet")).unwrap();
    let mut rows: Vec<(String, f64, bool, String)> = Vec::new();
    while let Some(b) = f.next_batch().unwrap() {
        let s = |n: &str| {
            b.column_by_name(n)
                .unwrap()
                .as_any()
                .downcast_ref::<StringArray>()
                .unwrap()
                .clone()
        };
        let (branch, regime, contact, status) =
            (s("branch"), s("regime"), s("contact_label"), s("status"));
        let w = b
            .column_by_name("omega_h")
            .unwrap()
            .as_any()
            .downcast_ref::<Float64Array>()
            .unwrap()
            .clone();
        let period = b
            .column_by_name("period")
            .unwrap()
            .as_any()
            .downcast_ref::<gearsweep_sweep::arrow::array::UInt32Array>()
            .unwrap()
            .clone();
        for i in 0..b.num_rows() {
            let period1 =
                !regime.is_null(i) && regime.value(i) == "periodic" && period.value(i) == 1;
            let impact = !contact.is_null(i) && contact.value(i) != "no-impact";
            let label = if regime.is_null(i) {
                status.value(i).to_string()
            } else if regime.value(i) == "periodic" {
                format!("period-{}", period.value(i))
            } else {
                regime.value(i).to_string()
            };
            rows.push((
                branch.value(i).to_string(),
                w.value(i),
                !period1 || impact,
                label,
            ));
        }
    }
    assert_eq!(rows.len(), 10, "5 points × 2 branches");
    for (branch, w, flagged, label) in &rows {
        let inside: Vec<&Zone> = z
            .iter()
            .filter(|zz| &zz.branch == branch && zz.from.axis <= *w && *w <= zz.to.axis)
            .collect();
        if *flagged {
            assert_eq!(inside.len(), 1, "{branch} ω_h={w} ({label}) in one zone");
            assert!(inside[0].regimes.iter().any(|(l, _)| l == label));
        } else {
            assert!(inside.is_empty(), "{branch} ω_h={w} ({label}) is clear");
        }
    }
    for zz in &z {
        let members = rows
            .iter()
            .filter(|r| r.0 == zz.branch && zz.from.axis <= r.1 && r.1 <= zz.to.axis)
            .count();
        assert_eq!(members, zz.points, "{zz:?}");
        for clear in [zz.clear_below, zz.clear_above].into_iter().flatten() {
            let r = rows
                .iter()
                .find(|r| r.0 == zz.branch && r.1 == clear.axis)
                .unwrap();
            assert!(!r.2, "the neighbour of a zone is clear");
        }
    }
    println!("{}", ZoneTable(&z));
    let _ = fs::remove_dir_all(&dir);
}
