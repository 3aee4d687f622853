"""The planner node over real Fast DDS, in its own process: service, action (feedback, cancel),
BUSY, bad inputs, published results, and the MCAP log of every request."""
import copy
import math
import os
import re
import signal
import time

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from rclpy.serialization import deserialize_message
from ros_client import Client, example_request, example_tles, extra_servicer, start_planner, stop_planner

from msfi_msgs.srv import PlanInspection
from msfi_ros import convert
from msfi_ros.convert import iso_to_time
from msfi_ros.mcap_log import message_class, read_log

CODES = PlanInspection.Response
ISS = ("1 25544U 98067A   21212.50000000  .00001264  00000-0  31595-4 0  9993",
       "2 25544  51.6437 184.2465 0001431 303.8130 176.8567 15.48786391295755")


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    rec = tmp_path_factory.mktemp("records")
    proc, env, _ = start_planner(rec)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    client.publish_tles(example_tles())
    yield proc, client, rec
    client.close()
    code, out = stop_planner(proc)
    assert code == 0, out


def test_service_end_to_end_and_published_results(planner):
    proc, client, rec = planner
    resp = client.call(example_request(population=40, generations=4, algorithm="hega"))
    assert resp.error_code == CODES.SUCCESS, resp.message
    s = resp.schedule
    assert s.feasible and s.verified
    assert sorted(s.sequence) == ["1", "2", "3"] and len(s.impulses) == 6 and len(s.flybys) == 3
    assert s.header.frame_id == "gcrf"
    assert all(f.sun_exclusion_angle >= math.radians(50) - 1e-9 for f in s.flybys)
    assert all(f.relative_speed <= 10500.0 + 1e-3 for f in s.flybys)
    assert "sun: analytic" in resp.message
    # every other TLE the node holds is screened against (plans/safety.py; issue 20)
    assert f"screened {len(example_tles()) - 3} other catalogue objects" in resp.message
    assert os.path.isfile(resp.record_path)
    # the same schedule on impulse_schedule, and a Path on trajectory
    assert client.spin_until(lambda: client.schedules and client.paths, 10.0)
    assert client.schedules[-1] == s
    path = client.paths[-1]
    assert path.header.frame_id == "gcrf" and len(path.poses) > 100
    assert path.poses[0].header.stamp == s.header.stamp
    # the published path passes through each flyby position (m)
    for f in s.flybys:
        d = min(math.dist((p.pose.position.x, p.pose.position.y, p.pose.position.z),
                          (f.position.x, f.position.y, f.position.z)) for p in path.poses)
        assert d < 1000.0


def test_independent_check_of_the_returned_schedule(planner):
    """Rebuild the plan file from the schedule message and verify it independently."""
    proc, client, rec = planner
    resp = client.call(example_request(population=40, generations=10, seed=11))
    assert resp.error_code == CODES.SUCCESS
    msgs = read_log(resp.record_path)
    topics = {t for t, _, _ in msgs}
    assert {"/targets/tle", "/sun_vector", "/plan_inspection/request", "/plan_inspection/feedback",
            "/impulse_schedule", "/trajectory", "/plan_inspection/response"} <= topics   # as rosbag2 names them
    feedback = [m for t, m, _ in msgs if t == "/plan_inspection/feedback"]
    # the node's default (memetic): generation 0 while the decomposition seeds, then the GA's
    assert feedback[0].generation == 0 and [f.generation for f in feedback if f.generation] == list(range(1, 11))
    assert "verified" in resp.message and resp.schedule.verified
    logged = [m for t, m, _ in msgs if t == "/plan_inspection/response"][-1]
    assert logged.schedule == resp.schedule and logged.error_code == resp.error_code
    assert (logged.oem_path, logged.opm_path, logged.plan_path) == (resp.oem_path, resp.opm_path, resp.plan_path)


