//! Basin images: a 2-D slice of initial conditions at one operating point, each start labelled
//! with the attractor it reaches (`gearsweep basins`).
//!
//! The starts are the grid of two state components (the others fixed); the attractors and the
//! labels come from [`gearsweep_solver::attractor::survey`]: a few starts analysed in full,
//! the rest placed by the early-terminating labeller. Here the survey's integrations run on a
//! rayon pool, each worker with its own analyzer, shooting and labeller (`map_init`); every
//! phase sees a fixed catalogue, so the labels do not depend on the thread count.
//!
//! Output (`--out`, atomically written): `attractors.parquet` (one row per attractor: regime,
//! period, λ, contact, basin fraction with its standard error, a representative state),
//! `starts.parquet` (one row per start: its grid values, initial state and attractor), and
//! `basins.png` / `basins.svg`. The placements are checkpointed per chunk of starts in
//! `parts/`, so a killed run resumed with `--resume` redoes only the unfinished chunk.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::arrow::array::{
    ArrayRef, Float64Array, Float64Builder, ListBuilder, StringArray, UInt32Array, UInt64Array,
};
use crate::arrow::datatypes::{DataType, Field, Schema, SchemaRef};
use crate::arrow::record_batch::RecordBatch;
use rayon::prelude::*;

use gearsweep_solver::attractor::{
    fractions, settle_by_shooting_built, survey, Attractor, AttractorSettings, Catalogue, Labeller,
    LaneLabeller, Outcome, Placed, Placement, Workers,
};
use gearsweep_solver::classify::{AnalysisSettings, Analyzer};
use gearsweep_solver::integrate::Settings;
use gearsweep_solver::model::family::{Built, Params};
use gearsweep_solver::orbit::{OrbitSettings, Shooting};
use gearsweep_solver::report::{PointReport, Regime};

use crate::error::SweepError;
use crate::families::FamilyRef;
use crate::output::{list_field, writer_properties, OpenedFile};
use crate::plan::Fnv64;
use crate::plot::{write_basins, BasinPlot};
use crate::progress::Progress;

/// One axis of the grid of starts: state component `component` (named `name`) over `n` evenly
/// spaced values from `lo` to `hi`.
#[derive(Debug, Clone, PartialEq)]
pub struct GridAxis {
    pub name: String,
    pub component: usize,
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
}

impl GridAxis {
    /// `--grid NAME=LO:HI:N`, the name one of `names` (the family's state names).
    pub fn parse(arg: &str, names: &[String]) -> Result<GridAxis, SweepError> {
        let bad = |why: String| SweepError::Option(format!("--grid {arg}: {why}"));
        let (name, rest) = arg
            .split_once('=')
            .ok_or_else(|| bad("expected NAME=LO:HI:N, e.g. x_n=-1:1.5:300".into()))?;
        let name = name.trim();
        let component = names.iter().position(|n| n == name).ok_or_else(|| {
            bad(format!(
                "unknown state component `{name}`; the model's components are {}",
                names.join(", ")
            ))
        })?;
        let parts: Vec<&str> = rest.split(':').collect();
        let [lo, hi, n] = parts[..] else {
            return Err(bad(
                "expected NAME=LO:HI:N with three values after `=`".into()
            ));
        };
        let num = |s: &str, what: &str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("{what} `{s}` is not a finite number")))
        };
        let (lo, hi) = (num(lo, "LO")?, num(hi, "HI")?);
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| bad(format!("N `{n}` is not a whole number")))?;
        if n < 2 {
            return Err(bad(format!("N = {n}: need N ≥ 2 starts along the axis")));
        }
        if n > 4096 {
            return Err(bad(format!("N = {n}: at most 4096 starts along an axis")));
        }
        if lo >= hi {
            return Err(bad(format!("LO = {lo} must be below HI = {hi}")));
        }
        Ok(GridAxis {
            name: name.to_string(),
            component,
            lo,
            hi,
            n,
        })
    }

    /// The axis's values, `lo` and `hi` exact.
    pub fn values(&self) -> Vec<f64> {
        crate::plan::linspace(self.lo, self.hi, self.n)
    }
}

