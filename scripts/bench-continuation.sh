#!/usr/bin/env bash
# Continuation sweeps on every core, measured side by side: the embedded paper sweep (two
# chains) and its one-direction form (`directions = "up"`, one chain), each on 1 and 2 threads,
# with two builds run alternately (so both see the same machine load), REPS times each; the
# median wall time of each, and the new build's work and critical path (from its summary).
# The same bytes are checked (cmp) between every run of a configuration. Last, the hand-over
# rule: `handover = "final"` (the default) against `"transient"`, new build only.
#
#   scripts/bench-continuation.sh OLD_BINARY NEW_BINARY [REPS]
#
# Build the old binary from a worktree: git worktree add /tmp/old REV && (cd /tmp/old &&
# CARGO_TARGET_DIR=/tmp/old-target cargo build --release).
set -euo pipefail
old=$1; new=$2; reps=${3:-3}
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sed 's/^directions = "both"$/directions = "up"/' sweeps/paper.toml > "$tmp/up.toml"
grep -q '^directions = "up"' "$tmp/up.toml"
now() { date +%s.%N; }
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
# timed_run NAME REF CMD...: run the sweep CMD into $tmp/NAME, append its wall time to
# $tmp/NAME.t, and compare its files with REF, the first such run (kept there): a build's bytes
# must not change with the thread count (two builds' numbers may differ, so each has its own).
timed_run() {
  local name=$1 ref=$2 t0
  shift 2
  t0=$(now)
  "$@" --quiet --out "$tmp/$name" > "$tmp/$name.summary"
  echo "$(now) - $t0" | bc -l >> "$tmp/$name.t"
  if [ -f "$ref/regimes.parquet" ]; then
    for f in regimes poincare; do
      cmp -s "$ref/$f.parquet" "$tmp/$name/$f.parquet" || echo "  $name, $(basename "$ref"): $f differ"
    done
  else
    cp -r "$tmp/$name" "$ref"
  fi
}
for spec in paper up; do
  args=(); [ "$spec" = up ] && args=("$tmp/up.toml")
  for threads in 1 2; do
    : > "$tmp/old.t"; : > "$tmp/new.t"
    for r in $(seq "$reps"); do
      for tag in old new; do
        bin=$old; [ "$tag" = new ] && bin=$new
        timed_run "$tag" "$tmp/ref-$spec-$tag" "$bin" run "${args[@]}" --threads "$threads"
      done
    done
    to=$(median < "$tmp/old.t"); tn=$(median < "$tmp/new.t")
    printf '%-6s %s thread(s): old %.2f s, new %.2f s, old/new %.2f; new %s\n' "$spec" "$threads" \
      "$to" "$tn" "$(echo "$to / $tn" | bc -l)" "$(grep '^work' "$tmp/new.summary" || echo '(no work line)')"
  done
done

# Rows per second of the continuation against points per second of the same ω_h values as an
# independent sweep (lanes as `auto` chooses), new build, 2 threads, alternating.
sed -e 's/^mode = "continuation"$/mode = "independent"/' -e '/^directions = /d' sweeps/paper.toml > "$tmp/independent.toml"
: > "$tmp/cont.t"; : > "$tmp/ind.t"
for r in $(seq "$reps"); do
  t0=$(now); "$new" run --threads 2 --quiet --out "$tmp/c" > /dev/null; echo "$(now) - $t0" | bc -l >> "$tmp/cont.t"
  t0=$(now); "$new" run "$tmp/independent.toml" --threads 2 --quiet --out "$tmp/i" > "$tmp/i.summary"; echo "$(now) - $t0" | bc -l >> "$tmp/ind.t"
done
rows_c=$(python3 -c "import pyarrow.parquet as pq; print(pq.read_metadata('$tmp/c/regimes.parquet').num_rows)")
rows_i=$(python3 -c "import pyarrow.parquet as pq; print(pq.read_metadata('$tmp/i/regimes.parquet').num_rows)")
tc=$(median < "$tmp/cont.t"); ti=$(median < "$tmp/ind.t")
printf 'rates, 2 threads: continuation %s rows in %.2f s (%.1f rows/s), independent %s points in %.2f s (%.1f points/s%s), ratio %.2f\n' \
  "$rows_c" "$tc" "$(echo "$rows_c / $tc" | bc -l)" "$rows_i" "$ti" "$(echo "$rows_i / $ti" | bc -l)" \
  "$(grep -q 'SIMD-lane' "$tmp/i.summary" && echo ', in SIMD-lane batches')" \
  "$(echo "($rows_c / $tc) / ($rows_i / $ti)" | bc -l)"

# The hand-over rule (`[analysis] handover`), new build only, alternating: the default `final`
# (MODEL.md: the end of the predecessor's record) against `transient` (the end of its
# transient, handed over before the record), for both specs on 1 and 2 threads, and the
# continuation's rows per second under `transient` against the independent sweep above.
for spec in paper up; do
  base=sweeps/paper.toml; [ "$spec" = up ] && base="$tmp/up.toml"
  sed 's/^\[analysis\]$/[analysis]\nhandover = "transient"/' "$base" > "$tmp/$spec-transient.toml"
  grep -q '^handover = "transient"' "$tmp/$spec-transient.toml"
  for threads in 1 2; do
    : > "$tmp/final.t"; : > "$tmp/transient.t"
    for r in $(seq "$reps"); do
      for rule in final transient; do
        spec_file=$base; [ "$rule" = transient ] && spec_file="$tmp/$spec-transient.toml"
        timed_run "$rule" "$tmp/ref-$spec-$rule" "$new" run "$spec_file" --threads "$threads"
      done
    done
    tf=$(median < "$tmp/final.t"); tt=$(median < "$tmp/transient.t")
    echo "$tt" > "$tmp/$spec-$threads.transient"
    printf '%-6s %s thread(s): handover final %.2f s, transient %.2f s, final/transient %.2f; transient %s\n' \
      "$spec" "$threads" "$tf" "$tt" "$(echo "$tf / $tt" | bc -l)" \
      "$(grep '^work' "$tmp/transient.summary" || echo '(no work line)')"
  done
  printf '%-6s handover transient: 2 threads %.2fx faster than 1\n' "$spec" \
    "$(echo "$(cat "$tmp/$spec-1.transient") / $(cat "$tmp/$spec-2.transient")" | bc -l)"
done
tt=$(cat "$tmp/paper-2.transient")
printf 'rates, 2 threads, handover transient: continuation %.1f rows/s against independent %.1f points/s, ratio %.2f\n' \
  "$(echo "$rows_c / $tt" | bc -l)" "$(echo "$rows_i / $ti" | bc -l)" "$(echo "($rows_c / $tt) / ($rows_i / $ti)" | bc -l)"
