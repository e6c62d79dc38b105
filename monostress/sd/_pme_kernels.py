"""Numba kernels of the matrix-free far-field operator (private; see :mod:`.farfield_fast`).

Pure kernels: arrays and numbers in, arrays out, ``cache=True``, ``error_model="numpy"``.
The derivation of every formula is in ``docs/sd_scale.md``; the operator they build is the
one of ``farfield.grand_mobility`` (``docs/sd_farfield.md``).

Coordinates. A centre x = (x, y) of the Lees-Edwards cell b1 = (L, 0), b2 = (gamma L, L) has
skew (fractional) coordinates u = ((x - gamma y)/L, y/L), x = u1 b1 + u2 b2; the lattice is
u -> u + integers and k.x = 2 pi (m1 u1 + m2 u2) for k = (2 pi/L)(m1, m2 - gamma m1). Every
kernel takes the skew coordinates wrapped into [0, 1)^2 (``u``).

* real space: a cell list in skew coordinates (``cell_sort``), the pairs (a, b, image) with
  |rho| < rc each once (``real_pairs``), their 6 x 6 blocks from the screened derivatives of
  ``_ewald_kernels._add_screened`` and W (``_ewald_kernels.block_from_derivs``), and the
  sparse block product (``real_apply``);
* reciprocal space: Gaussian window weights on the uniform skew grid (``window_weights``),
  spreading (``spread``) and interpolation (``interpolate``), and the 6 x 6 Fourier kernel
  divided by the squared window transform on the half grid of a real FFT (``kernel_table``)
  and its product with the transformed grids (``kernel_apply``).

Caching: keyed on every kernel module (``monostress/_kernel_cache.py``), so an edit of
``_ewald_kernels`` recompiles these kernels too. ``real_pairs`` compiles the Python source of
``_ewald_kernels.block_from_derivs`` into itself (``inline="always"``, its own dispatcher here), so
its code does not depend on whether another process cached that kernel first.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .. import _kernel_cache
from ._ewald_kernels import NDERIV
from ._ewald_kernels import block_from_derivs as _block_from_derivs_kernel

_kernel_cache.install()   # compiled kernels are reused only while every kernel module is unchanged

SQRT2 = math.sqrt(2.0)
SQRT6 = math.sqrt(6.0)
SQRT_PI = math.sqrt(math.pi)
C8 = 1.0 / (8.0 * math.pi)
#: Upper triangle of the real symmetric 6 x 6 kernel R(k), row-major: entry q is (ROW[q], COL[q]).
NTAB = 21


# ============================================================================================
# real space
# ============================================================================================
@numba.njit(cache=True, error_model="numpy")
def cell_sort(u, nc):
    """Counting sort of the centres into nc x nc cells of the skew unit square.

    Cell (c1, c2) = (floor(u1 nc), floor(u2 nc)) has id c1 * nc + c2; returns (start, order):
    the centres of cell q are order[start[q]:start[q + 1]]."""
    n = u.shape[0]
    ncell = nc * nc
    cid = np.empty(n, dtype=np.int64)
    count = np.zeros(ncell + 1, dtype=np.int64)
    for a in range(n):
        c1 = min(int(u[a, 0] * nc), nc - 1)
        c2 = min(int(u[a, 1] * nc), nc - 1)
        q = c1 * nc + c2
        cid[a] = q
        count[q + 1] += 1
    for q in range(ncell):
        count[q + 1] += count[q]
    start = count.copy()
    fill = count[:ncell].copy()
    order = np.empty(n, dtype=np.int64)
    for a in range(n):
        q = cid[a]
        order[fill[q]] = a
        fill[q] += 1
    return start, order


#: ``_ewald_kernels.block_from_derivs`` compiled into this module's callers at numba's IR level (the
#: same Python function): linked as the other module's separately compiled kernel, the code of a
#: caller loaded from numba's cache differed from a fresh compile when that kernel had been cached
#: by an earlier process (eta 7e-15 apart after one N = 400 step of a process whose cache a small run
#: had filled first; tests/sd/test_farfield_fast.py, the cache-history test).
block_from_derivs = numba.njit(cache=True, error_model="numpy", inline="always")(
    getattr(_block_from_derivs_kernel, "py_func", _block_from_derivs_kernel))   # plain under NUMBA_DISABLE_JIT


# inline="always": compiled into its caller real_pairs at numba's IR level. As a separate function
# with fastmath "contract", the code real_pairs linked depended on numba's state: the pair blocks of
# a process that loaded real_pairs from the cache before calling screened_derivs differed at 1 ulp
# from a process that compiled it afresh (or had called screened_derivs first), so two processes,
# or a run and its resume, could differ (tests/sd/test_farfield_fast.py, the cache-state test).
@numba.njit(cache=True, error_model="numpy", fastmath={"contract"}, inline="always")
def screened_derivs(x, y, xi, d):
    """d (27,) = the in-plane derivatives of the screened g1, g2 at (x, y): the same formulas
    as ``_ewald_kernels._add_screened`` (forward recurrence of G_n, then the chain rule of
    ``radial_components``), assigned instead of added. A deliberate twin of that kernel (and the
    g2 block repeats the shape of the g1 block): written out so that each compiles to straight
    register code; tests/sd/test_farfield_fast.py compares the two."""
    r2 = x * x + y * y
    r = math.sqrt(r2)
    e = math.exp(-xi * xi * r2)
    inv_r2 = 1.0 / r2
    g0 = SQRT_PI * math.erfc(xi * r) / r
    g1 = (xi * e + 0.5 * g0) * inv_r2
    g2 = (xi ** 3 * e + 1.5 * g1) * inv_r2
    g3 = (xi ** 5 * e + 2.5 * g2) * inv_r2
    g4 = (xi ** 7 * e + 3.5 * g3) * inv_r2
    c = 1.0 / SQRT_PI
    x2 = x * x
    y2 = y * y
    xy = x * y
    f0 = c * g0
    f1 = -2.0 * c * g1
    f2 = 4.0 * c * g2
    f3 = -8.0 * c * g3
    f4 = 16.0 * c * g4
    d[0] = f0
    d[1] = x * f1
    d[2] = y * f1
    d[3] = f1 + x2 * f2
    d[4] = xy * f2
    d[5] = f1 + y2 * f2
    d[6] = 3.0 * x * f2 + x2 * x * f3
    d[7] = y * f2 + x2 * y * f3
    d[8] = x * f2 + x * y2 * f3
    d[9] = 3.0 * y * f2 + y2 * y * f3
    d[10] = 3.0 * f2 + 6.0 * x2 * f3 + x2 * x2 * f4
    d[11] = 3.0 * xy * f3 + x2 * xy * f4
    d[12] = f2 + (x2 + y2) * f3 + x2 * y2 * f4
    d[13] = 3.0 * xy * f3 + xy * y2 * f4
    d[14] = 3.0 * f2 + 6.0 * y2 * f3 + y2 * y2 * f4
    c2 = -0.5 / SQRT_PI
    f1 = -2.0 * c2 * g0
    f2 = 4.0 * c2 * g1
    f3 = -8.0 * c2 * g2
    f4 = 16.0 * c2 * g3
    d[15] = f1 + x2 * f2
    d[16] = xy * f2
    d[17] = f1 + y2 * f2
    d[18] = 3.0 * x * f2 + x2 * x * f3
    d[19] = y * f2 + x2 * y * f3
    d[20] = x * f2 + x * y2 * f3
    d[21] = 3.0 * y * f2 + y2 * y * f3
    d[22] = 3.0 * f2 + 6.0 * x2 * f3 + x2 * x2 * f4
    d[23] = 3.0 * xy * f3 + x2 * xy * f4
    d[24] = f2 + (x2 + y2) * f3 + x2 * y2 * f4
    d[25] = 3.0 * xy * f3 + xy * y2 * f4
    d[26] = 3.0 * f2 + 6.0 * y2 * f3 + y2 * y2 * f4


@numba.njit(cache=True, error_model="numpy")
def real_pairs(u, box, gamma, xi, rc, nc, start, order, wc, pa, pb, blocks):
    """The real-space pairs: every (a, b, image n) with |rho| < rc, rho = x_a - (x_b + n),
    counted once (b > a; for b == a the images n != 0 with n2 > 0, or n2 == 0 and n1 > 0).

    Writes the first ``blocks.shape[0]`` of them (capacity C): pa, pb (C,) and the
    blocks (C, 20), the entries STORED of the 6 x 6 blocks W d(rho) of the screened derivatives (the formulas of
    ``_ewald_kernels.real_space``: :func:`screened_derivs`, then ``block_from_derivs``). Returns the
    count of all of them (more than C: call again with a larger capacity), or -1 if a
    separation is zero (coinciding centres)."""
    cap = blocks.shape[0]
    n = u.shape[0]
    hs = box / nc  # cell height (and width along b1)
    rc2 = rc * rc
    d = np.zeros(NDERIV)
    blk = np.empty(36)
    cnt = 0
    for a in range(n):
        u1a = u[a, 0]
        u2a = u[a, 1]
        ya = box * u2a
        xa = box * (u1a + gamma * u2a)
        c2lo = int(math.floor((ya - rc) / hs))
        c2hi = int(math.floor((ya + rc) / hs))
        for cc2 in range(c2lo, c2hi + 1):
            y0 = cc2 * hs
            y1 = y0 + hs
            dymin = max(0.0, y0 - ya, ya - y1)
            if dymin >= rc:
                continue
            xr = math.sqrt(rc2 - dymin * dymin)
            g0 = gamma * y0
            g1 = gamma * y1
            glo = min(g0, g1)
            ghi = max(g0, g1)
            c1lo = int(math.floor((xa - xr - ghi) / box * nc))
            c1hi = int(math.floor((xa + xr - glo) / box * nc))
            m2 = cc2 // nc
            w2 = cc2 - m2 * nc
            for cc1 in range(c1lo, c1hi + 1):
                m1 = cc1 // nc
                w1 = cc1 - m1 * nc
                q = w1 * nc + w2
                for t in range(start[q], start[q + 1]):
                    b = order[t]
                    if b < a:
                        continue
                    if b == a:
                        if m2 < 0 or (m2 == 0 and m1 <= 0):
                            continue
                    du1 = u1a - (u[b, 0] + m1)
                    du2 = u2a - (u[b, 1] + m2)
                    rx = box * (du1 + gamma * du2)
                    ry = box * du2
                    r2 = rx * rx + ry * ry
                    if r2 >= rc2:
                        continue
                    if r2 == 0.0:
                        return -1
                    if cnt < cap:
                        screened_derivs(rx, ry, xi, d)
                        block_from_derivs(d, wc, blk)
                        pa[cnt] = a
                        pb[cnt] = b
                        for j in range(NSTORED):
                            blocks[cnt, j] = blk[STORED[j]]
                    cnt += 1
    return cnt


#: The 20 stored entries of a pair block (flattened 6 x 6 index), the rows of
#: ``_ewald_kernels.BLOCK_TERMS``. The block has the form [[P, Q], [-Q^T, R]] (F rows/columns
#: 0-1 against the rest 2-5), P and R symmetric, R[0, 3] = 0 (``BLOCK_MIRRORS``,
#: ``BLOCK_ZEROS``): P = (b0, b1, b7), Q = (b2 b3 b4 b5; b8 b9 b10 b11),
#: R = (b14 b15 b16 0; . b21 b22 b23; . . b28 b29; . . . b35).
STORED = np.array([0, 1, 2, 3, 4, 5, 7, 8, 9, 10, 11, 14, 15, 16, 21, 22, 23, 28, 29, 35], dtype=np.int64)
NSTORED = 20


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def real_apply(pa, pb, blocks, q, y):
    """y (N, 6) += the real-space sum: y_a += B q_b and y_b += B^T q_a for every stored pair
    (for a self image pair, a == b, this is (B(rho) + B(-rho)) q_a with B(-rho) = B(rho)^T).
    blocks (P, 20): the entries STORED of each block (the form [[P, Q], [-Q^T, R]])."""
    for t in range(pa.size):
        a = pa[t]
        b = pb[t]
        e = blocks[t]
        p00, p01, q00, q01, q02, q03 = e[0], e[1], e[2], e[3], e[4], e[5]
        p11, q10, q11, q12, q13 = e[6], e[7], e[8], e[9], e[10]
        r00, r01, r02, r11, r12, r13, r22, r23, r33 = e[11], e[12], e[13], e[14], e[15], e[16], e[17], e[18], e[19]
        fa0, fa1, oa0, oa1, oa2, oa3 = q[a, 0], q[a, 1], q[a, 2], q[a, 3], q[a, 4], q[a, 5]
        fb0, fb1, ob0, ob1, ob2, ob3 = q[b, 0], q[b, 1], q[b, 2], q[b, 3], q[b, 4], q[b, 5]
        # y_a += [[P, Q], [-Q^T, R]] q_b
        qo0 = q00 * ob0 + q01 * ob1 + q02 * ob2 + q03 * ob3
        qo1 = q10 * ob0 + q11 * ob1 + q12 * ob2 + q13 * ob3
        y[a, 0] += p00 * fb0 + p01 * fb1 + qo0
        y[a, 1] += p01 * fb0 + p11 * fb1 + qo1
        y[a, 2] += r00 * ob0 + r01 * ob1 + r02 * ob2 - (q00 * fb0 + q10 * fb1)
        y[a, 3] += r01 * ob0 + r11 * ob1 + r12 * ob2 + r13 * ob3 - (q01 * fb0 + q11 * fb1)
        y[a, 4] += r02 * ob0 + r12 * ob1 + r22 * ob2 + r23 * ob3 - (q02 * fb0 + q12 * fb1)
        y[a, 5] += r13 * ob1 + r23 * ob2 + r33 * ob3 - (q03 * fb0 + q13 * fb1)
        # y_b += [[P, -Q], [Q^T, R]] q_a
        qo0 = q00 * oa0 + q01 * oa1 + q02 * oa2 + q03 * oa3
        qo1 = q10 * oa0 + q11 * oa1 + q12 * oa2 + q13 * oa3
        y[b, 0] += p00 * fa0 + p01 * fa1 - qo0
        y[b, 1] += p01 * fa0 + p11 * fa1 - qo1
        y[b, 2] += r00 * oa0 + r01 * oa1 + r02 * oa2 + (q00 * fa0 + q10 * fa1)
        y[b, 3] += r01 * oa0 + r11 * oa1 + r12 * oa2 + r13 * oa3 + (q01 * fa0 + q11 * fa1)
        y[b, 4] += r02 * oa0 + r12 * oa1 + r22 * oa2 + r23 * oa3 + (q02 * fa0 + q12 * fa1)
        y[b, 5] += r13 * oa1 + r23 * oa2 + r33 * oa3 + (q03 * fa0 + q13 * fa1)


# ============================================================================================
# reciprocal space: window, spreading, interpolation
# ============================================================================================
@numba.njit(cache=True, error_model="numpy")
def window_weights(u, m, p, gamma, ah2):
    """Gaussian window exp(-alpha |x_j - x_a|^2) on the P x P stencil of each centre.

    Grid point j = (j1, j2) of the m x m skew grid sits at x_j = (j1/m) b1 + (j2/m) b2. Rows
    j2 = j20[a] + i2 (the P nearest to t2 = u2 m); in each row the P columns nearest to the
    row's own centre t1 = u1 m - gamma (j2 - t2), so that the stencil is a physical square of
    side P h (h = L/m) even in a sheared cell: x_j - x_a = h (j1 - t1, j2 - t2).
    ah2 = alpha h^2. Returns j20 (N,), j10 (N, P) (first indices, wrapped into [0, m)) and
    w (N, P, P) (w[a, i2, i1]). In each row the weights are a 1D Gaussian, evaluated with two
    exponentials and a recurrence (fast Gaussian gridding, Greengard & Lee 2004)."""
    n = u.shape[0]
    j20 = np.empty(n, dtype=np.int64)
    j10 = np.empty((n, p), dtype=np.int64)
    w = np.empty((n, p, p))
    half = 0.5 * p
    sq = np.empty(p)
    for i in range(p):
        sq[i] = math.exp(-ah2 * i * i)
    for a in range(n):
        t2 = u[a, 1] * m
        j2s = int(math.floor(t2 - half)) + 1
        j20[a] = j2s % m
        for i2 in range(p):
            d2 = j2s + i2 - t2
            t1 = u[a, 0] * m - gamma * d2
            j1s = int(math.floor(t1 - half)) + 1
            j10[a, i2] = j1s % m
            d0 = j1s - t1  # offset of the first column, in (-P/2, -P/2 + 1]
            # exp(-ah2 (d0 + i)^2) = exp(-ah2 (d2^2 + d0^2)) * exp(-2 ah2 d0)^i * exp(-ah2 i^2)
            e0 = math.exp(-ah2 * (d2 * d2 + d0 * d0))
            e1 = math.exp(-2.0 * ah2 * d0)
            for i1 in range(p):
                w[a, i2, i1] = e0 * sq[i1]
                e0 *= e1
    return j20, j10, w


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"}, inline="always")
def _row_spread(g0, g1, g2, g3, g4, g5, off, wr, lo, hi, q0, q1, q2, q3, q4, q5):
    """g_c[off + i] += wr[i] q_c for i in lo..hi-1 (a contiguous run of one stencil row)."""
    for i in range(lo, hi):
        v = wr[i]
        k = off + i
        g0[k] += v * q0
        g1[k] += v * q1
        g2[k] += v * q2
        g3[k] += v * q3
        g4[k] += v * q4
        g5[k] += v * q5


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def spread(j20, j10, w, q, grid):
    """grid (6, m, m), indexed [c, j2, j1], += sum_a q[a, c] w_a(x_j): the window of every
    centre, periodically. Each stencil row is one or two contiguous runs of j1 (before and
    after the periodic wrap)."""
    n = q.shape[0]
    p = w.shape[1]
    m = grid.shape[1]
    for a in range(n):
        q0, q1, q2, q3, q4, q5 = q[a, 0], q[a, 1], q[a, 2], q[a, 3], q[a, 4], q[a, 5]
        j2 = j20[a]
        for i2 in range(p):
            j1 = j10[a, i2]
            wr = w[a, i2]
            n1 = min(p, m - j1)
            g0 = grid[0, j2]
            g1 = grid[1, j2]
            g2 = grid[2, j2]
            g3 = grid[3, j2]
            g4 = grid[4, j2]
            g5 = grid[5, j2]
            _row_spread(g0, g1, g2, g3, g4, g5, j1, wr, 0, n1, q0, q1, q2, q3, q4, q5)
            _row_spread(g0, g1, g2, g3, g4, g5, -n1, wr, n1, p, q0, q1, q2, q3, q4, q5)
            j2 += 1
            if j2 == m:
                j2 = 0


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def interpolate(j20, j10, w, grid, y):
    """y[a, c] += sum_j w_a(x_j) grid[c, j2, j1] (the adjoint of :func:`spread`)."""
    n = y.shape[0]
    p = w.shape[1]
    m = grid.shape[1]
    for a in range(n):
        s0 = s1 = s2 = s3 = s4 = s5 = 0.0
        j2 = j20[a]
        for i2 in range(p):
            j1 = j10[a, i2]
            wr = w[a, i2]
            n1 = min(p, m - j1)
            g0 = grid[0, j2]
            g1 = grid[1, j2]
            g2 = grid[2, j2]
            g3 = grid[3, j2]
            g4 = grid[4, j2]
            g5 = grid[5, j2]
            for i in range(n1):
                v = wr[i]
                k = j1 + i
                s0 += v * g0[k]
                s1 += v * g1[k]
                s2 += v * g2[k]
                s3 += v * g3[k]
                s4 += v * g4[k]
                s5 += v * g5[k]
            for i in range(n1, p):
                v = wr[i]
                k = i - n1
                s0 += v * g0[k]
                s1 += v * g1[k]
                s2 += v * g2[k]
                s3 += v * g3[k]
                s4 += v * g4[k]
                s5 += v * g5[k]
            j2 += 1
            if j2 == m:
                j2 = 0
        y[a, 0] += s0
        y[a, 1] += s1
        y[a, 2] += s2
        y[a, 3] += s3
        y[a, 4] += s4
        y[a, 5] += s5


# ============================================================================================
# reciprocal space: the Fourier kernel
# ============================================================================================
@numba.njit(cache=True, error_model="numpy")
def kernel_entries(kx, ky, h1, h2, out):
    """The real symmetric R(k) (upper triangle, 21 entries, row-major) with
    H(k) = D R(k) D*, D = diag(i, i, 1, 1, 1, 1), H the 6 x 6 Fourier coefficient of the pair
    block (docs/sd_scale.md eqs. 2.3-2.8); h1, h2 the transforms of the two lattice functions."""
    k2 = kx * kx + ky * ky
    d1 = (kx * kx - ky * ky) / SQRT2
    d2 = SQRT2 * kx * ky
    a3 = h2 + (2.0 / 3.0) * h1
    bb = h2 + (8.0 / 15.0) * h1
    cc = h2 + 0.4 * h1
    qu = 6.0 * h1 + 3.0 * k2 * h2 + 1.6 * k2 * h1
    qe = 6.0 * h1 + 3.0 * k2 * h2 + 1.2 * k2 * h1
    c8 = C8
    c86 = C8 / SQRT6
    out[0] = c8 * (2.0 * h1 + kx * kx * a3)          # (0, 0)
    out[1] = c8 * kx * ky * a3                        # (0, 1)
    out[2] = c8 * ky * h1                             # (0, 2)
    out[3] = -c8 * (SQRT2 * kx * h1 + kx * d1 * bb)   # (0, 3)
    out[4] = -c8 * (SQRT2 * ky * h1 + kx * d2 * bb)   # (0, 4)
    out[5] = c86 * kx * qu                            # (0, 5)
    out[6] = c8 * (2.0 * h1 + ky * ky * a3)           # (1, 1)
    out[7] = -c8 * kx * h1                            # (1, 2)
    out[8] = -c8 * (-SQRT2 * ky * h1 + ky * d1 * bb)  # (1, 3)
    out[9] = -c8 * (SQRT2 * kx * h1 + ky * d2 * bb)   # (1, 4)
    out[10] = c86 * ky * qu                           # (1, 5)
    out[11] = 0.5 * c8 * k2 * h1                      # (2, 2)
    out[12] = -c8 * d2 * h1                           # (2, 3)
    out[13] = c8 * d1 * h1                            # (2, 4)
    out[14] = 0.0                                     # (2, 5)
    out[15] = c8 * (k2 * h1 + d1 * d1 * cc)           # (3, 3)
    out[16] = c8 * d1 * d2 * cc                       # (3, 4)
    out[17] = -c86 * d1 * qe                          # (3, 5)
    out[18] = c8 * (k2 * h1 + d2 * d2 * cc)           # (4, 4)
    out[19] = -c86 * d2 * qe                          # (4, 5)
    out[20] = c8 * (3.0 * k2 * h1 + 1.5 * k2 * k2 * h2 + 0.6 * k2 * k2 * h1)  # (5, 5)


@numba.njit(cache=True, error_model="numpy")
def kernel_table(m, box, gamma, xi, alpha, scale):
    """T (m, m//2 + 1, 21): R(k) exp(k^2/(2 alpha)) * scale on the half grid of a real 2D FFT
    of a grid indexed [j2, j1] (the last axis j1 halved).

    Index (i2, i1) is the wave vector k = (2 pi/L)(m1, m2 - gamma m1) with m1 = i1 (0 <= i1 <=
    m/2) and m2 = i2 (i2 < m/2), i2 - m (i2 > m/2). The screened transforms are those of
    ``_ewald_kernels.reciprocal_tables``: h1 = (2 pi/k) erfc(k/(2 xi)),
    h2 = -(2 pi/k^3) erfc(k/(2 xi)) - (2 sqrt(pi)/(xi k^2)) exp(-k^2/(4 xi^2)). exp(k^2/(2
    alpha)) undoes the two Gaussian windows (each exp(-k^2/(4 alpha))). Zero at k = 0 (the
    k = 0 convention is added separately) and on the Nyquist row and column (m even), which
    lie beyond the cut-off."""
    mh = m // 2 + 1
    tab = np.zeros((m, mh, NTAB))
    dk = 2.0 * math.pi / box
    ent = np.empty(NTAB)
    for i2 in range(m):
        if 2 * i2 == m:
            continue
        m2 = i2 if 2 * i2 < m else i2 - m
        for i1 in range(mh):
            if 2 * i1 == m:
                continue
            if i1 == 0 and i2 == 0:
                continue
            kx = dk * i1
            ky = dk * (m2 - gamma * i1)
            k2 = kx * kx + ky * ky
            k = math.sqrt(k2)
            uu = k / (2.0 * xi)
            ef = math.erfc(uu)
            h1 = 2.0 * math.pi / k * ef
            h2 = -2.0 * math.pi / (k2 * k) * ef - 2.0 * SQRT_PI / (xi * k2) * math.exp(-uu * uu)
            f = scale * math.exp(k2 / (2.0 * alpha))
            kernel_entries(kx, ky, h1 * f, h2 * f, ent)
            for j in range(NTAB):
                tab[i2, i1, j] = ent[j]
    return tab


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def kernel_apply(g, tab):
    """g (6, m, mh) complex, in place: g(k) <- D R(k) D* g(k) (R from ``tab``)."""
    m = g.shape[1]
    mh = g.shape[2]
    for i1 in range(m):
        for i2 in range(mh):
            t = tab[i1, i2]
            # D* g: the force components times -i
            a0 = g[0, i1, i2]
            a1 = g[1, i1, i2]
            f0 = complex(a0.imag, -a0.real)
            f1 = complex(a1.imag, -a1.real)
            f2 = g[2, i1, i2]
            f3 = g[3, i1, i2]
            f4 = g[4, i1, i2]
            f5 = g[5, i1, i2]
            o0 = t[0] * f0 + t[1] * f1 + t[2] * f2 + t[3] * f3 + t[4] * f4 + t[5] * f5
            o1 = t[1] * f0 + t[6] * f1 + t[7] * f2 + t[8] * f3 + t[9] * f4 + t[10] * f5
            o2 = t[2] * f0 + t[7] * f1 + t[11] * f2 + t[12] * f3 + t[13] * f4 + t[14] * f5
            o3 = t[3] * f0 + t[8] * f1 + t[12] * f2 + t[15] * f3 + t[16] * f4 + t[17] * f5
            o4 = t[4] * f0 + t[9] * f1 + t[13] * f2 + t[16] * f3 + t[18] * f4 + t[19] * f5
            o5 = t[5] * f0 + t[10] * f1 + t[14] * f2 + t[17] * f3 + t[19] * f4 + t[20] * f5
            # D o: the velocity components times i
            g[0, i1, i2] = complex(-o0.imag, o0.real)
            g[1, i1, i2] = complex(-o1.imag, o1.real)
            g[2, i1, i2] = o2
            g[3, i1, i2] = o3
            g[4, i1, i2] = o4
            g[5, i1, i2] = o5
