"""The ``msfi`` command line (needs no ROS environment).

    msfi plan SCENARIO.json -o PLAN.json [--algorithm hega] [--method repair|nonrepair]
              [--population N] [--generations N] [--seed S] [--time-limit SEC] [--asl-min DEG]
              [--rel-vel-max KM_S|inf] [--angle-search] [--runs R] [--workers W] [--targets ID,...]
              [--standoff KM] [--keep-out KM] [--screen-km KM] [--screen CATALOGUE.tle]

The setting flags (from --algorithm to --angle-search) override the scenario's keys; they are
made from the rows of model/settings.py that name a flag.
    msfi verify SCENARIO.json PLAN.json
    msfi retarget PLAN.json --state R,V|STATE.json [--epoch UTC] -o NEW.json [--scenario S] [--replan SEC]
    msfi simulate PLAN.json --runs N --seed S -o SIM.json [--tcm-lead H] [--tcm-midcourse] [error flags]
    msfi report PLAN.json|SIM.json --out DIR [--scenario SCENARIO.json]
    msfi screen PLAN.json CATALOGUE.tle [--threshold KM] [-o APPROACHES.json]

SCENARIO may also name a built-in scenario: paper_example1, paper_example2, tle_demo, leo_mixed_30.
Exit codes: 0 success (``plan``: also when no feasible plan was found, the plan says so;
``verify``: the plan holds; ``retarget``: the new plan is feasible and verified), 1 ``verify``: the
plan does not hold (``retarget``: the new plan is not feasible or not verified), 2 bad input (one line on stderr),
3 ``plan``: no plan can exist (the pre-check names each impossible target, its bound and the value
that would admit it; the plan file is written, without legs).

Defaults are the node's (memetic, the angle-searching repair, the full force model for TLE
catalogues while it fits the time limit, else j2, portable kernels: the same seed gives the node's
plan); the paper's scenario files pin the paper's HEGA and repair.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

from . import __version__


class UsageError(Exception):
    pass


def _scenario(arg: str):
    from msfi_core.model.scenario import BUILTIN, builtin_scenario, load_scenario
    if not Path(arg).exists() and arg in BUILTIN:
        return builtin_scenario(arg)
    return load_scenario(arg)


def _int_at_least(lo):
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {v}")
        return v
    return parse


_positive_int = _int_at_least(1)


def _setting_type(row):
    """argparse type of a setting's flag: the text as the row's type, checked against its bounds
    (model/settings.py); "inf" (or "none") for a setting whose null means unbounded."""
    def parse(text):
        if row.null and text.strip().lower() in ("inf", "infinity", "none", "unbounded"):
            return row.null_means
        try:
            value = int(text) if row.kind == "int" else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'a whole number' if row.kind == 'int' else 'a number'}, "
                                             f"got {text!r}") from None
        try:
            return row.check(value)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc).split(": ", 1)[-1]) from None
    return parse


def _add_setting_flags(p: argparse.ArgumentParser) -> None:
    """One flag per setting row that names one (model/settings.py): an override of the scenario."""
    from msfi_core.model.settings import SETTINGS
    for row in SETTINGS:
        if not row.cli:
            continue
        unit = f" [{row.unit}]" if row.unit else ""
        text = f"{row.doc}{unit} (scenario key {row.path})"
        dest = "setting:" + row.path
        if row.kind == "bool":
            p.add_argument(row.cli, dest=dest, action=argparse.BooleanOptionalAction, default=None,
                           help=f"{text}; default {'on' if row.default else 'off'}")
        elif row.kind == "choice":
            p.add_argument(row.cli, dest=dest, choices=row.choices, help=text)
        else:
            p.add_argument(row.cli, dest=dest, type=_setting_type(row), metavar=row.key.upper(), help=text)


def _overrides(args) -> dict:
    """The settings given as flags, as with_overrides keyword arguments by section."""
    out: dict = {}
    for dest, value in vars(args).items():
        if dest.startswith("setting:") and value is not None:
            section, key = dest[len("setting:"):].split(".", 1)
            out.setdefault(section, {})[key] = value
    return out


class _Progress:
    """One status line on stderr: generation, best dv, feasible share, evaluations/s."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.last = 0.0

    def __call__(self, info):
        if info.finished:                               # a finished run of several
            self.stream.write(f"run {info.run}/{info.runs}: dv {info.best_dv_m_s:.2f} m/s, "
                              f"{'feasible' if info.best_feasible else 'not feasible'}, {info.elapsed_s:.1f} s\n")
            self.stream.flush()
            return True
        now = time.perf_counter()
        if now - self.last < (0.2 if self.tty else 5.0) and info.generation != info.generations:
            return True
        self.last = now
        width = 24
        filled = int(width * info.generation / info.generations)
        rate = info.evaluations / max(info.elapsed_s, 1e-9)
        line = (f"[{'#' * filled}{'.' * (width - filled)}] gen {info.generation}/{info.generations} "
                f"best dv {info.best_dv_m_s:9.2f} m/s {'feasible' if info.best_feasible else 'infeasible'} "
                f"| feasible {100 * info.feasible_fraction:5.1f}% | {rate:8.0f} eval/s")
        self.stream.write(("\r" + line) if self.tty else (line + "\n"))
        if self.tty and info.generation == info.generations:
            self.stream.write("\n")
        self.stream.flush()
        return True


