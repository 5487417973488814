#!/usr/bin/env bash
# BDF against DOP853 across the paper sweep: runs sweeps/paper.toml (201 ω_h points, continuation
# up and down) once with each method at the same tolerance, then compares the two
# regimes.parquet files row by row and the Poincaré points of the rows that are period-p in both
# (scripts/bdf_vs_dop853.py). Not part of CI: on 2 cores the DOP853 run takes about a minute,
# the BDF run far longer (BDF costs several times DOP853's work per forcing period on this
# non-stiff preset; see docs/integrators.md).
#
#   scripts/bdf-vs-dop853.sh                  # tolerance 1e-9 (the spec's), all cores
#   TOL=1e-10 THREADS=1 scripts/bdf-vs-dop853.sh
#   REUSE=1 scripts/bdf-vs-dop853.sh          # compare existing outputs only (no runs)
#
# Outputs in $OUT (default target/bdf-vs-dop853): the two specs, the two output folders,
# times.txt, and the comparison report (comparison.txt). Exit status 1 when a row differs in a
# clean periodic interval (see the Python helper), which is what must be investigated.
set -euo pipefail
cd "$(dirname "$0")/.."
TOL=${TOL:-1e-9}
OUT=${OUT:-target/bdf-vs-dop853}
PY=${PYTHON:-python3}
threads=()
if [[ -n "${THREADS:-}" ]]; then threads=(--threads "$THREADS"); fi

if ! "$PY" -c "import pyarrow" 2>/dev/null; then
    echo "installing pyarrow with pip ..." >&2
    "$PY" -m pip install --quiet pyarrow
fi

mkdir -p "$OUT"
if [[ -z "${REUSE:-}" ]]; then
    cargo build --release --quiet
    : >"$OUT/times.txt"
    for method in dop853 bdf; do
        # Only the [integrator] table changes: method and both tolerances.
        sed -e "/^\[integrator\]/,/^\[/{s/^method = .*/method = \"$method\"/;s/^rtol = .*/rtol = $TOL/;s/^atol = .*/atol = $TOL/}" \
            sweeps/paper.toml >"$OUT/paper-$method.toml"
        grep -A3 '^\[integrator\]' "$OUT/paper-$method.toml" >&2
        rm -rf "${OUT:?}/$method"
        start=$(date +%s.%N)
        target/release/gearsweep run "$OUT/paper-$method.toml" --out "$OUT/$method" --quiet "${threads[@]}"
        end=$(date +%s.%N)
        echo "$method $(echo "$end - $start" | bc) s" | tee -a "$OUT/times.txt"
    done
fi
"$PY" scripts/bdf_vs_dop853.py "$OUT/dop853" "$OUT/bdf" --tol "$TOL" --times "$OUT/times.txt" |
    tee "$OUT/comparison.txt"
exit "${PIPESTATUS[0]}"
