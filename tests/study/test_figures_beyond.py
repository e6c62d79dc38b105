"""`monostress figure finite-size | dense | cluster-distribution | parts` (monostress.figures.beyond)
on tiny hand-written stores (no simulation): the fits recover known parameters, the files are
written, the CLI exits 0, and n_m from a hand-made GSD trajectory matches a hand count."""

from __future__ import annotations

import math
from datetime import UTC, datetime

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from monostress.figures import beyond
from monostress.sd.frames import Frame
from monostress.study import RunRecord, RunSpec, RunStore
from monostress.study import analysis as an

E = 1e-4          # half spread of the block means around the exact value: sem = E sqrt(4/3) / 2


def write_run(store, *, c, n, nu=0.0, zeta=1e-3, seed=1, strain=8.0, settings=None, blocks=None, results=None,
              tables=None, fidelity=None):
    params = {"c": c, "zeta": zeta, "nu": nu, "n": n, "strain": strain, "seed": seed}
    full = {**an._sd_defaults(), "discard": 0.0, "block": strain / 4.0, **(settings or {})}
    spec = RunSpec.make("sd", "sd-1", params, full)
    k = len(next(iter(blocks.values())))
    b = pd.DataFrame({"block": np.arange(k), "strain_start": full["block"] * np.arange(k),
                      "strain_end": full["block"] * (1 + np.arange(k)), **blocks})
    series = pd.DataFrame({"step": [0], "strain": [0.0], "eta": [1.0], "n1": [0.0], "n2": [0.0], "contacts": [0],
                           "min_gap": [0.1], "cluster": [1.0]})
    res = {"eta": float(np.mean(blocks.get("eta", [1.0]))), "steps": 100.0, "substeps": 0.0, "blocks_short": 0.0,
           **(results or {})}
    store.write_run(RunRecord("sd", spec.run_id, "ok", spec.params, spec.settings, res,
                              {"model_version": "sd-1", "timestamp_utc": datetime.now(UTC),
                               **({"fidelity": fidelity} if fidelity else {})},
                              tables={"series": series, "blocks": b, **(tables or {})}))
    return spec.run_id


def spread(value):
    return value + E * np.array([1.0, -1.0, 1.0, -1.0])


def invoke(*args):
    from monostress.cli.main import cli
    return CliRunner().invoke(cli, [str(a) for a in args])


# --------------------------------------------------------------------------------------------
# Fits on their own


def test_linear_fit_recovers_a_line_and_its_errors():
    x = np.array([1 / 25, 1 / 100, 1 / 400, 1 / 1600])
    f = beyond.linear_fit(x, 2.0 + 3.0 * x, np.full(4, 1e-3))
    assert f["intercept"] == pytest.approx(2.0, abs=1e-12) and f["slope"] == pytest.approx(3.0, abs=1e-9)
    # the covariance of weighted least squares, by hand: (X^T X)^-1 sigma^2
    X = np.stack([np.ones(4), x], axis=1)
    cov = np.linalg.inv(X.T @ X) * 1e-6
    assert f["intercept_err"] == pytest.approx(math.sqrt(cov[0, 0]), rel=1e-10)
    assert f["chi2"] == pytest.approx(0.0, abs=1e-12) and f["dof"] == 2
    # scatter of 2 sigma around the line: chi2/dof = 4 and the scaled error doubles
    g = beyond.linear_fit(x, 2.0 + 3.0 * x + 2e-3 * np.array([1, -1, 1, -1]), np.full(4, 1e-3))
    assert g["chi2_dof"] > 1 and g["intercept_err_scaled"] == pytest.approx(g["intercept_err"] * math.sqrt(
        g["chi2_dof"]), rel=1e-12)
    assert "no fit" in beyond.linear_fit([0.04], [1.0], [0.1])["note"]


