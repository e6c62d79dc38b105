"""Cost of a whole RK4 step of a run on the dense and the iterative path (docs/sd_scale_solve.md
section 6; issue "Stokesian Dynamics at scale").

    python benchmarks/bench_scale.py                                  # paper settings, c = 0.4, nu = 0
    python benchmarks/bench_scale.py --c 0.6 --nu 10                  # the dense, frictional case
    python benchmarks/bench_scale.py --far-field none --paths iterative --sizes 1024,4096
    python benchmarks/bench_scale.py --equality                       # dense vs iterative runs, N = 25
    python benchmarks/bench_scale.py --c 0.7 --nu 10 --sizes 400 --paths iterative --solver-tol 1e-5 \
        --set contact=lagged --set ewald_tol=1e-4 --set far_field_every=1  # the dense regime's settings

One core (thread variables set to 1 before numpy is imported, BLAS capped by threadpoolctl).
Every (path, N) runs in its own process, so that its peak RSS is its own. A case is
``monostress.sd.simulate.run`` of a :class:`~monostress.sd.simulate.Model` with the settings of
the chosen preset (``--fidelity``, default ``paper``) and ``solver`` = the path, for ``--steps``
steps from a configuration with touching pairs (hard-disc Monte Carlo, then N/8 disjoint pairs
moved to gap 1e-3 (1 + 1e-9), as benchmarks/bench_sparse.py builds it); ms per step is the run's
own ``ms_per_step`` (its first evaluation, which compiles or loads the kernels, is outside the
timing); the process keeps its freed memory as every monostress run does
(``monostress.study.executor.keep_freed_memory``; ``--system-malloc``: glibc's defaults, the
baseline). Printed: N, path, ms per step, GMRES iterations per solve (mean / max), contacts,
peak RSS, then the dense/iterative crossover and the cost exponent of the iterative path
(least squares of log cost on log N over N >= 256).

``--equality``: the same N = 25 run (seed 3, from the random start) on both paths at
solver_tol 1e-10 for ``--strain`` strain units (default 2): the largest relative difference of
eta and N1 over the steps, for c = 0.4 and 0.6 (the issue's run-equality criterion, <= 1e-6).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sparse import GAMMA, ZETA, configuration  # noqa: E402

from monostress.study.executor import keep_freed_memory  # noqa: E402


def _value(text: str):
    """A ``--set`` value: int, float or string."""
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def one(path: str, n: int, c: float, nu: float, steps: int, fidelity: str, far_field: str, solver_tol: float,
        overrides: dict | None = None, keep_heap: bool = True):
    from monostress import fidelity as fid
    from monostress.sd import simulate as sim
    from monostress.sd import spec

    chosen = {k: v for k, (v, _) in fid.chosen("sd", fidelity, {"c": c, "nu": nu}).items()}
    settings = {**chosen, "solver": path, "far_field": far_field, "discard": 0.0}
    if path == "iterative" and far_field == "ewald":
        settings["solver_tol"] = solver_tol
    settings.update(overrides or {})
    if far_field == "none":
        settings.pop("ewald_tol", None)
        settings.pop("far_field_every", None)
    dt = settings.get("dt", spec.SETTINGS["dt"].default)
    settings["block"] = 0.5 * steps * dt
    s = spec.SETTINGS.validate(settings)
    pos, _ = configuration(n, c)
    if keep_heap:
        keep_freed_memory()
    with threadpool_limits(1):
        out = sim.run(sim.Model(n, c, ZETA, nu, s), pos, steps, gamma0=GAMMA)
    sm = out.summary
    return {"path": path, "n": n, "ms": sm["ms_per_step"], "iters_mean": sm["solver_iters_mean"],
            "iters_max": sm["solver_iters_max"], "contacts": sm["contacts_mean"],
            "nonconverged": sm["contact_nonconverged"], "substeps": sm["substeps"],
            "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, "eta": sm["eta"]}


def equality(strain: float) -> None:
    from monostress.sd.simulate import simulate
    print(f"run equality, N = 25, seed 3, {strain:g} strain units, solver_tol 1e-10 (eta, N1: largest relative "
          f"difference over the steps)")
    for c, nu, contact in ((0.4, 0.0, "exact"), (0.6, 0.0, "exact"), (0.6, 0.5, "exact"), (0.6, 10.0, "lagged")):
        runs = [simulate(c, ZETA, nu, n=25, strain=strain, seed=3, discard=0.0, block=strain / 2, solver=p,
                         solver_tol=1e-10, contact=contact) for p in ("dense", "iterative")]
        d = {k: float(np.max(np.abs(runs[0].steps[k] - runs[1].steps[k])) / np.max(np.abs(runs[0].steps[k])))
             for k in ("eta", "n1")}
        print(f"  c = {c:g}, nu = {nu:g}, {contact:7s}: eta {d['eta']:.2e}, N1 {d['n1']:.2e}, contacts per step "
              f"{runs[0].summary['contacts_mean']:.3g} / {runs[1].summary['contacts_mean']:.3g}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="25,100,256,400,1024,4096")
    ap.add_argument("--paths", default="dense,iterative")
    ap.add_argument("--c", type=float, default=0.4)
    ap.add_argument("--nu", type=float, default=0.0)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--fidelity", default="paper")
    ap.add_argument("--far-field", default="ewald", choices=("ewald", "none"))
    ap.add_argument("--solver-tol", type=float, default=1e-8)
    ap.add_argument("--dense-max", type=int, default=1024,
                    help="largest N of the dense path (memory: 4 (6N)^2 doubles)")
    ap.add_argument("--equality", action="store_true")
    ap.add_argument("--strain", type=float, default=2.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override one SD setting of the preset (repeatable), e.g. --set contact=lagged")
    ap.add_argument("--system-malloc", action="store_true",
                    help="leave glibc's malloc at its defaults (the baseline of keep_freed_memory, "
                         "which every monostress run applies)")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    a = ap.parse_args()
    overrides = {k: _value(v) for k, v in (item.split("=", 1) for item in a.set)}
    if a.one:
        path, n = a.one.split(":")
        print(json.dumps(one(path, int(n), a.c, a.nu, a.steps, a.fidelity, a.far_field, a.solver_tol, overrides,
                             not a.system_malloc)))
        return 0
    if a.equality:
        equality(a.strain)
        return 0
    load = os.getloadavg()[0]
    print(f"c = {a.c:g}, nu = {a.nu:g}, zeta = {ZETA:g}, fidelity {a.fidelity}, far_field {a.far_field}, "
          f"solver_tol {a.solver_tol:g}, {a.steps} steps from strain {GAMMA:g}; load average {load:.2f}"
          + (f"; settings {overrides}" if overrides else ""))
    print(f"{'N':>5} {'path':>9} {'ms/step':>10} {'iters':>11} {'contacts':>8} {'peak RSS':>9}")
    rows = []
    for n in map(int, a.sizes.split(",")):
        for path in a.paths.split(","):
            if path == "dense" and n > a.dense_max:
                continue
            cmd = [sys.executable, __file__, "--one", f"{path}:{n}", "--c", str(a.c), "--nu", str(a.nu),
                   "--steps", str(a.steps), "--fidelity", a.fidelity, "--far-field", a.far_field,
                   "--solver-tol", str(a.solver_tol), *(f"--set={item}" for item in a.set),
                   *(["--system-malloc"] if a.system_malloc else [])]
            p = subprocess.run(cmd, capture_output=True, text=True)
            if p.returncode != 0:
                print(f"{n:>5} {path:>9}  failed: {p.stderr.strip().splitlines()[-1:]}")
                continue
            r = json.loads(p.stdout.strip().splitlines()[-1])
            rows.append(r)
            its = "-" if math.isnan(r["iters_mean"]) else f"{r['iters_mean']:.1f} / {r['iters_max']:.0f}"
            print(f"{n:>5} {path:>9} {r['ms']:>10.1f} {its:>11} {r['contacts']:>8.1f} {r['rss_mb']:>7.0f} MB"
                  + (f"  ({r['nonconverged']} contact solves not converged)" if r["nonconverged"] else ""),
                  flush=True)
    by = {(r["path"], r["n"]): r["ms"] for r in rows}
    both = sorted(n for (p, n) in by if p == "dense" and ("iterative", n) in by)
    faster = [n for n in both if by[("iterative", n)] < by[("dense", n)]]
    if both:
        print("crossover: iterative faster from N =", faster[0] if faster else f"none up to {both[-1]}")
    big = sorted(n for (p, n) in by if p == "iterative" and n >= 256)
    if len(big) >= 2:
        slope = np.polyfit(np.log(big), np.log([by[("iterative", n)] for n in big]), 1)[0]
        print(f"iterative cost exponent over N = {big[0]} ... {big[-1]}: {slope:.2f}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
