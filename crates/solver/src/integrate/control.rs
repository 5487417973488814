//! `x^e` for the DOP853 step control, the same bits on every x86-64 and for every lane.
//!
//! After each attempted step the controller takes `err^−EXPO` and `err_old^BETA`
//! ([`super::dop853`]). libm's `pow` was ~7 % of the batched step loop, called per lane and out
//! of line, and glibc picks an FMA or a non-FMA variant at run time, so its last bit is not
//! promised to be the same on every machine. This version uses only IEEE additions,
//! multiplications and one division, in a fixed order (Rust does not contract them into FMAs),
//! so its result is a function of the arguments alone, and [`pow_pos_lanes`] does per lane
//! exactly the operations of [`pow_pos`] while the compiler vectorises it.
//!
//! Method, `x = 2^k·m` with `m ∈ [√½, √2)` taken from the bits:
//! - `ln m = f − f²/2 + s·(f²/2 + R(s²))`, `f = m − 1` (exact), `s = f/(2 + f)`, with the
//!   degree-14 minimax `R` of fdlibm's `e_log.c` (Sun Microsystems 1993; |error| ≤ 2^−58.45 on
//!   `|s| ≤ 0.1716`). `ln x = b + lo`: `b = k·ln2_hi + f − f²/2` rounded (`f²/2` exact by
//!   Dekker's product, `ln2` split as in fdlibm so that `k·ln2_hi` is exact), and
//!   `lo = s·(f²/2 + R) +` the rounding errors and `k·ln2_lo`, |lo| < 0.02. A plain double
//!   `ln x` would lose up to |ln x|·2^−53 absolute, i.e. 10⁻¹³ relative in the result.
//! - `y = e·(b + lo) = y_hi + y_lo`, the product `e·b` exact by Dekker's splitting (Dekker 1971,
//!   "A floating-point technique for extending the available precision"), not an FMA:
//!   `mul_add` is a library call on plain x86-64.
//! - `exp(y) = 2^j·exp(r + c)`, `j` nearest to `y_hi/ln2`, `r + c = y − j·ln2` exactly up to
//!   10⁻¹⁸ (two-part `ln2`, `y_hi − j·ln2_hi` exact by Sterbenz as in fdlibm's `e_exp.c`),
//!   |c| ≤ ulp(r)/2, |r| ≤ ln2/2 + 0.02·|e| ≤ 0.4 (else the cold path). `exp(r)` by its Taylor
//!   polynomial of degree 14 (remainder below 8.2·10⁻¹⁹ relative), `1 + r` added exactly;
//!   `2^j` built from the bits. `b` and `j` do not wait for the division, and both polynomials
//!   are in Estrin's form, because the scalar integrator waits for this value after each step.
//!
//! Accuracy (error analysis, the terms' rounding errors bounded one by one): the final rounding
//! 0.5 ulp; the rest of `exp` below 3·10⁻¹⁷ relative (0.27 ulp); `ln x` off by less than
//! 1.2·10⁻¹⁷ absolute, which the result inherits times |e| (0.11·|e| ulp). So below
//! 0.77 + 0.11·|e| ulp: faithful (below 1 ulp) for |e| ≤ 2. Measured worst over 2·10⁷ seeded
//! random x in [10⁻¹⁵⁰, 10¹⁵⁰] against exactly known powers: 0.67 ulp for e = 2, 0.59 for
//! e = ½, 0.62 for e = −1, 0 for e = 1; within 1 ulp of glibc's `pow` everywhere sampled and
//! bit-identical to it for ~98.7 % of arguments (tests below).
//!
//! Special cases: `+0` with `e > 0` gives `+0` in the fast path (idle lanes have `err = 0`).
//! Everything else outside "x positive normal, |y| ≤ 708" — subnormal, infinite, NaN or negative
//! `x`, results that would overflow or be subnormal, non-finite or huge `e` — goes to a `#[cold]`
//! call of `f64::powf`, so those agree with the standard library by construction.

// The fdlibm constants keep their printed digits, so they can be checked against the source.
#![allow(clippy::excessive_precision)]

