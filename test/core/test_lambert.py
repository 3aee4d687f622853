"""Lambert: every returned branch, integrated independently (DOP853), lands on the target point."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from msfi_core.astro import kepler, lambert
from msfi_core.astro.constants import MU_EARTH


def integrate_many(r1, v1, tof):
    """Integrate each two-body arc on its own with DOP853 (rtol 1e-12): one ODE per arc, so the
    error control of one arc is not diluted by the others."""
    def rhs(_, y):
        r = y[:3]
        return np.concatenate([y[3:], -MU_EARTH * r / np.linalg.norm(r) ** 3])

    out = np.empty((r1.shape[0], 6))
    for k in range(r1.shape[0]):
        sol = solve_ivp(rhs, (0.0, tof[k]), np.concatenate([r1[k], v1[k]]), method="DOP853",
                        rtol=1e-12, atol=1e-12)
        out[k] = sol.y[:, -1]
    return out[:, :3], out[:, 3:]


def leo_geometries(rng, n, retrograde=False):
    inc = rng.uniform(95, 150, n) if retrograde else rng.uniform(0, 85, n)
    r1, v1 = kepler.elements_to_state(rng.uniform(6700, 7600, n), rng.uniform(0, 0.05, n), np.radians(inc),
                                      rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 2 * np.pi, n),
                                      rng.uniform(0, 2 * np.pi, n))
    h = np.cross(r1, v1)
    h /= np.linalg.norm(h, axis=1)[:, None]
    e1 = r1 / np.linalg.norm(r1, axis=1)[:, None]
    e2 = np.cross(h, e1)
    ang = rng.uniform(0.05, 2 * np.pi - 0.05, n)
    rad = rng.uniform(6700, 7700, n)
    r2 = rad[:, None] * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
    tof = rng.uniform(900, 8 * 3600, n)
    return r1, r2, tof, h


@pytest.mark.parametrize("retrograde", [False, True], ids=["prograde-planes", "retrograde-planes"])
def test_every_branch_lands_within_1m(retrograde):
    rng = np.random.default_rng(21 + retrograde)
    r1, r2, tof, h = leo_geometries(rng, 30, retrograde)
    v1, v2, status = lambert.solve(r1, r2, tof, h, max_revs=4)
    assert (status == lambert.OK).sum() > 80, "too few branches exist for a meaningful test"
    assert set(np.unique(status)) <= {lambert.OK, lambert.NO_SOLUTION}
    ok = np.nonzero(status == lambert.OK)
    rf, vf = integrate_many(r1[ok[0]], v1[ok], tof[ok[0]])
    miss = np.linalg.norm(rf - r2[ok[0]], axis=1)
    assert miss.max() < 1e-3, f"worst miss {miss.max() * 1e3:.3f} m"
    assert np.linalg.norm(vf - v2[ok], axis=1).max() < 1e-6
    # flown counter-clockwise about the given normal
    hh = np.cross(r1[ok[0]], v1[ok])
    assert np.all(np.einsum("ij,ij->i", hh, h[ok[0]]) > 0)
    # a branch that exists for m revolutions exists as a pair, and m = 0 always exists
    assert np.all(status[:, 0] == lambert.OK)
    assert np.array_equal(status[:, 1::2], status[:, 2::2])


def test_plus_z_convention_would_fly_sso_backwards():
    """A sun-synchronous plane (i = 98 deg): the normal is what makes the transfer prograde."""
    r1, v1 = kepler.elements_to_state(7078.0, 0.0, np.radians(98.2), 0.9, 0.0, 0.0)
    r2, _ = kepler.propagate(r1, v1, 1800.0)
    h = np.cross(r1, v1)
    v_ok, _, st = lambert.solve(r1, r2, 1800.0, h)
    v_z, _, _ = lambert.solve(r1, r2, 1800.0, (0.0, 0.0, 1.0))
    assert st.shape == (1,) and st[0] == lambert.OK     # one problem: shape (branches,)
    assert np.linalg.norm(v_ok[0] - v1) < 1e-8         # recovers the circular orbit itself
    assert np.dot(np.cross(r1, v_z[0]), h) < 0         # "+z prograde" goes the other way


def test_180_degree_transfer_in_plane_is_solved():
    r1 = np.array([7000.0, 0.0, 0.0])
    r2 = np.array([-7200.0, 0.0, 0.0])
    normal = np.array([0.0, -np.sin(0.3), np.cos(0.3)])
    v1, v2, st = lambert.solve(r1, r2, 2900.0, normal)
    assert st[0] == lambert.OK
    rf, _ = integrate_many(r1[None], v1, np.array([2900.0]))
    assert np.linalg.norm(rf[0] - r2) < 1e-3
    assert abs(np.dot(v1[0], normal)) < 1e-12


def test_singular_and_invalid_statuses():
    r1 = np.array([7000.0, 0.0, 0.0])
    cases = [
        (r1, np.array([-7200.0, 0.0, 0.0]), 2900.0, (1.0, 0.0, 0.0), lambert.SINGULAR),   # plane undefined
        (r1, np.array([14000.0, 0.0, 0.0]), 2900.0, (0.0, 0.0, 1.0), lambert.SINGULAR),   # radial, 0 deg
        (r1, r1.copy(), 2900.0, (0.0, 0.0, 1.0), lambert.SINGULAR),                       # same point
        (r1, np.array([0.0, 7000.0, 0.0]), -5.0, (0.0, 0.0, 1.0), lambert.INVALID),
        (r1, np.array([0.0, 7000.0, 0.0]), np.nan, (0.0, 0.0, 1.0), lambert.INVALID),
        (np.zeros(3), np.array([0.0, 7000.0, 0.0]), 100.0, (0.0, 0.0, 1.0), lambert.INVALID),
        (r1, np.array([0.0, 7000.0, 0.0]), 100.0, (0.0, 0.0, 0.0), lambert.INVALID),
    ]
    for a, b, t, n, want in cases:
        v1, v2, st = lambert.solve(a, b, t, n, max_revs=2)
        assert np.all(st == want), (a, b, t, n, st)
        assert np.isnan(v1).all() and np.isnan(v2).all()


def test_no_solution_when_too_little_time_for_the_revolutions():
    r1 = np.array([7000.0, 0.0, 0.0])
    r2 = np.array([0.0, 7000.0, 0.0])
    period = kepler.period(7000.0)
    v1, _, st = lambert.solve(r1, r2, 0.9 * period, (0, 0, 1), max_revs=3)
    assert st[0] == lambert.OK
    assert np.all(st[1:] == lambert.NO_SOLUTION) and np.isnan(v1[1:]).all()
    _, _, st = lambert.solve(r1, r2, 2.2 * period, (0, 0, 1), max_revs=3)
    assert np.all(st[:5] == lambert.OK) and np.all(st[5:] == lambert.NO_SOLUTION)


def test_solve_best_is_the_cheapest_branch_in_the_window():
    rng = np.random.default_rng(8)
    r1, r2, tof, h = leo_geometries(rng, 200)
    _, v_ref = kepler.elements_to_state(np.linalg.norm(r1, axis=1), 0.0, 0.0, 0.0, 0.0, 0.0)
    v_ref = v_ref[:, [2, 0, 1]] + rng.normal(0, 0.3, (200, 3))
    v1, _, st = lambert.solve(r1, r2, tof, h, max_revs=4)
    cost = np.linalg.norm(v1 - v_ref[:, None, :], axis=2)
    cost[st != lambert.OK] = np.inf
    b1, b2, bst, br = lambert.solve_best(r1, r2, tof, h, v_ref, max_revs=4)
    assert np.all(bst == lambert.OK)
    assert np.array_equal(br, np.argmin(cost, axis=1))
    assert np.allclose(b1, v1[np.arange(200), br], equal_nan=False)
    # a window of revolutions [1, 2]
    lo, hi = 1, 2
    c2 = cost.copy()
    c2[:, 0] = np.inf
    c2[:, 5:] = np.inf
    _, _, st2, br2 = lambert.solve_best(r1, r2, tof, h, v_ref, max_revs=hi, min_revs=lo)
    has = np.isfinite(c2).any(axis=1)
    assert np.array_equal(br2[has], np.argmin(c2[has], axis=1))
    assert np.all(st2[~has] == lambert.NO_SOLUTION) and np.all(br2[~has] == -1)


def test_solve_best_prefers_branches_within_the_perigee_floor_and_impulse_cap():
    rng = np.random.default_rng(11)
    n = 300
    r1, r2, tof, h = leo_geometries(rng, n)
    _, v_ref = kepler.elements_to_state(np.linalg.norm(r1, axis=1), 0.0, 0.0, 0.0, 0.0, 0.0)
    v_ref = v_ref[:, [2, 0, 1]] + rng.normal(0, 0.3, (n, 3))
    v_ref2 = rng.normal(0, 5.0, (n, 3))
    v1, v2, st = lambert.solve(r1, r2, tof, h, max_revs=4)
    ok = st == lambert.OK
    n1 = np.linalg.norm(v1 - v_ref[:, None, :], axis=2)
    n2 = np.linalg.norm(v_ref2[:, None, :] - v2, axis=2)
    cost = np.where(ok, n1 + n2, np.inf)
    rp = np.zeros(cost.shape)
    rp[ok] = kepler.perigee_radius(np.repeat(r1[:, None], v1.shape[1], 1)[ok], v1[ok])
    plain = np.argmin(cost, axis=1)
    for floor, cap in ((4000.0, np.inf), (0.0, 10.0), (3000.0, 12.0)):
        within = ok & (rp >= floor) & (n1 <= cap) & (n2 <= cap)
        some = within.any(axis=1)
        want = np.where(some, np.argmin(np.where(within, cost, np.inf), axis=1), plain)
        _, _, bst, br = lambert.solve_best(r1, r2, tof, h, v_ref, max_revs=4, v_ref2=v_ref2, rp_floor=floor,
                                           dv_cap=cap)
        assert np.all(bst == lambert.OK)
        assert np.array_equal(br, want)
        assert np.sum(br != plain) >= 5                                # the bounds changed some choices
        assert np.all(within[np.arange(n), br][some])
    _, _, _, br = lambert.solve_best(r1, r2, tof, h, v_ref, max_revs=4, v_ref2=v_ref2)
    assert np.array_equal(br, plain)                                   # no bounds: the least cost


def test_warm_start_from_the_other_root_still_finds_its_own_branch():
    # m-revolution families have two roots of T(x) = T; a start at the other root (the worst
    # warm start a sweep can hand over) must still return this branch's root, as a cold start does
    rng = np.random.default_rng(31)
    r1, r2, tof, h = leo_geometries(rng, 40)
    w = np.empty(18)
    checked = 0
    for k in range(40):
        st, lam, big_t, *_ = lambert._geometry_one(r1[k], r2[k], tof[k] * 3.0, h[k], MU_EARTH, w)
        assert st == lambert.OK
        for m in range(1, lambert._max_revs(big_t, lam, 6) + 1):
            x_left, ok_l = lambert._branch_x(big_t, lam, 2 * m - 1)
            x_right, ok_r = lambert._branch_x(big_t, lam, 2 * m)
            assert ok_l and ok_r and x_left < x_right
            for start in (x_right, x_left, 0.0, -0.999, 0.999, np.nan):
                xl, cl = lambert._branch_x_from(big_t, lam, 2 * m - 1, start)
                xr, cr = lambert._branch_x_from(big_t, lam, 2 * m, start)
                assert cl and cr
                assert abs(xl - x_left) < 1e-9 and abs(xr - x_right) < 1e-9
                checked += 1
    assert checked > 100


@pytest.mark.parametrize("tof_periods", [0.6, 2.3, 5.05])
def test_sweep_with_warm_starts_equals_cold_starts(tof_periods):
    # the TPC sweep's use: r1 moves along an orbit through a whole period (the transfer angle wraps
    # through 0 / 2 pi), the time of flight shrinks, branches appear and vanish (T near T_min)
    r0, v0 = kepler.elements_to_state(7000.0, 0.02, 0.9, 0.3, 0.2, 0.0)
    per = kepler.period(7000.0)
    r2, _ = kepler.elements_to_state(7300.0, 0.0, 0.9, 0.3, 0.0, 2.0)
    h = np.cross(r0, v0)
    h /= np.linalg.norm(h)
    t_end = tof_periods * per + per
    ts = np.linspace(0.0, per, 89)
    r1s, v1s = kepler.propagate(r0, v0, ts)
    x_warm = np.full(2 * 21, np.nan)
    w = np.empty(18)
    out = [np.empty(3) for _ in range(4)]
    seen_branches = set()
    for k in range(ts.size):
        args = (r1s[k], r2, t_end - ts[k], h, v1s[k], None, MU_EARTH, 0, 10, w)
        st_c, br_c, cost_c = lambert.best_one(*args, out[0], out[1])
        st_w, br_w, cost_w = lambert.best_one(*args, out[2], out[3], x_warm)
        assert (st_c, br_c) == (st_w, br_w)
        assert abs(cost_c - cost_w) < 1e-9
        assert np.allclose(out[0], out[2], atol=1e-9) and np.allclose(out[1], out[3], atol=1e-9)
        seen_branches.add(br_c)
    assert len(seen_branches) >= 2 or tof_periods < 1
