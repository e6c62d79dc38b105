"""Matrix-free far-field operator (monostress.sd.farfield_fast) against the dense matrix.

What is independent of what
---------------------------
* The dense reference is ``farfield.grand_mobility`` (its own Ewald sum: xi = 2 sqrt(pi)/L,
  direct wave-vector sums, no grid); the matrix-free route shares with it only the screened
  real-space derivatives and the map W (``_ewald_kernels._add_screened``,
  ``block_from_derivs``) and the constants. Its reciprocal part (closed-form 2D Fourier
  kernel, Gaussian windows, FFT on the skew grid) and its pair search (skew cell list) are new.
* The closed-form Fourier kernel is checked against W applied to the transformed derivatives.
* The cell list is checked against a brute-force image enumeration.

Figures measured when the tests were written: docs/sd_scale.md section 5.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse.linalg import eigsh

from monostress.errors import InputError
from monostress.sd import _pme_kernels as pk
from monostress.sd import farfield as ff
from monostress.sd import farfield_fast as fff
from monostress.sd.cell import min_gap, random_configuration
from monostress.sd.lattice import images

TOL = 1e-8
BOUND = 1e-6  # the acceptance level at ewald_tol = 1e-8


def rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def check_case(n, c, gamma, seed, layout="blocks", k0="spheres"):
    """Relative 2-norm errors of the matrix-free product vs the dense one, default xi and
    xi x 0.5, x 2 (and their spread), for a seeded random x."""
    cfg = random_configuration(n, c, seed=seed)
    dense = ff.grand_mobility(cfg.pos, cfg.L, gamma, tol=TOL, layout=layout, k0=k0)
    x = np.random.default_rng(seed + 1000).normal(size=6 * n)
    y0 = dense @ x
    xi0 = fff.default_xi(n, cfg.L)
    ys = [fff.MobilityOperator(cfg.pos, cfg.L, gamma, tol=TOL, xi=f * xi0, layout=layout, k0=k0).apply(x)
          for f in (1.0, 0.5, 2.0)]
    err = max(rel(y, y0) for y in ys)
    spread = max(rel(ys[1], ys[0]), rel(ys[2], ys[0]))
    return err, spread


# --------------------------------------------------------------------------------------------
# the Fourier kernel
# --------------------------------------------------------------------------------------------
def test_fourier_kernel_closed_forms_equal_w():
    """D R(k) D* (the closed forms of kernel_entries) == W v(k), v_j = (i k)^alpha h (Phi1 or
    Phi2 transform), at random k and random h1, h2: every in-plane block, both triangles."""
    w = ff.block_map()
    rng = np.random.default_rng(3)
    dmat = np.diag([1j, 1j, 1, 1, 1, 1])
    iu = np.triu_indices(6)
    for _ in range(20):
        kx, ky = rng.normal(size=2) * 2
        h1, h2 = rng.normal(size=2)
        v = np.zeros(27, complex)
        for o in range(5):
            for j in range(o + 1):
                mono = (1j) ** o * kx ** (o - j) * ky ** j
                v[ff._i1(o, j)] = mono * h1
                if o >= 2:
                    v[ff._i2(o, j)] = mono * h2
        hw = (w @ v).reshape(6, 6)
        ent = np.empty(pk.NTAB)
        pk.kernel_entries(kx, ky, h1, h2, ent)
        r = np.zeros((6, 6))
        r[iu] = ent
        r = r + np.triu(r, 1).T
        assert np.abs(dmat @ r @ dmat.conj() - hw).max() <= 1e-14 * np.abs(hw).max()


# --------------------------------------------------------------------------------------------
# the real-space pair search
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n,c,gamma", [(3, 0.3, 0.37), (25, 0.4, -0.5), (40, 0.6, 0.3)])
def test_cell_list_finds_every_image_once(n, c, gamma):
    """The skew cell list finds exactly the (a <= b, image) pairs inside rc (self images
    counted once per +-n), against a brute-force image enumeration."""
    cfg = random_configuration(n, c, seed=7)
    st = fff.fast_setup(cfg.L, gamma, TOL, None, n)
    op = fff.MobilityOperator(cfg.pos, cfg.L, gamma, setup=st)
    g = st.gamma
    img = images(cfg.L, g, int(math.ceil(st.rc / cfg.L)) + 3)
    count = 0
    for a in range(n):
        for b in range(a, n):
            rho = cfg.pos[a] - cfg.pos[b] - img
            r = np.hypot(rho[:, 0], rho[:, 1])
            k = np.count_nonzero((r < st.rc) & (r > 0))
            count += k // 2 if a == b else k
    assert op.npairs == count
    assert count > 0
    # a short capacity still counts them all (the operator then calls again)
    u = fff.skew_coordinates(cfg.pos, cfg.L, g)
    start, order = pk.cell_sort(u, st.ncell)
    small = (np.empty(1, dtype=np.int64), np.empty(1, dtype=np.int64), np.empty((1, pk.NSTORED)))
    assert pk.real_pairs(u, cfg.L, g, st.xi, st.rc, st.ncell, start, order, ff._block_coefficients(),
                         *small) == count


# --------------------------------------------------------------------------------------------
# operator equality with the dense matrix, xi independence
# --------------------------------------------------------------------------------------------
DEFAULT_CASES = [(25, 0.4, 0.0, 1), (25, 0.6, 0.3, 2), (100, 0.4, -0.5, 3), (100, 0.6, 0.3, 4)]


@pytest.mark.parametrize("n,c,gamma,seed", DEFAULT_CASES)
def test_matches_dense(n, c, gamma, seed):
    err, spread = check_case(n, c, gamma, seed)
    assert err <= BOUND
    assert spread <= BOUND


@pytest.mark.parametrize("layout,k0", [("particles", "spheres"), ("blocks", "points")])
def test_layouts_and_k0(layout, k0):
    err, spread = check_case(25, 0.5, -0.5, 5, layout=layout, k0=k0)
    assert err <= BOUND and spread <= BOUND


@pytest.mark.slow
@pytest.mark.parametrize("n", [25, 100])
@pytest.mark.parametrize("c", [0.4, 0.6])
@pytest.mark.parametrize("gamma", [0.0, 0.3, -0.5])
def test_matches_dense_20_configurations(n, c, gamma):
    worst = [check_case(n, c, gamma, seed) for seed in range(100, 120)]
    assert max(e for e, _ in worst) <= BOUND
    assert max(s for _, s in worst) <= BOUND


def test_tolerance_controls_the_error():
    """Max-norm error relative to max|x|/(6 pi), against the dense matrix at tol = 1e-13,
    stays below tol for tol = 1e-4 ... 1e-12 (default xi and xi x 0.5, x 2)."""
    n, gamma = 49, 0.21
    cfg = random_configuration(n, 0.5, seed=11)
    ref = ff.grand_mobility(cfg.pos, cfg.L, gamma, tol=1e-13)
    x = np.random.default_rng(0).normal(size=6 * n)
    y0 = ref @ x
    xi0 = fff.default_xi(n, cfg.L)
    for tol in (1e-4, 1e-6, 1e-8, 1e-10, 1e-12):
        for f in (1.0, 0.5, 2.0):
            y = fff.MobilityOperator(cfg.pos, cfg.L, gamma, tol=tol, xi=f * xi0).apply(x)
            assert np.abs(y - y0).max() * 6 * math.pi / np.abs(x).max() <= tol


def test_tiny_cell_many_images():
    """One and two spheres in a cell much smaller than rc (one cell in the cell list)."""
    for pos, box in ((np.array([[0.3, 0.2]]), 3.0), (np.array([[0.0, 0.0], [1.3, 2.2]]), 4.4)):
        for gamma in (0.0, 0.45):
            dense = ff.grand_mobility(pos, box, gamma, tol=TOL)
            x = np.random.default_rng(1).normal(size=dense.shape[0])
            op = fff.MobilityOperator(pos, box, gamma, tol=TOL)
            assert op.setup.rc > 2 * box
            assert rel(op.apply(x), dense @ x) <= BOUND


# --------------------------------------------------------------------------------------------
# structure: symmetry, positive definiteness, Lees-Edwards, invariance
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("gamma", [0.0, 0.3])
def test_symmetric_and_positive_definite(gamma):
    """x.My = y.Mx, and the lowest eigenvalue (Lanczos on the LinearOperator) positive and equal
    to the dense one. The configuration must not overlap under the sheared lattice (random
    configurations are made at gamma = 0; the first seed whose gaps stay positive is taken)."""
    n = 25
    cfg = next(cf for cf in (random_configuration(n, 0.5, seed=s) for s in range(21, 60))
               if min_gap(cf.pos, cf.L, gamma) > 0.02)
    op = fff.MobilityOperator(cfg.pos, cfg.L, gamma, tol=TOL)
    rng = np.random.default_rng(2)
    for _ in range(3):
        x, y = rng.normal(size=(2, 6 * n))
        a, b = x @ op.apply(y), y @ op.apply(x)
        assert abs(a - b) <= 1e-10 * math.sqrt((x @ x) * (y @ y))
    lo = eigsh(op.as_linear_operator(), k=1, which="SA", tol=1e-10)[0][0]
    lo_dense = np.linalg.eigvalsh(ff.grand_mobility(cfg.pos, cfg.L, gamma, tol=TOL))[0]
    assert lo > 0
    assert abs(lo - lo_dense) <= 1e-7


def test_lees_edwards_and_shifts():
    """gamma and gamma + 1, and positions moved by lattice vectors or unwrapped, give the same
    products (to rounding and the tolerance of the window positions)."""
    n = 25
    cfg = random_configuration(n, 0.4, seed=31)
    gamma = 0.3
    x = np.random.default_rng(3).normal(size=6 * n)
    y0 = fff.MobilityOperator(cfg.pos, cfg.L, gamma, tol=TOL).apply(x)
    y1 = fff.MobilityOperator(cfg.pos, cfg.L, gamma + 1.0, tol=TOL).apply(x)
    assert rel(y1, y0) <= 1e-9
    rng = np.random.default_rng(4)
    m = rng.integers(-3, 4, size=(n, 2))
    moved = cfg.pos + np.stack([(m[:, 0] + gamma * m[:, 1]) * cfg.L, m[:, 1] * cfg.L], axis=1)
    y2 = fff.MobilityOperator(moved, cfg.L, gamma, tol=TOL).apply(x)
    assert rel(y2, y0) <= 1e-9
    shift = np.array([0.37, -1.9])
    y3 = fff.MobilityOperator(cfg.pos + shift, cfg.L, gamma, tol=TOL).apply(x)
    assert rel(y3, y0) <= 1e-7


def test_setup_independent_of_cell_size():
    """xi and rc depend on the density, not on L; the window and the grid spacing nearly so (the
    cost model sees the rounding of m to a fast FFT length)."""
    s1 = fff.fast_setup(math.sqrt(25 * math.pi / 0.4), 0.1, TOL, None, 25)
    s2 = fff.fast_setup(math.sqrt(1600 * math.pi / 0.4), 0.1, TOL, None, 1600)
    assert s1.xi == s2.xi and s1.rc == s2.rc
    assert abs(s1.support - s2.support) <= 2
    assert s1.rc < 15
    assert abs(s1.box / s1.m - s2.box / s2.m) <= 0.2 * s2.box / s2.m


def test_linear_operator_and_errors():
    n = 4
    pos = np.array([[0.0, 0.0], [3.0, 0.5], [0.5, 3.1], [3.3, 3.6]])
    op = fff.MobilityOperator(pos, 7.0, 0.1)
    lin = op.as_linear_operator()
    assert lin.shape == op.shape == (24, 24)
    x = np.arange(24.0)
    assert np.array_equal(lin @ x, op.apply(x))
    assert np.allclose(op @ np.stack([x, 2 * x], axis=1), np.stack([op.apply(x), 2 * op.apply(x)], axis=1))
    with pytest.raises(InputError):
        op.apply(np.zeros(23))
    with pytest.raises(InputError):
        fff.MobilityOperator(np.array([[0.0, 0.0], [7.0, 0.0]]), 7.0, 0.0)
    with pytest.raises(InputError):
        fff.MobilityOperator(pos, 7.0, 0.0, tol=2.0)
    with pytest.raises(InputError):
        fff.MobilityOperator(pos, 7.0, 0.0, layout="bad")
    assert n == op.n


_BLOCKS = """
import sys
import numpy as np
from monostress.sd import _pme_kernels as pk
if sys.argv[2] == "callee-first":
    pk.screened_derivs(1.3, 0.7, 0.4, np.zeros(27))
