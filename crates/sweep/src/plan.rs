//! From a spec to a [`Plan`]: every value checked, parameters resolved, points and chains
//! enumerated deterministically.
//!
//! **Points.** With axes `a0` (n0 values) and `a1` (n1 values) point `p` sits at
//! `a0[p % n0]`, `a1[p / n0]`: the first axis runs fastest, and a *row* is the points that
//! share one value of the second axis (a 1-D sweep has one row).
//!
//! **Chains** are the units of parallel work and of resumption; each depends on nothing but the
//! plan, so scheduling never changes a result:
//! - `continuation`: one chain per row and direction, `up` (first axis ascending in the order
//!   given) then `down` (descending). Each direction starts from the spec's initial state at
//!   its first point and hands every point's final state to the next, so the two branches are
//!   independent and hysteresis shows as a difference between them.
//! - `independent` and `multistart`: the tasks (point, start) in order, start fastest, cut into
//!   blocks of consecutive tasks; every task starts afresh. Start 0 is the spec's initial
//!   state, starts 1..K are seeded random states (see [`Plan::start_state`]). Blocks hold one
//!   task until a sweep has more than [`MAX_BLOCK_CHAINS`] tasks, so part files stay few.
//!
//! Shards take contiguous ranges of chains ([`Plan::shard_range`]).
//!
//! **Physical specs.** A `[physical]` table gives the gear pair in SI units. The base model is
//! then: preset → [`PhysicalGears::to_dimensionless`] → `[model] set`; a `set` of a name the
//! table derives is an error (it would silently contradict the table). An axis named
//! [`RPM_AXIS`] sweeps the pinion speed: each value sets `omega_h` through the pair's
//! [`SpeedScale`]. [`physical_point`] does the same for one operating point.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use gearsweep_solver::classify::{AnalysisSettings, Analyzer, HandoverRule, OrbitCheck};
use gearsweep_solver::continuation::{Continuation, ContinuationSettings};
use gearsweep_solver::integrate::{Method, Settings};
use gearsweep_solver::model::family::{BevelFamily, Params, PhysicalError, BEVEL};
use gearsweep_solver::model::params::{BevelParams, ParamError};
use gearsweep_solver::model::physical::{Derived, SpeedScale};
use gearsweep_solver::random::SplitMix64;
use toml::Spanned;

use crate::error::SpecError;
use crate::families::{Families, FamilyRef};
use crate::spec::{self, AnalysisSection, OrbitsSection, SpecFile};

/// The shipped paper sweep (`sweeps/paper.toml`), run when no spec is given.
pub const DEFAULT_SPEC: &str = include_str!("../../../sweeps/paper.toml");

/// The name the embedded default spec goes by in messages and metadata.
pub const DEFAULT_SPEC_NAME: &str = "<embedded sweeps/paper.toml>";

/// Independent-mode sweeps with more tasks than this are cut into blocks of several tasks.
pub const MAX_BLOCK_CHAINS: usize = 4096;

/// Largest number of values one axis may have (a guard against typos like `1e9`).
pub const MAX_AXIS_VALUES: i64 = 10_000_000;

/// The axis name that sweeps pinion speed n_1 [rpm] (physical specs only).
pub const RPM_AXIS: &str = "rpm";

/// The gear pair of a `[physical]` table and what its conversion derived.
#[derive(Debug, Clone, PartialEq)]
pub struct Physical {
    /// Whether the table fixes the pinion speed (`n_1`, `n_p`), and so ω_h.
    pub fixes_speed: bool,
    pub derived: Derived,
}

impl Physical {
    /// rpm ↔ ω_h ↔ mesh Hz conversions of the pair.
    pub fn scale(&self) -> SpeedScale {
        self.derived.scale
    }
}

/// Where a spec comes from.
#[derive(Debug, Clone)]
pub enum SpecSource {
    /// A TOML file.
    Path(PathBuf),
    /// The embedded paper sweep ([`DEFAULT_SPEC`]).
    Default,
    /// Text in memory, with a name for messages (its file stem names the default output folder).
    Text { name: String, text: String },
}

/// How points are started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Independent,
    Continuation,
    Multistart,
    /// A continuation sweep, then periodic orbits continued from its attractors
    /// ([`crate::orbits`]).
    Orbits,
    /// A continuation sweep, then the attractors and basin fractions of every point, matched
    /// along the sweep ([`crate::basins`]).
    Basins,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Independent => "independent",
            Mode::Continuation => "continuation",
            Mode::Multistart => "multistart",
            Mode::Orbits => "orbits",
            Mode::Basins => "basins",
        }
    }
}

/// Which continuation branches to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Directions {
    Both,
    Up,
    Down,
}

impl Directions {
    fn list(self) -> &'static [Branch] {
        match self {
            Directions::Both => &[Branch::Up, Branch::Down],
            Directions::Up => &[Branch::Up],
            Directions::Down => &[Branch::Down],
        }
    }
}

/// The branch a row belongs to: a continuation direction or a start index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Branch {
    Up,
    Down,
    Start(u32),
}

impl Branch {
    /// The label written in the `branch` column.
    pub fn label(self) -> String {
        match self {
            Branch::Up => "up".into(),
            Branch::Down => "down".into(),
            Branch::Start(k) => k.to_string(),
        }
    }
}

/// One swept parameter and its values, in sweep order.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub name: String,
    pub values: Vec<f64>,
}

/// One unit of work: a run of tasks computed in order by one worker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Chain {
    /// A continuation branch of one row.
    Row { row: usize, branch: Branch },
    /// Consecutive independent tasks `first .. first + len` (task = point · starts + start).
    Block { first: usize, len: usize },
}

/// One point to compute, and how its start state is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Task {
    pub point: usize,
    pub branch: Branch,
    /// Whether the start state is handed on from the previous task of the chain.
    pub continued: bool,
}

/// A checked spec, ready to run.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Short name (the spec's file stem), used for the default output folder.
    pub name: String,
    /// Where the spec came from, for messages and metadata.
    pub source: String,
    /// The spec text, verbatim.
    pub text: String,
    /// The model family the spec names (`bevel-7dof` by default).
    pub family: FamilyRef,
    pub preset: String,
    /// The base parameters: preset, then `[physical]` (when given), then `[model] set`.
    pub base: Box<dyn Params>,
    /// The `[physical]` table and its conversion, when the spec gives one.
    pub physical: Option<Physical>,
    pub axes: Vec<Axis>,
    pub mode: Mode,
    pub directions: Directions,
    /// Start states per point (1 unless multistart).
    pub starts: u32,
    pub seed: u64,
    /// Half-width of the box random starts are drawn from, around the initial state.
    pub spread: f64,
    pub initial_state: Vec<f64>,
    /// The analysis settings: the solver's defaults with the spec's `[analysis]` values.
    pub analysis: AnalysisSettings,
    pub integrator: Settings,
    /// The output folder of the spec (a run's `out` option overrides it).
    pub out_dir: PathBuf,
    pub row_group_rows: usize,
    /// `mode = "orbits"`: how to continue the periodic orbits.
    pub orbits: Option<OrbitsPlan>,
    /// `mode = "basins"`: the starts and rules of the attractor survey at every point.
    pub basins: Option<BasinsPlan>,
    block: usize,
}

/// Where the starts of a basin survey come from.
#[derive(Debug, Clone, PartialEq)]
pub enum BasinStarts {
    /// Each listed component `(index, lo, hi)` uniform in its range, the others at the initial
    /// state.
    Box(Vec<(usize, f64, f64)>),
    /// The state of the attractor reached from the initial state, each listed component moved
    /// by a uniform amount in `[−size, size]`.
    Disturbance { size: f64, components: Vec<usize> },
}

