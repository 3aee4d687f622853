"""Plan quality of the optimisers side by side, several seeds per case, the same wall-time budget
for every algorithm (figures for README.md and docs/RESULTS.md).

    . ./env.sh && python bench/quality.py [--seeds 10] [--budget 60] [--cases ex2,ex2-123,...]
                                          [--algorithms hega,memetic,beam]

Per case and algorithm: feasible and verified counts, best / median / worst total dv of the
verified plans, median wall time, median time to the first feasible plan where the optimiser
reports one (hega, memetic: its generation's share of the run). Every run is one in-process run
on both cores (numba threads), `time_limit_s` = the budget (the 30-target case: --budget-30), one
after another. beam draws nothing: it is run once per case and its row says so.

Cases: ex2 (example 2, 9 targets), ex2-123 (its targets 1, 2, 3; budget 10 s), ex2-noasl (no ASL
bound), ex2-norel (no relative-speed bound), ex1 (example 1), tle (the TLE demo scenario, the main
job's targets), leo30 (the 30-target mixed LEO catalogue). Every scenario with the angle-searching
repair on (the node's setting); hega is the paper's GA with that repair.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from msfi_core.model.scenario import builtin_scenario  # noqa: E402
from msfi_core.pipeline import optimize  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")

CASES = {
    "ex2": ("example 2, 9 targets", "paper_example2", {}, None),
    "ex2-123": ("example 2, targets 1,2,3", "paper_example2", {}, ["1", "2", "3"]),
    "ex2-noasl": ("example 2, no ASL bound", "paper_example2", {"asl_min_deg": 0.0}, None),
    "ex2-norel": ("example 2, no rel. speed bound", "paper_example2", {"rel_vel_max_km_s": None}, None),
    "ex1": ("example 1, 9 targets", "paper_example1", {}, None),
    "tle": ("TLE demo, 9 targets", "tle_demo", {}, None),
    "leo30": ("mixed LEO, 30 TLE targets", "leo_mixed_30", {}, None),
}
BUDGET = {"ex2-123": 10.0}


def run(case: str, algorithm: str, seed: int, budget: float):
    _, name, constraints, ids = CASES[case]
    sc = builtin_scenario(name).with_overrides(
        target_ids=ids, constraints=constraints or None, repair={"angle_search": True},
        optimizer={"algorithm": algorithm, "seed": seed, "time_limit_s": budget, "population": 600,
                   "generations": 100000 if algorithm != "beam" else 1})
    t0 = time.perf_counter()
    plan, best, _ = optimize(sc)
    wall = time.perf_counter() - t0
    first = best.first_feasible_generation
    t_first = None
    if first is not None and best.generations:
        t_first = wall * first / max(1, best.generations) if algorithm != "beam" else wall
    return {"dv": plan["total_dv_m_s"], "feasible": plan["feasible"], "verified": plan["verification"]["ok"],
            "wall": wall, "t_first": t_first}


def _fmt(xs, f="{:.1f}"):
    return f.format(statistics.median(xs)) if xs else "-"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--budget", type=float, default=60.0, help="wall-time budget of every run [s]")
    ap.add_argument("--budget-30", type=float, default=600.0, help="budget of the 30-target case [s]")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--algorithms", default="hega,memetic,beam")
    ap.add_argument("--seeds-of", default="", help="per algorithm and case, e.g. hega=5,ex1:memetic=3")
    args = ap.parse_args(argv)
    print(f"machine: {platform.machine()} cores={os.cpu_count()} python={platform.python_version()}; "
          f"{args.seeds} seeds (beam: one run, it draws nothing); budget {args.budget:g} s per run "
          f"(ex2-123: {BUDGET['ex2-123']:g} s, leo30: {args.budget_30:g} s)")
    print(f"{'case':<30} {'algorithm':<9} {'runs':>4} {'feas':>4} {'verif':>5} {'best':>9} {'median':>9} "
          f"{'worst':>9} {'wall s':>7} {'1st feas s':>10}")
    for case in args.cases.split(","):
        budget = BUDGET.get(case, args.budget_30 if case == "leo30" else args.budget)
        for algorithm in args.algorithms.split(","):
            count = args.seeds
            for item in filter(None, args.seeds_of.split(",")):
                key, _, value = item.partition("=")
                if key in (algorithm, f"{case}:{algorithm}", case):
                    count = int(value)
            if count == 0:
                continue
            seeds = [1] if algorithm == "beam" else list(range(1, count + 1))
            rows = [run(case, algorithm, s, budget) for s in seeds]
            ok = [r["dv"] for r in rows if r["verified"]]
            print(f"{CASES[case][0]:<30} {algorithm:<9} {len(rows):>4} {sum(r['feasible'] for r in rows):>4} "
                  f"{sum(r['verified'] for r in rows):>5} {min(ok) if ok else float('nan'):>9.2f} "
                  f"{statistics.median(ok) if ok else float('nan'):>9.2f} {max(ok) if ok else float('nan'):>9.2f} "
                  f"{_fmt([r['wall'] for r in rows]):>7} "
                  f"{_fmt([r['t_first'] for r in rows if r['t_first'] is not None]):>10}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
