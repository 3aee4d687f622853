"""The plan's scene (plans/scene.py), which the node publishes as plan_markers and msfi report draws
as scene.png: every primitive where the plan says it is."""
import warnings

import numpy as np
import pytest

from msfi_core.plans.report import write_report
from msfi_core.plans.scene import ARROW_KM_PER_M_S, plan_scene
from msfi_core.plans.trajectory import pre_impulse_states

warnings.filterwarnings("ignore", message=".*dubious year.*")


@pytest.fixture(scope="module")
def planned(tle_demo_beam_plan):
    return tle_demo_beam_plan


def test_the_scene_holds_the_plan(planned):
    sc, plan = planned
    targets = {t.id: t for t in sc.build_targets(list(plan["sequence"]))}
    scene = plan_scene(plan, sc.servicer.r0, sc.servicer.v0, targets)
    by = {}
    for p in scene:
        by.setdefault(p.ns, []).append(p)
    assert {k: len(v) for k, v in by.items()} == {"trajectory": 1, "target": 3, "keep_out": 3, "target_arc": 3,
                                                   "impulse": 6}
    path = by["trajectory"][0].points
    for leg, target, keep, arc in zip(plan["legs"], by["target"], by["keep_out"], by["target_arc"]):
        at = np.asarray(leg["flyby"]["r_target_km"])
        assert target.label == leg["target"] and np.allclose(target.points[0], at)
        assert keep.radius_km == plan["safety"]["keep_out_km"] == 1.0
        assert np.linalg.norm(arc.points[len(arc.points) // 2] - at) < 1e-6      # the arc's middle: the flyby
        assert np.min(np.linalg.norm(path - np.asarray(leg["flyby"]["r_km"]), axis=1)) < 1e-3   # the miss
        assert 1.5 < np.linalg.norm(np.asarray(leg["flyby"]["r_km"]) - at) < 2.5    # the standoff, 2 km
    dvs = [np.asarray(i["dv_m_s"]) for leg in plan["legs"] for i in leg["impulses"]]
    for arrow, dv, (_, _, _, r, _) in zip(by["impulse"], dvs, pre_impulse_states(sc.servicer.r0, sc.servicer.v0, plan)):
        assert np.allclose(arrow.points[0], r) and np.allclose(arrow.points[1] - arrow.points[0], dv * ARROW_KM_PER_M_S)
    assert "target_arc" not in {p.ns for p in plan_scene(plan, sc.servicer.r0, sc.servicer.v0)}


def test_msfi_report_draws_the_scene(planned, tmp_path):
    sc, plan = planned
    paths = write_report(plan, tmp_path, scenario=sc)
    scene = tmp_path / "scene.png"
    assert scene in paths and scene.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and scene.stat().st_size > 20_000