#: when the caller started this command (the process's start): --time-limit is the wall time from then
STARTED: float | None = None
#: seconds kept from the limit for writing the plan file and the report once the plan is made
AFTER_S = 0.5


def _clock():
    from msfi_core.walltime import WallClock
    return WallClock(STARTED, AFTER_S)


def cmd_plan(args) -> int:
    from msfi_core.plans.plan import write_plan
    from msfi_core.plans.verify import format_report
    from msfi_core.pipeline import optimize
    from msfi_core.search.runs import Runs

    sc = _scenario(args.scenario)
    ids = [i.strip() for i in args.targets.split(",")] if args.targets else None
    if ids is not None and any(not i for i in ids):
        raise UsageError("--targets: empty id in the list")
    sc = sc.with_overrides(target_ids=ids, **_overrides(args))
    method = sc.optimizer.method
    out = Path(args.output)
    if out.exists() and out.is_dir():
        raise UsageError(f"-o {out}: is a directory")
    objects = _screen_objects(args.screen) if args.screen else None
    if len(sc.servicers) > 1:
        return _plan_campaign(sc, args, out, objects)
    progress = _Progress()
    print(f"msfi plan: {sc.name}, {len(sc.targets)} targets, algorithm {sc.optimizer.algorithm}, method {method}, population "
          f"{sc.optimizer.population}, generations {sc.optimizer.generations}, runs {args.runs}",
          file=sys.stderr)
    plan, best, _ = optimize(sc, runs=Runs(args.runs, workers=args.workers, callback=progress), screen=objects,
                             clock=_clock())
    import numba
    plan["kernels"] = {"numba_cpu_name": numba.config.CPU_NAME or "host"}      # as the node's run log says
    write_plan(plan, out)
    if plan.get("impossible_targets") and not plan["legs"]:
        print("msfi plan: no plan can exist (found before searching):", file=sys.stderr)
        for x in plan["impossible_targets"]:
            print(f"  {x['message']}", file=sys.stderr)
        print(f"{out}: NOT feasible; --skip-impossible plans without these targets", file=sys.stderr)
        return 3
    for x in plan.get("impossible_targets", []):
        print(f"msfi plan: skipped (no plan can visit it): {x['message']}", file=sys.stderr)
    rep = plan["verification"]
    print(format_report(rep), file=sys.stderr)
    status = "feasible" if plan["feasible"] else f"NOT feasible ({len(plan['violations'])} violations)"
    print(f"{out}: {status}, total dv {plan['total_dv_m_s']:.2f} m/s, propellant {plan['fuel_kg']:.2f} kg, "
          f"mission {plan['mission_time_h']:.2f} h, sequence {','.join(plan['sequence'])}, "
          f"verified {'yes' if rep['ok'] else 'no'}, seed {plan['seed']}, {plan['stats']['wall_s']:.1f} s")
    return 0


