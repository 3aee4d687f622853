"""The high-fidelity force model (msfi_core/astro/full.py, brahe) and plans re-targeted in it
(msfi_core/plans/hifi.py), against the project's own J2 and against a second integrator."""
import math

import numpy as np
import pytest

from msfi_core.astro import j2
from msfi_core.astro.full import Flight, ForceModel, Spacecraft
from msfi_core.astro.timescales import MissionClock
from msfi_core.plans import hifi

EPOCH = "2026-11-01T00:00:00Z"


def _circular(alt_km, inc_deg, raan_deg=15.0, u_deg=75.0):
    r = 6378.137 + alt_km
    v = math.sqrt(398600.4418 / r)
    i, o, u = (math.radians(x) for x in (inc_deg, raan_deg, u_deg))
    pos = np.array([math.cos(o) * math.cos(u) - math.sin(o) * math.sin(u) * math.cos(i),
                    math.sin(o) * math.cos(u) + math.cos(o) * math.sin(u) * math.cos(i), math.sin(u) * math.sin(i)])
    vel = np.array([-math.cos(o) * math.sin(u) - math.sin(o) * math.cos(u) * math.cos(i),
                    -math.sin(o) * math.sin(u) + math.cos(o) * math.cos(u) * math.cos(i), math.cos(u) * math.sin(i)])
    return np.concatenate([r * pos, v * vel])


@pytest.mark.parametrize("alt_km, inc_deg", [(600.0, 97.8), (410.0, 28.5), (1100.0, 70.0)])
def test_the_libraries_j2_field_flies_as_the_projects_own(alt_km, inc_deg):
    """brahe's J2-only field (its EGM2008 J2, GM and radius; its GCRF and pole) against astro/j2.py
    (its own constants, TEME's pole) over a day: within 20 m (measured 2 m at 600 km SSO)."""
    y0 = _circular(alt_km, inc_deg)
    flight = Flight(EPOCH, Spacecraft(500.0), ForceModel(zonal_j2=True, drag=False, srp=False, third_body=False))
    ours = np.concatenate([np.ravel(a) for a in j2.propagate(y0[:3], y0[3:], 86400.0, j2.pole_at(MissionClock.from_iso(EPOCH)))])
    theirs = flight.fly(0.0, y0, 86400.0)
    assert np.linalg.norm(theirs[:3] - ours[:3]) < 0.020, np.linalg.norm(theirs[:3] - ours[:3])
    # and the full model is a different world: drag, the field and the Sun and Moon move it by km
    full = Flight(EPOCH, Spacecraft(500.0)).fly(0.0, y0, 86400.0)
    assert np.linalg.norm(full[:3] - ours[:3]) > 0.5


def test_an_impulse_is_a_stop_a_kick_and_a_new_arc():
    y0 = _circular(500.0, 53.0)
    flight = Flight(EPOCH, Spacecraft(800.0))
    dv = np.array([0.001, -0.002, 0.0005])
    mid = flight.fly(0.0, y0, 1800.0)
    mid[3:] += dv
    assert np.allclose(flight.fly(0.0, y0, 5400.0, [(1800.0, dv)]), flight.fly(1800.0, mid, 5400.0), atol=1e-9)


@pytest.mark.parametrize("key, value, needle", [
    ("drag_area_m2", -1.0, "servicer.drag_area_m2 must be >= 0"),
    ("cd", 0.0, "servicer.cd must be > 0"),
    ("cr", float("nan"), "servicer.cr must be a finite number"),
    ("mass_kg", 0.0, "servicer.mass_kg must be > 0"),
])
def test_bad_physical_parameters_are_refused_by_name(key, value, needle):
    with pytest.raises(ValueError, match=needle.replace(".", r"\.")):
        Flight(EPOCH, Spacecraft(**{"mass_kg": 500.0, key: value}))


