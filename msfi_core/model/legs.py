"""One leg of the mission for a whole population at once (compiled, parallel over individuals).

``evaluate_leg`` takes, per individual, the servicer state at the leg start, the chosen flyby
(time, target state, sun direction) and the leg's real genes (dv1 magnitude, theta1, tau1, tau2)
and returns the impulses, the flyby velocity, the constraint values and the penalty. With the
repair method, a leg whose constraints fail is repaired (IC repair, then the TPC t1 sweep) as in
docs/spec/MODEL.md. Units inside: km, km/s, s, rad; penalties in SI (m/s, m, rad) as the paper.

The parameter vector ``prm``, the output row and the scratch buffer are declared by name in
model/layout.py; the constraints, their violation bits and names in model/constraints.py.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numba as nb
import numpy as np

from msfi_core.astro.kepler import kepler_one, perigee_radius_one
from msfi_core.astro.lambert import OK as LAMBERT_OK
from msfi_core.astro.lambert import best_one
from msfi_core.jit import JIT, PARALLEL
from msfi_core.model.constraints import N_CON, bit
from msfi_core.model.layout import (
    C_ASL,
    C_DV1,
    C_DV2,
    C_FD,
    C_REL,
    C_RP,
    CON_BIT,
    CON_BOUND,
    CON_PENALTY,
    CON_SENSE,
    CON_SI,
    K_BITS,
    K_CON,
    K_COST,
    K_DV1,
    K_DV2,
    K_PEN,
    K_T1,
    N_SCRATCH,
    N_SWEEP,
    O_BITS,
    O_CON,
    O_DV1,
    O_DV2,
    O_GENES,
    O_PEN,
    O_REPAIRED,
    O_RP_FIRST,
    O_STATUS,
    O_T1,
    O_T2,
    O_VFLY,
    P_ANGLE,
    P_ASLMIN,
    P_DVMAX,
    P_EMAX,
    P_EST,
    P_FDMIN,
    P_FINAL,
    P_GMAX,
    P_GMIN,
    P_IST,
    P_M0,
    P_MSTI,
    P_MU,
    P_NT1,
    P_RELMAX,
    P_REPAIR,
    P_REVCAP,
    P_REVWIN,
    P_RPMIN,
    P_STANDOFF,
    P_T1REFINE,
    P_VEXH,
    P_WARM,
    S_R1,
    S_R2,
    S_SWEEP,
    S_V1,
    S_V2,
    S_VARR,
    S_VDEP,
    S_VNEW,
    S_W,
    S_X,
    S_Y,
)
from msfi_core.model.repair import MAX_IV, clamp_to_set, gamma_interval, nearest_feasible_angle, speed_set
from msfi_core.model.rocket import propellant_kg_jit

# status of a leg
LEG_OK, LEG_FAILED, LEG_SKIPPED = 0, 1, 2
# violation bits (model/constraints.py)
V_DV1, V_DV2, V_REL, V_ASL, V_PERIGEE, V_FAILED = (bit(n) for n in ("impulse_1", "impulse_2", "relative_velocity",
                                                                 "asl", "perigee", "transfer"))
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0   # golden-section ratio (the t1 refinement's fallback step)
T1_BASINS = 2       # local minima of the t1 sweep refined (P_T1REFINE > 0)
BIG = 1e12          # penalty of a leg without any transfer (and of every leg after it)



@nb.njit(**JIT)
def _norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@nb.njit(**JIT)
def _lvlh_xy(r, n, x, y):
    rr = _norm(r)
    x[0], x[1], x[2] = r[0] / rr, r[1] / rr, r[2] / rr
    y[0] = n[1] * x[2] - n[2] * x[1]
    y[1] = n[2] * x[0] - n[0] * x[2]
    y[2] = n[0] * x[1] - n[1] * x[0]
    yn = _norm(y)
    y[0] /= yn
    y[1] /= yn
    y[2] /= yn


@nb.njit(**JIT)
def _period(r, v, mu):
    rr = _norm(r)
    alpha = 2.0 / rr - (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / mu
    if alpha <= 0.0:
        return math.inf
    return 2.0 * math.pi / math.sqrt(mu * alpha ** 3)


@nb.njit(**JIT)
def _rev_window(tof, period, win, cap):
    if not math.isfinite(period) or period <= 0.0:
        return 0, min(win, cap)
    m0 = int(tof / period)
    return max(0, m0 - win), min(cap, m0 + win)


@nb.njit(**JIT)
def _rev_window_between(tof, period_a, period_b, margin, cap):
    """Revolution counts from a transfer as slow as the slower orbit to one as fast as the faster,
    widened by margin on each side: where the least-cost branch lies between two orbits."""
    if not (math.isfinite(period_a) and math.isfinite(period_b)) or period_a <= 0.0 or period_b <= 0.0:
        return 0, min(cap, margin + int(tof / max(1.0, min(period_a, period_b))))
    slow = max(period_a, period_b)
    fast = min(period_a, period_b)
    return max(0, int(tof / slow) - margin), min(cap, int(tof / fast) + margin)


@nb.njit(**JIT)
def _flyby_values(rf, vfly, vt, s, prm, vals):
    """The flyby's constraint values into vals: relative speed, ASL and the closest approach of the
    straight-line relative motion to the target (the aim point rf is the standoff from the target
    radially, model/standoff.py: standoff x sqrt(1 - (r_hat . d_hat)^2); 0 without a standoff)."""
    d0, d1, d2 = vfly[0] - vt[0], vfly[1] - vt[1], vfly[2] - vt[2]
    rel = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    c = (s[0] * d0 + s[1] * d1 + s[2] * d2) / rel
    vals[C_REL] = rel
    vals[C_ASL] = math.acos(min(1.0, max(-1.0, c)))
    standoff = prm[P_STANDOFF]
    if standoff == 0.0:
        vals[C_FD] = 0.0
    else:
        cr = (rf[0] * d0 + rf[1] * d1 + rf[2] * d2) / (_norm(rf) * rel)
        vals[C_FD] = standoff * math.sqrt(max(0.0, 1.0 - cr * cr))


@nb.njit(**JIT)
def _penalty(vals, prm):
    """Penalty (SI, paper Eq. 5) and violation bits of one leg from its constraint values vals
    (kernel units, the columns of model/constraints.py BOUNDED): each row's factor times its excess
    over the bound in SI, over the table's constant arrays (model/layout.py CON_*)."""
    pen = 0.0
    bits = 0
    for j in range(N_CON):
        excess = CON_SENSE[j] * (vals[j] - prm[CON_BOUND[j]])
        if excess > 0.0:
            pen += prm[CON_PENALTY[j]] * (excess * CON_SI[j])
            bits |= CON_BIT[j]
    return pen, bits


