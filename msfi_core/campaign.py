"""Campaign planning: several servicers share the targets, each target flown by exactly one.

``plan_campaign(scenario, ...)`` for a scenario with ``servicers`` (model/scenario.py):

1. the campaign beam (search/assign.py) shares the targets among the servicers, leg by leg, on the
   campaign objective (``campaign.objective``: total dv, mission duration or the largest
   per-servicer dv) and the servicers' dv budgets, its legs within ``ASSIGN_SHARE`` of the time
   limit after its setup, the whole by ``ASSIGN_LATEST_SHARE``;
2. each servicer's targets are planned by the single-servicer pipeline (pipeline.optimize: its
   optimiser, J2 correction, mission-level checks, its dv budget, verification) on the scenario of
   that servicer alone (``Scenario.for_servicer``), the rest of the time but ``RESERVE_SHARE``
   shared in proportion to the targets each has;
   the servicers with the most targets first; a servicer's plan that breaks a constraint is made
   again once without the targets its violations name (``offending_targets``, at most half of its
   own), which go to the servicers still to plan (``_move_offending``); ``stats.moves`` says so;
   only the plans kept are verified (pipeline.add_verification): a plan made again leaves its
   verification's time to the second one;
3. the servicers' keep-out from one another over the whole campaign (plans/separation.py);
4. the campaign plan holds every servicer's plan, their totals and one verification per servicer.

One servicer: the plan is pipeline.optimize's own (the same plan for a seed as before campaigns).
A servicer given no target flies nothing and is listed as idle. The time limit is the whole answer.
"""
from __future__ import annotations

import math
import time

import numpy as np

from msfi_core import walltime
from msfi_core.model.precheck import impossible_targets
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import Scenario
from msfi_core.pipeline import add_verification, optimize
from msfi_core.plans.plan import CAMPAIGN_FORMAT
from msfi_core.plans.separation import separation_report
from msfi_core.search import assign, campaign_ga, partition
from msfi_core.search.runs import Runs, resolve_seed

#: the share of the time limit the campaign beam's legs may take, counted after its setup (the
#: servicers' problems and flyby samples: 20 s of 3 x 30's 120 s on this project's 2-core machine,
#: which a share counted from the start left the beam 4 s of its 24, cut to width 1: bench/campaign.py)
ASSIGN_SHARE = 0.2
#: the share of the time limit by which the assignment ends whatever its setup took
ASSIGN_LATEST_SHARE = 0.4
#: of the assignment's share, the campaign beam's (the rest the campaign GA's, campaign.assign_ga)
BEAM_SHARE = 2.0 / 3.0
#: the share of the time limit kept after the servicers' plans: the servicers' separation check, and
#: each servicer's answer running a little past its own limit (its last verification); without it a
#: campaign answered up to 0.8 % past its limit (bench/campaign.py)
RESERVE_SHARE = 0.03
#: each servicer's candidates in the assignment reach as far as this many times its fair share of
#: the legs (n / servicers, plus one) of the longest duration: a bound on how unequal the shares
#: may be, and on the work of the servicers' problems
HORIZON_SHARE = 1.5
#: the duration objective holds each servicer's plan to the assignment's mission time plus this (s):
#: the assignment's last flyby a candidate of the servicer's own search too
END_MARGIN_S = 60.0


