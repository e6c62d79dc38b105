"""The Dask executor: the runs of a sweep as ``dask.distributed`` futures.

Same contract as the process pool of :mod:`monostress.study.executor`: run specifications in,
:class:`~monostress.study.executor.Outcome` records out as runs finish, the calling process
writing the store. Each run is :func:`~monostress.study.executor.execute_run` on a worker, so
both executors give the same numbers.

- ``DaskExecutor(scheduler=None, jobs=N)``: a ``LocalCluster`` of N one-thread worker processes,
  started on the first run (nothing is started for a sweep with nothing to run), its workers
  spawned with ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` and
  ``NUMBA_NUM_THREADS`` = 1; this process's environment is restored when it closes.
- ``DaskExecutor(scheduler="tcp://host:port")``: an existing cluster (``dask scheduler`` plus
  ``dask worker`` processes, dask-jobqueue, ...), connected to on :meth:`DaskExecutor.open` so
  that an unreachable address is an input error before anything is planned or written. The
  connection is first probed (:func:`probe_scheduler`): TCP connect, dask's handshake and an
  ``identity`` request must all complete within ``connect_timeout`` seconds (default
  :data:`DEFAULT_CONNECT_TIMEOUT` = 10; ``monostress sweep --connect-timeout``), and the peer must
  say it is a scheduler; anything else (nothing listening, a web server, a dask worker) is a
  one-line input error instead of a hang.

At most as many runs are in flight as the cluster has worker threads (re-read every second, so
workers that join later are used). A run that raises is a failed outcome (``execute_run``). A
worker that dies takes its runs with it; the scheduler reruns them elsewhere and gives up on a
run whose workers died ``distributed.scheduler.allowed-failures`` + 1 times (dask's default: 3),
which is then a failed outcome ("the worker process died ..."). A worker whose monostress or numerical packages
differ from this process's fails its runs instead of computing them (the store records this
process's versions). Losing the scheduler raises :class:`~monostress.study.executor.ExecutorLost`.

Progress of the runs (:meth:`DaskExecutor.progress_channel`): a worker's run reports ``(done,
total)`` as a dask event (:class:`DaskProgress`, ``Worker.log_event`` on a topic of this sweep,
throttled like the process pool's), which the scheduler forwards to this process's subscription
(``Client.subscribe_topic``): nothing on disk, so no shared file system is needed, and a worker
that dies takes nothing with it but its own reports.

Dask is optional (``pip install 'monostress[dask]'``); this module imports it only when used.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import logging
import os
import re
import sys
import time
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import InputError
from .executor import (
    THREAD_VARS,
    ExecutorLost,
    Outcome,
    ProgressRelay,
    _failed,
    execute_run,
    format_error,
    report_due,
    require_picklable,
)
from .plan import RunSpec
from .provenance import code_version, package_versions

INSTALL_HINT = "pip install 'monostress[dask]'"
DIED = ("the worker process died while running this run (killed by a signal, a segfault, or out "
        "of memory), on every worker dask tried; rerun the sweep to retry")
CAPACITY_REFRESH_S = 1.0
_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]]+):(\d{1,5})$")
POLL_S = 0.02
#: Seconds a connection to ``--scheduler`` may take, TCP connect, handshake and first reply in all.
DEFAULT_CONNECT_TIMEOUT = 10.0
#: a local cluster whose workers all fail to come back fails the waiting runs instead of hanging
LOCAL_NO_WORKERS_TIMEOUT = "120s"


def require_dask() -> None:
    """Raise a one-line :class:`InputError` unless ``dask.distributed`` can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError as exc:
        raise InputError(f"--executor dask needs dask.distributed, which is not installed "
                         f"({exc}); install it with: {INSTALL_HINT}") from None


def check_address(address: str) -> str:
    """``address`` if it is ``tcp://host:port`` (or ``tls://``), else an :class:`InputError`."""
    m = _ADDRESS.match(address)
    if not m or not 0 < int(m.group(3)) < 65536:
        raise InputError(f"--scheduler: {address!r} is not a dask scheduler address "
                         f"(tcp://host:port, e.g. tcp://10.0.0.5:8786)")
    return address


