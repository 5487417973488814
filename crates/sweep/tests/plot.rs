//! The pictures are looked at, not only produced: these tests read back the pixels plotters
//! drew (the in-memory RGB buffer, before PNG encoding) and check that colours and positions
//! say what the data says. The expected pixel positions are computed here from the plotting
//! area and the axis ranges with the linear mapping documented on `PixelRect`, and the axis
//! ranges themselves are checked against the data. The HTML report is opened in a real
//! headless browser when one is installed. Renders are left in
//! `target/tmp/plot/` to be looked at.

use std::path::{Path, PathBuf};
use std::time::Instant;

use gearsweep_solver::report::{ContactLabel, Regime};
use gearsweep_sweep::plot::*;

fn out_dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("plot");
    std::fs::create_dir_all(&d).expect("create the output directory");
    d
}

const WHITE: [u8; 3] = [255, 255, 255];

fn close(a: [u8; 3], b: [u8; 3], tol: i32) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (*x as i32 - y as i32).abs() <= tol)
}

/// The mapping documented on `PixelRect`, written out here: value `v` of `range` onto the
/// pixels `lo..=hi` (hi < lo for the upward y axis), truncated towards `lo`.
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

/// Whether a pixel within `radius` of (x, y) satisfies `pred`.
fn near(r: &Raster, (x, y): (i32, i32), radius: i32, pred: impl Fn([u8; 3]) -> bool) -> bool {
    (-radius..=radius)
        .flat_map(|dy| (-radius..=radius).map(move |dx| (dx, dy)))
        .any(|(dx, dy)| r.pixel(x + dx, y + dy).is_some_and(&pred))
}

// ---------------------------------------------------------------------------------------------
// Synthetic bifurcation data with known regime shares.

/// The regime of the synthetic sweep at parameter p: a period-doubling cascade, a
/// quasi-periodic window, chaos, and on the down branch a period-3 window (hysteresis).
fn synthetic_regime(p: f64, branch: Branch) -> (Regime, Option<u32>) {
    match p {
        _ if p < 1.5 => (Regime::Periodic, Some(1)),
        _ if p < 1.8 => (Regime::Periodic, Some(2)),
        _ if p < 1.95 => (Regime::Periodic, Some(4)),
        _ if p < 2.05 => (Regime::Periodic, Some(8)),
        _ if p < 2.3 => (Regime::QuasiPeriodic, None),
        _ if p < 2.5 && branch == Branch::Down => (Regime::Periodic, Some(3)),
        _ if p < 2.8 => (Regime::Chaotic, None),
        _ if p < 2.9 => (Regime::Unconverged, None),
        _ => (Regime::Unbounded, None),
    }
}

struct Column {
    param: f64,
    branch: Branch,
    regime: Regime,
    period: Option<u32>,
    xn: Vec<f64>,
}

fn synthetic_sweep(n: usize, per_point: usize) -> Vec<Column> {
    let mut cols = Vec::new();
    for branch in [Branch::Up, Branch::Down] {
        for i in 0..n {
            let p = 1.0 + 2.0 * i as f64 / (n - 1) as f64;
            let (regime, period) = synthetic_regime(p, branch);
            let base = 0.5 + 0.4 * (p - 1.0) + if branch == Branch::Down { 0.3 } else { 0.0 };
            let xn: Vec<f64> = match regime {
                Regime::Periodic => {
                    let q = period.unwrap_or(1) as usize;
                    (0..per_point)
                        .map(|k| base + 0.3 * (p - 0.9) * ((k % q) as f64 / q as f64 - 0.5))
                        .collect()
                }
                Regime::QuasiPeriodic => (0..per_point)
                    .map(|k| base + 0.3 * (k as f64 * 2.0 * std::f64::consts::PI * 0.618034).cos())
                    .collect(),
                Regime::Unbounded => vec![1e30; per_point],
                _ => {
                    let mut z = 0.3 + 0.1 * p.fract();
                    (0..per_point)
                        .map(|_| {
                            z = 3.9 * z * (1.0 - z);
                            base - 0.5 + z
                        })
                        .collect()
                }
            };
            cols.push(Column {
                param: p,
                branch,
                regime,
                period,
                xn,
            });
        }
    }
    cols
}

fn as_columns(cols: &[Column]) -> Vec<BifurcationColumn<'_>> {
    cols.iter()
        .map(|c| BifurcationColumn {
            param: c.param,
            branch: c.branch,
            regime: c.regime,
            period: c.period,
            xn: &c.xn,
        })
        .collect()
}

/// Width and height from the IHDR chunk of a PNG file, which follows the 8-byte signature.
fn png_dimensions(bytes: &[u8]) -> Option<(u32, u32)> {
    if bytes.len() < 24 || &bytes[..8] != b"\x89PNG\r\n\x1a\n" || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let w = u32::from_be_bytes(bytes[16..20].try_into().ok()?);
    let h = u32::from_be_bytes(bytes[20..24].try_into().ok()?);
    Some((w, h))
}

