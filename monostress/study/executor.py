"""Executors: run specifications in, :class:`Outcome` records out, as runs finish.

:func:`execute_run` is the one function that runs a run, in-process (``jobs=1``) or in a worker
of a ``spawn`` process pool (``jobs>1``); both paths give the same numbers. A run that raises is
an outcome with status ``failed`` and the error text; the sweep carries on.

Threads: every run, on every executor, runs single-threaded (:func:`one_thread`): BLAS/OpenMP
pools capped to 1 with threadpoolctl and numba's threads set to 1 with ``numba.set_num_threads``
around the run (restored afterwards, so an in-process ``-j 1`` sweep or ``monostress simulate``
leaves its caller's threads alone), and ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``,
``MKL_NUM_THREADS`` = 1 for BLAS libraries the run loads first. Workers are also started with
those and ``NUMBA_NUM_THREADS`` = 1, so that N workers use N cores.

Memory: a run first makes the process keep the memory it frees (:func:`keep_freed_memory`, glibc
only): without it, every temporary array above glibc's mmap threshold is handed back to the kernel
when freed and its pages are faulted in, zeroed, again at the next evaluation (87 million minor
page faults, 5 % of the CPU time as system time in a 200-strain N = 1024 run). Numbers are not
changed by it (same bits).

Workers die with their parent: the pool's initializer sets the Linux parent-death signal
(``prctl(PR_SET_PDEATHSIG, SIGKILL)``) and starts a watchdog thread that exits the worker when its
parent changes (any platform), so a ``kill -9`` of the sweep leaves no worker behind (and the
multiprocessing resource tracker, whose pipe the workers hold, then exits too).

At most ``jobs`` runs are in flight; if a worker dies (a segfault, the OOM killer), the runs that
were in flight are rerun each in a fresh single-worker pool, so that only the run that kills its
worker is recorded as failed.

Progress of runs in workers (:meth:`ProcessExecutor.progress_channel`): a worker's run reports
``(done, total)`` through :class:`FileProgress`, which writes ``<store>/.progress/<run_id>.json``
(to a temporary name, then renamed: never torn) at most every :data:`PROGRESS_EVERY_S` seconds;
a thread of the sweep process (:class:`FileProgressRelay`) reads the directory every
:data:`PROGRESS_POLL_S` seconds and hands each new report to the sweep's progress bars. Files
rather than a ``multiprocessing`` queue: a worker killed in the middle of a write to a shared
queue can leave its lock held or a message torn, which would stall the other workers or the
sweep; a killed writer of a file leaves at most a stale file, removed when its run's outcome
arrives. Reporting never raises into the run and changes nothing the run computes; the
directory is removed when the sweep ends (and by the next sweep's recovery after a ``kill -9``).

:class:`ProcessExecutor` wraps :func:`run_specs` as an executor object; the Dask executor
(:mod:`monostress.study.dask_executor`, imported only when asked for) has the same
``run_specs(run, specs, schemas)`` method and yields the same outcomes (it calls
:func:`execute_run` on its workers).
"""

from __future__ import annotations

import json
import multiprocessing
import numbers
import os
import pickle
import re
import shutil
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from ..errors import InputError, MonostressError
from .plan import RunSpec
from .provenance import host, utc_now

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
_RESULT_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
MAX_ERROR_CHARS = 8000
#: How often a pool worker checks that its parent is still alive (the fallback of the parent-death
#: signal), in seconds.
WATCHDOG_S = 0.5
_PR_SET_PDEATHSIG = 1


#: The store's directory of pool workers' progress reports (hidden; removed when the sweep ends).
PROGRESS_DIR = ".progress"
#: A worker reports a run's progress at most this often, in seconds (its first and last report always).
PROGRESS_EVERY_S = 1.0
#: How often the sweep process reads the reports of pool workers, in seconds.
PROGRESS_POLL_S = 0.5


class ExecutorLost(MonostressError):
    """The executor cannot go on (e.g. the connection to a dask scheduler was lost): the runs
    that finished are stored, the others were not run."""


