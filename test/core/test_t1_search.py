"""The TPC repair's t1 search (model/legs.py tpc_sweep): the even sweep, its parabolic refinement,
and the Lambert branch choice under the transfer's bounds, checked against brute-force sampling of
t1 and against every Lambert branch solved directly."""
import math

import numpy as np
import pytest

from msfi_core.model import layout
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import builtin_scenario
from msfi_core.search import flybys


@pytest.fixture(scope="module")
def first_legs():
    """Every first leg of example 2 to a feasible flyby sample (3 angles x 3 speeds per candidate)."""
    pb = Problem(builtin_scenario("paper_example2").with_overrides(repair={"angle_search": True}))
    s = flybys.flyby_samples(pb, pb.prm)
    rows = [(j, c, s.gamma[j, c, q], s.speed[j, c, q]) for j in range(pb.n) for c in pb.choices(j, 0.0)
            for q in range(s.count[j, c])]
    rows = np.array(rows)
    return pb, rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64), rows[:, 2], rows[:, 3]


def _fly(first_legs, samples, refine, t1=None):
    pb, j, c, g, v = first_legs
    p = len(j)
    prm = pb.prm.copy()
    prm[layout.P_NT1], prm[layout.P_T1REFINE] = samples, refine
    legs = flybys.fly_legs(pb, prm, (np.broadcast_to(pb.r0, (p, 3)).copy(), np.broadcast_to(pb.v0, (p, 3)).copy(),
                           np.zeros(p)), j, c, g, v, None, t1)
    cost = pb.fuel(legs.dv) + legs.pen
    return cost, legs


def _dense(first_legs, k=1201):
    """The least cost over k evenly spaced fixed t1 of each leg's window, and its penalty."""
    pb, j, c, _, _ = first_legs
    prm = pb.prm
    a = 2.0 / np.linalg.norm(pb.r0) - pb.v0 @ pb.v0 / prm[layout.P_MU]
    period = 2.0 * math.pi / math.sqrt(prm[layout.P_MU] * a ** 3)
    lo = np.full(len(j), prm[layout.P_IST])
    hi = np.minimum(lo + period, pb.cand_t[j, c] - prm[layout.P_EST] - prm[layout.P_MSTI])
    best = np.full(len(j), np.inf)
    pen = np.zeros(len(j))
    for q in range(k):
        cost, legs = _fly(first_legs, 1, 0, lo + q * (hi - lo) / (k - 1))
        better = cost < best
        best = np.where(better, cost, best)
        pen = np.where(better, legs.pen, pen)
    return best, pen


def test_refinement_never_loses_what_its_sweep_found_and_flies_what_it_reports(first_legs):
    coarse, _ = _fly(first_legs, 12, 0)
    refined, legs = _fly(first_legs, 12, 6)
    assert np.all(np.isfinite(refined))
    assert np.all(refined <= coarse * (1.0 + 1e-12))
    assert np.mean(refined < coarse * (1.0 - 1e-9)) > 0.5          # it moves most legs
    # the reported t1 and impulses are a transfer: flown again at that t1 alone (every branch of the
    # revolution window tried), a leg without penalty costs the same or less
    again, _ = _fly(first_legs, 1, 0, legs.t1)
    clean = legs.pen == 0.0
    assert clean.sum() > 0.5 * clean.size
    assert np.all(again[clean] <= refined[clean] * (1.0 + 1e-9))


def test_refined_search_is_as_close_to_the_dense_optimum_as_the_long_sweep(first_legs):
    dense, dense_pen = _dense(first_legs)
    free = dense_pen == 0.0
    assert free.sum() > 0.5 * free.size
    gap = {}
    for samples, refine in ((89, 0), (12, 0), (12, 6)):
        cost, _ = _fly(first_legs, samples, refine)
        gap[samples, refine] = (cost[free] - dense[free]) / dense[free]
    q = {key: np.quantile(g, [0.5, 0.9]) for key, g in gap.items()}
    # the refinement lands between the samples of the dense grid: at the median below it
    assert q[12, 6][0] <= 1e-5 and q[12, 6][0] < q[89, 0][0]
    assert q[12, 6][1] <= q[89, 0][1]
    assert q[12, 0][0] > 1e-3                                       # the coarse sweep alone does not
