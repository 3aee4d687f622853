"""Flyability of plans under J2 (issue #12): per leg, the miss of a plan flown under two-body + J2
and what the j2 model's correction makes of it.

For each case: (a) the plan of the two_body model (the paper's: fixed servicer plane), each leg
flown under J2 from its own planned start state with its planned impulses (the miss a flight-
dynamics engineer would see); (b) the plan of the j2 model (search in the turning frame, two-body
legs) before correction, flown the same way; (c) that plan corrected (plans/correct.py) and checked
by the independent DOP853 re-propagation in j2 (plans/verify.py). Per leg: misses, dv before and
after, the correction mode; per case: totals, correction time (one process), constraints.

    python bench/fidelity.py [--cases tle_demo,paper_example2,leo_mixed_30] [--time-limit 60]

The decomposition search (beam) is used: deterministic where its full width fits the time limit
(the 9-target cases), so one run per case says it all; where its width is cut to the deadline (30
targets at 60 s) it depends on the machine's speed.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from msfi_core.astro import j2
from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import builtin_scenario
from msfi_core.plans.correct import correct_plan
from msfi_core.plans.plan import build_plan
from msfi_core.plans.verify import verify_plan
from msfi_core.search.base import optimizer


def _plan(sc, time_limit):
    pb = Problem(sc)
    res = optimizer("beam")(pb, sc.optimizer, 1, time_limit_s=time_limit, callback=None, interrupt=None)
    return build_plan(pb, res.perm, res.genes, method="repair", seed=1, stats={})


def _misses_under_j2(sc, plan):
    """Each leg flown under J2 from its planned start (servicer, or the previous planned flyby state)."""
    pole = sc.pole()
    targets = {t.id: t for t in sc.build_targets()}
    y = np.concatenate([sc.servicer.r0, sc.servicer.v0])
    out = []
    for leg in plan["legs"]:
        i1, i2 = leg["impulses"]
        dvs = np.concatenate([i1["dv_m_s"], i2["dv_m_s"]])[None] / 1000.0
        end, before, after = np.empty((1, 6)), np.empty((1, 2, 6)), np.empty((1, 2, 6))
        times = np.array([[leg["t_start_s"], i1["t_s"], i2["t_s"], leg["flyby_s"]]])
        j2.fly_legs(y[None], times, dvs, pole, MU_EARTH, j2.J2, R_EARTH, j2.H_MAX, np.zeros(3), end, before, after)
        r_t, _ = targets[leg["target"]].states(np.array([leg["flyby_s"]]))
        out.append(float(np.linalg.norm(end[0, :3] - r_t[0])))
        y = np.concatenate([r_t[0], leg["flyby"]["v_servicer_km_s"]])
    return out


def _dv(leg, key=None):
    imps = leg["two_body"]["dv_m_s"] if key else [i["dv_m_s"] for i in leg["impulses"]]
    return sum(float(np.linalg.norm(i)) for i in imps)


def run_case(name, time_limit):
    base = builtin_scenario(name).with_overrides(repair={"angle_search": True})
    sc2 = base.with_overrides(dynamics={"model": "two_body"})
    scj = base.with_overrides(dynamics={"model": "j2"})
    # the J2 flight of a two_body plan uses J2 targets for element scenarios (the model's world)
    classic = _plan(sc2, time_limit)
    miss_classic = _misses_under_j2(scj, classic)
    raw = _plan(scj, time_limit)
    t0 = time.perf_counter()
    fixed = correct_plan(scj, raw)
    corr_s = time.perf_counter() - t0
    rep = verify_plan(scj, fixed)
    print(f"\n== {name}: {len(base.targets)} targets ==")
    print(f"{'leg':>3} {'target':>7} | {'2-body plan':>11} | {'j2 plan':>8} {'corrected':>10} {'verified':>9} | "
          f"{'dv 2-body':>9} {'dv corr':>8} {'change':>8} | mode")
    print(f"{'':>3} {'':>7} | {'miss km':>11} | {'miss km':>8} {'miss km':>10} {'miss km':>9} | "
          f"{'m/s':>9} {'m/s':>8} {'m/s':>8} |")
    for k, (leg, row) in enumerate(zip(fixed["legs"], rep["legs"] + [None] * len(fixed["legs"])), start=1):
        mc = miss_classic[k - 1] if k <= len(miss_classic) else float("nan")
        d0, d1 = _dv(leg, "two_body"), _dv(leg)
        print(f"{k:>3} {leg['target']:>7} | {mc:>11.1f} | {leg['two_body']['miss_under_j2_km']:>8.1f} "
              f"{leg['correction']['miss_km']:>10.2e} {row['miss_km'] if row else float('nan'):>9.2e} | "
              f"{d0:>9.2f} {d1:>8.2f} {d1 - d0:>+8.2f} | {leg['correction']['mode']}")
    print(f"two_body model plan: dv {classic['total_dv_m_s']:.2f} m/s, feasible {classic['feasible']}, "
          f"misses under J2 median {np.median(miss_classic):.1f} km (range {min(miss_classic):.1f}-"
          f"{max(miss_classic):.1f})")
    print(f"j2 model plan: two-body dv {raw['total_dv_m_s']:.2f} m/s -> corrected {fixed['total_dv_m_s']:.2f} m/s "
          f"({fixed['total_dv_m_s'] - raw['total_dv_m_s']:+.2f}); correction {corr_s:.2f} s; modes "
          f"{fixed['dynamics']['legs_by_mode']}; feasible {fixed['feasible']}; verified {rep['ok']}; "
          f"largest verified miss {rep.get('max_miss_km', float('nan')) * 1000:.2f} m")
    for v in fixed["violations"]:
        print(f"  violation: leg {v['leg']} {v['constraint']} {v['value']:.3f} (limit {v['limit']})")
    return fixed, rep


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="tle_demo,paper_example2")
    ap.add_argument("--time-limit", type=float, default=60.0, help="s per search")
    args = ap.parse_args()
    for name in args.cases.split(","):
        run_case(name, args.time_limit)


if __name__ == "__main__":
    main()
