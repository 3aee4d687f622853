"""One MCAP file per plan request, written as rosbag2 (Jazzy) writes them: profile ``ros2``, schema
encoding ``ros2msg`` with the complete nested definitions (the type's .msg text, then for every
type it uses: a line of 80 '=', ``MSG: package/Type`` and that type's text), message encoding
``cdr`` from ``rclpy.serialization.serialize_message``, fully qualified topic names, channel
metadata ``offered_qos_profiles`` (Jazzy's string form) and ``topic_type_hash`` (RIHS01_...), and
a ``rosbag2`` metadata record with ``ROS_DISTRO``. A second metadata record, ``msfi``, says how
the run's kernels were compiled (for replay on another machine).

**Killed runs.** Records are written unchunked, and after every message the file ends in a valid
DataEnd + Footer + magic (an unindexed MCAP); the next message overwrites that tail. The records
and the tail go to the file in one ``pwrite``, so a process killed at any point leaves a file that
the standard readers (``mcap.reader.make_reader(f).iter_messages()``, the ``mcap`` CLI, rosbags)
read in full, up to the last completed message. ``close()`` (called on every path) replaces the
tail with the summary (schemas, channels, statistics, metadata index).

**A log never costs the plan.** Any OSError (a full disk, a vanished directory) stops the recording
and is kept in ``error``; ``write`` and ``close`` never raise it. The node answers the request and
says in the response message that the log failed and why.
"""
from __future__ import annotations

import json
import os
import re
import threading
import time
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from mcap.data_stream import RecordBuilder
from mcap.records import DataEnd, Footer
from mcap.writer import CompressionType, Writer
from rclpy.duration import Duration
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message

SEPARATOR = "=" * 80
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
               "uint32", "int64", "uint64", "string", "wstring"}
_PART = {"Request": ("srv", 0), "Response": ("srv", 1), "Goal": ("action", 0), "Result": ("action", 1),
         "Feedback": ("action", 2)}
MAGIC = b"\x89MCAP0\r\n"
ROS_DISTRO = "jazzy"


def ros_type_name(msg) -> str:
    """'package/msg/Type' (or .../srv/Service_Request, .../action/Action_Feedback) of a message."""
    module = type(msg).__module__.split(".")
    return f"{module[0]}/{module[1]}/{type(msg).__name__}"


def _interface_file(type_name: str) -> tuple[Path, int | None]:
    """(file of the type's definition, part index in a .srv/.action or None for a .msg)."""
    pkg, kind, name = type_name.split("/")
    share = Path(get_package_share_directory(pkg))
    if kind == "msg":
        return share / "msg" / f"{name}.msg", None
    base, _, part = name.rpartition("_")
    folder, index = _PART[part]
    return share / folder / f"{base}.{folder}", index


def _definition_text(type_name: str) -> str:
    path, index = _interface_file(type_name)
    text = path.read_text()
    if index is None:
        return text
    parts = re.split(r"^---\s*$", text, flags=re.M)
    return parts[index].strip("\n") + "\n"


def type_hash(type_name: str) -> str:
    """The type's RIHS01 hash, from the type description that rosidl installs beside its file."""
    path, _ = _interface_file(type_name)
    try:
        desc = json.loads(path.with_suffix(".json").read_text())
    except (OSError, ValueError):
        return ""
    for entry in desc.get("type_hashes", ()):
        if entry.get("type_name") == type_name:
            return entry.get("hash_string", "")
    return ""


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


_INFINITE = (9223372036, 854775807)                         # RMW_DURATION_INFINITE as {sec, nsec}
_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all"}
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 4: "best_available"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 4: "best_available"}
_LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 5: "best_available"}


