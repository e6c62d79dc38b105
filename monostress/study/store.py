"""The run store: each table of a kind is one Parquet dataset, one file per run, written atomically.

Layout, schema version 2 (``docs/study.md`` has the full description and the schema)::

    <root>/STORE.json                          {"format": "monostress-run-store", "schema_version": 2}
    <root>/.lock                               held (flock) by a running sweep
    <root>/.progress/<run_id>.json             progress of runs in pool workers, while a sweep runs
    <root>/<kind>/summary/<run_id>.parquet     one row per run, ok or failed (``status`` column)
    <root>/<kind>/<table>/<run_id>.parquet     the extra tables the kind declares (``blocks``, ``series``)
    <root>/<kind>/<dataset>/.tmp-*, .old-*     a file being written / being replaced (hidden, no .parquet)
    <root>/sweeps/<UTC time>-<name>.toml       resolved config of every sweep
    <root>/checkpoints/<kind>/<run_id>.npz     a long run's last checkpoint
    <root>/trajectories/<kind>/<run_id>.gsd    a run's trajectory, when asked for
    <root>/quarantine/<UTC time>/...           files set aside by ``monostress db check --repair``

So each dataset directory is read without monostress, one row per run in the summary::

    pd.read_parquet("<root>/sd/summary")
    polars.scan_parquet("<root>/sd/summary/*.parquet").collect()
    duckdb.sql("select avg(\\"result.eta\\") from '<root>/sd/summary/*.parquet'")

because every file of a dataset carries the dataset's one full schema (declared parameter and
setting types, every result column any run of the kind has, nulls typed as their column): a
write that brings a new column first rewrites the kind's other files with it (each file
atomically), so that readers never merge, drop or mistype columns.

**Writing** (:meth:`RunStore.write_run`): each file of the run is written to a hidden temporary
name in its dataset directory and flushed; the run's previous files (a retried failed run,
``--force``) are renamed to hidden ``.old-*`` names, summary first; then each table is renamed
to ``<run_id>.parquet`` and the summary last, so that a visible summary means a complete run.
Every file of one write carries the same random *write token* in its Parquet metadata
(``monostress.write``); the summary also lists the tables written (``monostress.tables``) and
the status (``monostress.status``). The completeness check requires every listed table to carry
the summary's token, so a summary is never paired with another write's table.
:meth:`RunStore.recover` (run by every sweep, under the lock) removes ``.tmp-*`` files and
tables that have no summary (a write killed before its summary), and restores the ``.old-*``
files of a run whose replacement never got its summary in.

Reading uses one explicit pyarrow schema per table (:func:`summary_schema`,
:func:`extra_table_schema`): every file is cast to it and missing columns become nulls. A run is
*complete* only if its summary reads with the declared schema (one row, of that run id and kind,
the status its metadata gives) and every table it lists is there, of the same write, and reads
with its schema. Anything else is a *bad entry* (a :class:`Problem`): readers skip it with a
one-line warning naming it, a sweep does not count it as done (it recomputes the run and
replaces it), and :meth:`RunStore.check` (``monostress db check``) lists every one and can move
them to ``quarantine/``.

**Version 1** (``runs/<kind>/<run_id>.<status>/{summary,<table>}.parquet``) is converted by
:meth:`RunStore.migrate` (``monostress db migrate``; the first write of a sweep does it too), run
by run and crash-safely: a run is written in the new layout before its old directory is removed,
and ``STORE.json`` says version 2 only once every run is converted, so that a killed migration is
completed by the next one. Readers never migrate (reading never writes): on a version-1 store
they stop with one line saying to run ``monostress db migrate``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import secrets
import shutil
import sys
from collections.abc import Iterable, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pyarrow as pa
import pyarrow.parquet as pq

if TYPE_CHECKING:  # pandas is imported where tables are read, not when the store is
    import pandas as pd

from ..errors import InputError
from .kinds import _REGISTRY, Kind, load_plugins

SCHEMA_VERSION = 2
#: The layouts this code reads (1: only to migrate it).
KNOWN_SCHEMA_VERSIONS = (1, 2)
FORMAT = "monostress-run-store"
DEFAULT_STORE = "results/store"
STATUSES = ("ok", "failed")
QUARANTINE = "quarantine"
SUMMARY = "summary"
#: Names at the store's root that are not kinds (``runs``: the version-1 layout).
RESERVED = frozenset({"runs", "sweeps", "checkpoints", "trajectories", QUARANTINE})
#: Summary metadata: JSON list of the extra tables written with the run.
MANIFEST_KEY = b"monostress.tables"
#: Metadata of every file of a run: the random token of the write that made it.
WRITE_KEY = b"monostress.write"
#: Summary metadata: the run's status (so that planning reads footers only).
STATUS_KEY = b"monostress.status"
_FILE_RE = re.compile(r"^([0-9a-f]{32})\.parquet$")
_V1_ENTRY_RE = re.compile(r"^([0-9a-f]{32})\.(ok|failed)$")
_TABLE_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_KIND_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_HIDDEN_RE = re.compile(r"^\.(tmp|old)-([0-9a-f]+)-([0-9a-f]{32})$")

ARROW_TYPES: dict[type, pa.DataType] = {float: pa.float64(), int: pa.int64(), str: pa.string(),
                                        bool: pa.bool_()}

#: Columns of every summary table, before the namespaced ``param.*``, ``setting.*``, ``result.*``.
SUMMARY_HEAD = pa.schema([
    ("prov.run_id", pa.string()),
    ("prov.kind", pa.string()),
    ("status", pa.string()),
])
#: Columns of every summary table, after the namespaced ones.
SUMMARY_TAIL = pa.schema([
    ("error", pa.string()),
    ("prov.model_version", pa.string()),
    ("prov.code_version", pa.string()),
    ("prov.git_commit", pa.string()),
    ("prov.packages", pa.string()),
    ("prov.wall_time_s", pa.float64()),
    ("prov.host", pa.string()),
    ("prov.timestamp_utc", pa.timestamp("us", tz="UTC")),
    ("prov.sweep", pa.string()),
    ("prov.fidelity", pa.string()),
    ("prov.store_schema", pa.int32()),
])
_FIXED_TYPES = {f.name: f.type for f in (*SUMMARY_HEAD, *SUMMARY_TAIL)}
REPAIR_HINT = "`monostress db check --repair` sets it aside; the next sweep recomputes it"


def summary_schema(params: Sequence[tuple[str, pa.DataType]], settings: Sequence[tuple[str, pa.DataType]],
                   results: Sequence[str]) -> pa.Schema:
    """The summary schema: head, ``param.<name>`` and ``setting.<name>`` typed as declared
    (float -> float64, int -> int64, str -> string, bool -> bool), ``result.<name>`` float64, tail."""
    fields = list(SUMMARY_HEAD)
    fields += [pa.field(f"param.{n}", t) for n, t in params]
    fields += [pa.field(f"setting.{n}", t) for n, t in settings]
    fields += [pa.field(f"result.{n}", pa.float64()) for n in results]
    fields += list(SUMMARY_TAIL)
    return pa.schema(fields, metadata={"monostress.table": SUMMARY,
                                       "monostress.store_schema": str(SCHEMA_VERSION)})


def extra_table_schema(kind_schema: pa.Schema, name: str) -> pa.Schema:
    """An extra table's schema: ``prov.run_id`` then the kind's declared columns."""
    return pa.schema([pa.field("prov.run_id", pa.string()), *kind_schema],
                     metadata={"monostress.table": name, "monostress.store_schema": str(SCHEMA_VERSION)})


@dataclass
class RunRecord:
    """Everything the store keeps of one run."""

    kind: str
    run_id: str
    status: str                                    # "ok" | "failed"
    params: Mapping[str, Any]
    settings: Mapping[str, Any]
    results: Mapping[str, float]
    prov: Mapping[str, Any]                        # model_version, code_version, git_commit, ...
    error: str | None = None
    tables: Mapping[str, pa.Table] = field(default_factory=dict)


@dataclass(frozen=True)
class Entry:
    """A stored run: its summary file ``path`` (``<root>/<kind>/summary/<run_id>.parquet``) and the
    status its metadata gives (``""`` if the footer cannot be read)."""

    kind: str
    run_id: str
    status: str
    path: Path
    token: str = field(default="", compare=False)                      # the write token of its files
    tables: tuple[str, ...] = field(default=(), compare=False)         # the tables written with it

    def table_path(self, table: str) -> Path:
        """Where the run's ``table`` is (``<root>/<kind>/<table>/<run_id>.parquet``)."""
        return self.path.parent.parent / table / self.path.name


@dataclass(frozen=True)
class Problem:
    """Something in the store that is not a complete, readable run (or a store-level fault).
    ``where``: ``<kind>/<run_id>`` for a run (``path`` its summary), ``<kind>/<dataset>/<name>``
    for a stray or orphaned file, ``STORE.json`` (``kind == ""``) for the store itself; ``what``
    is one line; ``entry``: a run's fault, which readers warn about when they skip the run."""

    kind: str
    name: str
    path: Path
    what: str
    run_id: str | None = None
    entry: bool = True

    @property
    def where(self) -> str:
        return f"{self.kind}/{self.name}" if self.kind else self.name

    def __str__(self) -> str:
        return f"{self.where}: {self.what}"


@dataclass
class CheckReport:
    """What :meth:`RunStore.check` found (and, with ``repair``, did)."""

    root: Path
    entries: int = 0                                   # runs (summary files) examined
    kinds: int = 0
    problems: list[Problem] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)     # harmless leftovers, cleaned by the next sweep
    repaired: list[str] = field(default_factory=list)  # one line per action taken
    unrepaired: list[str] = field(default_factory=list)

    @property
    def clean(self) -> bool:
        return not self.problems

    @property
    def ok(self) -> bool:
        """Nothing wrong is left: no problems, or every one repaired."""
        return not self.problems or (bool(self.repaired) and not self.unrepaired)


