"""Leg correction: a plan found with two-body legs, made to fly under two-body + J2 (the j2 model).

Impulse times and flyby times stay as planned; the impulses become full 3-D vectors solved by
differential correction in the compiled J2 propagation of astro/j2.py (Newton's method on
finite-difference Jacobians, every column one propagation, steps held within a trust radius and
backtracked until the residual falls). A Jacobian's flights go to astro/j2.py's fly_legs in two
parallel calls, every leg's at once, each stepped impulse flown only from that impulse on
(``_fd_states``: the same numbers as whole stepped legs, about half the time, bench/correction.py).

1. **The chain** (first): every leg at once, by multiple shooting. Unknowns: the impulses of every
   leg and the servicer's velocity at the start of every leg after the first; equations: every
   flyby position (the target's: SGP4, or J2 elements) and the continuity of the velocity from each
   flyby into the next leg. Minimum-norm steps (fewer equations than unknowns): the smallest change
   of impulses and flyby velocities that hits every target, so a leg may hand a slightly different
   velocity to the next one when that is cheaper than restoring the planned one. A constraint the
   solution breaks (perigee, relative speed, sun angle, impulse cap) is then held at its bound,
   moved inside (``ACTIVE``), by one more equation, and the chain solved again (``ACTIVE_ROUNDS``).
   Each leg is finally closed from where the verifier starts it (the previous target's position,
   the servicer's corrected velocity) by a position-only Newton step.
2. **Leg by leg** (when the chain fails or still breaks a constraint, the better of the two plans
   being kept; alone, without the chain and step 3, for a plan whose search already broke a bound
   itself, not only its j2 margin, or found no transfer): per leg, state mode (position and planned flyby velocity: six equations, so the next
   leg starts from the state the plan assumed), else position mode (the position alone,
   minimum-norm), the one that holds the leg's constraints preferred.
3. **Constrained** (when every way above still breaks a bound): the legs flown again in
   order; a leg that breaks a bound once closed is re-solved by plans/constrained.py (SLSQP over its
   flyby velocity, every bound held with the margins of ACTIVE, else the broken flyby bounds held as
   equations of a minimum-norm position solve). Kept when it breaks fewer bounds; the plan's
   ``dynamics.constrained`` says per leg what was done or why it could not be.

Every solve walks from the search's model to J2 (continuation: the dynamics are the blend of
lambda x (two-body + J2) and (1 - lambda) x (two-body in the search's turning frame,
model/problem.py), where lambda = 0 is the plan's own model and its legs are solutions already;
lambda grows to 1, its step halved when a solve fails), since a multi-revolution leg missing by a
thousand kilometres has other, far costlier solutions that a plain Newton iteration may jump to.
(The per-leg modes first try Newton under J2 at once, kept when within 20 m/s of the plan.)

Afterwards every constraint is re-checked on the corrected trajectory (impulse cap, perigee of the
arcs after each impulse, relative speed and sun angle at the flyby; times and lighting do not
move); a constraint the correction breaks is listed in the plan's violations and the plan is not
feasible: nothing is hidden. The plan records both figures: the two-body impulses and dv beside
the corrected ones, and the miss of the uncorrected legs under J2.
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import numpy as np

from msfi_core.astro import dynamics, j2
from msfi_core.astro.sun import sun_direction
from msfi_core.model.constraints import BY_NAME, FlownLeg, holds, limit, measured
from msfi_core.model.rocket import exhaust_m_s, propellant_kg
from msfi_core.model.scenario import Scenario
from msfi_core.model.standoff import across_offset
from msfi_core.plans.constrained import constrained_leg, held_leg
from msfi_core.plans.plan import add_approaches
from msfi_core.plans.shooting import (ACTIVE, EPS_KM_S, MAX_ITER, POS_TOL_KM, V_WEIGHT_S, fd_states, fly, fly_rows,
                                      newton)

MIN_DLAM = 1.0 / 256.0     #: the smallest continuation step before a mode gives up
ACTIVE_ROUNDS = 3          #: times the chain adds the constraints it broke and is solved again
NEAR_KM_S = 0.02           #: a direct solve (J2 at once) is kept if it moves the impulses by at most 20 m/s
CHAIN_SCALE = 3.0          #: the chain's minimum-norm step counts a start velocity 1/3 as much as an impulse
CHAIN_TOL = 1e-5           #: the chain's residual: 1 cm per flyby, 0.01 mm/s per velocity joint
CHAIN_TRUST = 0.1          #: longest step of the chain's unknowns together
MAX_TOTAL = 200            #: Newton iterations of one mode on one leg before it gives up
CONSTRAINED_MAX_S = 60.0   #: the constrained step's longest run on one plan when no deadline is given
METHOD = (f"differential correction of the impulses under two-body + J2 (RK4, <= {j2.H_MAX:g} s steps; "
          f"J2 = {j2.J2}): all legs at once (multiple shooting, minimum norm), else leg by leg")


@dataclass
class LegCorrection:
    dv: np.ndarray              # (6,) km/s: corrected impulses
    flyby_state: np.ndarray     # (6,) the servicer at the flyby, corrected
    mode: str                   # "state", "position" or "failed"
    iterations: int
    miss_km: float              # |servicer - target| at the flyby after correction
    uncorrected_miss_km: float  # the plan's impulses flown under J2 from the same start


def _continuation(y0, times, x0, goal, pole, n_eq, w):
    """Newton at lambda 1 when it converges near x0 (within NEAR_KM_S); else solve at lambda 0 and
    walk lambda to 1. Returns (x, converged, iterations)."""
    x, ok, total = newton(y0, times, x0, goal, pole, 1.0, n_eq, w)
    if ok and np.linalg.norm(x - x0) <= NEAR_KM_S:
        return x, True, total
    x, ok, more = newton(y0, times, x0, goal, pole, 0.0, n_eq, w)
    total += more
    if not ok:
        return x, False, total
    lam, dlam = 0.0, 0.25
    while lam < 1.0:
        nxt = min(1.0, lam + dlam)
        xn, ok, it = newton(y0, times, x, goal, pole, nxt, n_eq, w)
        total += it
        if total > MAX_TOTAL:
            return x, False, total
        if ok:
            x, lam = xn, nxt
            dlam = min(0.5, dlam * 2.0)
        else:
            dlam /= 2.0
            if dlam < MIN_DLAM:
                return x, False, total
    return x, True, total


def correct_leg(y0, t0: float, t1: float, t2: float, te: float, dv, goal, pole, w=None,
                holds_all=None) -> LegCorrection:
    """Correct one leg: start state y0 (6) at t0, impulses dv (6, km/s) at t1 and t2, the planned
    flyby state goal (6) at te (module docstring); w: the angular velocity of the frame the search
    used (PrecessingFrame.w; None: an inertial two-body search). holds_all(x) -> bool:
    whether a solution holds the leg's constraints (None: any does). A state-mode solution that
    holds them is taken; otherwise position mode is solved too, and of the two the one that holds
    them (the cheaper if both do, or neither) is taken."""
    w = np.zeros(3) if w is None else np.asarray(w, dtype=float)
    y0 = np.ascontiguousarray(y0, dtype=float)
    goal = np.asarray(goal, dtype=float)
    pole = np.ascontiguousarray(pole, dtype=float)
    times = (float(t0), float(t1), float(t2), float(te))
    dv = np.asarray(dv, dtype=float)
    before = fly(y0, *times, dv[None], pole, 1.0)[0]
    uncorrected = float(np.linalg.norm(before[:3] - goal[:3]))

    def cost(x):
        return float(np.linalg.norm(x[:3]) + np.linalg.norm(x[3:]))

    def end(x):
        return fly(y0, *times, x[None], pole, 1.0)[0]

    def good(x):
        return holds_all is None or bool(holds_all(x))

    found = []                                           # (holds, cost, mode, x)
    xs, ok, iters = _continuation(y0, times, dv, goal, pole, 6, w)
    if ok:
        found.append((good(xs), cost(xs), "state", xs))
    if not (found and found[0][0]):
        xp, ok, more = _continuation(y0, times, dv, goal, pole, 3, w)
        iters += more
        if ok:
            found.append((good(xp), cost(xp), "position", xp))
    if found:
        _, _, mode, x = min(found, key=lambda f: (not f[0], f[1]))
    else:
        x, mode = dv, "failed"
    state = end(x)
    return LegCorrection(x, state, mode, iters, float(np.linalg.norm(state[:3] - goal[:3])), uncorrected)


@dataclass
class _Leg:
    times: tuple                # t0, t1, t2, te
    dv: np.ndarray              # (6,) the search's impulses, km/s
    r_t: np.ndarray             # the flyby's aim point (the target itself without a standoff)
    v_t: np.ndarray             # the target's velocity at the flyby
    v_plan: np.ndarray          # the search's flyby velocity
    sun: np.ndarray
    r_target: np.ndarray        # the target's position at the flyby


#: an active constraint of the chain is held at its bound moved inside by this much (plan units),
#: and weighted so that one unit of it counts as much as this many km of miss (model/constraints.py
#: ``active``)


class _Chain:
    """The multiple-shooting problem of correct_chain: unknowns z = (every leg's impulses, 6 each;
    the servicer's velocity at the start of every leg after the first, 3 each, scaled by scale),
    residual the flyby positions, the velocity continuity and the active constraints' equations."""

    def __init__(self, y_init, legs, pole, w, scale, active, constraints):
        self.y_init, self.legs, self.pole, self.w, self.scale = y_init, legs, pole, w, scale
        self.active, self.constraints = active, constraints
        self.n = n = len(legs)
        self.nx, self.nu = 6 * n, 3 * (n - 1)
        self.u0 = np.array([lg.v_plan for lg in legs[:-1]]).reshape(-1, 3)
        self.wts = np.concatenate([np.ones(3 * n), V_WEIGHT_S * np.ones(self.nu), np.ones(len(active))])

    def unpack(self, z):
        return z[:self.nx].reshape(self.n, 6), self.u0 + self.scale * z[self.nx:].reshape(-1, 3)

    def start(self, k, u):
        return self.y_init if k == 0 else np.concatenate([self.legs[k - 1].r_t, u[k - 1]])

    def g_active(self, k, xk, end, after):
        """The active constraints of leg k flown with impulses xk to end (6), after (2, 6): value -
        held value, weighted."""
        values = _measure(self.legs[k], xk, end, after)
        out = []
        for kk, name in self.active:
            if kk != k:
                continue
            margin, weight = ACTIVE[name]
            sense = 1.0 if BY_NAME[name].sense == "min" else -1.0
            out.append((values[name] - (limit(name, self.constraints) + sense * margin)) * weight)
        return np.array(out)

    def _active_rows(self, x, end, after, f, st=None, jm=None):
        """The active constraints' rows of the residual f from the legs' flights (end, after), and of
        its Jacobian jm from their stepped flights st (Stepped), if given."""
        row = 3 * self.n + self.nu
        for k in sorted({kk for kk, _ in self.active}):
            g = self.g_active(k, x[k], end[k], after[k])
            f[row:row + g.size] = g
            if jm is not None:
                for q in range(6):
                    xp = x[k].copy()
                    xp[q] += EPS_KM_S
                    jm[row:row + g.size, 6 * k + q] = \
                        (self.g_active(k, xp, st.imp[k, q], st.imp_after[k, q]) - g) / EPS_KM_S
                if k > 0:
                    for q in range(3):
                        jm[row:row + g.size, self.nx + 3 * (k - 1) + q] = \
                            (self.g_active(k, x[k], st.vel[k, q], st.vel_after[k, q]) - g) / EPS_KM_S * self.scale
            row += g.size

    def _jacobian_columns(self, k, end, imp, vel, jm):
        """Leg k's forward-difference columns in jm, from its end state and its stepped flights
        (_fd_states)."""
        n, nx, scale = self.n, self.nx, self.scale
        a = ((imp - end) / EPS_KM_S).T
        jm[3 * k:3 * k + 3, 6 * k:6 * k + 6] = a[:3]
        if k < n - 1:
            jm[3 * n + 3 * k:3 * n + 3 * k + 3, 6 * k:6 * k + 6] = a[3:]
        if k > 0:
            cols = slice(nx + 3 * (k - 1), nx + 3 * k)
            b = ((vel - end) / EPS_KM_S * scale).T
            jm[3 * k:3 * k + 3, cols] = b[:3]
            if k < n - 1:
                jm[3 * n + 3 * k:3 * n + 3 * k + 3, cols] = b[3:]
            jm[3 * n + 3 * (k - 1):3 * n + 3 * k, cols] -= np.eye(3) * scale

    def residual(self, z, lam, jac=False):
        n, nu = self.n, self.nu
        x, u = self.unpack(z)
        f = np.zeros(3 * n + nu + len(self.active))
        jm = np.zeros((f.size, self.nx + nu)) if jac else None
        starts = np.array([self.start(k, u) for k in range(n)])
        times = np.array([lg.times for lg in self.legs], dtype=float)
        if jac:                                  # every leg's columns in two parallel calls
            st = fd_states(starts, times, x, self.pole, lam, self.w, [k > 0 for k in range(n)])
            ends = st.end
            for k in range(n):
                self._jacobian_columns(k, st.end[k], st.imp[k], st.vel[k], jm)
            self._active_rows(x, st.end, st.after, f, st, jm)
        else:
            ends, _, after = fly_rows(starts, times, x, self.pole, lam, self.w)
            self._active_rows(x, ends, after, f)
        for k, lg in enumerate(self.legs):
            f[3 * k:3 * k + 3] = ends[k, :3] - lg.r_t
            if k < n - 1:
                f[3 * n + 3 * k:3 * n + 3 * k + 3] = ends[k, 3:] - u[k]
        return (f * self.wts, jm * self.wts[:, None]) if jac else f * self.wts

    def solve(self, z, lam):
        """Minimum-norm Newton steps in a trust region with a halving line search; (z, ok, iterations)."""
        f = self.residual(z, lam)
        for it in range(MAX_ITER + 1):
            if not np.all(np.isfinite(f)):
                return z, False, it
            if np.linalg.norm(f, np.inf) < CHAIN_TOL:
                return z, True, it
            if it == MAX_ITER:
                break
            # the Jacobian only where a step follows (a solve's last iterate needs none: measured,
            # one Jacobian in five); its residual is f, flown again with the same arithmetic
            f, jm = self.residual(z, lam, jac=True)
            if not np.all(np.isfinite(jm)):
                return z, False, it
            try:
                step = np.linalg.lstsq(jm, -f, rcond=None)[0]
            except np.linalg.LinAlgError:
                return z, False, it
            size = float(np.linalg.norm(step))
            if size > CHAIN_TRUST:
                step *= CHAIN_TRUST / size
            a, f_norm = 1.0, float(np.linalg.norm(f))
            while a >= 1.0 / 64.0:
                fn = self.residual(z + a * step, lam)
                if np.linalg.norm(fn) < f_norm:
                    break
                a /= 2.0
            else:
                return z, False, it
            z, f = z + a * step, fn
        return z, False, MAX_ITER


def correct_chain(y_init, legs: list, pole, w, scale: float = CHAIN_SCALE, active=(), constraints=None,
                  z0=None, continuation: bool = True):
    """Every leg at once (multiple shooting): unknowns the impulses of every leg (6 each) and the
    servicer's velocity at the start of every leg after the first (3 each); equations every flyby
    position (3 each) and the continuity of the velocity from each flyby to the next leg (3 each).
    Minimum-norm Newton steps (a start velocity counts 1/scale as much as an impulse), with the
    same continuation from the search's model to J2 as the per-leg modes. active: (leg index,
    constraint name) pairs held at their bound of constraints (moved inside, ACTIVE) by one
    equation each. Returns (impulses (N, 6), converged, iterations, z: the unknowns, to start from)."""
    chain = _Chain(y_init, legs, pole, w, scale, active, constraints)
    if z0 is not None and not continuation:
        z, ok, total = chain.solve(np.array(z0, dtype=float), 1.0)
        return chain.unpack(z)[0], ok, total, z
    z = np.concatenate([np.array([lg.dv for lg in legs]).reshape(-1), np.zeros(chain.nu)])
    z, ok, total = chain.solve(z, 0.0)
    lam, dlam = 0.0, 0.25
    while ok and lam < 1.0:
        nxt = min(1.0, lam + dlam)
        zn, ok_n, it = chain.solve(z, nxt)
        total += it
        if ok_n:
            z, lam = zn, nxt
            dlam = min(0.5, dlam * 2.0)
        else:
            dlam /= 2.0
            ok = dlam >= MIN_DLAM and total <= MAX_TOTAL * 2
    return chain.unpack(z)[0], ok and lam == 1.0, total, z


def _measure(lg: _Leg, x, end, after) -> dict:
    """The constraint values (model/constraints.py names, plan units) of a corrected leg: end its
    state at the flyby, after (2, 6) its states just after each impulse (osculating perigees)."""
    return measured(FlownLeg(x[:3] * 1000.0, x[3:] * 1000.0, end[3:] - lg.v_t, end[:3] - lg.r_target, lg.sun,
                             tuple(after)))


def _fly_plan(y_init, legs, pole, w, c, solver):
    """Fly the legs in turn, each from where the verifier starts it (the previous target's
    position, the servicer's corrected velocity), its impulses from solver(k, y0, leg, holds_all)
    -> (x, mode, iterations). Returns per leg (x, end state, mode, iterations, values)."""
    y = np.asarray(y_init, dtype=float)
    rows = []
    for k, lg in enumerate(legs):
        def holds_all(x, y=y, lg=lg):
            end, mid = fly(np.ascontiguousarray(y), *lg.times, x[None], pole, 1.0, after=True)
            return all(holds(name, v, c) for name, v in _measure(lg, x, end[0], mid[0]).items())

        x, mode, iters = solver(k, y, lg, holds_all)
        end, mid = fly(np.ascontiguousarray(y), *lg.times, x[None], pole, 1.0, after=True)
        rows.append((x, end[0], mode, iters, _measure(lg, x, end[0], mid[0])))
        y = np.concatenate([lg.r_t, end[0, 3:]])
    return rows


def _dv(rows) -> float:
    return float(sum(np.linalg.norm(x[:3]) + np.linalg.norm(x[3:]) for x, *_ in rows))


def _constrained(y_init, legs, pole, w, c, rows, deadline):
    """SLSQP from the best corrected rows (plans/constrained.py), each leg then closed from where the
    verifier starts it; returns (the better rows, what was done)."""
    t0 = time.perf_counter()
    if deadline is None:                    # no time limit: still a bounded step
        deadline = t0 + CONSTRAINED_MAX_S
    x0 = [r[0] for r in rows]
    statuses = []

    def close(k, y, lg, holds_all):
        goal = np.concatenate([lg.r_t, lg.v_plan])
        guess = x0[k].copy()
        if k > 0:       # a fix upstream changed this leg's start velocity: the first impulse takes it back
            guess[:3] -= y[3:] - rows[k - 1][1][3:]
        xk, done, it = newton(np.ascontiguousarray(y), lg.times, guess, goal, pole, 1.0, 3, w)
        if done and holds_all(xk):
            return xk, "chain", it
        # the planned flyby state (a fix upstream moved this leg's start: its first impulse absorbs it)
        xs, done_s, more = newton(np.ascontiguousarray(y), lg.times, guess, goal, pole, 1.0, 6, w)
        it += more
        if done_s and holds_all(xs):
            return xs, "state", it
        start = xs if done_s else (xk if done else guess)
        xc, status = constrained_leg(y, lg, pole, w, c, start, deadline=deadline, downstream=k < len(legs) - 1)
        if status != "ok":
            # the broken flyby bounds held as equations of a minimum-norm position solve
            end, mid = fly(np.ascontiguousarray(y), *lg.times, start[None], pole, 1.0, w, after=True)
            values = _measure(lg, start, end[0], mid[0])
            names = [n for n in ("asl", "relative_velocity") if not holds(n, values[n], c)]
            xh, ok_h = held_leg(y, lg, pole, w, c, start, names) if names else (start, False)
            if ok_h and holds_all(xh):
                xc, status = xh, f"held {', '.join(names)} at the bound (after SLSQP: {status})"
        statuses.append(f"leg {k + 1}: {status}")
        xn, done, more = newton(np.ascontiguousarray(y), lg.times, xc, goal, pole, 1.0, 3, w)
        return (xn, "constrained", it + more) if done else (xn, "failed", it + more)

    new = _fly_plan(y_init, legs, pole, w, c, close)
    status = "; ".join(statuses) or "every leg held its bounds once closed"
    better = (_broken(new, c), _dv(new)) < (_broken(rows, c), _dv(rows))
    info = {"solver": "scipy.optimize SLSQP", "status": status, "seconds": time.perf_counter() - t0,
            "kept": bool(better), "broken_before": _broken(rows, c), "broken_after": _broken(new, c)}
    return (new if better else rows), info


def _broken(rows, c) -> int:
    return sum(not holds(name, v, c) for row in rows for name, v in row[4].items()) + \
        sum(row[2] == "failed" for row in rows)


def _legs_of(scenario: Scenario, plan: dict, sun_at):
    """The plan's legs as _Leg records (times, the search's impulses, the aim point, the target and
    the sun at the flyby), and the targets by id."""
    targets = {t.id: t for t in scenario.build_targets([leg["target"] for leg in plan["legs"]])}
    legs = []
    for leg in plan["legs"]:
        i1, i2 = leg["impulses"]
        te = float(leg["flyby_s"])
        r_t, v_t = targets[leg["target"]].states(np.array([te]))
        sun = sun_at(np.array([te]))[0] if sun_at is not None else sun_direction(*scenario.clock.tt(te))
        sun = np.asarray(sun, dtype=float)
        v_plan = np.asarray(leg["flyby"]["v_servicer_km_s"], dtype=float)
        # the aim turned across the search's relative velocity: the pass at the standoff (model/standoff.py)
        aim = r_t[0] + across_offset(r_t[0], sun, scenario.flyby.standoff_km, v_plan - v_t[0])
        legs.append(_Leg((float(leg["t_start_s"]), float(i1["t_s"]), float(i2["t_s"]), te),
                         np.concatenate([i1["dv_m_s"], i2["dv_m_s"]]) / 1000.0, aim, v_t[0], v_plan, sun, r_t[0]))
    return legs, targets


def _by_chain(y_init, legs, pole, w, c) -> list:
    """Step 1 of correct_plan: every leg at once; then each leg's position closed from where the
    verifier starts it; a constraint it breaks is held at its bound (one more equation) and the
    chain solved again. Returns the rows of every round flown."""
    tried = []
    x_chain, ok, iters, z = correct_chain(y_init, legs, pole, w)
    active: list = []
    for _ in range(ACTIVE_ROUNDS + 1):
        if not ok:
            break

        def from_chain(k, y, lg, holds_all, x_chain=x_chain, iters=iters):
            goal = np.concatenate([lg.r_t, lg.v_plan])
            x, done, it = newton(np.ascontiguousarray(y), lg.times, x_chain[k], goal, pole, 1.0, 3, w)
            return (x, "chain", iters + it) if done else (x, "failed", iters + it)

        rows = _fly_plan(y_init, legs, pole, w, c, from_chain)
        tried.append(rows)
        new = [(k, name) for k, row in enumerate(rows) for name, v in row[4].items()
               if name in ACTIVE and not holds(name, v, c) and (k, name) not in active]
        if not new:
            break
        active += new
        x_chain, ok, more, z = correct_chain(y_init, legs, pole, w, active=tuple(active), constraints=c,
                                             z0=z, continuation=False)
        iters += more
    return tried


def _write_leg(k, leg, lg, row, y_plan, pole, c, violations) -> float:
    """A corrected row into the plan's leg k (the search's values kept under "two_body"), its
    broken bounds into violations; returns the leg's miss of its target (km)."""
    x, end, mode, iters, values = row
    i1, i2 = leg["impulses"]
    # the search's impulses flown under J2 from the planned start (the plan's previous flyby)
    uncorrected = fly(np.ascontiguousarray(y_plan), *lg.times, lg.dv[None], pole, 1.0)[0]
    miss = float(np.linalg.norm(end[:3] - lg.r_t))
    leg["two_body"] = {"dv_m_s": [[float(q) for q in i1["dv_m_s"]], [float(q) for q in i2["dv_m_s"]]],
                       "v_servicer_km_s": [float(q) for q in lg.v_plan],
                       "miss_under_j2_km": float(np.linalg.norm(uncorrected[:3] - lg.r_t)),
                       "asl_deg": leg["flyby"]["asl_deg"], "rel_vel_km_s": leg["flyby"]["rel_vel_km_s"],
                       "perigee_alt_min_km": leg.get("perigee_alt_min_km")}
    i1["dv_m_s"] = [float(q) * 1000.0 for q in x[:3]]
    i2["dv_m_s"] = [float(q) * 1000.0 for q in x[3:]]
    leg["flyby"].update(asl_deg=values["asl"], rel_vel_km_s=values["relative_velocity"],
                        r_km=[float(q) for q in end[:3]], v_servicer_km_s=[float(q) for q in end[3:]],
                        v_target_km_s=[float(q) for q in lg.v_t], r_target_km=[float(q) for q in lg.r_target],
                        aim_km=[float(q) for q in lg.r_t], distance_km=values["flyby_distance"])
    leg["perigee_alt_min_km"] = values["perigee"]
    leg["correction"] = {"mode": mode, "iterations": iters, "miss_km": miss}
    for name, value in values.items():
        if not holds(name, value, c):
            violations.append({"leg": k, "constraint": name, "value": value, "limit": limit(name, c),
                               "target": leg["target"], "after": "j2 correction"})
    if mode == "failed":
        violations.append({"leg": k, "constraint": "correction", "value": miss, "limit": POS_TOL_KM,
                           "target": leg["target"], "after": "j2 correction"})
    return miss


def _hopeless(plan: dict, c) -> bool:
    """Whether the search's plan breaks a bound of the scenario itself (its value past the bound,
    not only past the search's margin) or lacks a leg (a transfer the search did not find)."""
    if len(plan.get("legs", [])) < len(plan.get("sequence", [])):
        return True
    for v in plan.get("violations", []):
        name = v.get("constraint")
        if name not in BY_NAME or limit(name, c) is None:
            return True                       # e.g. "transfer": no leg to correct
        if v.get("value") is not None and not holds(name, float(v["value"]), c):
            return True
    return False


def correct_plan(scenario: Scenario, plan: dict, sun_at=None, deadline: float | None = None) -> dict:
    """A copy of plan (GCRF, its legs made with two-body transfers) with every leg corrected under
    J2 (module docstring); constraints re-checked; plan["dynamics"] says what was done. deadline
    (time.perf_counter()): the constrained step stops there."""
    t_start = time.perf_counter()
    out = copy.deepcopy(plan)
    c = scenario.constraints
    pole = np.ascontiguousarray(scenario.pole())
    w = j2.PrecessingFrame.of_orbit(scenario.servicer.r0, scenario.servicer.v0, pole).w     # the search's frame
    y_init = np.concatenate([scenario.servicer.r0, scenario.servicer.v0]).astype(float)
    legs, targets = _legs_of(scenario, out, sun_at)
    # a plan whose search already broke a bound itself (not only the search's j2 margin above it) or
    # found no transfer is answered "no feasible plan" whatever its correction: it is corrected leg by
    # leg only, without the chain and the constrained step (the chain's multiple shooting on such a
    # plan, 24 violations and 19 km/s, took 236 s of the 253 s correction of the node's 9-target
    # nonrepair log; leg by leg 17 s)
    hopeless = _hopeless(plan, c)
    # 1. the chain (_by_chain)
    tried = _by_chain(y_init, legs, pole, w, c) if legs and not hopeless else []
    # 2. leg by leg (state mode, else position mode), when the chain failed or every round of it broke
    # a constraint (a round that holds them all is kept: the legs one by one cost 10x the chain)
    if not tried or min(_broken(r, c) for r in tried):
        def per_leg(k, y, lg, holds_all):
            fix = correct_leg(y, *lg.times, lg.dv, np.concatenate([lg.r_t, lg.v_plan]), pole, w, holds_all)
            return fix.dv, fix.mode, fix.iterations
        tried.append(_fly_plan(y_init, legs, pole, w, c, per_leg))
    rows = min(tried, key=lambda r: (_broken(r, c), _dv(r)))
    # 3. the constrained problem (plans/constrained.py), when every way above breaks a bound
    constrained = None
    if _broken(rows, c) and not hopeless and not any(r[2] == "failed" for r in rows):
        rows, constrained = _constrained(y_init, legs, pole, w, c, rows, deadline)
    violations = [v for v in out.get("violations", []) if v.get("constraint") == "transfer"]
    misses, total = [], 0.0
    for k, (leg, lg, row) in enumerate(zip(out["legs"], legs, rows), start=1):
        y_plan = y_init if k == 1 else np.concatenate([legs[k - 2].r_t, legs[k - 2].v_plan])
        misses.append(_write_leg(k, leg, lg, row, y_plan, pole, c, violations))
        total += float(np.linalg.norm(row[0][:3]) + np.linalg.norm(row[0][3:])) * 1000.0
    add_approaches(scenario, out["legs"], targets, dynamics.J2.propagate, pole)
    sv = scenario.servicer
    modes = [r[2] for r in rows]
    out["total_dv_m_s"] = total
    out["fuel_kg"] = float(propellant_kg(sv.mass_kg, exhaust_m_s(sv), total))
    out["violations"] = violations
    # every bound is checked above on the corrected legs against the scenario's own value; the search's
    # flag is not used, since the search holds the j2 margins (dynamics.j2_margin_*) on top of the bounds
    out["feasible"] = not violations and len(out["legs"]) == len(plan["sequence"])
    out["dynamics"] = dict(plan.get("dynamics", {}), model=dynamics.J2.name, corrected=True, method=METHOD,
                           two_body_total_dv_m_s=float(plan["total_dv_m_s"]),
                           correction_s=time.perf_counter() - t_start,
                           max_miss_km=max(misses, default=0.0),
                           legs_by_mode={m: modes.count(m) for m in ("chain", "state", "position", "constrained",
                                                                     "failed")})
    if constrained is not None:
        out["dynamics"]["constrained"] = constrained
    return out
