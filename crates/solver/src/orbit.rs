//! Periodic orbits of periodically forced models: shooting, the monodromy matrix and its Floquet
//! multipliers.
//!
//! A period-`p` orbit is a zero of `P^p(y) − y`, where `P` is the stroboscopic map over one
//! forcing period `T` ([`Model::forcing_period`]). [`Shooting::refine`] finds it by Newton's
//! method on `p` segments of one period each (multiple shooting: unknowns `y_0 … y_{p−1}`,
//! equations `P(y_k) − y_{k+1 mod p} = 0`), so that an unstable orbit or a long period does not
//! make one segment's Jacobian overflow. Each segment's Jacobian `DP(y_k)` comes from the
//! variational equation, integrated with the state (all `dim` tangent directions), with the
//! model's switching events located as in every other integration. The monodromy matrix of the
//! orbit is `DP(y_{p−1}) ⋯ DP(y_0)`; its eigenvalues are the Floquet multipliers.
//!
//! No saltation matrix is applied at the events: the gear models' mesh force is continuous
//! across the backlash kinks (only its derivative jumps), and for a continuous field the
//! saltation matrix is the identity. The tests check the monodromy against central differences
//! of the map on orbits that cross the kinks.
//!
//! Newton is damped by backtracking on the residual's norm, and converges when the residual
//! `max_k |P(y_k) − y_{k+1}|∞ / max(1, max_k |y_k|∞)` is at most
//! [`OrbitSettings::tolerance`]; the map is integrated at the tighter
//! [`OrbitSettings::integrator`] tolerances, so that the residual measures the orbit and not
//! the integration error. A run that does not converge returns an [`Orbit`] with
//! `converged = false` and a [`OrbitStatus`] saying why, never a panic.

use faer::Mat;

use crate::integrate::events::golden_max;
use crate::integrate::{AnyStepper, Method, Settings, Stats, Stepper, StopReason};
use crate::lyapunov::{Variational, MAX_DIM};
use crate::model::bevel::BevelGear;
use crate::model::family::Built;
use crate::model::Model;

/// Largest number of forcing periods [`Shooting::refine`] takes (its Newton system has
/// `dim · period` unknowns).
pub const MAX_PERIOD: usize = 256;

/// Errors that make shooting impossible before it starts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OrbitError {
    #[error("state dimension {0} is not supported (1..={MAX_DIM})")]
    Dimension(usize),
    #[error("period {0} is not supported: it must be in 1..={MAX_PERIOD} forcing periods")]
    Period(usize),
    #[error("the model has no forcing period: shooting needs a periodically forced model")]
    Unforced,
    #[error("model has dimension {model} and {model_events} events, shooting was set up for {dim} and {events}")]
    ModelMismatch {
        model: usize,
        model_events: usize,
        dim: usize,
        events: usize,
    },
    #[error("the guess has {got} components, expected {expected}")]
    StateLength { expected: usize, got: usize },
    #[error("invalid settings: {0}")]
    Settings(&'static str),
    #[error("{0}")]
    Integration(String),
}

/// How to shoot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitSettings {
    /// The integrator of the map and its variational equation (DOP853 at 1e-12 by default:
    /// the map's error must stay below the residual asked for).
    pub integrator: Settings,
    /// Newton iterations at most.
    pub max_iterations: usize,
    /// Converged when the relative residual is at most this.
    pub tolerance: f64,
    /// A state component beyond this magnitude ends the run as diverged.
    pub state_bound: f64,
}

impl Default for OrbitSettings {
    fn default() -> Self {
        OrbitSettings {
            integrator: Settings {
                method: Method::Dop853,
                rtol: 1e-12,
                atol: 1e-12,
                grazing_events: true,
                ..Settings::default()
            },
            max_iterations: 40,
            tolerance: 1e-10,
            state_bound: 1e6,
        }
    }
}

/// How a refinement ended.
#[derive(Debug, Clone, PartialEq)]
pub enum OrbitStatus {
    /// The residual reached the tolerance.
    Converged,
    /// The iteration budget ran out; the residual is the last one.
    MaxIterations,
    /// No step along the Newton direction reduced the residual (a guess too far from any
    /// orbit, or the integration's own noise reached before the tolerance).
    Stalled,
    /// The Newton matrix is singular (a multiplier at exactly 1, or a degenerate guess).
    Singular,
    /// The integration of a segment failed (a step budget, a blow-up, a non-finite state).
    Integration(String),
}

impl OrbitStatus {
    /// A short name: `converged`, `max-iterations`, `stalled`, `singular`, `integration`.
    pub fn name(&self) -> &'static str {
        match self {
            OrbitStatus::Converged => "converged",
            OrbitStatus::MaxIterations => "max-iterations",
            OrbitStatus::Stalled => "stalled",
            OrbitStatus::Singular => "singular",
            OrbitStatus::Integration(_) => "integration",
        }
    }
}

