"""Cluster statistics of a configuration of the sheared periodic cell: sizes, the size
distribution n_m, the largest cluster and whether a cluster spans (wraps around) the cell.

Definitions (Wilson & Davis 2002, section 3.2, after Bouillot et al. 1982): two spheres (radius
a = 1) are *joined* when their surface gap is below ``gap`` = 0.1 a, i.e. their centre distance
is below 2 + gap = 2.1, through any periodic image of the Lees-Edwards lattice b1 = (L, 0),
b2 = (gamma L, L) (:mod:`.lattice`); a *cluster* is a connected set of joined spheres.

* ``cluster_sizes(labels)``: the number of spheres of each cluster (index = cluster id).
* ``size_distribution(labels)``: n_m, the number of clusters of m spheres **per sphere**,
  n_m = (number of clusters of size m) / N, summed over frames when several label arrays are
  given (n_m = total count of size-m clusters / total spheres). This is the per-site
  normalisation of percolation theory (Stauffer & Aharony 1994, Introduction to Percolation
  Theory, 2nd ed.: their n_s with spheres for sites), so
  sum_m m n_m = 1 and the paper's eq. 3.3, <m> = sum_m m n_m / sum_m n_m = N / N_c, is
  1 / sum_m n_m (over frames: the ratio of the totals, N_total / N_c,total).
* ``largest_fraction(labels)``: the largest cluster's size over N.
* ``spanning(pos, box, gamma, gap)``: one row per cluster with its size and whether it wraps.

**Spanning.** A cluster spans the periodic cell when it contains a closed path (a cycle of
joined pairs) whose accumulated image displacement is a nonzero lattice vector w = n1 b1 +
n2 b2: followed in the plane (unwrapped), the path ends on a periodic copy of the sphere it
started from. Detection: breadth-first search from the cluster's lowest sphere, giving each
sphere reached an unwrapped position u_j = u_i + r_ij along the edge used (r_ij the separation
of the joining image); an edge from i to an already visited sphere j closes a cycle with
displacement d = u_i + r_ij - u_j, a lattice vector (the edge's image minus the tree path's
images). The displacements of the non-tree edges generate every cycle's displacement (the
fundamental cycles of the BFS tree span the cycle space), so the cluster spans iff one of them
is nonzero, and the integer lattice they generate is the cluster's *winding lattice*. Reported:
``rank`` 0 (no wrap), 1 (a strand that wraps one way, e.g. a chain around the cell) or 2 (wraps
in two independent directions); ``b1`` / ``b2``: some winding has n1 != 0 / n2 != 0. The
integers (n1, n2) are those of the basis at the strain reduced to [-1/2, 1/2)
(:func:`.lattice.reduce_strain`), the lattice ``find_pairs`` uses: n2 (crossings of the sheared
y boundary) does not depend on the representative, n1 does only when n2 != 0.

Pairs come from :func:`.nearfield.find_pairs` with cut-off 2 + gap, which enumerates every image
within the cut-off (several images of one pair in a cell smaller than about twice the cut-off).
Its rows with i == j are a sphere joined to its own image n != 0 (only when the cut-off exceeds
the cell's period, L (1 - |gamma|) < 2.1 or so): such a sphere spans by itself, and the row
enters the search as a cycle of one edge with displacement n. The labels are the connected
components of these pairs, numbered by each cluster's lowest sphere index as in
:func:`.cell.cluster_labels`; they equal ``cell.cluster_labels`` whenever that function's
nearest-image pairs are exact (2 + gap < L (1 - |gamma|)/2; test), and are also right in smaller
cells, where a pair joined only through a farther image exists.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np
import pandas as pd

from .lattice import reduce_strain
from .nearfield import find_pairs

#: The paper's cluster criterion: surface gap below 0.1 a (section 3.2).
GAP = 0.1
SPAN_COLUMNS = ["cluster", "size", "spans", "b1", "b2", "rank", "windings"]


def bonds(pos: np.ndarray, box: float, gamma: float, gap: float = GAP):
    """(i, j, r): every joined pair (i <= j, r = x_j + n - x_i the separation of the joining
    image n, centre distance < 2 + gap), rows i == j included (a sphere joined to its own image)."""
    return find_pairs(np.asarray(pos, dtype=float), box, gamma, 2.0 + gap)


def _labels_from_bonds(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if n == 0:
        return np.zeros(0, dtype=np.int64)
    graph = coo_matrix((np.ones(len(i), dtype=np.int8), (i, j)), shape=(n, n))
    _, lab = connected_components(graph, directed=False)
    first = np.full(lab.max() + 1, n, dtype=np.int64)
    np.minimum.at(first, lab, np.arange(n))
    rank = np.empty_like(first)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    return rank[lab].astype(np.int64)


def labels(pos: np.ndarray, box: float, gamma: float, gap: float = GAP) -> np.ndarray:
    """(N,) cluster id of every sphere, 0 .. N_c - 1 in the order of each cluster's lowest sphere."""
    i, j, _ = bonds(pos, box, gamma, gap)
    return _labels_from_bonds(len(pos), i, j)


def cluster_sizes(labels: np.ndarray) -> np.ndarray:
    """(N_c,) number of spheres in each cluster, indexed by cluster id."""
    lab = np.asarray(labels, dtype=np.int64)
    return np.bincount(lab) if len(lab) else np.zeros(0, dtype=np.int64)


