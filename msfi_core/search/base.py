"""The optimiser seam: what every optimiser takes, reports and returns (after pymoo's separation of
problem, algorithm and termination, and Nav2's planners behind one interface).

An optimiser is a module in this package named in :data:`ALGORITHMS`, with a module-level ``run`` of
the signature of :class:`Optimizer`, ``estimate_seconds(settings, n_targets)`` and
``step_seconds(settings, n_targets)`` (its rough cost without a time limit, and past one: the node's
``max_plan_time`` check), and ``SETTINGS_ROWS``, the setting rows it reads beyond
:data:`SHARED_ROWS` (test/core/test_optimizers.py checks every optimizer row has a reader). It gets the problem (model.problem.Problem: the
candidate table and the evaluation of chromosomes), the optimiser settings of the scenario
(model.scenario.OptimizerSettings), a seed, and three hooks:

- ``callback(Progress) -> bool``: called once per step (a GA generation); returning False stops the
  run after that step (the node's cancel), with the best found so far;
- ``interrupt() -> bool``: asked inside a step (every few hundred evaluations); True stops the run
  within the step, the result being the best of the last whole step;
- ``time_limit_s``: stop at the first step end past the limit (None: settings.time_limit_s).

It returns a :class:`Result`: the best chromosome (perm, genes) and its stats. The same seed and
settings must give the same result. search/runs.py makes independent runs of any optimiser and
msfi_core/pipeline.py the plan of the best; the CLI progress line and the node's action feedback read Progress only.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

#: the optimisers: name -> (module in msfi_core.search, one-line description). The scenario's
#: optimizer.algorithm, the CLI's --algorithm and the node's `algorithm` parameter take these names.
ALGORITHMS = {
    "hega": ("msfi_core.search.hega", "the paper's hybrid-encoding GA (method repair or nonrepair)"),
    "memetic": ("msfi_core.search.memetic", "HEGA seeded from the decomposition search, its best polished"),
    "beam": ("msfi_core.search.beam", "decomposition: beam search over orders, leg by leg, then the polish"),
}
#: the default everywhere (scenario files, CLI, node); the paper's scenario files pin "hega"
DEFAULT_ALGORITHM = "memetic"
#: the optimizer rows every optimiser honours (through the problem or the pipeline)
SHARED_ROWS = ("optimizer.seed", "optimizer.time_limit_s", "optimizer.method", "optimizer.rev_window",
               "optimizer.algorithm", "optimizer.skip_impossible")


@dataclass
class Progress:
    """One step of a run (``finished`` False), or the end of run ``run`` of ``runs`` (True; the
    fields are then that run's final figures)."""
    generation: int
    generations: int
    best_cost: float
    best_dv_m_s: float
    best_feasible: bool
    feasible_fraction: float
    evaluations: int
    elapsed_s: float
    run: int = 1
    runs: int = 1
    finished: bool = False


@dataclass(kw_only=True)
class Result:
    perm: np.ndarray            # (n,) visiting order (target indices)
    genes: np.ndarray           # (n, 5) genes in [0, 1] (model.problem)
    cost: float                 # penalised objective
    dv_m_s: float
    feasible: bool
    generations: int            # steps done
    evaluations: int            # individuals evaluated
    wall_s: float
    first_feasible_generation: int | None
    history: list = field(default_factory=list)     # best cost per step
    stopped: str = "generations"                    # generations | time_limit | cancelled
    #: other complete missions (perm, genes) worth flying: in the j2 model the pipeline corrects them
    #: too and keeps the cheapest corrected plan (the search's cost is not the corrected one)
    alternatives: list = field(default_factory=list)


class Optimizer(Protocol):
    def __call__(self, problem, settings, seed: int, *, callback: Callable[[Progress], bool] | None = None,
                 time_limit_s: float | None = None, interrupt: Callable[[], bool] | None = None) -> Result: ...


def module(name: str):
    """The module of the optimiser called name (ValueError naming the choices otherwise)."""
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {', '.join(ALGORITHMS)}")
    return importlib.import_module(ALGORITHMS[name][0])


def optimizer(name: str) -> Optimizer:
    """The run function of the optimiser called name (ValueError naming the choices otherwise)."""
    return module(name).run


def estimate_seconds(settings, n_targets: int, runs: int = 1) -> float:
    """Rough wall time of `runs` runs of settings.algorithm on n_targets targets (s): each stops at
    settings.time_limit_s plus about one of its steps."""
    m = module(settings.algorithm)
    run = m.estimate_seconds(settings, n_targets)
    if settings.time_limit_s:
        run = min(run, settings.time_limit_s + m.step_seconds(settings, n_targets))
    return runs * run
