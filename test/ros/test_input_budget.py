"""The node's input budgets (msfi_ros/inputs.py): oversized messages and requests are dropped or
refused before they are read, the memory a flood took comes back, and valid traffic still arrives
whole. Smaller versions of scripts/flood.sh's cases (test/ros/flood.py)."""
import pytest
from flood import Bench, catalogue_message, catalogue_values, input_values, oversized_tle_message
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from ros_client import J2, example_request

from msfi_core.astro.tle import elements_to_tle
from msfi_msgs.msg import TargetTle, TargetTleArray
from msfi_msgs.srv import PlanInspection
from msfi_ros import inputs

CODES = PlanInspection.Response
MiB = 1024 * 1024
EL = dict(a_km=6900.0, e=0.001, i_deg=51.6, raan_deg=10.0, argp_deg=20.0, nu_deg=30.0)


# ---- the budgets without a graph ----------------------------------------------------------------
def _array(n, frame="gcrf", **tle):
    l1, l2 = elements_to_tle(25544, "x", EL, "2026-11-01T00:00:00Z")
    fields = dict(name="n", line1=l1, line2=l2) | tle
    msg = TargetTleArray(targets=[TargetTle(id=f"id-{j}", **fields) for j in range(n)])
    msg.header.frame_id = frame
    return serialize_message(msg)


def test_a_message_is_weighed_against_what_its_entries_could_validly_be():
    for n in (0, 1, 7):
        for frame in ("", "g", "gcrf", "x" * 256):
            raw = _array(n, frame)
            assert inputs.tle_count(raw) == n
            assert inputs.weigh_tle_message(raw, 1 << 26) is None
    # the longest acceptable entries still pass: 256-character ids and names of 4-byte characters
    assert inputs.weigh_tle_message(_array(3, name="\U0001F600" * 256), 1 << 26) is None
    why = inputs.weigh_tle_message(_array(1, name="n" * 1_000_000), 1 << 26)
    assert why is not None and "for 1 TLE(s)" in why
    why = inputs.weigh_tle_message(_array(2, line1="1" * 5000), 1 << 26)
    assert why is not None and "lines of at most" in why
    # the bound is the message's: one long line among short ids passes it, and the TLE check refuses it
    long_line = _array(2, line1="1" * 300)
    assert inputs.weigh_tle_message(long_line, 1 << 26) is None
    from rclpy.serialization import deserialize_message
    from msfi_ros.convert import check_tle
    with pytest.raises(ValueError, match="a line longer than 256 characters"):
        check_tle(deserialize_message(long_line, TargetTleArray).targets[0])
    assert "tle_max_message_bytes" in inputs.weigh_tle_message(_array(40), 4096)
    assert "malformed head" in inputs.weigh_tle_message(b"\x00\x01\x00\x00" + b"\xff" * 30, 1 << 26)
    assert "malformed head" in inputs.weigh_tle_message(b"\x00\x01", 1 << 26)
    big_endian = bytearray(_array(3))
    big_endian[1] = 0                              # the same head read big-endian: a garbage count
    assert inputs.tle_count(bytes(big_endian)) != 3


