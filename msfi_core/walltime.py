"""The caller's clock: a time limit is the wall time from when the caller asked (issue 42), not from
when the search began. ``origin(started)`` turns the caller's start (a ``time.time()`` stamp: the
CLI process's start, the node's receipt of the request) into this process's ``time.perf_counter()``
scale, so that the pipeline's deadline counts start-up, imports and kernel loading too."""
from __future__ import annotations

import os
import time
from dataclasses import dataclass


def process_started() -> float | None:
    """When this process started (a ``time.time()`` stamp), from /proc (Linux); None elsewhere."""
    try:
        with open("/proc/self/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        start_ticks = int(fields[19])            # field 22 of stat(5): starttime, in clock ticks since boot
        with open("/proc/stat", encoding="ascii") as f:
            btime = next(int(line.split()[1]) for line in f if line.startswith("btime "))
        return btime + start_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, StopIteration):
        return None


def origin(started: float | None) -> float:
    """The ``time.perf_counter()`` reading at the wall time `started` (now when None, or when
    `started` lies ahead of now)."""
    now = time.perf_counter()
    if started is None:
        return now
    return now - max(0.0, time.time() - float(started))


@dataclass(frozen=True)
class WallClock:
    """The caller's side of a time limit: `started`, when its clock started (a ``time.time()``
    stamp; None: when the call begins), and `after_s`, the seconds it needs once the plan is
    returned (writing it, publishing it), kept from the limit."""
    started: float | None = None
    after_s: float = 0.0

    def origin(self) -> float:
        return origin(self.started)

    def whole(self, limit_s: float | None) -> float | None:
        """What is left of a limit for the plan itself (None or 0: no limit)."""
        return max(0.01, limit_s - max(0.0, self.after_s)) if limit_s else limit_s
