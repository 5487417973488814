"""Instruction counts of a callgrind profile, grouped by what the code does.

    python3 scripts/peers/callgrind_groups.py callgrind.out

The model is inlined into DOP853's step loop (`Dop853::advance_wide` / `advance`), so callgrind
names the step loop as the function of most lines; the source file of each line tells the model's
share (bevel.rs, backlash.rs, trig.rs, lyapunov.rs) from the integrator's (dop853.rs and the
standard library's iterator code inlined there).
"""
import re, subprocess, sys, collections

f = sys.argv[1]
out = subprocess.run(["callgrind_annotate", "--threshold=100", "--auto=no", f],
                     capture_output=True, text=True).stdout


def group(path, fn):
    if "StepDense" in fn:
        return "DOP853 dense output (build + interpolation)"
    if "pow" in fn and "libm" in path or "e_pow" in path or "powidf2" in fn:
        return "pow (step control; powi in the backlash fit)"
    if "sincos" in fn or "s_sin" in path:
        return "libm sincos"
    in_loop = "Dop853" in fn or "stage_rhs" in fn or "Strobe" in fn
    if path.endswith("trig.rs"):
        return "model: forcing sin/cos (trig.rs)"
    if path.endswith(("bevel.rs", "backlash.rs", "lyapunov.rs")) and in_loop:
        return "model: rhs, tangents (bevel.rs, backlash.rs, lyapunov.rs)"
    if in_loop:
        return "DOP853 step loop (stages, update, error norm, control)"
    return "other (model build and fit, FFT, QR, period search, I/O)"


d = collections.Counter()
total = 0
for line in out.split("Auto-annotated source")[0].splitlines():
    m = re.match(r"\s*([\d,]+) \(\s*[\d.]+%\)\s+(\S.*)", line)
    if not m:
        continue
    n = int(m.group(1).replace(",", ""))
    if "PROGRAM TOTALS" in line:
        total = n
        continue
    path, _, fn = m.group(2).partition(":")
    d[group(path, fn)] += n
for k, v in d.most_common():
    print(f"{v:>13,}  {100 * v / total:5.1f}%  {k}")
print(f"{total:>13,}  100.0%  total")
