"""The kind registry: what a study can run.

A *kind* is one computation the study tool can sweep: it declares its parameters (name, type,
allowed range, default), its numerical settings, a model version, the function that computes one
run, an optional kind-level validator, and the extra tables a run may write beside its one-row
``summary``. The study tool (config, plan, store, executors, CLI) knows nothing else about the
physics.

Built-in kinds: ``dilute`` (:mod:`monostress.dilute`, imported lazily so that the study tool
loads without it). More kinds are added with :func:`register_kind`; a module that registers kinds
can be named in the environment variable ``MONOSTRESS_PLUGINS`` (comma-separated module names),
which the registry imports on first use, so that a fresh process (``monostress sweep`` started
from a test, say) sees them too.
"""

from __future__ import annotations

import difflib
import importlib
import math
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import InputError

PLUGIN_ENV = "MONOSTRESS_PLUGINS"

#: Python types a parameter or setting may have, and their names in messages.
TYPES: dict[type, str] = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Default of a parameter that must be given in every config.
REQUIRED: Any = _Required()


def canonical_float(x: float) -> float:
    """The float a study stores and hashes: rounded to 15 significant digits (every decimal of at
    most 15 digits survives a round trip through a double), so that ``10**-3.0`` from a logspace
    and the literal ``1e-3`` are the same run; ``-0.0`` becomes ``0.0``; ``inf`` stays."""
    x = float(x)
    if math.isnan(x):
        raise ValueError("nan is not a valid parameter value")
    if math.isinf(x):
        return x
    return float(f"{x:.15g}") + 0.0


@dataclass(frozen=True)
class Param:
    """One parameter or numerical setting of a kind.

    ``lo``/``hi`` bound the value (``None``: unbounded); ``lo_open``/``hi_open`` say whether the
    end itself is excluded. ``math.inf`` is allowed only for a float whose ``hi`` is ``math.inf``
    with a closed end (e.g. the friction coefficient, ``0 <= nu <= inf``).
    """

    name: str
    type: type = float
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    default: Any = REQUIRED
    help: str = ""
    choices: tuple = ()   # the allowed values of a string parameter (empty: any string)

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise TypeError(f"Param {self.name!r}: type must be one of {[t.__name__ for t in TYPES]}")

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def describe_range(self) -> str:
        """``0 < zeta < 1``, ``nu >= 0``, ``0 <= nu <= inf``; empty when unbounded."""
        def num(v):
            return "inf" if v == math.inf else ("-inf" if v == -math.inf else f"{v:g}")
        lo_op = "<" if self.lo_open else "<="
        hi_op = "<" if self.hi_open else "<="
        if self.lo is not None and self.hi is not None:
            return f"{num(self.lo)} {lo_op} {self.name} {hi_op} {num(self.hi)}"
        if self.lo is not None:
            return f"{self.name} {'>' if self.lo_open else '>='} {num(self.lo)}"
        if self.hi is not None:
            return f"{self.name} {hi_op} {num(self.hi)}"
        return ""

    def coerce(self, value: Any) -> Any:
        """Return ``value`` converted to this parameter's type and canonical form, or raise
        ``ValueError`` with a message (without the TOML path) saying what is wrong."""
        t = self.type
        if t is float:
            if isinstance(value, str) and value.strip().lower() in ("inf", "+inf", "infinity", "-inf", "-infinity"):
                value = float(value.strip().lower().replace("infinity", "inf"))
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{value!r} is not a number (expected {TYPES[t]} for {self.name})")
            if math.isnan(value):
                raise ValueError(f"nan is not allowed for {self.name}")
            v = canonical_float(value)
        elif t is int:
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{value!r} is not an integer (expected {TYPES[t]} for {self.name})")
            v = int(value)
        elif t is bool:
            if not isinstance(value, bool):
                raise ValueError(f"{value!r} is not true or false (expected a boolean for {self.name})")
            v = value
        else:
            if not isinstance(value, str):
                raise ValueError(f"{value!r} is not a string (expected {TYPES[t]} for {self.name})")
            if self.choices and value not in self.choices:
                raise ValueError(f"{value!r} is not one of {', '.join(self.choices)}"
                                 f"{did_you_mean(value, self.choices)}")
            v = value
        if t in (float, int) and not self._in_range(v):
            rng = self.describe_range()
            raise ValueError(f"{format_value(v)} is out of range ({rng})")
        return v

    def _in_range(self, v: float) -> bool:
        if isinstance(v, float) and math.isinf(v):
            # inf is admissible only as a closed infinite end
            if v > 0:
                return self.hi == math.inf and not self.hi_open
            return self.lo == -math.inf and not self.lo_open
        if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
            return False
        if self.hi is not None and (v > self.hi or (self.hi_open and v == self.hi)):
            return False
        return True


