"""Soak of the planner node (scripts/soak.sh N; issue 21 item 6; not part of the default suite):
N plan_inspection calls in a row on one node (small problems: 3 targets, the decomposition search
in two-body, a new seed each; the whole answer path otherwise: pre-check, search, safety checks,
verification, screening, run log, plan file, OEM, OPM, markers), the node's resident memory
(VmRSS, the planner process only: each plan runs in its own worker process) and open file
descriptors read from /proc after every call. Prints them every 20 calls and the growth from call
20 to the last (goal: RSS <= 10 %; descriptors not growing). Exit 0 iff every call was answered
SUCCESS and the goals hold."""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # conftest

from ros_client import Client, example_request, example_tles, start_planner, stop_planner  # noqa: E402

RSS_GOAL = 0.10


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError("no VmRSS")


def fds(pid: int) -> int:
    return len(os.listdir(f"/proc/{pid}/fd"))


def run(calls: int) -> int:
    with tempfile.TemporaryDirectory() as rec:
        proc, env, _ = start_planner(Path(rec))
        client = Client(int(env["ROS_DOMAIN_ID"]), name="soak_client")
        rows, failed, t0 = [], 0, time.monotonic()
        try:
            client.publish_tles(example_tles())
            for k in range(1, calls + 1):
                req = example_request(population=40, generations=4, seed=k, algorithm="beam")
                req.settings.dynamics = "two_body"
                resp = client.call(req, timeout=300)
                failed += resp.error_code != 0
                rows.append((k, rss_kb(proc.pid), fds(proc.pid), len(os.listdir(rec))))
                if k % 20 == 0 or k == 1:
                    print(f"call {k:4d}: RSS {rows[-1][1] / 1024:7.1f} MiB, {rows[-1][2]} fds, {rows[-1][3]} files, "
                          f"{time.monotonic() - t0:6.0f} s", flush=True)
        finally:
            client.close()
            code, out = stop_planner(proc, timeout=60)
    base = rows[min(19, len(rows) - 1)]
    growth = rows[-1][1] / base[1] - 1.0
    fd_growth = rows[-1][2] - base[2]
    print(f"{calls} calls in {time.monotonic() - t0:.0f} s, {failed} not SUCCESS; RSS call {base[0]} -> {rows[-1][0]}: "
          f"{base[1] / 1024:.1f} -> {rows[-1][1] / 1024:.1f} MiB ({growth * 100:+.1f} %, goal <= {RSS_GOAL * 100:.0f} %); "
          f"fds {base[2]} -> {rows[-1][2]} ({fd_growth:+d}); node exit {code}")
    ok = failed == 0 and growth <= RSS_GOAL and fd_growth <= 0 and code == 0 and "Traceback" not in out
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(run(int(sys.argv[1]) if len(sys.argv) > 1 else 200))
