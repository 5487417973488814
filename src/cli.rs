//! Command-line arguments and dispatch to the subcommands.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand, ValueEnum};

/// Nonlinear dynamics of geared drivetrains: regime maps, bifurcation diagrams, Parquet output.
#[derive(Debug, Parser)]
#[command(
    name = "gearsweep",
    version,
    about,
    after_help = "Examples: the paper's sweep into ./gearsweep-out/paper/, then one point of it\n  \
                  gearsweep run\n  \
                  gearsweep point --omega 1.96"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// The widest compiled copy of the step loops to use: `auto` (the widest the CPU runs:
    /// AVX-512, else AVX2 + FMA, else baseline x86-64), `avx2` or `baseline`. Every copy gives
    /// the same numbers bit for bit; `avx2` is for CPUs that lower their clock under 512-bit
    /// code.
    #[arg(long, global = true, value_enum, default_value_t = KernelsArg::Auto)]
    pub kernels: KernelsArg,
}

/// `--kernels`: the widest copy of the step loops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum KernelsArg {
    Auto,
    Avx2,
    Baseline,
}

impl KernelsArg {
    fn limit(self) -> gearsweep_solver::integrate::Kernels {
        use gearsweep_solver::integrate::Kernels;
        match self {
            KernelsArg::Auto => Kernels::Avx512,
            KernelsArg::Avx2 => Kernels::Avx2,
            KernelsArg::Baseline => Kernels::Baseline,
        }
    }
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a sweep spec (default: the embedded paper sweep) into Parquet files and pictures.
    #[command(after_help = "Example: a 2-D regime map on 2 threads, into map/\n  \
                            gearsweep run sweeps/map-omega-b.toml --out map --threads 2")]
    Run(RunArgs),
    /// Check a sweep spec without running it.
    #[command(after_help = "Example:\n  gearsweep validate sweeps/wide.toml")]
    Validate {
        /// The TOML spec.
        spec: PathBuf,
    },
    /// Merge the shard files of a sharded run folder into the final files.
    #[command(
        after_help = "Example: after `gearsweep run SPEC --shard K/4 --out map` for K = 1..4\n  \
                            gearsweep merge map"
    )]
    Merge {
        /// The run folder (holding `regimes/part-*.parquet` and `poincare/part-*.parquet`).
        dir: PathBuf,
        /// Worker threads for the stage after the sweep (`mode = "orbits"` or `"basins"`,
        /// which the shards leave to the merge); default: all cores.
        #[arg(long)]
        threads: Option<usize>,
        /// No progress lines.
        #[arg(long)]
        quiet: bool,
    },
    /// Speed ranges to avoid in a finished run: not period-1, or teeth separating. Writes
    /// `zones.csv` and `zones.parquet` into the run folder.
    #[command(
        after_help = "Example: after `gearsweep run`\n  gearsweep zones gearsweep-out/paper"
    )]
    Zones {
        /// The run folder (holding `regimes.parquet`).
        dir: PathBuf,
    },
    /// Run a regression spec's operating points and fail (exit 1) when a label changed.
    #[command(after_help = "Example:\n  gearsweep check sweeps/regression-paper.toml")]
    Check {
        /// The regression spec (e.g. `sweeps/regression-paper.toml`).
        spec: PathBuf,
        /// Worker threads (default: one per core).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Simulate and classify one operating point.
    #[command(
        after_help = "Example: the period-8 point of the paper, with its figure\n  \
                            gearsweep point --omega 1.96 --plot fig.png"
    )]
    Point(PointArgs),
    /// Refine a periodic orbit of one operating point by shooting, with its Floquet
    /// multipliers and stability. Starts from the attractor the regular analysis finds from
    /// rest (or from `--guess`); exits 1 when the refinement does not converge.
    #[command(
        after_help = "Examples: the period-1 orbit of the paper at 1.5, then the stable \
                            period-1 orbit that coexists with the chaos at 2.5\n  \
                            gearsweep orbit --omega 1.5 --plot orbit.png\n  \
                            gearsweep orbit --omega 2.5 --period 1 --json"
    )]
    Orbit(OrbitArgs),
    /// Basins of attraction: a 2-D grid of initial conditions at one operating point, each start
    /// labelled with the attractor it reaches. Writes attractors.parquet (each attractor with
    /// its basin fraction and standard error), starts.parquet (every start and its attractor)
    /// and basins.png / basins.svg.
    #[command(
        after_help = "Example: the paper pair at ω_h = 1.85 over the mesh displacement and its \
                            rate, 300 × 300 starts\n  \
                            gearsweep basins --omega 1.85 --grid x_n=-1:1.5:300 --grid v_n=-1:1:300 --out basins-1.85"
    )]
    Basins(BasinsArgs),
    /// List the model families, their parameters (meaning, valid range) and presets.
    #[command(
        after_help = "Examples:\n  gearsweep presets\n  gearsweep presets --family spur-1dof"
    )]
    Presets(PresetsArgs),
}

