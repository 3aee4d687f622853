"""The committed run logs of test/ros/logs/ (recorded by test/ros/make_logs.py) replay to the same plan:
msfi-replay republishes a log's inputs to a fresh planner, sends its request and compares."""
import subprocess
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix
from ros_client import start_planner, stop_planner

from msfi_ros.mcap_log import last, read_log

LOGS = sorted((Path(__file__).resolve().parent / "logs").glob("*.mcap"))


def test_logs_are_committed():
    assert len(LOGS) >= 3
    codes = {last(read_log(p), "plan_inspection/response").error_code for p in LOGS}
    assert len(codes) >= 3, "the logs cover success, no feasible plan and an error"


@pytest.mark.parametrize("log", LOGS, ids=[p.stem for p in LOGS])
def test_replay_reproduces_the_recorded_plan(log, tmp_path):
    proc, env, _ = start_planner(tmp_path, extra=("-p", "trajectory_step:=600.0"))
    try:
        tool = Path(get_package_prefix("msfi_ros")) / "lib" / "msfi_ros" / "msfi-replay"
        out = subprocess.run([str(tool), str(log), "--timeout", "300"], env=env, capture_output=True, text=True,
                             timeout=400)
    finally:
        code, planner_out = stop_planner(proc)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "same plan" in out.stdout
    assert code == 0, planner_out
    new_logs = list(tmp_path.glob("*.mcap"))
    assert len(new_logs) == 1
    old = last(read_log(log), "plan_inspection/response")
    new = last(read_log(new_logs[0]), "plan_inspection/response")
    assert new.error_code == old.error_code and new.schedule.sequence == old.schedule.sequence


def test_replay_detects_a_different_plan(tmp_path):
    """Against a planner whose defaults differ (the logged request leaves t1_samples to the
    parameter), the same request gives another plan, and msfi-replay says so with exit 1."""
    log = next(p for p in LOGS if "analytic" in p.stem)
    proc, env, _ = start_planner(tmp_path, extra=("-p", "t1_samples:=17"))
    try:
        tool = Path(get_package_prefix("msfi_ros")) / "lib" / "msfi_ros" / "msfi-replay"
        out = subprocess.run([str(tool), str(log)], env=env, capture_output=True, text=True, timeout=400)
    finally:
        stop_planner(proc)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "DIFFERENT" in out.stdout


def test_replay_refuses_a_file_that_is_not_a_log(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file")
    tool = Path(get_package_prefix("msfi_ros")) / "lib" / "msfi_ros" / "msfi-replay"
    out = subprocess.run([str(tool), str(bad)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "msfi-replay:" in out.stderr and "Traceback" not in out.stderr