def test_the_answer_carries_its_model_its_plan_file_and_ccsds_products(planner):
    """ImpulseSchedule says which model its impulses assume and holds the plan file; each flyby
    reports its closest approach (the TLE default standoff, 2 km); the plan file, OEM and OPM sit
    beside the run log, named in the response, and read back with the `oem` package and ccsds-ndm."""
    import json
    from pathlib import Path

    from ccsds_ndm.ndm_io import NdmIo
    from oem import OrbitEphemerisMessage

    proc, client, rec = planner
    resp = client.call(example_request(population=40, generations=4, seed=12, algorithm="hega"))
    assert resp.error_code == CODES.SUCCESS, resp.message
    s = resp.schedule
    plan = json.loads(s.plan_json)
    assert plan == json.loads(Path(resp.plan_path).read_text())
    assert s.dynamics == plan["dynamics"]["model"] == "full" and s.corrected         # the default for TLEs
    assert plan["dynamics"]["model_reason"] == "every target is a TLE: full"
    assert s.two_body_delta_v == plan["dynamics"]["two_body_total_dv_m_s"] and s.total_delta_v == plan["total_dv_m_s"]
    for f, leg in zip(s.flybys, plan["legs"]):
        assert f.closest_approach == pytest.approx(leg["approach"]["distance_km"] * 1000.0)
        assert abs(f.closest_approach - 2000.0) < 200.0
        assert f.closest_approach_speed == pytest.approx(leg["approach"]["rel_speed_km_s"] * 1000.0)
        assert f.aim_point.x == pytest.approx(leg["flyby"]["aim_km"][0] * 1000.0)
    stem = Path(resp.record_path).with_suffix("")
    assert (Path(resp.oem_path), Path(resp.opm_path)) == (stem.with_suffix(".oem"), stem.with_suffix(".opm"))
    eph = OrbitEphemerisMessage.open(resp.oem_path)
    first = next(iter(eph.states))
    p = resp.schedule.header
    assert first.epoch.isot.startswith(convert.time_to_iso(p.stamp)[:19])
    assert np.allclose(first.position, np.asarray(plan["servicer"]["r_km"]), atol=1e-9, rtol=0)
    man = NdmIo().from_path(resp.opm_path).body.segment.data.maneuver_parameters
    assert len(man) == len(s.impulses) and abs(sum(-m.man_delta_mass.value for m in man) - s.propellant_mass) < 1e-3
    _check_markers(resp, plan)


def test_a_campaign_request_gets_one_verified_schedule_per_servicer(planner):
    """Issue 22 on the wire: a request with an extra servicer is answered with one schedule per
    servicer (the first also in `schedule`), every target flown by exactly one; the campaign file
    beside the log verifies here, outside the node, from the request; each servicer's OEM and OPM
    read back with the `oem` package and ccsds-ndm; the markers hold both servicers' scenes."""
    import json
    from pathlib import Path

    from ccsds_ndm.ndm_io import NdmIo
    from oem import OrbitEphemerisMessage

    from msfi_core.campaign import is_campaign, verify_campaign
    from msfi_core.model.scenario import scenario_from_dict
    from msfi_msgs.msg import TargetTle
    from msfi_ros.params import PARAMETERS

    proc, client, rec = planner
    req = example_request(ids=("1", "2", "3", "4"), population=40, generations=4, seed=21)
    req.extra_servicers = [extra_servicer(req, id="north")]
    req.settings.campaign_objective = "duration"          # shares the targets: both servicers fly
    resp = client.call(req)
    assert resp.error_code == CODES.SUCCESS, resp.message
    assert "2 servicers" in resp.message and "north" in resp.message
    assert [s.servicer_id for s in resp.schedules] == ["servicer-1", "north"]
    assert resp.schedule == resp.schedules[0] and resp.campaign_violations == []
    flown = [t for s in resp.schedules for t in s.sequence]
    assert sorted(flown) == ["1", "2", "3", "4"]
    assert all(s.feasible and s.verified and s.dynamics == "full" for s in resp.schedules)   # the TLE default
    campaign = json.loads(Path(resp.plan_path).read_text())
    assert is_campaign(campaign) and campaign["feasible"]
    assert sum(s.total_delta_v for s in resp.schedules) == pytest.approx(campaign["total_dv_m_s"])
    catalogue = {i: TargetTle(id=i, name=n, line1=a, line2=b) for i, n, a, b in example_tles()}
    d = convert.scenario_dict(req, catalogue, {n: v for n, (v, _, _) in PARAMETERS.items()})
    d.pop("runs")
    report = verify_campaign(scenario_from_dict(d), campaign)
    assert report["ok"], report
    stem = Path(resp.record_path).with_suffix("")
    assert all(s.sequence for s in resp.schedules), resp.message
    assert resp.oem_paths[0] == resp.oem_path == str(stem.with_suffix(".oem"))
    assert resp.opm_paths[1] == str(stem.with_suffix("")) + ".north.opm"
    for k, s in enumerate(resp.schedules):
        plan = json.loads(s.plan_json)
        assert plan == campaign["plans"][[p["servicer"]["id"] for p in campaign["plans"]].index(s.servicer_id)]
        first = next(iter(OrbitEphemerisMessage.open(resp.oem_paths[k]).states))
        assert np.allclose(first.position, np.asarray(plan["servicer"]["r_km"]), atol=1e-9, rtol=0)
        man = NdmIo().from_path(resp.opm_paths[k]).body.segment.data.maneuver_parameters
        assert len(man) == len(s.impulses)
    msgs = read_log(resp.record_path)
    markers = [m for t, m, _ in msgs if t == "/plan_markers"][-1].markers
    spaces = {m.ns for m in markers}
    assert {"trajectory", "target", "north/trajectory", "north/target", "north/target_label"} <= spaces
    assert sum(m.action == m.DELETEALL for m in markers) == 1
    logged = [m for t, m, _ in msgs if t == "/plan_inspection/request"][-1]
    assert [x.id for x in logged.extra_servicers] == ["north"]


