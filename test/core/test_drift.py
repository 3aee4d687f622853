"""Missed-burn safety (issue 20, item 4): if an impulse and every later one are not executed, the
free drift stays outside every target's keep-out sphere for safety.drift_horizon_h. A target TLE
fitted to pass 0.5 km from the drift after a missed impulse is flagged by the plan (plans/safety.py,
compiled RK4) and, on its own re-propagation, by the verifier (plans/drift.py, DOP853), at the same
approach; the plan as made (no such object) passes both."""
import dataclasses
import json
import sys

import numpy as np
import pytest
from conftest import ROOT

from msfi_core.astro import dynamics, j2
from msfi_core.model.scenario import TargetSpec, builtin_scenario
from msfi_core.pipeline import optimize
from msfi_core.plans.safety import add_drift, drift_report
from msfi_core.plans.trajectory import coast_samples, pre_impulse_states
from msfi_core.plans.verify import verify_plan

sys.path.insert(0, str(ROOT / "bench"))
from screen_cases import plant_at  # noqa: E402


@pytest.fixture(scope="module")
def planned():
    sc = builtin_scenario("tle_demo").with_overrides(
        target_ids=["1", "2"], optimizer={"algorithm": "beam", "beam_width": 4, "seed": 1},
        flyby={"standoff_km": 2.0}, safety={"keep_out_km": 1.0, "drift_horizon_h": 24.0}, dynamics={"model": "j2"})
    plan, _, _ = optimize(sc)
    return sc, plan


def test_the_plan_and_the_verifier_fly_every_missed_burn(planned):
    sc, plan = planned
    assert plan["feasible"] and plan["verification"]["ok"], plan["verification"]["failures"]
    mine, theirs = plan["safety"]["missed_burn"], plan["verification"]["missed_burn"]
    assert mine["impulses"] == theirs["impulses"] == 4 and mine["horizon_h"] == 24.0
    assert mine["approaches"] == [] and theirs["approaches"] == []


def test_pre_impulse_states_are_the_trajectory_before_each_impulse(planned):
    """Each state is the coast to the impulse's time: the second impulse added to its state and the
    coast to the flyby arrive at the plan's flyby point (to the j2 plan's 0.1 km)."""
    sc, plan = planned
    pre = pre_impulse_states(plan["servicer"]["r_km"], plan["servicer"]["v_km_s"], plan)
    assert [(k, q) for k, q, *_ in pre] == [(1, 1), (1, 2), (2, 1), (2, 2)]
    model = dynamics.model(plan["dynamics"]["model"])
    for k, q, t, r, v in pre:
        leg = plan["legs"][k - 1]
        assert t == leg["impulses"][q - 1]["t_s"]
        if q == 2:
            v2 = v + np.asarray(leg["impulses"][1]["dv_m_s"]) / 1000.0
            r_e, _ = model.propagate(r, v2, np.array([leg["flyby_s"] - t]), j2.pole_at(sc.clock))
            assert np.linalg.norm(np.asarray(r_e).reshape(3) - leg["flyby"]["r_km"]) < 0.1


def test_a_target_met_by_the_drift_after_a_missed_burn_is_flagged_by_plan_and_verifier(planned):
    sc, plan = planned
    _, q, t_i, r, v = pre_impulse_states(plan["servicer"]["r_km"], plan["servicer"]["v_km_s"], plan)[1]   # leg 1, dv2
    model = dynamics.model(plan["dynamics"]["model"])
    t_c = t_i + 5.0 * 3600.0
    ts, rs, vs = coast_samples(model, r, v, t_i, t_c - t_i, 120.0, j2.pole_at(sc.clock))
    l1, l2 = plant_at(plan["epoch"], rs[-1], vs[-1], t_c, 0.5, 60.0, 92002)
    close = dataclasses.replace(sc, targets=sc.targets + (TargetSpec("92002", "drift", tle=(l1, l2)),))
    report = drift_report(close, plan)
    hits = [a for a in report["approaches"] if a["object_id"] == "92002"]
    assert len(hits) == 1, report["approaches"]
    hit = hits[0]
    assert (hit["leg"], hit["impulse"]) == (1, 2) and hit["miss_km"] < 1.0 and abs(hit["t_s"] - t_c) < 60.0
    flagged = json.loads(json.dumps(plan))
    add_drift(close, flagged)
    v = [x for x in flagged["violations"] if x["constraint"] == "missed_burn"]
    assert not flagged["feasible"] and len(v) == 1
    assert (v[0]["leg"], v[0]["impulse"], v[0]["target"], v[0]["after"]) == (1, 2, "92002", "missed-burn drift")
    # the verifier finds it on its own DOP853 drift, at the same approach
    rep = verify_plan(close, plan)
    found = [a for a in rep["missed_burn"]["approaches"] if a["target"] == "92002"]
    assert len(found) == 1 and (found[0]["leg"], found[0]["impulse"]) == (1, 2)
    assert abs(found[0]["distance_km"] - hit["miss_km"]) < 0.02 and abs(found[0]["t_s"] - hit["t_s"]) < 2.0
    assert any("impulse 2 and every later one are missed" in f and "92002" in f for f in rep["failures"])


