"""Campaigns of several servicers (issue 22): the scenario format, the campaign beam against every
assignment and order flown, the campaign plan verified per servicer, one servicer unchanged."""
import itertools
import json
import time

import numpy as np
import pytest

from msfi_core import campaign, pipeline
from msfi_core.model.precheck import impossible_targets
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import DATA, ScenarioError, load_scenario, scenario_from_dict
from msfi_core.pipeline import optimize
from msfi_core.plans.plan import load_plan, write_plan
from msfi_core.search import assign, flybys

EX2 = json.loads((DATA / "paper_example2.json").read_text())
SECOND = {"id": "east", "elements": {"a_km": 6990.0, "e": 0.0, "i_deg": 97.0, "raan_deg": 139.0, "argp_deg": 0.0,
                                     "nu_deg": 40.0}, "mass_kg": 1500.0, "isp_s": 300.0}


def _raw(ids=("1", "2", "3", "4"), **extra):
    raw = dict(EX2, targets=[t for t in EX2["targets"] if t["id"] in ids],
               optimizer={"algorithm": "beam", "beam_width": 20, "seed": 1}, repair={"angle_search": True})
    first = dict(EX2["servicer"], id="west")
    raw.pop("servicer")
    raw["servicers"] = [first, SECOND]
    raw.update(extra)
    return raw


def test_a_scenario_names_several_servicers_and_the_one_servicer_key_still_reads():
    sc = scenario_from_dict(_raw())
    assert [s.id for s in sc.servicers] == ["west", "east"]
    assert sc.servicer is sc.servicers[0] and sc.servicers[1].mass_kg == 1500.0 and sc.servicers[1].isp_s == 300.0
    one = load_scenario(DATA / "paper_example2.json")
    assert one.fleet == () and len(one.servicers) == 1 and one.servicers[0] is one.servicer
    sub = sc.for_servicer(1, ["2", "3"])
    assert sub.servicer.id == "east" and sub.fleet == () and sub.target_ids() == ["2", "3"]
    assert np.allclose(sub.servicer.r0, sc.servicers[1].r0)


@pytest.mark.parametrize("change, says", [
    (lambda r: r.update(servicer=EX2["servicer"]), "give one"),
    (lambda r: r.update(servicers=[]), "non-empty list"),
    (lambda r: r.update(servicers=[dict(SECOND), dict(SECOND)]), "ids repeat"),
    (lambda r: r["servicers"].append(7), "servicers[2]"),
    (lambda r: r["servicers"][1].pop("elements"), "servicers[1]': missing 'elements' or 'state'"),
    (lambda r: r["servicers"][1].update(isp_s=-3), "servicers[1].isp_s"),
    (lambda r: r["servicers"][0].update(dv_budget_m_s=0), "servicers[0].dv_budget_m_s"),
    (lambda r: r.update(campaign={"objective": "fastest"}), "campaign.objective"),
])
def test_bad_servicer_lists_are_refused_by_name(change, says):
    raw = _raw()
    raw["servicers"] = [dict(s) for s in raw["servicers"]]
    change(raw)
    with pytest.raises(ScenarioError, match=says.replace("[", r"\[").replace("]", r"\]")):
        scenario_from_dict(raw)


