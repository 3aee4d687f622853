"""Conjunction cases for bench/safety.py and test/core/test_screen.py: objects planted to pass close
to a planned trajectory (TLEs fitted so that SGP4 puts them where asked), random LEO catalogues, and
the brute-force closest approach the screen is checked against.

- ``plant(plan, r0, v0, t_c, offset_km, angle_deg, satnum)``: a TLE whose SGP4 position at mission
  time t_c is the servicer's plus offset_km across the relative velocity, its velocity the
  servicer's turned by angle_deg about the radius (a crossing orbit); fitted by fixed-point
  iteration on the exported TLE (its rounding leaves ~20 m).
- ``random_catalogue(n, seed, epoch)``: n TLEs spread over LEO (perigee 300-2,000 km, e <= 0.05,
  any inclination, B* <= 6e-4), seeded.
- ``brute_min(plan, r0, v0, tle, coarse_s, fine_s)``: the least distance over the whole plan by dense
  sampling (every coarse_s, then every fine_s around each local minimum below 200 km), no filter.
"""
from __future__ import annotations

import math

import numpy as np

from msfi_core.astro import dynamics, j2, kepler
from msfi_core.astro.constants import R_EARTH
from msfi_core.astro.frames import teme_to_gcrf_matrix
from msfi_core.astro.timescales import MissionClock
from msfi_core.astro.tle import elements_to_tle, parse_tle
from msfi_core.plans.trajectory import sample_plan


def _elements(r, v) -> dict:
    el = kepler.state_to_elements(r, v)
    return {"a_km": float(el["a"]), "e": float(el["e"]), "i_deg": math.degrees(float(el["i"])),
            "raan_deg": math.degrees(float(el["raan"])), "argp_deg": math.degrees(float(el["argp"])),
            "nu_deg": math.degrees(float(el["nu"]))}


_CACHE: dict = {}


def _cached(plan, r0, v0) -> dict:
    """The plan's trajectory samples (60 s), and what brute_min keeps of it, for the last plan asked."""
    key = (plan["epoch"], plan["total_dv_m_s"], tuple(np.round(np.asarray(r0, dtype=float), 9)))
    if key not in _CACHE:
        _CACHE.clear()
        _CACHE[key] = {"samples": sample_plan(r0, v0, plan, 60.0)}
    return _CACHE[key]


def _servicer_at(plan, r0, v0, t):
    ts, rs, vs = _cached(plan, r0, v0)["samples"]
    k = int(np.searchsorted(ts, t, side="right") - 1)
    model = dynamics.model(plan["dynamics"]["model"])
    pole = j2.pole_at(MissionClock.from_iso(plan["epoch"])) if model.needs_pole else None
    r, v = model.propagate(rs[k], vs[k], np.array([t - ts[k]]), pole)
    return np.asarray(r).reshape(3), np.asarray(v).reshape(3)


def fit_tle(r_gcrf, v_gcrf, epoch_iso: str, satnum: int, name: str = "PLANTED", iterations: int = 8):
    """(line1, line2) of a TLE at epoch_iso whose SGP4 state there is (r, v) GCRF, to its rounding."""
    clock = MissionClock.from_iso(epoch_iso)
    m = teme_to_gcrf_matrix(*clock.tt(np.array([0.0])))[0]
    r_want, v_want = m.T @ r_gcrf, m.T @ v_gcrf            # TEME
    r_in, v_in = r_want.copy(), v_want.copy()
    lines = None
    u1, u2 = clock.utc(0.0)
    for _ in range(iterations):
        lines = elements_to_tle(satnum, name, _elements(r_in, v_in), epoch_iso)
        sat = parse_tle(*lines).satrec
        _, r, v = sat.sgp4(float(u1), float(u2))
        r_in = r_in + (r_want - np.asarray(r))
        v_in = v_in + (v_want - np.asarray(v))
    return lines


def plant(plan, r0, v0, t_c: float, offset_km: float, angle_deg: float, satnum: int):
    """A TLE that passes offset_km from the servicer at mission time t_c (about: the fit's rounding)."""
    r, v = _servicer_at(plan, r0, v0, t_c)
    return plant_at(plan["epoch"], r, v, t_c, offset_km, angle_deg, satnum)