@nb.njit(**JIT)
def _fuel(dv_km_s, prm):
    return propellant_kg_jit(prm[P_M0], prm[P_VEXH], dv_km_s * 1000.0)


# the context of one TPC sweep: the servicer state (rs, vs) at t_s, the second impulse point (r2d,
# v2d) at t2r and the perigee of the flyby arc after it, the leg's constraint values (vals: the
# flyby's relative speed and ASL are fixed by the desired flyby state; the others are written per t1)
Sweep = namedtuple("Sweep", "rs vs t_s t2r r2d v2d rp_final msti normal prm vals")
# its work arrays: Lambert workspace, the state at t1, the transfer's velocities, warm starts
Work = namedtuple("Work", "w r1 v1 vdep varr x_warm chi_warm")


@nb.njit(**JIT)
def _tpc_point(sw, wk, t1k, lo_m, hi_m):
    """One t1 of the TPC sweep: the least-cost Lambert branch with lo_m..hi_m revolutions from the
    servicer at t1k to the second impulse point (warm-started from wk.x_warm, wk.chi_warm).
    Writes the transfer's velocities into wk.vdep, wk.varr, the state at t1k into wk.r1, wk.v1 and
    the impulses and perigee into sw.vals. Returns (cost = fuel + penalty, penalty, violation bits,
    branch); cost inf: none."""
    prm = sw.prm
    mu = prm[P_MU]
    r1, v1, vdep, varr, v2d = wk.r1, wk.v1, wk.vdep, wk.varr, sw.v2d
    kepler_one(sw.rs, sw.vs, t1k - sw.t_s, mu, r1, v1, 1e-13, 60, wk.chi_warm)
    st, br, _ = best_one(r1, sw.r2d, sw.t2r - t1k, sw.normal, v1, v2d, mu, lo_m, hi_m, wk.w, vdep, varr,
                         wk.x_warm, prm[P_RPMIN], prm[P_DVMAX])
    if st != LAMBERT_OK:
        return math.inf, 0.0, 0, -1
    e1x, e1y, e1z = vdep[0] - v1[0], vdep[1] - v1[1], vdep[2] - v1[2]
    e2x, e2y, e2z = v2d[0] - varr[0], v2d[1] - varr[1], v2d[2] - varr[2]
    n1 = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    n2 = math.sqrt(e2x * e2x + e2y * e2y + e2z * e2z)
    vals = sw.vals
    vals[C_DV1] = n1
    vals[C_DV2] = n2
    vals[C_RP] = min(perigee_radius_one(r1, vdep, mu), sw.rp_final)
    penk, bitsk = _penalty(vals, prm)
    return _fuel(n1 + n2, prm) + penk, penk, bitsk, br


