"""Leg correction under J2 (plans/correct.py) and verification in the plan's model."""
import json

import numpy as np
import pytest

from msfi_core.astro import j2, kepler
from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.astro.crossings import plane_crossings
from msfi_core.astro.targets import J2Target
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import DATA, ScenarioError, builtin_scenario, load_scenario
from msfi_core.plans import correct, shooting
from msfi_core.plans.plan import build_plan
from msfi_core.plans.trajectory import sample_plan
from msfi_core.plans.verify import verify_plan
from msfi_core.search.base import optimizer

POLE = np.array([0.0011, -0.0023, 1.0]) / np.linalg.norm([0.0011, -0.0023, 1.0])


def _leg():
    r0, v0 = kepler.elements_to_state(6900.0, 0.01, *np.radians([53.0, 20.0, 30.0, 40.0]))
    y0 = np.concatenate([r0, v0])
    times = (0.0, 1200.0, 30000.0, 30600.0)
    x = np.array([0.004, -0.006, 0.002, -0.003, 0.005, 0.001])     # km/s
    return y0, times, x


def _fly(y0, times, x, j2_on=True):
    y = y0.copy()
    t0, t1, t2, te = times
    jj = j2.J2 if j2_on else 0.0
    j2.coast(y, t1 - t0, POLE, MU_EARTH, jj, R_EARTH, j2.H_MAX)
    y[3:] += x[:3]
    j2.coast(y, t2 - t1, POLE, MU_EARTH, jj, R_EARTH, j2.H_MAX)
    y[3:] += x[3:]
    j2.coast(y, te - t2, POLE, MU_EARTH, jj, R_EARTH, j2.H_MAX)
    return y


def _chain(w, active=()):
    """A three-leg chain from a LEO start: each leg's times, impulses and aim (the Jacobian does not
    need them to be solutions); active: (leg, constraint) pairs held by an equation each."""
    y0, (t0, t1, t2, te), x = _leg()
    legs, t = [], 0.0
    for k in range(3):
        xk = x * (1.0 + 0.3 * k)
        legs.append(correct._Leg(times=(t, t + t1 + 100.0 * k, t + t2, t + te), dv=xk, r_t=y0[:3] * (1.0 + 0.01 * k),
                                 v_t=y0[3:] * 0.3, v_plan=y0[3:] * (1.0 - 0.002 * k), sun=np.array([1.0, 0.0, 0.0]),
                                 r_target=y0[:3] * (1.0 + 0.01 * k) + 1.5))
        t += te
    return correct._Chain(y0, legs, POLE, w, correct.CHAIN_SCALE, tuple(active),
                          builtin_scenario("tle_demo").constraints)


ACTIVE_SET = ((1, "perigee"), (1, "impulse_2"), (2, "relative_velocity"), (2, "asl"), (0, "flyby_distance"))


@pytest.mark.parametrize("lam, active", [(0.0, ()), (0.5, ()), (1.0, ()), (0.5, ACTIVE_SET)],
                         ids=["lam0", "lam0.5", "lam1", "lam0.5-active-constraints"])
