"""The semantic grid map and the one place where map, cell and robot-frame coordinates meet.

Conventions (used everywhere in mtgnav):

- Map frame: x to the east, y to the north, metres. ``classes[row, col]`` covers the square
  ``x in [ox + col*res, ox + (col+1)*res)``, ``y in [oy + row*res, oy + (row+1)*res)`` where
  ``(ox, oy) = origin`` is the map-frame position of the *lower-left corner* of cell (0, 0).
  Rows therefore grow with y (northwards); image files, whose first row is the top, are flipped
  on load and save.
- Robot frame: x forward, y left, z up; a pose is ``(x, y, yaw)`` in the map frame, yaw
  counter-clockwise from the map x axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from mtgnav.errors import MtgnavError
from mtgnav.world.classes import NUM_CLASSES, Cls, traversable_lut


def _ndimage():
    """``scipy.ndimage``, imported on first use: a process that only plans never loads it
    (tens of MB of resident memory)."""
    from scipy import ndimage

    return ndimage


class MapError(MtgnavError, ValueError):
    """A map is malformed or unusable; the message names the file or the problem."""


@dataclass(frozen=True)
class GridFrame:
    """Where the cells of a 2D grid lie in a metric frame: the one grid convention of mtgnav.

    Cell (r, c) is the square of side ``resolution`` whose lower corner sits ``(r, c) *
    resolution`` from ``origin`` along the grid's (row, column) axes. Continuous grid
    coordinates ("grid" below) put cell (r, c) on [r, r + 1) x [c, c + 1), so its centre is at
    (r + 0.5, c + 0.5) and ``floor`` gives the cell.

    Attributes:
        origin: frame (x, y) of the lower corner of cell (0, 0) [m].
        resolution: cell size [m].
        shape: (H, W) rows and columns.
        rows: the frame axis rows follow: ``"y"`` for maps (row = y north, column = x east),
            ``"x"`` for the robot-frame local grid (row = x forward, column = y left).
    """

    origin: tuple[float, float]
    resolution: float
    shape: tuple[int, int]
    rows: Literal["y", "x"] = "y"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise MapError(f"grid resolution must be positive, got {self.resolution}")
        if self.rows not in ("y", "x"):
            raise MapError(f"grid rows must follow 'y' or 'x', got {self.rows!r}")

    @property
    def _axes(self) -> tuple[int, int]:
        """Indices into (x, y) of the axes that rows and columns follow."""
        return (1, 0) if self.rows == "y" else (0, 1)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the whole grid in its frame [m]."""
        size = [0.0, 0.0]
        for axis, n in zip(self._axes, self.shape, strict=True):
            size[axis] = n * self.resolution
        ox, oy = self.origin
        return ox, ox + size[0], oy, oy + size[1]

    def row_col(self, xy: Any) -> tuple[Any, Any]:
        """Continuous row and column coordinates, each (...), of frame points xy (..., 2).

        Uses arithmetic only, so ``xy`` may be a NumPy array or a torch tensor.
        """
        ra, ca = self._axes
        return (
            (xy[..., ra] - self.origin[ra]) / self.resolution,
            (xy[..., ca] - self.origin[ca]) / self.resolution,
        )

    def to_grid(self, xy: np.ndarray) -> np.ndarray:
        """Continuous (row, col) coordinates (..., 2) of frame points xy (..., 2)."""
        return np.stack(self.row_col(np.asarray(xy, dtype=np.float64)), axis=-1)

    def from_grid(self, rc: np.ndarray) -> np.ndarray:
        """Frame (x, y) (..., 2) of continuous (row, col) coordinates (..., 2); the inverse of
        ``to_grid`` (integer coordinates are cell corners: see ``cell_centre``)."""
        rc = np.asarray(rc, dtype=np.float64)
        out = np.empty(rc.shape, dtype=np.float64)
        for i, axis in enumerate(self._axes):
            out[..., axis] = self.origin[axis] + rc[..., i] * self.resolution
        return out

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """Integer (row, col) (..., 2) int64 of the cell under each frame point xy (..., 2);
        off-grid points get off-grid cells (see ``contains``)."""
        return np.floor(self.to_grid(xy)).astype(np.int64)

    def cell_centre(self, rc: np.ndarray) -> np.ndarray:
        """Frame (x, y) (..., 2) of the centres of integer cells rc (..., 2) given as (row, col)."""
        return self.from_grid(np.asarray(rc, dtype=np.float64) + 0.5)

    def contains(self, rc: np.ndarray) -> np.ndarray:
        """(...) bool: whether integer cells rc (..., 2) lie on the grid."""
        rc = np.asarray(rc)
        h, w = self.shape
        return (rc[..., 0] >= 0) & (rc[..., 0] < h) & (rc[..., 1] >= 0) & (rc[..., 1] < w)

    def centres(self) -> np.ndarray:
        """Frame (x, y) (H, W, 2) of the centres of all cells, indexed [row, col]."""
        return self.cell_centre(np.stack(np.indices(self.shape), axis=-1))


