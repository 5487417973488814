//! The pictures a run leaves, checked against the run's own data: small real sweeps through
//! `gearsweep_sweep::run`, then the expected pixels are computed here from `regimes.parquet`
//! and `poincare.parquet` (read with arrow, independently of `pictures::load`) and the layout's
//! documented linear mapping (`PixelRect`), and compared with the rendered raster, which is in
//! turn compared byte for byte with the decoded PNG that `write_all` wrote.

use std::collections::HashMap;
use std::fs;
use std::path::{Path, PathBuf};

use gearsweep_solver::report::{ContactLabel, Regime};
use gearsweep_sweep::arrow::array::{Array, Float64Array, StringArray, UInt32Array};
use gearsweep_sweep::arrow::record_batch::RecordBatch;
use gearsweep_sweep::execute::{merge, run, RunOptions};
use gearsweep_sweep::output::{column, OpenedFile};
use gearsweep_sweep::pictures::{self, load, render};
use gearsweep_sweep::plan::SpecSource;
use gearsweep_sweep::plot::html::{base64, escape};
use gearsweep_sweep::plot::{Branch, Category, PixelRect, Raster, RegimeClass, MISSING_RGB};

/// Continuation both ways over eleven ω_h values of the paper preset, with short budgets.
/// They give period-1, period-4, quasi-periodic and unconverged points, and one point where
/// the branches disagree (ω_h = 1.8); the test takes whatever the run gives from the files.
const LINE: &str = r#"# 1-D continuation for the picture tests
[model]
preset = "paper"
[[axis]]
name = "omega_h"
linspace = [1.5, 2.5, 11]
[run]
mode = "continuation"
directions = "both"
[analysis]
transient_block = 100
max_transient_periods = 1000
record_periods = 64
p_max = 16
lyapunov = true
lyapunov_blocks = 4
lyapunov_block_periods = 8
[integrator]
rtol = 1e-7
atol = 1e-7
"#;

/// A 2-D independent map, 4 × 3 points (unevenly spaced in b). These budgets give
/// period-1, period-4, quasi-periodic and unconverged cells, and all three contact labels.
const MAP: &str = r#"# 2-D map for the picture tests
[model]
preset = "paper"
[[axis]]
name = "omega_h"
values = [1.5, 1.9, 2.2, 2.5]
[[axis]]
name = "b"
values = [0.1, 0.26, 0.6]
[run]
mode = "independent"
[analysis]
transient_block = 100
max_transient_periods = 800
record_periods = 64
p_max = 16
lyapunov = true
lyapunov_blocks = 4
lyapunov_block_periods = 8
[integrator]
rtol = 1e-7
atol = 1e-7
"#;

/// Multistart: three ω_h values, three starts each.
const MULTI: &str = r#"# multistart for the picture tests
[model]
preset = "paper"
[[axis]]
name = "omega_h"
values = [1.6, 2.0, 2.4]
[run]
mode = "multistart"
starts = 3
seed = 7
spread = 0.5
[analysis]
transient_block = 10
max_transient_periods = 30
record_periods = 16
p_max = 8
lyapunov = false
[integrator]
rtol = 1e-6
atol = 1e-6
"#;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearsweep-pictures-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

fn run_text(text: &str, out: &Path) {
    run(
        &SpecSource::Text {
            name: "pictures.toml".into(),
            text: text.into(),
        },
        &RunOptions {
            out: Some(out.to_path_buf()),
            ..Default::default()
        },
    )
    .expect("the sweep runs");
}

fn read_all(path: &Path) -> RecordBatch {
    OpenedFile::open(path)
        .and_then(OpenedFile::read_all)
        .expect("readable")
}

fn col<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> &'a T {
    column(b, name).unwrap_or_else(|| panic!("column {name} of the expected type"))
}

/// A regimes row as the test reads it.
struct Row {
    point: u32,
    axis: Vec<f64>,
    branch: String,
    class: Option<RegimeClass>,
    contact: Option<ContactLabel>,
}

