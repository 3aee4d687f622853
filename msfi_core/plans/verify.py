"""Independent verification of a plan, without the optimiser's Kepler/Lambert path.

From the scenario's servicer state at the epoch, scipy's DOP853 (rtol 1e-12, atol 1e-12 km,
km/s) integrates the motion in the scenario's dynamics model (two-body, or two-body + J2 about the
pole of the epoch: the acceleration of astro/j2.py, integrated here by scipy, not by the compiled
RK4 that made the plan), adding each impulse of the plan at its time. Targets are re-derived from
the scenario on their own: element targets by the same DOP853 integration from their epoch state,
TLE targets by SGP4 (TEME -> GCRF).

Leg by leg: leg 1 starts from the scenario's servicer state; leg k+1 starts from leg k's verified
flyby state, i.e. the target's position there and the plan's servicer velocity, which the check of
leg k found within 1 km and 1 mm/s of the re-propagation. (A fixed sequence of impulses flown
open-loop over days is ill-conditioned: along-track errors grow by about 3 n dt per leg, so the
integrator's 1e-12 rounding reaches kilometres after several multi-revolution legs even for an
exact plan. The open-loop miss of the whole chain is reported per leg as ``open_loop_miss_km``,
for information; it is not part of the verdict.) At each flyby it checks:

- miss: the servicer within 1 km of the flyby's aim point (two_body), 0.1 km (j2: the corrected
  plan's goal); the aim point is the target, or the standoff from it (model/standoff.py): the
  plan's ``flyby.aim_km`` once checked here to be the standoff from the re-derived target (to 10 m)
  on its sunlit side (radial, or turned across the relative velocity by the J2 correction), else
  the radial point of model/standoff.py (plans written before aim_km);
- the closest approach to the target about the flyby, by root-finding on the range rate of this
  re-propagation (plans/approach.py), outside the keep-out (the table's flyby_distance row) and
  as the plan reports it;
- the reported flyby velocities and angles agree with the re-propagated ones;
- ASL >= asl_min and relative speed <= rel_vel_max (from the re-propagated velocities);
- every impulse <= dv_max; the osculating perigee of every coast arc >= R_E + perigee_alt_min;
- leg durations in [leg_time_min, leg_time_max]; t1 >= t_start + initial slide,
  t2 - t1 >= minimum spacing, flyby - t2 >= end slide;
- the flyby point lit (cylindrical shadow, analytic sun);
- totals: total dv, propellant mass and mission time as reported.

Over the whole mission (TLE targets, as the planner's check): the keep-out, every coast
of this re-propagation as dense output against every target (plans/drift.py's filter and
range-rate roots; report ``keep_out``), and the missed-burn drift after every impulse (report
``missed_burn``).

Several states share one integration where that is the same motion: each coast carries the
open-loop chain beside the leg (``_coast_both``), and the drifts fly up to DRIFT_BATCH at a time in
shifted times (``_drifts``; the models are autonomous), each call's tolerance divided by the root of
its number of states. On a 30-leg plan of 30 TLE targets this (with plans/drift.py's TleSet) took
the verification from 25.2-31.2 s to 11.5-15.3 s, with the same verdicts (docs/RESULTS.md).

``verify_plan`` returns a report dict (``ok`` true if and only if every check holds), also written
into the plan's ``verification`` section by ``msfi plan``.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.integrate import solve_ivp

from msfi_core.astro import dynamics
from msfi_core.astro.full import CORRECTION, integrator_label
from msfi_core.astro.sun import in_shadow, sun_direction
from msfi_core.astro.targets import J2Target, KeplerTarget
from msfi_core.astro.timescales import MissionClock
from msfi_core.model.constraints import BY_NAME, FlownLeg, holds, limit, measured
from msfi_core.model.rocket import exhaust_m_s, propellant_kg
from msfi_core.model.scenario import Scenario
from msfi_core.model.standoff import ACROSS_MIN_SINE, aim_offset, aim_point, phase_angle_deg
from msfi_core.plans.approach import FLYBY_STEP_S, closest
from msfi_core.plans.drift import TleSet, drift_approaches, sample_offsets
from msfi_core.plans.plan import APPROACH_SPAN_S

# the tolerances of the constraints' bounds are their rows' verify_tol (model/constraints.py)
TOL = {"time_s": 1e-3,
       "report_asl_deg": 1e-2, "report_rel_km_s": 1e-4, "report_v_km_s": 1e-6, "total_m_s": 1e-6,
       "fuel_kg": 1e-6, "report_approach_km": 0.05, "aim_km": 0.01}
METHOD = "scipy DOP853 re-propagation, rtol 1e-12, atol 1e-12"
#: the missed-burn drift's tolerance (plans/drift.py): metres after a day, against a 1 km keep-out
DRIFT_TOL = 1e-10
#: how many drifts one DOP853 integration carries at most (_drifts; the tolerance divided by the
#: root of their number, so that each drift's own error stays within DRIFT_TOL's)
DRIFT_BATCH = 64


_rhs = dynamics.TWO_BODY.rhs(None)


class _Solution:
    """One integration: success, message, the end state y_end, and states(ts) -> (6 n, len(ts)) of
    its dense output (None unless asked)."""

    def __init__(self, success, message, y_end, states=None):
        self.success, self.message, self.y_end, self.states = success, message, y_end, states


def _solve(rhs, t_from, t_to, y, tol, dense) -> _Solution:
    """The verifier's one integration: scipy's DOP853 (rtol = atol = tol) of a numpy right-hand side,
    or, for the full model (rhs with a ``solve``: astro/dynamics.py BoundFull.rhs), brahe at its
    VERIFY tolerances (astro/full.py), each stacked state on its own."""
    if hasattr(rhs, "solve"):
        try:
            end, states = rhs.solve(t_from, t_to, y, dense)
        except Exception as exc:                   # brahe's errors (e.g. a coast into the Earth)
            return _Solution(False, str(exc), None)
        return _Solution(bool(np.all(np.isfinite(end))), "not finite", end,
                         None if states is None else (lambda ts, f=states: f(ts).T))
    sol = solve_ivp(rhs, (t_from, t_to), y, method="DOP853", rtol=tol, atol=tol, dense_output=dense)
    return _Solution(sol.success, sol.message, sol.y[:, -1] if sol.success else None,
                     sol.sol if (dense and sol.success) else None)


def _coast(y, t_from, t_to, rhs=_rhs, dense=None):
    """The state after coasting from y at t_from to t_to; dense (a list): (t_from, t_to, states
    over the coast as a function of a time array -> (r, v)) appended, from the same integration."""
    if t_to == t_from:
        return y.copy()
    sol = _solve(rhs, t_from, t_to, y, 1e-12, dense is not None)
    if not sol.success:
        raise RuntimeError(f"the integration failed from {t_from} to {t_to}: {sol.message}")
    if dense is not None:
        def states(ts, sol=sol):
            out = sol.states(np.asarray(ts, dtype=float)).T
            return out[:, :3], out[:, 3:]
        dense.append((t_from, t_to, states))
    return sol.y_end


def _open(y, t_from, t_to, rhs):
    """_coast of the open-loop chain, for information only: NaN where DOP853 gives up (a chain
    flown open-loop over days may end inside the Earth)."""
    if not np.all(np.isfinite(y)):
        return y
    try:
        return _coast(y, t_from, t_to, rhs)
    except RuntimeError:
        return np.full(6, np.nan)


class _TargetStates:
    """Target states at given times, derived independently of the optimiser."""

    def __init__(self, scenario: Scenario, rhs):
        self.by_id = {t.id: t for t in scenario.build_targets()}
        self.rhs = rhs
        self.tle_set = None          # the TLE targets sampled together (plans/drift.py), once asked

    def at(self, tid: str, t: float):
        target = self.by_id[tid]
        if isinstance(target, (KeplerTarget, J2Target)):
            y = _coast(np.concatenate([target.r0, target.v0]), 0.0, t, self.rhs)
            return y[:3], y[3:]
        r, v = target.states(np.array([t]))
        return r[0], v[0]

    def over(self, tid: str, t_lo: float, t_hi: float):
        """The target's states over [t_lo, t_hi] as a function of a time array -> (r, v): SGP4, or
        DOP853's dense output from its state at t_lo."""
        target = self.by_id[tid]
        if not isinstance(target, (KeplerTarget, J2Target)):
            return target.states
        return _dense(np.concatenate(self.at(tid, t_lo)), t_lo, t_hi, self.rhs)


