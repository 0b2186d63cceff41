"""The 3D scene a semantic map stands for: a layered height grid that the lidar raycaster walks.

Per map cell (same resolution and origin as the map) the scene stores the ground height, a solid
column rising from the ground (building walls, tree trunks, bushes) and an optional canopy slab
floating above it (tree crowns: rays pass below the slab), each with the lidar reflectivity
(0-255) of its surface. A coarse max-height grid over square blocks of cells lets the raycaster
skip empty space. People are not part of the scene: the lidar takes them as cylinders per scan.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np
from scipy import ndimage

from mtgnav.config import ConfigError
from mtgnav.world.classes import NUM_CLASSES, Cls
from mtgnav.world.grid import GridFrame, SemanticMap

_EIGHT = np.ones((3, 3), dtype=bool)
# Tags of the per-world generators of the materials and of the grass.
_MATERIALS = 0x6D617465
_GRASS = 0x67726173


@dataclass
class SceneConfig:
    """Heights [m] and reflectivities that turn a semantic map into a 3D scene.

    ``(lo, hi)`` height pairs are uniform ranges drawn once per building, bush or tree.
    ``refl_*`` pairs are (mean, std) of the reflectivity; the std is per cell, except for
    buildings, whose walls get one value per building. Each world scales every material's
    (mean, std) by its own factor exp(N(0, ``refl_world_spread``)): one concrete is brighter
    than another, so no intensity value names a material across worlds.

    Grass (GRASS cells) is no flat plane: its surface sits ``grass_height`` above the ground
    with a per-cell std of ``grass_roughness``, and a share ``blade_density`` of its cells holds
    a tuft of taller blades (a solid column of ``blade_height`` above that surface, reflecting
    like foliage), kept below the navigation benchmark's 0.25 m collision height.
    """

    building_height: tuple[float, float] = (6.0, 20.0)
    bush_height: tuple[float, float] = (0.5, 1.3)
    obstacle_height: tuple[float, float] = (0.5, 1.8)  # street furniture, fences, columns
    bush_roughness: float = 0.08  # per-cell std of the bush top [m]
    curb_height: float = 0.12
    grass_height: float = 0.04  # [m] mean height of the lawn surface above the ground
    grass_roughness: float = 0.02  # [m] per-cell std of the lawn surface
    blade_density: float = 0.01  # share of grass cells with a tuft of taller blades
    blade_height: tuple[float, float] = (0.06, 0.2)  # [m] above the lawn surface, uniform
    refl_world_spread: float = 0.2  # std of the log of each material's per-world scale
    canopy_bottom: tuple[float, float] = (2.0, 3.5)
    canopy_top: tuple[float, float] = (5.0, 9.0)
    canopy_margin: tuple[float, float] = (1.5, 3.0)  # crown reach beyond the TREE cells [m]
    canopy_min_thickness: float = 0.5  # at the crown's rim, where the dome flattens [m]
    trunk_radius: float = 0.2
    trunk_top_frac: float = 0.5  # trunk top, as a fraction from canopy bottom to canopy top
    tree_spacing: float = 2.0  # a trunk is the highest TREE peak within this window [m]
    block: int = 16  # side of the coarse max-height blocks [cells]
    refl_unknown: tuple[float, float] = (30.0, 5.0)
    refl_sidewalk: tuple[float, float] = (50.0, 6.0)  # concrete
    refl_crosswalk: tuple[float, float] = (75.0, 10.0)  # painted stripes
    refl_grass: tuple[float, float] = (32.0, 7.0)
    refl_road: tuple[float, float] = (15.0, 3.0)  # asphalt
    refl_curb: tuple[float, float] = (55.0, 6.0)
    refl_water: tuple[float, float] = (3.0, 1.0)
    refl_soil: tuple[float, float] = (25.0, 5.0)  # ground under trees and bushes
    refl_building: tuple[float, float] = (65.0, 8.0)
    refl_bark: tuple[float, float] = (35.0, 5.0)
    refl_foliage: tuple[float, float] = (40.0, 10.0)
    refl_obstacle: tuple[float, float] = (60.0, 20.0)  # one value per obstacle
    refl_person: float = 45.0

    def __post_init__(self) -> None:
        for name in (
            "building_height",
            "bush_height",
            "obstacle_height",
            "canopy_bottom",
            "canopy_top",
        ):
            lo, hi = getattr(self, name)
            if not (0 < lo <= hi < 1000):
                raise ConfigError(f"{name} must be a range 0 < lo <= hi [m], got {(lo, hi)}")
        lo, hi = self.canopy_margin
        if not (0 <= lo <= hi):
            raise ConfigError(f"canopy_margin must be a range 0 <= lo <= hi [m], got {(lo, hi)}")
        if self.canopy_top[0] - self.canopy_bottom[1] < self.canopy_min_thickness:
            raise ConfigError(
                f"canopy_top {self.canopy_top} must lie at least canopy_min_thickness "
                f"({self.canopy_min_thickness} m) above canopy_bottom {self.canopy_bottom}"
            )
        for name in (
            "bush_roughness",
            "curb_height",
            "canopy_min_thickness",
            "trunk_radius",
            "grass_height",
            "grass_roughness",
            "refl_world_spread",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"{name} must be finite and >= 0, got {v}")
        if not (0 <= self.blade_density <= 1):
            raise ConfigError(f"blade_density must lie in [0, 1], got {self.blade_density}")
        lo, hi = self.blade_height
        if not (0 <= lo <= hi < 10):
            raise ConfigError(f"blade_height must be a range 0 <= lo <= hi [m], got {(lo, hi)}")
        if not (0 <= self.trunk_top_frac <= 1):
            raise ConfigError(f"trunk_top_frac must lie in [0, 1], got {self.trunk_top_frac}")
        if not (self.tree_spacing > 0):
            raise ConfigError(f"tree_spacing must be positive [m], got {self.tree_spacing}")
        if self.block < 1:
            raise ConfigError(f"block must be >= 1 cell, got {self.block}")
        for f in fields(self):
            if f.name.startswith("refl_"):
                v = np.atleast_1d(getattr(self, f.name))
                if not (0 <= v[0] <= 255) or (len(v) > 1 and not (0 <= v[1] <= 255)):
                    raise ConfigError(f"{f.name} must be (mean, std) within [0, 255], got {v}")

    def ground_reflectivity(self) -> np.ndarray:
        """(NUM_CLASSES, 2) (mean, std) of the ground surface of each class."""
        by_class = {
            Cls.UNKNOWN: self.refl_unknown,
            Cls.SIDEWALK: self.refl_sidewalk,
            Cls.CROSSWALK: self.refl_crosswalk,
            Cls.GRASS: self.refl_grass,
            Cls.ROAD: self.refl_road,
            Cls.BUILDING: self.refl_sidewalk,
            Cls.TREE: self.refl_soil,
            Cls.BUSH: self.refl_soil,
            Cls.CURB: self.refl_curb,
            Cls.WATER: self.refl_water,
            Cls.OBSTACLE: self.refl_sidewalk,
        }
        return np.array([by_class[Cls(i)] for i in range(NUM_CLASSES)], dtype=np.float64)

    def for_world(self, rng: np.random.Generator) -> SceneConfig:
        """This config with every material's reflectivity (mean, std) scaled by a factor of its
        own, exp(N(0, ``refl_world_spread``)), drawn from ``rng`` in field order."""
        if self.refl_world_spread == 0:
            return self
        scaled = {}
        for f in fields(self):
            if f.name.startswith("refl_") and f.name != "refl_world_spread":
                v = np.atleast_1d(np.asarray(getattr(self, f.name), dtype=np.float64))
                k = float(np.exp(rng.normal(0.0, self.refl_world_spread)))
                mean, *std = (min(float(x) * k, 255.0) for x in v)
                scaled[f.name] = (mean, *std) if std else mean
        return replace(self, **scaled)


@dataclass
class Scene:
    """Layered height grid over a map's cells; every layer is (H, W).

    Attributes:
        ground_z: float32 ground height [m].
        solid_top: float32 absolute top of the solid column [m]; no column where <= ground_z.
        canopy_bottom, canopy_top: float32 absolute limits of the canopy slab [m]; no slab
            where canopy_top <= canopy_bottom (0/0 by convention).
        ground_refl, solid_refl, canopy_refl: uint8 reflectivity of each layer's surface.
        resolution: cell size [m].
        origin: map-frame (x, y) of the lower-left corner of cell (0, 0) [m].
        block: side of the coarse blocks [cells].
        person_refl: reflectivity of people cylinders.
        top: (H, W) float32 highest surface of each cell [m] (derived).
        block_max: (ceil(H/block), ceil(W/block)) float32 highest ``top`` per block [m]
            (derived, like the two below).
        block_column_max: same shape, highest ground or solid column top per block [m].
        block_canopy_min: same shape, lowest canopy bottom per block [m]; 1e30 where none.
    """

    ground_z: np.ndarray
    solid_top: np.ndarray
    canopy_bottom: np.ndarray
    canopy_top: np.ndarray
    ground_refl: np.ndarray
    solid_refl: np.ndarray
    canopy_refl: np.ndarray
    resolution: float = 0.1
    origin: tuple[float, float] = (0.0, 0.0)
    block: int = 16
    person_refl: float = 45.0
    top: np.ndarray = field(init=False, repr=False)
    block_max: np.ndarray = field(init=False, repr=False)
    block_column_max: np.ndarray = field(init=False, repr=False)
    block_canopy_min: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        shape = np.shape(self.ground_z)
        if len(shape) != 2 or min(shape) < 1:
            raise ValueError(f"scene layers must be 2D, got ground_z of shape {shape}")
        for name in ("ground_z", "solid_top", "canopy_bottom", "canopy_top"):
            a = np.ascontiguousarray(getattr(self, name), dtype=np.float32)
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite with shape {shape}, got {a.shape}")
            setattr(self, name, a)
        for name in ("ground_refl", "solid_refl", "canopy_refl"):
            a = np.asarray(getattr(self, name))
            if a.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
            setattr(self, name, np.ascontiguousarray(np.clip(a, 0, 255), dtype=np.uint8))
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"resolution must be positive, got {self.resolution}")
        if self.block < 1:
            raise ValueError(f"block must be >= 1 cell, got {self.block}")
        self.origin = (float(self.origin[0]), float(self.origin[1]))
        has_canopy = self.canopy_top > self.canopy_bottom
        column = np.maximum(self.ground_z, self.solid_top)
        self.top = np.where(has_canopy, np.maximum(column, self.canopy_top), column)
        self.block_max = self._per_block(self.top, np.max, -np.inf)
        self.block_column_max = self._per_block(column, np.max, -np.inf)
        self.block_canopy_min = self._per_block(
            np.where(has_canopy, self.canopy_bottom, 1e30), np.min, 1e30
        )

    def _per_block(self, a: np.ndarray, reduce, fill: float) -> np.ndarray:
        """Reduce (H, W) over the square blocks -> (ceil(H/block), ceil(W/block)) float32."""
        b = self.block
        h, w = a.shape
        hb, wb = -(-h // b), -(-w // b)
        padded = np.full((hb * b, wb * b), fill, dtype=np.float32)
        padded[:h, :w] = a
        return np.ascontiguousarray(reduce(padded.reshape(hb, b, wb, b), axis=(1, 3)))

    @property
    def shape(self) -> tuple[int, int]:
        return self.ground_z.shape  # (H, W)

    @property
    def max_height(self) -> float:
        """Highest surface in the scene [m]."""
        return float(self.block_max.max())

    def ground_at(self, xy: np.ndarray) -> np.ndarray:
        """Ground height [m] under map-frame points (..., 2) -> (...,); 0 off the map."""
        frame = GridFrame(self.origin, self.resolution, self.shape, "y")
        rc = frame.world_to_cell(xy)
        inside = frame.contains(rc)
        out = np.zeros(rc.shape[:-1], dtype=np.float64)
        out[inside] = self.ground_z[rc[..., 0][inside], rc[..., 1][inside]]
        return out


def _refl(rng: np.random.Generator, mean, std, shape=None) -> np.ndarray:
    """Reflectivity samples clipped to [0, 255]."""
    return np.clip(rng.normal(mean, std, shape), 0, 255)


def build_scene(m: SemanticMap, cfg: SceneConfig | None = None, seed: int = 0) -> Scene:
    """Raise a semantic map into a 3D scene; the same (map, cfg, seed) gives the same scene.

    Buildings: one wall height per 8-connected BUILDING component. Bushes: one height per BUSH
    component plus per-cell roughness. Obstacles (street furniture, fences, columns): one height
    and reflectivity per OBSTACLE component. Trees: one tree per peak of the distance-to-edge of the
    TREE cells (a disc gives one, at its centre), each with a trunk column and a dome-shaped
    crown reaching ``canopy_margin`` beyond its TREE cells. Curbs raise the ground; grass is a
    rough surface with sparse tufts of blades. The world's materials and its grass are drawn by
    generators of their own (seeded from ``seed``), so the other draws stay as they were.
    """
    cfg = cfg or SceneConfig()
    rng = np.random.default_rng(seed)
    cfg = cfg.for_world(np.random.default_rng(np.random.SeedSequence([int(seed), _MATERIALS])))
    c = m.classes
    shape = c.shape
    ground_z = np.where(c == Cls.CURB, cfg.curb_height, 0.0).astype(np.float32)
    gr = cfg.ground_reflectivity()[c]
    ground_refl = _refl(rng, gr[..., 0], gr[..., 1])
    solid_top = ground_z.copy()
    solid_refl = np.zeros(shape, dtype=np.float64)
    grass_rng = np.random.default_rng(np.random.SeedSequence([int(seed), _GRASS]))
    _add_grass(c == Cls.GRASS, cfg, grass_rng, ground_z, solid_top, solid_refl)

    _raise_solids(
        c == Cls.BUILDING,
        cfg.building_height,
        cfg.refl_building,
        rng,
        ground_z,
        solid_top,
        solid_refl,
    )

    lab, n = ndimage.label(c == Cls.BUSH, structure=_EIGHT)
    if n:
        height = rng.uniform(*cfg.bush_height, n + 1)
        inside = lab > 0
        h = height[lab[inside]] + rng.normal(0.0, cfg.bush_roughness, int(inside.sum()))
        solid_top[inside] = ground_z[inside] + np.maximum(h, 0.1)
        solid_refl[inside] = _refl(rng, *cfg.refl_foliage, int(inside.sum()))

    _raise_solids(
        c == Cls.OBSTACLE,
        cfg.obstacle_height,
        cfg.refl_obstacle,
        rng,
        ground_z,
        solid_top,
        solid_refl,
    )

    canopy_bottom = np.zeros(shape, dtype=np.float32)
    canopy_top = np.zeros(shape, dtype=np.float32)
    canopy_refl = np.zeros(shape, dtype=np.float64)
    tree = c == Cls.TREE
    if tree.any():
        layers = (ground_z, solid_top, solid_refl, canopy_bottom, canopy_top, canopy_refl)
        _add_trees(tree, m.resolution, cfg, rng, *layers)

    return Scene(
        ground_z=ground_z,
        solid_top=solid_top,
        canopy_bottom=canopy_bottom,
        canopy_top=canopy_top,
        ground_refl=ground_refl,
        solid_refl=solid_refl,
        canopy_refl=canopy_refl,
        resolution=m.resolution,
        origin=m.origin,
        block=cfg.block,
        person_refl=cfg.refl_person,
    )


def _add_grass(grass, cfg, rng, ground_z, solid_top, solid_refl) -> None:
    """Raise the (H, W) GRASS cells into a rough lawn surface (in ground_z) and give a share
    ``blade_density`` of them a tuft of blades (a thin solid column) in place."""
    n = int(grass.sum())
    if n == 0:
        return
    surface = np.maximum(rng.normal(cfg.grass_height, cfg.grass_roughness, n), 0.0)
    ground_z[grass] += surface.astype(np.float32)
    solid_top[grass] = ground_z[grass]
    tuft = grass & (rng.random(grass.shape) < cfg.blade_density)
    k = int(tuft.sum())
    solid_top[tuft] = ground_z[tuft] + rng.uniform(*cfg.blade_height, k)
    solid_refl[tuft] = _refl(rng, *cfg.refl_foliage, k)


def _raise_solids(mask, height_range, refl_stats, rng, ground_z, solid_top, solid_refl) -> None:
    """Raise each 8-connected component of ``mask`` (H, W) into a solid block in place: one
    height from ``height_range`` and one reflectivity from ``refl_stats`` per component."""
    lab, n = ndimage.label(mask, structure=_EIGHT)
    if n:
        height = rng.uniform(*height_range, n + 1)
        refl = _refl(rng, *refl_stats, n + 1)
        inside = lab > 0
        solid_top[inside] = ground_z[inside] + height[lab[inside]]
        solid_refl[inside] = refl[lab[inside]]


def _find_trees(tree: np.ndarray, res: float, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Trunk centres (N, 2) (row, col) [cells] and core radii (N,) [m] of a TREE mask (H, W).

    Trunks sit at the peaks of each component's distance-to-edge: cells whose value is the
    highest within a ``spacing`` [m] window (adjacent peak cells form one trunk). Each TREE cell
    belongs to its nearest trunk, whose core radius reaches the farthest of its cells.
    """
    lab, _ = ndimage.label(tree, structure=_EIGHT)
    size = max(3, 2 * round(spacing / (2 * res)) + 1)
    centres, cores = [], []
    for k, (sr, sc) in enumerate(ndimage.find_objects(lab), start=1):
        mask = np.pad(lab[sr, sc] == k, 1)
        edge = ndimage.distance_transform_edt(mask)
        peaks = mask & (edge == ndimage.maximum_filter(edge, size=size))
        plab, n = ndimage.label(peaks, structure=_EIGHT)
        pc = np.array(ndimage.center_of_mass(peaks, plab, np.arange(1, n + 1))).reshape(n, 2)
        rr, cc = np.nonzero(mask)
        d = np.hypot(rr[:, None] - pc[:, 0], cc[:, None] - pc[:, 1])  # (cells, n)
        owner = d.argmin(axis=1)
        core = np.zeros(n)
        np.maximum.at(core, owner, d[np.arange(len(rr)), owner])
        centres.append(pc + (sr.start - 1, sc.start - 1))
        cores.append((core + 0.5) * res)
    return np.concatenate(centres), np.concatenate(cores)


