"""The verifier's own missed-burn check (issue 20, item 4), on its own re-propagation.

For every impulse, the state just before it, as plans/verify.py re-propagated it (DOP853 from the
scenario's servicer state), drifts for ``safety.drift_horizon_h`` under scipy's DOP853 (dense
output, rtol 1e-10: metres after a day, against a keep-out of a kilometre) in the scenario's
dynamics; each TLE target comes from SGP4 on its own. Samples ``STEP_S`` apart; a sample interval
where the straight-line relative motion less the most two bodies' relative acceleration can bend it
(a_max tau^2 / 2) could come inside the keep-out is refined by root-finding on the range rate
(plans/approach.py closest). The planner's check (plans/safety.py) propagates with the compiled
RK4 and screens with its own filters; the two agree on a planted approach (test/core/test_drift.py).
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from msfi_core.astro.frames import teme_to_gcrf_matrix
from msfi_core.plans.approach import closest

STEP_S = 30.0
A_MAX_KM_S2 = 2 * 0.0098          # bounds the relative acceleration of two bodies above the Earth
REFINE_STEP_S = 1.0


def _dense(y, t0, t1, rhs):
    sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-10, atol=1e-10, dense_output=True)
    if not sol.success:
        raise RuntimeError(f"DOP853 failed from {t0} to {t1}: {sol.message}")
    return lambda ts: (lambda out: (out[:, :3], out[:, 3:]))(sol.sol(np.asarray(ts, dtype=float)).T)


def drift_approaches(y, t_i: float, horizon_s: float, targets, keep_out_km: float, rhs) -> list:
    """[(target id, Approach)] of the drift from state y at t_i over horizon_s inside keep_out_km of
    a target of targets ({id: astro/targets.py TleTarget}), the closest of each pass."""
    if horizon_s <= 0.0 or not targets:
        return []
    srv = _dense(np.asarray(y, dtype=float), t_i, t_i + horizon_s, rhs)
    ts = np.unique(np.concatenate([np.arange(t_i, t_i + horizon_s, STEP_S), [t_i + horizon_s]]))
    rs, vs = srv(ts)
    # the filter's target states: SGP4's TEME turned by one rotation, the drift's middle one (TEME
    # turns against GCRF by ~1e-6 rad in a day: metres, inside the filter's margin); the refinement
    # takes every state exactly
    mid = 0.5 * (ts[0] + ts[-1])
    out = []
    for tid, target in targets.items():
        states = target.states
        m = teme_to_gcrf_matrix(*target.clock.tt(np.array([mid])))[0]
        rt, vt = (x @ m.T for x in target.teme_states(ts))
        dr, dv = rt - rs, vt - vs
        w2 = np.maximum(np.einsum("ij,ij->i", dv, dv), 1e-30)
        tau = np.clip(-np.einsum("ij,ij->i", dr, dv) / w2, -STEP_S, STEP_S)
        least = np.linalg.norm(dr + dv * tau[:, None], axis=1) - 0.5 * A_MAX_KM_S2 * STEP_S ** 2
        near = np.nonzero(np.nan_to_num(least, nan=-np.inf) < keep_out_km)[0]

        def relative(t, states=states):
            a, b = srv(t)
            c, d = states(np.asarray(t, dtype=float))
            return a - c, b - d
        last = None
        for i in near:
            lo, hi = ts[max(0, i - 1)], ts[min(ts.size - 1, i + 1)]
            a = closest(relative, lo, hi, REFINE_STEP_S)
            if a.distance_km >= keep_out_km:
                continue
            if last is not None and a.t_s - last[1].t_s < 60.0:      # the same pass
                if a.distance_km < last[1].distance_km:
                    out[-1] = last = (tid, a)
                continue
            out.append((tid, a))
            last = (tid, a)
    return out
