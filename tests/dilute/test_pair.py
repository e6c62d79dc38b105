"""Pair density, trajectories and the critical roughness of the dilute monolayer."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from monostress.dilute import critical_gap, pair_functions
from monostress.dilute.pair import PairFunctions, PairSettings, offset_squared_direct
from monostress.hydro import two_sphere


@pytest.fixture(scope="module")
def pf():
    return pair_functions()


def test_interpolated_hydro_matches_direct(pf):
    u = np.linspace(math.log(1e-140), math.log(9e3), 997)
    ref = two_sphere(gap=np.exp(u), names=["A", "B", "K", "L", "M", "one_minus_A"])
    for name, val in ref.items():
        scale = np.maximum(np.abs(val), 1e-3)
        assert np.max(np.abs(pf.hydro(name, u) - val) / scale) < 2e-9, name


def test_pair_density_solves_2d_liouville(pf):
    """div(q V) = 0 in the plane, checked by central differences in (s, theta): this is the
    2D solution q = 1/((1 - A) phi^2) (phi^3 would fail by O(1))."""
    def flux(s, th):
        u = math.log(s - 2)
        q = pf.q(u)
        vs = 0.5 * s * pf.hydro("one_minus_A", u) * math.sin(2 * th)
        vt = 0.5 * s * ((1 - pf.hydro("B", u)) * math.cos(2 * th) - 1)
        return q * vs, q * vt

    for s in (2.001, 2.05, 2.5, 4.0, 10.0):
        for th in (0.3, 1.0, 2.2):
            h = 1e-5 * (s - 2)
            dr = ((s + h) * flux(s + h, th)[0] - (s - h) * flux(s - h, th)[0]) / (2 * h) / s
            ht = 1e-5
            dt = (flux(s, th + ht)[1] - flux(s, th - ht)[1]) / (2 * ht) / s
            scale = abs(flux(s, th)[0]) / (s - 2) + abs(flux(s, th)[1]) / s
            assert abs(dr + dt) < 1e-6 * scale, (s, th, dr + dt)


def test_invariant_constant_along_integrated_trajectories(pf):
    """Integrate sdot, thetadot (paper eq. 2.23) in time; C = s^2 sin^2/phi^2 - Psi stays put,
    and far upstream it is the squared offset."""
    for y0 in (0.05, 0.5, 2.0):
        x0 = -100.0
        s0 = math.hypot(x0, y0)

        def rhs(t, z):
            u, th = z
            s = 2 + math.exp(u)
            return [0.5 * s * pf.hydro("one_minus_A", u) * math.sin(2 * th) / math.exp(u),
                    0.5 * ((1 - pf.hydro("B", u)) * math.cos(2 * th) - 1)]

        sol = solve_ivp(rhs, (0, 2 * s0 / y0), [math.log(s0 - 2), math.atan2(y0, x0)], rtol=1e-11,
                        atol=1e-13, method="DOP853", dense_output=True)
        cs = [pf.invariant(u, math.sin(th) ** 2) for u, th in sol.y.T]
        assert np.ptp(cs) < 2e-7 * y0 ** 2 + 1e-10
        # far upstream C -> y^2; at s0 = 100, C - y^2 = -Psi - 2 y^2 ln(phi) ~ -(16/9 + 10 y^2/3)/s0^3
        assert abs(cs[0] - y0 ** 2) < (2.0 + 4.0 * y0 ** 2) / s0 ** 3


def test_critical_roughness_two_routes(pf):
    """Route 1: s^2 = phi^2 Psi (invariant). Route 2: the trajectory ODE integrated outward from
    closest approach, C = lim s^2 sin^2 theta = 0 (uses A and B only)."""
    crit = critical_gap()
    u = math.log(crit)
    c_here = offset_squared_direct(pf, u)
    slope = (offset_squared_direct(pf, u + 1e-3) - offset_squared_direct(pf, u - 1e-3)) / 2e-3
    assert abs(c_here / slope) < 1e-7  # root of route 2 within 1e-7 in ln(s_min - 2)
    # a regression pin of the value both routes give (not the paper's 2.1e-4: docs/dilute.md 4)
    assert crit == pytest.approx(4.4099e-5, rel=1e-4)


def test_critical_roughness_sensitivity():
    """Perturbing 1 - A near contact (gaps << 0.01) by +/-2 % moves s_min - 2 by -11/+12 %;
    B by +/-2 % moves it by only 0.1 %: the critical roughness is a property of 1 - A."""
    base = critical_gap()

    def run(which, d):
        def pert(xi, h):
            w = 1 / (1 + (xi / 0.01) ** 2)
            h[which] = h[which] * (1 + d * w)
            return h
        return math.exp(PairFunctions(PairSettings(), perturb=pert).u_min_limiting()) / base

    assert run("one_minus_A", 0.02) == pytest.approx(0.895, abs=0.01)
    assert run("one_minus_A", -0.02) == pytest.approx(1.117, abs=0.01)
    assert abs(run("B", 0.02) - 1) < 0.005


def test_far_field_limits(pf):
    u = math.log(5e3)
    assert abs(pf.lnphi(u)) < 1e-10 and abs(pf.psi(u)) < 1e-10
    assert pf.q(u) == pytest.approx(1.0, abs=1e-10)
    # near contact q ~ xi^(-0.85) (docs/physics.md 8.2): local exponent in [-0.9, -0.8] at 1e-10..1e-6
    for xi in (1e-10, 1e-6):
        d = (math.log(pf.q(math.log(xi * 1.01))) - math.log(pf.q(math.log(xi)))) / math.log(1.01)
        assert -0.9 < d < -0.8
