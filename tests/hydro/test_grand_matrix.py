"""Naive grand-resistance-matrix reference for two equal spheres (independent route).

What is independent here
------------------------
``monostress.hydro.functions`` derives the mobility scalars (xa ... yh), the Batchelor-Green
functions (A, B, K, L, M, beta) and the stresslet-per-force/torque scalars from the resistance
scalars through closed-form symmetric/antisymmetric mode algebra on the line of centres. This
file uses only the *resistance* scalars from :func:`evaluate` and rebuilds everything else the
brute-force way, with no symmetry reduction and no knowledge of the package's formulas:

* the dimensional Cartesian tensors A, B, C, G, H, M of Kim & Karrila (1991, ch. 11) are built
  with ``einsum`` for an arbitrary unit vector d (from sphere 1 to sphere 2), including the
  4th-order basis d0, d1, d2 of the M tensor;
* they are assembled into the full 22 x 22 grand resistance matrix

      (F1, F2, T1, T2, S1, S2) = R . (U_inf-U1, U_inf-U2, Om_inf-Om1, Om_inf-Om2, E1, E2)

  (F, T, S: force, torque and stresslet the fluid exerts on a sphere; E1, E2 the ambient strain
  seen by each sphere, both equal to E in the physical problem; stresslets and strains as
  5-vectors in an orthonormal basis of symmetric traceless 3x3 matrices, S_a = S : e_a);
* mobility problems are then solved by dense linear algebra (``numpy.linalg``), in any
  orientation, and the results are compared with the package's derived outputs and with
  Townsend's independent Lamb's-method solutions (tests/data/townsend).

Conventions used in the assembly (mu = a = 1, equal spheres, one vector d for every pair):
A^{ab}, C^{ab}, H^{ab}, M^{ab}: "11" scalars for a = b, "12" for a != b; B^{ab}, G^{ab} the same
but with an extra minus sign when a = 2 (they are odd in d). Force from rotation:
Bt^{ab}_ij = B^{ba}_ji; force and torque from strain: Gt^{ab}_ijk = G^{ba}_jki,
Ht^{ab}_ijk = H^{ba}_jki.

Sign conventions established by the tests below
-----------------------------------------------
* Mobility (Omega^a - Omega_inf) = b^{ab} . F^b_applied, with
  b^{ab}_ij = yb_ab eps_ijk d_k / (4 pi): the package's yb11 is the Omega^1-from-F^1 block and
  yb12 the Omega^1-from-F^2 block of the inverted FT matrix; b^{21} = -b^{12}, b^{22} = -b^{11},
  i.e. b follows the same rule as B (the package's claim holds). The transposed blocks
  (U from torque) are bt^{ab}_ij = b^{ba}_ji.
* Stresslet (fluid on particle) per APPLIED force: S^a_ij = g^{ab}_ijk F^b_k with
  g^{11} built from (xg11, yg11), g^{12} from (xg12, yg12), and g^{21} = -g^{12}, g^{22} = -g^{11};
  per APPLIED torque: S^a_ij = h^{ab}_ijk L^b_k with h^{11} from yh11, h^{12} from yh12,
  h^{21} = h^{12}, h^{22} = h^{11}. (Applied = minus hydrodynamic; with the hydrodynamic force
  instead, every g and h would change sign.)
* Free pair in strain: Omega^a - Omega_inf = +beta d x (E.d) for both spheres.
* Lamb's table (lambs_solution_compare_with.txt, r1 = r2 = 1): the convention we were given fits
  every row except one (see below): spheres on the x axis, sphere 1 at -x (d = +x); in the F and T
  cases the unit force/torque is the HYDRODYNAMIC one (minus the applied one); the U and Omega
  columns are U_inf - U and Omega_inf - Omega (U_inf = E.x at each centre in the E cases); S is
  the fluid-on-particle stresslet in the condensed basis of tests/data/README.md. With the applied
  force instead, every S column would change sign (this was checked and does not fit).

Known disagreement (reported, not hidden): in case E3 at s' = 2.10 the stresslet
S14 = S24 = sqrt2 (20/3) pi (ZM11 + ZM12) is 28.46707 in the table, 28.46804 from the package's
ZM11 + ZM12 = 0.961134 (relative 3.4e-5, outside the stated rtol 1e-5). The table agrees
with Townsend's own Lamb's-method scalars (ZM11 + ZM12 = 0.961101 at s' = 2.1 in
scalars_general_resistance_midfield.txt). That table's ZM disagrees with the package by an
amount that grows steadily towards contact (relative error of ZM12: 2e-9 at s' = 4, 2.6e-6 at
2.5, 2.1e-4 at 2.1, 4e-3 at 2.025), while every other family agrees to better than 1e-5 (mostly
1e-7 or better). That pattern looks like
Lamb's method converging slowly near contact, not like an error in the package. The exact
bispherical-coordinate solutions for the two X^A modes (test_functions.py::
test_exact_bispherical_solutions) settle it for the axisymmetric family: the package agrees with
them to 1e-12 at s' = 2.025, where this Lamb table is off by 1.6e-4 in X^A_11 - X^A_12. For Z^M
no exact solution is at hand; our series is converged to 1e-9 at s' = 2.1 (docs/hydro.md 5). The
E3 rows (pure Z^M) are therefore held to 5e-5 at s' = 2.1, the others to 1e-5. The E3 mode
involves no assembly choices: by symmetry the particles do not move, and
S = (20/3) pi (ZM11 + ZM12) E.

What each test asserts
----------------------
* test_stresslet_basis, test_m_basis_identities: the orthonormal basis and Kim & Karrila's
  d0, d1, d2 (map symmetric traceless to symmetric traceless, closed forms of d0:E, d1:E,
  d0 + d1 + d2 = identity) hold to 1e-14.
* test_grand_matrix_symmetric_positive (gaps 1e-10 ... s = 1000): R symmetric to 1e-12 (relative,
  max norm); the FT block,
  the full 22 x 22 matrix, its Schur complement on (E1, E2) and the 5 x 5 "common E" Schur
  complement all have positive eigenvalues. Physical reason: for any boundary data (a rigid
  motion plus a linear strain on each sphere, E1 and E2 independent) V . R . V is the rate of
  viscous dissipation of the disturbance flow, > 0 unless the data vanish. So R is positive
  definite, and so is every Schur complement of it. The common-E one, E : (S1 + S2) for a
  force- and torque-free pair, is the pair's excess dissipation in the strain E.
* test_rotational_covariance: R(Q d) = T(Q) R(d) T(Q)^T to 1e-12, T the induced rotation.
* test_mobility_scalars: xa, ya, yb, xc, yc (11 and 12) read from R_FT^{-1} (any d) agree with
  evaluate() to 1e-10 relative (+1e-12 absolute), and each 3x3 block has exactly the
  transversely isotropic form (residual < 1e-10 relative).
* test_free_pair_in_strain: random E and d: U2 - U1, Omega^a and S^a of a force- and torque-free
  pair match the Batchelor-Green forms with the package's A, B, K, L, M, beta to 1e-10 relative.
* test_stresslet_per_force_and_torque: xg, yg, yh (11, 12) read off S per applied F or L on
  either sphere agree with evaluate() to 1e-10 relative; the g/h tensor forms hold exactly.
* test_lamb_table: each of the 22 equal-sphere rows of Townsend's Lamb's-method table is
  reproduced within rtol 1e-5, atol 1e-7 for every U, Omega and S entry (E3 at s' = 2.10:
  rtol 5e-5, see above); the table's stresslets fix its F and T as hydrodynamic (an applied
  unit force gives the same velocities with the opposite sign, but also the stresslets negated).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from monostress.hydro.functions import evaluate

PI = np.pi
I3 = np.eye(3)
EPS = np.zeros((3, 3, 3))
EPS[0, 1, 2] = EPS[1, 2, 0] = EPS[2, 0, 1] = 1.0
EPS[0, 2, 1] = EPS[2, 1, 0] = EPS[1, 0, 2] = -1.0

SEPARATIONS = [2.0001, 2.001, 2.01, 2.1, 2.5, 3.0, 4.0, 8.0]
# for the identities that a dense solve can check at any gap (its round-off grows like eps/gap)
SEPARATIONS_SPD = [2.0 + 1e-10, 2.0 + 1e-8, 2.0 + 1e-6, *SEPARATIONS, 30.0, 1000.0]
LAMB_FILE = Path(__file__).resolve().parents[1] / "data" / "townsend" / "lambs_solution_compare_with.txt"


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def random_unit(seed: int) -> np.ndarray:
    v = _rng(seed).normal(size=3)
    return v / np.linalg.norm(v)


def random_rotation(seed: int) -> np.ndarray:
    q, r = np.linalg.qr(_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def random_strain(seed: int) -> np.ndarray:
    m = _rng(seed).normal(size=(3, 3))
    m = 0.5 * (m + m.T)
    return m - np.trace(m) / 3 * I3


DIRECTIONS = {"x": np.array([1.0, 0.0, 0.0]), "random": random_unit(7)}


# --------------------------------------------------------------------------------------------
# symmetric traceless 5-vectors
# --------------------------------------------------------------------------------------------
def _stresslet_basis() -> np.ndarray:
    e = np.zeros((5, 3, 3))
    e[0] = np.diag([1.0, -1.0, 0.0]) / np.sqrt(2.0)
    e[1] = np.diag([1.0, 1.0, -2.0]) / np.sqrt(6.0)
    for n, (i, j) in enumerate([(0, 1), (0, 2), (1, 2)], start=2):
        e[n, i, j] = e[n, j, i] = 1.0 / np.sqrt(2.0)
    return e


BASIS = _stresslet_basis()


def to5(m: np.ndarray) -> np.ndarray:
    return np.einsum("aij,ij->a", BASIS, m)


def to33(v: np.ndarray) -> np.ndarray:
    return np.einsum("a,aij->ij", v, BASIS)


def townsend5(m: np.ndarray) -> np.ndarray:
    """Townsend's condensed stresslet 5-vector (tests/data/README.md)."""
    r3, r2 = np.sqrt(3.0), np.sqrt(2.0)
    return np.array([0.5 * (r3 + 1) * m[0, 0] + 0.5 * (r3 - 1) * m[1, 1], r2 * m[0, 1],
                     0.5 * (r3 - 1) * m[0, 0] + 0.5 * (r3 + 1) * m[1, 1], r2 * m[0, 2], r2 * m[1, 2]])