def size_distribution(labels: np.ndarray | Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(m, n_m, counts) for m = 1 .. the largest size: ``counts[k]`` clusters of size m[k] and
    n_m = counts / N, the number of clusters of size m per sphere (module docstring). A sequence
    of label arrays (frames) is pooled: counts summed, divided by the total number of spheres."""
    frames = isinstance(labels, (list, tuple)) and len(labels) > 0 and np.ndim(labels[0]) == 1
    arrays = [np.asarray(a) for a in labels] if frames else [np.asarray(labels)]
    total = sum(len(a) for a in arrays)
    sizes = np.concatenate([cluster_sizes(a) for a in arrays]) if arrays else np.zeros(0, np.int64)
    if not total:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64)
    counts = np.bincount(sizes)[1:]
    m = np.arange(1, len(counts) + 1)
    return m, counts / total, counts


def largest_fraction(labels: np.ndarray) -> float:
    """The largest cluster's number of spheres over N."""
    s = cluster_sizes(labels)
    return float(s.max() / len(labels)) if len(s) else float("nan")


def _lattice_coords(d: np.ndarray, box: float, g: float) -> tuple[int, int]:
    n2 = d[1] / box
    n1 = (d[0] - g * box * n2) / box
    return int(round(n1)), int(round(n2))


def _winding_basis(vectors: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """A basis of the integer lattice generated by ``vectors`` (row reduction by the Euclidean
    algorithm: the Hermite normal form of a 2-column integer matrix)."""
    rows = [list(v) for v in vectors if v != (0, 0)]
    basis = []
    for col in (1, 0):
        piv = [r for r in rows if r[col] != 0]
        rest = [r for r in rows if r[col] == 0]
        while len(piv) > 1:
            piv.sort(key=lambda r: abs(r[col]))
            p = piv[0]
            new = [p]
            for r in piv[1:]:
                q = r[col] // p[col]
                r2 = [r[0] - q * p[0], r[1] - q * p[1]]
                (new if r2[col] != 0 else rest).append(r2)
            piv = new
        if piv:
            p = piv[0]
            if p[col] < 0:
                p = [-p[0], -p[1]]
            basis.append(tuple(p))
        rows = [r for r in rest if r != [0, 0]]
    if len(basis) == 2 and basis[1][0]:          # reduce the first row's n1 modulo the second's
        (a, p), (q, _) = basis
        basis[0] = (a % abs(q), p)
    return [tuple(b) for b in basis]


def spanning(pos: np.ndarray, box: float, gamma: float, gap: float = GAP) -> pd.DataFrame:
    """One row per cluster (columns :data:`SPAN_COLUMNS`, sorted by cluster id): ``size``,
    ``spans`` (it wraps around the cell), ``b1``, ``b2`` (some winding has n1 != 0, n2 != 0),
    ``rank`` of the winding lattice (0, 1, 2) and ``windings``, a basis of it as text
    ``"(n1,n2);..."`` (empty if none). Algorithm and conventions: module docstring."""
    return _span_table(pos, box, gamma, gap)[1]


def _span_table(pos, box, gamma, gap):
    pos = np.asarray(pos, dtype=float)
    n = len(pos)
    g = reduce_strain(float(gamma))
    i, j, r = bonds(pos, box, g, gap)
    lab = _labels_from_bonds(n, i, j)
    adj: list[list[tuple[int, np.ndarray]]] = [[] for _ in range(n)]
    self_wraps: dict[int, list[tuple[int, int]]] = {}
    for a, b, d in zip(i.tolist(), j.tolist(), r):
        if a == b:
            self_wraps.setdefault(a, []).append(_lattice_coords(d, box, g))
            continue
        adj[a].append((b, d))
        adj[b].append((a, -d))
    sizes = cluster_sizes(lab)
    unwrapped = np.full((n, 2), np.nan)
    seen = np.zeros(n, dtype=bool)
    rows = []
    for cl in range(len(sizes)):
        root = int(np.argmax(lab == cl))
        windings: list[tuple[int, int]] = []
        seen[root] = True
        unwrapped[root] = pos[root]
        queue = deque([root])
        while queue:
            a = queue.popleft()
            windings += self_wraps.get(a, [])
            for b, d in adj[a]:
                ub = unwrapped[a] + d
                if not seen[b]:
                    seen[b] = True
                    unwrapped[b] = ub
                    queue.append(b)
                else:
                    w = _lattice_coords(ub - unwrapped[b], box, g)
                    if w != (0, 0):
                        windings.append(w)
        basis = _winding_basis(windings)
        rows.append({"cluster": cl, "size": int(sizes[cl]), "spans": bool(basis),
                     "b1": any(v[0] != 0 for v in basis), "b2": any(v[1] != 0 for v in basis),
                     "rank": len(basis), "windings": ";".join(f"({a},{b})" for a, b in basis)})
    return lab, pd.DataFrame(rows, columns=SPAN_COLUMNS)


def frame_statistics(pos: np.ndarray, box: float, gamma: float, gap: float = GAP) -> dict:
    """The cluster statistics of one configuration: ``n``, ``clusters`` (N_c), ``mean_size``
    (N / N_c, eq. 3.3), ``largest_fraction``, ``spans`` (1.0 if some cluster wraps, else 0.0),
    ``spans_b1``, ``spans_b2``, ``spanning_fraction`` (spheres in wrapping clusters over N) and
    ``labels`` (for :func:`size_distribution`)."""
    lab, t = _span_table(pos, box, gamma, gap)
    n = len(pos)
    sizes = t["size"].to_numpy(np.int64)
    return {"n": n, "clusters": len(t), "mean_size": n / len(t) if len(t) else float("nan"),
            "largest_fraction": float(sizes.max() / n) if n else float("nan"),
            "spans": float(t["spans"].any()), "spans_b1": float(t["b1"].any()), "spans_b2": float(t["b2"].any()),
            "spanning_fraction": float(sizes[t["spans"].to_numpy(bool)].sum() / n) if n else float("nan"),
            "labels": lab}
