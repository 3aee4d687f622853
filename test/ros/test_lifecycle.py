"""The managed node (executable planner_lifecycle, msfi_ros/lifecycle.py) driven through the
lifecycle_msgs services: a configure that fails on an unwritable record directory and succeeds once
it is fixed, activate, a plan, a deactivate requested mid-plan (the plan is answered CANCELED
before the transition ends), activate again, cleanup, shutdown, and a clean exit on SIGINT."""
import time
from pathlib import Path

import rclpy
from ament_index_python.packages import get_package_prefix
from conftest import ros_environment, start_process, wait_for_line
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from ros_client import J2, example_request, example_tles, stop_planner

from msfi_msgs.msg import TargetTle, TargetTleArray
from msfi_msgs.srv import PlanInspection
from msfi_ros.qos import LATCHED, SERVICE

CODES = PlanInspection.Response


class _Lifecycle:
    def __init__(self, domain_id: int):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node("lifecycle_test", context=self.ctx)
        self.exec = SingleThreadedExecutor(context=self.ctx)
        self.exec.add_node(self.node)
        self.change = self.node.create_client(ChangeState, "/msfi_planner/change_state")
        self.get = self.node.create_client(GetState, "/msfi_planner/get_state")
        self.params = self.node.create_client(SetParameters, "/msfi_planner/set_parameters")
        self.plan = self.node.create_client(PlanInspection, "plan_inspection", qos_profile=SERVICE)
        self.tles = self.node.create_publisher(TargetTleArray, "targets/tle", LATCHED)
        assert self.change.wait_for_service(timeout_sec=30.0) and self.get.wait_for_service(timeout_sec=30.0)

    def wait(self, fut, timeout=120.0):
        end = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < end:
            self.exec.spin_once(timeout_sec=0.05)
        assert fut.done(), "no answer"
        return fut.result()

    def state(self) -> int:
        return self.wait(self.get.call_async(GetState.Request())).current_state.id

    def transition(self, tid: int, timeout=300.0):
        t0 = time.monotonic()
        ok = self.wait(self.change.call_async(ChangeState.Request(transition=Transition(id=tid))), timeout).success
        return ok, time.monotonic() - t0

    def set_text(self, name, value):
        p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value))
        return self.wait(self.params.call_async(SetParameters.Request(parameters=[p]))).results[0].successful

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def test_every_transition_through_the_lifecycle_services(tmp_path):
    env = ros_environment()
    prefix = Path(get_package_prefix("msfi_ros"))
    proc = start_process([str(prefix / "lib" / "msfi_ros" / "planner_lifecycle"), "--ros-args", "--params-file",
                          str(prefix / "share" / "msfi_ros" / "config" / "planner.yaml"),
                          "-p", "record_directory:=/proc/msfi-not-writable", *J2], env)
    wait_for_line(proc, "msfi_planner ready (lifecycle: unconfigured)", timeout=60)
    lc = _Lifecycle(int(env["ROS_DOMAIN_ID"]))
    try:
        assert lc.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert not lc.plan.wait_for_service(timeout_sec=1.0)                   # nothing offered yet
        ok, _ = lc.transition(Transition.TRANSITION_CONFIGURE)
        assert not ok and lc.state() == State.PRIMARY_STATE_UNCONFIGURED         # the record directory
        assert lc.set_text("record_directory", str(tmp_path))
        ok, configure_s = lc.transition(Transition.TRANSITION_CONFIGURE)
        assert ok and lc.state() == State.PRIMARY_STATE_INACTIVE
        assert lc.plan.wait_for_service(timeout_sec=10.0)
        lc.tles.publish(TargetTleArray(targets=[TargetTle(id=i, name=n, line1=a, line2=b)
                                                for i, n, a, b in example_tles()]))
        inactive = lc.wait(lc.plan.call_async(example_request(generations=2)))
        assert inactive.error_code == CODES.BUSY and "not active" in inactive.message
        ok, activate_s = lc.transition(Transition.TRANSITION_ACTIVATE)
        assert ok and lc.state() == State.PRIMARY_STATE_ACTIVE
        resp = lc.wait(lc.plan.call_async(example_request(population=40, generations=4, seed=5, algorithm="hega")))
        assert resp.error_code == CODES.SUCCESS and resp.schedule.verified, resp.message
        # a deactivate in the middle of a plan: the plan is answered first
        long = lc.plan.call_async(example_request(population=400, generations=400, seed=6))
        lc.exec.spin_once(timeout_sec=3.0)
        time.sleep(3.0)
        ok, _ = lc.transition(Transition.TRANSITION_DEACTIVATE)
        assert ok and long.done(), "the deactivate returned before the running plan was answered"
        assert long.result().error_code == CODES.CANCELED and len(long.result().schedule.impulses) == 6
        assert lc.state() == State.PRIMARY_STATE_INACTIVE
        ok, _ = lc.transition(Transition.TRANSITION_ACTIVATE)
        again = lc.wait(lc.plan.call_async(example_request(population=40, generations=4, seed=7, algorithm="hega")))
        assert ok and again.error_code == CODES.SUCCESS, again.message
        assert lc.transition(Transition.TRANSITION_DEACTIVATE)[0]
        assert lc.transition(Transition.TRANSITION_CLEANUP)[0] and lc.state() == State.PRIMARY_STATE_UNCONFIGURED
        end = time.monotonic() + 10.0
        while lc.plan.service_is_ready() and time.monotonic() < end:
            lc.exec.spin_once(timeout_sec=0.1)
        assert not lc.plan.service_is_ready()                                    # the service is gone
        assert lc.transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)[0]
        assert lc.state() == State.PRIMARY_STATE_FINALIZED
        print(f"configure {configure_s:.1f} s, activate {activate_s * 1000:.0f} ms")
    finally:
        lc.close()
        code, out = stop_planner(proc)
    assert code == 0, out[-3000:]
    assert "Traceback" not in out
    assert "configured in" in out and "active in" in out
