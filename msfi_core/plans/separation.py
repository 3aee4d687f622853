"""The servicers' keep-out from one another in a campaign:
over the whole campaign no two servicers come within ``safety.keep_out_km`` of each other.

Each servicer's trajectory is its plan's coast arcs (plans/trajectory.py, in the plan's model,
sampled every ``STEP_S``), continued after its last flyby by a free coast to the campaign's end,
and read between samples by cubic Hermite interpolation of the sampled positions and velocities
(under 1 m from the flown arc at 60 s in LEO: the fourth derivative of an orbit is n^4 r, so the
error is below STEP_S^4 n^4 r / 384). For every pair of servicers the relative state is taken on a
grid of ``GRID_S``; every sign change of the range rate from - to + whose sampled distance could
fall under the threshold (by at most the relative speed times the grid step) is refined by brentq
on r_rel . v_rel. Reported: each pair's closest approach, and every approach under the threshold.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from msfi_core.astro import dynamics, j2
from msfi_core.astro.timescales import MissionClock
from msfi_core.plans.trajectory import coast_arcs, coast_samples

STEP_S = 60.0         # the arcs' sampling step
GRID_S = 20.0         # the pair's relative-state grid


class Track:
    """One servicer's trajectory from 0 to t_end: positions and velocities at any times."""

    def __init__(self, plan: dict, t_end: float, step_s: float = STEP_S):
        sv = plan["servicer"]
        arcs = coast_arcs(sv["r_km"], sv["v_km_s"], plan, step_s)
        t = [a.t for a in arcs]
        r = [a.r for a in arcs]
        v = [a.v for a in arcs]
        last_t = arcs[-1].t[-1] if arcs else 0.0
        if t_end > last_t:                   # after the last flyby the servicer coasts on
            model = dynamics.of_plan(plan)
            pole = j2.pole_at(MissionClock.from_iso(plan["epoch"])) if model.needs_pole else None
            r_last = r[-1][-1] if arcs else np.asarray(sv["r_km"], dtype=float)
            v_last = v[-1][-1] if arcs else np.asarray(sv["v_km_s"], dtype=float)
            tt, rr, vv = coast_samples(model, r_last, v_last, last_t, t_end - last_t, step_s, pole)
            t.append(tt)
            r.append(rr)
            v.append(vv)
        # one row per sample interval (t0, t1, r0, v0, r1, v1), in time order (an impulse is the
        # boundary of two arcs: the interval before it ends where the one after it begins)
        self.t0 = np.concatenate([a[:-1] for a in t])
        self.t1 = np.concatenate([a[1:] for a in t])
        self.r0 = np.concatenate([a[:-1] for a in r])
        self.r1 = np.concatenate([a[1:] for a in r])
        self.v0 = np.concatenate([a[:-1] for a in v])
        self.v1 = np.concatenate([a[1:] for a in v])
        self.id = sv.get("id")

    def states(self, ts):
        """(r (n, 3) km, v (n, 3) km/s) at times ts (cubic Hermite within each sample interval)."""
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        k = np.clip(np.searchsorted(self.t1, ts, side="left"), 0, self.t1.size - 1)
        h = (self.t1[k] - self.t0[k])[:, None]
        s = (ts - self.t0[k])[:, None] / h
        s2, s3 = s * s, s * s * s
        r = ((2 * s3 - 3 * s2 + 1) * self.r0[k] + (s3 - 2 * s2 + s) * h * self.v0[k]
             + (-2 * s3 + 3 * s2) * self.r1[k] + (s3 - s2) * h * self.v1[k])
        v = ((6 * s2 - 6 * s) * self.r0[k] + (3 * s2 - 4 * s + 1) * h * self.v0[k]
             + (-6 * s2 + 6 * s) * self.r1[k] + (3 * s2 - 2 * s) * h * self.v1[k]) / h
        return r, v


def pair_approaches(a: Track, b: Track, t_end: float, threshold_km: float, grid_s: float = GRID_S):
    """(the closest approach of a and b over [0, t_end], every approach under threshold_km) as
    dicts {t_s, distance_km, rel_speed_km_s}."""
    def rel(ts):
        ra, va = a.states(ts)
        rb, vb = b.states(ts)
        return ra - rb, va - vb

    def rate(t):
        dr, dv = rel(np.array([t]))
        return float(dr[0] @ dv[0])

    def at(t):
        dr, dv = rel(np.array([t]))
        return {"t_s": float(t), "distance_km": float(np.linalg.norm(dr[0])),
                "rel_speed_km_s": float(np.linalg.norm(dv[0]))}

    ts = np.linspace(0.0, t_end, max(2, int(np.ceil(t_end / grid_s)) + 1))
    dr, dv = rel(ts)
    d = np.linalg.norm(dr, axis=1)
    rr = np.einsum("ij,ij->i", dr, dv)
    speed = np.linalg.norm(dv, axis=1)
    step = ts[1] - ts[0]
    turn = np.nonzero((rr[:-1] < 0.0) & (rr[1:] >= 0.0))[0]
    near = np.minimum(d[turn], d[turn + 1])
    pad = np.maximum(speed[turn], speed[turn + 1]) * step      # how far below its samples a minimum can be
    refine = turn[(near < threshold_km + pad) | (near < d.min() + pad)]
    found = [at(brentq(rate, ts[k], ts[k + 1], xtol=1e-6) if rr[k + 1] > 0.0 else ts[k + 1]) for k in refine]
    nearest = min(found + [at(ts[int(np.argmin(d))])], key=lambda x: x["distance_km"])
    return nearest, [x for x in found if x["distance_km"] < threshold_km]


def separation_report(plans: list[dict], keep_out_km: float) -> dict:
    """{"keep_out_km", "t_end_s", "pairs": [{"servicers": [id, id], "closest": approach}],
    "approaches": [{"servicers", "t_s", "distance_km", "rel_speed_km_s"}] under the keep-out}."""
    t_end = max((float(p["legs"][-1]["flyby_s"]) for p in plans if p.get("legs")), default=0.0)
    out = {"keep_out_km": keep_out_km, "t_end_s": t_end, "pairs": [], "approaches": []}
    if len(plans) < 2 or t_end <= 0.0:
        return out
    tracks = [Track(p, t_end) for p in plans]
    for i in range(len(tracks)):
        for j in range(i + 1, len(tracks)):
            nearest, under = pair_approaches(tracks[i], tracks[j], t_end, keep_out_km)
            names = [tracks[i].id, tracks[j].id]
            out["pairs"].append({"servicers": names, "closest": nearest})
            out["approaches"] += [dict(x, servicers=names) for x in under]
    return out