@nb.njit(**JIT)
def _keep(best, cost, t1k, pen, bits, sw, wk):
    """Keep a t1's transfer in best (the SWEEP record of model/layout.py) if it is the cheapest so far."""
    if not cost < best[K_COST]:
        return
    best[K_COST], best[K_T1], best[K_PEN], best[K_BITS] = cost, t1k, pen, bits
    for j in range(N_CON):
        best[K_CON + j] = sw.vals[j]
    for q in range(3):
        best[K_DV1 + q] = wk.vdep[q] - wk.v1[q]
        best[K_DV2 + q] = sw.v2d[q] - wk.varr[q]


@nb.njit(**JIT)
def tpc_sweep(rs, vs, t_s, t_e, rf, vnew, vt, s, normal, prm, w, best, final=math.nan, t1_fixed=math.nan):
    """TPC repair for one leg: the desired flyby state (rf, vnew) at t_e, the second impulse at
    t2 = t_e - final (default: the final arc of prm), and t1 swept over n_t1 evenly spaced times in
    [t_s + IST, min(t_s + IST + T_SS, t_e - EST - MSTI)], or t1 = t1_fixed alone; each t1 is joined
    to the flyby arc by the least-cost Lambert branch that keeps the perigee bound and the impulse
    cap (the least-cost one if none does). With P_T1REFINE = k > 0, each of the T1_BASINS best local
    minima of the sweep is then refined by k more t1 between its two neighbouring samples, on the
    revolution count of the sample (_refine: parabolic steps, bisection towards a penalised side,
    golden-section steps where neither serves). Keeps the t1 of least fuel + penalty in best (the
    SWEEP record of model/layout.py: cost, t1, penalty, violation bits, constraint values, dv1, dv2
    in km/s); cost inf: no transfer (the constraint values then hold the flyby's relative speed and
    ASL only)."""
    mu = prm[P_MU]
    ist, est, msti = prm[P_IST], prm[P_EST], prm[P_MSTI]
    win = int(prm[P_REVWIN])
    cap = int(prm[P_REVCAP])
    if math.isnan(final):
        final = prm[P_FINAL]
    t2r = t_e - final
    r2d = np.empty(3)
    v2d = np.empty(3)
    kepler_one(rf, vnew, -final, mu, r2d, v2d)
    vals = np.full(N_CON, math.nan)
    _flyby_values(rf, vnew, vt, s, prm, vals)
    best[:] = math.nan
    best[K_COST], best[K_PEN], best[K_BITS] = math.inf, 0.0, 0.0
    for j in range(N_CON):
        best[K_CON + j] = vals[j]
    sw = Sweep(rs, vs, t_s, t2r, r2d, v2d, perigee_radius_one(r2d, v2d, mu), msti, normal, prm, vals)
    k_half = 2 * cap + 1
    wk = Work(w, np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.full(2 * k_half, math.nan),
              np.full(2, math.nan))
    t_ss = _period(rs, vs, mu)
    t_fly = _period(r2d, v2d, mu)
    t1_lo = t_s + ist
    t1_hi = t_e - est - msti
    if math.isfinite(t_ss):
        t1_hi = min(t1_lo + t_ss, t1_hi)
    n_t1 = int(prm[P_NT1])
    n_ref = int(prm[P_T1REFINE])
    if not math.isnan(t1_fixed):
        if not (t1_lo <= t1_fixed <= t_e - est - msti):
            return
        t1_lo = t1_hi = t1_fixed
        n_t1 = 1
        n_ref = 0
    if t1_hi < t1_lo or t2r - t1_lo < msti:
        return
    # each branch starts from the previous t1s' roots, and so does the propagation to t1; P_WARM 0
    # gives the cold-started reference (the same results to the iterations' tolerance, slower)
    warm = prm[P_WARM] != 0.0
    costs = np.full(n_t1, math.inf)
    revs = np.full(n_t1, -1, dtype=np.int64)
    for k in range(n_t1):
        t1k = t1_lo + k * (t1_hi - t1_lo) / (n_t1 - 1) if n_t1 > 1 else t1_lo
        if t2r - t1k < msti:
            continue
        lo_m, hi_m = _rev_window_between(t2r - t1k, t_ss, t_fly, win, cap)
        if not warm:
            wk.x_warm[:] = math.nan
            wk.chi_warm[:] = math.nan
        cost, penk, bitsk, br = _tpc_point(sw, wk, t1k, lo_m, hi_m)
        costs[k] = cost
        revs[k] = (br + 1) // 2
        _keep(best, cost, t1k, penk, bitsk, sw, wk)
    if n_ref > 0 and n_t1 >= 3 and math.isfinite(best[K_COST]):
        _refine(sw, wk, t1_lo, (t1_hi - t1_lo) / (n_t1 - 1), n_ref, costs, revs, best)


