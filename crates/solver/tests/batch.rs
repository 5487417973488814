//! The batched analysis against the scalar one: every report equal bit for bit, whatever the
//! slot and lanes a point runs in, whatever runs next to it, and whether it waited for a lane
//! (`gearsweep_solver::batch`).

use gearsweep_solver::batch::{
    LaneAnalyzer, LaneCounters, Offer, PlainLanes, PointSource, LANES, POINTS,
};
use gearsweep_solver::classify::{AnalysisSettings, Analyzer, Handover, HandoverRule, OrbitCheck};
use gearsweep_solver::integrate::Settings;
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::Model;
use gearsweep_solver::report::{PointReport, Regime};

/// Hands out a list of points in order to whichever slot asks, and keeps the reports by index.
struct ListSource {
    points: Vec<(BevelGear, Vec<f64>)>,
    next: usize,
    /// The point each slot is working on.
    current: [Option<usize>; POINTS],
    reports: Vec<Option<PointReport>>,
    slots_used: Vec<usize>,
    /// Each point's hand-overs in order, as [`logged`] writes them; a point without a final
    /// call gets its report's state at the end, as the engine's source does.
    handed: Vec<Vec<Logged>>,
}

/// One hand-over: whether provisional, and the bits of the state.
type Logged = (bool, Option<Vec<u64>>);

fn logged(h: Handover<'_>) -> Logged {
    let bits = |y: &[f64]| y.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    match h {
        Handover::Provisional(y) => (true, Some(bits(y))),
        Handover::Final(y) => (false, y.map(bits)),
    }
}

impl ListSource {
    fn new(points: Vec<(BevelGear, Vec<f64>)>) -> Self {
        let n = points.len();
        ListSource {
            points,
            next: 0,
            current: [None; POINTS],
            reports: (0..n).map(|_| None).collect(),
            slots_used: vec![usize::MAX; n],
            handed: vec![Vec::new(); n],
        }
    }
}

