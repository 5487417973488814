#!/usr/bin/env bash
# The two Rust peers of scripts/compare-peers.sh (gearsweep's DOP853 and the `ode_solvers`
# crate's) at a range of tolerances around the benchmark's, each rtol = atol, side by side in one
# run. Why: on a periodic orbit each step controller locks into a step pattern that repeats every
# forcing period, and how many of its steps are rejected per period is a matter of where that
# pattern falls, which moves by large amounts when the tolerance moves by a few per cent. A
# ratio measured at one tolerance alone can fall on a lucky or an unlucky pattern; the spread
# over the scan, and its median, are the fair comparison. ode_solvers runs at rtol, atol ×
# sqrt(14/15) (its autonomous form's 15-component norm matched to gearsweep's 14; the peer's
# --nominal-tolerance, passed through, turns it off), and the `one call` column is gearsweep's
# DOP853 over the whole interval without landing on the section times: `=` marks the tolerances
# where it took exactly ode_solvers' accepted and rejected steps, the same controller on the
# same norm.
#
#   scripts/tolerance-scan.sh                      # ω_h = 1.5, tolerances 0.8e-10 … 1.25e-10
#   scripts/tolerance-scan.sh --omega 1.96 --tols 0.5e-9,1e-9,2e-9
#
# Per tolerance: each implementation's accepted and rejected steps, right-hand sides, best time
# of --repeat runs (alternating, inside the peer binary), the time ratio, and the largest
# relative deviation of the recorded Poincaré points between the two (reported; the points must
# agree to --tol wherever the response repeats, and the script exits non-zero if they do not).
# Not part of CI.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target/peers}"
export RUSTFLAGS="${PEER_RUSTFLAGS:-${RUSTFLAGS:-}}"
echo "building the Rust peers (release) ..." >&2
cargo build --release --quiet --manifest-path scripts/peers/ode_solvers_peer/Cargo.toml
export PYTHONPATH="$PWD/scripts/peers${PYTHONPATH:+:$PYTHONPATH}"
exec "${PYTHON:-python3}" - "$CARGO_TARGET_DIR/release/ode_solvers_peer" "$@" <<'EOF'
import argparse, statistics, sys
from sections import deviation, peer_runs, repeats, tolerances

ap = argparse.ArgumentParser(prog="tolerance-scan.sh")
ap.add_argument("peer")
ap.add_argument("--omega", type=float, default=1.5)
ap.add_argument("--tols", default="0.8e-10,0.9e-10,0.95e-10,1e-10,1.05e-10,1.1e-10,1.25e-10")
ap.add_argument("--transient", type=int, default=300)
ap.add_argument("--record", type=int, default=64)
ap.add_argument("--repeat", type=int, default=5)
ap.add_argument("--tol", type=float, default=1e-6, help="agreement threshold (relative)")
ap.add_argument("--nominal-tolerance", action="store_true",
                help="ode_solvers at the nominal tolerances (its 15-component norm unmatched)")
a = ap.parse_args()
tols = tolerances(a.tols, "--tols")

print(f"ω_h = {a.omega}, paper preset from rest, {a.transient} transient + {a.record} recorded "
      f"periods, best of {a.repeat} alternating runs per implementation")
print(f"{'tol':>9} | {'gearsweep acc/rej':>18} {'rhs':>7} {'ms':>6} | "
      f"{'ode_solvers acc/rej':>20} {'rhs':>7} {'ms':>6} | {'ratio':>6} {'max rel dev':>12} | "
      f"{'one call':>11}")
ratios, bad, same_steps = [], False, 0
for tol in tols:
    runs = peer_runs(a.peer, ["--omega", str(a.omega), "--transient", str(a.transient),
                              "--record", str(a.record), "--repeat", str(a.repeat),
                              "--rtol", str(tol), "--atol", str(tol), "--free-run",
                              *(["--nominal-tolerance"] if a.nominal_tolerance else [])])
    g, o, f = runs["gearsweep"], runs["ode_solvers"], runs["gearsweep_free"]
    same = (f["accepted"], f["rejected"]) == (o["accepted"], o["rejected"])
    same_steps += same
    dev = deviation(o["points"], g["points"])
    repeating = repeats(g["points"], g["dim"], a.tol)
    if repeating and dev > a.tol:
        bad = True
    ratio = o["seconds"] / g["seconds"]
    ratios.append(ratio)
    print(f"{tol:9.3g} | {g['accepted']:>9}/{g['rejected']:<8} {g['rhs_evals']:>7} "
          f"{g['seconds'] * 1e3:6.2f} | {o['accepted']:>10}/{o['rejected']:<9} {o['rhs_evals']:>7} "
          f"{o['seconds'] * 1e3:6.2f} | {ratio:6.2f} {dev:12.2e} | "
          f"{f['accepted']:>5}/{f['rejected']:<4}{' =' if same else '  '}"
          + ("" if repeating else "  (no point repeats: not required to agree)"))
print(f"ode_solvers at rtol, atol × {o['tol_factor']:.4f} "
      + ("(nominal: its error norm over 15 components is √(14/15) times gearsweep's over 14)"
         if a.nominal_tolerance else
         "(its error norm over 15 components matched to gearsweep's over 14)")
      + f"; gearsweep in one call (no landing) took the same "
      f"accepted/rejected steps as ode_solvers at {same_steps} of {len(tols)} tolerances (=)")
print(f"ode_solvers ÷ gearsweep over the scan: {min(ratios):.2f}–{max(ratios):.2f}×, "
      f"median {statistics.median(ratios):.2f}×")
if bad:
    print(f"the points differ by more than {a.tol} where the response repeats", file=sys.stderr)
    sys.exit(1)
EOF
