"""Conversions between msfi_msgs / ROS messages and msfi_core's types, in one place.

At the ROS boundary everything is SI (m, m/s, rad, s, kg) and GCRF (frame_id "gcrf"); msfi_core
works in km, km/s. A plan request becomes a scenario dict in the file format of
docs/spec/FORMATS.md, checked by msfi_core's one scenario loader. Times: builtin_interfaces/Time
holds POSIX seconds (UTC, leap seconds not counted, as ROS does).
"""
from __future__ import annotations

import math
import re
from datetime import datetime, timedelta, timezone

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, Vector3
from nav_msgs.msg import Path
from std_msgs.msg import Header

from msfi_core.astro.tle import TleError, parse_tle
from msfi_core.model.settings import MAX_SERVICERS, from_param, show
from msfi_core.plans.plan import plan_to_json
from msfi_msgs.msg import FlybyReport, Impulse, ImpulseSchedule, TargetTle

from .inputs import MAX_LINE_CHARS, MAX_TEXT_CHARS
from .params import ROWS, check_parameter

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


#: a TLE epoch before the first satellite's launch (1957-10-04) or this far past the wall clock
#: cannot be a real element set (TLEs are fitted to past observations): refused
FIRST_EPOCH_JD = 2436115.5
MAX_FUTURE_DAYS = 30.0
MAX_ID_CHARS = MAX_TEXT_CHARS


def check_tle(msg: TargetTle, now_jd: float | None = None):
    """The parsed TLE of a TargetTle message, or TleError/ValueError naming the problem: an empty
    or overlong id or name, a malformed element set (msfi_core.astro.tle), or an epoch no real TLE
    has (before 1957-10-04, or more than MAX_FUTURE_DAYS after now_jd, default the wall clock)."""
    if not msg.id.strip():
        raise ValueError("empty target id")
    if len(msg.id) > MAX_ID_CHARS or len(msg.name) > MAX_ID_CHARS:
        raise ValueError(f"id or name longer than {MAX_ID_CHARS} characters")
    if len(msg.line1) > MAX_LINE_CHARS or len(msg.line2) > MAX_LINE_CHARS:
        raise ValueError(f"a line longer than {MAX_LINE_CHARS} characters")
    tle = parse_tle(msg.line1, msg.line2)
    epoch = tle_epoch_jd(tle)
    now_jd = now_jd if now_jd is not None else datetime.now(timezone.utc).timestamp() / 86400.0 + 2440587.5
    if epoch < FIRST_EPOCH_JD:
        raise ValueError("epoch before 1957-10-04 (the first satellite)")
    if epoch > now_jd + MAX_FUTURE_DAYS:
        raise ValueError(f"epoch {epoch - now_jd:.0f} days in the future")
    return tle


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
    extra = list(getattr(request, "extra_servicers", []) or [])
    if len(extra) + 1 > MAX_SERVICERS:
        raise RequestError(codes.INVALID_REQUEST, f"extra_servicers: {len(extra)} servicers, at most "
                           f"{MAX_SERVICERS - 1} besides servicer")
    fleet = [_servicer_entry(sv, "servicer", 1)]
    for k, x in enumerate(extra):
        where = f"extra_servicers[{k}]"
        if (x.epoch.sec, x.epoch.nanosec) not in ((0, 0), (sv.epoch.sec, sv.epoch.nanosec)):
            raise RequestError(codes.INVALID_REQUEST, f"{where}.epoch: a campaign's servicers share the mission "
                               f"start: leave it unset or give servicer.epoch ({time_to_iso(sv.epoch)})")
        fleet.append(_servicer_entry(x, where, k + 2))
    ids = [f["id"] for f in fleet]
    if len(set(ids)) != len(ids):
        raise RequestError(codes.INVALID_REQUEST, f"servicer ids repeat: {show(', '.join(ids), 120)}")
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
    values = {}
    for name, row in ROWS.items():
        value = params[name]
        if row.request:
            given = getattr(st, name)
            if isinstance(given, float) and math.isinf(given) and not (row.null and given > 0):
                raise RequestError(codes.INVALID_REQUEST, f"settings.{name}: infinite value (only "
                                   f"relative_speed_max may be +inf)")
            if not _unset(name, given):
                why = check_parameter(name, given)
                if why:
                    raise RequestError(codes.INVALID_REQUEST, f"settings.{why}")
                value = given
        values[name] = value
    out = {"name": "ros-request", "epoch": time_to_iso(sv.epoch),
           "targets": [{"id": i, "name": targets[i].name or i, "tle": [targets[i].line1, targets[i].line2]}
                       for i in ids],
           "runs": int(values["runs"])}
    for name, row in ROWS.items():
        if row.section == "node":
            continue
        section = out
        for part in row.section.split("."):
            section = section.setdefault(part, {})
        section[row.key] = from_param(row, values[name])
    defaults = out.pop("servicer", {})              # the node's mass, Isp and g0 (its parameters)
    if extra:
        out["servicers"] = [{**defaults, **f} for f in fleet]      # a campaign (msfi_core/campaign.py)
    else:
        out["servicer"] = {**defaults, **{k: v for k, v in fleet[0].items() if k != "id"}}
    return out


