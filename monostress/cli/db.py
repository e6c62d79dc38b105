"""``monostress db``: list, filter and export the runs of the run store; ``monostress db check``
verifies the store (and ``--repair`` sets bad entries aside); ``monostress db migrate`` converts a
version-1 store; ``monostress db --sql QUERY`` runs a DuckDB query over the store's datasets."""

from __future__ import annotations

import re
import sys

import click

from ..atomic import atomic_path


@click.command("db")
@click.argument("action", required=False, type=click.Choice(["check", "migrate", "merge"]),
                metavar="[check|migrate|merge]")
@click.option("--store", "store_dir", type=click.Path(file_okay=False), default="results/store",
              show_default=True, help="Run store directory.")
@click.option("--kind", "kind", metavar="KIND", help="Only runs of this kind.")
@click.option("--status", type=click.Choice(["ok", "failed"]), help="Only runs with this status.")
@click.option("--where", "where", multiple=True, metavar="NAME=VALUE",
              help="Filter (repeatable): NAME=VALUE, !=, <, <=, >, >=; NAME is a parameter, setting, "
                   "result or prov.* column, e.g. --where zeta=1e-3 --where 'nu>=1'.")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False),
              help="Write every column of the selected runs to FILE (atomically) instead of listing.")
@click.option("--repair", is_flag=True,
              help="With check: move every bad entry to <store>/quarantine/ (the next sweep recomputes those "
                   "runs) and say what was moved.")
@click.option("--from", "sources", multiple=True, type=click.Path(file_okay=False), metavar="STORE",
              help="With merge: a store whose complete runs to copy into --store (repeatable).")
@click.option("--dry-run", is_flag=True, help="With merge: say what would be copied; write nothing.")
@click.option("--sql", "sql", metavar="QUERY",
              help="Run a DuckDB query over the store (views <kind>_summary, <kind>_<table>, e.g. sd_summary, "
                   "sd_blocks: the complete runs) and print the result (or write it with --csv). Needs the "
                   "extra: pip install 'monostress[sql]'.")
def db(action, store_dir, kind, status, where, csv_path, repair, sources, dry_run, sql) -> None:
    """List the runs of the store: run id prefix, kind, status, parameters, headline results.

    Runs whose files are unreadable or incomplete are skipped, each with one warning line.

    \b
    monostress db check [--repair]: verify every run (each file read in full with its declared
    schema; every table of its summary's write) and STORE.json (format, schema version). Exit 0
    if the store is clean (or every problem was repaired), 1 if problems remain, 2 for bad input.

    \b
    monostress db migrate: convert a store in the version-1 layout (runs/<kind>/<run_id>.<status>/)
    to the current one (<kind>/<table>/<run_id>.parquet); safe to interrupt and rerun.

    \b
    monostress db merge --from STORE [--from STORE ...] [--dry-run]: copy the complete runs of other stores
    (made on other machines, say) into --store, each written atomically with this store's schema;
    a run --store has as ok is kept, a failed one is replaced by an ok one; trajectories, the
    checkpoints of runs under way and sweep records come along. Rerunning copies nothing twice.

    \b
    monostress db --sql "select ..." [--csv FILE]: a DuckDB query over the views <kind>_summary
    (every complete run, ok and failed) and <kind>_<table> (the ok runs' extra tables).
    """
    from ..errors import InputError
    from ..study import RunStore, read_runs
    from ..study.query import apply_where, check_where
    from ..study.store import known_kind

    if (sources or dry_run) and action != "merge":
        raise click.UsageError(f"'{'--from' if sources else '--dry-run'}' goes with 'db merge'")
    if action == "merge":
        if kind or status or where or csv_path or sql or repair:
            raise click.UsageError("'db merge' takes only --store and --from")
        if not sources:
            raise click.UsageError("'db merge' needs at least one --from STORE")
        _merge(RunStore(store_dir), [RunStore(src) for src in sources], dry_run)
        return
    if action == "check":
        if kind or status or where or csv_path or sql:
            raise click.UsageError("'db check' takes only --store and --repair")
        _check(RunStore(store_dir), repair)
        return
    if repair:
        raise click.UsageError("'--repair' goes with 'db check'")
    if action == "migrate":
        if kind or status or where or csv_path or sql:
            raise click.UsageError("'db migrate' takes only --store")
        _migrate(RunStore(store_dir, note=lambda message: None))
        return
    store = RunStore(store_dir)
    store.check_location()
    if not store.exists():
        raise InputError(f"--store: no run store at {store_dir} (run `monostress sweep CONFIG` first)")
    store.require_current()
    if sql is not None:
        if kind or status or where:
            raise click.UsageError("'--sql' takes only --store and --csv (select and filter in the query)")
        _sql(store, sql, csv_path)
        return
    if kind is not None and kind not in store.kinds():
        from ..study.kinds import did_you_mean
        raise InputError(f"--kind: no runs of kind '{kind}' in {store_dir}{did_you_mean(kind, store.kinds())}; "
                         f"kinds in the store: {', '.join(store.kinds()) or 'none'}")
    df = read_runs(store, kind=kind, status=status)
    if where:
        if len(df):
            df = apply_where(df, where)
        else:   # nothing selected: the names must still exist
            check_where(where, store.columns(kind))
    if csv_path is not None:
        _write_csv(df, csv_path, "runs")
        return
    if not len(df):
        click.echo(f"no runs in {store_dir} match")
        return
    click.echo(render(df, known_kind))
    counts = df["status"].value_counts()
    click.echo(f"{len(df)} runs ({', '.join(f'{k}: {counts[k]}' for k in counts.index)}) in {store_dir}")