def _finite(x):
    return x if math.isfinite(x) else None


def _dense(y, t_from, t_to, rhs, tol: float = 1e-12):
    """DOP853 (rtol = atol = tol) from state y at t_from over [t_from, t_to] (either way): a
    function of a time array -> (r (n, 3), v (n, 3))."""
    sol = _solve(rhs, t_from, t_to, y, tol, True)
    if not sol.success:
        raise RuntimeError(f"the integration failed from {t_from} to {t_to}: {sol.message}")

    def states(ts):
        out = sol.states(np.asarray(ts, dtype=float)).T
        return out[:, :3], out[:, 3:]
    return states


def _approach(k, plan, y, t_e, targets, rhs, scenario):
    """The closest approach to leg k's target about its flyby (root-finding on the range rate of
    this re-propagation: the servicer from its re-propagated flyby state y, both ways over the coast
    about it, as plans/plan.py add_approaches' window)."""
    legs = plan["legs"]
    leg = legs[k - 1]
    t_hi = float(legs[k]["impulses"][0]["t_s"]) if k < len(legs) else t_e + scenario.constraints.initial_slide_s
    lo = max(float(leg["impulses"][1]["t_s"]), t_e - APPROACH_SPAN_S)
    hi = min(t_hi, t_e + APPROACH_SPAN_S)
    before, after = _dense(y, t_e, lo, rhs), _dense(y, t_e, hi, rhs)
    target = targets.over(leg["target"], lo, hi)

    def relative(ts):
        ts = np.asarray(ts, dtype=float)
        rs, vs = np.empty((ts.size, 3)), np.empty((ts.size, 3))
        early = ts < t_e
        if early.any():
            rs[early], vs[early] = before(ts[early])
        if (~early).any():
            rs[~early], vs[~early] = after(ts[~early])
        rt, vt = target(ts)
        return rs - rt, vs - vt
    return closest(relative, lo, hi, FLYBY_STEP_S)


