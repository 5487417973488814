//! Errors of the sweep engine: a bad spec ([`SpecError`], with file, line and field), and
//! everything that can stop a run ([`SweepError`]).

use std::fmt;
use std::path::{Path, PathBuf};

/// A spec that cannot be run, located as precisely as the TOML allows.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecError {
    /// The spec's name: its path, or `<embedded paper.toml>`.
    pub file: String,
    /// 1-based line of the offending value, when known.
    pub line: Option<usize>,
    /// The field, as a dotted path (`axis[0].linspace`, `integrator.rtol`, `model.set.b`).
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: {}: {}", self.file, l, self.field, self.message),
            None => write!(f, "{}: {}: {}", self.file, self.field, self.message),
        }
    }
}

impl std::error::Error for SpecError {}

/// Why a run, a validation or a merge stopped.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error(transparent)]
    Spec(#[from] SpecError),

    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("{}: parquet: {source}", path.display())]
    Parquet {
        path: PathBuf,
        #[source]
        source: parquet::errors::ParquetError,
    },

    #[error("{}: arrow: {source}", path.display())]
    Arrow {
        path: PathBuf,
        #[source]
        source: crate::arrow::error::ArrowError,
    },

    #[error("encoding rows: {0}")]
    Encode(#[from] crate::arrow::error::ArrowError),

    #[error("thread pool: {0}")]
    ThreadPool(#[from] rayon::ThreadPoolBuildError),

    #[error("bad option: {0}")]
    Option(String),

    #[error(
        "interrupted after {done} of {total} {unit}; finished {unit} are kept in {}: \
         run again with --resume to finish",
        dir.display()
    )]
    Interrupted {
        done: usize,
        total: usize,
        /// What was counted: `chains` (a sweep), `points` (its basin survey) or `chunks of
        /// starts` (a basin image).
        unit: &'static str,
        dir: PathBuf,
    },

    #[error(
        "{}: {what} was made by a different spec or engine version (fingerprint {found}, \
         expected {expected}); remove it or run without --resume",
        path.display()
    )]
    Mismatch {
        path: PathBuf,
        what: &'static str,
        found: String,
        expected: String,
    },

    #[error("{}: incomplete shard set of {n}: missing {}", dir.display(), list(missing))]
    MissingShards {
        dir: PathBuf,
        n: usize,
        missing: Vec<usize>,
    },

    #[error("{}: {message}", dir.display())]
    BadShards { dir: PathBuf, message: String },

    #[error(
        "{}: unreadable chain checkpoint (metadata key {key}); remove the file to redo the \
         chain from its previous checkpoint",
        path.display()
    )]
    BadCheckpoint { path: PathBuf, key: &'static str },
}

fn list(v: &[usize]) -> String {
    v.iter()
        .map(|k| k.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

impl SweepError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> SweepError {
        SweepError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
    pub(crate) fn parquet(path: &Path, source: parquet::errors::ParquetError) -> SweepError {
        SweepError::Parquet {
            path: path.to_path_buf(),
            source,
        }
    }
}
