//! Checkpoints inside a chain: a chain's rows are written in segments, each a pair of part
//! files committed atomically, and the last segment's metadata holds the hand-over state.
//!
//! A chain `c` writes `parts/chain-CCCCCC-KKKKK.{poincare,regimes}.parquet` for its segments
//! `K = 0, 1, …`. A segment is closed every [`CheckpointEvery::points`] points or
//! [`CheckpointEvery::seconds`] seconds, whichever comes first (checked between points), and at
//! the chain's end. Its Poincaré file is committed first and its regimes file last, so a
//! segment counts only when its regimes file exists. The regimes file's key-value metadata
//! records where the chain goes on: the index of its next point, the state handed to it
//! (every `f64` by its bits, so a resumed chain continues from exactly the same state) and
//! whether the chain is done.
//!
//! A resumed run reads the segments in order, drops any that are incomplete or later than a
//! gap, and continues each chain from its last segment. The final merge re-batches a chain's
//! rows into fixed-size batches ([`Rebatch`]) before writing them, so where the segments were
//! cut (by point count or by the clock) never shows in the output files: a resumed run writes
//! the same bytes as an uninterrupted one.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Duration;

use arrow_array::RecordBatch;
use arrow_schema::SchemaRef;
use arrow_select::coalesce::BatchCoalescer;

use crate::error::SweepError;
use crate::output::OpenedFile;

/// When a chain writes a checkpoint: after this many points or this much time since the last
/// one, whichever comes first. A killed chain loses at most one interval of work (plus the
/// point in flight when a single point takes longer than the interval).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckpointEvery {
    /// Points per checkpoint (≥ 1).
    pub points: usize,
    /// Seconds per checkpoint (> 0).
    pub seconds: f64,
}

impl Default for CheckpointEvery {
    /// Every 100 points or 60 s. A checkpoint costs two small file commits (each synced to
    /// disk); at the paper sweep's 17 ms per point that is a write every 1.7 s per chain.
    fn default() -> Self {
        CheckpointEvery {
            points: 100,
            seconds: 60.0,
        }
    }
}

impl CheckpointEvery {
    /// Checked values: an error message names the option and its allowed range.
    pub fn new(points: usize, seconds: f64) -> Result<CheckpointEvery, String> {
        if points == 0 {
            return Err("checkpoint points: need at least 1 point per checkpoint".into());
        }
        if !(seconds.is_finite() && seconds > 0.0) {
            return Err(format!(
                "checkpoint seconds = {seconds}: need a finite number of seconds > 0"
            ));
        }
        Ok(CheckpointEvery { points, seconds })
    }

    /// Whether a chain that wrote `points` points in `elapsed` since its last checkpoint
    /// writes one now.
    pub(crate) fn due(&self, points: usize, elapsed: Duration) -> bool {
        points >= self.points || elapsed.as_secs_f64() >= self.seconds
    }
}

const NEXT: &str = "gearsweep.checkpoint.next";
const STATE: &str = "gearsweep.checkpoint.state";
const DONE: &str = "gearsweep.checkpoint.done";

/// The file of segment `k` of chain `c` for dataset `set` (`regimes` or `poincare`).
pub(crate) fn segment_path(parts: &Path, c: usize, k: usize, set: &str) -> PathBuf {
    parts.join(format!("chain-{c:06}-{k:05}.{set}.parquet"))
}

/// The chain and segment of a segment file's name, with its dataset.
fn parse_name(name: &str) -> Option<(usize, usize, &str)> {
    let rest = name.strip_prefix("chain-")?.strip_suffix(".parquet")?;
    let (ck, set) = rest.split_once('.')?;
    let (c, k) = ck.split_once('-')?;
    if c.len() != 6 || k.len() != 5 {
        return None;
    }
    Some((c.parse().ok()?, k.parse().ok()?, set))
}

/// One segment file: its segment index, dataset (`regimes` or `poincare`) and path.
pub(crate) type SegmentFile = (usize, String, PathBuf);