/// The attractor survey of `mode = "basins"`.
#[derive(Debug, Clone, PartialEq)]
pub struct BasinsPlan {
    pub starts: usize,
    pub seed: u64,
    pub source: BasinStarts,
    pub settings: gearsweep_solver::attractor::AttractorSettings,
    /// Attractors of neighbouring points closer than this are one (see [`crate::basins`]).
    pub match_tolerance: f64,
}

/// The orbit continuation of `mode = "orbits"`.
#[derive(Debug, Clone, PartialEq)]
pub struct OrbitsPlan {
    pub settings: ContinuationSettings,
    /// Given seeds `(parameter, period)`; empty: seeds from the sweep's periodic attractors.
    pub starts: Vec<(f64, Option<u32>)>,
    /// Seeded branches at most.
    pub max_branches: usize,
    /// The parameter range: the axis' smallest and largest value.
    pub range: (f64, f64),
}

/// Read and check a spec file.
pub fn validate(path: &Path) -> Result<Plan, SpecError> {
    load(&SpecSource::Path(path.to_path_buf()))
}

/// Read and check a spec from any source, with the built-in families.
pub fn load(source: &SpecSource) -> Result<Plan, SpecError> {
    load_with(source, &Families::builtin())
}

/// Read and check a spec from any source; its `[model] family` is looked up in `families`.
pub fn load_with(source: &SpecSource, families: &Families) -> Result<Plan, SpecError> {
    match source {
        SpecSource::Path(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| SpecError {
                file: p.display().to_string(),
                line: None,
                field: "(file)".into(),
                message: format!("cannot read: {e}"),
            })?;
            let stem = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into());
            Plan::from_text_with(&text, &p.display().to_string(), &stem, families)
        }
        SpecSource::Default => {
            Plan::from_text_with(DEFAULT_SPEC, DEFAULT_SPEC_NAME, "paper", families)
        }
        SpecSource::Text { name, text } => {
            let stem = Path::new(name)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into());
            Plan::from_text_with(text, name, &stem, families)
        }
    }
}

/// What `[model]` and `[physical]` resolve to: family, preset, base parameters, conversion.
type ModelPart = (FamilyRef, String, Box<dyn Params>, Option<Physical>);

/// Locates errors in one spec text.
struct Ctx<'a> {
    file: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn line_of(&self, offset: usize) -> usize {
        let end = offset.min(self.text.len());
        self.text.as_bytes()[..end]
            .iter()
            .filter(|&&c| c == b'\n')
            .count()
            + 1
    }

    fn err(
        &self,
        span: Option<Range<usize>>,
        field: &str,
        message: impl Into<String>,
    ) -> SpecError {
        SpecError {
            file: self.file.to_string(),
            line: span.map(|s| self.line_of(s.start)),
            field: field.to_string(),
            message: message.into(),
        }
    }

    /// A toml syntax or type error; the field is the key at the error's position when there is one.
    fn toml(&self, e: &toml::de::Error) -> SpecError {
        let span = e.span();
        let message = e.message().trim().to_string();
        let field = Self::field_in(&message)
            .or_else(|| {
                span.clone().and_then(|s| {
                    let t = self.text.get(s)?.trim();
                    (!t.is_empty() && t.len() < 40 && !t.contains('\n')).then(|| t.to_string())
                })
            })
            .unwrap_or_else(|| "(syntax)".into());
        self.err(span, &field, message)
    }

    /// The field toml names in messages like "unknown field `x`, expected ...".
    fn field_in(message: &str) -> Option<String> {
        let rest = message.strip_prefix("unknown field `")?;
        Some(rest.split('`').next()?.to_string())
    }

    fn count(
        &self,
        v: &Option<Spanned<i64>>,
        field: &str,
        min: i64,
    ) -> Result<Option<u32>, SpecError> {
        match v {
            None => Ok(None),
            Some(s) => {
                let x = *s.get_ref();
                if x < min || x > u32::MAX as i64 {
                    Err(self.err(
                        Some(s.span()),
                        field,
                        format!("{x} is out of range: must be an integer ≥ {min}"),
                    ))
                } else {
                    Ok(Some(x as u32))
                }
            }
        }
    }

    fn positive(&self, v: &Option<Spanned<f64>>, field: &str) -> Result<Option<f64>, SpecError> {
        match v {
            None => Ok(None),
            Some(s) => {
                let x = *s.get_ref();
                if x.is_finite() && x > 0.0 {
                    Ok(Some(x))
                } else {
                    Err(self.err(
                        Some(s.span()),
                        field,
                        format!("{x} is out of range: must be a finite number > 0"),
                    ))
                }
            }
        }
    }

    fn non_negative(
        &self,
        v: &Option<Spanned<f64>>,
        field: &str,
    ) -> Result<Option<f64>, SpecError> {
        match v {
            None => Ok(None),
            Some(s) => {
                let x = *s.get_ref();
                if x.is_finite() && x >= 0.0 {
                    Ok(Some(x))
                } else {
                    Err(self.err(
                        Some(s.span()),
                        field,
                        format!("{x} is out of range: must be a finite number ≥ 0"),
                    ))
                }
            }
        }
    }

    fn word<'w>(
        &self,
        v: &Option<Spanned<String>>,
        field: &str,
        allowed: &[&'w str],
    ) -> Result<Option<&'w str>, SpecError> {
        match v {
            None => Ok(None),
            Some(s) => allowed
                .iter()
                .find(|a| **a == s.get_ref().as_str())
                .map(|a| Some(*a))
                .ok_or_else(|| {
                    self.err(
                        Some(s.span()),
                        field,
                        format!(
                            "`{}` is not allowed; allowed values: {}",
                            s.get_ref(),
                            allowed.join(", ")
                        ),
                    )
                }),
        }
    }
}

/// A TOML value as the text `Params::set` reads.
fn value_text(v: &toml::Value) -> Option<String> {
    match v {
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Float(x) => Some(format!("{x:?}")),
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

/// `n` values from `a` to `b` inclusive, evenly spaced (exact ends).
pub(crate) fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![a];
    }
    let step = (b - a) / (n - 1) as f64;
    (0..n)
        .map(|i| if i == n - 1 { b } else { a + step * i as f64 })
        .collect()
}

impl Plan {
    /// Check a spec text. `source` names it in errors, `name` is its short name.
    pub fn from_text(text: &str, source: &str, name: &str) -> Result<Plan, SpecError> {
        Plan::from_text_with(text, source, name, &Families::builtin())
    }