/// `--state NAME=VALUE`: a fixed component of every start.
pub fn parse_state(arg: &str, names: &[String]) -> Result<(usize, f64), SweepError> {
    let bad = |why: String| SweepError::Option(format!("--state {arg}: {why}"));
    let (name, v) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected NAME=VALUE, e.g. v_n=0.1".into()))?;
    let i = names.iter().position(|n| n == name.trim()).ok_or_else(|| {
        bad(format!(
            "unknown state component `{}`; the model's components are {}",
            name.trim(),
            names.join(", ")
        ))
    })?;
    let v = v
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| bad(format!("`{v}` is not a finite number")))?;
    Ok((i, v))
}

/// What a basin image computes.
pub struct BasinJob {
    pub family: FamilyRef,
    pub params: Box<dyn Params>,
    pub analysis: AnalysisSettings,
    pub integrator: Settings,
    pub attractors: AttractorSettings,
    /// The x and y axes of the image.
    pub grid: [GridAxis; 2],
    /// The state every start has outside the two grid components.
    pub state: Vec<f64>,
    pub out: PathBuf,
}

/// How to run it.
#[derive(Debug, Clone, Default)]
pub struct BasinOptions {
    pub threads: Option<usize>,
    /// Reuse the checkpointed placements of a killed run with the same job.
    pub resume: bool,
    pub progress: bool,
    /// Starts per checkpointed placement chunk (default, when 0: 2048).
    pub chunk: usize,
    /// Stop with [`SweepError::Interrupted`] once this many placement chunks are computed (tests
    /// of resume use it in place of a kill).
    pub stop_after_chunks: Option<usize>,
    /// Place starts in SIMD-lane batches: `Auto` when the CPU has AVX2 + FMA and the model
    /// batches (the bevel pair with polynomial backlash). The same bytes either way.
    pub lanes: crate::execute::Lanes,
}

/// One attractor of the image, as the summary prints it.
#[derive(Debug, Clone, PartialEq)]
pub struct AttractorLine {
    pub id: usize,
    pub label: String,
    pub starts: usize,
    pub fraction: f64,
    pub fraction_error: f64,
}

/// What a basin run did.
#[derive(Debug, Clone, Default)]
pub struct BasinSummary {
    pub starts: usize,
    pub attractors: Vec<AttractorLine>,
    /// Starts analysed in full, and placed early by the labeller.
    pub analysed: usize,
    pub placed: usize,
    /// Mean forcing periods the labeller integrated per placed start.
    pub mean_periods: f64,
    /// Placement chunks reused from checkpoints.
    pub chunks_reused: usize,
    pub elapsed: Duration,
    pub files: Vec<PathBuf>,
}

/// Starts per checkpointed placement chunk, by default.
const CHUNK: usize = 2048;

/// A legend line: regime and period, contact, fraction.
pub fn attractor_label(a: &Attractor, fraction: f64) -> String {
    let kind = match (a.regime, a.period) {
        (Regime::Periodic, Some(p)) => format!("period {p}"),
        (r, _) => r.as_str().to_string(),
    };
    let contact = a
        .contact
        .filter(|_| a.has_points())
        .map_or(String::new(), |c| format!(", {}", c.as_str()));
    format!("{kind}{contact} ({:.1} %)", 100.0 * fraction)
}

