"""The analytic feasible sets of IC repair against brute force: every constraint evaluated
directly on a dense speed grid, for random geometries (hypothesis) and the quadratics' edge cases."""
import math

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.model.repair import MAX_IV, clamp_to_set, feasible_speeds, gamma_interval

GRID = np.linspace(0.0, 16.0, 320_001)          # 0.05 m/s spacing


def direct(gamma, r, vt, s, n, rel_max, asl_min, e_max, rp_min, v_min, v_max):
    """Membership of every grid speed, from the constraints themselves (no algebra)."""
    x = r / np.linalg.norm(r)
    y = np.cross(n, x)
    y /= np.linalg.norm(y)
    u = math.cos(gamma) * x + math.sin(gamma) * y
    v = GRID[:, None] * u                                     # servicer velocity, (N, 3)
    d = v - vt
    rel = np.linalg.norm(d, axis=1)
    with np.errstate(all="ignore"):
        asl = np.arccos(np.clip(d @ s / rel, -1, 1))
    h = np.cross(r, v)
    evec = np.cross(v, h) / MU_EARTH - x
    e = np.linalg.norm(evec, axis=1)
    p = np.sum(h * h, axis=1) / MU_EARTH
    rp = p / (1 + e)
    ok = (GRID >= v_min) & (GRID <= v_max) & (asl >= asl_min) & (e <= e_max) & (rp >= rp_min)
    if math.isfinite(rel_max):
        ok &= rel <= rel_max
    return ok


def analytic(intervals):
    inside = np.zeros(GRID.shape, dtype=bool)
    for lo, hi in intervals:
        inside |= (GRID >= lo) & (GRID <= hi)
    return inside


def near_boundary(intervals, tol=1e-4):
    near = np.zeros(GRID.shape, dtype=bool)
    for lo, hi in intervals:
        for b in (lo, hi):
            if math.isfinite(b):
                near |= np.abs(GRID - b) < tol
    return near


def unit(rng_vec):
    v = np.asarray(rng_vec, dtype=float)
    return v / np.linalg.norm(v)


def geometry(rdir, ndir, vtdir, sdir, radius, vt_speed):
    """(r, plane normal, target velocity, sun) of a random flyby, or None if the plane is degenerate."""
    r = unit(rdir) * radius
    n = np.cross(r, unit(ndir))
    if np.linalg.norm(n) < 1e-3:
        return None
    return r, unit(n), unit(vtdir) * vt_speed, unit(sdir)


vectors = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(lambda t: sum(x * x for x in t) > 0.05)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rdir=vectors, ndir=vectors, vtdir=vectors, sdir=vectors,
       radius=st.floats(6600, 8000), vt_speed=st.floats(6.5, 8.0),
       gamma=st.floats(0.01, math.pi - 0.01),
       rel_max=st.one_of(st.just(math.inf), st.floats(1.0, 16.0)),
       asl_min_deg=st.floats(0.0, 130.0), e_max=st.floats(0.05, 0.95),
       rp_alt=st.floats(-100.0, 1500.0), v_max=st.floats(5.0, 16.0))
def test_speed_set_equals_direct_evaluation(rdir, ndir, vtdir, sdir, radius, vt_speed, gamma, rel_max,
                                            asl_min_deg, e_max, rp_alt, v_max):
    geo = geometry(rdir, ndir, vtdir, sdir, radius, vt_speed)
    if geo is None:
        return
    r, n, vt, s = geo
    rp_min = R_EARTH + rp_alt
    args = dict(rel_max=rel_max, asl_min=math.radians(asl_min_deg), e_max=e_max, rp_min=rp_min,
                v_min=0.0, v_max=v_max)
    iv = feasible_speeds(gamma, r, vt, s, n, **args)
    want = direct(gamma, r, vt, s, n, args["rel_max"], args["asl_min"], e_max, rp_min, 0.0, v_max)
    got = analytic(iv)
    mask = ~near_boundary(iv)
    assert np.array_equal(got[mask], want[mask]), (iv, np.nonzero(got[mask] != want[mask])[0][:5])
    # every interval is non-empty, sorted and disjoint
    for (a, b), (c, _) in zip(iv, iv[1:]):
        assert a <= b < c