def _grid_optimum(sc):
    """Every assignment of the targets to the servicers and every order of each servicer's targets
    flown on the campaign beam's own grid (each leg's spread candidates and flyby samples, every
    combination): the least total dv [m/s] of a campaign whose every leg holds the constraints."""
    problems = [Problem(sc.for_servicer(k)) for k in range(len(sc.servicers))]
    n = problems[0].n
    best_of = []                     # per servicer: {frozenset of targets: least dv of a chain over them}
    for pb in problems:
        prm = flybys.search_params(pb, assign.T1_SAMPLES)
        smp = flybys.flyby_samples(pb, prm)
        best = {frozenset(): 0.0}
        for order in itertools.chain.from_iterable(itertools.permutations(range(n), k) for k in range(1, n + 1)):
            states = [(pb.r0, pb.v0, 0.0, 0.0)]              # every chain of this order, leg after leg
            for j in order:
                nxt = []
                for r, v, t, dv in states:
                    ch = assign._spread(pb.choices(j, t)[smp.count[j, pb.choices(j, t)] > 0], assign.CANDIDATES)
                    rows = [(c, q) for c in ch for q in assign._spread(np.arange(smp.count[j, c]), assign.SAMPLES)]
                    if not rows:
                        continue
                    c = np.array([x[0] for x in rows])
                    q = np.array([x[1] for x in rows])
                    m = c.size
                    leg = flybys.fly_legs(pb, prm, (np.repeat(r[None], m, 0), np.repeat(v[None], m, 0), np.full(m, t)),
                                          np.full(m, j), c, smp.gamma[j, c, q], smp.speed[j, c, q])
                    nxt += [(pb.cand_r[j, c[i]], leg.vfly[i], float(pb.cand_t[j, c[i]]), dv + leg.dv[i])
                            for i in np.nonzero((leg.pen == 0) & np.isfinite(leg.dv))[0]]
                states = nxt
            if states:
                key = frozenset(order)
                best[key] = min(best.get(key, np.inf), min(s[3] for s in states))
        best_of.append(best)
    total = np.inf
    for labels in itertools.product(range(len(problems)), repeat=n):
        parts = [frozenset(j for j in range(n) if labels[j] == s) for s in range(len(problems))]
        total = min(total, sum(best_of[s].get(parts[s], np.inf) for s in range(len(problems))))
    return total * 1000.0


@pytest.fixture(scope="module")
def tiny():
    sc = scenario_from_dict(_raw())
    return sc, campaign.plan_campaign(sc)


def test_the_campaign_is_as_good_as_every_assignment_and_order_flown(tiny):
    sc, plan = tiny
    optimum = _grid_optimum(sc)
    assert np.isfinite(optimum)
    assert plan["feasible"] and plan["verification"]["ok"], plan["violations"]
    flown = sorted(t for p in plan["plans"] for t in p["sequence"])
    assert flown == sorted(sc.target_ids())                      # every target, by exactly one servicer
    assert plan["total_dv_m_s"] <= optimum + 1e-3, (plan["total_dv_m_s"], optimum)
    # the campaign beam alone, wide enough to keep every state, reaches the grid's optimum
    problems = [Problem(sc.for_servicer(k)) for k in range(2)]
    nodes, _, _, _ = assign.search(problems, 2000)
    assert nodes[0].mask == 15 and nodes[0].dv.sum() * 1000.0 == pytest.approx(optimum, abs=1e-6)


class _SlowSetupClock:
    """time.perf_counter, but the campaign beam's setup (its flyby samples) takes 100 s more."""

    def __init__(self, monkeypatch):
        self.offset = 0.0
        fleet = assign._Fleet.__init__

        def slow(fleet_self, *a, **k):
            fleet(fleet_self, *a, **k)
            self.offset += 100.0
        monkeypatch.setattr(assign._Fleet, "__init__", slow)

    def __call__(self):
        return time.perf_counter() + self.offset


def test_the_campaign_beams_time_counts_after_its_setup(monkeypatch):
    # a beam given 50 s for its legs runs as wide as one with no limit however long its setup took;
    # a deadline 50 s from its start (how plan_campaign gave the assignment its share before) is
    # spent by the setup, and the legs after the first keep one partial campaign each
    problems = [Problem(scenario_from_dict(_raw()).for_servicer(k)) for k in range(2)]
    free, evaluations, _, _ = assign.search(problems, 6)
    clock = _SlowSetupClock(monkeypatch)
    got, got_evaluations, _, _ = assign.search(problems, 6, search_s=50.0, clock=clock)
    assert got_evaluations == evaluations and [nd.dv.sum() for nd in got] == [nd.dv.sum() for nd in free]
    clock = _SlowSetupClock(monkeypatch)
    cut, cut_evaluations, _, _ = assign.search(problems, 6, deadline=clock() + 50.0, clock=clock)
    assert cut_evaluations < evaluations / 1.5
    # and plan_campaign gives the beam's legs their share so, the assignment's end a bound on the whole
    seen = {}

    class Stop(Exception):
        pass

    def capture(scenario, **kw):
        seen.update(kw, t=time.perf_counter())
        raise Stop
    monkeypatch.setattr(campaign, "assignment", capture)
    t0 = time.perf_counter()
    with pytest.raises(Stop):
        campaign.plan_campaign(scenario_from_dict(_raw()), time_limit_s=60.0)
    assert seen["search_s"] == pytest.approx(campaign.ASSIGN_SHARE * 60.0)
    assert t0 + campaign.ASSIGN_LATEST_SHARE * 60.0 <= seen["deadline"] <= seen["t"] + campaign.ASSIGN_LATEST_SHARE * 60.0