def assignment(scenario: Scenario, *, method: str | None = None, sun_at=None, deadline: float | None = None,
               interrupt=None, seed: int | None = None, search_s: float | None = None) -> dict:
    """The campaign beam on the scenario, then (campaign.assign_exact) the exact choice among the
    chains it flew (search/partition.py), then (campaign.assign_ga) the campaign GA seeded with its
    last beam (search/campaign_ga.py); each step's assignment replaces the one before only when it
    covers every target within the budgets and is strictly better on the objective. Returns
    {"sequences": per servicer its target ids in the order found, "estimate_dv_m_s" and
    "estimate_end_s" (its last flyby, s after the epoch): per servicer, "complete" (every target
    given), "holds" (complete, and every leg and budget holding), "evaluations", "stopped",
    "impossible": [targets no servicer can visit, with why (each servicer's pre-check)], "exact"
    and "ga": each step's figures, or None when it did not run}.
    search_s: the seconds the beam's legs may take after its setup (assign.search), deadline: the
    assignment's latest end; with the GA (campaign.assign_ga), the beam ends at ``BEAM_SHARE`` of the
    time to the deadline (or after search_s), the GA at the deadline (or search_s / 2 after the beam)."""
    t0 = time.perf_counter()
    s_count, n = len(scenario.servicers), len(scenario.targets)
    legs = min(n, math.ceil(HORIZON_SHARE * n / s_count) + 1)
    # the servicers' searches in plain two-body (dynamics.j2_search_rate off): their dv add up and meet
    # the budgets in one unit (a search at J2's along-track rate counts its speeds s times, s its own)
    plain = scenario.with_overrides(dynamics={"j2_search_rate": False})
    problems = [Problem(plain.for_servicer(k), method=method, sun_at=sun_at, horizon_legs=legs)
                for k in range(s_count)]
    ids = problems[0].ids
    objective = scenario.campaign.objective
    budgets = [None if sv.dv_budget_m_s is None else sv.dv_budget_m_s / 1000.0 for sv in scenario.servicers]
    use_ga = scenario.campaign.assign_ga and s_count > 1
    columns = partition.Columns() if scenario.campaign.assign_exact and s_count > 1 else None
    beam_deadline = None if deadline is None or not use_ga or search_s is not None \
        else t0 + BEAM_SHARE * (deadline - t0)
    nodes, evaluations, stopped, allowed = assign.search(problems, scenario.campaign.assign_width, objective, budgets,
                                                         deadline=deadline if beam_deadline is None else beam_deadline,
                                                         interrupt=interrupt, columns=columns, search_s=search_s)
    nobody = [ids[j] for j in np.nonzero(~allowed.any(axis=0))[0]]
    if nobody:          # said as the pre-check of one servicer alone says it (the bound that stops it)
        why = {x.target: x for x in impossible_targets(Problem(scenario.for_servicer(0, nobody), method=method,
                                                                  sun_at=sun_at))}
        impossible = [why[i].as_dict() if i in why else
                      {"target": i, "constraint": "ic_repair", "limit": None, "needed": None,
                       "message": f"target {i}: no servicer has a feasible flyby of it"} for i in nobody]
        return {"sequences": [[] for _ in problems], "estimate_dv_m_s": [0.0] * s_count,
                "estimate_end_s": [0.0] * s_count, "complete": False,
                "evaluations": 0, "stopped": "impossible", "impossible": impossible, "exact": None, "ga": None}
    best = nodes[0]
    complete = best.mask == (1 << len(ids)) - 1
    out = {"sequences": [[ids[j] for j in seq] for seq in best.sequences()],
           "estimate_dv_m_s": [float(d * 1000.0) for d in best.dv],
           "estimate_end_s": [float(t) for t in best.t], "complete": complete,
           "evaluations": int(evaluations), "stopped": stopped, "impossible": [], "exact": None, "ga": None}
    over = any(b is not None and d > b for d, b in zip(best.dv, budgets))
    cost = float(assign.rank_of(objective, best.dv[None], best.t[None], np.array([False]))[0]) \
        if complete and best.pen == 0.0 and not over else math.inf
    out["holds"] = math.isfinite(cost)          # every target given, every leg and budget holding
    if stopped == "cancelled":
        return out
    if columns is not None:
        cost = _exact_step(columns, ids, s_count, objective, budgets, cost, out)
    if not use_ga:
        return out
    ga_seed = resolve_seed(seed if seed is not None else scenario.optimizer.seed)
    t_ga = time.perf_counter()
    initial = campaign_ga.seeds_from_beam(problems, nodes, allowed, np.random.default_rng(ga_seed))
    ga_deadline = deadline if search_s is None else \
        min(math.inf if deadline is None else deadline, time.perf_counter() + search_s * (1.0 / BEAM_SHARE - 1.0))
    res = campaign_ga.run(problems, scenario.optimizer, ga_seed, objective, budgets,
                          allowed=allowed, initial=initial, deadline=ga_deadline, interrupt=interrupt)
    out["ga"] = {"seed": ga_seed, "generations": res.generations, "evaluations": res.evaluations,
                 "stopped": res.stopped, "s": time.perf_counter() - t_ga, "feasible": res.feasible,
                 "beam_cost": res.seed_cost, "cost": res.cost, "estimate_dv_m_s": [float(d * 1000.0) for d in res.dv],
                 "used": False}
    if res.stopped == "cancelled":
        out["stopped"] = "cancelled"
    if res.feasible and res.cost < cost - 1e-9:
        out["ga"]["used"] = True
        out.update(sequences=[[ids[j] for j in seq] for seq in res.sequences()],
                   estimate_dv_m_s=out["ga"]["estimate_dv_m_s"], estimate_end_s=_ga_ends(problems, res), complete=True,
                   holds=True)
    return out


