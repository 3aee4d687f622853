"""The decomposition search (search/beam.py), the polish (search/polish.py), the memetic HEGA
(search/memetic.py) and what they stand on: the decoding over feasible candidates, the flyby
samples, the encoding of flybys as chromosomes."""
import math

import numpy as np
import pytest

from msfi_core.astro.sun import sun_direction
from msfi_core.model import layout, repair
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import builtin_scenario
from msfi_core.search import base, beam, flybys, memetic, polish
from msfi_core.pipeline import optimize
from msfi_core.search.runs import Runs


def _scenario(ids, **optimizer):
    return builtin_scenario("paper_example2").with_overrides(
        target_ids=ids, repair={"angle_search": True}, optimizer=optimizer or None)


@pytest.fixture(scope="module")
def three():
    return Problem(_scenario(["1", "2", "3"]))


def test_n_decodes_over_the_candidates_with_a_feasible_angle():
    pb = Problem(_scenario(["1", "2", "3"]).with_overrides(constraints={"asl_min_deg": 110.0}))
    rng = np.random.default_rng(5)
    mixed = [pb.ic_feasible[j, :pb.cand_count[j]].any() and not pb.ic_feasible[j, :pb.cand_count[j]].all()
             for j in range(pb.n)]
    assert any(mixed)                            # at ASL >= 110 deg half the candidates have none
    for j in range(pb.n):
        t = rng.uniform(0, 60 * 3600, 40)
        n_gene = rng.random(40)
        ok, idx = pb._decode(j, t, n_gene)
        for k in range(40):
            ch = pb.choices(j, t[k])
            assert ok[k] == (ch.size > 0)
            if ch.size:
                assert idx[k] == ch[min(int(n_gene[k] * ch.size), ch.size - 1)]
                window = (pb.cand_t[j, ch] >= t[k] + pb.t_min) & (pb.cand_t[j, ch] <= t[k] + pb.t_max)
                assert window.all()
                if pb.ic_feasible[j, ch].any():
                    assert pb.ic_feasible[j, ch].all()          # only feasible ones when there are some
    plain = Problem(builtin_scenario("paper_example2").with_overrides(target_ids=["1", "2", "3"]))
    assert not plain.filtered                                    # the paper's repair decodes as before
    ch = plain.choices(0, 0.0)
    assert np.array_equal(ch, np.arange(ch[0], ch[-1] + 1))


def test_every_flyby_sample_holds_the_inspection_constraints(three):
    pb = three
    prm = flybys.search_params(pb)
    s = flybys.flyby_samples(pb, prm)
    c = pb.scenario.constraints
    checked = 0
    for j in range(pb.n):
        for cand in range(0, pb.cand_count[j], 7):
            for q in range(s.count[j, cand]):
                r, vt = pb.cand_r[j, cand], pb.cand_v[j, cand]
                x = r / np.linalg.norm(r)
                y = np.cross(pb.normal, x)
                y /= np.linalg.norm(y)
                g, v = s.gamma[j, cand, q], s.speed[j, cand, q]
                vel = v * (math.cos(g) * x + math.sin(g) * y)
                d = vel - vt
                rel = np.linalg.norm(d)
                sun = sun_direction(*pb.clock.tt(pb.cand_t[j, cand]))
                asl = math.degrees(math.acos(np.clip(sun @ d / rel, -1, 1)))
                assert rel <= c.rel_vel_max_km_s - 0.9 * repair.SAMPLE_MARGIN
                assert asl >= c.asl_min_deg
                assert math.radians(c.asl_min_deg) <= math.radians(180) and 75.0 - 1e-9 <= math.degrees(g) <= 105.0 + 1e-9
                checked += 1
            assert (s.count[j, cand] > 0) == bool(pb.ic_feasible[j, cand])
    assert checked > 100


def test_a_mission_of_flybys_is_flown_again_by_its_chromosome(three):
    pb = three
    nodes, _, _ = beam.search(pb, 10)
    nd = nodes[0]
    perm, genes = beam.chromosome(pb, nd)
    ev = pb.evaluate(perm[None], genes[None], detail=True)
    assert ev.feasible[0] and not ev.details.repaired[0].any()          # the non-repaired scheme holds
    dv, pen, _ = flybys.fly_chains(pb, flybys.search_params(pb), np.array([nd.seq]),
                                   np.array([nd.cand]), np.array([nd.gamma]), np.array([nd.speed]))
    assert pen[0] == 0.0 and ev.dv[0] == pytest.approx(dv[0], abs=2e-5)  # km/s


