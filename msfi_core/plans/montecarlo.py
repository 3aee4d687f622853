"""A Monte Carlo of a plan flown as operations fly it: errors in the burns, in the navigation and in
the atmosphere, with a re-target after each flyby and, if set, a correction burn before each flyby.

One run (``fly_run``), from the plan's initial state, leg after leg:

1. **Navigation**: at the leg's start (the previous flyby; for the first leg the plan's epoch) the
   servicer's estimated state is the true one plus a Gaussian error per axis (``nav_pos_sigma_km``,
   ``nav_vel_sigma_m_s``).
2. **Re-target**: the leg's two impulses re-solved from that estimate in the plan's own dynamics
   model to the leg's aim point, by the least change of the impulses balanced against the change
   of the flyby velocity (``BALANCE``; plans/hifi.py ``_solve_leg``): a flyby velocity off its plan
   is paid back by the next leg, so neither the position alone (the velocities drift from leg to
   leg) nor the velocity held (each leg pays for the last one's error in full) is the cheapest; only
   this leg is flown before the next re-target. Each solution stops within ``SOLVE_SHARE`` of the
   navigation error its estimate carries to the flyby, and in the full model its first impulses
   are led by the J2 model's own change of its solution from the plan's start to the estimate
   (plans/hifi.py ``first_guess``): about one flight of the leg a solution.
3. **Execution**: each impulse given with a magnitude error (``magnitude_sigma``, a fraction) and a
   pointing error (``pointing_sigma_deg``, about an axis perpendicular to it, in a random direction).
4. **Correction burns** (``tcm_lead_h``: each lead, that long before the flyby; ``tcm_midcourse``:
   midway between the leg's impulses; not given where the flyby predicted from the burn's estimate
   is within ``tcm_deadband_sigma`` sigma of the aim, sigma the navigation error carried to the
   flyby, model/errors.py ``deadband_km``): each held ``constraints.min_impulse_spacing_s`` from the
   other burns and the flyby (moved after the second impulse when it would fall within that of it
   and the flyby leaves room, else before it; skipped, and said, where the leg has no room); at each, a new estimate of the state, and the rest
   of the leg solved again from it in the plan's model: before the leg's second impulse, the burn
   and the second impulse together to the aim point, balanced as the re-target is (the burn alone
   on the position, the second impulse as it was, where that does not converge); after the second
   impulse, the burn on the position alone; led as the re-target is, from the state at the burn's
   time of the solution before it. Executed with the same errors (the second impulse with its own,
   drawn before the leg), its dv counted.
5. **Truth**: the servicer flies the full force model (astro/full.py; the plan's own settings when
   it was made in it, else the defaults: EGM2008 40 x 40, Harris-Priester, SRP, Sun and Moon) with
   its mass after the impulses so far and the leg's atmospheric density scaled by a Gaussian factor
   1 + ``density_sigma`` N(0, 1) (through the drag area: the drag acceleration is proportional to
   density x area), at the correction's tolerances (astro/full.py CORRECTION).
6. **Outcome**: the closest approach to the target about the flyby (distance and time, on the
   truth's dense output against the target's SGP4 states), whether it is inside the keep-out, and
   the dv executed against the dv planned. The next leg starts from the true state at the flyby.
   A run that asks for a burn over the impulse cap (``constraints.dv_max_m_s``: no operator would
   give it) or leaves orbit is lost there: that flyby and the ones after it are recorded lost
   (NaN distances, the reason), outside the band in the summary, and counted.

Every run records its sampled errors and the impulses it executed (time, dv in GCRF km/s), so that
anyone can fly it again. ``simulate`` runs many through a process pool (the same seam as the
search's runs: any concurrent.futures executor, e.g. dask.distributed's) and summarises them
(percentiles per leg and over all flybys).
"""
from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing as mp
import os
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from msfi_core.astro import dynamics
from msfi_core.astro.constants import R_EARTH
from msfi_core.astro.full import CORRECTION, Flight, force_model_of, spacecraft_of
from msfi_core.model.errors import ERRORS, Errors  # noqa: F401  (re-exported: the table of the runs)
from msfi_core.plans.hifi import Leg, _j2_jacobian, _solve_leg, first_guess, legs_of
from msfi_core.plans.retarget import tolerances