def test_power_law_fit_recovers_c_j_and_beta_and_refuses_three_points():
    c = np.array([0.60, 0.65, 0.70, 0.72, 0.74])
    y = 0.5 * (0.78 - c) ** -1.5
    f = beyond.power_law_fit(c, y, 1e-4 * y)
    assert f["c_j"] == pytest.approx(0.78, abs=1e-6) and f["beta"] == pytest.approx(1.5, abs=1e-5)
    assert f["A"] == pytest.approx(0.5, rel=1e-4) and 0 < f["c_j_err"] < 1e-3 and f["note"] == ""
    assert "no fit" in beyond.power_law_fit(c[:3], y[:3], 1e-4 * y[:3])["note"]


# --------------------------------------------------------------------------------------------
# Finite size and dense from a store

NS = (25, 100, 400, 1600)


@pytest.fixture(scope="module")
def fs_store(tmp_path_factory):
    st = RunStore(tmp_path_factory.mktemp("beyond") / "fs")
    for n in NS:
        for c in (0.2, 0.4):
            write_run(st, c=c, n=n, settings={"dt": 0.04 if n < 400 else 0.01},
                      blocks={"eta": spread(2.0 + 3.0 / n), "n1": spread(-1.0 + 5.0 / n), "n2": spread(0.5)})
    return st.root


def test_finite_size_extrapolates_eta_2_plus_3_over_n_to_2(fs_store, tmp_path):
    r = invoke("figure", "finite-size", "--store", fs_store, "--out", tmp_path)
    assert r.exit_code == 0, r.output
    for name in ("finite_size.png", "finite_size.pdf", "finite_size.csv", "finite_size_fits.csv",
                 "finite_size_notes.csv"):
        assert (tmp_path / name).stat().st_size > 0
    pts = pd.read_csv(tmp_path / "finite_size.csv")
    assert len(pts) == 3 * 2 * len(NS) and set(pts["n"]) == set(NS)
    fits = pd.read_csv(tmp_path / "finite_size_fits.csv").set_index(["quantity", "c"])
    sem = E * math.sqrt(4 / 3) / 2
    for c in (0.2, 0.4):
        eta = fits.loc[("eta", c)]
        assert eta["intercept"] == pytest.approx(2.0, abs=1e-9) and eta["slope"] == pytest.approx(3.0, abs=1e-6)
        assert 0 < eta["intercept_err"] < 2 * sem and eta["chi2_dof"] == pytest.approx(0.0, abs=1e-9)
        assert fits.loc[("n1", c), "intercept"] == pytest.approx(-1.0, abs=1e-9)
        assert eta["rel_change_100"] == pytest.approx((2 + 3 / 100) / (2 + 3 / 25) - 1, rel=1e-9)
        assert eta["n_values"] == "25;100;400;1600" and eta["points"] == 4


def test_finite_size_keeps_each_preset_apart_and_leaves_out_single_size_series(tmp_path):
    """Runs of another protocol at one point (a `paper` run with other settings at N = 400, as
    the dense runs sit beside the fast finite-size runs) split neither the fast series nor its
    fit; a series at one N only is left out and named in the notes; with the fast runs
    selected (--where fidelity=fast) the same fit."""
    st = RunStore(tmp_path / "mixed")
    for n in NS:
        write_run(st, c=0.2, n=n, settings={"dt": 0.04 if n < 400 else 0.01}, fidelity="fast",
                  blocks={"eta": spread(2.0 + 3.0 / n), "n1": spread(-1.0 + 5.0 / n), "n2": spread(0.5)})
    write_run(st, c=0.2, n=400, settings={"dt": 0.005, "contact": "lagged"}, fidelity="paper",
              blocks={"eta": spread(9.0), "n1": spread(0.0), "n2": spread(0.0)})
    for contact in ("exact", "paper"):       # a lone series of the paper preset (N = 25 only)
        write_run(st, c=0.5, n=25, settings={"contact": contact}, fidelity="paper",
                  blocks={"eta": spread(4.0), "n1": spread(-0.3), "n2": spread(0.1)})
    fits = {}
    for sel in ((), ("--where", "fidelity=fast")):
        out = tmp_path / ("all" if not sel else "fast")
        r = invoke("figure", "finite-size", "--store", st.root, "--out", out, *sel)
        assert r.exit_code == 0, r.output
        f = pd.read_csv(out / "finite_size_fits.csv", keep_default_na=False)
        assert len(f) == 3 and set(f["c"]) == {0.2}, f          # eta, N1, N2 of the fast series only
        fits[sel] = f.set_index("quantity")
        notes = pd.read_csv(out / "finite_size_notes.csv", index_col=0).iloc[:, 0]
        left = notes.loc["left out (one N)"]
        if sel:
            assert left == "none"
        else:
            assert "c=0.5" in left and "N=400, fidelity=paper" in left and "contact=paper" in left
    a, b = fits[()], fits[("--where", "fidelity=fast")]
    assert a.loc["eta", "variant"] == "fidelity=fast" and b.loc["eta", "variant"] == ""
    assert a.loc["eta", "intercept"] == b.loc["eta", "intercept"] == pytest.approx(2.0, abs=1e-9)
    assert a.loc["eta", "n_values"] == "25;100;400;1600"