def _plan_campaign(sc, args, out: Path, objects) -> int:
    """msfi plan on a scenario with several servicers (campaign.py): one campaign plan file."""
    import numba

    from msfi_core.campaign import plan_campaign
    from msfi_core.plans.plan import write_plan
    print(f"msfi plan: {sc.name}, {len(sc.targets)} targets, {len(sc.servicers)} servicers "
          f"({', '.join(s.id for s in sc.servicers)}), objective {sc.campaign.objective}, algorithm "
          f"{sc.optimizer.algorithm} per servicer", file=sys.stderr)
    plan = plan_campaign(sc, runs=args.runs, screen=objects, clock=_clock())
    plan["kernels"] = {"numba_cpu_name": numba.config.CPU_NAME or "host"}
    write_plan(plan, out)
    for x in plan.get("impossible_targets", []):
        print(f"msfi plan: no servicer can visit it: {x['message']}", file=sys.stderr)
    for p in plan["plans"]:
        rep = p["verification"]
        print(f"  {p['servicer']['id']}: {'feasible' if p['feasible'] else 'NOT feasible'}, dv "
              f"{p['total_dv_m_s']:.2f} m/s, {p['mission_time_h']:.2f} h, sequence {','.join(p['sequence'])}, "
              f"verified {'yes' if rep['ok'] else 'no'}", file=sys.stderr)
    for sid in plan["idle_servicers"]:
        print(f"  {sid}: no target assigned", file=sys.stderr)
    status = "feasible" if plan["feasible"] else f"NOT feasible ({len(plan['violations'])} violations)"
    print(f"{out}: {status}, total dv {plan['total_dv_m_s']:.2f} m/s (largest servicer "
          f"{plan['max_servicer_dv_m_s']:.2f}), propellant {plan['fuel_kg']:.2f} kg, mission "
          f"{plan['mission_time_h']:.2f} h, verified {'yes' if plan['verification']['ok'] else 'no'}, "
          f"{plan['stats']['answer_s']:.1f} s", file=sys.stderr)
    return 0 if plan["plans"] else 3


def _screen_objects(path: str):
    """The objects of a TLE/3LE file for --screen ([(id, name, Tle)]); each bad set said, not fatal."""
    from msfi_core.plans.screen import read_catalogue
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise UsageError(f"--screen {path}: {exc.strerror or exc}") from None
    objects, bad = read_catalogue(text)
    for line in bad[:10]:
        print(f"msfi plan: --screen {path}: skipped {line}", file=sys.stderr)
    if len(bad) > 10:
        print(f"msfi plan: --screen {path}: {len(bad) - 10} more skipped", file=sys.stderr)
    if not objects:
        raise UsageError(f"--screen {path}: no valid TLE in the file")
    return objects


def cmd_verify(args) -> int:
    from msfi_core.campaign import is_campaign, verify_campaign
    from msfi_core.plans.plan import load_plan
    from msfi_core.plans.verify import as_planned, format_report, verify_plan

    sc = _scenario(args.scenario)
    plan = load_plan(args.plan)
    if is_campaign(plan):
        rep = verify_campaign(sc, plan, dynamics=args.dynamics)
        for x in rep["servicers"]:
            print(f"servicer {x['servicer']}:")
            print(format_report(x["report"]))
        for line in rep["failures"]:
            print(f"campaign: {line}")
        print(f"campaign: {'verified' if rep['ok'] else 'NOT verified'} ({len(rep['servicers'])} servicer plans)")
        return 0 if rep["ok"] else 1
    if plan.get("retarget"):                 # a re-targeted plan: on the scenario it was made on
        from msfi_core.plans.retarget import scenario_of
        sc = scenario_of(sc, plan)
    ids = list(plan["sequence"])
    if sorted(ids) != sorted(sc.target_ids()):
        known = set(sc.target_ids())
        missing = [i for i in ids if i not in known]
        if missing:
            raise UsageError(f"the plan visits target(s) {','.join(missing)} that the scenario does not have")
        sc = sc.with_overrides(target_ids=ids)
    sc = as_planned(sc, plan, args.dynamics)
    rep = verify_plan(sc, plan)
    print(format_report(rep))
    return 0 if rep["ok"] else 1


