"""``monostress sweep CONFIG``: run the missing runs of a sweep into the run store."""

from __future__ import annotations

import errno
import sys

import click

STORE_HELP = "Run store directory [default: the config's [store] path, else results/store]."
#: A store that cannot be written for one of these reasons can still be read.
_READ_ONLY = (errno.EROFS, errno.EACCES, errno.EPERM)
MAX_LISTED = 10


def _fmt(v) -> str:
    if isinstance(v, float):
        return "inf" if v == float("inf") else f"{v:.6g}"
    return str(v)


def _describe(spec, names, defaults) -> str:
    """``name=value`` of the swept names; a setting a run leaves out at its default
    (``recorded_at_default = False``) reads as that default."""
    vals = {**defaults, **spec.params, **spec.settings}
    return " ".join(f"{n}={_fmt(vals[n])}" for n in names)


def _fidelity_note(cfg) -> str:
    return f", fidelity {cfg.fidelity}" if cfg.fidelity else ""


def _open_store(store_dir, cfg, config):
    """The run store of this sweep, refused in one line (exit 2) if its path is under a file or
    it is not a store this code reads; the message names where the path came from."""
    from ..errors import InputError
    from ..study import RunStore, resolve_store

    store = RunStore(resolve_store(store_dir, cfg))
    try:
        store.check_version()
    except InputError as exc:
        origin = "--store" if store_dir is not None else (f"{config}: store.path" if cfg.store else "store")
        raise InputError(f"{origin}: {exc}", key="store", value=str(store.root)) from None
    return store


def _warn_bad_entries(store, doing: str) -> None:
    problems = store.plan_problems
    for p in problems[:MAX_LISTED]:
        click.echo(f"warning: store {store.root}: {p.where}: {p.what}; {doing}", err=True)
    if len(problems) > MAX_LISTED:
        click.echo(f"warning: ... and {len(problems) - MAX_LISTED} more such entries (monostress db check)",
                   err=True)


def _os_error(exc: OSError, store) -> str:
    what = exc.strerror or str(exc) or type(exc).__name__
    where = exc.filename or store.root
    return f"{what} ({where})"


def storage_failed(exc: OSError, cfg, store, res) -> None:
    """One line for a store that cannot be written (disk full, read-only, refused), exit 1 (or 0
    for a store that is complete and read-only: nothing needed writing)."""
    from ..study import plan_sweep

    why = _os_error(exc, store)
    if res is None:   # before anything ran: the lock, the recovery, saving the config
        try:
            plan = plan_sweep(cfg, store)
        except Exception:
            plan = None
        if plan is not None and not plan.todo and exc.errno in _READ_ONLY:
            click.echo(f"sweep {cfg.name}: all {len(plan.runs)} runs already done; nothing run and nothing "
                       f"written (the store cannot be written: {why})")
            return
        stored = f"{len(plan.done)} of its {len(plan.runs)} runs are in the store" if plan is not None else \
            "the store is as it was"
        click.echo(f"Error: sweep {cfg.name}: cannot write the run store {store.root}: {why}; nothing was run; "
                   f"{stored}", err=True)
        sys.exit(1)
    n = len(res.ok) + len(res.failed)
    click.echo(f"Error: sweep {cfg.name}: cannot write the run store {store.root}: {why}; stopped after "
               f"storing {n} runs; {len(res.plan.done) + n} of its {len(res.plan.runs)} runs are safely stored, "
               f"the store is consistent; make room (or make it writable) and rerun to resume", err=True)
    sys.exit(1)


@click.command("sweep")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--store", "store_dir", type=click.Path(file_okay=False), help=STORE_HELP)
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=None,
              help="Worker processes [default: all cores]; 1 runs in this process (process executor).")
@click.option("--executor", type=click.Choice(["process", "dask"]), default="process", show_default=True,
              help="process: a spawn process pool on this machine; dask: dask.distributed "
                   "(a local cluster of -j workers, or --scheduler's cluster).")
@click.option("--scheduler", metavar="ADDRESS", default=None,
              help="Address of a running dask scheduler (tcp://host:port) to run on; needs --executor dask.")
@click.option("--connect-timeout", "connect_timeout", type=click.FloatRange(min=0.0, min_open=True), default=10.0,
              show_default=True, metavar="SECONDS",
              help="With --scheduler: the longest wait for the scheduler to accept the connection and answer "
                   "dask's handshake; then exit 2 (a wrong address, or something that is not a dask scheduler).")
@click.option("--force", is_flag=True, help="Recompute runs the store already holds.")
@click.option("--dry-run", is_flag=True, help="List what would run (and what is done); run and write nothing.")
@click.option("--no-progress", is_flag=True, help="No progress bar on stderr.")
@click.option("--checkpoint-every", type=click.FloatRange(min=0.0, min_open=True), default=10.0, show_default=True,
              metavar="UNITS", help="Long runs checkpoint into the store this often, in the kind's unit of "
                                    "progress (strain units for sd); a rerun resumes from there.")
