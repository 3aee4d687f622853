"""SGP4 targets through the project's path, against the sgp4 package's verification vectors;
TEME -> GCRF against astropy's TEME -> GCRS; LVLH helpers."""
import os

import erfa
import numpy as np
import pytest
import sgp4
from astropy.utils import iers
from sgp4.api import WGS72, Satrec

from msfi_core.astro.frames import flight_direction_angle, lvlh_basis, lvlh_components, teme_to_gcrf_matrix
from msfi_core.astro.targets import TleTarget
from msfi_core.astro.timescales import MissionClock
from msfi_core.astro.tle import TleError, checksum, parse_tle

iers.conf.auto_download = False
DATA = os.path.dirname(sgp4.__file__)


def verification_cases():
    lines = [l.rstrip("\n") for l in open(os.path.join(DATA, "SGP4-VER.TLE")) if l[:2] in ("1 ", "2 ")]
    tles = {}
    for a, b in zip(lines[::2], lines[1::2]):
        tles[a[2:7].strip().lstrip("0")] = (a[:69], b[:69])
    blocks, current = {}, None
    for line in open(os.path.join(DATA, "tcppver.out")):
        parts = line.split()
        if len(parts) == 2 and parts[1] == "xx":
            current = parts[0].lstrip("0")
            blocks[current] = []
        elif parts and current:
            blocks[current].append([float(x) for x in parts[:7]])
    return tles, blocks


def test_against_sgp4_verification_vectors():
    tles, blocks = verification_cases()
    compared = skipped_leap = refused = 0
    for satnum, rows in blocks.items():
        l1, l2 = tles[satnum]
        if satnum in ("33333", "33334", "33335"):
            # synthetic cases whose checksums are wrong in the file itself
            with pytest.raises(TleError, match="checksum"):
                parse_tle(l1, l2)
            l1 = l1[:68] + str(checksum(l1))
            l2 = l2[:68] + str(checksum(l2))
        if Satrec.twoline2rv(l1, l2, WGS72).error != 0:
            # a case sgp4 itself flags at initialisation (33334: perturbed eccentricity): refused
            with pytest.raises(TleError) as err:
                parse_tle(l1, l2)
            assert err.value.field == "elements"
            refused += 1
            continue
        tle = parse_tle(l1, l2)
        clock = MissionClock.from_utc_jd(*tle.epoch_jd)
        target = TleTarget(satnum, satnum, tle, clock)
        rows = np.array(rows)
        t = rows[:, 0] * 60.0
        # tsince counts UTC-day minutes; mission time counts SI seconds: compare where no leap
        # second lies between the epoch and the row
        dat0 = erfa.dat(*erfa.jd2cal(*tle.epoch_jd))
        same = np.array([erfa.dat(*erfa.jd2cal(tle.epoch_jd[0], tle.epoch_jd[1] + m / 1440.0)) == dat0
                         for m in rows[:, 0]])
        skipped_leap += int((~same).sum())
        r, v = target.teme_states(t[same])
        assert np.all(np.isfinite(r)), f"{satnum}: SGP4 failed where the reference has values"
        assert np.abs(r - rows[same, 1:4]).max() < 1e-5, satnum      # 1 cm; the file prints 1e-8 km
        assert np.abs(v - rows[same, 4:7]).max() < 1e-8, satnum
        compared += int(same.sum())
    assert compared > 500 and skipped_leap < 0.2 * compared
    assert refused == 1


def test_teme_to_gcrf_within_1_arcsec_of_astropy():
    import astropy.units as u
    from astropy.coordinates import GCRS, TEME, CartesianRepresentation
    from astropy.time import Time

    rng = np.random.default_rng(4)
    times = Time("2000-01-01T00:00:00", scale="utc") + rng.uniform(0, 30 * 365.25, 12) * u.day
    worst = 0.0
    for t in times:
        vecs = rng.normal(size=(5, 3)) * 7000.0
        m = teme_to_gcrf_matrix(t.tt.jd1, t.tt.jd2)
        mine = vecs @ m.T
        ref = TEME(CartesianRepresentation(vecs.T * u.km), obstime=t).transform_to(GCRS(obstime=t))
        ref = ref.cartesian.xyz.to(u.km).value.T
        cosang = np.sum(mine * ref, 1) / np.linalg.norm(mine, axis=1) / np.linalg.norm(ref, axis=1)
        worst = max(worst, np.degrees(np.arccos(np.clip(cosang, -1, 1))).max() * 3600.0)
    assert worst < 1.0, f"{worst:.3f} arcsec"


def test_teme_gcrf_rotation_is_not_negligible_in_2021():
    # MODEL.md: about 0.3 deg in 2021 -> tens of km at LEO radius
    m = teme_to_gcrf_matrix(2459427.5, 0.3)
    angle = np.degrees(np.arccos((np.trace(m) - 1) / 2))
    assert 0.25 < angle < 0.35


def test_lvlh_frame_and_flight_direction_angle():
    r = np.array([7000.0, 100.0, -50.0])
    normal = np.array([0.1, -0.2, 0.97])
    normal /= np.linalg.norm(normal)
    x, y, z = lvlh_basis(r, normal)
    basis = np.array([x, y, z])
    assert np.allclose(basis @ basis.T, np.eye(3), atol=1e-14)
    assert np.allclose(np.cross(x, y), z) and np.allclose(x, r / np.linalg.norm(r))
    for gamma in (0.0, 0.4, np.pi / 2, 2.5, np.pi):
        v = 7.5 * (np.cos(gamma) * x + np.sin(gamma) * y)
        assert np.isclose(flight_direction_angle(r, v, normal), gamma, atol=1e-12)
        assert np.allclose(lvlh_components(v, r, normal), [7.5 * np.cos(gamma), 7.5 * np.sin(gamma), 0], atol=1e-12)
