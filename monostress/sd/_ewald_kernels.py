"""Numba kernels of the doubly periodic Ewald sum (private; see :mod:`.farfield`).

Pure kernels: arrays and numbers in, arrays out, no Python objects, no I/O. Each one has a
plain twin in the tests (``tests/sd/test_farfield.py``) or in :mod:`.farfield`.

What is summed (``docs/sd_farfield.md`` section 3). At z = 0 every in-plane component of the
far-field pair tensors is a combination of in-plane derivatives of two lattice functions of the
in-plane separation rho:

    Phi1(rho) = "sum_n 1/|rho + n|",   Phi2(rho) = "sum_n |rho + n|"

(3D distances, z = 0; both defined by their 2D Fourier series over k != 0). The kernels return,
for each pair, the 27 numbers

    d[0:15]  = d^{o-j}_x d^j_y Phi1,   o = 0..4, j = 0..o,   index o(o+1)/2 + j
    d[15:27] = d^{o-j}_x d^j_y Phi2,   o = 2..4, j = 0..o,   index 15 + o(o+1)/2 - 3 + j

Real space: the screened radial functions g1 = erfc(xi r)/r and g2 = r erfc(xi r) -
exp(-xi^2 r^2)/(xi sqrt(pi)) (the parts of 1/r and r from t > xi^2 in
1/r = pi^{-1/2} int t^{-1/2} e^{-r^2 t} dt and r = -(4 pi)^{-1/2} int t^{-3/2} (e^{-r^2 t} - 1) dt).
With D = (1/r) d/dr, D^n g1 = (-2)^n G_n / sqrt(pi), D^n g2 = -(-2)^n G_{n-1} / (2 sqrt(pi)),
G_n = int_{xi^2}^inf t^{n-1/2} e^{-r^2 t} dt, G_0 = sqrt(pi) erfc(xi r)/r,
G_{n+1} = (xi^{2n+1} e^{-xi^2 r^2} + (n + 1/2) G_n) / r^2 (integration by parts; all terms
positive, so the forward recurrence is stable).

Two routes. ``real_space`` + ``reciprocal_space`` return d for a list of pairs (the numpy
assembly of ``farfield._grand_mobility_reference`` turns them into the matrix). The fast path
``grand_mobility_matrix`` (used by ``farfield.grand_mobility``) sums the same images and wave
vectors in the same order but keeps d in registers, applies W in the explicit form of
``block_from_derivs`` and writes each block and its transpose straight into the 6N x 6N
matrix; ``reciprocal_tables`` builds the set-up's wave-vector tables (the numpy twin is
``farfield._reciprocal_reference``). numba does not run LLVM's SLP vectoriser, so the inner
loops that should use SIMD have a trip count known only at run time (the loop vectoriser
then takes them; a constant count of 16 would be unrolled into scalar code instead).
The real-space image loops of both routes are those of :mod:`.lattice` (``image_window``,
``image_row``, inlined into each kernel and so compiled with its options).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .. import _kernel_cache
from .lattice import image_row, image_window

_kernel_cache.install()   # compiled kernels are reused only while every kernel module is unchanged

NDERIV = 27
SQRT_PI = math.sqrt(math.pi)


@numba.njit(cache=True, error_model="numpy")
def radial_components(x, y, f0, f1, f2, f3, f4, out, off, lo):
    """Add the Cartesian in-plane derivatives of a radial function to ``out[off:]``.

    ``f_n = ((1/r) d/dr)^n f`` at the point (x, y); orders ``lo..4`` are written (lo = 0 gives
    15 numbers, lo = 2 gives the 12 of orders 2..4) in the layout of the module docstring.
    The formulas are d_a f = x_a f1, d_a d_b f = delta_ab f1 + x_a x_b f2, ... (chain rule in
    u = r^2/2).
    """
    x2 = x * x
    y2 = y * y
    k = off
    if lo == 0:
        out[k] += f0
        out[k + 1] += x * f1
        out[k + 2] += y * f1
        k += 3
    out[k] += f1 + x2 * f2
    out[k + 1] += x * y * f2
    out[k + 2] += f1 + y2 * f2
    out[k + 3] += 3.0 * x * f2 + x2 * x * f3
    out[k + 4] += y * f2 + x2 * y * f3
    out[k + 5] += x * f2 + x * y2 * f3
    out[k + 6] += 3.0 * y * f2 + y2 * y * f3
    out[k + 7] += 3.0 * f2 + 6.0 * x2 * f3 + x2 * x2 * f4
    out[k + 8] += 3.0 * x * y * f3 + x2 * x * y * f4
    out[k + 9] += f2 + (x2 + y2) * f3 + x2 * y2 * f4
    out[k + 10] += 3.0 * x * y * f3 + x * y2 * y * f4
    out[k + 11] += 3.0 * f2 + 6.0 * y2 * f3 + y2 * y2 * f4


@numba.njit(cache=True, error_model="numpy")
def _add_screened(x, y, xi, out, row):
    """Add the derivatives of g1 and g2 at image separation (x, y) to ``out[row]``."""
    r2 = x * x + y * y
    r = np.sqrt(r2)  # a numpy float also without JIT, so that r = 0 gives inf (error_model="numpy")
    e = math.exp(-xi * xi * r2)
    inv_r2 = 1.0 / r2
    g0 = SQRT_PI * math.erfc(xi * r) / r
    g1 = (xi * e + 0.5 * g0) * inv_r2
    g2 = (xi ** 3 * e + 1.5 * g1) * inv_r2
    g3 = (xi ** 5 * e + 2.5 * g2) * inv_r2
    g4 = (xi ** 7 * e + 3.5 * g3) * inv_r2
    c = 1.0 / SQRT_PI
    o = out[row]
    radial_components(x, y, c * g0, -2.0 * c * g1, 4.0 * c * g2, -8.0 * c * g3, 16.0 * c * g4,
                      o, 0, 0)
    c2 = -0.5 / SQRT_PI
    radial_components(x, y, 0.0, -2.0 * c2 * g0, 4.0 * c2 * g1, -8.0 * c2 * g2, 16.0 * c2 * g3,
                      o, 15, 2)


@numba.njit(cache=True, error_model="numpy")
def real_space(pos, ia, ib, box, gamma, xi, rc, out):
    """Real-space Ewald sums for the pairs ``(ia[p], ib[p])`` into ``out[p, :27]`` (added).

    pos: (N, 2) positions; box: cell side L; gamma: strain in [-1/2, 1/2] (lattice vectors
    b1 = (L, 0), b2 = (gamma L, L)); every image with |rho + n| < rc is included, except n = 0
    when ia[p] == ib[p]. Returns the number of image terms summed (a cost diagnostic).
    """
    count = 0
    rc2 = rc * rc
    for p in range(ia.size):
        a = ia[p]
        b = ib[p]
        # reduced to the cell around the origin; the rows and columns of images inside rc
        dx, dy, m2lo, m2hi = image_window(pos[a, 0] - pos[b, 0], pos[a, 1] - pos[b, 1], box, gamma, rc)
        for m2 in range(m2lo, m2hi + 1):
            y, x0, m1lo, m1hi = image_row(dx, dy, m2, box, gamma, rc2)
            for m1 in range(m1lo, m1hi + 1):
                x = x0 + m1 * box
                r2 = x * x + y * y
                if r2 >= rc2:
                    continue
                if a == b and m1 == 0 and m2 == 0:
                    continue
                _add_screened(x, y, xi, out, p)
                count += 1
    return count


@numba.njit(cache=True, error_model="numpy")
def reciprocal_space(pos, ia, ib, kvec, ccos, csin, out):
    """Reciprocal-space sums into ``out[p, :27]`` (added).

    kvec: (K, 2) half-space wave vectors (k and -k counted once); ccos, csin: (K, 27) the
    coefficients of cos(k.rho) and sin(k.rho) of each derivative (factor 2 for -k, 1/A and the
    Fourier transforms of the long-range parts included; built by ``farfield._reciprocal``).
    """
    n = pos.shape[0]
    nk = kvec.shape[0]
    cs = np.empty((n, nk))
    sn = np.empty((n, nk))
    for a in range(n):
        for k in range(nk):
            ph = kvec[k, 0] * pos[a, 0] + kvec[k, 1] * pos[a, 1]
            cs[a, k] = math.cos(ph)
            sn[a, k] = math.sin(ph)
    nd = ccos.shape[1]
    for p in range(ia.size):
        a = ia[p]
        b = ib[p]
        o = out[p]
        for k in range(nk):
            c = cs[a, k] * cs[b, k] + sn[a, k] * sn[b, k]  # cos(k.(x_a - x_b))
            s = sn[a, k] * cs[b, k] - cs[a, k] * sn[b, k]  # sin(k.(x_a - x_b))
            for j in range(nd):
                o[j] += ccos[k, j] * c + csin[k, j] * s


# ============================================================================================
# fast path: reciprocal tables and the fused 6N x 6N assembly (farfield.ewald_setup and
# farfield.grand_mobility). Their plain twins are farfield._reciprocal_reference and the
# route real_space + reciprocal_space + numpy assembly (farfield._grand_mobility_reference).
# ============================================================================================
#: Derivative columns that multiply cos(k.rho) (even order) and sin(k.rho) (odd order).
COS_COLS = np.array([0, 3, 4, 5, 10, 11, 12, 13, 14, 15, 16, 17, 22, 23, 24, 25, 26], dtype=np.int64)
SIN_COLS = np.array([1, 2, 6, 7, 8, 9, 18, 19, 20, 21], dtype=np.int64)
NCOS = 17


@numba.njit(cache=True, error_model="numpy")
def reciprocal_tables(box, gamma, xi, kc):
    """Half-space wave vectors (K, 2) with |k| < kc and the cos/sin coefficient tables (K, 27).

    The same set, order and formulas as ``farfield._reciprocal_reference`` (numpy): m1 = 0..,
    m2 = -m2max.. (m1 > 0 or m2 > 0), k = (2 pi/L)(m1, m2 - gamma m1); see its docstring.
    """
    area = box * box
    dk = 2.0 * math.pi / box
    m1max = int(math.floor(kc / dk))
    m2max = int(math.ceil(kc / dk + 0.5 * m1max)) + 1  # |gamma m1| <= m1max / 2
    kc2 = kc * kc
    cap = (m1max + 1) * (2 * m2max + 1)
    kv = np.empty((cap, 2))
    nk = 0
    for m1 in range(0, m1max + 1):
        kx = dk * m1
        for m2 in range(-m2max, m2max + 1):
            if m1 == 0 and m2 <= 0:
                continue
            ky = dk * (m2 - gamma * m1)
            if kx * kx + ky * ky < kc2:
                kv[nk, 0] = kx
                kv[nk, 1] = ky
                nk += 1
    kvec = kv[:nk].copy()
    ccos = np.zeros((nk, NDERIV))
    csin = np.zeros((nk, NDERIV))
    twopi = 2.0 * math.pi
    mtwopi = -2.0 * math.pi
    two_sqrt_pi = 2.0 * SQRT_PI
    two_area = 2.0 / area
    for q in range(nk):
        kx = kvec[q, 0]
        ky = kvec[q, 1]
        k = math.hypot(kx, ky)
        u = k / (2.0 * xi)
        ef = math.erfc(u)
        h1 = twopi / k * ef
        h2 = mtwopi / math.pow(k, 3.0) * ef - two_sqrt_pi / (xi * k * k) * math.exp(-u * u)
        for o in range(5):
            for j in range(o + 1):
                mono = math.pow(kx, float(o - j)) * math.pow(ky, float(j))
                # sum over +-k of (i k)^alpha e^{i k.rho}: even o -> 2 (-1)^(o/2) cos, odd o -> 2 i^(o+1) sin
                for t in range(2 if o >= 2 else 1):
                    col = o * (o + 1) // 2 + j if t == 0 else 15 + o * (o + 1) // 2 - 3 + j
                    hk = h1 if t == 0 else h2
                    base = two_area * hk * mono
                    if o % 2 == 0:
                        ccos[q, col] = base * (1.0 if o % 4 == 0 else -1.0)
                    else:
                        csin[q, col] = base * (-1.0 if o == 1 else 1.0)
    return kvec, ccos, csin


#: The 6 x 6 block W d (``farfield.block_map``), entry r = 6 * row + column, written out:
#: 20 entries are sums over the derivatives listed here (76 terms, coefficients wc in this
#: order, taken from W by ``farfield._block_coefficients``, which checks that W has exactly
#: this form), 14 are copies of one of them up to sign, 2 (Omega_z <-> e3) are zero.
BLOCK_TERMS = ((0, (0, 3, 15)), (1, (4, 16)), (2, (2,)), (3, (1, 6, 8, 18, 20)), (4, (2, 7, 19)),
               (5, (1, 6, 8, 18, 20)), (7, (0, 5, 17)), (8, (1,)), (9, (2, 7, 9, 19, 21)),
               (10, (1, 8, 20)), (11, (2, 7, 9, 19, 21)), (14, (3, 5)), (15, (4,)), (16, (3, 5)),
               (21, (3, 5, 10, 12, 14, 22, 24, 26)), (22, (11, 13, 23, 25)),
               (23, (3, 5, 10, 14, 22, 26)), (28, (3, 5, 12, 24)), (29, (4, 11, 13, 23, 25)),
               (35, (3, 5, 10, 12, 14, 22, 24, 26)))
BLOCK_MIRRORS = ((6, 1, 1.0), (12, 2, -1.0), (13, 8, -1.0), (18, 3, -1.0), (19, 9, -1.0), (20, 15, 1.0),
                 (24, 4, -1.0), (25, 10, -1.0), (26, 16, 1.0), (27, 22, 1.0), (30, 5, -1.0),
                 (31, 11, -1.0), (33, 23, 1.0), (34, 29, 1.0))
BLOCK_ZEROS = (17, 32)


@numba.njit(cache=True, error_model="numpy")
def block_from_derivs(d, wc, blk):
    """blk (36,) = the flattened 6 x 6 block W d for the derivative vector d (27,), in the
    explicit form of BLOCK_TERMS / BLOCK_MIRRORS / BLOCK_ZEROS (wc: the 76 coefficients)."""
    blk[0] = wc[0] * d[0] + wc[1] * d[3] + wc[2] * d[15]
    blk[1] = wc[3] * d[4] + wc[4] * d[16]
    blk[2] = wc[5] * d[2]
    blk[3] = wc[6] * d[1] + wc[7] * d[6] + wc[8] * d[8] + wc[9] * d[18] + wc[10] * d[20]
    blk[4] = wc[11] * d[2] + wc[12] * d[7] + wc[13] * d[19]
    blk[5] = wc[14] * d[1] + wc[15] * d[6] + wc[16] * d[8] + wc[17] * d[18] + wc[18] * d[20]
    blk[7] = wc[19] * d[0] + wc[20] * d[5] + wc[21] * d[17]
    blk[8] = wc[22] * d[1]
    blk[9] = wc[23] * d[2] + wc[24] * d[7] + wc[25] * d[9] + wc[26] * d[19] + wc[27] * d[21]
    blk[10] = wc[28] * d[1] + wc[29] * d[8] + wc[30] * d[20]
    blk[11] = wc[31] * d[2] + wc[32] * d[7] + wc[33] * d[9] + wc[34] * d[19] + wc[35] * d[21]
    blk[14] = wc[36] * d[3] + wc[37] * d[5]
    blk[15] = wc[38] * d[4]
    blk[16] = wc[39] * d[3] + wc[40] * d[5]
    blk[21] = (wc[41] * d[3] + wc[42] * d[5] + wc[43] * d[10] + wc[44] * d[12] + wc[45] * d[14]
               + wc[46] * d[22] + wc[47] * d[24] + wc[48] * d[26])
    blk[22] = wc[49] * d[11] + wc[50] * d[13] + wc[51] * d[23] + wc[52] * d[25]
    blk[23] = (wc[53] * d[3] + wc[54] * d[5] + wc[55] * d[10] + wc[56] * d[14] + wc[57] * d[22]
               + wc[58] * d[26])
    blk[28] = wc[59] * d[3] + wc[60] * d[5] + wc[61] * d[12] + wc[62] * d[24]
    blk[29] = wc[63] * d[4] + wc[64] * d[11] + wc[65] * d[13] + wc[66] * d[23] + wc[67] * d[25]
    blk[35] = (wc[68] * d[3] + wc[69] * d[5] + wc[70] * d[10] + wc[71] * d[12] + wc[72] * d[14]
               + wc[73] * d[22] + wc[74] * d[24] + wc[75] * d[26])
    blk[6] = blk[1]
    blk[12] = -blk[2]
    blk[13] = -blk[8]
    blk[18] = -blk[3]
    blk[19] = -blk[9]
    blk[20] = blk[15]
    blk[24] = -blk[4]
    blk[25] = -blk[10]
    blk[26] = blk[16]
    blk[27] = blk[22]
    blk[30] = -blk[5]
    blk[31] = -blk[11]
    blk[33] = blk[23]
    blk[34] = blk[29]
    blk[17] = 0.0
    blk[32] = 0.0


@numba.njit(cache=True, error_model="numpy")
def pack_tables(ccos, csin):
    """The reciprocal coefficients as :func:`grand_mobility_matrix` reads them.

    t0 (K,): column 0 of ccos (d[0]); tc (K, 16): ccos at COS_COLS[1:]; ts (K, 16): csin at
    SIN_COLS, then 6 zero columns (the other columns of ccos and csin are zero).
    """
    nk = ccos.shape[0]
    t0 = np.empty(nk)
    tc = np.empty((nk, 16))
    ts = np.zeros((nk, 16))
    for k in range(nk):
        t0[k] = ccos[k, 0]
        for j in range(1, NCOS):
            tc[k, j - 1] = ccos[k, COS_COLS[j]]
        for j in range(NDERIV - NCOS):
            ts[k, j] = csin[k, SIN_COLS[j]]
    return t0, tc, ts


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def grand_mobility_matrix(pos, box, gamma, xi, rc, kvec, t0, tc, ts, const, self_const,
                          wc, self_mob, shift, idx, out):
    """The whole Ewald grand mobility, written straight into ``out`` (6N x 6N).

    For each pair a <= b: the 27 lattice derivatives d -- the real-space images of
    :func:`real_space` (the same wrapping, bounds, formulas and summation order), then the
    wave vectors in table order as in :func:`reciprocal_space` (t0, tc, ts: the tables of
    :func:`pack_tables`), then ``const`` and, for a == b, ``self_const`` (the terms and order
    of ``farfield.lattice_derivatives``); the 6 x 6 block W d (:func:`block_from_derivs`,
    coefficients ``wc``), plus ``self_mob`` on the diagonal of the
    self blocks and ``shift`` on the in-plane F -> U diagonal of every block. It goes to
    out[idx[a, r], idx[b, c]] and, for a != b, transposed to out[idx[b, c], idx[a, r]]
    (M_ba = M_ab^T; the pre-fusion route forms W (parity . d) instead, equal to rounding).
    idx: (N, 6) global index of (particle, local component) in the chosen layout. Every
    entry of ``out`` is written. fastmath "contract": a * b + c may become one fused
    multiply-add (differences at rounding level from the pre-fusion route, docs/sd_farfield.md section 5).

    Returns 0, or 1 if a derivative is not finite (two centres, or a centre and an image,
    coincide); ``out`` is then incomplete.
    """
    n = pos.shape[0]
    nk = kvec.shape[0]
    # per-particle phases: cos(k.(x_a - x_b)) = c_a c_b + s_a s_b (as reciprocal_space)
    cs = np.empty((n, nk))
    sn = np.empty((n, nk))
    for a in range(n):
        for k in range(nk):
            ph = kvec[k, 0] * pos[a, 0] + kvec[k, 1] * pos[a, 1]
            cs[a, k] = math.cos(ph)
            sn[a, k] = math.sin(ph)
    # the constants of _add_screened, formed as there (the same numbers)
    xi3 = xi ** 3
    xi5 = xi ** 5
    xi7 = xi ** 7
    c = 1.0 / SQRT_PI
    c2 = -0.5 / SQRT_PI
    f1c, f2c, f3c, f4c = -2.0 * c, 4.0 * c, -8.0 * c, 16.0 * c
    q1c, q2c, q3c, q4c = -2.0 * c2, 4.0 * c2, -8.0 * c2, 16.0 * c2
    rc2 = rc * rc
    cap = 16 + int(4.0 * (rc / box + 2.0) ** 2)  # > the number of images of one pair inside rc
    bx = np.empty(cap)
    by = np.empty(cap)
    br = np.empty(cap)
    g = np.empty((cap, 5))
    # accumulators in the column order of pack_tables: a0 = d[0], accc = d[COS_COLS[1:]],
    # accs = d[SIN_COLS] then 6 entries that stay 0; nv = 16 is known only at run time, so
    # that LLVM vectorises the j loops below instead of unrolling them
    nv = tc.shape[1]
    accc = np.empty(nv)
    accs = np.zeros(nv)
    d = np.empty(NDERIV)
    blk = np.empty(36)
    nk4 = nk - nk % 4
    for a in range(n):
        for b in range(a, n):
            # ---- real space: the images inside rc (as real_space) ----
            dx, dy, m2lo, m2hi = image_window(pos[a, 0] - pos[b, 0], pos[a, 1] - pos[b, 1], box, gamma, rc)
            m = 0
            for m2 in range(m2lo, m2hi + 1):
                y, x0, m1lo, m1hi = image_row(dx, dy, m2, box, gamma, rc2)
                for m1 in range(m1lo, m1hi + 1):
                    x = x0 + m1 * box
                    r2 = x * x + y * y
                    if r2 >= rc2:
                        continue
                    if a == b and m1 == 0 and m2 == 0:
                        continue
                    bx[m] = x
                    by[m] = y
                    br[m] = r2
                    m += 1
            # their radial functions (as _add_screened)
            for i in range(m):
                r2 = br[i]
                r = np.sqrt(r2)  # not math.sqrt: see _add_screened
                e = math.exp(-xi * xi * r2)
                inv_r2 = 1.0 / r2
                g0 = SQRT_PI * math.erfc(xi * r) / r
                g1 = (xi * e + 0.5 * g0) * inv_r2
                g2 = (xi3 * e + 1.5 * g1) * inv_r2
                g3 = (xi5 * e + 2.5 * g2) * inv_r2
                g4 = (xi7 * e + 3.5 * g3) * inv_r2
                g[i, 0] = g0
                g[i, 1] = g1
                g[i, 2] = g2
                g[i, 3] = g3
                g[i, 4] = g4
            # and the 27 sums of radial_components (the same expressions), in registers. The
            # derivatives of g2 (e0 .. e11) repeat the shape of those of g1 (d3 .. d14) on purpose:
            # unrolled scalar accumulators are what keeps this inner loop in registers.
            d0 = d1 = d2 = d3 = d4 = d5 = d6 = d7 = d8 = d9 = d10 = d11 = d12 = d13 = d14 = 0.0
            e0 = e1 = e2 = e3 = e4 = e5 = e6 = e7 = e8 = e9 = e10 = e11 = 0.0
            for i in range(m):
                x = bx[i]
                y = by[i]
                x2 = x * x
                y2 = y * y
                f0 = c * g[i, 0]  # D^n g1: d[0:15] = d0 .. d14
                f1 = f1c * g[i, 1]
                f2 = f2c * g[i, 2]
                f3 = f3c * g[i, 3]
                f4 = f4c * g[i, 4]
                d0 += f0
                d1 += x * f1
                d2 += y * f1
                d3 += f1 + x2 * f2
                d4 += x * y * f2
                d5 += f1 + y2 * f2
                d6 += 3.0 * x * f2 + x2 * x * f3
                d7 += y * f2 + x2 * y * f3
                d8 += x * f2 + x * y2 * f3
                d9 += 3.0 * y * f2 + y2 * y * f3
                d10 += 3.0 * f2 + 6.0 * x2 * f3 + x2 * x2 * f4
                d11 += 3.0 * x * y * f3 + x2 * x * y * f4
                d12 += f2 + (x2 + y2) * f3 + x2 * y2 * f4
                d13 += 3.0 * x * y * f3 + x * y2 * y * f4
                d14 += 3.0 * f2 + 6.0 * y2 * f3 + y2 * y2 * f4
                f1 = q1c * g[i, 0]  # D^n g2: d[15:27] = e0 .. e11
                f2 = q2c * g[i, 1]
                f3 = q3c * g[i, 2]
                f4 = q4c * g[i, 3]
                e0 += f1 + x2 * f2
                e1 += x * y * f2
                e2 += f1 + y2 * f2
                e3 += 3.0 * x * f2 + x2 * x * f3
                e4 += y * f2 + x2 * y * f3
                e5 += x * f2 + x * y2 * f3
                e6 += 3.0 * y * f2 + y2 * y * f3
                e7 += 3.0 * f2 + 6.0 * x2 * f3 + x2 * x2 * f4
                e8 += 3.0 * x * y * f3 + x2 * x * y * f4
                e9 += f2 + (x2 + y2) * f3 + x2 * y2 * f4
                e10 += 3.0 * x * y * f3 + x * y2 * y * f4
                e11 += 3.0 * f2 + 6.0 * y2 * f3 + y2 * y2 * f4
            # COS_COLS = 0 | 3 4 5 10 .. 17 22 .. 26;  SIN_COLS = 1 2 6 7 8 9 18 19 20 21
            a0 = d0
            accc[0] = d3
            accc[1] = d4
            accc[2] = d5
            accc[3] = d10
            accc[4] = d11
            accc[5] = d12
            accc[6] = d13
            accc[7] = d14
            accc[8] = e0
            accc[9] = e1
            accc[10] = e2
            accc[11] = e7
            accc[12] = e8
            accc[13] = e9
            accc[14] = e10
            accc[15] = e11
            accs[0] = d1
            accs[1] = d2
            accs[2] = d6
            accs[3] = d7
            accs[4] = d8
            accs[5] = d9
            accs[6] = e3
            accs[7] = e4
            accs[8] = e5
            accs[9] = e6
            # ---- reciprocal space: k in table order, four at a time ----
            for k in range(0, nk4, 4):
                cc0 = cs[a, k] * cs[b, k] + sn[a, k] * sn[b, k]  # cos(k.(x_a - x_b))
                ss0 = sn[a, k] * cs[b, k] - cs[a, k] * sn[b, k]  # sin(k.(x_a - x_b))
                cc1 = cs[a, k + 1] * cs[b, k + 1] + sn[a, k + 1] * sn[b, k + 1]
                ss1 = sn[a, k + 1] * cs[b, k + 1] - cs[a, k + 1] * sn[b, k + 1]
                cc2 = cs[a, k + 2] * cs[b, k + 2] + sn[a, k + 2] * sn[b, k + 2]
                ss2 = sn[a, k + 2] * cs[b, k + 2] - cs[a, k + 2] * sn[b, k + 2]
                cc3 = cs[a, k + 3] * cs[b, k + 3] + sn[a, k + 3] * sn[b, k + 3]
                ss3 = sn[a, k + 3] * cs[b, k + 3] - cs[a, k + 3] * sn[b, k + 3]
                a0 += t0[k] * cc0
                a0 += t0[k + 1] * cc1
                a0 += t0[k + 2] * cc2
                a0 += t0[k + 3] * cc3
                r0 = tc[k]
                r1 = tc[k + 1]
                r2_ = tc[k + 2]
                r3 = tc[k + 3]
                for j in range(nv):
                    v = accc[j]
                    v += r0[j] * cc0
                    v += r1[j] * cc1
                    v += r2_[j] * cc2
                    v += r3[j] * cc3
                    accc[j] = v
                r0 = ts[k]
                r1 = ts[k + 1]
                r2_ = ts[k + 2]
                r3 = ts[k + 3]
                for j in range(nv):
                    v = accs[j]
                    v += r0[j] * ss0
                    v += r1[j] * ss1
                    v += r2_[j] * ss2
                    v += r3[j] * ss3
                    accs[j] = v
            for k in range(nk4, nk):
                cc0 = cs[a, k] * cs[b, k] + sn[a, k] * sn[b, k]
                ss0 = sn[a, k] * cs[b, k] - cs[a, k] * sn[b, k]
                a0 += t0[k] * cc0
                r0 = tc[k]
                for j in range(nv):
                    accc[j] += r0[j] * cc0
                r0 = ts[k]
                for j in range(nv):
                    accs[j] += r0[j] * ss0
            # ---- d, then the constants (k = 0 for every pair, then the self terms) ----
            d[0] = a0
            for j in range(1, NCOS):
                d[COS_COLS[j]] = accc[j - 1]
            for j in range(NDERIV - NCOS):
                d[SIN_COLS[j]] = accs[j]
            ok = True
            for j in range(NDERIV):
                v = d[j] + const[j]
                if a == b:
                    v += self_const[j]
                if not math.isfinite(v):
                    ok = False
                d[j] = v
            if not ok:
                return 1
            # ---- the block W d (block_from_derivs), the self mobilities, the k = 0 shift ----
            block_from_derivs(d, wc, blk)
            if a == b:
                for r in range(6):
                    blk[7 * r] += self_mob[r]
            blk[0] += shift
            blk[7] += shift
            # ---- into the matrix: the block, and for a != b its transpose ----
            for r in range(6):
                ir = idx[a, r]
                for cc in range(6):
                    out[ir, idx[b, cc]] = blk[6 * r + cc]
            if a != b:
                for r in range(6):
                    ir = idx[a, r]
                    for cc in range(6):
                        out[idx[b, cc], ir] = blk[6 * r + cc]
    return 0
