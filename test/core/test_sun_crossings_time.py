"""Sun direction against astropy, the shadow test, plane crossings against a fine sign scan, and
mission time conversions."""
import numpy as np
import pytest
from astropy.utils import iers

from msfi_core.astro import kepler
from msfi_core.astro.constants import R_EARTH
from msfi_core.astro.crossings import plane_crossings
from msfi_core.astro.sun import in_shadow, sun_direction
from msfi_core.astro.targets import KeplerTarget, TleTarget
from msfi_core.astro.timescales import MissionClock, parse_utc
from msfi_core.astro.tle import parse_tle

iers.conf.auto_download = False
ISS = ("1 25544U 98067A   21212.50000000  .00001264  00000-0  31595-4 0  9993",
       "2 25544  51.6437 184.2465 0001431 303.8130 176.8567 15.48786391295755")


def test_sun_within_002_deg_of_astropy_2000_2050():
    import astropy.units as u
    from astropy.coordinates import get_sun
    from astropy.time import Time

    rng = np.random.default_rng(9)
    t = Time("2000-01-01T00:00:00", scale="utc") + np.sort(rng.uniform(0, 50 * 365.25, 300)) * u.day
    ref = get_sun(t).cartesian.xyz.value.T
    ref /= np.linalg.norm(ref, axis=1)[:, None]
    mine = sun_direction(t.tt.jd1, t.tt.jd2)
    ang = np.degrees(np.arccos(np.clip(np.sum(mine * ref, 1), -1, 1)))
    assert ang.max() < 0.02, ang.max()
    assert np.allclose(np.linalg.norm(mine, axis=1), 1.0)


def test_cylindrical_shadow():
    s = np.array([1.0, 0.0, 0.0])
    pts = np.array([[-7000.0, 0, 0], [7000.0, 0, 0], [-7000.0, R_EARTH - 1, 0], [-7000.0, 0, R_EARTH + 1],
                    [-1e5, 0, 100.0], [0.0, 7000.0, 0]])
    assert in_shadow(pts, s).tolist() == [True, False, True, False, True, False]


def servicer_normal():
    r, v = kepler.elements_to_state(7078.14, 0.0, *np.radians([98.19, 50.97, 0.0, 0.0]))
    h = np.cross(r, v)
    return h / np.linalg.norm(h)


def check_against_scan(target, normal, horizon, clock):
    sun_at = lambda t: sun_direction(*clock.tt(t))
    c = plane_crossings(target, normal, horizon, sun_at)
    assert len(c) > 10
    assert np.all(np.abs(c.r @ normal) < 1e-2), "a reported crossing is more than 10 m off the plane"
    assert np.all(np.diff(c.t) > 0)
    grid = np.arange(0.0, horizon, 10.0)
    f = target.states(grid)[0] @ normal
    flips = np.nonzero(np.signbit(f[:-1]) != np.signbit(f[1:]))[0]
    assert len(flips) == len(c), "crossing count differs from a 10 s sign scan"
    assert np.all((c.t >= grid[flips]) & (c.t <= grid[flips + 1]))
    # lit flags: recomputed from an independent sun (astropy) with the same shadow geometry
    from astropy.coordinates import get_sun
    from astropy.time import Time
    jd1, jd2 = clock.utc(c.t)
    s = get_sun(Time(jd1, jd2, format="jd", scale="utc")).cartesian.xyz.value.T
    s /= np.linalg.norm(s, axis=1)[:, None]
    assert np.array_equal(~in_shadow(c.r, s), c.lit)
    assert np.array_equal(c.ascending, (c.v @ normal) > 0)
    return c


def test_two_body_crossings_closed_form():
    clock = MissionClock.from_iso("2021-07-31T20:00:00Z")
    normal = servicer_normal()
    for elements in ((6927.0, 0.0, 97, 140, 127, 280), (6807.0, 0.01, 97, 84, 111, 171), (7400.0, 0.05, 40, 10, 30, 5)):
        target = KeplerTarget.from_elements("t", "t", *elements)
        c = check_against_scan(target, normal, 2 * 86400.0, clock)
        assert np.all(c.ascending[1:] != c.ascending[:-1]), "nodes must alternate"


def test_sgp4_crossings_bracketed_newton():
    clock = MissionClock.from_iso("2021-07-31T20:00:00Z")
    target = TleTarget("25544", "ISS", parse_tle(*ISS), clock)
    check_against_scan(target, servicer_normal(), 2 * 86400.0, clock)
    tilted = np.array([0.3, 0.2, 0.9]) / np.linalg.norm([0.3, 0.2, 0.9])
    c = check_against_scan(target, tilted, 2 * 86400.0, clock)
    assert 0 < c.lit.sum() < len(c), "this plane has lit and shadowed crossings"


def test_candidate_window():
    clock = MissionClock.from_iso("2021-07-31T20:00:00Z")
    target = KeplerTarget.from_elements("1", "t", 6927.0, 0.0, 97, 140, 127, 280)
    c = plane_crossings(target, servicer_normal(), 3 * 86400.0, lambda t: sun_direction(*clock.tt(t)))
    idx = c.window(3600.0, 7200.0, 86400.0)
    assert idx.size > 0
    assert np.all((c.t[idx] - 3600.0 >= 7200.0) & (c.t[idx] - 3600.0 <= 86400.0) & c.lit[idx])


def test_mission_clock_round_trip_and_leap_second():
    clock = MissionClock.from_iso("2016-12-31T23:59:00Z")
    assert clock.iso(0.0) == "2016-12-31T23:59:00.000Z"
    assert clock.iso(61.0) == "2017-01-01T00:00:00.000Z"        # 2016-12-31T23:59:60 was inserted
    assert abs(clock.seconds_of_iso("2017-01-01T00:00:00Z") - 61.0) < 1e-6
    c2 = MissionClock.from_iso("2021-07-31T20:00:00Z")
    for t in (0.0, 1234.5, 5 * 86400.0 + 0.25):
        assert abs(c2.seconds_of_iso(c2.iso(t)) - t) < 1e-3


@pytest.mark.parametrize("text", ["2021-13-01T00:00:00Z", "yesterday", "2021-07-31", "2021-07-31T25:00:00Z"])
def test_bad_epochs_are_refused(text):
    with pytest.raises(ValueError, match="UTC"):
        parse_utc(text)


def test_anchored_sun_matches_its_measurement_and_moves_at_the_analytic_rate():
    import pickle

    from msfi_core.astro.sun import AnchoredSun
    clock = MissionClock.from_iso("2021-07-31T20:00:00Z")
    analytic = lambda t: sun_direction(*clock.tt(t))
    s_ref = analytic(np.array([3600.0]))[0] + np.array([0.01, -0.02, 0.005])
    s_ref /= np.linalg.norm(s_ref)
    sun = pickle.loads(pickle.dumps(AnchoredSun(clock, 3600.0, s_ref)))
    assert np.allclose(sun(np.array([3600.0]))[0], s_ref, atol=1e-12)
    t = np.array([0.0, 86400.0, 3 * 86400.0])
    moved = np.degrees(np.arccos(np.clip(np.sum(sun(t)[1:] * sun(t)[:-1], 1), -1, 1)))
    ref = np.degrees(np.arccos(np.clip(np.sum(analytic(t)[1:] * analytic(t)[:-1], 1), -1, 1)))
    assert np.allclose(moved, ref, atol=1e-6)
    assert np.allclose(np.linalg.norm(sun(t), axis=1), 1.0)
    same = AnchoredSun(clock, 100.0, analytic(np.array([100.0]))[0])
    assert np.allclose(same(t), analytic(t), atol=1e-12)
