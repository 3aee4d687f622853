"""The run-log writer on its own: a failing disk never raises out of it and leaves what was
written readable; a process killed at any moment leaves a file that mcap's standard reader reads
in full, up to the last completed message."""
import errno
import io
import os
import random
import signal
import struct
import subprocess
import sys
import time
import zlib

import pytest

from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from msfi_ros import recorder as rec_mod
from msfi_ros.mcap_log import message_class
from msfi_ros.qos import LATCHED
from msfi_ros.recorder import RunRecorder


def summary_crc_ok(path) -> bool:
    """The Footer's summary CRC against the file's bytes (MCAP: a CRC32 of everything from the summary
    start through the Footer's summary_offset_start field), computed here: mcap's reader skips it."""
    data = path.read_bytes()
    summary_start, _, crc = struct.unpack("<QQI", data[-8 - 20:-8])
    return summary_start > 0 and zlib.crc32(data[summary_start:-8 - 4]) == crc


def read_all(path):
    with open(path, "rb") as f:
        return [deserialize_message(m.data, message_class(s.name)).data
                for s, _, m in make_reader(f).iter_messages()]


def test_a_failing_disk_is_kept_not_raised_and_the_file_stays_readable(tmp_path, monkeypatch):
    path = tmp_path / "run.mcap"
    r = RunRecorder(path, kernels={"numba_cpu_name": "generic"})
    for k in range(5):
        r.write("/t", String(data=f"m{k}"), LATCHED)
    real = os.pwrite
    calls = []

    def full(fd, data, offset):
        calls.append(len(data))
        if len(data) > len(RunRecorder.TAIL):        # records do not fit; the small tail still does
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data, offset)

    monkeypatch.setattr(rec_mod.os, "pwrite", full)
    r.write("/t", String(data="x" * 10000), LATCHED)      # fails: kept, not raised
    r.write("/t", String(data="after"), LATCHED)          # ignored once failed
    r.close()
    r.close()
    assert isinstance(r.error, OSError) and r.error.errno == errno.ENOSPC
    monkeypatch.setattr(rec_mod.os, "pwrite", real)
    assert read_all(path) == [f"m{k}" for k in range(5)]


