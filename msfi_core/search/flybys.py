"""Missions as chosen flybys, the parametrisation of the decomposition search and the polish.

A leg is given by its target, its flyby candidate (a lit crossing of the servicer plane), and the
servicer's velocity at the flyby: flight-direction angle gamma (rad, in the plane's LVLH at the
flyby point) and speed (km/s). The cheapest transfer to that flyby state is the TPC sweep
(model/legs.py ``leg_to_flyby``); each leg starts where the previous one flew by. A mission so
given is turned into a chromosome (perm, genes) of model/problem.py whose non-repaired scheme flies
the same legs, so that every optimiser's result is evaluated, planned and verified the one way.

The constraints used here are the scenario's tightened by small margins (each constraint's
``search_margin``, model/constraints.py), so a mission found here still holds them when the
chromosome is flown again (to rounding).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from msfi_core.astro.frames import flight_direction_angle
from msfi_core.model import layout, legs, repair
from msfi_core.model.problem import G_N, N_GENES, Problem

N_ANGLES = 3               # flight-direction angles sampled per candidate (3 speeds each)


def search_params(problem: Problem, t1_samples: int | None = None) -> np.ndarray:
    """The problem's kernel parameters with the bounds tightened by each constraint's search margin
    (model/layout.py search_bounds; and, if given, fewer first-impulse times in the TPC sweep)."""
    prm = layout.search_bounds(problem.prm)
    if t1_samples is not None:
        prm[layout.P_NT1] = min(prm[layout.P_NT1], t1_samples)
    return prm


@dataclass
class Samples:
    """Feasible flyby velocities per candidate: gamma[j, c, :count[j, c]], speed[j, c, :count[j, c]]."""
    gamma: np.ndarray
    speed: np.ndarray
    count: np.ndarray


def flyby_samples(problem: Problem, prm: np.ndarray, n_angles: int = N_ANGLES) -> Samples:
    n, m = problem.cand_t.shape
    g = np.zeros((n, m, 3 * n_angles))
    v = np.zeros((n, m, 3 * n_angles))
    cnt = np.zeros((n, m), dtype=np.int64)
    repair.flyby_samples(problem.cand_r, problem.cand_v, problem.cand_s, problem.cand_count, problem.normal, prm,
                         n_angles, g, v, cnt)
    return Samples(g, v, cnt)


@dataclass
class Legs:
    """One leg for each of P rows: cost and outcome of leg_to_flyby."""
    dv: np.ndarray          # km/s, |dv1| + |dv2| (inf where no transfer)
    pen: np.ndarray         # penalty (SI); BIG where no transfer
    vfly: np.ndarray        # (P, 3) servicer velocity at the flyby
    genes: np.ndarray       # (P, 4) dv1, theta1, tau1, tau2 (physical)
    t1: np.ndarray          # first impulse time (s)
    final: np.ndarray       # coast from the second impulse to the flyby (s)


def fly_legs(problem: Problem, prm, start, j, c, gamma, speed, final=None, t1=None) -> Legs:
    """leg_to_flyby for P rows: start = the states (rs, vs, ts) the legs start from, targets j,
    candidates c, flyby angle and speed; final, t1 (NaN or None: the final arc of the scenario, t1
    swept)."""
    rs, vs, ts = start
    p = len(ts)
    nan = np.full(p, np.nan)
    out = np.zeros((p, layout.N_OUT))
    te = problem.cand_t[j, c]
    legs.leg_to_flyby(np.ascontiguousarray(rs), np.ascontiguousarray(vs), np.ascontiguousarray(ts, dtype=float),
                      te, np.ascontiguousarray(problem.cand_r[j, c]),
                      np.ascontiguousarray(problem.cand_v[j, c]), np.ascontiguousarray(problem.cand_s[j, c]),
                      np.ascontiguousarray(gamma, dtype=float), np.ascontiguousarray(speed, dtype=float),
                      nan if final is None else np.ascontiguousarray(final, dtype=float),
                      nan if t1 is None else np.ascontiguousarray(t1, dtype=float), problem.normal, prm, out)
    ok = layout.output(out, "STATUS") == legs.LEG_OK
    dv = np.where(ok, np.linalg.norm(layout.output(out, "DV1"), axis=1)
                  + np.linalg.norm(layout.output(out, "DV2"), axis=1), np.inf)
    return Legs(dv, np.where(ok, layout.output(out, "PEN"), legs.BIG), layout.output(out, "VFLY").copy(),
                layout.output(out, "GENES").copy(), layout.output(out, "T1").copy(),
                te - layout.output(out, "T2"))


def fly_chains(problem: Problem, prm, perm, cand, gamma, speed, final=None, t1=None, detail=False):
    """P whole missions: perm, cand (P, n) ints, gamma, speed (and optionally final, t1) (P, n).
    Returns (total dv km/s, total penalty, genes (P, n, 4) physical per position), and with
    detail the legs' t1 and final (P, n)."""
    p, n = perm.shape
    rs = np.broadcast_to(problem.r0, (p, 3)).copy()
    vs = np.broadcast_to(problem.v0, (p, 3)).copy()
    ts = np.zeros(p)
    dv = np.zeros(p)
    pen = np.zeros(p)
    genes = np.zeros((p, n, 4))
    t1s = np.zeros((p, n))
    finals = np.zeros((p, n))
    for k in range(n):
        leg = fly_legs(problem, prm, (rs, vs, ts), perm[:, k], cand[:, k], gamma[:, k], speed[:, k],
                       None if final is None else final[:, k], None if t1 is None else t1[:, k])
        dv += leg.dv
        pen += leg.pen
        genes[:, k] = leg.genes
        t1s[:, k] = leg.t1
        finals[:, k] = leg.final
        rs = problem.cand_r[perm[:, k], cand[:, k]]
        vs = leg.vfly
        ts = problem.cand_t[perm[:, k], cand[:, k]]
    if detail:
        return dv, pen, genes, t1s, finals
    return dv, pen, genes


