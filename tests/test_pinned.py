"""Behaviour is pinned: a handful of runs recomputed from scratch through ``monostress sweep``
equal their pinned run ids, summary numbers, tables and figure CSVs bit for bit
(tests/data/pinned/expected.json, made by scripts/pin_runs.py before the refactors it guards).

A change that is meant to alter numbers bumps the kind's model version and regenerates the pins
(``python scripts/pin_runs.py``); any other change must leave this test passing untouched."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _pin_module():
    spec = importlib.util.spec_from_file_location("pin_runs", ROOT / "scripts" / "pin_runs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def recomputed(tmp_path_factory):
    from threadpoolctl import threadpool_limits
    with threadpool_limits(1):
        return _pin_module().compute(tmp_path_factory.mktemp("pinned"))


@pytest.fixture(scope="module")
def expected():
    return json.loads((ROOT / "tests" / "data" / "pinned" / "expected.json").read_text())


def test_run_ids_are_pinned(recomputed, expected):
    assert sorted(recomputed["runs"]) == sorted(expected["runs"])


#: Results a run reports that did not exist when the pins were made (counts added beside the
#: pinned numbers, which stay bit-identical); no other new result may appear.
ADDED_SINCE_PINNING = {"contact_solves", "contact_solves_nonconverged"}


@pytest.mark.parametrize("part", ["params", "settings", "results", "tables"])
def test_runs_are_bit_identical(recomputed, expected, part):
    for run_id, want in expected["runs"].items():
        got = recomputed["runs"][run_id]
        if part == "results":
            assert set(got[part]) - set(want[part]) <= ADDED_SINCE_PINNING, (run_id, part)
            got = {part: {k: v for k, v in got[part].items() if k in want[part]}}
        assert got[part] == want[part], (run_id, want["kind"], part)


def test_figures_are_bit_identical(recomputed, expected):
    assert recomputed["figures"] == expected["figures"]


def test_every_shipped_config_keeps_its_run_ids():
    """The run ids of every grid point of every config in configs/ (591 runs), as the code before
    the parameter-schema refactor computed them (tests/data/pinned/config_run_ids.json): a stored
    run is found again by every later version unless its model version is bumped."""
    from monostress.study import expand, load_config
    expected = json.loads((ROOT / "tests" / "data" / "pinned" / "config_run_ids.json").read_text())
    assert set(expected) <= {p.name for p in (ROOT / "configs").glob("*.toml")}   # later configs are new
    for name, ids in expected.items():
        assert [s.run_id for s in expand(load_config(ROOT / "configs" / name))] == ids, name