def test_a_leg_retargeted_in_the_full_model_hits_its_aim_when_the_truth_flies_it(tle_demo_beam_plan):
    """The TLE demo's j2 plan (targets 1-3, standoff 2 km): flown leg by leg in the full model its
    first flybys land kilometres from their aim points; re-targeted there, the truth (another
    integrator at tighter tolerances) puts each within 0.2 km of its aim and at the standoff from
    its target, outside the keep-out."""
    sc, plan = tle_demo_beam_plan
    legs = hifi.legs_of(plan)[:2]
    y0 = np.concatenate([sc.servicer.r0, sc.servicer.v0])
    craft = Spacecraft(mass_kg=sc.servicer.mass_kg)
    truth = Flight(sc.epoch, craft, truth=True)
    before = hifi.fly_leg_by_leg(truth, y0, legs)
    assert before.miss_aim_km.max() > 1.0, before.miss_aim_km          # the problem this solves
    fixed = hifi.retarget(Flight(sc.epoch, craft), y0, legs, sc.pole())
    assert fixed.flown.miss_aim_km.max() < 1e-3 and max(fixed.iterations) <= 4, (fixed.flown.miss_aim_km,
                                                                                fixed.iterations)
    after = hifi.fly_open_loop(truth, y0, legs, fixed.dvs)
    standoff, keep_out = sc.flyby.standoff_km, sc.safety.keep_out_km
    assert after.miss_aim_km.max() < 0.2, after.miss_aim_km
    assert np.all(np.abs(after.miss_target_km - standoff) < 0.1 * standoff), after.miss_target_km
    assert after.miss_target_km.min() > keep_out


@pytest.fixture(scope="module")
def full_plan():
    """(scenario, plan): the TLE demo's targets 1-3 by the decomposition search, seed 1, in the full
    model (the J2 correction, then every leg re-solved there), verified."""
    import warnings

    from msfi_core.model.scenario import builtin_scenario
    from msfi_core.pipeline import optimize
    warnings.filterwarnings("ignore", message=".*dubious year.*")
    sc = builtin_scenario("tle_demo").with_overrides(target_ids=["1", "2", "3"], optimizer=dict(algorithm="beam"),
                                                     dynamics={"model": "full"})
    return sc, optimize(sc, seed=1)[0]


def test_a_plan_made_in_the_full_model_is_verified_there_and_flies_to_its_aims(full_plan):
    """The plan is feasible and verified in the full model (brahe at the verifier's own tolerances);
    flown leg by leg by the truth (another integrator), every flyby is within 0.2 km of its aim
    point and at the standoff from its target, outside the keep-out. Its J2 solution, which the
    pipeline answered before, lands kilometres off in the same truth."""
    sc, plan = full_plan
    assert plan["feasible"] and plan["verification"]["ok"], plan["verification"]["failures"]
    assert plan["dynamics"]["model"] == plan["verification"]["model"] == "full"
    assert plan["verification"]["max_miss_km"] < 0.1
    assert "RKF78, abs 1e-08 m" in plan["verification"]["method"]
    y0 = np.concatenate([sc.servicer.r0, sc.servicer.v0])
    truth = Flight(sc.epoch, Spacecraft(mass_kg=sc.servicer.mass_kg), truth=True)
    flown = hifi.fly_leg_by_leg(truth, y0, hifi.legs_of(plan))
    assert flown.miss_aim_km.max() < 0.2, flown.miss_aim_km
    standoff = sc.flyby.standoff_km
    assert np.all(np.abs(flown.miss_target_km - standoff) < 0.1 * standoff), flown.miss_target_km
    assert flown.miss_target_km.min() > sc.safety.keep_out_km
    as_j2 = [dict(leg, impulses=[dict(i, dv_m_s=dv) for i, dv in zip(leg["impulses"], leg["j2"]["dv_m_s"])],
                  flyby=dict(leg["flyby"], r_km=leg["j2"]["r_km"], v_servicer_km_s=leg["j2"]["v_servicer_km_s"]))
             for leg in plan["legs"]]
    before = hifi.fly_leg_by_leg(truth, y0, hifi.legs_of(dict(plan, legs=as_j2)))
    assert before.miss_aim_km.max() > 1.0, before.miss_aim_km
    # the total is the re-solved impulses', beside the J2 plan's
    total = sum(float(np.linalg.norm(i["dv_m_s"])) for leg in plan["legs"] for i in leg["impulses"])
    assert plan["total_dv_m_s"] == pytest.approx(total, rel=1e-12)
    assert plan["dynamics"]["refined"]["j2_total_dv_m_s"] == pytest.approx(
        sum(float(np.linalg.norm(dv)) for leg in plan["legs"] for dv in leg["j2"]["dv_m_s"]), rel=1e-9)


