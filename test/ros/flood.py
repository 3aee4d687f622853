"""Floods of oversized input against a fresh planner, its RSS sampled every 0.2 s (scripts/flood.sh;
a smaller version of each case runs in test/ros/test_input_budget.py).

Cases (each on a node of its own):
- ``tle``: N messages on ``targets/tle`` (reliable + transient local, as the node accepts), each one
  TargetTle whose id is SIZE MB, serialized once and published as bytes, unpaced;
- ``request``: N ``plan_inspection`` calls whose ``extra_targets`` hold one TLE with a SIZE MB
  name, one after another (each answered before the next);
- ``valid``: a burst of 1,000 one-TLE messages and then a 30,000-TLE catalogue in one message.
After each flood the valid catalogue is published and a small plan is asked for: the catalogue must
hold exactly the valid ids and the plan must succeed and verify. Prints one table."""
from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # conftest

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from fuzz_tle import _catalogue_values as catalogue_values  # noqa: E402
from ros_client import Client, example_request, example_tles, start_planner, stop_planner  # noqa: E402

from msfi_core.astro.tle import elements_to_tle  # noqa: E402
from msfi_msgs.msg import TargetTle, TargetTleArray  # noqa: E402

MiB = 1024 * 1024
EL = dict(a_km=6900.0, e=0.001, i_deg=51.6, raan_deg=10.0, argp_deg=20.0, nu_deg=30.0)


class RssSampler:
    """The RSS of one process every `period` s, in a thread, until stop()."""

    def __init__(self, pid: int, period: float = 0.2):
        self.proc, self.period, self.samples = psutil.Process(pid), period, []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            try:
                self.samples.append((time.monotonic(), self.proc.memory_info().rss))
            except psutil.Error:
                return
            self._stop.wait(self.period)

    def now(self) -> int:
        return self.proc.memory_info().rss

    def peak(self, since: float = 0.0) -> int:
        return max((r for t, r in self.samples if t >= since), default=0)

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=2)


def input_values(arrays) -> dict:
    """The node's input-budget status: its values, and its level under "_level"."""
    for arr in reversed(arrays):
        for s in arr.status:
            if s.name == "msfi_planner: input budget":
                level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
                return {**{kv.key: kv.value for kv in s.values}, "_level": level}
    return {}


def oversized_tle_message(size_mb: float) -> bytes:
    """One TargetTleArray whose only TargetTle has an id of size_mb MB (valid lines), serialized."""
    l1, l2 = elements_to_tle(25544, "x", EL, "2026-11-01T00:00:00Z")
    msg = TargetTleArray(targets=[TargetTle(id="x" * int(size_mb * 1_000_000), name="flood", line1=l1, line2=l2)])
    msg.header.frame_id = "gcrf"
    return serialize_message(msg)


def catalogue_message(n: int) -> TargetTleArray:
    """n distinct valid TLEs in one message (ids cat-0 ...)."""
    out = []
    for j in range(n):
        el = dict(EL, raan_deg=(j * 0.37) % 360.0, nu_deg=(j * 1.3) % 360.0)
        l1, l2 = elements_to_tle(10000 + j % 89999, f"cat {j}", el, "2026-11-01T00:00:00Z")
        out.append(TargetTle(id=f"cat-{j}", name=f"cat {j}", line1=l1, line2=l2))
    return TargetTleArray(targets=out)


