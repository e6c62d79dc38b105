"""Where monostress keeps what it can rebuild (today: the two-sphere tables of
:mod:`monostress.hydro.table`): a :class:`DiskCache` object, handed to the code that caches.

The location is ``$MONOSTRESS_CACHE_DIR``, else ``~/.cache/monostress``; it is read here, once
per call of :func:`default_cache`, so that the physics packages never read the environment. A
cache that cannot be read is ignored (the caller rebuilds) and one that cannot be written is
skipped: the cache can make a run faster, never wrong or failed.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

CACHE_ENV = "MONOSTRESS_CACHE_DIR"


@dataclass(frozen=True)
class DiskCache:
    """Named ``.npz`` files under ``root``, written atomically (temporary file, rename)."""

    root: Path

    def path(self, name: str) -> Path:
        return Path(self.root) / f"{name}.npz"

    def load(self, name: str) -> dict[str, np.ndarray] | None:
        """The arrays saved under ``name``, or ``None`` if there are none or they are unreadable."""
        try:
            with np.load(self.path(name), allow_pickle=False) as z:
                return {key: z[key] for key in z.files}
        except FileNotFoundError:
            return None
        except Exception:   # torn or foreign: rebuild
            return None

    def save(self, name: str, arrays: dict[str, np.ndarray]) -> bool:
        """Save atomically; ``False`` (and nothing left behind) if the cache cannot be written."""
        path = self.path(name)
        tmp = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as fh:
                tmp = fh.name
                np.savez(fh, **arrays)
            os.replace(tmp, path)
            return True
        except OSError:
            if tmp is not None:
                Path(tmp).unlink(missing_ok=True)
            return False


def default_cache_key() -> str:
    """What :func:`default_cache` depends on (``$MONOSTRESS_CACHE_DIR``, empty if unset), cheap to
    ask: callers that memoise on the default cache key on it instead of building the path."""
    return os.environ.get(CACHE_ENV, "")


def default_cache() -> DiskCache:
    """The cache at ``$MONOSTRESS_CACHE_DIR``, else ``~/.cache/monostress``."""
    return DiskCache(Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "monostress"))
