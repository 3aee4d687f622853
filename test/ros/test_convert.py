"""A plan request becomes a scenario through the settings table: unset fields take the node's
parameters (converted to the file's units), set ones are checked against the parameter's row."""
import math

import pytest
from ros_client import example_request, example_tles, extra_servicer

from msfi_core.model.scenario import scenario_from_dict
from msfi_core.model.settings import SETTINGS
from msfi_msgs.msg import TargetTle
from msfi_ros import convert
from msfi_ros.params import PARAMETERS, ROWS, check_parameter


def _catalogue():
    return {i: TargetTle(id=i, name=n, line1=a, line2=b) for i, n, a, b in example_tles()}


def _params(**over):
    p = {name: default for name, (default, _, _) in PARAMETERS.items()}
    p.update(over)
    return p


def test_unset_request_fields_take_the_parameters_in_file_units():
    req = example_request(population=0, generations=0, seed=-1, method="")
    d = convert.scenario_dict(req, _catalogue(), _params(asl_min=math.radians(40.0), leg_time_max=36000.0,
                                                           relative_speed_max=math.inf, seed=5))
    assert d["constraints"]["asl_min_deg"] == pytest.approx(40.0)
    assert d["constraints"]["leg_time_max_h"] == 10.0
    assert d["constraints"]["rel_vel_max_km_s"] is None                 # .inf: unbounded
    assert d["optimizer"]["seed"] == 5 and d["optimizer"]["time_limit_s"] is None
    assert d["optimizer"]["algorithm"] == "memetic" and d["optimizer"]["method"] == "repair"   # the node default
    assert d["repair"]["angle_search"] is True                           # the node's default
    sc = scenario_from_dict({k: v for k, v in d.items() if k != "runs"})
    for row in SETTINGS:                                                 # every parameter row arrived
        if row.param and row.section != "servicer":
            section = sc
            for part in row.section.split("."):
                section = getattr(section, part)
            assert hasattr(section, row.key), row.path


def test_set_request_fields_override_and_are_checked():
    req = example_request(population=80, generations=3, seed=0)
    req.settings.relative_speed_max = math.inf
    req.settings.algorithm = "hega"
    d = convert.scenario_dict(req, _catalogue(), _params())
    assert d["optimizer"]["population"] == 80 and d["optimizer"]["seed"] == 0     # 0 is a seed
    assert d["constraints"]["rel_vel_max_km_s"] is None
    for field, value, needle in (("population", 3, "population"), ("algorithm", "annealing", "algorithm"),
                                 ("time_limit", math.inf, "time_limit"), ("asl_min", -math.inf, "asl_min"),
                                 ("delta_v_max", 1e9, "delta_v_max")):
        bad = example_request()
        setattr(bad.settings, field, value)
        with pytest.raises(convert.RequestError, match=needle):
            convert.scenario_dict(bad, _catalogue(), _params())


def test_parameter_checks_use_the_rows_bounds():
    assert check_parameter("population", 600) is None
    assert "population" in check_parameter("population", 3)
    assert check_parameter("leg_time_min", 0.0) is not None              # lo is open
    assert check_parameter("time_limit", 0.0) is None                    # 0: none
    assert check_parameter("record_directory", "  ") is not None
    assert check_parameter("algorithm", "hega") is None and check_parameter("algorithm", "x") is not None
    assert set(ROWS) == set(PARAMETERS)


def test_the_dynamics_field_selects_the_model_and_unset_means_by_the_targets():
    d = convert.scenario_dict(example_request(), _catalogue(), _params())
    assert d["dynamics"]["model"] is None                                # "": by the targets
    sc = scenario_from_dict({k: v for k, v in d.items() if k != "runs"})
    assert sc.dynamics_model == "full"                                   # a TLE catalogue: full
    req = example_request()
    req.settings.dynamics = "two_body"
    d = convert.scenario_dict(req, _catalogue(), _params())
    assert scenario_from_dict({k: v for k, v in d.items() if k != "runs"}).dynamics_model == "two_body"
    bad = example_request()
    bad.settings.dynamics = "n_body"
    with pytest.raises(convert.RequestError, match="dynamics"):
        convert.scenario_dict(bad, _catalogue(), _params())
    assert check_parameter("dynamics", "") is None and check_parameter("dynamics", "j2") is None
    assert check_parameter("dynamics", "J2") is not None


def test_the_catalogue_takes_only_tles_with_an_epoch_a_real_one_can_have():
    """Before the first satellite (1957-10-04) or more than a month ahead of the clock: refused;
    a years-old TLE is a real one (the diagnostics report its age)."""
    from msfi_core.astro.tle import elements_to_tle

    el = dict(a_km=6900.0, e=0.001, i_deg=51.6, raan_deg=10.0, argp_deg=20.0, nu_deg=30.0)
    now_jd = 2461391.5                                               # 2026-12-17
    for epoch, why in (("1957-06-01T00:00:00Z", "before 1957-10-04"), ("2027-02-01T00:00:00Z", "days in the future"),
                       ("2056-12-31T00:00:00Z", "days in the future")):
        l1, l2 = elements_to_tle(1, "x", el, epoch)
        with pytest.raises(ValueError, match=why):
            convert.check_tle(TargetTle(id="x", name="x", line1=l1, line2=l2), now_jd=now_jd)
    for epoch in ("1958-03-17T00:00:00Z", "2021-07-31T00:00:00Z", "2027-01-10T00:00:00Z"):
        l1, l2 = elements_to_tle(1, "x", el, epoch)
        assert convert.check_tle(TargetTle(id="x", name="x", line1=l1, line2=l2), now_jd=now_jd)
    with pytest.raises(ValueError, match="longer than"):
        convert.check_tle(TargetTle(id="x" * 300, name="x", line1=l1, line2=l2), now_jd=now_jd)