class Bench:
    """A fresh planner, a client with a diagnostics reader, and an RSS sampler."""

    def __init__(self, extra=(), record_dir: Path | None = None):
        self.tmp = tempfile.TemporaryDirectory() if record_dir is None else None
        self.proc, env, _ = start_planner(Path(self.tmp.name) if self.tmp else record_dir, extra=extra)
        self.client = Client(int(env["ROS_DOMAIN_ID"]), name="flood_client")
        self.arrays: list = []
        self.client.node.create_subscription(DiagnosticArray, "/diagnostics", self.arrays.append, 10)
        self.client.spin_until(lambda: False, 2.0)
        self.rss = RssSampler(self.proc.pid)
        self.baseline = self.rss.now()

    def settle(self, key="messages", quiet_s=2.5, timeout=300.0) -> bool:
        """Spin until the node's diagnostics count `key` has not changed for quiet_s."""
        seen = []

        def settled():
            v = catalogue_values(self.arrays).get(key)
            if v is not None and (not seen or seen[-1][1] != v):
                seen.append((time.monotonic(), v))
            return bool(seen) and time.monotonic() - seen[-1][0] > quiet_s
        return self.client.spin_until(settled, timeout)

    def after(self, valid=None) -> dict:
        """The valid catalogue, then a small plan: exactly the valid ids held, the plan verified."""
        valid = valid if valid is not None else example_tles()
        self.client.publish_tles(valid)
        n_valid = len({v[0] for v in valid})
        self.client.spin_until(lambda: catalogue_values(self.arrays).get("targets") == str(n_valid), 20.0)
        targets = int(catalogue_values(self.arrays).get("targets", -1))
        # the paper's HEGA: a verified plan in ~4 s through the node (the default memetic with J2 and
        # the safety checks ~20 s; it is tested in test_planner_node and the replays)
        resp = self.client.call(example_request(population=40, generations=4, seed=1, algorithm="hega"), timeout=180)
        return {"targets": targets, "n_valid": n_valid, "plan_code": resp.error_code, "verified": resp.schedule.verified}

    def close(self) -> dict:
        self.rss.stop()
        self.client.close()
        code, out = stop_planner(self.proc)
        if self.tmp:
            self.tmp.cleanup()
        return {"exit": code, "traceback": "Traceback" in out}


def flood_tle(n: int, size_mb: float, quiet_after_s: float = 30.0, extra=(), depth: int = 100) -> dict:
    """The sender keeps `depth` messages in its own history (reliable KEEP_LAST: past it, messages the
    node has not acknowledged are overwritten, so `dropped` may be below n)."""
    b = Bench(extra)
    try:
        raw = oversized_tle_message(size_mb)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pub = b.client.node.create_publisher(TargetTleArray, "targets/tle", qos)
        b.client.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
        t0 = time.monotonic()
        for k in range(n):
            pub.publish(raw)
            if k % 10 == 0:
                b.client.exec.spin_once(timeout_sec=0.0)
        sent_s = time.monotonic() - t0
        b.settle()
        t_end = time.monotonic()
        peak = b.rss.peak()
        b.client.node.destroy_publisher(pub)
        b.client.spin_until(lambda: False, quiet_after_s)
        later = b.rss.now()
        budget = input_values(b.arrays)
        res = {"case": f"{n} x {size_mb:g} MB on targets/tle", "sent_s": sent_s, "drain_s": t_end - t0,
               "baseline": b.baseline, "peak": peak, "later": later,
               "dropped": budget.get("oversized dropped", "?"), "largest": budget.get("largest bytes", "?"),
               "level": budget.get("_level", "?"), **b.after()}
    finally:
        res_close = b.close()
    return {**res, **res_close}


def flood_requests(n: int, size_mb: float, quiet_after_s: float = 30.0, extra=(), call_timeout: float = 60.0) -> dict:
    b = Bench(extra)
    codes, messages = [], set()
    try:
        l1, l2 = elements_to_tle(25544, "x", EL, "2026-11-01T00:00:00Z")
        big = TargetTle(id="big", name="n" * int(size_mb * 1_000_000), line1=l1, line2=l2)
        t0 = time.monotonic()
        late = run = 0
        for _ in range(n):
            if run >= 3:                 # three in a row unanswered: the rest would be too
                late += n - len(codes) - late
                break
            req = example_request(population=40, generations=4)
            req.extra_targets = [big]
            fut = b.client.cli.call_async(req)
            if not b.client.spin_until(fut.done, call_timeout):
                # Fast DDS's default transports (UDP + shared memory) on both sides: a run of 50 MB
                # requests from one writer stalls after 15-20 of them (also at the code before the
                # node's profile; UDP alone on both sides did not), the node answering others
                b.client.cli.remove_pending_request(fut)
                late += 1
                run += 1
                continue
            run = 0
            resp = fut.result()
            codes.append(resp.error_code)
            messages.add(resp.message[:160])
        sent_s = time.monotonic() - t0
        peak = b.rss.peak()
        b.client.spin_until(lambda: False, quiet_after_s)
        later = b.rss.now()
        res = {"case": f"{n} requests x {size_mb:g} MB (extra_targets)", "sent_s": sent_s, "drain_s": sent_s,
               "baseline": b.baseline, "peak": peak, "later": later,
               "refused": f"{codes.count(1)}/{n}" + (f" ({late} not answered: unanswered within {call_timeout:g} s, or not sent after three such)" if late else ""), "message": sorted(messages)[0] if messages else "", **b.after()}
    finally:
        res_close = b.close()
    return {**res, **res_close}


