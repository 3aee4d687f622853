"""Leg correction: a plan found with two-body legs, made to fly under two-body + J2 (the j2 model).

Each leg is corrected in turn, in the compiled J2 propagation of astro/j2.py, from the state the
previous corrected leg reaches (the target's position, the servicer's corrected velocity): its impulse times and flyby time stay as planned, and its two
impulses become full 3-D vectors solved by differential correction (Newton's method on a
finite-difference Jacobian, every column one propagation, steps held within a trust radius and
backtracked until the residual falls):

1. **state mode** (first, kept when it holds the leg's constraints): the servicer's position and velocity at the flyby equal the
   plan's flyby state: position the target's (SGP4, or J2 elements), velocity the one the search
   chose inside the inspection sets. Six equations, six unknowns. The flyby's relative speed and
   sun angle are then the planned ones, and the next leg starts from the state the plan assumed.
2. **position mode** (solved when state mode does not converge or breaks a constraint; of the two
   the one that holds the constraints is taken, the cheaper if both or neither do): the position alone, by minimum-norm
   Newton steps (three equations, six unknowns: the smallest change of the impulses). The flyby
   velocity then differs from the plan's; the next leg starts from the actual state.

Both modes first try Newton's method under J2 at once, and keep its solution when it lies within
20 m/s of the planned impulses; otherwise they walk from the search's model to J2 (continuation: the dynamics are the blend of
lambda x (two-body + J2) and (1 - lambda) x (two-body in the search's turning frame, model/problem.py),
where lambda = 0 is the plan's own model, in which its legs are solutions already; lambda grows
to 1, its step halved when a solve fails), since a multi-revolution leg missing by a thousand
kilometres has other, far costlier solutions that a plain Newton iteration may jump to.

Afterwards every constraint is re-checked on the corrected trajectory (impulse cap, perigee of the
arcs after each impulse, relative speed and sun angle at the flyby; times and lighting do not
move); a constraint the correction breaks is listed in the plan's violations and the plan is not
feasible: nothing is hidden. The plan records both figures: the two-body impulses and dv beside
the corrected ones, and the miss of the uncorrected leg under J2.
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass

import numpy as np

from msfi_core.astro import j2
from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.astro.sun import sun_direction
from msfi_core.model.constraints import holds, limit
from msfi_core.model.scenario import Scenario
from msfi_core.plans.plan import leg_values

POS_TOL_KM = 1e-5          #: a corrected flyby is within 1 cm of its target (in the compiled propagation)
VEL_TOL_KM_S = 1e-8        #: state mode: and within 0.01 mm/s of the planned flyby velocity
EPS_KM_S = 1e-7            #: finite-difference step of the impulses
TRUST_KM_S = 0.05          #: longest Newton step (50 m/s of impulse change)
V_WEIGHT_S = 1000.0        #: a velocity residual of 1 mm/s weighs as much as a position residual of 1 m
MAX_ITER = 12              #: Newton iterations per continuation step
MIN_DLAM = 1.0 / 256.0     #: the smallest continuation step before a mode gives up
NEAR_KM_S = 0.02           #: a direct solve (J2 at once) is kept if it moves the impulses by at most 20 m/s
MAX_TOTAL = 200            #: Newton iterations of one mode on one leg before it gives up
METHOD = (f"differential correction of each leg's two impulses under two-body + J2 (RK4, <= {j2.H_MAX:g} s "
          f"steps; J2 = {j2.J2}), position and velocity at the flyby, else position alone")


@dataclass
class LegCorrection:
    dv: np.ndarray              # (6,) km/s: corrected impulses
    flyby_state: np.ndarray     # (6,) the servicer at the flyby, corrected
    mode: str                   # "state", "position" or "failed"
    iterations: int
    miss_km: float              # |servicer - target| at the flyby after correction
    uncorrected_miss_km: float  # the plan's impulses flown under J2 from the same start


def _fly(y0, t0, t1, t2, te, xs, pole, lam, w=np.zeros(3)):
    """States at te of the legs with impulses xs (K, 6), in the blend of the search's model (lam 0:
    two-body in the frame turning at w) and two-body + J2 (lam 1)."""
    out = np.empty((xs.shape[0], 6))
    j2.fly_two_impulses(y0, t0, t1, t2, te, np.ascontiguousarray(xs), pole, MU_EARTH, j2.J2 * lam, R_EARTH,
                        j2.H_MAX, np.ascontiguousarray(w * (1.0 - lam)), out)
    return out


def _newton(y0, times, x, goal, pole, lam, n_eq, w):
    """Newton's method at one lambda. Returns (x, converged, iterations)."""
    weight = np.array([1.0, 1.0, 1.0, V_WEIGHT_S, V_WEIGHT_S, V_WEIGHT_S])[:n_eq]

    def residual(states):
        return (states[:, :n_eq] - goal[:n_eq]) * weight

    def converged(f):
        return np.linalg.norm(f[:3]) < POS_TOL_KM and (n_eq == 3 or np.linalg.norm(f[3:]) / V_WEIGHT_S < VEL_TOL_KM_S)

    f = residual(_fly(y0, *times, x[None], pole, lam, w))[0]
    for it in range(MAX_ITER + 1):
        if not np.all(np.isfinite(f)):
            return x, False, it
        if converged(f):
            return x, True, it
        if it == MAX_ITER:
            break
        xs = np.repeat(x[None], 7, axis=0)
        xs[1:] += np.eye(6) * EPS_KM_S
        fs = residual(_fly(y0, *times, xs, pole, lam, w))
        jac = ((fs[1:] - fs[0]) / EPS_KM_S).T                 # (n_eq, 6)
        if not np.all(np.isfinite(jac)):
            return x, False, it
        try:
            step = np.linalg.solve(jac, -f) if n_eq == 6 else np.linalg.lstsq(jac, -f, rcond=None)[0]
        except np.linalg.LinAlgError:
            return x, False, it
        size = float(np.linalg.norm(step))
        if not math.isfinite(size):
            return x, False, it
        if size > TRUST_KM_S:
            step *= TRUST_KM_S / size
        a, fn = 1.0, None
        f_norm = float(np.linalg.norm(f))
        while a >= 1.0 / 64.0:
            fn = residual(_fly(y0, *times, (x + a * step)[None], pole, lam, w))[0]
            if np.linalg.norm(fn) < f_norm:
                break
            a /= 2.0
        else:
            return x, False, it
        x = x + a * step
        f = fn
    return x, False, MAX_ITER