@dataclass
class MigrationReport:
    """What :meth:`RunStore.migrate` did: ``runs`` converted per kind, version-1 entries that were
    not complete runs (set aside under ``quarantine/``, one line each), whether there was
    anything to do."""

    root: Path
    needed: bool = False
    runs: dict[str, int] = field(default_factory=dict)
    set_aside: list[str] = field(default_factory=list)
    quarantine: Path | None = None

    @property
    def total(self) -> int:
        return sum(self.runs.values())


@dataclass
class MergeReport:
    """What :meth:`RunStore.merge` did: runs copied per kind (``replaced``: a failed run of the
    target replaced by the source's ok run), runs left as they were because the target already
    had them (``kept``), the source's incomplete entries skipped (one line each), and the
    trajectories, checkpoints and sweep records copied."""

    source: Path
    copied: dict[str, int] = field(default_factory=dict)
    replaced: int = 0
    kept: int = 0
    skipped: list[str] = field(default_factory=list)
    trajectories: int = 0
    checkpoints: int = 0
    sweeps: int = 0
    ok_after: dict[str, set] = field(default_factory=dict, repr=False)   # kind -> ok run ids after the merge

    @property
    def total(self) -> int:
        return sum(self.copied.values())


def _fsync(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _remove(path: Path) -> None:
    """Remove a file (or a directory a user left under a file's name)."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        try:
            path.unlink()
        except OSError:
            pass


def _exists(path: Path) -> bool:
    return path.exists() or path.is_symlink()


def _stderr_warning(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr, flush=True)


def _stderr_note(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _listdir(path: Path) -> list[str]:
    try:
        return sorted(os.listdir(path))
    except (FileNotFoundError, NotADirectoryError):
        return []


def _meta(schema: pa.Schema, key: bytes) -> str | None:
    raw = (schema.metadata or {}).get(key)
    if raw is None:
        return None
    try:
        return raw.decode()
    except UnicodeDecodeError:
        return None


@dataclass
class _KindFiles:
    """The directory listing of one kind: summaries and tables by run id, the names that do not
    belong, and the hidden leftovers of interrupted writes."""

    summaries: dict[str, Path] = field(default_factory=dict)
    tables: dict[str, dict[str, Path]] = field(default_factory=dict)
    stray: list[Problem] = field(default_factory=list)
    hidden: list[Path] = field(default_factory=list)


class RunStore:
    """A run store rooted at ``root`` (created on the first write).

    ``warn(message)`` is called once per bad entry a reader skips (default: one ``warning:``
    line on stderr); ``note(message)`` once when a write converts a version-1 store."""

    def __init__(self, root: str | os.PathLike, *, warn=None, note=None):
        self.root = Path(root)
        self.warn = warn or _stderr_warning
        self.note = note or _stderr_note
        self.plan_problems: list[Problem] = []         # bad entries the last existing() call found
        self._warned: set[tuple[str, str]] = set()
        self._verdicts: dict[tuple[Path, int], Problem | None] = {}
        self._schemas: dict[tuple[str, str], tuple[pa.Schema, int]] = {}   # dataset -> (schema, dir mtime)
        self._locked = False

    def __repr__(self) -> str:
        return f"RunStore({str(self.root)!r})"

    # ---- layout ------------------------------------------------------------------------------
    @property
    def sweeps_dir(self) -> Path:
        return self.root / "sweeps"

    @property
    def v1_runs_dir(self) -> Path:
        """Where the version-1 layout kept its runs (``runs/<kind>/<run_id>.<status>/``)."""
        return self.root / "runs"

    def kind_dir(self, kind: str) -> Path:
        return self.root / kind

    def dataset_dir(self, kind: str, table: str = SUMMARY) -> Path:
        """The Parquet dataset of ``kind``'s ``table`` (``summary`` or an extra table): one file
        per run, readable as a whole by pandas, Polars, DuckDB and pyarrow."""
        return self.root / kind / table

    def exists(self) -> bool:
        return self.root.is_dir()

    def check_location(self) -> None:
        """Refuse a store path that cannot be a directory: the path or one of its parents is a
        file, or ``sweeps``/``checkpoints``/... inside it are files (an :class:`InputError`)."""
        root = self.root
        if root.exists() and not root.is_dir():
            raise InputError(f"store {root} is a file, not a directory", key="store", value=str(root))
        if not root.exists():
            for parent in root.parents:
                if parent.exists() or parent.is_symlink():
                    if not parent.is_dir():
                        raise InputError(f"store {root}: {parent} is a file, not a directory", key="store",
                                         value=str(root))
                    break
            return
        for sub in sorted(RESERVED):
            p = root / sub
            if p.exists() and not p.is_dir():
                raise InputError(f"store {root}: {p} is a file, not a directory; this is not a run store "
                                 f"(or a damaged one)", key="store", value=str(root))

    def read_meta(self) -> dict | None:
        """``STORE.json``, checked (:meth:`check_version`); None if there is none."""
        self.check_location()
        meta = self.root / "STORE.json"
        if not (meta.exists() or meta.is_symlink()):
            return None
        where = f"store {self.root}"
        try:
            text = meta.read_text()
        except UnicodeDecodeError:
            raise InputError(f"{where}: STORE.json is not text; not a monostress run store") from None
        except OSError as exc:
            raise InputError(f"{where}: STORE.json cannot be read ({exc.strerror or exc})") from None
        try:
            info = json.loads(text)
        except ValueError:
            raise InputError(f"{where}: STORE.json is not JSON ({' '.join(text.split())[:40]!r}); "
                             f"not a monostress run store") from None
        expected = json.dumps({"format": FORMAT, "schema_version": SCHEMA_VERSION})
        if not isinstance(info, dict):
            raise InputError(f"{where}: STORE.json holds {type(info).__name__} {' '.join(text.split())[:40]}, "
                             f"not {expected}; not a monostress run store")
        fmt, version = info.get("format"), info.get("schema_version")
        if fmt is not None and fmt != FORMAT:
            raise InputError(f"{where}: STORE.json says format {fmt!r}, not {FORMAT!r}: not a monostress run "
                             f"store; use another --store")
        if isinstance(version, bool) or not isinstance(version, int):
            raise InputError(f"{where}: STORE.json has schema_version {version!r}, not an integer version "
                             f"(this monostress reads version {SCHEMA_VERSION})")
        if version > SCHEMA_VERSION:
            raise InputError(f"store {self.root} has schema version {version}; this monostress "
                             f"reads version {SCHEMA_VERSION}: upgrade monostress")
        if version not in KNOWN_SCHEMA_VERSIONS:
            raise InputError(f"{where}: STORE.json has schema version {version}, which no monostress wrote "
                             f"(this one reads version {SCHEMA_VERSION})")
        if fmt is None:
            raise InputError(f"{where}: STORE.json has no format (expected {expected}); not a monostress "
                             f"run store")
        return info

    def check_version(self) -> None:
        """Refuse a store this code cannot read or migrate: a path under a file
        (:meth:`check_location`), an unreadable or odd ``STORE.json`` (not an object), a foreign
        ``format``, a schema version that is not a known integer (a newer one: upgrade). Each an
        :class:`InputError`. A version-1 store passes (a write migrates it; see
        :meth:`require_current` for readers)."""
        self.read_meta()

    def layout_version(self) -> int:
        """The layout of the store: ``STORE.json``'s schema version, else 1 if a version-1
        ``runs/`` directory holds kinds, else the current one (a new or empty store)."""
        info = self.read_meta()
        if info is not None:
            return info["schema_version"]
        if any(not n.startswith(".") for n in _listdir(self.v1_runs_dir)):
            return 1
        return SCHEMA_VERSION

    def require_current(self) -> None:
        """:meth:`check_version`, and refuse a version-1 store (not yet migrated) in one line."""
        if self.layout_version() == 1:
            raise InputError(f"store {self.root} is in the version-1 layout (runs/<kind>/<run_id>.<status>/): "
                             f"convert it with `monostress db migrate --store {self.root}` (any sweep into it "
                             f"converts it too)")

    def _init(self) -> None:
        """Ready the store for a write: refuse what cannot be written, create it, migrate a
        version-1 store (under the lock, unless held already)."""
        self.check_version()
        self.root.mkdir(parents=True, exist_ok=True)
        if self.layout_version() == 1:
            self.migrate()
        elif not (self.root / "STORE.json").exists():
            self._write_meta()

    def _write_meta(self) -> None:
        meta = self.root / "STORE.json"
        tmp = self.root / f".STORE.json.{os.getpid()}.tmp"
        try:
            tmp.write_text(json.dumps({"format": FORMAT, "schema_version": SCHEMA_VERSION}) + "\n")
            _fsync(tmp)
            os.replace(tmp, meta)
            _fsync(self.root)
        finally:
            tmp.unlink(missing_ok=True)

    def kinds(self) -> list[str]:
        """The kinds with runs: directories at the root that hold a ``summary`` dataset (not
        hidden, not one of the store's own directories)."""
        return [n for n in _listdir(self.root)
                if not n.startswith(".") and n not in RESERVED and (self.root / n / SUMMARY).is_dir()]

    def _files(self, kind: str) -> _KindFiles:
        """The listing of ``kind``'s datasets (names only, nothing read)."""
        kdir = self.root / kind
        out = _KindFiles()
        for dname in _listdir(kdir):
            d = kdir / dname
            if dname.startswith("."):
                continue
            if not d.is_dir():
                out.stray.append(Problem(kind, dname, d, "is a file, not a table's directory (a dataset of "
                                                         "<run_id>.parquet files)", entry=False))
                continue
            if dname != SUMMARY and not _TABLE_RE.match(dname):
                out.stray.append(Problem(kind, dname, d, "is not a table's directory (not a table name)",
                                         entry=False))
                continue
            found: dict[str, Path] = {}
            for name in _listdir(d):
                p = d / name
                if name.startswith("."):
                    if _HIDDEN_RE.match(name):
                        out.hidden.append(p)
                    continue
                m = _FILE_RE.match(name)
                if m is None:
                    out.stray.append(Problem(kind, f"{dname}/{name}", p, "is not a run's file (expected "
                                                                         "<run_id>.parquet)", entry=False))
                elif not p.is_file():
                    out.stray.append(Problem(kind, f"{dname}/{name}", p, "is not a file", entry=False))
                else:
                    found[m.group(1)] = p
            if dname == SUMMARY:
                out.summaries = found
            else:
                out.tables[dname] = found
        return out

    def entries(self, kind: str | None = None) -> list[Entry]:
        """Stored runs (summary files), optionally of one kind, with the status their footers give
        (see :meth:`good_entries` for the complete ones)."""
        self.require_current()
        out = []
        for k in ([kind] if kind is not None else self.kinds()):
            for rid, path in sorted(self._files(k).summaries.items()):
                got = _footer(path)
                if isinstance(got, str):
                    out.append(Entry(k, rid, "", path))
                else:
                    out.append(Entry(k, rid, _meta(got[0], STATUS_KEY) or "", path, _meta(got[0], WRITE_KEY) or "",
                                     tuple(_manifest(got[0]) or ())))
        return out

    def good_entries(self, kind: str) -> list[Entry]:
        """The complete entries of ``kind`` (checked like a sweep checks them: each file's
        footer, the tables present and of the same write); bad ones are warned about."""
        self.require_current()
        good, problems = self._scan(kind, level="plan")
        self._report(problems)
        return good

    def existing(self, kind: str | None = None) -> dict[str, str]:
        """``{run_id: status}`` of the stored runs, for planning. A run that is not complete
        (unreadable or mistyped summary, a table it was written with missing, unreadable or of
        another write) maps to ``failed``, so that a sweep recomputes the run and replaces it;
        such entries are kept in :attr:`plan_problems`. Reads each file's footer. A version-1
        store (not yet migrated, e.g. for ``--dry-run``) is planned from its entries' names."""
        self.plan_problems = []
        if self.layout_version() == 1:
            return self._existing_v1(kind)
        out: dict[str, str] = {}
        for k in ([kind] if kind is not None else self.kinds()):
            good, problems = self._scan(k, level="plan")
            for e in good:
                out[e.run_id] = e.status
            for p in problems:
                if p.run_id is not None:
                    out[p.run_id] = "failed"
                    self.plan_problems.append(p)
        return out

    def _existing_v1(self, kind: str | None) -> dict[str, str]:
        out: dict[str, str] = {}
        kinds = [kind] if kind is not None else [n for n in _listdir(self.v1_runs_dir) if not n.startswith(".")]
        for k in kinds:
            kdir = self.v1_runs_dir / k
            for name in _listdir(kdir):
                m = _V1_ENTRY_RE.match(name)
                if m and (kdir / name / "summary.parquet").is_file():
                    rid, st = m.groups()
                    out[rid] = "ok" if "ok" in (st, out.get(rid)) else st
        return out

    # ---- checking entries --------------------------------------------------------------------
    def _scan(self, kind: str, status: str | None = None, *, level: str = "read"
              ) -> tuple[list[Entry], list[Problem]] | tuple[list[tuple[Entry, pa.Table]], list[Problem]]:
        """The complete runs of ``kind`` (with ``status``) and the problems of the others.

        ``level``: ``plan`` reads each file's footer; ``read`` reads each summary and the tables'
        footers (returns ``(entry, summary table)`` pairs); ``deep`` also reads every table in
        full and casts it to its schema."""
        view = _KindView(kind)
        files = self._files(kind)
        problems: list[Problem] = []
        # the summaries: schema, metadata (status, write token, tables), one row of this run
        heads: dict[str, tuple[pa.Schema, Any]] = {}
        ids = sorted(files.summaries)
        paths = [files.summaries[r] for r in ids]
        got_all = ([_footer(p) for p in paths] if level == "plan" else _read_many_safe(paths))
        for rid, path, got in zip(ids, paths, got_all):
            if isinstance(got, str):
                problems.append(_problem(kind, rid, path, f"the summary {got}"))
            elif isinstance(got, Exception):
                problems.append(_problem(kind, rid, path, _unreadable("the summary", got)))
            else:
                heads[rid] = got if level == "plan" else (got.schema, got)
        chosen: list[Entry] = []
        tokens: dict[str, str] = {}
        manifests: dict[str, list[str]] = {}
        for rid in ids:
            if rid not in heads:
                continue
            schema = heads[rid][0]
            st, token, manifest = _meta(schema, STATUS_KEY), _meta(schema, WRITE_KEY), _manifest(schema)
            if st not in STATUSES or not token or manifest is None:
                problems.append(_problem(kind, rid, files.summaries[rid],
                                         "the summary lacks the store's metadata (status, write token, tables "
                                         "written): it was not written by this store"))
                continue
            if status is not None and st != status:
                continue
            chosen.append(Entry(kind, rid, st, files.summaries[rid], token, tuple(manifest)))
            tokens[rid], manifests[rid] = token, manifest
        votes = _vote([s for s, _ in heads.values()])
        good: list[Entry] = []
        for e in chosen:
            schema, body = heads[e.run_id]
            what = _summary_problem(schema, view, votes) or (
                _row_problem(body, e) if isinstance(body, pa.Table) else
                (f"the summary has {body} rows, expected 1" if body != 1 else None))
            if what:
                problems.append(_problem(kind, e.run_id, e.path, what))
            else:
                good.append(e)
        # the tables each run lists: present, of the same write, then Parquet with the right columns
        bad: dict[str, str] = {}
        table_schemas: dict[str, dict[str, Any]] = {}
        for e in good:
            for name in manifests[e.run_id]:
                path = files.tables.get(name, {}).get(e.run_id)
                if path is None:
                    bad.setdefault(e.run_id, f"the {name} table is missing (the run's tables are incomplete)")
                    continue
                if level == "plan":
                    got = _footer(path)
                    if isinstance(got, str):
                        bad.setdefault(e.run_id, f"the {name} table {got}")
                        continue
                    got = got[0]
                else:
                    got = _read_safe(path) if level == "deep" else _schema_safe(path)
                    if isinstance(got, Exception):
                        bad.setdefault(e.run_id, _unreadable(f"the {name} table", got))
                        continue
                theirs = _meta(got.schema if isinstance(got, pa.Table) else got, WRITE_KEY)
                if theirs != tokens[e.run_id]:
                    bad.setdefault(e.run_id, f"the {name} table is of another write than the summary (write token "
                                             f"{theirs!r}, the summary's {tokens[e.run_id]!r})")
                    continue
                if level != "plan":
                    table_schemas.setdefault(name, {})[e.run_id] = got
        for name, found in table_schemas.items():
            ref = view.table(name) or _reference_schema([g.schema if isinstance(g, pa.Table) else g
                                                         for g in found.values()])
            for rid, got in found.items():
                if rid in bad:
                    continue
                what = _table_problem(name, got, ref, rid)
                if what is None and isinstance(got, pa.Table):
                    try:
                        _conform(got, ref)
                    except (pa.ArrowException, ValueError, TypeError) as exc:
                        what = f"the {name} table does not cast to its schema ({_short(exc)})"
                if what:
                    bad[rid] = what
        for e in good:
            if e.run_id in bad:
                problems.append(_problem(kind, e.run_id, e.path, bad[e.run_id]))
        good = [e for e in good if e.run_id not in bad]
        if level == "deep":   # every summary cast to the schema it is read with
            schema = self._summary_schema_for(kind, [heads[e.run_id][0] for e in good])
            for e in list(good):
                try:
                    _conform(heads[e.run_id][1], schema)
                except (pa.ArrowException, ValueError, TypeError) as exc:
                    problems.append(_problem(kind, e.run_id, e.path, f"the summary does not cast to the store's "
                                                                     f"schema ({_short(exc)})"))
                    good.remove(e)
        # a run replaced (or quarantined) while we read it is not a problem: it is gone
        problems = [p for p in problems if not p.entry or _exists(p.path)]
        for e in good:
            self._verdicts[_key(e.path)] = None
        for p in problems:
            if p.entry:
                self._verdicts[_key(p.path)] = p
        if level == "plan":
            return good, problems
        return [(e, heads[e.run_id][1]) for e in good], problems

    def _report(self, problems: Iterable[Problem]) -> None:
        for p in problems:
            if not p.entry:
                continue
            key = (str(p.path), p.what)
            if key in self._warned:
                continue
            self._warned.add(key)
            self.warn(f"store {self.root}: skipped {p.kind} run {p.name}: {p.what}; {REPAIR_HINT}")

    def _orphans(self, kind: str, files: _KindFiles) -> list[Problem]:
        """Table files no stored run lists: of a run without a summary (a write killed before its
        summary), or not among the tables its summary lists. Generic readers see their rows."""
        out = []
        manifests: dict[str, list[str] | None] = {}
        for name, found in sorted(files.tables.items()):
            for rid, path in sorted(found.items()):
                if rid in files.summaries and rid not in manifests:
                    got = _footer(files.summaries[rid])
                    manifests[rid] = None if isinstance(got, str) else _manifest(got[0])
                if rid not in files.summaries:
                    why = "a table of no stored run (a write interrupted before its summary)"
                elif manifests[rid] is not None and name not in manifests[rid]:
                    why = "a table its run's summary does not list"
                else:
                    continue
                out.append(Problem(kind, f"{name}/{rid}.parquet", path, f"{why}: pandas, Polars and DuckDB read "
                                   f"its rows; the next sweep removes it", rid, entry=False))
        return out

    def check(self, *, repair: bool = False, now: datetime | None = None) -> CheckReport:
        """Verify the whole store (``monostress db check``): ``STORE.json`` has the right format and
        a known schema version; every run's files all read, in full, with the declared schema
        (one summary row of that run id, status and kind; every table it was written with, of the
        same write and of that run id); no stray names or orphaned tables in the datasets. With
        ``repair``, every bad run's files and every stray or orphaned file are moved to
        ``quarantine/<UTC time>/`` (the next sweep recomputes those runs) and a missing
        ``STORE.json`` is written; a bad ``STORE.json`` is never rewritten (it may not be a
        monostress store). Raises :class:`InputError` if there is no store at all, if it is in
        the version-1 layout (migrate it first) or (with ``repair``) if a sweep holds the store."""
        self.check_location()
        meta = self.root / "STORE.json"
        if not self.exists() or not (_exists(meta) or self.kinds() or self.v1_runs_dir.is_dir()):
            raise InputError(f"--store: no run store at {self.root}")
        report = CheckReport(self.root)
        running = self._sweep_running()
        if running:
            report.notes.append(f"a sweep (pid {running}) is writing to the store: runs being written are "
                                f"hidden and not checked")
        meta_ok, info = True, None
        try:
            info = self.read_meta()
        except InputError as exc:
            report.problems.append(Problem("", "STORE.json", meta, str(exc).replace(f"store {self.root}: ", ""),
                                           entry=False))
            meta_ok = False
        if meta_ok:
            self.require_current()   # a version-1 store: one line, migrate it first
            if info is None:
                report.problems.append(Problem("", "STORE.json", meta, "is missing", entry=False))
        for k in self.kinds():
            report.kinds += 1
            files = self._files(k)
            report.entries += len(files.summaries)
            good, problems = self._scan(k, level="deep")
            report.problems += files.stray + problems
            if not running:
                report.problems += self._orphans(k, files)
                for p in files.hidden:
                    report.notes.append(f"{p.relative_to(self.root)}: left by an interrupted write (the next sweep "
                                        f"cleans it up)")
        ck = self.root / "checkpoints"
        if ck.is_dir():
            for p in sorted(ck.rglob("*")):
                rel = p.relative_to(self.root)
                if p.name.endswith(".tmp") and not running:
                    report.notes.append(f"{rel}: an unfinished checkpoint write (the next sweep removes it "
                                        f"if its writer is gone)")
                elif p.name.endswith(".bad"):
                    report.notes.append(f"{rel}: an unreadable checkpoint, set aside (delete it at will)")
        if repair and report.problems:
            self._repair(report, meta_ok, now)
        return report

    def _run_files(self, kind: str, run_id: str) -> list[Path]:
        """Every file of a run: its summary and its file in every table of the kind."""
        kdir = self.root / kind
        out = []
        for dname in _listdir(kdir):
            p = kdir / dname / f"{run_id}.parquet"
            if not dname.startswith(".") and _exists(p):
                out.append(p)
        return out

    def _repair(self, report: CheckReport, meta_ok: bool, now: datetime | None) -> None:
        from .provenance import utc_now

        if not meta_ok:
            report.unrepaired.append("nothing moved: STORE.json is not that of a monostress run store this "
                                     "version reads; fix or replace it first")
            return
        stamp = (now or utc_now()).strftime("%Y%m%dT%H%M%S.%fZ")
        base = self.root / QUARANTINE / stamp
        with self._flock():
            touched: set[Path] = set()
            for p in report.problems:
                if p.name == "STORE.json" and not p.kind:
                    self._write_meta()
                    report.repaired.append(f"wrote STORE.json ({FORMAT}, schema version {SCHEMA_VERSION})")
                    continue
                paths = self._run_files(p.kind, p.run_id) if p.entry else [p.path]
                try:
                    for src in paths:
                        dest = base / src.relative_to(self.root)
                        dest.parent.mkdir(parents=True, exist_ok=True)
                        os.rename(src, dest)
                        touched.add(src.parent)
                except OSError as exc:
                    report.unrepaired.append(f"{p.where}: could not be moved ({exc.strerror or exc})")
                    continue
                files = f" ({len(paths)} files)" if len(paths) > 1 else ""
                dest = base / (p.kind if p.entry else p.path.relative_to(self.root))
                report.repaired.append(f"moved {p.where}{files} to {dest.relative_to(self.root)}")
            for d in touched:
                _fsync(d)

    # ---- locking and recovery ----------------------------------------------------------------
    def _sweep_running(self) -> str | None:
        """The pid (as written in ``.lock``) of a sweep holding the store's lock, else None."""
        path = self.root / ".lock"
        try:
            import fcntl
            fd = os.open(path, os.O_RDONLY)
        except (ImportError, OSError):
            return None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            except OSError:
                return None
            fcntl.flock(fd, fcntl.LOCK_UN)
            return None
        finally:
            os.close(fd)

    @contextmanager
    def _flock(self):
        """Hold the lock file's flock (without initialising the store); re-entrant in this object."""
        if self._locked:
            yield self
            return
        path = self.root / ".lock"
        if path.is_dir():
            raise InputError(f"store {self.root}: .lock is a directory, not the store's lock file; remove it "
                             f"({path})")
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except IsADirectoryError:
            raise InputError(f"store {self.root}: .lock is a directory, not the store's lock file; remove it "
                             f"({path})") from None
        try:
            try:
                import fcntl
            except ImportError:  # no flock on this platform: single-writer by convention
                fcntl = None
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    other = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
                    raise InputError(f"store {self.root} is in use by another sweep (pid {other}); "
                                     f"wait for it to finish or use another --store") from None
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            self._locked = True
            try:
                yield self
            finally:
                self._locked = False
        finally:
            os.close(fd)

    @contextmanager
    def lock(self):
        """Hold the store's write lock (one sweep at a time; released by the kernel on a crash).
        A version-1 store is migrated first."""
        self.check_version()
        self.root.mkdir(parents=True, exist_ok=True)
        with self._flock():
            self._init()
            yield self

    def recover(self) -> dict[str, int]:
        """Clean up after a crash (call with the lock held): remove ``.tmp-*`` files and tables
        without a summary (``tmp_removed``: the interrupted writes, counted by run); restore the
        ``.old-*`` files of a run whose replacement has no summary (``old_restored``), remove the
        other ``.old-*`` (``old_removed``); remove checkpoint ``*.tmp`` files whose writer (the
        pid in the name) is gone, and the progress reports of a killed sweep's workers."""
        from .checkpoints import remove_stale_tmp

        counts = {"tmp_removed": 0, "old_restored": 0, "old_removed": 0, "checkpoint_tmp_removed": 0}
        counts["checkpoint_tmp_removed"] = len(remove_stale_tmp(self.root))
        if self.layout_version() == 1:   # the migration recovers version-1 entries
            return counts
        self._recover_datasets(counts)
        from .executor import PROGRESS_DIR
        shutil.rmtree(self.root / PROGRESS_DIR, ignore_errors=True)   # pool workers' reports of a killed sweep
        for p in self.root.glob(".STORE.json.*.tmp"):
            p.unlink(missing_ok=True)
        if self.sweeps_dir.is_dir():
            for p in self.sweeps_dir.glob(".*.tmp"):
                p.unlink(missing_ok=True)
        return counts

    def _recover_datasets(self, counts: dict[str, int]) -> None:
        """:meth:`recover` of the datasets (also run by a migration resuming a killed one)."""
        for kind in self.kinds():
            files = self._files(kind)
            unfinished: set[str] = set()
            olds: dict[tuple[str, str], list[Path]] = {}   # (token, run id) -> .old-* files
            for p in files.hidden:
                what, token, rid = _HIDDEN_RE.match(p.name).groups()
                if what == "tmp":
                    _remove(p)
                    unfinished.add(rid)
                else:
                    olds.setdefault((token, rid), []).append(p)
            summaries = files.summaries
            for (token, rid), paths in sorted(olds.items()):
                old_summary = next((p for p in paths if p.parent.name == SUMMARY), None)
                if old_summary is not None and rid not in summaries:
                    self._restore(kind, rid, old_summary, paths)
                    summaries[rid] = old_summary.parent / f"{rid}.parquet"
                    counts["old_restored"] += 1
                else:
                    for p in sorted(paths, key=lambda p: p.parent.name == SUMMARY):   # the summary last
                        _remove(p)
                    counts["old_removed"] += 1
            for name, found in files.tables.items():
                for rid, path in found.items():
                    if rid not in summaries and _exists(path):   # a write killed before its summary
                        _remove(path)
                        unfinished.add(rid)
            counts["tmp_removed"] += len(unfinished)
            for d in [self.root / kind / n for n in _listdir(self.root / kind)]:
                _fsync(d)

    def _restore(self, kind: str, run_id: str, old_summary: Path, olds: Sequence[Path]) -> None:
        """Put back the run a crashed write was replacing: its ``.old-*`` tables over whatever the
        new write renamed in, the new write's other tables removed, then its summary."""
        got = _footer(old_summary)
        token = None if isinstance(got, str) else _meta(got[0], WRITE_KEY)
        kdir = self.root / kind
        by_dir = {p.parent.name: p for p in olds}
        for dname in _listdir(kdir):
            if dname == SUMMARY or dname.startswith("."):
                continue
            cur = kdir / dname / f"{run_id}.parquet"
            if dname in by_dir:
                os.replace(by_dir[dname], cur)
            elif _exists(cur):
                theirs = _footer(cur)
                if isinstance(theirs, str) or _meta(theirs[0], WRITE_KEY) != token:
                    _remove(cur)
            _fsync(kdir / dname)
        os.rename(old_summary, kdir / SUMMARY / f"{run_id}.parquet")
        _fsync(kdir / SUMMARY)

    # ---- migration ---------------------------------------------------------------------------
    def migrate(self, *, now: datetime | None = None) -> MigrationReport:
        """Convert a version-1 store to this layout, under the store's lock (refused, an
        :class:`InputError`, while a sweep holds it). Each complete run is written in the new
        layout (its values, ``prov.*`` included, unchanged), then its old directory removed; an
        old entry that is not a complete run (unreadable, a table missing, a duplicate ``.failed``
        of an ``.ok`` run, a stray name) is moved to ``quarantine/<UTC time>/runs/...``; finally
        ``STORE.json`` says version 2. Killed at any point, nothing is lost and the next call (or
        sweep) completes it. A store already in this layout: nothing to do."""
        self.check_version()
        report = MigrationReport(self.root)
        if self.layout_version() != 1:
            return report
        report.needed = True
        with self._flock():
            self._migrate_locked(report, now)
        bits = ", ".join(f"{n} {k}" for k, n in sorted(report.runs.items())) or "no runs"
        aside = (f"; {len(report.set_aside)} incomplete entries set aside in "
                 f"{report.quarantine.relative_to(self.root)}" if report.set_aside else "")
        self.note(f"store {self.root}: converted from layout version 1 to {SCHEMA_VERSION} ({bits}{aside})")
        return report

    def _migrate_locked(self, report: MigrationReport, now: datetime | None) -> None:
        from .provenance import utc_now

        v1 = self.v1_runs_dir
        stamp = (now or utc_now()).strftime("%Y%m%dT%H%M%S.%fZ")
        report.quarantine = self.root / QUARANTINE / stamp
        self._recover_datasets({"tmp_removed": 0, "old_restored": 0, "old_removed": 0})   # a killed migration's
        for p in self.root.glob(".STORE.json.*.tmp"):
            p.unlink(missing_ok=True)
        if v1.is_dir():
            self._recover_v1()
            for name in _listdir(v1):
                p = v1 / name
                if name.startswith("."):
                    _remove(p)
                elif not p.is_dir() or name in RESERVED or not _KIND_RE.match(name):
                    self._set_aside(report, p, "not a kind's directory")
                else:
                    self._migrate_kind(name, report)
            left = [f"runs/{k}/{n}" for k in _listdir(v1) for n in _listdir(v1 / k) if not n.startswith(".")]
            if left:   # never reached: every entry is converted or set aside
                raise RuntimeError(f"store {self.root}: migration left {', '.join(left[:3])} in runs/")
            shutil.rmtree(v1)
        for kind in self.kinds():   # a resumed migration may have written two schemas
            for dname in [SUMMARY, *sorted(self._files(kind).tables)]:
                self._dataset_schema(kind, dname, None, None)
        self._write_meta()
        self._schemas.clear()

    def _set_aside(self, report: MigrationReport, path: Path, why: str) -> None:
        dest = report.quarantine / path.relative_to(self.root)
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.rename(path, dest)
        report.set_aside.append(f"{path.relative_to(self.root)}: {why}")

    def _recover_v1(self) -> None:
        """The version-1 recovery: ``.tmp-*`` entries removed, an ``.old-*`` entry whose run has
        no visible entry (a crash between the two renames) restored, other ``.old-*`` removed."""
        for kdir in sorted(p for p in self.v1_runs_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
            for p in sorted(kdir.iterdir()):
                if p.name.startswith(".tmp-"):
                    _remove(p)
            visible = {m.group(1) for m in map(_V1_ENTRY_RE.match, os.listdir(kdir)) if m}
            for p in sorted(kdir.iterdir()):
                if not p.name.startswith(".old-"):
                    continue
                original = p.name.rsplit("-", 1)[-1]  # .old-<pid>-<hex>-<run_id>.<status>
                m = _V1_ENTRY_RE.match(original)
                if m and m.group(1) not in visible and (p / "summary.parquet").is_file():
                    os.rename(p, kdir / original)
                    visible.add(m.group(1))
                else:
                    _remove(p)

    def _migrate_kind(self, kind: str, report: MigrationReport) -> None:
        kdir = self.v1_runs_dir / kind
        view = _KindView(kind)
        entries: dict[str, tuple[str, Path]] = {}
        for name in _listdir(kdir):
            p = kdir / name
            m = _V1_ENTRY_RE.match(name)
            if name.startswith("."):
                _remove(p)
            elif m is None or not p.is_dir():
                self._set_aside(report, p, "not a run entry")
            elif not (p / "summary.parquet").is_file():
                self._set_aside(report, p, "has no summary.parquet")
            else:
                rid, st = m.groups()
                if rid in entries and entries[rid][0] == "ok":
                    self._set_aside(report, p, f"duplicate of {rid}.ok")
                elif rid in entries:   # .failed sorts before .ok: the ok entry wins
                    self._set_aside(report, entries[rid][1], f"duplicate of {rid}.ok")
                    entries[rid] = (st, p)
                else:
                    entries[rid] = (st, p)
        # read every entry (summary and tables), checked as the version-1 reader checked them
        runs: dict[str, tuple[str, pa.Table, dict[str, pa.Table]]] = {}
        for rid, (st, p) in sorted(entries.items()):
            got = _read_safe(p / "summary.parquet")
            why = None
            if isinstance(got, Exception):
                why = _unreadable("summary.parquet", got)
            else:
                why = _row_problem(got, Entry(kind, rid, st, p))
            tables: dict[str, pa.Table] = {}
            if why is None:
                listed = _manifest(got.schema)
                if listed is None:   # written before summaries listed their tables
                    present = {n[:-len(".parquet")] for n in os.listdir(p)
                               if n.endswith(".parquet") and n != "summary.parquet"}
                    listed = sorted(present | (set(view.tables) if view.loaded and st == "ok" else set()))
                for name in listed:
                    tp = p / f"{name}.parquet"
                    t = _read_safe(tp) if tp.is_file() else None
                    if t is None:
                        why = f"{name}.parquet is missing"
                    elif isinstance(t, Exception):
                        why = _unreadable(f"{name}.parquet", t)
                    elif not _TABLE_RE.match(name) or name == SUMMARY:
                        why = f"{name}.parquet is not a table name"
                    else:
                        why = _table_problem(name, t, view.table(name) or t.schema, rid)
                        tables[name] = t
                    if why:
                        break
            if why:
                self._set_aside(report, p, why)
            else:
                runs[rid] = (st, got, tables)
        if not runs:
            return
        summary_schema_ = self._summary_schema_for(kind, [t.schema for _, t, _ in runs.values()])
        names = sorted({n for _, _, ts in runs.values() for n in ts})
        table_schemas = {n: _table_union(n, view.table(n), [ts[n].schema for _, _, ts in runs.values() if n in ts])
                         for n in names}
        for rid, (st, summary, tables) in sorted(runs.items()):
            p = entries[rid][1]
            try:
                files = {n: _conform(t, table_schemas[n]) for n, t in tables.items()}
                files[SUMMARY] = _conform(summary, summary_schema_)
            except (pa.ArrowException, ValueError, TypeError) as exc:
                self._set_aside(report, p, f"does not cast to the store's schema ({_short(exc)})")
                continue
            token = secrets.token_hex(8)
            self._commit(kind, rid, _stamped(files, token, st), token)
            shutil.rmtree(p)
            report.runs[kind] = report.runs.get(kind, 0) + 1
        _fsync(kdir)

    # ---- merging -----------------------------------------------------------------------------
    def merge(self, source: RunStore, *, dry_run: bool = False) -> MergeReport:
        """Copy the complete runs of ``source`` (another store of the current layout; read only)
        into this one, under this store's lock, each written as :meth:`write_run` writes (its
        files conformed to this store's dataset schemas, tables first, summary last, with a new
        write token), so that a kill at any point leaves every run either absent or complete.
        A run this store has as ok is kept; a failed one is replaced by the source's ok run;
        a source entry that is not a complete run is skipped (and named). With each copied run
        its trajectory (``trajectories/<kind>/<run_id>.gsd``) comes along, and this store's
        checkpoint of it, if any, is removed (as a sweep removes it when the run ends); the checkpoint of a
        run that neither store has complete (a run under way elsewhere, to be resumed here) is
        copied if this store has none or an older one (file modification time); sweep records
        (``sweeps/``) this store lacks are copied.
        Rerunning is harmless: what is here already is kept. ``dry_run``: the same report, with
        nothing written (not even this store's directory) and no lock taken."""
        self.check_merge_source(source)
        report = MergeReport(source.root)
        with (contextlib.nullcontext() if dry_run else self.lock()):
            if not dry_run:
                self.recover()
            self_kinds = self.kinds() if self.exists() else []
            for kind in source.kinds():
                good, problems = source._scan(kind, level="deep")      # every file read in full
                report.skipped += [str(pr) for pr in problems if pr.entry]
                have = self.existing(kind) if kind in self_kinds else {}
                copied = set()
                for e, summary in good:
                    there = have.get(e.run_id)
                    if there == "ok" or (there == "failed" and e.status == "failed"):
                        report.kept += 1
                        continue
                    if not dry_run:
                        self._copy_run(e, summary)
                        if e.status == "ok":      # as a sweep does when a run finishes
                            (self.root / "checkpoints" / kind / f"{e.run_id}.npz").unlink(missing_ok=True)
                    copied.add(e.run_id)
                    report.copied[kind] = report.copied.get(kind, 0) + 1
                    report.replaced += there == "failed"
                    report.trajectories += _copy_file(source.root / "trajectories" / kind / f"{e.run_id}.gsd",
                                                      self.root / "trajectories" / kind / f"{e.run_id}.gsd",
                                                      replace=True, dry_run=dry_run)
                report.ok_after[kind] = {rid for rid, st in have.items() if st == "ok"} | {
                    e.run_id for e, _ in good if e.run_id in copied and e.status == "ok"}
            ckroot = source.root / "checkpoints"
            for kdir in sorted(p for p in ckroot.iterdir() if p.is_dir()) if ckroot.is_dir() else []:
                kind = kdir.name
                done = report.ok_after.get(kind) or ({rid for rid, st in self.existing(kind).items() if st == "ok"}
                                                     if kind in self_kinds else set())
                for ck in sorted(kdir.glob("*.npz")):
                    rid = ck.stem
                    if rid in done or not re.fullmatch(r"[0-9a-f]{32}", rid):
                        continue
                    mine = self.root / "checkpoints" / kind / ck.name
                    newer = mine.exists() and ck.stat().st_mtime_ns > mine.stat().st_mtime_ns
                    if _copy_file(ck, mine, replace=newer, dry_run=dry_run):
                        report.checkpoints += 1
                        report.trajectories += _copy_file(source.root / "trajectories" / kind / f"{rid}.gsd",
                                                          self.root / "trajectories" / kind / f"{rid}.gsd",
                                                          replace=newer, dry_run=dry_run)
            for sw in source.sweeps():
                report.sweeps += _copy_file(sw, self.sweeps_dir / sw.name, replace=False, dry_run=dry_run)
        return report

    def check_merge_source(self, source: RunStore) -> None:
        """:class:`InputError` (one line) unless ``source`` is a store of the current layout other
        than this one: what :meth:`merge` checks before it writes anything."""
        self.check_location()
        source.check_location()
        if not source.exists():
            raise InputError(f"--from: no run store at {source.root}")
        if source.root.resolve() == self.root.resolve():
            raise InputError(f"--from: {source.root} is the target store itself (--store)")
        source.require_current()

    def _copy_run(self, e: Entry, summary: pa.Table) -> None:
        """Write the source entry ``e`` (complete; ``summary`` its summary table) into this store
        (:meth:`merge`)."""
        files = {SUMMARY: summary}
        for name in e.tables:
            files[name] = pq.read_table(e.table_path(name))
        for name, table in list(files.items()):
            plain = table.replace_schema_metadata(None)
            files[name] = _conform(plain, self._dataset_schema(e.kind, name, plain.schema, None))
        token = secrets.token_hex(8)
        self._commit(e.kind, e.run_id, _stamped(files, token, e.status), token)
        for name in files:
            self._note_written(e.kind, name)

    # ---- writing -----------------------------------------------------------------------------
    def write_run(self, rec: RunRecord, kind: Kind | None = None) -> Path:
        """Write one run atomically (module docstring), replacing any stored run of the same run
        id. Returns the summary's path. An ``OSError`` (disk full, read-only) leaves the store as
        it was."""
        if rec.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {rec.status!r}")
        if not re.fullmatch(r"[0-9a-f]{32}", rec.run_id):
            raise ValueError(f"not a run id: {rec.run_id!r}")
        if not _KIND_RE.match(rec.kind) or rec.kind in RESERVED:
            raise ValueError(f"kind {rec.kind!r} cannot be a directory of the store (letters, digits, _ . -; "
                             f"not one of {', '.join(sorted(RESERVED))})")
        self._init()
        files = self._tables_of(rec, kind)
        for name, table in list(files.items()):   # every file of a dataset: the dataset's one schema
            files[name] = _conform(table, self._dataset_schema(rec.kind, name, table.schema, kind))
        token = secrets.token_hex(8)
        path = self._commit(rec.kind, rec.run_id, _stamped(files, token, rec.status), token)
        for name in files:
            self._note_written(rec.kind, name)
        return path

    def _commit(self, kind: str, run_id: str, files: Mapping[str, pa.Table], token: str) -> Path:
        """Put one run's files in place: each written to ``.tmp-<token>-<run_id>`` and flushed;
        the run's current files moved to ``.old-<token>-<run_id>`` (summary first); the tables
        renamed in, their directories flushed, then the summary; the ``.old-*`` removed. On an
        exception before the summary is in, the run's previous files are put back."""
        kdir = self.root / kind
        final = kdir / SUMMARY / f"{run_id}.parquet"
        tmps: dict[str, Path] = {}
        moved: list[tuple[Path, Path]] = []
        placed: list[Path] = []
        done = False
        try:
            for name in [n for n in files if n != SUMMARY] + [SUMMARY]:
                d = kdir / name
                d.mkdir(parents=True, exist_ok=True)
                tmp = d / f".tmp-{token}-{run_id}"
                tmps[name] = tmp
                pq.write_table(files[name], tmp)
                _fsync(tmp)
            dirs = [SUMMARY] + [n for n in _listdir(kdir) if n != SUMMARY and not n.startswith(".")]
            for dname in dirs:   # the run leaves: its summary first, so it is never half visible
                cur = kdir / dname / f"{run_id}.parquet"
                if _exists(cur):
                    dest = kdir / dname / f".old-{token}-{run_id}"
                    os.rename(cur, dest)
                    moved.append((cur, dest))
            for name, tmp in tmps.items():
                if name != SUMMARY:
                    dest = kdir / name / f"{run_id}.parquet"
                    os.rename(tmp, dest)
                    placed.append(dest)
                    _fsync(kdir / name)
            os.rename(tmps[SUMMARY], final)
            done = True
            _fsync(kdir / SUMMARY)
        except BaseException:
            for tmp in tmps.values():
                if _exists(tmp):
                    _remove(tmp)
            if not done:
                for dest in placed:
                    _remove(dest)
                for cur, dest in reversed(moved):
                    try:
                        os.rename(dest, cur)
                    except OSError:   # left for recover(): an .old-* whose run has no summary is restored
                        pass
                moved = []
            raise
        for _, dest in sorted(moved, key=lambda m: m[1].parent.name == SUMMARY):   # the summary's last
            _remove(dest)
        return final

    def _dataset_schema(self, kind: str, name: str, new: pa.Schema | None, kobj: Kind | None) -> pa.Schema | None:
        """The one schema every file of ``kind``'s dataset ``name`` has, extended by the columns of
        ``new`` (a file about to be written): the union of the files' columns, declared types first.
        Files that do not have it (a new column, a type that was null everywhere, an interrupted
        rewrite) are rewritten with it, each atomically. Cached while no other writer touches the
        directory (its mtime)."""
        d = self.dataset_dir(kind, name)
        cached = self._schemas.get((kind, name))
        footers: dict[Path, pa.Schema] | None = None
        if cached is not None and cached[1] == _mtime(d):
            current = cached[0]
        else:   # read every footer
            footers = {}
            for p in self._dataset_files(kind, name).values():
                got = _footer(p)
                if not isinstance(got, str):
                    footers[p] = got[0]
            current = self._union(kind, name, list(footers.values()), kobj) if footers else None
        union = self._union(kind, name, [s for s in (current, new) if s is not None], kobj)
        if union is None:
            return None
        if footers is not None:
            stale = [p for p, s in footers.items() if not s.equals(union, check_metadata=False)]
        elif not union.equals(current, check_metadata=False):
            stale = list(self._dataset_files(kind, name).values())
        else:
            stale = []
        if stale:
            self._rewrite(d, stale, union)
        self._schemas[(kind, name)] = (union, _mtime(d))
        return union

    def _dataset_files(self, kind: str, name: str) -> dict[str, Path]:
        files = self._files(kind)
        return files.summaries if name == SUMMARY else files.tables.get(name, {})

    def _union(self, kind: str, name: str, schemas: Sequence[pa.Schema], kobj: Kind | None) -> pa.Schema | None:
        if not schemas:
            return None
        if name == SUMMARY:
            return self._summary_schema_for(kind, schemas, kobj)
        declared = kobj.tables.get(name) if kobj is not None else None
        declared = _KindView(kind).table(name) if declared is None else extra_table_schema(declared, name)
        return _table_union(name, declared, schemas)

    def _rewrite(self, d: Path, paths: Sequence[Path], schema: pa.Schema) -> None:
        """Rewrite each file with ``schema`` (to a temporary name, then renamed over it: its values
        and its metadata kept). A file that does not read or cast is left alone (the checks report
        it; a sweep replaces it)."""
        for path in sorted(paths):
            table = _read_safe(path)
            if isinstance(table, Exception):
                continue
            try:
                widened = _conform(table, schema)
            except (pa.ArrowException, ValueError, TypeError):
                continue
            widened = widened.replace_schema_metadata({**(table.schema.metadata or {}), **(schema.metadata or {})})
            tmp = d / f".tmp-{secrets.token_hex(8)}-{path.name[:32]}"
            try:
                pq.write_table(widened, tmp)
                _fsync(tmp)
                os.replace(tmp, path)
            finally:
                if _exists(tmp):
                    _remove(tmp)
        _fsync(d)

    def _note_written(self, kind: str, name: str) -> None:
        cached = self._schemas.get((kind, name))
        if cached is not None:
            self._schemas[(kind, name)] = (cached[0], _mtime(self.dataset_dir(kind, name)))

    def _tables_of(self, rec: RunRecord, kind: Kind | None) -> dict[str, pa.Table]:
        params = [(n, _arrow_type(v)) for n, v in rec.params.items()]
        settings = [(n, _arrow_type(v)) for n, v in rec.settings.items()]
        if kind is not None:  # declared types win (an int given for a float, say)
            decl = {p.name: ARROW_TYPES[p.type] for p in kind.params}
            params = [(n, decl.get(n, t)) for n, t in params]
            try:
                sdecl = {p.name: ARROW_TYPES[p.type] for p in kind.settings}
                settings = [(n, sdecl.get(n, t)) for n, t in settings]
            except InputError:
                pass
        schema = summary_schema(params, settings, list(rec.results))
        row: dict[str, Any] = {
            "prov.run_id": rec.run_id, "prov.kind": rec.kind, "status": rec.status,
            **{f"param.{k}": v for k, v in rec.params.items()},
            **{f"setting.{k}": v for k, v in rec.settings.items()},
            **{f"result.{k}": float(v) for k, v in rec.results.items()},
            "error": rec.error,
            "prov.store_schema": SCHEMA_VERSION,
        }
        for f in SUMMARY_TAIL:
            key = f.name.removeprefix("prov.")
            if f.name.startswith("prov.") and key in rec.prov:
                row[f.name] = rec.prov[key]
        out = {SUMMARY: pa.Table.from_pylist([row], schema=schema)}
        declared = dict(kind.tables) if kind is not None else {}
        for name, table in rec.tables.items():
            if not _TABLE_RE.match(name) or name == SUMMARY:
                raise ValueError(f"bad table name {name!r}")
            if not isinstance(table, pa.Table):
                table = pa.Table.from_pandas(table, preserve_index=False)
            base = declared.get(name, table.schema)
            schema = extra_table_schema(base, name)
            ids = pa.array([rec.run_id] * table.num_rows, pa.string())
            body = table.select([f.name for f in base]).cast(pa.schema(list(base)))
            out[name] = pa.Table.from_arrays([ids, *body.columns], schema=schema)
        return out

    def save_sweep(self, doc: Mapping[str, Any], name: str, when: datetime) -> Path:
        """Save a sweep's resolved configuration (TOML, via tomli-w) under ``sweeps/``."""
        import tomli_w

        self._init()
        self.sweeps_dir.mkdir(parents=True, exist_ok=True)
        stem = f"{when.strftime('%Y%m%dT%H%M%S.%fZ')}-{name}"
        path = self.sweeps_dir / f"{stem}.toml"
        tmp = self.sweeps_dir / f".{stem}.{os.getpid()}.tmp"
        try:
            tmp.write_bytes(tomli_w.dumps(_toml_safe(doc)).encode())
            _fsync(tmp)
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        return path

    def sweeps(self) -> list[Path]:
        """Saved sweep configurations, oldest first."""
        if not self.sweeps_dir.is_dir():
            return []
        return sorted(p for p in self.sweeps_dir.glob("*.toml") if not p.name.startswith("."))

    # ---- reading -----------------------------------------------------------------------------
    def read_runs(self, kind: str | None = None, status: str | None = None) -> pd.DataFrame:
        """Every complete run's summary row as one DataFrame (see :func:`read_runs`); bad entries
        are skipped, each with one warning."""
        import pandas as pd

        self.require_current()
        frames = []
        for k in ([kind] if kind is not None else self.kinds()):
            pairs, problems = self._scan(k, status, level="read")
            self._report(problems)
            if not pairs:
                continue
            tables = [t for _, t in pairs]
            schema = self._summary_schema_for(k, [t.schema for t in tables])
            conformed = []
            for e, t in pairs:
                try:
                    conformed.append(_conform(t, schema))
                except (pa.ArrowException, ValueError, TypeError) as exc:
                    self._report([_problem(k, e.run_id, e.path, f"the summary does not cast to the store's "
                                                                f"schema ({_short(exc)})")])
            if not conformed:
                continue
            table = pa.concat_tables(conformed)
            df = table.to_pandas()
            pcols = [f.name for f in schema if f.name.startswith("param.")]
            df = df.sort_values(pcols + ["prov.run_id"], kind="stable", na_position="last")
            frames.append(df)
        if not frames:
            empty = summary_schema([], [], [])
            return empty.empty_table().to_pandas()
        df = pd.concat(frames, ignore_index=True, sort=False) if len(frames) > 1 else frames[0]
        return df.reset_index(drop=True)

    def columns(self, kind: str | None = None) -> list[str]:
        """Every column a :meth:`read_runs` frame of ``kind`` (any status) can have: those of the
        stored runs, plus the declared parameters and settings of a kind known without importing
        physics (for checking ``--where`` names when the selection is empty)."""
        cols = list(self.read_runs(kind).columns)
        for k in ([kind] if kind is not None else sorted(set(self.kinds()) | set(_REGISTRY))):
            view = _KindView(k)
            cols += [f"param.{n}" for n in view.params] + [f"setting.{n}" for n in view.settings]
        return list(dict.fromkeys(cols))

    def complete_files(self, kind: str, table: str = SUMMARY) -> list[Path]:
        """The files of ``kind``'s dataset ``table`` that belong to complete runs (every run for the
        summary, ok runs for an extra table), as the readers choose them (bad ones warned about):
        what ``monostress db --sql`` gives DuckDB."""
        self.require_current()
        good = self.good_entries(kind)
        if table == SUMMARY:
            return [e.path for e in good]
        return [e.table_path(table) for e in good if e.status == "ok" and table in e.tables]

    def tables(self, kind: str) -> list[str]:
        """The extra tables stored for ``kind`` (its dataset directories other than the summary)."""
        return sorted(self._files(kind).tables)

    def read_table(self, kind: str, table: str, run_ids: Iterable[str] | None = None,
                   status: str | None = "ok") -> pd.DataFrame:
        """An extra table (e.g. ``series``) of the complete runs of ``kind``, concatenated, with
        ``prov.run_id`` to join on the summary. A run whose file is unreadable or mistyped is
        skipped with one warning."""
        ids = None if run_ids is None else set(run_ids)
        self.require_current()
        entries = [e for e in self.entries(kind) if (status is None or e.status == status)
                   and (ids is None or e.run_id in ids)]
        if any(_key(e.path) not in self._verdicts for e in entries):
            self._report(self._scan(kind, level="plan")[1])
        entries = [e for e in entries if self._verdicts.get(_key(e.path), True) is None
                   and table in e.tables and e.table_path(table).is_file()]
        k = known_kind(kind)
        # the declared schema if known without importing the physics; else the one most of the
        # files (written with the declared one) have
        if k is not None and (k.loaded or not entries) and table in k.tables:
            schema = extra_table_schema(k.tables[table], table)
        elif not entries:
            raise InputError(f"no table '{table}' for kind '{kind}' in store {self.root}")
        else:
            schema = None
        read = list(zip(entries, _read_many_safe([e.table_path(table) for e in entries])))
        if schema is None:
            schema = _reference_schema([t.schema for _, t in read if isinstance(t, pa.Table)])
            if schema is None:
                schema = extra_table_schema(pa.schema([]), table)
        out = []
        for e, t in read:
            what = (_unreadable(f"the {table} table", t) if isinstance(t, Exception)
                    else f"the {table} table is of another write than the summary"
                    if _meta(t.schema, WRITE_KEY) != e.token else _table_problem(table, t, schema, e.run_id))
            if what is None:
                try:
                    out.append(_conform(t, schema))
                    continue
                except (pa.ArrowException, ValueError, TypeError) as exc:
                    what = f"the {table} table does not cast to its schema ({_short(exc)})"
            p = _problem(kind, e.run_id, e.path, what)
            self._verdicts[_key(e.path)] = p
            self._report([p])
        if not out:
            return schema.empty_table().to_pandas()
        return pa.concat_tables(out).to_pandas()

    def _summary_schema_for(self, kind: str, schemas: Sequence[pa.Schema], kobj: Kind | None = None) -> pa.Schema:
        """The explicit schema for reading (and writing): declared parameter/setting types where
        the kind is registered (settings only if known without importing physics), the files'
        types otherwise (the writer used the declared types); results float64, in first-seen
        order."""
        seen: dict[str, pa.DataType] = {}
        for s in schemas:
            for f in s:
                if f.name not in seen or pa.types.is_null(seen[f.name]):
                    seen[f.name] = f.type

        def ns(prefix):
            return [(n[len(prefix):], t) for n, t in seen.items() if n.startswith(prefix)]

        params, settings, results = ns("param."), ns("setting."), [n for n, _ in ns("result.")]
        others = [(n, t) for n, t in seen.items()   # a column of no known section: kept, before the tail
                  if n not in _FIXED_TYPES and not n.startswith(("param.", "setting.", "result."))]
        k = kobj if kobj is not None else known_kind(kind)
        # declared types only if known without importing the physics (a kind declared by a
        # module not yet read): reading a store must never need the physics modules
        if k is not None and k.loaded:
            declared = [(p.name, ARROW_TYPES[p.type]) for p in k.params]
            names = {n for n, _ in declared}
            params = declared + [(n, t) for n, t in params if n not in names]
            try:
                sdecl = {p.name: ARROW_TYPES[p.type] for p in k.settings}
            except InputError:
                sdecl = {}
            if sdecl:
                file_types = dict(settings)
                order = [n for n in sdecl if n in file_types] + [n for n in file_types if n not in sdecl]
                settings = [(n, sdecl.get(n, file_types.get(n))) for n in order]
        schema = summary_schema(params, settings, results)
        for n, t in others:
            schema = schema.insert(schema.get_field_index("error"), pa.field(n, t))
        return schema


# ---- entry checks --------------------------------------------------------------------------

class _KindView:
    """What the store knows of a kind without importing physics: its declared types and tables
    if it is registered and its fields are loaded, nothing otherwise (then the files vote)."""

    def __init__(self, name: str) -> None:
        k = known_kind(name)
        self.loaded = k is not None and k.loaded
        self.params: dict[str, pa.DataType] = {}
        self.settings: dict[str, pa.DataType] = {}
        self.tables: dict[str, pa.Schema] = {}
        if self.loaded:
            self.params = {p.name: ARROW_TYPES[p.type] for p in k.params}
            try:
                self.settings = {p.name: ARROW_TYPES[p.type] for p in k.settings}
            except InputError:
                pass
            self.tables = {n: extra_table_schema(s, n) for n, s in k.tables.items()}

    def declared(self, column: str) -> pa.DataType | None:
        if column.startswith("param."):
            return self.params.get(column[len("param."):])
        if column.startswith("setting."):
            return self.settings.get(column[len("setting."):])
        return None

    def table(self, name: str) -> pa.Schema | None:
        return self.tables.get(name)


def _key(path: Path) -> tuple[Path, int]:
    try:
        return path, path.stat().st_ino
    except OSError:
        return path, -1


def _mtime(path: Path) -> int:
    try:
        return path.stat().st_mtime_ns
    except OSError:
        return -1


def _problem(kind: str, run_id: str, path: Path, what: str) -> Problem:
    return Problem(kind, run_id, path, what, run_id)


def _stamped(files: Mapping[str, pa.Table], token: str, status: str) -> dict[str, pa.Table]:
    """The files of one write with their metadata: the write token on each; on the summary also
    the status and the tables written."""
    out = {}
    tables = sorted(n for n in files if n != SUMMARY)
    for name, t in files.items():
        extra = {WRITE_KEY: token.encode()}
        if name == SUMMARY:
            extra[STATUS_KEY] = status.encode()
            extra[MANIFEST_KEY] = json.dumps(tables).encode()
        out[name] = t.replace_schema_metadata({**(t.schema.metadata or {}), **extra})
    return out


def _short(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    text = re.sub(r"^Could not open Parquet input source '[^']*': ", "", text)
    if len(text) > 160:
        text = text[:157] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _magic(path: Path) -> str | None:
    """Why ``path`` is not a Parquet file by its size and magic bytes, or None."""
    try:
        with open(path, "rb") as f:
            head = f.read(4)
            size = f.seek(0, 2)
            if size < 12:
                return "is empty" if size == 0 else f"is truncated ({size} bytes)"
            f.seek(-4, 2)
            tail = f.read(4)
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    if head != b"PAR1" or tail != b"PAR1":
        return "is not a Parquet file (truncated or overwritten)"
    return None


def _footer(path: Path) -> tuple[pa.Schema, int] | str:
    """(schema with metadata, number of rows) from the footer, or why it cannot be read."""
    what = _magic(path)
    if what:
        return what
    try:
        with pq.ParquetFile(path) as pf:
            return pf.schema_arrow, pf.metadata.num_rows
    except Exception as exc:
        return f"is unreadable ({_short(exc)})"


class _NotParquet(ValueError):
    """A file that is not Parquet by its size or magic bytes (the message says which)."""


def _unreadable(name: str, exc: BaseException) -> str:
    return f"{name} {exc}" if isinstance(exc, _NotParquet) else f"{name} is unreadable ({_short(exc)})"


def _safely(read, path: Path):
    """``read(path)`` for a Parquet file, or the exception that says why it cannot be read."""
    what = _magic(path)
    if what:
        return _NotParquet(what)
    try:
        return read(path)
    except Exception as exc:
        return exc


def _schema_safe(path: Path) -> pa.Schema | Exception:
    return _safely(pq.read_schema, path)


def _read_safe(path: Path) -> pa.Table | Exception:
    return _safely(pq.read_table, path)


def _read_many_safe(paths: Sequence[Path]) -> list[pa.Table | Exception]:
    if len(paths) < 64:
        return [_read_safe(p) for p in paths]
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=min(16, (os.cpu_count() or 2) * 2)) as ex:
        return list(ex.map(_read_safe, paths))


def _family(t: pa.DataType) -> str:
    if pa.types.is_null(t):
        return "null"
    if pa.types.is_boolean(t):
        return "bool"
    if pa.types.is_integer(t):
        return "int"
    if pa.types.is_floating(t):
        return "float"
    if pa.types.is_string(t) or pa.types.is_large_string(t):
        return "string"
    if pa.types.is_timestamp(t):
        return "timestamp"
    return str(t)


def _fits(found: pa.DataType, expected: pa.DataType) -> bool:
    """Whether a column stored as ``found`` reads as ``expected`` (null: a column of nulls; an
    integer reads as a float)."""
    f, e = _family(found), _family(expected)
    return f == e or f == "null" or (e == "float" and f == "int")


def _vote(schemas: Sequence[pa.Schema]) -> dict[str, pa.DataType]:
    """Per column, the type most files have (ties: the first seen); nulls do not vote."""
    counts: dict[str, dict[str, list]] = {}
    for s in schemas:
        for f in s:
            fam = _family(f.type)
            if fam != "null":
                counts.setdefault(f.name, {}).setdefault(fam, [0, f.type])[0] += 1
    return {name: max(c.values(), key=lambda v: v[0])[1] for name, c in counts.items()}


def _summary_problem(schema: pa.Schema, view: _KindView, votes: Mapping[str, pa.DataType]) -> str | None:
    names = set(schema.names)
    for f in SUMMARY_HEAD:
        if f.name not in names:
            return f"the summary has no column {f.name}"
    for f in schema:
        if f.name in _FIXED_TYPES:
            expected = _FIXED_TYPES[f.name]
        elif f.name.startswith("result."):
            expected = pa.float64()
        elif f.name.startswith(("param.", "setting.")):
            expected = view.declared(f.name) or votes.get(f.name)
        else:
            continue
        if expected is not None and not _fits(f.type, expected):
            return f"the summary's column {f.name} is {f.type}, expected {expected}"
    return None


def _row_problem(table: pa.Table, e: Entry) -> str | None:
    if table.num_rows != 1:
        return f"the summary has {table.num_rows} rows, expected 1"
    for col, want in (("prov.run_id", e.run_id), ("status", e.status), ("prov.kind", e.kind)):
        got = table.column(col)[0].as_py()
        if got != want:
            return f"the summary has {col} = {got!r}, but the run is stored as {want!r}"
    return None


def _manifest(schema: pa.Schema) -> list[str] | None:
    raw = (schema.metadata or {}).get(MANIFEST_KEY)
    if raw is None:
        return None
    try:
        names = json.loads(raw)
    except ValueError:
        return None
    return [str(n) for n in names] if isinstance(names, list) else None


def _reference_schema(schemas: Sequence[pa.Schema]) -> pa.Schema | None:
    """What a table's files have in common, for a kind whose declaration is not loaded: every
    column any file has (in order of appearance), typed as most files type it."""
    if not schemas:
        return None
    votes = _vote(schemas)
    first: dict[str, pa.DataType] = {}
    for s in schemas:
        for f in s:
            first.setdefault(f.name, f.type)
    return pa.schema([pa.field(n, votes.get(n, t)) for n, t in first.items()], metadata=schemas[0].metadata)


def _table_union(name: str, declared: pa.Schema | None, schemas: Sequence[pa.Schema]) -> pa.Schema:
    """The one schema of an extra table's files: ``prov.run_id``, the declared columns with their
    types, then any other column a file has (types voted)."""
    fields: dict[str, pa.DataType] = {"prov.run_id": pa.string()}
    for f in declared or ():
        fields.setdefault(f.name, f.type)
    votes = _vote(schemas)
    for s in schemas:
        for f in s:
            if f.name not in fields:
                fields[f.name] = votes.get(f.name, f.type)
    return pa.schema(list(fields.items()), metadata={"monostress.table": name,
                                                     "monostress.store_schema": str(SCHEMA_VERSION)})


def _table_problem(name: str, got: pa.Table | pa.Schema, ref: pa.Schema, run_id: str) -> str | None:
    schema = got.schema if isinstance(got, pa.Table) else got
    have = {f.name: f.type for f in schema}
    if "prov.run_id" not in have:
        return f"the {name} table has no column prov.run_id"
    for f in ref:   # a column missing from an older file reads as nulls
        if f.name in have and not _fits(have[f.name], f.type):
            return f"the {name} table's column {f.name} is {have[f.name]}, expected {f.type}"
    if isinstance(got, pa.Table) and "prov.run_id" in have and got.num_rows:
        ids = set(got.column("prov.run_id").to_pylist())
        if ids != {run_id}:
            other = sorted(str(i) for i in ids - {run_id})[:1]
            return f"the {name} table holds rows of run {other[0] if other else '?'}, not {run_id}"
    return None


def known_kind(name: str) -> Kind | None:
    try:
        load_plugins()
    except InputError:
        pass
    return _REGISTRY.get(name)


def _arrow_type(v: Any) -> pa.DataType:
    if isinstance(v, bool):
        return pa.bool_()
    if isinstance(v, int):
        return pa.int64()
    if isinstance(v, float):
        return pa.float64()
    if isinstance(v, str):
        return pa.string()
    raise TypeError(f"unsupported parameter value {v!r}")


def _copy_file(src: Path, dst: Path, *, replace: bool, dry_run: bool = False) -> int:
    """Copy ``src`` to ``dst`` through a hidden temporary name in ``dst``'s directory (flushed,
    then renamed): 1 if copied (``dry_run``: if it would be), 0 if ``src`` is missing or ``dst``
    exists and ``replace`` is false."""
    if not src.is_file() or (dst.exists() and not replace):
        return 0
    if dry_run:
        return 1
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.parent / f".tmp-{secrets.token_hex(8)}-{dst.name}"
    try:
        shutil.copyfile(src, tmp)
        _fsync(tmp)
        os.replace(tmp, dst)
    finally:
        tmp.unlink(missing_ok=True)
    return 1


def _conform(table: pa.Table, schema: pa.Schema) -> pa.Table:
    """Cast ``table`` to ``schema``: reorder, cast, and add missing columns as nulls."""
    cols = []
    for f in schema:
        if f.name in table.column_names:
            cols.append(table.column(f.name).cast(f.type))
        else:
            cols.append(pa.nulls(table.num_rows, f.type))
    return pa.Table.from_arrays(cols, schema=schema)


def _toml_safe(obj: Any) -> Any:
    """Drop ``None`` (TOML has no null) and turn tuples into lists, recursively."""
    if isinstance(obj, Mapping):
        return {str(k): _toml_safe(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, (list, tuple)):
        return [_toml_safe(v) for v in obj]
    if isinstance(obj, float) and math.isnan(obj):
        return "nan"
    return obj


def read_runs(store: str | os.PathLike | RunStore, kind: str | None = None,
              status: str | None = None) -> pd.DataFrame:
    """Every visible run of the store (optionally of one ``kind`` and ``status``) as a DataFrame
    with the namespaced columns ``prov.run_id``, ``prov.kind``, ``status``, ``param.*``,
    ``setting.*``, ``result.*``, ``error``, ``prov.*``; sorted by kind, parameters, run id.
    A store that does not exist reads as empty."""
    st = store if isinstance(store, RunStore) else RunStore(store)
    return st.read_runs(kind=kind, status=status)
