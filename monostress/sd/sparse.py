"""Sparse near field: R_lub as a scipy.sparse matrix, and the lubrication-only SD system solved
by a sparse direct factorisation (docs/sd_scale_solve.md).

* :func:`lubrication_sparse` -- L = sum over the pairs within the cut-off of R_lub = R2B - R2B,inf
  (exactly the blocks :class:`.solve.System` scatters densely: :func:`.nearfield.find_pairs`,
  :func:`.nearfield.lubrication` with no second cut-off, images included, a sphere's own image
  folded onto its diagonal block) as a 6N x 6N CSR matrix in O(N): the block values from the
  numba pair kernel, scattered straight into CSR with sorted columns by :func:`_pair_csr`
  (one particle in several pairs: its entries summed in place, pairs in order).
* :class:`NearField` -- that matrix split into the four blocks L_FU, L_FE, L_SU, L_SE of the
  ``"blocks"`` layout (velocity part [:3N], strain part [3N:]), and the pair list.
* :class:`SparseFactor` -- sparse LDL^T of a symmetric matrix (QDLDL with an approximate
  minimum-degree ordering; scipy has no sparse Cholesky); ``solve`` for one or several
  right-hand sides.
* :class:`LubricationSystem` -- the ``far_field = "none"`` resistance problem
  (R = R_self + L) with the interface of :class:`.solve.System` that :mod:`.contact` and
  :func:`.solve.result` use (``n``, ``shear_rate``, ``pairs``, ``v_shear``, ``response``,
  ``velocities``, ``stresslets``), factorised once; nothing of size 6N x 6N is dense.

R_FU = L_FU + diag(6 pi, 6 pi, 8 pi) is symmetric positive definite for non-overlapping spheres
(L is positive semi-definite, docs/sd_nearfield.md section 3), so the factorisation needs no
pivoting for stability; it equals the dense Cholesky of :class:`.solve.System` to rounding
times the condition number (tests/sd/test_sparse.py).
"""

from __future__ import annotations

import math
import warnings

import numba
import numpy as np
import qdldl
import scipy.sparse as sp

from .. import _kernel_cache
from ..errors import InputError
from .nearfield import DEFAULT_CUTOFF, SELF_RESISTANCE, _layout_blocks, _layout_particles, find_pairs, lubrication

_kernel_cache.install()   # compiled kernels are reused only while every kernel module is unchanged

LAYOUTS = ("blocks", "particles")


def layout_index(n: int, layout: str = "blocks") -> np.ndarray:
    """(n, 6) global index of (particle, local component F_x, F_y, T_z, S1, S2, S3)."""
    if layout == "blocks":
        return _layout_blocks(n)
    if layout == "particles":
        return _layout_particles(n)
    raise InputError(f"layout must be one of {LAYOUTS}, got {layout!r}")


