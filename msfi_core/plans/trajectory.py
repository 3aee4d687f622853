"""The servicer's trajectory along a plan, sampled in time (two-body coasts between impulses).

Used for reports and for the ROS node's published path. (Verification does not use this: it
re-propagates independently with DOP853.)
"""
from __future__ import annotations

import numpy as np

from msfi_core.astro import kepler


def impulse_events(plan: dict):
    """(t_s, dv km/s) of every impulse of the plan, in time order."""
    ev = [(float(i["t_s"]), np.asarray(i["dv_m_s"], dtype=float) / 1000.0)
          for leg in plan["legs"] for i in leg["impulses"]]
    return sorted(ev, key=lambda e: e[0])


def sample_plan(r0, v0, plan: dict, step_s: float = 60.0):
    """Times (s), positions (km) and velocities (km/s) every step_s from 0 to the last flyby,
    plus every impulse time (state after the impulse) and every flyby time."""
    if step_s <= 0:
        raise ValueError("step_s must be positive")
    end = max([float(leg["flyby_s"]) for leg in plan["legs"]], default=0.0)
    flybys = [float(leg["flyby_s"]) for leg in plan["legs"]]
    r = np.asarray(r0, dtype=float)
    v = np.asarray(v0, dtype=float)
    t = 0.0
    ts, rs, vs = [], [], []
    for t_imp, dv in impulse_events(plan) + [(end, None)]:
        grid = np.arange(t, t_imp, step_s)
        extra = [f for f in flybys if t <= f < t_imp]
        times = np.unique(np.concatenate([grid, extra]))
        if times.size:
            rr, vv = kepler.propagate(r, v, times - t)
            ts.append(times)
            rs.append(rr.reshape(-1, 3))
            vs.append(vv.reshape(-1, 3))
        if t_imp > t:
            r, v = kepler.propagate(r, v, t_imp - t)
        t = t_imp
        if dv is not None:
            v = v + dv
    ts.append(np.array([end]))
    rs.append(r[None])
    vs.append(v[None])
    return np.concatenate(ts), np.concatenate(rs), np.concatenate(vs)
