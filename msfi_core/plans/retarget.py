"""Re-targeting from a measured state: what flight dynamics does after each flyby.

``retarget_plan(scenario, plan, r, v, epoch)`` takes the servicer's state (GCRF, km and km/s) at a
UTC time, as orbit determination gives it, and the plan it is flying, and answers a new plan of the
legs still to come:

- the legs whose first impulse is still ahead, in their order; their impulse and flyby times kept
  (a first impulse too close to the new start, under ``constraints.initial_slide_s``, moves to it;
  if that leaves its impulses closer than ``min_impulse_spacing_s``, RetargetError names the leg);
  a state between a leg's two impulses is refused (RetargetError: re-target before the first or
  after the flyby);
- the new plan's epoch is the state's time and its servicer starts there, with the mass left after
  the impulses flown so far (the previous plan's) and what is left of the dv budget and the mission
  time;
- each leg's impulses re-solved in the plan's own dynamics model (the model's ``leg_flight``:
  the compiled two-body + J2 propagation, or brahe's full force model), the chain from the measured
  state, each leg from where the one before it arrived, to its aim point by the least change of its
  impulses, and at the previous plan's flyby velocity where that alone breaks a bound of the leg
  (plans/hifi.py ``retarget`` and ``bounds_hold``), so the legs after the first start about where
  they were planned to and barely move;
- every constraint measured again on the legs as flown (plans/hifi.py ``write_resolved``), the
  mission checks (the keep-out over the mission, the missed-burn drift, the conjunction screen, the
  budget) and the independent verification, as for any plan.

When the re-targeted plan is not feasible its violations say which leg and which constraint; with
``replan_s`` the remaining targets are planned again from the measured state within that time
(pipeline.optimize) and that plan is answered if it is feasible, the re-targeted one's violations
kept in its ``retarget`` section.
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import replace

import numpy as np

from msfi_core.astro import dynamics
from msfi_core.astro.full import force_model_section
from msfi_core.astro.timescales import MissionClock
from msfi_core.model.rocket import exhaust_m_s
from msfi_core.plans.hifi import HOLD_V_KM_S, RETARGET_TOL_KM, Guide, bounds_hold, legs_of, retarget, write_resolved
from msfi_core.plans.shooting import POS_TOL_KM, VEL_TOL_KM_S
from msfi_core.plans.plan import servicer_section


class RetargetError(ValueError):
    """A re-target that cannot be made as asked (the message says why and what to do)."""


#: a state's epoch may sit this close after a leg's first impulse and still count as before it (s)
TIME_TOL_S = 1e-3


def _state(r, v) -> np.ndarray:
    y = np.concatenate([np.asarray(r, float).reshape(-1), np.asarray(v, float).reshape(-1)])
    if y.size != 6 or not np.all(np.isfinite(y)):
        raise RetargetError("the state must be a finite position (3, km) and velocity (3, km/s)")
    rn, vn = float(np.linalg.norm(y[:3])), float(np.linalg.norm(y[3:]))
    if not (6378.137 < rn < 100000.0) or not (0.0 < vn < 20.0):
        raise RetargetError(f"the state is not an Earth orbit's (|r| {rn:.1f} km, |v| {vn:.3f} km/s; km and km/s, GCRF)")
    return y


def tolerances(refined: bool) -> tuple[float, float]:
    """(km, km/s) a re-solved leg reaches its aim point and holds its flyby velocity within: the full
    model's to a metre (its verifier starts each leg from the plan's flyby state); the compiled
    models' to the correction's centimetre and 0.01 mm/s (their verifier starts each leg from the aim
    point at the reported velocity, which it checks to 1e-6 km/s)."""
    return (RETARGET_TOL_KM, HOLD_V_KM_S) if refined else (POS_TOL_KM, VEL_TOL_KM_S)


def remaining(plan: dict, t_s: float) -> int:
    """The index of the first leg still to come at mission time t_s (its first impulse at or after
    it); RetargetError when t_s falls between a leg's impulses or no leg is left."""
    for k, leg in enumerate(plan["legs"]):
        t1, t2 = (float(i["t_s"]) for i in leg["impulses"])
        if t_s <= t1 + TIME_TOL_S:
            return k
        if t_s < t2:
            raise RetargetError(f"the state's epoch is between leg {k + 1}'s impulses ({t1:.1f} s and {t2:.1f} s "
                                f"after the plan's epoch): re-target from a state before its first impulse or after "
                                f"its flyby")
    raise RetargetError("no leg of the plan is left after the state's epoch: nothing to re-target")