def _state_arg(args):
    """(r, v, epoch) of --state (r1,r2,r3,v1,v2,v3 in km and km/s, or a JSON file with r_km, v_km_s
    and epoch) and --epoch (required with the six numbers; overrides the file's)."""
    import json

    text = args.state.strip()
    parts = text.split(",")
    if len(parts) == 6 and not Path(text).exists():
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise UsageError(f"--state: expected six numbers (km, km/s) or a JSON file, got {text[:80]!r}") from None
        r, v, epoch = values[:3], values[3:], None
    else:
        try:
            raw = json.loads(Path(text).read_text(encoding="utf-8"))
        except OSError as exc:
            raise UsageError(f"--state {text[:80]}: {exc.strerror or exc}") from None
        except ValueError as exc:
            raise UsageError(f"--state {text[:80]}: not JSON ({exc})") from None
        if not isinstance(raw, dict) or "r_km" not in raw or "v_km_s" not in raw:
            raise UsageError(f"--state {text[:80]}: a JSON object with r_km, v_km_s (GCRF) and epoch (UTC)")
        r, v, epoch = raw["r_km"], raw["v_km_s"], raw.get("epoch")
    epoch = args.epoch or epoch
    if not epoch:
        raise UsageError("--epoch UTC: the time of the state (e.g. 2021-08-01T18:39:25Z)")
    try:
        r = [float(q) for q in r]
        v = [float(q) for q in v]
    except (TypeError, ValueError):
        raise UsageError("--state: r_km and v_km_s must be three numbers each") from None
    return r, v, str(epoch)


def _plan_scenario(given: str | None, plan: dict):
    """The scenario of --scenario, else the built-in scenario the plan names (by its key or its name)."""
    from msfi_core.model.scenario import BUILTIN, builtin_scenario
    if given:
        return _scenario(given)
    name = plan.get("scenario")
    if name in BUILTIN:
        return builtin_scenario(name)
    for key in BUILTIN:
        sc = builtin_scenario(key)
        if sc.name == name:
            return sc
    raise UsageError(f"the plan's scenario {str(name)[:60]!r} is not built in: give --scenario FILE")


def cmd_retarget(args) -> int:
    from msfi_core.plans.plan import load_plan, write_plan
    from msfi_core.plans.retarget import RetargetError, retarget_plan
    from msfi_core.plans.verify import format_report

    plan = load_plan(args.plan)
    sc = _plan_scenario(args.scenario, plan)
    r, v, epoch = _state_arg(args)
    out = Path(args.output)
    if out.exists() and out.is_dir():
        raise UsageError(f"-o {out}: is a directory")
    objects = _screen_objects(args.screen) if args.screen else None
    try:
        new = retarget_plan(sc, plan, r, v, epoch, screen=objects, replan_s=args.replan)
    except RetargetError as exc:
        raise UsageError(str(exc)) from None
    write_plan(new, out)
    rep = new["verification"]
    print(format_report(rep), file=sys.stderr)
    rt = new["retarget"]
    for v_ in new["violations"]:
        print(f"  leg {v_.get('leg')}: {v_['constraint']} {v_.get('value')} (limit {v_.get('limit')})", file=sys.stderr)
    fallback = rt.get("fallback")
    if isinstance(fallback, dict) and fallback.get("replanned"):
        how = "re-planned (the re-targeted legs were not feasible)"
    else:
        how = f"re-targeted from leg {rt['first_leg']} of the plan"
    status = "feasible" if new["feasible"] else f"NOT feasible ({len(new['violations'])} violations)"
    print(f"{out}: {how}, {status}, total dv {new['total_dv_m_s']:.2f} m/s (the plan's remaining legs "
          f"{rt['previous_remaining_dv_m_s']:.2f}), sequence {','.join(new['sequence'])}, verified "
          f"{'yes' if rep['ok'] else 'no'}, {rt['seconds']:.1f} s", file=sys.stderr)
    if isinstance(fallback, str):
        print(f"msfi retarget: {fallback}", file=sys.stderr)
    return 0 if new["feasible"] and rep["ok"] else 1


