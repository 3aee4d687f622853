"""Seeded TLE catalogues in many regimes, for bench/catalogues.py and the tests (none is committed:
each is made again from its seed).

``catalogue(k)`` is catalogue k of :data:`REGIMES` (k = 0, 1, ...): a scenario dict in the format of
docs/spec/FORMATS.md, a servicer on a circular orbit and 4-12 TLE targets around it. What varies,
drawn from ``numpy.random.default_rng(1000 + k)``:

- the regime (inclination family and altitude band of REGIMES[k]), so that the set spans 0 to 98 deg
  of inclination and 400 to 1,200 km of altitude;
- the servicer's plane near the targets' (their RAAN within a few degrees of its own) or far (tens
  of degrees, where a lit crossing within the relative-speed bound is rarer);
- the targets' inclination and altitude around the regime's, eccentricity 0 to 0.01, B* 0 to 6e-4,
  random argument of perigee and anomaly;
- the epoch, anywhere from 2019 to 2026 (so the sun's direction against the planes varies).

Catalogues whose REGIMES row says ``impossible`` add one target that no flyby can visit under the
default bounds: a retrograde one (inclination 180 - i, node opposite), whose relative speed at any
crossing of the servicer's plane is far above 10.5 km/s.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from msfi_core.astro.constants import R_EARTH  # noqa: E402
from msfi_core.astro.tle import elements_to_tle  # noqa: E402

#: name, inclination (deg) of the family, altitude band (km), targets, servicer plane near/far, impossible
REGIMES = (
    ("equatorial 600", 3.0, (550, 650), 6, "near", False),
    ("low 28 deg 400", 28.5, (400, 460), 8, "near", False),
    ("ISS-like 420", 51.6, (410, 440), 7, "near", False),
    ("53 deg shell 550", 53.0, (540, 560), 6, "near", False),
    ("53 deg shell far", 53.0, (540, 560), 6, "far", False),
    ("mixed 40-60", 50.0, (500, 900), 9, "far", False),
    ("70 deg 1100", 70.0, (1050, 1150), 5, "near", False),
    ("polar 800", 89.5, (780, 820), 8, "near", False),
    ("polar far", 89.5, (700, 900), 6, "far", False),
    ("SSO 8", 97.8, (650, 750), 8, "near", False),
    ("SSO 10", 98.2, (700, 800), 10, "near", False),
    ("SSO 12 spread", 98.0, (500, 900), 12, "far", False),
    ("SSO 4", 97.5, (560, 600), 4, "near", False),
    ("high 1200", 65.0, (1100, 1200), 6, "near", False),
    ("Starlink-like 12", 53.2, (540, 570), 12, "near", False),
    ("Iridium-like", 86.4, (770, 790), 7, "near", False),
    ("low 10 deg 800", 10.0, (700, 900), 5, "far", False),
    ("mid 45 deg 1000", 45.0, (950, 1050), 8, "near", False),
    ("SSO low 450", 97.2, (430, 470), 6, "near", False),
    ("80 deg 700", 80.0, (650, 750), 9, "far", False),
    ("53 deg + retrograde", 53.0, (540, 560), 5, "near", True),
    ("SSO + retrograde", 97.8, (650, 750), 6, "near", True),
    ("equatorial + retrograde", 5.0, (600, 700), 4, "near", True),
)


def catalogue(k: int) -> dict:
    """Catalogue k of REGIMES as a scenario dict (module docstring)."""
    name, inc, (alt_lo, alt_hi), count, plane, impossible = REGIMES[k]
    rng = np.random.default_rng(1000 + k)
    year = int(rng.integers(2019, 2027))
    day = int(rng.integers(1, 366))
    hour = int(rng.integers(0, 24))
    month_day = np.datetime64(f"{year}-01-01") + np.timedelta64(day - 1, "D")
    epoch = f"{month_day}T{hour:02d}:00:00Z"
    alt_s = float(rng.uniform(alt_lo, alt_hi))
    raan_s = float(rng.uniform(0.0, 360.0))
    spread = 8.0 if plane == "near" else 40.0
    servicer = {"a_km": round(R_EARTH + alt_s, 2), "e": 0.0, "i_deg": inc, "raan_deg": round(raan_s, 2),
                "argp_deg": 0.0, "nu_deg": round(float(rng.uniform(0.0, 360.0)), 2)}
    targets = []
    for j in range(count):
        el = {"a_km": round(R_EARTH + float(rng.uniform(alt_lo, alt_hi)), 2),
              "e": round(float(rng.uniform(0.0, 0.01)), 5),
              "i_deg": round(float(np.clip(inc + rng.uniform(-1.5, 1.5), 0.1, 179.0)), 3),
              "raan_deg": round(float((raan_s + rng.uniform(-spread, spread)) % 360.0), 3),
              "argp_deg": round(float(rng.uniform(0.0, 360.0)), 3),
              "nu_deg": round(float(rng.uniform(0.0, 360.0)), 3),
              "bstar": round(float(rng.uniform(0.0, 6e-4)), 7)}
        targets.append((f"C{k:02d}-{j + 1:02d}", f"{name} target {j + 1}", el))
    if impossible:
        el = {"a_km": round(R_EARTH + alt_s, 2), "e": 0.0, "i_deg": round(180.0 - inc, 3),
              "raan_deg": round((raan_s + 180.0 + 10.0) % 360.0, 3), "argp_deg": 0.0,
              "nu_deg": round(float(rng.uniform(0.0, 360.0)), 3), "bstar": 0.0}
        targets.append((f"C{k:02d}-RETRO", f"{name}: retrograde target", el))
    return {
        "name": f"catalogue {k}: {name}",
        "source": "bench/catalogue_gen.py (constructed, seeded)",
        "epoch": epoch,
        "servicer": {"elements": servicer, "mass_kg": 2000.0, "isp_s": 290.82},
        "targets": [{"id": tid, "name": label, "tle": list(elements_to_tle(70000 + 100 * k + j, label, el, epoch))}
                    for j, (tid, label, el) in enumerate(targets, start=1)],
    }


def impossible_ids(k: int) -> list[str]:
    """The targets of catalogue k that are impossible by construction."""
    return [f"C{k:02d}-RETRO"] if REGIMES[k][5] else []


if __name__ == "__main__":
    import json
    for k in range(len(REGIMES)):
        c = catalogue(k)
        print(k, c["name"], c["epoch"], len(c["targets"]))
    print(json.dumps(catalogue(int(sys.argv[1]) if len(sys.argv) > 1 else 0), indent=1)[:600])
