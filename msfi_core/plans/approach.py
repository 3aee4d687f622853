"""Closest approaches between the servicer and an object over a time window, found by root-finding
on the range rate (not by sampling alone): the relative state is sampled on a grid, every sign
change of d/dt |r_rel|^2 / 2 = r_rel . v_rel from - to + brackets a local minimum of the distance,
refined by scipy's brentq; the window's ends count as minima too when the range is falling into
the end or rising out of the start.

``relative(t) -> (dr (n, 3) km, dv (n, 3) km/s)`` is the caller's: the plan's dynamics for the
plan's own report (plans/plan.py ``flyby_approach``), DOP853's dense output in the verifier.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq


#: the grid step of a flyby's window (s): a 2 km pass at 15 km/s lasts longer than this
FLYBY_STEP_S = 2.0


@dataclass(frozen=True)
class Approach:
    t_s: float            # time of the closest approach (mission seconds)
    distance_km: float
    speed_km_s: float     # relative speed there
    r_rel_km: tuple       # the servicer minus the object there (km)

    def as_dict(self) -> dict:
        return {"t_s": self.t_s, "distance_km": self.distance_km, "rel_speed_km_s": self.speed_km_s}


def _at(relative, t: float) -> Approach:
    dr, dv = relative(np.array([t]))
    return Approach(float(t), float(np.linalg.norm(dr[0])), float(np.linalg.norm(dv[0])),
                    tuple(float(x) for x in dr[0]))


def flyby_approach(r, v, t_e: float, target_states, window, propagate, step_s: float = FLYBY_STEP_S) -> Approach:
    """The closest approach to a target about its flyby at t_e: the servicer coasting from (r, v) at
    t_e by propagate(r, v, dt array) -> (r, v), the target by target_states(t array) -> (r, v), over
    window = (t_lo, t_hi), a span with no impulse in it."""
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)

    def relative(ts):
        rs, vs = propagate(r, v, np.asarray(ts, dtype=float) - t_e)
        rt, vt = target_states(np.asarray(ts, dtype=float))
        return np.asarray(rs) - np.asarray(rt), np.asarray(vs) - np.asarray(vt)
    return closest(relative, window[0], window[1], step_s)


def minima(relative, t_lo: float, t_hi: float, step_s: float) -> list[Approach]:
    """Every local minimum of the distance in [t_lo, t_hi] (module docstring), in time order. The
    grid step must be short against the relative motion's period (a minimum between two samples
    whose range rate has one sign is missed: callers use seconds around a flyby)."""
    if not t_hi > t_lo:
        return [_at(relative, t_lo)]
    n = max(2, int(math.ceil((t_hi - t_lo) / step_s)) + 1)
    ts = np.linspace(t_lo, t_hi, n)
    dr, dv = relative(ts)
    rate = np.einsum("ij,ij->i", dr, dv)

    def f(t):
        a, b = relative(np.array([t]))
        return float(np.dot(a[0], b[0]))

    out = []
    if rate[0] > 0.0:
        out.append(_at(relative, ts[0]))
    for k in np.nonzero((rate[:-1] < 0.0) & (rate[1:] >= 0.0))[0]:
        t = brentq(f, ts[k], ts[k + 1], xtol=1e-6, rtol=1e-12) if rate[k + 1] > 0.0 else ts[k + 1]
        out.append(_at(relative, t))
    if rate[-1] < 0.0:
        out.append(_at(relative, ts[-1]))
    return out


def closest(relative, t_lo: float, t_hi: float, step_s: float) -> Approach:
    """The closest approach in [t_lo, t_hi] (the least of minima())."""
    return min(minima(relative, t_lo, t_hi, step_s), key=lambda a: a.distance_km)
