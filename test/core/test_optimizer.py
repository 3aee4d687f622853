"""The optimiser: decoded legs against independent re-propagation, repair behaviour, seeded runs of
both methods on the paper's example 2 ({1,2,3}), determinism, and the executor path."""
import concurrent.futures as cf
import json
import multiprocessing as mp
import warnings

import numpy as np
import pytest

from msfi_core.model import constraints, layout, legs
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import builtin_scenario
from msfi_core.plans.plan import build_plan, load_plan, write_plan
from msfi_core.plans.verify import verify_plan
from msfi_core.pipeline import optimize
from msfi_core.search.runs import Runs

warnings.filterwarnings("ignore", message=".*dubious year.*")
IDS = ["1", "2", "3"]


@pytest.fixture(scope="module")
def scenario():
    return builtin_scenario("paper_example2").with_overrides(target_ids=IDS)


@pytest.fixture(scope="module")
def problems(scenario):
    return {m: Problem(scenario, method=m) for m in ("repair", "nonrepair")}


def random_population(n, p, seed):
    rng = np.random.default_rng(seed)
    return np.argsort(rng.random((p, n)), axis=1), rng.random((p, n, 5))


def test_decoded_legs_agree_with_independent_repropagation(scenario, problems):
    """Plans of random, mostly infeasible individuals: every leg the optimiser decoded lands on its
    target in the DOP853 re-propagation (miss < 1 km), repaired or not."""
    for method, pb in problems.items():
        perm, genes = random_population(pb.n, 400, seed=3)
        ev = pb.evaluate(perm, genes)
        complete = np.nonzero(np.isfinite(ev.cost) & (ev.penalty < legs.BIG))[0]
        checked = 0
        for i in complete:
            plan = build_plan(pb, perm[i], genes[i], method=method, seed=0, stats={})
            if min(leg["perigee_alt_min_km"] for leg in plan["legs"]) < 0.0:
                continue        # an arc through the Earth: not a trajectory (and DOP853's worst case)
            checked += 1
            if checked > 3:
                break
            rep = verify_plan(scenario, plan)
            assert len(rep["legs"]) == 3
            for row, leg in zip(rep["legs"], plan["legs"]):
                assert row["miss_km"] < 1.0, (method, i, row)
                assert abs(row["asl_deg"] - leg["flyby"]["asl_deg"]) < 1e-3
                assert abs(row["rel_vel_km_s"] - leg["flyby"]["rel_vel_km_s"]) < 1e-5
        assert checked >= 3, method


def test_repair_leaves_feasible_legs_alone_and_fixes_violating_ones(problems):
    rep, non = problems["repair"], problems["nonrepair"]
    perm, genes = random_population(rep.n, 600, seed=5)
    e_non = non.evaluate(perm, genes, detail=True).details
    e_rep = rep.evaluate(perm, genes, detail=True).details
    ok_non = (e_non.status[:, 0] == legs.LEG_OK) & (e_non.pen[:, 0] == 0.0)
    assert ok_non.sum() >= 5
    # a feasible first leg is left exactly as decoded
    assert not e_rep.repaired[ok_non, 0].any()
    assert np.array_equal(e_rep.dv1[ok_non, 0], e_non.dv1[ok_non, 0])
    assert np.array_equal(e_rep.t_flyby[ok_non, 0], e_non.t_flyby[ok_non, 0])
    # violating first legs: where IC repair succeeds (measured: 171 of 580 here; the paper keeps the
    # original when the speed set at the gene's angle is empty), the inspection constraints always
    # hold after it; what can remain is a transfer violation (perigee, impulse cap) of the best t1
    bad = ~ok_non
    repaired = bad & e_rep.repaired[:, 0]
    assert repaired.sum() > 0.2 * bad.sum()
    assert not np.any(e_rep.bits[repaired, 0] & (legs.V_REL | legs.V_ASL | legs.V_FAILED))
    fixed = bad & (e_rep.status[:, 0] == legs.LEG_OK) & (e_rep.pen[:, 0] == 0.0)
    assert fixed.sum() > 0.15 * bad.sum(), f"repair fixed {fixed.sum()} of {bad.sum()} legs"   # measured 145
    # a leg the repair did not touch is the nonrepair decode
    untouched = bad & ~e_rep.repaired[:, 0]
    assert np.array_equal(e_rep.pen[untouched, 0], e_non.pen[untouched, 0])
    # repaired legs keep their flyby time and end with the final 300 s arc
    rep_legs = e_rep.repaired[:, 0]
    assert np.allclose(e_rep.t_flyby[rep_legs, 0] - e_rep.t2[rep_legs, 0], 300.0)
    assert np.array_equal(e_rep.t_flyby[rep_legs, 0], e_non.t_flyby[rep_legs, 0])


