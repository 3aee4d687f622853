"""The ``msfi`` command line (needs no ROS environment).

    msfi plan SCENARIO.json -o PLAN.json [--method repair|nonrepair] [--population N]
              [--generations N] [--seed S] [--runs R] [--workers W] [--time-limit SEC]
              [--targets ID,ID,...] [--asl-min DEG] [--rel-vel-max KM_S|inf]
    msfi verify SCENARIO.json PLAN.json
    msfi report PLAN.json --out DIR [--scenario SCENARIO.json]

SCENARIO may also name a built-in scenario: paper_example1, paper_example2.
Exit codes: 0 success (``plan``: also when no feasible plan was found, the plan says so;
``verify``: the plan holds), 1 ``verify``: the plan does not hold, 2 bad input (one line on stderr).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

from . import __version__


class UsageError(Exception):
    pass


def _scenario(arg: str):
    from msfi_core.model.scenario import builtin_scenario, load_scenario
    if not Path(arg).exists() and arg in ("paper_example1", "paper_example2"):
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
_nonneg_int = _int_at_least(0)


def _positive_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def _angle(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected degrees, got {text!r}") from None
    if not 0.0 <= v <= 180.0:
        raise argparse.ArgumentTypeError(f"must be within [0, 180] degrees, got {v}")
    return v


def _speed_or_inf(text):
    if text.strip().lower() in ("inf", "infinity", "none", "unbounded"):
        return math.inf
    return _positive_float(text)


class _Progress:
    """One status line on stderr: generation, best dv, feasible share, evaluations/s."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.last = 0.0

    def __call__(self, info):
        if isinstance(info, tuple):                     # a finished run of several
            _, done, runs, res = info
            self.stream.write(f"run {done}/{runs}: dv {res.dv_m_s:.2f} m/s, "
                              f"{'feasible' if res.feasible else 'not feasible'}, {res.wall_s:.1f} s\n")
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


def cmd_plan(args) -> int:
    from msfi_core.plans.plan import write_plan
    from msfi_core.plans.verify import format_report
    from msfi_core.search.runner import optimize

    sc = _scenario(args.scenario)
    constraints = {}
    if args.asl_min is not None:
        constraints["asl_min_deg"] = args.asl_min
    if args.rel_vel_max is not None:
        constraints["rel_vel_max_km_s"] = args.rel_vel_max
    optimizer = {}
    for key in ("population", "generations"):
        if getattr(args, key) is not None:
            optimizer[key] = getattr(args, key)
    if optimizer.get("population", 4) < 4:
        raise UsageError("--population must be at least 4")
    ids = [i.strip() for i in args.targets.split(",")] if args.targets else None
    if ids is not None and any(not i for i in ids):
        raise UsageError("--targets: empty id in the list")
    repair = {"angle_search": True} if args.angle_search else None
    sc = sc.with_overrides(constraints=constraints, optimizer=optimizer, target_ids=ids, repair=repair)
    method = args.method or sc.optimizer.method
    out = Path(args.output)
    if out.exists() and out.is_dir():
        raise UsageError(f"-o {out}: is a directory")
    progress = _Progress()
    print(f"msfi plan: {sc.name}, {len(sc.targets)} targets, method {method}, population "
          f"{sc.optimizer.population}, generations {sc.optimizer.generations}, runs {args.runs}",
          file=sys.stderr)
    plan, best, _ = optimize(sc, method=method, runs=args.runs, seed=args.seed, workers=args.workers,
                             callback=progress, time_limit_s=args.time_limit)
    write_plan(plan, out)
    rep = plan["verification"]
    print(format_report(rep), file=sys.stderr)
    status = "feasible" if plan["feasible"] else f"NOT feasible ({len(plan['violations'])} violations)"
    print(f"{out}: {status}, total dv {plan['total_dv_m_s']:.2f} m/s, propellant {plan['fuel_kg']:.2f} kg, "
          f"mission {plan['mission_time_h']:.2f} h, sequence {','.join(plan['sequence'])}, "
          f"verified {'yes' if rep['ok'] else 'no'}, seed {plan['seed']}, {plan['stats']['wall_s']:.1f} s")
    return 0


def cmd_verify(args) -> int:
    from msfi_core.plans.plan import load_plan
    from msfi_core.plans.verify import format_report, verify_plan

    sc = _scenario(args.scenario)
    plan = load_plan(args.plan)
    ids = list(plan["sequence"])
    if sorted(ids) != sorted(sc.target_ids()):
        known = set(sc.target_ids())
        missing = [i for i in ids if i not in known]
        if missing:
            raise UsageError(f"the plan visits target(s) {','.join(missing)} that the scenario does not have")
        sc = sc.with_overrides(target_ids=ids)
    rep = verify_plan(sc, plan)
    print(format_report(rep))
    return 0 if rep["ok"] else 1


def cmd_report(args) -> int:
    from msfi_core.plans.plan import load_plan
    from msfi_core.plans.report import write_report

    plan = load_plan(args.plan)
    sc = _scenario(args.scenario) if args.scenario else None
    paths = write_report(plan, Path(args.out), scenario=sc)
    for p in paths:
        print(p)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="msfi",
        description="Multi-satellite flyby inspection planning (msfi_core, no ROS needed).",
        epilog="SCENARIO may name a built-in scenario: paper_example1, paper_example2.")
    parser.add_argument("--version", action="version", version=f"msfi {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("plan", help="optimise a scenario and write a verified plan")
    p.add_argument("scenario")
    p.add_argument("-o", "--output", required=True, help="plan file to write (JSON)")
    p.add_argument("--method", choices=("repair", "nonrepair"))
    p.add_argument("--population", type=_positive_int)
    p.add_argument("--generations", type=_positive_int)
    p.add_argument("--seed", type=_nonneg_int, help="random seed (default: the scenario's, else random)")
    p.add_argument("--runs", type=_positive_int, default=1, help="independent runs, the best is kept")
    p.add_argument("--workers", type=_positive_int, help="processes for --runs (default: one per core)")
    p.add_argument("--time-limit", type=_positive_float, metavar="SEC", help="stop each run after SEC seconds")
    p.add_argument("--targets", metavar="ID,ID,...", help="plan for these targets only")
    p.add_argument("--asl-min", type=_angle, metavar="DEG", help="sun exclusion angle lower bound")
    p.add_argument("--rel-vel-max", type=_speed_or_inf, metavar="KM_S|inf", help="relative speed bound")
    p.add_argument("--angle-search", action="store_true",
                   help="IC repair moves to the nearest flight-direction angle with feasible speeds "
                        "(default: the paper's repair, the gene's angle only)")
    p.set_defaults(func=cmd_plan)

    v = sub.add_parser("verify", help="check a plan independently (DOP853 re-propagation)")
    v.add_argument("scenario")
    v.add_argument("plan")
    v.set_defaults(func=cmd_verify)

    r = sub.add_parser("report", help="PNG figures of a plan")
    r.add_argument("plan")
    r.add_argument("--out", required=True, help="output directory")
    r.add_argument("--scenario", help="the plan's scenario (default: the built-in one it names, if any)")
    r.set_defaults(func=cmd_report)
    return parser


def main(argv: list[str] | None = None) -> int:
    from msfi_core.model.scenario import ScenarioError
    from msfi_core.plans.plan import PlanError

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    warnings.filterwarnings("ignore", message=".*dubious year.*")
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