def test_a_campaign_plan_file_verifies_per_servicer_and_a_tampered_one_fails(tiny, tmp_path):
    sc, plan = tiny
    path = write_plan(plan, tmp_path / "campaign.json")
    back = load_plan(path)
    assert campaign.is_campaign(back)
    rep = campaign.verify_campaign(sc, back)
    assert rep["ok"] and len(rep["servicers"]) == len(back["plans"]), rep
    assert back["total_dv_m_s"] == pytest.approx(sum(p["total_dv_m_s"] for p in back["plans"]))
    assert back["mission_time_h"] == max(p["mission_time_h"] for p in back["plans"])
    # the other servicer's state under a plan: its legs no longer fly
    if len(back["plans"]) == 2:
        swapped = json.loads(json.dumps(back))
        swapped["plans"][0]["servicer"]["id"], swapped["plans"][1]["servicer"]["id"] = (
            swapped["plans"][1]["servicer"]["id"], swapped["plans"][0]["servicer"]["id"])
        assert not campaign.verify_campaign(sc, swapped)["ok"]
    twice = json.loads(json.dumps(back))
    twice["plans"].append(json.loads(json.dumps(back["plans"][0])))
    rep2 = campaign.verify_campaign(sc, twice)
    assert not rep2["ok"] and any("more than one servicer" in f for f in rep2["failures"])


def test_a_dv_budget_holds_in_the_assignment_and_in_the_plans(tiny):
    sc, plan = tiny
    dv = {p["servicer"]["id"]: p["total_dv_m_s"] for p in plan["plans"]}
    busiest = max(dv, key=dv.get)
    raw = _raw()
    k = [s["id"] for s in raw["servicers"]].index(busiest)
    raw["servicers"][k] = dict(raw["servicers"][k], dv_budget_m_s=0.5 * dv[busiest])
    tight = campaign.plan_campaign(scenario_from_dict(raw))
    got = {p["servicer"]["id"]: p for p in tight["plans"]}
    if busiest in got and got[busiest]["total_dv_m_s"] > 0.5 * dv[busiest]:
        assert not tight["feasible"]
        assert any(v["constraint"] == "servicer_dv_budget" and v["servicer"] == busiest for v in tight["violations"])
    else:
        assert tight["feasible"], tight["violations"]
    assert all(p["total_dv_m_s"] <= 0.5 * dv[busiest] + 1e-6 for p in got.values() if p["servicer"]["id"] == busiest
               and p["feasible"])


def test_one_servicer_plans_as_before():
    raw = _raw(("1", "2", "3"))
    raw["servicers"] = raw["servicers"][:1]
    via = campaign.plan_campaign(scenario_from_dict(raw))
    one = dict(EX2, targets=raw["targets"], optimizer=raw["optimizer"], repair=raw["repair"])
    plan, _, _ = optimize(scenario_from_dict(one))
    assert "format" not in via
    assert via["sequence"] == plan["sequence"] and via["total_dv_m_s"] == plan["total_dv_m_s"]


