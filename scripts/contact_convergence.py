"""How the scalable contact solve converges along a run (docs/sd_scale_solve.md section 5):
steps a run on from one of its checkpoints and reports, for every contact solve, the outer
iterations of the splitting and, for those that did not converge, how (the local PGS, or the
outer iteration stagnating) and the last relative changes between iterates; with friction, how
many contacts of each local problem break the local uniqueness condition nu |D_nt| < D_nn, and
whether a failed local PGS converges when started again from zero forces (a diagnostic: the
run goes on with the failed solve's forces, as every run does).

    git show c558a1e:results/beyond/store/checkpoints/sd/60cf6f0f250df0a2d7154d7020c168e8.npz > ck.npz
    python scripts/contact_convergence.py ck.npz [--steps 30] [--max-outer 300] [--max-sweeps 20000]
        [--friction-solver cascade]

(that checkpoint: N = 400, c = 0.65, zeta = 1e-3, nu = 10 at strain 3; any run's checkpoint works,
and a run's friction_relaxation comes with its signature).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from monostress.sd import checkpoint, contact, spec
from monostress.sd import simulate as sim


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--max-outer", type=int, default=contact.MAX_OUTER)
    ap.add_argument("--friction-solver", choices=spec.FRICTION_SOLVERS, default=None,
                    help="the setting friction_solver instead of the run's own")
    ap.add_argument("--max-sweeps", type=int, default=None, help="PGS sweeps per local solve (default: "
                                                                  "solve_contacts' 1000)")
    a = ap.parse_args()
    with np.load(a.checkpoint) as z:
        sig, at, given = checkpoint.configuration(z)
    pos, gamma, strain = at.pos, at.gamma, at.time
    if a.friction_solver:
        given["friction_solver"] = a.friction_solver
    s = spec.SETTINGS.validate(given)
    model = sim.Model(sig["n"], sig["c"], sig["zeta"], sig["nu"], s)
    contact.MAX_OUTER = a.max_outer
    solves, changes = [], []
    mix, split, pgs, solve_local = contact._anderson, contact._splitting, contact._pgs, contact._local_solve

    def anderson(hq, hg, q, g, *rest):
        changes.append(float(np.max(np.abs(g - q)) / max(float(np.max(np.abs(g))), 1e-300)))
        return mix(hq, hg, q, g, *rest)

    def splitting(*args, **kw):
        changes.clear()
        q, outer = split(*args, **kw)
        solves.append((outer, len(args[3]), list(changes)))
        return q, outer

    locals_, failed_locals = [], []

    def local(d, u0, b, nu, tangential, tol, max_sweeps, q, relax=1.0, solver="plain"):
        start = q.copy()
        sweeps = solve_local(d, u0, b, nu, tangential, tol, a.max_sweeps or max_sweeps, q, relax, solver)
        if tangential:
            # a contact's own 2 x 2 problem has one solution for every load only if
            # nu |D_nt| < D_nn (docs/sd_scale_solve.md section 5, "Why friction cycles")
            p = len(b)
            ratio = nu * np.abs(d[np.arange(p), p + np.arange(p)]) / np.diag(d)[:p]
            loses = float(np.mean(ratio[nu > 0] >= 1.0)) if np.any(nu > 0) else 0.0
            locals_.append(loses)
            if sweeps < 0:
                cold = np.zeros_like(q)
                again = pgs(d, u0, b, nu, tangential, tol, a.max_sweeps or max_sweeps, cold, relax)
                failed_locals.append((p, loses, float(np.max(ratio)), bool(np.any(start)), again))
        return sweeps

    contact._anderson, contact._splitting, contact._local_solve = anderson, splitting, local
    t0, c0 = time.perf_counter(), time.process_time()
    with threadpool_limits(1):
        out = sim.run(model, pos, a.steps, gamma0=gamma)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    outer = np.array([o for o, _, _ in solves])
    failed = outer < 0
    stalled = outer == -a.max_outer
    print(f"N = {sig['n']}, c = {sig['c']}, zeta = {sig['zeta']}, nu = {sig['nu']}, {sig['contact']} contacts, "
          f"from strain {strain:.3g}: {a.steps} steps in {wall:.0f} s, MAX_OUTER = {a.max_outer}, PGS sweeps "
          f"{a.max_sweeps or 1000}, friction_solver {s.friction_solver}; CPU {cpu:.0f} s")
    print(f"contact solves {len(solves)}, not converged {int(failed.sum())} ({int(stalled.sum())} at MAX_OUTER, "
          f"{int((failed & ~stalled).sum())} in the local PGS); first-stage count contact_nonconverged = "
          f"{out.summary['contact_nonconverged']}; outer iterations of the converged: mean "
          f"{np.abs(outer[~failed]).mean() if (~failed).any() else float('nan'):.1f}")
    if locals_:
        print(f"local problems {len(locals_)}: contacts with friction that break nu |D_nt| < D_nn, mean "
              f"{np.mean(locals_):.2f} (largest {max(locals_):.2f}); local PGS failures {len(failed_locals)}")
    for p, loses, top, warm, again in failed_locals:
        print(f"  local PGS failed: {p} contacts, {loses:.2f} break the condition (largest nu |D_nt| / D_nn "
              f"{top:.2f}), {'warm' if warm else 'cold'} start; from zero: "
              + (f"converged in {again} sweeps" if again > 0 else "fails too"))
    for o, p, ch in solves:
        if o < 0:
            tail = " ".join(f"{x:.1e}" for x in ch[-6:])
            print(f"  not converged at outer {-o:3d}, {p} candidate contacts; last changes {tail}; "
                  f"smallest {min(ch) if ch else float('nan'):.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
