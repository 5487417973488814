//! Event location on the dense output of an accepted step.
//!
//! The gear models have kinks (`x_n = ±b`) where the vector field is continuous but its slope
//! jumps. A Runge–Kutta step across such a kink has a local error of low order (the solution's
//! second derivative jumps), which destroys the high order of the method. The drivers therefore
//! use this module after every accepted step:
//!
//! 1. [`EventLocator::after_step`] compares the side (sign) of every event function at the step's
//!    start with its sign at the step's end. On a change it finds the earliest root inside the
//!    step on the dense output with a bracketing root finder (Anderson–Björck regula falsi with a
//!    bisection safeguard, tolerance `1e-14` relative in `t`).
//! 2. The driver then redoes the step from its start so that it ends exactly on the root, and
//!    passes the redone step through [`EventLocator::after_step`] again. The first root comes
//!    from the dense output of a step that straddles the kink, which is only `O(h²)` accurate
//!    there; the redone step has the kink (if at all) within that small distance of its end, so
//!    its own dense output locates the root far more precisely. The redo is repeated until the
//!    step ends within the root tolerance of the crossing (then the event is committed), or the
//!    redone step ends just short of the surface (it is kept, and the next step starts within a
//!    tiny distance of the kink, finds the root accurately, and ends on it). In practice one to
//!    three redos per event; at most 12 before the crossing is committed where the step ended.
//!
//! **Frozen branches.** Inside a step the drivers evaluate the vector field through
//! [`Model::rhs_on_sides`] with the sides of the step's start ([`stage_rhs`]): a model that
//! implements it continues the current branch smoothly across the surface, so a step that
//! overshoots a kink is smooth, its dense output locates the root to the tolerance at once, and
//! the redone step ending on the root has no stage on the far branch (Runge–Kutta stage values
//! are only 2nd-order accurate and would otherwise land across the surface at random, a
//! low-order error at some events). With the default `rhs_on_sides` the redo is repeated
//! instead, see 2, and the order is recovered only in part (see the tests' numbers).
//!
//! **The first stage after an event.** Once a crossing is committed, the drivers evaluate the
//! next step's first stage on the new branch (DOP853 instead of reusing its last stage, RK4
//! instead of reusing `f(t_end)`). For the state alone this changes only rounding, since the
//! mesh force is continuous at the kink; a variational system's tangent dynamics `J·δy` are
//! not, and the old branch's value made an O(1) inconsistency in the first stage: DOP853
//! met it with an error estimate proportional to `h` and about twenty rejections per event,
//! RK4 lost its order in the tangents (test `tangents_cross_the_kinks_at_the_cost_and_order_of_the_state`).
//!
//! **Restart points.** Right after an event the state sits on the surface and `g ≈ 0` there with
//! either sign (rounding). The locator does not trust that sign: it keeps, per event, the side
//! the trajectory has moved to (`side`), flipped when the event is committed. A crossing is a
//! strict sign change of `g` at the step's end against that remembered side, so the same
//! crossing is never found twice. If the start value still lies on the old side (rounding), the
//! bracket is taken from an interior point of the step that does lie on the remembered side; if
//! there is none, the crossing is considered to be at the step's start: it is committed and the
//! step is redone whole, so that its stages use the branches of the new side.
//!
//! **Dips** (with [`crate::integrate::Settings::grazing_events`]). Two crossings of the same
//! surface inside one step (in and out again, next to a grazing) leave the signs at both ends
//! equal. With frozen branches the step then runs wholly on the old branch: the state's error
//! is small (`O(d·√d)` for a dip of depth `d`), but a variational system misses the stretch
//! beyond the surface, and with it the monodromy's `√d` change next to a grazing. So, after a
//! step without a crossing, each surface the trajectory approaches at the step's start and
//! leaves at its end (the event's rate along the flow, from the step's end slopes, changes
//! sign) gets the cubic Hermite estimate of its event function; where that comes at least
//! half way to the surface, the dense output is searched for the minimum (golden section), and
//! if it lies beyond the surface the first crossing is located on `[t0, t_min]` and the step
//! redone to end on it, as for any crossing. Off, these dips go unseen. A contact that touches
//! the surface without crossing it is
//! not an event. When the refinement cap (12 redos) is hit, the crossing is committed where
//! the step ended.

use super::DenseOutput;
use crate::model::Model;

