"""Run logs recorded before PlannerSettings gained `algorithm`, or `dynamics` (appended) still read:
their request decodes with the missing strings empty (the node's parameters), every other field as
recorded."""
from conftest import ROOT

from msfi_ros.mcap_log import last, read_log

OLD = ROOT / "test" / "data" / "log-before-algorithm-field.mcap"


def test_a_log_of_the_older_schema_reads_in_full():
    messages = read_log(OLD)
    request = last(messages, "plan_inspection/request")
    assert request is not None and request.settings.algorithm == ""
    assert request.settings.population == 120 and request.settings.seed == 1
    assert list(request.target_ids) and last(messages, "plan_inspection/response").error_code == 2


BEFORE_DYNAMICS = ROOT / "test" / "data" / "log-before-dynamics-field.mcap"


def test_a_log_recorded_with_algorithm_but_before_dynamics_reads_in_full():
    """One appended string missing of two: completed with one empty string, the other kept."""
    messages = read_log(BEFORE_DYNAMICS)
    request = last(messages, "plan_inspection/request")
    assert request is not None
    assert request.settings.algorithm == "beam" and request.settings.dynamics == ""
    assert request.settings.seed == 2
    response = last(messages, "plan_inspection/response")
    assert response is not None and response.error_code == 0


BEFORE_MODEL_FIELDS = ROOT / "test" / "data" / "log-before-schedule-model-fields.mcap"


def test_a_log_recorded_before_the_schedule_grew_reads_with_its_own_schema():
    """ImpulseSchedule and FlybyReport sit inside the response, not at its end: their appended
    fields (dynamics, plan_json, closest_approach, ...) are read by decoding the log with the
    schema it carries and copying by name; every recorded field is as an independent decoder
    (mcap_ros2's, from the same schema text) reads it, the new ones empty."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(BEFORE_MODEL_FIELDS, "rb") as f:
        raw = [DecoderFactory().decoder_for("cdr", s)(m.data) for s, c, m in make_reader(f).iter_messages()
               if c.topic.endswith("plan_inspection/response")][-1]
    assert "plan_json" not in raw.schedule.__slots__                 # the log predates the fields
    response = last(read_log(BEFORE_MODEL_FIELDS), "plan_inspection/response")
    s = response.schedule
    assert response.error_code == raw.error_code == 0 and response.record_path == raw.record_path
    assert list(s.sequence) == list(raw.schedule.sequence) and len(s.sequence) == 3
    assert s.total_delta_v == raw.schedule.total_delta_v > 0 and s.verified and s.feasible
    assert [i.delta_v.x for i in s.impulses] == [i.delta_v.x for i in raw.schedule.impulses]
    assert [f.position.z for f in s.flybys] == [f.position.z for f in raw.schedule.flybys]
    assert len(response.trajectory.poses) == len(raw.trajectory.poses) > 10
    assert s.dynamics == "" and s.plan_json == "" and s.two_body_delta_v == 0.0
    assert all(f.closest_approach == 0.0 for f in s.flybys) and response.oem_path == ""