def test_beam_reaches_the_exhaustive_optimum_of_two_targets():
    """Two targets: every order, candidate and flyby sample of both legs (the beam's own grid)
    flown; the beam search with polish ends at or below the best of them, and the plan verifies."""
    sc = _scenario(["1", "2"], algorithm="beam", beam_width=60)
    pb = Problem(sc)
    prm = flybys.search_params(pb, beam.BEAM_T1_SAMPLES)
    s = flybys.flyby_samples(pb, prm)
    best = np.inf
    for a, b in ((0, 1), (1, 0)):
        first = [(c, q) for c in pb.choices(a, 0.0) for q in range(s.count[a, c])]
        c1 = np.array([f[0] for f in first])
        q1 = np.array([f[1] for f in first])
        leg1 = flybys.fly_legs(pb, prm, (np.repeat(pb.r0[None], c1.size, 0), np.repeat(pb.v0[None], c1.size, 0),
                               np.zeros(c1.size)), np.full(c1.size, a), c1, s.gamma[a, c1, q1], s.speed[a, c1, q1])
        for i in np.nonzero(leg1.pen == 0)[0]:
            t = pb.cand_t[a, c1[i]]
            second = [(c, q) for c in pb.choices(b, t) for q in range(s.count[b, c])]
            c2 = np.array([f[0] for f in second])
            q2 = np.array([f[1] for f in second])
            m = c2.size
            leg2 = flybys.fly_legs(pb, prm, (np.repeat(pb.cand_r[a, c1[i]][None], m, 0),
                                   np.repeat(leg1.vfly[i][None], m, 0), np.full(m, t)), np.full(m, b), c2,
                                   s.gamma[b, c2, q2], s.speed[b, c2, q2])
            ok = leg2.pen == 0
            if ok.any():
                best = min(best, leg1.dv[i] + leg2.dv[ok].min())
    assert np.isfinite(best)
    plan, res, _ = optimize(sc)
    assert plan["feasible"] and plan["verification"]["ok"], plan["verification"]["failures"]
    assert plan["total_dv_m_s"] <= best * 1000.0 + 1e-3


def test_beam_is_deterministic_polished_and_verified(three):
    sc = _scenario(["1", "2", "3"], algorithm="beam", seed=1)
    plan1, r1, _ = optimize(sc)
    plan2, r2, _ = optimize(sc.with_overrides(optimizer={"seed": 99}))
    assert plan1["sequence"] == plan2["sequence"] and plan1["total_dv_m_s"] == plan2["total_dv_m_s"]
    assert plan1["feasible"] and plan1["verification"]["ok"]
    nodes, _, _ = beam.search(three, 30)
    assert plan1["total_dv_m_s"] < nodes[0].dv * 1000.0 - 1.0          # the polish gained
    assert plan1["stats"]["algorithm"] == "beam"


def test_polish_never_makes_a_plan_worse(three):
    pb = three
    rng = np.random.default_rng(2)
    for _ in range(3):
        perm = rng.permutation(pb.n)
        genes = rng.random((pb.n, 5))
        before = pb.evaluate(perm[None], genes[None])
        p2, g2, _ = polish.polish(pb, perm, genes)
        after = pb.evaluate(p2[None], g2[None])
        assert (after.feasible[0], -after.cost[0]) >= (before.feasible[0], -before.cost[0])


def test_memetic_is_seeded_repeatable_and_starts_from_the_decomposition():
    sc = _scenario(["1", "2", "3"], algorithm="memetic", population=40, generations=5, seed=4)
    seen = []
    plan1, r1, _ = optimize(sc, runs=Runs(callback=lambda p: seen.append(p) or True))
    plan2, r2, _ = optimize(sc)
    assert plan1["sequence"] == plan2["sequence"] and plan1["total_dv_m_s"] == plan2["total_dv_m_s"]
    assert plan1["feasible"] and plan1["verification"]["ok"]
    assert [p.generation for p in seen if p.generation > 0] == [1, 2, 3, 4, 5]
    assert all(p.generations == 5 for p in seen)
    hega_only = optimize(sc.with_overrides(optimizer={"algorithm": "hega"}))[0]
    assert plan1["total_dv_m_s"] < hega_only["total_dv_m_s"]