def test_the_chains_jacobian_is_every_column_flown_from_the_legs_start(lam, active):
    """The chain's Jacobian flies each stepped impulse only from that impulse on (plans/correct.py
    _fd_states), every leg in one call; it is the same, to the bit, as the forward differences of
    whole legs, each column flown on its own from the leg's start by the kernel's own coast (here,
    this test's leg_end), the active constraints' rows too."""
    w = np.array([0.0, 0.0, 2e-7])
    chain = _chain(w, active)
    z = np.concatenate([np.array([lg.dv for lg in chain.legs]).reshape(-1), np.full(chain.nu, 1e-4)])
    f, jm = chain.residual(z, lam, jac=True)
    x, u = chain.unpack(z)
    ref, ref_f = np.zeros_like(jm), np.zeros_like(f)
    eps, n, nx = shooting.EPS_KM_S, chain.n, chain.nx

    def leg_end(k, y0, xk):
        y, after = np.array(y0, dtype=float), []
        t0, t1, t2, te = chain.legs[k].times
        for dt, imp in ((t1 - t0, xk[:3]), (t2 - t1, xk[3:]), (te - t2, None)):
            j2.coast(y, dt, POLE, MU_EARTH, j2.J2 * lam, R_EARTH, j2.H_MAX, w * (1.0 - lam))
            if imp is not None:
                y[3:] += imp
                after.append(y.copy())
        return y, np.array(after)

    starts = np.array([chain.start(k, u) for k in range(n)])
    st = shooting.fd_states(starts, np.array([lg.times for lg in chain.legs]), x, POLE, lam, w,
                            [k > 0 for k in range(n)])
    row = 3 * n + chain.nu
    for k in range(n):
        y0 = chain.start(k, u)
        end, after = leg_end(k, y0, x[k])
        assert np.array_equal(st.after[k], after)
        ref_f[3 * k:3 * k + 3] = end[:3] - chain.legs[k].r_t
        if k < n - 1:
            ref_f[3 * n + 3 * k:3 * n + 3 * k + 3] = end[3:] - u[k]
        g = chain.g_active(k, x[k], end, after)
        rows = slice(row, row + g.size)
        ref_f[rows] = g
        for q in range(6):
            xp = x[k] + np.eye(6)[q] * eps
            end_q, after_q = leg_end(k, y0, xp)
            assert np.array_equal(st.imp_after[k, q], after_q)         # both impulses' states
            col = (end_q - end) / eps
            ref[3 * k:3 * k + 3, 6 * k + q] = col[:3]
            if k < n - 1:
                ref[3 * n + 3 * k:3 * n + 3 * k + 3, 6 * k + q] = col[3:]
            ref[rows, 6 * k + q] = (chain.g_active(k, xp, end_q, after_q) - g) / eps
        if k > 0:
            for q in range(3):
                yp = y0.copy()
                yp[3 + q] += eps
                end_q, after_q = leg_end(k, yp, x[k])
                assert np.array_equal(st.vel_after[k, q], after_q)
                col = (end_q - end) / eps * chain.scale
                c = nx + 3 * (k - 1) + q
                ref[3 * k:3 * k + 3, c] = col[:3]
                if k < n - 1:
                    ref[3 * n + 3 * k:3 * n + 3 * k + 3, c] = col[3:]
                ref[3 * n + 3 * (k - 1) + q, c] -= chain.scale
                ref[rows, c] = (chain.g_active(k, x[k], end_q, after_q) - g) / eps * chain.scale
        row += g.size
    assert row == f.size
    ref *= chain.wts[:, None]
    assert np.count_nonzero(jm) > 0.3 * jm.size
    assert np.array_equal(f, ref_f * chain.wts)
    assert np.array_equal(jm, ref)
    if active:
        assert np.count_nonzero(jm[3 * n + chain.nu:]) >= 12       # the constraints' rows are not empty
    # and a residual alone is the one of the Jacobian's own flights
    assert np.array_equal(chain.residual(z, lam), f)


def test_a_two_body_leg_flown_in_two_body_needs_no_correction():
    y0, times, x = _leg()
    goal = _fly(y0, times, x, j2_on=False)
    # and the two-body flight is the Kepler one (independent check of the propagator's J2 = 0 case)
    t0, t1, t2, te = times
    r, v = kepler.propagate(y0[:3], y0[3:], t1 - t0)
    r, v = kepler.propagate(r, v + x[:3], t2 - t1)
    r, _ = kepler.propagate(r, v + x[3:], te - t2)
    assert np.linalg.norm(r - goal[:3]) < 1e-5
    x_out, ok, iterations = shooting.newton(y0, times, x.copy(), goal, POLE, 0.0, 6, np.zeros(3))
    assert ok and iterations == 0
    np.testing.assert_array_equal(x_out, x)


def test_a_j2_leg_retargeted_from_a_perturbed_guess_returns_to_its_solution():
    y0, times, x = _leg()
    goal = _fly(y0, times, x)                                      # the known J2 solution
    guess = x + np.array([0.003, -0.002, 0.001, 0.002, 0.001, -0.002])   # metres per second off
    missed = _fly(y0, times, guess)
    assert np.linalg.norm(missed[:3] - goal[:3]) > 10.0               # the guess misses by many km
    fix = correct.correct_leg(y0, *times, guess, goal, POLE)
    assert fix.mode == "state"
    np.testing.assert_allclose(fix.dv, x, atol=1e-8)
    assert fix.miss_km < shooting.POS_TOL_KM
    assert fix.uncorrected_miss_km == pytest.approx(np.linalg.norm(missed[:3] - goal[:3]))


@pytest.fixture(scope="module")
def j2_plans():
    """Example 2, targets 1 and 2 in the j2 model: the search's plan before and after correction."""
    sc = builtin_scenario("paper_example2").with_overrides(target_ids=["1", "2"], dynamics={"model": "j2"},
                                                           repair={"angle_search": True})
    pb = Problem(sc)
    res = optimizer("beam")(pb, sc.optimizer, 1, time_limit_s=None, callback=None, interrupt=None)
    raw = build_plan(pb, res.perm, res.genes, method="repair", seed=1, stats={})
    return sc, raw, correct.correct_plan(sc, raw)