def remaining_targets(plan: dict, epoch: str) -> list[str]:
    """The targets of the legs still to come at the UTC time epoch (``remaining``; RetargetError)."""
    try:
        t_s = MissionClock.from_iso(plan["epoch"]).seconds_of_iso(epoch)
    except ValueError as exc:
        raise RetargetError(f"the state's epoch: {exc}") from None
    return [leg["target"] for leg in plan["legs"][remaining(plan, t_s):]]


def _shifted_legs(plan: dict, k0: int, t_s: float, c) -> tuple[list, list]:
    """The legs k0.. of plan with their times after t_s (the new epoch), the first starting at 0;
    (legs, notes on moved impulses)."""
    legs, notes = [], []
    for k, leg in enumerate(copy.deepcopy(plan["legs"][k0:])):
        leg["t_start_s"] = 0.0 if k == 0 else float(leg["t_start_s"]) - t_s
        leg["flyby_s"] = float(leg["flyby_s"]) - t_s
        for imp in leg["impulses"]:
            imp["t_s"] = float(imp["t_s"]) - t_s
        for key in ("approach", "correction", "refinement", "retarget", "j2", "two_body", "previous"):
            leg.pop(key, None)
        legs.append(leg)
    first = legs[0]["impulses"]
    if first[0]["t_s"] < c.initial_slide_s:
        notes.append({"leg": k0 + 1, "impulse": 1, "from_s": first[0]["t_s"] + t_s, "to_s": c.initial_slide_s + t_s,
                      "why": f"held {c.initial_slide_s:g} s after the new start (constraints.initial_slide_s)"})
        first[0]["t_s"] = float(c.initial_slide_s)
        if first[1]["t_s"] - first[0]["t_s"] < c.min_impulse_spacing_s:
            raise RetargetError(f"leg {k0 + 1}: its first impulse, moved to {c.initial_slide_s:g} s after the state's "
                                f"epoch (constraints.initial_slide_s), comes within {c.min_impulse_spacing_s:g} s of "
                                f"its second (constraints.min_impulse_spacing_s): re-plan the remaining targets "
                                f"(--replan SECONDS)")
    return legs, notes


def new_scenario(scenario, plan: dict, k0: int, y, epoch: str, t_s: float):
    """The scenario of the legs still to come: the remaining targets, the epoch at the state, the
    servicer there with the mass left after the impulses flown so far, what is left of its dv budget
    and of the mission time; the dynamics settings the plan states (plans/verify.py as_planned)."""
    from msfi_core.plans.verify import as_planned
    sc = as_planned(scenario, plan)
    ids = [leg["target"] for leg in plan["legs"][k0:]]
    known = set(sc.target_ids())
    missing = [i for i in ids if i not in known]
    if missing:
        raise RetargetError(f"the plan visits target(s) {','.join(missing)} that the scenario does not have")
    sc = sc.with_overrides(target_ids=ids)
    sv = sc.servicer
    done_m_s = sum(float(np.linalg.norm(i["dv_m_s"])) for leg in plan["legs"][:k0] for i in leg["impulses"])
    # the plan's own mass at its start (the scenario's, where the plan does not state it)
    start_kg = float((plan.get("servicer") or {}).get("mass_kg", sv.mass_kg))
    mass = float(start_kg * math.exp(-done_m_s / exhaust_m_s(sv)))
    budget = None if sv.dv_budget_m_s is None else max(0.0, float(sv.dv_budget_m_s) - done_m_s)
    c = sc.constraints
    end_h = None if c.mission_time_max_h is None else float(c.mission_time_max_h) - t_s / 3600.0
    if end_h is not None and end_h <= 0.0:
        raise RetargetError(f"the state's epoch is after the mission's end ({c.mission_time_max_h:g} h after the "
                            f"plan's epoch)")
    sc = replace(sc, epoch=epoch, servicer=replace(sv, r0=y[:3].copy(), v0=y[3:].copy(), mass_kg=mass,
                                                   dv_budget_m_s=budget),
                 constraints=replace(c, mission_time_max_h=end_h))
    return sc, done_m_s