@pytest.fixture(scope="module")
def dense_store(tmp_path_factory):
    st = RunStore(tmp_path_factory.mktemp("beyond") / "dense")
    for c in (0.60, 0.65, 0.70, 0.72, 0.74):
        for seed in (1, 2):
            eta = 0.5 * (0.78 - c) ** -1.5
            write_run(st, c=c, n=400, seed=seed, blocks={"eta": spread(eta) if seed == 1 else eta * np.ones(4) +
                                                         E * np.array([-1, 1, -1, 1]), "n1": spread(-c),
                                                         "contacts": spread(400 * c),
                                                         "sticking": 0.25 * spread(400 * c)},
                      results={"substeps": 10.0 * seed, "steps": 100.0})
    for c in (0.60, 0.65, 0.70):        # a second series with three points: no fit
        write_run(st, c=c, n=400, nu=10.0, blocks={"eta": spread(5.0 + c), "n1": spread(0.0), "contacts": spread(1.0)})
    return st.root


def test_dense_fits_the_power_law_and_says_why_not_with_three_points(dense_store, tmp_path):
    r = invoke("figure", "dense", "--store", dense_store, "--out", tmp_path)
    assert r.exit_code == 0, r.output
    fits = pd.read_csv(tmp_path / "dense_fits.csv").set_index("nu")
    f = fits.loc[0.0]
    assert f["c_j"] == pytest.approx(0.78, abs=1e-5) and f["beta"] == pytest.approx(1.5, abs=1e-4)
    assert f["c_j_minus_square_lattice"] == pytest.approx(0.78 - math.pi / 4, abs=1e-5)
    assert f["c_j_paper_estimate"] == pytest.approx(math.pi / 4 / 1.0005, rel=1e-12)
    assert f["c_j_geometric"] == pytest.approx(math.pi / 4 / 1.0005 ** 2, rel=1e-12)
    assert math.isnan(fits.loc[10.0, "c_j"]) and "no fit" in fits.loc[10.0, "note"]
    pts = pd.read_csv(tmp_path / "dense.csv")
    p = pts[(pts["nu"] == 0.0) & (pts["c"] == 0.7)].iloc[0]
    assert p["coordination"] == pytest.approx(2 * 0.7, rel=1e-12) and p["contacts_per_sphere"] == pytest.approx(0.7)
    assert p["substeps_per_step"] == pytest.approx(0.15) and p["runs"] == 2 and p["dt"] == 0.01
    assert p["sticking_fraction"] == pytest.approx(0.25, rel=1e-12) and p["sticking_fraction_sem"] < 1e-12
    assert math.isnan(p["sticking_fraction_frames"])   # no trajectories: not faked
    q = pts[(pts["nu"] == 10.0) & (pts["c"] == 0.7)].iloc[0]
    assert math.isnan(q["sticking_fraction"])          # blocks without a sticking column: NaN, not 0
    notes = pd.read_csv(tmp_path / "dense_notes.csv").set_index("item")["note"]
    assert "0 of 13 runs" in notes["sticking_fraction_frames"]


