"""The J2 correction as a constrained problem: when a corrected leg (plans/correct.py)
breaks a bound the search held, its flyby velocity is moved by scipy's SLSQP until every
constraint of the table holds with the margins of ``shooting.ACTIVE``, at the least dv of the leg,
or the leg is reported as not correctable.

Unknowns: the servicer's velocity at the flyby, v_f (3, km/s). For each v_f the leg's two impulses
are solved by the state-mode Newton of plans/correct.py (the flyby position on the target and the
velocity v_f: six equations, six unknowns, warm-started from the last solution moved to first
order along the leg's last Newton Jacobian), flown from where the verifier starts the leg.
Objective: |dv1| + |dv2|. Inequalities, each the bound moved inside by its margin: the sun exclusion
angle and the relative speed (explicit in v_f: exact gradients), both impulses within the cap and
the osculating perigee of both arcs after an impulse (through the inner solve, forward differences).
Impulse and flyby times stay where the search placed them: moving a
flyby to another crossing is the candidates' work (msfi_core/pipeline.py). The start point is v_f
projected onto the sun-angle cone and the relative-speed ball (the smallest change of v_f that holds
both); the best point that holds every row, of all SLSQP evaluated, is kept.

Why this form and SLSQP (docs/MODEL-DECISIONS.md): with the impulses as unknowns and the flyby
position as equalities (multiple shooting over the chain, or one leg), SLSQP's linearised steps
diverged on multi-revolution legs (an impulse's lever arm over many revolutions is far larger than
the 300 s final arc's), even inside a trust region; over v_f the problem has 3 smooth unknowns,
its lighting and speed rows are closed-form, and the inner Newton carries the nonlinearity.
"""
from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import minimize

from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.astro.kepler import perigee_radius_one
from msfi_core.model.constraints import limit, sun_angle_deg
from msfi_core.plans.shooting import ACTIVE, EPS_KM_S, POS_TOL_KM, TRUST_KM_S, V_WEIGHT_S, fly, newton
from msfi_core.plans.shooting import MAX_ITER as MAX_NEWTON

MAX_ITER = 40
FD_STEP_KM_S = 1e-5            #: forward-difference step of v_f for the rows through the inner solve
BAD = 1e3                      #: objective (km/s) where the inner solve fails
PREDICT = True                 #: each step of the walk starts from predict's first-order impulses (bench/constrained.py
                               #: measures it against starting from the last solution, False)
WALK_ITER = 5                  #: Newton iterations per step of the walk; more: the step is halved instead
JUMP = 20.0                    #: an inner solve moving the impulses by more than this x the change of v_f is
                               #: another branch of the leg (a different number of revolutions), refused


def project(d, sun, asl_min_deg: float | None, rel_max: float | None) -> np.ndarray:
    """The relative velocity nearest to d whose angle to the sun is at least asl_min_deg and whose
    size is at most rel_max (None: that bound absent): d turned away from the sun in the plane of d
    and the sun, then shortened."""
    d = np.asarray(d, dtype=float)
    s = np.asarray(sun, dtype=float) / np.linalg.norm(sun)
    size = float(np.linalg.norm(d))
    if asl_min_deg is not None and size > 0.0:
        ang = math.acos(max(-1.0, min(1.0, float(np.dot(d, s)) / size)))
        want = math.radians(asl_min_deg)
        if ang < want:
            p = d - np.dot(d, s) * s
            pn = float(np.linalg.norm(p))
            p = p / pn if pn > 1e-12 else np.cross(s, [1.0, 0.0, 0.0]) / np.linalg.norm(np.cross(s, [1.0, 0.0, 0.0]))
            d = size * (math.cos(want) * s + math.sin(want) * p)
    if rel_max is not None and np.linalg.norm(d) > rel_max:
        d = d * (rel_max / np.linalg.norm(d))
    return d


