//! The end-of-run summary, built from the regimes rows as they are written (so a resumed run,
//! a merge and an uninterrupted run summarise the same data the same way).
//!
//! For a 1-D sweep it is a table of intervals of the swept parameter per label and branch
//! (`1.500–1.900  period-1  (up)`); for a 2-D map, the count of points per label and branch.
//! Memory grows with the number of intervals, not of points.

use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

use crate::arrow::array::{Array, Float64Array, StringArray, UInt32Array};
use crate::arrow::record_batch::RecordBatch;

use crate::progress::format_duration;

/// A run of consecutive points of one branch (and row) with the same label.
#[derive(Debug, Clone, PartialEq)]
pub struct Interval {
    pub branch: String,
    /// First and last value of the first axis in the run, in sweep order.
    pub from: f64,
    pub to: f64,
    /// `period-N`, `quasi-periodic`, `chaotic`, `unbounded`, `unconverged`, or a failure status.
    pub label: String,
    pub points: usize,
}

/// What a run, a resume or a merge produced.
#[derive(Debug, Clone, Default)]
pub struct RunSummary {
    /// The spec's name (path or embedded).
    pub spec: String,
    pub out_dir: PathBuf,
    /// Files written, in order.
    pub files: Vec<PathBuf>,
    pub axes: Vec<String>,
    /// Rows of `regimes` and `poincare` written.
    pub regime_rows: u64,
    pub poincare_rows: u64,
    /// Chains of this run (or shard), how many were computed now and how many reused from parts.
    pub chains: usize,
    pub chains_computed: usize,
    pub chains_reused: usize,
    /// Points of unfinished chains taken from their checkpoints instead of being computed.
    pub points_resumed: u64,
    /// `Some((k, n))` for shard k of n.
    pub shard: Option<(usize, usize)>,
    /// Chains of the whole plan (all shards).
    pub plan_chains: usize,
    pub elapsed: Duration,
    /// The points computed now were analysed in SIMD-lane batches (`RunOptions::lanes`).
    pub batched: bool,
    /// Point by point (not batched): the time spent analysing the points computed now, summed
    /// over the workers, and the critical path, the longest chain's: the time each point took
    /// to hand over the state the next one started from, plus its last point's analysis. No
    /// thread count runs the chains faster than `critical_path`; `work / critical_path` is
    /// how many threads they can keep busy. Zero when not measured (batched runs).
    pub work: Duration,
    pub critical_path: Duration,
    /// Analyses started from a provisional hand-over that was then revoked (redone).
    pub redone: Duration,
    /// Rows per status (`ok`, `unbounded`, ...).
    pub status_counts: BTreeMap<String, u64>,
    /// 1-D sweeps: the intervals, in the order written.
    pub intervals: Vec<Interval>,
    /// 2-D maps: points per (branch, label).
    pub label_counts: BTreeMap<(String, String), u64>,
    /// `mode = "orbits"`: the orbit stage.
    pub orbits: Option<crate::orbits::OrbitsSummary>,
    /// `mode = "basins"`: the attractor survey of every point.
    pub basins: Option<crate::attractors::BasinsSummary>,
}

/// Accumulates the summary from regimes batches.
pub(crate) struct SummaryBuilder {
    axis0: String,
    one_d: bool,
    summary: RunSummary,
    /// The open interval of each branch, with the row it belongs to (rows of different
    /// branches interleave in multistart sweeps), and the order branches first appeared in.
    open: BTreeMap<String, (Interval, u32)>,
    branch_order: Vec<String>,
    row_len: u32,
}

impl SummaryBuilder {
    pub(crate) fn new(axes: &[String], row_len: usize, summary: RunSummary) -> SummaryBuilder {
        SummaryBuilder {
            axis0: axes.first().cloned().unwrap_or_default(),
            one_d: axes.len() == 1,
            summary: RunSummary {
                axes: axes.to_vec(),
                ..summary
            },
            open: BTreeMap::new(),
            branch_order: Vec::new(),
            row_len: row_len.max(1) as u32,
        }
    }