/// How a periodic orbit loses (or has lost) stability: the kind of its largest multiplier,
/// where that lies outside the unit circle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Instability {
    /// A real multiplier beyond +1 (the orbit is past a fold of cycles, or on its unstable
    /// side).
    Fold,
    /// A real multiplier beyond −1 (past a period doubling).
    PeriodDoubling,
    /// A complex pair outside the unit circle (past a Neimark–Sacker bifurcation).
    NeimarkSacker,
}

impl Instability {
    /// `fold`, `period-doubling` or `neimark-sacker`.
    pub fn name(self) -> &'static str {
        match self {
            Instability::Fold => "fold",
            Instability::PeriodDoubling => "period-doubling",
            Instability::NeimarkSacker => "neimark-sacker",
        }
    }
}

/// A refined periodic orbit (or the last iterate of a refinement that did not converge).
#[derive(Debug, Clone, PartialEq)]
pub struct Orbit {
    /// Dimension of the state.
    pub dim: usize,
    /// Period in forcing periods.
    pub period: usize,
    /// Start time of the first segment: the orbit's points lie at `t0 + kT`.
    pub t0: f64,
    /// The forcing period `T`.
    pub forcing_period: f64,
    /// `period · dim` values: the states at `t0 + kT`, `k = 0 … period − 1`.
    pub points: Vec<f64>,
    /// Relative residual of the last iterate (see the module's documentation).
    pub residual: f64,
    /// Newton iterations taken.
    pub iterations: usize,
    pub status: OrbitStatus,
    /// The monodromy matrix over the whole orbit, row-major `dim × dim` (of the last iterate).
    pub monodromy: Vec<f64>,
    /// The Floquet multipliers `(re, im)`, by decreasing modulus (empty when the eigenvalue
    /// computation failed).
    pub multipliers: Vec<(f64, f64)>,
    /// Integration counters over the whole refinement.
    pub stats: Stats,
}

impl Orbit {
    pub fn converged(&self) -> bool {
        self.status == OrbitStatus::Converged
    }

    /// The state at `t0 + kT`.
    pub fn point(&self, k: usize) -> &[f64] {
        &self.points[k * self.dim..(k + 1) * self.dim]
    }

    /// The largest multiplier modulus (NaN when there are none).
    pub fn max_multiplier(&self) -> f64 {
        self.multipliers
            .first()
            .map_or(f64::NAN, |&(re, im)| re.hypot(im))
    }

    /// Stable: converged, with every multiplier strictly inside the unit circle.
    pub fn stable(&self) -> bool {
        self.converged() && self.max_multiplier() < 1.0
    }

    /// The kind of the largest multiplier when it lies outside the unit circle.
    pub fn instability(&self) -> Option<Instability> {
        let &(re, im) = self.multipliers.first()?;
        if re.hypot(im) <= 1.0 {
            return None;
        }
        Some(multiplier_kind(re, im))
    }
}

/// Which way a multiplier `re + i·im` leaves (or would leave) the unit circle: through +1,
/// through −1, or as a complex pair. A multiplier counts as real when its imaginary part is
/// below 1e-8 of its modulus: eigenvalue solvers return a real pair as a complex one with a
/// tiny imaginary part.
pub fn multiplier_kind(re: f64, im: f64) -> Instability {
    if im.abs() > 1e-8 * re.hypot(im) {
        Instability::NeimarkSacker
    } else if re > 0.0 {
        Instability::Fold
    } else {
        Instability::PeriodDoubling
    }
}

/// The eigenvalues of a row-major `n × n` matrix `(re, im)`, by decreasing modulus (ties by
/// decreasing real part, then imaginary part, so the order is deterministic). `None` when the
/// eigenvalue iteration did not converge or the matrix is not finite.
pub fn floquet_multipliers(m: &[f64], n: usize) -> Option<Vec<(f64, f64)>> {
    assert_eq!(m.len(), n * n, "a {n} × {n} matrix");
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let a = Mat::<f64>::from_fn(n, n, |i, j| m[i * n + j]);
    let values = a.eigenvalues().ok()?;
    let mut mu: Vec<(f64, f64)> = values.iter().map(|z| (z.re, z.im)).collect();
    mu.sort_by(|a, b| {
        let (ma, mb) = (a.0.hypot(a.1), b.0.hypot(b.1));
        mb.total_cmp(&ma)
            .then(b.0.total_cmp(&a.0))
            .then(b.1.total_cmp(&a.1))
    });
    Some(mu)
}

/// Shooting with all its scratch: build once for a model shape, refine many orbits.
pub struct Shooting {
    settings: OrbitSettings,
    n: usize,
    n_events: usize,
    /// The state and its `n` tangent vectors (`n(1 + n)` components).
    variational: AnyStepper,
    start: Vec<f64>,
    stats: Stats,
    /// Dense-output scratch (the state and its tangents) for [`Shooting::track`].
    dense: Vec<f64>,
    /// Component whose range over the segments is tracked, if any, and its range so far.
    track: Option<usize>,
    range: (f64, f64),
}

