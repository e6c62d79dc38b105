"""Item 9 of issue 14: a store that cannot be written (disk full, read-only file system, write
refused) gives one line saying what failed, where, and how many runs are safely stored, exit 1,
from ``sweep``, ``figure --out`` and ``db --csv``; the store stays consistent and a rerun resumes.
A sweep of a complete store on a read-only file system has nothing to write and succeeds.

The conditions are real: a 2 MB tmpfs that fills up, and a tmpfs remounted read-only (this needs
root; without it the disk-full test falls back to a per-file size limit, RLIMIT_FSIZE, in a
subprocess, and the read-only tests are skipped). Write refused (EACCES) cannot be produced for
root, who passes every permission check, so it is simulated in-process."""

from __future__ import annotations

import errno
import re
import subprocess
import sys

import pandas as pd
import pytest

from monostress.study import RunStore

from .conftest import one_line, remount, subprocess_env, tmpfs, write
from .stores import SD, TOY, dilute_store

BIG = """
kind = "rel_big"
name = "big"
[axes]
zeta = [0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55]
nu = 0
[settings]
rows = 20000
"""
STORED = re.compile(r"stopped after storing (\d+) runs; (\d+) of its (\d+) runs are safely stored")


def _assert_consistent(cli, root) -> pd.DataFrame:
    """Every visible entry complete, nothing half-written visible, ``db check`` clean."""
    df = RunStore(root).read_runs()
    assert (df["status"] == "ok").all()
    code, out, err = cli("db", "check", "--store", root)
    assert code == 0, out
    return df


def _fill(path) -> None:
    """Fill the file system holding ``path`` to the last byte (unbuffered writes until ENOSPC)."""
    import os
    fd = os.open(path / "filler", os.O_WRONLY | os.O_CREAT, 0o644)
    try:
        for chunk in (65536, 4096, 1):
            try:
                while True:
                    os.write(fd, b"\0" * chunk)
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
    finally:
        os.close(fd)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_disk_full_mid_sweep_one_line_exit_1_store_consistent_and_the_rerun_completes(cli, tmp_path, jobs):
    cfg = write(tmp_path / "big.toml", BIG)
    mnt = tmp_path / "mnt"
    with tmpfs(mnt, "2m") as mounted:
        if not mounted:
            return _disk_full_by_rlimit(tmp_path, cfg)
        code, out, err = cli("sweep", cfg, "--store", mnt / "st", "-j", jobs, "--no-progress")
        assert code == 1, (out, err)
        line = one_line(err)
        assert line.startswith("Error: sweep big: cannot write the run store") and "No space left on device" in line
        n, safe, total = map(int, STORED.search(line).groups())
        assert 1 <= n == safe < total == 10
        df = _assert_consistent(cli, mnt / "st")
        assert len(df) == safe
        assert not list((mnt / "st" / "rel_big").rglob(".*"))
        remount(mnt, "size=16m")
        code, out, err = cli("sweep", cfg, "--store", mnt / "st", "-j", jobs, "--no-progress")
        assert code == 0 and f"{safe} already done, {10 - safe} to run" in out, (out, err)
        assert len(_assert_consistent(cli, mnt / "st")) == 10


def _disk_full_by_rlimit(tmp_path, cfg) -> None:
    """The fallback: files may not grow beyond 256 kB (RLIMIT_FSIZE; SIGXFSZ ignored, so a write
    past it fails with EFBIG), so the first run's 320 kB table cannot be written."""
    import resource
    import signal

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (256 * 1024, 256 * 1024))

    r = subprocess.run([sys.executable, "-m", "monostress.cli.main", "sweep", str(cfg), "--store", "st", "-j", "1",
                        "--no-progress"], cwd=tmp_path, env=subprocess_env(), capture_output=True, text=True,
                       preexec_fn=limit, timeout=120)
    assert r.returncode == 1, r.stderr
    line = one_line(r.stderr)
    assert "cannot write the run store" in line and "File too large" in line and "0 of its 10 runs" in line
    assert len(RunStore(tmp_path / "st").read_runs()) == 0


