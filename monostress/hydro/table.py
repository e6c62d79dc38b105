"""Fast evaluation tables of every two-sphere function, built once and cached.

Near contact every function is smooth in ``u = ln(xi)`` once the 1/xi pole of X^A, X^G, X^M is
taken out (those six scalars are tabulated as ``xi * X``): log singularities are linear in u and
the regular terms are entire in it. The table is therefore piecewise Chebyshev in u on equal
panels from ``gap_min`` up to ``s_max``, built from the direct evaluation of
:mod:`.functions`, and above ``s_max`` every function is its exact far-field power series in
``t = 2/s`` (:func:`.functions.far_series`). Both pieces are evaluated by the numba kernels
below, which are what the Stokesian Dynamics inner loop calls (docs/hydro.md section 4; the
accuracy of the default :class:`TableSpec` against the direct evaluation is measured in
section 5, its cost in section 6).

The table is keyed by a hash of its specification, of the shipped coefficient file and of
``TABLE_VERSION``, and cached through a :class:`monostress.cache.DiskCache` (by default
``$MONOSTRESS_CACHE_DIR``, else ``~/.cache/monostress``); a cache that cannot be written is
simply skipped. This is the only file the physics packages write, and only through that object.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from functools import lru_cache
from importlib import resources

import numba
import numpy as np

from .. import _kernel_cache
from ..cache import DiskCache, default_cache, default_cache_key
from .functions import ALL_OUTPUTS, evaluate, far_series
from .series import DATA_FILE

_kernel_cache.install()   # compiled kernels are reused only while every kernel module is unchanged

TABLE_VERSION = 1
#: Scalars with a 1/xi pole at contact: tabulated as xi * X.
POLE_OUTPUTS = ("XA11", "XA12", "XG11", "XG12", "XM11", "XM12")


@dataclass(frozen=True)
class TableSpec:
    """Resolution of an evaluation table (every field is part of the cache key); the defaults'
    accuracy: docs/hydro.md section 5."""

    gap_min: float = 1e-20  # smallest tabulated gap (below: direct evaluation)
    s_max: float = 50.0  # table range ends at s = s_max; far series beyond
    panel: float = 0.25  # panel width in u = ln(gap)
    degree: int = 9  # Chebyshev degree per panel
    far_order: int = 24  # far-field series order in t = 2/s (t < 0.04 there)
    series_order: int | None = None  # truncate the shipped twin-multipole series (None = all)

    def key(self) -> str:
        data = resources.files("monostress.hydro").joinpath("data", DATA_FILE).read_bytes()
        blob = json.dumps({"spec": asdict(self), "v": TABLE_VERSION,
                           "data": hashlib.sha256(data).hexdigest()}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class HydroTable:
    spec: TableSpec
    names: tuple[str, ...]
    coef: np.ndarray  # (panels, functions, degree + 1) Chebyshev coefficients
    u0: float
    inv_du: float
    pole: np.ndarray  # (functions,) 1.0 where the table holds xi * X
    far: np.ndarray  # (functions, far_order + 1) series coefficients in t

    @property
    def arrays(self) -> tuple:
        """The arrays the numba kernels take, in order: coef, u0, inv_du, pole, far, s_max."""
        return (self.coef, self.u0, self.inv_du, self.pole, self.far, self.spec.s_max)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def evaluate(self, gap, names=None) -> dict[str, np.ndarray]:
        """All (or the named) functions at surface gaps ``gap = s - 2`` (any shape)."""
        g = np.asarray(gap, dtype=float)
        flat = np.ascontiguousarray(g.ravel())
        if not np.all(np.isfinite(flat)) or np.any(flat <= 0):
            raise ValueError("gap = s - 2 must be finite and > 0")
        out = np.empty((flat.size, len(self.names)))
        eval_points(flat, *self.arrays, out)
        low = flat < self.spec.gap_min
        if low.any():  # below the table: direct evaluation (slow, exact)
            direct = evaluate(flat[low], self.names, self.spec.series_order)
            for j, n in enumerate(self.names):
                out[low, j] = direct[n]
        sel = self.names if names is None else tuple(names)
        return {n: out[:, self.index(n)].reshape(g.shape) for n in sel}


def build(spec: TableSpec = TableSpec()) -> HydroTable:
    """Build a table from the direct evaluation (about a second)."""
    names = ALL_OUTPUTS
    u0 = float(np.log(spec.gap_min))
    u1 = float(np.log(spec.s_max - 2.0))
    npan = int(np.ceil((u1 - u0) / spec.panel))
    du = (u1 - u0) / npan
    n = spec.degree + 1
    y = np.cos(np.pi * (np.arange(n) + 0.5) / n)  # Chebyshev nodes of the first kind
    u = u0 + (np.arange(npan)[:, None] + 0.5 * (y[None, :] + 1.0)) * du
    xi = np.exp(u).ravel()
    vals = evaluate(xi, names, spec.series_order)
    pole = np.array([1.0 if nm in POLE_OUTPUTS else 0.0 for nm in names])
    v = np.stack([vals[nm] * (xi if p else 1.0) for nm, p in zip(names, pole)], axis=-1)
    v = v.reshape(npan, n, len(names))
    tk = np.cos(np.arange(n)[:, None] * np.arccos(y)[None, :])  # T_k(y_j)
    coef = np.einsum("kj,pjf->pfk", tk, v) * (2.0 / n)
    coef[:, :, 0] *= 0.5
    fs = far_series(spec.far_order)
    far = np.stack([fs[nm].c for nm in names])
    return HydroTable(spec, names, np.ascontiguousarray(coef), u0, 1.0 / du, pole, far)


def get_table(spec: TableSpec = TableSpec(), cache: DiskCache | None = None) -> HydroTable:
    """The table for ``spec``: from memory, else from ``cache`` (default: :func:`default_cache`),
    else built (and saved there)."""
    if cache is None:   # the default cache, looked up once per location (a run asks every evaluation)
        return _default_table(spec, default_cache_key())
    return _get_table(spec, cache)


@lru_cache(maxsize=8)
def _default_table(spec: TableSpec, _location: str) -> HydroTable:
    return _get_table(spec, default_cache())


@lru_cache(maxsize=8)
def _get_table(spec: TableSpec, cache: DiskCache) -> HydroTable:
    name = f"hydro_table_{spec.key()}"
    z = cache.load(name)
    if z is not None and "names" in z and tuple(z["names"].tolist()) == ALL_OUTPUTS:
        try:
            return HydroTable(spec, ALL_OUTPUTS, z["coef"], float(z["u0"]), float(z["inv_du"]), z["pole"], z["far"])
        except (KeyError, ValueError, TypeError):
            pass  # a foreign file under our name: rebuild
    tab = build(spec)
    cache.save(name, {"names": np.array(tab.names), "coef": tab.coef, "u0": np.array(tab.u0),
                      "inv_du": np.array(tab.inv_du), "pole": tab.pole, "far": tab.far})
    return tab


def forget_tables() -> None:
    """Drop the tables held in memory (the next :func:`get_table` reads its cache or rebuilds)."""
    _get_table.cache_clear()
    _default_table.cache_clear()


# --------------------------------------------------------------------------------------------
# numba kernels
# --------------------------------------------------------------------------------------------
@numba.njit(cache=True, fastmath=False)
def eval_point(gap, coef, u0, inv_du, pole, far, s_max, out, tk):
    """The first ``len(out)`` functions (all of them for an ``out`` as long as the table has
    functions) at one gap into ``out``; ``tk`` is a scratch array of length degree + 1
    (allocated once by the caller).

    Gaps below the table's first panel are clamped to it (the Python wrapper evaluates those
    directly); callers in compiled code keep gaps above ``gap_min``.
    """
    nf = out.shape[0]
    s = 2.0 + gap
    if s > s_max:
        t = 2.0 / s
        nk = far.shape[1]
        for f in range(nf):
            acc = 0.0
            for k in range(nk - 1, -1, -1):
                acc = acc * t + far[f, k]
            out[f] = acc
        return
    x = (np.log(gap) - u0) * inv_du
    npan = coef.shape[0]
    p = int(np.floor(x))
    if p < 0:
        p = 0
        x = 0.0
    elif p >= npan:
        p = npan - 1
        x = float(npan)
    y = 2.0 * (x - p) - 1.0
    nk = coef.shape[2]
    tk[0] = 1.0
    if nk > 1:
        tk[1] = y
    for k in range(2, nk):
        tk[k] = 2.0 * y * tk[k - 1] - tk[k - 2]
    for f in range(nf):
        acc = 0.0
        for k in range(nk):
            acc += coef[p, f, k] * tk[k]
        if pole[f] != 0.0:
            acc /= gap
        out[f] = acc


@numba.njit(cache=True)
def eval_points(gaps, coef, u0, inv_du, pole, far, s_max, out):
    """``eval_point`` over an array of gaps into ``out[i, :]``."""
    tk = np.empty(coef.shape[2])
    for i in range(gaps.size):
        eval_point(gaps[i], coef, u0, inv_du, pole, far, s_max, out[i], tk)