def qos_yaml(qos: QoSProfile) -> str:
    """offered_qos_profiles as rosbag2 Jazzy stores it: one profile, policies by name (metadata
    version 9), durations as {sec, nsec}, an unset (0) duration as RMW_DURATION_INFINITE."""
    def dur(d: Duration) -> str:
        ns = d.nanoseconds
        sec, nsec = _INFINITE if ns <= 0 else (ns // 1_000_000_000, ns % 1_000_000_000)
        return f"\n    sec: {sec}\n    nsec: {nsec}"
    return (f"- history: {_HISTORY.get(int(qos.history), 'unknown')}\n  depth: {qos.depth}\n"
            f"  reliability: {_RELIABILITY.get(int(qos.reliability), 'unknown')}\n"
            f"  durability: {_DURABILITY.get(int(qos.durability), 'unknown')}\n"
            f"  deadline:{dur(qos.deadline)}\n  lifespan:{dur(qos.lifespan)}\n"
            f"  liveliness: {_LIVELINESS.get(int(qos.liveliness), 'unknown')}\n"
            f"  liveliness_lease_duration:{dur(qos.liveliness_lease_duration)}\n"
            f"  avoid_ros_namespace_conventions: {'true' if qos.avoid_ros_namespace_conventions else 'false'}\n")


def _valid_tail() -> bytes:
    """DataEnd + Footer (no summary) + magic: what makes the bytes before it a complete MCAP file."""
    b = RecordBuilder()
    DataEnd(0).write(b)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
    return b.end() + MAGIC


class _CommitFile:
    """The stream given to mcap's Writer: collects what it writes and puts it in the file, with a
    valid tail after it, in one pwrite per commit(); the tail is overwritten by the next commit."""

    def __init__(self, path: Path):
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.pos = 0                              # bytes committed (the tail not counted)
        self.buf = bytearray()

    def write(self, data) -> int:
        self.buf += data
        return len(data)

    def tell(self) -> int:
        return self.pos + len(self.buf)

    def flush(self) -> None:
        pass

    def commit(self, tail: bytes = b"") -> None:
        data = bytes(self.buf) + tail
        done = 0
        while done < len(data):
            done += os.pwrite(self.fd, memoryview(data)[done:], self.pos + done)
        self.pos += len(self.buf)
        self.buf.clear()

    def finish(self) -> None:
        self.commit()
        os.ftruncate(self.fd, self.pos)

    def close(self) -> None:
        os.close(self.fd)


class RunRecorder:
    """Writes one run's messages; thread-safe; never raises OSError after construction (see the
    module docstring); close() is idempotent. ``kernels``: the ``msfi`` metadata record."""

    TAIL = _valid_tail()

    def __init__(self, path: Path, kernels: dict[str, str] | None = None):
        self.path = Path(path)
        self.error: OSError | None = None
        self.closed = False
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq = 0
        self._lock = threading.Lock()
        self._file = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = _CommitFile(self.path)
            self._writer = Writer(self._file, chunk_size=1 << 20, compression=CompressionType.NONE,
                                  use_chunking=False)
            self._writer.start(profile="ros2", library="msfi_ros")
            self._writer.add_metadata("rosbag2", {"ROS_DISTRO": ROS_DISTRO})
            if kernels:
                self._writer.add_metadata("msfi", dict(kernels))
            self._file.commit(self.TAIL)
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        if self.error is None:
            self.error = exc
        self.closed = True
        if self._file is not None:
            try:                          # what was committed stays a readable file
                if self._file.pos == 0:
                    raise OSError("nothing committed")
                os.pwrite(self._file.fd, self.TAIL, self._file.pos)
                os.ftruncate(self._file.fd, self._file.pos + len(self.TAIL))
            except OSError:
                pass
            try:
                self._file.close()
            except OSError:
                pass

    def write(self, topic: str, msg, qos: QoSProfile, stamp_ns: int | None = None) -> None:
        with self._lock:
            if self.closed:
                return
            type_name = ros_type_name(msg)
            try:
                if type_name not in self._schemas:
                    self._schemas[type_name] = self._writer.register_schema(
                        name=type_name, encoding="ros2msg", data=full_definition(type_name).encode())
                if topic not in self._channels:
                    self._channels[topic] = self._writer.register_channel(
                        topic=topic, message_encoding="cdr", schema_id=self._schemas[type_name],
                        metadata={"offered_qos_profiles": qos_yaml(qos), "topic_type_hash": type_hash(type_name)})
                now = stamp_ns if stamp_ns is not None else time.time_ns()
                self._seq += 1
                self._writer.add_message(self._channels[topic], log_time=now, data=serialize_message(msg),
                                         publish_time=now, sequence=self._seq)
                self._file.commit(self.TAIL)
            except OSError as exc:
                self._fail(exc)

    def close(self) -> None:
        with self._lock:
            if self.closed:
                return
            self.closed = True
            try:
                self._writer.finish()
                self._file.finish()
            except OSError as exc:
                if self.error is None:
                    self.error = exc
                try:                      # keep what was written readable: the small tail again
                    self._file.buf.clear()
                    self._file.commit(self.TAIL)
                    os.ftruncate(self._file.fd, self._file.pos + len(self.TAIL))
                except OSError:
                    pass
            finally:
                try:
                    self._file.close()
                except OSError:
                    pass
