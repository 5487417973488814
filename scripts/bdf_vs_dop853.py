"""Compares two sweep outputs of the same spec (scripts/bdf-vs-dop853.sh): labels row by row,
and the Poincaré points of the rows that are period-p in both.

    python3 scripts/bdf_vs_dop853.py DIR_A DIR_B [--tol 1e-9] [--times times.txt]

A row is keyed by (branch, point). Its label is `period-p` or the regime. A differing row is
called *clean* when, in run A, it and its two neighbours on each side along its branch carry the
same periodic label and the other branch agrees there too (no hysteresis): a clean periodic
interval, where two correct integrators must agree. Elsewhere (aperiodic windows, bifurcation
points, coexisting attractors picked up by continuation) they may legitimately differ. Exit
status 1 when a clean row differs.

Poincaré deviation of a period-p row: the recorded points of each run form the same p-cycle, but
the two runs may enter it at different phases (their transients can end in different blocks), so
the deviation is max over A's points of the distance (max norm over the 14 states) to the
nearest of B's points.
"""
import argparse
import sys
from collections import defaultdict

import pyarrow.parquet as pq

STATES = ["x_p", "y_p", "z_p", "x_g", "y_g", "z_g", "x_n",
          "v_xp", "v_yp", "v_zp", "v_xg", "v_yg", "v_zg", "v_n"]


def label(r):
    return f"period-{r['period']}" if r["regime"] == "periodic" else r["regime"]


def rows(d):
    return {(r["branch"], r["point"]): r for r in pq.read_table(f"{d}/regimes.parquet").to_pylist()}


def poincare(d):
    t = pq.read_table(f"{d}/poincare.parquet").to_pydict()
    out = defaultdict(list)
    cols = [t[c] for c in STATES]
    for i, (b, p) in enumerate(zip(t["branch"], t["point"])):
        out[(b, p)].append([c[i] for c in cols])
    return out


def deviation(pa, pb):
    return max(min(max(abs(x - y) for x, y in zip(a, b)) for b in pb) for a in pa)


def self_repeat(pts, p):
    """How far the recorded points are from repeating after p periods (residual transient)."""
    return max((max(abs(x - y) for x, y in zip(pts[i], pts[i + p])) for i in range(len(pts) - p)),
               default=float("nan"))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--tol", type=float, default=None)
    ap.add_argument("--times", default=None)
    args = ap.parse_args()
    ra, rb = rows(args.a), rows(args.b)
    keys = sorted(set(ra) | set(rb), key=lambda k: (k[0], k[1]))
    missing = [k for k in keys if k not in ra or k not in rb]
    common = [k for k in keys if k in ra and k in rb]
    name_a, name_b = args.a.rstrip("/").split("/")[-1], args.b.rstrip("/").split("/")[-1]

    # Neighbourhoods in run A, for the clean test.
    by_branch = defaultdict(dict)
    for (b, p), r in ra.items():
        by_branch[b][p] = r
    by_omega = defaultdict(dict)
    for (b, p), r in ra.items():
        by_omega[round(r["omega_h"], 9)][b] = r

    def clean(k):
        r = ra[k]
        if r["regime"] != "periodic":
            return False
        lab = label(r)
        branch = by_branch[k[0]]
        for dp in (-2, -1, 1, 2):
            n = branch.get(k[1] + dp)
            if n is not None and label(n) != lab:
                return False
        return all(label(o) == lab for o in by_omega[round(r["omega_h"], 9)].values())

    same = [k for k in common if label(ra[k]) == label(rb[k])]
    differ = [k for k in common if label(ra[k]) != label(rb[k])]
    print(f"rows: {len(common)} compared, {len(same)} with the same label "
          f"({100.0 * len(same) / max(len(common), 1):.1f} %), {len(differ)} differ"
          + (f", {len(missing)} missing in one run" if missing else ""))
    for name, rr in ((name_a, ra), (name_b, rb)):
        steps = sum(r["steps"] for r in rr.values())
        rhs = sum(r["rhs_evals"] for r in rr.values())
        print(f"{name}: {steps} steps, {rhs} rhs evaluations over {len(rr)} points")
    if args.times:
        try:
            with open(args.times) as f:
                print("wall times: " + "; ".join(line.strip() for line in f if line.strip()))
        except OSError:
            pass

    bad = 0
    if differ:
        print(f"\nrows that differ ({name_a} vs {name_b}); λ per unit τ, transient periods:")
        print(f"  {'omega_h':>7} {'branch':>6}  {name_a:<22} {name_b:<22} clean?")
        for k in differ:
            a, b = ra[k], rb[k]
            c = clean(k)
            bad += c
            print(f"  {a['omega_h']:7.3f} {k[0]:>6}  "
                  f"{label(a):<14}{a['lyapunov_max']:+.4f} {a['transient_periods']:>4}  "
                  f"{label(b):<14}{b['lyapunov_max']:+.4f} {b['transient_periods']:>4}  "
                  f"{'CLEAN: investigate' if c else 'no'}")

    pa, pb = poincare(args.a), poincare(args.b)
    devs = []
    for k in same:
        if ra[k]["regime"] == "periodic" and pa.get(k) and pb.get(k):
            devs.append((deviation(pa[k], pb[k]), k))
    if devs:
        devs.sort(reverse=True)
        vals = sorted(d for d, _ in devs)
        med = vals[len(vals) // 2]
        print(f"\nPoincaré points of the {len(devs)} rows period-p in both: max deviation "
              f"{devs[0][0]:.2e} (ω_h = {ra[devs[0][1]]['omega_h']:.3f}, {devs[0][1][0]}, "
              f"{label(ra[devs[0][1]])}), median {med:.2e}"
              + (f" (tolerance {args.tol:g})" if args.tol else ""))
        in_clean = [(d, k) for d, k in devs if clean(k)]
        if in_clean:
            cv = sorted(d for d, _ in in_clean)
            d0, k0 = in_clean[0]
            print(f"  in clean periodic intervals ({len(in_clean)} rows): max {d0:.2e} "
                  f"(ω_h = {ra[k0]['omega_h']:.3f}, {k0[0]}, {label(ra[k0])}), "
                  f"median {cv[len(cv) // 2]:.2e}")
        print("  largest ten: deviation; transient periods of each run; each run's own distance "
              "from repeating after p periods (its residual transient)")
        for d, k in devs[:10]:
            p = ra[k]["period"]
            print(f"    {ra[k]['omega_h']:.3f} {k[0]:>5} {label(ra[k]):<10} {d:.2e}  "
                  f"{ra[k]['transient_periods']:>4} {rb[k]['transient_periods']:>4}  "
                  f"{self_repeat(pa[k], p):.2e} {self_repeat(pb[k], p):.2e}"
                  f"{'  clean' if clean(k) else ''}")
        worst_clean = [(d, k) for d, k in in_clean[:5]]
        if worst_clean:
            print("  largest five in clean intervals (same columns):")
            for d, k in worst_clean:
                p = ra[k]["period"]
                print(f"    {ra[k]['omega_h']:.3f} {k[0]:>5} {label(ra[k]):<10} {d:.2e}  "
                      f"{ra[k]['transient_periods']:>4} {rb[k]['transient_periods']:>4}  "
                      f"{self_repeat(pa[k], p):.2e} {self_repeat(pb[k], p):.2e}")
    if bad:
        print(f"\n{bad} row(s) differ inside a clean periodic interval: investigate "
              "(compare with DOP853 at a tighter tolerance).")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