/// The rayon workers of a survey: each thread its analyzer, shooting and labeller.
pub(crate) struct PoolWorkers<'a> {
    pool: &'a rayon::ThreadPool,
    model: &'a Built,
    starts: &'a [Vec<f64>],
    analysis: &'a AnalysisSettings,
    integrator: &'a Settings,
    attractors: &'a AttractorSettings,
    /// Placement checkpoints (basin images; a sweep checkpoints whole points instead).
    checkpoints: Option<&'a Checkpoints>,
    progress: &'a Progress,
    chunk: usize,
    /// Chunks computed so far, and the budget of them (`stop_after_chunks`).
    computed: std::sync::atomic::AtomicUsize,
    budget: usize,
    /// Set once the budget is spent: the survey then runs to its end without computing, and the
    /// run reports the interruption instead of writing results.
    interrupted: std::sync::atomic::AtomicBool,
    /// Place starts 8 at a time, one per SIMD lane (the bevel pair with polynomial backlash):
    /// the same placements bit for bit, so this is only about speed.
    pub(crate) lanes: bool,
}

impl<'a> PoolWorkers<'a> {
    /// Workers without checkpoints or a budget (a sweep's basin stage checkpoints points).
    pub(crate) fn new(
        pool: &'a rayon::ThreadPool,
        model: &'a Built,
        starts: &'a [Vec<f64>],
        analysis: &'a AnalysisSettings,
        integrator: &'a Settings,
        attractors: &'a AttractorSettings,
        progress: &'a Progress,
    ) -> PoolWorkers<'a> {
        PoolWorkers {
            pool,
            model,
            starts,
            analysis,
            integrator,
            attractors,
            checkpoints: None,
            progress,
            chunk: usize::MAX,
            computed: Default::default(),
            budget: usize::MAX,
            interrupted: Default::default(),
            lanes: false,
        }
    }

    fn dims(&self) -> (usize, usize) {
        (self.model.model().dim(), self.model.model().n_events())
    }
}

impl Workers for PoolWorkers<'_> {
    fn analyze(&self, ids: &[usize]) -> Vec<PointReport> {
        let (dim, n_events) = self.dims();
        if self.interrupted.load(std::sync::atomic::Ordering::Relaxed) {
            return ids
                .iter()
                .map(|&i| PointReport::starting(dim, &self.starts[i]))
                .collect();
        }
        self.pool.install(|| {
            ids.par_iter()
                .map_init(
                    || {
                        (
                            Analyzer::new(self.analysis, self.integrator, dim, n_events)
                                .expect("settings checked when the job started"),
                            Shooting::new(&OrbitSettings::default(), dim, n_events)
                                .expect("default orbit settings are valid"),
                        )
                    },
                    |(analyzer, shooting), &i| {
                        let mut r = analyzer.analyze_built(self.model, &self.starts[i]);
                        settle_by_shooting_built(shooting, self.model, &mut r);
                        r
                    },
                )
                .collect()
        })
    }

    fn place(&self, catalogue: &Catalogue, ids: &[usize]) -> Vec<Placement> {
        let (dim, n_events) = self.dims();
        let key = self.checkpoints.map_or(0, |c| c.key(catalogue));
        // Whether the starts batch in lanes, decided once: the bevel pair with polynomial
        // backlash under DOP853.
        let batched = match (self.lanes, self.model) {
            (true, Built::Bevel(g))
                if LaneLabeller::new(self.attractors, self.integrator, g).is_some() =>
            {
                Some(g)
            }
            _ => None,
        };
        let mut out = Vec::with_capacity(ids.len());
        for chunk in ids.chunks(self.chunk) {
            if let Some(saved) = self.checkpoints.and_then(|c| c.load(key, chunk)) {
                self.progress.inc(chunk.len() as u64);
                out.extend(saved);
                continue;
            }
            if self
                .computed
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed)
                >= self.budget
            {
                self.interrupted
                    .store(true, std::sync::atomic::Ordering::Relaxed);
                out.extend(chunk.iter().map(|_| Placement {
                    placed: Placed::Undecided,
                    periods: 0,
                    stats: Default::default(),
                }));
                continue;
            }
            let placed: Vec<Placement> = match batched {
                Some(gear) => {
                    // Groups of 4 starts per lane: enough to keep the lanes refilled, small
                    // enough to share a chunk among the threads.
                    let groups: Vec<Vec<Placement>> = self.pool.install(|| {
                        chunk
                            .par_chunks(4 * gearsweep_solver::batch::LANES)
                            .map_init(
                                || {
                                    LaneLabeller::new(self.attractors, self.integrator, gear)
                                        .expect("batchable: checked before the chunks")
                                },
                                |l, group| {
                                    let starts: Vec<&[f64]> =
                                        group.iter().map(|&i| self.starts[i].as_slice()).collect();
                                    let p = l.place_all(catalogue, &starts);
                                    self.progress.inc(group.len() as u64);
                                    p
                                },
                            )
                            .collect()
                    });
                    groups.into_iter().flatten().collect()
                }
                None => self.pool.install(|| {
                    chunk
                        .par_iter()
                        .map_init(
                            || Labeller::new(self.attractors, self.integrator, dim, n_events),
                            |l, &i| {
                                let p = l.place_built(catalogue, self.model, &self.starts[i]);
                                self.progress.inc(1);
                                p
                            },
                        )
                        .collect()
                }),
            };
            if let Some(c) = self.checkpoints {
                c.save(key, chunk, &placed);
            }
            out.extend(placed);
        }
        out
    }
}

