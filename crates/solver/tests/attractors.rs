//! Coexisting attractors: the catalogue and the early-terminating labeller against a system whose
//! symmetry pairs its attractors exactly, basin fractions against the spread over independent
//! seeds, and the labeller against the full analysis of every start.

use std::cell::RefCell;

use gearsweep_solver::attractor::{
    fractions, settle_by_shooting, survey, AttractorSettings, Catalogue, Labeller, LaneLabeller,
    Placed, Placement, Via, Workers,
};
use gearsweep_solver::classify::{AnalysisSettings, Analyzer};
use gearsweep_solver::integrate::Settings;
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::Model;
use gearsweep_solver::orbit::{OrbitSettings, Shooting};
use gearsweep_solver::random::SplitMix64;
use gearsweep_solver::report::{PointReport, Regime};

/// The parametrically forced two-well oscillator `x'' + δx' − (1 + γ cos ωt)x + x³ = 0`.
/// Unlike the externally forced one, it is symmetric under `x → −x` at equal times, so a start
/// and its mirror image reach mirror attractors, exactly, and a box symmetric about 0 gives the
/// two wells equal basin fractions.
struct Parametric {
    delta: f64,
    gamma: f64,
    omega: f64,
}

impl Model for Parametric {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], f: &mut [f64]) {
        let x = y[0];
        f[0] = y[1];
        f[1] = -self.delta * y[1] + (1.0 + self.gamma * (self.omega * t).cos()) * x - x * x * x;
    }
    fn jacobian(&self, t: f64, y: &[f64], j: &mut [f64]) -> bool {
        j[0] = 0.0;
        j[1] = 1.0;
        j[2] = 1.0 + self.gamma * (self.omega * t).cos() - 3.0 * y[0] * y[0];
        j[3] = -self.delta;
        true
    }
    fn forcing_period(&self) -> Option<f64> {
        Some(std::f64::consts::TAU / self.omega)
    }
}

const WELLS: Parametric = Parametric {
    delta: 0.25,
    gamma: 0.3,
    omega: 1.3,
};

fn integration() -> Settings {
    Settings {
        rtol: 1e-9,
        atol: 1e-9,
        ..Settings::default()
    }
}

/// One thread's workers over a list of start states.
struct Serial<'a, M: Model> {
    model: &'a M,
    starts: &'a [Vec<f64>],
    analyzer: RefCell<Analyzer>,
    shooting: RefCell<Shooting>,
    labeller: RefCell<Labeller>,
}

impl<'a, M: Model> Serial<'a, M> {
    fn new(model: &'a M, starts: &'a [Vec<f64>], analysis: &AnalysisSettings) -> Self {
        let (n, e) = (model.dim(), model.n_events());
        Serial {
            model,
            starts,
            analyzer: RefCell::new(Analyzer::new(analysis, &integration(), n, e).unwrap()),
            shooting: RefCell::new(Shooting::new(&OrbitSettings::default(), n, e).unwrap()),
            labeller: RefCell::new(Labeller::new(
                &AttractorSettings::default(),
                &integration(),
                n,
                e,
            )),
        }
    }
}

impl<M: Model> Workers for Serial<'_, M> {
    fn analyze(&self, ids: &[usize]) -> Vec<PointReport> {
        let mut a = self.analyzer.borrow_mut();
        let mut s = self.shooting.borrow_mut();
        ids.iter()
            .map(|&i| {
                let mut r = a.analyze(self.model, &self.starts[i]);
                settle_by_shooting(&mut s, self.model, &mut r);
                r
            })
            .collect()
    }
    fn place(&self, c: &Catalogue, ids: &[usize]) -> Vec<Placement> {
        let mut l = self.labeller.borrow_mut();
        ids.iter()
            .map(|&i| l.place(c, self.model, &self.starts[i]))
            .collect()
    }
}

/// `n` seeded starts uniform in the box `[lo, hi]` per component.
fn box_starts(seed: u64, n: usize, lo: &[f64], hi: &[f64]) -> Vec<Vec<f64>> {
    let mut r = SplitMix64::new(seed);
    (0..n)
        .map(|_| {
            lo.iter()
                .zip(hi)
                .map(|(a, b)| a + (b - a) * r.next_f64())
                .collect()
        })
        .collect()
}

fn wells_survey(seed: u64, n: usize) -> (Catalogue, Vec<usize>) {
    let starts = box_starts(seed, n, &[-2.0, -2.0], &[2.0, 2.0]);
    let w = Serial::new(&WELLS, &starts, &AnalysisSettings::default());
    let (c, out) = survey(AttractorSettings::default(), 2, n, &w);
    (c, out.iter().map(|o| o.attractor).collect())
}