#[test]
fn bifurcation_strip_pixels_match_regime_shares() {
    let n = 1000;
    let data = synthetic_sweep(n, 64);
    let cols = as_columns(&data);
    let mut plot = BifurcationPlot::new(&cols);
    plot.backlash = Some(0.26);
    let t0 = Instant::now();
    let (raster, layout) = render_bifurcation(&plot).expect("render");
    let elapsed = t0.elapsed();
    assert_eq!((raster.width, raster.height), (1200, 800));
    assert_eq!(raster.rgb.len(), 3 * 1200 * 800);

    // Both branches have a strip, under the plotting area, spanning its columns.
    assert_eq!(layout.strips.len(), 2);
    for (_, s) in &layout.strips {
        assert_eq!((s.x0, s.x1), (layout.plot_area.x0, layout.plot_area.x1));
        assert!(s.y0 > layout.plot_area.y1 && s.y1 <= 800 && s.height() >= 8);
    }
    for (branch, strip) in &layout.strips {
        let mine: Vec<&Column> = data.iter().filter(|c| c.branch == *branch).collect();
        let mut total_counted = 0usize;
        for class in RegimeClass::ALL {
            let of_class: Vec<usize> = (0..mine.len())
                .filter(|&i| RegimeClass::classify(mine[i].regime, mine[i].period) == class)
                .collect();
            let share = of_class.len() as f64 / mine.len() as f64;
            // Runs of consecutive columns of this class: each run has two boundaries, each
            // rounded to a whole pixel, so a run is off by at most 2 pixel columns.
            let runs = of_class.windows(2).filter(|w| w[1] != w[0] + 1).count()
                + usize::from(!of_class.is_empty());
            let mut count = 0usize;
            for y in strip.y0..strip.y1 {
                for x in strip.x0..strip.x1 {
                    if raster.pixel(x, y) == Some(class.rgb()) {
                        count += 1;
                    }
                }
            }
            total_counted += count;
            let measured = count as f64 / (strip.width() * strip.height()) as f64;
            let tol = (2 * runs) as f64 / strip.width() as f64 + 1e-9;
            assert!(
                (measured - share).abs() <= tol,
                "{branch:?} {class:?}: strip share {measured:.4}, point share {share:.4}, tol {tol:.4}"
            );
        }
        // Every strip pixel is some regime colour: nothing else is drawn there.
        assert_eq!(total_counted, (strip.width() * strip.height()) as usize);
    }
    // Unbounded points are not drawn (their x_n is meaningless); everything else is.
    let unbounded: usize = data
        .iter()
        .filter(|c| c.regime == Regime::Unbounded)
        .map(|c| c.xn.len())
        .sum();
    assert_eq!(layout.points_skipped, unbounded);
    assert_eq!(layout.points_drawn, 2 * n * 64 - unbounded);

    let path = out_dir().join("bifurcation.png");
    raster.write_png(&path).expect("write png");
    let bytes = std::fs::read(&path).expect("read back");
    assert_eq!(png_dimensions(&bytes), Some((1200, 800)));
    eprintln!(
        "bifurcation 2×{n} points × 64: render {elapsed:?}, PNG {} bytes",
        bytes.len()
    );
    // Rendering 128,000 markers stays well under a second (optimised test profile).
    assert!(elapsed.as_secs_f64() < 1.0, "render took {elapsed:?}");
}

#[test]
fn bifurcation_points_land_where_the_data_says() {
    // Period-1 columns at x_n = 0 on both branches, and one chaotic up-sweep point at a known
    // place; one unconverged down-sweep point elsewhere.
    let n = 101;
    let zeros = vec![0.0; 8];
    let probe_up = [0.75];
    let probe_down = [-0.6];
    let mut cols = Vec::new();
    for i in 0..n {
        let p = 2.0 + i as f64 * 0.01;
        cols.push(BifurcationColumn {
            param: p,
            branch: Branch::Up,
            regime: Regime::Periodic,
            period: Some(1),
            xn: if i == 30 { &probe_up } else { &zeros },
        });
        cols.push(BifurcationColumn {
            param: p,
            branch: Branch::Down,
            regime: Regime::Periodic,
            period: Some(1),
            xn: if i == 70 { &probe_down } else { &zeros },
        });
    }
    cols[2 * 30].regime = Regime::Chaotic;
    cols[2 * 30].period = None;
    cols[2 * 70 + 1].regime = Regime::Unconverged;
    cols[2 * 70 + 1].period = None;
    // The backlash lines at ±1 fix the y range, so that a reference render without the two
    // probe points has the same layout: it gives the background under each marker.
    let render = |cols: &[BifurcationColumn]| {
        let mut plot = BifurcationPlot::new(cols);
        plot.width = 900;
        plot.height = 600;
        plot.backlash = Some(1.0);
        render_bifurcation(&plot).expect("render")
    };
    let (raster, layout) = render(&cols);
    raster
        .write_png(&out_dir().join("bifurcation_probe.png"))
        .expect("write");
    let mut reference_cols = cols.clone();
    reference_cols[2 * 30].xn = &[];
    reference_cols[2 * 70 + 1].xn = &[];
    let (reference, reference_layout) = render(&reference_cols);
    assert_eq!(reference_layout.plot_area, layout.plot_area);
    assert_eq!(reference_layout.y_range, layout.y_range);

    // The x axis spans half a spacing beyond the first and last parameter; y covers ±b.
    assert!((layout.x_range.0 - 1.995).abs() < 1e-9 && (layout.x_range.1 - 3.005).abs() < 1e-9);
    assert!(layout.y_range.0 < -1.0 && layout.y_range.1 > 1.0 && layout.y_range.1 < 1.2);

    let a = layout.marker_alpha;
    let r = layout.marker_radius;
    let area = layout.plot_area;
    // A marker of opacity a over the background pixel bg (plotters blends in 1/256 steps).
    let blend = |c: [u8; 3], bg: [u8; 3]| {
        let k = (256.0 * a).floor();
        let mut out = [0u8; 3];
        for i in 0..3 {
            out[i] = ((c[i] as f64 * k + bg[i] as f64 * (256.0 - k)) / 256.0) as u8;
        }
        out
    };
    let chaotic = RegimeClass::Chaotic.rgb();
    let up = expect_pixel(area, layout.x_range, layout.y_range, 2.30, 0.75);
    assert_eq!(
        layout.to_pixel(2.30, 0.75),
        up,
        "layout mapping agrees with the test's"
    );
    // The up marker is a filled square of side 2r+1 centred on the point.
    for d in [(0, 0), (r, r), (-r, -r), (r, -r)] {
        let at = (up.0 + d.0, up.1 + d.1);
        let px = raster.pixel(at.0, at.1).expect("inside");
        let want = blend(chaotic, reference.pixel(at.0, at.1).expect("inside"));
        assert!(close(px, want, 2), "{d:?}: {px:?} vs {want:?}");
    }
    // Nothing changed beyond the marker.
    for d in [(r + 1, 0), (-(r + 1), 0), (0, r + 1), (0, -(r + 1))] {
        let at = (up.0 + d.0, up.1 + d.1);
        assert_eq!(
            raster.pixel(at.0, at.1),
            reference.pixel(at.0, at.1),
            "{d:?}"
        );
    }
    // The down marker is a diagonal cross: centre and diagonals coloured, the sides not.
    let unconverged = RegimeClass::Unconverged.rgb();
    let down = expect_pixel(area, layout.x_range, layout.y_range, 2.70, -0.6);
    for d in [(0, 0), (1, 1), (-1, 1), (1, -1), (-1, -1), (r + 1, r + 1)] {
        let at = (down.0 + d.0, down.1 + d.1);
        let px = raster.pixel(at.0, at.1).expect("inside");
        let want = blend(unconverged, reference.pixel(at.0, at.1).expect("inside"));
        assert!(close(px, want, 2), "{d:?}: {px:?} vs {want:?}");
    }
    for d in [(1, 0), (0, 1), (-1, 0), (0, -1)] {
        let at = (down.0 + d.0, down.1 + d.1);
        assert_eq!(
            raster.pixel(at.0, at.1),
            reference.pixel(at.0, at.1),
            "{d:?}"
        );
    }

    // The period-1 line at x_n = 0: every column's mapped pixel is period-1 blue (blended).
    let blue = RegimeClass::Period1.rgb();
    for i in (0..n).filter(|i| *i != 30 && *i != 70) {
        let p = 2.0 + i as f64 * 0.01;
        let (x, y) = expect_pixel(area, layout.x_range, layout.y_range, p, 0.0);
        let px = raster.pixel(x, y).expect("inside");
        assert!(px[2] as i32 - px[0] as i32 > 60, "column {i}: {px:?}");
    }
    // Far from every point, the plotting area is background (white or grid grey).
    let empty = expect_pixel(area, layout.x_range, layout.y_range, 2.505, 0.5);
    let px = raster.pixel(empty.0, empty.1).expect("inside");
    assert!(px[0] == px[1] && px[1] == px[2] && px[0] > 200, "{px:?}");

    // The strip under the axis shows the two odd columns in their colours at their place.
    let (_, up_strip) = layout.strips[0];
    let (_, down_strip) = layout.strips[1];
    let sx = expect_pixel(area, layout.x_range, layout.y_range, 2.30, 0.0).0;
    assert_eq!(
        raster.pixel(sx, up_strip.y0 + 2),
        Some(RegimeClass::Chaotic.rgb())
    );
    assert_eq!(raster.pixel(sx, down_strip.y0 + 2), Some(blue));
    let sx = expect_pixel(area, layout.x_range, layout.y_range, 2.70, 0.0).0;
    assert_eq!(
        raster.pixel(sx, down_strip.y0 + 2),
        Some(RegimeClass::Unconverged.rgb())
    );
}

