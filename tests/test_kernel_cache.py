"""The compiled-kernel cache is keyed on every kernel module (monostress/_kernel_cache.py): a
kernel whose callee in another module changed is recompiled, not loaded stale."""

from __future__ import annotations

import importlib
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from numba.core.dispatcher import Dispatcher

from monostress import _kernel_cache

ROOT = Path(__file__).resolve().parents[1]


def _module_name(path: Path) -> str:
    return ".".join(path.relative_to(_kernel_cache.PACKAGE.parent).with_suffix("").parts)


def test_every_cached_kernel_uses_the_package_locator():
    seen = 0
    for path in _kernel_cache.kernel_sources():
        mod = importlib.import_module(_module_name(path))
        for obj in vars(mod).values():
            cached = type(getattr(obj, "_cache", None)).__name__ == "FunctionCache"
            if isinstance(obj, Dispatcher) and obj.py_func.__module__ == mod.__name__ and cached:
                locator = obj._cache._impl.locator
                assert getattr(type(locator), "root", None) == _kernel_cache.PACKAGE, (mod.__name__, obj.__name__)
                assert locator.get_source_stamp() == _kernel_cache.kernel_stamp()
                seen += 1
    assert seen >= 30          # the package has about 40 cached kernels in 9 modules


def test_kernel_sources_are_the_modules_with_kernels():
    names = {_module_name(p) for p in _kernel_cache.kernel_sources()}
    assert {"monostress.sd._pme_kernels", "monostress.sd._ewald_kernels", "monostress.sd.nearfield",
            "monostress.sd.contact", "monostress.hydro.table"} <= names
    assert "monostress.cli" not in names


def test_stamp_changes_with_any_source(tmp_path):
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n")
    b.write_text("y = 1\n")
    s0 = _kernel_cache.source_stamp([a, b], tmp_path)
    b.write_text("y = 2\n")
    assert _kernel_cache.source_stamp([a, b], tmp_path) != s0
    b.write_text("y = 1\n")
    assert _kernel_cache.source_stamp([a, b], tmp_path) == s0


CALLEE = "import numba\n\n@numba.njit(cache=True)\ndef g():\n    return {value}\n"
CALLER = "import numba\n{install}\nfrom .a import g\n\n@numba.njit(cache=True)\ndef f():\n    return g() + 0.0\n"
INSTALL = ("from pathlib import Path\nfrom monostress import _kernel_cache\n"
           "_kernel_cache.install(Path(__file__).resolve().parent)\n")


def _run(pkg: Path) -> float:
    code = f"import sys; sys.path.insert(0, {str(pkg.parent)!r}); import {pkg.name}.b as b; print(b.f())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return float(out.stdout.strip())


@pytest.mark.parametrize("keyed", [False, True])
def test_a_changed_callee_in_another_module_is_recompiled(tmp_path, keyed):
    """numba alone (keyed = False) loads the caller with the old callee compiled in: the
    defect. With the package locator the caller sees the new callee."""
    pkg = tmp_path / ("keyed" if keyed else "plain")
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text(CALLEE.format(value="1.0"))
    (pkg / "b.py").write_text(CALLER.format(install=INSTALL if keyed else ""))
    assert _run(pkg) == 1.0
    (pkg / "a.py").write_text(textwrap.dedent(CALLEE.format(value="2.0")))
    assert _run(pkg) == (2.0 if keyed else 1.0)
