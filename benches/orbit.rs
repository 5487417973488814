//! Periodic orbits by shooting (`orbit::Shooting`), on the paper model: one orbit refined with its
//! 14 Floquet multipliers, from the attractor's Poincaré point (as `gearsweep orbit` starts), at
//! the period-1 point ω_h = 1.5 and the period-8 point ω_h = 1.96, and from a point 1e-3 away
//! (more Newton steps). The shooting scratch is built once and reused. Prints the residual, the
//! Newton iterations and the work of one refinement.
//!
//! The `continuation` group follows the paper's period-1 branch over ω_h ∈ [1.5, 2.5] from the
//! attractor at 1.5 (`continuation::Continuation::follow`, default settings: every bifurcation
//! located to 1e-9), on one core, and prints the branch's points and bifurcations.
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

fn bench_continuation(c: &mut Criterion) {
    use gearsweep_solver::continuation::{Continuation, ContinuationSettings};
    use gearsweep_solver::model::family::Built;
    let mut build = |w: f64| -> Result<Built, String> {
        let mut params = BevelParams::preset("paper").expect("preset exists");
        params.omega_h = w;
        BevelGear::new(&params)
            .map(Built::Bevel)
            .map_err(|e| e.to_string())
    };
    let model = build(1.5).expect("paper preset is valid");
    let paper = Settings {
        rtol: 1e-9,
        atol: 1e-9,
        ..Settings::default()
    };
    let mut analyzer = Analyzer::new(&AnalysisSettings::default(), &paper, DIM, model.n_events())
        .expect("default settings are valid");
    let r = analyzer.analyze_built(&model, &[0.0; DIM]);
    let y = r.poincare[r.poincare.len() - DIM..].to_vec();
    let settings = ContinuationSettings::default();
    let mut cont = Continuation::new(&settings, DIM, model.n_events(), model.mesh()).expect("ok");
    let branches = cont
        .follow(&mut build, (1.5, 2.5), 1.5, &y, 1)
        .expect("the branch starts");
    let b = &branches[0];
    println!(
        "period-1 branch over [1.5, 2.5]: {} points, ends {:?}, {} accepted steps",
        b.points.len(),
        b.ends,
        cont.stats().accepted
    );
    for f in &b.bifurcations {
        println!(
            "  {} at ω_h = {:.10} (± {:.0e})",
            f.kind.name(),
            f.parameter,
            f.error
        );
    }
    let mut group = c.benchmark_group("continuation");
    group.bench_function("paper/period-1/1.5..2.5", |bch| {
        bch.iter(|| cont.follow(&mut build, (1.5, 2.5), 1.5, &y, 1))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(100))
        .measurement_time(Duration::from_secs(2));
    targets = bench_orbit, bench_continuation
}
criterion_main!(benches);