def _epoch_gap_s(text, clock) -> float | None:
    """|plan epoch - scenario epoch| in s, None if the plan's epoch is not a UTC time."""
    try:
        other = MissionClock.from_iso(text)
    except (ValueError, TypeError):
        return None
    return abs((other.tt1 - clock.tt1) + (other.tt2 - clock.tt2)) * 86400.0


class _Failures:
    """The failures found so far, each as a line ("leg k: ...")."""

    def __init__(self, constraints):
        self.c = constraints
        self.lines: list[str] = []

    def __call__(self, leg, what):
        self.lines.append(f"leg {leg}: {what}" if leg else what)

    def check(self, leg, name, value):
        """A constraint of model/constraints.py on a re-propagated value (its units), within its
        row's verify_tol."""
        con = BY_NAME[name]
        if not holds(name, value, self.c, con.verify_tol):
            self(leg, f"{name} is {value:.6g} {con.unit} ({'>' if con.sense == 'max' else '<'} "
                      f"{limit(name, self.c):g} {con.unit}: {con.doc})")


def _plan_level_failures(scenario, plan, targets, model, fail) -> str | None:
    """What stops the verification before any leg (returned), and what is wrong with the plan as a
    whole (added to fail)."""
    unknown = [leg["target"] for leg in plan["legs"] if leg["target"] not in targets.by_id]
    if unknown:
        return f"unknown target(s) {unknown[:10]}"
    epoch_gap = _epoch_gap_s(plan.get("epoch"), scenario.clock)
    if epoch_gap is None or epoch_gap > TOL["time_s"]:
        what = "is not a UTC time" if epoch_gap is None else f"is {epoch_gap:.3f} s from the scenario's"
        return f"the plan's epoch {str(plan.get('epoch'))[:40]!r} {what} ({scenario.epoch})"
    if len(plan["legs"]) != len(scenario.targets) or sorted(plan["sequence"]) != sorted(scenario.target_ids()):
        fail(0, f"the plan visits {len(plan['legs'])} of the scenario's {len(scenario.targets)} targets")
    planned = (plan.get("dynamics") or {}).get("model", dynamics.TWO_BODY.name)
    if planned != model:
        fail(0, f"the plan was made in the {planned} model, the scenario's is {model}")
    elif dynamics.model(model).refined:
        # flown in the plan's own force model and servicer: the scenario's, else a failure naming the key
        theirs = dynamics.of_plan(plan)
        ours = dynamics.of_scenario(scenario)
        for what, a, b in (("servicer", theirs.craft, ours.craft), ("dynamics.force_model", theirs.force_model,
                                                                     ours.force_model)):
            for key in a.__dataclass_fields__:
                if getattr(a, key) != getattr(b, key):
                    fail(0, f"the plan's {what}.{key} is {getattr(a, key)!r}, the scenario's {getattr(b, key)!r}")
    if plan.get("violations"):
        fail(0, f"the plan reports {len(plan['violations'])} constraint violation(s)")
    return None