def test_read_only_store_sweep_db_figure_and_csv_each_fail_in_one_line_or_succeed_reading(cli, tmp_path):
    cfg = write(tmp_path / "toy.toml", TOY)
    more = write(tmp_path / "more.toml", TOY.replace("[1e-3, 1e-2, 1e-1]", "[1e-3, 1e-2, 1e-1, 0.2]"))
    mnt = tmp_path / "mnt"
    with tmpfs(mnt, "8m") as mounted:
        if not mounted:
            pytest.skip("mounting a tmpfs is not permitted here")
        assert cli("sweep", cfg, "--store", mnt / "st", "-j", "1", "--no-progress")[0] == 0
        dilute_store(mnt / "st")
        remount(mnt, "ro")
        # complete store: nothing to write, so nothing fails
        code, out, err = cli("sweep", cfg, "--store", mnt / "st", "-j", "1", "--no-progress")
        assert code == 0 and "all 6 runs already done; nothing run and nothing written" in one_line(out), (out, err)
        assert "Read-only file system" in out
        # a run to do: one line, exit 1, nothing changed
        code, out, err = cli("sweep", more, "--store", mnt / "st", "-j", "1", "--no-progress")
        assert code == 1 and "Read-only file system" in one_line(err) and "nothing was run; 6 of its 8 runs" in err
        # reading works; writing the outputs into the read-only file system does not
        code, out, err = cli("db", "--store", mnt / "st")
        assert code == 0 and "12 runs (ok: 12)" in out
        code, out, err = cli("db", "--store", mnt / "st", "--csv", mnt / "runs.csv")
        assert code == 1 and "Read-only file system" in one_line(err) and "--csv" in err
        code, out, err = cli("figure", "2", "--store", mnt / "st", "--out", mnt / "figs")
        assert code == 1 and "cannot write the figure files" in one_line(err) and "Read-only file system" in err
        code, out, err = cli("figure", "2", "--store", mnt / "st", "--out", tmp_path / "figs")
        assert code == 0, err
        remount(mnt, "rw")
        assert len(_assert_consistent(cli, mnt / "st")) == 12
        assert not (mnt / "runs.csv").exists() and not (mnt / "figs").exists()


def test_disk_full_for_figure_out_and_db_csv_one_line_exit_1(cli, tmp_path):
    dilute_store(tmp_path / "st")
    mnt = tmp_path / "mnt"
    with tmpfs(mnt, "256k") as mounted:
        if not mounted:
            pytest.skip("mounting a tmpfs is not permitted here")
        _fill(mnt)
        code, out, err = cli("figure", "2", "--store", "st", "--out", mnt / "figs")
        assert code == 1 and "No space left on device" in one_line(err), err
        code, out, err = cli("db", "--store", "st", "--csv", mnt / "runs.csv")
        assert code == 1 and "No space left on device" in one_line(err), err
        assert not [p.name for p in mnt.rglob("*") if p.name.endswith(".tmp")]   # no temporary left behind


def test_write_refused_mid_sweep_is_one_line_exit_1_and_the_store_stays_consistent(cli, tmp_path, monkeypatch):
    import pyarrow.parquet as pq
    cfg = write(tmp_path / "toy.toml", TOY)
    real = pq.write_table
    calls = []

    def refuse(table, path, **kw):   # the fourth run's summary is refused (EACCES), as by a changed ACL
        calls.append(path)
        if len(calls) == 4:
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real(table, path, **kw)

    monkeypatch.setattr(pq, "write_table", refuse)
    code, out, err = cli("sweep", cfg, "--store", "st", "-j", "1", "--no-progress")
    assert code == 1 and "Permission denied" in one_line(err), err
    assert "stopped after storing 3 runs; 3 of its 6 runs are safely stored" in err
    monkeypatch.setattr(pq, "write_table", real)
    assert len(_assert_consistent(cli, "st")) == 3
    code, out, err = cli("sweep", cfg, "--store", "st", "-j", "1", "--no-progress")
    assert code == 0 and "3 already done, 3 to run" in out




def test_checkpoints_on_a_full_disk_are_reported_and_the_run_still_completes_identically(cli, tmp_path):
    cfg = write(tmp_path / "sd.toml", SD)
    assert cli("sweep", cfg, "--store", "ref", "-j", "1", "--no-progress")[0] == 0
    ck = tmp_path / "st" / "checkpoints"
    with tmpfs(ck, "64k") as mounted:
        if not mounted:
            pytest.skip("mounting a tmpfs is not permitted here")
        _fill(ck)
        code, out, err = cli("sweep", cfg, "--store", "st", "-j", "1", "--no-progress", "--checkpoint-every", "0.1")
        assert code == 0 and "1 ok, 0 failed" in out, (out, err)
        warns = [ln for ln in err.splitlines() if ln.startswith("warning: checkpoint")]
        assert warns and all("not written" in w and "the run goes on" in w for w in warns), err
        assert not [p for p in ck.rglob("*.tmp")] and not [p for p in ck.rglob("*.npz")]
        a, b = RunStore("ref").read_runs("sd").iloc[0], RunStore("st").read_runs("sd").iloc[0]
        for k in ("eta", "n1", "n2", "min_gap"):
            assert a[f"result.{k}"] == b[f"result.{k}"], k
