//! Coexisting attractors at one operating point: many starts deduplicated into distinct
//! attractors, each start labelled with the attractor it reaches, and each attractor's basin
//! fraction with its standard error.
//!
//! # Brief overview
//!
//! - [`Catalogue`] holds the distinct attractors found so far. [`Catalogue::identify`] takes the
//!   full analysis of one start (a [`PointReport`]) and returns the id of the attractor it
//!   reached, adding a new one when it matches none. The rules, in the state's own units with
//!   an absolute floor of 1 (as the orbit checks use):
//!   - periodic reports match an attractor of the same period whose orbit points lie within
//!     [`AttractorSettings::periodic_tolerance`] (relative max norm) of theirs, in any cyclic
//!     order;
//!   - aperiodic ones (quasi-periodic or chaotic) match an aperiodic attractor whose Poincaré
//!     cloud is within [`AttractorSettings::cloud_tolerance`] times the larger cloud's size by
//!     the modified Hausdorff distance ([`cloud_distance`]: the larger of the two mean
//!     nearest-neighbour distances, Dubuisson & Jain, ICPR 1994), the size being the cloud's RMS
//!     radius about its centroid;
//!   - unbounded and unconverged starts each share one pseudo-attractor, so the fractions of a
//!     point always sum to one.
//! - [`Labeller`] labels a start without a full analysis, stopping as soon as the trajectory has
//!   entered a known attractor (the early termination of Attractors.jl's recurrence method,
//!   Datseris, Rossi & Wagemakers, Chaos 33, 2023, with the catalogue's own attractors in place
//!   of a cell grid): `periodic_hits` consecutive section points within `hit_tolerance` of a
//!   periodic attractor's points, or a window of `cloud_window` points whose mean distance to an
//!   aperiodic cloud is within `cloud_tolerance` of its size, whose spread is at least half of
//!   it (a transient creeping onto a periodic orbit inside the cloud has no spread) and which
//!   does not nearly repeat after any lag up to half the window (a long-period orbit inside the
//!   cloud's footprint is not the cloud). A start it
//!   cannot place within `max_periods` is left to the full analysis.
//! - [`fraction`] is a basin fraction with its binomial standard error `√(f(1 − f)/N)`.
//!
//! ```
//! use gearsweep_solver::attractor::{AttractorSettings, Catalogue, Labeller, Placed};
//! use gearsweep_solver::classify::{AnalysisSettings, Analyzer};
//! use gearsweep_solver::integrate::Settings;
//! use gearsweep_solver::model::{reference::Duffing, Model};
//!
//! // The two-well Duffing oscillator with weak forcing: one period-1 orbit in each well.
//! let m = Duffing { delta: 0.3, alpha: -1.0, beta: 1.0, gamma: 0.1, omega: 1.2 };
//! let integration = Settings { rtol: 1e-9, atol: 1e-9, ..Settings::default() };
//! let mut analyzer = Analyzer::new(&AnalysisSettings::default(), &integration, 2, 0).unwrap();
//! let mut catalogue = Catalogue::new(AttractorSettings::default(), 2);
//! let left = catalogue.identify(&analyzer.analyze(&m, &[-1.0, 0.0]), 0);
//! let right = catalogue.identify(&analyzer.analyze(&m, &[1.0, 0.0]), 1);
//! assert_ne!(left, right);
//! // A start near the left well is placed without a full analysis.
//! let mut labeller = Labeller::new(&AttractorSettings::default(), &integration, 2, 0);
//! assert_eq!(labeller.place(&catalogue, &m, &[-0.9, 0.1]).placed, Placed::On(left));
//! ```

use crate::integrate::lanes::Dop853Lanes;
use crate::integrate::{AnyStepper, Settings, Stats, Stepper, StopReason};
use crate::model::family::Built;
use crate::model::lanes::BevelLanes;
use crate::model::Model;
use crate::report::{ContactLabel, PointReport, Regime};
use crate::section::Strobe;

