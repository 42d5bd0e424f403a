"""Where numba keeps its compiled kernels (`cache=True`).

Numba validates a cached kernel against its own source file only; a kernel that inlines one from
another module (the TSS kernels call the filter's) would keep running the old code after that
module changes. The cache therefore lives in a directory keyed by a hash of every source file of
the project's packages: any change of any kernel's source starts a fresh cache.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

# tests/ too: a test may define a constraint (an overload inlined into the engine's kernels)
_PACKAGES = ("planners", "rtcore", "sim_backends", "drivers", "tests")


def _source_digest(root: Path) -> str:
    h = hashlib.sha256()
    for pkg in _PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def configure() -> str:
    """Point numba's cache at <base>/<digest>; base is $NUMBA_CACHE_DIR or ~/.cache/rtcore/numba."""
    from numba.core import config

    root = Path(__file__).resolve().parent.parent
    base = os.environ.get("NUMBA_CACHE_DIR") or str(Path.home() / ".cache" / "rtcore" / "numba")
    cache_dir = str(Path(base) / _source_digest(root))
    config.CACHE_DIR = cache_dir
    return cache_dir


CACHE_DIR = configure()