/// Placement checkpoints: one small Parquet file per chunk, named by the job's fingerprint, the
/// catalogue the chunk was placed on and its first start.
struct Checkpoints {
    dir: PathBuf,
    job: u64,
    reused: std::sync::atomic::AtomicUsize,
    /// The first write error, reported at the end (a failed checkpoint loses nothing computed).
    failed: std::sync::Mutex<Option<SweepError>>,
}

impl Checkpoints {
    fn key(&self, c: &Catalogue) -> u64 {
        let mut h = Fnv64::new();
        h.write(&self.job.to_le_bytes());
        for a in c.attractors() {
            h.write(a.regime.as_str().as_bytes());
            h.write(&a.period.unwrap_or(0).to_le_bytes());
            for v in &a.points {
                h.write(&v.to_bits().to_le_bytes());
            }
        }
        h.0
    }

    fn path(&self, key: u64, chunk: &[usize]) -> PathBuf {
        self.dir.join(format!(
            "place-{key:016x}-{}-{}.parquet",
            chunk[0],
            chunk.len()
        ))
    }

    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("start", DataType::UInt64, false),
            Field::new("attractor", DataType::UInt64, false),
            Field::new("placed", DataType::UInt32, false),
            Field::new("periods", DataType::UInt32, false),
        ]))
    }

    fn load(&self, key: u64, chunk: &[usize]) -> Option<Vec<Placement>> {
        let path = self.path(key, chunk);
        let b = OpenedFile::open(&path).ok()?.read_all().ok()?;
        let start = crate::output::column::<UInt64Array>(&b, "start")?;
        let att = crate::output::column::<UInt64Array>(&b, "attractor")?;
        let placed = crate::output::column::<UInt32Array>(&b, "placed")?;
        let periods = crate::output::column::<UInt32Array>(&b, "periods")?;
        if b.num_rows() != chunk.len()
            || chunk
                .iter()
                .enumerate()
                .any(|(r, &i)| start.value(r) != i as u64)
        {
            return None;
        }
        self.reused
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Some(
            (0..chunk.len())
                .map(|r| Placement {
                    placed: if placed.value(r) == 1 {
                        Placed::On(att.value(r) as usize)
                    } else {
                        Placed::Undecided
                    },
                    periods: periods.value(r),
                    stats: Default::default(),
                })
                .collect(),
        )
    }

    fn save(&self, key: u64, chunk: &[usize], placed: &[Placement]) {
        let write = || -> Result<(), SweepError> {
            fs::create_dir_all(&self.dir).map_err(|e| SweepError::io(&self.dir, e))?;
            let path = self.path(key, chunk);
            let cols: Vec<ArrayRef> = vec![
                Arc::new(UInt64Array::from_iter_values(
                    chunk.iter().map(|&i| i as u64),
                )),
                Arc::new(UInt64Array::from_iter_values(placed.iter().map(
                    |p| match p.placed {
                        Placed::On(a) => a as u64,
                        Placed::Undecided => 0,
                    },
                ))),
                Arc::new(UInt32Array::from_iter_values(
                    placed
                        .iter()
                        .map(|p| matches!(p.placed, Placed::On(_)) as u32),
                )),
                Arc::new(UInt32Array::from_iter_values(
                    placed.iter().map(|p| p.periods),
                )),
            ];
            let batch = RecordBatch::try_new(Self::schema(), cols)?;
            crate::output::write_file(&path, &batch, writer_properties(&[], 1 << 16))
        };
        if let Err(e) = write() {
            let mut f = self.failed.lock().unwrap_or_else(|p| p.into_inner());
            f.get_or_insert(e);
        }
    }
}