/// Relative time tolerance of the root finder.
const ROOT_RTOL: f64 = 1e-14;
/// Iteration cap of the root finder (it converges in far fewer; the cap only bounds bad input).
const ROOT_MAX_ITER: usize = 200;
/// Redos allowed for one crossing before it is committed where the last redo ended.
const MAX_REFINEMENTS: u32 = 12;
/// Interior points scanned when the step's start lies on the wrong side through rounding.
const START_SCAN_POINTS: usize = 8;

/// What the driver must do with a step it has just accepted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepVerdict {
    /// Keep the step (no crossing inside it, or crossings only at its ends).
    Keep,
    /// Redo the step from its start so that it ends at `t_root` (the step's own end when a
    /// crossing at its start has changed the sides its stages must use).
    Redo { t_root: f64 },
}

/// Locates sign changes of [`Model::events`] on the dense output; owns its scratch.
#[derive(Debug, Clone)]
pub struct EventLocator {
    enabled: bool,
    /// Side of each surface the trajectory is on: `+1`, `−1`, or `0` (unknown: started on it).
    side: Vec<i8>,
    /// Event values at the end of the last step looked at.
    g_end: Vec<f64>,
    /// Scratch for event values inside the step.
    g_tmp: Vec<f64>,
    /// Scratch for interpolated states.
    y_tmp: Vec<f64>,
    /// Roots found in the last call to `after_step`, per event (NaN: no crossing).
    roots: Vec<f64>,
    /// Redos asked for since the last committed event (bounds the refinement of one root).
    refinements: u32,
    /// Search steps without a crossing for dips (see the module doc).
    dips: bool,
    /// Event values and rates at the step's start and end (dip search scratch).
    g_start: Vec<f64>,
    rate_start: Vec<f64>,
    rate_end: Vec<f64>,
}

#[inline]
fn sgn(x: f64) -> i8 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}

/// `f(t, y)` for a stage of a step: with the sides frozen at the step's start (`sides`, when
/// events are located) through [`Model::rhs_on_sides`], otherwise plain [`Model::rhs`].
#[inline]
pub fn stage_rhs<M: Model + ?Sized>(
    model: &M,
    sides: Option<&[i8]>,
    t: f64,
    y: &[f64],
    dydt: &mut [f64],
) {
    match sides {
        Some(s) => model.rhs_on_sides(t, y, s, dydt),
        None => model.rhs(t, y, dydt),
    }
}

/// Golden-section search for the largest `f` on `[l, r]`: `iterations` shrinkings, fewer once
/// `stop(f1, f2)` holds for the two interior values, and those two last interior points as
/// `(x, f(x))`. Shared by the dip search here and an orbit's range (`orbit::extremes`).
pub(crate) fn golden_max(
    f: &mut dyn FnMut(f64) -> f64,
    l: f64,
    r: f64,
    iterations: usize,
    stop: &dyn Fn(f64, f64) -> bool,
) -> [(f64, f64); 2] {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut l, mut r) = (l, r);
    let (mut x1, mut x2) = (r - g * (r - l), l + g * (r - l));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..iterations {
        if stop(f1, f2) {
            break;
        }
        if f1 > f2 {
            r = x2;
            (x2, f2) = (x1, f1);
            x1 = r - g * (r - l);
            f1 = f(x1);
        } else {
            l = x1;
            (x1, f1) = (x2, f2);
            x2 = l + g * (r - l);
            f2 = f(x2);
        }
    }
    [(x1, f1), (x2, f2)]
}

/// Absolute time tolerance of a root in `[t0, t1]`.
#[inline]
pub fn time_tolerance(t0: f64, t1: f64) -> f64 {
    ROOT_RTOL * t0.abs().max(t1.abs()).max((t1 - t0).abs())
}

impl EventLocator {
    /// A locator for `n_events` event functions of a `dim`-dimensional system; `enabled = false`
    /// (or `n_events = 0`) makes it inert.
    pub fn new(dim: usize, n_events: usize, enabled: bool) -> Self {
        EventLocator {
            enabled: enabled && n_events > 0,
            side: vec![0; n_events],
            g_end: vec![0.0; n_events],
            g_tmp: vec![0.0; n_events],
            y_tmp: vec![0.0; dim],
            roots: vec![f64::NAN; n_events],
            refinements: 0,
            dips: false,
            g_start: vec![0.0; n_events],
            rate_start: vec![0.0; n_events],
            rate_end: vec![0.0; n_events],
        }
    }

