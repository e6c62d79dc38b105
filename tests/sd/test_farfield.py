"""Far-field grand mobility of the doubly periodic monolayer (monostress.sd.farfield).

What is independent of what
---------------------------
* Free-space pair tensors: two routes in the package (explicit closed forms of
  ``pair_tensors`` vs derivatives of 1/r and r through the z-reduction map W), plus an
  outside check: the inverse of the two-sphere in-plane M^inf against Townsend's tabulated
  two-body far-field resistance R2B,inf (his full scalars minus his "_d" scalars; his code
  inverts his own M^inf), all 11 families, KK sign conventions as fixed by
  tests/hydro/test_grand_matrix.py.
* Periodic sum: Ewald (this package) vs a plain image summation with a Gaussian convergence
  factor and 1/R extrapolation (``grand_mobility_direct``, no Ewald splitting), vs exact
  lattice sums (Epstein zeta values of the square lattice from mpmath), vs a direct numerical
  k-space sum of the form-factor representation (for the k = 0 convention).
* Kernel twins: the screened radial derivatives against mpmath's incomplete gamma function,
  the Cartesian derivative formulas against finite differences.

Every tolerance below is stated in the assertion; the figures measured when the tests were
written are in docs/sd_farfield.md section 6.
"""

from __future__ import annotations

import math
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest

from monostress.errors import InputError
from monostress.sd import _ewald_kernels as kern
from monostress.sd import farfield as ff

from .reference_tables import FAMILIES, TOWNSEND_D

PI = math.pi
TOWNSEND = Path(__file__).resolve().parents[1] / "data" / "townsend"


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
def min_separation(pos, box, gamma):
    """Smallest centre distance over all pairs and images of the sheared lattice (brute force)."""
    best = np.inf
    n = len(pos)
    for i in range(n):
        for j in range(n):
            for n1 in range(-3, 4):
                for n2 in range(-2, 3):
                    if i == j and n1 == 0 and n2 == 0:
                        continue
                    d = pos[i] - pos[j] + np.array([(n1 + gamma * n2) * box, n2 * box])
                    best = min(best, float(np.hypot(*d)))
    return best


def random_config(n, c, gamma, seed, min_gap=0.2):
    """n non-overlapping spheres (gap > min_gap under the sheared lattice) at area fraction c."""
    box = math.sqrt(n * PI / c)
    rng = np.random.default_rng(seed)
    pts = []
    while len(pts) < n:
        p = rng.uniform(0, box, 2)
        if min_separation(np.array(pts + [p]), box, gamma) > 2 + min_gap:
            pts.append(p)
    return np.array(pts), box


def random_config_fast(n, c, gamma, seed, min_gap=0.2):
    """As random_config (random sequential addition, gap > min_gap under the sheared lattice),
    testing each new centre against the others' images at once."""
    box = math.sqrt(n * PI / c)
    rng = np.random.default_rng(seed)
    n1, n2 = np.meshgrid(np.arange(-3, 4), np.arange(-2, 3), indexing="ij")
    img = np.stack([(n1 + gamma * n2).ravel() * box, n2.ravel() * box], axis=1)
    own = np.hypot(*img[np.any(img != 0, axis=1)].T).min()  # a centre and its own images
    assert own > 2 + min_gap
    pts = np.zeros((0, 2))
    while len(pts) < n:
        p = rng.uniform(0, box, 2)
        d = (pts[:, None, :] - p + img[None, :, :]).reshape(-1, 2)
        if d.size == 0 or np.hypot(d[:, 0], d[:, 1]).min() > 2 + min_gap:
            pts = np.vstack([pts, p])
    return pts, box


def rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def epstein_square(s):
    """sum' over the unit square lattice of |n|^(-2s) = 4 zeta(s) beta(s) (analytic continuation)."""
    beta = mp.mpf(4) ** (-s) * (mp.zeta(s, 0.25) - mp.zeta(s, 0.75))
    return float(4 * mp.zeta(s) * beta)


@pytest.fixture(scope="module")
def conf5():
    pos, box = random_config(5, 0.3, 0.37, seed=3)
    return pos, box, ff.grand_mobility(pos, box, 0.37, tol=1e-13)