# --------------------------------------------------------------------------------------------
# Cluster distribution from a hand-made trajectory


def frame(step, strain, pos, L, sticking):
    k = len(sticking)
    return Frame(step=step, strain=strain, box=L, tilt=0.0, pos=np.asarray(pos, float), angle=np.zeros(len(pos)),
                 eta=1.0, n1=0.0, n2=0.0, contact_i=np.arange(k), contact_j=np.arange(k) + 1, lam=np.ones(k),
                 t=np.zeros(k), sticking=np.asarray(sticking, bool))


@pytest.fixture(scope="module")
def cluster_store(tmp_path_factory):
    from monostress.trajectory import open_trajectory, trajectory_path

    st = RunStore(tmp_path_factory.mktemp("beyond") / "cl")
    L = 10.0
    chain = [[0.5 + 2.0 * k, 5.0] for k in range(5)] + [[5.0, 1.5]]            # sizes 5 (wraps along x), 1
    pairs = [[1.0, 1.0], [3.05, 1.0], [1.0, 8.0], [3.05, 8.0], [6.0, 3.0], [8.0, 5.5]]   # sizes 2, 2, 1, 1
    rid = write_run(st, c=0.3, n=6, strain=2.0, settings={"discard": 0.0, "block": 1.0},
                    blocks={"eta": [2.0, 2.0], "cluster": [3.0, 1.5]})
    with open_trajectory(trajectory_path(st.root, rid), precision="double") as sink:
        sink(frame(0, 0.0, chain, L, [True, False]))
        sink(frame(50, 1.0, pairs, L, [True, True]))
        sink(frame(100, 2.0, chain, L, [False, False]))          # at the end of the run: outside the blocks
    return st.root


def test_cluster_distribution_counts_n_m_spanning_and_the_largest_cluster_by_hand(cluster_store, tmp_path):
    r = invoke("figure", "cluster-distribution", "--store", cluster_store, "--out", tmp_path)
    assert r.exit_code == 0, r.output
    nm = pd.read_csv(tmp_path / "cluster_distribution_nm.csv")
    # frames 0 and 1 (12 spheres): clusters of 1: 1 + 2, of 2: 2, of 5: 1
    assert list(nm["m"]) == [1, 2, 5] and list(nm["clusters"]) == [3, 2, 1]
    np.testing.assert_allclose(nm["n_m"], [3 / 12, 2 / 12, 1 / 12], rtol=1e-12)
    assert set(nm["frames"]) == {2} and set(nm["spheres"]) == {12}
    p = pd.read_csv(tmp_path / "cluster_distribution.csv").iloc[0]
    assert p["spanning_probability"] == pytest.approx(0.5) and p["spanning_probability_sem"] == pytest.approx(0.5)
    assert p["spans_b1_probability"] == pytest.approx(0.5) and p["spans_b2_probability"] == 0.0
    assert p["largest_fraction"] == pytest.approx((5 / 6 + 2 / 6) / 2)
    assert p["mean_size"] == pytest.approx(2.25) and p["mean_size_frames"] == pytest.approx(12 / 6)
    assert p["frames"] == 2 and p["runs_with_trajectory"] == 1
    for name in ("cluster_distribution.png", "cluster_distribution.pdf", "cluster_distribution_notes.csv"):
        assert (tmp_path / name).stat().st_size > 0


