"""Reading the planner's MCAP run logs back into ROS messages (for replay and tests)."""
from __future__ import annotations

import importlib

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message
from rosidl_parser.definition import AbstractNestedType, NamespacedType

from .recorder import full_definition


def message_class(type_name: str):
    """'pkg/msg/Type', 'pkg/srv/Service_Request', 'pkg/action/Action_Feedback' -> the Python class."""
    pkg, kind, name = type_name.split("/")
    module = importlib.import_module(f"{pkg}.{kind}")
    if kind == "msg":
        return getattr(module, name)
    base, _, part = name.rpartition("_")
    return getattr(getattr(module, base), part)


def _class_of(t: NamespacedType):
    return getattr(importlib.import_module(".".join(t.namespaces)), t.name)


def _filled(cls, old):
    """A `cls` message holding the fields of `old` (a message decoded with an older schema) that
    `cls` still has, by name; fields `old` lacks keep their defaults (an appended field reads as
    empty). Nested messages and sequences of them are filled the same way."""
    msg = cls()
    for name, slot in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES):
        if not hasattr(old, name):
            continue
        value = getattr(old, name)
        if isinstance(slot, NamespacedType):
            value = _filled(_class_of(slot), value)
        elif isinstance(slot, AbstractNestedType) and isinstance(slot.value_type, NamespacedType):
            value = [_filled(_class_of(slot.value_type), v) for v in value]
        setattr(msg, name, value)
    return msg


class _Decoder:
    """Decodes each message of a log with the schema the log carries: the installed class when the
    schema is the installed definition (rclpy's deserializer), else mcap_ros2's decoder of the
    recorded text, its fields copied by name into the installed class (_filled). Fields are only
    ever appended (docs/spec/ROS.md), so every log a version of the node wrote reads in full."""

    def __init__(self):
        self._factory = DecoderFactory()
        self._current: dict[int, bool] = {}

    def __call__(self, schema, data: bytes):
        cls = message_class(schema.name)
        current = self._current.get(schema.id)
        if current is None:
            try:
                current = schema.data.decode() == full_definition(schema.name)
            except (OSError, UnicodeDecodeError):
                current = False
            self._current[schema.id] = current
        if current:
            return deserialize_message(data, cls)
        return _filled(cls, self._factory.decoder_for("cdr", schema)(data))


def read_log(path):
    """[(topic, message, log_time_ns)] of a run log, in file order."""
    out = []
    with open(path, "rb") as f:
        reader, decode = make_reader(f), _Decoder()
        for schema, channel, message in reader.iter_messages():
            out.append((channel.topic, decode(schema, message.data), message.log_time))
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
