"""The MSFI problem of docs/spec/MODEL.md on a scenario: the candidate flyby table, the decoding
of chromosomes into missions, and the (penalised) objective, for a whole population at once.

Chromosome of an individual (n targets): ``perm`` (n,) the visiting order (target indices), and
``genes`` (n, 5) in [0, 1], per target (not per position, so a target keeps its manoeuvre when the
order changes): [N, dv1, theta1, tau1, tau2]. N selects the flyby among the leg's admissible
candidates (lit plane crossings 2 h to 24 h after the leg start, in time order) as
floor(N * count); dv1 = N_dv * dv_max, theta1 = 2 pi * N_theta.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from msfi_core.astro import dynamics, j2
from msfi_core.astro.crossings import plane_crossings
from msfi_core.astro.sun import sun_direction
from msfi_core.model import constraints, layout, legs, repair, rocket
from msfi_core.model.scenario import Scenario
from msfi_core.model.settings import setting
from msfi_core.model.standoff import aim_point

N_GENES = 5
G_N, G_DV, G_TH, G_TAU1, G_TAU2 = range(N_GENES)


@dataclass
class LegDetails:
    """Per-leg arrays of an evaluation (P individuals x n legs), kept when detail=True."""
    target: np.ndarray       # (P, n) target index
    t_start: np.ndarray
    t_flyby: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    dv1: np.ndarray          # (P, n, 3) km/s
    dv2: np.ndarray
    r_flyby: np.ndarray      # (P, n, 3) km, the servicer's flyby point (the aim point, model/standoff.py)
    r_target: np.ndarray     # (P, n, 3) km, the target there
    v_servicer: np.ndarray   # (P, n, 3) km/s
    v_target: np.ndarray
    sun: np.ndarray
    con: np.ndarray          # (P, n, N_CON) constraint values, model/constraints.py BOUNDED order, kernel units
    rp_first: np.ndarray     # km, perigee of the arc before the first impulse
    pen: np.ndarray
    bits: np.ndarray
    status: np.ndarray
    repaired: np.ndarray

    def value(self, name: str) -> np.ndarray:
        """The (P, n) kernel values of bounded constraint `name` (kernel units)."""
        return self.con[:, :, constraints.column(name)]


_VECTORS = ("dv1", "dv2", "r_flyby", "r_target", "v_servicer", "v_target", "sun")
_INTS = ("target", "bits", "status")


def _detail_array(name: str, p: int, n: int) -> np.ndarray:
    """An empty LegDetails array: (p, n, 3) NaN for vectors, (p, n) zeros for ints and flags, else NaN."""
    if name in _VECTORS:
        return np.full((p, n, 3), np.nan)
    if name == "con":
        return np.full((p, n, constraints.N_CON), np.nan)
    if name in _INTS:
        return np.zeros((p, n), dtype=np.int64)
    if name == "repaired":
        return np.zeros((p, n), dtype=bool)
    return np.full((p, n), np.nan)


@dataclass
class Evaluation:
    cost: np.ndarray         # penalised objective J~ (kg + penalties)
    fuel: np.ndarray         # J, kg
    dv: np.ndarray           # km/s, total
    penalty: np.ndarray
    feasible: np.ndarray
    repaired_genes: np.ndarray | None   # (P, n, 5): Lamarckian genes (NaN where not repaired)
    details: LegDetails | None = None
    t_end: np.ndarray | None = None     # (P,) s since the epoch: the last flyby flown (0: none)


class Problem:
    """A scenario made ready for optimisation: targets, plane, crossings, parameters."""

    def __init__(self, scenario: Scenario, method: str | None = None, sun_at=None, horizon_legs: int | None = None):
        self.scenario = scenario
        self.method = method or scenario.optimizer.method
        try:
            setting("optimizer.method").check(self.method)
        except ValueError as exc:
            raise ValueError(f"method {exc}") from None
        self.clock = scenario.clock
        self.targets = scenario.build_targets()
        self.ids = [t.id for t in self.targets]
        self.n = len(self.targets)
        sv = scenario.servicer
        self.r0 = np.asarray(sv.r0, dtype=float)
        self.v0 = np.asarray(sv.v0, dtype=float)
        # j2: the search works in the frame that turns about the pole at the initial orbit's secular
        # J2 node rate (astro/j2.py PrecessingFrame), where the servicer's precessing reference plane
        # stands still; candidates, sun and the servicer's initial state are expressed in it, and
        # plans are turned back into GCRF (plans/plan.py) and corrected under J2 (plans/correct.py)
        self.dynamics = scenario.dynamics_model
        self.model = dynamics.model(self.dynamics)
        self.pole = scenario.pole() if self.model.needs_pole else None
        self.frame = self.model.search_frame(self.r0, self.v0, self.pole)
        # the search's speed scale (dynamics.j2_search_rate): two-body motion with mu s^2 from (r, s v)
        # is the orbit through (r, v) flown s times faster; every speed of the search is s times the
        # real one (its bounds too: model/layout.py SPEED_PARAMS) and divides by s on the way out
        self.speed = 1.0
        if self.frame is not None:
            if scenario.dynamics.j2_search_rate:
                self.speed = j2.along_track_rate(self.r0, self.v0, self.pole, self.frame)
            self.v0 = self.frame.into(0.0, self.r0, self.v0)[1] * self.speed
        h = np.cross(self.r0, self.v0)
        self.normal = h / np.linalg.norm(h)          # the reference plane's normal (in the search's frame)
        plane = self.normal if self.frame is None else j2.PrecessingPlane(self.normal, self.pole, self.frame.rate)
        c = scenario.constraints
        self.t_min = c.leg_time_min_h * 3600.0
        self.t_max = c.leg_time_max_h * 3600.0
        # the candidates reach as far as n legs of the longest duration can (horizon_legs legs: a
        # campaign's servicer, which flies only some of the targets, campaign.py)
        self.horizon = (self.n if horizon_legs is None else min(self.n, horizon_legs)) * self.t_max + 3600.0
        # the mission's end (constraints.mission_time_max_h): no flyby candidate after it, so no plan
        # of the search ends later
        if c.mission_time_max_h is not None:
            self.horizon = min(self.horizon, c.mission_time_max_h * 3600.0)
        self.sun_at = sun_at or (lambda t: sun_direction(*self.clock.tt(t)))
        self.crossings = [plane_crossings(t, plane, self.horizon, self.sun_at) for t in self.targets]
        # lit candidates, padded to one table
        m = max(1, max(int(cr.lit.sum()) for cr in self.crossings))
        self.cand_t = np.full((self.n, m), np.inf)
        self.cand_r = np.zeros((self.n, m, 3))
        self.cand_v = np.zeros((self.n, m, 3))
        self.cand_s = np.zeros((self.n, m, 3))
        self.cand_count = np.zeros(self.n, dtype=int)
        for j, cr in enumerate(self.crossings):
            lit = np.nonzero(cr.lit)[0]
            k = lit.size
            self.cand_count[j] = k
            self.cand_t[j, :k] = cr.t[lit]
            self.cand_r[j, :k] = cr.r[lit]
            self.cand_v[j, :k] = cr.v[lit]
            if k:
                self.cand_s[j, :k] = self.sun_at(cr.t[lit])
                if self.frame is not None:
                    tl = cr.t[lit]
                    self.cand_r[j, :k], self.cand_v[j, :k] = self.frame.into(tl, cr.r[lit], cr.v[lit])
                    self.cand_v[j, :k] *= self.speed
                    self.cand_s[j, :k] = self.frame.into(tl, self.cand_s[j, :k])
        # each flyby aims at a point the standoff from its target (model/standoff.py): the search's
        # flyby points are those aim points; the targets' own positions are kept beside them
        self.cand_rt = self.cand_r
        self.cand_r = aim_point(self.cand_rt, self.cand_s, scenario.flyby.standoff_km)
        self.prm = self._params()
        # the candidates N decodes over: all lit crossings, or, with the angle-searching repair, those
        # whose flyby IC repair can make feasible (when a leg's window has any)
        self.ic_feasible = np.zeros((self.n, m), dtype=bool)
        repair.feasible_angle_table(self.cand_r, self.cand_v, self.cand_s, self.cand_count, self.normal, self.prm,
                                    self.ic_feasible)
        self.filtered = self.repairs and scenario.repair.angle_search
        self._decodable = [np.nonzero(self.ic_feasible[j, :self.cand_count[j]])[0] for j in range(self.n)]

    def choices(self, j: int, t_start: float) -> np.ndarray:
        """The candidate indices gene N decodes over for target j on a leg starting at t_start (time
        order): floor(N * len) picks one."""
        ct = self.cand_t[j, :self.cand_count[j]]
        lo = np.searchsorted(ct, t_start + self.t_min, side="left")
        hi = np.searchsorted(ct, t_start + self.t_max, side="right")
        plain = np.arange(lo, hi)
        if not self.filtered:
            return plain
        dec = self._decodable[j]
        mine = dec[(dec >= lo) & (dec < hi)]
        return mine if mine.size else plain

    def _decode(self, tj: int, t_start: np.ndarray, n_gene: np.ndarray):
        """Vectorised choices(): (has a candidate, candidate index) per row."""
        ct = self.cand_t[tj, : self.cand_count[tj]]
        lo = np.searchsorted(ct, t_start + self.t_min, side="left")
        hi = np.searchsorted(ct, t_start + self.t_max, side="right")
        cnt = hi - lo
        idx = lo + np.minimum(np.floor(n_gene * cnt).astype(np.int64), np.maximum(cnt - 1, 0))
        if self.filtered and self._decodable[tj].size:
            dec = self._decodable[tj]
            flo = np.searchsorted(dec, lo, side="left")
            fhi = np.searchsorted(dec, hi, side="left")
            fcnt = fhi - flo
            pos = flo + np.minimum(np.floor(n_gene * fcnt).astype(np.int64), np.maximum(fcnt - 1, 0))
            idx = np.where(fcnt > 0, dec[np.minimum(pos, dec.size - 1)], idx)
        return cnt > 0, idx

    @property
    def repairs(self) -> bool:
        """True when the evaluation repairs legs (method repair)."""
        return self.method == "repair"

    def _params(self) -> np.ndarray:
        return layout.pack(self)

    def fuel(self, dv_km_s):
        sv = self.scenario.servicer
        return rocket.propellant_kg(sv.mass_kg, rocket.exhaust_m_s(sv), np.asarray(dv_km_s) * 1000.0)

    def _flybys(self, j, g, alive, ts):
        """The flyby each row's leg decodes to (target j, genes g, leg start ts): (time, aim point,
        target velocity, sun, whether there is one, target position), for the rows alive."""
        p, n = j.shape[0], self.n
        te = np.zeros(p)
        rf = np.zeros((p, 3))
        vt = np.zeros((p, 3))
        sun = np.zeros((p, 3))
        rt = np.zeros((p, 3))
        has = np.zeros(p, dtype=bool)
        for tj in range(n):
            sel = np.nonzero(alive & (j == tj))[0]
            if sel.size == 0:
                continue
            ct = self.cand_t[tj, : self.cand_count[tj]]
            ok, idx = self._decode(tj, ts[sel], g[sel, G_N])
            sel_ok = sel[ok]
            ix = idx[ok]
            has[sel_ok] = True
            te[sel_ok] = ct[ix]
            rf[sel_ok] = self.cand_r[tj, ix]
            vt[sel_ok] = self.cand_v[tj, ix]
            sun[sel_ok] = self.cand_s[tj, ix]
            rt[sel_ok] = self.cand_rt[tj, ix]
        return te, rf, vt, sun, has, rt

    def evaluate(self, perm: np.ndarray, genes: np.ndarray, detail: bool = False, lengths=None) -> Evaluation:
        """Evaluate P chromosomes: perm (P, L) ints (L <= n legs), genes (P, n, 5) in [0, 1] (per
        target). lengths (P,) ints, optional: row p flies only its first lengths[p] legs (a campaign's
        servicer, search/campaign_ga.py; the entries of perm past it are not read, its missing legs add
        no penalty); None: every row flies all L."""
        perm = np.ascontiguousarray(perm, dtype=np.int64)
        genes = np.asarray(genes, dtype=float)
        p, n = perm.shape
        rows = np.arange(p)
        lengths = np.full(p, n) if lengths is None else np.asarray(lengths, dtype=np.int64)
        rs = np.broadcast_to(self.r0, (p, 3)).copy()
        vs = np.broadcast_to(self.v0, (p, 3)).copy()
        ts = np.zeros(p)
        alive = np.ones(p, dtype=bool)
        dv_total = np.zeros(p)
        pen_total = np.zeros(p)
        lam = np.full((p, self.n, N_GENES), np.nan)          # per target, as genes
        scale = np.array([1.0, self.prm[layout.P_DVMAX], 2.0 * math.pi, 1.0, 1.0])
        out = np.zeros((p, layout.N_OUT))
        col = {name: layout.output(out, name) for name, _, _ in layout.OUTPUTS}     # views of out, by name
        det = None
        if detail:
            det = LegDetails(**{f.name: _detail_array(f.name, p, n) for f in fields(LegDetails)})
            det.target[:] = perm
        for k in range(n):
            flies = k < lengths
            j = np.where(flies, perm[:, k], 0)
            g = genes[rows, j]                                        # (p, 5)
            te, rf, vt, sun, has, rt = self._flybys(j, g, alive & flies, ts)
            active = alive & flies & has
            phys = g[:, 1:] * scale[1:]
            # inactive rows still need finite inputs
            te[~active] = ts[~active] + self.t_min
            rf[~active] = self.r0
            vt[~active] = self.v0
            sun[~active] = (1.0, 0.0, 0.0)
            legs.evaluate_leg(active, rs, vs, ts, te, rf, vt, sun, np.ascontiguousarray(phys), self.normal,
                              self.prm, out)
            status = col["STATUS"].astype(np.int64)
            ok = active & (status == legs.LEG_OK)
            dv1, dv2 = np.ascontiguousarray(col["DV1"]), np.ascontiguousarray(col["DV2"])   # faster norms
            dv_leg = np.linalg.norm(dv1, axis=1) + np.linalg.norm(dv2, axis=1)
            dv_total[ok] += dv_leg[ok]
            pen_total += np.where(ok, col["PEN"], np.where(flies, legs.BIG, 0.0))
            rep = ok & (col["REPAIRED"] != 0.0)
            if rep.any():
                gl = col["GENES"][rep] / scale[1:]
                lam[rows[rep], j[rep], 1:] = np.clip(gl, 0.0, 1.0)
                lam[rows[rep], j[rep], 0] = genes[rows[rep], j[rep], 0]
            if det is not None:
                det.t_start[:, k] = ts
                det.t_flyby[:, k] = np.where(active, te, np.nan)
                det.t1[:, k] = col["T1"]
                det.t2[:, k] = col["T2"]
                det.dv1[:, k] = col["DV1"]
                det.dv2[:, k] = col["DV2"]
                det.r_flyby[:, k] = rf
                det.r_target[:, k] = rt
                det.v_servicer[:, k] = col["VFLY"]
                det.v_target[:, k] = vt
                det.sun[:, k] = sun
                det.con[:, k] = col["CON"]
                det.rp_first[:, k] = col["RP_FIRST"]
                det.pen[:, k] = np.where(ok, col["PEN"], np.where(flies, legs.BIG, 0.0))
                det.bits[:, k] = np.where(ok, col["BITS"].astype(np.int64), legs.V_FAILED)
                det.status[:, k] = np.where(active, status, legs.LEG_SKIPPED)
                det.repaired[:, k] = rep
            rs[ok] = rf[ok]
            vs[ok] = col["VFLY"][ok]
            ts[ok] = te[ok]
            alive = ok | (alive & ~flies)
        dv_total /= self.speed                       # the search's speeds are s times the real ones
        fuel = self.fuel(dv_total)
        feasible = alive & (pen_total == 0.0)
        return Evaluation(fuel + pen_total, fuel, dv_total, pen_total, feasible, lam, det, ts)
