"""The constraint model as one table: every constraint a leg is checked against, with its bound
(a setting of model/settings.py, whose row gives units, default, bounds, node parameter, request
field and CLI flag), its penalty factor, the penalty's form, its violation bit and value column in
the compiled kernel, its conversion to the plan's units, the search's and the correction's margins,
its measured value from a flown leg (:class:`FlownLeg`) and its name in plans, reports and the
verifier.

Everything that evaluates constraints loops over this table: the kernel's penalty and violation
bits (model/legs.py ``_penalty``, over the value block ``O_CON`` of model/layout.py), the plan's
values and violations (plans/plan.py), the correction's checks and active set (plans/correct.py),
the search's tightened bounds (search/flybys.py) and the verifier's report (plans/verify.py).

Adding a constraint: its row here (and its setting rows), its kernel expression (the value the leg
kernel writes into its column, model/legs.py), its ``measure`` on a flown leg (the verifier's and
the correction's independent expression), its test and its docs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from msfi_core.astro.constants import MU_EARTH, R_EARTH


class FlownLeg(NamedTuple):
    """What a constraint is measured on, from a leg flown in some dynamics (plan units)."""
    dv1_m_s: np.ndarray          # (3,) first impulse
    dv2_m_s: np.ndarray          # (3,) second impulse
    v_rel_km_s: np.ndarray       # (3,) servicer minus target velocity at the flyby
    r_rel_km: np.ndarray         # (3,) servicer minus target position at the flyby
    sun: np.ndarray              # (3,) unit vector, Earth to Sun, at the flyby
    after: tuple                 # the servicer's states (6,) just after each impulse (km, km/s)


def perigee_radius_km(y) -> float:
    """The osculating (two-body) perigee radius of a state (km, km/s)."""
    r, v = np.asarray(y[:3], dtype=float), np.asarray(y[3:], dtype=float)
    h = np.cross(r, v)
    e = np.linalg.norm(np.cross(v, h) / MU_EARTH - r / np.linalg.norm(r))
    return float(np.dot(h, h) / MU_EARTH / (1.0 + e))


def straight_line_distance_km(r_rel, v_rel) -> float:
    """The closest approach (km) of the straight-line relative motion through (r_rel, v_rel)."""
    r = np.asarray(r_rel, dtype=float)
    d = np.asarray(v_rel, dtype=float)
    dd = float(np.dot(d, d))
    if dd == 0.0:
        return float(np.linalg.norm(r))
    return float(np.linalg.norm(r - (np.dot(r, d) / dd) * d))


def sun_angle_deg(d, sun) -> float:
    """The sun exclusion angle (deg) of the relative velocity d: its angle to the sun direction."""
    rel = max(float(np.linalg.norm(d)), 1e-12)
    return math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(sun, d)) / rel))))


@dataclass(frozen=True)
class Constraint:
    name: str                   # in plans ("violations"[].constraint), reports and the verifier
    bit: int                    # violation bit of the leg kernel
    bound: str | None           # setting path of the bound (scenario units); None: no bound
    sense: str | None           # "max": value <= bound; "min": value >= bound
    penalty: str | None         # setting path of the penalty factor
    form: str                   # the penalty term of the objective (paper Eq. 5), SI
    unit: str                   # unit of the value and limit in the plan
    doc: str
    # ---- the compiled kernel (bounded rows only) ----
    kernel_bound: str | None = None     # model/layout.py parameter holding the bound (kernel units)
    kernel_penalty: str | None = None   # model/layout.py parameter holding the penalty factor
    kernel_si: float = 1.0              # SI per kernel unit of the value (the penalty is SI)
    to_plan: Callable[[float], float] | None = None     # kernel value -> plan units
    search_margin: float = 0.0          # the decomposition search tightens the bound by this (kernel units)
    # ---- the correction (plans/correct.py): held this far inside the bound, residual weight ----
    active: tuple[float, float] | None = None
    # ---- a flown leg's value (plan units): the verifier's and the correction's expression ----
    measure: Callable[[FlownLeg], float] | None = None
    verify_tol: float = 0.0             # the verifier's tolerance on the bound (plan units)
    speed: bool = False                 # a speed: the search's value is s times it (model/problem.py speed)


CONSTRAINTS: tuple[Constraint, ...] = (
    Constraint("impulse_1", 1, "constraints.dv_max_m_s", "max", "optimizer.penalties.dv",
               "factor x (|dv1| - cap) [m/s]", "m/s", "first impulse of the leg within the impulse cap",
               "DVMAX", "PEN_DV", 1000.0, lambda v: v * 1000.0, 1e-9, (0.1, 1.0),
               lambda f: float(np.linalg.norm(f.dv1_m_s)), 1e-6, speed=True),
    Constraint("impulse_2", 2, "constraints.dv_max_m_s", "max", "optimizer.penalties.dv",
               "factor x (|dv2| - cap) [m/s]", "m/s", "second impulse of the leg within the impulse cap",
               "DVMAX", "PEN_DV", 1000.0, lambda v: v * 1000.0, 1e-9, (0.1, 1.0),
               lambda f: float(np.linalg.norm(f.dv2_m_s)), 1e-6, speed=True),
    Constraint("relative_velocity", 4, "constraints.rel_vel_max_km_s", "max", "optimizer.penalties.rel_vel",
               "factor x (v_rel - bound) [m/s]", "km/s", "relative speed at the flyby (null bound: none)",
               "RELMAX", "PEN_REL", 1000.0, lambda v: v, 1e-6, (1e-3, 1000.0),
               lambda f: float(np.linalg.norm(f.v_rel_km_s)), 1e-6, speed=True),
    Constraint("asl", 8, "constraints.asl_min_deg", "min", "optimizer.penalties.asl",
               "factor x (bound - ASL) [rad]", "deg", "sun exclusion angle at the flyby (lighting)",
               "ASLMIN", "PEN_ASL", 1.0, math.degrees, 1e-7, (1e-2, 10.0),
               lambda f: sun_angle_deg(f.v_rel_km_s, f.sun), 1e-6),
    Constraint("perigee", 16, "constraints.perigee_alt_min_km", "min", "optimizer.penalties.perigee",
               "factor x (bound - r_p) [m]", "km", "perigee altitude of every coast arc after an impulse",
               "RPMIN", "PEN_RP", 1000.0, lambda v: v - R_EARTH, 1e-6, (1.0, 1.0),
               lambda f: min(perigee_radius_km(a) for a in f.after) - R_EARTH, 1e-3),
    Constraint("flyby_distance", 64, "safety.keep_out_km", "min", "optimizer.penalties.flyby_distance",
               "factor x (keep-out - d_ca) [m]", "km", "closest approach to the target at its flyby (straight line "
               "through the flyby state) outside the keep-out sphere",
               "FDMIN", "PEN_FD", 1000.0, lambda v: v, 1e-6, (0.01, 1.0),
               lambda f: straight_line_distance_km(f.r_rel_km, f.v_rel_km_s), 1e-6),
    Constraint("transfer", 32, None, None, None,
               "1e12 for the leg and every later one", "", "the leg has a transfer at all (Lambert solved)"),
)
BY_NAME = {c.name: c for c in CONSTRAINTS}
VIOLATION_NAMES = {c.bit: c.name for c in CONSTRAINTS}
assert len(VIOLATION_NAMES) == len(CONSTRAINTS) and all(c.bit & (c.bit - 1) == 0 for c in CONSTRAINTS)
#: the bounded rows, in the order of the kernel's value columns (model/layout.py O_CON)
BOUNDED: tuple[Constraint, ...] = tuple(c for c in CONSTRAINTS if c.bound is not None)
N_CON = len(BOUNDED)
assert all(c.kernel_bound and c.kernel_penalty and c.to_plan and c.measure for c in BOUNDED)


def bit(name: str) -> int:
    return BY_NAME[name].bit


def column(name: str) -> int:
    """The kernel's value column of a bounded constraint (offset in the O_CON block)."""
    return next(k for k, c in enumerate(BOUNDED) if c.name == name)