/// The rules that tell attractors apart and place starts on them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttractorSettings {
    /// Two periodic orbits of the same period are one attractor when every point of one lies
    /// this close (relative max norm, floor 1) to a point of the other (default 1e-4: settled
    /// records repeat to about 1e-8, distinct orbits lie far further apart).
    pub periodic_tolerance: f64,
    /// Two Poincaré clouds are one attractor when their modified Hausdorff distance is at most
    /// this times the larger cloud's RMS radius (default 0.25: two records of one chaotic
    /// attractor differ by their sampling, about the mean point spacing).
    pub cloud_tolerance: f64,
    /// A section point this close (relative max norm) to a periodic attractor's point is a hit
    /// (default 1e-3).
    pub hit_tolerance: f64,
    /// Consecutive hits on one periodic attractor that place a start on it (default 8).
    pub periodic_hits: u32,
    /// Section points in the window tested against aperiodic clouds (default 128: the window
    /// must hold two cycles of an orbit up to period 64 to tell it from a cloud).
    pub cloud_window: usize,
    /// Forcing periods before a start may be placed on an aperiodic attractor (default 320):
    /// a chaotic transient can look like a chaotic attractor for a while before it lands on a
    /// periodic orbit inside its footprint. The full analysis calls a motion chaotic after a
    /// few transient blocks and its record (32 + 128 periods and more by default), so a start
    /// that stays on the cloud this long is one it would call chaotic too.
    pub cloud_after: u32,
    /// Forcing periods the labeller integrates before leaving a start to the full analysis
    /// (default 1500).
    pub max_periods: u32,
}

impl Default for AttractorSettings {
    fn default() -> Self {
        AttractorSettings {
            periodic_tolerance: 1e-4,
            cloud_tolerance: 0.25,
            hit_tolerance: 1e-3,
            periodic_hits: 8,
            cloud_window: 128,
            cloud_after: 320,
            max_periods: 1500,
        }
    }
}

impl AttractorSettings {
    /// Each setting in its range, or the name of the first that is not.
    pub fn check(&self) -> Result<(), AttractorError> {
        let bad =
            |name: &'static str, range: &'static str| Err(AttractorError::Setting { name, range });
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.periodic_tolerance) {
            return bad("periodic_tolerance", "> 0");
        }
        if !pos(self.cloud_tolerance) {
            return bad("cloud_tolerance", "> 0");
        }
        if !pos(self.hit_tolerance) {
            return bad("hit_tolerance", "> 0");
        }
        if self.periodic_hits == 0 {
            return bad("periodic_hits", "≥ 1");
        }
        if self.cloud_window < 2 {
            return bad("cloud_window", "≥ 2");
        }
        if self.max_periods == 0 {
            return bad("max_periods", "≥ 1");
        }
        Ok(())
    }
}

/// Why the attractor machinery refused its input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AttractorError {
    #[error("attractor setting {name} must be {range}")]
    Setting {
        name: &'static str,
        range: &'static str,
    },
}

/// One distinct attractor of an operating point.
#[derive(Debug, Clone, PartialEq)]
pub struct Attractor {
    /// The regime of the first start that reached it (unbounded and unconverged are
    /// pseudo-attractors without points).
    pub regime: Regime,
    pub period: Option<u32>,
    pub lyapunov_max: f64,
    /// λ·T, the exponent per forcing period.
    pub lyapunov_per_period: f64,
    pub floquet_max: Option<f64>,
    pub contact: Option<ContactLabel>,
    pub xn_min: f64,
    pub xn_max: f64,
    /// Its section points, `dim` each: the `period` orbit points, or the recorded cloud.
    pub points: Vec<f64>,
    /// RMS radius of `points` about their centroid.
    pub size: f64,
    /// The first start (in the caller's numbering) that reached it.
    pub first_start: usize,
}

impl Attractor {
    /// A representative state on the attractor: its first section point (the start's state for
    /// a pseudo-attractor has no meaning, so it is empty there).
    pub fn state(&self, dim: usize) -> &[f64] {
        &self.points[..dim.min(self.points.len())]
    }

    /// Whether it has section points to compare (periodic or aperiodic, not a pseudo-attractor).
    pub fn has_points(&self) -> bool {
        !self.points.is_empty()
    }

    fn aperiodic(&self) -> bool {
        matches!(self.regime, Regime::QuasiPeriodic | Regime::Chaotic)
    }
}

/// The distinct attractors found at one operating point, in the order they were found.
#[derive(Debug, Clone, PartialEq)]
pub struct Catalogue {
    settings: AttractorSettings,
    dim: usize,
    attractors: Vec<Attractor>,
}

