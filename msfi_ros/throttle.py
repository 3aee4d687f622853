"""Log lines at most once a period per kind, decided before the logger is called.

rclpy's own ``throttle_duration_sec`` finds its caller's source line (inspect.getframeinfo,
realpath) on every call, lines it then drops included: 0.9 ms a call, about 90 % of what the
``targets/tle`` callback spent on a rejected batch. The gate costs a clock read, and counts what
it holds back so that the next line can say it.
"""
from __future__ import annotations

import threading
import time


class Throttle:
    """One line per `period_s` per key; ``due(key, n)`` says whether a line may be written now for
    an event of n items: None (held back: n counted), or the items held back since the last line."""

    def __init__(self, period_s: float = 1.0, clock=time.monotonic):
        self.period_s, self.clock = period_s, clock
        self._last: dict[str, float] = {}
        self._held: dict[str, int] = {}
        self._lock = threading.Lock()           # the node's executor and its merge thread share it

    def due(self, key: str, n: int = 1) -> int | None:
        with self._lock:
            now = self.clock()
            last = self._last.get(key)
            if last is not None and now - last < self.period_s:
                self._held[key] = self._held.get(key, 0) + n
                return None
            self._last[key] = now
            return self._held.pop(key, 0)


def held_note(held: int, what: str) -> str:
    """The tail of a line after `held` items were held back: '' or ' (+N <what> since the last line)'."""
    return f" (+{held} {what} since the last line)" if held else ""
