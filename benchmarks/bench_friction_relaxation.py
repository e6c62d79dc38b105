"""Under-relaxed projected Gauss-Seidel in dense frictional cells (setting ``friction_relaxation``;
docs/sd_scale_solve.md section 5): the same steps from a run's checkpoint with each relaxation,
in one process, alternating, one core.

    git show c558a1e:results/beyond/store/checkpoints/sd/60cf6f0f250df0a2d7154d7020c168e8.npz > ck.npz
    python benchmarks/bench_friction_relaxation.py ck.npz [--steps 30] [--relax 1,0.5] [--rounds 2]

(that checkpoint: N = 400, c = 0.65, zeta = 1e-3, nu = 10, lagged contacts, the dense regime's
settings, at strain 3). Prints per run: CPU seconds, far-field products, contact solves and
those not converged, mean eta of the steps; then each relaxation's CPU time as a ratio to the
first. Trajectories part after the first solve that differs, so eta agrees only statistically.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

from threadpoolctl import threadpool_limits  # noqa: E402

from monostress.sd import simulate as sim  # noqa: E402
from monostress.sd import spec  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sparse import checkpoint_benchmark, count_far_field_products  # noqa: E402


def main() -> int:
    a, sig, pos, gamma, strain = checkpoint_benchmark(__doc__, 30, "--relax", "1,0.5")
    base = {k: v for k, v in sig.items() if k in spec.SETTINGS.names and k != "friction_relaxation"}
    products = count_far_field_products()
    relaxations = [float(r) for r in a.relax.split(",")]
    print(f"N = {sig['n']}, c = {sig['c']}, zeta = {sig['zeta']}, nu = {sig['nu']}, {sig['contact']} contacts, "
          f"from strain {strain:.3g}, {a.steps} steps; load average {os.getloadavg()[0]:.2f}")
    cpu = {r: [] for r in relaxations}
    for rnd in range(a.rounds):
        for r in (relaxations if rnd % 2 == 0 else relaxations[::-1]):
            s = spec.SETTINGS.validate({**base, "friction_relaxation": r})
            model = sim.Model(sig["n"], sig["c"], sig["zeta"], sig["nu"], s)
            products[0] = 0
            t0 = time.process_time()
            with threadpool_limits(1):
                out = sim.run(model, pos, a.steps, gamma0=gamma)
            cpu[r].append(time.process_time() - t0)
            sm = out.summary
            print(f"  relax {r:g}: {cpu[r][-1]:6.1f} CPU s, {products[0]} far-field products, contact solves "
                  f"{sm['contact_solves']:.0f}, not converged {sm['contact_solves_nonconverged']:.0f}, mean eta "
                  f"{out.steps['eta'].mean():.4f}", flush=True)
    ref = sum(cpu[relaxations[0]])
    for r in relaxations:
        print(f"relax {r:g}: CPU x{sum(cpu[r]) / ref:.2f} of relax {relaxations[0]:g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