    /// [`Plan::from_text`] with the families of `families`.
    pub fn from_text_with(
        text: &str,
        source: &str,
        name: &str,
        families: &Families,
    ) -> Result<Plan, SpecError> {
        let cx = Ctx { file: source, text };
        let raw: SpecFile = spec::parse(text).map_err(|e| cx.toml(&e))?;

        // [model] and [physical]
        let (family, preset, base, physical) = Self::model(&cx, &raw, families)?;
        let dim = family.state_names().len();

        // [[axis]]
        let axes = Self::axes(&cx, &raw, &family, base.as_ref(), physical.as_ref())?;

        // [run]
        let run = raw.run.as_ref().map(|r| r.get_ref());
        let mode = match cx.word(
            &run.and_then(|r| r.mode.clone()),
            "run.mode",
            &[
                "independent",
                "continuation",
                "multistart",
                "orbits",
                "basins",
            ],
        )? {
            Some("continuation") => Mode::Continuation,
            Some("orbits") => Mode::Orbits,
            Some("basins") => Mode::Basins,
            Some("multistart") => Mode::Multistart,
            _ => Mode::Independent,
        };
        let only_in = |v: Option<Range<usize>>, field: &str, m: Mode| -> Result<(), SpecError> {
            match v {
                Some(span) if mode != m => Err(cx.err(
                    Some(span),
                    field,
                    format!("only allowed with run.mode = \"{}\"", m.as_str()),
                )),
                _ => Ok(()),
            }
        };
        let directions_raw = run.and_then(|r| r.directions.clone());
        if mode != Mode::Orbits && mode != Mode::Basins {
            only_in(
                directions_raw.as_ref().map(|s| s.span()),
                "run.directions",
                Mode::Continuation,
            )?;
        }
        let directions =
            match cx.word(&directions_raw, "run.directions", &["both", "up", "down"])? {
                Some("up") => Directions::Up,
                Some("down") => Directions::Down,
                _ => Directions::Both,
            };
        let starts_raw = run.and_then(|r| r.starts.clone());
        only_in(
            starts_raw.as_ref().map(|s| s.span()),
            "run.starts",
            Mode::Multistart,
        )?;
        let starts = match mode {
            Mode::Multistart => cx.count(&starts_raw, "run.starts", 1)?.unwrap_or(8),
            _ => 1,
        };
        let seed_raw = run.and_then(|r| r.seed.clone());
        only_in(
            seed_raw.as_ref().map(|s| s.span()),
            "run.seed",
            Mode::Multistart,
        )?;
        let seed = match &seed_raw {
            Some(s) if *s.get_ref() < 0 => {
                return Err(cx.err(
                    Some(s.span()),
                    "run.seed",
                    format!("{} is out of range: must be an integer ≥ 0", s.get_ref()),
                ))
            }
            Some(s) => *s.get_ref() as u64,
            None => 0,
        };
        let spread_raw = run.and_then(|r| r.spread.clone());
        only_in(
            spread_raw.as_ref().map(|s| s.span()),
            "run.spread",
            Mode::Multistart,
        )?;
        let spread = cx.positive(&spread_raw, "run.spread")?.unwrap_or(1.0);
        let initial_state = match run.and_then(|r| r.initial_state.as_ref()) {
            None => vec![0.0; dim],
            Some(s) => {
                let v = s.get_ref();
                if v.len() != dim || v.iter().any(|x| !x.is_finite()) {
                    return Err(cx.err(
                        Some(s.span()),
                        "run.initial_state",
                        format!(
                            "needs {dim} finite numbers ({}), got {}",
                            family.state_names().join(", "),
                            v.len()
                        ),
                    ));
                }
                v.clone()
            }
        };

        // [analysis]
        let analysis = match &raw.analysis {
            None => AnalysisSettings::default(),
            Some(a) => Self::analysis(&cx, a.get_ref())?,
        };

        // [integrator]
        let integrator = Self::integrator(&cx, &raw)?;

        // The solver's own checks of the analysis settings, before anything runs.
        if let Err(e) = Analyzer::new(&analysis, &integrator, dim, 0) {
            return Err(cx.err(
                raw.analysis.as_ref().map(|a| a.span()),
                "analysis",
                e.to_string(),
            ));
        }

        // [output]
        let out = raw.output.as_ref().map(|o| o.get_ref());
        let out_dir = match out.and_then(|o| o.dir.as_ref()) {
            Some(d) if d.get_ref().trim().is_empty() => {
                return Err(cx.err(Some(d.span()), "output.dir", "must not be empty"))
            }
            Some(d) => PathBuf::from(d.get_ref()),
            None => PathBuf::from("gearsweep-out").join(name),
        };
        let row_group_rows = cx
            .count(
                &out.and_then(|o| o.row_group_rows.clone()),
                "output.row_group_rows",
                1,
            )?
            .unwrap_or(65_536) as usize;

        // [orbits]
        let orbits = match (&raw.orbits, mode) {
            (Some(o), m) if m != Mode::Orbits => {
                return Err(cx.err(
                    Some(o.span()),
                    "orbits",
                    "only allowed with run.mode = \"orbits\"",
                ))
            }
            (o, Mode::Orbits) => {
                if axes.len() != 1 {
                    return Err(cx.err(
                        raw.axes.get(1).map(|a| a.span()),
                        "axis",
                        format!(
                            "run.mode = \"orbits\" follows orbits in one parameter: give one \
                             [[axis]], not {}",
                            axes.len()
                        ),
                    ));
                }
                let o = o.as_ref().map(|o| o.get_ref());
                Some(Self::orbits(&cx, o, &axes[0], dim)?)
            }
            _ => None,
        };

        // [basins]
        let basins = match (&raw.basins, mode) {
            (Some(b), m) if m != Mode::Basins => {
                return Err(cx.err(
                    Some(b.span()),
                    "basins",
                    "only allowed with run.mode = \"basins\"",
                ))
            }
            (b, Mode::Basins) => {
                if axes.len() > 2 {
                    return Err(cx.err(
                        raw.axes.get(2).map(|a| a.span()),
                        "axis",
                        format!(
                            "run.mode = \"basins\" matches attractors along one or two axes, not {}",
                            axes.len()
                        ),
                    ));
                }
                let b = b.as_ref().map(|b| b.get_ref());
                Some(Self::basins(&cx, b, &family.state_names())?)
            }
            _ => None,
        };

        let mut plan = Plan {
            name: name.to_string(),
            source: source.to_string(),
            text: text.to_string(),
            family,
            preset,
            base,
            physical,
            axes,
            mode,
            directions,
            starts,
            seed,
            spread,
            initial_state,
            analysis,
            integrator,
            out_dir,
            row_group_rows,
            orbits,
            basins,
            block: 1,
        };
        let tasks = plan.n_points() * plan.starts as usize;
        plan.block = tasks.div_ceil(MAX_BLOCK_CHAINS).max(1);
        Ok(plan)
    }

