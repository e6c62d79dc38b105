"""``monostress dilute``: the O(c^2) stress of a dilute monolayer of rough spheres."""

from __future__ import annotations

import json
import math
import sys

import click

from ..fidelity import DEFAULT, LEVELS
from .common import bad, parse_floats

FORMATS = ("table", "csv", "json")
HEAD = ("zeta", "nu", "k", "n1", "n2")


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_jsonable(v) for v in x]
    if isinstance(x, float) and math.isinf(x):
        return "inf"  # strict JSON has no infinity; nu = inf means rolling
    return float(x) if hasattr(x, "__float__") and not isinstance(x, (int, str)) else x


def _emit(rows, fmt: str) -> None:
    if fmt == "json":
        sys.stdout.write(json.dumps(_jsonable(rows), indent=1) + "\n")
        return
    import pandas as pd

    df = pd.DataFrame(rows)
    if fmt == "csv":
        sys.stdout.write(df.to_csv(index=False, float_format="%.15g"))
    else:
        sys.stdout.write(df.to_string(index=False, float_format=lambda x: f"{x:.6g}") + "\n")


@click.command("dilute")
@click.option("--zeta", "zeta_text", default="1e-3,1e-2,1e-1", show_default=True, metavar="Z1,Z2,...",
              help="Roughness heights over the radius, critical gap < zeta < 1.")
@click.option("--nu", "nu_text", default="0,inf", show_default=True, metavar="N1,N2,...",
              help="Friction coefficients, >= 0 (inf: rolling).")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="table", show_default=True)
@click.option("--smooth", is_flag=True, help="Print the smooth-sphere coefficient (C = 1 on closed orbits).")
@click.option("--critical", is_flag=True, help="Print the critical roughness s_min - 2.")
@click.option("--ensemble", "ensemble_n", type=click.IntRange(10, 100000), default=None, metavar="N",
              help="Also run the independent trajectory-ensemble check with N trajectories per point.")
@click.option("--fidelity", type=click.Choice(LEVELS), default=DEFAULT, show_default=True,
              help="Preset of the tolerances (docs/tradeoffs.md); --quad-rtol/--ode-rtol override it.")
@click.option("--quad-rtol", type=float, default=None, help="Quadrature tolerance (setting quad_rtol).")
@click.option("--ode-rtol", type=float, default=None, help="ODE tolerance (setting ode_rtol).")
def dilute(zeta_text, nu_text, fmt, smooth, critical, ensemble_n, fidelity, quad_rtol, ode_rtol) -> None:
    """k, N1/(c^2 mu gammadot), N2/(c^2 mu gammadot) at O(c^2), one row per (zeta, nu); every row
    names the fidelity preset and the tolerances it was computed with."""
    from .. import dilute as dl
    from ..errors import InputError
    from ..fidelity import resolve

    explicit = {k: v for k, v in (("quad_rtol", quad_rtol), ("ode_rtol", ode_rtol)) if v is not None}
    settings = resolve("dilute", fidelity, explicit)
    try:
        record = {"fidelity": fidelity, **dl._settings(dict(settings))}  # printed with every row
    except InputError as exc:
        raise bad("--quad-rtol" if "quad" in str(exc) else "--ode-rtol", str(exc)) from None
    if smooth or critical:
        out = {}
        if smooth:
            out["k_smooth"] = dl.smooth_coefficient(**settings)
        if critical:
            out["critical_gap"] = dl.critical_gap(**settings)
        out.update(record)
        _emit(out if fmt == "json" else [out], fmt)
        return
    zetas = parse_floats("--zeta", zeta_text)
    nus = parse_floats("--nu", nu_text, allow_inf=True, hint="; use inf for rolling")
    for z in zetas:
        if not 0.0 < z < 1.0:
            raise bad("--zeta", f"{z!r} is out of range (0 < zeta < 1)")
    for n in nus:
        if n < 0.0:
            raise bad("--nu", f"{n!r} is out of range (nu >= 0, inf for rolling)")
    crit = dl.critical_gap(**settings)
    for z in zetas:
        try:
            dl.check_point(z, 0.0, crit)
        except InputError as exc:
            raise bad("--zeta", str(exc)) from None
    rows = []
    for z in zetas:
        for n in nus:
            r = dl.compute(z, n, **settings)
            row = {"zeta": z, "nu": n, **{k: r[k] for k in HEAD[2:]},
                   **{k: v for k, v in r.items() if k not in HEAD}}
            if ensemble_n is not None:
                from ..dilute.ensemble import ensemble

                e = ensemble(dl.pair_functions(**settings), z, n, n_contact=ensemble_n // 2,
                             n_open=ensemble_n - ensemble_n // 2)
                row.update({"k_ensemble": e.k, "k_ensemble_err": e.k_err, "n1_ensemble": e.n1,
                            "n1_ensemble_err": e.n1_err, "n2_ensemble": e.n2, "n2_ensemble_err": e.n2_err})
            rows.append({**row, **record})
    _emit(rows, fmt)
