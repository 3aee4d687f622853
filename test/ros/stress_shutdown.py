"""Shutdown stress (scripts/stress.sh N; not part of the default suite): N cycles of start / plan
(service) / SIGINT, then N cycles of start / plan (action) / SIGTERM mid-plan. Every planner must
exit with 0, and every goal interrupted by SIGTERM must end CANCELED with a finished log.
Prints one line per cycle and a closing 'N passed, M failed' line; exit 0 iff none failed."""
from __future__ import annotations

import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # conftest

from ros_client import Client, example_request, example_tles, start_planner  # noqa: E402

from msfi_msgs.action import PlanInspection as PlanAction  # noqa: E402
from msfi_ros.mcap_log import read_log  # noqa: E402

STATUS_CANCELED = 5


def _finish(proc, client):
    client.close()
    try:
        code = proc.wait(timeout=60)
    except Exception:                 # noqa: BLE001 - a hang is a failure, then cleaned up
        proc.kill()
        proc.wait()
        return None, "did not exit within 60 s of the signal"
    return code, proc.stdout.read()


def service_then_sigint(k: int, rec: Path) -> str | None:
    proc, env, _ = start_planner(rec)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    client.publish_tles(example_tles())
    resp = client.call(example_request(generations=5, seed=k), timeout=120)
    if resp.error_code not in (0, 4):
        problem = f"plan answered {resp.error_code}: {resp.message}"
    else:
        problem = None
    proc.send_signal(signal.SIGINT)
    code, out = _finish(proc, client)
    if code != 0:
        return f"exit {code}: {out[-400:]}"
    return problem


def action_then_sigterm(k: int, rec: Path) -> str | None:
    proc, env, _ = start_planner(rec)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    client.publish_tles(example_tles())
    req = example_request(generations=100000, seed=k)
    goal = PlanAction.Goal(servicer=req.servicer, target_ids=req.target_ids, settings=req.settings)
    fbs = []
    fut = client.act.send_goal_async(goal, feedback_callback=lambda m: fbs.append(m))
    problem = None
    if not client.spin_until(fut.done, 30) or not fut.result().accepted:
        problem = "goal not accepted"
    else:
        res = fut.result().get_result_async()
        client.spin_until(lambda: len(fbs) >= 1, 120)
        proc.send_signal(signal.SIGTERM)
        if not client.spin_until(res.done, 60):
            problem = "no result after SIGTERM"
        elif res.result().status != STATUS_CANCELED:
            problem = f"goal status {res.result().status}, not CANCELED"
    code, out = _finish(proc, client)
    if code != 0:
        return f"exit {code}: {out[-400:]}"
    logs = list(rec.glob("*.mcap"))
    if problem is None and (len(logs) != 1 or
                            not any(t.endswith("plan_inspection/response") for t, _, _ in read_log(logs[0]))):
        problem = "the run log has no response"
    return problem


def main(argv) -> int:
    n = int(argv[1]) if len(argv) > 1 else 50
    passed = failed = 0
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        for kind, fn in (("start/plan/SIGINT", service_then_sigint), ("start/plan/SIGTERM", action_then_sigterm)):
            for k in range(n):
                rec = Path(tmp) / f"{fn.__name__}-{k}"
                try:
                    problem = fn(k, rec)
                except Exception as exc:          # noqa: BLE001 - counted, reported, the loop goes on
                    problem = f"{type(exc).__name__}: {exc}"
                if problem is None:
                    passed += 1
                else:
                    failed += 1
                print(f"{kind} cycle {k + 1}/{n}: {'ok' if problem is None else 'FAILED: ' + problem}", flush=True)
    print(f"stress: {2 * n} cycles in {time.monotonic() - t0:.0f} s")
    print(f"{passed} passed, {failed} failed")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
