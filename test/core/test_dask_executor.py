"""Independent runs through a distributed executor: dask.distributed's LocalCluster (2 workers).

The README shows this use for users who outgrow one machine. dask.distributed is optional for
msfi_core (only this test and such users import it) but pinned in requirements.txt, so the test
always runs here.
"""
import warnings

import numpy as np
from dask.distributed import Client, LocalCluster

from msfi_core.model.problem import Problem
from msfi_core.model.scenario import builtin_scenario
from msfi_core.search.hega import run as run_ga
from msfi_core.pipeline import optimize
from msfi_core.search.runs import Runs

warnings.filterwarnings("ignore", message=".*dubious year.*")


def test_two_runs_on_a_local_dask_cluster_match_runs_in_this_process():
    sc = builtin_scenario("paper_example2").with_overrides(
        target_ids=["1", "2", "3"], optimizer=dict(population=40, generations=12))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        plan, best, results = optimize(sc, method="repair", runs=Runs(2, executor=client.get_executor()), seed=7)
        workers_used = len(client.scheduler_info()["workers"])
    assert workers_used == 2
    assert [s for s, _ in results] == [7, 8]
    assert plan["feasible"] and plan["verification"]["ok"]
    assert plan["stats"]["runs"] == 2
    # the same seeds run here give the same results: the executor changes where, not what
    pb = Problem(sc, method="repair")
    for s, res in results:
        here = run_ga(pb, sc.optimizer, s)
        assert np.array_equal(here.perm, res.perm)
        assert np.array_equal(here.genes, res.genes)
        assert here.cost == res.cost
    assert plan["seed"] == min(results, key=lambda x: (not x[1].feasible, x[1].cost))[0]
