"""The verifier's own missed-burn check, on its own re-propagation.

For every impulse, the state just before it, as plans/verify.py re-propagated it (DOP853 from the
scenario's servicer state), drifts for ``safety.drift_horizon_h`` under scipy's DOP853 (dense
output, rtol 1e-10: metres after a day, against a keep-out of a kilometre) in the scenario's
dynamics (plans/verify.py's dense output); each TLE target comes from SGP4 on its own. Samples
``STEP_S`` apart; a sample interval where the straight-line relative motion less the most two
bodies' relative acceleration can bend it could come inside the keep-out (the screen's bound,
plans/screen.py near_samples) is refined by root-finding on the range rate (plans/approach.py
closest). The planner's check (plans/safety.py) propagates with the compiled RK4 on 120 s samples;
the two agree on a planted approach (test/core/test_drift.py). The filter's samples of every target
come from one SGP4 call (``TleSet``: sgp4's SatrecArray), at the times ``sample_offsets`` says.
"""
from __future__ import annotations

import numpy as np
from sgp4.api import SatrecArray

from msfi_core.astro.frames import teme_to_gcrf_matrix
from msfi_core.plans.approach import closest
from msfi_core.plans.screen import near_samples

STEP_S = 30.0
REFINE_STEP_S = 1.0


class TleSet:
    """TLE targets ({id: astro/targets.py TleTarget}, one mission clock) sampled together:
    ``teme(t)`` -> SGP4's TEME (r, v), arrays (targets, times, 3) in the order of ``ids``, NaN where
    SGP4 fails; one SGP4 call and one UTC conversion for them all."""

    def __init__(self, targets: dict):
        self.ids = list(targets)
        self.targets = targets
        if len({(t.clock.tt1, t.clock.tt2) for t in targets.values()}) > 1:
            raise ValueError("the targets of one TleSet share one mission clock")
        self.clock = next(iter(targets.values())).clock
        self._array = SatrecArray([targets[i].tle.satrec for i in self.ids])

    def teme(self, t):
        u1, u2 = self.clock.utc(np.asarray(t, dtype=float).reshape(-1))
        err, r, v = self._array.sgp4(np.ascontiguousarray(u1, dtype=float), np.ascontiguousarray(u2, dtype=float))
        bad = err != 0
        r[bad] = np.nan
        v[bad] = np.nan
        return r, v


def sample_offsets(horizon_s: float) -> np.ndarray:
    """The filter's sample times after a drift's start: every STEP_S, and the end."""
    return np.unique(np.concatenate([np.arange(0.0, horizon_s, STEP_S), [horizon_s]]))


def drift_approaches(srv, t_i: float, horizon_s: float, targets, keep_out_km: float, tles=None) -> list:
    """[(target id, Approach)] of the drift srv (the servicer's states over [t_i, t_i + horizon_s]
    as a function of a time array -> (r, v): the verifier's DOP853 dense output) inside
    keep_out_km of a target of targets ({id: astro/targets.py TleTarget}), the closest of each pass.
    tles: the TleSet of targets, when the caller keeps one (else one is made here). srv is asked
    first for t_i + sample_offsets(horizon_s), then for the refinement's times."""
    if horizon_s <= 0.0 or not targets:
        return []
    tles = tles if tles is not None else TleSet(targets)
    ts = t_i + sample_offsets(horizon_s)
    rs, vs = srv(ts)
    # the filter's target states: SGP4's TEME turned by one rotation, the drift's middle one (TEME
    # turns against GCRF by ~1e-6 rad in a day: metres, inside the filter's margin); the refinement
    # takes every state exactly
    m = teme_to_gcrf_matrix(*tles.clock.tt(np.array([0.5 * (ts[0] + ts[-1])])))[0]
    rt, vt = (x @ m.T for x in tles.teme(ts))
    near_all = near_samples(rt - rs[None], vt - vs[None], STEP_S, keep_out_km)
    out = []
    for j, tid in enumerate(tles.ids):
        states = targets[tid].states

        def relative(t, states=states):
            a, b = srv(t)
            c, d = states(np.asarray(t, dtype=float))
            return a - c, b - d
        last = None
        for i in np.nonzero(near_all[j])[0]:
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