def scenario_of(scenario, plan: dict):
    """The scenario a re-targeted plan was made on (``msfi verify`` of it): the plan's scenario at
    the plan's epoch, the servicer there as the plan states it (its state, mass and what was left of
    its dv budget and of the mission time), the plan's targets. A plan that was not re-targeted: the
    scenario itself."""
    rt = plan.get("retarget")
    if not rt:
        return scenario
    sv = plan["servicer"]
    sc = scenario.with_overrides(target_ids=list(plan["sequence"]))
    c = sc.constraints
    end_h, budget = rt.get("mission_time_max_h"), rt.get("dv_budget_left_m_s")
    return replace(sc, epoch=plan["epoch"], constraints=replace(c, mission_time_max_h=end_h),
                   servicer=replace(sc.servicer, r0=np.asarray(sv["r_km"], float), v0=np.asarray(sv["v_km_s"], float),
                                    mass_kg=float(sv["mass_kg"]), dv_budget_m_s=budget))


def _section(plan, sc, k0, y, t_s, done_m_s, moved, done) -> dict:
    """The re-targeted plan's ``retarget`` section (docs/spec/FORMATS.md)."""
    return {
        "from_plan": {"epoch": plan["epoch"], "sequence": list(plan["sequence"]),
                      "total_dv_m_s": float(plan["total_dv_m_s"])},
        "state": {"epoch": sc.epoch, "t_s": float(t_s), "r_km": [float(q) for q in y[:3]],
                  "v_km_s": [float(q) for q in y[3:]]},
        "legs_flown": k0, "first_leg": k0 + 1, "dv_flown_m_s": done_m_s, "mass_kg": float(sc.servicer.mass_kg),
        "dv_budget_left_m_s": sc.servicer.dv_budget_m_s, "mission_time_max_h": sc.constraints.mission_time_max_h,
        "previous_remaining_dv_m_s": float(sum(np.linalg.norm(i["dv_m_s"]) for leg in plan["legs"][k0:]
                                               for i in leg["impulses"])),
        "moved_impulses": moved, "max_miss_km": float(done.flown.miss_aim_km.max(initial=0.0)),
        "seconds": 0.0}


def guide_of(plan: dict, k0: int, t_s: float, lgs: list, moved: list, bound, pole) -> Guide | None:
    """The first guesses' Guide of the re-target of plan's legs k0.. (lgs) in the full model: each leg
    from the plan's own state at its start (the flyby before; the first leg's only where the state's
    epoch is the leg's start and none of its impulses moved: else its start state is not one the
    plan flew). None for the compiled models (as cheap as the guide's)."""
    if not bound.refined:
        return None
    if k0 == 0:
        first = np.concatenate([plan["servicer"]["r_km"], plan["servicer"]["v_km_s"]]).astype(float)
    else:
        fb = plan["legs"][k0 - 1]["flyby"]
        first = np.concatenate([fb["r_km"], fb["v_servicer_km_s"]]).astype(float)
    if moved or abs(float(plan["legs"][k0]["t_start_s"]) - t_s) > TIME_TOL_S:
        first = None
    return Guide(dynamics.J2.leg_flight(pole), tuple([first] + [np.concatenate([lg.r_flyby, lg.v_flyby])
                                                               for lg in lgs[:-1]]), pole)


