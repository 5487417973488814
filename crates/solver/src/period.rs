//! Period detection on a stroboscopic (Poincaré) sequence.
//!
//! The sequence `P_0, P_1, …` (each a point of `dim` components, stored row after row) has period
//! `p` when every point repeats after `p` samples: `max_k |P_{k+p} − P_k|_∞ ≤ tol` over all `k`
//! with `k + p` in the sequence. The smallest such `p` is the period. A candidate `p` is only
//! accepted when it is checked on at least `p` pairs, i.e. `p ≤ count / 2`, so that every point
//! of one cycle is seen to come back at least once.
//!
//! The tolerance is scaled to the attractor: `tol = max(rel · size, abs)`, where `size` is the
//! larger of the points' spread and their magnitude (see [`point_scale`]). Integration errors are
//! relative to the state's magnitude, so a fixed point far from the origin (spread zero) still
//! gets a tolerance proportional to where it lies.

/// Largest `|·|_∞` distance between two points; NaN when any component is NaN (`f64::max`
/// would silently drop it).
#[inline]
pub fn distance_max(a: &[f64], b: &[f64]) -> f64 {
    let mut worst: f64 = 0.0;
    for (x, y) in a.iter().zip(b) {
        let d = (x - y).abs();
        if d.is_nan() {
            return f64::NAN;
        }
        worst = worst.max(d);
    }
    worst
}

/// The size of a point set: over all components, the largest of the spread `max − min` and the
/// magnitude `max |P|`. Non-finite values make it non-finite.
pub fn point_scale(points: &[f64], dim: usize) -> f64 {
    if dim == 0 || points.len() < dim {
        return 0.0;
    }
    let count = points.len() / dim;
    let mut size: f64 = 0.0;
    for c in 0..dim {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for k in 0..count {
            let v = points[k * dim + c];
            if !v.is_finite() {
                return f64::NAN;
            }
            lo = lo.min(v);
            hi = hi.max(v);
        }
        size = size.max(hi - lo).max(hi.abs()).max(lo.abs());
    }
    size
}

/// The repeat tolerance `max(rel · size, abs)` for a point set (see the module doc).
pub fn tolerance(points: &[f64], dim: usize, rel: f64, abs: f64) -> f64 {
    (rel * point_scale(points, dim)).max(abs)
}

/// Largest deviation `max_k |P_{k+p} − P_k|_∞` of the sequence from period `p`
/// (`INFINITY` when there are fewer than `p + 1` points).
pub fn repeat_error(points: &[f64], dim: usize, p: usize) -> f64 {
    if dim == 0 || p == 0 {
        return f64::INFINITY;
    }
    let count = points.len() / dim;
    if count <= p {
        return f64::INFINITY;
    }
    let mut worst: f64 = 0.0;
    for k in 0..count - p {
        let d = distance_max(
            &points[k * dim..(k + 1) * dim],
            &points[(k + p) * dim..(k + p + 1) * dim],
        );
        // NaN compares false: make it fail the check explicitly.
        if d.is_nan() {
            return f64::INFINITY;
        }
        worst = worst.max(d);
    }
    worst
}

