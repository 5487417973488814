//! Periodic orbits by shooting (`orbit::Shooting`), on the paper model: one orbit refined with its
//! 14 Floquet multipliers, from the attractor's Poincaré point (as `gearsweep orbit` starts), at
//! the period-1 point ω_h = 1.5 and the period-8 point ω_h = 1.96, and from a point 1e-3 away
//! (more Newton steps). The shooting scratch is built once and reused. Prints the residual, the
//! Newton iterations and the work of one refinement.
//!
//! `cargo bench --bench orbit`

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use gearsweep_solver::classify::{AnalysisSettings, Analyzer};
use gearsweep_solver::integrate::Settings;
use gearsweep_solver::model::bevel::{BevelGear, DIM};
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::Model;
use gearsweep_solver::orbit::{OrbitSettings, Shooting};

fn bench_orbit(c: &mut Criterion) {
    let mut group = c.benchmark_group("orbit");
    for omega in [1.5, 1.96] {
        let mut params = BevelParams::preset("paper").expect("preset exists");
        params.omega_h = omega;
        let model = BevelGear::new(&params).expect("paper preset is valid");
        let mut analyzer = Analyzer::new(
            &AnalysisSettings::default(),
            &Settings::default(),
            DIM,
            model.n_events(),
        )
        .expect("default settings are valid");
        let r = analyzer.analyze(&model, &[0.0; DIM]);
        let period = r.period.expect("a periodic point") as usize;
        let n = r.poincare.len() / DIM;
        let on = r.poincare[(n - 1) * DIM..].to_vec();
        let off: Vec<f64> = on.iter().map(|v| v + 1e-3).collect();
        let mut shooting =
            Shooting::new(&OrbitSettings::default(), DIM, model.n_events()).expect("settings");
        for (name, guess) in [("attractor", &on), ("offset-1e-3", &off)] {
            let o = shooting.refine(&model, 0.0, guess, period).expect("runs");
            println!(
                "ω_h = {omega}, {name}: {} after {} Newton iterations, residual {:.1e}, \
                 max |μ| = {:.6}; {} accepted + {} rejected steps, {} rhs evaluations",
                o.status.name(),
                o.iterations,
                o.residual,
                o.max_multiplier(),
                o.stats.accepted,
                o.stats.rejected,
                o.stats.rhs_evals,
            );
            group.bench_function(format!("omega_h={omega}/period={period}/{name}"), |b| {
                b.iter(|| shooting.refine(&model, 0.0, guess, period))
            });
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(100))
        .measurement_time(Duration::from_secs(2));
    targets = bench_orbit
}
criterion_main!(benches);