@dataclass
class Outcome:
    """What one run produced."""

    run_id: str
    status: str                           # "ok" | "failed"
    results: dict[str, float]
    error: str | None
    wall_time_s: float
    host: str
    timestamp_utc: datetime               # when the run started
    tables: dict[str, Any] = field(default_factory=dict)   # name -> pyarrow.Table


def available_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def format_error(exc: BaseException) -> str:
    """``Type: message`` then the last frames of the traceback, one line each."""
    te = traceback.TracebackException.from_exception(exc)
    head = "".join(te.format_exception_only()).strip()
    frames = list(te.stack)[-8:]
    lines = [head, "Traceback (innermost last):"]
    lines += [f"  {os.path.basename(f.filename)}:{f.lineno} in {f.name}: {(f.line or '').strip()}"
              for f in frames]
    text = "\n".join(lines)
    return text if len(text) <= MAX_ERROR_CHARS else text[:MAX_ERROR_CHARS] + "\n  [truncated]"


def _normalise(out: Any, schemas: Mapping[str, Any]) -> tuple[dict[str, float], dict[str, Any]]:
    if isinstance(out, Mapping):
        results, tables = out, {}
    elif hasattr(out, "results") and hasattr(out, "tables"):   # a RunOutput, or the physics' own
        results, tables = out.results, out.tables
    else:
        raise TypeError(f"the run function returned {type(out).__name__}; expected a mapping "
                        f"{{name: number}} or an object with results and tables (a RunOutput)")
    res: dict[str, float] = {}
    for k, v in results.items():
        if not isinstance(k, str) or not _RESULT_NAME.match(k):
            raise ValueError(f"result name {k!r} is not an identifier")
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise TypeError(f"result '{k}' = {v!r} is not a number")
        res[k] = float(v)
    tabs: dict[str, Any] = {}
    if tables:
        import pyarrow as pa
        for name, t in tables.items():
            if name not in schemas:
                raise ValueError(f"the run returned a table '{name}', which its kind does not declare "
                                 f"(declared: {', '.join(schemas) or 'none'})")
            schema = schemas[name]
            if isinstance(t, pa.Table):
                t = t.select(schema.names).cast(schema)
            else:
                t = pa.Table.from_pandas(t, schema=schema, preserve_index=False)
            tabs[name] = t
    return res, tabs


#: The variables :func:`one_thread` sets around an in-process run: the BLAS/OpenMP libraries read
#: them when they are loaded. Not NUMBA_NUM_THREADS: numba re-reads it at every compilation and
#: refuses a change once its threads run, so numba is capped through its API instead.
_BLAS_VARS = tuple(v for v in THREAD_VARS if v != "NUMBA_NUM_THREADS")


def _numba():
    """numba, imported if it is installed (so that its threads can be capped before a run uses
    them), or None."""
    numba = sys.modules.get("numba")
    if numba is None:
        import importlib.util
        try:
            if importlib.util.find_spec("numba") is None:
                return None
            import numba
        except Exception:
            return None
    return numba


KEEP_HEAP_BYTES = 1 << 30
"""Freed memory a process keeps for reuse instead of handing it back to the kernel
(:func:`keep_freed_memory`)."""


def keep_freed_memory() -> int:
    """Make glibc's malloc keep freed memory for reuse (process-wide, for the process's lifetime):
    arrays up to 256 MiB (32 MiB where glibc caps the threshold there) come from the heap rather
    than from mappings of their own, and up to :data:`KEEP_HEAP_BYTES` of free heap is kept rather
    than trimmed. Returns the mmap threshold set, in bytes; 0 (nothing changed) on other C
    libraries. Allocation only: a run computes the same bits either way. Measured at N = 1024
    (fast preset, one strain unit): minor page faults 270 000 -> 46 000, system time 0.7 -> 0.2 s,
    CPU time 5-8 % less (``benchmarks/bench_scale.py --system-malloc`` is the baseline)."""
    try:
        import ctypes
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return 0
    m_trim_threshold, m_mmap_threshold = -1, -3
    for threshold in (256 << 20, 32 << 20):
        if mallopt(m_mmap_threshold, threshold):
            return threshold if mallopt(m_trim_threshold, KEEP_HEAP_BYTES) else 0
    return 0


