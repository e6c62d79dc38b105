"""SD resistance solve of the sheared periodic monolayer (monostress.sd.solve).

What is independent of what
---------------------------
* ``method="schur"`` (Schur complement, no inverse of M_inf) vs ``method="dense"`` (R formed
  literally as inv(M_inf) + sum R_lub, 6N x 6N).
* Two spheres in a large periodic cell vs the exact two-sphere functions A, B, beta, K, L, M of
  monostress.hydro (its own mode algebra, docs/hydro.md 3.3), with the periodic corrections
  measured at two cell sizes.
* One sphere per cell vs the monolayer Einstein coefficient 5/3 (docs/physics.md 2) and vs the
  farfield module's periodic self stresslet mobility.
* Exact symmetries of Stokes flow (mirror, reversibility, rotation by pi, Lees-Edwards,
  translation) on random configurations.
* Pair forces vs the two-sphere mobility scalars x^a, x^g.
Measured values are in the docstrings and in docs/sd_nearfield.md 5.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from monostress.errors import InputError
from monostress.hydro import two_sphere
from monostress.sd import farfield as ff
from monostress.sd import nearfield as nf
from monostress.sd import solve as sv

#: Every test here is small and also passes with the kernels' Python source (NUMBA_DISABLE_JIT=1).
pytestmark = pytest.mark.kernels

PI = math.pi
EB = ff.STRESSLET_BASIS


def config(n, c, gamma, seed, gap=0.05):
    """A random configuration (monostress.sd.cell) with every image gap > gap at strain gamma."""
    from monostress.sd.cell import random_configuration
    for k in range(50):
        cfg = random_configuration(n, c, seed=seed + 1000 * k, gap=gap)
        _, _, r = nf.find_pairs(cfg.pos, cfg.L, gamma, 2.0 + gap)
        if len(r) == 0:
            return cfg.pos, cfg.L
    raise RuntimeError("no configuration found")


def rel(a, b):
    return float(np.abs(np.asarray(a) - b).max() / np.abs(b).max())


def pair_functions(res, theta, s):
    """A, B, beta (both spheres), K, L, M (both spheres) from a two-sphere solve in shear."""
    n = np.array([math.cos(theta), math.sin(theta)])
    t = np.array([-n[1], n[0]])
    e2 = np.array([[0.0, 0.5], [0.5, 0.0]])
    r = s * n
    dv = res.du[1] - res.du[0]
    out = {"A": -n @ dv / (n @ e2 @ r), "B": -t @ dv / (t @ e2 @ r)}
    en = e2 @ n
    out["beta"] = res.domega / (n[0] * en[1] - n[1] * en[0])
    n3 = np.array([n[0], n[1], 0.0])
    e3 = np.zeros((3, 3))
    e3[:2, :2] = e2
    en3 = e3 @ n3
    ene = n3 @ e3 @ n3
    p1 = np.outer(n3, en3) + np.outer(en3, n3) - (2 / 3) * ene * np.eye(3)
    p2 = (np.outer(n3, n3) - np.eye(3) / 3) * ene
    basis = np.stack([np.einsum("pij,ij->p", EB, x) for x in (e3, p1, p2)], axis=1)
    klm = np.stack([np.linalg.solve(basis, res.stresslet[a] / (20 * PI / 3) - np.einsum("pij,ij->p", EB, e3))
                    for a in (0, 1)])
    out.update(K=klm[:, 0], L=klm[:, 1], M=klm[:, 2])
    return out


# --------------------------------------------------------------------------------------------
# the two solution routes
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def conf12():
    """N = 12, c = 0.4, strain 0.3, with one pair moved to gap 1e-6."""
    pos, box = config(12, 0.4, 0.3, seed=7)
    i, j, r = nf.find_pairs(pos, box, 0.3, 4.0)
    k = int(np.argmin(np.hypot(r[:, 0], r[:, 1])))
    d = r[k] / np.hypot(*r[k])
    pos = pos.copy()
    pos[j[k]] = pos[i[k]] + (2.0 + 1e-6) * d - (r[k] - (pos[j[k]] - pos[i[k]]))
    _, _, r2 = nf.find_pairs(pos, box, 0.3, 2.0 + 2e-6)  # one pair, no overlap
    assert len(r2) == 1
    return pos, box


def test_schur_equals_dense(conf12):
    """Schur route == dense inv(M_inf) + R_lub to 1e-9 relative in u - u_inf, omega - omega_inf and
    the stresslets, 1e-10 in eta, N1, N2, with a pair at gap 1e-6 (condition number ~1e6) and
    extra forces/torques (measured: 8e-11 in du, 5e-12 in eta; the normal relative velocity of
    the close pair agrees to 3e-11 relative, 1e-8 at gap 1e-9: both routes lose ~eps/gap)."""
    pos, box = conf12
    rng = np.random.default_rng(2)
    fx = rng.normal(size=(12, 2))
    fx -= fx.mean(axis=0)
    tq = rng.normal(size=12)
    for kw in ({}, {"extra_forces": fx, "extra_torques": tq}):
        a = sv.solve(pos, box, 0.3, **kw)
        b = sv.solve(pos, box, 0.3, method="dense", **kw)
        assert rel(a.du, b.du) < 1e-9 and rel(a.domega, b.domega) < 1e-9
        assert rel(a.stresslet, b.stresslet) < 1e-9
        assert abs(a.eta - b.eta) < 1e-10 * a.eta and abs(a.n1 - b.n1) < 1e-10 * a.eta
        assert abs(a.n2 - b.n2) < 1e-10 * a.eta
        assert a.npairs == b.npairs > 12


def test_force_torque_balance(conf12):
    """The solved velocities satisfy R_FU v + R_FE (-e) = F_ext (residual 1e-10 relative to
    the largest force term), with R = inv(M_inf) + sum R_lub assembled independently."""
    pos, box = conf12
    n = len(pos)
    rng = np.random.default_rng(4)
    fx = rng.normal(size=(n, 2))
    res = sv.solve(pos, box, 0.3, extra_forces=fx)
    idx = nf._layout_particles(n)
    r = np.linalg.inv(ff.grand_mobility(pos, box, 0.3, layout="particles"))
    rl, _ = sv.lubrication_matrix(pos, box, 0.3, 4.0, idx)
    r = r + rl
    v = np.zeros(6 * n)
    v[idx[:, :2].ravel()] = res.du.ravel()
    v[idx[:, 2]] = res.domega
    v[idx[:, 4]] = -1.0 / math.sqrt(2.0)  # -E_inf on e2
    out = r @ v
    terms = np.abs(r[idx[:, :3].ravel()] * v).max()
    assert np.abs(out[idx[:, :2].ravel()] - fx.ravel()).max() < 1e-10 * terms
    assert np.abs(out[idx[:, 2]]).max() < 1e-10 * terms
    # and the stresslets are the S rows (hydrodynamic S^H = -S)
    assert rel(-out[idx[:, 3:].ravel()], res.stresslet.ravel()) < 1e-10


# --------------------------------------------------------------------------------------------
# two spheres in a large cell == the exact two-sphere functions
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("gap", [1e-5, 1e-2, 1.0, 10.0])
def test_two_spheres_in_large_cell(gap):
    """Pair at angle 0.3 in shear, lub_cutoff 15 (so R_lub acts at every gap here): A, B, beta,
    K, L, M against monostress.hydro. The periodic images change them by O(L^-3) (the pair's
    force-free: the O(1/L) image term of the F -> U block is a constant, which a zero net force
    does not see; image stresslet fields ~ r^-2 give relative velocities ~ s/L^3). Measured at
    L = 60: |error| <= 2.4e-4 (M near contact), ratio error(60)/error(120) = 7.9-8.1 for gaps
    < 1 and 6.96-8.30 at gap 1, i.e. L^-3. Asserted: |error(60)| < 3e-4, ratio in [6.5, 9.5]
    for gaps <= 1; at gap 10 (s/L = 0.2, the L^-3 law not yet clean) |error(60)| < 5e-5."""
    th = 0.3
    s = 2.0 + gap
    exact = {k: float(v) for k, v in two_sphere(gap=gap, names=("A", "B", "beta", "K", "L", "M")).items()}
    errs = []
    for box in (60.0, 120.0):
        pos = np.array([[3.0, 4.0], [3.0 + s * math.cos(th), 4.0 + s * math.sin(th)]])
        got = pair_functions(sv.solve(pos, box, 0.0, lub_cutoff=15.0, tol=1e-11), th, s)
        errs.append({k: float(np.max(np.abs(np.asarray(got[k]) - exact[k]))) for k in exact})
    for k in exact:
        if gap <= 1.0:
            assert errs[0][k] < 3e-4, (k, errs[0][k])
            assert 6.5 < errs[0][k] / errs[1][k] < 9.5, (k, errs[0][k], errs[1][k])
        else:
            assert errs[0][k] < 5e-5, (k, errs[0][k])


def test_two_spheres_default_cutoff_far_apart():
    """Beyond the default cut-off (s = 12) the far field alone gives the pair: at L = 60 the
    functions equal those with R_lub switched on to 2e-7 (R_lub(12) ~ 4e-5; measured 1.5e-7),
    i.e. the cut-off costs nothing at this distance."""
    th, s = 0.3, 12.0
    pos = np.array([[3.0, 4.0], [3.0 + s * math.cos(th), 4.0 + s * math.sin(th)]])
    a = pair_functions(sv.solve(pos, 60.0, 0.0, tol=1e-11), th, s)
    b = pair_functions(sv.solve(pos, 60.0, 0.0, lub_cutoff=15.0, tol=1e-11), th, s)
    assert max(float(np.max(np.abs(np.asarray(a[k]) - b[k]))) for k in a) < 2e-7


# --------------------------------------------------------------------------------------------
# one sphere per cell: the monolayer Einstein coefficient
# --------------------------------------------------------------------------------------------
def test_einstein_one_sphere_per_cell():
    """(eta - 1)/c -> 5/3 as c -> 0 (square lattice, strain 0). Exactly, (eta - 1)/c =
    (5/3) (3/(20 pi)) / M_e2e2 with M_e2e2 the periodic self stresslet mobility (farfield;
    1e-12), = (5/3)/(1 + (20 pi/3) 0.1578/L^3 + O(L^-5)) (docs/sd_farfield.md 6.5). Measured
    1.665702 (c = 0.01), 1.657027 (c = 0.05): 5/3 - value = 0.987, 0.965, 0.862 c^1.5 at
    c = 0.001, 0.01, 0.05 (leading coefficient from M_e2e2: 0.989).
    far_field="none": exactly 5/3 (1e-13), and the sphere moves with the flow."""
    vals = {}
    for c in (0.001, 0.01, 0.05):
        box = math.sqrt(PI / c)
        pos = np.array([[0.7, -0.2]])
        res = sv.solve(pos, box, 0.0, tol=1e-11)
        m = ff.grand_mobility(pos, box, 0.0, tol=1e-11, layout="particles")
        assert abs((res.eta - 1) / c - (5 / 3) * (3 / (20 * PI)) / m[4, 4]) < 1e-12
        assert abs(res.n1) < 1e-14 and abs(res.n2) < 1e-14 and np.abs(res.du).max() < 1e-14
        vals[c] = (res.eta - 1) / c
        none = sv.solve(pos, box, 0.0, far_field="none")
        assert abs((none.eta - 1) / c - 5 / 3) < 1e-13
    assert abs(vals[0.01] - 1.665702) < 1e-6 and abs(vals[0.05] - 1.657027) < 1e-6
    for c, v in vals.items():
        assert 0.85 < (5 / 3 - v) / c ** 1.5 < 1.0
    assert 5 / 3 - vals[0.001] < 4e-5


# --------------------------------------------------------------------------------------------
# symmetries
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def conf8():
    pos, box = config(8, 0.35, 0.25, seed=11)
    return pos, box, sv.solve(pos, box, 0.25)


def test_mirror_with_reversed_shear(conf8):
    """x -> -x maps u = y e_x to -y e_x and the lattice at strain gamma to the one at -gamma:
    (x, y) -> (-x, y), gamma -> -gamma, shear_rate -> -1 is the mirror image of the whole problem,
    so eta, N1, N2 are equal (1e-12 relative; measured 4e-16) and u -> (-u_x, u_y), omega ->
    -omega, S_xy -> -S_xy, S_xx, S_yy, S_zz unchanged."""
    pos, box, a = conf8
    p = np.array([-1.0, 1.0])
    b = sv.solve(pos * p, box, -0.25, shear_rate=-1.0)
    for q in ("eta", "n1", "n2"):
        assert abs(getattr(b, q) - getattr(a, q)) < 1e-12 * a.eta
    assert rel(b.u, a.u * p) < 1e-12 and rel(b.omega, -a.omega) < 1e-12
    sa, sb = a.stresslet_cartesian, b.stresslet_cartesian
    assert rel(sb[:, 0, 1], -sa[:, 0, 1]) < 1e-12 and rel(np.einsum("nii->ni", sb), np.einsum("nii->ni", sa)) < 1e-12


def test_mirror_same_shear_flips_normal_stresses(conf8):
    """The mirror image in the SAME shear is the reversed problem above, and Stokes flow is
    linear: u, omega, S all change sign. Hence eta is unchanged but N1 -> -N1, N2 -> -N2: a
    configuration and its mirror image have opposite normal stress differences (a fore-aft
    symmetric microstructure has N1 = N2 = 0). 1e-12 (measured 4e-16)."""
    pos, box, a = conf8
    b = sv.solve(pos * np.array([-1.0, 1.0]), box, -0.25)
    assert abs(b.eta - a.eta) < 1e-12 * a.eta
    assert abs(b.n1 + a.n1) < 1e-12 * a.eta and abs(b.n2 + a.n2) < 1e-12 * a.eta
    assert abs(a.n1) > 1e-3  # the test is not empty


def test_rotation_by_pi_and_lattice_invariance(conf8):
    """(x, y) -> (-x, -y) leaves u_inf and the lattice unchanged: same eta, N1, N2 and
    u - u_inf -> -(u - u_inf). Strain gamma + 1, a translation of every centre, and moving one
    sphere by a lattice vector (gamma L, L) change nothing. Tolerance 1e-10 relative (the Ewald
    sum is accurate to tol = 1e-8 relative to 1/(6 pi) but these maps are exact to ~1e-13)."""
    pos, box, a = conf8
    b = sv.solve(-pos, box, 0.25)
    assert abs(b.eta - a.eta) < 1e-10 and abs(b.n1 - a.n1) < 1e-10 and abs(b.n2 - a.n2) < 1e-10
    assert rel(b.du, -a.du) < 1e-10
    moved = pos + np.array([0.37, -1.9])
    moved[3] += np.array([0.25 * box, box])
    for p, g in ((pos, 1.25), (moved, 0.25)):
        c = sv.solve(p, box, g)
        assert abs(c.eta - a.eta) < 1e-10 and abs(c.n1 - a.n1) < 1e-10 and abs(c.n2 - a.n2) < 1e-10
        assert rel(c.du, a.du) < 1e-9


def test_shear_rate_linearity(conf8):
    """Stokes flow is linear in the shear rate: du, S scale with it; eta does not."""
    pos, box, a = conf8
    b = sv.solve(pos, box, 0.25, shear_rate=2.5)
    assert rel(b.du, 2.5 * a.du) < 1e-12 and rel(b.stresslet, 2.5 * a.stresslet) < 1e-12
    assert abs(b.eta - a.eta) < 1e-12 and abs(b.n1 - 2.5 * a.n1) < 1e-12


# --------------------------------------------------------------------------------------------
# far_field="none", positive definiteness, pair forces
# --------------------------------------------------------------------------------------------
def test_none_is_lubrication_plus_isolated_spheres():
    """far_field="none": R = R_self + sum R_lub. (i) Exactly that (a dense check, 1e-12).
    (ii) It tends to the Ewald result only as c -> 0: one configuration dilated by 1, 2, 4, 8
    (c = 0.3 ... 0.0047): |eta_ewald - eta_none|/c = 0.029, 0.012, 0.0022, 0.00029 (the far-field
    interactions it misses, O(c) relative). (iii) For a close pair it keeps only the singular
    lubrication terms: A -> 1 is right, the O(1) parts are not (at gap 1e-3 in a big cell
    |B_none - B| = 0.12, |M_none - M| = 0.72, against 4e-5 and 2e-4 with the Ewald far field)."""
    pos, box = config(6, 0.3, 0.0, seed=4, gap=0.1)
    res = sv.solve(pos, box, 0.0, far_field="none")
    n = len(pos)
    idx = nf._layout_particles(n)
    rl, _ = sv.lubrication_matrix(pos, box, 0.0, 4.0, idx)
    r = rl + np.diag(np.tile(nf.SELF_RESISTANCE, n))
    iv, ie = idx[:, :3].ravel(), idx[:, 3:].ravel()
    y = np.tile([0.0, -1 / math.sqrt(2.0), 0.0], n)
    v = np.linalg.solve(r[np.ix_(iv, iv)], -r[np.ix_(iv, ie)] @ y)
    assert rel(np.column_stack([res.du, res.domega]).ravel(), v) < 1e-12
    diffs = []
    for lam in (1.0, 2.0, 4.0, 8.0):
        e = sv.solve(pos * lam, box * lam, 0.0)
        o = sv.solve(pos * lam, box * lam, 0.0, far_field="none")
        diffs.append(abs(e.eta - o.eta) / e.c)
    assert all(b < a for a, b in zip(diffs, diffs[1:])) and diffs[-1] < 1e-3
    th, gap = 0.3, 1e-3
    s = 2.0 + gap
    pos2 = np.array([[3.0, 4.0], [3.0 + s * math.cos(th), 4.0 + s * math.sin(th)]])
    got = pair_functions(sv.solve(pos2, 60.0, 0.0, far_field="none"), th, s)
    exact = {k: float(v) for k, v in two_sphere(gap=gap, names=("A", "B", "M")).items()}
    assert abs(got["A"] - exact["A"]) < 3e-3
    assert abs(got["B"] - exact["B"]) > 0.05 and np.max(np.abs(got["M"] - exact["M"])) > 0.3


@pytest.mark.parametrize("gap", [1e-6, 1e-4, 1e-2, 1.0])
def test_resistance_positive_definite_two_spheres(gap):
    """R = inv(M_inf) + R_lub (periodic, L = 20, strain 0.2) is symmetric positive definite:
    its smallest eigenvalue is >= that of inv(M_inf) (R_lub is PSD; measured 13.4 vs 13.0)."""
    th, s = 0.4, 2.0 + gap
    pos = np.array([[1.0, 1.0], [1.0 + s * math.cos(th), 1.0 + s * math.sin(th)]])
    rinf = np.linalg.inv(ff.grand_mobility(pos, 20.0, 0.2, tol=1e-10, layout="particles"))
    rinf = 0.5 * (rinf + rinf.T)
    rl, _ = sv.lubrication_matrix(pos, 20.0, 0.2, 4.0)
    lo_inf = np.linalg.eigvalsh(rinf).min()
    lo = np.linalg.eigvalsh(rinf + rl).min()
    assert lo_inf > 0 and lo >= lo_inf * (1 - 1e-12)


def test_resistance_positive_definite_dense(conf12):
    """N = 12 at c = 0.4 with a pair at gap 1e-6: R_FU of inv(M_inf) + sum R_lub is positive
    definite (Cholesky succeeds, smallest eigenvalue > 0)."""
    pos, box = conf12
    n = len(pos)
    idx = nf._layout_particles(n)
    r = np.linalg.inv(ff.grand_mobility(pos, box, 0.3, layout="particles"))
    rl, _ = sv.lubrication_matrix(pos, box, 0.3, 4.0, idx)
    r = 0.5 * (r + r.T) + rl
    iv = idx[:, :3].ravel()
    assert np.linalg.eigvalsh(r[np.ix_(iv, iv)]).min() > 0
    np.linalg.cholesky(r)


def test_pair_force_two_spheres():
    """Two spheres pushed apart by a pair force f along the line of centres (f on sphere 0 is
    -f n), L = 120: the change of the relative velocity is (f/(3 pi)) (x^a_11 - x^a_12) n and
    the change of the summed hydrodynamic stresslets -2 f (x^g_11 - x^g_12)(nn - I/3)
    (docs/hydro.md 1), to 1e-5 relative (periodic corrections; measured 2e-6). The bulk stress
    gets in addition the dipole sym(r f_01)/V = -f s nn / (2 L^2)."""
    th, gap, fmag, box = 0.9, 0.05, 3.0, 120.0
    s = 2.0 + gap
    n = np.array([math.cos(th), math.sin(th)])
    pos = np.array([[2.0, 3.0], [2.0, 3.0] + s * n])
    base = sv.solve(pos, box, 0.0, tol=1e-11)
    pf = (np.array([0]), np.array([1]), -fmag * n[None, :])
    res = sv.solve(pos, box, 0.0, pair_forces=pf, tol=1e-11)
    sc = {k: float(v) for k, v in two_sphere(gap=gap, names=("xa11", "xa12", "xg11", "xg12")).items()}
    dv = (res.du[1] - res.du[0]) - (base.du[1] - base.du[0])
    want = fmag / (3 * PI) * (sc["xa11"] - sc["xa12"]) * n
    assert rel(dv, want) < 1e-5
    n3 = np.array([n[0], n[1], 0.0])
    p = np.outer(n3, n3) - np.eye(3) / 3
    ds = (res.stresslet_cartesian - base.stresslet_cartesian).sum(axis=0)
    assert rel(ds, -2 * fmag * (sc["xg11"] - sc["xg12"]) * p) < 1e-5
    vol = 2 * box * box
    dsig = res.sigma - base.sigma
    want_sig = ds / vol
    want_sig[:2, :2] += -fmag * s * np.outer(n, n) / vol
    assert np.abs(dsig - want_sig).max() < 1e-14
    # the explicit separation vector gives the same; torques: the contact-point arm a n
    res_r = sv.solve(pos, box, 0.0, pair_forces=pf + (np.array([s * n]),), tol=1e-11)
    assert np.abs(res_r.sigma - res.sigma).max() < 1e-15
    ft = (np.array([0]), np.array([1]), np.array([[0.3, -1.1]]))
    tq = n[0] * ft[2][0, 1] - n[1] * ft[2][0, 0]
    a = sv.solve(pos, box, 0.0, pair_forces=ft, pair_force_torques=True)
    b = sv.solve(pos, box, 0.0, pair_forces=ft, extra_torques=np.array([tq, tq]))
    assert np.array_equal(a.du, b.du) and np.array_equal(a.sigma, b.sigma)


def test_input_errors():
    pos = np.array([[0.0, 0.0], [1.5, 0.0]])
    with pytest.raises(InputError):
        sv.solve(pos, 10.0)                      # overlap
    ok = np.array([[0.0, 0.0], [3.0, 0.0]])
    with pytest.raises(InputError):
        sv.solve(ok, 10.0, far_field="rpy")
    with pytest.raises(InputError):
        sv.solve(ok, 10.0, method="qr")
    with pytest.raises(InputError):
        sv.solve(ok, 10.0, extra_forces=np.zeros(3))
    with pytest.raises(InputError):
        sv.solve(ok, -1.0)
    with pytest.raises(InputError):
        sv.solve(ok, 10.0, pair_forces=(np.array([0]), np.array([5]), np.zeros((1, 2))))


# ---------------------------------------------------------------------------------------------
# The LAPACK factorisations: the same numbers as the scipy.linalg routines they replace
# ---------------------------------------------------------------------------------------------
def test_factors_match_scipy_bit_for_bit():
    from scipy.linalg import cho_factor, cho_solve, lu_factor, lu_solve

    rng = np.random.default_rng(7)
    a = rng.normal(size=(75, 75))
    b = rng.normal(size=(75, 4))
    spd = a @ a.T + 75.0 * np.eye(75)
    f = sv._Factor(spd)
    assert f.chol
    sym = 0.5 * (spd + spd.T)
    assert np.array_equal(f.solve(b), cho_solve(cho_factor(sym, lower=True), b))
    assert np.array_equal(f.solve(b[:, 0]), cho_solve(cho_factor(sym, lower=True), b[:, 0]))
    lu = sv._LU(a)
    assert np.array_equal(lu.solve(b), lu_solve(lu_factor(a), b))
    assert np.allclose(a @ lu.solve(b), b, rtol=0, atol=1e-10)
    # indefinite: Cholesky fails, the LU of the symmetrised matrix takes over
    ind = 0.5 * (a + a.T)
    g = sv._Factor(ind)
    assert not g.chol
    assert np.array_equal(g.solve(b), lu_solve(lu_factor(ind), b))


def test_singular_lu_warns():
    with pytest.warns(RuntimeWarning, match="singular"):
        sv._LU(np.array([[1.0, 2.0], [2.0, 4.0]]))
