"""Iterative SD resistance solve with the far field as an operator (docs/sd_scale_solve.md).

The SD problem of :class:`.solve.System` (R = inv(M_inf) + L, L = sum R_lub) without inv(M_inf)
and without any 6N x 6N dense matrix: the far-field generalised forces x = [F_inf; T_inf; S_inf]
(6N, ``"blocks"`` layout) are kept as unknowns next to the disturbance velocities v (3N), and

    M x - P^T v = [0; y]              (far field: M x = [v; y], y = -E_inf)
    P x + L_FU v = f - L_FE y         (force and torque balance; P x = x[:3N])          (1)

is the same force balance as R_FU v = f - R_FE y (eliminate x = inv(M) [v; y]). The stresslets
are S = x[3N:] + L_SU v + L_SE y. M enters only through products M x (``operator.apply``).

Preconditioner: the same saddle-point system with M replaced by its self blocks M0 (6 x 6 per
sphere, the periodic self mobility, block diagonal), solved exactly: v = S0^-1 (r2 - P M0^-1 r1),
x = M0^-1 (r1 + P^T v) with the sparse S0 = L_FU + P M0^-1 P^T (the lubrication-only resistance
with the periodic self resistance) factorised once by :class:`.sparse.SparseFactor`. The
preconditioned system is x + H (M - M0) x = c (H: the x-part of Pc^-1 on [w; 0]), a system in x
alone; v follows from Pc^-1 [[0; y] - (M - M0) x; f - L_FE y]. The lubrication singularities
are all inside S0, so the iteration sees only the bounded far-field interactions M - M0: the
closing gaps do not enter the iteration count, and it grows only slowly with N (22 -> 29 from
N = 25 to 1024 at solver_tol 1e-8; docs/sd_scale_solve.md section 2).
``preconditioner = "pairs"`` replaces M0 by the inverse of a sparse two-sphere far-field
resistance R2 of the close pairs, which takes about 30 % of the iterations away (section 2a).

Krylov method: restarted GMRES (left-preconditioned, so that the residual it minimises is the
preconditioned one, a measure of the error itself), run in lockstep for several right-hand sides
(one batched operator product per iteration), stopping each column when
||c - T x|| <= solver_tol ||c||. A solve that reaches ``max_iter`` raises :class:`SolverNotConverged`.

The far field: any object with ``apply(x)`` ((6N,) -> (6N,), ``farfield.grand_mobility``'s
``"blocks"`` layout; optionally ``apply`` on (6N, m) if it has ``batched = True``). Here:
:class:`DenseMobility` (the dense matrix of :func:`.farfield.grand_mobility` behind the
protocol: the equality tests' adapter) and ``operator="fast"``: ``farfield_fast.MobilityOperator``
(pos, box, gamma, tol, xi), a drop-in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solve_triangular

from ..errors import InputError, MonostressError
from .farfield import SELF_MOBILITY, grand_mobility, in_plane_pair_blocks
from .nearfield import DEFAULT_CUTOFF
from .sparse import LubricationSystem, NearField, SparseFactor, assemble_pairs, layout_index, strain_column
from .spec import FAR_FIELDS, PRECONDITIONERS

#: Default relative tolerance of the preconditioned residual.
DEFAULT_SOLVER_TOL = 1e-8
#: Memory budget (bytes) of the Krylov bases of one lockstep batch of right-hand sides.
BATCH_BYTES = 64e6


class SolverNotConverged(MonostressError, RuntimeError):
    """An iterative solve stopped at its iteration limit above its tolerance (never silent)."""

    def __init__(self, what: str, iterations: int, residual: float, tol: float):
        super().__init__(f"{what}: GMRES did not converge in {iterations} iterations (relative residual "
                         f"{residual:.3g} > solver_tol {tol:.3g})")
        self.iterations, self.residual, self.tol = iterations, residual, tol


class FarFieldOperator(Protocol):
    """The far-field grand mobility as an operator: [U - U_inf; Omega - Omega_inf; -E_inf] =
    apply([F; T; S]) in the ``"blocks"`` layout of :func:`.farfield.grand_mobility` (6N)."""

    def apply(self, x: np.ndarray) -> np.ndarray: ...


class DenseMobility:
    """:func:`.farfield.grand_mobility` behind :class:`FarFieldOperator` (the tests' and the
    benchmark's adapter; it holds the dense 6N x 6N matrix, which the solver never forms itself)."""

    batched = True

    def __init__(self, pos, box, gamma, tol=1e-8, xi=None, *, setup=None, k0="spheres"):
        self.matrix = grand_mobility(pos, box, gamma, tol=tol, xi=xi, layout="blocks", setup=setup, k0=k0)
        self.applications = 0

    def apply(self, x):
        self.applications += 1 if np.ndim(x) == 1 else np.shape(x)[1]
        return self.matrix @ x


def fast_operator(pos, box, gamma, tol=1e-8, xi=None, k0="spheres"):
    """``monostress.sd.farfield_fast.MobilityOperator(pos, box, gamma, tol, xi, k0=k0)`` (the
    matrix-free far field, O(N log N) per product), imported when asked for."""
    try:
        from .farfield_fast import MobilityOperator
    except ImportError as exc:
        raise InputError("operator='fast' needs monostress.sd.farfield_fast.MobilityOperator, which is "
                         f"not available ({exc})") from None
    return MobilityOperator(pos, box, gamma, tol, xi, k0=k0)


def _apply(op, x):
    """op.apply on a vector or, column by column unless the operator is batched, on (6N, m)."""
    if x.ndim == 1 or getattr(op, "batched", False):
        return np.asarray(op.apply(x), dtype=float)
    return np.column_stack([op.apply(np.ascontiguousarray(x[:, q])) for q in range(x.shape[1])])


def self_mobility_block(box, gamma, tol=1e-8, *, setup=None, k0="spheres") -> np.ndarray:
    """The periodic self mobility (6 x 6, local order F_x, F_y, T_z, S1, S2, S3): the diagonal
    block of M_inf, the same for every sphere (a sphere and its own images; the lattice only)."""
    return grand_mobility(np.zeros((1, 2)), box, gamma, tol=tol, layout="particles", setup=setup, k0=k0)


@dataclass
class FarOperator:
    """The far field of one configuration: the operator and its self block ``m0`` (6 x 6).
    :class:`IterativeSystem` keeps it as ``far``; passing it to another system reuses both
    (the ``far_field_every`` approximation of :mod:`.simulate`)."""

    op: object
    m0: np.ndarray

    @classmethod
    def build(cls, pos, box, gamma, *, tol=1e-8, k0="spheres", setup=None, operator=None, xi=None):
        if operator is None or operator == "dense":
            op = DenseMobility(pos, box, gamma, tol, xi, setup=setup, k0=k0)
        elif operator == "fast":
            op = fast_operator(pos, box, gamma, tol, xi, k0)
        elif callable(operator):
            op = operator(pos, box, gamma, tol)
        else:
            raise InputError(f"operator must be 'dense', 'fast' or a factory (pos, box, gamma, tol), got {operator!r}")
        return cls(op, self_mobility_block(box, gamma, tol, setup=setup, k0=k0))


def gmres(matvec, residual, c, x0=None, *, tol, restart=50, max_iter=500, what="iterative solve"):
    """Restarted GMRES (Saad & Schultz 1986, SIAM J. Sci. Stat. Comput. 7, 856) for T x = c,
    lockstep over the columns of c (n,) or (n, m).

    ``matvec(V)`` (n, q) -> (T V, A V) with A any linear map to n-vectors (its images are accumulated as
    A x alongside x, so that ``residual(x, A x)`` (n, q) gives c - T x without a further product).
    Each column stops when ||c - T x|| <= tol ||c|| (the residual recomputed at every restart and
    at the end, not only the Arnoldi estimate). Returns (x, A x, iterations per column, relative
    residual per column); raises :class:`SolverNotConverged` past ``max_iter``."""
    c = np.asarray(c, dtype=float)
    single = c.ndim == 1
    cm = c[:, None] if single else c
    n, m = cm.shape
    cn = np.linalg.norm(cm, axis=0)
    target = tol * cn
    x = np.zeros((n, m))
    ax = np.zeros((n, m))
    if x0 is not None:
        x[:] = np.asarray(x0, dtype=float).reshape(n, -1)
        x[:, cn == 0.0] = 0.0
        ax = matvec(x)[1]
    iters = np.zeros(m, dtype=np.int64)
    r = residual(x, ax)
    rn = np.linalg.norm(r, axis=0)
    active = (rn > target) & (cn > 0.0)
    while active.any():
        cols = np.flatnonzero(active)
        left = max_iter - int(iters[cols].min())
        if left <= 0:
            worst = cols[np.argmax(rn[cols] / cn[cols])]
            raise SolverNotConverged(what, int(iters[worst]), float(rn[worst] / cn[worst]), tol)
        steps = min(restart, left)
        q = cols.size
        beta = rn[cols]
        basis = np.empty((q, steps + 1, n))             # per column: BLAS products below
        basis[:, 0] = (r[:, cols] / beta).T
        aux = np.empty((q, steps, n))
        hess = np.zeros((q, steps + 1, steps))
        cs = np.zeros((q, steps))
        sn = np.zeros((q, steps))
        g = np.zeros((q, steps + 1))
        g[:, 0] = beta
        done = np.zeros(q, dtype=np.int64)
        for j in range(steps):
            w, a = matvec(np.ascontiguousarray(basis[:, j].T))
            aux[:, j] = a.T
            w = np.ascontiguousarray(w.T)[:, :, None]         # (q, n, 1)
            vj = basis[:, :j + 1]                             # (q, j + 1, n)
            vt = vj.transpose(0, 2, 1)
            h = vj @ w
            w = w - vt @ h
            h2 = vj @ w                                       # classical Gram-Schmidt, twice
            w -= vt @ h2
            h = (h + h2)[:, :, 0]
            w = w[:, :, 0]
            hn = np.linalg.norm(w, axis=1)
            basis[:, j + 1] = w / np.where(hn > 0.0, hn, 1.0)[:, None]
            col = np.zeros((q, j + 2))
            col[:, :j + 1] = h
            col[:, j + 1] = hn
            for i in range(j):
                a0, b0 = col[:, i].copy(), col[:, i + 1].copy()
                col[:, i] = cs[:, i] * a0 + sn[:, i] * b0
                col[:, i + 1] = -sn[:, i] * a0 + cs[:, i] * b0
            a0, b0 = col[:, j], col[:, j + 1]
            den = np.hypot(a0, b0)
            ok = den > 0.0
            safe = np.where(ok, den, 1.0)
            cj = np.where(ok, a0 / safe, 1.0)
            sj = np.where(ok, b0 / safe, 0.0)
            cs[:, j], sn[:, j] = cj, sj
            col[:, j] = den
            col[:, j + 1] = 0.0
            hess[:, :j + 2, j] = col
            gj = g[:, j].copy()
            g[:, j] = cj * gj
            g[:, j + 1] = -sj * gj
            newly = (done == 0) & ((np.abs(g[:, j + 1]) <= 0.5 * target[cols]) | (hn == 0.0))
            done[newly] = j + 1
            if np.all(done > 0):
                break
        done[done == 0] = j + 1
        for k, cidx in enumerate(cols):
            d = int(done[k])
            yk = solve_triangular(hess[k, :d, :d], g[k, :d], lower=False, check_finite=False)
            x[:, cidx] += yk @ basis[k, :d]
            ax[:, cidx] += yk @ aux[k, :d]
            iters[cidx] += d
        r = residual(x, ax)
        rn = np.linalg.norm(r, axis=0)
        active = (rn > target) & (cn > 0.0)
    relres = np.where(cn > 0.0, rn / np.where(cn > 0.0, cn, 1.0), 0.0)
    if single:
        return x[:, 0], ax[:, 0], iters, relres
    return x, ax, iters, relres


class _BlockDiagonal:
    """A 6 x 6 block, the same for every sphere, acting on (6N,) or (6N, m) in the "blocks" layout."""

    def __init__(self, block, idx):
        self.block, self.idx = np.asarray(block, dtype=float), idx

    def __call__(self, x):
        xp = x[self.idx]                                   # (n, 6[, m])
        out = np.empty_like(x)
        out[self.idx] = np.einsum("ab,nb...->na...", self.block, xp)
        return out


#: Centre distance (units of a) below which a pair enters the "pairs" preconditioner: 2.2 to 3.0 give
#: the same iteration counts within one (docs/sd_scale_solve.md section 2a).
PAIR_CUTOFF = 2.6


def pair_resistance(near: NearField, m0: np.ndarray, cutoff: float = PAIR_CUTOFF) -> sp.csr_matrix:
    """R2 (6N x 6N CSR, "blocks" layout), a convex combination of two-sphere far-field resistances:

        R2 = sum_i (1 - s_i) inv(M0)_i + sum_(i,j) w_ij inv(M_ij^pair),    s_i = sum_j w_ij,

    over the pairs closer than ``cutoff``, w_ij = 1 / max(k_i, k_j) with k_i the number of such
    pairs of sphere i (so s_i <= 1), M^pair = [[M0, M_ij], [M_ji, M0]] with M_ij the free-space pair
    block plus the periodic part of the self block, M0 - M0_free (docs/sd_scale_solve.md section 2a);
    a pair whose M^pair is not positive definite is left out. Every term is symmetric positive
    definite, so R2 is. An isolated pair gets its full two-sphere resistance; the weights keep R2
    definite where a sphere has several close neighbours, which the plain pairwise-additive sum
    (all w = 1) is not."""
    n = near.n
    m0 = 0.5 * (m0 + m0.T)
    r0 = np.linalg.inv(m0)
    i, j, r = near.pairs
    i, j, r = np.asarray(i), np.asarray(j), np.asarray(r, dtype=float).reshape(-1, 2)
    keep = (i != j) & (np.hypot(r[:, 0], r[:, 1]) < cutoff)
    i, j, r = i[keep], j[keep], r[keep]
    shift = m0 - np.diag(SELF_MOBILITY)                       # the periodic part of the self block
    blocks = np.empty((i.size, 12, 12))
    blocks[:, :6, :6] = m0
    blocks[:, 6:, 6:] = m0
    blocks[:, :6, 6:] = in_plane_pair_blocks(-r) + shift      # r = x_j - x_i: M_ij at x_i - x_j
    blocks[:, 6:, :6] = blocks[:, :6, 6:].transpose(0, 2, 1)   # M_ji = M_ij^T
    try:
        np.linalg.cholesky(blocks)
    except np.linalg.LinAlgError:                              # the shifted M_ij is an approximation:
        ok = np.linalg.eigvalsh(blocks)[:, 0] > 0.0            # leave out a pair it makes indefinite
        i, j, blocks = i[ok], j[ok], blocks[ok]
    k = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    w = 1.0 / np.maximum(k[i], k[j])
    rest = 1.0 - np.bincount(i, w, minlength=n) - np.bincount(j, w, minlength=n)
    blocks = np.linalg.inv(blocks)
    blocks = 0.5 * (blocks + blocks.transpose(0, 2, 1)) * w[:, None, None]
    own = np.zeros((n, 12, 12))                                # the self terms, as "pairs" (a, a)
    own[:, :6, :6] = rest[:, None, None] * r0
    every = np.arange(n)
    return assemble_pairs(n, np.concatenate([i, every]), np.concatenate([j, every]),
                          np.concatenate([blocks, own]), "blocks")


class Preconditioner:
    """Exact solve of (1) with M replaced by a sparse approximation (module docstring): its self
    blocks M0 (``kind = "self"``), or inv(R2) with R2 the two-sphere far-field resistances of
    :func:`pair_resistance` (``"pairs"``; docs/sd_scale_solve.md section 2a). ``matvec``,
    ``residual`` and ``velocity`` give the preconditioned operator T, its residual and the
    velocities v from a far-field solution x, given the accumulated image A x of x (``"self"``:
    A = M - M0; ``"pairs"``: A = M)."""

    def __init__(self, near: NearField, m0: np.ndarray, kind: str = "self"):
        if kind not in PRECONDITIONERS:
            raise InputError(f"preconditioner must be one of {PRECONDITIONERS}, got {kind!r}")
        n, k = near.n, near.k
        self.n, self.k, self.kind = n, k, kind
        idx = layout_index(n, "blocks")
        self.m0 = _BlockDiagonal(m0, idx)
        if kind == "pairs":
            r2 = pair_resistance(near, m0)
            self.r0 = r2.__matmul__
            self._r2_f = r2[:, :k].tocsr()                     # R2 P^T: the columns of the forces
            rself = r2[:k, :k]
        else:
            r0 = np.linalg.inv(0.5 * (m0 + m0.T))
            self.r0 = _BlockDiagonal(r0, idx)
            fu = idx[:, :3]                                # F_x, F_y, T_z of each sphere (all < 3N)
            rows = np.repeat(fu, 3, axis=1).ravel()
            cols = np.tile(fu, (1, 3)).ravel()
            rself = sp.csr_matrix((np.tile(r0[:3, :3].ravel(), n), (rows, cols)), shape=(k, k))
        self.s0 = SparseFactor(near.L_FU + rself)

    def solve(self, r1, r2):
        """(x, v) = Pc^-1 [r1; r2]."""
        k = self.k
        t = self.r0(r1)
        v = self.s0.solve(r2 - t[:k])
        if self.kind == "pairs":
            return t + self._r2_f @ v, v
        pad = np.zeros_like(r1)
        pad[:k] = v
        return t + self.r0(pad), v

    def x_part(self, w):
        """x-part of Pc^-1 [w; 0] (the H of the module docstring)."""
        return self.solve(w, np.zeros((self.k,) + w.shape[1:]))[0]

    def matvec(self, xs, mx):
        """(T X, A X) from X and M X. "self": T = I + H (M - M0). "pairs": T = I + H (M - R2^-1)
        = R2 (M X + P^T S0^-1 P (X - R2 M X)), which never forms R2^-1."""
        if self.kind == "self":
            dm = mx - self.m0(xs)
            return xs + self.x_part(dm), dm
        return self._pairs_t(xs, mx), mx

    def _pairs_t(self, xs, mx):
        k = self.k
        rm = self.r0(mx)
        return rm + self._r2_f @ self.s0.solve(xs[:k] - rm[:k])

    def residual(self, c, xs, ax):
        """c - T x from x and its accumulated image A x."""
        if self.kind == "self":
            return c.reshape(xs.shape) - xs - self.x_part(ax)
        return c.reshape(xs.shape) - self._pairs_t(xs, ax)

    def velocity(self, b1, b2, x, ax):
        """v of (1) for the far-field solution x: the v-part of Pc^-1 ([b1; b2] - (A - Pc) [x; 0])."""
        if self.kind == "self":
            return self.solve(b1 - ax, b2)[1]
        k = self.k
        return self.s0.solve(b2 - self.r0(b1 - ax)[:k] - x[:k])


@dataclass
class SolveLog:
    """Iterations (Krylov dimension summed over restarts) and final relative residual of each
    right-hand side solved, in order; ``products``: batched far-field operator applications."""

    iterations: list = field(default_factory=list)
    residuals: list = field(default_factory=list)
    products: int = 0

    def add(self, its, res):
        self.iterations.extend(int(i) for i in np.atleast_1d(its))
        self.residuals.extend(float(r) for r in np.atleast_1d(res))

    @property
    def solves(self) -> int:
        return len(self.iterations)


class IterativeSystem:
    """The SD resistance problem of one configuration solved iteratively (module docstring), with
    the interface of :class:`.solve.System` that :func:`.contact.solve_contacts`,
    :func:`.solve.result` and :class:`.simulate.Model` use: ``n``, ``shear_rate``, ``pairs``,
    ``far``, ``v_shear``, ``response(f)`` (K f, K = R_FU^-1; one iterative solve per column, in
    lockstep), ``velocities(f)``, ``stresslets(v, f)``.

    far_field: "ewald" (far field through ``operator``) or "none" (lubrication only: the exact
    sparse direct :class:`.sparse.LubricationSystem`, no iteration). operator: "dense"
    (:class:`DenseMobility`, default), "fast" (``farfield_fast.MobilityOperator``) or a factory
    (pos, box, gamma, tol) -> operator; ``far``: a :class:`FarOperator` to reuse instead.
    solver_tol: relative tolerance of the preconditioned residual of every solve; x0: a previous
    solution's far-field forces (``warm_start`` of another system) to start the shear solve from.
    ``log``: iterations and residuals of every solve. Non-convergence raises
    :class:`SolverNotConverged`. preconditioner: "self" or "pairs" (:class:`Preconditioner`); it
    also sets the near-field response K0 = S0^-1 of :meth:`near_response`.
    """

    method = "iterative"

    def __init__(self, pos, box, gamma, *, far_field="ewald", lub_cutoff=DEFAULT_CUTOFF, tol=1e-8,
                 k0="spheres", shear_rate=1.0, setup=None, far=None, operator=None,
                 solver_tol=DEFAULT_SOLVER_TOL, x0=None, restart=50, max_iter=500, near=None,
                 preconditioner="self"):
        if far_field not in FAR_FIELDS:
            raise InputError(f"far_field must be one of {FAR_FIELDS}, got {far_field!r}")
        if not (0.0 < solver_tol < 1.0):
            raise InputError(f"solver_tol must be in (0, 1), got {solver_tol}")
        pos = np.ascontiguousarray(pos, dtype=float)
        n = pos.shape[0]
        self.n, self.k, self.far_field = n, 3 * n, far_field
        self.shear_rate = float(shear_rate)
        self.solver_tol, self.restart, self.max_iter = float(solver_tol), int(restart), int(max_iter)
        self.near = near if near is not None else NearField(pos, box, gamma, lub_cutoff)
        self.pairs = self.near.pairs
        self.y = strain_column(n, self.shear_rate)
        self.log = SolveLog()
        self._cache = {}
        self._latest = None
        if far_field == "none":
            self._lub = LubricationSystem(pos, box, gamma, shear_rate=shear_rate, near=self.near)
            self.far = None
            self.v_shear = self._lub.v_shear
            self.x_shear = None
            return
        self._lub = None
        self.far = far if far is not None else FarOperator.build(pos, box, gamma, tol=tol, k0=k0, setup=setup,
                                                                 operator=operator)
        self.pc = Preconditioner(self.near, self.far.m0, preconditioner)
        self._b1 = np.concatenate([np.zeros(self.k), self.y])
        self._b2_shear = -(self.near.L_FE @ self.y)
        x, v = self._solve(self._b1, self._b2_shear, x0, "shear solve")
        self.x_shear, self.v_shear = x, v

    # ---------------------------------------------------------------------------------------
    @property
    def warm_start(self):
        """The far-field forces of the shear solve (6N): ``x0`` for the next configuration."""
        return None if self.x_shear is None else self.x_shear.copy()

    def _matvec(self, xs):
        """(T X, A X) for X (6N, m) (:meth:`Preconditioner.matvec`)."""
        self.log.products += 1
        return self.pc.matvec(xs, _apply(self.far.op, xs))

    def _solve(self, b1, b2, x0, what):
        """x, v of (1) for right-hand sides b1 (6N[, m]), b2 (3N[, m])."""
        c, _ = self.pc.solve(b1, b2)
        x, ax, its, res = gmres(self._matvec, lambda xs, axs: self.pc.residual(c, xs, axs),
                                c, x0, tol=self.solver_tol, restart=self.restart, max_iter=self.max_iter,
                                what=f"SD {what} (N = {self.n})")
        self.log.add(its, res)
        return x, self.pc.velocity(b1, b2, x, ax)

    def _remember(self, f, x, v):
        if len(self._cache) >= 8:
            self._cache.pop(next(iter(self._cache)))
        self._cache[np.asarray(f, dtype=float).tobytes()] = (x, v)

    # ---------------------------------------------------------------------------------------
    def response(self, f) -> np.ndarray:
        """The velocity response K f (3N,) or (3N, m), K = R_FU^-1: one iterative solve per
        column (right-hand sides in lockstep batches), cost ~ m x iterations operator products."""
        f = np.asarray(f, dtype=float)
        if self._lub is not None:
            return self._lub.response(f)
        if f.ndim == 1:
            return self._solve(np.zeros(2 * self.k), f, None, "response")[1]
        out = np.empty_like(f)
        per = 8.0 * 2 * self.k * (self.restart + 2) * 2
        chunk = max(1, int(BATCH_BYTES // per))
        for s in range(0, f.shape[1], chunk):
            fs = f[:, s:s + chunk]
            out[:, s:s + chunk] = self._solve(np.zeros((2 * self.k, fs.shape[1])), fs, None, "response")[1]
        return out

    def near_response(self, f) -> np.ndarray:
        """K0 f with K0 = S0^-1 (the preconditioner's sparse factor: lubrication plus the periodic
        self resistance), the near-field part of :meth:`response` that the scalable contact solve
        uses (:func:`.contact._splitting`); with ``far_field = "none"`` the exact response."""
        if self._lub is not None:
            return self._lub.response(f)
        return self.pc.s0.solve(np.asarray(f, dtype=float))

    def near_response_columns(self, f) -> np.ndarray:
        """:meth:`near_response` of f (3N, q) by :meth:`.sparse.SparseFactor.solve_columns`."""
        if self._lub is not None:
            return self._lub.near_response_columns(f)
        return self.pc.s0.solve_columns(f)

    def velocities(self, f=None) -> np.ndarray:
        """Disturbance velocities v of the balance with generalised force f (the shear solve if
        f is None or zero; otherwise one solve, warm-started from the shear solution)."""
        if f is None:
            return self.v_shear
        f = np.asarray(f, dtype=float)
        if self._lub is not None:
            return self._lub.velocities(f)
        if not np.any(f):
            return self.v_shear
        hit = self._cache.get(f.tobytes())
        if hit is not None:
            return hit[1]
        # warm start: the latest solve with a force (the contact iterations' previous forces, close
        # to these), else the shear solve
        x, v = self._solve(self._b1, self._b2_shear + f, self._latest if self._latest is not None else self.x_shear,
                           "solve")
        self._remember(f, x, v)
        self._latest = x
        return v

    def stresslets(self, v, f) -> np.ndarray:
        """Far-field-sign stresslets S (3N) of the solution v of the balance with force f:
        S = S_inf + L_SU v + L_SE y, S_inf from the solve that gave v (cached), or else from
        M_ES S_inf = y - M_EF F_inf with F_inf = f - L_FU v - L_FE y (an inner iterative solve)."""
        v = np.asarray(v, dtype=float)
        f = np.zeros(self.k) if f is None else np.asarray(f, dtype=float)
        if self._lub is not None:
            return self._lub.stresslets(v, f)
        near, y, k = self.near, self.y, self.k
        hit = (self.x_shear, self.v_shear) if not np.any(f) else self._cache.get(f.tobytes())
        if hit is not None and (hit[1] is v or np.array_equal(hit[1], v)):
            s_inf = hit[0][k:]
        else:
            s_inf = self._stresslet_solve(f - near.L_FU @ v - near.L_FE @ y)
        return s_inf + near.L_SU @ v + near.L_SE @ y

    def _stresslet_solve(self, f_inf):
        """S_inf with M_ES S_inf = y - M_EF F_inf (GMRES preconditioned by the self S-S block)."""
        k = self.k
        op = self.far.op
        pad = np.zeros(2 * k)
        pad[:k] = f_inf
        rhs = self.y - _apply(op, pad)[k:]
        inv_ss = np.linalg.inv(self.far.m0[3:, 3:])
        idx = 3 * np.arange(self.n)[:, None] + np.arange(3)[None, :]
        prec = _BlockDiagonal(inv_ss, idx)

        def matvec(s):
            self.log.products += 1
            full = np.zeros((2 * k,) + s.shape[1:])
            full[k:] = s
            t = prec(_apply(op, full)[k:])
            return t, t

        c = prec(rhs)
        s, _, its, res = gmres(matvec, lambda xs, ts: c.reshape(xs.shape) - ts, c, None, tol=self.solver_tol,
                               restart=self.restart, max_iter=self.max_iter,
                               what=f"SD stresslet solve (N = {self.n})")
        self.log.add(its, res)
        return s


def iterations_summary(log: SolveLog) -> dict:
    """Mean and largest iteration count, number of right-hand sides, products."""
    its = np.asarray(log.iterations, dtype=float)
    return {"solves": log.solves, "mean": float(its.mean()) if its.size else math.nan,
            "max": int(its.max()) if its.size else 0, "products": log.products}
