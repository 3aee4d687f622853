"""Safety benchmarks (issue 20). Part (a), screening speed and correctness:

    . ./env.sh && python bench/safety.py [--part a|b|all] [--objects 20000] [--seeds 1,2,3] [--planted 6]

For each seed: a plan (the equatorial and the SSO generated catalogues of bench/catalogue_gen.py, and
the TLE demo, in turn; memetic at 60 s, j2) is screened against a seeded catalogue of N random LEO
objects (bench/screen_cases.py) with `planted` objects fitted to pass 1-5 km from its trajectory
at chosen times. Reported side by side: objects per second of the whole screen (one process),
how many survive each filter, every planted approach found or not, and its miss distance against a
brute-force search of the planted object over the whole plan (1 s samples, then 1 ms around each
local minimum): goal within 10 m, the screen in <= 20 s on 2 cores.

Part (b), the cost of safety (``--part b``): the TLE demo, example 2 and two generated catalogues
(53 deg shell, SSO) planned at 60 s (the scenario's optimiser and dynamics) on each seed, without a
standoff (the paper's model) and with a standoff and keep-out (``--standoff``, ``--keep-out``; the
TLE defaults, docs/MODEL-DECISIONS.md): dv of both, feasible and verified, and over every leg the
closest approach to its target as a fraction of the standoff (goal within 10 %) and against the
keep-out, and the missed-burn drift (24 h after every impulse, the plan's check and the verifier's
own: "held" when neither finds a target inside the keep-out; "n/a" for element targets, which the
drift is not checked against).
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from catalogue_gen import catalogue  # noqa: E402
from screen_cases import brute_min, plant, random_catalogue  # noqa: E402

from msfi_core.astro.tle import parse_tle  # noqa: E402
from msfi_core.model.scenario import builtin_scenario, scenario_from_dict  # noqa: E402
from msfi_core.pipeline import optimize  # noqa: E402
from msfi_core.plans.screen import read_catalogue, screen  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")
SAFETY_CASES = (("TLE demo", lambda: builtin_scenario("tle_demo")),
                ("example 2", lambda: builtin_scenario("paper_example2")),
                ("53 deg shell (catalogue 3)", lambda: scenario_from_dict(catalogue(3))),
                ("SSO (catalogue 9)", lambda: scenario_from_dict(catalogue(9))))
PLANS = (("equatorial 600 (catalogue 0)", lambda: scenario_from_dict(catalogue(0))),
         ("SSO 8 (catalogue 9)", lambda: scenario_from_dict(catalogue(9))),
         ("TLE demo", lambda: builtin_scenario("tle_demo")))


def one(label, make, seed, n_objects, n_planted):
    sc = make().with_overrides(optimizer={"seed": seed, "time_limit_s": 60.0})
    plan, _, _ = optimize(sc, verify=False)
    r0, v0 = np.asarray(plan["servicer"]["r_km"]), np.asarray(plan["servicer"]["v_km_s"])
    end = plan["mission_time_h"] * 3600.0
    rng = np.random.default_rng(seed)
    planted = []
    for k in range(n_planted):
        t_c = float(rng.uniform(0.05, 0.95) * end)
        off = float(rng.uniform(1.0, 5.0)) * 0.999
        ang = float(rng.uniform(10.0, 120.0))
        l1, l2 = plant(plan, r0, v0, t_c, off, ang, 90000 + k)
        planted.append((f"{90000 + k}", l1, l2))
    objs = random_catalogue(n_objects, seed, plan["epoch"])
    text = "\n".join(f"{n}\n{l1}\n{l2}" for _, n, l1, l2 in objs)
    text += "\n" + "\n".join(f"PLANTED {i}\n{l1}\n{l2}" for i, l1, l2 in planted)
    cat, bad = read_catalogue(text)
    t0 = time.perf_counter()
    res = screen(plan, r0, v0, cat, exclude=set(plan["sequence"]))
    wall = time.perf_counter() - t0
    found = {}                      # an object's closest approach (a crossing orbit of about the
    for a in res["approaches"]:     # servicer's period meets it again each revolution)
        if a["miss_km"] < found.get(a["object_id"], {"miss_km": math.inf})["miss_km"]:
            found[a["object_id"]] = a
    errs, missed = [], []
    for i, l1, l2 in planted:
        _, d_brute = brute_min(plan, r0, v0, parse_tle(l1, l2))
        if d_brute >= res["threshold_km"]:
            continue                                    # the fit's rounding left it outside: not planted
        if i not in found:
            missed.append((i, d_brute))
        else:
            errs.append(abs(found[i]["miss_km"] - d_brute) * 1000.0)
    return {"label": label, "seed": seed, "hours": end / 3600.0, "objects": len(cat), "bad": len(bad),
            "band": res["after_band"], "sgp4": res["propagated"], "windows": res["windows"], "refined": res["refined"],
            "approaches": len(res["approaches"]), "planted": len(errs) + len(missed), "missed": missed,
            "max_err_m": max(errs) if errs else None, "wall": wall, "rate": len(cat) / wall}


def cost_of_safety(seeds, standoff, keep_out, limit_s) -> None:
    """Part (b): the table of the module docstring."""
    print(f"part (b): {limit_s:g} s per plan, standoff {standoff:g} km, keep-out {keep_out:g} km against none")
    print(f"{'case':<28} {'seed':>4} {'dv none':>9} {'ok':>3} {'dv safe':>9} {'ok':>3} {'+%':>6} "
          f"{'approach/standoff':>17} {'keep-out':>8} {'drift':>6} {'s':>5}")
    extra = []
    for label, make in SAFETY_CASES:
        for seed in seeds:
            out = []
            for flyby, safety in (({"standoff_km": 0.0}, {"keep_out_km": 0.0}),
                                  ({"standoff_km": standoff}, {"keep_out_km": keep_out})):
                sc = make().with_overrides(optimizer={"seed": seed, "time_limit_s": limit_s}, flyby=flyby,
                                           safety=safety)
                t0 = time.perf_counter()
                plan, _, _ = optimize(sc)
                ok = plan["feasible"] and plan["verification"]["ok"]
                out.append((plan, ok, time.perf_counter() - t0))
            (p0, ok0, _), (p1, ok1, wall) = out
            dist = [leg["approach"]["distance_km"] for leg in p1["legs"]]
            frac = (min(dist) / standoff, max(dist) / standoff) if dist else (math.nan, math.nan)
            ko = all(d > keep_out for d in dist) and all(
                r["approach_km"] > keep_out for r in p1["verification"]["legs"])
            plus = 100.0 * (p1["total_dv_m_s"] / p0["total_dv_m_s"] - 1.0) if ok0 and ok1 else math.nan
            mine, theirs = (p1.get("safety") or {}).get("missed_burn"), p1["verification"].get("missed_burn")
            drift = "n/a" if mine is None else (
                "held" if theirs is not None and not mine["approaches"] and not theirs["approaches"] else "BROKEN")
            extra.append(plus)
            print(f"{label:<28} {seed:>4} {p0['total_dv_m_s']:>9.2f} {'yes' if ok0 else 'NO':>3} "
                  f"{p1['total_dv_m_s']:>9.2f} {'yes' if ok1 else 'NO':>3} {plus:>6.1f} "
                  f"{frac[0]:>8.3f}-{frac[1]:<8.3f} {'held' if ko else 'BROKEN':>8} {drift:>6} {wall:>5.1f}", flush=True)
    finite = [x for x in extra if math.isfinite(x)]
    if finite:
        print(f"dv with safety: median {statistics.median(finite):+.1f} % (range {min(finite):+.1f} to "
              f"{max(finite):+.1f} %) over {len(finite)} pairs both feasible")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("a", "b", "all"), default="a")
    ap.add_argument("--objects", type=int, default=20000)
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--planted", type=int, default=6)
    ap.add_argument("--standoff", type=float, default=2.0, help="part (b): km")
    ap.add_argument("--keep-out", type=float, default=1.0, help="part (b): km")
    ap.add_argument("--time-limit", type=float, default=60.0, help="part (b): s per plan")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    if args.part in ("b", "all"):
        cost_of_safety(seeds, args.standoff, args.keep_out, args.time_limit)
        if args.part == "b":
            return 0
    print(f"machine: {platform.machine()} cores={os.cpu_count()} python={platform.python_version()}; "
          f"{args.objects} random objects + {args.planted} planted per plan, threshold 5 km")
    print(f"{'plan':<30} {'seed':>4} {'hours':>6} {'objects':>7} {'band':>6} {'sgp4 M':>6} {'segs':>6} {'fine':>5} {'found':>5} "
          f"{'planted':>7} {'missed':>6} {'max err m':>9} {'screen s':>8} {'obj/s':>7}")
    rows = []
    for k, seed in enumerate(seeds):
        label, make = PLANS[k % len(PLANS)]
        r = one(label, make, seed, args.objects, args.planted)
        rows.append(r)
        print(f"{r['label']:<30} {seed:>4} {r['hours']:>6.1f} {r['objects']:>7} {r['band']:>6} {r['sgp4'] / 1e6:>6.2f} {r['windows']:>6} "
              f"{r['refined']:>5} {r['approaches']:>5} {r['planted']:>7} {len(r['missed']):>6} "
              f"{(r['max_err_m'] if r['max_err_m'] is not None else float('nan')):>9.3f} {r['wall']:>8.1f} "
              f"{r['rate']:>7.0f}", flush=True)
    walls = [r["wall"] for r in rows]
    print(f"screen time median {statistics.median(walls):.1f} s (range {min(walls):.1f}-{max(walls):.1f}); "
          f"planted found {sum(r['planted'] - len(r['missed']) for r in rows)} of {sum(r['planted'] for r in rows)}; "
          f"largest miss-distance error {max((r['max_err_m'] or 0.0) for r in rows):.3f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
