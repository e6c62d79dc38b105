"""Numerical stability at the extremes of every parameter (issue 6; docs/tradeoffs.md section 5).

Roughness just above the critical value the dilute theory computes (3 % above it) and at 0.1;
friction nu in {0, 1e-3, 10, inf}; area fractions 0.01 to 0.6 and the refusals above; surface
gaps down to 1e-12 in the two-sphere functions; a 1000-strain run (slow). Every case ends in a
finite result within its stated accuracy or in a clear error: no NaN, no unbounded overlap.
The full SD product (2 zeta x 4 nu x 2 c, N = 25) is behind the ``slow`` marker.
"""

import itertools
import math
import warnings

import numpy as np
import pytest

from monostress import dilute
from monostress.errors import InputError
from monostress.fidelity import preset
from monostress.hydro import two_sphere
from monostress.hydro.functions import ALL_OUTPUTS
from monostress.sd import simulate as sim
from monostress.sd.spec import advise

NUS = (0.0, 1e-3, 10.0, math.inf)


def _advise(c, nu, dt=0.01, contact="exact"):
    return advise({"c": c, "nu": nu}, {"dt": dt, "contact": contact})
NEAR_CRIT = "near-critical"   # 3 % above the critical roughness; computed when a test needs it, not at collection


def crit() -> float:
    return dilute.critical_gap()   # cached by the dilute package


def zeta_of(zeta) -> float:
    return 1.03 * crit() if zeta == NEAR_CRIT else zeta


# --------------------------------------------------------------------------------------------
# Two-sphere functions at tiny gaps

def test_every_function_is_finite_and_table_matches_direct_at_tiny_gaps():
    gaps = np.array([1e-8, 1e-10, 1e-12])
    fast = two_sphere(gap=gaps)
    exact = two_sphere(gap=gaps, exact=True)
    for name in ALL_OUTPUTS:
        assert np.all(np.isfinite(fast[name])), name
        np.testing.assert_allclose(fast[name], exact[name], rtol=1e-9, atol=1e-12, err_msg=name)
    # the squeeze resistance keeps its 1/(4 xi) pole down there (leading term to 1e-6)
    np.testing.assert_allclose(fast["XA11"] * 4 * gaps, 1.0, rtol=1e-6)


# --------------------------------------------------------------------------------------------
# Dilute theory

def test_critical_gap_is_where_the_default_grid_says():
    assert 4.3e-5 < crit() < 4.5e-5


@pytest.mark.parametrize("zeta", [NEAR_CRIT, 0.1], ids=["near-critical", "0.1"])
def test_dilute_finite_and_monotone_in_friction(zeta):
    """k rises with nu (contact friction adds dissipation) and is continuous at both ends:
    nu = 1e-3 is within 1e-3 of nu = 0 and nu = 10 within 3e-3 of rolling (measured 2e-4 and
    2.7e-3 at zeta = 0.1)."""
    zeta = zeta_of(zeta)
    out = [dilute.compute(zeta, nu) for nu in NUS]
    for r in out:
        for q in ("k", "n1", "n2"):
            assert math.isfinite(r[q]), (zeta, q)
        assert 2.4 < r["k"] < 2.8
    ks = [r["k"] for r in out]
    assert all(b >= a - 1e-9 for a, b in itertools.pairwise(ks)), ks
    assert abs(ks[1] - ks[0]) < 1e-3 and abs(ks[3] - ks[2]) < 3e-3
    if zeta == 0.1:     # a regression pin: the table of docs/dilute.md section 6 (the trajectory
        # ensemble of section 7 is the independent route to it, within 1.2 sigma)
        assert ks[0] == pytest.approx(2.45992, abs=1e-5) and ks[-1] == pytest.approx(2.58734, abs=1e-5)


def test_dilute_n1_vanishes_as_zeta_approaches_the_critical_gap():
    """Just above the critical roughness the contacting trajectories barely separate from the
    closed-orbit boundary, so the contact contribution, and N1 with it, goes to zero."""
    n1 = [abs(dilute.compute(z, 0.0)["n1"]) for z in (zeta_of(NEAR_CRIT), 1.2 * crit(), 1e-3)]
    assert n1[0] < 1e-4 and n1[0] < n1[1] < n1[2]


def test_dilute_refuses_at_and_below_the_critical_gap():
    for zeta in (crit(), 0.97 * crit()):
        with pytest.raises(InputError, match="critical roughness"):
            dilute.compute(zeta, 0.0)


# --------------------------------------------------------------------------------------------
# Stokesian Dynamics

def _check_run(out):
    s = out.summary
    for q in ("eta", "n1", "n2"):
        assert np.all(np.isfinite(out.steps[q])), q
        assert math.isfinite(s[q])
    assert s["min_gap"] > 0.0
    # overlap is bounded: what push-back corrects never exceeds a few per cent of zeta
    assert s["max_overlap_depth"] < 0.05, s["max_overlap_depth"]
    return s


SCENES = [  # (c, zeta, nu): the corners exercised on every CI run; the full product is slow
    (0.01, 0.1, 0.0),
    (0.6, NEAR_CRIT, 10.0),
    (0.6, 0.1, 1e-3),
    (0.3, NEAR_CRIT, math.inf),
]


@pytest.mark.parametrize("c,zeta,nu", SCENES)
def test_sd_corners_stay_finite_and_bounded(c, zeta, nu):
    out = sim.simulate(c, zeta_of(zeta), nu, n=9, strain=0.6, seed=2, discard=0.0, block=0.2, **preset("sd", "fast"))
    _check_run(out)