def probe_scheduler(address: str, timeout: float = DEFAULT_CONNECT_TIMEOUT) -> None:
    """Check within ``timeout`` seconds, in all, that a dask scheduler answers at ``address``:
    connect (no longer than dask's own ``distributed.comm.timeouts.connect`` either), dask's
    handshake, and an ``identity`` request whose reply says ``Scheduler``. Otherwise a one-line
    :class:`InputError` (a plain web server, say, accepts the connection and never answers the
    handshake, where ``distributed.Client`` would wait for ever)."""
    import asyncio
    import concurrent.futures as cf

    import dask
    from dask.utils import parse_timedelta
    from distributed.comm import connect

    tcp = min(timeout, parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), default="seconds"))

    async def ask():
        comm = await connect(address, timeout=tcp)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    def run():  # its own event loop, in its own thread (the caller may be inside one)
        return asyncio.run(asyncio.wait_for(ask(), timeout))

    where = f"cannot connect to the dask scheduler at {address}"
    with cf.ThreadPoolExecutor(1, thread_name_prefix="monostress-probe") as pool:
        try:
            reply = pool.submit(run).result()
        except TimeoutError:
            raise InputError(f"{where}: no dask scheduler answered within {timeout:g} s (the connection and "
                             f"dask's handshake; --connect-timeout sets the limit)") from None
        except Exception as exc:
            raise InputError(f"{where}: {' '.join(str(exc).split()) or type(exc).__name__}") from None
    kind = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
    if kind != "Scheduler":
        raise InputError(f"{where}: the peer is not a dask scheduler (it says it is a {kind})")


def _expected_versions() -> dict[str, str]:
    return {"monostress": code_version(), **json.loads(package_versions())}


def run_on_worker(run: Callable, spec: RunSpec, schemas: Mapping[str, Any],
                  expected: Mapping[str, str]) -> Outcome:
    """The task a worker runs: cap threads, check versions, :func:`execute_run` (which also pins
    BLAS and numba to one thread around the run)."""
    # numba reads NUMBA_NUM_THREADS on import (in the run) and at every compilation, when a
    # change is an error once its threads run: set it only before numba is imported
    os.environ.update({k: "1" for k in THREAD_VARS if k != "NUMBA_NUM_THREADS" or "numba" not in sys.modules})
    here = _expected_versions()
    differ = [f"{k} {here.get(k)} (the sweep has {v})" for k, v in expected.items() if here.get(k) != v]
    if differ:
        return _failed(spec, "this dask worker runs different code than the sweep: "
                       + ", ".join(differ) + "; install the same versions on every worker")
    return execute_run(run, spec, schemas)


def local_pre_spawn_environ() -> dict[str, Any]:
    """dask's ``distributed.nanny.pre-spawn-environ`` for our workers: the thread caps, and not
    dask's default ``MALLOC_TRIM_THRESHOLD_`` (setting it turns off glibc's adaptive mmap
    threshold; it makes numba's first compilation in a worker ~4x slower)."""
    import dask
    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
    env["MALLOC_TRIM_THRESHOLD_"] = None  # None: not set (an explicit one in os.environ is inherited)
    env.update({k: "1" for k in THREAD_VARS})
    return env


@dataclass(frozen=True)
class DaskProgress:
    """A dask worker's progress callback (picklable), ``(run_id, done, total)``: a dask event on
    ``topic``, throttled (:func:`~monostress.study.executor.report_due`). Never raises."""

    topic: str

    def __call__(self, run_id: str, done: float, total: float) -> None:
        try:
            if not report_due(run_id, done, total):
                return
            from distributed import get_worker
            get_worker().log_event(self.topic, {"run_id": run_id, "done": float(done), "total": float(total)})
        except Exception:   # not on a worker, a closing worker: progress is best effort
            pass


class _DaskRelay(ProgressRelay):
    """This process's end: subscribed to the topic once the client exists; :meth:`close`
    unsubscribes."""

    def __init__(self, executor: DaskExecutor, topic: str, sink: Callable[[str, float, float], None]) -> None:
        super().__init__(sink)
        self.executor, self.topic, self.client = executor, topic, None

    def subscribe(self, client) -> None:
        if self.client is None:
            client.subscribe_topic(self.topic, self._handle)
            self.client = client

    def _handle(self, event) -> None:
        try:
            _, msg = event
            self.report(str(msg["run_id"]), float(msg["done"]), float(msg["total"]))
        except Exception:
            pass

    def close(self) -> None:
        client, self.client = self.client, None
        if self.executor._relay is self:
            self.executor._relay = None
        if client is not None:
            try:
                client.unsubscribe_topic(self.topic)
            except Exception:
                pass


