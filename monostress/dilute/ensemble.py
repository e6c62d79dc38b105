"""Independent check of the dilute stress: an ensemble of pair trajectories through contact.

Incoming pairs are sampled in the upstream flux (offset y_inf = sqrt(C), flux density dC/2 per
unit number density, stratified random sampling), integrated in time with the raw velocity
laws (off contact: paper eq. 2.23; in contact: :func:`.contact.contact_state`) from far
upstream through contact and out along the sheet, and the stresslet is time-integrated while
s < R. Steady state turns time integrals into the pair-density integral: P dA = flux x dt. The
region s > R is added analytically: the bulk (:func:`.stress.bulk` from s = R) and the part of
the sheet beyond R (:func:`.stress.sheet`), both small for R >= 10.

Nothing here uses the trajectory invariant, the 2D conservation law on the contact circle or
the sheet density of :mod:`.stress`: agreement tests those derivations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .contact import ContactScalars, contact_state
from .pair import PairFunctions
from .stress import PREF, S_ISO, bulk, sheet


@dataclass(frozen=True)
class EnsembleResult:
    k: float
    n1: float
    n2: float
    k_err: float
    n1_err: float
    n2_err: float
    trajectories: int
    contacts: int


def _hydro_s(pf, u, theta):
    n1, n2 = math.cos(theta), math.sin(theta)
    K, L, M = pf.hydro("K", u), pf.hydro("L", u), pf.hydro("M", u)
    return np.array([S_ISO * 0.5 * (K + L + 2 * M * n1 * n1 * n2 * n2),
                     S_ISO * M * (n1 * n1 - n2 * n2) * n1 * n2,
                     S_ISO * n1 * n2 * (L + M * n2 * n2)])


def trajectory_integral(pf: PairFunctions, cs: ContactScalars, c: float, nu: float, r_in: float,
                        s_start: float = 200.0, rtol: float = 1e-9,
                        arm: float | None = None) -> tuple[np.ndarray, bool]:
    """int (S - S_iso) dt over the part of the trajectory with upstream offset sqrt(c) that lies
    in s < r_in (three components: 12, 11-22, 22-33), and whether it touched. ``arm``: the
    contact's lever arm (:func:`.contact.contact_state`)."""
    u_c = math.log(cs.s - 2.0)
    u_r = math.log(r_in - 2.0)
    y = math.sqrt(c)
    x = -math.sqrt(s_start ** 2 - c)
    u0, th0 = math.log(s_start - 2.0), math.atan2(y, x)

    def rhs(t, z, acc):
        u, th = z[0], z[1]
        xi = math.exp(u)
        s = 2.0 + xi
        dudt = 0.5 * s * pf.hydro("one_minus_A", u) * math.sin(2 * th) / xi
        dth = 0.5 * ((1.0 - pf.hydro("B", u)) * math.cos(2 * th) - 1.0)
        out = [dudt, dth, 0.0, 0.0, 0.0]
        if acc:
            out[2:] = _hydro_s(pf, u, th)
        return out

    def ev_r(t, z, acc):
        return z[0] - u_r
    ev_r.terminal = True

    def ev_contact(t, z, acc):
        return z[0] - u_c
    ev_contact.terminal = True
    ev_contact.direction = -1

    def ev_passed(t, z, acc):  # closest approach (theta = pi/2) reached outside s = R
        return z[1] - 0.5 * math.pi
    ev_passed.terminal = True

    total = np.zeros(3)
    big = 1e12
    # 1. inbound to s = R (no accumulation)
    ev_r.direction = -1
    sol = solve_ivp(rhs, (0, big), [u0, th0, 0, 0, 0], args=(False,), events=[ev_r, ev_passed], rtol=rtol,
                    atol=1e-12, method="DOP853")
    if sol.t_events[0].size == 0:  # passes outside s = R
        return total, False
    z = sol.y_events[0][0].copy()
    z[2:] = 0.0
    # 2. inside s < R: until contact or exit through s = R
    ev_r.direction = 1
    sol = solve_ivp(rhs, (0, big), z, args=(True,), events=[ev_contact, ev_r], rtol=rtol, atol=1e-12,
                    method="DOP853")
    touched = sol.t_events[0].size > 0
    if not touched:
        return sol.y[2:, -1], False
    z = sol.y_events[0][0]
    total += z[2:]
    theta_hit = z[1]  # in (pi/2, pi): the upper-half approach

    # 3. along the contact circle from theta_hit down to pi/2
    def rhs_c(t, zc):
        st = contact_state(cs, zc[0], nu, arm)
        return [float(st.thetadot), float(st.s12), float(st.s11_22), float(st.s22_33)]

    def ev_half(t, zc):
        return zc[0] - 0.5 * math.pi
    ev_half.terminal = True
    sol = solve_ivp(rhs_c, (0, big), [theta_hit, 0, 0, 0], events=[ev_half], rtol=rtol, atol=1e-12,
                    method="DOP853")
    total += sol.y_events[0][0][1:]
    # 4. leave at (s_c, pi/2) along the sheet until s = R
    z = np.array([u_c, 0.5 * math.pi - 1e-12, 0.0, 0.0, 0.0])
    sol = solve_ivp(rhs, (0, big), z, args=(True,), events=[ev_r], rtol=rtol, atol=1e-12, method="DOP853")
    total += sol.y[2:, -1]
    return total, True