def retarget_plan(scenario, plan: dict, r, v, epoch: str, *, screen=None, sun_at=None, verify: bool = True,
                  replan_s: float | None = None, runs=1) -> dict:
    """The re-targeted plan of plan's remaining legs from the servicer's state (r km, v km/s, GCRF) at
    the UTC time epoch (module docstring). scenario: the plan's (its targets' TLEs); screen: the
    objects of the conjunction screen as for optimize; replan_s: the fallback's time limit; runs:
    the fallback's runs (search/runs.py Runs: how they are watched and cancelled, as optimize's)."""
    from msfi_core.pipeline import _checked, add_verification, optimize
    t0 = time.perf_counter()
    if plan.get("plans") is not None:
        raise RetargetError("a campaign plan: re-target the plan of one servicer")
    if not plan.get("legs"):
        raise RetargetError("the plan has no legs: nothing to re-target")
    y = _state(r, v)
    try:
        t_s = MissionClock.from_iso(plan["epoch"]).seconds_of_iso(epoch)
    except ValueError as exc:
        raise RetargetError(f"the state's epoch: {exc}") from None
    if t_s < -TIME_TOL_S:
        raise RetargetError(f"the state's epoch {epoch} is before the plan's epoch {plan['epoch']}")
    k0 = remaining(plan, t_s)
    # a re-targeted plan re-targeted again: from the scenario it was made on (its servicer, budget, end)
    sc, done_m_s = new_scenario(scenario_of(scenario, plan), plan, k0, y, MissionClock.from_iso(plan["epoch"]).iso(t_s, 6), t_s)
    if any(t.tle is None for t in sc.targets):
        raise RetargetError("re-targeting needs TLE targets: a target given by orbital elements is given at the "
                            "plan's epoch")
    legs, moved = _shifted_legs(plan, k0, t_s, sc.constraints)
    clock = sc.clock
    for leg in legs:                    # the UTC texts of the new times (a moved impulse's is new)
        leg["flyby_utc"] = clock.iso(leg["flyby_s"])
        for imp in leg["impulses"]:
            imp["utc"] = clock.iso(imp["t_s"])
    bound = dynamics.of_scenario(sc)
    pole = sc.pole()
    out = {"scenario": plan.get("scenario", sc.name), "epoch": sc.epoch, "method": plan.get("method"),
           "seed": plan.get("seed"), "frame": "GCRF", "sequence": [leg["target"] for leg in legs], "legs": legs,
           "servicer": servicer_section(sc.servicer), "flyby": {"standoff_km": float(sc.flyby.standoff_km)},
           "mission_time_h": float(legs[-1]["flyby_s"]) / 3600.0,
           "stats": {"algorithm": "retarget", "runs": 0, "evaluations": 0, "generations": 0}}
    lgs = legs_of(out)
    tols = tolerances(bound.refined)
    done = retarget(bound.leg_flight(pole), y, lgs, pole, tol=tols, max_iter=12,
                    accept=bounds_hold(sc, lgs, [leg["target"] for leg in legs], sun_at),
                    guide=guide_of(plan, k0, t_s, lgs, moved, bound, pole))
    violations, _ = write_resolved(sc, out, lgs, done, bound, pole, sun_at, prior="previous", record="retarget",
                                   after="retarget")
    out["violations"] = violations
    out["feasible"] = not violations
    out["dynamics"] = {"model": sc.dynamics_model, "corrected": bool(bound.corrected),
                       "method": f"re-targeted from a measured state: each leg's impulses re-solved in the "
                                 f"{sc.dynamics_model} model (plans/retarget.py)"}
    if bound.refined:
        out["dynamics"]["force_model"] = force_model_section(bound.force_model)
    _checked(sc, out, screen)
    if out.get("safety") is not None:
        out["safety"]["model"] = sc.dynamics_model
    out["skipped_targets"], out["impossible_targets"], out["runs"] = [], [], []
    out["retarget"] = _section(plan, sc, k0, y, t_s, done_m_s, moved, done)
    out["stats"]["answer_s"] = time.perf_counter() - t0
    if verify:
        add_verification(sc, out, sun_at=sun_at)
    out["retarget"]["seconds"] = time.perf_counter() - t0
    if out["feasible"] or not replan_s:
        if not out["feasible"]:
            out["retarget"]["fallback"] = ("re-plan the remaining targets from the measured state: msfi retarget "
                                           "--replan SECONDS (the node: the request's time_limit)")
        return out
    # the fallback: the remaining targets planned again from the measured state
    fresh, _, _ = optimize(sc, runs=runs, time_limit_s=float(replan_s), screen=screen, sun_at=sun_at, verify=verify)
    if not fresh["feasible"]:
        out["retarget"]["fallback"] = {"replanned": False, "total_dv_m_s": float(fresh["total_dv_m_s"]),
                                       "violations": fresh["violations"]}
        return out
    fresh["retarget"] = dict(out["retarget"], fallback={"replanned": True, "retarget_violations": out["violations"],
                                                        "retarget_total_dv_m_s": float(out["total_dv_m_s"])},
                             seconds=time.perf_counter() - t0)
    return fresh