def test_a_full_plan_carries_what_flies_it_again(full_plan, tmp_path):
    """The plan states the servicer's physical parameters, the force model and the standoff; `msfi
    verify` on a scenario that leaves the model null re-flies it in its own model with them; a plan
    whose stated parameter differs from the scenario's fails naming the key."""
    from msfi_core.cli import main
    from msfi_core.plans.plan import load_plan, write_plan
    from msfi_core.plans.verify import as_planned, verify_plan
    sc, plan = full_plan
    assert {k: plan["servicer"][k] for k in ("drag_area_m2", "cd", "srp_area_m2", "cr")} == \
        {"drag_area_m2": 2.0, "cd": 2.2, "srp_area_m2": 2.0, "cr": 1.3}
    fm = plan["dynamics"]["force_model"]
    assert (fm["gravity"], fm["gravity_degree"], fm["gravity_order"], fm["atmosphere"]) == \
        ("EGM2008", 40, 40, "Harris-Priester")
    assert plan["flyby"] == {"standoff_km": 2.0}
    path = tmp_path / "plan.json"
    write_plan(plan, path)
    assert main(["verify", "tle_demo", str(path)]) == 0
    # a plan stating another drag coefficient: as planned, the verifier flies it with that one (and the
    # plan, made with 2.2, misses); against the scenario's 2.2 it fails naming the key
    other = load_plan(path)
    other["servicer"]["cd"] = 3.0
    rep = verify_plan(sc, other)
    assert not rep["ok"] and any("servicer.cd is 3.0, the scenario's 2.2" in f for f in rep["failures"]), rep["failures"]
    assert as_planned(sc.with_overrides(dynamics={"model": None}), other).servicer.cd == 3.0


@pytest.mark.parametrize("key, value, needle", [
    ("drag_area_m2", -1.0, "servicer.drag_area_m2"),
    ("cd", 0.0, "servicer.cd"),
    ("cr", float("nan"), "servicer.cr"),
    ("srp_area_m2", "big", "servicer.srp_area_m2"),
])
def test_a_scenario_with_a_bad_physical_parameter_is_refused_naming_the_key(key, value, needle):
    import json

    from msfi_core.model.scenario import DATA, ScenarioError, load_scenario
    raw = json.loads((DATA / "tle_demo.json").read_text())
    raw["servicer"][key] = value
    with pytest.raises(ScenarioError, match=needle.replace(".", r"\.")):
        load_scenario(raw)


def test_element_targets_are_refused_in_the_full_model():
    from msfi_core.model.scenario import builtin_scenario
    sc = builtin_scenario("paper_example1").with_overrides(dynamics={"model": "full"})
    with pytest.raises(ValueError, match="full dynamics model moves TLE targets"):
        sc.build_targets()


def test_a_leg_whose_velocity_cannot_be_held_is_re_solved_on_its_position():
    """Both impulses at the same time: the six equations (position and flyby velocity) are singular;
    the re-solution takes least-squares steps and, not converging on both, reaches the aim on the
    position alone instead of stopping the answer (a singular solve once did)."""
    y0 = _circular(500.0, 53.0)
    flight = Flight(EPOCH, Spacecraft(800.0))
    dv = np.array([0.002, -0.001, 0.0005, 0.0, 0.0, 0.0])
    end = flight.fly(0.0, y0, 5400.0, [(600.0, dv[:3]), (600.0, dv[3:])])
    aim = end[:3] + np.array([0.5, -0.3, 0.2])          # a kilometre off: something to solve
    leg = hifi.Leg((0.0, 600.0, 600.0, 5400.0), dv, aim, end[3:] + 1e-3, end[:3], aim)
    out = hifi.retarget(flight, y0, [leg], j2.pole_at(MissionClock.from_iso(EPOCH)), hold_velocity=True)
    assert out.flown.miss_aim_km[0] < 1e-3, out.flown.miss_aim_km