impl std::fmt::Debug for Shooting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shooting")
            .field("settings", &self.settings)
            .field("dim", &self.n)
            .field("n_events", &self.n_events)
            .finish()
    }
}

/// Why one segment's integration failed.
pub(crate) struct SegmentFailure(pub(crate) String);

impl Shooting {
    /// Scratch for models of dimension `dim` with `n_events` switching surfaces.
    pub fn new(settings: &OrbitSettings, dim: usize, n_events: usize) -> Result<Self, OrbitError> {
        if dim == 0 || dim > MAX_DIM {
            return Err(OrbitError::Dimension(dim));
        }
        if !(settings.tolerance.is_finite() && settings.tolerance > 0.0) {
            return Err(OrbitError::Settings(
                "tolerance must be positive and finite",
            ));
        }
        if settings.max_iterations == 0 {
            return Err(OrbitError::Settings("max_iterations must be positive"));
        }
        if settings.state_bound.is_nan() || settings.state_bound <= 0.0 {
            return Err(OrbitError::Settings("state_bound must be positive"));
        }
        let vdim = dim * (1 + dim);
        Ok(Shooting {
            settings: *settings,
            n: dim,
            n_events,
            variational: AnyStepper::new(&settings.integrator, vdim, n_events),
            start: vec![0.0; vdim],
            stats: Stats::default(),
            dense: vec![0.0; vdim],
            track: None,
            range: (f64::INFINITY, f64::NEG_INFINITY),
        })
    }

    /// The settings this was built with.
    pub fn settings(&self) -> &OrbitSettings {
        &self.settings
    }

    fn check<M: Model + ?Sized>(&self, model: &M, y: &[f64]) -> Result<f64, OrbitError> {
        if model.dim() != self.n || model.n_events() != self.n_events {
            return Err(OrbitError::ModelMismatch {
                model: model.dim(),
                model_events: model.n_events(),
                dim: self.n,
                events: self.n_events,
            });
        }
        if y.len() != self.n {
            return Err(OrbitError::StateLength {
                expected: self.n,
                got: y.len(),
            });
        }
        let period = match model.forcing_period() {
            Some(t) if t.is_finite() && t > 0.0 => t,
            _ => return Err(OrbitError::Unforced),
        };
        // A model without an analytic Jacobian gets central differences in the variational
        // equation (see `Variational`).
        Ok(period)
    }

    /// Track the range (min, max) of state component `component` over every segment integrated
    /// from now on (`None`: stop tracking), as [`Shooting::range`] reports it: the orbit's
    /// extremes of the mesh displacement, whose crossings of ±b are grazing bifurcations.
    pub fn track(&mut self, component: Option<usize>) {
        self.track = component.filter(|&c| c < self.n);
        self.clear_range();
    }

    /// The integration counters gathered since the last call (or the last refinement).
    pub(crate) fn take_stats(&mut self) -> Stats {
        std::mem::take(&mut self.stats)
    }

    /// Forget the tracked range.
    pub fn clear_range(&mut self) {
        self.range = (f64::INFINITY, f64::NEG_INFINITY);
    }

    /// The tracked component's (min, max) over the segments since the last
    /// [`Shooting::clear_range`], located to the dense output's accuracy.
    pub fn range(&self) -> (f64, f64) {
        self.range
    }