/// The starts of the image, x fastest: `starts[iy * nx + ix]`.
pub fn grid_starts(grid: &[GridAxis; 2], state: &[f64]) -> Vec<Vec<f64>> {
    let (xs, ys) = (grid[0].values(), grid[1].values());
    let mut out = Vec::with_capacity(xs.len() * ys.len());
    for &y in &ys {
        for &x in &xs {
            let mut s = state.to_vec();
            s[grid[0].component] = x;
            s[grid[1].component] = y;
            out.push(s);
        }
    }
    out
}

/// The job as text: what its checkpoints and its files' metadata record (not the output
/// folder: a run moved elsewhere keeps its fingerprint).
fn job_metadata(job: &BasinJob) -> Vec<(String, String)> {
    let params: Vec<String> = job
        .params
        .entries()
        .into_iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    let grid: Vec<String> = job
        .grid
        .iter()
        .map(|g| format!("{}={}:{}:{}", g.name, g.lo, g.hi, g.n))
        .collect();
    vec![
        ("gearsweep.version".into(), env!("CARGO_PKG_VERSION").into()),
        ("gearsweep.kind".into(), "basins".into()),
        ("gearsweep.family".into(), job.family.name().to_string()),
        ("gearsweep.parameters".into(), params.join(" ")),
        ("gearsweep.grid".into(), grid.join(" ")),
        (
            "gearsweep.state".into(),
            job.state
                .iter()
                .map(|v| format!("{v:e}"))
                .collect::<Vec<_>>()
                .join(" "),
        ),
        ("gearsweep.analysis".into(), format!("{:?}", job.analysis)),
        (
            "gearsweep.integrator".into(),
            format!("{:?}", job.integrator),
        ),
        (
            "gearsweep.attractors".into(),
            format!("{:?}", job.attractors),
        ),
    ]
}

