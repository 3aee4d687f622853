"""Plans made in the full dynamics model (msfi_core/astro/full.py: EGM2008 40 x 40, Harris-Priester
drag, SRP with a conical shadow, Sun and Moon; the pipeline's J2 correction, then every leg re-solved
there, plans/hifi.py refine; the default for TLE catalogues), beside the j2 model (the default
before 0.5.0), on generated catalogues of six regimes,
several seeds each, and flown in a truth other than the correction's own.

    . ./env.sh && python bench/hifi.py [--catalogues 1,2,3,9,7,6] [--seeds 1,2,3] [--budget 60] [--json OUT]

Per catalogue and seed (the CLI's defaults: memetic, 2 km standoff, 1 km keep-out, `--budget` s):
- the j2 plan: feasible and verified, dv, answer time;
- the default plan (full for these catalogues at 60 s: pipeline.default_model): the same, its J2
  stage's dv and how many legs were re-solved at their J2 flyby velocity (the rest on their aim
  point alone), the re-solution's time per leg, how many J2 plans were re-solved and screened in
  the full model until one held (pipeline.py _refined), and flown by the truth (the same force
  model at twice the degree and order, 80 x 80, by another integrator: DP54 at tighter tolerances
  than the correction's RKF78): leg by leg from the plan's own state at each previous flyby, each
  flyby's distance from its aim point and from its target; and the whole chain open loop.
Prints one table, then the totals against the goals of the issue.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from catalogue_gen import REGIMES, catalogue  # noqa: E402

from msfi_core.astro.full import TRUTH, Flight, ForceModel, spacecraft_of  # noqa: E402
from msfi_core.model.scenario import scenario_from_dict  # noqa: E402
from msfi_core.pipeline import optimize  # noqa: E402
from msfi_core.plans import hifi  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")

#: the truth's gravity field: twice the plan's default degree and order
TRUTH_FIELD = ForceModel(degree=2 * ForceModel.degree, order=2 * ForceModel.order)


def _plan(sc, model: str | None, seed: int):
    """model None: the default (the targets' model within the time limit: pipeline.default_model)."""
    t0 = time.perf_counter()
    plan = optimize(sc.with_overrides(dynamics={"model": model}) if model else sc, seed=seed)[0]
    return plan, time.perf_counter() - t0


def one(k: int, seed: int, budget: float, with_j2: bool = True) -> dict:
    sc = scenario_from_dict(catalogue(k)).with_overrides(optimizer={"seed": seed, "time_limit_s": budget})
    ok = lambda p: (bool(p["feasible"]), bool(p.get("verification", {}).get("ok", False)))  # noqa: E731
    j2 = None
    if with_j2:
        j2_plan, j2_s = _plan(sc, "j2", seed)
        j2 = {"feasible": ok(j2_plan)[0], "verified": ok(j2_plan)[1], "dv_m_s": float(j2_plan["total_dv_m_s"]),
              "answer_s": j2_s}
    plan, answer_s = _plan(sc, None, seed)
    row = {"catalogue": k, "regime": REGIMES[k][0], "seed": seed, "budget_s": budget, "j2": j2,
           "feasible": ok(plan)[0], "verified": ok(plan)[1], "dv_m_s": float(plan["total_dv_m_s"]),
           "answer_s": answer_s, "legs": len(plan.get("legs", [])), "model": plan["dynamics"].get("model"),
           "failures": list(plan.get("verification", {}).get("failures", [])), "violations": plan.get("violations", [])}
    if not plan.get("legs") or plan["dynamics"].get("model") != "full":
        return row
    legs = hifi.legs_of(plan)
    y0 = np.concatenate([sc.servicer.r0, sc.servicer.v0])
    truth = Flight(sc.epoch, spacecraft_of(plan["servicer"]), TRUTH_FIELD, integrator=TRUTH)
    by_leg = hifi.fly_leg_by_leg(truth, y0, legs)
    open_loop = hifi.fly_open_loop(truth, y0, legs)
    refined = plan["dynamics"]["refined"]
    row.update(aim_km=by_leg.miss_aim_km.tolist(), target_km=by_leg.miss_target_km.tolist(),
               open_loop_km=open_loop.miss_aim_km.tolist(), standoff_km=float(sc.flyby.standoff_km),
               keep_out_km=float(sc.safety.keep_out_km), refine_s_per_leg=refined["seconds"] / len(legs),
               iterations=refined["iterations"], j2_stage_dv_m_s=refined["j2_total_dv_m_s"],
               held=sum(bool(leg["refinement"].get("velocity_held")) for leg in plan["legs"]),
               tried=len(refined.get("tried", [])) or 1)
    return row


def _mm(values) -> str:
    return f"{statistics.median(values):.3f} / {max(values):.3f}"


def table(rows) -> str:
    out = ["| regime (catalogue) | seed | j2: feasible, verified; dv m/s; answer s | default (model): feasible, verified; dv m/s; "
           "answer s | from aim km (median / max) | from target km (min / max) | open loop km, last flyby | "
           "re-solution: J2 stage dv m/s, legs at held velocity | re-solution s per leg | J2 plans re-solved |",
           "| " + " | ".join(["---"] * 10) + " |"]
    for r in rows:
        j = r["j2"]
        j2 = f"{j['feasible']}, {j['verified']}; {j['dv_m_s']:.1f}; {j['answer_s']:.1f}" if j else "-"
        head = (f"| {r['regime']} ({r['catalogue']}) | {r['seed']} | {j2} | ({r.get('model')}) {r['feasible']}, {r['verified']}; "
                f"{r['dv_m_s']:.1f}; {r['answer_s']:.1f} | ")
        if "aim_km" not in r:
            out.append(head + "- | - | - | - | - | - |")
            continue
        tgt = r["target_km"]
        out.append(head + f"{_mm(r['aim_km'])} | {min(tgt):.3f} / {max(tgt):.3f} | {r['open_loop_km'][-1]:.1f} | "
                          f"{r['j2_stage_dv_m_s']:.1f}, {r.get('held', '-')} of {r['legs']} | "
                          f"{r['refine_s_per_leg']:.2f} | {r.get('tried', '-')} |")
    flown = [r for r in rows if "aim_km" in r]
    if flown:
        aim = [x for r in flown for x in r["aim_km"]]
        tgt = [abs(x - r["standoff_km"]) / r["standoff_km"] for r in flown for x in r["target_km"]]
        inside = sum(x < r["keep_out_km"] for r in flown for x in r["target_km"])
        limit = max(r["budget_s"] for r in rows) * 1.05
        share = lambda f: sum(f(r) for r in rows)  # noqa: E731
        dv = [r["dv_m_s"] / r["j2"]["dv_m_s"] - 1.0 for r in rows if r["j2"] and r["feasible"] and r["j2"]["feasible"]]
        out.append("")
        out.append(f"- {len(flown)} full plans, {len(aim)} flybys in the truth: from the aim {_mm(aim)} km "
                   f"(goal: every one <= 0.2 km: {sum(x > 0.2 for x in aim)} above); from the target within "
                   f"{100 * max(tgt):.1f} % of the standoff at worst (goal 10 %); inside the keep-out: {inside}")
        out.append(f"- feasible and verified: full {share(lambda r: r['feasible'] and r['verified'])} of {len(rows)}, "
                   f"j2 {share(lambda r: bool(r['j2'] and r['j2']['feasible'] and r['j2']['verified']))} of "
                   f"{sum(bool(r['j2']) for r in rows)}")
        if dv:
            out.append(f"- dv, full against j2 (both feasible, {len(dv)}): median {100 * statistics.median(dv):+.1f} %, "
                       f"range {100 * min(dv):+.1f} to {100 * max(dv):+.1f} %")
        out.append(f"- answer time of the full plans: median {statistics.median([r['answer_s'] for r in rows]):.1f} s, "
                   f"max {max(r['answer_s'] for r in rows):.1f} s (goal <= {limit:.1f} s); re-solution "
                   f"{statistics.median([r['refine_s_per_leg'] for r in flown]):.2f} s per leg (median), "
                   f"{max(r['refine_s_per_leg'] for r in flown):.2f} max")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--catalogues", default="1,2,3,9,7,6", help="rows of bench/catalogue_gen.py REGIMES")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--budget", type=float, default=60.0)
    ap.add_argument("--json", help="write every row here")
    ap.add_argument("--no-j2", action="store_true", help="plan in the full model only (no j2 plan beside)")
    a = ap.parse_args(argv)
    rows = []
    for k in [int(x) for x in a.catalogues.split(",")]:
        for seed in [int(x) for x in a.seeds.split(",")]:
            rows.append(one(k, seed, a.budget, with_j2=not a.no_j2))
            print(table(rows[-1:]).splitlines()[2], flush=True)
    print()
    print(table(rows))
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
