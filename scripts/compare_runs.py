#!/usr/bin/env python3
"""Compare two runs of the same continuation spec point by point (labels and periods).

    scripts/compare_runs.py OLD_DIR NEW_DIR [TRANSIENT_BLOCK]

For each branch it prints the first row whose numbers differ, the row before it (whose
hand-over is where two builds' chains part), and every row whose regime, period or contact
label differs. A point whose transient was retried (the record showed no period while λ < 0,
so the analysis went on waiting for a repeat) is marked `retried`: its transient_periods is
then no multiple of TRANSIENT_BLOCK (default 100, the shipped specs' value). Used to check a
change of the continuation hand-over rule (README, "Continuation on every core").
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


def show(r):
    p = f" {r['period']}" if r["period"] is not None else ""
    flag = " retried" if retried(r) else ""
    return f"{r['regime']}{p} ({r['contact_label']}, {r['status']}{flag})"


labels = 0
first_diff = {}
for i, (a, b) in enumerate(zip(old, new)):
    assert (a["point"], a["branch"]) == (b["point"], b["branch"])
    br = a["branch"]
    if not same(a, b) and br not in first_diff:
        first_diff[br] = i
    if (a["regime"], a["period"], a["contact_label"]) != (b["regime"], b["period"], b["contact_label"]):
        labels += 1
        print(f"  label differs: {br} {axis} = {a[axis]:.6g}: {show(a)} -> {show(b)}")
print(f"{len(old)} rows, {labels} with another label (regime, period or contact)")
for br, i in first_diff.items():
    prev = old[i - 1] if i > 0 and old[i - 1]["branch"] == br else None
    before = f"after {axis} = {prev[axis]:.6g}: {show(prev)}" if prev else "at the branch's start"
    print(f"  {br}: numbers first differ at {axis} = {old[i][axis]:.6g}, {before}")
same_branches = {r["branch"] for r in old} - set(first_diff)
for br in sorted(same_branches):
    print(f"  {br}: every number identical")
