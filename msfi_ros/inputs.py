"""The node's input budgets: what a message or request may weigh before the node reads it.

rclpy turns every message into Python objects before a callback sees it, and Fast DDS has no
per-sample byte limit that rmw exposes (its only one, a PREALLOCATED reader's payload size, is the
type's bound, which an unbounded message does not have). What it has is a sample count: the node's
profile (``use_middleware_profile``, written before rclpy starts) holds the readers of both topics
to ``tle_reader_samples`` samples not yet taken. And ``targets/tle`` and ``sun_vector`` are taken serialized
(``raw=True``) and weighed here first, from their CDR bytes alone:

- a ``TargetTleArray`` is dropped unread when it is larger than its entries could be if every one
  were acceptable (``tle_bytes_bound``: id and name of at most 256 characters, lines of at most
  ``MAX_LINE_CHARS``), or larger than ``tle_max_message_bytes``;
- a ``Vector3Stamped`` is dropped when larger than ``SUN_MAX_BYTES``.

What passes waits in ``Inbox``, a queue with a byte budget (``tle_queue_bytes``), so that the
reader's queue in DDS is emptied as fast as messages arrive however long a large catalogue takes to
merge. Requests (service and action) are weighed by ``request_bytes`` before anything else is done
with them, their log included. ``release_memory`` hands freed heap back to the system after a
flood (glibc keeps it otherwise). Every figure here is documented in docs/spec/ROS.md (Input budgets).
"""
from __future__ import annotations

import atexit
import ctypes
import ctypes.util
import os
import re
import struct
import sys
import tempfile
import threading
from collections import deque
from dataclasses import dataclass

import yaml

MAX_TEXT_CHARS = 256          # an id, a name or a frame_id (convert.MAX_ID_CHARS)
MAX_LINE_CHARS = 256          # a TLE line, trailing blanks included (69 characters once stripped)
UTF8_MAX = 4                  # bytes a character may take


def _cdr_string_max(chars: int, bytes_per_char: int = UTF8_MAX) -> int:
    """The most bytes a CDR string of `chars` characters takes: length, text, NUL, padding."""
    return 4 + chars * bytes_per_char + 1 + 3


#: one TargetTle at the longest the node accepts (id, name, line1, line2)
TLE_ENTRY_MAX_BYTES = 2 * _cdr_string_max(MAX_TEXT_CHARS) + 2 * _cdr_string_max(MAX_LINE_CHARS, 1)
#: the encapsulation, the Header (stamp, frame_id) and the sequence's length
TLE_HEAD_MAX_BYTES = 4 + 8 + _cdr_string_max(MAX_TEXT_CHARS) + 4
#: a Vector3Stamped with the longest frame_id the node reads
SUN_MAX_BYTES = 4 + 8 + _cdr_string_max(MAX_TEXT_CHARS) + 4 + 24


def tle_count(raw: bytes) -> int | None:
    """The number of TargetTle entries a serialized TargetTleArray declares (CDR, either byte
    order), or None when its head is malformed or its frame_id is longer than the node reads."""
    if len(raw) < 20 or raw[0] != 0:
        return None
    order = "<" if raw[1] & 1 else ">"
    (n_frame,) = struct.unpack_from(order + "I", raw, 12)
    if n_frame > _cdr_string_max(MAX_TEXT_CHARS):
        return None
    at = 16 + n_frame
    at += (-(at - 4)) % 4                      # CDR aligns from the end of the encapsulation
    if at + 4 > len(raw):
        return None
    return struct.unpack_from(order + "I", raw, at)[0]


def tle_bytes_bound(count: int) -> int:
    """The most bytes a TargetTleArray of `count` acceptable entries can take."""
    return TLE_HEAD_MAX_BYTES + count * TLE_ENTRY_MAX_BYTES