def _exact_step(columns, ids: list[str], s_count: int, objective: str, budgets, cost: float, out: dict) -> float:
    """The exact assignment step (search/partition.py) after the beam whose campaign costs `cost`:
    its figures into out["exact"], and its assignment into `out` when strictly better. Returns the
    cost of the assignment kept."""
    t_x = time.perf_counter()
    got = partition.select(columns, len(ids), s_count, objective, budgets)
    out["exact"] = {"columns": len(columns), "s": time.perf_counter() - t_x, "beam_cost": cost,
                    "cost": None if got is None else got[2], "used": False}
    if got is None or got[2] >= cost - 1e-9:
        return cost
    out["exact"]["used"] = True
    out.update(sequences=[[ids[j] for j in ch] for ch in got[0]], estimate_dv_m_s=[float(d * 1000.0) for d in got[1]],
               estimate_end_s=[float(t) for t in got[3]], complete=True, holds=True)
    return got[2]


def _ga_ends(problems: list[Problem], res) -> list[float]:
    """Per servicer the last flyby (s) of the campaign GA's best campaign, as its problem decodes it."""
    return [float(problems[s].evaluate(np.array([seq]), res.genes[None], lengths=np.array([len(seq)])).t_end[0])
            if seq else 0.0 for s, seq in enumerate(res.sequences())]


def _share(deadline, left: list[int], k: int) -> float | None:
    """Servicer k's time limit: what is left until the deadline, in proportion to its targets among
    the servicers still to plan (left: their target counts, k's first)."""
    if deadline is None:
        return None
    return max(0.01, (deadline - time.perf_counter()) * left[0] / max(1, sum(left)))


