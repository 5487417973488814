#!/usr/bin/env bash
# Where the SIMD lanes pay in a continuation: 2-D continuations of the paper preset (ω_h over
# [1.5, 2.5] × b, both directions) with C = 2 … 64 chains and the same number of rows (about
# 640), each run with `--lanes off` (pipelined chains, point by point) and `--lanes on`
# (several points of each chain in flight in the batches), on THREADS threads (default 2),
# alternating, REPS times (default 2), best time of each. With BASE (another build), its
# `--lanes on` is timed in the same rounds (e.g. a build whose batches held one point per
# chain). Every run of a configuration must write the same regimes.parquet and
# poincare.parquet, byte for byte (BASE's files are compared too: a build whose arithmetic
# differs would say so).
#
#   scripts/bench-continuation-lanes.sh [REPS] [THREADS] [BASE]
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-2}; threads=${2:-2}; base=${3:-}
cargo build --release -q
bin=target/release/gearsweep
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
t() { local s e; s=$(date +%s.%N); "$@" > /dev/null; e=$(date +%s.%N); python3 -c "print($e - $s)"; }
best() { python3 -c "import sys; print(min(float(x) for x in sys.argv[1:]))" "$@"; }
printf '%7s %6s %10s %10s %10s %8s %s\n' chains rows "off (s)" "on (s)" "base (s)" "off/on" same
for c in 2 4 8 16 32 64; do
  n=$((640 / c)); nb=$((c / 2))
  if [ "$nb" -gt 1 ]; then
    b_axis="[[axis]]
name = \"b\"
linspace = [0.2, 0.4, $nb]"
  else
    b_axis=""
  fi
  cat > "$work/c$c.toml" <<SPEC
[[axis]]
name = "omega_h"
linspace = [1.5, 2.5, $n]
$b_axis
[run]
mode = "continuation"
directions = "both"
SPEC
  off=() on=() bs=() same=yes
  for r in $(seq 1 "$reps"); do
    rm -rf "$work/off" "$work/on" "$work/base"
    off+=("$(t "$bin" run "$work/c$c.toml" --out "$work/off" --quiet --lanes off --threads "$threads")")
    on+=("$(t "$bin" run "$work/c$c.toml" --out "$work/on" --quiet --lanes on --threads "$threads")")
    for f in regimes.parquet poincare.parquet; do
      cmp -s "$work/off/$f" "$work/on/$f" || same=NO
    done
    if [ -n "$base" ]; then
      bs+=("$(t "$base" run "$work/c$c.toml" --out "$work/base" --quiet --lanes on --threads "$threads")")
      for f in regimes.parquet poincare.parquet; do
        cmp -s "$work/off/$f" "$work/base/$f" || same="$same (base differs)"
      done
    fi
  done
  to=$(best "${off[@]}"); tn=$(best "${on[@]}"); tb=-
  [ -n "$base" ] && tb=$(python3 -c "print(f'{$(best "${bs[@]}"):.2f}')")
  printf '%7d %6d %10.2f %10.2f %10s %8.2f %s\n' "$c" "$((n * c))" "$to" "$tn" "$tb" \
    "$(python3 -c "print($to / $tn)")" "$same"
done
