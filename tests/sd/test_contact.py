"""Rough contact with Coulomb friction (monostress.sd.contact; docs/sd.md section 4).

The paper's contact-force coefficients (eqs 3.1-3.2) against the exact isolated pair, the signs,
the exact complementarity solver against brute-force enumeration, the friction law, and the
overlap correction.
"""

import itertools
import math

import numpy as np
import pytest

from monostress.sd import contact as ct
from monostress.sd.nearfield import two_body_resistance
from monostress.sd.solve import System

#: Every test here is small and also passes with the kernels' Python source (NUMBA_DISABLE_JIT=1).
pytestmark = pytest.mark.kernels

PI = math.pi


def _pair_delassus(zeta):
    """D = J K J^T of an isolated pair at gap zeta along x (exact two-sphere mobility)."""
    r = np.array([[2.0 + zeta, 0.0]])
    res = two_body_resistance(r)[0]
    idx = [0, 1, 2, 6, 7, 8]   # U_x, U_y, Omega_z of both spheres (particles layout)
    k_pp = np.linalg.inv(res[np.ix_(idx, idx)])
    # reorder to the blocks layout of System: [U1x, U1y, U2x, U2y, W1, W2]
    perm = [0, 1, 3, 4, 2, 5]
    k = k_pp[np.ix_(perm, perm)]
    c = ct.Contacts(np.array([0]), np.array([1]), r, np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]]),
                    np.array([zeta]))
    jm = ct.jacobian(c, 2, True)
    return jm @ k @ jm.T


@pytest.mark.parametrize("zeta, tol_n, tol_t", [(1e-4, 5e-6, 1e-3), (1e-3, 2e-4, 1e-3), (1e-2, 1e-2, 1e-2)])
def test_paper_coefficients_are_the_exact_pair_to_leading_order(zeta, tol_n, tol_t):
    """Eq. 3.1: C_n = 6 pi/(4 zeta + ...) is 1/D_nn of the exact pair (the force that stops an
    approach), and the magnitude of eq. 3.2's coefficient is 1/D_tt, up to the O(zeta) terms the
    paper neglects (measured: 1.2e-6, 7.8e-5, 4.6e-3 normal; 1.9e-4, 2.6e-4, 5.3e-3 tangential)."""
    d = _pair_delassus(zeta)
    assert abs(d[0, 1]) < 1e-12 * d[0, 0]          # normal and slip decouple along the line of centres
    assert abs(ct.paper_normal_coefficient(zeta) * d[0, 0] - 1.0) < tol_n
    assert abs(ct.paper_tangential_coefficient(zeta) * d[1, 1] - 1.0) < tol_t


@pytest.mark.parametrize("zeta", [1e-4, 1e-3, 1e-2, 0.1])
def test_eq_3_2_as_printed_has_the_wrong_sign(zeta):
    """The slip-arresting force on alpha is +sigma/D_tt along tau (D_tt > 0: a force t > 0 on
    alpha lowers the slip of beta past alpha); the printed coefficient
    pi (ln zeta - 6.04 + 6.33/ln zeta)/(1 - 4.69/ln zeta) is negative for every zeta < 1."""
    lz = math.log(zeta)
    printed = PI * (lz - 6.04 + 6.33 / lz) / (1.0 - 4.69 / lz)
    d = _pair_delassus(zeta)
    assert d[1, 1] > 0 and printed < 0
    assert ct.paper_tangential_coefficient(zeta) == pytest.approx(-printed, rel=1e-15)


def _pair_in_cell(angle, zeta=1e-3, box=40.0):
    n = np.array([math.cos(angle), math.sin(angle)])
    pos = np.array([[10.0, 10.0], [10.0, 10.0]]) + np.outer([0.0, 1.0], (2.0 + zeta) * n)
    system = System(pos, box, 0.0)
    return system, ct.candidates(pos, box, 0.0, 1.01 * zeta)


def _relative(system, sol):
    jm = ct.jacobian(sol.contacts, system.n, True)
    return jm @ system.velocities(sol.force) + ct.ambient(sol.contacts, system.shear_rate, True)