# --------------------------------------------------------------------------------------------
# free-space pair tensors
# --------------------------------------------------------------------------------------------
def test_pair_tensors_two_routes():
    """Closed forms (docs eq. 2.5) == W @ (derivatives of 1/r and r): 1e-14 relative
    (measured 4e-15)."""
    rng = np.random.default_rng(11)
    w = ff.block_map()
    for _ in range(20):
        rho = rng.normal(size=2) * rng.uniform(2, 8)
        blk = ff.free_pair_block(rho)
        assert rel((w @ ff.free_derivs(rho)).reshape(6, 6), blk) < 1e-14
        # M^{ba}(-r) = M^{ab}(r)^T: the grand mobility is symmetric (DBB convention)
        assert rel(ff.free_pair_block(-rho).T, blk) < 1e-14


def test_in_plane_pair_blocks_equal_the_3d_tensor_route():
    """The in-plane closed forms (the "pairs" preconditioner's blocks) equal free_pair_block,
    the projection of the 3D tensors, to rounding, at and far from contact."""
    rng = np.random.default_rng(12)
    rho = rng.normal(size=(200, 2))
    rho *= rng.uniform(2.0, 9.0, size=(200, 1)) / np.hypot(rho[:, 0], rho[:, 1])[:, None]
    rho[0] = [2.0, 0.0]
    rho[1] = [0.0, -2.0]
    assert rel(ff.in_plane_pair_blocks(rho), ff.free_pair_block(rho)) < 1e-14
    with pytest.raises(InputError):
        ff.in_plane_pair_blocks(np.zeros((1, 2)))


def test_pair_tensors_leading_forms():
    """Far-field leading terms: Oseen tensor, rotlet, stresslet field (KK eqs. 2.7, 2.12, 2.14)."""
    r = np.array([3.0, -4.0, 0.0])  # |r| = 5
    n = r / 5.0
    t = ff.pair_tensors(r)
    big = ff.pair_tensors(1e4 * r)
    oseen = (np.eye(3) + np.outer(n, n)) / (8 * PI * 5e4)
    assert rel(big["a"], oseen) < 1e-8
    s = np.array([[1.0, 0.3, 0.0], [0.3, -0.4, 0.0], [0.0, 0.0, -0.6]])  # symmetric traceless
    # velocity of a stresslet S (on the fluid): u = 3 r (r.S.r)/(8 pi r^5)
    u = np.einsum("ijk,jk->i", big["gt"], s)
    rr = 1e4 * r
    assert rel(u, 3 * rr * (rr @ s @ rr) / (8 * PI * np.linalg.norm(rr) ** 5)) < 1e-7
    # rotation of a sphere by a force: Omega = F x r / (8 pi r^3)
    f = np.array([0.2, 1.0, 0.0])
    assert rel(t["b"] @ f, np.cross(f, r) / (8 * PI * 125)) < 1e-14
    # the strain tensors map onto traceless tensors
    assert abs(np.einsum("iik->k", t["g"])).max() < 1e-16
    assert abs(np.einsum("iikl,kl->", t["m"], s)) < 1e-16




