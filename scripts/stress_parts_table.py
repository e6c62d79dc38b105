"""The stress of every SD run of a store split into its sources (docs/sd.md section 3), one row per
run: eta and N1 with their block errors and their hydrodynamic, contact-stresslet and contact-dipole
parts, the net contact part (contact stresslets + dipole) with the standard error of its block
means, the mean number of force-carrying contacts and the stepping CPU time.

    python scripts/stress_parts_table.py results/beyond/store --csv results/beyond/n1_origin.csv
    python scripts/stress_parts_table.py results/beyond/store --where n=25 --where c=0.6

``--where`` selects runs as ``monostress db --where`` does (NAME=VALUE, !=, <, <=, >, >=).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import pandas as pd

from monostress.study import RunStore
from monostress.study.query import apply_where

KEYS = ["param.c", "param.nu", "param.n", "param.zeta", "param.seed", "setting.contact", "setting.dt",
        "setting.lub_cutoff"]
PARTS = ("", "_err", "_hydro", "_contact_hydro", "_contact_force")
QUANTITIES = ("eta", "n1", "n2")
EXTRA = ["result.contacts_mean", "result.cpu_s", "result.substeps", "result.blocks_short", "prov.run_id"]


def table(store, where=()):
    runs = RunStore(store).read_runs("sd", status="ok")
    runs = apply_where(runs, where) if where else runs
    cols = KEYS + [f"result.{q}{p}" for q in QUANTITIES for p in PARTS] + EXTRA
    out = runs[[c for c in cols if c in runs.columns]].sort_values(KEYS).reset_index(drop=True)
    out.columns = [c.split(".", 1)[1] for c in out.columns]
    return out.join(contact_net(RunStore(store), out["run_id"]), on="run_id")


def contact_net(store, run_ids):
    """Per run, the net contact part of each quantity, contact stresslets + direct dipole (the two
    cancel for a rigid cluster), as the mean and standard error of its block means (columns
    ``{q}_contact_net`` and ``{q}_contact_net_err``; NaN error with one block)."""
    blocks = store.read_table("sd", "blocks", run_ids=run_ids)
    rows = {}
    for rid, b in blocks.groupby("prov.run_id"):
        row = {}
        for q in QUANTITIES:
            if f"{q}_contact_hydro" not in b:
                continue
            net = (b[f"{q}_contact_hydro"] + b[f"{q}_contact_force"]).to_numpy(float)
            row[f"{q}_contact_net"] = float(net.mean())
            row[f"{q}_contact_net_err"] = float(net.std(ddof=1) / np.sqrt(len(net))) if len(net) > 1 else np.nan
        rows[rid] = row
    return pd.DataFrame.from_dict(rows, orient="index")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store")
    ap.add_argument("--csv", help="also write the table here")
    ap.add_argument("--where", action="append", default=[], help="NAME=VALUE filter (repeatable)")
    args = ap.parse_args(argv)
    t = table(args.store, args.where)
    print(t.drop(columns=["run_id"]).to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    if args.csv:
        t.to_csv(args.csv, index=False, float_format="%.10g")
    return 0


if __name__ == "__main__":
    sys.exit(main())