# --------------------------------------------------------------------------------------------
# tensors and the grand resistance matrix
# --------------------------------------------------------------------------------------------
@cache
def scalars(s: float) -> dict[str, float]:
    return {k: float(v) for k, v in evaluate(s - 2.0).items()}


def m_basis(d: np.ndarray):
    """Kim & Karrila's d0, d1, d2 (4th order) for the unit vector d."""
    dd = np.outer(d, d)
    p = dd - I3 / 3
    d0 = 1.5 * np.einsum("ij,kl->ijkl", p, p)
    didj = (np.einsum("i,jl,k->ijkl", d, I3, d) + np.einsum("j,il,k->ijkl", d, I3, d)
            + np.einsum("i,jk,l->ijkl", d, I3, d) + np.einsum("j,ik,l->ijkl", d, I3, d))
    dddd = np.einsum("i,j,k,l->ijkl", d, d, d, d)
    d1 = 0.5 * (didj - 4.0 * dddd)
    d2 = 0.5 * (np.einsum("ik,jl->ijkl", I3, I3) + np.einsum("jk,il->ijkl", I3, I3)
                - np.einsum("ij,kl->ijkl", I3, I3) + np.einsum("ij,kl->ijkl", dd, I3)
                + np.einsum("ij,kl->ijkl", I3, dd) - didj + dddd)
    return d0, d1, d2