def test_a_full_model_request_is_answered_in_the_full_model(planner):
    """dynamics "full" and a drag area in the request: the schedule's impulses are the full model's,
    verified there; the plan file states the servicer's parameters and the force model; the
    published path passes through each flyby (the trajectory sampled in the full model)."""
    import json

    proc, client, rec = planner
    req = example_request(population=30, generations=3, seed=13, algorithm="hega")
    req.settings.dynamics, req.settings.drag_area = "full", 3.0
    resp = client.call(req)
    assert resp.error_code == CODES.SUCCESS, resp.message
    s = resp.schedule
    plan = json.loads(s.plan_json)
    assert s.dynamics == plan["dynamics"]["model"] == "full" and s.verified and s.feasible
    assert plan["servicer"]["drag_area_m2"] == 3.0 and plan["dynamics"]["force_model"]["gravity_degree"] == 40
    assert "RKF78" in plan["verification"]["method"]
    assert client.spin_until(lambda: client.paths and client.schedules and client.schedules[-1] == s, 10.0)
    path = client.paths[-1]
    for f in s.flybys:
        d = min(math.dist((q.pose.position.x, q.pose.position.y, q.pose.position.z),
                          (f.position.x, f.position.y, f.position.z)) for q in path.poses)
        assert d < 1000.0
    _check_markers(resp, plan)


def test_a_plan_flown_one_leg_is_retargeted_through_the_service(planner):
    """Plan; fly its first leg in simulation (the plan's own model, from its initial state with its
    impulses, arriving 30 m off); ask again with the previous plan's plan_json and the servicer's
    state at the first flyby: the answer is the rest of the plan re-solved from that state, feasible
    and verified, its schedule starting at the state's time. A plan_json that is not a plan is
    refused by name."""
    import json

    from msfi_core.astro import dynamics
    from msfi_core.astro.timescales import MissionClock
    from msfi_core.plans.hifi import legs_of

    proc, client, rec = planner
    req = example_request(population=30, generations=3, seed=13, algorithm="hega")
    first = client.call(req)
    assert first.error_code == CODES.SUCCESS, first.message
    plan = json.loads(first.schedule.plan_json)
    leg = legs_of(plan)[0]
    from msfi_core.astro import j2
    flight = dynamics.of_plan(plan).leg_flight(j2.pole_at(MissionClock.from_iso(plan["epoch"])))
    y0 = np.concatenate([plan["servicer"]["r_km"], plan["servicer"]["v_km_s"]])
    y = flight.fly(leg.times[0], y0, leg.times[3], [(leg.times[1], leg.dv[:3]), (leg.times[2], leg.dv[3:])])
    assert np.linalg.norm(y[:3] - leg.aim) < 1e-3                     # the leg flies as planned
    y[:3] += np.array([0.02, -0.02, 0.01])
    again = copy.deepcopy(req)
    again.servicer.epoch = iso_to_time(MissionClock.from_iso(plan["epoch"]).iso(leg.times[3], 6))
    (again.servicer.position.x, again.servicer.position.y, again.servicer.position.z) = (float(q) * 1000.0 for q in y[:3])
    (again.servicer.velocity.x, again.servicer.velocity.y, again.servicer.velocity.z) = (float(q) * 1000.0 for q in y[3:])
    again.previous_plan_json = first.schedule.plan_json
    resp = client.call(again)
    assert resp.error_code == CODES.SUCCESS, resp.message
    s = resp.schedule
    new = json.loads(s.plan_json)
    assert s.feasible and s.verified and list(s.sequence) == plan["sequence"][1:]
    assert new["retarget"]["first_leg"] == 2 and new["verification"]["ok"]
    assert (s.header.stamp.sec, s.header.stamp.nanosec) == (again.servicer.epoch.sec, again.servicer.epoch.nanosec)
    old_clock, new_clock = MissionClock.from_iso(plan["epoch"]), MissionClock.from_iso(new["epoch"])
    assert [new_clock.iso(x["flyby_s"], 2) for x in new["legs"]] == [old_clock.iso(x["flyby_s"], 2)
                                                                       for x in plan["legs"][1:]]
    bad = copy.deepcopy(again)
    bad.previous_plan_json = "{not json"
    resp = client.call(bad)
    assert resp.error_code == CODES.INVALID_REQUEST and "previous_plan_json" in resp.message