impl Catalogue {
    pub fn new(settings: AttractorSettings, dim: usize) -> Catalogue {
        Catalogue {
            settings,
            dim,
            attractors: Vec::new(),
        }
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn settings(&self) -> &AttractorSettings {
        &self.settings
    }

    pub fn attractors(&self) -> &[Attractor] {
        &self.attractors
    }

    pub fn len(&self) -> usize {
        self.attractors.len()
    }

    pub fn is_empty(&self) -> bool {
        self.attractors.is_empty()
    }

    /// The id of the known attractor `report` reached, if any (see the module's rules).
    pub fn find(&self, report: &PointReport) -> Option<usize> {
        let n = self.dim;
        let candidate = Attractor::of(report, 0, n);
        self.attractors
            .iter()
            .position(|a| self.same(a, &candidate))
    }

    /// The id of the attractor `report` (the full analysis of start `start`) reached, added to
    /// the catalogue when it is new.
    pub fn identify(&mut self, report: &PointReport, start: usize) -> usize {
        let candidate = Attractor::of(report, start, self.dim);
        if let Some(i) = self
            .attractors
            .iter()
            .position(|a| self.same(a, &candidate))
        {
            return i;
        }
        self.attractors.push(candidate);
        self.attractors.len() - 1
    }

    fn same(&self, a: &Attractor, b: &Attractor) -> bool {
        let n = self.dim;
        match (a.has_points(), b.has_points()) {
            (false, false) => a.regime == b.regime,
            (true, true) if a.regime == Regime::Periodic && b.regime == Regime::Periodic => {
                a.period == b.period
                    && max_point_distance(&a.points, &b.points, n)
                        <= self.settings.periodic_tolerance
            }
            (true, true) if a.aperiodic() && b.aperiodic() => {
                cloud_distance(&a.points, &b.points, n)
                    <= self.settings.cloud_tolerance * a.size.max(b.size)
            }
            _ => false,
        }
    }
}

impl Attractor {
    /// The attractor a full analysis saw, as a catalogue entry.
    fn of(report: &PointReport, start: usize, dim: usize) -> Attractor {
        let rows = report.poincare.len() / dim.max(1);
        let points: Vec<f64> = match (report.regime, report.period) {
            (Regime::Periodic, Some(p)) if rows > 0 => {
                // The last p recorded points: the settled end of the record.
                let p = (p as usize).min(rows);
                report.poincare[(rows - p) * dim..rows * dim].to_vec()
            }
            (Regime::QuasiPeriodic | Regime::Chaotic, _) if rows > 0 => report.poincare.clone(),
            _ => Vec::new(),
        };
        let regime = if points.is_empty() && report.regime == Regime::Periodic {
            Regime::Unconverged
        } else {
            report.regime
        };
        let size = rms_radius(&points, dim);
        Attractor {
            regime,
            period: if regime == Regime::Periodic {
                report.period
            } else {
                None
            },
            lyapunov_max: report.lyapunov_max,
            lyapunov_per_period: report.lyapunov_max * report.section_period,
            floquet_max: report.floquet_max,
            contact: report.contact.map(|c| c.label),
            xn_min: report.xn_min,
            xn_max: report.xn_max,
            points,
            size,
            first_start: start,
        }
    }
}

/// The relative max-norm distance with floor 1 that the orbit checks use.
fn relative(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().chain(b).fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// The largest distance (relative max norm) from a point of either set to the nearest point of
/// the other: the Hausdorff distance, used for orbits, whose few points all must agree.
pub fn max_point_distance(a: &[f64], b: &[f64], dim: usize) -> f64 {
    let one_way = |a: &[f64], b: &[f64]| {
        a.chunks_exact(dim)
            .map(|p| {
                b.chunks_exact(dim)
                    .map(|q| relative(p, q))
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0f64, f64::max)
    };
    one_way(a, b).max(one_way(b, a))
}

fn euclid2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Distance (Euclidean) from `p` to the nearest point of `cloud`.
pub fn nearest(p: &[f64], cloud: &[f64], dim: usize) -> f64 {
    cloud
        .chunks_exact(dim)
        .map(|q| euclid2(p, q))
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

/// The modified Hausdorff distance between two point clouds (Dubuisson & Jain, "A modified
/// Hausdorff distance for object matching", ICPR 1994): the larger of the mean distance from a
/// point of one to the nearest point of the other, taken both ways. Unlike the Hausdorff
/// distance, one stray point of a finite sample does not dominate it.
pub fn cloud_distance(a: &[f64], b: &[f64], dim: usize) -> f64 {
    let mean = |a: &[f64], b: &[f64]| {
        let n = a.len() / dim;
        a.chunks_exact(dim).map(|p| nearest(p, b, dim)).sum::<f64>() / n.max(1) as f64
    };
    if a.is_empty() || b.is_empty() {
        return f64::INFINITY;
    }
    mean(a, b).max(mean(b, a))
}

/// RMS distance of the points from their centroid.
pub fn rms_radius(points: &[f64], dim: usize) -> f64 {
    rms_radius_with(points, dim, &mut vec![0.0; dim])
}

/// [`rms_radius`] with the centroid's scratch given (`dim` long).
fn rms_radius_with(points: &[f64], dim: usize, c: &mut [f64]) -> f64 {
    let n = points.len() / dim.max(1);
    if n == 0 {
        return 0.0;
    }
    c.fill(0.0);
    for p in points.chunks_exact(dim) {
        for (ci, v) in c.iter_mut().zip(p) {
            *ci += v;
        }
    }
    c.iter_mut().for_each(|v| *v /= n as f64);
    (points.chunks_exact(dim).map(|p| euclid2(p, c)).sum::<f64>() / n as f64).sqrt()
}

/// Whether the ring of section points (`dim` each, the newest at `newest`) nearly repeats
/// after some lag `q ≤ len/2`: every pair `q` apart closer than `tol`. A slowly settling
/// long-period orbit inside a chaotic attractor's footprint passes the cloud test but not this.
fn near_periodic(ring: &[f64], dim: usize, newest: usize, tol: f64) -> bool {
    let w = ring.len() / dim;
    let at = |age: usize| {
        let i = (newest + w - age) % w;
        &ring[i * dim..(i + 1) * dim]
    };
    let tol2 = tol * tol;
    (1..=w / 2).any(|q| (0..w - q).all(|age| euclid2(at(age), at(age + q)) <= tol2))
}

/// A basin fraction `k / n` with its binomial standard error `√(f(1 − f)/n)`.
pub fn fraction(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let f = k as f64 / n as f64;
    (f, (f * (1.0 - f) / n as f64).sqrt())
}

/// Where the labeller put a start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Placed {
    /// On the catalogue's attractor of this id.
    On(usize),
    /// Not within the budget (or the integration stopped): the full analysis decides.
    Undecided,
}

/// What the labeller did with one start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    pub placed: Placed,
    /// Forcing periods integrated.
    pub periods: u32,
    pub stats: Stats,
}

/// The placement decision for one start, fed its section points one period after another: the
/// one rule both the scalar [`Labeller`] and the batched [`LaneLabeller`] apply.
#[derive(Debug, Clone)]
struct Tracker {
    dim: usize,
    /// Section points seen since [`Tracker::begin`].
    k: u32,
    /// Per aperiodic attractor: the window's distances to its cloud, a ring.
    window: Vec<f64>,
    /// The window's section points, a ring (`cloud_window` × dim).
    recent: Vec<f64>,
    hits: Vec<u32>,
    centroid: Vec<f64>,
}

impl Tracker {
    fn new(settings: &AttractorSettings, dim: usize) -> Tracker {
        Tracker {
            dim,
            k: 0,
            window: Vec::new(),
            recent: vec![0.0; settings.cloud_window * dim],
            hits: Vec::new(),
            centroid: vec![0.0; dim],
        }
    }

    /// Forget the last start; size for `catalogue`.
    fn begin(&mut self, settings: &AttractorSettings, catalogue: &Catalogue) {
        let n = catalogue.len();
        self.k = 0;
        self.window.clear();
        self.window.resize(n * settings.cloud_window, 0.0);
        self.hits.clear();
        self.hits.resize(n, 0);
    }

    /// The next section point: `Some(id)` once it places the start on attractor `id`.
    fn observe(
        &mut self,
        settings: &AttractorSettings,
        catalogue: &Catalogue,
        point: &[f64],
    ) -> Option<usize> {
        let (n, k, w) = (self.dim, self.k, settings.cloud_window);
        self.k += 1;
        let slot = k as usize % w;
        self.recent[slot * n..(slot + 1) * n].copy_from_slice(point);
        let filled = (k as usize + 1).min(w);
        for (i, a) in catalogue.attractors().iter().enumerate() {
            if !a.has_points() {
                continue;
            }
            if a.regime == Regime::Periodic {
                let near = a
                    .points
                    .chunks_exact(n)
                    .any(|q| relative(point, q) <= settings.hit_tolerance);
                self.hits[i] = if near { self.hits[i] + 1 } else { 0 };
                if self.hits[i] >= settings.periodic_hits {
                    return Some(i);
                }
            } else {
                self.window[i * w + slot] = nearest(point, &a.points, n);
                if filled == w {
                    let mean = self.window[i * w..(i + 1) * w].iter().sum::<f64>() / w as f64;
                    // The counters first: the spread and the repeat test cost a pass over the
                    // window, and are needed only every 8th period past `cloud_after`.
                    if k >= settings.cloud_after
                        && k % 8 == 0
                        && mean <= settings.cloud_tolerance * a.size
                        && rms_radius_with(&self.recent, n, &mut self.centroid) >= 0.5 * a.size
                        && !near_periodic(&self.recent, n, slot, 0.05 * a.size)
                    {
                        return Some(i);
                    }
                }
            }
        }
        None
    }
}

/// Places starts on a catalogue's attractors with early termination; owns its stepper and
/// window, sized once (build one per worker).
pub struct Labeller {
    settings: AttractorSettings,
    dim: usize,
    stepper: AnyStepper,
    point: Vec<f64>,
    tracker: Tracker,
}

impl Labeller {
    pub fn new(
        settings: &AttractorSettings,
        integration: &Settings,
        dim: usize,
        n_events: usize,
    ) -> Labeller {
        Labeller {
            settings: *settings,
            dim,
            stepper: AnyStepper::new(integration, dim, n_events),
            point: Vec::with_capacity(dim),
            tracker: Tracker::new(settings, dim),
        }
    }

    /// [`Labeller::place`] on any built family model, compiled once in this crate.
    #[inline(never)]
    pub fn place_built(&mut self, catalogue: &Catalogue, model: &Built, y0: &[f64]) -> Placement {
        match model {
            Built::Bevel(g) => self.place_bevel(catalogue, g, y0),
            Built::Dyn(m) => self.place(catalogue, m.as_ref(), y0),
        }
    }

    #[inline(never)]
    fn place_bevel(
        &mut self,
        catalogue: &Catalogue,
        model: &crate::model::bevel::BevelGear,
        y0: &[f64],
    ) -> Placement {
        self.place(catalogue, model, y0)
    }

    /// Integrate from `y0` one forcing period at a time until the section point has entered one
    /// of `catalogue`'s attractors (see the module's rules) or the budget is spent.
    pub fn place<M: Model + ?Sized>(
        &mut self,
        catalogue: &Catalogue,
        model: &M,
        y0: &[f64],
    ) -> Placement {
        let n = self.dim;
        let undecided = |periods, stats| Placement {
            placed: Placed::Undecided,
            periods,
            stats,
        };
        let (Some(period), true) = (model.forcing_period(), model.dim() == n && y0.len() == n)
        else {
            return undecided(0, Stats::default());
        };
        let Ok(mut strobe) = Strobe::new(0.0, period) else {
            return undecided(0, Stats::default());
        };
        self.tracker.begin(&self.settings, catalogue);
        self.stepper.reset(0.0, y0);
        for k in 0..self.settings.max_periods {
            self.point.clear();
            let stop = strobe.run(&mut self.stepper, model, 1, &mut self.point, None);
            if stop != StopReason::Reached || self.point.iter().any(|v| !v.is_finite()) {
                return undecided(k + 1, self.stepper.stats());
            }
            if let Some(i) = self.tracker.observe(&self.settings, catalogue, &self.point) {
                return Placement {
                    placed: Placed::On(i),
                    periods: k + 1,
                    stats: self.stepper.stats(),
                };
            }
        }
        undecided(self.settings.max_periods, self.stepper.stats())
    }
}

/// The [`Labeller`] for the bevel pair with polynomial backlash, [`crate::batch::LANES`] starts
/// at once, one per SIMD lane of [`Dop853Lanes`]: each lane follows the scalar DOP853's steps bit
/// for bit and goes through the same [`Tracker`], so its placements equal the scalar ones
/// exactly; a lane whose start is placed takes the next start at once.
pub struct LaneLabeller {
    settings: AttractorSettings,
    /// The one operating point, in every lane; its strobe.
    lanes: BevelLanes<{ crate::batch::LANES }>,
    strobe: Strobe,
    stepper: Dop853Lanes<{ crate::batch::LANES }>,
    trackers: Vec<Tracker>,
    point: Vec<f64>,
}

impl LaneLabeller {
    /// A labeller for starts of `model`; `None` when they cannot be batched: an integration
    /// other than DOP853 (the lanes are DOP853 only) or the dead-zone backlash.
    pub fn new(
        settings: &AttractorSettings,
        integration: &Settings,
        model: &crate::model::bevel::BevelGear,
    ) -> Option<LaneLabeller> {
        if integration.method != crate::integrate::Method::Dop853 {
            return None;
        }
        let lanes = BevelLanes::new(model, false).ok()?;
        let strobe = Strobe::new(0.0, model.forcing_period()?).ok()?;
        let dim = crate::model::bevel::DIM;
        Some(LaneLabeller {
            settings: *settings,
            lanes,
            strobe,
            stepper: Dop853Lanes::new(integration, dim),
            trackers: (0..crate::batch::LANES)
                .map(|_| Tracker::new(settings, dim))
                .collect(),
            point: vec![0.0; dim],
        })
    }

    /// Place each of `starts` (in order) on `catalogue`'s attractors, as [`Labeller::place`]
    /// would for the model this labeller was built for.
    pub fn place_all(&mut self, catalogue: &Catalogue, starts: &[&[f64]]) -> Vec<Placement> {
        const L: usize = crate::batch::LANES;
        let strobe = self.strobe.clone();
        let n = crate::model::bevel::DIM;
        let mut out = vec![
            Placement {
                placed: Placed::Undecided,
                periods: 0,
                stats: Stats::default(),
            };
            starts.len()
        ];
        let mut slot: [Option<usize>; L] = [None; L];
        let mut next = 0usize;
        let load = |this: &mut Self, l: usize, j: usize| {
            this.stepper.reset_lane(l, 0.0, starts[j], n);
            this.trackers[l].begin(&this.settings, catalogue);
            this.stepper.set_target(l, strobe.section_time(1));
        };
        for (l, s) in slot.iter_mut().enumerate() {
            if next < starts.len() {
                load(self, l, next);
                *s = Some(next);
                next += 1;
            }
        }
        while slot.iter().any(Option::is_some) {
            let stops = self.stepper.run(&self.lanes, &mut |_, _| {});
            for l in 0..L {
                let (Some(reason), Some(j)) = (stops[l], slot[l]) else {
                    continue;
                };
                let k = self.trackers[l].k;
                let mut done = None;
                if reason != StopReason::Reached {
                    done = Some(Placed::Undecided);
                } else {
                    self.stepper.y_into(l, &mut self.point);
                    if self.point.iter().any(|v| !v.is_finite()) {
                        done = Some(Placed::Undecided);
                    } else if let Some(i) =
                        self.trackers[l].observe(&self.settings, catalogue, &self.point)
                    {
                        done = Some(Placed::On(i));
                    } else if k + 1 >= self.settings.max_periods {
                        done = Some(Placed::Undecided);
                    }
                }
                match done {
                    None => self
                        .stepper
                        .set_target(l, strobe.section_time(k as i64 + 2)),
                    Some(placed) => {
                        out[j] = Placement {
                            placed,
                            periods: k + 1,
                            stats: self.stepper.stats(l),
                        };
                        slot[l] = None;
                        if next < starts.len() {
                            load(self, l, next);
                            slot[l] = Some(next);
                            next += 1;
                        }
                    }
                }
            }
        }
        out
    }
}

/// A start's periodic orbit refined by shooting from its final state, so that the catalogue
/// compares orbits, not records:
/// - a periodic report whose refined orbit converges, is stable and lies within
///   [`crate::orbit::VERIFY_DISTANCE`] of the record keeps its label, its points become the
///   orbit's (accurate to the shooting residual instead of the record's settling);
/// - a start the analysis left unconverged although its record repeats after `period` samples
///   (a slowly settling long orbit) becomes that periodic orbit when shooting converges to a
///   stable one, with a note saying so.
///
/// Other reports, and those whose shooting fails, are left as they are.
pub fn settle_by_shooting<M: Model + ?Sized>(
    shooting: &mut crate::orbit::Shooting,
    model: &M,
    report: &mut PointReport,
) {
    let (Regime::Unconverged | Regime::Periodic, Some(p)) = (report.regime, report.period) else {
        return;
    };
    if report.final_state.len() != report.dim || p as usize > crate::orbit::MAX_PERIOD {
        return;
    }
    let Ok(orbit) = shooting.refine(model, 0.0, &report.final_state, p as usize) else {
        return;
    };
    if !(orbit.converged() && orbit.stable()) {
        return;
    }
    let n = report.dim;
    if report.regime == Regime::Periodic
        && relative(orbit.point(0), &report.final_state) > crate::orbit::VERIFY_DISTANCE
    {
        // Another orbit than the one recorded: leave the record (the orbit check notes it).
        return;
    }
    report.poincare = (0..p as usize)
        .flat_map(|k| orbit.point(k)[..n].to_vec())
        .collect();
    report.floquet_max = Some(orbit.max_multiplier());
    report.orbit_residual = Some(orbit.residual);
    if report.regime == Regime::Periodic {
        return;
    }
    report.regime = Regime::Periodic;
    let note = format!(
        "settled by shooting: a stable period-{p} orbit (max |μ| = {:.4}) the transient had not \
         reached within its budget",
        orbit.max_multiplier()
    );
    report.note = Some(match report.note.take() {
        Some(n) => format!("{n}; {note}"),
        None => note,
    });
}

/// [`settle_by_shooting`] on any built family model, compiled once here.
#[inline(never)]
pub fn settle_by_shooting_built(
    shooting: &mut crate::orbit::Shooting,
    model: &Built,
    report: &mut PointReport,
) {
    match model {
        Built::Bevel(g) => settle_bevel(shooting, g, report),
        Built::Dyn(m) => settle_by_shooting(shooting, m.as_ref(), report),
    }
}

#[inline(never)]
fn settle_bevel(
    shooting: &mut crate::orbit::Shooting,
    model: &crate::model::bevel::BevelGear,
    report: &mut PointReport,
) {
    settle_by_shooting(shooting, model, report)
}

/// How a start got its attractor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Via {
    /// The full analysis ([`crate::classify::Analyzer`]), then [`Catalogue::identify`].
    Analysis,
    /// The [`Labeller`], stopped early on a known attractor.
    Placed,
}

impl Via {
    pub fn as_str(self) -> &'static str {
        match self {
            Via::Analysis => "analysis",
            Via::Placed => "placed",
        }
    }
}

