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