def chromosome(problem: Problem, perm, cand, gamma, speed, final=None, t1=None):
    """The chromosome (perm, genes (n, 5) in [0, 1]) whose decoding flies these flybys: N picks
    candidate cand[k] among the leg's choices, the other genes are the non-repaired scheme of leg
    k solved from the state the decoding itself reaches after leg k - 1 (closed loop: flown open
    loop, the small differences of the arrival velocity would grow leg after leg). A shorter perm
    (a partial mission) is completed with the other targets in index order, their genes 0.5."""
    n = problem.n
    head = [int(j) for j in perm]
    full = np.asarray(head + [j for j in range(n) if j not in head], dtype=np.int64)
    genes = np.full((n, N_GENES), 0.5)
    prm = search_params(problem)
    scale = np.array([problem.prm[layout.P_DVMAX], 2.0 * math.pi, 1.0, 1.0])
    r, v, t = problem.r0, problem.v0, 0.0
    one = lambda a, k: None if a is None else np.asarray(a, dtype=float)[k:k + 1]      # noqa: E731
    for k, j in enumerate(head):
        c = int(cand[k])
        choices = problem.choices(j, t)
        pos = int(np.searchsorted(choices, c))
        if pos >= choices.size or choices[pos] != c:
            raise ValueError(f"candidate {c} of target {j} is not a choice of the leg starting at {t:.1f} s")
        leg = fly_legs(problem, prm, (r[None], v[None], np.array([t])), np.array([j]), np.array([c]),
                       np.asarray(gamma, dtype=float)[k:k + 1], np.asarray(speed, dtype=float)[k:k + 1],
                       one(final, k), one(t1, k))
        genes[j, G_N] = (pos + 0.5) / choices.size
        if np.all(np.isfinite(leg.genes[0])):
            genes[j, 1:] = np.clip(leg.genes[0] / scale, 0.0, 1.0)
        d = problem.evaluate(full[None], genes[None], detail=True).details
        if d.status[0, k] != legs.LEG_OK:
            break
        r, v, t = d.r_flyby[0, k], d.v_servicer[0, k], float(d.t_flyby[0, k])
    return full, genes


def flybys_of(problem: Problem, perm, genes):
    """The flyby choices (cand, gamma, speed per position) of an evaluated chromosome, or None if
    a leg has no transfer."""
    ev = problem.evaluate(perm[None], genes[None], detail=True)
    d = ev.details
    if np.any(d.status[0] != legs.LEG_OK):
        return None
    n = problem.n
    cand = np.zeros(n, dtype=np.int64)
    gamma = np.zeros(n)
    speed = np.zeros(n)
    for k in range(n):
        j = int(perm[k])
        ct = problem.cand_t[j, :problem.cand_count[j]]
        cand[k] = int(np.argmin(np.abs(ct - d.t_flyby[0, k])))
        v = d.v_servicer[0, k]
        gamma[k] = float(flight_direction_angle(d.r_flyby[0, k], v, problem.normal))
        speed[k] = float(np.linalg.norm(v))
    return cand, gamma, speed
