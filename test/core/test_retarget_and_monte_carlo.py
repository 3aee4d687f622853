"""Operations: re-targeting a plan from a measured state (msfi_core/plans/retarget.py) and the Monte
Carlo of a plan flown with errors (msfi_core/plans/montecarlo.py)."""
import json
import math

import numpy as np
import pytest

from msfi_core.astro import dynamics
from msfi_core.astro.full import CORRECTION, TRUTH, Flight, force_model_of, spacecraft_of
from msfi_core.astro.timescales import MissionClock
from msfi_core.model.errors import ERRORS, Errors
from msfi_core.plans import montecarlo as mc
from msfi_core.plans.hifi import Leg
from msfi_core.plans.retarget import RetargetError, retarget_plan, scenario_of


@pytest.fixture(scope="module")
def j2_plan(tle_demo_beam_plan):
    sc, plan = tle_demo_beam_plan
    assert plan["feasible"] and len(plan["legs"]) == 3 and plan["dynamics"]["model"] == "j2"
    return sc, plan


def _after_flyby(sc, plan, k, dt_s=0.0, dr=(0.0, 0.0, 0.0), dv=(0.0, 0.0, 0.0)):
    """The servicer dt_s after leg k's flyby (0-based), flown in the plan's model from its flyby state
    moved by dr (km), dv (km/s); (r, v, UTC)."""
    leg = plan["legs"][k]
    t_e = float(leg["flyby_s"])
    r = np.asarray(leg["flyby"]["r_km"], float) + dr
    v = np.asarray(leg["flyby"]["v_servicer_km_s"], float) + dv
    if dt_s:
        r, v = dynamics.of_plan(plan).propagate(r, v, dt_s, sc.pole(), t0=t_e)
    return np.ravel(r), np.ravel(v), MissionClock.from_iso(plan["epoch"]).iso(t_e + dt_s, 6)


def test_a_retarget_from_the_plans_own_state_is_the_plan_itself(j2_plan):
    """From the plan's own state at its first flyby the re-targeted plan is the rest of the plan: the
    same order, flyby times (UTC), impulses (within 1 mm/s); the mass is what the first leg left."""
    sc, plan = j2_plan
    r, v, utc = _after_flyby(sc, plan, 0)
    new = retarget_plan(sc, plan, r, v, utc)
    assert new["feasible"] and new["verification"]["ok"], (new["violations"], new["verification"]["failures"])
    assert new["sequence"] == plan["sequence"][1:]
    assert new["epoch"].startswith(utc[:19])
    old_clock, new_clock = MissionClock.from_iso(plan["epoch"]), MissionClock.from_iso(new["epoch"])
    for a, b in zip(new["legs"], plan["legs"][1:]):
        assert new_clock.iso(a["flyby_s"], 3) == old_clock.iso(b["flyby_s"], 3)
        for ia, ib in zip(a["impulses"], b["impulses"]):
            assert np.linalg.norm(np.subtract(ia["dv_m_s"], ib["dv_m_s"])) < 1e-3
    sv = sc.servicer
    used = sum(np.linalg.norm(i["dv_m_s"]) for i in plan["legs"][0]["impulses"])
    assert new["servicer"]["mass_kg"] == pytest.approx(sv.mass_kg * math.exp(-used / (sv.isp_s * sv.g0_m_s2)), rel=1e-12)
    assert new["retarget"]["first_leg"] == 2 and new["retarget"]["legs_flown"] == 1


