"""Helpers shared by the comparison scripts (scripts/tolerance-scan.sh,
scripts/step-control-study.py) for the Poincare points the peer binary prints: flat lists of
`dim` components per point."""


def repeats(points, dim, tol=1e-6):
    """Whether some recorded point recurs (to `tol` relative to the largest component): a
    periodic or settling response, whose points two integrations must reproduce alike."""
    rows = [points[i:i + dim] for i in range(0, len(points), dim)]
    scale = max(abs(v) for v in points)
    reps = []
    for q in rows:
        if not any(max(abs(x - y) for x, y in zip(q, r)) <= tol * scale for r in reps):
            reps.append(q)
    return len(reps) < len(rows)


def deviation(points, ref):
    """Largest |difference| over all points and components, relative to the largest |component|
    of the reference."""
    return max(abs(x - y) for x, y in zip(points, ref)) / max(abs(v) for v in ref)
