"""A test-side ROS client (in the pytest process, its own rclpy context) for a planner process."""
from __future__ import annotations

import math
import signal
import time
from pathlib import Path

import numpy as np
import rclpy
from ament_index_python.packages import get_package_prefix
from conftest import ros_environment, start_process, wait_for_line
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Path as PathMsg
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor

from msfi_core.model.scenario import builtin_scenario
from msfi_msgs.action import PlanInspection as PlanAction
from msfi_msgs.msg import ImpulseSchedule, PlannerSettings, ServicerState, TargetTle, TargetTleArray
from msfi_msgs.srv import PlanInspection
from msfi_ros.convert import iso_to_time
from msfi_ros.demo import example_targets
from msfi_ros.qos import LATCHED, STREAM


#: extra node arguments for the tests of the node's plumbing, faults and limits, which are not the
#: model's: plans in j2 (seconds faster than the full model, the TLE default; test_planner_node
#: plans in the default)
J2 = ("-p", "dynamics:=j2")


def start_planner(record_dir: Path, env=None, extra=()):
    env = env or ros_environment()
    prefix = Path(get_package_prefix("msfi_ros"))
    proc = start_process([str(prefix / "lib" / "msfi_ros" / "planner"), "--ros-args", "--params-file",
                          str(prefix / "share" / "msfi_ros" / "config" / "planner.yaml"),
                          "-p", f"record_directory:={record_dir}", *extra], env)
    lines = wait_for_line(proc, "msfi_planner ready", timeout=60)
    return proc, env, lines


def stop_planner(proc, timeout=30):
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=timeout)
    return proc.returncode, out


class Client:
    def __init__(self, domain_id: int, name="test_client"):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.exec = SingleThreadedExecutor(context=self.ctx)
        self.exec.add_node(self.node)
        self.tle_pub = self.node.create_publisher(TargetTleArray, "targets/tle", LATCHED)
        self.sun_pub = self.node.create_publisher(Vector3Stamped, "sun_vector", STREAM)
        self.cli = self.node.create_client(PlanInspection, "plan_inspection")
        self.act = ActionClient(self.node, PlanAction, "plan_inspection")
        self.schedules, self.paths = [], []
        self.node.create_subscription(ImpulseSchedule, "impulse_schedule", self.schedules.append, LATCHED)
        self.node.create_subscription(PathMsg, "trajectory", self.paths.append, LATCHED)
        assert self.cli.wait_for_service(timeout_sec=30.0)
        assert self.act.wait_for_server(timeout_sec=30.0)

    def spin_until(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            self.exec.spin_once(timeout_sec=0.05)
        return predicate()

    def publish_tles(self, targets):
        msg = TargetTleArray()
        msg.header.frame_id = "gcrf"
        msg.targets = [TargetTle(id=i, name=n, line1=a, line2=b) for i, n, a, b in targets]
        self.tle_pub.publish(msg)
        self.spin_until(lambda: False, 0.5)

    def publish_sun(self, x, y, z, stamp=None):
        self.spin_until(lambda: self.sun_pub.get_subscription_count() > 0, 5.0)
        msg = Vector3Stamped()
        msg.header.frame_id = "gcrf"
        if stamp is not None:
            msg.header.stamp = stamp
        msg.vector.x, msg.vector.y, msg.vector.z = x, y, z
        self.sun_pub.publish(msg)
        self.spin_until(lambda: False, 0.3)

    def call(self, request, timeout=300.0):
        fut = self.cli.call_async(request)
        assert self.spin_until(fut.done, timeout), "no answer from the planner"
        return fut.result()

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def example_request(ids=("1", "2", "3"), population=120, generations=40, seed=7, method="repair", algorithm=""):
    sc = builtin_scenario("paper_example2")
    req = PlanInspection.Request()
    req.servicer = ServicerState(epoch=iso_to_time(sc.epoch), mass=0.0, specific_impulse=0.0)
    r, v = np.asarray(sc.servicer.r0) * 1000.0, np.asarray(sc.servicer.v0) * 1000.0
    req.servicer.position.x, req.servicer.position.y, req.servicer.position.z = (float(x) for x in r)
    req.servicer.velocity.x, req.servicer.velocity.y, req.servicer.velocity.z = (float(x) for x in v)
    req.target_ids = list(ids)
    req.settings = PlannerSettings(method=method, population=population, generations=generations, seed=seed,
                                   asl_min=math.nan, relative_speed_max=math.nan, delta_v_max=math.nan,
                                   perigee_altitude_min=math.nan, algorithm=algorithm)
    return req


def extra_servicer(req, **over):
    """A second servicer for a campaign request (issue 22): the request's servicer turned 40 deg
    about z (another plane's node), 1500 kg, 300 s; `over` sets its other fields."""
    c, s = math.cos(math.radians(40.0)), math.sin(math.radians(40.0))
    p, v = req.servicer.position, req.servicer.velocity
    x = ServicerState(mass=1500.0, specific_impulse=300.0)
    x.position.x, x.position.y, x.position.z = c * p.x - s * p.y, s * p.x + c * p.y, p.z
    x.velocity.x, x.velocity.y, x.velocity.z = c * v.x - s * v.y, s * v.x + c * v.y, v.z
    for k, val in over.items():
        setattr(x, k, val)
    return x


def example_tles():
    return example_targets()[1]