    /// One forcing period of the map from `(t0, y)` with its Jacobian: `P(y)` into `out` and
    /// `DP(y)` into `jac` (row-major `n × n`).
    pub(crate) fn segment<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t0: f64,
        period: f64,
        y: &[f64],
        out: &mut [f64],
        jac: &mut [f64],
    ) -> Result<(), SegmentFailure> {
        let n = self.n;
        // The state, then tangent vector j = unit vector e_j (component-contiguous: v_j is
        // start[n(1 + j) .. n(2 + j)]).
        self.start.fill(0.0);
        self.start[..n].copy_from_slice(y);
        for j in 0..n {
            self.start[n * (1 + j) + j] = 1.0;
        }
        self.variational.reset(t0, &self.start);
        let system = Variational::new(model, n, n);
        let reason = match self.track {
            None => self
                .variational
                .advance_to(&system, t0 + period, &mut |_| {}),
            Some(c) => {
                let (range, dense) = (&mut self.range, &mut self.dense);
                range.0 = range.0.min(y[c]);
                range.1 = range.1.max(y[c]);
                self.variational
                    .advance_to(&system, t0 + period, &mut |d| extremes(d, c, dense, range))
            }
        };
        self.stats += self.variational.stats();
        if reason != StopReason::Reached {
            return Err(SegmentFailure(format!(
                "integration stopped at τ = {:.6e}: {reason:?}",
                self.variational.t()
            )));
        }
        let end = self.variational.y();
        let bound = self.settings.state_bound;
        if let Some(v) = end[..n].iter().find(|v| !v.is_finite() || v.abs() > bound) {
            return Err(SegmentFailure(format!(
                "|y| reached {:.3e} > bound {bound:.3e} by τ = {:.6e}",
                v.abs(),
                t0 + period
            )));
        }
        out.copy_from_slice(&end[..n]);
        // Column j of DP is tangent vector j at the end.
        for j in 0..n {
            let v = &end[n * (1 + j)..n * (2 + j)];
            for i in 0..n {
                jac[i * n + j] = v[i];
            }
        }
        Ok(())
    }

    /// `P^periods` from `(t0, y)` and its Jacobian, the monodromy matrix of that stretch
    /// (row-major `n × n`), through the variational equation one forcing period at a time. For
    /// a point on a period-`periods` orbit, its eigenvalues are the orbit's multipliers.
    pub fn monodromy<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t0: f64,
        y: &[f64],
        periods: usize,
    ) -> Result<(Vec<f64>, Vec<f64>), OrbitError> {
        let period = self.check(model, y)?;
        if periods == 0 || periods > MAX_PERIOD {
            return Err(OrbitError::Period(periods));
        }
        let n = self.n;
        let mut state = y.to_vec();
        let mut next = vec![0.0; n];
        let mut jacs = vec![0.0; periods * n * n];
        for seg in jacs.chunks_exact_mut(n * n) {
            self.segment(model, t0, period, &state, &mut next, seg)
                .map_err(|e| OrbitError::Integration(e.0))?;
            std::mem::swap(&mut state, &mut next);
        }
        Ok((state, chain_product(&jacs, n)))
    }

    /// [`Shooting::refine`] on the bevel gear pair, compiled once in this crate (callers in
    /// other crates do not compile the variational step loops again).
    #[inline(never)]
    pub fn refine_bevel(
        &mut self,
        model: &BevelGear,
        t0: f64,
        guess: &[f64],
        period: usize,
    ) -> Result<Orbit, OrbitError> {
        self.refine(model, t0, guess, period)
    }

    /// [`Shooting::refine`] on any built family model.
    #[inline(never)]
    pub fn refine_built(
        &mut self,
        model: &Built,
        t0: f64,
        guess: &[f64],
        period: usize,
    ) -> Result<Orbit, OrbitError> {
        match model {
            Built::Bevel(g) => self.refine_bevel(g, t0, guess, period),
            Built::Dyn(m) => self.refine(m.as_ref(), t0, guess, period),
        }
    }

    /// Refine a period-`period` orbit from `guess`, a state near the orbit at time `t0` (for a
    /// point from a stroboscopic record at `τ_k = τ0 + kT`, pass `τ_k`, or any `t0` congruent
    /// to it modulo `T`). The other `period − 1` points start on the trajectory of `guess`.
    pub fn refine<M: Model + ?Sized>(
        &mut self,
        model: &M,
        t0: f64,
        guess: &[f64],
        period: usize,
    ) -> Result<Orbit, OrbitError> {
        let tf = self.check(model, guess)?;
        if period == 0 || period > MAX_PERIOD {
            return Err(OrbitError::Period(period));
        }
        self.stats = Stats::default();
        let n = self.n;
        let p = period;
        let np = n * p;
        let mut orbit = Orbit {
            dim: n,
            period: p,
            t0,
            forcing_period: tf,
            points: vec![0.0; np],
            residual: f64::INFINITY,
            iterations: 0,
            status: OrbitStatus::MaxIterations,
            monodromy: vec![f64::NAN; n * n],
            multipliers: Vec::new(),
            stats: Stats::default(),
        };

        // The other points on the trajectory of the guess.
        let mut images = vec![0.0; np];
        let mut jacs = vec![0.0; p * n * n];
        orbit.points[..n].copy_from_slice(guess);
        for k in 0..p {
            if let Err(e) = self.segment(
                model,
                t0,
                tf,
                &orbit.points[k * n..(k + 1) * n],
                &mut images[k * n..(k + 1) * n],
                &mut jacs[k * n * n..(k + 1) * n * n],
            ) {
                orbit.status = OrbitStatus::Integration(e.0);
                orbit.stats = self.stats;
                return Ok(orbit);
            }
            if k + 1 < p {
                orbit.points[(k + 1) * n..(k + 2) * n].copy_from_slice(&images[k * n..(k + 1) * n]);
            }
        }
        let mut f = vec![0.0; np];
        let mut res = residual(&orbit.points, &images, n, p, &mut f);

        let mut trial = vec![0.0; np];
        let mut trial_images = vec![0.0; np];
        let mut trial_jacs = vec![0.0; p * n * n];
        let mut trial_f = vec![0.0; np];
        loop {
            orbit.residual = res;
            if res <= self.settings.tolerance {
                orbit.status = OrbitStatus::Converged;
                break;
            }
            if orbit.iterations == self.settings.max_iterations {
                orbit.status = OrbitStatus::MaxIterations;
                break;
            }
            orbit.iterations += 1;
            // Newton: row block k is DP_k Δ_k − Δ_{k+1} = −F_k.
            let Some(delta) = newton_step(&jacs, &f, n, p) else {
                orbit.status = OrbitStatus::Singular;
                break;
            };
            // Backtracking on the residual (max norm, relative): halve until it decreases.
            let mut lambda = 1.0;
            let mut accepted = false;
            let mut failure = None;
            for _ in 0..12 {
                for ((t, y), d) in trial.iter_mut().zip(&orbit.points).zip(&delta) {
                    *t = y + lambda * d;
                }
                let mut ok = true;
                for k in 0..p {
                    if let Err(e) = self.segment(
                        model,
                        t0,
                        tf,
                        &trial[k * n..(k + 1) * n],
                        &mut trial_images[k * n..(k + 1) * n],
                        &mut trial_jacs[k * n * n..(k + 1) * n * n],
                    ) {
                        failure = Some(e.0);
                        ok = false;
                        break;
                    }
                }
                if ok {
                    let r = residual(&trial, &trial_images, n, p, &mut trial_f);
                    if r < res {
                        res = r;
                        accepted = true;
                        break;
                    }
                }
                lambda *= 0.5;
            }
            if !accepted {
                orbit.status = match failure {
                    Some(e) if lambda < 1e-3 => OrbitStatus::Integration(e),
                    _ => OrbitStatus::Stalled,
                };
                break;
            }
            std::mem::swap(&mut orbit.points, &mut trial);
            std::mem::swap(&mut images, &mut trial_images);
            std::mem::swap(&mut jacs, &mut trial_jacs);
            std::mem::swap(&mut f, &mut trial_f);
        }

        // The monodromy of the (last) iterate: DP_{p−1} ⋯ DP_0.
        let total = chain_product(&jacs, n);
        orbit.multipliers = floquet_multipliers(&total, n).unwrap_or_default();
        orbit.monodromy = total;
        orbit.stats = self.stats;
        Ok(orbit)
    }
}