def _json_file(path: str):
    """The JSON document of a file (None if it is not JSON: the plan loader then says why)."""
    import json
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except ValueError:
        return None


def cmd_simulate(args) -> int:
    import json

    from msfi_core.model.errors import ERRORS, Errors
    from msfi_core.plans.montecarlo import simulate
    from msfi_core.plans.plan import _jsonable, load_plan, write_text_atomic

    plan = load_plan(args.plan)
    sc = _plan_scenario(args.scenario, plan)
    try:
        errors = Errors.of({r.key: getattr(args, "error:" + r.key) for r in ERRORS})
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    out = Path(args.output)
    if out.exists() and out.is_dir():
        raise UsageError(f"-o {out}: is a directory")
    tty = sys.stderr.isatty()
    last = [0.0]

    def progress(done, total):
        now = time.perf_counter()
        if done != total and now - last[0] < (0.2 if tty else 10.0):
            return
        last[0] = now
        width = 24
        bar = "#" * int(width * done / total) + "." * (width - int(width * done / total))
        sys.stderr.write((f"\r[{bar}] run {done}/{total}" if tty else f"[{bar}] run {done}/{total}\n"))
        if tty and done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    print(f"msfi simulate: {args.runs} runs of {args.plan} ({len(plan['legs'])} legs, model "
          f"{(plan.get('dynamics') or {}).get('model')}), seed {args.seed}", file=sys.stderr)
    try:
        sim = simulate(sc, plan, args.runs, seed=args.seed, errors=errors, workers=args.workers, progress=progress)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    write_text_atomic(out, json.dumps(_jsonable(sim), indent=1, allow_nan=False))
    s = sim["summary"]
    c, o = s["closest_km"], s["dv_overhead_pct"]
    print(f"{out}: {s['runs']} runs, {s['flybys']} flybys: closest approach median {c['median']:.3f} km "
          f"(p1 {c['p1']:.3f}, p99 {c['p99']:.3f}); within 0.5-1.5 x the standoff {100 * s['within_band_share']:.1f} %; "
          f"keep-out entries {s['keep_out_entries']}; dv over planned median {o['median']:+.1f} % (p99 {o['p99']:+.1f} %); "
          f"{sim['seconds']:.1f} s", file=sys.stderr)
    return 0


def cmd_screen(args) -> int:
    import json

    import numpy as np

    from msfi_core.plans.plan import load_plan
    from msfi_core.plans.screen import read_catalogue, screen

    plan = _one_servicer_plan(load_plan(args.plan), args.servicer)
    if not plan["legs"]:
        raise UsageError("the plan has no legs: nothing to screen")
    text = Path(args.catalogue).read_text(errors="replace")
    objects, bad = read_catalogue(text)
    if not objects:
        raise UsageError(f"{args.catalogue}: no valid TLE in it" + (f" ({bad[0]})" if bad else ""))
    if args.threshold <= 0 or not np.isfinite(args.threshold):
        raise UsageError(f"--threshold must be a positive distance in km, got {args.threshold}")
    sv = plan["servicer"]
    out = screen(plan, np.asarray(sv["r_km"]), np.asarray(sv["v_km_s"]), objects, threshold_km=args.threshold,
                 exclude=set(plan["sequence"]))
    out["skipped_lines"] = bad
    print(f"screened {out['screened']} of {out['objects']} objects (the plan's targets left out; "
          f"{len(bad)} unreadable element sets skipped) against {plan['mission_time_h']:.1f} h of the "
          f"plan: {out['after_band']} pass the radius band, {out['propagated']} SGP4 states after the orbit-plane "
          f"filter, {out['windows']} segments refined")
    print(f"{len(out['approaches'])} approach(es) under {args.threshold:g} km")
    for a in out["approaches"]:
        print(f"  {a['utc']}  {a['object_id']:>8} {a['name'][:24]:<24} miss {a['miss_km']:8.3f} km  "
              f"relative speed {a['rel_speed_km_s']:6.3f} km/s")
    if args.output:
        Path(args.output).write_text(json.dumps(out, indent=1))
    return 0


