"""The paper's HEGA made strong: its initial population seeded from the decomposition search and
its best individual polished (a memetic GA). The node's default optimiser.

1. Seeds: the beam search (search/beam.py, width ``beam_width``) gives complete missions; the best
   SEEDS become chromosomes, the first POLISHED_SEEDS (as many as beam polishes) of them polished
   (search/polish.py), so that the GA starts from the beam optimiser's result.
2. HEGA (search/hega.py, the scenario's method, population and generations) from a population
   whose first individuals are those seeds, the rest random as in the paper.
3. The polish of the GA's best individual.
The polished seeds (the decomposition's best missions, best first) are returned as alternatives:
in the j2 model the pipeline corrects them after the GA's plan while its deadline allows and keeps
the cheapest corrected plan that holds every check (a lower search cost does not always correct to
a lower J2 cost, and the missed-burn drift is seen only after the correction).

With a time limit the phases end at shares of it (``phase_ends``): the beam search by 60 %, as
in ``beam`` alone (its width cut to what ends by then; the 9-target cases need under 15 %), the
polish of the seeds at 55 % or, when the beam took longer than 40 %, 15 % of the limit after it,
the GA at 85 %, the final polish at 98 %. A problem too large for its limit (30 targets in 60 s)
so starts from the same beam as ``beam`` alone and gets time to polish its seeds, which is where
its plan comes from. Progress: the seeding
and polish phases report generation 0 (and the generations of the GA), the GA its generations.
Seeded and repeatable (the beam and the polish draw nothing; the GA's stream is the seed's).
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from msfi_core.model.problem import Problem
from msfi_core.model.scenario import OptimizerSettings
from msfi_core.search import beam, hega, polish
from msfi_core.search.base import Progress, Result

SEEDS = 20
#: it reads the settings of both optimisers it is made of (search/base.py)
SETTINGS_ROWS = beam.SETTINGS_ROWS + hega.SETTINGS_ROWS
POLISHED_SEEDS = beam.POLISHED        # as many as the beam search alone polishes: memetic starts from its result


BEAM_SHARE = beam.SEARCH_SHARE   # of the time limit: the beam search ends by then, as in beam alone
SEED_POLISH, GA_END, FINAL_END = 0.55, 0.85, 0.98


def estimate_seconds(settings: OptimizerSettings, n_targets: int) -> float:
    """Rough wall time of one run without a time limit: the beam search, then the GA."""
    return beam.estimate_seconds(settings, n_targets) + hega.estimate_seconds(settings, n_targets)


def step_seconds(settings: OptimizerSettings, n_targets: int) -> float:
    """Rough wall time of one step past a time limit (a generation, or a leg of the beam)."""
    return max(beam.step_seconds(settings, n_targets), hega.step_seconds(settings, n_targets))


def phase_ends(beam_end: float) -> tuple[float, float, float]:
    """The ends of the seed polish, the GA and the final polish, as shares of the time limit,
    given the share at which the beam search ended."""
    return max(SEED_POLISH, min(GA_END, beam_end + 0.15)), GA_END, FINAL_END


def _alternatives(seeds: list, perm: np.ndarray, genes: np.ndarray) -> list:
    """The polished seeds, best first, each once and not the result itself: the pipeline corrects
    them in turn while its deadline allows and keeps the cheapest that holds every check."""
    out: list = []
    for p, g in seeds:
        same = [(q, h) for q, h in [(perm, genes), *out] if np.array_equal(p, q) and np.array_equal(g, h)]
        if not same:
            out.append((p, g))
    return out


def run(problem: Problem, settings: OptimizerSettings, seed: int, *, callback=None,
        time_limit_s: float | None = None, interrupt=None) -> Result:
    t0 = time.perf_counter()
    limit = time_limit_s if time_limit_s is not None else settings.time_limit_s
    at = (lambda share: None) if limit is None else (lambda share: t0 + share * limit)   # noqa: E731
    gens = settings.generations

    def phase(info: Progress) -> bool:
        if callback is None:
            return True
        return callback(replace(info, generation=0, generations=gens)) is not False

    # 1. seeds from the decomposition
    nodes, evaluations, stopped = beam.search(problem, settings.beam_width, deadline=at(BEAM_SHARE),
                                              interrupt=interrupt, callback=phase, t0=t0)
    if stopped == "cancelled":                    # cancelled while seeding: the best mission so far
        perm, genes = beam.chromosome(problem, nodes[0])
        ev = problem.evaluate(perm[None], genes[None])
        return Result(perm=perm, genes=genes, cost=float(ev.cost[0]), dv_m_s=float(ev.dv[0] * 1000.0),
                      feasible=bool(ev.feasible[0]), generations=0, evaluations=evaluations,
                      wall_s=time.perf_counter() - t0, first_feasible_generation=None, stopped="cancelled")
    ends = phase_ends(0.0 if limit is None or limit <= 0 else (time.perf_counter() - t0) / limit)
    seeds = [beam.chromosome(problem, nd) for nd in beam.complete_missions(problem, nodes)[:SEEDS]]
    if seeds:
        polished, evaluations = beam.polish_best(problem, seeds[:POLISHED_SEEDS], deadline=at(ends[0]),
                                                 interrupt=interrupt, callback=phase, evaluations=evaluations,
                                                 t0=t0, keep=POLISHED_SEEDS)
        # the polished ones first; seeds the deadline left unpolished stay as they are
        seeds = [(p, g) for _, _, _, p, g in polished] + seeds[len(polished):]
    initial = (np.array([p for p, _ in seeds]), np.array([g for _, g in seeds])) if seeds else None
    # 2. the GA from the seeded population
    remaining = None if limit is None else max(0.0, at(ends[1]) - time.perf_counter())
    res = hega.run(problem, settings, seed, callback=callback, time_limit_s=remaining, interrupt=interrupt,
                   initial=initial)
    evaluations += res.evaluations
    perm, genes = res.perm, res.genes
    # 3. the polish of its best
    if res.stopped != "cancelled" and not (interrupt is not None and interrupt()):
        perm, genes, evals = polish.polish(problem, perm, genes, deadline=at(ends[2]), interrupt=interrupt)
        evaluations += evals
    ev = problem.evaluate(perm[None], genes[None])
    cost = float(ev.cost[0])
    history = list(res.history) + ([cost] if cost < (res.history[-1] if res.history else np.inf) else [])
    alternatives = _alternatives(seeds[:POLISHED_SEEDS], perm, genes)
    return Result(perm=perm, genes=genes, cost=cost, dv_m_s=float(ev.dv[0] * 1000.0), feasible=bool(ev.feasible[0]),
                  generations=res.generations, evaluations=evaluations, wall_s=time.perf_counter() - t0,
                  first_feasible_generation=res.first_feasible_generation, history=history,
                  stopped="cancelled" if stopped == "cancelled" else res.stopped, alternatives=alternatives)
