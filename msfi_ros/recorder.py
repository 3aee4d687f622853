"""One MCAP file per plan request, written as rosbag2 (Jazzy) writes them: profile ``ros2``, schema
encoding ``ros2msg`` with the complete nested definitions (the type's .msg text, then for every
type it uses: a line of 80 '=', ``MSG: package/Type`` and that type's text), message encoding
``cdr`` from ``rclpy.serialization.serialize_message``, fully qualified topic names, channel
metadata ``offered_qos_profiles`` (Jazzy's string form) and ``topic_type_hash`` (RIHS01_...), and
a ``rosbag2`` metadata record with ``ROS_DISTRO``. A second metadata record, ``msfi``, says how
the run's kernels were compiled (for replay on another machine).

**Killed runs.** Records are written unchunked, and after every message the file ends in a valid
DataEnd + Footer + magic (an unindexed MCAP); the next message overwrites that tail. A SIGKILL can
stop a write between two pages (one ``pwrite`` of several pages is not atomic: a CI run caught a
log ending in half a message), so every write stays inside one page and they come in an order that
leaves a valid file after each (``_CommitFile``): a process killed at any point after the header
leaves a file that the standard readers (``mcap.reader.make_reader(f).iter_messages()``, the
``mcap`` CLI, rosbags) read in full, up to the last completed message. Pad records (opcode 0x80,
private: readers skip them) keep each tail inside a page. ``close()`` (called on every path)
replaces the tail with the summary (schemas, channels, statistics, metadata index), in the same way.

**A log never costs the plan.** Any OSError (a full disk, a vanished directory) stops the recording
and is kept in ``error``; ``write`` and ``close`` never raise it. The node answers the request and
says in the response message that the log failed and why.
"""
from __future__ import annotations

import json
import os
import re
import struct
import threading
import time
import zlib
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


TAIL = _valid_tail()
PAGE = 4096                 # the kernel copies a write page by page: a kill lands between pages only
PAD_OPCODE = 0x80           # a private record (MCAP: 0x80-0xFF are for applications): readers skip it
FOOTER_BYTES = 37           # Footer record (1 + 8 + 8 + 8 + 4) and the closing magic


def _pad_record(n: int) -> bytes:
    """A record of n bytes (n == 0 or n >= 9) that readers skip."""
    if n == 0:
        return b""
    assert n >= 9
    return bytes([PAD_OPCODE]) + struct.pack("<Q", n - 9) + bytes(n - 9)


def _pad_for(start: int, size: int, keep: int, least: int) -> int:
    """The padding (0 or >= 9 bytes) to put before the last `keep` of `size` bytes placed at file
    offset `start` so that those `keep` lie in one page and at least `least` bytes come before them."""
    def fits(n: int) -> bool:
        tail = start + size + n - keep
        return size + n - keep >= least and tail // PAGE == (tail + keep - 1) // PAGE
    if fits(0):
        return 0
    n = max(9, least - (size - keep))
    if not fits(n):
        n += PAGE - (start + size + n - keep) % PAGE          # the kept bytes start the next page
    assert fits(n)
    return n


def _summary_footer_padded(body: bytes, start: int, n: int) -> bytes:
    """body (DataEnd, summary, summary offsets, Footer, magic: what Writer.finish wrote at file
    offset start) with an n-byte pad record at the end of the summary section: the Footer's summary
    offset start and CRC rewritten to match (the CRC covers the summary, the pad in it, and the
    Footer up to its summary offset start)."""
    if n == 0:
        return body
    _, _, summary_start, offset_start, _ = struct.unpack("<BQQQI", body[-FOOTER_BYTES:-len(MAGIC)])
    cut = (offset_start or len(body) - FOOTER_BYTES + start) - start
    out = body[:cut] + _pad_record(n) + body[cut:-FOOTER_BYTES]
    offset_start = offset_start + n if offset_start else 0
    head = struct.pack("<BQQQ", 0x02, 20, summary_start, offset_start)
    crc = zlib.crc32(out[summary_start - start:] + head) if summary_start else 0
    return out + head + struct.pack("<I", crc) + MAGIC


class _CommitFile:
    """The stream given to mcap's Writer: collects what it writes and puts it in the file at commit()
    so that a process killed during it leaves a valid file (the previous one, or the new one).

    A SIGKILL can stop a write between two pages (the kernel checks for it before copying each),
    never inside one, so every write here stays within one page, and they come in an order that
    keeps the file valid after each: the file ends with a tail (DataEnd + Footer + magic) that lies
    in one page. To append: (1) the new end (its last `keep` bytes, a Footer without a summary) is
    written past the old tail; readers still stop at the old Footer; (2) the bytes between are
    written page by page from the last, the page holding the old tail last: from that write on the
    new records are read; (3) at close, the real Footer (with the summary's offsets) over the
    summary-less one. Pad records (before the tail; at close, at the end of the summary) put the
    end in one page."""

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

    def _pwrite(self, data, offset: int) -> None:
        done = 0
        while done < len(data):
            done += os.pwrite(self.fd, memoryview(data)[done:], offset + done)

    def _place(self, data: bytes, keep: int, final_footer: bytes | None) -> None:
        """Writes data at pos (its last `keep` bytes first, then the rest page by page from the end;
        then final_footer over its last FOOTER_BYTES if given), as the class docstring says."""
        end = self.pos + len(data)
        if final_footer is None:
            self._pwrite(data[-keep:], end - keep)
        else:
            self._pwrite(TAIL[-FOOTER_BYTES:], end - keep)
        stop = end - keep
        while stop > self.pos:
            begin = max(self.pos, (stop - 1) // PAGE * PAGE)
            self._pwrite(data[begin - self.pos:stop - self.pos], begin)
            stop = begin
        if final_footer is not None:
            self._pwrite(final_footer, end - FOOTER_BYTES)

    def commit(self, tail: bytes) -> None:
        """The buffered records, then tail (a valid tail: DataEnd + Footer + magic)."""
        records = bytes(self.buf)
        # the pad after the records: their offsets (the metadata index's) hold
        n = _pad_for(self.pos, len(records) + len(tail), len(tail), len(tail))
        self._place(records + _pad_record(n) + tail, len(tail), None)
        self.pos += len(records) + n
        self.buf.clear()

    def finish(self) -> None:
        """What Writer.finish() buffered (DataEnd, summary, Footer, magic) in place of the tail."""
        body = bytes(self.buf)
        n = _pad_for(self.pos, len(body), FOOTER_BYTES, len(TAIL))
        body = _summary_footer_padded(body, self.pos, n)
        self._place(body, FOOTER_BYTES, body[-FOOTER_BYTES:])
        self.pos += len(body)
        self.buf.clear()
        os.ftruncate(self.fd, self.pos)

    def close(self) -> None:
        os.close(self.fd)


class RunRecorder:
    """Writes one run's messages; thread-safe; never raises OSError after construction (see the
    module docstring); close() is idempotent. ``kernels``: the ``msfi`` metadata record."""

    TAIL = TAIL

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