    /// Search steps without a crossing for dips through a surface (module doc, "Dips").
    pub fn with_dips(mut self, on: bool) -> Self {
        self.dips = on;
        self
    }

    /// The sides the trajectory is on, one per surface (`+1`, `−1`, `0` unknown).
    #[inline]
    pub fn sides(&self) -> &[i8] {
        &self.side
    }

    /// Whether the drivers must consult the locator at all.
    #[inline]
    pub fn is_active(&self) -> bool {
        self.enabled
    }

    /// Record the sides at a (re)start point `(t, y)`. A surface with `g = 0` exactly gets its
    /// side from the first step's end.
    pub fn start<M: Model + ?Sized>(&mut self, model: &M, t: f64, y: &[f64]) {
        self.refinements = 0;
        if !self.enabled {
            return;
        }
        model.events(t, y, &mut self.g_end);
        for (s, &g) in self.side.iter_mut().zip(&self.g_end) {
            *s = sgn(g);
        }
    }

    /// Examine an accepted step `dense` whose end state is `y_end`; `is_redo` tells that the step
    /// is itself a redo ending on a root found before. Crossings at the step's ends (within the
    /// root tolerance) are committed here (counted in `events`); a crossing inside asks for a
    /// redo ending on the earliest root.
    pub fn after_step<M: Model + ?Sized>(
        &mut self,
        model: &M,
        dense: &dyn DenseOutput,
        y_end: &[f64],
        is_redo: bool,
        events: &mut u64,
    ) -> StepVerdict {
        if !self.enabled {
            return StepVerdict::Keep;
        }
        let t0 = dense.t_start();
        let t1 = dense.t_end();
        model.events(t1, y_end, &mut self.g_end);
        let tol = time_tolerance(t0, t1);
        if self.dips && is_redo {
            // A shallow dip is crossed slowly: a redo's end, within the root tolerance in
            // time, can lie on the surface to the last bit (g = 0, no sign to see). It is the
            // crossing all the same.
            for k in 0..self.side.len() {
                if self.g_end[k] == 0.0 && self.side[k] != 0 {
                    self.commit(k, events);
                }
            }
        }
        let mut any = false;
        for k in 0..self.side.len() {
            let s_end = sgn(self.g_end[k]);
            self.roots[k] = f64::NAN;
            if self.side[k] != 0 && s_end == -self.side[k] {
                any = true;
                self.roots[k] = self.find_root(model, dense, k, tol);
            }
        }
        if !any {
            if self.dips && self.refinements < MAX_REFINEMENTS {
                if let Some((k, r)) = self.dip(model, dense, tol) {
                    self.refinements += 1;
                    if r <= t0 + tol {
                        // The step starts on the surface and dips through it: the crossing is
                        // at the start, and the step is redone whole on the far branch.
                        self.commit(k, events);
                        return StepVerdict::Redo { t_root: t1 };
                    }
                    return StepVerdict::Redo { t_root: r };
                }
            }
            if !is_redo {
                self.refinements = 0;
            }
            self.adopt_end_signs();
            return StepVerdict::Keep;
        }

        // Crossings at the start are committed now; the earliest one inside decides the redo.
        let mut earliest: Option<f64> = None;
        let mut at_start = false;
        for k in 0..self.side.len() {
            let r = self.roots[k];
            if r.is_nan() {
                continue;
            }
            if r <= t0 + tol {
                self.commit(k, events);
                at_start = true;
            } else if earliest.is_none_or(|re| r < re) {
                earliest = Some(r);
            }
        }
        match earliest {
            Some(r) if r < t1 - tol && self.refinements < MAX_REFINEMENTS => {
                self.refinements += 1;
                StepVerdict::Redo { t_root: r }
            }
            // The step ran on the branches of the old sides: redo it whole on the new ones.
            _ if at_start => StepVerdict::Redo { t_root: t1 },
            _ => {
                // Every remaining crossing lies at the step's end: the step already ends on it.
                for k in 0..self.side.len() {
                    if !self.roots[k].is_nan() {
                        self.commit(k, events);
                    }
                }
                self.adopt_end_signs();
                StepVerdict::Keep
            }
        }
    }

    /// The trajectory has crossed surface `k`: it is on the other side from now on.
    fn commit(&mut self, k: usize, events: &mut u64) {
        self.side[k] = -self.side[k];
        self.roots[k] = f64::NAN;
        self.refinements = 0;
        *events += 1;
    }

