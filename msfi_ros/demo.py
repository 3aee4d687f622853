"""The main job (``scripts/run.sh``): start the planner, publish the paper's example-2 targets as
TLEs and a sun vector, call ``plan_inspection`` with a modest budget, print the schedule with the
MCAP path, and shut everything down cleanly.

The TLEs are made from Table 4's elements at the epoch, read as SGP4 mean elements (TEME, zero
drag terms). So the targets differ from the two-body scenario (msfi_core/data/paper_example2.json):
SGP4 adds J2 and higher zonal terms (secular drift of node and argument of latitude, short-period
terms of a few km), its elements are mean rather than osculating, and TEME differs from GCRF by
about 0.3 deg in 2021. Plans for the two are therefore not the same.
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from msfi_core.astro.timescales import MissionClock
from msfi_core.model.scenario import builtin_scenario


def example_targets():
    """The paper's example 2 (its servicer) and the TLE demo's targets as (id, name, line1, line2)."""
    demo = builtin_scenario("tle_demo")
    return builtin_scenario("paper_example2"), [(t.id, t.name, t.tle[0], t.tle[1]) for t in demo.targets]


def print_table(resp) -> None:
    from .convert import time_to_iso
    s = resp.schedule
    print(f"\n{'#':>2} {'target':>6} {'impulse UTC':>26} {'k':>1} {'dv x m/s':>10} {'dv y m/s':>10} "
          f"{'dv z m/s':>10} {'|dv| m/s':>9}")
    for k, imp in enumerate(s.impulses, start=1):
        v = imp.delta_v
        print(f"{k:>2} {imp.target_id:>6} {time_to_iso(imp.stamp):>26} {imp.index:>1} {v.x:>10.2f} {v.y:>10.2f} "
              f"{v.z:>10.2f} {math.sqrt(v.x ** 2 + v.y ** 2 + v.z ** 2):>9.2f}")
    print(f"\n{'target':>6} {'flyby UTC':>26} {'ASL deg':>8} {'rel km/s':>9} {'min perigee km':>15} {'repaired':>8}")
    for f in s.flybys:
        print(f"{f.target_id:>6} {time_to_iso(f.stamp):>26} {math.degrees(f.sun_exclusion_angle):>8.2f} "
              f"{f.relative_speed / 1000:>9.3f} {f.min_perigee_altitude / 1000:>15.1f} {str(f.repaired):>8}")
    print(f"\nsequence {','.join(s.sequence)}; total dv {s.total_delta_v:.2f} m/s; propellant "
          f"{s.propellant_mass:.2f} kg; mission {s.mission_duration / 3600:.2f} h; feasible {s.feasible}; "
          f"verified {s.verified}; trajectory poses {len(resp.trajectory.poses)}")
    for v in s.violations:
        print(f"  violation: {v}")
    print(f"run log (MCAP): {resp.record_path}\nplanner: {resp.message}")


def _publish_inputs(node, sc, targets) -> None:
    """The catalogue (latched) and the sun vector at the epoch, as a ground segment would publish them."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped

    from msfi_core.astro.sun import sun_direction
    from msfi_msgs.msg import TargetTle, TargetTleArray

    from .convert import iso_to_time
    from .qos import LATCHED, STREAM
    msg = TargetTleArray()
    msg.header.frame_id = "gcrf"
    msg.targets = [TargetTle(id=i, name=n, line1=l1, line2=l2) for i, n, l1, l2 in targets]
    node.create_publisher(TargetTleArray, "targets/tle", LATCHED).publish(msg)
    print(f"published {len(targets)} TLEs (paper Table 4 at {sc.epoch}):")
    for i, n, l1, l2 in targets:
        print(f"  {i}: {l1}\n     {l2}")
    sun = Vector3Stamped()
    sun.header.stamp = iso_to_time(sc.epoch)
    sun.header.frame_id = "gcrf"
    s = sun_direction(*MissionClock.from_iso(sc.epoch).tt(0.0))
    sun.vector.x, sun.vector.y, sun.vector.z = (float(x) for x in s)
    sun_pub = node.create_publisher(Vector3Stamped, "sun_vector", STREAM)
    deadline = time.monotonic() + 10
    while sun_pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    sun_pub.publish(sun)
    time.sleep(1.0)