#: the longest step of a correction burn's Newton iteration (km/s)
MAX_TCM_STEP_KM_S = 0.5
#: the re-targets' and correction burns' balance (plans/hifi.py _solve_leg): the least change of the
#: impulses + BALANCE x the flyby velocity's change, squared, that reaches the aim point. The next leg
#: pays back a flyby velocity off its plan: measured on an SSO catalogue (mid + 3 h + 1 h + 0.2 h,
#: 2 runs), the dv over planned +28.6-34.3 % holding the velocity (the re-targets) and the position
#: alone (the burns), +22-26 % at 1, +20-25 % at 0.3
BALANCE = 0.3
#: a re-target or correction burn solved from an estimate stops within this share of the navigation
#: error that estimate carries to the flyby (model/errors.py carried_km; never below the plan's own
#: tolerance, retarget.tolerances): what it leaves, the next burn pays. Measured on an SSO plan (mid +
#: 3 h + 1 h + 0.2 h, 20 runs, bench/operations.py): 0 (the plan's metre) +20.2 % dv over planned,
#: 3.5 s a run; 0.02 +20.2 %, 2.4 s; 0.1 +21.0 %, 2.3 s
SOLVE_SHARE = 0.02


def _executed(dv, rng, err: Errors):
    """An impulse as given: its magnitude scaled by 1 + magnitude_sigma N, turned by pointing_sigma N
    about a random axis perpendicular to it. Returns (dv given, (magnitude factor, angle deg, axis))."""
    return _apply(dv, _draw(rng, err))


def _draw(rng, err: Errors) -> tuple:
    """An execution error: (magnitude factor, pointing angle deg, a random axis (3,))."""
    scale = 1.0 + err.magnitude_sigma * rng.standard_normal()
    angle = err.pointing_sigma_deg * rng.standard_normal()
    return scale, angle, rng.standard_normal(3)


def _apply(dv, error: tuple):
    """dv as given with the execution error (``_draw``): (dv given, (factor, angle deg, the axis used))."""
    scale, angle, axis = error
    dv = np.asarray(dv, float)
    n = float(np.linalg.norm(dv))
    if n == 0.0:
        return dv.copy(), (scale, angle, [0.0, 0.0, 0.0])
    u = dv / n
    axis = axis - (axis @ u) * u
    axis /= max(float(np.linalg.norm(axis)), 1e-300)
    a = math.radians(angle)
    turned = u * math.cos(a) + np.cross(axis, u) * math.sin(a)
    return turned * n * scale, (scale, angle, [float(q) for q in axis])


def _nav(y, rng, err: Errors) -> tuple[np.ndarray, list]:
    e = np.concatenate([err.nav_pos_sigma_km * rng.standard_normal(3), err.nav_vel_sigma_m_s / 1000.0 *
                        rng.standard_normal(3)])
    return y + e, [float(q) for q in e]


@dataclass
class Context:
    """What every run of one plan shares: its legs, targets, models and bounds (picklable inputs)."""
    plan: dict
    tles: dict              # target id -> (line 1, line 2)
    errors: Errors
    keep_out_km: float
    min_spacing_s: float
    dv_max_km_s: float      # the impulse cap: a run asking for more is lost there
    truth_force: dict       # the truth's force-model section (astro/full.py force_model_of)


def context(scenario, plan: dict, errors: Errors) -> Context:
    """The shared inputs of the runs of plan (the scenario gives its targets' TLEs and bounds)."""
    by_id = {t.id: t for t in scenario.targets}
    missing = [i for i in plan["sequence"] if i not in by_id or by_id[i].tle is None]
    if missing:
        raise ValueError(f"target(s) {','.join(missing)}: the Monte Carlo flies TLE targets of the plan's scenario")
    dyn = plan.get("dynamics") or {}
    truth = dyn.get("force_model") if dyn.get("model") == dynamics.FULL.name else None
    return Context(plan, {i: tuple(by_id[i].tle) for i in plan["sequence"]}, errors,
                   float(scenario.constraints.keep_out_km), float(scenario.constraints.min_impulse_spacing_s),
                   float(scenario.constraints.dv_max_m_s) / 1000.0,
                   truth or {})