def _brute_closest(plans, t_end):
    """The two servicers' least distance by brute force: each trajectory flown by Kepler's closed form
    from its impulses (two-body plans) on a 1 s grid, then a 1 ms grid about the least sample."""
    from msfi_core.astro import kepler

    def states(plan, ts):
        r = np.asarray(plan["servicer"]["r_km"], dtype=float)
        v = np.asarray(plan["servicer"]["v_km_s"], dtype=float)
        events = sorted((float(i["t_s"]), np.asarray(i["dv_m_s"]) / 1000.0) for leg in plan["legs"]
                        for i in leg["impulses"])
        out = np.empty((ts.size, 3))
        t0 = 0.0
        for t_ev, dv in events + [(np.inf, None)]:
            sel = (ts >= t0) & (ts < t_ev)
            if sel.any():
                out[sel] = np.asarray(kepler.propagate(r, v, ts[sel] - t0)[0]).reshape(-1, 3)
            if dv is None:
                break
            rr, vv = kepler.propagate(r, v, np.array([t_ev - t0]))
            r, v = np.asarray(rr).reshape(3), np.asarray(vv).reshape(3) + dv
            t0 = t_ev
        return out
    ts = np.arange(0.0, t_end, 1.0)
    d = np.linalg.norm(states(plans[0], ts) - states(plans[1], ts), axis=1)
    k = int(np.argmin(d))
    fine = np.arange(max(0.0, ts[k] - 1.0), min(t_end, ts[k] + 1.0), 1e-3)
    return float(np.min(np.linalg.norm(states(plans[0], fine) - states(plans[1], fine), axis=1)))


def test_the_servicers_closest_approach_is_the_brute_force_one_and_a_keep_out_breach_is_flagged(tiny):
    from msfi_core.plans.separation import separation_report
    sc, plan = tiny
    assert len(plan["plans"]) == 2            # the tiny case uses both servicers (west 3 targets, east 1)
    t_end = max(p["legs"][-1]["flyby_s"] for p in plan["plans"])
    rep = separation_report(plan["plans"], 1.0)
    brute = _brute_closest(plan["plans"], t_end)
    assert rep["pairs"][0]["closest"]["distance_km"] == pytest.approx(brute, abs=1e-3)
    # a keep-out wider than their closest approach: listed, a violation, and the verification fails
    wide = rep["pairs"][0]["closest"]["distance_km"] + 5.0
    from dataclasses import replace            # past the loader's bounds: only the threshold matters here
    sc_wide = replace(sc, constraints=replace(sc.constraints, keep_out_km=wide))
    flagged = json.loads(json.dumps(plan))
    campaign.add_separation(sc_wide, flagged)
    assert not flagged["feasible"] and flagged["separation"]["approaches"]
    assert {v["constraint"] for v in flagged["violations"]} == {"servicer_keep_out"}
    assert all(a["distance_km"] < wide for a in flagged["separation"]["approaches"])
    assert any("inside the keep-out" in f for f in campaign.verify_campaign(sc_wide, plan)["failures"])


def test_the_cli_plans_verifies_and_reports_a_campaign(tmp_path, capsys):
    from msfi_core.cli import main
    scen = tmp_path / "campaign.json"
    scen.write_text(json.dumps(_raw(("1", "2", "3"))))
    out = tmp_path / "plan.json"
    assert main(["plan", str(scen), "-o", str(out)]) == 0
    plan = load_plan(out)
    assert campaign.is_campaign(plan) and plan["verification"]["ok"]
    assert {p["dynamics"]["model"] for p in plan["plans"]} == {"two_body"}      # element targets' default
    assert main(["verify", str(scen), str(out)]) == 0
    assert "campaign: verified" in capsys.readouterr().out
    bad = json.loads(out.read_text())
    leg = bad["plans"][0]["legs"][0]
    leg["impulses"][0]["dv_m_s"][0] += 5.0                        # one impulse moved by 5 m/s
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    assert main(["verify", str(scen), str(tmp_path / "bad.json")]) == 1
    assert main(["report", str(out), "--out", str(tmp_path / "fig"), "--scenario", str(scen)]) == 0
    first = plan["plans"][0]["servicer"]["id"]
    assert (tmp_path / "fig" / first / "trajectory.png").stat().st_size > 0
    assert main(["export", str(out), "--servicer", first, "--opm", str(tmp_path / "a.opm")]) == 0
    assert main(["export", str(out), "--opm", str(tmp_path / "b.opm")]) == 2         # which servicer?


