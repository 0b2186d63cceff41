"""Paths refined on what the model sees: a few gradient steps against its predicted ground.

A model with a traversability head predicts the signed distance to non-traversable ground
around the robot (``Generated.traversability``). ``refine_paths`` moves each generated path's
waypoints down the training traversability term evaluated on that prediction (the mean hinge
max(0, margin - sdf) at ``samples`` points per segment, ``models.losses.traversability_loss``)
while a shape term keeps every step (waypoint minus the one before, the robot first) near the
original's::

    E(w) = sum_p max(0, margin - sdf(p)) / samples + shape_weight * sum_t |dw_t - dw0_t|^2

plain gradient descent, ``steps`` steps of ``step_size``. NumPy only (the ONNX planner uses it
without torch); the field is sampled bilinearly as torch's ``grid_sample`` samples it
(``align_corners=False``, border values off the grid), so the gradient is the training term's.
A path already clear by ``margin`` everywhere is left exactly as it was.

``offwalk_share`` is each path's predicted off-walkway share: the share of its length on cells
the head predicts non-traversable (logit <= 0), for the navigator's traversability critic.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from mtgnav.config import ConfigError
from mtgnav.generators.api import TraversabilityGrid
from mtgnav.metrics import local_non_traversable_paths
from mtgnav.world.grid import GridFrame

OFFWALK_STEP = 0.1  # [m] path sampling of the off-walkway share (an eighth of a 0.8 m cell)


@dataclass(frozen=True)
class RefineConfig:
    """The refinement of generated paths on a predicted grid (module docstring)."""

    enabled: bool = True  # refine when the generator predicts a grid
    steps: int = 10
    step_size: float = 0.1  # [m per unit gradient]
    margin: float = 0.5  # [m] the training term's (robot radius + clearance)
    samples: int = 4  # points per segment, the origin's included, as in training
    shape_weight: float = 1.0  # [1/m] of the squared step deviations

    def __post_init__(self) -> None:
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 0:
            raise ConfigError(f"RefineConfig.steps must be an integer >= 0, got {self.steps!r}")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            raise ConfigError(f"RefineConfig.samples must be an integer >= 1, got {self.samples!r}")
        for name in ("step_size", "margin", "shape_weight"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"RefineConfig.{name} must be finite and >= 0, got {value!r}")


def sample_bilinear(
    field: np.ndarray, frame: GridFrame, pts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Values and gradients [per m] of a robot-frame grid field at points.

    As ``grid_sample(..., mode="bilinear", padding_mode="border", align_corners=False)``: cell
    centres hold the values, coordinates are clamped to the outermost centres (so the gradient
    across the clamp is 0). field (H, W) on ``frame`` (rows x); pts (..., 2) -> values (...),
    gradient (..., 2) d/dx, d/dy.
    """
    h, w = field.shape
    rows, cols = frame.row_col(np.asarray(pts, dtype=np.float64))
    r = rows - 0.5
    c = cols - 0.5
    r_in = (r >= 0) & (r <= h - 1)
    c_in = (c >= 0) & (c <= w - 1)
    r = np.clip(r, 0, h - 1)
    c = np.clip(c, 0, w - 1)
    r0 = np.minimum(np.floor(r).astype(np.int64), max(h - 2, 0))
    c0 = np.minimum(np.floor(c).astype(np.int64), max(w - 2, 0))
    r1, c1 = np.minimum(r0 + 1, h - 1), np.minimum(c0 + 1, w - 1)
    fr, fc = r - r0, c - c0
    f00, f01 = field[r0, c0], field[r0, c1]
    f10, f11 = field[r1, c0], field[r1, c1]
    top = f00 + fc * (f01 - f00)
    bottom = f10 + fc * (f11 - f10)
    value = top + fr * (bottom - top)
    d_row = np.where(r_in, bottom - top, 0.0)
    d_col = np.where(c_in, (f01 - f00) + fr * ((f11 - f10) - (f01 - f00)), 0.0)
    grad = np.zeros((*value.shape, 2))
    grad[..., 0 if frame.rows == "x" else 1] = d_row / frame.resolution
    grad[..., 1 if frame.rows == "x" else 0] = d_col / frame.resolution
    return value, grad


@lru_cache(maxsize=16)
def densify_matrix(t: int, n: int) -> np.ndarray:
    """(T n, T) the linear map from waypoints to the points of ``models.losses.densify``: point
    j of segment s sits at w_{s-1} + (j + 1) / n (w_s - w_{s-1}), w_{-1} the origin (0).
    Cached: treat it as read-only."""
    d = np.zeros((t * n, t))
    frac = np.arange(1, n + 1) / n
    for s in range(t):
        d[s * n : (s + 1) * n, s] = frac
        if s > 0:
            d[s * n : (s + 1) * n, s - 1] = 1 - frac
    return d


def hinge_energy(
    trajs: np.ndarray, sdf: np.ndarray, frame: GridFrame, margin: float, samples: int
) -> tuple[np.ndarray, np.ndarray]:
    """The traversability term of each path and its gradient on the waypoints.

    trajs (..., K, T, 2) robot frame [m], sdf (H, W) on ``frame`` -> energy (..., K) (the sum of
    max(0, margin - sdf) over the T samples points, divided by ``samples``) and its gradient
    (..., K, T, 2).
    """
    trajs = np.asarray(trajs, dtype=np.float64)
    d = densify_matrix(trajs.shape[-2], samples)  # (T n, T)
    pts = d @ trajs  # (..., K, T n, 2)
    value, grad = sample_bilinear(sdf, frame, pts)
    active = value < margin
    energy = np.where(active, margin - value, 0.0).sum(axis=-1) / samples
    g_pts = np.where(active[..., None], -grad, 0.0) / samples  # dE/dp (..., K, T n, 2)
    return energy, d.T @ g_pts


def refine_paths(
    trajs: np.ndarray, sdf: np.ndarray, frame: GridFrame, cfg: RefineConfig | None = None
) -> np.ndarray:
    """Paths (..., K, T, 2) moved ``cfg.steps`` gradient steps down the module docstring's E on
    the predicted signed distance ``sdf`` (H, W) of ``frame``; float32 like generated paths."""
    cfg = cfg or RefineConfig()
    w0 = np.asarray(trajs, dtype=np.float64)
    t = w0.shape[-2]
    # steps dw = A w (A: differences, the origin first); d/dw sum_t |A (w - w0)|_t^2 = 2 A^T A
    diff = np.eye(t) - np.eye(t, k=-1)
    shape = 2 * cfg.shape_weight * diff.T @ diff  # (T, T)
    w = w0.copy()
    for _ in range(cfg.steps):
        _, g = hinge_energy(w, sdf, frame, cfg.margin, cfg.samples)
        w = w - cfg.step_size * (g + shape @ (w - w0))
    return w.astype(np.float32)


def offwalk_share(trajs: np.ndarray, grid: TraversabilityGrid) -> np.ndarray:
    """(..., K) share of each path's length (from the robot, sampled every ``OFFWALK_STEP``) on
    cells predicted non-traversable (logit <= 0) or off the predicted grid. trajs (..., K, T, 2)
    robot frame [m]."""
    return local_non_traversable_paths(trajs, grid.logits, grid.frame, OFFWALK_STEP)
