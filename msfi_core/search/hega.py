"""The hybrid-encoding genetic algorithm (HEGA) of the paper, for both methods.

An individual is a visiting order (permutation) and real genes in [0, 1] (problem.py). Per
generation: tournament selection (size ``tournament``), crossover with probability ``p_crossover``
(simulated binary crossover, eta 15, on the reals, each gene with probability 1/2; order crossover
OX1 on the permutation), mutation of a child with probability ``p_mutation`` (polynomial mutation,
eta 20, on each real gene with probability 1/L, at least one gene; and, with probability 1/2, a swap
or an inversion in the permutation), then elitism: the ``elite`` best parents replace the worst
children. Fitness is 1/J~, i.e. the least penalised objective wins a tournament. With the repair
method and ``lamarckian``, a repaired leg's scheme is written back into the child's genes.

The whole population is evaluated per generation in one call (Problem.evaluate). The random stream
is numpy's PCG64 from ``seed``: the same seed and settings give the same result.
"""
from __future__ import annotations

import time

import numba as nb
import numpy as np

from msfi_core.jit import JIT
from msfi_core.model.problem import N_GENES, Problem
from msfi_core.model.scenario import OptimizerSettings
from msfi_core.search.base import Progress, Result

ETA_C, ETA_M = 15.0, 20.0
#: individuals evaluated between two looks at ``interrupt`` (about 0.1 s of repair on 2 cores)
CHUNK = 512

#: the setting rows this optimiser reads beyond the shared ones (optimizer.seed, time_limit_s,
#: penalties, method, rev_window): the GA's own (search/base.py OWNED checks each row has an owner)
SETTINGS_ROWS = ("optimizer.population", "optimizer.generations", "optimizer.p_crossover",
                 "optimizer.p_mutation", "optimizer.tournament", "optimizer.elite", "optimizer.lamarckian")
#: conservative leg evaluations per second on 2 cores (bench/optimizer.py: about 4,900 repair and
#: 74,000 nonrepair 9-leg individuals per second on random populations; the angle search repairs
#: more legs and about halves the repair rate), for the up-front cost estimate of a request
LEG_RATE = {"repair": 15_000.0, "nonrepair": 400_000.0}


def step_seconds(settings: OptimizerSettings, n_targets: int) -> float:
    """Rough wall time of one generation (one population of n_targets legs) on 2 cores."""
    return settings.population * n_targets / LEG_RATE.get(settings.method, LEG_RATE["repair"])


def estimate_seconds(settings: OptimizerSettings, n_targets: int) -> float:
    """Rough wall time of one run without a time limit: the initial population and every generation."""
    return (settings.generations + 1) * step_seconds(settings, n_targets)


@nb.njit(**JIT)
def _order_crossover(p1, p2, cuts, out1, out2):
    """OX1 for each pair: child keeps parent A's slice [a, b), the rest in parent B's order."""
    n_pairs, n = p1.shape
    for k in range(n_pairs):
        a, b = cuts[k, 0], cuts[k, 1]
        for child, pa, pb in ((out1[k], p1[k], p2[k]), (out2[k], p2[k], p1[k])):
            used = np.zeros(n, dtype=np.bool_)
            for i in range(a, b):
                child[i] = pa[i]
                used[pa[i]] = True
            pos = b % n
            for i in range(n):
                g = pb[(b + i) % n]
                if not used[g]:
                    child[pos] = g
                    used[g] = True
                    pos = (pos + 1) % n


def _tournament(rng, cost, count, size):
    picks = rng.integers(0, cost.shape[0], size=(count, size))
    return picks[np.arange(count), np.argmin(cost[picks], axis=1)]


def _sbx(rng, x1, x2):
    u = rng.random(x1.shape)
    beta = np.where(u <= 0.5, (2.0 * u) ** (1.0 / (ETA_C + 1.0)), (1.0 / (2.0 * (1.0 - u))) ** (1.0 / (ETA_C + 1.0)))
    swap = rng.random(x1.shape) < 0.5
    beta = np.where(swap, beta, 1.0)
    c1 = 0.5 * ((1.0 + beta) * x1 + (1.0 - beta) * x2)
    c2 = 0.5 * ((1.0 - beta) * x1 + (1.0 + beta) * x2)
    return np.clip(c1, 0.0, 1.0), np.clip(c2, 0.0, 1.0)


