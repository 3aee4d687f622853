"""The TPC repair's t1 search: the paper's even sweep beside a coarse sweep refined by parabolic steps.

    . ./env.sh && python bench/t1_search.py [--seeds N] [--generations G] [--searches 89:0,12:6]

A search is ``samples:refine`` (``repair.t1_samples``, ``repair.t1_refine``; refine 0: the sweep
alone). Two measurements, one table each:

1. Legs. The GA (HEGA with repair, example 2, all 9 targets, population 600, seed 1) runs for 100
   generations; its last population is evaluated with each search. The first leg of every
   individual starts from the same state under every search, so its cost (fuel + penalty) compares
   the searches leg for leg: how many first legs each search makes cheaper or dearer than the
   first search, among those the first search flies without a penalty; and the time of one
   evaluation of the population (best of 5, both cores).
2. Whole runs. HEGA with repair at the paper's budget (600 x 700 unless --generations) on example
   2, all 9 targets, seeds 1..N, one run at a time on both cores: wall time, dv of the plan found,
   whether it is feasible and verified independently (msfi verify's DOP853 check); median and
   range over the seeds.
The paper's repair (gene's angle) is used, as in bench/paper_tables.py.
"""
from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
import warnings

import numpy as np

warnings.filterwarnings("ignore", message=".*dubious year.*")

from msfi_core.model import layout  # noqa: E402
from msfi_core.model.problem import Problem  # noqa: E402
from msfi_core.model.scenario import builtin_scenario  # noqa: E402
from msfi_core.plans.plan import build_plan  # noqa: E402
from msfi_core.plans.verify import verify_plan  # noqa: E402
from msfi_core.search.hega import run as run_ga  # noqa: E402
from populations import last_population  # noqa: E402


def scenario(search, population, generations):
    n, k = search
    return builtin_scenario("paper_example2").with_overrides(
        repair=dict(t1_samples=n, t1_refine=k), optimizer=dict(population=population, generations=generations))


def first_leg_cost(pb, ev):
    d = ev.details
    dv = np.linalg.norm(d.dv1[:, 0], axis=1) + np.linalg.norm(d.dv2[:, 0], axis=1)
    return pb.fuel(dv) + d.pen[:, 0]


def legs_table(searches):
    sc = scenario(searches[0], 600, 100)
    pb = Problem(sc, method="repair")
    perm, genes = last_population(pb, sc.optimizer, 1)
    rows = []
    ref = None
    for n, k in searches:
        pb.prm[layout.P_NT1], pb.prm[layout.P_T1REFINE] = n, k
        best = np.inf
        for _ in range(5):
            t0 = time.perf_counter()
            ev = pb.evaluate(perm, genes, detail=True)
            best = min(best, time.perf_counter() - t0)
        cost = first_leg_cost(pb, ev)
        if ref is None:
            ref = (cost, ev.details.repaired[:, 0] & (ev.details.pen[:, 0] == 0.0))
        c0, clean = ref
        d = (cost[clean] - c0[clean]) / c0[clean]
        rows.append((f"{n}:{k}", best * 1000.0, int(clean.sum()), int((d < -1e-9).sum()), int((d > 1e-9).sum()),
                     100.0 * d.min(), 100.0 * d.max(), int((ev.details.pen[:, 0][clean] == 0.0).sum())))
    print(f"\n1. Legs: example 2, 9 targets, the last population of 100 generations (seed 1), first legs "
          f"flown without penalty by {searches[0][0]}:{searches[0][1]}")
    print("| search | ms per evaluation | first legs | cheaper | dearer | largest saving % | largest loss % | "
          "still without penalty |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r[0]} | {r[1]:.1f} | {r[2]} | {r[3]} | {r[4]} | {-r[5]:.3f} | {max(0.0, r[6]):.3f} | {r[7]} |")


def runs_table(searches, seeds, generations):
    print(f"\n2. Whole runs: HEGA with repair, example 2, 9 targets, 600 x {generations}, both cores, "
          f"seeds 1..{seeds}")
    print("| search | wall s: median (range) | dv m/s per seed | dv median | feasible | verified |")
    print("| --- | --- | --- | --- | --- | --- |")
    for n, k in searches:
        sc = scenario((n, k), 600, generations)
        walls, dvs, feas, ver = [], [], 0, 0
        for seed in range(1, seeds + 1):
            pb = Problem(sc, method="repair")
            t0 = time.perf_counter()
            res = run_ga(pb, sc.optimizer, seed)
            walls.append(time.perf_counter() - t0)
            plan = build_plan(pb, res.perm, res.genes, method="repair", seed=seed,
                              stats={"first_feasible_generation": res.first_feasible_generation})
            dvs.append(plan["total_dv_m_s"])
            feas += bool(plan["feasible"])
            ver += bool(verify_plan(sc, plan)["ok"])
        print(f"| {n}:{k} | {statistics.median(walls):.1f} ({min(walls):.1f}-{max(walls):.1f}) | "
              f"{', '.join(f'{x:.2f}' for x in dvs)} | {statistics.median(dvs):.2f} | {feas}/{seeds} | "
              f"{ver}/{seeds} |", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--generations", type=int, default=700)
    ap.add_argument("--searches", default="89:0,12:6", help="samples:refine, comma-separated; the first is "
                    "the reference")
    ap.add_argument("--skip-runs", action="store_true", help="only the leg table")
    args = ap.parse_args(argv)
    searches = [tuple(int(v) for v in s.split(":")) for s in args.searches.split(",")]
    print(f"machine: {platform.machine()}, python {platform.python_version()}")
    legs_table(searches)
    if not args.skip_runs:
        runs_table(searches, args.seeds, args.generations)


if __name__ == "__main__":
    sys.exit(main())
