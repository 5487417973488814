#!/usr/bin/env python3
"""A SciPy shooting peer for gearsweep's `orbit::Shooting` (scripts/compare-shooting.sh).

It refines the period-1 orbit of the stroboscopic map P (one forcing period T = 2 pi / omega_h
from tau = 0) of the paper's 7-DOF bevel gear model by Newton's method on F(y) = P(y) - y, and
computes the 14 Floquet multipliers (the eigenvalues of the monodromy matrix DP at the orbit),
the same problem as the criterion bench `cargo bench --bench orbit`, function
`orbit/omega_h=1.5/period=1/offset-1e-3`:

  * the right-hand side is `make_rhs` of scipy_peer.py (plain Python, written from MODEL.md,
    independent of the Rust code); the parameter values, including the backlash polynomial
    fitted on [-L, L], are read from `gearsweep presets --family bevel-7dof` (the Rust build's
    own listing of the preset, printed at full precision) or, with --peer-bin, from the Rust
    peer's `model` line, as scipy_peer.py does;
  * the guess is gearsweep's refined orbit point (`gearsweep orbit --omega W --json`) plus
    --offset (1e-3) on every component. The bench offsets the attractor's last Poincare point
    from rest instead (Analyzer at the default tolerances), which lies close to the refined
    point but is not bit-identical: the guesses differ by far less than the 1e-3 offset;
  * Newton as in orbit.rs: the full step, halved (up to 12 times) until the residual decreases;
    converged when max|P(y) - y| / max(1, max|y|) <= 1e-10; at most 40 iterations;
  * every integration is solve_ivp(method="DOP853", rtol=1e-12, atol=1e-12), gearsweep's
    OrbitSettings default;
  * DP, by --monodromy:
      variational (default): the 14 + 14*14 system y' = f(t, y), V' = J(t, y) V, V(0) = I,
        integrated with the state (solve_ivp's error control over all 210 components, as
        gearsweep's DOP853 controls its variational system). The Python model has no analytic
        Jacobian, so J is formed inside the variational right-hand side by central differences
        of make_rhs: 1 + 28 calls of make_rhs per evaluation, step h_j = eps^(1/3) max(1, |y_j|).
        Every map evaluation of Newton (trials included) gives DP with it, as in orbit.rs.
      map-fd: central differences of the map itself, column j = (P(y + h e_j) - P(y - h e_j)) / 2h
        with h = --fd-step (1e-5) max(1, |y_j|): 28 extra 14-component integrations per
        Jacobian, formed only at accepted iterates (a Newton trial costs one integration).
    Measured on this model at omega_h = 1.5 (both take 2 Newton iterations from the 1e-3
    offset, as gearsweep does, and end at a residual ~3e-14): variational 0.27-0.41 s per
    refinement (3 integrations, 1,410 evaluations of the 210-component system), map-fd
    0.39-0.61 s (87 integrations, 31,494 evaluations) on a shared 2-core machine, interleaved
    runs; the variational form with the scalar rhs (the numpy rhs is slower, ~0.64 s) is the
    faster one, so it is the default. Its multipliers agree with gearsweep's to ~3e-10, a limit
    set by the central differences in x_n (the error scales as h^2: 3e-8 at 10 h, 6e-11 at h/10,
    while h/1000 makes the rounding noise in J cost the step control 400x the steps);
    tighter solve_ivp tolerances (1e-13) leave it unchanged.
  * no events: the `paper` preset uses the smooth 7th-order polynomial backlash of eq. (9)
    (MODEL.md; `backlash polynomial` in the preset listing; preset_params refuses any other
    backlash, coupling or support modulation), so the mesh force has no kinks. gearsweep's BevelGear reports 0 events for it too;
    it locates events only for the exact dead zone (presets paper-deadzone, paper-printed-load),
    which this peer does not model.

Prints the Newton iterations, the final residual, max |mu| and the 14 multipliers sorted by
modulus, the time per refinement (best of --repeat, each from the same guess, including the
eigenvalues), and the largest differences of its multipliers (matched by sorting both lists by
modulus, then real part, then imaginary part) and of its orbit point against gearsweep's.
With --rust-seconds (criterion's estimate, from compare-shooting.sh) it ends with one line
comparing the two times.

    python3 scipy_shooting.py [--omega 1.5] [--gearsweep target/release/gearsweep]
        [--reference orbit.json] [--peer-bin PATH] [--monodromy variational|map-fd]
        [--rhs scalar|numpy] [--repeat 3] [--offset 1e-3] [--rust-seconds S]
"""

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from scipy_peer import make_rhs  # noqa: E402
from sections import peer_output  # noqa: E402

DIM = 14
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


# ---------------------------------------------------------------- parameters and reference