/// The two wells' attractors are mirror images; a start and its mirror reach mirror attractors
/// (an exact identity of the flow), and the fractions over a box symmetric about 0 agree within
/// their errors.
#[test]
fn mirror_attractors_have_equal_basins() {
    let n = 400;
    let (c, labels) = wells_survey(11, n);
    let atts = c.attractors();
    assert_eq!(atts.len(), 2, "{atts:#?}");
    for a in atts {
        assert_eq!((a.regime, a.period), (Regime::Periodic, Some(1)));
    }
    let (a, b) = (&atts[0], &atts[1]);
    // The two orbits are mirror images.
    for (p, q) in a.points.iter().zip(&b.points) {
        assert!((p + q).abs() < 1e-10, "not mirror images: {a:?} {b:?}");
    }
    // Mirror starts through the labeller alone.
    let starts = box_starts(11, 60, &[-2.0, -2.0], &[2.0, 2.0]);
    let mut l = Labeller::new(&AttractorSettings::default(), &integration(), 2, 0);
    let mut pairs = 0;
    for s in &starts {
        let m: Vec<f64> = s.iter().map(|v| -v).collect();
        let (p, q) = (l.place(&c, &WELLS, s), l.place(&c, &WELLS, &m));
        if let (Placed::On(i), Placed::On(j)) = (p.placed, q.placed) {
            assert_ne!(i, j, "start {s:?} and its mirror reach the same well");
            pairs += 1;
        }
    }
    assert!(pairs >= 50, "only {pairs} of 60 mirror pairs placed");
    let f = fractions(
        &labels
            .iter()
            .map(|&a| gearsweep_solver::attractor::Outcome {
                attractor: a,
                via: Via::Placed,
                periods: 0,
            })
            .collect::<Vec<_>>(),
        2,
    );
    let (f0, e0) = (f[0].1, f[0].2);
    let (f1, e1) = (f[1].1, f[1].2);
    assert!((f0 + f1 - 1.0).abs() < 1e-12);
    // Two wells of one box: f1 = 1 − f0, so the difference's error is 2·e0.
    assert!(
        (f0 - f1).abs() <= 3.0 * 2.0 * e0,
        "fractions {f0} ± {e0} and {f1} ± {e1} differ beyond their errors"
    );
}

/// The reported standard error is the spread of the fraction over independent seeds, and both
/// shrink like 1/√N.
#[test]
fn fraction_errors_match_the_spread_over_seeds() {
    let seeds = 12u64;
    let spread_of = |n: usize| {
        let mut f = Vec::new();
        let mut e = Vec::new();
        for s in 0..seeds {
            let (c, labels) = wells_survey(1000 + s, n);
            assert_eq!(c.len(), 2);
            // The well at negative x, whichever id it has.
            let left = (c.attractors()[0].points[0] > 0.0) as usize;
            let k = labels.iter().filter(|&&a| a == left).count();
            let (fr, er) = gearsweep_solver::attractor::fraction(k, n);
            f.push(fr);
            e.push(er);
        }
        let mean = f.iter().sum::<f64>() / f.len() as f64;
        let sd = (f.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (f.len() - 1) as f64).sqrt();
        let err = e.iter().sum::<f64>() / e.len() as f64;
        (sd, err)
    };
    let (sd_small, err_small) = spread_of(50);
    let (sd_large, err_large) = spread_of(400);
    println!("N = 50: spread {sd_small:.4}, error {err_small:.4}; N = 400: spread {sd_large:.4}, error {err_large:.4}");
    // With 12 seeds the sample spread itself is uncertain by about 1/√22 ≈ 21 %.
    for (sd, err) in [(sd_small, err_small), (sd_large, err_large)] {
        assert!(
            (0.55..1.6).contains(&(sd / err)),
            "spread {sd} against reported error {err}"
        );
    }
    let shrink = sd_small / sd_large;
    assert!(
        (1.8..4.8).contains(&shrink),
        "spread shrinks by {shrink} from N = 50 to 400, √8 = 2.83 expected"
    );
}

