//! BDF against DOP853: the work of one classified operating point (default analysis budgets,
//! Lyapunov exponent included, from the zero state) on the non-stiff `paper` preset and on the
//! `paper-stiff` preset, both methods at the same tolerance rtol = atol = 1e-8, at ω_h = 1.5.
//! Prints, once per case, the label and the counters of the point (accepted and rejected steps,
//! right-hand sides, Jacobians, LU factorisations): on `paper` DOP853's steps are set by
//! accuracy and BDF's higher cost per step loses; on `paper-stiff` DOP853's steps are set by the
//! stability limit of its fast support eigenvalues (≈ −1000) and BDF's are not.
//!
//! `cargo bench --bench bdf`

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use gearsweep_solver::classify::{AnalysisSettings, Analyzer};
use gearsweep_solver::integrate::{Method, Settings};
use gearsweep_solver::model::bevel::{BevelGear, DIM};
use gearsweep_solver::model::params::BevelParams;
use gearsweep_solver::model::Model;

const TOL: f64 = 1e-8;
const OMEGA_H: f64 = 1.5;

fn bench_bdf_vs_dop853(c: &mut Criterion) {
    let mut group = c.benchmark_group("point_bdf_vs_dop853");
    for preset in ["paper", "paper-stiff"] {
        let mut params = BevelParams::preset(preset).expect("preset exists");
        params.omega_h = OMEGA_H;
        let model = BevelGear::new(&params).expect("preset is valid");
        for (name, method) in [
            ("dop853", Method::Dop853),
            ("bdf", Method::Bdf { max_order: 5 }),
        ] {
            let settings = Settings {
                method,
                rtol: TOL,
                atol: TOL,
                ..Settings::default()
            };
            let mut analyzer = Analyzer::new(
                &AnalysisSettings::default(),
                &settings,
                model.dim(),
                model.n_events(),
            )
            .expect("default settings are valid");
            let r = analyzer.analyze(&model, &[0.0; DIM]);
            let s = r.stats;
            println!(
                "{preset} ω_h = {OMEGA_H} {name} tol {TOL:e}: {} (period {:?}, λ = {:.4}), {} \
                 transient periods; {} accepted + {} rejected steps, {} rhs evaluations, {} \
                 Jacobians, {} LU per point",
                r.regime.as_str(),
                r.period,
                r.lyapunov_max,
                r.transient_periods,
                s.accepted,
                s.rejected,
                s.rhs_evals,
                s.jac_evals,
                s.lu_decomps,
            );
            group.bench_function(format!("{preset}/{name}"), |b| {
                b.iter(|| analyzer.analyze(&model, &[0.0; DIM]))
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
    targets = bench_bdf_vs_dop853
}
criterion_main!(benches);