def _leg_times_ok(k, leg, t, c, fail) -> bool:
    """The leg's times against the windows and slides (failures added); False: not flown further."""
    t_s, t_e = float(leg["t_start_s"]), float(leg["flyby_s"])
    t1, t2 = (float(i["t_s"]) for i in leg["impulses"])
    if abs(t_s - t) > TOL["time_s"]:
        fail(k, f"starts at {t_s:.3f} s, the previous flyby was at {t:.3f} s")
    dur = t_e - t_s
    if not (c.leg_time_min_h * 3600 - TOL["time_s"] <= dur <= c.leg_time_max_h * 3600 + TOL["time_s"]):
        fail(k, f"duration {dur / 3600:.3f} h outside [{c.leg_time_min_h}, {c.leg_time_max_h}] h")
    if t1 - t_s < c.initial_slide_s - TOL["time_s"]:
        fail(k, f"first impulse {t1 - t_s:.1f} s after the leg start (< {c.initial_slide_s} s)")
    if t2 - t1 < c.min_impulse_spacing_s - TOL["time_s"]:
        fail(k, f"impulses {t2 - t1:.1f} s apart (< {c.min_impulse_spacing_s} s)")
    if t_e - t2 < c.end_slide_s - TOL["time_s"]:
        fail(k, f"second impulse {t_e - t2:.1f} s before the flyby (< {c.end_slide_s} s)")
    if not (t_s <= t1 <= t2 <= t_e) or dur > c.leg_time_max_h * 3600 + TOL["time_s"] or abs(t_s - t) > TOL["time_s"]:
        fail(k, "its times are out of order or outside the leg window: not propagated further")
        return False
    return True


def _coast_both(y, y_open, t_from, t_to, rhs, dense=None):
    """(_coast of y, _open of y_open) over [t_from, t_to]: one integration of both states (12
    components over the same times, the tolerance divided by the root of 2, as _drifts) while the
    open-loop chain is finite (a 30-leg verification 14.4 s with two integrations per coast, 11.5 s
    with one); if it fails, each on its own."""
    if t_to == t_from or not np.all(np.isfinite(y_open)):
        return _coast(y, t_from, t_to, rhs, dense), _open(y_open, t_from, t_to, rhs)
    tol = 1e-12 / math.sqrt(2.0)
    sol = _solve(rhs, t_from, t_to, np.concatenate([y, y_open]), tol, dense is not None)
    if not sol.success:
        return _coast(y, t_from, t_to, rhs, dense), _open(y_open, t_from, t_to, rhs)
    if dense is not None:
        def states(ts, sol=sol):
            out = sol.states(np.asarray(ts, dtype=float))[:6].T
            return out[:, :3], out[:, 3:]
        dense.append((t_from, t_to, states))
    return sol.y_end[:6], sol.y_end[6:]


def _fly_leg(leg, y, y_open, t, total, rhs, row, dense=None):
    """The leg re-propagated from state y at t (and the open-loop chain's y_open), each impulse
    added at its time; dense: each coast's dense output appended (_coast). Returns (y, y_open at the
    flyby, the states just after each impulse, total dv so far with this leg's impulses added [m/s])."""
    t1, t2, t_e = float(leg["impulses"][0]["t_s"]), float(leg["impulses"][1]["t_s"]), float(leg["flyby_s"])
    after = []
    y, y_open = _coast_both(y, y_open, t, t1, rhs, dense)
    for q, (imp, tq) in enumerate(zip(leg["impulses"], (t1, t2)), start=1):
        if q == 2:
            y, y_open = _coast_both(y, y_open, t1, t2, rhs, dense)
        dv = np.asarray(imp["dv_m_s"], dtype=float)
        mag = float(np.linalg.norm(dv))
        total += mag
        row[f"dv{q}_m_s"] = mag
        y = y.copy()
        y[3:] += dv / 1000.0
        y_open = y_open.copy()
        y_open[3:] += dv / 1000.0
        after.append(y.copy())
    y, y_open = _coast_both(y, y_open, t2, t_e, rhs, dense)
    return y, y_open, tuple(after), total


