#!/usr/bin/env bash
# The batched analysis (`gearsweep run --lanes`) against the default, side by side in one run:
# the paper sweep at N points (default 1001), independent mode, full classification, on all
# cores, the two alternating REPEATS times (default 2), best time of each. Both must write the
# same regimes.parquet and poincare.parquet, byte for byte.
#
#   scripts/bench-lanes.sh [N] [REPEATS]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-1001}
repeats=${2:-2}
cargo build --release -q
bin=target/release/gearsweep
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sed -e "s/linspace = \[1.5, 2.5, 201\]/linspace = [1.5, 2.5, $n]/" \
    -e 's/^mode = "continuation"/mode = "independent"/' -e '/^directions/d' \
    sweeps/paper.toml > "$work/indep.toml"
calc() { python3 -c "print($1)"; }
t() { local s e; s=$(date +%s.%N); "$@" > /dev/null; e=$(date +%s.%N); calc "$e - $s"; }
best() { python3 -c "import sys; print(min(float(x) for x in sys.argv[1:]))" "$@"; }
ts=() tl=() same=yes
for r in $(seq 1 "$repeats"); do
  rm -rf "$work/s" "$work/l"
  ts+=("$(t "$bin" run "$work/indep.toml" --out "$work/s" --quiet)")
  tl+=("$(t "$bin" run "$work/indep.toml" --out "$work/l" --quiet --lanes)")
  for f in regimes.parquet poincare.parquet; do
    cmp -s "$work/s/$f" "$work/l/$f" || same=NO
  done
  echo "run $r: default ${ts[-1]} s, --lanes ${tl[-1]} s" >&2
done
b_s=$(best "${ts[@]}")
b_l=$(best "${tl[@]}")
printf 'points: %d (independent), best of %d, all cores\n' "$n" "$repeats"
printf -- 'default : %6.1f s  %6.1f points/s\n' "$b_s" "$(calc "$n / $b_s")"
printf -- '--lanes : %6.1f s  %6.1f points/s  (%.2fx; identical files: %s)\n' \
  "$b_l" "$(calc "$n / $b_l")" "$(calc "$b_s / $b_l")" "$same"
