"""Test process 2, started after process 1 published: receives the latched TLEs, calls the service.

Prints one JSON line with what it received and exits 0, or exits 1 on a timeout.
"""
import json
import sys
import time

import rclpy
from rclpy.node import Node

from msfi_msgs.msg import TargetTleArray
from msfi_msgs.srv import PlanInspection
from msfi_ros.qos import LATCHED


def main():
    rclpy.init()
    node = Node("test_tle_client")
    got = []
    node.create_subscription(TargetTleArray, "targets/tle", got.append, LATCHED)
    client = node.create_client(PlanInspection, "plan_inspection")
    deadline = time.monotonic() + 20.0
    while not got and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    if not got or not client.wait_for_service(timeout_sec=max(0.1, deadline - time.monotonic())):
        print(json.dumps({"error": "timeout", "tle_batches": len(got)}), flush=True)
        return 1
    request = PlanInspection.Request()
    request.target_ids = [t.id for t in got[0].targets]
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=max(0.1, deadline - time.monotonic()))
    if not future.done():
        print(json.dumps({"error": "service timeout"}), flush=True)
        return 1
    response = future.result()
    print(json.dumps({
        "ids": [t.id for t in got[0].targets],
        "line1": got[0].targets[0].line1,
        "error_code": response.error_code,
        "message": response.message,
        "sequence": list(response.schedule.sequence),
    }), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
