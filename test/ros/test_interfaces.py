"""Every interface of msfi_msgs: documented fields exist with the documented types, and a message
filled with non-default values survives rclpy serialisation unchanged."""
import math

import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, Vector3
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header

from msfi_msgs.action import PlanInspection as PlanAction
from msfi_msgs.msg import (
    FlybyReport,
    Impulse,
    ImpulseSchedule,
    PlannerSettings,
    ServicerState,
    TargetTle,
    TargetTleArray,
)
from msfi_msgs.srv import PlanInspection

# The contract of spec/ROS.md: field name -> rosidl type string.
REQUEST_FIELDS = {
    "servicer": "msfi_msgs/ServicerState", "target_ids": "sequence<string>",
    "extra_targets": "sequence<msfi_msgs/TargetTle>", "settings": "msfi_msgs/PlannerSettings",
    "extra_servicers": "sequence<msfi_msgs/ServicerState>",                       # appended, issue 22
}
RESPONSE_FIELDS = {
    "error_code": "uint16", "message": "string", "schedule": "msfi_msgs/ImpulseSchedule",
    "trajectory": "nav_msgs/Path", "record_path": "string",
    "schedules": "sequence<msfi_msgs/ImpulseSchedule>", "oem_paths": "sequence<string>",   # appended, issue 22
    "opm_paths": "sequence<string>", "campaign_violations": "sequence<string>",
}
CONTRACT = {
    TargetTle: {"id": "string", "name": "string", "line1": "string", "line2": "string"},
    TargetTleArray: {"header": "std_msgs/Header", "targets": "sequence<msfi_msgs/TargetTle>"},
    ServicerState: {"epoch": "builtin_interfaces/Time", "position": "geometry_msgs/Point",
                    "velocity": "geometry_msgs/Vector3", "mass": "double", "specific_impulse": "double",
                    "id": "string", "delta_v_budget": "double"},
    Impulse: {"stamp": "builtin_interfaces/Time", "target_id": "string", "index": "uint8",
              "delta_v": "geometry_msgs/Vector3"},
    FlybyReport: {"target_id": "string", "stamp": "builtin_interfaces/Time",
                  "position": "geometry_msgs/Point", "servicer_velocity": "geometry_msgs/Vector3",
                  "target_velocity": "geometry_msgs/Vector3", "sun_exclusion_angle": "double",
                  "relative_speed": "double", "min_perigee_altitude": "double", "repaired": "boolean"},
    ImpulseSchedule: {"header": "std_msgs/Header", "sequence": "sequence<string>",
                      "impulses": "sequence<msfi_msgs/Impulse>", "flybys": "sequence<msfi_msgs/FlybyReport>",
                      "total_delta_v": "double", "propellant_mass": "double", "mission_duration": "double",
                      "feasible": "boolean", "violations": "sequence<string>", "verified": "boolean",
                      "servicer_id": "string"},
    PlannerSettings: {"method": "string", "population": "uint32", "generations": "uint32", "seed": "int64",
                      "time_limit": "double", "runs": "uint32", "asl_min": "double",
                      "relative_speed_max": "double", "delta_v_max": "double",
                      "perigee_altitude_min": "double", "algorithm": "string", "dynamics": "string",
                      "standoff": "double", "keep_out": "double", "campaign_objective": "string"},
    PlanInspection.Request: REQUEST_FIELDS,
    PlanInspection.Response: RESPONSE_FIELDS,
    PlanAction.Goal: REQUEST_FIELDS,
    PlanAction.Result: RESPONSE_FIELDS,
    PlanAction.Feedback: {"generation": "uint32", "generations": "uint32", "best_total_delta_v": "double",
                          "feasible_fraction": "double", "evaluations": "uint64", "elapsed": "double"},
}

TLE = ("1 25544U 98067A   21212.50000000  .00001264  00000-0  31595-4 0  9993",
       "2 25544  51.6437 184.2465 0001431 303.8130 176.8567 15.48786391295755")


def t(sec, nsec=0):
    return Time(sec=sec, nanosec=nsec)


def tle():
    return TargetTle(id="25544", name="ISS (ZARYA)", line1=TLE[0], line2=TLE[1])


