"""PNG figures of a plan for a flight-dynamics engineer (``msfi report``): the trajectory with the
flyby points, the convergence history (the paper's Fig. 6), and the servicer's semimajor axis,
eccentricity, argument of perigee and cumulative dv over time (Fig. 7). Needs matplotlib."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from msfi_core.astro import kepler
from msfi_core.astro.constants import R_EARTH
from msfi_core.plans.trajectory import impulse_events, sample_plan


def _servicer_state(plan, scenario):
    if scenario is not None:
        return scenario.servicer.r0, scenario.servicer.v0
    sv = plan.get("servicer")
    if not sv:
        raise ValueError("the plan has no servicer state: pass the scenario")
    return np.asarray(sv["r_km"], float), np.asarray(sv["v_km_s"], float)


def write_report(plan: dict, out_dir: Path, scenario=None) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    r0, v0 = _servicer_state(plan, scenario)
    t, r, v = sample_plan(r0, v0, plan, step_s=30.0)
    th = t / 3600.0
    flyby_h = [leg["flyby_s"] / 3600.0 for leg in plan["legs"]]
    title = (f"{plan['scenario']} - {plan['method']} - dv {plan['total_dv_m_s']:.1f} m/s, "
             f"{plan['fuel_kg']:.1f} kg, {plan['mission_time_h']:.1f} h"
             f"{'' if plan['feasible'] else ' (NOT feasible)'}")
    paths = []

    # 1. trajectory
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    u, w = np.mgrid[0:2 * np.pi:40j, 0:np.pi:20j]
    ax.plot_wireframe(R_EARTH * np.cos(u) * np.sin(w), R_EARTH * np.sin(u) * np.sin(w), R_EARTH * np.cos(w),
                      color="0.8", linewidth=0.3)
    ax.plot(r[:, 0], r[:, 1], r[:, 2], linewidth=0.6, label="servicer")
    for k, leg in enumerate(plan["legs"], start=1):
        p = leg["flyby"]["r_km"]
        ax.scatter(*p, color="red", s=18)
        ax.text(p[0], p[1], p[2], f" {k}:{leg['target']}", fontsize=8)
    ax.set_xlabel("x GCRF [km]")
    ax.set_ylabel("y [km]")
    ax.set_zlabel("z [km]")
    ax.set_box_aspect((1, 1, 1))
    ax.set_title(title, fontsize=9)
    paths.append(out_dir / "trajectory.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    # 2. convergence
    hist = plan.get("stats", {}).get("history") or []
    fig, ax = plt.subplots(figsize=(8, 4.5))
    if hist:
        ax.semilogy(np.arange(1, len(hist) + 1), hist)
        ff = plan["stats"].get("first_feasible_generation")
        if ff:
            ax.axvline(ff, color="green", linestyle="--", label=f"first feasible: generation {ff}")
            ax.legend()
    ax.set_xlabel("generation")
    ax.set_ylabel("best penalised objective J~ [kg + penalties]")
    ax.set_title("convergence - " + title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    paths.append(out_dir / "convergence.png")
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    # 3. elements and cumulative dv
    el = kepler.state_to_elements(r, v)
    events = impulse_events(plan)
    cum_t = [0.0] + [e[0] / 3600.0 for e in events]
    cum_dv = np.cumsum([0.0] + [float(np.linalg.norm(e[1])) * 1000.0 for e in events])
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    axes[0].plot(th, el["a"])
    axes[0].set_ylabel("a [km]")
    axes[1].plot(th, el["e"])
    axes[1].set_ylabel("e")
    axes[2].plot(th, np.degrees(el["argp"]), ".", markersize=1)
    axes[2].set_ylabel("arg. of perigee [deg]")
    axes[3].step(cum_t, cum_dv, where="post")
    axes[3].set_ylabel("cumulative dv [m/s]")
    axes[3].set_xlabel("time since epoch [h]")
    for a in axes:
        for f in flyby_h:
            a.axvline(f, color="0.6", linewidth=0.6, linestyle=":")
        a.grid(True, alpha=0.3)
    axes[0].set_title(title, fontsize=9)
    paths.append(out_dir / "elements.png")
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
