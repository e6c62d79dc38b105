"""The O(c^2) stress of a dilute monolayer of rough spheres: bulk, contact circle, sheet.

Sigma^p = n_V int (S - S_iso) P d^2r (paper eq. 2.18) with n_V = c/(2 pi) and the far-field
number density n = c/pi, so every contribution to Sigma^p/c^2 is (1/(2 pi^2)) times an
integral of the dimensional stresslet against the pair density over n. Regions (paper fig. 1;
docs/physics.md section 8.9, docs/dilute.md section 5), upper half-plane, doubled for y < 0 by
the point symmetry r -> -r:

* bulk, P = n q on open trajectories: upstream (x < 0) where C > 0, downstream where
  C > C_c (the sheet's C); the closed orbits (C < 0) and the wake are empty. At each s the
  populated angles are theta* < theta < pi - theta*_0 with sin^2 theta* = phi^2 (C + Psi)/s^2, so
  the angular integrals are done in closed form and one quadrature in u = ln(s - 2) remains;
* contact circle: line density lambda(theta) with d(lambda thetadot)/dtheta = inflow, the
  2D conservation law (not the paper's 3D eqs 2.34-2.35): lambda |thetadot| = n s_c^2
  (sin^2 theta - sin^2 theta_0)/(2 phi_c^2) on pi/2 < theta < theta_0 (C = 0 meets the circle at
  theta_0); the total, n C_c/2, is the upstream flux between C = 0 and C_c;
* sheet: the flux n C_c/2 leaves contact at theta = pi/2 along the trajectory C_c; its stress is
  that flux times the time integral of the stresslet along it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad

from .contact import ContactScalars, contact_state
from .pair import PairFunctions

PREF = 1.0 / (2.0 * math.pi ** 2)  # Sigma^p / c^2 = PREF * int (S - S_iso) (P/n) dA
S_ISO = 20.0 * math.pi / 3.0


def _hydro_components(pf: PairFunctions, u, theta):
    n1, n2 = np.cos(theta), np.sin(theta)
    K, L, M = pf.hydro("K", u), pf.hydro("L", u), pf.hydro("M", u)
    s12 = S_ISO * 0.5 * (K + L + 2.0 * M * n1 ** 2 * n2 ** 2)
    s11_22 = S_ISO * M * (n1 ** 2 - n2 ** 2) * n1 * n2
    s22_33 = S_ISO * n1 * n2 * (L + M * n2 ** 2)
    return s12, s11_22, s22_33


def _angular(theta_star):
    """Closed-form integrals over theta in (theta*, pi/2) of 1, cos^2 sin^2, (c^2 - s^2) c s,
    c s and c s^3 (the downstream quadrant; the upstream one follows by theta -> pi - theta)."""
    t = theta_star
    i1 = 0.5 * math.pi - t
    icc = (0.5 * math.pi - t) / 8.0 + math.sin(4.0 * t) / 32.0
    i4 = (math.cos(4.0 * t) - 1.0) / 16.0  # int (cos^2 - sin^2) cos sin = int sin(4 th)/4
    ics = (1.0 - math.sin(t) ** 2) / 2.0
    ics3 = (1.0 - math.sin(t) ** 4) / 4.0
    return i1, icc, i4, ics, ics3


@dataclass(frozen=True)
class Contributions:
    """Each region's contribution to (eta - 1 - 5c/3)/c^2, N1/c^2, N2/c^2 (mu = gammadot = 1)."""

    bulk: tuple[float, float, float]
    contact_hydro: tuple[float, float, float]
    contact_force: tuple[float, float, float]
    sheet: tuple[float, float, float]

    @property
    def total(self) -> tuple[float, float, float]:
        parts = (self.bulk, self.contact_hydro, self.contact_force, self.sheet)
        return tuple(sum(p[i] for p in parts) for i in range(3))


def bulk(pf: PairFunctions, u_c: float, c_c: float, quad_rtol: float) -> tuple[float, float, float]:
    s_max = pf.settings.s_max

    def theta_star(u, c):
        w = pf.w_of(u, c)
        return 0.5 * math.pi if w >= 1.0 else math.asin(math.sqrt(max(w, 0.0)))

    def integrand(u, comp):
        xi = math.exp(u)
        s = 2.0 + xi
        K, L, M = pf.hydro("K", u), pf.hydro("L", u), pf.hydro("M", u)
        weight = S_ISO * pf.q(u) * s * xi  # dA = s ds dtheta, ds = xi du
        dn = _angular(theta_star(u, c_c))  # downstream, above the sheet
        up = _angular(theta_star(u, 0.0))  # upstream, open trajectories
        if comp == 0:
            return weight * (0.5 * (K + L) * (dn[0] + up[0]) + M * (dn[1] + up[1]))
        if comp == 1:
            return weight * M * (dn[2] - up[2])
        return weight * (L * (dn[3] - up[3]) + M * (dn[4] - up[4]))

    out = []
    for comp in range(3):
        val, _ = quad(integrand, u_c, pf.u_hi, args=(comp,), epsrel=quad_rtol, epsabs=0.0, limit=400)
        out.append(val)
    # beyond s_max: J~ = (5/8) s^-3 (docs/physics.md section 7.3), q = 1, full angles (pi/2 per
    # quadrant): int (10/3) J~ s ds
    out[0] += S_ISO * math.pi * 0.5 * (5.0 / 8.0) / s_max
    return tuple(2.0 * PREF * v for v in out)  # x2: lower half-plane