    /// Surfaces whose side was unknown take the sign they have at the end of the step.
    fn adopt_end_signs(&mut self) {
        for (s, &g) in self.side.iter_mut().zip(&self.g_end) {
            if *s == 0 {
                *s = sgn(g);
            }
        }
    }

    /// `g_k` on the dense output at `t`.
    fn g_at<M: Model + ?Sized>(
        &mut self,
        model: &M,
        dense: &dyn DenseOutput,
        k: usize,
        t: f64,
    ) -> f64 {
        dense.eval(t, &mut self.y_tmp);
        model.events(t, &self.y_tmp, &mut self.g_tmp);
        self.g_tmp[k]
    }

    /// The event rates `dg/dt` along the flow at `(t, y)` with `f = f(t, y)`, into `rate`: a
    /// directional difference, exact up to rounding for events linear in the state (the
    /// backlash surfaces `x_n ∓ b`).
    #[allow(clippy::too_many_arguments)]
    fn rates<M: Model + ?Sized>(
        model: &M,
        t: f64,
        y: &[f64],
        f: &[f64],
        g: &[f64],
        y_tmp: &mut [f64],
        g_tmp: &mut [f64],
        rate: &mut [f64],
    ) {
        let (ys, fs) = y.iter().zip(f).fold((1.0f64, 0.0f64), |(a, b), (yi, fi)| {
            (a.max(yi.abs()), b.max(fi.abs()))
        });
        if fs == 0.0 {
            rate.fill(0.0);
            return;
        }
        let eps = 1e-7 * ys / fs;
        let y_tmp = &mut y_tmp[..y.len()];
        for ((o, yi), fi) in y_tmp.iter_mut().zip(y).zip(f) {
            *o = yi + eps * fi;
        }
        model.events(t, y_tmp, g_tmp);
        for ((r, a), b) in rate.iter_mut().zip(g_tmp.iter()).zip(g) {
            *r = (a - b) / eps;
        }
    }

    /// A dip through a surface inside a step whose ends lie on the same side (module doc,
    /// "Dips"): the surface and its first crossing's time, or `None`.
    fn dip<M: Model + ?Sized>(
        &mut self,
        model: &M,
        dense: &dyn DenseOutput,
        tol: f64,
    ) -> Option<(usize, f64)> {
        let [y0, f0, y1, f1] = dense.ends()?;
        let (t0, t1) = (dense.t_start(), dense.t_end());
        let h = t1 - t0;
        model.events(t0, y0, &mut self.g_start);
        Self::rates(
            model,
            t0,
            y0,
            f0,
            &self.g_start,
            &mut self.y_tmp,
            &mut self.g_tmp,
            &mut self.rate_start,
        );
        Self::rates(
            model,
            t1,
            y1,
            f1,
            &self.g_end,
            &mut self.y_tmp,
            &mut self.g_tmp,
            &mut self.rate_end,
        );
        let mut earliest: Option<(usize, f64)> = None;
        for k in 0..self.side.len() {
            let s = f64::from(self.side[k]);
            let (g0, g1) = (s * self.g_start[k], s * self.g_end[k]);
            let (d0, d1) = (s * h * self.rate_start[k], s * h * self.rate_end[k]);
            if s == 0.0 || !(g0 > 0.0 && g1 > 0.0 && d0 < 0.0 && d1 > 0.0) {
                continue;
            }
            // The Hermite cubic's minimum: its slope runs from d0 < 0 to d1 > 0.
            let slope = |u: f64| {
                (6.0 * u * u - 6.0 * u) * (g0 - g1)
                    + (3.0 * u * u - 4.0 * u + 1.0) * d0
                    + (3.0 * u * u - 2.0 * u) * d1
            };
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..60 {
                let m = 0.5 * (lo + hi);
                if slope(m) < 0.0 {
                    lo = m;
                } else {
                    hi = m;
                }
            }
            let u = 0.5 * (lo + hi);
            let u1 = 1.0 - u;
            let cubic =
                (1.0 + 2.0 * u) * u1 * u1 * g0 + u * u1 * u1 * d0 + u * u * (3.0 - 2.0 * u) * g1
                    - u * u * u1 * d1;
            if cubic > 0.5 * g0.min(g1) {
                continue;
            }
            // The interpolant's own minimum near the cubic's (golden section on s·g).
            let (a, b) = ((u - 0.25).max(0.0), (u + 0.25).min(1.0));
            let (t_min, g_min) = self.lowest(model, dense, k, t0 + a * h, t0 + b * h, s);
            if s * g_min >= 0.0 {
                continue;
            }
            let root = self.find_root_in(model, dense, k, tol, t_min, g_min);
            if earliest.is_none_or(|(_, e)| root < e) {
                earliest = Some((k, root));
            }
        }
        earliest
    }