/// fdlibm's `e_log.c` polynomial `R(z) ≈ Lg1·z + … + Lg7·z^7`, `z = s²` (hex words there:
/// 3FE55555 55555593 … 3FC2F112 DF3E5244, checked in the tests).
const LG1: f64 = 6.666666666666735130e-01;
const LG2: f64 = 3.999999999940941908e-01;
const LG3: f64 = 2.857142874366239149e-01;
const LG4: f64 = 2.222219843214978396e-01;
const LG5: f64 = 1.818357216161805012e-01;
const LG6: f64 = 1.531383769920937332e-01;
const LG7: f64 = 1.479819860511658591e-01;

/// `ln 2` in two parts (fdlibm `ln2_hi`, `ln2_lo`): `ln2_hi` has 32 significant bits, so
/// `n·LN2_HI` is exact for |n| < 2^21.
const LN2_HI: f64 = 6.93147180369123816490e-01;
const LN2_LO: f64 = 1.90821492927058770002e-10;

/// Rounds to the nearest integer by adding and subtracting 1.5·2^52 (SSE2 has no rounding
/// instruction); in `[2^52, 2^53)` the ulp is 1, so the sum's low bits hold the integer.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;
const ROUND_MAGIC_BITS: u64 = 0x4338_0000_0000_0000;

/// Bits of the double nearest `√½` (0x3FE6A09E667F3BCD): the reduction's lower end for `m`.
const SQRT_HALF_BITS: u64 = 0x3FE6_A09E_667F_3BCD;

/// Largest |y| of the fast path: `2^j` and `2^j·exp(r)` stay normal for |j| ≤ 1021.
const Y_MAX: f64 = 708.0;

/// Largest |r| of the fast path, where the polynomial of `exp` keeps its accuracy; exceeded
/// only for |e| > 2.6.
const R_MAX: f64 = 0.4;

/// Dekker's splitting constant `2^27 + 1`.
const SPLIT: f64 = 134_217_729.0;

/// `1/n!` for `n = 3 … 14`: exact integers, one correctly rounded division each.
const INV_FACT: [f64; 12] = [
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5_040.0,
    1.0 / 40_320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
    1.0 / 87_178_291_200.0,
];

/// The exponent and its Dekker halves, computed once per call (once for all lanes).
#[derive(Clone, Copy)]
struct Exponent {
    e: f64,
    hi: f64,
    lo: f64,
}

impl Exponent {
    #[inline(always)]
    fn new(e: f64) -> Self {
        let (hi, lo) = split(e);
        Exponent { e, hi, lo }
    }
}

/// `a = hi + lo` with `hi` holding the upper 26 bits (exact unless `SPLIT·a` overflows).
#[inline(always)]
fn split(a: f64) -> (f64, f64) {
    let c = SPLIT * a;
    let hi = c - (c - a);
    (hi, a - hi)
}

/// The rounding error `a·b − p` of `p = fl(a·b)`, exact (Dekker), `a = a_hi + a_lo` split.
#[inline(always)]
fn prod_err(a_hi: f64, a_lo: f64, b: f64, p: f64) -> f64 {
    let (b_hi, b_lo) = split(b);
    ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
}

/// `a·b = p + err` exactly (Dekker's product), barring overflow.
#[inline(always)]
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    let (a_hi, a_lo) = split(a);
    (p, prod_err(a_hi, a_lo, b, p))
}

/// `a + b = s + err` exactly, given `a = 0` or exponent(a) ≥ exponent(b) (Dekker's fast
/// two-sum).
#[inline(always)]
fn fast_two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    (s, b - (s - a))
}

