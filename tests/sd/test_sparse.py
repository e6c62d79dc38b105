"""Sparse near field and the sparse lubrication-only solve (monostress.sd.sparse) against the dense
route of monostress.sd.solve (System, lubrication_matrix): the same pairs, the same blocks, a
different assembly (compiled CSR, sums in another order) and a different factorisation (QDLDL's
sparse LDL^T vs LAPACK Cholesky), so agreement to rounding is the test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from monostress.errors import InputError
from monostress.sd import contact as ct
from monostress.sd import solve as sv
from monostress.sd import sparse as sps
from monostress.sd.cell import random_configuration
from monostress.sd.nearfield import _layout_blocks, _layout_particles, find_pairs


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """One BLAS thread: the dense twins' LAPACK calls are slower, not faster, on the shared cores."""
    with threadpool_limits(limits=1):
        yield


def sheared_config(n, c, gamma, seed=7, gap=0.02):
    """A random configuration (hard-disc MC at strain 0), then pushed apart at strain ``gamma`` so
    that every image gap is >= ``gap`` there; it has pairs just beyond ``gap`` (contact candidates)."""
    cfg = random_configuration(n, c, seed=seed, gap=gap, sweeps=20)
    pos, _, _ = ct.push_apart(cfg.pos, cfg.L, gamma, gap, passes=50)
    _, _, r = find_pairs(pos, cfg.L, gamma, 2.0 + gap * (1.0 - 1e-9))
    assert len(r) == 0
    return pos, cfg.L


def with_contacts(pos, box, gamma, zeta, m, seed=0):
    """``pos`` with ``m`` pairs (disjoint spheres) moved to touch at gap zeta (1 + 1e-9), the rest
    pushed back to gap >= zeta: a configuration with contacts for the exact contact solver."""
    pos = pos.copy()
    i, j, r = find_pairs(pos, box, gamma, 2.6)
    used = set()
    moved = 0
    for a, b, d in zip(i, j, r):
        if a == b or a in used or b in used:
            continue
        s = math.hypot(d[0], d[1])
        pos[b] += (2.0 + zeta * (1.0 + 1e-9) - s) * d / s
        used.update((a, b))
        moved += 1
        if moved == m:
            break
    pos, _, _ = ct.push_apart(pos, box, gamma, zeta, passes=50)
    return pos


def rel(a, b):
    b = np.asarray(b)
    return float(np.abs(np.asarray(a) - b).max() / np.abs(b).max())


CASES = [(n, c, g) for n in (25, 100) for c in (0.4, 0.6) for g in (0.0, 0.3, -0.5)]


@pytest.mark.parametrize("n,c,gamma", CASES)
def test_sparse_lubrication_equals_dense_assembly(n, c, gamma):
    pos, box = sheared_config(n, c, gamma)
    for layout, idx in (("blocks", _layout_blocks(n)), ("particles", _layout_particles(n))):
        mat, pairs = sps.lubrication_sparse(pos, box, gamma, 4.0, layout)
        dense, dpairs = sv.lubrication_matrix(pos, box, gamma, 4.0, idx)
        for a, b in zip(pairs, dpairs):
            np.testing.assert_array_equal(a, b)
        assert mat.shape == (6 * n, 6 * n)
        assert rel(mat.toarray(), dense) <= 1e-14
        # O(N) storage: at most 144 entries per pair (fewer where pairs share a particle block)
        assert mat.nnz <= 144 * len(pairs[0])


def coo_assembly(n, i, j, blocks, layout):
    """The obvious twin of :func:`.sparse.assemble_pairs`: every entry of every block as a COO
    triplet (block p, row a, column b at (G[p, a], G[p, b]), G[p] = [idx[i_p], idx[j_p]]),
    duplicates summed by scipy's COO -> CSR conversion."""
    import scipy.sparse as sp
    idx = sps.layout_index(n, layout)
    g = np.concatenate([idx[np.asarray(i)], idx[np.asarray(j)]], axis=1)     # (P, 12)
    rows, cols = np.repeat(g, 12, axis=1).ravel(), np.tile(g, (1, 12)).ravel()
    mat = sp.csr_matrix((np.ascontiguousarray(blocks).ravel(), (rows, cols)), shape=(6 * n, 6 * n))
    mat.sum_duplicates()
    return mat


