"""The campaign GA (issue 22, search/campaign_ga.py): a servicer gene per target, missions of variable
length per servicer (Problem.evaluate's lengths), seeded by the campaign beam."""
import numpy as np
import pytest

from msfi_core import campaign
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import scenario_from_dict
from msfi_core.search import assign, campaign_ga

from test_campaign import _grid_optimum, _raw


@pytest.fixture(scope="module")
def fleet():
    sc = scenario_from_dict(_raw())
    problems = [Problem(sc.for_servicer(k)) for k in range(len(sc.servicers))]
    return sc, problems


def test_a_shorter_mission_is_the_first_legs_of_the_whole_one(fleet):
    _, problems = fleet
    pb = problems[0]
    rng = np.random.default_rng(3)
    perm = np.argsort(rng.random((24, pb.n)), axis=1)
    genes = rng.random((24, pb.n, 5))
    d = pb.evaluate(perm, genes, detail=True).details
    lengths = np.arange(24) % (pb.n + 1)                                      # every length, 0 to n
    junk = np.where(np.arange(pb.n)[None, :] < lengths[:, None], perm, 0)     # past its length, not read
    part = pb.evaluate(junk, genes, lengths=lengths)
    leg_dv = np.where(d.status == 0, np.linalg.norm(d.dv1, axis=2) + np.linalg.norm(d.dv2, axis=2), 0.0)
    first = np.arange(pb.n)[None, :] < lengths[:, None]
    assert np.allclose(part.dv, np.where(first, leg_dv, 0.0).sum(axis=1), rtol=0, atol=1e-12)
    assert np.array_equal(part.penalty, np.where(first, d.pen, 0.0).sum(axis=1))
    ok_first = np.all(np.where(first, d.status == 0, True), axis=1)
    assert np.array_equal(part.feasible, ok_first & (part.penalty == 0.0))
    last = np.array([d.t_flyby[i, lengths[i] - 1] if lengths[i] and ok_first[i] else np.nan for i in range(24)])
    has = np.isfinite(last)
    assert has.any() and np.allclose(part.t_end[has], last[has])
    assert np.all(part.t_end[lengths == 0] == 0.0)
    # an empty mission is feasible and costs nothing
    assert np.all(part.dv[lengths == 0] == 0.0) and np.all(part.feasible[lengths == 0])


def test_split_gives_each_servicer_its_targets_in_the_orders_order():
    owner = np.array([[0, 1, 1, 0, 2], [2, 2, 2, 2, 2]])
    perm = np.array([[4, 3, 2, 1, 0], [0, 1, 2, 3, 4]])
    got = [campaign_ga.split(owner, perm, s) for s in range(3)]
    assert got[0][1].tolist() == [2, 0] and got[0][0][0, :2].tolist() == [3, 0]
    assert got[1][1].tolist() == [2, 0] and got[1][0][0, :2].tolist() == [2, 1]
    assert got[2][1].tolist() == [1, 5] and got[2][0][0, 0] == 4 and got[2][0][1].tolist() == [0, 1, 2, 3, 4]


def test_a_beam_campaign_decodes_to_its_own_dv(fleet):
    _, problems = fleet
    nodes, _, _, allowed = assign.search(problems, 12)
    owner, perm, genes = campaign_ga.seeds_from_beam(problems, nodes, allowed, np.random.default_rng(0))
    cost, dv, feasible, _ = campaign_ga.evaluate(problems, "total_dv", np.full(2, np.inf), owner, perm, genes)
    for i, nd in enumerate(nodes):
        assert [[int(j) for j in perm[i] if owner[i, j] == s] for s in range(2)] == nd.sequences()
        assert np.allclose(dv[i], nd.dv, rtol=1e-9, atol=1e-9), (dv[i], nd.dv)
    assert feasible[0] and cost[0] == pytest.approx(nodes[0].dv.sum())


