"""Kernel throughput, measured side by side in one run on the same random LEO geometries.

    .venv/bin/pip install -r bench/requirements.txt     # the peers (lamberthub; pykep if it imports)
    . ./env.sh && python bench/kernels.py [--n 200000] [--repeat 5]

Measures msfi_core's batched single-revolution and multi-revolution Lambert solver and Kepler
propagator, the same Izzo algorithm as whole-array numpy (bench/numpy_izzo.py: what the compiled
loop buys), lamberthub's izzo2015 called inside a numba-compiled loop (its best case), and pykep
where it imports. One thread: numba loops are serial, and BLAS plays no part. Reports the best of
--repeat timings. The last line reads:

    lambert_single_rev_solves_per_s=<float> best_peer=<name>:<float> ratio=<float>
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from msfi_core.astro import kepler, lambert  # noqa: E402
from msfi_core.astro.constants import MU_EARTH  # noqa: E402


def geometries(n, seed=1):
    """Random LEO transfer problems: r1 on a random near-circular orbit, r2 in the same plane."""
    rng = np.random.default_rng(seed)
    r1, v1 = kepler.elements_to_state(rng.uniform(6800, 7500, n), rng.uniform(0, 0.05, n),
                                      rng.uniform(0, np.pi, n), rng.uniform(0, 2 * np.pi, n),
                                      rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 2 * np.pi, n))
    h = np.cross(r1, v1)
    h /= np.linalg.norm(h, axis=1)[:, None]
    e1 = r1 / np.linalg.norm(r1, axis=1)[:, None]
    e2 = np.cross(h, e1)
    ang = rng.uniform(0.1, 2 * np.pi - 0.1, n)
    rad = rng.uniform(6700, 7600, n)
    r2 = rad[:, None] * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
    tof = rng.uniform(600, 30000, n)
    return r1, v1, r2, tof, h


def best_rate(fn, n, repeat):
    fn()                                    # warm-up (compilation, caches)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n / best


def lamberthub_peer(r1, r2, tof):
    try:
        import numba
        from lamberthub import izzo2015
    except Exception as exc:                # noqa: BLE001 - a peer that does not import is reported
        return None, f"lamberthub not importable ({type(exc).__name__}: {exc})"

    @numba.njit
    def loop(r1, r2, tof, out):
        for i in range(r1.shape[0]):
            v1, v2 = izzo2015(MU_EARTH, r1[i], r2[i], tof[i], 0, True, True, 35, 1e-5, 1e-7)
            out[i, 0] = v1[0]
            out[i, 1] = v1[1]
            out[i, 2] = v1[2]

    out = np.empty_like(r1)
    return (lambda: loop(r1, r2, tof, out)), "lamberthub izzo2015 in a numba loop"


def pykep_peer(r1, r2, tof):
    try:
        import pykep as pk
    except Exception as exc:                # noqa: BLE001
        return None, f"pykep not importable ({type(exc).__name__}: {str(exc)[:80]})"
    m = min(r1.shape[0], 50000)

    def run():
        for i in range(m):
            pk.lambert_problem(r1[i], r2[i], tof[i], MU_EARTH, False, 0)
    return run, f"pykep lambert_problem, Python loop over {m}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=200_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    n = args.n
    r1, v1, r2, tof, h = geometries(n)
    print(f"machine: {platform.machine()} {platform.processor() or ''} cores={os.cpu_count()} "
          f"python={platform.python_version()} numpy={np.__version__}")
    print(f"problems: {n} random LEO transfers, 600 s to 30000 s, best of {args.repeat}")

    import numpy_izzo
    rates = {}
    rates["msfi lambert single-rev"] = best_rate(lambda: lambert.solve(r1, r2, tof, h, 0), n, args.repeat)
    rates["msfi lambert multi-rev (all branches to 5 revs)"] = best_rate(lambda: lambert.solve(r1, r2, tof, h, 5), n, args.repeat)
    rates["msfi lambert least-cost branch to 5 revs"] = best_rate(lambda: lambert.solve_best(r1, r2, tof, h, v1, 5), n, args.repeat)
    rates["msfi kepler propagate"] = best_rate(lambda: kepler.propagate(r1, v1, tof), n, args.repeat)
    rates["numpy whole-array izzo single-rev (baseline)"] = best_rate(lambda: numpy_izzo.solve(r1, r2, tof, h, 0), n, args.repeat)

    peers = {}
    for make, name in ((lamberthub_peer, "lamberthub+numba"), (pykep_peer, "pykep")):
        fn, label = make(r1, r2, tof)
        if fn is None:
            print(f"peer {name}: skipped, {label}")
            continue
        m = 50000 if name == "pykep" else n
        peers[name] = best_rate(fn, m, args.repeat)
        print(f"peer {name}: {label}")

    width = max(len(k) for k in list(rates) + list(peers))
    for k, v in rates.items():
        print(f"  {k:<{width}}  {v / 1e6:8.3f} M/s")
    for k, v in peers.items():
        print(f"  {k:<{width}}  {v / 1e6:8.3f} M/s")
    ours = rates["msfi lambert single-rev"]
    print(f"  compiled loop vs numpy whole-array: {ours / rates['numpy whole-array izzo single-rev (baseline)']:.2f}x")
    if peers:
        best_name = max(peers, key=peers.get)
        print(f"lambert_single_rev_solves_per_s={ours:.1f} best_peer={best_name}:{peers[best_name]:.1f} "
              f"ratio={ours / peers[best_name]:.3f}")
    else:
        print(f"lambert_single_rev_solves_per_s={ours:.1f} best_peer=none:nan ratio=nan")


if __name__ == "__main__":
    main()
