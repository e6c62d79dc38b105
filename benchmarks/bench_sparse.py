"""Cost of the scalable SD solves (docs/sd_scale_solve.md section 6): dense vs sparse
(lubrication only) and dense vs iterative (with the far field as an operator).

    python benchmarks/bench_sparse.py                        # N = 25, 100, 400, 1024 at c = 0.6
    python benchmarks/bench_sparse.py --sizes 25,100 --c 0.4 --contacts

One core: the thread variables are set to 1 before numpy is imported and BLAS is capped with
threadpoolctl. Every (case, N) runs in its own process (so that its peak RSS is its own), warms
the numba kernels up on a small system first, then times ``repeat`` evaluations (best of). One
evaluation is what a velocity evaluation of a run needs without contacts: the System built at
the configuration (pairs, R_lub, far field, factorisation or shear solve) and ``solve.result``
with a generalised force (one more solve, the stresslets). The Ewald set-up of the strain is
built before timing (the dense Ewald tables; a run caches them per strain as well).

Cases: ``dense-none`` System(far_field="none") (dense Cholesky of R_FU); ``sparse-none``
sparse.LubricationSystem; ``dense`` System (Schur route); ``iter-dense`` IterativeSystem with
the dense grand_mobility behind the operator protocol; ``iter-fast`` IterativeSystem with
farfield_fast.MobilityOperator (if present). Configurations: hard-disc Monte Carlo pushed
apart at the strain, then N/8 disjoint pairs moved to touch at gap 1e-3 (the close pairs of a
sheared suspension; they make the lubrication stiff).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

CASES = ("dense-none", "sparse-none", "dense", "iter-dense", "iter-fast")
GAMMA = 0.3
ZETA = 1e-3


def checkpoint_benchmark(doc: str, steps: int, option: str, default: str):
    """The command line shared by the benchmarks that step a run on from one of its checkpoints
    (``checkpoint``, ``--steps``, ``--rounds`` and one list ``option``): returns the parsed
    arguments, the run's signature and the checkpoint's centres, strain and time."""
    import argparse

    from monostress.sd import checkpoint

    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("--steps", type=int, default=steps)
    ap.add_argument(option, default=default)
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    with np.load(a.checkpoint) as z:
        sig, at, _ = checkpoint.configuration(z)
    return a, sig, at.pos, at.gamma, at.time


def count_far_field_products() -> list[int]:
    """Count every far-field product of the iterative path from now on (``IterativeSystem._matvec``
    wrapped): a one-element list the caller reads and resets."""
    from monostress.sd import solve_iterative as si
    products = [0]
    shipped = si.IterativeSystem._matvec

    def matvec(self, xs):
        products[0] += 1
        return shipped(self, xs)

    si.IterativeSystem._matvec = matvec
    return products


def configuration(n, c, seed=1):
    from monostress.sd import contact as ct
    from monostress.sd.cell import random_configuration
    from monostress.sd.nearfield import find_pairs

    cfg = random_configuration(n, c, seed=seed, gap=0.02, sweeps=10)
    pos, box = ct.push_apart(cfg.pos, cfg.L, GAMMA, 0.02, passes=100)[0], cfg.L
    used = set()
    for a, b, d in zip(*find_pairs(pos, box, GAMMA, 2.6)):
        if a == b or a in used or b in used:
            continue
        s = math.hypot(d[0], d[1])
        pos[b] += (2.0 + ZETA * (1.0 + 1e-9) - s) * d / s
        used.update((a, b))
        if len(used) >= 2 * max(1, n // 8):
            break
    pos = ct.push_apart(pos, box, GAMMA, ZETA, passes=100)[0]
    return pos, box


def builder(case, pos, box, setup, tol):
    """A function building the case's system at (pos, box, GAMMA), and the far-field builder
    (timed apart) for the iterative cases."""
    from monostress.sd import solve as sv
    from monostress.sd import solve_iterative as si
    from monostress.sd import sparse as sps

    if case == "dense-none":
        return (lambda far=None: sv.System(pos, box, GAMMA, far_field="none")), None
    if case == "sparse-none":
        return (lambda far=None: sps.LubricationSystem(pos, box, GAMMA)), None
    if case == "dense":
        return (lambda far=None: sv.System(pos, box, GAMMA, setup=setup)), None
    operator = "dense" if case == "iter-dense" else "fast"

    def far():
        return si.FarOperator.build(pos, box, GAMMA, setup=setup if operator == "dense" else None,
                                    operator=operator)

    return (lambda far=None: si.IterativeSystem(pos, box, GAMMA, far=far, solver_tol=tol)), far


def worker(case, n, c, tol, repeat, contacts):
    from monostress.sd import contact as ct
    from monostress.sd import solve as sv
    from monostress.sd.farfield import ewald_setup

    with threadpool_limits(limits=1):
        # warm-up: numba kernels compiled / loaded, on a small system
        p0, b0 = configuration(25, c, seed=2)
        mk, fb = builder(case, p0, b0, ewald_setup(b0, GAMMA, 1e-8), tol)
        s0 = mk(fb() if fb else None)
        sv.result(s0, p0, b0, np.ones(75))
        if contacts:
            ct.solve_contacts(s0, ct.candidates_among(s0.pairs, ZETA + 0.04), ZETA, 0.5, "exact")
        pos, box = configuration(n, c)
        setup = ewald_setup(box, GAMMA, 1e-8)
        base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        f = np.random.default_rng(0).normal(size=3 * n)
        mk, fb = builder(case, pos, box, setup, tol)
        best, best_far, its, res = math.inf, math.inf, None, None
        spent = 0.0
        for k in range(repeat):
            t0 = time.perf_counter()
            far = fb() if fb else None
            t1 = time.perf_counter()
            system = mk(far)
            r = sv.result(system, pos, box, f)
            t2 = time.perf_counter()
            best, best_far = min(best, t2 - t0), min(best_far, t1 - t0)
            spent += t2 - t0
            log = getattr(system, "log", None)
            if log is not None:
                its = list(log.iterations)
            res = r
            if spent > 20.0:
                break
        out = {"case": case, "n": n, "c": c, "ms": 1e3 * best, "far_ms": 1e3 * best_far if fb else None,
               "iterations": its, "repeats": k + 1, "npairs": res.npairs, "eta": res.eta,
               "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, "base_rss_mb": base}
        if contacts:
            cands = ct.candidates_among(system.pairs, ZETA + 0.04)
            t0 = time.perf_counter()
            sol = ct.solve_contacts(system, cands, ZETA, 0.5, "exact")
            out["contact_ms"] = 1e3 * (time.perf_counter() - t0)
            out["contact_columns"] = 2 * len(cands)
            out["active"] = sol.active
            if getattr(system, "log", None) is not None:
                its_c = system.log.iterations[len(its):]
                out["contact_iterations"] = float(np.mean(its_c)) if its_c else None
        return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="25,100,400,1024")
    ap.add_argument("--c", type=float, default=0.6)
    ap.add_argument("--solver-tol", type=float, default=1e-8)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--max-dense", type=int, default=1024, help="largest N for the dense cases")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--contacts", action="store_true", help="also time one exact contact solve (nu = 0.5)")
    ap.add_argument("--contacts-max", type=int, default=400, help="largest N for --contacts")
    ap.add_argument("--json", default=None, help="write the rows here")
    ap.add_argument("--worker", nargs=2, metavar=("CASE", "N"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        print(json.dumps(worker(a.worker[0], int(a.worker[1]), a.c, a.solver_tol, a.repeat, a.contacts)))
        return
    try:
        import monostress.sd.farfield_fast  # noqa: F401
        have_fast = True
    except ImportError:
        have_fast = False
    rows = []
    load = os.getloadavg()
    print(f"# one core per case; load average before: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
          f"({os.cpu_count()} cores shared); c = {a.c}, strain {GAMMA}, solver_tol {a.solver_tol}")
    for n in (int(s) for s in a.sizes.split(",")):
        for case in a.cases.split(","):
            if case.startswith("dense") and n > a.max_dense:
                continue
            if case == "iter-fast" and not have_fast:
                continue
            cmd = [sys.executable, __file__, "--worker", case, str(n), "--c", str(a.c), "--solver-tol",
                   str(a.solver_tol), "--repeat", str(a.repeat if n <= 400 else max(1, a.repeat // 2))]
            with_contacts = a.contacts and n <= a.contacts_max
            if with_contacts:
                cmd.append("--contacts")
            done = subprocess.run(cmd, capture_output=True, text=True)
            if done.returncode:
                print(f"{case} N={n}: failed\n{done.stderr[-2000:]}")
                continue
            row = json.loads(done.stdout.strip().splitlines()[-1])
            rows.append(row)
            its = row["iterations"]
            far = f"{row['far_ms']:.1f}" if row["far_ms"] is not None else "-"
            line = (f"N={n:5d} {case:<12} {row['ms']:10.1f} ms  (far field {far} ms)  iterations "
                    f"{'+'.join(map(str, its)) if its else '-':<8} peak RSS {row['rss_mb']:7.0f} MB "
                    f"(base {row['base_rss_mb']:.0f})  pairs {row['npairs']}  eta {row['eta']:.9f}")
            if with_contacts:
                line += (f"  contacts {row['contact_ms']:.1f} ms ({row['contact_columns']} columns"
                         + (f", {row['contact_iterations']:.1f} it/col" if row.get("contact_iterations") else "")
                         + ")")
            print(line, flush=True)
    load = os.getloadavg()
    print(f"# load average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