def plan_campaign(scenario: Scenario, *, method: str | None = None, runs=1, seed: int | None = None,
                  time_limit_s: float | None = None, verify: bool = True, sun_at=None, screen=None,
                  clock: walltime.WallClock | None = None) -> dict:
    """The campaign plan of the module docstring (one servicer: pipeline.optimize's plan). clock:
    as pipeline.optimize's (the limit is the wall time from the caller's start)."""
    if len(scenario.servicers) == 1:
        return optimize(scenario.for_servicer(0), method=method, runs=runs, seed=seed, time_limit_s=time_limit_s,
                        verify=verify, sun_at=sun_at, screen=screen, clock=clock)[0]
    clock = clock or walltime.WallClock()
    t0 = clock.origin()
    whole = clock.whole(time_limit_s if time_limit_s is not None else scenario.optimizer.time_limit_s)
    deadline = t0 + whole if whole else None
    interrupt = runs.interrupt if isinstance(runs, Runs) else None
    assign_end = None if deadline is None else t0 + ASSIGN_LATEST_SHARE * whole
    search_s = None if deadline is None else ASSIGN_SHARE * whole
    share = assignment(scenario, method=method, sun_at=sun_at, deadline=assign_end, interrupt=interrupt, seed=seed,
                       search_s=search_s)
    if share["impossible"] and scenario.optimizer.skip_impossible:
        gone = {x["target"] for x in share["impossible"]}
        keep = [i for i in scenario.target_ids() if i not in gone]
        if keep:
            skipped = share["impossible"]
            share = assignment(scenario.with_overrides(target_ids=keep), method=method, sun_at=sun_at,
                               deadline=assign_end, interrupt=interrupt, seed=seed, search_s=search_s)
            share["skipped"] = skipped
    assign_s = time.perf_counter() - t0
    plans_deadline = None if deadline is None else deadline - RESERVE_SHARE * whole
    assigned = {k: list(ids) for k, ids in enumerate(share["sequences"])}
    end_h = mission_end_h(scenario, share)
    # the servicers with the most targets first: the likeliest to break a check, and then the others
    # are still to plan and can take what it gives up
    queue = sorted((k for k in assigned if assigned[k]), key=lambda k: (-len(assigned[k]), k))
    by_servicer, stopped, moves = {}, [share["stopped"]], []
    while queue:
        k = queue.pop(0)
        sv = scenario.servicers[k]
        own = _held(scenario.for_servicer(k, assigned[k]), end_h)
        # verified only once kept: a plan made again is not (its limit still holds the verification's
        # time: pipeline.search_limit keeps it)
        plan, best, _ = optimize(own, method=method, runs=runs, seed=seed,
                                 time_limit_s=_share(plans_deadline, [len(assigned[q]) for q in [k, *queue]], k),
                                 verify=False, sun_at=sun_at, screen=screen)
        plan["servicer"]["id"] = sv.id
        stopped.append(best.stopped)
        moved = None if plan["feasible"] or sv.id in {m["from"] for m in moves} or best.stopped == "cancelled" \
            else _move_offending(scenario, plan, assigned, k, queue, method, sun_at, end_h)
        if moved:                  # planned again without them (next), the receivers with them
            moves.append({"from": sv.id, "moved": moved, "infeasible_plan_dv_m_s": float(plan["total_dv_m_s"]),
                          "violations": [v["constraint"] for v in plan["violations"]]})
            queue.insert(0, k)
            continue
        if verify and "verification" not in plan:        # (the pre-check's answer carries its own)
            add_verification(own, plan, sun_at=sun_at)
        by_servicer[k] = plan
    plans = [by_servicer[k] for k in sorted(by_servicer)]
    idle = [sv.id for k, sv in enumerate(scenario.servicers) if k not in by_servicer]
    out = _campaign_plan(scenario, plans, idle, share, assign_s, time.perf_counter() - t0, verify)
    t_sep = time.perf_counter()
    add_separation(scenario, out)
    out["stats"]["separation_s"] = time.perf_counter() - t_sep
    out["stats"]["moves"] = [dict(m, moved={scenario.servicers[r].id: ts for r, ts in m["moved"].items()})
                             for m in moves]
    out["stats"]["mission_end_h"] = end_h          # each servicer's plan held to it (None: none)
    out["stats"]["answer_s"] = time.perf_counter() - t0
    # how the search ended: cancelled if any part of it was (interrupt), else the servicers' own
    out["stats"]["stopped"] = "cancelled" if "cancelled" in stopped else \
        "time_limit" if "time_limit" in stopped else stopped[-1]
    return out


def mission_end_h(scenario: Scenario, share: dict) -> float | None:
    """The mission's end each servicer's plan is held to (constraints.mission_time_max_h, hours after
    the epoch): with the duration objective, the assignment's mission time (its servicers' latest
    last flyby, plus ``END_MARGIN_S``), so that each servicer's search, which minimises its dv, keeps
    the duration the assignment found; never later than the scenario's own end; else (another
    objective, or an assignment that does not hold: a target left out, a leg or budget broken, whose
    time is no bound a plan is known to meet) the scenario's."""
    own = scenario.constraints.mission_time_max_h
    if scenario.campaign.objective != "duration" or not share.get("holds"):
        return own
    found = (max(share["estimate_end_s"], default=0.0) + END_MARGIN_S) / 3600.0
    return found if own is None else min(own, found)


def _held(scenario: Scenario, end_h: float | None) -> Scenario:
    """A servicer's scenario held to the campaign's mission end (mission_end_h; None: as it is)."""
    return scenario if end_h is None else scenario.with_overrides(constraints={"mission_time_max_h": end_h})


def offending_targets(plan: dict) -> list[str]:
    """The targets of a servicer plan that its violations name (the target a violation names if it
    is the plan's, else its leg's target), in the plan's order."""
    seq = list(plan["sequence"])
    named = set()
    for v in plan["violations"]:
        if v.get("target") in seq:
            named.add(v["target"])
        elif isinstance(v.get("leg"), int) and 1 <= v["leg"] <= len(seq):
            named.add(seq[v["leg"] - 1])
    return [t for t in seq if t in named]


