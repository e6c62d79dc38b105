"""`monostress dilute`: formats, columns, flags, and input errors (exit 2, one line)."""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys

import pandas as pd
import pytest
from click.testing import CliRunner

from monostress.cli.main import cli
from monostress.dilute import compute, critical_gap, smooth_coefficient


def run(*args):
    return CliRunner().invoke(cli, ["dilute", *args], catch_exceptions=False)


def test_csv_rows_and_columns():
    r = run("--zeta", "1e-3,1e-2", "--nu", "0,inf", "--format", "csv")
    assert r.exit_code == 0
    df = pd.read_csv(io.StringIO(r.output))
    assert list(df.columns[:5]) == ["zeta", "nu", "k", "n1", "n2"]
    assert {"k_bulk", "k_contact_hydro", "k_contact_force", "k_sheet", "n1_sheet", "k_paper"} <= set(df.columns)
    assert len(df) == 4 and df["nu"].tolist()[1] == math.inf
    ref = compute(1e-2, math.inf)
    row = df[(df.zeta == 1e-2) & (df.nu == math.inf)].iloc[0]
    assert row["k"] == pytest.approx(ref["k"], rel=1e-9) and row["n1"] == pytest.approx(ref["n1"], rel=1e-9)
    parts = ("bulk", "contact_hydro", "contact_force", "sheet")
    assert row["k"] == pytest.approx(sum(row[f"k_{p}"] for p in parts), rel=1e-12)


def test_json_and_flags():
    rows = json.loads(run("--zeta", "0.05", "--nu", "inf", "--format", "json").output)
    assert isinstance(rows, list) and rows[0]["nu"] == "inf" and {"zeta", "k", "n1", "n2"} <= set(rows[0])
    record = {"fidelity": "paper", "ode_rtol": 1e-11, "quad_rtol": 1e-9, "gap_min": 1e-150, "s_max": 1e4,
              "grid_per_unit": 100, "contact_arm": "midway"}   # every output names the preset, tolerances, model
    out = json.loads(run("--smooth", "--format", "json").output)
    assert out == {"k_smooth": pytest.approx(smooth_coefficient(), rel=1e-12), **record}
    out = json.loads(run("--critical", "--format", "json").output)
    assert out == {"critical_gap": pytest.approx(critical_gap(), rel=1e-12), **record}
    assert "k" in run("--zeta", "0.01", "--nu", "0").output.splitlines()[0]


@pytest.mark.parametrize("args,needle", [
    (["--zeta", "1e-5"], "critical"),
    (["--zeta", "0"], "0 < zeta < 1"),
    (["--zeta", "1.5"], "0 < zeta < 1"),
    (["--zeta", "x"], "not a number"),
    (["--nu", "-1"], "0 <= nu <= inf"),
    (["--nu", "nan"], "not allowed"),
    (["--format", "xml"], "'--format'"),
    (["--quad-rtol", "1"], "quad_rtol"),
])
def test_bad_input_exit_2(args, needle):
    proc = subprocess.run([sys.executable, "-m", "monostress.cli.main", "dilute", *args],
                          capture_output=True, text=True)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and needle in lines[0], proc.stderr