class _FlybyVelocity:
    """The constrained problem of one leg over its flyby velocity v (constrained_leg): the inner
    solve of the impulses for a v, the rows, the objective and the best point that holds every row."""

    def __init__(self, y0, lg, pole, w, constraints, x0, deadline, downstream):
        self.y0, self.lg, self.pole, self.w = y0, lg, pole, w
        self.deadline, self.downstream = deadline, downstream
        asl_b, rel_b = limit("asl", constraints), limit("relative_velocity", constraints)
        cap, rp_b = limit("impulse_1", constraints), limit("perigee", constraints)
        self.asl_req = None if asl_b is None else asl_b + ACTIVE["asl"][0]
        self.rel_req = None if rel_b is None else rel_b - ACTIVE["relative_velocity"][0]
        self.cap_req = None if cap is None else cap - ACTIVE["impulse_1"][0]
        self.rp_req = None if rp_b is None else rp_b + ACTIVE["perigee"][0]
        # a row counts as held within half its margin (SLSQP ends on its constraints to its own
        # tolerance; the other half of the margin keeps the bound itself held)
        self.tol_ex = np.array(([ACTIVE["asl"][0] / 2] if self.asl_req is not None else [])
                               + ([ACTIVE["relative_velocity"][0] * 500.0] if self.rel_req is not None else []))
        self.tol_in = np.array(([ACTIVE["impulse_1"][0] / 2] * 2 if self.cap_req is not None else [])
                               + ([ACTIVE["perigee"][0] / 2] * 2 if self.rp_req is not None else []))
        self.x = np.asarray(x0, dtype=float).copy()
        self.v = None
        self.best = None
        self.late = False
        self.memo: dict = {}
        self.jac: list = []            # [the last Newton Jacobian of the leg] (walk, predict)

    def predict(self, x, dv):
        """The impulses for the flyby velocity moved by dv, to first order: x moved along the leg's
        sensitivity to its flyby velocity (the last Newton Jacobian); None without one."""
        if not self.jac:
            return None
        try:
            dx = np.linalg.solve(self.jac[0], np.concatenate([np.zeros(3), dv * V_WEIGHT_S]))
        except np.linalg.LinAlgError:
            return None
        return x + dx if np.all(np.isfinite(dx)) else None

    def walk(self, v):
        """State-mode Newton to (target, v) from the last solution, walking v there from the last
        solved v in steps halved (down to 1/32) while Newton does not converge or lands on another
        branch (impulses moved by more than JUMP x the step of v, plus 20 m/s). Each Newton starts
        from the first-order prediction of its impulses (predict): a step of v as small as SLSQP's
        difference step is then solved in one flight instead of a Jacobian's seven and more."""
        v_from, x = self.v, self.x
        frac, step = 0.0, 1.0
        while frac < 1.0:
            nxt = min(1.0, frac + step)
            goal = np.concatenate([self.lg.r_t, v_from + nxt * (v - v_from)])
            guess = self.predict(x, (nxt - frac) * (v - v_from)) if PREDICT else None
            xn, ok, _ = newton(self.y0, self.lg.times, x if guess is None else guess, goal, self.pole, 1.0, 6,
                                self.w, jac_out=self.jac, max_iter=WALK_ITER if PREDICT else MAX_NEWTON)
            ok = ok and np.linalg.norm(xn - x) <= JUMP * (nxt - frac) * np.linalg.norm(v - v_from) + 0.02
            if ok:
                x, frac = xn, nxt
                step = min(1.0, step * 2.0)
            else:
                step /= 2.0
                if step < 1.0 / 32.0:
                    return x, False
        self.v, self.x = np.array(v, dtype=float), x
        return x, True

    def inner(self, v):
        """(x, ok, rows through the inner solve: cap - |dv1|, cap - |dv2| [m/s], rp1 - b, rp2 - b [km])."""
        key = v.tobytes()
        if key in self.memo:
            return self.memo[key]
        x, ok = self.walk(v)
        rows = []
        if ok:
            _, mid = fly(self.y0, *self.lg.times, x[None], self.pole, 1.0, self.w, after=True)
            if self.cap_req is not None:
                rows += [self.cap_req - np.linalg.norm(x[:3]) * 1000.0, self.cap_req - np.linalg.norm(x[3:]) * 1000.0]
            if self.rp_req is not None:
                rows += [perigee_radius_one(a[:3], a[3:], MU_EARTH) - R_EARTH - self.rp_req for a in mid[0]]
        out = (x, ok, np.array(rows))
        if len(self.memo) > 256:
            self.memo.clear()
        self.memo[key] = out
        return out

    def explicit(self, v):
        """The rows explicit in v: ASL - its bound [deg], relative speed bound - speed [m/s]."""
        d = v - self.lg.v_t
        rows = []
        if self.asl_req is not None:
            rows.append(sun_angle_deg(d, self.lg.sun) - self.asl_req)
        if self.rel_req is not None:
            rows.append((self.rel_req - float(np.linalg.norm(d))) * 1000.0)
        return np.array(rows)

    def price(self, v, x):
        own = float(np.linalg.norm(x[:3]) + np.linalg.norm(x[3:]))
        return own + (float(np.linalg.norm(v - self.lg.v_plan)) if self.downstream else 0.0)

    def record(self, v, x, ok, rows_in):
        if ok and np.all(rows_in >= -self.tol_in) and np.all(self.explicit(v) >= -self.tol_ex):
            cost = self.price(v, x)
            if self.best is None or cost < self.best[0]:
                self.best = (cost, x.copy())

    def objective(self, v):
        if self.deadline is not None and time.perf_counter() > self.deadline:
            self.late = True
            raise StopIteration
        x, ok, rows_in = self.inner(v)
        self.record(v, x, ok, rows_in)
        return self.price(v, x) if ok else BAD

    def rows(self, v):
        x, ok, rows_in = self.inner(v)
        if not ok:
            rows_in = -np.ones(2 * (self.cap_req is not None) + 2 * (self.rp_req is not None))
        return np.concatenate([self.explicit(v), rows_in])

    def why_not(self, v_end, x0, v_start):
        """What breaks at v_start (the flyby velocity nearest the planned one that holds ASL and
        speed), solved afresh from the corrected leg."""
        self.memo.clear()
        self.jac.clear()
        self.v, self.x = v_end.copy(), np.asarray(x0, dtype=float).copy()
        x, ok, rows_in = self.inner(v_start)
        if not ok:
            return "the impulses for it were not found (Newton from the corrected leg)"
        names = (["impulse_1", "impulse_2"] if self.cap_req is not None else []) + \
            (["perigee after impulse 1", "perigee after impulse 2"] if self.rp_req is not None else [])
        return ", ".join(f"{n} short by {-r:.3g}" for n, r in zip(names, rows_in) if r < 0) or "rows held"


