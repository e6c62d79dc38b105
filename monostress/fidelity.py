"""Fidelity presets: named bundles of numerical settings, chosen from the trade-off study.

``fidelity = "fast" | "paper" | "accurate"`` in a sweep config (or ``--fidelity`` on
``monostress simulate`` and ``monostress dilute``) starts from the preset's settings; any
setting given explicitly (``[settings]``, an axis, an option) overrides the preset knob by knob.
``paper`` is the defaults. Each preset is the cheapest combination that the trade-off study
(``configs/tradeoff.toml``, ``configs/tradeoff_dilute.toml``; ``monostress figure tradeoff``;
docs/tradeoffs.md) shows reaching the accuracy stated in :data:`ACCURACY` (the README quotes it).

A preset only fixes settings, so a run's identity is its settings as always (a ``paper`` run
and a run with the default settings are the same run); the preset's name is recorded beside each
run (``prov.fidelity``) and in every saved sweep config.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .errors import InputError

LEVELS = ("fast", "paper", "accurate")
DEFAULT = "paper"

#: kind -> level -> settings that differ from the kind's defaults.
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "sd": {
        # 4x fewer steps with lagged contacts (step-start speculative gaps: no deep overlaps at
        # the large step; friction only between touching surfaces: no O(dt) excess of sticking,
        # docs/tradeoffs.md section 6), the Ewald mobility to 1e-4 and built once per step
        # (lubrication and contacts stay exact at every stage; reusing it over 0.2 strain units
        # biases eta at c = 0.5, docs/tradeoffs.md section 2): docs/tradeoffs.md section 3; on
        # the iterative path (large N) GMRES to 1e-4, the Ewald tolerance (docs/sd_scale_solve.md
        # section 6: velocity and stresslet errors of 1e-4 relative; no effect on the dense path)
        "fast": {"dt": 0.04, "far_field_every": 1, "ewald_tol": 1e-4, "contact": "lagged", "solver_tol": 1e-4},
        "paper": {},
        # half the time step, Ewald to 1e-10, lubrication out to s = 6 (the cut-off is the
        # largest deterministic error of `paper`)
        "accurate": {"dt": 0.005, "ewald_tol": 1e-10, "lub_cutoff": 6.0},
    },
    "dilute": {
        "fast": {"ode_rtol": 1e-8, "quad_rtol": 1e-6, "grid_per_unit": 50},
        "paper": {},
        "accurate": {"ode_rtol": 1e-13, "quad_rtol": 1e-11, "grid_per_unit": 200},
    },
}

#: The largest area fraction at which the fast preset takes its wider step (SCENE_RULES).
FAST_WIDE_STEP_C = 0.2

#: kind -> level -> [(predicate on the run's parameters, settings)]: a preset's settings that
#: depend on the scene. Applied in order after the preset, only to settings the preset (not the
#: user) chose; docs/tradeoffs.md section 3.
SCENE_RULES: dict[str, dict[str, list[tuple[Any, dict[str, Any]]]]] = {
    "sd": {
        # dilute and moderately dense cells: the RK4 step error is invisible up to dt = 0.08 and
        # contacts are rare enough that the large step splits almost no steps
        "fast": [(lambda params: params.get("c", 1.0) <= FAST_WIDE_STEP_C, {"dt": 0.08})],
    },
}
#: kind -> level -> the accuracy the trade-off study backs: the stated bounds; the measured
#: errors behind them are in docs/tradeoffs.md section 3 (the README's preset table quotes them).
ACCURACY: dict[str, dict[str, str]] = {
    "sd": {
        "fast": "eta within 2.5 % and N1 within 2 standard errors of `paper` at every point of the "
                "figure 4 protocol (N = 25, c = 0.1 ... 0.6, nu = 0, inf, 10; docs/tradeoffs.md section 3)",
        "paper": "deterministic error in eta below the statistical error of the paper protocol, mostly from "
                 "the lubrication cut-off (docs/tradeoffs.md section 3)",
        "accurate": "deterministic error in eta an order of magnitude below `paper`'s: the reference for the "
                    "bias of `paper` (docs/tradeoffs.md section 3)",
    },
    "dilute": {
        "fast": "k and N1/(c^2 mu gammadot) within 1e-7 (docs/tradeoffs.md section 3)",
        "paper": "k and N1/(c^2 mu gammadot) within 1e-9 (docs/tradeoffs.md section 3)",
        "accurate": "k and N1/(c^2 mu gammadot) within 1e-10 (docs/tradeoffs.md section 3)",
    },
}


def check_level(kind: str, level: Any) -> str:
    """``level`` if ``kind`` has that preset; :class:`InputError` with the allowed values
    otherwise (the caller prefixes the key or option, ``fidelity`` or ``--fidelity``)."""
    if kind not in PRESETS:
        raise InputError(f"kind '{kind}' has no fidelity presets (kinds with presets: "
                         f"{', '.join(sorted(PRESETS))})")
    if not isinstance(level, str) or level not in PRESETS[kind]:
        raise InputError(f"{level!r} is not one of {', '.join(LEVELS)}")
    return level


def preset(kind: str, level: str) -> dict[str, Any]:
    """The settings of preset ``level`` of ``kind`` that differ from the defaults."""
    return dict(PRESETS[kind][check_level(kind, level)])


def chosen(kind: str, level: str, params: Mapping[str, Any] | None = None) -> dict[str, tuple[Any, str]]:
    """What preset ``level`` of ``kind`` chooses: ``{setting: (value, why)}``, ``why`` being
    ``fidelity 'fast'`` or, where a scene rule (:data:`SCENE_RULES`) for a run with ``params``
    changes it, ``fidelity 'fast' at this scene``. The one place presets are applied: the sweep
    config takes these for every setting not given explicitly, and :func:`resolve` is the same
    for a single run."""
    out = {k: (v, f"fidelity {level!r}") for k, v in preset(kind, level).items()}
    if params is not None:
        for applies, settings in SCENE_RULES.get(kind, {}).get(level, ()):
            if applies(params):
                out.update({k: (v, f"fidelity {level!r} at this scene") for k, v in settings.items()})
    return out


def resolve(kind: str, level: str | None, explicit: Mapping[str, Any],
            params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The preset's settings (with its scene rules for ``params``, if given) overridden by
    ``explicit`` (the settings given knob by knob)."""
    return {**{k: v for k, (v, _) in chosen(kind, level or DEFAULT, params).items()}, **explicit}