from monostress.sd.cell import random_configuration
if sys.argv[2] == "dense-first":      # _ewald_kernels.block_from_derivs compiled (and cached) first
    from monostress.sd.farfield import grand_mobility
    small = random_configuration(9, 0.4, seed=1, gap=0.02, sweeps=10)
    grand_mobility(small.pos, small.L, 0.3, tol=1e-4)
from monostress.sd.farfield_fast import MobilityOperator
cfg = random_configuration(60, 0.6, seed=3, gap=0.02, sweeps=10)
op = MobilityOperator(cfg.pos, cfg.L, 0.3, 1e-4)
np.save(sys.argv[1], op._blocks)
"""


def test_the_real_space_blocks_do_not_depend_on_numba_compile_or_cache_state(tmp_path):
    """Same inputs, same bits, whatever numba did before: the first process compiles the kernels
    into an empty cache, the later ones load them, calling the callee first or not, or with a
    cache a dense-path call filled first. (Before screened_derivs was inlined, a process loading
    real_pairs from the cache gave blocks 1 ulp away from a fresh compile; before this module
    took its own inlined block_from_derivs, so did one whose cache a small run had filled.)"""
    import os
    import subprocess
    import sys

    script = tmp_path / "blocks.py"
    script.write_text(_BLOCKS)
    outs = []
    # two cache histories: filled by the far-field operator itself, or first by a dense-path call
    # that compiles _ewald_kernels.block_from_derivs on its own (as a small run before a large one)
    for cache, orders in (("a", ["caller-first", "caller-first", "callee-first"]),
                          ("b", ["dense-first", "caller-first"])):
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / cache), "OMP_NUM_THREADS": "1",
               "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
        for order in orders:
            out = tmp_path / f"b{len(outs)}.npy"
            subprocess.run([sys.executable, str(script), str(out), order], check=True, env=env, cwd=tmp_path)
            outs.append(np.load(out))
    assert list((tmp_path / "a").rglob("*.nbi"))             # the caches are where NUMBA_CACHE_DIR says
    assert all(np.array_equal(outs[0], o) for o in outs[1:])
