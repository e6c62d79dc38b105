"""Under-relaxed projected Gauss-Seidel and the fixed-bound fallback in dense frictional cells
(settings ``friction_relaxation``, ``friction_fallback``; docs/sd_scale_solve.md section 5): the
same steps from a run's checkpoint with each variant, in one process, alternating, one core.

    git show c558a1e:results/beyond/store/checkpoints/sd/60cf6f0f250df0a2d7154d7020c168e8.npz > ck.npz
    python benchmarks/bench_friction_relaxation.py ck.npz [--steps 30] [--relax 1,0.5] [--fallback none,tresca]
        [--rounds 2]

(that checkpoint: N = 400, c = 0.65, zeta = 1e-3, nu = 10, lagged contacts, the dense regime's
settings, at strain 3). Prints per run: CPU seconds, far-field products, contact solves and
those not converged, mean eta of the steps; then each variant's CPU time as a ratio to the
first. Trajectories part after the first solve that differs, so eta agrees only statistically.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from monostress.sd import simulate as sim  # noqa: E402
from monostress.sd import spec  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sparse import count_far_field_products  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--relax", default="1,0.5")
    ap.add_argument("--fallback", default="none")
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    with np.load(a.checkpoint) as z:
        sig = json.loads(str(z["signature"]))
        pos, gamma, strain = z["pos"].copy(), float(z["gamma"]), float(z["time"])
    base = {k: v for k, v in sig.items() if k in spec.SETTINGS.names
            and k not in ("friction_relaxation", "friction_fallback")}
    products = count_far_field_products()
    variants = [(float(r), f) for r in a.relax.split(",") for f in a.fallback.split(",")]
    print(f"N = {sig['n']}, c = {sig['c']}, zeta = {sig['zeta']}, nu = {sig['nu']}, {sig['contact']} contacts, "
          f"from strain {strain:.3g}, {a.steps} steps; load average {os.getloadavg()[0]:.2f}")
    cpu = {v: [] for v in variants}
    for rnd in range(a.rounds):
        for v in (variants if rnd % 2 == 0 else variants[::-1]):
            r, fallback = v
            s = spec.SETTINGS.validate({**base, "friction_relaxation": r, "friction_fallback": fallback})
            model = sim.Model(sig["n"], sig["c"], sig["zeta"], sig["nu"], s)
            products[0] = 0
            t0 = time.process_time()
            with threadpool_limits(1):
                out = sim.run(model, pos, a.steps, gamma0=gamma)
            cpu[v].append(time.process_time() - t0)
            sm = out.summary
            print(f"  relax {r:g}, fallback {fallback}: {cpu[v][-1]:6.1f} CPU s, {products[0]} far-field products, "
                  f"contact solves {sm['contact_solves']:.0f}, not converged "
                  f"{sm['contact_solves_nonconverged']:.0f}, mean eta {out.steps['eta'].mean():.4f}", flush=True)
    ref = sum(cpu[variants[0]])
    for v in variants:
        print(f"relax {v[0]:g}, fallback {v[1]}: CPU x{sum(cpu[v]) / ref:.2f} of relax {variants[0][0]:g}, "
              f"fallback {variants[0][1]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