fn rows(dir: &Path, axes: &[&str]) -> Vec<Row> {
    let b = read_all(&dir.join("regimes.parquet"));
    let point = col::<UInt32Array>(&b, "point");
    let branch = col::<StringArray>(&b, "branch");
    let regime = col::<StringArray>(&b, "regime");
    let period = col::<UInt32Array>(&b, "period");
    let contact = col::<StringArray>(&b, "contact_label");
    let axis: Vec<&Float64Array> = axes.iter().map(|a| col::<Float64Array>(&b, a)).collect();
    (0..b.num_rows())
        .map(|i| Row {
            point: point.value(i),
            axis: axis.iter().map(|c| c.value(i)).collect(),
            branch: branch.value(i).to_string(),
            class: (!regime.is_null(i)).then(|| {
                let r = Regime::parse(regime.value(i)).expect("a known regime");
                RegimeClass::classify(r, (!period.is_null(i)).then(|| period.value(i)))
            }),
            contact: (!contact.is_null(i)).then(|| match contact.value(i) {
                "no-impact" => ContactLabel::NoImpact,
                "single-sided-impact" => ContactLabel::SingleSided,
                "double-sided-impact" => ContactLabel::DoubleSided,
                other => panic!("unknown contact label {other}"),
            }),
        })
        .collect()
}

/// (point, branch) → x_n samples, from poincare.parquet.
fn poincare_xn(dir: &Path) -> HashMap<(u32, String), Vec<f64>> {
    let b = read_all(&dir.join("poincare.parquet"));
    let point = col::<UInt32Array>(&b, "point");
    let branch = col::<StringArray>(&b, "branch");
    let x = col::<Float64Array>(&b, "x_n");
    let mut m: HashMap<(u32, String), Vec<f64>> = HashMap::new();
    for i in 0..b.num_rows() {
        m.entry((point.value(i), branch.value(i).to_string()))
            .or_default()
            .push(x.value(i));
    }
    m
}

/// Decode a PNG file into a raster (8-bit RGB, as written).
fn decode_png(path: &Path) -> Raster {
    let dec = png::Decoder::new(fs::File::open(path).expect("png exists"));
    let mut reader = dec.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("one frame");
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    Raster {
        width: info.width,
        height: info.height,
        rgb: buf,
    }
}

fn assert_same_pixels(file: &Path, drawn: &Raster, size: (u32, u32)) {
    let png = decode_png(file);
    assert_eq!((png.width, png.height), size, "{}", file.display());
    assert_eq!((drawn.width, drawn.height), size);
    assert!(
        png.rgb == drawn.rgb,
        "{} differs from the render",
        file.display()
    );
}

/// The value range `(lo, hi)` onto pixels `lo_px..=hi_px` as `PixelRect` documents it.
fn expect_px(v: f64, range: (f64, f64), lo: i32, hi: i32) -> i32 {
    let len = (hi - lo) as f64;
    let t = (v - range.0) / (range.1 - range.0);
    if len >= 0.0 {
        lo + (len * t + 1e-3).floor() as i32
    } else {
        lo + (len * t - 1e-3).ceil() as i32
    }
}

fn expect_pixel(area: PixelRect, xr: (f64, f64), yr: (f64, f64), x: f64, y: f64) -> (i32, i32) {
    (
        expect_px(x, xr, area.x0, area.x1 - 1),
        expect_px(y, yr, area.y1 - 1, area.y0),
    )
}

/// Whether `px` is the colour `c` blended over white with some opacity in (0, 1] (within
/// `tol` per channel): what a translucent marker of colour `c` leaves.
fn tint_of(px: [u8; 3], c: [u8; 3], tol: f64) -> bool {
    let k = (0..3)
        .max_by_key(|&i| 255 - c[i] as i32)
        .expect("3 channels");
    let depth = 255.0 - c[k] as f64;
    if depth == 0.0 {
        return false;
    }
    let t = (255.0 - px[k] as f64) / depth;
    t > 0.05
        && t <= 1.0 + 1e-9
        && (0..3).all(|i| (px[i] as f64 - (255.0 + t * (c[i] as f64 - 255.0))).abs() <= tol)
}

fn html_of(dir: &Path) -> String {
    fs::read_to_string(dir.join("report.html")).expect("report.html written")
}

/// The report shows the spec, one embedded data-URI image per picture (the very PNG bytes of
/// the files), and the zones table with one row per zone of `zones(dir)`.
fn check_report(dir: &Path, spec: &str, pngs: &[&str]) {
    let html = html_of(dir);
    assert!(html.contains(&escape(spec)), "spec text in the report");
    assert_eq!(
        html.matches("<img src=\"data:image/png;base64,").count(),
        pngs.len()
    );
    for p in pngs {
        let bytes = fs::read(dir.join(p)).expect("png");
        assert!(html.contains(&base64(&bytes)), "{p} embedded verbatim");
    }
    let zones = gearsweep_sweep::zones::zones(dir).expect("zones");
    let table = pictures::zones_table(&zones);
    let section = html
        .split("<h2>Speed ranges to avoid</h2>")
        .nth(1)
        .and_then(|s| s.split("<h2>").next())
        .expect("zones section");
    if zones.is_empty() {
        assert!(section.contains("None:"));
    } else {
        assert_eq!(section.matches("<tr>").count(), zones.len() + 1);
        for (row, z) in table.rows.iter().zip(&zones) {
            let cells: String = row
                .iter()
                .map(|c| format!("<td>{}</td>", escape(c)))
                .collect();
            assert!(section.contains(&cells), "zone row {row:?}");
            // The row says what the zone is: its branch and its regimes.
            assert!(row[0].starts_with(&z.branch));
            assert!(row.contains(&z.regime_summary()));
        }
    }
}

