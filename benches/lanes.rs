//! The batched step loop (`integrate::lanes::Dop853Lanes`, 8 operating points in lockstep, one
//! per SIMD lane) against the scalar DOP853, side by side on the same work: 8 points of the paper
//! model (ω_h = 1.5 … 1.85) from rest, 50 forcing periods each, landing on every section time,
//! at `Settings::default()` (rtol = atol = 1e-10). Both give every point the same numbers bit for
//! bit. Variants:
//! - `scalar`: one `Dop853` per point (its AVX2 + FMA step loop where available), 14 components;
//! - `lanes14/<kernels>`: the batch on the plain model, 14 components per lane;
//! - `lanes28/<kernels>`: the batch as the batched analysis runs it, state and one tangent vector
//!   per lane (28 components; the error norm over the first 14, so the same steps as `scalar`).
//!
//! Prints ns per step (per lane-step for the batch) and the ratio to `scalar`.
//!
//! `cargo bench --bench lanes`

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use gearsweep_solver::batch::LANES;
use gearsweep_solver::integrate::lanes::{Dop853Lanes, Kernels};
use gearsweep_solver::integrate::{dop853::Dop853, Settings, Stepper};
use gearsweep_solver::model::bevel::BevelGear;
use gearsweep_solver::model::lanes::BevelLanes;
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::Model;

const PERIODS: usize = 50;

fn gears() -> Vec<BevelGear> {
    (0..LANES)
        .map(|i| {
            let mut p = BevelParams::preset("paper").expect("preset exists");
            p.omega_h = 1.5 + 0.05 * i as f64;
            BevelGear::new(&p).expect("paper preset is valid")
        })
        .collect()
}

/// All points one after another; returns the step attempts.
fn run_scalar(gears: &[BevelGear], st: &mut Dop853) -> u64 {
    let mut steps = 0;
    for g in gears {
        st.reset(0.0, &[0.0; 14]);
        let tp = g.forcing_period().expect("forced");
        for k in 1..=PERIODS {
            st.advance_to(g, k as f64 * tp, &mut |_| {});
        }
        steps += st.stats().accepted + st.stats().rejected;
    }
    steps
}

/// All points in lanes; returns the lane-step attempts.
fn run_lanes(
    gears: &[BevelGear],
    model: &BevelLanes<LANES>,
    b: &mut Dop853Lanes<LANES>,
    y0: &[f64],
) -> u64 {
    let mut k = [1usize; LANES];
    for (l, g) in gears.iter().enumerate() {
        b.reset_lane(l, 0.0, y0, 14);
        b.set_target(l, g.forcing_period().expect("forced"));
    }
    let mut live = LANES;
    while live > 0 {
        let stops = b.run(model, &mut |_, _| {});
        for (l, stop) in stops.iter().enumerate() {
            if stop.is_some() {
                if k[l] < PERIODS {
                    k[l] += 1;
                    b.set_target(l, k[l] as f64 * gears[l].forcing_period().expect("forced"));
                } else {
                    live -= 1;
                }
            }
        }
    }
    (0..LANES)
        .map(|l| b.stats(l).accepted + b.stats(l).rejected)
        .sum()
}

fn bench_lanes(c: &mut Criterion) {
    let gears = gears();
    let settings = Settings::default();
    let mut group = c.benchmark_group("lanes_vs_scalar");
    let mut st = Dop853::new(&settings, 14, 0);
    let scalar_steps = run_scalar(&gears, &mut st);
    let mut scalar_ns = f64::NAN;
    group.bench_function("scalar", |bch| {
        bch.iter_custom(|iters| {
            let t = Instant::now();
            for _ in 0..iters {
                run_scalar(&gears, &mut st);
            }
            let d = t.elapsed();
            scalar_ns = d.as_secs_f64() * 1e9 / (iters as f64 * scalar_steps as f64);
            d
        })
    });
    println!("scalar: {scalar_ns:.0} ns per step ({scalar_steps} steps per iteration)");
    for dim in [14, 28] {
        let mut model = BevelLanes::<LANES>::new(&gears[0], dim == 28).expect("batchable");
        for (l, g) in gears.iter().enumerate() {
            model.set_lane(l, g).expect("same structure");
        }
        let mut y0 = vec![0.0; dim];
        if dim == 28 {
            y0[14] = 1.0;
        }
        for kernels in [Kernels::Avx512, Kernels::Avx2, Kernels::Baseline] {
            let mut b = Dop853Lanes::<LANES>::new(&settings, dim);
            if b.set_kernels(kernels) != kernels {
                println!("{kernels:?}: not available on this CPU");
                continue;
            }
            let steps = run_lanes(&gears, &model, &mut b, &y0);
            assert_eq!(steps, scalar_steps, "the batch takes the scalar steps");
            let mut ns = f64::NAN;
            group.bench_function(format!("lanes{dim}/{kernels:?}"), |bch| {
                bch.iter_custom(|iters| {
                    let t = Instant::now();
                    for _ in 0..iters {
                        run_lanes(&gears, &model, &mut b, &y0);
                    }
                    let d = t.elapsed();
                    ns = d.as_secs_f64() * 1e9 / (iters as f64 * steps as f64);
                    d
                })
            });
            println!(
                "lanes{dim}/{kernels:?}: {ns:.0} ns per lane-step, {:.2}x the scalar speed",
                scalar_ns / ns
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
        .measurement_time(Duration::from_secs(2));
    targets = bench_lanes
}
criterion_main!(benches);
