//! Numerical core of gearsweep: the gear model, its integrators and the analysis that labels an
//! operating point. No I/O, serde, arrow or rayon: the sweep engine (`gearsweep-sweep`) supplies
//! those.
//!
//! # Brief overview
//!
//! - [`model::params::BevelParams`] names every parameter of the paper's model (with presets);
//!   [`model::bevel::BevelGear`] is the model built from them, a [`model::Model`].
//! - [`model::family::Family`] builds a model from named parameters ([`model::family::Params`]):
//!   the bevel pair, Kahraman & Singh's spur pair ([`model::spur`]), the Duffing oscillator
//!   ([`model::duffing`]), or a user's own; [`model::family::Built`] is what it builds, and
//!   [`classify::Analyzer::analyze_built`] analyses it.
//! - [`integrate`] holds the integrators behind one [`integrate::Stepper`] trait: DOP853 (the
//!   default), RK4, BDF; [`section::Strobe`] samples a run once per forcing period.
//! - [`classify::Analyzer`] runs the whole analysis of one point (transient, record, period,
//!   the orbit check of a periodic record by shooting, Lyapunov exponent, spectrum, contact)
//!   and returns a [`report::PointReport`] with its label. It owns all its scratch: build one
//!   per thread and reuse it.
//! - [`batch::LaneAnalyzer`] does the same for 8 points at once, one per SIMD lane, with the same
//!   numbers: both drive one state machine of the analysis's phases and decisions, and differ
//!   only in how they integrate what it asks for.
//! - [`attractor::Catalogue`] tells coexisting attractors apart, [`attractor::Labeller`] (and
//!   [`attractor::LaneLabeller`], 8 at a time) places a start on one with early termination,
//!   and [`attractor::survey`] combines them into basin fractions.
//! - [`orbit::Shooting`] refines a periodic orbit of a forced model by multiple shooting and
//!   returns an [`orbit::Orbit`] with its Floquet multipliers and stability.
//!
//! ```
//! use gearsweep_solver::classify::{AnalysisSettings, Analyzer};
//! use gearsweep_solver::integrate::Settings;
//! use gearsweep_solver::model::{bevel::BevelGear, params::BevelParams, Model};
//! use gearsweep_solver::report::Regime;
//!
//! let mut params = BevelParams::paper();
//! params.omega_h = 1.5;
//! let gear = BevelGear::new(&params).unwrap();
//! let settings = AnalysisSettings::default();
//! let integration = Settings { rtol: 1e-8, atol: 1e-8, ..Settings::default() };
//! let mut analyzer = Analyzer::new(&settings, &integration, gear.dim(), gear.n_events()).unwrap();
//! let report = analyzer.analyze(&gear, &[0.0; 14]);
//! // The paper's section 4: period-1 motion at ω_h = 1.5, backed by its refined orbit, whose
//! // largest Floquet multiplier gives λ exactly.
//! assert_eq!((report.regime, report.period), (Regime::Periodic, Some(1)));
//! let mu = report.floquet_max.unwrap();
//! assert!(mu < 1.0 && report.lyapunov_error == 0.0);
//! assert!((report.lyapunov_max - mu.ln() / report.section_period).abs() < 1e-15);
//! ```
pub mod attractor;
pub mod batch;
pub mod classify;
pub mod contact;
pub mod continuation;
pub mod integrate;
pub mod lyapunov;
pub mod model;
pub mod orbit;
pub mod period;
mod pipeline;
pub mod random;
pub mod report;
pub mod section;
pub mod spectrum;
