"""A plan as CCSDS Orbit Data Messages (CCSDS 502.0-B-3), for a ground segment's flight-dynamics
system: the OEM (the planned trajectory) and the OPM (the initial state and one manoeuvre per
impulse), both KVN, reference frame GCRF, centre EARTH, time system UTC.

- OEM: one segment per coast arc (plans/trajectory.py ``coast_arcs``: split at every impulse and at
  every flyby). A segment that starts at an impulse holds the state after it, one that ends there
  the state before it: a reader sees each impulse as the velocity step between two segments at the
  same epoch. States every ``step_s`` and at both ends, km and km/s.
- OPM: the plan's initial state, the servicer's mass, and per impulse a block MAN_EPOCH_IGNITION,
  MAN_DURATION 0 (impulsive), MAN_DELTA_MASS (the rocket equation on the mass left before it,
  model/rocket.py, negative as the standard has it), MAN_REF_FRAME GCRF and MAN_DV_1..3 (km/s).

Both are written here, not by a library: the ``oem`` package (MIT) writes an OEM, but its writer
alone takes 2.7-3.1x as long as this whole export, re-flight included (astropy formats each epoch;
bench/export.py: 9.7-10.4 s against 3.2-3.9 s for a 30-leg plan at 10 s), no permissively
licensed library writes OPM manoeuvres with their mass change (beyond 0.9 writes MAN_DELTA_MASS 0),
and ccsds-ndm is GPL-3.0-or-later. The tests read both files back with ``oem`` and ccsds-ndm, two
independent readers (KVN grammar, the standard's XSD-derived model).

Epochs: the plan's mission seconds (SI seconds since its epoch) as UTC through ERFA
(astro/timescales.py, leap seconds counted), to the microsecond (7.6 mm along a LEO orbit).
"""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from msfi_core.astro.timescales import MissionClock
from msfi_core.model.rocket import propellant_kg
from msfi_core.plans.plan import write_text_atomic
from msfi_core.plans.trajectory import coast_arcs, impulse_events

VERSION = "3.0"                     # CCSDS 502.0-B-3 (ODM version 3)
ORIGINATOR = "MSFI_ROS"
OBJECT_NAME = "SERVICER"
OBJECT_ID = "SERVICER"              # a planned servicer has no international designator yet
DEFAULT_STEP_S = 60.0
MAX_OEM_STATES = 2_000_000          # about 300 MB of KVN: a step that would write more is refused


class ExportError(ValueError):
    """A plan that cannot be exported (no legs, no servicer mass)."""


def _epoch(clock: MissionClock, t: float) -> str:
    return clock.iso(t, digits=6).rstrip("Z")


def _created() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%f")


def _servicer(plan: dict):
    sv = plan.get("servicer") or {}
    if not plan.get("legs"):
        raise ExportError("the plan has no legs: nothing to export")
    if "mass_kg" not in sv or "isp_s" not in sv:
        raise ExportError("the plan does not record the servicer's mass and specific impulse (a plan made "
                          "before they were recorded): give its scenario")
    return np.asarray(sv["r_km"], float), np.asarray(sv["v_km_s"], float), sv


