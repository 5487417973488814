//! The sweep spec as written in TOML: plain serde data, nothing checked beyond types.
//!
//! This is the only module that knows serde. Every field that a later check may reject is kept
//! with its byte span (`Spanned`), so that [`crate::plan`] can name the line of a bad value.
//! Unknown fields are errors everywhere (`deny_unknown_fields`): a typo must not be ignored.
//!
//! ```toml
//! [model]
//! family = "bevel-7dof"            # bevel-7dof (default) | spur-1dof | duffing | a user's
//! preset = "paper"                 # one of the family's presets (`gearsweep presets`)
//! set = { b = 0.3, f_pm = 0.2 }    # overrides, names as in `gearsweep point --set`
//!
//! [physical]                       # optional: the gear pair in SI units (masses, inertias,
//! m_p = 2.0                        # radii, stiffness, damping, backlash, load, teeth), names
//! k_m = 3.0e8                      # of `PhysicalGears::from_pairs`; converted onto the preset
//! z_1 = 11                         # before `set`, and enables an axis named `rpm`
//!
//! [[axis]]                         # one or two axes; the first is the continuation axis
//! name = "omega_h"
//! linspace = [1.5, 2.5, 201]       # or logspace = [start, stop, n] or values = [...]
//!
//! [run]
//! mode = "continuation"            # independent | continuation | multistart | orbits
//! directions = "both"              # continuation and orbits only: both | up | down
//!                                  # (a chain per direction; each point starts from the state
//!                                  # its predecessor hands over: its final state, handed over
//!                                  # as soon as it is known, so the chain's next point starts
//!                                  # while the rest of the point runs; README, "Continuation")
//! starts = 8                       # multistart only
//! seed = 1                         # multistart only
//! spread = 1.0                     # multistart only: half-width of the random box
//! initial_state = [0.0, ...]       # one number per state component, default zeros
//!
//! [orbits]                         # mode = "orbits" only: periodic-orbit continuation
//! depth = 3                        # period doublings followed onto the doubled branch
//! step = 0.005                     # first, largest step (max_step) and points per direction
//! max_step = 0.02                  #   (max_points) of the pseudo-arclength continuation
//! max_branches = 16                # branches seeded from the sweep's periodic attractors
//! starts = [{ at = 1.5, period = 1 }]  # optional: seed only from these (the attractor there)
//!
//! [analysis]                       # budgets and thresholds, defaults from the solver
//! handover = "final"               # what a continuation's next point starts from: final (the
//!                                  # default, MODEL.md: its predecessor's final state) |
//!                                  # transient (the end of its predecessor's transient,
//!                                  # before the record; README, "Continuation")
//! [integrator]                     # method = dop853 | rk4 | bdf, rtol, atol, h (rk4), ...
//! [output]                         # dir = "gearsweep-out/NAME", row_group_rows
//! ```

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

/// A whole spec file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecFile {
    pub model: Option<Spanned<ModelSection>>,
    /// `[physical]`: the gear pair in SI units, by the names of
    /// `gearsweep_solver::model::physical::PHYSICAL_NAMES` (numbers; integers are read as f64).
    pub physical: Option<Spanned<BTreeMap<String, Spanned<toml::Value>>>>,
    /// `[[axis]]` tables, in file order.
    #[serde(default, rename = "axis")]
    pub axes: Vec<Spanned<AxisSection>>,
    pub run: Option<Spanned<RunSection>>,
    pub analysis: Option<Spanned<AnalysisSection>>,
    pub integrator: Option<Spanned<IntegratorSection>>,
    pub output: Option<Spanned<OutputSection>>,
    pub orbits: Option<Spanned<OrbitsSection>>,
    pub basins: Option<Spanned<BasinsSection>>,
}

/// `[basins]`: the attractors and basin fractions of `mode = "basins"`, at every point.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BasinsSection {
    /// Starts per point.
    pub starts: Option<Spanned<i64>>,
    /// Seed of the random starts (with the point and start index).
    pub seed: Option<Spanned<i64>>,
    /// Random starts: these state components uniform in `[lo, hi]`, the others at
    /// `run.initial_state`.
    #[serde(rename = "box")]
    pub region: Option<Spanned<StartBox>>,
    /// Disturbance starts around the attractor reached from `run.initial_state`.
    pub disturbance: Option<Spanned<DisturbanceSection>>,
    /// Attractors of neighbouring points closer than this (state units, floor 1) are one.
    pub match_tolerance: Option<Spanned<f64>>,
    /// Forcing periods the labeller integrates before a start gets the full analysis.
    pub max_periods: Option<Spanned<i64>>,
}