def test_an_unwritable_directory_is_kept_not_raised(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    r = RunRecorder(blocker / "sub" / "run.mcap")
    r.write("/t", String(data="m"), LATCHED)
    r.close()
    assert isinstance(r.error, OSError)


def test_a_finished_log_has_its_summary(tmp_path):
    path = tmp_path / "run.mcap"
    r = RunRecorder(path)
    for k in range(3):
        r.write("/a" if k % 2 else "/b", String(data=str(k)), LATCHED)
    r.close()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 3 and len(summary.channels) == 2
        assert {m.name for m in reader.iter_metadata()} == {"rosbag2"}
    assert read_all(path) == ["0", "1", "2"]


@pytest.mark.parametrize("page", [4096, 64], ids=["4k-pages", "64-byte-pages"])
def test_every_write_stays_in_a_page_and_leaves_a_readable_file(tmp_path, monkeypatch, page):
    """The commit order itself, write by write: the recorder's writes (messages of 1 byte to 20 kB,
    then close) are replayed onto an image, and after each one the image is read by mcap's
    standard reader: it holds every message whose write() had returned, or one more, never a
    broken file; no write crosses a page (a SIGKILL stops a write between pages only); the last
    image is the file, with its summary (its CRC checked here). With 64-byte pages (the same algorithm) the
    pads and the padded summary are taken on most writes."""
    monkeypatch.setattr(rec_mod, "PAGE", page)
    path = tmp_path / "run.mcap"
    writes = []                                           # (offset, bytes, messages returned before)
    done = [0]
    real = os.pwrite

    def spy(fd, data, offset):
        writes.append((offset, bytes(data), done[0]))
        return real(fd, data, offset)

    monkeypatch.setattr(rec_mod.os, "pwrite", spy)
    rng = random.Random(5)
    if page == 4096:
        sizes = [1, 2, 4000, 4096, 9, 20000, 50] + [rng.choice((1, 30, 500, 3000, 4090, 8200)) for _ in range(40)]
    else:
        sizes = [rng.choice((1, 5, 13, 40, 64, 150)) for _ in range(25)]
    r = RunRecorder(path, kernels={"numba_cpu_name": "generic"})
    for k, n in enumerate(sizes):
        r.write("/t", String(data=chr(97 + k % 26) * n), LATCHED)
        done[0] += 1
    r.close()
    assert r.error is None
    expected = [chr(97 + k % 26) * n for k, n in enumerate(sizes)]
    image = bytearray()

    def put(img, offset, data):
        img[len(img):offset] = bytes(max(0, offset - len(img)))
        img[offset:offset + len(data)] = data

    def check(img, returned):
        if bytes(img[:len(rec_mod.MAGIC)]) != rec_mod.MAGIC:
            return                                        # the first commit (the header) not yet done
        got = [deserialize_message(m.data, message_class(sc.name)).data
               for sc, _, m in make_reader(io.BytesIO(bytes(img))).iter_messages()]
        assert got == expected[:len(got)] and returned <= len(got) <= returned + 1, (len(got), returned)

    for offset, data, returned in writes:
        # killed inside this write: the kernel stops it at a page boundary, if it crosses one
        for cut in range((offset // rec_mod.PAGE + 1) * rec_mod.PAGE, offset + len(data), rec_mod.PAGE):
            partial = bytearray(image)
            put(partial, offset, data[:cut - offset])
            check(partial, returned)
        put(image, offset, data)
        check(image, returned)
        assert offset // rec_mod.PAGE == (offset + len(data) - 1) // rec_mod.PAGE, (offset, len(data))
    assert bytes(image) == path.read_bytes()
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_summary().statistics.message_count == len(sizes)
    assert summary_crc_ok(path)
    assert read_all(path) == expected


def test_a_summary_padded_into_its_page_reads_back_with_its_crc(tmp_path, monkeypatch):
    """close() pads the summary so that the Footer lies in one page and rewrites the Footer's offset
    and CRC: with 64-byte pages that happens on most logs; each reads back in full, its summary's
    CRC checked here (mcap's reader does not)."""
    monkeypatch.setattr(rec_mod, "PAGE", 64)
    padded = []
    real = rec_mod._summary_footer_padded

    def spy(body, start, n):
        padded.append(n)
        return real(body, start, n)

    monkeypatch.setattr(rec_mod, "_summary_footer_padded", spy)
    for trial in range(12):
        path = tmp_path / f"r{trial}.mcap"
        r = RunRecorder(path, kernels={"numba_cpu_name": "generic"})
        texts = ["x" * (7 * trial + k) for k in range(3 + trial)]
        for text in texts:
            r.write("/a" if len(text) % 2 else "/b", String(data=text), LATCHED)
        r.close()
        assert r.error is None
        with open(path, "rb") as f:
            summary = make_reader(f, validate_crcs=True).get_summary()
        assert summary.statistics.message_count == len(texts) and len(summary.channels) == 2
        assert summary_crc_ok(path)
        assert read_all(path) == texts
    assert sum(n > 0 for n in padded) >= 3, padded


WRITER = r"""
import sys
from std_msgs.msg import String
from msfi_ros.qos import LATCHED
from msfi_ros.recorder import RunRecorder
r = RunRecorder(sys.argv[1])
k = 0
while True:
    r.write("/t", String(data=str(k) * (1 + k % 3000)), LATCHED)
    print(k, flush=True)
    k += 1
"""


def test_killed_at_any_moment_the_standard_reader_reads_every_completed_message(tmp_path):
    for trial, delay in enumerate((0.3, 0.55, 0.8, 1.1, 1.4)):
        path = tmp_path / f"killed{trial}.mcap"
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True)
        first = proc.stdout.readline()                      # started writing
        assert first.strip() == "0"
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        out = first + proc.stdout.read()
        proc.wait()
        reported = len(out.split())                         # messages whose write() had returned
        got = read_all(path)
        assert len(got) >= reported and len(got) <= reported + 1, (len(got), reported)
        assert got == [str(k) * (1 + k % 3000) for k in range(len(got))]
