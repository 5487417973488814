#!/usr/bin/env bash
# Basin images: starts per second with early termination in SIMD lanes (`--lanes on`, the
# default where the CPU has AVX2 + FMA) and one start at a time (`--lanes off`), alternating
# REPEATS times (default 2), best time of each, and once with every start analysed in full
# (`--max-periods 1`: the labeller gives up at once); the paper pair at ω_h = 1.85 over
# x_n × v_n on an N × N grid (default 40), on all cores. Lanes on and off must write the same
# bytes. The full analysis finds the same attractors; the share of starts whose attractor
# differs is printed (early termination is a finite-time judgement: a chaotic transient longer
# than `cloud_after` is placed on the chaos).
#
#   scripts/bench-basins.sh [N] [REPEATS]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-40}
repeats=${2:-2}
cargo build --release -q
bin=target/release/gearsweep
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
args=(basins --omega 1.85 --grid "x_n=-1:1.5:$n" --grid "v_n=-1:1:$n" --quiet)
t() { local s e; s=$(date +%s.%N); "$@" > /dev/null; e=$(date +%s.%N); python3 -c "print($e - $s)"; }
best() { python3 -c "import sys; print(min(float(x) for x in sys.argv[1:]))" "$@"; }
te=() to=()
for r in $(seq 1 "$repeats"); do
  rm -rf "$work/e" "$work/o"
  te+=("$(t "$bin" "${args[@]}" --out "$work/e" --lanes on)")
  to+=("$(t "$bin" "${args[@]}" --out "$work/o" --lanes off)")
done
for f in attractors.parquet starts.parquet basins.png; do
  cmp -s "$work/e/$f" "$work/o/$f" || { echo "lanes on and off differ in $f"; exit 1; }
done
f=$(t "$bin" "${args[@]}" --out "$work/f" --max-periods 1 --lanes off)
e=$(best "${te[@]}")
o=$(best "${to[@]}")
python3 - "$work" "$n" "$e" "$f" "$o" <<'PY'
import sys
import pyarrow.parquet as pq
work, n, e, f, o = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
starts = n * n
print(f"{starts} starts: early termination in lanes {e:.1f} s ({starts / e:.0f} starts/s), "
      f"one at a time {o:.1f} s ({starts / o:.0f} starts/s): lanes {o / e:.2f}x, same bytes")
print(f"full analysis of every start {f:.1f} s ({starts / f:.0f} starts/s): "
      f"early termination {f / o:.2f}x (both one at a time)")
def kinds(d):
    t = pq.read_table(f"{work}/{d}/attractors.parquet").to_pandas()
    return t, [(r.regime, r.period if r.regime == "periodic" else None, r.contact_label)
               for r in t.itertuples()]
te, ke = kinds("e")
tf, kf = kinds("f")
print("attractors (early):", [(k, round(fr, 4)) for k, fr in zip(ke, te.fraction)])
print("attractors (full): ", [(k, round(fr, 4)) for k, fr in zip(kf, tf.fraction)])
se = pq.read_table(f"{work}/e/starts.parquet").to_pandas()
sf = pq.read_table(f"{work}/f/starts.parquet").to_pandas()
# Compare by kind: ids are in order of discovery, which the two runs share only in part.
ae = [ke[a] for a in se.attractor]
af = [kf[a] for a in sf.attractor]
diff = sum(x != y for x, y in zip(ae, af))
print(f"starts whose attractor differs: {diff} of {starts} ({100 * diff / starts:.1f} %)")
PY
