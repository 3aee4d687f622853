"""The planner's health as ``diagnostic_msgs/DiagnosticArray`` (published on ``/diagnostics`` at 1 Hz,
as diagnostic_updater's nodes do), built from a snapshot of the node (``Health``) by one pure
function, so that every level and threshold is tested without a graph.

Five statuses, each with its own level (docs/spec/ROS.md, Diagnostics):

- ``msfi_planner: planner``: state (idle, planning, shutting down), the last plan's outcome,
  duration and age. OK; WARN when the last plan found no feasible plan, or a plan has run longer
  than the service deadline plus its correction (``PLAN_OVERRUN_S``); ERROR when it ended
  INTERNAL_ERROR.
- ``msfi_planner: catalogue``: targets held, the oldest and newest TLE epoch and the oldest's age
  (wall clock). OK; WARN when empty or the oldest TLE is older than ``tle_age_warn``; ERROR past
  ``tle_age_error`` (node parameters, days in the message, s as parameters).
- ``msfi_planner: worker``: the last worker process's end (exit code, or "answered"). ERROR when
  it died without answering (killed, crashed) until a later worker answers; else OK.
- ``msfi_planner: run log``: run logs written and failed. OK; WARN when an earlier log failed;
  ERROR when the latest one failed.
- ``msfi_planner: input budget``: messages and requests dropped or refused unread for their size
  (msfi_ros/inputs.py), the largest seen and the last reason. WARN for ``DROP_WARN_S`` after a
  drop; else OK.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .inputs import Dropped

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
HARDWARE_ID = "msfi_planner"
DROP_WARN_S = 60.0              # the input-budget status stays WARN this long after a drop
PLAN_OVERRUN_S = 120.0          # beyond the service deadline: a plan this late is reported (WARN)
DAY = 86400.0


@dataclass
class Health:
    """What the node knows of itself; the node updates it, the timer reads it (under its lock)."""
    state: str = "idle"                         # idle | planning | shutting down
    plan_started: float | None = None           # time.time() of the running plan's start
    plans: int = 0
    last_outcome: str = ""                      # an error code's name, e.g. "SUCCESS"
    last_message: str = ""
    last_duration_s: float = 0.0
    last_end: float | None = None
    worker_exit: str = ""                       # "answered", or how the last worker died
    worker_failed: bool = False
    logs_written: int = 0
    logs_failed: int = 0
    last_log_failed: bool = False
    last_log_error: str = ""
    tle_epochs_unix: list = field(default_factory=list)
    tle_messages: int = 0                       # TargetTleArray messages received
    tles_accepted: int = 0
    tles_rejected: int = 0
    dropped: Dropped = field(default_factory=Dropped)   # inputs dropped or refused for their size
    middleware: str = ""                        # what bounds the readers in DDS (inputs.middleware_note)
    last_drop: float | None = None              # time.time() of the last


def _kv(**values) -> list[KeyValue]:
    return [KeyValue(key=k.replace("_", " "), value=str(v)) for k, v in values.items()]


def _status(name: str, level, message: str, values: list[KeyValue]) -> DiagnosticStatus:
    return DiagnosticStatus(level=level, name=f"msfi_planner: {name}", message=message, hardware_id=HARDWARE_ID,
                            values=values)


def _planner(h: Health, now: float, deadline_s: float) -> DiagnosticStatus:
    running = now - h.plan_started if h.state == "planning" and h.plan_started is not None else 0.0
    level, message = OK, h.state
    if h.last_outcome == "INTERNAL_ERROR":
        level, message = ERROR, f"{h.state}; the last plan failed: {h.last_message[:200]}"
    elif h.last_outcome == "NO_FEASIBLE_PLAN":
        level, message = WARN, f"{h.state}; the last plan found no feasible plan"
    if running > deadline_s + PLAN_OVERRUN_S:
        level, message = WARN if level == OK else level, f"planning for {running:.0f} s (deadline {deadline_s:g} s)"
    age = f"{now - h.last_end:.0f}" if h.last_end is not None else ""
    return _status("planner", level, message, _kv(state=h.state, running_s=f"{running:.1f}", plans=h.plans,
                                                  last_outcome=h.last_outcome, last_duration_s=f"{h.last_duration_s:.1f}",
                                                  last_end_age_s=age))


def _catalogue(h: Health, now: float, warn_s: float, error_s: float) -> DiagnosticStatus:
    n = len(h.tle_epochs_unix)
    counts = dict(messages=h.tle_messages, tles_accepted=h.tles_accepted, tles_rejected=h.tles_rejected)
    if not n:
        return _status("catalogue", WARN, "no targets: publish TLEs on targets/tle", _kv(targets=0, **counts))
    oldest, newest = min(h.tle_epochs_unix), max(h.tle_epochs_unix)
    age = now - oldest
    level = ERROR if age > error_s else WARN if age > warn_s else OK
    words = {OK: "fresh", WARN: "stale", ERROR: "too old"}[level]
    return _status("catalogue", level, f"{n} targets; oldest TLE {age / DAY:.1f} days old ({words})",
                   _kv(targets=n, oldest_tle_age_days=f"{age / DAY:.2f}", newest_tle_age_days=f"{(now - newest) / DAY:.2f}",
                       warn_after_days=f"{warn_s / DAY:g}", error_after_days=f"{error_s / DAY:g}", **counts))


def _worker(h: Health) -> DiagnosticStatus:
    if h.worker_failed:
        return _status("worker", ERROR, f"the last worker died without answering ({h.worker_exit})",
                       _kv(last_exit=h.worker_exit))
    return _status("worker", OK, "no plan yet" if not h.worker_exit else "the last worker answered",
                   _kv(last_exit=h.worker_exit))


def _run_log(h: Health) -> DiagnosticStatus:
    level = ERROR if h.last_log_failed else WARN if h.logs_failed else OK
    message = (f"the last run log FAILED: {h.last_log_error}" if h.last_log_failed else
               f"{h.logs_failed} earlier run log(s) failed" if h.logs_failed else "every run log written")
    return _status("run log", level, message, _kv(written=h.logs_written, failed=h.logs_failed,
                                                  last_error=h.last_log_error))


def _input_budget(h: Health, now: float) -> DiagnosticStatus:
    d = h.dropped
    recent = h.last_drop is not None and now - h.last_drop < DROP_WARN_S
    level = WARN if recent else OK
    message = (f"{d.count} oversized input(s) dropped, the largest {d.largest:,} bytes" if recent else
               "no input dropped" if not d.count else f"{d.count} oversized input(s) dropped, none in the last "
               f"{DROP_WARN_S:g} s")
    age = f"{now - h.last_drop:.0f}" if h.last_drop is not None else ""
    return _status("input budget", level, message, _kv(oversized_dropped=d.count, largest_bytes=d.largest,
                                                       last_drop_age_s=age, last_reason=d.last_reason[:300],
                                                       middleware=h.middleware))


def diagnostics(h: Health, stamp, now: float | None = None, *, deadline_s: float, tle_warn_s: float,
                tle_error_s: float) -> DiagnosticArray:
    """The DiagnosticArray of a Health snapshot at wall time `now` (default: time.time())."""
    now = time.time() if now is None else now
    out = DiagnosticArray()
    out.header.stamp = stamp
    out.status = [_planner(h, now, deadline_s), _catalogue(h, now, tle_warn_s, tle_error_s), _worker(h), _run_log(h),
                  _input_budget(h, now)]
    return out
