"""The iterative SD solve (monostress.sd.solve_iterative) against the dense System of
monostress.sd.solve: the same resistance problem, with M_inf only applied (the dense adapter
wrapping farfield.grand_mobility) and solved by preconditioned GMRES in the saddle-point form,
against inv(M_inf) formed through the Schur route. Independent in everything but the matrices."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from monostress.sd import contact as ct
from monostress.sd import farfield as ff
from monostress.sd import simulate as sim
from monostress.sd import solve as sv
from monostress.sd import solve_iterative as si
from monostress.sd.cell import random_configuration
from monostress.sd.nearfield import _layout_blocks, find_pairs

TOL = 1e-10
#: The issue's solve-equality criterion is 1e-6 relative at solver_tol 1e-10; what the solves
#: reach (measured: velocities and stresslets <= 8e-11, contact forces and the fast operator
#: <= 1.3e-9, the contact tolerance being 10 solver_tol) is held instead, with a margin of about 10.
SOLVE_EQ = 10 * TOL
CONTACT_EQ = 100 * TOL


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """One BLAS thread: the dense twins' LAPACK calls are slower, not faster, on the shared cores."""
    with threadpool_limits(limits=1):
        yield


def sheared_config(n, c, gamma, seed=7, gap=0.02):
    """Random hard-disc configuration pushed apart at strain ``gamma`` (every image gap >= gap)."""
    cfg = random_configuration(n, c, seed=seed, gap=gap, sweeps=20)
    pos, _, _ = ct.push_apart(cfg.pos, cfg.L, gamma, gap, passes=50)
    assert len(find_pairs(pos, cfg.L, gamma, 2.0 + gap * (1.0 - 1e-9))[0]) == 0
    return pos, cfg.L


def with_contacts(pos, box, gamma, zeta, m):
    """``m`` disjoint pairs moved to touch at gap zeta (1 + 1e-9), the rest pushed back to >= zeta."""
    pos = pos.copy()
    used = set()
    for a, b, d in zip(*find_pairs(pos, box, gamma, 2.6)):
        if a == b or a in used or b in used:
            continue
        s = math.hypot(d[0], d[1])
        pos[b] += (2.0 + zeta * (1.0 + 1e-9) - s) * d / s
        used.update((a, b))
        if len(used) == 2 * m:
            break
    return ct.push_apart(pos, box, gamma, zeta, passes=50)[0]


def rel(a, b):
    b = np.asarray(b)
    return float(np.abs(np.asarray(a) - b).max() / np.abs(b).max())


@functools.cache
def scene(n, c, gamma):
    pos, box = sheared_config(n, c, gamma)
    pos = with_contacts(pos, box, gamma, 1e-3, 10)
    pos.setflags(write=False)     # shared by the tests (cached)
    return pos, box


CASES = [(n, c, g) for n in (25, 100) for c in (0.4, 0.6) for g in (0.0, 0.3, -0.5)]


@pytest.mark.parametrize("n,c,gamma", CASES)
def test_iterative_equals_dense_velocities_and_stresslets(n, c, gamma):
    pos, box = scene(n, c, gamma)
    dense = sv.System(pos, box, gamma)
    it = si.IterativeSystem(pos, box, gamma, solver_tol=TOL)
    f = np.random.default_rng(n).normal(size=3 * n)
    assert rel(it.v_shear, dense.v_shear) <= SOLVE_EQ
    v, vd = it.velocities(f), dense.velocities(f)
    assert rel(v, vd) <= SOLVE_EQ
    sd_ = dense.stresslets(vd, f)
    assert rel(it.stresslets(v, f), sd_) <= SOLVE_EQ                 # from the cached far-field forces
    assert rel(it.stresslets(v.copy() * (1.0 + 1e-15), f), sd_) <= SOLVE_EQ   # by the inner M_ES solve
    rs, rd = sv.result(it, pos, box, f), sv.result(dense, pos, box, f)
    assert abs(rs.eta - rd.eta) <= SOLVE_EQ * abs(rd.eta)
    assert rel(rs.sigma, rd.sigma) <= SOLVE_EQ
    fm = np.random.default_rng(n + 1).normal(size=(3 * n, 4))
    assert rel(it.response(fm), dense.response(fm)) <= SOLVE_EQ
    # every solve converged, and the count does not depend on N (about 30 at 1e-10)
    assert max(it.log.iterations) <= 60 and max(it.log.residuals) <= TOL
    assert it.log.solves == 1 + 1 + 1 + 4


