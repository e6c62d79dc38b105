"""A run's process keeps the memory it frees (``monostress.study.executor.keep_freed_memory``):
temporaries allocated and freed at every evaluation are faulted in once, not every time (glibc's
defaults hand arrays above its mmap threshold, and the freed top of the heap above twice that
threshold, back to the kernel)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

PROBE = r"""
import json, resource, sys
import numpy as np
from monostress.study.executor import keep_freed_memory
threshold = keep_freed_memory() if sys.argv[1] == "keep" else -1
def evaluation():                     # 32 temporaries of 1 MiB, alive together, then all freed
    arrays = [np.ones(1 << 17) for _ in range(32)]
    return sum(float(a[-1]) for a in arrays)
evaluation()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(10):
    evaluation()
faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
print(json.dumps({"threshold": threshold, "faults": faults, "pages": 32 * 256}))
"""


def _probe(mode: str) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_a_freed_large_array_is_reused_not_faulted_in_again():
    keep = _probe("keep")
    if keep["threshold"] == 0:
        pytest.skip("not glibc: malloc left as it is")
    system = _probe("system")
    # glibc's defaults: the freed top of the heap is trimmed after every evaluation and its pages
    # are faulted in again by the next one
    assert system["faults"] >= 5 * system["pages"]
    # kept: the heap's pages are reused; at most a tenth of one evaluation's pages are faulted again
    assert keep["faults"] < 0.1 * keep["pages"]


def test_the_numbers_are_the_same_bits_either_way():
    """The same small SD run (iterative path, friction) in a fresh process with glibc's defaults
    and with the setting gives the same bits."""
    code = r"""
import json, sys
import numpy as np
from monostress.study.executor import keep_freed_memory
from monostress.sd import simulate as sim
from monostress.sd.cell import random_configuration
if sys.argv[1] == "keep":
    assert keep_freed_memory() > 0
s = sim.SETTINGS.validate({"discard": 0.0, "block": 0.02, "solver": "iterative", "solver_tol": 1e-8})
out = sim.run(sim.Model(16, 0.4, 1e-2, 0.5, s), random_configuration(16, 0.4, 3).pos, 8)
print(json.dumps([float(out.summary[k]).hex() for k in ("eta", "n1", "n2")]))
"""
    runs = [subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True, check=True).stdout
            for mode in ("keep", "system")]
    assert runs[0] == runs[1]
