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


#: the fields appended to the end of PlannerSettings (msg/PlannerSettings.msg), in order: `algorithm`
#: and `dynamics` (strings), then `standoff` and `keep_out` (float64); PlannerSettings is the last
#: field of the plan request and of the action goal, so the same fields end those too. A message
#: recorded before some of them lacks them, and reads as if they held their empty values.
APPENDED_FIELDS = ("string", "string", "float64", "float64")
APPENDED = {"msfi_msgs/srv/PlanInspection_Request": APPENDED_FIELDS,
            "msfi_msgs/action/PlanInspection_Goal": APPENDED_FIELDS,
            "msfi_msgs/msg/PlannerSettings": APPENDED_FIELDS}


def _completed(data: bytes, fields) -> bytes:
    """data (CDR, after its 4-byte header) with the empty values of fields appended: a string as
    length 1 and its NUL (4-byte aligned), a float64 as 8 zero bytes (8-byte aligned)."""
    padded = bytearray(data)
    for kind in fields:
        align = 4 if kind == "string" else 8
        padded += b"\x00" * ((-(len(padded) - 4)) % align)     # alignment counts after the header
        padded += b"\x01\x00\x00\x00\x00" if kind == "string" else b"\x00" * 8
    return bytes(padded)


def _decode(data: bytes, cls, type_name: str):
    """deserialize_message; for a type of APPENDED recorded before some of its new fields, the
    bytes completed with the empty values of as many as it lacks (fewest first)."""
    try:
        return deserialize_message(data, cls)
    except Exception:                       # noqa: BLE001 - rclpy raises its RMWError
        fields = APPENDED.get(type_name)
        if not fields:
            raise
        for k in range(1, len(fields) + 1):
            try:
                return deserialize_message(_completed(data, fields[len(fields) - k:]), cls)
            except Exception:               # noqa: BLE001
                if k == len(fields):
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