def _polynomial_mutation(rng, x, mask):
    r = rng.random(x.shape)
    delta = np.where(r < 0.5, (2.0 * r) ** (1.0 / (ETA_M + 1.0)) - 1.0,
                     1.0 - (2.0 * (1.0 - r)) ** (1.0 / (ETA_M + 1.0)))
    return np.clip(np.where(mask, x + delta, x), 0.0, 1.0)


def _mutate_perm(rng, perm, which):
    n = perm.shape[1]
    if n < 2:
        return
    for k in np.nonzero(which)[0]:
        i, j = sorted(rng.choice(n, size=2, replace=False))
        if rng.random() < 0.5:
            perm[k, i], perm[k, j] = perm[k, j], perm[k, i]
        else:
            perm[k, i:j + 1] = perm[k, i:j + 1][::-1].copy()


def _evaluate(problem: Problem, perm, genes, interrupt):
    """problem.evaluate, in chunks of CHUNK individuals when ``interrupt`` is given, asking it
    between chunks. Returns (Evaluation, rows evaluated): fewer rows than given only when
    interrupted. Individuals are evaluated independently, so chunks change no result."""
    p = perm.shape[0]
    if interrupt is None or p <= CHUNK:
        return problem.evaluate(perm, genes), p
    parts = []
    for a in range(0, p, CHUNK):
        if parts and interrupt():
            break
        parts.append(problem.evaluate(perm[a:a + CHUNK], genes[a:a + CHUNK]))
    cat = lambda name: np.concatenate([getattr(e, name) for e in parts])   # noqa: E731
    ev = type(parts[0])(cat("cost"), cat("fuel"), cat("dv"), cat("penalty"), cat("feasible"),
                        cat("repaired_genes"))
    return ev, ev.cost.shape[0]


def run(problem: Problem, settings: OptimizerSettings, seed: int, *, callback=None,
        time_limit_s: float | None = None, interrupt=None, initial=None) -> Result:
    """The optimiser of search/base.py. callback(Progress) -> False stops after that
    generation (cancel). interrupt() -> True stops within a generation (checked every CHUNK
    evaluations; the result is the best of the last whole generation). time_limit_s (or
    settings.time_limit_s) stops at the first generation end past the limit. Returns the best
    individual found (the elite is never lost). initial: (perms, genes) of individuals that
    replace the first ones of the random initial population (the memetic variant's seeds)."""
    rng = np.random.default_rng(seed)
    pop = settings.population
    gens = settings.generations
    n = problem.n
    elite = settings.elite or max(1, int(round(0.02 * pop)))
    elite = min(elite, pop - 1) if pop > 1 else 0
    limit = time_limit_s if time_limit_s is not None else settings.time_limit_s
    lamarck = settings.lamarckian and problem.repairs
    t0 = time.perf_counter()

    perm = np.argsort(rng.random((pop, n)), axis=1)
    genes = rng.random((pop, n, N_GENES))
    if initial is not None:              # seeded individuals replace the first random ones (same stream)
        k = min(pop, len(initial[0]))
        perm[:k] = np.asarray(initial[0])[:k]
        genes[:k] = np.asarray(initial[1])[:k]
    ev, done = _evaluate(problem, perm, genes, interrupt)
    if done < pop:                       # interrupted in the initial population: its evaluated part
        perm, genes = perm[:done], genes[:done]
        best = int(np.argmin(ev.cost))
        return Result(perm=perm[best].copy(), genes=genes[best].copy(), cost=float(ev.cost[best]),
                      dv_m_s=float(ev.dv[best] * 1000.0), feasible=bool(ev.feasible[best]), generations=0,
                      evaluations=done, wall_s=time.perf_counter() - t0, first_feasible_generation=None,
                      stopped="cancelled")
    if lamarck:
        genes = _write_back(genes, ev.repaired_genes)
    cost = ev.cost
    evaluations = pop
    history = []
    first_feasible = None
    stopped = "generations"
    g = 0
    for g in range(1, gens + 1):
        c_perm, c_genes = _offspring(rng, settings, perm, genes, cost)
        c_ev, done = _evaluate(problem, c_perm, c_genes, interrupt)
        if done < pop:                   # interrupted: the last whole generation stands
            evaluations += done
            stopped = "cancelled"
            g -= 1
            break
        if lamarck:
            c_genes = _write_back(c_genes, c_ev.repaired_genes)
        evaluations += pop
        perm, genes, cost, ev = _survivors(perm, genes, ev, c_perm, c_genes, c_ev, elite)
        best = int(np.argmin(cost))
        history.append(float(cost[best]))
        if first_feasible is None and ev.feasible[best]:
            first_feasible = g
        info = Progress(g, gens, float(cost[best]), float(ev.dv[best] * 1000.0), bool(ev.feasible[best]),
                        float(ev.feasible.mean()), evaluations, time.perf_counter() - t0)
        if callback is not None and callback(info) is False:
            stopped = "cancelled"
            break
        if limit is not None and info.elapsed_s >= limit:
            stopped = "time_limit"
            break
    best = int(np.argmin(cost))
    return Result(perm=perm[best].copy(), genes=genes[best].copy(), cost=float(cost[best]),
                  dv_m_s=float(ev.dv[best] * 1000.0), feasible=bool(ev.feasible[best]), generations=g,
                  evaluations=evaluations, wall_s=time.perf_counter() - t0, first_feasible_generation=first_feasible,
                  history=history, stopped=stopped)


