"""Plane crossings: every time a target crosses the servicer's reference plane (n(t) . r_target(t)
= 0) over the mission horizon, with its state and whether the crossing point is lit. Computed once
per problem; these are the only places a coplanar servicer can fly by the target.

The plane is fixed (two-body model: the initial orbit plane, normal h) or precessing about the
Earth's pole (j2 model: astro/j2.py ``PrecessingPlane``). Two-body targets and a fixed plane: closed
form (the two in-plane directions perpendicular to h, then Kepler's equation for their times).
Otherwise (SGP4 and J2 targets, or a precessing plane): sign changes of n . r on a grid of 1/16
orbit, each refined by a bracketed Newton iteration on n . r with derivative n . v + dn/dt . r, to a
distance from the plane below 1 mm.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msfi_core.astro import kepler
from msfi_core.astro.sun import in_shadow
from msfi_core.astro.targets import KeplerTarget


@dataclass
class Crossings:
    """Crossings of one target, sorted by time."""

    target_id: str
    t: np.ndarray           # mission seconds
    r: np.ndarray           # (M, 3) km, GCRF
    v: np.ndarray           # (M, 3) km/s
    lit: np.ndarray         # bool: outside the Earth's shadow (cylindrical)
    ascending: np.ndarray   # bool: moving to the +h side

    def __len__(self):
        return self.t.shape[0]

    def window(self, t_from: float, t_min: float, t_max: float, lit_only: bool = True) -> np.ndarray:
        """Indices of crossings with t_min <= t - t_from <= t_max (lit ones only by default)."""
        dt = self.t - t_from
        ok = (dt >= t_min) & (dt <= t_max)
        if lit_only:
            ok &= self.lit
        return np.nonzero(ok)[0]


def _kepler_crossing_times(target: KeplerTarget, normal, horizon_s):
    el = kepler.state_to_elements(target.r0, target.v0, target.mu)
    a, e = float(el["a"]), float(el["e"])
    if not (a > 0 and e < 1):
        raise ValueError(f"target {target.id}: not an elliptic orbit (a={a:.1f} km, e={e:.4f})")
    rhat = target.r0 / np.linalg.norm(target.r0)
    h = np.cross(target.r0, target.v0)
    q = np.cross(h / np.linalg.norm(h), rhat)
    theta = np.arctan2(-np.dot(normal, rhat), np.dot(normal, q))
    nu0 = float(el["nu"])
    nus = nu0 + np.array([theta, theta + np.pi])
    n_mean = np.sqrt(target.mu / a ** 3)
    per = 2 * np.pi / n_mean

    def mean_anomaly(nu):
        ecc_anom = 2 * np.arctan2(np.sqrt(1 - e) * np.sin(nu / 2), np.sqrt(1 + e) * np.cos(nu / 2))
        return ecc_anom - e * np.sin(ecc_anom)

    first = np.mod((mean_anomaly(nus) - mean_anomaly(nu0)) / n_mean, per)
    times = [f + k * per for f in first for k in range(int(np.ceil(horizon_s / per)) + 1)]
    times = np.array(sorted(t for t in times if 0.0 <= t <= horizon_s))
    return times


class _FixedPlane:
    def __init__(self, normal):
        self.n = normal

    def normal(self, t):
        return np.broadcast_to(self.n, np.shape(t) + (3,))

    def normal_rate(self, t):
        return np.zeros(np.shape(t) + (3,))


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _numeric_crossing_times(target, plane, horizon_s, tol_km=1e-6):
    step = target.period_s() / 16.0
    grid = np.arange(0.0, horizon_s + step, step)
    grid[-1] = min(grid[-1], horizon_s)
    r, _ = target.states(grid)
    f = _dot(r, plane.normal(grid))
    idx = np.nonzero(np.signbit(f[:-1]) != np.signbit(f[1:]))[0]
    idx = idx[np.isfinite(f[idx]) & np.isfinite(f[idx + 1])]
    lo, hi = grid[idx], grid[idx + 1]
    flo, fhi = f[idx], f[idx + 1]
    t = lo - flo * (hi - lo) / (fhi - flo)
    for _ in range(30):
        if t.size == 0:
            break
        rt, vt = target.states(t)
        nt = plane.normal(t)
        ft = _dot(rt, nt)
        dft = _dot(vt, nt) + _dot(rt, plane.normal_rate(t))
        neg = np.signbit(ft) == np.signbit(flo)
        lo = np.where(neg, t, lo)
        flo = np.where(neg, ft, flo)
        hi = np.where(neg, hi, t)
        if np.all(np.abs(ft) < tol_km):
            break
        with np.errstate(all="ignore"):
            tn = t - ft / dft
        outside = ~((tn > lo) & (tn < hi))
        t = np.where(outside, 0.5 * (lo + hi), tn)
    return t


def plane_crossings(target, plane, horizon_s: float, sun_at) -> Crossings:
    """All crossings of target through the plane in [0, horizon_s]: plane is a unit normal (a fixed
    plane) or an object with normal(t) and normal_rate(t) (astro/j2.py PrecessingPlane).

    sun_at(t) -> (M, 3) Earth-to-Sun unit vectors in GCRF, used for the lit flags.
    """
    if not hasattr(plane, "normal"):
        normal = np.asarray(plane, dtype=float)
        plane = _FixedPlane(normal / np.linalg.norm(normal))
    if isinstance(target, KeplerTarget) and isinstance(plane, _FixedPlane):
        t = _kepler_crossing_times(target, plane.n, horizon_s)
    elif hasattr(target, "states") and hasattr(target, "period_s"):
        t = _numeric_crossing_times(target, plane, horizon_s)
    else:
        raise TypeError(f"unknown target type {type(target).__name__}")
    r, v = target.states(t)
    lit = ~in_shadow(r, sun_at(t)) if t.size else np.zeros(0, dtype=bool)
    n_t = plane.normal(t).reshape(-1, 3)
    return Crossings(target.id, t, r.reshape(-1, 3), v.reshape(-1, 3), lit,
                     _dot(v.reshape(-1, 3), n_t) > 0)
