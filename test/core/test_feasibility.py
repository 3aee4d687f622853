"""Issue 23: impossible catalogues named before any search, one default everywhere, the search's
j2 margins, the constrained correction, and the time limit as the whole answer."""
import json
import math
import os
import subprocess

import numpy as np
import pytest
from conftest import ROOT

from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.astro.tle import elements_to_tle
from msfi_core.cli import main
from msfi_core.model import layout
from msfi_core.model.precheck import impossible_targets
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import builtin_scenario, scenario_from_dict
from msfi_core.model.settings import SETTINGS, from_param, param_default
from msfi_core.pipeline import optimize, search_limit

EPOCH = "2024-03-10T12:00:00Z"


def _catalogue(retrograde: bool = True) -> dict:
    """A 53-degree shell: two ordinary targets near the servicer's plane and, with retrograde, one
    whose orbit runs the other way (inclination 127 deg, node opposite): at every crossing its
    relative speed is far above the 10.5 km/s bound, so no plan can visit it."""
    a = R_EARTH + 550.0
    els = [("T1", {"a_km": a + 10.0, "e": 0.001, "i_deg": 53.5, "raan_deg": 103.0, "argp_deg": 10.0, "nu_deg": 80.0}),
           ("T2", {"a_km": a - 15.0, "e": 0.002, "i_deg": 52.6, "raan_deg": 97.0, "argp_deg": 50.0, "nu_deg": 200.0})]
    if retrograde:
        els.append(("RETRO", {"a_km": a, "e": 0.0, "i_deg": 127.0, "raan_deg": 290.0, "argp_deg": 0.0,
                              "nu_deg": 30.0}))
    return {"name": "test shell", "epoch": EPOCH,
            "servicer": {"elements": {"a_km": a, "e": 0.0, "i_deg": 53.0, "raan_deg": 100.0, "argp_deg": 0.0,
                                      "nu_deg": 0.0}, "mass_kg": 2000.0, "isp_s": 290.82},
            "targets": [{"id": tid, "name": tid, "tle": list(elements_to_tle(80000 + k, tid, el, EPOCH))}
                        for k, (tid, el) in enumerate(els, start=1)],
            "optimizer": {"population": 40, "generations": 4, "seed": 3}}


def _brute_min_rel(problem, j) -> float:
    """The least relative speed of any flyby of target j that meets the IC bounds other than the
    relative-speed bound (flight-direction angle, speed, eccentricity, perigee, ASL), on a dense grid
    of in-plane servicer velocities at every lit crossing: independent of the compiled repair sets."""
    sc = problem.scenario
    rp_min = problem.prm[layout.P_RPMIN]
    best = math.inf
    gam = np.radians(np.linspace(sc.repair.gamma_min_deg, sc.repair.gamma_max_deg, 61))
    spd = np.linspace(max(sc.repair.v_min_km_s, 1e-3), sc.repair.v_max_km_s, 561)
    g, s = np.meshgrid(gam, spd, indexing="ij")
    for c in range(int(problem.cand_count[j])):
        r = problem.cand_r[j, c]
        rn = np.linalg.norm(r)
        rh = r / rn
        th = np.cross(problem.normal, rh)
        v = s[..., None] * (np.cos(g)[..., None] * rh + np.sin(g)[..., None] * th)
        v2 = np.sum(v * v, axis=-1)
        rv = v @ r
        evec = ((v2 - MU_EARTH / rn)[..., None] * r - rv[..., None] * v) / MU_EARTH
        e = np.linalg.norm(evec, axis=-1)
        energy = v2 / 2 - MU_EARTH / rn
        a = np.where(energy < 0, -MU_EARTH / (2 * np.minimum(energy, -1e-12)), np.inf)
        rp = a * (1 - e)
        d = v - problem.cand_v[j, c]
        rel = np.linalg.norm(d, axis=-1)
        asl = np.degrees(np.arccos(np.clip(d @ problem.cand_s[j, c] / np.maximum(rel, 1e-12), -1, 1)))
        ok = (e <= sc.repair.e_max) & (rp >= rp_min) & (energy < 0) & (asl >= sc.constraints.asl_min_deg)
        if ok.any():
            best = min(best, float(rel[ok].min()))
    return best