/// `a + b = s + err` exactly, any order of magnitude (Knuth's two-sum).
#[inline(always)]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// The common path of [`pow_pos`] and [`pow_pos_lanes`], branch-free: `x^e` and whether the
/// lane must be redone by the library (the value is then meaningless but finite or NaN, never
/// a panic).
#[inline(always)]
fn pow_kernel(x: f64, e: Exponent) -> (f64, bool) {
    let bits = x.to_bits();
    // Positive, normal and finite in one unsigned compare (negative x wraps to a huge value).
    let normal = bits.wrapping_sub(0x0010_0000_0000_0000) < 0x7FE0_0000_0000_0000;
    let zero = (bits == 0) & (e.e > 0.0);

    // x = 2^k·m, m ∈ [√½, √2): subtracting √½'s bits carries into the exponent field exactly
    // when m would be ≥ √2 (or borrows when below √½·2^k); k is the arithmetic shift.
    let k = (bits.wrapping_sub(SQRT_HALF_BITS) as i64) >> 52;
    let m = f64::from_bits(bits.wrapping_sub((k as u64) << 52));
    // k as a double without an integer conversion: 1.5·2^52 + k has k in its low bits.
    let kf = f64::from_bits(ROUND_MAGIC_BITS.wrapping_add(k as u64)) - ROUND_MAGIC;

    // ln m = f − hfsq + s·(hfsq + R), as fdlibm, but with f kept apart as the leading part.
    let f = m - 1.0;
    let s = f / (2.0 + f);
    // R(z) = z·(LG1 + LG2·z + … + LG7·z⁶), in Estrin's scheme (shorter chain than fdlibm's).
    let z = s * s;
    let z2 = z * z;
    let z4 = z2 * z2;
    let rz = z * (((LG1 + z * LG2) + z2 * (LG3 + z * LG4)) + z4 * ((LG5 + z * LG6) + z2 * LG7));
    // hfsq = f²/2 exactly, as hf + hf_lo (0.5·f is exact); what is left, s·(hfsq + R), is
    // below 0.02, so its rounding costs little.
    let (hf, hf_lo) = two_prod(f, 0.5 * f);

    // ln x = b + lo: b = k·ln2_hi + f − hf rounded, which does not wait for the division, and
    // lo = s·(hf + R) + the small terms, |lo| < 0.02.
    let (a, a_err) = two_sum(kf * LN2_HI, f);
    let (b, b_err) = two_sum(a, -hf);
    let early = (a_err + b_err) + (kf * LN2_LO - hf_lo);
    let lo = early + s * (hf + rz);

    // y = e·ln x = y_hi + y_lo, the product e·b exact (Dekker); |y_lo| < 0.02·|e|.
    let y_hi = e.e * b;
    let y_lo = prod_err(e.hi, e.lo, b, y_hi) + e.e * lo;

    // exp(y) = 2^j·exp(r + c): j nearest y_hi/ln2, so the reduction does not wait for lo either;
    // y_hi − j·ln2_hi is exact (Sterbenz), and r + c = y − j·ln2 with |c| ≤ ulp(r)/2 and
    // |r| ≤ ln2/2 + 0.02·|e| (checked against R_MAX).
    let jm = y_hi * std::f64::consts::LOG2_E + ROUND_MAGIC;
    let jf = jm - ROUND_MAGIC;
    let (r0, r0_err) = two_sum(y_hi - jf * LN2_HI, -(jf * LN2_LO));
    let (r, c) = two_sum(r0, y_lo + r0_err);
    // exp(r + c) = 1 + r + r²/2 + r³·q(r) + c·(1 + r) + O(c²), the 1 + r exactly, then the
    // terms from the smallest up.
    let r2 = r * r;
    let tail = (r2 * r) * exp_tail(r) + c * (1.0 + r);
    let (one_r, one_r_err) = fast_two_sum(1.0, r);
    let exp_r = one_r + (one_r_err + (0.5 * r2 + tail));
    // 2^j from the low bits of the rounding sum (|j| ≤ 1021 on the fast path).
    let j = jm.to_bits().wrapping_sub(ROUND_MAGIC_BITS);
    let scale = f64::from_bits(j.wrapping_add(1023) << 52);
    let value = exp_r * scale;

    // NaN-safe: y_hi NaN fails the first test, y_lo non-finite (huge e) makes r fail the second.
    let fast = normal & (y_hi.abs() <= Y_MAX) & (r.abs() <= R_MAX);
    // +0 where x is +0, as a select on the bits.
    let keep = (!zero as u64).wrapping_neg();
    (f64::from_bits(value.to_bits() & keep), !(fast | zero))
}

