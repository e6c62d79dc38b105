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

from .. import _kernel_cache
from ..errors import InputError
from .lattice import minimum_image, reduce_strain, wrap
from .spec import PARAMS, START_METHODS, lattice_start_gap

_kernel_cache.install()   # compiled kernels are reused only while every kernel module is unchanged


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


def overlap_relaxation_python(pos, L, dmin, push, step) -> int:
    """One steepest-descent step of the harmonic overlap energy E = sum (push - r)^2 / 2 over the
    pairs closer than ``push`` (plain numpy: the twin of the compiled ``_overlap_step``): every
    centre moves by ``step`` times its force, then wraps into [0, L). Moves ``pos`` in place;
    returns how many pairs were closer than ``dmin`` before the step."""
    i, j = np.triu_indices(pos.shape[0], 1)
    d = minimum_image(pos[j] - pos[i], L, 0.0)
    r = np.hypot(d[:, 0], d[:, 1])
    near = r < push
    i, j, d, r = i[near], j[near], d[near], r[near]
    unit = np.where(r[:, None] > 0.0, d / np.where(r > 0.0, r, 1.0)[:, None], np.array([1.0, 0.0]))
    push_ij = (push - r)[:, None] * unit
    force = np.zeros_like(pos)
    for q in range(len(i)):                 # the compiled kernel's order of additions
        force[i[q]] -= push_ij[q]
        force[j[q]] += push_ij[q]
    pos[:] = np.mod(pos + step * force, L)
    return int(np.count_nonzero(r < dmin))


@numba.njit(cache=True)
def _overlap_step(pos, L, dmin, push, step):
    # overlap_relaxation_python, the same arithmetic pair by pair (i < j in row order)
    n = pos.shape[0]
    force = np.zeros_like(pos)
    overlapping = 0
    for i in range(n):
        for j in range(i + 1, n):
            dy = pos[j, 1] - pos[i, 1]
            dy -= np.floor(dy / L + 0.5) * L
            if abs(dy) >= push:
                continue
            dx = pos[j, 0] - pos[i, 0]
            dx -= np.floor(dx / L + 0.5) * L
            r = np.hypot(dx, dy)
            if r >= push:
                continue
            if r < dmin:
                overlapping += 1
            ux, uy = (dx / r, dy / r) if r > 0.0 else (1.0, 0.0)
            fx, fy = (push - r) * ux, (push - r) * uy
            force[i, 0] -= fx
            force[i, 1] -= fy
            force[j, 0] += fx
            force[j, 1] += fy
    for i in range(n):
        pos[i, 0] = np.mod(pos[i, 0] + step * force[i, 0], L)
        pos[i, 1] = np.mod(pos[i, 1] + step * force[i, 1], L)
    return overlapping


#: The disordered start (:func:`disordered_centres`): pairs are pushed apart to PUSH_FACTOR x the
#: required centre distance, so that the geometric approach of steepest descent reaches the
#: required distance itself in finitely many steps; the step is stable for up to 1/(2 RELAX_STEP)
#: = 5 overlapping neighbours per sphere and far below the harmonic energy's stiffest mode
#: otherwise; MAX_RELAX_STEPS bounds the descent (1600 to 3600 steps at c = 0.74 to 0.78, N = 400).
PUSH_FACTOR = 1.01
RELAX_STEP = 0.1
MAX_RELAX_STEPS = 100_000


def disordered_centres(n: int, L: float, gap: float, rng) -> np.ndarray:
    """(n, 2) centres in [0, L)^2 with every surface gap >= ``gap`` and no memory of a lattice:
    uniform random centres, then steepest descent on the harmonic overlap energy until no pair
    is closer than 2 + ``gap`` (the soft-disc minimisation of O'Hern et al. 2003; below
    jamming it ends with no overlap; docs/sd.md section 1)."""
    pos = rng.uniform(0.0, L, (n, 2))
    dmin = 2.0 + gap
    for _ in range(MAX_RELAX_STEPS):
        if _overlap_step(pos, L, dmin, PUSH_FACTOR * dmin, RELAX_STEP) == 0:
            # the last step moved the centres after the count: check the result itself
            if min_gap(pos, L, 0.0) >= gap:
                return pos
    raise InputError(f"the disordered start found no configuration of {n} spheres with gaps >= {gap} "
                     f"in a cell of side {L:.6g} after {MAX_RELAX_STEPS} relaxation steps: lower c")


def random_configuration(n: int, c: float, seed: int, gap: float = 0.05, sweeps: int = 200,
                         start: str = "lattice") -> Configuration:
    """A random non-overlapping configuration (every surface gap >= ``gap``), reproducible from
    ``seed``. ``start = "lattice"``: the spheres on randomly chosen sites of a square lattice
    (which holds any c < pi/4 with gaps L/ceil(sqrt n) - 2); ``"disordered"``: uniform random
    centres with the overlaps relaxed away (:func:`disordered_centres`). Then hard-disc Monte
    Carlo randomises either (``sweeps`` attempted moves per sphere, step adapted to about half
    acceptance). Above c = 0.7 the lattice start keeps its square order through the sweeps
    (bond order psi4 0.9-1.0: results/beyond/README.md section 5); the disordered one has none."""
    check_cell(n, c)
    L = box_side(n, c)
    rng = np.random.default_rng(seed)
    if start == "lattice":
        m = math.ceil(math.sqrt(n))
        spacing = L / m
        if lattice_start_gap(n, c) < gap:
            raise InputError(f"c = {c} with n = {n} leaves lattice gaps {spacing - 2:.3g} < the requested "
                             f"minimum gap {gap}: lower c or the gap")
        sites = np.array([((k % m) + 0.5, (k // m) + 0.5) for k in range(m * m)]) * spacing
        pos = sites[np.sort(rng.choice(m * m, n, replace=False))]
        step = 0.5 * (spacing - 2.0 - gap) + 0.05
    elif start == "disordered":
        pos = disordered_centres(n, L, gap, rng)
        step = 0.5 * (math.sqrt(math.pi / c) - 2.0 - gap) + 0.05   # as the lattice of a square n
    else:
        raise InputError(f"start must be one of {START_METHODS}, got {start!r}", key="start", value=start)
    dmin = 2.0 + gap
    for _ in range(sweeps):
        order = rng.permutation(n)
        moves = rng.uniform(-1.0, 1.0, (n, 2))   # the same numbers as one draw of 2 per move
        accepted = _mc_sweep(pos, order, moves, step, L, dmin)
        rate = accepted / n
        step *= 1.1 if rate > 0.5 else 0.9
        step = min(step, 0.5 * L)
    return Configuration(wrap(pos, L, 0.0), L, 0.0)