def test_verification_rejects_the_uncorrected_plan_in_j2_and_accepts_the_corrected_one(j2_plans):
    sc, raw, fixed = j2_plans
    assert raw["feasible"] and not raw["dynamics"]["corrected"]
    bad = verify_plan(sc, raw)
    assert not bad["ok"]
    assert any("misses the target" in f for f in bad["failures"])
    assert max(r["miss_km"] for r in bad["legs"]) > 10.0
    good = verify_plan(sc, fixed)
    assert good["ok"], good["failures"]
    assert good["model"] == "j2"
    assert good["max_miss_km"] < 0.1
    # the same corrected plan is rejected by a two-body check: the models differ by kilometres
    two = verify_plan(sc.with_overrides(dynamics={"model": "two_body"}), fixed)
    assert not two["ok"]


def test_the_corrected_plan_says_what_was_done(j2_plans):
    _, raw, fixed = j2_plans
    d = fixed["dynamics"]
    assert d["model"] == "j2" and d["corrected"]
    assert d["two_body_total_dv_m_s"] == pytest.approx(raw["total_dv_m_s"])
    total = sum(np.linalg.norm(i["dv_m_s"]) for leg in fixed["legs"] for i in leg["impulses"])
    assert fixed["total_dv_m_s"] == pytest.approx(total)
    for before, after in zip(raw["legs"], fixed["legs"]):
        assert after["two_body"]["dv_m_s"] == [i["dv_m_s"] for i in before["impulses"]]
        assert after["two_body"]["miss_under_j2_km"] > 1.0
        assert after["correction"]["miss_km"] < shooting.POS_TOL_KM
        # the impulses are full 3-D vectors now: the correction moved them
        assert np.linalg.norm(np.subtract(after["impulses"][0]["dv_m_s"], before["impulses"][0]["dv_m_s"])) > 1e-3


def test_a_constraint_the_correction_would_break_is_held_or_reported(j2_plans):
    sc, raw, fixed = j2_plans
    impulses = lambda plan: [np.linalg.norm(i["dv_m_s"]) for leg in plan["legs"] for i in leg["impulses"]]  # noqa: E731
    # a cap between the two-body plan's largest impulse and the corrected one's: the chain holds it
    # at its bound (an active constraint) instead of breaking it
    lo, hi = max(impulses(raw)), max(impulses(fixed))
    assert hi > lo + 0.5, "the correction did not raise the largest impulse: the case tests nothing"
    cap = 0.5 * (lo + hi)
    held = correct.correct_plan(sc.with_overrides(constraints={"dv_max_m_s": cap}), raw)
    assert held["feasible"] and max(impulses(held)) <= cap
    assert verify_plan(sc.with_overrides(constraints={"dv_max_m_s": cap}), held)["ok"]
    # a cap no correction can hold: reported, never hidden
    tight = correct.correct_plan(sc.with_overrides(constraints={"dv_max_m_s": 0.5}), raw)
    broken = [v for v in tight["violations"] if v.get("after") == "j2 correction"]
    assert broken and not tight["feasible"]
    assert {v["constraint"] for v in broken} & {"impulse_1", "impulse_2"}


def test_the_default_model_follows_the_targets_and_the_setting_is_checked():
    assert builtin_scenario("tle_demo").dynamics_model == "full"
    assert builtin_scenario("leo_mixed_30").dynamics_model == "full"
    assert builtin_scenario("paper_example2").dynamics_model == "two_body"
    assert builtin_scenario("tle_demo").with_overrides(dynamics={"model": "two_body"}).dynamics_model == "two_body"
    with pytest.raises(ScenarioError, match="dynamics.model"):
        builtin_scenario("tle_demo").with_overrides(dynamics={"model": "n_body"})
    raw = json.loads((DATA / "paper_example2.json").read_text())
    raw["dynamics"] = {"model": "J2"}
    with pytest.raises(ScenarioError, match="dynamics.model"):
        load_scenario(raw)
    raw["dynamics"] = {"model": "j2"}
    sc = load_scenario(raw)
    assert sc.dynamics_model == "j2"
    assert all(isinstance(t, J2Target) for t in sc.build_targets())     # element targets follow the model


