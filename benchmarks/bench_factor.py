"""The sparse factorisation of the near field: QDLDL (``sparse.SparseFactor``, LDL^T with an AMD
ordering) against the SuperLU factor it replaced (symmetric mode, minimum-degree ordering of
A + A^T, with the CSC copies of L and U that the multi-column numba sweep needs), in one process.

    python benchmarks/bench_factor.py                      # the matrices: N = 400, 1024, 4096
    python benchmarks/bench_factor.py --steps 10 --rounds 3 --n 1024 --c 0.4   # + whole steps

Part 1, per matrix (wall time of ``bench_sd.best``, best of ``--repeat``): factorisation, one single-column
solve, a 100-column solve, fill, and the largest difference of the two solutions. The matrices
are S0 of the iterative path (lubrication plus the periodic self resistance, the preconditioner's
factor) and R_FU of the lubrication-only path, from the random start of each (N, c).
Part 2 (``--steps``): RK4 steps of the fast preset from a configuration after ``--warm`` steps,
with each factor in turn (the same start, alternating, ``--rounds`` times): CPU ms per step and
their ratio. One thread; pause other work for a quiet measurement.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import numba  # noqa: E402
import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
from scipy.sparse.linalg import splu  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sd import best  # noqa: E402

from monostress import fidelity  # noqa: E402
from monostress.sd import simulate as sim  # noqa: E402
from monostress.sd import solve_iterative, sparse, spec  # noqa: E402
from monostress.sd.cell import box_side, random_configuration  # noqa: E402


@numba.njit(cache=True)
def _lu_sweep(lp, li, lx, up, ui, ux, perm_r, perm_c, b, out):
    """out = A^-1 b for SuperLU's Pr A Pc = L U (CSC, unit-diagonal L), all columns in one sweep."""
    m, q = b.shape
    z = np.empty((m, q))
    for i in range(m):
        for c in range(q):
            z[perm_r[i], c] = b[i, c]
    for j in range(m):
        for p in range(lp[j], lp[j + 1]):
            i = li[p]
            if i > j:
                f = lx[p]
                for c in range(q):
                    z[i, c] -= f * z[j, c]
    for j in range(m - 1, -1, -1):
        d = 0.0
        for p in range(up[j], up[j + 1]):
            if ui[p] == j:
                d = ux[p]
        for c in range(q):
            z[j, c] /= d
        for p in range(up[j], up[j + 1]):
            i = ui[p]
            if i < j:
                f = ux[p]
                for c in range(q):
                    z[i, c] -= f * z[j, c]
    for i in range(m):
        for c in range(q):
            out[i, c] = z[perm_c[i], c]


class SuperLUFactor(sparse.SparseFactor):
    """The baseline: ``sparse.SparseFactor`` as it was before QDLDL (its ``solve`` is inherited:
    SuperLU's own solve for one or two columns, the numba sweep below for more)."""

    def __init__(self, a):
        a = sp.csc_matrix(a)
        a.sum_duplicates()
        self.shape = a.shape
        self.lu = self._qd = splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                  options={"SymmetricMode": True})
        d = self.lu.U.diagonal()
        self.spd = bool(np.all(d > 0.0)) and bool(np.all(self.lu.perm_r == self.lu.perm_c))
        self.nnz = int(self.lu.L.nnz + self.lu.U.nnz)
        lo, up = self.lu.L.tocsc(), self.lu.U.tocsc()
        self._lp, self._li, self._lx = lo.indptr.astype(np.int64), lo.indices.astype(np.int64), lo.data
        self._up, self._ui, self._ux = up.indptr.astype(np.int64), up.indices.astype(np.int64), up.data

    def solve_columns(self, b):
        b = np.ascontiguousarray(b, dtype=float)
        out = np.empty(b.shape)
        if b.size:
            _lu_sweep(self._lp, self._li, self._lx, self._up, self._ui, self._ux, self.lu.perm_r,
                      self.lu.perm_c, b, out)
        return out


