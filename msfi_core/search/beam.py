"""Decomposition search: a beam search over visiting orders, extended one leg at a time (after
the GTOC practice of beam search with local optimisation), then the polish of search/polish.py.

A partial mission is a sequence of flybys (search/flybys.py). From every partial mission of the
beam, every unvisited target, every flyby candidate the leg may decode to, and every sampled
feasible flyby velocity of that candidate (IC repair's sets: angles across the gamma interval,
speeds nearest the circular speed and at the ends of each set) is tried as the next leg, with the
cheapest transfer to it (the TPC sweep). Children are ranked by total dv (legs that break a
constraint, and partial missions that can no longer reach every remaining target before the last
time it has a feasible flyby, after those that hold); of children that reach the same targets with the same
last flyby only the cheapest is kept; the best ``beam_width`` survive. One step is one leg.

Deterministic without a time limit (the seed is unused: nothing is drawn). Honours the time limit:
after each leg but the first the partial missions kept are cut to as many as let their remaining
legs end by the deadline at that leg's measured cost per (partial mission, unvisited target) pair
(``width_for``; at least 1, at most ``beam_width``), so that a short limit narrows the whole rest
of the search instead of turning it greedy for its last legs (a greedy end left a 30-target mission
with no feasible flyby for its last target). With a limit the search depends on the machine's
speed. Cancel (callback False after a step) and interrupt (between chunks of legs: the best partial
mission is completed with unevaluated legs and the result says cancelled).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from msfi_core.model.problem import Problem
from msfi_core.model.scenario import OptimizerSettings
from msfi_core.search import flybys, polish
from msfi_core.search.base import Progress, Result

CHUNK = 8192          # legs evaluated between two looks at interrupt
BEAM_T1_SAMPLES = 30  # first-impulse times of the beam's TPC sweeps (the polish then moves t1 freely)
POLISHED = 12         # missions of the last beam polished (fewer when the time limit comes first)
INFEASIBLE = 1e3      # km/s added to the rank of a child whose leg breaks a constraint
SEARCH_SHARE = 0.6    # of the time limit: the beam search ends by then (memetic's too), the polish by POLISH_END
POLISH_END = 0.95
#: the setting rows this optimiser reads beyond the shared ones (search/base.py)
SETTINGS_ROWS = ("optimizer.beam_width",)
#: legs per second of the decomposition search's TPC sweeps on 2 cores (bench/quality.py: about
#: 40,000 on example 2), and the flyby samples it tries per candidate
LEG_RATE = 30_000.0
ROWS_PER_CANDIDATE = 27 * 9


def estimate_seconds(settings: OptimizerSettings, n_targets: int) -> float:
    """Rough wall time of one run without a time limit: about width x n^2 / 2 (partial mission,
    target) pairs, ROWS_PER_CANDIDATE flyby samples each (the polish is small beside it)."""
    return settings.beam_width * n_targets * n_targets / 2.0 * ROWS_PER_CANDIDATE / LEG_RATE


def step_seconds(settings: OptimizerSettings, n_targets: int) -> float:
    """Rough wall time of one step (a leg of every partial mission of the beam)."""
    return settings.beam_width * n_targets * ROWS_PER_CANDIDATE / LEG_RATE


@dataclass
class Node:
    """A partial mission of the beam: the targets visited (bit mask and order), each leg's flyby
    candidate and sampled flyby velocity (gamma, speed genes), the dv and penalty so far [km/s], and
    the servicer's state at the last flyby (r, v in the search's frame, t since the start [s])."""
    mask: int
    seq: list
    cand: list
    gamma: list
    speed: list
    dv: float
    pen: float
    r: np.ndarray
    v: np.ndarray
    t: float


def _expand(problem, samples, nodes, t_start):
    """The candidate children of every node: arrays (node, target, candidate, sample)."""
    par, tj, cj, sj = [], [], [], []
    for b, node in enumerate(nodes):
        for j in range(problem.n):
            if node.mask >> j & 1:
                continue
            ch = problem.choices(j, t_start[b])
            if ch.size == 0:
                continue
            counts = samples.count[j, ch]
            reps = np.repeat(ch, counts)
            if reps.size == 0:
                continue
            offs = np.concatenate([np.arange(k) for k in counts])
            par.append(np.full(reps.size, b))
            tj.append(np.full(reps.size, j))
            cj.append(reps)
            sj.append(offs)
    if not par:
        return None
    return np.concatenate(par), np.concatenate(tj), np.concatenate(cj), np.concatenate(sj)


def _unique(order, *keys):
    """The first of each run of equal keys along order (order sorted by the keys, then rank)."""
    first = np.ones(order.size, dtype=bool)
    key = np.stack([k[order] for k in keys], axis=1)
    first[1:] = np.any(key[1:] != key[:-1], axis=1)
    return order[first]


def _deadlines(problem: Problem, samples) -> np.ndarray:
    """Per target the time of its last candidate with a feasible flyby velocity (inf if none has one:
    then no deadline is known)."""
    out = np.full(problem.n, np.inf)
    for j in range(problem.n):
        has = np.nonzero(samples.count[j, :problem.cand_count[j]] > 0)[0]
        if has.size:
            out[j] = problem.cand_t[j, has[-1]]
    return out


def _viable(problem: Problem, deadlines, masks, t):
    """Whether the targets not yet visited (bits not set in masks) can still each be flown by before
    their deadline, legs of the shortest duration taken in deadline order (a necessary condition)."""
    n = problem.n
    visited = (masks[:, None] >> np.arange(n)[None, :]) & 1
    d = np.sort(np.where(visited == 1, np.inf, deadlines[None, :]), axis=1)
    need = t[:, None] + problem.t_min * np.arange(1, n + 1)[None, :]
    return np.all(d >= need, axis=1)


def _select(rank, masks, tj, cj, width):
    """The children that survive: half the beam the best child of each distinct set of visited
    targets (so that orders which leave different targets for later live on), the rest the best
    by rank among children that differ in visited set, last target or last flyby."""
    finite = np.nonzero(np.isfinite(rank))[0]
    if finite.size == 0:
        return finite
    by_leg = _unique(finite[np.lexsort((rank[finite], cj[finite], tj[finite], masks[finite]))], masks, tj, cj)
    by_set = _unique(by_leg[np.lexsort((rank[by_leg], masks[by_leg]))], masks)
    diverse = by_set[np.argsort(rank[by_set], kind="stable")][: max(1, width // 2)]
    rest = np.setdiff1d(by_leg, diverse)
    rest = rest[np.argsort(rank[rest], kind="stable")][: width - diverse.size]
    keep = np.concatenate([diverse, rest])
    return keep[np.argsort(rank[keep], kind="stable")]


def width_for(width: int, left_s: float | None, pair_s: float | None, unvisited: int) -> int:
    """The partial missions to keep after a leg: the most (at most ``width``, at least 1) whose
    remaining legs (``unvisited`` targets each: unvisited + (unvisited - 1) + ... + 1 pairs per
    partial mission) take no longer than ``left_s`` at ``pair_s`` seconds per pair. No deadline,
    no measurement or nothing left to fly: ``width``."""
    if left_s is None or pair_s is None or unvisited <= 0:
        return width
    pairs = unvisited * (unvisited + 1) / 2.0
    if left_s <= 0.0 or pair_s <= 0.0:
        return 1 if left_s <= 0.0 else width
    return int(max(1, min(width, left_s / (pair_s * pairs))))


def search(problem: Problem, width: int, *, deadline: float | None = None, interrupt=None, callback=None,
           t0: float | None = None, clock=time.perf_counter):
    """The beam search. Returns (the last beam's partial missions as :class:`Node`, best first:
    complete ones when the search ran to the end; evaluations; stopped). ``clock`` is the time that
    ``deadline`` and ``t0`` are on."""
    t0 = clock() if t0 is None else t0
    prm = flybys.search_params(problem, BEAM_T1_SAMPLES)
    samples = flybys.flyby_samples(problem, prm)
    deadlines = _deadlines(problem, samples)
    n = problem.n
    nodes = [Node(mask=0, seq=[], cand=[], gamma=[], speed=[], dv=0.0, pen=0.0, r=problem.r0.copy(),
                  v=problem.v0.copy(), t=0.0)]
    stopped = "generations"
    evaluations = 0
    for level in range(n):
        t_level = clock()
        t_start = np.array([nd.t for nd in nodes])
        rows = _expand(problem, samples, nodes, t_start)
        if rows is None:
            break
        par, tj, cj, sj = rows
        g = samples.gamma[tj, cj, sj]
        v = samples.speed[tj, cj, sj]
        dv = np.empty(par.size)
        pen = np.empty(par.size)
        vfly = np.empty((par.size, 3))
        lgenes = np.empty((par.size, 4))
        rs = np.array([nd.r for nd in nodes])
        vs = np.array([nd.v for nd in nodes])
        done = 0
        for a in range(0, par.size, CHUNK):
            if interrupt is not None and interrupt():
                stopped = "cancelled"
                break
            s = slice(a, a + CHUNK)
            start = (rs[par[s]], vs[par[s]], t_start[par[s]])
            leg = flybys.fly_legs(problem, prm, start, tj[s], cj[s], g[s], v[s])
            dv[s], pen[s], vfly[s], lgenes[s] = leg.dv, leg.pen, leg.vfly, leg.genes
            done = min(par.size, a + CHUNK)
        evaluations += done
        if stopped == "cancelled":
            break
        parent_dv = np.array([nd.dv for nd in nodes])[par]
        parent_pen = np.array([nd.pen for nd in nodes])[par]
        masks = np.array([nd.mask for nd in nodes], dtype=np.int64)[par] | (np.int64(1) << tj)
        late = ~_viable(problem, deadlines, masks, problem.cand_t[tj, cj])
        broken = (pen > 0) | (parent_pen > 0) | late
        rank = np.where(np.isfinite(dv), parent_dv + dv + np.where(broken, INFEASIBLE, 0.0), np.inf)
        # the survivors' remaining legs at this leg's cost per (partial mission, unvisited target);
        # the first leg keeps the full width: its time can hold the kernels' first-call compilation
        # (a node's first request after an update), which would cut the beam to one first leg
        now = clock()
        pair_s = (now - t_level) / (len(nodes) * (n - level))
        w = width_for(width, None if deadline is None or level == 0 else deadline - now, pair_s, n - level - 1)
        keep = _select(rank, masks, tj, cj, w)
        if keep.size == 0:
            break
        new = []
        for i in keep:
            nd = nodes[par[i]]
            new.append(Node(mask=int(masks[i]), seq=nd.seq + [int(tj[i])], cand=nd.cand + [int(cj[i])],
                            gamma=nd.gamma + [float(g[i])], speed=nd.speed + [float(v[i])],
                            dv=float(nd.dv + dv[i]), pen=float(nd.pen + pen[i]),
                            r=problem.cand_r[tj[i], cj[i]].copy(), v=vfly[i].copy(),
                            t=float(problem.cand_t[tj[i], cj[i]])))
        nodes = new
        if callback is not None:
            best = nodes[0]
            info = Progress(level + 1, n, best.dv * 1000.0, best.dv * 1000.0, best.pen == 0.0,
                            float(np.mean([nd.pen == 0.0 for nd in nodes])), evaluations, clock() - t0)
            if callback(info) is False:
                stopped = "cancelled"
                break
    return nodes, evaluations, stopped


def chromosome(problem: Problem, node: Node) -> tuple[np.ndarray, np.ndarray]:
    """A chromosome (perm, genes) for a (possibly partial) mission: its legs as flown, the rest
    unevaluated."""
    if not node.seq:
        return np.arange(problem.n, dtype=np.int64), np.full((problem.n, 5), 0.5)
    return flybys.chromosome(problem, node.seq, node.cand, node.gamma, node.speed)


def complete_missions(problem: Problem, nodes: list[Node]) -> list[Node]:
    """The nodes that visit every target, in the beam's order (best first)."""
    return [nd for nd in nodes if len(nd.seq) == problem.n]