/// The segment files found in `parts`, by chain, in name order.
pub(crate) fn inventory(parts: &Path) -> Result<BTreeMap<usize, Vec<SegmentFile>>, SweepError> {
    let mut found: BTreeMap<usize, Vec<SegmentFile>> = BTreeMap::new();
    let entries = match fs::read_dir(parts) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(found),
        Err(e) => return Err(SweepError::io(parts, e)),
    };
    for e in entries {
        let e = e.map_err(|e| SweepError::io(parts, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some((c, k, set)) = parse_name(&name) {
            found
                .entry(c)
                .or_default()
                .push((k, set.to_string(), e.path()));
        }
    }
    for v in found.values_mut() {
        v.sort();
    }
    Ok(found)
}

/// Where a chain stands according to its segments.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct ChainState {
    /// Complete segments (`0..segments`).
    pub(crate) segments: usize,
    /// Index of the chain's next point.
    pub(crate) next: usize,
    /// The state handed to the next point (`None`: no usable state, or a fresh chain).
    pub(crate) carry: Option<Vec<f64>>,
    pub(crate) done: bool,
}

/// The state of a chain from its segment files (`files` from [`inventory`]), removing the
/// files that do not count: a segment without its regimes file (killed between its two
/// commits) and everything after it. A segment of another spec is an error.
pub(crate) fn resume_state(
    files: &[SegmentFile],
    fingerprint: &str,
) -> Result<ChainState, SweepError> {
    let mut state = ChainState::default();
    let complete = |k: usize| {
        files.iter().any(|(j, s, _)| *j == k && s == "regimes")
            && files.iter().any(|(j, s, _)| *j == k && s == "poincare")
    };
    while !state.done && complete(state.segments) {
        let k = state.segments;
        let path = &files
            .iter()
            .find(|(j, s, _)| *j == k && s == "regimes")
            .expect("complete")
            .2;
        let f = OpenedFile::open(path)?;
        crate::execute::check_fingerprint(&f, path, "chain checkpoint", fingerprint)?;
        let bad = |key: &'static str| SweepError::BadCheckpoint {
            path: path.clone(),
            key,
        };
        state.next = f
            .meta(NEXT)
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| bad(NEXT))?;
        state.carry = f
            .meta(STATE)
            .and_then(decode_state)
            .ok_or_else(|| bad(STATE))?;
        state.done = f.meta(DONE) == Some("true");
        state.segments += 1;
    }
    for (k, _, path) in files {
        if *k >= state.segments {
            fs::remove_file(path).map_err(|e| SweepError::io(path, e))?;
        }
    }
    Ok(state)
}

/// The key-value metadata of a checkpoint: the next point, the state handed to it, done.
pub(crate) fn checkpoint_metadata(
    next: usize,
    carry: Option<&[f64]>,
    done: bool,
) -> Vec<(String, String)> {
    vec![
        (NEXT.into(), next.to_string()),
        (STATE.into(), encode_state(carry)),
        (DONE.into(), done.to_string()),
    ]
}

/// `none`, or the values' bits in hexadecimal, comma-separated (exact, unlike decimal text).
fn encode_state(y: Option<&[f64]>) -> String {
    match y {
        None => "none".into(),
        Some(y) => y
            .iter()
            .map(|v| format!("{:016x}", v.to_bits()))
            .collect::<Vec<_>>()
            .join(","),
    }
}

/// The inverse of [`encode_state`]; `None` when the text is not one of its forms.
fn decode_state(s: &str) -> Option<Option<Vec<f64>>> {
    if s == "none" {
        return Some(None);
    }
    s.split(',')
        .map(|h| u64::from_str_radix(h, 16).ok().map(f64::from_bits))
        .collect::<Option<Vec<f64>>>()
        .map(Some)
}

/// Re-cuts a stream of batches into batches of exactly `rows` rows (the last one shorter), so
/// what is written does not depend on how the stream was cut: arrow's `BatchCoalescer`, with
/// its errors named.
pub(crate) struct Rebatch(BatchCoalescer);

impl Rebatch {
    pub(crate) fn new(schema: SchemaRef, rows: usize) -> Rebatch {
        Rebatch(BatchCoalescer::new(schema, rows.max(1)))
    }

