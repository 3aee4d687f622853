"""The servicer's trajectory along a plan, sampled in time, in the plan's dynamics model: two-body
coasts between impulses (astro/kepler.py), or, for a j2 plan, two-body + J2 (astro/j2.py) leg by
leg from each leg's start (the previous flyby's position and the servicer's velocity there, as the
verifier flies it), so the path passes through every target.

Used for reports and for the ROS node's published path. (Verification does not use this: it
re-propagates independently with DOP853.)
"""
from __future__ import annotations

import numpy as np

from msfi_core.astro import dynamics, j2, kepler
from msfi_core.astro.timescales import MissionClock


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
    model = dynamics.model((plan.get("dynamics") or {}).get("model") or dynamics.TWO_BODY.name)
    if model.corrected:
        return _sample_corrected(model, r0, v0, plan, step_s)
    end = max([float(leg["flyby_s"]) for leg in plan["legs"]], default=0.0)
    flybys = [float(leg["flyby_s"]) for leg in plan["legs"]]
    r = np.asarray(r0, dtype=float)
    v = np.asarray(v0, dtype=float)
    t = 0.0
    pieces = _Pieces()
    for t_imp, dv in impulse_events(plan) + [(end, None)]:
        grid = np.arange(t, t_imp, step_s)
        extra = [f for f in flybys if t <= f < t_imp]
        times = np.unique(np.concatenate([grid, extra]))
        if times.size:
            rr, vv = kepler.propagate(r, v, times - t)
            pieces.add(times, rr.reshape(-1, 3), vv.reshape(-1, 3))
        if t_imp > t:
            r, v = kepler.propagate(r, v, t_imp - t)
        t = t_imp
        if dv is not None:
            v = v + dv
    pieces.add(np.array([end]), r[None], v[None])
    return pieces.stacked()


class _Pieces:
    """Samples gathered piece by piece."""

    def __init__(self):
        self.t, self.r, self.v = [], [], []

    def add(self, t, r, v):
        self.t.append(t)
        self.r.append(r)
        self.v.append(v)

    def stacked(self):
        """The pieces as arrays, each time once (a flyby's first sample: the leg's arrival)."""
        t_all = np.concatenate(self.t)
        _, first = np.unique(t_all, return_index=True)
        return t_all[first], np.concatenate(self.r)[first], np.concatenate(self.v)[first]


def _sample_corrected(model, r0, v0, plan: dict, step_s: float):
    """Samples of a corrected plan: each leg flown in the model from its start, each next leg from
    the flyby state the plan records (as the verifier chains them)."""
    pole = j2.pole_at(MissionClock.from_iso(plan["epoch"])) if model.needs_pole else None
    r, v = np.asarray(r0, dtype=float), np.asarray(v0, dtype=float)
    pieces = _Pieces()
    for leg in plan["legs"]:
        t = float(leg["t_start_s"])
        events = [(float(i["t_s"]), np.asarray(i["dv_m_s"], dtype=float) / 1000.0) for i in leg["impulses"]]
        for t_next, dv in events + [(float(leg["flyby_s"]), None)]:
            times, rr, vv = coast_samples(model, r, v, t, t_next - t, step_s, pole)
            pieces.add(times[:-1], rr[:-1], vv[:-1])
            r, v = rr[-1], vv[-1]
            t = t_next
            if dv is not None:
                v = v + dv
        pieces.add(np.array([t]), r[None], v[None])
        fb = leg["flyby"]
        r, v = np.asarray(fb["r_km"], dtype=float), np.asarray(fb["v_servicer_km_s"], dtype=float)
    if not pieces.t:
        return np.zeros(1), np.asarray(r0, float)[None], np.asarray(v0, float)[None]
    return pieces.stacked()


def pre_impulse_states(r0, v0, plan: dict):
    """[(leg 1-based, impulse 1-based, t_s, r km, v km/s)]: the servicer's state just before each
    impulse of the plan, each leg flown in the plan's model from its start (the previous flyby's
    recorded state, as the verifier and _sample_corrected chain them)."""
    model = dynamics.model((plan.get("dynamics") or {}).get("model") or dynamics.TWO_BODY.name)
    pole = j2.pole_at(MissionClock.from_iso(plan["epoch"])) if model.needs_pole else None
    r, v = np.asarray(r0, dtype=float), np.asarray(v0, dtype=float)
    out = []
    for k, leg in enumerate(plan["legs"], start=1):
        t = float(leg["t_start_s"])
        for q, imp in enumerate(leg["impulses"], start=1):
            t_i = float(imp["t_s"])
            if t_i > t:
                rr, vv = model.propagate(r, v, np.array([t_i - t]), pole)
                r, v = np.asarray(rr).reshape(-1, 3)[0], np.asarray(vv).reshape(-1, 3)[0]
            out.append((k, q, t_i, r.copy(), v.copy()))
            v = v + np.asarray(imp["dv_m_s"], dtype=float) / 1000.0
            t = t_i
        fb = leg["flyby"]
        r, v = np.asarray(fb["r_km"], dtype=float), np.asarray(fb["v_servicer_km_s"], dtype=float)
    return out


def coast_samples(model, r, v, t0: float, span_s: float, step_s: float, pole):
    """Times (s), positions and velocities of a coast from (r, v) at t0 over span_s, every step_s
    (the end included), in a dynamics model of astro/dynamics.py."""
    times = np.unique(np.concatenate([np.arange(t0, t0 + span_s, step_s), [t0 + span_s]]))
    rr, vv = np.empty((times.size, 3)), np.empty((times.size, 3))
    rr[0], vv[0] = r, v
    # each sample from the one before: the work grows as the span (a propagation from the start to
    # every sample grows as its square: 0.9 s against 0.05 s for a day at 120 s)
    for a in range(1, times.size):
        pr, pv = model.propagate(rr[a - 1], vv[a - 1], times[a] - times[a - 1], pole)
        rr[a], vv[a] = np.asarray(pr).reshape(3), np.asarray(pv).reshape(3)
    return times, rr, vv
