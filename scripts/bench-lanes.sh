#!/usr/bin/env bash
# The batched analysis (`gearsweep run --lanes on`) against the point-by-point one
# (`--lanes off`), side by side in one run: the paper sweep at N points (default 1001),
# independent mode, full classification, on all cores, alternating REPEATS times (default 2),
# best time of each. All must write the same regimes.parquet and poincare.parquet, byte for
# byte. With BASE (another build of gearsweep, e.g. the previous commit's), its batched path
# (`run --lanes`) is timed in the same rounds too; whether its files equal this build's is
# reported separately (a build whose arithmetic changed writes other numbers).
#
#   scripts/bench-lanes.sh [N] [REPEATS] [BASE]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-1001}
repeats=${2:-2}
base=${3:-}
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
ts=() tl=() tb=() same=yes same_base=yes
for r in $(seq 1 "$repeats"); do
  rm -rf "$work/s" "$work/l" "$work/b"
  ts+=("$(t "$bin" run "$work/indep.toml" --out "$work/s" --quiet --lanes off)")
  tl+=("$(t "$bin" run "$work/indep.toml" --out "$work/l" --quiet --lanes on)")
  for f in regimes.parquet poincare.parquet; do
    cmp -s "$work/s/$f" "$work/l/$f" || same=NO
  done
  if [ -n "$base" ]; then
    tb+=("$(t "$base" run "$work/indep.toml" --out "$work/b" --quiet --lanes)")
    for f in regimes.parquet poincare.parquet; do
      cmp -s "$work/s/$f" "$work/b/$f" || same_base=no
    done
  fi
  echo "run $r: off ${ts[-1]} s, on ${tl[-1]} s${base:+, base --lanes ${tb[-1]} s}" >&2
done
b_s=$(best "${ts[@]}")
b_l=$(best "${tl[@]}")
printf 'points: %d (independent), best of %d, all cores; identical files: %s\n' \
  "$n" "$repeats" "$same"
printf -- '--lanes off : %6.1f s  %6.1f points/s\n' "$b_s" "$(calc "$n / $b_s")"
printf -- '--lanes on  : %6.1f s  %6.1f points/s  (%.2fx)\n' \
  "$b_l" "$(calc "$n / $b_l")" "$(calc "$b_s / $b_l")"
if [ -n "$base" ]; then
  b_b=$(best "${tb[@]}")
  printf -- 'base --lanes: %6.1f s  %6.1f points/s  (%.2fx); its files the same: %s\n' \
    "$b_b" "$(calc "$n / $b_b")" "$(calc "$b_s / $b_b")" "$same_base"
fi
