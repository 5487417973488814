//! This core's measured floating-point peak, the denominator of the arithmetic floor
//! (docs/performance.md, section 3): independent chains of fused multiply-adds (what the step
//! loops' explicit `mul_add`s compile to), and of separate multiplies and adds (what code
//! without them gets: Rust never contracts `a·b + c`, which keeps every result bit-identical
//! across kernel copies), at each register width.
//!
//! Why measure instead of taking the data sheet: a virtual core may not run two 512-bit FMA
//! units at full clock, and the floor should be what this core can do.
//!
//! Each kernel keeps 16 independent accumulators (more than latency × ports on any current
//! x86 core), so the loop is bound by issue throughput, not by latency. Prints GFLOP/s
//! (an FMA is 2 FLOPs) for each variant the CPU supports.
//!
//! `cargo bench --bench peak` (its AVX-512 intrinsics are why the project needs Rust 1.89)

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};

/// Iterations per kernel call.
const ITERS: usize = 1 << 16;
/// Independent accumulators per kernel.
const ACC: usize = 16;

/// Scalar: `acc = acc·a + b` fused, 16 chains (compiled where FMA is enabled: otherwise
/// `mul_add` is a library call).
#[inline(always)]
fn scalar_fma(a: f64, b: f64) -> f64 {
    let mut acc = [1.0f64; ACC];
    for _ in 0..ITERS {
        for x in &mut acc {
            *x = x.mul_add(a, b);
        }
    }
    acc.iter().sum()
}

/// The vector kernels, written with intrinsics: left to the auto-vectoriser, the same loops
/// over `[[f64; W]; ACC]` ran 8–18× slower than these.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{ACC, ITERS};
    use std::arch::x86_64::*;

    /// Scalar FMA.
    #[target_feature(enable = "fma")]
    pub fn scalar_fma(a: f64, b: f64) -> f64 {
        super::scalar_fma(a, b)
    }

    /// AVX2 + FMA: 4 lanes per register, 16 chains of `vfmadd`.
    #[target_feature(enable = "avx2,fma")]
    pub fn avx2_fma(a: f64, b: f64) -> f64 {
        let (va, vb) = (_mm256_set1_pd(a), _mm256_set1_pd(b));
        let mut acc = [_mm256_set1_pd(1.0); ACC];
        for _ in 0..ITERS {
            for x in &mut acc {
                *x = _mm256_fmadd_pd(*x, va, vb);
            }
        }
        sum4(
            acc.iter()
                .fold(_mm256_setzero_pd(), |s, &x| _mm256_add_pd(s, x)),
        )
    }

    /// AVX2: separate multiplies and adds, 8 chains of each (independent of one another).
    #[target_feature(enable = "avx2,fma")]
    pub fn avx2_mul_add(a: f64, b: f64) -> f64 {
        let (va, vb) = (_mm256_set1_pd(a), _mm256_set1_pd(b));
        let mut m = [_mm256_set1_pd(1.0); ACC / 2];
        let mut s = [_mm256_set1_pd(1.0); ACC / 2];
        for _ in 0..ITERS {
            for (x, y) in m.iter_mut().zip(s.iter_mut()) {
                *x = _mm256_mul_pd(*x, va);
                *y = _mm256_add_pd(*y, vb);
            }
        }
        sum4(
            m.iter()
                .chain(&s)
                .fold(_mm256_setzero_pd(), |t, &x| _mm256_add_pd(t, x)),
        )
    }

    #[target_feature(enable = "avx2")]
    fn sum4(v: __m256d) -> f64 {
        let mut out = [0.0; 4];
        // SAFETY: `out` has room for the 4 doubles of `v`.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
        out.iter().sum()
    }

    /// AVX-512: 8 lanes per register, 16 chains of `vfmadd`.
    #[target_feature(enable = "avx512f")]
    pub fn avx512_fma(a: f64, b: f64) -> f64 {
        let (va, vb) = (_mm512_set1_pd(a), _mm512_set1_pd(b));
        let mut acc = [_mm512_set1_pd(1.0); ACC];
        for _ in 0..ITERS {
            for x in &mut acc {
                *x = _mm512_fmadd_pd(*x, va, vb);
            }
        }
        _mm512_reduce_add_pd(
            acc.iter()
                .fold(_mm512_setzero_pd(), |s, &x| _mm512_add_pd(s, x)),
        )
    }

    /// AVX-512: separate multiplies and adds, 8 chains of each.
    #[target_feature(enable = "avx512f")]
    pub fn avx512_mul_add(a: f64, b: f64) -> f64 {
        let (va, vb) = (_mm512_set1_pd(a), _mm512_set1_pd(b));
        let mut m = [_mm512_set1_pd(1.0); ACC / 2];
        let mut s = [_mm512_set1_pd(1.0); ACC / 2];
        for _ in 0..ITERS {
            for (x, y) in m.iter_mut().zip(s.iter_mut()) {
                *x = _mm512_mul_pd(*x, va);
                *y = _mm512_add_pd(*y, vb);
            }
        }
        let t = m
            .iter()
            .chain(&s)
            .fold(_mm512_setzero_pd(), |t, &x| _mm512_add_pd(t, x));
        _mm512_reduce_add_pd(t)
    }
}

