"""Every optimiser of search/base.py's ALGORITHMS through the same checks (issue 19): seeded and
repeatable, honours a time limit and a cancel, its plan verifies, it has a cost estimate for the
node's max_plan_time, and every optimizer setting row has a reader."""
import math
import warnings

import numpy as np
import pytest

from msfi_core.model.problem import Problem
from msfi_core.model.scenario import builtin_scenario
from msfi_core.model.settings import SETTINGS
from msfi_core.search import base
from msfi_core.pipeline import optimize

warnings.filterwarnings("ignore", message=".*dubious year.*")
NAMES = sorted(base.ALGORITHMS)


def _scenario(name, ids=("1", "2", "3"), **optimizer):
    opt = dict(algorithm=name, population=30, generations=3, beam_width=4, seed=5)
    opt.update(optimizer)
    return builtin_scenario("paper_example2").with_overrides(target_ids=list(ids), optimizer=opt)


@pytest.fixture(scope="module")
def small():
    return Problem(_scenario("hega"))


@pytest.mark.parametrize("name", NAMES)
def test_seeded_and_repeatable(name, small):
    sc = _scenario(name)
    run = base.optimizer(name)
    a = run(small, sc.optimizer, 5)
    b = run(small, sc.optimizer, 5)
    assert np.array_equal(a.perm, b.perm) and np.array_equal(a.genes, b.genes) and a.cost == b.cost
    assert sorted(a.perm.tolist()) == [0, 1, 2] and a.genes.shape == (3, 5)
    assert a.evaluations > 0 and a.stopped == "generations" and math.isfinite(a.cost)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.xdist_group("timed")
def test_honours_the_time_limit(name, small):
    """A run that would take hours (100,000 generations) stops at its limit, plus about a step (the
    4 s of slack is for a loaded machine, not a speed claim). The beam search has no generations: it
    narrows its beam to what ends by the limit and completes its missions (test_search.py measures
    that on a work clock), so on three targets it ends on its own."""
    sc = _scenario(name, generations=100_000, beam_width=2000)
    res = base.optimizer(name)(small, sc.optimizer, 1, time_limit_s=2.0)
    assert res.stopped == ("generations" if name == "beam" else "time_limit")
    assert res.wall_s < 2.0 + 4.0


@pytest.mark.parametrize("name", NAMES)
def test_a_cancel_stops_within_a_step(name, small):
    sc = _scenario(name, generations=100_000)
    calls = []

    def callback(p):
        calls.append(p)
        return len(calls) < 2

    res = base.optimizer(name)(small, sc.optimizer, 2, callback=callback)
    assert res.stopped == "cancelled" and len(calls) == 2
    assert sorted(res.perm.tolist()) == [0, 1, 2]


@pytest.mark.parametrize("name", NAMES)
def test_its_plan_verifies(name):
    plan, best, _ = optimize(_scenario(name, generations=6, population=40, beam_width=6))
    assert plan["stats"]["algorithm"] == name
    assert plan["feasible"] and plan["verification"]["ok"], plan.get("violations")


@pytest.mark.parametrize("name", NAMES)
def test_cost_estimate(name):
    sc = _scenario(name, ids=[t.id for t in builtin_scenario("paper_example2").targets], generations=200)
    free = base.estimate_seconds(sc.optimizer, 9)
    assert 0.0 < free < math.inf
    assert base.estimate_seconds(sc.optimizer, 9, runs=3) == pytest.approx(3 * free)
    capped = sc.with_overrides(optimizer={"time_limit_s": 1e-3}).optimizer
    assert base.estimate_seconds(capped, 9) < free
    bigger = sc.with_overrides(optimizer={"population": 600, "beam_width": 60, "generations": 2000}).optimizer
    assert base.estimate_seconds(bigger, 9) > free


def test_every_optimizer_row_has_a_reader():
    rows = {s.path for s in SETTINGS if s.section == "optimizer"}
    owned = set(base.SHARED_ROWS)
    for name in NAMES:
        mine = set(base.module(name).SETTINGS_ROWS)
        assert mine <= rows, f"{name} names rows that do not exist: {mine - rows}"
        owned |= mine
    assert rows == owned, f"rows no optimiser reads: {rows - owned}"


def test_unknown_algorithm_is_named():
    with pytest.raises(ValueError, match="choose one of"):
        base.module("simplex")


def test_memetic_offers_every_distinct_polished_seed_as_an_alternative_best_first():
    """The pipeline corrects the alternatives in turn and keeps the cheapest that holds every check
    (the missed-burn drift is seen only after the correction): every polished seed is offered, each
    once, in its order, never the result itself."""
    import numpy as np

    from msfi_core.search.memetic import _alternatives

    def chrom(k):
        return np.array([k, 0, 1]), np.full((3, 5), float(k))

    seeds = [chrom(1), chrom(2), chrom(1), chrom(3), chrom(4)]
    result = chrom(3)
    out = _alternatives(seeds, *result)
    assert [int(p[0]) for p, _ in out] == [1, 2, 4]
    assert _alternatives([], *result) == []
