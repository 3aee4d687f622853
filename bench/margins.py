"""The j2 search's perigee margin tried in turn against the inclination's margin alone (issue 42,
item 1): the same 60 s `optimize` on seeded catalogues of bench/catalogue_gen.py, several seeds,
once as the product runs (pipeline.perigee_margins: the 25 km floor, then the inclination's margin,
the cheaper corrected plan that holds every check kept) and once with the inclination's margin alone
(the product before, pipeline.LADDER_MIN_GAP_KM set to infinity in this process).

    . ./env.sh && python bench/margins.py [--catalogues 0,1,2,3,16,17] [--seeds 2] [--budget 60] [--json OUT]

Per catalogue and variant: feasible and verified seeds, median and spread (min-max) of the
verified plans' dv, the median and worst wall time of the call, and, for the margins tried, which
margin won how often. A catalogue whose inclination's margin is within LADDER_MIN_GAP_KM of the floor
runs the same search in both columns (a control).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from catalogue_gen import REGIMES, catalogue  # noqa: E402

from msfi_core import pipeline  # noqa: E402
from msfi_core.model.layout import j2_perigee_margin_km  # noqa: E402
from msfi_core.model.problem import Problem  # noqa: E402
from msfi_core.model.scenario import builtin_scenario, scenario_from_dict  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")
GAP = pipeline.LADDER_MIN_GAP_KM          # the product's: the margins tried in turn


def run(k: int, seed: int, budget: float, ladder: bool) -> dict:
    pipeline.LADDER_MIN_GAP_KM = GAP if ladder else math.inf
    sc = scenario_from_dict(catalogue(k)).with_overrides(optimizer={"seed": seed, "time_limit_s": budget})
    t0 = time.perf_counter()
    plan, _, _ = pipeline.optimize(sc)
    wall = time.perf_counter() - t0
    return {"dv": plan["total_dv_m_s"], "ok": bool(plan["feasible"] and plan.get("verification", {}).get("ok")),
            "wall": wall, "margin": plan["dynamics"].get("search_margin_perigee_km"),
            "tried": plan["dynamics"].get("perigee_margins")}


def _cell(rows) -> str:
    ok = [r["dv"] for r in rows if r["ok"]]
    if not ok:
        return f"{0}/{len(rows)} {'-':>8} {'-':>17}"
    return f"{len(ok)}/{len(rows)} {statistics.median(ok):8.1f} {min(ok):8.1f}-{max(ok):<8.1f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--catalogues", default="0,1,2,3,16,17")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--budget", type=float, default=60.0)
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    keys = [int(x) for x in args.catalogues.split(",")]
    print(f"machine: {platform.machine()} cores={os.cpu_count()} python={platform.python_version()}; seeds 1-"
          f"{args.seeds} at {args.budget:g} s; columns: verified/runs, median dv, min-max (m/s)")
    warm = builtin_scenario("tle_demo").with_overrides(target_ids=["1", "2"], optimizer={"algorithm": "beam",
                                                                                          "time_limit_s": 5.0})
    pipeline.optimize(warm)
    print(f"{'#':>3} {'catalogue':<20} {'margin':>6} | {'inclination margin alone':<36} | "
          f"{'margins tried in turn':<36} | {'t max':>5} {'t max':>5} | won by the floor")
    records = []
    for k in keys:
        margin = j2_perigee_margin_km(Problem(scenario_from_dict(catalogue(k))))
        alone = [run(k, s, args.budget, False) for s in range(1, args.seeds + 1)]
        ladder = [run(k, s, args.budget, True) for s in range(1, args.seeds + 1)]
        floor_won = sum(1 for r in ladder if r["tried"] and r["ok"] and r["margin"] == r["tried"][0]["margin_km"])
        print(f"{k:>3} {REGIMES[k][0]:<20} {margin:6.1f} | {_cell(alone):<36} | {_cell(ladder):<36} | "
              f"{max(r['wall'] for r in alone):5.1f} {max(r['wall'] for r in ladder):5.1f} | "
              f"{floor_won}/{len(ladder)}", flush=True)
        records.append({"catalogue": k, "label": REGIMES[k][0], "margin_km": margin, "alone": alone, "ladder": ladder})
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