#[test]
fn one_d_continuation_diagram_shows_the_data() {
    let dir = tmp("line");
    run_text(LINE, &dir);
    for f in ["bifurcation.png", "bifurcation.svg", "report.html"] {
        assert!(dir.join(f).is_file(), "{f} written");
    }
    let svg = fs::read_to_string(dir.join("bifurcation.svg")).expect("svg");
    assert!(svg.starts_with("<svg") && svg.contains("ω_h (mesh frequency / ω_n)"));

    let data = load(&dir).expect("load");
    let pics = render(&data).expect("render");
    let (raster, layout) = pics.bifurcation.as_ref().expect("a 1-D run has a diagram");
    assert!(pics.maps.is_empty());
    assert_same_pixels(&dir.join("bifurcation.png"), raster, (1200, 800));

    let rows = rows(&dir, &["omega_h"]);
    assert_eq!(rows.len(), 22, "11 points × up and down");
    let xn = poincare_xn(&dir);

    // The x range spans the sweep with half a step beyond each end (cells own their nearest
    // interval); the y range covers every drawn x_n and ±b (b = 0.26 in the paper preset).
    let step = 0.1;
    assert!((layout.x_range.0 - (1.5 - step / 2.0)).abs() < 1e-12);
    assert!((layout.x_range.1 - (2.5 + step / 2.0)).abs() < 1e-12);
    let mut drawn = 0;
    for r in &rows {
        if r.class == Some(RegimeClass::Unbounded) {
            continue;
        }
        for &x in xn.get(&(r.point, r.branch.clone())).into_iter().flatten() {
            if x.is_finite() {
                drawn += 1;
                assert!(layout.y_range.0 <= x && x <= layout.y_range.1);
            }
        }
    }
    assert!(layout.y_range.0 <= -0.26 && layout.y_range.1 >= 0.26);
    assert_eq!(
        layout.points_drawn, drawn,
        "every finite Poincaré x_n is drawn"
    );
    assert!(drawn >= 22 * 32, "enough points to test: {drawn}");

    // Every point's pixel carries its regime's colour (a tint of it: markers are
    // translucent); where up and down markers of different regimes overlap the blend may
    // differ, so all must be non-white and nearly all a clean tint.
    let (mut tinted, mut total) = (0, 0);
    for r in &rows {
        let Some(class) = r.class.filter(|c| *c != RegimeClass::Unbounded) else {
            continue;
        };
        for &x in xn.get(&(r.point, r.branch.clone())).into_iter().flatten() {
            let p = expect_pixel(
                layout.plot_area,
                layout.x_range,
                layout.y_range,
                r.axis[0],
                x,
            );
            assert_eq!(p, layout.to_pixel(r.axis[0], x));
            let px = raster.pixel(p.0, p.1).expect("inside");
            assert_ne!(px, [255, 255, 255], "marker at {p:?} for x_n = {x}");
            total += 1;
            tinted += tint_of(px, class.rgb(), 40.0) as usize;
        }
    }
    assert!(
        tinted as f64 >= 0.9 * total as f64,
        "{tinted} of {total} marker pixels are tints of their regime colour"
    );

    // Regime strips: one per direction, up first; along the middle line of each strip the
    // pixels of each regime colour make up that regime's share of the direction's rows
    // (equal cells: the axis is evenly spaced), within one pixel per cell edge.
    assert_eq!(
        layout.strips.iter().map(|s| s.0).collect::<Vec<_>>(),
        vec![Branch::Up, Branch::Down]
    );
    for (branch, lane) in &layout.strips {
        let name = if *branch == Branch::Up { "up" } else { "down" };
        let mine: Vec<&Row> = rows.iter().filter(|r| r.branch == name).collect();
        assert_eq!(mine.len(), 11);
        let y = (lane.y0 + lane.y1) / 2;
        let mut counts: HashMap<[u8; 3], i32> = HashMap::new();
        for x in lane.x0..lane.x1 {
            *counts
                .entry(raster.pixel(x, y).expect("inside"))
                .or_default() += 1;
        }
        let width = lane.width() as f64;
        let mut accounted = 0;
        for class in RegimeClass::ALL {
            let n = mine
                .iter()
                .filter(|r| r.class.unwrap_or(RegimeClass::Unconverged) == class)
                .count();
            let want = width * n as f64 / mine.len() as f64;
            let got = counts.get(&class.rgb()).copied().unwrap_or(0);
            accounted += got;
            assert!(
                (got as f64 - want).abs() <= mine.len() as f64 + 1.0,
                "{name} strip: {} has {got} px, expected {want:.1}",
                class.label()
            );
        }
        assert_eq!(accounted, lane.width(), "the strip is only regime colours");
        // And each point's cell centre has its own colour.
        for r in &mine {
            let px = expect_px(r.axis[0], layout.x_range, lane.x0, lane.x1 - 1);
            let want = r.class.unwrap_or(RegimeClass::Unconverged).rgb();
            assert_eq!(
                raster.pixel(px, y),
                Some(want),
                "{name} at ω_h = {}",
                r.axis[0]
            );
        }
    }

    // The dashed ±b lines: on the pixel rows of x_n = ±0.26, dashes of length 6 with gaps
    // of 4 (plotters draws both end pixels of each 6-px segment: 7 on, 3 off) cover 70 % of
    // the width; markers may hide some.
    for b in [0.26, -0.26] {
        let (_, py) = layout.to_pixel(layout.x_range.0, b);
        let grey = (layout.plot_area.x0..layout.plot_area.x1)
            .filter(|&x| raster.pixel(x, py) == Some([120, 120, 120]))
            .count() as f64;
        let share = grey / layout.plot_area.width() as f64;
        assert!((0.55..=0.71).contains(&share), "±b line at {b}: {share:.2}");
    }

    check_report(&dir, LINE, &["bifurcation.png"]);
    // The summary table: its intervals tile each branch, and every point inside an interval
    // has the interval's label (read from regimes.parquet here).
    let table = pictures::summary_table(&data);
    let html = html_of(&dir);
    let summary = html
        .split("<h2>Summary</h2>")
        .nth(1)
        .and_then(|s| s.split("</table>").next())
        .expect("summary table");
    assert_eq!(summary.matches("<tr>").count(), table.rows.len() + 1);
    let mut covered = 0;
    for row in &table.rows {
        let (from, to): (f64, f64) = (row[1].parse().unwrap(), row[2].parse().unwrap());
        let (lo, hi) = (from.min(to) - 1e-9, from.max(to) + 1e-9);
        let inside: Vec<&Row> = rows
            .iter()
            .filter(|r| r.branch == row[0] && (lo..=hi).contains(&r.axis[0]))
            .collect();
        assert_eq!(inside.len().to_string(), row[4], "{row:?}");
        for r in inside {
            let label = match r.class {
                Some(RegimeClass::Period1) => "period-1".to_string(),
                Some(RegimeClass::Period2) => "period-2".to_string(),
                Some(RegimeClass::Period4) => "period-4".to_string(),
                Some(RegimeClass::Period8) => "period-8".to_string(),
                Some(RegimeClass::PeriodOther) => row[3].clone(), // period-N, N not 1/2/4/8
                Some(c) => c.label().to_string(),
                None => row[3].clone(),
            };
            assert_eq!(label, row[3], "{row:?} at ω_h = {}", r.axis[0]);
        }
        covered += row[4].parse::<usize>().unwrap();
    }
    assert_eq!(covered, rows.len(), "the intervals cover every row once");
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn two_d_maps_colour_each_cell_by_its_row() {
    let dir = tmp("map");
    run_text(MAP, &dir);
    for f in ["regime-map.png", "contact-map.png", "report.html"] {
        assert!(dir.join(f).is_file(), "{f} written");
    }
    assert!(!dir.join("bifurcation.png").exists());
    let data = load(&dir).expect("load");
    let pics = render(&data).expect("render");
    assert!(pics.bifurcation.is_none());
    let files: Vec<&str> = pics.maps.iter().map(|m| m.file.as_str()).collect();
    assert_eq!(files, vec!["regime-map.png", "contact-map.png"]);

    let rows = rows(&dir, &["omega_h", "b"]);
    assert_eq!(rows.len(), 12);
    let mut classes: Vec<_> = rows.iter().map(|r| r.class).collect();
    classes.sort();
    classes.dedup();
    assert!(
        classes.len() >= 2,
        "the test needs several regimes: {classes:?}"
    );
    let regime_map = &pics.maps[0];
    let contact_map = &pics.maps[1];
    for m in &pics.maps {
        assert_same_pixels(&dir.join(&m.file), &m.raster, (1000, 800));
    }
    for r in &rows {
        let want = r.class.map_or(MISSING_RGB, |c| c.rgb());
        let p = regime_map.layout.to_pixel(r.axis[0], r.axis[1]);
        assert_eq!(
            p,
            expect_pixel(
                regime_map.layout.plot_area,
                regime_map.layout.x_range,
                regime_map.layout.y_range,
                r.axis[0],
                r.axis[1]
            )
        );
        assert_eq!(
            regime_map.raster.pixel(p.0, p.1),
            Some(want),
            "regime at {:?}",
            r.axis
        );
        let want = r.contact.map_or(MISSING_RGB, |c| c.rgb());
        let p = contact_map.layout.to_pixel(r.axis[0], r.axis[1]);
        assert_eq!(
            contact_map.raster.pixel(p.0, p.1),
            Some(want),
            "contact at {:?}",
            r.axis
        );
    }
    // The legends name exactly the classes present.
    let mut present: Vec<&str> = RegimeClass::ALL
        .iter()
        .filter(|c| rows.iter().any(|r| r.class == Some(**c)))
        .map(|c| c.label())
        .collect();
    if rows.iter().any(|r| r.class.is_none()) {
        present.push("no result");
    }
    let legend: Vec<&str> = regime_map.layout.legend.iter().map(|l| l.1).collect();
    assert_eq!(legend, present);

    check_report(&dir, MAP, &["regime-map.png", "contact-map.png"]);
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn multistart_diagram_draws_every_start_and_strips_the_majority() {
    let dir = tmp("multi");
    run_text(MULTI, &dir);
    let data = load(&dir).expect("load");
    let pics = render(&data).expect("render");
    let (raster, layout) = pics.bifurcation.as_ref().expect("diagram");
    assert_same_pixels(&dir.join("bifurcation.png"), raster, (1200, 800));
    assert_eq!(layout.strips.len(), 1, "one strip for all starts");

    let rows = rows(&dir, &["omega_h"]);
    assert_eq!(rows.len(), 9);
    let xn = poincare_xn(&dir);
    let drawn: usize = rows
        .iter()
        .filter(|r| r.class != Some(RegimeClass::Unbounded))
        .map(|r| {
            xn.get(&(r.point, r.branch.clone()))
                .map_or(0, |v| v.iter().filter(|x| x.is_finite()).count())
        })
        .sum();
    assert_eq!(layout.points_drawn, drawn);

    // The strip cell of each point shows the class most of its starts reached (ties: the
    // one later in legend order).
    let (_, lane) = layout.strips[0];
    let y = (lane.y0 + lane.y1) / 2;
    for p in 0..3u32 {
        let mine: Vec<&Row> = rows.iter().filter(|r| r.point == p).collect();
        assert_eq!(mine.len(), 3);
        let mut best: Option<(usize, usize)> = None;
        for (k, c) in RegimeClass::ALL.iter().enumerate() {
            let n = mine.iter().filter(|r| r.class == Some(*c)).count();
            if n > 0 && best.is_none_or(|(bn, _)| n >= bn) {
                best = Some((n, k));
            }
        }
        let want = best.map_or(RegimeClass::Unconverged, |(_, k)| RegimeClass::ALL[k]);
        let px = expect_px(mine[0].axis[0], layout.x_range, lane.x0, lane.x1 - 1);
        assert_eq!(raster.pixel(px, y), Some(want.rgb()), "point {p}");
    }
    check_report(&dir, MULTI, &["bifurcation.png"]);
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn shards_draw_nothing_and_merge_draws_the_whole_run() {
    let dir = tmp("shards");
    for k in 1..=2 {
        run(
            &SpecSource::Text {
                name: "pictures.toml".into(),
                text: LINE.into(),
            },
            &RunOptions {
                out: Some(dir.clone()),
                shard: Some((k, 2)),
                ..Default::default()
            },
        )
        .expect("shard runs");
    }
    assert!(!dir.join("bifurcation.png").exists() && !dir.join("report.html").exists());
    let summary = merge(&dir).expect("merge");
    for f in ["bifurcation.png", "bifurcation.svg", "report.html"] {
        assert!(summary.files.contains(&dir.join(f)), "{f} listed");
        assert!(dir.join(f).is_file());
    }
    let data = load(&dir).expect("load");
    assert_eq!(data.rows.len(), 22);
    check_report(&dir, LINE, &["bifurcation.png"]);
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn a_folder_without_results_is_an_error_not_a_panic() {
    let dir = tmp("empty");
    fs::create_dir_all(&dir).expect("mkdir");
    assert!(pictures::write_all(&dir).is_err());
    let _ = fs::remove_dir_all(&dir);
}
