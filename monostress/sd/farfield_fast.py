"""Matrix-free far-field grand mobility of the periodic monolayer: y = M_inf x in O(N log N).

The operator is the one of :func:`.farfield.grand_mobility` (the same unknowns, layouts, k = 0
convention and sign conventions; ``docs/sd_farfield.md``), applied without forming the
6N x 6N matrix:

    M = M_real + M_recip + (constants),

* ``M_real``: the real-space Ewald sum with a splitting parameter xi independent of the cell
  (so the cut-off rc = p/xi is a few radii), over a Lees-Edwards cell list in skew
  coordinates; its 6 x 6 pair blocks (the same screened derivatives and map W as the dense
  kernel) are stored once per configuration, O(N) of them;
* ``M_recip``: the Fourier sum over k != 0 by a spectral-Ewald (Gaussian-window) method on a
  uniform grid in the skew coordinates of the sheared cell: spread, real FFT, multiply by the
  6 x 6 Fourier kernel of the z = 0 plane divided by the squared window transform, inverse FFT,
  interpolate;
* the constants: the k = 0 correction and the k = 0 convention (rank one in the net force)
  and the self terms, O(N).

Accuracy: ``tol`` as ``ewald_tol``; the real-space cut-off, the grid and the window support
follow from it (:func:`fast_setup`, ``docs/sd_scale.md`` section 5). The result is
independent of xi to that tolerance.

```python
from monostress.sd.farfield_fast import MobilityOperator
op = MobilityOperator(pos, L, gamma, tol=1e-8)     # set-up per configuration: O(N log N)
y = op.apply(x)                                     # == grand_mobility(pos, L, gamma) @ x
A = op.as_linear_operator()                          # scipy.sparse.linalg.LinearOperator
```

Derivation, error control and timings: ``docs/sd_scale.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.fft

from ..errors import InputError
from . import _pme_kernels as _pk
from . import farfield as ff
from .lattice import reduce_strain

PI = math.pi

#: Default splitting parameter xi = DEFAULT_XI_FACTOR * sqrt(N/A) (balances the real-space
#: work, ~ density * rc^2 per sphere, against the grid points per sphere, ~ (xi)^2 / density;
#: the apply is flat to +-5 % over 0.7 ... 1.1 sqrt(N/A), and construction and memory fall as
#: xi^-2, hence the upper end: docs/sd_scale.md section 6).
DEFAULT_XI_FACTOR = 1.1
#: Window shape: m = WINDOW_SHAPE * sqrt(pi P), truncation e^(-m^2/2) (docs/sd_scale.md
#: section 3, after Lindbo & Tornberg 2011); the window-error fit below is made at this value.
WINDOW_SHAPE = 0.9


#: Fitted window error (max norm, relative to max|x|/(6 pi)) at WINDOW_SHAPE = 0.9:
#: ln err = c0 + c1 P + c2 eta + c3 P eta (docs/sd_scale.md section 5, eq. 5.1; 360 measurements,
#: P = 9 ... 23, eta = 0.1 ... 0.75, residual standard deviation 0.78, largest 2.08).
WINDOW_ERROR_FIT = (3.41, -1.787, -7.84, 1.124)
#: Safety margin added to the fitted ln err (a factor e^2 = 7.4).
WINDOW_ERROR_MARGIN = 2.0
#: Largest eta used (the fit's range).
ETA_MAX = 0.7
#: Relative costs of the two halves of the Fourier part (ms per unit, one core): spreading and
#: interpolation COST_SPREAD * N P^2, FFTs and kernel COST_FFT * m^2 (log2 m + 1.5); measured on
#: this machine (docs/sd_scale.md section 5); they only choose between grids of equal accuracy.
COST_SPREAD = 5.4e-6
COST_FFT = 1.2e-5


def window_error(p: int, eta: float) -> float:
    """The fitted window error (with the margin) for support p and eta (:data:`WINDOW_ERROR_FIT`)."""
    c0, c1, c2, c3 = WINDOW_ERROR_FIT
    return math.exp(c0 + c1 * p + c2 * eta + c3 * p * eta + WINDOW_ERROR_MARGIN)


def window_and_grid(tol: float, kc: float, box: float, gamma: float, xi: float, n: int) -> tuple[int, int, float]:
    """(P, m, eta_max): the window support and grid of least estimated cost whose window error
    (:func:`window_error`) is <= tol/2 and whose Nyquist parallelogram contains |k| < kc.

    For each P = 8 ... 32 the largest eta allowed by the error fit fixes the coarsest grid
    spacing, h = m_shape sqrt(eta)/(xi P) (eta = xi^2 P^2 h^2 / m_shape^2); the grid also
    needs m >= kc L sqrt(1 + gamma^2)/pi (the parallelogram |m1|, |m2| <= m/2 of the sheared
    reciprocal lattice holds the disc |k| < kc) and m >= P. m is rounded up to a fast FFT
    length. The cost model is :data:`COST_SPREAD`, :data:`COST_FFT`."""
    c0, c1, c2, c3 = WINDOW_ERROR_FIT
    target = math.log(0.5 * tol) - WINDOW_ERROR_MARGIN
    need_k = kc * box * math.sqrt(1.0 + gamma * gamma) / PI
    best = None
    for p in range(8, 33):
        rhs = target - c0 - c1 * p
        slope = c2 + c3 * p
        if slope <= 0:
            continue
        eta = min(rhs / slope, ETA_MAX)
        if eta <= 0.05:
            continue
        shape = WINDOW_SHAPE * math.sqrt(PI * p)
        h_max = shape * math.sqrt(eta) / (xi * p)
        m = int(scipy.fft.next_fast_len(int(math.ceil(max(need_k, box / h_max, float(p)))), real=True))
        cost = COST_SPREAD * n * p * p + COST_FFT * m * m * (math.log2(m) + 1.5)
        if best is None or cost < best[0]:
            best = (cost, p, m, eta)
    if best is None:
        raise InputError(f"tol = {tol} is below what the window fit covers (P <= 32)")
    return best[1], best[2], best[3]


@dataclass(frozen=True)
class FastSetup:
    """Everything of the matrix-free operator that does not depend on the positions.

    Depends on (L, gamma, tol, xi, density): rebuild it when the strain changes (the kernel
    table lives on the sheared reciprocal lattice)."""

    box: float
    gamma: float  # reduced to [-1/2, 1/2)
    tol: float
    xi: float
    p: float  # xi rc
    rc: float  # real-space cut-off
    kc: float  # reciprocal cut-off that the grid must resolve (2 xi p_fourier)
    m: int  # grid points per direction (skew grid m x m)
    support: int  # window stencil P (points per direction)
    alpha: float  # window exp(-alpha r^2)
    table: np.ndarray  # (m, m//2 + 1, 21) kernel / window^2, scaled
    const_block: np.ndarray  # (6, 6) multiplies sum_b q_b (k = 0 correction and convention)
    self_block: np.ndarray  # (6, 6) multiplies q_a (self mobilities, smooth part at 0)
    ncell: int  # cells per direction of the real-space cell list

    @property
    def area(self) -> float:
        return self.box * self.box

    @property
    def eta(self) -> float:
        """Lindbo-Tornberg eta = 2 xi^2 / alpha (the share of the Gaussian given to the windows)."""
        return 2.0 * self.xi * self.xi / self.alpha


def default_xi(n: int, box: float) -> float:
    """The default splitting parameter DEFAULT_XI_FACTOR sqrt(N/A): set by the density only."""
    return DEFAULT_XI_FACTOR * math.sqrt(n / (box * box))


def tail_estimates(p: float, density: float, xi: float) -> tuple[float, float]:
    """Estimated max-norm errors (relative to max|x|/(6 pi)) of the real-space sum stopped at
    rc = p/xi and of the Fourier sum stopped at kc = 2 xi p.

    The tails of :func:`.farfield.truncation_estimate` (docs/sd_farfield.md section 4), with the
    real-space image density 1/A of one matrix entry replaced by the density of sources N/A
    (the real-space truncation of a product M x, every source in phase: the worst case); the
    Fourier tails are those of one entry (docs/sd_scale.md section 5, point 2)."""
    ep = math.exp(-p * p)
    real = np.empty(27)
    rec = np.empty(27)
    for j, o in enumerate(ff._ORDER):
        po = p ** (o - 2.0)
        if j < 15:
            real[j] = math.sqrt(PI) * density * 2.0 ** o * xi ** (o - 1.0) * po
            rec[j] = (2 * xi) ** (o + 1) * po / (2 * math.sqrt(PI))
        else:
            real[j] = math.sqrt(PI) * density * 2.0 ** (o - 1) * xi ** (o - 3.0) * po
            rec[j] = (2 * xi) ** o * po / (2 * math.sqrt(PI) * xi)
    w = np.abs(ff.block_map())
    return float(np.max(w @ real) * 6 * PI * ep), float(np.max(w @ rec) * 6 * PI * ep)


@lru_cache(maxsize=64)
def cutoff_parameters(tol: float, density: float, xi: float) -> tuple[float, float]:
    """(p_real, p_fourier): the smallest p (bisection, to 1e-3) with each estimate of
    :func:`tail_estimates` <= tol / 4."""
    out = []
    for part in (0, 1):
        lo, hi = 1.0, 12.0
        while hi - lo > 1e-3:
            mid = 0.5 * (lo + hi)
            if tail_estimates(mid, density, xi)[part] > 0.25 * tol:
                lo = mid
            else:
                hi = mid
        out.append(hi)
    return out[0], out[1]


def _make_fast_setup(box: float, gamma: float, tol: float, xi: float, n: int) -> FastSetup:
    area = box * box
    density = n / area
    p, pk = cutoff_parameters(tol, density, xi)
    rc, kc = p / xi, 2.0 * xi * pk
    sup, m, _ = window_and_grid(tol, kc, box, gamma, xi, n)
    shape = WINDOW_SHAPE * math.sqrt(PI * sup)
    h = box / m
    alpha = 2.0 * shape * shape / (sup * sup * h * h)
    w0 = alpha / PI
    scale = w0 * w0 * area / (m * m)
    table = _pk.kernel_table(m, box, gamma, xi, alpha, scale)
    w = ff.block_map()
    const, self_const = ff._constants(box, xi)
    cblk = (w @ const).reshape(6, 6)
    sblk = (w @ self_const).reshape(6, 6) + np.diag(ff.SELF_MOBILITY)
    ncell = max(1, int(2.0 * box / rc))
    for arr in (table, cblk, sblk):
        arr.setflags(write=False)
    return FastSetup(box, gamma, tol, xi, p, rc, kc, m, sup, alpha, table, cblk, sblk, ncell)


@lru_cache(maxsize=4)  # a table is m^2 * 84 bytes (5 MB at N = 4096)
def _fast_setup_cached(box, gamma, tol, xi, n):
    return _make_fast_setup(box, gamma, tol, xi, n)


def fast_setup(box: float, gamma: float, tol: float = 1e-8, xi: float | None = None,
               n: int = 1) -> FastSetup:
    """Set-up of :class:`MobilityOperator` for cell side ``box``, strain ``gamma``, tolerance
    ``tol`` and ``n`` spheres per cell (cached on these).

    xi defaults to :func:`default_xi` (depends on the density n/L^2 only). rc = p_real/xi and
    kc = 2 xi p_fourier from :func:`cutoff_parameters` (tol/4 each); the window support P and
    the grid m from :func:`window_and_grid` (tol/2); docs/sd_scale.md section 5."""
    box = ff.check_cell_args(box, gamma, tol)
    if n < 1:
        raise InputError(f"n must be >= 1, got {n}")
    x = default_xi(n, box) if xi is None else float(xi)
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"splitting parameter xi must be finite and > 0, got {xi}")
    return _fast_setup_cached(box, reduce_strain(float(gamma)), float(tol), x, int(n))


def skew_coordinates(pos: np.ndarray, box: float, gamma: float) -> np.ndarray:
    """Skew coordinates u = ((x - gamma y)/L, y/L) of the centres, wrapped into [0, 1)^2."""
    u = np.empty_like(pos)
    u[:, 1] = pos[:, 1] / box
    u[:, 0] = pos[:, 0] / box - gamma * u[:, 1]
    u -= np.floor(u)
    u[u >= 1.0] = 0.0  # -tiny - floor(-tiny) rounds to 1
    return np.ascontiguousarray(u)


class MobilityOperator:
    """y = M_inf x for the far-field grand mobility of :func:`.farfield.grand_mobility`,
    without the matrix.

    positions (N, 2), box L, gamma (any value; reduced), tol (as ``ewald_tol``), xi
    (default :func:`default_xi`), layout ``"blocks"`` or ``"particles"`` and k0 ``"spheres"``
    or ``"points"`` exactly as in grand_mobility; ``setup`` a :func:`fast_setup` to reuse
    (then box, gamma, tol and xi are ignored). Construction sorts the centres into cells,
    stores the real-space pair blocks (O(N) memory) and the window weights; each
    :meth:`apply` then costs two O(N) sparse passes, 12 real FFTs of the m x m grid and the
    spreading/interpolation, O(N P^2). An operator keeps its FFT work arrays: one instance
    must not be applied from two threads at once.
    """

    def __init__(self, positions, box: float, gamma: float = 0.0, tol: float = 1e-8,
                 xi: float | None = None, layout: str = "blocks", k0: str = "spheres",
                 setup: FastSetup | None = None):
        pos = ff._check_positions(positions)
        n = pos.shape[0]
        st = setup if setup is not None else fast_setup(float(box), float(gamma), float(tol), xi, n)
        self.setup = st
        self.n = n
        self.layout = layout
        self.k0 = k0
        self._idx = ff._layout_index(n, layout)
        shift = ff._k0_shift(k0) / st.area
        cblk = st.const_block.copy()
        cblk[0, 0] += shift
        cblk[1, 1] += shift
        self._const = cblk
        u = skew_coordinates(pos, st.box, st.gamma)
        self._u = u
        # real space: cell list, pair blocks
        start, order = _pk.cell_sort(u, st.ncell)
        wc = ff._block_coefficients()
        # one pass into an estimated capacity (N (N + 1) pi rc^2 / (2A) pairs, +15 %); a second
        # pass only if the estimate was short
        cap = int(1.15 * n * (n + 1) * PI * st.rc * st.rc / (2.0 * st.area)) + 16
        while True:
            pa = np.empty(cap, dtype=np.int64)
            pb = np.empty(cap, dtype=np.int64)
            blocks = np.empty((cap, _pk.NSTORED))
            cnt = _pk.real_pairs(u, st.box, st.gamma, st.xi, st.rc, st.ncell, start, order, wc, pa, pb, blocks)
            if cnt < 0:
                raise InputError(ff._COINCIDE)
            if cnt <= cap:
                break
            cap = cnt
        pa, pb, blocks = pa[:cnt], pb[:cnt], blocks[:cnt]
        if not np.all(np.isfinite(blocks)):
            raise InputError(ff._COINCIDE)
        self._pa, self._pb, self._blocks = pa, pb, blocks
        # reciprocal space: window weights
        h = st.box / st.m
        self._j20, self._j10, self._w = _pk.window_weights(u, st.m, st.support, st.gamma,
                                                          st.alpha * h * h)
        # work arrays of apply_reciprocal (so an apply allocates only O(N))
        self._grid = np.empty((6, st.m, st.m))
        self._spec = np.empty((6, st.m, st.m // 2 + 1), dtype=complex)

    @property
    def shape(self) -> tuple[int, int]:
        return (6 * self.n, 6 * self.n)

    @property
    def dtype(self):
        return np.dtype(float)

    @property
    def npairs(self) -> int:
        """Stored real-space pair blocks (a diagnostic)."""
        return int(self._pa.size)

    def _to_particles(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (6 * self.n,):
            raise InputError(f"x must have shape ({6 * self.n},), got {x.shape}")
        return np.ascontiguousarray(x[self._idx])

    def _from_particles(self, y: np.ndarray) -> np.ndarray:
        out = np.empty(6 * self.n)
        out[self._idx] = y
        return out

    def apply_real(self, q: np.ndarray) -> np.ndarray:
        """The real-space part on per-particle data q (N, 6) -> (N, 6)."""
        y = np.zeros((self.n, 6))
        _pk.real_apply(self._pa, self._pb, self._blocks, q, y)
        return y

    def apply_reciprocal(self, q: np.ndarray) -> np.ndarray:
        """The k != 0 Fourier part on per-particle data q (N, 6) -> (N, 6)."""
        st = self.setup
        grid, spec = self._grid, self._spec
        grid.fill(0.0)
        _pk.spread(self._j20, self._j10, self._w, q, grid)
        # the real 2D FFT as two in-place passes (numpy's pocketfft; grid indexed [c, j2, j1])
        np.fft.rfft(grid, axis=2, out=spec)
        np.fft.fft(spec, axis=1, out=spec)
        _pk.kernel_apply(spec, st.table)
        np.fft.ifft(spec, axis=1, out=spec)
        np.fft.irfft(spec, n=st.m, axis=2, out=grid)
        y = np.zeros((self.n, 6))
        _pk.interpolate(self._j20, self._j10, self._w, grid, y)
        return y

    def apply(self, x) -> np.ndarray:
        """y = M x, x and y of length 6N in the operator's layout."""
        q = self._to_particles(x)
        y = self.apply_real(q)
        y += self.apply_reciprocal(q)
        y += q @ self.setup.self_block.T
        y += self._const @ q.sum(axis=0)
        return self._from_particles(y)

    matvec = apply

    def __matmul__(self, x):
        x = np.asarray(x)
        if x.ndim == 2:
            return np.stack([self.apply(col) for col in x.T], axis=1)
        return self.apply(x)

    def as_linear_operator(self):
        """This operator as a :class:`scipy.sparse.linalg.LinearOperator` (symmetric)."""
        from scipy.sparse.linalg import LinearOperator

        return LinearOperator(self.shape, matvec=self.apply, rmatvec=self.apply, dtype=float)