def test_the_trajectory_samples_of_a_corrected_plan_pass_through_every_target(j2_plans):
    sc, raw, fixed = j2_plans
    t, r, _ = sample_plan(sc.servicer.r0, sc.servicer.v0, fixed, step_s=60.0)
    assert np.all(np.diff(t) > 0)
    targets = {tg.id: tg for tg in sc.build_targets()}
    for leg in fixed["legs"]:
        k = np.nonzero(t == leg["flyby_s"])[0]
        assert k.size == 1
        r_t, _ = targets[leg["target"]].states(np.array([leg["flyby_s"]]))
        assert np.linalg.norm(r[k[0]] - r_t[0]) < 1e-3                 # within a metre
    # a fixed epoch sample against an independent J2 propagation of the first leg
    first = fixed["legs"][0]
    mid = 0.5 * (first["impulses"][0]["t_s"] + first["impulses"][1]["t_s"])
    k = int(np.argmin(np.abs(t - mid)))
    y = np.concatenate([sc.servicer.r0, sc.servicer.v0])
    j2.coast(y, first["impulses"][0]["t_s"], sc.pole(), MU_EARTH, j2.J2, R_EARTH, 1.0)
    y[3:] += np.asarray(first["impulses"][0]["dv_m_s"]) / 1000.0
    j2.coast(y, t[k] - first["impulses"][0]["t_s"], sc.pole(), MU_EARTH, j2.J2, R_EARTH, 1.0)
    assert np.linalg.norm(r[k] - y[:3]) < 1e-3


def test_crossings_of_the_precessing_plane_are_every_sign_change_on_a_fine_grid():
    frame_rate = np.radians(4.0) / 86400.0                # a fast turn, to make it visible
    plane = j2.PrecessingPlane([0.2, -0.5, 0.84], POLE, frame_rate)
    target = J2Target.from_elements("t", "t", 6950.0, 0.002, 60.0, 30.0, 0.0, 10.0, pole=POLE)
    horizon = 2 * 86400.0
    cr = plane_crossings(target, plane, horizon, lambda t: np.tile([1.0, 0.0, 0.0], (np.size(t), 1)))
    grid = np.arange(0.0, horizon, 20.0)
    r, _ = target.states(grid)
    f = np.einsum("ij,ij->i", r, plane.normal(grid))
    changes = np.nonzero(np.signbit(f[:-1]) != np.signbit(f[1:]))[0]
    assert len(cr) == changes.size > 40
    np.testing.assert_allclose(cr.t, grid[changes], atol=20.0)
    assert np.max(np.abs(np.einsum("ij,ij->i", cr.r, plane.normal(cr.t)))) < 1e-5   # on the plane, km
    # a fixed plane gives different crossings: the turn matters
    fixed = plane_crossings(target, plane.n0, horizon, lambda t: np.tile([1.0, 0.0, 0.0], (np.size(t), 1)))
    assert np.max(np.abs(fixed.t[:10] - cr.t[:10])) > 1.0


def test_the_runner_keeps_the_cheapest_corrected_plan_of_the_search_and_its_alternatives():
    """In j2 the search's plan and its alternatives are all corrected; the cheapest corrected one
    without violations is kept, whichever comes first, and the plan lists every candidate."""
    from dataclasses import replace

    from msfi_core import pipeline as runner
    sc = builtin_scenario("paper_example2").with_overrides(target_ids=["1", "2", "3"], dynamics={"model": "j2"},
                                                           repair={"angle_search": True})
    pb = Problem(sc)
    res_beam = optimizer("beam")(pb, sc.optimizer, 1, time_limit_s=None, callback=None, interrupt=None)
    res_ga = optimizer("hega")(pb, replace(sc.optimizer, population=60, generations=15), 1, time_limit_s=None,
                               callback=None, interrupt=None)
    totals = {}
    for name, res in (("beam", res_beam), ("hega", res_ga)):
        raw = build_plan(pb, res.perm, res.genes, method="repair", seed=1, stats={})
        fixed = correct.correct_plan(sc, raw)
        totals[name] = (fixed["total_dv_m_s"], fixed["feasible"])
    assert totals["beam"][1] and abs(totals["beam"][0] - totals["hega"][0]) > 1.0   # two different plans
    feasible = [t for t, ok in totals.values() if ok]
    for first, other in ((res_beam, res_ga), (res_ga, res_beam)):
        lead = replace(first, alternatives=[(other.perm, other.genes)])
        raw = build_plan(pb, lead.perm, lead.genes, method="repair", seed=1, stats={})
        plan, ranked = runner._cheapest_corrected(
            sc, raw, lead, lambda perm, genes: build_plan(pb, perm, genes, method="repair", seed=1, stats={}),
            None, None)
        # the feasible corrected plans, the cheapest (the one kept) first
        assert [p["total_dv_m_s"] for _, p in ranked] == sorted(p["total_dv_m_s"] for _, p in ranked)
        assert not ranked or ranked[0][1] is plan
        cands = plan["dynamics"]["candidates"]
        assert [c["source"] for c in cands] == ["search", "alternative 1"]
        assert sum(c["chosen"] for c in cands) == 1
        assert plan["total_dv_m_s"] == pytest.approx(min(feasible), rel=1e-9)
        assert plan["feasible"] and verify_plan(sc, plan)["ok"]


