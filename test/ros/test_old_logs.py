"""Run logs recorded before PlannerSettings gained `algorithm` (appended) still read: their request
decodes with an empty algorithm (the node's parameter), every other field as recorded."""
from conftest import ROOT

from msfi_ros.mcap_log import last, read_log

OLD = ROOT / "test" / "data" / "log-before-algorithm-field.mcap"


def test_a_log_of_the_older_schema_reads_in_full():
    messages = read_log(OLD)
    request = last(messages, "plan_inspection/request")
    assert request is not None and request.settings.algorithm == ""
    assert request.settings.population == 120 and request.settings.seed == 1
    assert list(request.target_ids) and last(messages, "plan_inspection/response").error_code == 2
