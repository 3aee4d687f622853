"""The plan pipeline, above the optimisers (search/) and the plans (plans/): a scenario in, the
answer out. ``optimize(scenario, runs=Runs(R, ...), ...)``:

1. the pre-check (model/precheck.py): targets no plan can visit are named at once (or left out,
   optimizer.skip_impossible);
2. the search: R runs of the scenario's optimiser (``optimizer.algorithm``, or the ``algorithm``
   argument) with seeds seed, seed+1, ... (search/runs.py), the best kept (feasible first, then
   least penalised cost), within the search's share of the time limit (``search_limit``); in the
   j2 model with a time limit and the perigee margin by inclination, once at the margin's floor and
   once at the inclination's margin, each in half the time (``perigee_margins``), steps 3-4 for each
   and the cheaper corrected plan that holds every check kept;
3. the plan of the best (plans/plan.py);
4. in the j2 model the correction of its legs under J2 (plans/correct.py), and of the optimiser's
   alternatives while they fit: the cheapest corrected plan without violations is kept;
5. the safety screens (plans/safety.py): the keep-out about every target over the whole mission, the
   missed-burn drift, and the conjunction screen against the catalogue given (``screen``: the node's
   every TLE), on each corrected candidate (they choose among them);
   in the full model, then, the kept plan's legs re-solved in the full force model (plans/hifi.py
   refine) and its screens flown again there; where that breaks a bound or a screen, the next
   feasible J2 plan the same while the time allows (``_refined``);
6. the independent verification (plans/verify.py).
The time limit is the whole answer: search, correction of the candidates and verification.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from msfi_core import walltime
from msfi_core.astro import dynamics
from msfi_core.model.layout import J2_PERIGEE_MARGIN_KM, j2_perigee_margin_km
from msfi_core.model.precheck import impossible_targets
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import Scenario
from msfi_core.plans.correct import correct_plan
from msfi_core.plans.hifi import Again, refine
from msfi_core.plans.plan import build_plan
from msfi_core.plans.safety import add_budget, add_drift, add_keep_out, add_screen, drift_checked
from msfi_core.plans.verify import as_planned, verify_plan
from msfi_core.search.base import Result, optimizer
from msfi_core.search.runs import Runs, RunSummary, best_of, resolve_seed, run_all


#: the share of a time limit kept from the search for what follows it (the correction of the
#: candidates and the verification): the model's estimate per leg times the legs, held between 5 %
#: and 75 % of the limit so that the search always has a quarter (docs/RESULTS.md, Campaigns)
RESERVE_MIN_SHARE, RESERVE_MAX_SHARE = 0.05, 0.75
VERIFY_S_PER_LEG = 0.1
#: with the missed-burn drift checked: DRIFT_S_PER_LEG more kept from the search per leg (the
#: planner's drifts and keep-out screen of every candidate, and the verifier's), of which
#: DRIFT_VERIFY_S_PER_LEG is kept from the candidates' correction for the verifier's own drifts and
#: whole-mission keep-out; sized on the 30-target catalogue's answers (docs/RESULTS.md, The mission's
#: end)
DRIFT_VERIFY_S_PER_LEG = 0.35
DRIFT_S_PER_LEG = 0.75


def search_limit(time_limit_s: float | None, n_targets: int, model: str = dynamics.J2.name,
                 drift: bool = False) -> float | None:
    """The search's share of a whole-answer time limit (None: no limit); drift: the missed-burn
    drift is checked (DRIFT_S_PER_LEG more kept per leg)."""
    if not time_limit_s:
        return None
    per_leg = dynamics.model(model).reserve_s_per_leg + (DRIFT_S_PER_LEG if drift else 0.0)
    reserve = min(RESERVE_MAX_SHARE, max(RESERVE_MIN_SHARE, per_leg * n_targets / time_limit_s))
    return time_limit_s * (1.0 - reserve)


def default_model(scenario: Scenario, whole_s: float | None) -> tuple[Scenario, str | None]:
    """A scenario whose dynamics.model is null with the model of its targets set (Scenario.dynamics_model:
    full when every target is a TLE), and why (None when the scenario names its model). Within a time
    limit the full model is kept only while its work after the search (its reserve per leg, and the
    missed-burn drift's) fits in RESERVE_MAX_SHARE of the limit; past that the plan is made in j2
    and says so (a j2 plan does not fly as planned in the real forces: docs/spec/MODEL.md)."""
    if scenario.dynamics.model is not None:
        return scenario, None
    name = scenario.dynamics_model
    why = {dynamics.FULL.name: "every target is a TLE", dynamics.J2.name: "TLE targets and targets given by elements",
           dynamics.TWO_BODY.name: "targets given by elements alone"}.get(name, "by the targets")
    if name == dynamics.FULL.name and whole_s:
        legs = len(scenario.targets)
        need = (dynamics.FULL.reserve_s_per_leg + (DRIFT_S_PER_LEG if drift_checked(scenario) else 0.0)) * legs
        if need > RESERVE_MAX_SHARE * whole_s:
            name = dynamics.J2.name
            why += (f", but the full model's re-solution, checks and verification of {legs} legs (about {need:.0f} s) "
                    f"do not fit in {RESERVE_MAX_SHARE:.0%} of the {whole_s:.1f} s limit")
    return scenario.with_overrides(dynamics={"model": name}), f"{why}: {name}"


def products_s(scenario: Scenario, limit_s: float | None) -> float:
    """The seconds a caller needs after the plan to sample its trajectory once in the plan's model
    (the node's path, OEM and markers share one sampling: plans/trajectory.py coast_arcs): the
    model's sample_s_per_leg per target, in the model default_model gives the scenario."""
    model = default_model(scenario, limit_s)[0].dynamics_model
    return dynamics.model(model).sample_s_per_leg * len(scenario.targets)


def _checked(scenario, plan: dict, screen) -> dict:
    """The plan with the mission-level checks of model/constraints.py MISSION added (plans/safety.py):
    the keep-out about every target over the whole mission, the missed-burn drift, the conjunction
    screen against the objects given, the servicer's dv budget."""
    add_keep_out(scenario, plan)
    add_drift(scenario, plan)
    add_screen(scenario, plan, screen)
    add_budget(scenario, plan)
    return plan


#: the least the J2 correction has scaled a feasible candidate's search-model dv: 0.949 over 586
#: of them (the test suite's and benchmarks' plans, 2026-12-24; the most 2.31), 1.021 over 78 in
#: bench/candidates.py (the most 4.88), less a margin. A
#: candidate whose search dv times this is above the cheapest feasible corrected plan so far
#: cannot win, and is not corrected (docs/RESULTS.md, The candidates that cannot win)
CORRECTION_RATIO_MIN = 0.9


def _same_mission(a, b) -> bool:
    """Two (perm, genes) of one mission: the same order and genes equal to 1e-9 (a polished seed
    that came back as the search's result)."""
    if not np.array_equal(a[0], b[0]) or a[1] is None or b[1] is None:
        return False
    ga, gb = np.asarray(a[1]), np.asarray(b[1])
    return ga.shape == gb.shape and bool(np.allclose(ga, gb, rtol=1e-9, atol=1e-12))


def _cheapest_corrected(scenario, plan, best: Result, make, sun_at, interrupt, deadline=None, screen=None) -> dict:
    """The search's plan and its alternatives (Result.alternatives, made into plans by make(perm,
    genes)) each corrected under J2 and checked (_checked); the cheapest corrected plan without
    violations is kept (else the search's own): the mission-level checks act as constraints on the
    choice. Its dynamics.candidates lists them all: source, search-model dv, corrected dv, feasible,
    chosen, corrected. An alternative is not corrected when it is the search's own mission again,
    or when it cannot win (CORRECTION_RATIO_MIN); deadline (time.perf_counter()): an alternative is
    corrected only if the time its predecessor took still fits before it (the search's plan always is).
    Returns (the plan kept, [(source, plan)] of the feasible corrected ones, the cheapest first)."""
    t0 = time.perf_counter()
    plans = [("search", _checked(scenario, correct_plan(scenario, plan, sun_at=sun_at, deadline=deadline), screen))]
    skipped = []
    took = time.perf_counter() - t0
    for k, (perm, genes) in enumerate(best.alternatives, start=1):
        if interrupt is not None and interrupt():
            break
        if deadline is not None and time.perf_counter() + took > deadline:
            break
        if _same_mission((perm, genes), (best.perm, best.genes)):
            continue
        alt = make(perm, genes)
        if alt["legs"]:
            cheapest = min((p["total_dv_m_s"] for _, p in plans if p["feasible"]), default=np.inf)
            if alt.get("total_dv_m_s") is not None and alt["total_dv_m_s"] * CORRECTION_RATIO_MIN > cheapest:
                skipped.append((f"alternative {k}", alt))
                continue
            t1 = time.perf_counter()
            plans.append((f"alternative {k}",
                          _checked(scenario, correct_plan(scenario, alt, sun_at=sun_at, deadline=deadline), screen)))
            took = time.perf_counter() - t1
    ok = sorted((i for i, (_, p) in enumerate(plans) if p["feasible"]), key=lambda i: plans[i][1]["total_dv_m_s"])
    chosen = ok[0] if ok else 0
    out = plans[chosen][1]
    out["dynamics"]["candidates"] = [
        {"source": src, "two_body_total_dv_m_s": p["dynamics"].get("two_body_total_dv_m_s"),
         "total_dv_m_s": p["total_dv_m_s"], "feasible": bool(p["feasible"]), "chosen": i == chosen, "corrected": True}
        for i, (src, p) in enumerate(plans)] + [
        {"source": src, "two_body_total_dv_m_s": p["total_dv_m_s"], "total_dv_m_s": None, "feasible": None,
         "chosen": False, "corrected": False} for src, p in skipped]
    return out, [plans[i] for i in ok]


#: with a time limit and dynamics.j2_margin_perigee_km null, the j2 search is tried at the margin
#: floor (layout.J2_PERIGEE_MARGIN_KM) and then at the inclination's margin (layout.j2_perigee_margin_km)
#: when that is at least this much above the floor, each search given half the search's time and each
#: plan's candidates corrected in its own half of the correction's: the cheapest corrected plan that
#: holds every check is kept (docs/RESULTS.md, The perigee margin tried in turn)
LADDER_MIN_GAP_KM = 10.0


def perigee_margins(problem: Problem) -> list:
    """The perigee margins (km) the search tries in turn, each a fixed dynamics.j2_margin_perigee_km;
    [None]: the scenario's own, once (outside the j2 model, a margin set, or the inclination's margin
    within LADDER_MIN_GAP_KM of the floor)."""
    if not problem.model.corrected or problem.scenario.dynamics.j2_margin_perigee_km is not None:
        return [None]
    formula = j2_perigee_margin_km(problem)
    if formula < J2_PERIGEE_MARGIN_KM + LADDER_MIN_GAP_KM:
        return [None]
    return [J2_PERIGEE_MARGIN_KM, formula]


def _rung_ends(whole, problem: Problem, drift: bool, count: int, t0: float) -> list:
    """Per margin tried, (the end of its search, the end of its candidates' correction) as
    time.perf_counter() stamps (None: no limit): the search's share of the limit (search_limit) and
    the correction's (what is left before the verification's share) each split evenly, in turn."""
    if not whole:
        return [(None, None)] * count
    search = search_limit(whole, problem.n, problem.dynamics, drift=drift)
    verify = (VERIFY_S_PER_LEG + (DRIFT_VERIFY_S_PER_LEG if drift else 0.0) + problem.model.refine_s_per_leg) * problem.n
    correct = max(0.0, whole - verify - search)
    return [(t0 + (k + 1) * search / count + k * correct / count, t0 + (k + 1) * (search + correct) / count)
            for k in range(count)]


@dataclass(frozen=True)
class _Call:
    """What every search of one optimize call shares."""
    scenario: Scenario
    algorithm: str
    method: str
    seeds: list
    how: Runs
    sun_at: object
    screen: object


def _search_and_plan(call: _Call, problem: Problem, time_limit_s, until, t0: float):
    """The runs of the search on problem (time_limit_s: its share), the plan of the best and, in a
    corrected model, the cheapest corrected plan of it and its alternatives (_cheapest_corrected,
    until the stamp until), else the plan checked. Returns (plan, best Result, results, [(source,
    plan)] of the feasible ones, the cheapest first)."""
    results = run_all(problem, call.scenario, call.algorithm, call.method, call.seeds, time_limit_s=time_limit_s,
                      how=call.how, sun_at=call.sun_at)
    best_seed, best = best_of(results)
    stats = {"evaluations": int(sum(r.evaluations for _, r in results)), "generations": best.generations,
             "wall_s": time.perf_counter() - t0, "first_feasible_generation": best.first_feasible_generation,
             "history": best.history, "runs": len(results), "stopped": best.stopped,
             "population": call.scenario.optimizer.population,
             "generations_requested": call.scenario.optimizer.generations, "algorithm": call.algorithm}

    def make(perm, genes):
        return build_plan(problem, perm, genes, method=call.method, seed=best_seed, stats=stats)
    plan = make(best.perm, best.genes)
    if problem.model.corrected and plan["legs"]:
        plan, feasible = _cheapest_corrected(call.scenario, plan, best, make, call.sun_at, call.how.interrupt,
                                             deadline=until, screen=call.screen)
    else:
        _checked(call.scenario, plan, call.screen)
        feasible = [("search", plan)] if plan["feasible"] else []
    return plan, best, results, feasible


def _chosen_rung(rungs: list):
    """Of the (margin, plan, best, results, feasible) of each margin tried, the cheapest feasible
    plan's; when none is feasible, the last margin's (the widest: the answer of the scenario's margin
    alone)."""
    ok = [r for r in rungs if r[1]["feasible"]]
    return min(ok, key=lambda r: r[1]["total_dv_m_s"]) if ok else rungs[-1]


#: the verifier's time per leg in a refined (full) model: its flights and missed-burn drifts, 0.70 s a
#: leg on a 7-leg ISS-like plan (idle, the drifts on both cores), with a loaded machine's margin: what
#: _refined keeps for it
REFINED_VERIFY_S_PER_LEG = 1.5


def _held_for_drift(plan: dict) -> frozenset:
    """The legs (indices from 0) to re-solve at their J2 flyby velocity where a plan re-solved in
    the full model breaks the missed-burn drift: the state before a leg's first impulse is where the
    leg before it left the servicer, before its second also where its first impulse put it, so the
    leg before for either and the leg itself for the second (their J2 states passed the J2 stage's
    drift screen)."""
    out = set()
    for v in plan["violations"]:
        if v.get("constraint") == "missed_burn" and v.get("leg"):
            k = int(v["leg"]) - 1
            out.update((k - 1, k) if v.get("impulse") == 2 else (k - 1,))
    return frozenset(k for k in out if k >= 0)


def _refined(call: _Call, first: dict, pool: list, deadline: float | None) -> dict:
    """The J2 plan first re-solved in the full model (plans/hifi.py refine) and checked there
    (_checked: the whole-mission keep-out, the missed-burn drift, the conjunction screen, the dv
    budget, all flown in the full model). Where that breaks the missed-burn drift, the same plan again
    with the legs the drift names re-solved at their J2 flyby velocity first (_held_for_drift); where
    it still breaks a bound or a check, the next of pool ([(source, J2 plan)] feasible in J2, the
    cheapest first) the same; each while the time the last one took still fits before deadline (a
    time.perf_counter() stamp, None: no limit). The first feasible one is kept (else the first). The
    plan's dynamics.refined.tried lists each: source, the legs held first, J2 dv, dv, feasible, the
    constraints broken."""
    queue = [("chosen", first, frozenset(), None)] + [(src, p, frozenset(), None) for src, p in pool if p is not first]
    tried = []
    while queue:
        src, j2_plan, held, kept = queue.pop(0)
        t = time.perf_counter()
        out, done = refine(call.scenario, j2_plan, sun_at=call.sun_at, again=Again(held, kept))
        t_checks = time.perf_counter()
        _checked(call.scenario, out, call.screen)
        if out.get("safety") is not None:
            out["safety"]["model"] = dynamics.FULL.name
        tried.append((src, held, out))
        if out["feasible"] or not queue and held:
            break
        again = _held_for_drift(out) - held
        n = max(1, len(done.dvs))
        # the next one's time as this one's: its re-solved legs' share of this re-solution, and the checks
        need = (time.perf_counter() - t_checks) + (t_checks - t) * (
            (n - min(held | again)) / n if again else 1.0)
        if again:
            # the same plan, its legs before the first held kept as solved
            queue.insert(0, (src, j2_plan, held | again, done))
        if not queue or (call.how.interrupt is not None and call.how.interrupt()) or \
                (deadline is not None and time.perf_counter() + need > deadline):
            break
    chosen = next((p for _, _, p in tried if p["feasible"]), tried[0][2])
    stage = {key: first["dynamics"][key] for key in ("candidates", "perigee_margins") if key in first["dynamics"]}
    chosen["dynamics"].update(stage)
    chosen["dynamics"]["refined"]["tried"] = [
        {"source": src, "held_first": sorted(k + 1 for k in held),
         "j2_total_dv_m_s": float(p["dynamics"]["refined"]["j2_total_dv_m_s"]),
         "total_dv_m_s": float(p["total_dv_m_s"]), "feasible": bool(p["feasible"]), "chosen": p is chosen,
         "broken": sorted({v["constraint"] for v in p["violations"]})} for src, held, p in tried]
    return chosen


def optimize(scenario: Scenario, *, method: str | None = None, runs: Runs | int = 1, seed: int | None = None,
             time_limit_s: float | None = None, verify: bool = True, sun_at=None, algorithm: str | None = None,
             screen=None, clock: walltime.WallClock | None = None):
    """Returns (plan, best Result, [(seed, Result) per run]). See the module docstring.
    sun_at: a picklable sun model (default: the analytic ephemeris). runs: how many runs, and how
    they are made and watched (search/runs.py Runs; an int: that many, the defaults). screen: the
    objects to screen the plan against ([(id, name, Tle)], plans/screen.py read_catalogue), or None.
    clock: when the caller's clock started and what it needs after (walltime.WallClock; default: now,
    nothing): the time limit is the wall time from then."""
    how = runs if isinstance(runs, Runs) else Runs(count=int(runs))
    interrupt = how.interrupt
    clock = clock or walltime.WallClock()
    t0 = clock.origin()
    method = method or scenario.optimizer.method
    algorithm = algorithm or scenario.optimizer.algorithm
    optimizer(algorithm)                      # an unknown name is refused before any work
    base_seed = resolve_seed(seed if seed is not None else scenario.optimizer.seed)
    seeds = [base_seed + k for k in range(how.count)]
    # the whole answer within the limit: the search gets its share, the candidates' correction and the
    # verification the rest (search_limit)
    whole = time_limit_s if time_limit_s is not None else scenario.optimizer.time_limit_s
    whole = clock.whole(whole)
    # the model of a scenario that leaves it to the targets, and whether the full model fits the limit
    scenario, model_reason = default_model(scenario, whole)
    # what no plan can visit is said before any search (model/precheck.py)
    problem = Problem(scenario, method=method, sun_at=sun_at)
    impossible = impossible_targets(problem)
    skipped = []
    if impossible:
        keep = [i for i in problem.ids if i not in {x.target for x in impossible}]
        if not scenario.optimizer.skip_impossible or not keep:
            return _impossible_plan(problem, impossible, method, base_seed, algorithm, t0)
        skipped = [x.target for x in impossible]
        scenario = scenario.with_overrides(target_ids=keep)
        problem = Problem(scenario, method=method, sun_at=sun_at)
    call = _Call(scenario, algorithm, method, seeds, how, sun_at, screen)
    margins = perigee_margins(problem) if whole else [None]
    ends = _rung_ends(whole, problem, drift_checked(scenario), len(margins), t0)
    rungs = []
    for k, margin in enumerate(margins):
        if k and interrupt is not None and interrupt():
            break
        own = problem if margin is None else Problem(
            scenario.with_overrides(dynamics={"j2_margin_perigee_km": margin}), method=method, sun_at=sun_at)
        search_end, correct_end = ends[k]
        limit = None if search_end is None else max(0.01, search_end - time.perf_counter())
        rungs.append((margin, *_search_and_plan(call, own, limit, correct_end, t0)))
        if rungs[-1][2].stopped == "cancelled":
            break
    margin, plan, best, results, _ = _chosen_rung(rungs)
    if len(rungs) > 1:
        plan["dynamics"]["perigee_margins"] = [
            {"margin_km": m, "two_body_total_dv_m_s": p["dynamics"].get("two_body_total_dv_m_s"),
             "total_dv_m_s": p["total_dv_m_s"], "feasible": bool(p["feasible"]), "chosen": m == margin}
            for m, p, _, _, _ in rungs]
    if problem.model.corrected and plan["legs"]:
        for m, kept, _, _, feasible in rungs:
            for p in [kept] + [p for _, p in feasible]:
                p["dynamics"]["search_margin_perigee_km"] = j2_perigee_margin_km(problem) if m is None else float(m)
        if problem.model.refined:
            # the chosen plan re-solved and checked in the full model; where that fails, the next
            # feasible J2 plan of every margin tried, the cheapest first, while the time allows
            pool = sorted(((f"{src} (margin {p['dynamics']['search_margin_perigee_km']:.1f} km)", p)
                           for *_, feasible in rungs for src, p in feasible), key=lambda sp: sp[1]["total_dv_m_s"])
            deadline = None if whole is None else t0 + whole - REFINED_VERIFY_S_PER_LEG * problem.n
            plan = _refined(call, plan, pool, deadline)
    plan["runs"] = [RunSummary(s, r.cost, r.dv_m_s, r.feasible, r.wall_s, r.first_feasible_generation).__dict__
                    for s, r in results]
    for v in plan["violations"]:
        v.setdefault("after", "search")
    plan["impossible_targets"] = [x.as_dict() for x in impossible]
    plan["skipped_targets"] = skipped
    if model_reason is not None:
        plan["dynamics"]["model_reason"] = model_reason
    plan["stats"]["answer_s"] = time.perf_counter() - t0
    if verify:
        add_verification(scenario, plan, sun_at=sun_at)
    return plan, best, results


def add_verification(scenario: Scenario, plan: dict, sun_at=None) -> dict:
    """The plan's independent verification (plans/verify.py) into its ``verification`` section, on
    the scenario it was planned on (without the targets the pre-check skipped), and its time added
    to ``stats.answer_s``. optimize calls it when asked to verify; campaign.py calls it for the
    servicer plans it keeps (a plan it will make again is not verified)."""
    t0 = time.perf_counter()
    scenario = as_planned(scenario, plan)          # a null model: the one default_model chose, as the plan states
    skipped = set(plan.get("skipped_targets") or ())
    if skipped:
        scenario = scenario.with_overrides(target_ids=[i for i in scenario.target_ids() if i not in skipped])
    plan["verification"] = verify_plan(scenario, plan, sun_at=sun_at)
    plan["stats"]["answer_s"] = plan["stats"].get("answer_s", 0.0) + time.perf_counter() - t0
    return plan


def _impossible_plan(problem, impossible, method, seed, algorithm, t0):
    """The answer when the pre-check finds targets no plan can visit: no legs, not feasible, a
    violation per target (after "pre-check") naming the bound and the value that would admit it."""
    sc = problem.scenario
    wall = time.perf_counter() - t0
    result = Result(perm=np.arange(problem.n), genes=np.zeros((problem.n, 5)), cost=math.inf, dv_m_s=0.0,
                    feasible=False, generations=0, evaluations=0, wall_s=wall, first_feasible_generation=None,
                    stopped="impossible")
    violations = [{"leg": None, "constraint": x.constraint, "value": x.needed, "limit": x.limit,
                   "target": x.target, "after": "pre-check", "message": x.message} for x in impossible]
    plan = {"scenario": sc.name, "epoch": sc.epoch, "method": method, "seed": seed, "frame": "GCRF",
            "sequence": [], "legs": [], "total_dv_m_s": 0.0, "fuel_kg": 0.0, "mission_time_h": 0.0,
            "feasible": False, "violations": violations,
            "stats": {"evaluations": 0, "generations": 0, "wall_s": wall, "answer_s": wall, "runs": 0,
                      "stopped": "impossible", "algorithm": algorithm, "population": sc.optimizer.population,
                      "generations_requested": sc.optimizer.generations, "history": [],
                      "first_feasible_generation": None},
            "servicer": {"r_km": [float(q) for q in sc.servicer.r0], "v_km_s": [float(q) for q in sc.servicer.v0]},
            "dynamics": {"model": problem.dynamics, "corrected": False},
            "impossible_targets": [x.as_dict() for x in impossible], "skipped_targets": [], "runs": [],
            "verification": {"ok": False, "method": "pre-check (model/precheck.py)", "model": problem.dynamics,
                             "legs": [], "failures": [x.message for x in impossible]}}
    return plan, result, [(seed, result)]
