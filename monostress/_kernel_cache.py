"""numba's on-disk cache of the compiled kernels, keyed on the source of every kernel module.

``@numba.njit(cache=True)`` keeps the machine code of a kernel in ``__pycache__`` and reuses it
while the *file that defines the kernel* is unchanged (numba compares a hash of that one file).
A kernel that calls a kernel of another module compiles the callee into itself, and numba does
not track that dependency: after the callee's module changes, the caller's cached code still
holds the old callee. That happened here: ``_pme_kernels`` calls
``_ewald_kernels.block_from_derivs``, which was edited after the far-field kernels had been
cached, and the same commit gave different bits (eta 3.6e-15 apart after one RK4 step of an
N = 400 run) in a checkout with an old ``__pycache__`` and in a fresh one. Only rounding differed
there, but a stale callee could as well carry a fixed bug.

:func:`install` (called by ``monostress.sd`` and ``monostress.hydro`` before their kernels are
defined) puts locators in front of numba's own for files of this package: the same places
(``$NUMBA_CACHE_DIR`` if set, else ``__pycache__`` beside the source, else numba's user-wide
directory), but with a source stamp
that is the hash of *all* modules of the package that define jitted functions
(:func:`kernel_stamp`). Any change to any kernel module recompiles every kernel once; nothing
else changes. The locators are numba's ``UserProvidedCacheLocator``, ``InTreeCacheLocator`` and
``UserWideCacheLocator`` with one method overridden; numba reads its locator list from ``CacheImpl._locator_classes``
(a private attribute: if a numba version lacks it, :func:`install` warns, and the test of
this module fails).
"""

from __future__ import annotations

import functools
import hashlib
import warnings
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent

#: Text that marks a module as defining numba kernels (any of them: the scan is deliberately
#: generous, an extra file only costs a recompilation when it changes).
MARKERS = (b"numba.njit", b"numba.jit", b"@njit", b"@jit")


def kernel_sources(root: Path = PACKAGE) -> list[Path]:
    """Every ``.py`` file under ``root`` whose text contains one of :data:`MARKERS`, sorted."""
    return sorted(p for p in root.rglob("*.py") if any(m in p.read_bytes() for m in MARKERS))


def source_stamp(files, root: Path) -> str:
    """SHA-256 of the files' paths (relative to ``root``) and contents."""
    h = hashlib.sha256()
    for p in files:
        h.update(str(Path(p).relative_to(root)).encode() + b"\0" + Path(p).read_bytes() + b"\0")
    return h.hexdigest()


@functools.cache
def kernel_stamp(root: Path = PACKAGE) -> str:
    """The stamp every cached kernel under ``root`` is checked against (computed once per
    process)."""
    return source_stamp(kernel_sources(root), root)


def _locators(root: Path):
    """Numba locator classes for the files under ``root``, stamped with :func:`kernel_stamp`."""
    from numba.core import caching

    def inside(py_file) -> bool:
        try:
            Path(py_file).resolve().relative_to(root)
        except (ValueError, OSError):
            return False
        return True

    def make(base):
        class Locator(base):
            def get_source_stamp(self):
                return kernel_stamp(root)

            @classmethod
            def from_function(cls, py_func, py_file):
                return base.from_function.__func__(cls, py_func, py_file) if inside(py_file) else None

        Locator.__name__ = Locator.__qualname__ = f"Package{base.__name__}"
        Locator.root = root
        return Locator

    # numba's order: $NUMBA_CACHE_DIR if set, else beside the source, else the user-wide directory
    return [make(caching.UserProvidedCacheLocator), make(caching.InTreeCacheLocator),
            make(caching.UserWideCacheLocator)]


def install(root: Path = PACKAGE) -> bool:
    """Put the package's locators first in numba's list (once per ``root``). Returns whether
    they are in place; if this numba has no such list, warns and returns False (the kernels are
    then cached per file, as numba does by itself; ``tests/test_kernel_cache.py`` fails)."""
    from numba.core import caching

    classes = getattr(caching.CacheImpl, "_locator_classes", None)
    if not isinstance(classes, list):
        warnings.warn("numba.core.caching.CacheImpl._locator_classes is missing: monostress cannot key its "
                      "kernel cache on all kernel sources; delete monostress's __pycache__ directories "
                      "after updating the code", RuntimeWarning, stacklevel=2)
        return False
    if not any(getattr(c, "root", None) == root for c in classes):
        classes[0:0] = _locators(root)
    return True
