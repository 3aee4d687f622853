"""Feasibility on catalogues the project has never seen (issue 23): the default optimiser on seeded
TLE catalogues in many regimes (bench/catalogue_gen.py), several seeds each, and a longer reference
run per catalogue.

    . ./env.sh && python bench/catalogues.py [--seeds 3] [--budget 60] [--reference 600] [--reference-if-missed]
                                             [--catalogues 0,1,5-9] [--extra tle,ex2] [--json OUT]

Every run is one in-process `optimize` on both cores with the scenario's defaults (the node's:
memetic, the angle-searching repair, j2 for TLE targets) and `time_limit_s` = the budget; the
answer time is the whole call: pre-check, search, correction of the candidates, verification.
Per catalogue: what the pre-check says (impossible targets), feasible and verified seeds, best /
median / worst dv of the verified plans, median and worst answer time against the limit, and the
constraints that broke (where: search or correction). --reference 0 skips the reference run.
--extra adds the TLE demo (tle), example 2 (ex2) and the 30-target mixed LEO catalogue (leo30) at the
same budget. --reference-if-missed runs
the reference only where a seed's plan was not feasible and verified (issue 23's goal asks for 60 s
plans wherever the reference is feasible, so a catalogue feasible on every seed needs none).
The kernels are compiled (or loaded from the cache) by a small plan before the table, as the node
does at start, so that the first row's answer time is not the compiler's.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from catalogue_gen import REGIMES, catalogue, impossible_ids  # noqa: E402

from msfi_core.model.scenario import builtin_scenario, scenario_from_dict  # noqa: E402
from msfi_core.pipeline import optimize  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")

EXTRA = {"tle": ("TLE demo (main job)", "tle_demo", {}), "ex2": ("example 2, node defaults", "paper_example2",
                                                              {"algorithm": "memetic", "angle_search": True}),
         "leo30": ("mixed LEO, 30 targets", "leo_mixed_30", {})}


def _scenario(key):
    if isinstance(key, int):
        return scenario_from_dict(catalogue(key)), REGIMES[key][0]
    label, name, pins = EXTRA[key]
    sc = builtin_scenario(name)
    if pins:
        sc = sc.with_overrides(optimizer={"algorithm": pins["algorithm"]}, repair={"angle_search": True})
    return sc, label


def run(key, seed: int, budget: float, overrides: dict) -> dict:
    sc, _ = _scenario(key)
    merged = dict(overrides)
    merged["optimizer"] = dict(overrides.get("optimizer", {}), seed=seed, time_limit_s=budget)
    sc = sc.with_overrides(**merged)
    t0 = time.perf_counter()
    plan, best, _ = optimize(sc)
    wall = time.perf_counter() - t0
    broke = sorted({f"{v['constraint']}({v.get('after', 'search')})" for v in plan.get("violations", [])})
    return {"dv": plan["total_dv_m_s"], "feasible": bool(plan["feasible"]),
            "verified": bool(plan.get("verification", {}).get("ok")), "wall": wall, "broke": broke,
            "impossible": [t["target"] for t in plan.get("impossible_targets", [])],
            "legs": len(plan["legs"]), "targets": len(sc.targets)}


def _num(x, f="{:.2f}"):
    return f.format(x) if x is not None else "-"


def _ranges(text: str) -> list[int]:
    out = []
    for part in filter(None, text.split(",")):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--budget", type=float, default=60.0, help="time limit of every run [s]")
    ap.add_argument("--reference", type=float, default=600.0, help="time limit of the reference run [s]; 0: none")
    ap.add_argument("--reference-if-missed", action="store_true",
                    help="the reference run only where a seed missed a feasible, verified plan")
    ap.add_argument("--catalogues", default=f"0-{len(REGIMES) - 1}")
    ap.add_argument("--extra", default="", help="also: tle, ex2, leo30")
    ap.add_argument("--overrides", default="{}", help="JSON of with_overrides arguments (for a comparison)")
    ap.add_argument("--json", help="write every run's figures here")
    args = ap.parse_args(argv)
    overrides = json.loads(args.overrides)
    keys = _ranges(args.catalogues) + [e for e in args.extra.split(",") if e]
    print(f"machine: {platform.machine()} cores={os.cpu_count()} python={platform.python_version()}; seeds 1-"
          f"{args.seeds} at {args.budget:g} s; reference {args.reference:g} s (seed 101); overrides {overrides}")
    head = (f"{'#':>3} {'catalogue':<24} {'n':>2} {'impossible (pre-check)':<22} {'feas':>4} {'verif':>5} "
            f"{'best':>8} {'median':>8} {'worst':>8} {'t med':>6} {'t max':>6} {'ref dv':>8} {'ref ok':>6}  broke")
    warm = builtin_scenario("tle_demo").with_overrides(target_ids=["1", "2"], optimizer={"algorithm": "beam",
                                                                                          "time_limit_s": 5.0})
    optimize(warm)
    print(head)
    records = []
    for key in keys:
        rows = [run(key, s, args.budget, overrides) for s in range(1, args.seeds + 1)]
        missed = any(not (r["feasible"] and r["verified"]) for r in rows) and not rows[0]["impossible"]
        want_ref = args.reference > 0 and (missed or not args.reference_if_missed)
        ref = run(key, 101, args.reference, overrides) if want_ref else None
        ok = [r["dv"] for r in rows if r["feasible"] and r["verified"]]
        walls = [r["wall"] for r in rows]
        broke = sorted({b for r in rows for b in r["broke"]})
        expected = impossible_ids(key) if isinstance(key, int) else []
        imp = ",".join(rows[0]["impossible"]) or "-"
        if expected and sorted(rows[0]["impossible"]) != sorted(expected):
            imp += f" (built: {','.join(expected)})"
        label = _scenario(key)[1]
        print(f"{key!s:>3} {label:<24} {rows[0]['targets']:>2} {imp:<22} {sum(r['feasible'] for r in rows):>4} "
              f"{sum(r['verified'] for r in rows):>5} {_num(min(ok) if ok else None):>8} "
              f"{_num(statistics.median(ok) if ok else None):>8} {_num(max(ok) if ok else None):>8} "
              f"{statistics.median(walls):>6.1f} {max(walls):>6.1f} "
              f"{_num(ref['dv'] if ref else None):>8} {('yes' if ref['feasible'] else 'no') if ref else '-':>6}  "
              f"{' '.join(broke) or '-'}", flush=True)
        records.append({"catalogue": key, "label": label, "runs": rows, "reference": ref})
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
