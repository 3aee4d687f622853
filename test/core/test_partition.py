"""The campaign's exact assignment step (issue 22, search/partition.py): the milp's choice against
every combination of columns, and on the campaign beam's chains of a tiny campaign against the
grid's optimum (every assignment and order flown)."""
import itertools

import numpy as np
import pytest

from msfi_core import campaign
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import scenario_from_dict
from msfi_core.search import assign, partition

from test_campaign import _grid_optimum, _raw


def _brute(columns, n, S, objective, budgets=None):
    """Every choice of at most one column per servicer that covers each target once: the best value."""
    budgets = budgets or [None] * S
    per = [[((), 0.0, 0.0)] for _ in range(S)]
    for (s, _), (dv, t, order) in columns.best.items():
        if budgets[s] is None or dv <= budgets[s]:
            per[s].append((order, dv, t))
    best = np.inf
    for combo in itertools.product(*per):
        flown = [j for c in combo for j in c[0]]
        if sorted(flown) != list(range(n)):
            continue
        dv = np.array([c[1] for c in combo])
        t = np.array([c[2] for c in combo])
        best = min(best, assign.rank_of(objective, dv[None], t[None], np.array([False]))[0])
    return best


@pytest.mark.parametrize("objective", assign.OBJECTIVES)
@pytest.mark.parametrize("seed", range(6))
def test_the_choice_is_the_best_of_every_combination_of_columns(objective, seed):
    rng = np.random.default_rng(seed)
    n, S = 6, 3
    cols = partition.Columns()
    for _ in range(40):
        s = int(rng.integers(S))
        order = rng.permutation(n)[:int(rng.integers(1, 4))]
        cols.add(s, order, float(rng.uniform(0.05, 1.0)), float(rng.uniform(3600, 90000)))
    budgets = [None, 0.6, None] if seed % 2 else None
    want = _brute(cols, n, S, objective, budgets)
    got = partition.select(cols, n, S, objective, budgets)
    if not np.isfinite(want):
        assert got is None
        return
    chains, dvs, value, ends = got
    assert sorted(j for ch in chains for j in ch) == list(range(n))
    assert value == pytest.approx(want, rel=1e-9, abs=1e-9)
    for s, ch in enumerate(chains):            # each chosen chain is a column of its servicer, as added
        if ch:
            dv, t_last, order = cols.best[(s, frozenset(ch))]
            assert list(order) == ch and dvs[s] == dv and ends[s] == t_last
        else:
            assert ends[s] == 0.0
            assert budgets is None or budgets[s] is None or dv <= budgets[s]


def test_a_column_keeps_the_cheapest_chain_of_a_set():
    cols = partition.Columns()
    cols.add(0, [2, 1], 0.5, 10.0)
    cols.add(0, [1, 2], 0.3, 20.0)
    cols.add(0, [1, 2], 0.4, 5.0)
    assert len(cols) == 1 and cols.best[(0, frozenset({1, 2}))] == (0.3, 20.0, (1, 2))


def test_on_a_tiny_campaign_the_exact_step_lies_between_the_grid_optimum_and_the_beam():
    sc = scenario_from_dict(_raw())
    problems = [Problem(sc.for_servicer(k)) for k in range(2)]
    optimum = _grid_optimum(sc) / 1000.0
    for width in (2, 12, 2000):
        cols = partition.Columns()
        nodes, _, _, _ = assign.search(problems, width, columns=cols)
        chains, dvs, value, _ = partition.select(cols, problems[0].n, 2)
        assert optimum - 1e-9 <= value <= nodes[0].dv.sum() + 1e-12, (width, optimum, value, nodes[0].dv.sum())
        assert value == pytest.approx(dvs.sum())
    assert value == pytest.approx(optimum, abs=1e-9)        # wide enough: the optimum's chains are columns
    narrow = campaign.assignment(scenario_from_dict(_raw(campaign={"assign_width": 2, "assign_exact": True})))
    assert narrow["exact"]["columns"] > 0 and narrow["exact"]["cost"] <= narrow["exact"]["beam_cost"] + 1e-12
    if narrow["exact"]["used"]:
        assert sum(narrow["estimate_dv_m_s"]) == pytest.approx(1000.0 * narrow["exact"]["cost"])
    off = campaign.assignment(scenario_from_dict(_raw()))                # the default: the beam's alone
    assert off["exact"] is None