def _one_servicer_plan(plan: dict, servicer: str | None) -> dict:
    """The plan itself, or of a campaign plan the plan of --servicer ID (required there)."""
    from msfi_core.campaign import is_campaign
    if not is_campaign(plan):
        if servicer:
            raise UsageError("--servicer: the plan is not a campaign plan (it has one servicer)")
        return plan
    ids = [p["servicer"]["id"] for p in plan["plans"]]
    if servicer not in ids:
        raise UsageError(f"a campaign plan: give --servicer, one of {', '.join(ids)}")
    return plan["plans"][ids.index(servicer)]


def cmd_report(args) -> int:
    from msfi_core.campaign import file_name, is_campaign
    from msfi_core.plans.plan import load_plan
    from msfi_core.plans.report import is_simulation, write_report, write_simulation_report

    doc = _json_file(args.plan)
    if is_simulation(doc):
        for p in write_simulation_report(doc, Path(args.out)):
            print(p)
        return 0
    plan = load_plan(args.plan)
    sc = _scenario(args.scenario) if args.scenario else None
    if is_campaign(plan):                           # one directory of figures per servicer
        ids = [s.id for s in sc.servicers] if sc is not None else []
        paths = []
        for p in plan["plans"]:
            sid = p["servicer"]["id"]
            sub = sc.for_servicer(ids.index(sid), list(p["sequence"])) if sid in ids else None
            paths += write_report(p, Path(args.out) / file_name(sid), scenario=sub)
    else:
        paths = write_report(plan, Path(args.out), scenario=sc)
    for p in paths:
        print(p)
    return 0


def cmd_export(args) -> int:
    from msfi_core.plans import ccsds
    from msfi_core.plans.plan import load_plan

    if not (args.oem or args.opm):
        raise UsageError("give --oem FILE, --opm FILE or both")
    plan = _one_servicer_plan(load_plan(args.plan), args.servicer)
    if args.scenario:
        sc = _scenario(args.scenario)
        ids = [s.id for s in sc.servicers]
        sv = sc.servicers[ids.index(args.servicer)] if args.servicer in ids else sc.servicer
        plan = dict(plan, servicer=dict(plan.get("servicer") or {}, mass_kg=sv.mass_kg, isp_s=sv.isp_s,
                                        g0_m_s2=sv.g0_m_s2))
    try:
        if args.oem:
            print(ccsds.write_oem(plan, args.oem, args.step))
        if args.opm:
            print(ccsds.write_opm(plan, args.opm))
    except ccsds.ExportError as exc:
        raise UsageError(f"{args.plan}: {exc}") from None
    return 0


class _Examples(argparse.HelpFormatter):
    """Help text as usual; the epilog (the examples) printed as written, one per line."""

    def _fill_text(self, text, width, indent):
        return "".join(indent + line for line in text.splitlines(keepends=True))


def _examples(*lines: str) -> str:
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)


def _hours_list(row):
    """argparse type: comma-separated numbers, each checked against row."""
    one = _setting_type(row)

    def parse(text):
        return [one(x) for x in text.split(",") if x.strip()]
    return parse