@numba.njit(cache=True)
def _pair_csr(n, idx, i, j, blocks):
    """(indptr, indices, data) of the 6n x 6n CSR matrix sum_p of the (12, 12) blocks of pairs
    (i_p, j_p) scattered onto rows and columns [idx[i_p], idx[j_p]], with every row's columns
    sorted and each entry summed once (no duplicates). The pattern: row idx[a, r] holds the six
    columns idx[b, :] of every particle b that shares a pair with a (a itself included). Entries
    are summed in pair order."""
    npair = i.shape[0]
    start = np.zeros(n + 1, np.int64)
    for p in range(npair):
        start[i[p] + 1] += 2
        start[j[p] + 1] += 2
    for a in range(n):
        start[a + 1] += start[a]
    nb = np.empty(start[n], np.int64)
    fill = start[:n].copy()
    for p in range(npair):
        a, b = i[p], j[p]
        nb[fill[a]] = a
        nb[fill[a] + 1] = b
        fill[a] += 2
        nb[fill[b]] = b
        nb[fill[b] + 1] = a
        fill[b] += 2
    cnt = np.zeros(n, np.int64)                 # distinct neighbours, sorted, at nb[start[a]:]
    for a in range(n):
        s, e = start[a], start[a + 1]
        if e > s:
            seg = np.sort(nb[s:e])
            k = 0
            for t in range(seg.shape[0]):
                if k == 0 or seg[t] != nb[s + k - 1]:
                    nb[s + k] = seg[t]
                    k += 1
            cnt[a] = k
    size = 6 * n
    colpos = np.empty(6 * start[n], np.int64)   # (neighbour slot, component) -> place in the row
    rowlen = np.zeros(size, np.int64)
    for a in range(n):
        m = 6 * cnt[a]
        if m == 0:
            continue
        cols = np.empty(m, np.int64)
        for k in range(cnt[a]):
            for c in range(6):
                cols[6 * k + c] = idx[nb[start[a] + k], c]
        order = np.argsort(cols)
        for t in range(m):
            colpos[6 * start[a] + order[t]] = t
        for r in range(6):
            rowlen[idx[a, r]] = m
    indptr = np.zeros(size + 1, np.int64)
    for g in range(size):
        indptr[g + 1] = indptr[g] + rowlen[g]
    indices = np.empty(indptr[size], np.int64)
    data = np.zeros(indptr[size])
    for a in range(n):
        for k in range(cnt[a]):
            for c in range(6):
                t = colpos[6 * (start[a] + k) + c]
                col = idx[nb[start[a] + k], c]
                for r in range(6):
                    indices[indptr[idx[a, r]] + t] = col
    pair = np.empty(2, np.int64)
    for p in range(npair):
        pair[0], pair[1] = i[p], j[p]
        for sa in range(2):
            a = pair[sa]
            s, e = start[a], start[a] + cnt[a]
            for sb in range(2):
                b = pair[sb]
                lo, hi = s, e - 1                # the slot of b among a's neighbours
                while lo < hi:
                    mid = (lo + hi) // 2
                    if nb[mid] < b:
                        lo = mid + 1
                    else:
                        hi = mid
                base = 6 * lo
                for r in range(6):
                    row0 = indptr[idx[a, r]]
                    for c in range(6):
                        data[row0 + colpos[base + c]] += blocks[p, 6 * sa + r, 6 * sb + c]
    return indptr, indices, data


def assemble_pairs(n: int, i, j, blocks, layout: str = "blocks") -> sp.csr_matrix:
    """sum over pairs of the (P, 12, 12) blocks scattered onto particles (i, j), as 6N x 6N CSR
    with sorted columns and no duplicates (the sparse twin of :func:`.nearfield.add_pair_blocks`
    on a zero matrix), assembled in O(P) by :func:`_pair_csr`. Equal to the COO route (every
    block entry as a triplet, duplicates summed by scipy; the twin in tests/sd/test_sparse.py)
    to rounding (the order of the sums differs), with the same pattern."""
    idx = np.ascontiguousarray(layout_index(n, layout), dtype=np.int64)
    i = np.ascontiguousarray(i, dtype=np.int64)
    j = np.ascontiguousarray(j, dtype=np.int64)
    size = 6 * n
    if i.size == 0:
        return sp.csr_matrix((size, size))
    indptr, indices, data = _pair_csr(n, idx, i, j, np.ascontiguousarray(blocks, dtype=float))
    mat = sp.csr_matrix((data, indices, indptr), shape=(size, size))
    mat.has_sorted_indices = True
    mat.has_canonical_format = True
    return mat


def lubrication_sparse(pos, box: float, gamma: float, cutoff: float = DEFAULT_CUTOFF, layout: str = "blocks"):
    """(L, pairs): L = sum of R_lub over every pair (images included) closer than ``cutoff`` as a
    6N x 6N CSR matrix in ``layout``, and the pair list (i, j, r) of :func:`.nearfield.find_pairs`.
    Equal to :func:`.solve.lubrication_matrix` to rounding (the order of the sums differs)."""
    pos = np.ascontiguousarray(pos, dtype=float)
    n = pos.shape[0]
    i, j, r = find_pairs(pos, box, gamma, cutoff)
    blocks = lubrication(r, cutoff=np.inf) if len(i) else np.zeros((0, 12, 12))
    return assemble_pairs(n, i, j, blocks, layout), (i, j, r)


