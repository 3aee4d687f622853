"""The constraint model as one table: every constraint a leg is checked against, with its bound
(a setting of model/settings.py, whose row gives units, default, bounds, node parameter, request
field and CLI flag), its penalty factor, the penalty's form, its violation bit in the compiled
kernel and its name in plans, reports and the verifier.

Adding a constraint: one row here (and its setting rows), its kernel expression (model/legs.py
``_penalty``), the plan's measured value (plans/plan.py ``leg_values``), its re-propagated check
(plans/verify.py), and its test.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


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


CONSTRAINTS: tuple[Constraint, ...] = (
    Constraint("impulse_1", 1, "constraints.dv_max_m_s", "max", "optimizer.penalties.dv",
               "factor x (|dv1| - cap) [m/s]", "m/s", "first impulse of the leg within the impulse cap"),
    Constraint("impulse_2", 2, "constraints.dv_max_m_s", "max", "optimizer.penalties.dv",
               "factor x (|dv2| - cap) [m/s]", "m/s", "second impulse of the leg within the impulse cap"),
    Constraint("relative_velocity", 4, "constraints.rel_vel_max_km_s", "max", "optimizer.penalties.rel_vel",
               "factor x (v_rel - bound) [m/s]", "km/s", "relative speed at the flyby (null bound: none)"),
    Constraint("asl", 8, "constraints.asl_min_deg", "min", "optimizer.penalties.asl",
               "factor x (bound - ASL) [rad]", "deg", "sun exclusion angle at the flyby (lighting)"),
    Constraint("perigee", 16, "constraints.perigee_alt_min_km", "min", "optimizer.penalties.perigee",
               "factor x (bound - r_p) [m]", "km", "perigee altitude of every coast arc after an impulse"),
    Constraint("transfer", 32, None, None, None,
               "1e12 for the leg and every later one", "", "the leg has a transfer at all (Lambert solved)"),
)
BY_NAME = {c.name: c for c in CONSTRAINTS}
VIOLATION_NAMES = {c.bit: c.name for c in CONSTRAINTS}
assert len(VIOLATION_NAMES) == len(CONSTRAINTS) and all(c.bit & (c.bit - 1) == 0 for c in CONSTRAINTS)


def bit(name: str) -> int:
    return BY_NAME[name].bit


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