@pytest.mark.parametrize("angle", [-PI / 4, -0.3, -1.2])
def test_exact_contact_stops_an_approaching_pair(angle):
    """A touching pair in the compressional quadrant: compressive normal force, zero normal
    relative velocity; nu = 0 no tangential force; nu = inf no slip; finite nu sliding with
    |t| = nu lambda and t along the slip, or sticking with |t| < nu lambda."""
    system, c = _pair_in_cell(angle)
    w0 = (ct.jacobian(c, 2, False) @ system.v_shear + ct.ambient(c, 1.0, False))[0]
    assert w0 < 0
    s0 = ct.solve_contacts(system, c, 1e-3, 0.0, "exact", dt=1e300)   # b = 0: exactly touching
    assert s0.t is None and s0.lam[0] > 0
    assert abs(_relative(system, s0)[0]) < 1e-12 * abs(w0)
    sr = ct.solve_contacts(system, c, 1e-3, math.inf, "exact", dt=1e300)
    w, sig = _relative(system, sr)
    assert sr.lam[0] > 0 and abs(w) < 1e-12 * abs(w0) and abs(sig) < 1e-12
    for nu in (1e-3, 0.3, 10.0):
        sf = ct.solve_contacts(system, c, 1e-3, nu, "exact", dt=1e300)
        w, sig = _relative(system, sf)
        lam, t = sf.lam[0], sf.t[0]
        assert lam > 0 and abs(w) < 1e-12 * abs(w0)
        if abs(sig) > 1e-12:   # sliding
            assert abs(t) == pytest.approx(nu * lam, rel=1e-12) and t * sig > 0
        else:                  # sticking
            assert abs(t) <= nu * lam * (1 + 1e-12)
            assert t == pytest.approx(sr.t[0], rel=1e-9)


def test_separating_pair_gets_no_force():
    system, c = _pair_in_cell(PI / 4)
    for method in ct.CONTACT_METHODS:
        sol = ct.solve_contacts(system, c, 1e-3, 1.0, method, dt=1e300)
        assert sol.active == 0 and not np.any(sol.force)


def test_paper_and_iterated_forces():
    """Paper mode is eqs 3.1-3.2 (with the sign of 3.2 corrected) on the force-free velocities;
    its residual approach velocity is O(zeta) of the original; three iterations remove it."""
    system, c = _pair_in_cell(-0.3)
    rel0 = ct.jacobian(c, 2, True) @ system.v_shear + ct.ambient(c, 1.0, True)
    sp = ct.solve_contacts(system, c, 1e-3, math.inf, "paper")
    assert sp.lam[0] == pytest.approx(-ct.paper_normal_coefficient(1e-3) * rel0[0], rel=1e-14)
    assert sp.t[0] == pytest.approx(ct.paper_tangential_coefficient(1e-3) * rel0[1], rel=1e-14)
    wp, sp_ = _relative(system, sp)
    assert 1e-6 < abs(wp) / abs(rel0[0]) < 1e-3 and abs(sp_) < 1e-3 * abs(rel0[1])
    si = ct.solve_contacts(system, c, 1e-3, math.inf, "iterated", iterations=3)
    wi, sgi = _relative(system, si)
    assert abs(wi) < 1e-9 * abs(rel0[0]) and abs(sgi) < 1e-9 * abs(rel0[1])
    sc = ct.solve_contacts(system, c, 1e-3, 0.01, "paper")        # the Coulomb cap
    assert abs(sc.t[0]) == pytest.approx(0.01 * sc.lam[0], rel=1e-14)


def _enumerate_lcp(d, u0, b):
    """All 2^p active sets of lambda >= 0 _|_ w + b >= 0 with w = u0 + D lambda (frictionless)."""
    p = len(b)
    for active in itertools.product([False, True], repeat=p):
        a = np.flatnonzero(active)
        lam = np.zeros(p)
        if len(a):
            lam[a] = np.linalg.solve(d[np.ix_(a, a)], -(u0 + b)[a])
        w = u0 + d @ lam + b
        if np.all(lam >= -1e-12) and np.all(w >= -1e-10):
            return lam
    raise AssertionError("no solution")


