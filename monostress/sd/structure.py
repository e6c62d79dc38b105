"""Bond-orientational order of a configuration of the sheared periodic cell (a diagnostic of the
dense regime: results/beyond/README.md section 5).

For sphere j with neighbours k (centre distance below ``cutoff``, any periodic image of the
Lees-Edwards lattice, :func:`.nearfield.find_pairs`) and theta_jk the angle of the bond j -> k,

    psi_p(j) = (1 / n_j) sum_k exp(i p theta_jk)        (Nelson & Halperin 1979; p = 6: hexatic),

0 for a sphere without neighbours. Reported: ``local`` = mean_j |psi_p(j)| (local order, about
0.5-0.6 in a dense liquid with 3-4 neighbours), ``global`` = |mean_j psi_p(j)| (orientational
order across the cell: 1 for a perfect lattice of that symmetry in any orientation, O(N^-1/2)
without long-range order), and the mean number of neighbours.
"""

from __future__ import annotations

import numpy as np

from .nearfield import find_pairs

#: Neighbour cut-off (centre distance, units of a): beyond the first shell of a dense monolayer
#: (touching neighbours at 2, second shell of a square lattice at 2 sqrt 2 = 2.83).
NEIGHBOUR_CUTOFF = 2.5


def local_bond_order(pos: np.ndarray, box: float, gamma: float, p: int,
                     cutoff: float = NEIGHBOUR_CUTOFF) -> tuple[np.ndarray, np.ndarray]:
    """(psi_p(j) complex (N,), number of neighbours (N,)) of every sphere (module docstring).
    arg psi_p(j) / p is the orientation of sphere j's local p-fold order (modulo 2 pi / p)."""
    pos = np.asarray(pos, dtype=float)
    n = pos.shape[0]
    i, j, r = find_pairs(pos, box, gamma, cutoff)
    keep = i != j
    i, j, r = i[keep], j[keep], np.asarray(r)[keep]
    z = np.exp(1j * p * np.arctan2(r[:, 1], r[:, 0]))     # bond i -> j; j -> i is rotated by pi
    s = np.zeros(n, complex)
    k = np.zeros(n)
    np.add.at(s, i, z)
    np.add.at(s, j, z * (-1.0) ** p)
    np.add.at(k, i, 1.0)
    np.add.at(k, j, 1.0)
    return np.where(k > 0, s / np.maximum(k, 1.0), 0.0), k


def bond_order(pos: np.ndarray, box: float, gamma: float, p: int, cutoff: float = NEIGHBOUR_CUTOFF) -> dict:
    """{"local", "global", "neighbours"} of psi_p (module docstring)."""
    psi, k = local_bond_order(pos, box, gamma, p, cutoff)
    return {"local": float(np.abs(psi).mean()), "global": float(abs(psi.mean())), "neighbours": float(k.mean())}
