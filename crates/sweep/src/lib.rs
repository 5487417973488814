//! Sweep engine of gearsweep: specs, plans, parallel execution, Parquet output.
//!
//! - [`spec`]: the TOML spec as plain data; [`plan`]: checked into a [`Plan`] of points and
//!   chains ([`validate`]).
//! - [`execute`]: runs a plan on a rayon pool, with part files, resume and shards
//!   ([`run`], [`merge`]).
//! - [`output`]: the Parquet datasets (`regimes`, `poincare`) and their columns.
//! - [`progress`], [`summary`]: what the user sees while and after it runs.
//! - [`plot`]: pictures from the output files.
pub mod error;
pub mod execute;
mod lanes;
pub mod output;
pub mod plan;
pub mod plot;
pub mod progress;
mod solver;
pub mod spec;
pub mod summary;

pub use error::{SpecError, SweepError};
pub use execute::{interrupt_flag, merge, run, run_plan, RunOptions};
pub use plan::{validate, Plan, SpecSource, DEFAULT_SPEC};
pub use summary::RunSummary;

// Readers for the output files, for users and tests of this crate's dependents.
pub use arrow;
pub use parquet;
pub mod check;
pub mod pictures;
pub mod zones;
