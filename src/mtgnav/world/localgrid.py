"""Robot-centred, heading-aligned crops of a world's traversability, for losses and figures.

The grid is defined in the robot frame: row ``i`` holds forward distance
``x = x_range[0] + (i + 0.5) * resolution`` and column ``j`` holds lateral offset
``y = y_range[0] + (j + 0.5) * resolution`` (y to the left); ``LocalGridConfig.frame`` is its
``GridFrame``, the one place that indexing lives. A model's traversability loss samples the
distance field of this grid at its waypoints (see ``models.losses``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtgnav.config import ConfigError
from mtgnav.world.grid import GridFrame, SemanticMap, local_grid_points, sample_field

MAX_CELLS = 4_000_000  # local-grid cells (a 400 m square at 0.2 m); one field per sample


@dataclass(frozen=True)
class LocalGridConfig:
    """Extent and resolution of the local grid (robot frame) [m]."""

    x_range: tuple[float, float] = (-10.0, 30.0)
    y_range: tuple[float, float] = (-20.0, 20.0)
    resolution: float = 0.2

    def __post_init__(self) -> None:
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise ConfigError(
                f"LocalGridConfig.resolution (local grid) must be positive, got {self.resolution}"
            )
        for name, (lo, hi) in (("x_range", self.x_range), ("y_range", self.y_range)):
            if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
                raise ConfigError(
                    f"LocalGridConfig.{name} (local grid) must be increasing, got {(lo, hi)}"
                )
        cells = (
            (self.x_range[1] - self.x_range[0])
            / self.resolution
            * ((self.y_range[1] - self.y_range[0]) / self.resolution)
        )
        if cells > MAX_CELLS:
            raise ConfigError(
                f"LocalGridConfig: {cells:.4g} cells at resolution {self.resolution} m, more than "
                f"the bound {MAX_CELLS:,}"
            )

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) = (rows along x, columns along y)."""
        nx = int(round((self.x_range[1] - self.x_range[0]) / self.resolution))
        ny = int(round((self.y_range[1] - self.y_range[0]) / self.resolution))
        return nx, ny

    @property
    def frame(self) -> GridFrame:
        """The grid's cells in the robot frame (rows follow x forward, columns y left)."""
        return GridFrame((self.x_range[0], self.y_range[0]), self.resolution, self.shape, "x")


def crop_distance_field(
    m: SemanticMap, pose: np.ndarray, grid: LocalGridConfig, profile: str = "sidewalk"
) -> np.ndarray:
    """(H, W) float32 distance [m] to the nearest non-traversable cell, on the local grid."""
    pts = local_grid_points(pose, grid.frame)
    return sample_field(m, m.distance_field(profile), pts, outside=0.0).astype(np.float32)


def crop_classes(m: SemanticMap, pose: np.ndarray, grid: LocalGridConfig) -> np.ndarray:
    """(H, W) uint8 class of the map cell under each local-grid cell centre (nearest)."""
    pts = local_grid_points(pose, grid.frame)
    return m.lookup(pts)
