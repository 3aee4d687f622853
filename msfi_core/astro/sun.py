"""The Sun's direction and the Earth's shadow.

Sun: the Astronomical Almanac's low-precision solar coordinates (good to ~0.01 deg from 1950 to
2050), which are referred to the mean equator and equinox of date, rotated to GCRF with the IAU 1976
precession (0.3-0.7 deg between 2021 and 2027: as large as the margins the optimiser lives on).
Shadow: the cylindrical model: a point is in shadow when it is behind the Earth (r . s < 0) and
within one Earth radius of the Earth-Sun line.
"""
from __future__ import annotations

import numpy as np

from msfi_core.astro.constants import R_EARTH
from msfi_core.astro.frames import mean_of_date_to_gcrf_matrix, rotate

J2000 = 2451545.0


def sun_direction_of_date(tt1, tt2):
    """Earth-to-Sun unit vector, mean equator and equinox of date, for TT Julian dates."""
    n = (np.asarray(tt1, dtype=float) - J2000) + np.asarray(tt2, dtype=float)
    deg = np.pi / 180.0
    mean_lon = (280.460 + 0.9856474 * n) * deg
    g = (357.528 + 0.9856003 * n) * deg
    lon = mean_lon + (1.915 * np.sin(g) + 0.020 * np.sin(2.0 * g)) * deg
    eps = (23.439 - 0.0000004 * n) * deg
    return np.stack([np.cos(lon), np.cos(eps) * np.sin(lon), np.sin(eps) * np.sin(lon)], axis=-1)


def sun_direction(tt1, tt2):
    """Earth-to-Sun unit vector in GCRF for TT Julian dates (tt1 + tt2), shape (..., 3)."""
    return rotate(mean_of_date_to_gcrf_matrix(tt1, tt2), sun_direction_of_date(tt1, tt2))


def in_shadow(r, sun_unit, radius: float = R_EARTH):
    """Cylindrical Earth shadow: True where position r (km) is in the shadow, for the Earth-to-Sun
    unit vector sun_unit (broadcast together)."""
    r = np.asarray(r, dtype=float)
    s = np.asarray(sun_unit, dtype=float)
    along = np.sum(r * s, axis=-1)
    perp = r - along[..., None] * s
    return (along < 0.0) & (np.sum(perp * perp, axis=-1) < radius * radius)


class AnchoredSun:
    """A sun model that agrees with a measured Earth-to-Sun unit vector s_ref at mission time t_ref:
    the analytic direction rotated by the one rotation taking its value at t_ref onto s_ref (so the
    sun keeps moving at the analytic rate). Callable: sun(t) -> (..., 3). Picklable."""

    def __init__(self, clock, t_ref: float, s_ref):
        self.clock = clock
        self.t_ref = float(t_ref)
        s_ref = np.asarray(s_ref, dtype=float)
        self.s_ref = s_ref / np.linalg.norm(s_ref)
        a = sun_direction(*clock.tt(np.array([self.t_ref])))[0]
        axis = np.cross(a, self.s_ref)
        sin_t = float(np.linalg.norm(axis))
        cos_t = float(np.dot(a, self.s_ref))
        if sin_t < 1e-15:
            if cos_t > 0:
                self.rot = np.eye(3)
            else:
                p = _any_perp(a)
                self.rot = -np.eye(3) + 2.0 * np.outer(p, p)
        else:
            k = axis / sin_t
            kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            self.rot = np.eye(3) + sin_t * kx + (1 - cos_t) * kx @ kx

    def __call__(self, t):
        return sun_direction(*self.clock.tt(t)) @ self.rot.T


def _any_perp(v):
    p = np.cross(v, [1.0, 0.0, 0.0])
    if np.linalg.norm(p) < 1e-6:
        p = np.cross(v, [0.0, 1.0, 0.0])
    return p / np.linalg.norm(p)