/// `q(r) = Σ_{i<12} r^i/(i + 3)!`, so that `exp(r) = 1 + r + r²/2 + r³·q(r)` to 8.2·10⁻¹⁹
/// relative on |r| ≤ 0.4 (the Taylor remainder). In Estrin's scheme (pairs, then r², r⁴, r⁸),
/// a third of Horner's dependency chain: the scalar integrator waits for this value after each
/// step. Its rounding errors are multiplied by r³ < 0.065.
#[inline(always)]
fn exp_tail(r: f64) -> f64 {
    let c = &INV_FACT;
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p0 = c[0] + r * c[1];
    let p1 = c[2] + r * c[3];
    let p2 = c[4] + r * c[5];
    let p3 = c[6] + r * c[7];
    let p4 = c[8] + r * c[9];
    let p5 = c[10] + r * c[11];
    let q0 = p0 + r2 * p1;
    let q1 = p2 + r2 * p3;
    let q2 = p4 + r2 * p5;
    (q0 + r4 * q1) + r8 * q2
}

/// The rare path: the standard library.
#[cold]
#[inline(never)]
fn pow_slow(x: f64, e: f64) -> f64 {
    x.powf(e)
}

/// `x^e` for `x ≥ 0`, faithfully rounded for |e| ≤ 2 (see the module docs); the same bits as
/// [`pow_pos_lanes`]. Arguments outside the fast path give `x.powf(e)`.
#[inline(always)]
pub(crate) fn pow_pos(x: f64, e: f64) -> f64 {
    let (v, slow) = pow_kernel(x, Exponent::new(e));
    if slow {
        pow_slow(x, e)
    } else {
        v
    }
}

/// `x[l]^e` for every lane, each bit for bit [`pow_pos`]`(x[l], e)`: one straight pass over
/// the lanes for the vectoriser, the lanes outside the fast path found by one test and redone
/// by the library afterwards.
#[inline(always)]
pub(crate) fn pow_pos_lanes<const L: usize>(x: &[f64; L], e: f64) -> [f64; L] {
    let ex = Exponent::new(e);
    let mut out = [0.0; L];
    let mut slow = [false; L];
    for l in 0..L {
        (out[l], slow[l]) = pow_kernel(x[l], ex);
    }
    if slow.iter().fold(false, |a, &b| a | b) {
        fix_slow_lanes(x, e, &slow, &mut out);
    }
    out
}

