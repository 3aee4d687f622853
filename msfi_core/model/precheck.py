"""What makes a catalogue impossible in the model, found before any search (docs/spec/MODEL.md,
"Impossible targets").

A target can be visited only at a lit crossing of the servicer's reference plane (the candidate
table of model/problem.py) whose flyby the IC repair can make feasible: some flight-direction angle
in the repair's gamma interval has a non-empty speed set under the relative-speed and sun-angle
bounds (``Problem.ic_feasible``, the angle search's own grid). And a flyby can only be on some
leg k of the n legs, between k x leg_time_min and k x leg_time_max after the start. A target with no
such candidate cannot be in any plan, whatever the optimiser.

For each such target, :func:`impossible_targets` says which bound stops it and the value of that
bound that would admit it, found by bisection on the bound with the same compiled table:
"relative speed >= 11.19 km/s at every lit crossing; bound 10.5 km/s". Where neither the
relative-speed bound nor the sun angle alone would admit it, it says so and names both.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from msfi_core.astro.constants import R_EARTH
from msfi_core.model import layout, repair

#: bisection steps on a bound (relative speed 0-30 km/s: ~0.5 m/s; ASL 0-180 deg: ~0.003 deg)
STEPS = 16
REL_CEILING_KM_S = 30.0


@dataclass
class Impossible:
    target: str
    constraint: str             # model/constraints.py name ("relative_velocity", "asl"), or "crossing",
                                # "window", "ic_repair"
    limit: float | None         # the scenario's bound (plan units)
    needed: float | None        # the bound that would admit the target (plan units), None: none alone
    message: str

    def as_dict(self) -> dict:
        return asdict(self)


def _any_feasible(problem, j: int, prm: np.ndarray, usable: np.ndarray) -> bool:
    """Whether target j has a usable candidate whose flyby the IC repair can make feasible under prm."""
    k = int(problem.cand_count[j])
    out = np.zeros((1, max(1, problem.cand_r.shape[1])), dtype=bool)
    repair.feasible_angle_table(problem.cand_r[j:j + 1], problem.cand_v[j:j + 1], problem.cand_s[j:j + 1],
                                problem.cand_count[j:j + 1], problem.normal, prm, out)
    return bool(np.any(out[0, :k] & usable))


def _bisect(ok, lo: float, hi: float) -> float:
    """The boundary of a monotone predicate: ok(hi) True, ok(lo) False; returns a value where ok holds."""
    for _ in range(STEPS):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


def impossible_targets(problem) -> list[Impossible]:
    """Every target of problem that no plan can visit, with the reason (module docstring)."""
    out = []
    c = problem.scenario.constraints
    n = problem.n
    horizon_h = problem.horizon / 3600.0
    for j, tid in enumerate(problem.ids):
        k = int(problem.cand_count[j])
        if k == 0:
            out.append(Impossible(tid, "crossing", None, None,
                                  f"target {tid}: no lit crossing of the servicer's orbit plane within the "
                                  f"{horizon_h:.0f} h horizon (asl and lighting)"))
            continue
        t = problem.cand_t[j, :k]
        usable = (t >= problem.t_min) & (t <= n * problem.t_max)
        feasible = problem.ic_feasible[j, :k]
        if np.any(feasible & usable):
            continue
        if np.any(feasible):
            out.append(Impossible(tid, "window", None, None,
                                  f"target {tid}: its only feasible flybys lie outside every leg's window "
                                  f"({c.leg_time_min_h:g} h to {n} x {c.leg_time_max_h:g} h after the start)"))
            continue
        prm = problem.prm.copy()
        rel_bound = c.rel_vel_max_km_s
        relaxed_rel = prm.copy()
        relaxed_rel[layout.P_RELMAX] = REL_CEILING_KM_S * problem.speed       # the search's speed units
        relaxed_asl = prm.copy()
        relaxed_asl[layout.P_ASLMIN] = 0.0
        if math.isfinite(rel_bound) and _any_feasible(problem, j, relaxed_rel, usable):
            def rel_ok(v):
                q = prm.copy()
                q[layout.P_RELMAX] = v * problem.speed
                return _any_feasible(problem, j, q, usable)
            need = _bisect(rel_ok, rel_bound, REL_CEILING_KM_S)
            out.append(Impossible(tid, "relative_velocity", rel_bound, need,
                                  f"target {tid}: relative speed >= {need:.2f} km/s at every lit crossing its "
                                  f"flyby can use; bound {rel_bound:g} km/s"))
        elif c.asl_min_deg > 0.0 and _any_feasible(problem, j, relaxed_asl, usable):
            def asl_ok(a_deg):
                q = prm.copy()
                q[layout.P_ASLMIN] = math.radians(a_deg)
                return _any_feasible(problem, j, q, usable)
            need = _bisect(lambda a: asl_ok(c.asl_min_deg - a), 0.0, c.asl_min_deg)
            out.append(Impossible(tid, "asl", c.asl_min_deg, c.asl_min_deg - need,
                                  f"target {tid}: sun exclusion angle <= {c.asl_min_deg - need:.2f} deg at every "
                                  f"lit crossing within the relative-speed bound; bound {c.asl_min_deg:g} deg"))
        else:
            both = prm.copy()
            both[layout.P_RELMAX] = REL_CEILING_KM_S * problem.speed
            both[layout.P_ASLMIN] = 0.0
            rp_alt = float(prm[layout.P_RPMIN]) - R_EARTH     # the search's, its j2 margin included
            why = ("neither the relative-speed bound nor the sun exclusion angle alone admits a flyby; both "
                   "relaxed do" if _any_feasible(problem, j, both, usable) else
                   "no flyby meets the IC repair's flight-direction, eccentricity and perigee bounds at any "
                   f"lit crossing (the search's perigee bound {rp_alt:.0f} km, its j2 margin included)")
            out.append(Impossible(tid, "ic_repair", None, None, f"target {tid}: {why} (relative speed bound "
                                  f"{rel_bound:g} km/s, ASL bound {c.asl_min_deg:g} deg)"))
    return out
