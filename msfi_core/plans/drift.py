"""The verifier's own missed-burn check (issue 20, item 4), on its own re-propagation.

For every impulse, the state just before it, as plans/verify.py re-propagated it (DOP853 from the
scenario's servicer state), drifts for ``safety.drift_horizon_h`` under scipy's DOP853 (dense
output, rtol 1e-10: metres after a day, against a keep-out of a kilometre) in the scenario's
dynamics (plans/verify.py's dense output); each TLE target comes from SGP4 on its own. Samples
``STEP_S`` apart; a sample interval where the straight-line relative motion less the most two
bodies' relative acceleration can bend it could come inside the keep-out (the screen's bound,
plans/screen.py near_samples) is refined by root-finding on the range rate (plans/approach.py
closest). The planner's check (plans/safety.py) propagates with the compiled RK4 on 120 s samples;
the two agree on a planted approach (test/core/test_drift.py).
"""
from __future__ import annotations

import numpy as np
from msfi_core.astro.frames import teme_to_gcrf_matrix
from msfi_core.plans.approach import closest
from msfi_core.plans.screen import near_samples

STEP_S = 30.0
REFINE_STEP_S = 1.0


def drift_approaches(srv, t_i: float, horizon_s: float, targets, keep_out_km: float) -> list:
    """[(target id, Approach)] of the drift srv (the servicer's states over [t_i, t_i + horizon_s]
    as a function of a time array -> (r, v): the verifier's DOP853 dense output) inside
    keep_out_km of a target of targets ({id: astro/targets.py TleTarget}), the closest of each pass."""
    if horizon_s <= 0.0 or not targets:
        return []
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
        near = np.nonzero(near_samples(rt - rs, vt - vs, STEP_S, keep_out_km))[0]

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
