"""The paper's cases, run by this project, beside the paper's reported figures: docs/RESULTS.md.

    . ./env.sh && python bench/paper_tables.py [--fraction F] [--seeds N] [--out docs/RESULTS.md]

Cases: example 2 with targets {1,2,3}, {1..6}, {1..9}, both methods (Table 8); the relaxed cases
of Table 7 (ASL bound 0, relative speed unbounded); example 1, both methods (Table 2). Budgets:
the paper's population and generations, generations scaled by --fraction. Each case runs --seeds
independent runs (seeds 1..N), two at a time, one core each; every run's plan is verified
independently (DOP853). The paper's figures come from msfi_core/data/paper_reference_results.json.
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import math
import multiprocessing as mp
import os
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

warnings.filterwarnings("ignore", message=".*dubious year.*")

from msfi_core.model.problem import Problem  # noqa: E402
from msfi_core.model.scenario import builtin_scenario  # noqa: E402
from msfi_core.plans.plan import build_plan  # noqa: E402
from msfi_core.plans.verify import verify_plan  # noqa: E402
from msfi_core.search.hega import run as run_ga  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
REF = json.loads((ROOT / "msfi_core" / "data" / "paper_reference_results.json").read_text())


def cases():
    out = []
    for row in REF["example2_table8"]:
        ids = [str(i) for i in row["targets"]]
        out.append(dict(name=f"ex2 {{{ids[0]}..{ids[-1]}}}" if len(ids) > 3 else "ex2 {1,2,3}",
                        scenario="paper_example2", ids=ids, method=row["method"], pop=row["population"],
                        gens=row["generations"], constraints={}, paper=row))
    t7 = {r["case"]: r for r in REF["example2_table7"]}
    out.append(dict(name="ex2 {1..9} without ASL", scenario="paper_example2", ids=None, method="repair", pop=600,
                    gens=700, constraints={"asl_min_deg": 0.0}, paper=t7["without ASL constraint (asl_min_deg=0)"]))
    out.append(dict(name="ex2 {1..9} without rel. velocity", scenario="paper_example2", ids=None, method="repair",
                    pop=600, gens=700, constraints={"rel_vel_max_km_s": math.inf},
                    paper=t7["without relative-velocity constraint (rel_vel_max=inf)"]))
    for row in REF["example1_table2"]:
        out.append(dict(name="ex1 {1..9}", scenario="paper_example1", ids=None, method=row["method"],
                        pop=row["population"], gens=row["generations"], constraints={}, paper=row))
    return out


def one_run(scenario_name, ids, constraints, method, pop, gens, seed):
    import numba
    numba.set_num_threads(1)
    sc = builtin_scenario(scenario_name).with_overrides(constraints=constraints, target_ids=ids,
                                                       optimizer=dict(population=pop, generations=gens))
    pb = Problem(sc, method=method)
    t0 = time.perf_counter()
    res = run_ga(pb, sc.optimizer, seed)
    wall = time.perf_counter() - t0
    plan = build_plan(pb, res.perm, res.genes, method=method, seed=seed,
                      stats={"first_feasible_generation": res.first_feasible_generation})
    rep = verify_plan(sc, plan)
    return dict(seed=seed, dv=plan["total_dv_m_s"], fuel=plan["fuel_kg"], mission_h=plan["mission_time_h"],
                feasible=plan["feasible"], verified=rep["ok"], wall_s=wall, sequence=plan["sequence"],
                first_feasible=res.first_feasible_generation)


def relaxation_remarks(rows, args):
    """A relaxed case whose best plan costs more than the fully constrained case's: say what it is."""
    full = next(((c, b) for c, _, _, b in rows if c["name"] == "ex2 {1..9}" and c["method"] == "repair"), None)
    out = []
    if full is None or not full[1]["feasible"]:
        return out
    for case, _, _, best in rows:
        if case["constraints"] and best["feasible"] and best["dv"] > full[1]["dv"]:
            out.append(
                f"Note: {case['name']} ({best['dv']:.2f} m/s) came out above the case with all constraints "
                f"({full[1]['dv']:.2f} m/s). Dropping a constraint cannot raise the optimum (every plan feasible "
                f"with it stays feasible without it), so the gap is the search falling short on this case in "
                f"{args.seeds} runs at {args.fraction:g} of the paper's generations (see the column of all runs), "
                "not the model's optimum.")
    return [""] + out if out else out