    /// Feed one regimes batch (the schema of [`crate::output::Layout`]).
    pub(crate) fn add(&mut self, batch: &RecordBatch) {
        let col = |name: &str| batch.column_by_name(name);
        let (Some(point), Some(axis), Some(branch), Some(regime), Some(period), Some(status)) = (
            col("point").and_then(|c| c.as_any().downcast_ref::<UInt32Array>()),
            col(&self.axis0).and_then(|c| c.as_any().downcast_ref::<Float64Array>()),
            col("branch").and_then(|c| c.as_any().downcast_ref::<StringArray>()),
            col("regime").and_then(|c| c.as_any().downcast_ref::<StringArray>()),
            col("period").and_then(|c| c.as_any().downcast_ref::<UInt32Array>()),
            col("status").and_then(|c| c.as_any().downcast_ref::<StringArray>()),
        ) else {
            return;
        };
        self.summary.regime_rows += batch.num_rows() as u64;
        for i in 0..batch.num_rows() {
            let label = if regime.is_null(i) {
                status.value(i).to_string()
            } else if regime.value(i) == "periodic" && !period.is_null(i) {
                format!("period-{}", period.value(i))
            } else {
                regime.value(i).to_string()
            };
            *self
                .summary
                .status_counts
                .entry(status.value(i).to_string())
                .or_default() += 1;
            if !self.one_d {
                *self
                    .summary
                    .label_counts
                    .entry((branch.value(i).to_string(), label))
                    .or_default() += 1;
                continue;
            }
            let x = axis.value(i);
            let row = point.value(i) / self.row_len;
            let b = branch.value(i);
            match self.open.get_mut(b) {
                Some((iv, r)) if *r == row && iv.label == label => {
                    iv.to = x;
                    iv.points += 1;
                }
                _ => {
                    if !self.open.contains_key(b) {
                        self.branch_order.push(b.to_string());
                    }
                    let fresh = Interval {
                        branch: b.to_string(),
                        from: x,
                        to: x,
                        label,
                        points: 1,
                    };
                    if let Some((iv, _)) = self.open.insert(b.to_string(), (fresh, row)) {
                        self.summary.intervals.push(iv);
                    }
                }
            }
        }
    }

    pub(crate) fn finish(mut self) -> RunSummary {
        let open = std::mem::take(&mut self.open);
        self.summary
            .intervals
            .extend(open.into_values().map(|(iv, _)| iv));
        // Grouped by branch (in order of first appearance), each in sweep order (stable sort).
        let order = &self.branch_order;
        let rank = |b: &str| order.iter().position(|o| o == b).unwrap_or(usize::MAX);
        self.summary.intervals.sort_by_key(|iv| rank(&iv.branch));
        self.summary
    }
}

