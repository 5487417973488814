#!/usr/bin/env bash
# Shooting for a periodic orbit, gearsweep against SciPy, on the same problem: the period-1 orbit
# of the `paper` preset at ω_h = 1.5 (the stroboscopic map over one forcing period from τ = 0),
# refined by Newton's method from a guess 1e-3 off the orbit on every component, to the relative
# residual 1e-10, with its 14 Floquet multipliers; every integration DOP853 at rtol = atol = 1e-12.
#   (a) gearsweep: `orbit::Shooting::refine`, timed by criterion
#       (`cargo bench --bench orbit`, function orbit/omega_h=1.5/period=1/offset-1e-3; its guess
#       is the attractor's Poincaré point from rest + 1e-3);
#   (b) SciPy: scripts/peers/scipy_shooting.py, Newton on P(y) − y with the monodromy from the
#       variational equation (14 + 196 components, solve_ivp DOP853, the Jacobian of the plain
#       Python right-hand side of scipy_peer.py by central differences), from gearsweep's refined
#       orbit point (`gearsweep orbit --omega 1.5 --json`) + 1e-3, best of --repeat refinements.
# Prints SciPy's iterations, residual and multipliers, their largest difference from gearsweep's
# and of the orbit point, and one line with both times per refinement and their ratio, measured in
# this one invocation. Not part of CI. The criterion run builds the bench profile and also runs the
# bench file's setup (the attractor at 1.5 and 1.96, the continuation branch) before it times the
# one function, so it takes a few minutes on a cold build.
#
#   scripts/compare-shooting.sh                                # best of 3 SciPy refinements
#   scripts/compare-shooting.sh --repeat 5 --monodromy map-fd  # the central-difference monodromy
#
# Options are those of scripts/peers/scipy_shooting.py (--repeat, --monodromy variational|map-fd,
# --rhs scalar|numpy, --fd-step); ω_h is 1.5, the bench's. The SciPy peer reads the preset's
# parameters from `gearsweep presets`, so no Rust peer is built. Installs SciPy/NumPy with pip if
# missing.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
TARGET=${CARGO_TARGET_DIR:-target}
CRITERION=${CRITERION_HOME:-$TARGET/criterion}
GROUP=orbit
FUNCTION='omega_h=1.5/period=1/offset-1e-3'
BENCH=$GROUP/$FUNCTION
OMEGA=1.5
if ! "$PY" -c "import scipy, numpy" 2>/dev/null; then
    echo "installing scipy and numpy with pip ..." >&2
    "$PY" -m pip install --quiet scipy numpy
fi
echo "building gearsweep (release) ..." >&2
cargo build --release --quiet
bin=$TARGET/release/gearsweep
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

echo "gearsweep orbit --omega $OMEGA --period 1 --json ..." >&2
"$bin" orbit --omega "$OMEGA" --period 1 --json > "$work/orbit.json"

echo "cargo bench --bench orbit -- '$BENCH' ..." >&2
touch "$work/stamp"
cargo bench --bench orbit -- "$BENCH" > "$work/bench.log"
# Criterion's folder for the function: the group, then the id with '/' as '_'.
estimates=$CRITERION/$GROUP/${FUNCTION//\//_}/new/estimates.json
if [[ ! "$estimates" -nt "$work/stamp" ]]; then
    echo "criterion wrote no fresh $estimates; its output:" >&2
    cat "$work/bench.log" >&2
    exit 1
fi
# Criterion's estimate (the slope of its linear sampling, as its `time:` line shows), in seconds.
rust_seconds=$("$PY" -c '
import json, sys
e = json.load(open(sys.argv[1]))
print(1e-9 * (e.get("slope") or e["mean"])["point_estimate"])' "$estimates")
echo "gearsweep (bench): $(grep -m1 "ω_h = $OMEGA, offset-1e-3" "$work/bench.log" || echo '?')"
awk -v id="$BENCH" 'index($0, id) == 1 { on = 1 } on && /time:/ { sub(/^ */, ""); print "  criterion: " $0; exit }' \
    "$work/bench.log"

"$PY" scripts/peers/scipy_shooting.py --omega "$OMEGA" --gearsweep "$bin" \
    --reference "$work/orbit.json" --rust-seconds "$rust_seconds" --rust-label "$BENCH" "$@"