def test_a_retarget_from_an_off_state_hits_the_aims_and_verifies(j2_plan):
    """From a state 0.3 km and 0.3 m/s off, a minute after the first flyby: the first impulse moved to
    the initial slide after the new start, every flyby at its aim (the verifier's independent DOP853
    within a centimetre), every check run, the dv changed by the off state."""
    sc, plan = j2_plan
    r, v, utc = _after_flyby(sc, plan, 0, 60.0, dr=(0.2, -0.2, 0.1), dv=(2e-4, -2e-4, 1e-4))
    new = retarget_plan(sc, plan, r, v, utc)
    assert new["feasible"] and new["verification"]["ok"], (new["violations"], new["verification"]["failures"])
    assert new["verification"]["max_miss_km"] < 1e-4
    assert new["legs"][0]["t_start_s"] == 0.0
    t1 = new["legs"][0]["impulses"][0]["t_s"]
    moved = new["retarget"]["moved_impulses"]
    assert t1 >= sc.constraints.initial_slide_s - 1e-6
    clock = MissionClock.from_iso(new["epoch"])
    assert new["legs"][0]["impulses"][0]["utc"] == clock.iso(t1)
    assert bool(moved) == (plan["legs"][1]["impulses"][0]["t_s"] - plan["legs"][0]["flyby_s"] - 60.0
                           < sc.constraints.initial_slide_s)
    assert abs(new["total_dv_m_s"] - new["retarget"]["previous_remaining_dv_m_s"]) > 0.01
    assert sorted(new["safety"]["screened"]) == sorted(new["sequence"]) and new["safety"]["missed_burn"]["impulses"] == 4
    # the re-targeted plan holds its start: its state is the measured one
    assert np.allclose(new["servicer"]["r_km"], r) and np.allclose(new["servicer"]["v_km_s"], v)


def test_a_retargeted_plan_is_checked_by_msfi_verify_and_retargeted_again(j2_plan, tmp_path):
    """`msfi retarget` with a state file writes the plan; `msfi verify` checks it on the scenario it
    was made on; re-targeting it again after its own first flyby works from it."""
    from msfi_core.cli import main
    from msfi_core.plans.plan import load_plan, write_plan
    sc, plan = j2_plan
    write_plan(plan, tmp_path / "plan.json")
    r, v, utc = _after_flyby(sc, plan, 0, 30.0, dr=(0.1, 0.0, 0.0))
    (tmp_path / "state.json").write_text(json.dumps({"epoch": utc, "r_km": list(r), "v_km_s": list(v)}))
    assert main(["retarget", str(tmp_path / "plan.json"), "--state", str(tmp_path / "state.json"),
                 "-o", str(tmp_path / "new.json")]) == 0
    assert main(["verify", "tle_demo", str(tmp_path / "new.json")]) == 0
    new = load_plan(tmp_path / "new.json")
    r2, v2, utc2 = _after_flyby(sc, new, 0)
    again = retarget_plan(sc, new, r2, v2, utc2)
    assert again["feasible"] and again["verification"]["ok"] and again["sequence"] == plan["sequence"][2:]
    assert again["servicer"]["mass_kg"] < new["servicer"]["mass_kg"]
    assert scenario_of(sc, again).epoch == again["epoch"]


@pytest.mark.parametrize("case, needle", [
    ("between", "between leg 2's impulses"),
    ("after", "no leg of the plan is left"),
    ("before", "before the plan's epoch"),
    ("not an orbit", "not an Earth orbit"),
    ("bad epoch", "not an ISO 8601 UTC time"),
])
def test_a_retarget_that_cannot_be_made_says_why(j2_plan, case, needle):
    sc, plan = j2_plan
    clock = MissionClock.from_iso(plan["epoch"])
    leg2 = plan["legs"][1]
    r, v = np.asarray(leg2["flyby"]["r_km"]), np.asarray(leg2["flyby"]["v_servicer_km_s"])
    t = {"between": 0.5 * sum(i["t_s"] for i in leg2["impulses"]), "after": plan["legs"][-1]["flyby_s"] + 10.0,
         "before": -100.0, "not an orbit": 0.0, "bad epoch": 0.0}[case]
    utc = "yesterday" if case == "bad epoch" else clock.iso(t, 3)
    if case == "not an orbit":
        r = r / 10.0
    with pytest.raises(RetargetError, match=needle):
        retarget_plan(sc, plan, r, v, utc)


