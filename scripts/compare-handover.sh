#!/usr/bin/env bash
# The two hand-over rules compared point by point on the shipped specs: each spec run as it is
# (`[analysis] handover = "final"`, the default) and with `handover = "transient"`, then
# scripts/compare_runs.py on the pair (label changes, each marked "same set" or "other set").
# The figures of README, "The hand-over rule", come from this script.
#
#   scripts/compare-handover.sh [BINARY] [OUT_DIR]
#
# Needs python3 with pyarrow. The 2-D map (4,141 points) is left out to keep the run to minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release/gearsweep}; out=${2:-/tmp/gearsweep-handover}
rm -rf "$out"; mkdir -p "$out"
for s in paper backlash wide physical-automotive spur-rpm orbits-paper basins-paper multistart stiff smoke; do
  spec=sweeps/$s.toml
  if grep -q '^\[analysis\]$' "$spec"; then
    sed 's/^\[analysis\]$/[analysis]\nhandover = "transient"/' "$spec" > "$out/$s-transient.toml"
  else
    { cat "$spec"; printf '\n[analysis]\nhandover = "transient"\n'; } > "$out/$s-transient.toml"
  fi
  grep -q '^handover = "transient"$' "$out/$s-transient.toml"
  "$bin" run "$spec" --quiet --out "$out/final/$s" > /dev/null
  "$bin" run "$out/$s-transient.toml" --quiet --out "$out/transient/$s" > /dev/null
  echo "== $s"
  python3 scripts/compare_runs.py "$out/final/$s" "$out/transient/$s"
done