def test_a_leg_is_re_solved_on_its_position_unless_that_breaks_a_bound(tle_demo_beam_plan):
    """Each leg is re-solved to its aim point by the least change of its impulses; a leg whose
    bounds that breaks is re-solved at its planned flyby velocity instead (retarget's accept,
    hifi.bounds_hold). The position alone changes the impulses less than the held velocity does."""
    sc, plan = tle_demo_beam_plan
    legs, ids = hifi.legs_of(plan)[:2], plan["sequence"][:2]
    y0 = np.concatenate([sc.servicer.r0, sc.servicer.v0])
    flight = Flight(sc.epoch, Spacecraft(mass_kg=sc.servicer.mass_kg))
    accept = hifi.bounds_hold(sc, legs, ids)
    free = hifi.retarget(flight, y0, legs, sc.pole(), accept=accept)
    held = hifi.retarget(flight, y0, legs, sc.pole(), hold_velocity=True)
    assert free.held == [False, False] and held.held == [True, True]
    assert free.flown.miss_aim_km.max() < 1e-3 and held.flown.miss_aim_km.max() < 1e-3

    def change(done):
        return sum(float(np.linalg.norm(x - lg.dv)) for x, lg in zip(done.dvs, legs))
    assert change(free) < change(held), (change(free), change(held))
    # the free legs hold their bounds; with the relative-speed bound under the first leg's value they
    # do not, and that leg alone is then flown at its planned flyby velocity
    assert accept(0, free.dvs[0], free.flown.end[0], free.after[0])
    v_t = next(t for t in sc.build_targets([ids[0]])).states(np.array([legs[0].times[3]]))[1][0]
    rel = float(np.linalg.norm(free.flown.end[0][3:] - v_t))
    tight = sc.with_overrides(constraints={"rel_vel_max_km_s": rel - 1e-4})
    assert not hifi.bounds_hold(tight, legs, ids)(0, free.dvs[0], free.flown.end[0], free.after[0])
    mixed = hifi.retarget(flight, y0, legs, sc.pole(), accept=lambda k, *_: k != 0)
    assert mixed.held == [True, False]
    assert np.linalg.norm(mixed.flown.end[0][3:] - legs[0].v_flyby) < hifi.HOLD_V_KM_S


def test_a_full_plans_missed_burn_drifts_are_flown_in_the_full_model(full_plan):
    """The plan's own mission screens are the full model's (its safety.model), not the J2 stage's:
    with a keep-out of 50 km (standoff 100 km) its drift report finds the same approaches as the
    verifier's drifts (another integrator of the same forces) to 10 m, where the same pre-impulse
    states drifting in J2 pass kilometres off (measured: 1.1-1.7 km)."""
    import copy

    from msfi_core.plans.safety import drift_report
    from msfi_core.plans.verify import verify_plan
    sc, plan = full_plan
    assert plan["safety"]["model"] == "full"
    assert plan["safety"]["missed_burn"]["impulses"] == 2 * len(plan["legs"])
    wide = sc.with_overrides(safety={"keep_out_km": 50.0}, flyby={"standoff_km": 100.0})
    mine = drift_report(wide, plan)["approaches"]
    theirs = verify_plan(wide, plan)["missed_burn"]["approaches"]
    as_j2 = copy.deepcopy(plan)
    as_j2["dynamics"]["model"] = "j2"
    in_j2 = drift_report(wide, as_j2)["approaches"]
    assert mine and len(mine) == len(theirs) == len(in_j2)

    def key(a):
        return a["leg"], a["impulse"], a.get("object_id", a.get("target"))
    for a, b, c in zip(mine, theirs, in_j2):
        assert key(a) == key(b) == key(c) and abs(a["t_s"] - b["t_s"]) < 2.0
        assert abs(a["miss_km"] - b["distance_km"]) < 0.01, (a, b)
    assert max(abs(a["miss_km"] - c["miss_km"]) for a, c in zip(mine, in_j2)) > 0.5


