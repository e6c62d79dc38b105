"""Where the stress comes from (docs/sd.md): every SD run reports eta, N1, N2 split into the
force-free hydrodynamic stresslets, their response to the contact forces and the contact forces'
direct dipole. The parts sum to the totals, per step, per block and in the summary; the
force-free part is the stress of the same configuration solved without contact forces; without
contacts the contact parts vanish."""

from __future__ import annotations

import numpy as np
import pytest

from monostress.sd import simulate as sim
from monostress.sd.cell import random_configuration
from monostress.sd.contact import candidates, solve_contacts
from monostress.sd.solve import STRESS_PARTS, System, pair_force_terms, result
from monostress.sd.spec import PARTS

SOLVENT = {"eta": 1.0, "n1": 0.0, "n2": 0.0}


@pytest.fixture(scope="module")
def dense_run():
    # dense and frictional: contacts carry force at most steps
    return sim.simulate(0.55, 1e-2, 10.0, n=9, strain=0.6, seed=1, discard=0.0, block=0.2)


@pytest.mark.parametrize("q", ["eta", "n1", "n2"])
def test_parts_sum_to_the_totals_per_step_block_and_summary(dense_run, q):
    out = dense_run
    assert np.max(out.steps["contacts"]) > 0
    per_step = SOLVENT[q] + sum(out.steps[f"{q}_{p}"] for p in PARTS)
    np.testing.assert_allclose(per_step, out.steps[q], rtol=0, atol=1e-12 * np.abs(out.steps[q]).max())
    per_block = SOLVENT[q] + sum(out.blocks[f"{q}_{p}"] for p in PARTS)
    np.testing.assert_allclose(per_block, out.blocks[q], rtol=0, atol=1e-12 * np.abs(out.blocks[q]).max())
    s = out.summary
    assert SOLVENT[q] + sum(s[f"{q}_{p}"] for p in PARTS) == pytest.approx(s[q], rel=1e-12, abs=1e-14)
    assert all(np.isfinite(s[f"{q}_{p}_err"]) for p in PARTS)


def test_force_free_part_is_the_stress_without_contacts_and_vanishes_parts_without_them():
    conf = random_configuration(9, 0.5, 3, gap=0.02)
    zeta = 5e-2                                   # generous roughness: contacts at the start
    system = System(conf.pos, conf.L, 0.0)
    ct = candidates(conf.pos, conf.L, 0.0, zeta + 0.04)
    sol = solve_contacts(system, ct, zeta, 10.0, "exact", dt=0.01)
    assert sol.active > 0
    res = result(system, conf.pos, conf.L, sol.force, sol.dipole, parts=True)
    free = result(system, conf.pos, conf.L, np.zeros_like(sol.force))
    assert set(res.parts) == set(STRESS_PARTS)
    assert res.parts["hydro"][0] + 1.0 == pytest.approx(free.eta, rel=1e-12)
    assert res.parts["hydro"][1] == pytest.approx(free.n1, rel=1e-10, abs=1e-13)
    assert res.parts["contact_force"][0] != 0.0 and res.parts["contact_hydro"][0] != 0.0
    none = result(system, conf.pos, conf.L, np.zeros_like(sol.force), parts=True)
    assert none.parts["contact_hydro"] == (0.0, 0.0, 0.0) and none.parts["contact_force"] == (0.0, 0.0, 0.0)
    assert none.parts["solvent"] == (1.0, 0.0, 0.0)


def test_net_contact_stress_of_a_touching_pair_vanishes_linearly_with_its_gap():
    # An internal force of a rigid body carries no stress: the stresslets' response to a normal
    # pair force cancels its direct dipole as the pair becomes rigid (gap h -> 0; docs/sd.md
    # section 3). What is left is the two-sphere function 1 - A(h) (about 4.08 h near contact)
    # times the dipole: the paper's eq. 2.13 normal term -s(1 - A)F_n/2 over the dipole -s F_n/2;
    # the same ratio in eta, N1 and N2 (both parts are proportional to n n; the cell's images
    # leave about 0.5 %).
    from monostress.hydro import two_sphere

    box, theta = 20.0, 0.5
    n = np.array([np.cos(theta), np.sin(theta)])
    ratios = {}
    for h in (1e-2, 1e-3, 1e-4):
        pos = np.array([[5.0, 5.0], [5.0, 5.0] + (2.0 + h) * n])
        system = System(pos, box, 0.0)
        f, dipole = pair_force_terms(pos, box, 0.0, (np.array([0]), np.array([1]), -n[None, :]), torques=False)
        res = result(system, pos, box, f, dipole, parts=True)
        dip = np.array(res.parts["contact_force"])
        net = np.array(res.parts["contact_hydro"]) + dip
        assert np.all(np.abs(dip) > 1e-4)
        ratios[h] = net / dip
        np.testing.assert_allclose(ratios[h], ratios[h][0], rtol=1e-2)   # one ratio for eta, N1, N2
        one_minus_a = float(two_sphere(gap=np.array([h]), names=("one_minus_A",))["one_minus_A"][0])
        np.testing.assert_allclose(ratios[h], one_minus_a, rtol=1e-2)   # measured: eta to 1e-4
    # first order in h: the ratio falls tenfold per decade of the gap, to 2 % at the smallest
    assert ratios[1e-3][0] / ratios[1e-4][0] == pytest.approx(10.0, rel=0.02)
    assert ratios[1e-2][0] / ratios[1e-3][0] == pytest.approx(10.0, rel=0.1)