@pytest.mark.parametrize("n,c,gamma", [(25, 0.6, 0.3), (100, 0.4, -0.5), (100, 0.6, 0.0)])
@pytest.mark.parametrize("nu", [0.0, 0.5, math.inf])
def test_exact_contacts_with_the_iterative_system_equal_dense(n, c, gamma, nu):
    zeta = 1e-3
    pos, box = scene(n, c, gamma)
    dense = sv.System(pos, box, gamma)
    it = si.IterativeSystem(pos, box, gamma, solver_tol=TOL)
    cands = ct.candidates_among(it.pairs, zeta + 0.04)
    sd_ = ct.solve_contacts(dense, cands, zeta, nu, "exact")
    sf = ct.solve_contacts(it, cands, zeta, nu, "exact")
    assert sd_.active >= 2 and sf.active == sd_.active
    assert rel(sf.lam, sd_.lam) <= CONTACT_EQ
    if nu > 0:
        assert rel(sf.t, sd_.t) <= CONTACT_EQ
    assert rel(sf.force, sd_.force) <= CONTACT_EQ
    rs = sv.result(it, pos, box, sf.force, sf.dipole)
    rd = sv.result(dense, pos, box, sd_.force, sd_.dipole)
    assert abs(rs.eta - rd.eta) <= CONTACT_EQ * abs(rd.eta)
    assert rel(rs.u, rd.u) <= CONTACT_EQ and rel(rs.stresslet, rd.stresslet) <= CONTACT_EQ


@pytest.mark.parametrize("method", ["paper", "iterated"])
def test_paper_contacts_with_the_iterative_system_equal_dense(method):
    pos, box = scene(25, 0.6, 0.3)
    dense = sv.System(pos, box, 0.3)
    it = si.IterativeSystem(pos, box, 0.3, solver_tol=TOL)
    cands = ct.candidates_among(it.pairs, 1e-3 * (1 + 2e-6))
    sd_ = ct.solve_contacts(dense, cands, 1e-3, 0.5, method)
    sf = ct.solve_contacts(it, cands, 1e-3, 0.5, method)
    assert sd_.active > 0 and rel(sf.lam, sd_.lam) <= SOLVE_EQ and rel(sf.force, sd_.force) <= SOLVE_EQ


def test_error_follows_solver_tol():
    """The relative error of the velocities and stresslets is below solver_tol (measured 0.1-0.6 x)."""
    pos, box = scene(100, 0.6, -0.5)
    dense = sv.System(pos, box, -0.5)
    far = si.FarOperator.build(pos, box, -0.5)
    f = np.random.default_rng(3).normal(size=300)
    vd = dense.velocities(f)
    sd_ = dense.stresslets(vd, f)
    its = []
    for tol in (1e-4, 1e-7, 1e-10):
        it = si.IterativeSystem(pos, box, -0.5, solver_tol=tol, far=far)
        v = it.velocities(f)
        assert rel(v, vd) <= tol and rel(it.v_shear, dense.v_shear) <= tol
        assert rel(it.stresslets(v, f), sd_) <= tol
        its.append(it.log.iterations[0])
    assert its[0] < its[1] < its[2]


def test_non_convergence_raises():
    pos, box = scene(25, 0.4, 0.0)
    with pytest.raises(si.SolverNotConverged, match="did not converge in 4 iterations"):
        si.IterativeSystem(pos, box, 0.0, solver_tol=1e-12, max_iter=4, restart=2)
    it = si.IterativeSystem(pos, box, 0.0, solver_tol=1e-8)
    it.max_iter = 3
    with pytest.raises(si.SolverNotConverged) as info:
        it.response(np.eye(75)[:, :3])
    assert info.value.iterations == 3 and info.value.residual > 1e-8 and info.value.tol == 1e-8


def test_warm_start_and_reuse_of_the_far_field():
    pos, box = sheared_config(100, 0.6, 0.3)     # gaps >= 0.02: the moved copy below does not overlap
    far = si.FarOperator.build(pos, box, 0.3)
    cold = si.IterativeSystem(pos, box, 0.3, solver_tol=TOL, far=far)
    again = si.IterativeSystem(pos, box, 0.3, solver_tol=TOL, far=far, x0=cold.warm_start)
    assert again.log.iterations[0] <= 1 and rel(again.v_shear, cold.v_shear) <= 1e-9
    # a configuration moved a little (one small step): the previous solution as the start
    step = pos + 1e-3 * np.random.default_rng(0).normal(size=pos.shape)
    ref = si.IterativeSystem(step, box, 0.3, solver_tol=TOL)
    warm = si.IterativeSystem(step, box, 0.3, solver_tol=TOL, x0=cold.warm_start)
    assert warm.log.iterations[0] < ref.log.iterations[0]
    assert rel(warm.v_shear, ref.v_shear) <= 1e-9