def test_extra_servicers_make_a_campaign_scenario_with_the_node_defaults():
    """Issue 22: a request with extra servicers is a campaign: every servicer an entry of
    `servicers`, unset mass and Isp the node's parameters, ids by position, budgets as scenario keys."""
    req = example_request(ids=("1", "2", "3", "4"))
    req.servicer.delta_v_budget = 900.0
    req.extra_servicers = [extra_servicer(req, id="north")]
    req.settings.campaign_objective = "duration"
    d = convert.scenario_dict(req, _catalogue(), _params(mass=2500.0))
    assert "servicer" not in d and [s["id"] for s in d["servicers"]] == ["servicer-1", "north"]
    assert d["servicers"][0]["mass_kg"] == 2500.0 and d["servicers"][1]["mass_kg"] == 1500.0
    assert d["servicers"][0]["dv_budget_m_s"] == 900.0 and "dv_budget_m_s" not in d["servicers"][1]
    assert d["campaign"]["objective"] == "duration"
    sc = scenario_from_dict({k: v for k, v in d.items() if k != "runs"})
    assert [sv.id for sv in sc.servicers] == ["servicer-1", "north"]
    assert sc.servicers[1].isp_s == 300.0 and sc.servicers[0].dv_budget_m_s == 900.0
    assert sc.campaign.objective == "duration"
    # one servicer: the scenario as before (key servicer), its budget kept
    one = convert.scenario_dict(example_request(), _catalogue(), _params())
    assert "servicers" not in one and one["servicer"]["mass_kg"] == 2000.0 and "id" not in one["servicer"]


@pytest.mark.parametrize("over, needle", [
    ({"epoch": None}, r"extra_servicers\[0\]\.epoch"),
    ({"velocity": None}, r"extra_servicers\[0\] state has a NaN"),
    ({"delta_v_budget": -1.0}, r"extra_servicers\[0\]: mass, specific impulse and delta_v_budget"),
    ({"id": "servicer-1"}, "servicer ids repeat"),
    ({"id": "x" * 65}, r"extra_servicers\[0\]\.id"),
    ({"mass": 1e12}, r"extra_servicers\[0\]\.mass"),
])
def test_bad_extra_servicers_are_refused_by_name(over, needle):
    from builtin_interfaces.msg import Time
    req = example_request()
    if "epoch" in over:
        over = {"epoch": Time(sec=req.servicer.epoch.sec + 60)}
    if "velocity" in over:
        x = extra_servicer(req)
        x.velocity.y = math.nan
        req.extra_servicers = [x]
    else:
        req.extra_servicers = [extra_servicer(req, **over)]
    with pytest.raises(convert.RequestError, match=needle) as err:
        convert.scenario_dict(req, _catalogue(), _params())
    assert err.value.code == 1                      # INVALID_REQUEST
    too_many = example_request()
    too_many.extra_servicers = [extra_servicer(too_many, id=f"s{k}") for k in range(20)]
    with pytest.raises(convert.RequestError, match="at most 19"):
        convert.scenario_dict(too_many, _catalogue(), _params())


def test_the_loaders_words_become_the_requests():
    assert convert.request_words("scenario key 'servicers[2].state.r_km': bad") == \
        "request field 'extra_servicers[1].state.r_km': bad"
    assert convert.request_words("scenario key 'servicers[0].isp_s'") == "request field 'servicer.isp_s'"


def test_an_action_goal_becomes_the_same_request_with_every_field():
    """The action path plans what the service path plans: the goal's every field, the appended
    extra_servicers included, reaches the request (msfi_ros/convert.py goal_to_request)."""
    from rclpy.serialization import serialize_message

    from msfi_msgs.action import PlanInspection as PlanAction
    req = example_request(ids=("1", "2"))
    req.extra_servicers = [extra_servicer(req, id="north", delta_v_budget=700.0)]
    req.settings.campaign_objective = "max_dv"
    goal = PlanAction.Goal(**{f: getattr(req, f) for f in PlanAction.Goal.get_fields_and_field_types()})
    back = convert.goal_to_request(goal)
    assert serialize_message(back) == serialize_message(req)          # (== fails on the NaN settings)
    assert [x.id for x in back.extra_servicers] == ["north"] and back.extra_servicers[0].delta_v_budget == 700.0


def test_the_full_models_parameters_come_from_the_request_else_the_node():
    """The servicer's physical parameters and the gravity field: request fields (appended to
    PlannerSettings), else the node's parameters; a bad one is refused naming the field."""
    d = convert.scenario_dict(example_request(), _catalogue(), _params(drag_area=4.5, gravity_degree=12))
    assert (d["servicer"]["drag_area_m2"], d["servicer"]["cd"], d["dynamics"]["gravity_degree"]) == (4.5, 2.2, 12)
    req = example_request()
    req.settings.dynamics = "full"
    req.settings.drag_coefficient, req.settings.srp_area, req.settings.gravity_order = 2.6, 7.0, 8
    sc = scenario_from_dict({k: v for k, v in convert.scenario_dict(req, _catalogue(), _params()).items()
                             if k != "runs"})
    assert (sc.dynamics_model, sc.servicer.cd, sc.servicer.srp_area_m2, sc.dynamics.gravity_order) == \
        ("full", 2.6, 7.0, 8)
    for field, value in (("drag_coefficient", -1.0), ("reflectivity", 5.0), ("gravity_degree", 1)):
        bad = example_request()
        setattr(bad.settings, field, value)
        with pytest.raises(convert.RequestError, match=field):
            convert.scenario_dict(bad, _catalogue(), _params())
