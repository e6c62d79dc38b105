"""Rough contact with Coulomb friction in the SD monolayer (paper section 3.1.1; docs/sd.md section 4).

Two spheres touch when their surface gap reaches the roughness height zeta (a = 1, contact at
centre separation s_c = 2 + zeta). A contact between i and j (n = r/|r| from i to j,
r = x_j - x_i of the touching image, tau = e_z x n = (-n_y, n_x)) carries a normal force
lambda >= 0 (repulsive) and a tangential force t, applied at the contact point:

    force on i: -lambda n + t tau,  force on j: +lambda n - t tau,  torque on both: t (a = 1)   (4.1)

Their power is lambda w - t sigma with the relative velocities of the contact

    w = (U_j - U_i) . n                   (>= 0: separating)
    sigma = (U_j - U_i) . tau - (Omega_i + Omega_j)   (slip of j's surface past i's, along tau)   (4.2)

(absolute velocities; the paper's bracket (I - nn).(U_beta - U_alpha) - a(omega_alpha +
omega_beta) x n is sigma tau). A force t > 0 reduces sigma > 0: friction has t with the sign of
sigma and |t| <= nu lambda (nu = inf: rolling without slip; nu = 0: no tangential force at all,
and none of the tangential machinery is computed).

Methods (``CONTACT_METHODS``):

* ``paper``: eqs 3.1-3.2 from the force- and torque-free velocities, for pairs with gap <= zeta
  that approach: lambda = -C_n(zeta) w, t = C_t(zeta) sigma capped at nu lambda, with
  C_n = 6 pi / (4 zeta + 3.6 zeta^2 ln zeta - 10.764 zeta^2) (eq. 3.1) and
  C_t = pi (-ln zeta + 6.04 - 6.33/ln zeta)/(1 - 4.69/ln zeta). Eq. 3.2 as printed has the
  opposite sign (its coefficient is negative for zeta < 1, a force that accelerates the slip);
  the magnitudes are the leading near-contact forms of the exact isolated pair (docs/sd.md
  section 4, which gives the measured agreement; tests). Pairs that
  drift below zeta are moved back by the caller (``push_apart``), and counted.
* ``iterated``: the same, then ``iterations`` corrections of lambda, t by the same
  coefficients applied to the residual w, sigma of the full SD solve (the paper's variant).
* ``exact``: the complementarity problem with the full SD mobility K = R_FU^-1. With
  [w; sigma] = u0 + D q, D = J K J^T, q = [lambda; -t]: for each candidate pair,
  lambda >= 0 _|_ w + (gap - zeta)/dt >= 0 (the gap cannot cross zeta within one step of
  length dt: a speculative contact, which also pushes an overlapping pair back within one step),
  and |t| <= nu lambda with sigma = 0 while |t| < nu lambda and t = nu lambda sign(sigma) when
  sliding. Solved by block projected Gauss-Seidel over the contacts (2 x 2 exact local
  problems) to a relative tolerance.
* ``lagged``: ``exact`` with two quantities lagged to the start of the (sub)step for every RK4
  stage. (1) The speculative gap: lambda >= 0 _|_ w + (gap_0 - zeta)/h >= 0, with gap_0 the
  pair's gap where the step starts and h the step's own length (a pair first met at a later stage
  uses its own gap): every stage velocity obeys one bound on each pair's approach, so the stage
  positions and the RK4 combination keep gap >= zeta to first order in h. (2) Friction acts only
  between surfaces in contact at the step's start (gap_0 <= zeta (1 + TOUCH_FRICTION)): a
  speculative contact, which the constraint stops before it touches, gets its normal force but
  no tangential one. With ``exact``, a pair still approaching gets a normal force for the whole
  step it closes in and, with it, a Coulomb bound nu lambda > 0 that lets it stick before it
  touches: an O(dt) excess of sticking in eta when only (1) is lagged; with (2) as well the same
  run is within its statistical error of ``paper`` (both measured: docs/tradeoffs.md section 6). At the first stage
  it differs from ``exact`` only by the friction withheld from pairs not yet touching; the two
  agree as h -> 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .. import _kernel_cache
from .nearfield import candidate_pairs, find_pairs
from .spec import COMPLEMENTARITY, CONTACT_METHODS, CONTACT_TOL_PER_SOLVER_TOL, FRICTION_SOLVERS  # noqa: F401  (declared with the settings; re-exported)

_kernel_cache.install()   # compiled kernels are reused only while every kernel module is unchanged

#: Relative tolerance of "touching" for the paper's methods: gap <= zeta (1 + TOUCH).
TOUCH = 1e-6
#: ``lagged``: surfaces within zeta (1 + TOUCH_FRICTION) at the step's start are in contact and
#: carry friction (the constraint holds a touching pair at zeta to the solver's tolerance).
TOUCH_FRICTION = 1e-3


def paper_normal_coefficient(zeta: float) -> float:
    """C_n of eq. 3.1: the normal force that cancels an approach velocity w is -C_n w n on i."""
    lz = math.log(zeta)
    return 6.0 * math.pi / (4.0 * zeta + 3.6 * zeta * zeta * lz - 10.764 * zeta * zeta)


def paper_tangential_coefficient(zeta: float) -> float:
    """|C_t| of eq. 3.2 (sign corrected, positive): t = C_t sigma arrests the slip sigma."""
    lz = math.log(zeta)
    return -math.pi * (lz - 6.04 + 6.33 / lz) / (1.0 - 4.69 / lz)


@dataclass(frozen=True)
class Contacts:
    """Candidate contacts: pairs i < j (or images), r = x_j - x_i, unit n, tau = e_z x n, gap."""

    i: np.ndarray
    j: np.ndarray
    r: np.ndarray
    n: np.ndarray
    tau: np.ndarray
    gap: np.ndarray

    def __len__(self) -> int:
        return len(self.i)

    def subset(self, mask) -> Contacts:
        return Contacts(self.i[mask], self.j[mask], self.r[mask], self.n[mask], self.tau[mask], self.gap[mask])


def candidates(pos, box: float, gamma: float, reach: float, among=None) -> Contacts:
    """Pairs (images of the sheared lattice included, a sphere and its own image excluded) with
    surface gap < ``reach``; ``among``: candidate pairs for the search
    (:func:`.nearfield.find_pairs`)."""
    return candidates_among(find_pairs(pos, box, gamma, 2.0 + reach, among=among), reach)


def candidates_among(pairs, reach: float) -> Contacts:
    """:func:`candidates` from a pair list (i, j, r) of :func:`.nearfield.find_pairs` with a
    cut-off of at least 2 + ``reach`` (the same pairs, in the same order, as a search with
    2 + ``reach`` finds: the search's own distance test, x^2 + y^2 < cut-off^2)."""
    i, j, r = pairs
    cut = float(2.0 + reach)
    keep = (i != j) & (r[:, 0] * r[:, 0] + r[:, 1] * r[:, 1] < cut * cut)
    i, j, r = i[keep], j[keep], r[keep]
    s = np.hypot(r[:, 0], r[:, 1])
    n = r / s[:, None] if len(s) else np.zeros((0, 2))
    tau = np.column_stack([-n[:, 1], n[:, 0]]) if len(s) else np.zeros((0, 2))
    return Contacts(i, j, r, n, tau, s - 2.0)


def lag(ct: Contacts, base: Contacts) -> np.ndarray:
    """The gaps of ``base`` (the candidates at the start of the step) for the pairs of ``ct``
    (the candidates at an RK4 stage) found in both -- the same (i, j) and the image whose
    separation is nearest (two images of one pair are a lattice vector, at least L, apart; a
    match must be closer than 1) -- and the stage's own gap for the others."""
    gap = ct.gap.copy()
    if len(ct) and len(base):
        _lag_gaps(ct.i, ct.j, ct.r, base.i, base.j, base.r, base.gap, gap)
    return gap


def carried_forces(ct: Contacts, start: ContactSolution | None, tangential: bool) -> np.ndarray | None:
    """The forces q = [lambda; -t] of ``start`` (a previous :class:`ContactSolution`) on the
    candidates ``ct``: matched like :func:`lag` (the same (i, j), the nearest image, closer than
    1), zero for the others, projected onto the friction cones by the caller. None if ``start``
    carries no force."""
    if start is None or not np.any(start.lam > 0.0) or not len(ct):
        return None
    base = start.contacts
    p = len(ct)
    q = np.zeros(2 * p if tangential else p)
    lam = np.zeros(p)
    _lag_gaps(ct.i, ct.j, ct.r, base.i, base.j, base.r, np.asarray(start.lam, dtype=float), lam)
    q[:p] = lam
    if tangential and start.t is not None:
        t = np.zeros(p)
        _lag_gaps(ct.i, ct.j, ct.r, base.i, base.j, base.r, np.asarray(start.t, dtype=float), t)
        q[p:] = -t
    return q


@numba.njit(cache=True)
def _lag_gaps(ci, cj, cr, bi, bj, br, bgap, gap):
    for k in range(ci.shape[0]):
        best, dmin = -1, 1.0
        for m in range(bi.shape[0]):
            if bi[m] == ci[k] and bj[m] == cj[k]:
                d = (br[m, 0] - cr[k, 0]) ** 2 + (br[m, 1] - cr[k, 1]) ** 2
                if d < dmin:
                    best, dmin = m, d
        if best >= 0:
            gap[k] = bgap[best]


def jacobian(ct: Contacts, nsph: int, tangential: bool, sparse: bool = False):
    """Rows w (P) then, if ``tangential``, sigma (P) as linear maps of the disturbance velocity
    v = [U - U_inf (x, y per sphere); Omega - Omega_inf] (3N columns). ``sparse``: the same
    matrix as scipy CSR (4 entries per w row, 6 per sigma row; the scalable solvers' form)."""
    p = len(ct)
    if sparse:
        return _sparse_jacobian(ct, nsph, tangential)
    jm = np.zeros((2 * p if tangential else p, 3 * nsph))
    if p:
        _fill_jacobian(jm, ct.i, ct.j, ct.n, ct.tau, nsph, tangential)
    return jm


def _sparse_jacobian(ct: Contacts, nsph: int, tangential: bool):
    """:func:`jacobian` as CSR, built by vectorised numpy (the entries of ``_fill_jacobian``)."""
    import scipy.sparse as sparse
    p = len(ct)
    a = np.arange(p)
    rows = [np.repeat(a, 4)]
    cols = [np.column_stack([2 * ct.i, 2 * ct.i + 1, 2 * ct.j, 2 * ct.j + 1]).ravel()]
    vals = [np.column_stack([-ct.n[:, 0], -ct.n[:, 1], ct.n[:, 0], ct.n[:, 1]]).ravel()]
    if tangential:
        rows.append(np.repeat(p + a, 6))
        cols.append(np.column_stack([2 * ct.i, 2 * ct.i + 1, 2 * ct.j, 2 * ct.j + 1,
                                     2 * nsph + ct.i, 2 * nsph + ct.j]).ravel())
        vals.append(np.column_stack([-ct.tau[:, 0], -ct.tau[:, 1], ct.tau[:, 0], ct.tau[:, 1],
                                     -np.ones(p), -np.ones(p)]).ravel())
    shape = (2 * p if tangential else p, 3 * nsph)
    return sparse.csr_matrix((np.concatenate(vals) + 0.0, (np.concatenate(rows), np.concatenate(cols))),
                             shape=shape)


@numba.njit(cache=True)
def _fill_jacobian(jm, i, j, n, tau, nsph, tangential):
    # every entry is written once (i != j, one row per pair); "+ 0.0" keeps the zeros positive
    p = i.shape[0]
    for a in range(p):
        for c in range(2):
            jm[a, 2 * i[a] + c] = -n[a, c] + 0.0
            jm[a, 2 * j[a] + c] = n[a, c] + 0.0
            if tangential:
                jm[p + a, 2 * i[a] + c] = -tau[a, c] + 0.0
                jm[p + a, 2 * j[a] + c] = tau[a, c] + 0.0
        if tangential:
            jm[p + a, 2 * nsph + i[a]] = -1.0
            jm[p + a, 2 * nsph + j[a]] = -1.0


def ambient(ct: Contacts, shear_rate: float, tangential: bool) -> np.ndarray:
    """The part of (w, sigma) from u_inf = gammadot y e_x, Omega_inf = -gammadot/2 (so that
    (w, sigma) = J v + ambient for the disturbance velocities v)."""
    w = shear_rate * ct.r[:, 1] * ct.n[:, 0]
    if not tangential:
        return w
    sig = shear_rate * ct.r[:, 1] * ct.tau[:, 0] + shear_rate
    return np.concatenate([w, sig])


def generalised_force(jm: np.ndarray, lam: np.ndarray, t: np.ndarray | None) -> np.ndarray:
    """f = J_n^T lambda - J_t^T t: forces and torques (4.1) on the spheres (3N)."""
    p = len(lam)
    f = jm[:p].T @ lam
    if t is not None:
        f -= jm[p:].T @ t
    return f


def dipole(ct: Contacts, lam: np.ndarray, t: np.ndarray | None) -> np.ndarray:
    """Symmetric force dipole sum sym(r f_i) of the contact forces (f_i on i, r = x_j - x_i);
    a repulsion gives a negative (compressive) contribution to the stress."""
    f = -lam[:, None] * ct.n
    if t is not None:
        f = f + t[:, None] * ct.tau
    d = np.einsum("pi,pj->ij", ct.r, f)
    return 0.5 * (d + d.T)


def _cap(lam, t, nu):
    if t is None or math.isinf(nu):
        return t
    bound = nu * lam
    return np.clip(t, -bound, bound)


def paper_forces(rel: np.ndarray, p: int, zeta: float, nu: float):
    """lambda, t of eqs 3.1-3.2 (sign-corrected 3.2) from relative velocities rel = (w[, sigma])."""
    lam = np.maximum(-paper_normal_coefficient(zeta) * rel[:p], 0.0)
    if nu == 0.0:
        return lam, None
    t = paper_tangential_coefficient(zeta) * rel[p:2 * p]
    return lam, _cap(lam, t, nu)


@numba.njit(cache=True)
def _local(rn, rt, ann, ant, att, nu):
    """One contact with friction, the others fixed: (lambda, -t) with w = rn + ann lambda +
    ant q, sigma = rt + ant lambda + att q (q = -t), given rn < 0 (it would approach). Tries
    sticking (w = sigma = 0, |t| <= nu lambda), then sliding (t = nu lambda s, s sigma >= 0);
    if neither is consistent (possible only with a strong normal-tangential coupling: a
    Painleve-type paradox of rigid Coulomb contact) the contact is left frictionless."""
    det = ann * att - ant * ant
    lam = (-rn * att + rt * ant) / det
    q = (rn * ant - rt * ann) / det
    if lam >= 0.0 and abs(q) <= nu * lam:
        return lam, q
    if not math.isinf(nu):
        for k in range(2):
            s = 1.0 if k == 0 else -1.0
            den = ann - nu * s * ant
            if den > 0.0:
                lt = -rn / den
                sig = rt + ant * lt - att * nu * s * lt
                if sig * s >= 0.0:
                    return lt, -nu * s * lt
    return -rn / ann, 0.0


@numba.njit(cache=True)
def _local_closed(rn, rt, ann, ant, att, nu):
    """One contact with friction, the others fixed, that would separate (rn >= 0): a solution
    that keeps it closed, (lambda > 0, -t) with w = sigma = 0 (stuck) or with
    t = nu lambda s and s sigma >= 0 (sliding), or (-1, 0) if there is none. A closed solution
    of an opening contact exists only where nu |ant| > ann (friction wedges the contact shut),
    beside the open one (lambda = t = 0): docs/sd_scale_solve.md section 5, "Why friction
    cycles"."""
    det = ann * att - ant * ant
    lam = (-rn * att + rt * ant) / det
    q = (rn * ant - rt * ann) / det
    if lam > 0.0 and abs(q) <= nu * lam:
        return lam, q
    if not math.isinf(nu):
        for k in range(2):
            s = 1.0 if k == 0 else -1.0
            den = ann - nu * s * ant
            if den < 0.0:
                lt = -rn / den
                sig = rt + ant * lt - att * nu * s * lt
                if lt > 0.0 and sig * s >= 0.0:
                    return lt, -nu * s * lt
    return -1.0, 0.0


@numba.njit(cache=True)
def _pgs(d, u0, b, nu, tangential, tol, max_sweeps, q, relax=1.0, keep=False):
    """Block projected Gauss-Seidel for the contact complementarity problem (module docstring).
    d (m, m), m = p or 2p; u0 (m); b (p) the speculative slack (gap - zeta)/dt; nu (p) the
    friction coefficient of each contact; q (m) in/out (initial guess, solution [lambda; -t]).
    ``relax`` < 1 (friction only): each contact moves only that fraction of the way from its
    forces to its local solution (a convex combination of two points of its friction cone, so
    it stays inside), and the test of convergence is on the undamped change, i.e. on the
    distance from the local solutions (docs/sd.md section 4). Returns the sweeps used
    (negative: not converged).

    ``d`` must be symmetric, exactly (the callers symmetrise it, 0.5 (d + d^T)): a contact's
    change updates u along the row d[c, :], which is its column read with unit stride.

    ``keep`` (friction only; setting ``friction_solver = "cascade"``): a contact that carries a
    normal force and would separate under the others' forces stays closed if its own local
    problem has a closed solution (:func:`_local_closed`), instead of opening. Where the local
    problem has both (nu |D_nt| > D_nn) the plain rule can hop between them from sweep to
    sweep, a two-cycle of one contact that never converges (measured: docs/sd_scale_solve.md
    section 5); with ``keep`` a contact stays on its branch while that branch exists."""
    damped = tangential and relax != 1.0
    gap_to_local = 0.0
    p = b.shape[0]
    m = q.shape[0]
    u = u0 + d @ q
    for sweep in range(1, max_sweeps + 1):
        change = 0.0
        scale = 0.0
        for c in range(p):
            lam_old = q[c]
            # the local residuals without contact c's own contribution
            rn = u[c] - d[c, c] * q[c]
            if tangential:
                rn -= d[c, p + c] * q[p + c]
                rt = u[p + c] - d[p + c, c] * q[c] - d[p + c, p + c] * q[p + c]
            lam = 0.0
            qt = 0.0
            if rn + b[c] < 0.0:   # otherwise the contact separates: lambda = t = 0
                if not tangential:
                    lam = -(rn + b[c]) / d[c, c]
                else:
                    lam, qt = _local(rn + b[c], rt, d[c, c], d[c, p + c], d[p + c, p + c], nu[c])
            elif keep and tangential and lam_old > 0.0 and nu[c] > 0.0:
                lam, qt = _local_closed(rn + b[c], rt, d[c, c], d[c, p + c], d[p + c, p + c], nu[c])
                if lam < 0.0:
                    lam = 0.0
            if damped:
                gap_to_local = max(abs(lam - lam_old), abs(qt - q[p + c]))
                lam = lam_old + relax * (lam - lam_old)
                qt = q[p + c] + relax * (qt - q[p + c])
            dl = lam - lam_old
            if dl != 0.0:
                for k in range(m):
                    u[k] += d[c, k] * dl
                q[c] = lam
            change = max(change, abs(dl))
            scale = max(scale, abs(lam))
            if tangential:
                dt_ = qt - q[p + c]
                if dt_ != 0.0:
                    for k in range(m):
                        u[k] += d[p + c, k] * dt_
                    q[p + c] = qt
                change = max(change, abs(dt_))
                scale = max(scale, abs(qt))
            if damped:
                change = max(change, gap_to_local)
        if change <= tol * max(scale, 1e-300):
            return sweep
    return -max_sweeps


#: Under-relaxation of the ``cascade`` solver's retries (:func:`_local_solve`).
CASCADE_RELAX = 0.7


def _local_solve(d, u0, b, nu, tangential, tol, max_sweeps, q, relax=1.0, solver="plain"):
    """One local complementarity problem (the arguments of :func:`_pgs`, q in/out; returns the
    sweeps used, negative if not converged). ``plain``: :func:`_pgs`. ``cascade`` (friction
    only; setting ``friction_solver``): :func:`_pgs` with wedged contacts kept closed
    (``keep``); if that does not converge, the same again from the start forces under-relaxed
    to min(relax, :data:`CASCADE_RELAX`), then from zero forces. Each attempt that converges
    satisfies the contact laws to the tolerance, so the cascade changes which of the several
    solutions of a frictional problem is found and how often one is, not the problem. If no
    attempt converges, q is the first attempt's last iterate and the count of all attempts'
    sweeps is returned negative. docs/sd_scale_solve.md section 5, "Why friction cycles"."""
    if solver == "plain" or not tangential:
        return _pgs(d, u0, b, nu, tangential, tol, max_sweeps, q, relax)
    start = q.copy()
    used = _pgs(d, u0, b, nu, True, tol, max_sweeps, q, relax, True)
    if used > 0:
        return used
    used = -used
    for s0 in (start, np.zeros_like(start)):
        qq = s0.copy()
        got = _pgs(d, u0, b, nu, True, tol, max_sweeps, qq, min(relax, CASCADE_RELAX), True)
        used += abs(got)
        if got > 0:
            q[:] = qq
            return used
    return -used


@dataclass
class ContactSolution:
    """Contact forces of one velocity evaluation (``lam``, ``t`` per active contact)."""

    contacts: Contacts
    lam: np.ndarray
    t: np.ndarray | None
    force: np.ndarray        # generalised force on the spheres (3N)
    dipole: np.ndarray       # (2, 2)
    sweeps: int = 0          # PGS sweeps (exact); negative if not converged

    @property
    def active(self) -> int:
        return int(np.count_nonzero(self.lam > 0.0))

    def sticking(self, nu: float) -> np.ndarray:
        """Per contact carrying force (``lam > 0``, in order): does it stick (or roll), i.e. is
        its tangential force strictly inside the Coulomb bound, |t| < nu lam (within 1e-9
        relative)? Never at nu = 0 (no friction: every contact slides); at nu = inf every
        force-carrying contact sticks."""
        lam = np.asarray(self.lam)[self.lam > 0.0]
        if nu <= 0.0 or self.t is None:
            return np.zeros(len(lam), dtype=bool)
        t = np.asarray(self.t)[self.lam > 0.0]
        bound = np.inf if np.isinf(nu) else nu * lam
        return np.abs(t) < bound * (1.0 - 1e-9)


def solve_contacts(system, ct: Contacts, zeta: float, nu: float, method: str, *, dt: float = 0.01,
                   iterations: int = 3, tol: float = 1e-10, max_sweeps: int = 1000,
                   lagged_gap: np.ndarray | None = None, start: ContactSolution | None = None,
                   relax: float = 1.0, friction_solver: str = "plain") -> ContactSolution:
    """Contact forces for the candidate contacts ``ct`` given the factorised SD ``system``
    (:class:`.solve.System`) at the same configuration. ``lagged``: ``lagged_gap`` (:func:`lag`)
    gives the step-start gaps and ``dt`` the length of the (sub)step. ``start``: the previous
    evaluation's solution, where the scalable splitting with friction starts from
    (:func:`_splitting`, ``q0``); no effect elsewhere. ``relax``: the under-relaxation of the
    projected Gauss-Seidel with friction (:func:`_pgs`; setting ``friction_relaxation``).
    ``friction_solver``: how its local problems with friction are solved (:func:`_local_solve`)."""
    if friction_solver not in FRICTION_SOLVERS:
        raise ValueError(f"friction_solver must be one of {FRICTION_SOLVERS}, got {friction_solver!r}")
    nsph = system.n
    gd = system.shear_rate
    tangential = nu > 0.0
    if method in ("paper", "iterated"):
        ct = ct.subset(ct.gap <= zeta * (1.0 + TOUCH))   # touching (push_apart leaves them at zeta)
    p = len(ct)
    if p == 0:
        return ContactSolution(ct, np.zeros(0), None, np.zeros(3 * nsph), np.zeros((2, 2)))
    scalable = hasattr(system, "near_response")
    jm = jacobian(ct, nsph, tangential, sparse=scalable)
    u_inf = ambient(ct, gd, tangential)
    rel0 = jm @ system.v_shear + u_inf
    sweeps = 0
    if method in COMPLEMENTARITY:
        gap = ct.gap if lagged_gap is None else lagged_gap
        b = (gap - zeta) / dt
        nus = np.full(p, float(nu))
        if method == "lagged" and tangential:
            nus[gap > zeta * (1.0 + TOUCH_FRICTION)] = 0.0    # not touching yet: no friction
        if scalable:
            q0 = carried_forces(ct, start, tangential) if tangential else None
            q, sweeps = _splitting(system, jm, rel0, u_inf, b, nus, tangential, tol, max_sweeps, q0, relax,
                                   friction_solver)
        else:
            d = jm @ system.response(jm.T)
            d = 0.5 * (d + d.T)
            q = np.zeros(jm.shape[0])
            sweeps = _local_solve(d, rel0, b, nus, tangential, tol, max_sweeps, q, relax, friction_solver)
        lam = q[:p].copy()
        t = -q[p:].copy() if tangential else None
    else:
        keep = np.flatnonzero(rel0[:p] < 0.0)   # the paper: only approaching pairs get a force
        if len(keep) < p:
            ct = ct.subset(keep)
            rows = np.concatenate([keep, p + keep]) if tangential else keep
            jm, rel0, u_inf, p = jm[rows], rel0[rows], u_inf[rows], len(keep)
            if p == 0:
                return ContactSolution(ct, np.zeros(0), None, np.zeros(3 * nsph), np.zeros((2, 2)))
        lam, t = paper_forces(rel0, p, zeta, nu)
        if method == "iterated":
            cn = paper_normal_coefficient(zeta)
            ctan = paper_tangential_coefficient(zeta)
            for _ in range(iterations):
                rel = jm @ system.velocities(generalised_force(jm, lam, t)) + u_inf
                lam = np.maximum(lam - cn * rel[:p], 0.0)
                if tangential:
                    t = _cap(lam, t + ctan * rel[p:], nu)
    f = generalised_force(jm, lam, t)
    return ContactSolution(ct, lam, t, f, dipole(ct, lam, t), sweeps)


#: Outer iterations of the splitting (:func:`_splitting`) before a contact solve is counted as
#: not converged.
MAX_OUTER = 60


def _splitting(system, jm, rel0, u_inf, b, nus, tangential, tol, max_sweeps, q0=None, relax=1.0,
               friction_solver="plain"):
    """The complementarity problem of the ``exact`` and ``lagged`` methods on a scalable system
    (``near_response``: the sparse near-field response K0 f; ``velocities``: the full solve)
    without the response matrix D = J K J^T (docs/sd_scale_solve.md section 5).

    Active set: only contacts that could carry a force enter the local problems: those that
    would close their speculative gap under the current forces (w + b < 0). Splitting: with
    q^k the current forces and u^k = J v(q^k) + u_inf the true contact velocities, G(q^k)
    solves the local problem u = u^k + D0 (q - q^k) over the active set by block PGS, with
    D0 = J K0 J^T (K0 = S0^-1: lubrication plus periodic self resistance, which carries the
    stiffness of touching pairs). A fixed point q = G(q) is the exact problem's solution (there
    u = u^k holds exactly). The fixed-point iteration is accelerated by Anderson mixing of the
    last ANDERSON iterates, projected back onto the friction cones (lambda >= 0, |t| <= nu
    lambda). Stops when |G(q) - q| <= ``tol`` |G(q)| (max norm) and no inactive contact violates
    its constraint; ``-MAX_OUTER`` if not (counted by the run). Returns (q = [lambda; -t], outer
    iterations).

    ``q0``: forces to start from instead of zero (:func:`carried_forces` of the previous
    evaluation; projected onto the cones here): the contacts it loads start in the active set,
    and the first u is that of one full solve with q0. The fixed point and the stopping test are
    the same. With lagged contacts and friction it needs a fifth to a quarter fewer far-field
    products, with exact contacts about a tenth more, so runs use it with lagged contacts only
    (``simulate.Model.carry``; docs/sd_scale_solve.md section 5)."""
    p = len(b)
    m = jm.shape[0]
    tol = max(tol, CONTACT_TOL_PER_SOLVER_TOL * getattr(system, "solver_tol", 0.0))   # q is only as good as the solves
    inset = np.zeros(p, dtype=bool)
    d0 = rows = None
    solved = {}             # row of jm -> its column of K0 J^T, kept while the set grows
    hist_q, hist_g = [], []
    build = q0 is not None and bool(np.any(q0[:p] > 0.0))
    if build:
        q = _onto_cones(np.array(q0, dtype=float), nus, p, tangential)
        inset |= q[:p] > 0.0
        u = jm @ system.velocities(generalised_force(jm, q[:p], -q[p:] if tangential else None)) + u_inf
    else:
        q = np.zeros(m)
        u = rel0
    for outer in range(1, MAX_OUTER + 1):
        slack = -tol * max(1.0, float(np.max(np.abs(u[:p]))))
        grow = (~inset) & (u[:p] + b < slack)
        if grow.any() or build:
            build = False
            inset |= grow
            act = np.flatnonzero(inset)
            rows = np.concatenate([act, p + act]) if tangential else act
            ja = jm[rows]
            d0 = ja @ _near_columns(system, jm, rows, solved)
            d0 = 0.5 * (d0 + d0.T)
            hist_q, hist_g = [], []           # another map: start the mixing afresh
        if rows is None:            # nothing approaches: no contact force at all
            return q, 0
        act = np.flatnonzero(inset)
        qa = q[rows].copy()
        if _local_solve(d0, u[rows] - d0 @ qa, b[act], nus[act], tangential, tol, max_sweeps, qa, relax,
                        friction_solver) < 0:
            return q, -outer
        g = np.zeros(m)
        g[rows] = qa
        if not grow.any() and np.max(np.abs(g - q)) <= tol * max(float(np.max(np.abs(g))), 1e-300):
            return q, outer - 1       # (the velocities of q are the system's latest solve)
        q = _anderson(hist_q, hist_g, q, g, nus, p, tangential)
        v = system.velocities(generalised_force(jm, q[:p], -q[p:] if tangential else None))
        u = jm @ v + u_inf
    return q, -MAX_OUTER


def _near_columns(system, jm, rows, solved):
    """K0 J_rows^T (3N, len(rows)): the near-field response to unit forces on the given rows of
    the Jacobian, solving only the rows not in ``solved`` (row -> column; updated). Each column
    has the bits it would have in one multi-column solve of all the rows (the sweep of
    :meth:`.sparse.SparseFactor.solve_columns` treats columns independently), so a growing
    active set costs only its new columns and changes no number. Two rows or fewer take the
    single-column solves of ``near_response``, exactly as without the cache."""
    if len(rows) <= 2 or not hasattr(system, "near_response_columns"):
        return system.near_response(jm[rows].T.toarray())
    new = [r for r in rows.tolist() if r not in solved]
    if new:
        cols = system.near_response_columns(jm[new].T.toarray())
        for r, col in zip(new, cols.T):
            solved[r] = col
    return np.stack([solved[r] for r in rows.tolist()], axis=1)


#: Iterates mixed by the Anderson acceleration of :func:`_splitting`.
ANDERSON = 5


def _anderson(hist_q, hist_g, q, g, nus, p, tangential):
    """The next iterate of the fixed-point iteration q -> g = G(q): Anderson mixing (Anderson 1965,
    J. ACM 12, 547; "type II" in the naming of Fang & Saad 2009, and Walker & Ni 2011, SIAM J.
    Numer. Anal. 49, 1715) of the last :data:`ANDERSON` pairs (q_i, g_i), projected onto
    lambda >= 0, |t| <= nu lambda.
    Appends (q, g) to the histories (trimmed in place)."""
    hist_q.append(q)
    hist_g.append(g)
    del hist_q[:-ANDERSON - 1], hist_g[:-ANDERSON - 1]
    if len(hist_q) < 2:
        return g
    f = np.array([gi - qi for qi, gi in zip(hist_q, hist_g)])    # residuals (k, m)
    df = np.diff(f, axis=0)
    dg = np.diff(np.array(hist_g), axis=0)
    coef = np.linalg.lstsq(df.T, f[-1], rcond=None)[0]
    return _onto_cones(g - dg.T @ coef, nus, p, tangential)


def _onto_cones(q, nus, p, tangential):
    """q = [lambda; -t] projected in place onto lambda >= 0, |t| <= nu lambda; returns q."""
    q[:p] = np.maximum(q[:p], 0.0)
    if tangential:
        with np.errstate(invalid="ignore"):       # inf x 0: no bound (rolling)
            bound = np.where(np.isinf(nus), np.inf, nus * q[:p])
        q[p:] = np.clip(q[p:], -bound, bound)
    return q


#: Extra reach of the candidate pairs :func:`push_apart` searches once for all its passes.
PUSH_MARGIN = 0.1


def push_apart(pos: np.ndarray, box: float, gamma: float, zeta: float, passes: int = 10):
    """Move every pair closer than the contact gap zeta back to it, symmetrically along the line
    of centres (paper section 3.1.1), repeating while corrections create new overlaps. Returns
    (new positions, number of pair corrections, largest relative depth (zeta - gap)/zeta)."""
    pos = np.array(pos, dtype=float, copy=True)
    count = 0
    depth = 0.0
    among, searched_at = None, None
    for _ in range(passes):
        # one k-d tree for the passes (the same rows, bit for bit, as a new search each pass):
        # its candidates hold while no sphere has moved PUSH_MARGIN / 2 since
        if searched_at is None or np.max(np.abs(pos - searched_at)) * math.sqrt(2.0) >= 0.5 * PUSH_MARGIN:
            among, searched_at = candidate_pairs(pos, box, gamma, 2.0 + zeta + PUSH_MARGIN), pos.copy()
        ct = candidates(pos, box, gamma, zeta, among=among)
        bad = ct.gap < zeta
        if not np.any(bad):
            break
        ct = ct.subset(bad)
        # target a hair beyond zeta so that roundoff does not leave the pair just inside
        shift = 0.5 * (zeta * (1.0 + 1e-12) - ct.gap)[:, None] * ct.n
        moved = pos.copy()
        np.add.at(moved, ct.i, -shift)
        np.add.at(moved, ct.j, shift)
        if np.array_equal(moved, pos):
            # pairs inside by less than the positions' rounding (a shift below half an ulp of
            # the coordinates): no pass can move them, and repeating it changes nothing
            break
        depth = max(depth, float(np.max((zeta - ct.gap) / zeta)))
        count += len(ct)
        pos = moved
    return pos, count, depth