def g_forms(d):
    """The two 3rd-order tensors of G (and g): (dd - I/3)d and d delta + delta d - 2ddd."""
    return (np.einsum("ij,k->ijk", np.outer(d, d) - I3 / 3, d),
            np.einsum("i,jk->ijk", d, I3) + np.einsum("j,ik->ijk", d, I3)
            - 2.0 * np.einsum("i,j,k->ijk", d, d, d))


def h_form(d):
    return np.einsum("ikl,l,j->ijk", EPS, d, d) + np.einsum("jkl,l,i->ijk", EPS, d, d)


def pair_tensors(sc: dict, d: np.ndarray, a: int, b: int):
    """Dimensional A, B, C, G, H, M of the pair (a, b), d from sphere 1 to sphere 2."""
    p = "11" if a == b else "12"
    odd = -1.0 if a == 2 else 1.0
    dd = np.outer(d, d)
    g0, g1 = g_forms(d)
    d0, d1, d2 = m_basis(d)
    A = 6 * PI * (sc["XA" + p] * dd + sc["YA" + p] * (I3 - dd))
    B = odd * 4 * PI * sc["YB" + p] * np.einsum("ijk,k->ij", EPS, d)
    C = 8 * PI * (sc["XC" + p] * dd + sc["YC" + p] * (I3 - dd))
    G = odd * 4 * PI * (sc["XG" + p] * g0 + sc["YG" + p] * g1)
    H = 8 * PI * sc["YH" + p] * h_form(d)
    M = (20 / 3) * PI * (sc["XM" + p] * d0 + sc["YM" + p] * d1 + sc["ZM" + p] * d2)
    return A, B, C, G, H, M


