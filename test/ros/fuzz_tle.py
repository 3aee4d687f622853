"""Fuzz of the planner's ``targets/tle`` topic (issue 21 item 6; scripts/fuzz.sh N, and
test/ros/test_operations.py with 10,000): N hostile TargetTleArray messages, every one malformed by
construction (bad checksums, NaN and out-of-range elements, wrong lengths and line numbers,
non-ASCII and binary text, empty and 1 MB ids, lines of two satellites, epochs before 1957 and
decades ahead; at the end a few large messages: one line of 10 MB, an array of 60,000 junk
entries), at most RATE a second (scripts/fuzz.sh N RATE; 0: as fast as the client can), then
the valid catalogue (the example TLEs, one id again with an older epoch, which must not replace it). Afterwards the node's
catalogue must hold exactly the valid ids (its /diagnostics count) and a plan on them must succeed.
Prints messages handled per second (received by the node, from its diagnostics)."""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # conftest

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from ros_client import Client, example_request, example_tles, start_planner, stop_planner  # noqa: E402

from msfi_core.astro.tle import elements_to_tle  # noqa: E402
from msfi_msgs.msg import TargetTle, TargetTleArray  # noqa: E402
from msfi_ros.qos import tle_input  # noqa: E402

EL = dict(a_km=6900.0, e=0.001, i_deg=51.6, raan_deg=10.0, argp_deg=20.0, nu_deg=30.0)


def _checksum(line: str) -> str:
    return str(sum(int(c) if c.isdigit() else c == "-" for c in line[:68]) % 10)


def _with(line: str, col: int, text: str) -> str:
    """line with text at 1-based column col, its checksum redone (so only the field is wrong)."""
    body = line[:col - 1] + text + line[col - 1 + len(text):68]
    return body + _checksum(body)


def hostile(rng: np.random.Generator, k: int) -> list[TargetTle]:
    """One hostile batch (a list of TargetTle), every entry invalid; kind k % 14."""
    l1, l2 = elements_to_tle(25544, "x", EL, "2026-11-01T00:00:00Z")
    o1, o2 = elements_to_tle(43013, "y", EL, "2026-11-01T00:00:00Z")
    kind = k % 14
    tid = f"fuzz-{k}"
    bad = {
        0: lambda: (l1[:68] + str((int(l1[68]) + 1) % 10), l2),                      # checksum
        1: lambda: (l1, _with(l2, 9, "     nan")),                                    # NaN inclination
        2: lambda: (l1, _with(l2, 53, "        inf")),                                # inf mean motion
        3: lambda: (l1, _with(l2, 53, "99.00000000")),                                # 99 rev/day
        4: lambda: (l1[:40], l2),                                                     # short line
        5: lambda: (l2, l1),                                                          # swapped
        6: lambda: (l1, o2),                                                          # two satellites
        7: lambda: ("\u00e9" * 69, l2),                                               # non-ASCII
        8: lambda: (bytes(rng.integers(0, 256, 69, dtype=np.uint8)).decode("latin-1"), l2),
        9: lambda: elements_to_tle(1, "x", EL, "1957-03-01T00:00:00Z"),              # before Sputnik
        10: lambda: elements_to_tle(1, "x", EL, "2056-06-01T00:00:00Z"),             # decades ahead
        11: lambda: (_with(l1, 19, "ab"), l2),                                        # epoch year text
        12: lambda: (l1, _with(l2, 27, "-000100")),                                   # negative eccentricity
        13: lambda: (l1, l2),                                                         # valid, but the id is bad
    }[kind]()
    ident = ("x" * 1_000_000 if k % 1400 == 13 else "") if kind == 13 else tid
    return [TargetTle(id=ident, name=f"fuzz {kind}", line1=bad[0], line2=bad[1])]


def huge(k: int) -> list[TargetTle]:
    """A 10 MB message: one 10 MB line, or 60,000 junk entries."""
    if k % 2:
        return [TargetTle(id="huge", name="huge", line1="1" * 10_000_000, line2="2")]
    return [TargetTle(id=f"junk-{j}", name="", line1="1 junk", line2="2 junk") for j in range(60_000)]


def _catalogue_values(arrays, status: str = "catalogue") -> dict:
    for arr in reversed(arrays):
        for s in arr.status:
            if s.name == f"msfi_planner: {status}":
                return {kv.key: kv.value for kv in s.values}
    return {}


def _taken(arrays) -> int:
    """Messages the node has taken: merged (catalogue `messages`) or dropped unread for their size
    (input budget `oversized dropped`: the 1 MB ids and the 10 MB line)."""
    merged = _catalogue_values(arrays).get("messages")
    dropped = _catalogue_values(arrays, "input budget").get("oversized dropped")
    return -1 if merged is None or dropped is None else int(merged) + int(dropped)


