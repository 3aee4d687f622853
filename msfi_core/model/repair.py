"""Constraint repair (paper Sections 2.3.2-2.3.3, Appendix A), derived afresh.

IC repair works at the flyby point r (on the servicer plane, unit normal n) in LVLH
(x = r/|r|, y = n x x): the servicer's flyby velocity is v (cos g x + sin g y), with speed v and
flight-direction angle g. With the target velocity v_t, the Earth-to-Sun unit vector s, u = cos g x
+ sin g y, S = sin^2 g, w = v^2:

- relative speed |v u - v_t| <= dv_rel:   v^2 - 2 (u.v_t) v + |v_t|^2 - dv_rel^2 <= 0
      -> [b - sqrt(b^2 - c), b + sqrt(b^2 - c)], b = u.v_t, c = |v_t|^2 - dv_rel^2 (empty if b^2 < c)
- sun exclusion angle alpha >= alpha_min, alpha = acos(s.d / |d|), d = v u - v_t.
  With q(v) = s.d = (s.u) v - s.v_t and Q(v) = q^2 - cos^2(alpha_min) |d|^2:
      cos(alpha_min) > 0:  {q <= 0} U {Q <= 0}     (for q > 0 the condition is Q <= 0)
      cos(alpha_min) <= 0: {q <= 0} n {Q >= 0}
  Q(v) = a2 v^2 + b2 v + c2, a2 = (s.u)^2 - k, b2 = -2[(s.u)(s.v_t) - k (u.v_t)],
  c2 = (s.v_t)^2 - k |v_t|^2, k = cos^2(alpha_min)  (the paper's Eqs. 11-14, as unions/intersections)
- eccentricity e <= e_max: e^2 = 1 + (r^2 S / mu^2) w^2 - (2 r S / mu) w, so
      w in (mu / r) [1 -/+ sqrt(1 - (1 - e_max^2) / S)],   empty if S < 1 - e_max^2
  (the paper's Eq. 15; the gamma bound of Eq. 7 is where the root is real)
- perigee r_p = p / (1 + e) >= r_p,min with p = r^2 w S / mu: squaring p - r_pm >= r_pm e (p >= r_pm
  holds at the bound) gives p (1 - r_pm^2 / (r^2 S)) >= 2 r_pm (1 - r_pm / r), i.e. LINEAR in w:
      w >= 2 mu r_pm (r - r_pm) / (r (r^2 S - r_pm^2)),   empty if sin g <= r_pm / r or r <= r_pm
  There is no upper bound from the perigee (a hyperbola has a perigee too): the paper's Eq. 16
  upper bound sqrt(2 mu / r) and its b4 (which differs between Eq. 16 and Eq. A16) are not used;
  e <= e_max < 1 bounds the speed from above.
- [v_min, v_max].

The feasible gamma set is [gamma_min, gamma_max] intersected with the e_max bound (sin g >=
sqrt(1 - e_max^2)) and the perigee bound (sin g > r_pm / r): one interval around 90 degrees.

Sets are closed intervals (boundaries included, so a clamped speed is feasible to rounding), held
in small fixed arrays by the compiled code. test/core/test_repair_sets.py proves them against a dense speed
grid on random geometries.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from msfi_core.jit import JIT
from msfi_core.model.layout import (
    P_ASLMIN,
    P_EMAX,
    P_FDMIN,
    P_GMAX,
    P_GMIN,
    P_MU,
    P_RELMAX,
    P_RPMIN,
    P_STANDOFF,
    P_VMAX,
    P_VMIN,
    ic_vector,
)

MAX_IV = 8
INF = np.inf


@nb.njit(**JIT)
def _sort_merge(lo, hi, n):
    """Sort intervals by lo (insertion sort) and merge overlaps in place; returns the new count."""
    for i in range(1, n):
        a, b = lo[i], hi[i]
        j = i - 1
        while j >= 0 and lo[j] > a:
            lo[j + 1] = lo[j]
            hi[j + 1] = hi[j]
            j -= 1
        lo[j + 1] = a
        hi[j + 1] = b
    m = 0
    for i in range(n):
        if m > 0 and lo[i] <= hi[m - 1]:
            if hi[i] > hi[m - 1]:
                hi[m - 1] = hi[i]
        else:
            lo[m] = lo[i]
            hi[m] = hi[i]
            m += 1
    return m


@nb.njit(**JIT)
def _intersect(alo, ahi, na, blo, bhi, nbb, olo, ohi):
    m = 0
    for i in range(na):
        for j in range(nbb):
            a = max(alo[i], blo[j])
            b = min(ahi[i], bhi[j])
            if a <= b and m < MAX_IV:
                olo[m] = a
                ohi[m] = b
                m += 1
    return _sort_merge(olo, ohi, m)


@nb.njit(**JIT)
def _linear_le(k1, k0, lo, hi):
    """{v : k1 v - k0 <= 0} into lo/hi; returns the count."""
    if k1 > 0.0:
        lo[0], hi[0] = -INF, k0 / k1
        return 1
    if k1 < 0.0:
        lo[0], hi[0] = k0 / k1, INF
        return 1
    if k0 >= 0.0:
        lo[0], hi[0] = -INF, INF
        return 1
    return 0


@nb.njit(**JIT)
def _quadratic_le(a, b, c, lo, hi):
    """{v : a v^2 + b v + c <= 0} into lo/hi; returns the count."""
    scale = abs(a) + abs(b) + abs(c)
    if scale == 0.0:
        lo[0], hi[0] = -INF, INF
        return 1
    if abs(a) <= 1e-14 * scale:
        return _linear_le(b, -c, lo, hi)
    disc = b * b - 4.0 * a * c
    if a > 0.0:
        if disc < 0.0:
            return 0
        sq = math.sqrt(disc)
        lo[0], hi[0] = (-b - sq) / (2.0 * a), (-b + sq) / (2.0 * a)
        return 1
    if disc <= 0.0:
        lo[0], hi[0] = -INF, INF
        return 1
    sq = math.sqrt(disc)
    r1, r2 = (-b + sq) / (2.0 * a), (-b - sq) / (2.0 * a)     # a < 0: r1 < r2
    lo[0], hi[0] = -INF, r1
    lo[1], hi[1] = r2, INF
    return 2


@nb.njit(**JIT)
def gamma_interval(r, rp_min, gamma_min, gamma_max, e_max):
    """Feasible flight-direction angles [lo, hi] (rad) at radius r; (nan, nan) when empty."""
    lo, hi = gamma_min, gamma_max
    se = math.sqrt(max(0.0, 1.0 - e_max * e_max))
    g_e = math.asin(min(1.0, se))
    lo = max(lo, g_e)
    hi = min(hi, math.pi - g_e)
    if rp_min > 0.0:
        if rp_min >= r:
            return math.nan, math.nan
        g_p = math.asin(rp_min / r) + 1e-12
        lo = max(lo, g_p)
        hi = min(hi, math.pi - g_p)
    if lo > hi:
        return math.nan, math.nan
    return lo, hi


@nb.njit(**JIT)
def _and(cur_lo, cur_hi, nc, a_lo, a_hi, na, tmp_lo, tmp_hi):
    """cur (nc intervals) intersected with a (na) in place (tmp: scratch); returns the count."""
    nc = _intersect(cur_lo, cur_hi, nc, a_lo, a_hi, na, tmp_lo, tmp_hi)
    cur_lo[:nc] = tmp_lo[:nc]
    cur_hi[:nc] = tmp_hi[:nc]
    return nc


@nb.njit(**JIT)
def _sun_angle_set(su, svt, uvt, vt2, asl_min, a_lo, a_hi, b_lo, b_hi, tmp_lo, tmp_hi):
    """The speeds whose relative velocity keeps the sun exclusion angle (module docstring: q <= 0,
    with Q <= 0 or Q >= 0 by the sign of cos(alpha_min)) into a_lo/a_hi; returns their count."""
    ca = math.cos(asl_min)
    k = ca * ca
    a2 = su * su - k
    b2 = -2.0 * (su * svt - k * uvt)
    c2 = svt * svt - k * vt2
    na = _linear_le(su, svt, a_lo, a_hi)                  # q <= 0
    if ca > 0.0:
        nbq = _quadratic_le(a2, b2, c2, b_lo, b_hi)        # Q <= 0
        for i in range(nbq):
            a_lo[na + i] = b_lo[i]
            a_hi[na + i] = b_hi[i]
        return _sort_merge(a_lo, a_hi, na + nbq)
    nbq = _quadratic_le(-a2, -b2, -c2, b_lo, b_hi)         # Q >= 0
    na = _intersect(a_lo, a_hi, na, b_lo, b_hi, nbq, tmp_lo, tmp_hi)
    a_lo[:na] = tmp_lo[:na]
    a_hi[:na] = tmp_hi[:na]
    return na


@nb.njit(**JIT)
def _flyby_distance_set(cg, xvt, uvt, vt2, standoff, fd_min, a_lo, a_hi):
    """The speeds whose flyby passes the target at least fd_min away (the aim point the standoff
    above or below it): standoff^2 (1 - (x.d)^2 / |d|^2) >= fd_min^2 with d = v u - v_t and x.u =
    cos(gamma), i.e. (v cos(gamma) - x.v_t)^2 <= k |d|^2, k = 1 - (fd_min / standoff)^2, a quadratic
    in v, into a_lo/a_hi; returns their count."""
    if fd_min >= standoff:
        return 0
    kk = 1.0 - (fd_min / standoff) ** 2
    return _quadratic_le(cg * cg - kk, -2.0 * cg * xvt + 2.0 * kk * uvt, xvt * xvt - kk * vt2, a_lo, a_hi)


@nb.njit(**JIT)
def speed_set(gamma, rvec, vt, s, n, prm, olo, ohi):
    """Feasible flyby speeds at flight-direction angle gamma (module docstring) into olo/ohi
    (arrays of MAX_IV); returns the number of disjoint closed intervals (0: empty). The bounds come
    from the kernel's parameter vector prm (model/layout.py: MU, RELMAX, ASLMIN, EMAX, RPMIN, VMIN,
    VMAX)."""
    mu, rel_max, asl_min, e_max = prm[P_MU], prm[P_RELMAX], prm[P_ASLMIN], prm[P_EMAX]
    rp_min, v_min, v_max = prm[P_RPMIN], prm[P_VMIN], prm[P_VMAX]
    rr = math.sqrt(rvec[0] ** 2 + rvec[1] ** 2 + rvec[2] ** 2)
    x0, x1, x2 = rvec[0] / rr, rvec[1] / rr, rvec[2] / rr
    y0 = n[1] * x2 - n[2] * x1
    y1 = n[2] * x0 - n[0] * x2
    y2 = n[0] * x1 - n[1] * x0
    yn = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    y0, y1, y2 = y0 / yn, y1 / yn, y2 / yn
    cg, sg = math.cos(gamma), math.sin(gamma)
    u0, u1, u2 = cg * x0 + sg * y0, cg * x1 + sg * y1, cg * x2 + sg * y2
    uvt = u0 * vt[0] + u1 * vt[1] + u2 * vt[2]
    vt2 = vt[0] ** 2 + vt[1] ** 2 + vt[2] ** 2
    su = s[0] * u0 + s[1] * u1 + s[2] * u2
    svt = s[0] * vt[0] + s[1] * vt[1] + s[2] * vt[2]

    cur_lo = np.empty(MAX_IV)
    cur_hi = np.empty(MAX_IV)
    tmp_lo = np.empty(MAX_IV)
    tmp_hi = np.empty(MAX_IV)
    a_lo = np.empty(MAX_IV)
    a_hi = np.empty(MAX_IV)
    b_lo = np.empty(MAX_IV)
    b_hi = np.empty(MAX_IV)

    # D: [v_min, v_max]
    cur_lo[0], cur_hi[0] = v_min, v_max
    nc = 1
    # E: relative speed
    if math.isfinite(rel_max):
        b = uvt
        c = vt2 - rel_max * rel_max
        disc = b * b - c
        if disc < 0.0:
            return 0
        sq = math.sqrt(disc)
        a_lo[0], a_hi[0] = b - sq, b + sq
        nc = _and(cur_lo, cur_hi, nc, a_lo, a_hi, 1, tmp_lo, tmp_hi)
        if nc == 0:
            return 0
    # F: sun exclusion angle
    na = _sun_angle_set(su, svt, uvt, vt2, asl_min, a_lo, a_hi, b_lo, b_hi, tmp_lo, tmp_hi)
    nc = _and(cur_lo, cur_hi, nc, a_lo, a_hi, na, tmp_lo, tmp_hi)
    if nc == 0:
        return 0
    # G: eccentricity
    ss = sg * sg
    if ss < 1.0 - e_max * e_max:
        return 0
    root = math.sqrt(max(0.0, 1.0 - (1.0 - e_max * e_max) / ss))
    a_lo[0] = math.sqrt(max(0.0, mu / rr * (1.0 - root)))
    a_hi[0] = math.sqrt(mu / rr * (1.0 + root))
    nc = _and(cur_lo, cur_hi, nc, a_lo, a_hi, 1, tmp_lo, tmp_hi)
    if nc == 0:
        return 0
    # H: perigee
    if rp_min > 0.0:
        if rr <= rp_min or math.sqrt(ss) <= rp_min / rr:
            return 0
        w_min = 2.0 * mu * rp_min * (rr - rp_min) / (rr * (rr * rr * ss - rp_min * rp_min))
        a_lo[0], a_hi[0] = math.sqrt(w_min), INF
        nc = _and(cur_lo, cur_hi, nc, a_lo, a_hi, 1, tmp_lo, tmp_hi)
        if nc == 0:
            return 0
    # I: the flyby's closest approach (model/standoff.py)
    if prm[P_STANDOFF] > 0.0 and prm[P_FDMIN] > 0.0:
        xvt = x0 * vt[0] + x1 * vt[1] + x2 * vt[2]
        nq = _flyby_distance_set(cg, xvt, uvt, vt2, prm[P_STANDOFF], prm[P_FDMIN], a_lo, a_hi)
        nc = _and(cur_lo, cur_hi, nc, a_lo, a_hi, nq, tmp_lo, tmp_hi)
    for i in range(nc):
        olo[i] = cur_lo[i]
        ohi[i] = cur_hi[i]
    return nc


#: angles of the scan grid over the feasible gamma interval (30 deg: 0.125 deg apart)
ANGLE_SCAN = 241


@nb.njit(**JIT)
def nearest_feasible_angle(g, glo, ghi, rvec, vt, s, n, prm, olo, ohi):
    """Angle search of IC repair: the angle nearest to g, among g itself and the ANGLE_SCAN evenly
    spaced angles of [glo, ghi], whose speed set is not empty; returns (angle, interval count)
    with the set in olo/ohi, or (nan, 0) when no angle of the grid has one."""
    m = speed_set(g, rvec, vt, s, n, prm, olo, ohi)
    if m > 0:
        return g, m
    if not (ghi > glo):
        return math.nan, 0
    step = (ghi - glo) / (ANGLE_SCAN - 1)
    k0 = int(math.floor((g - glo) / step))          # grid angles k0 and k0 + 1 bracket g
    lo_k, hi_k = k0, k0 + 1                         # next candidates below and above g
    while lo_k >= 0 or hi_k < ANGLE_SCAN:
        below = min(glo + lo_k * step, ghi) if lo_k >= 0 else -INF
        above = min(glo + hi_k * step, ghi) if hi_k < ANGLE_SCAN else INF
        if hi_k >= ANGLE_SCAN or (lo_k >= 0 and g - below <= above - g):
            a = below
            lo_k -= 1
        else:
            a = above
            hi_k += 1
        m = speed_set(a, rvec, vt, s, n, prm, olo, ohi)
        if m > 0:
            return a, m
    return math.nan, 0


@nb.njit(**JIT)
def feasible_angle_table(cand_r, cand_v, cand_s, counts, normal, prm, out):
    """out[j, c] = True where candidate c of target j (flyby point cand_r, target velocity cand_v,
    sun cand_s) has a flight-direction angle in the repair's gamma interval whose speed set is not
    empty (the angle search's grid, nearest_feasible_angle): IC repair can make its flyby feasible."""
    lo = np.empty(MAX_IV)
    hi = np.empty(MAX_IV)
    for j in range(cand_r.shape[0]):
        for c in range(counts[j]):
            rf = cand_r[j, c]
            rr = math.sqrt(rf[0] ** 2 + rf[1] ** 2 + rf[2] ** 2)
            glo, ghi = gamma_interval(rr, prm[P_RPMIN], prm[P_GMIN], prm[P_GMAX], prm[P_EMAX])
            if math.isnan(glo):
                out[j, c] = False
                continue
            g, m = nearest_feasible_angle(0.5 * (glo + ghi), glo, ghi, rf, cand_v[j, c], cand_s[j, c], normal, prm,
                                          lo, hi)
            out[j, c] = m > 0


#: how far inside its speed interval a sampled flyby speed is put (km/s): plans flown from the
#: samples keep this margin on the relative-speed and ASL bounds
SAMPLE_MARGIN = 1e-6


@nb.njit(**JIT)
def flyby_samples(cand_r, cand_v, cand_s, counts, normal, prm, n_angles, out_g, out_v, out_n):
    """Feasible flyby velocities of every candidate, for the decomposition search: among the
    ANGLE_SCAN angles of the repair's gamma interval whose speed set is not empty (the angle
    search's grid), n_angles spread evenly over them (all, if fewer); at each, the speed of the set
    nearest to the local circular speed and the two ends of the set (SAMPLE_MARGIN inside).
    out_g, out_v (targets, candidates, n_angles * 3): angles (rad) and speeds (km/s); out_n the
    count per candidate."""
    lo = np.empty(MAX_IV)
    hi = np.empty(MAX_IV)
    ok = np.empty(ANGLE_SCAN, dtype=np.bool_)
    mu = prm[P_MU]
    for j in range(cand_r.shape[0]):
        for c in range(counts[j]):
            rf = cand_r[j, c]
            rr = math.sqrt(rf[0] ** 2 + rf[1] ** 2 + rf[2] ** 2)
            k = 0
            glo, ghi = gamma_interval(rr, prm[P_RPMIN], prm[P_GMIN], prm[P_GMAX], prm[P_EMAX])
            if math.isnan(glo):
                out_n[j, c] = 0
                continue
            n_ok = 0
            for a in range(ANGLE_SCAN):
                g = glo + (ghi - glo) * a / (ANGLE_SCAN - 1)
                ok[a] = speed_set(g, rf, cand_v[j, c], cand_s[j, c], normal, prm, lo, hi) > 0
                if ok[a]:
                    n_ok += 1
            v_circ = math.sqrt(mu / rr)
            taken = 0
            seen = 0
            for a in range(ANGLE_SCAN):
                if not ok[a]:
                    continue
                # the pick-th feasible angle, pick spread evenly over 0 .. n_ok - 1
                want = (taken * (n_ok - 1)) // max(1, n_angles - 1) if n_ok > n_angles else seen
                if seen != want or taken >= n_angles:
                    seen += 1
                    continue
                seen += 1
                taken += 1
                g = glo + (ghi - glo) * a / (ANGLE_SCAN - 1)
                m = speed_set(g, rf, cand_v[j, c], cand_s[j, c], normal, prm, lo, hi)
                best = clamp_to_set(v_circ, lo, hi, m)
                for s in range(3):
                    q = 0 if s == 1 else m - 1
                    if s == 0:
                        for qq in range(m):
                            if lo[qq] - 1e-6 <= best <= hi[qq] + 1e-6:
                                q = qq
                    if not (hi[q] - lo[q] > 2.0 * SAMPLE_MARGIN) or not math.isfinite(lo[q]):
                        continue
                    if s == 0:
                        v = min(max(best, lo[q] + SAMPLE_MARGIN), hi[q] - SAMPLE_MARGIN)
                    elif s == 1:
                        v = lo[q] + SAMPLE_MARGIN
                    else:
                        v = hi[q] - SAMPLE_MARGIN
                    if not math.isfinite(v) or v <= 0.0:
                        continue
                    out_g[j, c, k] = g
                    out_v[j, c, k] = v
                    k += 1
            out_n[j, c] = k


_INSIDE = 1e-9      # km/s: a clamped speed is put this far inside its interval (rounding margin)


@nb.njit(**JIT)
def clamp_to_set(v, lo, hi, n):
    """v if inside the union of [lo_i, hi_i], else the nearest boundary, moved inside by 1e-9 km/s
    (or half the interval, if shorter) so that the repaired flyby satisfies the constraint rather
    than touching it to rounding."""
    best = math.nan
    dist = INF
    for i in range(n):
        if lo[i] <= v <= hi[i]:
            return v
        margin = min(_INSIDE, 0.5 * (hi[i] - lo[i]))
        if math.isfinite(lo[i]) and abs(lo[i] - v) < dist:
            dist = abs(lo[i] - v)
            best = lo[i] + margin
        if math.isfinite(hi[i]) and abs(hi[i] - v) < dist:
            dist = abs(hi[i] - v)
            best = hi[i] - margin
    return best


def feasible_speeds(gamma, r, v_target, sun, normal, **bounds):
    """Python view of :func:`speed_set`: list of (lo, hi) km/s intervals (empty list: none).
    bounds: the keywords of model/layout.py ic_vector (rel_max, asl_min, e_max, rp_min, v_min,
    v_max, mu; its defaults)."""
    lo = np.empty(MAX_IV)
    hi = np.empty(MAX_IV)
    n = speed_set(float(gamma), np.asarray(r, float), np.asarray(v_target, float), np.asarray(sun, float),
                  np.asarray(normal, float), ic_vector(**bounds), lo, hi)
    return [(float(lo[i]), float(hi[i])) for i in range(n)]


def nearest_feasible(gamma, gamma_lo, gamma_hi, r, v_target, sun, normal, **bounds):
    """Python view of :func:`nearest_feasible_angle`: (angle or nan, [(lo, hi) km/s]); bounds as
    feasible_speeds'."""
    lo = np.empty(MAX_IV)
    hi = np.empty(MAX_IV)
    a, n = nearest_feasible_angle(float(gamma), float(gamma_lo), float(gamma_hi), np.asarray(r, float),
                                  np.asarray(v_target, float), np.asarray(sun, float), np.asarray(normal, float),
                                  ic_vector(**bounds), lo, hi)
    return float(a), [(float(lo[i]), float(hi[i])) for i in range(n)]
