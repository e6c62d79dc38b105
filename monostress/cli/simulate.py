"""``monostress simulate``: one Stokesian Dynamics run of the sheared monolayer, into the run store.

The options are made from the ``sd`` kind's declarations (:mod:`monostress.sd.spec`), and the
run is a one-point sweep: the same validation, identity, store and checkpoints as
``monostress sweep``."""

from __future__ import annotations

import json
import math
import sys

import click

from ..fidelity import DEFAULT, LEVELS
from ..sd.spec import PARAMS, SETTINGS
from .options import json_safe, option_error, spec_options
from .sweep import STORE_HELP, storage_failed

FORMATS = ("table", "json")
#: What ``--format json`` prints at least (issue contract), in this order.
JSON_KEYS = ("eta", "eta_err", "n1", "n1_err", "n2", "n2_err", "steps", "wall_s", "cpu_s", "contacts_mean",
             "min_gap", "overlap_corrections")
#: The CLI's own defaults where the declaration has none.
CLI_DEFAULTS = {"nu": 0.0}


@click.command("simulate")
@spec_options(PARAMS, defaults=CLI_DEFAULTS)
@click.option("--fidelity", type=click.Choice(LEVELS), default=DEFAULT, show_default=True,
              help="Preset of the numerical settings (docs/tradeoffs.md); the options below override it.")
@spec_options(SETTINGS, given_only=True)
@click.option("--store", "store_dir", type=click.Path(file_okay=False), help=STORE_HELP)
@click.option("--force", is_flag=True, help="Recompute even if the store holds this run.")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="table", show_default=True)
@click.option("--no-progress", is_flag=True, help="No progress bar on stderr.")
@click.option("--trajectory", "trajectory", type=click.Path(dir_okay=False), default=None,
              help="Also write the run's trajectory (GSD: positions, orientations, contacts, stress) to this file; "
                   "the store keeps it at <store>/trajectories/sd/<run_id>.gsd.")
@click.option("--every", "every", type=click.IntRange(min=1), default=100, show_default=True,
              help="Steps between trajectory frames.")
def simulate(fidelity, store_dir, force, fmt, no_progress, trajectory, every, **values) -> None:
    """Run one SD simulation (or read it from the store if it is there), print mean eta, N1, N2
    with block error bars (standard error of the block means)."""
    from ..study import ConfigError, RunStore, parse_config, resolve_store, run_sweep

    params = {p.name: values.pop(p.name) for p in PARAMS}
    settings = {k: v for k, v in values.items() if v is not None}
    data = {"kind": "sd", "name": "simulate", "fidelity": fidelity,
            "axes": {k: [v] for k, v in params.items()}, "settings": settings}
    try:
        cfg = parse_config(data, source="simulate")
    except ConfigError as exc:
        raise option_error(exc) from None
    for note in cfg.advisories():
        click.echo(f"warning: {note.split(': ', 1)[1]}", err=True)
    store = RunStore(resolve_store(store_dir, cfg))
    if trajectory is not None:   # a stored run without this trajectory is recomputed (bit-identically) to record it
        from ..study import expand
        from ..trajectory import trajectory_path
        kept = trajectory_path(store.root, expand(cfg)[0].run_id)
        force = force or not kept.is_file()
    try:
        res = run_sweep(cfg, store, jobs=1, force=force, progress=not no_progress, run_progress_after=0.0,
                        trajectory_every=every if trajectory is not None else 0)
    except OSError as exc:   # disk full, read-only, refused: one line, exit 1 (cli/sweep.py)
        storage_failed(exc, cfg, store, None)
        return
    spec = res.plan.runs[0]
    if res.interrupted:
        click.echo("interrupted: nothing stored; rerun the same command", err=True)
        sys.exit(130)
    df = store.read_runs("sd")
    row = df[df["prov.run_id"] == spec.run_id]
    if row.empty or row.iloc[0]["status"] != "ok":
        err = res.failed[0][1] if res.failed else (row.iloc[0]["error"] if not row.empty else "not stored")
        click.echo(f"Error: run {spec.run_id[:10]} failed: {str(err).splitlines()[0]}", err=True)
        sys.exit(1)
    if trajectory is not None:
        import shutil

        from ..atomic import atomic_path
        with atomic_path(trajectory) as tmp:
            shutil.copyfile(kept, tmp)
        click.echo(f"trajectory: {trajectory} ({kept})", err=True)
    r = row.iloc[0]
    out = {k[len("result."):]: float(r[k]) for k in row.columns if k.startswith("result.")}
    out = {**{k: out.get(k, math.nan) for k in JSON_KEYS}, **out}
    for k in ("steps", "overlap_corrections", "nblocks", "contact_nonconverged", "contact_solves",
              "contact_solves_nonconverged"):
        if k in out and math.isfinite(out[k]):
            out[k] = int(out[k])
    p = spec.params
    meta = {"run_id": spec.run_id, "store": str(store.root), "from_store": not res.ok, "fidelity": fidelity,
            **{k: json_safe(v) for k, v in p.items()}, **spec.settings}
    if fmt == "json":
        sys.stdout.write(json.dumps({k: json_safe(v) for k, v in {**out, **meta}.items()}, indent=1) + "\n")
        return
    nb = out.get("nblocks", 0)
    origin = "from the store" if meta["from_store"] else "computed"
    click.echo(f"sd run {spec.run_id[:10]} ({origin}; store {store.root})")
    click.echo("  " + " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in p.items())
               + f" fidelity={fidelity} " + " ".join(f"{k}={v}" for k, v in spec.settings.items()))
    for k in ("eta", "n1", "n2"):
        click.echo(f"  {k:<4} = {out[k]: .6f} +- {out[k + '_err']:.6f}  "
                   f"(std of {nb} block means {out[k + '_std']:.6f})")
    click.echo(f"  contacts {out['contacts_mean']:.3f}, <m> {out.get('cluster_mean', math.nan):.3f}, min gap "
               f"{out['min_gap']:.3g}, overlap corrections {out['overlap_corrections']} (deepest "
               f"{out.get('max_overlap_depth', math.nan):.2g} of zeta)")
    if out.get("contact_solves_nonconverged"):
        click.echo(f"  contact solves not converged: {out['contact_solves_nonconverged']} of {out['contact_solves']}")
    click.echo(f"  {out['steps']} RK4 steps in {out['wall_s']:.2f} s ({out.get('ms_per_step', math.nan):.2f} ms/step, "
               f"{out.get('cpu_s', math.nan):.2f} CPU s)")