@pytest.mark.kernels
@pytest.mark.parametrize("layout", ["blocks", "particles"])
def test_the_compiled_csr_assembly_equals_the_coo_route(layout):
    """Same pattern (row pointers and sorted column indices), same values to rounding: pairs that
    share particles, a sphere paired with its own image (i == j), particles without pairs, and
    random blocks (not symmetric), so that every sub-block lands where COO puts it."""
    rng = np.random.default_rng(3)
    n = 30
    i = np.array([0, 0, 1, 5, 5, 7, 7, 12, 29, 3, 3])
    j = np.array([1, 2, 2, 5, 6, 8, 9, 12, 0, 4, 4])          # (5, 5), (12, 12): own images; (3, 4) twice
    blocks = rng.normal(size=(len(i), 12, 12))
    fast, slow = sps.assemble_pairs(n, i, j, blocks, layout), coo_assembly(n, i, j, blocks, layout)
    np.testing.assert_array_equal(fast.indptr, slow.indptr)
    np.testing.assert_array_equal(fast.indices, slow.indices)
    assert rel(fast.data, slow.data) <= 1e-15
    assert fast.has_canonical_format
    # a real configuration: the lubrication blocks of N = 100 at c = 0.6
    pos, box = sheared_config(100, 0.6, 0.3)
    pi, pj, r = find_pairs(pos, box, 0.3, 4.0)
    from monostress.sd.nearfield import lubrication
    lb = lubrication(r, cutoff=np.inf)
    fast, slow = sps.assemble_pairs(100, pi, pj, lb, layout), coo_assembly(100, pi, pj, lb, layout)
    np.testing.assert_array_equal(fast.indices, slow.indices)
    assert rel(fast.data, slow.data) <= 1e-15


@pytest.mark.parametrize("n,c,gamma", CASES)
def test_lubrication_only_system_equals_dense(n, c, gamma):
    pos, box = sheared_config(n, c, gamma)
    rng = np.random.default_rng(n + int(10 * c))
    f = rng.normal(size=3 * n)
    dense = sv.System(pos, box, gamma, far_field="none")
    fast = sps.LubricationSystem(pos, box, gamma)
    assert fast._fu.spd
    assert rel(fast.v_shear, dense.v_shear) <= 1e-10
    v, vd = fast.velocities(f), dense.velocities(f)
    assert rel(v, vd) <= 1e-10
    assert rel(fast.stresslets(v, f), dense.stresslets(vd, f)) <= 1e-10
    fm = rng.normal(size=(3 * n, 5))
    assert rel(fast.response(fm), dense.response(fm)) <= 1e-10
    rs, rd = sv.result(fast, pos, box, f), sv.result(dense, pos, box, f)
    assert abs(rs.eta - rd.eta) <= 1e-10 * abs(rd.eta)
    assert rel(rs.sigma, rd.sigma) <= 1e-10


@pytest.mark.parametrize("nu", [0.0, 0.5, math.inf])
def test_exact_contacts_on_the_sparse_system_equal_dense(nu):
    n, c, gamma = 25, 0.6, 0.3
    zeta = 1e-3
    pos, box = sheared_config(n, c, gamma)
    pos = with_contacts(pos, box, gamma, zeta, 6)
    dense = sv.System(pos, box, gamma, far_field="none")
    fast = sps.LubricationSystem(pos, box, gamma)
    cands = ct.candidates_among(fast.pairs, zeta + 0.04)
    assert len(cands) >= 3
    sd = ct.solve_contacts(dense, cands, zeta, nu, "exact", dt=0.01)
    sf = ct.solve_contacts(fast, cands, zeta, nu, "exact", dt=0.01)
    assert sd.active > 0 and sf.active == sd.active
    assert rel(sf.lam, sd.lam) <= 1e-9
    assert rel(sf.force, sd.force) <= 1e-9