def plant_at(epoch_iso: str, r, v, t_c: float, offset_km: float, angle_deg: float, satnum: int):
    """plant() about the state (r, v) at mission time t_c of a mission starting at epoch_iso."""
    rhat = r / np.linalg.norm(r)
    a = math.radians(angle_deg)
    # the servicer's velocity turned about the radius: same speed, another plane
    v_obj = v * math.cos(a) + np.cross(rhat, v) * math.sin(a) + rhat * (rhat @ v) * (1 - math.cos(a))
    rel = v_obj - v
    across = np.cross(rel, rhat)
    across /= np.linalg.norm(across)
    clock = MissionClock.from_iso(epoch_iso)
    # the epoch on a whole millisecond (the TLE holds it to ~1 ms): the object set back to it
    epoch = clock.iso(t_c)
    t_e = clock.seconds_of_iso(epoch)
    r_c, v_c = kepler.propagate(r + offset_km * across, v_obj, np.array([t_e - t_c]))
    return fit_tle(np.asarray(r_c).reshape(3), np.asarray(v_c).reshape(3), epoch, satnum)


def random_catalogue(n: int, seed: int, epoch_iso: str, first_satnum: int = 10000):
    """n seeded TLEs over LEO at epoch_iso: [(id, name, line1, line2)]."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        rp = R_EARTH + rng.uniform(300.0, 2000.0)
        e = rng.uniform(0.0, 0.05)
        a = rp / (1 - e)
        el = {"a_km": a, "e": e, "i_deg": float(rng.uniform(0.0, 180.0)), "raan_deg": float(rng.uniform(0, 360)),
              "argp_deg": float(rng.uniform(0, 360)), "nu_deg": float(rng.uniform(0, 360)),
              "bstar": float(rng.uniform(0.0, 6e-4))}
        satnum = first_satnum + k
        l1, l2 = elements_to_tle(satnum, f"OBJ{satnum}", el, epoch_iso)
        out.append((f"{satnum:05d}", f"OBJ{satnum}", l1, l2))
    return out


def brute_min(plan, r0, v0, tle, coarse_s: float = 1.0, fine_s: float = 1e-3, near_km: float = 200.0):
    """(t, miss km) of the closest approach of tle (a parsed Tle) over the plan, by sampling every
    coarse_s and then every fine_s within coarse_s of each local minimum under near_km (there with
    the rotation TEME -> GCRF of the minimum's time: it turns by ~1e-10 rad in a second). The
    servicer's samples and rotations are kept for the next object of the same plan (_cached)."""
    clock = MissionClock.from_iso(plan["epoch"])
    model = dynamics.model(plan["dynamics"]["model"])
    pole = j2.pole_at(clock) if model.needs_pole else None
    cache = _cached(plan, r0, v0)
    ts, rs, vs = cache["samples"]

    def servicer(t):
        k = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(ts) - 2)
        out = np.empty((t.size, 3))
        for seg in np.unique(k):
            sel = k == seg
            r, _ = model.propagate(rs[seg], vs[seg], t[sel] - ts[seg], pole)
            out[sel] = np.asarray(r).reshape(-1, 3)
        return out

    def teme(t):
        u1, u2 = clock.utc(t)
        _, r, _ = tle.satrec.sgp4_array(np.ascontiguousarray(u1), np.ascontiguousarray(u2))
        return np.asarray(r)

    if ("grid", coarse_s) not in cache:
        t = np.arange(0.0, ts[-1], coarse_s)
        cache["grid", coarse_s] = (t, teme_to_gcrf_matrix(*clock.tt(t)), servicer(t))
    t, m, srv = cache["grid", coarse_s]
    d = np.linalg.norm(np.einsum("tij,tj->ti", m, teme(t)) - srv, axis=1)
    best = (math.inf, math.inf)
    local = np.nonzero((d[1:-1] <= d[:-2]) & (d[1:-1] <= d[2:]) & (d[1:-1] < near_km))[0] + 1
    for i in local:
        tf = np.arange(t[i] - coarse_s, t[i] + coarse_s, fine_s)
        df = np.linalg.norm(teme(tf) @ m[i].T - servicer(tf), axis=1)
        j = int(np.argmin(df))
        if df[j] < best[1]:
            best = (float(tf[j]), float(df[j]))
    if not local.size:
        i = int(np.argmin(d))
        best = (float(t[i]), float(d[i]))
    return best
