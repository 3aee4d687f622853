"""The planner node under faults, load and bad input (issue: no crash, no silent drop, nothing lost):
a full disk, a burst of calls, unbounded requests, cancel inside a generation, the service
deadline, SIGINT/SIGTERM during a plan, an empty record directory."""
import os
import signal
import subprocess
import time

import pytest
from ros_client import J2, Client, example_request, example_tles, start_planner, stop_planner

from msfi_msgs.action import PlanInspection as PlanAction
from msfi_msgs.srv import PlanInspection
from msfi_ros.mcap_log import read_log
from msfi_ros.qos import SERVICE

CODES = PlanInspection.Response
STATUS_CANCELED = 5


def goal_of(req):
    return PlanAction.Goal(servicer=req.servicer, target_ids=req.target_ids, settings=req.settings)


@pytest.fixture
def tiny_fs(tmp_path):
    """A 192 KiB tmpfs: room for the planner to start a log, not to finish it."""
    mnt = tmp_path / "full"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=192k", "tmpfs", str(mnt)],
                                           capture_output=True).returncode != 0:
        pytest.skip("needs root to mount a small tmpfs (CI runs as root)")
    filler = mnt / "filler"
    with open(filler, "wb") as f:                 # leave about 12 KiB free
        f.write(b"\0" * (180 * 1024))
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_a_full_disk_costs_the_log_not_the_answer(tiny_fs):
    proc, env, _ = start_planner(tiny_fs, extra=J2)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    try:
        client.publish_tles(example_tles())
        for seed in (1, 2):                                  # and the node keeps serving
            resp = client.call(example_request(population=40, generations=4, seed=seed, algorithm="hega"), timeout=120)
            assert resp.error_code in (CODES.SUCCESS, CODES.NO_FEASIBLE_PLAN), resp.message
            assert "run log FAILED" in resp.message and "No space left" in resp.message, resp.message
            assert len(resp.schedule.impulses) == 6
        assert proc.poll() is None
    finally:
        client.close()
        code, out = stop_planner(proc)
    assert code == 0, out[-3000:]
    assert "Traceback" not in out


def test_a_burst_of_calls_is_answered_every_one(tmp_path):
    """While one plan runs (an action goal that would run for minutes), a burst of 50 service calls
    is answered, every one BUSY, before that plan ends: what the node promises, whatever the load.
    The running goal is then cancelled and ends CANCELED; every request has its log."""
    proc, env, _ = start_planner(tmp_path, extra=J2)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    try:
        client.publish_tles(example_tles())
        fbs = []
        long_req = example_request(population=4000, generations=100_000, seed=1, algorithm="hega")
        long_req.settings.time_limit = 900.0                  # minutes of planning, within max_plan_time
        long_plan = goal_of(long_req)
        fut = client.act.send_goal_async(long_plan, feedback_callback=lambda m: fbs.append(m.feedback))
        assert client.spin_until(fut.done, 30)
        handle = fut.result()
        res_fut = handle.get_result_async()
        assert client.spin_until(lambda: fbs or res_fut.done(), 240)
        assert not res_fut.done(), res_fut.result().result.message
        burst = client.node.create_client(PlanInspection, "plan_inspection", qos_profile=SERVICE)
        assert burst.wait_for_service(timeout_sec=30)
        futures = [burst.call_async(example_request(generations=2, seed=k)) for k in range(50)]
        answered = client.spin_until(lambda: all(f.done() for f in futures), 240)
        running = not res_fut.done()
        assert answered, f"{sum(f.done() for f in futures)} of 50 calls answered"
        assert running, "the long plan ended before the burst was answered"
        codes = [f.result().error_code for f in futures]
        assert codes == [CODES.BUSY] * 50, codes
        handle.cancel_goal_async()
        assert client.spin_until(res_fut.done, 60)
        assert res_fut.result().status == STATUS_CANCELED
        assert len(list(tmp_path.glob("*.mcap"))) == 51              # one log per request
    finally:
        client.close()
        code, out = stop_planner(proc)
    assert code == 0, out[-3000:]


def _with(req, **settings):
    for k, v in settings.items():
        setattr(req.settings, k, v)
    return req


@pytest.mark.xdist_group("timed")
def test_unbounded_requests_are_refused_up_front(tmp_path):
    proc, env, _ = start_planner(tmp_path, extra=J2 + ("-p", "max_targets:=5", "-p", "max_plan_time:=600.0"))
    client = Client(int(env["ROS_DOMAIN_ID"]))
    try:
        client.publish_tles(example_tles())                       # 9 targets, more than max_targets
        cases = [
            (_with(example_request(), population=1_000_000), "settings.population"),
            (_with(example_request(), runs=2 ** 32 - 1), "settings.runs"),
            (_with(example_request(), time_limit=-5.0), "settings.time_limit"),
            (_with(example_request(), method="m" * 1_000_000), "settings.method"),
            (_with(example_request(), population=100_000, generations=1_000_000), "max_plan_time"),
        ]
        everything = example_request()
        everything.target_ids = []
        cases.append((everything, "max_targets"))
        nanos = example_request()
        nanos.servicer.epoch.nanosec = 2_000_000_000
        cases.append((nanos, "nanosec"))
        heavy = example_request()
        heavy.servicer.mass = 1e300
        cases.append((heavy, "servicer.mass"))
        for req, needle in cases:
            t0 = time.monotonic()
            resp = client.call(req, timeout=60)
            assert resp.error_code == CODES.INVALID_REQUEST, (needle, resp.error_code, resp.message[:300])
            assert needle in resp.message and len(resp.message) < 400, resp.message[:400]
            assert time.monotonic() - t0 < 30
        ok = client.call(example_request(population=40, generations=2, algorithm="hega"), timeout=120)
        assert ok.error_code in (CODES.SUCCESS, CODES.NO_FEASIBLE_PLAN), ok.message
    finally:
        client.close()
        code, out = stop_planner(proc)
    assert code == 0, out[-3000:]


