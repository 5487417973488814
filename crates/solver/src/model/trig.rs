//! `sin` and `cos` of the forcing phase, together, in two thirds of libm's instructions.
//!
//! The bevel model evaluates one `sin_cos(ω_h τ)` per right-hand side (the higher harmonics follow
//! by recurrence), and DOP853 evaluates 12 right-hand sides per step at 12 different stage times,
//! so the phase cannot be carried from stage to stage. glibc's `sincos` took 142 instructions per
//! call there, 22 % of a step (callgrind, `docs/performance.md`). This version does the same job
//! for the arguments a sweep produces (|x| below 2^20·π/2 ≈ 1.6·10⁶, hundreds of thousands of
//! forcing periods) with a Cody–Waite reduction by π/2 and fdlibm's minimax polynomials on
//! [−π/4, π/4]; larger or non-finite arguments go to the standard library.
//!
//! Accuracy: within 1 ulp of the correctly rounded value, the reduced argument being carried in
//! two parts (absolute error below 10⁻²⁰) (tested against the standard library on seeded
//! random arguments, with the identities `sin² + cos² = 1` and odd/even symmetry). The model only
//! needs absolute accuracy near 10⁻¹⁶, as the forcing is `1 + κ cos(…)`.
//!
//! [`sin_cos_lanes`] is the same function on `L` arguments at once, for the lane-batched model
//! ([`super::lanes`]): it performs, per lane, exactly the floating-point operations of
//! [`sin_cos`] (they share the reduction and the kernels), so every lane's result is bit for bit
//! the scalar one, but it is branch-free in the common path, so the compiler can vectorise it.
//!
//! The coefficients are published constants: the three-part split of π/2 and the kernel
//! polynomials of fdlibm (`e_rem_pio2.c`, `k_sin.c`, `k_cos.c`, Sun Microsystems 1993), the same
//! ones musl and glibc's generic code use.

// The constants keep fdlibm's printed digits, so they can be checked against the source.
#![allow(clippy::excessive_precision)]

/// π/2 in three parts of 33 significant bits each (fdlibm `pio2_1`, `pio2_2`, `pio2_3`), so that
/// `k · PIO2_1` and `k · PIO2_2` are exact for |k| < 2^20, plus the tail of the third.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
const PIO2_2: f64 = 6.077_100_506_303_965_976_6e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_455_8e-21;
const PIO2_3T: f64 = 8.478_427_660_368_899_569_97e-32;

/// Largest |k| for which the reduction above is exact (the products keep 53 bits).
const K_MAX: f64 = 1_048_576.0; // 2^20

/// Rounds to the nearest integer (ties to even) by adding and subtracting 1.5·2^52: SSE2 has no
/// rounding instruction and `f64::round` would be a library call.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// sin kernel on [−π/4, π/4] (fdlibm `__kernel_sin`, |error| < 2^−58 of the polynomial).
const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

