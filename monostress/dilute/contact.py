"""Contact of two rough spheres in the shear plane: forces, motion and stresslets, any friction.

Derived from the two-sphere mobility problem (docs/dilute.md section 3), not from the paper's
beta constants (eqs 2.24-2.33), which serve as a check. Two spheres touch at s_c = 2 + zeta
through an asperity; the contact point is midway between the centres (lever arm
l = s_c/2, as in the paper's eq. 2.13), sphere 2 receives the contact force
F = F_n n + F_t e_theta, sphere 1 receives -F, and both receive the same torque -l n x F.
Contact forces are pure "mode 1" (odd under inversion through the midpoint), so with the
mode-1 mobilities (docs/hydro.md 3.1-3.2):

* normal: V_n = V_n^b + F_n/(3 pi X^A_-); the contact keeps V_n = 0 while it compresses,
  F_n = -3 pi X^A_- V_n^b >= 0, i.e. on the approaching half of the circle;
* tangential: with m = [[y^a_-/(6pi), -y^b_-/(4pi)], [-y^b_-/(4pi), y^c_+/(8pi)]] the slip of the
  contact point is slip = slip_0 + 2 D F_t, slip_0 = V_t^b - 2 l omega^b,
  D = m00 + 2 l m01 + l^2 m11 > 0, where omega^b = -1/2 + (beta/2) cos 2theta is the free
  rotation. Rolling needs F_t = -slip_0/(2D); Coulomb friction allows |F_t| <= nu F_n, so each
  point of the circle rolls if that suffices and otherwise slips with F_t = -nu F_n sgn(slip_0).
* the stresslet of each sphere gains S^C = -F_n [x^g_- (nn - I/3) + l nn]
  - F_t [y^g_- + l y^h_+ + l/2] (n e_theta + e_theta n): the mobility response plus the
  particle's own contact-force dipole (the isotropic part drops out of every stress difference).

``contact_state(..., arm=)`` replaces l by ``arm`` where it is the lever arm of the torque and of
the slip (in D, slip_0, the tangential velocity and the l y^h_+ term), not in the dipoles l nn and
l/2, which stay the geometric half-distance: ``arm = 1`` is the SD's contact point on the surface
(docs/dilute.md section 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..hydro import two_sphere


@dataclass(frozen=True)
class ContactScalars:
    """Two-sphere functions at the contact separation s_c = 2 + zeta (mode-1 combinations)."""

    s: float
    A: float
    B: float
    K: float
    L: float
    M: float
    one_minus_A: float
    beta: float
    XA_m: float  # X^A_11 - X^A_12
    m00: float
    m01: float
    m11: float
    xg_m: float
    yg_m: float
    yh_p: float

    @classmethod
    def at(cls, zeta: float) -> ContactScalars:
        v = two_sphere(gap=np.array([zeta]), exact=True)
        g = {k: float(x[0]) for k, x in v.items()}
        return cls(
            s=2.0 + zeta, A=g["A"], B=g["B"], K=g["K"], L=g["L"], M=g["M"], one_minus_A=g["one_minus_A"],
            beta=g["beta"], XA_m=g["XA11"] - g["XA12"],
            m00=(g["ya11"] - g["ya12"]) / (6 * math.pi), m01=-(g["yb11"] - g["yb12"]) / (4 * math.pi),
            m11=(g["yc11"] + g["yc12"]) / (8 * math.pi),
            xg_m=g["xg11"] - g["xg12"], yg_m=g["yg11"] - g["yg12"], yh_p=g["yh11"] + g["yh12"],
        )


@dataclass(frozen=True)
class ContactState:
    """Everything at one angle of the contact circle (arrays over theta)."""

    theta: np.ndarray
    f_n: np.ndarray  # normal force on sphere 2 along n (>= 0 while in contact)
    f_t: np.ndarray  # tangential force on sphere 2 along e_theta
    rolling: np.ndarray  # bool: the contact point does not slip
    thetadot: np.ndarray  # angular velocity of the pair along the circle (< 0)
    s12: np.ndarray  # stresslet components of ONE sphere (hydrodynamic + contact), minus isotropic
    s11_22: np.ndarray
    s22_33: np.ndarray
    s12_contact: np.ndarray  # the contact part alone (S^C)
    s11_22_contact: np.ndarray
    s22_33_contact: np.ndarray


def contact_state(cs: ContactScalars, theta, nu: float, arm: float | None = None) -> ContactState:
    """The contact at the angles ``theta`` with friction ``nu`` (module docstring). ``arm``: the
    lever arm of the tangential force and of the contact point's slip, s_c/2 by default (the
    contact point midway, the paper's eq. 2.13); the SD contact (docs/sd.md section 4, the
    paper's section 3 bracket) puts it at the radius, ``arm = 1``: a model difference of order
    zeta that the SD-dilute pair test measures (docs/sd.md section 7). The force dipoles keep the
    geometric half-distance s_c/2 either way."""
    th = np.asarray(theta, dtype=float)
    s, ell = cs.s, 0.5 * cs.s
    arm = ell if arm is None else float(arm)
    s2, c2 = np.sin(2 * th), np.cos(2 * th)
    vn_b = 0.5 * s * cs.one_minus_A * s2
    vt_b = 0.5 * s * ((1.0 - cs.B) * c2 - 1.0)
    omega_b = -0.5 + 0.5 * cs.beta * c2
    f_n = np.maximum(-3.0 * math.pi * cs.XA_m * vn_b, 0.0)
    d = cs.m00 + 2.0 * arm * cs.m01 + arm * arm * cs.m11
    slip0 = vt_b - 2.0 * arm * omega_b
    f_roll = -slip0 / (2.0 * d)
    if math.isinf(nu):
        f_t, rolling = f_roll, np.ones_like(th, dtype=bool)
    else:
        cap = nu * f_n
        rolling = np.abs(f_roll) <= cap
        f_t = np.where(rolling, f_roll, -cap * np.sign(slip0))
    vt = vt_b + 2.0 * f_t * (cs.m00 + arm * cs.m01)
    thetadot = vt / s
    # tensors: T_n = nn (traceless part irrelevant), T_t = n e_theta + e_theta n
    n1, n2 = np.cos(th), np.sin(th)
    tn = (n1 * n2, n1 ** 2 - n2 ** 2, n2 ** 2)  # (12, 11-22, 22-33) of nn
    tt = (c2, -2.0 * s2, s2)  # of n e_theta + e_theta n
    cn = -f_n * (cs.xg_m + ell)  # coefficient of nn (the -I/3 of x^g drops out of differences)
    ct = -f_t * (cs.yg_m + arm * cs.yh_p + 0.5 * ell)
    sc = [cn * a + ct * b for a, b in zip(tn, tt)]
    # hydrodynamic stresslet of the free pair at s_c, minus the isolated sphere (docs/physics.md 8.6)
    pre = 20.0 * math.pi / 3.0
    h12 = pre * 0.5 * (cs.K + cs.L + 2.0 * cs.M * n1 ** 2 * n2 ** 2)
    h11_22 = pre * cs.M * (n1 ** 2 - n2 ** 2) * n1 * n2
    h22_33 = pre * n1 * n2 * (cs.L + cs.M * n2 ** 2)
    return ContactState(th, f_n, f_t, rolling, thetadot, h12 + sc[0], h11_22 + sc[1], h22_33 + sc[2],
                        sc[0], sc[1], sc[2])