/// `[basins] box`: state component name → `[lo, hi]`.
pub type StartBox = BTreeMap<String, Spanned<(f64, f64)>>;

/// `[basins] disturbance`: each start is the design attractor's state with each of
/// `components` (default: all) moved by a uniform amount in `[−size, size]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSection {
    pub size: Spanned<f64>,
    pub components: Option<Spanned<Vec<String>>>,
}

/// `[orbits]`: the periodic-orbit continuation of `mode = "orbits"`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrbitsSection {
    /// Period doublings to follow onto the doubled branch, one after another (a cascade).
    pub depth: Option<Spanned<i64>>,
    pub step: Option<Spanned<f64>>,
    pub min_step: Option<Spanned<f64>>,
    pub max_step: Option<Spanned<f64>>,
    pub max_points: Option<Spanned<i64>>,
    /// Relative residual of every orbit.
    pub tolerance: Option<Spanned<f64>>,
    /// Error in the parameter to which bifurcations are located.
    pub locate_tolerance: Option<Spanned<f64>>,
    /// The longest period followed (seeds and doubled branches).
    pub max_period: Option<Spanned<i64>>,
    /// A branch ends where its largest multiplier modulus passes this.
    pub max_multiplier: Option<Spanned<f64>>,
    /// Branches seeded from the sweep at most.
    pub max_branches: Option<Spanned<i64>>,
    /// Given seeds instead of the sweep's attractors.
    pub starts: Option<Spanned<Vec<OrbitStartSection>>>,
}

/// One given seed: the attractor at `at` (from `run.initial_state`), of `period` (default: the
/// period the analysis finds there).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrbitStartSection {
    pub at: f64,
    pub period: Option<i64>,
}

/// `[model]`: the base parameter set.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// The model family (`bevel-7dof` when absent).
    pub family: Option<Spanned<String>>,
    pub preset: Option<Spanned<String>>,
    /// Overrides by parameter name; numbers, strings or booleans (applied in name order).
    pub set: Option<BTreeMap<String, Spanned<toml::Value>>>,
}

/// One `[[axis]]`: a parameter and its values (exactly one of the three value forms).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSection {
    pub name: Spanned<String>,
    /// `[start, stop, n]`, `n` evenly spaced values including both ends.
    pub linspace: Option<Spanned<(f64, f64, i64)>>,
    /// `[start, stop, n]`, evenly spaced in the logarithm, both ends included.
    pub logspace: Option<Spanned<(f64, f64, i64)>>,
    /// An explicit list, swept in the order given.
    pub values: Option<Spanned<Vec<f64>>>,
}

/// `[run]`: the sweep mode and initial states.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    pub mode: Option<Spanned<String>>,
    pub directions: Option<Spanned<String>>,
    pub starts: Option<Spanned<i64>>,
    pub seed: Option<Spanned<i64>>,
    pub spread: Option<Spanned<f64>>,
    pub initial_state: Option<Spanned<Vec<f64>>>,
}