def test_warm_started_sweep_gives_the_cold_started_evaluation():
    # the TPC sweep starts each Lambert branch and the propagation to t1 from the previous t1
    # samples; with P_WARM 0 everything starts cold: both must evaluate a population alike
    sc = builtin_scenario("paper_example2")
    warm = Problem(sc, method="repair")
    cold = Problem(sc, method="repair")
    cold.prm[layout.P_WARM] = 0.0
    perm, genes = random_population(warm.n, 200, seed=9)
    e_w = warm.evaluate(perm, genes, detail=True)
    e_c = cold.evaluate(perm, genes, detail=True)
    assert e_w.details.repaired.sum() > 200                   # plenty of swept legs
    assert np.array_equal(e_w.details.repaired, e_c.details.repaired)
    assert np.array_equal(e_w.feasible, e_c.feasible)
    assert np.allclose(e_w.cost, e_c.cost, rtol=1e-9, atol=1e-9)
    assert np.allclose(e_w.details.t1, e_c.details.t1, equal_nan=True, atol=1e-6)


def _known_feasible_scheme(pb, k_grid=6, t_e=6 * 3600.0, dv1=(0.010, 0.040, 0.0), dv2=(0.0, -0.025, 0.004)):
    """A two-impulse scheme flown by hand from the servicer's start: t1 on TPC repair's grid,
    t2 = t_e - 300 s. Returns the flyby state and its fuel."""
    from msfi_core.astro import kepler
    from msfi_core.astro.frames import lvlh_basis
    prm = pb.prm
    a = kepler.state_to_elements(pb.r0, pb.v0)["a"]
    t_ss = kepler.period(a)
    t1_lo, t1_hi = prm[layout.P_IST], min(prm[layout.P_IST] + t_ss, t_e - prm[layout.P_EST] - prm[layout.P_MSTI])
    t1 = t1_lo + k_grid * (t1_hi - t1_lo) / (prm[layout.P_NT1] - 1)
    t2 = t_e - prm[layout.P_FINAL]
    r1, v1 = kepler.propagate(pb.r0, pb.v0, t1)
    x, y, z = lvlh_basis(r1, pb.normal)
    v1 = v1 + dv1[0] * x + dv1[1] * y
    r2, v2 = kepler.propagate(r1, v1, t2 - t1)
    x, y, z = lvlh_basis(r2, pb.normal)
    v2 = v2 + dv2[0] * x + dv2[1] * y
    rf, vf = kepler.propagate(r2, v2, t_e - t2)
    fuel = pb.fuel(np.linalg.norm(dv1) + np.linalg.norm(dv2))
    return t1, rf, vf, fuel


def _sweep(pb, t_e, rf, vnew, vt, sun):
    """The sweep's kept transfer as (cost, t1, penalty, bits, perigee radius, rel, asl), its dv1, dv2."""
    w = np.empty(18)
    best = np.empty(layout.N_SWEEP)
    legs.tpc_sweep(pb.r0, pb.v0, 0.0, t_e, rf, vnew, vt, sun, pb.normal, pb.prm, w, best)
    con = best[layout.K_CON:layout.K_CON + constraints.N_CON]
    out = (best[layout.K_COST], best[layout.K_T1], best[layout.K_PEN], int(best[layout.K_BITS]),
           con[layout.C_RP], con[layout.C_REL], con[layout.C_ASL])
    return out, best[layout.K_DV1:layout.K_DV2 + 3]


