"""Per-run progress of runs in pool and dask workers (issue 15, item 4): a worker's run reports
(strain done, total) and the sweep process receives the reports while the run goes on (the
bars' ETA comes from them), for the process pool (files under ``<store>/.progress/``, read by a
thread of the sweep) and dask (events through the scheduler); the numbers are those of an
in-process sweep, a worker that dies takes nothing but its own reports, and nothing is left in
the store."""

from __future__ import annotations

import io
import threading

import pytest

from monostress.study import RunStore, parse_config, read_runs, run_sweep

from . import progress_kinds  # noqa: F401  (registers toy_progress here)

PLUGINS = "tests.study.plugin_kinds,tests.study.progress_kinds"


@pytest.fixture(autouse=True)
def _plugins(monkeypatch):
    monkeypatch.setenv("MONOSTRESS_PLUGINS", PLUGINS)


def _config(zetas=(1e-3, 1e-2), steps=6, sleep=0.4):
    return parse_config({"kind": "toy_progress", "name": "progress", "axes": {"zeta": list(zetas), "nu": [0.0]},
                         "settings": {"steps": steps, "sleep": sleep}}, source="test")


class Recorder:
    def __init__(self):
        self.lock = threading.Lock()
        self.reports: dict[str, list[tuple[float, float]]] = {}

    def __call__(self, run_id, done, total):
        with self.lock:
            self.reports.setdefault(run_id, []).append((done, total))


def _assert_reported(rec: Recorder, run_ids, total=3.0, monotonic=True):
    assert set(rec.reports) >= set(run_ids), rec.reports
    for rid in run_ids:
        got = rec.reports[rid]
        assert len(got) >= 2, (rid, got)                    # while it ran, not only at the end
        assert all(t == total for _, t in got) and 0 < got[0][0] < total
        if monotonic:
            assert [d for d, _ in got] == sorted(d for d, _ in got)


def _values(store):
    df = read_runs(store).sort_values("prov.run_id")
    return df[[c for c in df.columns if c.startswith(("prov.run_id", "status", "result."))]].reset_index(drop=True)


def test_pool_workers_report_progress_to_the_sweep(tmp_path):
    cfg = _config()
    rec = Recorder()
    res = run_sweep(cfg, RunStore(tmp_path / "st"), jobs=2, progress=False, on_run_progress=rec)
    assert len(res.ok) == 2
    _assert_reported(rec, [s.run_id for s in res.ok])
    assert not (tmp_path / "st" / ".progress").exists()
    ref = run_sweep(cfg, RunStore(tmp_path / "ref"), jobs=1, progress=False)
    assert len(ref.ok) == 2
    assert _values(tmp_path / "st").equals(_values(tmp_path / "ref"))


def test_pool_progress_bars_show_strain_and_eta(tmp_path):
    out = io.StringIO()
    res = run_sweep(_config(zetas=(1e-3,)), RunStore(tmp_path / "st"), jobs=2, progress=True, progress_file=out,
                    run_progress_after=0.0)
    text = out.getvalue()
    rid = res.ok[0].run_id
    assert f"run {rid[:10]}" in text and "/3 strain" in text and "<" in text, text


def test_a_dying_worker_takes_only_its_own_reports(tmp_path, monkeypatch):
    monkeypatch.setenv("TOY_DIE_ZETA", "0.01")
    rec = Recorder()
    res = run_sweep(_config(zetas=(1e-3, 1e-2, 1e-1)), RunStore(tmp_path / "st"), jobs=2, progress=False,
                    on_run_progress=rec)
    assert len(res.ok) == 2 and len(res.failed) == 1 and "died" in res.failed[0][1]
    _assert_reported(rec, [s.run_id for s in res.ok], monotonic=False)   # a run in flight is rerun from 0
    assert not (tmp_path / "st" / ".progress").exists()


def test_leftover_reports_of_a_killed_sweep_are_removed_by_the_next_one(tmp_path):
    left = tmp_path / "st" / ".progress"
    left.mkdir(parents=True)
    (left / f"{'a' * 32}.json").write_text('{"done": 1, "total": 2}')
    res = run_sweep(_config(zetas=(1e-3,), steps=1, sleep=0.0), RunStore(tmp_path / "st"), jobs=1, progress=False)
    assert len(res.ok) == 1 and not left.exists()


def test_dask_workers_report_progress_to_the_sweep(tmp_path):
    pytest.importorskip("distributed")
    from monostress.study.dask_executor import DaskExecutor
    cfg = _config()
    rec = Recorder()
    with DaskExecutor(jobs=2) as ex:
        res = run_sweep(cfg, RunStore(tmp_path / "st"), executor=ex, progress=False, on_run_progress=rec)
        assert ex._relay is None
    assert len(res.ok) == 2, res.failed
    _assert_reported(rec, [s.run_id for s in res.ok])
    assert len(run_sweep(cfg, RunStore(tmp_path / "ref"), jobs=1, progress=False).ok) == 2
    assert _values(tmp_path / "st").equals(_values(tmp_path / "ref"))
    assert sorted(p.name for p in (tmp_path / "st").iterdir()) == [".lock", "STORE.json", "sweeps", "toy_progress"]
