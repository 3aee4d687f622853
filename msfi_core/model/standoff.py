"""The flyby's aim point: the servicer flies past each target at a point offset from it by
the standoff, not through its centre.

The offset is radial, on the sunlit side: standoff x r/|r| of the target when the sun is above the
target's local horizontal (s . r >= 0), else standoff x -r/|r|. Why (docs/MODEL-DECISIONS.md):

- the aim point stays on the line from the Earth's centre through the target, which at a flyby
  candidate lies in the servicer's orbit plane (the target is crossing it): the search's geometry,
  its flight-direction angles and the IC repair's closed-form sets are the same as at the target;
- both orbits are near-circular and the flyby's flight direction is within the repair's 75-105
  degrees of the local vertical, so the offset is nearly perpendicular to the relative velocity:
  the straight-line closest approach is standoff x sqrt(1 - (r_hat . d_hat)^2), the standoff to a
  few per cent (the constraint table's ``flyby_distance`` holds it outside the keep-out);
- on the sun's side of the local horizontal the servicer looks at the target's lit face (the phase
  angle at closest approach, between target->sun and target->servicer, is at most 90 degrees).

Standoff 0 gives the target's own position (the paper's model), bit for bit.

Where the flyby velocity is known (the J2 correction starts from the search's plan), the offset is
turned across the relative velocity (:func:`across_offset`): the sunlit radial direction less its
component along the relative velocity, scaled to the standoff. The straight-line closest approach is
then the standoff itself, not standoff x sqrt(1 - (r_hat . d_hat)^2), which on near-coplanar shells
fell to 0.69 of it (bench/safety.py part (b)). The turned point leaves the servicer's plane by at most
the standoff: the correction's goal moves by that much, a few km against the tens of km J2 moves it.
"""
from __future__ import annotations

import numpy as np


def aim_offset(r_target, sun, standoff_km: float) -> np.ndarray:
    """The aim point minus the target's position (km), for positions r_target (..., 3) and
    Earth-to-Sun unit vectors sun (..., 3)."""
    r = np.asarray(r_target, dtype=float)
    if standoff_km == 0.0:
        return np.zeros_like(r)
    n = np.linalg.norm(r, axis=-1, keepdims=True)
    up = np.divide(r, n, out=np.zeros_like(r), where=n > 0.0)           # (padding rows of zeros stay 0)
    side = np.where(np.sum(np.asarray(sun, dtype=float) * up, axis=-1, keepdims=True) >= 0.0, 1.0, -1.0)
    return standoff_km * side * up


def aim_point(r_target, sun, standoff_km: float) -> np.ndarray:
    """Where the servicer flies by the target (km): r_target + aim_offset (r_target itself at 0)."""
    r = np.asarray(r_target, dtype=float)
    return r if standoff_km == 0.0 else r + aim_offset(r, sun, standoff_km)


#: below this sine of the angle between the radial direction and the relative velocity the across
#: offset is not turned (a near-radial pass: the radial offset is kept, and its pass is shorter)
ACROSS_MIN_SINE = 0.2


def across_offset(r_target, sun, standoff_km: float, v_rel) -> np.ndarray:
    """The aim point minus the target's position (km) for a flyby of relative velocity v_rel (km/s,
    servicer minus target): aim_offset's sunlit radial direction less its component along v_rel,
    of length standoff_km; aim_offset itself at standoff 0, at v_rel 0 or within asin(ACROSS_MIN_SINE)
    of the radial direction."""
    radial = aim_offset(r_target, sun, standoff_km)
    w = np.asarray(v_rel, dtype=float)
    wn = float(np.linalg.norm(w))
    if standoff_km == 0.0 or wn == 0.0:
        return radial
    d = w / wn
    u = radial / standoff_km
    across = u - float(np.dot(u, d)) * d
    size = float(np.linalg.norm(across))
    return radial if size < ACROSS_MIN_SINE else standoff_km * across / size


def phase_angle_deg(offset, sun) -> float:
    """The angle (deg) between target->sun and target->servicer at a flyby (offset: servicer minus
    target); NaN at the target's centre."""
    d = np.asarray(offset, dtype=float)
    n = float(np.linalg.norm(d))
    if n == 0.0:
        return float("nan")
    return float(np.degrees(np.arccos(np.clip(np.dot(d / n, sun), -1.0, 1.0))))