impl fmt::Display for RunSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let shard = match self.shard {
            Some((k, n)) => format!(" (shard {k} of {n})"),
            None => String::new(),
        };
        writeln!(
            f,
            "{}{}: {} rows, {} Poincaré points in {}",
            self.spec,
            shard,
            self.regime_rows,
            self.poincare_rows,
            self.out_dir.display()
        )?;
        writeln!(
            f,
            "chains: {} ({} computed, {} resumed{}), {}{}",
            self.chains,
            self.chains_computed,
            self.chains_reused,
            if self.points_resumed > 0 {
                format!(
                    "; {} points of unfinished chains resumed from checkpoints",
                    self.points_resumed
                )
            } else {
                String::new()
            },
            format_duration(self.elapsed),
            if self.batched {
                ", in SIMD-lane batches"
            } else {
                ""
            }
        )?;
        if !self.work.is_zero() && !self.critical_path.is_zero() {
            writeln!(
                f,
                "work: {} of analysis, critical path {} (keeps {:.1} threads busy){}",
                format_duration(self.work),
                format_duration(self.critical_path),
                self.work.as_secs_f64() / self.critical_path.as_secs_f64(),
                if self.redone.is_zero() {
                    String::new()
                } else {
                    format!(
                        ", {} redone after revoked hand-overs",
                        format_duration(self.redone)
                    )
                }
            )?;
        }
        if let Some((k, n)) = self.shard {
            // A continuation is one chain per direction and a chain is never split: shards
            // beyond the chain count have nothing to do (their files are empty, merge takes them).
            if n > self.plan_chains {
                writeln!(
                    f,
                    "note: {n} shards for {} chains: {} of the shards get no chain{} (a chain is \
                     never split across shards; a continuation has one per direction)",
                    self.plan_chains,
                    n - self.plan_chains,
                    if self.chains == 0 {
                        format!(", shard {k} among them: its files are empty")
                    } else {
                        String::new()
                    }
                )?;
            }
        }
        let counts: Vec<String> = self
            .status_counts
            .iter()
            .map(|(s, n)| format!("{s} {n}"))
            .collect();
        if !counts.is_empty() {
            writeln!(f, "status: {}", counts.join(", "))?;
        }
        if !self.intervals.is_empty() {
            let name = self.axes.first().map(String::as_str).unwrap_or("x");
            writeln!(f, "{name} intervals:")?;
            for iv in compact(&self.intervals) {
                let (lo, hi) = if iv.from <= iv.to {
                    (iv.from, iv.to)
                } else {
                    (iv.to, iv.from)
                };
                let range = if lo == hi {
                    fmt_num(lo)
                } else {
                    format!("{}–{}", fmt_num(lo), fmt_num(hi))
                };
                let points = if iv.points == 1 {
                    String::new()
                } else {
                    format!(", {} points", iv.points)
                };
                writeln!(f, "  {range:<15} {} ({}{points})", iv.label, iv.branch)?;
            }
        }
        if !self.label_counts.is_empty() {
            writeln!(f, "points per regime:")?;
            for ((branch, label), n) in &self.label_counts {
                writeln!(f, "  {label:<16} ({branch})  {n}")?;
            }
        }
        if let Some(o) = &self.orbits {
            let name = self.axes.first().map(String::as_str).unwrap_or("x");
            writeln!(
                f,
                "orbits: {} branches, {} points, {} bifurcations",
                o.branches,
                o.points,
                o.bifurcations.len()
            )?;
            let mut located = o.bifurcations.clone();
            located.sort_by(|a, b| a.1.total_cmp(&b.1));
            for (kind, at, period) in &located {
                writeln!(f, "  {kind:<16} {name} = {at:.10}  (period {period})")?;
            }
            for why in &o.skipped {
                writeln!(f, "  not followed: {why}")?;
            }
        }
        if let Some(b) = &self.basins {
            let names = self.axes.join(", ");
            writeln!(
                f,
                "attractors: {} along the sweep ({} points{})",
                b.attractors,
                b.points,
                if b.points_reused > 0 {
                    format!(", {} resumed", b.points_reused)
                } else {
                    String::new()
                }
            )?;
            let at = |v: &[f64]| {
                v.iter()
                    .map(|x| {
                        let s = format!("{x:.6}");
                        s.trim_end_matches('0').trim_end_matches('.').to_string()
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            for (id, label, v) in &b.births {
                writeln!(f, "  born   {id:>3} at {names} = {}: {label}", at(v))?;
            }
            for (id, label, v) in &b.deaths {
                writeln!(f, "  dies   {id:>3} after {names} = {}: {label}", at(v))?;
            }
            for why in &b.failed {
                writeln!(f, "  not surveyed: {why}")?;
            }
        }
        for p in &self.files {
            writeln!(f, "wrote {}", p.display())?;
        }
        Ok(())
    }
}

/// Branches with more intervals than this are shown with their short runs merged.
const MAX_LINES_PER_BRANCH: usize = 12;

/// The intervals for display: per branch, if there are many, every run of two or more
/// consecutive short intervals (≤ 2 points each, typical of windows where periodic,
/// quasi-periodic and chaotic points alternate) becomes one `mixed` line naming its labels.
/// The full list stays in [`RunSummary::intervals`] and, point by point, in the file.
fn compact(intervals: &[Interval]) -> Vec<Interval> {
    merge_short_runs(intervals, MAX_LINES_PER_BRANCH, mixed)
}

/// The grouping rule shared by the terminal summary and the HTML report: per branch with more
/// than `max_per_branch` intervals, each run of two or more consecutive intervals of at most
/// two points is replaced by `merged(run)`; shorter branches are kept as they are.
pub(crate) fn merge_short_runs(
    intervals: &[Interval],
    max_per_branch: usize,
    merged: impl Fn(&[Interval]) -> Interval,
) -> Vec<Interval> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < intervals.len() {
        let branch = &intervals[i].branch;
        let end = i + intervals[i..]
            .iter()
            .take_while(|iv| &iv.branch == branch)
            .count();
        let group = &intervals[i..end];
        if group.len() <= max_per_branch {
            out.extend_from_slice(group);
        } else {
            let mut j = 0;
            while j < group.len() {
                let run = group[j..].iter().take_while(|iv| iv.points <= 2).count();
                if run >= 2 {
                    out.push(merged(&group[j..j + run]));
                    j += run;
                } else {
                    out.push(group[j].clone());
                    j += 1;
                }
            }
        }
        i = end;
    }
    out
}

