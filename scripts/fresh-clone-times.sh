#!/usr/bin/env bash
# The newcomer's first hour, timed: a fresh clone of this repository (HEAD of the current
# checkout), the cargo registry warmed first (`cargo fetch`, not timed), then the README's two
# commands one after the other, each timed to its end:
#   1. cargo run --release -- run          (build, then the embedded paper sweep)
#   2. cargo test --release --workspace    (build the tests, then run them)
# The first build also writes cargo's --timings profile (target/cargo-timings/), which says
# which crates the time went to. Nothing else should run on the machine meanwhile.
#
#   scripts/fresh-clone-times.sh [DIR]     # DIR: where to clone (default: a new temp folder)
set -euo pipefail
src=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel)
dir=${1:-$(mktemp -d /tmp/gearsweep-fresh.XXXXXX)}
rm -rf "$dir"
git clone -q "$src" "$dir"
cd "$dir"
echo "fresh clone of $(git rev-parse --short HEAD) in $dir; $(nproc) cores; load $(cut -d' ' -f1-3 /proc/loadavg)"
cargo fetch -q

now() { date +%s.%N; }
t0=$(now)
cargo build --release --timings -q
t1=$(now)
cargo run --release -q -- run --quiet > run.log
t2=$(now)
cargo test --release --workspace --no-run -q 2> test-build.log
t3=$(now)
cargo test --release --workspace > test.log 2>&1 || { tail -30 test.log; echo "the tests failed"; exit 1; }
t4=$(now)

passed=$(grep -E '^test result:' test.log | awk '{s += $4} END {print s}')
awk -v a="$t0" -v b="$t1" -v c="$t2" -v d="$t3" -v e="$t4" -v n="$passed" 'BEGIN {
  printf "1. cargo run --release -- run       %6.0f s  (build %.0f s, sweep %.0f s)\n", c - a, b - a, c - b
  printf "2. cargo test --release --workspace %6.0f s  (build %.0f s, %d tests run in %.0f s)\n", e - c, d - c, n, e - d
}'
echo "timings profile: $(ls "$dir"/target/cargo-timings/cargo-timing-*.html | head -1)"