def test_a_refined_plan_that_fails_a_screen_gives_way_to_the_next_feasible_j2_plan(tle_demo_beam_plan, monkeypatch):
    """Where the chosen J2 plan, re-solved and screened in the full model, breaks a screen (here a
    missed-burn drift planted in it), the next feasible J2 plan is re-solved and screened and kept;
    dynamics.refined.tried lists both. Without another, the first is answered with its violation."""
    import copy

    from msfi_core import pipeline
    from msfi_core.search.runs import Runs
    sc, j2_plan = tle_demo_beam_plan
    sc = sc.with_overrides(dynamics={"model": "full"})
    first, other = copy.deepcopy(j2_plan), copy.deepcopy(j2_plan)
    other["stats"]["marker"] = "the other"
    real = pipeline.add_drift

    def planted(scenario, plan):
        real(scenario, plan)
        if "marker" not in plan["stats"]:
            plan["violations"].append({"leg": 1, "constraint": "missed_burn", "value": 0.5, "limit": 1.0,
                                       "target": plan["sequence"][0], "impulse": 1, "after": "missed-burn drift"})
            plan["feasible"] = False
    monkeypatch.setattr(pipeline, "add_drift", planted)
    call = pipeline._Call(sc, "beam", "repair", [1], Runs(count=1), None, None)
    out = pipeline._refined(call, first, [("search", first), ("alternative 1", other)], deadline=None)
    assert out["feasible"] and out["stats"]["marker"] == "the other"
    assert out["dynamics"]["model"] == "full" and out["safety"]["model"] == "full"
    tried = out["dynamics"]["refined"]["tried"]
    assert [(t["source"], t["feasible"], t["chosen"], t["broken"]) for t in tried] == \
        [("chosen", False, False, ["missed_burn"]), ("alternative 1", True, True, [])]
    alone = pipeline._refined(call, first, [("search", first)], deadline=None)
    assert not alone["feasible"] and [v["constraint"] for v in alone["violations"]] == ["missed_burn"]
    assert [t["chosen"] for t in alone["dynamics"]["refined"]["tried"]] == [True]


@pytest.mark.parametrize("model", ["full", "j2"])
def test_the_states_before_the_impulses_are_the_ends_of_the_screens_coasts(full_plan, model):
    """pre_impulse_states from the coasts a screen flew (step_s) equals the states flown impulse by
    impulse: the same flights, once."""
    import copy

    from msfi_core.plans.trajectory import pre_impulse_states
    _, plan = full_plan
    plan = copy.deepcopy(plan)
    plan["dynamics"]["model"] = model
    sv = plan["servicer"]
    direct = pre_impulse_states(sv["r_km"], sv["v_km_s"], plan)
    of_arcs = pre_impulse_states(sv["r_km"], sv["v_km_s"], plan, step_s=120.0)
    assert [a[:3] for a in direct] == [b[:3] for b in of_arcs] and len(direct) == 2 * len(plan["legs"])
    for a, b in zip(direct, of_arcs):
        assert np.allclose(a[3], b[3], rtol=0, atol=1e-6) and np.allclose(a[4], b[4], rtol=0, atol=1e-9)


def test_flights_flown_together_are_the_flights_flown_alone():
    """Flight.dense_many (every flight between two consecutive job times carried by one brahe call
    on every core) gives each job's end and dense states within a metre of its own dense flight
    (the stops change the step sequence: 0.25 m measured over a day), and a backward job alone."""
    y0 = _circular(420.0, 51.6)
    flight = Flight(EPOCH, Spacecraft(800.0))
    jobs = [(2500.0 * i, y0 + np.array([i, 0.0, 0.0, 0.0, 1e-4 * i, 0.0]), 2500.0 * i + 43200.0 + 900.0 * i)
            for i in range(5)] + [(4000.0, y0, 500.0)]
    together = flight.dense_many(jobs)
    for (t0, y, t1), (end, states) in zip(jobs, together):
        end_alone, states_alone = flight.dense(t0, y, t1)
        assert np.abs(end - end_alone)[:3].max() < 1e-3 and np.abs(end - end_alone)[3:].max() < 1e-6
        ts = np.linspace(min(t0, t1), max(t0, t1), 40)
        assert np.abs(states(ts)[0] - states_alone(ts)[0]).max() < 1e-3