/// Checks a periodic label against the orbit itself. A point `report` labels periodic (with
/// period `p`, its Poincaré points at τ = kT from τ = 0) gets its orbit refined by shooting from
/// its last Poincaré point, and `floquet_max` and `orbit_residual` set:
///
/// - confirmed: the refinement converges to a stable orbit within [`VERIFY_DISTANCE`] (relative)
///   of the recorded point;
/// - revised: the refined orbit repeats after `q < p` periods (its points `0` and `q` agree to
///   [`VERIFY_REPEAT`]): a period detector with a fixed threshold reads lag `2q` where a
///   multiplier near −1 makes the approach slow. The period becomes `q`, with the `q`-orbit's own
///   multipliers, and a note says so;
/// - not confirmed (no convergence, an unstable orbit, or one away from the record): the period
///   stays and a note says why.
///
/// Other reports, and reports whose orbit was checked already (by the analysis itself, see
/// [`crate::classify::OrbitCheck`]), are left as they are. It is [`RecordOrbit::check`]
/// followed by [`RecordOrbit::apply`].
pub fn verify_periodic<M: Model + ?Sized>(
    shooting: &mut Shooting,
    model: &M,
    report: &mut crate::report::PointReport,
) {
    if report.orbit_checked || report.regime != crate::report::Regime::Periodic {
        return;
    }
    if let Some(orbit) = RecordOrbit::check(shooting, model, report) {
        orbit.apply(report);
    }
}

/// The orbit of a periodic record, refined by shooting: what [`verify_periodic`] finds, kept
/// apart from the report so that the analysis can refine the orbit before the label (and take
/// λ from its multipliers, [`RecordOrbit::exponents`]) and write it into the report after.
#[derive(Debug, Clone)]
pub struct RecordOrbit {
    /// The period the record showed.
    recorded: u32,
    /// The refinement (the `q`-orbit where the period was revised), or why there is none.
    orbit: Result<Orbit, OrbitError>,
    /// Whether the period was revised to the refined orbit's minimal one.
    revised: bool,
    /// Distance of the refined orbit from the recorded point (relative, max norm).
    away: f64,
    /// Integration counters of the refinements (both, where the period was revised).
    stats: Stats,
}

