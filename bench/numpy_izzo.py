"""Baseline for bench/kernels.py only: the same Izzo algorithm as msfi_core.astro.lambert written as
whole-array numpy operations (no compiled loop). It exists to show, side by side, what the
compiled kernel buys; the product uses msfi_core.astro.lambert.

Original module doc follows.

Batched multi-revolution Lambert solver (Izzo's method, 2015), direction set by an orbit normal.

``solve(r1, r2, tof, normal, max_revs)`` solves N problems at once and never raises. For each
problem it returns every branch up to ``max_revs`` complete revolutions, in this order:

    branch 0: zero revolutions; branch 2m-1, 2m: m revolutions, left then right (Izzo's x-order)

with departure and arrival velocities ``v1, v2`` of shape ``(N, 1 + 2*max_revs, 3)`` and a status
``(N, 1 + 2*max_revs)``. A branch that has no solution holds NaN velocities and a non-zero status:

    OK = 0             solved (Householder converged)
    NO_SOLUTION = 1    this revolution count cannot be flown in the given time (T < T_min(m))
    SINGULAR = 2       the transfer plane is undefined: r1 and r2 (anti)parallel and not both
                       perpendicular to ``normal``, or r1 == r2
    INVALID = 3        non-finite input, zero radius, or time of flight <= 0
    NOT_CONVERGED = 4  the iteration did not converge (not seen in tests; reported, not hidden)

Direction: the transfer is flown counter-clockwise about ``normal`` (the orbit normal h/|h| of
the intended motion). A transfer angle between pi and 2 pi is the long way round about that normal.
With a given normal, the 180-degree transfer is well defined and solved when r1 and r2 both lie in
the plane of ``normal`` (within 1e-6 rad); the usual "+z is prograde" convention instead flies
retrograde planes (sun-synchronous orbits) the wrong way and cannot fix the 180-degree plane.
"""
from __future__ import annotations

import numpy as np

MU_EARTH = 398600.4418

OK, NO_SOLUTION, SINGULAR, INVALID, NOT_CONVERGED = 0, 1, 2, 3, 4
STATUS_NAMES = {OK: "ok", NO_SOLUTION: "no_solution", SINGULAR: "singular", INVALID: "invalid",
                NOT_CONVERGED: "not_converged"}

_PLANE_TOL = 1e-6     # sin(transfer angle) below which the plane is taken from `normal`
_BATTIN, _LAGRANGE = 0.01, 0.2


def _x2tof(x, lam, m):
    """Non-dimensional time of flight T(x) for m revolutions (x, lam arrays; m int or array)."""
    lam2 = lam * lam
    e = x * x - 1.0
    rho = np.abs(e)
    z = np.sqrt(1.0 + lam2 * e)
    y = np.sqrt(rho)
    g = x * z - lam * e
    with np.errstate(all="ignore"):
        ell = e < 0
        d = np.where(ell, m * np.pi + np.arccos(np.clip(g, -1.0, 1.0)),
                     np.log(np.abs(y * (z - lam * x) + g)))
        tof = (x - lam * z - d / y) / e
    dist = np.abs(x - 1.0)
    near = dist < _LAGRANGE
    if np.any(near):
        idx = np.nonzero(near)
        xs, ls = x[idx], lam[idx]
        ms = m[idx] if np.ndim(m) else m
        tof = np.array(tof, copy=True)
        tof[idx] = np.where(dist[idx] < _BATTIN, _tof_battin(xs, ls, ms), _tof_lagrange(xs, ls, ms))
    return tof