def format_value(v: Any) -> str:
    """A value as messages show it: floats to 15 digits, inf as inf, strings quoted."""
    if isinstance(v, float):
        return "inf" if v == math.inf else ("-inf" if v == -math.inf else f"{v:.15g}")
    return repr(v) if isinstance(v, str) else str(v)


@dataclass
class RunOutput:
    """What a run function may return instead of a plain ``{name: number}`` mapping: the summary
    results plus extra tables (``{"series": DataFrame | pyarrow.Table, ...}``), each of which the
    kind must declare in :attr:`Kind.tables`."""

    results: Mapping[str, float]
    tables: Mapping[str, Any] = field(default_factory=dict)


#: A kind-level validator: called with one run's coerced parameters and resolved settings, yields
#: ``(name, message)`` pairs, where ``name`` is the offending parameter or setting.
Validator = Callable[[Mapping[str, Any], Mapping[str, Any]], Iterable[tuple[str, str]]]


@dataclass
class Kind:
    """A computation the study tool can sweep.

    Attributes:
        name: the kind's name in configs and in the store.
        params: the physical parameters (the grid axes), with types, ranges and defaults.
        run: ``run(params, settings) -> Mapping[str, float] | RunOutput``; a module-level function
            (it is sent to worker processes by reference).
        model_version: a string, or a zero-argument callable returning it (lazy import); part of
            every run's identity: bump it when the physics changes results.
        settings: the numerical settings (tolerances), a sequence of :class:`Param`, or a
            zero-argument callable returning one (lazy import).
        validate: optional kind-level validator (see :data:`Validator`), run after the per-value
            checks pass.
        advise: optional, like ``validate`` but for warnings: the points it names are outside the
            range where the model is validated but still run (``monostress sweep`` prints them).
        tables: extra tables a run may write, ``{table_name: pyarrow.Schema}`` (without the
            ``prov.run_id`` column, which the store adds).
        headline: result names ``monostress db`` shows by default.
        description: one line for ``monostress db`` and docs.
    """

    name: str
    params: tuple[Param, ...]
    run: Callable[[Mapping[str, Any], Mapping[str, Any]], Any]
    model_version: str | Callable[[], str]
    settings: tuple[Param, ...] | Callable[[], Iterable[Param]] = ()
    validate: Validator | None = None
    advise: Validator | None = None
    tables: Mapping[str, Any] = field(default_factory=dict)
    headline: tuple[str, ...] = ()
    description: str = ""
    _settings_cache: tuple[Param, ...] | None = field(default=None, init=False, repr=False, compare=False)
    _version_cache: str | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"kind {self.name!r}: duplicate parameter names {names}")
        if "summary" in self.tables:
            raise ValueError(f"kind {self.name!r}: 'summary' is the store's own table")

    def _lazy(self, what: str, get: Callable[[], Any]) -> Any:
        try:
            return get()
        except ImportError as exc:
            raise InputError(f"kind '{self.name}' cannot load its {what}: {exc} "
                             f"(is the physics module installed?)") from exc

    def resolved_settings(self) -> tuple[Param, ...]:
        """The settings as a tuple of :class:`Param` (calls the lazy loader once)."""
        if self._settings_cache is None:
            s = self.settings
            self._settings_cache = tuple(self._lazy("settings", s) if callable(s) else s)
        return self._settings_cache

    def resolved_model_version(self) -> str:
        if self._version_cache is None:
            v = self.model_version
            self._version_cache = str(self._lazy("model version", v) if callable(v) else v)
        return self._version_cache

    def param(self, name: str) -> Param | None:
        for p in self.params:
            if p.name == name:
                return p
        return None


