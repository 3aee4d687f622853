"""A plan's legs flown in the high-fidelity force model (astro/full.py), and re-targeted there.

``fly_leg_by_leg``: each leg from the plan's own state at the previous flyby (its aim point and
flyby velocity; the servicer's initial state for the first), its impulses as planned: how far each
flyby lands from its aim point and from its target. ``fly_open_loop``: the whole chain from the
initial state, no re-targeting. ``retarget``: leg after leg, from where the previous leg really
arrived, the leg's six impulse components re-solved so that the flyby reaches its aim point in the
full model: a quasi-Newton iteration whose residual is one full-model flight of the leg and whose
Jacobian is the J2 model's (plans/shooting.py: compiled, milliseconds), minimum-norm steps. The
J2 Jacobian is within a few per cent of the full model's on a leg, so each iteration cuts the miss
by an order of magnitude or more.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from msfi_core.astro.full import Flight
from msfi_core.plans import shooting


@dataclass
class Leg:
    times: tuple              # (start, first impulse, second impulse, flyby), s after the epoch
    dv: np.ndarray            # (6,) km/s, both impulses
    aim: np.ndarray           # (3,) km: where the flyby is aimed (the target plus the standoff)
    v_flyby: np.ndarray       # (3,) km/s: the plan's servicer velocity at the flyby
    target: np.ndarray        # (3,) km: the target at the flyby


def legs_of(plan: dict) -> list[Leg]:
    out = []
    for leg in plan["legs"]:
        i1, i2 = leg["impulses"]
        fb = leg["flyby"]
        out.append(Leg((float(leg["t_start_s"]), float(i1["t_s"]), float(i2["t_s"]), float(leg["flyby_s"])),
                       np.concatenate([i1["dv_m_s"], i2["dv_m_s"]]) / 1000.0,
                       np.asarray(fb.get("aim_km", fb["r_km"]), float), np.asarray(fb["v_servicer_km_s"], float),
                       np.asarray(fb.get("r_target_km", fb["r_km"]), float)))
    return out


def _fly(flight: Flight, y0, lg: Leg, dv=None) -> np.ndarray:
    t0, t1, t2, te = lg.times
    x = lg.dv if dv is None else dv
    return flight.fly(t0, y0, te, [(t1, x[:3]), (t2, x[3:])])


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
    """Each leg from the plan's own state at the previous flyby (the initial state for the first)."""
    starts = [y_init] + [np.concatenate([lg.aim, lg.v_flyby]) for lg in legs[:-1]]
    return fly_each(flight, starts, legs)


def fly_open_loop(flight: Flight, y_init, legs: list[Leg], dvs=None) -> Flown:
    ends, y = [], np.asarray(y_init, float)
    for k, lg in enumerate(legs):
        y = _fly(flight, y, lg, None if dvs is None else dvs[k])
        ends.append(y)
    return _flown(legs, ends)


def _j2_jacobian(y0, lg: Leg, x, pole) -> np.ndarray:
    """d(flyby position)/d(impulses) (3, 6) in two-body + J2, forward differences."""
    st = shooting.fd_states(np.asarray(y0, float)[None], np.array([lg.times], float), np.asarray(x, float)[None],
                            pole, 1.0, np.zeros(3), (False,))
    return ((st.imp[0][:, :3] - st.end[0][:3]) / shooting.EPS_KM_S).T


@dataclass
class Retargeted:
    dvs: list                 # per leg (6,) km/s
    flown: Flown              # the chain flown with them (the correction's integrator)
    iterations: list
    seconds: list             # per leg


def retarget(flight: Flight, y_init, legs: list[Leg], pole, tol_km: float = 1e-3, max_iter: int = 8) -> Retargeted:
    """Each leg's impulses re-solved in the full model from where the previous leg arrived (module
    docstring). A leg that does not reach tol_km in max_iter iterations keeps its best iterate."""
    pole = np.ascontiguousarray(pole, float)
    y, dvs, ends, its, secs = np.asarray(y_init, float), [], [], [], []
    for lg in legs:
        t = time.perf_counter()
        x = lg.dv.copy()
        end = _fly(flight, y, lg, x)
        best = (float(np.linalg.norm(end[:3] - lg.aim)), x, end)
        it = 0
        while best[0] > tol_km and it < max_iter:
            it += 1
            jac = _j2_jacobian(y, lg, x, pole)
            x = x + np.linalg.lstsq(jac, lg.aim - end[:3], rcond=None)[0]
            end = _fly(flight, y, lg, x)
            miss = float(np.linalg.norm(end[:3] - lg.aim))
            if miss < best[0]:
                best = (miss, x, end)
        _, x, end = best
        dvs.append(x)
        ends.append(end)
        its.append(it)
        secs.append(time.perf_counter() - t)
        y = end
    return Retargeted(dvs, _flown(legs, ends), its, secs)