def test_the_cli_refuses_a_bad_state_in_one_line(j2_plan, tmp_path, capsys):
    from msfi_core.cli import main
    from msfi_core.plans.plan import write_plan
    sc, plan = j2_plan
    write_plan(plan, tmp_path / "plan.json")
    assert main(["retarget", str(tmp_path / "plan.json"), "--state", "1,2,3", "-o", str(tmp_path / "x.json")]) == 2
    assert main(["retarget", str(tmp_path / "plan.json"), "--state=7000,0,0,0,7.5,0", "-o",
                 str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "--state" in err and "--epoch UTC" in err
    assert not (tmp_path / "x.json").exists()


# ------------------------------------------------------------------------------------------------
# the Monte Carlo

def test_an_executed_burn_has_the_sampled_magnitude_and_pointing_error():
    rng = np.random.default_rng(5)
    dv = np.array([0.01, -0.02, 0.005])
    for _ in range(50):
        g, (scale, angle, axis) = mc._executed(dv, rng, Errors(magnitude_sigma=0.05, pointing_sigma_deg=3.0))
        assert np.linalg.norm(g) == pytest.approx(abs(scale) * np.linalg.norm(dv), rel=1e-12)
        cos = float(g @ dv) / (np.linalg.norm(g) * np.linalg.norm(dv)) * math.copysign(1.0, scale)
        assert math.degrees(math.acos(min(1.0, cos))) == pytest.approx(abs(angle), abs=1e-6)
        assert abs(np.dot(axis, dv)) < 1e-12
    exact, _ = mc._executed(dv, rng, Errors(magnitude_sigma=0.0, pointing_sigma_deg=0.0))
    assert np.array_equal(exact, dv)


def test_correction_burn_times_keep_their_spacing():
    lg = Leg((0.0, 300.0, 80000.0, 80300.0), np.zeros(6), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    times, skipped = mc._Runner.tcm_times(lg, Errors(tcm_lead_h=1.0), 300.0)
    assert times == [80300.0 - 3600.0] and not skipped
    # within the spacing of the second impulse: moved before it
    times, _ = mc._Runner.tcm_times(lg, Errors(tcm_lead_h=0.1), 300.0)
    assert times == [80000.0 - 300.0]
    times, _ = mc._Runner.tcm_times(lg, Errors(tcm_lead_h=1.0, tcm_midcourse=True), 300.0)
    assert times == [40150.0, 80300.0 - 3600.0]
    times, _ = mc._Runner.tcm_times(lg, Errors(tcm_lead_h=(0.3, 2.0), tcm_midcourse=True), 300.0)
    assert times == [40150.0, 80300.0 - 7200.0, 80300.0 - 1080.0]            # in time order
    times, _ = mc._Runner.tcm_times(lg, Errors(tcm_lead_h=0.01), 300.0)
    assert times == [80000.0 - 300.0]
    # a lead within the spacing of the second impulse, with room before the flyby: moved after it,
    # where it corrects that impulse's execution error (the midcourse burn stays before it)
    late = Leg((0.0, 300.0, 80000.0, 80624.0), np.zeros(6), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    times, skipped = mc._Runner.tcm_times(late, Errors(tcm_lead_h=(1.0, 0.2), tcm_midcourse=True), 300.0)
    assert times == [40150.0, 80624.0 - 3600.0, 80000.0 + 300.0] and not skipped
    close = Leg((0.0, 300.0, 500.0, 40000.0), np.zeros(6), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    times, _ = mc._Runner.tcm_times(close, Errors(tcm_midcourse=True), 300.0)
    assert times == []                       # midway (400 s) is within the spacing of both impulses
    short = Leg((0.0, 300.0, 500.0, 1000.0), np.zeros(6), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    times, skipped = mc._Runner.tcm_times(short, Errors(tcm_lead_h=0.2, tcm_midcourse=True), 300.0)
    assert times == [] and len(skipped) == 2 and all("no room" in x for x in skipped)


def test_the_error_settings_are_checked_by_name():
    assert Errors.of({"tcm_lead_h": 2}) == Errors(tcm_lead_h=2.0) == Errors(tcm_lead_h=(2.0,))
    assert Errors.of({"tcm_lead_h": [0.5, 2, 0]}).tcm_lead_h == (2.0, 0.5)
    with pytest.raises(ValueError, match="simulate.tcm_lead_h"):
        Errors.of({"tcm_lead_h": [1.0, 99.0]})
    with pytest.raises(ValueError, match="simulate.density_sigma"):
        Errors.of({"density_sigma": -0.1})
    with pytest.raises(ValueError, match="unknown error setting"):
        Errors.of({"wind": 1.0})
    assert [r.key for r in ERRORS] == list(Errors.__dataclass_fields__)


def test_a_run_records_what_flies_it_again(j2_plan):
    """A run is its seed's (the same seed, the same run) and records its errors and executed
    impulses: flown again from them, each flyby's closest approach comes within 1 m by the runs'
    integrator, and the first within 0.05 km by another (DP54 at the truth's tolerances, not RKF78)."""
    sc, plan = j2_plan
    ctx = mc.context(sc, plan, Errors(tcm_lead_h=1.0))
    run = mc.fly_run(ctx, 7)
    assert run == dict(mc.fly_run(ctx, 7), seconds=run["seconds"])
    assert mc.fly_run(ctx, 8)["legs"][0]["closest_km"] != run["legs"][0]["closest_km"]
    craft = spacecraft_of(plan["servicer"])
    from dataclasses import replace
    y = np.concatenate([plan["servicer"]["r_km"], plan["servicer"]["v_km_s"]]).astype(float)
    runner = mc._Runner(ctx)
    y_same = y.copy()
    for leg, row in zip(plan["legs"], run["legs"]):
        assert row["errors"]["burns"] and "nav_km_km_s" in row["errors"]
        c = replace(craft, mass_kg=row["mass_kg"], drag_area_m2=craft.drag_area_m2 * row["errors"]["density_factor"])
        burns = [(i["t_s"], np.asarray(i["dv_km_s"])) for i in row["impulses"]]
        t0, te = float(leg["t_start_s"]), float(leg["flyby_s"])
        same = Flight(plan["epoch"], c, force_model_of({}), integrator=CORRECTION)
        y_same = same.fly(t0, y_same, te, burns)
        assert abs(runner.approach(same, y_same, te, leg["target"])[0] - row["closest_km"]) < 1e-3
        if leg is plan["legs"][0]:                    # the other integrator on the first leg (its time)
            flight = Flight(plan["epoch"], c, force_model_of({}), integrator=TRUTH)
            dist, _ = runner.approach(flight, flight.fly(t0, y, te, burns), te, leg["target"])
            assert abs(dist - row["closest_km"]) < 0.05, (dist, row["closest_km"])


def test_simulate_summarises_and_the_cli_writes_and_draws_it(j2_plan, tmp_path):
    from msfi_core.cli import main
    from msfi_core.plans.plan import write_plan
    sc, plan = j2_plan
    write_plan(plan, tmp_path / "plan.json")
    out = tmp_path / "sim.json"
    assert main(["simulate", str(tmp_path / "plan.json"), "--runs", "3", "--seed", "4", "--workers", "1",
                 "--tcm-lead", "1", "--tcm-midcourse", "-o", str(out)]) == 0
    sim = json.loads(out.read_text())
    s = sim["summary"]
    assert s["runs"] == 3 and s["flybys"] == 9 and [r["seed"] for r in sim["runs"]] == [4, 5, 6]
    dists = [leg["closest_km"] for r in sim["runs"] for leg in r["legs"]]
    assert s["closest_km"]["median"] == pytest.approx(float(np.median(dists)))
    assert s["within_band_share"] == pytest.approx(np.mean([1.0 <= d <= 3.0 for d in dists]))
    assert sim["errors"]["tcm_lead_h"] == [1.0] and sim["errors"]["tcm_midcourse"] is True
    assert all(r["dv_executed_m_s"] > 0 for r in sim["runs"])
    assert main(["report", str(out), "--out", str(tmp_path / "fig")]) == 0
    assert (tmp_path / "fig" / "flyby_distances.png").stat().st_size > 1000
    assert (tmp_path / "fig" / "dv_overhead.png").stat().st_size > 1000


def test_a_run_without_errors_in_the_plans_own_model_is_the_plan(j2_plan):
    """Every error at zero and the truth the plan's own model: each flyby's closest approach is the
    plan's own (its leg's approach), the dv executed the dv planned; with the errors, not."""
    sc, plan = j2_plan
    none = Errors(magnitude_sigma=0.0, pointing_sigma_deg=0.0, nav_pos_sigma_km=0.0, nav_vel_sigma_m_s=0.0,
                  density_sigma=0.0, truth="plan")
    run = mc.fly_run(mc.context(sc, plan, none), 3)
    for leg, row in zip(plan["legs"], run["legs"]):
        assert abs(row["closest_km"] - leg["approach"]["distance_km"]) < 1e-3, (row["closest_km"], leg["approach"])
        assert row["miss_aim_km"] < 1e-4
        assert abs(row["dv_executed_m_s"] - row["dv_planned_m_s"]) < 1e-4         # m/s: the re-target's own tolerance
    noisy = mc.fly_run(mc.context(sc, plan, replace_errors(none, magnitude_sigma=0.01)), 3)
    assert max(abs(a["closest_km"] - b["closest_km"]) for a, b in zip(noisy["legs"], run["legs"])) > 0.1


def replace_errors(err, **changes):
    from dataclasses import replace
    return replace(err, **changes)


def test_open_loop_runs_fly_the_planned_impulses(j2_plan):
    """--no-retarget: each leg's impulses are the planned ones, as executed (the magnitude error alone)."""
    sc, plan = j2_plan
    run = mc.fly_run(mc.context(sc, plan, Errors(retarget=False, pointing_sigma_deg=0.0)), 2)
    for leg, row in zip(plan["legs"], run["legs"]):
        for imp, burn, err in zip(leg["impulses"], row["impulses"], row["errors"]["burns"]):
            assert np.allclose(np.asarray(burn["dv_km_s"]) * 1000.0, np.asarray(imp["dv_m_s"]) * err["magnitude_factor"],
                               atol=1e-9)


def test_a_remainder_that_cannot_be_kept_names_its_leg_and_constraint(j2_plan):
    """Re-targeted on a scenario whose impulse cap is under the largest remaining impulse: not feasible,
    the violation names that leg and impulse_1/impulse_2; the answer says how to re-plan; --replan
    plans the remaining targets afresh from the state."""
    sc, plan = j2_plan
    r, v, utc = _after_flyby(sc, plan, 0)
    rest = plan["legs"][1:]
    sizes = [(float(np.linalg.norm(i["dv_m_s"])), k, q) for k, leg in enumerate(rest, start=1)
             for q, i in enumerate(leg["impulses"], start=1)]
    big, k, q = max(sizes)
    capped = sc.with_overrides(constraints={"dv_max_m_s": big - 0.5})
    new = retarget_plan(capped, plan, r, v, utc)
    assert not new["feasible"]
    assert {"leg": k, "constraint": f"impulse_{q}"} in [{"leg": x["leg"], "constraint": x["constraint"]}
                                                        for x in new["violations"]]
    assert "re-plan" in new["retarget"]["fallback"]
    fresh = retarget_plan(capped.with_overrides(optimizer={"algorithm": "beam"}), plan, r, v, utc, replan_s=20.0)
    assert fresh["retarget"]["fallback"]["replanned"] == fresh["feasible"]
    if fresh["feasible"]:
        assert sorted(fresh["sequence"]) == sorted(new["sequence"]) and fresh["verification"]["ok"]
        assert fresh["stats"]["algorithm"] == "beam"


@pytest.mark.parametrize("args, needle", [
    (["--runs", "0"], "--runs"),
    (["--magnitude-sigma", "-0.1"], "--magnitude-sigma"),
    (["--tcm-lead", "1,99"], "--tcm-lead"),
    (["--truth", "moon"], "--truth"),
])
def test_simulate_refuses_bad_settings_by_name(j2_plan, tmp_path, capsys, args, needle):
    from msfi_core.cli import main
    from msfi_core.plans.plan import write_plan
    write_plan(j2_plan[1], tmp_path / "plan.json")
    with pytest.raises(SystemExit) as exc:
        main(["simulate", str(tmp_path / "plan.json"), "-o", str(tmp_path / "s.json")] + args)
    assert exc.value.code == 2 and needle in capsys.readouterr().err


def test_a_run_that_asks_for_more_than_the_impulse_cap_is_lost_and_counted(j2_plan):
    """Under an impulse cap below the plan's own first impulse the first leg's re-target is over it:
    the run is lost there, its flybys NaN and outside the band, the summary counts it; the file
    holds nulls, not NaN."""
    from msfi_core.plans.plan import _jsonable
    sc, plan = j2_plan
    first = float(np.linalg.norm(plan["legs"][0]["impulses"][0]["dv_m_s"]))
    capped = sc.with_overrides(constraints={"dv_max_m_s": first - 1.0})
    ctx = mc.context(capped, plan, Errors())
    run = mc.fly_run(ctx, 1)
    assert run["lost"]["leg"] == 1 and "over the impulse cap" in run["lost"]["why"]
    assert len(run["legs"]) == 3 and all(math.isnan(leg["closest_km"]) for leg in run["legs"])
    s = mc.summary([run, mc.fly_run(mc.context(sc, plan, Errors()), 1)], 2.0, 1.0)
    assert s["lost_runs"] == 1 and s["lost_flybys"] == 3 and s["within_band_share"] <= 0.5
    assert json.loads(json.dumps(_jsonable(run), allow_nan=False))["legs"][0]["closest_km"] is None


def test_a_balanced_re_solution_is_cheaper_than_the_position_alone_and_the_velocity_held(j2_plan):
    """A leg re-solved from a start off its plan (the Monte Carlo's re-target, montecarlo.BALANCE):
    it reaches the aim point, and the least change of its impulses plus BALANCE x the flyby
    velocity's change (squared) is no more than what the position alone or the velocity held give;
    balance 0 is the position alone's solution, a large one the velocity held."""
    from msfi_core.plans.hifi import _solve_leg, legs_of
    from msfi_core.plans.retarget import tolerances
    sc, plan = j2_plan
    run = mc._Runner(mc.context(sc, plan, Errors(truth="plan")))
    lg = legs_of(plan)[1]
    y = np.concatenate([plan["legs"][0]["flyby"]["r_km"], plan["legs"][0]["flyby"]["v_servicer_km_s"]])
    y[3:] += np.array([2e-3, -1.5e-3, 1e-3])                  # the previous flyby 2.7 m/s off its velocity
    tol = tolerances(run.refined)

    def cost(x, end, w):
        return float(np.sum((x - lg.dv) ** 2) + w * np.sum((end[3:] - lg.v_flyby) ** 2))
    sol = {name: _solve_leg(run.planner, y, lg, run.pole, tol, 12, hold, balance=b)
           for name, hold, b in (("position", False, None), ("held", True, None), ("balanced", False, mc.BALANCE),
                                 ("zero", False, 0.0), ("large", False, 1e6))}
    for name, (miss, x, end, _, _, ok) in sol.items():
        assert ok and miss <= tol[0], (name, miss)
    c = {name: cost(s[1], s[2], mc.BALANCE) for name, s in sol.items()}
    assert c["balanced"] <= min(c["position"], c["held"]) * 1.001, c
    assert c["balanced"] < 0.98 * min(c["position"], c["held"]), c       # strictly: a balance that does something
    assert np.allclose(sol["zero"][1], sol["position"][1], atol=1e-6)
    assert np.linalg.norm(sol["large"][2][3:] - lg.v_flyby) < 0.02 * np.linalg.norm(sol["position"][2][3:] - lg.v_flyby)


def test_where_neither_the_aim_alone_nor_the_velocity_held_keeps_the_bounds_a_balance_is_tried(j2_plan):
    """plans/hifi.py solve_leg's ladder, with a bound that only a point between the two ends holds
    (the flyby velocity between 5 % and 80 % of the aim point alone's change): the solution kept is
    a balance of BALANCES, on its aim, holding the bound; a bound nothing holds keeps the velocity
    held; one the aim point alone holds keeps that."""
    from msfi_core.plans.hifi import BALANCES, _solve_leg, legs_of, solve_leg
    from msfi_core.plans.retarget import tolerances
    sc, plan = j2_plan
    run = mc._Runner(mc.context(sc, plan, Errors(truth="plan")))
    lg = legs_of(plan)[1]
    y = np.concatenate([plan["legs"][0]["flyby"]["r_km"], plan["legs"][0]["flyby"]["v_servicer_km_s"]])
    y[3:] += np.array([2e-3, -1.5e-3, 1e-3])
    tol = tolerances(run.refined)
    alone = _solve_leg(run.planner, y, lg, run.pole, tol, 12, False)
    d_alone = float(np.linalg.norm(alone[2][3:] - lg.v_flyby))
    assert d_alone > 1e-4                                    # the aim point alone moves the flyby velocity

    def between(x, end, after):
        d = float(np.linalg.norm(end[3:] - lg.v_flyby))
        return 0.05 * d_alone < d < 0.8 * d_alone
    miss, x, end, after, _, held, balance = solve_leg(run.planner, y, lg, run.pole, tol, 12, between)
    assert balance in BALANCES and not held and miss <= tol[0] and between(x, end, after), (balance, held, miss)
    *_, held, balance = solve_leg(run.planner, y, lg, run.pole, tol, 12, lambda *a: False)
    assert held and balance is None
    *_, held, balance = solve_leg(run.planner, y, lg, run.pole, tol, 12, lambda *a: True)
    assert not held and balance is None


def test_a_correction_burn_inside_its_dead_band_is_not_given(j2_plan):
    """tcm_deadband_sigma: a burn whose estimate predicts the flyby within the dead band (sigma the
    navigation error carried to the flyby) is not given and says so, its estimate and prediction
    recorded; the others are given. Without a dead band every burn is given; a run with one is still
    its seed's, and gives less dv."""
    sc, plan = j2_plan
    err = Errors(tcm_lead_h=(1.0, 0.2))
    assert err.deadband_km(3600.0) == 0.0
    wide = replace_errors(err, tcm_deadband_sigma=10.0)
    assert wide.deadband_km(3600.0) == pytest.approx(10.0 * 3 ** 0.5 * math.hypot(0.1, 0.36))
    every = mc.fly_run(mc.context(sc, plan, err), 5)
    banded = mc.fly_run(mc.context(sc, plan, wide), 5)
    assert banded == dict(mc.fly_run(mc.context(sc, plan, wide), 5), seconds=banded["seconds"])
    skipped = 0
    for a, b in zip(every["legs"], banded["legs"]):
        assert all(r["dv_m_s"] > 0 for r in a["tcm"]["burns"]) and len(a["impulses"]) == 2 + len(a["tcm"]["burns"])
        given = [r["given"] for r in b["tcm"]["burns"]]
        assert len(b["impulses"]) == 2 + sum(given)
        for g, s in zip(given, b["errors"]["tcm"]):
            assert g == ("predicted_miss_km" not in s)
            if not g:
                assert s["predicted_miss_km"] <= s["deadband_km"]
        skipped += given.count(False)
    assert skipped > 0 and banded["dv_executed_m_s"] < every["dv_executed_m_s"]


def test_a_leg_from_a_start_far_off_its_plan_converges_by_halved_steps(j2_plan):
    """A leg re-solved from a start 29.3 m/s off its plan (a Monte Carlo's leg after a large last
    correction burn): full quasi-Newton steps fly ever farther from the aim (measured: 1,079 km left
    after 12 iterations, a 485 m/s change of the impulses), so a step that flies farther is halved
    until one comes nearer (hifi.HALVINGS): the leg reaches its aim point by a change of the
    impulses of the size of the start's error."""
    from msfi_core.plans.hifi import _solve_leg, legs_of
    sc, plan = j2_plan
    pole = sc.pole()
    legs = legs_of(plan)
    start = np.concatenate([legs[0].r_flyby, legs[0].v_flyby])
    d = np.array([-0.49, -0.83, 0.28])
    y = start + np.concatenate([np.zeros(3), 0.0293 * d / np.linalg.norm(d)])
    miss, x, *_, ok = _solve_leg(dynamics.J2.leg_flight(pole), y, legs[1], pole, (1e-5, 1e-8), 12, False, balance=0.3)
    assert ok and miss < 1e-5, miss
    assert np.linalg.norm(x - legs[1].dv) * 1000.0 < 60.0, np.linalg.norm(x - legs[1].dv) * 1000.0