def settings_from_spec(spec: Mapping[str, tuple]) -> tuple[Param, ...]:
    """Turn a physics module's ``SETTINGS = {name: (type, default, lo, hi, help)}`` into
    :class:`Param` records (closed ends; ``None`` for an unbounded end)."""
    out = []
    for name, entry in spec.items():
        typ, default, lo, hi, *rest = entry
        out.append(Param(name, typ, lo, hi, False, False, default, rest[0] if rest else ""))
    return tuple(out)


# --------------------------------------------------------------------------------------------
# The registry

_REGISTRY: dict[str, Kind] = {}
_PLUGINS_LOADED: set[str] = set()


def register_kind(kind: Kind, *, replace: bool = False) -> Kind:
    """Add ``kind`` to the registry (``replace=True`` to overwrite one of the same name, e.g. when
    a plugin module is imported twice). Returns the kind."""
    if kind.name in _REGISTRY and not replace and _REGISTRY[kind.name] is not kind:
        raise ValueError(f"a kind named {kind.name!r} is already registered")
    _REGISTRY[kind.name] = kind
    return kind


def unregister_kind(name: str) -> None:
    _REGISTRY.pop(name, None)


def load_plugins() -> None:
    """Import every module named in ``$MONOSTRESS_PLUGINS`` (once each)."""
    for mod in filter(None, (m.strip() for m in os.environ.get(PLUGIN_ENV, "").split(","))):
        if mod in _PLUGINS_LOADED:
            continue
        try:
            importlib.import_module(mod)
        except Exception as exc:  # a broken plugin is an input error, not a crash
            raise InputError(f"{PLUGIN_ENV} names module '{mod}', which cannot be imported: "
                             f"{type(exc).__name__}: {exc}") from exc
        _PLUGINS_LOADED.add(mod)


def kind_names() -> list[str]:
    load_plugins()
    return sorted(_REGISTRY)


