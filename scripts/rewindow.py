"""eta, N1, N2 of stored sd runs recomputed over another averaging window from their saved series.

    python scripts/rewindow.py results/beyond/store --where n=400 --where nu=10 --where c=0.6 --from 2
    python scripts/rewindow.py results/beyond/store --where n=400 --where zeta=0.001 --from 10 --bin 2

A run's summary averages every step after ``discard`` in blocks of ``block`` strain units (four
blocks in the dense runs: a standard error with three degrees of freedom). This asks two
questions of the saved series (one row every ``save_every`` steps) instead: does the mean depend
on the window (``--from``, ``--to``), and is the error of a few blocks a fair one? Per run and
quantity it prints the window mean, its standard error from batch means of 4, 8 and 16 batches
and from the integrated autocorrelation time (``monostress.stats.autocorrelation_time``: sem =
std sqrt(tau / n)), and the means over consecutive bins of ``--bin`` strain units across the whole
run (the transient and any drift). Runs are chosen as by ``monostress figure``: ``--where
NAME=VALUE`` on a parameter or setting, repeated.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from monostress.errors import InputError
from monostress.figures.common import filter_runs
from monostress.stats import autocorrelation_time
from monostress.study import RunStore

QUANTITIES = ("eta", "n1", "n2")
BATCHES = (4, 8, 16)


def batch_sem(x: np.ndarray, batches: int) -> float:
    """Standard error of the mean of ``x`` from ``batches`` equal consecutive batch means (the
    remainder at the end dropped); nan if a batch would hold fewer than two samples."""
    m = len(x) // batches
    if m < 2:
        return math.nan
    b = x[:m * batches].reshape(batches, m).mean(axis=1)
    return float(b.std(ddof=1) / math.sqrt(batches))


def window_table(series, start: float, stop: float) -> dict:
    """Per quantity: window mean, batch-means and autocorrelation standard errors, tau (samples)."""
    sel = (series["strain"] > start) & (series["strain"] <= stop)
    out = {"samples": int(sel.sum())}
    for q in QUANTITIES:
        x = series.loc[sel, q].to_numpy(float)
        x = x[np.isfinite(x)]
        tau = autocorrelation_time(x)
        out[q] = {"mean": float(x.mean()) if len(x) else math.nan,
                  "batch": {b: batch_sem(x, b) for b in BATCHES},
                  "tau": tau,
                  "sem_tau": float(x.std(ddof=1) * math.sqrt(tau / len(x))) if len(x) > 1 and math.isfinite(tau)
                  else math.nan}
    return out


def bins(series, width: float) -> dict:
    """Means over consecutive bins [k w, (k + 1) w) of strain, per quantity."""
    k = np.floor(series["strain"].to_numpy(float) / width + 1e-9).astype(int)
    g = series.assign(_bin=k).groupby("_bin")
    return {q: g[q].mean().to_numpy(float) for q in QUANTITIES}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store")
    ap.add_argument("--where", action="append", default=[], help="NAME=VALUE (parameter or setting), repeated")
    ap.add_argument("--from", dest="start", type=float, default=None,
                    help="window start in strain units (default: each run's discard)")
    ap.add_argument("--to", dest="stop", type=float, default=math.inf, help="window end (default: the run's end)")
    ap.add_argument("--bin", type=float, default=2.0, help="strain width of the trace bins (default 2)")
    a = ap.parse_args()
    try:
        store = RunStore(a.store)
        runs = filter_runs(store, "sd", where=a.where)
    except InputError as exc:                      # one line, exit 2, as the CLI does
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if runs.empty:
        print("no ok sd run matches")
        return 1
    series = store.read_table("sd", "series", runs["prov.run_id"])
    cols = [c for c in ("param.n", "param.c", "param.zeta", "param.nu", "param.seed") if c in runs]
    for _, run in runs.sort_values(cols).iterrows():
        rid = run["prov.run_id"]
        s = series[series["prov.run_id"] == rid].sort_values("strain")
        start = float(run["setting.discard"]) if a.start is None else a.start
        stop = min(a.stop, float(run["param.strain"]))
        label = ", ".join(f"{c.split('.', 1)[1]} = {run[c]:g}" for c in cols)
        extra = [f"{c.split('.', 1)[1]} = {run[c]}" for c in ("setting.friction_relaxation", "setting.start")
                 if c in run and run[c] == run[c] and run[c] is not None]
        print(f"\n{rid[:8]}  {label}{'; ' + ', '.join(extra) if extra else ''}")
        w = window_table(s, start, stop)
        print(f"  window {start:g}-{stop:g} ({w['samples']} saved samples); stored (discard "
              f"{run['setting.discard']:g}, blocks of {run['setting.block']:g}):")
        print(f"  {'':4s} {'mean':>9s} {'stored':>16s} " + " ".join(f"{f'sem {b}':>8s}" for b in BATCHES)
              + f" {'sem tau':>8s} {'tau':>6s}")
        for q in QUANTITIES:
            r = w[q]
            stored = f"{run[f'result.{q}']:.3f} ± {run[f'result.{q}_err']:.3f}"
            print(f"  {q:4s} {r['mean']:9.3f} {stored:>16s} " + " ".join(f"{r['batch'][b]:8.3f}" for b in BATCHES)
                  + f" {r['sem_tau']:8.3f} {r['tau']:6.1f}")
        trace = bins(s, a.bin)
        for q in QUANTITIES:
            print(f"  {q:4s} per {a.bin:g} strain: " + " ".join(f"{v:6.2f}" for v in trace[q]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
