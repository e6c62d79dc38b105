"""Item 2 of issue 14: a run missing a table it was written with (its blocks or series file)
is not a complete run. Readers skip it with one warning line naming it (figure 4 pools only the
complete runs and says which it skipped), the plan does not count it as done, and the next sweep
recomputes it."""

from __future__ import annotations

import subprocess
import sys

import pandas as pd

from monostress.study import RunStore

from .conftest import PLUGINS, REPO, subprocess_env, write
from .stores import N_BLOCKS, TOY_SERIES, run_file, sd_store


def _warnings(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("warning:")]


def test_figure_4_skips_a_run_without_blocks_naming_it_and_pools_only_complete_runs(cli, tmp_path):
    store, specs = sd_store(tmp_path / "st")
    missing = specs[1]
    (run_file(store, "sd", missing.run_id, "blocks")).unlink()
    code, out, err = cli("figure", "4", "--store", "st", "--out", "figs")
    assert code == 0, err
    warns = _warnings(err)
    assert len(warns) == 1 and missing.run_id in warns[0] and "the blocks table is missing" in warns[0], err
    fig = pd.read_csv(tmp_path / "figs" / "fig4.csv")
    assert fig["count"].tolist() == [N_BLOCKS] and fig["seeds"].tolist() == [1]   # not 3 blocks of "2 seeds"
    assert fig["run_ids"].tolist() == [specs[0].run_id]
    code, out, err = cli("db", "--store", "st")
    assert code == 0 and "1 runs (ok: 1)" in out and len(_warnings(err)) == 1, (out, err)


def test_incomplete_run_is_not_done_and_the_next_sweep_recomputes_exactly_it(cli, tmp_path):
    cfg = write(tmp_path / "s.toml", TOY_SERIES)
    assert cli("sweep", cfg, "--store", "st", "-j", "1", "--no-progress")[0] == 0
    store = RunStore("st")
    victim = sorted(e.run_id for e in store.entries("toy_series"))[2]
    (run_file(store, "toy_series", victim, "series")).unlink()
    code, out, err = cli("sweep", cfg, "--store", "st", "--dry-run")
    assert code == 0 and "would run 1 " in out and "5 already done" in out, out
    assert any(victim[:10] in ln and ln.lstrip().startswith("retry") for ln in out.splitlines()), out
    assert victim in err and "the series table is missing" in err
    code, out, err = cli("sweep", cfg, "--store", "st", "-j", "1", "--no-progress")
    assert code == 0 and "5 already done, 1 to run" in out and "ran 1 in" in out, (out, err)
    assert victim in err                                        # said what it recomputes, and why
    series = RunStore("st").read_table("toy_series", "series")
    assert sorted(series["prov.run_id"].unique()) == sorted(e.run_id for e in store.entries("toy_series"))
    code, out, err = cli("db", "--store", "st")
    assert code == 0 and "6 runs (ok: 6)" in out and not _warnings(err)


def test_a_reader_that_does_not_load_the_physics_also_knows_the_run_is_incomplete(tmp_path):
    store, specs = sd_store(tmp_path / "st")
    (run_file(store, "sd", specs[0].run_id, "series")).unlink()
    code = ("import sys; from monostress.study import RunStore; st = RunStore(sys.argv[1]); "
            "df = st.read_runs('sd'); b = st.read_table('sd', 'blocks'); "
            "assert 'monostress.sd' not in sys.modules, 'physics imported'; "
            "print(len(df), sorted(set(b['prov.run_id'])))")
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "st")], cwd=REPO, capture_output=True, text=True,
                       env=subprocess_env(MONOSTRESS_PLUGINS=PLUGINS), timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[0] == "1" and specs[0].run_id not in r.stdout and specs[1].run_id in r.stdout
    warns = _warnings(r.stderr)
    assert len(warns) == 1 and specs[0].run_id in warns[0] and "the series table is missing" in warns[0]
