"""The J2 model (astro/j2.py) against independent references: scipy's DOP853 at tight tolerance,
the analytic secular J2 rates, the potential's gradient, a conserved quantity, and the turning
frame's round trip."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from msfi_core.astro import j2, kepler
from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.astro.targets import J2Target
from msfi_core.astro.timescales import MissionClock

POLE = np.array([0.0011, -0.0023, 1.0]) / np.linalg.norm([0.0011, -0.0023, 1.0])


def _potential(r, pole):
    """The two-body + J2 potential U (acceleration = grad U), written from its definition."""
    rn = np.linalg.norm(r)
    s = np.dot(r, pole) / rn
    return MU_EARTH / rn * (1.0 - j2.J2 * (R_EARTH / rn) ** 2 * 0.5 * (3.0 * s * s - 1.0))


def test_acceleration_is_the_gradient_of_the_j2_potential():
    rng = np.random.default_rng(3)
    for _ in range(20):
        r = rng.normal(size=3)
        r *= rng.uniform(6700, 42000) / np.linalg.norm(r)
        h = 1e-3
        grad = np.array([(_potential(r + h * e, POLE) - _potential(r - h * e, POLE)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(j2.accel_array(r, POLE), grad, rtol=1e-6, atol=1e-11)   # J2 is ~1e-3 of it


@pytest.mark.parametrize("e", [0.001, 0.3])
def test_rk4_propagation_matches_dop853_over_a_day(e):
    a = (R_EARTH + 300.0) / (1.0 - e)
    r0, v0 = kepler.elements_to_state(a, e, *np.radians([53.0, 30.0, 40.0, 10.0]))

    def rhs(_, y):
        return np.concatenate([y[3:], j2.accel_array(y[:3], POLE)])

    ref = solve_ivp(rhs, (0, 86400.0), np.concatenate([r0, v0]), method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    r, v = j2.propagate(r0, v0, 86400.0, POLE)
    assert np.linalg.norm(r - ref[:3]) < 1e-4          # 0.1 m after a day
    assert np.linalg.norm(v - ref[3:]) < 1e-7
    # and it is not two-body: J2 moves the orbit by far more than that
    rk, _ = kepler.propagate(r0, v0, 86400.0)
    assert np.linalg.norm(rk - ref[:3]) > 100.0


def test_energy_and_polar_angular_momentum_are_conserved():
    """The J2 field is conservative and axially symmetric about the pole: energy and h . pole hold."""
    r0, v0 = kepler.elements_to_state(7000.0, 0.05, *np.radians([98.0, 10.0, 20.0, 30.0]))
    r, v = j2.propagate(r0, v0, np.linspace(0.0, 5 * 86400.0, 11), POLE)
    energy = 0.5 * np.einsum("ij,ij->i", v, v) - np.array([_potential(x, POLE) for x in r])
    hz = np.cross(r, v) @ POLE
    assert np.ptp(energy) / abs(energy[0]) < 1e-9
    assert np.ptp(hz) / abs(hz[0]) < 1e-9


@pytest.mark.parametrize("inc", [53.0, 98.0])
def test_node_drifts_at_the_secular_rate(inc):
    """Over 5 days the node of a near-circular LEO orbit moves at the analytic secular J2 rate."""
    pole = np.array([0.0, 0.0, 1.0])
    a, e = 6878.0, 0.001
    r0, v0 = kepler.elements_to_state(a, e, *np.radians([inc, 40.0, 0.0, 0.0]))
    days = 5.0
    r, v = j2.propagate(r0, v0, np.array([0.0, days * 86400.0]), pole)
    raan = [math.atan2(*(np.cross(r[k], v[k])[[0, 1]] * [1, -1])) for k in range(2)]
    drift = (raan[1] - raan[0] + math.pi) % (2 * math.pi) - math.pi
    rate, _ = j2.secular_rates(a, e, math.radians(inc))
    # osculating elements at two instants: the short-period J2 terms leave ~1e-3 rad
    assert drift == pytest.approx(rate * days * 86400.0, abs=2e-3)
    assert abs(rate * days * 86400.0) > 0.05


def test_turning_frame_round_trip_and_invariants():
    frame = j2.PrecessingFrame(POLE, math.radians(1.0) / 86400.0)
    rng = np.random.default_rng(1)
    t = rng.uniform(0, 5 * 86400.0, 7)
    r = rng.normal(size=(7, 3)) * 7000.0
    v = rng.normal(size=(7, 3)) * 7.5
    v2 = rng.normal(size=(7, 3)) * 7.5
    rf, vf = frame.into(t, r, v)
    back_r, back_v = frame.out_of(t, rf, vf)
    np.testing.assert_allclose(back_r, r, atol=1e-9)
    np.testing.assert_allclose(back_v, v, atol=1e-12)
    # a relative velocity at one point has the same length in both frames
    _, vf2 = frame.into(t, r, v2)
    np.testing.assert_allclose(np.linalg.norm(vf - vf2, axis=1), np.linalg.norm(v - v2, axis=1), rtol=1e-12)
    # a plane precessing at the frame's rate stands still in it
    plane = j2.PrecessingPlane([0.3, -0.2, 0.9], POLE, frame.rate)
    n_in_frame = frame.into(t, plane.normal(t))
    np.testing.assert_allclose(n_in_frame, np.broadcast_to(plane.n0, (7, 3)), atol=1e-12)


def test_frame_term_flies_a_kepler_orbit_of_the_turning_frame():
    """With J2 off and the frame term on, the propagator flies what a two-body orbit of the turning
    frame looks like in GCRF (the start of the leg correction's continuation)."""
    frame = j2.PrecessingFrame(POLE, math.radians(1.0) / 86400.0)
    r0, v0 = kepler.elements_to_state(7000.0, 0.02, *np.radians([60.0, 10.0, 20.0, 30.0]))
    rf0, vf0 = frame.into(0.0, r0, v0)
    t = 40000.0
    rk, vk = kepler.propagate(rf0, vf0, t)
    expect_r, expect_v = frame.out_of(t, rk, vk)
    y = np.concatenate([r0, v0])
    j2.coast(y, t, POLE, MU_EARTH, 0.0, R_EARTH, j2.H_MAX, frame.w)
    assert np.linalg.norm(y[:3] - expect_r) < 1e-4
    assert np.linalg.norm(y[3:] - expect_v) < 1e-7


def test_j2_target_states_match_one_propagation_from_the_epoch():
    clock = MissionClock.from_iso("2021-07-31T20:00:00Z")
    pole = j2.pole_at(clock)
    target = J2Target.from_elements("t", "t", 7100.0, 0.01, 45.0, 10.0, 20.0, 30.0, pole=pole)
    times = np.array([0.0, 123.4, 5000.0, 86400.0 * 2.3])
    r, v = target.states(times)
    for k, t in enumerate(times):
        rr, vv = j2.propagate(target.r0, target.v0, t, pole)
        assert np.linalg.norm(r[k] - rr) < 1e-6
        assert np.linalg.norm(v[k] - vv) < 1e-9
    # the pole of the epoch is the true pole: precession moved it about 0.12 deg from GCRF z by 2021
    tilt = math.degrees(math.acos(pole[2]))
    assert 0.08 < tilt < 0.16


@pytest.mark.parametrize("inc_deg, alt_km", [(3.0, 400.0), (28.5, 420.0), (53.0, 550.0), (97.8, 700.0)])
def test_two_body_at_the_along_track_rate_keeps_up_with_j2(inc_deg, alt_km):
    """j2.along_track_rate s: two-body motion in the turning frame with mu s^2 from (r, s v), turned
    back, stays within 110 km of two-body + J2 (a second propagator, scipy's DOP853 on the J2
    acceleration) over 30 h from a circular orbit, where plain two-body from the same state falls
    hundreds to thousands of km behind (32 deg over 20 h at 28.5 deg, 400 km); s - 1 is largest near
    the equator and falls with inclination."""
    r = R_EARTH + alt_km
    i = math.radians(inc_deg)
    r0 = np.array([r, 0.0, 0.0])
    v0 = math.sqrt(MU_EARTH / r) * np.array([0.0, math.cos(i), math.sin(i)])
    pole = np.array([0.0, 0.0, 1.0])
    frame = j2.PrecessingFrame.of_orbit(r0, v0, pole)
    s = j2.along_track_rate(r0, v0, pole, frame)
    assert 1.0005 < s < 1.01, s
    t_end = 30 * 3600.0
    sol = solve_ivp(lambda _, y: np.concatenate([y[3:], j2.accel_array(y[:3], pole)]), (0.0, t_end),
                    np.concatenate([r0, v0]), method="DOP853", rtol=1e-11, atol=1e-9, dense_output=True)
    r0f, v0f = frame.into(0.0, r0, v0)
    for t in (3 * 3600.0, 10 * 3600.0, 20 * 3600.0, t_end):
        truth = sol.sol(t)[:3]
        fast, _ = kepler.propagate(r0f, s * v0f, t, mu=MU_EARTH * s * s)
        plain, _ = kepler.propagate(r0f, v0f, t)
        assert np.linalg.norm(frame.out_of(t, fast) - truth) < 110.0, (t, np.linalg.norm(frame.out_of(t, fast) - truth))
        if t >= 10 * 3600.0:
            assert np.linalg.norm(frame.out_of(t, plain) - truth) > 150.0


def test_the_along_track_rate_falls_with_inclination():
    """s - 1 at 500 km: largest near the equator (about 0.008), about half that at 53 deg, under a
    thousandth for polar and sun-synchronous planes (the argument of latitude's J2 rate goes as
    8 cos^2 i - 2, and the turning frame's own term as cos i)."""
    pole = np.array([0.0, 0.0, 1.0])
    r = R_EARTH + 500.0
    rates = []
    for inc in (3.0, 53.0, 97.8):
        i = math.radians(inc)
        r0, v0 = np.array([r, 0.0, 0.0]), math.sqrt(MU_EARTH / r) * np.array([0.0, math.cos(i), math.sin(i)])
        rates.append(j2.along_track_rate(r0, v0, pole, j2.PrecessingFrame.of_orbit(r0, v0, pole)) - 1.0)
    assert rates[0] > 1.5 * rates[1] > 0.0 and 0.0 < rates[2] < 1e-3 and rates[0] > 0.006, rates
