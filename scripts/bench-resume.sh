#!/usr/bin/env bash
# How much work a killed continuation loses: a one-chain continuation (SPEC with
# `directions = "up"`) is run clean, then killed with SIGKILL at each of the fractions KILL of
# the clean run's time and resumed with --resume, for two checkpoint intervals. The killed run
# logs its progress (a line per 5 % of the points written), so the points it had written when
# killed are known to within one such step; the resumed run's summary says how many points it
# kept from the checkpoints. Lost = written − kept (at most one checkpoint interval by
# construction), given as the range the progress step allows. The resumed files are compared
# with the clean run's (cmp).
#
# Usage: scripts/bench-resume.sh [SPEC] [THREADS] [KILL...]
#   SPEC defaults to sweeps/wide.toml, THREADS to 1, KILL to "0.3 0.7".
set -euo pipefail
cd "$(dirname "$0")/.."
spec=${1:-sweeps/wide.toml}
threads=${2:-1}
shift $(( $# > 2 ? 2 : $# )) || true
kills=${*:-0.3 0.7}
cargo build --release -q
bin=$PWD/target/release/gearsweep
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
one=$tmp/one-chain.toml
# One direction only: one chain, so the kill always lands inside it.
awk '/^directions = / {next} {print} /^mode = "continuation"$/ {print "directions = \"up\""}' "$spec" > "$one"
grep -q '^directions = "up"' "$one" || { echo "$spec: no 'mode = \"continuation\"' line" >&2; exit 1; }
now() { date +%s.%N; }
points=$("$bin" validate "$one" | sed -n 's/.*(\([0-9]*\) values).*/\1/p')
step=$(( (points + 19) / 20 ))
printf '%s, one chain of %s points, %s thread(s); progress lines every %s points\n' "$spec" "$points" "$threads" "$step"
printf '%-11s %-6s %-9s %-15s %-12s %-14s %s\n' checkpoint kill clean_s written_at_kill kept_points lost_points same_bytes
for every in 100 10; do
  t0=$(now)
  "$bin" run "$one" --out "$tmp/clean" --threads "$threads" --quiet --checkpoint-points "$every" > /dev/null
  t_clean=$(echo "$(now) - $t0" | bc -l)
  for k in $kills; do
    rm -rf "$tmp/cut"
    "$bin" run "$one" --out "$tmp/cut" --threads "$threads" --checkpoint-points "$every" > /dev/null 2> "$tmp/log" &
    pid=$!
    sleep "$(echo "$k * $t_clean" | bc -l)"
    kill -9 "$pid" 2> /dev/null || true
    wait "$pid" 2> /dev/null || true
    written=$(sed -n 's/^gearsweep: \([0-9]*\)\/[0-9]* points.*/\1/p' "$tmp/log" | tail -1)
    written=${written:-0}
    summary=$("$bin" run "$one" --out "$tmp/cut" --threads "$threads" --quiet --checkpoint-points "$every" --resume)
    kept=$(echo "$summary" | sed -n 's/.*; \([0-9]*\) points of unfinished chains resumed.*/\1/p')
    kept=${kept:-0}
    same=yes
    for f in regimes.parquet poincare.parquet; do
      cmp -s "$tmp/clean/$f" "$tmp/cut/$f" || same=no
    done
    lo=$(( written - kept )); [ "$lo" -lt 0 ] && lo=0
    hi=$(( written + step - 1 - kept ))
    printf '%-11s %-6s %-9.1f %-15s %-12s %-14s %s\n' "$every" "$k" "$t_clean" "≥ $written" "$kept" "$lo–$hi" "$same"
  done
  rm -rf "$tmp/clean"
done
