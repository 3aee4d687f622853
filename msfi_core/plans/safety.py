"""The keep-out over the whole mission: the servicer never comes within
`safety.keep_out_km` of any target, at its flyby or at any other time.

A flyby's own pass is the constraint table's ``flyby_distance`` row (held by the search, checked
per leg by the plan and the verifier). The rest of the mission, e.g. a later revolution near a
target already visited or a pass near one not yet visited, is screened here with the conjunction
screen (plans/screen.py: radius band, time filter, range-rate roots) against the scenario's TLE
targets, with the keep-out as its threshold: every approach it finds is inside the keep-out, so a
violation (``keep_out``, after "safety screen"). Element targets (the paper's scenarios, which
have no keep-out) are not screened, and the plan says so.

The other objects: the plan is screened against a catalogue (the node: every TLE
it holds; the CLI: ``msfi plan --screen FILE``) with the threshold ``safety.screen_km``. Every
approach under it is listed in ``plan["safety"]["screen"]`` (object, time, miss distance, relative
speed); one inside the keep-out is a violation (``keep_out``, the object as its target, after
"conjunction screen"): the keep-out sphere holds about every object, not only the targets.

Missed-burn safety: for every impulse, the servicer's state just before it
(plans/trajectory.py pre_impulse_states) coasts in the plan's model for ``safety.drift_horizon_h``
as if it and every later impulse were not executed; the same screen against the TLE targets with
the keep-out as its threshold finds every approach inside it: a ``missed_burn`` violation naming
the impulse (leg, index) and the approach (target, time, distance, relative speed).

The servicer's dv budget (``servicer.dv_budget_m_s``; each servicer's own in a campaign):
the plan's total dv above it is a ``servicer_dv_budget`` violation (add_budget); a last flyby after
the mission's end (``constraints.mission_time_max_h``) a ``mission_time`` one.

These mission-level checks are the rows of model/constraints.py ``MISSION``.
"""
from __future__ import annotations

import numpy as np

from msfi_core.astro.tle import parse_tle
from msfi_core.plans.screen import STEP_S as SCREEN_STEP_S
from msfi_core.plans.screen import screen, screen_coast
from msfi_core.plans.trajectory import coast_samples_many, plan_model, pre_impulse_states


def _tle_targets(scenario):
    return [(t.id, t.name, parse_tle(*t.tle)) for t in scenario.targets if t.tle is not None]


def drift_checked(scenario) -> bool:
    """Whether the missed-burn drift is checked: a keep-out, a horizon and TLE targets."""
    c = scenario.constraints
    return c.keep_out_km > 0.0 and c.drift_horizon_h > 0.0 and any(t.tle is not None for t in scenario.targets)


def drift_report(scenario, plan: dict) -> dict:
    """{"horizon_h", "keep_out_km", "impulses": how many drifts were flown, "approaches": [{"leg",
    "impulse", "t_impulse_s", and the approach dict of plans/screen.py}]} of the missed-burn check."""
    c = scenario.constraints
    out = {"horizon_h": c.drift_horizon_h, "keep_out_km": c.keep_out_km, "impulses": 0, "approaches": []}
    if not drift_checked(scenario) or not plan.get("legs"):
        return out
    tle = _tle_targets(scenario)
    sv = plan["servicer"]
    horizon = c.drift_horizon_h * 3600.0
    # the states before the impulses from the coasts the whole-mission screen flew (plans/trajectory.py),
    # and every drift flown at once (the full model's on every core)
    pre = pre_impulse_states(sv["r_km"], sv["v_km_s"], plan, step_s=SCREEN_STEP_S)
    model, pole = plan_model(plan)
    drifts = coast_samples_many(model, [(r, v, t_i, horizon) for _, _, t_i, r, v in pre], SCREEN_STEP_S, pole)
    for (leg, q, t_i, r, v), samples in zip(pre, drifts):
        res = screen_coast(plan, r, v, t_i, horizon, tle, threshold_km=c.keep_out_km, samples=samples)
        out["impulses"] += 1
        out["approaches"] += [dict(a, leg=leg, impulse=q, t_impulse_s=t_i) for a in res["approaches"]]
    return out


def add_drift(scenario, plan: dict) -> None:
    """The missed-burn check into the plan: plan["safety"]["missed_burn"] (drift_report) and a
    missed_burn violation per approach inside the keep-out (feasible false)."""
    report = drift_report(scenario, plan)
    if not report["impulses"]:
        return
    plan.setdefault("safety", {"keep_out_km": scenario.constraints.keep_out_km})["missed_burn"] = report
    for a in report["approaches"]:
        plan["violations"].append({"leg": a["leg"], "constraint": "missed_burn", "value": a["miss_km"],
                                   "limit": report["keep_out_km"], "target": a["object_id"], "impulse": a["impulse"],
                                   "t_s": a["t_s"], "after": "missed-burn drift"})
        plan["feasible"] = False


