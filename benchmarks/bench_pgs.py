"""The projected Gauss-Seidel of the contact solve (``contact._pgs``) reading the rows of the
symmetric D against the column-reading version it replaced, in one process, one core.

    python benchmarks/bench_pgs.py                                 # part 1: sweeps alone
    python benchmarks/bench_pgs.py ck.npz --steps 10 --rounds 2    # + part 2: steps from a checkpoint

Part 1: random contact problems of the dense runs' shape (D = 0.002 A A^T + I, symmetrised; half
the contacts approaching; nu = 10) with p = 50, 160, 320, 640 contacts: CPU ms per sweep of each
version (best of three) and the largest difference of their forces (from q = 0: the same bits).
Part 2 (a checkpoint, e.g. a dense frictional run's under ``results/beyond/store/checkpoints/sd``):
``--steps`` RK4 steps from it with the run's own settings, with each version of ``_pgs`` in turn
(alternating, ``--rounds`` times): CPU s, the ratio, and the largest relative difference of eta.
Pause other work for a quiet measurement.
"""

from __future__ import annotations

import os
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from monostress.sd import contact, spec  # noqa: E402
from monostress.sd import simulate as sim  # noqa: E402
from monostress.study.executor import keep_freed_memory  # noqa: E402


def _pgs_columns(d, *args):
    """The baseline: ``contact._pgs`` as it was, a contact's change applied along the column
    d[:, c] of the row-major D (a stride of one row per element). The same compiled loops on a
    column-major copy of the symmetric D read exactly those addresses' values in that order;
    the copy (one pass over D) is inside the timing. Only its starting product u0 + D q goes
    through the other BLAS kernel (transposed), so its forces can differ from the shipped ones
    at rounding when q starts non-zero (the change itself gives the same bits: the Python twin
    of tests/sd/test_contact.py)."""
    return SHIPPED(np.asfortranarray(d), *args)


SHIPPED = contact._pgs
VERSIONS = {"rows": SHIPPED, "columns": _pgs_columns}


def part1() -> None:
    rng = np.random.default_rng(1)
    print(f"{'contacts':>8} {'sweeps':>6} {'rows ms/sweep':>14} {'columns ms/sweep':>17} {'ratio':>6} {'max diff':>9}")
    for p in (50, 160, 320, 640):
        m = 2 * p
        a = rng.normal(size=(m, m))
        d = 0.002 * a @ a.T + np.eye(m)
        d = 0.5 * (d + d.T)
        u0 = rng.normal(size=m)
        u0[:p] = -np.abs(u0[:p])
        b = np.abs(rng.normal(size=p)) * 0.3
        nus = np.full(p, 10.0)
        ms, out = {}, {}
        for name, f in VERSIONS.items():
            f(d, u0, b, nus, True, 1e-12, 2, np.zeros(m))          # compiled or loaded outside the timing
            best = np.inf
            for _ in range(3):
                q = np.zeros(m)
                t = time.process_time()
                sweeps = f(d, u0, b, nus, True, 1e-12, 200, q)
                best = min(best, (time.process_time() - t) / abs(sweeps))
            ms[name], out[name] = 1e3 * best, q
        diff = float(np.max(np.abs(out["rows"] - out["columns"])))
        print(f"{p:>8} {abs(sweeps):>6} {ms['rows']:>14.3f} {ms['columns']:>17.3f} "
              f"{ms['rows'] / ms['columns']:>6.2f} {diff:>9.1e}")


def part2(path: str, steps: int, rounds: int) -> None:
    from monostress.sd import checkpoint
    with np.load(path) as z:
        sig, at, base = checkpoint.configuration(z)
    s = spec.SETTINGS.validate({**base, "discard": 0.0, "block": 1.0, "save_every": 10 ** 6})
    print(f"N = {sig['n']}, c = {sig['c']}, zeta = {sig['zeta']}, nu = {sig['nu']}, {sig['contact']} contacts, "
          f"{steps} steps from the checkpoint; load average {os.getloadavg()[0]:.2f}")
    cpu, eta = {k: [] for k in VERSIONS}, {}
    try:
        for rnd in range(rounds):
            for name in (list(VERSIONS) if rnd % 2 == 0 else list(VERSIONS)[::-1]):
                contact._pgs = VERSIONS[name]
                model = sim.Model(sig["n"], sig["c"], sig["zeta"], sig["nu"], s)
                t = time.process_time()
                with threadpool_limits(1):
                    out = sim.run(model, at.pos, steps, gamma0=at.gamma)
                cpu[name].append(time.process_time() - t)
                eta[name] = np.asarray(out.steps["eta"])
                print(f"  {name:8s} {cpu[name][-1]:7.1f} CPU s, mean eta {eta[name].mean():.6f}", flush=True)
    finally:
        contact._pgs = SHIPPED
    diff = float(np.nanmax(np.abs(eta["rows"] - eta["columns"]) / np.abs(eta["columns"])))
    print(f"rows / columns CPU: x{sum(cpu['rows']) / sum(cpu['columns']):.2f}; largest relative "
          f"difference of eta per step {diff:.1e} (the baseline's starting product, above)")


def main() -> int:
    import argparse
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", nargs="?")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    keep_freed_memory()
    part1()
    if a.checkpoint:
        part2(a.checkpoint, a.steps, a.rounds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
