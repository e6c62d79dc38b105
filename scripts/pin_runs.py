"""Pin a handful of runs bit for bit: tests/data/pinned/expected.json (tests/test_pinned.py).

Runs the sweeps ``tests/data/pinned/*.toml`` into a fresh store through ``monostress sweep``
(in-process, one BLAS thread), then records each run's id, parameters, settings, every summary
number except the timings, and every row of its extra tables, with floats as ``float.hex()``;
then figure 2 and figure 4 (of the fast sweep) of that store (their CSVs, floats the same way). Regenerate only when a
change is *meant* to alter numbers (and bump the kind's model version with it):

    python scripts/pin_runs.py
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "tests" / "data" / "pinned"
CONFIGS = ("sd.toml", "sd_fast.toml", "dilute.toml")
#: summary results that measure the machine, not the physics
TIMINGS = ("wall_s", "cpu_s", "ms_per_step")


def _hex(v):
    if isinstance(v, float):
        return "nan" if math.isnan(v) else v.hex()
    if hasattr(v, "item"):
        return _hex(v.item())
    return v


def compute(workdir: Path) -> dict:
    """Run the pinned sweeps and figures under ``workdir``; the document expected.json holds."""
    import pandas as pd
    from click.testing import CliRunner

    from monostress.cli.main import cli

    store = workdir / "store"
    runner = CliRunner()
    for name in CONFIGS:
        r = runner.invoke(cli, ["sweep", str(HERE / name), "--store", str(store), "-j", "1", "--no-progress"],
                          catch_exceptions=False)
        if r.exit_code != 0:
            raise RuntimeError(f"sweep {name} failed ({r.exit_code}): {r.output}")
    runs = {}
    for kind in ("sd", "dilute"):
        df = _summaries(store, kind)
        for _, row in df.iterrows():
            rid = row["prov.run_id"]
            entry = {"kind": kind,
                     "params": {k[6:]: _hex(row[k]) for k in df.columns if k.startswith("param.")},
                     "settings": {k[8:]: _hex(row[k]) for k in df.columns if k.startswith("setting.")},
                     "results": {k[7:]: _hex(row[k]) for k in df.columns
                                 if k.startswith("result.") and k[7:] not in TIMINGS and pd.notna(row[k])},
                     "tables": {}}
            for table in (("series", "blocks", "cluster_sizes") if kind == "sd" else ()):
                t = _table(store, kind, rid, table)
                if t is not None:
                    entry["tables"][table] = [[_hex(v) for v in r] for r in t.itertuples(index=False)]
            runs[rid] = entry
    figures = {}
    for number, name, extra in (("2", "fig2", []), ("4", "fig4", ["--sweep", "pinned_sd_fast"])):
        out = workdir / "figures"
        r = runner.invoke(cli, ["figure", number, "--store", str(store), "--out", str(out), *extra],
                          catch_exceptions=False)
        if r.exit_code != 0:
            raise RuntimeError(f"figure {number} failed ({r.exit_code}): {r.output}")
        csv = pd.read_csv(out / f"{name}.csv")
        figures[name] = {"columns": list(csv.columns),
                         "rows": [[_hex(v) for v in r] for r in csv.itertuples(index=False)]}
    return {"runs": runs, "figures": figures}


def _summaries(store: Path, kind: str):
    from monostress.study import RunStore
    df = RunStore(store).read_runs(kind)
    assert (df["status"] == "ok").all(), df[["prov.run_id", "error"]]
    return df.sort_values("prov.run_id").reset_index(drop=True)


def _table(store: Path, kind: str, run_id: str, table: str):
    from monostress.study import RunStore
    t = RunStore(store).read_table(kind, table, [run_id])
    if t is None or t.empty:
        return None
    return t.drop(columns=[c for c in t.columns if c.startswith("prov.")])


def main() -> int:
    from threadpoolctl import threadpool_limits
    with threadpool_limits(1), tempfile.TemporaryDirectory() as tmp:
        doc = compute(Path(tmp))
    (HERE / "expected.json").write_text(json.dumps(doc, indent=0, sort_keys=True) + "\n")
    print(f"pinned {len(doc['runs'])} runs and {len(doc['figures'])} figures in {HERE / 'expected.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
