//! The one place the sweep calls the solver: build the model of a point and analyse it with a
//! per-worker [`Analyzer`] (its scratch allocated once per worker, reused for every point).

use gearsweep_solver::classify::{AnalysisSettings, Analyzer, Handover};
use gearsweep_solver::model::family::Params;
use gearsweep_solver::report::PointReport;

use crate::families::FamilyRef;
use crate::plan::Plan;

/// Analyses points one after another, keeping its scratch between them.
pub(crate) trait PointSolver: Send {
    /// Analyse the model `params` from `y0`; `Err` (a message) when the model is invalid.
    fn analyze(&mut self, params: &dyn Params, y0: &[f64]) -> Result<PointReport, String>;
    /// [`PointSolver::analyze`], calling `handover` with the state the next point of a chain
    /// starts from as soon as it is known (see [`Analyzer::analyze_with`]; an `Err` calls it
    /// not at all). The default hands over the report's [`PointReport::handover`] at the end.
    fn analyze_with(
        &mut self,
        params: &dyn Params,
        y0: &[f64],
        handover: &mut dyn FnMut(Handover<'_>),
    ) -> Result<PointReport, String> {
        let r = self.analyze(params, y0)?;
        handover(Handover::Final(r.handover.as_deref()));
        Ok(r)
    }
    /// Drop any scratch (after a panic left it in an unknown state).
    fn reset(&mut self);
}

/// The real solver: the plan's family builds each point's model, one [`Analyzer`] per worker
/// analyses it.
pub(crate) struct AnalyzerSolver {
    family: FamilyRef,
    settings: AnalysisSettings,
    integrator: gearsweep_solver::integrate::Settings,
    /// The analyzer and the (dim, n_events) it was built for.
    analyzer: Option<(usize, usize, Analyzer)>,
}

impl AnalyzerSolver {
    pub(crate) fn new(plan: &Plan) -> AnalyzerSolver {
        AnalyzerSolver {
            family: plan.family.clone(),
            settings: plan.analysis,
            integrator: plan.integrator,
            analyzer: None,
        }
    }
}

impl PointSolver for AnalyzerSolver {
    fn analyze(&mut self, params: &dyn Params, y0: &[f64]) -> Result<PointReport, String> {
        self.analyze_with(params, y0, &mut |_| {})
    }

    fn analyze_with(
        &mut self,
        params: &dyn Params,
        y0: &[f64],
        handover: &mut dyn FnMut(Handover<'_>),
    ) -> Result<PointReport, String> {
        let model = self.family.build(params).map_err(|e| e.to_string())?;
        let (dim, n_events) = (model.model().dim(), model.model().n_events());
        // Built on first use, and again only if a point changes the event count (e.g. b = 0).
        let fits = matches!(&self.analyzer, Some((d, e, _)) if *d == dim && *e == n_events);
        if !fits {
            // The plan built one of these already, so this fails only for a model whose
            // shape the settings cannot serve: a point error, not a run error.
            let a = Analyzer::new(&self.settings, &self.integrator, dim, n_events)
                .map_err(|e| e.to_string())?;
            self.analyzer = Some((dim, n_events, a));
        }
        let (_, _, analyzer) = self.analyzer.as_mut().expect("built above");
        // Periodic labels come back checked against their refined orbits (the analysis's orbit
        // check, `AnalysisSettings::orbit_check`), in this path and the batched one alike.
        Ok(analyzer.analyze_built_with(&model, y0, handover))
    }

    fn reset(&mut self) {
        self.analyzer = None;
    }
}
