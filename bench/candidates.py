"""The candidates the pipeline corrects (msfi_core/pipeline.py _cheapest_corrected): every one, as
before 0.4.1, against only those that can win (an alternative whose search-model dv times
CORRECTION_RATIO_MIN is above the cheapest feasible corrected plan so far is left, and so is one
that repeats the search's own mission), side by side on generated catalogues and seeds.

    . ./env.sh && python bench/candidates.py [--catalogues 0,1,2,3,8,9,7,6] [--seeds 1,2] [--budget 30]

Per catalogue and seed, both ways from the same search (the search runs once; its Result is then
corrected both ways): the answer's dv and feasibility, the candidates corrected, the correction's
seconds; and, from the every-candidate run, the least and the most a feasible candidate's corrected
dv was of its search dv (the bound CORRECTION_RATIO_MIN = 0.9 rests on), and whether a candidate
the new rule leaves would have won. Prints one table and the totals.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from catalogue_gen import REGIMES, catalogue  # noqa: E402

from msfi_core import pipeline  # noqa: E402
from msfi_core.model.problem import Problem  # noqa: E402
from msfi_core.model.scenario import scenario_from_dict  # noqa: E402
from msfi_core.plans.plan import build_plan  # noqa: E402
from msfi_core.search.runs import Runs, best_of, run_all  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")


def _corrected(sc, problem, best, seed, every: bool, method: str) -> tuple[dict, float]:
    saved = pipeline.CORRECTION_RATIO_MIN, pipeline._same_mission
    if every:
        pipeline.CORRECTION_RATIO_MIN, pipeline._same_mission = 0.0, (lambda a, b: False)
    try:
        plan = build_plan(problem, best.perm, best.genes, method=method, seed=seed, stats={})
        t0 = time.perf_counter()
        out = pipeline._cheapest_corrected(
            sc, plan, best, lambda perm, genes: build_plan(problem, perm, genes, method=method, seed=seed, stats={}),
            None, None)
        return out, time.perf_counter() - t0
    finally:
        pipeline.CORRECTION_RATIO_MIN, pipeline._same_mission = saved


def one(k: int, seed: int, budget: float) -> dict:
    sc = scenario_from_dict(catalogue(k)).with_overrides(optimizer={"seed": seed, "time_limit_s": budget})
    method = sc.optimizer.method
    problem = Problem(sc, method=method)
    limit = pipeline.search_limit(budget, problem.n, problem.dynamics)
    results = run_all(problem, sc, sc.optimizer.algorithm, method, [seed], time_limit_s=limit, how=Runs(1))
    _, best = best_of(results)
    old, old_s = _corrected(sc, problem, best, seed, every=True, method=method)
    new, new_s = _corrected(sc, problem, best, seed, every=False, method=method)
    cands = old["dynamics"]["candidates"]
    ratios = [c["total_dv_m_s"] / c["two_body_total_dv_m_s"] for c in cands if c["feasible"]]
    left = {c["source"] for c in new["dynamics"]["candidates"] if not c["corrected"]}
    winner = next(c["source"] for c in cands if c["chosen"])
    return {"catalogue": k, "regime": REGIMES[k][0], "seed": seed, "candidates": len(cands),
            "old": (old["total_dv_m_s"], bool(old["feasible"]), len(cands), old_s),
            "new": (new["total_dv_m_s"], bool(new["feasible"]),
                    sum(c["corrected"] for c in new["dynamics"]["candidates"]), new_s),
            "ratio": (min(ratios), max(ratios)) if ratios else None, "lost_winner": winner in left}


def table(rows) -> str:
    out = ["| regime (catalogue) | seed | every candidate: dv m/s, feasible, corrected, s | those that can win: dv m/s, "
           "feasible, corrected, s | corrected / search dv (min / max) | a winner left |",
           "| " + " | ".join(["---"] * 6) + " |"]
    for r in rows:
        o, n = r["old"], r["new"]
        ratio = f"{r['ratio'][0]:.3f} / {r['ratio'][1]:.3f}" if r["ratio"] else "-"
        out.append(f"| {r['regime']} ({r['catalogue']}) | {r['seed']} | {o[0]:.2f}, {o[1]}, {o[2]}, {o[3]:.1f} | "
                   f"{n[0]:.2f}, {n[1]}, {n[2]}, {n[3]:.1f} | {ratio} | {'yes' if r['lost_winner'] else 'no'} |")
    same = sum(abs(r["old"][0] - r["new"][0]) < 1e-6 and r["old"][1] == r["new"][1] for r in rows)
    ratios = [r["ratio"] for r in rows if r["ratio"]]
    out += ["", f"- the same answer: {same} of {len(rows)}; a winner left: {sum(r['lost_winner'] for r in rows)}",
            f"- correction seconds, median: every candidate {statistics.median(r['old'][3] for r in rows):.1f}, "
            f"those that can win {statistics.median(r['new'][3] for r in rows):.1f}; total "
            f"{sum(r['old'][3] for r in rows):.0f} -> {sum(r['new'][3] for r in rows):.0f} s",
            f"- candidates corrected: {sum(r['old'][2] for r in rows)} -> {sum(r['new'][2] for r in rows)}",
            f"- corrected / search dv over every feasible candidate: {min(x for x, _ in ratios):.3f} to "
            f"{max(y for _, y in ratios):.3f} (the rule assumes >= {pipeline.CORRECTION_RATIO_MIN})" if ratios else ""]
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--catalogues", default="0,1,2,3,8,9,7,6", help="rows of bench/catalogue_gen.py REGIMES")
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--budget", type=float, default=30.0, help="the whole answer's time limit (s) the search's share is cut from")
    a = ap.parse_args(argv)
    rows = []
    for k in (int(x) for x in a.catalogues.split(",")):
        for seed in (int(x) for x in a.seeds.split(",")):
            rows.append(one(k, seed, a.budget))
            print(table(rows[-1:]).splitlines()[2], flush=True)
    print()
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
