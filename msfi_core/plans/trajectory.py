"""The servicer's trajectory along a plan, sampled in time, in the plan's dynamics model
(astro/dynamics.py of_plan): two-body coasts between impulses (astro/kepler.py), or, for a
corrected plan (j2, full), two-body + J2 (astro/j2.py) or the full force model (astro/full.py) leg
by leg from each leg's start (the previous flyby's position and the servicer's velocity there, as
the verifier flies it), so the path passes through every target.

Used for reports and for the ROS node's published path, OEM and markers. (Verification does not
use this: it re-propagates independently.) The arcs of the last few plans sampled are kept
(``coast_arcs``, by the plan's content): the node's path, OEM and markers of one plan fly it once,
which in the full model is seconds a mission.
"""
from __future__ import annotations

import hashlib
import json
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from msfi_core.astro import dynamics, j2
from msfi_core.astro.timescales import MissionClock


def impulse_events(plan: dict):
    """(t_s, dv km/s) of every impulse of the plan, in time order."""
    ev = [(float(i["t_s"]), np.asarray(i["dv_m_s"], dtype=float) / 1000.0)
          for leg in plan["legs"] for i in leg["impulses"]]
    return sorted(ev, key=lambda e: e[0])


@dataclass(frozen=True)
class Arc:
    """One coast of the servicer between two events: times (s), positions (km), velocities (km/s),
    both ends included; `start` and `end` say what bounds it: "start" (the initial state),
    "impulse" (the state after it at the start, before it at the end) or "flyby"."""
    t: np.ndarray
    r: np.ndarray
    v: np.ndarray
    start: str
    end: str


#: how many plans' arcs coast_arcs keeps
ARCS_KEPT = 4
_ARCS: OrderedDict = OrderedDict()


def _arcs_key(r0, v0, plan: dict, step_s: float) -> str:
    """A digest of what the arcs depend on: the start, the step, the epoch, the model and its
    parameters, and every leg's times, impulses and flyby state."""
    legs = [(leg.get("t_start_s"), leg.get("flyby_s"), [(i["t_s"], i["dv_m_s"]) for i in leg["impulses"]],
             leg["flyby"].get("r_km"), leg["flyby"].get("v_servicer_km_s")) for leg in plan.get("legs", [])]
    what = [list(map(float, r0)), list(map(float, v0)), float(step_s), plan.get("epoch"), plan.get("dynamics", {}).get("model"),
            plan.get("dynamics", {}).get("force_model"), plan.get("servicer"), legs]
    return hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()


def coast_arcs(r0, v0, plan: dict, step_s: float = 60.0) -> list[Arc]:
    """The plan's coasts, event to event, sampled every step_s in its dynamics model: the initial
    state flown impulse by impulse, split at every impulse and flyby. A corrected (j2) plan flies
    each leg from its start (the previous flyby's recorded state, as the verifier chains them), so
    that the trajectory passes through every target; a two-body plan is one chain. The arcs of the
    last ARCS_KEPT plans are kept (read-only arrays), and asked again are not flown again."""
    if step_s <= 0:
        raise ValueError("step_s must be positive")
    key = _arcs_key(r0, v0, plan, step_s)
    if key in _ARCS:
        _ARCS.move_to_end(key)
        return list(_ARCS[key])
    arcs = _flown_arcs(r0, v0, plan, step_s)
    for arc in arcs:
        for a in (arc.t, arc.r, arc.v):
            a.flags.writeable = False
    _ARCS[key] = tuple(arcs)
    while len(_ARCS) > ARCS_KEPT:
        _ARCS.popitem(last=False)
    return arcs


def _flown_arcs(r0, v0, plan: dict, step_s: float) -> list[Arc]:
    model, pole = plan_model(plan)
    r, v = np.asarray(r0, dtype=float), np.asarray(v0, dtype=float)
    t, began, arcs = 0.0, "start", []
    for leg in plan["legs"]:
        if model.corrected:
            t = float(leg["t_start_s"])
        events = [(float(i["t_s"]), np.asarray(i["dv_m_s"], dtype=float) / 1000.0, "impulse")
                  for i in leg["impulses"]] + [(float(leg["flyby_s"]), None, "flyby")]
        for t_next, dv, what in events:
            if t_next > t:
                times, rr, vv = coast_samples(model, r, v, t, t_next - t, step_s, pole)
                arcs.append(Arc(times, rr, vv, began, what))
                r, v = rr[-1], vv[-1]
            t, began = max(t, t_next), what
            if dv is not None:
                v = v + dv
        if model.corrected:
            fb = leg["flyby"]
            r, v = np.asarray(fb["r_km"], dtype=float), np.asarray(fb["v_servicer_km_s"], dtype=float)
    return arcs