@nb.njit(**JIT)
def _refine(sw, wk, t1_lo, step, n_ref, costs, revs, best):
    """The refinement of the t1 sweep (samples t1_lo + k step, costs[k] on revs[k] revolutions):
    n_ref t1 around each of its T1_BASINS best local minima (see tpc_sweep), kept as _keep does."""
    n_t1 = costs.shape[0]
    x_warm, chi_warm = wk.x_warm, wk.chi_warm
    k_half = x_warm.shape[0] // 2
    taken = np.zeros(n_t1, dtype=np.bool_)
    for _ in range(T1_BASINS):
        kb = -1
        for k in range(n_t1):
            if taken[k] or not math.isfinite(costs[k]):
                continue
            if (k > 0 and costs[k - 1] < costs[k]) or (k < n_t1 - 1 and costs[k + 1] < costs[k]):
                continue                                  # not a local minimum
            if kb < 0 or costs[k] < costs[kb]:
                kb = k
        if kb < 0:
            break
        taken[kb] = True
        rev = revs[kb]
        ka, kc = max(0, kb - 1), min(n_t1 - 1, kb + 1)
        a, fa = t1_lo + ka * step, costs[ka]
        m, fm = t1_lo + kb * step, costs[kb]
        b_, fb = t1_lo + kc * step, costs[kc]
        b_ = min(b_, sw.t2r - sw.msti)
        x_warm[:] = math.nan
        chi_warm[:] = math.nan
        jump = sw.prm[P_M0]                               # no difference of fuel alone is larger
        for _j in range(n_ref):                           # n_ref evaluations per local minimum
            u = math.nan
            jump_a, jump_b = fa - fm > jump, fb - fm > jump
            if jump_a or jump_b:                          # a penalised side: bisect towards it (a bound)
                u = 0.5 * (a + m) if jump_a and (not jump_b or m - a > b_ - m) else 0.5 * (m + b_)
            elif a < m < b_:                              # the vertex of the parabola through the three
                p = (m - a) * (fm - fb)
                q = (m - b_) * (fm - fa)
                den = p - q
                if den != 0.0:
                    u = m - 0.5 * ((m - a) * p - (m - b_) * q) / den
            if not (a < u < b_) or abs(u - m) < 1e-3 * (b_ - a):
                u = m + (1.0 - GOLDEN) * (b_ - m) if b_ - m > m - a else m - (1.0 - GOLDEN) * (m - a)
            if not (b_ - a > 1e-3):
                break
            x_warm[k_half:] = math.nan                    # start from the last root, no extrapolation
            chi_warm[1] = math.nan
            cost, penk, bitsk, _ = _tpc_point(sw, wk, u, rev, rev)
            _keep(best, cost, u, penk, bitsk, sw, wk)
            if cost <= fm:                                # u is the new middle point of the bracket
                if u > m:
                    a, fa = m, fm
                else:
                    b_, fb = m, fm
                m, fm = u, cost
            elif u > m:
                b_, fb = u, cost
            else:
                a, fa = u, cost