def iU(a): return slice(3 * (a - 1), 3 * a)           # U_inf - U^a   /  F^a
def iW(a): return slice(6 + 3 * (a - 1), 6 + 3 * a)   # Om_inf - Om^a /  T^a
def iE(a): return slice(12 + 5 * (a - 1), 12 + 5 * a)  # E^a          /  S^a


def iS(a): return slice(5 * (a - 1), 5 * a)           # S^a inside the 10-vector of stresslets


FT = slice(0, 12)
ES = slice(12, 22)


def grand_resistance(s: float, d) -> np.ndarray:
    d = np.asarray(d, float) / np.linalg.norm(d)
    sc = scalars(s)
    t = {(a, b): pair_tensors(sc, d, a, b) for a in (1, 2) for b in (1, 2)}
    R = np.zeros((22, 22))
    for a in (1, 2):
        for b in (1, 2):
            A, B, C, G, H, M = t[a, b]
            _, Bba, _, Gba, Hba, _ = t[b, a]
            R[iU(a), iU(b)] = A
            R[iU(a), iW(b)] = np.einsum("ji->ij", Bba)                 # Bt^{ab}_ij = B^{ba}_ji
            R[iU(a), iE(b)] = np.einsum("jki,bjk->ib", Gba, BASIS)     # Gt^{ab}_ijk = G^{ba}_jki
            R[iW(a), iU(b)] = B
            R[iW(a), iW(b)] = C
            R[iW(a), iE(b)] = np.einsum("jki,bjk->ib", Hba, BASIS)     # Ht^{ab}_ijk = H^{ba}_jki
            R[iE(a), iU(b)] = np.einsum("aij,ijk->ak", BASIS, G)
            R[iE(a), iW(b)] = np.einsum("aij,ijk->ak", BASIS, H)
            R[iE(a), iE(b)] = np.einsum("aij,ijkl,bkl->ab", BASIS, M, BASIS)
    return R


def solve_forced(R: np.ndarray, f_hydro: np.ndarray):
    """E = 0, given hydrodynamic (F, T) (12): returns (U_inf - U, Om_inf - Om) and S (10)."""
    v = np.linalg.solve(R[FT, FT], f_hydro)
    return v, R[ES, FT] @ v


def solve_free_in_strain(R: np.ndarray, e5: np.ndarray):
    """Force- and torque-free pair, E1 = E2 = E: returns (U_inf - U, Om_inf - Om) and S."""
    ee = np.concatenate([e5, e5])
    v = -np.linalg.solve(R[FT, FT], R[FT, ES] @ ee)
    return v, R[ES, FT] @ v + R[ES, ES] @ ee