def _kk_inplane_resistance(sc):
    """12 x 12 in-plane grand resistance of two spheres on the x axis (KK 11.3 tensors).

    sc[fam]["11" | "12"]; d = +x from sphere 1 to sphere 2; conventions of
    tests/hydro/test_grand_matrix.py: B, G change sign for alpha = 2, Bt^{ab}_ij = B^{ba}_ji,
    Gt^{ab}_ijk = G^{ba}_jki, Ht^{ab}_ijk = H^{ba}_jki. Returns (F, T, S) = R (U-U_inf,
    Omega-Omega_inf, -E_inf) in the particle layout and STRESSLET_BASIS components, which is
    the inverse of the DBB grand mobility.
    """
    d = np.array([1.0, 0.0, 0.0])
    dd, i3, eps, e = np.outer(d, d), np.eye(3), ff.EPS, ff.STRESSLET_BASIS
    p = dd - i3 / 3
    didj = (np.einsum("i,jl,k->ijkl", d, i3, d) + np.einsum("j,il,k->ijkl", d, i3, d)
            + np.einsum("i,jk,l->ijkl", d, i3, d) + np.einsum("j,ik,l->ijkl", d, i3, d))
    dddd = np.einsum("i,j,k,l->ijkl", d, d, d, d)
    d0 = 1.5 * np.einsum("ij,kl->ijkl", p, p)
    d1 = 0.5 * (didj - 4 * dddd)
    d2 = 0.5 * (np.einsum("ik,jl->ijkl", i3, i3) + np.einsum("jk,il->ijkl", i3, i3)
                - np.einsum("ij,kl->ijkl", i3, i3) + np.einsum("ij,kl->ijkl", dd, i3)
                + np.einsum("ij,kl->ijkl", i3, dd) - didj + dddd)
    g1 = np.einsum("ij,k->ijk", p, d)
    g2 = np.einsum("i,jk->ijk", d, i3) + np.einsum("j,ik->ijk", d, i3) - 2 * np.einsum("i,j,k->ijk", d, d, d)
    hf = np.einsum("ikl,l,j->ijk", eps, d, d) + np.einsum("jkl,l,i->ijk", eps, d, d)

    def key(a, b):
        return "11" if a == b else "12"

    def sgn(a):
        return -1.0 if a == 1 else 1.0

    def bten(a, b):
        return 4 * PI * sc["YB"][key(a, b)] * np.einsum("ijk,k->ij", eps, d) * sgn(a)

    def gten(a, b):
        return 4 * PI * (sc["XG"][key(a, b)] * g1 + sc["YG"][key(a, b)] * g2) * sgn(a)

    def hten(a, b):
        return 8 * PI * sc["YH"][key(a, b)] * hf

    r = np.zeros((2, 2, 6, 6))
    for a in range(2):
        for b in range(2):
            k = key(a, b)
            amat = 6 * PI * (sc["XA"][k] * dd + sc["YA"][k] * (i3 - dd))
            cmat = 8 * PI * (sc["XC"][k] * dd + sc["YC"][k] * (i3 - dd))
            mten = (20 / 3) * PI * (sc["XM"][k] * d0 + sc["YM"][k] * d1 + sc["ZM"][k] * d2)
            bt = bten(b, a).T
            gt = gten(b, a).transpose(2, 0, 1)
            ht = hten(b, a).transpose(2, 0, 1)
            blk = r[a, b]
            blk[:2, :2] = amat[:2, :2]
            blk[:2, 2] = bt[:2, 2]
            blk[2, :2] = bten(a, b)[2, :2]
            blk[2, 2] = cmat[2, 2]
            blk[:2, 3:] = np.einsum("ijk,qjk->iq", gt, e)[:2]
            blk[2, 3:] = np.einsum("jk,qjk->q", ht[2], e)
            blk[3:, :2] = np.einsum("pij,ijk->pk", e, gten(a, b))[:, :2]
            blk[3:, 2] = np.einsum("pij,ij->p", e, hten(a, b)[:, :, 2])
            blk[3:, 3:] = np.einsum("pij,ijkl,qkl->pq", e, mten, e)
    return r.transpose(0, 2, 1, 3).reshape(12, 12)


def test_free_mobility_inverts_to_townsend_r2b_inf():
    """inv(two-sphere in-plane M^inf) == Townsend's R2B,inf (full - "_d" tables), s' = 2.1, 3, 4.5.

    Measured: max |difference| 1.0e-7 against entries up to 38 (the tables print 9 digits);
    bound 3e-7 absolute. A wrong sign or coefficient in any of a, b, c, g, h, m would show
    at the 1e-3 level or worse.
    """
    full = np.loadtxt(TOWNSEND / "scalars_general_resistance.txt", skiprows=2)
    for s in (2.1, 3.0, 4.5):
        sc = {f: {} for f in FAMILIES}
        for s_d, g, vals in TOWNSEND_D:
            if s_d != s:
                continue
            row = full[np.isclose(full[:, 0], s) & (full[:, 1] == 1.0) & (full[:, 2] == g)][0, 3:]
            for i, f in enumerate(FAMILIES):
                sc[f]["11" if g == 0 else "12"] = row[i] - vals[i]
        expect = _kk_inplane_resistance(sc)
        got = np.linalg.inv(ff.free_mobility(np.array([[0.0, 0.0], [s, 0.0]]), layout="particles"))
        assert np.abs(got - expect).max() < 3e-7, s


# --------------------------------------------------------------------------------------------
# kernel twins
# --------------------------------------------------------------------------------------------
@pytest.mark.kernels
def test_screened_radial_derivatives_vs_mpmath():
    """D^n g1 = (-2)^n r^-(2n+1) Gamma(n+1/2, xi^2 r^2)/sqrt(pi); D^n g2 likewise with n-1/2.

    The kernel's forward recurrence against mpmath.gammainc, to 1e-13 relative.
    """
    xi = 0.7
    for r in (0.3, 2.0, 5.5):
        out = np.zeros((1, kern.NDERIV))
        kern._add_screened(r, 0.0, xi, out, 0)  # on the x axis: d_x^o = sum of D^n terms
        x2 = (xi * r) ** 2
        dg1 = [float((-2) ** n * mp.gammainc(n + 0.5, x2) / (mp.sqrt(mp.pi) * mp.mpf(r) ** (2 * n + 1)))
               for n in range(5)]
        dg2 = [0.0] + [float(-(-2) ** n * mp.gammainc(n - 0.5, x2) / (2 * mp.sqrt(mp.pi)
                                                                       * mp.mpf(r) ** (2 * n - 1)))
                       for n in range(1, 5)]
        ref = np.zeros(kern.NDERIV)
        kern.radial_components(r, 0.0, *dg1, ref, 0, 0)
        kern.radial_components(r, 0.0, *dg2, ref, 15, 2)
        assert rel(out[0], ref) < 1e-13