def polish_best(problem: Problem, candidates, *, deadline=None, interrupt=None, callback=None, step0=0,
                evaluations=0, t0=None, keep=1):
    """Polish chromosomes [(perm, genes)] in turn (until the deadline) and return the best `keep`
    of all, polished or not, as [(cost, feasible, perm, genes)] sorted, and the evaluations."""
    t0 = time.perf_counter() if t0 is None else t0
    done = []
    for k, (perm, genes) in enumerate(candidates):
        if k and ((deadline is not None and time.perf_counter() > deadline) or (interrupt is not None and interrupt())):
            break
        p2, g2, evals = polish.polish(problem, perm, genes, deadline=deadline, interrupt=interrupt)
        evaluations += evals
        ev = problem.evaluate(p2[None], g2[None])
        done.append((float(ev.cost[0]), bool(ev.feasible[0]), float(ev.dv[0]), p2, g2))
        if callback is not None:
            best = min(done, key=lambda d: (not d[1], d[0]))
            info = Progress(step0 + k + 1, step0 + len(candidates), best[0], best[2] * 1000.0, best[1],
                            float(np.mean([d[1] for d in done])), evaluations, time.perf_counter() - t0)
            if callback(info) is False:
                break
    done.sort(key=lambda d: (not d[1], d[0]))
    return done[:keep], evaluations


