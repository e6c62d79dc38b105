"""Is the stress of a frictional configuration unique? (docs/sd_scale_solve.md section 5, "Why
friction cycles"). Steps a run on from one of its checkpoints with the run's own settings and, at
every evaluation, solves the same contact problem (same system, same candidates) twice more:
with the other friction solver (plain <-> cascade) and with the run's solver started from zero
forces instead of the previous evaluation's. Where two of the three solves converge, their
stresses are two solutions of the same complementarity problem; the script reports how often
they differ and by how much, in eta and N1 (the trajectory follows the run's own solves).

    git show ee90ff7^:results/beyond/store/checkpoints/sd/00ed9877c401dbf3fe3b6b6e2620131c.npz > ck.npz
    python scripts/friction_nonunique.py ck.npz [--steps 10] [--friction-solver cascade] [--nu 0.5]

(that checkpoint: N = 400, c = 0.72, zeta = 1e-3, nu = 10, plain Gauss-Seidel, at strain 14).
``--nu 0.5`` is the control: the same configuration with a friction coefficient at which every
contact meets the uniqueness condition nu |D_nt| < D_nn, so the spread between the solves is
what the solver's tolerance leaves (at nu = 0 the solve ignores its start: no test at all).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

from monostress.sd import checkpoint, spec
from monostress.sd import simulate as sim

#: Two converged solutions whose eta differ by less than this (relative) count as the same: ten
#: times the largest spread of the control at nu = 0.5 (where every contact meets the uniqueness
#: condition), 1.7e-5 at the c = 0.72 checkpoint above (the contact solve's tolerance).
SAME = 1e-4


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--friction-solver", choices=spec.FRICTION_SOLVERS, default=None,
                    help="the run's friction_solver instead of its own")
    ap.add_argument("--nu", type=float, default=None, help="friction coefficient (> 0) instead of the "
                                                            "run's (0.5: the control)")
    a = ap.parse_args()
    with np.load(a.checkpoint) as z:
        sig, at, given = checkpoint.configuration(z)
    nu = sig["nu"] if a.nu is None else a.nu
    if nu <= 0:
        print("--nu: must be > 0 (without friction the contact problem has one solution and the solve "
              "ignores its start, so there is nothing to compare)", file=sys.stderr)
        return 2
    if a.friction_solver:
        given["friction_solver"] = a.friction_solver
    s = spec.SETTINGS.validate(given)
    own = s.friction_solver
    other = "cascade" if own == "plain" else "plain"
    model = sim.Model(sig["n"], sig["c"], sig["zeta"], nu, s)
    solve, result = sim.solve_contacts, sim.result
    pending: list = []
    rows: list = []          # per evaluation: [(label, converged, eta, n1), ...]

    def solve_contacts(system, ct, *args, **kw):
        sol = solve(system, ct, *args, **kw)
        pending[:] = [("run", sol), ("other", solve(system, ct, *args, **{**kw, "friction_solver": other})),
                      ("zero start", solve(system, ct, *args, **{**kw, "start": None}))]
        return sol

    def result_(system, pos, box, f, dipole=None, *args, **kw):
        res = result(system, pos, box, f, dipole, *args, **kw)
        if pending and len(pending[0][1].contacts):
            row = []
            for label, sol in pending:
                r = res if label == "run" else result(system, pos, box, sol.force, sol.dipole)
                row.append((label, sol.sweeps >= 0, r.eta, r.n1))
            rows.append(row)
        pending.clear()
        return res

    sim.solve_contacts, sim.result = solve_contacts, result_
    t0 = time.process_time()
    with threadpool_limits(1):
        sim.run(model, at.pos, a.steps, gamma0=at.gamma)
    print(f"N = {sig['n']}, c = {sig['c']}, zeta = {sig['zeta']}, nu = {nu:g}, from strain {at.time:.3g}: "
          f"{a.steps} steps, {len(rows)} evaluations with contacts; the run's solver {own!r} against "
          f"{other!r} and a zero start ({time.process_time() - t0:.0f} s of CPU)")
    conv = np.array([[c for _, c, _, _ in row] for row in rows], bool).reshape(-1, 3)
    print(f"  converged: run {conv[:, 0].sum()}, {other} {conv[:, 1].sum()}, zero start {conv[:, 2].sum()} "
          f"of {len(rows)}")
    d_eta, d_n1, distinct = [], [], 0
    for row in rows:
        ok = [(e, n) for _, c, e, n in row if c]
        if len(ok) < 2:
            continue
        etas = np.array([e for e, _ in ok])
        n1s = np.array([n for _, n in ok])
        spread = float(etas.max() - etas.min()) / float(np.abs(etas).mean())
        d_eta.append(spread)
        d_n1.append(float(n1s.max() - n1s.min()))
        distinct += spread > SAME
    if not d_eta:
        print("  no evaluation with two converged solves")
        return 0
    d_eta, d_n1 = np.array(d_eta), np.array(d_n1)
    print(f"  evaluations with at least two converged solves: {len(d_eta)}; with distinct solutions "
          f"(eta apart by more than {SAME:g} relative): {distinct}")
    print(f"  spread of eta (max - min) / mean over the converged solves: median {np.median(d_eta):.2e}, "
          f"mean {d_eta.mean():.2e}, largest {d_eta.max():.2e}")
    print(f"  spread of N1 (max - min): median {np.median(d_n1):.3g}, mean {d_n1.mean():.3g}, largest {d_n1.max():.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
