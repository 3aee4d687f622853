"""The high-fidelity force model, through brahe (a maintained astrodynamics library, Rust core):
EGM2008 gravity to a set degree and order (default 20 x 20), Harris-Priester drag, solar radiation
pressure with a conical Earth shadow, and the Sun and Moon as third bodies.

Everything it needs is in brahe's wheel, so nothing is fetched at run time: the EGM2008
coefficients, the Earth orientation parameters (brahe's packaged IERS file, read once per process)
and the Sun and Moon from brahe's analytic ephemerides (``EphemerisSource.LowPrecision``: its JPL
kernels would be downloaded). Harris-Priester needs no space-weather data. It leaves out: Earth and
ocean tides, relativity, the planets, a time-varying atmosphere (solar flux, geomagnetic activity),
attitude-dependent areas.

States cross this interface in msfi_core's units (km, km/s, GCRF, seconds after the mission epoch
in SI seconds); brahe works in m. Its ECI frame is GCRF (IAU 2006/2000A with the packaged EOP); its
J2-only field flies within metres a day of astro/j2.py's (test/core/test_full.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_READY = False


def _brahe():
    """brahe, its EOP loaded once (from the file the package ships)."""
    global _READY
    import brahe as bh
    if not _READY:
        bh.initialize_eop()
        _READY = True
    return bh


@dataclass(frozen=True)
class Spacecraft:
    """The servicer's physical parameters: mass (kg), drag area (m^2), drag coefficient, SRP area
    (m^2), reflectivity coefficient. ``check()`` names the bad one."""
    mass_kg: float
    drag_area_m2: float = 2.0
    cd: float = 2.2
    srp_area_m2: float = 2.0
    cr: float = 1.3

    def check(self) -> "Spacecraft":
        for key, value, low in (("mass_kg", self.mass_kg, 0.0), ("drag_area_m2", self.drag_area_m2, 0.0),
                                ("cd", self.cd, 0.0), ("srp_area_m2", self.srp_area_m2, 0.0), ("cr", self.cr, 0.0)):
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"servicer.{key} must be a finite number, got {value!r}")
            positive = key in ("mass_kg", "cd")
            if value < low or (positive and value <= low):
                raise ValueError(f"servicer.{key} must be {'> 0' if positive else '>= 0'}, got {value!r}")
        return self

    def params(self) -> np.ndarray:
        return np.array([self.mass_kg, self.drag_area_m2, self.cd, self.srp_area_m2, self.cr], float)


@dataclass(frozen=True)
class ForceModel:
    """Which forces act: gravity to (degree, order), and drag, SRP and the Sun and Moon on or off;
    ``zonal_j2`` replaces the gravity field by brahe's J2-only one (the cross-check of astro/j2.py)."""
    degree: int = 20
    order: int = 20
    drag: bool = True
    srp: bool = True
    third_body: bool = True
    zonal_j2: bool = False

    def config(self):
        bh = _brahe()
        p = bh.ParameterSource
        gravity = (bh.GravityConfiguration.earth_zonal(bh.ZonalHarmonicsDegree.J2) if self.zonal_j2 else
                   bh.GravityConfiguration.spherical_harmonic(int(self.degree), int(self.order)))
        drag = (bh.DragConfiguration(bh.AtmosphericModel.HARRIS_PRIESTER, p.parameter_index(1), p.parameter_index(2))
                if self.drag else None)
        srp = (bh.SolarRadiationPressureConfiguration(area=p.parameter_index(3), cr=p.parameter_index(4),
                                                      eclipse_model=bh.EclipseModel.CONICAL) if self.srp else None)
        third = ([bh.ThirdBodyConfiguration(b, bh.EphemerisSource.LowPrecision) for b in (bh.ThirdBody.SUN,
                                                                                          bh.ThirdBody.MOON)]
                 if self.third_body else None)
        return bh.ForceModelConfig(gravity=gravity, drag=drag, srp=srp, third_body=third, mass=p.parameter_index(0))


#: the integrators (method, absolute tolerance in m, relative): the correction's, and, independent of
#: it, the truth's. Measured on a day of a 600 km SSO orbit in the 20 x 20 model: RKF78 at these
#: tolerances 0.53 s and 10 m from RKF78 at 1e-10 / 1e-13; DP54 at these 3.8 s and 0.03 m from it
CORRECTION = ("RKF78", 1e-6, 1e-10)
TRUTH = ("DP54", 1e-9, 1e-12)


class Flight:
    """Arcs flown in one force model from one mission epoch: ``fly(t0, y0, t_end, impulses)``."""

    def __init__(self, epoch_iso: str, craft: Spacecraft, model: ForceModel = ForceModel(), truth: bool = False):
        bh = _brahe()
        self.epoch = bh.Epoch.from_string(epoch_iso)           # ISO 8601 UTC
        self.craft, self.model = craft.check(), model
        self._force = model.config()
        method, abs_tol, rel_tol = TRUTH if truth else CORRECTION
        self._prop_config = (bh.NumericalPropagationConfig.with_method(getattr(bh.IntegrationMethod, method))
                             .with_abs_tol(abs_tol).with_rel_tol(rel_tol))
        self._params = craft.params()

    def _arc(self, t0: float, y0_km, t1: float) -> np.ndarray:
        bh = _brahe()
        y = np.asarray(y0_km, float) * 1000.0
        if t1 == t0:
            return y / 1000.0
        prop = bh.NumericalOrbitPropagator(self.epoch + float(t0), y, self._prop_config, self._force, self._params)
        prop.propagate_to(self.epoch + float(t1))
        return np.asarray(prop.current_state(), float) / 1000.0

    def fly(self, t0: float, y0_km, t_end: float, impulses=()) -> np.ndarray:
        """The state (km, km/s) at t_end of the servicer that is at y0 at t0 and gets each impulse
        (t, dv km/s) of `impulses` (in time order, t0 <= t <= t_end) at its time."""
        y, t = np.asarray(y0_km, float).copy(), float(t0)
        for ti, dv in impulses:
            y = self._arc(t, y, float(ti))
            y[3:] += np.asarray(dv, float)
            t = float(ti)
        return self._arc(t, y, float(t_end))