def test_stored_cluster_statistics_join_the_trajectory_frames(cluster_store, tmp_path):
    """A second run at the same point stores its statistics (no trajectory): the point pools its
    blocks with the first run's frames and adds its histogram to theirs."""
    import shutil
    root = tmp_path / "st"
    shutil.copytree(cluster_store, root)
    sizes = pd.DataFrame({"m": [1, 3], "clusters": [6, 6], "frames": [4, 4], "spheres": [24, 24]})
    write_run(RunStore(root), c=0.3, n=6, strain=2.0, seed=2, settings={"discard": 0.0, "block": 1.0},
              blocks={"eta": [2.0, 2.0], "cluster": [2.0, 2.0], "largest": [0.5, 0.5], "spanning": [1.0, 0.0]},
              tables={"cluster_sizes": sizes})
    out = tmp_path / "out"
    assert invoke("figure", "cluster-distribution", "--store", root, "--out", out).exit_code == 0
    p = pd.read_csv(out / "cluster_distribution.csv").iloc[0]
    assert p["source"] == "mixed" and p["runs_stored"] == 1 and p["runs_with_trajectory"] == 1 and p["frames"] == 6
    # blocks: the frames' (5/6, 2/6) and the stored (0.5, 0.5); spanning (1, 0) and (1, 0)
    assert p["largest_fraction"] == pytest.approx((5 / 6 + 2 / 6 + 0.5 + 0.5) / 4)
    assert p["spanning_probability"] == pytest.approx(0.5)
    nm = pd.read_csv(out / "cluster_distribution_nm.csv")
    # frames: sizes 1 x3, 2 x2, 5 x1 over 12 spheres; stored: 1 x6, 3 x6 over 24 spheres
    assert list(nm["m"]) == [1, 2, 3, 5] and list(nm["clusters"]) == [9, 2, 6, 1] and set(nm["spheres"]) == {36}
    assert (nm["m"] * nm["n_m"]).sum() == pytest.approx(1.0)
    assert p["mean_size_frames"] == pytest.approx(36 / 18)


def test_dense_takes_the_sticking_fraction_from_a_trajectory(cluster_store, tmp_path):
    assert invoke("figure", "dense", "--store", cluster_store, "--out", tmp_path).exit_code == 0
    p = pd.read_csv(tmp_path / "dense.csv").iloc[0]
    assert p["sticking_fraction_frames"] == pytest.approx(3 / 4) and p["sticking_frames"] == 2


# --------------------------------------------------------------------------------------------
# Stress parts


def test_parts_figure_pools_each_part_and_keeps_contact_methods_apart(tmp_path):
    st = RunStore(tmp_path / "parts")
    for contact, shift in (("exact", 0.0), ("paper", 0.5)):
        for c in (0.5, 0.6):
            h, ch, cf = 2.0 + c, -1.0 + shift, 0.5
            write_run(st, c=c, n=25, settings={"contact": contact},
                      blocks={"eta": spread(1.0 + h + ch + cf), "eta_hydro": spread(h), "eta_contact_hydro":
                              spread(ch), "eta_contact_force": np.full(4, cf), "n1": spread(-c), "n1_hydro":
                              spread(-c), "n1_contact_hydro": np.zeros(4), "n1_contact_force": np.zeros(4)})
    r = invoke("figure", "parts", "--store", st.root, "--out", tmp_path / "out")
    assert r.exit_code == 0, r.output
    d = pd.read_csv(tmp_path / "out" / "stress_parts.csv", keep_default_na=False, na_values=[""])
    assert set(d["variant"]) == {"contact=exact", "contact=paper"}
    tot = d[(d["part"] == "total") & d["quantity"].isin(["eta", "n1"])]
    assert len(tot) == 8 and np.all(np.abs(tot["sum_check"]) < 1e-12)
    ch = d[(d["quantity"] == "eta") & (d["part"] == "contact_hydro") & (d["c"] == 0.6)].set_index("variant")
    assert ch.loc["contact=paper", "value"] == pytest.approx(-0.5) and ch.loc["contact=exact", "value"] == -1.0
    assert (tmp_path / "out" / "stress_parts.png").read_bytes()[:4] == b"\x89PNG"