#[test]
fn bifurcation_svg_is_written_with_labels_and_merged_markers() {
    let data = synthetic_sweep(400, 64);
    let cols = as_columns(&data);
    let plot = BifurcationPlot::new(&cols);
    let path = out_dir().join("bifurcation.svg");
    let layout = write_bifurcation(&plot, &path).expect("write svg");
    let svg = std::fs::read_to_string(&path).expect("read back");
    assert!(svg.starts_with("<svg"));
    assert!(svg.contains("ω_h (mesh frequency / ω_n)") && svg.contains("x_n at τ = kT"));
    // Markers sharing a marker-sized cell merge: far fewer shapes than points.
    let shapes = svg.matches("<rect").count() + svg.matches("<polyline").count();
    assert!(
        shapes < layout.points_drawn * 6 / 10,
        "{shapes} shapes for {} points",
        layout.points_drawn
    );
    eprintln!("SVG: {} bytes, {shapes} shapes", svg.len());
}

// ---------------------------------------------------------------------------------------------
// Regime and contact maps.

#[test]
fn regime_map_cell_centres_have_the_cell_colours() {
    // Non-uniform x spacing, uniform y; every class and some missing cells.
    let x: Vec<f64> = (0..13)
        .map(|i| 1.0 + 0.1 * i as f64 + 0.004 * (i * i) as f64)
        .collect();
    let y: Vec<f64> = (0..7).map(|i| 0.1 + 0.05 * i as f64).collect();
    let cells: Vec<Option<RegimeClass>> = (0..x.len() * y.len())
        .map(|k| (k % 11 != 10).then(|| RegimeClass::ALL[(k * 5 + k / 13) % 9]))
        .collect();
    let grid = CategoryGrid {
        x: &x,
        y: &y,
        cells: &cells,
    };
    let plot = MapPlot::new(grid, "Regime map", "ω_h", "f_pm");
    let (raster, layout) = render_category_map(&plot).expect("render");
    raster
        .write_png(&out_dir().join("regime_map.png"))
        .expect("write");
    // The axes run half a spacing beyond the end values.
    assert!((layout.x_range.0 - (x[0] - 0.5 * (x[1] - x[0]))).abs() < 1e-12);
    assert!((layout.y_range.1 - (y[6] + 0.025)).abs() < 1e-12);
    for (iy, yy) in y.iter().enumerate() {
        for (ix, xx) in x.iter().enumerate() {
            let want = cells[iy * x.len() + ix].map_or(MISSING_RGB, |c| c.rgb());
            let at = expect_pixel(layout.plot_area, layout.x_range, layout.y_range, *xx, *yy);
            assert_eq!(
                raster.pixel(at.0, at.1),
                Some(want),
                "cell ({ix}, {iy}) at {at:?}"
            );
        }
    }
    // The legend lists each class present once, in order, with its colour, then "no result".
    let labels: Vec<&str> = layout.legend.iter().map(|(_, l)| *l).collect();
    let mut want: Vec<&str> = RegimeClass::ALL.iter().map(|c| c.label()).collect();
    want.push("no result");
    assert_eq!(labels, want);
    for ((sw, _), rgb) in layout.legend.iter().zip(
        RegimeClass::ALL
            .iter()
            .map(|c| c.rgb())
            .chain([MISSING_RGB]),
    ) {
        assert_eq!(
            raster.pixel((sw.x0 + sw.x1) / 2, (sw.y0 + sw.y1) / 2),
            Some(rgb)
        );
    }
}

#[test]
fn contact_map_cell_centres_have_the_label_colours() {
    let x: Vec<f64> = (0..20).map(|i| 1.0 + 0.1 * i as f64).collect();
    let y: Vec<f64> = (0..5).map(|i| 0.2 * i as f64).collect();
    let label = |ix: usize, iy: usize| match (ix + 2 * iy) % 7 {
        0..=2 => ContactLabel::NoImpact,
        3..=5 => ContactLabel::SingleSided,
        _ => ContactLabel::DoubleSided,
    };
    let cells: Vec<Option<ContactLabel>> = (0..100).map(|k| Some(label(k % 20, k / 20))).collect();
    let grid = CategoryGrid {
        x: &x,
        y: &y,
        cells: &cells,
    };
    let plot = MapPlot::new(grid, "Contact", "ω_h", "f_pm");
    let path = out_dir().join("contact_map.png");
    let (raster, layout) = render_category_map(&plot).expect("render");
    raster.write_png(&path).expect("write");
    for (iy, yy) in y.iter().enumerate() {
        for (ix, xx) in x.iter().enumerate() {
            let at = expect_pixel(layout.plot_area, layout.x_range, layout.y_range, *xx, *yy);
            assert_eq!(raster.pixel(at.0, at.1), Some(label(ix, iy).rgb()));
        }
    }
    assert_eq!(
        layout.legend.len(),
        3,
        "no 'no result' entry without missing cells"
    );
    // The three label colours differ from each other clearly.
    let c = ContactLabel::all();
    for i in 0..3 {
        for j in i + 1..3 {
            assert!(!close(c[i].rgb(), c[j].rgb(), 40));
        }
    }
}

