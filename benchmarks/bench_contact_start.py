"""Does the contact solve's start from the previous evaluation's forces pay? (docs/sd_scale_solve.md
section 5, "Start")

    python benchmarks/bench_contact_start.py [--n 400] [--c 0.7] [--nu 10] [--steps 8]
        [--solver-tol 1e-5] [--contact lagged] [--far-field fast|paper]

The same run twice on the iterative path, one core, from benchmarks/bench_sparse.py's
configuration with touching pairs: ``cold`` (every contact solve starts from zero forces) and
``carried`` (from the previous evaluation's, ``Model.carry``; what runs with friction do).
``--far-field fast``: Ewald 1e-4 once per step (the dense regime's), ``paper``: 1e-8 at every
RK4 stage. Prints far-field products, GMRES iterations, CPU seconds, mean eta and contacts.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sparse import GAMMA, ZETA, configuration, count_far_field_products  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from monostress.sd import simulate as sim  # noqa: E402
from monostress.sd import spec  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--c", type=float, default=0.7)
    ap.add_argument("--nu", type=float, default=10.0)
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--solver-tol", type=float, default=1e-5)
    ap.add_argument("--contact", default="lagged", choices=spec.COMPLEMENTARITY)
    ap.add_argument("--far-field", default="fast", choices=("fast", "paper"))
    a = ap.parse_args()
    far = {"ewald_tol": 1e-4, "far_field_every": 1} if a.far_field == "fast" else {}
    s = spec.SETTINGS.validate({"solver": "iterative", "contact": a.contact, "solver_tol": a.solver_tol,
                                "discard": 0.0, "block": 0.005 * a.steps, **far})
    pos, _ = configuration(a.n, a.c)
    products = count_far_field_products()
    print(f"N = {a.n}, c = {a.c:g}, nu = {a.nu:g}, {a.steps} steps, contact {a.contact}, solver_tol "
          f"{a.solver_tol:g}, far field {a.far_field}; load average {os.getloadavg()[0]:.2f}")
    for mode in ("cold", "carried"):
        model = sim.Model(a.n, a.c, ZETA, a.nu, s)
        model.carry = model.carry and mode == "carried"
        products[0] = 0
        t0 = time.process_time()
        with threadpool_limits(1):
            out = sim.run(model, pos, a.steps, gamma0=GAMMA)
        sm = out.summary
        print(f"{mode:>8}: {products[0]} far-field products, GMRES {sm['solver_iters_mean']:.1f} per solve, "
              f"{time.process_time() - t0:.1f} CPU s, mean eta {out.steps['eta'].mean():.6f}, mean contacts "
              f"{out.steps['contacts'].mean():.2f}, contact solves not converged {sm['contact_nonconverged']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