def _check_flyby(k, leg, y, target, s, after, tols, fail, row, approach):
    """Every constraint of the table on the re-propagated leg (its impulses, the states after
    them, the flyby state y; the flyby distance is the closest approach found on this
    re-propagation), the lighting, and what the plan reports of the flyby. target: its (r, v); tols:
    the model's (position km, velocity km/s) tolerances on the reported flyby state."""
    miss_km, v_tol = tols
    r_t, v_t = target
    flown = FlownLeg(*(np.asarray(i["dv_m_s"], dtype=float) for i in leg["impulses"]), y[3:] - v_t, y[:3] - r_t,
                     s, after)
    values = measured(flown)
    values["flyby_distance"] = approach.distance_km
    row.update(approach_km=approach.distance_km, approach_t_s=approach.t_s, approach_rel_speed_km_s=approach.speed_km_s,
               phase_deg=_finite(phase_angle_deg(approach.r_rel_km, s)))
    reported = (leg.get("approach") or {}).get("distance_km")
    if reported is not None and abs(reported - approach.distance_km) > TOL["report_approach_km"]:
        fail(k, f"reported closest approach {reported:.4f} km, re-propagated {approach.distance_km:.4f} km")
    for name, value in values.items():
        fail.check(k, name, value)
    rel, asl = values["relative_velocity"], values["asl"]
    row.update(rel_vel_km_s=rel, asl_deg=asl, perigee_alt_min_km=values["perigee"])
    lit = not bool(in_shadow(r_t, s))
    row["lit"] = lit
    if not lit:
        fail(k, "the flyby point is in the Earth's shadow")
    fb = leg["flyby"]
    if abs(fb["asl_deg"] - asl) > TOL["report_asl_deg"]:
        fail(k, f"reported ASL {fb['asl_deg']:.4f} deg, re-propagated {asl:.4f} deg")
    if abs(fb["rel_vel_km_s"] - rel) > TOL["report_rel_km_s"]:
        fail(k, f"reported relative speed {fb['rel_vel_km_s']:.6f}, re-propagated {rel:.6f} km/s")
    if np.linalg.norm(np.asarray(fb["v_servicer_km_s"]) - y[3:]) > v_tol:
        fail(k, "reported servicer velocity differs from the re-propagated one")
    if np.linalg.norm(np.asarray(fb["r_km"]) - y[:3]) > miss_km:
        fail(k, "reported flyby position differs from the re-propagated one")


def _check_totals(plan, total, sv, fail, end_h=None) -> float:
    """The plan's total dv, propellant and mission time against its impulses, the budget and the
    mission's end (end_h, constraints.mission_time_max_h; None: none); returns the propellant."""
    if abs(total - float(plan["total_dv_m_s"])) > TOL["total_m_s"] * max(1.0, total):
        fail(0, f"total dv reported {plan['total_dv_m_s']:.6f} m/s, impulses add to {total:.6f} m/s")
    fuel = float(propellant_kg(sv.mass_kg, exhaust_m_s(sv), total))
    if abs(fuel - float(plan["fuel_kg"])) > TOL["fuel_kg"] * max(1.0, fuel):
        fail(0, f"propellant reported {plan['fuel_kg']:.6f} kg, the impulses need {fuel:.6f} kg")
    if plan["legs"] and abs(plan["mission_time_h"] - plan["legs"][-1]["flyby_s"] / 3600.0) > 1e-9:
        fail(0, "mission time does not end at the last flyby")
    if end_h is not None and plan["legs"] and float(plan["legs"][-1]["flyby_s"]) > end_h * 3600.0 + TOL["time_s"]:
        fail(len(plan["legs"]), f"the last flyby is {float(plan['legs'][-1]['flyby_s']) / 3600.0:.3f} h after the "
                                f"epoch, after the mission's end at {end_h:.3f} h")
    if sv.dv_budget_m_s is not None and total > sv.dv_budget_m_s * (1.0 + TOL["total_m_s"]):
        fail(0, f"total dv {total:.3f} m/s is above the servicer's dv budget of {sv.dv_budget_m_s:.3f} m/s")
    if not plan.get("feasible", False):
        fail(0, "the plan is marked infeasible")
    return fuel


def _aim(k, leg, r_t, sun, standoff_km: float, fail) -> np.ndarray:
    """The flyby's aim point: the plan's aim_km if it is the standoff from the target r_t (as
    re-derived here) on the sunlit side (module docstring), else (with a failure) the radial one."""
    radial = aim_point(r_t, sun, standoff_km)          # the target itself without a standoff
    given = leg["flyby"].get("aim_km")
    if given is None:
        return radial
    aim = np.asarray(given, dtype=float)
    off = aim - r_t
    size = float(np.linalg.norm(off))
    up = aim_offset(r_t, sun, 1.0)                     # the sunlit radial direction
    side_ok = standoff_km == 0.0 or float(np.dot(off, up)) >= ACROSS_MIN_SINE * standoff_km - TOL["aim_km"]
    if abs(size - standoff_km) > TOL["aim_km"] or not side_ok:
        fail(k, f"the plan's aim point is {size:.4f} km from the target, "
                f"{'on' if side_ok else 'not on'} its sunlit side (the standoff is {standoff_km:g} km)")
        return radial
    return aim