@click.option("--trajectory-every", type=click.IntRange(min=0), default=0, show_default=True, metavar="K",
              help="K > 0: every run also writes a GSD trajectory, a frame every K steps, into the store "
                   "(<store>/trajectories/<kind>/<run_id>.gsd; docs/study.md). Changes no number.")
def sweep(config, store_dir, jobs, executor, scheduler, connect_timeout, force, dry_run, no_progress,
          checkpoint_every, trajectory_every) -> None:
    """Expand the grid of CONFIG (TOML), skip runs already stored with status ok, run the rest.

    Failed runs are recorded and retried by the next sweep; stored runs that are incomplete or
    unreadable are recomputed. Exit status 0 if every run succeeded, 1 if any run failed or the
    store cannot be written (disk full, read-only; one line saying how many runs are safely
    stored), 2 for bad input (every problem listed, nothing run), 130 if interrupted.
    """
    from ..study import available_cores, load_config, plan_sweep, run_sweep

    if scheduler is not None and executor != "dask":
        raise click.UsageError("'--scheduler' needs '--executor dask'")
    if scheduler is not None and jobs is not None:
        raise click.UsageError("'-j' / '--jobs' sizes a local cluster; with '--scheduler' the "
                               "cluster's own workers run the sweep (drop one of the two)")
    if executor == "dask":
        from ..study.dask_executor import check_address, require_dask
        require_dask()
        if scheduler is not None:
            check_address(scheduler)
    cfg = load_config(config)
    for note in cfg.advisories():
        click.echo(f"warning: {note}", err=True)
    store = _open_store(store_dir, cfg, config)
    swept = [a.name for a in cfg.axes]
    defaults = {p.name: p.default for p in cfg.kind_obj.settings}
    if dry_run:
        plan = plan_sweep(cfg, store, force=force)
        _warn_bad_entries(store, "the sweep would recompute it")
        labels = plan.labels()
        click.echo(f"sweep {cfg.name}: {len(plan.runs)} runs of kind {cfg.kind} "
                   f"(model {cfg.model_version}{_fidelity_note(cfg)}); store {store.root} "
                   f"[dry run: nothing is run or written]")
        for spec in plan.runs:
            click.echo(f"  {labels[spec.run_id]:<6} {spec.run_id[:10]}  {_describe(spec, swept, defaults)}")
        click.echo(f"would run {len(plan.todo)} (new {len(plan.new)}, retry failed {len(plan.retry)}, "
                   f"forced {len(plan.forced)}); {len(plan.done)} already done")
        return

    n_jobs = jobs or available_cores()
    if executor == "dask":
        from ..study.dask_executor import DaskExecutor
        ex = DaskExecutor(scheduler=scheduler, jobs=n_jobs, connect_timeout=connect_timeout).open()
    else:
        from ..study.executor import ProcessExecutor
        ex = ProcessExecutor(n_jobs)

    started_with = []

    def started(res) -> None:
        started_with.append(res)
        plan = res.plan
        rec = res.recovered
        if any(rec.values()):
            click.echo(f"cleaned up after an interrupted sweep: {rec.get('tmp_removed', 0)} unfinished "
                       f"entries removed, {rec.get('old_restored', 0)} replaced entries restored, "
                       f"{rec.get('checkpoint_tmp_removed', 0)} stale checkpoint files removed")
        _warn_bad_entries(store, "recomputing it")
        click.echo(f"sweep {cfg.name}: {len(plan.runs)} runs of kind {cfg.kind} (model {cfg.model_version}"
                   f"{_fidelity_note(cfg)}); "
                   f"{len(plan.done)} already done, {len(plan.todo)} to run "
                   f"({ex.describe()}); store {store.root}")

    try:
        with ex:  # a dask local cluster is shut down here, a scheduler disconnected
            res = run_sweep(cfg, store, jobs=n_jobs, force=force, progress=not no_progress, on_start=started,
                            executor=ex, checkpoint_every=checkpoint_every, trajectory_every=trajectory_every)
    except OSError as exc:
        storage_failed(exc, cfg, store, started_with[0] if started_with else None)
        return
    click.echo(f"ran {len(res.ok) + len(res.failed)} in {res.wall_time_s:.1f} s: {len(res.ok)} ok, "
               f"{len(res.failed)} failed")
    for spec, error in res.failed[:MAX_LISTED]:
        first = error.splitlines()[0] if error else ""
        click.echo(f"  failed {spec.run_id[:10]} {_describe(spec, swept, defaults)}: {first}")
    if len(res.failed) > MAX_LISTED:
        click.echo(f"  ... {len(res.failed) - MAX_LISTED} more (monostress db --status failed)")
    if res.interrupted:
        click.echo(f"interrupted: {res.not_run} runs not run; rerun the same command to resume", err=True)
        sys.exit(130)
    if res.lost:
        click.echo(f"stopped: {res.lost}; {res.not_run} runs not run; rerun the same command to resume",
                   err=True)
        sys.exit(1)
    if res.failed:
        sys.exit(1)
