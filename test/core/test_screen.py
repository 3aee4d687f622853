"""Conjunction screening (issue 20, item 5; plans/screen.py) against brute force: planted close
approaches found with their miss distance to 10 m, and the filters never drop an object that a
dense search over the whole plan finds within the threshold (seeded random crossing orbits), and
`msfi screen` on a TLE file."""
import json
import math
import sys

import numpy as np
import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))
from screen_cases import brute_min, plant, random_catalogue  # noqa: E402

from msfi_core.astro.tle import parse_tle  # noqa: E402
from msfi_core.cli import main  # noqa: E402
from msfi_core.model.scenario import builtin_scenario  # noqa: E402
from msfi_core.pipeline import optimize  # noqa: E402
from msfi_core.plans.plan import write_plan  # noqa: E402
from msfi_core.astro.constants import R_EARTH  # noqa: E402
from msfi_core.astro.tle import elements_to_tle  # noqa: E402
from msfi_core.plans.screen import (A_MAX_KM_S2, PLANE_PAD_KM, _mean_planes, _radius_range,  # noqa: E402
                                    plane_near, read_catalogue, relative_acceleration_bound, screen)


@pytest.fixture(scope="module")
def planned():
    """A two-leg plan of the TLE demo (j2: the servicer's trajectory as corrected)."""
    sc = builtin_scenario("tle_demo").with_overrides(target_ids=["1", "2"], dynamics={"model": "j2"},
                                                     optimizer={"algorithm": "beam", "beam_width": 4, "seed": 1})
    plan, _, _ = optimize(sc, verify=False)
    assert plan["legs"] and plan["dynamics"]["model"] == "j2"
    return plan, np.asarray(plan["servicer"]["r_km"]), np.asarray(plan["servicer"]["v_km_s"])


def _tles(objs):
    return "\n".join(f"{name}\n{l1}\n{l2}" for _, name, l1, l2 in objs)


def test_planted_approaches_found_to_ten_metres(planned):
    plan, r0, v0 = planned
    end = plan["mission_time_h"] * 3600.0
    cases = [(0.15 * end, 1.2, 30.0), (0.5 * end, 3.3, 100.0), (0.8 * end, 4.6, 12.0)]
    planted = [(f"{91000 + k}", f"P{k}", *plant(plan, r0, v0, t, off, ang, 91000 + k))
               for k, (t, off, ang) in enumerate(cases)]
    cat, bad = read_catalogue(_tles(random_catalogue(200, 3, plan["epoch"]) + planted))
    assert not bad and len(cat) == 203
    res = screen(plan, r0, v0, cat, exclude=set(plan["sequence"]))
    found = {}                                  # an object on a crossing orbit of the same period
    for a in res["approaches"]:                 # meets the servicer again each revolution: its closest
        if a["miss_km"] < found.get(a["object_id"], {"miss_km": math.inf})["miss_km"]:
            found[a["object_id"]] = a
    for (oid, _, l1, l2), (t_c, off, _) in zip(planted, cases):
        t_b, d_b = brute_min(plan, r0, v0, parse_tle(l1, l2))
        assert d_b < off + 0.2                  # the plant passes off km away at t_c (or closer, another time)
        assert oid in found, (oid, d_b)
        assert abs(found[oid]["miss_km"] - d_b) < 0.010                # 10 m
        assert abs(found[oid]["t_s"] - t_b) < 0.01


def test_filters_never_drop_what_brute_force_finds(planned):
    """Seeded crossing orbits 0-150 km from the trajectory at random times and angles, screened at
    a 100 km threshold: an object the dense search finds within it is reported (miss within 10 m),
    and nothing farther is."""
    plan, r0, v0 = planned
    end = plan["mission_time_h"] * 3600.0
    rng = np.random.default_rng(11)
    objs = []
    for k in range(14):
        l1, l2 = plant(plan, r0, v0, float(rng.uniform(0.02, 0.98) * end), float(rng.uniform(0.0, 150.0)),
                       float(rng.uniform(1.0, 170.0)), 92000 + k)
        objs.append((f"{92000 + k}", f"X{k}", l1, l2))
    cat, _ = read_catalogue(_tles(objs))
    threshold = 100.0
    res = screen(plan, r0, v0, cat, threshold_km=threshold)
    found = {}
    for a in res["approaches"]:
        found.setdefault(a["object_id"], []).append(a["miss_km"])
    inside = 0
    for oid, _, tle in cat:
        _, d_b = brute_min(plan, r0, v0, tle, near_km=threshold + 5.0)
        if d_b < threshold - 0.01:
            inside += 1
            assert oid in found, (oid, d_b)
            assert min(abs(m - d_b) for m in found[oid]) < 0.010, (oid, d_b, found[oid])
        if oid in found:
            assert min(found[oid]) > d_b - 0.010                   # no approach closer than the truth
            assert d_b < threshold + 0.01
    assert inside >= 5                                             # the case tests something


