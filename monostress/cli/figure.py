"""``monostress figure N``: regenerate a paper figure from the run store (never computes)."""

from __future__ import annotations

import click

from ..errors import InputError

NUMBERS = ["2", "3", "4", "5", "clusters", "tradeoff", "finite-size", "dense", "cluster-distribution", "parts",
           "ordering"]
BEYOND = ("finite-size", "dense", "cluster-distribution", "parts", "ordering")


class FigureInputError(click.ClickException):
    """An input problem (empty store, ambiguous selection): ``Error: ...`` on one line, exit 2,
    also when the command is invoked without ``monostress.cli.main.main`` (e.g. a CliRunner)."""

    exit_code = 2


def _os_message(exc: OSError, out_dir: str) -> str:
    from pathlib import Path

    where = Path(exc.filename) if exc.filename else None
    out = Path(out_dir).resolve()
    if where is None or where.resolve() == out or out in where.resolve().parents:
        return (f"cannot write the figure files in {out_dir}: {exc.strerror or exc} ({exc.filename or out_dir}); "
                f"no file is half-written, the store is untouched")
    return f"cannot read {exc.filename}: {exc.strerror or exc}"


@click.command("figure")
@click.argument("number", type=click.Choice(NUMBERS))
@click.option("--store", "store_dir", type=click.Path(file_okay=False), default=None,
              help="Run store directory [default: results/store; results/tradeoff for tradeoff; "
                   "results/beyond/store for finite-size, dense, cluster-distribution, parts, ordering].")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="results/figures",
              show_default=True, help="Directory for fig<N>.png, .pdf and .csv.")
@click.option("--where", "where", multiple=True, metavar="NAME=VALUE",
              help="Restrict the runs (repeatable), as in `monostress db`, e.g. --where quad_rtol=1e-9.")
@click.option("--sweep", "sweep", metavar="NAME", help="Only the runs of the latest saved sweep NAME.")
@click.option("--model-version", "model_version", metavar="V",
              help="Only runs of this model version [default: that of the newest run].")
@click.option("--html", "html", is_flag=True,
              help="tradeoff: also fig_tradeoff.html, an interactive page (needs plotly: pip install "
                   "'monostress[html]').")
def figure(number, store_dir, out_dir, where, sweep, model_version, html) -> None:
    """Regenerate a figure of Wilson & Davis (2002) from the run store; writes PNG, PDF and the
    plotted data as CSV (figures 4 and 5 also fig<N>_curves.csv). Runs whose files are unreadable
    or incomplete are left out, each with one warning line. Exit 2 for bad input (no such runs),
    1 if the files cannot be written.

    \b
    2         k against zeta, one curve per nu (dilute runs)
    3         N1/(c^2 mu gammadot) against zeta (dilute runs)
    4         viscosity against c, (a) nu = 0, (b) nu >= 10 (sd runs; dilute curves)
    5         N1/(mu gammadot) against c, likewise
    clusters  mean cluster size <m> at c = 0.4, N = 100 against zeta (sd runs)
    tradeoff  error against cost of every numerical knob (configs/tradeoff*.toml)
    finite-size           eta, N1, N2 against 1/N with the N -> inf extrapolation (sd runs)
    dense                 eta (fit to (c_J - c)^-beta), N1, contacts, extra half-steps against c
    cluster-distribution  n_m, <m>, largest cluster, spanning against c (sd runs + trajectories)
    parts                 eta, N1, N2 and their three sources against c (sd runs)
    ordering              hexatic and square order against strain, snapshots (sd runs + trajectories)
    """
    try:
        if html and number != "tradeoff":
            raise InputError("--html: only for `monostress figure tradeoff`")
        if number == "tradeoff":
            from ..figures.tradeoff import DEFAULT_STORE, make_figure
            paths = make_figure(store_dir or DEFAULT_STORE, out_dir, where=where, sweep=sweep, html=html)
        elif number in BEYOND:
            from ..figures.beyond import DEFAULT_STORE, make_figure
            paths = make_figure(number, store_dir or DEFAULT_STORE, out_dir, where=where, sweep=sweep,
                                model_version=model_version)
        elif number in ("2", "3"):
            from ..figures.dilute import make_figure
            paths = make_figure(int(number), store_dir or "results/store", out_dir, where=where, sweep=sweep,
                                model_version=model_version)
        else:
            from ..figures.sd import make_figure
            paths = make_figure(number, store_dir or "results/store", out_dir, where=where, sweep=sweep,
                                model_version=model_version)
    except InputError as exc:
        raise FigureInputError(" ".join(str(exc).split("\n"))) from None
    except OSError as exc:   # --out on a full disk, a read-only file system, refused
        raise click.ClickException(_os_message(exc, out_dir)) from None
    for path in paths:
        click.echo(f"wrote {path}")
