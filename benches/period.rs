//! One forcing period of the paper model with DOP853 at the default tolerance
//! (`Settings::default()`, rtol = atol = 1e-10), continuing along the attractor, at a periodic
//! (ω_h = 1.5) and a chaotic (ω_h = 2.5) operating point. Prints the accepted steps and right-hand
//! sides per period measured over the benchmark's own iterations. Each point runs twice, side by
//! side: DOP853's AVX2 + FMA step loop (`wide`, the default on such CPUs) and the baseline x86-64
//! one (`baseline`); both give the same numbers bit for bit, so the ratio is the gain of the
//! wider packing alone.
//!
//! `cargo bench --bench period`

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use gearsweep_solver::integrate::{dop853::Dop853, Settings, Stepper};
use gearsweep_solver::model::bevel::{BevelGear, DIM};
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::Model;
use gearsweep_solver::section::Strobe;

fn bench_period(c: &mut Criterion) {
    let mut group = c.benchmark_group("dop853_one_period");
    for omega in [1.5, 2.5] {
        for wide in [true, false] {
            let mut params = BevelParams::preset("paper").expect("preset exists");
            params.omega_h = omega;
            let model = BevelGear::new(&params).expect("paper preset is valid");
            let mut st = Dop853::new(&Settings::default(), DIM, model.n_events());
            if st.set_wide_kernels(wide) != wide {
                println!("no AVX2 + FMA on this CPU: the wide step loop is not available");
                continue;
            }
            st.reset(0.0, &[0.0; DIM]);
            let mut strobe = Strobe::for_model(&model, 0.0).expect("the model is forced");
            let mut pts = Vec::with_capacity(300 * DIM);
            // Onto the attractor first: the transient from rest is not what a period costs.
            strobe.run(&mut st, &model, 200, &mut pts, None);
            let before = st.stats();
            let mut periods = 0u64;
            let name = if wide { "wide" } else { "baseline" };
            group.bench_function(format!("omega_h={omega}/{name}"), |b| {
                b.iter(|| {
                    pts.clear();
                    strobe.run(&mut st, &model, 1, &mut pts, None);
                    periods += 1;
                })
            });
            let s = st.stats();
            let acc = (s.accepted - before.accepted) as f64 / periods as f64;
            let rej = (s.rejected - before.rejected) as f64 / periods as f64;
            let evals = (s.rhs_evals - before.rhs_evals) as f64 / periods as f64;
            println!(
                "ω_h = {omega} ({name}): {acc:.2} accepted steps, {rej:.3} rejected, {evals:.1} \
                 rhs evaluations per period (over {periods} periods)"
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
    targets = bench_period
}
criterion_main!(benches);