def constrained_leg(y0, lg, pole, w, constraints, x0, deadline: float | None = None, downstream: bool = True):
    """The leg lg (correct._Leg) from the start state y0 with every bound held (module docstring),
    starting from the impulses x0 (6, km/s). downstream: a leg follows, whose first impulse takes
    back the change of this flyby velocity from the planned one, so |v_f - v_plan| is counted in
    the objective (without it a leg's cheapest fix can hand the next leg kilometres per second).
    Returns (x, status): status "ok" when a point holding every row was found (x is the cheapest
    such), else why not (x is then x0)."""
    y0 = np.ascontiguousarray(y0, dtype=float)
    pb = _FlybyVelocity(y0, lg, pole, w, constraints, x0, deadline, downstream)
    end = fly(y0, *lg.times, pb.x[None], pole, 1.0, w)[0]
    pb.v = end[3:].copy()
    v_start = lg.v_t + project(end[3:] - lg.v_t, lg.sun, pb.asl_req, pb.rel_req)
    try:
        pb.objective(v_start)
        res = minimize(pb.objective, v_start, method="SLSQP", constraints=[{"type": "ineq", "fun": pb.rows}],
                       options={"maxiter": MAX_ITER, "ftol": 1e-10, "eps": FD_STEP_KM_S})
        message = res.message
    except StopIteration:
        message = "stopped at the time limit"
    if pb.best is not None:
        return pb.best[1], "ok"
    why = pb.why_not(end[3:], x0, v_start)
    return np.asarray(x0, dtype=float), f"no flyby velocity holds every bound ({message}; at the nearest " \
                                        f"one that holds ASL and speed: {why})"


def held_leg(y0, lg, pole, w, constraints, x0, names, iterations: int = 20):
    """The leg's flyby position on its target with each constraint of names ("asl",
    "relative_velocity") held at its bound moved inside by its margin (shooting.ACTIVE): minimum-norm
    Newton on the impulses (3 + len(names) equations, 6 unknowns), forward differences. The fallback
    of constrained_leg where the state-mode inner solve cannot follow the flyby velocity. Returns
    (x, converged)."""
    y0 = np.ascontiguousarray(y0, dtype=float)
    held = []
    for name in names:
        b = limit(name, constraints)
        if b is not None:
            margin, weight = ACTIVE[name]
            held.append((name, b + (margin if name == "asl" else -margin), weight))

    def residual(xs):
        ends = fly(y0, *lg.times, xs, pole, 1.0, w)
        out = []
        for end in ends:
            d = end[3:] - lg.v_t
            rel = float(np.linalg.norm(d))
            row = list(end[:3] - lg.r_t)
            for name, target, weight in held:
                value = rel if name == "relative_velocity" else sun_angle_deg(d, lg.sun)
                row.append((value - target) * weight)
            out.append(row)
        return np.array(out)

    x = np.asarray(x0, dtype=float).copy()
    f = residual(x[None])[0]
    for _ in range(iterations):
        if np.linalg.norm(f[:3]) < POS_TOL_KM and np.all(np.abs(f[3:]) < 1e-6):
            return x, True
        xs = np.repeat(x[None], 7, axis=0)
        xs[1:] += np.eye(6) * EPS_KM_S
        fs = residual(xs)
        jac = ((fs[1:] - fs[0]) / EPS_KM_S).T
        step = np.linalg.lstsq(jac, -fs[0], rcond=None)[0]
        size = float(np.linalg.norm(step))
        if not math.isfinite(size):
            return x, False
        if size > TRUST_KM_S:
            step *= TRUST_KM_S / size
        a = 1.0
        while a >= 1.0 / 64.0:
            fn = residual((x + a * step)[None])[0]
            if np.linalg.norm(fn) < np.linalg.norm(f):
                break
            a /= 2.0
        else:
            return x, False
        x, f = x + a * step, fn
    return x, bool(np.linalg.norm(f[:3]) < POS_TOL_KM and np.all(np.abs(f[3:]) < 1e-6))