def test_a_missed_burn_drift_broken_in_the_full_model_is_mended_at_the_j2_velocity(tle_demo_beam_plan, monkeypatch):
    """Where the re-solved plan's drift after leg 3's first impulse comes inside the keep-out (planted
    here while leg 2 is re-solved on its position alone), the same J2 plan is re-solved again with
    leg 2 at its J2 flyby velocity first (the state before leg 3's first impulse is where leg 2 left
    the servicer), leg 1 kept as it was solved; that plan is answered, and refined.tried says so."""
    import copy

    from msfi_core import pipeline
    from msfi_core.search.runs import Runs
    sc, j2_plan = tle_demo_beam_plan
    sc = sc.with_overrides(dynamics={"model": "full"})
    real = pipeline.add_drift

    def planted(scenario, plan):
        real(scenario, plan)
        if not plan["legs"][1]["refinement"]["velocity_held"]:
            plan["violations"].append({"leg": 3, "constraint": "missed_burn", "value": 0.5, "limit": 1.0,
                                       "target": plan["sequence"][2], "impulse": 1, "after": "missed-burn drift"})
            plan["feasible"] = False
    monkeypatch.setattr(pipeline, "add_drift", planted)
    real_refine, solved = pipeline.refine, []

    def recorded(*args, **kwargs):
        got = real_refine(*args, **kwargs)
        solved.append(got[1])
        return got
    monkeypatch.setattr(pipeline, "refine", recorded)
    call = pipeline._Call(sc, "beam", "repair", [1], Runs(count=1), None, None)
    first = copy.deepcopy(j2_plan)
    out = pipeline._refined(call, first, [("search", first)], deadline=None)
    tried = out["dynamics"]["refined"]["tried"]
    assert [(t["source"], t["held_first"], t["feasible"], t["chosen"]) for t in tried] == \
        [("chosen", [], False, False), ("chosen", [2], True, True)]
    assert out["feasible"] and [leg["refinement"]["velocity_held"] for leg in out["legs"]][:2] == [False, True]
    # leg 1 as the first re-solution solved it (its time copied, not measured again); legs 2 and 3 again
    assert len(solved) == 2 and solved[1].seconds[0] == solved[0].seconds[0]
    assert np.array_equal(solved[1].dvs[0], solved[0].dvs[0])
    assert solved[1].seconds[1:] != solved[0].seconds[1:]
    # the drift's legs: the leg before for a first impulse, that one and the leg itself for a second
    bad = {"violations": [{"constraint": "missed_burn", "leg": 3, "impulse": 1},
                          {"constraint": "missed_burn", "leg": 5, "impulse": 2},
                          {"constraint": "missed_burn", "leg": 1, "impulse": 1}, {"constraint": "asl", "leg": 7}]}
    assert pipeline._held_for_drift(bad) == {1, 3, 4}


def _counting_full_flights(monkeypatch):
    """A list that hifi._fly appends to on each flight of the full model (not the J2 guide's)."""
    flown = []
    plain = hifi._fly

    def counted(flight, *args, **kwargs):
        if isinstance(flight, Flight):
            flown.append(1)
        return plain(flight, *args, **kwargs)
    monkeypatch.setattr(hifi, "_fly", counted)
    return flown


