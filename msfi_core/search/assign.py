"""The campaign beam: the targets shared among several servicers, one leg at a time.

The decomposition search of search/beam.py extended to assignment, after the GTOC 9 practice (a beam
over per-leg transfers with cheap estimates, the assignment across spacecraft decided inside it). A
partial campaign holds, per servicer, the flybys flown so far (target, candidate, flyby velocity)
and the servicer's state after its last one. One step adds one leg to one servicer: from every
partial campaign of the beam, every servicer, every target no servicer has visited, the flyby
candidates of that servicer's next leg (at most ``CANDIDATES`` of its window, spread over it) and
the feasible flyby velocities of each (at most ``SAMPLES``, IC repair's sets), with the cheapest
transfer (the TPC sweep, ``T1_SAMPLES`` first-impulse times). Each servicer has its own problem
(model/problem.py): its own plane, candidates and, in j2, its own turning frame.

Children are ranked by the campaign objective (``campaign.objective``): the total dv, the largest
per-servicer dv, or the mission duration (the last flyby of any servicer, dv breaking ties);
children whose leg breaks a constraint or a servicer's dv budget, or that leave a target no
servicer can still reach before its last feasible flyby, come after those that hold. Of children
that reach the same targets with every servicer at the same flyby (target and candidate) only the
best is kept; half the beam keeps the best of each distinct set of visited targets (beam._select). The
estimate is cheap on purpose: the plan of each servicer is then made by the single-servicer
pipeline on its targets (campaign.py), which searches its order and flybys again in full.

Deterministic without a deadline. With one, the width after each leg is cut as beam.width_for
cuts it (the remaining legs at this leg's measured cost per pair).
"""
from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from msfi_core.model.problem import Problem
from msfi_core.search import beam, flybys

CANDIDATES = 3        # flyby candidates tried per (servicer, target) and leg, spread over the leg's window
SAMPLES = 3           # flyby velocities tried per candidate (of IC repair's samples, spread over them)
T1_SAMPLES = 12       # first-impulse times of the estimate's TPC sweeps
INFEASIBLE = 1e6     # added to the rank of a broken child (km/s, or hours for the duration objective)
OBJECTIVES = ("total_dv", "duration", "max_dv")


@dataclass
class Campaign:
    """A partial campaign: the targets visited (bit mask over the campaign's targets), per servicer
    its legs [(target, candidate, gamma, speed)], dv so far [km/s] and state after its last flyby
    (r, v in that servicer's search frame, t [s] since the epoch); the summed penalty."""
    mask: int
    legs: list            # per servicer: list of (j, c, gamma, speed)
    dv: np.ndarray        # (S,) km/s
    pen: float
    r: np.ndarray         # (S, 3)
    v: np.ndarray         # (S, 3)
    t: np.ndarray         # (S,)

    def sequences(self) -> list[list[int]]:
        """Per servicer the target indices it visits, in order."""
        return [[leg[0] for leg in s_legs] for s_legs in self.legs]


def rank_of(objective: str, dv: np.ndarray, t_last: np.ndarray, broken: np.ndarray) -> np.ndarray:
    """The rank of campaigns (lower is better): dv (P, S) km/s and last-flyby times (P, S) s per
    servicer; broken ones after every one that holds."""
    if objective == "total_dv":
        base = dv.sum(axis=1)
    elif objective == "max_dv":
        base = dv.max(axis=1) + 1e-3 * dv.sum(axis=1)
    elif objective == "duration":
        base = t_last.max(axis=1) / 3600.0 + dv.sum(axis=1)      # hours; 1 m/s of dv breaks ties as 3.6 s
    else:
        raise ValueError(f"campaign objective {objective!r}: expected one of {', '.join(OBJECTIVES)}")
    return np.where(np.isfinite(base), base + np.where(broken, INFEASIBLE, 0.0), np.inf)


def _spread(a: np.ndarray, k: int) -> np.ndarray:
    """At most k entries of a, spread evenly over it (its ends included)."""
    if a.size <= k:
        return a
    return a[np.unique(np.round(np.linspace(0, a.size - 1, k)).astype(np.int64))]


