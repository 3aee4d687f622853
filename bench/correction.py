"""The J2 correction's speed (plans/correct.py): every candidate plan the search hands to the
correction (its plan and its alternatives), corrected twice in one run:

- **now**: the code's Jacobians (``_fd_states``): every leg of a chain in one parallel call, and a
  stepped impulse flown only from that impulse on, from the leg's state just before it;
- **before**: the chain's Newton loop and Jacobians as they were up to 8e23870, kept here as the
  baseline: each leg's impulse columns in a call of their own from the leg's start, its
  start-velocity columns one serial call each, and a Jacobian at every iterate, the converged
  last one too. (Residuals alone are flown one call per chain in both.)

Both must give the same corrected plans to the bit (the columns are the same flights); the table
gives, per catalogue, the candidates' correction time, median and range over the seeds' candidates,
and the total.

    . ./env.sh && python bench/correction.py [--catalogues 3,9,14] [--extra tle] [--seeds 1,2]
                                            [--search-s 30] [--json OUT]

The candidates come from one search per catalogue and seed with the scenario's defaults otherwise
(memetic, j2 for TLE targets) and a time limit of --search-s: recorded once, the same candidates
are corrected in both columns. The kernels are compiled
or loaded by a small correction before the table.
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from catalogue_gen import REGIMES, catalogue  # noqa: E402

from msfi_core import pipeline  # noqa: E402
from msfi_core.model.scenario import builtin_scenario, scenario_from_dict  # noqa: E402
from msfi_core.plans import correct  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")


def whole_leg_states(starts, times, xs, pole, lam, w, start_cols):
    """The baseline: _fd_states's results with every column flown from its leg's start, a call per
    leg for the impulse columns and one per start-velocity column (the code before)."""
    n = xs.shape[0]
    end, imp, vel = np.empty((n, 6)), np.empty((n, 6, 6)), np.zeros((n, 3, 6))
    for k in range(n):
        rows = np.repeat(xs[k][None], 7, axis=0)
        rows[1:] += np.eye(6) * correct.EPS_KM_S
        out = correct._fly(np.ascontiguousarray(starts[k]), *times[k], rows, pole, lam, w)
        end[k], imp[k] = out[0], out[1:]
        if start_cols[k]:
            for q in range(3):
                yp = np.array(starts[k], dtype=float)
                yp[3 + q] += correct.EPS_KM_S
                vel[k, q] = correct._fly(yp, *times[k], xs[k][None], pole, lam, w)[0]
    return end, imp, vel


def solve_every_iterate(self, z, lam):
    """The baseline's chain solve: a Jacobian at every iterate (plans/correct.py _Chain.solve before)."""
    for it in range(correct.MAX_ITER + 1):
        f, jm = self.residual(z, lam, jac=True)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(jm))):
            return z, False, it
        if np.linalg.norm(f, np.inf) < correct.CHAIN_TOL:
            return z, True, it
        if it == correct.MAX_ITER:
            break
        try:
            step = np.linalg.lstsq(jm, -f, rcond=None)[0]
        except np.linalg.LinAlgError:
            return z, False, it
        size = float(np.linalg.norm(step))
        if size > correct.CHAIN_TRUST:
            step *= correct.CHAIN_TRUST / size
        a, f_norm = 1.0, float(np.linalg.norm(f))
        while a >= 1.0 / 64.0:
            if np.linalg.norm(self.residual(z + a * step, lam)) < f_norm:
                break
            a /= 2.0
        else:
            return z, False, it
        z = z + a * step
    return z, False, correct.MAX_ITER


BEFORE = (whole_leg_states, solve_every_iterate)


def candidates(sc) -> list:
    """The (plan, sun_at) pairs the pipeline corrects for this scenario."""
    got = []
    original = pipeline.correct_plan

    def record(scenario, plan, sun_at=None, deadline=None):
        got.append((copy.deepcopy(plan), sun_at))
        return original(scenario, plan, sun_at=sun_at, deadline=deadline)

    pipeline.correct_plan = record
    try:
        pipeline.optimize(sc, verify=False)
    finally:
        pipeline.correct_plan = original
    return got


def timed(sc, plan, sun_at, before: bool) -> tuple[float, dict]:
    """The candidate corrected (its time, the plan) by the code, or with before the baseline."""
    saved = correct._fd_states, correct._Chain.solve
    if before:
        correct._fd_states, correct._Chain.solve = BEFORE
    try:
        t0 = time.perf_counter()
        out = correct.correct_plan(sc, copy.deepcopy(plan), sun_at=sun_at)
        return time.perf_counter() - t0, out
    finally:
        correct._fd_states, correct._Chain.solve = saved


def impulses(plan) -> list:
    return [i["dv_m_s"] for leg in plan["legs"] for i in leg["impulses"]]


def scenario(key, seed, search_s):
    if key == "tle":
        sc, label = builtin_scenario("tle_demo"), "TLE demo (main job)"
    else:
        sc, label = scenario_from_dict(catalogue(int(key))), f"{key}: {REGIMES[int(key)][0]}"
    return sc.with_overrides(optimizer={"seed": seed, "time_limit_s": search_s}), label


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--catalogues", default="3,9,14", help="bench/catalogue_gen.py indices")
    ap.add_argument("--extra", default="tle", help="tle: the TLE demo too ('' for none)")
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--search-s", type=float, default=30.0, help="time limit of the search that makes the candidates")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    keys = [k for k in args.catalogues.split(",") if k] + [k for k in args.extra.split(",") if k]
    seeds = [int(s) for s in args.seeds.split(",")]
    warm, _ = scenario("tle", 1, 10.0)
    for plan, sun_at in candidates(warm)[:1]:
        timed(warm, plan, sun_at, False)
        timed(warm, plan, sun_at, True)
    print(f"# {os.cpu_count()} cores; numba CPU {os.environ.get('NUMBA_CPU_NAME', 'host')}; "
          f"search {args.search_s:g} s per catalogue and seed, seeds {args.seeds}")
    print(f"{'catalogue':<28} {'cands':>5} {'legs':>4} | {'before s med (min-max)':>24} {'total':>7} | "
          f"{'now s med (min-max)':>22} {'total':>7} | {'speed-up':>8} | same")
    rows = []
    for key in keys:
        t_before, t_now, same, legs, label = [], [], True, [], key
        for seed in seeds:
            sc, label = scenario(key, seed, args.search_s)
            for plan, sun_at in candidates(sc):
                legs.append(len(plan["legs"]))
                tb, ob = timed(sc, plan, sun_at, True)
                tn, on = timed(sc, plan, sun_at, False)
                t_before.append(tb)
                t_now.append(tn)
                same = same and impulses(ob) == impulses(on) and ob["total_dv_m_s"] == on["total_dv_m_s"]
        row = {"catalogue": label, "candidates": len(t_now), "legs_median": statistics.median(legs),
               "before_s": t_before, "now_s": t_now, "same": same}
        rows.append(row)
        print(f"{label[:28]:<28} {len(t_now):>5} {statistics.median(legs):>4.0f} | "
              f"{statistics.median(t_before):>8.2f} ({min(t_before):.2f}-{max(t_before):.2f}){'':>4} "
              f"{sum(t_before):>7.1f} | {statistics.median(t_now):>8.2f} ({min(t_now):.2f}-{max(t_now):.2f}){'':>2} "
              f"{sum(t_now):>7.1f} | {sum(t_before) / sum(t_now):>7.2f}x | {'yes' if same else 'NO'}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0 if all(r["same"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