def preset_params(gearsweep, preset):
    """The parameter dictionary make_rhs takes (the keys of the Rust peer's `model` line), from
    `gearsweep presets --family bevel-7dof`: `name value` lines under `[preset]`."""
    out = run([gearsweep, "presets", "--family", "bevel-7dof"])
    vals, inside = {}, False
    for line in out.splitlines():
        if line.startswith("["):
            inside = line.split("]")[0] == f"[{preset}"
            continue
        if inside and line.strip() and not line.startswith("#"):
            name, value = line.split()[:2]
            vals[name] = value
    if not vals:
        raise SystemExit(f"{gearsweep} presets: no preset [{preset}] in the bevel-7dof family")
    want = {"backlash": "polynomial", "coupling": "printed", "support_modulation": "false"}
    for k, v in want.items():
        if vals.get(k) != v:
            raise SystemExit(
                f"preset {preset}: {k} = {vals.get(k)}; this peer's make_rhs implements only "
                f"{k} = {v} (smooth polynomial backlash, no events)"
            )
    f = {k: float(v) for k, v in vals.items() if k not in want}
    sup = ["xp", "yp", "zp", "xg", "yg", "zg"]
    return {
        "zeta": [f[f"zeta_{s}"] for s in sup],
        "zeta_hp": f["zeta_hp"],
        "zeta_hg": f["zeta_hg"],
        "zeta_h": f["zeta_h"],
        "k": [f[f"k_{s}"] for s in sup],
        "k_hp": f["k_hp"],
        "k_hg": f["k_hg"],
        "c": [f[f"c{i}"] for i in range(1, 7)],
        "kappa": [f[f"kappa{i}"] for i in range(1, 6)],
        "phi": [f[f"phi{i}"] for i in range(1, 6)],
        "epsilon": [f[f"epsilon{i}"] for i in range(1, 6)],
        "phi_e": [f[f"phi_e{i}"] for i in range(1, 6)],
        "f_pm": f["f_pm"],
        "f_pv": f["f_pv"],
        "omega_f": f["omega_f"],
        "b": f["b"],
        "poly": [f["a1"], f["a3"], f["a5"], f["a7"]],
    }


def peer_params(peer_bin, omega_h):
    """The parameters from the Rust peer's `model` line (the paper preset), as scipy_peer.py."""
    model, _ = peer_output(
        peer_bin,
        ["--omega", repr(omega_h), "--transient", "1", "--record", "1", "--only", "gearsweep",
         "--no-points"],
    )
    if model is None:
        raise SystemExit(f"{peer_bin}: printed no model record")
    return model


def run(cmd):
    try:
        p = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as e:
        raise SystemExit(f"{cmd[0]}: cannot run it ({e})")
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {p.returncode}: {p.stderr.strip()}")
    return p.stdout


def reference_orbit(args):
    """gearsweep's orbit (`orbit --json`): from --reference, or by running the binary."""
    if args.reference:
        with open(args.reference) as fh:
            ref = json.load(fh)
    else:
        ref = json.loads(
            run([args.gearsweep, "orbit", "--omega", repr(args.omega), "--preset", args.preset,
                 "--period", "1", "--json"])
        )
    if not ref.get("converged"):
        raise SystemExit(f"gearsweep's orbit did not converge: {ref.get('status')}")
    if ref.get("period") != 1 or abs(ref.get("omega_h", args.omega) - args.omega) > 1e-15:
        raise SystemExit(
            f"the reference is period {ref.get('period')} at omega_h = {ref.get('omega_h')}; "
            f"need period 1 at {args.omega}"
        )
    if ref.get("t0", 0.0) != 0.0:
        raise SystemExit(f"the reference starts at t0 = {ref['t0']}, this peer at 0")
    return ref


# ---------------------------------------------------------------- the map and its Jacobian


def make_system(p, omega_h, style):
    """f(t, y) as a float array, and the variational right-hand side of (y, V) (V row-major
    after y) with J by central differences of f."""
    rhs = make_rhs(p, omega_h, style)
    if style == "scalar":
        def f(t, y):
            return np.array(rhs(t, y))
    else:
        f = rhs
    cbrt_eps = np.finfo(float).eps ** (1.0 / 3.0)
    jac = np.empty((DIM, DIM))
    out = np.empty(DIM + DIM * DIM)

    if style == "scalar":
        # The scalar rhs indexes y component by component: a Python list is its fast input.
        def fd_jacobian(t, y):
            yl = y.tolist()
            for j in range(DIM):
                h = cbrt_eps * max(1.0, abs(yl[j]))
                yj = yl[j]
                yl[j] = yj + h
                fp = rhs(t, yl)
                yl[j] = yj - h
                fm = rhs(t, yl)
                yl[j] = yj
                jac[:, j] = np.subtract(fp, fm) / ((yj + h) - (yj - h))
            return jac
    else:
        def fd_jacobian(t, y):
            yw = y.copy()
            for j in range(DIM):
                h = cbrt_eps * max(1.0, abs(y[j]))
                yw[j] = y[j] + h
                fp = rhs(t, yw)
                yw[j] = y[j] - h
                fm = rhs(t, yw)
                yw[j] = y[j]
                jac[:, j] = (fp - fm) / ((y[j] + h) - (y[j] - h))
            return jac

    def variational(t, z):
        y = z[:DIM]
        out[:DIM] = f(t, y)
        out[DIM:] = (fd_jacobian(t, y) @ z[DIM:].reshape(DIM, DIM)).ravel()
        return out.copy()

    return f, variational


