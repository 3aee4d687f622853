"""Batched multi-revolution Lambert solver (Izzo's method, 2015), direction set by an orbit normal.

``solve(r1, r2, tof, normal, max_revs)`` solves N problems at once and never raises. For each
problem it returns every branch up to ``max_revs`` complete revolutions, in this order:

    branch 0: zero revolutions; branch 2m-1, 2m: m revolutions, left then right (Izzo's x-order)

with departure and arrival velocities ``v1, v2`` of shape ``(N, 1 + 2*max_revs, 3)`` and a status
``(N, 1 + 2*max_revs)``. A branch without a solution holds NaN velocities and a non-zero status:

    OK = 0             solved
    NO_SOLUTION = 1    this revolution count cannot be flown in the given time (T < T_min(m))
    SINGULAR = 2       no proper transfer: r2 along r1 (transfer angle 0 or 2 pi, whose only
                       conic is a degenerate radial line), r1 and r2 opposite but not both in the
                       plane of ``normal`` (plane undefined), or r1 == r2
    INVALID = 3        non-finite input, zero radius or normal, or time of flight <= 0
    NOT_CONVERGED = 4  the iteration did not converge (reported, never hidden)

Direction: the transfer is flown counter-clockwise about ``normal`` (the orbit normal h/|h| of the
intended motion); a transfer angle between pi and 2 pi is the long way round about that normal.
With a normal given, the 180-degree transfer is well defined, and is solved when r1 and r2 both lie
in the plane of ``normal`` (within 1e-6 rad). (The usual "+z is prograde" flag flies retrograde
planes, e.g. sun-synchronous ones, the wrong way, and cannot fix the 180-degree plane.)

``solve_best`` returns, per problem, only the branch whose departure velocity is closest to a
reference velocity (the least first impulse), optionally only among revolution counts in a window.

The kernels are numba-compiled loops over the problems (bench/kernels.py measures what that buys
over the same algorithm written as whole-array numpy); all division by zero gives NaN/inf
(``error_model="numpy"``), never an exception.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from msfi_core.astro.constants import MU_EARTH
from msfi_core.astro.kepler import perigee_radius_one
from msfi_core.jit import JIT_FAST

OK, NO_SOLUTION, SINGULAR, INVALID, NOT_CONVERGED = 0, 1, 2, 3, 4
STATUS_NAMES = {OK: "ok", NO_SOLUTION: "no_solution", SINGULAR: "singular", INVALID: "invalid",
                NOT_CONVERGED: "not_converged"}

_PLANE_TOL = 1e-6
_X_TOL_ZERO_REV = 1e-5      # Householder step tolerances in x (Izzo's), cold and warm starts alike
_X_TOL_MULTI_REV = 1e-8
_OUT_OF_BOUNDS = 1e9       # km/s added to the rank of a branch out of best_one's bounds (above any cost)
# compiled with jit.JIT_FAST: fused multiply-add and reciprocal multiplication (each within an ulp
# or two); not the flags that assume no NaN/inf (the statuses rely on them) nor reassociation.
# -16 % time for the TPC sweep.


@nb.njit(**JIT_FAST)
def _x2tof(x, lam, m):
    """Non-dimensional time of flight T(x) of the m-revolution family (Izzo 2015, Eqs. 9-20)."""
    dist = abs(x - 1.0)
    if 0.01 <= dist < 0.2:                     # Lagrange's form, accurate near x = 1
        a = 1.0 / (1.0 - x * x)
        if a > 0.0:
            alfa = 2.0 * math.acos(min(1.0, max(-1.0, x)))
            beta = 2.0 * math.asin(math.sqrt(min(1.0, lam * lam / a)))
            if lam < 0.0:
                beta = -beta
            return a * math.sqrt(a) * ((alfa - math.sin(alfa)) - (beta - math.sin(beta)) + 2.0 * math.pi * m) / 2.0
        alfa = 2.0 * math.acosh(x)
        beta = 2.0 * math.asinh(math.sqrt(-lam * lam / a))
        if lam < 0.0:
            beta = -beta
        return -a * math.sqrt(-a) * ((beta - math.sinh(beta)) - (alfa - math.sinh(alfa))) / 2.0
    e = x * x - 1.0
    rho = abs(e)
    z = math.sqrt(1.0 + lam * lam * e)
    if dist < 0.01:                            # Battin's series, at the parabola
        eta = z - lam * x
        s1 = 0.5 * (1.0 - lam - x * eta)
        total = 1.0
        term = 1.0
        for j in range(200):
            term = term * (3.0 + j) * (1.0 + j) / (2.5 + j) * s1 / (j + 1.0)
            total += term
            if abs(term) < 1e-15:
                break
        tof = (eta ** 3 * (4.0 / 3.0) * total + 4.0 * lam * eta) / 2.0
        if m > 0:
            tof += m * math.pi / rho ** 1.5
        return tof
    y = math.sqrt(rho)                          # Lancaster's form
    g = x * z - lam * e
    if e < 0.0:
        d = m * math.pi + math.acos(min(1.0, max(-1.0, g)))
    else:
        d = math.log(y * (z - lam * x) + g)
    return (x - lam * z - d / y) / e


@nb.njit(**JIT_FAST)
def _derivatives(x, tof, lam):
    lam2 = lam * lam
    lam3 = lam2 * lam
    umx2 = 1.0 - x * x
    y = math.sqrt(1.0 - lam2 * umx2)
    y2 = y * y
    y3 = y2 * y
    dt = (3.0 * tof * x - 2.0 + 2.0 * lam3 * x / y) / umx2
    ddt = (3.0 * tof + 5.0 * x * dt + 2.0 * (1.0 - lam2) * lam3 / y3) / umx2
    dddt = (7.0 * x * ddt + 8.0 * dt - 6.0 * (1.0 - lam2) * lam2 * lam3 * x / (y3 * y2)) / umx2
    return dt, ddt, dddt


@nb.njit(**JIT_FAST)
def _householder(t_target, x, lam, m, tol):
    """Solve T(x) = t_target from x; returns (x, converged, dT/dx at the last iterate before x).

    Stops when a step is below tol, or earlier when the time residual at an iterate is below
    1e-13 of the previous slope, i.e. that iterate is within about 1e-13 of the root (this saves
    the derivatives of a confirming step after a good start)."""
    dt = math.nan
    for it in range(15):
        tof = _x2tof(x, lam, m)
        delta = tof - t_target
        if it > 0 and abs(delta) <= 1e-13 * abs(dt):
            return x, math.isfinite(x), dt
        dt, ddt, dddt = _derivatives(x, tof, lam)
        dt2 = dt * dt
        xn = x - delta * (dt2 - delta * ddt / 2.0) / (dt * (dt2 - delta * ddt) + dddt * delta * delta / 6.0)
        err = abs(x - xn)
        x = xn
        if err < tol:
            return x, math.isfinite(x), dt
    return x, False, dt


@nb.njit(**JIT_FAST)
def _t_min(lam, m):
    """Minimum non-dimensional time of flight of the m-revolution family (Halley on dT/dx = 0)."""
    x = 0.0
    tmin = _x2tof(x, lam, m)
    for _ in range(12):
        dt, ddt, dddt = _derivatives(x, tmin, lam)
        xn = x
        if dt != 0.0:
            xn = x - dt * ddt / (ddt * ddt - dt * dddt / 2.0)
        err = abs(x - xn)
        x = xn
        tmin = _x2tof(x, lam, m)
        if err < 1e-13:
            break
    return tmin


@nb.njit(**JIT_FAST)
def _geometry(r1, r2, tof, nrm, mu, i, w):
    return _geometry_one(r1[i], r2[i], tof[i], nrm[i], mu, w)


@nb.njit(inline="always", **JIT_FAST)
def _geometry_one(r1, r2, t, nrm, mu, w):
    """Per-problem set-up (3-arrays in) into the scratch w (ir1 = w[0:3], ir2 = w[3:6],
    it1 = w[6:9], it2 = w[9:12]). Returns (status, lam, T, R1, R2, c, s)."""
    ir1 = w[0:3]
    ir2 = w[3:6]
    it1 = w[6:9]
    it2 = w[9:12]
    r1x, r1y, r1z = r1[0], r1[1], r1[2]
    r2x, r2y, r2z = r2[0], r2[1], r2[2]
    nx, ny, nz = nrm[0], nrm[1], nrm[2]
    rr1 = math.sqrt(r1x * r1x + r1y * r1y + r1z * r1z)
    rr2 = math.sqrt(r2x * r2x + r2y * r2y + r2z * r2z)
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    if not (math.isfinite(rr1) and math.isfinite(rr2) and math.isfinite(nn) and math.isfinite(t)) \
            or rr1 <= 0.0 or rr2 <= 0.0 or nn <= 0.0 or t <= 0.0:
        return INVALID, 0.0, 0.0, rr1, rr2, 0.0, 0.0
    nx /= nn
    ny /= nn
    nz /= nn
    ir1[0], ir1[1], ir1[2] = r1x / rr1, r1y / rr1, r1z / rr1
    ir2[0], ir2[1], ir2[2] = r2x / rr2, r2y / rr2, r2z / rr2
    hx = ir1[1] * ir2[2] - ir1[2] * ir2[1]
    hy = ir1[2] * ir2[0] - ir1[0] * ir2[2]
    hz = ir1[0] * ir2[1] - ir1[1] * ir2[0]
    sin_t = math.sqrt(hx * hx + hy * hy + hz * hz)
    cx, cy, cz = r2x - r1x, r2y - r1y, r2z - r1z
    c = math.sqrt(cx * cx + cy * cy + cz * cz)
    s = (c + rr1 + rr2) / 2.0
    if c <= 1e-12 * s:
        return SINGULAR, 0.0, 0.0, rr1, rr2, c, s
    if sin_t < _PLANE_TOL:
        if ir1[0] * ir2[0] + ir1[1] * ir2[1] + ir1[2] * ir2[2] > 0.0:   # 0 (or 2 pi): degenerate
            return SINGULAR, 0.0, 0.0, rr1, rr2, c, s
        d1 = abs(ir1[0] * nx + ir1[1] * ny + ir1[2] * nz)
        d2 = abs(ir2[0] * nx + ir2[1] * ny + ir2[2] * nz)
        if d1 >= _PLANE_TOL or d2 >= _PLANE_TOL:
            return SINGULAR, 0.0, 0.0, rr1, rr2, c, s
        hx, hy, hz = nx, ny, nz
    else:
        hx /= sin_t
        hy /= sin_t
        hz /= sin_t
    sgn = 1.0
    if hx * nx + hy * ny + hz * nz < 0.0:
        sgn = -1.0
    hx *= sgn
    hy *= sgn
    hz *= sgn
    lam = sgn * math.sqrt(max(0.0, 1.0 - c / s))
    it1[0] = hy * ir1[2] - hz * ir1[1]
    it1[1] = hz * ir1[0] - hx * ir1[2]
    it1[2] = hx * ir1[1] - hy * ir1[0]
    it2[0] = hy * ir2[2] - hz * ir2[1]
    it2[1] = hz * ir2[0] - hx * ir2[2]
    it2[2] = hx * ir2[1] - hy * ir2[0]
    big_t = math.sqrt(2.0 * mu / s ** 3) * t
    return OK, lam, big_t, rr1, rr2, c, s


@nb.njit(**JIT_FAST)
def _x_guess_zero_rev(big_t, lam):
    lam2 = lam * lam
    lam3 = lam2 * lam
    t00 = math.acos(lam) + lam * math.sqrt(1.0 - lam2)
    t1 = 2.0 / 3.0 * (1.0 - lam3)
    if big_t >= t00:
        return -(big_t - t00) / (big_t - t00 + 4.0)
    if big_t <= t1:
        return t1 * (t1 - big_t) / (0.4 * (1.0 - lam2 * lam3) * big_t) + 1.0
    return (big_t / t00) ** (math.log(2.0) / math.log(t1 / t00)) - 1.0


@nb.njit(**JIT_FAST)
def _max_revs(big_t, lam, cap):
    """Largest revolution count (<= cap) with a solution in time big_t."""
    n_max = int(math.floor(big_t / math.pi))
    if n_max > cap:
        return cap
    if n_max > 0:
        t00 = math.acos(lam) + lam * math.sqrt(1.0 - lam * lam)
        if big_t < t00 + n_max * math.pi and big_t < _t_min(lam, n_max):
            n_max -= 1
    return n_max


@nb.njit(**JIT_FAST)
def _branch_x(big_t, lam, branch):
    """Solve the x of one branch index (0: zero-rev; 2m-1 / 2m: m-rev left / right)."""
    if branch == 0:
        x, conv, _ = _householder(big_t, _x_guess_zero_rev(big_t, lam), lam, 0, _X_TOL_ZERO_REV)
        return x, conv
    m = (branch + 1) // 2
    if branch % 2 == 1:
        tmp = ((m * math.pi + math.pi) / (8.0 * big_t)) ** (2.0 / 3.0)
    else:
        tmp = ((8.0 * big_t) / (m * math.pi)) ** (2.0 / 3.0)
    x, conv, _ = _householder(big_t, (tmp - 1.0) / (tmp + 1.0), lam, m, _X_TOL_MULTI_REV)
    return x, conv


@nb.njit(**JIT_FAST)
def _branch_x_from(big_t, lam, branch, x_start):
    """_branch_x started from x_start (a neighbouring problem's root of the same branch), with
    Izzo's guess as the fallback. The start is kept only if it converges to this branch's own
    root: x > -1 for zero revolutions (T(x) is monotonic there, the root is unique); for m
    revolutions T(x) has one minimum on (-1, 1) and one root on each side of it, so the root
    must lie in (-1, 1) with dT/dx < 0 (left branch) or > 0 (right branch). The result is then
    the root the cold start finds, to the iteration's tolerance."""
    if math.isfinite(x_start):
        m = (branch + 1) // 2
        x, conv, dt = _householder(big_t, x_start, lam, m, _X_TOL_ZERO_REV if branch == 0 else _X_TOL_MULTI_REV)
        if conv:
            if branch == 0:
                if x > -1.0:
                    return x, True
            elif -1.0 < x < 1.0 and ((dt < 0.0) if branch % 2 == 1 else (dt > 0.0)):
                return x, True
    return _branch_x(big_t, lam, branch)


@nb.njit(**JIT_FAST)
def _velocities(x, lam, mu, rr1, rr2, c, s, w, v1, v2):
    gamma = math.sqrt(mu * s / 2.0)
    rho = (rr1 - rr2) / c
    sigma = math.sqrt(max(0.0, 1.0 - rho * rho))
    y = math.sqrt(1.0 - lam * lam + lam * lam * x * x)
    vr1 = gamma * ((lam * y - x) - rho * (lam * y + x)) / rr1
    vr2 = -gamma * ((lam * y - x) + rho * (lam * y + x)) / rr2
    vt = gamma * sigma * (y + lam * x)
    vt1 = vt / rr1
    vt2 = vt / rr2
    for k in range(3):
        v1[k] = vr1 * w[k] + vt1 * w[6 + k]
        v2[k] = vr2 * w[3 + k] + vt2 * w[9 + k]


@nb.njit(**JIT_FAST)
def _solve_all(r1, r2, tof, nrm, mu, max_revs, v1, v2, status):
    n = r1.shape[0]
    k = 1 + 2 * max_revs
    w = np.empty(12)
    w1 = np.empty(3)
    w2 = np.empty(3)
    for i in range(n):
        st, lam, big_t, rr1, rr2, c, s = _geometry(r1, r2, tof, nrm, mu, i, w)
        if st != OK:
            for b in range(k):
                status[i, b] = st
            continue
        n_max = _max_revs(big_t, lam, max_revs)
        for b in range(k):
            if (b + 1) // 2 > n_max:
                status[i, b] = NO_SOLUTION
                continue
            x, conv = _branch_x(big_t, lam, b)
            if not conv:
                status[i, b] = NOT_CONVERGED
                continue
            _velocities(x, lam, mu, rr1, rr2, c, s, w, w1, w2)
            for j in range(3):
                v1[i, b, j] = w1[j]
                v2[i, b, j] = w2[j]
            status[i, b] = OK


@nb.njit(**JIT_FAST)
def best_one(r1, r2, tof, nrm, vref1, vref2, mu, rev_lo, rev_hi, w, out_v1, out_v2, x_warm=None,
             rp_floor=0.0, dv_cap=math.inf):
    """The least-cost branch of one problem (3-arrays in, out_v1/out_v2 written), compiled.

    Cost: |v1 - vref1|, plus |vref2 - v2| unless vref2 is None (both impulses of a rendezvous-like
    arc; None: the first impulse alone).
    Only revolution counts in [rev_lo, rev_hi] are tried. Returns (status, branch, cost);
    w is a scratch array of 18 floats. x_warm (optional; 2 K floats, NaN: none; K >= 2 rev_hi + 1)
    carries the roots of the two previous problems of a smooth sweep (x_warm[b]: the last,
    x_warm[K + b]: the one before, per branch index b): their linear extrapolation is the start
    (see _branch_x_from; a single root is used as it is), and this problem's roots are shifted in.
    rp_floor (km) and dv_cap (km/s): a branch whose transfer orbit has its perigee radius below
    rp_floor, or one of whose impulses exceeds dv_cap, is taken only if no branch keeps both (the
    cost then ranks among such branches); the defaults rank by cost alone."""
    st, lam, big_t, rr1, rr2, c, s = _geometry_one(r1, r2, tof, nrm, mu, w)
    if st != OK:
        return st, -1, np.inf
    n_max = _max_revs(big_t, lam, rev_hi)
    best = np.inf
    best_rank = np.inf
    status = NO_SOLUTION
    branch = -1
    lo = max(0, rev_lo)
    if lo > n_max:
        return status, branch, best
    b_first = 0 if lo == 0 else 2 * lo - 1
    u1 = w[12:15]
    u2 = w[15:18]
    for bb in range(b_first, 2 * n_max + 1):
        if x_warm is None:
            x, conv = _branch_x(big_t, lam, bb)
        else:
            k_half = x_warm.shape[0] // 2
            x_last = x_warm[bb]
            x_prev = x_warm[k_half + bb]
            x_start = 2.0 * x_last - x_prev if math.isfinite(x_prev) else x_last
            x, conv = _branch_x_from(big_t, lam, bb, x_start)
            x_warm[k_half + bb] = x_last
            x_warm[bb] = x if conv else math.nan
        if not conv:
            if status != OK:
                status = NOT_CONVERGED
            continue
        _velocities(x, lam, mu, rr1, rr2, c, s, w, u1, u2)
        d0 = u1[0] - vref1[0]
        d1 = u1[1] - vref1[1]
        d2 = u1[2] - vref1[2]
        n1 = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        n2 = 0.0
        if vref2 is not None:
            e0 = vref2[0] - u2[0]
            e1 = vref2[1] - u2[1]
            e2 = vref2[2] - u2[2]
            n2 = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        cost = n1 + n2
        rank = cost
        if n1 > dv_cap or n2 > dv_cap or (rp_floor > 0.0 and perigee_radius_one(r1, u1, mu) < rp_floor):
            rank += _OUT_OF_BOUNDS
        if rank < best_rank:
            best_rank = rank
            best = cost
            branch = bb
            status = OK
            for j in range(3):
                out_v1[j] = u1[j]
                out_v2[j] = u2[j]
    return status, branch, best


@nb.njit(**JIT_FAST)
def _solve_best(r1, r2, tof, nrm, vref, vref2, mu, rev_lo, rev_hi, v1, v2, status, branch, rp_floor, dv_cap):
    w = np.empty(18)
    for i in range(r1.shape[0]):
        if vref2 is None:
            st, br, _ = best_one(r1[i], r2[i], tof[i], nrm[i], vref[i], None, mu,
                                 rev_lo[i], rev_hi[i], w, v1[i], v2[i], None, rp_floor, dv_cap)
        else:
            st, br, _ = best_one(r1[i], r2[i], tof[i], nrm[i], vref[i], vref2[i], mu,
                                 rev_lo[i], rev_hi[i], w, v1[i], v2[i], None, rp_floor, dv_cap)
        status[i] = st
        branch[i] = br


def _as_batch(r1, r2, tof, normal):
    r1 = np.asarray(r1, dtype=float)
    r2 = np.asarray(r2, dtype=float)
    tof = np.asarray(tof, dtype=float)
    normal = np.asarray(normal, dtype=float)
    shape = np.broadcast_shapes(r1.shape[:-1], r2.shape[:-1], tof.shape, normal.shape[:-1])
    flat = lambda a, last: np.ascontiguousarray(np.broadcast_to(a, shape + last).reshape((-1,) + last))
    return shape, flat(r1, (3,)), flat(r2, (3,)), flat(tof, ()), flat(normal, (3,))


def solve(r1, r2, tof, normal=(0.0, 0.0, 1.0), max_revs: int = 0, mu: float = MU_EARTH):
    """All branches up to max_revs for problems broadcast over the leading axes.

    r1, r2: ``(..., 3)`` km; tof: ``(...)`` s; normal: ``(..., 3)``. Returns v1, v2
    ``(..., 1 + 2*max_revs, 3)`` km/s and status ``(..., 1 + 2*max_revs)`` (module docstring).
    """
    if max_revs < 0:
        raise ValueError("max_revs must be >= 0")
    shape, a, b, t, nrm = _as_batch(r1, r2, tof, normal)
    k = 1 + 2 * max_revs
    v1 = np.full((a.shape[0], k, 3), np.nan)
    v2 = np.full((a.shape[0], k, 3), np.nan)
    status = np.empty((a.shape[0], k), dtype=np.int8)
    _solve_all(a, b, t, nrm, float(mu), int(max_revs), v1, v2, status)
    return v1.reshape(shape + (k, 3)), v2.reshape(shape + (k, 3)), status.reshape(shape + (k,))


def solve_best(r1, r2, tof, normal, v_ref, max_revs: int = 0, min_revs=0, v_ref2=None, rp_floor: float = 0.0,
               dv_cap: float = math.inf):
    """Per problem, the branch (revolutions in [min_revs, max_revs]) with the least |v1 - v_ref|
    (plus |v_ref2 - v2| when v_ref2 is given: the cost of both impulses); with rp_floor (km) or
    dv_cap (km/s, per impulse), the least among the branches that keep them, if there is one.

    min_revs and max_revs may be arrays over the problems. Returns v1, v2 ``(..., 3)``, status
    ``(...)`` (OK, or why no branch in the window has a solution) and branch ``(...)`` (-1: none).
    """
    shape, a, b, t, nrm = _as_batch(r1, r2, tof, normal)
    n = a.shape[0]
    vref = np.ascontiguousarray(np.broadcast_to(np.asarray(v_ref, dtype=float), shape + (3,)).reshape(n, 3))
    lo = np.ascontiguousarray(np.broadcast_to(np.asarray(min_revs, dtype=np.int64), shape).reshape(n))
    hi = np.ascontiguousarray(np.broadcast_to(np.asarray(max_revs, dtype=np.int64), shape).reshape(n))
    vref2 = (None if v_ref2 is None else
             np.ascontiguousarray(np.broadcast_to(np.asarray(v_ref2, dtype=float), shape + (3,)).reshape(n, 3)))
    v1 = np.full((n, 3), np.nan)
    v2 = np.full((n, 3), np.nan)
    status = np.empty(n, dtype=np.int8)
    branch = np.empty(n, dtype=np.int64)
    _solve_best(a, b, t, nrm, vref, vref2, MU_EARTH, lo, hi, v1, v2, status, branch, float(rp_floor), float(dv_cap))
    return v1.reshape(shape + (3,)), v2.reshape(shape + (3,)), status.reshape(shape), branch.reshape(shape)


def branch_revolutions(branch):
    """Complete revolutions of branch index b: 0 -> 0, 1, 2 -> 1, 3, 4 -> 2, ..."""
    return (np.asarray(branch) + 1) // 2
