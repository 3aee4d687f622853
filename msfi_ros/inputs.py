"""The node's input budgets: what a message or request may weigh before the node reads it.

rclpy turns every message into Python objects before a callback sees it, and Fast DDS has no
per-sample byte limit that rmw exposes. So ``targets/tle`` and ``sun_vector`` are taken serialized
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

import ctypes
import ctypes.util
import os
import struct
import threading
from collections import deque
from dataclasses import dataclass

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


def use_middleware_profile(env=os.environ) -> bool:
    """Before rclpy.init: Fast DDS reads the node's profile (PROFILE: payloads freed once taken),
    unless the user names a profile file of their own (FASTDDS_DEFAULT_PROFILES_FILE or
    FASTRTPS_DEFAULT_PROFILES_FILE). True when the node's profile is used."""
    if env.get("FASTDDS_DEFAULT_PROFILES_FILE") or env.get("FASTRTPS_DEFAULT_PROFILES_FILE"):
        return False
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = PROFILE
    env.setdefault("RMW_FASTRTPS_USE_QOS_FROM_XML", "1")   # its memory policy, not rmw's default
    return True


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
