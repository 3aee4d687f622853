"""The 3-D scene of a plan, once, for every viewer: the node's ``plan_markers``
(msfi_ros/markers.py, RViz and Foxglove) and ``msfi report``'s ``scene.png`` draw the same
primitives. GCRF, km.

- ``trajectory``: the servicer's path (one line, plans/trajectory.py samples);
- ``target``: each target's position at its flyby (a sphere, label = target id);
- ``target_arc``: each target's orbit over ``ARC_S`` either side of its flyby (lines; needs the
  targets' ephemerides, so only when they are given);
- ``impulse``: each impulse as an arrow from the servicer's position there along its dv,
  ``ARROW_KM_PER_M_S`` long per m/s;
- ``keep_out``: each target's keep-out sphere at its flyby (when the plan has a keep-out).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msfi_core.plans.trajectory import coast_arcs, pre_impulse_states, sample_plan

ARC_S = 1800.0                  # a target's arc: half an hour either side of its flyby
ARROW_KM_PER_M_S = 20.0         # an impulse arrow's length per m/s (a 10 m/s impulse: 200 km)
TARGET_RADIUS_KM = 50.0         # a target's marker (visible at the scale of an orbit)
COLORS = {"trajectory": (0.2, 0.5, 1.0, 1.0), "target": (1.0, 0.2, 0.2, 1.0), "target_arc": (1.0, 0.6, 0.2, 0.8),
          "impulse": (0.1, 0.8, 0.2, 1.0), "keep_out": (1.0, 0.0, 0.0, 0.3)}


@dataclass(frozen=True)
class Primitive:
    kind: str                   # "line" | "sphere" | "arrow"
    ns: str                     # the role: trajectory, target, target_arc, impulse, keep_out
    id: int
    points: np.ndarray          # (n, 3) km: a line's vertices, a sphere's centre, an arrow's tail and head
    radius_km: float = 0.0
    label: str = ""

    @property
    def color(self):
        return COLORS[self.ns]


def _impulse_points(r0, v0, plan: dict, step_s: float) -> list:
    """Where each impulse of the plan is given (km), in order: the end of the coast arc that ends
    at it (plans/trajectory.py coast_arcs, flown once for the trajectory line too), else (an
    impulse at its leg's start) the state pre_impulse_states flies to it."""
    ends = {round(float(a.t[-1]), 3): a.r[-1] for a in coast_arcs(r0, v0, plan, step_s) if a.end == "impulse"}
    times = [round(float(i["t_s"]), 3) for leg in plan["legs"] for i in leg["impulses"]]
    if all(t in ends for t in times):
        return [np.asarray(ends[t], float) for t in times]
    return [r for _, _, _, r, _ in pre_impulse_states(r0, v0, plan)]


def plan_scene(plan: dict, r0, v0, targets: dict | None = None, step_s: float = 60.0) -> list[Primitive]:
    """The scene of a plan flown from (r0, v0); targets: {id: ephemeris with states(t)} for the
    orbit arcs (None: no arcs)."""
    _, r, _ = sample_plan(r0, v0, plan, step_s)
    out = [Primitive("line", "trajectory", 0, np.asarray(r, float))]
    keep_out = float((plan.get("safety") or {}).get("keep_out_km") or 0.0)
    for k, leg in enumerate(plan["legs"]):
        fb = leg["flyby"]
        at = np.asarray(fb.get("r_target_km") or fb["r_km"], float)
        out.append(Primitive("sphere", "target", k, at[None], TARGET_RADIUS_KM, leg["target"]))
        if keep_out > 0:
            out.append(Primitive("sphere", "keep_out", k, at[None], keep_out, leg["target"]))
        if targets and leg["target"] in targets:
            t = float(leg["flyby_s"]) + np.linspace(-ARC_S, ARC_S, 61)
            rr, _ = targets[leg["target"]].states(t)
            out.append(Primitive("line", "target_arc", k, np.asarray(rr, float).reshape(-1, 3), label=leg["target"]))
    for q, r_i in enumerate(_impulse_points(r0, v0, plan, step_s)):
        dv = np.asarray([i for leg in plan["legs"] for i in leg["impulses"]][q]["dv_m_s"], float)
        head = r_i + dv * ARROW_KM_PER_M_S
        out.append(Primitive("arrow", "impulse", q, np.vstack([r_i, head]), label=f"{np.linalg.norm(dv):.1f} m/s"))
    return out
