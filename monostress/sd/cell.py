"""The periodic sheared cell of the monolayer: geometry, initial configurations, pairs, clusters.

N equal spheres (radius a = 1) in a square cell of side L = sqrt(N pi / c) at area fraction c
(docs/physics.md section 1). Simple shear u = y e_x with Lees-Edwards boundaries: the image lattice
is b1 = (L, 0), b2 = (gamma L, L) at accumulated strain gamma, and the lattice is the same for
gamma and gamma + 1, so gamma is kept in [-1/2, 1/2) (``reset_strain``). The lattice arithmetic
(strain reset, minimum image, wrap) lives in :mod:`.lattice` and is re-exported here. Everything
here is plain numpy on (N, 2) arrays; no hydrodynamics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from ..errors import InputError
from .lattice import minimum_image, reduce_strain, wrap
from .spec import PARAMS, lattice_start_gap


def box_side(n: int, c: float) -> float:
    return math.sqrt(n * math.pi / c)


def check_cell(n: int, c: float) -> None:
    """:class:`InputError` unless ``n`` and ``c`` are in their declared ranges (:data:`.spec.PARAMS`)."""
    for name, value in (("n", n), ("c", c)):
        try:
            PARAMS[name].coerce(value)
        except InputError as exc:
            raise exc.at(name) from None


#: The Lees-Edwards reset: the equivalent strain in [-1/2, 1/2) (:func:`.lattice.reduce_strain`).
reset_strain = reduce_strain


def pair_displacements(pos: np.ndarray, L: float, gamma: float):
    """All pairs i < j: indices (P,), (P,) and nearest-image vectors r_j - r_i (P, 2)."""
    n = pos.shape[0]
    i, j = np.triu_indices(n, 1)
    return i, j, minimum_image(pos[j] - pos[i], L, gamma)


# deliberate twin of nearfield._pairs_kernel for cut-offs below L/2 (tests)
def close_pairs(pos: np.ndarray, L: float, gamma: float, cutoff: float):
    """Pairs with centre distance < cutoff (nearest image only: requires cutoff < L/2)."""
    if cutoff >= 0.5 * L:
        raise InputError(f"pair cut-off {cutoff} must be below half the cell side L/2 = {0.5 * L:.4g}")
    i, j, d = pair_displacements(pos, L, gamma)
    r = np.hypot(d[:, 0], d[:, 1])
    keep = r < cutoff
    return i[keep], j[keep], d[keep], r[keep]


def min_gap(pos: np.ndarray, L: float, gamma: float) -> float:
    _, _, d = pair_displacements(pos, L, gamma)
    return float(np.min(np.hypot(d[:, 0], d[:, 1]))) - 2.0


def cluster_labels(pos: np.ndarray, L: float, gamma: float, gap: float = 0.1) -> np.ndarray:
    """(N,) int cluster id of every sphere: spheres are joined when their surface gap (centre
    distance - 2, nearest image through :func:`minimum_image`) is below ``gap``, and a cluster is
    a connected set of joined spheres, across the sheared periodic boundary like any other pair.
    Ids are 0 .. N_clusters - 1, numbered in the order of each cluster's lowest sphere index
    (sphere 0 is in cluster 0).

    The pairs are the nearest images of :func:`minimum_image`, which is exact when
    2 + ``gap`` < L (1 - |gamma|)/2 (L > 8.4 at |gamma| = 1/2 for the paper's gap 0.1); in a
    smaller cell a pair joined only through a farther image can be missed (as it always was
    in :func:`mean_cluster_size`, which counts these clusters). From ``nearfield.TREE_FROM_N``
    spheres the pairs come from :func:`.nearfield.find_pairs` (every cell that large satisfies
    the condition, so the clusters are the same; test)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from .nearfield import TREE_FROM_N, find_pairs

    n = pos.shape[0]
    if n >= TREE_FROM_N:        # the pairs from the O(N log N) search (the same pairs in cells this big)
        i, j, d = find_pairs(pos, L, gamma, 2.0 + gap)
        i, j, d = i[i != j], j[i != j], d[i != j]
    else:
        i, j, d = pair_displacements(pos, L, gamma)
    close = np.hypot(d[:, 0], d[:, 1]) - 2.0 < gap
    graph = coo_matrix((np.ones(int(close.sum()), dtype=np.int8), (i[close], j[close])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    # number the clusters by their lowest member (scipy's order already, made explicit)
    first = np.full(labels.max() + 1 if n else 0, n, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(n))
    rank = np.empty_like(first)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    return rank[labels].astype(np.int64)


def mean_cluster_size(pos: np.ndarray, L: float, gamma: float, gap: float = 0.1) -> float:
    """<m> = N / N_clusters, spheres joined when their surface gap is below ``gap`` (paper eq. 3.3;
    the clusters of :func:`cluster_labels`)."""
    n = pos.shape[0]
    clusters = int(cluster_labels(pos, L, gamma, gap).max()) + 1
    return n / clusters


@dataclass(frozen=True)
class Configuration:
    pos: np.ndarray  # (N, 2) in [0, L)^2
    L: float
    gamma: float = 0.0

    @property
    def n(self) -> int:
        return self.pos.shape[0]

    @property
    def c(self) -> float:
        return self.n * math.pi / self.L ** 2


def mc_sweep_python(pos, order, moves, step, L, dmin) -> int:
    """One hard-disc Monte Carlo sweep in plain numpy (the twin of the compiled ``_mc_sweep``):
    sphere ``order[q]`` tries the move ``step * moves[q]`` and takes it if every minimum-image
    centre distance stays >= ``dmin``. Moves ``pos`` in place; returns the moves accepted."""
    accepted = 0
    for q, k in enumerate(order):
        trial = pos[k] + step * moves[q]
        d = minimum_image(pos - trial, L, 0.0)
        d[k] = L  # itself
        if np.min(np.hypot(d[:, 0], d[:, 1])) >= dmin:
            pos[k] = trial
            accepted += 1
    return accepted


@numba.njit(cache=True)
def _mc_sweep(pos, order, moves, step, L, dmin):
    # mc_sweep_python, the same arithmetic (lattice.minimum_image at gamma = 0) pair by pair
    accepted = 0
    n = pos.shape[0]
    for q in range(order.shape[0]):
        k = order[q]
        tx = pos[k, 0] + step * moves[q, 0]
        ty = pos[k, 1] + step * moves[q, 1]
        ok = True
        for m in range(n):
            if m == k:
                continue
            dy = pos[m, 1] - ty
            dy -= np.floor(dy / L + 0.5) * L
            dx = pos[m, 0] - tx
            dx -= np.floor(dx / L + 0.5) * L
            if np.hypot(dx, dy) < dmin:
                ok = False
                break
        if ok:
            pos[k, 0] = tx
            pos[k, 1] = ty
            accepted += 1
    return accepted


def random_configuration(n: int, c: float, seed: int, gap: float = 0.05, sweeps: int = 200) -> Configuration:
    """A random non-overlapping configuration (every surface gap >= ``gap``), reproducible from
    ``seed``: start from a square lattice (which holds any c < pi/4 with gaps
    L/ceil(sqrt n) - 2) and randomise by hard-disc Monte Carlo (``sweeps`` attempted moves per
    sphere, step adapted to about half acceptance)."""
    check_cell(n, c)
    L = box_side(n, c)
    m = math.ceil(math.sqrt(n))
    spacing = L / m
    if lattice_start_gap(n, c) < gap:
        raise InputError(f"c = {c} with n = {n} leaves lattice gaps {spacing - 2:.3g} < the requested "
                         f"minimum gap {gap}: lower c or the gap")
    rng = np.random.default_rng(seed)
    sites = np.array([((k % m) + 0.5, (k // m) + 0.5) for k in range(m * m)]) * spacing
    pos = sites[np.sort(rng.choice(m * m, n, replace=False))]
    step = 0.5 * (spacing - 2.0 - gap) + 0.05
    dmin = 2.0 + gap
    for _ in range(sweeps):
        order = rng.permutation(n)
        moves = rng.uniform(-1.0, 1.0, (n, 2))   # the same numbers as one draw of 2 per move
        accepted = _mc_sweep(pos, order, moves, step, L, dmin)
        rate = accepted / n
        step *= 1.1 if rate > 0.5 else 0.9
        step = min(step, 0.5 * L)
    return Configuration(wrap(pos, L, 0.0), L, 0.0)
