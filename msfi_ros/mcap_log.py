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


def read_log(path):
    """[(topic, message, log_time_ns)] of a run log, in file order."""
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            cls = message_class(schema.name)
            out.append((channel.topic, deserialize_message(message.data, cls), message.log_time))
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