def test_lubrication_only_needs_no_iteration():
    pos, box = scene(25, 0.6, -0.5)
    dense = sv.System(pos, box, -0.5, far_field="none")
    it = si.IterativeSystem(pos, box, -0.5, far_field="none")
    f = np.linspace(-1.0, 1.0, 75)
    v = it.velocities(f)
    assert rel(v, dense.velocities(f)) <= 1e-10
    assert rel(it.stresslets(v, f), dense.stresslets(v, f)) <= 1e-10
    assert it.log.solves == 0 and it.far is None


def test_self_block_and_an_unbatched_operator():
    """The preconditioner's self block is the diagonal block of M_inf; an operator that only
    multiplies vectors (the protocol's minimum) gives the same solution."""
    n, c, gamma = 25, 0.4, 0.3
    pos, box = scene(n, c, gamma)
    m = ff.grand_mobility(pos, box, gamma, layout="blocks")
    idx = _layout_blocks(n)
    m0 = si.self_mobility_block(box, gamma)
    for a in range(n):
        np.testing.assert_allclose(m[np.ix_(idx[a], idx[a])], m0, rtol=0, atol=1e-12)

    class VectorOnly:
        def __init__(self, pos, box, gamma, tol):
            self.m = ff.grand_mobility(pos, box, gamma, tol=tol, layout="blocks")

        def apply(self, x):
            assert x.ndim == 1
            return self.m @ x

    ref = si.IterativeSystem(pos, box, gamma, solver_tol=TOL)
    vec = si.IterativeSystem(pos, box, gamma, solver_tol=TOL, operator=VectorOnly)
    assert rel(vec.v_shear, ref.v_shear) <= 1e-9
    fm = np.eye(3 * n)[:, :3]
    assert rel(vec.response(fm), ref.response(fm)) <= 1e-9


def test_fast_operator_is_a_drop_in():
    pytest.importorskip("monostress.sd.farfield_fast")
    n, c, gamma = 25, 0.6, 0.3
    pos, box = scene(n, c, gamma)
    dense = sv.System(pos, box, gamma)
    it = si.IterativeSystem(pos, box, gamma, solver_tol=TOL, operator="fast")
    f = np.random.default_rng(5).normal(size=3 * n)
    v, vd = it.velocities(f), dense.velocities(f)
    assert rel(v, vd) <= CONTACT_EQ and rel(it.stresslets(v, f), dense.stresslets(vd, f)) <= CONTACT_EQ


@pytest.mark.parametrize("far_every", [0, 2])
def test_a_run_with_the_iterative_system_follows_the_dense_one(monkeypatch, far_every):
    """Model builds its System per RK4 stage; with the iterative one in its place (a setting
    later) a short run with exact contacts and friction gives the same trajectory and stress."""
    n, c, zeta, nu = 25, 0.6, 1e-3, 0.5
    settings = sim.SETTINGS.validate({"dt": 0.01, "contact": "exact", "far_field_every": far_every,
                                      "discard": 0.0, "block": 0.01})
    pos, box = scene(n, c, 0.0)

    def run():
        model = sim.Model(n, c, zeta, nu, settings)
        assert abs(model.box - box) < 1e-12
        return sim.run(model, pos, 3)

    dense = run()
    monkeypatch.setattr(sim, "System", functools.partial(si.IterativeSystem, solver_tol=TOL))
    it = run()
    assert dense.steps["contacts"][0] > 0
    np.testing.assert_array_equal(it.steps["contacts"], dense.steps["contacts"])
    for key in ("eta", "n1", "n2", "eta_hydro", "eta_contact_force"):
        assert rel(it.steps[key], dense.steps[key]) <= 1e-6, key
    assert np.abs(it.final - dense.final).max() <= 1e-8