def test_tpc_sweep_finds_a_feasible_scheme_where_its_grid_holds_one(problems):
    pb = problems["repair"]
    t_e = 6 * 3600.0
    n = int(pb.prm[layout.P_NT1])
    for k_grid in (0, n // 2, n - 1):
        t1_known, rf, vf, fuel_known = _known_feasible_scheme(pb, k_grid, t_e)
        # a target and a sun for which this flyby satisfies both inspection constraints
        x = rf / np.linalg.norm(rf)
        c, s_ = np.cos(np.radians(60)), np.sin(np.radians(60))
        vt = c * vf + s_ * np.cross(x, vf) + (1 - c) * np.dot(x, vf) * x       # vf turned 60 deg about x
        d = vf - vt
        sun = np.cross(d, x)
        sun /= np.linalg.norm(sun)                                            # ASL = 90 deg
        (cost, t1, pen, bits, rp, rel, asl), dv = _sweep(pb, t_e, rf, vf, vt, sun)
        assert rel <= pb.prm[layout.P_RELMAX] and asl >= pb.prm[layout.P_ASLMIN]
        assert pen == 0.0 and bits == 0, bits
        assert cost <= fuel_known * (1 + 1e-9), (cost, fuel_known)
        assert pb.prm[layout.P_IST] <= t1 <= t_e - 600.0


def test_tpc_sweep_reports_what_it_cannot_mend(problems):
    """A desired flyby whose own orbit dips below the perigee bound: every t1 keeps that final arc,
    so the sweep returns its best scheme with the perigee violation flagged."""
    pb = problems["repair"]
    t_e = 6 * 3600.0
    _, rf, vf, _ = _known_feasible_scheme(pb, 6, t_e)
    x = rf / np.linalg.norm(rf)
    vlow = 0.93 * vf - 0.05 * np.linalg.norm(vf) * x                      # slower: perigee ~ -100 km
    from msfi_core.astro import kepler
    assert kepler.perigee_radius(rf, vlow) < pb.prm[layout.P_RPMIN]
    (cost, t1, pen, bits, rp, rel, asl), _ = _sweep(pb, t_e, rf, vlow, vf, x)
    assert np.isfinite(cost) and pen > 0 and bits & legs.V_PERIGEE


# nonrepair needs a larger budget (as in the paper); measured here over seeds 42-49: repair 6/6
# feasible at 120 x 40, nonrepair 0/6 at 120 x 40, 7/8 at 400 x 100 and 8/8 at 600 x 150
BUDGET = {"repair": (120, 40), "nonrepair": (600, 150)}


@pytest.mark.parametrize("method", ["repair", "nonrepair"])
def test_seeded_run_finds_a_verified_plan_and_repeats_exactly(scenario, method, tmp_path):
    pop, gens = BUDGET[method]
    sc = scenario.with_overrides(optimizer=dict(population=pop, generations=gens))
    plans = []
    for k in range(2):
        plan, best, _ = optimize(sc, method=method, seed=42)
        assert plan["feasible"], plan["violations"]
        assert plan["verification"]["ok"], plan["verification"]["failures"]
        path = write_plan(plan, tmp_path / f"plan{k}.json")
        plans.append(load_plan(path))
    strip = lambda p: {k: v for k, v in p.items() if k not in ("stats", "runs")}
    assert json.dumps(strip(plans[0]), sort_keys=True) == json.dumps(strip(plans[1]), sort_keys=True)
    assert plans[0]["stats"]["history"] == plans[1]["stats"]["history"]
    h = plans[0]["stats"]["history"]
    assert all(b <= a + 1e-9 for a, b in zip(h, h[1:])), "elitism: the best never gets worse"
    assert plans[0]["seed"] == 42 and plans[0]["method"] == method
    assert sorted(plans[0]["sequence"]) == IDS


def test_independent_runs_through_an_executor(scenario):
    sc = scenario.with_overrides(optimizer=dict(population=40, generations=5))
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("spawn")) as ex:
        plan, best, results = optimize(sc, runs=Runs(2, executor=ex), seed=100)
    assert [s for s, _ in results] == [100, 101]
    assert plan["seed"] in (100, 101) and len(plan["runs"]) == 2
    best_run = min(plan["runs"], key=lambda r: (not r["feasible"], r["cost"]))
    assert plan["seed"] == best_run["seed"]
    # the same seed in-process gives the same result as in the pool
    alone, _, _ = optimize(sc, seed=plan["seed"], verify=False)
    assert alone["legs"] == plan["legs"]