def test_every_object_stays_near_its_mean_plane():
    """The orbit-plane filter's premise against SGP4 itself: random LEO objects (perigee 180-3,000
    km, e <= 0.3, B* <= 2e-3, any inclination) over 20 days at 60 s stay within 4 km of the mean
    plane _mean_planes gives them (the filter allows PLANE_PAD_KM); without the drag term c the
    high-drag ones leave it, and a servicer 1 km beyond the allowance is filtered out."""
    rng = np.random.default_rng(4)
    epoch = "2026-12-01T00:00:00Z"
    sats = []
    for k in range(200):
        rp = R_EARTH + rng.uniform(180.0, 3000.0)
        e = rng.uniform(0.0, 0.3)
        el = {"a_km": rp / (1 - e), "e": e, "i_deg": float(rng.uniform(0.0, 180.0)),
              "raan_deg": float(rng.uniform(0, 360)), "argp_deg": float(rng.uniform(0, 360)),
              "nu_deg": float(rng.uniform(0, 360)), "bstar": float(rng.uniform(0.0, 2e-3))}
        sats.append(parse_tle(*elements_to_tle(30000 + k, "X", el, epoch)).satrec)
    sats = [s for s in sats if s.method == "n"]
    t = np.arange(0.0, 20 * 86400.0, 60.0)
    jd, fr = np.full(t.size, sats[0].jdsatepoch), sats[0].jdsatepochF + t / 86400.0
    dropped_without_drag = 0
    checked = 0
    for sat in sats:
        err, r, v = sat.sgp4_array(jd, fr)
        ok = err == 0
        if not ok.all():                              # decayed within the span: the plane is not usable
            continue
        planes = _mean_planes([sat], jd[-1], fr[-1])
        assert planes[-1][0]
        z = np.zeros(t.size)
        # the servicer at the object itself, reach 0: its distance from the plane is the object's
        assert plane_near(planes, jd, fr, r, v, z, 4.0 - PLANE_PAD_KM).all()
        no_drag = planes[:3] + (np.zeros(1),) + planes[4:]
        dropped_without_drag += not plane_near(no_drag, jd, fr, r, v, z, 4.0 - PLANE_PAD_KM).all()
        # 1 km beyond the allowance along the plane's normal: out
        h = np.cross(r, v)
        h /= np.linalg.norm(h, axis=1)[:, None]
        far = r + h * (4.0 + PLANE_PAD_KM + 1.0 + 4.0)
        assert not plane_near(planes, jd, fr, far, v, z, 0.0).any()
        checked += 1
    assert checked >= 100
    assert dropped_without_drag >= 3                  # the drag term is needed: the test tests it


def test_the_relative_motion_bends_less_than_the_time_filter_allows(planned):
    """The time filter's bound (relative_acceleration_bound) against the motion itself: for
    seeded objects passing 0-300 km from the servicer (its J2 trajectory) and random ones, over
    +-120 s of each sample the relative position departs from its straight line by less than
    a tau^2 / 2, and for the close ones a is under 0.4 of the cap A_MAX (the point of it)."""
    plan, r0, v0 = planned
    from msfi_core.plans.screen import _Servicer, _Segment
    from msfi_core.astro.frames import teme_to_gcrf_matrix
    from msfi_core.plans.trajectory import sample_plan
    srv = _Servicer(plan, lambda model, clock, pole: sample_plan(r0, v0, plan, 120.0))
    end = plan["mission_time_h"] * 3600.0
    rng = np.random.default_rng(8)
    tles = [parse_tle(*plant(plan, r0, v0, float(rng.uniform(0.05, 0.95) * end), float(rng.uniform(0, 300)),
                             float(rng.uniform(1, 179)), 93000 + k)) for k in range(8)]
    tles += [parse_tle(l1, l2) for _, _, l1, l2 in random_catalogue(8, 9, plan["epoch"])]
    tau = np.linspace(-120.0, 120.0, 25)
    worst, worst_close, close_caps = 0.0, 0.0, []
    for tle in tles:
        for k in range(1, len(srv.t) - 1, 3):
            if srv.t[k] - srv.t[k - 1] < 120.0 - 1e-6 or srv.t[k + 1] - srv.t[k] < 120.0 - 1e-6:
                continue                                  # an impulse or a flyby next to it
            seg = _Segment(srv, tle, k, teme_to_gcrf_matrix(*srv.clock.tt(srv.t[k:k + 1]))[0])
            dr, dv = seg.relative(srv.t[k] + tau)
            if not np.isfinite(dr).all():
                continue
            line = dr[12] + dv[12] * tau[:, None]
            bend = np.linalg.norm(dr - line, axis=1)
            a = float(relative_acceleration_bound(np.linalg.norm(dr[12]), np.linalg.norm(dv[12]), 120.0))
            ratio = float(np.max(bend / (0.5 * a * tau ** 2 + 1e-9)))
            worst = max(worst, ratio)
            if np.linalg.norm(dr[12]) < 300.0:
                close_caps.append(a / A_MAX_KM_S2)
                worst_close = max(worst_close, ratio)
    assert worst < 1.0, worst
    assert worst > 0.05                                   # the bound is not vacuous
    assert close_caps and max(close_caps) < 0.4, close_caps        # a third of the cap at most


