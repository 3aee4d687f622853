"""Conversions between msfi_msgs / ROS messages and msfi_core's types, in one place.

At the ROS boundary everything is SI (m, m/s, rad, s, kg) and GCRF (frame_id "gcrf"); msfi_core
works in km, km/s. A plan request becomes a scenario dict in the file format of
docs/spec/FORMATS.md, checked by msfi_core's one scenario loader. Times: builtin_interfaces/Time
holds POSIX seconds (UTC, leap seconds not counted, as ROS does).
"""
from __future__ import annotations

import math
from datetime import datetime, timedelta, timezone

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, Vector3
from nav_msgs.msg import Path
from std_msgs.msg import Header

from msfi_core.astro.tle import TleError, parse_tle
from msfi_core.model.settings import show
from msfi_msgs.msg import FlybyReport, Impulse, ImpulseSchedule, TargetTle

from .params import PARAMETERS

FRAME = "gcrf"
_EPOCH0 = datetime(1970, 1, 1, tzinfo=timezone.utc)


class RequestError(ValueError):
    """A request refused: ``code`` is a PlanInspection error code."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


def time_to_iso(t: Time) -> str:
    dt = _EPOCH0 + timedelta(seconds=int(t.sec), microseconds=int(t.nanosec) // 1000)
    return dt.strftime("%Y-%m-%dT%H:%M:%S.%f") + "Z"


def iso_to_time(text: str) -> Time:
    dt = datetime.strptime(text.rstrip("Z"), "%Y-%m-%dT%H:%M:%S.%f" if "." in text else "%Y-%m-%dT%H:%M:%S")
    dt = dt.replace(tzinfo=timezone.utc)
    delta = dt - _EPOCH0
    total_us = (delta.days * 86400 + delta.seconds) * 1_000_000 + delta.microseconds
    return Time(sec=total_us // 1_000_000, nanosec=(total_us % 1_000_000) * 1000)


def offset_time(epoch: Time, seconds: float) -> Time:
    ns = int(epoch.sec) * 1_000_000_000 + int(epoch.nanosec) + int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def time_seconds(t: Time) -> float:
    return int(t.sec) + int(t.nanosec) * 1e-9


def _finite(*values) -> bool:
    return all(math.isfinite(float(v)) for v in values)


def check_tle(msg: TargetTle):
    """The parsed TLE of a TargetTle message, or TleError/ValueError naming the problem."""
    if not msg.id.strip():
        raise ValueError("empty target id")
    return parse_tle(msg.line1, msg.line2)


def tle_epoch_jd(tle) -> float:
    a, b = tle.epoch_jd
    return a + b


def scenario_dict(request, catalogue: dict, params: dict) -> dict:
    """A scenario (FORMATS.md) for a PlanInspection request; raises RequestError."""
    from msfi_msgs.srv import PlanInspection
    codes = PlanInspection.Response
    sv = request.servicer
    if sv.epoch.sec == 0 and sv.epoch.nanosec == 0:
        raise RequestError(codes.INVALID_REQUEST, "servicer.epoch is not set")
    if not 0 <= sv.epoch.nanosec < 1_000_000_000:
        raise RequestError(codes.INVALID_REQUEST, f"servicer.epoch.nanosec must be below 1e9, got {sv.epoch.nanosec}")
    pos = np.array([sv.position.x, sv.position.y, sv.position.z]) / 1000.0
    vel = np.array([sv.velocity.x, sv.velocity.y, sv.velocity.z]) / 1000.0
    if not _finite(*pos, *vel, sv.mass, sv.specific_impulse):
        raise RequestError(codes.INVALID_REQUEST, "servicer state has a NaN or infinite value")
    if sv.mass < 0 or sv.specific_impulse < 0:
        raise RequestError(codes.INVALID_REQUEST, "servicer mass and specific impulse must not be negative")
    if sv.mass:
        _in_range("servicer.mass", sv.mass, "mass")
    if sv.specific_impulse:
        _in_range("servicer.specific_impulse", sv.specific_impulse, "specific_impulse")
    targets = dict(catalogue)
    for t in request.extra_targets:
        try:
            check_tle(t)
        except (TleError, ValueError) as exc:
            raise RequestError(codes.INVALID_REQUEST, f"extra target {show(t.id)}: {exc}") from None
        targets[t.id] = t
    ids = list(request.target_ids) if len(request.target_ids) else sorted(targets)
    if not ids:
        raise RequestError(codes.INVALID_REQUEST, "no targets: the catalogue is empty and the request names none")
    if len(ids) > params["max_targets"]:
        what = "the request names" if len(request.target_ids) else "target_ids is empty and the catalogue has"
        raise RequestError(codes.INVALID_REQUEST, f"{what} {len(ids)} targets, more than max_targets = "
                           f"{params['max_targets']}: name at most that many in target_ids")
    unknown = [i for i in ids if i not in targets]
    if unknown:
        shown = ", ".join(show(i, 40) for i in unknown[:10]) + (f" and {len(unknown) - 10} more" if len(unknown) > 10 else "")
        raise RequestError(codes.UNKNOWN_TARGET, f"unknown target id(s): {shown}")
    if len(set(ids)) != len(ids):
        raise RequestError(codes.INVALID_REQUEST, "target_ids repeat")
    st = request.settings
    floats = (st.time_limit, st.asl_min, st.delta_v_max, st.perigee_altitude_min)
    if any(isinstance(v, float) and math.isinf(v) for v in floats) or (
            isinstance(st.relative_speed_max, float) and math.isinf(st.relative_speed_max) and st.relative_speed_max < 0):
        raise RequestError(codes.INVALID_REQUEST, "settings: infinite value (only relative_speed_max may be +inf)")

    def pick(value, name, zero_is_default=True):
        """Request override, or the parameter when 0, '' or NaN."""
        if isinstance(value, str):
            return value or params[name]
        if isinstance(value, float) and math.isnan(value):
            return params[name]
        if zero_is_default and value == 0:
            return params[name]
        return value

    method = pick(st.method, "method")
    if method not in ("repair", "nonrepair"):
        raise RequestError(codes.INVALID_REQUEST, f"settings.method must be repair or nonrepair, got {show(method)}")
    rel = pick(st.relative_speed_max, "relative_speed_max")
    seed = int(st.seed) if st.seed >= 0 else int(params["seed"])
    limit = pick(st.time_limit, "time_limit")
    for name in ("population", "generations", "runs", "time_limit", "asl_min", "relative_speed_max",
                 "delta_v_max", "perigee_altitude_min"):        # settings fields named as their parameters
        _in_range(f"settings.{name}", pick(getattr(st, name), name), name)
    return {
        "name": "ros-request",
        "epoch": time_to_iso(sv.epoch),
        "servicer": {"state": {"r_km": pos.tolist(), "v_km_s": vel.tolist()},
                     "mass_kg": sv.mass or params["mass"], "isp_s": sv.specific_impulse or params["specific_impulse"],
                     "g0_m_s2": params["standard_gravity"]},
        "targets": [{"id": i, "name": targets[i].name or i, "tle": [targets[i].line1, targets[i].line2]} for i in ids],
        "constraints": {
            "asl_min_deg": math.degrees(pick(st.asl_min, "asl_min")),
            "rel_vel_max_km_s": None if math.isinf(rel) else rel / 1000.0,
            "dv_max_m_s": pick(st.delta_v_max, "delta_v_max"),
            "perigee_alt_min_km": pick(st.perigee_altitude_min, "perigee_altitude_min") / 1000.0,
            "leg_time_min_h": params["leg_time_min"] / 3600.0,
            "leg_time_max_h": params["leg_time_max"] / 3600.0,
            "initial_slide_s": params["initial_slide"],
            "end_slide_s": params["end_slide"],
            "min_impulse_spacing_s": params["min_impulse_spacing"],
        },
        "repair": {
            "gamma_min_deg": math.degrees(params["gamma_min"]), "gamma_max_deg": math.degrees(params["gamma_max"]),
            "v_min_km_s": params["flyby_speed_min"] / 1000.0, "v_max_km_s": params["flyby_speed_max"] / 1000.0,
            "e_max": params["eccentricity_max"], "t1_samples": params["t1_samples"], "final_arc_s": params["final_arc"],
            "angle_search": bool(params["angle_search"]),
        },
        "optimizer": {
            "population": pick(st.population, "population"), "generations": pick(st.generations, "generations"),
            "p_crossover": params["p_crossover"], "p_mutation": params["p_mutation"],
            "tournament": params["tournament"], "method": method,
            "seed": seed if seed >= 0 else None,
            "time_limit_s": limit if limit > 0 else None,
            "penalties": {"dv": params["penalty_dv"], "perigee": params["penalty_perigee"],
                          "asl": params["penalty_asl"], "rel_vel": params["penalty_rel_vel"]},
        },
        "runs": int(pick(st.runs, "runs")),
    }


def _in_range(field: str, value, name: str) -> None:
    """value within the range of the node parameter `name` (msfi_ros/params.py), else RequestError."""
    from msfi_msgs.srv import PlanInspection
    rng = PARAMETERS[name][2]
    if rng is None:
        return
    lo, hi = rng
    if not (lo <= value <= hi):
        raise RequestError(PlanInspection.Response.INVALID_REQUEST,
                           f"{field} must be within [{lo:g}, {hi:g}], got {value:g}")


def _vec3(values, scale=1.0) -> Vector3:
    return Vector3(x=float(values[0]) * scale, y=float(values[1]) * scale, z=float(values[2]) * scale)


def _point(values, scale=1.0) -> Point:
    return Point(x=float(values[0]) * scale, y=float(values[1]) * scale, z=float(values[2]) * scale)


def plan_to_schedule(plan: dict, epoch: Time) -> ImpulseSchedule:
    """A plan (FORMATS.md) as an ImpulseSchedule (SI units, GCRF)."""
    msg = ImpulseSchedule()
    msg.header = Header(stamp=epoch, frame_id=FRAME)
    msg.sequence = list(plan["sequence"])
    for leg in plan["legs"]:
        for k, imp in enumerate(leg["impulses"], start=1):
            msg.impulses.append(Impulse(stamp=offset_time(epoch, imp["t_s"]), target_id=leg["target"], index=k,
                                        delta_v=_vec3(imp["dv_m_s"])))
        fb = leg["flyby"]
        msg.flybys.append(FlybyReport(
            target_id=leg["target"], stamp=offset_time(epoch, leg["flyby_s"]),
            position=_point(fb["r_km"], 1000.0), servicer_velocity=_vec3(fb["v_servicer_km_s"], 1000.0),
            target_velocity=_vec3(fb["v_target_km_s"], 1000.0), sun_exclusion_angle=math.radians(fb["asl_deg"]),
            relative_speed=fb["rel_vel_km_s"] * 1000.0, min_perigee_altitude=leg["perigee_alt_min_km"] * 1000.0,
            repaired=bool(leg["repaired"])))
    msg.total_delta_v = float(plan["total_dv_m_s"])
    msg.propellant_mass = float(plan["fuel_kg"])
    msg.mission_duration = float(plan["mission_time_h"]) * 3600.0
    msg.feasible = bool(plan["feasible"])
    msg.violations = [violation_text(v) for v in plan["violations"]]
    ver = plan.get("verification") or {}
    msg.verified = bool(ver.get("ok", False))
    return msg


def violation_text(v: dict) -> str:
    value = "" if v.get("value") is None else f" = {v['value']:.6g}"
    limit = "" if v.get("limit") is None else f" (limit {v['limit']:.6g})"
    return f"leg {v['leg']} target {v.get('target', '?')}: {v['constraint']}{value}{limit}"


def samples_to_path(t, r_km, epoch: Time) -> Path:
    """Trajectory samples (s since epoch, km) as a nav_msgs/Path in GCRF (m)."""
    path = Path()
    path.header = Header(stamp=epoch, frame_id=FRAME)
    for ti, ri in zip(np.asarray(t), np.asarray(r_km)):
        pose = PoseStamped()
        pose.header = Header(stamp=offset_time(epoch, float(ti)), frame_id=FRAME)
        pose.pose.position = _point(ri, 1000.0)
        pose.pose.orientation.w = 1.0
        path.poses.append(pose)
    return path
