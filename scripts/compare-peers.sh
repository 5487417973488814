#!/usr/bin/env bash
# Side-by-side comparison of gearsweep's integrator with what users run today, on the same model
# and workload: the `paper` preset from rest, N transient + M recorded forcing periods at each
# ω_h, stroboscopic points at τ_k = k·T, the same rtol/atol (for ode_solvers' 15-component
# autonomous form scaled by sqrt(14/15), which makes its error norm gearsweep's), in
#   (a) SciPy's solve_ivp(method="DOP853") with a plain Python right-hand side written from
#       MODEL.md (scripts/peers/scipy_peer.py),
#   (b) the `ode_solvers` crate's Dop853 with BevelGear's right-hand side, and
#   (c) gearsweep's own DOP853 + stroboscopic sampler
#       (both Rust peers in scripts/peers/ode_solvers_peer, a separate Cargo project).
# Checks that the recorded Poincaré points agree (relative 1e-6) and prints the time per point of
# each and its ratio to gearsweep, measured in this one run, and the step counts that show the
# tolerances equal (gearsweep in one call takes ode_solvers' steps). Not part of CI.
#
#   scripts/compare-peers.sh                                   # ω_h = 1.5, 1.96, 2.5; 300 + 64
#   scripts/compare-peers.sh --omega 1.96 --transient 500 --record 128 --rtol 1e-9 --atol 1e-9
#
# Options are those of scripts/peers/scipy_peer.py (--omega, --transient, --record, --rtol,
# --atol, --repeat, --rhs scalar|numpy, --tol). Installs SciPy/NumPy with pip if missing and
# builds the Rust peers into target/peers (override with CARGO_TARGET_DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target/peers}"
PY=${PYTHON:-python3}
if ! "$PY" -c "import scipy, numpy" 2>/dev/null; then
    echo "installing scipy and numpy with pip ..." >&2
    "$PY" -m pip install --quiet scipy numpy
fi
# Built with default flags, as a user builds ode_solvers; the peer calls the shared model
# through an AVX2 + FMA copy (see `rhs_fma` in its source), as gearsweep's step loops do.
# PEER_RUSTFLAGS="-C target-cpu=x86-64-v3" builds both Rust loops for AVX2 + FMA instead.
export RUSTFLAGS="${PEER_RUSTFLAGS:-${RUSTFLAGS:-}}"
echo "building the Rust peers (release) ..." >&2
cargo build --release --quiet --manifest-path scripts/peers/ode_solvers_peer/Cargo.toml
exec "$PY" scripts/peers/scipy_peer.py \
    --peer-bin "$CARGO_TARGET_DIR/release/ode_solvers_peer" \
    --omega 1.5,1.96,2.5 --transient 300 --record 64 --repeat 5 --scipy-repeat 2 "$@"