impl PointSource for ListSource {
    fn next(&mut self, slot: usize) -> Offer {
        assert!(self.current[slot].is_none(), "slot {slot} asked while busy");
        let i = self.next;
        let Some((gear, y0)) = self.points.get(i).cloned() else {
            return Offer::Never;
        };
        self.next += 1;
        self.current[slot] = Some(i);
        self.slots_used[i] = slot;
        Offer::Point(Box::new(gear), y0)
    }
    fn handed_over(&mut self, slot: usize, handover: Handover<'_>) {
        let i = self.current[slot].expect("slot has a point");
        self.handed[i].push(logged(handover));
    }
    fn finished(&mut self, slot: usize, report: PointReport) {
        let i = self.current[slot].take().expect("slot had a point");
        assert!(self.reports[i].is_none(), "point {i} reported twice");
        if !self.handed[i].iter().any(|(provisional, _)| !provisional) {
            self.handed[i].push(logged(Handover::Final(report.handover.as_deref())));
        }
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

/// `n` points of the paper preset from the zero state, ω_h spread evenly over [1.5, 2.5]:
/// period 1, the cascade, the quasi-periodic band and chaos.
fn spread(n: usize) -> Vec<(BevelGear, Vec<f64>)> {
    (0..n)
        .map(|i| {
            let w = 1.5 + i as f64 / (n - 1) as f64;
            (paper_at(w), vec![0.0; 14])
        })
        .collect()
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
    let (reports, slots, counts, _) = batched_run(points, settings, integration, PlainLanes::Full);
    (reports, slots, counts)
}

/// As [`batched_reports`], with a plain batch of `plain` lanes and the analyzer's scheduling
/// counters.
fn batched_run(
    points: &[(BevelGear, Vec<f64>)],
    settings: &AnalysisSettings,
    integration: &Settings,
    plain: PlainLanes,
) -> (Vec<PointReport>, Vec<usize>, (u64, u64), LaneCounters) {
    let mut la =
        LaneAnalyzer::with_plain(settings, integration, plain).expect("batchable settings");
    let mut src = ListSource::new(points.to_vec());
    la.run(&mut src);
    assert!(
        src.current.iter().all(Option::is_none),
        "a slot still holds a point"
    );
    let reports = src
        .reports
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.unwrap_or_else(|| panic!("point {i} has no report")))
        .collect();
    (reports, src.slots_used, la.counts(), la.lane_counters())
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
/// quasi-periodic band, chaos), so points finish at different times and slots refill: each
/// report equals the scalar analysis's.
#[test]
fn batched_reports_equal_the_scalar_ones_bit_for_bit() {
    let (settings, integration) = quick();
    let points = spread(3 * LANES + 3);
    let want = scalar_reports(&points, &settings, &integration);
    let (got, slots, (batched, unbatched)) = batched_reports(&points, &settings, &integration);
    assert_eq!((batched, unbatched), (points.len() as u64, 0));
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(text(g), text(w), "point {i} (slot {})", slots[i]);
    }
    // The set covers what the phases can do: refilled slots, several regimes, extended runs.
    // More slots than plain lanes: points freed their plain lane for their Lyapunov run.
    let mut distinct = slots.clone();
    distinct.sort_unstable();
    distinct.dedup();
    assert!(distinct.len() > LANES, "slots used {distinct:?}");
    assert!(
        slots.iter().filter(|&&s| s == slots[0]).count() > 1,
        "slot {} refilled",
        slots[0]
    );
    let regimes: std::collections::BTreeSet<_> =
        want.iter().map(|r| format!("{:?}", r.regime)).collect();
    assert!(regimes.len() >= 2, "regimes {regimes:?}");
    // Periodic points took λ from their orbit's multipliers (no Benettin run), the others
    // from the Benettin run.
    let from_orbit = want.iter().filter(|r| r.lyapunov_error == 0.0).count();
    let periodic = want.iter().filter(|r| r.regime == Regime::Periodic).count();
    assert!(
        from_orbit > 0 && from_orbit < want.len(),
        "{from_orbit} from orbits"
    );
    assert!(want.iter().all(|r| r.orbit_checked));
    eprintln!("{from_orbit} of {periodic} periodic points took λ from the orbit");
}

/// The batch hands its source what the scalar analysis hands its callback, in the same order,
/// under both hand-over rules: a provisional state where the successor may start early (the
/// end of the first record of a point that may still be retried, or the end of the
/// transient), then the final one.
#[test]
fn the_batch_hands_over_what_the_scalar_analysis_hands_over() {
    let (settings, integration) = quick();
    let points = spread(LANES + 3);
    for rule in [HandoverRule::Final, HandoverRule::TransientEnd] {
        let settings = AnalysisSettings {
            handover: rule,
            ..settings
        };
        let want: Vec<Vec<Logged>> = points
            .iter()
            .map(|(m, y0)| {
                let mut a = Analyzer::new(&settings, &integration, m.dim(), m.n_events())
                    .expect("valid settings");
                let mut log = Vec::new();
                a.analyze_with(m, y0, &mut |h| log.push(logged(h)));
                log
            })
            .collect();
        let mut la = LaneAnalyzer::with_plain(&settings, &integration, PlainLanes::Full)
            .expect("batchable settings");
        let mut src = ListSource::new(points.clone());
        la.run(&mut src);
        for (i, (got, want)) in src.handed.iter().zip(&want).enumerate() {
            assert_eq!(got, want, "{rule:?}: point {i}");
        }
        // Some points hand over provisionally first, and every point ends with one final call.
        assert!(
            want.iter().any(|log| log.len() == 2 && log[0].0),
            "{rule:?}"
        );
        assert!(want
            .iter()
            .all(|log| log.iter().filter(|(p, _)| !p).count() == 1));
    }
}

/// With the orbit check but λ from the Benettin run at every point (`OrbitCheck::Verify`), and
/// with no orbit check (`OrbitCheck::Off`), and with the hand-over at the end of the transient
/// (`HandoverRule::TransientEnd`), the batched reports equal the scalar ones too.
#[test]
fn every_orbit_check_gives_the_scalar_reports() {
    let (settings, integration) = quick();
    let points = spread(LANES + 3);
    for check in [OrbitCheck::Verify, OrbitCheck::Off] {
        let settings = AnalysisSettings {
            orbit_check: check,
            ..settings
        };
        let want = scalar_reports(&points, &settings, &integration);
        let (got, slots, _) = batched_reports(&points, &settings, &integration);
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(text(g), text(w), "{check:?}: point {i} (slot {})", slots[i]);
        }
        assert!(want
            .iter()
            .all(|r| r.lyapunov_error > 0.0 || r.lyapunov_error.is_nan()));
        let checked = want.iter().filter(|r| r.orbit_checked).count();
        let periodic = want.iter().filter(|r| r.regime == Regime::Periodic).count();
        assert!(periodic > 0);
        match check {
            OrbitCheck::Off => assert_eq!(checked, 0),
            _ => assert_eq!(checked, want.len()),
        }
    }
    // The other hand-over rule: the end of the transient, in both paths.
    let settings = AnalysisSettings {
        handover: HandoverRule::TransientEnd,
        ..settings
    };
    let want = scalar_reports(&points, &settings, &integration);
    let (got, slots, _) = batched_reports(&points, &settings, &integration);
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(
            text(g),
            text(w),
            "transient end: point {i} (slot {})",
            slots[i]
        );
    }
    let bits = |y: &[f64]| y.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert!(want.iter().any(|r| r
        .handover
        .as_deref()
        .is_some_and(|h| bits(h) != bits(&r.final_state))));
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

