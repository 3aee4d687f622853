"""CCSDS OEM and OPM of a plan (plans/ccsds.py), read back by two independent libraries: the `oem`
package and ccsds-ndm (the standard's XSD-derived model). The OEM's positions are checked against
an independent re-flight of the files themselves: the OPM's initial state and manoeuvres (epochs
parsed by astropy) flown with scipy's DOP853 on the verifier's force model, to 1 m at every OEM
epoch; the manoeuvres against the plan's impulses and the rocket equation."""
import json
import warnings

import numpy as np
import pytest
from astropy.time import Time
from ccsds_ndm.ndm_io import NdmIo
from oem import OrbitEphemerisMessage
from scipy.integrate import solve_ivp

from msfi_core.astro import dynamics, j2
from msfi_core.astro.timescales import MissionClock
from msfi_core.cli import main
from msfi_core.model.scenario import builtin_scenario
from msfi_core.pipeline import optimize
from msfi_core.plans import ccsds
from msfi_core.plans.trajectory import coast_arcs

warnings.filterwarnings("ignore", message=".*dubious year.*")
warnings.filterwarnings("ignore", message=".*leap second.*")
STEP_S = 300.0


@pytest.fixture(scope="module")
def plans(tle_demo_beam_plan):
    """A two-body plan (paper example 2, 3 targets) and a corrected j2 plan with the TLE defaults
    (TLE demo, 3 targets: standoff 2 km, keep-out 1 km; conftest's)."""
    two = builtin_scenario("paper_example2").with_overrides(
        target_ids=["1", "2", "3"], optimizer=dict(population=60, generations=10))
    return {"two_body": optimize(two, seed=5, verify=False)[0], "j2": tle_demo_beam_plan[1]}


def _seconds(plan, epoch_text: str) -> float:
    """Mission seconds of a file's UTC epoch, by astropy (not the exporter's ERFA calls)."""
    t0 = Time(plan["epoch"].rstrip("Z"), format="isot", scale="utc")
    return float((Time(epoch_text, format="isot", scale="utc") - t0).to_value("s"))