def weigh_tle_message(raw: bytes, max_bytes: int) -> str | None:
    """None when the serialized TargetTleArray may be read; else why it is dropped unread."""
    size = len(raw)
    if size > max_bytes:
        return f"{size:,} bytes, more than tle_max_message_bytes = {max_bytes:,}"
    count = tle_count(raw)
    if count is None:
        return f"{size:,} bytes with a malformed head or a frame_id over {MAX_TEXT_CHARS} characters"
    if size > tle_bytes_bound(count):
        return (f"{size:,} bytes for {count:,} TLE(s), more than {tle_bytes_bound(count):,} (ids and names of at "
                f"most {MAX_TEXT_CHARS} characters, lines of at most {MAX_LINE_CHARS})")
    return None


def request_bytes(request) -> int:
    """About the bytes a PlanInspection request (or an action goal) holds in text: every string of
    its targets, servicers and settings, 8 bytes a number. Cheap: lengths only, no copy."""
    total = sum(len(i) for i in request.target_ids) + 4 * len(request.target_ids)
    for t in request.extra_targets:
        total += len(t.id) + len(t.name) + len(t.line1) + len(t.line2) + 16
    for s in [request.servicer, *list(getattr(request, "extra_servicers", []) or [])]:
        total += len(s.id) + 96
    total += len(getattr(request, "previous_plan_json", "") or "")
    st = request.settings
    total += sum(len(getattr(st, f)) for f, kind in st.get_fields_and_field_types().items() if kind == "string")
    return total + 8 * len(st.get_fields_and_field_types())


def _cut(text: str) -> str:
    return text if len(text) <= MAX_TEXT_CHARS else text[:MAX_TEXT_CHARS] + f"... ({len(text):,} characters)"


def slim_request(request):
    """A request refused for its size, as its run log records it: the servicer and settings with
    every text cut to MAX_TEXT_CHARS, no targets or extra servicers (the response counts them)."""
    out = type(request)()
    out.servicer = type(request.servicer)(**{f: getattr(request.servicer, f)
                                             for f in request.servicer.get_fields_and_field_types()})
    out.servicer.id = _cut(out.servicer.id)
    st = request.settings
    out.settings = type(st)(**{f: _cut(getattr(st, f)) if kind == "string" else getattr(st, f)
                               for f, kind in st.get_fields_and_field_types().items()})
    return out


@dataclass
class Dropped:
    """What the budgets dropped, for the log line and the diagnostics."""
    count: int = 0
    largest: int = 0
    last_reason: str = ""

    def add(self, size: int, reason: str) -> None:
        self.count += 1
        self.largest = max(self.largest, size)
        self.last_reason = reason


class Inbox:
    """Serialized messages waiting to be merged, at most `max_bytes` of them (FIFO). put() never
    blocks: a message past the budget is refused (False) and the caller counts it dropped."""

    def __init__(self, max_bytes: int):
        self.max_bytes = int(max_bytes)
        self._items: deque = deque()
        self._bytes = 0
        self._cv = threading.Condition()
        self._closed = False

    def put(self, raw: bytes) -> bool:
        with self._cv:
            if self._closed or self._bytes + len(raw) > self.max_bytes:
                return False
            self._items.append(raw)
            self._bytes += len(raw)
            self._cv.notify()
            return True

    def get(self, timeout: float | None = None) -> bytes | None:
        """The oldest message, or None when closed (or on timeout)."""
        with self._cv:
            if not self._items and not self._closed:
                self._cv.wait(timeout)
            if not self._items:
                return None
            raw = self._items.popleft()
            self._bytes -= len(raw)
            return raw

    def held_bytes(self) -> int:
        with self._cv:
            return self._bytes

    def close(self) -> None:
        with self._cv:
            self._closed = True
            self._items.clear()
            self._bytes = 0
            self._cv.notify_all()


PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fastdds_profiles.xml")


#: the node's subscriptions whose reader the profile bounds (relative names, as the node makes them)
BOUNDED_TOPICS = ("targets/tle", "sun_vector")
NODE_NAME = "msfi_planner"
READER_SAMPLES_PARAM = "tle_reader_samples"
#: (path, samples, topics) of the profile use_middleware_profile wrote in this process, if it did
ACTIVE_PROFILE: tuple[str, int, tuple[str, ...]] | None = None