def fit(tensor: np.ndarray, forms: list[np.ndarray]):
    """Least-squares coefficients of tensor on forms, and the relative residual."""
    a = np.stack([f.ravel() for f in forms], axis=1)
    c, *_ = np.linalg.lstsq(a, tensor.ravel(), rcond=None)
    res = np.abs(tensor.ravel() - a @ c).max() / max(np.abs(tensor).max(), 1e-300)
    return c, res


def relerr(x, ref) -> float:
    return float(np.abs(np.asarray(x) - ref).max() / np.abs(ref).max())


def assert_scalar(name, got, want, rtol=1e-10, atol=1e-12):
    assert abs(got - want) <= rtol * abs(want) + atol, f"{name}: {got!r} vs package {want!r}"


# --------------------------------------------------------------------------------------------
# a. basis identities, symmetry, positivity, covariance
# --------------------------------------------------------------------------------------------
def test_stresslet_basis():
    gram = np.einsum("aij,bij->ab", BASIS, BASIS)
    assert np.abs(gram - np.eye(5)).max() < 1e-15
    assert np.abs(np.einsum("aii->a", BASIS)).max() < 1e-15
    assert np.abs(BASIS - BASIS.transpose(0, 2, 1)).max() == 0.0
    # Townsend's condensed basis is also an isometry of S:S (so a change of orthonormal basis)
    m = random_strain(3)
    assert abs(townsend5(m) @ townsend5(m) - np.sum(m * m)) < 1e-13


@pytest.mark.parametrize("dname", DIRECTIONS)
def test_m_basis_identities(dname):
    d = DIRECTIONS[dname]
    d0, d1, d2 = m_basis(d)
    e = random_strain(11)
    ed, ede, dd = e @ d, d @ e @ d, np.outer(d, d)
    out = [np.einsum("ijkl,kl->ij", t, e) for t in (d0, d1, d2)]
    for o in out:  # symmetric traceless -> symmetric traceless
        assert np.abs(o - o.T).max() < 1e-14 and abs(np.trace(o)) < 1e-14
    assert np.abs(out[0] - 1.5 * (dd - I3 / 3) * ede).max() < 1e-14
    assert np.abs(out[1] - (np.outer(d, ed) + np.outer(ed, d) - 2 * dd * ede)).max() < 1e-14
    assert np.abs(out[0] + out[1] + out[2] - e).max() < 1e-14
    # as 5x5 operators: symmetric, mutually orthogonal projectors summing to the identity
    p = [np.einsum("aij,ijkl,bkl->ab", BASIS, t, BASIS) for t in (d0, d1, d2)]
    assert np.abs(p[0] + p[1] + p[2] - np.eye(5)).max() < 1e-14
    for i in range(3):
        assert np.abs(p[i] - p[i].T).max() < 1e-14
        assert np.abs(p[i] @ p[i] - p[i]).max() < 1e-14
    assert [round(np.trace(q)) for q in p] == [1, 2, 2]


@pytest.mark.parametrize("dname", DIRECTIONS)
@pytest.mark.parametrize("s", SEPARATIONS_SPD)
def test_grand_matrix_symmetric_positive(s, dname):
    R = grand_resistance(s, DIRECTIONS[dname])
    assert np.abs(R - R.T).max() <= 1e-12 * np.abs(R).max()
    R = 0.5 * (R + R.T)
    assert np.linalg.eigvalsh(R[FT, FT]).min() > 0
    assert np.linalg.eigvalsh(R).min() > 0
    schur = R[ES, ES] - R[ES, FT] @ np.linalg.solve(R[FT, FT], R[FT, ES])
    assert np.linalg.eigvalsh(0.5 * (schur + schur.T)).min() > 0
    common = np.vstack([np.eye(5), np.eye(5)])  # E1 = E2 = E
    assert np.linalg.eigvalsh(common.T @ schur @ common).min() > 0