def _add_operations(sub) -> None:
    """The operations commands: retarget and simulate (their errors' flags from model/errors.py)."""
    t = sub.add_parser("retarget", help="re-target a plan's remaining legs from the servicer's measured state",
                       formatter_class=_Examples,
                       epilog=_examples("msfi retarget plan.json --state state.json -o plan2.json",
                                        "msfi retarget plan.json --state 1504.28,3322.82,-6017.80,4.4485,4.8088,3.6972 "
                                        "--epoch 2021-08-01T18:39:25Z -o plan2.json --replan 60"))
    t.add_argument("plan")
    t.add_argument("--state", required=True, metavar="R1,R2,R3,V1,V2,V3|FILE",
                   help="the servicer's state, GCRF km and km/s (--state=-1.2,... when it starts with a minus), or a "
                        "JSON file with r_km, v_km_s and epoch")
    t.add_argument("--epoch", metavar="UTC", help="the state's time, ISO 8601 UTC (overrides the file's)")
    t.add_argument("-o", "--output", required=True, help="the re-targeted plan to write (JSON)")
    t.add_argument("--scenario", help="the plan's scenario (its targets' TLEs; default: the built-in one it names)")
    t.add_argument("--replan", type=float, metavar="SECONDS",
                   help="when the re-targeted legs are not feasible, plan the remaining targets again from the "
                        "state within this time")
    t.add_argument("--screen", metavar="FILE", help="screen the new plan against this TLE/3LE catalogue")
    t.set_defaults(func=cmd_retarget)

    m = sub.add_parser("simulate", help="Monte Carlo of a plan flown in the full force model with burn, navigation "
                       "and density errors, re-targeted after each flyby", formatter_class=_Examples,
                       epilog=_examples("msfi simulate plan.json --runs 200 --seed 1 -o sim.json",
                                        "msfi simulate plan.json --runs 200 --tcm-midcourse --tcm-lead 1 -o sim.json",
                                        "msfi report sim.json --out figures/"))
    m.add_argument("plan")
    m.add_argument("--runs", type=_positive_int, default=100, help="Monte Carlo runs (default 100)")
    m.add_argument("--seed", type=_int_at_least(0), default=0, help="the first run's seed (runs seed, seed+1, ...)")
    m.add_argument("-o", "--output", required=True, help="the runs and their summary (JSON)")
    m.add_argument("--scenario", help="the plan's scenario (its targets' TLEs; default: the built-in one it names)")
    m.add_argument("--workers", type=_positive_int, help="processes (default one per core)")
    from msfi_core.model.errors import ERRORS
    for row in ERRORS:
        unit = f" [{row.unit}]" if row.unit else ""
        if row.kind == "bool":
            m.add_argument(row.cli, dest="error:" + row.key, action=argparse.BooleanOptionalAction, default=None,
                           help=f"{row.doc}; default {'on' if row.default else 'off'}")
        elif row.kind == "choice":
            m.add_argument(row.cli, dest="error:" + row.key, choices=row.choices, help=f"{row.doc}; default {row.default}")
        elif row.key == "tcm_lead_h":
            m.add_argument(row.cli, dest="error:" + row.key, type=_hours_list(row), metavar="H[,H...]",
                           help=f"{row.doc}{unit}; default none")
        else:
            m.add_argument(row.cli, dest="error:" + row.key, type=_setting_type(row), metavar=row.key.upper(),
                           help=f"{row.doc}{unit}; default {row.default:g}")
    m.set_defaults(func=cmd_simulate)


