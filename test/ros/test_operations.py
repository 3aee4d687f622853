"""Operations: the node's /diagnostics over a real graph, and its worker process killed with
SIGKILL mid-plan (issue 21 item 6): the call is answered INTERNAL_ERROR saying so, the worker status
turns ERROR, and the next call plans as usual."""
import os
import signal
import tempfile
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from ros_client import J2, Client, example_request, example_tles, start_planner, stop_planner

from msfi_msgs.srv import PlanInspection

CODES = PlanInspection.Response


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                continue
            out += kids
            todo += kids
    return out


def _worker_pid(planner_pid: int, timeout: float = 60.0) -> int | None:
    """The spawned worker process (multiprocessing's spawn_main, not its resource tracker)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for pid in _descendants(planner_pid):
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
            except OSError:
                continue
            if b"spawn_main" in cmd and b"resource_tracker" not in cmd:
                return pid
        time.sleep(0.05)
    return None


def _status(arrays, name):
    for arr in reversed(arrays):
        for s in arr.status:
            if s.name == f"msfi_planner: {name}":
                return s
    return None


def test_a_killed_worker_is_answered_reported_and_the_next_call_plans(tmp_path):
    proc, env, _ = start_planner(tmp_path, extra=J2)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    arrays = []
    client.node.create_subscription(DiagnosticArray, "/diagnostics", arrays.append, 10)
    try:
        assert client.spin_until(lambda: _status(arrays, "catalogue") is not None, 10.0)
        assert _status(arrays, "catalogue").level == DiagnosticStatus.WARN          # nothing published yet
        client.publish_tles(example_tles())
        n = len(example_tles())
        assert client.spin_until(lambda: _status(arrays, "catalogue").message.startswith(f"{n} targets;"), 5.0)
        assert _status(arrays, "catalogue").level == DiagnosticStatus.ERROR                # TLEs of 2021
        fut = client.cli.call_async(example_request(population=400, generations=400, seed=3))
        pid = _worker_pid(proc.pid)
        assert pid is not None, "no worker process appeared"
        assert client.spin_until(lambda: _status(arrays, "planner").message == "planning", 10.0)
        os.kill(pid, signal.SIGKILL)
        assert client.spin_until(fut.done, 60.0), "the killed plan was not answered"
        resp = fut.result()
        assert resp.error_code == CODES.INTERNAL_ERROR
        assert "died without answering (killed by SIGKILL)" in resp.message, resp.message
        assert client.spin_until(lambda: _status(arrays, "worker").level == DiagnosticStatus.ERROR, 5.0)
        assert _status(arrays, "planner").level == DiagnosticStatus.ERROR
        ok = client.call(example_request(population=40, generations=4, seed=4, algorithm="hega"), timeout=120)
        assert ok.error_code == CODES.SUCCESS, ok.message
        assert client.spin_until(lambda: _status(arrays, "worker").level == DiagnosticStatus.OK, 5.0)
        # the plan's outcome is noted once its answer is complete (after the worker's end): wait for it
        assert client.spin_until(lambda: {kv.key: kv.value for kv in _status(arrays, "planner").values}
                                 .get("plans") == "2", 10.0)
        planner = _status(arrays, "planner")
        values = {kv.key: kv.value for kv in planner.values}
        assert planner.level == DiagnosticStatus.OK and values["last outcome"] == "SUCCESS"
        assert values["plans"] == "2" and float(values["last duration s"]) > 0
        log = _status(arrays, "run log")
        assert log.level == DiagnosticStatus.OK and {kv.key: kv.value for kv in log.values}["written"] == "2"
        stamps = [a.header.stamp.sec + a.header.stamp.nanosec * 1e-9 for a in arrays[-5:]]
        assert all(0.5 < b - a < 1.5 for a, b in zip(stamps, stamps[1:])), stamps                # 1 Hz
    finally:
        client.close()
        code, out = stop_planner(proc)
    assert code == 0, out[-3000:]
    assert "Traceback" not in out


@pytest.mark.xdist_group("timed")
def test_a_catalogue_published_one_tle_a_message_arrives_whole():
    """1,000 valid TLEs published one a message as fast as the client can (about 1,500 a second,
    faster than the node takes them): every one is in the catalogue. The node's reader queue
    (tle_queue_depth, 1000) holds the burst while the node works through it; with a queue of 10 (the
    publishers' depth, the node's before) it held under 200 of them. The burst's publisher keeps
    the whole burst in its own history: with LATCHED's 10 a reliable writer may drop samples its
    reader has not yet acknowledged (once in a CI run the node's receive thread fell behind and the
    catalogue held 511), which is the publisher's loss, not what this test is about."""
    from msfi_ros.qos import tle_input
    from fuzz_tle import EL, _catalogue_values

    from msfi_core.astro.tle import elements_to_tle
    from msfi_msgs.msg import TargetTle, TargetTleArray

    n = 1000
    msgs = []
    for j in range(n):
        el = dict(EL, raan_deg=(7.0 * j) % 360.0, nu_deg=(13.0 * j) % 360.0)
        l1, l2 = elements_to_tle(20000 + j, "b", el, "2026-11-01T00:00:00Z")
        msgs.append(TargetTleArray(targets=[TargetTle(id=f"burst-{j}", name=f"burst {j}", line1=l1, line2=l2)]))
    with tempfile.TemporaryDirectory() as tmp:
        proc, env, _ = start_planner(Path(tmp), extra=J2)
        client = Client(int(env["ROS_DOMAIN_ID"]), name="burst_client")
        burst = client.node.create_publisher(TargetTleArray, "targets/tle", tle_input(n))   # LATCHED, deeper
        arrays: list = []
        client.node.create_subscription(DiagnosticArray, "/diagnostics", arrays.append, 10)
        try:
            assert client.spin_until(lambda: burst.get_subscription_count() > 0, 10.0)
            t0 = time.monotonic()
            for m in msgs:
                burst.publish(m)
            sent_s = time.monotonic() - t0
            held = lambda: int(_catalogue_values(arrays).get("targets", -1))      # noqa: E731
            client.spin_until(lambda: held() == n, 30.0)
            values = _catalogue_values(arrays)
        finally:
            client.close()
            code, out = stop_planner(proc)
    assert sent_s < n / 500.0, f"the burst took {sent_s:.2f} s: not a burst"
    assert int(values.get("targets", -1)) == n and int(values.get("messages", -1)) == n, values
    assert int(values.get("tles rejected", -1)) == 0, values
    assert code == 0 and "Traceback" not in out


