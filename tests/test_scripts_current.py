"""The benchmarks and scripts use only names the package still has.

They are not run by the test suite (they take minutes to hours), so a renamed function would
otherwise break a documented command silently: ``benchmarks/bench_sd.py`` called
``simulate.check_settings`` for two sessions after the one parameter schema replaced it. Here
every ``from monostress... import name`` and every ``alias.attribute`` on an imported monostress
module in ``benchmarks/*.py`` and ``scripts/*.py`` is resolved against the installed package
(static: nothing is run)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted([*ROOT.glob("benchmarks/*.py"), *ROOT.glob("scripts/*.py")])


def unresolved(source: str) -> list[str]:
    """Every monostress name that ``source`` imports or reads off an imported monostress module
    and that does not exist, as ``line: dotted.name``."""
    tree = ast.parse(source)
    modules, missing = {}, []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "monostress":
                    modules[a.asname or a.name.split(".")[0]] = importlib.import_module(a.name if a.asname
                                                                                       else "monostress")
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").split(".")[0] == "monostress":
            parent = importlib.import_module(node.module)
            for a in node.names:
                try:
                    obj = importlib.import_module(f"{node.module}.{a.name}")
                except ImportError:
                    if not hasattr(parent, a.name):
                        missing.append(f"{node.lineno}: {node.module}.{a.name}")
                        continue
                    obj = getattr(parent, a.name)
                if isinstance(obj, type(importlib)):
                    modules[a.asname or a.name] = obj
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in modules:
            if not hasattr(modules[node.value.id], node.attr):
                missing.append(f"{node.lineno}: {modules[node.value.id].__name__}.{node.attr}")
    return missing


def test_the_check_finds_a_stale_name():
    src = ("from monostress.sd import simulate as sim\nfrom monostress.sd.spec import SETTINGS, nothing_here\n"
           "import monostress\nsim.run\nsim.check_settings({})\nmonostress.sd\n")
    assert unresolved(src) == ["2: monostress.sd.spec.nothing_here", "5: monostress.sd.simulate.check_settings"]


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_names_resolve(path):
    assert unresolved(path.read_text()) == [], f"{path.relative_to(ROOT)} uses names the package no longer has"
