#!/usr/bin/env bash
# Sweep throughput, measured side by side in one run: the paper sweep at N points (default
# 1001) with full classification, independent mode on 1 and 2 threads, and the continuation
# mode of sweeps/paper.toml (two chains: up and down). Prints wall times, points per second and
# the 2-thread / 1-thread ratio.
#
#   scripts/bench-sweep.sh [N] [REPEATS]
#
# With REPEATS > 1 (default 1) the 1- and 2-thread runs alternate REPEATS times and the best time
# of each is used: on a shared machine the best run is the one least disturbed by others. Every
# run must write the same regimes.parquet (the thread count must not change a number).
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-1001}
repeats=${2:-1}
cargo build --release -q
bin=target/release/gearsweep
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sed -e "s/linspace = \[1.5, 2.5, 201\]/linspace = [1.5, 2.5, $n]/" sweeps/paper.toml > "$work/cont.toml"
sed -e 's/^mode = "continuation"/mode = "independent"/' -e '/^directions/d' "$work/cont.toml" > "$work/indep.toml"
calc() { python3 -c "print($1)"; }
t() { local s e; s=$(date +%s.%N); "$@" > /dev/null; e=$(date +%s.%N); calc "$e - $s"; }
best() { python3 -c "import sys; print(min(float(x) for x in sys.argv[1:]))" "$@"; }
t1s=() t2s=() same=yes
for r in $(seq 1 "$repeats"); do
  rm -rf "$work/i1" "$work/i2"
  t1s+=("$(t "$bin" run "$work/indep.toml" --out "$work/i1" --threads 1 --quiet)")
  t2s+=("$(t "$bin" run "$work/indep.toml" --out "$work/i2" --threads 2 --quiet)")
  cmp -s "$work/i1/regimes.parquet" "$work/i2/regimes.parquet" || same=NO
  if [ "$r" -gt 1 ]; then cmp -s "$work/i1/regimes.parquet" "$work/first.parquet" || same=NO; fi
  cp "$work/i1/regimes.parquet" "$work/first.parquet"
  echo "run $r: 1 thread ${t1s[-1]} s, 2 threads ${t2s[-1]} s" >&2
done
t1=$(best "${t1s[@]}")
t2=$(best "${t2s[@]}")
tc=$(t "$bin" run "$work/cont.toml" --out "$work/c2" --threads 2 --quiet)
printf 'points: %d (independent), %d rows (continuation, up and down); best of %d\n' "$n" $((2 * n)) "$repeats"
printf 'independent, 1 thread : %6.1f s  %6.1f points/s\n' "$t1" "$(calc "$n / $t1")"
printf 'independent, 2 threads: %6.1f s  %6.1f points/s  (%.2fx of 1 thread; identical files: %s)\n' \
  "$t2" "$(calc "$n / $t2")" "$(calc "$t1 / $t2")" "$same"
printf 'continuation, 2 threads: %5.1f s  %6.1f rows/s\n' "$tc" "$(calc "2 * $n / $tc")"