def test_carried_forces_follow_the_pair_and_its_nearest_image():
    """carried_forces maps a previous solution onto new candidates like lag(): the same (i, j),
    the nearest image closer than 1; zero for pairs it did not carry."""
    r = np.array([[2.001, 0.0], [0.0, 2.0], [1.5, 1.5]])
    base = ct.candidates_among((np.array([0, 1, 2]), np.array([1, 2, 3]), r), 1.0)
    prev = ct.ContactSolution(base, np.array([1.0, 0.0, 3.0]), np.array([0.5, -0.25, 0.0]), np.zeros(12),
                              np.zeros((2, 2)))
    # now: pair (0, 1) moved a little, pair (1, 2) another image 40 away, (2, 3) gone, (0, 3) new
    r2 = np.array([[2.0, 0.01], [0.0, -38.0], [2.0, 0.0]])
    now = ct.candidates_among((np.array([0, 1, 0]), np.array([1, 2, 3]), r2), 50.0)
    q = ct.carried_forces(now, prev, tangential=True)
    assert np.array_equal(q, [1.0, 0.0, 0.0, -0.5, 0.0, 0.0])        # [lambda; -t]
    assert np.array_equal(ct.carried_forces(now, prev, tangential=False), [1.0, 0.0, 0.0])
    nothing = ct.ContactSolution(base, np.zeros(3), np.zeros(3), np.zeros(12), np.zeros((2, 2)))
    assert ct.carried_forces(now, nothing, True) is None and ct.carried_forces(now, None, True) is None


@pytest.mark.parametrize("nu", [0.5, 10.0, math.inf])
def test_the_splitting_started_from_the_previous_forces_finds_the_same_solution(nu):
    """Started from the forces of a nearby configuration (the previous RK4 stage), the splitting
    reaches the cold start's solution (the fixed point is the same; docs/sd_scale_solve.md 5) to
    the contact tolerance (what it saves is measured by benchmarks/bench_contact_start.py)."""
    zeta, gamma = 1e-3, 0.3
    pos, box = scene(100, 0.6, gamma)
    it0 = si.IterativeSystem(pos, box, gamma, solver_tol=TOL)
    first = ct.solve_contacts(it0, ct.candidates_among(it0.pairs, zeta + 0.04), zeta, nu, "lagged")
    assert first.active >= 3
    # a nearby configuration (as the next RK4 stage is): every centre moved by up to 1e-4, then
    # pairs closer than zeta pushed back to it
    shift = 1e-4 * np.random.default_rng(3).uniform(-1.0, 1.0, pos.shape)
    pos2 = ct.push_apart(pos + shift, box, gamma, zeta, passes=50)[0]
    sols = []
    for start in (None, first):
        it = si.IterativeSystem(pos2, box, gamma, solver_tol=TOL)
        sols.append(ct.solve_contacts(it, ct.candidates_among(it.pairs, zeta + 0.04), zeta, nu, "lagged",
                                      start=start))
    cold, warm = sols
    assert warm.active == cold.active >= 3
    assert rel(warm.lam, cold.lam) <= 1e-6 and rel(warm.force, cold.force) <= 1e-6
    assert rel(warm.t, cold.t) <= 1e-6
    assert not np.array_equal(warm.lam, cold.lam)       # it did start elsewhere


@pytest.mark.parametrize("far_field", ["ewald", "none"])
def test_a_growing_active_set_solves_only_its_new_columns_with_the_same_bits(far_field):
    """The splitting's near-field response K0 J^T (contact._near_columns) keeps the columns it
    has solved: each equals, bit for bit, its column in one multi-column solve of the whole set
    (the numba sweep treats columns independently), and a grown set solves only the new rows."""
    gamma = 0.3
    pos, box = scene(100, 0.6, gamma)
    it = si.IterativeSystem(pos, box, gamma, solver_tol=1e-6, far_field=far_field)
    jm = ct.jacobian(ct.candidates_among(it.pairs, 0.2), 100, True, sparse=True)
    rows = np.sort(np.random.default_rng(5).choice(jm.shape[0], 40, replace=False))
    solved, counted = {}, []
    columns = it.near_response_columns

    def counting(f):
        counted.append(f.shape[1])
        return columns(f)

    it.near_response_columns = counting
    first = rows[::3]
    assert np.array_equal(ct._near_columns(it, jm, first, solved), it.near_response(jm[first].T.toarray()))
    grown = ct._near_columns(it, jm, rows, solved)
    assert np.array_equal(grown, it.near_response(jm[rows].T.toarray()))
    assert counted == [len(first), len(rows) - len(first)]
    # two rows or fewer: the single-column solves, uncached, as near_response itself takes them
    few = ct._near_columns(it, jm, rows[:2], {})
    assert np.array_equal(few, it.near_response(jm[rows[:2]].T.toarray())) and len(counted) == 2