#[derive(Debug, Args)]
pub struct BasinsArgs {
    /// Forcing frequency (dimensionless): the family's frequency parameter.
    #[arg(long)]
    pub omega: f64,
    /// Model family (see `gearsweep presets`).
    #[arg(long, default_value = "bevel-7dof")]
    pub family: String,
    /// Model preset (default: the family's first).
    #[arg(long)]
    pub preset: Option<String>,
    /// Override a model parameter: `--set name=value` (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// A grid axis of initial conditions: a state component, its range and the number of starts
    /// (give it twice: x then y), e.g. `--grid x_n=-1:1.5:300`.
    #[arg(long, value_name = "NAME=LO:HI:N", required = true)]
    pub grid: Vec<String>,
    /// A fixed component of every start (repeatable; the others are 0), e.g. `--state v_n=0.1`.
    #[arg(long = "state", value_name = "NAME=VALUE")]
    pub state: Vec<String>,
    /// Output folder.
    #[arg(long, default_value = "gearsweep-out/basins")]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Continue a killed run from its checkpoints (the same job only).
    #[arg(long)]
    pub resume: bool,
    /// Starts per checkpoint: a killed run loses at most this many placements.
    #[arg(long, value_name = "N", default_value_t = 2048)]
    pub chunk: usize,
    /// Transient budget of the full analyses, in forcing periods.
    #[arg(long)]
    pub transient: Option<u32>,
    /// Forcing periods the labeller integrates before a start is left to the full analysis.
    #[arg(long, value_name = "N")]
    pub max_periods: Option<u32>,
    /// Relative and absolute tolerance of the integrator (default 1e-9).
    #[arg(long)]
    pub tol: Option<f64>,
    /// Place starts 8 at a time, one per SIMD lane (`auto`: when the CPU has AVX2 + FMA and
    /// the model batches); the same bytes either way.
    #[arg(long, value_name = "auto|on|off", default_value = "auto",
          value_parser = gearsweep_sweep::Lanes::parse)]
    pub lanes: gearsweep_sweep::Lanes,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct OrbitArgs {
    /// Meshing frequency ω_h (dimensionless).
    #[arg(long)]
    pub omega: f64,
    /// Period in forcing periods (default: the attractor's, or the guess file's).
    #[arg(long, value_name = "P")]
    pub period: Option<usize>,
    /// Model family (see `gearsweep presets`); `--omega` sets its frequency parameter.
    #[arg(long, default_value = "bevel-7dof")]
    pub family: String,
    /// Model preset (see `gearsweep presets`; default: the family's, `paper` for the bevel pair).
    #[arg(long)]
    pub preset: Option<String>,
    /// Override a model parameter: `--set name=value` (repeatable), e.g. `--set b=0.3`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Start from a state in a JSON file: the output of `orbit --json` or `point --json`, or an
    /// array of the model's state components.
    #[arg(long, value_name = "FILE")]
    pub guess: Option<PathBuf>,
    /// Integration tolerance (rtol = atol) of the map and its variational equation (default
    /// 1e-12).
    #[arg(long)]
    pub tol: Option<f64>,
    /// Print one JSON object instead of the readable summary.
    #[arg(long)]
    pub json: bool,
    /// Draw the multipliers in the complex plane (with the unit circle) beside the orbit's phase
    /// plane, to this PNG or SVG file.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Which integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IntegratorName {
    Dop853,
    Rk4,
    Bdf,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The TOML spec; without it, the embedded paper sweep (`sweeps/paper.toml`).
    pub spec: Option<PathBuf>,
    /// Output folder (overrides the spec's `[output] dir`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: one per core). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Finish an interrupted run without redoing its finished points.
    #[arg(long)]
    pub resume: bool,
    /// Run only shard K of N (1-based, e.g. `--shard 2/4`); `gearsweep merge DIR` joins them.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<(usize, usize)>,
    /// No progress bar or log lines.
    #[arg(long)]
    pub quiet: bool,
    /// Analyse 8 points at a time, one per SIMD lane: auto (the default) when there are at
    /// least 4 chains per lane and thread and the CPU has AVX2 + FMA, on, or off. The same results bit for bit either
    /// way; 1.3-1.65x faster on independent sweeps of 100-1,000 points (docs/performance.md,
    /// section 3b).
    /// A bare `--lanes` means on.
    #[arg(long, value_name = "auto|on|off", default_value = "auto", num_args = 0..=1,
          default_missing_value = "on", value_parser = gearsweep_sweep::Lanes::parse)]
    pub lanes: gearsweep_sweep::Lanes,
    /// A chain checkpoints its rows and hand-over state every N points (or every
    /// --checkpoint-seconds, whichever comes first): a killed run resumes from there.
    #[arg(long, value_name = "N", default_value_t = 100)]
    pub checkpoint_points: usize,
    /// A chain checkpoints at least every S seconds (checked between points).
    #[arg(long, value_name = "S", default_value_t = 60.0)]
    pub checkpoint_seconds: f64,
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (k, n) = s
        .split_once('/')
        .ok_or_else(|| format!("`{s}`: expected K/N, e.g. 1/4"))?;
    let k: usize = k
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: K must be a whole number"))?;
    let n: usize = n
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: N must be a whole number"))?;
    if n == 0 || k == 0 || k > n {
        return Err(format!("`{s}`: need 1 ≤ K ≤ N"));
    }
    Ok((k, n))
}

