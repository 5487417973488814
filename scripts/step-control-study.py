#!/usr/bin/env python3
"""Step-control study: the work and accuracy of several builds of gearsweep's DOP853 over a
grid of meshing frequencies and tolerances, to judge a change of the step controller on the
whole grid rather than at one (omega_h, tol), where a phase-locked pattern of rejected steps can
fall either way (docs/performance.md, section 2, "The tolerance scan").

Each build is an `ode_solvers_peer` binary (scripts/peers/ode_solvers_peer, built with
`cargo build --release --manifest-path scripts/peers/ode_solvers_peer/Cargo.toml`) of a source
tree with the controller changed; only its gearsweep integrator runs (`--only gearsweep`). The
work is the number of right-hand sides (exact and machine independent: no timing here). The
accuracy is the largest deviation of the recorded Poincare points from a reference run of the
first build at rtol = atol = 1e-13, relative to the largest component, over the grid points
whose reference repeats (a chaotic or quasi-periodic record is not comparable point by point).

    python3 scripts/step-control-study.py beta0.04=target/peers/release/ode_solvers_peer \\
        beta0.08=/tmp/peer-beta0.08 [--omegas 1.2:3.0:0.1] [--tols 0.7e-10,...]

Not part of CI.
"""
import argparse
import os
import statistics
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "peers"))
from sections import deviation, peer_runs, repeats, tolerances  # noqa: E402


def grid(spec):
    try:
        lo, hi, step = (float(x) for x in spec.split(":"))
    except ValueError:
        raise SystemExit(f"--omegas {spec!r}: need lo:hi:step, e.g. 1.2:3.0:0.1")
    if not (0.0 < lo <= hi and step > 0.0):
        raise SystemExit(f"--omegas {spec!r}: need 0 < lo <= hi and step > 0")
    n = int(round((hi - lo) / step))
    return [round(lo + i * step, 10) for i in range(n + 1)]


def run(binary, omega, tol, a):
    args = ["--only", "gearsweep", "--omega", str(omega), "--transient", str(a.transient),
            "--record", str(a.record), "--repeat", "1", "--rtol", str(tol), "--atol", str(tol)]
    return peer_runs(binary, args)["gearsweep"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("builds", nargs="+", help="NAME=BINARY; the first is the baseline")
    ap.add_argument("--omegas", default="1.2:3.0:0.1", help="lo:hi:step")
    ap.add_argument("--tols", default="0.7e-10,0.85e-10,1e-10,1.2e-10,1.4e-10,1e-9,1e-8")
    ap.add_argument("--transient", type=int, default=300)
    ap.add_argument("--record", type=int, default=64)
    a = ap.parse_args()
    builds = [b.split("=", 1) for b in a.builds]
    for b in builds:
        if len(b) != 2 or not b[0] or not b[1]:
            raise SystemExit(f"build {'='.join(b)!r}: need NAME=BINARY")
    omegas = grid(a.omegas)
    tols = tolerances(a.tols, "--tols")

    refs = {}
    for w in omegas:
        r = run(builds[0][1], w, 1e-13, a)
        refs[w] = r["points"] if repeats(r["points"], r["dim"]) else None
    periodic = [w for w in omegas if refs[w] is not None]
    print(f"{len(omegas)} omega_h from {omegas[0]} to {omegas[-1]}, {len(periodic)} with a "
          f"repeating reference record; tolerances {', '.join(f'{t:g}' for t in tols)}; "
          f"{a.transient} transient + {a.record} recorded periods from rest")

    res = {}
    for name, binary in builds:
        for w in omegas:
            for t in tols:
                d = run(binary, w, t, a)
                dev = deviation(d["points"], refs[w]) if refs[w] is not None else None
                res[name, w, t] = (d["rhs_evals"], d["rejected"], dev)

    base = builds[0][0]
    print(f"\n{'build':>12} {'rhs (all)':>12} {'vs ' + base:>12} {'fewer rhs':>10} "
          f"{'rejected':>9} {'dev/ref median':>15} {'worst dev':>10}")
    for name, _ in builds:
        tot = sum(res[name, w, t][0] for w in omegas for t in tols)
        tot0 = sum(res[base, w, t][0] for w in omegas for t in tols)
        fewer = sum(res[name, w, t][0] < res[base, w, t][0] for w in omegas for t in tols)
        rej = sum(res[name, w, t][1] for w in omegas for t in tols)
        ratios = [res[name, w, t][2] / res[base, w, t][2] for w in periodic for t in tols
                  if res[base, w, t][2]]
        worst = max((res[name, w, t][2] for w in periodic for t in tols), default=float("nan"))
        print(f"{name:>12} {tot:>12} {tot / tot0:>12.4f} {fewer:>5}/{len(omegas) * len(tols):<4} "
              f"{rej:>9} {statistics.median(ratios) if ratios else float('nan'):>15.3f} "
              f"{worst:>10.2e}")
    print("\nright-hand sides per tolerance, relative to " + base)
    print(f"{'build':>12} " + " ".join(f"{t:>9g}" for t in tols))
    for name, _ in builds:
        cells = []
        for t in tols:
            s = sum(res[name, w, t][0] for w in omegas)
            s0 = sum(res[base, w, t][0] for w in omegas)
            cells.append(f"{s / s0:>9.4f}")
        print(f"{name:>12} " + " ".join(cells))


if __name__ == "__main__":
    main()
