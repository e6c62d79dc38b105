"""Figures of the study beyond the paper's reach (issue 12): finite-size scaling, the dense
regime, cluster statistics and the stress parts, from the ``sd`` runs of a run store (and, for
the cluster statistics, the runs' GSD trajectories); no physics is computed here beyond fits and
the cluster counts of :mod:`monostress.sd.clusters`.

Selection and pooling. The ok ``sd`` runs are selected as for the other figures
(:func:`monostress.study.query.filter_runs`: ``--where``, ``--sweep``, one model version). Runs at
one point (c, zeta, nu, n) that differ in a setting (e.g. ``contact`` exact / paper in
``configs/n1_origin.toml``) are kept apart as *variants* (``variant`` = "contact=paper", empty when
nothing differs); a setting that differs only between points (dt or the block length between cell
sizes) does not split a series. A setting that differs at any one point labels the variants of
every point, so runs of another protocol at one point (the dense runs at N = 400, c = 0.6 beside
the finite-size runs there) would split the series of the others. The finite-size figure
therefore labels the runs of each fidelity preset among themselves and leaves out the series at
one N (:func:`finite_size_runs`; listed in its notes); the other figures take ``--where`` to pick
one protocol (``results/beyond`` draws the dense figure with ``--where n=400 --where
fidelity=paper``). At each point and
variant the block means of all runs (the seeds) are pooled
(:func:`monostress.study.analysis.pool_blocks`): ``value`` their mean, ``std`` their standard
deviation, ``sem = std / sqrt(count)``. Error bars are ± ``sem``, the standard error of the pooled
mean (the figures 4–5 of the paper draw ± std instead); fits are weighted with ``sem``.
``blocks_short`` counts the runs at a point whose blocks are shorter than two autocorrelation times
(``result.blocks_short``, the per-run check of ``monostress.stats``).

Figures (each ``<stem>.png``, ``.pdf`` and ``.csv`` plus the tables named):

- ``finite_size``: eta, N1, N2 against 1/N per (c, zeta, nu). Fit: weighted least squares of
  y = y_inf + s / N, weights w = 1 / sem^2 (the model of leading finite-size corrections of a
  periodic cell in 1/N, i.e. in 1/L^2 at fixed c; the fit tests it through chi^2).
  Normal equations: with X = [1, 1/N], the estimate is (X^T W X)^-1 X^T W y and its covariance
  C = (X^T W X)^-1 (absolute errors: the block errors taken as known); chi^2 = sum w (y - fit)^2
  on dof = points - 2. ``intercept_err`` = sqrt(C_00); ``intercept_err_scaled`` multiplies it by
  sqrt(chi^2/dof) when that exceeds 1 (the Birge ratio: errors inflated to the scatter). Two
  points give an exact line (dof 0, no chi^2). ``rel_change_100`` = y(N=100)/y(N=25) - 1 with its
  propagated error, the paper's check (section 3.2: N = 100 raises eta by under 2 % and N1 by
  up to 7 %). Table ``finite_size_fits.csv``.
- ``dense``: eta (log scale), N1, the coordination number z = 2 M / N (M = force-carrying
  contacts, the blocks' ``contacts``; each contact has two spheres) and the extra half-steps
  per step (``substeps_per_step`` = ``result.substeps / result.steps`` per run, averaged over the
  runs; a step whose halves are halved again adds two or three, so it can exceed 1) against c,
  one series per (zeta, nu, n). Fit per series, weighted nonlinear least squares
  (``scipy.optimize.curve_fit``, sigma = sem, absolute_sigma=True) of
  eta = A (c_J - c)^(-beta) with c_J > max c, best of starts beta = 1, 2, 3; refused (a note in
  the table) with fewer than 4 points. Compared with the square-lattice limit pi/4 and the
  paper's estimate (section 3.2, as printed: jamming when c (1 + zeta/2) = pi/4, i.e.
  ``c_j_paper_estimate`` = pi/4 / (1 + zeta/2)), the geometric one (``c_j_geometric`` =
  pi/4 / (1 + zeta/2)^2: discs of the contact radius a (1 + zeta/2) fill the area fraction
  c (1 + zeta/2)^2; docs/physics.md section 11.1), and ``delta_cj`` = c_J - c_J(smallest zeta)
  at the same nu, n. The time
  step of each point (``setting.dt``) is a CSV column. The fraction of sticking contacts
  (``sticking_fraction``): per block, the blocks' ``sticking`` over their ``contacts`` (runs
  stored before runs counted sticking contacts have no ``sticking`` column and give NaN), pooled
  like the other quantities; a second route, ``sticking_fraction_frames``, counts the contacts
  marked sticking in a run's GSD trajectory frames inside the averaging window, when it has one
  (said in ``dense_notes.csv``). Table ``dense_fits.csv``.
- ``cluster_distribution``: per c, over the saved steps (frames) inside the averaging window
  (after ``discard``, whole blocks only): n_m, the number of clusters of m spheres per sphere
  pooled over frames and runs (sum_m m n_m = 1, <m> = 1 / sum_m n_m = N / N_c, the paper's eq.
  3.3), log-log; <m>(c) from the blocks' ``cluster`` (every run) and as N / N_c of the pooled
  histogram; the largest cluster's fraction and the spanning probability (the fraction of frames
  with a cluster that wraps the cell, :func:`monostress.sd.clusters.spanning`), each a pooled
  block mean ± sem. A run contributes what it stored (block columns ``largest``, ``spanning``,
  table ``cluster_sizes``: docs/sd.md section 5) or, if it stored none (runs made before), what
  its GSD trajectory frames give (:func:`monostress.sd.clusters.frame_statistics`); the
  winding directions (``spans_b1``, ``spans_b2``) come from trajectories only. Marked:
  Bouillot et al. (1982)'s <m> = 2.0 at c = 0.4 and their very large cluster (most of 1000
  spheres) at c >= 0.65, both as quoted in the paper's section 3.2. Table
  ``cluster_distribution_nm.csv``.
- ``stress_parts``: eta, N1, N2 and their three parts (docs/sd.md section 3: force-free
  hydrodynamic stresslets, their response to the contact forces, the contact dipole) against c,
  one column of panels per series (zeta, nu, n, variant). ``sum_check`` on the total rows:
  total - (1 for eta, else 0) - sum of the parts (rounding only: every step satisfies it).

- ``ordering``: the bond-orientational order of every selected run with a GSD trajectory, frame
  by frame (:func:`monostress.sd.structure.local_bond_order`, neighbours closer than 2.5 a):
  the global order |<psi_6>| (runs without friction and with it in two panels) and |<psi_4>|
  against strain, one line per run (colour: c; dashed: the disordered start), and three
  snapshots (first, middle and last frame) of one run, the spheres coloured by the orientation
  and strength of their local six-fold order (:func:`monostress.show.order_colours`). The run
  drawn is the one that reaches the largest strain, then the largest c (``snapshot_run`` in the
  notes). The CSV has every frame's global and local order, the orientation of the global
  order, arg <psi_p> / p in degrees modulo 360 / p (0 for a lattice row along the flow), and the
  neighbour count.

Every figure also writes ``<stem>_notes.csv`` (item, note): what was left out and why.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..atomic import atomic_path
from ..errors import InputError
from ..sd.spec import SETTINGS, inert
from ..stats import block_statistics, mean_error, n_blocks
from ..study.analysis import POINT, pool_blocks, short_value
from ..study.query import filter_runs
from ..study.store import RunStore
from .common import new_figure, nu_label, write_outputs

KIND = "sd"
NAMES = ("finite-size", "dense", "cluster-distribution", "parts", "ordering")
STEMS = {"finite-size": "finite_size", "dense": "dense", "cluster-distribution": "cluster_distribution",
         "parts": "stress_parts", "ordering": "ordering"}
DEFAULT_STORE = "results/beyond/store"
HINTS = {"finite-size": "run the configs/finite_size_*.toml sweeps first (scripts/make_beyond_results.sh)",
         "dense": "run the configs/dense*.toml sweeps first (scripts/make_beyond_results.sh)",
         "cluster-distribution": "run configs/clusters_1024*.toml with trajectories first "
                                 "(scripts/make_beyond_results.sh)",
         "parts": "run `monostress sweep configs/n1_origin.toml` first",
         "ordering": "run configs/dense_long_*.toml or configs/clusters_1024*.toml with trajectories first "
                     "(scripts/make_beyond_results.sh)"}
SQUARE_LATTICE_CJ = math.pi / 4.0      # the paper's section 3.2 (Brady & Bossis 1985)
#: Contact radius over a: spheres touch at surface gap zeta a (docs/physics.md section 11.1).
CONTACT_RADIUS = 0.5
CLOSE_PACKING = math.pi / (2.0 * math.sqrt(3.0))
BOUILLOT_C, BOUILLOT_M = 0.4, 2.0      # Bouillot et al. (1982) via the paper's section 3.2
BOUILLOT_GIANT_C = 0.65                # ... a very large cluster at c >= 0.65 (1000 spheres)
PAPER_N100 = {"eta": 0.02, "n1": 0.07}  # section 3.2: N = 100 raises eta by < 2 %, N1 by up to 7 %
MIN_DENSE_POINTS = 4
QUANTITY_LABELS = {"eta": r"$\eta/\mu$", "n1": r"$N_1/(\mu\dot\gamma)$", "n2": r"$N_2/(\mu\dot\gamma)$"}
PARTS = ("hydro", "contact_hydro", "contact_force")
PART_LABELS = {"total": "total", "hydro": "force-free stresslets (hydro)",
               "contact_hydro": "stresslet response to contacts", "contact_force": "contact-force dipole"}
SERIES = ["zeta", "nu", "n", "variant"]
RUN_INFO = ["dt", "substeps_per_step", "substeps_per_step_std", "blocks_short", "runs"]


# --------------------------------------------------------------------------------------------
# Selection and pooling

def _store(store) -> RunStore:
    return store if isinstance(store, RunStore) else RunStore(store)


def select_runs(store: RunStore, *, where: Sequence[str] = (), sweep: str | None = None,
                model_version: str | None = None, hint: str = "") -> pd.DataFrame:
    """The selected ok sd runs with a ``_variant`` column (module docstring)."""
    runs = filter_runs(store, KIND, where=where, sweep=sweep, model_version=model_version,
                       hint=hint or HINTS["parts"]).reset_index(drop=True)
    # a setting added after runs were stored (Param.in_id_at_default = False) is missing from
    # them, and one not recorded at its default (recorded_at_default) from the runs at it: both
    # ran at its default
    for param in SETTINGS:
        col = f"setting.{param.name}"
        if not param.in_id_at_default and col in runs:
            runs[col] = runs[col].astype(object).where(runs[col].notna(), param.default)
    runs["_variant"] = _variants(runs)
    return runs


def _variants(runs: pd.DataFrame) -> list[str] | str:
    """The variant label of each run: the settings (and strain) that differ between the runs of
    some one point, with this run's values (module docstring)."""
    compared = ["param.strain"] + [c for c in runs.columns if c.startswith("setting.")]
    varying: list[str] = []
    for _, g in runs.groupby([f"param.{k}" for k in POINT], sort=False, dropna=False):
        if len(g) > 1:
            varying += [c for c in compared if c not in varying and g[c].nunique(dropna=False) > 1]
    varying = [c for c in compared if c in varying]
    return [", ".join(f"{c.split('.', 1)[1]}={short_value(r[c])}" for c in varying
                      if c.split(".", 1)[1] not in _inert(r))
            for _, r in runs.iterrows()] if varying else ""