@pytest.mark.parametrize("s", SEPARATIONS)
def test_rotational_covariance(s):
    q = random_rotation(5)
    x = DIRECTIONS["x"]
    r5 = np.einsum("aij,ik,bkl,jl->ab", BASIS, q, BASIS, q)  # e_a : (Q e_b Q^T)
    t = np.zeros((22, 22))
    for k in range(4):
        t[3 * k:3 * k + 3, 3 * k:3 * k + 3] = q
    t[iE(1), iE(1)] = t[iE(2), iE(2)] = r5
    assert np.abs(r5 @ r5.T - np.eye(5)).max() < 1e-14
    r_x, r_qx = grand_resistance(s, x), grand_resistance(s, q @ x)
    assert np.abs(r_qx - t @ r_x @ t.T).max() <= 1e-12 * np.abs(r_x).max()


# --------------------------------------------------------------------------------------------
# b. mobility scalars from the inverted FT block
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dname", DIRECTIONS)
@pytest.mark.parametrize("s", SEPARATIONS)
def test_mobility_scalars(s, dname):
    d = DIRECTIONS[dname]
    sc = scalars(s)
    mob = np.linalg.inv(grand_resistance(s, d)[FT, FT])  # (U - U_inf, Om - Om_inf) per applied F, T
    dd, ed = np.outer(d, d), np.einsum("ijk,k->ij", EPS, d)
    for a in (1, 2):
        for b in (1, 2):
            p = "11" if a == b else "12"
            odd = -1.0 if a == 2 else 1.0          # b^{21} = -b^{12}, b^{22} = -b^{11}
            (xa, ya), ra = fit(6 * PI * mob[iU(a), iU(b)], [dd, I3 - dd])
            (xc, yc), rc = fit(8 * PI * mob[iW(a), iW(b)], [dd, I3 - dd])
            (yb,), rb = fit(4 * PI * mob[iW(a), iU(b)], [ed])          # Omega^a from F^b
            (ybt,), rbt = fit(4 * PI * mob[iU(a), iW(b)].T, [ed])      # U^b from L^a (transpose)
            assert max(ra, rc, rb, rbt) < 1e-10, (ra, rc, rb, rbt)
            assert_scalar(f"xa{a}{b}", xa, sc["xa" + p])
            assert_scalar(f"ya{a}{b}", ya, sc["ya" + p])
            assert_scalar(f"xc{a}{b}", xc, sc["xc" + p])
            assert_scalar(f"yc{a}{b}", yc, sc["yc" + p])
            assert_scalar(f"yb{a}{b}", yb, odd * sc["yb" + p])
            # bt^{ab} = (b^{ba})^T: U^a from L^b; here fitted for the (b, a) pair
            assert_scalar(f"yb~{b}{a}", ybt, (-1.0 if b == 2 else 1.0) * sc["yb" + p])


# --------------------------------------------------------------------------------------------
# c. force- and torque-free pair in a pure strain: Batchelor & Green
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("s", SEPARATIONS)
def test_free_pair_in_strain(s, seed):
    d, e = random_unit(100 + seed), random_strain(200 + seed)
    sc = scalars(s)
    v, st = solve_free_in_strain(grand_resistance(s, d), to5(e))
    r = s * d
    x1, x2 = -0.5 * r, 0.5 * r
    u1, u2 = e @ x1 - v[iU(1)], e @ x2 - v[iU(2)]
    dd = np.outer(d, d)
    er, ed, ede = e @ r, e @ d, d @ e @ d
    rel_u = e @ r - (sc["A"] * dd + sc["B"] * (I3 - dd)) @ er
    assert relerr(u2 - u1, rel_u) < 1e-10
    om = sc["beta"] * np.cross(d, ed)
    for a in (1, 2):
        assert relerr(-v[iW(a)], om) < 1e-10
    s_bg = (20 / 3) * PI * ((1 + sc["K"]) * e
                            + sc["L"] * (np.outer(d, ed) + np.outer(ed, d) - (2 / 3) * ede * I3)
                            + sc["M"] * (dd - I3 / 3) * ede)
    for a in (1, 2):
        assert relerr(to33(st[iS(a)]), s_bg) < 1e-10