def run(count: int, seed: int = 1, rate: float = 0.0, record_dir: Path | None = None,
        keep_every: bool = False) -> dict:
    """Fuzz a fresh planner with `count` messages (at most `rate` a second; 0: as fast as the
    client can); returns the figures. The sender is a LATCHED publisher, reliable KEEP_LAST 10
    (docs/spec/ROS.md): when batches come faster than the node takes them, the sender's history
    overwrites the oldest not yet acknowledged, so `received` (the node's own count) may be below
    `count`, the more so on a loaded machine. `keep_every`: the sender's history holds all `count`
    (reliable KEEP_LAST `count`), so every message is sent again until the node's reader (at most
    tle_reader_samples not yet taken) has room: `received` is then `count` however slow the node."""
    rng = np.random.default_rng(seed)
    tmp = tempfile.TemporaryDirectory() if record_dir is None else None
    proc, env, _ = start_planner(Path(tmp.name) if tmp else record_dir)
    client = Client(int(env["ROS_DOMAIN_ID"]), name="fuzz_client")
    arrays: list = []
    client.node.create_subscription(DiagnosticArray, "/diagnostics", arrays.append, 10)
    pub = client.tle_pub
    if keep_every:
        pub = client.node.create_publisher(TargetTleArray, "targets/tle", tle_input(count))   # LATCHED, `count` deep
    try:
        client.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
        n_huge = max(2, count // 5000)
        t0 = time.monotonic()
        for k in range(count):
            msg = TargetTleArray(targets=huge(k) if k >= count - n_huge else hostile(rng, k))
            pub.publish(msg)
            if k % 20 == 0:
                client.exec.spin_once(timeout_sec=0.0)
            if rate > 0:
                time.sleep(max(0.0, t0 + (k + 1) / rate - time.monotonic()))
        sent_s = time.monotonic() - t0
        seen = []                                   # (time, the node's message count), until it stops

        def settled():
            taken = _taken(arrays)
            if taken >= 0 and (not seen or seen[-1][1] != taken):
                seen.append((time.monotonic(), taken))
            if keep_every and seen and seen[-1][1] == count:
                return True
            return bool(seen) and time.monotonic() - seen[-1][0] > (15.0 if keep_every else 2.5)

        drained = client.spin_until(settled, 300.0)
        received = int(_catalogue_values(arrays).get("messages", 0))
        dropped = int(_catalogue_values(arrays, "input budget").get("oversized dropped", 0))
        rejected = int(_catalogue_values(arrays).get("tles rejected", 0))
        handled_s = max(seen[-1][0] - t0 - 1.0, 1e-3) if seen else float("nan")
        fuzz_targets = int(_catalogue_values(arrays).get("targets", -1))
        valid = example_tles()
        older = elements_to_tle(int(valid[0][2][2:7]), "n", EL, "2019-01-01T00:00:00Z")
        client.publish_tles(valid + [(valid[0][0], "older", *older)])     # the newer epoch is kept
        n_valid = len({v[0] for v in valid})
        client.spin_until(lambda: _catalogue_values(arrays).get("targets") == str(n_valid), 10.0)
        targets = int(_catalogue_values(arrays).get("targets", -1))
        resp = client.call(example_request(population=40, generations=4, seed=seed, algorithm="hega"), timeout=180)
        alive = proc.poll() is None
    finally:
        client.close()
        code, out = stop_planner(proc)
        if tmp:
            tmp.cleanup()
    return {"count": count, "received": received, "dropped_unread": dropped, "rejected": rejected, "drained": bool(drained), "sent_s": sent_s,
            "handled_per_s": received / handled_s, "fuzz_targets": fuzz_targets, "targets": targets,
            "n_valid": n_valid, "error_code": resp.error_code, "message": resp.message,
            "verified": resp.schedule.verified, "alive": alive, "exit": code, "traceback": "Traceback" in out}


def main(argv) -> int:
    count = int(argv[1]) if len(argv) > 1 else 10_000
    rate = float(argv[2]) if len(argv) > 2 else 0.0
    r = run(count, rate=rate)
    print(f"{r['count']} hostile messages sent in {r['sent_s']:.1f} s ({r['count'] / r['sent_s']:.0f}/s); the node "
          f"received {r['received']} and rejected {r['rejected']} TLEs in them, {r['handled_per_s']:.0f} messages/s; "
          f"catalogue after the fuzz: {r['fuzz_targets']} targets, after the valid set: {r['targets']} "
          f"(expected {r['n_valid']}); plan: code {r['error_code']}, verified {r['verified']}; "
          f"node exit {r['exit']}{', TRACEBACK' if r['traceback'] else ''}")
    ok = (r["received"] > 0 and r["fuzz_targets"] == 0 and r["targets"] == r["n_valid"] and r["error_code"] == 0 and r["alive"]
          and r["exit"] == 0 and not r["traceback"])
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