    fn basins(
        cx: &Ctx,
        b: Option<&crate::spec::BasinsSection>,
        names: &[String],
    ) -> Result<BasinsPlan, SpecError> {
        let mut settings = gearsweep_solver::attractor::AttractorSettings::default();
        let starts = match b {
            Some(b) => cx.count(&b.starts, "basins.starts", 2)?.unwrap_or(100),
            None => 100,
        } as usize;
        let seed = match b.and_then(|b| b.seed.as_ref()) {
            Some(s) if *s.get_ref() < 0 => {
                return Err(cx.err(
                    Some(s.span()),
                    "basins.seed",
                    format!("{} is out of range: must be an integer ≥ 0", s.get_ref()),
                ))
            }
            Some(s) => *s.get_ref() as u64,
            None => 0,
        };
        let component = |name: &str, span: Range<usize>, field: &str| {
            names.iter().position(|n| n == name).ok_or_else(|| {
                cx.err(
                    Some(span),
                    field,
                    format!(
                        "unknown state component `{name}`; allowed values: {}",
                        names.join(", ")
                    ),
                )
            })
        };
        let region = b.and_then(|b| b.region.as_ref());
        let disturbance = b.and_then(|b| b.disturbance.as_ref());
        let source = match (region, disturbance) {
            (Some(r), Some(_)) => {
                return Err(cx.err(
                    Some(r.span()),
                    "basins.box",
                    "give either basins.box (random starts) or basins.disturbance, not both",
                ))
            }
            (Some(r), None) => {
                let mut list = Vec::new();
                for (name, range) in r.get_ref() {
                    let field = format!("basins.box.{name}");
                    let i = component(name, range.span(), &field)?;
                    let (lo, hi) = *range.get_ref();
                    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                        return Err(cx.err(
                            Some(range.span()),
                            &field,
                            format!("[{lo}, {hi}]: need finite LO < HI"),
                        ));
                    }
                    list.push((i, lo, hi));
                }
                if list.is_empty() {
                    return Err(cx.err(Some(r.span()), "basins.box", "names no state component"));
                }
                // State order, so the draws do not depend on how the table was written.
                list.sort_by_key(|c| c.0);
                BasinStarts::Box(list)
            }
            (None, Some(d)) => {
                let d = d.get_ref();
                let size = *d.size.get_ref();
                if !(size.is_finite() && size > 0.0) {
                    return Err(cx.err(
                        Some(d.size.span()),
                        "basins.disturbance.size",
                        format!("{size} is out of range: must be a finite number > 0"),
                    ));
                }
                let components = match &d.components {
                    None => (0..names.len()).collect(),
                    Some(c) => {
                        let mut v = Vec::new();
                        for n in c.get_ref() {
                            v.push(component(n, c.span(), "basins.disturbance.components")?);
                        }
                        v.sort_unstable();
                        v.dedup();
                        v
                    }
                };
                BasinStarts::Disturbance { size, components }
            }
            (None, None) => {
                return Err(cx.err(
                    None,
                    "basins",
                    "run.mode = \"basins\" needs basins.box (random starts in a box of state \
                     components) or basins.disturbance (starts around the attractor reached \
                     from run.initial_state)",
                ))
            }
        };
        let mut match_tolerance = 0.2;
        if let Some(b) = b {
            if let Some(v) = cx.positive(&b.match_tolerance, "basins.match_tolerance")? {
                match_tolerance = v;
            }
            if let Some(v) = cx.count(&b.max_periods, "basins.max_periods", 1)? {
                settings.max_periods = v;
            }
        }
        Ok(BasinsPlan {
            starts,
            seed,
            source,
            settings,
            match_tolerance,
        })
    }

    fn orbits(
        cx: &Ctx,
        o: Option<&OrbitsSection>,
        axis: &Axis,
        dim: usize,
    ) -> Result<OrbitsPlan, SpecError> {
        let mut settings = ContinuationSettings::default();
        let lo = axis.values.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = axis
            .values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        if lo.is_nan() || lo >= hi {
            return Err(cx.err(
                None,
                "axis",
                "run.mode = \"orbits\" needs an axis with at least two distinct values",
            ));
        }
        let mut starts = Vec::new();
        let mut max_branches = 16;
        if let Some(o) = o {
            if let Some(d) = cx.count(&o.depth, "orbits.depth", 0)? {
                settings.doubling_depth = d as usize;
            }
            if let Some(v) = cx.positive(&o.step, "orbits.step")? {
                settings.step = v;
            }
            if let Some(v) = cx.positive(&o.min_step, "orbits.min_step")? {
                settings.min_step = v;
            }
            if let Some(v) = cx.positive(&o.max_step, "orbits.max_step")? {
                settings.max_step = v;
            }
            if let Some(v) = cx.count(&o.max_points, "orbits.max_points", 1)? {
                settings.max_points = v as usize;
            }
            if let Some(v) = cx.positive(&o.tolerance, "orbits.tolerance")? {
                settings.orbit.tolerance = v;
            }
            if let Some(v) = cx.positive(&o.locate_tolerance, "orbits.locate_tolerance")? {
                settings.locate_tolerance = v;
            }
            if let Some(v) = &o.max_period {
                let max = gearsweep_solver::orbit::MAX_PERIOD as i64;
                if !(1..=max).contains(v.get_ref()) {
                    return Err(cx.err(
                        Some(v.span()),
                        "orbits.max_period",
                        format!(
                            "{} is out of range: must be an integer in 1..={max}",
                            v.get_ref()
                        ),
                    ));
                }
                settings.max_period = *v.get_ref() as usize;
            }
            if let Some(v) = cx.positive(&o.max_multiplier, "orbits.max_multiplier")? {
                settings.max_multiplier = v;
            }
            if let Some(v) = cx.count(&o.max_branches, "orbits.max_branches", 1)? {
                max_branches = v as usize;
            }
            if let Some(list) = &o.starts {
                for (i, s) in list.get_ref().iter().enumerate() {
                    let field = format!("orbits.starts[{i}]");
                    if !(s.at >= lo && s.at <= hi) {
                        return Err(cx.err(
                            Some(list.span()),
                            &format!("{field}.at"),
                            format!(
                                "{} is out of range: must lie on the axis, in [{lo}, {hi}]",
                                s.at
                            ),
                        ));
                    }
                    let period = match s.period {
                        None => None,
                        Some(p)
                            if (1..=gearsweep_solver::orbit::MAX_PERIOD as i64).contains(&p) =>
                        {
                            Some(p as u32)
                        }
                        Some(p) => {
                            return Err(cx.err(
                                Some(list.span()),
                                &format!("{field}.period"),
                                format!(
                                    "{p} is out of range: must be an integer in 1..={}",
                                    gearsweep_solver::orbit::MAX_PERIOD
                                ),
                            ))
                        }
                    };
                    starts.push((s.at, period));
                }
            }
        }
        // The solver's own checks (steps ordered, tolerances positive).
        if let Err(e) = Continuation::new(&settings, dim, 0, None) {
            return Err(cx.err(None, "orbits", e.to_string()));
        }
        Ok(OrbitsPlan {
            settings,
            starts,
            max_branches,
            range: (lo, hi),
        })
    }

    fn model(cx: &Ctx, raw: &SpecFile, families: &Families) -> Result<ModelPart, SpecError> {
        let model = raw.model.as_ref().map(|m| m.get_ref());
        let family = match model.and_then(|m| m.family.as_ref()) {
            None => families.default_family(),
            Some(f) => families.find(f.get_ref()).ok_or_else(|| {
                cx.err(
                    Some(f.span()),
                    "model.family",
                    format!(
                        "unknown family `{}`; allowed values: {}",
                        f.get_ref(),
                        families.names()
                    ),
                )
            })?,
        };
        let presets: Vec<&str> = family.presets().iter().map(|p| p.name).collect();
        let preset = match model.and_then(|m| m.preset.as_ref()) {
            None => family.default_preset().to_string(),
            Some(p) => {
                if !presets.contains(&p.get_ref().as_str()) {
                    return Err(cx.err(
                        Some(p.span()),
                        "model.preset",
                        format!(
                            "unknown preset `{}` of family {}; allowed values: {}",
                            p.get_ref(),
                            family.name(),
                            presets.join(", ")
                        ),
                    ));
                }
                p.get_ref().clone()
            }
        };
        let mut base = family
            .preset(&preset)
            .map_err(|e| cx.err(None, "model.preset", e.to_string()))?;
        let physical = match &raw.physical {
            None => None,
            Some(table) => {
                let (converted, ph) = physical_table(cx, table, &family, base.as_ref())?;
                base = converted;
                Some(ph)
            }
        };
        let mut last_span = raw.model.as_ref().map(|m| m.span());
        if let Some(set) = model.and_then(|m| m.set.as_ref()) {
            for (key, value) in set {
                let field = format!("model.set.{key}");
                if let Some(ph) = &physical {
                    if ph.derived.get(key).is_some() {
                        return Err(cx.err(
                            Some(value.span()),
                            &field,
                            format!(
                                "`{key}` is derived from [physical] ({}); change it there, or \
                                 remove model.set.{key}",
                                derived_from(key)
                            ),
                        ));
                    }
                }
                let text = value_text(value.get_ref()).ok_or_else(|| {
                    cx.err(
                        Some(value.span()),
                        &field,
                        "must be a number, a word or a boolean",
                    )
                })?;
                base.set(key, &text)
                    .map_err(|e| cx.err(Some(value.span()), &field, e.to_string()))?;
                last_span = Some(value.span());
            }
        }
        family.build(base.as_ref()).map_err(|e| {
            let field = match &e {
                ParamError::OutOfRange { name, .. } | ParamError::BadValue { name, .. }
                    if physical
                        .as_ref()
                        .is_some_and(|ph| ph.derived.get(name).is_some()) =>
                {
                    "physical".to_string()
                }
                ParamError::OutOfRange { name, .. } | ParamError::BadValue { name, .. } => {
                    format!("model.set.{name}")
                }
                _ => "model".to_string(),
            };
            let span = match &e {
                _ if field == "physical" => raw.physical.as_ref().map(|t| t.span()),
                ParamError::OutOfRange { name, .. } => model
                    .and_then(|m| m.set.as_ref())
                    .and_then(|s| s.get(name.as_str()))
                    .map(|v| v.span())
                    .or(last_span.clone()),
                _ => last_span.clone(),
            };
            cx.err(span, &field, format!("the base model is invalid: {e}"))
        })?;
        Ok((family, preset, base, physical))
    }

    fn axes(
        cx: &Ctx,
        raw: &SpecFile,
        family: &FamilyRef,
        base: &dyn Params,
        physical: Option<&Physical>,
    ) -> Result<Vec<Axis>, SpecError> {
        if raw.axes.is_empty() || raw.axes.len() > 2 {
            let span = raw.axes.get(2).map(|a| a.span());
            return Err(cx.err(
                span,
                "axis",
                format!(
                    "a sweep needs one or two [[axis]] tables, found {}",
                    raw.axes.len()
                ),
            ));
        }
        let mut axes: Vec<Axis> = Vec::new();
        for (i, a) in raw.axes.iter().enumerate() {
            let a_span = a.span();
            let a = a.get_ref();
            let f = |s: &str| format!("axis[{i}].{s}");
            let name = a.name.get_ref().clone();
            let mut numeric = base.numeric_names();
            if physical.is_some() {
                numeric.push(RPM_AXIS);
            }
            if name == RPM_AXIS && physical.is_none() {
                return Err(cx.err(
                    Some(a.name.span()),
                    &f("name"),
                    "an `rpm` axis needs a [physical] table (pinion speed converts to omega_h \
                     through the pair's natural frequency and tooth number); without one, \
                     sweep omega_h",
                ));
            }
            if let Some(ph) = physical {
                // A swept value the table derives would contradict it at every point; n_1
                // in the table fixes omega_h, so it also rules out a speed axis.
                let speed = name == RPM_AXIS || name == "omega_h";
                if speed && ph.fixes_speed {
                    let key = if family.name() == BEVEL { "n_1" } else { "n_p" };
                    return Err(cx.err(
                        Some(a.name.span()),
                        &f("name"),
                        format!(
                            "physical.{key} fixes the pinion speed (omega_h); remove it from \
                             [physical] to sweep `{name}`"
                        ),
                    ));
                }
                if !speed && ph.derived.get(&name).is_some() {
                    return Err(cx.err(
                        Some(a.name.span()),
                        &f("name"),
                        format!(
                            "`{name}` is derived from [physical] ({}); sweep rpm, omega_h or \
                             a parameter the table does not set",
                            derived_from(&name)
                        ),
                    ));
                }
                let other = if name == RPM_AXIS {
                    "omega_h"
                } else {
                    RPM_AXIS
                };
                if speed && axes.iter().any(|x| x.name == other) {
                    return Err(cx.err(
                        Some(a.name.span()),
                        &f("name"),
                        "`rpm` and `omega_h` both set the meshing frequency: sweep one of them",
                    ));
                }
            }
            if !numeric.contains(&name.as_str()) {
                return Err(cx.err(
                    Some(a.name.span()),
                    &f("name"),
                    format!(
                        "`{name}` is not a numeric model parameter; valid names: {}",
                        numeric.join(", ")
                    ),
                ));
            }
            if axes.iter().any(|x| x.name == name) {
                return Err(cx.err(
                    Some(a.name.span()),
                    &f("name"),
                    format!("`{name}` is swept twice"),
                ));
            }
            let forms = [
                a.linspace.is_some(),
                a.logspace.is_some(),
                a.values.is_some(),
            ];
            if forms.iter().filter(|x| **x).count() != 1 {
                return Err(cx.err(
                    Some(a_span),
                    &f("linspace"),
                    "give exactly one of linspace = [start, stop, n], logspace = [start, stop, n], \
                     values = [...]",
                ));
            }
            let values = if let Some(s) = a.values.as_ref() {
                let v = s.get_ref().clone();
                if v.is_empty() {
                    return Err(cx.err(Some(s.span()), &f("values"), "empty range: no values"));
                }
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(cx.err(Some(s.span()), &f("values"), "values must be finite"));
                }
                v
            } else {
                let (s, field, log) = match (&a.linspace, &a.logspace) {
                    (Some(s), _) => (s, f("linspace"), false),
                    (_, Some(s)) => (s, f("logspace"), true),
                    _ => unreachable!("exactly one form is present"),
                };
                let (start, stop, n) = *s.get_ref();
                if !(1..=MAX_AXIS_VALUES).contains(&n) {
                    let what = if n < 1 {
                        "empty range"
                    } else {
                        "too many values"
                    };
                    return Err(cx.err(
                        Some(s.span()),
                        &field,
                        format!("{what}: n = {n}; n must be an integer in 1..={MAX_AXIS_VALUES}"),
                    ));
                }
                if !(start.is_finite() && stop.is_finite()) {
                    return Err(cx.err(Some(s.span()), &field, "start and stop must be finite"));
                }
                if n > 1 && start == stop {
                    return Err(cx.err(
                        Some(s.span()),
                        &field,
                        format!("empty range: start = stop = {start} with n = {n}"),
                    ));
                }
                if log {
                    if !(start > 0.0 && stop > 0.0) {
                        return Err(cx.err(
                            Some(s.span()),
                            &field,
                            "logspace needs start > 0 and stop > 0",
                        ));
                    }
                    linspace(start.ln(), stop.ln(), n as usize)
                        .into_iter()
                        .enumerate()
                        .map(|(k, x)| match k {
                            0 => start,
                            k if k == n as usize - 1 => stop,
                            _ => x.exp(),
                        })
                        .collect()
                } else {
                    linspace(start, stop, n as usize)
                }
            };
            // The ends of the range must make valid models (the points between are checked
            // as they run, and a bad one becomes a row with status invalid-params).
            let field = if a.values.is_some() {
                f("values")
            } else if a.linspace.is_some() {
                f("linspace")
            } else {
                f("logspace")
            };
            let span = a
                .values
                .as_ref()
                .map(|s| s.span())
                .or(a.linspace.as_ref().map(|s| s.span()))
                .or(a.logspace.as_ref().map(|s| s.span()));
            let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            for end in [lo, hi] {
                let mut p = base.clone_box();
                let (target, value, shown) = match physical {
                    Some(ph) if name == RPM_AXIS => {
                        let w = ph.scale().omega_h_from_rpm(end);
                        ("omega_h", w, format!("rpm = {end} (omega_h = {w})"))
                    }
                    _ => (name.as_str(), end, format!("{name} = {end}")),
                };
                p.set_f64(target, value)
                    .and_then(|_| family.build(p.as_ref()).map(|_| ()))
                    .map_err(|e| {
                        cx.err(
                            span.clone(),
                            &field,
                            format!("{shown} gives an invalid model: {e}"),
                        )
                    })?;
            }
            axes.push(Axis { name, values });
        }
        Ok(axes)
    }

    fn analysis(cx: &Ctx, a: &AnalysisSection) -> Result<AnalysisSettings, SpecError> {
        let mut s = AnalysisSettings::default();
        let count = |v: &Option<Spanned<i64>>, name: &str, min: i64, slot: &mut u32| {
            if let Some(x) = cx.count(v, &format!("analysis.{name}"), min)? {
                *slot = x;
            }
            Ok::<(), SpecError>(())
        };
        count(
            &a.transient_block,
            "transient_block",
            1,
            &mut s.transient_block,
        )?;
        count(
            &a.max_transient_periods,
            "max_transient_periods",
            0,
            &mut s.max_transient_periods,
        )?;
        count(
            &a.record_periods,
            "record_periods",
            1,
            &mut s.record_periods,
        )?;
        count(&a.p_max, "p_max", 1, &mut s.p_max)?;
        count(
            &a.samples_per_period,
            "samples_per_period",
            1,
            &mut s.samples_per_period,
        )?;
        let usize_count = |v: &Option<Spanned<i64>>, name: &str, min: i64, slot: &mut usize| {
            if let Some(x) = cx.count(v, &format!("analysis.{name}"), min)? {
                *slot = x as usize;
            }
            Ok::<(), SpecError>(())
        };
        usize_count(
            &a.lyapunov_settle_periods,
            "lyapunov_settle_periods",
            0,
            &mut s.lyapunov_settle_periods,
        )?;
        usize_count(
            &a.lyapunov_blocks,
            "lyapunov_blocks",
            2,
            &mut s.lyapunov_blocks,
        )?;
        usize_count(
            &a.lyapunov_block_periods,
            "lyapunov_block_periods",
            1,
            &mut s.lyapunov_block_periods,
        )?;
        usize_count(
            &a.lyapunov_extend,
            "lyapunov_extend",
            0,
            &mut s.lyapunov_extend,
        )?;
        if let Some(l) = &a.lyapunov {
            s.lyapunov = *l.get_ref();
        }
        let real = |v: &Option<Spanned<f64>>, name: &str, zero_ok: bool, slot: &mut f64| {
            let field = format!("analysis.{name}");
            let x = if zero_ok {
                cx.non_negative(v, &field)?
            } else {
                cx.positive(v, &field)?
            };
            if let Some(x) = x {
                *slot = x;
            }
            Ok::<(), SpecError>(())
        };
        real(
            &a.spectrum_floor,
            "spectrum_floor",
            true,
            &mut s.spectrum_floor,
        )?;
        real(
            &a.period_factor,
            "period_factor",
            false,
            &mut s.period_factor,
        )?;
        real(
            &a.stat_tolerance,
            "stat_tolerance",
            true,
            &mut s.stat_tolerance,
        )?;
        real(
            &a.lyapunov_band,
            "lyapunov_band",
            true,
            &mut s.lyapunov_band,
        )?;
        real(
            &a.lyapunov_floor,
            "lyapunov_floor",
            true,
            &mut s.lyapunov_floor,
        )?;
        real(&a.bound, "bound", false, &mut s.bound)?;
        let check = cx.word(
            &a.orbit_check,
            "analysis.orbit_check",
            &["exponents", "verify", "off"],
        )?;
        if let Some(c) = check {
            s.orbit_check = match c {
                "verify" => OrbitCheck::Verify,
                "off" => OrbitCheck::Off,
                _ => OrbitCheck::Exponents,
            };
        }
        let rule = cx.word(&a.handover, "analysis.handover", &["final", "transient"])?;
        if let Some(r) = rule {
            s.handover = match r {
                "transient" => HandoverRule::TransientEnd,
                _ => HandoverRule::Final,
            };
        }
        // The output has N_PEAKS peak columns: ask for at least that many lines.
        s.spectrum_peaks = s.spectrum_peaks.max(crate::output::N_PEAKS);
        // Confirming a period p needs at least 2p recorded periods.
        if s.record_periods < 2 * s.p_max {
            let span = a
                .record_periods
                .as_ref()
                .or(a.p_max.as_ref())
                .map(|x| x.span());
            return Err(cx.err(
                span,
                "analysis.record_periods",
                format!(
                    "record_periods = {} cannot confirm periods up to p_max = {}: \
                     needs record_periods ≥ 2·p_max = {}",
                    s.record_periods,
                    s.p_max,
                    2 * s.p_max
                ),
            ));
        }
        Ok(s)
    }

    fn integrator(cx: &Ctx, raw: &SpecFile) -> Result<Settings, SpecError> {
        let mut s = Settings::default();
        let Some(i) = raw.integrator.as_ref().map(|i| i.get_ref()) else {
            return Ok(s);
        };
        let method = cx
            .word(&i.method, "integrator.method", &["dop853", "rk4", "bdf"])?
            .unwrap_or("dop853");
        if let Some(r) = cx.positive(&i.rtol, "integrator.rtol")? {
            s.rtol = r;
        }
        if let Some(a) = cx.positive(&i.atol, "integrator.atol")? {
            s.atol = a;
        }
        if let Some(h) = cx.positive(&i.h_max, "integrator.h_max")? {
            s.h_max = h;
        }
        if let Some(m) = &i.max_steps {
            let n = *m.get_ref();
            if n < 1 {
                return Err(cx.err(
                    Some(m.span()),
                    "integrator.max_steps",
                    format!("{n} is out of range: must be an integer ≥ 1"),
                ));
            }
            s.max_steps = n as u64;
        }
        if let Some(g) = &i.grazing_events {
            s.grazing_events = *g.get_ref();
        }
        let h = cx.positive(&i.h, "integrator.h")?;
        if let (Some(hs), false) = (&i.h, method == "rk4") {
            return Err(cx.err(
                Some(hs.span()),
                "integrator.h",
                "only allowed with method = \"rk4\" (adaptive methods choose their steps)",
            ));
        }
        if let (Some(o), false) = (&i.max_order, method == "bdf") {
            return Err(cx.err(
                Some(o.span()),
                "integrator.max_order",
                "only allowed with method = \"bdf\"",
            ));
        }
        s.method = match method {
            "rk4" => match h {
                Some(h) => Method::Rk4 { h },
                None => {
                    return Err(cx.err(
                        i.method.as_ref().map(|m| m.span()),
                        "integrator.h",
                        "method = \"rk4\" needs a fixed step h > 0 (in τ)",
                    ))
                }
            },
            "bdf" => {
                let order = match &i.max_order {
                    None => 5,
                    Some(o) if (1..=5).contains(o.get_ref()) => *o.get_ref() as usize,
                    Some(o) => {
                        return Err(cx.err(
                            Some(o.span()),
                            "integrator.max_order",
                            format!("{} is out of range: allowed values 1..=5", o.get_ref()),
                        ))
                    }
                };
                Method::Bdf { max_order: order }
            }
            _ => Method::Dop853,
        };
        Ok(s)
    }

    /// Number of points (product of the axis lengths).
    pub fn n_points(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// Number of rows (values of the second axis; 1 for a 1-D sweep).
    pub fn n_rows(&self) -> usize {
        self.axes.get(1).map_or(1, |a| a.values.len())
    }

    /// Points per row (values of the first axis).
    pub fn row_len(&self) -> usize {
        self.axes[0].values.len()
    }

    /// The swept values at point `p`, one per axis.
    pub fn axis_values(&self, p: usize) -> Vec<f64> {
        let n0 = self.row_len();
        let mut v = vec![self.axes[0].values[p % n0]];
        if let Some(a1) = self.axes.get(1) {
            v.push(a1.values[p / n0]);
        }
        v
    }

    /// The model parameters at point `p` (an `rpm` axis sets `omega_h`).
    pub fn params_at(&self, p: usize) -> Result<Box<dyn Params>, ParamError> {
        self.params_with(&self.axis_values(p))
    }

    /// The model parameters with the axes at `values` (one per axis, any values, not only the
    /// grid's).
    pub fn params_with(&self, values: &[f64]) -> Result<Box<dyn Params>, ParamError> {
        let mut params = self.base.clone();
        for (axis, &v) in self.axes.iter().zip(values) {
            match &self.physical {
                Some(ph) if axis.name == RPM_AXIS => {
                    params.set_f64("omega_h", ph.scale().omega_h_from_rpm(v))?
                }
                _ => params.set_f64(&axis.name, v)?,
            }
        }
        Ok(params)
    }

    /// The base parameters of a `bevel-7dof` plan (an error for another family).
    pub fn bevel(&self) -> Result<&BevelParams, ParamError> {
        BevelFamily::params(self.base.as_ref())
    }

    /// [`Plan::params_at`] of a `bevel-7dof` plan, as the bevel pair's parameters.
    pub fn bevel_at(&self, p: usize) -> Result<BevelParams, ParamError> {
        let params = self.params_at(p)?;
        BevelFamily::params(params.as_ref()).cloned()
    }

    /// The speed conversions of a physical spec.
    pub fn speed_scale(&self) -> Option<SpeedScale> {
        self.physical.as_ref().map(Physical::scale)
    }

    /// Whether each point of a chain starts from its predecessor's final state (the
    /// continuation, orbits and basins modes), not from the initial state.
    pub fn continues(&self) -> bool {
        matches!(self.mode, Mode::Continuation | Mode::Orbits | Mode::Basins)
    }

    /// Number of chains.
    pub fn n_chains(&self) -> usize {
        if self.continues() {
            self.n_rows() * self.directions.list().len()
        } else {
            (self.n_points() * self.starts as usize).div_ceil(self.block)
        }
    }

    /// Chain `c` (0-based, `c < n_chains()`).
    pub fn chain(&self, c: usize) -> Chain {
        if self.continues() {
            let dirs = self.directions.list();
            Chain::Row {
                row: c / dirs.len(),
                branch: dirs[c % dirs.len()],
            }
        } else {
            let tasks = self.n_points() * self.starts as usize;
            let first = c * self.block;
            Chain::Block {
                first,
                len: self.block.min(tasks - first),
            }
        }
    }

    /// The tasks of chain `c`, in the order they are computed.
    pub fn tasks(&self, c: usize) -> Vec<Task> {
        match self.chain(c) {
            Chain::Row { row, branch } => {
                let n0 = self.row_len();
                let idx: Box<dyn Iterator<Item = usize>> = match branch {
                    Branch::Down => Box::new((0..n0).rev()),
                    _ => Box::new(0..n0),
                };
                idx.enumerate()
                    .map(|(k, i)| Task {
                        point: row * n0 + i,
                        branch,
                        continued: k > 0,
                    })
                    .collect()
            }
            Chain::Block { first, len } => (first..first + len)
                .map(|t| Task {
                    point: t / self.starts as usize,
                    branch: Branch::Start((t % self.starts as usize) as u32),
                    continued: false,
                })
                .collect(),
        }
    }

    /// Chains of shard `k` of `n` (1-based `k`): a contiguous range, sizes differing by at most one.
    pub fn shard_range(&self, k: usize, n: usize) -> Range<usize> {
        let c = self.n_chains();
        (c * (k - 1) / n)..(c * k / n)
    }

    /// The start state of a task that is not continued: the initial state for start 0, else
    /// the initial state plus a uniform draw from `[−spread, spread]` per component, from a
    /// generator seeded by (seed, point, start) alone, so it never depends on scheduling.
    pub fn start_state(&self, point: usize, branch: Branch) -> Vec<f64> {
        let mut y = self.initial_state.clone();
        if let Branch::Start(k) = branch {
            if k > 0 {
                let mut rng = SplitMix64::new(
                    self.seed
                        ^ (point as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                        ^ (k as u64).wrapping_mul(0xD1B5_4A32_D192_ED03),
                );
                for yi in y.iter_mut() {
                    *yi += self.spread * (2.0 * rng.next_f64() - 1.0);
                }
            }
        }
        y
    }

    /// A fingerprint of what determines the results: engine version and spec text. Part files
    /// and shards carry it so that resume and merge never mix runs of different specs.
    pub fn fingerprint(&self) -> String {
        let mut h = Fnv64::new();
        h.write(env!("CARGO_PKG_VERSION").as_bytes());
        h.write(&[0]);
        h.write(self.text.as_bytes());
        format!("{:016x}", h.0)
    }
}

/// Read `[physical]` and convert it onto `base` with the family's conversion; errors name
/// `physical.KEY` and its line.
fn physical_table(
    cx: &Ctx,
    table: &Spanned<BTreeMap<String, Spanned<toml::Value>>>,
    family: &FamilyRef,
    base: &dyn Params,
) -> Result<(Box<dyn Params>, Physical), SpecError> {
    let names = family.physical_names();
    let allowed = || {
        names
            .iter()
            .map(|(n, u)| format!("{n} [{u}]"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut pairs: Vec<(&str, f64)> = Vec::with_capacity(table.get_ref().len());
    for (key, value) in table.get_ref() {
        let x = match value.get_ref() {
            toml::Value::Float(x) => *x,
            toml::Value::Integer(i) => *i as f64,
            _ => {
                let unit = names
                    .iter()
                    .find(|(n, _)| n.eq_ignore_ascii_case(key))
                    .map_or(String::new(), |(_, u)| format!(" in {u}"));
                return Err(cx.err(
                    Some(value.span()),
                    &format!("physical.{key}"),
                    format!("must be a number{unit}"),
                ));
            }
        };
        pairs.push((key.as_str(), x));
    }
    // The value of the key an error names (names match case-insensitively).
    let locate = |name: &str| -> (String, Option<Range<usize>>) {
        match table
            .get_ref()
            .iter()
            .find(|(k, _)| k.trim().eq_ignore_ascii_case(name.trim()))
        {
            Some((k, v)) => (format!("physical.{k}"), Some(v.span())),
            None => (format!("physical.{name}"), Some(table.span())),
        }
    };
    let Some(converted) = family.physical(&pairs, base) else {
        return Err(cx.err(
            Some(table.span()),
            "physical",
            format!(
                "family {} has no physical form: give its dimensionless parameters in [model] set",
                family.name()
            ),
        ));
    };
    let c = converted.map_err(|e| match e {
        PhysicalError::Table(ParamError::Unknown { name, .. }) => {
            let (field, span) = locate(&name);
            cx.err(
                span,
                &field,
                format!(
                    "unknown physical quantity `{name}`; allowed names: {}",
                    allowed()
                ),
            )
        }
        PhysicalError::Table(e @ (ParamError::BadValue { .. } | ParamError::OutOfRange { .. })) => {
            let name = match &e {
                ParamError::BadValue { name, .. } | ParamError::OutOfRange { name, .. } => name,
                _ => unreachable!("matched above"),
            };
            let (field, span) = locate(name);
            cx.err(span, &field, e.to_string())
        }
        PhysicalError::Table(e) => cx.err(Some(table.span()), "physical", e.to_string()),
        PhysicalError::Model(e) => cx.err(
            Some(table.span()),
            "physical",
            format!("the gear pair converts to an invalid model: {e}"),
        ),
    })?;
    Ok((
        c.params,
        Physical {
            fixes_speed: c.fixes_speed,
            derived: c.derived,
        },
    ))
}

/// The `[physical]` quantities a dimensionless parameter is computed from (MODEL.md).
fn derived_from(name: &str) -> String {
    let support = |s: &str| -> Option<String> {
        let mass = if s.ends_with('p') { "m_p" } else { "m_g" };
        ["xp", "yp", "zp", "xg", "yg", "zg"]
            .contains(&s)
            .then(|| mass.to_string())
    };
    let last = name.chars().last().unwrap_or('1');
    if let Some(s) = name.strip_prefix("zeta_") {
        return match s {
            "hp" => "c_h, m_p, k_m".into(),
            "hg" => "c_h, m_g, k_m".into(),
            "h" => "c_h and the equivalent mass from j_p, j_g, r_p, r_g".into(),
            _ => support(s).map_or_else(|| "the table".into(), |m| format!("c_{s}, {m}, k_m")),
        };
    }
    match name {
        "k_hp" => "k_m, m_p".into(),
        "k_hg" => "k_m, m_g".into(),
        "f_pm" => "t_p, r_p, k_m, b_m".into(),
        "f_pv" => "t_pv, r_p, k_m, b_m".into(),
        "omega_f" => "load_fluctuation_hz, k_m".into(),
        "b" => "half_backlash, b_m".into(),
        "omega_h" => "n_1, z_1, k_m".into(),
        _ if name.starts_with("k_") => name
            .strip_prefix("k_")
            .and_then(support)
            .map_or_else(|| "the table".into(), |m| format!("{name}, {m}, k_m")),
        _ if name.starts_with("kappa") => format!("kappa{last} or k_a{last}"),
        _ if name.starts_with("epsilon") => format!("a_e{last}, b_m"),
        _ if name.starts_with("phi_e") => format!("phi_e{last}"),
        _ if name.starts_with("phi") => format!("phi{last}"),
        _ => "the table".into(),
    }
}

/// The model of one operating point of a physical spec: the `[model]` and `[physical]`
/// tables of the TOML file at `path` (any `[[axis]]`, `[run]`, … tables are ignored) at
/// pinion speed `rpm`, which sets `omega_h` (and wins over a `physical.n_1`). The returned
/// [`Derived`] lists `omega_h` among its values. For `gearsweep point --physical FILE --rpm N`.
pub fn physical_point(path: &Path, rpm: f64) -> Result<(BevelParams, Derived), SpecError> {
    let (text, file) = read_spec(path)?;
    physical_point_text(&text, &file, rpm)
}

/// [`physical_point`] of a spec text; `source` names it in errors.
pub fn physical_point_text(
    text: &str,
    source: &str,
    rpm: f64,
) -> Result<(BevelParams, Derived), SpecError> {
    let (_, params, derived) = physical_family_point_text(text, source, rpm)?;
    let cx = Ctx { file: source, text };
    let params = BevelFamily::params(params.as_ref())
        .map_err(|e| cx.err(None, "model.family", e.to_string()))?
        .clone();
    Ok((params, derived))
}

/// [`physical_point`] for a spec of any family with a `[physical]` table (the bevel pair,
/// `spur-1dof`): its family and the parameters at pinion speed `rpm`, which sets the family's
/// `omega_h`. For `gearsweep point --physical FILE --rpm N`.
pub fn physical_family_point(
    path: &Path,
    rpm: f64,
) -> Result<(FamilyRef, Box<dyn Params>, Derived), SpecError> {
    let (text, file) = read_spec(path)?;
    physical_family_point_text(&text, &file, rpm)
}

fn read_spec(path: &Path) -> Result<(String, String), SpecError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| SpecError {
        file: file.clone(),
        line: None,
        field: "(file)".into(),
        message: format!("cannot read: {e}"),
    })?;
    Ok((text, file))
}

/// [`physical_family_point`] of a spec text; `source` names it in errors.
pub fn physical_family_point_text(
    text: &str,
    source: &str,
    rpm: f64,
) -> Result<(FamilyRef, Box<dyn Params>, Derived), SpecError> {
    let cx = Ctx { file: source, text };
    let raw: SpecFile = spec::parse(text).map_err(|e| cx.toml(&e))?;
    let (family, _, mut params, physical) = Plan::model(&cx, &raw, &Families::builtin())?;
    let Some(Physical { mut derived, .. }) = physical else {
        return Err(cx.err(
            None,
            "physical",
            "no [physical] table: a speed in rpm needs the gear pair in physical units",
        ));
    };
    if !(rpm.is_finite() && rpm > 0.0) {
        return Err(cx.err(
            None,
            "rpm",
            format!("{rpm} is out of range: must be a finite pinion speed > 0 rpm"),
        ));
    }
    let w = derived.scale.omega_h_from_rpm(rpm);
    params
        .set_f64("omega_h", w)
        .and_then(|_| family.build(params.as_ref()).map(|_| ()))
        .map_err(|e| {
            cx.err(
                None,
                "rpm",
                format!("rpm = {rpm} (omega_h = {w}) gives an invalid model: {e}"),
            )
        })?;
    match derived.values.iter_mut().find(|(n, _)| *n == "omega_h") {
        Some(slot) => slot.1 = w,
        None => derived.values.insert(0, ("omega_h", w)),
    }
    Ok((family, params, derived))
}

/// FNV-1a, 64 bit: a stable hash (std's hasher may change between Rust versions).
pub(crate) struct Fnv64(pub(crate) u64);

impl Fnv64 {
    pub(crate) fn new() -> Self {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }
    pub(crate) fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linspace_has_exact_ends_and_even_steps() {
        let v = linspace(1.5, 2.5, 201);
        assert_eq!(v.len(), 201);
        assert_eq!(v[0], 1.5);
        assert_eq!(v[200], 2.5);
        assert!((v[100] - 2.0).abs() < 1e-15);
        assert_eq!(linspace(3.0, 4.0, 1), vec![3.0]);
    }

    #[test]
    fn splitmix_matches_reference_sequence() {
        // First outputs of SplitMix64 seeded with 0, as in the reference C code by Vigna.
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(r.next_u64(), 0x6e78_9e6a_a1b9_65f4);
    }

    #[test]
    fn fnv_matches_reference() {
        // FNV-1a 64 of "a" is 0xaf63dc4c8601ec8c (Fowler–Noll–Vo test vectors).
        let mut h = Fnv64::new();
        h.write(b"a");
        assert_eq!(h.0, 0xaf63_dc4c_8601_ec8c);
    }
}
