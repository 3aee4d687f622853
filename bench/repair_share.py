"""How much of a population IC repair makes feasible, with and without the angle search
(repair.angle_search), and with the angle search and N decoded over the candidates that have a
feasible angle ("+ decodable", what angle_search now does), side by side: the share of legs that come out feasible and the share of
whole individuals (every leg feasible), on random populations of several seeds, and on late
populations: the last population of the paper's GA (HEGA with the paper's repair) after
--late generations from each seed, evaluated again under each setting.

    python bench/repair_share.py [--population 600] [--seeds 1,2,3] [--late 100]

Cases: example 2 (9 two-body targets) and the TLE demo scenario (the same targets as SGP4 TLEs,
as msfi-demo publishes them to the node). Prints one row per case and setting: median and range
over the seeds.
"""
from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from msfi_core.model import legs  # noqa: E402
from msfi_core.model.problem import Problem  # noqa: E402
from msfi_core.model.scenario import builtin_scenario  # noqa: E402
from populations import last_population  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")


def tle_demo_scenario():
    return builtin_scenario("tle_demo")


def random_population(scenario, population: int, seed: int):
    n = len(scenario.targets)
    rng = np.random.default_rng(seed)
    return np.argsort(rng.random((population, n)), axis=1), rng.random((population, n, 5))


def late_population(scenario, population: int, seed: int, generations: int):
    """The last population the paper's GA evaluates in `generations` generations from `seed`."""
    sc = scenario.with_overrides(repair={"angle_search": False},
                                 optimizer={"population": population, "generations": generations})
    return last_population(Problem(sc, method="repair"), sc.optimizer, seed)


def shares(scenario, angle_search: bool, population, filtered: bool = True):
    sc = scenario.with_overrides(repair={"angle_search": angle_search})
    pb = Problem(sc, method="repair")
    pb.filtered = pb.filtered and filtered          # off: N decodes over every candidate (the old decoding)
    perm, genes = population
    ev = pb.evaluate(perm, genes, detail=True)
    d = ev.details
    flown = d.status != legs.LEG_SKIPPED
    leg_ok = flown & (d.pen == 0.0)
    first = float(np.mean(d.pen[:, 0] == 0.0))
    return float(leg_ok.sum() / max(1, flown.sum())), first, float(ev.feasible.mean())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=600)
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--late", type=int, default=100, help="generations of the paper's GA before the late "
                    "population (0: random populations only)")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    cases = [("example 2, 9 targets", builtin_scenario("paper_example2")), ("TLE demo, 9 targets", tle_demo_scenario())]
    kinds = [("random", lambda sc, s: random_population(sc, args.population, s))]
    if args.late > 0:
        kinds.append((f"late ({args.late} gen.)", lambda sc, s: late_population(sc, args.population, s, args.late)))
    print(f"populations of {args.population}, seeds {seeds}; median [min, max] over seeds")
    print(f"{'case':<22} {'population':<16} {'IC repair':<14} {'legs feasible':>24} {'first legs feasible':>24} "
          f"{'individuals feasible':>26}")
    fmt = lambda xs: f"{np.median(xs):7.3f} [{min(xs):.3f}, {max(xs):.3f}]"   # noqa: E731
    for name, sc in cases:
        for kind, make in kinds:
            pops = [make(sc, s) for s in seeds]
            for angle, filtered, label in ((False, False, "paper (gene)"), (True, False, "angle search"),
                                           (True, True, "+ decodable")):
                rows = [shares(sc, angle, pop, filtered) for pop in pops]
                print(f"{name:<22} {kind:<16} {label:<14} {fmt([r[0] for r in rows]):>24} "
                      f"{fmt([r[1] for r in rows]):>24} {fmt([r[2] for r in rows]):>26}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
