"""The Stokesian Dynamics resistance solve of the sheared periodic monolayer (paper section 3).

N equal spheres (a = mu = 1) in the plane z = 0, square cell of side L with the Lees-Edwards
lattice b1 = (L, 0), b2 = (gamma L, L) (gamma = accumulated strain), simple shear
u_inf = gammadot y e_x (default gammadot = 1), so E_inf = (gammadot/2)(xy + yx) (components
(0, gammadot/sqrt2, 0) on e1, e2, e3) and Omega_inf = -(gammadot/2) e_z. Every sphere is
force- and torque-free apart from optional given (non-hydrodynamic) forces and torques.

Grand resistance (Durlofsky, Brady & Bossis 1987; Brady & Bossis 1988), in the sign
convention of :mod:`.farfield` ([F; T; S] exerted on the fluid = R [U - U_inf; Omega -
Omega_inf; -E_inf]):

    far_field="ewald":  R = inv(M_inf) + sum_pairs R_lub     (M_inf: farfield.grand_mobility)
    far_field="none":   R = R_self + sum_pairs R_lub          (R_self = diag(6pi, 6pi, 8pi, (20/3)pi x3))

with R_lub = R2B - R2B,inf (:func:`.nearfield.lubrication`) for every pair (images included)
closer than ``lub_cutoff``. Partition R by (velocity | strain) columns and (F, T | S) rows:

    R_FU v = F_ext + R_FE e        (force and torque balance: F on the fluid = applied force)
    S = R_SU v - R_SE e,           v = [U - U_inf; Omega - Omega_inf], e = E_inf components

and the hydrodynamic (Batchelor) stresslet is S^H = -S, +(20/3) pi E_inf for an isolated sphere.

The default ``method="schur"`` never forms inv(M_inf). With M (layout "blocks") partitioned
into the velocity rows/force columns (v, F) and the strain rows/stresslet columns (E, S),
R_inf,FU = Z^-1 for the Schur complement Z = M_vF - M_vS M_ES^-1 M_EF, and the force balance
multiplied by Z is (I + Z L_FU) v = Z (f - L_FE y) + M_vS M_ES^-1 y (y = -e, L = sum R_lub): one
Cholesky of M_ES, one triangular solve with 3N right-hand sides, two matrix products and one LU
(docs/sd_nearfield.md section 4). ``method="dense"`` forms R literally (a 6N x 6N inverse); it
is the slow twin the tests compare with.

Bulk stress (docs/physics.md section 2): Sigma = 2 E_inf + (c/(2 pi)) Sbar with Sbar the mean per
particle of S^H plus the force dipole of given pair forces, i.e.
Sigma_p = (1/V) [sum_alpha S^H_alpha + sum_pairs sym(r_ij f_ij)], V = 2 L^2 (the monolayer's
nominal volume, cell area x 2a), f_ij the force on i from j, r_ij = x_j - x_i. eta =
Sigma_12/gammadot, N1 = Sigma_11 - Sigma_22, N2 = Sigma_22 - Sigma_33.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import lapack

from ..errors import InputError
from .farfield import STRESSLET_BASIS, EwaldSetup, grand_mobility
from .lattice import minimum_image
from .nearfield import (
    DEFAULT_CUTOFF,
    SELF_RESISTANCE,
    _layout_blocks,
    _layout_particles,
    add_pair_blocks,
    find_pairs,
    lubrication,
)
from .spec import FAR_FIELDS  # declared with the settings

METHODS = ("schur", "dense")


@dataclass(frozen=True)
class SolveResult:
    """Result of :func:`solve` (a = mu = 1; shear rate ``shear_rate``).

    u, omega: absolute velocities (N, 2) and rotation rates (N,) at the given positions
    (u = u_inf(x) + du); du, domega: the disturbances U - U_inf, Omega - Omega_inf;
    stresslet: hydrodynamic (Batchelor) stresslet S^H of each sphere on e1, e2, e3 (N, 3),
    +(20/3) pi E_inf for an isolated sphere; stresslet_cartesian (N, 3, 3);
    sigma: bulk stress (3, 3); eta, n1, n2: Sigma_12/gammadot, Sigma_11 - Sigma_22,
    Sigma_22 - Sigma_33; c: area fraction N pi / L^2; npairs: lubricated pairs.
    """

    u: np.ndarray
    omega: np.ndarray
    du: np.ndarray
    domega: np.ndarray
    stresslet: np.ndarray
    stresslet_cartesian: np.ndarray
    sigma: np.ndarray
    eta: float
    n1: float
    n2: float
    c: float
    npairs: int
    pairs: tuple = field(repr=False, default=())
    parts: dict = field(repr=False, default=None)   # with parts=True: {part: (eta, n1, n2)}


def stresslet_to_cartesian(s) -> np.ndarray:
    """(..., 3) components on e1, e2, e3 -> (..., 3, 3) Cartesian (symmetric, traceless)."""
    return np.einsum("...p,pij->...ij", np.asarray(s, dtype=float), STRESSLET_BASIS)


def _check(positions, box):
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 2 or pos.shape[0] < 1:
        raise InputError(f"positions must have shape (N, 2) with N >= 1, got {pos.shape}")
    if not np.all(np.isfinite(pos)):
        raise InputError("positions must be finite")
    box = float(box)
    if not (np.isfinite(box) and box > 0):
        raise InputError(f"cell side L must be finite and > 0, got {box}")
    return np.ascontiguousarray(pos), box


def _per_particle(x, n, width, name):
    if x is None:
        return np.zeros((n, width))
    a = np.asarray(x, dtype=float).reshape(n, width) if np.size(x) == n * width else None
    if a is None or not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be finite with shape ({n}, {width})" if width > 1 else
                         f"{name} must be finite with shape ({n},)")
    return a


def lubrication_matrix(pos, box, gamma, cutoff, idx=None):
    """Sum of R_lub over all pairs closer than ``cutoff`` as a dense 6N x 6N matrix (particle
    layout unless ``idx`` is given) and the pair list (i, j, r)."""
    n = pos.shape[0]
    if idx is None:
        idx = _layout_particles(n)
    i, j, r = find_pairs(pos, box, gamma, cutoff)
    mat = np.zeros((6 * n, 6 * n))
    if len(i):
        blocks = lubrication(r, cutoff=np.inf)
        add_pair_blocks(mat, idx, i, j, blocks)
    return mat, (i, j, r)


class FarField:
    """The factorised far-field grand mobility M_inf of one configuration (Schur route,
    docs/sd_nearfield.md section 4): Z = M_vF - M_vS M_ES^-1 M_EF, M_vS and the factor of M_ES."""

    def __init__(self, pos, box, gamma, *, tol=1e-8, k0="spheres", setup=None):
        m = grand_mobility(pos, box, gamma, tol=tol, layout="blocks", setup=setup, k0=k0)
        k = 3 * pos.shape[0]
        m_vf, m_vs, m_es = m[:k, :k], m[:k, k:], m[k:, k:]
        ces = _Factor(m_es)
        if ces.chol:  # M_vS M_ES^-1 M_EF = W^T W with W = C^-1 M_EF, M_ES = C C^T
            w, info = lapack.dtrtrs(ces.f[0], m_vs.T, lower=1)   # = solve_triangular, without its checks
            if info:
                raise ValueError(f"LAPACK trtrs failed (info {info})")
            z = m_vf - w.T @ w
        else:
            z = m_vf - m_vs @ ces.solve(m_vs.T)
        self.z, self.m_vs, self.ces = z, m_vs, ces
        self._strain_terms = {}

    def strain_terms(self, y):
        """(M_ES^-1 y, M_vS M_ES^-1 y) for the strain column y, cached: a far field reused over
        several evaluations (``far_field_every``) solves them once."""
        key = y.tobytes()
        out = self._strain_terms.get(key)
        if out is None:
            w = self.ces.solve(y)
            out = self._strain_terms[key] = (w, self.m_vs @ w)
        return out


@functools.lru_cache(maxsize=64)
def _layout(n: int, shear_rate: float):
    """The "blocks" layout (n, 6) and the strain column y = -E_inf (3n) of n spheres, read-only."""
    idx = _layout_blocks(n)
    y = -np.tile([0.0, shear_rate / math.sqrt(2.0), 0.0], n)
    idx.flags.writeable = y.flags.writeable = False
    return idx, y


class System:
    """The SD resistance problem of one configuration, factorised once (module docstring).

    The force and torque balance is linear: the disturbance velocities v = [U - U_inf (2N, x/y
    per sphere); Omega - Omega_inf (N)] are ``v = v_shear + response(f)`` for a generalised
    force f = [F_x, F_y per sphere; T_z] (given, non-hydrodynamic; ``f`` may have columns).
    :meth:`stresslets` returns the far-field-sign stresslets S (3N) of a solution (S^H = -S).
    Contact laws (:mod:`.contact`) use :meth:`response` for their mobility matrices.
    ``far``: a :class:`FarField` to use instead of building one at these positions (the
    ``far_field_update = "step"`` approximation of :mod:`.simulate`); the built or given one is
    ``self.far`` (Schur route only).
    """

    def __init__(self, pos, box, gamma, *, far_field="ewald", lub_cutoff=DEFAULT_CUTOFF, tol=1e-8,
                 k0="spheres", shear_rate=1.0, setup=None, method="schur", far=None):
        if far_field not in FAR_FIELDS:
            raise InputError(f"far_field must be one of {FAR_FIELDS}, got {far_field!r}")
        if method not in METHODS:
            raise InputError(f"method must be one of {METHODS}, got {method!r}")
        n = pos.shape[0]
        self.n, self.far_field, self.method = n, far_field, method
        self.shear_rate = gd = float(shear_rate)
        idx, y = _layout(n, gd)  # farfield "blocks": velocity part [:3n], strain part [3n:]; y = -E_inf
        self.y = y
        k = self.k = 3 * n
        rlub, self.pairs = lubrication_matrix(pos, box, gamma, lub_cutoff, idx)
        self.L_FU, self.L_FE = rlub[:k, :k], rlub[:k, k:]
        self.L_SU, self.L_SE = rlub[k:, :k], rlub[k:, k:]
        if far_field == "none":
            rself = np.concatenate([np.full(2 * n, SELF_RESISTANCE[0]), np.full(n, SELF_RESISTANCE[2]),
                                    np.full(3 * n, SELF_RESISTANCE[3])])
            self._rs_self = rself[k:]
            self._fu = _SPD(self.L_FU + np.diag(rself[:k]))
            self._shear_force = -self.L_FE @ y
        else:
            if method == "dense":
                m = grand_mobility(pos, box, gamma, tol=tol, layout="blocks", setup=setup, k0=k0)
                r = np.linalg.inv(m)
                r = 0.5 * (r + r.T) + rlub
                self._r = r
                self._fu = _SPD(r[:k, :k])
                self._shear_force = -r[:k, k:] @ y
            else:
                if far is None:
                    far = FarField(pos, box, gamma, tol=tol, k0=k0, setup=setup)
                self.far = far
                z = far.z
                a = z @ self.L_FU
                a.flat[::k + 1] += 1.0
                self._z, self._m_vs, self._ces = z, far.m_vs, far.ces
                self._lu = _LU(a)
                self._shear_rhs = -z @ (self.L_FE @ y) + far.strain_terms(y)[1]
        self.v_shear = self._solve_v(None)

    def _solve_v(self, f):
        if self.far_field == "ewald" and self.method == "schur":
            return self._lu.solve(self._shear_rhs if f is None else self._z @ f)
        return self._fu.solve(self._shear_force if f is None else f)

    def response(self, f) -> np.ndarray:
        """The velocity response K f to a generalised force f (3N,) or (3N, m), K = R_FU^-1."""
        return self._solve_v(np.asarray(f, dtype=float))

    def velocities(self, f=None) -> np.ndarray:
        return self.v_shear if f is None else self.v_shear + self.response(f)

    def stresslets(self, v, f) -> np.ndarray:
        """Far-field-sign stresslets S (3N) of the solution v of the balance with force f."""
        y = self.y
        if self.far_field == "none":
            return self._rs_self * y + self.L_SU @ v + self.L_SE @ y
        if self.method == "dense":
            k = self.k
            return self._r[k:, :k] @ v + self._r[k:, k:] @ y
        f_inf = f - self.L_FU @ v - self.L_FE @ y
        return self._ces.solve(y - self._m_vs.T @ f_inf) + self.L_SU @ v + self.L_SE @ y


def generalised_force(n, extra_forces=None, extra_torques=None) -> np.ndarray:
    """f = [F_x, F_y per sphere; T_z] (3N) from (N, 2) forces and (N,) torques."""
    fext = _per_particle(extra_forces, n, 2, "extra_forces")
    text = _per_particle(extra_torques, n, 1, "extra_torques")[:, 0]
    return np.concatenate([fext.ravel(), text])


def pair_force_terms(pos, box, gamma, pair_forces, torques: bool):
    """Generalised force (3N) and symmetric force dipole (2, 2) of pair forces (i, j, f[, r]):
    f on i from j, -f on j, r = x_j - x_i (nearest image by default); with ``torques`` each
    also exerts (n x f)_z on both spheres (a force at the contact point)."""
    n = pos.shape[0]
    if len(pair_forces) not in (3, 4):
        raise InputError("pair_forces must be (i, j, f) or (i, j, f, r)")
    pi_ = np.asarray(pair_forces[0], dtype=np.int64).ravel()
    pj_ = np.asarray(pair_forces[1], dtype=np.int64).ravel()
    pf = np.asarray(pair_forces[2], dtype=float).reshape(-1, 2)
    if not (pi_.size == pj_.size == pf.shape[0]) or np.any((pi_ < 0) | (pi_ >= n) | (pj_ < 0) | (pj_ >= n)):
        raise InputError("pair_forces: i, j must be particle indices and f of shape (P, 2)")
    if len(pair_forces) == 4:
        pr = np.asarray(pair_forces[3], dtype=float).reshape(-1, 2)
    else:
        pr = minimum_image(pos[pj_] - pos[pi_], box, gamma)
    fx = np.zeros((n, 2))
    tz = np.zeros(n)
    np.add.at(fx, pi_, pf)
    np.add.at(fx, pj_, -pf)
    dipole = np.einsum("pi,pj->ij", pr, pf)
    if torques:
        nr = pr / np.hypot(pr[:, 0], pr[:, 1])[:, None]
        tq = nr[:, 0] * pf[:, 1] - nr[:, 1] * pf[:, 0]
        np.add.at(tz, pi_, tq)
        np.add.at(tz, pj_, tq)
    return np.concatenate([fx.ravel(), tz]), 0.5 * (dipole + dipole.T)


#: The parts of the bulk stress (docs/sd.md section "Where the stress comes from"): the solvent
#: (2 E_inf), the hydrodynamic stresslets the spheres would carry without contact forces
#: (far field and lubrication), their response to the contact forces, and the contact forces'
#: direct dipole. They sum to the total to rounding.
STRESS_PARTS = ("solvent", "hydro", "contact_hydro", "contact_force")


def _eta_n1_n2(sigma: np.ndarray, gd: float) -> tuple[float, float, float]:
    return (float(sigma[0, 1] / gd) if gd != 0 else float("nan"), float(sigma[0, 0] - sigma[1, 1]),
            float(sigma[1, 1] - sigma[2, 2]))


def result(system: System, pos, box, f, dipole=None, v=None, parts: bool = False) -> SolveResult:
    """The :class:`SolveResult` of ``system`` with generalised force f and a pair-force dipole
    (2, 2) in the bulk stress; ``v`` if the velocities are already known; with ``parts``, the
    (eta, n1, n2) of each of :data:`STRESS_PARTS` too (one more back-substitution)."""
    n = pos.shape[0]
    gd = system.shear_rate
    if v is None:
        v = system.velocities(f)
    s_ff = system.stresslets(v, f).reshape(n, 3)
    du = v[:2 * n].reshape(n, 2).copy()
    dom = v[2 * n:].copy()
    u = du.copy()
    u[:, 0] += gd * pos[:, 1]
    omega = dom - 0.5 * gd
    sh = -s_ff
    sh_cart = stresslet_to_cartesian(sh)
    vol = 2.0 * box * box
    sigma = sh_cart.sum(axis=0) / vol
    if dipole is not None:
        sigma[:2, :2] += dipole / vol
    sigma[0, 1] += gd
    sigma[1, 0] += gd
    pairs = system.pairs
    split = None
    if parts:
        free = stresslet_to_cartesian(-system.stresslets(system.velocities(), np.zeros_like(f)).reshape(n, 3))
        s_free = free.sum(axis=0) / vol
        s_contact = (sh_cart - free).sum(axis=0) / vol     # the stresslets' response to the contact forces
        s_dip = np.zeros((3, 3))
        if dipole is not None:
            s_dip[:2, :2] = dipole / vol
        s_solvent = np.zeros((3, 3))
        s_solvent[0, 1] = s_solvent[1, 0] = gd
        split = {name: _eta_n1_n2(s, gd) for name, s in zip(STRESS_PARTS, (s_solvent, s_free, s_contact, s_dip))}
    eta, n1, n2 = _eta_n1_n2(sigma, gd)
    return SolveResult(u=u, omega=omega, du=du, domega=dom, stresslet=sh, stresslet_cartesian=sh_cart,
                       sigma=sigma, eta=eta, n1=n1, n2=n2, c=n * math.pi / box ** 2, npairs=int(len(pairs[0])),
                       pairs=pairs, parts=split)


def solve(positions, box: float, gamma: float = 0.0, *, extra_forces=None, extra_torques=None,
          pair_forces=None, pair_force_torques: bool = False, far_field: str = "ewald",
          lub_cutoff: float = DEFAULT_CUTOFF, tol: float = 1e-8, k0: str = "spheres",
          shear_rate: float = 1.0, setup: EwaldSetup | None = None,
          method: str = "schur") -> SolveResult:
    """SD resistance solve for N spheres in the sheared periodic cell (module docstring).

    positions (N, 2): centres (any real numbers; the lattice is what matters); box: cell side
    L; gamma: accumulated strain of the Lees-Edwards lattice.
    extra_forces (N, 2), extra_torques (N,): given non-hydrodynamic force and torque on each
    sphere (no stress dipole is computed for them).
    pair_forces: (i, j, f) or (i, j, f, r): force f (P, 2) on sphere i exerted by sphere j
    (and -f on j); r (P, 2) = x_j - x_i of the interacting image (default: nearest image).
    They are added to the forces and contribute sym(r f)/V to the bulk stress. With
    ``pair_force_torques`` each also exerts the torque (n x f)_z on both spheres (a contact
    force at the contact point, arm a n, n = r/|r|: paper section 3.1.1).
    far_field: "ewald" (inv of the periodic M_inf + lubrication) or "none" (isolated-sphere
    resistance + lubrication); lub_cutoff: centre separation below which pairs get R_lub;
    tol, k0, setup: passed to farfield.grand_mobility (``setup`` must match box and gamma);
    shear_rate: gammadot (sign allowed); method: "schur" (default) or "dense" (slow twin).
    Overlapping lubricated pairs (gap <= 0) raise InputError.
    """
    pos, box = _check(positions, box)
    n = pos.shape[0]
    f = generalised_force(n, extra_forces, extra_torques)
    dipole = None
    if pair_forces is not None:
        fp, dipole = pair_force_terms(pos, box, gamma, pair_forces, pair_force_torques)
        f = f + fp
    system = System(pos, box, gamma, far_field=far_field, lub_cutoff=lub_cutoff, tol=tol, k0=k0,
                    shear_rate=shear_rate, setup=setup, method=method)
    return result(system, pos, box, f, dipole)


# The factorisations call LAPACK directly (the routines scipy.linalg.lu_factor / lu_solve /
# cho_factor / cho_solve wrap, with the same arguments, hence the same numbers): the wrappers'
# checks cost as much as the solves at the sizes of a run (3N = 75), several times per evaluation.
class _LU:
    """LU factor (LAPACK getrf) of a square matrix; ``solve`` for one or several right-hand sides."""

    def __init__(self, a):
        lu, piv, info = lapack.dgetrf(a)
        if info < 0:
            raise ValueError(f"illegal value in argument {-info} of getrf")
        if info > 0:
            warnings.warn(f"diagonal number {info} of the LU factor is exactly zero: singular matrix",
                          RuntimeWarning, stacklevel=3)
        self.lu, self.piv = lu, piv

    def solve(self, b):
        x, info = lapack.dgetrs(self.lu, self.piv, b)
        if info:
            raise ValueError(f"illegal value in argument {-info} of getrs")
        return x


class _Factor:
    """Cholesky factor (LAPACK potrf, lower) of a symmetric matrix, LU if it is not positive
    definite."""

    def __init__(self, a):
        a = 0.5 * (a + a.T)
        c, info = lapack.dpotrf(a, lower=1, clean=0)
        self.chol = info == 0
        if self.chol:
            self.f = (c, True)
        else:
            self._lu = _LU(a)

    def solve(self, b):
        if self.chol:
            x, info = lapack.dpotrs(self.f[0], b, lower=1)
            if info:
                raise ValueError(f"illegal value in argument {-info} of potrs")
            return x
        return self._lu.solve(b)


class _SPD(_Factor):
    """Factor of the resistance block R_FU, positive definite for non-overlapping spheres
    (tests); if it is not, warn and use LU."""

    def __init__(self, a):
        super().__init__(a)
        if not self.chol:
            warnings.warn("SD resistance matrix R_FU is not positive definite (overlap, or a far field "
                          "too inaccurate for the configuration); solved by LU", RuntimeWarning, stacklevel=4)
