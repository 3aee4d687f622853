"""The flyby's standoff and keep-out (issue 20): the aim point, the closest approach found by
root-finding against dense sampling, the IC repair's keep-out set against a dense speed grid, a
planned standoff flown and verified, and standoff 0 as the paper's model."""
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_repair_sets import GRID, analytic, direct, geometry, near_boundary, vectors

from msfi_core.astro import kepler
from msfi_core.model.problem import Problem
from msfi_core.model.repair import feasible_speeds
from msfi_core.model.scenario import ScenarioError, builtin_scenario
from msfi_core.model.standoff import aim_offset, aim_point
from msfi_core.pipeline import optimize
from msfi_core.plans.approach import closest, minima
from msfi_core.plans.verify import verify_plan


def test_the_aim_point_is_radial_on_the_sunlit_side_and_the_target_at_zero():
    r = np.array([[7000.0, 0.0, 0.0], [0.0, 6900.0, 0.0]])
    sun = np.array([[0.6, 0.8, 0.0], [0.0, -1.0, 0.0]])
    off = aim_offset(r, sun, 2.0)
    np.testing.assert_allclose(off, [[2.0, 0.0, 0.0], [0.0, -2.0, 0.0]])
    assert aim_point(r, sun, 0.0) is r or np.array_equal(aim_point(r, sun, 0.0), r)
    np.testing.assert_array_equal(aim_offset(np.zeros((1, 3)), sun[:1], 2.0), np.zeros((1, 3)))


def _two_orbits(seed):
    """The relative motion of two Kepler orbits that pass within a few km of each other near t = 0."""
    rng = np.random.default_rng(seed)
    r = rng.normal(size=3)
    r *= rng.uniform(6700.0, 7500.0) / np.linalg.norm(r)
    v1 = np.cross(rng.normal(size=3), r)
    v1 *= math.sqrt(398600.4418 / np.linalg.norm(r)) / np.linalg.norm(v1)
    v2 = v1 + rng.normal(size=3) * rng.choice([0.01, 0.3, 3.0])
    off = rng.normal(size=3) * rng.uniform(0.2, 5.0) / math.sqrt(3.0)
    t0 = rng.uniform(-100.0, 100.0)           # the pass is near t0, not at the window's centre

    def relative(ts):
        a, va = kepler.propagate(r, v1, np.asarray(ts) - t0)
        b, vb = kepler.propagate(r + off, v2, np.asarray(ts) - t0)
        return a - b, va - vb
    return relative


@pytest.mark.parametrize("seed", range(12))
def test_closest_approach_matches_dense_sampling(seed):
    relative = _two_orbits(seed)
    found = closest(relative, -300.0, 300.0, 2.0)
    ts = np.linspace(-300.0, 300.0, 600_001)             # 1 ms
    dr, _ = relative(ts)
    dist = np.linalg.norm(dr, axis=1)
    k = int(np.argmin(dist))
    assert found.distance_km <= dist[k] + 1e-9           # the root is at least as close as the samples
    assert abs(found.distance_km - dist[k]) < 1e-5       # and within 1 cm of them
    assert abs(found.t_s - ts[k]) < 0.01 or abs(found.distance_km - dist[k]) < 1e-9
    assert all(a.distance_km >= found.distance_km for a in minima(relative, -300.0, 300.0, 2.0))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rdir=vectors, ndir=vectors, vtdir=vectors, sdir=vectors,
       radius=st.floats(6600, 8000), vt_speed=st.floats(6.5, 8.0),
       gamma=st.floats(0.01, math.pi - 0.01), standoff=st.floats(0.5, 10.0), frac=st.floats(0.05, 0.95))
