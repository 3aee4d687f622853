"""TLE parsing: decoded fields agree with the sgp4 package's own parser; every refusal is a
TleError naming line, field and problem; mutated lines never raise anything else."""
import math
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sgp4.api import WGS72, Satrec

from msfi_core.astro.tle import TleError, checksum, parse_tle

ISS = ("1 25544U 98067A   21212.50000000  .00001264  00000-0  31595-4 0  9993",
       "2 25544  51.6437 184.2465 0001431 303.8130 176.8567 15.48786391295755")
VANGUARD = ("1 00005U 58002B   00179.78495062  .00000023  00000-0  28098-4 0  4753",
            "2 00005  34.2682 348.7242 1859667 331.7664  19.3264 10.82419157413667")


def agrees_with_sgp4(tle):
    sat = Satrec.twoline2rv(tle.line1, tle.line2, WGS72)
    assert sat.satnum_str.strip() == tle.catalog_number.lstrip("0").rjust(1, "0") or \
        int(sat.satnum) == int(tle.catalog_number) if tle.catalog_number.isdigit() else True
    assert math.isclose(math.degrees(sat.inclo), tle.inclination_deg, abs_tol=1e-9)
    assert math.isclose(math.degrees(sat.nodeo), tle.raan_deg, abs_tol=1e-9)
    assert math.isclose(sat.ecco, tle.eccentricity, abs_tol=1e-12)
    assert math.isclose(math.degrees(sat.argpo), tle.argp_deg, abs_tol=1e-9)
    assert math.isclose(math.degrees(sat.mo), tle.mean_anomaly_deg, abs_tol=1e-9)
    assert math.isclose(sat.no_kozai * 1440 / (2 * math.pi), tle.mean_motion_rev_day, rel_tol=1e-12)
    assert math.isclose(sat.bstar, tle.bstar, rel_tol=1e-12, abs_tol=1e-15)
    assert sat.epochyr % 100 == tle.epoch_year % 100
    assert math.isclose(sat.epochdays, tle.epoch_day, abs_tol=1e-9)


@pytest.mark.parametrize("lines", [ISS, VANGUARD], ids=["iss", "vanguard"])
def test_valid_tles_decode_like_sgp4(lines):
    tle = parse_tle(*lines)
    agrees_with_sgp4(tle)
    assert tle.epoch_year in (2021, 2000)


def test_trailing_newline_and_spaces_accepted():
    tle = parse_tle(ISS[0] + "  \r\n", ISS[1] + "\n")
    assert tle.catalog_number == "25544"


def set_col(line, col, text):
    return line[:col - 1] + text + line[col - 1 + len(text):]


def with_checksum(line):
    return line[:68] + str(checksum(line))


@pytest.mark.parametrize("line_no, col, text, field", [
    (1, 69, "0", "checksum"),
    (2, 69, "9", "checksum"),
    (1, 3, "2554X", "catalog number"),
    (1, 8, "X", "classification"),
    (1, 19, "2x", "epoch year"),
    (1, 21, "400.50000000", "epoch day"),
    (1, 34, " 00001264 ", "mean motion derivative"),
    (1, 54, " 3159X-4", "bstar"),
    (1, 63, "2", "ephemeris type"),
    (2, 9, "181.0000", "inclination"),
    (2, 9, " 5x.6437", "inclination"),
    (2, 18, "360.0000", "right ascension of ascending node"),
    (2, 27, "00014a1", "eccentricity"),
    (2, 53, "25.48786391", "mean motion"),
    (2, 17, "X", "separator"),
    (1, 1, "2", "line number"),
])
def test_each_bad_field_is_named(line_no, col, text, field):
    lines = list(ISS)
    bad = set_col(lines[line_no - 1], col, text)
    lines[line_no - 1] = bad if field == "checksum" else with_checksum(bad)
    with pytest.raises(TleError) as err:
        parse_tle(*lines)
    assert err.value.field == field
    assert err.value.line == line_no
    assert f"line {line_no}" in str(err.value) and repr(field) in str(err.value)


def test_catalog_numbers_must_agree():
    l2 = with_checksum(set_col(ISS[1], 3, "25545"))
    with pytest.raises(TleError) as err:
        parse_tle(ISS[0], l2)
    assert err.value.field == "catalog number" and "25544" in str(err.value) and "25545" in str(err.value)


def test_length_and_type():
    with pytest.raises(TleError, match="68 characters long"):
        parse_tle(ISS[0][:68], ISS[1])
    with pytest.raises(TleError, match="expected text"):
        parse_tle(None, ISS[1])


def test_sgp4_rejected_elements_are_a_tle_error():
    # mean motion so low that SGP4's initialisation fails (semi-latus rectum issues) or decays
    l2 = with_checksum(set_col(ISS[1], 27, "9999999"))   # e = 0.9999999
    with pytest.raises(TleError):
        parse_tle(ISS[0], l2)


PRINTABLE = string.ascii_letters + string.digits + " .+-"


@st.composite
def mutated(draw):
    which = draw(st.integers(0, 1))
    line = list(ISS[which])
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["replace", "delete", "insert"]))
        pos = draw(st.integers(0, len(line) - 1))
        ch = draw(st.sampled_from(PRINTABLE + "\t\x00é"))
        if kind == "replace":
            line[pos] = ch
        elif kind == "delete":
            del line[pos]
        else:
            line.insert(pos, ch)
    text = "".join(line)
    if draw(st.booleans()) and len(text) >= 68:
        text = text[:68] + str(checksum(text))          # often keep the checksum right
    lines = list(ISS)
    lines[which] = text
    return lines


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_tle_parses_correctly_or_is_refused(lines):
    try:
        tle = parse_tle(*lines)
    except TleError as err:
        assert err.line in (0, 1, 2) and err.field and err.problem
        return
    agrees_with_sgp4(tle)
    err, r, v = tle.satrec.sgp4(*tle.epoch_jd)
    assert err == 0 and np.all(np.isfinite(r))
