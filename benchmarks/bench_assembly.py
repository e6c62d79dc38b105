"""The near field's pair blocks scattered into CSR: the compiled kernel (``sparse.assemble_pairs``,
``sparse._pair_csr``) against the obvious COO route it replaced (its twin in tests/sd/test_sparse.py),
on the lubrication blocks of the benchmark configurations (docs/sd_scale_solve.md section 1).

    python benchmarks/bench_assembly.py [--sizes 400,1024,4096]

One core, one process, wall time of the best of five rounds of twenty (``bench_sd.best``); checks that both give the
same pattern and values to 1e-15.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "benchmarks"), str(ROOT)]
import numpy as np  # noqa: E402
from bench_sd import best  # noqa: E402
from bench_sparse import GAMMA, configuration  # noqa: E402

from monostress.sd import sparse  # noqa: E402
from monostress.sd.nearfield import find_pairs, lubrication  # noqa: E402
from tests.sd.test_sparse import coo_assembly  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="400,1024,4096")
    a = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    for n in (int(s) for s in a.sizes.split(",")):
        c = 0.65 if n <= 400 else 0.4
        pos, box = configuration(n, c)[:2]
        i, j, r = find_pairs(pos, box, GAMMA, 4.0)
        blocks = lubrication(r, cutoff=np.inf)
        fast, slow = sparse.assemble_pairs(n, i, j, blocks), coo_assembly(n, i, j, blocks, "blocks")
        same = np.array_equal(fast.indptr, slow.indptr) and np.array_equal(fast.indices, slow.indices)
        diff = float(np.abs(fast.data - slow.data).max() / np.abs(slow.data).max())
        t_fast = best(lambda: sparse.assemble_pairs(n, i, j, blocks))
        t_slow = best(lambda: coo_assembly(n, i, j, blocks, "blocks"))
        print(f"N = {n:5d}, c = {c}: {len(i)} pairs; compiled {1e3 * t_fast:7.2f} ms, COO {1e3 * t_slow:7.2f} ms "
              f"(x{t_fast / t_slow:.2f}); same pattern {same}, values to {diff:.1e}")
        if not same or diff > 1e-15:
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