/// The smallest `p ≤ min(p_max, count / 2)` with `max_k |P_{k+p} − P_k|_∞ ≤ tol`, if any.
pub fn detect_period(points: &[f64], dim: usize, p_max: usize, tol: f64) -> Option<usize> {
    if dim == 0 || !tol.is_finite() {
        return None;
    }
    let count = points.len() / dim;
    let limit = p_max.min(count / 2);
    (1..=limit).find(|&p| repeat_error(points, dim, p) <= tol)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::SplitMix64;

    /// A sequence of period `p`: `count` points of `dim` components, cycle points drawn at
    /// random (distinct), plus noise of half-width `noise`.
    fn periodic_sequence(p: usize, count: usize, dim: usize, noise: f64, seed: u64) -> Vec<f64> {
        let mut rng = SplitMix64::new(seed);
        let cycle: Vec<f64> = (0..p * dim).map(|_| rng.next_f64() * 2.0 - 1.0).collect();
        let mut out = Vec::with_capacity(count * dim);
        for k in 0..count {
            for c in 0..dim {
                out.push(cycle[(k % p) * dim + c] + noise * (2.0 * rng.next_f64() - 1.0));
            }
        }
        out
    }

    /// Naive reference: the smallest `p` for which every pair of points whose indices agree
    /// modulo `p` lies within `tol` (all pairs, not just neighbours `p` apart).
    fn brute_force_period(points: &[f64], dim: usize, p_max: usize, tol: f64) -> Option<usize> {
        let count = points.len() / dim;
        'p: for p in 1..=p_max.min(count / 2) {
            for i in 0..count {
                for j in (i + p..count).step_by(p) {
                    for c in 0..dim {
                        if (points[i * dim + c] - points[j * dim + c]).abs() > tol {
                            continue 'p;
                        }
                    }
                }
            }
            return Some(p);
        }
        None
    }

    #[test]
    fn finds_exact_periods() {
        for &p in &[1usize, 2, 3, 5, 8, 64] {
            let pts = periodic_sequence(p, 128, 3, 0.0, 7 + p as u64);
            let tol = tolerance(&pts, 3, 1e-9, 1e-12);
            assert_eq!(detect_period(&pts, 3, 64, tol), Some(p), "p = {p}");
            assert_eq!(brute_force_period(&pts, 3, 64, tol), Some(p), "p = {p}");
        }
    }

    #[test]
    fn noise_within_tolerance_keeps_the_period() {
        // Noise of half-width 1e-7 gives pair differences up to 2e-7, below tol = 1e-6.
        for &p in &[1usize, 2, 3, 5, 8] {
            let pts = periodic_sequence(p, 128, 4, 1e-7, 99 + p as u64);
            let tol = 1e-6;
            assert_eq!(detect_period(&pts, 4, 64, tol), Some(p));
            assert_eq!(brute_force_period(&pts, 4, 64, tol), Some(p));
        }
        // Noise above the tolerance destroys it.
        let pts = periodic_sequence(3, 128, 4, 1e-4, 5);
        assert_eq!(detect_period(&pts, 4, 64, 1e-6), None);
    }

    #[test]
    fn quasi_periodic_rotation_has_no_period() {
        // Rotation by the golden angle on the unit circle: never repeats.
        let rho = (5f64.sqrt() - 1.0) / 2.0;
        let pts: Vec<f64> = (0..128)
            .flat_map(|k| {
                let a = std::f64::consts::TAU * rho * k as f64;
                [a.cos(), a.sin()]
            })
            .collect();
        let tol = tolerance(&pts, 2, 1e-6, 1e-12);
        assert_eq!(detect_period(&pts, 2, 64, tol), None);
        assert_eq!(brute_force_period(&pts, 2, 64, tol), None);
        // A rational rotation 3/8 has period 8.
        let pts: Vec<f64> = (0..128)
            .flat_map(|k| {
                let a = std::f64::consts::TAU * 3.0 / 8.0 * k as f64;
                [a.cos(), a.sin()]
            })
            .collect();
        assert_eq!(detect_period(&pts, 2, 64, 1e-9), Some(8));
    }

    #[test]
    fn agrees_with_brute_force_on_random_mixtures() {
        let mut rng = SplitMix64::new(2024);
        for trial in 0..200 {
            let p = 1 + (rng.next_f64() * 20.0) as usize;
            let noise = if trial % 3 == 0 { 1e-3 } else { 1e-8 };
            let pts = periodic_sequence(p, 64, 2, noise, trial);
            let tol = 1e-6;
            assert_eq!(
                detect_period(&pts, 2, 32, tol),
                brute_force_period(&pts, 2, 32, tol),
                "trial {trial}, p {p}"
            );
        }
    }

    #[test]
    fn requires_two_cycles_and_rejects_nan() {
        // 64 points of period 64 can only be confirmed with 128 points.
        let pts = periodic_sequence(64, 100, 1, 0.0, 3);
        assert_eq!(detect_period(&pts, 1, 64, 1e-12), None);
        let mut pts = periodic_sequence(1, 16, 2, 0.0, 3);
        pts[5] = f64::NAN;
        assert_eq!(detect_period(&pts, 2, 8, 1e-6), None);
        assert!(point_scale(&pts, 2).is_nan());
        assert_eq!(detect_period(&pts, 0, 8, 1e-6), None);
    }

    #[test]
    fn scale_uses_spread_and_magnitude() {
        // A fixed point at 100: spread 0, magnitude 100.
        let pts = vec![100.0; 10];
        assert_eq!(point_scale(&pts, 1), 100.0);
        assert!((tolerance(&pts, 1, 1e-6, 1e-12) - 1e-4).abs() < 1e-18);
        // Points in [-1, 3]: spread 4, magnitude 3.
        let pts = vec![-1.0, 3.0, 0.0];
        assert_eq!(point_scale(&pts, 1), 4.0);
        assert_eq!(tolerance(&[0.0; 4], 2, 1e-6, 1e-9), 1e-9);
    }
}
