"""What solver_tol costs and changes on the iterative path (docs/tradeoffs.md section 7a).

    python benchmarks/bench_solver_tol.py [--n 100] [--c 0.6] [--nu 10] [--strain 2]

One core (thread variables set to 1 before numpy loads). The same short run (seed 1, from the
random start; the fast preset's dt 0.04, lagged contacts and far field, Ewald 1e-4 once per
step) on the dense path and on the iterative path at solver_tol 1e-8, 1e-6, 1e-5 and 1e-4. The
dense path solves exactly, and its contact solve runs to its own tolerance; on the iterative
path the contact tolerance is max(1e-10, 10 solver_tol) (docs/sd_scale_solve.md section 5).
Printed per route: the mean of eta over the steps and its relative difference from the dense
route, the largest per-step relative difference over the first 10 steps and over the run (the
trajectories are chaotic: late steps separate by more than the tolerances), the mean number
of active contacts, the pair corrections of push_apart, and the CPU seconds.
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

TOLS = (1e-8, 1e-6, 1e-5, 1e-4)
SETTINGS = {"dt": 0.04, "contact": "lagged", "ewald_tol": 1e-4, "far_field_every": 1}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--c", type=float, default=0.6)
    ap.add_argument("--nu", type=float, default=10.0)
    ap.add_argument("--zeta", type=float, default=1e-3)
    ap.add_argument("--strain", type=float, default=2.0)
    a = ap.parse_args()
    from monostress.sd.simulate import simulate

    def run(**kw):
        t0 = time.process_time()
        out = simulate(a.c, a.zeta, a.nu, n=a.n, strain=a.strain, seed=1, discard=0.0, block=a.strain / 2,
                       **SETTINGS, **kw)
        return out, time.process_time() - t0

    print(f"N = {a.n}, c = {a.c:g}, nu = {a.nu:g}, zeta = {a.zeta:g}, {a.strain:g} strain units; "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'route':>16} {'mean eta':>10} {'vs dense':>10} {'10 steps':>9} {'whole run':>9} {'contacts':>8} "
          f"{'pushed':>7} {'CPU s':>6}")
    with threadpool_limits(1):
        ref, cpu = run(solver="dense")
        rows = [("dense", ref, cpu)] + [(f"iterative {t:g}", *run(solver="iterative", solver_tol=t)) for t in TOLS]
    eta0 = ref.steps["eta"]
    for name, out, cpu in rows:
        eta = out.steps["eta"]
        dev = np.abs(eta / eta0 - 1.0)
        print(f"{name:>16} {eta.mean():>10.5f} {eta.mean() / eta0.mean() - 1:>10.2e} {dev[:10].max():>9.1e} "
              f"{dev.max():>9.1e} {out.steps['contacts'].mean():>8.2f} {out.summary['overlap_corrections']:>7} "
              f"{cpu:>6.1f}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
