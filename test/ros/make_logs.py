"""Record the run logs kept in test/ros/logs/ (replayed by test_replay.py). Run from the repository
with the environment of env.sh:  python test/ros/make_logs.py
Each log comes from a fresh planner (trajectory_step 600 s to keep the files small)."""
import math
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # conftest

from ros_client import Client, example_request, example_tles, start_planner, stop_planner  # noqa: E402

OUT = Path(__file__).resolve().parent / "logs"


def record(name, request, sun=None):
    tmp = Path(tempfile.mkdtemp())
    proc, env, _ = start_planner(tmp, extra=("-p", "trajectory_step:=600.0"))
    client = Client(int(env["ROS_DOMAIN_ID"]))
    try:
        client.publish_tles(example_tles())
        if sun is not None:
            client.publish_sun(*sun)
        resp = client.call(request)
        print(f"{name}: code {resp.error_code}: {resp.message}")
        OUT.mkdir(exist_ok=True)
        shutil.copy(resp.record_path, OUT / f"{name}.mcap")
    finally:
        client.close()
        stop_planner(proc)
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    record("repair-3-targets-analytic-sun", example_request(population=60, generations=12, seed=21, algorithm="hega"))
    record("memetic-3-targets-default", example_request(population=60, generations=6, seed=5))
    record("beam-4-targets", example_request(ids=("1", "5", "7", "9"), seed=2, algorithm="beam"))
    s = (0.55, 0.75, 0.36)
    n = math.sqrt(sum(x * x for x in s))
    record("nonrepair-3-targets-sun-vector",
           example_request(ids=("2", "4", "6"), population=200, generations=15, seed=8, method="nonrepair",
                           algorithm="hega"),
           sun=tuple(x / n for x in s))
    record("nonrepair-9-targets-no-feasible-plan",
           example_request(ids=tuple(str(k) for k in range(1, 10)), population=20, generations=2, seed=3,
                           method="nonrepair", algorithm="hega"))
    record("unknown-target", example_request(ids=("1", "77"), generations=2, seed=1))
