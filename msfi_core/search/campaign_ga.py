"""The campaign GA: HEGA's chromosome with a servicer gene per target.

An individual of a campaign of S servicers and n targets is ``owner`` (n,) the servicer of each
target, ``perm`` (n,) one order of all the targets and ``genes`` (n, 5) per target as in
model/problem.py. It decodes to one mission per servicer: servicer s flies the targets it owns in
perm's order, each leg decoded (and, with the repair method, repaired) by s's own problem, whose
missions are then of variable length (Problem.evaluate's ``lengths``). A target keeps its genes
when it changes servicer, as it keeps them when the order changes.

Cost (lower is better): the campaign objective of search/assign.py (``rank_of``: total dv, the
largest per-servicer dv, or the mission duration) on the decoded missions' dv and last flyby
times, plus the missions' penalties (model/problem.py, kg-scaled: a broken leg costs far more than
any dv) and ``BUDGET_WEIGHT`` per km/s over a servicer's dv budget.

Per generation: HEGA's operators on perm and genes (search/hega.py: tournament, SBX, OX1,
polynomial mutation, swap or inversion), and on owner uniform crossover between the same parents
(each gene from one of them: a servicer allowed to fly the target stays allowed) and, for a mutated
child, one target moved to another servicer allowed to fly it; elitism; Lamarckian write-back of
repaired legs. Seeded with the campaign beam's last beam (each its owners, order and genes by
flybys.chromosome), so the GA starts from the beam's assignment and can only better it: the elite
keeps the best. Deterministic for a seed without a deadline.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from msfi_core.model.problem import N_GENES, Problem
from msfi_core.model.scenario import OptimizerSettings
from msfi_core.search import assign, flybys, hega

#: the campaign GA's population: at most this many (and at most optimizer.population); a smaller
#: population than the servicers' own GA, for more generations in the assignment's share of time
POPULATION = 120
#: generations without a deadline (at most optimizer.generations): a campaign without a time limit
#: still ends in about the beam's own time
UNTIMED_GENERATIONS = 100
#: cost per km/s over a servicer's dv budget (the objective is in km/s or hours)
BUDGET_WEIGHT = 1e3


@dataclass
class CampaignResult:
    owner: np.ndarray        # (n,) servicer index per target
    perm: np.ndarray         # (n,) order of all the targets
    genes: np.ndarray        # (n, 5)
    cost: float
    dv: np.ndarray           # (S,) km/s per servicer
    feasible: bool
    generations: int
    evaluations: int
    stopped: str             # generations | time_limit | cancelled
    seed_cost: float         # the best seed's cost (the beam's campaign as the GA decodes it)

    def sequences(self) -> list[list[int]]:
        """Per servicer the target indices it flies, in order."""
        return [[int(j) for j in self.perm if self.owner[j] == s] for s in range(self.dv.size)]


def split(owner: np.ndarray, perm: np.ndarray, s: int):
    """Servicer s's missions of a population: (perm (P, L) padded with 0, lengths (P,)), L the
    longest (at least 1). Each row's targets owned by s, in perm's order."""
    mine = owner[np.arange(perm.shape[0])[:, None], perm] == s        # (P, n) by position
    lengths = mine.sum(axis=1)
    order = np.argsort(~mine, axis=1, kind="stable")                   # s's positions first, in order
    width = max(1, int(lengths.max(initial=0)))
    out = np.take_along_axis(perm, order[:, :width], axis=1)
    out[np.arange(width)[None, :] >= lengths[:, None]] = 0
    return np.ascontiguousarray(out), lengths


def evaluate(problems: list[Problem], objective: str, budgets: np.ndarray, owner, perm, genes):
    """Cost of a population (module docstring): (cost (P,), dv (P, S) km/s, feasible (P,), the
    repaired genes (P, n, 5), NaN where no leg was repaired)."""
    p, n = perm.shape
    S = len(problems)
    dv = np.zeros((p, S))
    t_last = np.zeros((p, S))
    pen = np.zeros(p)
    feasible = np.ones(p, dtype=bool)
    lam = np.full((p, n, N_GENES), np.nan)
    for s, prob in enumerate(problems):
        sub, lengths = split(owner, perm, s)
        ev = prob.evaluate(sub, genes, lengths=lengths)
        dv[:, s] = ev.dv
        t_last[:, s] = ev.t_end
        pen += ev.penalty
        feasible &= ev.feasible
        lam = np.where(np.isnan(lam), ev.repaired_genes, lam)
    over = np.maximum(0.0, dv - budgets[None, :]).sum(axis=1)
    base = assign.rank_of(objective, dv, t_last, np.zeros(p, dtype=bool))
    cost = base + pen + BUDGET_WEIGHT * over
    return np.where(np.isfinite(cost), cost, np.inf), dv, feasible & (over == 0.0), lam


def seeds_from_beam(problems: list[Problem], nodes, allowed: np.ndarray, rng):
    """The beam's campaigns as individuals (owner, perm, genes): each servicer's legs as
    flybys.chromosome encodes them on its problem; targets a partial campaign has not visited go to
    a random allowed servicer, after the visited ones."""
    n = problems[0].n
    owners, perms, genes = [], [], []
    for nd in nodes:
        own = np.full(n, -1, dtype=np.int64)
        g = np.full((n, N_GENES), 0.5)
        order = []
        for s, s_legs in enumerate(nd.legs):
            if not s_legs:
                continue
            seq = [leg[0] for leg in s_legs]
            _, gs = flybys.chromosome(problems[s], seq, [leg[1] for leg in s_legs], [leg[2] for leg in s_legs],
                                      [leg[3] for leg in s_legs])
            own[seq] = s
            g[seq] = gs[seq]
            order += seq
        for j in range(n):
            if own[j] < 0:
                own[j] = rng.choice(np.nonzero(allowed[:, j])[0])
                order.append(j)
        owners.append(own)
        perms.append(np.array(order, dtype=np.int64))
        genes.append(g)
    return np.array(owners), np.array(perms), np.array(genes)


def _owner_offspring(rng, settings: OptimizerSettings, owner, parents, allowed, mutate):
    """The children's owner genes: with probability p_crossover per pair, uniform crossover of the
    pairs hega._offspring forms (parents: the tournament's picks, first half paired with second); a
    mutated child's one target moved to another servicer allowed to fly it."""
    pop, n = parents.size, owner.shape[1]
    half = pop // 2
    child = owner[parents].copy()
    take = (rng.random((half, n)) < 0.5) & (rng.random(half) < settings.p_crossover)[:, None]
    a, b = owner[parents[:half]], owner[parents[half:2 * half]]
    child[:half] = np.where(take, b, a)
    child[half:2 * half] = np.where(take, a, b)
    for k in np.nonzero(mutate)[0]:
        j = int(rng.integers(n))
        others = np.nonzero(allowed[:, j] & (np.arange(allowed.shape[0]) != child[k, j]))[0]
        if others.size:
            child[k, j] = int(rng.choice(others))
    return child


def run(problems: list[Problem], settings: OptimizerSettings, seed: int, objective: str = "total_dv",
        budgets_km_s=None, *, allowed=None, initial=None, deadline: float | None = None, interrupt=None,
        clock=time.perf_counter) -> CampaignResult:
    """The campaign GA on the servicers' problems (the same targets in the same order in each).
    initial: (owner, perm, genes) arrays of seeds (seeds_from_beam) that replace the first random
    individuals; allowed (S, n): whether servicer s may fly target j (None: all); stops after
    settings.generations (without a deadline: at most UNTIMED_GENERATIONS), at the first generation end
    past the deadline, or when interrupt() says."""
    rng = np.random.default_rng(seed)
    S, n = len(problems), problems[0].n
    allowed = np.ones((S, n), dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool)
    budgets = np.array([np.inf if b is None else b for b in (budgets_km_s or [None] * S)], dtype=float)
    pop = max(4, min(settings.population, POPULATION))
    pop -= pop % 2
    elite = min(pop - 1, settings.elite or max(1, int(round(0.02 * pop))))
    lamarck = settings.lamarckian and problems[0].repairs
    perm = np.argsort(rng.random((pop, n)), axis=1)
    genes = rng.random((pop, n, N_GENES))
    pick = rng.random((pop, n))
    owner = np.array([[np.nonzero(allowed[:, j])[0][int(pick[i, j] * allowed[:, j].sum())] for j in range(n)]
                      for i in range(pop)], dtype=np.int64)
    k0 = 0
    if initial is not None:
        k0 = min(pop, len(initial[0]))
        owner[:k0], perm[:k0], genes[:k0] = initial[0][:k0], initial[1][:k0], initial[2][:k0]
    cost, dv, feas, lam = evaluate(problems, objective, budgets, owner, perm, genes)
    seed_cost = float(cost[:k0].min()) if k0 else float("nan")
    if lamarck:
        genes = hega._write_back(genes, lam)
    evaluations, g, stopped = pop, 0, "generations"
    generations = settings.generations if deadline is not None else min(settings.generations, UNTIMED_GENERATIONS)
    for g in range(1, generations + 1):
        if interrupt is not None and interrupt():
            stopped, g = "cancelled", g - 1
            break
        if deadline is not None and clock() >= deadline:
            stopped, g = "time_limit", g - 1
            break
        parents = hega._tournament(rng, cost, pop, settings.tournament)
        c_perm, c_genes = hega._offspring(rng, settings, perm, genes, cost, parents)
        c_owner = _owner_offspring(rng, settings, owner, parents, allowed, rng.random(pop) < settings.p_mutation)
        c_cost, c_dv, c_feas, c_lam = evaluate(problems, objective, budgets, c_owner, c_perm, c_genes)
        if lamarck:
            c_genes = hega._write_back(c_genes, c_lam)
        evaluations += pop
        best_parents = np.argsort(cost, kind="stable")[:elite]
        worst = np.argsort(c_cost, kind="stable")[pop - elite:]
        for new, old in ((c_owner, owner), (c_perm, perm), (c_genes, genes), (c_cost, cost), (c_dv, dv),
                         (c_feas, feas)):
            new[worst] = old[best_parents]
        owner, perm, genes, cost, dv, feas = c_owner, c_perm, c_genes, c_cost, c_dv, c_feas
    b = int(np.argmin(cost))
    return CampaignResult(owner=owner[b].copy(), perm=perm[b].copy(), genes=genes[b].copy(), cost=float(cost[b]),
                          dv=dv[b].copy(), feasible=bool(feas[b]), generations=g, evaluations=evaluations,
                          stopped=stopped, seed_cost=seed_cost)