def _tof_lagrange(x, lam, m):
    with np.errstate(all="ignore"):
        a = 1.0 / (1.0 - x * x)
        sgn = np.where(lam < 0, -1.0, 1.0)
        alfa_e = 2.0 * np.arccos(np.clip(x, -1.0, 1.0))
        beta_e = sgn * 2.0 * np.arcsin(np.sqrt(np.clip(lam * lam / a, 0.0, 1.0)))
        tof_e = a * np.sqrt(a) * ((alfa_e - np.sin(alfa_e)) - (beta_e - np.sin(beta_e)) + 2.0 * np.pi * m) / 2.0
        alfa_h = 2.0 * np.arccosh(np.maximum(x, 1.0))
        beta_h = sgn * 2.0 * np.arcsinh(np.sqrt(np.maximum(-lam * lam / a, 0.0)))
        tof_h = -a * np.sqrt(-a) * ((beta_h - np.sinh(beta_h)) - (alfa_h - np.sinh(alfa_h))) / 2.0
    return np.where(a > 0, tof_e, tof_h)


def _tof_battin(x, lam, m):
    e = x * x - 1.0
    rho = np.abs(e)
    z = np.sqrt(1.0 + lam * lam * e)
    eta = z - lam * x
    s1 = 0.5 * (1.0 - lam - x * eta)
    # Gauss hypergeometric 2F1(3, 1; 5/2; s1), |s1| < 1 here
    total = np.ones_like(s1)
    term = np.ones_like(s1)
    for j in range(200):
        term = term * (3.0 + j) * (1.0 + j) / (2.5 + j) * s1 / (j + 1.0)
        total = total + term
        if np.all(np.abs(term) < 1e-15):
            break
    q = 4.0 / 3.0 * total
    with np.errstate(all="ignore"):
        rev = np.where(m > 0, m * np.pi / rho ** 1.5, 0.0)
    return (eta ** 3 * q + 4.0 * lam * eta) / 2.0 + rev


def _derivatives(x, tof, lam):
    lam2 = lam * lam
    lam3 = lam2 * lam
    umx2 = 1.0 - x * x
    y = np.sqrt(1.0 - lam2 * umx2)
    y2 = y * y
    y3 = y2 * y
    dt = (3.0 * tof * x - 2.0 + 2.0 * lam3 * x / y) / umx2
    ddt = (3.0 * tof + 5.0 * x * dt + 2.0 * (1.0 - lam2) * lam3 / y3) / umx2
    dddt = (7.0 * x * ddt + 8.0 * dt - 6.0 * (1.0 - lam2) * lam2 * lam3 * x / (y3 * y2)) / umx2
    return dt, ddt, dddt


def _householder(t_target, x, lam, m, tol, max_iter=15):
    """Solve T(x) = t_target for the arrays given; returns (x, converged)."""
    x = x.copy()
    active = np.ones(x.shape, dtype=bool)
    for _ in range(max_iter):
        idx = np.nonzero(active)[0]
        if idx.size == 0:
            break
        xa, la = x[idx], lam[idx]
        ma = m[idx] if np.ndim(m) else m
        tof = _x2tof(xa, la, ma)
        dt, ddt, dddt = _derivatives(xa, tof, la)
        delta = tof - t_target[idx]
        dt2 = dt * dt
        with np.errstate(all="ignore"):
            xn = xa - delta * (dt2 - delta * ddt / 2.0) / (dt * (dt2 - delta * ddt) + dddt * delta * delta / 6.0)
        err = np.abs(xa - xn)
        x[idx] = xn
        done = ~(err > tol)          # NaN counts as done; caught by the finite check below
        active[idx[done]] = False
    return x, ~active & np.isfinite(x)


def _t_min(lam, m, max_iter=12):
    """Minimum non-dimensional time of flight of the m-revolution branch (Halley on dT/dx = 0)."""
    x = np.zeros_like(lam)
    tmin = _x2tof(x, lam, m)
    for _ in range(max_iter):
        dt, ddt, dddt = _derivatives(x, tmin, lam)
        with np.errstate(all="ignore"):
            xn = np.where(dt != 0, x - dt * ddt / (ddt * ddt - dt * dddt / 2.0), x)
        err = np.abs(x - xn)
        x = xn
        tmin = _x2tof(x, lam, m)
        if np.all(~(err > 1e-13)):
            break
    return tmin