    /// Take `b`; the full batches it completes.
    pub(crate) fn push(&mut self, b: RecordBatch) -> Result<Vec<RecordBatch>, SweepError> {
        self.0.push_batch(b).map_err(merge_error)?;
        Ok(std::iter::from_fn(|| self.0.next_completed_batch()).collect())
    }

    /// The rows still held, as one batch (`None` if there are none).
    pub(crate) fn finish(mut self) -> Result<Option<RecordBatch>, SweepError> {
        self.0.finish_buffered_batch().map_err(merge_error)?;
        Ok(self.0.next_completed_batch())
    }
}

fn merge_error(e: arrow_schema::ArrowError) -> SweepError {
    SweepError::Arrow {
        path: PathBuf::from("(merge)"),
        source: e,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_array::{Float64Array, UInt32Array};
    use arrow_schema::{DataType, Field, Schema};
    use std::sync::Arc;

    #[test]
    fn states_round_trip_bit_for_bit() {
        let y = [0.1, -0.0, f64::MIN_POSITIVE, 1e300, std::f64::consts::PI];
        let back = decode_state(&encode_state(Some(&y))).unwrap().unwrap();
        assert_eq!(
            y.map(f64::to_bits).to_vec(),
            back.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(decode_state(&encode_state(None)), Some(None));
        assert_eq!(decode_state("12,zz"), None);
    }

    #[test]
    fn names_parse_and_others_are_ignored() {
        let p = segment_path(Path::new("/x"), 12, 3, "regimes");
        let name = p.file_name().unwrap().to_str().unwrap();
        assert_eq!(parse_name(name), Some((12, 3, "regimes")));
        assert_eq!(parse_name("chain-000012.regimes.parquet"), None);
        assert_eq!(parse_name(".chain-000012-00003.regimes.parquet.tmp"), None);
        assert_eq!(parse_name("place-1-2.parquet"), None);
    }

    #[test]
    fn rebatching_is_independent_of_the_cuts() {
        let schema = Arc::new(Schema::new(vec![
            Field::new("i", DataType::UInt32, false),
            Field::new("x", DataType::Float64, false),
        ]));
        let batch = |lo: u32, hi: u32| {
            RecordBatch::try_new(
                schema.clone(),
                vec![
                    Arc::new(UInt32Array::from_iter_values(lo..hi)),
                    Arc::new(Float64Array::from_iter_values(
                        (lo..hi).map(|i| i as f64 * 0.5),
                    )),
                ],
            )
            .unwrap()
        };
        // The same 100 rows cut three ways (seeded pseudo-random cuts included).
        let mut cuts_sets = vec![vec![0, 100], vec![0, 1, 2, 50, 99, 100]];
        let mut s = 12345u64;
        let mut c = vec![0u32];
        while *c.last().unwrap() < 100 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            c.push((c.last().unwrap() + (s >> 60) as u32).min(100));
        }
        cuts_sets.push(c);
        let mut outs = Vec::new();
        for cuts in &cuts_sets {
            let mut r = Rebatch::new(schema.clone(), 16);
            let mut got = Vec::new();
            for w in cuts.windows(2) {
                got.extend(r.push(batch(w[0], w[1])).unwrap());
            }
            got.extend(r.finish().unwrap());
            let sizes: Vec<usize> = got.iter().map(RecordBatch::num_rows).collect();
            assert_eq!(sizes, [16, 16, 16, 16, 16, 16, 4], "{cuts:?}");
            outs.push(got);
        }
        assert_eq!(outs[0], outs[1]);
        assert_eq!(outs[0], outs[2]);
        let all = arrow_select::concat::concat_batches(&schema, &outs[0]).unwrap();
        assert_eq!(all, batch(0, 100));
    }

    #[test]
    fn bad_intervals_are_errors() {
        assert!(CheckpointEvery::new(0, 1.0).unwrap_err().contains("points"));
        assert!(CheckpointEvery::new(1, 0.0).unwrap_err().contains("> 0"));
        assert!(CheckpointEvery::new(1, f64::NAN).is_err());
        let e = CheckpointEvery::new(3, 10.0).unwrap();
        assert!(!e.due(2, Duration::from_secs(9)));
        assert!(e.due(3, Duration::ZERO));
        assert!(e.due(0, Duration::from_secs(10)));
    }
}
