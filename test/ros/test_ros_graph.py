"""Two real nodes in two processes over Fast DDS; the planner executable as `ros2 run` finds it."""
import json
import signal
import stat
import subprocess
import time
from pathlib import Path

from ament_index_python.packages import get_package_prefix
from conftest import PROCS, PYTHON, start_process, wait_for_line


def test_latched_tles_and_service_between_processes(ros_env):
    server = start_process([PYTHON, str(PROCS / "tle_server.py")], ros_env)
    try:
        wait_for_line(server, "SERVER READY")
        time.sleep(0.5)  # the batch is published before the subscriber exists
        client = subprocess.run([PYTHON, str(PROCS / "tle_client.py")], env=ros_env,
                                capture_output=True, text=True, timeout=60)
        assert client.returncode == 0, client.stdout + client.stderr
        result = json.loads(client.stdout.strip().splitlines()[-1])
        assert result["ids"] == ["25544", "x-1"]
        assert result["line1"].startswith("1 25544U")
        assert result["error_code"] == 0
        assert result["message"] == "ids=25544,x-1"
        assert result["sequence"] == ["25544", "x-1"]
    finally:
        server.send_signal(signal.SIGINT)
        server.wait(timeout=20)
    assert server.returncode == 0


def resolve_like_ros2_run(package: str, executable: str) -> Path:
    prefix = Path(get_package_prefix(package))
    candidate = prefix / "lib" / package / executable
    assert candidate.is_file(), f"{candidate} missing"
    assert candidate.stat().st_mode & stat.S_IXUSR, f"{candidate} not executable"
    return candidate


def test_planner_resolves_starts_and_stops_on_sigint(ros_env):
    planner = resolve_like_ros2_run("msfi_ros", "planner")
    assert "install/msfi_ros" in str(planner)
    share = Path(get_package_prefix("msfi_ros")) / "share" / "msfi_ros"
    assert (share / "package.xml").is_file() and (share / "config" / "planner.yaml").is_file()
    proc = start_process([str(planner), "--ros-args", "--params-file", str(share / "config" / "planner.yaml")],
                         ros_env)
    try:
        wait_for_line(proc, "msfi_planner ready")
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert "Traceback" not in out