@contextmanager
def one_thread():
    """Run the block single-threaded, whatever the process: BLAS/OpenMP pools capped to one thread
    (threadpoolctl), numba's threads set to 1 (``numba.set_num_threads``), and ``OMP_NUM_THREADS``,
    ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` = 1 for a library first loaded inside the block
    (which then keeps that cap); all restored afterwards."""
    saved = {k: os.environ.get(k) for k in _BLAS_VARS}
    os.environ.update({k: "1" for k in _BLAS_VARS})
    numba = _numba()
    numba_threads = None
    if numba is not None:
        try:
            numba_threads = numba.get_num_threads()
            numba.set_num_threads(1)
        except Exception:  # no threading layer: numba runs single-threaded anyway
            numba_threads = None
    limiter = None
    try:
        from threadpoolctl import threadpool_limits
        limiter = threadpool_limits(limits=1)
    except Exception:  # threadpoolctl missing or confused by a library: the variables still cap new pools
        limiter = None
    try:
        yield
    finally:
        if limiter is not None:
            try:
                limiter.restore_original_limits()
            except Exception:
                pass
        if numba_threads is not None:
            try:
                numba.set_num_threads(numba_threads)
            except Exception:
                pass
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def execute_run(run: Callable[[RunSpec], Any], spec: RunSpec, schemas: Mapping[str, Any]) -> Outcome:
    """``run(spec)`` (a :class:`~monostress.study.runner.SweepRun`) on one thread
    (:func:`one_thread`), in a process that keeps its freed memory (:func:`keep_freed_memory`),
    never raising for the run's own errors (``Exception``; not ``KeyboardInterrupt``)."""
    keep_freed_memory()
    started = utc_now()
    t0 = time.perf_counter()
    try:
        with one_thread():
            out = run(spec)
        results, tables = _normalise(out, schemas)
        status, error = "ok", None
    except Exception as exc:
        results, tables, status, error = {}, {}, "failed", format_error(exc)
    return Outcome(spec.run_id, status, results, error, time.perf_counter() - t0, host(), started, tables)


def require_picklable(run: Callable, dumps: Callable, where: str, hint: str = "") -> None:
    """:class:`InputError` unless ``dumps`` (pickle's, or cloudpickle's for dask) can send ``run``
    to ``where``."""
    try:
        dumps(run)
    except Exception as exc:
        raise InputError(f"the kind's run function {run!r} cannot be sent to {where} ({exc}); make it a "
                         f"module-level function{hint}") from None


def _failed(spec: RunSpec, message: str) -> Outcome:
    return Outcome(spec.run_id, "failed", {}, message, 0.0, host(), utc_now())


