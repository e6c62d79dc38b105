"""Snapshots of a running SD cell, for pictures and trajectory files (no I/O here: a run hands
each :class:`Frame` to ``ctx.trajectory``, and the caller writes it, e.g. as GSD).

A frame is taken at the start of a step, from the step's first RK4 evaluation: the centres and
the Lees-Edwards cell, each sphere's orientation angle (the rotation rate Omega_z integrated
with the step's first-stage value, forward Euler: for seeing rotation, not for physics), the
bulk stress of that configuration, and the contacts that carry force with their normal force
``lam`` and tangential force ``t`` (``sticking``: |t| below the Coulomb bound nu lam).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Frame:
    step: int
    strain: float            # accumulated strain gamma at the step's start
    box: float               # cell side L
    tilt: float              # Lees-Edwards strain of the cell, reduced to [-1/2, 1/2)
    pos: np.ndarray          # (N, 2) centres (radius 1)
    angle: np.ndarray        # (N,) orientation about e_z, radians
    eta: float
    n1: float
    n2: float
    contact_i: np.ndarray    # (M,) sphere indices of the contacts carrying force
    contact_j: np.ndarray
    lam: np.ndarray          # (M,) normal contact force (> 0: compressive)
    t: np.ndarray            # (M,) tangential contact force (0 without friction)
    sticking: np.ndarray     # (M,) bool: |t| below the Coulomb bound (rolling or sticking)


def contact_frame_arrays(sol, nu: float):
    """(i, j, lam, t, sticking) of the contacts of a ``ContactSolution`` that carry force."""
    on = sol.lam > 0.0
    ct = sol.contacts
    lam = np.asarray(sol.lam)[on]
    t = np.asarray(sol.t)[on] if sol.t is not None else np.zeros_like(lam)
    return ct.i[on].astype(np.int64), ct.j[on].astype(np.int64), lam, t, sol.sticking(nu)