def _continuation(y0, times, x0, goal, pole, n_eq, w):
    """Newton at lambda 1 when it converges near x0 (within NEAR_KM_S); else solve at lambda 0 and
    walk lambda to 1. Returns (x, converged, iterations)."""
    x, ok, total = _newton(y0, times, x0, goal, pole, 1.0, n_eq, w)
    if ok and np.linalg.norm(x - x0) <= NEAR_KM_S:
        return x, True, total
    x, ok, more = _newton(y0, times, x0, goal, pole, 0.0, n_eq, w)
    total += more
    if not ok:
        return x, False, total
    lam, dlam = 0.0, 0.25
    while lam < 1.0:
        nxt = min(1.0, lam + dlam)
        xn, ok, it = _newton(y0, times, x, goal, pole, nxt, n_eq, w)
        total += it
        if total > MAX_TOTAL:
            return x, False, total
        if ok:
            x, lam = xn, nxt
            dlam = min(0.5, dlam * 2.0)
        else:
            dlam /= 2.0
            if dlam < MIN_DLAM:
                return x, False, total
    return x, True, total


def correct_leg(y0, t0: float, t1: float, t2: float, te: float, dv, goal, pole, w=None,
                holds_all=None) -> LegCorrection:
    """Correct one leg: start state y0 (6) at t0, impulses dv (6, km/s) at t1 and t2, the planned
    flyby state goal (6) at te (module docstring); w: the angular velocity of the frame the search
    used (PrecessingFrame.w; None: an inertial two-body search). holds_all(x, flyby_state) -> bool:
    whether a solution holds the leg's constraints (None: any does). A state-mode solution that
    holds them is taken; otherwise position mode is solved too, and of the two the one that holds
    them (the cheaper if both do, or neither) is taken."""
    w = np.zeros(3) if w is None else np.asarray(w, dtype=float)
    y0 = np.ascontiguousarray(y0, dtype=float)
    goal = np.asarray(goal, dtype=float)
    pole = np.ascontiguousarray(pole, dtype=float)
    times = (float(t0), float(t1), float(t2), float(te))
    dv = np.asarray(dv, dtype=float)
    before = _fly(y0, *times, dv[None], pole, 1.0)[0]
    uncorrected = float(np.linalg.norm(before[:3] - goal[:3]))

    def cost(x):
        return float(np.linalg.norm(x[:3]) + np.linalg.norm(x[3:]))

    def end(x):
        return _fly(y0, *times, x[None], pole, 1.0)[0]

    def good(x):
        return holds_all is None or bool(holds_all(x, end(x)))

    found = []                                           # (holds, cost, mode, x)
    xs, ok, iters = _continuation(y0, times, dv, goal, pole, 6, w)
    if ok:
        found.append((good(xs), cost(xs), "state", xs))
    if not (found and found[0][0]):
        xp, ok, more = _continuation(y0, times, dv, goal, pole, 3, w)
        iters += more
        if ok:
            found.append((good(xp), cost(xp), "position", xp))
    if found:
        _, _, mode, x = min(found, key=lambda f: (not f[0], f[1]))
    else:
        x, mode = dv, "failed"
    state = end(x)
    return LegCorrection(x, state, mode, iters, float(np.linalg.norm(state[:3] - goal[:3])), uncorrected)


