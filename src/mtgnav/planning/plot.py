"""Bird's-eye view of a plan over the points it was made from, and the ``mtgnav plan`` command.

Drawn in the robot frame as ``mtgnav.figures`` draws it: x (forward) up, y (left) to the
left, metres on both axes. Grey: the newest scan's returns; red: the obstacle returns the
safety check used; green: clear paths; orange: blocked paths, solid up to their clear length,
dotted beyond, a cross where the robot's disc meets an obstacle; blue, thick: the chosen path;
a star: the goal. Under it all, for a model with a traversability head, its predicted grid:
green where it predicts traversable ground, light grey where not, and thin grey lines for the
paths before refinement. Matplotlib runs without pyplot (Agg canvas); files are written
atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from mtgnav._io import atomic_path, atomic_write_json, claim_outputs, removed_on_error, writable_dir
from mtgnav.figures import TRAVERSABILITY_CMAP, draw_traversability
from mtgnav.planning.planner import Plan, Planner
from mtgnav.planning.safety import SafetyConfig, truncate_paths, visible_obstacles
from mtgnav.sensors.scan import Observation
from mtgnav.spec import SensorSpec


def _xy(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Plot coordinates (horizontal, vertical) of robot-frame points (..., 2): (y, x); the
    horizontal axis is inverted, so that y (left) is to the left."""
    return p[..., 1], p[..., 0]


def plan_figure(
    plan: Plan,
    obs: Observation,
    sensor: SensorSpec,
    safety: SafetyConfig | None = None,
    path: str | os.PathLike | None = None,
    dpi: int = 120,
) -> Figure:
    """Draw ``plan`` over the returns of ``obs`` (see the module docstring); write a PNG to
    ``path`` when given. Returns the figure."""
    safety = safety or SafetyConfig()
    fig = Figure(figsize=(9, 7))
    ax = fig.add_subplot()
    if plan.traversability is not None:
        draw_traversability(ax, plan.traversability)
    if plan.unrefined is not None:
        before = np.concatenate([np.zeros((len(plan.unrefined), 1, 2)), plan.unrefined], axis=1)
        for k in range(len(before)):
            ax.plot(*_xy(before[k]), c="0.45", lw=0.8)
    scan = obs.ranges[-1]
    pts = obs.geometry.directions()[scan > 0] * scan[scan > 0, None]  # (N, 3)
    ax.scatter(*_xy(pts[:, :2]), s=0.5, c="0.6", lw=0)
    ax.scatter(*_xy(visible_obstacles(obs, sensor, safety)), s=1.5, c="tab:red", lw=0)
    origin = np.zeros((len(plan.raw_trajectories), 1, 2), np.float32)
    full = np.concatenate([origin, plan.raw_trajectories], axis=1)
    cut = np.concatenate([origin, truncate_paths(plan.raw_trajectories, plan.clear_length)], 1)
    for k in range(len(full)):
        if plan.blocked[k]:
            ax.plot(*_xy(cut[k]), c="tab:orange", lw=1.5)
            ax.plot(*_xy(full[k]), c="tab:orange", lw=1, ls=":")
            ax.plot(*_xy(cut[k, -1]), marker="x", c="k", ms=7, mew=2)
        else:
            ax.plot(*_xy(full[k]), c="tab:green", lw=1.5)
    if plan.chosen is not None:
        ax.plot(*_xy(full[plan.chosen]), c="tab:blue", lw=3.5)
    if plan.goal is not None:
        ax.plot(*_xy(plan.goal), marker="*", c="gold", mec="k", ms=16, ls="none")
    handles = [
        Line2D([], [], c="0.6", marker=".", ls="none", label="lidar returns (newest scan)"),
        Line2D([], [], c="tab:red", marker=".", ls="none", label="visible obstacles"),
        Line2D([], [], c="tab:green", label="clear path"),
        Line2D([], [], c="tab:orange", label="blocked path (dotted past its clear length)"),
        Line2D([], [], c="k", marker="x", ls="none", label="first contact"),
        Line2D([], [], c="tab:blue", lw=3.5, label="chosen path"),
        Line2D([], [], c="gold", mec="k", marker="*", ms=12, ls="none", label="goal"),
    ]
    if plan.traversability is not None:
        handles += [
            Patch(color=TRAVERSABILITY_CMAP(1.0), label="predicted traversable"),
            Patch(color=TRAVERSABILITY_CMAP(0.0), label="predicted not traversable"),
        ]
    if plan.unrefined is not None:
        handles.append(Line2D([], [], c="0.45", lw=0.8, label="paths before refinement"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    ax.plot(0, 0, marker="^", c="k", ms=9)
    near = pts[np.hypot(pts[:, 0], pts[:, 1]) < 25.0, :2]
    shown = np.concatenate([full.reshape(-1, 2), near, np.zeros((1, 2))])
    (x0, y0), (x1, y1) = shown.min(axis=0) - 1.0, shown.max(axis=0) + 1.0
    ax.set_xlim(y1, y0)  # inverted: y (left) to the left
    ax.set_ylim(x0, x1)
    ax.set_aspect("equal")
    ax.set_xlabel("y (left) [m]")
    ax.set_ylabel("x (forward) [m]")
    ax.grid(alpha=0.3)
    clear = int((~plan.blocked).sum())
    ax.set_title(f"{plan.generator}: {plan.status}, {clear} of {len(plan.blocked)} paths clear")
    if path is not None:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight")
    return fig


# What ``plan_command`` writes into its folder: the earlier run's files ``--overwrite`` removes.
PLAN_OUTPUTS = ("plan.json", "plan.png")


def plan_command(
    clouds: list[str | os.PathLike],
    out_dir: str | os.PathLike,
    generator: str = "mtg",
    velocity: tuple[float, float] = (0.0, 0.0),
    goal: tuple[float, float] | None = None,
    overwrite: bool = False,
) -> tuple[Plan, dict[str, Path]]:
    """``mtgnav plan``: plan from 1 .. n_scans PCD files (oldest first) with a generator name,
    checkpoint folder or ``.onnx`` file; writes ``plan.json`` and ``plan.png`` into ``out_dir``.

    Earlier outputs in ``out_dir`` are refused unless ``overwrite`` (which removes them first);
    a failed write (a full disk) leaves neither file.
    """
    from mtgnav.planning.history import sensed_from_clouds

    out = claim_outputs(out_dir, PLAN_OUTPUTS, overwrite)

    backend = "onnx" if str(generator).endswith(".onnx") else "torch"
    planner = Planner(generator, backend=backend)
    sensed = sensed_from_clouds(list(clouds), planner.sensor, velocity, planner.config.cloud)
    plan = planner.plan(sensed, goal)
    paths = {"json": out / "plan.json", "png": out / "plan.png"}
    record = plan.to_json() | {"clouds": [os.fspath(c) for c in clouds], "velocity": list(velocity)}
    writable_dir(out)
    with removed_on_error(out, PLAN_OUTPUTS):
        atomic_write_json(paths["json"], record)
        plan_figure(plan, sensed.observation, planner.sensor, planner.config.safety, paths["png"])
    return plan, paths
