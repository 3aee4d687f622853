"""Plan files (docs/spec/FORMATS.md): built from an optimisation result, written atomically (a temp
file renamed into place: a reader never sees half a plan), loaded with checks that name the key.

A plan is kept as the plain dict of the file format (JSON types only), so that what the project
writes, reads and verifies is literally the same structure.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from msfi_core.astro import dynamics
from msfi_core.astro.constants import R_EARTH
from msfi_core.astro.sun import sun_direction
from msfi_core.astro.timescales import MissionClock
from msfi_core.model import legs
from msfi_core.model.constraints import bit as constraint_bit
from msfi_core.model.constraints import limit as constraint_limit
from msfi_core.model.constraints import plan_values
from msfi_core.model.problem import Problem
from msfi_core.model.rocket import exhaust_m_s, propellant_kg
from msfi_core.model.settings import show
from msfi_core.model.standoff import phase_angle_deg
from msfi_core.plans.approach import flyby_approach


class PlanError(ValueError):
    """A plan file refused; the message names the key and the problem."""


def _vec(a, scale=1.0):
    return [float(x) * scale for x in np.asarray(a, dtype=float)]


def build_plan(problem: Problem, perm, genes, *, method: str, seed: int | None, stats: dict) -> dict:
    """The plan of one individual (perm, genes), re-evaluated in detail."""
    ev = problem.evaluate(perm[None], genes[None], detail=True)
    d = ev.details
    clock = problem.clock
    c = problem.scenario.constraints
    out_legs, violations = [], []
    for k in range(problem.n):
        j = int(d.target[0, k])
        tid = problem.ids[j]
        status = int(d.status[0, k])
        if status != legs.LEG_OK:
            violations.append({"leg": k + 1, "constraint": "transfer", "value": None, "limit": None,
                               "target": tid})
            break
        t_s, t_e = float(d.t_start[0, k]), float(d.t_flyby[0, k])
        t1, t2 = float(d.t1[0, k]), float(d.t2[0, k])
        s = problem.speed                     # the search's speeds are s times the real ones
        dv1, dv2 = d.dv1[0, k] * 1000.0 / s, d.dv2[0, k] * 1000.0 / s
        measured = plan_values(d.con[0, k], s)
        rp_alt = min(float(d.value("perigee")[0, k]), float(d.rp_first[0, k])) - R_EARTH
        out_legs.append({
            "target": tid,
            "t_start_s": t_s,
            "flyby_s": t_e,
            "flyby_utc": clock.iso(t_e),
            "impulses": [{"t_s": t1, "utc": clock.iso(t1), "dv_m_s": _vec(dv1)},
                         {"t_s": t2, "utc": clock.iso(t2), "dv_m_s": _vec(dv2)}],
            "flyby": {"asl_deg": measured["asl"], "rel_vel_km_s": measured["relative_velocity"],
                      "r_km": _vec(d.r_flyby[0, k]), "v_servicer_km_s": _vec(d.v_servicer[0, k], 1.0 / s),
                      "v_target_km_s": _vec(d.v_target[0, k], 1.0 / s), "r_target_km": _vec(d.r_target[0, k]),
                      "distance_km": measured["flyby_distance"]},
            "perigee_alt_min_km": rp_alt,
            "repaired": bool(d.repaired[0, k]),
        })
        bits = int(d.bits[0, k])
        for name, value in measured.items():
            if bits & constraint_bit(name):
                violations.append({"leg": k + 1, "constraint": name, "value": value,
                                   "limit": constraint_limit(name, c), "target": tid})
    if problem.frame is not None:
        _to_gcrf(problem.frame, out_legs)
    for leg in out_legs:              # the search flies to its aim point (the J2 correction may turn it)
        leg["flyby"]["aim_km"] = list(leg["flyby"]["r_km"])
    else:                             # two-body: the plan as made is the plan flown
        add_approaches(problem.scenario, out_legs, {t.id: t for t in problem.targets},
                       dynamics.TWO_BODY.propagate, None)
    total = sum(float(np.linalg.norm(i["dv_m_s"])) for leg in out_legs for i in leg["impulses"])
    sv = problem.scenario.servicer
    fuel = float(propellant_kg(sv.mass_kg, exhaust_m_s(sv), total))
    mission_h = (out_legs[-1]["flyby_s"] / 3600.0) if out_legs else 0.0
    feasible = bool(ev.feasible[0]) and len(out_legs) == problem.n and not violations
    return {
        "scenario": problem.scenario.name,
        "epoch": problem.scenario.epoch,
        "method": method,
        "seed": seed,
        "frame": "GCRF",
        "sequence": [leg["target"] for leg in out_legs] if len(out_legs) == problem.n
        else [problem.ids[int(j)] for j in d.target[0]],
        "legs": out_legs,
        "total_dv_m_s": total,
        "fuel_kg": fuel,
        "mission_time_h": mission_h,
        "feasible": feasible,
        "violations": violations,
        "stats": stats,
        "servicer": servicer_section(sv),
        "flyby": {"standoff_km": float(problem.scenario.flyby.standoff_km)},
        "dynamics": {"model": problem.dynamics, "corrected": False,
                     "search": dynamics.TWO_BODY.name if problem.frame is None else
                     f"two_body in a frame turning at {math.degrees(problem.frame.rate) * 86400.0:.6f} deg/day "
                     f"about the pole (the secular J2 node rate of the initial orbit)"
                     + (f", flown {problem.speed:.6f} times faster (J2's along-track rate)" if problem.speed != 1.0
                        else "")},
    }


def servicer_section(sv) -> dict:
    """A plan's ``servicer`` section: the initial state, the rocket and the physical parameters that
    the full model flies it with (astro/full.py spacecraft_of reads them back)."""
    return {"r_km": _vec(sv.r0), "v_km_s": _vec(sv.v0), "mass_kg": float(sv.mass_kg), "isp_s": float(sv.isp_s),
            "g0_m_s2": float(sv.g0_m_s2), "drag_area_m2": float(sv.drag_area_m2), "cd": float(sv.cd),
            "srp_area_m2": float(sv.srp_area_m2), "cr": float(sv.cr)}


def force_model_settings(scenario) -> dict:
    """The scenario's settings of the full model's forces (astro/full.py force_model_of reads them)."""
    return {"gravity_degree": int(scenario.dynamics.gravity_degree),
            "gravity_order": int(scenario.dynamics.gravity_order)}


def _to_gcrf(frame, out_legs) -> None:
    """The legs' vectors, found in the search's turning frame (model/problem.py), in GCRF."""
    for leg in out_legs:
        for imp in leg["impulses"]:
            imp["dv_m_s"] = _vec(frame.impulse_out_of(imp["t_s"], imp["dv_m_s"]))
        fb = leg["flyby"]
        t = leg["flyby_s"]
        r, v = frame.out_of(t, fb["r_km"], fb["v_servicer_km_s"])
        rt, vt = frame.out_of(t, fb["r_target_km"], fb["v_target_km_s"])
        fb["r_km"], fb["v_servicer_km_s"] = _vec(r), _vec(v)
        fb["r_target_km"], fb["v_target_km_s"] = _vec(rt), _vec(vt)


def add_approaches(scenario, out_legs, targets: dict, propagate, pole) -> None:
    """Each leg's closest approach to its target, in the plan's dynamics (propagate(r, v, dt, pole,
    t0), the dynamics registry's), from the flyby state over the coast about it: from the second impulse
    to the next leg's first (or the initial slide after the last flyby). Sets leg["approach"]:
    time, distance, relative speed and the phase angle there (model/standoff.py)."""
    c = scenario.constraints
    for k, leg in enumerate(out_legs):
        fb = leg["flyby"]
        t_e = float(leg["flyby_s"])
        t_hi = float(out_legs[k + 1]["impulses"][0]["t_s"]) if k + 1 < len(out_legs) else t_e + c.initial_slide_s
        window = (float(leg["impulses"][1]["t_s"]), min(t_hi, t_e + APPROACH_SPAN_S))
        window = (max(window[0], t_e - APPROACH_SPAN_S), window[1])
        a = flyby_approach(fb["r_km"], fb["v_servicer_km_s"], t_e, targets[leg["target"]].states, window,
                           lambda r, v, dt, t_e=t_e: propagate(r, v, dt, pole, t0=t_e))
        phase = phase_angle_deg(a.r_rel_km, sun_direction(*scenario.clock.tt(a.t_s)))
        leg["approach"] = dict(a.as_dict(), utc=scenario.clock.iso(a.t_s),
                               phase_deg=phase if math.isfinite(phase) else None)


#: a flyby's closest approach is looked for this far (s) on either side of it, within its coast
APPROACH_SPAN_S = 300.0



def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def plan_to_json(plan: dict) -> str:
    return json.dumps(_jsonable(plan), indent=1, allow_nan=False) + "\n"


def write_plan(plan: dict, path) -> Path:
    """Write plan to path atomically (write_text_atomic)."""
    return write_text_atomic(path, plan_to_json(plan))


def write_text_atomic(path, text: str) -> Path:
    """text written to a temporary file in path's folder, synced, then renamed onto path: a reader
    never sees half a file (the plan file, the CCSDS products)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


_REQUIRED = {"scenario": str, "epoch": str, "method": str, "frame": str, "sequence": list, "legs": list,
             "total_dv_m_s": (int, float), "fuel_kg": (int, float), "mission_time_h": (int, float),
             "feasible": bool, "violations": list}
_LEG = {"target": str, "t_start_s": (int, float), "flyby_s": (int, float), "impulses": list, "flyby": dict}
_FLYBY = {"asl_deg": (int, float), "rel_vel_km_s": (int, float), "r_km": list, "v_servicer_km_s": list,
          "v_target_km_s": list}


def _check(d, spec, where):
    for key, typ in spec.items():
        if key not in d:
            raise PlanError(f"plan key '{where}{key}': missing")
        if not isinstance(d[key], typ) or (typ is not bool and isinstance(d[key], bool)):
            raise PlanError(f"plan key '{where}{key}': unexpected type {type(d[key]).__name__}")


def load_plan(source) -> dict:
    """Load and check a plan file (or an already-parsed dict)."""
    if isinstance(source, dict):
        plan = source
    else:
        path = Path(source)
        try:
            plan = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise PlanError(f"plan file {path}: not found") from None
        except json.JSONDecodeError as exc:
            raise PlanError(f"plan file {path}: not valid JSON at line {exc.lineno}, column {exc.colno}: "
                            f"{exc.msg}") from None
        except RecursionError:
            raise PlanError(f"plan file {path}: nested too deeply to be a plan") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise PlanError(f"plan file {path}: cannot be read ({exc})") from None
    if not isinstance(plan, dict):
        raise PlanError("plan: expected a JSON object")
    if plan.get("format") == CAMPAIGN_FORMAT:
        return _checked_campaign(plan)
    return _checked_plan(plan)


#: the format of a campaign plan (several servicers' plans in one file; msfi_core/campaign.py)
CAMPAIGN_FORMAT = "msfi-campaign-1"
_CAMPAIGN = {"scenario": str, "epoch": str, "frame": str, "servicers": list, "plans": list,
             "total_dv_m_s": (int, float), "fuel_kg": (int, float), "mission_time_h": (int, float),
             "feasible": bool, "violations": list}


def _checked_campaign(plan: dict) -> dict:
    """A campaign plan checked: its own keys, and each servicer's plan as a plan file's."""
    _check(plan, _CAMPAIGN, "")
    ids = []
    for k, sub in enumerate(plan["plans"]):
        if not isinstance(sub, dict):
            raise PlanError(f"plan key 'plans[{k}]': expected an object")
        try:
            _checked_plan(sub)
        except PlanError as exc:
            raise PlanError(f"campaign plan, plans[{k}]: {exc}") from None
        sid = sub.get("servicer", {}).get("id") if isinstance(sub.get("servicer"), dict) else None
        if not isinstance(sid, str):
            raise PlanError(f"plan key 'plans[{k}].servicer.id': expected the servicer's id")
        ids.append(sid)
    if len(set(ids)) != len(ids):
        raise PlanError(f"plan key 'plans': a servicer has more than one plan ({', '.join(ids)})")
    return plan


def _checked_plan(plan: dict) -> dict:
    """One servicer's plan checked (module docstring of load_plan)."""
    _check(plan, _REQUIRED, "")
    try:
        MissionClock.from_iso(plan["epoch"])
    except ValueError:
        raise PlanError(f"plan key 'epoch': expected an ISO 8601 UTC time, got {show(plan['epoch'])}") from None
    if plan["frame"] != "GCRF":
        raise PlanError(f"plan key 'frame': only GCRF is supported, got {plan['frame']!r}")
    model = plan.get("dynamics", {}).get("model") if isinstance(plan.get("dynamics"), dict) else None
    if model is not None and model not in dynamics.NAMES:
        raise PlanError(f"plan key 'dynamics.model': expected one of {', '.join(dynamics.NAMES)}, got {show(model)}")
    for k, leg in enumerate(plan["legs"]):
        where = f"legs[{k}]."
        if not isinstance(leg, dict):
            raise PlanError(f"plan key 'legs[{k}]': expected an object")
        _check(leg, _LEG, where)
        _check(leg["flyby"], _FLYBY, where + "flyby.")
        if len(leg["impulses"]) != 2:
            raise PlanError(f"plan key '{where}impulses': expected two impulses")
        for q, imp in enumerate(leg["impulses"]):
            if not isinstance(imp, dict) or not _is_number(imp.get("t_s")) \
                    or not (isinstance(imp.get("dv_m_s"), list) and len(imp["dv_m_s"]) == 3
                            and all(_is_number(x) for x in imp["dv_m_s"])):
                raise PlanError(f"plan key '{where}impulses[{q}]': expected {{t_s, dv_m_s: [x, y, z]}} "
                                f"with finite numbers")
            if abs(imp["t_s"]) > MAX_TIME_S or any(abs(x) > MAX_DV_M_S for x in imp["dv_m_s"]):
                raise PlanError(f"plan key '{where}impulses[{q}]': time or impulse out of range "
                                f"(|t_s| <= {MAX_TIME_S:g} s, |dv| <= {MAX_DV_M_S:g} m/s)")
        for key in ("t_start_s", "flyby_s"):
            if not _is_number(leg[key]) or abs(leg[key]) > MAX_TIME_S:
                raise PlanError(f"plan key '{where}{key}': expected a finite time within {MAX_TIME_S:g} s "
                                f"of the epoch, got {show(leg[key])}")
        fb = leg["flyby"]
        for key in ("r_km", "v_servicer_km_s", "v_target_km_s"):
            if len(fb[key]) != 3 or not all(_is_number(x) for x in fb[key]):
                raise PlanError(f"plan key '{where}flyby.{key}': expected three finite numbers")
        for key in ("asl_deg", "rel_vel_km_s"):
            if not _is_number(fb[key]):
                raise PlanError(f"plan key '{where}flyby.{key}': expected a finite number, got {show(fb[key])}")
    for key in ("total_dv_m_s", "fuel_kg", "mission_time_h"):
        if not _is_number(plan[key]):
            raise PlanError(f"plan key '{key}': expected a finite number, got {show(plan[key])}")
    return plan


#: a plan's times lie within ten years of its epoch, its impulses below 100 km/s (else the file is bad)
MAX_TIME_S = 10 * 365.25 * 86400.0
MAX_DV_M_S = 1e5


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