def test_the_keep_out_speed_set_equals_direct_evaluation(rdir, ndir, vtdir, sdir, radius, vt_speed, gamma, standoff,
                                                         frac):
    geo = geometry(rdir, ndir, vtdir, sdir, radius, vt_speed)
    if geo is None:
        return
    r, n, vt, s = geo
    fd_min = frac * standoff
    args = dict(rel_max=math.inf, asl_min=0.0, e_max=0.999, rp_min=0.0, v_min=0.0, v_max=16.0)
    iv = feasible_speeds(gamma, r, vt, s, n, standoff=standoff, fd_min=fd_min, **args)
    want = direct(gamma, r, vt, s, n, args["rel_max"], args["asl_min"], args["e_max"], 0.0, 0.0, 16.0)
    # the flyby distance of each grid speed, straight-line, from the standoff along the radial
    x = r / np.linalg.norm(r)
    y = np.cross(n, x)
    y /= np.linalg.norm(y)
    d = GRID[:, None] * (math.cos(gamma) * x + math.sin(gamma) * y) - vt
    with np.errstate(all="ignore"):
        c = d @ x / np.linalg.norm(d, axis=1)
    want &= standoff * np.sqrt(np.maximum(0.0, 1.0 - c * c)) >= fd_min
    mask = ~near_boundary(iv)
    got = analytic(iv)
    assert np.array_equal(got[mask], want[mask]), (iv, np.nonzero(got[mask] != want[mask])[0][:5])


def test_a_keep_out_must_leave_room_for_the_flybys():
    sc = builtin_scenario("paper_example2")
    with pytest.raises(ScenarioError, match="safety.keep_out_km"):
        sc.with_overrides(safety={"keep_out_km": 1.0})                   # no standoff
    with pytest.raises(ScenarioError, match="safety.keep_out_km"):
        sc.with_overrides(flyby={"standoff_km": 2.0}, safety={"keep_out_km": 2.0})
    ok = sc.with_overrides(flyby={"standoff_km": 2.0}, safety={"keep_out_km": 1.9})
    assert ok.constraints.keep_out_km == 1.9 and ok.flyby.standoff_km == 2.0 and ok.safety.keep_out_km == 1.9


def test_standoff_zero_is_the_papers_model():
    sc = builtin_scenario("paper_example2")
    pb = Problem(sc)
    assert sc.flyby.standoff_km == 0.0 and pb.cand_r is pb.cand_rt


@pytest.mark.parametrize("dynamics", ["two_body", "j2"])
def test_a_standoff_plan_passes_each_target_at_the_standoff_and_verifies(dynamics):
    sc = builtin_scenario("paper_example2").with_overrides(
        target_ids=["1", "2", "3"], flyby={"standoff_km": 2.0}, safety={"keep_out_km": 1.0},
        dynamics={"model": dynamics})
    plan, _, _ = optimize(sc, algorithm="beam", seed=3)
    assert plan["feasible"] and plan["verification"]["ok"], plan["verification"]["failures"]
    for leg, row in zip(plan["legs"], plan["verification"]["legs"]):
        a = leg["approach"]
        assert 1.0 < a["distance_km"] <= 2.0 + 1e-3 and abs(a["t_s"] - leg["flyby_s"]) < 60.0
        assert abs(row["approach_km"] - a["distance_km"]) < 1e-3        # the verifier's own root
        offset = np.asarray(leg["flyby"]["r_km"]) - np.asarray(leg["flyby"]["r_target_km"])
        assert abs(np.linalg.norm(offset) - 2.0) < 1e-3
        assert a["phase_deg"] <= 90.0 + 1e-6
    # the same plan checked against a scenario that aims at the targets' centres fails its miss
    centre = sc.with_overrides(flyby={"standoff_km": 0.0}, safety={"keep_out_km": 0.0})
    report = verify_plan(centre, plan)
    assert not report["ok"] and any("misses the target by" in f for f in report["failures"])