def schedule():
    return ImpulseSchedule(
        header=Header(stamp=t(1627761600), frame_id="gcrf"),
        sequence=["2", "4", "1"],
        impulses=[Impulse(stamp=t(1627762464, 5), target_id="2", index=1,
                          delta_v=Vector3(x=1.9, y=3.17, z=-3.57)),
                  Impulse(stamp=t(1627770000), target_id="2", index=2,
                          delta_v=Vector3(x=-87.95, y=-117.21, z=38.11))],
        flybys=[FlybyReport(target_id="2", stamp=t(1627770300), position=Point(x=6.9e6, y=-1.0e5, z=2.0e4),
                            servicer_velocity=Vector3(x=1.0, y=7500.0, z=3.0),
                            target_velocity=Vector3(x=-7000.0, y=100.0, z=2000.0),
                            sun_exclusion_angle=0.9165, relative_speed=10450.0,
                            min_perigee_altitude=6.1e5, repaired=True)],
        total_delta_v=2668.6, propellant_mass=1215.89, mission_duration=61.29 * 3600.0,
        feasible=False, violations=["leg 2: asl 49.1 deg < 50 deg"], verified=True, servicer_id="north")


def settings():
    return PlannerSettings(method="nonrepair", population=600, generations=700, seed=-1, time_limit=60.0,
                           runs=20, asl_min=math.radians(50.0), relative_speed_max=math.inf,
                           delta_v_max=1000.0, perigee_altitude_min=2.0e5, campaign_objective="max_dv")


def servicer():
    return ServicerState(epoch=t(1627761600), position=Point(x=7078140.0, y=0.0, z=0.0),
                         velocity=Vector3(x=0.0, y=-1067.1, z=7430.0), mass=2000.0, specific_impulse=290.82,
                         id="west", delta_v_budget=1500.0)


def path():
    return Path(header=Header(stamp=t(5), frame_id="gcrf"),
                poses=[PoseStamped(header=Header(stamp=t(6), frame_id="gcrf"))])


def request_like(cls):
    return cls(servicer=servicer(), target_ids=["1", "2"], extra_targets=[tle()], settings=settings(),
               extra_servicers=[servicer(), servicer()])


def response_like(cls):
    return cls(error_code=cls.NO_FEASIBLE_PLAN, message="no feasible plan", schedule=schedule(),
               trajectory=path(), record_path="/tmp/run.mcap", schedules=[schedule(), schedule()],
               oem_paths=["/tmp/run.oem", ""], opm_paths=["/tmp/run.opm", ""],
               campaign_violations=["assignment: target 3: no servicer was given it"])


SAMPLES = {
    TargetTle: tle,
    TargetTleArray: lambda: TargetTleArray(header=Header(stamp=t(3), frame_id="gcrf"), targets=[tle(), tle()]),
    ServicerState: servicer,
    Impulse: lambda: schedule().impulses[0],
    FlybyReport: lambda: schedule().flybys[0],
    ImpulseSchedule: schedule,
    PlannerSettings: settings,
    PlanInspection.Request: lambda: request_like(PlanInspection.Request),
    PlanInspection.Response: lambda: response_like(PlanInspection.Response),
    PlanAction.Goal: lambda: request_like(PlanAction.Goal),
    PlanAction.Result: lambda: response_like(PlanAction.Result),
    PlanAction.Feedback: lambda: PlanAction.Feedback(generation=7, generations=700, best_total_delta_v=2668.6,
                                                     feasible_fraction=0.25, evaluations=4200, elapsed=1.5),
}


@pytest.mark.parametrize("cls", list(CONTRACT), ids=lambda c: c.__qualname__)
def test_fields_match_contract(cls):
    fields = cls.get_fields_and_field_types()
    for name, typ in CONTRACT[cls].items():
        assert name in fields, f"{cls.__name__} lacks {name}"
        assert fields[name] == typ, f"{cls.__name__}.{name}: {fields[name]} != {typ}"


@pytest.mark.parametrize("cls", list(SAMPLES), ids=lambda c: c.__qualname__)
def test_round_trip(cls):
    msg = SAMPLES[cls]()
    assert msg != cls(), "the sample must differ from the default message"
    data = serialize_message(msg)
    back = deserialize_message(data, cls)
    assert back == msg      # (bytes may differ: CDR alignment padding is not defined)


def test_error_codes():
    for cls in (PlanInspection.Response, PlanAction.Result):
        assert (cls.SUCCESS, cls.INVALID_REQUEST, cls.UNKNOWN_TARGET, cls.BUSY,
                cls.NO_FEASIBLE_PLAN, cls.CANCELED, cls.INTERNAL_ERROR) == (0, 1, 2, 3, 4, 5, 6)


def test_infinite_relative_speed_survives():
    back = deserialize_message(serialize_message(settings()), PlannerSettings)
    assert math.isinf(back.relative_speed_max) and back.relative_speed_max > 0
