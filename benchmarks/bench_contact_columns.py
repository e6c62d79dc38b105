"""The scalable contact solve's near-field response K0 J^T with and without keeping the columns
already solved when the active set grows (``contact._near_columns``; docs/sd_scale_solve.md
section 5): the same steps from a run's checkpoint, in one process, alternating, one core.

    git show c558a1e:results/beyond/store/checkpoints/sd/60cf6f0f250df0a2d7154d7020c168e8.npz > ck.npz
    python benchmarks/bench_contact_columns.py ck.npz [--steps 10] [--nu 0,10] [--rounds 2]

(that checkpoint: N = 400, c = 0.65, zeta = 1e-3, nu = 10, lagged contacts, the dense regime's
settings, at strain 3; ``--nu`` runs it with other friction coefficients). The twin without the
cache solves every column of every growth again (what the code did before). Prints per run: CPU
seconds, columns solved and the CPU seconds spent solving them; checks that both give the same bits; then the CPU ratio.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from monostress.sd import contact, spec  # noqa: E402
from monostress.sd import simulate as sim  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sparse import checkpoint_benchmark  # noqa: E402


def every_column(system, jm, rows, solved):
    """The twin: K0 J_rows^T solved afresh for every row at every growth."""
    return system.near_response(jm[rows].T.toarray())


def main() -> int:
    a, sig, pos, gamma, strain = checkpoint_benchmark(__doc__, 10, "--nu", "0,10")
    print(f"N = {sig['n']}, c = {sig['c']}, zeta = {sig['zeta']}, {sig['contact']} contacts, from strain "
          f"{strain:.3g}, {a.steps} steps; load average {os.getloadavg()[0]:.2f}")
    cached = contact._near_columns
    columns = [0, 0.0]          # columns solved, CPU seconds inside the near-field columns

    def counting(impl):
        def near_columns(system, jm, rows, solved):
            before = len(solved)
            t0 = time.process_time()
            out = impl(system, jm, rows, solved)
            columns[1] += time.process_time() - t0
            columns[0] += len(rows) if impl is every_column or len(rows) <= 2 else len(solved) - before
            return out
        return near_columns

    for nu in (float(x) for x in a.nu.split(",")):
        base = {k: v for k, v in sig.items() if k in spec.SETTINGS.names}
        if nu == 0.0:
            base.pop("friction_relaxation", None)
        s = spec.SETTINGS.validate(base)
        cpu = {"every column": [], "new columns only": []}
        inside = {name: [] for name in cpu}
        eta = {}
        for rnd in range(a.rounds):
            order = list(cpu) if rnd % 2 == 0 else list(cpu)[::-1]
            for name in order:
                contact._near_columns = counting(every_column if name == "every column" else cached)
                model = sim.Model(sig["n"], sig["c"], sig["zeta"], nu, s)
                columns[0], columns[1] = 0, 0.0
                t0 = time.process_time()
                with threadpool_limits(1):
                    out = sim.run(model, pos, a.steps, gamma0=gamma)
                cpu[name].append(time.process_time() - t0)
                inside[name].append(columns[1])
                eta[name] = out.steps["eta"].copy()
                print(f"  nu = {nu:g}, {name:17s}: {cpu[name][-1]:7.1f} s CPU, {columns[0]:6d} columns solved in "
                      f"{columns[1]:5.2f} s")
        contact._near_columns = cached
        same = np.array_equal(eta["every column"], eta["new columns only"])
        ratio = min(cpu["new columns only"]) / min(cpu["every column"])
        part = min(inside["new columns only"]) / min(inside["every column"])
        print(f"nu = {nu:g}: same bits {same}; CPU (best of {a.rounds}) new columns only / every column: "
              f"whole steps {ratio:.3f}, the near-field columns {part:.3f} (their share of the steps "
              f"{min(inside['every column']) / min(cpu['every column']):.2f} before)")
        if not same:
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