def test_impossible_target_is_named_before_any_search():
    sc = scenario_from_dict(_catalogue())
    plan, best, _ = optimize(sc)
    assert plan["feasible"] is False and plan["legs"] == []
    assert best.evaluations == 0 and plan["stats"]["stopped"] == "impossible"        # no search ran
    [imp] = plan["impossible_targets"]
    assert imp["target"] == "RETRO" and imp["constraint"] == "relative_velocity" and imp["limit"] == 10.5
    assert imp["needed"] > 10.5 and "RETRO" in imp["message"] and "10.5 km/s" in imp["message"]
    [v] = plan["violations"]
    assert v["after"] == "pre-check" and v["target"] == "RETRO"
    # independent: a dense grid of flyby velocities finds none within the bound, and its least
    # relative speed agrees with the bisected value the message gives
    problem = Problem(sc)
    j = problem.ids.index("RETRO")
    brute = _brute_min_rel(problem, j)
    assert brute > 10.5
    assert abs(brute - imp["needed"]) < 0.1, (brute, imp["needed"])
    # the ordinary targets are not named
    assert [x.target for x in impossible_targets(problem)] == ["RETRO"]


def test_relaxed_bound_admits_the_target():
    sc = scenario_from_dict(_catalogue())
    needed = impossible_targets(Problem(sc))[0].needed
    admitted = sc.with_overrides(constraints={"rel_vel_max_km_s": needed + 0.05})
    assert impossible_targets(Problem(admitted)) == []
    still = sc.with_overrides(constraints={"rel_vel_max_km_s": needed - 0.05})
    assert [x.target for x in impossible_targets(Problem(still))] == ["RETRO"]


def test_skip_impossible_plans_the_rest():
    sc = scenario_from_dict(_catalogue()).with_overrides(optimizer={"skip_impossible": True}, dynamics={"model": "j2"})
    plan, _, _ = optimize(sc)
    assert plan["skipped_targets"] == ["RETRO"]
    assert sorted(plan["sequence"]) == ["T1", "T2"]
    assert plan["impossible_targets"][0]["target"] == "RETRO"


def test_cli_exit_code_and_message_for_an_impossible_catalogue(tmp_path, capsys):
    path = tmp_path / "sc.json"
    path.write_text(json.dumps(_catalogue()))
    code = main(["plan", str(path), "-o", str(tmp_path / "plan.json")])
    err = capsys.readouterr().err
    assert code == 3
    assert "no plan can exist" in err and "target RETRO: relative speed >=" in err and "bound 10.5 km/s" in err
    assert json.loads((tmp_path / "plan.json").read_text())["impossible_targets"][0]["target"] == "RETRO"


def test_one_default_everywhere():
    """The node's parameter defaults are the scenario defaults (no row has a node-only default; a row
    whose file default depends on the targets has the node's for TLE targets, the node's only kind),
    the default optimiser is the node's, and the paper's files pin the paper's method."""
    from msfi_core.model.settings import BY_TARGETS
    for s in SETTINGS:
        if s.path in BY_TARGETS:
            assert s.default is None and s.param_default == s.to_si(BY_TARGETS[s.path][0])
            continue
        if s.param:
            assert s.param_default is None, f"{s.path}: the node's default differs from the file's"
            assert param_default(s) == (s.param_null if s.default is None else s.to_si(s.default))
            assert from_param(s, param_default(s)) == s.default, f"{s.path}: not the file's value back"
    sc = scenario_from_dict(_catalogue(retrograde=False))
    assert sc.optimizer.algorithm == "memetic" and sc.repair.angle_search is True and sc.dynamics_model == "full"
    assert (sc.flyby.standoff_km, sc.constraints.keep_out_km) == (2.0, 1.0)      # a TLE catalogue's safety
    for name in ("paper_example1", "paper_example2"):
        paper = builtin_scenario(name)
        assert paper.optimizer.algorithm == "hega" and paper.repair.angle_search is False
        assert (paper.flyby.standoff_km, paper.constraints.keep_out_km) == (0.0, 0.0)   # the paper's model
    demo = builtin_scenario("tle_demo")
    assert demo.optimizer.algorithm == "memetic" and demo.repair.angle_search is True