class NearField:
    """The lubrication matrix L of one configuration in the ``"blocks"`` layout, split into
    L_FU (3N x 3N), L_FE (3N x 3N), L_SU, L_SE (CSR), with the pair list ``pairs``."""

    def __init__(self, pos, box: float, gamma: float, cutoff: float = DEFAULT_CUTOFF):
        self.n = n = np.asarray(pos).shape[0]
        self.k = k = 3 * n
        mat, self.pairs = lubrication_sparse(pos, box, gamma, cutoff, "blocks")
        self.matrix = mat
        self.L_FU = mat[:k, :k].tocsr()
        self.L_FE = mat[:k, k:].tocsr()
        self.L_SU = mat[k:, :k].tocsr()
        self.L_SE = mat[k:, k:].tocsr()

    @property
    def npairs(self) -> int:
        return int(len(self.pairs[0]))


@numba.njit(cache=True)
def _ldl_solve(lp, li, lx, d, perm, b, out):
    """out = A^-1 b for the factors A[perm][:, perm] = (I + L) D (I + L)^T (L strictly lower, CSC),
    b and out (m, q) row-major: every column in one sweep of the factors (forward with L, the
    pivots, backward with L^T). Each column's arithmetic is independent of the others'."""
    m, q = b.shape
    z = np.empty((m, q))
    for i in range(m):
        for c in range(q):
            z[i, c] = b[perm[i], c]
    for j in range(m):                       # (I + L) z = P b, column-oriented
        for p in range(lp[j], lp[j + 1]):
            i = li[p]
            f = lx[p]
            for c in range(q):
                z[i, c] -= f * z[j, c]
    for j in range(m):
        for c in range(q):
            z[j, c] /= d[j]
    for j in range(m - 1, -1, -1):           # (I + L)^T w = z, the same columns read as rows
        for p in range(lp[j], lp[j + 1]):
            i = li[p]
            f = lx[p]
            for c in range(q):
                z[j, c] -= f * z[i, c]
    for i in range(m):                       # x = P^T w
        for c in range(q):
            out[perm[i], c] = z[i, c]


class SparseFactor:
    """Sparse LDL^T factorisation of a symmetric matrix: QDLDL (the OSQP project's free
    LDL^T, `qdldl` on PyPI) with an approximate-minimum-degree ordering, A[P][:, P] =
    (I + L) D (I + L)^T, no pivoting (a symmetric positive definite matrix needs none). Only
    the upper triangle of ``a`` is read.

    ``solve(b)``: b (m,) or (m, k). A structurally or numerically zero pivot raises
    :class:`numpy.linalg.LinAlgError`; ``spd`` records whether every pivot was positive, the
    sparse counterpart of a successful Cholesky."""

    def __init__(self, a):
        a = sp.csc_matrix(a)
        a.sum_duplicates()
        self.shape = a.shape
        try:
            self._qd = qdldl.Solver(sp.triu(a, format="csc"), upper=True)
        except RuntimeError as exc:         # QDLDL stops at a zero pivot
            raise np.linalg.LinAlgError(f"sparse LDL^T: singular matrix ({exc})") from None
        lo, d, perm = self._qd.factors()
        if not np.all(np.isfinite(d)) or np.any(d == 0.0):
            raise np.linalg.LinAlgError("sparse LDL^T: zero or non-finite pivot")
        self.spd = bool(np.all(d > 0.0))
        self.nnz = int(lo.nnz + len(d))
        self._lp, self._li = lo.indptr.astype(np.int64), lo.indices.astype(np.int64)
        self._lx, self._d, self._perm = lo.data, np.ascontiguousarray(d), perm.astype(np.int64)

    def solve(self, b) -> np.ndarray:
        b = np.asarray(b, dtype=float)
        if b.size == 0:
            return np.zeros_like(b)
        if b.ndim == 1:
            return self._qd.solve(b)
        if b.shape[1] <= 2:
            out = np.empty(b.shape)
            for q in range(b.shape[1]):
                out[:, q] = self._qd.solve(np.ascontiguousarray(b[:, q]))
            return out
        return self.solve_columns(b)

    def solve_columns(self, b) -> np.ndarray:
        """A^-1 b for b (m, q), q >= 1, always by the numba sweep of :meth:`solve`'s several
        right-hand sides. Each column's arithmetic is independent of the others', so a column
        solved here alone has the same bits as in any batch (test): what lets the contact
        solve add columns to its near-field response without solving the old ones again."""
        b = np.ascontiguousarray(b, dtype=float)
        out = np.empty(b.shape)
        if b.size:
            _ldl_solve(self._lp, self._li, self._lx, self._d, self._perm, b, out)
        return out


