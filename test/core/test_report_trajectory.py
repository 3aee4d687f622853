"""Trajectory sampling along a plan and the PNG report."""
import json
import warnings

import numpy as np
import pytest

from msfi_core.cli import main
from msfi_core.model.scenario import builtin_scenario
from msfi_core.plans.report import write_report
from msfi_core.plans.trajectory import sample_plan
from msfi_core.pipeline import optimize

warnings.filterwarnings("ignore", message=".*dubious year.*")


@pytest.fixture(scope="module")
def plan_and_scenario():
    sc = builtin_scenario("paper_example2").with_overrides(
        target_ids=["1", "2", "3"], optimizer=dict(population=60, generations=10))
    plan, _, _ = optimize(sc, seed=5, verify=False)
    return plan, sc


def test_samples_pass_through_every_flyby(plan_and_scenario):
    plan, sc = plan_and_scenario
    t, r, v = sample_plan(sc.servicer.r0, sc.servicer.v0, plan, step_s=120.0)
    assert np.all(np.diff(t) >= 0) and t[0] == 0.0 and t[-1] == plan["legs"][-1]["flyby_s"]
    assert np.allclose(r[0], sc.servicer.r0)
    for leg in plan["legs"]:
        k = np.nonzero(t == leg["flyby_s"])[0]
        assert k.size >= 1
        assert np.linalg.norm(r[k[-1]] - np.array(leg["flyby"]["r_km"])) < 1.0
        assert np.linalg.norm(v[k[-1]] - np.array(leg["flyby"]["v_servicer_km_s"])) < 1e-3
    steps = np.diff(t)
    assert steps.max() <= 120.0 + 1e-9
    with pytest.raises(ValueError):
        sample_plan(sc.servicer.r0, sc.servicer.v0, plan, step_s=0.0)


def test_report_writes_five_pngs(plan_and_scenario, tmp_path, capsys):
    plan, sc = plan_and_scenario
    paths = write_report(plan, tmp_path / "direct", scenario=sc)
    assert [p.name for p in paths] == ["trajectory.png", "scene.png", "convergence.png", "elements.png", "flybys.png"]
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(json.dumps(plan))
    assert main(["report", str(plan_file), "--out", str(tmp_path / "cli")]) == 0   # servicer from the plan
    assert sorted(p.name for p in (tmp_path / "cli").iterdir()) == ["convergence.png", "elements.png", "flybys.png",
                                                                     "scene.png", "trajectory.png"]


def test_the_relative_motion_figure_passes_each_target_at_its_closest_approach(tmp_path):
    """report.relative_motion (the flybys.png figure): in the target's local frame, about each flyby
    of a j2 plan with a 2 km standoff, the least distance is the plan's closest approach (found by
    range-rate roots), the pass lies on the sunlit side, and the straight-line stand-in without the
    scenario agrees near the pass."""
    from msfi_core.plans.report import relative_motion
    sc = builtin_scenario("tle_demo").with_overrides(
        target_ids=["1", "2"], optimizer={"algorithm": "beam", "beam_width": 4, "seed": 1})
    plan, _, _ = optimize(sc, verify=False)
    targets = {t.id: t for t in sc.build_targets()}
    for k, leg in enumerate(plan["legs"]):
        t, rel, frame = relative_motion(plan, k, targets, span_s=60.0, step_s=0.01)
        d = np.linalg.norm(rel, axis=1)
        q = int(np.argmin(d))
        assert abs(d[q] - leg["approach"]["distance_km"]) < 1e-3
        assert abs(t[q] - (leg["approach"]["t_s"] - leg["flyby_s"])) < 0.05
        assert abs(d[q] / 2.0 - 1.0) < 0.02
        t2, rel2, _ = relative_motion(plan, k, None, span_s=60.0, step_s=0.01)
        assert np.linalg.norm(rel2[q] - rel[q]) < 0.01
    paths = write_report(plan, tmp_path, scenario=sc)
    data = paths[-1].read_bytes()
    assert paths[-1].name == "flybys.png" and data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_a_plans_arcs_are_flown_once_and_again_when_it_changes(plan_and_scenario, monkeypatch):
    """The node's path, OEM and markers of one plan sample it once (in the full model that is
    seconds a mission): coast_arcs keeps the last plans' arcs, by their content, read-only; a plan
    with one impulse changed, or another step, is flown again."""
    from collections import OrderedDict

    from msfi_core.plans import trajectory
    plan, sc = plan_and_scenario
    r0, v0 = sc.servicer.r0, sc.servicer.v0
    flown, real = [], trajectory._flown_arcs
    monkeypatch.setattr(trajectory, "_flown_arcs", lambda *a: flown.append(a[3]) or real(*a))
    monkeypatch.setattr(trajectory, "_ARCS", OrderedDict())
    first, again = sample_plan(r0, v0, plan, step_s=90.0), sample_plan(r0, v0, json.loads(json.dumps(plan)), step_s=90.0)
    assert flown == [90.0] and all(np.array_equal(x, y) for x, y in zip(first, again))
    moved = json.loads(json.dumps(plan))
    moved["legs"][0]["impulses"][0]["dv_m_s"][0] += 1.0
    other = sample_plan(r0, v0, moved, step_s=90.0)
    assert flown == [90.0, 90.0] and np.abs(other[1][-1] - first[1][-1]).max() > 1.0
    sample_plan(r0, v0, plan, step_s=120.0)
    assert flown == [90.0, 90.0, 120.0]
    with pytest.raises(ValueError, match="read-only"):
        trajectory.coast_arcs(r0, v0, plan, 90.0)[0].r[0, 0] = 0.0