@contextmanager
def worker_environment():
    """Cap BLAS/OpenMP/numba threads to 1 in the environment workers are started with."""
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    os.environ.update({k: "1" for k in THREAD_VARS})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def die_with_parent(parent: int) -> None:
    """Make this process exit when ``parent`` (the pid that started it) dies: the Linux
    parent-death signal SIGKILL, and a daemon watchdog thread that exits when ``os.getppid()``
    changes (every :data:`WATCHDOG_S` s; the fallback elsewhere, and for a parent that died before
    the signal was set)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except Exception:  # no prctl (an exotic libc): the watchdog below still does it
            pass
    if os.getppid() != parent:  # the parent died before the signal was set
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(WATCHDOG_S)
        os._exit(1)

    threading.Thread(target=watch, name="monostress-parent-watchdog", daemon=True).start()


def _init_worker(parent: int | None = None) -> None:
    os.environ.update({k: "1" for k in THREAD_VARS})
    if parent is not None:
        die_with_parent(parent)


def _new_pool(jobs: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_init_worker, initargs=(os.getpid(),))


_DIED = ("the worker process died while running this run (killed by a signal, a segfault, or out "
         "of memory); rerun the sweep to retry")


def _isolated(run: Callable, specs: list[RunSpec], schemas, jobs: int) -> Iterator[Outcome]:
    """Run ``specs`` each in its own one-worker pool (``jobs`` at a time), so that a run that
    kills its worker is the only one recorded as failed."""
    for i in range(0, len(specs), jobs):
        chunk = specs[i:i + jobs]
        pools = [_new_pool(1) for _ in chunk]
        finished = False
        try:
            futures = [(pool.submit(execute_run, run, spec, schemas), spec) for pool, spec in zip(pools, chunk)]
            for fut, spec in futures:
                try:
                    yield fut.result()
                except BrokenProcessPool:
                    yield _failed(spec, _DIED)
                except Exception as exc:
                    yield _failed(spec, format_error(exc))
            finished = True
        finally:
            for pool in pools:
                if not finished:
                    _terminate_workers(pool)
                pool.shutdown(wait=finished, cancel_futures=True)


def run_specs(run: Callable, specs: Iterable[RunSpec], schemas: Mapping[str, Any] | None = None,
              jobs: int = 1) -> Iterator[Outcome]:
    """Yield one :class:`Outcome` per spec, as runs finish: in-process for ``jobs == 1``, else on
    a spawn process pool of ``jobs`` workers."""
    schemas = dict(schemas or {})
    specs = list(specs)
    if jobs < 1:
        raise InputError(f"jobs must be >= 1, got {jobs}")
    if jobs == 1:
        for spec in specs:
            yield execute_run(run, spec, schemas)
        return
    require_picklable(run, pickle.dumps, "worker processes", ", or use -j 1")
    if not specs:
        return
    queue = deque(specs)
    with worker_environment():
        pool = _new_pool(min(jobs, len(specs)))
        inflight: dict[Any, RunSpec] = {}
        finished = False
        try:
            while queue or inflight:
                broken = False
                while queue and len(inflight) < jobs:
                    spec = queue.popleft()
                    try:
                        inflight[pool.submit(execute_run, run, spec, schemas)] = spec
                    except BrokenProcessPool:  # broke since the last completion
                        queue.appendleft(spec)
                        broken = True
                        break
                lost: list[RunSpec] = []
                if not broken:
                    done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                    for fut in done:
                        spec = inflight.pop(fut)
                        try:
                            yield fut.result()
                        except BrokenProcessPool:
                            lost.append(spec)
                        except Exception as exc:  # e.g. a result that cannot be pickled back
                            yield _failed(spec, format_error(exc))
                if broken or lost:  # the pool is dead, and every run in flight with it
                    lost += list(inflight.values())
                    inflight.clear()
                    pool.shutdown(wait=True, cancel_futures=True)
                    yield from _isolated(run, lost, schemas, jobs)
                    pool = _new_pool(min(jobs, max(1, len(queue))))
            finished = True
        finally:
            if not finished:  # interrupted (Ctrl-C, or the consumer stopped): stop the workers now
                _terminate_workers(pool)
            pool.shutdown(wait=finished, cancel_futures=True)


# ---- progress of runs in workers ------------------------------------------------------------

_last_report: dict[str, float] = {}


def report_due(run_id: str, done: float, total: float) -> bool:
    """Whether a worker should pass on this report of ``run_id``: its first, its last (``done >=
    total``) and otherwise at most one every :data:`PROGRESS_EVERY_S` seconds."""
    now = time.monotonic()
    last = _last_report.get(run_id)
    finished = done >= total
    if last is not None and not finished and now - last < PROGRESS_EVERY_S:
        return False
    if finished:
        _last_report.pop(run_id, None)
    else:
        _last_report[run_id] = now
    return True


@dataclass(frozen=True)
class FileProgress:
    """A pool worker's progress callback (picklable), ``(run_id, done, total)``: writes
    ``<directory>/<run_id>.json`` atomically, throttled (:func:`report_due`). Never raises, and does
    nothing once the sweep has removed the directory (a worker never creates it)."""

    directory: str

    def __call__(self, run_id: str, done: float, total: float) -> None:
        try:
            if not report_due(run_id, done, total):
                return
            d = Path(self.directory)
            tmp = d / f".{run_id}.{os.getpid()}.tmp"
            tmp.write_text(json.dumps({"done": float(done), "total": float(total)}))
            os.replace(tmp, d / f"{run_id}.json")
        except Exception:   # progress is best effort: a full disk, a removed directory, odd numbers
            pass


class ProgressRelay:
    """The sweep process's end of a progress channel: each report ``(run_id, done, total)``, from
    whatever thread, goes to ``sink`` (under a lock), except reports of runs already
    :meth:`finished` (a late report must not reopen a closed bar). ``sink.close(run_id)``, if the
    sink has it, is called when a run finishes."""

    def __init__(self, sink: Callable[[str, float, float], None]) -> None:
        self.sink = sink
        self._lock = threading.Lock()
        self._finished: set[str] = set()

    def report(self, run_id: str, done: float, total: float) -> None:
        with self._lock:
            if run_id in self._finished:
                return
            try:
                self.sink(run_id, float(done), float(total))
            except Exception:
                pass

    def finished(self, run_id: str) -> None:
        with self._lock:
            self._finished.add(run_id)
            close = getattr(self.sink, "close", None)
            if close is not None:
                try:
                    close(run_id)
                except Exception:
                    pass
        self._forget(run_id)

    def _forget(self, run_id: str) -> None:
        pass

    def close(self) -> None:
        pass


class FileProgressRelay(ProgressRelay):
    """Reads the pool workers' reports (:class:`FileProgress`) every :data:`PROGRESS_POLL_S`
    seconds on a daemon thread; :meth:`close` stops it and removes the directory."""

    def __init__(self, directory: Path, sink: Callable[[str, float, float], None]) -> None:
        super().__init__(sink)
        self.directory = Path(directory)
        self._seen: dict[str, tuple[float, float]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="monostress-progress", daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        while not self._stop.wait(PROGRESS_POLL_S):
            self.poll()

    def poll(self) -> None:
        try:
            names = sorted(os.listdir(self.directory))
        except OSError:
            return
        for name in names:
            if name.startswith(".") or not name.endswith(".json"):
                continue
            run_id = name[:-len(".json")]
            try:
                got = json.loads((self.directory / name).read_text())
                report = (float(got["done"]), float(got["total"]))
            except (OSError, ValueError, KeyError, TypeError):
                continue
            if self._seen.get(run_id) != report:
                self._seen[run_id] = report
                self.report(run_id, *report)

    def _forget(self, run_id: str) -> None:
        try:
            (self.directory / f"{run_id}.json").unlink()
        except OSError:
            pass

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        shutil.rmtree(self.directory, ignore_errors=True)


@dataclass
class ProcessExecutor:
    """:func:`run_specs` as an executor object: in-process for ``jobs == 1``, else a spawn pool."""

    jobs: int = 1
    name = "process"
    scheduler = None

    def describe(self) -> str:
        return "in-process" if self.jobs == 1 else f"up to {self.jobs} workers"

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, *exc) -> None:
        pass  # each run_specs call starts and stops its own pool

    def run_specs(self, run: Callable, specs: Iterable[RunSpec],
                  schemas: Mapping[str, Any] | None = None) -> Iterator[Outcome]:
        return run_specs(run, specs, schemas, self.jobs)

    def progress_channel(self, store_root: str | os.PathLike,
                         sink: Callable[[str, float, float], None]) -> tuple[Callable, ProgressRelay]:
        """For runs in pool workers: ``(reporter, relay)``, the workers' picklable progress callback
        and the sweep process's end, which calls ``sink(run_id, done, total)`` (the module
        docstring); close the relay when the sweep ends."""
        d = Path(store_root) / PROGRESS_DIR
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True, exist_ok=True)
        return FileProgress(str(d)), FileProgressRelay(d, sink)


def _terminate_workers(pool: ProcessPoolExecutor) -> None:
    """Stop the workers of ``pool`` without waiting for their runs (nothing of theirs is stored)."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            proc.terminate()
        except Exception:
            pass