def test_cancel_acts_inside_a_generation(tmp_path):
    """A population whose generations take seconds: cancel right after a generation's feedback
    ends the plan before the next generation's (checked between chunks of the population)."""
    proc, env, _ = start_planner(tmp_path, extra=J2)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    try:
        client.publish_tles(example_tles())
        g = goal_of(example_request(population=40_000, generations=300, seed=3, algorithm="hega"))
        fbs = []
        fut = client.act.send_goal_async(g, feedback_callback=lambda m: fbs.append(m.feedback))
        assert client.spin_until(fut.done, 30)
        handle = fut.result()
        res_fut = handle.get_result_async()
        assert client.spin_until(lambda: len(fbs) >= 1 or res_fut.done(), 240)
        assert not res_fut.done(), res_fut.result().result.message
        handle.cancel_goal_async()
        assert client.spin_until(res_fut.done, 60)
        assert res_fut.result().status == STATUS_CANCELED
        result = res_fut.result().result
        assert result.error_code == CODES.CANCELED and len(result.schedule.impulses) == 6
        assert [f.generation for f in fbs] == [1], "a later generation finished after the cancel"
        # cancel during the initial population (no generation done yet) returns its best so far
        fbs.clear()
        fut = client.act.send_goal_async(g, feedback_callback=lambda m: fbs.append(m.feedback))
        assert client.spin_until(fut.done, 30)
        handle = fut.result()
        res_fut = handle.get_result_async()
        client.spin_until(lambda: False, 1.0)
        handle.cancel_goal_async()
        assert client.spin_until(res_fut.done, 60)
        assert res_fut.result().status == STATUS_CANCELED and not fbs
        assert len(res_fut.result().result.schedule.sequence) == 3
    finally:
        client.close()
        code, out = stop_planner(proc)
    assert code == 0, out[-3000:]


@pytest.mark.xdist_group("timed")
def test_the_service_path_has_a_deadline(tmp_path):
    proc, env, _ = start_planner(tmp_path, extra=J2 + ("-p", "service_deadline:=4.0"))
    client = Client(int(env["ROS_DOMAIN_ID"]))
    try:
        client.publish_tles(example_tles())
        t0 = time.monotonic()
        resp = client.call(example_request(generations=100_000, seed=2), timeout=120)
        took = time.monotonic() - t0
        assert resp.error_code in (CODES.SUCCESS, CODES.NO_FEASIBLE_PLAN), resp.message
        assert "service deadline (4 s)" in resp.message and len(resp.schedule.impulses) == 6
        assert took < 60
    finally:
        client.close()
        code, out = stop_planner(proc)
    assert code == 0, out[-3000:]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_an_action_cancels_it_and_exits_cleanly(tmp_path, sig):
    # one cycle per signal here; scripts/stress.sh runs many (README: 100 of 100 with N=50)
    for cycle in range(1):
        rec = tmp_path / f"cycle{cycle}"
        proc, env, _ = start_planner(rec, extra=J2)
        client = Client(int(env["ROS_DOMAIN_ID"]))
        try:
            client.publish_tles(example_tles())
            fbs = []
            fut = client.act.send_goal_async(goal_of(example_request(generations=100_000, seed=cycle)),
                                             feedback_callback=lambda m: fbs.append(m.feedback))
            assert client.spin_until(fut.done, 30)
            res_fut = fut.result().get_result_async()
            assert client.spin_until(lambda: len(fbs) >= 2, 120)
            proc.send_signal(sig)
            assert client.spin_until(res_fut.done, 60), "no result after the signal"
            assert res_fut.result().status == STATUS_CANCELED
            assert res_fut.result().result.error_code == CODES.CANCELED
            code = proc.wait(timeout=60)
            out = proc.stdout.read()
        finally:
            client.close()
            if proc.poll() is None:
                proc.kill()
        assert code == 0, out[-3000:]
        assert "Traceback" not in out and "RCLError" not in out, out[-3000:]
        logs = list(rec.glob("*.mcap"))
        assert len(logs) == 1
        resp = [m for t, m, _ in read_log(logs[0]) if t.endswith("plan_inspection/response")]
        assert resp and resp[-1].error_code == CODES.CANCELED


def test_an_empty_record_directory_is_refused(tmp_path):
    env_home = tmp_path / "home"
    env_home.mkdir()
    from conftest import ros_environment
    env = ros_environment()
    env["HOME"] = str(env_home)
    cwd_before = set(os.listdir(os.getcwd()))
    proc, env, lines = start_planner("''", env=env, extra=J2)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    try:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        setter = client.node.create_client(SetParameters, "/msfi_planner/set_parameters")
        assert setter.wait_for_service(timeout_sec=10)
        fut = setter.call_async(SetParameters.Request(
            parameters=[Parameter("record_directory", value="").to_parameter_msg()]))
        assert client.spin_until(fut.done, 10)
        assert not fut.result().results[0].successful
        client.publish_tles(example_tles())
        resp = client.call(example_request(population=40, generations=2, algorithm="hega"), timeout=120)
        assert resp.record_path.startswith(str(env_home / ".ros" / "msfi_runs")), resp.record_path
        assert os.path.isfile(resp.record_path)
    finally:
        client.close()
        code, out = stop_planner(proc)
    assert code == 0
    assert "record_directory is empty" in "\n".join(lines) + out
    assert set(os.listdir(os.getcwd())) == cwd_before, "nothing written to the working directory"
