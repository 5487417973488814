//! End to end through the sweep engine's public API, as the `gearsweep run` and `merge`
//! commands use it: the shipped smoke spec from its file, its summary, and a 4-way sharded run
//! of it (two of the shards are empty: the spec has only two chains) merged back.

use std::fs;
use std::path::{Path, PathBuf};

use gearsweep_sweep::arrow::record_batch::RecordBatch;
use gearsweep_sweep::execute::shard_path;
use gearsweep_sweep::output::{read_metadata, OpenedFile};
use gearsweep_sweep::{merge, run, RunOptions, SpecSource, SweepError};

fn smoke() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/smoke.toml")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearsweep-e2e-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

fn read_all(path: &Path) -> RecordBatch {
    OpenedFile::open(path)
        .and_then(OpenedFile::read_all)
        .expect("readable")
}

#[test]
fn smoke_spec_runs_from_its_file_and_summarises() {
    let out = tmp("smoke");
    let opts = RunOptions {
        out: Some(out.clone()),
        ..Default::default()
    };
    let s = run(&SpecSource::Path(smoke()), &opts).expect("runs");
    // 3 points, up and down.
    assert_eq!(s.regime_rows, 6);
    assert_eq!(read_all(&out.join("regimes.parquet")).num_rows(), 6);
    assert_eq!(
        read_all(&out.join("poincare.parquet")).num_rows() as u64,
        s.poincare_rows
    );
    let text = s.to_string();
    assert!(text.contains("omega_h intervals"), "{text}");
    assert!(text.contains("(up") && text.contains("(down"), "{text}");
    assert!(text.contains("1.5–"), "{text}");
    // The file says how it was made: the spec, verbatim.
    let meta = read_metadata(&out.join("regimes.parquet")).unwrap();
    let spec = meta
        .iter()
        .find(|(k, _)| k == "gearsweep.spec")
        .map(|(_, v)| v.clone());
    assert_eq!(spec, Some(fs::read_to_string(smoke()).unwrap()));
    assert!(!out.join("parts").exists());
    let _ = fs::remove_dir_all(&out);
}

#[test]
fn four_shards_of_two_chains_merge_to_the_whole() {
    let (whole, sharded) = (tmp("whole"), tmp("sharded"));
    let spec = SpecSource::Path(smoke());
    run(
        &spec,
        &RunOptions {
            out: Some(whole.clone()),
            ..Default::default()
        },
    )
    .expect("whole");
    let shard = |k| RunOptions {
        out: Some(sharded.clone()),
        shard: Some((k, 4)),
        ..Default::default()
    };
    let mut empty = 0;
    for k in [1, 2, 4] {
        let s = run(&spec, &shard(k)).expect("shard");
        // More shards than chains is said, and whether this shard got nothing.
        let text = s.to_string();
        assert!(
            text.contains("note: 4 shards for 2 chains: 2 of the shards get no chain"),
            "{text}"
        );
        let said = text.contains(&format!("shard {k} among them: its files are empty"));
        assert_eq!(said, s.chains == 0, "{text}");
        empty += said as usize;
    }
    match merge(&sharded) {
        Err(SweepError::MissingShards { missing, .. }) => assert_eq!(missing, vec![3]),
        other => panic!("expected shard 3 missing, got {other:?}"),
    }
    let s3 = run(&spec, &shard(3)).expect("shard 3");
    empty += (s3.chains == 0) as usize;
    assert_eq!(empty, 2, "two of the four shards are empty");
    assert!(shard_path(&sharded, "regimes", 3, 4).exists());
    let s = merge(&sharded).expect("merge");
    assert_eq!(s.regime_rows, 6);
    for f in ["regimes.parquet", "poincare.parquet"] {
        let (a, b) = (read_all(&whole.join(f)), read_all(&sharded.join(f)));
        assert_eq!(a.columns(), b.columns(), "{f}");
    }
    let _ = (fs::remove_dir_all(&whole), fs::remove_dir_all(&sharded));
}
