"""``monostress dilute``: the O(c^2) stress of a dilute monolayer of rough spheres.

The (zeta, nu) grid and the settings go through the ``dilute`` kind's one validator (a sweep
config, :func:`monostress.study.parse_config`: ranges, the critical roughness, the fidelity
preset); the options of the settings are made from their declarations
(:mod:`monostress.dilute.spec`). Nothing is stored: rows are printed."""

from __future__ import annotations

import json
import sys

import click

from ..dilute.spec import SETTINGS
from ..fidelity import DEFAULT, LEVELS
from ..params import ZETA
from .common import parse_floats
from .options import json_safe, option_error, spec_options

FORMATS = ("table", "csv", "json")
HEAD = ("zeta", "nu", "k", "n1", "n2")


def _emit(rows: list[dict], fmt: str, *, single: bool = False) -> None:
    """Rows as CSV, a table or JSON (a list; with ``single`` the one row as an object)."""
    if fmt == "json":
        safe = [{k: json_safe(float(v) if hasattr(v, "__float__") and not isinstance(v, (int, str)) else v)
                 for k, v in r.items()} for r in rows]
        sys.stdout.write(json.dumps(safe[0] if single else safe, indent=1) + "\n")
        return
    import pandas as pd

    df = pd.DataFrame(rows)
    if fmt == "csv":
        sys.stdout.write(df.to_csv(index=False, float_format="%.15g"))
    else:
        sys.stdout.write(df.to_string(index=False, float_format=lambda x: f"{x:.6g}") + "\n")


@click.command("dilute")
@click.option("--zeta", "zeta_text", default="1e-3,1e-2,1e-1", show_default=True, metavar="Z1,Z2,...",
              help=f"Roughness heights over the radius, {ZETA.describe_range()} and above the critical gap.")
@click.option("--nu", "nu_text", default="0,inf", show_default=True, metavar="N1,N2,...",
              help="Friction coefficients, >= 0 (inf: rolling).")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="table", show_default=True)
@click.option("--smooth", is_flag=True, help="Print the smooth-sphere coefficient (C = 1 on closed orbits).")
@click.option("--critical", is_flag=True, help="Print the critical roughness s_min - 2.")
@click.option("--ensemble", "ensemble_n", type=click.IntRange(10, 100000), default=None, metavar="N",
              help="Also run the independent trajectory-ensemble check with N trajectories per point.")
@click.option("--fidelity", type=click.Choice(LEVELS), default=DEFAULT, show_default=True,
              help="Preset of the tolerances (docs/tradeoffs.md); the options below override it.")
@spec_options(SETTINGS, given_only=True)
def dilute(zeta_text, nu_text, fmt, smooth, critical, ensemble_n, fidelity, **given) -> None:
    """k, N1/(c^2 mu gammadot), N2/(c^2 mu gammadot) at O(c^2), one row per (zeta, nu); every row
    names the fidelity preset and the tolerances it was computed with."""
    from .. import dilute as dl
    from ..study import ConfigError, parse_config

    zetas = parse_floats("--zeta", zeta_text, allow_inf=True)
    nus = parse_floats("--nu", nu_text, allow_inf=True, hint="; use inf for rolling")
    # a (zeta, nu) list is one zip row each: every combination, in the order given
    grid = {"zeta": [z for z in zetas for _ in nus], "nu": [n for _ in zetas for n in nus]}
    settings = {k: v for k, v in given.items() if v is not None}
    try:
        cfg = parse_config({"kind": "dilute", "name": "dilute", "fidelity": fidelity, "zip": grid,
                            "settings": settings}, source="dilute")
    except ConfigError as exc:
        raise option_error(exc) from None
    record = {"fidelity": fidelity, **cfg.settings}   # printed with every row
    if smooth or critical:
        out = {}
        if smooth:
            out["k_smooth"] = dl.smooth_coefficient(**cfg.settings)
        if critical:
            out["critical_gap"] = dl.critical_gap(**cfg.settings)
        _emit([{**out, **record}], fmt, single=True)
        return
    rows = []
    for pt in cfg.points():
        z, n = pt.params["zeta"], pt.params["nu"]
        r = dl.compute(z, n, **pt.settings)
        row = {"zeta": z, "nu": n, **{k: r[k] for k in HEAD[2:]}, **{k: v for k, v in r.items() if k not in HEAD}}
        if ensemble_n is not None:
            from ..dilute.ensemble import ensemble

            e = ensemble(dl.pair_functions(**pt.settings), z, n, n_contact=ensemble_n // 2,
                         n_open=ensemble_n - ensemble_n // 2, arm=dl.lever_arm(pt.settings))
            row.update({"k_ensemble": e.k, "k_ensemble_err": e.k_err, "n1_ensemble": e.n1,
                        "n1_ensemble_err": e.n1_err, "n2_ensemble": e.n2, "n2_ensemble_err": e.n2_err})
        rows.append({**row, **record})
    _emit(rows, fmt)