class _Fleet:
    """Each servicer's problem with its search parameters, flyby samples and per-target deadlines."""

    def __init__(self, problems: list[Problem], allowed=None):
        self.problems = problems
        n = problems[0].n
        self.allowed = np.ones((len(problems), n), dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool)
        self.prm = [flybys.search_params(p, T1_SAMPLES) for p in problems]
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:      # the kernel releases the GIL
            self.samples = list(pool.map(flybys.flyby_samples, problems, self.prm))
        self.deadlines = np.array([beam._deadlines(p, s) for p, s in zip(problems, self.samples)])   # (S, n)
        # a target none of whose candidates has a feasible flyby velocity is not that servicer's
        self.allowed &= np.array([smp.count.sum(axis=1) > 0 for smp in self.samples])
        self.deadlines[~self.allowed] = -np.inf
        self.t_min = np.array([p.t_min for p in problems])

    def rows(self, nodes: list[Campaign]):
        """The candidate children: arrays (node, servicer, target, candidate, sample)."""
        n = self.problems[0].n
        out = [], [], [], [], []
        for b, nd in enumerate(nodes):
            for s, prob in enumerate(self.problems):
                cnt = self.samples[s].count
                for j in range(n):
                    if nd.mask >> j & 1 or not self.allowed[s, j]:
                        continue
                    ch = prob.choices(j, nd.t[s])
                    ch = _spread(ch[cnt[j, ch] > 0], CANDIDATES)
                    for c in ch:
                        smp = _spread(np.arange(cnt[j, c]), SAMPLES)
                        for col, val in zip(out, (b, s, j, int(c))):
                            col.extend([val] * smp.size)
                        out[4].extend(smp.tolist())
        if not out[0]:
            return None
        return tuple(np.asarray(col, dtype=np.int64) for col in out)

    def viable(self, masks: np.ndarray, t_last: np.ndarray) -> np.ndarray:
        """Whether every target not yet visited still has a servicer that can fly by it before its
        deadline (its next leg's shortest duration from where it is now; a necessary condition)."""
        n = self.deadlines.shape[1]
        visited = (masks[:, None] >> np.arange(n)[None, :]) & 1                 # (P, n)
        reach = (t_last[:, :, None] + self.t_min[None, :, None]) <= self.deadlines[None, :, :]   # (P, S, n)
        return np.all((visited == 1) | reach.any(axis=1), axis=1)


def _fly(fleet: _Fleet, nodes, rows):
    """Each row's leg flown by its servicer: (dv km/s, penalty, flyby velocity (P, 3))."""
    par, sv, tj, cj, sj = rows
    dv = np.full(par.size, np.inf)
    pen = np.zeros(par.size)
    vfly = np.zeros((par.size, 3))
    rs = np.stack([nd.r for nd in nodes])
    vs = np.stack([nd.v for nd in nodes])
    ts = np.stack([nd.t for nd in nodes])
    for s, prob in enumerate(fleet.problems):
        sel = np.nonzero(sv == s)[0]
        if sel.size == 0:
            continue
        smp = fleet.samples[s]
        g = smp.gamma[tj[sel], cj[sel], sj[sel]]
        v = smp.speed[tj[sel], cj[sel], sj[sel]]
        start = (rs[par[sel], s], vs[par[sel], s], ts[par[sel], s])
        leg = flybys.fly_legs(prob, fleet.prm[s], start, tj[sel], cj[sel], g, v)
        dv[sel], pen[sel], vfly[sel] = leg.dv, leg.pen, leg.vfly
    return dv, pen, vfly


def _state_codes(nodes, fleet: _Fleet, rows) -> np.ndarray:
    """Per child one integer naming where every servicer is (its last target and candidate, or its
    start): children with the same code and visited set are the same state, of which only the best
    is kept."""
    par, sv, tj, cj, _ = rows
    m = max(p.cand_t.shape[1] for p in fleet.problems)
    last = np.array([[s_legs[-1][0] * m + s_legs[-1][1] + 1 if s_legs else 0 for s_legs in nd.legs] for nd in nodes],
                    dtype=np.int64)[par]
    last[np.arange(par.size), sv] = tj * m + cj + 1
    return np.unique(last, axis=0, return_inverse=True)[1].reshape(-1).astype(np.int64)


