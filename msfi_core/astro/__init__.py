"""Astrodynamics without the mission: two-body propagation (kepler), Lambert's problem (lambert),
the Sun and Earth shadow (sun), frames (frames), TLEs and SGP4 (tle, targets), time scales
(timescales), plane crossings of a target (crossings), and the physical constants (constants)."""