#[derive(Debug, Args)]
pub struct PointArgs {
    /// Model family: bevel-7dof (default), spur-1dof, duffing (see `gearsweep presets`).
    #[arg(long, default_value = "bevel-7dof")]
    pub family: String,
    /// Forcing frequency (dimensionless): the family's frequency parameter (ω_h of the bevel
    /// pair, Ω of the spur pair, ω of the Duffing oscillator).
    #[arg(long, conflicts_with = "physical")]
    pub omega: Option<f64>,
    /// A spec whose `[physical]` table gives the gear pair in SI units (with `--rpm`).
    #[arg(long, value_name = "SPEC", requires = "rpm")]
    pub physical: Option<PathBuf>,
    /// Pinion speed in rpm (with `--physical`).
    #[arg(long, requires = "physical")]
    pub rpm: Option<f64>,
    /// Model preset (see `gearsweep presets`; default: the family's first).
    #[arg(long)]
    pub preset: Option<String>,
    /// Override a model parameter: `--set name=value` (repeatable), e.g. `--set b=0.3`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Transient budget: at most this many forcing periods before recording (the transient
    /// ends earlier when the stroboscopic sequence has settled).
    #[arg(long)]
    pub transient: Option<usize>,
    /// Forcing periods recorded after the transient.
    #[arg(long)]
    pub record: Option<usize>,
    /// Forcing periods of the Lyapunov run (10 blocks; more periods narrow λ's error band).
    #[arg(long, value_name = "N")]
    pub lyapunov_periods: Option<usize>,
    /// Print one JSON object instead of the readable summary.
    #[arg(long)]
    pub json: bool,
    /// Compute the full spectrum of Lyapunov exponents (14) instead of the largest only.
    #[arg(long)]
    pub spectrum: bool,
    /// Integrator.
    #[arg(long, value_enum, default_value = "dop853")]
    pub integrator: IntegratorName,
    /// Relative and absolute tolerance of the adaptive integrators.
    #[arg(long)]
    pub tol: Option<f64>,
    /// Step of the fixed-step RK4 integrator (τ units).
    #[arg(long)]
    pub h: Option<f64>,
    /// Draw the paper's point figure (time histories, phase plane, Poincaré map, spectrum) to
    /// this PNG or SVG file, and the six support displacements next to it (`*-supports.*`).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

pub fn dispatch(cli: Cli) -> Result<ExitCode> {
    // Before any integrator is built: they take their copy when built.
    gearsweep_solver::integrate::Kernels::limit(cli.kernels.limit());
    match cli.command {
        Command::Run(a) => crate::sweep::run(&a),
        Command::Validate { spec } => crate::sweep::validate(&spec),
        Command::Merge {
            dir,
            threads,
            quiet,
        } => crate::sweep::merge(&dir, threads, quiet),
        Command::Zones { dir } => crate::sweep::zones(&dir),
        Command::Check { spec, threads } => crate::sweep::check(&spec, threads),
        Command::Point(a) => crate::point::run(&a),
        Command::Orbit(a) => crate::orbit::run(&a),
        Command::Basins(a) => crate::basins::run(&a),
        Command::Presets(a) => crate::point::presets(&a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// The `gearsweep` command lines of a text: lines of its fenced code blocks that start with
    /// `gearsweep ` or `cargo run --release -- `, as argument vectors (a trailing `# comment`,
    /// `|| …` or `> file` dropped).
    fn command_lines(text: &str) -> Vec<Vec<String>> {
        let mut fenced = false;
        let mut lines = Vec::new();
        for line in text.lines() {
            let t = line.trim();
            if t.starts_with("```") {
                fenced = !fenced;
                continue;
            }
            if fenced {
                lines.extend(command_line(t));
            }
        }
        lines
    }

    fn command_line(line: &str) -> Option<Vec<String>> {
        let rest = line
            .strip_prefix("cargo run --release -- ")
            .or_else(|| line.strip_prefix("gearsweep "))?;
        let rest = rest.split(" #").next().unwrap_or(rest);
        let rest = rest.split(" ||").next().unwrap_or(rest);
        let rest = rest.split(" >").next().unwrap_or(rest);
        let mut args = vec!["gearsweep".to_string()];
        args.extend(rest.split_whitespace().map(str::to_string));
        Some(args)
    }

    #[test]
    fn the_command_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    /// Every command line the README shows parses with this parser, and every subcommand is
    /// shown there at least once.
    #[test]
    fn every_command_in_the_readme_parses() {
        let readme = include_str!("../README.md");
        let lines = command_lines(readme);
        assert!(
            lines.len() >= 10,
            "found only {} command lines",
            lines.len()
        );
        for args in &lines {
            if let Err(e) = Cli::try_parse_from(args) {
                panic!("README: `{}` does not parse:\n{e}", args.join(" "));
            }
        }
        for sub in Cli::command().get_subcommands() {
            let name = sub.get_name();
            if name == "help" {
                continue;
            }
            assert!(
                lines.iter().any(|a| a[1] == name),
                "README shows no `gearsweep {name}` command line"
            );
        }
    }

    /// `gearsweep --help` and each subcommand's `--help` end with an example of that command,
    /// and the example parses.
    #[test]
    fn every_help_text_has_an_example_that_parses() {
        let cli = Cli::command();
        let mut commands: Vec<(String, &clap::Command)> = vec![("gearsweep".into(), &cli)];
        for sub in cli.get_subcommands().filter(|s| s.get_name() != "help") {
            commands.push((sub.get_name().to_string(), sub));
        }
        for (name, cmd) in commands {
            let help = cmd
                .get_after_help()
                .map(|h| h.to_string())
                .unwrap_or_default();
            let examples: Vec<Vec<String>> = help
                .lines()
                .filter_map(|l| command_line(l.trim()))
                .collect();
            let own = |a: &Vec<String>| name == "gearsweep" || a[1] == name;
            assert!(
                examples.iter().any(own),
                "`{name} --help` has no example of itself: {help:?}"
            );
            for args in &examples {
                if let Err(e) = Cli::try_parse_from(args) {
                    panic!("`{name} --help`: `{}` does not parse:\n{e}", args.join(" "));
                }
            }
        }
    }
}

#[derive(Debug, Args)]
pub struct PresetsArgs {
    /// Only this family (default: every family).
    #[arg(long)]
    pub family: Option<String>,
}
