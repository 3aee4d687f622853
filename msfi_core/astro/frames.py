"""Reference frames: TEME (SGP4's output) to GCRF, and the servicer's LVLH frame.

TEME to GCRF, following the definition of TEME through the IAU 1976 precession and IAU 1980
nutation (Vallado et al., "Revisiting Spacetrack Report #3", 2006):

    r_TOD  = R3(-Eq_eq) r_TEME            (equation of the equinoxes, IAU 1994, kinematic terms)
    r_J2000 = (N P)^T r_TOD                (IAU 1976 precession, IAU 1980 nutation)
    r_GCRF = B^T r_J2000                   (frame bias, IAU 2000, ~20 mas)

The matrices come from ERFA (``pnm80``, ``eqeq94``, ``bp00``); arrays of dates are handled at once.
The slow rotation of TEME itself (~1e-11 rad/s) is neglected for velocities (< 1e-7 m/s).
"""
from __future__ import annotations

import erfa
import numpy as np


def _rot3(angle):
    """Frame rotation about z by angle (passive, as ERFA's rz): shape (..., 3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, s, z], -1), np.stack([-s, c, z], -1), np.stack([z, z, o], -1)], -2)


def teme_to_gcrf_matrix(tt1, tt2):
    """Rotation matrices M with r_GCRF = M r_TEME, for TT Julian dates (tt1 + tt2), shape (..., 3, 3)."""
    tt1 = np.asarray(tt1, dtype=float)
    tt2 = np.asarray(tt2, dtype=float)
    npm = erfa.pnm80(tt1, tt2)                     # J2000 mean -> true of date
    eqeq = erfa.eqeq94(tt1, tt2)
    rb, _, _ = erfa.bp00(tt1, tt2)                  # frame bias GCRS -> J2000 mean
    tod_from_teme = _rot3(-eqeq)
    j2000_from_tod = np.swapaxes(npm, -1, -2)
    gcrf_from_j2000 = np.swapaxes(rb, -1, -2)
    return gcrf_from_j2000 @ j2000_from_tod @ tod_from_teme


def mean_of_date_to_gcrf_matrix(tt1, tt2):
    """Rotation matrices M with r_GCRF = M r_MOD (mean equator and equinox of date, IAU 1976)."""
    rp = erfa.pmat76(np.asarray(tt1, dtype=float), np.asarray(tt2, dtype=float))
    rb, _, _ = erfa.bp00(tt1, tt2)
    return np.swapaxes(rb, -1, -2) @ np.swapaxes(rp, -1, -2)


def rotate(matrix, vec):
    """Apply (..., 3, 3) matrices to (..., 3) vectors."""
    return np.einsum("...ij,...j->...i", matrix, vec)


def unit(vec):
    vec = np.asarray(vec, dtype=float)
    return vec / np.linalg.norm(vec, axis=-1, keepdims=True)


def lvlh_basis(r, normal):
    """LVLH unit vectors at position r on an orbit of unit normal `normal` (MODEL.md):
    x radial (r/|r|), z the orbit normal (made exactly perpendicular to x), y = z x x (along-track).
    Returns (x, y, z), each (..., 3)."""
    x = unit(r)
    n = np.asarray(normal, dtype=float)
    z = n - np.sum(n * x, axis=-1, keepdims=True) * x
    z = unit(z)
    y = np.cross(z, x)
    return x, y, z


def flight_direction_angle(r, v, normal):
    """Angle gamma (rad, 0..pi) from the radial direction to the in-plane velocity, measured toward
    the along-track direction of the orbit of unit normal `normal`. Motion against the normal's
    sense gives gamma outside [0, pi] folded by atan2, so check ``v . y > 0`` where it matters."""
    x, y, _ = lvlh_basis(r, normal)
    return np.arctan2(np.sum(v * y, axis=-1), np.sum(v * x, axis=-1))


def lvlh_components(vec, r, normal):
    """Components (..., 3) of vec in the LVLH frame at r."""
    x, y, z = lvlh_basis(r, normal)
    return np.stack([np.sum(vec * x, -1), np.sum(vec * y, -1), np.sum(vec * z, -1)], -1)