@pytest.mark.xdist_group("timed")
def test_a_fuzzed_tle_topic_leaves_a_valid_catalogue_and_a_planner_that_plans():
    """2,000 hostile targets/tle messages at 150 a second, every one taken (test/ros/fuzz_tle.py: malformed by
    construction, the last two of 10 MB; scripts/fuzz.sh runs 10,000), then the valid catalogue:
    every hostile TLE was rejected, the node holds exactly the valid ids, plans them, keeps its log
    bounded and exits cleanly."""
    from fuzz_tle import run

    # the sender keeps every message until the node's reader has room for it (keep_every): a slow
    # node, a loaded machine, delays them, and none is lost. With a KEEP_LAST 10 sender the count
    # taken depends on the machine's load (1,782 of 2,000 measured under load), so it is not a test.
    r = run(2_000, seed=2, rate=150.0, keep_every=True)
    # taken: merged, or dropped unread for their size (the two 1 MB ids and the 10 MB line; the
    # 60,000 junk entries fit their bound and are merged, every one rejected)
    assert r["drained"] and r["received"] + r["dropped_unread"] == 2_000 and r["dropped_unread"] == 3, r
    assert r["rejected"] >= r["received"], r
    assert r["fuzz_targets"] == 0 and r["targets"] == r["n_valid"], r
    assert r["error_code"] == CODES.SUCCESS and r["verified"], r["message"]
    assert r["alive"] and r["exit"] == 0 and not r["traceback"]
