"""Two-line element sets: strict parsing and validation, then SGP4 initialisation.

``parse_tle(line1, line2)`` checks every field of the standard format (columns as in the
Space-Track / CelesTrak definition), the checksums and that both lines name the same satellite.
Any problem raises :class:`TleError`, a ``ValueError`` that names the line, the field (with its
columns) and the problem, e.g.::

    TLE line 2, field 'inclination' (columns 9-16): '1x1.6437' is not a decimal number

Nothing else is raised for bad text: a TLE either parses completely or is refused.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from sgp4.api import WGS72, Satrec

from msfi_core.astro.constants import MU_EARTH

LINE_LENGTH = 69


class TleError(ValueError):
    """A TLE refused: ``line`` (1 or 2, 0 for the pair), ``field`` and ``problem``."""

    def __init__(self, line: int, field_name: str, problem: str, columns: str = ""):
        self.line = line
        self.field = field_name
        self.problem = problem
        cols = f" (columns {columns})" if columns else ""
        where = f"TLE line {line}" if line else "TLE"
        super().__init__(f"{where}, field {field_name!r}{cols}: {problem}")


@dataclass(frozen=True)
class Tle:
    """A validated TLE with its decoded fields (angles in degrees, as written)."""

    line1: str
    line2: str
    catalog_number: str
    classification: str
    international_designator: str
    epoch_year: int                 # four digits
    epoch_day: float                # day of year, 1-based, with fraction
    ndot: float                     # rev/day^2 / 2, as written
    nddot: float                    # rev/day^3 / 6
    bstar: float                    # 1/earth radii
    element_set: int
    inclination_deg: float
    raan_deg: float
    eccentricity: float
    argp_deg: float
    mean_anomaly_deg: float
    mean_motion_rev_day: float
    revolution_number: int
    satrec: Satrec = field(repr=False, compare=False, default=None)

    @property
    def epoch_jd(self) -> tuple[float, float]:
        """Epoch as a two-part UTC Julian date (as the sgp4 package computes it)."""
        return self.satrec.jdsatepoch, self.satrec.jdsatepochF


def checksum(line: str) -> int:
    """TLE checksum of the first 68 columns: digits count their value, '-' counts 1."""
    total = 0
    for ch in line[:68]:
        if ch.isdigit():
            total += int(ch)
        elif ch == "-":
            total += 1
    return total % 10


_CATNUM = re.compile(r"^(?:[0-9]{5}|[A-HJ-NP-Z][0-9]{4}| {1,4}[0-9]{1,4})$")
_DECIMAL = re.compile(r"^ *[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)$")
_IMPLIED = re.compile(r"^([ +-])([0-9]{5})([+-])([0-9])$")          # ' 31595-4' = 0.31595e-4
_INT = re.compile(r"^ *[0-9]+$")


def _slice(line: str, a: int, b: int) -> str:
    """Columns a..b (1-based, inclusive)."""
    return line[a - 1:b]


def _decimal(line_no, line, name, a, b, lo=None, hi=None, hi_open=False):
    text = _slice(line, a, b)
    if not _DECIMAL.match(text):
        raise TleError(line_no, name, f"{text!r} is not a decimal number", f"{a}-{b}")
    value = float(text)
    if lo is not None and value < lo or hi is not None and (value >= hi if hi_open else value > hi):
        bound = f"[{lo}, {hi})" if hi_open else f"[{lo}, {hi}]"
        raise TleError(line_no, name, f"{value} is outside {bound}", f"{a}-{b}")
    return value


def _implied(line_no, line, name, a, b):
    text = _slice(line, a, b)
    m = _IMPLIED.match(text)
    if not m:
        raise TleError(line_no, name, f"{text!r} is not in the form ' 12345-6' (assumed decimal point)", f"{a}-{b}")
    sign = -1.0 if m.group(1) == "-" else 1.0
    exp = int(m.group(4)) * (-1 if m.group(3) == "-" else 1)
    return sign * float("0." + m.group(2)) * 10.0 ** exp


def _integer(line_no, line, name, a, b, allow_blank=False):
    text = _slice(line, a, b)
    if allow_blank and not text.strip():
        return 0
    if not _INT.match(text):
        raise TleError(line_no, name, f"{text!r} is not a whole number", f"{a}-{b}")
    return int(text)


def _blank(line_no, line, cols):
    for c in cols:
        if line[c - 1] != " ":
            raise TleError(line_no, "separator", f"column {c} must be blank, found {line[c - 1]!r}", str(c))


def _clean(line, line_no) -> str:
    if not isinstance(line, str):
        raise TleError(line_no, "line", f"expected text, got {type(line).__name__}")
    line = line.rstrip("\r\n").rstrip(" ")
    if not line.isascii() or not line.isprintable():
        raise TleError(line_no, "line", "contains characters other than printable ASCII")
    if len(line) != LINE_LENGTH:
        raise TleError(line_no, "line", f"is {len(line)} characters long, expected {LINE_LENGTH}")
    if line[0] != str(line_no):
        raise TleError(line_no, "line number", f"starts with {line[0]!r}, expected '{line_no}'", "1")
    if not line[68].isdigit():
        raise TleError(line_no, "checksum", f"{line[68]!r} is not a digit", "69")
    expected = checksum(line)
    if int(line[68]) != expected:
        raise TleError(line_no, "checksum", f"is {line[68]}, the line sums to {expected}", "69")
    return line


def _catalog(line_no, line):
    text = _slice(line, 3, 7)
    if not _CATNUM.match(text):
        raise TleError(line_no, "catalog number", f"{text!r} is not a 5-digit or Alpha-5 catalogue number", "3-7")
    return text.strip()


def parse_tle(line1: str, line2: str) -> Tle:
    """Validate and decode a TLE; raises TleError naming the line, field and problem."""
    l1 = _clean(line1, 1)
    l2 = _clean(line2, 2)

    _blank(1, l1, (2, 9, 18, 33, 44, 53, 62, 64))
    cat1 = _catalog(1, l1)
    classification = l1[7]
    if classification not in "UCS":
        raise TleError(1, "classification", f"{classification!r} is not U, C or S", "8")
    designator = _slice(l1, 10, 17)
    if not re.match(r"^(?:[0-9]{2}[0-9 ]{3}[A-Z ]{3}| {8})$", designator):
        raise TleError(1, "international designator", f"{designator!r} is not of the form '98067A  '", "10-17")
    if not re.match(r"^[0-9]{2}$", _slice(l1, 19, 20)):
        raise TleError(1, "epoch year", f"{_slice(l1, 19, 20)!r} is not two digits", "19-20")
    year2 = int(_slice(l1, 19, 20))
    year = 2000 + year2 if year2 < 57 else 1900 + year2
    day_text = _slice(l1, 21, 32)
    if not re.match(r"^[0-9 ]{3}\.[0-9]{8}$", day_text):
        raise TleError(1, "epoch day", f"{day_text!r} is not of the form 'DDD.DDDDDDDD'", "21-32")
    day = float(day_text)
    leap = year % 4 == 0 and (year % 100 != 0 or year % 400 == 0)
    if not 1.0 <= day < (367.0 if leap else 366.0):
        raise TleError(1, "epoch day", f"{day} is not a day of {year}", "21-32")
    ndot_text = _slice(l1, 34, 43)
    if not re.match(r"^[ +-]\.[0-9]{8}$", ndot_text):
        raise TleError(1, "mean motion derivative", f"{ndot_text!r} is not of the form ' .00001264'", "34-43")
    ndot = float(ndot_text)
    nddot = _implied(1, l1, "mean motion second derivative", 45, 52)
    bstar = _implied(1, l1, "bstar", 54, 61)
    eph = l1[62]
    if eph not in "0 ":
        raise TleError(1, "ephemeris type", f"{eph!r} is not 0 (SGP4 elements)", "63")
    element_set = _integer(1, l1, "element set number", 65, 68, allow_blank=True)

    _blank(2, l2, (2, 8, 17, 26, 34, 43, 52))
    cat2 = _catalog(2, l2)
    inc = _decimal(2, l2, "inclination", 9, 16, 0.0, 180.0)
    raan = _decimal(2, l2, "right ascension of ascending node", 18, 25, 0.0, 360.0, hi_open=True)
    ecc_text = _slice(l2, 27, 33)
    if not re.match(r"^[0-9]{7}$", ecc_text):
        raise TleError(2, "eccentricity", f"{ecc_text!r} is not 7 digits (assumed leading decimal point)", "27-33")
    ecc = float("0." + ecc_text)
    argp = _decimal(2, l2, "argument of perigee", 35, 42, 0.0, 360.0, hi_open=True)
    mean_anom = _decimal(2, l2, "mean anomaly", 44, 51, 0.0, 360.0, hi_open=True)
    mm_text = _slice(l2, 53, 63)
    if not re.match(r"^[ 0-9][0-9]\.[0-9]{8}$", mm_text):
        raise TleError(2, "mean motion", f"{mm_text!r} is not of the form '15.48786391'", "53-63")
    mean_motion = float(mm_text)
    if not 0.0 < mean_motion < 20.0:
        raise TleError(2, "mean motion", f"{mean_motion} rev/day is outside (0, 20)", "53-63")
    rev = _integer(2, l2, "revolution number", 64, 68, allow_blank=True)

    if cat1 != cat2:
        raise TleError(0, "catalog number", f"line 1 names {cat1!r}, line 2 names {cat2!r}", "3-7")

    satrec = Satrec.twoline2rv(l1, l2, WGS72)
    if satrec.error != 0:
        raise TleError(2, "elements", f"SGP4 cannot initialise these elements (sgp4 error {satrec.error})")
    return Tle(l1, l2, cat1, classification, designator.strip(), year, day, ndot, nddot, bstar, element_set,
               inc, raan, ecc, argp, mean_anom, mean_motion, rev, satrec)


def elements_to_tle(satnum: int, name: str, elements: dict, epoch_iso: str) -> tuple[str, str]:
    """A TLE whose SGP4 mean elements at the epoch are the given classical elements (an optional
    ``bstar`` key, 1/earth radii, sets the drag term; default 0)."""
    from sgp4.exporter import export_tle

    from msfi_core.astro.timescales import MissionClock

    clock = MissionClock.from_iso(epoch_iso)
    u1, u2 = clock.utc(0.0)
    a = elements["a_km"]
    e = elements["e"]
    nu = math.radians(elements["nu_deg"])
    ecc_anom = 2 * math.atan2(math.sqrt(1 - e) * math.sin(nu / 2), math.sqrt(1 + e) * math.cos(nu / 2))
    mean_anom = (ecc_anom - e * math.sin(ecc_anom)) % (2 * math.pi)
    n_rad_min = math.sqrt(MU_EARTH / a ** 3) * 60.0
    sat = Satrec()
    sat.sgp4init(WGS72, "i", satnum, (float(u1) - 2433281.5) + float(u2), float(elements.get("bstar", 0.0)),
                 0.0, 0.0, e,
                 math.radians(elements["argp_deg"]) % (2 * math.pi), math.radians(elements["i_deg"]),
                 mean_anom, n_rad_min, math.radians(elements["raan_deg"]) % (2 * math.pi))
    sat.classification = "U"
    sat.intldesg = "21001A"
    return export_tle(sat)