def test_quadratic_edge_cases():
    r = np.array([7000.0, 0.0, 0.0])
    n = np.array([0.0, 0.0, 1.0])
    vt = np.array([0.0, 0.0, 7.5])
    cases = [
        # sun along the flight direction u at gamma = 90 deg: s.u = 1, a2 = 1 - cos^2 > 0
        (np.array([0.0, 1.0, 0.0]), math.radians(50.0)),
        # s.u = cos(alpha_min) exactly: a2 = 0, Q linear
        (unit([0.0, math.cos(math.radians(50.0)), math.sin(math.radians(50.0))]), math.radians(50.0)),
        # sun perpendicular to both u and v_t: q constant 0
        (np.array([1.0, 0.0, 0.0]), math.radians(50.0)),
        # alpha_min = 0 (no ASL constraint) and alpha_min = 90 deg (cos = 0)
        (np.array([0.0, 1.0, 0.0]), 0.0),
        (np.array([0.0, 1.0, 0.0]), math.pi / 2),
        (np.array([0.0, -1.0, 0.0]), math.radians(120.0)),
    ]
    for s, asl_min in cases:
        iv = feasible_speeds(math.pi / 2, r, vt, s, n, rel_max=math.inf, asl_min=asl_min, e_max=0.7,
                             rp_min=6578.137, v_min=0.0, v_max=11.2)
        want = direct(math.pi / 2, r, vt, s, n, math.inf, asl_min, 0.7, 6578.137, 0.0, 11.2)
        mask = ~near_boundary(iv)
        assert np.array_equal(analytic(iv)[mask], want[mask]), (s, asl_min, iv)


def test_gamma_interval_against_sampling():
    rng = np.random.default_rng(2)
    for _ in range(200):
        r = rng.uniform(6600, 8000)
        rp = R_EARTH + rng.uniform(0, 1000)
        e_max = rng.uniform(0.05, 0.95)
        lo, hi = gamma_interval(r, rp, math.radians(75), math.radians(105), e_max)
        g = np.linspace(0, math.pi, 20001)
        feasible = (g >= math.radians(75)) & (g <= math.radians(105)) & (np.sin(g) ** 2 >= 1 - e_max ** 2) \
            & (np.sin(g) > rp / r) & (rp < r)
        if np.isnan(lo):
            assert not feasible.any()
            continue
        claimed = (g >= lo) & (g <= hi)
        away = (np.abs(g - lo) > 1e-4) & (np.abs(g - hi) > 1e-4)
        assert np.array_equal(feasible[away], claimed[away])


def test_clamp_to_nearest_boundary():
    lo = np.array([1.0, 5.0, 0, 0, 0, 0, 0, 0])
    hi = np.array([2.0, 6.0, 0, 0, 0, 0, 0, 0])
    assert clamp_to_set(1.5, lo, hi, 2) == 1.5
    # outside: the nearest boundary, 1e-9 km/s inside it
    assert 1.0 < clamp_to_set(0.2, lo, hi, 2) <= 1.0 + 1e-9
    assert 2.0 - 1e-9 <= clamp_to_set(3.0, lo, hi, 2) < 2.0
    assert 5.0 < clamp_to_set(4.2, lo, hi, 2) <= 5.0 + 1e-9
    assert 6.0 - 1e-9 <= clamp_to_set(9.0, lo, hi, 2) < 6.0
    assert math.isnan(clamp_to_set(9.0, lo, hi, 0))
    point = np.array([3.0, 0, 0, 0, 0, 0, 0, 0])
    assert clamp_to_set(1.0, point, point, 1) == 3.0          # a single-point set


SPEEDS = np.linspace(0.0, 16.0, 2001)           # 8 m/s: the brute-force reference of angle search


