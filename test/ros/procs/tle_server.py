"""Test process 1: latches a TargetTleArray on targets/tle and serves a trivial plan_inspection."""
import sys

import rclpy
from rclpy.node import Node

from msfi_msgs.msg import TargetTle, TargetTleArray
from msfi_msgs.srv import PlanInspection
from msfi_ros.qos import LATCHED

ISS = (
    "1 25544U 98067A   21212.50000000  .00001264  00000-0  31595-4 0  9993",
    "2 25544  51.6437 184.2465 0001431 303.8130 176.8567 15.48786391295755",
)


class Server(Node):
    def __init__(self):
        super().__init__("test_tle_server")
        self.pub = self.create_publisher(TargetTleArray, "targets/tle", LATCHED)
        msg = TargetTleArray()
        msg.header.frame_id = "gcrf"
        msg.targets = [TargetTle(id="25544", name="ISS (ZARYA)", line1=ISS[0], line2=ISS[1]),
                       TargetTle(id="x-1", name="second", line1=ISS[0], line2=ISS[1])]
        self.pub.publish(msg)
        self.create_service(PlanInspection, "plan_inspection", self.on_plan)

    def on_plan(self, request, response):
        response.error_code = PlanInspection.Response.SUCCESS
        response.message = "ids=" + ",".join(request.target_ids)
        response.schedule.sequence = list(request.target_ids)
        response.record_path = "/dev/null"
        return response


def main():
    rclpy.init()
    node = Server()
    print("SERVER READY", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
