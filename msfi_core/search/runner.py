"""Independent optimisation runs and the plan of the best one, for any optimiser of search/base.py.

``optimize(scenario, runs=R, ...)`` runs the scenario's optimiser (``optimizer.algorithm``, or the
``algorithm`` argument) R times with seeds seed, seed+1, ..., keeps the
best (feasible first, then least penalised cost), builds its plan and verifies it independently.
One run executes in this process (progress and cancel through ``callback``); several go through a
``concurrent.futures.Executor``: by default a process pool (spawned workers, one per core), or any
executor the caller passes, e.g. dask.distributed's ``Client.get_executor()`` to use a cluster.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import time
from dataclasses import dataclass

import numpy as np

from msfi_core.model.problem import Problem
from msfi_core.model.scenario import Scenario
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
             sun_at=None) -> Result:
    """One run in a pool worker; it stops at the next generation if the process that started the
    pool has died (a pool worker would otherwise go on computing for nobody)."""
    if threads:
        import numba
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    problem = Problem(scenario, method=method, sun_at=sun_at)
    parent = os.getppid()
    return optimizer(algorithm)(problem, scenario.optimizer, seed, time_limit_s=time_limit_s,
                                callback=lambda _info: os.getppid() == parent)


def _better(a: Result, b: Result | None) -> bool:
    if b is None:
        return True
    if a.feasible != b.feasible:
        return a.feasible
    return a.cost < b.cost


def optimize(scenario: Scenario, *, method: str | None = None, runs: int = 1, seed: int | None = None,
             workers: int | None = None, executor: cf.Executor | None = None, callback=None,
             time_limit_s: float | None = None, verify: bool = True, sun_at=None, inline: bool = False,
             interrupt=None, algorithm: str | None = None):
    """Returns (plan, best Result, [(seed, Result) per run]). See the module docstring.
    sun_at: a picklable sun model (default: the analytic ephemeris). inline: several runs one after
    another in this process (each on every core), with the per-generation callback; a callback
    returning False then stops all runs (the ROS node's cancel); interrupt() -> True stops them
    within a generation (in-process runs only)."""
    method = method or scenario.optimizer.method
    algorithm = algorithm or scenario.optimizer.algorithm
    run = optimizer(algorithm)
    base_seed = resolve_seed(seed if seed is not None else scenario.optimizer.seed)
    seeds = [base_seed + k for k in range(runs)]
    t0 = time.perf_counter()
    results: list[tuple[int, Result]] = []
    problem = None
    if (runs == 1 or inline) and executor is None:
        problem = Problem(scenario, method=method, sun_at=sun_at)
        for s in seeds:
            res = run(problem, scenario.optimizer, s, callback=callback, time_limit_s=time_limit_s,
                      interrupt=interrupt)
            results.append((s, res))
            if res.stopped == "cancelled":
                break
    else:
        own = executor is None
        n_workers = workers or os.cpu_count() or 1
        if own:
            executor = cf.ProcessPoolExecutor(max_workers=min(n_workers, runs), mp_context=mp.get_context("spawn"))
        threads = max(1, (os.cpu_count() or 1) // min(n_workers, runs))
        try:
            futures = {executor.submit(_one_run, scenario, algorithm, method, s, threads, time_limit_s, sun_at): s for s in seeds}
            for done, fut in enumerate(cf.as_completed(futures), start=1):
                res = fut.result()
                results.append((futures[fut], res))
                if callback is not None:
                    callback(Progress(res.generations, scenario.optimizer.generations, res.cost, res.dv_m_s,
                                      res.feasible, float(res.feasible), res.evaluations, res.wall_s,
                                      run=done, runs=runs, finished=True))
        finally:
            if own:
                executor.shutdown(wait=True, cancel_futures=True)
        results.sort(key=lambda x: x[0])
    best_seed, best = None, None
    for s, res in results:
        if _better(res, best):
            best_seed, best = s, res
    if problem is None:
        problem = Problem(scenario, method=method, sun_at=sun_at)
    stats = {"evaluations": int(sum(r.evaluations for _, r in results)), "generations": best.generations,
             "wall_s": time.perf_counter() - t0, "first_feasible_generation": best.first_feasible_generation,
             "history": best.history, "runs": len(results), "stopped": best.stopped,
             "population": scenario.optimizer.population, "generations_requested": scenario.optimizer.generations,
             "algorithm": algorithm}
    plan = build_plan(problem, best.perm, best.genes, method=method, seed=best_seed, stats=stats)
    plan["runs"] = [RunSummary(s, r.cost, r.dv_m_s, r.feasible, r.wall_s, r.first_feasible_generation).__dict__
                    for s, r in results]
    if verify:
        plan["verification"] = verify_plan(scenario, plan, sun_at=sun_at)
    return plan, best, results