def median_dv(runs):
    """The median dv of the feasible runs (with how many there are), '-' if none is feasible."""
    feas = sorted(r["dv"] for r in runs if r["feasible"])
    if not feas:
        return "-"
    return f"{statistics.median(feas):.2f} ({len(feas)} feasible)"


def fmt(x, nd=2):
    return "-" if x is None else f"{x:.{nd}f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fraction", type=float, default=1.0, help="fraction of the paper's generations")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--only", help="run only cases whose name contains this text")
    ap.add_argument("--out", default=str(ROOT / "docs" / "RESULTS.md"))
    args = ap.parse_args(argv)
    rows = []
    t_all = time.perf_counter()
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("spawn")) as ex:
        for case in cases():
            if args.only and args.only not in case["name"]:
                continue
            gens = max(1, int(round(case["gens"] * args.fraction)))
            futs = [ex.submit(one_run, case["scenario"], case["ids"], case["constraints"], case["method"],
                              case["pop"], gens, s) for s in range(1, args.seeds + 1)]
            runs = [f.result() for f in futs]
            feas = [r for r in runs if r["feasible"]]
            best = min(feas or runs, key=lambda r: r["dv"])
            rows.append((case, gens, runs, best))
            print(f"{case['name']:<34} {case['method']:<9} {case['pop']}x{gens}: best dv {best['dv']:.2f} "
                  f"({'feasible' if best['feasible'] else 'NOT feasible'}), paper {case['paper']['dv_m_s']}, "
                  f"runs {[round(r['dv'], 1) for r in runs]}, wall {[round(r['wall_s']) for r in runs]} s, "
                  f"verified {[r['verified'] for r in runs]}", flush=True)
    total = time.perf_counter() - t_all

    lines = [
        "# Results beside the paper's",
        "",
        f"Produced by `bench/paper_tables.py --fraction {args.fraction} --seeds {args.seeds}` on "
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, in "
        f"{total / 60:.1f} min. Each case: {args.seeds} independent runs (seeds 1..{args.seeds}), "
        "two at a time, one core each; *ours* is the best feasible run (else the best run), the median over the feasible runs beside it. The paper "
        "reports the best of 20 runs on a Xeon E5-2690 v4. Every run's plan was re-propagated "
        "independently (`msfi verify`'s DOP853 check); 'verified' counts the runs whose plan holds.",
        "",
        "These are honest figures of this project's model (docs/spec/MODEL.md, docs/MODEL-DECISIONS.md),",
        "not tuned to the paper: example 1's 2021 TLEs (not available) are replaced by Table 1's two-body elements, both",
        "lit nodes are candidates, and the repair details differ where the paper's formulas do not hold.",
        "An infeasible plan does not verify by definition; the last two columns show whether every",
        "feasible plan also held under the independent check.",
        "",
        "| case | method | pop x gen | paper dv m/s | ours dv m/s | ours median dv m/s | paper fuel kg | ours fuel kg | "
        "paper mission h | ours mission h | paper min | ours s per run | first feasible gen | feasible runs | verified runs | "
        "all runs dv m/s | our sequence |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for case, gens, runs, best in rows:
        p = case["paper"]
        walls = [r["wall_s"] for r in runs]
        ff = [r["first_feasible"] for r in runs if r["first_feasible"] is not None]
        all_dv = ", ".join(f"{r['dv']:.0f}" for r in runs)
        lines.append(
            f"| {case['name']} | {case['method']} | {case['pop']}x{gens} | {p['dv_m_s']:.2f} | "
            f"{best['dv']:.2f}{'' if best['feasible'] else ' (infeasible)'} | {median_dv(runs)} | "
            f"{p['fuel_kg']:.2f} | {best['fuel']:.2f} | "
            f"{p['mission_h']:.2f} | {best['mission_h']:.2f} | {fmt(p.get('compute_min'))} | "
            f"{min(walls):.0f}-{max(walls):.0f} | {min(ff) if ff else '-'} | {sum(r['feasible'] for r in runs)}/{len(runs)} | "
            f"{sum(r['verified'] for r in runs)}/{len(runs)} | {all_dv} | "
            f"{','.join(best['sequence'])} |")
    lines += relaxation_remarks(rows, args)
    lines += ["", "Paper sequences: " + "; ".join(
        f"{r['case']}: {{{','.join(map(str, r['sequence']))}}}" for r in REF["example2_table7"]), ""]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out} ({total / 60:.1f} min)")


if __name__ == "__main__":
    sys.exit(main())
