//! One forcing period of the paper model with DOP853 at the default tolerance
//! (`Settings::default()`, rtol = atol = 1e-10), continuing along the attractor, at a periodic
//! (ω_h = 1.5) and a chaotic (ω_h = 2.5) operating point. Prints the accepted steps and right-hand
//! sides per period measured over the benchmark's own iterations. Each point runs side by side
//! in each copy of DOP853's step loop the CPU can run: AVX-512 (`avx512`, the default on such
//! CPUs), AVX2 + FMA (`avx2`) and baseline x86-64 (`baseline`); all give the same numbers bit for
//! bit, so the ratios are the gain of the wider packing alone.
//!
//! `cargo bench --bench period`

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use gearsweep_solver::integrate::{dop853::Dop853, Kernels, Settings, Stepper};
use gearsweep_solver::model::bevel::{BevelGear, DIM};
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::Model;
use gearsweep_solver::section::Strobe;

fn bench_period(c: &mut Criterion) {
    let mut group = c.benchmark_group("dop853_one_period");
    for omega in [1.5, 2.5] {
        for kernels in [Kernels::Avx512, Kernels::Avx2, Kernels::Baseline] {
            let mut params = BevelParams::preset("paper").expect("preset exists");
            params.omega_h = omega;
            let model = BevelGear::new(&params).expect("paper preset is valid");
            let mut st = Dop853::new(&Settings::default(), DIM, model.n_events());
            if st.set_kernels(kernels) != kernels {
                println!("this CPU cannot run the {kernels:?} step loop");
                continue;
            }
            st.reset(0.0, &[0.0; DIM]);
            let mut strobe = Strobe::for_model(&model, 0.0).expect("the model is forced");
            let mut pts = Vec::with_capacity(300 * DIM);
            // Onto the attractor first: the transient from rest is not what a period costs.
            strobe.run(&mut st, &model, 200, &mut pts, None);
            let before = st.stats();
            let mut periods = 0u64;
            let name = format!("{kernels:?}").to_lowercase();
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