def run(problem: Problem, settings: OptimizerSettings, seed: int, *, callback=None,
        time_limit_s: float | None = None, interrupt=None) -> Result:
    """The optimiser of search/base.py: the beam search (steps 1..n), then the polish of the
    best missions of the last beam (one step each, POLISHED of them, fewer at the time limit)."""
    t0 = time.perf_counter()
    limit = time_limit_s if time_limit_s is not None else settings.time_limit_s
    deadline = None if limit is None else t0 + limit
    nodes, evaluations, stopped = search(problem, settings.beam_width, deadline=None if limit is None else
                                         t0 + SEARCH_SHARE * limit, interrupt=interrupt, callback=callback, t0=t0)
    complete = complete_missions(problem, nodes)
    if stopped == "cancelled" or not complete:
        perm, genes = chromosome(problem, nodes[0])
        best = [(None, None, None, perm, genes)]
    else:
        chromosomes = [chromosome(problem, nd) for nd in complete[:POLISHED]]
        best, evaluations = polish_best(problem, chromosomes, deadline=None if deadline is None else
                                        t0 + POLISH_END * limit, interrupt=interrupt, callback=callback,
                                        step0=problem.n, evaluations=evaluations, t0=t0)
    _, _, _, perm, genes = best[0]
    ev = problem.evaluate(perm[None], genes[None])
    feasible = bool(ev.feasible[0])
    return Result(perm=perm, genes=genes, cost=float(ev.cost[0]), dv_m_s=float(ev.dv[0] * 1000.0), feasible=feasible,
                  generations=problem.n, evaluations=evaluations, wall_s=time.perf_counter() - t0,
                  first_feasible_generation=problem.n if feasible else None, history=[float(ev.cost[0])],
                  stopped=stopped)
