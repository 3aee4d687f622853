"""Replay a recorded planner run against a running planner (``msfi-replay RUN.mcap``): republish the
run's catalogue and sun vector, send its request again (the log holds the effective seed; a request
that left the dynamics model to the node asks for the one its recorded plan states) and compare the
new schedule with the recorded one. Exit 0: the same plan; 1: a different plan or
response; 2: a bad log or no planner."""
from __future__ import annotations

import argparse
import math
import sys
import time

import rclpy
from geometry_msgs.msg import Vector3Stamped
from mcap.exceptions import McapError
from rclpy.node import Node

from msfi_msgs.msg import TargetTleArray
from msfi_msgs.srv import PlanInspection

from .mcap_log import kernels, last, read_log
from .qos import LATCHED, STREAM


def compare_schedules(a, b, time_tol_s=1e-3, dv_tol=1e-6) -> list[str]:
    """Differences between two ImpulseSchedules (empty: the same plan)."""
    diffs = []
    if list(a.sequence) != list(b.sequence):
        diffs.append(f"sequence {list(a.sequence)} != {list(b.sequence)}")
    if len(a.impulses) != len(b.impulses):
        diffs.append(f"{len(a.impulses)} impulses != {len(b.impulses)}")
    for k, (x, y) in enumerate(zip(a.impulses, b.impulses)):
        dt = abs((x.stamp.sec - y.stamp.sec) + (x.stamp.nanosec - y.stamp.nanosec) * 1e-9)
        ddv = math.dist((x.delta_v.x, x.delta_v.y, x.delta_v.z), (y.delta_v.x, y.delta_v.y, y.delta_v.z))
        if x.target_id != y.target_id or x.index != y.index or dt > time_tol_s or ddv > dv_tol:
            diffs.append(f"impulse {k}: {x.target_id}/{x.index} at {x.stamp.sec} dv {ddv:.3g} m/s apart")
    if abs(a.total_delta_v - b.total_delta_v) > dv_tol * max(1.0, len(a.impulses)):
        diffs.append(f"total dv {a.total_delta_v:.6f} != {b.total_delta_v:.6f}")
    if a.feasible != b.feasible or a.verified != b.verified:
        diffs.append("feasible/verified flags differ")
    return diffs


#: the model of a recorded plan whose schedule has no `dynamics` (a log written before the field was
#: appended): the node's default for TLE catalogues of every version since then up to 0.4
BEFORE_THE_FIELD = "j2"


def pin_dynamics(request, recorded) -> None:
    """A request that left its dynamics to the node ("") asks for the model its recorded plan was
    made in (the schedule's `dynamics`; BEFORE_THE_FIELD when the log predates it): a log of a
    version whose default was another model replays as it was recorded."""
    if hasattr(request, "settings") and not request.settings.dynamics:
        request.settings.dynamics = recorded.schedule.dynamics or BEFORE_THE_FIELD


def replay(path, timeout: float = 300.0, node_name: str = "msfi_replay"):
    """Returns (ok, text)."""
    msgs = read_log(path)
    compiled = kernels(path).get("numba_cpu_name", "host")
    request = last(msgs, "plan_inspection/request")
    recorded = last(msgs, "plan_inspection/response")
    if request is None or recorded is None:
        raise ValueError(f"{path}: no recorded request/response")
    catalogue = last(msgs, "targets/tle")
    sun = last(msgs, "sun_vector")
    node = Node(node_name)
    try:
        if catalogue is not None:
            node.create_publisher(TargetTleArray, "targets/tle", LATCHED).publish(catalogue)
        sun_pub = node.create_publisher(Vector3Stamped, "sun_vector", STREAM)
        client = node.create_client(PlanInspection, "plan_inspection")
        if not client.wait_for_service(timeout_sec=30.0):
            raise RuntimeError("no plan_inspection service: is the planner running?")
        recorded_sun_source = "anchored" in recorded.message
        if sun is not None and recorded_sun_source:
            deadline = time.monotonic() + 5.0
            while sun_pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            sun_pub.publish(sun)
        time.sleep(1.0)                          # let the planner take the catalogue and sun
        pin_dynamics(request, recorded)
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
        if not future.done():
            raise RuntimeError("the planner did not answer in time")
        new = future.result()
        diffs = []
        if new.error_code != recorded.error_code:
            diffs.append(f"error code {new.error_code} != recorded {recorded.error_code}")
        diffs += compare_schedules(recorded.schedule, new.schedule)
        if len(recorded.schedules) > 1 or len(new.schedules) > 1:       # a campaign: every servicer's
            if len(recorded.schedules) != len(new.schedules):
                diffs.append(f"{len(new.schedules)} servicer schedules != recorded {len(recorded.schedules)}")
            for a, b in zip(recorded.schedules, new.schedules):
                diffs += [f"servicer {a.servicer_id}: {d}" for d in compare_schedules(a, b)]
        note = ("" if compiled == "generic" else
                "note: the log was recorded with kernels compiled for its host CPU: the same plan is "
                "expected only on the same CPU model (portable_kernels makes logs portable)\n")
        text = (f"recorded: {recorded.message}\nreplayed: {new.message}\nnew log: {new.record_path}\n" + note +
                ("same plan" if not diffs else "DIFFERENT:\n  " + "\n  ".join(diffs)))
        return not diffs, text
    finally:
        node.destroy_node()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="msfi-replay", description=__doc__.splitlines()[0])
    ap.add_argument("log", help="a run log (MCAP) written by the planner")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds to wait for the new plan")
    args, ros_args = ap.parse_known_args(argv)
    rclpy.init(args=ros_args)
    try:
        ok, text = replay(args.log, args.timeout)
        print(text)
        return 0 if ok else 1
    except (OSError, ValueError, RuntimeError, McapError) as exc:
        print(f"msfi-replay: {args.log}: {exc}", file=sys.stderr)
        return 2
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