@dataclass
class SemanticMap:
    """A 2D grid of semantic classes (``Cls`` values).

    Attributes:
        classes: (H, W) uint8 class index per cell, row = y, col = x.
        resolution: cell size [m].
        origin: map-frame (x, y) of the lower-left corner of cell (0, 0) [m].
        name: free-form label used in messages and manifests.
    """

    classes: np.ndarray
    resolution: float = 0.1
    origin: tuple[float, float] = (0.0, 0.0)
    name: str = "map"
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        c = np.asarray(self.classes)
        if c.ndim != 2 or c.shape[0] < 2 or c.shape[1] < 2:
            raise MapError(
                f"{self.name}: classes must be a 2D array of at least 2x2, got {c.shape}"
            )
        if not np.issubdtype(c.dtype, np.integer):
            raise MapError(f"{self.name}: classes must be integers, got {c.dtype}")
        if c.size and (c.min() < 0 or c.max() >= NUM_CLASSES):
            raise MapError(
                f"{self.name}: class values must lie in [0, {NUM_CLASSES - 1}], "
                f"found {int(c.min())}..{int(c.max())}"
            )
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise MapError(f"{self.name}: resolution must be positive, got {self.resolution}")
        self.classes = np.ascontiguousarray(c, dtype=np.uint8)
        self.origin = (float(self.origin[0]), float(self.origin[1]))

    @property
    def shape(self) -> tuple[int, int]:
        return self.classes.shape  # (H, W)

    @property
    def frame(self) -> GridFrame:
        """Where the cells lie in the map frame (rows follow y)."""
        return GridFrame(self.origin, self.resolution, self.shape, "y")

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) in the map frame [m]."""
        return self.frame.extent

    def lookup(self, xy: np.ndarray, outside: int = int(Cls.UNKNOWN)) -> np.ndarray:
        """Class of the cell under each map-frame point (...,2) -> (...,); ``outside`` off-map."""
        rc = self.frame.world_to_cell(xy)
        inside = self.frame.contains(rc)
        out = np.full(rc.shape[:-1], outside, dtype=np.uint8)
        out[inside] = self.classes[rc[..., 0][inside], rc[..., 1][inside]]
        return out

    def traversable(self, profile: str = "sidewalk") -> np.ndarray:
        """(H, W) bool: cells the robot profile may drive on (cached)."""
        key = ("trav", profile)
        if key not in self._cache:
            self._cache[key] = traversable_lut(profile)[self.classes]
        return self._cache[key]

    def distance_field(self, profile: str = "sidewalk") -> np.ndarray:
        """(H, W) float32 distance [m] from each cell centre to the nearest non-traversable cell.

        Zero on non-traversable cells. Cells outside the map count as non-traversable, so the
        field never claims clearance beyond what the map shows.
        """
        key = ("dist", profile)
        if key not in self._cache:
            trav = np.pad(self.traversable(profile), 1, constant_values=False)
            d = _ndimage().distance_transform_edt(trav)[1:-1, 1:-1] * self.resolution
            self._cache[key] = d.astype(np.float32)
        return self._cache[key]

    def signed_distance_field(self, profile: str = "sidewalk") -> np.ndarray:
        """(H, W) float32 signed distance [m]: positive clearance on traversable cells, minus the
        distance to the nearest traversable cell inside non-traversable ones.

        Unlike the plain distance field, its gradient points out of obstacles everywhere, which
        is what a traversability loss needs to push a path off an obstacle.
        """
        key = ("sdf", profile)
        if key not in self._cache:
            trav = self.traversable(profile)
            inside = _ndimage().distance_transform_edt(~trav) * self.resolution
            self._cache[key] = (self.distance_field(profile) - inside).astype(np.float32)
        return self._cache[key]

    def require_traversable(self, profile: str = "sidewalk") -> None:
        """Raise MapError if the map has no traversable cell for ``profile``."""
        if not self.traversable(profile).any():
            present = sorted({Cls(int(v)).name.lower() for v in np.unique(self.classes)})
            raise MapError(
                f"{self.name}: no traversable cell for robot profile {profile!r} "
                f"(classes present: {present})"
            )

    def crop(self, xmin: float, ymin: float, xmax: float, ymax: float) -> SemanticMap:
        """Sub-map covering the given map-frame box (clipped to the map), sharing no memory."""
        r0, c0 = np.floor(self.frame.to_grid(np.array([xmin, ymin]))).astype(int)
        r1, c1 = np.ceil(self.frame.to_grid(np.array([xmax, ymax]))).astype(int)
        h, w = self.shape
        r0, r1 = max(r0, 0), min(r1, h)
        c0, c1 = max(c0, 0), min(c1, w)
        if r1 - r0 < 2 or c1 - c0 < 2:
            raise MapError(f"{self.name}: crop box lies outside the map")
        origin = (self.origin[0] + c0 * self.resolution, self.origin[1] + r0 * self.resolution)
        return SemanticMap(
            self.classes[r0:r1, c0:c1].copy(), self.resolution, origin, f"{self.name}[crop]"
        )


def to_robot_frame(xy: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Map-frame points (..., 2) into the robot frame of ``pose`` = (x, y, yaw)."""
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    d = np.asarray(xy, dtype=np.float64) - np.array([x, y])
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def to_map_frame(xy: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Robot-frame points (..., 2) of ``pose`` = (x, y, yaw) into the map frame."""
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    p = np.asarray(xy, dtype=np.float64)
    return np.stack([x + c * p[..., 0] - s * p[..., 1], y + s * p[..., 0] + c * p[..., 1]], axis=-1)


def local_grid_points(pose: np.ndarray, grid: GridFrame) -> np.ndarray:
    """Map-frame centres (H, W, 2) of the cells of a robot-frame grid (e.g. a local grid, rows
    forward x, columns left y) for the robot at ``pose`` = (x, y, yaw). Used for local crops of
    the traversability map and its distance field."""
    return to_map_frame(grid.centres(), pose)


def sample_field(m: SemanticMap, field_hw: np.ndarray, xy: np.ndarray, outside: float = 0.0):
    """Bilinearly sample a per-cell field (H, W) at map-frame points (..., 2) -> (...,)."""
    rc = m.frame.to_grid(xy) - 0.5  # cell centres sit at integer + 0.5
    flat = rc.reshape(-1, 2).T
    vals = _ndimage().map_coordinates(field_hw, flat, order=1, mode="constant", cval=outside)
    return vals.reshape(rc.shape[:-1])
