"""The runs of a store as the table of results/scale/README.md: one row per SD run with its
size, path, stress with block errors, contacts, clusters and cost.

    python scripts/scale_table.py results/scale/store [--csv results/scale/runs.csv]
"""

from __future__ import annotations

import argparse
import sys

COLUMNS = {
    "param.n": "N", "param.c": "c", "param.nu": "nu", "setting.dt": "dt", "setting.contact": "contact",
    "result.iterative": "iterative", "result.eta": "eta", "result.eta_err": "eta_err", "result.n1": "N1",
    "result.n1_err": "N1_err", "result.n2": "N2", "result.n2_err": "N2_err", "result.contacts_mean": "contacts",
    "result.cluster_mean": "<m>", "result.nblocks": "blocks", "result.blocks_short": "blocks_short",
    "result.steps": "steps", "result.substeps": "split", "result.contact_nonconverged": "contact_nonconv",
    "result.solver_iters_mean": "gmres_mean", "result.wall_s": "wall_s", "result.cpu_s": "cpu_s",
    "result.ms_per_step": "ms_per_step",
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("store")
    ap.add_argument("--csv")
    a = ap.parse_args()
    from monostress.study import RunStore
    df = RunStore(a.store).read_runs("sd")
    df = df[[c for c in COLUMNS if c in df.columns]].rename(columns=COLUMNS).sort_values(["c", "N", "iterative"])
    print(df.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    if a.csv:
        df.to_csv(a.csv, index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