def test_the_full_model_is_the_default_for_tle_catalogues_while_it_fits_the_limit():
    """dynamics.model null: full for a TLE catalogue; within a time limit only while the full
    model's work after the search fits in its share of the limit (9 legs at 60 s do; 30 legs at 60 s
    and 3 at 12 s do not: j2, and the plan says why); j2 when element targets come with TLEs; a
    model the scenario names is kept."""
    import dataclasses

    from msfi_core.model.scenario import TargetSpec
    from msfi_core.pipeline import default_model
    demo, thirty = builtin_scenario("tle_demo"), builtin_scenario("leo_mixed_30")
    assert default_model(demo, None) == (demo.with_overrides(dynamics={"model": "full"}), "every target is a TLE: full")
    assert default_model(demo, 59.5)[0].dynamics.model == "full"
    for sc, limit in ((thirty, 59.5), (demo.with_overrides(target_ids=["1", "2", "3"]), 12.0)):
        pinned, why = default_model(sc, limit)
        assert pinned.dynamics.model == "j2" and why.endswith(f"do not fit in 75% of the {limit:.1f} s limit: j2"), why
    assert default_model(thirty, 600.0)[0].dynamics.model == "full"
    paper = builtin_scenario("paper_example2")
    mixed = dataclasses.replace(demo, targets=demo.targets + (TargetSpec("E1", "elements", elements=paper.targets[0].elements),))
    assert default_model(mixed, None)[0].dynamics.model == "j2"
    assert default_model(paper, None)[0].dynamics.model == "two_body"
    named = demo.with_overrides(dynamics={"model": "two_body"})
    assert default_model(named, 60.0) == (named, None)


def _searched(rate: bool):
    """The TLE demo's targets 1-3 searched by the decomposition search in j2 (no time limit) with or
    without dynamics.j2_search_rate: (problem, the search's plan, the plan corrected under J2)."""
    sc = builtin_scenario("tle_demo").with_overrides(target_ids=["1", "2", "3"], dynamics={"model": "j2",
                                                                                           "j2_search_rate": rate})
    pb = Problem(sc)
    res = optimizer("beam")(pb, sc.optimizer, 1, time_limit_s=None, callback=None, interrupt=None)
    raw = build_plan(pb, res.perm, res.genes, method="repair", seed=1, stats={})
    return pb, raw, correct.correct_plan(sc, raw)


def test_a_search_at_j2s_along_track_rate_writes_real_units_and_corrects_to_a_feasible_plan():
    """dynamics.j2_search_rate: the search flies at s = along_track_rate (1.0008 for the demo's
    near-polar servicer), its speeds s times the real ones; its plan is in real units (the impulses'
    sum is its dv, each flyby's relative speed the difference of its own velocities, the servicer's
    speed at a flyby an orbit's, the J2 correction's start within a few per cent of the plain
    search's dv) and the corrected plan is feasible."""
    pb_plain, raw_plain, _ = _searched(False)
    pb_fast, raw, fast = _searched(True)
    assert pb_plain.speed == 1.0 and 1.0002 < pb_fast.speed < 1.01, pb_fast.speed
    assert raw["total_dv_m_s"] == pytest.approx(sum(np.linalg.norm(i["dv_m_s"]) for leg in raw["legs"]
                                                    for i in leg["impulses"]), rel=1e-12)
    for leg in raw["legs"]:
        fb = leg["flyby"]
        rel = np.linalg.norm(np.subtract(fb["v_servicer_km_s"], fb["v_target_km_s"]))
        assert fb["rel_vel_km_s"] == pytest.approx(rel, rel=1e-9)
        r, v = np.linalg.norm(fb["r_km"]), np.linalg.norm(fb["v_servicer_km_s"])
        assert 0.97 < v / np.sqrt(MU_EARTH / r) < 1.03, v / np.sqrt(MU_EARTH / r)
    assert "times faster" in raw["dynamics"]["search"] and "times faster" not in raw_plain["dynamics"]["search"]
    assert abs(raw["total_dv_m_s"] / raw_plain["total_dv_m_s"] - 1.0) < 0.2
    assert fast["feasible"], fast["violations"]