def test_no_runs_is_one_line_and_exit_2(tmp_path):
    r = invoke("figure", "finite-size", "--store", tmp_path / "none", "--out", tmp_path)
    assert r.exit_code == 2 and "Error" in r.output


# --------------------------------------------------------------------------------------------
# The configs of the study load, with the grids their comments describe

CONFIGS = {"finite_size_small": 32, "finite_size_400": 8, "finite_size_1600_a": 2, "finite_size_1600_b": 1,
           "finite_size_1600_c": 1, "finite_size_1600_d": 1,
           "dense": 60, "clusters_1024": 4, "clusters_1024_dense_a": 2, "clusters_1024_dense_b": 1,
           "tradeoff_dense": 72, "n1_knobs": 12, "dense_start": 2, "dense_relax": 2, "dense_plain_a": 2,
           "dense_plain_b": 2,
           "dense_long_a": 1, "dense_long_b": 1, "dense_long_c": 1, "dense_long_d": 1,
           **{f"dense_z{z}_nu0_s{s}": 5 for z in ("1e-3", "1e-2") for s in (1, 2)},
           **{f"dense_z{z}_nu{nu}_s{s}_{part}": size for z in ("1e-3", "1e-2") for nu in ("0.5", "10") for s in (1, 2)
              for part, size in (("a", 2), ("b", 2), ("c", 1))}}


def test_the_beyond_configs_load_with_their_grid_sizes_and_the_dense_pieces_are_the_dense_grid():
    from pathlib import Path

    from monostress.study import expand, load_config

    root = Path(__file__).resolve().parents[2] / "configs"
    ids = {}
    for name, size in CONFIGS.items():
        runs = expand(load_config(root / f"{name}.toml"))
        assert len(runs) == size, name
        ids[name] = {r.run_id for r in runs}
        assert {r.params["n"] for r in runs} <= {25, 100, 400, 1024, 1600}
    pieces = [v for k, v in ids.items() if k.startswith("dense_z")]
    assert set().union(*pieces) == ids["dense"] and sum(map(len, pieces)) == len(ids["dense"])
    assert {r.settings["contact"] for r in expand(load_config(root / "dense.toml"))} == {"lagged"}
    assert {r.params["c"] for r in expand(load_config(root / "dense.toml"))} == {0.6, 0.65, 0.7, 0.72, 0.74}
    # the N = 1600, nu = 10 point: two seeds of one protocol, 30 averaged strain units between them
    fs = [expand(load_config(root / f"finite_size_1600_{part}.toml"))[0] for part in "cd"]
    assert [r.params["seed"] for r in fs] == [1, 2] and fs[0].settings == fs[1].settings
    assert {**fs[0].params, "seed": 2} == fs[1].params and fs[0].params["nu"] == 10.0
    assert sum(r.params["strain"] - r.settings["discard"] for r in fs) == 30.0
    # the nu = 10 runs use the cascade, the other frictional ones plain Gauss-Seidel (its default)
    for r in expand(load_config(root / "dense.toml")):
        assert r.settings.get("friction_solver", "plain") == ("cascade" if r.params["nu"] == 10 else "plain")
    # dense_plain_{a,b}: the nu = 10 runs of dense_z1e-3_nu10_s1_{a,b} with plain Gauss-Seidel;
    # dense_relax: those of part a under-relaxed
    for part in "ab":
        plain = expand(load_config(root / f"dense_plain_{part}.toml"))
        cascade = expand(load_config(root / f"dense_z1e-3_nu10_s1_{part}.toml"))
        assert [r.params for r in plain] == [r.params for r in cascade]
        assert [{**r.settings, "friction_solver": "cascade"} for r in plain] == [r.settings for r in cascade]
        assert not ids[f"dense_plain_{part}"] & ids["dense"]
    relaxed = expand(load_config(root / "dense_relax.toml"))
    plain = expand(load_config(root / "dense_plain_a.toml"))
    assert [r.params for r in relaxed] == [r.params for r in plain]
    assert [r.settings for r in relaxed] == [{**r.settings, "friction_relaxation": 0.7} for r in plain]
    # dense_start: the lattice-start runs of dense_z1e-3_nu0_s1 at c = 0.70, 0.74 from the disordered start
    again = expand(load_config(root / "dense_start.toml"))
    twins = {r.params["c"]: r for r in expand(load_config(root / "dense_z1e-3_nu0_s1.toml"))}
    assert [r.params["c"] for r in again] == [0.7, 0.74]
    for r in again:
        assert r.settings == {**twins[r.params["c"]].settings, "start": "disordered"}
        assert r.params == twins[r.params["c"]].params and r.run_id not in ids["dense"]
    # dense_long_{a,b,c,d}: dense_start's settings at c = 0.72 ... 0.78 over 60 strain units, four
    # blocks after 20 (c, d beyond the grid: the same params but c)
    long = [r for part in "abcd" for r in expand(load_config(root / f"dense_long_{part}.toml"))]
    assert [r.params["c"] for r in long] == [0.72, 0.74, 0.76, 0.78]
    for r in long:
        assert r.settings == {**again[0].settings, "discard": 20.0, "block": 10.0}
        assert r.params == {**twins[0.74].params, "c": r.params["c"], "strain": 60.0}


