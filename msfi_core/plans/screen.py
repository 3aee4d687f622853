"""Conjunction screening of a plan's trajectory against a catalogue of TLEs:
every approach of the servicer closer than a threshold to any catalogued object, with the object,
the time of closest approach, the miss distance and the relative speed.

Three stages, each conservative (it may keep an object that cannot come close, never drop one that
can; test/core/test_screen.py checks that against brute force on random orbits):

1. **Radius band**: an object whose SGP4 mean-element perigee and apogee radii, widened by
   ``BAND_PAD_KM`` (the osculating radius swings around the mean one by J2's short-period terms,
   up to ~10 km in LEO, and drag lowers it over the days screened), do not overlap the servicer's
   radius range over the plan widened by the threshold is dropped.
2. **Orbit-plane filter**: an object stays within ``PLANE_PAD_KM`` of its SGP4 mean orbit plane
   (inclination fixed, node at SGP4's secular rate and drag term; measured at most 2.7 km over 20
   days for 5,000 random LEO objects up to e = 0.3 and B* = 2e-3, test_screen.py), so it cannot
   come within the threshold of the servicer while the servicer is farther than the threshold plus
   the pad from that plane. The servicer's distance from it moves as its first-order motion bent
   by at most a tau^2 / 2, a from gravity being radial (plane_near); only the samples where it may
   be near are propagated by SGP4. Deep-space (SDP4) objects, whose plane
   the Moon and Sun turn, skip this filter.
3. **Time filter**: each object is propagated by SGP4 (in TEME, the servicer's samples turned into
   it) at those of the servicer's trajectory samples (``step_s`` apart, every impulse and flyby
   time among them). Within tau of a sample the distance cannot fall below the straight-line
   relative motion's least distance |dr + dv tau*| less a tau^2 / 2, a bounding the relative
   acceleration of two bodies above the Earth's surface by the gravity gradient between them
   (relative_acceleration_bound; at most 2 x 0.0098 km/s^2); the coast segments
   next to a sample where that bound is under the threshold are kept. The same filter runs again
   inside each kept segment on samples ``fine_s`` apart.
4. **Refinement**: on each fine interval kept the closest approach is the root of the range rate
   (r_rel . v_rel = 0, scipy's brentq), the servicer propagated from the segment's start in the
   plan's dynamics model and the object by SGP4; else the interval's nearer end. The closest of
   each pass (hits less than a minute apart) is the approach.

The servicer's trajectory is the plan's own (plans/trajectory.py: J2 plans leg by leg from their
corrected impulses). Objects named in ``exclude`` (the plan's targets) are not screened.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numba as nb
import numpy as np
from scipy.optimize import brentq

from msfi_core.astro import dynamics, j2, kepler
from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.astro.frames import teme_to_gcrf_matrix
from msfi_core.astro.timescales import MissionClock
from msfi_core.astro.tle import TleError, parse_tle
from msfi_core.jit import PARALLEL
from msfi_core.plans.trajectory import coast_samples, sample_plan

THRESHOLD_KM = 5.0
BAND_PAD_KM = 60.0
PLANE_PAD_KM = 10.0         # an object's largest distance from its mean plane (2.7 km measured)
A_MAX_KM_S2 = 2 * 0.0098     # both bodies' gravity at the surface: the relative acceleration's cap
PERTURBATION_KM_S2 = 1.5e-4  # J2 at the surface (4.8e-5 per body) twice, J3, J4 and drag, rounded up
A_SRV_KM_S2 = 0.0100        # gravity at the surface (0.0098, J2 0.2 % more) and the plane's turning
CHUNK = 256                  # objects filtered together (memory: CHUNK x samples booleans, and the states kept)
STEP_S = 120.0              # the servicer samples of the first time filter [s]
FINE_S = 10.0               # and of the second, inside a kept segment


@dataclass
class Approach:
    object_id: str
    name: str
    t_s: float                  # mission seconds of the closest approach
    utc: str
    miss_km: float
    rel_speed_km_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def read_catalogue(text: str) -> tuple[list[tuple[str, str, object]], list[str]]:
    """TLE or 3LE text -> ([(id, name, Tle)], problems): an object per valid element set (its id the
    catalogue number), and one line per set that does not parse (the screen skips it, and says so)."""
    lines = [ln.rstrip() for ln in text.splitlines() if ln.strip()]
    out, bad = [], []
    k = 0
    while k < len(lines):
        name = ""
        if not lines[k].startswith("1 ") and k + 1 < len(lines) and lines[k + 1].startswith("1 "):
            name = lines[k].strip()
            if name.startswith("0 "):
                name = name[2:].strip()
            k += 1
        if k + 1 >= len(lines) or not lines[k].startswith("1 ") or not lines[k + 1].startswith("2 "):
            bad.append(f"line {k + 1}: not a TLE line pair: {lines[k][:40]!r}")
            k += 1
            continue
        try:
            tle = parse_tle(lines[k], lines[k + 1])
            out.append((tle.catalog_number, name or tle.catalog_number, tle))
        except TleError as exc:
            bad.append(f"lines {k + 1}-{k + 2}: {exc}")
        k += 2
    return out, bad


def _band(tle) -> tuple[float, float]:
    """Perigee and apogee radius [km] of the SGP4 mean elements."""
    n = tle.satrec.no_kozai / 60.0                    # rad/s
    a = (MU_EARTH / (n * n)) ** (1.0 / 3.0)
    return a * (1.0 - tle.satrec.ecco), a * (1.0 + tle.satrec.ecco)


class _Servicer:
    """The servicer's trajectory in the plan's model: samples (t, r, v; no impulse between two), and
    its states at any times of a coast segment. samples(model, clock, pole) -> (t, r, v)."""

    def __init__(self, plan: dict, samples):
        self.model = dynamics.of_plan(plan)
        self.clock = MissionClock.from_iso(plan["epoch"])
        self.pole = j2.pole_at(self.clock) if self.model.needs_pole else None
        self.t, self.r, self.v = samples(self.model, self.clock, self.pole)
        self._fine = {}

    def fine(self, k: int, fine_s: float):
        """Times about fine_s apart over segment k (both ends) and the servicer's states there,
        kept: a segment near several objects is propagated once."""
        key = (k, fine_s)
        if key not in self._fine:
            t0, t1 = float(self.t[k]), float(self.t[k + 1])
            tf = np.linspace(t0, t1, max(1, int(math.ceil((t1 - t0) / fine_s))) + 1)
            self._fine[key] = (tf, *self.states(k, tf))
        return self._fine[key]

    def states(self, k: int, t):
        """States at times t (array) of segment k, propagated from sample k (no impulse inside)."""
        r, v = self.model.propagate(self.r[k], self.v[k], np.asarray(t, dtype=float) - self.t[k], self.pole,
                                    t0=float(self.t[k]))
        return np.asarray(r).reshape(-1, 3), np.asarray(v).reshape(-1, 3)


def _radius_range(r, v) -> tuple[float, float]:
    """Bounds [km] of the servicer's distance from the Earth's centre over its coast arcs: each arc
    stays between its osculating perigee and apogee radii (two-body; J2's short-period swing of a
    few km is inside BAND_PAD_KM), escape arcs unbounded above."""
    rn = np.linalg.norm(r, axis=1)
    el = kepler.state_to_elements(r, v)
    p, e = el["p"], el["e"]
    rp = p / (1.0 + e)
    ra = np.where(e < 1.0, p / np.maximum(1e-12, 1.0 - e), np.inf)
    return float(min(rn.min(), rp.min())), float(max(rn.max(), ra.max()))


def _mean_planes(sats, u1: float, u2: float):
    """The SGP4 mean orbit plane of each Satrec over the screen, up to the UTC date u1 + u2 (its end):
    (inclination, node at epoch [rad], node rate [rad/min], drag's node term c [rad/min^2], epoch
    [JD] as two parts, usable) arrays, the node being node0 + rate t + c t^2 (t minutes from the
    epoch) as SGP4's secular model has it; c from SGP4's own mean node at the end (Satrec.Om).
    Not usable (False) for deep-space objects and where SGP4 fails at the end."""
    n = len(sats)
    inc, node0, rate, c = (np.zeros(n) for _ in range(4))
    ep1, ep2, usable = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
    for j, sat in enumerate(sats):
        inc[j], node0[j], rate[j] = sat.inclo, sat.nodeo, sat.nodedot
        ep1[j], ep2[j] = sat.jdsatepoch, sat.jdsatepochF
        if sat.method != "n":
            continue
        if sat.sgp4(u1, u2)[0] != 0:
            continue
        t_end = ((u1 - ep1[j]) + (u2 - ep2[j])) * 1440.0
        if abs(t_end) > 1.0:
            rest = (sat.Om - sat.nodeo - sat.nodedot * t_end + math.pi) % (2.0 * math.pi) - math.pi
            c[j] = rest / (t_end * t_end)
        usable[j] = True
    return inc, node0, rate, c, ep1, ep2, usable


def plane_near(planes, u1, u2, r, v, reach, threshold_km: float):
    """(n objects, T samples) bool: where the servicer (TEME r, v at the UTC dates u1 + u2, T each)
    may come within threshold_km of an object in the plane filter's sense: its least distance d
    from the object's mean plane over +-reach of the sample within the threshold plus PLANE_PAD_KM.
    d moves as its first-order motion (|d_dot| bounded: the plane's turning adds at most
    |node rate| sin i rho) bent by d'' = -mu d / r^3 (gravity is radial) plus the servicer's J2 and
    the plane's turning (PERTURBATION_KM_S2): |d''| <= (k s0 + eps) / (1 - k reach^2 / 2) with
    k = mu / R_E^3, s0 = |d| + |d_dot| reach, at most A_SRV. Every sample of an object without a
    usable plane. (A compiled loop: the numpy form of it took 4.2 s of a 20,000-object screen.)"""
    inc, node0, rate, c, ep1, ep2, usable = planes
    f = np.ascontiguousarray
    return _plane_kernel(f(inc), f(node0), f(rate), f(c), f(ep1), f(ep2), f(usable), f(u1, dtype=float),
                         f(u2, dtype=float), f(r, dtype=float), f(v, dtype=float), f(reach, dtype=float),
                         float(threshold_km + PLANE_PAD_KM))


@nb.njit(**PARALLEL)
def _plane_kernel(inc, node0, rate, c, ep1, ep2, usable, u1, u2, r, v, reach, limit):
    n, m = inc.size, u1.size
    out = np.ones((n, m), dtype=np.bool_)
    k = MU_EARTH / R_EARTH ** 3
    rho, lam = np.hypot(r[:, 0], r[:, 1]), np.arctan2(r[:, 1], r[:, 0])
    rho_v, lam_v = np.hypot(v[:, 0], v[:, 1]), np.arctan2(v[:, 1], v[:, 0])
    for j in nb.prange(n):
        if not usable[j]:
            continue
        si, ci = math.sin(inc[j]), math.cos(inc[j])
        for q in range(m):
            t = ((u1[q] - ep1[j]) + (u2[q] - ep2[j])) * 1440.0
            node = node0[j] + (rate[j] + c[j] * t) * t
            d = abs(si * rho[q] * math.sin(node - lam[q]) + ci * r[q, 2])                 # |r . h|
            turn = abs(rate[j] + 2.0 * c[j] * t) / 60.0 * si * rho[q]                     # |r . dh/dt|
            d_dot = abs(si * rho_v[q] * math.sin(node - lam_v[q]) + ci * v[q, 2]) + turn
            w = reach[q]
            acc = min((k * (d + d_dot * w) + PERTURBATION_KM_S2) / (1.0 - 0.5 * k * w * w), A_SRV_KM_S2)
            out[j, q] = max(0.0, d - d_dot * w) - 0.5 * acc * w * w < limit
    return out


class _Segment:
    """One coast segment of the servicer against one object: the object by SGP4 turned to GCRF with
    the rotation m of the segment's start (TEME turns against GCRF by ~1e-9 rad in two minutes: a
    few micrometres), the servicer propagated from the segment's start."""

    def __init__(self, srv: _Servicer, tle, k: int, m):
        self.srv, self.sat, self.k, self.m = srv, tle.satrec, k, m

    def relative_to(self, t, rs, vs):
        """relative() with the servicer's states (rs, vs) at the times t given."""
        u1, u2 = self.srv.clock.utc(t)
        err, r, v = self.sat.sgp4_array(np.ascontiguousarray(u1, dtype=float), np.ascontiguousarray(u2, dtype=float))
        r, v = np.asarray(r, dtype=float), np.asarray(v, dtype=float)
        r[err != 0] = np.nan
        return r @ self.m.T - rs, v @ self.m.T - vs

    def relative(self, t):
        """Object minus servicer (position km, velocity km/s) at times t (array); NaN where SGP4 fails."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return self.relative_to(t, *self.srv.states(self.k, t))


def _closest(seg: _Segment, t0: float, t1: float):
    """(t, miss, rel speed) of the closest approach on [t0, t1]: the root of the range rate, else the
    nearer end; None where SGP4 fails there."""
    def rate(t):
        dr, dv = seg.relative(t)
        return float(dr[0] @ dv[0])

    f0, f1 = rate(t0), rate(t1)
    if not (math.isfinite(f0) and math.isfinite(f1)):
        return None
    if f0 < 0.0 < f1:
        t = brentq(rate, t0, t1, xtol=1e-6, rtol=1e-14)
    else:
        ends = seg.relative(np.array([t0, t1]))[0]
        t = t0 if np.linalg.norm(ends[0]) <= np.linalg.norm(ends[1]) else t1
    dr, dv = seg.relative(t)
    return t, float(np.linalg.norm(dr[0])), float(np.linalg.norm(dv[0]))


def relative_acceleration_bound(dr, dv, reach):
    """A bound [km/s^2] on the relative acceleration of two bodies above the Earth's surface over
    +-reach of a sample where they are dr apart closing at dv (arrays of norms): point-mass gravity
    differs between two points by at most its gradient's largest eigenvalue 2 mu / rho^3 times their
    distance, rho the least radius on the chord between them (at least sqrt(R_E^2 - (s/2)^2) for a
    chord of length s). Their distance stays within s0 = dr + dv reach plus a reach^2 / 2; with s1 =
    s0 + A_MAX reach^2 / 2 bounding it, a <= (L s0 + PERTURBATION) / (1 - L reach^2 / 2), never more
    than A_MAX (both bodies' full gravity). PERTURBATION bounds J2 (both bodies), J3, J4 and drag."""
    s1 = dr + dv * reach + 0.5 * A_MAX_KM_S2 * reach * reach
    rho2 = R_EARTH * R_EARTH - 0.25 * s1 * s1
    lip = 2.0 * MU_EARTH / np.maximum(rho2, 1e-9) ** 1.5
    den = 1.0 - 0.5 * lip * reach * reach
    a = (lip * (dr + dv * reach) + PERTURBATION_KM_S2) / np.maximum(den, 1e-9)
    return np.where((rho2 > (0.5 * R_EARTH) ** 2) & (den > 0.5), np.minimum(a, A_MAX_KM_S2), A_MAX_KM_S2)


def near_samples(dr, dv, reach, threshold_km):
    """Samples near which the object may come within the threshold: the straight-line relative
    motion's least distance within +-reach of the sample, less a reach^2 / 2 (the most the relative
    acceleration a, relative_acceleration_bound, can bend it), under the threshold. dr, dv (..., 3);
    NaN counts as near."""
    w2 = np.einsum("...i,...i->...", dv, dv)
    tau = np.clip(-np.einsum("...i,...i->...", dr, dv) / np.maximum(w2, 1e-30), -reach, reach)
    d = np.linalg.norm(dr + dv * tau[..., None], axis=-1)
    a = relative_acceleration_bound(np.linalg.norm(dr, axis=-1), np.sqrt(w2), reach)
    return np.nan_to_num(d - 0.5 * a * reach * reach, nan=-np.inf) < threshold_km


def _segment_hits(srv: _Servicer, tle, k: int, m, threshold_km: float, fine_s: float):
    """The closest approaches on coarse segment k: fine samples fine_s apart, the time filter again,
    then the range-rate root on each fine interval it keeps. Returns [(t, miss, speed)] per fine
    interval, in time order."""
    seg = _Segment(srv, tle, k, m)
    tf, rs, vs = srv.fine(k, fine_s)
    n = len(tf) - 1
    dr, dv = seg.relative_to(tf, rs, vs)
    near = near_samples(dr, dv, tf[1] - tf[0], threshold_km)
    out = []
    for q in sorted({int(x) for i in np.nonzero(near)[0] for x in (i - 1, i) if 0 <= x < n}):
        hit = _closest(seg, tf[q], tf[q + 1])
        if hit is not None:
            out.append((q, hit))
    return out


def _merge(hits, gap_s: float = 60.0) -> list:
    """The closest hit of each pass: hits [(key, (t, miss, speed))] in time order, a pass being a run
    of hits less than gap_s apart (two passes of one object in LEO are tens of minutes apart)."""
    out, t_last = [], None
    for _, hit in hits:
        if out and hit[0] - t_last < gap_s:
            if hit[1] < out[-1][1]:
                out[-1] = hit
        else:
            out.append(hit)
        t_last = hit[0]
    return out


def screen(plan: dict, r0, v0, catalogue, *, threshold_km: float = THRESHOLD_KM, exclude=(),
           step_s: float = STEP_S, fine_s: float = FINE_S) -> dict:
    """Every approach of the plan's servicer (initial state r0, v0) within threshold_km of an object
    of catalogue ([(id, name, Tle)], read_catalogue's), excluding the ids in exclude. Returns
    {"threshold_km", "objects", "screened", "after_band", "propagated", "windows", "refined",
    "approaches"}
    (approaches as Approach dicts by time: the closest point of each pass)."""
    srv = _Servicer(plan, lambda model, clock, pole: sample_plan(r0, v0, plan, step_s))
    return _screen(srv, catalogue, threshold_km, exclude, fine_s)


def screen_coast(plan: dict, r, v, t0: float, span_s: float, catalogue, *, threshold_km: float = THRESHOLD_KM,
                 step_s: float = STEP_S, fine_s: float = FINE_S, samples=None) -> dict:
    """screen() of a coast in the plan's model from the state (r, v) at mission time t0 over span_s
    (e.g. the drift after a missed impulse, plans/safety.py); samples: the coast's (t, r, v) every
    step_s when the caller flew it already (plans/trajectory.py coast_samples_many)."""
    srv = _Servicer(plan, lambda model, clock, pole: samples if samples is not None else
                    coast_samples(model, r, v, t0, span_s, step_s, pole))
    return _screen(srv, catalogue, threshold_km, (), fine_s)


def _screen(srv: _Servicer, catalogue, threshold_km: float, exclude, fine_s: float) -> dict:
    """screen() of the trajectory srv."""
    skip = set(exclude)
    objs = [(i, n, t) for i, n, t in catalogue if i not in skip]
    lo, hi = _radius_range(srv.r, srv.v)
    lo, hi = lo - threshold_km, hi + threshold_km
    kept = []
    for o in objs:
        rp, ra = _band(o[2])
        if rp - BAND_PAD_KM <= hi and ra + BAND_PAD_KM >= lo:
            kept.append(o)
    approaches, windows, refined = [], 0, 0
    dt = np.diff(srv.t)
    reach = np.maximum(np.concatenate([dt, [0.0]]), np.concatenate([[0.0], dt]))[None]
    last = len(srv.t) - 1
    # the first filter in TEME: the servicer's samples turned once, distances and products unchanged
    m = teme_to_gcrf_matrix(*srv.clock.tt(srv.t))
    r_srv, v_srv = np.einsum("tji,tj->ti", m, srv.r), np.einsum("tji,tj->ti", m, srv.v)
    u1, u2 = (np.ascontiguousarray(u, dtype=float) for u in srv.clock.utc(srv.t))
    propagated = 0
    for a in range(0, len(kept), CHUNK):
        part = kept[a:a + CHUNK]
        sats = [t.satrec for _, _, t in part]
        maybe = plane_near(_mean_planes(sats, u1[-1], u2[-1]), u1, u2, r_srv, v_srv, reach[0], threshold_km)
        rows, cols = np.nonzero(maybe)                   # row-major: each object's samples together
        bounds = np.searchsorted(rows, np.arange(len(part) + 1))
        r, v = np.empty((rows.size, 3)), np.empty((rows.size, 3))
        for j in range(len(part)):
            q = slice(bounds[j], bounds[j + 1])
            if q.start == q.stop:
                continue
            err, r[q], v[q] = sats[j].sgp4_array(u1[cols[q]], u2[cols[q]])
            r[q][err != 0] = np.nan
        propagated += rows.size
        near_all = near_samples(r - r_srv[cols], v - v_srv[cols], reach[0, cols], threshold_km)
        for j in np.unique(rows[near_all]):
            q = slice(bounds[j], bounds[j + 1])
            near = np.zeros(len(srv.t), dtype=bool)
            near[cols[q][near_all[q]]] = True
            oid, name, tle = part[j]
            segs = sorted({int(q) for k in np.nonzero(near)[0] for q in (k - 1, k) if 0 <= q < last})
            windows += len(segs)
            hits = []
            for k in segs:
                found = _segment_hits(srv, tle, k, m[k], threshold_km, fine_s)
                refined += len(found)
                hits += [((k, q), hit) for q, hit in found]
            for t, miss, speed in _merge(hits):
                if miss < threshold_km:
                    approaches.append(Approach(oid, name, t, srv.clock.iso(t), miss, speed))
    approaches.sort(key=lambda x: x.t_s)
    return {"threshold_km": threshold_km, "objects": len(catalogue), "screened": len(objs),
            "after_band": len(kept), "propagated": propagated, "windows": windows, "refined": refined,
            "approaches": [x.as_dict() for x in approaches]}
