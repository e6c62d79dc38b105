"""The heavy tier's list (tests/conftest.py ``HEAVY``) names tests that exist: a renamed or
moved test would otherwise fall silently back into the default suite."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.conftest import HEAVY, HEAVY_MATCHED, is_heavy

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("entry", HEAVY)
def test_every_heavy_entry_names_a_test(entry, request):
    path, _, name = entry.partition("::")
    assert (ROOT / path).is_file(), f"{path} is gone: update HEAVY in tests/conftest.py"
    if name:
        func = name.split("[", 1)[0].split("::")[-1]
        assert re.search(rf"^\s*(async\s+)?def {re.escape(func)}\(", (ROOT / path).read_text(), re.M), \
            f"{entry} is gone: update HEAVY in tests/conftest.py"
    matched = request.config.stash.get(HEAVY_MATCHED, {})
    if entry in matched:   # its file was collected in this session: a test (or parametrization) matched
        assert matched[entry], f"{entry} matches no collected test: update HEAVY in tests/conftest.py"


def test_entries_match_files_functions_and_parametrizations():
    assert is_heavy("tests/test_pinned.py::test_run_ids_are_pinned")
    assert is_heavy("tests/dilute/test_stress.py::test_ensemble_agrees_with_semi_analytic[inf]")
    assert is_heavy("tests/test_cli_dilute.py::test_bad_input_exit_2[args0-critical]")
    assert not is_heavy("tests/test_cli_dilute.py::test_bad_input_exit_2[args1-0 < zeta < 1]")
    assert not is_heavy("tests/dilute/test_stress.py::test_ensemble_agrees")
    assert not is_heavy("tests/test_tiers.py::test_entries_match_files_functions_and_parametrizations")
