"""Every benchmark in one command; the last table is cost and accuracy per fidelity preset.

    python benchmarks/run_all.py          # about 6 minutes on this 2-core machine, when idle

Runs, each in its own process (one core; thread counts set to 1 by each script):
bench_hydro.py (two-sphere functions), bench_dilute.py (dilute points and the figure 2-3 sweep),
bench_farfield.py (Ewald far field, N = 25 ... 400), bench_sd.py (solve, RK4 step, scaling with
N, compile cost) and bench_presets.py (SD, dilute and hydro-table knobs per preset). A script
that fails is reported and the others still run; the exit status is the number of failures.
Timings on a loaded machine are not comparable: run it alone.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SUITE = [
    ("bench_hydro.py", []),
    ("bench_dilute.py", []),
    ("bench_farfield.py", ["--n", "25,100,400", "--repeat", "20"]),
    ("bench_sd.py", []),
    ("bench_presets.py", []),
]


def main() -> int:
    failed = 0
    for script, args in SUITE:
        print(f"\n==== {script} {' '.join(args)}".rstrip(), flush=True)
        t = time.perf_counter()
        r = subprocess.run([sys.executable, str(HERE / script), *args], check=False)
        failed += r.returncode != 0
        print(f"---- {script}: {'ok' if r.returncode == 0 else f'FAILED ({r.returncode})'} "
              f"in {time.perf_counter() - t:.0f} s", flush=True)
    return failed


if __name__ == "__main__":
    sys.exit(main())
