"""Safety benchmarks (issue 20). Part (a), screening speed and correctness:

    . ./env.sh && python bench/safety.py [--objects 20000] [--seeds 1,2,3] [--planted 6]

For each seed: a plan (the equatorial and the SSO generated catalogues of bench/catalogue_gen.py, and
the TLE demo, in turn; memetic at 60 s, j2) is screened against a seeded catalogue of N random LEO
objects (bench/screen_cases.py) with `planted` objects fitted to pass 1-5 km from its trajectory
at chosen times. Reported side by side: objects per second of the whole screen (one process),
how many survive each filter, every planted approach found or not, and its miss distance against a
brute-force search of the planted object over the whole plan (1 s samples, then 1 ms around each
local minimum): goal within 10 m, the screen in <= 20 s on 2 cores. Part (b), the cost of safety
(standoff, keep-out, missed-burn drift), waits for those to be built.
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
            "band": res["after_band"], "windows": res["windows"], "refined": res["refined"],
            "approaches": len(res["approaches"]), "planted": len(errs) + len(missed), "missed": missed,
            "max_err_m": max(errs) if errs else None, "wall": wall, "rate": len(cat) / wall}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=20000)
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--planted", type=int, default=6)
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    print(f"machine: {platform.machine()} cores={os.cpu_count()} python={platform.python_version()}; "
          f"{args.objects} random objects + {args.planted} planted per plan, threshold 5 km")
    print(f"{'plan':<30} {'seed':>4} {'hours':>6} {'objects':>7} {'band':>6} {'segs':>6} {'fine':>5} {'found':>5} "
          f"{'planted':>7} {'missed':>6} {'max err m':>9} {'screen s':>8} {'obj/s':>7}")
    rows = []
    for k, seed in enumerate(seeds):
        label, make = PLANS[k % len(PLANS)]
        r = one(label, make, seed, args.objects, args.planted)
        rows.append(r)
        print(f"{r['label']:<30} {seed:>4} {r['hours']:>6.1f} {r['objects']:>7} {r['band']:>6} {r['windows']:>6} "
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
