"""The optimisation of one plan request, in a process of its own (the node's threads stay free:
the GIL would otherwise starve them), and the typed protocol between it and the node.

The node puts a :class:`Job` in; the worker sends :class:`~msfi_core.search.base.Progress`
records (one per generation of each run) on the progress queue and one :class:`Outcome` on the
result queue at the end. A cancel event stops it within a chunk of the population's evaluation,
with the best plan of the last whole generation. If the node dies (even by SIGKILL), the worker
sees its parent gone at the next chunk and stops: no orphan keeps computing."""
from __future__ import annotations

import os
import traceback
import warnings
from dataclasses import dataclass, field


@dataclass
class SunAnchor:
    """The sun model of a request: the unit vector `vector` (GCRF) at `t_ref` s after the epoch."""
    t_ref: float
    vector: list


@dataclass
class Job:
    scenario: dict                  # docs/spec/FORMATS.md, checked again by the worker
    runs: int = 1
    workers: int = 1                # processes for the runs (1: one after another, each on every core)
    sun: SunAnchor | None = None    # None: the analytic ephemeris
    screen: list | None = None      # [(id, name, line1, line2)]: every TLE the node holds, screened against
    previous_plan: dict | None = None   # re-target this plan from the scenario's servicer (plans/retarget.py)
    started: float | None = None    # time.time() when the request came: its time limit is the wall time from then
    after_s: float = 0.0            # seconds the node needs after the plan (products, publishing), kept from the limit


@dataclass
class Outcome:
    plan: dict | None = None        # the verified plan (FORMATS.md), None on error
    stopped: str = ""               # generations | time_limit | cancelled
    error: str | None = None        # None, "invalid" (the scenario was refused) or "internal"
    message: str = ""
    details: str = field(default="", repr=False)     # traceback of an internal error


def run_job(job: Job, progress, cancel, result) -> None:
    warnings.filterwarnings("ignore", message=".*dubious year.*")
    parent = os.getppid()
    try:
        from msfi_core.astro.sun import AnchoredSun
        from msfi_core.campaign import plan_campaign
        from msfi_core.model.scenario import ScenarioError, scenario_from_dict
        from msfi_core.pipeline import optimize, products_s
        from msfi_core.search.runs import Runs
        from msfi_core.walltime import WallClock

        try:
            sc = scenario_from_dict(job.scenario)
        except ScenarioError as exc:
            result.put(Outcome(error="invalid", message=str(exc)))
            return
        sun = None if job.sun is None else AnchoredSun(sc.clock, job.sun.t_ref, job.sun.vector)
        screen = None if job.screen is None else _objects(job.screen)

        def callback(info):
            if os.getppid() != parent:
                return False                    # the node is gone: stop
            progress.put(info)
            return not cancel.is_set()

        def interrupt():
            return cancel.is_set() or os.getppid() != parent

        runs = Runs(job.runs, workers=job.workers, callback=callback, inline=job.workers <= 1, interrupt=interrupt)
        if job.previous_plan is not None:       # re-target: the plan's remaining legs from the servicer's state
            from msfi_core.plans.retarget import RetargetError, retarget_plan
            try:
                plan = retarget_plan(sc, job.previous_plan, sc.servicer.r0, sc.servicer.v0, sc.epoch, screen=screen,
                                     sun_at=sun, replan_s=sc.optimizer.time_limit_s, runs=runs)
            except RetargetError as exc:
                result.put(Outcome(error="invalid", message=f"previous_plan_json: {exc}"))
                return
            result.put(Outcome(plan=plan, stopped=plan["stats"].get("stopped") or "retargeted"))
            return
        # kept from the limit: the node's own share, and the trajectory its products sample in the plan's model
        clock = WallClock(job.started, job.after_s + products_s(sc, sc.optimizer.time_limit_s))
        if len(sc.servicers) > 1:               # a campaign: every servicer's plan in one file
            plan = plan_campaign(sc, runs=runs, sun_at=sun, screen=screen, clock=clock)
            result.put(Outcome(plan=plan, stopped=plan["stats"]["stopped"]))
            return
        plan, best, _ = optimize(sc, runs=runs, sun_at=sun, screen=screen, clock=clock)
        result.put(Outcome(plan=plan, stopped=best.stopped))
    except Exception as exc:        # noqa: BLE001 - reported to the caller as INTERNAL_ERROR
        result.put(Outcome(error="internal", message=f"{type(exc).__name__}: {exc}", details=traceback.format_exc()))


def _objects(lines) -> list:
    """[(id, name, Tle)] of the job's screen list (each checked by the node when it came in; one that
    does not parse now is left out)."""
    from msfi_core.astro.tle import TleError, parse_tle
    out = []
    for oid, name, l1, l2 in lines:
        try:
            out.append((oid, name or oid, parse_tle(l1, l2)))
        except TleError:
            continue
    return out
