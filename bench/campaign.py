"""Campaign planning (issue 22): several servicers share a catalogue's targets.

    . ./env.sh && python bench/campaign.py [--seeds 1,2] [--cases leo30x1,leo30x2,leo30x3,leo30x5,gen60x5]
                                           [--limit 120] [--limit-60 600] [--json OUT]

A case may name the objective (leo30x3:duration), the mission's end in hours after the epoch
(leo30x3@224: constraints.mission_time_max_h, e.g. half the one-servicer plan's duration), the
placement (leo30x3p: the catalogue's own servicer orbit, the servicers phased evenly in it) and the
assignment steps (campaign.py): leo30x3/beam the campaign beam's alone, /exact with the exact step
after it (search/partition.py), /ga with the campaign GA after it (search/campaign_ga.py); none:
the scenario's defaults.

Cases: the 30-target mixed LEO catalogue (msfi_core/data/leo_mixed_30.json) with 1, 2, 3 and 5
servicers, and a generated 60-target catalogue (five plane families of 12 TLE targets, seeded) with
5 servicers. The one-servicer case is the catalogue's own scenario, planned by pipeline.optimize
(today's O2M plan). For k servicers, the servicers are placed as a user would place them
(``place_servicers``): the targets' orbit normals split into k groups (k-means on the unit sphere,
started from the targets farthest apart), one servicer per group on a circular orbit in the plane
of the group's most central target (its medoid: the largest sum of cosines to the group's other
normals) at the group's median semi-major axis, at the ascending node at the epoch.

Every run is one in-process ``plan_campaign`` with the time limit as the whole answer (the
assignment, every servicer's search, J2 correction, checks and verification). Reported per case and
seed: total dv, largest per-servicer dv, mission duration (the last flyby of any servicer), answer
time, feasible and verified (each servicer's plan by plans/verify.py in j2), the servicers planned
again without targets their first plan's violations named (campaign.py, stats.moves), and per case
the median and range over the seeds.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from msfi_core.astro.constants import MU_EARTH, R_EARTH  # noqa: E402
from msfi_core.astro.tle import elements_to_tle, parse_tle  # noqa: E402
from msfi_core.campaign import plan_campaign  # noqa: E402
from msfi_core.model.scenario import DATA, scenario_from_dict  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")

#: the generated catalogue's plane families: inclination (deg), RAAN (deg), altitude band (km)
FAMILIES = ((97.8, 40.0, (650, 750)), (53.0, 130.0, (540, 560)), (86.4, 220.0, (770, 790)),
            (70.0, 300.0, (1050, 1150)), (28.5, 10.0, (400, 460)))


def generated_60(seed: int = 60) -> dict:
    """Five plane families of 12 TLE targets each (RAAN within 6 deg, inclination within 1 deg of the
    family's), epoch 2024-03-01."""
    rng = np.random.default_rng(seed)
    epoch = "2024-03-01T00:00:00Z"
    targets = []
    for f, (inc, raan, (lo, hi)) in enumerate(FAMILIES):
        for j in range(12):
            el = {"a_km": round(R_EARTH + float(rng.uniform(lo, hi)), 2), "e": round(float(rng.uniform(0, 0.005)), 5),
                  "i_deg": round(inc + float(rng.uniform(-1, 1)), 3),
                  "raan_deg": round((raan + float(rng.uniform(-6, 6))) % 360.0, 3),
                  "argp_deg": round(float(rng.uniform(0, 360)), 3), "nu_deg": round(float(rng.uniform(0, 360)), 3),
                  "bstar": round(float(rng.uniform(0, 3e-4)), 7)}
            tid = f"G{f + 1}-{j + 1:02d}"
            targets.append({"id": tid, "name": f"family {f + 1} target {j + 1}",
                            "tle": list(elements_to_tle(80000 + 100 * f + j, tid, el, epoch))})
    base = json.loads((DATA / "leo_mixed_30.json").read_text())
    return {"name": "generated 60 targets, 5 plane families", "epoch": epoch, "targets": targets,
            "servicer": base["servicer"], "constraints": base["constraints"], "repair": base["repair"]}


def _normals_and_a(raw: dict):
    """Per target of a scenario dict its orbit normal (TEME, unit) and semi-major axis (km) at its epoch."""
    normals, a = [], []
    for t in raw["targets"]:
        sat = parse_tle(*t["tle"]).satrec
        i, node = sat.inclo, sat.nodeo
        normals.append([math.sin(i) * math.sin(node), -math.sin(i) * math.cos(node), math.cos(i)])
        n = sat.no_kozai / 60.0                        # rad/s
        a.append((MU_EARTH / n ** 2) ** (1.0 / 3.0))
    return np.array(normals), np.array(a)


def place_servicers(raw: dict, k: int, iterations: int = 50) -> list[dict]:
    """k servicers for the targets of scenario dict raw (module docstring): servicer dicts of the
    scenario format (servicers: [...]), ids S1..Sk, each with raw's servicer mass and Isp."""
    normals, a = _normals_and_a(raw)
    centres = [normals[0]]
    while len(centres) < k:                       # farthest first: deterministic
        d = np.min([1.0 - normals @ c for c in centres], axis=0)
        centres.append(normals[int(np.argmax(d))])
    centres = np.array(centres)
    for _ in range(iterations):
        label = np.argmax(normals @ centres.T, axis=1)
        new = np.array([normals[label == g].sum(axis=0) if np.any(label == g) else centres[g] for g in range(k)])
        new /= np.linalg.norm(new, axis=1, keepdims=True)
        if np.allclose(new, centres):
            break
        centres = new
    label = np.argmax(normals @ centres.T, axis=1)
    base = raw["servicer"]
    out = []
    for g in range(k):
        members = np.nonzero(label == g)[0]
        if members.size:                 # the group's most central target's plane (its medoid)
            centres[g] = normals[members[np.argmax((normals[members] @ normals[members].T).sum(axis=1))]]
        nx, ny, nz = centres[g]
        inc = math.degrees(math.acos(max(-1.0, min(1.0, nz))))
        raan = math.degrees(math.atan2(nx, -ny)) % 360.0
        sma = float(np.median(a[label == g])) if np.any(label == g) else float(np.median(a))
        out.append({"id": f"S{g + 1}", "elements": {"a_km": round(sma, 2), "e": 0.0, "i_deg": round(inc, 3),
                                                     "raan_deg": round(raan, 3), "argp_deg": 0.0, "nu_deg": 0.0},
                    "mass_kg": base.get("mass_kg", 2000.0), "isp_s": base.get("isp_s", 290.82)})
    return out


def phased_servicers(raw: dict, k: int) -> list[dict]:
    """k servicers in the scenario's own servicer orbit, evenly phased (true anomaly 0, 360/k, ...)."""
    base = raw["servicer"]
    out = []
    for g in range(k):
        el = dict(base["elements"], nu_deg=round((base["elements"].get("nu_deg", 0.0) + 360.0 * g / k) % 360.0, 3))
        out.append({"id": f"S{g + 1}", "elements": el, "mass_kg": base.get("mass_kg", 2000.0),
                    "isp_s": base.get("isp_s", 290.82)})
    return out


def case(name: str) -> dict:
    """The scenario dict of a case: leo30xK or gen60xK (servicers by place_servicers), or with a
    suffix p (leo30x3p): the catalogue's own servicer orbit, phased (phased_servicers)."""
    cat, k = name.split("x")
    phased = k.endswith("p")
    k = int(k.rstrip("p"))
    raw = json.loads((DATA / "leo_mixed_30.json").read_text()) if cat == "leo30" else generated_60()
    if k > 1 or cat != "leo30":
        raw = dict(raw, servicers=phased_servicers(raw, k) if phased else place_servicers(raw, k))
        raw.pop("servicer")
    return raw


#: a case's assignment steps after '/' (campaign.py): the beam alone, with the exact step, with the GA
ASSIGN_BY = {"beam": {"assign_exact": False, "assign_ga": False}, "exact": {"assign_exact": True, "assign_ga": False},
             "ga": {"assign_exact": False, "assign_ga": True}}


def run(name: str, seed: int, limit: float) -> dict:
    """One case (name[@end_h][:objective][/beam|/exact|/ga], e.g. leo30x3:duration, leo30x3@224,
    leo30x3/exact: ASSIGN_BY)
    planned with one seed within the limit."""
    name_, _, assign_by = name.partition("/")
    base, _, objective = name_.partition(":")
    base, _, end_h = base.partition("@")
    raw = case(base)
    if end_h:                   # the mission's end (constraints.mission_time_max_h)
        raw["constraints"] = dict(raw.get("constraints", {}), mission_time_max_h=float(end_h))
    if assign_by:
        if assign_by not in ASSIGN_BY:
            raise SystemExit(f"case {name!r}: after '/' expected one of {', '.join(ASSIGN_BY)}")
        raw["campaign"] = dict(raw.get("campaign", {}), **ASSIGN_BY[assign_by])
    if objective:
        raw["campaign"] = dict(raw.get("campaign", {}), objective=objective)
    sc = scenario_from_dict(raw).with_overrides(optimizer={"seed": seed, "time_limit_s": limit})
    t0 = time.perf_counter()
    plan = plan_campaign(sc)
    took = time.perf_counter() - t0
    plans = plan.get("plans", [plan])
    dv = [p["total_dv_m_s"] for p in plans]
    return {"case": name, "seed": seed, "servicers": len(sc.servicers), "targets": len(sc.targets),
            "active": len(plans), "total_dv": sum(dv), "max_dv": max(dv), "duration_h": plan["mission_time_h"],
            "answer_s": took, "feasible": bool(plan["feasible"]), "verified": bool(plan["verification"]["ok"]),
            "assignment": plan.get("assignment", {"1": plan.get("sequence")}),
            "moves": plan.get("stats", {}).get("moves", []),
            "beam_estimate": _beam_estimate(plan), "ga": plan.get("stats", {}).get("assign_ga"),
            "exact": plan.get("stats", {}).get("assign_exact"),
            "mission_end_h": plan.get("stats", {}).get("mission_end_h"),
            # what an infeasible or unverified answer broke, to read afterwards
            "violations": [] if plan["feasible"] else _said(plan["violations"]),
            "failures": [] if plan["verification"]["ok"] else plan["verification"].get("failures", []) +
            [f for s in plan["verification"].get("servicers", []) for f in s.get("failures", [])],
            "stopped": plan.get("stats", {}).get("stopped")}


def _said(violations: list) -> list:
    """Violations as short lines (the bench JSON's record of an infeasible answer)."""
    return [v.get("message") or f"{v.get('servicer', '')} leg {v.get('leg')} {v['constraint']}: {v.get('value')} "
            f"(limit {v.get('limit')}, after {v.get('after')})" for v in violations]


def _beam_estimate(plan: dict):
    """The assignment's estimate of the total dv (m/s): the last assignment step's that bettered it."""
    st = plan.get("stats", {})
    return sum(st["assign_estimate_dv_m_s"]) if "assign_estimate_dv_m_s" in st else None


def _fmt(xs, f="{:.1f}"):
    return f"{f.format(statistics.median(xs))} ({f.format(min(xs))}-{f.format(max(xs))})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default="leo30x1,leo30x2,leo30x3,leo30x3:duration,leo30x3p,leo30x5,gen60x5")
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--limit", type=float, default=120.0, help="time limit of the 30-target cases (s)")
    ap.add_argument("--limit-60", type=float, default=600.0, help="time limit of the 60-target case (s)")
    ap.add_argument("--seeds-60", help="seeds of the 60-target case (default: --seeds)")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    seeds_60 = [int(s) for s in args.seeds_60.split(",")] if args.seeds_60 else seeds
    # the kernels compiled (or loaded) before the table, as the node does at start
    plan_campaign(scenario_from_dict(case("leo30x2")).with_overrides(
        target_ids=["L01", "L02", "L03"], optimizer={"algorithm": "beam", "beam_width": 2}), verify=False)
    rows = []
    for name in args.cases.split(","):
        limit = args.limit_60 if name.startswith("gen60") else args.limit
        for seed in (seeds_60 if name.startswith("gen60") else seeds):
            r = run(name, seed, limit)
            rows.append(r)
            print(f"  {name} seed {seed}: total {r['total_dv']:.1f} m/s, max {r['max_dv']:.1f}, "
                  f"{r['duration_h']:.1f} h, {r['answer_s']:.1f} s, feasible {r['feasible']}, "
                  f"verified {r['verified']}, {r['active']} active"
                  + (f"; estimate {r['beam_estimate']:.1f} m/s" if r["beam_estimate"] is not None else "")
                  + (f" (GA: {r['ga']['generations']} generations, cost {r['ga']['cost']:.4g} from the beam's "
                     f"{r['ga']['beam_cost']:.4g})" if r["ga"] else "")
                  + (f" (exact: {r['exact']['columns']} columns, {r['exact']['s']:.2f} s, cost "
                     f"{r['exact']['cost']:.4g} from the beam's {r['exact']['beam_cost']:.4g})"
                     if r.get("exact") and r["exact"]["cost"] is not None else "")
                  + "".join(f"; {m['from']} planned again without {m['moved']}" for m in r["moves"])
                  + (f"; held to {r['mission_end_h']:.1f} h" if r["mission_end_h"] is not None else "")
                  + "".join(f"\n      {x}" for x in (r["violations"] + r["failures"])[:8]), flush=True)
    print(f"\n{'case':<17} {'S':>2} {'n':>3} {'limit s':>7}  {'total dv m/s':>22}  {'max servicer dv':>22}  "
          f"{'duration h':>20}  {'answer s':>18}  feasible+verified")
    for name in args.cases.split(","):
        rs = [r for r in rows if r["case"] == name]
        limit = args.limit_60 if name.startswith("gen60") else args.limit
        ok = sum(r["feasible"] and r["verified"] for r in rs)
        print(f"{name:<17} {rs[0]['servicers']:>2} {rs[0]['targets']:>3} {limit:>7.0f}  "
              f"{_fmt([r['total_dv'] for r in rs]):>22}  {_fmt([r['max_dv'] for r in rs]):>22}  "
              f"{_fmt([r['duration_h'] for r in rs]):>20}  {_fmt([r['answer_s'] for r in rs]):>18}  {ok}/{len(rs)}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