@nb.njit(**JIT)
def _encode(rs, vs, t_s, t_e, t1, t2, dv, normal, prm, r1, v1, x, y, o):
    """The genes (dv1 km/s, theta1 rad, tau1, tau2) of the non-repaired scheme that flies a leg
    whose first impulse dv[0:3] is at t1 and second at t2, into o[O_GENES:O_GENES + 4]."""
    mu, ist, est, msti = prm[P_MU], prm[P_IST], prm[P_EST], prm[P_MSTI]
    kepler_one(rs, vs, t1 - t_s, mu, r1, v1)
    _lvlh_xy(r1, normal, x, y)
    n1 = math.sqrt(dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2])
    th = math.atan2(dv[0] * y[0] + dv[1] * y[1] + dv[2] * y[2], dv[0] * x[0] + dv[1] * x[1] + dv[2] * x[2])
    o[O_GENES] = n1
    o[O_GENES + 1] = th % (2.0 * math.pi)
    den1 = t_e - est - msti - t_s - ist
    o[O_GENES + 2] = (t1 - t_s - ist) / den1 if den1 > 0 else 0.0
    den2 = t_e - est - t1 - msti
    o[O_GENES + 3] = min(1.0, max(0.0, (t2 - t1 - msti) / den2)) if den2 > 0 else 1.0


@nb.njit(**JIT)
def _fly_genes(rsi, vsi, t_s, t_e, rfi, vti, si, g, normal, prm, buf, o):
    """The non-repaired scheme of one individual (genes g: dv1 km/s, theta1 rad, tau1, tau2): its
    impulses, flyby velocity, constraint values, penalty and status into the output row o. Returns
    the perigee radius of its flyby orbit (the arc after the second impulse; NaN: no transfer)."""
    mu = prm[P_MU]
    ist, est, msti = prm[P_IST], prm[P_EST], prm[P_MSTI]
    w = buf[S_W:S_W + 18]
    r1, v1 = buf[S_R1:S_R1 + 3], buf[S_V1:S_V1 + 3]
    r2, v2 = buf[S_R2:S_R2 + 3], buf[S_V2:S_V2 + 3]
    vdep, varr = buf[S_VDEP:S_VDEP + 3], buf[S_VARR:S_VARR + 3]
    x, y = buf[S_X:S_X + 3], buf[S_Y:S_Y + 3]
    dv1m, th1, tau1, tau2 = g[0], g[1], g[2], g[3]
    t1 = t_s + ist + tau1 * (t_e - est - msti - t_s - ist)
    t2 = t1 + msti + tau2 * (t_e - est - t1 - msti)
    kepler_one(rsi, vsi, t1 - t_s, mu, r1, v1)
    _lvlh_xy(r1, normal, x, y)
    c1, s1 = math.cos(th1), math.sin(th1)
    d1x = dv1m * (c1 * x[0] + s1 * y[0])
    d1y = dv1m * (c1 * x[1] + s1 * y[1])
    d1z = dv1m * (c1 * x[2] + s1 * y[2])
    v1[0] += d1x
    v1[1] += d1y
    v1[2] += d1z
    rp_after1 = perigee_radius_one(r1, v1, mu)
    kepler_one(r1, v1, t2 - t1, mu, r2, v2)
    lo_m, hi_m = _rev_window(t_e - t2, _period(r2, v2, mu), int(prm[P_REVWIN]) + 2, int(prm[P_REVCAP]))
    st, br, _ = best_one(r2, rfi, t_e - t2, normal, v2, None, mu, lo_m, hi_m, w, vdep, varr)
    vals = o[O_CON:O_CON + N_CON]
    vals[:] = math.nan
    if st != LAMBERT_OK:
        o[O_STATUS] = LEG_FAILED
        o[O_PEN] = BIG
        o[O_BITS] = V_FAILED
        return math.nan
    d2x, d2y, d2z = vdep[0] - v2[0], vdep[1] - v2[1], vdep[2] - v2[2]
    rp_flyby_orbit = perigee_radius_one(r2, vdep, mu)
    vals[C_DV1] = dv1m
    vals[C_DV2] = math.sqrt(d2x * d2x + d2y * d2y + d2z * d2z)
    _flyby_values(rfi, varr, vti, si, prm, vals)
    vals[C_RP] = min(rp_after1, rp_flyby_orbit)
    pen, bits = _penalty(vals, prm)
    o[O_DV1], o[O_DV1 + 1], o[O_DV1 + 2] = d1x, d1y, d1z
    o[O_DV2], o[O_DV2 + 1], o[O_DV2 + 2] = d2x, d2y, d2z
    o[O_VFLY], o[O_VFLY + 1], o[O_VFLY + 2] = varr[0], varr[1], varr[2]
    o[O_T1] = t1
    o[O_T2] = t2
    o[O_STATUS] = LEG_OK
    o[O_PEN] = pen
    o[O_BITS] = bits
    return rp_flyby_orbit


