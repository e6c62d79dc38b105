"""A sweep end to end: config -> plan against the store -> executor -> store.

Resume is the default: runs already in the store with status ``ok`` are skipped, failed runs are
retried, ``force=True`` recomputes everything. Each run is written to the store the moment it
finishes, so an interrupted or killed sweep keeps everything that finished. The executor is the
process pool of ``jobs`` workers unless an ``executor`` object is given (a
:class:`~monostress.study.dask_executor.DaskExecutor`); the numbers are the same either way.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import IO, Any

from .. import fidelity
from ..runcontext import RunContext
from .checkpoints import CheckpointFile, checkpoint_path
from .config import SweepConfig
from .executor import ExecutorLost, ProcessExecutor, available_cores
from .plan import Plan, RunSpec, expand, make_plan
from .provenance import code_version, git_commit, host, package_versions, utc_now
from .store import DEFAULT_STORE, RunRecord, RunStore

#: How often a long run checkpoints, in the kind's unit of progress (strain units for sd).
DEFAULT_CHECKPOINT_EVERY = 10.0


def resolve_store(option: str | os.PathLike | None, config: SweepConfig | None = None) -> Path:
    """``--store`` beats the config's ``[store] path``, which beats ``results/store`` (relative
    paths are relative to the working directory)."""
    if option is not None:
        return Path(option)
    if config is not None and config.store:
        return Path(config.store)
    return Path(DEFAULT_STORE)


@dataclass
class SweepResult:
    config: SweepConfig
    store: RunStore
    plan: Plan
    jobs: int
    ok: list[RunSpec] = field(default_factory=list)
    failed: list[tuple[RunSpec, str]] = field(default_factory=list)
    snapshot: Path | None = None
    recovered: dict[str, int] = field(default_factory=dict)
    wall_time_s: float = 0.0
    interrupted: bool = False
    lost: str | None = None            # why the executor stopped (ExecutorLost), else None

    @property
    def not_run(self) -> int:
        return len(self.plan.todo) - len(self.ok) - len(self.failed)


@dataclass(frozen=True)
class SweepRun:
    """A kind's run function bound to the sweep's run context: called with a :class:`RunSpec` in
    whatever worker, it hands the run its :class:`~monostress.runcontext.RunContext` (the run id
    and the store's checkpoint file for that run). Picklable if ``run`` is a module-level
    function."""

    run: Callable
    checkpoints: str | None = None      # the store's root (absolute), or None: no checkpoints
    checkpoint_every: float = DEFAULT_CHECKPOINT_EVERY
    progress: Callable[[str, float, float], None] | None = None   # (run_id, done, total): the bars in-process,
    #                                          the executor's reporter in workers (progress_channel)
    trajectory_every: int = 0           # > 0: a trajectory frame every so many steps, into the store

    def __call__(self, spec: RunSpec):
        ck = CheckpointFile(checkpoint_path(self.checkpoints, spec.kind, spec.run_id)) if self.checkpoints else None
        report = None if self.progress is None else partial(self.progress, spec.run_id)
        with _trajectory(self, spec, ck) as frames:
            ctx = RunContext(spec.run_id, ck, self.checkpoint_every, report, frames, max(self.trajectory_every, 1))
            return self.run(dict(spec.params), dict(spec.settings), ctx)


@contextlib.contextmanager
def _trajectory(bound: SweepRun, spec: RunSpec, checkpoint: CheckpointFile | None):
    """The trajectory sink of one run (``None`` unless asked for): ``<store>/trajectories/<kind>/
    <run_id>.gsd`` (:func:`monostress.trajectory.trajectory_path`), written afresh, or continued
    when the run resumes from a checkpoint (frames the killed run wrote after it are not repeated)."""
    if bound.trajectory_every <= 0 or not bound.checkpoints:
        yield None
        return
    from ..trajectory import frame_count, open_trajectory, read_frame, trajectory_path
    path = trajectory_path(bound.checkpoints, spec.run_id, spec.kind)
    path.parent.mkdir(parents=True, exist_ok=True)
    resumes = checkpoint is not None and checkpoint.path.is_file() and path.is_file()
    last = -1
    if resumes:
        try:
            n = frame_count(path)
            last = read_frame(path, n - 1).step if n else -1
        except Exception:   # an unreadable file: start it again
            resumes = False
    with open_trajectory(path, "a" if resumes else "w") as writer:
        yield (lambda frame: writer(frame) if frame.step > last else None)


class _RunBars:
    """One progress bar per run, in the run's own unit (strain for sd), with an ETA; shown only
    once the run has taken ``delay`` seconds (0: at once, as ``monostress simulate`` does). Called
    from this thread (runs in-process) or a relay's thread (runs in workers): serialised by a
    lock."""

    def __init__(self, file, delay: float):
        self.file, self.delay = file, delay
        self.bars: dict[str, Any] = {}
        self._lock = threading.RLock()

    def __call__(self, run_id: str, done: float, total: float) -> None:
        with self._lock:
            self._update(run_id, done, total)

    def _update(self, run_id: str, done: float, total: float) -> None:
        from tqdm import tqdm
        bar = self.bars.get(run_id)
        if bar is None:
            bar = self.bars[run_id] = tqdm(total=total, desc=f"run {run_id[:10]}", unit="strain", file=self.file,
                                           delay=self.delay, leave=False, dynamic_ncols=True, mininterval=0.5,
                                           bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} strain "
                                                      "[{elapsed}<{remaining}]")
        bar.update(done - bar.n)
        if done >= total:
            self.close(run_id)

    def close(self, run_id: str | None = None) -> None:
        with self._lock:
            for rid in [run_id] if run_id else list(self.bars):
                bar = self.bars.pop(rid, None)
                if bar is not None:
                    bar.close()


def plan_sweep(config: SweepConfig, store: RunStore, *, force: bool = False) -> Plan:
    """What a sweep would do; reads the store's listing only, writes nothing."""
    store.check_version()
    return make_plan(expand(config), store.existing(config.kind), force=force)


def run_sweep(config: SweepConfig, store: RunStore, *, jobs: int | None = None, force: bool = False,
              progress: bool = True, progress_file: IO[str] | None = None,
              on_start: Callable[[SweepResult], None] | None = None, executor: Any = None,
              checkpoint_every: float = DEFAULT_CHECKPOINT_EVERY, run_progress_after: float = 60.0,
              trajectory_every: int = 0,
              on_run_progress: Callable[[str, float, float], None] | None = None) -> SweepResult:
    """Run the missing runs of ``config`` into ``store`` (see the module docstring). Holds the
    store's lock throughout; never raises for a failing run (it is recorded as failed).
    ``on_start(result)`` is called once the plan is made, before anything runs. ``executor``:
    an object with ``name``, ``scheduler`` and ``run_specs(run, specs, schemas)`` (default: a
    :class:`ProcessExecutor` of ``jobs`` workers); the caller opens and closes it. Long runs
    checkpoint into the store every ``checkpoint_every`` units of progress (strain units for sd).
    A run that takes longer than ``run_progress_after`` seconds gets its own progress bar (strain
    done / total, ETA; ``monostress simulate`` passes 0), in this process or in a worker of the
    pool or of dask (whose reports the executor's ``progress_channel`` brings back, about once a
    second). ``on_run_progress(run_id, done, total)``, if given, receives those reports instead
    of the bars. With ``trajectory_every`` > 0 every run writes a GSD trajectory into the store,
    a frame every so many steps."""
    from tqdm import tqdm

    kind = config.kind_obj
    jobs = available_cores() if jobs is None else jobs
    executor = ProcessExecutor(jobs) if executor is None else executor
    t0 = time.perf_counter()
    with store.lock():
        recovered = store.recover()
        plan = make_plan(expand(config), store.existing(config.kind), force=force)
        todo = plan.todo
        result = SweepResult(config, store, plan, jobs, recovered=recovered)
        started = utc_now()
        prov = {"model_version": config.model_version, "code_version": code_version(),
                "git_commit": git_commit(), "packages": package_versions(), "sweep": config.name,
                "fidelity": config.fidelity or fidelity.DEFAULT}
        result.snapshot = store.save_sweep(_snapshot(config, plan, store, jobs, force, started, prov,
                                                     executor),
                                           config.name, started)
        if on_start is not None:
            on_start(result)
        specs = {s.run_id: s for s in todo}
        bar = tqdm(total=len(todo), desc=config.name, unit="run", file=progress_file or sys.stderr,
                   disable=not progress or not todo, dynamic_ncols=True, mininterval=0.5, smoothing=0.05)
        in_process = getattr(executor, "name", "") == "process" and getattr(executor, "jobs", 0) == 1
        root = str(Path(store.root).resolve())
        sink = on_run_progress
        if sink is None and progress and todo:
            sink = _RunBars(progress_file or sys.stderr, run_progress_after)
        reporter, relay = sink, None
        if sink is not None and not in_process:   # runs in workers: their reports come back through the executor
            channel = getattr(executor, "progress_channel", None)
            reporter, relay = channel(root, sink) if channel is not None and todo else (None, None)
        run = SweepRun(kind.run, root, checkpoint_every, reporter, trajectory_every)
        outcomes = executor.run_specs(run, todo, kind.tables)
        signals = _Interrupts()
        try:
            for out in outcomes:
                if relay is not None:
                    relay.finished(out.run_id)
                elif isinstance(sink, _RunBars):
                    sink.close(out.run_id)
                spec = specs[out.run_id]
                with signals.deferred():   # a run is stored and counted together, or not at all
                    store.write_run(RunRecord(
                        kind=spec.kind, run_id=spec.run_id, status=out.status, params=spec.params,
                        settings=spec.settings, results=out.results, error=out.error, tables=out.tables,
                        prov={**prov, "wall_time_s": out.wall_time_s, "host": out.host,
                              "timestamp_utc": out.timestamp_utc}), kind)
                    if out.status == "ok":
                        result.ok.append(spec)
                    else:
                        result.failed.append((spec, out.error or ""))
                        bar.set_postfix(failed=len(result.failed), refresh=False)
                bar.update(1)
        except KeyboardInterrupt:
            result.interrupted = True
        except ExecutorLost as exc:  # e.g. the dask scheduler went away: keep what finished
            result.lost = str(exc)
        finally:
            outcomes.close()
            if relay is not None:
                relay.close()
            bar.close()
            if isinstance(sink, _RunBars):
                sink.close()
            signals.restore()
    result.wall_time_s = time.perf_counter() - t0
    return result


class _Interrupts:
    """Treat SIGTERM (a batch scheduler's time limit, ``kill``) like Ctrl-C while runs execute:
    the workers are stopped, finished runs are kept. Inside :meth:`deferred` both signals wait
    until the block ends, so that a run written to the store is also counted in the summary
    ("ran N"). ``restore()`` puts the previous handlers back."""

    def __init__(self) -> None:
        self._defer = False
        self._pending = False
        self._previous: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._previous[sig] = signal.signal(sig, self._handler)

    def _handler(self, signum, frame) -> None:
        if self._defer:
            self._pending = True
        else:
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def deferred(self):
        self._defer = True
        try:
            yield
        finally:
            self._defer = False
        if self._pending:
            raise KeyboardInterrupt

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def _snapshot(config: SweepConfig, plan: Plan, store: RunStore, jobs: int, force: bool, started,
              prov: dict, executor: Any) -> dict:
    doc = config.resolved()
    doc["sweep"] = {
        "started_utc": started,
        "source": str(config.source or ""),
        "store": str(store.root.resolve()),
        "executor": executor.name,    # with a dask scheduler, its address instead of jobs
        **({"scheduler": executor.scheduler} if getattr(executor, "scheduler", None) else {"jobs": jobs}),
        "force": force,
        "host": host(),
        "code_version": prov["code_version"],
        "git_commit": prov["git_commit"],
        "packages": prov["packages"],
        "n_runs": len(plan.runs),
        "n_done": len(plan.done),
        "n_retry": len(plan.retry),
        "n_new": len(plan.new),
        "n_forced": len(plan.forced),
        "run_ids": [r.run_id for r in plan.runs],
    }
    return doc