def feasible_angles(angles, r, vt, s, n, rel_max, asl_min, e_max, rp_min, v_min, v_max):
    """For each flight-direction angle, whether any speed of SPEEDS meets every constraint,
    evaluated directly (no algebra)."""
    x = r / np.linalg.norm(r)
    y = np.cross(n, x)
    y /= np.linalg.norm(y)
    u = np.cos(angles)[:, None] * x + np.sin(angles)[:, None] * y           # (m, 3)
    v = SPEEDS[:, None, None] * u[None]                                      # (k, m, 3)
    d = v - vt
    rel = np.linalg.norm(d, axis=2)
    with np.errstate(all="ignore"):
        asl = np.arccos(np.clip(d @ s / rel, -1, 1))
    h = np.cross(r, v)
    e = np.linalg.norm(np.cross(v, h) / MU_EARTH - x, axis=2)
    rp = np.sum(h * h, axis=2) / MU_EARTH / (1 + e)
    ok = (SPEEDS[:, None] >= v_min) & (SPEEDS[:, None] <= v_max) & (asl >= asl_min) & (e <= e_max) & (rp >= rp_min)
    if math.isfinite(rel_max):
        ok &= rel <= rel_max
    return ok.any(axis=0)


def meets_every_ic(gamma, speed, r, vt, s, n, rel_max, asl_min, e_max, rp_min, v_min, v_max):
    x = r / np.linalg.norm(r)
    y = np.cross(n, x)
    y /= np.linalg.norm(y)
    v = speed * (math.cos(gamma) * x + math.sin(gamma) * y)
    d = v - vt
    rel = np.linalg.norm(d)
    asl = math.acos(max(-1.0, min(1.0, float(d @ s) / rel)))
    h = np.cross(r, v)
    e = np.linalg.norm(np.cross(v, h) / MU_EARTH - x)
    rp = float(h @ h) / MU_EARTH / (1 + e)
    # ASL to 1e-7 rad (6e-6 deg): the closed-form ends of a speed set are exact to ~1e-7 km/s, and
    # where the sun angle changes slowly with speed the repaired speed (1e-9 km/s inside an end) can
    # sit that much outside the ASL bound (the pinned example below: 2.6e-8 rad at a 90 deg bound)
    return (v_min - 1e-12 <= speed <= v_max + 1e-12 and rel <= rel_max + 1e-9 and asl >= asl_min - 1e-7
            and e <= e_max + 1e-9 and rp >= rp_min - 1e-6)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@example(rdir=(0.0, 0.0, 1.0), ndir=(-1.0, 0.0, 0.0), vtdir=(-1.0, 0.0, 0.015625), sdir=(1.0, 0.0, 1.0),
         radius=7359.0, vt_speed=7.0, where=0.0, rel_max=math.inf, asl_min_deg=90.0, rp_alt=100.0, v0=5.0)
@given(rdir=vectors, ndir=vectors, vtdir=vectors, sdir=vectors,
       radius=st.floats(6600, 7600), vt_speed=st.floats(6.8, 8.0), where=st.floats(0.0, 1.0),
       rel_max=st.one_of(st.just(math.inf), st.floats(6.0, 14.0)), asl_min_deg=st.floats(20.0, 90.0),
       rp_alt=st.floats(100.0, 400.0), v0=st.floats(5.0, 11.0))