def test_cartesian_derivatives_vs_finite_differences():
    """radial_components: the 27 Cartesian derivatives of 1/r and r vs central differences."""
    rho = np.array([2.6, -1.4])

    def f(x, y, which):
        r = math.hypot(x, y)
        return 1 / r if which == 1 else r

    d = ff.free_derivs(rho)
    for which, lo, base in ((1, 0, 0), (2, 2, 15)):
        for o in range(lo, 5):
            for j in range(o + 1):
                # mixed central difference of order (o - j, j), 5-point stencils per direction
                wts = {0: [(0, 1.0)], 1: [(-2, 1 / 12), (-1, -2 / 3), (1, 2 / 3), (2, -1 / 12)],
                       2: [(-2, -1 / 12), (-1, 4 / 3), (0, -5 / 2), (1, 4 / 3), (2, -1 / 12)],
                       3: [(-3, 1 / 8), (-2, -1), (-1, 13 / 8), (1, -13 / 8), (2, 1), (3, -1 / 8)],
                       4: [(-3, -1 / 6), (-2, 2), (-1, -13 / 2), (0, 28 / 3), (1, -13 / 2), (2, 2), (3, -1 / 6)]}
                h = (1e-3, 1e-3, 2e-3, 5e-3, 1e-2)[o]  # roundoff ~ eps / h^o, truncation ~ h^4
                val = sum(wx * wy * f(rho[0] + ix * h, rho[1] + iy * h, which)
                          for ix, wx in wts[o - j] for iy, wy in wts[j]) / h ** o
                idx = base + (o * (o + 1) // 2 - (3 if which == 2 else 0)) + j
                assert abs(val - d[idx]) < 1e-6 * max(1.0, abs(d[idx])), (which, o, j)


@pytest.mark.kernels
def test_block_from_derivs_is_the_map_w():
    """The kernel's explicit 6 x 6 block (76 terms, 14 mirrored entries, 2 zeros) == W @ d for
    random derivative vectors, 1e-15 relative (W read from the generic 3D formulas)."""
    w = ff.block_map()
    wc = ff._block_coefficients()  # also checks that W has exactly the hard-coded form
    rng = np.random.default_rng(5)
    blk = np.empty(36)
    for _ in range(50):
        d = rng.normal(size=kern.NDERIV) * 10.0 ** rng.uniform(-3, 3, kern.NDERIV)
        kern.block_from_derivs(d, wc, blk)
        assert np.abs(blk - w @ d).max() <= 1e-15 * np.abs(w).max() * np.abs(d).sum()


def _fast_vs_reference_cases():
    """(pos, box, gamma): random non-overlapping cells, strains at and near +-1/2, then (N >= 7)
    a sphere moved onto the cell edge and one into the corner (overlaps do not matter here,
    only coincident centres would), unwrapped positions, one and two spheres."""
    out = []
    for k, (n, c, g, seed) in enumerate([(1, 0.3, 0.4999999, 0), (2, 0.3, -0.5, 1), (7, 0.45, 0.5 - 1e-12, 2),
                                         (12, 0.3, -0.4999999, 3), (25, 0.4, 0.2871, 4)]):
        pos, box = random_config_fast(n, c, g, seed)
        if n >= 7:
            pos[0] = [box * (1 - 1e-12), 0.5 * box]  # on the edge x = L
            pos[1] = [1e-13, box * (1 - 1e-13)]  # in the corner
        if k == 3:
            pos = pos + np.array([[3.0 * box, -2.0 * box]])  # outside the cell (M is unchanged)
        out.append((pos, box, g))
    return out


@pytest.mark.parametrize("case", [pytest.param(k, marks=pytest.mark.kernels) if k < 3 else k for k in range(5)])
def test_fast_path_matches_the_reference_route(case):
    """grand_mobility (fused numba kernel, numba reciprocal tables) == _grand_mobility_reference
    (real_space + reciprocal_space kernels, numpy tables, numpy assembly; the pre-fusion code)
    for every tol in {1e-6, 1e-8, 1e-10}, both k0 conventions and both layouts: 1e-12 relative
    (max |difference| / max |entry|; measured 1.9e-15). The set-ups: the same wave vectors,
    cut-offs and constants exactly (both come from the same code, so these lines guard only the
    cache of ``ewald_setup``; the constants are checked independently by the Epstein-zeta and
    direct-sum tests), and the coefficient tables, numba against numpy, to 1e-14. (Cases 0-2,
    N <= 7, are in the ``kernels`` subset.)"""
    pos, box, g = _fast_vs_reference_cases()[case]
    for tol in (1e-6, 1e-8, 1e-10):
        ff.ewald_setup.cache_clear()
        st = ff.ewald_setup(box, g, tol)
        ref_st = ff._ewald_setup_reference(box, g, tol)
        assert np.array_equal(st.kvec, ref_st.kvec)
        assert (st.gamma, st.xi, st.rc, st.kc) == (ref_st.gamma, ref_st.xi, ref_st.rc, ref_st.kc)
        assert np.array_equal(st.const, ref_st.const) and np.array_equal(st.self_const, ref_st.self_const)
        for name in ("ccos", "csin"):
            assert rel(getattr(st, name), getattr(ref_st, name)) < 1e-14
        for k0 in ("spheres", "points"):
            for layout in ("blocks", "particles"):
                fast = ff.grand_mobility(pos, box, g, tol=tol, layout=layout, k0=k0)
                slow = ff._grand_mobility_reference(pos, ref_st, layout=layout, k0=k0)
                assert rel(fast, slow) < 1e-12, (len(pos), g, tol, k0, layout)


def test_fast_path_matches_the_reference_route_away_from_the_default_splitting():
    """As above, at a splitting parameter 1/4 and 4 times the default."""
    pos, box, g = _fast_vs_reference_cases()[3]
    for f in (0.25, 4.0):
        xi = f * math.sqrt(PI) / box
        fast = ff.grand_mobility(pos, box, g, tol=1e-10, xi=xi)
        assert rel(fast, ff._grand_mobility_reference(pos, ff._ewald_setup_reference(box, g, 1e-10, xi))) < 1e-12


# --------------------------------------------------------------------------------------------
# 1. splitting-parameter independence, 2. cut-off convergence
# --------------------------------------------------------------------------------------------
def test_splitting_parameter_independence(conf5):
    """N = 5, c = 0.3, gamma = 0.37: the 30 x 30 matrix changes by < tol (relative, max norm)
    for xi from 1/4 to 4 times sqrt(pi)/L (a factor 16), tol = 1e-8. Measured 9.0e-10."""
    pos, box, _ = conf5
    xi0 = math.sqrt(PI) / box
    mats = [ff.grand_mobility(pos, box, 0.37, tol=1e-8, xi=f * xi0) for f in (0.25, 0.5, 1, 2, 4)]
    for m in mats[1:]:
        assert rel(m, mats[0]) < 1e-8


def test_cutoff_convergence(conf5):
    """The error against a tol = 1e-13 sum falls below each requested tol (1e-4 ... 1e-11),
    measured 0.02-0.16 tol, and falls monotonically; at xi = sqrt(pi)/L, 8 times and 1/8 of it."""
    pos, box, m_ref = conf5
    xi0 = math.sqrt(PI) / box
    for f in (0.125, 1.0, 8.0):
        errs = []
        for tol in (1e-4, 1e-6, 1e-8, 1e-10, 1e-11):
            e = rel(ff.grand_mobility(pos, box, 0.37, tol=tol, xi=f * xi0), m_ref)
            assert e < tol, (f, tol, e)
            errs.append(e)
        assert all(b < a for a, b in zip(errs, errs[1:]))


def test_direct_image_sum_agrees():
    """Ewald == plain Gaussian-windowed image sum extrapolated in 1/R (no splitting), every
    block, N = 3 at c = 0.3, gamma = 0.37: < 2e-7 relative (measured 5.7e-8). The raw windowed
    sums at R = 10 L are still 7.7e-3 off: the extrapolation is what makes them a reference."""
    pos, box = random_config(3, 0.3, 0.37, seed=5)
    ew = ff.grand_mobility(pos, box, 0.37, tol=1e-12)
    direct, raw = ff.grand_mobility_direct(pos, box, 0.37, return_raw=True)
    assert rel(direct, ew) < 2e-7
    assert rel(raw[-1], ew) > 1e-4  # the raw sum really needed the extrapolation
    pts = ff.grand_mobility_direct(pos, box, 0.37, k0="points")
    assert rel(pts, ff.grand_mobility(pos, box, 0.37, tol=1e-12, k0="points")) < 2e-7


# --------------------------------------------------------------------------------------------
# 3. Lees-Edwards, symmetry, positive definiteness
# --------------------------------------------------------------------------------------------
@pytest.mark.kernels
def test_lees_edwards_shift_by_one_cell(conf5):
    """gamma, gamma +- 1, gamma + 2 give identical matrices (1e-12 relative; measured 1.5e-16);
    gamma = 1/2 and -1/2 (the same lattice) too; nearby strains change it continuously."""
    pos, box, _ = conf5
    m = ff.grand_mobility(pos, box, 0.37)
    for g in (1.37, -0.63, 2.37):
        assert rel(ff.grand_mobility(pos, box, g), m) < 1e-12
    assert rel(ff.grand_mobility(pos, box, 0.5), ff.grand_mobility(pos, box, -0.5)) < 1e-12
    assert 0 < rel(ff.grand_mobility(pos, box, 0.37 + 1e-6), m) < 1e-4


def test_symmetric_and_positive_definite(conf5):
    """M = M^T (1e-14; also by the reference route, which does not assume it); k0 = "spheres":
    the FT block and the whole 6N matrix are positive definite (non-overlapping spheres,
    several strains and densities). k0 = "points" is indefinite only along net force: positive
    definite on the zero-net-force subspace."""
    pos, box, m = conf5
    assert np.abs(m - m.T).max() < 1e-14 * np.abs(m).max()
    # grand_mobility writes M_ba as M_ab^T; the reference route forms M_ba = W (parity . d)
    # independently, so its symmetry is the real check (reciprocity of the pair tensors)
    mr = ff._grand_mobility_reference(pos, ff._ewald_setup_reference(box, 0.37, 1e-13))
    assert np.abs(mr - mr.T).max() < 1e-14 * np.abs(mr).max()
    n = len(pos)
    for (nn, c, g, seed) in ((5, 0.3, 0.37, 3), (12, 0.45, 0.2, 1), (12, 0.45, 0.0, 2)):
        p, b = random_config(nn, c, g, seed, min_gap=0.02)
        mm = ff.grand_mobility(p, b, g)
        assert np.linalg.eigvalsh(mm).min() > 0
        assert np.linalg.eigvalsh(mm[:3 * nn, :3 * nn]).min() > 0  # FT block (blocks layout)
    pts = ff.grand_mobility(pos, box, 0.37, k0="points")
    assert np.linalg.eigvalsh(pts).min() < 0
    # basis of the zero-net-force subspace: drop the two uniform-force directions
    u = np.zeros((6 * n, 2))
    u[0:2 * n:2, 0] = 1.0
    u[1:2 * n:2, 1] = 1.0
    q, _ = np.linalg.qr(np.hstack([u, np.eye(6 * n)]))
    z = q[:, 2:6 * n]
    assert np.linalg.eigvalsh(z.T @ pts @ z).min() > 0


def test_k0_conventions_differ_only_on_net_force(conf5):
    """spheres - points = (1/(3A)) (1 1^T x I_2) on the F -> U block, 0 elsewhere (1e-15);
    the same velocities for any zero-net-force data."""
    pos, box, m = conf5
    n, area = len(pos), box * box
    pts = ff.grand_mobility(pos, box, 0.37, tol=1e-13, k0="points")
    diff = m - pts
    expect = np.zeros_like(m)
    expect[:2 * n, :2 * n] = np.kron(np.ones((n, n)), np.eye(2)) / (3 * area)
    assert np.abs(diff - expect).max() < 1e-15
    f = np.random.default_rng(0).normal(size=6 * n)
    f[0:2 * n:2] -= f[0:2 * n:2].mean()
    f[1:2 * n:2] -= f[1:2 * n:2].mean()
    assert rel(pts @ f, m @ f) < 1e-14


def test_spheres_convention_is_the_form_factor_fourier_sum():
    """Independent check of the 1/(3A) constant: the pair F -> U block equals the k != 0 sum of
    the finite-size representation (1/A) sum_k int dkz/(2 pi) (sin k/k)^2 (I - kk/k^2)/k^2
    e^{ik.rho} (kz integrals by quadrature, in-plane |k| < 16; the truncation error falls like
    1/kmax: measured 6.5e-6, 1.5e-6, 5.3e-7 at kmax = 8, 16, 32). Bound 5e-6; the "points"
    convention is 1/(3A) = 6.4e-3 away."""
    from scipy.integrate import quad

    pos = np.array([[0.0, 0.0], [2.6, 1.9]])
    box, g = 7.2, 0.37
    m = ff.grand_mobility(pos, box, g, tol=1e-12, layout="particles")
    dk = 2 * PI / box
    kmax = 16.0
    acc = np.zeros((2, 2))
    mm = int(kmax / dk) + 2
    for m1 in range(0, mm + 1):
        for m2 in range(-2 * mm, 2 * mm + 1):
            if m1 == 0 and m2 <= 0:  # half space; -k gives the same term
                continue
            k = np.array([dk * m1, dk * (m2 - g * m1)])
            q = float(np.hypot(*k))
            if q >= kmax:
                continue

            def ff2(kz):
                kk = math.hypot(q, kz)
                return (math.sin(kk) / kk) ** 2

            i0 = quad(lambda kz: ff2(kz) / (q * q + kz * kz), 0, np.inf, limit=200)[0] / PI
            i1 = quad(lambda kz: ff2(kz) / (q * q + kz * kz) ** 2, 0, np.inf, limit=200)[0] / PI
            acc += 2 * math.cos(k @ (pos[1] - pos[0])) * (np.eye(2) * i0 - np.outer(k, k) * i1) / box ** 2
    assert np.abs(m[6:8, 0:2] - acc).max() < 5e-6
    pts = ff.grand_mobility(pos, box, g, tol=1e-12, layout="particles", k0="points")
    assert np.abs(pts[6:8, 0:2] - acc).max() > 6e-3


# --------------------------------------------------------------------------------------------
# 4. large cell: pair blocks -> free-space tensors; 5. isolated sphere
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("r", [3.0, 5.0])
def test_large_cell_pair_blocks(r):
    """Two spheres at separation r (direction 0.3 rad), L = 50, 100, 200, gamma = 0.

    F -> U: L (M_pair - a_free) -> C_1 I, C_1 = 3 Z(1/2)/(16 pi) = -0.23278 (Z the square-
    lattice Epstein zeta, the same constant as the self term below), with a remainder
    O(r^2/L^2): bound |L dM - C_1| < 0.3 (r/L)^2 (measured <= 0.20 (r/L)^2).
    Every other block: dM = O(L^-3): L^3 dM changes between L and 2L by < 2 (r/L)^2 relative
    (the next order; measured 1.06 (r/L)^2 for r = 5, L = 50), and |dM| / |free block| < 4e-3
    at L = 200.
    """
    c1 = 3 * epstein_square(0.5) / (16 * PI)
    pos = np.array([[0.0, 0.0], [r * math.cos(0.3), r * math.sin(0.3)]])
    free = ff.free_pair_block(pos[1] - pos[0])
    prev = None
    for box in (50.0, 100.0, 200.0):
        m = ff.grand_mobility(pos, box, 0.0, tol=1e-10, layout="particles", k0="points")
        d = m[6:, :6] - free
        ffu = d[:2, :2] * box
        assert np.abs(ffu - c1 * np.eye(2)).max() < 0.3 * (r / box) ** 2
        rest = d.copy()
        rest[:2, :2] = 0.0
        if prev is not None:
            assert rel(rest * box ** 3, prev) < 2 * (r / (box / 2)) ** 2
        prev = rest * box ** 3
    assert np.abs(rest).max() / np.abs(free[2:, 2:]).max() < 4e-3


def test_isolated_sphere_limits():
    """One sphere per square cell (gamma = 0): exact lattice-sum forms.

    translation: M_xx = 1/(6 pi) + 3 Z(1/2)/(16 pi L) + k0/L^2 - Z(3/2)/(24 pi L^3), k0 = 1/3
    ("spheres"), Z(1/2) = -3.900265, Z(3/2) = 9.033622; rotation: 1/(8 pi) - Z(3/2)/(16 pi L^3);
    both to 1e-10 relative. Stresslet: 3/(20 pi) + c3/L^3 + c5/L^5 exactly (homogeneous r^-3
    and r^-5 terms): c3, c5 fitted at L = 10, 20 predict L = 40, 80 to 1e-10 relative, and
    the diagonal tends to 3/(20 pi); the lattice part c3/L^3 + c5/L^5 equals the plain image
    sum's.
    """
    z12, z32 = epstein_square(0.5), epstein_square(1.5)
    fits = {}
    for box in (10.0, 20.0, 40.0, 80.0):
        m = ff.grand_mobility(np.zeros((1, 2)), box, 0.0, tol=1e-12)
        mu = 1 / (6 * PI) + 3 * z12 / (16 * PI * box) + 1 / (3 * box ** 2) - z32 / (24 * PI * box ** 3)
        assert abs(m[0, 0] - mu) < 1e-10 * mu and abs(m[1, 1] - mu) < 1e-10 * mu
        om = 1 / (8 * PI) - z32 / (16 * PI * box ** 3)
        assert abs(m[2, 2] - om) < 1e-10 * om
        fits[box] = m[3:, 3:] - np.eye(3) * 3 / (20 * PI)
    # L^3 d = c3 + c5 / L^2
    a = np.array([[1, 1 / 10.0 ** 2], [1, 1 / 20.0 ** 2]])
    rhs = np.stack([fits[10.0].ravel() * 1e3, fits[20.0].ravel() * 20.0 ** 3])
    c3, c5 = np.linalg.solve(a, rhs)
    for box in (40.0, 80.0):
        pred = (c3 + c5 / box ** 2) / box ** 3
        full = fits[box].ravel() + np.eye(3).ravel() * 3 / (20 * PI)
        assert np.abs(pred - fits[box].ravel()).max() < 1e-10 * np.abs(full).max()
    assert np.abs(fits[80.0]).max() < 2e-6
    # the stresslet's lattice part itself by the independent route, the plain image sum
    # (grand_mobility_direct): equal to 1e-5 of it at L = 10 and 20 (measured 7e-7)
    for box in (10.0, 20.0):
        direct = ff.grand_mobility_direct(np.zeros((1, 2)), box, 0.0)[3:, 3:] - np.eye(3) * 3 / (20 * PI)
        assert np.abs(direct - fits[box]).max() < 1e-5 * np.abs(fits[box]).max()


# --------------------------------------------------------------------------------------------
# 6. invariances
# --------------------------------------------------------------------------------------------
def test_translation_and_permutation(conf5):
    """Shifting every centre (by any vector, or by lattice vectors) leaves M unchanged (1e-13);
    permuting the particles permutes the 6 x 6 blocks (1e-14)."""
    pos, box, _ = conf5
    m = ff.grand_mobility(pos, box, 0.37)
    assert rel(ff.grand_mobility(pos + np.array([3.3, -17.1]), box, 0.37), m) < 1e-13
    lat = np.array([[4 * box, 0.0], [0.37 * box * -3, -3 * box], [0.0, 0.0], [box, 0.0], [0.0, 0.0]])
    lat[4] = [2 * 0.37 * box, 2 * box]
    assert rel(ff.grand_mobility(pos + lat, box, 0.37), m) < 1e-13
    perm = np.array([3, 0, 4, 1, 2])
    mp_ = ff.grand_mobility(pos[perm], box, 0.37, layout="particles")
    mq = ff.grand_mobility(pos, box, 0.37, layout="particles")
    idx = (6 * perm[:, None] + np.arange(6)).ravel()
    assert rel(mp_, mq[np.ix_(idx, idx)]) < 1e-14
    # the two layouts hold the same numbers
    n = len(pos)
    order = np.concatenate([[2 * a, 2 * a + 1, 2 * n + a, 3 * n + 3 * a, 3 * n + 3 * a + 1, 3 * n + 3 * a + 2]
                            for a in range(n)])
    assert np.array_equal(m[np.ix_(order, order)], mq)


# --------------------------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------------------------
@pytest.mark.kernels
@pytest.mark.filterwarnings("ignore::RuntimeWarning")   # without JIT: numpy's inf/nan from coincident centres
def test_bad_inputs_raise_input_error():
    with pytest.raises(InputError, match="positions"):
        ff.grand_mobility(np.zeros((3, 3)), 10.0)
    with pytest.raises(InputError, match="cell side"):
        ff.grand_mobility(np.zeros((1, 2)), -1.0)
    with pytest.raises(InputError, match="tol"):
        ff.grand_mobility(np.zeros((1, 2)), 10.0, tol=0.0)
    with pytest.raises(InputError, match="xi"):
        ff.grand_mobility(np.zeros((1, 2)), 10.0, xi=-1.0)
    with pytest.raises(InputError, match="k0"):
        ff.grand_mobility(np.zeros((1, 2)), 10.0, k0="mean")
    with pytest.raises(InputError, match="layout"):
        ff.grand_mobility(np.zeros((1, 2)), 10.0, layout="rows")
    with pytest.raises(InputError, match="non-zero"):
        ff.pair_tensors([0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="coincide"):
        ff.grand_mobility(np.array([[1.0, 2.0], [1.0, 12.0]]), 10.0)  # an image of sphere 0