#[test]
fn regime_colours_are_distinct_from_each_other_and_the_background() {
    let all = RegimeClass::ALL;
    for (i, a) in all.iter().enumerate() {
        assert!(!close(a.rgb(), WHITE, 40) && !close(a.rgb(), [0, 0, 0], 40));
        assert!(!close(a.rgb(), MISSING_RGB, 40));
        for b in &all[i + 1..] {
            assert!(!close(a.rgb(), b.rgb(), 30), "{a:?} vs {b:?}");
        }
    }
    assert_eq!(
        RegimeClass::classify(Regime::Periodic, Some(8)),
        RegimeClass::Period8
    );
    assert_eq!(
        RegimeClass::classify(Regime::Periodic, Some(3)),
        RegimeClass::PeriodOther
    );
    assert_eq!(
        RegimeClass::classify(Regime::Periodic, None),
        RegimeClass::PeriodOther
    );
}

// ---------------------------------------------------------------------------------------------
// The point figure, for one synthetic point of each regime.

struct PointSignals {
    t: Vec<f64>,
    xn: Vec<f64>,
    vn: Vec<f64>,
    an: Vec<f64>,
    pxn: Vec<f64>,
    pvn: Vec<f64>,
    freq: Vec<f64>,
    amp: Vec<f64>,
}

/// x_n(τ) = 0.8 + Σ a_j cos(ν_j ω τ) with exact derivatives, sampled 64 times a period; the
/// Poincaré points are the same signal at τ = kT; the spectrum has narrow peaks at ν_j.
fn signals(w: f64, lines: &[(f64, f64)], periods: usize) -> PointSignals {
    use std::f64::consts::PI;
    let period = 2.0 * PI / w;
    let n = 64 * periods;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * period / 64.0).collect();
    let x = |t: f64| {
        0.8 + lines
            .iter()
            .map(|(a, nu)| a * (nu * w * t).cos())
            .sum::<f64>()
    };
    let v = |t: f64| {
        -lines
            .iter()
            .map(|(a, nu)| a * nu * w * (nu * w * t).sin())
            .sum::<f64>()
    };
    let acc = |t: f64| {
        -lines
            .iter()
            .map(|(a, nu)| a * (nu * w).powi(2) * (nu * w * t).cos())
            .sum::<f64>()
    };
    let tk: Vec<f64> = (0..periods).map(|k| k as f64 * period).collect();
    let freq: Vec<f64> = (0..1200).map(|i| i as f64 * 0.0025).collect();
    let amp = freq
        .iter()
        .map(|f| {
            lines
                .iter()
                .map(|(a, nu)| a * (-((f - nu) / 0.006f64).powi(2)).exp())
                .sum::<f64>()
        })
        .collect();
    PointSignals {
        xn: t.iter().map(|&s| x(s)).collect(),
        vn: t.iter().map(|&s| v(s)).collect(),
        an: t.iter().map(|&s| acc(s)).collect(),
        pxn: tk.iter().map(|&s| x(s)).collect(),
        pvn: tk.iter().map(|&s| v(s)).collect(),
        t,
        freq,
        amp,
    }
}

/// Ink of the signal lines, dark blue (0, 70, 140), anti-aliased over white or grid grey:
/// clearly bluer than red, which no grid, axis or text pixel (all grey) is.
fn line_ink(p: [u8; 3]) -> bool {
    p[2] as i32 - p[0] as i32 > 35 && p[2] > p[1]
}

