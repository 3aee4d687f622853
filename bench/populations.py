"""The last population a GA run evaluates (for the benchmarks that re-evaluate a late population)."""
from __future__ import annotations

from msfi_core.search.hega import run as run_ga


def last_population(problem, optimizer, seed):
    """(perm, genes) of the last population the paper's GA (search/hega.py) evaluates on `problem`
    with the settings `optimizer` from `seed`; the problem's evaluate is left as it was."""
    last = {}
    evaluate = problem.evaluate

    def keep(perm, genes, detail=False):
        last["population"] = (perm.copy(), genes.copy())
        return evaluate(perm, genes, detail)

    problem.evaluate = keep
    try:
        run_ga(problem, optimizer, seed)
    finally:
        problem.evaluate = evaluate
    return last["population"]
