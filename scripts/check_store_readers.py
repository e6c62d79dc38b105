"""Check that pandas, Polars and DuckDB read a run store directly, without monostress:

    python scripts/check_store_readers.py STORE

For every kind of the store, the three one-liners of docs/study.md ("Reading the store without
monostress") on ``STORE/<kind>/summary`` must give exactly the runs ``RunStore(STORE).read_runs``
gives (one row per run, the same run ids and the same columns; DuckDB's average of a result column
equal to pandas'), and every extra table (``STORE/<kind>/<table>``) as many rows as
``RunStore.read_table``. One line per kind and table; exit 0 if everything agrees, 1 if not
(each disagreement named), 2 if the store or a reader is missing. CI runs it on its smoke store.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path


def check(root: Path) -> list[str]:
    import duckdb
    import pandas as pd
    import polars as pl

    from monostress.study import RunStore

    store = RunStore(root)
    store.require_current()
    bad: list[str] = []
    kinds = store.kinds()
    if not kinds:
        bad.append(f"{root}: no kinds with runs")
    for kind in kinds:
        ours = store.read_runs(kind)
        d = root / kind / "summary"
        glob = str(d / "*.parquet")
        by_pandas = pd.read_parquet(d)
        by_polars = pl.scan_parquet(glob).collect()
        n_duck = duckdb.sql(f"select count(*) from '{glob}'").fetchall()[0][0]
        want = sorted(ours["prov.run_id"])
        for name, ids, cols in (("pandas", sorted(by_pandas["prov.run_id"]), list(by_pandas.columns)),
                                ("polars", sorted(by_polars["prov.run_id"].to_list()), by_polars.columns)):
            if ids != want:
                bad.append(f"{kind}: {name} reads {len(ids)} rows, read_runs {len(want)} runs")
            if cols != list(ours.columns):
                bad.append(f"{kind}: {name} reads columns {set(cols) ^ set(ours.columns)} differently")
        if n_duck != len(want):
            bad.append(f"{kind}: duckdb counts {n_duck} rows, read_runs {len(want)} runs")
        results = [c for c in ours.columns if c.startswith("result.")]
        col = "result.eta" if "result.eta" in results else (results[0] if results else None)
        if col is not None:
            avg = duckdb.sql(f"select avg(\"{col}\") from '{glob}'").fetchall()[0][0]
            mean = ours[col].mean()
            if not ((avg is None and math.isnan(mean)) or (avg is not None and math.isclose(avg, mean,
                                                                                             rel_tol=1e-12))):
                bad.append(f"{kind}: duckdb avg({col}) = {avg}, read_runs {mean}")
        print(f"{kind}: {len(want)} runs, one row each in pandas, polars and duckdb"
              + (f" (avg {col} = {mean:.6g})" if col else ""))
        for table in store.tables(kind):
            td = root / kind / table
            if not any(td.glob("*.parquet")):
                continue
            rows = len(store.read_table(kind, table, status=None))
            counts = {"pandas": len(pd.read_parquet(td)),
                      "polars": pl.scan_parquet(str(td / "*.parquet")).collect().height,
                      "duckdb": duckdb.sql(f"select count(*) from '{td}/*.parquet'").fetchall()[0][0]}
            for name, n in counts.items():
                if n != rows:
                    bad.append(f"{kind}/{table}: {name} reads {n} rows, read_table {rows}")
            print(f"{kind}/{table}: {rows} rows in pandas, polars and duckdb")
    return bad


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python scripts/check_store_readers.py STORE", file=sys.stderr)
        return 2
    root = Path(argv[0])
    if not root.is_dir():
        print(f"Error: no run store at {root}", file=sys.stderr)
        return 2
    try:
        import duckdb  # noqa: F401
        import polars  # noqa: F401
    except ImportError as exc:
        print(f"Error: {exc.name} is not installed (pip install -e '.[test]')", file=sys.stderr)
        return 2
    from monostress.errors import InputError
    try:
        bad = check(root)
    except InputError as exc:
        print(f"Error: {exc}", file=sys.stderr)
        return 2
    for line in bad:
        print(f"MISMATCH {line}")
    if bad:
        return 1
    print(f"{root}: pandas, polars and duckdb agree with the store")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