#[test]
fn point_figures_show_each_regime_where_the_data_says() {
    let golden = 0.5 * (5f64.sqrt() - 1.0);
    // (file name, regime, spectral lines (amplitude, frequency / ω_h))
    type Case = (&'static str, RegimeClass, Vec<(f64, f64)>);
    let cases: [Case; 4] = [
        ("period1", RegimeClass::Period1, vec![(0.5, 1.0)]),
        (
            "period2",
            RegimeClass::Period2,
            vec![(0.5, 1.0), (0.2, 0.5)],
        ),
        (
            "period8",
            RegimeClass::Period8,
            vec![(0.4, 1.0), (0.15, 0.125), (0.1, 0.375)],
        ),
        (
            "quasi",
            RegimeClass::QuasiPeriodic,
            vec![(0.45, 1.0), (0.25, golden)],
        ),
    ];
    for (name, class, lines) in cases {
        let s = signals(1.96, &lines, 48);
        let data = PointSeries {
            t: &s.t,
            xn: &s.xn,
            vn: &s.vn,
            an: &s.an,
            poincare_xn: &s.pxn,
            poincare_vn: &s.pvn,
            freq: &s.freq,
            amp: &s.amp,
        };
        let mut fig = PointFigure::new(data, &format!("ω_h = 1.96: {}", class.label()));
        fig.regime = Some(class);
        fig.backlash = Some(0.26);
        let t0 = Instant::now();
        let (raster, panels) = render_point_figure(&fig).expect("render");
        let elapsed = t0.elapsed();
        raster
            .write_png(&out_dir().join(format!("point_{name}.png")))
            .expect("write");
        let names: Vec<&str> = panels.iter().map(|p| p.name).collect();
        assert_eq!(names, ["xn", "vn", "an", "phase", "poincare", "spectrum"]);
        // Panels do not overlap.
        for (i, a) in panels.iter().enumerate() {
            for b in &panels[i + 1..] {
                let (p, q) = (a.plot_area, b.plot_area);
                assert!(p.x1 <= q.x0 || q.x1 <= p.x0 || p.y1 <= q.y0 || q.y1 <= p.y0);
            }
        }
        // Time histories pass through their samples (the line is drawn in LINE_RGB).
        for (panel, series) in panels[..3].iter().zip([&s.xn, &s.vn, &s.an]) {
            for i in (0..s.t.len()).step_by(97) {
                let at = expect_pixel(
                    panel.plot_area,
                    panel.x_range,
                    panel.y_range,
                    s.t[i],
                    series[i],
                );
                assert!(
                    near(&raster, at, 2, line_ink),
                    "{name} {}: sample {i} not drawn at {at:?}",
                    panel.name
                );
            }
        }
        // Each Poincaré point is a dot of the regime colour at its place.
        let pp = &panels[4];
        for (x, v) in s.pxn.iter().zip(&s.pvn) {
            let at = expect_pixel(pp.plot_area, pp.x_range, pp.y_range, *x, *v);
            assert_eq!(
                raster.pixel(at.0, at.1),
                Some(class.rgb()),
                "{name}: ({x}, {v})"
            );
        }
        // The spectrum's highest drawn pixel is at the strongest line, frequency 1 (ω_h).
        let sp = &panels[5];
        let top = (sp.plot_area.y0..sp.plot_area.y1)
            .find_map(|y| {
                (sp.plot_area.x0 + 2..sp.plot_area.x1)
                    .find(|&x| raster.pixel(x, y).is_some_and(line_ink))
                    .map(|x| (x, y))
            })
            .expect("spectrum line drawn");
        let want = expect_pixel(sp.plot_area, sp.x_range, sp.y_range, 1.0, lines[0].0);
        assert!(
            (top.0 - want.0).abs() <= 2 && (top.1 - want.1).abs() <= 2,
            "{top:?} vs {want:?}"
        );
        assert!(elapsed.as_secs_f64() < 1.0, "{name}: {elapsed:?}");
    }
}

#[test]
fn support_figure_puts_each_displacement_in_its_panel() {
    let s = signals(1.5, &[(0.5, 1.0)], 20);
    let series: Vec<Vec<f64>> = (0..6)
        .map(|j| {
            s.t.iter()
                .map(|t| 0.01 * (j + 1) as f64 * (1.5 * t + j as f64).sin())
                .collect()
        })
        .collect();
    let sup: [&[f64]; 6] = std::array::from_fn(|j| series[j].as_slice());
    let fig = SupportFigure::new(&s.t, sup, "Support displacements");
    let (raster, panels) = render_support_figure(&fig).expect("render");
    raster
        .write_png(&out_dir().join("supports.png"))
        .expect("write");
    let names: Vec<&str> = panels.iter().map(|p| p.name).collect();
    assert_eq!(names, ["xp", "yp", "zp", "xg", "yg", "zg"]);
    for (j, panel) in panels.iter().enumerate() {
        // The y range is the series' own amplitude, padded by 5 %.
        let amp = 0.01 * (j + 1) as f64;
        assert!(
            panel.y_range.1 > amp && panel.y_range.1 < 1.2 * amp,
            "{j}: {:?}",
            panel.y_range
        );
        for i in (0..s.t.len()).step_by(61) {
            let at = expect_pixel(
                panel.plot_area,
                panel.x_range,
                panel.y_range,
                s.t[i],
                series[j][i],
            );
            assert!(near(&raster, at, 2, line_ink), "{j}: sample {i}");
        }
    }
    // Pinion left, gear right.
    assert!(panels[0].plot_area.x1 <= panels[3].plot_area.x0);
    assert!(panels[0].plot_area.y1 <= panels[1].plot_area.y0);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let t = [0.0, 1.0, 2.0];
    let short = [0.0, 1.0];
    let data = PointSeries {
        t: &t,
        xn: &short,
        vn: &t,
        an: &t,
        poincare_xn: &[],
        poincare_vn: &[],
        freq: &[],
        amp: &[],
    };
    let fig = PointFigure::new(data, "bad");
    assert!(matches!(
        render_point_figure(&fig),
        Err(PlotError::InvalidData(_))
    ));
    assert!(matches!(
        render_bifurcation(&BifurcationPlot::new(&[])),
        Err(PlotError::Empty(_))
    ));
    let xn = [f64::NAN, 1.0];
    let nan_param = [BifurcationColumn {
        param: f64::NAN,
        branch: Branch::Up,
        regime: Regime::Chaotic,
        period: None,
        xn: &xn,
    }];
    assert!(matches!(
        render_bifurcation(&BifurcationPlot::new(&nan_param)),
        Err(PlotError::InvalidData(_))
    ));
    let cells = [Some(RegimeClass::Period1); 4];
    let unsorted = CategoryGrid {
        x: &[1.0, 0.5],
        y: &[0.0, 1.0],
        cells: &cells,
    };
    assert!(matches!(
        render_category_map(&MapPlot::new(unsorted, "", "", "")),
        Err(PlotError::InvalidData(_))
    ));
    let wrong_count = CategoryGrid {
        x: &[1.0, 2.0, 3.0],
        y: &[0.0],
        cells: &cells,
    };
    assert!(matches!(
        render_category_map(&MapPlot::new(wrong_count, "", "", "")),
        Err(PlotError::InvalidData(_))
    ));
    let ok = [BifurcationColumn {
        param: 1.0,
        branch: Branch::Up,
        regime: Regime::Periodic,
        period: Some(1),
        xn: &[0.5],
    }];
    assert!(matches!(
        write_bifurcation(&BifurcationPlot::new(&ok), Path::new("diagram.jpeg")),
        Err(PlotError::UnsupportedFormat { .. })
    ));
    // A single column, all-NaN Poincaré values: still a picture.
    let nan_only = [BifurcationColumn {
        param: 1.0,
        branch: Branch::Down,
        regime: Regime::Unconverged,
        period: None,
        xn: &xn,
    }];
    let (_, l) = render_bifurcation(&BifurcationPlot::new(&nan_only)).expect("render");
    assert_eq!((l.points_drawn, l.points_skipped), (1, 1));
}

// ---------------------------------------------------------------------------------------------
// The HTML report, in a real browser.

fn sample_report(dir: &Path) -> HtmlReport {
    let data = synthetic_sweep(300, 32);
    let cols = as_columns(&data);
    let bif = dir.join("report_bifurcation.png");
    write_bifurcation(&BifurcationPlot::new(&cols), &bif).expect("write");
    // A basin-fraction plot and a basin image in colours the diagram does not use (the
    // unbounded class, attractor 9's palette colour), so the screenshot shows they display.
    let fractions = dir.join("report_fractions.png");
    let fx = [1.0, 2.0, 3.0];
    let shares: Vec<Vec<Share>> = (0..3)
        .map(|_| {
            vec![Share {
                attractor: 0,
                fraction: 1.0,
                class: RegimeClass::Unbounded,
            }]
        })
        .collect();
    write_fractions(
        &FractionsPlot {
            x: &fx,
            shares: &shares,
            title: "Basin fractions".into(),
            x_label: "omega_h".into(),
            width: 800,
            height: 400,
        },
        &fractions,
    )
    .expect("write fractions");
    let basins = dir.join("report_basins.png");
    let cells = vec![9usize; 16];
    let labels: Vec<String> = (0..10).map(|i| format!("attractor {i}")).collect();
    write_basins(
        &BasinPlot {
            x: &[0.0, 1.0, 2.0, 3.0],
            y: &[0.0, 1.0, 2.0, 3.0],
            cells: &cells,
            labels,
            title: "Basins".into(),
            x_label: "x_n".into(),
            y_label: "v_n".into(),
            width: 600,
            height: 400,
        },
        &basins,
    )
    .expect("write basins");
    let table = |h: &[&str], rows: &[&[&str]]| Table {
        header: h.iter().map(|s| s.to_string()).collect(),
        rows: rows
            .iter()
            .map(|r| r.iter().map(|s| s.to_string()).collect())
            .collect(),
    };
    HtmlReport {
        title: "gearsweep run: paper sweep".into(),
        spec_text: "[sweep]\nname = \"paper <test> & co\"\nomega = { from = 1.0, to = 3.0 }\n"
            .into(),
        summary: table(
            &["regime", "points", "share"],
            &[
                &["period-1", "250", "41.7 %"],
                &["chaotic", "150", "25.0 %"],
            ],
        ),
        figures: vec![
            ReportFigure {
                caption: "Bifurcation diagram (up and down sweeps)".into(),
                source: ImageSource::Embed(bif),
            },
            ReportFigure {
                caption: "Basin fractions".into(),
                source: ImageSource::Embed(fractions),
            },
            ReportFigure {
                caption: "Basins of attraction".into(),
                source: ImageSource::Embed(basins),
            },
        ],
        zones: Some(table(
            &["from (rpm)", "to (rpm)", "regime"],
            &[&["4200", "4650", "period-2"], &["5100", "5600", "chaotic"]],
        )),
        notes: vec!["Derived ω_n = 1.23e4 rad/s".into()],
    }
}

#[test]
fn html_report_is_one_escaped_self_contained_file() {
    let dir = out_dir();
    let report = sample_report(&dir);
    let html = render_html(&report).expect("render");
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("paper &lt;test&gt; &amp; co") && !html.contains("<test>"));
    assert!(html.contains("<td>5100</td><td>5600</td><td>chaotic</td>"));
    // The picture is embedded: its bytes, base64-encoded, are in the page.
    let png = std::fs::read(dir.join("report_bifurcation.png")).expect("read");
    let src = format!("data:image/png;base64,{}", html::base64(&png));
    assert!(html.contains(&src));
    // No zones: an explicit sentence, not an empty table.
    let mut r2 = report.clone();
    r2.zones = None;
    let h2 = render_html(&r2).expect("render");
    assert!(h2.contains("Not available") && h2.matches("<table>").count() == 1);
    // A missing picture file is an I/O error naming the file.
    r2.figures[0].source = ImageSource::Embed(dir.join("does-not-exist.png"));
    assert!(matches!(render_html(&r2), Err(PlotError::Io { .. })));
}

