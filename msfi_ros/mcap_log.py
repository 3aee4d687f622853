"""Reading the planner's MCAP run logs back into ROS messages (for replay and tests)."""
from __future__ import annotations

import importlib

from mcap.reader import make_reader
from rclpy.serialization import deserialize_message


def message_class(type_name: str):
    """'pkg/msg/Type', 'pkg/srv/Service_Request', 'pkg/action/Action_Feedback' -> the Python class."""
    pkg, kind, name = type_name.split("/")
    module = importlib.import_module(f"{pkg}.{kind}")
    if kind == "msg":
        return getattr(module, name)
    base, _, part = name.rpartition("_")
    return getattr(getattr(module, base), part)


#: types that gained string fields at their end, and how many: a message recorded before has
#: them missing, and reads as if they were empty (msg/PlannerSettings.msg: `algorithm`, then
#: `dynamics`, the last fields of PlannerSettings, itself the last field of the plan request and
#: of the action goal)
APPENDED_STRINGS = {"msfi_msgs/srv/PlanInspection_Request": 2, "msfi_msgs/action/PlanInspection_Goal": 2,
                    "msfi_msgs/msg/PlannerSettings": 2}


def _decode(data: bytes, cls, type_name: str):
    """deserialize_message; for a type of APPENDED_STRINGS recorded before some of its new fields,
    the bytes completed with as many empty strings as it lacks (CDR: 4-byte aligned length 1 and
    the terminating NUL), fewest first."""
    try:
        return deserialize_message(data, cls)
    except Exception:                       # noqa: BLE001 - rclpy raises its RMWError
        missing = APPENDED_STRINGS.get(type_name)
        if not missing:
            raise
        padded = bytearray(data)
        for k in range(1, missing + 1):
            padded += b"\x00" * ((-(len(padded) - 4)) % 4)      # alignment counts after the 4-byte header
            padded += b"\x01\x00\x00\x00\x00"
            try:
                return deserialize_message(bytes(padded), cls)
            except Exception:               # noqa: BLE001
                if k == missing:
                    raise


def read_log(path):
    """[(topic, message, log_time_ns)] of a run log, in file order."""
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            cls = message_class(schema.name)
            out.append((channel.topic, _decode(message.data, cls, schema.name), message.log_time))
    return out


def same_topic(recorded: str, topic: str) -> bool:
    """Whether a recorded topic name is `topic` (relative, as the node declares it): logs name
    topics fully qualified ('/ns/targets/tle'); logs of earlier versions relative ('targets/tle')."""
    return recorded == topic or recorded.endswith("/" + topic.lstrip("/"))


def last(messages, topic):
    found = [m for t, m, _ in messages if same_topic(t, topic)]
    return found[-1] if found else None


def kernels(path) -> dict:
    """The log's ``msfi`` metadata record (how its kernels were compiled), {} if it has none."""
    with open(path, "rb") as f:
        for record in make_reader(f).iter_metadata():
            if record.name == "msfi":
                return dict(record.metadata)
    return {}