def valid_traffic(burst: int = 1000, catalogue: int = 30_000, extra=()) -> dict:
    b = Bench(extra)
    try:
        l1, l2 = elements_to_tle(25544, "x", EL, "2026-11-01T00:00:00Z")
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=burst, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pub = b.client.node.create_publisher(TargetTleArray, "targets/tle", qos)
        b.client.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
        msgs = [TargetTleArray(targets=[TargetTle(id=f"burst-{j}", name=f"burst {j}", line1=l1, line2=l2)])
                for j in range(burst)]
        for m in msgs:
            pub.publish(m)
        b.client.spin_until(lambda: catalogue_values(b.arrays).get("targets") == str(burst), 120.0)
        burst_held = int(catalogue_values(b.arrays).get("targets", -1))
        cat = catalogue_message(catalogue)
        size = len(serialize_message(cat))
        pub.publish(cat)
        b.client.spin_until(lambda: catalogue_values(b.arrays).get("targets") == str(burst + catalogue), 120.0)
        cat_held = int(catalogue_values(b.arrays).get("targets", -1)) - burst_held
        peak = b.rss.peak()
        res = {"case": f"valid: {burst} one-TLE messages, then {catalogue:,} TLEs in one ({size / MiB:.1f} MiB)",
               "baseline": b.baseline, "peak": peak, "later": b.rss.now(),
               "burst_held": f"{burst_held}/{burst}", "catalogue_held": f"{cat_held}/{catalogue}"}
    finally:
        res_close = b.close()
    return {**res, **res_close}


def _mib(x):
    return f"{x / MiB:,.0f}" if isinstance(x, (int, float)) else str(x)


def table(rows) -> str:
    head = ("| case | baseline MiB | peak MiB (over) | 30 s after MiB (over) | dropped or refused | "
            "valid catalogue after | plan after | node exit |")
    out = [head, "| " + " | ".join(["---"] * 8) + " |"]
    for r in rows:
        over = r["peak"] - r["baseline"]
        later = r["later"] - r["baseline"]
        dropped = r.get("refused") or (f"{r['dropped']} dropped (largest {r['largest']} B)" if "dropped" in r
                                       else f"burst {r['burst_held']}, catalogue {r['catalogue_held']}")
        after = f"{r['targets']}/{r['n_valid']} ids" if "targets" in r else "-"
        plan = (f"code {r['plan_code']}, verified {r['verified']}" if "plan_code" in r else "-")
        out.append(f"| {r['case']} | {_mib(r['baseline'])} | {_mib(r['peak'])} (+{_mib(over)}) | "
                   f"{_mib(r['later'])} ({'+' if later >= 0 else ''}{_mib(later)}) | {dropped} | {after} | {plan} | "
                   f"{r['exit']}{' TRACEBACK' if r['traceback'] else ''} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tle", type=int, default=1000, help="oversized targets/tle messages (0: skip)")
    ap.add_argument("--tle-mb", type=float, default=10.0)
    ap.add_argument("--requests", type=int, default=100, help="oversized requests (0: skip)")
    ap.add_argument("--request-mb", type=float, default=50.0)
    ap.add_argument("--no-valid", action="store_true", help="skip the valid-traffic case")
    ap.add_argument("--quiet", type=float, default=30.0, help="s to wait after a flood before the RSS is read again")
    a = ap.parse_args(argv)
    rows = []
    if a.tle:
        rows.append(flood_tle(a.tle, a.tle_mb, a.quiet))
        print(table(rows[-1:]), flush=True)
    if a.requests:
        rows.append(flood_requests(a.requests, a.request_mb, a.quiet))
        print(table(rows[-1:]), flush=True)
    if not a.no_valid:
        rows.append(valid_traffic())
        print(table(rows[-1:]), flush=True)
    print()
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
