"""How much of a population IC repair makes feasible, with and without the angle search
(repair.angle_search), and with the angle search and N decoded over the candidates that have a
feasible angle ("+ decodable", what angle_search now does), side by side: the share of legs that come out feasible and the share of
whole individuals (every leg feasible), on random populations of several seeds.

    python bench/repair_share.py [--population 600] [--seeds 1,2,3]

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

warnings.filterwarnings("ignore", message=".*dubious year.*")


def tle_demo_scenario():
    return builtin_scenario("tle_demo")


def shares(scenario, angle_search: bool, population: int, seed: int, filtered: bool = True):
    sc = scenario.with_overrides(repair={"angle_search": angle_search})
    pb = Problem(sc, method="repair")
    pb.filtered = pb.filtered and filtered          # off: N decodes over every candidate (the old decoding)
    rng = np.random.default_rng(seed)
    perm = np.argsort(rng.random((population, pb.n)), axis=1)
    genes = rng.random((population, pb.n, 5))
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
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    cases = [("example 2, 9 targets", builtin_scenario("paper_example2")), ("TLE demo, 9 targets", tle_demo_scenario())]
    print(f"random populations of {args.population}, seeds {seeds}; median [min, max] over seeds")
    print(f"{'case':<22} {'IC repair':<14} {'legs feasible':>24} {'first legs feasible':>24} {'individuals feasible':>26}")
    fmt = lambda xs: f"{np.median(xs):7.3f} [{min(xs):.3f}, {max(xs):.3f}]"   # noqa: E731
    for name, sc in cases:
        for angle, filtered, label in ((False, False, "paper (gene)"), (True, False, "angle search"),
                                       (True, True, "+ decodable")):
            rows = [shares(sc, angle, args.population, s, filtered) for s in seeds]
            print(f"{name:<22} {label:<14} {fmt([r[0] for r in rows]):>24} {fmt([r[1] for r in rows]):>24} "
                  f"{fmt([r[2] for r in rows]):>26}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
