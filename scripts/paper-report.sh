#!/usr/bin/env bash
# Regenerates docs/paper-reproduction.md: the paper's five operating points (Figures 4 and 6–9)
# on the `paper` preset, with the engine's point figures, labels, periods, λ_max and spectral
# lines, the same points on `paper-deadzone` for contrast, and the bifurcation diagram of the
# paper sweep, with its periodic orbits followed and their bifurcations located. Every number in the report comes from this run.
#
#   scripts/paper-report.sh            # ~4 minutes on 2 cores (needs pyarrow)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
bin=target/release/gearsweep
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p docs/img

# Budgets of MODEL.md's study: transients up to 8000 periods, a Lyapunov run of 1000 periods.
opts=(--transient 8000 --lyapunov-periods 1000)
for preset in paper paper-deadzone; do
  for w in 1.5 1.96 2.2 2.3 2.5; do
    if [ "$preset" = paper ]; then
      "$bin" point --preset "$preset" --omega "$w" "${opts[@]}" --json \
        --plot "docs/img/point-$preset-$w.png" > "$work/$preset-$w.json" 2>/dev/null
      rm -f "docs/img/point-$preset-$w-supports.png"
    else
      "$bin" point --preset "$preset" --omega "$w" "${opts[@]}" --json > "$work/$preset-$w.json"
    fi
  done
done
# Figure 5 of the paper: the support displacements at ω_h = 1.5.
"$bin" point --omega 1.5 "${opts[@]}" --plot "$work/fig5.png" > /dev/null 2>&1
cp "$work/fig5-supports.png" docs/img/supports-paper-1.5.png

# The paper sweep (continuation up and down), for the bifurcation diagram.
"$bin" run --out "$work/sweep" --quiet > "$work/sweep.txt"
if [ -f "$work/sweep/bifurcation.png" ]; then
  cp "$work/sweep/bifurcation.png" docs/img/bifurcation-paper.png
fi

# The same sweep with its periodic orbits followed and its bifurcations located.
"$bin" run sweeps/orbits-paper.toml --out "$work/orbits" --quiet > "$work/orbits.txt"
if [ -f "$work/orbits/bifurcation.png" ]; then
  cp "$work/orbits/bifurcation.png" docs/img/orbits-paper.png
fi

python3 scripts/paper_report.py "$work" > docs/paper-reproduction.md
echo "wrote docs/paper-reproduction.md"