class Shooter:
    """Newton on P(y) - y with either monodromy; counts solve_ivp calls and rhs evaluations."""

    def __init__(self, p, omega_h, args):
        self.period = 2.0 * math.pi / omega_h
        self.f, self.var = make_system(p, omega_h, args.rhs)
        self.rtol, self.atol = args.rtol, args.atol
        self.mode = args.monodromy
        self.fd_step = args.fd_step
        self.tol, self.max_iter = args.tol, args.max_iterations

    def integrate(self, fun, y0):
        sol = solve_ivp(fun, (0.0, self.period), y0, method="DOP853", rtol=self.rtol,
                        atol=self.atol)
        if not sol.success:
            raise SystemExit(f"solve_ivp failed: {sol.message}")
        self.integrations += 1
        self.nfev += sol.nfev
        return sol.y[:, -1]

    def map_only(self, y):
        return self.integrate(self.f, y)

    def map_and_jacobian(self, y):
        """P(y) and DP(y) (the variational system), or P(y) alone for map-fd."""
        if self.mode == "map-fd":
            return self.map_only(y), None
        z0 = np.concatenate([y, np.eye(DIM).ravel()])
        z = self.integrate(self.var, z0)
        return z[:DIM].copy(), z[DIM:].reshape(DIM, DIM).copy()

    def fd_jacobian_of_map(self, y):
        jac = np.empty((DIM, DIM))
        for j in range(DIM):
            h = self.fd_step * max(1.0, abs(y[j]))
            yp, ym = y.copy(), y.copy()
            yp[j] += h
            ym[j] -= h
            jac[:, j] = (self.map_only(yp) - self.map_only(ym)) / (yp[j] - ym[j])
        return jac

    @staticmethod
    def residual(y, py):
        return np.max(np.abs(py - y)) / max(1.0, np.max(np.abs(y)))

    def refine(self, guess):
        self.integrations = 0
        self.nfev = 0
        y = np.array(guess, dtype=float)
        py, jac = self.map_and_jacobian(y)
        res = self.residual(y, py)
        iterations, status = 0, "max-iterations"
        while True:
            if res <= self.tol:
                status = "converged"
                break
            if iterations == self.max_iter:
                break
            iterations += 1
            if jac is None:
                jac = self.fd_jacobian_of_map(y)
            try:
                delta = np.linalg.solve(jac - np.eye(DIM), -(py - y))
            except np.linalg.LinAlgError:
                status = "singular"
                break
            lam, accepted = 1.0, False
            for _ in range(12):
                trial = y + lam * delta
                pt, jt = self.map_and_jacobian(trial)
                r = self.residual(trial, pt)
                if r < res:
                    y, py, jac, res, accepted = trial, pt, jt, r, True
                    break
                lam *= 0.5
            if not accepted:
                status = "stalled"
                break
        if jac is None:
            jac = self.fd_jacobian_of_map(y)
        mult = np.linalg.eigvals(jac)
        return {
            "status": status,
            "iterations": iterations,
            "residual": float(res),
            "point": y,
            "multipliers": mult,
            "integrations": self.integrations,
            "nfev": self.nfev,
        }


# ---------------------------------------------------------------- comparison


def by_modulus(mult):
    """Multipliers sorted by modulus, then real part, then imaginary part."""
    return sorted((complex(m) for m in mult), key=lambda z: (abs(z), z.real, z.imag))


