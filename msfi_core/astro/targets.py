"""Target ephemerides behind one interface: ``target.states(t) -> (r, v)``, GCRF km and km/s at
mission seconds t (any array shape), for

- :class:`TleTarget`: a TLE through SGP4 (the sgp4 package's array API, WGS-72 constants), TEME
  rotated to GCRF (frames.teme_to_gcrf_matrix);
- :class:`KeplerTarget`: a two-body orbit from a GCRF state (or classical elements) at the epoch;
- :class:`J2Target`: the same initial state moving under two-body + J2 (astro/j2.py), the element
  targets of the j2 dynamics model.

A time SGP4 cannot propagate to (decay, eccentricity out of range) gives NaN states; ``errors(t)``
returns the sgp4 error codes.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from msfi_core.astro import j2, kepler
from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.astro.frames import rotate, teme_to_gcrf_matrix
from msfi_core.astro.timescales import MissionClock
from msfi_core.astro.tle import Tle


@dataclass
class KeplerTarget:
    id: str
    name: str
    r0: np.ndarray          # km, GCRF at the epoch
    v0: np.ndarray          # km/s
    mu: float = MU_EARTH

    @classmethod
    def from_elements(cls, id_, name, a_km, e, i_deg, raan_deg, argp_deg, nu_deg, mu=MU_EARTH):
        r, v = kepler.elements_to_state(a_km, e, *np.radians([i_deg, raan_deg, argp_deg, nu_deg]), mu=mu)
        return cls(str(id_), name, r, v, mu)

    def states(self, t):
        return kepler.propagate(self.r0, self.v0, np.asarray(t, dtype=float), self.mu)

    def period_s(self) -> float:
        return _osculating_period(self.r0, self.v0, self.mu)


def _osculating_period(r0, v0, mu) -> float:
    return kepler.period(float(kepler.state_to_elements(r0, v0, mu)["a"]), mu)


class J2Target:
    """A target moving under two-body + J2 from its GCRF state at the epoch. States come from nodes
    every NODE_S seconds (computed once, as far as asked) propagated to each time by astro/j2.py's
    compiled RK4: the same numbers as one propagation from the epoch, to the integrator's accuracy."""

    NODE_S = 600.0

    def __init__(self, id_: str, name: str, r0, v0, pole, mu: float = MU_EARTH):
        self.id, self.name = str(id_), name
        self.r0, self.v0 = np.asarray(r0, dtype=float), np.asarray(v0, dtype=float)
        self.pole = np.ascontiguousarray(pole, dtype=float)
        self.mu = mu
        self._nodes = np.concatenate([self.r0, self.v0])[None].copy()

    @classmethod
    def from_elements(cls, id_, name, a_km, e, i_deg, raan_deg, argp_deg, nu_deg, pole, mu=MU_EARTH):
        r, v = kepler.elements_to_state(a_km, e, *np.radians([i_deg, raan_deg, argp_deg, nu_deg]), mu=mu)
        return cls(id_, name, r, v, pole, mu)

    def _extend(self, k_max: int) -> None:
        have = self._nodes.shape[0]
        if k_max < have:
            return
        more = np.empty((k_max + 1 - have, 6))
        y = self._nodes[-1].copy()
        for q in range(more.shape[0]):
            j2.coast(y, self.NODE_S, self.pole, self.mu, j2.J2, R_EARTH, j2.H_MAX)
            more[q] = y
        self._nodes = np.concatenate([self._nodes, more])

    def states(self, t):
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        k = np.clip(np.floor(np.where(np.isfinite(flat), flat, 0.0) / self.NODE_S), 0, None).astype(np.int64)
        self._extend(int(k.max()) if k.size else 0)
        out = np.empty((flat.size, 6))
        j2.coast_many(np.ascontiguousarray(self._nodes[k]), np.ascontiguousarray(flat - k * self.NODE_S),
                      self.pole, self.mu, j2.J2, R_EARTH, j2.H_MAX, out)
        return out[:, :3].reshape(t.shape + (3,)), out[:, 3:].reshape(t.shape + (3,))

    def period_s(self) -> float:
        return _osculating_period(self.r0, self.v0, self.mu)


@dataclass
class TleTarget:
    id: str
    name: str
    tle: Tle
    clock: MissionClock
    _sat: object = field(init=False, repr=False)

    def __post_init__(self):
        self._sat = self.tle.satrec

    def _teme(self, t):
        t = np.asarray(t, dtype=float)
        u1, u2 = self.clock.utc(t.reshape(-1))
        err, r, v = self._sat.sgp4_array(np.ascontiguousarray(u1, dtype=float), np.ascontiguousarray(u2, dtype=float))
        r = np.asarray(r, dtype=float)
        v = np.asarray(v, dtype=float)
        bad = err != 0
        r[bad] = np.nan
        v[bad] = np.nan
        return t.shape, err, r, v

    def teme_states(self, t):
        """SGP4's own output (TEME, km, km/s; NaN where SGP4 fails) at mission seconds t."""
        shape, _, r, v = self._teme(t)
        return r.reshape(shape + (3,)), v.reshape(shape + (3,))

    def states(self, t):
        shape, _, r, v = self._teme(t)
        tt1, tt2 = self.clock.tt(np.asarray(t, dtype=float).reshape(-1))
        m = teme_to_gcrf_matrix(tt1, tt2)
        return rotate(m, r).reshape(shape + (3,)), rotate(m, v).reshape(shape + (3,))

    def errors(self, t):
        shape, err, _, _ = self._teme(t)
        return np.asarray(err).reshape(shape)

    def period_s(self) -> float:
        return 86400.0 / self.tle.mean_motion_rev_day