def solve(r1, r2, tof, normal=(0.0, 0.0, 1.0), max_revs: int = 0, mu: float = MU_EARTH):
    """Solve N Lambert problems; see the module docstring. Returns (v1, v2, status).

    r1, r2: ``(N, 3)`` km (or ``(3,)``); tof: ``(N,)`` s; normal: ``(N, 3)`` or ``(3,)``.
    """
    r1 = np.atleast_2d(np.asarray(r1, dtype=float))
    r2 = np.atleast_2d(np.asarray(r2, dtype=float))
    tof = np.atleast_1d(np.asarray(tof, dtype=float))
    n = max(r1.shape[0], r2.shape[0], tof.shape[0])
    r1 = np.broadcast_to(r1, (n, 3))
    r2 = np.broadcast_to(r2, (n, 3))
    tof = np.broadcast_to(tof, (n,))
    nrm = np.broadcast_to(np.atleast_2d(np.asarray(normal, dtype=float)), (n, 3))
    k = 1 + 2 * max_revs
    v1 = np.full((n, k, 3), np.nan)
    v2 = np.full((n, k, 3), np.nan)
    status = np.full((n, k), INVALID, dtype=np.int8)

    with np.errstate(all="ignore"):
        rr1 = np.sqrt(np.einsum("ij,ij->i", r1, r1))
        rr2 = np.sqrt(np.einsum("ij,ij->i", r2, r2))
        nn = np.sqrt(np.einsum("ij,ij->i", nrm, nrm))
        valid = (np.isfinite(r1).all(1) & np.isfinite(r2).all(1) & np.isfinite(tof) & np.isfinite(nrm).all(1)
                 & (rr1 > 0) & (rr2 > 0) & (tof > 0) & (nn > 0))
        ir1 = r1 / rr1[:, None]
        ir2 = r2 / rr2[:, None]
        nu = nrm / nn[:, None]
        cross = np.cross(ir1, ir2)
        sin_t = np.sqrt(np.einsum("ij,ij->i", cross, cross))
        chord = r2 - r1
        c = np.sqrt(np.einsum("ij,ij->i", chord, chord))
        s = (c + rr1 + rr2) / 2.0
        degenerate = sin_t < _PLANE_TOL
        in_plane = (np.abs(np.einsum("ij,ij->i", ir1, nu)) < _PLANE_TOL) & (np.abs(np.einsum("ij,ij->i", ir2, nu)) < _PLANE_TOL)
        singular = valid & ((degenerate & ~in_plane) | (c <= 1e-12 * s))
        ok = valid & ~singular
        ih = np.where(degenerate[:, None], nu, cross / sin_t[:, None])
        sgn = np.where(np.einsum("ij,ij->i", ih, nu) < 0, -1.0, 1.0)
        ih = ih * sgn[:, None]
        lam = sgn * np.sqrt(np.clip(1.0 - c / s, 0.0, 1.0))
        it1 = np.cross(ih, ir1)
        it2 = np.cross(ih, ir2)
        t = np.sqrt(2.0 * mu / s ** 3) * tof
    status[singular] = SINGULAR

    idx = np.nonzero(ok)[0]
    if idx.size == 0:
        return v1, v2, status
    lam_o, t_o = lam[idx], t[idx]
    lam2 = lam_o * lam_o
    lam3 = lam2 * lam_o
    t00 = np.arccos(lam_o) + lam_o * np.sqrt(1.0 - lam2)
    t1 = 2.0 / 3.0 * (1.0 - lam3)

    xs = np.full((idx.size, k), np.nan)
    conv = np.zeros((idx.size, k), dtype=bool)
    exists = np.zeros((idx.size, k), dtype=bool)

    # zero revolutions: always exists
    with np.errstate(all="ignore"):
        x0 = np.where(t_o >= t00, -(t_o - t00) / (t_o - t00 + 4.0),
                      np.where(t_o <= t1, t1 * (t1 - t_o) / (0.4 * (1.0 - lam2 * lam3) * t_o) + 1.0,
                               (t_o / t00) ** (np.log(2.0) / np.log(t1 / t00)) - 1.0))
    xs[:, 0], conv[:, 0] = _householder(t_o, x0, lam_o, 0, 1e-5)
    exists[:, 0] = True

    # m revolutions: exists when T >= T_min(m); only the highest feasible m needs the T_min test
    n_max = np.floor(t_o / np.pi).astype(int)
    for m in range(1, max_revs + 1):
        has = n_max >= m
        top = has & (n_max == m) & (t_o < t00 + m * np.pi)
        if np.any(top):
            j = np.nonzero(top)[0]
            has[j[t_o[j] < _t_min(lam_o[j], m)]] = False
        j = np.nonzero(has)[0]
        if j.size == 0:
            continue
        tj = t_o[j]
        tmp = ((m * np.pi + np.pi) / (8.0 * tj)) ** (2.0 / 3.0)
        xl, cl = _householder(tj, (tmp - 1.0) / (tmp + 1.0), lam_o[j], m, 1e-8)
        tmp = ((8.0 * tj) / (m * np.pi)) ** (2.0 / 3.0)
        xr, cr = _householder(tj, (tmp - 1.0) / (tmp + 1.0), lam_o[j], m, 1e-8)
        xs[j, 2 * m - 1], conv[j, 2 * m - 1] = xl, cl
        xs[j, 2 * m], conv[j, 2 * m] = xr, cr
        exists[j, 2 * m - 1] = exists[j, 2 * m] = True

    # velocities from x
    gamma = np.sqrt(mu * s[idx] / 2.0)
    rho = (rr1[idx] - rr2[idx]) / c[idx]
    sigma = np.sqrt(np.clip(1.0 - rho * rho, 0.0, None))
    la = lam_o[:, None]
    with np.errstate(all="ignore"):
        y = np.sqrt(1.0 - la * la + la * la * xs * xs)
        vr1 = gamma[:, None] * ((la * y - xs) - rho[:, None] * (la * y + xs)) / rr1[idx, None]
        vr2 = -gamma[:, None] * ((la * y - xs) + rho[:, None] * (la * y + xs)) / rr2[idx, None]
        vt = (gamma * sigma)[:, None] * (y + la * xs)
        vt1 = vt / rr1[idx, None]
        vt2 = vt / rr2[idx, None]
    good = exists & conv
    sol1 = vr1[..., None] * ir1[idx, None, :] + vt1[..., None] * it1[idx, None, :]
    sol2 = vr2[..., None] * ir2[idx, None, :] + vt2[..., None] * it2[idx, None, :]
    sol1[~good] = np.nan
    sol2[~good] = np.nan
    v1[idx] = sol1
    v2[idx] = sol2
    st = np.where(good, OK, np.where(exists, NOT_CONVERGED, NO_SOLUTION)).astype(np.int8)
    status[idx] = st
    return v1, v2, status


def solve_one(r1, r2, tof, normal=(0.0, 0.0, 1.0), max_revs: int = 0, mu: float = MU_EARTH):
    """Scalar convenience: list of (branch, revs, v1, v2) for the branches that exist."""
    v1, v2, st = solve(np.asarray(r1)[None], np.asarray(r2)[None], np.asarray([tof]), normal, max_revs, mu)
    out = []
    for b in range(v1.shape[1]):
        if st[0, b] == OK:
            out.append((b, (b + 1) // 2, v1[0, b], v2[0, b]))
    return out


def branch_revolutions(max_revs: int) -> np.ndarray:
    """Revolution count of each branch index: [0, 1, 1, 2, 2, ...]."""
    return (np.arange(1 + 2 * max_revs) + 1) // 2
