"""PNG figures of a plan for a flight-dynamics engineer (``msfi report``): the trajectory with the
flyby points, the convergence history (the paper's Fig. 6), the servicer's semimajor axis,
eccentricity, argument of perigee and cumulative dv over time (Fig. 7), and the
relative motion about each flyby in the target's local frame (radial, along-track, cross-track),
with the keep-out sphere, the standoff, the closest approach and the sun. Needs matplotlib."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from msfi_core.astro import dynamics, j2, kepler
from msfi_core.astro.constants import R_EARTH
from msfi_core.astro.sun import sun_direction
from msfi_core.plans.scene import plan_scene
from msfi_core.plans.trajectory import impulse_events, sample_plan


def _servicer_state(plan, scenario):
    if scenario is not None:
        return scenario.servicer.r0, scenario.servicer.v0
    sv = plan.get("servicer")
    if not sv:
        raise ValueError("the plan has no servicer state: pass the scenario")
    return np.asarray(sv["r_km"], float), np.asarray(sv["v_km_s"], float)


def relative_motion(plan: dict, k: int, targets=None, span_s: float = 120.0, step_s: float = 0.5):
    """The servicer's motion relative to leg k's target (0-based) about its flyby: (t since the
    flyby (s), positions (n, 3) km in the target's local frame at the flyby: radial, along-track,
    cross-track). The servicer coasts from its flyby state in the plan's model; the target is
    targets[id].states (astro/targets.py) if given, else a straight line from its flyby state."""
    leg = plan["legs"][k]
    fb, t_e = leg["flyby"], float(leg["flyby_s"])
    model = dynamics.of_plan(plan)
    pole = j2.pole_at(_clock(plan)) if model.needs_pole else None
    dt = np.arange(-span_s, span_s + 0.5 * step_s, step_s)
    rs, _ = model.propagate(np.asarray(fb["r_km"], float), np.asarray(fb["v_servicer_km_s"], float), dt, pole,
                           t0=t_e)
    rt0, vt0 = np.asarray(fb["r_target_km"], float), np.asarray(fb["v_target_km_s"], float)
    if targets is not None and leg["target"] in targets:
        rt, _ = targets[leg["target"]].states(t_e + dt)
    else:
        rt = rt0 + dt[:, None] * vt0
    up = rt0 / np.linalg.norm(rt0)
    cross = np.cross(rt0, vt0)
    cross /= np.linalg.norm(cross)
    frame = np.array([up, np.cross(cross, up), cross])
    return dt, (np.asarray(rs).reshape(-1, 3) - np.asarray(rt).reshape(-1, 3)) @ frame.T, frame


def _clock(plan):
    from msfi_core.astro.timescales import MissionClock
    return MissionClock.from_iso(plan["epoch"])


def _flybys_figure(plan, scenario, path, plt) -> None:
    """The relative motion about every flyby (relative_motion): radial against cross-track, the
    plane of the standoff's offset, with the keep-out circle and the closest approach."""
    legs = plan["legs"]
    cols = min(4, max(1, len(legs)))
    rows = (len(legs) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.2 * rows), squeeze=False)
    targets = {t.id: t for t in scenario.build_targets()} if scenario is not None else None
    keep_out = float((plan.get("safety") or {}).get("keep_out_km") or 0.0)
    clock = _clock(plan)
    for k, leg in enumerate(legs):
        ax = axes[k // cols][k % cols]
        t, rel, frame = relative_motion(plan, k, targets)
        ax.plot(rel[:, 2], rel[:, 0], linewidth=0.8)
        q = int(np.argmin(np.linalg.norm(rel, axis=1)))
        ax.plot(rel[q, 2], rel[q, 0], "o", color="red", markersize=3)
        ax.plot(0.0, 0.0, "k+")
        if keep_out > 0.0:
            ax.add_patch(plt.Circle((0.0, 0.0), keep_out, fill=False, color="red", linestyle="--", linewidth=0.7))
        sun = frame @ sun_direction(*clock.tt(float(leg["flyby_s"])))
        reach = max(3.0 * float(np.linalg.norm(rel[q])), 2.0 * keep_out, 0.5)
        ax.annotate("", xy=(0.6 * reach * sun[2], 0.6 * reach * sun[0]), xytext=(0.0, 0.0),
                    arrowprops={"arrowstyle": "->", "color": "orange"})
        ax.set_xlim(-reach, reach)
        ax.set_ylim(-reach, reach)
        ax.set_aspect("equal")
        a = leg.get("approach") or {}
        ax.set_title(f"{k + 1}: {leg['target']}  {a.get('distance_km', np.linalg.norm(rel[q])):.3f} km", fontsize=8)
        ax.set_xlabel("cross-track [km]", fontsize=7)
        ax.set_ylabel("radial [km]", fontsize=7)
        ax.tick_params(labelsize=6)
    for k in range(len(legs), rows * cols):
        axes[k // cols][k % cols].axis("off")
    fig.suptitle("relative motion about each flyby (target's frame; red: keep-out, orange: sun)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _trajectory_figure(plan, r, title, path, plt) -> None:
    """The servicer's trajectory (samples r) about the Earth, with the flyby points."""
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
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _scene_figure(scene, title, path, plt) -> None:
    """The plan's scene (plans/scene.py): what RViz or Foxglove show of plan_markers."""
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    u, w = np.mgrid[0:2 * np.pi:40j, 0:np.pi:20j]
    ax.plot_wireframe(R_EARTH * np.cos(u) * np.sin(w), R_EARTH * np.sin(u) * np.sin(w), R_EARTH * np.cos(w),
                      color="0.85", linewidth=0.3)
    seen = set()
    for prim in scene:
        label = None if prim.ns in seen else prim.ns.replace("_", " ")
        seen.add(prim.ns)
        p = prim.points
        if prim.kind == "line":
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=prim.color[:3], linewidth=0.6 if prim.ns == "trajectory" else 1.2,
                    label=label)
        elif prim.kind == "sphere":
            ax.scatter(*p[0], color=prim.color[:3], alpha=max(prim.color[3], 0.3), s=25 if prim.ns == "target" else 60,
                       label=label)
            if prim.ns == "target":
                ax.text(*p[0], f" {prim.label}", fontsize=7)
        else:
            d = p[1] - p[0]
            ax.quiver(*p[0], *d, color=prim.color[:3], linewidth=1.0, arrow_length_ratio=0.3, label=label)
    ax.set_xlabel("x GCRF [km]")
    ax.set_ylabel("y [km]")
    ax.set_zlabel("z [km]")
    ax.set_box_aspect((1, 1, 1))
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(title + "\nthe scene of plan_markers (impulse arrows 20 km per m/s)", fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)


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

    # 1. trajectory, and the scene the node publishes as plan_markers
    paths.append(out_dir / "trajectory.png")
    _trajectory_figure(plan, r, title, paths[-1], plt)
    if plan["legs"]:
        targets = ({t.id: t for t in scenario.build_targets(list(plan["sequence"]))}
                   if scenario is not None else None)
        paths.append(out_dir / "scene.png")
        _scene_figure(plan_scene(plan, r0, v0, targets), title, paths[-1], plt)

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

    # 4. the relative motion about each flyby
    if plan["legs"]:
        paths.append(out_dir / "flybys.png")
        _flybys_figure(plan, scenario, paths[-1], plt)
    return paths


def is_simulation(doc: dict) -> bool:
    """Whether a JSON document is `msfi simulate`'s output (plans/montecarlo.py simulate)."""
    return isinstance(doc, dict) and isinstance(doc.get("runs"), list) and "summary" in doc and "errors" in doc


def write_simulation_report(sim: dict, out_dir: Path) -> list[Path]:
    """The figures of a Monte Carlo (plans/montecarlo.py): the closest approach of every run per leg
    (a box per leg, every run a dot) against the standoff band (0.5-1.5 x) and the keep-out, and the
    distribution of the dv executed over the dv planned."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    s = sim["summary"]
    runs = sim["runs"]
    n_legs = len(runs[0]["legs"]) if runs else 0
    leads = ",".join(f"{x:g}" for x in sim["policy"].get("tcm_lead_h") or []) or "none"
    title = (f"{sim['plan'].get('scenario')} - {s['runs']} runs, tcm leads {leads} h"
             f"{', midcourse' if sim['policy'].get('tcm_midcourse') else ''} - within the band "
             f"{100 * (s['within_band_share'] or 0):.1f} %, keep-out entries {s['keep_out_entries']}, runs lost "
             f"{s.get('lost_runs', 0)}")
    paths = []
    fig, ax = plt.subplots(figsize=(max(6, 1.0 * n_legs + 3), 4.5))
    data = [[d for d in (r["legs"][k]["closest_km"] for r in runs) if d is not None and np.isfinite(d)]
            for k in range(n_legs)]        # a lost flyby (null) is not drawn; the title counts them
    if data:
        ax.boxplot(data, whis=(1, 99), showfliers=False)
        rng = np.random.default_rng(0)
        for k, d in enumerate(data, start=1):
            ax.plot(k + 0.15 * rng.standard_normal(len(d)), d, ".", color="tab:blue", alpha=0.3, markersize=3)
    sto, ko = s["standoff_km"], s["keep_out_km"]
    if sto:
        ax.axhspan(0.5 * sto, 1.5 * sto, color="green", alpha=0.12, label="0.5-1.5 x the standoff")
        ax.axhline(sto, color="green", linewidth=0.8)
    if ko:
        ax.axhspan(0.0, ko, color="red", alpha=0.15, label="keep-out")
    ax.set_yscale("log")
    ax.set_xlabel("leg")
    ax.set_ylabel("closest approach to the target [km]")
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    paths.append(out_dir / "flyby_distances.png")
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    over = [(r["dv_executed_m_s"] / r["dv_planned_m_s"] - 1.0) * 100.0 for r in runs if r["dv_planned_m_s"] > 0]
    ax.hist(over, bins=min(40, max(5, len(over) // 5)))
    ax.set_xlabel("dv executed over dv planned [%]")
    ax.set_ylabel("runs")
    ax.set_title(title, fontsize=8)
    ax.grid(True, alpha=0.3)
    paths.append(out_dir / "dv_overhead.png")
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
