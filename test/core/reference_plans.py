"""Plans of fixed seeds, recorded before the package was regrouped (test/data/reference_plans.json),
and the code that makes them again: test_reference_plans.py checks that a refactoring changes no
plan. Re-record only when a change is meant to change plans (and say so in the commit). Re-recorded
once: example2-repair-angle, when the angle-searching repair began to decode N over the candidates
with a feasible angle (the other cases unchanged); and the three repair cases when the TPC repair's
t1 search became a 12-sample sweep refined around its minima and its Lambert branch choice began to
respect the perigee bound and impulse cap (example2-repair 13915.66 -> 8690.29 m/s, -angle 4715.45 ->
3745.97 feasible, example1-repair 8157.38 -> 6922.42; with t1_samples 89, t1_refine 0 and the old
branch choice the restructured kernel gave the recorded plans bit for bit):

    . ./env.sh && python test/core/reference_plans.py --write
"""
from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent.parent / "data" / "reference_plans.json"

#: (name, scenario, method, angle_search, population, generations, seed)
CASES = [
    ("example2-repair", "paper_example2", "repair", False, 40, 12, 11),
    ("example2-nonrepair", "paper_example2", "nonrepair", False, 60, 20, 12),
    ("example2-repair-angle", "paper_example2", "repair", True, 40, 12, 13),
    ("example1-repair", "paper_example1", "repair", False, 30, 10, 14),
]


def run_case(name, scenario_name, method, angle_search, population, generations, seed) -> dict:
    from msfi_core.model.scenario import builtin_scenario
    from msfi_core.pipeline import optimize
    warnings.filterwarnings("ignore", message=".*dubious year.*")
    sc = builtin_scenario(scenario_name).with_overrides(
        optimizer={"population": population, "generations": generations, "seed": seed, "method": method},
        repair={"angle_search": angle_search})
    plan, best, _ = optimize(sc, verify=False)
    return {"name": name, "sequence": list(plan["sequence"]), "total_dv_m_s": plan["total_dv_m_s"],
            "feasible": plan["feasible"], "cost": float(best.cost),
            "genes": np.asarray(best.genes).round(12).tolist(), "perm": np.asarray(best.perm).tolist()}


def main(argv) -> int:
    out = [run_case(*c) for c in CASES]
    if "--write" in argv:
        DATA.write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {DATA}")
    else:
        print(json.dumps([{k: v for k, v in r.items() if k != "genes"} for r in out], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