def _perigee_km(y) -> float:
    r, v = y[:3], y[3:]
    h = np.cross(r, v)
    e = np.linalg.norm(np.cross(v, h) / MU_EARTH - r / np.linalg.norm(r))
    return float(np.dot(h, h) / MU_EARTH / (1 + e))


def _arc_perigees(y0, t0, t1, t2, x, pole):
    """Osculating perigee radii (km) just after each impulse of the corrected leg."""
    y = np.array(y0, dtype=float)
    j2.coast(y, t1 - t0, pole, MU_EARTH, j2.J2, R_EARTH, j2.H_MAX)
    y[3:] += x[:3]
    rp1 = _perigee_km(y)
    j2.coast(y, t2 - t1, pole, MU_EARTH, j2.J2, R_EARTH, j2.H_MAX)
    y[3:] += x[3:]
    return rp1, _perigee_km(y)


def correct_plan(scenario: Scenario, plan: dict, sun_at=None) -> dict:
    """A copy of plan (GCRF, its legs made with two-body transfers) with every leg corrected under
    J2 (module docstring); constraints re-checked; plan["dynamics"] says what was done."""
    t_start = time.perf_counter()
    out = copy.deepcopy(plan)
    c = scenario.constraints
    pole = scenario.pole()
    w = j2.PrecessingFrame.of_orbit(scenario.servicer.r0, scenario.servicer.v0, pole).w     # the search's frame
    y = np.concatenate([scenario.servicer.r0, scenario.servicer.v0]).astype(float)
    targets = {t.id: t for t in scenario.build_targets([leg["target"] for leg in plan["legs"]])}
    violations = [v for v in out.get("violations", []) if v.get("constraint") == "transfer"]
    two_body_total = float(plan["total_dv_m_s"])
    total = 0.0
    modes, misses = [], []
    for k, leg in enumerate(out["legs"], start=1):
        i1, i2 = leg["impulses"]
        t0, t1, t2, te = float(leg["t_start_s"]), float(i1["t_s"]), float(i2["t_s"]), float(leg["flyby_s"])
        dv = np.concatenate([i1["dv_m_s"], i2["dv_m_s"]]) / 1000.0
        r_t, v_t = targets[leg["target"]].states(np.array([te]))
        goal = np.concatenate([r_t[0], np.asarray(leg["flyby"]["v_servicer_km_s"], dtype=float)])
        s = sun_at(np.array([te]))[0] if sun_at is not None else sun_direction(*scenario.clock.tt(te))

        def measured(x, flyby_state, y=y, times=(t0, t1, t2), v_t=v_t[0], s=s):
            d = flyby_state[3:] - v_t
            rel = float(np.linalg.norm(d))
            asl = math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(s, d)) / rel))))
            rp = min(_arc_perigees(y, *times, x, pole)) - R_EARTH
            return leg_values(x[:3] * 1000.0, x[3:] * 1000.0, rel, asl, rp)

        fix = correct_leg(y, t0, t1, t2, te, dv, goal, pole, w,
                          lambda x, st: all(holds(n, v, c) for n, v in measured(x, st).items()))
        modes.append(fix.mode)
        misses.append(fix.miss_km)
        leg["two_body"] = {"dv_m_s": [[float(q) for q in i1["dv_m_s"]], [float(q) for q in i2["dv_m_s"]]],
                           "v_servicer_km_s": [float(q) for q in goal[3:]],
                           "miss_under_j2_km": fix.uncorrected_miss_km}
        i1["dv_m_s"] = [float(q) * 1000.0 for q in fix.dv[:3]]
        i2["dv_m_s"] = [float(q) * 1000.0 for q in fix.dv[3:]]
        vs = fix.flyby_state[3:]
        values = measured(fix.dv, fix.flyby_state)
        leg["flyby"].update(asl_deg=values["asl"], rel_vel_km_s=values["relative_velocity"],
                            r_km=[float(q) for q in fix.flyby_state[:3]],
                            v_servicer_km_s=[float(q) for q in vs], v_target_km_s=[float(q) for q in v_t[0]])
        leg["perigee_alt_min_km"] = values["perigee"]
        leg["correction"] = {"mode": fix.mode, "iterations": fix.iterations, "miss_km": fix.miss_km}
        total += float(np.linalg.norm(fix.dv[:3]) + np.linalg.norm(fix.dv[3:])) * 1000.0
        for name, value in values.items():
            if not holds(name, value, c):
                violations.append({"leg": k, "constraint": name, "value": value, "limit": limit(name, c),
                                   "target": leg["target"], "after": "j2 correction"})
        if fix.mode == "failed":
            violations.append({"leg": k, "constraint": "correction", "value": fix.miss_km, "limit": POS_TOL_KM,
                               "target": leg["target"], "after": "j2 correction"})
        # the next leg starts at the target (where the verifier starts it too) with the servicer's
        # corrected velocity: a residual of the solve does not grow over the following legs
        y = np.concatenate([r_t[0], fix.flyby_state[3:]])
    sv = scenario.servicer
    out["total_dv_m_s"] = total
    out["fuel_kg"] = sv.mass_kg * (1.0 - math.exp(-total / (sv.isp_s * sv.g0_m_s2)))
    out["violations"] = violations
    out["feasible"] = bool(plan.get("feasible")) and not violations
    out["dynamics"] = dict(plan.get("dynamics", {}), model="j2", corrected=True, method=METHOD,
                           two_body_total_dv_m_s=two_body_total,
                           correction_s=time.perf_counter() - t_start,
                           max_miss_km=max(misses, default=0.0),
                           legs_by_mode={m: modes.count(m) for m in ("state", "position", "failed")})
    return out
