"""Write the embedded TLE scenarios (msfi_core/data/), deterministically:

    . ./env.sh && python bench/make_scenarios.py [--check]

- tle_demo.json: the paper's example 2 with its nine targets as SGP4 TLEs (Table 4's elements at
  the epoch read as SGP4 mean elements, TEME, no drag): what the main job publishes to the node.
- leo_mixed_30.json: a constructed mixed LEO catalogue of 30 targets around example 2's servicer
  (sun-synchronous, 700 km): 16 sun-synchronous targets (i 97.4-98.6 deg, 500-900 km), 6
  Iridium-like (86.4 deg, 780 km), 4 polar (90 deg, 600 km) and 4 at 70 deg (850 km), their RAAN
  within 60 deg of the servicer's (so that a flyby within the 10.5 km/s bound exists), phases
  random (seed 30). Public-like elements, not a real catalogue.

--check: exit 1 if the committed files differ from what this writes (a test runs it).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from msfi_core.astro.tle import elements_to_tle  # noqa: E402

DATA = ROOT / "msfi_core" / "data"


def _example2() -> dict:
    """paper_example2.json without the paper's method pins (optimizer.algorithm hega, repair.angle_search
    false): the TLE scenarios take the defaults everywhere (the node's)."""
    raw = json.loads((DATA / "paper_example2.json").read_text())
    raw["optimizer"].pop("algorithm", None)
    raw["repair"].pop("angle_search", None)
    return raw


def tle_demo() -> dict:
    raw = _example2()
    raw["name"] = "TLE demo: paper example 2 with its targets as SGP4 TLEs"
    raw["targets"] = [{"id": t["id"], "name": t["name"],
                       "tle": list(elements_to_tle(90000 + k, t["name"], t["elements"], raw["epoch"]))}
                      for k, t in enumerate(raw["targets"], start=1)]
    return raw


def leo_mixed_30() -> dict:
    raw = _example2()
    rng = np.random.default_rng(30)
    raan0 = raw["servicer"]["elements"]["raan_deg"]
    groups = [("SSO", 16, (97.4, 98.6), (6878.0, 7278.0)), ("Iridium-like", 6, (86.4, 86.4), (7158.0, 7158.0)),
              ("polar", 4, (90.0, 90.0), (6978.0, 6978.0)), ("70 deg", 4, (70.0, 70.0), (7228.0, 7228.0))]
    targets = []
    for label, count, (i_lo, i_hi), (a_lo, a_hi) in groups:
        for _ in range(count):
            k = len(targets) + 1
            el = {"a_km": round(float(rng.uniform(a_lo, a_hi)), 1), "e": round(float(rng.uniform(0.0, 0.002)), 5),
                  "i_deg": round(float(rng.uniform(i_lo, i_hi)), 2),
                  "raan_deg": round(float((raan0 + rng.uniform(-60.0, 60.0)) % 360.0), 2),
                  "argp_deg": round(float(rng.uniform(0.0, 360.0)), 2), "nu_deg": round(float(rng.uniform(0.0, 360.0)), 2)}
            name = f"{label} {k}"
            targets.append({"id": f"L{k:02d}", "name": name, "tle": list(elements_to_tle(91000 + k, name, el, raw["epoch"]))})
    raw["name"] = "Mixed LEO catalogue, 30 TLE targets (constructed)"
    raw["targets"] = targets
    return raw


def main(argv) -> int:
    stale = []
    for name, make in (("tle_demo", tle_demo), ("leo_mixed_30", leo_mixed_30)):
        text = json.dumps(make(), indent=1) + "\n"
        path = DATA / f"{name}.json"
        if "--check" in argv:
            if not path.is_file() or path.read_text() != text:
                stale.append(path.name)
        else:
            path.write_text(text)
            print(f"wrote {path}")
    if stale:
        print(f"stale: {', '.join(stale)} (run bench/make_scenarios.py)")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
