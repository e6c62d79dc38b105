"""The Lees-Edwards lattice of the sheared periodic cell: the one place for its arithmetic.

The cell is a square of side L; at accumulated strain gamma its image lattice is b1 = (L, 0),
b2 = (gamma L, L) (docs/sd.md section 1, docs/sd_farfield.md section 3.4). Image (m1, m2) of a
point is the point displaced by m1 b1 + m2 b2 = (m1 L + m2 gamma L, m2 L). The lattice is the
same set of points at gamma and gamma + 1 (relabel m1 -> m1 + m2).

Python (numpy) functions:

* :func:`reduce_strain` -- the equivalent strain in [-1/2, 1/2) (the Lees-Edwards reset);
* :func:`minimum_image` -- a separation moved to the cell around the origin (nearest image);
* :func:`wrap` -- positions moved into the primary cell [0, L)^2;
* :func:`images` -- every lattice vector with |m1|, |m2| <= m (the slow direct sums).

numba helpers (``inline="always"``: numba inlines them into the calling kernel before LLVM
sees it, so their arithmetic is compiled with the caller's own options, e.g. the fused
multiply-adds of ``_ewald_kernels.grand_mobility_matrix``, exactly as if written there):

* :func:`image_window` -- a separation reduced to the cell around the origin, and the rows
  m2 of the images that can lie within a cut-off;
* :func:`image_row` -- for one row m2: its y, the x of its m1 = 0 image and the columns m1
  within the cut-off.

Every image enumeration of the package goes through these two: the real-space Ewald sums
(``_ewald_kernels.real_space`` and ``grand_mobility_matrix``) and the pair search
(``nearfield._pairs_kernel``, hence the contact candidates of ``contact``). A kernel loops

    dx, dy, m2lo, m2hi = image_window(dx, dy, L, gamma, rc)
    for m2 in range(m2lo, m2hi + 1):
        y, x0, m1lo, m1hi = image_row(dx, dy, m2, L, gamma, rc * rc)
        for m1 in range(m1lo, m1hi + 1):
            x = x0 + m1 * L            # image (m1, m2) of the reduced separation; keep x^2 + y^2 < rc^2

**Rounding convention.** Every "nearest lattice index" is n = floor(u + 1/2), i.e. u is
brought into [-1/2, 1/2) (half-integers go down: u = 1/2 -> -1/2). This is the strain reset,
the reduction of a separation in the kernels and the minimum image; the wrap into the cell
uses floor(u), i.e. [0, 1). Rounding half to even (Python's ``round``, ``np.round``) would not
be a function of the lattice class at exact half-integers (it sends 1/2 to 1/2 but 3/2 to -1/2).
Until this module, ``farfield`` and ``nearfield.find_pairs`` reduced the strain with
gamma - round(gamma) and ``cell.minimum_image`` used ``np.round``. On everything the simulation
feeds them the two conventions give the same bits: ``simulate.Model`` passes the kernels
``reduce_strain(gamma)``, on whose values (in [-1/2, 1/2), never 1/2 - 2^-54, see below) both
are the identity; and ``minimum_image`` (cluster sizes, the Monte Carlo start) is applied to
continuous random separations, which are never exact ties. Direct calls at gamma = k + 1/2
with k even (e.g. ``ewald_setup(L, 0.5)``, ``find_pairs(pos, L, 2.5, ...)``), or at a
separation with dy/L or dx/L exactly a half-integer, now start from the other of the two
equivalent representatives: the same lattice, so the same matrix and pairs to rounding
(1e-16 relative), but not the same bits as before.

One floating-point caveat of floor(u + 1/2): for u = 1/2 - 2^-54 (the largest double below
1/2) the sum u + 1/2 rounds up to 1. So ``reduce_strain(0.49999999999999994)`` is -1/2 (a
strain error of 2^-54, a lattice off by 1e-16 L), and a separation with dy/L equal to that
value goes to the row near -L/2 rather than +L/2 (harmless: the kernels enumerate every image
within the cut-off from either). For every other double gamma with |gamma| < 2^52 the strain
reduction is exact (gamma - floor(gamma + 1/2) is computed without rounding, by Sterbenz's
lemma), so the reduced strain gives exactly the same lattice (tests/sd/test_lattice.py checks
both against exact rational arithmetic). This is the behaviour the pinned runs were made with,
and it is kept as it is.

Caching: the kernels that inline these helpers are compiled with ``cache=True``, and numba's
cache is keyed on the caller's own source file only. After editing this file, delete the
``__pycache__/*.nbi`` / ``*.nbc`` of ``_ewald_kernels`` and ``nearfield`` (or touch those files).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .. import _kernel_cache

_kernel_cache.install()   # compiled kernels are reused only while every kernel module is unchanged


# ============================================================================================
# Python (numpy)
# ============================================================================================
def reduce_strain(gamma: float) -> float:
    """The equivalent strain gamma - floor(gamma + 1/2), in [-1/2, 1/2): the image lattice is
    periodic in gamma with period 1 (rounding convention: module docstring). The result has
    the type of ``gamma`` (a Python float for a Python float)."""
    return gamma - math.floor(gamma + 0.5)


def minimum_image(d: np.ndarray, L: float, gamma: float) -> np.ndarray:
    """Separation(s) d (..., 2) moved by a lattice vector into the cell around the origin: the
    row n2 = floor(d_y/L + 1/2), then the column of the sheared row, so the result has y and x
    in [-L/2, L/2) (up to rounding). It is the nearest image whenever some image is closer
    than L (1 - |gamma|)/2, the only case the callers use (pair cut-offs below L/2)."""
    d = np.array(d, dtype=float, copy=True)
    ny = np.floor(d[..., 1] / L + 0.5)
    d[..., 1] -= ny * L
    d[..., 0] -= ny * gamma * L
    d[..., 0] -= np.floor(d[..., 0] / L + 0.5) * L
    return d


def wrap(pos: np.ndarray, L: float, gamma: float) -> np.ndarray:
    """Positions (N, 2) moved into the primary cell [0, L)^2: crossing y = L (or 0) shifts x by
    -gamma L (or +gamma L), the Lees-Edwards image; x is then wrapped plainly. (A coordinate
    less than half an ulp of L below 0 comes out as L itself: p + L rounds to L.)"""
    p = np.array(pos, dtype=float, copy=True)
    ny = np.floor(p[:, 1] / L)
    p[:, 1] -= ny * L
    p[:, 0] -= ny * gamma * L
    p[:, 0] -= np.floor(p[:, 0] / L) * L
    return p


def images(L: float, gamma: float, m: int) -> np.ndarray:
    """Every lattice vector m1 b1 + m2 b2 with |m1|, |m2| <= m: ((2m + 1)^2, 2), in the order
    m1 = -m..m (outer), m2 = -m..m (inner), each computed as ((m1 + gamma m2) L, m2 L)."""
    n1, n2 = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
    return np.stack([(n1 + gamma * n2).ravel() * L, n2.ravel() * L], axis=1)


# ============================================================================================
# numba helpers of the image loops (inlined into the kernels)
# ============================================================================================
@numba.njit(inline="always")
def image_window(dx, dy, box, gamma, cutoff):
    """The separation (dx, dy) reduced to the cell around the origin -- row n2 =
    floor(dy/L + 1/2), then column n1 = floor(dx'/L + 1/2) of the sheared row -- and the rows
    m2lo..m2hi of its images that can lie within ``cutoff`` (|dy + m2 L| <= cutoff).

    Returns (dx, dy, m2lo, m2hi). ``gamma`` must be the strain the caller's images use (the
    kernels are given a strain reduced by :func:`reduce_strain`)."""
    n2 = math.floor(dy / box + 0.5)
    dy -= n2 * box
    dx -= n2 * gamma * box
    n1 = math.floor(dx / box + 0.5)
    dx -= n1 * box
    return dx, dy, int(math.ceil((-cutoff - dy) / box)), int(math.floor((cutoff - dy) / box))


@numba.njit(inline="always")
def image_row(dx, dy, m2, box, gamma, cut2):
    """Row m2 of the images (dx + m1 L + m2 gamma L, dy + m2 L) of a separation, within the
    cut-off radius sqrt(cut2).

    Returns (y, x0, m1lo, m1hi): the row's y = dy + m2 L, the x of its m1 = 0 image
    x0 = dx + m2 gamma L, and the columns m1lo..m1hi with |x0 + m1 L| <= sqrt(cut2 - y^2); an
    empty range (m1lo > m1hi, x0 = 0) if the row does not reach inside the cut-off
    (y^2 >= cut2). The caller forms x = x0 + m1 L and keeps the images with x^2 + y^2 < cut2."""
    y = dy + m2 * box
    rem = cut2 - y * y
    if rem <= 0.0:
        return y, 0.0, 1, 0
    xmax = math.sqrt(rem)
    x0 = dx + m2 * gamma * box
    return y, x0, int(math.ceil((-xmax - x0) / box)), int(math.floor((xmax - x0) / box))