/// One `mixed` interval covering `run`, labelled with its labels by number of points.
fn mixed(run: &[Interval]) -> Interval {
    let mut counts: Vec<(String, usize)> = Vec::new();
    for iv in run {
        match counts.iter_mut().find(|(l, _)| *l == iv.label) {
            Some((_, n)) => *n += iv.points,
            None => counts.push((iv.label.clone(), iv.points)),
        }
    }
    counts.sort_by_key(|c| std::cmp::Reverse(c.1));
    let shown: Vec<String> = counts
        .iter()
        .take(3)
        .map(|(l, n)| format!("{l} {n}"))
        .collect();
    let more = if counts.len() > 3 { ", …" } else { "" };
    Interval {
        branch: run[0].branch.clone(),
        from: run[0].from,
        to: run[run.len() - 1].to,
        label: format!("mixed: {}{more}", shown.join(", ")),
        points: run.iter().map(|iv| iv.points).sum(),
    }
}

/// Short, exact-enough form of an axis value.
fn fmt_num(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0');
    let s = s
        .strip_suffix('.')
        .map_or_else(|| s.to_string(), |t| format!("{t}.0"));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iv(branch: &str, from: f64, to: f64, label: &str, points: usize) -> Interval {
        Interval {
            branch: branch.into(),
            from,
            to,
            label: label.into(),
            points,
        }
    }

    #[test]
    fn many_short_intervals_are_shown_as_one_mixed_line() {
        let mut v = vec![iv("up", 1.0, 1.9, "period-1", 10)];
        for k in 0..13 {
            let x = 2.0 + 0.1 * k as f64;
            let label = if k % 2 == 0 {
                "quasi-periodic"
            } else {
                "chaotic"
            };
            v.push(iv("up", x, x, label, 1));
        }
        v.push(iv("up", 3.3, 4.0, "period-1", 8));
        // A short branch is shown as it is.
        v.push(iv("down", 4.0, 3.0, "period-2", 5));
        v.push(iv("down", 2.9, 2.9, "chaotic", 1));
        let c = compact(&v);
        assert_eq!(c.len(), 5);
        assert_eq!(c[1].label, "mixed: quasi-periodic 7, chaotic 6");
        assert_eq!((c[1].from, c[1].points), (2.0, 13));
        assert!((c[1].to - 3.2).abs() < 1e-12);
        assert_eq!(c[2], v[14]);
        assert_eq!(&c[3..], &v[15..]);
        // Everything is still there.
        assert_eq!(
            c.iter().map(|i| i.points).sum::<usize>(),
            v.iter().map(|i| i.points).sum::<usize>()
        );
    }
}