@nb.njit(**JIT)
def _ic_velocity(failed, th1, rfi, vti, si, varr, normal, prm, x, y, vnew):
    """IC repair of one leg's flyby velocity (docs/spec/MODEL.md): from the scheme's own (varr;
    none if failed) to the nearest one in the feasible speed set, at the scheme's flight-direction
    angle if the set there is not empty (else, with P_ANGLE, the nearest angle that has one; if the
    scheme's angle is outside the feasible interval, one picked in it by theta1). Writes vnew (x, y:
    the plane's LVLH at rfi, filled here); returns False where the repair fails."""
    mu = prm[P_MU]
    _lvlh_xy(rfi, normal, x, y)
    rfn = _norm(rfi)
    glo, ghi = gamma_interval(rfn, prm[P_RPMIN], prm[P_GMIN], prm[P_GMAX], prm[P_EMAX])
    if math.isnan(glo):
        return False
    if failed:
        g0 = math.nan
        v0 = math.sqrt(mu / rfn)
    else:
        g0 = math.atan2(varr[0] * y[0] + varr[1] * y[1] + varr[2] * y[2],
                        varr[0] * x[0] + varr[1] * x[1] + varr[2] * x[2])
        v0 = _norm(varr)
    g = g0
    if not (glo <= g0 <= ghi):
        g = glo + (th1 / (2.0 * math.pi)) * (ghi - glo)
    lo = np.empty(MAX_IV)
    hi = np.empty(MAX_IV)
    if prm[P_ANGLE] != 0.0:                       # the nearest angle whose speed set is not empty
        g, n_iv = nearest_feasible_angle(g, glo, ghi, rfi, vti, si, normal, prm, lo, hi)
    else:                                         # the paper's repair: this angle only
        n_iv = speed_set(g, rfi, vti, si, normal, prm, lo, hi)
    if n_iv == 0:
        return False
    v = clamp_to_set(v0, lo, hi, n_iv)
    cg, sg = math.cos(g), math.sin(g)
    for q in range(3):
        vnew[q] = v * (cg * x[q] + sg * y[q])
    return True


@nb.njit(**JIT)
def _take_sweep(o, best, vnew, t2r):
    """The TPC sweep's kept transfer (best, the SWEEP record) into the output row o."""
    o[O_STATUS] = LEG_OK
    o[O_T1] = best[K_T1]
    o[O_T2] = t2r
    for q in range(3):
        o[O_DV1 + q] = best[K_DV1 + q]
        o[O_DV2 + q] = best[K_DV2 + q]
        o[O_VFLY + q] = vnew[q]
    for j in range(N_CON):
        o[O_CON + j] = best[K_CON + j]
    o[O_PEN] = best[K_PEN]
    o[O_BITS] = best[K_BITS]


