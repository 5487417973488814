//! The batched analysis against the scalar one: every report equal bit for bit, whatever the
//! lane a point runs in and whatever runs next to it (`gearsweep_solver::batch`).

use gearsweep_solver::batch::{LaneAnalyzer, PointSource, LANES};
use gearsweep_solver::classify::{AnalysisSettings, Analyzer};
use gearsweep_solver::integrate::Settings;
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::Model;
use gearsweep_solver::report::{PointReport, Regime};

/// Hands out a list of points in order to whichever lane asks, and keeps the reports by index.
struct ListSource {
    points: Vec<(BevelGear, Vec<f64>)>,
    next: usize,
    /// The point each lane is working on.
    current: [Option<usize>; LANES],
    reports: Vec<Option<PointReport>>,
    lanes_used: Vec<usize>,
}

impl ListSource {
    fn new(points: Vec<(BevelGear, Vec<f64>)>) -> Self {
        let n = points.len();
        ListSource {
            points,
            next: 0,
            current: [None; LANES],
            reports: (0..n).map(|_| None).collect(),
            lanes_used: vec![usize::MAX; n],
        }
    }
}

impl PointSource for ListSource {
    fn next(&mut self, lane: usize) -> Option<(BevelGear, Vec<f64>)> {
        let i = self.next;
        let p = self.points.get(i)?.clone();
        self.next += 1;
        self.current[lane] = Some(i);
        self.lanes_used[i] = lane;
        Some(p)
    }
    fn finished(&mut self, lane: usize, report: PointReport) {
        let i = self.current[lane].take().expect("lane had a point");
        assert!(self.reports[i].is_none(), "point {i} reported twice");
        self.reports[i] = Some(report);
    }
}

fn gear(params: &BevelParams) -> BevelGear {
    BevelGear::new(params).expect("valid parameters")
}

fn paper_at(omega: f64) -> BevelGear {
    let mut p = BevelParams::paper();
    p.set_f64("omega_h", omega).expect("omega_h is a parameter");
    gear(&p)
}

/// Debug text of a report: `{:?}` prints every f64 in its shortest round-trip form, so equal
/// text means equal bits (NaN aside, which both sides print alike).
fn text(r: &PointReport) -> String {
    format!("{r:?}")
}

fn scalar_reports(
    points: &[(BevelGear, Vec<f64>)],
    settings: &AnalysisSettings,
    integration: &Settings,
) -> Vec<PointReport> {
    points
        .iter()
        .map(|(m, y0)| {
            let mut a = Analyzer::new(settings, integration, m.dim(), m.n_events())
                .expect("valid settings");
            a.analyze(m, y0)
        })
        .collect()
}

fn batched_reports(
    points: &[(BevelGear, Vec<f64>)],
    settings: &AnalysisSettings,
    integration: &Settings,
) -> (Vec<PointReport>, Vec<usize>, (u64, u64)) {
    let mut la = LaneAnalyzer::new(settings, integration).expect("batchable settings");
    let mut src = ListSource::new(points.to_vec());
    la.run(&mut src);
    let reports = src
        .reports
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.unwrap_or_else(|| panic!("point {i} has no report")))
        .collect();
    (reports, src.lanes_used, la.counts())
}

/// Budgets small enough for a test, large enough that the phases all happen: several transient
/// blocks, a record with the spectrum, the short and the long Lyapunov run.
fn quick() -> (AnalysisSettings, Settings) {
    let settings = AnalysisSettings {
        transient_block: 16,
        max_transient_periods: 256,
        record_periods: 64,
        p_max: 16,
        lyapunov_settle_periods: 4,
        lyapunov_blocks: 4,
        lyapunov_block_periods: 8,
        lyapunov_extend: 3,
        ..AnalysisSettings::default()
    };
    let integration = Settings {
        rtol: 1e-8,
        atol: 1e-8,
        ..Settings::default()
    };
    (settings, integration)
}

