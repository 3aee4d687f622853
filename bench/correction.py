"""The J2 correction's speed (plans/correct.py): every candidate plan the search hands to the
correction (its plan and its alternatives), corrected twice in one run:

- **now**: the code's Jacobians (``_fd_states``): every leg of a chain in one parallel call, and a
  stepped impulse flown only from that impulse on, from the leg's state just before it;
- **before**: the chain's Newton loop, residual and Jacobians, and the per-leg modes' Jacobian, as
  they were at 8e23870, kept here as the baseline: each leg a call of its own, its impulse columns
  flown from the leg's start, its start-velocity columns and each active constraint's columns one
  serial call each, and a Jacobian at every iterate, the converged last one too.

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
from msfi_core.plans import correct, shooting  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")


# ---- the baseline: plans/correct.py's chain and per-leg Jacobian as they were at 8e23870 ---------------
_fly, EPS = shooting.fly, shooting.EPS_KM_S


def whole_leg_states(starts, times, xs, pole, lam, w, start_cols):
    """The per-leg modes' Jacobian before: the leg and its six stepped impulses in one call, each
    from the leg's start."""
    rows = np.repeat(xs[0][None], 7, axis=0)
    rows[1:] += np.eye(6) * EPS
    out = _fly(np.ascontiguousarray(starts[0]), *times[0], rows, pole, lam, w)
    return shooting.Stepped(out[:1], None, out[None, 1:], None, None, None)


def _g_active_flown(self, k, y0, xk, lam):
    lg = self.legs[k]
    end, mid = _fly(np.ascontiguousarray(y0), *lg.times, xk[None], self.pole, lam, self.w, after=True)
    values = correct._measure(lg, xk, end[0], mid[0])
    out = []
    for kk, name in self.active:
        if kk != k:
            continue
        margin, weight = shooting.ACTIVE[name]
        sense = 1.0 if correct.BY_NAME[name].sense == "min" else -1.0
        out.append((values[name] - (correct.limit(name, self.constraints) + sense * margin)) * weight)
    return np.array(out)


def _active_rows_flown(self, x, u, lam, f, jm):
    row = 3 * self.n + self.nu
    for k in sorted({kk for kk, _ in self.active}):
        y0 = self.start(k, u)
        g = _g_active_flown(self, k, y0, x[k], lam)
        f[row:row + g.size] = g
        if jm is not None:
            for q in range(6):
                xp = x[k].copy()
                xp[q] += EPS
                jm[row:row + g.size, 6 * k + q] = (_g_active_flown(self, k, y0, xp, lam) - g) / EPS
            if k > 0:
                for q in range(3):
                    yp = y0.copy()
                    yp[3 + q] += EPS
                    jm[row:row + g.size, self.nx + 3 * (k - 1) + q] = \
                        (_g_active_flown(self, k, yp, x[k], lam) - g) / EPS * self.scale
        row += g.size


def _leg_jacobian(self, k, y0, xk, lam, jm):
    n, nx, scale, lg = self.n, self.nx, self.scale, self.legs[k]
    xs = np.repeat(xk[None], 7, axis=0)
    xs[1:] += np.eye(6) * EPS
    out = _fly(y0, *lg.times, xs, self.pole, lam, self.w)
    end = out[0]
    a = ((out[1:] - end) / EPS).T
    jm[3 * k:3 * k + 3, 6 * k:6 * k + 6] = a[:3]
    if k < n - 1:
        jm[3 * n + 3 * k:3 * n + 3 * k + 3, 6 * k:6 * k + 6] = a[3:]
    if k > 0:
        cols = slice(nx + 3 * (k - 1), nx + 3 * k)
        b = np.empty((6, 3))
        for q in range(3):
            yp = y0.copy()
            yp[3 + q] += EPS
            b[:, q] = (_fly(yp, *lg.times, xk[None], self.pole, lam, self.w)[0] - end) / EPS * scale
        jm[3 * k:3 * k + 3, cols] = b[:3]
        if k < n - 1:
            jm[3 * n + 3 * k:3 * n + 3 * k + 3, cols] = b[3:]
        jm[3 * n + 3 * (k - 1):3 * n + 3 * k, cols] -= np.eye(3) * scale
    return end


def residual_leg_by_leg(self, z, lam, jac=False):
    """The chain's residual before: each leg, each start-velocity column and each active
    constraint's column a call of its own, every column flown from its leg's start."""
    n, nu = self.n, self.nu
    x, u = self.unpack(z)
    f = np.zeros(3 * n + nu + len(self.active))
    jm = np.zeros((f.size, self.nx + nu)) if jac else None
    _active_rows_flown(self, x, u, lam, f, jm)
    for k, lg in enumerate(self.legs):
        y0 = np.ascontiguousarray(self.start(k, u))
        if jac:
            end = _leg_jacobian(self, k, y0, x[k], lam, jm)
        else:
            end = _fly(y0, *lg.times, x[k][None], self.pole, lam, self.w)[0]
        f[3 * k:3 * k + 3] = end[:3] - lg.r_t
        if k < n - 1:
            f[3 * n + 3 * k:3 * n + 3 * k + 3] = end[3:] - u[k]
    return (f * self.wts, jm * self.wts[:, None]) if jac else f * self.wts


def solve_every_iterate(self, z, lam):
    """The baseline's chain solve: a Jacobian at every iterate (plans/correct.py _Chain.solve before)."""
    for it in range(shooting.MAX_ITER + 1):
        f, jm = self.residual(z, lam, jac=True)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(jm))):
            return z, False, it
        if np.linalg.norm(f, np.inf) < correct.CHAIN_TOL:
            return z, True, it
        if it == shooting.MAX_ITER:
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
    return z, False, shooting.MAX_ITER


BEFORE = (whole_leg_states, solve_every_iterate, residual_leg_by_leg)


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
    saved = shooting.fd_states, correct._Chain.solve, correct._Chain.residual
    if before:
        shooting.fd_states, correct._Chain.solve, correct._Chain.residual = BEFORE
    try:
        t0 = time.perf_counter()
        out = correct.correct_plan(sc, copy.deepcopy(plan), sun_at=sun_at)
        return time.perf_counter() - t0, out
    finally:
        shooting.fd_states, correct._Chain.solve, correct._Chain.residual = saved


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