def stratified_variance(vals: np.ndarray) -> np.ndarray:
    """Variance of the mean of n stratified samples (one uniform point in each of n equal strata,
    in order), per column of ``vals`` (n,) or (n, q): sum (y_{i+1} - 2 y_i + y_{i-1})^2 /
    (6 n (n - 2)). Each second difference has expectation zero for a linear trend and variance
    sigma_{i-1}^2 + 4 sigma_i^2 + sigma_{i+1}^2, about 6 sigma^2 (docs/dilute.md section 7); the
    first differences' estimate counts the trend as variance (7 times too large for a linear one)."""
    vals = np.asarray(vals, dtype=float)
    n = vals.shape[0]
    if n < 3:
        raise ValueError(f"stratified_variance needs at least 3 strata, got {n}")
    d2 = vals[2:] - 2.0 * vals[1:-1] + vals[:-2]
    return (d2 ** 2).sum(axis=0) / (6.0 * n * (n - 2))


def ensemble(pf: PairFunctions, zeta: float, nu: float, n_contact: int = 200, n_open: int = 200,
             r_in: float = 30.0, seed: int = 0, rtol: float = 1e-9, arm: float | None = None) -> EnsembleResult:
    """k, N1/c^2, N2/c^2 from sampled trajectories (s < r_in) plus the analytic bulk beyond r_in.

    Stratified sampling: C = C_c v (contact trajectories) and C = C_c + (r_in^2 - C_c) v^3 (open
    ones; v^3), one uniform point per stratum of v; the error from the second differences of
    neighbouring strata, var = sum (y_{i+1} - 2 y_i + y_{i-1})^2 / (6 n (n - 2)), which a linear
    trend across the strata does not bias (derivation and check in docs/dilute.md section 7).
    At least 3 trajectories per population."""
    rng = np.random.default_rng(seed)
    cs = ContactScalars.at(zeta)
    c_c = pf.c_contact(math.log(zeta))
    c_max = r_in ** 2
    est = np.zeros(3)
    var = np.zeros(3)
    contacts = 0
    for n, lo, span, power in ((n_contact, 0.0, c_c, 1), (n_open, c_c, c_max - c_c, 3)):
        v = (np.arange(n) + rng.random(n)) / n
        vals = []
        for vi in v:
            c = lo + span * vi ** power
            dcdv = span * power * vi ** (power - 1)
            integral, touched = trajectory_integral(pf, cs, c, nu, r_in, rtol=rtol, arm=arm)
            contacts += touched
            vals.append(0.5 * dcdv * integral)  # flux density dC/2
        vals = np.array(vals)
        est += vals.mean(axis=0)
        var += stratified_variance(vals)
    total = 2.0 * PREF * est  # x2: the lower half-plane
    err = 2.0 * PREF * np.sqrt(var)
    # beyond r_in: the analytic bulk of the same populated regions, and the sheet's far part
    u_r = math.log(r_in - 2.0)
    total = total + np.array(bulk(pf, u_r, c_c, 1e-10)) + np.array(sheet(pf, math.log(zeta), c_c, 1e-10, u_r))
    return EnsembleResult(total[0], total[1], total[2], err[0], err[1], err[2], n_contact + n_open, contacts)

