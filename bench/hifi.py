"""Plans flown in the high-fidelity force model (msfi_core/astro/full.py: EGM2008 20 x 20,
Harris-Priester drag, SRP with a conical shadow, Sun and Moon), on generated catalogues of six
regimes, several seeds each.

    . ./env.sh && python bench/hifi.py [--catalogues 1,2,3,9,7,6] [--seeds 1,2,3] [--budget 60] [--json OUT]

Per plan (the CLI's defaults: memetic, j2, 2 km standoff, 1 km keep-out, `--budget` s):
- leg by leg: each leg flown in the full model from the plan's own state at the previous flyby,
  with the plan's impulses: each flyby's distance from its aim point and from its target;
- open loop: the whole chain from the initial state, no re-targeting;
- re-targeted: plans/hifi.py's retarget (each leg's impulses re-solved in the full model from where
  the previous leg arrived), then each re-targeted leg flown in the truth (the same force model with
  another integrator: DP54 at tighter tolerances than the correction's RKF78) from the state the
  correction started it from; and the whole chain open loop in the truth with those impulses.
Prints one table (median and max per plan; then per regime over its seeds).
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

from msfi_core.astro.full import Flight, Spacecraft  # noqa: E402
from msfi_core.model.scenario import scenario_from_dict  # noqa: E402
from msfi_core.pipeline import optimize  # noqa: E402
from msfi_core.plans import hifi  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")


def _dv_m_s(x) -> float:
    return float(np.linalg.norm(x[:3]) + np.linalg.norm(x[3:])) * 1000.0


def one(k: int, seed: int, budget: float) -> dict:
    sc = scenario_from_dict(catalogue(k)).with_overrides(optimizer={"seed": seed, "time_limit_s": budget})
    t0 = time.perf_counter()
    plan = optimize(sc, seed=seed)[0]
    answer_s = time.perf_counter() - t0
    row = {"catalogue": k, "regime": REGIMES[k][0], "seed": seed, "answer_s": answer_s,
           "feasible": bool(plan["feasible"]), "verified": bool(plan.get("verification", {}).get("ok", False)),
           "dv_m_s": float(plan["total_dv_m_s"]), "legs": len(plan.get("legs", []))}
    if not plan.get("legs"):
        return row
    legs = hifi.legs_of(plan)
    y0 = np.concatenate([sc.servicer.r0, sc.servicer.v0])
    craft = Spacecraft(mass_kg=sc.servicer.mass_kg)
    flight, truth = Flight(sc.epoch, craft), Flight(sc.epoch, craft, truth=True)
    by_leg = hifi.fly_leg_by_leg(truth, y0, legs)
    open_loop = hifi.fly_open_loop(truth, y0, legs)
    t1 = time.perf_counter()
    fixed = hifi.retarget(flight, y0, legs, sc.pole())
    retarget_s = time.perf_counter() - t1
    # the truth flies each re-targeted leg from the state the correction started it from (leg by leg,
    # as the plan's own legs above), and the whole chain open loop with the re-targeted impulses
    starts = [y0] + list(fixed.flown.end[:-1])
    checked = hifi.fly_each(truth, starts, legs, fixed.dvs)
    chain = hifi.fly_open_loop(truth, y0, legs, fixed.dvs)
    standoff = float(sc.flyby.standoff_km)
    row.update(
        leg_by_leg_km=by_leg.miss_aim_km.tolist(), open_loop_km=open_loop.miss_aim_km.tolist(),
        retargeted_km=checked.miss_aim_km.tolist(), retargeted_target_km=checked.miss_target_km.tolist(),
        retargeted_open_loop_km=chain.miss_aim_km.tolist(),
        standoff_km=standoff, keep_out_km=float(sc.safety.keep_out_km),
        retarget_s=retarget_s, retarget_s_per_leg=retarget_s / len(legs), iterations=fixed.iterations,
        dv_retargeted_m_s=sum(_dv_m_s(x) for x in fixed.dvs))
    return row


def _mm(values) -> str:
    return f"{statistics.median(values):.3f} / {max(values):.3f}"


def table(rows) -> str:
    out = ["| regime (catalogue) | seed | answer s | feasible, verified (j2) | dv m/s: plan -> re-targeted | "
           "leg by leg km (median / max) | open loop km, last flyby | re-targeted km from aim (median / max) | "
           "re-targeted km from target (min / max) | re-targeted open loop km, last flyby | re-target s per leg |",
           "| " + " | ".join(["---"] * 11) + " |"]
    for r in rows:
        if "leg_by_leg_km" not in r:
            out.append(f"| {r['regime']} ({r['catalogue']}) | {r['seed']} | {r['answer_s']:.1f} | "
                       f"{r['feasible']}, {r['verified']} | {r['dv_m_s']:.1f} | - | - | - | - | - | - |")
            continue
        tgt = r["retargeted_target_km"]
        out.append(f"| {r['regime']} ({r['catalogue']}) | {r['seed']} | {r['answer_s']:.1f} | {r['feasible']}, "
                   f"{r['verified']} | {r['dv_m_s']:.1f} -> {r['dv_retargeted_m_s']:.1f} | {_mm(r['leg_by_leg_km'])} | "
                   f"{r['open_loop_km'][-1]:.1f} | {_mm(r['retargeted_km'])} | {min(tgt):.3f} / {max(tgt):.3f} | "
                   f"{r['retargeted_open_loop_km'][-1]:.1f} | {r['retarget_s_per_leg']:.2f} |")
    flown = [r for r in rows if "retargeted_km" in r]
    if flown:
        every = [x for r in flown for x in r["retargeted_km"]]
        by_leg = [x for r in flown for x in r["leg_by_leg_km"]]
        out.append(f"\nall {len(flown)} plans, {len(every)} flybys: leg by leg {_mm(by_leg)} km from the aim; "
                   f"re-targeted {_mm(every)} km (goal: every one <= 0.2 km); "
                   f"re-target {statistics.median([r['retarget_s_per_leg'] for r in flown]):.2f} s per leg (median)")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--catalogues", default="1,2,3,9,7,6", help="rows of bench/catalogue_gen.py REGIMES")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--budget", type=float, default=60.0)
    ap.add_argument("--json", help="write every row here")
    a = ap.parse_args(argv)
    rows = []
    for k in [int(x) for x in a.catalogues.split(",")]:
        for seed in [int(x) for x in a.seeds.split(",")]:
            rows.append(one(k, seed, a.budget))
            print(table(rows[-1:]).splitlines()[2], flush=True)
    print()
    print(table(rows))
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