def test_cli_uses_the_node_kernels_by_default(tmp_path):
    """A fresh `msfi plan` compiles the node's portable kernels (the plan file says which);
    --host-kernels the host's (the impossible catalogue: the answer comes after the pre-check)."""
    path = tmp_path / "sc.json"
    path.write_text(json.dumps(_catalogue()))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CPU_NAME"}
    for extra, want in (([], "generic"), (["--host-kernels"], "host")):
        out = tmp_path / f"p{len(extra)}.json"
        proc = subprocess.run([str(ROOT / ".venv" / "bin" / "msfi"), "plan", str(path), "-o", str(out), *extra],
                              env=env, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 3, proc.stderr
        assert json.loads(out.read_text())["kernels"]["numba_cpu_name"] == want


def test_j2_search_margins_only_in_j2():
    sc = scenario_from_dict(_catalogue(retrograde=False))
    pj = Problem(sc)
    assert pj.prm[layout.P_ASLMIN] == pytest.approx(math.radians(50.0 + sc.dynamics.j2_margin_asl_deg))
    assert pj.prm[layout.P_RELMAX] == pytest.approx(10.5 - sc.dynamics.j2_margin_rel_vel_km_s)
    p2 = Problem(builtin_scenario("paper_example2"))
    assert p2.prm[layout.P_ASLMIN] == pytest.approx(math.radians(50.0)) and p2.prm[layout.P_RELMAX] == 10.5
    assert p2.prm[layout.P_RPMIN] == pytest.approx(R_EARTH + 200.0)


@pytest.mark.parametrize("inc_deg, margin_km", [(53.0, 25.0 + 100.0 * (8 * math.cos(math.radians(53.0)) ** 2 - 2) / 6),
                                                (0.0, 125.0), (28.5, 25.0 + 100.0 * (8 * math.cos(math.radians(28.5)) ** 2
                                                                                       - 2) / 6),
                                                (75.0, 25.0), (97.8, 25.0)])
def test_j2_perigee_margin_by_inclination(inc_deg, margin_km):
    """The search's perigee bound in j2: raised by 25 km, and more toward the equator (null, the
    default), or by the value given; the inclination is measured against the Earth's pole of the
    epoch, within 0.5 deg of GCRF z, hence the 1 km tolerance."""
    raw = _catalogue(retrograde=False)
    raw["servicer"]["elements"]["i_deg"] = inc_deg
    pj = Problem(scenario_from_dict(raw))
    assert pj.prm[layout.P_RPMIN] - R_EARTH - 200.0 == pytest.approx(margin_km, abs=1.0)
    raw["dynamics"] = {"j2_margin_perigee_km": 60.0}
    assert Problem(scenario_from_dict(raw)).prm[layout.P_RPMIN] == pytest.approx(R_EARTH + 260.0)
    raw["dynamics"] = {"model": "two_body", "j2_margin_perigee_km": 60.0}
    assert Problem(scenario_from_dict(raw)).prm[layout.P_RPMIN] == pytest.approx(R_EARTH + 200.0)


def test_search_share_of_the_limit():
    assert search_limit(None, 9) is None
    assert search_limit(60.0, 9, "j2") == pytest.approx(60.0 * (1 - 5.4 / 60.0))
    assert search_limit(60.0, 1, "two_body") == pytest.approx(57.0)             # at least 5 % kept
    assert search_limit(60.0, 100, "j2") == pytest.approx(15.0)                 # at most 75 % kept
    assert search_limit(60.0, 30, "j2", drift=True) == pytest.approx(60.0 - 1.35 * 30)   # was 36 at 0.4


@pytest.mark.xdist_group("timed")
def test_time_limit_is_the_whole_answer():
    """The answer (pre-check, search, correction of the candidates, verification) within the limit
    + 5 % (+ 1 s of slack for a loaded machine); the kernels are compiled first, outside it."""
    sc = builtin_scenario("tle_demo").with_overrides(target_ids=["1", "2", "3"])
    optimize(sc.with_overrides(optimizer={"algorithm": "beam", "time_limit_s": 5.0, "seed": 1}))
    limit = 12.0
    plan, _, _ = optimize(sc.with_overrides(optimizer={"time_limit_s": limit, "seed": 2, "generations": 100000}))
    assert plan["stats"]["answer_s"] <= limit * 1.05 + 1.0
    assert plan["stats"]["wall_s"] < limit                                   # the search ended inside it


def test_the_time_limit_counts_from_the_callers_start():
    """A caller that started 4 s ago (the CLI: its process's start; the node: the request's
    receipt) gets its answer within the limit from then: the search had 4 s less, and answer_s
    counts them (before, the limit ran from optimize's own start)."""
    import time as _time

    from msfi_core.walltime import WallClock
    sc = builtin_scenario("tle_demo").with_overrides(target_ids=["1", "2", "3"])
    limit = 10.0
    plan, _, _ = optimize(sc.with_overrides(optimizer={"time_limit_s": limit, "seed": 2, "generations": 100000}),
                          clock=WallClock(_time.time() - 4.0, 0.5))
    assert 4.0 <= plan["stats"]["wall_s"] < limit - 0.5
    assert plan["stats"]["answer_s"] <= limit * 1.05 + 1.0


def test_the_process_start_is_read_from_the_system():
    """walltime.process_started against psutil's create_time (another reading of /proc)."""
    import psutil

    from msfi_core import walltime
    started = walltime.process_started()
    assert started is not None and abs(started - psutil.Process().create_time()) < 0.05
    assert walltime.origin(None) <= _now() and walltime.origin(_time_now() + 100.0) <= _now()
    assert abs((_now() - walltime.origin(_time_now() - 3.0)) - 3.0) < 0.05


def _now():
    import time as _time
    return _time.perf_counter()


def _time_now():
    import time as _time
    return _time.time()


@pytest.fixture(scope="module")
def demo_search_plan():
    """The TLE demo's targets 1, 2, 3 (j2): the decomposition's answer (the cheapest of its
    candidates once corrected), and its two-body plan as the search made it (the impulses and flyby
    velocities the plan keeps under "two_body")."""
    import copy
    sc = builtin_scenario("tle_demo").with_overrides(target_ids=["1", "2", "3"], dynamics={"model": "j2"},
                                                     optimizer={"algorithm": "beam", "seed": 1})
    fixed, _, _ = optimize(sc, verify=False)
    raw = copy.deepcopy(fixed)
    for leg in raw["legs"]:
        leg["impulses"][0]["dv_m_s"], leg["impulses"][1]["dv_m_s"] = leg["two_body"]["dv_m_s"]
        leg["flyby"]["v_servicer_km_s"] = leg["two_body"]["v_servicer_km_s"]
    return sc, raw, fixed


def _raised_asl(demo_search_plan, by_deg):
    sc, raw, fixed = demo_search_plan
    assert fixed["feasible"]
    lowest = min(leg["flyby"]["asl_deg"] for leg in fixed["legs"])
    return sc.with_overrides(constraints={"asl_min_deg": lowest + by_deg}), dict(raw, feasible=True, violations=[])


def test_constrained_correction_holds_a_bound_the_chain_breaks(demo_search_plan, monkeypatch):
    """ASL bound raised 0.2 deg above the corrected plan's lowest flyby (the drift issue 23 measured
    was 0.15-0.17 deg): the chain (minimum norm, then the broken bounds held as equations) still
    breaks it; the constrained step (SLSQP over the flyby velocity, else the bound held in a
    per-leg solve) ends feasible, and the independent DOP853 verifier agrees."""
    from msfi_core.plans import correct
    from msfi_core.plans.verify import verify_plan
    sc2, raw = _raised_asl(demo_search_plan, 0.2)
    plan = correct.correct_plan(sc2, raw)
    assert plan["feasible"], plan["violations"]
    assert plan["dynamics"]["constrained"]["kept"] and plan["dynamics"]["legs_by_mode"]["constrained"] >= 1
    assert all(leg["flyby"]["asl_deg"] >= sc2.constraints.asl_min_deg for leg in plan["legs"])
    rep = verify_plan(sc2, plan)
    assert rep["ok"], rep["failures"]
    # without the constrained step the same correction breaks the bound
    monkeypatch.setattr(correct, "_constrained", lambda y, legs, pole, w, c, rows, deadline: (rows, None))
    before = correct.correct_plan(sc2, raw)
    assert not before["feasible"] and {v["constraint"] for v in before["violations"]} == {"asl"}


def test_the_constrained_walk_solves_a_difference_step_in_one_flight(demo_search_plan, monkeypatch):
    """SLSQP's forward-difference points move the flyby velocity by FD_STEP_KM_S; the walk starts
    each Newton from the first-order prediction of the impulses (constrained.PREDICT), so most such
    points cost one flown trajectory (the residual already within tolerance) instead of a Newton
    iteration's nine (a residual, a Jacobian's seven, a step). Measured: 182 of 261 in one; without
    the prediction 10 of 66."""
    from msfi_core.plans import constrained, correct, shooting
    flights, walking = [], []
    fly, walk = shooting.fly, constrained._FlybyVelocity.walk

    def counted_fly(*a, **kw):
        if walking:
            flights[-1][1] += len(a[5])                  # the trajectories flown (xs: (K, 6))
        return fly(*a, **kw)

    def counted_walk(self, v):
        flights.append([float(np.linalg.norm(np.asarray(v) - self.v)), 0])
        walking.append(1)
        try:
            return walk(self, v)
        finally:
            walking.pop()

    monkeypatch.setattr(shooting, "fly", counted_fly)          # the walk's Newton flies through shooting
    monkeypatch.setattr(constrained, "fly", counted_fly)       # and the walk itself
    monkeypatch.setattr(constrained._FlybyVelocity, "walk", counted_walk)
    sc2, raw = _raised_asl(demo_search_plan, 0.2)
    plan = correct.correct_plan(sc2, raw)
    assert plan["feasible"] and plan["dynamics"]["legs_by_mode"]["constrained"] >= 1
    small = [n for dv, n in flights if 0.0 < dv <= 2.0 * constrained.FD_STEP_KM_S]
    assert len(small) >= 10, flights
    assert sum(n == 1 for n in small) >= 0.5 * len(small), small


def test_constrained_correction_says_why_it_cannot(demo_search_plan):
    from msfi_core.plans import correct
    sc2, raw = _raised_asl(demo_search_plan, 1.0)
    plan = correct.correct_plan(sc2, raw)
    if not plan["feasible"]:
        assert "no flyby velocity holds every bound" in plan["dynamics"]["constrained"]["status"]
        assert all(v["after"] == "j2 correction" for v in plan["violations"])
    else:                                   # solved after all: then it holds the raised bound
        assert all(leg["flyby"]["asl_deg"] >= sc2.constraints.asl_min_deg for leg in plan["legs"])


def test_an_infeasible_search_plan_gives_way_to_a_feasible_candidate(monkeypatch):
    """The search's plan breaks a bound once corrected, an alternative holds: the answer is the
    alternative (never an infeasible plan when a feasible one was found). The mission-level checks
    count in the choice: alternative 3, the cheapest once corrected, fails its missed-burn drift."""
    from msfi_core import pipeline as runner
    from msfi_core.search.base import Result

    def fake_build(perm, genes):
        return {"legs": [{"k": int(perm[0])}], "tag": int(perm[0])}

    def fake_correct(scenario, plan, sun_at=None, deadline=None):
        tag = plan.get("tag", 0)
        return {"legs": plan["legs"], "feasible": tag in (2, 3), "total_dv_m_s": 99.0 if tag == 3 else 100.0 + tag,
                "dynamics": {"two_body_total_dv_m_s": 90.0}, "tag": tag}

    def fake_checked(scenario, plan, screen):
        if plan["tag"] == 3:
            plan["feasible"] = False
        return plan

    monkeypatch.setattr(runner, "correct_plan", fake_correct)
    monkeypatch.setattr(runner, "_checked", fake_checked)
    best = Result(perm=np.array([0]), genes=np.zeros((1, 5)), cost=1.0, dv_m_s=1.0, feasible=True, generations=1,
                  evaluations=1, wall_s=0.0, first_feasible_generation=0,
                  alternatives=[(np.array([1]), None), (np.array([2]), None), (np.array([3]), None)])
    out, ranked = runner._cheapest_corrected(None, {"legs": [{}], "tag": 0}, best, fake_build, None, None)
    assert out["feasible"] and out["total_dv_m_s"] == 102.0
    assert ranked[0][1] is out and [p["total_dv_m_s"] for _, p in ranked] == sorted(p["total_dv_m_s"] for _, p in ranked)
    assert [c["chosen"] for c in out["dynamics"]["candidates"]] == [False, False, True, False]


def test_a_candidate_that_cannot_win_or_repeats_the_search_is_not_corrected(monkeypatch):
    """The search's plan corrects feasible to 100 m/s. An alternative whose search dv is 120 m/s
    (times CORRECTION_RATIO_MIN 0.9: 108, above 100) cannot win and is listed, not corrected; one of
    105 m/s (94.5) is corrected; one that is the search's own mission again is left out."""
    from msfi_core import pipeline as runner
    from msfi_core.search.base import Result

    corrected = []

    def fake_build(perm, genes):
        return {"legs": [{}], "tag": int(perm[0]), "total_dv_m_s": {1: 120.0, 2: 105.0, 0: 100.0}[int(perm[0])]}

    def fake_correct(scenario, plan, sun_at=None, deadline=None):
        corrected.append(plan.get("tag", 0))
        return {"legs": plan["legs"], "feasible": True, "total_dv_m_s": 100.0 + plan.get("tag", 0),
                "dynamics": {"two_body_total_dv_m_s": plan.get("total_dv_m_s")}, "tag": plan.get("tag", 0)}

    monkeypatch.setattr(runner, "correct_plan", fake_correct)
    monkeypatch.setattr(runner, "_checked", lambda scenario, plan, screen: plan)
    genes = np.zeros((1, 5))
    best = Result(perm=np.array([0]), genes=genes, cost=1.0, dv_m_s=100.0, feasible=True, generations=1,
                  evaluations=1, wall_s=0.0, first_feasible_generation=0,
                  alternatives=[(np.array([0]), genes + 1e-13), (np.array([1]), genes), (np.array([2]), genes)])
    out, _ = runner._cheapest_corrected(None, {"legs": [{}], "tag": 0, "total_dv_m_s": 100.0}, best, fake_build,
                                        None, None)
    assert corrected == [0, 2]
    cands = {c["source"]: c for c in out["dynamics"]["candidates"]}
    assert set(cands) == {"search", "alternative 2", "alternative 3"}
    assert cands["alternative 2"]["corrected"] is False and cands["alternative 2"]["total_dv_m_s"] is None
    assert cands["alternative 2"]["two_body_total_dv_m_s"] == 120.0
    assert cands["alternative 3"]["corrected"] and cands["search"]["chosen"] and out["total_dv_m_s"] == 100.0


def test_a_plan_whose_search_broke_a_bound_is_corrected_leg_by_leg_only(demo_search_plan):
    """A search plan that breaks a bound itself (its value past the scenario's bound, not only past
    the search's j2 margin) is answered infeasible whatever its correction: no chain, no constrained
    step (on the node's 9-target nonrepair log the chain took 236 s of a 253 s correction). One that
    breaks only the margin is corrected as any other (the chain first)."""
    import copy

    from msfi_core.plans import correct
    sc, raw, _ = demo_search_plan
    asl_min = sc.constraints.asl_min_deg
    broken = copy.deepcopy(raw)
    broken["feasible"] = False
    broken["violations"] = [{"leg": 2, "constraint": "asl", "value": asl_min - 3.0, "limit": asl_min, "target": "2"}]
    out = correct.correct_plan(sc, broken)
    assert out["dynamics"]["legs_by_mode"]["chain"] == 0 and "constrained" not in out["dynamics"]
    margin = copy.deepcopy(broken)
    margin["violations"][0]["value"] = asl_min + 0.1          # inside the bound, under the search's margin
    out2 = correct.correct_plan(sc, margin)
    assert out2["dynamics"]["legs_by_mode"]["chain"] == len(raw["legs"])
    assert correct._hopeless(dict(raw, legs=raw["legs"][:-1]), sc.constraints)        # a leg missing
    assert correct._hopeless(dict(raw, violations=[{"constraint": "transfer", "value": None}]), sc.constraints)
