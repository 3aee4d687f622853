"""One leg flown under two-body + J2 and its Newton solve: the pieces the J2 correction
(plans/correct.py) and the constrained correction (plans/constrained.py) share.

A leg is four times (start, first impulse, second impulse, end) and its two impulses; it flies in
astro/j2.py's compiled RK4 (``fly_legs``), in the blend of the search's model and two-body + J2
(lambda 0: two-body in the frame turning at w; 1: two-body + J2). ``newton`` solves one leg's
impulses for its end state (or position) at one lambda on forward-difference Jacobians
(``fd_states``), its steps held within ``TRUST_KM_S`` and backtracked until the residual falls.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from msfi_core.astro import j2
from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.model.constraints import BOUNDED

POS_TOL_KM = 1e-5          #: a corrected flyby is within 1 cm of its target (in the compiled propagation)
VEL_TOL_KM_S = 1e-8        #: state mode: and within 0.01 mm/s of the planned flyby velocity
EPS_KM_S = 1e-7            #: finite-difference step of the impulses
TRUST_KM_S = 0.05          #: longest Newton step (50 m/s of impulse change)
V_WEIGHT_S = 1000.0        #: a velocity residual of 1 mm/s weighs as much as a position residual of 1 m
MAX_ITER = 12              #: Newton iterations per continuation step

#: each bounded constraint's (margin, weight) when the correction holds it at its bound
ACTIVE = {c.name: c.active for c in BOUNDED if c.active is not None}


def fly_rows(y0s, times, xs, pole, lam, w):
    """astro/j2.py's fly_legs on rows (y0s (K, 6), times (K, 4), impulses xs (K, 6)) in the blend of
    the search's model (lam 0: two-body in the frame turning at w) and two-body + J2 (lam 1):
    (states at the rows' ends (K, 6), just before (K, 2, 6) and just after (K, 2, 6) each impulse)."""
    k = xs.shape[0]
    out, before, after = np.empty((k, 6)), np.empty((k, 2, 6)), np.empty((k, 2, 6))
    with nb.parallel_chunksize(1):          # rows of unequal lengths: handed to the threads one by one
        j2.fly_legs(np.ascontiguousarray(y0s, dtype=float), np.ascontiguousarray(times, dtype=float),
                    np.ascontiguousarray(xs, dtype=float), pole, MU_EARTH, j2.J2 * lam, R_EARTH, j2.H_MAX,
                    np.ascontiguousarray(w * (1.0 - lam)), out, before, after)
    return out, before, after


def fly(y0, t0, t1, t2, te, xs, pole, lam, w=np.zeros(3), after=False):
    """States at te of the legs with impulses xs (K, 6), all from y0 at t0 (_rows); with after, also
    the states just after each impulse (K, 2, 6)."""
    k = xs.shape[0]
    out, _, mid = fly_rows(np.broadcast_to(y0, (k, 6)), np.broadcast_to(np.array([t0, t1, t2, te], float), (k, 4)),
                        xs, pole, lam, w)
    return (out, mid) if after else out


@dataclass
class Stepped:
    """Legs and their forward-difference flights (_fd_states): states at the end (6) and just after
    each impulse (2, 6), of the legs (n, ...), with impulse component q stepped (n, 6, ..., row q)
    and with start velocity component q stepped (n, 3, ..., row q; zeros for legs without)."""
    end: np.ndarray
    after: np.ndarray
    imp: np.ndarray
    imp_after: np.ndarray
    vel: np.ndarray
    vel_after: np.ndarray


def fd_states(starts, times, xs, pole, lam, w, start_cols) -> Stepped:
    """Legs flown with their forward-difference steps (EPS_KM_S) in two parallel calls: starts (n, 6),
    times (n, 4), impulses xs (n, 6); start_cols (n,) bool: the legs whose start velocity is an
    unknown too.

    The legs and their stepped start velocities fly first; a stepped impulse then flies only from
    its own impulse on, from the leg's state just before it (the second impulse's rows with a zero
    first impulse, their state after the first impulse the leg's own): the same steps and arithmetic
    as flying the whole stepped leg, so the same numbers, without the long coast before the second
    impulse. Measured on a 3-target plan: the chain's Jacobians were 82 % of its correction, each
    leg's columns a call of its own."""
    n = xs.shape[0]
    step = np.eye(6) * EPS_KM_S
    moved = [k for k in range(n) if start_cols[k]]
    y0s = np.concatenate([starts] + [starts[k] + step[3:] for k in moved])
    first, before, after = fly_rows(y0s, np.concatenate([times] + [np.repeat(times[k][None], 3, 0) for k in moved]),
                                 np.concatenate([xs] + [np.repeat(xs[k][None], 3, 0) for k in moved]), pole, lam, w)
    vel, vel_after = np.zeros((n, 3, 6)), np.zeros((n, 3, 2, 6))
    for m, k in enumerate(moved):
        vel[k], vel_after[k] = first[n + 3 * m:n + 3 * m + 3], after[n + 3 * m:n + 3 * m + 3]
    y0s, ts, dvs = [], [], []
    for k in range(n):
        t0, t1, t2, te = times[k]
        y0s += [before[k, 0]] * 3 + [before[k, 1]] * 3
        ts += [(t1, t1, t2, te)] * 3 + [(t2, t2, t2, te)] * 3
        second = np.zeros((3, 6))
        second[:, 3:] = xs[k, 3:]
        dvs += list(xs[k] + step[:3]) + list(second + step[3:])
    out, _, out_after = fly_rows(np.array(y0s), np.array(ts), np.array(dvs), pole, lam, w)
    imp_after = out_after.reshape(n, 6, 2, 6)
    imp_after[:, 3:, 0] = after[:n, None, 0]            # the second impulse's rows: the leg's first impulse
    return Stepped(first[:n], after[:n], out.reshape(n, 6, 6), imp_after, vel, vel_after)


def newton(y0, times, x, goal, pole, lam, n_eq, w, jac_out=None, max_iter=MAX_ITER):
    """Newton's method at one lambda. Returns (x, converged, iterations). jac_out (a list): set to
    [the Jacobian of the weighted residual (n_eq, 6)] of the last iteration that computed one."""
    weight = np.array([1.0, 1.0, 1.0, V_WEIGHT_S, V_WEIGHT_S, V_WEIGHT_S])[:n_eq]

    def residual(states):
        return (states[:, :n_eq] - goal[:n_eq]) * weight

    def converged(f):
        return np.linalg.norm(f[:3]) < POS_TOL_KM and (n_eq == 3 or np.linalg.norm(f[3:]) / V_WEIGHT_S < VEL_TOL_KM_S)

    f = residual(fly(y0, *times, x[None], pole, lam, w))[0]
    for it in range(max_iter + 1):
        if not np.all(np.isfinite(f)):
            return x, False, it
        if converged(f):
            return x, True, it
        if it == max_iter:
            break
        st = fd_states(y0[None], np.array([times], float), x[None], pole, lam, w, (False,))
        fs = residual(np.vstack([st.end, st.imp[0]]))
        jac = ((fs[1:] - fs[0]) / EPS_KM_S).T                 # (n_eq, 6)
        if not np.all(np.isfinite(jac)):
            return x, False, it
        if jac_out is not None:
            jac_out[:] = [jac]
        try:
            step = np.linalg.solve(jac, -f) if n_eq == 6 else np.linalg.lstsq(jac, -f, rcond=None)[0]
        except np.linalg.LinAlgError:
            return x, False, it
        size = float(np.linalg.norm(step))
        if not math.isfinite(size):
            return x, False, it
        if size > TRUST_KM_S:
            step *= TRUST_KM_S / size
        a, fn = 1.0, None
        f_norm = float(np.linalg.norm(f))
        while a >= 1.0 / 64.0:
            fn = residual(fly(y0, *times, (x + a * step)[None], pole, lam, w))[0]
            if np.linalg.norm(fn) < f_norm:
                break
            a /= 2.0
        else:
            return x, False, it
        x = x + a * step
        f = fn
    return x, False, max_iter