def test_radius_band_bounds_every_coast_arc():
    """_radius_range against sampling: an eccentric arc between two samples dips below both."""
    r = np.array([[7000.0, 0.0, 0.0]])
    v = np.array([[0.0, 8.5, 0.0]])                                # above circular: perigee here
    lo, hi = _radius_range(r, v)
    a = 1.0 / (2.0 / 7000.0 - 8.5 ** 2 / 398600.4418)
    assert lo == pytest.approx(7000.0) and hi == pytest.approx(2 * a - 7000.0)
    lo, hi = _radius_range(np.array([[0.0, 7000.0, 0.0]]), np.array([[-1.0, 7.0, 0.0]]))
    assert lo < 7000.0 < hi


def test_msfi_screen_reads_a_tle_file_and_writes_json(planned, tmp_path, capsys):
    plan, r0, v0 = planned
    l1, l2 = plant(plan, r0, v0, 0.4 * plan["mission_time_h"] * 3600.0, 2.0, 60.0, 93001)
    text = _tles(random_catalogue(20, 5, plan["epoch"])) + f"\nPLANTED\n{l1}\n{l2}\nnot a tle line\n"
    (tmp_path / "cat.tle").write_text(text)
    write_plan(plan, tmp_path / "plan.json")
    assert main(["screen", str(tmp_path / "plan.json"), str(tmp_path / "cat.tle"), "-o", str(tmp_path / "a.json")]) == 0
    out = json.loads((tmp_path / "a.json").read_text())
    assert [a["object_id"] for a in out["approaches"]] == ["93001"]
    assert math.isclose(out["approaches"][0]["miss_km"], 2.0, abs_tol=0.2) and len(out["skipped_lines"]) == 1
    assert "93001" in capsys.readouterr().out
    assert main(["screen", str(tmp_path / "plan.json"), str(tmp_path / "cat.tle"), "--threshold", "-1"]) == 2
    (tmp_path / "empty.tle").write_text("nothing here\n")
    assert main(["screen", str(tmp_path / "plan.json"), str(tmp_path / "empty.tle")]) == 2


def test_a_plan_is_screened_against_a_catalogue_and_an_object_inside_the_keep_out_is_a_violation(planned, tmp_path):
    """plans/safety.py add_screen (the node: every TLE it holds; the CLI: --screen): approaches under
    safety.screen_km listed, the plan's targets left out, one inside the keep-out a violation."""
    from msfi_core.plans.safety import add_screen
    plan, r0, v0 = planned
    sc = builtin_scenario("tle_demo").with_overrides(target_ids=["1", "2"])
    assert (sc.constraints.keep_out_km, sc.constraints.screen_km) == (1.0, 5.0)      # the TLE defaults
    end = plan["mission_time_h"] * 3600.0
    inside = plant(plan, r0, v0, 0.5 * plan["legs"][0]["flyby_s"], 0.5, 60.0, 93101)
    near = plant(plan, r0, v0, 0.7 * end, 3.0, 45.0, 93102)
    targets = "\n".join(f"{t.name}\n{t.tle[0]}\n{t.tle[1]}" for t in sc.targets)
    text = (_tles(random_catalogue(30, 7, plan["epoch"])) + f"\nIN\n{inside[0]}\n{inside[1]}\nNEAR\n{near[0]}\n"
            f"{near[1]}\n{targets}\n")
    objects, bad = read_catalogue(text)
    assert not bad and len(objects) == 34
    flagged = json.loads(json.dumps(plan))
    add_screen(sc, flagged, objects)
    got = flagged["safety"]["screen"]
    assert got["screened"] == 32 and got["threshold_km"] == 5.0          # the two targets left out
    assert {a["object_id"] for a in got["approaches"]} == {"93101", "93102"}
    v = [x for x in flagged["violations"] if x["constraint"] == "keep_out"]
    assert [(x["target"], x["after"], x["leg"]) for x in v] == [("93101", "conjunction screen", 1)]
    assert v[0]["value"] < 1.0 and not flagged["feasible"]
    # the CLI takes the catalogue with --screen (a file without a TLE is refused)
    (tmp_path / "cat.tle").write_text(text)
    out = tmp_path / "p.json"
    assert main(["plan", "tle_demo", "--targets", "1,2", "--algorithm", "beam", "--seed", "1", "--time-limit", "30",
                 "--screen", str(tmp_path / "cat.tle"), "-o", str(out)]) == 0
    screened = json.loads(out.read_text())["safety"]["screen"]
    assert screened["screened"] == 32 and screened["objects"] == 34
    (tmp_path / "none.tle").write_text("no TLE here\n")
    assert main(["plan", "tle_demo", "--targets", "1,2", "--screen", str(tmp_path / "none.tle"), "-o", str(out)]) == 2