def _merge(target, sources, dry_run: bool = False) -> None:
    """``db merge``: every source checked before anything is written (one line, exit 2 for a
    missing or foreign store), then merged in order; one summary line per source."""
    for src in sources:
        target.check_merge_source(src)
    for src in sources:
        try:
            rep = target.merge(src, dry_run=dry_run)
        except OSError as exc:     # a full or read-only disk: every run copied so far is complete
            click.echo(f"Error: cannot write into {target.root} while merging {src.root}: {exc.strerror or exc} "
                       f"({exc.filename or target.root}); the runs copied before it are complete, "
                       f"a rerun copies the rest", err=True)
            sys.exit(1)
        for line in rep.skipped:
            click.echo(f"warning: {src.root}: skipped {line}", err=True)
        kinds = ", ".join(f"{k}: {v}" for k, v in sorted(rep.copied.items())) or "none"
        verb, copied = ("would merge", "would be copied") if dry_run else ("merged", "copied")
        click.echo(f"{verb} {src.root} into {target.root}: {rep.total} runs {copied} ({kinds}; {rep.replaced} "
                   f"replacing failed runs), {rep.kept} already there, {len(rep.skipped)} incomplete skipped; "
                   f"{rep.trajectories} trajectories, {rep.checkpoints} checkpoints, {rep.sweeps} sweep records")


def _write_csv(df, csv_path: str, what: str) -> None:
    """Every column of ``df`` to ``csv_path``, atomically (``%.17g``: exact round trip); exit 1 if
    it cannot be written."""
    try:
        with atomic_path(csv_path) as tmp:
            df.to_csv(tmp, index=False, float_format="%.17g")
    except OSError as exc:
        click.echo(f"Error: --csv: cannot write {csv_path}: {exc.strerror or exc} "
                   f"({exc.filename or csv_path}); nothing written, the store is untouched", err=True)
        sys.exit(1)
    click.echo(f"wrote {len(df)} {what} to {csv_path}")


def _view_name(kind: str, table: str) -> str:
    return f"{kind}_{table}"


def _sql(store, query: str, csv_path: str | None) -> None:
    """``db --sql``: the query over one DuckDB view per dataset (the complete runs' files)."""
    from ..errors import InputError

    try:
        import duckdb
    except ImportError:
        raise InputError("--sql needs DuckDB, which is not installed: pip install 'monostress[sql]'") from None
    con = duckdb.connect()
    try:
        views = []
        for kind in store.kinds():
            for table in ["summary", *store.tables(kind)]:
                files = [str(p) for p in store.complete_files(kind, table)]
                if not files:
                    continue
                name = _view_name(kind, table)
                listing = ", ".join("'" + f.replace("'", "''") + "'" for f in files)
                con.execute(f'create view "{name}" as select * from read_parquet([{listing}])')
                views.append(name)
        try:
            df = con.execute(query).df()
        except duckdb.Error as exc:
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise InputError(f"--sql: {first} (views: {', '.join(views) or 'none, the store has no runs'})") from None
    finally:
        con.close()
    if csv_path is not None:
        _write_csv(df, csv_path, "rows")
        return
    if not len(df):
        click.echo("no rows")
        return
    click.echo(df.to_string(index=False))
    click.echo(f"{len(df)} row{'' if len(df) == 1 else 's'}")


