//! One right-hand-side evaluation of the paper's bevel gear model (ns per evaluation).
//!
//! The state is taken on the attractor (after 200 forcing periods from rest at ω_h = 1.5), so
//! the polynomial backlash sees realistic displacements; the time argument advances every call
//! so the sin/cos of the mesh harmonics is not loop-invariant.
//!
//! The group `bevel_rhs_per_lane` sets the lane-batched model (`BevelLanes<8>`, eight operating
//! points at ω_h = 1.5 … 1.85, each on its own attractor) beside the scalar model, for the state
//! alone (dim 14) and with one tangent vector (dim 28, against the scalar fused
//! `rhs_and_tangents`). Criterion reports each lane call per 8 elements; the bench also prints
//! ns per lane evaluation. The bench binary is compiled for baseline x86-64 (SSE2), so the lane
//! call is also timed through `#[target_feature]` copies for AVX2+FMA and AVX-512, as the
//! batched integrator dispatches them, and the scalar call through an AVX2+FMA copy, as the
//! scalar step loops run it (`bevel_rhs_paper`; `bevel_rhs_paper/baseline` is the SSE2 build,
//! where each of the model's `mul_add`s is a call of the library's exactly rounded `fma`).
//!
//! `cargo bench --bench rhs`

use std::hint::black_box;
use std::time::Duration;

use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use gearsweep_solver::integrate::{dop853::Dop853, Settings, Stepper};
use gearsweep_solver::model::bevel::{BevelGear, DIM};
use gearsweep_solver::model::lanes::BevelLanes;
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::{LaneModel, Model};
use gearsweep_solver::section::Strobe;

fn attractor_state(model: &BevelGear) -> [f64; DIM] {
    let mut st = Dop853::new(&Settings::default(), DIM, model.n_events());
    st.reset(0.0, &[0.0; DIM]);
    let mut strobe = Strobe::for_model(model, 0.0).expect("the model is forced");
    let mut pts = Vec::new();
    strobe.run(&mut st, model, 200, &mut pts, None);
    st.y().try_into().expect("14 components")
}

fn bench_rhs(c: &mut Criterion) {
    let params = BevelParams::preset("paper").expect("preset exists");
    let model = BevelGear::new(&params).expect("paper preset is valid");
    let y = attractor_state(&model);
    let mut dydt = [0.0; DIM];
    let mut t = 0.0;
    // As the step loops run it: their AVX2 + FMA copies, where the model's `mul_add`s are
    // instructions. The baseline build calls the library's exactly rounded `fma` for each,
    // the same numbers at several times the cost; timed too, for the record.
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        c.bench_function("bevel_rhs_paper", |b| {
            b.iter(|| {
                t += 1e-3;
                // SAFETY: AVX2 and FMA were detected just above.
                unsafe { rhs_avx2(&model, black_box(t), black_box(&y), &mut dydt) };
                black_box(&dydt);
            })
        });
    }
    c.bench_function("bevel_rhs_paper/baseline", |b| {
        b.iter(|| {
            t += 1e-3;
            model.rhs(black_box(t), black_box(&y), &mut dydt);
            black_box(&dydt);
        })
    });
}

/// The scalar right-hand side compiled for AVX2 + FMA, as DOP853's wide step loop compiles it.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rhs_avx2(m: &BevelGear, t: f64, y: &[f64], d: &mut [f64]) {
    m.rhs(t, y, d)
}

/// The scalar fused tangent evaluation compiled for AVX2 + FMA.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rhs_and_tangents_avx2(m: &BevelGear, t: f64, y: &[f64], v: &[f64], d: &mut [f64]) {
    let (ds, dv) = d.split_at_mut(DIM);
    m.rhs_and_tangents(t, y, &[], v, 1, ds, dv);
}

/// Lanes in the batched bench (AVX-512 width).
const L: usize = 8;

/// The lane call compiled for AVX-512, as the batched integrator's AVX-512 copy compiles it.
///
/// # Safety
/// The CPU must have AVX-512 F/DQ/VL, AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn rhs_lanes_avx512(m: &BevelLanes<L>, t: &[f64; L], y: &[[f64; L]], d: &mut [[f64; L]]) {
    m.rhs_lanes(t, y, d)
}

/// The lane call compiled for AVX2 and FMA.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rhs_lanes_avx2(m: &BevelLanes<L>, t: &[f64; L], y: &[[f64; L]], d: &mut [[f64; L]]) {
    m.rhs_lanes(t, y, d)
}