def self_resistance(n: int) -> np.ndarray:
    """The isolated-sphere resistance diag(6 pi, 6 pi, 8 pi, (20/3) pi x 3) in the ``"blocks"``
    layout (6N)."""
    return np.concatenate([np.full(2 * n, SELF_RESISTANCE[0]), np.full(n, SELF_RESISTANCE[2]),
                           np.full(3 * n, SELF_RESISTANCE[3])])


def strain_column(n: int, shear_rate: float) -> np.ndarray:
    """y = -E_inf on e1, e2, e3 per sphere (3N): (0, -gammadot/sqrt2, 0) each."""
    return -np.tile([0.0, shear_rate / math.sqrt(2.0), 0.0], n)


class LubricationSystem:
    """The lubrication-only SD problem (``far_field = "none"``: R = R_self + sum R_lub) of one
    configuration, factorised once by :class:`SparseFactor`, with the interface of
    :class:`.solve.System` (velocities of a generalised force f = [F_x, F_y per sphere; T_z],
    stresslets, the response K f = R_FU^-1 f the contact laws use, ``pairs``, ``shear_rate``,
    ``v_shear``). Equal to ``System(..., far_field="none")`` to rounding (tests).

    ``near``: a :class:`NearField` of these positions to use instead of building one."""

    far_field = "none"
    method = "sparse"
    far = None

    def __init__(self, pos, box, gamma, *, far_field="none", lub_cutoff=DEFAULT_CUTOFF, shear_rate=1.0, near=None,
                 **_unused):
        # _unused: the far-field keywords of solve.System (tol, k0, setup, far, method), without effect here
        if far_field != "none":
            raise InputError(f"LubricationSystem is the far_field = 'none' problem, got far_field={far_field!r}")
        pos = np.ascontiguousarray(pos, dtype=float)
        n = pos.shape[0]
        self.n, self.k = n, 3 * n
        self.shear_rate = gd = float(shear_rate)
        self.near = near if near is not None else NearField(pos, box, gamma, lub_cutoff)
        self.pairs = self.near.pairs
        self.y = strain_column(n, gd)
        rself = self_resistance(n)
        self._rs_self = rself[self.k:]
        self._fu = SparseFactor(self.near.L_FU + sp.diags(rself[:self.k]))
        if not self._fu.spd:
            warnings.warn("SD resistance matrix R_FU is not positive definite (overlap?); solved by sparse LDL^T",
                          RuntimeWarning, stacklevel=2)
        self._shear_force = -(self.near.L_FE @ self.y)
        self.v_shear = self._fu.solve(self._shear_force)

    def response(self, f) -> np.ndarray:
        """The velocity response K f to a generalised force f (3N,) or (3N, m), K = R_FU^-1."""
        return self._fu.solve(np.asarray(f, dtype=float))

    #: the scalable contact solve's near-field response (:func:`.contact._splitting`) is exact here
    near_response = response

    def near_response_columns(self, f) -> np.ndarray:
        """:meth:`near_response` of f (3N, q) by :meth:`SparseFactor.solve_columns`."""
        return self._fu.solve_columns(f)

    def velocities(self, f=None) -> np.ndarray:
        return self.v_shear if f is None else self.v_shear + self.response(f)

    def stresslets(self, v, f) -> np.ndarray:
        """Far-field-sign stresslets S (3N) of the solution v of the balance with force f."""
        y = self.y
        return self._rs_self * y + self.near.L_SU @ v + self.near.L_SE @ y