def test_angle_search_against_the_dense_grid(rdir, ndir, vtdir, sdir, radius, vt_speed, where, rel_max,
                                             asl_min_deg, rp_alt, v0):
    """The angle search of IC repair: a repaired flyby meets every IC; no angle of its scan grid
    nearer to the gene's angle is feasible (brute force); a feasible angle of a 2x denser grid is
    never missed by more than one scan step."""
    from msfi_core.model.repair import ANGLE_SCAN, clamp_to_set, nearest_feasible
    geo = geometry(rdir, ndir, vtdir, sdir, radius, vt_speed)
    if geo is None:
        return
    r, n, vt, s = geo
    rp_min = R_EARTH + rp_alt
    e_max = 0.7
    glo, ghi = gamma_interval(radius, rp_min, math.radians(75), math.radians(105), e_max)
    if math.isnan(glo):
        return
    gamma = glo + where * (ghi - glo)
    args = (r, vt, s, n, rel_max, math.radians(asl_min_deg), e_max, rp_min, 0.0, 11.2)
    kw = dict(rel_max=rel_max, asl_min=math.radians(asl_min_deg), e_max=e_max, rp_min=rp_min, v_min=0.0, v_max=11.2)
    a, iv = nearest_feasible(gamma, glo, ghi, r, vt, s, n, **kw)
    grid = np.concatenate([[gamma], np.minimum(glo + np.arange(ANGLE_SCAN) * (ghi - glo) / (ANGLE_SCAN - 1), ghi)])
    ref = feasible_angles(grid, *args)
    if math.isnan(a):
        assert not ref.any(), "a feasible angle of the scan grid was missed"
    else:
        lo = np.array([b[0] for b in iv] + [0.0] * (MAX_IV - len(iv)))
        hi = np.array([b[1] for b in iv] + [0.0] * (MAX_IV - len(iv)))
        speed = clamp_to_set(v0, lo, hi, len(iv))
        assert meets_every_ic(a, speed, *args), (a, speed, iv)
        nearer = np.abs(grid - gamma) < abs(a - gamma) - 1e-12
        assert not ref[nearer].any(), "a nearer feasible angle of the scan grid was skipped"
    dense = np.linspace(glo, ghi, 2 * (ANGLE_SCAN - 1) + 1)
    dense_ok = feasible_angles(dense, *args)
    if dense_ok.any():
        step = (ghi - glo) / (ANGLE_SCAN - 1)
        nearest = np.min(np.abs(dense[dense_ok] - gamma))
        if math.isnan(a):
            assert np.ptp(dense[dense_ok]) < step, "a feasible band wider than a scan step was missed"
        else:
            assert abs(a - gamma) <= nearest + step + 1e-12


def test_angle_search_takes_the_nearest_feasible_grid_angle():
    """Genes just outside a feasible band, on either side: the search returns the band's edge
    angle of the scan grid (brute force finds the band), not one farther in."""
    from msfi_core.model.repair import ANGLE_SCAN, nearest_feasible
    rng = np.random.default_rng(4)
    checked = 0
    while checked < 12:
        r = unit(rng.normal(size=3)) * rng.uniform(6700, 7400)
        n = unit(np.cross(r, unit(rng.normal(size=3))))
        vt = unit(rng.normal(size=3)) * rng.uniform(7.0, 7.8)
        s = unit(rng.normal(size=3))
        rp_min = R_EARTH + 200.0
        glo, ghi = gamma_interval(np.linalg.norm(r), rp_min, math.radians(75), math.radians(105), 0.7)
        kw = dict(rel_max=10.5, asl_min=math.radians(50.0), e_max=0.7, rp_min=rp_min, v_min=0.0, v_max=11.2)
        grid = np.minimum(glo + np.arange(ANGLE_SCAN) * (ghi - glo) / (ANGLE_SCAN - 1), ghi)
        ok = np.array([bool(feasible_speeds(g, r, vt, s, n, **kw)) for g in grid])
        edges = np.nonzero(ok[1:] != ok[:-1])[0]
        if edges.size == 0:
            continue
        step = grid[1] - grid[0]
        for e in edges[:2]:
            inside = e + 1 if ok[e + 1] else e          # the feasible grid angle at this edge
            outside = e if ok[e + 1] else e + 1
            gamma = grid[outside] + 0.4 * step * (outside - inside)      # just outside the band
            if feasible_speeds(gamma, r, vt, s, n, **kw):
                continue
            a, iv = nearest_feasible(gamma, glo, ghi, r, vt, s, n, **kw)
            others = grid[ok & (np.abs(grid - gamma) < abs(grid[inside] - gamma) - 1e-12)]
            if others.size:                              # a second band nearer on the other side
                continue
            assert abs(a - grid[inside]) < 1e-12 and iv, (a, grid[inside])
            assert feasible_angles(np.array([a]), r, vt, s, n, 10.5, math.radians(50.0), 0.7, rp_min, 0.0, 11.2)[0] \
                or iv[0][1] - iv[0][0] < 0.008                       # the reference's 8 m/s grid
            checked += 1