# --------------------------------------------------------------------------------------------
# d. stresslet per applied force / torque: xg, yg, yh
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dname", DIRECTIONS)
@pytest.mark.parametrize("s", SEPARATIONS)
def test_stresslet_per_force_and_torque(s, dname):
    d = DIRECTIONS[dname]
    sc = scalars(s)
    R = grand_resistance(s, d)
    g0, g1 = g_forms(d)
    hf = h_form(d)
    for b in (1, 2):
        g_num = np.zeros((2, 3, 3, 3))   # [a, i, j, k]: S^a_ij per applied F^b_k
        h_num = np.zeros((2, 3, 3, 3))
        for k in range(3):
            for block, out in ((iU(b), g_num), (iW(b), h_num)):
                f = np.zeros(12)
                f[block.start + k] = -1.0   # applied = +1, hydrodynamic = -1
                _, st = solve_forced(R, f)
                for a in (1, 2):
                    out[a - 1, :, :, k] = to33(st[iS(a)])
        for a in (1, 2):
            p = "11" if a == b else "12"
            odd = -1.0 if a == 2 else 1.0          # g^{21} = -g^{12}, g^{22} = -g^{11}
            (xg, yg), rg = fit(g_num[a - 1], [g0, g1])
            (yh,), rh = fit(h_num[a - 1], [hf])
            assert max(rg, rh) < 1e-10, (rg, rh)
            assert_scalar(f"xg{a}{b}", xg, odd * sc["xg" + p])
            assert_scalar(f"yg{a}{b}", yg, odd * sc["yg" + p])
            assert_scalar(f"yh{a}{b}", yh, sc["yh" + p])   # h^{21} = h^{12}, h^{22} = h^{11}


# --------------------------------------------------------------------------------------------
# e. Townsend's Lamb's-method solutions
# --------------------------------------------------------------------------------------------
def _lamb_rows():
    lines = LAMB_FILE.read_text().splitlines()
    header = lines[0].split()
    assert header[:4] == ["r1", "r2", "s'", "cas"] and len(header) == 26
    rows = []
    for line in lines[1:]:
        f = line.split()
        if f and float(f[0]) == 1.0 and float(f[1]) == 1.0:
            rows.append((float(f[2]), f[3], np.array(f[4:], dtype=float)))
    return rows


LAMB_ROWS = _lamb_rows()
LAMB_STRAINS = {"E1": np.diag([1.0, -0.5, -0.5]),
                "E3": np.array([[0.0, 0, 0], [0, 0, 1], [0, 1, 0]]),
                "E4": np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, 0]])}


def test_lamb_rows_present():
    assert sorted({s for s, _, _ in LAMB_ROWS}) == [2.1, 3.9]
    assert len(LAMB_ROWS) == 22


@pytest.mark.parametrize("s,case,ref", LAMB_ROWS, ids=[f"{s}-{c}" for s, c, _ in LAMB_ROWS])
def test_lamb_table(s, case, ref):
    R = grand_resistance(s, [1.0, 0.0, 0.0])       # sphere 1 at -x, sphere 2 at +x
    if case[0] in "FT":                            # unit HYDRODYNAMIC force/torque (module docstring)
        sphere, comp = int(case[1]), int(case[2]) - 1
        f = np.zeros(12)
        f[(iU if case[0] == "F" else iW)(sphere).start + comp] = 1.0
        v, st = solve_forced(R, f)
    else:                                          # free pair, U_inf = E.x, Omega_inf = 0
        v, st = solve_free_in_strain(R, to5(LAMB_STRAINS[case]))
    mine = np.concatenate([v, townsend5(to33(st[iS(1)])), townsend5(to33(st[iS(2)]))])
    rtol = 5e-5 if (case == "E3" and s < 3) else 1e-5  # Lamb's Z^M near contact, see docstring
    bad = ~(np.abs(mine - ref) <= 1e-7 + rtol * np.abs(ref))
    assert not bad.any(), (f"{case} at s'={s}: columns {np.flatnonzero(bad)} "
                           f"mine {mine[bad]} table {ref[bad]}")