/// cos kernel on [−π/4, π/4] (fdlibm `__kernel_cos`, |error| < 2^−58 of the polynomial).
const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// `(sin x, cos x)`.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let kf = (x * std::f64::consts::FRAC_2_PI + ROUND_MAGIC) - ROUND_MAGIC;
    // Also false for NaN: those and the huge arguments take the library's full reduction.
    if kf.is_nan() || kf.abs() >= K_MAX {
        return x.sin_cos();
    }
    let (s, c) = reduced_sin_cos(x, kf);
    match (kf as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `sin` and `cos` of `x − kf·π/2` for the integer `kf` nearest `x·2/π` (|kf| < 2^20): the
/// reduction and the two kernels, shared by [`sin_cos`] and [`sin_cos_lanes`] so that both
/// perform the very same operations.
#[inline(always)]
fn reduced_sin_cos(x: f64, kf: f64) -> (f64, f64) {
    // r + y = x − k·π/2 in two parts: the products k·PIO2_1 and k·PIO2_2 are exact, so is the
    // first difference (Sterbenz), and the second is an exact two-sum; the tail y then lets the
    // kernels round once, as fdlibm's do.
    let r1 = x - kf * PIO2_1;
    let w = kf * PIO2_2;
    let hi = r1 - w;
    let bb = hi - r1;
    let lo = ((r1 - (hi - bb)) + (-w - bb)) - kf * (PIO2_3 + PIO2_3T);
    let r = hi + lo;
    let y = (hi - r) + lo;
    let z = r * r;
    // sin(r + y) ≈ r + r³·p(r²) + y·(1 − r²/2), fdlibm's order of operations, its polynomials
    // by Horner with fused multiply-adds (one rounding per degree; the reduction above stays
    // unfused, its exactness argument needs the separate products).
    let v = z * r;
    let q = z.mul_add(z.mul_add(z.mul_add(z.mul_add(S6, S5), S4), S3), S2);
    let s = r - ((z * (0.5 * y - v * q) - y) - v * S1);
    // cos(r + y) ≈ 1 − r²/2 + r⁴·p(r²) − r·y, with the rounding error of 1 − r²/2 added back.
    let pc = z.mul_add(z.mul_add(z.mul_add(C6, C5), C4), C3);
    let p = z * z * z.mul_add(z.mul_add(pc, C2), C1);
    let hz = 0.5 * z;
    let w1 = 1.0 - hz;
    let c = w1 + (((1.0 - w1) - hz) + (p - r * y));
    (s, c)
}

/// `(sin x[l], cos x[l])` for every lane, each bit for bit [`sin_cos`]`(x[l])`, written for the
/// vectoriser: one straight pass per step over the lanes, the quadrant taken from the bits of
/// the rounding sum, quadrant swaps and sign flips as bit masks. Lanes outside the fast range
/// (|k| ≥ 2^20, NaN, ±∞) are found by one test over all lanes and redone by the scalar
/// function afterwards, a path a sweep essentially never takes.
#[inline(always)]
pub fn sin_cos_lanes<const L: usize>(x: &[f64; L]) -> ([f64; L], [f64; L]) {
    let mut s = [0.0; L];
    let mut c = [0.0; L];
    let mut slow = [false; L];
    for l in 0..L {
        let m = x[l] * std::f64::consts::FRAC_2_PI + ROUND_MAGIC;
        let kf = m - ROUND_MAGIC;
        // The scalar test; the compiler merges it into one unordered compare.
        slow[l] = kf.is_nan() || kf.abs() >= K_MAX;
        let (sr, cr) = reduced_sin_cos(x[l], kf);
        // For |k| < 2^51 the sum m lies in [2^52, 2^53), where the ulp is 1, so its two lowest
        // mantissa bits are k mod 4 (1.5·2^52 is a multiple of 4): the quadrant without a
        // float-to-integer conversion.
        let q = m.to_bits() & 3;
        // Odd quadrants swap sin and cos; sin is negated in quadrants 2, 3 and cos in 1, 2.
        let swap = (q & 1).wrapping_neg();
        let (sb, cb) = (sr.to_bits(), cr.to_bits());
        let sin_bits = (cb & swap) | (sb & !swap);
        let cos_bits = (sb & swap) | (cb & !swap);
        let sin_sign = (q >> 1) << 63;
        let cos_sign = ((q ^ (q >> 1)) & 1) << 63;
        s[l] = f64::from_bits(sin_bits ^ sin_sign);
        c[l] = f64::from_bits(cos_bits ^ cos_sign);
    }
    if slow.iter().fold(false, |a, &b| a | b) {
        fix_slow_lanes(x, &slow, &mut s, &mut c);
    }
    (s, c)
}

/// The rare path of [`sin_cos_lanes`]: the lanes marked `slow` through the scalar function.
#[cold]
#[inline(never)]
fn fix_slow_lanes<const L: usize>(
    x: &[f64; L],
    slow: &[bool; L],
    s: &mut [f64; L],
    c: &mut [f64; L],
) {
    for l in 0..L {
        if slow[l] {
            (s[l], c[l]) = sin_cos(x[l]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::SplitMix64;

    /// Units in the last place between `a` and the reference `b`.
    fn ulps(a: f64, b: f64) -> f64 {
        let ulp = if b == 0.0 {
            f64::MIN_POSITIVE
        } else {
            f64::EPSILON * 2f64.powi(b.abs().log2().floor() as i32)
        };
        (a - b).abs() / ulp
    }

    /// Against the standard library (glibc's sin/cos, correctly rounded in practice) on seeded
    /// random arguments over the ranges a sweep reaches. Near a zero of sin or cos the result is
    /// small and its ulp tiny, so there the absolute error is checked instead: the reduced
    /// argument's own error (< 10⁻²⁰ absolute) is what the value inherits.
    #[test]
    fn matches_the_standard_library_on_random_arguments() {
        let mut rng = SplitMix64::new(0x5EED);
        for &range in &[1.0, std::f64::consts::FRAC_PI_4, 10.0, 1e3, 1e5, 1.6e6] {
            let (mut worst_ulp, mut worst_abs) = (0.0f64, 0.0f64);
            for _ in 0..200_000 {
                let x = rng.symmetric() * range;
                let (s, c) = sin_cos(x);
                let (s0, c0) = x.sin_cos();
                for (v, r) in [(s, s0), (c, c0)] {
                    worst_abs = worst_abs.max((v - r).abs());
                    if r.abs() > 1e-3 {
                        worst_ulp = worst_ulp.max(ulps(v, r));
                    }
                }
            }
            assert!(worst_ulp <= 1.0, "range {range}: {worst_ulp} ulp");
            assert!(
                worst_abs <= 1.2e-16,
                "range {range}: {worst_abs:e} absolute"
            );
        }
    }

    #[test]
    fn identities_and_quadrant_boundaries() {
        let mut rng = SplitMix64::new(7);
        for _ in 0..100_000 {
            let x = rng.symmetric() * 1e4;
            let (s, c) = sin_cos(x);
            assert!((s * s + c * c - 1.0).abs() <= 3.0 * f64::EPSILON, "x = {x}");
            // sin is odd and cos even, bit for bit: the reduction and the kernels are symmetric.
            let (sm, cm) = sin_cos(-x);
            assert_eq!((sm, cm), (-s, c), "x = {x}");
        }
        // Exact values and the switch between quadrants at k·π/2 ± tiny.
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        for k in -40i32..40 {
            let x = k as f64 * std::f64::consts::FRAC_PI_2;
            for dx in [-1e-9, 0.0, 1e-9] {
                let (s, c) = sin_cos(x + dx);
                let (s0, c0) = (x + dx).sin_cos();
                assert!(
                    (s - s0).abs() <= 1.2e-16,
                    "sin at {k}·π/2 {dx:+e}: {s} vs {s0}"
                );
                assert!(
                    (c - c0).abs() <= 1.2e-16,
                    "cos at {k}·π/2 {dx:+e}: {c} vs {c0}"
                );
            }
        }
    }

    #[test]
    fn outside_the_fast_range_defers_to_the_library() {
        for x in [3e6, -1e9, 1e300, f64::MAX] {
            assert_eq!(sin_cos(x), x.sin_cos(), "x = {x}");
        }
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        let (s, c) = sin_cos(f64::INFINITY);
        assert!(s.is_nan() && c.is_nan());
    }

    fn assert_lanes_match<const L: usize>(x: &[f64; L]) {
        let (s, c) = sin_cos_lanes(x);
        for l in 0..L {
            let (s0, c0) = sin_cos(x[l]);
            assert_eq!(
                (s[l].to_bits(), c[l].to_bits()),
                (s0.to_bits(), c0.to_bits()),
                "x = {:e} ({:#x}): lanes ({}, {}) vs scalar ({s0}, {c0})",
                x[l],
                x[l].to_bits(),
                s[l],
                c[l]
            );
        }
    }

    /// The lane version is the scalar one bit for bit on seeded random arguments over the ranges
    /// a sweep reaches (both lane widths the sweep uses).
    #[test]
    fn lanes_match_scalar_bit_for_bit_on_random_arguments() {
        let mut rng = SplitMix64::new(0x1A4E5);
        for &range in &[1.0, std::f64::consts::FRAC_PI_4, 1e3, 1.6e6] {
            for _ in 0..100_000 / 8 {
                let x8: [f64; 8] = std::array::from_fn(|_| rng.symmetric() * range);
                assert_lanes_match(&x8);
                let x4: [f64; 4] = std::array::from_fn(|_| rng.symmetric() * range);
                assert_lanes_match(&x4);
            }
        }
    }

    /// Huge and non-finite arguments mixed with ordinary ones (the slow lanes must be fixed
    /// without disturbing the others), signed zeros, and exact multiples of π/4 and π/2 and their
    /// neighbours, where the quadrant switches and the rounding of k is a tie or nearly one.
    #[test]
    fn lanes_match_scalar_on_special_and_boundary_arguments() {
        let specials = [
            0.0,
            -0.0,
            1e7,
            -1e7,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1.0,
            -2.5,
            1_647_099.0, // just above the fast range: |x·2/π| ≥ 2^20
            1_647_098.0,
            -1_647_099.5,
        ];
        // Every rotation of the specials through the lanes, so each sits beside each.
        for shift in 0..specials.len() {
            let x8: [f64; 8] = std::array::from_fn(|l| specials[(shift + l) % specials.len()]);
            assert_lanes_match(&x8);
            let x4: [f64; 4] = std::array::from_fn(|l| specials[(shift + 3 * l) % specials.len()]);
            assert_lanes_match(&x4);
        }
        // One slow lane among fast ones, in every position.
        for pos in 0..8 {
            let mut x8 = [0.3, -1.2, 7.0, 100.0, -5e5, 2.0, 1e-8, 3.0];
            x8[pos] = f64::NAN;
            assert_lanes_match(&x8);
            x8[pos] = 1e12;
            assert_lanes_match(&x8);
        }
        let mut boundaries = Vec::new();
        for k in -200i32..=200 {
            for base in [std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_2] {
                let x = k as f64 * base;
                boundaries.extend([x, x.next_up(), x.next_down(), x + 1e-9, x - 1e-9]);
            }
        }
        // Near the end of the fast range, |k| ≈ 2^20.
        for k in [1_048_575.0f64, 1_048_576.0, -1_048_575.0, -1_048_576.0] {
            for d in [-0.5, -0.25, 0.0, 0.25, 0.49, 0.5, 0.51] {
                let x = (k + d) * std::f64::consts::FRAC_PI_2;
                boundaries.extend([x, x.next_up(), x.next_down()]);
            }
        }
        for chunk in boundaries.chunks_exact(8) {
            assert_lanes_match::<8>(chunk.try_into().unwrap());
        }
        for chunk in boundaries.chunks_exact(4) {
            assert_lanes_match::<4>(chunk.try_into().unwrap());
        }
    }

    /// The claim the lane version rests on: for |k| < 2^51 the two low bits of the rounding sum
    /// `x·2/π + 1.5·2^52` are `(k as i64) & 3`, k being the rounded value. Checked on random
    /// arguments of every magnitude up to the limit (log-uniform), on every k in −1000..1000
    /// with offsets around the rounding ties, and next to ±2^51.
    #[test]
    fn quadrant_from_the_bits_of_the_rounding_sum() {
        let check = |scaled: f64| {
            let m = scaled + ROUND_MAGIC;
            let kf = m - ROUND_MAGIC;
            assert!(kf.abs() < 2f64.powi(51), "{scaled}");
            assert_eq!(
                m.to_bits() & 3,
                ((kf as i64) & 3) as u64,
                "x·2/π = {scaled}"
            );
        };
        let mut rng = SplitMix64::new(51);
        for _ in 0..200_000 {
            let mag = 2f64.powf(rng.next_f64() * 50.9);
            let x = rng.symmetric() * mag * std::f64::consts::FRAC_PI_2;
            check(x * std::f64::consts::FRAC_2_PI);
        }
        for k in -1000i64..1000 {
            for d in [-0.5, -0.499_999, -0.25, 0.0, 0.25, 0.499_999, 0.5] {
                check(k as f64 + d);
            }
        }
        let edge = 2f64.powi(51);
        for v in [
            edge - 1.0,
            edge - 2.0,
            edge - 3.0,
            edge - 4.5,
            -edge + 1.0,
            -edge + 2.5,
        ] {
            check(v);
        }
    }

    /// An AVX-512 copy of the lane version, as the batched integrator compiles it (also the
    /// function to read in `objdump` to see the vector code); checked where the CPU has the
    /// features, skipped elsewhere.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx512_copy_matches_scalar() {
        #[inline(never)]
        #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
        unsafe fn sin_cos_lanes_avx512(x: &[f64; 8]) -> ([f64; 8], [f64; 8]) {
            sin_cos_lanes(x)
        }
        if !is_x86_feature_detected!("avx512f")
            || !is_x86_feature_detected!("avx512dq")
            || !is_x86_feature_detected!("avx512vl")
        {
            return;
        }
        let mut rng = SplitMix64::new(8);
        for _ in 0..10_000 {
            let x: [f64; 8] = std::array::from_fn(|_| rng.symmetric() * 1e4);
            // SAFETY: the features were detected above.
            let (s, c) = unsafe { sin_cos_lanes_avx512(&x) };
            for l in 0..8 {
                let (s0, c0) = sin_cos(x[l]);
                assert_eq!(
                    (s[l].to_bits(), c[l].to_bits()),
                    (s0.to_bits(), c0.to_bits())
                );
            }
        }
    }
}