class _RestoreEnviron:
    """Put back this process's whole environment: dask's nannies (which live in this process for
    a ``LocalCluster``) write their ``pre-spawn-environ`` into ``os.environ`` at every (re)start
    of a worker."""

    def __init__(self) -> None:
        self.saved = dict(os.environ)

    def restore(self) -> None:
        for k in set(os.environ) - set(self.saved):
            os.environ.pop(k, None)
        for k, v in self.saved.items():
            if os.environ.get(k) != v:
                os.environ[k] = v


class DaskExecutor:
    """Runs specs on a dask cluster: a local one (``scheduler=None``, ``jobs`` workers) or the one
    whose scheduler listens at ``scheduler``. Use as a context manager (or ``open``/``close``)."""

    name = "dask"

    def __init__(self, scheduler: str | None = None, jobs: int = 1, *,
                 connect_timeout: float = DEFAULT_CONNECT_TIMEOUT) -> None:
        if jobs < 1:
            raise InputError(f"jobs must be >= 1, got {jobs}")
        require_dask()
        self.scheduler = None if scheduler is None else check_address(scheduler)
        self.jobs = jobs
        self.connect_timeout = connect_timeout
        self.client = None
        self.cluster = None
        self._environ: _RestoreEnviron | None = None
        self._capacity = (0.0, 0)  # (monotonic time read, threads)
        self._lost = False
        self._relay: _DaskRelay | None = None

    # -- lifecycle ---------------------------------------------------------------------------
    def __enter__(self) -> DaskExecutor:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def open(self) -> DaskExecutor:
        """Connect to ``scheduler`` now, within ``connect_timeout`` seconds (an :class:`InputError`
        if that fails, or if what answers is not a dask scheduler); a local cluster waits for the
        first run."""
        if self.scheduler is not None and self.client is None:
            from distributed import Client
            timeout = DEFAULT_CONNECT_TIMEOUT if self.connect_timeout is None else float(self.connect_timeout)
            probe_scheduler(self.scheduler, timeout)
            try:
                self.client = Client(self.scheduler, set_as_default=False, timeout=timeout)
            except Exception as exc:
                raise InputError(f"cannot connect to the dask scheduler at {self.scheduler}: "
                                 f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
        return self

    def _local_client(self, n_workers: int):
        import dask
        from distributed import Client, LocalCluster
        caps = {k: "1" for k in THREAD_VARS}
        self._environ = _RestoreEnviron()
        os.environ.update(caps)  # dask lets the environment override its pre-spawn-environ
        cfg = {"distributed.nanny.pre-spawn-environ": local_pre_spawn_environ()}
        if dask.config.get("distributed.scheduler.no-workers-timeout") is None:
            cfg["distributed.scheduler.no-workers-timeout"] = LOCAL_NO_WORKERS_TIMEOUT
        with dask.config.set(cfg):
            self.cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                        dashboard_address=":0", silence_logs=logging.ERROR, env=caps)
        self.client = Client(self.cluster, set_as_default=False)
        return self.client

    def close(self) -> None:
        """Disconnect; a local cluster is shut down (its workers stopped) and the environment of
        this process restored."""
        client, cluster, self.client, self.cluster = self.client, self.cluster, None, None
        quiet = logging.getLogger("distributed.client")
        level = quiet.level
        if self._lost:  # closing stops the client's reconnection attempts, which it logs as errors
            quiet.setLevel(logging.CRITICAL)
        try:
            if client is not None:
                try:
                    client.close(timeout=10)
                except Exception:
                    pass
            if cluster is not None:
                try:
                    cluster.close(timeout=10)
                except Exception:
                    pass
        finally:
            quiet.setLevel(level)
            self._lost = False
            if self._environ is not None:
                self._environ.restore()
                self._environ = None

    def describe(self) -> str:
        if self.scheduler is not None:
            return f"dask scheduler {self.scheduler}"
        return f"dask local cluster of up to {self.jobs} workers"

    def progress_channel(self, store_root, sink: Callable[[str, float, float], None]) -> tuple[Callable, ProgressRelay]:
        """For runs on the cluster: ``(reporter, relay)``, the workers' picklable progress callback
        (dask events on a topic of this sweep) and this process's end, which calls ``sink(run_id,
        done, total)``; close the relay when the sweep ends. ``store_root`` is not used (workers
        need no access to the store)."""
        relay = _DaskRelay(self, f"monostress-progress-{uuid.uuid4().hex[:12]}", sink)
        self._relay = relay
        if self.client is not None:
            relay.subscribe(self.client)
        return DaskProgress(relay.topic), relay

    # -- running -----------------------------------------------------------------------------
    def _threads(self, client) -> int:
        """Worker threads of the cluster (at least 1), re-read at most once a second."""
        if self.cluster is not None:
            return len(self.cluster.workers)  # fixed size; one thread each
        t, n = self._capacity
        now = time.monotonic()
        if now - t >= CAPACITY_REFRESH_S:
            try:
                n = sum(client.nthreads().values())
            except Exception:
                n = n or 1
            self._capacity = (now, n)
        return max(1, n)

    def run_specs(self, run: Callable, specs: Iterable[RunSpec],
                  schemas: Mapping[str, Any] | None = None) -> Iterator[Outcome]:
        """Yield one :class:`Outcome` per spec, as runs finish (see the module docstring)."""
        schemas = dict(schemas or {})
        specs = list(specs)
        if not specs:
            return
        import cloudpickle
        require_picklable(run, cloudpickle.dumps, "dask workers")
        from distributed import as_completed

        client = self.client or self._local_client(min(self.jobs, len(specs)))
        if self._relay is not None:
            try:
                self._relay.subscribe(client)
            except Exception:   # progress is best effort
                pass
        expected = _expected_versions()
        prefix = f"monostress-run-{uuid.uuid4().hex[:8]}"
        queue = deque(specs)
        inflight: dict[Any, RunSpec] = {}
        done_iter = as_completed(loop=client.loop)
        try:
            while queue or inflight:
                if queue and len(inflight) < self._threads(client):
                    self._check_connected(client)
                    while queue and len(inflight) < self._threads(client):
                        spec = queue.popleft()
                        fut = client.submit(run_on_worker, run, spec, schemas, expected,
                                            key=f"{prefix}-{spec.run_id}", pure=False)
                        inflight[fut] = spec
                        done_iter.add(fut)
                batch = done_iter.next_batch(block=False)
                if not batch:
                    time.sleep(POLL_S)
                    continue
                for fut in batch:
                    spec = inflight.pop(fut)
                    out = self._outcome(fut, spec)
                    yield out
        finally:
            if inflight and not self._lost:  # interrupted: drop what is still running
                try:
                    client.cancel(list(inflight), force=True)
                except Exception:
                    pass

    def _check_connected(self, client) -> None:
        if client.status not in ("running", "connecting", "newly-created"):
            self._lost = True
            raise ExecutorLost(f"lost the connection to the dask scheduler "
                               f"{self.scheduler or '(local cluster)'} (client {client.status})")

    def _outcome(self, fut, spec: RunSpec) -> Outcome:
        from distributed import KilledWorker
        try:
            out = fut.result()
        except KilledWorker as exc:
            return _failed(spec, f"{DIED}\n  dask: {exc}")
        except (asyncio.CancelledError, concurrent.futures.CancelledError) as exc:  # not Exception
            self._lost = True
            reason = getattr(exc, "reason", None) or "unknown"
            raise ExecutorLost(f"lost the dask scheduler {self.scheduler or 'of the local cluster'}: "
                               f"dask cancelled the runs in flight ({reason})") from None
        except Exception as exc:  # the task raised outside execute_run (e.g. unpickling the run)
            return _failed(spec, format_error(exc))
        finally:
            fut.release()
        if not isinstance(out, Outcome) or out.run_id != spec.run_id:
            return _failed(spec, f"a dask worker returned {type(out).__name__} for run {spec.run_id}")
        return out