@pytest.mark.parametrize("seed", range(6))
def test_pgs_frictionless_matches_enumeration(seed):
    """The projected Gauss-Seidel solver against brute force over all active sets (the LCP with
    a positive definite D has exactly one solution)."""
    rng = np.random.default_rng(seed)
    p = 6
    a = rng.normal(size=(p, p))
    d = a @ a.T + 0.5 * np.eye(p)
    u0 = rng.normal(size=p)
    b = np.abs(rng.normal(size=p)) * 0.2
    q = np.zeros(p)
    sweeps = ct._pgs(d, u0, b, np.zeros(p), False, 1e-13, 100000, q)
    assert sweeps > 0
    np.testing.assert_allclose(q, _enumerate_lcp(d, u0, b), rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("nu", [0.05, 0.5, 5.0, math.inf])
def test_pgs_friction_satisfies_the_contact_laws(nu):
    """With friction: the returned forces satisfy complementarity and the Coulomb law
    (sticking: sigma = 0, |t| <= nu lambda; sliding: |t| = nu lambda, t sigma > 0). D is
    diagonally dominant, as the lubrication-dominated contact mobility is. With strong coupling
    (0.1 a a^T here) Gauss-Seidel with friction can cycle at large nu: that is reported (negative
    sweeps, counted per run as contact_nonconverged), see test_pgs_reports_nonconvergence."""
    rng = np.random.default_rng(7)
    p = 5
    a = rng.normal(size=(2 * p, 2 * p))
    d = 0.02 * a @ a.T + np.eye(2 * p)
    u0 = rng.normal(size=2 * p)
    u0[:p] = -np.abs(u0[:p])          # approaching
    b = np.zeros(p)
    q = np.zeros(2 * p)
    assert ct._pgs(d, u0, b, np.full(p, nu), True, 1e-13, 100000, q) > 0
    _assert_contact_laws(d, u0, b, nu, q)
    damped = np.zeros(2 * p)              # under-relaxed: the same solution
    assert ct._pgs(d, u0, b, np.full(p, nu), True, 1e-13, 100000, damped, 0.5) > 0
    np.testing.assert_allclose(damped, q, rtol=0, atol=1e-10 * np.abs(q).max())


def _assert_contact_laws(d, u0, b, nu, q, tol=1e-9):
    p = len(b)
    lam, t = q[:p], -q[p:]
    rel = u0 + d @ q
    w, sig = rel[:p] + b, rel[p:]
    assert np.all(lam >= 0) and np.all(w >= -tol) and np.all(np.abs(lam * w) < tol)
    for k in range(p):
        if lam[k] == 0:
            assert t[k] == 0
        elif abs(sig[k]) < tol:
            assert abs(t[k]) <= nu * lam[k] * (1 + 1e-9)
        else:
            assert abs(t[k]) == pytest.approx(nu * lam[k], rel=1e-9) and t[k] * sig[k] > 0


def test_under_relaxed_pgs_converges_where_plain_gauss_seidel_cycles():
    """The strongly coupled D of test_pgs_reports_nonconvergence at nu = 10: plain projected
    Gauss-Seidel cycles for 20000 sweeps, with relax = 0.7 (setting friction_relaxation) it
    converges in tens of sweeps to forces that satisfy the contact laws. (At nu = inf it does
    not help: there the local problems fall back to frictionless contacts.)"""
    p = 5
    d, u0 = _coupled_problem(p)
    nus = np.full(p, 10.0)
    assert ct._pgs(d, u0, np.zeros(p), nus, True, 1e-13, 20000, np.zeros(2 * p)) == -20000
    q = np.zeros(2 * p)
    assert 0 < ct._pgs(d, u0, np.zeros(p), nus, True, 1e-13, 20000, q, 0.7) < 200
    _assert_contact_laws(d, u0, np.zeros(p), 10.0, q, tol=1e-8)
    plain = np.zeros(2 * p)                 # relax = 1 is plain Gauss-Seidel, bit for bit
    ct._pgs(d, u0, np.zeros(p), nus, True, 1e-13, 300, plain)
    again = np.zeros(2 * p)
    ct._pgs(d, u0, np.zeros(p), nus, True, 1e-13, 300, again, 1.0)
    assert np.array_equal(plain, again)


def _pgs_by_columns(d, u0, b, nu, tangential, tol, max_sweeps, q, relax=1.0):
    """The obvious twin of ct._pgs in Python: the same sweeps, each contact's change applied
    along its column d[:, c] (the compiled one reads the row, which is the same numbers only for
    a symmetric d)."""
    damped = tangential and relax != 1.0
    p, m = len(b), len(q)
    u = u0 + d @ q
    for sweep in range(1, max_sweeps + 1):
        change = scale = 0.0
        for c in range(p):
            lam_old, qt_old = q[c], (q[p + c] if tangential else 0.0)
            rn = u[c] - d[c, c] * q[c]
            if tangential:
                rn -= d[c, p + c] * q[p + c]
                rt = u[p + c] - d[p + c, c] * q[c] - d[p + c, p + c] * q[p + c]
            lam = qt = 0.0
            if rn + b[c] < 0.0:
                if not tangential:
                    lam = -(rn + b[c]) / d[c, c]
                else:
                    lam, qt = ct._local(rn + b[c], rt, d[c, c], d[c, p + c], d[p + c, p + c], nu[c])
            gap = max(abs(lam - lam_old), abs(qt - qt_old)) if damped else 0.0
            if damped:
                lam, qt = lam_old + relax * (lam - lam_old), qt_old + relax * (qt - qt_old)
            dl = lam - lam_old
            if dl != 0.0:
                for k in range(m):
                    u[k] += d[k, c] * dl
                q[c] = lam
            change, scale = max(change, abs(dl)), max(scale, abs(lam))
            if tangential:
                dt_ = qt - q[p + c]
                if dt_ != 0.0:
                    for k in range(m):
                        u[k] += d[k, p + c] * dt_
                    q[p + c] = qt
                change, scale = max(change, abs(dt_)), max(scale, abs(qt))
            if damped:
                change = max(change, gap)
        if change <= tol * max(scale, 1e-300):
            return sweep
    return -max_sweeps


@pytest.mark.parametrize("nu,relax", [(0.0, 1.0), (0.5, 1.0), (10.0, 1.0), (10.0, 0.7), (math.inf, 1.0)])
def test_pgs_reads_rows_and_gives_the_column_twin_bit_for_bit(nu, relax):
    """The compiled PGS updates the contact velocities along rows of the symmetric D: the same
    bits, sweep counts and non-convergence as the column-oriented twin, on a contact problem of
    the size of a dense run's (40 contacts, coupled, approaching, with speculative gaps)."""
    rng = np.random.default_rng(11)
    p = 40
    tangential = nu > 0.0
    m = 2 * p if tangential else p
    a = rng.normal(size=(m, m))
    d = 0.02 * a @ a.T + np.eye(m)
    d = 0.5 * (d + d.T)                                  # as the callers build it: exactly symmetric
    u0 = rng.normal(size=m)
    u0[:p] = -np.abs(u0[:p])
    b = np.abs(rng.normal(size=p)) * 0.3
    nus = np.full(p, nu)
    for max_sweeps in (3, 5000):                         # stopped early (not converged) and converged
        q, twin = np.zeros(m), np.zeros(m)
        got = ct._pgs(d, u0, b, nus, tangential, 1e-12, max_sweeps, q, relax)
        want = _pgs_by_columns(d, u0, b, nus, tangential, 1e-12, max_sweeps, twin, relax)
        assert got == want and np.array_equal(q, twin), (max_sweeps, got, want)
    assert (got > 0 or nu == math.inf) and np.any(q[:p] > 0)     # at nu = inf this coupling cycles


def test_contact_dipole_is_compressive():
    c = ct.Contacts(np.array([0]), np.array([1]), np.array([[2.001, 0.0]]), np.array([[1.0, 0.0]]),
                    np.array([[0.0, 1.0]]), np.array([1e-3]))
    d = ct.dipole(c, np.array([3.0]), np.array([0.5]))
    assert d[0, 0] == pytest.approx(-3.0 * 2.001) and d[1, 1] == 0.0
    assert d[0, 1] == d[1, 0] == pytest.approx(0.5 * 0.5 * 2.001)


def test_push_apart_restores_the_contact_gap_across_the_lees_edwards_boundary():
    box, gamma, zeta = 12.0, 0.3, 1e-2
    # sphere 0 near the top edge; the image x_1 + b2 (b2 = (gamma L, L)) of sphere 1 near the
    # bottom edge touches it at half the contact gap
    r = np.array([0.6, 0.8]) * (2.0 + 0.5 * zeta)
    pos = np.array([[5.0, 11.5], [0.0, 0.0]])
    pos[1] = pos[0] + r - np.array([gamma * box, box])
    assert 0 < pos[1, 1] < box and 0 < pos[1, 0] < box
    new, count, depth = ct.push_apart(pos, box, gamma, zeta)
    assert count == 1 and depth == pytest.approx(0.5, rel=1e-9)
    c = ct.candidates(new, box, gamma, 2 * zeta)
    assert len(c) == 1 and c.gap[0] == pytest.approx(zeta, rel=1e-9) and c.gap[0] >= zeta
    shift = new - pos
    np.testing.assert_allclose(shift[0], -shift[1], atol=1e-15)              # symmetric
    assert abs(shift[0, 0] * r[1] - shift[0, 1] * r[0]) < 1e-14               # along the line of centres


def test_push_apart_stops_at_a_pair_inside_by_less_than_the_rounding_of_its_coordinates(monkeypatch):
    """Far from the origin a pair whose gap falls short of zeta by less than the coordinates'
    rounding cannot be moved (the shift is below half an ulp): push_apart stops after the pass
    that changes nothing instead of repeating it ten times, counts nothing, moves nothing."""
    box, zeta = 90.0, 1e-3
    x0 = np.array([80.0, 60.0])
    n = np.array([0.6, 0.8])
    pos = np.array([x0, x0 + (2.0 + zeta) * n])
    gap = ct.candidates(pos, box, 0.0, 2 * zeta).gap[0]
    assert zeta - 1e-13 < gap < zeta                                     # inside, by rounding only
    searches = []
    real = ct.candidates
    monkeypatch.setattr(ct, "candidates", lambda *a, **k: searches.append(1) or real(*a, **k))
    new, count, depth = ct.push_apart(pos, box, 0.0, zeta)
    assert len(searches) == 1 and count == 0 and depth == 0.0
    np.testing.assert_array_equal(new, pos)
    # a pair inside by more than the rounding is still moved, and counted once
    searches.clear()
    pos[1] -= 1e-6 * n
    new, count, depth = ct.push_apart(pos, box, 0.0, zeta)
    assert count == 1 and depth == pytest.approx(1e-3, rel=1e-6) and len(searches) <= 3
    assert ct.candidates(new, box, 0.0, 2 * zeta).gap[0] >= zeta - 1e-13


def _coupled_problem(p=5):
    """A contact problem with strong normal-tangential coupling (0.1 a a^T): D, u0 (approaching)."""
    rng = np.random.default_rng(7)
    a = rng.normal(size=(2 * p, 2 * p))
    u0 = rng.normal(size=2 * p)
    u0[:p] = -np.abs(u0[:p])
    return 0.1 * a @ a.T + np.eye(2 * p), u0


def test_pgs_reports_nonconvergence():
    p = 5
    d, u0 = _coupled_problem(p)
    q = np.zeros(2 * p)
    assert ct._pgs(d, u0, np.zeros(p), np.full(p, math.inf), True, 1e-13, 2000, q) == -2000


@pytest.mark.parametrize("gamma", [0.0, 0.37, -0.49])
def test_candidates_among_the_lubrication_pairs_are_the_direct_search(gamma):
    """The contact candidates filtered from the lubrication pair list (what a run does) are the
    pairs, in the order and with the separations, of a search with the contact reach itself,
    across the Lees-Edwards boundary and in a cell small enough for several images."""
    from monostress.sd.cell import random_configuration
    from monostress.sd.nearfield import find_pairs

    found = 0
    for n, c, reach in ((25, 0.6, 0.161), (3, 0.5, 0.4), (9, 0.3, 0.05), (25, 0.6, 1.4)):
        conf = random_configuration(n, c, seed=4, gap=0.01)
        direct = ct.candidates(conf.pos, conf.L, gamma, reach)
        among = ct.candidates_among(find_pairs(conf.pos, conf.L, gamma, 4.0), reach)
        found += len(direct)
        assert len(among) == len(direct)
        for a, b in zip((direct.i, direct.j, direct.r, direct.n, direct.gap),
                        (among.i, among.j, among.r, among.n, among.gap)):
            np.testing.assert_array_equal(a, b)
    assert found > 20


def _local_solutions(rn, rt, a, c, d, nu):
    """Every solution (lambda, q = -t) of one contact's problem w = rn + a lambda + c q,
    sigma = rt + c lambda + d q under the Coulomb law, by enumerating its branches: open,
    stuck, sliding either way."""
    out = []
    if rn >= 0.0:
        out.append((0.0, 0.0))
    det = a * d - c * c
    lam, q = (-rn * d + rt * c) / det, (rn * c - rt * a) / det
    if lam > 0.0 and abs(q) <= nu * lam:
        out.append((lam, q))
    for s in (1.0, -1.0):
        den = a - nu * s * c
        if den != 0.0:
            lam = -rn / den
            sig = rt + c * lam - d * nu * s * lam
            if lam > 0.0 and s * sig >= 0.0:
                out.append((lam, -nu * s * lam))
    return out


def _random_local_problem(rng, opening=False):
    """(rn, rt, D_nn, D_nt, D_tt, nu): compliances over three decades, any admissible coupling
    |D_nt| < sqrt(D_nn D_tt), nu from 0.1 to 30; rn >= 0 (the contact would open) if ``opening``."""
    a, d = 10.0 ** rng.uniform(-4, -1, size=2)
    c = rng.uniform(-0.99, 0.99) * math.sqrt(a * d)
    nu = 10.0 ** rng.uniform(-1, 1.5)
    rn, rt = rng.normal(size=2)
    return (abs(rn) if opening else rn), rt, a, c, d, nu


def test_local_problem_unique_iff_friction_below_the_coupling_bound():
    """One contact's own 2 x 2 problem (docs/sd_scale_solve.md section 5, "Why friction
    cycles"): with nu |D_nt| < D_nn an approaching contact has exactly one Coulomb solution and
    _local returns it; with nu |D_nt| > D_nn friction can wedge a contact shut: many random
    problems have two or more solutions (an opening contact both open and closed), and for an
    approaching contact _local returns one of them (never its frictionless fallback)."""
    rng = np.random.default_rng(11)
    unique_checked = several = beyond_checked = 0
    for _ in range(4000):
        rn, rt, a, c, d, nu = _random_local_problem(rng)
        sols = _local_solutions(rn, rt, a, c, d, nu)
        if nu * abs(c) < a * (1.0 - 1e-9):
            assert len(sols) == 1, (a, c, d, nu, rn, rt, sols)
            if rn < 0.0:
                lam, q = ct._local(rn, rt, a, c, d, nu)
                assert (lam, q) == pytest.approx(sols[0], rel=1e-9, abs=1e-12)
                unique_checked += 1
        elif nu * abs(c) > a * (1.0 + 1e-9):
            several += len(sols) >= 2
            if rn < 0.0:                                  # _local's contract: an approaching contact
                lam, q = ct._local(rn, rt, a, c, d, nu)  # one of the solutions, whichever branch
                assert any((lam, q) == pytest.approx(s, rel=1e-9, abs=1e-12) for s in sols), (sols, lam, q)
                beyond_checked += 1
    assert unique_checked > 500 and several > 50 and beyond_checked > 500


def test_local_closed_finds_a_closed_solution_of_an_opening_contact_exactly_when_one_exists():
    """_local_closed (the cascade's keep rule) against the branch enumeration: for a contact that
    would open (rn >= 0) it returns a closed Coulomb solution (lambda > 0) if the enumeration has
    one and (-1, 0) if not; closed solutions of an opening contact need nu |D_nt| > D_nn."""
    rng = np.random.default_rng(12)
    found = 0
    for _ in range(4000):
        rn, rt, a, c, d, nu = _random_local_problem(rng, opening=True)
        closed = [s for s in _local_solutions(rn, rt, a, c, d, nu) if s[0] > 0.0]
        lam, q = ct._local_closed(rn, rt, a, c, d, nu)
        if closed:
            assert nu * abs(c) > a
            assert any((lam, q) == pytest.approx(s, rel=1e-9, abs=1e-12) for s in closed), (closed, lam, q)
            found += 1
        else:
            assert (lam, q) == (-1.0, 0.0)
    assert found > 100


def test_cascade_solves_the_problem_plain_gauss_seidel_cycles_on():
    """friction_solver = "cascade" on the strongly coupled 5-contact D at nu = 10 where plain
    Gauss-Seidel cycles (test above): it converges to forces that satisfy the contact laws; on a
    problem plain Gauss-Seidel solves it is the same call, bit for bit, while nothing wedges."""
    p = 5
    d, u0 = _coupled_problem(p)
    nus = np.full(p, 10.0)
    assert ct._local_solve(d, u0, np.zeros(p), nus, True, 1e-13, 20000, np.zeros(2 * p)) == -20000
    q = np.zeros(2 * p)
    assert ct._local_solve(d, u0, np.zeros(p), nus, True, 1e-13, 20000, q, 1.0, "cascade") > 0
    _assert_contact_laws(d, u0, np.zeros(p), 10.0, q, tol=1e-8)
    rng = np.random.default_rng(3)
    a = rng.normal(size=(2 * p, 2 * p))
    easy = a @ a.T + 2 * p * np.eye(2 * p)               # diagonally dominant: no wedging
    u = rng.normal(size=2 * p)
    u[:p] = -np.abs(u[:p])
    plain, cascade = np.zeros(2 * p), np.zeros(2 * p)
    assert ct._local_solve(easy, u, np.zeros(p), nus, True, 1e-13, 1000, plain) > 0
    assert ct._local_solve(easy, u, np.zeros(p), nus, True, 1e-13, 1000, cascade, 1.0, "cascade") > 0
    assert np.array_equal(plain, cascade)