/// One start's outcome in a [`survey`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    pub attractor: usize,
    pub via: Via,
    /// Forcing periods the labeller integrated (0 for a start analysed straight away).
    pub periods: u32,
}

/// Who does the integrations of a [`survey`]: the caller decides how (one thread, or a pool with
/// scratch per worker). Both return one result per id, in the order given.
pub trait Workers {
    /// The full analysis of each start.
    fn analyze(&self, ids: &[usize]) -> Vec<PointReport>;
    /// The labeller's placement of each start on `catalogue`'s attractors.
    fn place(&self, catalogue: &Catalogue, ids: &[usize]) -> Vec<Placement>;
}

/// How many starts a [`survey`] analyses in full per round before placing the rest.
pub const DISCOVER: usize = 16;

/// `k` ids spread evenly over `ids` (all of them when `k ≥ ids.len()`).
fn spread(ids: &[usize], k: usize) -> Vec<usize> {
    if ids.len() <= k {
        return ids.to_vec();
    }
    (0..k).map(|i| ids[i * ids.len() / k]).collect()
}

/// The attractors reached from starts `0..n` and which start reached which.
///
/// 1. `DISCOVER` starts spread over the list are analysed in full and catalogued, in id order.
/// 2. Every other start is placed by the labeller on the catalogue.
/// 3. Of the starts it could not place, `DISCOVER` more are analysed; if that found a new
///    attractor the rest are placed again, otherwise (or after 4 rounds) the rest are
///    analysed in full.
///
/// Each phase sees a catalogue fixed before it starts, and attractors are added in id order, so
/// the result depends only on the starts, never on how `workers` schedule them.
pub fn survey<W: Workers>(
    settings: AttractorSettings,
    dim: usize,
    n: usize,
    workers: &W,
) -> (Catalogue, Vec<Outcome>) {
    survey_from(Catalogue::new(settings, dim), n, workers)
}