def middleware_note(env=os.environ) -> str:
    """What bounds the readers in DDS, for /diagnostics and the log."""
    if ACTIVE_PROFILE is not None and env.get("FASTRTPS_DEFAULT_PROFILES_FILE") == ACTIVE_PROFILE[0]:
        return f"the node's profile: at most {ACTIVE_PROFILE[1]} samples held on {', '.join(ACTIVE_PROFILE[2])}"
    user = env.get("FASTDDS_DEFAULT_PROFILES_FILE") or env.get("FASTRTPS_DEFAULT_PROFILES_FILE")
    return f"the user's profile {user}" if user else "the middleware's defaults (no sample limit in DDS)"


def _ros_tokens(argv) -> list[str]:
    """The tokens of every ``--ros-args ... [--]`` section of a command line."""
    out, inside = [], False
    for tok in argv or ():
        if tok == "--ros-args":
            inside = True
        elif tok == "--" and inside:
            inside = False
        elif inside:
            out.append(tok)
    return out


def _resolve(name: str, ns: str, node: str) -> str:
    """A ROS name made fully qualified (rcl's rules: absolute, private ~, or relative to ns)."""
    if name.startswith("/"):
        return name
    if name.startswith("~"):
        return f"{ns.rstrip('/')}/{node}{name[1:]}"
    return f"{ns.rstrip('/')}/{name}"


def startup_graph(argv, default_samples: int) -> tuple[list[str], int]:
    """From the node's command line, before rclpy reads it: the fully qualified names its bounded
    subscriptions will have (namespace ``__ns``, node name ``__node`` and topic remaps applied) and
    the value of ``tle_reader_samples`` (params files and ``-p`` in their order, the last wins; the
    node declares the same parameter and reports the value in force)."""
    toks = _ros_tokens(argv)
    ns, node, remaps, sources = "/", NODE_NAME, [], []
    k = 0
    while k < len(toks):
        tok, arg = toks[k], toks[k + 1] if k + 1 < len(toks) else ""
        if tok in ("-r", "--remap") and ":=" in arg:
            lhs, rhs = arg.split(":=", 1)
            if ":" in lhs:                      # node-specific rule: "name:from:=to"
                who, lhs = lhs.split(":", 1)
                if who != node:
                    k += 2
                    continue
            if lhs == "__ns":
                ns = rhs if rhs.startswith("/") else "/" + rhs
            elif lhs == "__node":
                node = rhs
            else:
                remaps.append((lhs, rhs))
            k += 2
        elif tok in ("-p", "--param") and ":=" in arg:
            sources.append(("p", arg))
            k += 2
        elif tok == "--params-file":
            sources.append(("file", arg))
            k += 2
        else:
            k += 1
    names = []
    for topic in BOUNDED_TOPICS:
        full = _resolve(topic, ns, node)
        for lhs, rhs in remaps:
            if _resolve(lhs, ns, node) == full:
                full = _resolve(rhs, ns, node)
                break
        names.append(full)
    samples = int(default_samples)
    fq_node = f"{ns.rstrip('/')}/{node}"
    for kind, arg in sources:
        try:
            if kind == "p":
                name, _, value = arg.partition(":=")
                who, _, name = name.rpartition(":")       # "node:name:=value" is that node's only
                if name == READER_SAMPLES_PARAM and who in ("", node):
                    samples = int(value)
            else:
                for value in _yaml_values(arg, fq_node, READER_SAMPLES_PARAM):
                    samples = int(value)
        except (ValueError, TypeError, OSError, yaml.YAMLError):
            continue                            # rclpy reports a bad file or value itself
    return names, samples


def _node_pattern(key: str) -> re.Pattern:
    """A params file's node key as rcl matches it: ``**`` any run of names, ``*`` one name."""
    key = "/" + key.lstrip("/")
    out = "".join(".*" if part == "**" else "[^/]*" if part == "*" else re.escape(part)
                  for part in re.split(r"(\*\*|\*)", key))
    return re.compile(out + "$")