def limit(name: str, constraints) -> float | None:
    """The bound of constraint `name` in a scenario's Constraints (scenario units; None: none)."""
    c = BY_NAME[name]
    if c.bound is None:
        return None
    value = getattr(constraints, c.bound.split(".", 1)[1])
    return None if math.isinf(value) else value


def holds(name: str, value: float, constraints, tol: float = 0.0) -> bool:
    """value (the plan's units) satisfies constraint `name` within tol."""
    c = BY_NAME[name]
    lim = limit(name, constraints)
    if lim is None:
        return True
    return value <= lim + tol if c.sense == "max" else value >= lim - tol


def plan_values(kernel_values, speed: float = 1.0) -> dict:
    """The plan's value of each bounded constraint (name -> plan units) from a kernel value block of a
    search whose speeds are speed times the real ones (model/problem.py)."""
    return {c.name: float(c.to_plan(float(v) / (speed if c.speed else 1.0))) for c, v in zip(BOUNDED, kernel_values)}


def measured(leg: FlownLeg) -> dict:
    """The value of each bounded constraint (name -> plan units) on a flown leg."""
    return {c.name: c.measure(leg) for c in BOUNDED}


class MissionCheck(NamedTuple):
    """A constraint on the plan as a whole, not on one leg: checked on every candidate plan after the
    search (plans/safety.py), which the pipeline's choice among the corrected candidates holds as a
    constraint (pipeline.py _cheapest_corrected), and by the verifier on its own re-propagation."""
    name: str                   # in plans ("violations"[].constraint) and reports
    bound: str                  # setting path of the bound
    doc: str
    planner: str                # where the plan's check is
    verifier: str               # where the verifier's is


