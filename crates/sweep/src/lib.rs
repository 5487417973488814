//! Sweep engine of gearsweep: specs, plans, parallel execution, Parquet output.
//!
//! # Brief overview
//!
//! A sweep goes spec → plan → execute:
//! - [`spec`]: the TOML spec as plain data; [`plan`]: checked into a [`Plan`] of points and
//!   chains ([`validate`]), with errors that name the file, the field and the allowed values.
//! - [`execute`]: runs a plan on a rayon pool, one analyzer per worker, with part files, resume
//!   and shards ([`run`], [`run_plan`], [`merge`]); [`RunOptions`] says how. A continuation
//!   chain is pipelined: its next point starts as soon as the current one hands over its final
//!   state, so one chain uses several cores; [`checkpoint`]: a chain's rows and hand-over state
//!   checkpointed every N points or M seconds, so a killed run resumes inside its chains.
//! - [`output`]: the Parquet datasets (`regimes`, `poincare`) and their columns.
//! - [`progress`], [`summary`]: what the user sees while and after it runs; [`plot`],
//!   [`pictures`], [`zones`]: pictures and speed ranges from the output files.
//! - [`basins`]: basin images, a 2-D grid of starts at one point labelled by the attractor
//!   each reaches ([`basins::run_basins`], `gearsweep basins`); [`attractors`]: the same survey
//!   at every point of a sweep (`mode = "basins"`), with attractors matched along it. Both
//!   write `attractors.parquet` (basin fractions with standard errors) and `starts.parquet`.
//! - [`families`]: the model families a spec may name (`[model] family`): `bevel-7dof` (the
//!   default), `spur-1dof`, `duffing`, and a researcher's own. A family is a
//!   [`gearsweep_solver::model::family::Family`]: it names its parameters (meanings, ranges),
//!   presets and state components and builds a `Model` from a parameter set. Add one with
//!   [`families::Families::with`] and plan with [`plan::load_with`]; the run writes the same
//!   Parquet files (Poincaré columns in the family's state names), pictures and report.
//!   `examples/own_model.rs` is a complete 2-DOF gear model done this way.
//!
//! A sweep of the default family:
//!
//! ```
//! use gearsweep_sweep::{run_plan, Plan, RunOptions};
//!
//! let spec = r#"
//! [[axis]]
//! name = "omega_h"
//! values = [1.5, 2.5]
//! [analysis]
//! transient_block = 4
//! max_transient_periods = 8
//! record_periods = 8
//! p_max = 4
//! lyapunov = false
//! [integrator]
//! rtol = 1e-6
//! atol = 1e-6
//! "#;
//! let plan = Plan::from_text(spec, "doc.toml", "doc").unwrap();
//! let out = std::env::temp_dir().join(format!("gearsweep-doc-{}", std::process::id()));
//! let summary = run_plan(&plan, &RunOptions { out: Some(out.clone()), ..Default::default() }).unwrap();
//! assert_eq!(summary.regime_rows, 2);
//! assert!(out.join("regimes.parquet").exists());
//! # std::fs::remove_dir_all(&out).unwrap();
//! ```
//!
//! A family of one's own, here the built-in Duffing family re-registered under another name
//! (a new family implements `name`, `about`, `table`, `state_names` and `build` the same way):
//!
//! ```
//! use gearsweep_solver::model::duffing::DuffingFamily;
//! use gearsweep_solver::model::family::{Built, Family, Parameter, Params};
//! use gearsweep_solver::model::params::ParamError;
//! use gearsweep_sweep::{families::Families, plan, SpecSource};
//!
//! struct Mine;
//! impl Family for Mine {
//!     fn name(&self) -> &str { "mine" }
//!     fn about(&self) -> &str { "the Duffing oscillator, under my name" }
//!     fn table(&self) -> &'static [Parameter] { gearsweep_solver::model::duffing::PARAMETERS }
//!     fn state_names(&self) -> Vec<String> { vec!["x".into(), "v".into()] }
//!     fn build(&self, p: &dyn Params) -> Result<Built, ParamError> { DuffingFamily.build(p) }
//! }
//!
//! let spec = "[model]\nfamily = \"mine\"\n[[axis]]\nname = \"gamma\"\nvalues = [0.2, 0.5]\n";
//! let source = SpecSource::Text { name: "mine.toml".into(), text: spec.into() };
//! let plan = plan::load_with(&source, &Families::builtin().with(Mine)).unwrap();
//! assert_eq!((plan.family.name(), plan.n_points()), ("mine", 2));
//! // The built-in registry does not know it: the error names the field and the families.
//! let err = plan::load(&source).unwrap_err().to_string();
//! assert!(err.contains("model.family") && err.contains("duffing"));
//! ```
pub mod attractors;
pub mod basins;
mod chain;
pub mod checkpoint;
pub mod error;
pub mod execute;
pub mod families;
mod lanes;
pub mod orbits;
pub mod output;
pub mod plan;
pub mod plot;
pub mod progress;
mod solver;
pub mod spec;
pub mod summary;

pub use checkpoint::CheckpointEvery;
pub use error::{SpecError, SweepError};
pub use execute::{interrupt_flag, merge, merge_with, run, run_plan, Lanes, RunOptions};
pub use plan::{validate, Plan, SpecSource, DEFAULT_SPEC};
pub use summary::RunSummary;

// Readers for the output files, for users and tests of this crate's dependents.
pub use parquet;

/// The Arrow types of the output files, under the paths of the `arrow` crate: the engine
/// depends on its pieces (`arrow-array`, `arrow-schema`, `arrow-select`), not on the whole of it.
pub mod arrow {
    /// Arrays, their builders and downcasts.
    pub mod array {
        pub use arrow_array::builder::*;
        pub use arrow_array::cast::*;
        pub use arrow_array::*;
    }
    /// Record batches.
    pub mod record_batch {
        pub use arrow_array::{RecordBatch, RecordBatchOptions, RecordBatchReader};
    }
    pub use arrow_schema as datatypes;
    /// Arrow's error type.
    pub mod error {
        pub use arrow_schema::ArrowError;
    }
    /// Concatenation of record batches.
    pub mod compute {
        pub use arrow_select::concat::concat_batches;
    }
}
pub mod check;
pub mod pictures;
pub mod zones;