def test_a_leg_led_by_the_j2_models_own_solution_needs_fewer_full_model_flights(full_plan, monkeypatch):
    """A leg of the full plan re-solved from its start moved 0.3 km and 3 m/s (a re-target after a
    flyby's last correction burn): led by the J2 model's own change of its solution (hifi.Guide),
    one or two flights of the full model reach the aim point to a metre; from the planned impulses
    on the J2 Jacobian alone it takes more; both answers are the same impulses to 5 cm/s (the aim
    point alone is three equations in six components: each answer is the least change of its own
    iterates, 1.6 cm/s apart measured), their total dv to 1 cm/s."""
    from msfi_core.astro import dynamics
    sc, plan = full_plan
    pole = sc.pole()
    legs = hifi.legs_of(plan)
    start = np.concatenate([legs[0].r_flyby, legs[0].v_flyby])
    y = start + np.array([0.2, -0.2, 0.1, 0.002, -0.002, 0.001])
    flight = dynamics.of_plan(plan).leg_flight(pole)
    guide = hifi.Guide(dynamics.J2.leg_flight(pole), (start,), pole)
    flown = _counting_full_flights(monkeypatch)
    led = hifi.solve_leg(flight, y, legs[1], pole, (1e-3, hifi.HOLD_V_KM_S), 12, first=guide.first(0, y, legs[1]))
    n_led = len(flown)
    flown.clear()
    plain = hifi.solve_leg(flight, y, legs[1], pole, (1e-3, hifi.HOLD_V_KM_S), 12)
    assert led[0] < 1e-3 and plain[0] < 1e-3, (led[0], plain[0])
    assert n_led <= 2 < len(flown), (n_led, len(flown))
    assert np.abs(led[1] - plain[1]).max() < 5e-5, led[1] - plain[1]

    def total(x):
        return float(np.linalg.norm(x[:3]) + np.linalg.norm(x[3:]))
    assert abs(total(led[1]) - total(plain[1])) < 1e-5, (total(led[1]), total(plain[1]))


def test_a_flight_with_marks_gives_the_states_at_them(full_plan):
    """hifi._fly with marks: each mark is the state of the flight at its time (a flight stopped
    there), and the flyby state is the unmarked flight's (within the restart's centimetre)."""
    from msfi_core.astro import dynamics
    sc, plan = full_plan
    lg = hifi.legs_of(plan)[1]
    start = np.concatenate([hifi.legs_of(plan)[0].r_flyby, hifi.legs_of(plan)[0].v_flyby])
    flight = dynamics.of_plan(plan).leg_flight(sc.pole())
    t0, t1, t2, te = lg.times
    marks = dict.fromkeys([0.5 * (t1 + t2), te - 3600.0])
    after = []
    end = hifi._fly(flight, start, lg, None, after, marks)
    assert np.abs(end - hifi._fly(flight, start, lg))[:3].max() < 1e-4
    assert len(after) == 2
    for t, state in marks.items():
        burns = [(t1, lg.dv[:3])] + ([(t2, lg.dv[3:])] if t2 < t else [])
        alone = flight.fly(t0, start, t, burns)
        assert np.abs(state - alone)[:3].max() < 1e-4, (t, state - alone)


def test_a_monte_carlo_runs_solutions_are_led_by_the_j2_model(full_plan, monkeypatch):
    """A Monte Carlo run of the full plan (default errors, a correction burn midway and 1 h before
    each flyby): each re-target and each burn is led by the J2 model's own change of its solution
    from the solution before it (the plan's leg; the re-target's state at the burn's time), so it
    takes about one flight of the plan's model (at most 1.5 a solution here); unled, the same run
    takes more (measured 10 flights for 9 solutions led, 18 unled), and executes the same dv to 2 %
    (0.8 % apart measured: each solution stops within a tenth of its estimate's error, SOLVE_SHARE)."""
    from msfi_core.model.errors import Errors
    from msfi_core.plans import montecarlo as mc
    sc, plan = full_plan
    ctx = mc.context(sc, plan, Errors(tcm_lead_h=(1.0,), tcm_midcourse=True))
    runner = mc._Runner(ctx)
    flown = _counting_full_flights(monkeypatch)
    led = mc.fly_run(ctx, 7, runner)
    n_led = len(flown)
    solutions = len(plan["legs"]) + sum(len(leg.get("tcm", {}).get("burns", [])) for leg in led["legs"])
    flown.clear()
    runner.j2 = None
    plain = mc.fly_run(ctx, 7, runner)
    assert n_led <= 1.5 * solutions < len(flown), (n_led, solutions, len(flown))
    assert abs(led["dv_executed_m_s"] / plain["dv_executed_m_s"] - 1.0) < 0.02, (led["dv_executed_m_s"],
                                                                                 plain["dv_executed_m_s"])
