#!/usr/bin/env python3
"""Compare two runs of the same continuation spec point by point (labels and periods).

    scripts/compare_runs.py OLD_DIR NEW_DIR [TRANSIENT_BLOCK]

For each branch it prints the first row whose numbers differ, the row before it (whose
hand-over is where two builds' chains part), and every row whose regime, period or contact
label differs, with what tells apart "the same attractor, labelled otherwise" from "another
attractor": λ in units of its zero band (λ / band; the label chaotic or quasi-periodic turns
on |λ| ≷ band), the RMS and range of x_n (the set's size and place), and the label of the
chain's previous point in both runs (what the point started from). A row is marked

  same set      x_n's RMS within 2 % and its range within 0.05 of the old run's: the chain is
                on the same attractor and only its label differs (a λ near its band, or a long
                period or slow transient the record sees otherwise);
  other set     anything else: the chain left the old run's attractor.

A point whose transient was retried (the record showed no period while λ < 0, so the analysis
went on waiting for a repeat) is marked `retried`: its transient_periods is then no multiple
of TRANSIENT_BLOCK (default 100, the shipped specs' value). Used to check a change of the
continuation hand-over rule (README, "Continuation on every core").
"""
import sys

import pyarrow.parquet as pq

old_dir, new_dir = sys.argv[1], sys.argv[2]
block = int(sys.argv[3]) if len(sys.argv) > 3 else 100
old = pq.read_table(f"{old_dir}/regimes.parquet").to_pylist()
new = pq.read_table(f"{new_dir}/regimes.parquet").to_pylist()
assert len(old) == len(new), f"{len(old)} rows against {len(new)}"
axis = [c for c in pq.read_schema(f"{old_dir}/regimes.parquet").names if c not in ("point",)][0]
numbers = [k for k, v in old[0].items() if isinstance(v, float)] + ["steps", "period"]


def same(a, b):
    for k in numbers:
        x, y = a[k], b[k]
        if x != y and not (x is None and y is None) and not (x != x and y != y):
            return False
    return True


def retried(r):
    return r["transient_periods"] is not None and r["transient_periods"] % block != 0


def label(r):
    p = f" {r['period']}" if r["period"] is not None else ""
    return f"{r['regime']}{p}"


def show(r):
    flag = " retried" if retried(r) else ""
    band = r["lyapunov_band"]
    lam = f", λ/band {r['lyapunov_max'] / band:+.2f}" if band and r["lyapunov_max"] == r["lyapunov_max"] else ""
    return f"{label(r)} ({r['contact_label']}, {r['status']}{flag}{lam}, rms {r['xn_rms']:.4f})"


def same_set(a, b):
    if None in (a["xn_rms"], b["xn_rms"]):
        return False
    return (
        abs(a["xn_rms"] - b["xn_rms"]) <= 0.02 * abs(a["xn_rms"])
        and abs(a["xn_min"] - b["xn_min"]) <= 0.05
        and abs(a["xn_max"] - b["xn_max"]) <= 0.05
    )


labels = 0
kinds = {"same set": 0, "other set": 0}
first_diff = {}
for i, (a, b) in enumerate(zip(old, new)):
    assert (a["point"], a["branch"]) == (b["point"], b["branch"])
    br = a["branch"]
    if not same(a, b) and br not in first_diff:
        first_diff[br] = i
    if (a["regime"], a["period"], a["contact_label"]) != (b["regime"], b["period"], b["contact_label"]):
        labels += 1
        kind = "same set" if same_set(a, b) else "other set"
        kinds[kind] += 1
        before = ""
        if i > 0 and old[i - 1]["branch"] == br:
            pa, pb = old[i - 1], new[i - 1]
            before = f"; from {label(pa)} / {label(pb)}"
        print(f"  {kind:9} {br} {axis} = {a[axis]:.6g}: {show(a)} -> {show(b)}{before}")
print(
    f"{len(old)} rows, {labels} with another label (regime, period or contact): "
    f"{kinds['same set']} on the same set, {kinds['other set']} on another"
)
for br, i in first_diff.items():
    prev = old[i - 1] if i > 0 and old[i - 1]["branch"] == br else None
    before = f"after {axis} = {prev[axis]:.6g}: {show(prev)}" if prev else "at the branch's start"
    print(f"  {br}: numbers first differ at {axis} = {old[i][axis]:.6g}, {before}")
same_branches = {r["branch"] for r in old} - set(first_diff)
for br in sorted(same_branches):
    print(f"  {br}: every number identical")
