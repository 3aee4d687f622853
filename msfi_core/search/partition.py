"""The campaign's exact assignment step: the best choice of one flown chain per servicer
among the chains the campaign beam flew, by integer programming (scipy.optimize.milp, HiGHS).

A servicer's chain in a campaign (its targets in order, its dv, its last flyby's time) does not
depend on the other servicers' chains: its legs start from its own state. So the chains of
different partial campaigns combine: a chain of servicer 1 from one campaign with a chain of
servicer 2 from another is a campaign when their targets are disjoint and together every target.
The beam keeps whole campaigns and ranks them as wholes; this step, after GTOC 9's practice (chains
built by a tree search, then an exact selection among them), picks the combination of kept chains
that is best on the campaign objective.

Columns: every chain of a servicer in every campaign the beam kept at any leg whose legs all hold
(penalty 0) and that is within the servicer's dv budget, one per (servicer, set of targets): the
cheapest (for the duration objective, the cheapest too: dv ranks before time among equal sets). An
empty chain per servicer is always a column. The program (x binary per column): every target in
exactly one chosen column, at most one column per servicer; minimise, as search/assign.py ranks
(``rank_of``): total dv, or the largest servicer's dv plus 1e-3 of the total, or the last flyby of
any servicer in hours plus the total dv (km/s), the largest through one continuous variable
bounded below by each servicer's chosen column.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp

#: HiGHS's time limit per program (s); a program of a few thousand columns solves in well under it
TIME_LIMIT_S = 10.0


class Columns:
    """The chains flown: per (servicer, frozenset of target indices) the best (dv km/s, t_last s,
    order)."""

    def __init__(self):
        self.best: dict[tuple[int, frozenset], tuple[float, float, tuple[int, ...]]] = {}

    def add(self, s: int, order, dv: float, t_last: float) -> None:
        key = (s, frozenset(order))
        old = self.best.get(key)
        if old is None or (dv, t_last) < old[:2]:
            self.best[key] = (float(dv), float(t_last), tuple(int(j) for j in order))

    def __len__(self) -> int:
        return len(self.best)


def select(columns: Columns, n: int, servicers: int, objective: str = "total_dv", budgets_km_s=None):
    """The best combination of columns (module docstring): (per servicer its chain of target indices,
    per servicer its dv km/s, the objective's value, per servicer its last flyby s) or None when no
    combination covers every target (or HiGHS found none in TIME_LIMIT_S)."""
    budgets = np.array([np.inf if b is None else b for b in (budgets_km_s or [None] * servicers)], dtype=float)
    cols = [(s, order, dv, t) for (s, _), (dv, t, order) in columns.best.items() if dv <= budgets[s]]
    cols += [(s, (), 0.0, 0.0) for s in range(servicers)]             # idle
    m = len(cols)
    dv = np.array([c[2] for c in cols])
    t_h = np.array([c[3] for c in cols]) / 3600.0
    owner = np.array([c[0] for c in cols])
    cover = np.zeros((n, m))
    for k, c in enumerate(cols):
        cover[list(c[1]), k] = 1.0
    per = (owner[None, :] == np.arange(servicers)[:, None]).astype(float)      # (S, m)
    rows = [LinearConstraint(cover, 1.0, 1.0), LinearConstraint(per, 0.0, 1.0)]
    if objective == "total_dv":
        c_obj, lo, hi, integ = dv, np.zeros(m), np.ones(m), np.ones(m)
    else:                      # one more variable z (last column), z >= each servicer's chosen value
        value, weight = (dv, 1e-3) if objective == "max_dv" else (t_h, 1.0)
        c_obj = np.append(weight * dv, 1.0)
        rows = [LinearConstraint(np.hstack([r.A, np.zeros((r.A.shape[0], 1))]), r.lb, r.ub) for r in rows]
        rows.append(LinearConstraint(np.hstack([per * value[None, :], -np.ones((servicers, 1))]), -np.inf, 0.0))
        lo, hi, integ = np.zeros(m + 1), np.append(np.ones(m), np.inf), np.append(np.ones(m), 0.0)
    res = milp(c_obj, constraints=rows, integrality=integ, bounds=Bounds(lo, hi),
               options={"time_limit": TIME_LIMIT_S, "disp": False})
    if res.x is None:
        return None
    chosen = np.nonzero(res.x[:m] > 0.5)[0]
    chains, dvs, ends = [[] for _ in range(servicers)], np.zeros(servicers), np.zeros(servicers)
    for k in chosen:
        s, order, d, t = cols[k]
        chains[s], dvs[s], ends[s] = list(order), d, t
    return chains, dvs, float(res.fun), ends