    /// The point of `[lo, hi]` where `sign·g_k` is least on the dense output (golden section,
    /// stopping early once `sign·g_k < 0`), and `g_k` there.
    #[allow(clippy::too_many_arguments)]
    fn lowest<M: Model + ?Sized>(
        &mut self,
        model: &M,
        dense: &dyn DenseOutput,
        k: usize,
        lo: f64,
        hi: f64,
        sign: f64,
    ) -> (f64, f64) {
        // Least sign·g is largest −sign·g; sign is ±1, so g = −sign·f exactly.
        let mut f = |t: f64| -sign * self.g_at(model, dense, k, t);
        let [(x1, f1), (x2, f2)] = golden_max(&mut f, lo, hi, 48, &|f1, f2| f1.max(f2) > 0.0);
        if f1 > f2 {
            (x1, -sign * f1)
        } else {
            (x2, -sign * f2)
        }
    }

    /// The root of `g_k` in the step, approached from the remembered side: the returned time is
    /// the bracket's end on the far side (within `tol` of the root).
    fn find_root<M: Model + ?Sized>(
        &mut self,
        model: &M,
        dense: &dyn DenseOutput,
        k: usize,
        tol: f64,
    ) -> f64 {
        let (t1, g1) = (dense.t_end(), self.g_end[k]);
        self.find_root_in(model, dense, k, tol, t1, g1)
    }

    /// [`EventLocator::find_root`] on `[t0, b]`, `fb = g_k(b)` beyond the surface.
    fn find_root_in<M: Model + ?Sized>(
        &mut self,
        model: &M,
        dense: &dyn DenseOutput,
        k: usize,
        tol: f64,
        b: f64,
        fb: f64,
    ) -> f64 {
        let t0 = dense.t_start();
        let t1 = b;
        let side = self.side[k];
        let mut a = t0;
        let mut fa = self.g_at(model, dense, k, t0);
        if sgn(fa) != side {
            // Restart point on the wrong side through rounding: bracket from an interior point
            // that lies on the remembered side, if the trajectory visits it at all.
            let mut found = false;
            for i in 1..START_SCAN_POINTS {
                let t = t0 + (t1 - t0) * (i as f64 / START_SCAN_POINTS as f64);
                let g = self.g_at(model, dense, k, t);
                if sgn(g) == side {
                    a = t;
                    fa = g;
                    found = true;
                }
            }
            if !found && self.dips {
                // Leaving a dip: the stretch beyond the surface can be shorter than the scan's
                // spacing, so search the first interval for it.
                let hi = t0 + (t1 - t0) / START_SCAN_POINTS as f64;
                let (t, g) = self.lowest(model, dense, k, t0, hi, -f64::from(side));
                if sgn(g) == side {
                    a = t;
                    fa = g;
                    found = true;
                }
            }
            if !found {
                return t0;
            }
        }
        let mut b = t1;
        let mut fb = fb;
        // Anderson–Björck: regula falsi, scaling the retained end's value when the same end is
        // kept twice; a bisection whenever the bracket fails to halve over three iterations.
        let mut kept_a = 0u32;
        let mut kept_b = 0u32;
        let mut width_check = b - a;
        for iter in 0..ROOT_MAX_ITER {
            if b - a <= tol {
                break;
            }
            let mut c = if iter % 3 == 2 && (b - a) > 0.5 * width_check {
                0.5 * (a + b)
            } else {
                (a * fb - b * fa) / (fb - fa)
            };
            if iter % 3 == 2 {
                width_check = b - a;
            }
            if !(c > a && c < b) {
                c = 0.5 * (a + b);
            }
            let fc = self.g_at(model, dense, k, c);
            let sc = sgn(fc);
            if sc == 0 {
                return c;
            }
            if sc == sgn(fb) {
                // The far end moves; the near end `a` is kept.
                let m = 1.0 - fc / fb;
                b = c;
                fb = fc;
                kept_a += 1;
                kept_b = 0;
                if kept_a > 1 {
                    fa *= if m > 0.0 { m } else { 0.5 };
                }
            } else {
                let m = 1.0 - fc / fa;
                a = c;
                fa = fc;
                kept_b += 1;
                kept_a = 0;
                if kept_b > 1 {
                    fb *= if m > 0.0 { m } else { 0.5 };
                }
            }
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cubic `y(t) = (t − 0.3)³ + (t − 0.3)/2` as "dense output", event `g = y`.
    struct Cubic {
        t0: f64,
        t1: f64,
    }
    impl DenseOutput for Cubic {
        fn t_start(&self) -> f64 {
            self.t0
        }
        fn t_end(&self) -> f64 {
            self.t1
        }
        fn eval(&self, t: f64, y: &mut [f64]) {
            y[0] = (t - 0.3).powi(3) + 0.5 * (t - 0.3);
        }
    }
    struct Ev;
    impl Model for Ev {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, _y: &[f64], d: &mut [f64]) {
            d[0] = 0.0;
        }
        fn n_events(&self) -> usize {
            1
        }
        fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
            g[0] = y[0];
        }
    }