def test_the_middleware_profile_bounds_the_readers_the_command_line_names(tmp_path):
    """The readers' sample limit and their fully qualified names come from the node's command line as
    rcl reads it (namespace, node name, topic remaps; params files and -p in order, the last wins),
    and the profile Fast DDS reads is well-formed XML holding them (read back by ElementTree)."""
    import xml.etree.ElementTree as ET

    assert inputs.startup_graph(["planner"], 16) == (["/targets/tle", "/sun_vector"], 16)
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    tle_reader_samples: 24\n"
                      "other_node:\n  ros__parameters:\n    tle_reader_samples: 99\n")
    argv = ["planner", "--ros-args", "-r", "__ns:=/fleet", "-r", "sun_vector:=/sky/sun", "--params-file", str(params)]
    assert inputs.startup_graph(argv, 16) == (["/fleet/targets/tle", "/sky/sun"], 24)
    assert inputs.startup_graph(argv + ["-p", "tle_reader_samples:=8"], 16)[1] == 8
    assert inputs.startup_graph(argv + ["-p", "msfi_planner:tle_reader_samples:=9"], 16)[1] == 9
    assert inputs.startup_graph(argv + ["-p", "other:tle_reader_samples:=9"], 16)[1] == 24
    nested = tmp_path / "n.yaml"
    nested.write_text("fleet:\n  msfi_planner:\n    ros__parameters:\n      tle_reader_samples: 12\n")
    assert inputs.startup_graph(argv + ["--params-file", str(nested)], 16)[1] == 12
    assert inputs.startup_graph(["planner", "--ros-args", "--params-file", str(nested)], 16)[1] == 16
    assert inputs.startup_graph(["planner", "--ros-args", "-p", "tle_reader_samples:=8", "--params-file",
                                 str(params)], 16)[1] == 24
    assert inputs.startup_graph(["planner", "--ros-args", "-r", "other:__ns:=/x", "-r",
                                 "msfi_planner:targets/tle:=~/in"], 16)[0] == ["/msfi_planner/in", "/sun_vector"]
    root = ET.fromstring(inputs.profile_text(["/fleet/targets/tle", "/sky/sun"], 24))
    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    readers = {r.get("profile_name"): r for r in root.iterfind("d:profiles/d:data_reader", ns)}
    assert set(readers) == {"msfi_reader", "/fleet/targets/tle", "/sky/sun"}
    for name in ("/fleet/targets/tle", "/sky/sun"):
        assert readers[name].findtext("d:topic/d:resourceLimitsQos/d:max_samples", namespaces=ns) == "24"
        assert readers[name].findtext("d:historyMemoryPolicy", namespaces=ns) == "DYNAMIC"
    env = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/theirs.xml"}
    assert inputs.use_middleware_profile(env, argv) is None and env == {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/theirs.xml"}
    assert "the user's profile /etc/theirs.xml" in inputs.middleware_note(env)


def test_the_inbox_holds_at_most_its_budget_in_order():
    box = inputs.Inbox(100)
    assert box.put(b"a" * 60) and box.put(b"b" * 40) and not box.put(b"c")
    assert box.held_bytes() == 100
    assert box.get(0) == b"a" * 60 and box.put(b"d" * 50) and box.get(0) == b"b" * 40
    box.close()
    assert box.get(0) is None and not box.put(b"e")


def test_a_request_is_weighed_by_its_text_and_logged_slim():
    req = example_request()
    small = inputs.request_bytes(req)
    assert 0 < small < 4096
    l1, l2 = elements_to_tle(25544, "x", EL, "2026-11-01T00:00:00Z")
    req.extra_targets = [TargetTle(id="big", name="n" * 5_000_000, line1=l1, line2=l2)]
    req.settings.method = "m" * 1000
    assert inputs.request_bytes(req) > 5_000_000
    slim = inputs.slim_request(req)
    assert not slim.extra_targets and not slim.target_ids
    assert len(slim.settings.method) < 300 and slim.settings.population == req.settings.population
    assert slim.servicer.position.x == req.servicer.position.x
    assert len(serialize_message(slim)) < 4096


# ---- the node ---------------------------------------------------------------------------------
@pytest.mark.xdist_group("timed")
def test_a_flood_of_oversized_tle_messages_is_dropped_and_its_memory_returned():
    """80 messages of one TLE with a 10 MB id, unpaced, from a sender that keeps 100 in its history
    (before: the node's RSS rose by about 1 GB for 100 of them and kept it; with the memory returned
    but no sample limit in DDS, +600-900 MiB at the peak, the reader holding what the node had not yet
    taken): the node's RSS stays within 256 MiB of its baseline and is back within 64 MiB after the
    flood; the node reports the middleware's sample limit; the drops are counted (WARN); the valid catalogue then, and a 30,000-TLE
    catalogue in one message, are taken whole, and a plan verifies."""
    b = Bench(extra=J2)
    try:
        raw = oversized_tle_message(10.0)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pub = b.client.node.create_publisher(TargetTleArray, "targets/tle", qos)
        assert b.client.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
        for k in range(80):
            pub.publish(raw)
            if k % 10 == 0:
                b.client.exec.spin_once(timeout_sec=0.0)
        b.client.spin_until(lambda: int(input_values(b.arrays).get("oversized dropped", 0)) >= 1, 30.0)
        b.client.spin_until(lambda: False, 3.0)
        b.client.node.destroy_publisher(pub)
        peak = b.rss.peak()
        b.client.spin_until(lambda: b.rss.now() - b.baseline < 64 * MiB, 15.0)
        after = b.rss.now()
        budget = input_values(b.arrays)
        plan = b.after()
        cat = catalogue_message(30_000)
        b.client.tle_pub.publish(cat)
        b.client.spin_until(lambda: catalogue_values(b.arrays).get("targets") == str(30_000 + plan["n_valid"]), 90.0)
        held = int(catalogue_values(b.arrays).get("targets", -1))
    finally:
        closed = b.close()
    assert peak - b.baseline < 256 * MiB, f"peak {peak / MiB:.0f} MiB, baseline {b.baseline / MiB:.0f} MiB"
    assert after - b.baseline < 64 * MiB, f"after {after / MiB:.0f} MiB, baseline {b.baseline / MiB:.0f} MiB"
    assert int(budget["oversized dropped"]) >= 1 and int(budget["largest bytes"]) > 10_000_000, budget
    assert budget["_level"] == 1 and "targets/tle" in budget["last reason"], budget
    assert "at most 16 samples held on /targets/tle, /sun_vector" in budget["middleware"], budget
    assert plan["targets"] == plan["n_valid"], plan
    assert plan["plan_code"] == CODES.SUCCESS and plan["verified"], plan
    assert held == 30_000 + plan["n_valid"]
    assert closed["exit"] == 0 and not closed["traceback"]


@pytest.mark.xdist_group("timed")
def test_oversized_requests_are_refused_before_they_are_logged(tmp_path):
    """20 requests of 50 MB one after another (one inline target whose name is 50 MB) are each
    answered, refused INVALID_REQUEST naming max_request_bytes; their run logs stay small, the
    node's memory comes back, and the next request plans. (With Fast DDS's DYNAMIC payloads on the
    node's request reader, 50 MB requests stalled after 15-18 of them: the 16th-19th took 15-36 s
    and the next none came within 40 s; 33 MB ones did not.)"""
    b = Bench(extra=J2, record_dir=tmp_path)
    codes, messages = [], []
    try:
        l1, l2 = elements_to_tle(25544, "x", EL, "2026-11-01T00:00:00Z")
        big = TargetTle(id="big", name="n" * 50_000_000, line1=l1, line2=l2)
        for _ in range(20):
            req = example_request(population=40, generations=4)
            req.extra_targets = [big]
            resp = b.client.call(req, timeout=60)
            codes.append(resp.error_code)
            messages.append(resp.message)
        peak = b.rss.peak()
        b.client.spin_until(lambda: b.rss.now() - b.baseline < 64 * MiB, 15.0)
        after = b.rss.now()
        plan = b.after()
    finally:
        closed = b.close()
    logs = sorted(p.stat().st_size for p in tmp_path.glob("*.mcap"))
    assert codes == [CODES.INVALID_REQUEST] * 20, messages
    assert all("max_request_bytes" in m for m in messages), messages[0]
    assert len(logs) == 21 and logs[-2] < 1 * MiB, logs          # the 20 refused and the plan
    assert peak - b.baseline < 256 * MiB, f"peak {peak / MiB:.0f} MiB, baseline {b.baseline / MiB:.0f} MiB"
    assert after - b.baseline < 64 * MiB, f"after {after / MiB:.0f} MiB, baseline {b.baseline / MiB:.0f} MiB"
    assert plan["plan_code"] == CODES.SUCCESS and plan["verified"], plan
    assert closed["exit"] == 0 and not closed["traceback"]