def _yaml_values(path: str, fq_node: str, name: str):
    """The values a params file gives `name` for the node `fq_node`, in the file's order (nested
    namespace keys joined; wildcards as rcl reads them)."""
    with open(path, encoding="utf-8") as f:
        doc = yaml.safe_load(f) or {}

    def walk(node, prefix):
        if not isinstance(node, dict):
            return
        for key, sub in node.items():
            if key == "ros__parameters":
                if _node_pattern(prefix).match(fq_node) and isinstance(sub, dict) and name in sub:
                    yield sub[name]
            else:
                yield from walk(sub, f"{prefix}/{str(key).strip('/')}")
    yield from walk(doc, "")


def profile_text(topics, samples: int, base: str = PROFILE) -> str:
    """The node's Fast DDS profile: the base file, and for each bounded topic a reader profile
    named by its fully qualified name (rmw_fastrtps looks a reader's profile up by it) holding at
    most `samples` samples not yet taken. A reliable sender keeps the rest and sends them again
    once the node has taken these; so DDS holds at most `samples` times the largest message."""
    with open(base, encoding="utf-8") as f:
        text = f.read()
    samples = max(1, int(samples))
    readers = "".join(
        f'    <data_reader profile_name="{t}">\n'
        f"      <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>\n"
        f"      <topic><resourceLimitsQos><max_samples>{samples}</max_samples>"
        f"<allocated_samples>{min(samples, 100)}</allocated_samples></resourceLimitsQos></topic>\n"
        f"    </data_reader>\n" for t in topics)
    return text.replace("  </profiles>", readers + "  </profiles>", 1)


def use_middleware_profile(env=os.environ, argv=None, default_samples: int = 16) -> str | None:
    """Before rclpy.init: Fast DDS reads the node's profile (profile_text: payloads freed once taken,
    the bounded readers' sample limit from ``tle_reader_samples``), written to a file of its own
    (removed at exit), unless the user names a profile file of their own (FASTDDS_DEFAULT_PROFILES_FILE
    or FASTRTPS_DEFAULT_PROFILES_FILE). The path of the node's profile, or None when the user's is used."""
    if env.get("FASTDDS_DEFAULT_PROFILES_FILE") or env.get("FASTRTPS_DEFAULT_PROFILES_FILE"):
        return None
    topics, samples = startup_graph(argv if argv is not None else sys.argv, default_samples)
    fd, path = tempfile.mkstemp(prefix="msfi_fastdds_", suffix=".xml")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(profile_text(topics, samples))
    atexit.register(_remove, path)
    global ACTIVE_PROFILE
    ACTIVE_PROFILE = (path, samples, tuple(topics))
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = path
    env.setdefault("RMW_FASTRTPS_USE_QOS_FROM_XML", "1")   # its memory policy, not rmw's default
    return path


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


_LIBC = None
M_MMAP_THRESHOLD = -3


def _libc():
    global _LIBC
    if _LIBC is None:
        name = ctypes.util.find_library("c")
        try:
            _LIBC = ctypes.CDLL(name) if name else False
            if _LIBC and not hasattr(_LIBC, "malloc_trim"):
                _LIBC = False
        except OSError:
            _LIBC = False
    return _LIBC


def fix_mmap_threshold(threshold: int = 1 << 20) -> bool:
    """Blocks of `threshold` bytes and more are mapped on their own and unmapped when freed. glibc
    raises its threshold each time such a block is freed (up to 32 MiB), after which a flood of
    10 MB messages is served from the heap and stays there; a fixed threshold stops that."""
    libc = _libc()
    return bool(libc) and libc.mallopt(M_MMAP_THRESHOLD, int(threshold)) == 1


def release_memory() -> None:
    """Freed heap handed back to the system (glibc's malloc_trim; a no-op elsewhere)."""
    libc = _libc()
    if libc:
        libc.malloc_trim(0)