class _Runner:
    """The models of one process: the plan's own (re-targets), the truth's, the targets."""

    def __init__(self, ctx: Context):
        from msfi_core.astro.targets import TleTarget
        from msfi_core.astro.timescales import MissionClock
        from msfi_core.astro.tle import parse_tle
        from msfi_core.astro import j2
        self.ctx = ctx
        plan = ctx.plan
        self.clock = MissionClock.from_iso(plan["epoch"])
        self.pole = j2.pole_at(self.clock)
        bound = dynamics.of_plan(plan)
        self.planner = bound.leg_flight(self.pole)
        self.refined = bound.refined
        # the J2 model's leg flights, for the full model's first guesses (first_guess)
        self.j2 = dynamics.J2.leg_flight(self.pole) if bound.refined else None
        self.legs = legs_of(plan)
        sv = plan["servicer"]
        # the plan's state at each leg's start: the initial state, then each flyby's (its own model's)
        self.starts = [np.concatenate([sv["r_km"], sv["v_km_s"]]).astype(float)] + [
            np.concatenate([lg.r_flyby, lg.v_flyby]) for lg in self.legs[:-1]]
        self.targets = {i: TleTarget(i, i, parse_tle(*tle), self.clock) for i, tle in ctx.tles.items()}
        self.craft = spacecraft_of(plan["servicer"])
        self.force = force_model_of(ctx.truth_force)
        self.ve = float(sv["isp_s"]) * float(sv["g0_m_s2"])        # model/rocket.py exhaust_m_s

    def truth(self, mass_kg: float, density_factor: float):
        if self.ctx.errors.truth == "plan":             # the plan's own model: no mass, no density
            return self.planner
        craft = replace(self.craft, mass_kg=mass_kg, drag_area_m2=self.craft.drag_area_m2 * density_factor)
        return Flight(self.ctx.plan["epoch"], craft, self.force, integrator=CORRECTION)

    def solve(self, y, lg: Leg, start=None, marks: dict | None = None) -> np.ndarray:
        """The leg's impulses re-solved from y in the plan's model to its aim point, their change
        balanced against the flyby velocity's (BALANCE); start: the state the leg's impulses lg.dv
        reach the aim point from in that model (the plan's own), the first impulses flown then moved
        from lg.dv by the J2 model's change of its own solution from start to y (first_guess);
        marks {t: None}: set to the solution's states at those times (the correction burns' starts)."""
        x_first = None if start is None else self.first_guess(start, y, lg)
        return _solve_leg(self.planner, y, lg, self.pole, (self.tol_km(lg.times[3] - lg.times[0]),
                          tolerances(self.refined)[1]), 12, False, balance=BALANCE, x_first=x_first, marks=marks)[1]

    def first_guess(self, start, y, lg: Leg):
        """hifi.first_guess in the balance of the runs' solutions; None without start, or for a plan
        of the compiled models (its own model is as cheap as the guide's)."""
        if self.j2 is None or start is None:
            return None
        return first_guess(self.j2, start, y, lg, self.pole, False, BALANCE)

    def tol_km(self, lead_s: float) -> float:
        """How close (km) a leg solved from an estimate made lead_s before its flyby is taken to its
        aim point (SOLVE_SHARE)."""
        return max(tolerances(self.refined)[0], SOLVE_SHARE * self.ctx.errors.carried_km(lead_s))

    def tcm(self, y, t_c: float, lg: Leg, x, ref=None, marks: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(the correction burn at t_c, the leg's second impulse after it) from y (km/s): before the
        second impulse, both solved so that the flyby reaches lg's aim, the burn and the second
        impulse's change balanced against the flyby velocity's (BALANCE); where that does not
        converge, or after the second impulse, the burn alone on the position, the second impulse
        x[3:] as it was (module docstring). ref: the state at t_c of the solution x came from (its
        flight reaches the aim with no burn at t_c: the first guess's start, first_guess); marks
        {t: None}: set to the states at those times of the solution answered."""
        t2, te = lg.times[2], lg.times[3]
        later = t2 > t_c
        x2 = np.asarray(x[3:], float)
        if later:
            tol = (self.tol_km(te - t_c), tolerances(self.refined)[1])
            both = Leg((t_c, t_c, t2, te), np.concatenate([np.zeros(3), x2]), lg.aim, lg.v_flyby, lg.target,
                       lg.r_flyby)
            _, z, _, _, _, ok = _solve_leg(self.planner, y, both, self.pole, tol, 12, False, balance=BALANCE,
                                           x_first=self.first_guess(ref, y, both), marks=marks)
            if ok and float(np.linalg.norm(z[:3])) <= MAX_TCM_STEP_KM_S:
                return z[:3].copy(), z[3:].copy()
        if marks:
            marks.update(dict.fromkeys(marks))          # no solution's states: the later burns fly first
        return self._tcm_position(y, t_c, lg, x2 if later else None), x2

    def _tcm_position(self, y, t_c: float, lg: Leg, x2) -> np.ndarray:
        """The correction burn at t_c from y on the position alone, the second impulse x2 (None: given
        before t_c) still given at its time (Newton on the model's J2 Jacobian, plans/hifi.py)."""
        t2, te = lg.times[2], lg.times[3]
        later = x2 is not None
        times = (t_c, t_c, t2 if later else t_c, te)
        z = np.concatenate([np.zeros(3), x2 if later else np.zeros(3)])
        step = Leg(times, z, lg.aim, lg.v_flyby, lg.target, lg.r_flyby)
        tol = self.tol_km(te - t_c)
        best = (math.inf, z[:3].copy())
        for _ in range(12):
            end = self.planner.fly(t_c, y, te, [(times[1], z[:3]), (times[2], z[3:])])
            miss = lg.aim - end[:3]
            size = float(np.linalg.norm(miss))
            if not math.isfinite(size) or size >= best[0]:
                break                                  # diverging (or through the Earth): keep the best
            best = (size, z[:3].copy())
            if size <= tol:
                break
            jac = _j2_jacobian(y, replace(step, dv=z), z, self.pole)[:3, :3]
            if not np.all(np.isfinite(jac)):
                break
            dz = np.linalg.lstsq(jac, miss, rcond=None)[0]
            n = float(np.linalg.norm(dz))
            if n > MAX_TCM_STEP_KM_S:                   # a trust radius: half a km/s a step
                dz *= MAX_TCM_STEP_KM_S / n
            z[:3] += dz
        return best[1]

    @staticmethod
    def tcm_times(lg: Leg, err: Errors, spacing_s: float) -> tuple[list, list]:
        """The correction burns' times on a leg (in order) and the ones skipped (why): midway between
        its impulses (tcm_midcourse) and tcm_lead_h before the flyby, each that would fall within
        spacing_s of the second impulse moved to spacing_s after it where the flyby leaves room (a
        burn there corrects that impulse's execution error: a 68 m/s second impulse 10.4 min before
        its flyby, with 1 % and 1 deg, lands 0.9 km off a sigma, and its burn moved before it left 7
        of 200 flybys inside the keep-out), else spacing_s before it (the midcourse burn always
        before); skipped without room (within spacing_s of the first impulse, of the flyby or of the
        burn before it)."""
        _, t1, t2, te = lg.times
        wanted = []
        if err.tcm_midcourse:
            wanted.append(("midcourse", 0.5 * (t1 + t2)))
        for lead in err.tcm_lead_h:
            wanted.append((f"{lead:g} h before the flyby", te - lead * 3600.0))
        times, skipped, last = [], [], t1
        for what, t_c in sorted(wanted, key=lambda w: w[1]):
            if abs(t_c - t2) < spacing_s:
                later = what != "midcourse" and t2 + spacing_s <= te - spacing_s
                t_c = t2 + spacing_s if later else t2 - spacing_s
            if t_c < last + spacing_s or t_c > te - spacing_s:
                skipped.append(f"{what}: no room (within {spacing_s:g} s of another burn or of the flyby)")
                continue
            times.append(t_c)
            last = t_c
        return times, skipped

    def approach(self, flight: Flight, y_end, t_e: float, target_id: str):
        """(distance km, time s) of the closest approach to the target about t_e, on the truth's dense
        output over +-120 s, refined to the millisecond."""
        _, states = flight.dense(t_e, y_end, t_e - 120.0)
        _, after = flight.dense(t_e, y_end, t_e + 120.0)
        tgt = self.targets[target_id]

        def dist(ts):
            ts = np.asarray(ts, float)
            lo, hi = ts[ts <= t_e], ts[ts > t_e]
            r = np.concatenate([states(lo)[0] if lo.size else np.empty((0, 3)),
                                after(hi)[0] if hi.size else np.empty((0, 3))])
            rt = np.asarray(tgt.states(ts)[0]).reshape(-1, 3)
            return np.linalg.norm(r - rt, axis=1)
        ts = t_e + np.arange(-120.0, 120.5, 1.0)
        d = dist(ts)
        best = float(ts[int(np.argmin(d))])
        for half in (1.0, 0.01):                   # 10 ms, then 0.1 ms steps about the best
            ts = np.clip(best + np.linspace(-half, half, 201), t_e - 120.0, t_e + 120.0)
            d = dist(ts)
            best = float(ts[int(np.argmin(d))])
        return float(d.min()), best


def _fly_leg(run: _Runner, ctx: Context, truth, y, lg: Leg, x, given, book: dict, rng_tcm):
    """The truth from the leg's start y to its flyby with the impulses given (time, dv) and the
    correction burns (each sees a new estimate and solves the rest of the leg again: the second
    impulse x[3:], if later, as it solves it, given with its execution error book["errs"][1]);
    book["samples"] and book["asked"] (the burns' sizes, km/s) are added to; book["marks"]: the
    states at the burns' times of the solution x came from (None where unknown). Returns (the state at
    the flyby, every burn given, the leg's "tcm" record or None)."""
    err = ctx.errors
    errs, samples, asked, marks = book["errs"], book["samples"], book["asked"], book["marks"]
    t0, _, t2, te = lg.times
    tcms, skipped = run.tcm_times(lg, err, ctx.min_spacing_s)
    y_t, t_cur, pending, done_burns, tcm_rows = y.copy(), t0, list(given), [], []
    for t_c in tcms:
        now = [b for b in pending if b[0] <= t_c]
        pending = [b for b in pending if b[0] > t_c]
        y_t = truth.fly(t_cur, y_t, t_c, now)
        done_burns += now
        t_cur = t_c
        nav_c, nav_c_err = _nav(y_t, rng_tcm, err)
        if err.tcm_deadband_sigma > 0.0:
            # the flyby predicted from the estimate with the burns still to come: within the dead band,
            # no burn (the estimate's own error would be most of what it corrects)
            band = err.deadband_km(te - t_c)
            predicted = run.planner.fly(t_c, nav_c, te, [(t2, x[3:])] if pending else [])
            miss = float(np.linalg.norm(predicted[:3] - lg.aim))
            if miss <= band:
                samples.setdefault("tcm", []).append({"t_s": t_c, "nav_km_km_s": nav_c_err, "given": False,
                                                      "predicted_miss_km": miss, "deadband_km": band})
                tcm_rows.append({"t_s": t_c, "dv_m_s": 0.0, "given": False})
                continue
        later = dict.fromkeys(t for t in tcms if t > t_c)
        dv_c, x2 = run.tcm(nav_c, t_c, lg, x, marks.get(t_c), later)
        marks = later
        if pending:                                   # the second impulse, solved again with the burn
            x = np.concatenate([x[:3], x2])
            g2, e2 = _apply(x2, errs[1])
            pending = [(t2, g2)]
            samples["burns"][1]["axis"] = e2[2]
            asked[1] = float(np.linalg.norm(x2))
        asked.append(float(np.linalg.norm(dv_c)))
        g, e = _executed(dv_c, rng_tcm, err)
        y_t = truth.fly(t_c, y_t, t_c, [(t_c, g)])
        done_burns.append((t_c, g))
        samples.setdefault("tcm", []).append({"t_s": t_c, "nav_km_km_s": nav_c_err, "magnitude_factor": e[0],
                                              "pointing_deg": e[1], "axis": e[2]})
        tcm_rows.append({"t_s": t_c, "dv_m_s": float(np.linalg.norm(g)) * 1000.0, "given": True})
    y_e = truth.fly(t_cur, y_t, te, pending)
    return y_e, done_burns + pending, None if not (tcms or skipped) else {"burns": tcm_rows, "skipped": skipped}


def fly_run(ctx: Context, seed: int, runner: _Runner | None = None) -> dict:
    """One Monte Carlo run (module docstring), its errors drawn from numpy's default generator seeded
    by seed (the correction burns' by [seed, 1])."""
    t_wall = time.perf_counter()
    run = runner or _Runner(ctx)
    err = ctx.errors
    rng = np.random.default_rng(seed)
    # the correction burns' errors from a stream of their own: a run with them has the same burn,
    # navigation and density errors as the run of the same seed without
    rng_tcm = np.random.default_rng([seed, 1])
    plan = ctx.plan
    sv = plan["servicer"]
    y = np.concatenate([sv["r_km"], sv["v_km_s"]]).astype(float)
    mass = float(sv["mass_kg"])
    out_legs, total_exec, total_plan = [], 0.0, 0.0
    for k, (leg, lg) in enumerate(zip(plan["legs"], run.legs), start=1):
        t0, t1, t2, te = lg.times
        nav, nav_err = _nav(y, rng, err)
        # the solution's states at the correction burns' times: their first guesses' starts
        marks = dict.fromkeys(run.tcm_times(lg, err, ctx.min_spacing_s)[0])
        x = run.solve(nav, lg, run.starts[k - 1], marks) if err.retarget else lg.dv.copy()
        asked = [float(np.linalg.norm(x[:3])), float(np.linalg.norm(x[3:]))]
        density = max(0.0, 1.0 + err.density_sigma * rng.standard_normal())
        samples = {"nav_km_km_s": nav_err, "density_factor": density, "burns": []}
        truth = run.truth(mass, density)
        mass_start = mass
        errs = [_draw(rng, err), _draw(rng, err)]          # the two impulses' execution errors
        given = []
        for t_i, dv, e_i in ((t1, x[:3], errs[0]), (t2, x[3:], errs[1])):
            g, e = _apply(dv, e_i)
            given.append((t_i, g))
            samples["burns"].append({"t_s": t_i, "magnitude_factor": e[0], "pointing_deg": e[1], "axis": e[2]})
        y_e, given, tcm = _fly_leg(run, ctx, truth, y, lg, x, given,
                                   {"errs": errs, "samples": samples, "asked": asked, "marks": marks}, rng_tcm)
        dist, t_ca = run.approach(truth, y_e, te, leg["target"])
        executed = sum(float(np.linalg.norm(g)) for _, g in given) * 1000.0
        planned = float(sum(np.linalg.norm(i["dv_m_s"]) for i in leg["impulses"]))
        total_exec += executed
        total_plan += planned
        mass *= math.exp(-executed / run.ve)
        row = {"leg": k, "target": leg["target"], "mass_kg": mass_start, "closest_km": dist, "closest_t_s": t_ca,
               "closest_dt_s": t_ca - te, "miss_aim_km": float(np.linalg.norm(y_e[:3] - lg.aim)),
               "keep_out": bool(dist < ctx.keep_out_km), "dv_executed_m_s": executed, "dv_planned_m_s": planned,
               "impulses": [{"t_s": float(t), "dv_km_s": [float(q) for q in g]} for t, g in given],
               "errors": samples}
        if tcm is not None:
            row["tcm"] = tcm
        why = _lost(asked, y_e, ctx.dv_max_km_s)
        if why:                          # the run ends here: its flyby and the legs after it are lost
            row.update(closest_km=math.nan, closest_t_s=math.nan, closest_dt_s=math.nan, keep_out=False, lost=why)
            out_legs.append(row)
            out_legs += [{"leg": j, "target": later["target"], "closest_km": math.nan, "closest_t_s": math.nan,
                          "closest_dt_s": math.nan, "keep_out": False, "dv_executed_m_s": 0.0,
                          "dv_planned_m_s": float(sum(np.linalg.norm(i["dv_m_s"]) for i in later["impulses"])),
                          "lost": f"not flown: the run was lost at leg {k}"}
                         for j, later in enumerate(plan["legs"][k:], start=k + 1)]
            total_plan += sum(r["dv_planned_m_s"] for r in out_legs[k:])
            return {"seed": int(seed), "legs": out_legs, "dv_executed_m_s": total_exec, "dv_planned_m_s": total_plan,
                    "lost": {"leg": k, "why": why}, "seconds": time.perf_counter() - t_wall}
        out_legs.append(row)
        y = y_e
    return {"seed": int(seed), "legs": out_legs, "dv_executed_m_s": total_exec, "dv_planned_m_s": total_plan,
            "seconds": time.perf_counter() - t_wall}


def _lost(asked_km_s, y_end, cap_km_s: float) -> str | None:
    """Why a run is lost at a leg (None: it is not): a burn asked for over the impulse cap (no
    operator would give it), or the servicer not in orbit at the flyby."""
    big = max(asked_km_s, default=0.0)
    if not math.isfinite(big) or big > cap_km_s:
        return f"a burn of {big * 1000.0:.1f} m/s asked for, over the impulse cap of {cap_km_s * 1000.0:g} m/s"
    if not np.all(np.isfinite(y_end)) or float(np.linalg.norm(y_end[:3])) < R_EARTH:
        return "the servicer is not in orbit at the flyby"
    return None


def runner_integrator(plan: dict):
    """The integrator of the plan's own model's legs (the truth "plan")."""
    return dynamics.of_plan(plan).leg_flight(np.array([0.0, 0.0, 1.0])).integrator


_RUNNER: dict = {}


def _worker_run(ctx: Context, seed: int) -> dict:
    """A run in a pool's process, its models built once per process and plan."""
    key = id(ctx.plan), ctx.plan.get("epoch"), ctx.errors
    if _RUNNER.get("key") != key:
        _RUNNER.update(key=key, runner=_Runner(ctx))
    return fly_run(ctx, seed, _RUNNER["runner"])


def _percentiles(values) -> dict:
    a = np.asarray(values, float)
    if a.size == 0:
        return {}
    q = np.percentile(a, [1, 5, 50, 95, 99])
    return {"p1": float(q[0]), "p5": float(q[1]), "median": float(q[2]), "p95": float(q[3]), "p99": float(q[4]),
            "min": float(a.min()), "max": float(a.max()), "mean": float(a.mean())}


def summary(runs: list[dict], standoff_km: float, keep_out_km: float) -> dict:
    """Percentiles per leg and over every flyby: closest approach, its time, the dv overhead; the
    share of flybys within 0.5-1.5 x the standoff (a lost flyby is outside), the keep-out entries and
    the runs lost (a burn over the impulse cap, or out of orbit: module docstring)."""
    dists = [leg["closest_km"] for r in runs for leg in r["legs"]]
    band = [0.5 * standoff_km <= d <= 1.5 * standoff_km for d in dists]       # NaN: outside
    finite = [d for d in dists if math.isfinite(d)]
    over = [(r["dv_executed_m_s"] / r["dv_planned_m_s"] - 1.0) * 100.0 for r in runs
            if r["dv_planned_m_s"] > 0 and "lost" not in r]
    per_leg = []
    for k in range(len(runs[0]["legs"]) if runs else 0):
        legs = [r["legs"][k] for r in runs]
        flown = [x for x in legs if math.isfinite(x["closest_km"])]
        per_leg.append({"leg": k + 1, "target": legs[0]["target"],
                        "closest_km": _percentiles([x["closest_km"] for x in flown]),
                        "closest_dt_s": _percentiles([x["closest_dt_s"] for x in flown]),
                        "keep_out_entries": int(sum(x["keep_out"] for x in legs)), "lost": len(legs) - len(flown),
                        "dv_executed_m_s": _percentiles([x["dv_executed_m_s"] for x in flown]),
                        "dv_planned_m_s": float(legs[0]["dv_planned_m_s"])})
    return {"runs": len(runs), "flybys": len(dists), "standoff_km": standoff_km, "keep_out_km": keep_out_km,
            "within_band_share": float(np.mean(band)) if band else None,
            "keep_out_entries": int(sum(d < keep_out_km for d in finite)),
            "lost_runs": int(sum("lost" in r for r in runs)), "lost_flybys": len(dists) - len(finite),
            "closest_km": _percentiles(finite), "dv_overhead_pct": _percentiles(over),
            "dv_executed_m_s": _percentiles([r["dv_executed_m_s"] for r in runs]), "legs": per_leg}


def simulate(scenario, plan: dict, runs: int, seed: int = 0, errors: Errors = Errors(), workers: int | None = None,
             executor: cf.Executor | None = None, progress=None) -> dict:
    """runs Monte Carlo runs of plan (seeds seed .. seed + runs - 1) in a process pool of workers
    (default one per core; 1: here) or through executor; progress(done, runs) after each. Returns
    {"plan": what was flown, "errors", "policy", "truth", "runs": [...], "summary"}."""
    if plan.get("plans") is not None:
        raise ValueError("a campaign plan: simulate the plan of one servicer")
    if not plan.get("legs"):
        raise ValueError("the plan has no legs: nothing to simulate")
    ctx = context(scenario, plan, errors)
    seeds = [int(seed) + k for k in range(int(runs))]
    t0 = time.perf_counter()
    out_runs: list[dict] = []
    n = min(workers or os.cpu_count() or 1, len(seeds))
    if executor is None and n <= 1:
        runner = _Runner(ctx)
        for s in seeds:
            out_runs.append(fly_run(ctx, s, runner))
            if progress:
                progress(len(out_runs), len(seeds))
    else:
        own = executor is None
        pool = executor or cf.ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"))
        try:
            futures = [pool.submit(_worker_run, ctx, s) for s in seeds]
            for fut in cf.as_completed(futures):
                out_runs.append(fut.result())
                if progress:
                    progress(len(out_runs), len(seeds))
        finally:
            if own:
                pool.shutdown(wait=True, cancel_futures=True)
        out_runs.sort(key=lambda r: r["seed"])
    force = force_model_of(ctx.truth_force)
    truth = ({"model": "the plan's own", "integrator": list(runner_integrator(plan))} if errors.truth == "plan" else
             {"force_model": {"gravity_degree": force.degree, "gravity_order": force.order,
                              "drag": "Harris-Priester x the run's density factor", "srp": force.srp,
                              "third_body": force.third_body}, "integrator": list(CORRECTION)})
    return {"plan": {"scenario": plan.get("scenario"), "epoch": plan["epoch"], "sequence": list(plan["sequence"]),
                     "total_dv_m_s": float(plan["total_dv_m_s"]), "model": (plan.get("dynamics") or {}).get("model")},
            "errors": asdict(errors),
            "policy": {"retarget": ("after each flyby (the first leg: at the plan's epoch), in the plan's model"
                                    if errors.retarget else "none: the planned impulses (open loop)"),
                       "tcm_lead_h": list(errors.tcm_lead_h), "tcm_midcourse": errors.tcm_midcourse},
            "truth": truth,
            "seed": int(seed), "seconds": time.perf_counter() - t0, "runs": out_runs,
            "summary": summary(out_runs, float((plan.get("flyby") or {}).get("standoff_km", 0.0)), ctx.keep_out_km)}
