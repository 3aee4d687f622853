"""Physical constants of the model (docs/spec/MODEL.md). Units: km, s, kg."""

MU_EARTH = 398600.4418          #: km^3/s^2, Earth's gravitational parameter
R_EARTH = 6378.137              #: km, Earth's equatorial radius (WGS-84)
G0 = 9.80665                    #: m/s^2, standard gravity (propellant formula; a parameter of the problem)
SECONDS_PER_DAY = 86400.0