def _check_markers(resp, plan):
    """plan_markers as recorded, decoded as Foxglove decodes it (mcap_ros2's decoder of the log's
    own schema, no rclpy): the scene in frame gcrf, finite, every kind where the plan says."""
    from mcap_ros2.decoder import DecoderFactory

    with open(resp.record_path, "rb") as f:
        found = [DecoderFactory().decoder_for("cdr", sc)(m.data) for sc, c, m in make_reader(f).iter_messages()
                 if c.topic == "/plan_markers"]
    assert len(found) == 1 and found[0].markers[0].action == 3                # DELETEALL first
    markers = found[0].markers[1:]
    kinds = {}
    for m in markers:
        assert m.header.frame_id == "gcrf" and m.action == 0
        kinds.setdefault(m.ns, []).append(m)
        coords = [m.pose.position.x, m.pose.position.y, m.pose.position.z] + [c for p in m.points for c in (p.x, p.y, p.z)]
        assert all(math.isfinite(c) for c in coords)
    legs = len(plan["legs"])
    assert {k: len(v) for k, v in kinds.items()} == {"trajectory": 1, "target": legs, "target_label": legs,
                                                     "keep_out": legs, "target_arc": legs, "impulse": 2 * legs}
    assert kinds["trajectory"][0].type == 4 and len(kinds["trajectory"][0].points) > 100      # LINE_STRIP
    for m, leg in zip(kinds["target"], plan["legs"]):
        assert m.type == 2 and math.dist((m.pose.position.x, m.pose.position.y, m.pose.position.z),
                                         [x * 1000.0 for x in leg["flyby"]["r_target_km"]]) < 1e-3
    assert all(m.type == 2 and m.scale.x == 2000.0 * plan["safety"]["keep_out_km"] for m in kinds["keep_out"])
    assert all(m.type == 0 and len(m.points) == 2 for m in kinds["impulse"])                # ARROW


