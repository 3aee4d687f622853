"""The Sun's direction and the Earth's shadow.

Sun: the Astronomical Almanac's low-precision solar coordinates (good to ~0.01 deg from 1950 to
2050), which are referred to the mean equator and equinox of date, rotated to GCRF with the IAU 1976
precession (0.3-0.7 deg between 2021 and 2027: as large as the margins the optimiser lives on).
Shadow: the cylindrical model: a point is in shadow when it is behind the Earth (r . s < 0) and
within one Earth radius of the Earth-Sun line.
"""
from __future__ import annotations

import numpy as np

from .constants import R_EARTH
from .frames import mean_of_date_to_gcrf_matrix, rotate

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
