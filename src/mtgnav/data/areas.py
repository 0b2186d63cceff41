"""A user's map split into areas with guard bands between them (``data build``): the layout,
one spec per area, and the cropped and restricted maps each area's world keeps."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mtgnav.config import ConfigError
from mtgnav.data.config import MAX_AREAS, WorldSpec, world_seed
from mtgnav.spec import TaskSpec
from mtgnav.world.grid import SemanticMap

AREA_MARGIN = 5.0  # [m] added to the task's horizon for the guard bands between areas
MIN_AREA_SIZE = 10.0  # [m] the narrowest area a robot is asked to drive in


def _area_grid(cells: np.ndarray, g: int, n_areas: int) -> tuple[np.ndarray, np.ndarray]:
    """(nx, ny) with nx * ny = n_areas whose areas have the largest smallest side, and that
    side along x and y in cells, for a map of ``cells`` (2,) and guard bands of ``g`` cells."""
    grids = [np.array([nx, n_areas // nx]) for nx in range(1, n_areas + 1) if n_areas % nx == 0]
    sides = [(cells - (n - 1) * g) // n for n in grids]
    best = max(range(len(grids)), key=lambda k: (sides[k].min(), -abs(grids[k][0] - grids[k][1])))
    return grids[best], sides[best]


def area_layout(
    extent: tuple[float, float, float, float], resolution: float, n_areas: int, guard: float
) -> list[tuple[float, float, float, float]]:
    """``n_areas`` boxes (xmin, ymin, xmax, ymax) in a grid of nx x ny over a map ``extent`` =
    (xmin, xmax, ymin, ymax), separated by guard bands at least ``guard`` [m] wide.

    nx * ny = n_areas, chosen to make the smallest side of an area as large as possible; box
    edges lie on cell edges; cells left over at the far edges belong to no area. Raises
    ConfigError when an area would be narrower than MIN_AREA_SIZE.
    """
    xmin, xmax, ymin, ymax = extent
    size = np.array([xmax - xmin, ymax - ymin])
    cells = np.floor(size / resolution + 1e-6).astype(int)  # (2,) along x, y
    g = int(np.ceil(guard / resolution - 1e-6))
    smallest = int(np.ceil(MIN_AREA_SIZE / resolution - 1e-6))
    grid, side = _area_grid(cells, g, n_areas)
    if side.min() < smallest:
        fits = [n for n in range(1, n_areas) if _area_grid(cells, g, n)[1].min() >= smallest]
        raise ConfigError(
            f"--areas {n_areas}: a {size[0]:.0f} m x {size[1]:.0f} m map has no room for "
            f"{n_areas} areas of at least {MIN_AREA_SIZE:.0f} m with {g * resolution:.1f} m "
            f"guard bands between them; it fits {max(fits, default=0)}"
        )
    corner = np.array([xmin, ymin])
    boxes = []
    for j in range(grid[1]):
        for i in range(grid[0]):
            lo = np.array([i, j]) * (side + g)  # cells from the corner
            (x0, y0), (x1, y1) = corner + lo * resolution, corner + (lo + side) * resolution
            boxes.append((float(x0), float(y0), float(x1), float(y1)))
    return boxes


def area_specs(
    map_path: str,
    world: SemanticMap,
    n_areas: int,
    seed: int,
    map_kwargs: dict[str, Any],
    task: TaskSpec,
) -> list[WorldSpec]:
    """Split a user's map into ``n_areas`` areas, one spec each, with guard bands between them.

    The bands, task.horizon + AREA_MARGIN wide, belong to no area and so to no split: a robot
    drives inside its area, and every ground-truth waypoint lies within the horizon of it, so no
    frame's paths reach another area (of another split). Each world keeps its area plus the
    guard bands around it (``WorldSpec.context``), never a cell of another area, for the scene,
    the ground-truth planner and the stored map.
    """
    if n_areas < 1:
        raise ConfigError(f"--areas {n_areas}: split the map into at least 1 area (3 for splits)")
    if n_areas > MAX_AREAS:
        raise ConfigError(f"--areas {n_areas:,} exceeds the bound {MAX_AREAS:,}")
    guard = task.horizon + AREA_MARGIN
    xmin, xmax, ymin, ymax = world.extent
    stem = Path(map_path).stem
    specs = []
    for i, area in enumerate(area_layout(world.extent, world.resolution, n_areas, guard)):
        a = np.array(area)
        context = np.concatenate(
            [np.maximum(a[:2] - guard, [xmin, ymin]), np.minimum(a[2:] + guard, [xmax, ymax])]
        )
        # Guard bands are whole cells, so the context ends on a cell edge too.
        context = world.frame.from_grid(np.rint(world.frame.to_grid(context.reshape(2, 2))))
        specs.append(
            WorldSpec(
                f"{stem}-area{i:02d}",
                world_seed(seed, i),
                str(Path(map_path).resolve()),
                tuple(sorted(map_kwargs.items())),
                tuple(float(v) for v in area),
                tuple(float(v) for v in context.ravel()),
            )
        )
    return specs


def crop_to_box(world: SemanticMap, box: tuple[float, float, float, float]) -> SemanticMap:
    """The cells of ``world`` inside ``box`` = (xmin, ymin, xmax, ymax), whose edges lie on cell
    edges (as ``area_specs`` makes them)."""
    r0, c0 = np.rint(world.frame.to_grid(np.array(box[:2]))).astype(int)
    r1, c1 = np.rint(world.frame.to_grid(np.array(box[2:]))).astype(int)
    origin = world.frame.from_grid(np.array([r0, c0]))
    return SemanticMap(
        world.classes[r0:r1, c0:c1].copy(), world.resolution, tuple(origin), world.name
    )


def restrict_to_area(world: SemanticMap, area: tuple[float, float, float, float]) -> SemanticMap:
    """Copy of ``world`` with every cell outside ``area`` marked unknown (for route planning)."""
    xmin, ymin, xmax, ymax = area
    centres = world.frame.centres()
    inside = (
        (centres[..., 0] >= xmin)
        & (centres[..., 0] < xmax)
        & (centres[..., 1] >= ymin)
        & (centres[..., 1] < ymax)
    )
    classes = np.where(inside, world.classes, 0).astype(np.uint8)
    return SemanticMap(classes, world.resolution, world.origin, f"{world.name}[area]")