/// Run a basin image: survey every start, write the two Parquet files and the pictures.
pub fn run_basins(job: &BasinJob, opts: &BasinOptions) -> Result<BasinSummary, SweepError> {
    let started = Instant::now();
    job.attractors
        .check()
        .map_err(|e| SweepError::Option(e.to_string()))?;
    if opts.threads == Some(0) {
        return Err(SweepError::Option("--threads must be ≥ 1".into()));
    }
    let model = job
        .family
        .build(job.params.as_ref())
        .map_err(|e| SweepError::Option(format!("invalid model parameters: {e}")))?;
    let (dim, n_events) = (model.model().dim(), model.model().n_events());
    if model.model().forcing_period().is_none() {
        return Err(SweepError::Option(format!(
            "family {} is unforced here: basin images need a forcing period (the section)",
            job.family.name()
        )));
    }
    if job.state.len() != dim {
        return Err(SweepError::Option(format!(
            "the base state has {} components, the model {dim}",
            job.state.len()
        )));
    }
    if job.grid[0].component == job.grid[1].component {
        return Err(SweepError::Option(format!(
            "--grid: both axes are `{}`; give two different components",
            job.grid[0].name
        )));
    }
    Analyzer::new(&job.analysis, &job.integrator, dim, n_events)
        .map_err(|e| SweepError::Option(e.to_string()))?;
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = opts.threads {
        builder = builder.num_threads(t);
    }
    let pool = builder.build()?;

    let starts = grid_starts(&job.grid, &job.state);
    let meta = job_metadata(job);
    let mut h = Fnv64::new();
    for (k, v) in &meta {
        h.write(k.as_bytes());
        h.write(v.as_bytes());
    }
    let parts = job.out.join("parts");
    if !opts.resume && parts.exists() {
        fs::remove_dir_all(&parts).map_err(|e| SweepError::io(&parts, e))?;
    }
    let checkpoints = Checkpoints {
        dir: parts.clone(),
        job: h.0,
        reused: Default::default(),
        failed: Default::default(),
    };
    let progress = Progress::new(opts.progress, starts.len() as u64, 0);
    let workers = PoolWorkers {
        pool: &pool,
        model: &model,
        starts: &starts,
        analysis: &job.analysis,
        integrator: &job.integrator,
        attractors: &job.attractors,
        checkpoints: Some(&checkpoints),
        progress: &progress,
        chunk: if opts.chunk == 0 { CHUNK } else { opts.chunk },
        computed: Default::default(),
        budget: opts.stop_after_chunks.unwrap_or(usize::MAX),
        interrupted: Default::default(),
        lanes: match opts.lanes {
            crate::execute::Lanes::Auto => crate::execute::simd_lanes(),
            crate::execute::Lanes::On => true,
            crate::execute::Lanes::Off => false,
        },
    };
    let (catalogue, outcomes) = survey(job.attractors, dim, starts.len(), &workers);
    progress.finish();
    if workers
        .interrupted
        .load(std::sync::atomic::Ordering::Relaxed)
    {
        return Err(SweepError::Interrupted {
            unit: "chunks of starts",
            done: workers.budget
                + checkpoints
                    .reused
                    .load(std::sync::atomic::Ordering::Relaxed),
            total: starts.len().div_ceil(workers.chunk),
            dir: parts,
        });
    }
    if let Some(e) = checkpoints
        .failed
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .take()
    {
        return Err(e);
    }

    fs::create_dir_all(&job.out).map_err(|e| SweepError::io(&job.out, e))?;
    let names = job.family.state_names();
    let fr = fractions(&outcomes, catalogue.len());
    let frequency = job
        .family
        .frequency()
        .map(|f| (f.to_string(), job.params.get(f).unwrap_or(f64::NAN)));
    let files = vec![
        write_attractors(
            &job.out.join("attractors.parquet"),
            &meta,
            frequency.as_ref(),
            &catalogue,
            &fr,
            &names,
        )?,
        write_starts(
            &job.out.join("starts.parquet"),
            &meta,
            frequency.as_ref(),
            &job.grid,
            &starts,
            &outcomes,
        )?,
    ];
    let labels: Vec<String> = catalogue
        .attractors()
        .iter()
        .zip(&fr)
        .map(|(a, f)| attractor_label(a, f.1))
        .collect();
    let (xs, ys) = (job.grid[0].values(), job.grid[1].values());
    let cells: Vec<usize> = outcomes.iter().map(|o| o.attractor).collect();
    let title = match &frequency {
        Some((f, w)) => format!("Basins of attraction, {} at {f} = {w}", job.family.name()),
        None => format!("Basins of attraction, {}", job.family.name()),
    };
    let mut files = files;
    for ext in ["png", "svg"] {
        let path = job.out.join(format!("basins.{ext}"));
        let plot = BasinPlot {
            x: &xs,
            y: &ys,
            cells: &cells,
            labels: labels.clone(),
            title: title.clone(),
            x_label: job.grid[0].name.clone(),
            y_label: job.grid[1].name.clone(),
            width: 1100,
            height: 850,
        };
        write_basins(&plot, &path)
            .map_err(|e| SweepError::Option(format!("{}: {e}", path.display())))?;
        files.push(path);
    }
    let _ = fs::remove_dir_all(&parts);

    let placed: Vec<&Outcome> = outcomes
        .iter()
        .filter(|o| o.via == gearsweep_solver::attractor::Via::Placed)
        .collect();
    let mean_periods =
        placed.iter().map(|o| o.periods as f64).sum::<f64>() / placed.len().max(1) as f64;
    Ok(BasinSummary {
        starts: starts.len(),
        attractors: fr
            .iter()
            .enumerate()
            .map(|(id, &(k, f, e))| AttractorLine {
                id,
                label: labels[id].clone(),
                starts: k,
                fraction: f,
                fraction_error: e,
            })
            .collect(),
        analysed: outcomes.len() - placed.len(),
        placed: placed.len(),
        mean_periods,
        chunks_reused: checkpoints
            .reused
            .load(std::sync::atomic::Ordering::Relaxed),
        elapsed: started.elapsed(),
        files,
    })
}