impl RecordOrbit {
    /// Refine the orbit of `report`'s record: a period `p ≤` [`MAX_PERIOD`] and Poincaré points
    /// (at τ = kT from τ = 0) are needed, else `None`. The report is not changed.
    pub fn check<M: Model + ?Sized>(
        shooting: &mut Shooting,
        model: &M,
        report: &crate::report::PointReport,
    ) -> Option<RecordOrbit> {
        let p = report.period?;
        let n = report.dim;
        let points = report.poincare.len() / n.max(1);
        if points == 0 || p as usize > MAX_PERIOD {
            return None;
        }
        let guess = &report.poincare[(points - 1) * n..points * n];
        let mut orbit = match shooting.refine(model, 0.0, guess, p as usize) {
            Ok(o) => o,
            Err(e) => {
                return Some(RecordOrbit {
                    recorded: p,
                    orbit: Err(e),
                    revised: false,
                    away: f64::NAN,
                    stats: Stats::default(),
                })
            }
        };
        let mut revised = false;
        let mut stats = orbit.stats;
        if orbit.converged() {
            if let Some(q) = minimal_period(&orbit) {
                if let Ok(o) = shooting.refine(model, 0.0, orbit.point(0), q) {
                    stats += o.stats;
                    if o.converged() {
                        revised = true;
                        orbit = o;
                    }
                }
            }
        }
        let away = guess
            .iter()
            .zip(orbit.point(0))
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
            / scale(guess);
        Some(RecordOrbit {
            recorded: p,
            orbit: Ok(orbit),
            revised,
            away,
            stats,
        })
    }

    /// The integration counters of the refinement (both refinements where the period was
    /// revised).
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The refined orbit, if shooting ran.
    pub fn orbit(&self) -> Option<&Orbit> {
        self.orbit.as_ref().ok()
    }

    /// Whether the orbit confirms the record: converged, stable, and within
    /// [`VERIFY_DISTANCE`] of the recorded point (a revised period included).
    pub fn confirmed(&self) -> bool {
        self.orbit()
            .is_some_and(|o| o.stable() && self.away <= VERIFY_DISTANCE)
    }

    /// The orbit's first `k` Lyapunov exponents per unit τ, `ln |μ_i| / (p T)` (`μ_i` its
    /// multipliers by decreasing modulus, `p T` its period), into `out`: exact for the orbit,
    /// where a Benettin run only converges to them. `false` (and `out` cleared) unless the orbit
    /// is confirmed and has `k` non-zero multipliers.
    pub fn exponents(&self, k: usize, out: &mut Vec<f64>) -> bool {
        out.clear();
        let Some(o) = self.orbit().filter(|_| self.confirmed()) else {
            return false;
        };
        let span = o.period as f64 * o.forcing_period;
        out.extend(
            o.multipliers
                .iter()
                .take(k)
                .map(|&(re, im)| re.hypot(im).ln() / span),
        );
        let ok = out.len() == k && out.iter().all(|v| v.is_finite());
        if !ok {
            out.clear();
        }
        ok
    }

    /// Write the check into a periodic `report` (any other is left as it is, but marked
    /// checked): `floquet_max`, `orbit_residual`, a revised period, and a note where the orbit
    /// does not confirm the record (the rules of [`verify_periodic`]).
    pub fn apply(self, report: &mut crate::report::PointReport) {
        report.orbit_checked = true;
        if report.regime != crate::report::Regime::Periodic {
            return;
        }
        let orbit = match self.orbit {
            Ok(o) => o,
            Err(e) => {
                add_note(report, format!("orbit not refined: {e}"));
                return;
            }
        };
        let p = orbit.period;
        if self.revised {
            add_note(
                report,
                format!(
                    "period {} revised to {p}: the refined orbit repeats after {p}",
                    self.recorded
                ),
            );
            report.period = Some(p as u32);
        }
        report.orbit_residual = orbit.residual.is_finite().then_some(orbit.residual);
        let max = orbit.max_multiplier();
        report.floquet_max = max.is_finite().then_some(max);
        if !orbit.converged() {
            add_note(
                report,
                format!(
                    "period {p} not confirmed: shooting {} (residual {:.1e})",
                    orbit.status.name(),
                    orbit.residual
                ),
            );
        } else if !orbit.stable() {
            add_note(
                report,
                format!(
                    "period {p} not confirmed: the refined orbit is unstable (max |μ| = {max:.4})"
                ),
            );
        } else if self.away > VERIFY_DISTANCE {
            add_note(
                report,
                format!(
                    "period {p} not confirmed: shooting converged to an orbit {:.1e} (relative) \
                     from the recorded one",
                    self.away
                ),
            );
        }
    }
}

/// [`verify_periodic`] for the bevel pair, compiled once here (like [`Shooting::refine_bevel`]).
#[inline(never)]
pub fn verify_periodic_bevel(
    shooting: &mut Shooting,
    model: &BevelGear,
    report: &mut crate::report::PointReport,
) {
    verify_periodic(shooting, model, report)
}

