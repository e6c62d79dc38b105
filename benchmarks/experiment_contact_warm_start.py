"""Experiment, not a feature: would starting the contact splitting (``contact._splitting``) from
the previous evaluation's contact forces save far-field products? (docs/sd_scale_solve.md §7b)

    python benchmarks/experiment_contact_warm_start.py cold|warm N C NU STEPS [SOLVER_TOL]

Runs STEPS RK4 steps of the iterative path (lagged contacts, Ewald 1e-4 once per step,
solver_tol 1e-5 unless given, zeta = 1e-3) from benchmarks/bench_sparse.py's configuration with
touching pairs, on one core. ``cold`` is the shipped splitting, re-implemented here so that both
modes share one code path (the same iterates as ``contact._splitting``); ``warm`` starts from the
previous evaluation's forces on the pairs (i, j) found in both, with those contacts in the initial
active set (one full solve at the start instead of the shear solution). Prints the far-field
products, the CPU seconds, the mean eta and the mean number of active contacts. It patches the
modules at run time: a measurement, not code to import.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sparse import GAMMA, configuration  # noqa: E402

from monostress.sd import contact as C  # noqa: E402
from monostress.sd import simulate as S  # noqa: E402
from monostress.sd import solve_iterative as si  # noqa: E402
from monostress.sd import spec  # noqa: E402


def _split(system, jm, rel0, u_inf, b, nus, tangential, tol, max_sweeps, q0):
    """contact._splitting, started from q0 (None: from zero, the shipped method)."""
    p, m = len(b), jm.shape[0]
    tol = max(tol, C.CONTACT_TOL_PER_SOLVER_TOL * getattr(system, "solver_tol", 0.0))
    inset = np.zeros(p, dtype=bool)
    d0 = rows = None
    hist_q, hist_g = [], []
    build = q0 is not None and bool(np.any(q0[:p] > 0))
    if build:
        q = q0.copy()
        u = jm @ system.velocities(C.generalised_force(jm, q[:p], -q[p:] if tangential else None)) + u_inf
        inset |= q[:p] > 0
    else:
        q, u = np.zeros(m), rel0
    for outer in range(1, C.MAX_OUTER + 1):
        slack = -tol * max(1.0, float(np.max(np.abs(u[:p]))))
        grow = (~inset) & (u[:p] + b < slack)
        if grow.any() or build:
            build = False
            inset |= grow
            act = np.flatnonzero(inset)
            rows = np.concatenate([act, p + act]) if tangential else act
            ja = jm[rows]
            d0 = ja @ system.near_response(ja.T.toarray())
            d0 = 0.5 * (d0 + d0.T)
            hist_q, hist_g = [], []
        if rows is None:
            return q, 0
        act = np.flatnonzero(inset)
        qa = q[rows].copy()
        if C._pgs(d0, u[rows] - d0 @ qa, b[act], nus[act], tangential, tol, max_sweeps, qa) < 0:
            return q, -outer
        g = np.zeros(m)
        g[rows] = qa
        if not grow.any() and np.max(np.abs(g - q)) <= tol * max(float(np.max(np.abs(g))), 1e-300):
            return q, outer - 1
        q = C._anderson(hist_q, hist_g, q, g, nus, p, tangential)
        u = jm @ system.velocities(C.generalised_force(jm, q[:p], -q[p:] if tangential else None)) + u_inf
    return q, -C.MAX_OUTER


def main() -> int:
    mode, n, c, nu, steps = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
    solver_tol = float(sys.argv[6]) if len(sys.argv) > 6 else 1e-5
    if mode not in ("cold", "warm"):
        raise SystemExit("mode must be cold or warm")
    previous: dict = {}
    current: dict = {}
    products = [0]
    shipped_solve, shipped_matvec = C.solve_contacts, si.IterativeSystem._matvec

    def solve_contacts(system, ct, *args, **kwargs):
        current["ct"] = ct
        return shipped_solve(system, ct, *args, **kwargs)

    def splitting(system, jm, rel0, u_inf, b, nus, tangential, tol, max_sweeps):
        ct, p = current["ct"], len(b)
        keys = list(zip(ct.i.tolist(), ct.j.tolist()))
        q0 = None
        if mode == "warm" and previous:
            q0 = np.zeros(jm.shape[0])
            for a, key in enumerate(keys):
                if key in previous:
                    q0[a] = previous[key][0]
                    if tangential:
                        q0[p + a] = previous[key][1]
            if tangential:
                bound = np.where(np.isinf(nus), np.inf, nus * q0[:p])
                q0[p:] = np.clip(q0[p:], -bound, bound)
        q, sweeps = _split(system, jm, rel0, u_inf, b, nus, tangential, tol, max_sweeps, q0)
        previous.clear()
        previous.update({key: (q[a], q[p + a] if tangential else 0.0) for a, key in enumerate(keys) if q[a] > 0})
        return q, sweeps

    def matvec(self, xs):
        products[0] += 1
        return shipped_matvec(self, xs)

    C.solve_contacts = S.solve_contacts = solve_contacts
    C._splitting = splitting
    si.IterativeSystem._matvec = matvec
    s = spec.SETTINGS.validate({"solver": "iterative", "contact": "lagged", "ewald_tol": 1e-4, "far_field_every": 1,
                                "solver_tol": solver_tol, "discard": 0.0, "block": 0.005 * steps})
    pos, _ = configuration(n, c)
    t0 = time.process_time()
    out = S.run(S.Model(n, c, 1e-3, nu, s), pos, steps, gamma0=GAMMA)
    print(f"{mode}: N = {n}, c = {c:g}, nu = {nu:g}, {steps} steps, solver_tol {solver_tol:g}: {products[0]} far-field "
          f"products, {time.process_time() - t0:.1f} CPU s, mean eta {out.steps['eta'].mean():.6f}, mean contacts "
          f"{out.steps['contacts'].mean():.2f}, contact solves not converged {out.summary['contact_nonconverged']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