def contact(pf: PairFunctions, cs: ContactScalars, u_c: float, nu: float, quad_rtol: float,
            arm: float | None = None):
    phi2 = math.exp(2.0 * pf.lnphi(u_c))
    w0 = pf.w_of(u_c, 0.0)  # sin^2 theta_0, where C = 0 meets the circle
    theta0 = math.pi - math.asin(math.sqrt(w0))
    sc = cs.s

    def lam(theta):
        st = contact_state(cs, theta, nu, arm)
        flux = sc ** 2 * (math.sin(theta) ** 2 - w0) / (2.0 * phi2)
        return flux / abs(float(st.thetadot)), st

    def integrand(theta, which):
        lm, st = lam(theta)
        vals = {
            "h12": float(st.s12 - st.s12_contact), "h11": float(st.s11_22 - st.s11_22_contact),
            "h22": float(st.s22_33 - st.s22_33_contact), "c12": float(st.s12_contact),
            "c11": float(st.s11_22_contact), "c22": float(st.s22_33_contact),
        }
        return lm * vals[which]

    pts = None
    if not math.isinf(nu) and nu > 0:  # kinks where the contact switches between rolling and slipping
        grid = np.linspace(0.5 * math.pi, theta0, 2001)
        roll = contact_state(cs, grid, nu, arm).rolling
        switch = np.flatnonzero(np.diff(roll.astype(int)))
        pts = list(0.5 * (grid[switch] + grid[switch + 1])) or None
    res = {}
    for which in ("h12", "h11", "h22", "c12", "c11", "c22"):
        val, _ = quad(integrand, 0.5 * math.pi, theta0, args=(which,), epsrel=quad_rtol, epsabs=0.0,
                      limit=400, points=pts)
        res[which] = 2.0 * PREF * val
    return (res["h12"], res["h11"], res["h22"]), (res["c12"], res["c11"], res["c22"])


def sheet(pf: PairFunctions, u_c: float, c_c: float, quad_rtol: float, u_from: float | None = None):
    """Flux C_c/2 times int (S - S_iso) dt along the sheet, parametrised by theta in (0, pi/2):
    dt = dtheta/|thetadot|, s(theta) from the invariant (paper eq. 2.38). ``u_from`` restricts
    the integral to the part of the sheet beyond s = 2 + exp(u_from)."""
    flux = 0.5 * c_c
    theta_lo = math.sqrt(max(c_c, 1e-300)) / pf.settings.s_max  # s = s_max there; tail negligible
    theta_hi = 0.5 * math.pi
    if u_from is not None:
        theta_hi = math.asin(math.sqrt(min(1.0, pf.w_of(u_from, c_c))))

    def integrand(theta, comp):
        w = math.sin(theta) ** 2
        u = u_c if w >= 1.0 else pf.s_on_trajectory(c_c, w)
        td = 0.5 * ((1.0 - pf.hydro("B", u)) * math.cos(2 * theta) - 1.0)
        comps = _hydro_components(pf, u, theta)
        return comps[comp] / abs(td)

    out = []
    for comp in range(3):
        val, _ = quad(integrand, theta_lo, theta_hi, args=(comp,), epsrel=quad_rtol, epsabs=0.0,
                      limit=400)
        out.append(2.0 * PREF * flux * val)
    return tuple(out)


def contributions(pf: PairFunctions, zeta: float, nu: float, quad_rtol: float = 1e-9,
                  arm: float | None = None) -> Contributions:
    """The O(c^2) stress of (zeta, nu) by region; ``arm``: the contact's lever arm
    (:func:`.contact.contact_state`; None: s_c/2)."""
    u_c = math.log(zeta)
    c_c = pf.c_contact(u_c)
    cs = ContactScalars.at(zeta)
    b = bulk(pf, u_c, c_c, quad_rtol)
    ch, cf = contact(pf, cs, u_c, nu, quad_rtol, arm)
    sh = sheet(pf, u_c, c_c, quad_rtol)
    return Contributions(b, ch, cf, sh)


def smooth_coefficient(pf: PairFunctions, quad_rtol: float = 1e-10) -> float:
    """(10/3) int_2^inf J~ q s ds, J~ = K + L + M/4, C = 1 on closed orbits (paper eq. 2.11 with
    our prefactor). The integrand behaves like xi^0.15 in u = ln xi near contact (docs/physics.md
    section 8.2)."""
    def f(u):
        xi = math.exp(u)
        jt = pf.hydro("K", u) + pf.hydro("L", u) + 0.25 * pf.hydro("M", u)
        return jt * pf.q(u) * (2.0 + xi) * xi

    val, _ = quad(f, pf.u_lo, pf.u_hi, epsrel=quad_rtol, epsabs=0.0, limit=1000)
    return (10.0 / 3.0) * (val + (5.0 / 8.0) / pf.settings.s_max)   # tail: docs/physics.md section 7.3