/// More points than lanes, across the paper's regimes (period 1, the cascade, the
/// quasi-periodic band, chaos), so lanes finish at different times and refill: each report
/// equals the scalar analysis's.
#[test]
fn batched_reports_equal_the_scalar_ones_bit_for_bit() {
    let (settings, integration) = quick();
    let points: Vec<_> = (0..3 * LANES + 3)
        .map(|i| {
            let w = 1.5 + i as f64 / (3 * LANES + 2) as f64;
            (paper_at(w), vec![0.0; 14])
        })
        .collect();
    let want = scalar_reports(&points, &settings, &integration);
    let (got, lanes, (batched, unbatched)) = batched_reports(&points, &settings, &integration);
    assert_eq!((batched, unbatched), (points.len() as u64, 0));
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(text(g), text(w), "point {i} (lane {})", lanes[i]);
    }
    // The set covers what the phases can do: refilled lanes, several regimes, extended runs.
    let mut distinct = lanes.clone();
    distinct.sort_unstable();
    distinct.dedup();
    assert_eq!(distinct.len(), LANES, "every lane used");
    let regimes: std::collections::BTreeSet<_> =
        want.iter().map(|r| format!("{:?}", r.regime)).collect();
    assert!(regimes.len() >= 2, "regimes {regimes:?}");
}

/// Points the batch cannot take (the dead-zone backlash has switching events; a different
/// number of harmonics changes the model's structure; a non-finite start) go to the scalar
/// analysis in the same run, and the batchable ones around them are unaffected.
#[test]
fn unbatchable_points_fall_back_to_the_scalar_analysis() {
    let (settings, integration) = quick();
    let mut dead = BevelParams::preset("paper-deadzone").expect("preset");
    dead.set_f64("omega_h", 1.96).expect("parameter");
    let mut harmonics = BevelParams::paper();
    harmonics.set_f64("kappa2", 0.05).expect("parameter");
    let mut points = vec![
        (paper_at(1.5), vec![0.0; 14]),
        (gear(&dead), vec![0.0; 14]),
        (paper_at(2.0), vec![0.0; 14]),
        (gear(&harmonics), vec![0.0; 14]),
        (paper_at(2.5), vec![0.0; 14]),
    ];
    let mut bad = vec![0.0; 14];
    bad[3] = f64::NAN;
    points.push((paper_at(1.7), bad));
    let want = scalar_reports(&points, &settings, &integration);
    let (got, _, (batched, unbatched)) = batched_reports(&points, &settings, &integration);
    assert_eq!((batched, unbatched), (3, 3));
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(text(g), text(w), "point {i}");
    }
    assert_eq!(want[5].regime, Regime::Unbounded);
}

/// A lane whose integration gives up (here: the step budget per section period, on a start
/// far out on the stiff branch of the backlash polynomial) ends its point with the scalar run's
/// label, note and counters, while the other lanes go on.
#[test]
fn a_failing_lane_fails_alone() {
    let (settings, mut integration) = quick();
    integration.max_steps = 400;
    let mut points: Vec<_> = (0..LANES)
        .map(|i| (paper_at(1.5 + 0.1 * i as f64), vec![0.0; 14]))
        .collect();
    points[2].1[6] = 40.0;
    let want = scalar_reports(&points, &settings, &integration);
    let (got, _, _) = batched_reports(&points, &settings, &integration);
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(text(g), text(w), "point {i}");
    }
    // The budget stop on a state already past the bound: `unbounded`, with the reason.
    let note = want[2].note.as_deref().unwrap_or("");
    assert_eq!(want[2].regime, Regime::Unbounded, "{note}");
    assert!(note.contains("MaxSteps"), "{note}");
    assert!(
        want.iter()
            .enumerate()
            .all(|(i, r)| i == 2 || !r.note.as_deref().unwrap_or("").contains("MaxSteps")),
        "only the far start runs out of steps"
    );
}

/// Without Lyapunov exponents the batch integrates the 14 state components alone; the reports
/// still equal the scalar ones.
#[test]
fn without_lyapunov_exponents_the_reports_equal_the_scalar_ones() {
    let (mut settings, integration) = quick();
    settings.lyapunov = false;
    let points: Vec<_> = (0..LANES + 5)
        .map(|i| (paper_at(1.5 + i as f64 / (LANES + 4) as f64), vec![0.0; 14]))
        .collect();
    let want = scalar_reports(&points, &settings, &integration);
    let (got, _, (batched, _)) = batched_reports(&points, &settings, &integration);
    assert_eq!(batched, points.len() as u64);
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(text(g), text(w), "point {i}");
        assert!(w.lyapunov_max.is_nan());
    }
}