def test_no_drift_check_without_a_keep_out_or_a_horizon(planned):
    sc, plan = planned
    for safety in ({"drift_horizon_h": 0.0}, {"keep_out_km": 0.0, "drift_horizon_h": 24.0}):
        off = sc.with_overrides(safety=safety)
        assert drift_report(off, plan)["impulses"] == 0
        assert "missed_burn" not in verify_plan(off, plan)


def test_a_plan_that_flies_into_the_earth_is_reported_not_raised(planned):
    """A leg whose first impulse stops the servicer dead: it falls through the Earth's centre, where
    DOP853 gives up. The verifier says so (and the drift after the missed burn is still flown)."""
    sc, plan = planned
    broken = json.loads(json.dumps(plan))
    k, q, t, r, v = pre_impulse_states(plan["servicer"]["r_km"], plan["servicer"]["v_km_s"], plan)[2]  # leg 2, dv1
    broken["legs"][1]["impulses"][0]["dv_m_s"] = [float(x) for x in -v * 1000.0]
    rep = verify_plan(sc, broken)
    assert not rep["ok"] and any(f.startswith("leg 2: not re-propagated further") for f in rep["failures"])
    assert rep["missed_burn"]["impulses"] == 2        # leg 1's two drifts (leg 2 was not flown to its end)


def _leo_starts(n, seed=1):
    """n LEO states (circular to e 0.02, 400-1200 km, any plane) at times over 6 days."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        a, e = 6778.0 + rng.uniform(0.0, 800.0), rng.uniform(0.0, 0.02)
        inc, u = rng.uniform(0.3, 1.7), rng.uniform(0.0, 2.0 * np.pi)
        r = a * (1.0 - e) * np.array([np.cos(u), np.sin(u) * np.cos(inc), np.sin(u) * np.sin(inc)])
        speed = np.sqrt(dynamics.MU_EARTH * (2.0 / np.linalg.norm(r) - 1.0 / a))
        v = speed * np.array([-np.sin(u), np.cos(u) * np.cos(inc), np.cos(u) * np.sin(inc)])
        out.append((float(rng.uniform(0.0, 6 * 86400.0)), np.concatenate([r, v])))
    return out


def test_drifts_flown_together_are_each_drift_flown_alone(monkeypatch):
    """The verifier's drifts integrated together in shifted times (plans/verify.py _drifts) are,
    each at its own mission times, the drift of its own integration at rtol 1e-13 to a metre over a
    day (the keep-out is a kilometre), as the drift flown alone at the verifier's tolerance is."""
    from msfi_core.plans import verify
    monkeypatch.setattr(verify, "DRIFT_BATCH", 6)          # the default's 64 at the cost of a few
    pole = np.array([0.0, 0.002, 1.0]) / np.linalg.norm([0.0, 0.002, 1.0])
    rhs = dynamics.J2.rhs(pole)
    starts = _leo_starts(verify.DRIFT_BATCH + 3)          # a full batch and a short one
    together = list(verify._drifts(starts, 86400.0, rhs, batched=True))
    alone = list(verify._drifts(starts, 86400.0, rhs, batched=False))
    assert len(together) == len(alone) == len(starts)
    worst = {"together": 0.0, "alone": 0.0}
    for (t_i, y), a, b in zip(starts, together, alone):
        ref = verify._dense(y, t_i, t_i + 86400.0, rhs, 1e-13)
        ts = np.linspace(t_i, t_i + 86400.0, 97)
        r_ref, v_ref = ref(ts)
        assert np.allclose(a(ts[:1])[0], y[:3], atol=1e-9)             # it starts where its state is
        worst["together"] = max(worst["together"], float(np.abs(a(ts)[0] - r_ref).max()))
        worst["alone"] = max(worst["alone"], float(np.abs(b(ts)[0] - r_ref).max()))
    assert worst["together"] < 1e-3 and worst["alone"] < 1e-3, worst


def test_a_drift_that_fails_in_a_batch_is_flown_alone_and_the_others_kept():
    """A state at rest falls through the Earth's centre, where DOP853 gives up: the batch is flown
    again drift by drift; that drift is its error, the others their own drifts."""
    from msfi_core.plans import verify
    rhs = dynamics.TWO_BODY.rhs(None)
    starts = _leo_starts(3, seed=2)
    starts.insert(1, (1000.0, np.array([7000.0, 0.0, 0.0, 0.0, 0.0, 0.0])))
    out = list(verify._drifts(starts, 86400.0, rhs, batched=True))
    assert isinstance(out[1], RuntimeError)
    for (t_i, y), got in zip(starts[::2] + starts[3:], out[::2] + out[3:]):
        ts = np.linspace(t_i, t_i + 86400.0, 25)
        want = verify._dense(y, t_i, t_i + 86400.0, rhs, verify.DRIFT_TOL)(ts)[0]
        assert np.abs(got(ts)[0] - want).max() < 1e-9