def test_a_setting_missing_at_its_default_is_its_default_in_the_variants(tmp_path):
    """``start`` is not recorded at its default (``lattice``): runs stored without it and runs
    with ``start = "disordered"`` at the same point are the variants start=lattice and
    start=disordered, and a point with lattice runs only joins the lattice series."""
    from monostress.figures.beyond import select_runs
    st = RunStore(tmp_path / "start")
    write_run(st, c=0.7, n=400, blocks={"eta": spread(9.9)})
    write_run(st, c=0.7, n=400, settings={"start": "disordered"}, blocks={"eta": spread(10.5)})
    write_run(st, c=0.74, n=400, blocks={"eta": spread(10.9)})
    runs = select_runs(st)
    assert "setting.start" in runs and runs["setting.start"].notna().all()
    assert sorted(runs["_variant"]) == ["start=disordered", "start=lattice", "start=lattice"]
    r = invoke("figure", "dense", "--store", st.root, "--out", tmp_path / "out")
    assert r.exit_code == 0, r.output
    d = pd.read_csv(tmp_path / "out" / "dense.csv", keep_default_na=False, na_values=[""])
    eta = d[d["quantity"] == "eta"] if "quantity" in d else d
    assert set(eta["variant"]) == {"start=lattice", "start=disordered"}


def test_a_setting_without_effect_on_a_run_is_left_out_of_its_label(tmp_path):
    """friction_relaxation varies between the two nu = 10 runs at c = 0.6, so it is part of the
    variants; it cannot act on the nu = 0 runs (``sd.spec.inert``), whose labels leave it out."""
    from monostress.figures.beyond import select_runs
    st = RunStore(tmp_path / "relax")
    write_run(st, c=0.6, n=400, nu=10.0, blocks={"eta": spread(9.1)})
    write_run(st, c=0.6, n=400, nu=10.0, settings={"friction_relaxation": 0.7}, blocks={"eta": spread(9.2)})
    write_run(st, c=0.6, n=400, blocks={"eta": spread(6.3)})
    runs = select_runs(st).set_index(["param.nu", "setting.friction_relaxation"])["_variant"]
    assert runs.loc[(10.0, 0.7)] == "friction_relaxation=0.7"
    assert runs.loc[(10.0, 1.0)] == "friction_relaxation=1"
    assert runs.loc[(0.0, 1.0)] == ""


# --------------------------------------------------------------------------------------------
# Bond-orientational order from hand-made trajectories


