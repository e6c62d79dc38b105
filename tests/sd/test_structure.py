"""Bond-orientational order (monostress.sd.structure) on hand-made lattices."""

from __future__ import annotations

import math

import numpy as np

from monostress.sd.structure import bond_order


def _square(m, d, angle=0.0):
    xy = np.array([(a, b) for a in range(m) for b in range(m)], dtype=float) * d
    c, s = math.cos(angle), math.sin(angle)
    return xy @ np.array([[c, s], [-s, c]]), m * d


def test_a_square_lattice_has_full_fourfold_and_no_sixfold_order():
    pos, box = _square(10, 2.05)
    o4, o6 = bond_order(pos, box, 0.0, 4), bond_order(pos, box, 0.0, 6)
    assert o4["neighbours"] == 4.0
    assert abs(o4["local"] - 1.0) < 1e-12 and abs(o4["global"] - 1.0) < 1e-12
    assert o6["local"] < 1e-12                       # exp(6i k pi/2) sums to 0 over the 4 bonds


def test_a_hexagonal_patch_has_sixfold_order_in_any_orientation():
    d = 2.05
    for angle in (0.0, 0.3):
        c, s = math.cos(angle), math.sin(angle)
        rot = np.array([[c, s], [-s, c]])
        pts = np.array([(a * d + b * d / 2, b * d * math.sqrt(3) / 2) for a in range(-3, 4) for b in range(-3, 4)
                        if abs(a + b) <= 3]) @ rot
        o6 = bond_order(pts + 100.0, 400.0, 0.0, 6)      # a patch of 37 in a large cell
        inner = o6["local"]
        assert abs(inner - 1.0) < 1e-12 and abs(o6["global"] - 1.0) < 1e-12   # every bond at k x 60 degrees
        assert bond_order(pts + 100.0, 400.0, 0.0, 4)["global"] < 0.5


def test_no_long_range_order_in_a_random_gas():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0.0, 200.0, size=(2000, 2))
    o6 = bond_order(pos, 200.0, 0.0, 6, cutoff=4.0)
    assert o6["global"] < 0.05 and 0.2 < o6["local"] < 0.9


def test_local_order_per_sphere_averages_to_bond_order_and_its_phase_is_the_lattice_orientation():
    from monostress.sd.structure import local_bond_order
    angle = 0.2            # a rotated lattice does not fit the square cell: a patch in a large one
    pos, _ = _square(8, 2.05, angle)
    pos = pos + 100.0
    psi, nb = local_bond_order(pos, 400.0, 0.0, 4)
    inner = nb == 4
    assert inner.sum() == 36                                        # the 6 x 6 interior of the 8 x 8 patch
    np.testing.assert_allclose(np.abs(psi[inner]), 1.0, atol=1e-12)
    # _square rotates the lattice by +angle: bonds at angle + k pi/2, so arg psi_4 = 4 angle
    np.testing.assert_allclose(np.angle(psi[inner] * np.exp(-4j * angle)), 0.0, atol=1e-12)
    o = bond_order(pos, 400.0, 0.0, 4)
    assert o["local"] == np.abs(psi).mean() and o["global"] == abs(psi.mean()) and o["neighbours"] == nb.mean()
    alone, k = local_bond_order(np.array([[1.0, 1.0], [20.0, 20.0]]), 40.0, 0.0, 6)
    assert np.all(alone == 0.0) and np.all(k == 0.0)              # no neighbours: no order
