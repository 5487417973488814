#!/usr/bin/env python3
"""The SciPy side of scripts/compare-peers.sh, and the driver that compares all peers.

For each meshing frequency omega_h it runs, side by side in this one invocation:
  * the Rust peer binary (scripts/peers/ode_solvers_peer): gearsweep's own DOP853 and the
    ode_solvers crate's Dop853 on BevelGear's right-hand side (timed inside that process);
  * SciPy's solve_ivp(method="DOP853") with a plain Python right-hand side written from
    /work/shared/reference/MODEL.md (independent of the Rust code; it takes only the parameter
    values and the fitted backlash polynomial from the Rust peer's `model` line);
on the same workload: the `paper` preset from the zero state, N transient + M recorded forcing
periods, stroboscopic points at tau_k = k T, the same rtol/atol (the Rust peer scales
ode_solvers' by sqrt(14/15) on its 15-component autonomous form, so that its error norm is
gearsweep's; --nominal-tolerance turns that off). It checks that the recorded Poincare points
agree, prints per-point times and their ratios, and the step counts that show the tolerances
equal: gearsweep's DOP853 in one call takes ode_solvers' accepted and rejected steps.

    python3 scipy_peer.py --peer-bin PATH [--omega 1.5,1.96] [--transient 200] [--record 64]
                          [--rtol 1e-10] [--atol 1e-10] [--repeat 1] [--scipy-repeat 2] [--rhs scalar|numpy]
"""

import argparse
import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from sections import deviation, distinct_points, peer_output


def make_rhs(p, omega_h, style):
    """The 7-DOF bevel gear model of MODEL.md as a Python function f(t, y).

    State y = (x_p, y_p, z_p, x_g, y_g, z_g, x_n, and their velocities). For the six support
    translations q_i:  q_i'' = -2 zeta_i q_i' - s_i 2 zetah_i d_i x_n' - k_i q_i - s_i kh_i g(x_n)
    (coupling as printed, constant kh), and the mesh equation
    x_n'' = f(tau) - 2 zeta_h c6 x_n' - k(tau) c6 g(x_n) - sum_i m_i q_i''.
    """
    c = p["c"]
    s = [1.0, -1.0, -1.0, -1.0, 1.0, 1.0]
    d = [c[3], c[4], c[5], c[3], c[4], c[5]]
    zh = [p["zeta_hp"]] * 3 + [p["zeta_hg"]] * 3
    kh = [p["k_hp"]] * 3 + [p["k_hg"]] * 3
    m = [-c[0], c[1], c[2], c[0], -c[1], -c[2]]
    zeta, kq = p["zeta"], p["k"]
    b, a = p["b"], p["poly"]
    if a is None:
        raise SystemExit("scipy_peer: the Rust peer reported no polynomial backlash")
    kap = [(l + 1, p["kappa"][l], p["phi"][l]) for l in range(5) if p["kappa"][l] != 0.0]
    eps = [
        (l + 1, p["epsilon"][l] * ((l + 1) * omega_h) ** 2, p["phi_e"][l])
        for l in range(5)
        if p["epsilon"][l] != 0.0
    ]
    f_pm, f_pv, w_f = p["f_pm"], p["f_pv"], p["omega_f"]
    zeta_h, c6 = p["zeta_h"], c[5]

    def backlash(x):
        u = x / b
        u2 = u * u
        return b * u * (a[0] + u2 * (a[1] + u2 * (a[2] + u2 * a[3])))

    def forcing(t):
        th = omega_h * t
        k = 1.0 + sum(kl * math.cos(l * th + ph) for l, kl, ph in kap)
        f = f_pm + f_pv * math.cos(w_f * t) + sum(el * math.cos(l * th + ph) for l, el, ph in eps)
        return k, f

    if style == "scalar":

        def rhs(t, y):
            kt, f = forcing(t)
            g = backlash(y[6])
            vn = y[13]
            acc = [
                -2.0 * zeta[i] * y[7 + i]
                - s[i] * 2.0 * zh[i] * d[i] * vn
                - kq[i] * y[i]
                - s[i] * kh[i] * g
                for i in range(6)
            ]
            xnn = f - 2.0 * zeta_h * c6 * vn - kt * c6 * g - sum(m[i] * acc[i] for i in range(6))
            return [y[7], y[8], y[9], y[10], y[11], y[12], y[13]] + acc + [xnn]

        return rhs

    # The numpy version a researcher would typically write: vectors for the six supports.
    s_, d_, zh_, kh_, m_ = map(np.array, (s, d, zh, kh, m))
    z2, kq_ = 2.0 * np.array(zeta), np.array(kq)
    out = np.empty(14)

    def rhs_np(t, y):
        kt, f = forcing(t)
        g = backlash(y[6])
        vn = y[13]
        acc = -z2 * y[7:13] - s_ * 2.0 * zh_ * d_ * vn - kq_ * y[0:6] - s_ * kh_ * g
        out[0:7] = y[7:14]
        out[7:13] = acc
        out[13] = f - 2.0 * zeta_h * c6 * vn - kt * c6 * g - m_ @ acc
        return out.copy()

    return rhs_np