def test_a_target_met_inside_the_keep_out_away_from_its_flyby_is_flagged():
    """The whole mission against the keep-out (plans/safety.py): a target TLE fitted to pass 0.5 km
    from the servicer in the middle of leg 1 is found and flagged; the planned flybys, 2 km away,
    are not."""
    import dataclasses
    import sys

    from conftest import ROOT
    sys.path.insert(0, str(ROOT / "bench"))
    from screen_cases import plant

    from msfi_core.model.scenario import TargetSpec
    from msfi_core.plans.safety import add_keep_out, keep_out_report

    sc = builtin_scenario("tle_demo").with_overrides(
        target_ids=["1", "2"], optimizer={"algorithm": "beam", "beam_width": 4, "seed": 1},
        flyby={"standoff_km": 2.0}, safety={"keep_out_km": 1.0}, dynamics={"model": "j2"})
    plan, _, _ = optimize(sc, verify=False)
    assert plan["feasible"] and "keep_out" not in {v["constraint"] for v in plan["violations"]}
    assert plan["safety"]["screened"] == ["1", "2"] and plan["safety"]["approaches"] == []
    r0, v0 = np.asarray(plan["servicer"]["r_km"]), np.asarray(plan["servicer"]["v_km_s"])
    t_mid = 0.5 * float(plan["legs"][0]["flyby_s"])
    l1, l2 = plant(plan, r0, v0, t_mid, 0.5, 60.0, 92001)
    close = dataclasses.replace(sc, targets=sc.targets + (TargetSpec("92001", "close", tle=(l1, l2)),))
    report = keep_out_report(close, plan)
    hits = [a for a in report["approaches"] if a["object_id"] == "92001"]
    assert hits and min(a["miss_km"] for a in hits) < 1.0 and abs(hits[0]["t_s"] - t_mid) < 60.0
    assert {a["object_id"] for a in report["approaches"]} == {"92001"}
    flagged = json.loads(json.dumps(plan))
    add_keep_out(close, flagged)
    assert not flagged["feasible"]
    v = [v for v in flagged["violations"] if v["constraint"] == "keep_out"]
    assert v and v[0]["leg"] == 1 and v[0]["target"] == "92001" and v[0]["limit"] == 1.0
    # msfi verify finds it on its own DOP853 re-propagation, at the same approach; the plan as made passes
    rep = verify_plan(close, plan)
    found = rep["keep_out"]["approaches"]
    assert [a["target"] for a in found] == ["92001"] and found[0]["leg"] == 1
    assert abs(found[0]["distance_km"] - hits[0]["miss_km"]) < 0.02 and abs(found[0]["t_s"] - hits[0]["t_s"]) < 2.0
    assert not rep["ok"] and any("passes target 92001" in f for f in rep["failures"])
    clean = verify_plan(sc, plan)
    assert clean["keep_out"]["approaches"] == [] and clean["keep_out"]["coasts"] == 6


def test_corrected_flybys_pass_at_the_standoff_on_a_near_coplanar_shell():
    """The J2 correction turns each aim point across the flyby's relative velocity
    (model/standoff.py across_offset): every pass is at the standoff to 2 %. On this 53 deg shell the
    radial aim alone passed one target at 0.74 of the standoff. The verifier takes the plan's aim
    point only if it is the standoff from the target on its sunlit side."""
    import sys

    from conftest import ROOT
    sys.path.insert(0, str(ROOT / "bench"))
    from catalogue_gen import catalogue

    from msfi_core.model.scenario import scenario_from_dict

    sc = scenario_from_dict(catalogue(3)).with_overrides(
        optimizer={"algorithm": "beam", "beam_width": 16, "seed": 1},
        flyby={"standoff_km": 2.0}, safety={"keep_out_km": 1.0}, dynamics={"model": "j2"})
    plan, _, _ = optimize(sc)
    assert plan["dynamics"]["corrected"] and plan["feasible"] and plan["verification"]["ok"], \
        plan["verification"]["failures"]
    for leg, row in zip(plan["legs"], plan["verification"]["legs"]):
        assert abs(leg["approach"]["distance_km"] / 2.0 - 1.0) < 0.02, leg["approach"]
        assert abs(row["approach_km"] / 2.0 - 1.0) < 0.02
        off = np.asarray(leg["flyby"]["aim_km"]) - np.asarray(leg["flyby"]["r_target_km"])
        assert abs(np.linalg.norm(off) - 2.0) < 1e-9
        assert float(np.dot(off, aim_offset(leg["flyby"]["r_target_km"], _sun(sc, leg), 1.0))) > 0.0
    moved = json.loads(json.dumps(plan))
    moved["legs"][1]["flyby"]["aim_km"][0] += 0.5
    report = verify_plan(sc, moved)
    assert not report["ok"] and any("leg 2" in f and "aim point" in f for f in report["failures"])


def _sun(sc, leg):
    from msfi_core.astro.sun import sun_direction
    return sun_direction(*sc.clock.tt(float(leg["flyby_s"])))