fn write_batch(
    path: &Path,
    meta: &[(String, String)],
    batch: RecordBatch,
) -> Result<PathBuf, SweepError> {
    crate::output::write_file(path, &batch, writer_properties(meta, 1 << 16))?;
    Ok(path.to_path_buf())
}

/// The columns of `attractors.parquet` that describe an attractor (regime through `state`),
/// one row per entry of `atts` with its `(starts, fraction, error)`: shared by basin images and
/// `mode = "basins"`.
pub(crate) fn attractor_columns(
    atts: &[&Attractor],
    fr: &[(usize, f64, f64)],
    dim: usize,
) -> Vec<(Field, ArrayRef)> {
    let f64s = |f: &dyn Fn(&Attractor) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(atts.iter().map(|a| f(a))))
    };
    let mut state = ListBuilder::new(Float64Builder::new());
    for a in atts {
        state.values().append_slice(a.state(dim));
        state.append(true);
    }
    vec![
        (
            Field::new("regime", DataType::Utf8, false),
            Arc::new(StringArray::from_iter_values(
                atts.iter().map(|a| a.regime.as_str()),
            )),
        ),
        (
            Field::new("period", DataType::UInt32, true),
            Arc::new(UInt32Array::from_iter(atts.iter().map(|a| a.period))),
        ),
        (
            Field::new("lyapunov_max", DataType::Float64, false),
            f64s(&|a| a.lyapunov_max),
        ),
        (
            Field::new("lyapunov_per_period", DataType::Float64, false),
            f64s(&|a| a.lyapunov_per_period),
        ),
        (
            Field::new("floquet_max", DataType::Float64, true),
            Arc::new(Float64Array::from_iter(atts.iter().map(|a| a.floquet_max))),
        ),
        (
            Field::new("contact_label", DataType::Utf8, true),
            Arc::new(StringArray::from_iter(atts.iter().map(|a| {
                a.contact.filter(|_| a.has_points()).map(|c| c.as_str())
            }))),
        ),
        (
            Field::new("xn_min", DataType::Float64, false),
            f64s(&|a| a.xn_min),
        ),
        (
            Field::new("xn_max", DataType::Float64, false),
            f64s(&|a| a.xn_max),
        ),
        (
            Field::new("fraction", DataType::Float64, false),
            Arc::new(Float64Array::from_iter_values(fr.iter().map(|f| f.1))),
        ),
        (
            Field::new("fraction_error", DataType::Float64, false),
            Arc::new(Float64Array::from_iter_values(fr.iter().map(|f| f.2))),
        ),
        (
            Field::new("starts", DataType::UInt64, false),
            Arc::new(UInt64Array::from_iter_values(fr.iter().map(|f| f.0 as u64))),
        ),
        // The design attractor of a disturbance survey was reached from the initial state,
        // not from one of the starts: no first start.
        (
            Field::new("first_start", DataType::UInt64, true),
            Arc::new(UInt64Array::from_iter(atts.iter().map(|a| {
                (a.first_start != usize::MAX).then_some(a.first_start as u64)
            }))),
        ),
        (list_field("state"), Arc::new(state.finish())),
    ]
}

