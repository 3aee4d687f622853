"""Operations on generated catalogues: re-targeting from a measured state (plans/retarget.py) and a
Monte Carlo of each plan flown in the full force model with burn, navigation and density errors
(plans/montecarlo.py), re-targeted after each flyby, under several correction-burn policies.

    . ./env.sh && python bench/operations.py [--catalogues 1,3,9,7] [--runs 200] [--model default|j2|full]
        [--policies none,mid+1h,mid+3h+0.5h] [--budget 60] [--workers 2] [--json OUT] [--runs-dir DIR]

Per catalogue (bench/catalogue_gen.py REGIMES rows; the CLI's defaults, seed 1, `--budget` s, in
`--model`, by default the CLI's own choice: full for these TLE catalogues):
- the re-target's answer time from the initial state (every leg re-solved, checked and verified) and
  from the state at the first flyby (the rest), each state the plan's own plus a navigation error;
- per policy (open: the planned impulses, no re-target, for contrast; none: re-target after each
  flyby only; 1h: and a correction burn 1 h before each
  flyby; mid+1h: and one midway between the impulses too; mid+3h+0.5h: midway, 3 h and 0.5 h
  before; mid+3h+1h+0.2h; the same with a dead band of 1 or 2 sigma, db1 / db2: a burn not given
  where its estimate predicts the flyby that close to the aim, model/errors.py), `--runs` runs at
  the default errors:
  the share of flybys within 0.5-1.5 x the standoff, the keep-out entries, the closest approach's
  percentiles and the dv executed over the dv planned.
Prints one table, then the goals of the issue against it.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from catalogue_gen import REGIMES, catalogue  # noqa: E402

from msfi_core.astro.timescales import MissionClock  # noqa: E402
from msfi_core.model.errors import Errors  # noqa: E402
from msfi_core.model.scenario import scenario_from_dict  # noqa: E402
from msfi_core.pipeline import optimize  # noqa: E402
from msfi_core.plans.montecarlo import simulate  # noqa: E402
from msfi_core.plans.retarget import retarget_plan  # noqa: E402

warnings.filterwarnings("ignore", message=".*dubious year.*")

POLICIES = {"open": Errors(retarget=False), "none": Errors(), "1h": Errors(tcm_lead_h=1.0), "mid+1h": Errors(tcm_lead_h=1.0, tcm_midcourse=True),
            "mid+3h+0.5h": Errors(tcm_lead_h=(3.0, 0.5), tcm_midcourse=True),
            "mid+3h+1h+0.2h": Errors(tcm_lead_h=(3.0, 1.0, 0.2), tcm_midcourse=True),
            "mid+2h+0.5h": Errors(tcm_lead_h=(2.0, 0.5), tcm_midcourse=True),
            "mid+3h+1h": Errors(tcm_lead_h=(3.0, 1.0), tcm_midcourse=True),
            "mid+3h+1h+0.2h db1": Errors(tcm_lead_h=(3.0, 1.0, 0.2), tcm_midcourse=True, tcm_deadband_sigma=1.0),
            "mid+3h+1h+0.2h db2": Errors(tcm_lead_h=(3.0, 1.0, 0.2), tcm_midcourse=True, tcm_deadband_sigma=2.0)}


def _retarget_times(sc, plan, rng) -> dict:
    """Seconds of two re-targets: from the initial state (every leg) and from the first flyby's."""
    out = {}
    clock = MissionClock.from_iso(plan["epoch"])
    for what, (t, r, v) in {"all legs": (0.0, plan["servicer"]["r_km"], plan["servicer"]["v_km_s"]),
                            "after flyby 1": (plan["legs"][0]["flyby_s"], plan["legs"][0]["flyby"]["r_km"],
                                              plan["legs"][0]["flyby"]["v_servicer_km_s"])}.items():
        if what == "after flyby 1" and len(plan["legs"]) < 2:
            continue
        r = np.asarray(r) + 0.1 * rng.standard_normal(3)
        v = np.asarray(v) + 1e-4 * rng.standard_normal(3)
        t0 = time.perf_counter()
        new = retarget_plan(sc, plan, r, v, clock.iso(float(t), 6))
        out[what] = {"seconds": time.perf_counter() - t0, "legs": len(new["legs"]), "feasible": bool(new["feasible"]),
                     "verified": bool(new["verification"]["ok"]), "dv_m_s": float(new["total_dv_m_s"]),
                     "previous_dv_m_s": float(new["retarget"]["previous_remaining_dv_m_s"])}
    return out


WARM: list = []


