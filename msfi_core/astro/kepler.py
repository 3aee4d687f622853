"""Two-body motion: batched universal-variable propagation and element/state conversions.

Every function takes arrays whose last axis holds vectors (``(..., 3)``) and broadcasts over the
leading axes, so one call propagates a whole population, or one state to many times. Units: km,
km/s, s, rad.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from msfi_core.astro.constants import MU_EARTH
from msfi_core.jit import JIT

_SERIES_Z = 0.1   # |z| below which the Stumpff functions use their series


@nb.njit(**JIT)
def _stumpff(z):
    """Stumpff functions C(z), S(z) for any real z (elliptic z > 0, hyperbolic z < 0)."""
    if abs(z) < _SERIES_Z:
        # C = sum (-z)^k / (2k+2)!,  S = sum (-z)^k / (2k+3)!
        c = 0.0
        s = 0.0
        tc = 0.5
        ts = 1.0 / 6.0
        for k in range(9):
            c += tc
            s += ts
            tc *= -z / ((2 * k + 3) * (2 * k + 4))
            ts *= -z / ((2 * k + 4) * (2 * k + 5))
        return c, s
    if z > 0.0:
        sz = math.sqrt(z)
        return (1.0 - math.cos(sz)) / z, (sz - math.sin(sz)) / (sz * z)
    sz = math.sqrt(-z)
    return (math.cosh(sz) - 1.0) / -z, (math.sinh(sz) - sz) / (sz * -z)


def stumpff(z):
    """Stumpff functions C(z), S(z), elementwise over an array."""
    z = np.asarray(z, dtype=float)
    flat = np.ascontiguousarray(z.reshape(-1))
    c = np.empty_like(flat)
    s = np.empty_like(flat)
    _stumpff_all(flat, c, s)
    return c.reshape(z.shape), s.reshape(z.shape)


@nb.njit(**JIT)
def _stumpff_all(z, c, s):
    for i in range(z.shape[0]):
        c[i], s[i] = _stumpff(z[i])


@nb.njit(**JIT)
def _laguerre(chi, t, alpha, sigma0, one_m_ar, rn0, sqmu, tol, max_iter):
    """Solve the universal Kepler equation for chi from chi (Laguerre-Conway, n = 5).
    Returns (chi, iterations, converged)."""
    for k in range(max_iter):
        z = alpha * chi * chi
        c, s = _stumpff(z)
        chi2 = chi * chi
        f = sigma0 * chi2 * c + one_m_ar * chi2 * chi * s + rn0 * chi - sqmu * t
        fp = sigma0 * chi * (1.0 - z * s) + one_m_ar * chi2 * c + rn0
        fpp = sigma0 * (1.0 - z * c) + one_m_ar * chi * (1.0 - z * s)
        disc = math.sqrt(abs(16.0 * fp * fp - 20.0 * f * fpp))
        step = 5.0 * f / (fp + math.copysign(disc, fp))
        chi -= step
        if not abs(step) > tol * max(1.0, abs(chi)):
            return chi, k + 1, math.isfinite(chi)
    return chi, max_iter, False


@nb.njit(**JIT)
def kepler_one(r0, v0, t, mu, out_r, out_v, tol=1e-13, max_iter=60, chi_warm=None):
    """Propagate one state (r0, v0: 3-arrays) by t seconds into out_r, out_v; returns iterations.

    The compiled scalar kernel behind :func:`propagate`, callable from other compiled code.
    chi_warm (optional, 2 floats, NaN: none) carries the solutions of the two previous calls of a
    smooth sequence of spans from the same state (a sweep): their linear extrapolation is the
    first start, the usual start the fallback if that does not converge; this call's solution is
    shifted in."""
    sqmu = math.sqrt(mu)
    x, y, zz = r0[0], r0[1], r0[2]
    vx, vy, vz = v0[0], v0[1], v0[2]
    rn0 = math.sqrt(x * x + y * y + zz * zz)
    sigma0 = (x * vx + y * vy + zz * vz) / sqmu
    alpha = 2.0 / rn0 - (vx * vx + vy * vy + vz * vz) / mu      # 1/a
    if alpha > 1e-12:                       # elliptic: reduce the span modulo the period
        per = 2.0 * math.pi / math.sqrt(mu * alpha * alpha * alpha)
        t = t - per * math.trunc(t / per)     # fmod, sign of t kept
        chi = sqmu * alpha * t
    else:
        chi = sqmu * t / rn0
        if alpha < -1e-12 and t != 0.0:       # hyperbolic: the asymptotic guess (Vallado, Alg. 8)
            sa = math.sqrt(-1.0 / alpha)
            sg = math.copysign(1.0, t)
            den = sigma0 * sqmu + sg * sqmu * sa * (1.0 - rn0 * alpha)
            arg = -2.0 * mu * alpha * t / den if den != 0.0 else -1.0
            if arg > 0.0:
                chi = sg * sa * math.log(arg)
    one_m_ar = 1.0 - alpha * rn0
    iterations = 0
    solved = False
    if chi_warm is not None:
        c_last, c_prev = chi_warm[0], chi_warm[1]
        c0 = 2.0 * c_last - c_prev if math.isfinite(c_prev) else c_last
        if math.isfinite(c0):
            cw, iterations, solved = _laguerre(c0, t, alpha, sigma0, one_m_ar, rn0, sqmu, tol, max_iter)
            if solved:
                chi = cw
    if not solved:
        chi, k, solved = _laguerre(chi, t, alpha, sigma0, one_m_ar, rn0, sqmu, tol, max_iter)
        iterations += k
    if chi_warm is not None:
        chi_warm[1] = chi_warm[0]
        chi_warm[0] = chi if solved else math.nan
    z = alpha * chi * chi
    c, s = _stumpff(z)
    chi2 = chi * chi
    f = 1.0 - chi2 / rn0 * c
    g = t - chi2 * chi / sqmu * s
    px = f * x + g * vx
    py = f * y + g * vy
    pz = f * zz + g * vz
    rn = math.sqrt(px * px + py * py + pz * pz)
    fdot = sqmu / (rn * rn0) * (z * s - 1.0) * chi
    gdot = 1.0 - chi2 / rn * c
    out_r[0], out_r[1], out_r[2] = px, py, pz
    out_v[0] = fdot * x + gdot * vx
    out_v[1] = fdot * y + gdot * vy
    out_v[2] = fdot * zz + gdot * vz
    return iterations


@nb.njit(**JIT)
def _propagate_all(r0, v0, dt, mu, tol, max_iter, r, v):
    for i in range(r0.shape[0]):
        kepler_one(r0[i], v0[i], dt[i], mu, r[i], v[i], tol, max_iter)


@nb.njit(**JIT)
def perigee_radius_one(r, v, mu):
    """Osculating perigee radius p / (1 + e) of one state (any conic), compiled."""
    hx = r[1] * v[2] - r[2] * v[1]
    hy = r[2] * v[0] - r[0] * v[2]
    hz = r[0] * v[1] - r[1] * v[0]
    h2 = hx * hx + hy * hy + hz * hz
    rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    e2 = 1.0 + h2 / (mu * mu) * (v2 - 2.0 * mu / rn)
    e = math.sqrt(max(0.0, e2))
    return h2 / mu / (1.0 + e)


def propagate(r0, v0, dt, mu: float = MU_EARTH, tol: float = 1e-13, max_iter: int = 60):
    """Propagate two-body states by dt seconds (any sign, any length): returns (r, v).

    r0, v0: ``(..., 3)`` km, km/s; dt: ``(...)`` s; all broadcast together. Elliptic, parabolic
    and hyperbolic orbits alike: universal variable chi, solved by the Laguerre-Conway iteration.
    Elliptic spans are first reduced modulo the period. A non-finite input gives NaN, never an
    exception.
    """
    r0 = np.asarray(r0, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    dt = np.asarray(dt, dtype=float)
    shape = np.broadcast_shapes(r0.shape[:-1], v0.shape[:-1], dt.shape)
    a = np.ascontiguousarray(np.broadcast_to(r0, shape + (3,)).reshape(-1, 3))
    b = np.ascontiguousarray(np.broadcast_to(v0, shape + (3,)).reshape(-1, 3))
    t = np.ascontiguousarray(np.broadcast_to(dt, shape).reshape(-1))
    r = np.empty_like(a)
    v = np.empty_like(b)
    _propagate_all(a, b, t, float(mu), float(tol), int(max_iter), r, v)
    return r.reshape(shape + (3,)), v.reshape(shape + (3,))


def elements_to_state(a, e, i, raan, argp, nu, mu: float = MU_EARTH):
    """Classical elements (km, rad) to inertial state (r, v); arrays broadcast, output ``(..., 3)``."""
    a, e, i, raan, argp, nu = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (a, e, i, raan, argp, nu)))
    p = a * (1.0 - e * e)
    rn = p / (1.0 + e * np.cos(nu))
    r_pf = np.stack([rn * np.cos(nu), rn * np.sin(nu), np.zeros_like(nu)], axis=-1)
    sq = np.sqrt(mu / p)
    v_pf = np.stack([-sq * np.sin(nu), sq * (e + np.cos(nu)), np.zeros_like(nu)], axis=-1)
    rot = perifocal_to_inertial(i, raan, argp)
    return np.einsum("...ij,...j->...i", rot, r_pf), np.einsum("...ij,...j->...i", rot, v_pf)


def perifocal_to_inertial(i, raan, argp):
    """Rotation matrices R3(-raan) R1(-i) R3(-argp), shape ``(..., 3, 3)``."""
    ci, si = np.cos(i), np.sin(i)
    co, so = np.cos(raan), np.sin(raan)
    cw, sw = np.cos(argp), np.sin(argp)
    return np.stack([
        np.stack([co * cw - so * sw * ci, -co * sw - so * cw * ci, so * si], axis=-1),
        np.stack([so * cw + co * sw * ci, -so * sw + co * cw * ci, -co * si], axis=-1),
        np.stack([sw * si, cw * si, ci], axis=-1),
    ], axis=-2)


def state_to_elements(r, v, mu: float = MU_EARTH):
    """Inertial state to classical elements: dict of arrays a (km; negative when hyperbolic), e,
    i, raan, argp, nu (rad), plus p (km) and the eccentricity vector ``evec``.

    Angles of circular or equatorial orbits follow the usual conventions: raan = 0 when equatorial,
    argp = 0 when circular (nu then measured from the node or the x axis).
    """
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    rn = np.linalg.norm(r, axis=-1)
    h = np.cross(r, v)
    hn = np.linalg.norm(h, axis=-1)
    node = np.stack([-h[..., 1], h[..., 0], np.zeros_like(hn)], axis=-1)
    nn = np.linalg.norm(node, axis=-1)
    rv = np.einsum("...i,...i->...", r, v)
    v2 = np.einsum("...i,...i->...", v, v)
    evec = ((v2 - mu / rn)[..., None] * r - rv[..., None] * v) / mu
    e = np.linalg.norm(evec, axis=-1)
    energy = v2 / 2.0 - mu / rn
    with np.errstate(all="ignore"):
        a = -mu / (2.0 * energy)
        i = np.arccos(np.clip(h[..., 2] / hn, -1.0, 1.0))
        eq = nn < 1e-11 * hn
        circ = e < 1e-11
        raan = np.where(eq, 0.0, np.mod(np.arctan2(node[..., 1], node[..., 0]), 2 * np.pi))
        node_u = np.where(eq[..., None], np.array([1.0, 0.0, 0.0]), node / np.where(eq, 1.0, nn)[..., None])
        hu = h / hn[..., None]
        # angles in the orbit plane, measured from the node (or x axis) toward the motion
        def plane_angle(vec):
            return np.mod(np.arctan2(np.einsum("...i,...i->...", np.cross(node_u, vec), hu),
                                     np.einsum("...i,...i->...", node_u, vec)), 2 * np.pi)
        u = plane_angle(r)
        argp = np.where(circ, 0.0, plane_angle(evec))
        nu = np.mod(u - argp, 2 * np.pi)
    return {"a": a, "e": e, "i": i, "raan": raan, "argp": argp, "nu": nu, "p": hn * hn / mu, "evec": evec}


def perigee_radius(r, v, mu: float = MU_EARTH):
    """Perigee radius of the osculating orbit (km): p / (1 + e), valid for any conic; arrays."""
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    shape = np.broadcast_shapes(r.shape, v.shape)[:-1]
    a = np.ascontiguousarray(np.broadcast_to(r, shape + (3,)).reshape(-1, 3))
    b = np.ascontiguousarray(np.broadcast_to(v, shape + (3,)).reshape(-1, 3))
    out = np.empty(a.shape[0])
    _perigee_all(a, b, float(mu), out)
    return out.reshape(shape)


@nb.njit(**JIT)
def _perigee_all(r, v, mu, out):
    for i in range(r.shape[0]):
        out[i] = perigee_radius_one(r[i], v[i], mu)


def period(a, mu: float = MU_EARTH):
    """Orbital period (s) of semimajor axis a (km)."""
    return 2.0 * np.pi * np.sqrt(np.asarray(a, dtype=float) ** 3 / mu)