/// [`survey`] from a catalogue that already holds some attractors (the design attractor of a
/// disturbance survey is attractor 0).
pub fn survey_from<W: Workers>(
    mut catalogue: Catalogue,
    n: usize,
    workers: &W,
) -> (Catalogue, Vec<Outcome>) {
    let mut out: Vec<Option<Outcome>> = vec![None; n];
    let all: Vec<usize> = (0..n).collect();
    let analyse = |ids: &[usize], catalogue: &mut Catalogue, out: &mut Vec<Option<Outcome>>| {
        let before = catalogue.len();
        for (&i, r) in ids.iter().zip(workers.analyze(ids)) {
            let periods = out[i].map_or(0, |o: Outcome| o.periods);
            out[i] = Some(Outcome {
                attractor: catalogue.identify(&r, i),
                via: Via::Analysis,
                periods,
            });
        }
        catalogue.len() > before
    };
    let first = spread(&all, DISCOVER);
    analyse(&first, &mut catalogue, &mut out);
    let mut open: Vec<usize> = all.iter().copied().filter(|&i| out[i].is_none()).collect();
    for round in 0.. {
        if open.is_empty() {
            break;
        }
        let placements = workers.place(&catalogue, &open);
        let mut undecided = Vec::new();
        for (&i, p) in open.iter().zip(placements) {
            match p.placed {
                Placed::On(a) => {
                    out[i] = Some(Outcome {
                        attractor: a,
                        via: Via::Placed,
                        periods: p.periods,
                    })
                }
                Placed::Undecided => {
                    out[i] = Some(Outcome {
                        attractor: usize::MAX,
                        via: Via::Analysis,
                        periods: p.periods,
                    });
                    undecided.push(i);
                }
            }
        }
        if undecided.is_empty() {
            break;
        }
        let sample = spread(&undecided, DISCOVER);
        let new = analyse(&sample, &mut catalogue, &mut out);
        let rest: Vec<usize> = undecided
            .into_iter()
            .filter(|i| !sample.contains(i))
            .collect();
        if !new || round >= 3 {
            analyse(&rest, &mut catalogue, &mut out);
            break;
        }
        open = rest;
    }
    let out = out
        .into_iter()
        .map(|o| o.expect("every start is placed or analysed"))
        .collect();
    (catalogue, out)
}

