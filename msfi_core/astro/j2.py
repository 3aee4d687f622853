"""Motion under two-body gravity plus the Earth's oblateness (J2), compiled.

The one J2 acceleration of the project (``accel``), used by the compiled fixed-step propagator here
(leg correction, J2 element targets, trajectory samples) and, through ``accel_array``, by the
independent scipy DOP853 re-propagation of plans/verify.py. The J2 axis is the Earth's true pole of
the epoch (the TEME z axis in GCRF, ``pole_at``), not GCRF z: they differ by ~0.12 deg in the 2020s,
enough to tilt a node-rate model visibly over days.

The propagator is the classical fourth-order Runge-Kutta method with a fixed step of at most
``H_MAX`` s (each arc split into equal steps): deterministic (the same arc always takes the same
steps, so finite differences of it are smooth), and, at 4 s on LEO orbits, within a few metres of
a DOP853 reference at rtol 1e-13 over a day (test/core/test_j2.py). The secular J2 rates of node and
perigee (``secular_rates``) say how a J2 orbit plane turns: the servicer's reference plane in the
j2 model precesses at that node rate (model/problem.py).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.jit import JIT, PARALLEL

J2 = 1.08262668e-3          #: the Earth's second zonal harmonic (EGM96 / WGS-84, unnormalised)
H_MAX = 4.0                 #: s, the longest RK4 step


def pole_at(clock, t: float = 0.0) -> np.ndarray:
    """The Earth's true pole at mission time t (GCRF unit vector): TEME's z axis."""
    from msfi_core.astro.frames import teme_to_gcrf_matrix

    tt1, tt2 = clock.tt(np.array([float(t)]))
    return np.ascontiguousarray(teme_to_gcrf_matrix(tt1, tt2)[0][:, 2])


@nb.njit(**JIT)
def accel(r, pole, mu, j2, re, out):
    """Two-body + J2 acceleration at r (km) into out (km/s^2); pole: unit spin axis."""
    x, y, z = r[0], r[1], r[2]
    r2 = x * x + y * y + z * z
    rn = math.sqrt(r2)
    inv3 = 1.0 / (r2 * rn)
    zp = x * pole[0] + y * pole[1] + z * pole[2]
    k = -1.5 * j2 * mu * re * re / (r2 * r2 * rn)          # -3/2 J2 mu R^2 / r^5
    f = k * (1.0 - 5.0 * zp * zp / r2)
    g = 2.0 * k * zp
    out[0] = -mu * x * inv3 + f * x + g * pole[0]
    out[1] = -mu * y * inv3 + f * y + g * pole[1]
    out[2] = -mu * z * inv3 + f * z + g * pole[2]


def accel_array(r, pole, mu: float = MU_EARTH, j2: float = J2, re: float = R_EARTH) -> np.ndarray:
    """accel for one position (3,) or for each row of (n, 3) (numpy in, numpy out of r's shape)."""
    r = np.ascontiguousarray(r, dtype=float)
    out = np.empty(r.shape)
    if r.ndim == 1:
        accel(r, np.ascontiguousarray(pole, dtype=float), mu, j2, re, out)
    else:
        _accel_rows(r, np.ascontiguousarray(pole, dtype=float), mu, j2, re, out)
    return out


@nb.njit(**JIT)
def _accel_rows(rs, pole, mu, j2, re, out):
    for i in range(rs.shape[0]):
        accel(rs[i], pole, mu, j2, re, out[i])


@nb.njit(**JIT)
def _frame_term(r, v, w, out):
    """out += 2 w x v - w x (w x r): the GCRF acceleration of a body that moves on a Kepler orbit
    of the frame turning at angular velocity w (PrecessingFrame), beyond the central term. Zero w:
    nothing. Used only as the start of the leg correction's continuation (plans/correct.py)."""
    c0 = w[1] * r[2] - w[2] * r[1]
    c1 = w[2] * r[0] - w[0] * r[2]
    c2 = w[0] * r[1] - w[1] * r[0]
    out[0] += 2.0 * (w[1] * v[2] - w[2] * v[1]) - (w[1] * c2 - w[2] * c1)
    out[1] += 2.0 * (w[2] * v[0] - w[0] * v[2]) - (w[2] * c0 - w[0] * c2)
    out[2] += 2.0 * (w[0] * v[1] - w[1] * v[0]) - (w[0] * c1 - w[1] * c0)


@nb.njit(**JIT)
def _step(y, h, pole, mu, j2, re, w, k, tmp):
    """One RK4 step of the state y (6) in place; k (4, 6) and tmp (6) scratch."""
    framed = w[0] != 0.0 or w[1] != 0.0 or w[2] != 0.0
    for s in range(4):
        c = 0.0 if s == 0 else (0.5 * h if s < 3 else h)
        for q in range(6):
            tmp[q] = y[q] + (c * k[s - 1, q] if s > 0 else 0.0)
        k[s, 0], k[s, 1], k[s, 2] = tmp[3], tmp[4], tmp[5]
        accel(tmp[0:3], pole, mu, j2, re, k[s, 3:6])
        if framed:
            _frame_term(tmp[0:3], tmp[3:6], w, k[s, 3:6])
    for q in range(6):
        y[q] += h / 6.0 * (k[0, q] + 2.0 * k[1, q] + 2.0 * k[2, q] + k[3, q])


@nb.njit(**JIT)
def coast(y, dt, pole, mu, j2, re, h_max, w=np.zeros(3)):
    """The state y (6: km, km/s) propagated by dt seconds (either sign) under two-body + J2 (and
    the frame term of w, if not zero), in place."""
    if dt == 0.0:
        return
    n = int(math.ceil(abs(dt) / h_max))
    h = dt / n
    k = np.empty((4, 6))
    tmp = np.empty(6)
    for _ in range(n):
        _step(y, h, pole, mu, j2, re, w, k, tmp)


@nb.njit(**PARALLEL)
def coast_many(y0, dt, pole, mu, j2, re, h_max, out):
    """out[i] = y0[i] propagated by dt[i] under two-body + J2 (rows in parallel)."""
    w = np.zeros(3)
    for i in nb.prange(y0.shape[0]):
        for q in range(6):
            out[i, q] = y0[i, q]
        coast(out[i], dt[i], pole, mu, j2, re, h_max, w)


@nb.njit(**PARALLEL)
def fly_legs(y0, times, dvs, pole, mu, j2, re, h_max, w, out, before, after):
    """Row i: the state y0[i] at times[i, 0] coasting to times[i, 1], given impulse dvs[i, 0:3],
    coasting to times[i, 2], given dvs[i, 3:6], coasting to times[i, 3]: out[i] its state then,
    before[i, q] and after[i, q] its states just before and just after impulse q (rows in parallel:
    the legs of a chain, the columns of a finite-difference Jacobian). w: the frame term's angular
    velocity (zeros: none). A row that starts at an impulse, with a zero first impulse if it starts
    at the second, flies the rest of the leg with the same steps and arithmetic as the whole leg."""
    for i in nb.prange(dvs.shape[0]):
        y = out[i]
        for q in range(6):
            y[q] = y0[i, q]
        t = times[i, 0]
        for m in range(2):
            t_imp = times[i, 1 + m]
            coast(y, t_imp - t, pole, mu, j2, re, h_max, w)
            t = t_imp
            for q in range(6):
                before[i, m, q] = y[q]
            for q in range(3):
                y[3 + q] += dvs[i, 3 * m + q]
            for q in range(6):
                after[i, m, q] = y[q]
        coast(y, times[i, 3] - t, pole, mu, j2, re, h_max, w)


def propagate(r0, v0, dt, pole, mu: float = MU_EARTH, h_max: float = H_MAX):
    """States after dt (scalar or array of seconds) from (r0, v0): (r, v) of shape dt.shape + (3,)."""
    dt = np.asarray(dt, dtype=float)
    flat = dt.reshape(-1)
    y0 = np.tile(np.concatenate([np.asarray(r0, float), np.asarray(v0, float)]), (flat.size, 1))
    out = np.empty_like(y0)
    coast_many(y0, np.ascontiguousarray(flat), np.ascontiguousarray(pole, dtype=float), mu, J2, R_EARTH,
               h_max, out)
    return out[:, :3].reshape(dt.shape + (3,)), out[:, 3:].reshape(dt.shape + (3,))


class LegFlight:
    """Arcs flown in the compiled propagation of ``fly_legs`` behind astro/full.py Flight's interface
    (``fly(t0, y0, t_end, impulses, after)``): two-body + J2 (j2 1, the j2 model's legs as the
    correction flies them) or two-body alone (j2 0). Re-targeting (plans/retarget.py) and the Monte
    Carlo's re-targets (plans/montecarlo.py) fly the plan's model through it."""

    def __init__(self, pole, j2: float = 1.0):
        self.pole = np.ascontiguousarray(pole if pole is not None else (0.0, 0.0, 1.0), dtype=float)
        self.j2 = float(j2)
        self.integrator = ("RK4", H_MAX, 0.0)

    def fly(self, t0: float, y0, t_end: float, impulses=(), after: list | None = None) -> np.ndarray:
        """The state at t_end of the servicer at y0 at t0 given each impulse (t, dv km/s) of impulses
        (in time order) at its time; after (a list): the state just after each appended."""
        imps = [(float(t), np.asarray(dv, float)) for t, dv in impulses]
        y, t = np.asarray(y0, float).copy(), float(t0)
        while True:
            two = imps[:2]
            imps = imps[2:]
            t_end_here = float(t_end) if not imps else imps[0][0]
            times = [t] + [ti for ti, _ in two] + [two[-1][0] if two else t] * (2 - len(two)) + [t_end_here]
            dvs = np.zeros((1, 6))
            for q, (_, dv) in enumerate(two):
                dvs[0, 3 * q:3 * q + 3] = dv
            out, before, aft = np.empty((1, 6)), np.empty((1, 2, 6)), np.empty((1, 2, 6))
            fly_legs(y[None], np.array([times], float), dvs, self.pole, MU_EARTH, J2 * self.j2, R_EARTH, H_MAX,
                     np.zeros(3), out, before, aft)
            if after is not None:
                after += [aft[0, q].copy() for q in range(len(two))]
            y, t = out[0], t_end_here
            if not imps:
                return y

    def dense(self, t0: float, y0, t1: float):
        """(the state at t1, states(ts) -> (r (n, 3), v (n, 3)) for ts between t0 and t1) of the coast
        from y0 at t0 (astro/full.py Flight.dense's interface; each sample propagated from y0)."""
        y0 = np.ascontiguousarray(y0, dtype=float)
        end = self.fly(t0, y0, t1)

        def states(ts):
            dt = np.ascontiguousarray(np.atleast_1d(np.asarray(ts, float)) - float(t0))
            out = np.empty((dt.size, 6))
            coast_many(np.tile(y0, (dt.size, 1)), dt, self.pole, MU_EARTH, J2 * self.j2, R_EARTH, H_MAX, out)
            return out[:, :3], out[:, 3:]
        return end, states


def secular_rates(a_km: float, e: float, i_rad: float, mu: float = MU_EARTH):
    """The secular J2 rates (rad/s) of the node and of the argument of perigee of a mean orbit."""
    n = math.sqrt(mu / a_km ** 3)
    p = a_km * (1.0 - e * e)
    q = 1.5 * n * J2 * (R_EARTH / p) ** 2
    return -q * math.cos(i_rad), 0.5 * q * (5.0 * math.cos(i_rad) ** 2 - 1.0)


def node_rate(r, v, pole, mu: float = MU_EARTH) -> float:
    """The secular J2 node rate (rad/s, about pole) of the orbit through (r, v), from its osculating
    a, e and inclination to the equator of pole."""
    r = np.asarray(r, float)
    v = np.asarray(v, float)
    h = np.cross(r, v)
    rn = np.linalg.norm(r)
    a = 1.0 / (2.0 / rn - v @ v / mu)
    e = np.linalg.norm(np.cross(v, h) / mu - r / rn)
    inc = math.acos(max(-1.0, min(1.0, float(h @ pole) / np.linalg.norm(h))))
    return secular_rates(a, e, inc, mu)[0]


def rotation_about(axis, angle) -> np.ndarray:
    """The active rotation matrix by angle (rad) about the unit vector axis (Rodrigues)."""
    a = np.asarray(axis, float)
    kx = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


class PrecessingFrame:
    """The frame that turns about the pole at rate (rad/s) and matches GCRF at t = 0: in it a plane
    that precesses at that rate stands still. States map by r' = R(t)^T r and v' = R(t)^T (v - w x r)
    (w = rate * pole), impulses (velocity differences at one point) by R(t)^T; relative velocities
    and angles between vectors at one point are the same in both frames."""

    def __init__(self, pole, rate_rad_s: float):
        self.pole = np.asarray(pole, float)
        self.rate = float(rate_rad_s)
        self.w = self.rate * self.pole

    @classmethod
    def of_orbit(cls, r0, v0, pole) -> "PrecessingFrame":
        """The frame turning at the secular J2 node rate of the orbit through (r0, v0)."""
        return cls(pole, node_rate(r0, v0, pole))

    def matrices(self, t) -> np.ndarray:
        """R(t) (..., 3, 3): GCRF components = R @ frame components."""
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        out = np.stack([rotation_about(self.pole, self.rate * x) for x in flat]) if flat.size else np.zeros((0, 3, 3))
        return out.reshape(t.shape + (3, 3))

    def into(self, t, r, v=None):
        """GCRF (r, v) at times t -> this frame (v may be None: r is then any vector, e.g. the sun)."""
        m = np.swapaxes(self.matrices(t), -1, -2)
        r = np.asarray(r, float)
        rr = np.einsum("...ij,...j->...i", m, r)
        if v is None:
            return rr
        return rr, np.einsum("...ij,...j->...i", m, np.asarray(v, float) - np.cross(self.w, r))

    def out_of(self, t, r, v=None):
        """This frame's (r, v) at times t -> GCRF (the inverse of into)."""
        m = self.matrices(t)
        rr = np.einsum("...ij,...j->...i", m, np.asarray(r, float))
        if v is None:
            return rr
        return rr, np.einsum("...ij,...j->...i", m, np.asarray(v, float)) + np.cross(self.w, rr)

    def impulse_out_of(self, t, dv):
        """An impulse in this frame at time t -> GCRF."""
        return np.einsum("...ij,...j->...i", self.matrices(t), np.asarray(dv, float))


def _swept(r, normal) -> float:
    """The angle (rad) r (n, 3) sweeps about normal from its first row to its last, unwrapped."""
    e1 = r[0] / np.linalg.norm(r[0])
    e2 = np.cross(normal, e1)
    return float(np.unwrap(np.arctan2(r @ e2, r @ e1))[-1])


def along_track_rate(r0, v0, pole, frame: "PrecessingFrame", span_s: float = 86400.0, step_s: float = 60.0) -> float:
    """s: how much faster two-body motion in the search's frame (frame, turning at the node rate)
    must run to keep the argument of latitude of the orbit through (r0, v0) that two-body + J2
    gives it over span_s. The two-body orbit from the same osculating state, its state turned into
    the frame, falls behind (or ahead of) J2's by up to 32 deg over 20 h at 28.5 deg and 400 km, 17
    at 53 deg, 3-4 for polar and sun-synchronous planes; two-body motion with mu s^2 from the state
    (r, s v) is the same orbit traversed s times faster, so the search flies its legs there
    (model/problem.py) and its speeds and impulses divide by s on the way out (plans/plan.py)."""
    from msfi_core.astro import kepler
    ts = np.arange(0.0, span_s + step_s / 2, step_s)
    rj, _ = propagate(r0, v0, ts, pole)
    rf = frame.into(ts, rj)
    r0f, v0f = frame.into(0.0, np.asarray(r0, float), np.asarray(v0, float))
    rk, _ = kepler.propagate(r0f, v0f, ts)
    normal = np.cross(r0f, v0f)
    normal = normal / np.linalg.norm(normal)
    return _swept(rf, normal) / _swept(rk, normal)


class PrecessingPlane:
    """The servicer's reference plane in the j2 model: its initial normal turned about the pole at
    the secular J2 node rate of the initial orbit. normal(t) for mission seconds t (array)."""

    def __init__(self, normal0, pole, rate_rad_s: float):
        self.n0 = np.asarray(normal0, float) / np.linalg.norm(normal0)
        self.pole = np.asarray(pole, float)
        self.rate = float(rate_rad_s)

    def normal(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        ang = self.rate * t.reshape(-1)
        c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
        p, n0 = self.pole, self.n0
        out = n0 * c + np.cross(p, n0)[None] * s + (p * (p @ n0))[None] * (1.0 - c)
        return out.reshape(t.shape + (3,))

    def normal_rate(self, t) -> np.ndarray:
        """d normal / dt (per s)."""
        return self.rate * np.cross(self.pole, self.normal(t))
