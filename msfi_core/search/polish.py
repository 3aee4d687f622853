"""Memetic polish: a local search on the continuous variables of one mission, its order and flyby
candidates kept: per leg the flyby's flight-direction angle and speed (search/flybys.py), each
leg's impulses then being the cheapest TPC transfer to it (t1 swept, t2 before the flyby).

A compass (pattern) search over four variables per leg (flyby angle and speed, the coast from the
second impulse to the flyby, the first impulse's time): every iteration tries each variable one
step up and one step down,
all those trial missions evaluated together (one population through the compiled leg kernel),
and moves to the best trial that lowers the total dv with every constraint held (a mission that
breaks one may only move to one that breaks them less), doubling that variable's step; no
improving trial: the steps halve. It ends when the steps are below 1e-4 deg, 1 mm/s and 0.01 s,
after MAX_ITERATIONS, at the deadline, or on interrupt. The
result is re-encoded as a chromosome and kept only if the problem's own evaluation of it is
better than the mission it started from: the polish never makes a plan worse.
"""
from __future__ import annotations

import math
import time

import numpy as np

from msfi_core.model import layout
from msfi_core.model.problem import Problem
from msfi_core.search import flybys

STEP_GAMMA = math.radians(2.0)
STEP_SPEED = 0.05              # km/s
STEP_TIME = 300.0              # s, of the final coast and of t1
MIN_GAMMA = math.radians(1e-4)
MIN_SPEED = 1e-6
MIN_TIME = 0.01
MAX_ITERATIONS = 400
FINAL_SHARE = 0.5


def _score(dv, pen):
    return np.where(pen > 0, 1e6 + pen, dv)


def _bounds(problem: Problem, perm, cand):
    """Per leg the window of t1 and of the final coast (s): t1 in [t_s + IST, t_e - final - MSTI],
    final in [EST, min(t_e - t_s - IST - MSTI, FINAL_SHARE x the circular period at the flyby)]:
    a final coast shorter than an orbit is the one Lambert arc the chromosome's decoding finds again."""
    c = problem.scenario.constraints
    ist, est, msti = c.initial_slide_s, c.end_slide_s, c.min_impulse_spacing_s
    perm, cand = np.asarray(perm), np.asarray(cand)
    te = problem.cand_t[perm, cand]
    ts = np.concatenate([[0.0], te[:-1]])
    radius = np.linalg.norm(problem.cand_r[perm, cand], axis=1)
    period = 2.0 * math.pi * np.sqrt(radius ** 3 / problem.prm[layout.P_MU])
    final_max = np.minimum(te - ts - ist - msti, FINAL_SHARE * period)
    return ts, te, ist, est, msti, final_max


def polish_flybys(problem: Problem, perm, cand, gamma, speed, *, deadline=None, interrupt=None):
    """The compass search on (gamma, speed, final coast, t1) of each leg of a mission; returns
    (dv, pen, leg genes, evaluations) of the best mission found."""
    prm = flybys.search_params(problem)
    n = len(perm)
    P = np.asarray(perm)[None]
    C = np.asarray(cand)[None]
    ts, te, ist, est, msti, final_max = _bounds(problem, perm, cand)
    dv, pen, lg, t1, fin = flybys.fly_chains(problem, prm, P, C, np.asarray(gamma, float)[None],
                                             np.asarray(speed, float)[None], detail=True)
    x = np.stack([np.asarray(gamma, float), np.asarray(speed, float), fin[0], t1[0]])     # (4, n)
    if not np.all(np.isfinite(x)):
        return float(dv[0]), float(pen[0]), lg[0], 1, x
    best = float(_score(dv, pen)[0])
    best_dv, best_pen, best_lg = float(dv[0]), float(pen[0]), lg[0]
    steps = np.array([STEP_GAMMA, STEP_SPEED, STEP_TIME, STEP_TIME])
    least = np.array([MIN_GAMMA, MIN_SPEED, MIN_TIME, MIN_TIME])
    evaluations = 1
    trials = 8 * n
    rows = np.arange(trials)
    var, leg, sign = (rows // 2) % 4, rows // 8, np.where(rows % 2 == 0, 1.0, -1.0)
    for _ in range(MAX_ITERATIONS):
        if (deadline is not None and time.perf_counter() > deadline) or (interrupt is not None and interrupt()):
            break
        if np.all(steps < least):
            break
        X = np.repeat(x[None], trials, axis=0)                # (trials, 4, n)
        X[rows, var, leg] += sign * steps[var]
        X[:, 1] = np.maximum(X[:, 1], 1e-3)
        X[:, 2] = np.clip(X[:, 2], est, final_max)
        X[:, 3] = np.clip(X[:, 3], ts + ist, te - X[:, 2] - msti)
        tdv, tpen, tlg = flybys.fly_chains(problem, prm, np.repeat(P, trials, 0), np.repeat(C, trials, 0),
                                           X[:, 0], X[:, 1], X[:, 2], X[:, 3])
        evaluations += trials
        score = _score(tdv, tpen)
        i = int(np.argmin(score))
        if score[i] < best - 1e-12:
            best = float(score[i])
            x = X[i].copy()
            best_lg, best_dv, best_pen = tlg[i], float(tdv[i]), float(tpen[i])
            steps[var[i]] *= 2.0                               # a successful direction: a longer step
            continue
        steps *= 0.5
    return best_dv, best_pen, best_lg, evaluations, x


def polish(problem: Problem, perm, genes, *, deadline=None, interrupt=None):
    """Polish a chromosome: (perm, genes, evaluations), the input itself if the polish does not
    improve the problem's own evaluation of it."""
    perm = np.asarray(perm, dtype=np.int64)
    genes = np.asarray(genes, dtype=float)
    start = problem.evaluate(perm[None], genes[None])
    found = flybys.flybys_of(problem, perm, genes)
    if found is None:
        return perm, genes, 1
    cand, gamma, speed = found
    _, _, _, evaluations, x = polish_flybys(problem, perm, cand, gamma, speed, deadline=deadline,
                                            interrupt=interrupt)
    try:
        new_perm, new_genes = flybys.chromosome(problem, perm, cand, *x)
    except ValueError:
        return perm, genes, evaluations
    after = problem.evaluate(new_perm[None], new_genes[None])
    better = (bool(after.feasible[0]) and not bool(start.feasible[0])) or (
        bool(after.feasible[0]) == bool(start.feasible[0]) and float(after.cost[0]) < float(start.cost[0]))
    if better:
        return new_perm, new_genes, evaluations + 2
    return perm, genes, evaluations + 2