def as_planned(scenario: Scenario, plan: dict, model: str | None = None) -> Scenario:
    """The scenario to verify plan on: in model if given, else in the scenario's dynamics.model, else
    (null) in the plan's own; in a refined model (full) with the servicer's physical parameters and
    the force model the plan states (its ``servicer`` and ``dynamics.force_model`` sections), so
    that a plan file is flown again as it was made (``msfi verify``)."""
    planned = (plan.get("dynamics") or {}).get("model")
    chosen = model or scenario.dynamics.model or (planned if planned in dynamics.MODELS else None)
    if chosen:
        scenario = scenario.with_overrides(dynamics={"model": chosen})
    if not dynamics.model(scenario.dynamics_model).refined or planned != scenario.dynamics_model:
        return scenario
    bound = dynamics.of_plan(plan)
    craft, force = bound.craft, bound.force_model
    sv = replace(scenario.servicer, drag_area_m2=craft.drag_area_m2, cd=craft.cd, srp_area_m2=craft.srp_area_m2,
                 cr=craft.cr)
    return replace(scenario.with_overrides(dynamics={"gravity_degree": force.degree, "gravity_order": force.order}),
                   servicer=sv)


def verify_plan(scenario: Scenario, plan: dict, sun_at=None) -> dict:
    """Check plan against scenario (module docstring), in the scenario's dynamics model. sun_at(t)
    -> Earth-to-Sun unit vectors: the sun model the plan was made with (default: the analytic
    ephemeris)."""
    c = scenario.constraints
    sv = scenario.servicer
    clock = scenario.clock
    model = scenario.dynamics_model
    dyn = dynamics.of_scenario(scenario)
    rhs = dyn.rhs(scenario.pole() if dyn.needs_pole else None)
    miss_km = dyn.verify_miss_km
    method = (f"{METHOD}, {dyn.label} ({model})" if not hasattr(rhs, "solve") else
              f"{integrator_label(rhs.label)} re-propagation (the correction's: {integrator_label(CORRECTION)}), "
              f"{dyn.label} ({model})")
    targets = _TargetStates(scenario, rhs)
    fail = _Failures(c)
    stop = _plan_level_failures(scenario, plan, targets, model, fail)
    if stop:
        return {"ok": False, "method": method, "model": model, "legs": [], "failures": [stop]}
    rows = []
    y = np.concatenate([sv.r0, sv.v0])
    # the open-loop chain, for information (not in the full model: it would double the flights; the
    # open loop there is bench/hifi.py's)
    y_open = np.full(6, np.nan) if hasattr(rhs, "solve") else y.copy()
    t = total = max_miss = 0.0
    pre = []                          # (leg, impulse, t, the state just before it) for the drift check
    coasts = []                       # (leg, t_from, t_to, states over it) for the keep-out check
    for k, leg in enumerate(plan["legs"], start=1):
        t_e = float(leg["flyby_s"])
        row = {"leg": k, "target": leg["target"], "t_start_s": float(leg["t_start_s"]), "flyby_s": t_e}
        if not _leg_times_ok(k, leg, t, c, fail):
            break
        dense = []
        try:
            y, y_open, after, total = _fly_leg(leg, y, y_open, t, total, rhs, row, dense)
        except RuntimeError as exc:            # e.g. a coast through the Earth: nothing to fly further
            fail(k, f"not re-propagated further: {exc}")
            break
        coasts += [(k, *d) for d in dense]
        pre += [(k, q, float(imp["t_s"]), np.concatenate([a[:3], a[3:] - np.asarray(imp["dv_m_s"]) / 1000.0]))
                for q, (imp, a) in enumerate(zip(leg["impulses"], after), start=1)]
        t = t_e
        r_t, v_t = targets.at(leg["target"], t_e)
        s = sun_at(np.array([t_e]))[0] if sun_at is not None else sun_direction(*clock.tt(t_e))
        aim = _aim(k, leg, r_t, s, scenario.flyby.standoff_km, fail)
        miss = float(np.linalg.norm(y[:3] - aim))
        row["open_loop_miss_km"] = float(np.linalg.norm(y_open[:3] - aim))
        max_miss = max(max_miss, miss)
        row["miss_km"] = miss
        if miss > miss_km:
            what = "the target's aim point" if scenario.flyby.standoff_km else "the target"
            fail(k, f"misses {what} by {miss:.3f} km (> {miss_km} km)")
        approach = _approach(k, plan, y, t_e, targets, rhs, scenario)
        _check_flyby(k, leg, y, (r_t, v_t), s, after, (miss_km, getattr(dyn, "verify_v_km_s", TOL["report_v_km_s"])),
                     fail, row, approach)
        rows.append(row)
        # the next leg starts from this leg's verified flyby state: the aim point, or in a refined model
        # (whose legs are chained from where each arrived, a metre from it) the plan's own flyby position
        start = leg["flyby"]["r_km"] if dyn.refined else aim
        y = np.concatenate([np.asarray(start, dtype=float), np.asarray(leg["flyby"]["v_servicer_km_s"], dtype=float)])
    fuel = _check_totals(plan, total, sv, fail, scenario.constraints.mission_time_max_h)
    drift = _check_drift(scenario, pre, targets, rhs, fail)
    keep_out = _check_keep_out(scenario, coasts, targets, rhs, fail)
    out = {"ok": not fail.lines, "method": method, "model": model, "max_miss_km": max_miss, "total_dv_m_s": total,
           "fuel_kg": fuel, "legs": rows, "failures": fail.lines}
    if drift is not None:
        out["missed_burn"] = drift
    if keep_out is not None:
        out["keep_out"] = keep_out
    return out