def sample_plan(r0, v0, plan: dict, step_s: float = 60.0):
    """Times (s), positions (km) and velocities (km/s) every step_s from 0 to the last flyby, plus
    every impulse time (the state after the impulse) and every flyby time (the arrival): the
    coast arcs (coast_arcs) joined."""
    arcs = coast_arcs(r0, v0, plan, step_s)
    if not arcs:
        return np.zeros(1), np.asarray(r0, float)[None], np.asarray(v0, float)[None]
    t, r, v = [], [], []
    for arc in arcs:
        keep = slice(None, -1) if arc.end == "impulse" else slice(None)
        t.append(arc.t[keep])
        r.append(arc.r[keep])
        v.append(arc.v[keep])
    t_all = np.concatenate(t)
    _, first = np.unique(t_all, return_index=True)         # a flyby once: the leg's arrival
    return t_all[first], np.concatenate(r)[first], np.concatenate(v)[first]


def plan_model(plan: dict):
    """(the plan's dynamics model, astro/dynamics.py of_plan, and the J2 pole of its epoch where the
    model needs one, else None)."""
    model = dynamics.of_plan(plan)
    return model, (j2.pole_at(MissionClock.from_iso(plan["epoch"])) if model.needs_pole else None)


def pre_impulse_states(r0, v0, plan: dict, step_s: float | None = None):
    """[(leg 1-based, impulse 1-based, t_s, r km, v km/s)]: the servicer's state just before each
    impulse of the plan, each leg flown in the plan's model from its start (the previous flyby's
    recorded state, as the verifier and coast_arcs chain them). step_s (a corrected model): the
    states are the ends of coast_arcs(r0, v0, plan, step_s), the same flights, flown once for a
    screen of that step and these (1.4 s of a 7-leg plan in the full model)."""
    model, pole = plan_model(plan)
    # coast_arcs' arcs in order: leg by leg, one to each event after the last
    arcs = iter(coast_arcs(r0, v0, plan, step_s)) if step_s is not None and model.corrected else None
    r, v = np.asarray(r0, dtype=float), np.asarray(v0, dtype=float)
    out = []
    for k, leg in enumerate(plan["legs"], start=1):
        t = float(leg["t_start_s"])
        for q, imp in enumerate(leg["impulses"], start=1):
            t_i = float(imp["t_s"])
            if t_i > t and arcs is not None:
                arc = next(arcs)
                r, v = arc.r[-1], arc.v[-1]
            elif t_i > t:
                rr, vv = model.propagate(r, v, np.array([t_i - t]), pole, t0=t)
                r, v = np.asarray(rr).reshape(-1, 3)[0], np.asarray(vv).reshape(-1, 3)[0]
            out.append((k, q, t_i, np.array(r, dtype=float), np.array(v, dtype=float)))
            v = v + np.asarray(imp["dv_m_s"], dtype=float) / 1000.0
            t = max(t, t_i)
        if arcs is not None and float(leg["flyby_s"]) > t:
            next(arcs)                         # the coast to the flyby
        fb = leg["flyby"]
        r, v = np.asarray(fb["r_km"], dtype=float), np.asarray(fb["v_servicer_km_s"], dtype=float)
    return out


def _coast_times(t0: float, span_s: float, step_s: float) -> np.ndarray:
    return np.unique(np.concatenate([np.arange(t0, t0 + span_s, step_s), [t0 + span_s]]))


def coast_samples(model, r, v, t0: float, span_s: float, step_s: float, pole):
    """Times (s), positions and velocities of a coast from (r, v) at t0 over span_s, every step_s
    (the end included), in a dynamics model of astro/dynamics.py."""
    times = _coast_times(t0, span_s, step_s)
    rr, vv = model.samples(r, v, t0, times, pole)
    return times, np.asarray(rr).reshape(-1, 3), np.asarray(vv).reshape(-1, 3)


def coast_samples_many(model, coasts, step_s: float, pole) -> list:
    """coast_samples of each (r, v, t0, span_s) of coasts (span_s > 0): flown together where the
    model can (the full model's samples_many: every core), else one after another."""
    many = getattr(model, "samples_many", None)
    if many is None or len(coasts) < 2:
        return [coast_samples(model, r, v, t0, span, step_s, pole) for r, v, t0, span in coasts]
    times = [_coast_times(t0, span, step_s) for _, _, t0, span in coasts]
    flown = many([(r, v, t0, ts) for (r, v, t0, _), ts in zip(coasts, times)], pole)
    return [(ts, np.asarray(rr).reshape(-1, 3), np.asarray(vv).reshape(-1, 3)) for ts, (rr, vv) in zip(times, flown)]
