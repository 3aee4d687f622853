"""The answer to a finished plan, one servicer or a campaign of several: each servicer's
schedule, the files written beside the run log, the response code and its message.

A campaign's plan file (docs/spec/FORMATS.md, ``msfi-campaign-1``) holds one plan per servicer that
flies; the answer has one entry per servicer of the request (``servicer`` first, then
``extra_servicers`` in order), a servicer given no target an empty schedule. ``schedule``,
``trajectory``, ``oem_path`` and ``opm_path`` stay the first servicer's, so that a client written
before campaigns reads the answer as before."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path as FsPath

from std_msgs.msg import Header

from msfi_core.campaign import file_name, is_campaign
from msfi_core.plans import ccsds
from msfi_core.plans.plan import write_plan
from msfi_msgs.msg import ImpulseSchedule
from msfi_msgs.srv import PlanInspection

from . import convert

CODES = PlanInspection.Response


@dataclass
class Part:
    """One servicer of the answer: its spec (model/scenario.py ServicerSpec), its id, and its plan
    (FORMATS.md; None when it flies nothing)."""
    spec: object
    id: str
    plan: dict | None


def parts(plan: dict, scenario, first_id: str = "") -> list[Part]:
    """The servicers of the answer in the request's order."""
    if not is_campaign(plan):
        return [Part(scenario.servicer, first_id or "servicer-1", plan)]
    by_id = {p["servicer"]["id"]: p for p in plan["plans"]}
    return [Part(sv, sv.id, by_id.get(sv.id)) for sv in scenario.servicers]


def schedules(ps: list[Part], scenario, epoch) -> list[ImpulseSchedule]:
    """One ImpulseSchedule per servicer; one that flies nothing is empty, feasible and verified
    (nothing to break), in the scenario's dynamics."""
    out = []
    for p in ps:
        if p.plan is not None:
            msg = convert.plan_to_schedule(p.plan, epoch)
        else:
            msg = ImpulseSchedule(header=Header(stamp=epoch, frame_id=convert.FRAME), feasible=True, verified=True,
                                  dynamics=scenario.dynamics_model)
        msg.servicer_id = p.id
        out.append(msg)
    return out


def campaign_violations(plan: dict) -> list[str]:
    """The campaign's own violations (not one servicer's): targets left unassigned or that no
    servicer can visit, servicers inside the keep-out of one another."""
    if not is_campaign(plan):
        return []
    out = []
    for v in plan["violations"]:
        if v.get("leg") is not None:
            continue                        # a servicer's own: in its schedule
        if v["constraint"] == "servicer_keep_out":
            a, b = v["servicer"]
            out.append(f"servicers {a} and {b}: servicer_keep_out = {v['value']:.6g} km (limit {v['limit']:.6g}) "
                       f"at t = {v['t_s']:.1f} s")
        elif v.get("message"):
            out.append(f"{v.get('after', 'campaign')}: {v['message']}")
        else:
            out.append(convert.violation_text(v))
    return out


def write_products(plan: dict, ps: list[Part], record_path: FsPath, step_s: float) -> tuple[dict, str]:
    """The plan file and each servicer's CCSDS OEM (every step_s) and OPM beside the run log
    (RUN.plan.json, RUN.oem, RUN.opm; a campaign's servicers after the first RUN.<id>.oem and
    RUN.<id>.opm): their paths as response fields, and a note for the message when one could not
    be written (the answer never waits on them). Nothing for a plan without legs."""
    flying = [p for p in ps if p.plan is not None and p.plan.get("legs")]
    if not flying:
        return {}, ""
    stem = record_path.with_suffix("")
    out = {"oem_paths": ["" for _ in ps], "opm_paths": ["" for _ in ps]}
    try:
        out["plan_path"] = str(write_plan(plan, stem.with_suffix(".plan.json")))
        if step_s > 0:
            for k, p in enumerate(ps):
                if p.plan is None or not p.plan.get("legs"):
                    continue
                base = stem if k == 0 else stem.with_name(f"{stem.name}.{file_name(p.id)}")
                out["oem_paths"][k] = str(ccsds.write_oem(p.plan, base.with_name(base.name + ".oem"), step_s))
                out["oem_path"] = out["oem_paths"][0]          # the first servicer's (each as soon as written)
                out["opm_paths"][k] = str(ccsds.write_opm(p.plan, base.with_name(base.name + ".opm")))
                out["opm_path"] = out["opm_paths"][0]
    except (OSError, ccsds.ExportError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        return out, f"; CCSDS products FAILED ({why})"
    return out, ""


def screen_note(plan: dict) -> str:
    """What the conjunction screen of the held catalogue found (plans/safety.py), for the message."""
    found = [(plan.get("safety") or {}).get("screen")] if not is_campaign(plan) else \
        [(p.get("safety") or {}).get("screen") for p in plan["plans"]]
    found = [sc for sc in found if sc is not None]
    if not found:
        return ""
    n = sum(len(sc["approaches"]) for sc in found)
    return (f"; screened {found[0]['screened']} other catalogue objects: {n} approach{'es' if n != 1 else ''} "
            f"under {found[0]['threshold_km']:g} km")


def outcome_code(outcome, plan, deadline_hit, deadline_s):
    """The response code and the first words of its message for a finished run."""
    if outcome.stopped == "cancelled" and deadline_hit:
        return (CODES.SUCCESS if plan["feasible"] else CODES.NO_FEASIBLE_PLAN,
                f"stopped at the service deadline ({deadline_s:g} s), the best plan so far is "
                f"{'feasible' if plan['feasible'] else 'not feasible'}")
    if outcome.stopped == "cancelled":
        return CODES.CANCELED, "cancelled: the best plan so far"
    flown = plan["plans"] if is_campaign(plan) else plan["legs"]
    if plan.get("impossible_targets") and not flown:
        return CODES.NO_FEASIBLE_PLAN, ("no plan can exist, found before searching: "
                                        + "; ".join(x["message"] for x in plan["impossible_targets"]))
    what = "feasible campaign" if is_campaign(plan) else "feasible plan"
    if plan["feasible"]:
        skipped = plan.get("skipped_targets") or []
        return CODES.SUCCESS, what + (f" without the impossible target(s) {', '.join(skipped)}" if skipped else "")
    return CODES.NO_FEASIBLE_PLAN, (f"no feasible {'campaign' if is_campaign(plan) else 'plan'} found "
                                    f"({len(plan['violations'])} violations)")


def summary(plan: dict) -> str:
    """The plan in the message's words: totals, sequence(s), verification, seed."""
    verified = "verified" if (plan.get("verification") or {}).get("ok") else "NOT verified"
    if not is_campaign(plan):
        return (f"total dv {plan['total_dv_m_s']:.2f} m/s, {plan['fuel_kg']:.2f} kg, {plan['mission_time_h']:.2f} h, "
                f"sequence {','.join(plan['sequence'])}, {verified}, seed {plan['seed']}")
    each = "; ".join(f"{p['servicer']['id']} {','.join(p['sequence'])} ({p['total_dv_m_s']:.2f} m/s)"
                     for p in plan["plans"])
    idle = plan.get("idle_servicers") or []
    seeds = sorted({p["seed"] for p in plan["plans"]})
    return (f"{len(plan['servicers'])} servicers, total dv {plan['total_dv_m_s']:.2f} m/s (largest "
            f"{plan['max_servicer_dv_m_s']:.2f}), {plan['fuel_kg']:.2f} kg, {plan['mission_time_h']:.2f} h; {each}"
            + (f"; idle {', '.join(idle)}" if idle else "") + f"; {verified}, seed {','.join(map(str, seeds))}")