/// The rare path of [`pow_pos_lanes`]: the lanes marked `slow` through the library.
#[cold]
#[inline(never)]
fn fix_slow_lanes<const L: usize>(x: &[f64; L], e: f64, slow: &[bool; L], out: &mut [f64; L]) {
    for l in 0..L {
        if slow[l] {
            out[l] = x[l].powf(e);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::dop853::{BETA, EXPO};
    use crate::random::SplitMix64;

    /// The ulp of `t`'s binade (the spacing of the doubles just above |t|).
    fn ulp_of(t: f64) -> f64 {
        let t = t.abs();
        f64::from_bits(t.to_bits() + 1) - t
    }

    /// Error of `v` in ulps of the exact value `t + dt` (`|dt|` at most ~ulp(t)).
    fn ulp_error(v: f64, t: f64, dt: f64) -> f64 {
        ((v - t) - dt).abs() / ulp_of(t)
    }

    /// Log-uniform in `[lo, hi]`.
    fn log_uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
        (lo.ln() + rng.next_f64() * (hi.ln() - lo.ln())).exp()
    }

    /// The step control's exponents and a few others, negative and above 1 included.
    const EXPONENTS: [f64; 8] = [EXPO, -EXPO, BETA, 0.5, 0.125, 2.0, 1.0, -0.7];

    /// Against exactly known values: for e = 2, 1/2, −1 and 1 the true `x^e` is `x·x`, `√x`,
    /// `1/x`, `x`, whose correctly rounded value `t` is an IEEE operation and whose rounding
    /// residual `dt` follows exactly from Dekker's product, so the error is measured in
    /// fractions of an ulp. The bound is the method's: faithful rounding, below
    /// 0.77 + 0.11·|e| < 1 ulp for |e| ≤ 2 (module docs).
    #[test]
    fn faithful_against_exactly_known_powers() {
        const N_EXACT: usize = 400_000;
        let mut rng = SplitMix64::new(0xFA17);
        let mut worst = [0.0f64; 4];
        for i in 0..N_EXACT {
            // x² must stay in range: |ln x| ≤ 354.
            let x = if i % 2 == 0 {
                log_uniform(&mut rng, 1e-150, 1e150)
            } else {
                log_uniform(&mut rng, 1e-20, 1e3)
            };
            let (sq, sq_err) = two_prod(x, x);
            let rt = x.sqrt();
            let (p, pe) = two_prod(rt, rt);
            let rt_err = ((x - p) - pe) / (2.0 * rt);
            let inv = 1.0 / x;
            let (p, pe) = two_prod(x, inv);
            let inv_err = ((1.0 - p) - pe) / x;
            let cases = [
                (pow_pos(x, 2.0), sq, sq_err),
                (pow_pos(x, 0.5), rt, rt_err),
                (pow_pos(x, -1.0), inv, inv_err),
                (pow_pos(x, 1.0), x, 0.0),
            ];
            for (w, (v, t, dt)) in worst.iter_mut().zip(cases) {
                *w = w.max(ulp_error(v, t, dt));
            }
        }
        eprintln!(
            "worst ulp error: e=2 {}, e=1/2 {}, e=-1 {}, e=1 {}",
            worst[0], worst[1], worst[2], worst[3]
        );
        for (w, e) in worst.iter().zip([2.0, 0.5, -1.0, 1.0]) {
            assert!(*w < 1.0, "e = {e}: {w} ulp");
        }
    }

    /// Against glibc's `pow` (|error| ≤ 0.52 ulp, per the comment of its `e_pow.c`) on seeded
    /// random arguments over the whole normal range and over the range `err` takes: both are
    /// within 1 + 0.52 ulp of each other, so below 2 ulp of the reference, and in particular
    /// within 10⁻¹⁵ relative as the step control requires.
    #[test]
    fn matches_powf_on_random_arguments() {
        let mut rng = SplitMix64::new(0xC017);
        for &(lo, hi) in &[(1e-300, 1e300), (1e-20, 1e3)] {
            for &e in &EXPONENTS {
                let (mut worst, mut same) = (0.0f64, 0u32);
                let n = 100_000;
                for _ in 0..n {
                    let x = log_uniform(&mut rng, lo, hi);
                    let (v, r) = (pow_pos(x, e), x.powf(e));
                    same += u32::from(v == r);
                    // Overflow, underflow and subnormal results are the library's own.
                    if r.is_normal() && r.abs() < f64::MAX {
                        worst = worst.max(ulp_error(v, r, 0.0));
                        assert!(((v - r) / r).abs() < 1e-15, "{x:e}^{e}: {v:e} vs {r:e}");
                    } else {
                        assert_eq!(v.to_bits(), r.to_bits(), "{x:e}^{e}");
                    }
                }
                eprintln!(
                    "[{lo:e}, {hi:e}] e = {e}: worst {worst} ulp from powf, {:.2} % identical",
                    100.0 * same as f64 / n as f64
                );
                assert!(worst < 2.0, "[{lo:e}, {hi:e}] e = {e}: {worst} ulp");
            }
        }
    }

    /// Identities the reduction keeps exactly: x^0 = 1 and 1^e = 1 (the logarithm is 0, so
    /// is r), x^1 within 1 ulp, and (2^k)^(2^−p) = 2^(k/2^p) exactly (m = 1 and y is a multiple
    /// of ln2_hi + ln2_lo that the exp reduction removes without remainder).
    #[test]
    fn exact_identities() {
        let mut rng = SplitMix64::new(3);
        for _ in 0..100_000 {
            let x = log_uniform(&mut rng, 1e-300, 1e300);
            assert_eq!(pow_pos(x, 0.0), 1.0, "{x:e}^0");
            let v = pow_pos(x, 1.0);
            assert!(v.to_bits().abs_diff(x.to_bits()) <= 1, "{x:e}^1 = {v:e}");
        }
        for &e in &EXPONENTS {
            assert_eq!(pow_pos(1.0, e), 1.0, "1^{e}");
        }
        for p in 1..=3 {
            let d = 1i32 << p;
            let e = 1.0 / d as f64;
            for k in (-1022..=1023).filter(|k| k % d == 0) {
                let want = 2f64.powi(k / d);
                assert_eq!(pow_pos(2f64.powi(k), e), want, "(2^{k})^(1/{d})");
            }
        }
    }

    /// The polynomial and split constants are fdlibm's intended values (the hex words printed
    /// next to them in `e_log.c`), and the decomposition constants are what they claim.
    #[test]
    fn constants_are_the_published_bit_patterns() {
        let want: [(f64, u64); 9] = [
            (LG1, 0x3FE55555_55555593),
            (LG2, 0x3FD99999_9997FA04),
            (LG3, 0x3FD24924_94229359),
            (LG4, 0x3FCC71C5_1D8E78AF),
            (LG5, 0x3FC74664_96CB03DE),
            (LG6, 0x3FC39A09_D078C69F),
            (LG7, 0x3FC2F112_DF3E5244),
            (LN2_HI, 0x3FE62E42_FEE00000),
            (LN2_LO, 0x3DEA39EF_35793C76),
        ];
        for (v, bits) in want {
            assert_eq!(v.to_bits(), bits, "{v:e}");
        }
        assert_eq!(SQRT_HALF_BITS, std::f64::consts::FRAC_1_SQRT_2.to_bits());
        assert_eq!(ROUND_MAGIC_BITS, ROUND_MAGIC.to_bits());
        // ln2_hi has at most 32 significant bits, so k·ln2_hi is exact for |k| < 2^21.
        assert_eq!(LN2_HI.to_bits() & ((1 << 21) - 1), 0);
        assert!(((LN2_HI + LN2_LO) - std::f64::consts::LN_2).abs() <= f64::EPSILON / 4.0);
    }

    /// Monotone in x (non-decreasing for e > 0, non-increasing for e < 0, as the step control's
    /// `err^−EXPO`): on sorted random arguments, and through the places
    /// where the method changes branch (m's reduction at √½·2^k, binades, and a change of j in
    /// the exp reduction, where y crosses (j + ½)·ln2), stepping x by enough ulps that the
    /// true value moves by at least 4 ulps, so that any error below 1 ulp keeps the order: a
    /// wrong k, j or missing term shows as a jump.
    #[test]
    fn monotone_in_x() {
        let mut rng = SplitMix64::new(11);
        for &e in &EXPONENTS {
            // `sg·x^e` is increasing in x.
            let sg = e.signum();
            let mut x: Vec<f64> = (0..50_000)
                .map(|_| log_uniform(&mut rng, 1e-20, 1e3))
                .collect();
            x.sort_by(f64::total_cmp);
            for w in x.windows(2) {
                assert!(
                    sg * pow_pos(w[0], e) <= sg * pow_pos(w[1], e),
                    "{:e}, {:e}, e = {e}",
                    w[0],
                    w[1]
                );
            }
            let stride = (8.0 / e.abs()).ceil() as u64;
            let mut centres = vec![];
            for k in [-60, -1, 0, 1, 40] {
                let p2 = 2f64.powi(k);
                centres.push(p2);
                centres.push(std::f64::consts::FRAC_1_SQRT_2 * p2);
            }
            // x where e·ln x = (j + ½)·ln2.
            for j in [-30, -1, 0, 1, 5] {
                centres.push(((j as f64 + 0.5) * std::f64::consts::LN_2 / e).exp());
            }
            for c in centres {
                let bits = c.to_bits();
                let mut prev = f64::NEG_INFINITY;
                for i in 0..200u64 {
                    let xi = f64::from_bits(bits - 100 * stride + i * stride);
                    let v = sg * pow_pos(xi, e);
                    assert!(
                        v > prev,
                        "around {c:e}, e = {e}: {xi:e} gives {v:e} after {prev:e}"
                    );
                    prev = v;
                }
            }
        }
    }

    /// Arguments where the fast path ends and the library takes over, plus the reduction's
    /// boundaries, for the lane tests and the special-case test.
    fn special_arguments() -> Vec<f64> {
        let sqrt_half = std::f64::consts::FRAC_1_SQRT_2.to_bits();
        let sqrt2_edge = (2.0 * std::f64::consts::FRAC_1_SQRT_2).to_bits();
        vec![
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            f64::from_bits(f64::MIN_POSITIVE.to_bits() - 1),
            1e-310,
            5e-324,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
            1.0,
            f64::from_bits(1.0f64.to_bits() - 1),
            f64::from_bits(1.0f64.to_bits() + 1),
            f64::from_bits(sqrt_half - 1),
            f64::from_bits(sqrt_half),
            f64::from_bits(sqrt_half + 1),
            f64::from_bits(sqrt2_edge - 1),
            f64::from_bits(sqrt2_edge),
            f64::from_bits(sqrt2_edge + 1),
            2.0,
            0.5,
            -1.0,
            -2.5,
            1e-20,
            1e3,
            1e300,
            1e-300,
        ]
    }

    const SPECIAL_EXPONENTS: [f64; 10] = [
        EXPO,
        BETA,
        0.0,
        -0.0,
        1.0,
        -0.7,
        1e305,
        f64::INFINITY,
        f64::NAN,
        2.0,
    ];

    /// Where the step control can meet them, special arguments agree with `f64::powf`; the
    /// others are the library's by construction (the cold path), checked here too.
    #[test]
    fn special_cases_agree_with_the_library() {
        for x in special_arguments() {
            for e in SPECIAL_EXPONENTS {
                let (v, r) = (pow_pos(x, e), x.powf(e));
                if r.is_nan() {
                    assert!(v.is_nan(), "{x:e}^{e}: {v:e}");
                } else if r == 0.0 || !r.is_normal() || r.abs() == f64::MAX {
                    assert_eq!(v.to_bits(), r.to_bits(), "{x:e}^{e}");
                } else {
                    assert!(ulp_error(v, r, 0.0) < 2.0, "{x:e}^{e}: {v:e} vs {r:e}");
                }
            }
        }
        assert_eq!(pow_pos(0.0, EXPO).to_bits(), 0);
        assert_eq!(pow_pos(f64::INFINITY, EXPO), f64::INFINITY);
        assert!(pow_pos(f64::NAN, BETA).is_nan());
        // Overflow and underflow of the result.
        assert_eq!(pow_pos(1e300, 2.0), f64::INFINITY);
        assert_eq!(pow_pos(1e-300, 2.0), 0.0);
    }

    fn assert_lanes_match<const L: usize>(x: &[f64; L], e: f64) {
        let v = pow_pos_lanes(x, e);
        for l in 0..L {
            assert_eq!(v[l].to_bits(), pow_pos(x[l], e).to_bits(), "{:e}^{e}", x[l]);
        }
    }

    #[test]
    fn lanes_match_scalar_bit_for_bit() {
        let mut rng = SplitMix64::new(5);
        for _ in 0..20_000 {
            let x: [f64; 8] = std::array::from_fn(|_| log_uniform(&mut rng, 1e-300, 1e300));
            for e in [EXPO, BETA] {
                assert_lanes_match(&x, e);
            }
            let x3: [f64; 3] = std::array::from_fn(|_| log_uniform(&mut rng, 1e-20, 1e3));
            assert_lanes_match(&x3, EXPO);
        }
        // Special lanes among ordinary ones, in every position.
        let specials = special_arguments();
        for e in SPECIAL_EXPONENTS {
            for chunk in specials.chunks(8) {
                let mut x = [0.3; 8];
                x[..chunk.len()].copy_from_slice(chunk);
                assert_lanes_match(&x, e);
                x.reverse();
                assert_lanes_match(&x, e);
            }
        }
    }

    /// An AVX-512 copy of the lane version, as the batched integrator compiles it (and the
    /// function to read in `objdump` for the vector code); skipped where the CPU lacks it.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx512_copy_matches_scalar() {
        #[inline(never)]
        #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
        unsafe fn pow_pos_lanes_avx512(x: &[f64; 8], e: f64) -> [f64; 8] {
            pow_pos_lanes(x, e)
        }
        if !is_x86_feature_detected!("avx512f")
            || !is_x86_feature_detected!("avx512dq")
            || !is_x86_feature_detected!("avx512vl")
        {
            return;
        }
        let mut rng = SplitMix64::new(8);
        let specials = special_arguments();
        for i in 0..20_000 {
            let mut x: [f64; 8] = std::array::from_fn(|_| log_uniform(&mut rng, 1e-300, 1e300));
            x[i % 8] = specials[i % specials.len()];
            for e in [EXPO, BETA] {
                // SAFETY: the features were detected above.
                let v = unsafe { pow_pos_lanes_avx512(&x, e) };
                for l in 0..8 {
                    assert_eq!(v[l].to_bits(), pow_pos(x[l], e).to_bits(), "{:e}^{e}", x[l]);
                }
            }
        }
    }
}