@pytest.mark.parametrize("algorithm", ["beam", "memetic"])
def test_cancel_and_interrupt_stop_within_a_step(algorithm):
    sc = _scenario(None, algorithm=algorithm, population=60, generations=50, seed=2)
    steps = []
    plan, res, _ = optimize(sc, runs=Runs(callback=lambda p: steps.append(p) or len(steps) < 2), verify=False)
    assert res.stopped == "cancelled" and len(steps) == 2 and len(plan["sequence"]) == 9
    asked = []
    plan, res, _ = optimize(sc, runs=Runs(interrupt=lambda: asked.append(1) or len(asked) > 1), verify=False)
    assert res.stopped == "cancelled" and len(plan["sequence"]) == 9


@pytest.mark.xdist_group("timed")
def test_time_limit_is_honoured_by_the_phases():
    """With a time limit the beam search turns greedy and the GA stops at its share: the result
    says time_limit, and the GA ran fewer generations than asked."""
    sc = _scenario(None, algorithm="memetic", population=200, generations=100000, seed=3, time_limit_s=8.0)
    plan, res, _ = optimize(sc, verify=False)
    assert res.stopped == "time_limit" and res.generations < 100000


def test_width_fits_the_time_left():
    assert beam.width_for(30, None, 1.0, 5) == 30 and beam.width_for(30, 10.0, None, 5) == 30
    assert beam.width_for(30, 0.0, 1.0, 5) == 1 and beam.width_for(30, -1.0, 1.0, 5) == 1
    assert beam.width_for(30, 150.0, 1.0, 5) == 10          # 15 pairs per partial mission, 1 s each
    assert beam.width_for(30, 1e9, 1.0, 5) == 30 and beam.width_for(30, 1.0, 1.0, 5) == 1
    assert beam.width_for(30, 0.0, 1.0, 0) == 30             # the last leg: every complete mission kept


class _WorkClock:
    """A clock that advances by one unit per leg flown: the search's time is its work."""

    def __init__(self, monkeypatch):
        self.t = 0.0
        fly = flybys.fly_legs

        def counted(problem, prm, start, *args):
            self.t += len(start[2])
            return fly(problem, prm, start, *args)
        monkeypatch.setattr(flybys, "fly_legs", counted)

    def __call__(self):
        return self.t


def test_a_short_deadline_narrows_the_whole_beam_instead_of_turning_it_greedy(monkeypatch):
    """With a deadline at 40 % of the full-width search's work, the search ends near the
    deadline with more than one partial mission at every leg, the first at full width (the old
    rule, width 1 past 80 % of the deadline, ran seven legs greedily and overran: 46 %)."""
    pb = Problem(_scenario(None))
    clock = _WorkClock(monkeypatch)
    beam.search(pb, 30, clock=clock)
    full = clock.t
    widths = []
    select = beam._select
    monkeypatch.setattr(beam, "_select", lambda rank, masks, tj, cj, width: widths.append(width)
                        or select(rank, masks, tj, cj, width))
    clock.t = 0.0
    nodes, _, stopped = beam.search(pb, 30, deadline=0.4 * full, t0=0.0, clock=clock)
    assert stopped == "generations" and len(nodes[0].seq) == 9
    assert len(widths) == 9 and widths[0] == 30 and 1 < min(widths[1:-1]) and max(widths[1:-1]) < 30, widths
    assert clock.t <= 0.4 * full * 1.05, (clock.t, full)


def test_memetic_gives_a_late_beam_time_to_polish_its_seeds():
    """A beam that ends early leaves the phases as they were (55 / 85 / 98 %); one that needed most
    of its share still gets 15 % of the limit to polish its seeds, the GA's end kept."""
    assert memetic.phase_ends(0.1) == (0.55, 0.85, 0.98) and memetic.phase_ends(0.4) == (0.55, 0.85, 0.98)
    assert memetic.phase_ends(0.5) == pytest.approx((0.65, 0.85, 0.98))
    assert memetic.phase_ends(0.8) == (0.85, 0.85, 0.98)
    assert memetic.BEAM_SHARE == beam.SEARCH_SHARE and memetic.BEAM_SHARE + 0.15 <= memetic.GA_END


def test_the_algorithms_are_listed_once():
    assert set(base.ALGORITHMS) == {"hega", "memetic", "beam"}
    for name in base.ALGORITHMS:
        assert callable(base.optimizer(name))
    with pytest.raises(ValueError, match="unknown algorithm"):
        base.optimizer("annealing")
    assert layout.P_NT1 >= 0