/// [`verify_periodic`] for any built family model.
#[inline(never)]
pub fn verify_periodic_built(
    shooting: &mut Shooting,
    model: &Built,
    report: &mut crate::report::PointReport,
) {
    match model {
        Built::Bevel(g) => verify_periodic_bevel(shooting, g, report),
        Built::Dyn(m) => verify_periodic(shooting, m.as_ref(), report),
    }
}

/// How far (relative, max norm) a refined orbit may lie from the recorded Poincaré point and
/// still be the attractor the record saw: a settled record repeats to far better than this,
/// another orbit of the same period is far further away.
pub const VERIFY_DISTANCE: f64 = 1e-4;

/// Two points of a converged orbit closer than this (relative, max norm) are the same point:
/// the orbit's points are accurate to about its residual (≤ 1e-10), while distinct points of a
/// period-doubled orbit separate like the square root of the distance from the doubling.
pub const VERIFY_REPEAT: f64 = 1e-8;

/// The smallest `q < period` dividing it after which the orbit's points repeat, if any.
fn minimal_period(orbit: &Orbit) -> Option<usize> {
    let p = orbit.period;
    let y0 = orbit.point(0);
    let scale = scale(y0);
    (1..p).filter(|q| p.is_multiple_of(*q)).find(|&q| {
        orbit
            .point(q)
            .iter()
            .zip(y0)
            .all(|(a, b)| (a - b).abs() <= VERIFY_REPEAT * scale)
    })
}

fn add_note(report: &mut crate::report::PointReport, note: String) {
    report.note = Some(match report.note.take() {
        Some(n) => format!("{n}; {note}"),
        None => note,
    });
}

/// Widens `range` by component `c`'s extremes over one accepted step: 8 samples of the dense
/// output, then golden-section search around a sample that beats the range so far (an interior
/// extremum is then found to the interpolant's accuracy, not the sampling's).
fn extremes(
    d: &dyn crate::integrate::DenseOutput,
    c: usize,
    y: &mut [f64],
    range: &mut (f64, f64),
) {
    const SAMPLES: usize = 8;
    let (a, b) = (d.t_start(), d.t_end());
    let h = (b - a) / SAMPLES as f64;
    let mut at = |t: f64| d.eval_component(t, c, y);
    let (mut lo, mut hi) = ((f64::INFINITY, a), (f64::NEG_INFINITY, a));
    for i in 0..=SAMPLES {
        let t = if i == SAMPLES { b } else { a + h * i as f64 };
        let v = at(t);
        if v < lo.0 {
            lo = (v, t);
        }
        if v > hi.0 {
            hi = (v, t);
        }
    }
    // The step's true extreme lies within the samples' spread of the best sample (the
    // interpolant is smooth on one step), so only a step whose best sample comes that close to
    // the range so far can widen it.
    let spread = hi.0 - lo.0;
    // sign +1 refines a maximum, −1 a minimum.
    let mut refine = |(v, t): (f64, f64), sign: f64| -> f64 {
        let (l, r) = ((t - h).max(a), (t + h).min(b));
        let [(_, f1), (_, f2)] = golden_max(&mut |x| sign * at(x), l, r, 40, &|_, _| false);
        (sign * v).max(f1).max(f2) * sign
    };
    if hi.0 + spread >= range.1 {
        range.1 = range.1.max(refine(hi, 1.0));
    }
    if lo.0 - spread <= range.0 {
        range.0 = range.0.min(refine(lo, -1.0));
    }
}

/// `F_k = P(y_k) − y_{k+1 mod p}` into `f`; returns the relative residual
/// `max |F|∞ / max(1, max |y|∞)`.
pub(crate) fn residual(points: &[f64], images: &[f64], n: usize, p: usize, f: &mut [f64]) -> f64 {
    let np = n * p;
    let mut worst: f64 = 0.0;
    for k in 0..p {
        let next = ((k + 1) % p) * n;
        for i in 0..n {
            let v = images[k * n + i] - points[next + i];
            f[k * n + i] = v;
            worst = worst.max(v.abs());
        }
    }
    let scale = scale(&points[..np]);
    if worst.is_finite() {
        worst / scale
    } else {
        f64::INFINITY
    }
}

/// Solves the block-cyclic Newton system `DP_k Δ_k − Δ_{k+1 mod p} = −F_k` (faer LU with
/// partial pivoting; `None` when singular or not finite).
fn newton_step(jacs: &[f64], f: &[f64], n: usize, p: usize) -> Option<Vec<f64>> {
    let np = n * p;
    let a = block_cyclic(jacs, n, p, 0);
    let rhs = Mat::<f64>::from_fn(np, 1, |i, _| -f[i]);
    let lu = a.partial_piv_lu();
    let x = faer::linalg::solvers::Solve::solve(&lu, &rhs);
    let delta: Vec<f64> = (0..np).map(|i| x[(i, 0)]).collect();
    delta.iter().all(|v| v.is_finite()).then_some(delta)
}