def _migrate(store) -> None:
    """``db migrate``: convert a version-1 store, one line saying what was done."""
    from ..errors import InputError

    store.check_location()
    if not store.exists() or not ((store.root / "STORE.json").exists() or store.v1_runs_dir.is_dir()
                                  or store.kinds()):
        raise InputError(f"--store: no run store at {store.root}")
    try:
        report = store.migrate()
    except OSError as exc:
        click.echo(f"Error: db migrate: cannot convert the store {store.root}: {exc.strerror or exc} "
                   f"({exc.filename or store.root}); nothing lost: every run is in the old or the new layout, "
                   f"rerun to complete", err=True)
        sys.exit(1)
    if not report.needed:
        click.echo(f"store {store.root} is in layout version {store.layout_version()}: nothing to migrate")
        return
    for line in report.set_aside:
        click.echo(f"set aside {line}")
    runs = ", ".join(f"{n} {k}" for k, n in sorted(report.runs.items())) or "none"
    aside = (f"; {len(report.set_aside)} incomplete entries set aside in {report.quarantine}" if report.set_aside
             else "")
    click.echo(f"migrated {report.total} runs ({runs}) of {store.root} to layout version "
               f"{store.layout_version()}{aside}")


def _check(store, repair: bool) -> None:
    """``db check``: one line per problem (and per note, per repair), then a summary line."""
    try:
        report = store.check(repair=repair)
    except OSError as exc:
        click.echo(f"Error: db check: cannot {'repair' if repair else 'read'} the store {store.root}: "
                   f"{exc.strerror or exc} ({exc.filename or store.root})", err=True)
        sys.exit(1)
    for p in report.problems:
        click.echo(f"bad   {p}")
    for note in report.notes:
        click.echo(f"note  {note}")
    for line in report.repaired:
        click.echo(f"fixed {line}")
    for line in report.unrepaired:
        click.echo(f"left  {line}")
    head = (f"checked {report.entries} run entr{'y' if report.entries == 1 else 'ies'} of {report.kinds} "
            f"kind{'' if report.kinds == 1 else 's'} in {store.root}")
    if report.clean:
        click.echo(f"{head}: no problems")
        return
    if repair and report.ok:
        click.echo(f"{head}: {len(report.problems)} problems, all repaired (bad entries are in "
                   f"{store.root / 'quarantine'}; the next sweep recomputes those runs)")
        return
    hint = "" if repair else "; `monostress db check --repair` sets the bad entries aside"
    click.echo(f"{head}: {len(report.problems)} problems{hint}")
    sys.exit(1)


def _error_head(error: str, width: int = 72) -> str:
    """First line of a stored error, without the exception's module path."""
    line = (error.splitlines() or [""])[0]
    line = re.sub(r"^(?:[A-Za-z_]\w*\.)+(?=\w+:)", "", line)
    return line if len(line) <= width else line[: width - 3] + "..."


def render(df, known_kind) -> str:
    """The compact listing: id prefix, kind, status, parameters, the settings that vary within
    the selection, headline results, and the first line of the error of failed runs."""
    import pandas as pd

    cols = {"run_id": df["prov.run_id"].str.slice(0, 10), "kind": df["prov.kind"], "status": df["status"]}
    params = [c for c in df.columns if c.startswith("param.")]
    results = [c for c in df.columns if c.startswith("result.")]
    head: list[str] = []
    for k in df["prov.kind"].unique():
        kind = known_kind(k)
        names = [f"result.{n}" for n in (kind.headline if kind is not None else ())]
        names = [n for n in names if n in df.columns] or results[:3]
        head += [n for n in names if n not in head]
    varying = [c for c in df.columns if c.startswith("setting.") and df[c].nunique(dropna=True) > 1]
    for c in params + varying + head:
        cols[c.split(".", 1)[1]] = df[c]
    if (df["status"] == "failed").any():
        cols["error"] = df["error"].fillna("").map(_error_head)
    out = pd.DataFrame(cols)

    def fmt(v):
        if v is None or (isinstance(v, float) and v != v):
            return ""
        if isinstance(v, float):
            return "inf" if v == float("inf") else f"{v:.6g}"
        return str(v)

    return out.map(fmt).to_string(index=False)