def _add_trees(
    tree: np.ndarray,
    res: float,
    cfg: SceneConfig,
    rng: np.random.Generator,
    ground_z: np.ndarray,
    solid_top: np.ndarray,
    solid_refl: np.ndarray,
    canopy_bottom: np.ndarray,
    canopy_top: np.ndarray,
    canopy_refl: np.ndarray,
) -> None:
    """Write the trunks and crowns of the trees of the (H, W) TREE mask into the layers.

    A crown is a dome over a flat bottom reaching ``canopy_margin`` beyond its tree's cells;
    where crowns overlap the slab spans both (lowest bottom, highest top).
    """
    centres, cores = _find_trees(tree, res, cfg.tree_spacing)
    n = len(cores)
    bottom = rng.uniform(*cfg.canopy_bottom, n)
    top = rng.uniform(*cfg.canopy_top, n)
    reach = cores + rng.uniform(*cfg.canopy_margin, n)
    bark = _refl(rng, *cfg.refl_bark, n)
    h, w = tree.shape
    for (pr, pc), cb, ct, rad, refl in zip(centres, bottom, top, reach, bark, strict=True):
        rc = rad / res
        r0, r1 = max(int(pr - rc), 0), min(int(pr + rc) + 2, h)
        c0, c1 = max(int(pc - rc), 0), min(int(pc + rc) + 2, w)
        win = (slice(r0, r1), slice(c0, c1))
        rows, cols = np.ogrid[r0:r1, c0:c1]
        d = np.hypot(rows - pr, cols - pc) * res
        g = ground_z[win]
        crown = d <= rad
        dome = np.sqrt(np.clip(1.0 - (d / rad) ** 2, 0.0, 1.0))
        new_top = g + cb + np.maximum((ct - cb) * dome, cfg.canopy_min_thickness)
        has = canopy_top[win] > canopy_bottom[win]
        lo = np.where(has, np.minimum(canopy_bottom[win], g + cb), g + cb)
        hi = np.where(has, np.maximum(canopy_top[win], new_top), new_top)
        canopy_bottom[win] = np.where(crown, lo, canopy_bottom[win])
        canopy_top[win] = np.where(crown, hi, canopy_top[win])
        trunk = (d <= cfg.trunk_radius) & tree[win]
        solid_top[win][trunk] = g[trunk] + cb + cfg.trunk_top_frac * (ct - cb)
        solid_refl[win][trunk] = refl
    crowns = canopy_top > canopy_bottom
    canopy_refl[crowns] = _refl(rng, *cfg.refl_foliage, int(crowns.sum()))
