"""Optimiser benchmarks on the paper's example 2 with all 9 targets (figures for the README).

    . ./env.sh && python bench/optimizer.py [--part throughput|budget|quality|all] [--seed S]

throughput: evaluations (individuals, all 9 legs) per second, both methods, population 600, one
            generation of random individuals, best of 3, side by side in one run.
budget:     one repair run at the paper's budget, population 600 x 700 generations: wall time
            (goal <= 180 s on 2 cores; the paper: 203 min), dv, feasibility, independent check.
quality:    the best verified plan found within 5 minutes of wall time: 2 independent repair runs
            in parallel (one core each) with a 290 s limit each, against the paper's 2668.60 m/s.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
import warnings

import numpy as np

warnings.filterwarnings("ignore", message=".*dubious year.*")

from msfi_core.model.problem import Problem  # noqa: E402
from msfi_core.model.scenario import builtin_scenario  # noqa: E402
from msfi_core.pipeline import optimize  # noqa: E402
from msfi_core.search.runs import Runs  # noqa: E402

PAPER_DV = 2668.60


def throughput(sc):
    rng = np.random.default_rng(0)
    p = 600
    perm = np.argsort(rng.random((p, 9)), axis=1)
    genes = rng.random((p, 9, 5))
    rates = {}
    for method in ("repair", "nonrepair"):
        pb = Problem(sc, method=method)
        pb.evaluate(perm[:4], genes[:4])
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            pb.evaluate(perm, genes)
            best = min(best, time.perf_counter() - t0)
        rates[method] = p / best
        print(f"  {method:<10} {rates[method]:10.0f} evaluations/s  ({best * 1000:.0f} ms per generation of {p})")
    print(f"throughput_repair_eval_per_s={rates['repair']:.0f} throughput_nonrepair_eval_per_s={rates['nonrepair']:.0f}")


def budget(sc, seed):
    s = sc.with_overrides(optimizer=dict(population=600, generations=700))
    t0 = time.perf_counter()
    last = [0.0]

    def progress(info):
        if info.elapsed_s - last[0] > 30 or info.generation == info.generations:
            last[0] = info.elapsed_s
            print(f"  gen {info.generation:4d} {info.elapsed_s:6.1f} s best dv {info.best_dv_m_s:8.2f} "
                  f"{'feasible' if info.best_feasible else 'infeasible'} share {info.feasible_fraction:.2f}", flush=True)
        return True

    plan, best, _ = optimize(s, method="repair", seed=seed, runs=Runs(callback=progress))
    wall = time.perf_counter() - t0
    print(f"  sequence {','.join(plan['sequence'])}, first feasible generation "
          f"{plan['stats']['first_feasible_generation']}, verified {plan['verification']['ok']}")
    print(f"paper_budget_repair_600x700_wall_s={wall:.1f} dv_m_s={plan['total_dv_m_s']:.2f} "
          f"feasible={plan['feasible']} verified={plan['verification']['ok']} paper_min=203.47")


def quality(sc, seed):
    s = sc.with_overrides(optimizer=dict(population=600, generations=100000))
    t0 = time.perf_counter()
    plan, best, results = optimize(s, method="repair", seed=seed, runs=Runs(2, workers=2), time_limit_s=290.0)
    wall = time.perf_counter() - t0
    for rs, r in results:
        print(f"  run seed {rs}: {r.generations} generations, dv {r.dv_m_s:.2f} m/s, feasible {r.feasible}")
    print(f"quality_5min_best_dv_m_s={plan['total_dv_m_s']:.2f} feasible={plan['feasible']} "
          f"verified={plan['verification']['ok']} wall_s={wall:.1f} paper_dv_m_s={PAPER_DV} "
          f"ratio={plan['total_dv_m_s'] / PAPER_DV:.3f} sequence={','.join(plan['sequence'])}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("throughput", "budget", "quality", "all"), default="all")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    print(f"machine: {platform.machine()} cores={os.cpu_count()} python={platform.python_version()}")
    sc = builtin_scenario("paper_example2")
    if args.part in ("throughput", "all"):
        print("throughput, example 2, 9 targets:")
        throughput(sc)
    if args.part in ("budget", "all"):
        print("paper budget, repair, 600 x 700:")
        budget(sc, args.seed)
    if args.part in ("quality", "all"):
        print("quality within 5 minutes:")
        quality(sc, args.seed)


if __name__ == "__main__":
    sys.exit(main())
