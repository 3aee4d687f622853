"""The planner node's parameters, made from one table: every setting row of msfi_core's table
(msfi_core/model/settings.py) that names a parameter (its default and bounds converted to SI), and
the node's own rows below (same Setting type). The node declares them with their ranges, checks
every set against its row, converts requests through the same rows (convert.py), and
config/planner.yaml is written from them (scripts/write-params-yaml). SI units.
"""
from __future__ import annotations

import math

from msfi_core.model.settings import MAX_TARGETS, SETTINGS, Setting, param_default, param_range, show

_N = "node"

#: the node's own settings (not scenario keys)
NODE_SETTINGS: tuple[Setting, ...] = (
    Setting(_N, "runs", 1, "Independent runs per request, the best is kept", kind="int", lo=1, hi=1000,
            param="runs", request=True),
    Setting(_N, "workers", 0, "Processes for independent runs; 0: one per core", kind="int", lo=0, hi=256,
            param="workers"),
    Setting(_N, "record_directory", "~/.ros/msfi_runs", "Directory of the MCAP file written for every plan "
            "request (not empty)", kind="text", param="record_directory"),
    Setting(_N, "trajectory_step", 60.0, "Time step of the published trajectory samples", "s", lo=1.0, hi=3600.0,
            param="trajectory_step"),
    Setting(_N, "export_step", 60.0, "Time step of the CCSDS OEM written beside each run log (the OPM and the "
            "plan file are written with it); 0: no CCSDS products", "s", lo=0.0, hi=3600.0, param="export_step"),
    Setting(_N, "max_catalogue", 100000, "Most TLEs the catalogue holds: TLEs of new ids past it are refused (the "
            "public catalogue has about 50,000 tracked objects)", kind="int", lo=1, hi=10_000_000, param="max_catalogue"),
    Setting(_N, "tle_queue_depth", 1000, "Depth of the targets/tle subscription's queue (KEEP_LAST): past it DDS drops the "
            "oldest not yet taken; the reader holds at most tle_reader_samples of them at a time; read when the "
            "subscription is made (start, configure)", kind="int", lo=10,
            hi=100_000, param="tle_queue_depth"),
    Setting(_N, "tle_reader_samples", 16, "Most targets/tle (and sun_vector) messages the middleware holds before the "
            "node takes them (Fast DDS max_samples of the reader, in the node's profile): a reliable sender keeps the "
            "rest and sends them again once these are taken, so DDS holds at most this many times the largest "
            "message; read at process start from the command line and params files (a user's own "
            "FASTRTPS_DEFAULT_PROFILES_FILE replaces the node's profile)", kind="int", lo=1, hi=100_000,
            param="tle_reader_samples"),
    Setting(_N, "tle_max_message_bytes", 64 * 1024 * 1024, "Largest serialized targets/tle message the node reads "
            "(bytes; a message of 100,000 TLEs takes about 20 MB); larger ones, and ones larger than their entries "
            "could validly be, are dropped unread and counted on /diagnostics", kind="int", lo=1024, hi=2**31 - 1,
            param="tle_max_message_bytes"),
    Setting(_N, "tle_queue_bytes", 128 * 1024 * 1024, "Most bytes of targets/tle messages waiting to be merged "
            "(the node takes each from DDS at once and merges them in order); a message past it is dropped and "
            "counted; read when the subscription is made", kind="int", lo=1024, hi=2**31 - 1, param="tle_queue_bytes"),
    Setting(_N, "max_request_bytes", 32 * 1024 * 1024, "Largest plan request or goal the node takes (bytes of "
            "text: target ids, extra_targets, servicers, settings); a larger one is refused INVALID_REQUEST before it "
            "is logged or read further (an inline catalogue of 100,000 TLEs takes about 20 MB)", kind="int",
            lo=1024, hi=2**31 - 1, param="max_request_bytes"),
    Setting(_N, "tle_age_warn", 259200.0, "Diagnostics: the catalogue status is WARN when its oldest TLE is older "
            "than this (wall clock; 3 days)", "s", lo=0.0, hi=1e9, param="tle_age_warn"),
    Setting(_N, "tle_age_error", 1209600.0, "Diagnostics: the catalogue status is ERROR when its oldest TLE is older "
            "than this (14 days)", "s", lo=0.0, hi=1e9, param="tle_age_error"),
    Setting(_N, "service_deadline", 600.0, "Wall-time deadline of a plan_inspection service call: the best plan "
            "so far is returned then (the action has cancel instead)", "s", lo=1.0, hi=1e6, param="service_deadline"),
    Setting(_N, "max_plan_time", 3600.0, "Requests whose estimated run time exceeds this are refused with "
            "INVALID_REQUEST and the estimate", "s", lo=1.0, hi=1e7, param="max_plan_time"),
    Setting(_N, "max_targets", 50, "Most targets in one request (an empty target_ids means the whole catalogue, "
            "which must not be larger)", kind="int", lo=1, hi=MAX_TARGETS, param="max_targets"),
    Setting(_N, "portable_kernels", True, "Compile the optimiser's kernels for a generic x86-64/aarch64 CPU "
            "(NUMBA_CPU_NAME=generic, about 5 % slower) so that a seed gives the same plan on every machine; "
            "recorded in the run log", kind="bool", param="portable_kernels"),
)

#: every parameter's row, by parameter name (scenario rows first, in the table's order)
ROWS: dict[str, Setting] = {s.param: s for s in SETTINGS if s.param}
ROWS.update({s.param: s for s in NODE_SETTINGS})


def _describe(s: Setting) -> str:
    unit = s.si_unit
    return f"{s.doc} [{unit}]" if unit else s.doc


# name: (default, description, (from, to) or None)
PARAMETERS = {name: (param_default(s), _describe(s), param_range(s)) for name, s in ROWS.items()}


def check_parameter(name: str, value) -> str | None:
    """Why `value` cannot be parameter `name` (its row's bounds, in SI), or None if it can."""
    s = ROWS.get(name)
    if s is None:
        return None
    if s.kind == "text" and not str(value).strip():
        return f"{name} must not be empty"
    rng = param_range(s)
    if rng is not None and isinstance(value, (int, float)) and not isinstance(value, bool):
        lo, hi = rng
        lo_open = s.lo_open and not (s.param_null is not None and value == s.param_null)
        if value < lo or (lo_open and value == lo) or (hi is not None and value > hi):
            return (f"{name} must be within {'(' if lo_open else '['}{lo:g}, {hi:g}], got {value:g}")
    if s.kind == "choice" and value not in s.choices and not (s.param_null is not None and value == s.param_null):
        return f"{name} must be one of {', '.join(s.choices)}, got {show(value)}"
    return None


def yaml_text() -> str:
    """config/planner.yaml as generated from PARAMETERS."""
    lines = ["# Default parameters of the msfi_planner node, generated from msfi_ros/params.py",
             "# (scripts/write-params-yaml). Installed to share/msfi_ros/config/planner.yaml.",
             "msfi_planner:", "  ros__parameters:"]
    for name, (default, desc, _) in PARAMETERS.items():
        if isinstance(default, str):
            value = f'"{default}"'
        elif isinstance(default, float) and math.isinf(default):
            value = ".inf"
        else:
            value = repr(default)
        lines.append(f"    {name}: {value}  # {desc}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(yaml_text(), end="")