def _tle_targets(scenario, targets) -> dict:
    return {t.id: targets.by_id[t.id] for t in scenario.targets if t.tle is not None}


def _tle_set(tle: dict, targets) -> TleSet:
    """The TleSet of the TLE targets tle, one per verification (kept by targets, _TargetStates)."""
    if targets.tle_set is None:
        targets.tle_set = TleSet(tle)
    return targets.tle_set


def _check_keep_out(scenario, coasts, targets, rhs, fail) -> dict | None:
    """The keep-out over the whole mission on the verifier's own re-propagation: every coast
    (leg start -> impulse 1 -> impulse 2 -> flyby) as the dense output of the verification's own
    DOP853 integration (no second one) against every TLE target
    (plans/drift.py's filter and range-rate roots; the planner's scope, plans/safety.py). None when
    there is no keep-out or no TLE target."""
    c = scenario.constraints
    tle = _tle_targets(scenario, targets)
    if c.keep_out_km <= 0.0 or not tle:
        return None
    found = []
    for k, t_from, t_to, srv in coasts:
        for tid, a in drift_approaches(srv, t_from, t_to - t_from, tle, c.keep_out_km, _tle_set(tle, targets)):
            found.append({"leg": k, "target": tid, "t_s": a.t_s, "distance_km": a.distance_km})
            fail(k, f"the servicer passes target {tid} at {a.distance_km:.3f} km at t = {a.t_s:.1f} s "
                    f"(keep-out {c.keep_out_km:g} km)")
    return {"keep_out_km": c.keep_out_km, "coasts": len(coasts), "approaches": found}


def _check_drift(scenario, pre, targets, rhs, fail) -> dict | None:
    """The missed-burn drift of every re-propagated pre-impulse state (plans/drift.py) against the
    TLE targets' keep-out (the planner's scope, plans/safety.py); None when not checked."""
    c = scenario.constraints
    tle = _tle_targets(scenario, targets)
    if c.keep_out_km <= 0.0 or c.drift_horizon_h <= 0.0 or not tle:
        return None
    found = []
    horizon = c.drift_horizon_h * 3600.0
    batched = dynamics.model(scenario.dynamics_model).autonomous
    drift_rhs = getattr(rhs, "drift", rhs)          # the full model's drift solver (astro/dynamics.py)
    for (k, q, t_i, _), srv in zip(pre, _drifts([(t_i, y) for _, _, t_i, y in pre], horizon, drift_rhs, batched)):
        try:
            if isinstance(srv, RuntimeError):
                raise srv
            found_here = drift_approaches(srv, t_i, horizon, tle, c.keep_out_km, _tle_set(tle, targets))
        except RuntimeError as exc:
            fail(k, f"the drift after a missed impulse {q} was not re-propagated: {exc}")
            continue
        for tid, a in found_here:
            found.append({"leg": k, "impulse": q, "target": tid, "t_s": a.t_s, "distance_km": a.distance_km})
            fail(k, f"if impulse {q} and every later one are missed, the drift passes target {tid} at "
                    f"{a.distance_km:.3f} km after {(a.t_s - t_i) / 3600.0:.2f} h (keep-out {c.keep_out_km:g} km)")
    return {"horizon_h": c.drift_horizon_h, "impulses": len(pre), "approaches": found}


