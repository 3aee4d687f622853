"""Independent runs of one optimiser (search/base.py), and the best of them.

``run_all`` runs the optimiser once per seed: in this process one after another (progress and
cancel through ``callback``), or through a ``concurrent.futures.Executor``: by default a process
pool (spawned workers, one per core), or any executor the caller passes, e.g. dask.distributed's
``Client.get_executor()`` to use a cluster. The plan pipeline (msfi_core/pipeline.py) calls it.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import queue
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from msfi_core.model.problem import Problem
from msfi_core.model.scenario import Scenario
from msfi_core.search.base import Progress, Result, optimizer


@dataclass(frozen=True)
class Runs:
    """How the runs of one optimisation are made and watched (run_all): count runs (seeds seed,
    seed + 1, ...); workers processes (default one per core) or a caller's executor, or inline (one
    after another here); callback(Progress) -> False stops them, and so does interrupt() -> True."""
    count: int = 1
    workers: int | None = None
    executor: cf.Executor | None = None
    inline: bool = False
    callback: Callable | None = None
    interrupt: Callable | None = None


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


def best_of(results: list[tuple[int, Result]]) -> tuple[int | None, Result | None]:
    """The best (seed, Result) of the runs: feasible first, then the least penalised cost."""
    best_seed, best = None, None
    for s, res in results:
        if _better(res, best):
            best_seed, best = s, res
    return best_seed, best


def run_all(problem: Problem, scenario: Scenario, algorithm: str, method: str, seeds: list[int], *,
            time_limit_s=None, how: Runs = Runs(), sun_at=None) -> list[tuple[int, Result]]:
    """One run of `algorithm` per seed, as (seed, Result) sorted by seed. One run, or how.inline,
    or one worker: here, one after another (each on every core); else how.workers processes
    (default one per core) or how.executor. how.callback(Progress) sees every step of every run
    (with this process's pool, not with a foreign executor) and one record per finished run;
    returning False stops all runs, and so does how.interrupt() -> True, within a step."""
    callback, interrupt, workers, executor = how.callback, how.interrupt, how.workers, how.executor
    run = optimizer(algorithm)
    runs = len(seeds)
    results: list[tuple[int, Result]] = []
    combined = _Combined(callback, runs)
    gens = scenario.optimizer.generations
    if (runs == 1 or how.inline or (workers == 1 and executor is None)) and executor is None:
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
    return results
