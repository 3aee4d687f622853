"""CCSDS export benchmark (issue 21):

    . ./env.sh && python bench/export.py [--seeds 1,2,3] [--step 10] [--time-limit 30] [--repeats 3]

For each seed: plans of the 30-target built-in catalogue (leo_mixed_30, 30 legs, the scenario's
dynamics) and of two generated catalogues (bench/catalogue_gen.py: the 53 deg shell and the SSO
one), made at --time-limit s. Each plan's OEM at --step s and its OPM are written by
msfi_core/plans/ccsds.py (median of --repeats), and, side by side, the same OEM states by the
`oem` package's writer (the library the exporter does not use, for the record of why), and read
back by `oem`. Reported: legs, mission span, states, segments, file size, the time of each, and
the median and range over the seeds.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from catalogue_gen import catalogue  # noqa: E402

from msfi_core.model.scenario import builtin_scenario, scenario_from_dict  # noqa: E402
from msfi_core.pipeline import optimize  # noqa: E402
from msfi_core.plans import ccsds  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")
warnings.filterwarnings("ignore", message=".*leap second.*")
CASES = (("leo_mixed_30 (30 legs)", lambda: builtin_scenario("leo_mixed_30")),
         ("53 deg shell (catalogue 3)", lambda: scenario_from_dict(catalogue(3))),
         ("SSO (catalogue 9)", lambda: scenario_from_dict(catalogue(9))))


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _oem_package_write(text_path: Path, out: Path) -> float:
    """The `oem` package writing the same states (read from our file, then saved): its write only."""
    from oem import OrbitEphemerisMessage
    eph = OrbitEphemerisMessage.open(text_path)
    t0 = time.perf_counter()
    eph.save_as(out, file_format="kvn")
    return time.perf_counter() - t0


def one(label, make, seed, step, time_limit, repeats, folder: Path):
    from oem import OrbitEphemerisMessage
    sc = make().with_overrides(optimizer={"seed": seed, "time_limit_s": time_limit})
    plan, _, _ = optimize(sc, verify=False)
    oem_path, opm_path = folder / f"{seed}.oem", folder / f"{seed}.opm"
    t_oem = _median_time(lambda: ccsds.write_oem(plan, oem_path, step), repeats)
    t_opm = _median_time(lambda: ccsds.write_opm(plan, opm_path), repeats)
    t0 = time.perf_counter()
    eph = OrbitEphemerisMessage.open(oem_path)
    t_read = time.perf_counter() - t0
    segments = list(eph.segments)
    states = sum(len(list(s.states)) for s in segments)
    t_lib = _oem_package_write(oem_path, folder / f"{seed}.lib.oem")
    span_h = max(leg["flyby_s"] for leg in plan["legs"]) / 3600.0
    return {"case": label, "seed": seed, "legs": len(plan["legs"]), "model": plan["dynamics"]["model"],
            "span_h": span_h, "states": states, "segments": len(segments), "mb": oem_path.stat().st_size / 1e6,
            "oem_s": t_oem, "opm_s": t_opm, "lib_s": t_lib, "read_s": t_read}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--step", type=float, default=10.0)
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores; OEM step {args.step:g} s, "
          f"plans at {args.time_limit:g} s, times median of {args.repeats}")
    head = (f"{'case':<28}{'seed':>5}{'legs':>5}{'model':>9}{'span h':>8}{'states':>9}{'segs':>6}{'MB':>7}"
            f"{'OEM s':>8}{'OPM s':>7}{'oem pkg s':>10}{'read s':>8}")
    print(head)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, make in CASES:
            for seed in seeds:
                r = one(label, make, seed, args.step, args.time_limit, args.repeats, Path(tmp))
                rows.append(r)
                print(f"{r['case']:<28}{r['seed']:>5}{r['legs']:>5}{r['model']:>9}{r['span_h']:>8.1f}{r['states']:>9}"
                      f"{r['segments']:>6}{r['mb']:>7.1f}{r['oem_s']:>8.2f}{r['opm_s']:>7.3f}{r['lib_s']:>10.2f}"
                      f"{r['read_s']:>8.2f}", flush=True)
    for label, _ in CASES:
        sel = [r for r in rows if r["case"] == label]
        oem_s = [r["oem_s"] for r in sel]
        rate = [r["states"] / r["oem_s"] for r in sel]
        lib = [r["lib_s"] / r["oem_s"] for r in sel]
        print(f"{label}: OEM median {statistics.median(oem_s):.2f} s (range {min(oem_s):.2f}-{max(oem_s):.2f}), "
              f"{statistics.median(rate):,.0f} states/s; the oem package's writer {statistics.median(lib):.1f}x "
              f"as long (range {min(lib):.1f}-{max(lib):.1f}x)")
    print(f"all: OEM {np.median([r['oem_s'] for r in rows]):.2f} s median over {len(rows)} plans")
    return 0


if __name__ == "__main__":
    sys.exit(main())