@nb.njit(**PARALLEL)
def evaluate_leg(active, rs, vs, ts, te, rf, vt, sun, genes, normal, prm, out):
    """Evaluate leg k of every individual i (see the module docstring). genes[i] = (dv1 km/s,
    theta1 rad, tau1, tau2). out (P, N_OUT) receives row i's results in the columns of
    model/layout.py OUTPUTS; its GENES columns the repaired scheme re-encoded as genes (NaN where
    not repaired), for Lamarckian write-back."""
    for i in nb.prange(rs.shape[0]):
        o = out[i]
        o[O_REPAIRED] = 0.0
        for q in range(4):
            o[O_GENES + q] = math.nan
        if not active[i]:
            o[O_STATUS] = LEG_SKIPPED
            o[O_PEN] = BIG
            o[O_BITS] = V_FAILED
            continue
        buf = np.empty(N_SCRATCH)
        rsi, vsi, rfi, vti, si = rs[i], vs[i], rf[i], vt[i], sun[i]
        t_s, t_e = ts[i], te[i]
        o[O_RP_FIRST] = perigee_radius_one(rsi, vsi, prm[P_MU])
        rp_flyby_orbit = _fly_genes(rsi, vsi, t_s, t_e, rfi, vti, si, genes[i], normal, prm, buf, o)
        failed = o[O_STATUS] != LEG_OK
        if prm[P_REPAIR] == 0.0 or (not failed and o[O_PEN] == 0.0):
            continue
        # IC repair is entered when an inspection constraint fails, and also when the flyby orbit
        # itself (the arc after the second impulse, which TPC repair keeps) is below the perigee
        # bound: no t1 could mend that, while the IC speed set includes the perigee bound
        vals = o[O_CON:O_CON + N_CON]
        ic_bad = (failed or vals[C_REL] > prm[P_RELMAX] or vals[C_ASL] < prm[P_ASLMIN]
                  or vals[C_FD] < prm[P_FDMIN] or rp_flyby_orbit < prm[P_RPMIN])
        vnew = buf[S_VNEW:S_VNEW + 3]
        if ic_bad:
            if not _ic_velocity(failed, genes[i, 1], rfi, vti, si, buf[S_VARR:S_VARR + 3], normal, prm,
                                buf[S_X:S_X + 3], buf[S_Y:S_Y + 3], vnew):
                continue                                  # repair fails: keep the original
        else:
            vnew[:] = buf[S_VARR:S_VARR + 3]
        # TPC repair: the t1 sweep with the final arc
        best = buf[S_SWEEP:S_SWEEP + N_SWEEP]
        tpc_sweep(rsi, vsi, t_s, t_e, rfi, vnew, vti, si, normal, prm, buf[S_W:S_W + 18], best)
        if not math.isfinite(best[K_COST]):
            continue                                      # no transfer: keep the original
        t2r = t_e - prm[P_FINAL]
        _take_sweep(o, best, vnew, t2r)
        o[O_REPAIRED] = 1.0
        # the repaired scheme as genes (Lamarckian write-back)
        _encode(rsi, vsi, t_s, t_e, best[K_T1], t2r, best[K_DV1:K_DV2 + 3], normal, prm, buf[S_R1:S_R1 + 3],
                buf[S_V1:S_V1 + 3], buf[S_X:S_X + 3], buf[S_Y:S_Y + 3], o)


@nb.njit(**PARALLEL)
def leg_to_flyby(rs, vs, ts, te, rf, vt, sun, gamma, speed, final, t1, normal, prm, out):
    """The least-cost leg of each row i to a chosen flyby state: from the servicer state (rs, vs)
    at ts to the flyby point rf at te with velocity of flight-direction angle gamma[i] (rad, in the
    plane's LVLH at rf) and magnitude speed[i] (km/s), by the TPC sweep (t2 = te - final[i], NaN:
    the final arc of prm; t1 = t1[i], NaN: swept). out (P, N_OUT) as evaluate_leg's, with the genes
    that fly it (GENES) and STATUS LEG_FAILED where no transfer exists. Used by the decomposition
    search and the polish."""
    for i in nb.prange(rs.shape[0]):
        o = out[i]
        buf = np.empty(N_SCRATCH)
        x = buf[S_X:S_X + 3]
        y = buf[S_Y:S_Y + 3]
        vnew = buf[S_VNEW:S_VNEW + 3]
        best = buf[S_SWEEP:S_SWEEP + N_SWEEP]
        rsi, vsi, rfi, vti, si = rs[i], vs[i], rf[i], vt[i], sun[i]
        o[O_RP_FIRST] = perigee_radius_one(rsi, vsi, prm[P_MU])
        _lvlh_xy(rfi, normal, x, y)
        cg, sg = math.cos(gamma[i]), math.sin(gamma[i])
        for q in range(3):
            vnew[q] = speed[i] * (cg * x[q] + sg * y[q])
        tpc_sweep(rsi, vsi, ts[i], te[i], rfi, vnew, vti, si, normal, prm, buf[S_W:S_W + 18], best, final[i], t1[i])
        o[O_REPAIRED] = 0.0
        if not math.isfinite(best[K_COST]):
            for j in range(N_CON):
                o[O_CON + j] = best[K_CON + j]
            o[O_STATUS] = LEG_FAILED
            o[O_PEN] = BIG
            o[O_BITS] = V_FAILED
            for q in range(4):
                o[O_GENES + q] = math.nan
            continue
        t2r = te[i] - (prm[P_FINAL] if math.isnan(final[i]) else final[i])
        _take_sweep(o, best, vnew, t2r)
        _encode(rsi, vsi, ts[i], te[i], best[K_T1], t2r, best[K_DV1:K_DV2 + 3], normal, prm, buf[S_R1:S_R1 + 3],
                buf[S_V1:S_V1 + 3], x, y, o)