@pytest.mark.xdist_group("timed")
def test_cancel_and_time_limit_stop_early(scenario):
    from msfi_core.search.hega import run as run_ga
    sc = scenario.with_overrides(optimizer=dict(population=40, generations=500))
    pb = Problem(sc)
    seen = []
    res = run_ga(pb, sc.optimizer, 1, callback=lambda info: seen.append(info.generation) or info.generation < 3)
    assert res.stopped == "cancelled" and res.generations == 3 and seen == [1, 2, 3]
    res = run_ga(pb, sc.optimizer, 1, time_limit_s=0.5)
    assert res.stopped == "time_limit" and res.generations < 500


def test_chunked_evaluation_gives_the_same_run_and_interrupt_stops_inside_a_generation(scenario):
    """With an interrupt, the population is evaluated in chunks of ga.CHUNK (the node's cancel
    inside a generation): the run is the same as unchunked; an interrupt stops mid-generation."""
    from msfi_core.search import hega as ga
    sc = scenario.with_overrides(optimizer=dict(population=2 * ga.CHUNK + 37, generations=3))
    pb = Problem(sc)
    whole = ga.run(pb, sc.optimizer, 9)
    asked = []
    chunked = ga.run(pb, sc.optimizer, 9, interrupt=lambda: asked.append(1) and False)
    assert len(asked) == 2 * 4                          # between the 3 chunks of each of 4 populations
    assert np.array_equal(whole.perm, chunked.perm) and np.array_equal(whole.genes, chunked.genes)
    assert whole.cost == chunked.cost and whole.history == chunked.history
    # interrupted after the first chunk of generation 2: generation 1 stands, mid-generation work stops
    calls = []
    res = ga.run(pb, sc.optimizer, 9, interrupt=lambda: calls.append(1) or len(calls) > 4)
    pop = sc.optimizer.population
    assert res.stopped == "cancelled" and res.generations == 1
    assert res.evaluations == 2 * pop + ga.CHUNK
    # interrupted in the initial population: the best of its evaluated part
    res = ga.run(pb, sc.optimizer, 9, interrupt=lambda: True)
    assert res.stopped == "cancelled" and res.generations == 0 and res.evaluations == ga.CHUNK
    assert sorted(res.perm) == [0, 1, 2]


def test_runs_in_worker_processes_report_every_generation_and_stop_on_cancel():
    """Several runs on a pool: the callback sees generations of each run (best over all runs), one
    record per finished run, and the same plans as the runs one after another; returning False
    stops every run within a generation."""
    from msfi_core.pipeline import optimize
    sc = builtin_scenario("paper_example2").with_overrides(
        target_ids=["1", "2", "3"], optimizer={"population": 40, "generations": 6, "seed": 3})
    seen = []
    plan, best, results = optimize(sc, runs=Runs(2, workers=2, callback=lambda p: seen.append(p) or True), verify=False)
    assert {p.run for p in seen if not p.finished} == {1, 2}
    assert sorted(p.run for p in seen if p.finished) == [1, 2]
    assert all(p.runs == 2 for p in seen)
    steps = [p for p in seen if not p.finished]
    assert all(b.best_cost <= a.best_cost for a, b in zip(steps, steps[1:]))      # best over all runs so far
    _, _, inline = optimize(sc, runs=Runs(2, inline=True), verify=False)
    assert [(s, r.cost) for s, r in results] == [(s, r.cost) for s, r in inline]
    stops = []
    _, best, results = optimize(sc.with_overrides(optimizer={"generations": 400}),
                                runs=Runs(2, workers=2, callback=lambda p: stops.append(p) or len(stops) < 4),
                                verify=False)
    assert all(r.stopped == "cancelled" and r.generations < 400 for _, r in results)
