"""One MCAP file per plan request, written as rosbag2 writes them: profile ``ros2``, schema
encoding ``ros2msg`` with the complete nested definitions (the type's .msg text, then for every
type it uses: a line of 80 '=', ``MSG: package/Type`` and that type's text), message encoding
``cdr`` from ``rclpy.serialization.serialize_message``, channel metadata ``offered_qos_profiles``.

Chunks are small (2 KiB: a few generations of progress) and the file is flushed after every
message, so a process killed hard leaves its
completed chunks readable; ``close()`` (called on every path) writes the summary.
"""
from __future__ import annotations

import re
import threading
import time
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from mcap.writer import CompressionType, Writer
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message

SEPARATOR = "=" * 80
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
               "uint32", "int64", "uint64", "string", "wstring"}
_PART = {"Request": ("srv", 0), "Response": ("srv", 1), "Goal": ("action", 0), "Result": ("action", 1),
         "Feedback": ("action", 2)}


def ros_type_name(msg) -> str:
    """'package/msg/Type' (or .../srv/Service_Request, .../action/Action_Feedback) of a message."""
    module = type(msg).__module__.split(".")
    return f"{module[0]}/{module[1]}/{type(msg).__name__}"


def _definition_text(type_name: str) -> str:
    pkg, kind, name = type_name.split("/")
    share = Path(get_package_share_directory(pkg))
    if kind == "msg":
        return (share / "msg" / f"{name}.msg").read_text()
    base, _, part = name.rpartition("_")
    folder, index = _PART[part]
    text = (share / folder / f"{base}.{folder}").read_text()
    parts = re.split(r"^---\s*$", text, flags=re.M)
    return parts[index].strip("\n") + "\n"


def _dependencies(text: str, pkg: str) -> list[str]:
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue                                           # a constant
        typ = re.sub(r"\[.*\]$", "", tokens[0])
        typ = re.sub(r"<=\d+$", "", typ)
        if typ in _PRIMITIVES:
            continue
        if "/" in typ:
            parts = typ.split("/")
            out.append(f"{parts[0]}/msg/{parts[-1]}")
        else:
            out.append(f"{pkg}/msg/{typ}")
    return out


def full_definition(type_name: str) -> str:
    """The ros2msg schema text of type_name with every nested definition."""
    main = _definition_text(type_name)
    seen, order = set(), []

    def visit(tn, text):
        for dep in _dependencies(text, tn.split("/")[0]):
            if dep not in seen:
                seen.add(dep)
                dep_text = _definition_text(dep)
                order.append((dep, dep_text))
                visit(dep, dep_text)

    visit(type_name, main)
    chunks = [main.rstrip("\n")]
    for dep, text in order:
        pkg, _, name = dep.split("/")
        chunks.append(f"{SEPARATOR}\nMSG: {pkg}/{name}\n{text.rstrip(chr(10))}")
    return "\n".join(chunks) + "\n"


def qos_yaml(qos: QoSProfile) -> str:
    """offered_qos_profiles as rosbag2 stores it (one profile, rmw enum values, durations)."""
    def dur(d):
        ns = d.nanoseconds
        if ns <= 0:
            return "\n    sec: 2147483647\n    nsec: 4294967295"
        return f"\n    sec: {ns // 1_000_000_000}\n    nsec: {ns % 1_000_000_000}"
    return (f"- history: {int(qos.history)}\n  depth: {qos.depth}\n  reliability: {int(qos.reliability)}\n"
            f"  durability: {int(qos.durability)}\n  deadline:{dur(qos.deadline)}\n  lifespan:{dur(qos.lifespan)}\n"
            f"  liveliness: {int(qos.liveliness)}\n  liveliness_lease_duration:{dur(qos.liveliness_lease_duration)}\n"
            f"  avoid_ros_namespace_conventions: {'true' if qos.avoid_ros_namespace_conventions else 'false'}\n")


class RunRecorder:
    """Writes one run's messages; thread-safe; close() is idempotent."""

    def __init__(self, path: Path, chunk_size: int = 2048):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library="msfi_ros")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq = 0
        self._lock = threading.Lock()
        self.closed = False

    def write(self, topic: str, msg, qos: QoSProfile, stamp_ns: int | None = None) -> None:
        with self._lock:
            if self.closed:
                return
            type_name = ros_type_name(msg)
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding="ros2msg", data=full_definition(type_name).encode())
            if topic not in self._channels:
                self._channels[topic] = self._writer.register_channel(
                    topic=topic, message_encoding="cdr", schema_id=self._schemas[type_name],
                    metadata={"offered_qos_profiles": qos_yaml(qos)})
            now = stamp_ns if stamp_ns is not None else time.time_ns()
            self._seq += 1
            self._writer.add_message(self._channels[topic], log_time=now, data=serialize_message(msg),
                                     publish_time=now, sequence=self._seq)
            self._file.flush()

    def close(self) -> None:
        with self._lock:
            if self.closed:
                return
            self.closed = True
            try:
                self._writer.finish()
            finally:
                self._file.close()