def _offspring(rng, settings: OptimizerSettings, perm, genes, cost, parents=None):
    """One generation's children (perm, genes): tournament selection (or the given parents: the
    campaign GA, search/campaign_ga.py, draws them to pair its own genes alike), then with probability
    p_crossover per pair order crossover of the orders and SBX of the genes, then with probability
    p_mutation per child polynomial mutation of at least one gene and, for half of those, a swap
    in the order. The draws come from rng in a fixed order (seeded runs repeat)."""
    pop, n = perm.shape
    n_genes = n * N_GENES
    if parents is None:
        parents = _tournament(rng, cost, pop, settings.tournament)
    half = pop // 2
    a, b = parents[:half], parents[half:2 * half]
    c_perm = perm[parents].copy()
    c_genes = genes[parents].copy()
    cross = rng.random(half) < settings.p_crossover
    if cross.any():
        ia, ib = a[cross], b[cross]
        g1, g2 = _sbx(rng, genes[ia].reshape(-1, n_genes), genes[ib].reshape(-1, n_genes))
        rows = np.nonzero(cross)[0]
        c_genes[rows] = g1.reshape(-1, n, N_GENES)
        c_genes[half + rows] = g2.reshape(-1, n, N_GENES)
        cuts = np.sort(rng.integers(0, n + 1, size=(rows.size, 2)), axis=1)
        o1 = np.empty((rows.size, n), dtype=np.int64)
        o2 = np.empty((rows.size, n), dtype=np.int64)
        _order_crossover(perm[ia].astype(np.int64), perm[ib].astype(np.int64), cuts, o1, o2)
        c_perm[rows] = o1
        c_perm[half + rows] = o2
    mutate = rng.random(pop) < settings.p_mutation
    if mutate.any():
        flat = c_genes.reshape(pop, n_genes)
        mask = (rng.random((pop, n_genes)) < 1.0 / n_genes) & mutate[:, None]
        forced = mutate & ~mask.any(axis=1)
        mask[np.nonzero(forced)[0], rng.integers(0, n_genes, size=int(forced.sum()))] = True
        c_genes = _polynomial_mutation(rng, flat, mask).reshape(pop, n, N_GENES)
        _mutate_perm(rng, c_perm, mutate & (rng.random(pop) < 0.5))
    return c_perm, c_genes


def _survivors(perm, genes, ev, c_perm, c_genes, c_ev, elite: int):
    """The next population: the children, their worst `elite` replaced by the parents' best (with
    the parents' evaluation). Returns (perm, genes, cost, evaluation with cost, dv, feasible)."""
    pop = perm.shape[0]
    best_parents = np.argsort(ev.cost, kind="stable")[:elite]
    worst_children = np.argsort(c_ev.cost, kind="stable")[pop - elite:] if elite else np.array([], int)
    c_perm[worst_children] = perm[best_parents]
    c_genes[worst_children] = genes[best_parents]
    c_cost = c_ev.cost.copy()
    c_cost[worst_children] = ev.cost[best_parents]
    c_feas = c_ev.feasible.copy()
    c_dv = c_ev.dv.copy()
    c_feas[worst_children] = ev.feasible[best_parents]
    c_dv[worst_children] = ev.dv[best_parents]
    return c_perm, c_genes, c_cost, type(ev)(c_cost, None, c_dv, None, c_feas, None)


def _write_back(genes, repaired):
    keep = np.isnan(repaired)
    return np.where(keep, genes, repaired)