def test_a_target_the_assignment_left_out_makes_the_campaign_infeasible(monkeypatch):
    """A campaign beam that stops before every target is given (cancelled, or no child left) must
    not answer feasible: the target left out is a violation (unassigned)."""
    sc = scenario_from_dict(_raw(("1", "2", "3")))
    real = campaign.assignment

    def partial(*args, **kwargs):
        out = real(*args, **kwargs)
        out["sequences"] = [seq[:-1] if seq else seq for seq in out["sequences"]]
        out["stopped"] = "cancelled"
        return out
    monkeypatch.setattr(campaign, "assignment", partial)
    plan = campaign.plan_campaign(sc)
    left = [v for v in plan["violations"] if v["constraint"] == "unassigned"]
    assert not plan["feasible"] and left and all(v["target"] in sc.target_ids() for v in left)
    flown = {t for p in plan["plans"] for t in p["sequence"]}
    assert {v["target"] for v in left} == set(sc.target_ids()) - flown


def test_a_cancelled_campaign_says_so_and_is_not_feasible_unless_whole():
    """The node's cancel reaches the campaign (issue 22 on the wire): interrupt() true from the
    start stops the campaign beam and every servicer's search; the plan says "cancelled", holds no
    target the beam did not give, and is not answered feasible unless every target was flown."""
    from msfi_core.search.runs import Runs
    sc = scenario_from_dict(_raw())
    plan = campaign.plan_campaign(sc, runs=Runs(1, inline=True, interrupt=lambda: True))
    assert plan["stats"]["stopped"] == "cancelled" and plan["stats"]["assign_stopped"] == "cancelled"
    flown = sorted(t for p in plan["plans"] for t in p["sequence"])
    assert len(flown) == len(set(flown))
    assert plan["feasible"] == (flown == sorted(sc.target_ids()) and all(p["feasible"] for p in plan["plans"]))
    # not cancelled: how the servicers' own searches ended
    whole = campaign.plan_campaign(sc, runs=Runs(1, inline=True, interrupt=lambda: False))
    assert whole["stats"]["stopped"] != "cancelled" and whole["stats"]["assign_stopped"] != "cancelled"


def test_offending_targets_are_those_the_violations_name_in_the_plans_order():
    plan = {"sequence": ["a", "b", "c", "d"],
            "violations": [{"leg": 3, "constraint": "asl", "target": None},          # leg 3: c
                           {"leg": 1, "constraint": "missed_burn", "target": "b"},    # named: b
                           {"leg": None, "constraint": "keep_out", "target": "other"},
                           {"leg": None, "constraint": "dv_budget", "target": None}]}
    assert campaign.offending_targets(plan) == ["b", "c"]
    assert campaign.offending_targets({"sequence": ["a"], "violations": []}) == []