/// Starts per attractor and the basin fractions with their standard errors, by attractor id.
pub fn fractions(outcomes: &[Outcome], n_attractors: usize) -> Vec<(usize, f64, f64)> {
    let mut count = vec![0usize; n_attractors];
    for o in outcomes {
        count[o.attractor] += 1;
    }
    count
        .into_iter()
        .map(|k| {
            let (f, e) = fraction(k, outcomes.len());
            (k, f, e)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::SplitMix64;

    /// The modified Hausdorff distance against a naive double loop on seeded random clouds,
    /// and on clouds whose distance is known by hand.
    #[test]
    fn cloud_distance_matches_a_naive_reference() {
        // Hand cases: one point each; a cloud and its shifted copy (shift below the spacing).
        assert_eq!(cloud_distance(&[0.0, 0.0], &[3.0, 4.0], 2), 5.0);
        let a = [0.0, 1.0, 2.0];
        let b = [0.1, 1.1, 2.1];
        assert!((cloud_distance(&a, &b, 1) - 0.1).abs() < 1e-15);
        // One stray point moves the mean, not the whole distance as it would the Hausdorff one.
        let c = [0.0, 1.0, 2.0, 12.0];
        assert!((cloud_distance(&a, &c, 1) - 10.0 / 4.0).abs() < 1e-12);
        assert_eq!(cloud_distance(&a, &[], 1), f64::INFINITY);
        let mut r = SplitMix64::new(99);
        for _ in 0..20 {
            let dim = 1 + (r.next_u64() % 4) as usize;
            let (na, nb) = (
                1 + (r.next_u64() % 30) as usize,
                1 + (r.next_u64() % 30) as usize,
            );
            let a: Vec<f64> = (0..na * dim).map(|_| r.symmetric()).collect();
            let b: Vec<f64> = (0..nb * dim).map(|_| r.symmetric() + 0.3).collect();
            let d = |p: &[f64], q: &[f64]| {
                p.iter()
                    .zip(q)
                    .map(|(x, y)| (x - y) * (x - y))
                    .sum::<f64>()
                    .sqrt()
            };
            let one_way = |a: &[f64], b: &[f64]| {
                let mut total = 0.0;
                for p in a.chunks(dim) {
                    let mut best = f64::INFINITY;
                    for q in b.chunks(dim) {
                        best = best.min(d(p, q));
                    }
                    total += best;
                }
                total / (a.len() / dim) as f64
            };
            let want = one_way(&a, &b).max(one_way(&b, &a));
            assert!((cloud_distance(&a, &b, dim) - want).abs() <= 1e-12 * want.max(1.0));
        }
    }

    #[test]
    fn radius_fraction_and_repeats() {
        // Four corners of the unit square about its centre: radius √0.5.
        let sq = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0];
        assert!((rms_radius(&sq, 2) - 0.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(fraction(25, 100), (0.25, (0.25f64 * 0.75 / 100.0).sqrt()));
        assert!(fraction(0, 0).0.is_nan());
        // A ring that repeats every 3 samples, and one that does not.
        let ring: Vec<f64> = (0..12).map(|k| [0.0, 1.0, 5.0][k % 3]).collect();
        assert!(near_periodic(&ring, 1, 11, 1e-12));
        let mut r = SplitMix64::new(3);
        let noise: Vec<f64> = (0..12).map(|_| r.symmetric()).collect();
        assert!(!near_periodic(&noise, 1, 11, 1e-3));
    }
}