MISSION: tuple[MissionCheck, ...] = (
    MissionCheck("keep_out", "safety.keep_out_km", "over the whole mission, the servicer outside the keep-out sphere "
                 "of every target and of every object of the catalogue screened", "plans/safety.py add_keep_out, "
                 "add_screen (plans/screen.py)", "the flyby passes (flyby_distance); the rest: not re-checked"),
    MissionCheck("missed_burn", "safety.keep_out_km", "if an impulse and every later one are not executed, the free "
                 "drift stays outside every target's keep-out sphere for safety.drift_horizon_h",
                 "plans/safety.py add_drift (compiled RK4, plans/screen.py filters)",
                 "plans/drift.py (its own DOP853 drift, the screen's bound, range-rate roots)"),
    MissionCheck("servicer_dv_budget", "servicer.dv_budget_m_s", "the plan's total dv (each servicer's, in a "
                 "campaign) within that servicer's dv budget", "plans/safety.py add_budget (and the campaign beam, "
                 "search/assign.py, for the assignment)", "plans/verify.py _check_totals (the impulses it flew)"),
    MissionCheck("mission_time", "constraints.mission_time_max_h", "the last flyby no later than the mission's end "
                 "(a campaign with the duration objective: each servicer's, the assignment's mission time)",
                 "model/problem.py (no flyby candidate after it) and plans/safety.py add_budget",
                 "plans/verify.py _check_totals (the last flyby's time)"),
    MissionCheck("servicer_keep_out", "safety.keep_out_km", "in a campaign, no two servicers within the keep-out of "
                 "each other over the whole campaign (each coasting on after its last flyby)",
                 "plans/separation.py (campaign.py add_separation)",
                 "campaign.verify_campaign: the same check on the servicers' plans"),
)
MISSION_BY_NAME = {m.name: m for m in MISSION}