/// More points than slots, so that the variational batch fills and points queue for it, and
/// points that retry their transient after the Lyapunov run (ω_h = 1.0 and 1.9–2.0 here: periodic
/// with λ < 0 only after the retry) go back to the plain batch, into whichever plain lane is free.
/// The set mixes periodic, aperiodic (quasi-periodic, chaotic), unconverged points and starts that
/// fail on the step budget. Every report equals the scalar one bit for bit, and the counters prove
/// the queues and the returns were taken.
#[test]
fn points_queue_for_lanes_and_return_to_the_plain_batch() {
    let (settings, mut integration) = quick();
    integration.max_steps = 400;
    // Every point through the variational batch, and counters that are lane steps only (the
    // orbit check's shooting, scalar, would add its own): no orbit check here; the tests above
    // cover it.
    let settings = AnalysisSettings {
        orbit_check: OrbitCheck::Off,
        ..settings
    };
    let mut points: Vec<_> = (0..44)
        .map(|k| (paper_at(0.95 + 0.04 * k as f64), vec![0.0; 14]))
        .collect();
    // Far out on the stiff branch of the backlash polynomial: these run out of steps.
    for (at, w) in [(5, 1.7), (29, 2.3)] {
        let mut y0 = vec![0.0; 14];
        y0[6] = 40.0;
        points.insert(at, (paper_at(w), y0));
    }
    assert!(points.len() > 2 * POINTS - LANES);
    let want = scalar_reports(&points, &settings, &integration);
    let (got, slots, (batched, unbatched), c) =
        batched_run(&points, &settings, &integration, PlainLanes::Full);
    assert_eq!((batched, unbatched), (points.len() as u64, 0));
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(text(g), text(w), "point {i} (slot {})", slots[i]);
    }
    println!("{c:#?}");
    println!(
        "occupancy: plain {:.3}, variational {:.3}",
        c.plain.occupancy(),
        c.variational.occupancy()
    );

    // The mix the scalar analysis found.
    let count = |r: Regime| want.iter().filter(|w| w.regime == r).count();
    assert!(count(Regime::Periodic) >= 5);
    assert!(count(Regime::Chaotic) + count(Regime::QuasiPeriodic) >= 5);
    for at in [5, 29] {
        let note = want[at].note.as_deref().unwrap_or("");
        assert_eq!(want[at].regime, Regime::Unbounded, "{note}");
        assert!(note.contains("MaxSteps"), "{note}");
    }
    // The paths this test is about.
    assert!(
        c.waited_variational > 0,
        "no point waited for a variational lane"
    );
    assert!(c.returns > 0, "no point returned to the plain batch");
    assert!(
        c.moved_returns > 0,
        "every return landed in the lane it left"
    );
    assert!(c.waited_plain > 0, "no return waited for a plain lane");
    // The counters are the lanes' own: every attempted step of every point is one lane-step of
    // one batch, and a batch's vector step serves between 1 and LANES lanes.
    let attempts: u64 = got
        .iter()
        .map(|r| r.stats.accepted + r.stats.rejected)
        .sum();
    assert_eq!(attempts, c.plain.lane_steps + c.variational.lane_steps);
    for b in [c.plain, c.variational] {
        assert!(b.steps > 0 && b.steps <= b.lane_steps && b.lane_steps <= LANES as u64 * b.steps);
    }
}

/// A plain batch of one or four lanes (for a few continuation chains per worker) changes only
/// which points step together: on the mixed set above (periodic, aperiodic, retried transients,
/// step-budget failures) every report equals the scalar one bit for bit, the plain batch never
/// steps more lanes than it has, and with four lanes it steps several at once.
#[test]
fn narrow_plain_batches_give_the_scalar_reports() {
    let (settings, mut integration) = quick();
    integration.max_steps = 400;
    let mut points: Vec<_> = (0..2 * LANES + 4)
        .map(|k| (paper_at(0.95 + 0.08 * k as f64), vec![0.0; 14]))
        .collect();
    let mut far = vec![0.0; 14];
    far[6] = 40.0;
    points.insert(3, (paper_at(1.7), far));
    let want = scalar_reports(&points, &settings, &integration);
    for (plain, width) in [(PlainLanes::One, 1u64), (PlainLanes::Four, 4)] {
        let (got, slots, (batched, unbatched), c) =
            batched_run(&points, &settings, &integration, plain);
        assert_eq!((batched, unbatched), (points.len() as u64, 0), "{plain:?}");
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(text(g), text(w), "{plain:?}: point {i} (slot {})", slots[i]);
        }
        let p = c.plain;
        assert!(
            p.steps > 0 && p.lane_steps <= width * p.steps,
            "{plain:?}: {p:?}"
        );
        if width > 1 {
            assert!(
                p.lane_steps > p.steps,
                "{plain:?}: one lane at a time ({p:?})"
            );
        }
        // The points behind the plain batch still share the variational one.
        let v = c.variational;
        assert!(v.lane_steps > v.steps, "{plain:?}: {v:?}");
        assert!(c.returns > 0, "{plain:?}: no retried transient returned");
    }
}