@pytest.mark.slow
@pytest.mark.parametrize("c", [0.01, 0.6])
@pytest.mark.parametrize("nu", NUS)
@pytest.mark.parametrize("zeta", [NEAR_CRIT, 0.1], ids=["near-critical", "0.1"])
def test_sd_full_product_paper_cell(c, zeta, nu):
    """N = 25, 2 strain units, `paper` settings. Rolling at c = 0.6 is outside the model's range
    (a ModelWarning); it must either finish within bounds or stop with a SimulationError."""
    kwargs = {"n": 25, "strain": 2.0, "seed": 1, "discard": 0.5, "block": 0.5}
    jams = math.isinf(nu) and c > sim.ROLLING_JAM_C
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", sim.ModelWarning)
        try:
            out = sim.simulate(c, zeta_of(zeta), nu, **kwargs)
        except sim.SimulationError as exc:
            assert jams and "strain" in str(exc), exc
            out = None
    assert [("jam" in str(w.message)) for w in caught if w.category is sim.ModelWarning] == ([True] if jams else [])
    if out is not None:
        _check_run(out)


def test_rolling_above_the_jamming_fraction_warns_and_pi_over_4_is_refused():
    assert [k for k, _ in _advise(0.5, math.inf)] == ["nu"]
    assert _advise(0.4, math.inf) == [] and _advise(0.6, 10.0) == []
    assert [k for k, _ in _advise(0.65, 0.0)] == ["c"]
    assert [k for k, _ in _advise(0.7, 0.5)] == ["contact", "c"] and [k for k, _ in _advise(0.7, 0.0)] == ["c"]
    assert [k for k, _ in _advise(0.74, 10.0, contact="lagged")] == ["c"]
    # a large time step with friction in a dense cell: biased unless contacts are lagged (docs/tradeoffs.md 6)
    assert [k for k, _ in _advise(0.6, 10.0, 0.04)] == ["dt"]
    assert [k for k, _ in _advise(0.5, 10.0, 0.02, "exact")] == ["dt"]
    assert _advise(0.6, 10.0, 0.04, "lagged") == []                # the fast preset's contacts
    assert _advise(0.6, 10.0, 0.01) == [] and _advise(0.6, 0.0, 0.04) == []
    assert _advise(0.4, 10.0, 0.04) == []
    with pytest.warns(sim.ModelWarning, match="jam"):
        sim.simulate(0.45, 0.01, math.inf, n=4, strain=0.02, discard=0.0, block=0.01)
    with pytest.raises(InputError, match=r"pi/4"):
        sim.simulate(math.pi / 4, 0.01, 0.0, n=25, strain=0.1)
    # below pi/4 but too dense for the lattice start of 25 spheres: a clear refusal too
    with pytest.raises(InputError, match="lattice gaps"), pytest.warns(sim.ModelWarning, match="above the paper"):
        sim.simulate(0.77, 0.01, 0.0, n=25, strain=0.1)


@pytest.mark.slow
def test_thousand_strain_run_is_stationary_and_bounded():
    """1000 strain units (N = 9, c = 0.4, zeta = 1e-2, nu = 10, the `fast` preset: 25 000 steps):
    no drift of the overlap depth or of the stress; the first and second halves' block means agree
    within four combined standard errors."""
    out = sim.simulate(0.4, 1e-2, 10.0, n=9, strain=1000.0, seed=1, discard=20.0, block=49.0,
                       **preset("sd", "fast"))
    s = _check_run(out)
    b = out.blocks
    half = len(b) // 2
    for q in ("eta", "n1"):
        first, second = b[q].iloc[:half].to_numpy(), b[q].iloc[half:].to_numpy()
        se = math.hypot(first.std(ddof=1) / math.sqrt(len(first)), second.std(ddof=1) / math.sqrt(len(second)))
        assert abs(first.mean() - second.mean()) < 4 * se, (q, first.mean(), second.mean(), se)
    assert s["nblocks"] == 20


def test_a_solver_tol_that_loosens_the_contact_tolerance_beyond_a_tenth_of_zeta_warns():
    """On the iterative path the contact tolerance is 10 solver_tol (contact._splitting); the
    fast preset's 1e-4 makes it zeta = 1e-3 itself (docs/tradeoffs.md section 7a)."""
    base = {"dt": 0.04, "contact": "lagged", "far_field": "ewald", "solver": "auto", "solver_tol": 1e-4}
    params = {"c": 0.6, "nu": 10.0, "zeta": 1e-3, "n": 1024}
    assert [k for k, _ in advise(params, base)] == ["solver_tol"]
    msg = dict(advise(params, base))["solver_tol"]
    assert "0.001" in msg and "solver_tol <= 1e-05" in msg
    assert advise(params, {**base, "solver_tol": 1e-5}) == []                     # contact tolerance zeta/10
    assert advise({**params, "zeta": 1e-2}, base) == []                           # 1e-3 = zeta/10
    assert advise({**params, "n": 100}, base) == []                               # auto: the dense path
    assert [k for k, _ in advise({**params, "n": 100}, {**base, "solver": "iterative"})] == ["solver_tol"]
    assert advise(params, {**base, "far_field": "none"}) == []                    # exact sparse solve
    assert advise({**params, "nu": 0.0}, {**base, "contact": "paper"}) == []       # no complementarity solve