def get_kind(name: str) -> Kind:
    """The registered kind ``name``; :class:`InputError` with a suggestion if there is none."""
    load_plugins()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise InputError(f"unknown kind '{name}'{did_you_mean(name, _REGISTRY)}; "
                         f"known kinds: {', '.join(sorted(_REGISTRY))}") from None


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices``, or an empty string."""
    close = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


# --------------------------------------------------------------------------------------------
# Built-in kind: the dilute theory (monostress.dilute, imported lazily)

def _dilute_run(params: Mapping[str, Any], settings: Mapping[str, Any]) -> Mapping[str, float]:
    from .. import dilute
    return dilute.compute(params["zeta"], params["nu"], **settings)


def _dilute_settings() -> tuple[Param, ...]:
    from .. import dilute
    return settings_from_spec(dilute.SETTINGS)


def _dilute_version() -> str:
    from .. import dilute
    return dilute.MODEL_VERSION


_CRITICAL_GAPS: dict[tuple, float] = {}


def _dilute_validate(params: Mapping[str, Any], settings: Mapping[str, Any]):
    from .. import dilute
    key = tuple(sorted(settings.items()))
    if key not in _CRITICAL_GAPS:  # once per distinct settings, not once per grid point
        _CRITICAL_GAPS[key] = dilute.critical_gap(**settings)
    gc = _CRITICAL_GAPS[key]
    if params["zeta"] <= gc:
        yield ("zeta", f"{format_value(params['zeta'])} is not above the critical gap {gc:.6g}: closed "
                       f"orbits stay populated below it, so the O(c^2) stress is indeterminate "
                       f"(need zeta > {gc:.4g})")


DILUTE = register_kind(Kind(
    name="dilute",
    params=(
        Param("zeta", float, 0.0, 1.0, True, True,
              help="roughness: contact gap / sphere radius (contact at s = 2 + zeta)"),
        Param("nu", float, 0.0, math.inf, False, False,
              help="Coulomb friction coefficient (0: always slips, inf: always rolls)"),
    ),
    run=_dilute_run,
    model_version=_dilute_version,
    settings=_dilute_settings,
    validate=_dilute_validate,
    headline=("k", "n1", "n2"),
    description="dilute pair theory: O(c^2) viscosity k and normal stresses n1, n2",
))


# --------------------------------------------------------------------------------------------
# Built-in kind: one Stokesian Dynamics simulation (monostress.sd.simulate, imported lazily)

#: Environment of a run: where it keeps its checkpoint (set by the sweep runner to the store's
#: ``checkpoints/`` directory) and how often, in strain units.
CHECKPOINT_DIR_ENV = "MONOSTRESS_CHECKPOINT_DIR"
CHECKPOINT_EVERY_ENV = "MONOSTRESS_CHECKPOINT_EVERY"


def _sd_run(params: Mapping[str, Any], settings: Mapping[str, Any]) -> RunOutput:
    from pathlib import Path

    from ..sd import simulate as sim
    from .identity import run_id
    where = os.environ.get(CHECKPOINT_DIR_ENV)
    checkpoint = (Path(where) / "sd" / f"{run_id('sd', sim.MODEL_VERSION, params, settings)}.npz"
                  if where else None)
    every = float(os.environ.get(CHECKPOINT_EVERY_ENV, "10"))
    out = sim.simulate(params["c"], params["zeta"], params["nu"], params["n"], params["strain"],
                       params["seed"], checkpoint=checkpoint, checkpoint_every=every, **settings)
    return RunOutput(out.summary, {"series": out.series, "blocks": out.blocks})


def _sd_settings() -> tuple[Param, ...]:
    from dataclasses import replace

    from ..sd import simulate as sim
    return tuple(replace(p, choices=sim.CHOICES[p.name]) if p.name in sim.CHOICES else p
                 for p in settings_from_spec(sim.SETTINGS))


def _sd_version() -> str:
    from ..sd import simulate as sim
    return sim.MODEL_VERSION


def _sd_validate(params: Mapping[str, Any], settings: Mapping[str, Any]):
    if params["strain"] < settings["dt"]:
        yield ("strain", f"{format_value(params['strain'])} is shorter than one time step dt = "
                         f"{format_value(settings['dt'])}")


def _sd_advise(params: Mapping[str, Any], settings: Mapping[str, Any]):
    from ..sd import simulate as sim
    yield from sim.advisories(params["c"], params["nu"], settings.get("dt"), settings.get("contact", "exact"))


def _sd_tables():
    import pyarrow as pa
    series = pa.schema([("step", pa.int64()), ("strain", pa.float64()), ("eta", pa.float64()),
                        ("n1", pa.float64()), ("n2", pa.float64()), ("contacts", pa.int64()),
                        ("min_gap", pa.float64()), ("cluster", pa.float64())])
    blocks = pa.schema([("block", pa.int64()), ("strain_start", pa.float64()), ("strain_end", pa.float64()),
                        ("eta", pa.float64()), ("n1", pa.float64()), ("n2", pa.float64()),
                        ("contacts", pa.float64()), ("cluster", pa.float64())])
    return {"series": series, "blocks": blocks}


SD = register_kind(Kind(
    name="sd",
    params=(
        Param("c", float, 0.0, math.pi / 4.0, True, True, help="area fraction of the monolayer"),
        Param("zeta", float, 0.0, 1.0, True, True,
              help="roughness: contact gap / sphere radius (contact at s = 2 + zeta)"),
        Param("nu", float, 0.0, math.inf, False, False,
              help="Coulomb friction coefficient (0: always slips, inf: always rolls)"),
        Param("n", int, 2, None, default=25, help="spheres per periodic cell"),
        Param("strain", float, 0.0, None, True, default=200.0, help="strain units simulated"),
        Param("seed", int, 0, None, default=1, help="seed of the random initial configuration"),
    ),
    run=_sd_run,
    model_version=_sd_version,
    settings=_sd_settings,
    validate=_sd_validate,
    advise=_sd_advise,
    tables=_sd_tables(),
    headline=("eta", "eta_err", "n1", "n1_err", "n2", "cluster_mean"),
    description="Stokesian Dynamics of the sheared periodic monolayer: eta, N1, N2 with block errors",
))
