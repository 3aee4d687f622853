"""The diagnostics' levels and thresholds (msfi_ros/diagnostics.py), from Health snapshots: no graph."""
from builtin_interfaces.msg import Time

from msfi_ros.diagnostics import DAY, DROP_WARN_S, ERROR, OK, PLAN_OVERRUN_S, WARN, Health, diagnostics
from msfi_ros.inputs import Dropped

NOW = 1.8e9
LIMITS = dict(deadline_s=600.0, tle_warn_s=3 * DAY, tle_error_s=14 * DAY)


def _levels(h: Health) -> dict:
    return {s.name.split(": ")[1]: (s.level, s.message) for s in diagnostics(h, Time(), NOW, **LIMITS).status}


def test_a_fresh_idle_node_is_ok_and_an_empty_catalogue_warns():
    fresh = _levels(Health(tle_epochs_unix=[NOW - 2 * DAY, NOW - 0.5 * DAY]))
    assert {k: v[0] for k, v in fresh.items()} == {"planner": OK, "catalogue": OK, "worker": OK, "run log": OK,
                                                   "input budget": OK}
    assert fresh["catalogue"][1].startswith("2 targets; oldest TLE 2.0 days old")
    assert _levels(Health())["catalogue"][0] == WARN


def test_the_oldest_tle_sets_the_catalogue_level_at_the_thresholds():
    for age, level in ((2.9, OK), (3.1, WARN), (13.9, WARN), (14.1, ERROR)):
        got = _levels(Health(tle_epochs_unix=[NOW - age * DAY, NOW]))["catalogue"]
        assert got[0] == level, (age, got)


def test_outcomes_workers_and_logs():
    assert _levels(Health(last_outcome="NO_FEASIBLE_PLAN"))["planner"][0] == WARN
    assert _levels(Health(last_outcome="INTERNAL_ERROR", last_message="boom"))["planner"] == (
        ERROR, "idle; the last plan failed: boom")
    assert _levels(Health(last_outcome="CANCELED"))["planner"][0] == OK
    late = Health(state="planning", plan_started=NOW - 600.0 - PLAN_OVERRUN_S - 1.0)
    assert _levels(late)["planner"][0] == WARN and "planning for" in _levels(late)["planner"][1]
    assert _levels(Health(state="planning", plan_started=NOW - 100.0))["planner"][0] == OK
    dead = _levels(Health(worker_exit="killed by SIGKILL", worker_failed=True))["worker"]
    assert dead == (ERROR, "the last worker died without answering (killed by SIGKILL)")
    assert _levels(Health(logs_failed=1, last_log_failed=True, last_log_error="No space"))["run log"][0] == ERROR
    assert _levels(Health(logs_failed=1, logs_written=3))["run log"][0] == WARN


def test_a_drop_warns_for_a_while_with_its_count_and_largest_size():
    d = Dropped()
    d.add(10_000_190, "targets/tle: too big")
    d.add(2_000, "sun_vector: too big")
    recent = diagnostics(Health(dropped=d, last_drop=NOW - 5.0), Time(), NOW, **LIMITS).status[-1]
    assert recent.level == WARN and "2 oversized input(s) dropped, the largest 10,000,190 bytes" in recent.message
    values = {kv.key: kv.value for kv in recent.values}
    assert values["oversized dropped"] == "2" and values["largest bytes"] == "10000190"
    assert values["last reason"] == "sun_vector: too big"
    old = _levels(Health(dropped=d, last_drop=NOW - DROP_WARN_S - 1.0))["input budget"]
    assert old[0] == OK and "none in the last" in old[1]
