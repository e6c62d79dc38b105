"""Where the time of an RK4 step goes: process CPU time per component of the SD evaluation.

    python benchmarks/profile_step.py --n 1024 --c 0.4 --fidelity fast --warm 250
    python benchmarks/profile_step.py --n 400 --c 0.65 --nu 10 --set contact=lagged --set ewald_tol=1e-4 \\
        --set far_field_every=1 --set solver_tol=1e-5          # the dense regime's settings
    python benchmarks/profile_step.py --n 25 --c 0.4            # the dense path
    python benchmarks/profile_step.py --checkpoint results/beyond/store/checkpoints/sd/<id>.npz \
        --set contact=lagged ...                                # from a run's checkpoint (its N, c, zeta, nu)

One core. A run of ``--warm`` steps from the random start (so that the cell has its contacts),
then ``--steps`` steps with a timer around each component (a wrapper that adds the process CPU
time of every call; nested components are counted in each, so the shares do not add up to 100 %).
Cheaper than cProfile, which inflates the Python-heavy parts several times. Printed per
component: CPU ms per step, calls per step, ms per call. Timers cost about 1 µs a call.
"""

from __future__ import annotations

import argparse
import collections
import functools
import os
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_scale import _value  # noqa: E402

from monostress import fidelity  # noqa: E402
from monostress.sd import checkpoint, contact, farfield_fast, solve, solve_iterative, sparse, spec  # noqa: E402
from monostress.sd import simulate as sim  # noqa: E402
from monostress.sd.cell import random_configuration  # noqa: E402
from monostress.study.executor import keep_freed_memory  # noqa: E402

#: (object, attribute, label): the components timed.
COMPONENTS = [
    (sim.Model, "__call__", "evaluation (all of it)"),
    (solve_iterative.IterativeSystem, "__init__", "iterative system: set-up + shear solve"),
    (solve_iterative, "gmres", "GMRES (all solves)"),
    (solve_iterative.IterativeSystem, "_matvec", "GMRES products (far field + preconditioner)"),
    (farfield_fast.MobilityOperator, "apply", "far-field products"),
    (sparse.SparseFactor, "solve", "sparse solves (preconditioner)"),
    (sparse.SparseFactor, "__init__", "sparse factorisation"),
    (sparse.NearField, "__init__", "near field: pairs, lubrication, assembly"),
    (solve_iterative.Preconditioner, "__init__", "preconditioner set-up"),
    (solve_iterative.FarOperator, "build", "far-field operator set-up"),
    (contact, "_near_columns", "contacts: near-field columns D0"),
    (sim, "solve_contacts", "contacts: solve (all of it)"),
    (sim, "result", "stress and velocities"),
    (sim, "push_apart", "overlap correction"),
    (solve.System, "__init__", "dense system (dense path)"),
    (solve.FarField, "__init__", "dense far field + Schur (dense path)"),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--c", type=float, default=0.4)
    ap.add_argument("--zeta", type=float, default=1e-3)
    ap.add_argument("--nu", type=float, default=0.0)
    ap.add_argument("--fidelity", default="paper")
    ap.add_argument("--warm", type=int, default=25, help="steps before the timed ones")
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="any setting, repeated")
    ap.add_argument("--touching", action="store_true",
                    help="start from benchmarks/bench_scale.py's configuration (N/8 pairs at contact) "
                         "instead of the random start")
    ap.add_argument("--checkpoint", help="start from the configuration of this run checkpoint (.npz) "
                                         "instead of the random start (N, c, zeta, nu from its signature)")
    a = ap.parse_args()
    start = None
    if a.checkpoint:
        with np.load(a.checkpoint) as arrays:
            sig, start, _ = checkpoint.configuration(arrays)
        a.n, a.c, a.zeta, a.nu = int(sig["n"]), float(sig["c"]), float(sig["zeta"]), float(sig["nu"])
    extra = dict(kv.split("=", 1) for kv in a.set)
    chosen = fidelity.resolve("sd", a.fidelity, {k: _value(v) for k, v in extra.items()}, {"c": a.c})
    s = spec.SETTINGS.validate({**chosen, "discard": 0.0, "block": 1.0, "save_every": 10 ** 6})
    model = sim.Model(a.n, a.c, a.zeta, a.nu, s)
    keep_freed_memory()                      # as every run does (study.executor.execute_run)
    if a.touching:
        from bench_sparse import GAMMA, configuration
        pos, gamma0 = configuration(a.n, a.c)[0], GAMMA
    elif start is None:
        conf = random_configuration(a.n, a.c, a.seed, gap=spec.required_start_gap(a.zeta), start=s.start)
        pos, gamma0 = conf.pos, 0.0
    else:
        pos, gamma0 = start.pos, start.gamma
    if a.warm > 0:
        pos = sim.run(model, pos, a.warm, gamma0=gamma0).final
    gamma = gamma0 + a.warm * s.dt
    acc, cnt = collections.defaultdict(float), collections.Counter()

    def timed(f, label):
        @functools.wraps(f)
        def wrapper(*args, **kwargs):
            t = time.process_time()
            try:
                return f(*args, **kwargs)
            finally:
                acc[label] += time.process_time() - t
                cnt[label] += 1
        return wrapper

    for obj, name, label in COMPONENTS:
        setattr(obj, name, timed(getattr(obj, name), label))
    t = time.process_time()
    sim.run(model, pos, a.steps, gamma0=gamma)
    total = (time.process_time() - t) / a.steps
    print(f"N = {a.n}, c = {a.c}, nu = {a.nu:g}, fidelity {a.fidelity}, solver {model.solver}, "
          f"{a.steps} steps after {a.warm}; load average {os.getloadavg()[0]:.2f}")
    print(f"{1e3 * total:.1f} ms of CPU per step")
    for label, v in sorted(acc.items(), key=lambda kv: -kv[1]):
        print(f"  {label:46s} {1e3 * v / a.steps:9.1f} ms/step {100 * v / a.steps / total:5.1f} % "
              f"{cnt[label] / a.steps:7.1f} calls/step {1e3 * v / cnt[label]:8.3f} ms/call")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