def _servicer_entry(sv, where: str, number: int) -> dict:
    """One ServicerState as a scenario servicer object (FORMATS.md), checked; `number` names it
    (servicer-N) when its id is empty."""
    from msfi_msgs.srv import PlanInspection
    bad = PlanInspection.Response.INVALID_REQUEST
    pos = np.array([sv.position.x, sv.position.y, sv.position.z]) / 1000.0
    vel = np.array([sv.velocity.x, sv.velocity.y, sv.velocity.z]) / 1000.0
    budget = float(getattr(sv, "delta_v_budget", 0.0))
    if not _finite(*pos, *vel, sv.mass, sv.specific_impulse, budget):
        raise RequestError(bad, f"{where} state has a NaN or infinite value")
    if sv.mass < 0 or sv.specific_impulse < 0 or budget < 0:
        raise RequestError(bad, f"{where}: mass, specific impulse and delta_v_budget must not be negative")
    if sv.mass:
        _in_range(f"{where}.mass", sv.mass, "mass")
    if sv.specific_impulse:
        _in_range(f"{where}.specific_impulse", sv.specific_impulse, "specific_impulse")
    sid = str(getattr(sv, "id", "") or f"servicer-{number}")
    if not sid.strip() or len(sid) > 64 or not sid.isprintable():
        raise RequestError(bad, f"{where}.id: expected a name of 1 to 64 printable characters, got {show(sid, 80)}")
    out = {"id": sid, "state": {"r_km": pos.tolist(), "v_km_s": vel.tolist()}}
    if sv.mass:
        out["mass_kg"] = sv.mass
    if sv.specific_impulse:
        out["isp_s"] = sv.specific_impulse
    if budget:
        out["dv_budget_m_s"] = budget
    return out


def goal_to_request(goal):
    """The action's goal as the service's request: every request field copied by name (the goal has
    the request's fields, docs/spec/ROS.md), so a field appended to both is never left behind."""
    from msfi_msgs.srv import PlanInspection
    fields = PlanInspection.Request.get_fields_and_field_types()
    return PlanInspection.Request(**{name: getattr(goal, name) for name in fields})


def request_words(text: str) -> str:
    """A scenario loader's message in the request's names: "request field", and a campaign's
    servicers[0] / servicers[k] as servicer / extra_servicers[k - 1]."""
    def name(m):
        k = int(m.group(1))
        return "servicer" if k == 0 else f"extra_servicers[{k - 1}]"
    return re.sub(r"\bservicers\[(\d+)\]", name, text.replace("scenario key", "request field"))


def _unset(name: str, value) -> bool:
    """A request field that leaves the parameter in force: 0, "" or NaN (msg/PlannerSettings.msg);
    for the seed, any negative value (0 is a seed)."""
    if isinstance(value, str):
        return value == ""
    if isinstance(value, float) and math.isnan(value):
        return True
    if name == "seed":
        return value < 0
    return value == 0


def _in_range(field: str, value, name: str) -> None:
    """value within the range of the node parameter `name` (msfi_ros/params.py), else RequestError."""
    from msfi_msgs.srv import PlanInspection
    why = check_parameter(name, value)
    if why:
        raise RequestError(PlanInspection.Response.INVALID_REQUEST, f"{field}: {why}")


def _vec3(values, scale=1.0) -> Vector3:
    return Vector3(x=float(values[0]) * scale, y=float(values[1]) * scale, z=float(values[2]) * scale)


def _point(values, scale=1.0) -> Point:
    return Point(x=float(values[0]) * scale, y=float(values[1]) * scale, z=float(values[2]) * scale)


def plan_to_schedule(plan: dict, epoch: Time) -> ImpulseSchedule:
    """A plan (FORMATS.md) as an ImpulseSchedule (SI units, GCRF), the plan file itself in
    plan_json."""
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
            repaired=bool(leg["repaired"]), **_approach(leg, epoch)))
    msg.total_delta_v = float(plan["total_dv_m_s"])
    msg.propellant_mass = float(plan["fuel_kg"])
    msg.mission_duration = float(plan["mission_time_h"]) * 3600.0
    msg.feasible = bool(plan["feasible"])
    msg.violations = [violation_text(v) for v in plan["violations"]]
    ver = plan.get("verification") or {}
    msg.verified = bool(ver.get("ok", False))
    dyn = plan.get("dynamics") or {}
    msg.dynamics = str(dyn.get("model") or "two_body")
    msg.corrected = bool(dyn.get("corrected", False))
    msg.two_body_delta_v = float(dyn.get("two_body_total_dv_m_s", plan["total_dv_m_s"]))
    msg.plan_json = plan_to_json(plan)
    return msg


def _approach(leg: dict, epoch: Time) -> dict:
    """The FlybyReport fields of a leg's closest approach and aim point (NaN when it has none)."""
    a, fb = leg.get("approach") or {}, leg["flyby"]
    nan = float("nan")
    phase = a.get("phase_deg")
    return {"closest_approach": a["distance_km"] * 1000.0 if a else nan,
            "closest_approach_stamp": offset_time(epoch, a["t_s"]) if a else Time(),
            "closest_approach_speed": a["rel_speed_km_s"] * 1000.0 if a else nan,
            "phase_angle": math.radians(phase) if phase is not None else nan,
            "aim_point": _point(fb.get("aim_km") or fb["r_km"], 1000.0)}


def violation_text(v: dict) -> str:
    if v.get("after") == "pre-check" and v.get("message"):
        return f"pre-check: {v['message']}"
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