/// `attractors.parquet`: one row per attractor of the point.
pub(crate) fn write_attractors(
    path: &Path,
    meta: &[(String, String)],
    frequency: Option<&(String, f64)>,
    catalogue: &Catalogue,
    fr: &[(usize, f64, f64)],
    names: &[String],
) -> Result<PathBuf, SweepError> {
    let atts = catalogue.attractors();
    let n = atts.len();
    let dim = catalogue.dim();
    let mut fields = vec![Field::new("point", DataType::UInt64, false)];
    let mut cols: Vec<ArrayRef> = vec![Arc::new(UInt64Array::from(vec![0u64; n]))];
    if let Some((f, w)) = frequency {
        fields.push(Field::new(f, DataType::Float64, false));
        cols.push(Arc::new(Float64Array::from(vec![*w; n])));
    }
    fields.push(Field::new("attractor", DataType::UInt32, false));
    cols.push(Arc::new(UInt32Array::from_iter_values(0..n as u32)));
    let rows: Vec<&Attractor> = atts.iter().collect();
    for (f, c) in attractor_columns(&rows, fr, dim) {
        fields.push(f);
        cols.push(c);
    }
    let mut meta = meta.to_vec();
    meta.push(("gearsweep.state_names".into(), names.join(",")));
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), cols)?;
    write_batch(path, &meta, batch)
}

/// `starts.parquet`: one row per start, its grid values, initial state and attractor.
fn write_starts(
    path: &Path,
    meta: &[(String, String)],
    frequency: Option<&(String, f64)>,
    grid: &[GridAxis; 2],
    starts: &[Vec<f64>],
    outcomes: &[Outcome],
) -> Result<PathBuf, SweepError> {
    let n = starts.len();
    let mut fields = vec![Field::new("point", DataType::UInt64, false)];
    let mut cols: Vec<ArrayRef> = vec![Arc::new(UInt64Array::from(vec![0u64; n]))];
    if let Some((f, w)) = frequency {
        fields.push(Field::new(f, DataType::Float64, false));
        cols.push(Arc::new(Float64Array::from(vec![*w; n])));
    }
    fields.push(Field::new("start", DataType::UInt64, false));
    cols.push(Arc::new(UInt64Array::from_iter_values(0..n as u64)));
    for g in grid {
        fields.push(Field::new(&g.name, DataType::Float64, false));
        cols.push(Arc::new(Float64Array::from_iter_values(
            starts.iter().map(|s| s[g.component]),
        )));
    }
    let mut init = ListBuilder::new(Float64Builder::new());
    for s in starts {
        init.values().append_slice(s);
        init.append(true);
    }
    fields.extend([
        list_field("initial_state"),
        Field::new("attractor", DataType::UInt32, false),
        Field::new("via", DataType::Utf8, false),
        Field::new("periods", DataType::UInt32, false),
    ]);
    cols.extend([
        Arc::new(init.finish()) as ArrayRef,
        Arc::new(UInt32Array::from_iter_values(
            outcomes.iter().map(|o| o.attractor as u32),
        )),
        Arc::new(StringArray::from_iter_values(
            outcomes.iter().map(|o| o.via.as_str()),
        )),
        Arc::new(UInt32Array::from_iter_values(
            outcomes.iter().map(|o| o.periods),
        )),
    ]);
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), cols)?;
    write_batch(path, meta, batch)
}