/// Which compiled copy of the lane call to time.
#[derive(Clone, Copy)]
enum Isa {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    /// The copies this CPU can run, with their names.
    fn available() -> Vec<(Isa, &'static str)> {
        #[allow(unused_mut)]
        let mut out = vec![(Isa::Baseline, "sse2")];
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                out.push((Isa::Avx2, "avx2"));
                if is_x86_feature_detected!("avx512f")
                    && is_x86_feature_detected!("avx512dq")
                    && is_x86_feature_detected!("avx512vl")
                {
                    out.push((Isa::Avx512, "avx512"));
                }
            }
        }
        out
    }

    #[inline(always)]
    fn call(self, m: &BevelLanes<L>, t: &[f64; L], y: &[[f64; L]], d: &mut [[f64; L]]) {
        match self {
            Isa::Baseline => m.rhs_lanes(t, y, d),
            // SAFETY: `available` only offers the copies whose features were detected.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { rhs_lanes_avx2(m, t, y, d) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { rhs_lanes_avx512(m, t, y, d) },
        }
    }
}

/// Mean ns of `f` over enough calls for ~0.2 s, for the per-lane printout.
fn mean_ns(mut f: impl FnMut()) -> f64 {
    let n = 200_000;
    let start = Instant::now();
    for _ in 0..n {
        f();
    }
    start.elapsed().as_nanos() as f64 / n as f64
}

fn bench_lanes(c: &mut Criterion) {
    // Eight operating points, each with its own attractor state; the tangent starts as a unit
    // vector spread over all components.
    let models: Vec<BevelGear> = (0..L)
        .map(|l| {
            let mut p = BevelParams::preset("paper").expect("preset exists");
            p.omega_h = 1.5 + 0.05 * l as f64;
            BevelGear::new(&p).expect("paper preset is valid")
        })
        .collect();
    let states: Vec<[f64; DIM]> = models.iter().map(attractor_state).collect();
    let v = [1.0 / (DIM as f64).sqrt(); DIM];
    let mut y = [[0.0; L]; 2 * DIM];
    for (l, s) in states.iter().enumerate() {
        for i in 0..DIM {
            y[i][l] = s[i];
            y[DIM + i][l] = v[i];
        }
    }

    let mut group = c.benchmark_group("bevel_rhs_per_lane");
    for tangent in [false, true] {
        let n = if tangent { 2 * DIM } else { DIM };
        let scalar = &models[0];
        let y0: Vec<f64> = (0..n).map(|i| y[i][0]).collect();
        let mut d0 = vec![0.0; n];
        let mut t = 0.0;
        // The scalar model through its AVX2 + FMA copy where the CPU has one (as the scalar
        // step loop runs it), else the baseline build.
        #[cfg(target_arch = "x86_64")]
        let wide = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
        #[cfg(not(target_arch = "x86_64"))]
        let wide = false;
        let scalar_call = |t: f64, d0: &mut [f64]| {
            #[cfg(target_arch = "x86_64")]
            if wide {
                // SAFETY: AVX2 and FMA were detected above.
                unsafe {
                    if tangent {
                        rhs_and_tangents_avx2(scalar, t, &y0[..DIM], &y0[DIM..], d0);
                    } else {
                        rhs_avx2(scalar, t, &y0, d0);
                    }
                }
                return;
            }
            if tangent {
                let (ds, dv) = d0.split_at_mut(DIM);
                scalar.rhs_and_tangents(t, &y0[..DIM], &[], &y0[DIM..], 1, ds, dv);
            } else {
                scalar.rhs(t, &y0, d0);
            }
        };
        group.throughput(Throughput::Elements(1));
        group.bench_function(format!("scalar/dim{n}"), |b| {
            b.iter(|| {
                t += 1e-3;
                scalar_call(black_box(t), &mut d0);
                black_box(&d0);
            })
        });
        let ns = mean_ns(|| {
            t += 1e-3;
            scalar_call(black_box(t), &mut d0);
            black_box(&d0);
        });
        let copy = if wide { "avx2" } else { "sse2" };
        println!("bevel_rhs_per_lane scalar ({copy}) dim {n}: {ns:.1} ns per evaluation");

        let mut lanes = BevelLanes::<L>::new(&models[0], tangent).expect("polynomial backlash");
        for (l, m) in models.iter().enumerate() {
            lanes.set_lane(l, m).expect("same structure");
        }
        let mut d = [[0.0; L]; 2 * DIM];
        let mut tl = [0.0; L];
        for (isa, name) in Isa::available() {
            let lane_call = |tl: &mut [f64; L], d: &mut [[f64; L]; 2 * DIM]| {
                for x in tl.iter_mut() {
                    *x += 1e-3;
                }
                isa.call(&lanes, black_box(tl), black_box(&y[..n]), &mut d[..n]);
                black_box(&*d);
            };
            group.throughput(Throughput::Elements(L as u64));
            group.bench_function(format!("lanes{L}_{name}/dim{n}"), |b| {
                b.iter(|| lane_call(&mut tl, &mut d))
            });
            let ns = mean_ns(|| lane_call(&mut tl, &mut d));
            println!(
                "bevel_rhs_per_lane lanes{L} {name} dim {n}: {:.1} ns per lane evaluation \
                 ({ns:.1} ns per call of {L} lanes)",
                ns / L as f64
            );
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    targets = bench_rhs, bench_lanes
}
criterion_main!(benches);
