"""Helpers shared by the comparison scripts (scripts/tolerance-scan.sh,
scripts/step-control-study.py, scripts/peers/scipy_peer.py) for the Poincare points the peer binary prints: flat lists of
`dim` components per point."""


def distinct_points(points, dim, tol=1e-6):
    """How many distinct points (to `tol` relative to the largest component) the flat list of
    `dim`-component points holds: a period-p orbit shows p."""
    rows = [points[i:i + dim] for i in range(0, len(points), dim)]
    scale = max(abs(v) for v in points)
    reps = []
    for q in rows:
        if not any(max(abs(x - y) for x, y in zip(q, r)) <= tol * scale for r in reps):
            reps.append(q)
    return len(reps)


def repeats(points, dim, tol=1e-6):
    """Whether some recorded point recurs (to `tol` relative to the largest component): a
    periodic or settling response, whose points two integrations must reproduce alike."""
    return distinct_points(points, dim, tol) < len(points) // dim


def deviation(points, ref):
    """Largest |difference| over all points and components, relative to the largest |component|
    of the reference."""
    return max(abs(x - y) for x, y in zip(points, ref)) / max(abs(v) for v in ref)


def peer_runs(binary, args):
    """Run the peer binary with `args`; its run records by implementation name. A binary that
    is missing or fails ends the script with its message, not a traceback."""
    return peer_output(binary, args)[1]


def peer_output(binary, args):
    """Run the peer binary with `args`: its `model` record (None if it printed none) and its
    run records by implementation name, with the same error handling as `peer_runs`."""
    import json
    import subprocess

    try:
        p = subprocess.run([binary, *args], capture_output=True, text=True)
    except OSError as e:
        raise SystemExit(f"{binary}: cannot run it ({e})")
    if p.returncode != 0:
        raise SystemExit(f"{binary} {' '.join(args)}: exit {p.returncode}: {p.stderr.strip()}")
    model, runs = None, {}
    for line in p.stdout.splitlines():
        d = json.loads(line)
        if d.get("kind") == "run":
            runs[d["impl"]] = d
        elif d.get("kind") == "model":
            model = d
    if not runs:
        raise SystemExit(f"{binary} {' '.join(args)}: printed no run record")
    return model, runs


def tolerances(text, option):
    """A comma-separated list of positive tolerances; a clear error naming `option` otherwise."""
    try:
        tols = [float(t) for t in text.split(",")]
    except ValueError:
        raise SystemExit(f"{option} {text!r}: need comma-separated numbers, e.g. 1e-10,1e-9")
    if not all(0.0 < t < 1.0 for t in tols):
        raise SystemExit(f"{option} {text!r}: every tolerance must lie in (0, 1)")
    return tols