/// `[analysis]`: budgets (in forcing periods) and classification thresholds, named as the
/// fields of the solver's `AnalysisSettings`. Every field is optional; the solver's defaults
/// fill the rest.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSection {
    pub transient_block: Option<Spanned<i64>>,
    pub max_transient_periods: Option<Spanned<i64>>,
    pub record_periods: Option<Spanned<i64>>,
    pub p_max: Option<Spanned<i64>>,
    pub samples_per_period: Option<Spanned<i64>>,
    pub lyapunov: Option<Spanned<bool>>,
    pub lyapunov_settle_periods: Option<Spanned<i64>>,
    pub lyapunov_blocks: Option<Spanned<i64>>,
    pub lyapunov_block_periods: Option<Spanned<i64>>,
    /// Run λ this many times longer where it is inconclusive (no period, λ inside its band).
    pub lyapunov_extend: Option<Spanned<i64>>,
    pub spectrum_floor: Option<Spanned<f64>>,
    pub period_factor: Option<Spanned<f64>>,
    pub stat_tolerance: Option<Spanned<f64>>,
    pub lyapunov_band: Option<Spanned<f64>>,
    pub lyapunov_floor: Option<Spanned<f64>>,
    pub bound: Option<Spanned<f64>>,
    /// What a periodic record's orbit is used for: `exponents` (default: refined by shooting,
    /// the label backed by it, λ from its multipliers where it confirms the record), `verify`
    /// (the same check, λ from the Benettin run at every point), `off` (no shooting).
    pub orbit_check: Option<Spanned<String>>,
    /// Which state a continuation's next point starts from: `final` (default, MODEL.md: the
    /// end of its predecessor's last record) or `transient` (the end of its predecessor's
    /// last transient, handed over before the record, so a chain's points overlap more; not
    /// MODEL.md's rule: README, "Continuation on every core").
    pub handover: Option<Spanned<String>>,
}

/// `[integrator]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorSection {
    pub method: Option<Spanned<String>>,
    pub rtol: Option<Spanned<f64>>,
    pub atol: Option<Spanned<f64>>,
    /// Step of the fixed-step method (rk4), in τ.
    pub h: Option<Spanned<f64>>,
    pub h_max: Option<Spanned<f64>>,
    /// Highest order of the BDF method (1..=5, default 5).
    pub max_order: Option<Spanned<i64>>,
    pub max_steps: Option<Spanned<i64>>,
    /// Find a switching surface crossed and left within one step (default true; models with
    /// switching events only).
    pub grazing_events: Option<Spanned<bool>>,
}

/// `[output]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Output folder, relative to the working directory; default `gearsweep-out/<spec name>`.
    pub dir: Option<Spanned<String>>,
    /// Rows per Parquet row group (memory per open writer grows with it).
    pub row_group_rows: Option<Spanned<i64>>,
}

/// Parse TOML text into the raw spec. The error is toml's, with its byte span.
pub fn parse(text: &str) -> Result<SpecFile, toml::de::Error> {
    toml::from_str(text)
}

/// A regression spec for `gearsweep check`: operating points with their expected labels.
///
/// ```toml
/// [analysis]                       # as in a sweep spec, shared by every point
/// [integrator]                     # as in a sweep spec
///
/// [[point]]
/// name = "paper, Fig. 6"           # optional, for the table
/// preset = "paper"                 # default "paper"
/// set = { b = 0.26 }               # optional overrides
/// omega_h = 1.96
/// regime = "periodic"              # periodic | quasi-periodic | chaotic | unbounded | unconverged
/// period = 8                       # periodic only, optional
/// lyapunov = "negative"            # optional: negative | zero | positive (beyond its error band)
/// lyapunov_min = -0.1              # optional bounds on λ_max per unit τ
/// lyapunov_max = 0.0
/// ```
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckFile {
    /// Kept as raw tables: they are checked by the sweep-spec rules ([`AnalysisSection`],
    /// [`IntegratorSection`]) when the points are planned.
    pub analysis: Option<Spanned<toml::Table>>,
    pub integrator: Option<Spanned<toml::Table>>,
    #[serde(default, rename = "point")]
    pub points: Vec<Spanned<CheckPoint>>,
}

/// One `[[point]]` of a regression spec.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckPoint {
    pub name: Option<String>,
    /// The model family (`bevel-7dof` when absent).
    pub family: Option<Spanned<String>>,
    pub preset: Option<Spanned<String>>,
    pub set: Option<toml::Table>,
    /// The bevel pair's meshing frequency; other families give their parameters in `set`.
    pub omega_h: Option<Spanned<f64>>,
    /// The start state (default zeros), as `[run] initial_state` of a sweep spec.
    pub initial_state: Option<Vec<f64>>,
    pub regime: Spanned<String>,
    pub period: Option<Spanned<i64>>,
    pub lyapunov: Option<Spanned<String>>,
    pub lyapunov_min: Option<Spanned<f64>>,
    pub lyapunov_max: Option<Spanned<f64>>,
}

/// Parse a regression spec.
pub fn parse_check(text: &str) -> Result<CheckFile, toml::de::Error> {
    toml::from_str(text)
}
