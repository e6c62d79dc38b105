"""`monostress figure 4|5|clusters`: the SD figures from a real (tiny) store of ``sd`` and
``dilute`` runs. The pooled values are recomputed here from the ``blocks`` tables, independently
of monostress.figures.sd; the figures must read the store only."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from datetime import UTC, datetime

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from monostress.errors import InputError
from monostress.study import RunRecord, RunSpec, RunStore, parse_config, read_runs, run_sweep

pytest.importorskip("monostress.sd.simulate")

CS = [0.2, 0.4]
ZETAS = [1e-3, 1e-2]
NUS = [0.0, math.inf]
POINT = ["c", "zeta", "nu", "n"]
# far_field_every = 10 only makes the runs cheap; the figures do not care about the physics
SD_CONFIG = {
    "kind": "sd", "name": "tiny_sd",
    "axes": {"c": CS, "zeta": ZETAS, "nu": NUS, "n": 4, "strain": 0.2, "seed": [1, 2]},
    "settings": {"discard": 0.0, "block": 0.05, "far_field_every": 10},
}
DILUTE_CONFIG = {"kind": "dilute", "name": "tiny_dilute", "axes": {"zeta": ZETAS, "nu": NUS}}


@pytest.fixture(scope="module")
def store_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("sdfig") / "st"
    store = RunStore(root)
    for cfg in (SD_CONFIG, DILUTE_CONFIG):
        res = run_sweep(parse_config(cfg), store, jobs=1, progress=False)
        assert not res.failed, res.failed
    return root


@pytest.fixture
def copy_store(store_dir, tmp_path):
    def make(name="copy"):
        dest = tmp_path / name
        shutil.copytree(store_dir, dest)
        return dest
    return make


def expected_pooled(root, quantity):
    """The pooled block means per point, recomputed from read_runs + read_table."""
    runs = read_runs(root, kind="sd", status="ok")
    blocks = RunStore(root).read_table("sd", "blocks")
    rows = []
    for key, g in runs.groupby([f"param.{k}" for k in POINT]):
        b = blocks[blocks["prov.run_id"].isin(set(g["prov.run_id"]))]
        x = b[quantity].dropna().to_numpy(float)
        rows.append({**dict(zip(POINT, key)), "value": x.mean(), "std": x.std(ddof=1),
                     "sem": x.std(ddof=1) / math.sqrt(len(x)), "count": len(x), "seeds": len(g),
                     "blocks": x})
    return pd.DataFrame(rows)


def invoke(*args):
    from monostress.cli.main import cli
    return CliRunner().invoke(cli, [str(a) for a in args])


def check_against(csv: pd.DataFrame, exp: pd.DataFrame):
    merged = csv.merge(exp, on=POINT, suffixes=("", "_exp"), validate="one_to_one")
    assert len(merged) == len(csv)
    for col in ("value", "std", "sem"):
        np.testing.assert_allclose(merged[col], merged[f"{col}_exp"], rtol=1e-12, atol=0, err_msg=col)
    assert (merged["count"] == merged["count_exp"]).all()
    assert (merged["seeds"] == merged["seeds_exp"]).all()


@pytest.mark.parametrize("number,quantity", [(4, "eta"), (5, "n1")])
def test_figures_4_and_5_written_with_pooled_block_means(store_dir, tmp_path, number, quantity):
    r = invoke("figure", number, "--store", store_dir, "--out", tmp_path / "figs")
    assert r.exit_code == 0, r.output
    stems = [f"fig{number}.png", f"fig{number}.pdf", f"fig{number}.csv", f"fig{number}_curves.csv"]
    assert r.stdout.split() == [w for s in stems for w in ("wrote", str(tmp_path / "figs" / s))]
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == sorted(stems)   # no temp files
    assert (tmp_path / "figs" / f"fig{number}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "figs" / f"fig{number}.pdf").read_bytes()[:5] == b"%PDF-"

    df = pd.read_csv(tmp_path / "figs" / f"fig{number}.csv")
    assert list(df.columns) == ["panel", "c", "zeta", "nu", "n", "value", "std", "sem", "count", "seeds",
                                "seed_list", "strain", "model_version", "run_ids"]
    assert len(df) == len(CS) * len(ZETAS) * len(NUS)
    assert (df["panel"] == np.where(df["nu"] == 0.0, "a", "b")).all()
    assert set(df["nu"]) == {0.0, math.inf} and set(df["n"]) == {4}
    assert (df["count"] == 8).all() and (df["seeds"] == 2).all()      # 2 seeds x 4 blocks
    assert set(df["seed_list"].astype(str)) == {"1;2"} and set(df["model_version"]) == {"sd-1"}
    check_against(df, expected_pooled(store_dir, quantity))

    curves = pd.read_csv(tmp_path / "figs" / f"fig{number}_curves.csv")
    dil = read_runs(store_dir, kind="dilute", status="ok")
    coef = "k" if number == 4 else "n1"
    for panel, nu in (("a", 0.0), ("b", math.inf)):
        cv = curves[curves["panel"] == panel]
        assert (cv["curve"] == "einstein").sum() == 1
        for zeta in ZETAS:
            row = dil[(dil["param.zeta"] == zeta) & (dil["param.nu"] == nu)].iloc[0]
            got = cv[(cv["zeta"] == zeta) & (cv["nu"] == nu)].set_index("curve")
            assert got.loc["dilute", "coef"] == pytest.approx(row[f"result.{coef}"], rel=1e-14)
            assert got.loc["dilute_paper", "coef"] == pytest.approx(row[f"result.{coef}_paper"], rel=1e-14)
            assert got.loc["dilute", "run_id"] == row["prov.run_id"]


def test_error_bars_are_the_std_of_the_pooled_block_means(store_dir):
    from matplotlib.container import ErrorbarContainer

    from monostress.figures import sd
    from monostress.study.analysis import pooled_points

    st = RunStore(store_dir)
    spec = sd.FIGURES[4]
    pooled = pooled_points(st, ("eta",))
    points, curves, skipped = sd.concentration_data(pooled, sd.dilute_coefficients(st, "k"), spec)
    assert skipped == []
    exp = expected_pooled(store_dir, "eta")
    for _, e in exp.iterrows():                      # the std of the 8 block means of 2 seeds
        assert len(e["blocks"]) == 8
        assert e["std"] == pytest.approx(np.sqrt(np.sum((e["blocks"] - e["blocks"].mean()) ** 2) / 7), rel=1e-12)
    fig = sd.draw_concentration(spec, points, curves)
    drawn = []
    for ax in fig.axes:
        for cont in ax.containers:
            if isinstance(cont, ErrorbarContainer):
                data, _, (bars,) = cont.lines
                x, y = data.get_data()
                for seg, yi in zip(bars.get_segments(), y):
                    drawn.append((float(yi), float(seg[1, 1] - seg[0, 1]) / 2.0))
    assert len(drawn) == len(points)
    want = sorted(zip(points["value"], points["std"]))
    np.testing.assert_allclose(sorted(drawn), want, rtol=1e-9)


def test_cluster_figure_uses_c_04_and_the_largest_n(store_dir, tmp_path):
    r = invoke("figure", "clusters", "--store", store_dir, "--out", tmp_path / "figs")
    assert r.exit_code == 0, r.output
    for ext in ("png", "pdf", "csv"):
        assert (tmp_path / "figs" / f"fig_clusters.{ext}").is_file()
    df = pd.read_csv(tmp_path / "figs" / "fig_clusters.csv")
    assert list(df.columns) == ["c", "zeta", "nu", "n", "value", "std", "sem", "count", "seeds",
                                "seed_list", "strain", "model_version", "run_ids"]
    assert len(df) == len(ZETAS) * len(NUS) and set(df["c"]) == {0.4} and set(df["n"]) == {4}
    exp = expected_pooled(store_dir, "cluster")
    # blocks of 0.05 strain, cluster sizes saved every 0.1: half the block means are NaN, left out
    assert (df["count"] == 4).all()
    check_against(df, exp[exp["c"] == 0.4])

    from monostress.figures import sd
    from monostress.study.analysis import pooled_points
    pooled = pooled_points(RunStore(store_dir), ("cluster",))
    points, n = sd.cluster_data(pooled)
    title = sd.draw_clusters(points, n).axes[0].get_title()
    assert n == 4 and "$N = 4$" in title and "no N = 100 runs" in title


def test_store_without_sd_runs_exits_2_with_one_line(copy_store, tmp_path):
    root = copy_store("dilute_only")
    shutil.rmtree(root / "sd")
    for number in ("4", "5", "clusters"):
        r = invoke("figure", number, "--store", root, "--out", tmp_path / "figs")
        assert r.exit_code == 2, r.output
        assert len(r.stderr.strip().splitlines()) == 1
        assert r.stderr.startswith(f"Error: no finished runs of kind 'sd' in {root}")
        want = "configs/clusters.toml" if number == "clusters" else "configs/fig4_5.toml"
        assert f"run `monostress sweep {want}` first" in r.stderr
    r = invoke("figure", "4", "--store", tmp_path / "nowhere", "--out", tmp_path / "figs")
    assert r.exit_code == 2 and r.stderr.startswith("Error: --store: no run store at")
    assert "configs/fig4_5.toml" in r.stderr
    assert not (tmp_path / "figs").exists()
    r = invoke("figure", "6")
    assert r.exit_code == 2 and "'6' is not one of '2', '3', '4', '5', 'clusters', 'tradeoff'" in r.stderr


def fake_run(store, params, settings, blocks):
    spec = RunSpec.make("sd", "sd-1", params, settings)
    table = pd.DataFrame({"block": np.arange(len(blocks)), "strain_start": 0.0, "strain_end": 0.0,
                          "eta": blocks, "n1": blocks, "n2": blocks, "contacts": 0.0, "cluster": blocks})
    store.write_run(RunRecord("sd", spec.run_id, "ok", spec.params, spec.settings, {"eta": float(np.mean(blocks))},
                              {"model_version": "sd-1", "timestamp_utc": datetime.now(UTC)},
                              tables={"blocks": table}))


def test_runs_at_one_point_differing_in_a_setting_must_be_chosen(copy_store, tmp_path):
    from monostress.study.analysis import pooled_points

    root = copy_store()
    store = RunStore(root)
    base = read_runs(root, kind="sd").iloc[0]
    settings = {k.removeprefix("setting."): base[k] for k in base.index if k.startswith("setting.")}
    settings = {k: (v.item() if hasattr(v, "item") else v) for k, v in settings.items()}
    params = {"c": 0.2, "zeta": 1e-2, "nu": 0.0, "n": 4, "strain": 0.2, "seed": 3}
    fake_run(store, params, {**settings, "block": 0.1}, [2.0, 4.0])
    with pytest.raises(InputError, match=r"^3 runs at c=0.2, zeta=0.01, nu=0, n=4 differ in block; "
                                         r"choose with --where"):
        pooled_points(store)
    r = invoke("figure", "4", "--store", root, "--out", tmp_path / "figs")
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1 and "differ in block" in r.stderr
    r = invoke("figure", "4", "--store", root, "--out", tmp_path / "figs", "--where", "block=0.05")
    assert r.exit_code == 0, r.output
    assert len(pd.read_csv(tmp_path / "figs" / "fig4.csv")) == 8
    only = pooled_points(store, ("eta",), where=["block=0.1"])
    assert len(only) == 1 and only.loc[0, "value"] == 3.0 and only.loc[0, "count"] == 2
    assert only.loc[0, "std"] == pytest.approx(math.sqrt(2.0)) and only.loc[0, "seed_list"] == "3"
    # a third seed with the same settings is pooled with the other two
    fake_run(store, {**params, "seed": 4, "c": 0.4}, settings, [10.0, 10.0, 10.0, 10.0])
    pooled = pooled_points(store, ("eta",), where=["block=0.05"])
    row = pooled[(pooled["c"] == 0.4) & (pooled["zeta"] == 1e-2) & (pooled["nu"] == 0.0)].iloc[0]
    assert row["count"] == 12 and row["seeds"] == 3 and row["seed_list"] == "1;2;4"


NO_PHYSICS = r"""
import sys
from monostress.cli.main import main
store = sys.argv[1]
for n in ("4", "clusters"):
    sys.argv = ["monostress", "figure", n, "--store", store, "--out", "figs"]
    try:
        main()
    except SystemExit as exc:
        assert not exc.code, exc.code
bad = [m for m in ("monostress.sd", "monostress.dilute", "matplotlib.pyplot") if m in sys.modules]
assert not bad, bad
"""


def test_figures_import_neither_physics_nor_pyplot(store_dir, tmp_path):
    r = subprocess.run([sys.executable, "-c", NO_PHYSICS, str(store_dir)], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "figs" / "fig4.png").is_file() and (tmp_path / "figs" / "fig_clusters.png").is_file()