def finite_size_runs(runs: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """The runs of the finite-size figure, and the series it leaves out (module docstring). The
    runs of each fidelity preset (``prov.fidelity``) are labelled among themselves
    (:func:`_variants`, prefixed with ``fidelity=...`` when the selection holds more than one
    preset), so that runs of another protocol at one point no longer split the series of the
    others; then a series (c, zeta, nu, label) with runs at one N only is left out: it shows no
    dependence on N."""
    fid = (runs["prov.fidelity"].astype(object).where(runs["prov.fidelity"].notna(), "")
           if "prov.fidelity" in runs else pd.Series("", index=runs.index, dtype=object))
    presets = sorted(set(fid))
    parts = []
    for f in presets:
        g = runs[fid == f].copy()
        g["_variant"] = _variants(g)
        if len(presets) > 1:
            g["_variant"] = [", ".join(x for x in (f"fidelity={f or '-'}", v) if x) for v in g["_variant"]]
        parts.append(g)
    out = pd.concat(parts) if parts else runs
    keys = ["param.c", "param.zeta", "param.nu", "_variant"]
    sizes = out.groupby(keys, sort=False)["param.n"].transform("nunique") if len(out) else pd.Series(dtype=int)
    alone = out[sizes < 2]
    left = sorted({f"c={r['param.c']:g}, zeta={r['param.zeta']:g}, nu={r['param.nu']:g}, N={int(r['param.n'])}"
                   + (f", {r['_variant']}" if r["_variant"] else "") for _, r in alone.iterrows()})
    return out[sizes >= 2], left


def _inert(run: pd.Series) -> set[str]:
    """The settings that cannot affect this stored run (:func:`.sd.spec.inert`; e.g.
    friction_relaxation without friction): left out of its label."""
    params = {k.split(".", 1)[1]: v for k, v in run.items() if k.startswith("param.")}
    settings = {p.name: run.get(f"setting.{p.name}", p.default) for p in SETTINGS}
    settings = {k: (SETTINGS[k].default if isinstance(v, float) and math.isnan(v) else v) for k, v in settings.items()}
    try:
        return {name for name, _ in inert(params, settings)}
    except (KeyError, TypeError, ValueError):      # a run stored without some parameter: label it in full
        return set()


def _run_info(g: pd.DataFrame) -> dict:
    steps = g["result.steps"].astype(float) if "result.steps" in g else pd.Series(np.nan, index=g.index)
    sub = g["result.substeps"].astype(float) if "result.substeps" in g else pd.Series(np.nan, index=g.index)
    frac = mean_error((sub / steps).to_numpy(float))
    short = g["result.blocks_short"].astype(float) if "result.blocks_short" in g else pd.Series(0.0, index=g.index)
    dts = sorted(set(g["setting.dt"].astype(float))) if "setting.dt" in g else [math.nan]
    return {"dt": dts[0] if len(dts) == 1 else math.nan, "substeps_per_step": frac.mean,
            "substeps_per_step_std": frac.std, "blocks_short": int((short.fillna(0.0) > 0).sum()), "runs": len(g)}


def _sticking_fraction(blocks: pd.DataFrame) -> pd.Series:
    if "sticking" not in blocks or "contacts" not in blocks:
        return pd.Series(np.nan, index=blocks.index)
    contacts = blocks["contacts"].astype(float)
    return (blocks["sticking"].astype(float) / contacts).where(contacts > 0.0)


#: Block quantities computed from the stored block columns before pooling.
DERIVED = {"sticking_fraction": _sticking_fraction}


def pooled(store: RunStore, runs: pd.DataFrame, quantities: Sequence[str]) -> pd.DataFrame:
    """Pooled block means per point, variant and quantity (:func:`pool_blocks` columns, plus
    ``variant`` and :data:`RUN_INFO`)."""
    blocks = store.read_table(KIND, "blocks", runs["prov.run_id"])
    for name, derive in DERIVED.items():
        if name in quantities:
            blocks[name] = derive(blocks)
    out = []
    for variant, g in runs.groupby("_variant", sort=True):
        p = pool_blocks(g, blocks, quantities)
        p["variant"] = variant
        info = {tuple(float(v) for v in key): _run_info(h)
                for key, h in g.groupby([f"param.{k}" for k in POINT], sort=False)}
        for col in RUN_INFO:
            p[col] = [info[(c, z, nu, float(n))][col] for c, z, nu, n in zip(p["c"], p["zeta"], p["nu"], p["n"])]
        out.append(p)
    return pd.concat(out, ignore_index=True)


def _write_table(df: pd.DataFrame, out_dir, name: str) -> Path:
    path = Path(out_dir) / name
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.17g")
    return path


def _notes(items: dict) -> pd.DataFrame:
    return pd.DataFrame({"item": list(items), "note": list(items.values())})


def _series_label(zeta, nu, n, variant, *, with_n=True) -> str:
    s = rf"$\zeta={zeta:g}$, {nu_label(nu)}"
    if with_n:
        s += f", N={n}"
    return s + (f", {variant}" if variant else "")


# --------------------------------------------------------------------------------------------
# Fits

def linear_fit(x, y, err) -> dict:
    """Weighted least squares of y = a + b x with weights 1/err^2 (module docstring): intercept,
    slope, their errors and covariance, chi2, dof, chi2_dof, intercept_err_scaled; ``note``
    says why there is no fit (fewer than 2 points with a finite positive error)."""
    x, y, err = (np.asarray(v, dtype=float) for v in (x, y, err))
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(err) & (err > 0)
    nan = math.nan
    out = {"points": int(ok.sum()), "intercept": nan, "intercept_err": nan, "slope": nan, "slope_err": nan,
           "cov": nan, "chi2": nan, "dof": max(int(ok.sum()) - 2, 0), "chi2_dof": nan,
           "intercept_err_scaled": nan, "note": ""}
    if ok.sum() < 2 or len(set(x[ok])) < 2:
        out["note"] = f"no fit: {int(ok.sum())} point(s) with a finite error (need 2 at distinct N)"
        return out
    x, y, w = x[ok], y[ok], 1.0 / err[ok] ** 2
    X = np.stack([np.ones_like(x), x], axis=1)
    cov = np.linalg.inv(X.T @ (w[:, None] * X))
    beta = cov @ (X.T @ (w * y))
    chi2 = float(np.sum(w * (y - X @ beta) ** 2))
    dof = len(x) - 2
    out.update(intercept=float(beta[0]), slope=float(beta[1]), intercept_err=math.sqrt(cov[0, 0]),
               slope_err=math.sqrt(cov[1, 1]), cov=float(cov[0, 1]), chi2=chi2 if dof else nan)
    out["chi2_dof"] = chi2 / dof if dof else nan
    scale = math.sqrt(out["chi2_dof"]) if dof and out["chi2_dof"] > 1.0 else 1.0
    out["intercept_err_scaled"] = out["intercept_err"] * scale
    if not dof:
        out["note"] = "two points: an exact line, no chi2"
    return out


def _power(c, A, cj, beta):
    return A * (cj - c) ** (-beta)


def power_law_fit(c, y, err, min_points: int = MIN_DENSE_POINTS) -> dict:
    """Weighted nonlinear least squares of y = A (c_J - c)^(-beta) (module docstring): A, c_J,
    beta with errors (absolute sigma), their correlation corr_cj_beta, chi2, dof, chi2_dof;
    ``note`` says why there is no fit."""
    from scipy.optimize import curve_fit

    c, y, err = (np.asarray(v, dtype=float) for v in (c, y, err))
    ok = np.isfinite(c) & np.isfinite(y) & np.isfinite(err) & (err > 0) & (y > 0)
    nan = math.nan
    out = {"points": int(ok.sum()), "A": nan, "A_err": nan, "c_j": nan, "c_j_err": nan, "beta": nan,
           "beta_err": nan, "corr_cj_beta": nan, "chi2": nan, "dof": max(int(ok.sum()) - 3, 0), "chi2_dof": nan,
           "note": ""}
    if ok.sum() < min_points:
        out["note"] = f"no fit: {int(ok.sum())} point(s) with a finite error, at least {min_points} needed"
        return out
    c, y, err = c[ok], y[ok], err[ok]
    cmax = float(c.max())
    lo, hi = [0.0, cmax + 1e-6, 0.0], [np.inf, CLOSE_PACKING, 20.0]
    best = None
    for beta0 in (1.0, 2.0, 3.0):
        cj0 = min(cmax + 0.05, 0.5 * (cmax + CLOSE_PACKING))
        A0 = float(np.median(y * (cj0 - c) ** beta0))
        try:
            p, cov = curve_fit(_power, c, y, p0=[A0, cj0, beta0], sigma=err, absolute_sigma=True,
                               bounds=(lo, hi), maxfev=20000)
        except (RuntimeError, ValueError):
            continue
        chi2 = float(np.sum(((y - _power(c, *p)) / err) ** 2))
        if best is None or chi2 < best[2]:
            best = (p, cov, chi2)
    if best is None:
        out["note"] = "no fit: curve_fit did not converge from any start"
        return out
    p, cov, chi2 = best
    sd = np.sqrt(np.diag(cov))
    dof = len(c) - 3
    out.update(A=float(p[0]), A_err=float(sd[0]), c_j=float(p[1]), c_j_err=float(sd[1]), beta=float(p[2]),
               beta_err=float(sd[2]), corr_cj_beta=float(cov[1, 2] / (sd[1] * sd[2])) if sd[1] * sd[2] > 0 else nan,
               chi2=chi2, chi2_dof=chi2 / dof if dof else nan)
    if not np.all(np.isfinite(sd)):
        out["note"] = "fit degenerate: parameter errors undetermined"
    elif p[1] >= CLOSE_PACKING - 1e-9 or p[2] >= hi[2] - 1e-9:
        out["note"] = "fit at a bound (c_J at close packing or beta at 20): not a divergence in range"
    return out


# --------------------------------------------------------------------------------------------
# Finite size

FS_POINT_COLUMNS = ["quantity", "c", "zeta", "nu", "n", "inv_n", "variant", "value", "std", "sem", "count", "seeds",
                    "seed_list", "strain", "dt", "blocks_short", "model_version", "run_ids"]
FS_FIT_COLUMNS = ["quantity", "c", "zeta", "nu", "variant", "n_values", "points", "intercept", "intercept_err",
                  "intercept_err_scaled", "slope", "slope_err", "cov", "chi2", "dof", "chi2_dof",
                  "rel_change_100", "rel_change_100_err", "paper_bound_100", "note"]


def finite_size_data(pool: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    p = pool[pool["quantity"].isin(("eta", "n1", "n2")) & (pool["count"] > 0)].copy()
    p["inv_n"] = 1.0 / p["n"].astype(float)
    points = p.sort_values(["quantity", "zeta", "nu", "variant", "c", "n"], kind="stable")[FS_POINT_COLUMNS]
    rows = []
    for (q, c, zeta, nu, variant), g in points.groupby(["quantity", "c", "zeta", "nu", "variant"], sort=False):
        fit = linear_fit(g["inv_n"], g["value"], g["sem"])
        row = {"quantity": q, "c": c, "zeta": zeta, "nu": nu, "variant": variant,
               "n_values": ";".join(str(int(n)) for n in sorted(g["n"])), **fit}
        at = {int(n): r for n, r in zip(g["n"], g.to_dict("records"))}
        row["rel_change_100"] = row["rel_change_100_err"] = math.nan
        if 25 in at and 100 in at and at[25]["value"] != 0:
            a, b = at[25], at[100]
            ratio = b["value"] / a["value"]
            row["rel_change_100"] = ratio - 1.0
            row["rel_change_100_err"] = abs(ratio) * math.hypot(b["sem"] / b["value"] if b["value"] else math.nan,
                                                                a["sem"] / a["value"])
        row["paper_bound_100"] = PAPER_N100.get(q, math.nan)
        rows.append(row)
    return points.reset_index(drop=True), pd.DataFrame(rows, columns=FS_FIT_COLUMNS)


def draw_finite_size(points: pd.DataFrame, fits: pd.DataFrame):
    from matplotlib import colormaps

    fig = new_figure(14.0, 4.8)
    axes = fig.subplots(1, 3)
    keys = sorted({(c, z, nu, v) for c, z, nu, v in zip(points["c"], points["zeta"], points["nu"],
                                                         points["variant"])})
    cmap = colormaps["viridis"]
    colours = {k: cmap(0.85 * i / max(1, len(keys) - 1)) for i, k in enumerate(keys)}
    xmax = float(points["inv_n"].max()) * 1.1 if len(points) else 0.05
    for ax, q in zip(axes, ("eta", "n1", "n2")):
        d = points[points["quantity"] == q]
        for k in keys:
            c, z, nu, v = k
            g = d[(d["c"] == c) & (d["zeta"] == z) & (d["nu"] == nu) & (d["variant"] == v)]
            if not len(g):
                continue
            col = colours[k]
            ax.errorbar(g["inv_n"], g["value"], yerr=np.nan_to_num(g["sem"].to_numpy(float)), fmt="o", color=col,
                        capsize=2.5, markersize=5, label=rf"$c={c:g}$, " + _series_label(z, nu, 0, v, with_n=False))
            f = fits[(fits["quantity"] == q) & (fits["c"] == c) & (fits["zeta"] == z) & (fits["nu"] == nu)
                     & (fits["variant"] == v)]
            if len(f) and math.isfinite(f["intercept"].iloc[0]):
                f = f.iloc[0]
                xx = np.linspace(0.0, xmax, 50)
                ax.plot(xx, f["intercept"] + f["slope"] * xx, "-", color=col, linewidth=1.0)
                ax.errorbar([0.0], [f["intercept"]], yerr=[np.nan_to_num(f["intercept_err_scaled"])], fmt="*",
                            color=col, markersize=10, capsize=3)
        ax.set_xlim(-0.02 * xmax, xmax)
        ax.set_xlabel(r"$1/N$ (star: extrapolation $N\to\infty$)")
        ax.set_ylabel(QUANTITY_LABELS[q])
        ax.grid(True, alpha=0.3)
    axes[0].set_title("viscosity", fontsize="small")
    axes[1].set_title("first normal stress difference", fontsize="small")
    axes[2].set_title("second normal stress difference", fontsize="small")
    handles, labels = axes[0].get_legend_handles_labels()
    versions = ", ".join(sorted(points["model_version"].unique())) if len(points) else "-"
    fig.legend(handles, labels, fontsize="small", frameon=False, loc="outside right upper",
               title=f"model {versions}\nerror bars: ± sem of the pooled\nblock means; lines: weighted\n"
                     f"least squares in 1/N", title_fontsize="x-small")
    fig.suptitle("Finite-size scaling of the sheared monolayer", fontsize="medium")
    return fig


def make_finite_size(store, out_dir, *, where=(), sweep=None, model_version=None) -> list[Path]:
    st = _store(store)
    runs, left = finite_size_runs(select_runs(st, where=where, sweep=sweep, model_version=model_version,
                                              hint=HINTS["finite-size"]))
    if not len(runs):
        raise InputError(f"no selected sd runs at two or more N of one (c, zeta, nu) and protocol "
                         f"({HINTS['finite-size']})")
    points, fits = finite_size_data(pooled(st, runs, ("eta", "n1", "n2")))
    if not len(points):
        raise InputError(f"no selected sd runs with finite eta, N1, N2 block means ({HINTS['finite-size']})")
    paths = write_outputs(draw_finite_size(points, fits), points, out_dir, "finite_size")
    paths.append(_write_table(fits, out_dir, "finite_size_fits.csv"))
    notes = {"error bars": "± sem = std / sqrt(count) of the block means pooled over seeds",
             "fit": "weighted least squares y = y_inf + s/N, w = 1/sem^2; intercept_err from (X^T W X)^-1, "
                    "intercept_err_scaled times sqrt(chi2/dof) when > 1",
             "paper check": "rel_change_100 = y(100)/y(25) - 1; the paper (section 3.2) quotes < 2 % for eta and "
                            "up to 7 % for N1 (paper_bound_100)",
             "protocols": "the runs of each fidelity preset are labelled among themselves; series at one N only "
                          "are left out",
             "left out (one N)": "; ".join(left) if left else "none"}
    paths.append(_write_table(_notes(notes), out_dir, "finite_size_notes.csv"))
    return paths


# --------------------------------------------------------------------------------------------
# Dense regime

DENSE_POINT_COLUMNS = ["c", "zeta", "nu", "n", "variant", "eta", "eta_sem", "n1", "n1_sem", "n2", "n2_sem",
                       "contacts", "contacts_sem", "contacts_per_sphere", "coordination", "coordination_sem",
                       "sticking_fraction", "sticking_fraction_sem", "sticking_fraction_frames",
                       "sticking_frames", "dt", "substeps_per_step", "substeps_per_step_std",
                       "blocks_short", "runs", "seed_list", "strain", "model_version", "run_ids"]
DENSE_FIT_COLUMNS = ["zeta", "nu", "n", "variant", "c_values", "points", "A", "A_err", "c_j", "c_j_err", "beta",
                     "beta_err", "corr_cj_beta", "chi2", "dof", "chi2_dof", "c_j_minus_square_lattice",
                     "c_j_paper_estimate", "c_j_geometric", "delta_cj", "delta_cj_err", "note"]


def _all_frames(store: RunStore, run_id: str):
    """Every frame of a run's GSD trajectory, or None if it has none; an unreadable file is left
    out with one warning (``store.warn``), as the store's readers leave out a bad run."""
    from ..trajectory import read_trajectory, trajectory_path

    path = trajectory_path(store.root, run_id, KIND)
    if not path.is_file():
        return None
    try:
        return list(read_trajectory(path))
    except InputError as exc:
        store.warn(f"left out the trajectory of run {run_id}: {' '.join(str(exc).split())}")
        return None


def _trajectory_frames(store: RunStore, run: pd.Series):
    """The frames of a run's GSD trajectory inside its averaging window (after discard, whole
    blocks), or None if the run has no (readable) trajectory."""
    frames = _all_frames(store, run["prov.run_id"])
    if frames is None:
        return None
    discard, block = float(run["setting.discard"]), float(run["setting.block"])
    end = discard + n_blocks(float(run["param.strain"]), discard, block) * block
    return [f for f in frames if discard - 1e-9 <= f.strain < end - 1e-9]


def sticking_fractions(store: RunStore, runs: pd.DataFrame) -> dict:
    """run id -> (sticking contacts / contacts over the window's frames, frames) for runs with a
    trajectory."""
    out = {}
    for _, r in runs.iterrows():
        frames = _trajectory_frames(store, r)
        if frames is None:
            continue
        contacts = sum(len(f.sticking) for f in frames)
        stick = sum(int(np.sum(f.sticking)) for f in frames)
        out[r["prov.run_id"]] = (stick / contacts if contacts else math.nan, len(frames))
    return out


def dense_data(pool: pd.DataFrame, sticking: dict | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    sticking = sticking or {}
    rows = []
    keys = ["c", "zeta", "nu", "n", "variant"]
    for key, g in pool.groupby(keys, sort=True):
        q = g.set_index("quantity")
        row = dict(zip(keys, key))
        for name in ("eta", "n1", "n2", "contacts", "sticking_fraction"):
            row[name] = float(q.loc[name, "value"]) if name in q.index else math.nan
            row[f"{name}_sem"] = float(q.loc[name, "sem"]) if name in q.index else math.nan
        n = float(row["n"])
        row["contacts_per_sphere"] = row["contacts"] / n
        row["coordination"], row["coordination_sem"] = 2.0 * row["contacts"] / n, 2.0 * row["contacts_sem"] / n
        first = q.iloc[0]
        ids = str(first["run_ids"]).split(";")
        got = [sticking[i] for i in ids if i in sticking]
        row["sticking_fraction_frames"] = float(np.nanmean([s for s, _ in got])) if got else math.nan
        row["sticking_frames"] = int(sum(f for _, f in got))
        for col in ("dt", "substeps_per_step", "substeps_per_step_std", "blocks_short", "runs", "seed_list", "strain",
                    "model_version", "run_ids"):
            row[col] = first[col]
        rows.append(row)
    points = pd.DataFrame(rows, columns=DENSE_POINT_COLUMNS)
    points = points[np.isfinite(points["eta"].to_numpy(float))].reset_index(drop=True)
    fits = []
    for (zeta, nu, n, variant), g in points.groupby(["zeta", "nu", "n", "variant"], sort=True):
        g = g.sort_values("c")
        fit = power_law_fit(g["c"], g["eta"], g["eta_sem"])
        fits.append({"zeta": zeta, "nu": nu, "n": n, "variant": variant,
                     "c_values": ";".join(f"{c:g}" for c in g["c"]), **fit,
                     "c_j_minus_square_lattice": fit["c_j"] - SQUARE_LATTICE_CJ,
                     "c_j_paper_estimate": SQUARE_LATTICE_CJ / (1.0 + CONTACT_RADIUS * zeta),
                     "c_j_geometric": SQUARE_LATTICE_CJ / (1.0 + CONTACT_RADIUS * zeta) ** 2})
    fits = pd.DataFrame(fits, columns=[c for c in DENSE_FIT_COLUMNS if c not in ("delta_cj", "delta_cj_err")])
    fits["delta_cj"] = fits["delta_cj_err"] = math.nan
    for (nu, n, variant), g in fits.groupby(["nu", "n", "variant"], sort=False):
        ref = g.sort_values("zeta").iloc[0]
        for i in g.index:
            fits.loc[i, "delta_cj"] = fits.loc[i, "c_j"] - ref["c_j"]
            same = fits.loc[i, "zeta"] == ref["zeta"] and math.isfinite(fits.loc[i, "c_j"])
            fits.loc[i, "delta_cj_err"] = 0.0 if same else math.hypot(fits.loc[i, "c_j_err"], ref["c_j_err"])
    return points, fits[DENSE_FIT_COLUMNS]


def draw_dense(points: pd.DataFrame, fits: pd.DataFrame):
    from matplotlib import colormaps

    fig = new_figure(16.0, 8.0)
    axes = fig.subplots(2, 3).ravel()
    keys = sorted({(z, nu, n, v) for z, nu, n, v in zip(points["zeta"], points["nu"], points["n"],
                                                         points["variant"])})
    cmap = colormaps["tab10"]
    styles = {k: (cmap(i % 10), "os^vDP<>"[i % 8]) for i, k in enumerate(keys)}
    panels = (("eta", "eta_sem", r"viscosity $\eta/\mu$"), ("n1", "n1_sem", QUANTITY_LABELS["n1"]),
              ("n2", "n2_sem", QUANTITY_LABELS["n2"]),
              ("coordination", "coordination_sem", r"coordination number $z = 2M/N$"),
              ("sticking_fraction", "sticking_fraction_sem", r"sticking contacts ($|t| < \nu\lambda$) / contacts"),
              ("substeps_per_step", "substeps_per_step_std", "extra half-steps per step (substeps / steps)"))
    for ax, (col, err, label) in zip(axes, panels):
        for k in keys:
            z, nu, n, v = k
            g = points[(points["zeta"] == z) & (points["nu"] == nu) & (points["n"] == n) & (points["variant"] == v)]
            g = g.sort_values("c")
            colour, marker = styles[k]
            ax.errorbar(g["c"], g[col], yerr=np.nan_to_num(g[err].to_numpy(float)), fmt=marker, color=colour,
                        capsize=2.5, markersize=5, linestyle="none" if col == "eta" else "-", linewidth=0.8,
                        label=_series_label(z, nu, n, v))
            if col == "eta":
                f = fits[(fits["zeta"] == z) & (fits["nu"] == nu) & (fits["n"] == n) & (fits["variant"] == v)]
                if len(f) and math.isfinite(f["c_j"].iloc[0]):
                    f = f.iloc[0]
                    cc = np.linspace(float(g["c"].min()) - 0.01, min(float(g["c"].max()) + 0.5 * (f["c_j"] - float(
                        g["c"].max())), f["c_j"] - 1e-3), 100)
                    ax.plot(cc, _power(cc, f["A"], f["c_j"], f["beta"]), "-", color=colour, linewidth=1.0)
                    ax.axvline(f["c_j"], color=colour, linestyle=":", linewidth=0.8)
        ax.set_xlabel(r"area fraction $c$")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].set_yscale("log")
    axes[0].axvline(SQUARE_LATTICE_CJ, color="black", linestyle="--", linewidth=0.9)
    axes[0].annotate(r"$\pi/4$", (SQUARE_LATTICE_CJ, 0.95), xycoords=("data", "axes fraction"), fontsize="small")
    axes[0].set_title(r"fits $\eta = A(c_J - c)^{-\beta}$ (dotted: $c_J$)", fontsize="small")
    handles, labels = axes[0].get_legend_handles_labels()
    versions = ", ".join(sorted(points["model_version"].unique())) if len(points) else "-"
    fig.legend(handles, labels, fontsize="small", frameon=False, loc="outside right upper",
               title=f"model {versions}\nerror bars: ± sem (extra half-steps:\n± std over runs)",
               title_fontsize="x-small")
    fig.suptitle("The dense regime towards jamming", fontsize="medium")
    return fig


def make_dense(store, out_dir, *, where=(), sweep=None, model_version=None) -> list[Path]:
    st = _store(store)
    runs = select_runs(st, where=where, sweep=sweep, model_version=model_version, hint=HINTS["dense"])
    stick = sticking_fractions(st, runs)
    points, fits = dense_data(pooled(st, runs, ("eta", "n1", "n2", "contacts", "sticking_fraction")), stick)
    if not len(points):
        raise InputError(f"no selected sd runs with a finite eta ({HINTS['dense']})")
    paths = write_outputs(draw_dense(points, fits), points, out_dir, "dense")
    paths.append(_write_table(fits, out_dir, "dense_fits.csv"))
    notes = {
        "fit": f"eta = A (c_J - c)^-beta, scipy curve_fit with sigma = sem, absolute_sigma=True, c_J in "
               f"(max c, pi/(2 sqrt 3)); no fit below {MIN_DENSE_POINTS} points (the note column says so)",
        "c_j_paper_estimate": "pi/4 / (1 + zeta/2): the paper's section 3.2 as printed, jamming at c (1 + zeta/2) = "
                              "pi/4 (the extracted text's '12' is 1/2)",
        "c_j_geometric": "pi/4 / (1 + zeta/2)^2: discs of the contact radius a (1 + zeta/2) at the square-grid "
                         "limit; twice the paper's shift (docs/physics.md section 11.1)",
        "contacts": "the stored contacts (blocks, result.contacts_mean) count force-carrying contacts M, i.e. "
                    "pairs; contacts_per_sphere = M/N, coordination = 2M/N (plotted)",
        "substeps_per_step": "result.substeps / result.steps per run (extra half steps per step), mean and std "
                             "over the runs at a point; dt is setting.dt",
        "sticking_fraction": "per block: the blocks' sticking / contacts (force-carrying contacts with |t| < nu "
                             "lam), pooled over blocks and runs; NaN for runs stored before sticking was counted",
        "sticking_fraction_frames": ("the same from GSD trajectory frames (bond type 'sticking') inside the "
                                     f"averaging window, for runs that have one: {len(stick)} of {len(runs)} runs "
                                     "here" + ("" if stick else "; empty")),
    }
    paths.append(_write_table(_notes(notes), out_dir, "dense_notes.csv"))
    return paths


# --------------------------------------------------------------------------------------------
# Cluster statistics

CL_POINT_COLUMNS = ["c", "zeta", "nu", "n", "variant", "mean_size", "mean_size_sem", "mean_size_frames",
                    "largest_fraction", "largest_fraction_sem", "spanning_probability", "spanning_probability_sem",
                    "spans_b1_probability", "spans_b2_probability", "frames", "source", "runs_stored",
                    "runs_with_trajectory", "runs",
                    "seed_list", "strain", "model_version", "run_ids"]
NM_COLUMNS = ["c", "zeta", "nu", "n", "variant", "m", "n_m", "clusters", "frames", "spheres"]
FRAME_VALUES = ("largest_fraction", "spans", "spans_b1", "spans_b2")


def run_cluster_frames(store: RunStore, run: pd.Series):
    """(block table of FRAME_VALUES, [labels per frame]) of a run's trajectory window, or None."""
    from ..sd.clusters import frame_statistics

    frames = _trajectory_frames(store, run)
    if frames is None:
        return None
    stats = [frame_statistics(f.pos, f.box, f.tilt) for f in frames]
    strain = np.array([f.strain for f in frames], dtype=float)
    values = {k: np.array([s[k] for s in stats], dtype=float) for k in FRAME_VALUES}
    blocks = block_statistics(strain, values, float(run["setting.discard"]), float(run["setting.block"]),
                              float(run["param.strain"]))
    return blocks, [s["labels"] for s in stats]


def _stored_sizes(store: RunStore, runs: pd.DataFrame) -> pd.DataFrame:
    """The runs' cluster_sizes tables (empty with its columns if no run has one)."""
    cols = ["prov.run_id", "m", "clusters", "frames", "spheres"]
    try:
        t = store.read_table(KIND, "cluster_sizes", runs["prov.run_id"])
    except InputError:
        return pd.DataFrame(columns=cols)
    return t[cols] if len(t) else pd.DataFrame(columns=cols)


def cluster_data(store: RunStore, runs: pd.DataFrame, pool: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Points and n_m rows. Each run's values come from what it stored (blocks ``largest``,
    ``spanning``; table ``cluster_sizes``) if it has them, else from its trajectory frames;
    ``source`` says which, per point (``stored``, ``trajectory``, ``mixed`` or empty)."""
    from ..sd.clusters import size_distribution

    per_run = {r["prov.run_id"]: run_cluster_frames(store, r) for _, r in runs.iterrows()}
    hist = _stored_sizes(store, runs)
    stored_ids = set(hist["prov.run_id"])
    blk = store.read_table(KIND, "blocks", sorted(stored_ids)) if stored_ids else pd.DataFrame()
    pool = pool.set_index(["quantity", "c", "zeta", "nu", "n", "variant"]).sort_index()
    rows, nm_rows = [], []
    keys = ["c", "zeta", "nu", "n", "variant"]
    for idx, p in pool.loc["cluster"].iterrows():
        point = dict(zip(keys, idx))
        ids = str(p["run_ids"]).split(";")
        row = {**point, "mean_size": p["value"], "mean_size_sem": p["sem"], "runs": int(p["runs"]),
               "seed_list": p["seed_list"], "strain": p["strain"], "model_version": p["model_version"],
               "run_ids": p["run_ids"]}
        traj = [per_run[i] for i in ids if i not in stored_ids and per_run.get(i) is not None]
        row["runs_stored"] = sum(i in stored_ids for i in ids)
        row["runs_with_trajectory"] = sum(per_run.get(i) is not None for i in ids)
        row["source"] = ("mixed" if row["runs_stored"] and traj else "stored" if row["runs_stored"]
                         else "trajectory" if traj else "")
        # largest cluster and spanning: the stored block means, else the frames' (never both for one run)
        tblocks = pd.concat([b for b, _ in traj], ignore_index=True) if traj else pd.DataFrame(columns=FRAME_VALUES)
        for q, col, name in (("largest", "largest_fraction", "largest_fraction"),
                             ("spanning", "spans", "spanning_probability")):
            vals = list(blk.loc[blk["prov.run_id"].isin(ids), q]) if row["runs_stored"] else []
            vals += list(tblocks[col]) if len(tblocks) else []
            m = mean_error(vals)
            row[name], row[f"{name}_sem"] = m.mean, m.sem
        every_traj = [per_run[i][0] for i in ids if per_run.get(i) is not None]
        for col in ("spans_b1", "spans_b2"):      # only trajectories know the directions
            row[f"{col}_probability"] = mean_error(pd.concat(every_traj)[col] if every_traj else ()).mean
        # n_m: the stored histograms plus the trajectory frames' counts
        counts: dict[int, int] = {}
        frames = spheres = 0
        h = hist[hist["prov.run_id"].isin(ids)]
        for rid, g in h.groupby("prov.run_id"):
            for mi, ci in zip(g["m"], g["clusters"]):
                counts[int(mi)] = counts.get(int(mi), 0) + int(ci)
            frames += int(g["frames"].iloc[0])
            spheres += int(g["spheres"].iloc[0])
        labels = [lab for _, labs in traj for lab in labs]
        if labels:
            m, _, cnt = size_distribution(labels)
            for mi, ci in zip(m, cnt):
                counts[int(mi)] = counts.get(int(mi), 0) + int(ci)
            frames += len(labels)
            spheres += int(sum(len(x) for x in labels))
        row["frames"] = frames
        row["mean_size_frames"] = spheres / sum(counts.values()) if counts else math.nan
        for mi in sorted(counts):
            if counts[mi]:
                nm_rows.append({**point, "m": mi, "n_m": counts[mi] / spheres, "clusters": counts[mi],
                                "frames": frames, "spheres": spheres})
        rows.append(row)
    points = pd.DataFrame(rows, columns=CL_POINT_COLUMNS).sort_values(["zeta", "nu", "n", "variant", "c"])
    return points.reset_index(drop=True), pd.DataFrame(nm_rows, columns=NM_COLUMNS)


def draw_clusters(points: pd.DataFrame, nm: pd.DataFrame):
    from matplotlib import colormaps
    from matplotlib.lines import Line2D

    fig = new_figure(13.0, 8.0)
    ax_nm, ax_m, ax_big, ax_span = fig.subplots(2, 2).ravel()
    cs = sorted(set(points["c"]))
    cmap = colormaps["plasma"]
    colours = {c: cmap(0.85 * i / max(1, len(cs) - 1)) for i, c in enumerate(cs)}
    series = sorted({(z, nu, n, v) for z, nu, n, v in zip(points["zeta"], points["nu"], points["n"],
                                                           points["variant"])})
    markers = "osD^v<>ph*"
    marker = {k: markers[i % len(markers)] for i, k in enumerate(series)}
    seen = set()
    for k, g in nm.groupby(["c", "zeta", "nu", "n", "variant"], sort=True):
        # colour: c; marker: the series (its label is in the figure's legend)
        lab = rf"$c={k[0]:g}$" if k[0] not in seen else None
        seen.add(k[0])
        ax_nm.loglog(g["m"], g["n_m"], marker[k[1:]] + "-", color=colours[k[0]], markersize=3.5, linewidth=0.9,
                     label=lab)
    if not len(nm):
        ax_nm.text(0.5, 0.5, "no cluster sizes in the selection", transform=ax_nm.transAxes, ha="center",
                   va="center", color="0.4")
    ax_nm.set_xlabel("cluster size $m$")
    ax_nm.set_ylabel(r"$n_m$ (clusters of size $m$ per sphere)")
    ax_nm.set_title(r"size distribution (gap $< 0.1a$), frames pooled", fontsize="small")
    if len(nm):
        ax_nm.legend(fontsize="x-small", frameon=False)
    for i, k in enumerate(series):
        g = points[(points["zeta"] == k[0]) & (points["nu"] == k[1]) & (points["n"] == k[2])
                   & (points["variant"] == k[3])]
        lab = _series_label(*k)
        ax_m.errorbar(g["c"], g["mean_size"], yerr=np.nan_to_num(g["mean_size_sem"].to_numpy(float)), fmt="o-",
                      capsize=2.5, markersize=5, linewidth=0.9, label=lab + " (stored series)")
        if np.isfinite(g["mean_size_frames"].to_numpy(float)).any():
            ax_m.plot(g["c"], g["mean_size_frames"], "x", color="0.3",
                      label=r"$N/N_c$ of the pooled size histogram" if i == 0 else None)
        ax_big.errorbar(g["c"], g["largest_fraction"], yerr=np.nan_to_num(g["largest_fraction_sem"].to_numpy(float)),
                        fmt="o-", capsize=2.5, markersize=5, linewidth=0.9, label=lab)
        ax_span.errorbar(g["c"], g["spanning_probability"],
                         yerr=np.nan_to_num(g["spanning_probability_sem"].to_numpy(float)), fmt="o-", capsize=2.5,
                         markersize=5, linewidth=0.9, label=lab)
    ax_m.plot([BOUILLOT_C], [BOUILLOT_M], "*", color="black", markersize=13,
              label=r"Bouillot et al. 1982: $\langle m\rangle = 2.0$ at $c = 0.4$")
    ax_m.set_ylabel(r"mean cluster size $\langle m\rangle = N/N_c$")
    for ax in (ax_big, ax_span):
        ax.axvspan(BOUILLOT_GIANT_C, max(max(cs, default=0.7) + 0.02, 0.76), color="0.85", zorder=0,
                   label=r"Bouillot et al. 1982: very large cluster at $c \geq 0.65$" if ax is ax_big else None)
        ax.set_ylim(-0.03, 1.03)
    ax_big.set_ylabel("largest cluster / N")
    ax_span.set_ylabel("spanning probability (frames with a wrapping cluster)")
    for ax in (ax_m, ax_big, ax_span):
        ax.set_xlabel(r"area fraction $c$")
        ax.grid(True, alpha=0.3)
    ax_nm.grid(True, which="major", alpha=0.3)
    versions = ", ".join(sorted(points["model_version"].unique())) if len(points) else "-"
    # one legend for the series (and the marks) beside the panels: per-panel legends of many
    # series would cover the data
    handles, labels = ax_m.get_legend_handles_labels()
    for h, lab in zip(*ax_big.get_legend_handles_labels()):              # + Bouillot's giant-cluster band
        if lab.startswith("Bouillot"):
            handles, labels = handles + [h], labels + [lab]
    if len(series) > 1:
        handles += [Line2D([], [], marker=marker[k], color="0.3", linestyle="-", markersize=3.5) for k in series]
        labels += [f"$n_m$: {_series_label(*k)}" for k in series]
    fig.legend(handles, labels, fontsize="x-small", frameon=False, loc="outside right upper",
               title=f"model {versions}\nerror bars: ± sem of pooled block means", title_fontsize="x-small")
    fig.suptitle("Cluster statistics", fontsize="medium")
    return fig


def make_cluster_distribution(store, out_dir, *, where=(), sweep=None, model_version=None) -> list[Path]:
    st = _store(store)
    runs = select_runs(st, where=where, sweep=sweep, model_version=model_version,
                       hint=HINTS["cluster-distribution"])
    points, nm = cluster_data(st, runs, pooled(st, runs, ("cluster",)))
    if not len(points):
        raise InputError(f"no selected sd runs ({HINTS['cluster-distribution']})")
    paths = write_outputs(draw_clusters(points, nm), points, out_dir, "cluster_distribution")
    paths.append(_write_table(nm, out_dir, "cluster_distribution_nm.csv"))
    without = int(((points["runs_stored"] + points["runs_with_trajectory"]) == 0).sum())
    notes = {"n_m": "clusters of size m per sphere: total count over the window's frames / total spheres; "
                    "sum m n_m = 1, <m> = 1/sum n_m (eq. 3.3)",
             "source": "per run, what it stored (blocks largest and spanning: the saved steps; table "
                       "cluster_sizes) if it has it, else its trajectory frames; source = stored, trajectory or "
                       "mixed per point",
             "window": "frames with discard <= strain < the end of the last whole block",
             "spanning": "a cluster wraps when a cycle of joined pairs has a nonzero lattice displacement "
                         "(monostress.sd.clusters); spanning_probability = block mean of the frames' indicator",
             "spans_b1, spans_b2": "the winding directions: from trajectory frames only",
             "empty": f"{without} of {len(points)} points have neither stored cluster statistics nor a "
                      f"trajectory (their n_m, largest cluster and spanning are empty)"}
    paths.append(_write_table(_notes(notes), out_dir, "cluster_distribution_notes.csv"))
    return paths


# --------------------------------------------------------------------------------------------
# Stress parts

PART_POINT_COLUMNS = ["quantity", "part", "c", "zeta", "nu", "n", "variant", "value", "std", "sem", "count", "seeds",
                      "sum_check", "dt", "blocks_short", "strain", "model_version", "run_ids"]


def parts_data(pool: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for _, r in pool[pool["count"] > 0].iterrows():
        q, _, part = r["quantity"].partition("_")
        rows.append({**r.to_dict(), "quantity": q, "part": part or "total"})
    df = pd.DataFrame(rows)
    if not len(df):
        return pd.DataFrame(columns=PART_POINT_COLUMNS)
    df["sum_check"] = math.nan
    for _, g in df.groupby(["quantity", "c", "zeta", "nu", "n", "variant"], sort=False):
        tot = g[g["part"] == "total"]
        parts = g[g["part"].isin(PARTS)]
        if len(tot) == 1 and len(parts) == len(PARTS):
            offset = 1.0 if tot["quantity"].iloc[0] == "eta" else 0.0
            df.loc[tot.index, "sum_check"] = float(tot["value"].iloc[0]) - offset - float(parts["value"].sum())
    order = {"total": 0, **{p: i + 1 for i, p in enumerate(PARTS)}}
    df["_o"] = df["part"].map(order)
    df["_q"] = df["quantity"].map({"eta": 0, "n1": 1, "n2": 2})
    df = df.sort_values(["_q", "zeta", "nu", "n", "variant", "_o", "c"], kind="stable")
    return df[PART_POINT_COLUMNS].reset_index(drop=True)


def draw_parts(points: pd.DataFrame):
    series = sorted({(z, nu, n, v) for z, nu, n, v in zip(points["zeta"], points["nu"], points["n"],
                                                           points["variant"])})
    fig = new_figure(3.4 * len(series) + 3.0, 9.0)
    axes = np.asarray(fig.subplots(3, len(series), sharex=True, squeeze=False))
    colours = {"total": "black", "hydro": "tab:blue", "contact_hydro": "tab:orange", "contact_force": "tab:green"}
    for col, k in enumerate(series):
        for row, q in enumerate(("eta", "n1", "n2")):
            ax = axes[row, col]
            d = points[(points["quantity"] == q) & (points["zeta"] == k[0]) & (points["nu"] == k[1])
                       & (points["n"] == k[2]) & (points["variant"] == k[3])]
            for part in ("total", *PARTS):
                g = d[d["part"] == part].sort_values("c")
                if not len(g):
                    continue
                y = g["value"].to_numpy(float) - (1.0 if q == "eta" and part == "total" else 0.0)
                ax.errorbar(g["c"], y, yerr=np.nan_to_num(g["sem"].to_numpy(float)), fmt="o-",
                            color=colours[part], markersize=4, capsize=2, linewidth=1.0,
                            label=(r"total ($\eta - 1$ for $\eta$)" if part == "total" else PART_LABELS[part]))
            ax.axhline(0.0, color="0.5", linewidth=0.6)
            ax.grid(True, alpha=0.3)
            if col == 0:
                ax.set_ylabel(QUANTITY_LABELS[q] + (" − 1" if q == "eta" else ""))
            if row == 0:
                ax.set_title(textwrap.fill(_series_label(*k), 40), fontsize="x-small")
            if row == 2:
                ax.set_xlabel(r"area fraction $c$")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    versions = ", ".join(sorted(points["model_version"].unique())) if len(points) else "-"
    fig.legend(handles, labels, fontsize="small", frameon=False, loc="outside right upper",
               title=f"model {versions}\nerror bars: ± sem of the\npooled block means", title_fontsize="x-small")
    fig.suptitle("Where the stress comes from (docs/sd.md section 3)", fontsize="medium")
    return fig


def make_parts(store, out_dir, *, where=(), sweep=None, model_version=None) -> list[Path]:
    st = _store(store)
    runs = select_runs(st, where=where, sweep=sweep, model_version=model_version, hint=HINTS["parts"])
    quantities = [f"{q}{p}" for q in ("eta", "n1", "n2") for p in ("", *(f"_{x}" for x in PARTS))]
    points = parts_data(pooled(st, runs, quantities))
    if not len(points[points["part"] != "total"]):
        raise InputError("the selected sd runs have no stress parts (runs stored before the stress split; "
                         f"{HINTS['parts']})")
    paths = write_outputs(draw_parts(points), points, out_dir, "stress_parts")
    notes = {"parts": "hydro: force-free stresslets (far field and lubrication); contact_hydro: the stresslets' "
                      "response to the contact forces; contact_force: the contact dipole (docs/sd.md section 3)",
             "sum_check": "total - (1 for eta) - sum of the three parts of the pooled means"}
    paths.append(_write_table(_notes(notes), out_dir, "stress_parts_notes.csv"))
    return paths


# --------------------------------------------------------------------------------------------
# Bond-orientational order

ORDER_COLUMNS = ["run_id", "c", "zeta", "nu", "n", "start", "frame", "step", "strain", "eta", "psi6_global",
                 "psi6_local", "psi6_angle_deg", "psi4_global", "psi4_local", "psi4_angle_deg", "neighbours"]


def ordering_data(store: RunStore, runs: pd.DataFrame) -> tuple[pd.DataFrame, dict]:
    """One row per frame of every run with a trajectory (:data:`ORDER_COLUMNS`), and the frames of
    the snapshot run (module docstring) by run id."""
    from ..sd.structure import local_bond_order

    rows, frames_of = [], {}
    for _, r in runs.iterrows():
        frames = _all_frames(store, r["prov.run_id"])
        if frames is None:
            continue
        start = r.get("setting.start")
        start = "lattice" if not isinstance(start, str) else start
        frames_of[r["prov.run_id"]] = frames
        for k, f in enumerate(frames):
            row = {"run_id": r["prov.run_id"], "c": float(r["param.c"]), "zeta": float(r["param.zeta"]),
                   "nu": float(r["param.nu"]), "n": int(r["param.n"]), "start": start, "frame": k,
                   "step": int(f.step), "strain": float(f.strain), "eta": float(f.eta)}
            for p in (6, 4):
                psi, nb = local_bond_order(f.pos, f.box, f.tilt, p)
                row[f"psi{p}_global"] = float(abs(psi.mean()))
                row[f"psi{p}_local"] = float(np.abs(psi).mean())
                row[f"psi{p}_angle_deg"] = float(np.degrees(np.angle(psi.mean())) / p % (360.0 / p))
            row["neighbours"] = float(nb.mean())
            rows.append(row)
    return pd.DataFrame(rows, columns=ORDER_COLUMNS), frames_of


def snapshot_run(data: pd.DataFrame) -> str:
    """The run id the snapshots show: the largest final strain, then the largest c, then the
    smallest run id."""
    last = data.groupby("run_id").agg(strain=("strain", "max"), c=("c", "first")).reset_index()
    last = last.sort_values(["strain", "c", "run_id"], ascending=[False, False, True])
    return str(last["run_id"].iloc[0])


def draw_ordering(data: pd.DataFrame, snapshots: list, run_id: str):
    """The figure of :func:`make_ordering`; ``snapshots``: the frames of run ``run_id`` drawn."""
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    from ..show import ORDER_CMAP, draw

    fig = new_figure(15.0, 9.5)
    top, bottom = fig.subfigures(2, 1, height_ratios=[1.0, 1.15])
    ax_free, ax_fric, ax4 = top.subplots(1, 3, sharey=True)
    cs = sorted(set(data["c"]))
    cmap = colormaps["viridis"]
    colour = {c: cmap(0.9 * i / max(1, len(cs) - 1)) for i, c in enumerate(cs)}
    # six-fold order without and with friction apart; every run in the four-fold panel. Colour: c;
    # dashed: the disordered start; a label per run while a panel has few, else one per c
    panels = {ax_free: data[data["nu"] == 0.0], ax_fric: data[data["nu"] != 0.0]}
    for ax, sub in panels.items():
        few = sub["run_id"].nunique() <= 10
        labelled = set()
        for rid, g in sub.groupby("run_id", sort=False):
            g = g.sort_values("strain")
            r = g.iloc[0]
            if few:
                lab = rf"$c={r['c']:g}$, $N={r['n']}$, $\zeta={r['zeta']:g}$, $\nu={r['nu']:g}$, {r['start']} start"
            else:
                lab = rf"$c={r['c']:g}$" if r["c"] not in labelled else None
                labelled.add(r["c"])
            style = "--" if r["start"] == "disordered" else "-"
            ax.plot(g["strain"], g["psi6_global"], style, color=colour[r["c"]], linewidth=1.0, marker=".",
                    markersize=2.5, label=lab)
        if len(sub):
            ax.legend(fontsize="xx-small", frameon=False, ncol=1, loc="upper right")
        else:
            ax.text(0.5, 0.5, "no runs", transform=ax.transAxes, ha="center", va="center", color="0.4")
    for rid, g in data.groupby("run_id", sort=False):
        g = g.sort_values("strain")
        r = g.iloc[0]
        ax4.plot(g["strain"], g["psi4_global"], "--" if r["start"] == "disordered" else "-", color=colour[r["c"]],
                 linewidth=1.0, marker=".", markersize=2.5)
    for ax, p in ((ax_free, 6), (ax_fric, 6), (ax4, 4)):
        ax.set_xlabel(r"strain $\gamma$")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(True, alpha=0.3)
    ax_free.set_ylabel(r"global order $|\langle\psi_p\rangle|$")
    ax_free.set_title(r"six-fold (hexatic) order $\psi_6$, $\nu = 0$", fontsize="small")
    ax_fric.set_title(r"six-fold order $\psi_6$, with friction", fontsize="small")
    ax4.set_title(r"four-fold (square-lattice) order $\psi_4$, every run", fontsize="small")
    axes = bottom.subplots(1, max(1, len(snapshots)))
    axes = np.atleast_1d(axes)
    for ax, f in zip(axes, snapshots):
        draw(f, ax, images=False, title=False, legend=False, colour="psi6", contacts=False)
        sel = data[(data["run_id"] == run_id) & (data["step"] == f.step)]
        g6 = float(sel["psi6_global"].iloc[0]) if len(sel) else float("nan")
        ax.set_title(rf"$\gamma = {f.strain:.1f}$: $|\langle\psi_6\rangle| = {g6:.2f}$, $\eta/\mu = {f.eta:.3g}$",
                     fontsize="small")
        ax.set_xlabel("")
        ax.set_ylabel("")
    cb = bottom.colorbar(ScalarMappable(Normalize(0.0, 60.0), colormaps[ORDER_CMAP]), ax=list(axes), shrink=0.7,
                         ticks=[0, 15, 30, 45, 60])
    cb.set_label("orientation of the local six-fold order (degrees; pale: none)", fontsize="small")
    if len(snapshots):
        f0 = snapshots[0]
        c = len(f0.pos) * math.pi / float(f0.box) ** 2
        bottom.suptitle(f"run {run_id[:8]}: N = {len(f0.pos)}, c = {c:.3g}, spheres coloured by local "
                        f"ψ6 (first, middle and last frame)", fontsize="small")
    versions = ", ".join(sorted(set(data["model_version"]))) if "model_version" in data else "-"
    fig.suptitle(f"Bond-orientational order of the sheared monolayer (model {versions})", fontsize="medium")
    return fig


def make_ordering(store, out_dir, *, where=(), sweep=None, model_version=None) -> list[Path]:
    st = _store(store)
    runs = select_runs(st, where=where, sweep=sweep, model_version=model_version, hint=HINTS["ordering"])
    data, frames_of = ordering_data(st, runs)
    if not len(data):
        raise InputError(f"none of the {len(runs)} selected sd runs has a trajectory ({HINTS['ordering']})")
    versions = runs.set_index("prov.run_id")["prov.model_version"]
    data["model_version"] = versions.reindex(data["run_id"]).to_numpy()
    rid = snapshot_run(data)
    frames = frames_of[rid]
    picks = sorted({0, len(frames) // 2, len(frames) - 1})
    paths = write_outputs(draw_ordering(data, [frames[k] for k in picks], rid), data, out_dir, "ordering")
    notes = {"psi_p": "psi_p(j) = mean over neighbours k (centre distance < 2.5 a) of exp(i p theta_jk); global = "
                      "|mean_j psi_p(j)|, local = mean_j |psi_p(j)| (monostress.sd.structure)",
             "snapshot_run": f"{rid}: the run reaching the largest strain, then the largest c; frames {picks}",
             "runs": f"{data['run_id'].nunique()} of the {len(runs)} selected runs have a trajectory"}
    paths.append(_write_table(_notes(notes), out_dir, "ordering_notes.csv"))
    return paths


# --------------------------------------------------------------------------------------------

def make_figure(name: str, store: str | Path | RunStore, out_dir: str | Path, *, where: Sequence[str] = (),
                sweep: str | None = None, model_version: str | None = None) -> list[Path]:
    """Figure ``name`` (one of :data:`NAMES`) from the sd runs of ``store``; returns the paths written."""
    make = {"finite-size": make_finite_size, "dense": make_dense, "cluster-distribution": make_cluster_distribution,
            "parts": make_parts, "ordering": make_ordering}
    if name not in make:
        raise InputError(f"figure {name!r}: allowed {', '.join(NAMES)}")
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    return make[name](store, out_dir, where=where, sweep=sweep, model_version=model_version)
