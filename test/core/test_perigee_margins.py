"""The j2 search's perigee margin tried in turn (issue 42, item 1; pipeline.perigee_margins): with a
time limit and the margin by inclination, the search runs at the 25 km floor and at the
inclination's margin, each in its own share of the time, and the cheapest corrected plan that holds
every check is kept."""
from __future__ import annotations

import math

import pytest

from msfi_core.astro.constants import R_EARTH
from msfi_core.astro.tle import elements_to_tle
from msfi_core.model import layout
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import scenario_from_dict
from msfi_core.pipeline import (J2_PERIGEE_MARGIN_KM, VERIFY_S_PER_LEG, _chosen_rung, _rung_ends, optimize,
                                perigee_margins, search_limit)

EPOCH = "2024-05-02T06:00:00Z"


def _low_shell(inc_deg: float = 28.5) -> dict:
    """Three targets near a circular servicer plane at 450 km, inclination inc_deg."""
    a = R_EARTH + 450.0
    els = [("L1", {"a_km": a + 12.0, "e": 0.001, "i_deg": inc_deg + 0.4, "raan_deg": 42.0, "argp_deg": 20.0,
                   "nu_deg": 60.0}),
           ("L2", {"a_km": a - 10.0, "e": 0.002, "i_deg": inc_deg - 0.3, "raan_deg": 38.5, "argp_deg": 80.0,
                   "nu_deg": 190.0}),
           ("L3", {"a_km": a + 25.0, "e": 0.001, "i_deg": inc_deg + 0.2, "raan_deg": 41.0, "argp_deg": 150.0,
                   "nu_deg": 300.0})]
    return {"name": "low shell", "epoch": EPOCH,
            "servicer": {"elements": {"a_km": a, "e": 0.0, "i_deg": inc_deg, "raan_deg": 40.0, "argp_deg": 0.0,
                                      "nu_deg": 0.0}, "mass_kg": 2000.0, "isp_s": 290.82},
            "targets": [{"id": tid, "name": tid, "tle": list(elements_to_tle(81000 + k, tid, el, EPOCH))}
                        for k, (tid, el) in enumerate(els, start=1)],
            "optimizer": {"population": 40, "generations": 6, "seed": 4}, "dynamics": {"model": "j2"}}


def test_the_margins_tried_by_inclination_model_and_setting():
    low = Problem(scenario_from_dict(_low_shell(28.5)))
    formula = layout.j2_perigee_margin_km(low)
    assert formula == pytest.approx(25.0 + 100.0 * (8 * math.cos(math.radians(28.5)) ** 2 - 2) / 6, abs=1.0)
    assert perigee_margins(low) == [J2_PERIGEE_MARGIN_KM, formula]
    # near-polar: the inclination's margin is the floor itself, tried once
    assert perigee_margins(Problem(scenario_from_dict(_low_shell(97.8)))) == [None]
    # a margin the user set is the one margin, and two-body has none
    fixed = dict(_low_shell(28.5), dynamics={"j2_margin_perigee_km": 60.0})
    assert perigee_margins(Problem(scenario_from_dict(fixed))) == [None]
    two_body = dict(_low_shell(28.5), dynamics={"model": "two_body"})
    assert perigee_margins(Problem(scenario_from_dict(two_body))) == [None]


def test_each_margin_gets_its_share_of_the_search_and_of_the_correction():
    pb = Problem(scenario_from_dict(_low_shell()))
    t0 = 1000.0
    search = search_limit(60.0, pb.n, pb.dynamics)
    verify = VERIFY_S_PER_LEG * pb.n
    # one margin: the search's share, then the correction until the verification's share (as before)
    assert _rung_ends(60.0, pb, False, 1, t0) == [pytest.approx((t0 + search, t0 + 60.0 - verify))]
    (s1, c1), (s2, c2) = _rung_ends(60.0, pb, False, 2, t0)
    correct = 60.0 - verify - search
    assert s1 == pytest.approx(t0 + search / 2) and c1 == pytest.approx(s1 + correct / 2)
    assert s2 == pytest.approx(c1 + search / 2) and c2 == pytest.approx(t0 + 60.0 - verify)
    assert _rung_ends(None, pb, False, 2, t0) == [(None, None), (None, None)]


def test_the_cheapest_feasible_plan_of_the_margins_is_kept():
    def rung(margin, dv, ok):
        return (margin, {"total_dv_m_s": dv, "feasible": ok}, None, None)
    assert _chosen_rung([rung(25.0, 300.0, True), rung(96.0, 500.0, True)])[0] == 25.0
    assert _chosen_rung([rung(25.0, 300.0, False), rung(96.0, 500.0, True)])[0] == 96.0
    assert _chosen_rung([rung(25.0, 600.0, True), rung(96.0, 500.0, True)])[0] == 96.0
    # none feasible: the widest margin's, the answer of that margin alone
    assert _chosen_rung([rung(25.0, 300.0, False), rung(96.0, 500.0, False)])[0] == 96.0


def test_a_time_limited_j2_plan_tries_both_margins_and_keeps_the_cheaper():
    sc = scenario_from_dict(_low_shell())
    plan, best, _ = optimize(sc, time_limit_s=10.0)
    tried = plan["dynamics"]["perigee_margins"]
    formula = layout.j2_perigee_margin_km(Problem(sc))
    assert [t["margin_km"] for t in tried] == [pytest.approx(J2_PERIGEE_MARGIN_KM), pytest.approx(formula)]
    assert sum(t["chosen"] for t in tried) == 1
    chosen = next(t for t in tried if t["chosen"])
    feasible = [t["total_dv_m_s"] for t in tried if t["feasible"]]
    assert feasible, tried
    assert chosen["feasible"] and chosen["total_dv_m_s"] == min(feasible)
    assert plan["total_dv_m_s"] == pytest.approx(chosen["total_dv_m_s"])
    assert plan["dynamics"]["search_margin_perigee_km"] == pytest.approx(chosen["margin_km"])
    assert plan["feasible"] and plan["verification"]["ok"], plan["verification"].get("failures")
    # every leg holds the perigee bound itself once corrected, whichever margin its search held
    assert min(leg["perigee_alt_min_km"] for leg in plan["legs"]) >= sc.constraints.perigee_alt_min_km


def test_without_a_time_limit_the_search_holds_the_inclinations_margin_once():
    sc = scenario_from_dict(_low_shell())
    plan, _, _ = optimize(sc, algorithm="hega", verify=False)
    assert "perigee_margins" not in plan["dynamics"]
    assert plan["dynamics"]["search_margin_perigee_km"] == pytest.approx(layout.j2_perigee_margin_km(Problem(sc)))
