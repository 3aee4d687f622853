"""The TPC sweep's warm starts, side by side with cold starts, on a converging population.

    . ./env.sh && python bench/sweep.py [--generations G] [--seed S]

Runs the repair GA on example 2 (all 9 targets, population 600) for G generations, keeps the last
population, then evaluates it with warm-started sweeps (the default) and with everything started
cold (``layout.P_WARM`` = 0), alternately, best of 5 each, on both cores. Prints both times, their
ratio, and how closely the two evaluations agree (they must give the same costs).
"""
from __future__ import annotations

import argparse
import platform
import sys
import time
import warnings

import numpy as np

warnings.filterwarnings("ignore", message=".*dubious year.*")

from msfi_core.model import layout  # noqa: E402
from msfi_core.model.problem import Problem  # noqa: E402
from msfi_core.model.scenario import builtin_scenario  # noqa: E402
from populations import last_population  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    sc = builtin_scenario("paper_example2").with_overrides(
        optimizer=dict(population=600, generations=args.generations))
    pb = Problem(sc, method="repair")
    perm, genes = last_population(pb, sc.optimizer, args.seed)
    best = {1.0: np.inf, 0.0: np.inf}
    result = {}
    for _ in range(5):
        for warm in (1.0, 0.0):
            pb.prm[layout.P_WARM] = warm
            t0 = time.perf_counter()
            result[warm] = pb.evaluate(perm, genes, detail=True)
            best[warm] = min(best[warm], time.perf_counter() - t0)
    w, c = result[1.0], result[0.0]
    rel = np.abs(w.cost - c.cost) / np.maximum(1e-9, np.abs(c.cost))
    print(f"machine: {platform.machine()} python={platform.python_version()}; example 2, 9 targets, "
          f"population 600 after {args.generations} generations (seed {args.seed}): "
          f"{int(w.details.repaired.sum())} of {w.details.repaired.size} legs swept")
    print(f"  warm-started sweep {best[1.0] * 1000:7.1f} ms per evaluation")
    print(f"  cold-started sweep {best[0.0] * 1000:7.1f} ms per evaluation")
    print(f"  costs agree to {rel.max():.1e} relative; feasible flags identical: "
          f"{bool(np.array_equal(w.feasible, c.feasible))}")
    print(f"sweep_warm_ms={best[1.0] * 1000:.1f} sweep_cold_ms={best[0.0] * 1000:.1f} "
          f"ratio={best[0.0] / best[1.0]:.3f} max_rel_cost_diff={rel.max():.1e}")


if __name__ == "__main__":
    sys.exit(main())
