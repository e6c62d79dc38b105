"""The random start (cell.random_configuration): the square-lattice start and the disordered one
(uniform random centres with the overlaps relaxed away), docs/sd.md section 1."""

from __future__ import annotations

import numpy as np
import pytest

from monostress.errors import InputError
from monostress.sd import cell, spec
from monostress.sd.structure import bond_order


def test_the_compiled_relaxation_step_is_the_numpy_one():
    rng = np.random.default_rng(3)
    L = cell.box_side(60, 0.6)
    a = rng.uniform(0.0, L, (60, 2))
    a[1] = a[0]                             # a coincident pair: pushed apart along x
    b = a.copy()
    for _ in range(5):
        na = cell._overlap_step(a, L, 2.05, 2.07, 0.1)
        nb = cell.overlap_relaxation_python(b, L, 2.05, 2.07, 0.1)
        assert na == nb > 0
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_one_relaxation_step_pushes_an_overlapping_pair_apart_along_its_line_of_centres():
    L = 20.0
    pos = np.array([[5.0, 5.0], [6.5, 5.0], [15.0, 15.0]])
    moved = pos.copy()
    assert cell.overlap_relaxation_python(moved, L, 2.0, 2.1, 0.1) == 1
    # each centre moves by step x (push - r) = 0.1 x 0.6 away from the other; the third stays
    np.testing.assert_allclose(moved, [[4.94, 5.0], [6.56, 5.0], [15.0, 15.0]], atol=1e-14)
    across = np.array([[0.5, 3.0], [L - 0.5, 3.0]])       # a pair touching through the boundary
    assert cell.overlap_relaxation_python(across, L, 2.0, 2.1, 0.1) == 1
    np.testing.assert_allclose(across, [[0.61, 3.0], [L - 0.61, 3.0]], atol=1e-12)


@pytest.mark.parametrize("n,c", [(25, 0.74), (90, 0.6), (196, 0.78)])
def test_the_disordered_start_is_reproducible_and_keeps_its_gaps(n, c):
    a = cell.random_configuration(n, c, seed=5, start="disordered")
    b = cell.random_configuration(n, c, seed=5, start="disordered")
    assert np.array_equal(a.pos, b.pos)
    assert a.L == pytest.approx(cell.box_side(n, c))
    assert cell.min_gap(a.pos, a.L, 0.0) >= 0.05
    assert np.all((a.pos >= 0.0) & (a.pos < a.L))
    assert not np.array_equal(a.pos, cell.random_configuration(n, c, seed=6, start="disordered").pos)


def test_the_disordered_start_has_no_square_order_where_the_lattice_start_keeps_it():
    """At c = 0.74 the hard-disc Monte Carlo keeps the lattice start square (global psi4 near 1:
    results/beyond/README.md section 5); the disordered start has neither square nor
    hexagonal long-range order."""
    n, c = 196, 0.74
    lattice = cell.random_configuration(n, c, 1)
    free = cell.random_configuration(n, c, 1, start="disordered")
    assert bond_order(lattice.pos, lattice.L, 0.0, 4)["global"] > 0.9
    assert bond_order(free.pos, free.L, 0.0, 4)["global"] < 0.15
    assert bond_order(free.pos, free.L, 0.0, 6)["global"] < 0.5


def test_the_disordered_start_needs_no_square_lattice():
    params = {"c": 0.74, "zeta": 1e-3, "nu": 0.0, "n": 401, "strain": 20.0, "seed": 1}
    lattice = spec.SETTINGS.as_dict(spec.SETTINGS.validate({"discard": 10.0, "block": 2.5}))
    assert [k for k, _ in spec.validate(params, lattice)] == ["c"]
    assert list(spec.validate(params, {**lattice, "start": "disordered"})) == []
    conf = cell.random_configuration(401, 0.74, 1, start="disordered")
    assert cell.min_gap(conf.pos, conf.L, 0.0) >= 0.05


def test_the_disordered_start_refuses_a_cell_its_inflated_spheres_would_jam():
    settings = spec.SETTINGS.as_dict(spec.SETTINGS.validate({"discard": 10.0, "block": 2.5, "start": "disordered"}))
    ok = {"c": 0.78, "zeta": 1e-3, "nu": 0.0, "n": 100, "strain": 20.0, "seed": 1}       # covers 0.8195
    assert list(spec.validate(ok, settings)) == []
    dense = {**ok, "c": 0.7, "zeta": 0.1}         # gaps >= 0.2: the inflated spheres cover 0.847
    problems = dict(spec.validate(dense, settings))
    assert "disordered start" in problems["c"] and "0.847" in problems["c"]
    with pytest.raises(InputError, match="start must be one of"):
        cell.random_configuration(25, 0.4, 1, start="hexagonal")


def test_the_relaxation_gives_up_with_a_clear_error(monkeypatch):
    monkeypatch.setattr(cell, "MAX_RELAX_STEPS", 3)
    with pytest.raises(InputError, match="after 3 relaxation steps"):
        cell.random_configuration(100, 0.78, 1, start="disordered")