FACTORS = {"superlu": SuperLUFactor, "qdldl": sparse.SparseFactor}


def matrices(n, c):
    """S0 (iterative path, ``self`` preconditioner) and R_FU (lubrication only) at the random start."""
    conf = random_configuration(n, c, 1, gap=spec.required_start_gap(1e-3))
    box = box_side(n, c)
    near = sparse.NearField(conf.pos, box, 0.0)
    m0 = solve_iterative.self_mobility_block(box, 0.0, tol=1e-4)
    captured = {}
    real = solve_iterative.SparseFactor

    def capture(a):
        captured["s0"] = a
        return real(a)

    solve_iterative.SparseFactor = capture
    try:
        solve_iterative.Preconditioner(near, m0, "self")
    finally:
        solve_iterative.SparseFactor = real
    r_fu = near.L_FU + sp.diags(sparse.self_resistance(n)[:near.k])
    return {"S0": captured["s0"], "R_FU": r_fu}


def part1(sizes, repeat):
    rng = np.random.default_rng(0)
    print("matrix      N     c   factor   fill (entries)   factorise ms   1 column ms   100 columns ms   "
          "|x - x_ref|/|x|")
    for n, c in sizes:
        for name, a in matrices(n, c).items():
            b1 = rng.standard_normal(a.shape[0])
            bq = rng.standard_normal((a.shape[0], 100))
            ref = None
            for label, cls in FACTORS.items():
                f = cls(a)
                x1 = f.solve(b1)
                tf = best(lambda: cls(a), repeat, 2)
                t1 = best(lambda: f.solve(b1), repeat, 20)
                tq = best(lambda: f.solve_columns(bq), repeat, 2)
                ref = x1 if ref is None else ref
                diff = np.abs(x1 - ref).max() / np.abs(ref).max()
                print(f"{name:6s} {n:6d} {c:5.2f}   {label:8s} {f.nnz:12d}   {1e3 * tf:12.2f}   {1e3 * t1:11.3f}   "
                      f"{1e3 * tq:14.2f}   {diff:.1e}")


def part2(a):
    chosen = fidelity.resolve("sd", "fast", {}, {"c": a.c})
    s = spec.SETTINGS.validate({**chosen, "discard": 0.0, "block": 1.0, "save_every": 10 ** 6})
    conf = random_configuration(a.n, a.c, 1, gap=spec.required_start_gap(1e-3))
    pos = sim.run(sim.Model(a.n, a.c, 1e-3, 0.0, s), conf.pos, a.warm).final
    gamma = a.warm * s.dt
    times = {k: [] for k in FACTORS}
    for _ in range(a.rounds):
        for label, cls in FACTORS.items():
            solve_iterative.SparseFactor = cls
            sparse.SparseFactor = cls
            t = time.process_time()
            out = sim.run(sim.Model(a.n, a.c, 1e-3, 0.0, s), pos, a.steps, gamma0=gamma)
            times[label].append((time.process_time() - t) / a.steps)
            print(f"  {label:8s} {1e3 * times[label][-1]:8.1f} ms of CPU per step "
                  f"({out.summary['substeps']:.0f} split steps)", flush=True)
    old, new = (min(times[k]) for k in FACTORS)
    print(f"N = {a.n}, c = {a.c}, fast preset, {a.steps} steps after {a.warm}: best superlu {1e3 * old:.1f} ms, "
          f"qdldl {1e3 * new:.1f} ms per step: x{new / old:.3f}; load average {os.getloadavg()[0]:.2f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="400:0.65,1024:0.4,4096:0.4", help="N:c,...")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--steps", type=int, default=0, help="whole RK4 steps (part 2); 0: part 1 only")
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--c", type=float, default=0.4)
    ap.add_argument("--warm", type=int, default=80)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    sizes = [(int(p.split(":")[0]), float(p.split(":")[1])) for p in a.sizes.split(",") if p]
    print(f"load average {os.getloadavg()[0]:.2f}")
    if sizes:
        part1(sizes, a.repeat)
    if a.steps:
        part2(a)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