def _fly(model, pole, t0, y0, times):
    f = model.rhs(pole)
    if times[-1] == t0:
        return np.array([y0[:3]])
    sol = solve_ivp(f, (t0, times[-1]), y0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    return sol.sol(times).T[:, :3]


def _read(tmp_path, plan):
    oem_path, opm_path = tmp_path / "plan.oem", tmp_path / "plan.opm"
    ccsds.write_oem(plan, oem_path, STEP_S)
    ccsds.write_opm(plan, opm_path)
    return OrbitEphemerisMessage.open(oem_path), NdmIo().from_path(oem_path), NdmIo().from_path(opm_path)


@pytest.mark.parametrize("name", ["two_body", "j2"])
def test_the_oem_and_opm_read_back_and_fly_the_plan(plans, name, tmp_path):
    plan = plans[name]
    eph, ndm_oem, opm = _read(tmp_path, plan)
    segments = list(eph.segments)
    assert len(segments) == len(ndm_oem.body.segment) == len(coast_arcs(plan["servicer"]["r_km"],
                                                                          plan["servicer"]["v_km_s"], plan, STEP_S))
    impulses = sorted(i["t_s"] for leg in plan["legs"] for i in leg["impulses"])
    assert len(segments) >= len(impulses) + len(plan["legs"]) - 2
    for seg in ndm_oem.body.segment:
        meta = seg.metadata
        assert (meta.ref_frame, meta.center_name, meta.time_system) == ("GCRF", "EARTH", "UTC")
    data = opm.body.segment.data
    man = data.maneuver_parameters
    assert opm.body.segment.metadata.ref_frame == "GCRF" and len(man) == len(impulses)
    # the manoeuvres: the plan's impulses, their mass change the rocket equation's
    got_t = [_seconds(plan, m.man_epoch_ignition) for m in man]
    assert np.allclose(got_t, impulses, atol=2e-6, rtol=0)
    dvs = [np.asarray(i["dv_m_s"]) / 1000.0 for leg in plan["legs"] for i in sorted(leg["impulses"], key=lambda i: i["t_s"])]
    for m, dv in zip(man, dvs):
        assert m.man_ref_frame == "GCRF" and m.man_duration.value == 0.0
        assert np.allclose([m.man_dv_1.value, m.man_dv_2.value, m.man_dv_3.value], dv, atol=1e-12, rtol=0)
    assert all(m.man_delta_mass.value < 0 for m in man)
    assert abs(-sum(m.man_delta_mass.value for m in man) - plan["fuel_kg"]) < 1e-4
    assert data.spacecraft_parameters.mass.value == plan["servicer"]["mass_kg"]
    # every OEM state against an independent flight of the files
    model = dynamics.model(plan["dynamics"]["model"])
    pole = j2.pole_at(MissionClock.from_iso(plan["epoch"])) if model.needs_pole else None
    sv = data.state_vector
    y = np.array([sv.x.value, sv.y.value, sv.z.value, sv.x_dot.value, sv.y_dot.value, sv.z_dot.value])
    assert abs(_seconds(plan, sv.epoch)) < 1e-6
    starts = {leg["t_start_s"]: leg for leg in plan["legs"][1:]} if model.corrected else {}
    flybys = {round(leg["flyby_s"], 3): leg for leg in plan["legs"]}
    t, worst, k_man = 0.0, 0.0, 0
    for seg in segments:
        states = list(seg.states)
        times = np.array([_seconds(plan, s.epoch.isot) for s in states])
        pos = np.array([s.position for s in states])
        t0 = times[0]
        if k_man < len(man) and abs(got_t[k_man] - t0) < 1e-5:
            y = np.concatenate([y[:3], y[3:] + [man[k_man].man_dv_1.value, man[k_man].man_dv_2.value,
                                                man[k_man].man_dv_3.value]])
            k_man += 1
        elif any(abs(t0 - s) < 1e-5 for s in starts):      # a corrected leg flies from its start
            leg = next(leg for s, leg in starts.items() if abs(t0 - s) < 1e-5)
            prev = plan["legs"][plan["legs"].index(leg) - 1]["flyby"]
            y = np.concatenate([prev["r_km"], prev["v_servicer_km_s"]])
        flown = _fly(model, pole, t0, y, times)
        worst = max(worst, float(np.max(np.linalg.norm(flown - pos, axis=1))))
        sol_end = solve_ivp(model.rhs(pole), (t0, times[-1]), y, method="DOP853", rtol=1e-12, atol=1e-12) \
            if times[-1] > t0 else None
        y = sol_end.y[:, -1] if sol_end is not None else y
        if round(times[-1], 3) in flybys:                    # an arc ends at a flyby: the servicer is there
            fb = flybys[round(times[-1], 3)]["flyby"]
            assert np.linalg.norm(pos[-1] - np.asarray(fb["r_km"])) < 1e-3
        t = times[-1]
    assert k_man == len(man) and t == pytest.approx(plan["legs"][-1]["flyby_s"], abs=1e-5)
    assert worst < 1e-3, f"an OEM state is {worst * 1000:.3f} m from the independent flight"


def test_consecutive_segments_meet_and_step_by_the_impulse(plans, tmp_path):
    plan = plans["j2"]
    eph, _, _ = _read(tmp_path, plan)
    segments = list(eph.segments)
    dvs = {round(i["t_s"], 3): np.asarray(i["dv_m_s"]) / 1000.0 for leg in plan["legs"] for i in leg["impulses"]}
    steps = 0
    for a, b in zip(segments, segments[1:]):
        end, start = list(a.states)[-1], list(b.states)[0]
        assert end.epoch.isot == start.epoch.isot
        t = round(_seconds(plan, end.epoch.isot), 3)
        if t in dvs:
            assert np.linalg.norm(start.position - end.position) < 1e-6
            assert np.allclose(start.velocity - end.velocity, dvs[t], atol=1e-9, rtol=0)
            steps += 1
    assert steps == len(dvs) - (1 if min(dvs) == 0.0 else 0)


def test_msfi_export_writes_both_and_refuses_what_it_cannot(plans, tmp_path, capsys):
    plan = dict(plans["two_body"])
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan))
    assert main(["export", str(path), "--oem", str(tmp_path / "a.oem"), "--opm", str(tmp_path / "a.opm"),
                 "--step", "600"]) == 0
    eph = OrbitEphemerisMessage.open(tmp_path / "a.oem")
    assert max(np.diff([s.epoch.jd * 86400.0 for s in eph.states])) <= 600.0 + 1e-3
    assert main(["export", str(path)]) == 2
    assert main(["export", str(path), "--oem", str(tmp_path / "b.oem"), "--step", "1e-6"]) == 2
    assert "use a longer step" in capsys.readouterr().err and not (tmp_path / "b.oem").exists()
    old = dict(plan, servicer={k: plan["servicer"][k] for k in ("r_km", "v_km_s")})   # before mass was recorded
    path.write_text(json.dumps(old))
    assert main(["export", str(path), "--opm", str(tmp_path / "c.opm")]) == 2
    assert "give its scenario" in capsys.readouterr().err
    assert main(["export", str(path), "--opm", str(tmp_path / "c.opm"), "--scenario", "paper_example2"]) == 0
    mass = NdmIo().from_path(tmp_path / "c.opm").body.segment.data.spacecraft_parameters.mass.value
    assert mass == builtin_scenario("paper_example2").servicer.mass_kg
