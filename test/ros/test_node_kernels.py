"""The node process's own kernels (request checks, trajectory samples, markers, CCSDS products) load
from numba's disk cache instead of compiling on every plan.

Measured before the fix: the node imported numba for the host CPU, then set NUMBA_CPU_NAME for its
workers, and its J2 propagator compiled again in every node process (1.8-2.8 s of each answer)."""
import os
import subprocess
import sys

import pytest

# what the node's process does before its first plan: import the node's modules (numba among them),
# choose its workers' kernels from the portable_kernels parameter, then sample a trajectory
PROBE = """
import numpy as np
import msfi_ros.planner_node
from msfi_core.jit import use_kernels
assert use_kernels({portable}) == {name!r}
from msfi_core.astro import j2
r, v = j2.propagate(np.array([7000.0, 0.0, 0.0]), np.array([0.0, 7.5, 0.0]), np.array([60.0, 120.0]),
                    np.array([0.0, 0.0, 1.0]))
assert np.all(np.isfinite(r)) and abs(np.linalg.norm(r[0]) - 7000.0) < 50.0
s = j2.coast_many.stats
print(sum(s.cache_hits.values()), sum(s.cache_misses.values()))
"""


def _node_process(portable: bool) -> list[str]:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CPU_NAME"}      # as the main job starts it
    code = PROBE.format(portable=portable, name="generic" if portable else "host")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.split()


@pytest.mark.parametrize("portable", [True, False], ids=["portable", "host-workers"])
def test_the_node_process_loads_its_kernels_from_the_disk_cache(portable):
    _node_process(portable)                      # writes the cache entry if this checkout has none yet
    hits, misses = _node_process(portable)
    assert (hits, misses) == ("1", "0")