def keep_out_report(scenario, plan: dict) -> dict:
    """{"keep_out_km", "screened": target ids, "not_screened": element target ids, "approaches":
    [approach dicts of plans/screen.py inside the keep-out]} for a plan with legs."""
    keep_out = scenario.constraints.keep_out_km
    tle = _tle_targets(scenario)
    other = [t.id for t in scenario.targets if t.tle is None]
    out = {"keep_out_km": keep_out, "screened": [i for i, _, _ in tle], "not_screened": other, "approaches": []}
    if keep_out <= 0.0 or not tle or not plan.get("legs"):
        return out
    sv = plan["servicer"]
    res = screen(plan, np.asarray(sv["r_km"], dtype=float), np.asarray(sv["v_km_s"], dtype=float), tle,
                 threshold_km=keep_out)
    out["approaches"] = res["approaches"]
    return out


def _leg_of(plan: dict, t_s: float) -> int:
    """The leg (1-based) a mission time falls on (after the last flyby: the last leg)."""
    ends = [float(leg["flyby_s"]) for leg in plan["legs"]]
    return next((k + 1 for k, t in enumerate(ends) if t_s <= t + 1.0), len(ends))


def add_screen(scenario, plan: dict, objects) -> None:
    """The conjunction screen of the plan against objects ([(id, name, Tle)], plans/screen.py's
    read_catalogue) with threshold safety.screen_km, the plan's targets left out (add_keep_out
    covers them): plan["safety"]["screen"], and a keep_out violation per approach inside the
    keep-out (feasible false). Nothing at screen_km 0, without legs or without objects."""
    threshold = scenario.constraints.screen_km
    if threshold <= 0.0 or objects is None or not plan.get("legs"):
        return
    sv = plan["servicer"]
    # the plan's targets, by id (the node's catalogue) or by catalogue number (a TLE file's ids)
    numbers = {parse_tle(*t.tle).catalog_number for t in scenario.targets if t.tle is not None}
    ids = {t.id for t in scenario.targets}
    others = [o for o in objects if o[0] not in ids and o[2].catalog_number not in numbers]
    res = screen(plan, np.asarray(sv["r_km"], dtype=float), np.asarray(sv["v_km_s"], dtype=float), others,
                 threshold_km=threshold)
    res["objects"] = len(objects)
    section = plan.setdefault("safety", {"keep_out_km": scenario.constraints.keep_out_km})
    section["screen"] = {k: res[k] for k in ("threshold_km", "objects", "screened", "after_band", "approaches")}
    keep_out = scenario.constraints.keep_out_km
    for a in res["approaches"]:
        if a["miss_km"] < keep_out:
            plan["violations"].append({"leg": _leg_of(plan, a["t_s"]), "constraint": "keep_out",
                                       "value": a["miss_km"], "limit": keep_out, "target": a["object_id"],
                                       "t_s": a["t_s"], "after": "conjunction screen"})
            plan["feasible"] = False


def add_keep_out(scenario, plan: dict) -> None:
    """The whole-mission keep-out into the plan: plan["safety"] (keep_out_report), a violation per
    approach inside it, and feasible false if any."""
    if scenario.constraints.keep_out_km <= 0.0:
        return
    report = keep_out_report(scenario, plan)
    plan["safety"] = report
    for a in report["approaches"]:
        plan["violations"].append({"leg": _leg_of(plan, a["t_s"]), "constraint": "keep_out", "value": a["miss_km"],
                                   "limit": report["keep_out_km"], "target": a["object_id"],
                                   "t_s": a["t_s"], "after": "safety screen"})
    if report["approaches"]:
        plan["feasible"] = False


def add_budget(scenario, plan: dict) -> None:
    """The servicer's dv budget and the mission's end into the plan: a violation (servicer_dv_budget,
    after "dv budget"; mission_time, after "mission time") and feasible false when the plan's total dv
    is above the budget or its last flyby after constraints.mission_time_max_h. None: nothing."""
    end = scenario.constraints.mission_time_max_h
    if end is not None and plan.get("legs") and plan["mission_time_h"] > end:
        plan["violations"].append({"leg": len(plan["legs"]), "constraint": "mission_time",
                                   "value": plan["mission_time_h"], "limit": end, "target": plan["sequence"][-1],
                                   "after": "mission time",
                                   "message": f"the last flyby is {plan['mission_time_h']:.3f} h after the epoch, "
                                              f"after the mission's end at {end:.3f} h"})
        plan["feasible"] = False
    budget = scenario.servicer.dv_budget_m_s
    if budget is None or not plan.get("legs") or plan["total_dv_m_s"] <= budget:
        return
    plan["violations"].append({"leg": None, "constraint": "servicer_dv_budget", "value": plan["total_dv_m_s"],
                               "limit": budget, "target": None, "after": "dv budget",
                               "message": f"total dv {plan['total_dv_m_s']:.2f} m/s is above the servicer's "
                                          f"budget of {budget:.2f} m/s"})
    plan["feasible"] = False