@pytest.fixture(scope="module")
def order_store(tmp_path_factory):
    """Two runs with trajectories: a square lattice of 16 that a second frame displaces at random
    (strain 2), and a shorter run at a larger c; a third run has no trajectory."""
    from monostress.trajectory import open_trajectory, trajectory_path

    st = RunStore(tmp_path_factory.mktemp("beyond") / "order")
    L = 8.4
    lattice = [[2.1 * a + 1.0, 2.1 * b + 1.0] for a in range(4) for b in range(4)]
    shaken = np.array(lattice) + np.random.default_rng(1).uniform(-0.02, 0.02, (16, 2))
    long_run = write_run(st, c=0.7, n=16, strain=2.0, settings={"discard": 0.0, "block": 1.0},
                         blocks={"eta": [2.0, 2.0]})
    with open_trajectory(trajectory_path(st.root, long_run), precision="double") as sink:
        for k, pos in enumerate((lattice, shaken, lattice)):
            sink(frame(50 * k, float(k), pos, L, []))
    short = write_run(st, c=0.72, n=16, strain=1.0, settings={"discard": 0.0, "block": 0.5, "start": "disordered"},
                      blocks={"eta": [2.0, 2.0]})
    with open_trajectory(trajectory_path(st.root, short), precision="double") as sink:
        sink(frame(0, 0.0, lattice, L, []))
    write_run(st, c=0.5, n=16, blocks={"eta": [2.0, 2.0]})
    return st.root, long_run, short


def test_ordering_reads_every_frame_and_draws_the_longest_run(order_store, tmp_path):
    root, long_run, short = order_store
    r = invoke("figure", "ordering", "--store", root, "--out", tmp_path)
    assert r.exit_code == 0, r.output
    d = pd.read_csv(tmp_path / "ordering.csv")
    assert len(d) == 4 and set(d["run_id"]) == {long_run, short}
    lat = d[(d["run_id"] == long_run) & (d["frame"] != 1)]
    np.testing.assert_allclose(lat["psi4_global"], 1.0, atol=1e-12)       # a square lattice: full 4-fold order
    np.testing.assert_allclose(lat["psi6_local"], 0.0, atol=1e-12)       # and no 6-fold
    np.testing.assert_allclose(lat["neighbours"], 4.0)
    np.testing.assert_allclose(lat["psi4_angle_deg"] % 90.0, 0.0, atol=1e-9)
    shaken = d[(d["run_id"] == long_run) & (d["frame"] == 1)].iloc[0]
    assert 0.95 < shaken["psi4_global"] < 1.0
    assert set(d.loc[d["run_id"] == short, "start"]) == {"disordered"}
    assert set(d.loc[d["run_id"] == long_run, "start"]) == {"lattice"}
    notes = pd.read_csv(tmp_path / "ordering_notes.csv").set_index("item")["note"]
    assert notes["snapshot_run"].startswith(long_run) and "frames [0, 1, 2]" in notes["snapshot_run"]
    assert "2 of the 3 selected runs" in notes["runs"]
    for name in ("ordering.png", "ordering.pdf"):
        assert (tmp_path / name).stat().st_size > 0


def test_ordering_without_trajectories_is_one_line_and_exit_2(order_store, tmp_path):
    root, _, _ = order_store
    r = invoke("figure", "ordering", "--store", root, "--out", tmp_path, "--where", "c=0.5")
    assert r.exit_code == 2 and "has a trajectory" in r.output and r.output.strip().count("\n") == 0
    assert not list(tmp_path.glob("ordering*"))


def test_an_unreadable_trajectory_is_left_out_with_one_warning(order_store, tmp_path):
    import shutil

    from monostress.trajectory import trajectory_path
    root, long_run, short = order_store
    copy = tmp_path / "st"
    shutil.copytree(root, copy)
    trajectory_path(copy, long_run).write_text("not a gsd file " * 20)
    r = invoke("figure", "ordering", "--store", copy, "--out", tmp_path / "out")
    assert r.exit_code == 0, r.output
    assert r.stderr.count("warning: left out the trajectory of run " + long_run) == 1
    d = pd.read_csv(tmp_path / "out" / "ordering.csv")
    assert set(d["run_id"]) == {short}
