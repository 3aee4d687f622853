"""Independent optimisation runs and the plan of the best one, for any optimiser of search/base.py.

``optimize(scenario, runs=R, ...)`` runs the scenario's optimiser (``optimizer.algorithm``, or the
``algorithm`` argument) R times with seeds seed, seed+1, ..., keeps the
best (feasible first, then least penalised cost), builds its plan, corrects its legs under J2 (j2
model, plans/correct.py; the optimiser's alternatives too, and the cheapest corrected plan is kept)
and verifies it independently.
One run executes in this process (progress and cancel through ``callback``); several go through a
``concurrent.futures.Executor``: by default a process pool (spawned workers, one per core), or any
executor the caller passes, e.g. dask.distributed's ``Client.get_executor()`` to use a cluster.
"""
from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing as mp
import os
import queue
import time
from dataclasses import dataclass, replace

import numpy as np

from msfi_core.model.precheck import impossible_targets
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import Scenario
from msfi_core.plans.correct import correct_plan
from msfi_core.plans.plan import build_plan
from msfi_core.plans.verify import verify_plan
from msfi_core.search.base import Progress, Result, optimizer


@dataclass
class RunSummary:
    seed: int
    cost: float
    dv_m_s: float
    feasible: bool
    wall_s: float
    first_feasible_generation: int | None


def resolve_seed(seed: int | None) -> int:
    """A concrete seed: the one given, or a fresh one drawn from the OS (and then recorded)."""
    if seed is not None:
        return int(seed)
    return int(np.random.SeedSequence().entropy % (2 ** 63))


def _one_run(scenario: Scenario, algorithm: str, method: str, seed: int, threads: int | None, time_limit_s,
             sun_at=None, run: int = 1, runs: int = 1, channel=None) -> Result:
    """One run in a pool worker; it stops at the next generation if the process that started the
    pool has died (a pool worker would otherwise go on computing for nobody). channel: (progress
    queue, stop event) of a multiprocessing manager: its Progress records go to the queue, and
    the event stops it within a generation."""
    if threads:
        import numba
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    problem = Problem(scenario, method=method, sun_at=sun_at)
    parent = os.getppid()

    def callback(info):
        if os.getppid() != parent:
            return False
        if channel is None:
            return True
        channel[0].put(replace(info, run=run, runs=runs))
        return not channel[1].is_set()

    interrupt = None if channel is None else (lambda: channel[1].is_set() or os.getppid() != parent)
    return optimizer(algorithm)(problem, scenario.optimizer, seed, time_limit_s=time_limit_s, callback=callback,
                                interrupt=interrupt)


class _Combined:
    """The progress of several runs as one stream: each record keeps its run's generation and
    carries the best of the runs' latest records (feasible first) and the evaluations of all runs."""

    def __init__(self, callback, runs: int):
        self.callback, self.runs = callback, runs
        self.latest: dict[int, Progress] = {}

    def __call__(self, info: Progress) -> bool:
        if self.callback is None:
            return True
        self.latest[info.run] = info
        best = min(self.latest.values(), key=lambda p: (not p.best_feasible, p.best_cost))
        return self.callback(replace(info, best_cost=best.best_cost, best_dv_m_s=best.best_dv_m_s,
                                     best_feasible=best.best_feasible, runs=self.runs,
                                     evaluations=sum(p.evaluations for p in self.latest.values()))) is not False

    def finished(self, run: int, res: Result, generations: int) -> None:
        self(Progress(res.generations, generations, res.cost, res.dv_m_s, res.feasible, float(res.feasible),
                      res.evaluations, res.wall_s, run=run, runs=self.runs, finished=True))


def _better(a: Result, b: Result | None) -> bool:
    if b is None:
        return True
    if a.feasible != b.feasible:
        return a.feasible
    return a.cost < b.cost


#: the share of a time limit kept for what follows the search (correction of the candidates and the
#: verification), and its estimate per leg and model: in j2 two candidates' correction at 0.1-0.25 s
#: per leg each (30 legs about 7 s each, #11's note) and the DOP853 verification about 0.1 s per leg
RESERVE_MIN_SHARE, RESERVE_MAX_SHARE = 0.05, 0.4
RESERVE_S_PER_LEG = {"j2": 0.6, "two_body": 0.1}
VERIFY_S_PER_LEG = 0.1


def search_limit(time_limit_s: float | None, n_targets: int, model: str = "j2") -> float | None:
    """The search's share of a whole-answer time limit (None: no limit)."""
    if not time_limit_s:
        return None
    per_leg = RESERVE_S_PER_LEG.get(model, RESERVE_S_PER_LEG["j2"])
    reserve = min(RESERVE_MAX_SHARE, max(RESERVE_MIN_SHARE, per_leg * n_targets / time_limit_s))
    return time_limit_s * (1.0 - reserve)


def _cheapest_corrected(scenario, problem, plan, best: Result, method, seed, stats, sun_at, interrupt,
                        deadline=None) -> dict:
    """The search's plan and its alternatives (Result.alternatives) each corrected under J2; the
    cheapest corrected plan without violations is kept (else the search's own). Its
    dynamics.candidates lists them all: source, search-model dv, corrected dv, feasible, chosen.
    deadline (time.perf_counter()): an alternative is corrected only if the time its predecessor
    took still fits before it (the search's plan always is)."""
    t0 = time.perf_counter()
    plans = [("search", correct_plan(scenario, plan, sun_at=sun_at, deadline=deadline))]
    took = time.perf_counter() - t0
    for k, (perm, genes) in enumerate(best.alternatives, start=1):
        if interrupt is not None and interrupt():
            break
        if deadline is not None and time.perf_counter() + took > deadline:
            break
        alt = build_plan(problem, perm, genes, method=method, seed=seed, stats=stats)
        if alt["legs"]:
            t1 = time.perf_counter()
            plans.append((f"alternative {k}", correct_plan(scenario, alt, sun_at=sun_at, deadline=deadline)))
            took = time.perf_counter() - t1
    ok = [i for i, (_, p) in enumerate(plans) if p["feasible"]]
    chosen = min(ok, key=lambda i: plans[i][1]["total_dv_m_s"]) if ok else 0
    out = plans[chosen][1]
    out["dynamics"]["candidates"] = [
        {"source": src, "two_body_total_dv_m_s": p["dynamics"].get("two_body_total_dv_m_s"),
         "total_dv_m_s": p["total_dv_m_s"], "feasible": bool(p["feasible"]), "chosen": i == chosen}
        for i, (src, p) in enumerate(plans)]
    return out