def search(problems: list[Problem], width: int, objective: str = "total_dv", budgets_km_s=None, *,
           allowed=None, deadline: float | None = None, interrupt=None, clock=time.perf_counter, columns=None,
           search_s: float | None = None):
    """The campaign beam over the servicers' problems (the same targets, in the same order, in each).
    budgets_km_s: per servicer its dv budget (None or inf: none); allowed: (S, n) whether servicer s
    may fly by target j (None: all). Returns (the last beam, best first: complete campaigns when the
    search ran to the end; legs evaluated; stopped; the (S, n) allowed matrix, a target none of whose
    candidates has a feasible flyby velocity for a servicer ruled out for it). columns (a
    search/partition.py Columns, optional) receives every chain a kept child's servicer flew, when
    the child's legs all hold (the exact assignment step's columns). search_s: the seconds its legs
    may take after its setup (the servicers' flyby samples, which no width cut can shorten), the
    earlier of it and ``deadline`` is the end (None: ``deadline`` alone)."""
    if objective not in OBJECTIVES:
        raise ValueError(f"campaign objective {objective!r}: expected one of {', '.join(OBJECTIVES)}")
    fleet = _Fleet(problems, allowed)
    if search_s is not None:
        deadline = clock() + search_s if deadline is None else min(deadline, clock() + search_s)
    S, n = len(problems), problems[0].n
    budgets = np.array([np.inf if b is None else b for b in (budgets_km_s or [None] * S)], dtype=float)
    nodes = [Campaign(0, [[] for _ in range(S)], np.zeros(S), 0.0, np.stack([p.r0 for p in problems]),
                      np.stack([p.v0 for p in problems]), np.zeros(S))]
    evaluations, stopped = 0, "generations"
    if not fleet.allowed.any(axis=0).all():
        return nodes, 0, "impossible", fleet.allowed
    for level in range(n):
        if interrupt is not None and interrupt():
            stopped = "cancelled"
            break
        t_level = clock()
        rows = fleet.rows(nodes)
        if rows is None:
            break
        par, sv, tj, cj, sj = rows
        dv, pen, vfly = _fly(fleet, nodes, rows)
        evaluations += par.size
        child_dv = np.stack([nd.dv for nd in nodes])[par]
        child_dv[np.arange(par.size), sv] += dv
        child_t = np.stack([nd.t for nd in nodes])[par]
        t_fly = np.array([fleet.problems[s].cand_t[j, c] for s, j, c in zip(sv, tj, cj)])
        child_t[np.arange(par.size), sv] = t_fly
        masks = np.array([nd.mask for nd in nodes], dtype=np.int64)[par] | (np.int64(1) << tj)
        parent_pen = np.array([nd.pen for nd in nodes])[par]
        over = np.any(child_dv > budgets[None, :], axis=1)
        broken = (pen > 0) | (parent_pen > 0) | over | ~fleet.viable(masks, child_t)
        rank = rank_of(objective, child_dv, child_t, broken)
        rank[~np.isfinite(dv)] = np.inf
        now = clock()
        pair_s = (now - t_level) / (len(nodes) * (n - level))      # per parent and target, every servicer
        w = beam.width_for(width, None if deadline is None or level == 0 else deadline - now, pair_s, n - level - 1)
        keep = beam._select(rank, masks, _state_codes(nodes, fleet, rows), np.zeros_like(cj), w)
        if keep.size == 0:
            break
        new = []
        for i in keep:
            nd, s = nodes[par[i]], int(sv[i])
            legs = [list(x) for x in nd.legs]
            gamma = float(fleet.samples[s].gamma[tj[i], cj[i], sj[i]])
            speed = float(fleet.samples[s].speed[tj[i], cj[i], sj[i]])
            legs[s].append((int(tj[i]), int(cj[i]), gamma, speed))
            r, v = nd.r.copy(), nd.v.copy()
            r[s] = fleet.problems[s].cand_r[tj[i], cj[i]]
            v[s] = vfly[i]
            new.append(Campaign(int(masks[i]), legs, child_dv[i].copy(), float(nd.pen + pen[i]), r, v,
                                child_t[i].copy()))
            if columns is not None and nd.pen + pen[i] == 0.0:
                columns.add(s, [leg[0] for leg in legs[s]], float(child_dv[i, s]), float(child_t[i, s]))
        nodes = new
    complete = [nd for nd in nodes if nd.mask == (1 << n) - 1]
    return (complete or nodes), evaluations, stopped, fleet.allowed