def test_a_moved_target_goes_to_the_servicer_in_the_nearest_plane_then_the_one_with_fewest():
    """_move_offending: of the servicers still to plan whose pre-check admits the target, the one whose
    orbit plane is nearest the target's, not the one with the fewest targets; equal planes: the fewest."""
    t1 = next(t for t in EX2["targets"] if t["id"] == "1")["elements"]
    near = {"id": "near", "elements": {"a_km": 6990.0, "e": 0.0, "i_deg": t1["i_deg"], "raan_deg": t1["raan_deg"],
                                       "argp_deg": 0.0, "nu_deg": 200.0}, "mass_kg": 1500.0, "isp_s": 300.0}
    far = dict(near, id="far", elements=dict(near["elements"], raan_deg=t1["raan_deg"] - 40.0))
    sc = scenario_from_dict(dict(_raw(), servicers=[dict(EX2["servicer"], id="big"), far, near]))
    angles = campaign._plane_angles(sc, "1", [1, 2])
    assert angles[1] < 1e-6 and angles[0] > 0.3
    assert not impossible_targets(Problem(sc.for_servicer(1, ["1"])))          # "far" would take it too
    plan = {"sequence": ["1", "2", "3", "4"],
            "violations": [{"leg": 1, "constraint": "missed_burn", "target": "1"}]}
    assigned, queue = {0: ["1", "2", "3", "4"], 1: [], 2: ["x", "y"]}, [2]
    moved = campaign._move_offending(sc, plan, assigned, 0, queue, None, None)
    assert moved == {2: ["1"]} and assigned == {0: ["2", "3", "4"], 1: [], 2: ["x", "y", "1"]}, (moved, assigned)
    # two servicers in the same plane: the one with the fewer targets
    twin = dict(near, id="twin", elements=dict(near["elements"], nu_deg=20.0))
    sc2 = scenario_from_dict(dict(_raw(), servicers=[dict(EX2["servicer"], id="big"), near, twin]))
    assigned, queue = {0: ["1", "2", "3", "4"], 1: ["x", "y"], 2: ["z"]}, [1, 2]
    assert campaign._move_offending(sc2, plan, assigned, 0, queue, None, None) == {2: ["1"]}
    # held to a mission end before any leg can end (the duration objective's, mission_end_h): no
    # receiver's pre-check admits it, nothing moves
    assigned, queue = {0: ["1", "2", "3", "4"], 1: ["x", "y"], 2: ["z"]}, [1, 2]
    assert campaign._move_offending(sc2, plan, assigned, 0, queue, None, None, end_h=1.0) == {}
    assert assigned[0] == ["1", "2", "3", "4"]


def test_a_servicer_plan_that_breaks_a_check_is_made_again_without_the_targets_it_names(monkeypatch):
    """The first plan of the servicer with the most targets breaks a check naming its first target
    (a mission-level check the search does not see, made to fail here): the campaign plans that
    servicer again without it, gives it to the other servicer (still to plan), says so in
    stats.moves, and ends feasible with every target flown once."""
    sc = scenario_from_dict(_raw(optimizer={"algorithm": "beam", "beam_width": 10, "seed": 1}))
    share = campaign.assignment(sc)
    first = max(range(2), key=lambda k: (len(share["sequences"][k]), -k))
    big = sc.servicers[first].id
    assert len(share["sequences"][first]) >= 2, share["sequences"]
    calls, named = [], []
    real = campaign.optimize

    def failing_once(sub, **kw):
        plan, best, runs = real(sub, **kw)
        calls.append((sub.servicer.id, sub.target_ids()))
        if sub.servicer.id == big and len(calls) == 1:
            plan["feasible"] = False
            named.append(plan["sequence"][0])
            plan["violations"].append({"leg": 1, "constraint": "missed_burn", "value": 0.5, "limit": 1.0,
                                       "target": plan["sequence"][0], "after": "missed-burn drift"})
        return plan, best, runs

    verified = []
    real_verify = pipeline.verify_plan

    def counting(sub, p, **kw):
        verified.append((sub.servicer.id, list(p["sequence"])))
        return real_verify(sub, p, **kw)

    monkeypatch.setattr(campaign, "optimize", failing_once)
    monkeypatch.setattr(pipeline, "verify_plan", counting)
    plan = campaign.plan_campaign(sc)
    assert calls[0][0] == big                                     # the most targets first
    # only the plans kept are verified, not the one made again (its time goes to the second plan)
    assert len(calls) == 3 and sorted(verified) == sorted((p["servicer"]["id"], p["sequence"]) for p in plan["plans"])
    moves = plan["stats"]["moves"]
    assert len(moves) == 1 and moves[0]["from"] == big and moves[0]["violations"] == ["missed_burn"], moves
    (receiver, moved), = moves[0]["moved"].items()
    assert receiver != big and moved == named
    assert moved[0] in plan["assignment"][receiver] and moved[0] not in plan["assignment"][big]
    assert [c for c in calls if c[0] == big][-1][1] == [t for t in calls[0][1] if t != moved[0]]
    flown = sorted(t for p in plan["plans"] for t in p["sequence"])
    assert flown == sorted(sc.target_ids()) and plan["feasible"], plan["violations"]
    assert plan["verification"]["ok"]