@pytest.mark.parametrize("n,c", [(25, 0.6), (100, 0.74)])
def test_the_pair_resistance_is_symmetric_definite_and_exact_for_one_pair(n, c):
    """R2 (the "pairs" preconditioner) is symmetric positive definite even where spheres have
    several close neighbours (the plain pairwise-additive sum is not: docs/sd_scale_solve.md 2a),
    and a pair alone in a large cell gets the inverse of its two-sphere mobility."""
    pos, box = sheared_config(n, c, 0.3, gap=0.005)
    near = si.NearField(pos, box, 0.3)
    m0 = si.self_mobility_block(box, 0.3)
    r2 = si.pair_resistance(near, m0).toarray()
    i, j, r = near.pairs
    close = (i != j) & (np.hypot(r[:, 0], r[:, 1]) < si.PAIR_CUTOFF)
    assert np.bincount(np.concatenate([i[close], j[close]])).max() >= 3     # crowded spheres are there
    assert np.abs(r2 - r2.T).max() <= 1e-12 * np.abs(r2).max()
    assert np.linalg.eigvalsh(r2).min() > 0.0
    # a hexagonal patch of 19 spheres at gap 0.01: the plain pairwise sum has eigenvalues near -8
    d = 2.01
    hexa = np.array([(a * d + b * d / 2, b * d * math.sqrt(3) / 2) for a in range(-2, 3) for b in range(-2, 3)
                     if abs(a + b) <= 2])
    r2 = si.pair_resistance(si.NearField(hexa, 30.0, 0.0), si.self_mobility_block(30.0, 0.0)).toarray()
    assert np.linalg.eigvalsh(r2).min() > 0.0
    two = np.array([[0.0, 0.0], [2.05, 0.4]])
    big = 200.0
    near2 = si.NearField(two, big, 0.0)
    m02 = si.self_mobility_block(big, 0.0)
    idx = _layout_blocks(2)
    exact = ff.grand_mobility(two, big, 0.0, layout="blocks")
    r22 = si.pair_resistance(near2, m02).toarray()
    assert rel(r22, np.linalg.inv(exact)) <= 1e-3                 # periodic images at L = 200: O(a/L) in M_ij
    assert rel(r22[np.ix_(idx[0], idx[0])], np.linalg.inv(exact)[np.ix_(idx[0], idx[0])]) <= 1e-3


@pytest.mark.parametrize("n,c,gamma", [(25, 0.6, 0.3), (100, 0.4, -0.5), (100, 0.6, 0.0)])
def test_the_pairs_preconditioner_gives_the_same_solution_in_fewer_iterations(n, c, gamma):
    pos, box = scene(n, c, gamma)
    dense = sv.System(pos, box, gamma)
    far = si.FarOperator.build(pos, box, gamma)
    its = {}
    for kind in ("self", "pairs"):
        it = si.IterativeSystem(pos, box, gamma, solver_tol=TOL, far=far, preconditioner=kind)
        f = np.random.default_rng(n).normal(size=3 * n)
        assert rel(it.v_shear, dense.v_shear) <= CONTACT_EQ
        v, vd = it.velocities(f), dense.velocities(f)
        assert rel(v, vd) <= CONTACT_EQ
        assert rel(it.stresslets(v, f), dense.stresslets(vd, f)) <= CONTACT_EQ
        fm = np.random.default_rng(n + 1).normal(size=(3 * n, 3))
        assert rel(it.response(fm), dense.response(fm)) <= CONTACT_EQ
        cands = ct.candidates_among(it.pairs, 1e-3 + 0.04)
        sd_, sf = (ct.solve_contacts(s, cands, 1e-3, 0.5, "exact") for s in (dense, it))
        assert sd_.active >= 2 and sf.active == sd_.active and rel(sf.force, sd_.force) <= CONTACT_EQ
        its[kind] = np.mean(it.log.iterations[:5])
    assert its["pairs"] <= 0.8 * its["self"], its


def test_an_unknown_preconditioner_is_refused():
    pos, box = scene(25, 0.4, 0.0)
    with pytest.raises(si.InputError, match="preconditioner"):
        si.IterativeSystem(pos, box, 0.0, preconditioner="jacobi")