    #[test]
    fn root_of_a_cubic_to_the_tolerance_and_redo_then_commit() {
        let mut loc = EventLocator::new(1, 1, true);
        let mut y = [0.0];
        let dense = Cubic { t0: 0.0, t1: 1.0 };
        dense.eval(0.0, &mut y);
        loc.start(&Ev, 0.0, &y);
        dense.eval(1.0, &mut y);
        let mut n = 0;
        let v = loc.after_step(&Ev, &dense, &y, false, &mut n);
        let StepVerdict::Redo { t_root } = v else {
            panic!("no redo: {v:?}")
        };
        assert!((t_root - 0.3).abs() <= 2e-14, "{t_root}");
        // The far side: g(t_root) >= 0.
        assert!(t_root >= 0.3 - 1e-16);
        assert_eq!(n, 0);
        // The redone step ends on the root, here on the far side by rounding: committed once.
        let redo = Cubic {
            t0: 0.0,
            t1: t_root,
        };
        assert_eq!(
            loc.after_step(&Ev, &redo, &[1e-17], true, &mut n),
            StepVerdict::Keep
        );
        assert_eq!(n, 1);
        // The next step, starting at the root, is no new crossing.
        let next = Cubic {
            t0: t_root,
            t1: 1.0,
        };
        next.eval(1.0, &mut y);
        assert_eq!(
            loc.after_step(&Ev, &next, &y, false, &mut n),
            StepVerdict::Keep
        );
        assert_eq!(n, 1);
    }

    #[test]
    fn a_crossing_at_the_step_start_is_committed_and_the_step_redone_whole() {
        let mut loc = EventLocator::new(1, 1, true);
        let mut n = 0;
        loc.start(&Ev, 0.0, &[-1.0]);
        // The previous step ended with g = 0 exactly (no sign change yet); this one starts there.
        let t0 = 0.3;
        let step = Cubic { t0, t1: 1.0 };
        let mut y = [0.0];
        step.eval(1.0, &mut y);
        assert_eq!(
            loc.after_step(&Ev, &step, &y, false, &mut n),
            StepVerdict::Redo { t_root: 1.0 }
        );
        assert_eq!(n, 1);
        assert_eq!(loc.sides(), &[1]);
        // The redone step (now on the new side) is kept.
        assert_eq!(
            loc.after_step(&Ev, &step, &y, true, &mut n),
            StepVerdict::Keep
        );
        assert_eq!(n, 1);
    }

    #[test]
    fn a_redo_ending_short_of_the_surface_is_kept_and_the_root_found_next() {
        let mut loc = EventLocator::new(1, 1, true);
        let mut y = [0.0];
        let mut n = 0;
        Cubic { t0: 0.0, t1: 1.0 }.eval(0.0, &mut y);
        loc.start(&Ev, 0.0, &y);
        // A redo that ended at 0.3 − 1e-6 (a poor first root): still on the old side.
        let short = Cubic {
            t0: 0.0,
            t1: 0.3 - 1e-6,
        };
        short.eval(short.t1, &mut y);
        assert_eq!(
            loc.after_step(&Ev, &short, &y, true, &mut n),
            StepVerdict::Keep
        );
        assert_eq!(n, 0);
        let next = Cubic {
            t0: short.t1,
            t1: 1.0,
        };
        next.eval(1.0, &mut y);
        let v = loc.after_step(&Ev, &next, &y, false, &mut n);
        let StepVerdict::Redo { t_root } = v else {
            panic!("no redo: {v:?}")
        };
        assert!((t_root - 0.3).abs() <= 2e-14, "{t_root}");
    }
}
