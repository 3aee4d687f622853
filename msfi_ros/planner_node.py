"""The planner node ``msfi_planner`` (executable ``planner``)."""
from __future__ import annotations

import sys

import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.executors import ExternalShutdownException
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

from msfi_msgs.msg import TargetTleArray

from .qos import LATCHED, STREAM


class PlannerNode(Node):
    """Keeps the target catalogue and the latest sun vector."""

    def __init__(self) -> None:
        super().__init__("msfi_planner")
        self.declare_parameter(
            "record_directory", "~/.ros/msfi_runs",
            ParameterDescriptor(description="Directory of the MCAP file written for every plan request"),
        )
        self.declare_parameter(
            "trajectory_step", 60.0,
            ParameterDescriptor(
                description="Time step of the published trajectory samples [s]",
                floating_point_range=[FloatingPointRange(from_value=1.0, to_value=3600.0)],
            ),
        )
        self.declare_parameter(
            "workers", 0,
            ParameterDescriptor(
                description="Optimiser worker processes; 0 = one per core",
                integer_range=[IntegerRange(from_value=0, to_value=256, step=1)],
            ),
        )
        self.catalogue: dict[str, object] = {}
        self.sun_vector: Vector3Stamped | None = None
        self.create_subscription(TargetTleArray, "targets/tle", self._on_tles, LATCHED)
        self.create_subscription(Vector3Stamped, "sun_vector", self._on_sun, STREAM)
        # "ready" is said from inside the executor, once the node is really serving.
        self._ready_timer = self.create_timer(0.0, self._say_ready)

    def _say_ready(self) -> None:
        self._ready_timer.cancel()
        self.destroy_timer(self._ready_timer)
        self.get_logger().info("msfi_planner ready")

    def _on_tles(self, msg: TargetTleArray) -> None:
        for target in msg.targets:
            self.catalogue[target.id] = target
        self.get_logger().info(
            f"catalogue: {len(msg.targets)} TLEs received, {len(self.catalogue)} targets known"
        )

    def _on_sun(self, msg: Vector3Stamped) -> None:
        self.sun_vector = msg


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM; a signal at any point, start-up included, exits with 0."""
    rclpy.init(args=args)
    node = None
    try:
        node = PlannerNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