/// A kernel, its FLOPs per call, and whether this CPU runs it.
struct Variant {
    name: &'static str,
    flops: f64,
    run: fn(f64, f64) -> f64,
    available: bool,
}

fn variants() -> Vec<Variant> {
    let per = (ITERS * ACC) as f64;
    #[allow(unused_mut)]
    let mut v = Vec::new();
    #[cfg(not(target_arch = "x86_64"))]
    v.push(Variant {
        name: "scalar fma",
        flops: 2.0 * per,
        run: scalar_fma,
        available: cfg!(target_feature = "fma"),
    });
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY (all): called only when `available`, i.e. the CPU has the features.
        v.push(Variant {
            name: "scalar fma",
            flops: 2.0 * per,
            run: |a, b| unsafe { x86::scalar_fma(a, b) },
            available: is_x86_feature_detected!("fma"),
        });
        let avx2 = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
        let avx512 = is_x86_feature_detected!("avx512f");
        v.push(Variant {
            name: "avx2 fma",
            flops: 2.0 * 4.0 * per,
            run: |a, b| unsafe { x86::avx2_fma(a, b) },
            available: avx2,
        });
        v.push(Variant {
            name: "avx2 mul+add",
            flops: 4.0 * per,
            run: |a, b| unsafe { x86::avx2_mul_add(a, b) },
            available: avx2,
        });
        v.push(Variant {
            name: "avx512 fma",
            flops: 2.0 * 8.0 * per,
            run: |a, b| unsafe { x86::avx512_fma(a, b) },
            available: avx512,
        });
        v.push(Variant {
            name: "avx512 mul+add",
            flops: 8.0 * per,
            run: |a, b| unsafe { x86::avx512_mul_add(a, b) },
            available: avx512,
        });
    }
    v
}

fn bench_peak(c: &mut Criterion) {
    let mut group = c.benchmark_group("peak");
    for v in variants() {
        if !v.available {
            // Without the target feature, `mul_add` is a library call: not a peak.
            println!("{}: not available here", v.name);
            continue;
        }
        let mut best = f64::INFINITY;
        group.bench_function(v.name, |bch| {
            bch.iter_custom(|iters| {
                let t = Instant::now();
                for _ in 0..iters {
                    // a < 1 and a small b keep the accumulators bounded and normal.
                    black_box((v.run)(black_box(0.999_999), black_box(1e-6)));
                }
                let d = t.elapsed();
                best = best.min(d.as_secs_f64() / iters as f64);
                d
            })
        });
        println!(
            "{}: {:.1} GFLOP/s (best call)",
            v.name,
            v.flops / best / 1e9
        );
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    targets = bench_peak
}
criterion_main!(benches);