/// The multiple-shooting Jacobian `∂F/∂Y` (block row `k`: `DP_k` on the diagonal, `−I` at block
/// `k + 1 mod p`) in the top-left `np × np` corner of a zero matrix with `border` more rows and
/// columns (continuation borders it with the parameter).
pub(crate) fn block_cyclic(jacs: &[f64], n: usize, p: usize, border: usize) -> Mat<f64> {
    let np = n * p;
    let mut a = Mat::<f64>::zeros(np + border, np + border);
    for k in 0..p {
        let jk = &jacs[k * n * n..(k + 1) * n * n];
        let next = ((k + 1) % p) * n;
        for i in 0..n {
            for j in 0..n {
                a[(k * n + i, k * n + j)] += jk[i * n + j];
            }
            a[(k * n + i, next + i)] -= 1.0;
        }
    }
    a
}

/// `J_{k−1} ⋯ J_1 J_0` for the row-major `n × n` blocks `J_k` of `jacs`, in order.
pub(crate) fn chain_product(jacs: &[f64], n: usize) -> Vec<f64> {
    jacs.chunks_exact(n * n)
        .fold(identity(n), |total, j| matmul(j, &total, n))
}

/// Whether the orbit points `a` (`period · n` values), shifted by `shift` periods, equal the
/// points `b`: every component within `tolerance · max(1, max |b|)`. With `a = b` it says whether
/// an orbit repeats after `shift` periods; with two orbits, whether they are one cycle.
pub fn same_cycle(a: &[f64], b: &[f64], n: usize, shift: usize, tolerance: f64) -> bool {
    let p = b.len() / n;
    let limit = tolerance * scale(b);
    a.len() == b.len()
        && (0..p).all(|j| {
            let k = (j + shift) % p;
            (0..n).all(|i| (a[k * n + i] - b[j * n + i]).abs() <= limit)
        })
}

/// `max(1, max |y_i|)`: what the relative measures of this module divide by.
pub(crate) fn scale(y: &[f64]) -> f64 {
    y.iter().fold(1.0f64, |m, v| m.max(v.abs()))
}

fn identity(n: usize) -> Vec<f64> {
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        m[i * n + i] = 1.0;
    }
    m
}

/// `a · b` for row-major `n × n` matrices.
fn matmul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    let mut c = vec![0.0; n * n];
    for i in 0..n {
        for k in 0..n {
            let aik = a[i * n + k];
            for j in 0..n {
                c[i * n + j] += aik * b[k * n + j];
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The eigenvalues of a rotation-scaling block and a real diagonal: known exactly.
    #[test]
    fn multipliers_of_a_known_matrix_sorted_by_modulus() {
        // diag(0.5, −2) ⊕ 0.9·R(θ).
        let (c, s) = (0.9 * 0.3f64.cos(), 0.9 * 0.3f64.sin());
        #[rustfmt::skip]
        let m = [
            0.5, 0.0, 0.0, 0.0,
            0.0, -2.0, 0.0, 0.0,
            0.0, 0.0, c, -s,
            0.0, 0.0, s, c,
        ];
        let mu = floquet_multipliers(&m, 4).unwrap();
        assert!((mu[0].0 + 2.0).abs() < 1e-14 && mu[0].1.abs() < 1e-14);
        assert!((mu[1].0 - c).abs() < 1e-14 && (mu[1].1 - s).abs() < 1e-14);
        assert!((mu[2].0 - c).abs() < 1e-14 && (mu[2].1 + s).abs() < 1e-14);
        assert!((mu[3].0 - 0.5).abs() < 1e-14);
        assert_eq!(
            multiplier_kind(mu[0].0, mu[0].1),
            Instability::PeriodDoubling
        );
        assert_eq!(
            multiplier_kind(mu[1].0, mu[1].1),
            Instability::NeimarkSacker
        );
        assert_eq!(multiplier_kind(1.2, 1e-12), Instability::Fold);
        assert!(floquet_multipliers(&[f64::NAN], 1).is_none());
    }

    /// The block-cyclic Newton system against its definition on random blocks.
    #[test]
    fn newton_step_solves_the_block_cyclic_system() {
        let mut rng = crate::random::SplitMix64::new(7);
        let (n, p) = (3, 4);
        let jacs: Vec<f64> = (0..p * n * n).map(|_| rng.next_f64() * 2.0 - 1.0).collect();
        let f: Vec<f64> = (0..n * p).map(|_| rng.next_f64() - 0.5).collect();
        let d = newton_step(&jacs, &f, n, p).unwrap();
        for k in 0..p {
            let next = ((k + 1) % p) * n;
            for i in 0..n {
                let mut row = -d[next + i];
                for j in 0..n {
                    row += jacs[k * n * n + i * n + j] * d[k * n + j];
                }
                assert!((row + f[k * n + i]).abs() < 1e-12, "{k} {i}");
            }
        }
    }
}