def run_scipy(p, omega_h, n_tr, n_rec, rtol, atol, style):
    period = 2.0 * math.pi / omega_h
    rhs = make_rhs(p, omega_h, style)
    t_eval = np.array([k * period for k in range(n_tr + 1, n_tr + n_rec + 1)])
    start = time.perf_counter()
    sol = solve_ivp(
        rhs,
        (0.0, (n_tr + n_rec) * period),
        np.zeros(14),
        method="DOP853",
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
    )
    seconds = time.perf_counter() - start
    if not sol.success:
        raise SystemExit(f"scipy_peer: solve_ivp failed at omega_h = {omega_h}: {sol.message}")
    return {
        "impl": "scipy",
        "seconds": seconds,
        "rhs_evals": int(sol.nfev),
        "accepted": None,
        "points": sol.y.T.copy(),
    }


def run_rust(args, omega_h):
    cmd = [
        "--omega", repr(omega_h),
        "--transient", str(args.transient),
        "--record", str(args.record),
        "--rtol", repr(args.rtol),
        "--atol", repr(args.atol),
        "--repeat", str(args.repeat),
        "--free-run",
    ]
    if args.nominal_tolerance:
        cmd.append("--nominal-tolerance")
    model, runs = peer_output(args.peer_bin, cmd)
    if model is None:
        raise SystemExit(f"{args.peer_bin}: printed no model record")
    return model, runs


def flat(points):
    """A run's points as the flat list of components `sections` works on."""
    return np.asarray(points, dtype=float).ravel().tolist()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--peer-bin", required=True)
    ap.add_argument("--omega", default="1.5,1.96")
    ap.add_argument("--transient", type=int, default=200)
    ap.add_argument("--record", type=int, default=64)
    ap.add_argument("--rtol", type=float, default=1e-10)
    ap.add_argument("--atol", type=float, default=1e-10)
    ap.add_argument("--repeat", type=int, default=1, help="Rust runs per point (best is kept)")
    ap.add_argument("--scipy-repeat", type=int, default=2, help="SciPy runs per point (best is kept)")
    ap.add_argument("--rhs", choices=["scalar", "numpy"], default="scalar")
    ap.add_argument("--tol", type=float, default=1e-6, help="agreement threshold (relative)")
    ap.add_argument(
        "--nominal-tolerance",
        action="store_true",
        help="ode_solvers at the nominal rtol/atol on its 15-component autonomous form, not at "
        "the tolerances that match its error norm to gearsweep's",
    )
    args = ap.parse_args()
    omegas = [float(w) for w in args.omega.split(",")]

    print(
        f"workload: paper preset from rest, {args.transient} transient + {args.record} recorded "
        f"periods, rtol = {args.rtol:g}, atol = {args.atol:g}; SciPy rhs: {args.rhs}"
    )
    header = (
        f"{'omega_h':>7}  {'impl':<12}{'time/point':>12}{'rhs evals':>11}{'steps':>8}"
        f"{'ns/eval':>9}{'vs gearsweep':>14}{'max rel dev':>13}"
    )
    print(header)
    failures = []
    for w in omegas:
        # Best of several runs of each, the Rust runs before and after SciPy's: on a shared
        # machine the least disturbed run of each is the fair comparison.
        model, runs = run_rust(args, w)
        scipy_runs = [
            run_scipy(model, w, args.transient, args.record, args.rtol, args.atol, args.rhs)
            for _ in range(max(1, args.scipy_repeat))
        ]
        runs["scipy"] = min(scipy_runs, key=lambda r: r["seconds"])
        _, again = run_rust(args, w)
        for name, r in again.items():
            runs[name]["seconds"] = min(runs[name]["seconds"], r["seconds"])
        gs = runs["gearsweep"]
        ref = flat(gs["points"])
        n_distinct = distinct_points(ref, gs["dim"])
        periodic = n_distinct < args.record
        for name in ("gearsweep", "ode_solvers", "scipy"):
            r = runs[name]
            dev = deviation(flat(r["points"]), ref) if name != "gearsweep" else 0.0
            ratio = r["seconds"] / gs["seconds"]
            steps = "-" if r["accepted"] is None else str(r["accepted"])
            ns = 1e9 * r["seconds"] / r["rhs_evals"]
            print(
                f"{w:7.3f}  {name:<12}{1e3 * r['seconds']:10.2f}ms{r['rhs_evals']:11d}{steps:>8}"
                f"{ns:9.0f}{ratio:13.2f}x{dev:13.2e}"
            )
            if name != "gearsweep" and periodic and not dev <= args.tol:
                failures.append(f"omega_h = {w}: {name} deviates by {dev:.2e} > {args.tol:g}")
        free, os_run = runs["gearsweep_free"], runs["ode_solvers"]
        same = (free["accepted"], free["rejected"]) == (os_run["accepted"], os_run["rejected"])
        print(
            f"         ode_solvers at rtol, atol x {os_run['tol_factor']:.4f}; "
            f"accepted/rejected steps: ode_solvers {os_run['accepted']}/{os_run['rejected']}, "
            f"gearsweep in one call {free['accepted']}/{free['rejected']} "
            f"({'the same step sequence' if same else 'different step sequences'}), gearsweep "
            f"landing on every section time {gs['accepted']}/{gs['rejected']}"
        )
        if periodic:
            print(
                f"         {n_distinct} distinct points among {args.record} recorded (periodic or "
                f"settling): the points must agree to {args.tol:g}"
            )
        else:
            print(
                "         no point repeats within the record (quasi-periodic or chaotic): nearby "
                "trajectories separate, so the points are not required to agree"
            )
    if failures:
        print("DISAGREEMENT:\n  " + "\n  ".join(failures))
        sys.exit(1)
    print("the points agree wherever the response repeats")


if __name__ == "__main__":
    main()
