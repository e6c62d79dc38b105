"""Near field of Stokesian Dynamics: exact two-sphere in-plane grand resistance and lubrication.

For two equal spheres (a = mu = 1) with centres in the plane z = 0, separation vector
r = x_2 - x_1 in the plane, |r| = s > 2, this module gives three 12 x 12 matrices in the
far-field layout and sign convention of :mod:`.farfield` (``layout="particles"``):

    [F; T; S]_1,2 = R [U - U_inf; Omega - Omega_inf; -E_inf]_1,2

rows (per particle) F_x, F_y, T_z, S:e1, S:e2, S:e3 (force, torque, stresslet exerted BY the
sphere ON the fluid), columns U_x, U_y, Omega_z, E:e1, E:e2, E:e3 (each sphere's own strain
column, as in the grand mobility), e1 = (xx - yy)/sqrt2, e2 = (xy + yx)/sqrt2,
e3 = (2zz - xx - yy)/sqrt6 (``farfield.STRESSLET_BASIS``). With these signs R is the inverse
of the DBB grand mobility, and it is the Kim & Karrila (1991, section 11.3) grand resistance
unchanged: KK write (F, L, S)_hydro = R_KK (U_inf - U, Omega_inf - Omega, E_inf) for the forces
of the fluid ON the sphere; negating both sides gives the line above with R = R_KK.

* :func:`two_body_resistance` -- R2B, the exact two-sphere resistance from the resistance
  scalars X^A_11 ... Z^M_12 of :mod:`monostress.hydro` (Jeffrey & Onishi 1984; Jeffrey 1992);
* :func:`two_body_farfield_resistance` -- R2B,inf = inv(M2B,inf), the inverse of the
  free-space far-field mobility of the two spheres alone (self terms included;
  ``farfield.free_pair_block``);
* :func:`lubrication` -- R_lub = R2B - R2B,inf (Durlofsky, Brady & Bossis 1987 eq. 2.19;
  Brady & Bossis 1988), zero for s >= a cut-off (default 4.0);
* :func:`two_body_resistance_slow`, :func:`two_body_farfield_resistance_slow`,
  :func:`lubrication_slow` -- obviously correct slow twins (3D Cartesian tensors, projected);
* :func:`find_pairs` -- all sphere pairs (images of the sheared lattice included) closer than
  a cut-off; :func:`add_pair_blocks` -- scatter (P, 12, 12) pair blocks into a 6N x 6N matrix.

In-plane reduction (docs/sd_nearfield.md section 1). The mirror z -> -z maps the problem onto
itself (centres in z = 0, u_inf = y e_x). Under it U_x, U_y, Omega_z, S_xx, S_yy, S_zz, S_xy
are even and U_z, Omega_x, Omega_y, S_xz, S_yz odd (Omega is a pseudovector), so the 22 x 22
grand resistance of the pair (which commutes with the mirror) has no even-odd coupling. The
imposed data (shear in the plane) are even, hence the odd unknowns vanish and the 12 even ones
solve the 12 x 12 restriction. The restriction of the inverse is the inverse of the
restriction, so R2B,inf can be built from the in-plane 12 x 12 mobility alone.

Fast route. At d = x-hat every block is a short closed form in the scalars (``_r2b_x``,
``_m2b_x``, docs section 2); for d at angle theta, R(d) = Q R(x-hat) Q^T with Q the in-plane
rotation, block-diagonal per particle: R(theta) on (U_x, U_y) and R(2 theta) on (e1, e2),
Omega_z and e3 invariant. The numba kernel evaluates the scalars from the ``monostress.hydro``
table (``eval_point``; gaps below the table's gap_min = 1e-20 are clamped to it), inverts
M2B,inf(x-hat) and rotates.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .. import _kernel_cache
from ..errors import InputError, OverlapError
from ..hydro import get_table, two_sphere
from ..hydro.functions import RESISTANCE
from ..hydro.table import eval_point
from .farfield import EPS, SELF_MOBILITY, STRESSLET_BASIS, free_pair_block
from .lattice import image_row, image_window, reduce_strain
from .spec import DEFAULT_CUTOFF  # the setting lub_cutoff's default (docs/sd_nearfield.md sections 3, 6)

_kernel_cache.install()   # compiled kernels are reused only while every kernel module is unchanged

PI = math.pi
SQ2 = math.sqrt(2.0)
SQ3 = math.sqrt(3.0)
SQ6 = math.sqrt(6.0)

#: The 22 resistance scalars in the order the kernels use (monostress.hydro.RESISTANCE).
SCALARS = RESISTANCE
#: Isolated-sphere in-plane resistance (6 pi, 6 pi, 8 pi, (20/3) pi x 3): inverse of SELF_MOBILITY.
SELF_RESISTANCE = 1.0 / SELF_MOBILITY


# ============================================================================================
# numba kernels: closed forms at d = x-hat, rotation, batched pair blocks
# ============================================================================================
@numba.njit(cache=True)
def _r2b_x(sc, out):
    """R2B at d = x-hat (sphere 1 at the origin, sphere 2 at s x-hat) into ``out`` (12 x 12).

    sc: the 22 scalars in SCALARS order. Block (a, b) (a, b = 0, 1) uses the "11" scalars for
    a == b and the "12" ones otherwise; B and G change sign with the row sphere for the (a, .)
    blocks and with the column sphere for their transposes (KK 11.3; docs/hydro.md 1).
    """
    for i in range(12):
        for j in range(12):
            out[i, j] = 0.0
    m = 20.0 * PI / 3.0
    for a in range(2):
        for b in range(2):
            p = 0 if a == b else 1
            sa = 1.0 if a == 0 else -1.0
            sb = 1.0 if b == 0 else -1.0
            # X^C (sc[6 + p]) does not enter: Omega is along z, perpendicular to every in-plane d
            xa, ya, yb, yc = sc[0 + p], sc[2 + p], sc[4 + p], sc[8 + p]
            xg, yg, yh, xm, ym, zm = sc[10 + p], sc[12 + p], sc[14 + p], sc[16 + p], sc[18 + p], sc[20 + p]
            o = 6 * a
            q = 6 * b
            out[o + 0, q + 0] = 6.0 * PI * xa
            out[o + 1, q + 1] = 6.0 * PI * ya
            out[o + 2, q + 1] = -sa * 4.0 * PI * yb          # T_z from U_y   (B^{ab}_zy)
            out[o + 1, q + 2] = -sb * 4.0 * PI * yb          # F_y from Om_z  (B^{ba}_zy)
            out[o + 2, q + 2] = 8.0 * PI * yc
            out[o + 3, q + 0] = sa * 4.0 * PI * xg / SQ2     # S from U: e_p : G^{ab}
            out[o + 5, q + 0] = -sa * 4.0 * PI * xg / SQ6
            out[o + 4, q + 1] = sa * 4.0 * PI * yg * SQ2
            out[o + 0, q + 3] = sb * 4.0 * PI * xg / SQ2     # F from E: G^{ba} transposed
            out[o + 0, q + 5] = -sb * 4.0 * PI * xg / SQ6
            out[o + 1, q + 4] = sb * 4.0 * PI * yg * SQ2
            out[o + 4, q + 2] = 8.0 * PI * yh * SQ2          # S from Om_z: e2 : H
            out[o + 2, q + 4] = 8.0 * PI * yh * SQ2
            out[o + 3, q + 3] = m * (0.75 * xm + 0.25 * zm)  # e_p : (XM d0 + YM d1 + ZM d2) : e_q
            out[o + 5, q + 5] = m * (0.25 * xm + 0.75 * zm)
            out[o + 3, q + 5] = m * 0.25 * SQ3 * (zm - xm)
            out[o + 5, q + 3] = m * 0.25 * SQ3 * (zm - xm)
            out[o + 4, q + 4] = m * ym


@numba.njit(cache=True)
def _free_block_x(s, out, o, q, sign, blk):
    """Free-space pair mobility block for r = x_alpha - x_beta = sign * s * x-hat into
    ``out[o:o+6, q:q+6]`` (rows U_x, U_y, Om_z, -E:e1..3; columns F_x, F_y, T_z, S:e1..3).

    The pair tensors of farfield.pair_tensors at n = x-hat (docs/sd_nearfield.md eq. 2.2);
    sign = -1 is the rotation by pi, i.e. the entries coupling a vector (F or U) to a
    non-vector (T, Om, S, E) change sign.
    """
    c8 = 1.0 / (8.0 * PI)
    s2 = s * s
    s3 = s2 * s
    s4 = s2 * s2
    s5 = s4 * s
    for i in range(6):
        for j in range(6):
            blk[i, j] = 0.0
    blk[0, 0] = c8 * (2.0 / s - 4.0 / (3.0 * s3))
    blk[1, 1] = c8 * (1.0 / s + 2.0 / (3.0 * s3))
    blk[1, 2] = c8 / s2
    blk[2, 1] = -c8 / s2
    blk[2, 2] = -c8 / (2.0 * s3)
    g = c8 * (3.0 / s2 - 24.0 / (5.0 * s4))
    blk[0, 3] = g / SQ2
    blk[0, 5] = -g / SQ6
    blk[3, 0] = -g / SQ2
    blk[5, 0] = g / SQ6
    blk[1, 4] = c8 * 16.0 / (5.0 * s4) / SQ2
    blk[4, 1] = -c8 * 16.0 / (5.0 * s4) / SQ2
    blk[2, 4] = -3.0 * c8 / (SQ2 * s3)
    blk[4, 2] = -3.0 * c8 / (SQ2 * s3)
    a3 = 15.0 / s3 - 42.0 / s5
    b3 = 24.0 / s5 - 6.0 / s3
    c5 = 12.0 / (5.0 * s5)
    blk[3, 3] = -c8 * (0.5 * (a3 + b3) - c5)
    blk[4, 4] = -c8 * (0.5 * b3 - c5)
    blk[5, 5] = -c8 * ((a3 + b3) / 6.0 - c5)
    blk[3, 5] = c8 * (a3 + b3) / (2.0 * SQ3)
    blk[5, 3] = blk[3, 5]
    for i in range(6):
        for j in range(6):
            f = 1.0
            if sign < 0.0 and ((i < 2) != (j < 2)):
                f = -1.0
            out[o + i, q + j] = f * blk[i, j]


@numba.njit(cache=True)
def _m2b_x(s, out, blk=None):
    """Two-sphere free-space in-plane grand mobility M2B,inf at d = x-hat (12 x 12); ``blk``: a
    6 x 6 scratch array (allocated if not given)."""
    if blk is None:
        blk = np.empty((6, 6))
    for i in range(12):
        for j in range(12):
            out[i, j] = 0.0
    for k in range(3):
        out[k, k] = 1.0 / (6.0 * PI) if k < 2 else 1.0 / (8.0 * PI)
        out[6 + k, 6 + k] = out[k, k]
    for k in range(3, 6):
        out[k, k] = 3.0 / (20.0 * PI)
        out[6 + k, 6 + k] = out[k, k]
    _free_block_x(s, out, 0, 6, -1.0, blk)  # (1, 2): r = x_1 - x_2 = -s x-hat
    _free_block_x(s, out, 6, 0, 1.0, blk)   # (2, 1): r = +s x-hat


@numba.njit(cache=True)
def _invert(a, out, work):
    """Gauss-Jordan inverse with partial pivoting of the n x n matrix a into out (a is kept)."""
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            work[i, j] = a[i, j]
            out[i, j] = 1.0 if i == j else 0.0
    for c in range(n):
        piv = c
        best = abs(work[c, c])
        for r in range(c + 1, n):
            if abs(work[r, c]) > best:
                best = abs(work[r, c])
                piv = r
        if piv != c:
            for j in range(n):
                t = work[c, j]
                work[c, j] = work[piv, j]
                work[piv, j] = t
                t = out[c, j]
                out[c, j] = out[piv, j]
                out[piv, j] = t
        inv = 1.0 / work[c, c]
        for j in range(n):
            work[c, j] *= inv
            out[c, j] *= inv
        for r in range(n):
            if r != c:
                f = work[r, c]
                if f != 0.0:
                    for j in range(n):
                        work[r, j] -= f * work[c, j]
                        out[r, j] -= f * out[c, j]


@numba.njit(cache=True)
def _rotate(rx, cs, sn, out, kps, qas, qbs, tmp):
    """out = Q rx Q^T, Q = blockdiag per particle of R(theta) on (0, 1), 1, R(2 theta) on (3, 4), 1.

    Q is sparse (rows 0, 1, 3, 4 of each particle mix two components, rows 2, 5 are identity),
    so each product costs two multiplications per entry. kps (12, int), qas, qbs (12), tmp
    (12 x 12): scratch arrays of the caller.
    """
    c2 = cs * cs - sn * sn
    s2 = 2.0 * cs * sn
    # partner[k]: the other component in k's 2 x 2 rotation block (-1: none); (qa, qb): Q[k, k],
    # Q[k, partner]
    for k in range(12):
        loc = k % 6
        if loc == 0:
            kps[k], qas[k], qbs[k] = k + 1, cs, -sn
        elif loc == 1:
            kps[k], qas[k], qbs[k] = k - 1, cs, sn
        elif loc == 3:
            kps[k], qas[k], qbs[k] = k + 1, c2, -s2
        elif loc == 4:
            kps[k], qas[k], qbs[k] = k - 1, c2, s2
        else:
            kps[k], qas[k], qbs[k] = -1, 1.0, 0.0
    for k in range(12):
        kp, qa, qb = kps[k], qas[k], qbs[k]
        for j in range(12):
            tmp[k, j] = qa * rx[k, j] + (qb * rx[kp, j] if kp >= 0 else 0.0)
    for k in range(12):
        kp, qa, qb = kps[k], qas[k], qbs[k]
        for i in range(12):
            out[i, k] = qa * tmp[i, k] + (qb * tmp[i, kp] if kp >= 0 else 0.0)


#: At d = x-hat the reflection y -> -y is a symmetry: (U_x, e1, e3) are even under it and
#: (U_y, Omega_z, e2) odd, so the 12 x 12 matrices split into two 6 x 6 blocks on these indices.
_EVEN = np.array([0, 3, 5, 6, 9, 11])
_ODD = np.array([1, 2, 4, 7, 8, 10])


@numba.njit(cache=True)
def _invert_split(mob, out, sub, subinv, work):
    """Inverse of the 12 x 12 M2B,inf(x-hat) from its two 6 x 6 parity blocks (_EVEN, _ODD)."""
    for i in range(12):
        for j in range(12):
            out[i, j] = 0.0
    for part in range(2):
        ix = _EVEN if part == 0 else _ODD
        for a in range(6):
            for b in range(6):
                sub[a, b] = mob[ix[a], ix[b]]
        _invert(sub, subinv, work)
        for a in range(6):
            for b in range(6):
                out[ix[a], ix[b]] = subinv[a, b]


@numba.njit(cache=True)
def _pair_kernel(gaps, cs, sn, mode, coef, u0, inv_du, pole, far, s_max, out):
    """Batched pair blocks into out (P, 12, 12): mode 0 R2B, 1 R2B,inf, 2 R2B - R2B,inf.

    gaps (P,) = s - 2 (> 0), (cs, sn) the direction of r = x_2 - x_1; the table arrays are
    those of monostress.hydro.get_table().arrays (the first 22 outputs are SCALARS).
    """
    vals = np.empty(22)            # only the 22 resistance scalars are evaluated
    tk = np.empty(coef.shape[2])
    blk = np.empty((6, 6))
    kps = np.empty(12, np.int64)
    qas = np.empty(12)
    qbs = np.empty(12)
    tmp = np.empty((12, 12))
    rx = np.empty((12, 12))
    r2 = np.empty((12, 12))
    mob = np.empty((12, 12))
    minv = np.empty((12, 12))
    sub = np.empty((6, 6))
    subinv = np.empty((6, 6))
    work = np.empty((6, 6))
    for p in range(gaps.size):
        if mode != 1:
            eval_point(gaps[p], coef, u0, inv_du, pole, far, s_max, vals, tk)
            _r2b_x(vals, r2)
        if mode != 0:
            _m2b_x(2.0 + gaps[p], mob, blk)
            _invert_split(mob, minv, sub, subinv, work)
        for i in range(12):
            for j in range(12):
                if mode == 0:
                    rx[i, j] = r2[i, j]
                elif mode == 1:
                    rx[i, j] = minv[i, j]
                else:
                    rx[i, j] = r2[i, j] - minv[i, j]
        _rotate(rx, cs[p], sn[p], out[p], kps, qas, qbs, tmp)


@numba.njit(cache=True)
def _scatter(mat, idx, pi, pj, blocks):
    """mat[I, J] += block for every pair: 12 x 12 block p onto particles (pi[p], pj[p]).

    idx (N, 6): global index of (particle, local component). pi == pj (a sphere and its own
    periodic image) folds the four 6 x 6 sub-blocks onto the particle's diagonal block.
    """
    for p in range(pi.size):
        for a in range(2):
            ga = pi[p] if a == 0 else pj[p]
            for b in range(2):
                gb = pi[p] if b == 0 else pj[p]
                for i in range(6):
                    ii = idx[ga, i]
                    for j in range(6):
                        mat[ii, idx[gb, j]] += blocks[p, 6 * a + i, 6 * b + j]


# ============================================================================================
# public fast functions
# ============================================================================================
def _geometry(r, gap):
    """(gaps, cos, sin) from separation vectors r (..., 2) and optional exact gaps."""
    r = np.asarray(r, dtype=float)
    if r.shape[-1] != 2:
        raise InputError(f"pair separation r must have shape (..., 2) (in-plane), got {r.shape}")
    flat = r.reshape(-1, 2)
    s = np.hypot(flat[:, 0], flat[:, 1])
    if not np.all(np.isfinite(s)):
        raise InputError("pair separations must be finite")
    if gap is None:
        g = s - 2.0
    else:
        g = np.broadcast_to(np.asarray(gap, dtype=float), r.shape[:-1]).ravel().copy()
        if np.any(np.abs(2.0 + g - s) > 1e-9 * s):
            raise InputError("gap disagrees with |r| - 2 (give r with |r| = 2 + gap up to rounding)")
    if not np.all(g > 0.0):
        bad = float(np.min(g))
        raise OverlapError(f"overlapping or touching spheres: smallest gap s - 2 = {bad:.3g} (must be > 0)")
    with np.errstate(invalid="ignore", divide="ignore"):
        cs = flat[:, 0] / s
        sn = flat[:, 1] / s
    return np.ascontiguousarray(g), np.ascontiguousarray(cs), np.ascontiguousarray(sn), r.shape[:-1]


def _batched(r, gap, mode):
    g, cs, sn, shape = _geometry(r, gap)
    out = np.empty((g.size, 12, 12))
    if g.size:
        _pair_kernel(g, cs, sn, mode, *get_table().arrays, out)
    return out.reshape(shape + (12, 12))


def two_body_resistance(r, gap=None) -> np.ndarray:
    """Exact two-sphere in-plane grand resistance R2B (..., 12, 12) for r = x_2 - x_1 (..., 2).

    Layout per particle [F_x, F_y, T_z, S:e1, S:e2, S:e3] x [U_x, U_y, Om_z, -E:e1, -E:e2,
    -E:e3] relative to the ambient (module docstring). ``gap`` (optional, same shape as
    |r|) gives s - 2 exactly, for gaps where |r| - 2 loses digits.
    """
    return _batched(r, gap, 0)


def two_body_farfield_resistance(r, gap=None) -> np.ndarray:
    """R2B,inf = inv(M2B,inf) (..., 12, 12): the inverse of the two spheres' free-space
    far-field grand mobility (self terms diag(SELF_MOBILITY) and farfield.free_pair_block)."""
    return _batched(r, gap, 1)


def lubrication(r, gap=None, cutoff: float = DEFAULT_CUTOFF) -> np.ndarray:
    """R_lub = R2B - R2B,inf (..., 12, 12), set to zero where |r| >= cutoff (DBB 1987 eq. 2.19)."""
    out = _batched(r, gap, 2)
    s = np.hypot(np.asarray(r, float)[..., 0], np.asarray(r, float)[..., 1])
    out[s >= cutoff] = 0.0
    return out


# ============================================================================================
# slow twins: 3D Cartesian tensors of KK 11.3 / farfield.pair_tensors, projected on the plane
# ============================================================================================
def _kk_tensors(sc: dict, d: np.ndarray, a: int, b: int):
    """A, B, C, G, H, M (dimensional, KK 11.3) of the pair (a, b), a, b in {1, 2}."""
    i3 = np.eye(3)
    p = "11" if a == b else "12"
    odd = -1.0 if a == 2 else 1.0
    dd = np.outer(d, d)
    pp = dd - i3 / 3
    g0 = np.einsum("ij,k->ijk", pp, d)
    g1 = np.einsum("i,jk->ijk", d, i3) + np.einsum("j,ik->ijk", d, i3) - 2 * np.einsum("i,j,k->ijk", d, d, d)
    hf = np.einsum("ikl,l,j->ijk", EPS, d, d) + np.einsum("jkl,l,i->ijk", EPS, d, d)
    didj = (np.einsum("i,jl,k->ijkl", d, i3, d) + np.einsum("j,il,k->ijkl", d, i3, d)
            + np.einsum("i,jk,l->ijkl", d, i3, d) + np.einsum("j,ik,l->ijkl", d, i3, d))
    dddd = np.einsum("i,j,k,l->ijkl", d, d, d, d)
    d0 = 1.5 * np.einsum("ij,kl->ijkl", pp, pp)
    d1 = 0.5 * (didj - 4.0 * dddd)
    d2 = 0.5 * (np.einsum("ik,jl->ijkl", i3, i3) + np.einsum("jk,il->ijkl", i3, i3)
                - np.einsum("ij,kl->ijkl", i3, i3) + np.einsum("ij,kl->ijkl", dd, i3)
                + np.einsum("ij,kl->ijkl", i3, dd) - didj + dddd)
    A = 6 * PI * (sc["XA" + p] * dd + sc["YA" + p] * (i3 - dd))
    B = odd * 4 * PI * sc["YB" + p] * np.einsum("ijk,k->ij", EPS, d)
    C = 8 * PI * (sc["XC" + p] * dd + sc["YC" + p] * (i3 - dd))
    G = odd * 4 * PI * (sc["XG" + p] * g0 + sc["YG" + p] * g1)
    H = 8 * PI * sc["YH" + p] * hf
    M = (20 / 3) * PI * (sc["XM" + p] * d0 + sc["YM" + p] * d1 + sc["ZM" + p] * d2)
    return A, B, C, G, H, M


def resistance_from_scalars(sc: dict, r) -> np.ndarray:
    """12 x 12 in-plane R2B from a dict of the 22 scalars (floats) for one r = x_2 - x_1.

    The 3D tensors of KK 11.3 for d = r/|r| (an in-plane unit vector), restricted to the even
    components: U_x, U_y, Omega_z and the stresslet/strain components on e1, e2, e3.
    """
    r = np.asarray(r, dtype=float)
    d = np.array([r[0], r[1], 0.0]) / math.hypot(r[0], r[1])
    e = STRESSLET_BASIS
    t = {(a, b): _kk_tensors(sc, d, a, b) for a in (1, 2) for b in (1, 2)}
    out = np.zeros((12, 12))
    for a in (1, 2):
        for b in (1, 2):
            A, B, C, G, H, M = t[a, b]
            _, Bba, _, Gba, Hba, _ = t[b, a]
            blk = out[6 * (a - 1):6 * a, 6 * (b - 1):6 * b]
            blk[:2, :2] = A[:2, :2]
            blk[:2, 2] = Bba[2, :2]                                  # F_i from Om_z: B^{ba}_zi
            blk[2, :2] = B[2, :2]
            blk[2, 2] = C[2, 2]
            blk[:2, 3:] = np.einsum("jki,qjk->iq", Gba, e)[:2]       # F_i from E_q: e_q : G^{ba}_..i
            blk[2, 3:] = np.einsum("jk,qjk->q", Hba[:, :, 2], e)
            blk[3:, :2] = np.einsum("pij,ijk->pk", e, G)[:, :2]
            blk[3:, 2] = np.einsum("pij,ij->p", e, H[:, :, 2])
            blk[3:, 3:] = np.einsum("pij,ijkl,qkl->pq", e, M, e)
    return out


# deliberate twin of _pair_kernel, mode R2B (tests)
def two_body_resistance_slow(r, gap=None, exact: bool = False) -> np.ndarray:
    """Slow twin of :func:`two_body_resistance` for one separation r (2,): KK tensors
    from ``monostress.hydro.two_sphere`` scalars (``exact`` uses the direct series)."""
    r = np.asarray(r, dtype=float)
    g = math.hypot(r[0], r[1]) - 2.0 if gap is None else float(gap)
    vals = two_sphere(gap=np.array([g]), names=SCALARS, exact=exact)
    sc = {k: float(v[0]) for k, v in vals.items()}
    return resistance_from_scalars(sc, r)


def two_body_farfield_mobility(r) -> np.ndarray:
    """M2B,inf (12 x 12, particle layout) of spheres 1 at 0 and 2 at r, from farfield.free_pair_block."""
    r = np.asarray(r, dtype=float)
    m = np.zeros((12, 12))
    m[:6, :6] = m[6:, 6:] = np.diag(SELF_MOBILITY)
    m[:6, 6:] = free_pair_block(-r)   # r_alpha - r_beta = x_1 - x_2
    m[6:, :6] = free_pair_block(r)
    return m


# deliberate twin of _pair_kernel, mode R2B,inf (tests)
def two_body_farfield_resistance_slow(r) -> np.ndarray:
    """Slow twin of :func:`two_body_farfield_resistance`: numpy inverse of M2B,inf."""
    return np.linalg.inv(two_body_farfield_mobility(r))


# deliberate twin of _pair_kernel, mode R_lub (tests)
def lubrication_slow(r, gap=None, exact: bool = False) -> np.ndarray:
    """Slow twin of :func:`lubrication` (no cut-off)."""
    return two_body_resistance_slow(r, gap, exact) - two_body_farfield_resistance_slow(r)


# ============================================================================================
# pairs in the sheared periodic cell, assembly
# ============================================================================================
@numba.njit(inline="always")
def _pair_images(pos, i, j, box, g, cutoff, c2, oi, oj, orr, cnt, cap):
    """Append the images of pair (i, j) closer than the cut-off (rows m2, then columns m1, in
    increasing order) to (oi, oj, orr) from position ``cnt``; returns the new count."""
    dx, dy, m2lo, m2hi = image_window(pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], box, g, cutoff)
    for m2 in range(m2lo, m2hi + 1):
        y, x0, m1lo, m1hi = image_row(dx, dy, m2, box, g, c2)
        for m1 in range(m1lo, m1hi + 1):
            x = x0 + m1 * box
            if x * x + y * y >= c2:
                continue
            if i == j:  # own image: n != 0, one of {n, -n}
                if m2 < 0 or (m2 == 0 and m1 <= 0):
                    continue
            if cnt < cap:
                oi[cnt] = i
                oj[cnt] = j
                orr[cnt, 0] = x
                orr[cnt, 1] = y
            cnt += 1
    return cnt


@numba.njit(cache=True)
def _pairs_kernel(pos, box, g, cutoff, oi, oj, orr):
    """Fill (oi, oj, orr) with every image pair closer than cutoff; returns the count, or
    -(needed count) if the output arrays are too small (the caller retries)."""
    n = pos.shape[0]
    cap = oi.size
    cnt = 0
    c2 = cutoff * cutoff
    for i in range(n):
        for j in range(i, n):
            cnt = _pair_images(pos, i, j, box, g, cutoff, c2, oi, oj, orr, cnt, cap)
    return cnt if cnt <= cap else -cnt


@numba.njit(cache=True)
def _listed_pairs_kernel(pos, box, g, cutoff, ci, cj, oi, oj, orr):
    """:func:`_pairs_kernel` over the candidate pairs (ci, cj) only, in their order (sorted by
    (i, j): then the output is the full search's, row for row)."""
    cap = oi.size
    cnt = 0
    c2 = cutoff * cutoff
    for q in range(ci.shape[0]):
        cnt = _pair_images(pos, ci[q], cj[q], box, g, cutoff, c2, oi, oj, orr, cnt, cap)
    return cnt if cnt <= cap else -cnt


#: From this N on, :func:`find_pairs` takes its candidate pairs from a k-d tree (O(N log N))
#: instead of testing every pair (O(N^2)); the result is the same, row for row (tests).
TREE_FROM_N = 256


def _candidate_pairs(pos, box, g, cutoff):
    """Pairs i <= j (sorted) that may have an image closer than ``cutoff``, or None if the tree
    cannot decide (cut-off too large for the cell). In the sheared lattice coordinates
    (x - g y, y) the lattice is square, and an image closer than r_c lies within
    (1 + |g|) r_c in the max norm: a periodic k-d tree query in that norm finds every such pair."""
    from scipy.spatial import cKDTree
    reach = (1.0 + abs(g)) * cutoff
    if reach >= 0.5 * box:
        return None
    skew = np.column_stack([pos[:, 0] - g * pos[:, 1], pos[:, 1]])
    skew = np.mod(skew, box)
    skew[skew >= box] = 0.0          # (mod may round up to box itself)
    pairs = cKDTree(skew, boxsize=box).query_pairs(reach, p=np.inf, output_type="ndarray")
    n = pos.shape[0]
    ci = np.concatenate([pairs[:, 0], np.arange(n)]).astype(np.int64)
    cj = np.concatenate([pairs[:, 1], np.arange(n)]).astype(np.int64)
    lo, hi = np.minimum(ci, cj), np.maximum(ci, cj)
    order = np.lexsort((hi, lo))
    return np.ascontiguousarray(lo[order]), np.ascontiguousarray(hi[order])


def candidate_pairs(positions, box: float, gamma: float, cutoff: float):
    """A superset of the pairs that :func:`find_pairs` with this ``cutoff`` returns, to hand to
    it as ``among`` (the k-d tree of :func:`_candidate_pairs`), or None where :func:`find_pairs`
    tests every pair itself (fewer than :data:`TREE_FROM_N` spheres, or a cut-off too large for
    the cell). A search ``among`` the candidates of a larger cut-off returns the same rows, bit
    for bit, as long as no pair's distance has shrunk by more than the difference."""
    pos = np.ascontiguousarray(positions, dtype=float)
    if pos.shape[0] < TREE_FROM_N:
        return None
    return _candidate_pairs(pos, float(box), reduce_strain(float(gamma)), float(cutoff))


def find_pairs(positions, box: float, gamma: float, cutoff: float = DEFAULT_CUTOFF, among=None):
    """Every pair of spheres (periodic images of the Lees-Edwards lattice b1 = (L, 0),
    b2 = (gamma L, L) included) with centre distance < cutoff.

    Returns (i, j, r) with i <= j and r = x_j + n - x_i (P, 2) for a lattice vector n; a
    sphere and its own image (i == j, n != 0) appears once per pair {n, -n}; several images
    of one pair may appear (cut-off above L/2). Order: by (i, j), then image (the rows and
    columns of :mod:`.lattice`; gamma is reduced by :func:`.lattice.reduce_strain`). From
    :data:`TREE_FROM_N` spheres the candidates come from a k-d tree (:func:`_candidate_pairs`),
    or are ``among`` (:func:`candidate_pairs` of these spheres at the same strain, for a cut-off
    at least this one plus twice the distance any sphere has moved since).
    """
    pos = np.ascontiguousarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise InputError(f"positions must have shape (N, 2), got {pos.shape}")
    box = float(box)
    cutoff = float(cutoff)
    if not (np.isfinite(cutoff) and cutoff > 0):
        raise InputError(f"pair cut-off must be finite and > 0, got {cutoff}")
    if not (np.isfinite(box) and box > 0):
        raise InputError(f"cell side L must be finite and > 0, got {box}")
    g = reduce_strain(float(gamma))
    if among is not None:
        cand = among
    else:
        cand = _candidate_pairs(pos, box, g, cutoff) if pos.shape[0] >= TREE_FROM_N else None
    cap = 8 * pos.shape[0] + 16
    while True:
        oi = np.empty(cap, np.int64)
        oj = np.empty(cap, np.int64)
        orr = np.empty((cap, 2))
        if cand is None:
            cnt = _pairs_kernel(pos, box, g, cutoff, oi, oj, orr)
        else:
            cnt = _listed_pairs_kernel(pos, box, g, cutoff, cand[0], cand[1], oi, oj, orr)
        if cnt >= 0:
            return oi[:cnt], oj[:cnt], orr[:cnt]
        cap = -cnt


def _layout_particles(n: int) -> np.ndarray:
    """(n, 6) global indices of (particle, component) in farfield's ``layout="particles"``."""
    return 6 * np.arange(n, dtype=np.int64)[:, None] + np.arange(6, dtype=np.int64)[None, :]


def _layout_blocks(n: int) -> np.ndarray:
    """(n, 6) global indices in farfield's ``layout="blocks"``: [F_x, F_y per sphere | T_z | S per sphere]."""
    a = np.arange(n, dtype=np.int64)
    return np.stack([2 * a, 2 * a + 1, 2 * n + a, 3 * n + 3 * a, 3 * n + 3 * a + 1, 3 * n + 3 * a + 2], axis=1)


def add_pair_blocks(mat: np.ndarray, idx: np.ndarray, i, j, blocks) -> None:
    """mat[(i,j) blocks] += blocks (P, 12, 12), in place; idx (N, 6) global indices."""
    if len(i):
        _scatter(mat, np.ascontiguousarray(idx, dtype=np.int64), np.asarray(i, np.int64),
                 np.asarray(j, np.int64), np.ascontiguousarray(blocks))
