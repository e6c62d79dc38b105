"""O(c^2) stress: conservation on the contact circle, the independent trajectory ensemble,
smooth-sphere limits, convergence with tolerances, friction and extremes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from monostress.dilute import compute, critical_gap, pair_functions, smooth_coefficient
from monostress.dilute.ensemble import ensemble
from monostress.errors import InputError


@pytest.fixture(scope="module")
def pf():
    return pair_functions()


@pytest.mark.parametrize("zeta", [1e-4, 1e-2, 0.1])
def test_contact_inflow_equals_upstream_flux(pf, zeta):
    """Total inflow onto the circle, int n q |V_n| s_c dtheta over pi/2 < theta < theta_0, equals
    the upstream flux between C = 0 and C_c, n C_c / 2 (2D conservation; n = 1)."""
    u = math.log(zeta)
    sc = 2 + zeta
    w0 = pf.w_of(u, 0.0)
    th0 = math.pi - math.asin(math.sqrt(w0))
    dens = lambda th: pf.q(u) * 0.5 * sc * pf.hydro("one_minus_A", u) * abs(math.sin(2 * th)) * sc  # noqa: E731
    inflow, _ = quad(dens, 0.5 * math.pi, th0, epsrel=1e-12)
    assert inflow == pytest.approx(0.5 * pf.c_contact(u), rel=1e-9)


def _check_ensemble(pf, zeta, nu, n, sigmas=3.0):
    e = ensemble(pf, zeta, nu, n_contact=n, n_open=n, r_in=10.0, seed=1)
    r = compute(zeta, nu)
    for q in ("k", "n1", "n2"):
        err = getattr(e, f"{q}_err")
        assert abs(getattr(e, q) - r[q]) < sigmas * err, (q, getattr(e, q), r[q], err)
    return e, r


@pytest.mark.parametrize("nu", [0.0, math.inf])
def test_ensemble_agrees_with_semi_analytic(pf, nu):
    """Fast version: zeta = 1e-2, 60 + 60 trajectories; |ensemble - semi-analytic| < 3 sigma."""
    e, _ = _check_ensemble(pf, 1e-2, nu, 60)
    assert e.contacts == 60 and e.n1_err < 0.003


@pytest.mark.slow
@pytest.mark.parametrize("zeta", [1e-3, 1e-2, 1e-1])
@pytest.mark.parametrize("nu", [0.0, math.inf])
def test_ensemble_agrees_with_semi_analytic_full(pf, zeta, nu):
    _check_ensemble(pf, zeta, nu, 200)  # 400 trajectories, ~15 s per point


def test_smooth_sphere_coefficients(pf):
    """Smooth spheres, C = 1 on closed orbits: k = (10/3) int J~ q s ds = 3.669; the paper's
    printed prefactor 20/3 would give 7.34, its "approximately 7.4" (eq. 2.11). The 3D
    Batchelor-Green form with q = 1, 5/2 + (15/2) int J s^2 ds, gives 5.00 (docs/physics.md 9).
    3.6694 and 5.00 are this code's own evaluations (regression pins); the check against the
    paper is 2k = its printed 7.4."""
    k = smooth_coefficient()
    assert k == pytest.approx(3.6694, abs=2e-4)
    assert 2 * k == pytest.approx(7.4, abs=0.1)
    f = lambda u: (pf.hydro("K", u) + 2 / 3 * pf.hydro("L", u) + 2 / 15 * pf.hydro("M", u)) \
        * (2 + math.exp(u)) ** 2 * math.exp(u)  # noqa: E731
    three_d = 2.5 + 7.5 * quad(f, pf.u_lo, pf.u_hi, limit=1000, epsrel=1e-10)[0]
    assert three_d == pytest.approx(5.00, abs=0.005)


def test_convergence_with_tolerances():
    """Defaults against 100x tighter tolerances and a finer grid: |dk/k| < 1e-6 and
    |dn1/n1| < 1e-5 (goals 1e-4 and 1e-3); loosened 1000x the change stays < 1e-3."""
    tight = dict(quad_rtol=1e-12, ode_rtol=1e-13, grid_per_unit=200)
    loose = dict(quad_rtol=1e-6, ode_rtol=1e-8, grid_per_unit=30)
    for zeta, nu in ((1e-3, 0.0), (0.05, math.inf)):
        a, b, c = compute(zeta, nu), compute(zeta, nu, **tight), compute(zeta, nu, **loose)
        assert abs(a["k"] - b["k"]) < 1e-6 * abs(b["k"])
        assert abs(a["n1"] - b["n1"]) < 1e-5 * abs(b["n1"])
        assert abs(c["k"] - b["k"]) < 1e-3 * abs(b["k"])


def test_friction_interpolates_between_slipping_and_rolling():
    nus = [0.0, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, math.inf]
    ks = [compute(1e-2, nu)["k"] for nu in nus]
    assert all(b >= a - 1e-12 for a, b in zip(ks, ks[1:]))
    assert ks[-1] - ks[0] > 0.02  # rolling raises k (paper fig. 2: nu -> inf slightly above)


def test_extremes_are_finite_and_ordered():
    crit = critical_gap()
    near = compute(1.05 * crit, 0.0)
    assert all(math.isfinite(v) for v in near.values())
    assert near["n1"] < 0 and near["n2"] < 0
    big = compute(0.5, math.inf)
    assert all(math.isfinite(v) for v in big.values())
    # roughness lowers k; |N1| grows with zeta in the paper's range
    ks = [compute(z, 0.0)["k"] for z in (1e-3, 1e-2, 1e-1)]
    n1 = [compute(z, 0.0)["n1"] for z in (1e-3, 1e-2, 1e-1)]
    assert ks[0] > ks[1] > ks[2] and n1[0] > n1[1] > n1[2]


@pytest.mark.parametrize("zeta,nu,msg", [(1e-5, 0.0, "critical"), (0.0, 0.0, "0 < zeta < 1"),
                                         (1.0, 0.0, "0 < zeta < 1"), (1e-2, -1.0, "0 <= nu <= inf")])
def test_bad_points_raise(zeta, nu, msg):
    with pytest.raises(InputError, match=msg):
        compute(zeta, nu)


@pytest.mark.parametrize("f", [lambda v: 2.0 + 3.0 * v, lambda v: np.sin(4.0 * v) + v ** 3],
                         ids=["linear", "smooth"])
def test_the_stratified_error_is_unbiased_where_first_differences_are_7x_too_large(f):
    """One uniform point in each of n equal strata: over 4000 replicates the mean of
    stratified_variance equals the observed variance of the estimate to 5 %; the first
    differences' estimator (the ensemble's old one) is 7 (n - 1)/n times too large for a line."""
    from monostress.dilute.ensemble import stratified_variance

    n, reps = 40, 4000
    rng = np.random.default_rng(5)
    v = (np.arange(n)[None, :] + rng.random((reps, n))) / n
    y = f(v)
    observed = y.mean(axis=1).var(ddof=1)
    estimated = np.array([stratified_variance(row) for row in y])
    assert estimated.mean() == pytest.approx(observed, rel=0.05)
    first = (np.diff(y, axis=1) ** 2).sum(axis=1) / (2.0 * n * n)
    if f(0.5) == 3.5:                                # the line: the first differences' bias is exact
        assert first.mean() / observed == pytest.approx(7.0 * (n - 1) / n, rel=0.05)
    else:
        assert first.mean() > 3.0 * observed
    with pytest.raises(ValueError, match="at least 3"):
        stratified_variance(y[0, :2])


@pytest.mark.slow
def test_the_ensemble_error_matches_its_scatter_over_seeds(pf):
    """24 seeds of 60 + 60 trajectories (zeta = 1e-2, nu = 0; about 100 s): the mean reported
    error of k, n1, n2 is the standard deviation of the 24 estimates to within the sampling
    error of a standard deviation from 24 values (about 15 %; measured 1.04-1.08)."""
    runs = [ensemble(pf, 1e-2, 0.0, n_contact=60, n_open=60, r_in=10.0, seed=s) for s in range(24)]
    for q in ("k", "n1", "n2"):
        scatter = np.std([getattr(e, q) for e in runs], ddof=1)
        reported = np.mean([getattr(e, f"{q}_err") for e in runs])
        assert 0.7 < reported / scatter < 1.4, (q, reported, scatter)


def test_the_contact_arm_matters_only_with_friction_and_at_order_zeta():
    # contact_arm = "surface" (the SD's lever arm a) against "midway" (s_c/2, the default): no
    # tangential force at nu = 0, so the same numbers; with friction an O(zeta) change, measured
    # at zeta = 1e-2, nu = inf: k +6.3e-4, n1 +5.1e-3 relative (more negative; docs/sd.md section 7)
    for nu in (0.0, math.inf):
        mid, surf = compute(1e-2, nu), compute(1e-2, nu, contact_arm="surface")
        assert compute(1e-2, nu, contact_arm="midway") == mid
        if nu == 0.0:
            assert surf == mid
        else:
            assert 3e-4 < surf["k"] / mid["k"] - 1 < 1e-3
            assert 3e-3 < surf["n1"] / mid["n1"] - 1 < 8e-3
            assert surf["k_bulk"] == mid["k_bulk"] and surf["k_sheet"] == mid["k_sheet"]   # contact only
    with pytest.raises(InputError, match="contact_arm"):
        compute(1e-2, 1.0, contact_arm="centre")