def _drifts(starts, horizon_s: float, rhs, batched: bool = True):
    """Yields per (t_i, state) of starts its drift over [t_i, t_i + horizon_s] (DOP853, DRIFT_TOL) as
    a function of a time array -> (r, v), or the RuntimeError that stopped it. batched (the model is
    autonomous, astro/dynamics.py): up to DRIFT_BATCH drifts are one integration over [0, horizon_s],
    each in its own time shifted by its t_i, with the tolerance divided by the root of their number
    (DOP853 bounds the root mean square of the scaled errors, so no drift's error exceeds what its
    own integration at DRIFT_TOL would allow); a batch that fails is integrated again drift by drift.
    One batch's dense output is held at a time (64 drifts of a day: 11 MB)."""
    many = getattr(rhs, "dense_many", None)       # the full model: every drift flown together on every core
    if many is not None and not batched:
        yield from many([(t_i, np.asarray(y, dtype=float), t_i + horizon_s) for t_i, y in starts])
        return
    size = DRIFT_BATCH if batched else 1
    for b in range(0, len(starts), size):
        chunk = starts[b:b + size]
        if len(chunk) > 1:
            tol = DRIFT_TOL / math.sqrt(len(chunk))
            y0 = np.concatenate([np.asarray(y, dtype=float) for _, y in chunk])
            sol = _solve(rhs, 0.0, horizon_s, y0, tol, True)
            if sol.success:
                table = _Table(sol, sample_offsets(horizon_s))
                yield from (_shifted(sol, j, t_i, table) for j, (t_i, _) in enumerate(chunk))
                continue
        for t_i, y in chunk:
            try:
                yield _dense(np.asarray(y, dtype=float), t_i, t_i + horizon_s, rhs, DRIFT_TOL)
            except RuntimeError as exc:
                yield exc


class _Table:
    """A batched integration's states at the filter's sample offsets (plans/drift.py), evaluated
    once for every drift of the batch when first asked."""

    def __init__(self, sol, offsets):
        self.sol, self.offsets, self._states = sol, offsets, None

    def states(self):
        if self._states is None:
            self._states = self.sol.states(self.offsets).T
        return self._states


def _shifted(sol, j: int, t_i: float, table: _Table):
    """Drift j of a batched integration (_drifts) as a function of mission time -> (r, v): at
    t_i + the filter's offsets (to a microsecond) from the batch's table, else its dense output."""
    def states(ts):
        tau = np.asarray(ts, dtype=float) - t_i
        if tau.shape == table.offsets.shape and np.allclose(tau, table.offsets, rtol=0.0, atol=1e-6):
            out = table.states()[:, 6 * j:6 * j + 6]
        else:
            out = sol.states(tau)[6 * j:6 * j + 6].T
        return out[:, :3], out[:, 3:]
    return states


def format_report(report: dict) -> str:
    """A per-leg table and the verdict, for terminals."""
    lines = [f"verification: {report['method']}",
             f"{'leg':>3} {'target':>8} {'flyby h':>9} {'miss km':>9} {'dv1 m/s':>9} {'dv2 m/s':>9} "
             f"{'rel km/s':>9} {'ASL deg':>8} {'rp alt km':>9} {'lit':>4} {'open-loop miss km':>18}"]
    for r in report["legs"]:
        lines.append(f"{r['leg']:>3} {r['target']:>8} {r['flyby_s'] / 3600:>9.3f} {r['miss_km']:>9.4f} "
                     f"{r['dv1_m_s']:>9.2f} {r['dv2_m_s']:>9.2f} {r['rel_vel_km_s']:>9.4f} {r['asl_deg']:>8.3f} "
                     f"{r['perigee_alt_min_km']:>9.1f} {'yes' if r['lit'] else 'NO':>4} {r['open_loop_miss_km']:>18.6f}")
    if report["failures"]:
        lines.append("FAILED:")
        lines.extend(f"  {f}" for f in report["failures"])
    else:
        lines.append(f"OK: every check holds (largest miss {report.get('max_miss_km', 0.0) * 1000:.3f} m)")
    return "\n".join(lines)
