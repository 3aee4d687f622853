"""A refactoring changes no plan: fixed seeds on both methods (and the angle-searching repair) give
exactly the plans recorded before the package was regrouped (test/data/reference_plans.json)."""
import json

import numpy as np
import pytest
from reference_plans import CASES, DATA, run_case

RECORDED = {r["name"]: r for r in json.loads(DATA.read_text())}


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_the_same_seed_gives_the_recorded_plan(case):
    got = run_case(*case)
    want = RECORDED[case[0]]
    assert got["sequence"] == want["sequence"]
    assert got["perm"] == want["perm"]
    assert got["feasible"] == want["feasible"]
    # the plan's dv is the final evaluation's (tolerance-ended Lambert and t1 refinement on candidate
    # points numpy computes with the CPU's own SIMD sin/cos): across CPUs it moves by ~1e-10 (an AMD
    # EPYC gives example1-repair 6922.416369603659 against 6922.416368933299 recorded, genes and cost
    # identical); a change of the model moves it by far more
    assert got["total_dv_m_s"] == pytest.approx(want["total_dv_m_s"], rel=1e-9)
    assert got["cost"] == pytest.approx(want["cost"], rel=1e-12)
    np.testing.assert_allclose(got["genes"], want["genes"], rtol=0, atol=1e-11)


def test_the_recorded_cases_differ_from_each_other():
    """The reference would mean nothing if every case gave one plan."""
    assert len({tuple(r["sequence"]) for r in RECORDED.values()}) == len(RECORDED)
    assert {r["feasible"] for r in RECORDED.values()} == {True, False}