def optimize(scenario: Scenario, *, method: str | None = None, runs: int = 1, seed: int | None = None,
             workers: int | None = None, executor: cf.Executor | None = None, callback=None,
             time_limit_s: float | None = None, verify: bool = True, sun_at=None, inline: bool = False,
             interrupt=None, algorithm: str | None = None):
    """Returns (plan, best Result, [(seed, Result) per run]). See the module docstring.
    sun_at: a picklable sun model (default: the analytic ephemeris). inline: several runs one after
    another in this process (each on every core). Otherwise several runs go to `workers` processes
    (default: one per core), or to `executor`. callback(Progress) sees every generation of every
    run (with this process's pool, not with a foreign executor) and one record per finished run;
    returning False stops all runs, and so does interrupt() -> True, within a generation."""
    t0 = time.perf_counter()
    method = method or scenario.optimizer.method
    algorithm = algorithm or scenario.optimizer.algorithm
    run = optimizer(algorithm)
    base_seed = resolve_seed(seed if seed is not None else scenario.optimizer.seed)
    seeds = [base_seed + k for k in range(runs)]
    # the whole answer within the limit: the search gets its share, the candidates' correction and the
    # verification the rest (search_limit)
    whole = time_limit_s if time_limit_s is not None else scenario.optimizer.time_limit_s
    deadline = t0 + whole if whole else None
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
    if whole:
        time_limit_s = max(0.01, search_limit(whole, problem.n, problem.dynamics) - (time.perf_counter() - t0))
    results: list[tuple[int, Result]] = []
    combined = _Combined(callback, runs)
    gens = scenario.optimizer.generations
    if (runs == 1 or inline or (workers == 1 and executor is None)) and executor is None:
        for k, s in enumerate(seeds, start=1):
            res = run(problem, scenario.optimizer, s, time_limit_s=time_limit_s, interrupt=interrupt,
                      callback=None if callback is None else (lambda info, k=k: combined(replace(info, run=k))))
            results.append((s, res))
            if runs > 1:
                combined.finished(k, res, gens)
            if res.stopped == "cancelled":
                break
    else:
        own = executor is None
        n_workers = min(workers or os.cpu_count() or 1, runs)
        ctx = mp.get_context("spawn")
        manager = ctx.Manager() if own else None
        channel = (manager.Queue(), manager.Event()) if own else None
        if own:
            executor = cf.ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx)
        threads = max(1, (os.cpu_count() or 1) // n_workers)
        try:
            futures = {executor.submit(_one_run, scenario, algorithm, method, s, threads, time_limit_s, sun_at,
                                       k, runs, channel): (k, s) for k, s in enumerate(seeds, start=1)}
            pending = set(futures)
            while pending:
                done, pending = cf.wait(pending, timeout=0.1, return_when=cf.FIRST_COMPLETED)
                stop = interrupt is not None and interrupt()
                while channel is not None:
                    try:
                        info = channel[0].get_nowait()
                    except queue.Empty:
                        break
                    if combined(info) is False:
                        stop = True
                for fut in done:
                    k, s = futures[fut]
                    res = fut.result()
                    results.append((s, res))
                    combined.finished(k, res, gens)
                if stop and channel is not None:
                    channel[1].set()
        finally:
            if own:
                executor.shutdown(wait=True, cancel_futures=True)
                manager.shutdown()
        results.sort(key=lambda x: x[0])
    best_seed, best = None, None
    for s, res in results:
        if _better(res, best):
            best_seed, best = s, res
    stats = {"evaluations": int(sum(r.evaluations for _, r in results)), "generations": best.generations,
             "wall_s": time.perf_counter() - t0, "first_feasible_generation": best.first_feasible_generation,
             "history": best.history, "runs": len(results), "stopped": best.stopped,
             "population": scenario.optimizer.population, "generations_requested": scenario.optimizer.generations,
             "algorithm": algorithm}
    plan = build_plan(problem, best.perm, best.genes, method=method, seed=best_seed, stats=stats)
    if problem.dynamics == "j2" and plan["legs"]:
        # the correction of the candidates ends where the verification's share begins
        until = None if deadline is None else deadline - VERIFY_S_PER_LEG * problem.n
        plan = _cheapest_corrected(scenario, problem, plan, best, method, best_seed, stats, sun_at, interrupt,
                                   deadline=until)
    plan["runs"] = [RunSummary(s, r.cost, r.dv_m_s, r.feasible, r.wall_s, r.first_feasible_generation).__dict__
                    for s, r in results]
    for v in plan["violations"]:
        v.setdefault("after", "search")
    plan["impossible_targets"] = [x.as_dict() for x in impossible]
    plan["skipped_targets"] = skipped
    if verify:
        plan["verification"] = verify_plan(scenario, plan, sun_at=sun_at)
    plan["stats"]["answer_s"] = time.perf_counter() - t0
    return plan, best, results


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
