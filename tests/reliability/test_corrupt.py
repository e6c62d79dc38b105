"""Item 7 of issue 14: one corrupted file (truncated, random bytes, empty, a valid Parquet file
with a column of the wrong type) breaks nothing wholesale. ``db`` and every figure skip the bad
entry with one warning line naming it; the sweep does not count it as done and recomputes it; a
corrupted blocks table leaves figure 4 and the cluster figure to the complete runs."""

from __future__ import annotations

import pandas as pd
import pytest

from monostress.study import RunStore

from .conftest import write
from .stores import CORRUPTIONS, TOY, corrupt, dilute_store, run_file, sd_store


def _warnings(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("warning:")]


@pytest.mark.parametrize("how", CORRUPTIONS)
def test_a_corrupted_summary_is_skipped_by_db_with_one_warning_and_recomputed_by_the_sweep(cli, tmp_path, how):
    cfg = write(tmp_path / "toy.toml", TOY)
    assert cli("sweep", cfg, "--store", "st", "-j", "1", "--no-progress")[0] == 0
    store = RunStore("st")
    victim = sorted(e.run_id for e in store.entries("toy"))[1]
    corrupt(run_file(store, "toy", victim, "summary"), how, column="result.k")
    code, out, err = cli("db", "--store", "st")
    assert code == 0 and "Traceback" not in err, err
    assert "5 runs (ok: 5)" in out
    warns = _warnings(err)
    assert len(warns) == 1 and victim in warns[0] and "the summary" in warns[0], err
    code, out, err = cli("db", "--store", "st", "--csv", "all.csv")
    assert code == 0 and len(pd.read_csv("all.csv")) == 5
    code, out, err = cli("sweep", cfg, "--store", "st", "--dry-run")
    assert code == 0 and "would run 1 " in out and "5 already done" in out, out
    code, out, err = cli("sweep", cfg, "--store", "st", "-j", "1", "--no-progress")
    assert code == 0 and "ran 1 in" in out and victim in err, (out, err)
    code, out, err = cli("db", "--store", "st")
    assert code == 0 and "6 runs (ok: 6)" in out and not _warnings(err), (out, err)


@pytest.mark.parametrize("how", CORRUPTIONS)
def test_figure_2_skips_a_corrupted_dilute_summary(cli, tmp_path, how):
    store, specs = dilute_store(tmp_path / "st")
    victim = specs[2]
    corrupt(run_file(store, "dilute", victim.run_id, "summary"), how, column="result.k")
    code, out, err = cli("figure", "2", "--store", "st", "--out", "figs")
    assert code == 0, err
    warns = _warnings(err)
    assert len(warns) == 1 and victim.run_id in warns[0], err
    fig = pd.read_csv(tmp_path / "figs" / "fig2.csv")
    assert len(fig) == len(specs) - 1 and victim.run_id not in set(fig["run_id"])


@pytest.mark.parametrize("how", CORRUPTIONS)
@pytest.mark.parametrize("figure", ["4", "clusters"])
def test_a_corrupted_blocks_table_leaves_figure_4_and_clusters_to_the_complete_runs(cli, tmp_path, how, figure):
    store, specs = sd_store(tmp_path / "st")
    victim = specs[0]
    corrupt(run_file(store, "sd", victim.run_id, "blocks"), how, column="eta" if figure == "4" else "cluster")
    code, out, err = cli("figure", figure, "--store", "st", "--out", "figs")
    assert code == 0, err
    warns = _warnings(err)
    assert len(warns) == 1 and victim.run_id in warns[0] and "the blocks table" in warns[0], err
    stem = "fig4" if figure == "4" else "fig_clusters"
    fig = pd.read_csv(tmp_path / "figs" / f"{stem}.csv")
    assert fig["seeds"].tolist() == [1] and fig["run_ids"].tolist() == [specs[1].run_id]


def test_a_corrupted_saved_sweep_is_skipped_by_figure_sweep_with_one_warning(cli, tmp_path):
    from .stores import T0
    store, specs = dilute_store(tmp_path / "st")
    store.save_sweep({"kind": "dilute", "name": "mine", "sweep": {"run_ids": [s.run_id for s in specs[:2]]}},
                     "mine", T0)
    (store.sweeps_dir / "20990101T000000.000000Z-broken.toml").write_bytes(b"\x00 not = [toml")
    code, out, err = cli("figure", "2", "--store", "st", "--out", "figs", "--sweep", "mine")
    assert code == 0, err
    warns = _warnings(err)
    assert len(warns) == 1 and "broken.toml" in warns[0], err
    assert len(pd.read_csv(tmp_path / "figs" / "fig2.csv")) == 2
