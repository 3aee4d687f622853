"""QoS profiles of the planner's graph names (spec/ROS.md)."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy


def _reliable(depth: int, durability: DurabilityPolicy) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=durability, liveliness=LivelinessPolicy.AUTOMATIC)


#: targets/tle, impulse_schedule, trajectory: late joiners still get the last batch.
LATCHED = _reliable(10, DurabilityPolicy.TRANSIENT_LOCAL)



def tle_input(depth: int) -> QoSProfile:
    """The planner's own targets/tle subscription: LATCHED (it matches every LATCHED publisher)
    with a deeper reader queue (parameter tle_queue_depth). A reliable reader acknowledges a
    message once it is in this queue, not once the node has taken it; a burst of up to `depth`
    messages waits there whole while the node takes them, past it DDS drops the oldest not yet
    taken. The queue holds at most `depth` messages (memory: depth x the largest message)."""
    return _reliable(depth, DurabilityPolicy.TRANSIENT_LOCAL)


#: sun_vector: a stream; the newest sample is what counts.
STREAM = _reliable(10, DurabilityPolicy.VOLATILE)

#: plan_inspection service and action services: deep queues, so that a burst of calls is queued
#: and answered (one plan runs, the rest get BUSY) instead of overflowing the default depth of 10
SERVICE = _reliable(1000, DurabilityPolicy.VOLATILE)