def build_parser() -> argparse.ArgumentParser:
    from msfi_core.astro import dynamics
    parser = argparse.ArgumentParser(
        prog="msfi",
        description="Multi-satellite flyby inspection planning (msfi_core, no ROS needed).",
        epilog="SCENARIO may name a built-in scenario: paper_example1, paper_example2, tle_demo, leo_mixed_30.")
    parser.add_argument("--version", action="version", version=f"msfi {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("plan", help="optimise a scenario and write a verified plan", formatter_class=_Examples,
                       epilog=_examples("msfi plan tle_demo -o plan.json --time-limit 60",
                                        "msfi plan paper_example2 -o plan.json --algorithm hega --method repair --seed 1"))
    p.add_argument("scenario")
    p.add_argument("-o", "--output", required=True, help="plan file to write (JSON)")
    _add_setting_flags(p)
    p.add_argument("--runs", type=_positive_int, default=1, help="independent runs, the best is kept")
    p.add_argument("--workers", type=_positive_int, help="processes for --runs (default: one per core)")
    p.add_argument("--targets", metavar="ID,ID,...", help="plan for these targets only")
    p.add_argument("--screen", metavar="FILE", help="screen the plan against this TLE/3LE catalogue (approaches "
                   "under safety.screen_km listed, inside the keep-out violations)")
    p.add_argument("--host-kernels", action="store_true",
                   help="compile the kernels for this CPU (FMA; a few %% faster) instead of a generic one, as the "
                        "node's portable_kernels false: a seed's plan may then differ from the node's")
    p.set_defaults(func=cmd_plan)

    v = sub.add_parser("verify", help="check a plan independently (DOP853 re-propagation)", formatter_class=_Examples,
                       epilog=_examples("msfi verify tle_demo plan.json", "msfi verify tle_demo plan.json --dynamics two_body"))
    v.add_argument("scenario")
    v.add_argument("plan")
    v.add_argument("--dynamics", choices=dynamics.NAMES,
                   help="verify in this dynamics model (default: the scenario's, scenario key dynamics.model; "
                        "when the scenario leaves it null, the plan's, with the servicer's physical parameters "
                        "and the force model the plan states)")
    v.set_defaults(func=cmd_verify)

    _add_operations(sub)

    s = sub.add_parser("screen", help="screen a plan's trajectory against a TLE catalogue (conjunctions)",
                       formatter_class=_Examples,
                       epilog=_examples("msfi screen plan.json catalogue.tle -o approaches.json --threshold 5"))
    s.add_argument("plan")
    s.add_argument("catalogue", help="TLE or 3LE text file (e.g. a CelesTrak or Space-Track catalogue)")
    s.add_argument("--threshold", type=float, default=5.0, help="list approaches closer than this [km]")
    s.add_argument("-o", "--output", help="write the approaches as JSON here")
    s.add_argument("--servicer", metavar="ID", help="of a campaign plan, the plan of this servicer")
    s.set_defaults(func=cmd_screen)

    e = sub.add_parser("export", help="CCSDS OEM (trajectory) and OPM (initial state, manoeuvres) of a plan, KVN",
                       formatter_class=_Examples,
                       epilog=_examples("msfi export plan.json --oem plan.oem --opm plan.opm --step 60"))
    e.add_argument("plan")
    e.add_argument("--oem", metavar="FILE", help="write the OEM here: one segment per coast arc, GCRF, UTC")
    e.add_argument("--opm", metavar="FILE", help="write the OPM here: initial state and one manoeuvre per impulse")
    e.add_argument("--step", type=float, default=60.0, help="OEM sampling step [s] (default 60)")
    e.add_argument("--scenario", help="take the servicer's mass and specific impulse from this scenario (for plans "
                   "made before the plan recorded them)")
    e.add_argument("--servicer", metavar="ID", help="of a campaign plan, the plan of this servicer")
    e.set_defaults(func=cmd_export)

    r = sub.add_parser("report", help="PNG figures of a plan or of a simulation (msfi simulate)", formatter_class=_Examples,
                       epilog=_examples("msfi report plan.json --out figures/"))
    r.add_argument("plan")
    r.add_argument("--out", required=True, help="output directory")
    r.add_argument("--scenario", help="the plan's scenario (default: the built-in one it names, if any)")
    r.set_defaults(func=cmd_report)
    return parser


def main(argv: list[str] | None = None) -> int:
    global STARTED
    from msfi_core.walltime import process_started
    # the console script's process started for this call; a caller that calls main() itself (a
    # test, a notebook) started its clock now
    STARTED = process_started() if argv is None else time.time()
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    warnings.filterwarnings("ignore", message=".*dubious year.*")
    # the node's default kernels (portable_kernels): the same seed gives the node's plan; numba reads
    # this when it is first imported, which the commands do only from here on (a caller that has
    # imported numba already, e.g. a test calling main(), keeps its kernels and its environment)
    if args.command in ("plan", "retarget", "simulate") and "numba" not in sys.modules:
        if getattr(args, "host_kernels", False):
            os.environ.pop("NUMBA_CPU_NAME", None)
        else:
            os.environ.setdefault("NUMBA_CPU_NAME", "generic")
    from msfi_core.model.scenario import ScenarioError
    from msfi_core.plans.plan import PlanError
    try:
        return args.func(args)
    except (ScenarioError, PlanError, UsageError) as exc:
        print(f"msfi {args.command}: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"msfi {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"msfi {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
