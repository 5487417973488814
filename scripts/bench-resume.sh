#!/usr/bin/env bash
# How much work a killed continuation loses: a one-chain continuation (SPEC with
# `directions = "up"`) is run clean, then killed with SIGKILL at each of the fractions KILL of
# the clean run's time and resumed with --resume, for two checkpoint intervals. Lost work is the killed run's time plus
# the resumed run's time minus the clean run's time (so it includes the restart's own cost:
# process start, reading the checkpoints, the merge and the pictures); the same in points is that
# time at the clean run's rate. The resumed files are compared with the clean run's (cmp).
#
# Usage: scripts/bench-resume.sh [SPEC] [THREADS] [KILL...]
#   SPEC defaults to sweeps/backlash.toml, THREADS to 1, KILL to "0.3 0.7".
set -euo pipefail
cd "$(dirname "$0")/.."
spec=${1:-sweeps/backlash.toml}
threads=${2:-1}
shift $(( $# > 2 ? 2 : $# )) || true
kills=${*:-0.3 0.7}
cargo build --release -q
bin=$PWD/target/release/gearsweep
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
one=$tmp/one-chain.toml
# One direction only: one chain, so the kill always lands inside it.
awk '{print} /^mode = "continuation"$/ {print "directions = \"up\""}' "$spec" > "$one"
grep -q '^directions = "up"' "$one" || { echo "$spec: no 'mode = \"continuation\"' line" >&2; exit 1; }
now() { date +%s.%N; }
points=$("$bin" validate "$one" | sed -n 's/.*(\([0-9]*\) values).*/\1/p')
printf '%s, one chain of %s points, %s thread(s)\n' "$spec" "$points" "$threads"
printf '%-12s %-8s %-10s %-12s %-10s %-12s %s\n' checkpoint kill clean_s kept_points lost_s lost_points same_bytes
for every in 100 10; do
  t0=$(now)
  "$bin" run "$one" --out "$tmp/clean" --threads "$threads" --quiet --checkpoint-points "$every" > /dev/null
  t_clean=$(echo "$(now) - $t0" | bc -l)
  for k in $kills; do
    rm -rf "$tmp/cut"
    t0=$(now)
    "$bin" run "$one" --out "$tmp/cut" --threads "$threads" --quiet --checkpoint-points "$every" > /dev/null &
    pid=$!
    sleep "$(echo "$k * $t_clean" | bc -l)"
    kill -9 "$pid" 2> /dev/null || true
    wait "$pid" 2> /dev/null || true
    t_kill=$(echo "$(now) - $t0" | bc -l)
    t0=$(now)
    summary=$("$bin" run "$one" --out "$tmp/cut" --threads "$threads" --quiet --checkpoint-points "$every" --resume)
    t_resume=$(echo "$(now) - $t0" | bc -l)
    kept=$(echo "$summary" | sed -n 's/.*; \([0-9]*\) points of unfinished chains resumed.*/\1/p')
    same=yes
    for f in regimes.parquet poincare.parquet; do
      cmp -s "$tmp/clean/$f" "$tmp/cut/$f" || same=no
    done
    lost=$(echo "$t_kill + $t_resume - $t_clean" | bc -l)
    lost_points=$(echo "$lost * $points / $t_clean" | bc -l)
    printf '%-12s %-8s %-10.1f %-12s %-10.1f %-12.1f %s\n' "$every" "$k" "$t_clean" "${kept:-0}" \
      "$lost" "$lost_points" "$same"
  done
  rm -rf "$tmp/clean"
done
