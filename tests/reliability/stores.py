"""Synthetic run stores for the reliability tests: real entries written by ``RunStore.write_run``
(the store's own code), with made-up numbers, so that figures and ``db`` can be exercised in
milliseconds, and ways of damaging one file as a hostile user (or a failing disk) would."""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from monostress.study import RunRecord, RunStore, expand, get_kind, parse_config

T0 = datetime(2025, 3, 4, 5, 6, 7, tzinfo=UTC)
PROV = {"code_version": "0.1.0", "git_commit": "abc", "packages": json.dumps({"numpy": "2"}), "wall_time_s": 0.5,
        "host": "h", "sweep": "synthetic", "fidelity": "paper"}

SD_POINT = {"c": [0.4], "zeta": [1e-2], "nu": [0.0], "n": [4], "strain": [0.3]}
SD_SETTINGS = {"discard": 0.0, "block": 0.1}
N_BLOCKS = 3


def _specs(kind: str, axes: dict, settings: dict | None = None):
    cfg = parse_config({"kind": kind, "name": f"synthetic_{kind}", "axes": axes, "settings": settings or {}},
                       source="synthetic")
    return cfg, expand(cfg)


def _declared(schema: pa.Schema, rows: int, values: dict) -> pa.Table:
    """A table of the kind's declared ``schema``: ``values`` where given, zeros elsewhere (so that
    columns the kind declares later do not break the fixture)."""
    return pa.table({f.name: pa.array(values[f.name] if f.name in values else np.zeros(rows), f.type)
                     for f in schema}, schema=schema)


def sd_store(root: Path, seeds=(1, 2)) -> tuple[RunStore, list]:
    """Synthetic ok ``sd`` runs at one point (c = 0.4, zeta = 1e-2, nu = 0, n = 4), one per seed,
    each with a 3-block ``blocks`` table and a ``series`` table."""
    store = RunStore(root)
    kind = get_kind("sd")
    _, specs = _specs("sd", {**SD_POINT, "seed": list(seeds)}, SD_SETTINGS)
    for i, spec in enumerate(specs):
        rng = np.random.default_rng(spec.params["seed"])
        eta = 2.0 + 0.1 * rng.random(N_BLOCKS)
        blocks = _declared(kind.tables["blocks"], N_BLOCKS, {
            "block": np.arange(N_BLOCKS, dtype=np.int64), "strain_start": 0.1 * np.arange(N_BLOCKS),
            "strain_end": 0.1 * np.arange(1, N_BLOCKS + 1), "eta": eta, "n1": -0.1 * eta, "n2": 0.05 * eta,
            "contacts": np.full(N_BLOCKS, 1.5), "cluster": 1.9 + 0.01 * rng.random(N_BLOCKS)})
        series = _declared(kind.tables["series"], 3, {
            "step": np.arange(3, dtype=np.int64), "strain": [0.0, 0.1, 0.2], "eta": eta, "n1": -eta, "n2": eta,
            "contacts": np.ones(3, dtype=np.int64), "min_gap": [0.01] * 3, "cluster": [2.0] * 3})
        store.write_run(RunRecord("sd", spec.run_id, "ok", spec.params, spec.settings,
                                  {"eta": float(eta.mean()), "n1": float(-0.1 * eta.mean())},
                                  {**PROV, "model_version": spec.model_version,
                                   "timestamp_utc": T0 + timedelta(seconds=i)},
                                  tables={"blocks": blocks, "series": series}), kind)
    return store, specs


def dilute_store(root: Path, zetas=(1e-3, 1e-2, 1e-1), nus=(0.0, float("inf"))) -> tuple[RunStore, list]:
    """Synthetic ok ``dilute`` runs (k, n1 per (zeta, nu)) for figures 2 and 3."""
    store = RunStore(root)
    kind = get_kind("dilute")
    _, specs = _specs("dilute", {"zeta": list(zetas), "nu": list(nus)})
    for i, spec in enumerate(specs):
        z = spec.params["zeta"]
        store.write_run(RunRecord("dilute", spec.run_id, "ok", spec.params, spec.settings,
                                  {"k": 5.0 - 0.1 * np.log10(z), "n1": -0.5 - z},
                                  {**PROV, "model_version": spec.model_version,
                                   "timestamp_utc": T0 + timedelta(seconds=i)}), kind)
    return store, specs


def run_file(store: RunStore, kind: str, run_id: str, table: str = "summary") -> Path:
    """The file of one stored run's ``table`` (``<store>/<kind>/<table>/<run_id>.parquet``)."""
    hits = [e for e in store.entries(kind) if e.run_id == run_id]
    assert len(hits) == 1, hits
    return hits[0].table_path(table) if table != "summary" else hits[0].path


CORRUPTIONS = ("truncated", "random", "empty", "wrong_type")


def corrupt(path: Path, how: str, column: str | None = None) -> None:
    """Damage one Parquet file: ``truncated`` (cut to half), ``random`` (as many random bytes),
    ``empty`` (0 bytes), ``wrong_type`` (a valid Parquet file whose ``column`` holds text)."""
    size = path.stat().st_size
    if how == "truncated":
        with open(path, "r+b") as f:
            f.truncate(size // 2)
    elif how == "random":
        path.write_bytes(os.urandom(size))
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "wrong_type":
        t = pq.read_table(path)
        i = t.schema.get_field_index(column)
        t = t.set_column(i, pa.field(column, pa.string()), pa.array(["not a number"] * t.num_rows, pa.string()))
        pq.write_table(t, path)
    else:
        raise ValueError(how)


#: Sweep configs the reliability tests share: a toy grid, the same grid of the kind with a
#: series table, and a short SD run.
TOY_SERIES = """
kind = "toy_series"
name = "series_grid"
[axes]
zeta = [1e-3, 1e-2, 1e-1]
nu = [0.0, inf]
"""
TOY = """
kind = "toy"
name = "toy_grid"
[axes]
zeta = [1e-3, 1e-2, 1e-1]
nu = [0.0, inf]
"""

SD = """
kind = "sd"
name = "ck"
[axes]
c = 0.3
zeta = 1e-2
nu = 0.5
n = 4
strain = 0.4
seed = 3
[settings]
discard = 0.0
block = 0.2
"""
