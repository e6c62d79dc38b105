"""Dilute theory of a sheared monolayer of rough spheres: the O(c^2) viscosity and normal stresses.

Wilson & Davis (2002) section 2, re-derived for a monolayer (docs/dilute.md): pair trajectories
and the 2D pair density (:mod:`.pair`), contact motion for any friction coefficient
(:mod:`.contact`), the stress of the bulk, contact circle and sheet (:mod:`.stress`), and an
independent trajectory-ensemble check (:mod:`.ensemble`).

Public API (used by ``monostress dilute`` and the ``dilute`` study kind):

* ``compute(zeta, nu, **settings) -> dict`` -- k, n1 = N1/(c^2 mu gammadot), n2 and every
  contribution; ``k_paper``/``n1_paper``: the same with the paper's doubled bulk prefactor;
* ``critical_gap(**settings)`` -- s_min - 2 of the limiting open trajectory;
* ``smooth_coefficient(**settings)`` -- smooth spheres with C = 1 on closed orbits;
* ``PARAMS``, ``SETTINGS`` -- the parameters (zeta, nu) and numerical settings, with types,
  ranges, defaults (:mod:`.spec`; :class:`monostress.params.Schema`);
* ``MODEL_VERSION`` -- bumped whenever a result would change.
"""

from __future__ import annotations

import math
from functools import lru_cache

from ..errors import InputError
from ..params import format_value
from .spec import MODEL_VERSION, PARAMS, SETTINGS

__all__ = ["MODEL_VERSION", "PARAMS", "SETTINGS", "compute", "critical_gap", "pair_functions", "run_point",
           "smooth_coefficient"]


def _settings(overrides: dict) -> dict:
    """Every setting, checked (:data:`SETTINGS`), defaults filled in."""
    return SETTINGS.as_dict(SETTINGS.validate(overrides))


@lru_cache(maxsize=8)
def _pair(ode_rtol, gap_min, s_max, grid_per_unit):
    from .pair import PairFunctions, PairSettings

    return PairFunctions(PairSettings(ode_rtol=ode_rtol, gap_min=gap_min, s_max=s_max,
                                      grid_per_unit=grid_per_unit))


def pair_functions(**settings):
    st = _settings(dict(settings))
    return _pair(st["ode_rtol"], st["gap_min"], st["s_max"], st["grid_per_unit"])


def critical_gap(**settings) -> float:
    """s_min - 2: closest approach of the limiting open trajectory (solves s^2 = phi^2 Psi)."""
    return math.exp(pair_functions(**settings).u_min_limiting())


def smooth_coefficient(**settings) -> float:
    from .stress import smooth_coefficient as _smooth

    st = _settings(dict(settings))
    return _smooth(pair_functions(**settings), quad_rtol=st["quad_rtol"])


def lever_arm(settings) -> float | None:
    """The contact's lever arm for :func:`.contact.contact_state` from the setting ``contact_arm``:
    None (s_c/2, midway) or 1.0 (the surface, as in the SD)."""
    return 1.0 if settings.get("contact_arm", "midway") == "surface" else None


_CRITICAL_GAPS: dict[tuple, float] = {}


def check_point(params, settings):
    """The ``dilute`` kind's check: ``(name, message)`` if zeta is not above the critical
    roughness at these settings (below it closed orbits stay populated, so the O(c^2) stress is
    indeterminate; docs/dilute.md). The critical gap is computed once per distinct settings."""
    key = tuple(sorted(settings.items()))
    if key not in _CRITICAL_GAPS:
        _CRITICAL_GAPS[key] = critical_gap(**settings)
    gc = _CRITICAL_GAPS[key]
    if params["zeta"] <= gc:
        yield ("zeta", f"{format_value(params['zeta'])} is not above the critical gap {gc:.6g}, the critical "
                       f"roughness (s_min - 2 of the limiting open trajectory): closed orbits stay populated "
                       f"below it, so the O(c^2) stress is indeterminate (need zeta > {gc:.4g})")


def compute(zeta: float, nu: float, **settings) -> dict[str, float]:
    """O(c^2) stress of rough spheres with roughness zeta and friction coefficient nu (every
    value checked first: :class:`InputError` naming the key)."""
    p = PARAMS.as_dict(PARAMS.validate(zeta=zeta, nu=nu))
    st = _settings(dict(settings))
    for key, message in check_point(p, st):
        raise InputError(f"{key}: {message}", key=key, value=p[key])
    return run_point(p, st)


def run_point(params, settings, ctx=None) -> dict[str, float]:
    """The ``dilute`` kind's run: k, n1, n2 and every contribution at ``params`` (zeta, nu) with
    ``settings``, whose values have been checked (a sweep config's grid point)."""
    from .stress import contributions

    zeta, nu = float(params["zeta"]), float(params["nu"])
    pf = _pair(settings["ode_rtol"], settings["gap_min"], settings["s_max"], settings["grid_per_unit"])
    crit = math.exp(pf.u_min_limiting())
    c = contributions(pf, zeta, nu, quad_rtol=settings["quad_rtol"], arm=lever_arm(settings))
    out = {}
    for i, q in enumerate(("k", "n1", "n2")):
        out[q] = c.total[i]
        out[f"{q}_bulk"] = c.bulk[i]
        out[f"{q}_contact_hydro"] = c.contact_hydro[i]
        out[f"{q}_contact_force"] = c.contact_force[i]
        out[f"{q}_sheet"] = c.sheet[i]
        # the printed paper's bulk prefactor is twice ours (docs/dilute.md section 5)
        out[f"{q}_paper"] = c.total[i] + c.bulk[i]
    out["critical_gap"] = crit
    out["c_contact"] = pf.c_contact(math.log(zeta))
    return out
