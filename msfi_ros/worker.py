"""The optimisation of one plan request, in a process of its own (the node's threads stay free:
the GIL would otherwise starve them). Talks to the node through multiprocessing queues:
progress dicts per generation, one result dict at the end; a cancel event stops it within a chunk
of the population's evaluation, with the best plan of the last whole generation. If the node dies
(even by SIGKILL), the worker sees its parent gone at the next chunk and stops: no orphan keeps
computing."""
from __future__ import annotations

import os
import traceback
import warnings


def run_job(job: dict, progress, cancel, result) -> None:
    warnings.filterwarnings("ignore", message=".*dubious year.*")
    parent = os.getppid()
    try:
        from msfi_core.astro.sun import AnchoredSun
        from msfi_core.model.scenario import ScenarioError, scenario_from_dict
        from msfi_core.search.runner import optimize

        try:
            sc = scenario_from_dict(job["scenario"])
        except ScenarioError as exc:
            result.put({"error": "invalid", "message": str(exc)})
            return
        sun = None
        if job.get("sun") is not None:
            sun = AnchoredSun(sc.clock, job["sun"]["t_ref"], job["sun"]["vector"])

        def callback(info):
            if os.getppid() != parent:
                return False                    # the node is gone: stop
            progress.put({"generation": info.generation, "generations": info.generations,
                          "best_total_delta_v": info.best_dv_m_s, "feasible_fraction": info.feasible_fraction,
                          "evaluations": info.evaluations, "elapsed": info.elapsed_s,
                          "best_feasible": info.best_feasible})
            return not cancel.is_set()

        def interrupt():
            return cancel.is_set() or os.getppid() != parent

        plan, best, _ = optimize(sc, runs=job.get("runs", 1), seed=job.get("seed"), callback=callback,
                                 sun_at=sun, inline=True, interrupt=interrupt)
        result.put({"plan": plan, "stopped": best.stopped})
    except Exception as exc:        # noqa: BLE001 - reported to the caller as INTERNAL_ERROR
        result.put({"error": "internal", "message": f"{type(exc).__name__}: {exc}",
                    "traceback": traceback.format_exc()})