def _request(sc, args):
    """The plan request of the main job: example 2's servicer, every target, the CLI's settings."""
    from msfi_msgs.msg import PlannerSettings, ServicerState
    from msfi_msgs.srv import PlanInspection

    from .convert import iso_to_time
    req = PlanInspection.Request()
    req.servicer = ServicerState(epoch=iso_to_time(sc.epoch), mass=sc.servicer.mass_kg,
                                 specific_impulse=sc.servicer.isp_s)
    r, v = np.asarray(sc.servicer.r0) * 1000.0, np.asarray(sc.servicer.v0) * 1000.0
    req.servicer.position.x, req.servicer.position.y, req.servicer.position.z = (float(x) for x in r)
    req.servicer.velocity.x, req.servicer.velocity.y, req.servicer.velocity.z = (float(x) for x in v)
    req.settings = PlannerSettings(method="repair", population=args.population, generations=args.generations,
                                   seed=args.seed, relative_speed_max=float("nan"), asl_min=float("nan"),
                                   delta_v_max=float("nan"), perigee_altitude_min=float("nan"),
                                   time_limit=args.time_limit, algorithm=args.algorithm)
    return req


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="msfi-demo", description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=600)
    ap.add_argument("--generations", type=int, default=250)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=60.0, help="wall-time limit of the run [s]; 0: none")
    ap.add_argument("--algorithm", default="", help="optimiser (default: the node's parameter, memetic)")
    ap.add_argument("--record-dir", default=os.environ.get("MSFI_RECORD_DIR", str(Path.cwd() / "records")))
    args = ap.parse_args(argv)

    import rclpy
    from ament_index_python.packages import get_package_prefix
    from rclpy.node import Node

    from msfi_msgs.srv import PlanInspection

    sc, targets = example_targets()
    prefix = get_package_prefix("msfi_ros")
    planner = Path(prefix) / "lib" / "msfi_ros" / "planner"
    params = Path(prefix) / "share" / "msfi_ros" / "config" / "planner.yaml"
    log = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen([str(planner), "--ros-args", "--params-file", str(params),
                             "-p", f"record_directory:={args.record_dir}"], stdout=log, stderr=subprocess.STDOUT)
    print(f"started {planner} (pid {proc.pid})")
    rclpy.init()
    node = Node("msfi_demo")
    code = 1
    try:
        client = node.create_client(PlanInspection, "plan_inspection")
        if not client.wait_for_service(timeout_sec=60.0):
            print("the planner's service did not appear", file=sys.stderr)
            return 1
        _publish_inputs(node, sc, targets)
        req = _request(sc, args)
        print(f"calling plan_inspection: 9 targets, algorithm {args.algorithm or 'the node default'}, repair, "
              f"population {args.population}, generations {args.generations}, time limit {args.time_limit:g} s, "
              f"seed {args.seed}")
        t0 = time.monotonic()
        future = client.call_async(req)
        rclpy.spin_until_future_complete(node, future, timeout_sec=600.0)
        if not future.done():
            print("no answer from the planner", file=sys.stderr)
            return 1
        resp = future.result()
        print(f"answer after {time.monotonic() - t0:.1f} s: error_code {resp.error_code}")
        print_table(resp)
        code = 0 if resp.error_code in (PlanInspection.Response.SUCCESS,
                                        PlanInspection.Response.NO_FEASIBLE_PLAN) else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        proc.send_signal(signal.SIGINT)
        try:
            rc = proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
        log.seek(0)
        tail = log.read().strip().splitlines()[-3:]
        print(f"planner stopped with exit code {rc}" + ("" if rc == 0 else "\n" + "\n".join(tail)))
        if rc != 0:
            code = 1
    return code


if __name__ == "__main__":
    sys.exit(main())