def one(k: int, args) -> list[dict]:
    over = {} if args.model == "default" else {"dynamics": {"model": args.model}}
    sc = scenario_from_dict(catalogue(k)).with_overrides(optimizer={"seed": 1, "time_limit_s": args.budget}, **over)
    cache = Path(args.plans) / f"plan_{k}_{args.model}_{args.budget:g}.json" if args.plans else None
    if cache is not None and cache.exists():
        plan = json.loads(cache.read_text())
    else:
        plan = optimize(sc)[0]
        if cache is not None:
            cache.parent.mkdir(parents=True, exist_ok=True)
            cache.write_text(json.dumps(plan, default=float))
    base = {"catalogue": k, "regime": REGIMES[k][0], "model": (plan.get("dynamics") or {}).get("model"),
            "legs": len(plan["legs"]),
            "feasible": bool(plan["feasible"]), "verified": bool(plan.get("verification", {}).get("ok")),
            "dv_m_s": float(plan["total_dv_m_s"])}
    if not plan["feasible"]:
        return [dict(base, policy=None)]
    if not WARM:                       # the kernels compiled (and cached for the pool) before anything is timed
        _retarget_times(sc, plan, np.random.default_rng(0))
        WARM.append(True)
    base["retarget"] = _retarget_times(sc, plan, np.random.default_rng(k))
    rows = []
    for name in args.policies.split(","):
        sim = simulate(sc, plan, args.runs, seed=1, errors=POLICIES[name], workers=args.workers)
        if args.runs_dir:                  # every run's record (its errors and burns: flown again from it)
            Path(args.runs_dir).mkdir(parents=True, exist_ok=True)
            (Path(args.runs_dir) / f"sim_{k}_{name.replace(' ', '_')}_{args.runs}.json").write_text(
                json.dumps(sim, default=float))
        s = sim["summary"]
        rows.append(dict(base, policy=name, runs=s["runs"], flybys=s["flybys"], band=s["within_band_share"],
                         keep_out=s["keep_out_entries"], lost=s["lost_runs"], closest=s["closest_km"], overhead=s["dv_overhead_pct"],
                         s_per_run=sim["seconds"] / max(1, s["runs"]),
                         tcm_skipped=sum(len((leg.get("tcm") or {}).get("skipped", [])) for r in sim["runs"]
                                         for leg in r["legs"])))
        print(f"  catalogue {k} {name}: band {100 * s['within_band_share']:.1f} %, keep-out {s['keep_out_entries']}, "
              f"{sim['seconds']:.0f} s", file=sys.stderr, flush=True)
    return rows


def table(rows) -> str:
    head = ("| catalogue | legs | plan dv m/s | re-target s: all legs / after flyby 1 | policy | runs | within 0.5-1.5 x "
            "standoff | keep-out entries | runs lost | closest km: p1 / median / p99 | dv over planned %: median / p99 | s per run |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r in rows:
        if r.get("policy") is None:
            lines.append(f"| {r['regime']} ({r['catalogue']}) | {r['legs']} | {r['dv_m_s']:.1f} | - | no feasible plan "
                         f"| | | | | | | |")
            continue
        rt = r["retarget"]
        times = " / ".join(f"{rt[w]['seconds']:.1f}{'' if rt[w]['feasible'] and rt[w]['verified'] else ' (!)'}"
                           for w in ("all legs", "after flyby 1") if w in rt)
        c, o = r["closest"], r["overhead"]
        lines.append(f"| {r['regime']} ({r['catalogue']}, {r['model']}) | {r['legs']} | {r['dv_m_s']:.1f} | {times} | {r['policy']} | "
                     f"{r['runs']} | {100 * r['band']:.1f} % | {r['keep_out']} | {r.get('lost', 0)} | {c['p1']:.2f} / {c['median']:.2f} / "
                     f"{c['p99']:.2f} | {o['median']:+.1f} / {o['p99']:+.1f} | {r['s_per_run']:.1f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--catalogues", default="1,3,9,7", help="rows of bench/catalogue_gen.py REGIMES")
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--model", default="default", choices=("default", "j2", "full"),
                    help="the plans' dynamics (default: the CLI's, pipeline.default_model)")
    ap.add_argument("--policies", default="open,none,mid+1h,mid+3h+0.5h", help=", ".join(POLICIES))
    ap.add_argument("--budget", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--plans", help="a directory to keep the plans in (made once, read again)")
    ap.add_argument("--json", help="write every row here")
    ap.add_argument("--runs-dir", help="write each policy's simulate output (every run's record) in this directory")
    args = ap.parse_args(argv)
    rows = []
    for k in (int(x) for x in args.catalogues.split(",")):
        rows += one(k, args)
        if args.json:
            Path(args.json).write_text(json.dumps(rows, indent=1, default=float))
    print(table(rows))
    done = [r for r in rows if r.get("policy")]
    for name in args.policies.split(","):
        mine = [r for r in done if r["policy"] == name]
        if not mine:
            continue
        flybys = sum(r["flybys"] for r in mine)
        band = sum(r["band"] * r["flybys"] for r in mine) / max(1, flybys)
        print(f"{name}: {flybys} flybys, within 0.5-1.5 x the standoff {100 * band:.1f} % (goal >= 99 %), keep-out "
              f"entries {sum(r['keep_out'] for r in mine)} (goal 0), runs lost {sum(r.get('lost', 0) for r in mine)}, "
              f"dv over planned median {max(r['overhead']['median'] for r in mine):+.1f} % at worst (goal 5 %), p99 "
              f"{max(r['overhead']['p99'] for r in mine):+.1f} % at worst")
    rts = [v["seconds"] for r in done[::max(1, len(args.policies.split(',')))] for v in r["retarget"].values()]
    if rts:
        print(f"re-target answers: median {float(np.median(rts)):.1f} s, max {max(rts):.1f} s (goal: within 5 s for a "
              f"10-target plan)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