def test_a_mission_end_holds_in_the_search_the_plan_and_the_verifier():
    """constraints.mission_time_max_h: no flyby candidate after it (model/problem.py), so the search's
    plan ends by it; a plan that ends later is a mission_time violation (plans/safety.py) and fails
    the verifier (plans/verify.py)."""
    from msfi_core.plans.safety import add_budget
    from msfi_core.plans.verify import verify_plan
    one = scenario_from_dict(dict(_raw(("1", "2", "3")), servicers=_raw()["servicers"][:1]))
    free, _, _ = optimize(one)
    end = free["mission_time_h"] - 0.5
    held_sc = one.with_overrides(constraints={"mission_time_max_h": end})
    held, _, _ = optimize(held_sc)
    assert held["feasible"] and held["verification"]["ok"], held["violations"]
    assert sorted(held["sequence"]) == ["1", "2", "3"] and held["mission_time_h"] <= end
    assert held["total_dv_m_s"] >= free["total_dv_m_s"] - 1e-6        # the free plan was the cheaper one
    rep = verify_plan(held_sc, free)
    assert not rep["ok"] and any("after the mission's end" in f for f in rep["failures"]), rep["failures"]
    assert verify_plan(one, free)["ok"]
    late = json.loads(json.dumps(free))
    add_budget(held_sc, late)
    assert not late["feasible"] and [v["constraint"] for v in late["violations"]] == ["mission_time"]
    assert late["violations"][0]["value"] == free["mission_time_h"] and late["violations"][0]["limit"] == end


def test_the_duration_objective_holds_each_servicer_to_the_assignments_mission_time(tiny):
    """With campaign.objective duration each servicer's search (which minimises its dv) is held to the
    mission time the assignment found (campaign.mission_end_h): the plan's mission time is the
    assignment's, and shorter than the total-dv campaign's."""
    _, by_dv = tiny
    sc = scenario_from_dict(_raw(campaign={"objective": "duration"}))
    plan = campaign.plan_campaign(sc)
    assert plan["feasible"] and plan["verification"]["ok"], plan["violations"]
    end = (max(plan["stats"]["assign_estimate_end_s"]) + campaign.END_MARGIN_S) / 3600.0
    assert plan["stats"]["mission_end_h"] == pytest.approx(end, rel=1e-12)
    assert all(p["mission_time_h"] <= end for p in plan["plans"])
    assert plan["mission_time_h"] < by_dv["mission_time_h"]
    assert by_dv["stats"]["mission_end_h"] is None          # the total-dv objective holds nothing


def test_the_mission_end_is_the_assignments_only_when_it_holds_and_never_past_the_scenarios():
    by_dv = scenario_from_dict(_raw())
    fast = scenario_from_dict(_raw(campaign={"objective": "duration"}))
    share = {"estimate_end_s": [36000.0, 72000.0], "complete": True, "holds": True}
    end = (72000.0 + campaign.END_MARGIN_S) / 3600.0
    assert campaign.mission_end_h(fast, share) == pytest.approx(end)
    assert campaign.mission_end_h(by_dv, share) is None                       # another objective: none
    assert campaign.mission_end_h(fast, dict(share, holds=False)) is None      # a leg or budget broken
    tight = fast.with_overrides(constraints={"mission_time_max_h": 12.0})
    assert campaign.mission_end_h(tight, share) == 12.0                         # the scenario's is earlier
    assert campaign.mission_end_h(tight, dict(share, holds=False)) == 12.0
    loose = fast.with_overrides(constraints={"mission_time_max_h": 100.0})
    assert campaign.mission_end_h(loose, share) == pytest.approx(end)
