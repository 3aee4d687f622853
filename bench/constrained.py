"""The constrained step of the J2 correction (plans/constrained.py): its time and outcome with the
walk's first-order prediction (PREDICT, the default) against the walk from the last solution
(PREDICT False, as before), in one run.

Cases: 3-target plans of the decomposition search (beam, deterministic) on several catalogues (the
TLE demo, the 30-target mixed LEO catalogue, generated ones: bench/catalogue_gen.py), each target
set standing for a seed. Each plan's two-body impulses are corrected twice with a bound that the
plain correction breaks: the sun exclusion bound raised 0.2 deg above the corrected plan's lowest
flyby (the drift of issue 23), and the impulse cap halfway between the two-body plan's largest
impulse and the corrected one's. A case counts when the plain correction breaks the bound (else
the constrained step does not run). Per mode: correction time, feasible, total dv.

    python bench/constrained.py [--sets 8]
"""
from __future__ import annotations

import argparse
import copy
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from catalogue_gen import catalogue  # noqa: E402

from msfi_core.model.problem import Problem  # noqa: E402
from msfi_core.model.scenario import builtin_scenario, scenario_from_dict  # noqa: E402
from msfi_core.plans import constrained, correct  # noqa: E402
from msfi_core.plans.plan import build_plan  # noqa: E402
from msfi_core.search.base import optimizer  # noqa: E402


def target_sets(count: int):
    """(name, scenario) of `count` 3-target j2 scenarios over several catalogues."""
    out = []
    demo = builtin_scenario("tle_demo")
    for ids in (["1", "2", "3"], ["4", "5", "6"], ["7", "8", "9"]):
        out.append((f"tle_demo {','.join(ids)}", demo.with_overrides(target_ids=ids)))
    leo = builtin_scenario("leo_mixed_30")
    ids = leo.target_ids()
    for k in range(0, 12, 3):
        out.append((f"leo_mixed_30 {k}-{k + 2}", leo.with_overrides(target_ids=ids[k:k + 3])))
    for k in range(6):
        sc = scenario_from_dict(catalogue(k))
        if len(sc.targets) >= 3:
            out.append((f"generated {k}", sc.with_overrides(target_ids=sc.target_ids()[:3])))
    return out[:count]


def _impulses(plan):
    return [float(np.linalg.norm(i["dv_m_s"])) for leg in plan["legs"] for i in leg["impulses"]]


def cases(count: int):
    """(name, bound, scenario with the bound, two-body plan) where the plain correction breaks it."""
    for name, sc in target_sets(count):
        sc = sc.with_overrides(dynamics={"model": "j2"}, optimizer={"algorithm": "beam", "seed": 1})
        pb = Problem(sc)
        res = optimizer("beam")(pb, sc.optimizer, 1, time_limit_s=None, callback=None, interrupt=None)
        raw = build_plan(pb, res.perm, res.genes, method="repair", seed=1, stats={})
        if not raw["feasible"]:
            continue
        fixed = correct.correct_plan(sc, raw)
        if not fixed["feasible"]:
            continue
        lowest = min(leg["flyby"]["asl_deg"] for leg in fixed["legs"])
        yield name, "asl +0.2 deg", sc.with_overrides(constraints={"asl_min_deg": lowest + 0.2}), raw
        lo, hi = max(_impulses(raw)), max(_impulses(fixed))
        if hi > lo + 0.5:
            yield name, "impulse cap", sc.with_overrides(constraints={"dv_max_m_s": 0.5 * (lo + hi)}), raw


def run(sc, raw, predict: bool) -> dict:
    constrained.PREDICT = predict
    try:
        t = time.perf_counter()
        plan = correct.correct_plan(sc, copy.deepcopy(raw))
        took = time.perf_counter() - t
    finally:
        constrained.PREDICT = True
    dyn = plan["dynamics"]
    return {"s": took, "feasible": plan["feasible"], "dv": plan["total_dv_m_s"],
            "constrained": dyn["legs_by_mode"].get("constrained", 0), "ran": "constrained" in dyn}


def _med(xs):
    return f"{statistics.median(xs):.2f} ({min(xs):.2f}-{max(xs):.2f})" if xs else "-"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", type=int, default=8, help="target sets (3 targets each)")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore", message=".*dubious year.*")
    rows = []
    for name, bound, sc, raw in cases(args.sets):
        old, new = run(sc, raw, False), run(sc, raw, True)
        if not (old["ran"] or new["ran"]):
            continue
        rows.append((name, bound, old, new))
        print(f"{name:22s} {bound:13s} before {old['s']:6.2f} s {'feasible' if old['feasible'] else 'INFEASIBLE':10s} "
              f"{old['dv']:9.2f} m/s | now {new['s']:6.2f} s {'feasible' if new['feasible'] else 'INFEASIBLE':10s} "
              f"{new['dv']:9.2f} m/s", flush=True)
    print(f"\n{len(rows)} cases where the constrained step ran")
    print(f"{'walk':28s} {'correction s, median (range)':32s} {'feasible':9s} {'dv vs before, m/s median (range)'}")
    for label, key in (("from the last solution", 2), ("first-order prediction", 3)):
        ts = [r[key]["s"] for r in rows]
        ok = sum(r[key]["feasible"] for r in rows)
        dd = [r[key]["dv"] - r[2]["dv"] for r in rows if r[key]["feasible"] and r[2]["feasible"]]
        print(f"{label:28s} {_med(ts):32s} {ok}/{len(rows):<7d} {_med(dd)}")
    ratio = [r[2]["s"] / r[3]["s"] for r in rows if r[3]["s"] > 0]
    if ratio:
        print(f"speed-up: median {statistics.median(ratio):.2f}x ({min(ratio):.2f}-{max(ratio):.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
