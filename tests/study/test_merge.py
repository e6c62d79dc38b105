"""``RunStore.merge`` / ``monostress db merge``: runs made in other stores (other machines) copied
in with the target's schema, atomically, ok runs kept, failed ones replaced, incomplete ones
skipped, trajectories / checkpoints / sweep records along; a rerun copies nothing."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
from click.testing import CliRunner

from monostress.study import RunRecord, RunSpec, RunStore, get_kind, read_runs

from .plugin_kinds import toy_values
from .test_store import SETTINGS, record


def series_record(zeta, nu, extra=None):
    """A ``toy_series`` run with a 3-row series table (``extra``: one more result column)."""
    from monostress.study.executor import execute_run
    from monostress.study.runner import SweepRun
    kind = get_kind("toy_series")
    spec = RunSpec.make("toy_series", "toy-1", {"zeta": zeta, "nu": nu}, SETTINGS)
    out = execute_run(SweepRun(kind.run), spec, kind.tables)
    results = {**out.results, **(extra or {})}
    return RunRecord("toy_series", spec.run_id, "ok", spec.params, spec.settings, results,
                     {"timestamp_utc": out.timestamp_utc, "host": "elsewhere"}, tables=out.tables), kind


def invoke(*args):
    from monostress.cli.main import cli
    return CliRunner().invoke(cli, ["db", *map(str, args)])


def run_main(monkeypatch, capsys, *args):
    """``monostress db ...`` through the entry point (which turns input errors into exit 2):
    (exit code, stderr)."""
    import pytest

    from monostress.cli.main import main
    monkeypatch.setattr("sys.argv", ["monostress", "db", *map(str, args)])
    with pytest.raises(SystemExit) as exc:
        main()
    return exc.value.code, capsys.readouterr().err


def test_merge_copies_runs_with_their_tables_and_a_rerun_copies_nothing(tmp_path):
    a, b = RunStore(tmp_path / "a"), RunStore(tmp_path / "b")
    toy = get_kind("toy")
    a.write_run(record(0.01, 0.0), toy)
    b.write_run(record(0.001, math.inf), toy)
    rec, kind = series_record(0.01, 1.0, extra={"only_in_b": 7.5})   # a column the target lacks
    b.write_run(rec, kind)
    (b.root / "sweeps").mkdir(exist_ok=True)
    (b.root / "sweeps" / "20260101T000000Z-x.toml").write_text('name = "x"\n')
    traj = b.root / "trajectories" / "toy_series" / f"{rec.run_id}.gsd"
    traj.parent.mkdir(parents=True)
    traj.write_bytes(b"GSD-bytes")
    rep = a.merge(b)
    assert rep.copied == {"toy": 1, "toy_series": 1} and rep.kept == 0 and not rep.skipped
    assert rep.trajectories == 1 and rep.sweeps == 1
    df = read_runs(a.root, kind="toy")
    assert sorted(df["param.zeta"]) == [0.001, 0.01]
    got = read_runs(a.root, kind="toy_series").iloc[0]
    assert got["result.only_in_b"] == 7.5 and got["prov.host"] == "elsewhere"
    series = a.read_table("toy_series", "series")
    np.testing.assert_array_equal(series["eta"], toy_values(0.01, 1.0)["k"] + np.arange(3.0))
    assert (a.root / "trajectories" / "toy_series" / f"{rec.run_id}.gsd").read_bytes() == b"GSD-bytes"
    assert a.check().clean
    # every file of a dataset carries the dataset's one schema (readers never merge columns)
    schemas = {pq.read_schema(p).remove_metadata() for p in (a.root / "toy" / "summary").glob("*.parquet")}
    assert len(schemas) == 1
    again = a.merge(b)
    assert again.total == 0 and again.kept == 2 and again.trajectories == 0 and again.sweeps == 0


def test_an_ok_run_is_kept_a_failed_one_is_replaced_and_an_incomplete_source_run_is_skipped(tmp_path):
    a, b = RunStore(tmp_path / "a"), RunStore(tmp_path / "b")
    toy = get_kind("toy")
    ok_here = record(0.01, 0.0, host="target")
    a.write_run(ok_here, toy)
    a.write_run(record(0.001, 0.0, status="failed"), toy)
    b.write_run(record(0.01, 0.0, status="failed"), toy)          # loses against the target's ok run
    b.write_run(record(0.001, 0.0, host="source"), toy)           # replaces the target's failed run
    broken = record(0.1, 1.0)
    b.write_run(broken, toy)
    (b.root / "toy" / "summary" / f"{broken.run_id}.parquet").write_bytes(b"not parquet")
    rep = a.merge(b)
    assert rep.copied == {"toy": 1} and rep.replaced == 1 and rep.kept == 1
    assert len(rep.skipped) == 1 and broken.run_id in rep.skipped[0]
    df = read_runs(a.root, kind="toy").set_index("param.zeta")
    assert list(df["status"]) == ["ok", "ok"] and df.loc[0.001, "prov.host"] == "source"
    assert df.loc[0.01, "prov.host"] == "target"
    assert broken.run_id not in set(df["prov.run_id"]) and a.check().clean


def test_the_checkpoint_of_a_run_under_way_comes_along_unless_the_run_is_done_here(tmp_path):
    a, b = RunStore(tmp_path / "a"), RunStore(tmp_path / "b")
    toy = get_kind("toy")
    done = record(0.01, 0.0)
    a.write_run(done, toy)
    arriving = record(0.02, 0.0)
    b.write_run(arriving, toy)
    (a.root / "checkpoints" / "toy").mkdir(parents=True)
    (a.root / "checkpoints" / "toy" / f"{arriving.run_id}.npz").write_bytes(b"run half done here")
    ck = b.root / "checkpoints" / "toy"
    ck.mkdir(parents=True)
    under_way, finished = "1" * 32, done.run_id
    (ck / f"{under_way}.npz").write_bytes(b"state")
    (ck / f"{finished}.npz").write_bytes(b"old state")
    (ck / "notes.npz").write_bytes(b"not a run")
    rep = a.merge(b)
    assert rep.checkpoints == 1
    assert (a.root / "checkpoints" / "toy" / f"{under_way}.npz").read_bytes() == b"state"
    assert not (a.root / "checkpoints" / "toy" / f"{arriving.run_id}.npz").exists()   # the run arrived complete
    assert not (a.root / "checkpoints" / "toy" / f"{finished}.npz").exists()
    # a newer checkpoint elsewhere replaces this store's; a newer one here is kept
    import os
    here = a.root / "checkpoints" / "toy" / f"{under_way}.npz"
    (ck / f"{under_way}.npz").write_bytes(b"further elsewhere")
    os.utime(here, ns=(1, 1))
    assert a.merge(b).checkpoints == 1 and here.read_bytes() == b"further elsewhere"
    here.write_bytes(b"mine, resumed here")
    os.utime(ck / f"{under_way}.npz", ns=(1, 1))
    assert a.merge(b).checkpoints == 0 and here.read_bytes() == b"mine, resumed here"


def test_db_merge_command_line(tmp_path, monkeypatch, capsys):
    a, b, c = RunStore(tmp_path / "a"), RunStore(tmp_path / "b"), RunStore(tmp_path / "c")
    toy = get_kind("toy")
    b.write_run(record(0.01, 0.0), toy)
    c.write_run(record(0.02, 0.0), toy)
    r = invoke("merge", "--store", a.root, "--from", b.root, "--from", c.root)
    assert r.exit_code == 0, r.output
    assert r.output.count("runs copied") == 2 and len(read_runs(a.root, kind="toy")) == 2
    # bad input: one line, exit 2, nothing written
    before = sorted(p.name for p in (a.root / "toy" / "summary").iterdir())
    for args, message in ((("--from", tmp_path / "nowhere"), "no run store"),
                          (("--from", a.root), "the target store itself"),
                          ((), "needs at least one --from"),
                          (("--from", b.root, "--where", "zeta=1"), "takes only --store and --from")):
        code, err = run_main(monkeypatch, capsys, "merge", "--store", a.root, *args)
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, (args, err)
    code, err = run_main(monkeypatch, capsys, "--store", a.root, "--from", b.root)
    assert code == 2 and "'--from' goes with 'db merge'" in err
    assert sorted(p.name for p in (a.root / "toy" / "summary").iterdir()) == before
    assert isinstance(pd.read_parquet(a.root / "toy" / "summary"), pd.DataFrame)


def test_a_merge_that_fails_midway_leaves_complete_runs_only_and_the_rerun_finishes(tmp_path, monkeypatch):
    """A write refused at the second run (a full disk, say): the first run is in, complete; the
    second is absent, with no file of it left visible; the rerun copies it."""
    import pytest
    a, b = RunStore(tmp_path / "a"), RunStore(tmp_path / "b")
    toy = get_kind("toy")
    for zeta in (0.01, 0.02, 0.03):
        b.write_run(record(zeta, 0.0), toy)
    real = RunStore._commit
    calls = []

    def refusing(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(RunStore, "_commit", refusing)
    with pytest.raises(OSError):
        a.merge(b)
    monkeypatch.setattr(RunStore, "_commit", real)
    assert len(read_runs(a.root, kind="toy")) == 1 and a.check().clean
    rep = a.merge(b)
    assert rep.total == 2 and rep.kept == 1 and len(read_runs(a.root, kind="toy")) == 3


def test_a_dry_run_reports_what_a_merge_does_and_writes_nothing(tmp_path):
    a, b = RunStore(tmp_path / "a"), RunStore(tmp_path / "b")
    toy = get_kind("toy")
    b.write_run(record(0.01, 0.0), toy)
    b.write_run(record(0.02, 0.0), toy)
    ck = b.root / "checkpoints" / "toy"
    ck.mkdir(parents=True)
    (ck / f"{'2' * 32}.npz").write_bytes(b"state")
    dry = a.merge(b, dry_run=True)
    assert not a.root.exists()                           # not even the directory
    real = a.merge(b)
    assert (dry.copied, dry.kept, dry.checkpoints, dry.sweeps) == (real.copied, real.kept, real.checkpoints,
                                                                  real.sweeps)
    again = a.merge(b, dry_run=True)
    assert again.total == 0 and again.kept == 2 and again.checkpoints == 0
    r = invoke("merge", "--store", tmp_path / "c", "--from", b.root, "--dry-run")
    assert r.exit_code == 0 and "would merge" in r.output and "2 runs would be copied" in r.output
    assert not (tmp_path / "c").exists()