/// The labeller places each start on the attractor its full analysis reaches, checked start by
/// start on the paper's gear pair at ω_h = 1.85. There the period-1 orbit of the up-sweep
/// coexists with the chaotic motion of the down-sweep (double-sided impacts) and a stable
/// period-34 orbit, also double-sided, that the analysis reaches only slowly (its starts come
/// out unconverged after 2048 periods; shooting from their final state settles them). The one
/// allowed difference is a chaotic transient longer than `cloud_after` (measured: 1 of 48).
#[test]
fn placement_agrees_with_the_full_analysis_on_the_paper_pair() {
    let mut p = BevelParams::paper();
    p.omega_h = 1.85;
    let gear = BevelGear::new(&p).unwrap();
    let mut lo = vec![0.0; 14];
    let mut hi = vec![0.0; 14];
    // x_n and v_n: the mesh displacement and its rate.
    (lo[6], hi[6], lo[13], hi[13]) = (-1.0, 1.5, -1.0, 1.0);
    let starts = box_starts(7, 48, &lo, &hi);
    let analysis = AnalysisSettings {
        record_periods: 256,
        ..AnalysisSettings::default()
    };
    let w = Serial::new(&gear, &starts, &analysis);
    let ids: Vec<usize> = (0..starts.len()).collect();
    let reports = w.analyze(&ids);
    let mut c = Catalogue::new(AttractorSettings::default(), 14);
    let full: Vec<usize> = reports
        .iter()
        .enumerate()
        .map(|(i, r)| c.identify(r, i))
        .collect();
    let kinds: Vec<_> = c
        .attractors()
        .iter()
        .map(|a| (a.regime, a.period))
        .collect();
    println!("attractors: {kinds:?}, labels {full:?}");
    assert!(c.len() >= 2, "only {kinds:?}");
    assert!(kinds.contains(&(Regime::Periodic, Some(1))));
    assert!(kinds.iter().any(|k| k.0 == Regime::Chaotic));
    let placed = w.place(&c, &ids);
    // The lanes place every start exactly as the scalar labeller does: the same attractor
    // after the same number of periods and the same steps.
    let mut lanes = LaneLabeller::new(&AttractorSettings::default(), &integration(), &gear)
        .expect("the paper pair batches");
    let refs: Vec<&[f64]> = starts.iter().map(|s| s.as_slice()).collect();
    let batched = lanes.place_all(&c, &refs);
    for (i, (a, b)) in placed.iter().zip(&batched).enumerate() {
        assert_eq!(
            (a.placed, a.periods, a.stats.accepted, a.stats.rejected),
            (b.placed, b.periods, b.stats.accepted, b.stats.rejected),
            "start {i}: scalar and lanes differ"
        );
    }
    let (mut agree, mut late) = (0, 0);
    for (i, (p, f)) in placed.iter().zip(&full).enumerate() {
        let Placed::On(a) = p.placed else { continue };
        if a == *f {
            agree += 1;
            continue;
        }
        // The one way they may differ: a chaotic transient that outlasts `cloud_after` is
        // placed on the chaotic cloud, while the full analysis, whose blocks keep disagreeing,
        // integrates on (to 2048 periods) and finds the periodic orbit it ends on.
        let (pa, fa) = (&c.attractors()[a], &c.attractors()[*f]);
        assert!(
            pa.regime == Regime::Chaotic && fa.regime == Regime::Periodic,
            "start {i} placed on {a} ({:?}) after {} periods, analysed as {f} ({:?})",
            pa.regime,
            p.periods,
            fa.regime
        );
        late += 1;
    }
    println!("{agree} placements agree with the full analysis, {late} are late chaotic transients");
    assert!(
        late * 8 <= starts.len(),
        "{late} of {} late transients",
        starts.len()
    );
    assert!(
        agree + late >= starts.len() * 5 / 6,
        "only {} of {} placed",
        agree + late,
        starts.len()
    );
}

/// A periodic start's points are its orbit refined by shooting, not the record: a record 1e-6
/// off the orbit (a slowly settling start) is catalogued at the orbit itself.
#[test]
fn catalogued_orbits_are_refined_by_shooting() {
    let mut a = Analyzer::new(&AnalysisSettings::default(), &integration(), 2, 0).unwrap();
    let mut sh = Shooting::new(&OrbitSettings::default(), 2, 0).unwrap();
    let mut r = a.analyze(&WELLS, &[1.0, 0.0]);
    assert_eq!((r.regime, r.period), (Regime::Periodic, Some(1)));
    let exact = sh.refine(&WELLS, 0.0, &r.final_state, 1).unwrap();
    assert!(exact.converged());
    let truth = exact.point(0).to_vec();
    // A record 1e-6 off the orbit.
    r.final_state[0] += 1e-6;
    let last = r.poincare.len() - 2;
    r.poincare[last] += 1e-6;
    settle_by_shooting(&mut sh, &WELLS, &mut r);
    assert_eq!(r.poincare.len(), 2, "the orbit's one point");
    assert!((r.poincare[0] - truth[0]).abs() < 1e-10 && (r.poincare[1] - truth[1]).abs() < 1e-10);
    assert!(r.orbit_residual.unwrap() < 1e-10);
    // A record far from any orbit of its period is left alone.
    let mut far = a.analyze(&WELLS, &[1.0, 0.0]);
    let before = far.poincare.clone();
    far.final_state = vec![-1.0, 0.0];
    settle_by_shooting(&mut sh, &WELLS, &mut far);
    assert_eq!(far.poincare, before);
}