def oem_text(plan: dict, step_s: float = DEFAULT_STEP_S) -> str:
    """The plan's trajectory as an OEM (KVN): one segment per coast arc."""
    if not step_s > 0 or not np.isfinite(step_s):
        raise ExportError(f"the OEM step must be a positive number of seconds, got {step_s}")
    r0, v0, _ = _servicer(plan)
    span = max(float(leg["flyby_s"]) for leg in plan["legs"])
    if span / step_s > MAX_OEM_STATES:
        raise ExportError(f"an OEM step of {step_s:g} s would write about {span / step_s:.3g} states over the "
                          f"plan's {span / 3600.0:.1f} h, more than {MAX_OEM_STATES}: use a longer step")
    clock = MissionClock.from_iso(plan["epoch"])
    out = [f"CCSDS_OEM_VERS = {VERSION}", _comment(plan), f"CREATION_DATE = {_created()}",
           f"ORIGINATOR = {ORIGINATOR}", ""]
    for arc in coast_arcs(r0, v0, plan, step_s):
        epochs = [e.rstrip("Z") for e in clock.isos(arc.t, digits=6)]
        keep = [k for k in range(len(epochs)) if k == len(epochs) - 1 or epochs[k] != epochs[k + 1]]
        out += ["META_START", f"OBJECT_NAME = {OBJECT_NAME}", f"OBJECT_ID = {OBJECT_ID}", "CENTER_NAME = EARTH",
                "REF_FRAME = GCRF", "TIME_SYSTEM = UTC", f"START_TIME = {epochs[0]}", f"STOP_TIME = {epochs[-1]}",
                "META_STOP", f"COMMENT from {_EVENT[arc.start]} to {_EVENT[arc.end]}"]
        states = np.hstack([arc.r, arc.v])[keep]
        out += [f"{epochs[k]} " + " ".join(f"{x:.15e}" for x in row) for k, row in zip(keep, states.tolist())]
        out.append("")
    return "\n".join(out)


_EVENT = {"start": "the initial state", "impulse": "an impulse", "flyby": "a flyby"}


def _comment(plan: dict) -> str:
    return (f"COMMENT msfi plan: sequence {', '.join(plan['sequence'])}; total dv {plan['total_dv_m_s']:.3f} m/s; "
            f"dynamics {(plan.get('dynamics') or {}).get('model', 'two_body')}")


def maneuvers(plan: dict) -> list[dict]:
    """Per impulse in time order: {t_s, dv_km_s [3], mass_before_kg, delta_mass_kg (< 0)}."""
    _, _, sv = _servicer(plan)
    exhaust = float(sv["isp_s"]) * float(sv.get("g0_m_s2", 9.80665))
    mass, out = float(sv["mass_kg"]), []
    for t, dv in impulse_events(plan):
        used = float(propellant_kg(mass, exhaust, float(np.linalg.norm(dv)) * 1000.0))
        out.append({"t_s": t, "dv_km_s": dv, "mass_before_kg": mass, "delta_mass_kg": -used})
        mass -= used
    return out


def opm_text(plan: dict) -> str:
    """The plan's initial state and manoeuvres as an OPM (KVN)."""
    r0, v0, sv = _servicer(plan)
    clock = MissionClock.from_iso(plan["epoch"])
    lines = [f"CCSDS_OPM_VERS = {VERSION}", _comment(plan), f"CREATION_DATE = {_created()}", f"ORIGINATOR = {ORIGINATOR}", "",
             f"OBJECT_NAME = {OBJECT_NAME}", f"OBJECT_ID = {OBJECT_ID}", "CENTER_NAME = EARTH",
             "REF_FRAME = GCRF", "TIME_SYSTEM = UTC", "",
             f"EPOCH = {_epoch(clock, 0.0)}"]
    for key, value in zip(("X", "Y", "Z"), r0):
        lines.append(f"{key} = {value:.9f} [km]")
    for key, value in zip(("X_DOT", "Y_DOT", "Z_DOT"), v0):
        lines.append(f"{key} = {value:.12f} [km/s]")
    lines += ["", f"MASS = {float(sv['mass_kg']):.6f} [kg]"]
    for k, man in enumerate(maneuvers(plan), start=1):
        lines += ["", f"COMMENT impulse {k}", f"MAN_EPOCH_IGNITION = {_epoch(clock, man['t_s'])}",
                  "MAN_DURATION = 0.000 [s]", f"MAN_DELTA_MASS = {man['delta_mass_kg']:.6f} [kg]",
                  "MAN_REF_FRAME = GCRF"]
        lines += [f"MAN_DV_{q} = {value:.12f} [km/s]" for q, value in enumerate(man["dv_km_s"], start=1)]
    return "\n".join(lines) + "\n"


def write_oem(plan: dict, path, step_s: float = DEFAULT_STEP_S) -> Path:
    return write_text_atomic(path, oem_text(plan, step_s))


def write_opm(plan: dict, path) -> Path:
    return write_text_atomic(path, opm_text(plan))
