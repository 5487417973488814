//! The batched step loop (`integrate::lanes::Dop853Lanes`, 8 operating points in lockstep, one
//! per SIMD lane) against the scalar DOP853, side by side on the same work: 64 points of the
//! paper model (ω_h = 1.5 … 1.815) from rest, 50 forcing periods each, landing on every section
//! time, at `Settings::default()` (rtol = atol = 1e-10). Both give every point the same numbers
//! bit for bit. The batch takes the next point into a lane as soon as the lane's point is done,
//! as the batched analysis does, so its lanes idle only while the last points drain. Variants:
//! - `scalar`: one `Dop853` per point (its AVX2 + FMA step loop where available), 14 components;
//! - `lanes14/<kernels>`: the batch on the plain model, 14 components per lane;
//! - `lanes28/<kernels>`: the batch as the batched analysis runs it, state and one tangent vector
//!   per lane (28 components; the error norm over the first 14, so the same steps as `scalar`);
//! - `lanes14x16/…`, `lanes28x16/…`: 16 lanes per batch (two registers per row in the AVX-512
//!   copy: twice the independent work per instruction chain);
//! - `lanes14/<widest>/one-busy`: one lane busy at a time.
//!
//! Prints ns per step (per lane-step for the batch), the ratio to `scalar`, and the batch's
//! occupancy (lane-steps per vector step, out of 8) with the cost per lane-slot (ns per vector
//! step / 8: the step loop's cost at full occupancy).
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
const POINTS: usize = 64;

fn gears() -> Vec<BevelGear> {
    (0..POINTS)
        .map(|i| {
            let mut p = BevelParams::preset("paper").expect("preset exists");
            p.omega_h = 1.5 + 0.005 * i as f64;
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

/// Lane-step and vector-step attempts of a batched run.
#[derive(Clone, Copy, Default)]
struct Steps {
    lane: u64,
    vector: u64,
}

/// All points through the lanes, each lane taking the next point when its own is done; returns
/// the lane-step attempts and the vector steps (per `run` call, its busiest lane's attempts).
fn run_lanes<const L: usize>(
    gears: &[BevelGear],
    model: &mut BevelLanes<L>,
    b: &mut Dop853Lanes<L>,
    y0: &[f64],
) -> Steps {
    let attempts = |b: &Dop853Lanes<L>, l: usize| b.stats(l).accepted + b.stats(l).rejected;
    // Per lane: its point and the period it is integrating to.
    let mut lane = [(usize::MAX, 0usize); L];
    let mut next = 0;
    let mut live = 0;
    let mut steps = Steps::default();
    let mut l0 = 0;
    loop {
        // Idle lanes take the next points.
        for (l, slot) in lane.iter_mut().enumerate().skip(l0) {
            if slot.1 != 0 || next == gears.len() {
                continue;
            }
            model.set_lane(l, &gears[next]).expect("same structure");
            b.reset_lane(l, 0.0, y0, 14);
            b.set_target(l, gears[next].forcing_period().expect("forced"));
            *slot = (next, 1);
            next += 1;
            live += 1;
        }
        l0 = L;
        if live == 0 {
            return steps;
        }
        let before: [u64; L] = std::array::from_fn(|l| attempts(b, l));
        let stops = b.run(model, &mut |_, _| {});
        let mut most = 0;
        for (l, stop) in stops.iter().enumerate() {
            let d = attempts(b, l) - before[l];
            (steps.lane, most) = (steps.lane + d, most.max(d));
            if stop.is_none() {
                continue;
            }
            let (p, k) = &mut lane[l];
            if *k < PERIODS {
                *k += 1;
                b.set_target(l, *k as f64 * gears[*p].forcing_period().expect("forced"));
            } else {
                *k = 0;
                live -= 1;
                l0 = l0.min(l);
            }
        }
        steps.vector += most;
    }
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
        bench_width::<LANES>(&mut group, &gears, dim, scalar_steps, scalar_ns);
        bench_width::<16>(&mut group, &gears, dim, scalar_steps, scalar_ns);
        if dim == 14 {
            bench_one_busy(&mut group, &gears[..LANES]);
        }
    }
    group.finish();
}

/// The widest batch with one lane busy at a time (8 points one after another): the cost of a
/// vector step whatever the number of busy lanes; set against a full batch's ns per lane-slot
/// × 8, it separates the vector work from the per-lane scalar step control.
fn bench_one_busy(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    gears: &[BevelGear],
) {
    let settings = Settings::default();
    let mut model = BevelLanes::<LANES>::new(&gears[0], false).expect("batchable");
    let mut b = Dop853Lanes::<LANES>::new(&settings, 14);
    let kernels = b.set_kernels(Kernels::widest());
    let y0 = vec![0.0; 14];
    let run = |model: &mut BevelLanes<LANES>, b: &mut Dop853Lanes<LANES>| {
        gears
            .iter()
            .map(|g| run_lanes(std::slice::from_ref(g), model, b, &y0).vector)
            .sum::<u64>()
    };
    let vector = run(&mut model, &mut b);
    let mut ns = f64::NAN;
    let name = format!("lanes14/{kernels:?}/one-busy");
    group.bench_function(&name, |bch| {
        bch.iter_custom(|iters| {
            let t = Instant::now();
            for _ in 0..iters {
                run(&mut model, &mut b);
            }
            let d = t.elapsed();
            ns = d.as_secs_f64() * 1e9 / (iters as f64 * vector as f64);
            d
        })
    });
    println!("{name}: {ns:.0} ns per vector step with one lane busy");
}

/// The batch of `L` lanes on `dim` components per lane, for each kernel copy.
fn bench_width<const L: usize>(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    gears: &[BevelGear],
    dim: usize,
    scalar_steps: u64,
    scalar_ns: f64,
) {
    let settings = Settings::default();
    let mut model = BevelLanes::<L>::new(&gears[0], dim == 28).expect("batchable");
    let mut y0 = vec![0.0; dim];
    if dim == 28 {
        y0[14] = 1.0;
    }
    let width = if L == LANES {
        String::new()
    } else {
        format!("x{L}")
    };
    for kernels in [Kernels::Avx512, Kernels::Avx2, Kernels::Baseline] {
        let mut b = Dop853Lanes::<L>::new(&settings, dim);
        if b.set_kernels(kernels) != kernels {
            println!("{kernels:?}: not available on this CPU");
            continue;
        }
        let steps = run_lanes(gears, &mut model, &mut b, &y0);
        assert_eq!(steps.lane, scalar_steps, "the batch takes the scalar steps");
        let mut ns = f64::NAN;
        let name = format!("lanes{dim}{width}/{kernels:?}");
        group.bench_function(&name, |bch| {
            bch.iter_custom(|iters| {
                let t = Instant::now();
                for _ in 0..iters {
                    run_lanes(gears, &mut model, &mut b, &y0);
                }
                let d = t.elapsed();
                ns = d.as_secs_f64() * 1e9 / (iters as f64 * steps.lane as f64);
                d
            })
        });
        let occupancy = steps.lane as f64 / steps.vector as f64;
        println!(
            "{name}: {ns:.0} ns per lane-step, {:.2}x the scalar speed; \
             occupancy {occupancy:.2} of {L}, {:.0} ns per lane-slot",
            scalar_ns / ns,
            ns * occupancy / L as f64
        );
    }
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
