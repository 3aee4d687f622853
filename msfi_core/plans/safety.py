"""The keep-out over the whole mission (issue 20): the servicer never comes within
`safety.keep_out_km` of any target, at its flyby or at any other time.

A flyby's own pass is the constraint table's ``flyby_distance`` row (held by the search, checked
per leg by the plan and the verifier). The rest of the mission, e.g. a later revolution near a
target already visited or a pass near one not yet visited, is screened here with the conjunction
screen (plans/screen.py: radius band, time filter, range-rate roots) against the scenario's TLE
targets, with the keep-out as its threshold: every approach it finds is inside the keep-out, so a
violation (``keep_out``, after "safety screen"). Element targets (the paper's scenarios, which
have no keep-out) are not screened, and the plan says so.
"""
from __future__ import annotations

import numpy as np

from msfi_core.astro.tle import parse_tle
from msfi_core.plans.screen import screen


def keep_out_report(scenario, plan: dict) -> dict:
    """{"keep_out_km", "screened": target ids, "not_screened": element target ids, "approaches":
    [approach dicts of plans/screen.py inside the keep-out]} for a plan with legs."""
    keep_out = scenario.constraints.keep_out_km
    tle = [(t.id, t.name, parse_tle(*t.tle)) for t in scenario.targets if t.tle is not None]
    other = [t.id for t in scenario.targets if t.tle is None]
    out = {"keep_out_km": keep_out, "screened": [i for i, _, _ in tle], "not_screened": other, "approaches": []}
    if keep_out <= 0.0 or not tle or not plan.get("legs"):
        return out
    sv = plan["servicer"]
    res = screen(plan, np.asarray(sv["r_km"], dtype=float), np.asarray(sv["v_km_s"], dtype=float), tle,
                 threshold_km=keep_out)
    out["approaches"] = res["approaches"]
    return out


def add_keep_out(scenario, plan: dict) -> None:
    """The whole-mission keep-out into the plan: plan["safety"] (keep_out_report), a violation per
    approach inside it, and feasible false if any."""
    if scenario.constraints.keep_out_km <= 0.0:
        return
    report = keep_out_report(scenario, plan)
    plan["safety"] = report
    ends = [float(leg["flyby_s"]) for leg in plan["legs"]]
    for a in report["approaches"]:
        leg = next((k + 1 for k, t in enumerate(ends) if a["t_s"] <= t + 1.0), len(ends))   # the leg it is on
        plan["violations"].append({"leg": leg, "constraint": "keep_out", "value": a["miss_km"],
                                   "limit": report["keep_out_km"], "target": a["object_id"],
                                   "t_s": a["t_s"], "after": "safety screen"})
    if report["approaches"]:
        plan["feasible"] = False
