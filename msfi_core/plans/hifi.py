"""A plan's legs flown in the high-fidelity force model (astro/full.py), and re-targeted there.

``fly_leg_by_leg``: each leg from the plan's own state at the previous flyby (its aim point and
flyby velocity; the servicer's initial state for the first), its impulses as planned: how far each
flyby lands from its aim point and from its target. ``fly_open_loop``: the whole chain from the
initial state, no re-targeting. ``retarget``: leg after leg, from where the previous leg really
arrived, the leg's six impulse components re-solved so that the flyby reaches its aim point in the
full model: a quasi-Newton iteration whose residual is one full-model flight of the leg and whose
Jacobian is the J2 model's (plans/shooting.py: compiled, milliseconds), minimum-norm steps. The
J2 Jacobian is within a few per cent of the full model's on a leg, so each iteration cuts the miss
by an order of magnitude or more. ``refine``: a plan corrected under J2 made a full-model
plan by ``retarget`` (the pipeline's step after the J2 correction, astro/dynamics.py ``refined``).
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass

import numpy as np

from msfi_core.astro import dynamics
from msfi_core.astro.full import Flight, force_model_section
from msfi_core.astro.sun import sun_direction
from msfi_core.model.constraints import FlownLeg, holds, limit, measured
from msfi_core.model.rocket import exhaust_m_s, propellant_kg
from msfi_core.plans import shooting
from msfi_core.plans.plan import add_approaches


@dataclass
class Leg:
    times: tuple              # (start, first impulse, second impulse, flyby), s after the epoch
    dv: np.ndarray            # (6,) km/s, both impulses
    aim: np.ndarray           # (3,) km: where the flyby is aimed (the target plus the standoff)
    v_flyby: np.ndarray       # (3,) km/s: the plan's servicer velocity at the flyby
    target: np.ndarray        # (3,) km: the target at the flyby
    r_flyby: np.ndarray       # (3,) km: the plan's servicer position at the flyby (the aim, to a metre)


def legs_of(plan: dict) -> list[Leg]:
    out = []
    for leg in plan["legs"]:
        i1, i2 = leg["impulses"]
        fb = leg["flyby"]
        out.append(Leg((float(leg["t_start_s"]), float(i1["t_s"]), float(i2["t_s"]), float(leg["flyby_s"])),
                       np.concatenate([i1["dv_m_s"], i2["dv_m_s"]]) / 1000.0,
                       np.asarray(fb.get("aim_km", fb["r_km"]), float), np.asarray(fb["v_servicer_km_s"], float),
                       np.asarray(fb.get("r_target_km", fb["r_km"]), float), np.asarray(fb["r_km"], float)))
    return out


def _fly(flight: Flight, y0, lg: Leg, dv=None, after: list | None = None, marks: dict | None = None) -> np.ndarray:
    """The leg flown from y0 with impulses dv (default lg.dv): the state at the flyby; after: the
    states just after the two impulses appended; marks {t: None}: each set to the state at t (a
    time between the leg's start and its flyby, taken before an impulse at the same time)."""
    t0, t1, t2, te = lg.times
    x = lg.dv if dv is None else dv
    burns = [(t1, x[:3]), (t2, x[3:])]
    if not marks:
        return flight.fly(t0, y0, te, burns, after)
    events = sorted([(float(t), 0, None) for t in marks] + [(t, 1, b) for t, b in burns], key=lambda e: e[:2])
    states: list = []
    end = flight.fly(t0, y0, te, [(t, np.zeros(3) if b is None else b) for t, _, b in events], states)
    for (t, kind, _), state in zip(events, states):
        if kind == 0:
            marks[t] = state
        elif after is not None:
            after.append(state)
    return end


@dataclass
class Flown:
    end: np.ndarray           # (legs, 6): the servicer at each flyby time
    miss_aim_km: np.ndarray   # (legs,)
    miss_target_km: np.ndarray


def _flown(legs, ends) -> Flown:
    ends = np.array(ends)
    return Flown(ends, np.linalg.norm(ends[:, :3] - np.array([lg.aim for lg in legs]), axis=1),
                 np.linalg.norm(ends[:, :3] - np.array([lg.target for lg in legs]), axis=1))


def fly_each(flight: Flight, starts, legs: list[Leg], dvs=None) -> Flown:
    """Each leg flown on its own from its start state (with dvs[k], or its planned impulses)."""
    return _flown(legs, [_fly(flight, y0, lg, None if dvs is None else dvs[k])
                         for k, (y0, lg) in enumerate(zip(starts, legs))])


def fly_leg_by_leg(flight: Flight, y_init, legs: list[Leg]) -> Flown:
    """Each leg from the plan's own state at the previous flyby (the initial state for the first): its
    recorded position and velocity (a metre from the aim point after a re-solution in the full model,
    and a metre's start error grows to a hundred over a day-long leg)."""
    starts = [y_init] + [np.concatenate([lg.r_flyby, lg.v_flyby]) for lg in legs[:-1]]
    return fly_each(flight, starts, legs)


def fly_open_loop(flight: Flight, y_init, legs: list[Leg], dvs=None) -> Flown:
    ends, y = [], np.asarray(y_init, float)
    for k, lg in enumerate(legs):
        y = _fly(flight, y, lg, None if dvs is None else dvs[k])
        ends.append(y)
    return _flown(legs, ends)


def _j2_jacobian(y0, lg: Leg, x, pole) -> np.ndarray:
    """d(flyby state)/d(impulses) (6, 6) in two-body + J2, forward differences: rows 0-2 the
    position (km), 3-5 the velocity (km/s) per km/s of each impulse component."""
    st = shooting.fd_states(np.asarray(y0, float)[None], np.array([lg.times], float), np.asarray(x, float)[None],
                            pole, 1.0, np.zeros(3), (False,))
    return ((st.imp[0][:, :6] - st.end[0][:6]) / shooting.EPS_KM_S).T


#: a re-solved leg that holds its flyby velocity holds it within this (km/s): the J2 plan's relative
#: speed and sun angle, checked against their bounds there, then move by under a thousandth of a degree
HOLD_V_KM_S = 1e-5
#: _solve_leg's balance: the weight of the aim point's rows against the impulses' and velocity's
BALANCE_AIM_WEIGHT = 1e4


#: _solve_leg's backtracking: a step that flies farther from the aim is halved, up to this many
#: times, each half a flight (the first that comes nearer kept). A leg from a start 8 m/s off its
#: plan (a 400 km Monte Carlo's, after a 12 m/s correction burn) missed by 1,951 km, and its full
#: steps went to 3,519, 7,231 and 19,046 km, ending on a 517 m/s first impulse for a ~10 m/s change
HALVINGS = 4
#: the merit of a step with the velocity held: a metre per second weighs as a kilometre
V_MERIT_S = 1000.0


def _step(jac, end, x, x0, lg: Leg, hold_velocity: bool, balance: float | None) -> np.ndarray:
    """The quasi-Newton step of _solve_leg's impulses x from the flight's end on the Jacobian jac."""
    if balance is not None and not hold_velocity:
        # the aim point's rows weighted to an equality (their entries are 1e3-1e5 km per km/s)
        w = math.sqrt(balance)
        a = np.vstack([BALANCE_AIM_WEIGHT * jac[:3], w * jac[3:], np.eye(6)])
        b = np.concatenate([BALANCE_AIM_WEIGHT * (lg.aim - end[:3]), w * (lg.v_flyby - end[3:]), x0 - x])
        return np.linalg.lstsq(a, b, rcond=None)[0]
    if hold_velocity:
        # least squares: a singular system (e.g. impulses at the same point of the orbit) takes its
        # minimum-norm step, and the leg falls back to its position alone if it does not converge
        return np.linalg.lstsq(jac, np.concatenate([lg.aim - end[:3], lg.v_flyby - end[3:]]), rcond=None)[0]
    return np.linalg.lstsq(jac[:3], lg.aim - end[:3], rcond=None)[0]


def _solve_leg(flight: Flight, y, lg: Leg, pole, tol: tuple, max_iter: int, hold_velocity: bool,
               balance: float | None = None, x_first=None, marks: dict | None = None):
    """(miss km, impulses, end state, states after the impulses, iterations, whether it reached tol)
    of one leg re-solved from y to tol = (km, km/s: the flyby velocity's, held): the flyby at its aim
    point, and with hold_velocity also at the plan's flyby velocity (six equations in the six impulse
    components), else by minimum-norm steps on the position alone. balance (hold_velocity False):
    each step the least |change of the impulses from lg.dv|^2 + balance x |change of the flyby
    velocity from lg.v_flyby|^2 that reaches the aim point (both in km/s): 0 is the position alone's
    least change of the impulses, a large one holds the velocity. A step that flies farther from
    the aim (V_MERIT_S) is halved (HALVINGS), the last half kept if none comes nearer. x_first: the impulses flown
    first (default lg.dv; e.g. lg.dv moved by a cheaper model's own change of its solution,
    montecarlo.py); the balance's change is still counted from lg.dv. marks {t: None}: set to the
    states at those times of the flight answered (_fly)."""
    tol_km, v_tol = tol
    x0 = lg.dv.copy()
    x = x0.copy() if x_first is None else np.asarray(x_first, float).copy()
    after: list = []
    seen = dict.fromkeys(marks) if marks else None
    end = _fly(flight, y, lg, x, after, seen)

    def misses(end):
        return float(np.linalg.norm(end[:3] - lg.aim)), float(np.linalg.norm(end[3:] - lg.v_flyby))

    def done(m):
        return m[0] <= tol_km and (not hold_velocity or m[1] <= v_tol)

    def merit(m):
        return m[0] + (V_MERIT_S * m[1] if hold_velocity else 0.0) if math.isfinite(m[0] + m[1]) else math.inf

    m = misses(end)
    best = (m, x, end, after, seen)
    it = 0
    while not done(best[0]) and it < max_iter:
        it += 1
        step = _step(_j2_jacobian(y, lg, x, pole), end, x, x0, lg, hold_velocity, balance)
        if not np.all(np.isfinite(step)):
            break
        for half in range(HALVINGS + 1):           # the step, else its halves, the first that comes nearer
            trial, after_t = x + step * 0.5 ** half, []
            seen_t = dict.fromkeys(marks) if marks else None
            end_t = _fly(flight, y, lg, trial, after_t, seen_t)
            m_t = misses(end_t)
            if merit(m_t) < merit(m) or done(m_t) or half == HALVINGS:
                break
        x, end, m = trial, end_t, m_t
        if (m[0], m[1] if hold_velocity else 0.0) < (best[0][0], best[0][1] if hold_velocity else 0.0) or \
                (done(m) and not done(best[0])):
            best = (m, x, end, after_t, seen_t)
    (miss, _), x, end, after, seen = best
    if marks is not None and seen:
        marks.update(seen)
    return miss, x, end, after, it, done(best[0])


@dataclass
class Retargeted:
    dvs: list                 # per leg (6,) km/s
    flown: Flown              # the chain flown with them (the correction's integrator)
    iterations: list
    seconds: list             # per leg
    after: list               # per leg: the states just after its two impulses
    held: list                # per leg: whether its flyby velocity was held (else its position alone)
    balances: list            # per leg: the balance its solution took (solve_leg), or None


#: solve_leg's ladder: where neither the aim point alone nor the flyby velocity held keeps every bound
#: of a leg, the balances (_solve_leg) tried in turn, the first that does kept (a 400 km, 28.5 deg
#: leg: the aim point alone 199.92 km perigee, the J2 velocity held 194.7 (its first arc moves in
#: the full model), balance 1 198.5, 100 201.09 against the bound of 200)
BALANCES = (1.0, 10.0, 100.0, 1000.0)


def first_guess(flight, start, y, lg: Leg, pole, hold_velocity: bool = False, balance: float | None = None):
    """The impulses to fly first from y on a leg whose impulses lg.dv reach its aim point from start
    in the model solving it: lg.dv plus the change of a cheaper model's own solution of the leg (flight:
    the J2 model's compiled leg flights, a millisecond each) from start to y, both solved as
    _solve_leg solves it (hold_velocity, balance). A start 5 m/s off misses by 1,000 km, and the J2
    model's Jacobian alone (0.1 % from the full model's there) leaves 5-15 % of that to the nonlinear
    terms, which the J2 model's own solution carries: measured on an SSO plan's Monte Carlo, the full
    model's flights per re-target 3.2 -> 1.0. None where either J2 solution does not converge."""
    sol = [_solve_leg(flight, yy, lg, pole, (shooting.POS_TOL_KM, shooting.VEL_TOL_KM_S), 20, hold_velocity,
                      balance=balance) for yy in (start, y)]
    if not (sol[0][5] and sol[1][5]):
        return None
    return lg.dv + (sol[1][1] - sol[0][1])


@dataclass(frozen=True)
class Guide:
    """What leads a chain's legs' first impulses (first_guess): the J2 model's leg flights, and per
    leg the state its planned impulses reach its aim point from in the model solving it (the plan's
    own flyby before it; None where not known)."""
    flight: object
    starts: tuple
    pole: np.ndarray

    def first(self, k: int, y, lg: Leg):
        """For leg k from y: (hold_velocity, balance) -> the impulses to fly first (or None); None when
        leg k's start is not known."""
        start = self.starts[k] if 0 <= k < len(self.starts) else None
        if start is None:
            return None
        return lambda hold, balance: first_guess(self.flight, start, y, lg, self.pole, hold, balance)


def solve_leg(flight: Flight, y, lg: Leg, pole, tol: tuple, max_iter: int, accept=None, hold_velocity: bool = False,
              held_first: bool = False, first=None):
    """One leg re-solved from y by the re-target's policy, to tol = (km, km/s held): (miss km, impulses, end state, states after
    the impulses, iterations, whether its flyby velocity was held, the balance used or None). With
    accept(x, end, after) -> bool, first on its position alone (the least change of its impulses),
    kept when it converges and accept holds (the leg's bounds, ``bounds_hold``), else at its flyby
    velocity, kept when that converges and holds them, else on its position with each balance of
    BALANCES in turn (the least change of the impulses and of the flyby velocity, weighed), the
    first that converges and holds them kept; where none does, the velocity held if it converged
    (else the position alone): the caller reports the bound it breaks. held_first (with accept): the
    flyby velocity held is tried before the position alone (a leg whose re-solution on its position
    broke a mission check: pipeline.py _refined). Without accept: at its flyby velocity when
    hold_velocity (on its position alone if that does not converge), else on its position alone.
    first: (hold_velocity, balance) -> the impulses each solution flies first (Guide.first)."""
    def solved(hold: bool, balance: float | None = None):
        return _solve_leg(flight, y, lg, pole, tol, max_iter, hold, balance=balance,
                          x_first=first(hold, balance) if first is not None else None)

    if accept is not None:
        held = solved(True) if held_first else None
        if held is not None and held[5] and accept(*held[1:4]):
            return (*held[:4], held[4], True, None)
        miss, x, end, after, it, ok = solved(False)
        if ok and accept(x, end, after):
            return miss, x, end, after, it + (held[4] if held else 0), False, None
        if held is None:
            held = solved(True)
            if held[5] and accept(*held[1:4]):
                return (*held[:4], it + held[4], True, None)
        it += held[4]
        for balance in BALANCES:
            tried = solved(False, balance)
            it += tried[4]
            if tried[5] and accept(*tried[1:4]):
                return (*tried[:4], it, False, balance)
        if held[5] or (not ok and held[0] < miss):
            return (*held[:4], it, True, None)
        return miss, x, end, after, it, False, None
    miss, x, end, after, it, ok = solved(hold_velocity)
    hold = hold_velocity and ok
    if hold_velocity and not ok:
        miss, x, end, after, more, _ = solved(False)
        it += more
    return miss, x, end, after, it, hold, None


@dataclass(frozen=True)
class Again:
    """A chain of legs re-solved again (``retarget``): the legs (indices from 0) whose flyby velocity
    held is tried first, and an earlier Retargeted of the same legs whose legs before the first of
    them are kept as they were (not flown again; None: every leg solved)."""
    held_first: frozenset
    kept: Retargeted | None = None


def retarget(flight: Flight, y_init, legs: list[Leg], pole, tol: tuple = (1e-3, HOLD_V_KM_S), max_iter: int = 8,
             hold_velocity: bool = False, accept=None, again: Again | None = None,
             guide: Guide | None = None) -> Retargeted:
    """Each leg's impulses re-solved in the full model from where the previous leg arrived (module
    docstring), by ``solve_leg`` to tol (km, km/s held); accept(k, x, end, after) -> bool, k the leg's index from 0 (the
    leg's bounds, ``bounds_hold``); again: the legs held first and kept (``Again``); guide: what
    leads each leg's first impulses (``Guide``). A leg that does not reach tol_km in max_iter
    iterations keeps its best iterate."""
    pole = np.ascontiguousarray(pole, float)
    y, dvs, ends, its, secs, afters, held, balances = np.asarray(y_init, float), [], [], [], [], [], [], []
    held_first = again.held_first if again is not None else frozenset()
    kept = again.kept if again is not None else None
    first = min(held_first, default=0) if kept is not None else 0
    if first:
        dvs, its, secs, afters, held, balances = (list(a[:first]) for a in (
            kept.dvs, kept.iterations, kept.seconds, kept.after, kept.held, kept.balances))
        ends = list(kept.flown.end[:first])
        y = np.asarray(ends[-1], float)
    for k, lg in enumerate(legs):
        if k < first:
            continue
        t = time.perf_counter()
        leg_accept = None if accept is None else (lambda x, end, after, k=k: accept(k, x, end, after))
        _, x, end, after, it, hold, balance = solve_leg(flight, y, lg, pole, tol, max_iter, leg_accept,
                                                        hold_velocity, held_first=k in held_first,
                                                        first=guide.first(k, y, lg) if guide is not None else None)
        balances.append(balance)
        dvs.append(x)
        ends.append(end)
        afters.append(tuple(after))
        its.append(it)
        held.append(bool(hold))
        secs.append(time.perf_counter() - t)
        y = end
    return Retargeted(dvs, _flown(legs, ends), its, secs, afters, held, balances)


#: a leg is re-solved in the full model until it reaches its aim point within RETARGET_TOL_KM in the
#: correction's integrator; one left beyond REFINE_TOL_KM makes its plan infeasible (a "correction"
#: violation after "full correction")
RETARGET_TOL_KM = 1e-3
REFINE_TOL_KM = 1e-2


def _leg_values(scenario, target, te: float, x, end, after, sun_at=None):
    """(the value of each bounded constraint on a leg flown with impulses x (km/s) to the flyby state
    end, after its impulses' states; the target's position and velocity at the flyby te)."""
    r_t, v_t = (np.asarray(a, float)[0] for a in target.states(np.array([te])))
    sun = np.asarray(sun_at(np.array([te]))[0] if sun_at is not None else sun_direction(*scenario.clock.tt(te)), float)
    x = np.asarray(x, float) * 1000.0
    return measured(FlownLeg(x[:3], x[3:], end[3:] - v_t, end[:3] - r_t, sun, tuple(after))), r_t, v_t


def bounds_hold(scenario, legs: list[Leg], target_ids: list, sun_at=None):
    """retarget's accept: whether a leg re-solved on its position alone holds every bound of its
    leg (the sun angle, the relative speed, the perigee, the impulses; the flyby's distance as at its
    aim point: the closest approach is found after)."""
    c = scenario.constraints
    targets = {t.id: t for t in scenario.build_targets(list(dict.fromkeys(target_ids)))}

    def accept(k, x, end, after) -> bool:
        values, _, _ = _leg_values(scenario, targets[target_ids[k]], legs[k].times[3], x, end, after, sun_at)
        return all(holds(name, value, c) for name, value in values.items())
    return accept


def write_resolved(scenario, out: dict, legs: list[Leg], done: Retargeted, bound, pole, sun_at=None, *,
                   prior: str, record: str, after: str) -> tuple[list, float]:
    """Legs re-solved by ``retarget`` into plan ``out`` (in place): each leg's impulses, its flyby
    state, its constraints measured again on the legs as flown, its approach found on the bound
    model's coast (plans/plan.py add_approaches); the values before under leg[prior] (dv, flyby
    state, sun angle, relative speed, perigee), the solve under leg[record] (iterations, miss,
    seconds). Returns (the violations found, after ``after``; a leg left beyond REFINE_TOL_KM of its
    aim is a "correction" one, the total dv m/s); the plan's total dv and propellant are set."""
    c = scenario.constraints
    targets = {t.id: t for t in scenario.build_targets([leg["target"] for leg in out["legs"]])}
    violations, total, rows = [], 0.0, []
    for k, (leg, x, end, aft) in enumerate(zip(out["legs"], done.dvs, done.flown.end, done.after), start=1):
        fb = leg["flyby"]
        te = float(leg["flyby_s"])
        i1, i2 = leg["impulses"]
        leg[prior] = {"dv_m_s": [list(i1["dv_m_s"]), list(i2["dv_m_s"])], "r_km": list(fb["r_km"]),
                      "v_servicer_km_s": list(fb["v_servicer_km_s"]), "asl_deg": fb["asl_deg"],
                      "rel_vel_km_s": fb["rel_vel_km_s"], "perigee_alt_min_km": leg.get("perigee_alt_min_km")}
        i1["dv_m_s"] = [float(q) * 1000.0 for q in x[:3]]
        i2["dv_m_s"] = [float(q) * 1000.0 for q in x[3:]]
        values, r_t, v_t = _leg_values(scenario, targets[leg["target"]], te, x, end, aft, sun_at)
        rows.append(values)
        fb.update(r_km=[float(q) for q in end[:3]], v_servicer_km_s=[float(q) for q in end[3:]],
                  v_target_km_s=[float(q) for q in v_t], r_target_km=[float(q) for q in r_t],
                  aim_km=[float(q) for q in legs[k - 1].aim], asl_deg=values["asl"],
                  rel_vel_km_s=values["relative_velocity"])
        leg["perigee_alt_min_km"] = values["perigee"]
        miss = float(done.flown.miss_aim_km[k - 1])
        leg[record] = {"iterations": int(done.iterations[k - 1]), "miss_km": miss,
                       "seconds": float(done.seconds[k - 1]), "velocity_held": bool(done.held[k - 1]),
                       "balance": done.balances[k - 1]}
        total += float(np.linalg.norm(x[:3]) + np.linalg.norm(x[3:])) * 1000.0
        if miss > REFINE_TOL_KM:
            violations.append({"leg": k, "constraint": "correction", "value": miss, "limit": REFINE_TOL_KM,
                               "target": leg["target"], "after": after})
    # the closest approach about each flyby, found on the model's coast (plans/plan.py)
    add_approaches(scenario, out["legs"], targets, bound.propagate, pole)
    for k, (leg, values) in enumerate(zip(out["legs"], rows), start=1):
        values["flyby_distance"] = leg["flyby"]["distance_km"] = float(leg["approach"]["distance_km"])
        for name, value in values.items():
            if not holds(name, value, c):
                violations.append({"leg": k, "constraint": name, "value": value, "limit": limit(name, c),
                                   "target": leg["target"], "after": after})
    sv = scenario.servicer
    out["total_dv_m_s"] = total
    out["fuel_kg"] = float(propellant_kg(sv.mass_kg, exhaust_m_s(sv), total))
    return violations, total


def refine(scenario, plan: dict, sun_at=None, again: Again | None = None):
    """A copy of a plan corrected under J2 (plans/correct.py) with every leg re-solved in the full
    model (``retarget``: the chain from the servicer's initial state, each leg from where the one
    before it arrived, to its aim point by the least change of its impulses, and at the J2 plan's
    flyby velocity, whose relative speed and sun angle were checked there, where that breaks a bound
    of the leg: ``bounds_hold``), its constraints measured
    again on the legs as flown there and its approaches found there (``write_resolved``). The J2
    solution stays in each leg's "j2" section; plan["dynamics"]["refined"] says what was done. The
    plan's mission-level screens of the J2 stage are dropped with their findings (its "safety"
    section): the caller screens it in the full model (pipeline.py _checked: the whole-mission
    keep-out, the missed-burn drift, the conjunction screen, the dv budget). again: the legs
    re-solved at their J2 flyby velocity first (``solve_leg``), the legs before them as an earlier
    refine of the same plan solved them (``Again``). Returns (the plan, the Retargeted of its legs)."""
    t_start = time.perf_counter()
    out = copy.deepcopy(plan)
    bound = dynamics.of_scenario(scenario)
    pole = scenario.pole()
    y_init = np.concatenate([scenario.servicer.r0, scenario.servicer.v0]).astype(float)
    legs = legs_of(out)
    done = retarget(bound.flight(), y_init, legs, pole, tol=(RETARGET_TOL_KM, HOLD_V_KM_S),
                    accept=bounds_hold(scenario, legs, [leg["target"] for leg in out["legs"]], sun_at),
                    again=again)
    # kept: a missing transfer; the legs' bounds are measured again here, the screens and the dv
    # budget by the caller
    kept = [v for v in out.get("violations", []) if v.get("constraint") == "transfer"]
    found, _ = write_resolved(scenario, out, legs, done, bound, pole, sun_at, prior="j2", record="refinement",
                              after="full correction")
    out["violations"] = kept + found
    out["feasible"] = not out["violations"] and len(out["legs"]) == len(plan["sequence"])
    out.pop("safety", None)
    out["dynamics"] = dict(plan.get("dynamics", {}), model=dynamics.FULL.name,
                           force_model=force_model_section(bound.force_model),
                           refined={"method": "each leg's impulses re-solved in the full model from where the leg "
                                              "before it arrived, to its aim point (and at its flyby velocity where "
                                              "the aim point alone breaks a bound of the leg; quasi-Newton, J2 "
                                              "Jacobians; plans/hifi.py)",
                                    "j2_total_dv_m_s": float(plan["total_dv_m_s"]),
                                    "seconds": time.perf_counter() - t_start,
                                    "max_miss_km": float(done.flown.miss_aim_km.max(initial=0.0)),
                                    "iterations": [int(i) for i in done.iterations]})
    return out, done
