"""Bird's-eye-view figures like the paper's qualitative figure, and a confidence figure.

Panels are drawn in the robot frame with x (forward) up and y (left) to the left: the true
local map coloured by class (non-traversable cells darkened), the newest scan's middle rings
(cyan), the ground truth (gold), the task's field of view out to its horizon, and one
method's paths (and, dashed, the boundary of what a model with a traversability head predicts
traversable); each figure carries a legend, and the y axis (left) is mirrored so that left is
drawn on the left. Confidence uses one [0, 1] colour scale for every method. Matplotlib runs
without pyplot
(Agg canvas); PNGs are written atomically.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import ListedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from mtgnav._io import atomic_path
from mtgnav.generators.api import TraversabilityGrid, generate_for
from mtgnav.spec import TaskSpec
from mtgnav.world.classes import CLASS_COLORS, traversable_lut
from mtgnav.world.localgrid import LocalGridConfig, crop_classes

if TYPE_CHECKING:
    from mtgnav.generators.frame import EvalFrame


def _figure_grid() -> LocalGridConfig:
    return LocalGridConfig(x_range=(-2.0, 18.0), y_range=(-12.0, 12.0), resolution=0.1)


@dataclass
class FramePanel:
    """What one panel shows besides the paths.

    Attributes:
        classes: (H, W) uint8 true classes on ``grid`` (rows forward x, columns left y).
        grid: the robot-frame grid of ``classes``.
        task: its profile decides which cells are shaded as non-traversable; its field of view
            and horizon are outlined.
        lidar_xy: (N, 2) robot-frame lidar points [m].
        gt: (G, T, 2) ground-truth paths [m].
        label: panel title prefix, e.g. the frame id.
    """

    classes: np.ndarray
    grid: LocalGridConfig
    task: TaskSpec
    lidar_xy: np.ndarray
    gt: np.ndarray
    label: str = ""


def frame_panel(
    frame: EvalFrame, task: TaskSpec, grid: LocalGridConfig | None = None, ring_deg: float = 1.0
) -> FramePanel:
    """Panel of an ``EvalFrame``: the map crop around its pose and the newest scan's rings
    within +-``ring_deg`` of horizontal (the middle rings of a VLP-16)."""
    grid = grid or _figure_grid()
    obs = frame.observation
    rings = np.abs(obs.geometry.elevations) <= np.deg2rad(ring_deg) + 1e-9
    r = obs.ranges[-1][rings]  # (r, W)
    xyz = obs.geometry.directions()[rings] * r[..., None]
    return FramePanel(
        crop_classes(frame.world, frame.pose, grid),
        grid,
        task,
        xyz[r > 0][:, :2],
        frame.gt_paths,
        frame.frame_id,
    )


def _draw(ax, panel: FramePanel, paths: np.ndarray, colors: Sequence[Any], title: str) -> None:
    g = panel.grid
    rgb = CLASS_COLORS[panel.classes].astype(np.float32) / 255.0
    rgb[~traversable_lut(panel.task.profile)[panel.classes]] *= 0.55
    xmin, xmax, ymin, ymax = g.frame.extent
    extent = (ymin, ymax, xmin, xmax)  # image columns follow y, rows x
    ax.imshow(rgb, origin="lower", extent=extent, interpolation="nearest")
    ax.scatter(panel.lidar_xy[:, 1], panel.lidar_xy[:, 0], s=1.5, c="cyan", lw=0)
    origin = np.zeros((1, 2))
    for p in panel.gt:
        q = np.concatenate([origin, p])
        ax.plot(q[:, 1], q[:, 0], color="gold", lw=2.5, alpha=0.8)
    for p, c in zip(paths, colors, strict=True):
        q = np.concatenate([origin, p])
        ax.plot(q[:, 1], q[:, 0], color=c, lw=1.4, marker="o", ms=1.5)
    half, reach = panel.task.half_fov, panel.task.horizon
    ang = np.linspace(-half, half, 61)  # the field of view out to the horizon
    fov = np.concatenate([[[0.0, 0.0]], reach * np.stack([np.cos(ang), np.sin(ang)], 1), [[0, 0]]])
    ax.plot(fov[:, 1], fov[:, 0], color="white", lw=0.6, ls="--", alpha=0.7)
    ax.plot([0], [0], marker="^", color="white", mec="black", ms=7)
    ax.set_xlim(g.y_range[1], g.y_range[0])  # y to the left
    ax.set_ylim(*g.x_range)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=8)
    ax.tick_params(labelsize=6)
    ax.set_xlabel(Y_LABEL, fontsize=6)
    ax.set_ylabel(X_LABEL, fontsize=6)


# Axis labels: the robot frame drawn as the robot sees it, forward up, so y (left) grows to the
# left and its axis reads right to left.
X_LABEL = "x [m], forward"
Y_LABEL = "y [m], left (axis mirrored: left is left)"
# Confidence colours: one scale, [0, 1], for every method (no yellow: that is the ground truth).
CONFIDENCE_CMAP = ListedColormap(colormaps["cool"](np.linspace(0.4, 1.0, 256)), "confidence")
CONFIDENCE_NORM = Normalize(0.0, 1.0)


# The predicted grid: light grey (non-traversable) to pale green (traversable) by probability.
TRAVERSABILITY_CMAP = ListedColormap(
    np.linspace([0.93, 0.93, 0.93], [0.62, 0.86, 0.58], 256), "traversability"
)


HEAD_CONTOUR = "magenta"  # the predicted traversable boundary over a true map


def draw_traversability(ax, grid: TraversabilityGrid, image: bool = True) -> None:
    """Draw a predicted grid in the robot frame drawn forward up (horizontal axis y, vertical
    x, as every figure of mtgnav): with ``image`` the probability of traversable ground
    (``TRAVERSABILITY_CMAP``) under what follows and its 0.5 contour in green; without, only
    that contour, dashed in ``HEAD_CONTOUR`` (over a true map)."""
    prob = 1.0 / (1.0 + np.exp(-np.asarray(grid.logits, np.float64)))  # (H, W), rows x
    xmin, xmax, ymin, ymax = grid.frame.extent
    if image:
        ax.imshow(
            prob,
            origin="lower",
            extent=(ymin, ymax, xmin, xmax),
            cmap=TRAVERSABILITY_CMAP,
            vmin=0,
            vmax=1,
            zorder=0.5,
        )
    if prob.min() < 0.5 < prob.max():
        centres = grid.frame.centres()  # (H, W, 2)
        ax.contour(
            centres[..., 1],
            centres[..., 0],
            prob,
            levels=[0.5],
            colors="tab:green" if image else HEAD_CONTOUR,
            linewidths=0.8,
            linestyles="solid" if image else "dashed",
            zorder=1,
        )


def _legend(
    fig: Figure,
    extra: Sequence[tuple[str, Any]] = (),
    dashed: Sequence[tuple[str, Any]] = (),
) -> None:
    """What the panels' marks mean, once per figure, below the panels (``extra``: paths by
    label and colour; ``dashed``: dashed lines)."""
    handles = [
        Line2D([], [], color="gold", lw=2.5, label="ground truth"),
        Line2D([], [], color="cyan", marker=".", ls="", label="lidar, middle rings"),
        Line2D([], [], color="grey", ls="--", lw=0.8, label="field of view to the horizon"),
        Line2D([], [], color="white", mec="black", marker="^", ls="", label="robot"),
        Patch(color=CLASS_COLORS[1] / 255.0 * 0.55, label="darker: not traversable"),
        *[Line2D([], [], color=c, lw=1.4, marker="o", ms=2, label=t) for t, c in extra],
        *[Line2D([], [], color=c, lw=0.8, ls="--", label=t) for t, c in dashed],
    ]
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=min(len(handles), 4),
        fontsize=6,
        frameon=False,
        bbox_to_anchor=(0.5, -0.02),
    )


def _save(fig: Figure, path: str | os.PathLike, dpi: int) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight")


def save_bev_figure(
    path: str | os.PathLike,
    panels: Sequence[FramePanel],
    methods: dict[str, Sequence[np.ndarray]],
    dpi: int = 110,
    grids: dict[str, Sequence[TraversabilityGrid | None]] | None = None,
) -> None:
    """Grid of panels, one row per frame and one column per method.

    ``methods[name][i]`` holds that method's trajectories (K, T, 2) on ``panels[i]``;
    ``grids[name][i]`` its predicted traversability grid there (a model with a head), drawn
    as the dashed boundary of what it predicts traversable.
    """
    grids = grids or {}
    if not panels or not methods:
        raise ValueError("need at least one panel and one method")
    for name, trajs in methods.items():
        if len(trajs) != len(panels):
            raise ValueError(
                f"method {name!r} has {len(trajs)} trajectory sets, {len(panels)} panels"
            )
    rows, cols = len(panels), len(methods)
    fig = Figure(figsize=(2.6 * cols, 2.4 * rows + 0.6))
    axes = fig.subplots(rows, cols, squeeze=False)
    palette = colormaps["tab10"]
    for i, panel in enumerate(panels):
        for j, (name, trajs) in enumerate(methods.items()):
            colors = [palette(k % 10) for k in range(len(trajs[i]))]
            _draw(axes[i, j], panel, np.asarray(trajs[i]), colors, name)
            head = grids.get(name, [None] * rows)[i]
            if head is not None:
                draw_traversability(axes[i, j], head, image=False)
                axes[i, j].set_xlim(panel.grid.y_range[1], panel.grid.y_range[0])
                axes[i, j].set_ylim(*panel.grid.x_range)
        if panel.label:
            axes[i, 0].annotate(
                panel.label,
                xy=(-0.45, 0.5),
                xycoords="axes fraction",
                rotation=90,
                ha="center",
                va="center",
                fontsize=7,
                fontweight="bold",
            )
    generated = any(len(t) for trajs in methods.values() for t in trajs)  # not `data show`
    extra = [("generated path k (one colour each)", palette(0))] if generated else []
    heads = any(g is not None for gs in grids.values() for g in gs)
    _legend(fig, extra, dashed=[("predicted traversable boundary", HEAD_CONTOUR)] if heads else [])
    _save(fig, path, dpi)


def save_confidence_figure(
    path: str | os.PathLike,
    panel: FramePanel,
    trajectories: np.ndarray,
    confidence: np.ndarray,
    title: str = "",
    dpi: int = 120,
) -> None:
    """One panel with trajectories (K, T, 2) coloured by confidence (K,) in [0, 1] on the scale
    every method shares (``CONFIDENCE_CMAP``: blue low, magenta high) and a colour bar."""
    conf = np.clip(np.asarray(confidence, dtype=np.float64), 0.0, 1.0)
    cmap, norm = CONFIDENCE_CMAP, CONFIDENCE_NORM
    fig = Figure(figsize=(3.8, 4.0))
    ax = fig.subplots()
    _draw(ax, panel, np.asarray(trajectories), list(cmap(norm(conf))), title or panel.label)
    bar = fig.colorbar(ScalarMappable(norm, cmap), ax=ax, shrink=0.8)
    bar.set_label("confidence (same scale for all methods)", fontsize=7)
    bar.ax.tick_params(labelsize=6)
    _legend(fig)
    _save(fig, path, dpi)


def choose_frames(
    records: Sequence[dict[str, Any]], n: int = 2, occlusion_threshold: float = 0.2
) -> dict[str, list[str]]:
    """Interesting frame ids from per-frame records (``harness`` format, in memory or read back
    from results.json), n per kind: ``junction`` (most ground-truth paths), ``narrow`` (least
    clearance at the robot), ``occlusion`` (largest occluded share, >= ``occlusion_threshold``).
    Frames without ground truth are never chosen; missing values (None, NaN) never qualify."""
    frames: dict[str, dict[str, Any]] = {}
    for r in records:
        frames.setdefault(r["frame_id"], r)
    rows = [r for r in frames.values() if r["n_gt"] > 0]

    def top(key: str, reverse: bool, floor: float = -math.inf) -> list[str]:
        vals = {r["frame_id"]: math.nan if r.get(key) is None else float(r[key]) for r in rows}
        pool = [f for f, v in vals.items() if math.isfinite(v) and v >= floor]
        return sorted(pool, key=lambda f: vals[f], reverse=reverse)[:n]

    return {
        "junction": top("n_gt", True),
        "narrow": top("clearance_m", False),
        "occlusion": top("occlusion", True, occlusion_threshold),
    }


def render_qualitative(
    generators: Sequence[Any],
    frames: Sequence[Any],
    out_dir: str | os.PathLike,
    task: TaskSpec,
    grid: LocalGridConfig | None = None,
    kinds: Sequence[str] | None = None,
) -> list[str]:
    """Run every generator on the frames (``EvalFrame``) of ``task``; save ``bev.png`` (frames x
    methods, each row named by ``kinds[i]``, e.g. "junction", and the frame id) and
    ``confidence_<method>.png`` (first frame) for methods that report confidence.
    Returns the written file names."""
    panels = [frame_panel(f, task, grid) for f in frames]
    for i, panel in enumerate(panels):
        if kinds is not None and kinds[i]:
            panel.label = f"{kinds[i]}: {panel.label}"
    outputs = {g.name: [generate_for(g, f) for f in frames] for g in generators}
    save_bev_figure(
        os.path.join(out_dir, "bev.png"),
        panels,
        {name: [o.trajectories for o in outs] for name, outs in outputs.items()},
        grids={name: [o.traversability for o in outs] for name, outs in outputs.items()},
    )
    written = ["bev.png"]
    for name, outs in outputs.items():
        if outs[0].confidence is not None:
            fname = f"confidence_{name}.png"
            save_confidence_figure(
                os.path.join(out_dir, fname), panels[0], outs[0].trajectories, outs[0].confidence
            )
            written.append(fname)
    return written


def save_map_preview(
    m: Any, path: str | os.PathLike, profile: str | None = None, dpi: int = 120
) -> dict[str, float]:
    """A colour picture of a ``SemanticMap`` (north up, metres on the axes) with a legend of
    the classes it holds and a histogram of their shares; with ``profile``, cells that robot
    may not cross are darkened. Returns the share of each class present."""
    from mtgnav.world.classes import CLASS_NAMES

    counts = np.bincount(m.classes.ravel(), minlength=len(CLASS_NAMES))
    shares = counts / max(counts.sum(), 1)
    present = [i for i in range(len(CLASS_NAMES)) if counts[i]]
    rgb = CLASS_COLORS[m.classes].astype(np.float32) / 255.0
    if profile is not None:
        rgb[~traversable_lut(profile)[m.classes]] *= 0.55
    xmin, xmax, ymin, ymax = m.extent
    fig = Figure(figsize=(9.0, 5.6))
    ax, hist = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2.2, 1.0]})
    ax.imshow(rgb, origin="lower", extent=(xmin, xmax, ymin, ymax), interpolation="nearest")
    ax.set_xlabel("x [m], east", fontsize=8)
    ax.set_ylabel("y [m], north", fontsize=8)
    ax.set_title(f"{m.name}: {m.shape[1]} x {m.shape[0]} cells at {m.resolution:g} m", fontsize=9)
    ax.tick_params(labelsize=7)
    colours = [CLASS_COLORS[i] / 255.0 for i in present]
    patches = [Patch(color=c, label=CLASS_NAMES[i]) for i, c in zip(present, colours, strict=True)]
    ax.legend(handles=patches, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    ypos = np.arange(len(present))
    hist.barh(ypos, [100 * shares[i] for i in present], color=colours, edgecolor="black", lw=0.4)
    hist.set_yticks(ypos, [CLASS_NAMES[i] for i in present], fontsize=7)
    hist.invert_yaxis()
    hist.set_xlabel("share of cells [%]", fontsize=8)
    hist.tick_params(labelsize=7)
    for y, i in zip(ypos, present, strict=True):
        hist.text(100 * shares[i], y, f" {100 * shares[i]:.1f}%", va="center", fontsize=6)
    if profile is not None:
        hist.set_title(f"darker on the map: not traversable for {profile!r}", fontsize=7)
    fig.tight_layout()
    _save(fig, path, dpi)
    return {CLASS_NAMES[i]: float(shares[i]) for i in present}