def _plane_angles(scenario: Scenario, target: str, servicers: list[int]) -> list[float]:
    """The angle (rad) between target's orbit plane and each servicer's, at the epoch."""
    r, v = scenario.build_targets([target])[0].states(np.array([0.0]))
    h = np.cross(r[0], v[0])
    out = []
    for q in servicers:
        sv = scenario.servicers[q]
        g = np.cross(sv.r0, sv.v0)
        out.append(float(np.arccos(np.clip(h @ g / (np.linalg.norm(h) * np.linalg.norm(g)), -1.0, 1.0))))
    return out


def _move_offending(scenario: Scenario, plan: dict, assigned: dict, k: int, queue: list[int], method, sun_at,
                    end_h: float | None = None):
    """Re-planning an infeasible servicer plan: the targets its violations name go to servicers still
    to plan or idle (each to the one of them whose pre-check admits it, held to the mission end
    end_h, and whose orbit plane is the nearest the target's, then the fewest targets), at most half
    of k's targets; `assigned` and `queue` changed in place (an idle receiver joins the queue).
    Returns {receiver: [targets]} (empty: nothing moved, the plan stays)."""
    bad = offending_targets(plan)[:len(assigned[k]) // 2]
    others = queue + [q for q in assigned if not assigned[q] and q != k and q not in queue]
    moved: dict[int, list[str]] = {}
    for t in bad:
        admits = [q for q in others
                  if not impossible_targets(Problem(_held(scenario.for_servicer(q, [t]), end_h), method=method,
                                                    sun_at=sun_at))]
        if not admits:
            continue
        # the nearest plane: a flyby's relative speed grows with the angle between the planes (2 v
        # sin(angle / 2)); the fewest targets alone sent them to servicers in other planes, whose
        # plans then cost the most (bench/campaign.py leo30 x5: every move to S5, 1,846.6 m/s)
        angle = dict(zip(admits, _plane_angles(scenario, t, admits)))
        r = min(admits, key=lambda q: (round(angle[q], 3), len(assigned[q]), q))
        assigned[r].append(t)
        assigned[k].remove(t)
        moved.setdefault(r, []).append(t)
        if r not in queue:
            queue.append(r)
    return moved


def add_separation(scenario: Scenario, plan: dict) -> None:
    """The servicers' keep-out from one another (plans/separation.py) into a campaign plan: its
    "separation" section, a servicer_keep_out violation per approach inside safety.keep_out_km."""
    keep_out = scenario.constraints.keep_out_km
    if keep_out <= 0.0 or len(plan["plans"]) < 2:
        return
    report = separation_report(plan["plans"], keep_out)
    plan["separation"] = report
    for a in report["approaches"]:
        plan["violations"].append({"leg": None, "constraint": "servicer_keep_out", "value": a["distance_km"],
                                   "limit": keep_out, "target": None, "servicer": a["servicers"], "t_s": a["t_s"],
                                   "after": "servicer separation"})
    if report["approaches"]:
        plan["feasible"] = False


def _campaign_plan(scenario, plans, idle, share, assign_s, answer_s, verified) -> dict:
    """The campaign plan file's content (docs/spec/FORMATS.md, campaign plans)."""
    dv = [float(p["total_dv_m_s"]) for p in plans]
    violations = [dict(v, servicer=p["servicer"]["id"]) for p in plans for v in p["violations"]]
    flown = {t for p in plans for t in p["sequence"]}
    gone = {x["target"] for x in share["impossible"] + share.get("skipped", [])}
    unassigned = [t for t in scenario.target_ids() if t not in flown and t not in gone]
    violations += [{"leg": None, "constraint": "unassigned", "value": None, "limit": None, "target": t,
                    "after": "assignment", "servicer": None,
                    "message": f"target {t}: no servicer was given it (the campaign beam stopped: "
                               f"{share['stopped']})"} for t in unassigned]
    violations += [{"leg": None, "constraint": x["constraint"], "value": x.get("needed"), "limit": x.get("limit"),
                    "target": x["target"], "after": "pre-check", "message": x["message"], "servicer": None}
                   for x in share["impossible"]]
    out = {"format": CAMPAIGN_FORMAT, "scenario": scenario.name, "epoch": scenario.epoch, "frame": "GCRF",
           "objective": scenario.campaign.objective,
           "servicers": [sv.id for sv in scenario.servicers], "idle_servicers": idle,
           "assignment": {p["servicer"]["id"]: list(p["sequence"]) for p in plans},
           "total_dv_m_s": float(sum(dv)), "max_servicer_dv_m_s": float(max(dv, default=0.0)),
           "fuel_kg": float(sum(p["fuel_kg"] for p in plans)),
           "mission_time_h": float(max((p["mission_time_h"] for p in plans), default=0.0)),
           "feasible": bool(plans) and all(p["feasible"] for p in plans) and not share["impossible"]
           and not unassigned,
           "violations": violations, "plans": plans, "impossible_targets": share["impossible"],
           "skipped_targets": [x["target"] for x in share.get("skipped", [])],
           "stats": {"assign_s": assign_s, "answer_s": answer_s, "assign_evaluations": share["evaluations"],
                     "assign_estimate_end_s": share["estimate_end_s"],
                     "assign_stopped": share["stopped"], "assign_estimate_dv_m_s": share["estimate_dv_m_s"],
                     "assign_exact": share.get("exact"), "assign_ga": share.get("ga")}}
    if verified:
        out["verification"] = campaign_verification(plans)
    return out


def campaign_verification(plans: list[dict]) -> dict:
    """The campaign's verification from each servicer plan's own: ok when every one is."""
    per = [{"servicer": p["servicer"]["id"], "ok": bool(p.get("verification", {}).get("ok", False)),
            "failures": list(p.get("verification", {}).get("failures", []))} for p in plans]
    return {"ok": bool(per) and all(x["ok"] for x in per), "servicers": per,
            "method": plans[0]["verification"]["method"] if plans and "verification" in plans[0] else None}


def file_name(servicer_id: str) -> str:
    """A servicer id as a file or directory name (anything but letters, digits, '-', '_' and '.' as
    '_'): `msfi report`'s directory per servicer, the node's RUN.<id>.oem beside its log."""
    out = "".join(c if c.isalnum() or c in "-_." else "_" for c in servicer_id).strip(".")
    return out or "servicer"


def is_campaign(plan: dict) -> bool:
    return isinstance(plan, dict) and plan.get("format") == CAMPAIGN_FORMAT


def verify_campaign(scenario: Scenario, plan: dict, sun_at=None, dynamics: str | None = None) -> dict:
    """Each servicer's plan verified independently (plans/verify.py) on the scenario of that servicer
    and its targets; the campaign's checks besides: every target flown by exactly one servicer, the
    totals the sum (and largest) of the servicers'."""
    from msfi_core.plans.verify import as_planned, verify_plan
    ids = [sv.id for sv in scenario.servicers]
    per, failures = [], []
    flown = [t for p in plan["plans"] for t in p["sequence"]]
    if sorted(flown) != sorted(set(flown)):
        failures.append("a target is flown by more than one servicer")
    for p in plan["plans"]:
        sid = p["servicer"].get("id")
        if sid not in ids:
            failures.append(f"servicer {sid!r} is not one of the scenario's ({', '.join(ids)})")
            continue
        # in the model asked, else the scenario's, else (null) the plan's own (as_planned)
        sub = as_planned(scenario.for_servicer(ids.index(sid), list(p["sequence"])), p, dynamics)
        rep = verify_plan(sub, p, sun_at=sun_at)
        per.append({"servicer": sid, "ok": rep["ok"], "failures": rep["failures"], "report": rep})
    keep_out = scenario.constraints.keep_out_km
    if keep_out > 0.0 and len(plan["plans"]) > 1:
        for a in separation_report(plan["plans"], keep_out)["approaches"]:
            failures.append(f"servicers {a['servicers'][0]} and {a['servicers'][1]} pass {a['distance_km']:.3f} km "
                            f"apart at t = {a['t_s']:.1f} s, inside the keep-out of {keep_out} km")
    total = sum(float(p["total_dv_m_s"]) for p in plan["plans"])
    if not np.isclose(total, float(plan["total_dv_m_s"]), rtol=1e-9, atol=1e-9):
        failures.append(f"total dv reported {plan['total_dv_m_s']:.6f} m/s, the servicers' add to {total:.6f} m/s")
    return {"ok": not failures and bool(per) and all(x["ok"] for x in per), "servicers": per, "failures": failures}