def nearest_match_deviation(a, b):
    """Largest distance from each of `a` to its nearest unused one of `b` (greedy): a check on
    the sorted matching, which could pair the wrong ones if two moduli were within the noise."""
    left = list(b)
    worst = 0.0
    for z in sorted(a, key=abs, reverse=True):
        k = min(range(len(left)), key=lambda i: abs(left[i] - z))
        worst = max(worst, abs(left.pop(k) - z))
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--omega", type=float, default=1.5)
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--gearsweep", default=os.path.join(REPO, "target", "release", "gearsweep"))
    ap.add_argument("--reference", help="gearsweep's `orbit --json` output (default: run it)")
    ap.add_argument("--peer-bin", help="take the parameters from this Rust peer's model line "
                    "(the paper preset) instead of `gearsweep presets`")
    ap.add_argument("--monodromy", choices=["variational", "map-fd"], default="variational")
    ap.add_argument("--rhs", choices=["scalar", "numpy"], default="scalar")
    ap.add_argument("--offset", type=float, default=1e-3, help="added to every guess component")
    ap.add_argument("--repeat", type=int, default=3, help="refinements timed (best is kept)")
    ap.add_argument("--rtol", type=float, default=1e-12)
    ap.add_argument("--atol", type=float, default=1e-12)
    ap.add_argument("--tol", type=float, default=1e-10, help="relative residual to reach")
    ap.add_argument("--max-iterations", type=int, default=40)
    ap.add_argument("--fd-step", type=float, default=1e-5, help="map-fd: relative step")
    ap.add_argument("--rust-seconds", type=float,
                    help="gearsweep's time per refinement (criterion), for the comparison line")
    ap.add_argument("--rust-label", default="orbit/omega_h=1.5/period=1/offset-1e-3")
    args = ap.parse_args()

    if args.peer_bin:
        if args.preset != "paper":
            raise SystemExit("--peer-bin gives the paper preset only")
        p, source = peer_params(args.peer_bin, args.omega), args.peer_bin
    else:
        p, source = preset_params(args.gearsweep, args.preset), f"{args.gearsweep} presets"
    ref = reference_orbit(args)
    ref_point = np.array(ref["points"][0], dtype=float)
    ref_mult = [complex(re, im) for re, im in ref["multipliers"]]
    guess = ref_point + args.offset

    print(
        f"SciPy shooting: {args.preset} preset (parameters from {source}), omega_h = "
        f"{args.omega:g}, period 1, guess = gearsweep's orbit point + {args.offset:g}; "
        f"solve_ivp DOP853 rtol = {args.rtol:g}, atol = {args.atol:g}; monodromy: "
        + ("variational equation (14 + 196), J by central differences of make_rhs"
           if args.monodromy == "variational" else
           f"central differences of the map (h = {args.fd_step:g} max(1, |y_j|))")
        + f"; rhs: {args.rhs}; no events (polynomial backlash)"
    )
    sh = Shooter(p, args.omega, args)
    best, best_cpu, result = math.inf, math.inf, None
    for _ in range(max(1, args.repeat)):
        start, start_cpu = time.perf_counter(), time.process_time()
        r = sh.refine(guess)
        seconds = time.perf_counter() - start
        best_cpu = min(best_cpu, time.process_time() - start_cpu)
        if seconds < best:
            best, result = seconds, r
    r = result
    mult = by_modulus(r["multipliers"])
    print(
        f"status {r['status']} after {r['iterations']} Newton iterations, residual "
        f"{r['residual']:.2e} (target {args.tol:g}); {r['integrations']} solve_ivp calls, "
        f"{r['nfev']} rhs evaluations"
        + (f" of the variational system ({29 * r['nfev']} make_rhs calls)"
           if args.monodromy == "variational" else "")
    )
    print(f"max |mu| = {abs(mult[-1]):.12f} (gearsweep {ref['max_multiplier']:.12f})")
    print("multipliers by modulus:")
    for z in mult:
        print(f"  {z.real:+.12f} {z.imag:+.12f}i   |mu| = {abs(z):.12f}")
    print(
        f"time per refinement: {1e3 * best:.1f} ms (best of {max(1, args.repeat)}; CPU time "
        f"{1e3 * best_cpu:.1f} ms)"
    )
    ref_sorted = by_modulus(ref_mult)
    d_mult = max(abs(a - b) for a, b in zip(mult, ref_sorted))
    d_near = nearest_match_deviation(mult, ref_mult)
    d_point = float(np.max(np.abs(r["point"] - ref_point)))
    print(
        f"vs gearsweep: multipliers max |diff| = {d_mult:.2e} (sorted by modulus, real part"
        + ("" if d_near == d_mult else f"; nearest matching {d_near:.2e}")
        + f"), |max|mu| diff| = {abs(abs(mult[-1]) - ref['max_multiplier']):.2e}, orbit point "
        f"max |diff| = {d_point:.2e} (relative {d_point / np.max(np.abs(ref_point)):.2e})"
    )
    if args.rust_seconds is not None:
        print(
            f"shooting, omega_h = {args.omega:g}, period 1, guess offset {args.offset:g}: "
            f"gearsweep {1e3 * args.rust_seconds:.3f} ms ({args.rust_label}, criterion), SciPy "
            f"{1e3 * best:.1f} ms ({args.monodromy}, {r['iterations']} Newton iterations, "
            f"residual {r['residual']:.1e}): SciPy / gearsweep = {best / args.rust_seconds:.0f}x; "
            f"multipliers agree to {d_mult:.1e}"
        )
    if r["status"] != "converged":
        sys.exit(1)


if __name__ == "__main__":
    main()
