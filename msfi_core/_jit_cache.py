"""Dependency-blind numba caches, made safe: drop this package's caches when a source is newer.

numba's ``cache=True`` keys a compiled function on its own file only: after an edit of lambert.py,
the cached leg kernel (legs.py) that inlined the old Lambert code would still load, and tests
would run stale code. Called once at import: if any module of this package is newer than the
oldest cache index in its ``__pycache__``, every numba cache file there is removed (the kernels
then compile afresh, once). Nothing happens when there are no caches or the directory is not
ours to write (numba then caches elsewhere, and its own rules apply).
"""
from __future__ import annotations

from pathlib import Path


def drop_stale_caches(package_dir: Path) -> bool:
    """Remove the numba cache files of package_dir if a source is newer than one; True if removed."""
    cache = package_dir / "__pycache__"
    try:
        index = [p.stat().st_mtime for p in cache.glob("*.nbi")]
        if not index:
            return False
        newest_source = max(p.stat().st_mtime for p in package_dir.glob("*.py"))
        if newest_source <= min(index):
            return False
        for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
            f.unlink(missing_ok=True)
        return True
    except OSError:
        return False