def test_cli_and_node_give_the_same_plan_for_a_seed(planner, tmp_path):
    """A user who writes the node's request as a scenario file (same servicer, same TLEs, same
    population, generations and seed, nothing else) gets from `msfi plan` the plan the node answered:
    one default everywhere (issue 23). The CLI runs as a user runs it, in its own process."""
    import json
    import subprocess

    from conftest import ROOT

    from msfi_core.model.scenario import builtin_scenario
    proc, client, rec = planner
    req = example_request(ids=("1", "2"), population=40, generations=4, seed=23)     # two legs: both plan in full
    resp = client.call(req)
    assert resp.error_code == CODES.SUCCESS, resp.message
    assert "sun: analytic" in resp.message                      # no published sun vector: the CLI's sun
    sc = builtin_scenario("paper_example2")
    tles = {tid: (name, l1, l2) for tid, name, l1, l2 in example_tles()}
    p, v = req.servicer.position, req.servicer.velocity       # the request's state (m, m/s) in km, km/s
    scenario = {"name": "user file", "epoch": sc.epoch,
                "servicer": {"state": {"r_km": [p.x / 1000.0, p.y / 1000.0, p.z / 1000.0],
                                       "v_km_s": [v.x / 1000.0, v.y / 1000.0, v.z / 1000.0]}},
                "targets": [{"id": i, "name": tles[i][0], "tle": list(tles[i][1:])} for i in req.target_ids],
                "optimizer": {"population": 40, "generations": 4, "seed": 23}}
    path, out = tmp_path / "sc.json", tmp_path / "plan.json"
    path.write_text(json.dumps(scenario))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CPU_NAME"}
    run = subprocess.run([str(ROOT / ".venv" / "bin" / "msfi"), "plan", str(path), "-o", str(out)], env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    plan = json.loads(out.read_text())
    s = resp.schedule
    assert plan["stats"]["algorithm"] == "memetic" and plan["method"] == "repair" and plan["dynamics"]["model"] == "full"
    assert plan["sequence"] == list(s.sequence)
    assert plan["total_dv_m_s"] == pytest.approx(s.total_delta_v, abs=1e-6)
    assert plan["feasible"] == s.feasible and plan["verification"]["ok"] == s.verified
    impulses = [imp for leg in plan["legs"] for imp in leg["impulses"]]
    assert len(impulses) == len(s.impulses)
    for mine, theirs in zip(impulses, s.impulses):
        at = (theirs.stamp.sec - req.servicer.epoch.sec) + (theirs.stamp.nanosec - req.servicer.epoch.nanosec) * 1e-9
        assert mine["t_s"] == pytest.approx(at, abs=1e-6)
        v = theirs.delta_v
        assert mine["dv_m_s"] == pytest.approx([v.x, v.y, v.z], abs=1e-6)


def test_action_feedback_every_generation_and_cancel(planner):
    proc, client, rec = planner
    req = example_request(generations=12, seed=3, algorithm="hega")
    from msfi_msgs.action import PlanInspection as PlanAction
    g = PlanAction.Goal(servicer=req.servicer, target_ids=req.target_ids, settings=req.settings)
    fbs = []
    fut = client.act.send_goal_async(g, feedback_callback=lambda m: fbs.append(m.feedback))
    assert client.spin_until(fut.done, 30)
    handle = fut.result()
    assert handle.accepted
    res_fut = handle.get_result_async()
    assert client.spin_until(res_fut.done, 300)
    result = res_fut.result().result
    assert result.error_code == CODES.SUCCESS, result.message
    assert [f.generation for f in fbs] == list(range(1, 13))
    assert all(f.generations == 12 for f in fbs) and fbs[-1].evaluations >= 12 * 120
    # cancel a long run mid-way: CANCELED within a generation, with the best plan so far
    g.settings.generations = 100000
    fbs.clear()
    fut = client.act.send_goal_async(g, feedback_callback=lambda m: fbs.append(m.feedback))
    assert client.spin_until(fut.done, 30)
    handle = fut.result()
    assert client.spin_until(lambda: len(fbs) >= 3, 120)
    at_cancel = len(fbs)
    cancel = handle.cancel_goal_async()
    assert client.spin_until(cancel.done, 30)
    res_fut = handle.get_result_async()
    assert client.spin_until(res_fut.done, 60)
    result = res_fut.result().result
    assert result.error_code == CODES.CANCELED
    assert res_fut.result().status == 5              # GoalStatus.STATUS_CANCELED
    assert len(result.schedule.impulses) > 0 and result.schedule.sequence
    assert len(fbs) <= at_cancel + 3, "stopped within about a generation of the cancel"


def planned_or_named(resp) -> list:
    """The response's sequence, or, when the pre-check found that no plan can exist (no legs), the
    targets its message names (docs/spec/ROS.md: NO_FEASIBLE_PLAN)."""
    if resp.schedule.sequence:
        return list(resp.schedule.sequence)
    assert resp.error_code == CODES.NO_FEASIBLE_PLAN and "no plan can exist" in resp.message, resp.message
    return re.findall(r"target (\S+): ", resp.message)


def test_busy_while_a_plan_runs_and_inputs_keep_arriving(planner):
    proc, client, rec = planner
    handle, fbs = start_long_goal(client, seed=5, min_feedback=2)
    busy = client.call(example_request(), timeout=30)
    assert busy.error_code == CODES.BUSY and "already running" in busy.message
    assert len(fbs) < 1000                              # the long plan is still running
    # the catalogue still takes TLEs during the plan
    client.publish_tles([("25544", "ISS", *ISS)])
    handle.cancel_goal_async()
    res_fut = handle.get_result_async()
    assert client.spin_until(res_fut.done, 60)
    assert res_fut.result().result.error_code == CODES.CANCELED
    resp = client.call(example_request(ids=["25544", "1"], population=40, generations=3, algorithm="hega"), timeout=120)
    assert resp.error_code in (CODES.SUCCESS, CODES.NO_FEASIBLE_PLAN), resp.message
    # the TLE received during the plan is in the catalogue: planned, or (the ISS cannot be flown past
    # from example 2's sun-synchronous plane within the relative-speed bound) named by the pre-check
    assert "25544" in planned_or_named(resp)


def bad(req, **changes):
    r = copy.deepcopy(req)
    for path, value in changes.items():
        obj = r
        parts = path.split("__")
        for p in parts[:-1]:
            obj = getattr(obj, p)
        setattr(obj, parts[-1], value)
    return r


def test_bad_requests_get_their_code_and_the_node_keeps_serving(planner):
    proc, client, rec = planner
    ok = example_request(population=40, generations=2, algorithm="hega")
    cases = [
        (bad(ok, target_ids=["1", "no-such"]), CODES.UNKNOWN_TARGET, "no-such"),
        (bad(ok, servicer__position__x=1000.0, servicer__position__y=0.0, servicer__position__z=0.0),
         CODES.INVALID_REQUEST, "surface"),
        (bad(ok, servicer__velocity__x=20000.0), CODES.INVALID_REQUEST, "not bound"),
        (bad(ok, servicer__position__y=float("nan")), CODES.INVALID_REQUEST, "NaN"),
        (bad(ok, settings__method="magic"), CODES.INVALID_REQUEST, "method"),
        (bad(ok, servicer__epoch__sec=0), CODES.INVALID_REQUEST, "epoch"),
        (bad(ok, target_ids=["1", "1"]), CODES.INVALID_REQUEST, "repeat"),
    ]
    for req, code, needle in cases:
        resp = client.call(req, timeout=60)
        assert resp.error_code == code, (needle, resp.error_code, resp.message)
        assert needle in resp.message, resp.message
        assert os.path.isfile(resp.record_path)          # every request has its log
    resp = client.call(example_request(population=40, generations=2, algorithm="hega"), timeout=120)
    assert resp.error_code in (CODES.SUCCESS, CODES.NO_FEASIBLE_PLAN)
    assert proc.poll() is None


def test_malformed_tle_and_bad_sun_vectors_are_rejected_by_name(tmp_path):
    proc, env, _ = start_planner(tmp_path)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    try:
        broken = ISS[1][:-1] + str((int(ISS[1][-1]) + 1) % 10)
        client.publish_tles([("good", "ISS", *ISS), ("bad-1", "broken", ISS[0], broken)])
        for v in ((0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (float("nan"), 0.0, 1.0)):
            client.publish_sun(*v)
        resp = client.call(bad(example_request(population=40, generations=2, algorithm="hega"), target_ids=[]), timeout=120)
        assert resp.error_code in (CODES.SUCCESS, CODES.NO_FEASIBLE_PLAN), resp.message
        assert planned_or_named(resp) == ["good"]          # bad-1 was not taken into the catalogue
        assert "sun: analytic" in resp.message               # every sun vector was refused
        unknown = client.call(bad(example_request(generations=2), target_ids=["bad-1"]), timeout=60)
        assert unknown.error_code == CODES.UNKNOWN_TARGET
    finally:
        client.close()
        code, out = stop_planner(proc)
    assert code == 0
    assert "rejected 1 TLE(s): id='bad-1'" in out and "checksum" in out
    assert out.count("rejected sun_vector") == 3


def test_empty_catalogue_is_an_invalid_request(tmp_path):
    proc, env, _ = start_planner(tmp_path)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    try:
        resp = client.call(bad(example_request(generations=2), target_ids=[]), timeout=60)
        assert resp.error_code == CODES.INVALID_REQUEST and "no targets" in resp.message
    finally:
        client.close()
        assert stop_planner(proc)[0] == 0


def test_mcap_layout_is_rosbag2s(planner):
    proc, client, rec = planner
    files = sorted(rec.glob("*.mcap"))
    assert files
    for f in files:
        with open(f, "rb") as fh:
            reader = make_reader(fh)
            header = reader.get_header()
            assert header.profile == "ros2"
            summary = reader.get_summary()
            assert summary is not None and summary.statistics.message_count > 0
            for schema in summary.schemas.values():
                assert schema.encoding == "ros2msg"
                text = schema.data.decode()
                for dep in {l.split()[0] for l in text.splitlines() if "/" in l.split("#")[0][:40] and l.split()}:
                    if dep.startswith(("MSG:", "=")):
                        continue
                    pkg, _, name = dep.split("[")[0].partition("/")
                    assert f"MSG: {pkg}/{name}" in text, f"{schema.name} lacks the definition of {dep}"
            for channel in summary.channels.values():
                assert channel.message_encoding == "cdr"
                assert channel.topic.startswith("/"), "fully qualified, as rosbag2 records"
                qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
                assert {"history", "depth", "reliability", "durability"} <= set(qos[0])
                # Jazzy's string form (metadata version 9), e.g. reliable / transient_local
                assert qos[0]["reliability"] in ("reliable", "best_effort")
                assert qos[0]["durability"] in ("transient_local", "volatile")
                assert qos[0]["history"] == "keep_last" and qos[0]["liveliness"] == "automatic"
                schema = summary.schemas[channel.schema_id]
                assert channel.metadata["topic_type_hash"] == installed_type_hash(schema.name)
            metadata = {m.name: m.metadata for m in reader.iter_metadata()}
            assert metadata["rosbag2"] == {"ROS_DISTRO": "jazzy"}
            assert metadata["msfi"]["numba_cpu_name"] == "generic"
            for schema, channel, message in reader.iter_messages():
                deserialize_message(message.data, message_class(schema.name))


def installed_type_hash(type_name):
    """The RIHS01 hash of a type, read independently from the rosidl type description JSON."""
    import json
    from pathlib import Path

    from ament_index_python.packages import get_package_share_directory
    pkg, kind, name = type_name.split("/")
    base = name.rpartition("_")[0] if kind != "msg" else name
    desc = json.loads((Path(get_package_share_directory(pkg)) / kind / f"{base}.json").read_text())
    (hit,) = [h["hash_string"] for h in desc["type_hashes"] if h["type_name"] == type_name]
    assert hit.startswith("RIHS01_") and len(hit) == 7 + 64
    return hit


def rosbags_messages(path):
    """Every message of a run log decoded by rosbags, as the README says a reader does it: the
    srv and action part types are registered from the log's own schemas under their names."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    out = []
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for c in reader.connections:
            if c.msgtype not in reader.typestore.fielddefs:
                pkg, _, name = c.msgtype.split("/")
                types = get_types_from_msg(c.msgdef.data, f"{pkg}/msg/{name}")
                types[c.msgtype] = types[f"{pkg}/msg/{name}"]
                reader.typestore.register(types)
        for c, _, raw in reader.messages():
            out.append((c.topic, reader.deserialize(raw, c.msgtype)))
    return out


def test_rosbags_decodes_every_message_of_a_log(planner):
    proc, client, rec = planner
    path = sorted(rec.glob("*.mcap"))[0]
    ours = read_log(path)
    theirs = rosbags_messages(path)
    assert [t for t, _ in theirs] == [t for t, _, _ in ours]
    for (t, a, _), (_, b) in zip(ours, theirs):
        if t.endswith("plan_inspection/response"):
            assert a.error_code == b.error_code and list(a.schedule.sequence) == list(b.schedule.sequence)
            assert a.schedule.total_delta_v == b.schedule.total_delta_v


def start_long_goal(client, seed, min_feedback):
    """Send an action goal that would run 100000 generations; return (handle, feedback list) once
    min_feedback generations have reported."""
    from msfi_msgs.action import PlanInspection as PlanAction
    req = example_request(generations=100000, seed=seed, algorithm="hega")
    g = PlanAction.Goal(servicer=req.servicer, target_ids=req.target_ids, settings=req.settings)
    fbs = []
    fut = client.act.send_goal_async(g, feedback_callback=lambda m: fbs.append(m.feedback))
    assert client.spin_until(fut.done, 30)
    assert client.spin_until(lambda: len(fbs) >= min_feedback, 180)
    return fut.result(), fbs


def children(pid):
    out = []
    for task in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{task}/children") as f:
            out += [int(x) for x in f.read().split()]
    return out


def alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_sigkilled_run_leaves_readable_chunks(tmp_path):
    proc, env, _ = start_planner(tmp_path)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    try:
        client.publish_tles(example_tles())
        start_long_goal(client, seed=2, min_feedback=40)
        workers = children(proc.pid)
        assert workers, "the plan runs in a worker process"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        # the orphaned worker notices and stops within a generation or so
        deadline = time.monotonic() + 30
        while any(alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(alive(w) for w in workers), "a worker outlived its killed planner"
    finally:
        client.close()
    files = list(tmp_path.glob("*.mcap"))
    assert len(files) == 1
    data = files[0].read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n"
    # the standard reader reads the killed file in full, up to the last completed message
    with open(files[0], "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_summary() is None                    # no summary: the run never closed it
        messages = [(channel.topic, deserialize_message(message.data, message_class(schema.name)))
                    for schema, channel, message in reader.iter_messages()]
    feedback = [m for t, m in messages if t == "/plan_inspection/feedback"]
    assert len(feedback) >= 40 and [f.generation for f in feedback] == list(range(1, len(feedback) + 1))
    assert any(t == "/plan_inspection/request" for t, _ in messages)
    # and so does a stream reader, record by record, to the file's end
    records = list(StreamReader(open(files[0], "rb"), skip_magic=False).records)
    assert sum(1 for r in records if type(r).__name__ == "Message") == len(messages)


def test_parameters_declared_with_descriptions_ranges_and_installed_defaults(planner):
    from pathlib import Path

    from ament_index_python.packages import get_package_share_directory
    from rcl_interfaces.srv import DescribeParameters, GetParameters

    from msfi_ros.params import PARAMETERS, yaml_text

    proc, client, rec = planner
    installed = Path(get_package_share_directory("msfi_ros")) / "config" / "planner.yaml"
    assert installed.read_text() == yaml_text(), "config/planner.yaml is stale: run scripts/write-params-yaml"
    defaults = yaml.safe_load(installed.read_text())["msfi_planner"]["ros__parameters"]
    assert set(defaults) == set(PARAMETERS)
    names = list(PARAMETERS)
    desc_cli = client.node.create_client(DescribeParameters, "/msfi_planner/describe_parameters")
    get_cli = client.node.create_client(GetParameters, "/msfi_planner/get_parameters")
    assert desc_cli.wait_for_service(timeout_sec=10) and get_cli.wait_for_service(timeout_sec=10)
    fut = desc_cli.call_async(DescribeParameters.Request(names=names))
    assert client.spin_until(fut.done, 10)
    for name, d in zip(names, fut.result().descriptors):
        default, text, rng = PARAMETERS[name]
        assert d.name == name and d.description == text
        if rng is not None and not isinstance(default, str):
            r = d.integer_range[0] if isinstance(default, int) else d.floating_point_range[0]
            assert (r.from_value, r.to_value) == (rng[0], rng[1]), name
    fut = get_cli.call_async(GetParameters.Request(names=names))
    assert client.spin_until(fut.done, 10)
    from rclpy.parameter import parameter_value_to_python
    values = [parameter_value_to_python(v) for v in fut.result().values]
    for name, value in zip(names, values):
        if name == "record_directory":
            continue                                   # set on the command line by the test
        assert value == defaults[name] or (isinstance(value, float) and math.isclose(value, defaults[name])), name


def test_sigint_during_a_plan_finishes_the_log_and_exits_cleanly(tmp_path):
    proc, env, _ = start_planner(tmp_path)
    client = Client(int(env["ROS_DOMAIN_ID"]))
    try:
        client.publish_tles(example_tles())
        start_long_goal(client, seed=4, min_feedback=3)
        workers = children(proc.pid)
        code, out = stop_planner(proc, timeout=60)
    finally:
        client.close()
    assert code == 0, out
    deadline = time.monotonic() + 10       # multiprocessing's resource tracker leaves just after
    while any(alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(alive(w) for w in workers)
    files = list(tmp_path.glob("*.mcap"))
    assert len(files) == 1
    with open(files[0], "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()                       # a finished file has its summary
        assert summary is not None
        topics = {c.topic for c in summary.channels.values()}
    assert "/plan_inspection/response" in topics and "/impulse_schedule" in topics
    resp = [m for t, m, _ in read_log(files[0]) if t == "/plan_inspection/response"][-1]
    assert resp.error_code == CODES.CANCELED and len(resp.schedule.impulses) > 0