def test_close_pair_own_images_and_no_pairs():
    # a pair at gap 1e-6 (lubrication-stiff), and a 3-sphere cell smaller than the cut-off
    # (spheres pair with their own images, one pair through several images)
    pos = np.array([[1.0, 1.0], [3.000001, 1.0], [2.0, 3.4]])
    for box, cut in ((9.0, 4.0), (5.2, 6.0)):
        gamma = 0.2
        mat, pairs = sps.lubrication_sparse(pos, box, gamma, cut)
        dense, _ = sv.lubrication_matrix(pos, box, gamma, cut, _layout_blocks(3))
        assert np.any(pairs[0] == pairs[1]) == (box < 6.0)
        assert rel(mat.toarray(), dense) <= 1e-14
        d = sv.System(pos, box, gamma, far_field="none", lub_cutoff=cut)
        s = sps.LubricationSystem(pos, box, gamma, lub_cutoff=cut)
        f = np.arange(9.0) - 4.0
        assert rel(s.velocities(f), d.velocities(f)) <= 1e-9   # cond ~ 1/gap: rounding * 1e6
    with pytest.raises(InputError, match="far_field"):
        sps.LubricationSystem(pos, 9.0, 0.0, far_field="ewald")
    # no pair at all: the isolated-sphere resistance
    pos = np.array([[0.0, 0.0], [5.0, 5.0]])
    s = sps.LubricationSystem(pos, 10.0, 0.0)
    assert s.near.npairs == 0 and s.near.matrix.nnz == 0
    np.testing.assert_array_equal(s.v_shear, 0.0)
    f = np.ones(6)
    np.testing.assert_allclose(s.response(f), [1 / (6 * math.pi)] * 4 + [1 / (8 * math.pi)] * 2, rtol=1e-15)


def test_sparse_factor_solves_like_the_dense_solve_and_flags_what_is_not_spd():
    """SparseFactor (LDL^T with an AMD ordering): one and several right-hand sides against
    numpy's dense solve, the numba sweep's columns independent of their batch (bit for bit), an
    indefinite matrix flagged (spd False, still solved), a singular one refused."""
    import scipy.sparse as sp

    rng = np.random.default_rng(3)
    b = sp.random(60, 60, density=0.05, random_state=4)
    a = (b @ b.T + sp.eye(60)).tocsc()                   # sparse SPD, a fill-producing pattern
    f = sps.SparseFactor(a)
    dense = a.toarray()
    assert f.spd and f.nnz >= a.nnz // 2
    x1 = rng.standard_normal(60)
    xq = rng.standard_normal((60, 7))
    assert rel(f.solve(x1), np.linalg.solve(dense, x1)) < 1e-12
    assert rel(f.solve(xq), np.linalg.solve(dense, xq)) < 1e-12
    assert rel(f.solve(xq[:, :2]), np.linalg.solve(dense, xq[:, :2])) < 1e-12
    batch = f.solve_columns(xq)
    assert all(np.array_equal(f.solve_columns(xq[:, [k]])[:, 0], batch[:, k]) for k in range(7))
    assert f.solve(np.zeros((60, 0))).shape == (60, 0)
    ind = sps.SparseFactor(sp.csc_matrix(np.diag([2.0, -1.0, 3.0])))
    assert not ind.spd and np.allclose(ind.solve(np.ones(3)), [0.5, -1.0, 1.0 / 3.0])
    with pytest.raises(np.linalg.LinAlgError):
        sps.SparseFactor(sp.csc_matrix(np.diag([1.0, 0.0, 2.0])))