fn find_chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        for dir in std::env::split_paths(&path) {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

#[test]
fn html_report_renders_in_headless_chromium() {
    let Some(chromium) = find_chromium() else {
        eprintln!("SKIPPED: chromium not found on PATH (apt-get install -y chromium)");
        return;
    };
    let dir = out_dir();
    let report = sample_report(&dir);
    let html_path = dir.join("report.html");
    write_html(&report, &html_path).expect("write html");
    let t0 = Instant::now();
    let (bytes, img) = screenshot(&chromium, &html_path, &dir.join("report_screenshot.png"));
    let pixels = img.width as usize * img.height as usize;
    let non_white = (0..pixels)
        .filter(|i| img.rgb[3 * i..3 * i + 3] != WHITE)
        .count();
    // The embedded diagram shows: its regime strip colours appear exactly (a strip lane is
    // ~17 px high and hundreds of pixels wide, far more than the 500 counted here).
    let count = |rgb: [u8; 3]| {
        (0..pixels)
            .filter(|i| {
                close(
                    [img.rgb[3 * i], img.rgb[3 * i + 1], img.rgb[3 * i + 2]],
                    rgb,
                    3,
                )
            })
            .count()
    };
    let blue = count(RegimeClass::Period1.rgb());
    let orange = count(RegimeClass::Chaotic.rgb());
    eprintln!(
        "screenshot: {} bytes, non-white {:.1} %, period-1 px {blue}, chaotic px {orange}, {:?}",
        bytes.len(),
        100.0 * non_white as f64 / pixels as f64,
        t0.elapsed()
    );
    assert!(
        non_white as f64 > 0.05 * pixels as f64,
        "the page looks blank"
    );
    assert!(
        blue > 500 && orange > 500,
        "the embedded picture is not displayed"
    );
    let fractions_px = count(RegimeClass::Unbounded.rgb());
    let basins_px = count(gearsweep_sweep::plot::basins::attractor_rgb(9));
    eprintln!("basin fractions px {fractions_px}, basin image px {basins_px}");
    assert!(
        fractions_px > 5000 && basins_px > 5000,
        "the basin pictures are not displayed"
    );
}

/// A headless-Chromium screenshot (1200 × 4000) of the page `html` into `shot`: its PNG bytes
/// and the decoded image.
fn screenshot(chromium: &Path, html: &Path, shot: &Path) -> (Vec<u8>, png_decode::Image) {
    let _ = std::fs::remove_file(shot);
    let dir = shot.parent().expect("a folder");
    let profile = dir.join(format!(
        "chromium-profile-{}-{}",
        std::process::id(),
        shot.file_stem().and_then(|s| s.to_str()).unwrap_or("shot")
    ));
    let mut child = std::process::Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg("--window-size=1200,4000")
        .arg(format!("file://{}", html.display()))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start chromium");
    let t0 = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        if t0.elapsed().as_secs() > 90 {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish within 90 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let _ = std::fs::remove_dir_all(&profile);
    let bytes = std::fs::read(shot).expect("chromium wrote no screenshot");
    let img = png_decode::decode(&bytes).expect("decode the screenshot");
    assert_eq!((img.width, img.height), (1200, 4000));
    (bytes, img)
}

/// Pixels of `img` within 3 of `rgb` in every channel.
fn count_rgb(img: &png_decode::Image, rgb: [u8; 3]) -> usize {
    img.rgb
        .chunks_exact(3)
        .filter(|p| close([p[0], p[1], p[2]], rgb, 3))
        .count()
}

/// An orbits run's report in a browser (the two-well Duffing cascade, `mode = "orbits"`): the
/// page lists every located bifurcation of bifurcations.parquet, one line each, and its
/// embedded diagram shows the continued branches (their near-black lines) and the period
/// doublings' blue squares, which no regime colour is near.
#[test]
fn orbits_report_shows_its_bifurcations_in_headless_chromium() {
    use gearsweep_sweep::execute::{run_plan, RunOptions};
    use gearsweep_sweep::output::{column, OpenedFile};
    let dir = out_dir().join("orbits-report");
    let _ = std::fs::remove_dir_all(&dir);
    let plan =
        gearsweep_sweep::plan::Plan::from_text(crate::orbits::DUFFING, "orbits.toml", "orbits")
            .expect("valid spec");
    let opts = RunOptions {
        out: Some(dir.clone()),
        threads: Some(2),
        ..RunOptions::default()
    };
    run_plan(&plan, &opts).expect("run");
    let b = OpenedFile::open(&dir.join("bifurcations.parquet"))
        .unwrap()
        .read_all()
        .unwrap();
    let kinds = column::<gearsweep_sweep::arrow::array::StringArray>(&b, "type").unwrap();
    let doublings = (0..b.num_rows())
        .filter(|&i| kinds.value(i) == "period-doubling")
        .count();
    assert!(doublings >= 2, "{doublings} doublings");
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(
        html.contains(&format!("with {} located bifurcations", b.num_rows())),
        "the report counts the bifurcations"
    );
    // One note per row: "KIND at gamma = VALUE (± ERROR), period P, branch B…".
    let notes: Vec<&str> = html
        .split("<p class=\"note\">")
        .skip(1)
        .filter_map(|n| n.split("</p>").next())
        .collect();
    let gamma = column::<gearsweep_sweep::arrow::array::Float64Array>(&b, "gamma").unwrap();
    for i in 0..b.num_rows() {
        let line = format!("{} at gamma = {:.10}", kinds.value(i), gamma.value(i));
        assert!(
            notes.iter().any(|n| n.starts_with(&line)),
            "no report line {line:?} among {notes:?}"
        );
    }
    let Some(chromium) = find_chromium() else {
        eprintln!("SKIPPED: chromium not found on PATH (apt-get install -y chromium)");
        return;
    };
    let (_, img) = screenshot(
        &chromium,
        &dir.join("report.html"),
        &dir.join("screenshot.png"),
    );
    let doubling_blue = count_rgb(&img, [31, 119, 180]);
    let branch_ink = count_rgb(&img, [20, 20, 20]);
    eprintln!("doubling marks {doubling_blue} px, branch lines {branch_ink} px");
    assert!(
        doubling_blue > 20 * doublings,
        "the doubling marks are not displayed"
    );
    assert!(branch_ink > 500, "the branches are not displayed");
    for class in RegimeClass::ALL {
        assert!(!close(class.rgb(), [31, 119, 180], 6), "{class:?}");
    }
}

/// A minimal PNG reader (8-bit RGB/RGBA, not interlaced) for the browser's screenshot, so
/// that the test needs no image crate: zlib inflate (RFC 1950/1951) and the five PNG row
/// filters (PNG spec §9).
mod png_decode {
    pub struct Image {
        pub width: u32,
        pub height: u32,
        pub rgb: Vec<u8>,
    }

    struct Bits<'a> {
        data: &'a [u8],
        pos: usize,
        buf: u64,
        count: u32,
    }

    impl Bits<'_> {
        fn bits(&mut self, n: u32) -> Result<u32, String> {
            while self.count < n {
                let b = *self.data.get(self.pos).ok_or("deflate stream ends early")?;
                self.buf |= u64::from(b) << self.count;
                self.pos += 1;
                self.count += 8;
            }
            let v = (self.buf & ((1u64 << n) - 1)) as u32;
            self.buf >>= n;
            self.count -= n;
            Ok(v)
        }
    }

    /// A canonical Huffman code: number of codes per length and symbols in code order.
    struct Huffman {
        count: [u16; 16],
        symbol: Vec<u16>,
    }

    impl Huffman {
        fn new(lengths: &[u8]) -> Huffman {
            let mut count = [0u16; 16];
            for &l in lengths {
                count[l as usize] += 1;
            }
            count[0] = 0;
            let mut offs = [0u16; 16];
            for l in 1..15 {
                offs[l + 1] = offs[l] + count[l];
            }
            let mut symbol = vec![0u16; lengths.len()];
            for (s, &l) in lengths.iter().enumerate() {
                if l != 0 {
                    symbol[offs[l as usize] as usize] = s as u16;
                    offs[l as usize] += 1;
                }
            }
            Huffman { count, symbol }
        }

        /// Codes are packed most significant bit first: read bit by bit.
        fn decode(&self, b: &mut Bits) -> Result<u16, String> {
            let (mut code, mut first, mut index) = (0i32, 0i32, 0i32);
            for len in 1..16 {
                code |= b.bits(1)? as i32;
                let c = self.count[len] as i32;
                if code - c < first {
                    return Ok(self.symbol[(index + code - first) as usize]);
                }
                index += c;
                first = (first + c) << 1;
                code <<= 1;
            }
            Err("invalid Huffman code".into())
        }
    }

    const LBASE: [u16; 29] = [
        3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115,
        131, 163, 195, 227, 258,
    ];
    const LEXT: [u8; 29] = [
        0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0,
    ];
    const DBASE: [u16; 30] = [
        1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537,
        2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577,
    ];
    const DEXT: [u8; 30] = [
        0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12,
        13, 13,
    ];
    const ORDER: [usize; 19] = [
        16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15,
    ];

    fn inflate(data: &[u8]) -> Result<Vec<u8>, String> {
        let mut b = Bits {
            data,
            pos: 2, // the zlib header; the Adler-32 trailer is not checked
            buf: 0,
            count: 0,
        };
        let mut out: Vec<u8> = Vec::new();
        loop {
            let last = b.bits(1)?;
            match b.bits(2)? {
                0 => {
                    b.buf = 0;
                    b.count = 0;
                    let p = b.pos;
                    let len = *data.get(p).ok_or("eof")? as usize
                        | (*data.get(p + 1).ok_or("eof")? as usize) << 8;
                    let src = data
                        .get(p + 4..p + 4 + len)
                        .ok_or("stored block ends early")?;
                    out.extend_from_slice(src);
                    b.pos = p + 4 + len;
                }
                kind @ (1 | 2) => {
                    let (lit, dist) = if kind == 1 {
                        let mut l = [8u8; 288];
                        l[144..256].fill(9);
                        l[256..280].fill(7);
                        (Huffman::new(&l), Huffman::new(&[5u8; 30]))
                    } else {
                        let nlen = b.bits(5)? as usize + 257;
                        let ndist = b.bits(5)? as usize + 1;
                        let ncode = b.bits(4)? as usize + 4;
                        let mut cl = [0u8; 19];
                        for &i in &ORDER[..ncode] {
                            cl[i] = b.bits(3)? as u8;
                        }
                        let clh = Huffman::new(&cl);
                        let mut lengths = Vec::with_capacity(nlen + ndist);
                        while lengths.len() < nlen + ndist {
                            let sym = clh.decode(&mut b)?;
                            let (value, repeat) = match sym {
                                0..=15 => (sym as u8, 1),
                                16 => (
                                    *lengths.last().ok_or("repeat without length")?,
                                    3 + b.bits(2)?,
                                ),
                                17 => (0, 3 + b.bits(3)?),
                                _ => (0, 11 + b.bits(7)?),
                            };
                            for _ in 0..repeat {
                                lengths.push(value);
                            }
                        }
                        if lengths.len() != nlen + ndist {
                            return Err("code lengths overrun".into());
                        }
                        (
                            Huffman::new(&lengths[..nlen]),
                            Huffman::new(&lengths[nlen..]),
                        )
                    };
                    loop {
                        let sym = lit.decode(&mut b)? as usize;
                        if sym < 256 {
                            out.push(sym as u8);
                        } else if sym == 256 {
                            break;
                        } else {
                            let i = sym - 257;
                            let len = *LBASE.get(i).ok_or("bad length")? as usize
                                + b.bits(u32::from(LEXT[i]))? as usize;
                            let d = dist.decode(&mut b)? as usize;
                            let back = *DBASE.get(d).ok_or("bad distance")? as usize
                                + b.bits(u32::from(DEXT[d]))? as usize;
                            if back > out.len() {
                                return Err("distance too far back".into());
                            }
                            let start = out.len() - back;
                            for k in 0..len {
                                out.push(out[start + k]);
                            }
                        }
                    }
                }
                _ => return Err("invalid block type".into()),
            }
            if last == 1 {
                return Ok(out);
            }
        }
    }

    pub fn decode(bytes: &[u8]) -> Result<Image, String> {
        if bytes.len() < 8 || &bytes[..8] != b"\x89PNG\r\n\x1a\n" {
            return Err("not a PNG".into());
        }
        let (mut width, mut height, mut channels) = (0u32, 0u32, 0usize);
        let mut idat = Vec::new();
        let mut p = 8;
        while p + 8 <= bytes.len() {
            let n = u32::from_be_bytes(bytes[p..p + 4].try_into().unwrap()) as usize;
            let kind = &bytes[p + 4..p + 8];
            let body = bytes.get(p + 8..p + 8 + n).ok_or("chunk ends early")?;
            match kind {
                b"IHDR" => {
                    width = u32::from_be_bytes(body[0..4].try_into().unwrap());
                    height = u32::from_be_bytes(body[4..8].try_into().unwrap());
                    if body[8] != 8 || body[12] != 0 {
                        return Err("only 8-bit, non-interlaced PNGs".into());
                    }
                    channels = match body[9] {
                        2 => 3,
                        6 => 4,
                        c => return Err(format!("colour type {c} not supported")),
                    };
                }
                b"IDAT" => idat.extend_from_slice(body),
                b"IEND" => break,
                _ => {}
            }
            p += 12 + n;
        }
        let raw = inflate(&idat)?;
        let stride = width as usize * channels;
        if raw.len() < height as usize * (stride + 1) {
            return Err("image data too short".into());
        }
        let mut prev = vec![0u8; stride];
        let mut rgb = Vec::with_capacity(width as usize * height as usize * 3);
        for y in 0..height as usize {
            let row = &raw[y * (stride + 1)..(y + 1) * (stride + 1)];
            let (filter, src) = (row[0], &row[1..]);
            let mut cur = vec![0u8; stride];
            for i in 0..stride {
                let a = if i >= channels { cur[i - channels] } else { 0 };
                let up = prev[i];
                let c = if i >= channels { prev[i - channels] } else { 0 };
                let pred = match filter {
                    0 => 0,
                    1 => a,
                    2 => up,
                    3 => ((u16::from(a) + u16::from(up)) / 2) as u8,
                    4 => {
                        let pa = (i16::from(up) - i16::from(c)).abs();
                        let pb = (i16::from(a) - i16::from(c)).abs();
                        let pc = (i16::from(a) + i16::from(up) - 2 * i16::from(c)).abs();
                        if pa <= pb && pa <= pc {
                            a
                        } else if pb <= pc {
                            up
                        } else {
                            c
                        }
                    }
                    f => return Err(format!("bad filter {f}")),
                };
                cur[i] = src[i].wrapping_add(pred);
            }
            for px in cur.chunks(channels) {
                rgb.extend_from_slice(&px[..3]);
            }
            prev = cur;
        }
        Ok(Image { width, height, rgb })
    }
}

#[test]
fn png_reader_reads_back_what_plotters_wrote() {
    // The decoder used on the browser screenshot, checked on a PNG whose pixels are known.
    let cols = [BifurcationColumn {
        param: 1.0,
        branch: Branch::Up,
        regime: Regime::Chaotic,
        period: None,
        xn: &[0.1, 0.2, 0.3],
    }];
    let mut plot = BifurcationPlot::new(&cols);
    plot.width = 300;
    plot.height = 200;
    let (raster, _) = render_bifurcation(&plot).expect("render");
    let path = out_dir().join("roundtrip.png");
    raster.write_png(&path).expect("write");
    let img = png_decode::decode(&std::fs::read(&path).expect("read")).expect("decode");
    assert_eq!((img.width, img.height), (300, 200));
    assert!(
        img.rgb == raster.rgb,
        "decoded pixels differ from the drawn ones"
    );
}
