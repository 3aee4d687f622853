"""The one place that says how msfi_core's kernels are compiled (after hapsira's ``core/jit.py``).

``JIT``: a serial kernel (``@nb.njit(**JIT)``); ``JIT_FAST``: the same with FMA contraction and
reciprocal division (the Lambert solver, where it was measured to help); ``PARALLEL``: a kernel
that loops over a population with ``nb.prange``. Every kernel caches its machine code (numba's
``cache=True``).

numba's cache is keyed on each function's own file only: after an edit of astro/lambert.py, the
cached leg kernel (model/legs.py) that inlined the old Lambert code would still load, and tests
would run stale code. ``drop_stale_caches`` (called once when msfi_core is imported) removes every
numba cache file of the package, in every subpackage, when any module of it is newer than the
oldest cache index; the kernels then compile afresh, once. Nothing happens when there are no caches
or the directories are not ours to write (numba then caches elsewhere, and its own rules apply).
"""
from __future__ import annotations

from pathlib import Path

JIT = dict(cache=True, nogil=True, error_model="numpy")
JIT_FAST = dict(JIT, fastmath={"contract", "arcp"})
PARALLEL = dict(cache=True, error_model="numpy", parallel=True)


def drop_stale_caches(package_dir: Path) -> bool:
    """Remove the numba cache files under package_dir if a source there is newer than one; True if
    any were removed."""
    try:
        caches = [d for d in package_dir.rglob("__pycache__") if d.is_dir()]
        index = [p.stat().st_mtime for d in caches for p in d.glob("*.nbi")]
        if not index:
            return False
        newest_source = max(p.stat().st_mtime for p in package_dir.rglob("*.py"))
        if newest_source <= min(index):
            return False
        for d in caches:
            for f in list(d.glob("*.nbi")) + list(d.glob("*.nbc")):
                f.unlink(missing_ok=True)
        return True
    except OSError:
        return False


def use_kernels(portable: bool) -> str:
    """The kernels of the processes this one spawns from now on: compiled for a generic x86-64 CPU
    (``portable``: a seed then gives the same plan on every machine) or for this host. Returns the
    name the plans and run logs record ("generic" or "host").

    This process's own kernels keep the CPU numba was imported with: numba fixes its compiler's CPU
    features at the first kernel it meets, and reading its configuration again afterwards would look
    its disk cache up under a mixed key (a generic CPU name with the host's features) that no other
    process writes. A process that wants its own kernels chosen sets NUMBA_CPU_NAME before it imports
    numba (msfi_ros/__init__.py, the CLI's main)."""
    import os

    if portable:
        os.environ["NUMBA_CPU_NAME"] = "generic"
    else:
        os.environ.pop("NUMBA_CPU_NAME", None)
    return "generic" if portable else "host"