def test_the_ga_from_random_servicer_genes_is_as_good_as_every_assignment_and_order_on_the_grid(fleet):
    sc, problems = fleet
    optimum = _grid_optimum(sc)
    res = campaign_ga.run(problems, sc.optimizer, 7)           # no seeds: random owners, orders and genes
    assert res.feasible and res.generations == campaign_ga.UNTIMED_GENERATIONS
    # within 0.5 % of it: the same code and seed gave 492.53 against the optimum's 492.44 m/s (0.02 %)
    # on a clean clone's freshly compiled kernels and the optimum itself in this checkout (a GA's path
    # follows any difference in the last bits; not traced further)
    assert res.dv.sum() * 1000.0 <= optimum * 1.005, (res.dv.sum() * 1000.0, optimum)
    # its missions flown again, each on a problem of its servicer and only its targets, cost the same
    # and end when the campaign says (campaign._ga_ends: the duration objective's mission end)
    ends = campaign._ga_ends(problems, res)
    for s, seq in enumerate(res.sequences()):
        if not seq:
            assert ends[s] == 0.0
            continue
        ids = [problems[s].ids[j] for j in seq]
        own = Problem(sc.for_servicer(s, ids))
        ev = own.evaluate(np.arange(len(seq))[None], res.genes[seq][None])
        assert ev.feasible[0] and ev.dv[0] == pytest.approx(res.dv[s], rel=1e-9)
        assert ends[s] == pytest.approx(ev.t_end[0], rel=1e-12) and ends[s] > 0.0


def test_seeded_it_never_ends_worse_than_the_beam_and_a_seed_repeats(fleet):
    sc, problems = fleet
    nodes, _, _, allowed = assign.search(problems, 12)
    init = campaign_ga.seeds_from_beam(problems, nodes, allowed, np.random.default_rng(0))
    a = campaign_ga.run(problems, sc.optimizer, 3, initial=init, allowed=allowed)
    b = campaign_ga.run(problems, sc.optimizer, 3, initial=init, allowed=allowed)
    assert a.cost <= a.seed_cost == pytest.approx(nodes[0].dv.sum())
    assert a.cost == b.cost and np.array_equal(a.owner, b.owner) and np.array_equal(a.perm, b.perm)
    # a servicer ruled out for a target is never given it
    only = allowed.copy()
    only[1, :] = False
    only[1, 3] = True
    c = campaign_ga.run(problems, sc.optimizer, 3, allowed=only)
    assert set(np.nonzero(c.owner == 1)[0].tolist()) <= {3}


def test_a_budget_over_which_the_beam_went_is_held_by_the_ga(fleet):
    sc, problems = fleet
    res = campaign_ga.run(problems, sc.optimizer, 5)
    tight = [None, 0.5 * float(res.dv[1])] if res.dv[1] > 0 else [0.5 * float(res.dv[0]), None]
    held = campaign_ga.run(problems, sc.optimizer, 5, budgets_km_s=tight)
    s = 1 if tight[1] is not None else 0
    assert held.feasible and held.dv[s] <= tight[s] + 1e-12


def test_the_campaign_records_the_ga_and_without_it_keeps_the_beams_assignment():
    on = campaign.assignment(scenario_from_dict(_raw(campaign={"assign_ga": True})), seed=2)
    off = campaign.assignment(scenario_from_dict(_raw()))                    # the default: the beam's alone
    assert off["ga"] is None
    beam, _, _, _ = assign.search([Problem(scenario_from_dict(_raw()).for_servicer(k)) for k in range(2)], 12)
    ids = Problem(scenario_from_dict(_raw()).for_servicer(0)).ids
    assert off["sequences"] == [[ids[j] for j in seq] for seq in beam[0].sequences()]
    assert on["ga"]["seed"] == 2 and on["ga"]["generations"] > 0 and on["ga"]["cost"] <= on["ga"]["beam_cost"]
    assert sum(on["estimate_dv_m_s"]) <= sum(off["estimate_dv_m_s"]) + 1e-9
    assert sorted(t for seq in on["sequences"] for t in seq) == sorted(ids)
