"""Dump what the v1 code reads from the migration fixture (run with the v1 checkout; see README.md)."""
import json
import math
import sys

import pandas as pd

from monostress.study import RunStore


def val(v):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return None
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, pd.Timestamp):
        return v.isoformat()
    if hasattr(v, "item"):
        return val(v.item())
    return v


def records(df):
    return [{c: val(r[c]) for c in df.columns} for _, r in df.iterrows()]



def main(store, out_path):
    from tests.study import plugin_kinds  # noqa: F401  (the toy kinds of the fixture)
    st = RunStore(store)
    out = {"runs": {}, "tables": {}}
    for kind in st.kinds():
        out["runs"][kind] = records(st.read_runs(kind))
    for kind, table in (("sd", "blocks"), ("sd", "series"), ("toy_series", "series")):
        out["tables"][f"{kind}/{table}"] = records(st.read_table(kind, table))
    json.dump(out, open(out_path, "w"), indent=0, sort_keys=True)
    print({k: len(v) for k, v in out["runs"].items()}, {k: len(v) for k, v in out["tables"].items()})


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
