"""The sticking count of a run (result.sticking_mean, result.sticking_fraction; docs/sd.md,
"What a run reports"): the Coulomb test on hand-made contact forces, and a run's per-step count
against the one its trajectory frames carry (the same evaluation, counted a second way)."""

import math

import numpy as np
import pytest

from monostress.runcontext import RunContext
from monostress.sd import simulate as sim
from monostress.sd.contact import Contacts, ContactSolution


def _solution(lam, t):
    p = len(lam)
    z = np.zeros((p, 2))
    ct = Contacts(np.arange(p), np.arange(p) + 1, z, z, z, np.full(p, 1e-3))
    return ContactSolution(ct, np.asarray(lam, float), None if t is None else np.asarray(t, float),
                           np.zeros(3 * (p + 1)), np.zeros((2, 2)))


def test_strictly_inside_the_cone_sticks_on_the_cone_slides():
    sol = _solution([1.0, 2.0, 0.0, 1.0], [0.3, 1.0, 0.0, -0.5])     # the third carries no force
    assert sol.sticking(0.5).tolist() == [True, False, False]
    assert sol.sticking(0.0).tolist() == [False, False, False]
    assert sol.sticking(math.inf).tolist() == [True, True, True]
    assert _solution([1.0, 2.0], None).sticking(0.5).tolist() == [False, False]


@pytest.mark.parametrize("c, nu", [(0.5, 0.5), (0.3, math.inf), (0.5, 0.0)])
def test_run_counts_what_its_frames_show(c, nu):
    frames = []
    out = sim.simulate(c=c, zeta=1e-2, nu=nu, n=16, strain=1.0, seed=2, discard=0.0, block=0.25,
                       ctx=RunContext(trajectory=frames.append, trajectory_every=1))
    stick, contacts = out.steps["sticking"], out.steps["contacts"]
    assert len(frames) == len(stick) and contacts.sum() > 10
    assert np.array_equal([f.sticking.sum() for f in frames], stick)
    assert np.array_equal([len(f.lam) for f in frames], contacts)
    s = out.summary
    assert s["sticking_fraction"] == pytest.approx(s["sticking_mean"] / s["contacts_mean"], rel=1e-15)
    if nu == 0.0:
        assert s["sticking_mean"] == 0.0
    elif math.isinf(nu):
        assert s["sticking_fraction"] == 1.0
    else:
        assert 0.0 < s["sticking_fraction"] < 1.0
