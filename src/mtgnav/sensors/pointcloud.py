"""Real point clouds in: arrays, PointCloud2-decoded structured arrays and PCD files -> a ``Scan``.

A cloud is binned onto the organised range image of a ``SensorSpec`` (its rings and columns):

- **Input**: an N x 3 (x, y, z), N x 4 (+ intensity) or N x 5 (+ ring) array; a structured array
  with fields ``x``, ``y``, ``z`` and optionally ``intensity`` and ``ring`` (or ``channel``, as
  Hesai drivers name it), as a ``sensor_msgs/PointCloud2`` decodes to; or a PCD file (ASCII,
  binary or binary_compressed, read with ``pypcd4``). Points are in the sensor frame (x forward,
  y left, z up, origin at the lidar). Other fields are ignored; an ``elevation`` field in
  particular is never read (some drivers store its sine, not an angle), the elevation always
  comes from x, y, z.
- **No-return points**: NaN points (what drivers emit for a beam without return) and points at
  the origin are dropped; infinite coordinates, coordinates beyond ``max_coordinate`` (a cloud
  in millimetres), an empty, all-NaN or all-zero cloud are errors.
- **Rings**: taken from the ring field when present (checked against the elevations; a
  top-down numbering is flipped), otherwise inferred from each point's elevation: the nearest
  of the spec's ring elevations within ``ring_tolerance_deg`` (0.4: a cloud whose rings lie
  half-way between the spec's is caught; widened near the sensor by ``beam_offset`` for drivers
  that place each beam's origin off the optical centre; 0 by default, as the Hesai and the
  simulated clouds have exact elevations). Points off every ring are dropped; when more than
  ``max_off_ring_share`` of the points beyond 2 m are off-ring, the cloud comes from another
  beam layout (a 32-ring lidar, another vertical field of view) and is refused.
- **Columns**: azimuths are binned into the spec's columns; the nearest return of each cell is
  kept (a real lidar's azimuth steps are irregular: doubled columns keep their nearest return,
  skipped ones stay empty, as no-return cells).
- **Intensity**: taken as given on the 0-255 scale the models were trained on, with three
  repairs, each with a warning naming the range found: a cloud whose finite intensities all lie
  in [0, 1], some of them fractional (a driver that normalises), is rescaled by 255
  (``intensity_scale``); values outside [0, 255] (16-bit reflectivity, a garbled field) are
  clipped to it (``intensity_range``); NaN or infinite intensities are missing: those returns
  get ``missing_intensity`` (``intensity_nan``). A cloud without intensity gets
  ``missing_intensity`` (default 50, the simulator's concrete sidewalk) at every return and the
  ``intensity_missing`` warning: the shipped models read intensity, so without it they cannot
  tell surfaces of the same height apart (a road from a sidewalk); the planner's safety check
  uses geometry only and is unaffected.
- **Mount height**: the ground height below the sensor is estimated from the downward rings'
  returns between 1 and 15 m (a low percentile of their heights); more than ``mount_warn``
  from the spec's mount height gives a warning, more than ``mount_error`` an error. No
  rescaling is attempted.
- **Few returns**: fewer than ``min_returns`` filled cells flag the scan ``low_returns``.
"""

from __future__ import annotations

import functools
import os
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from mtgnav.config import ConfigError
from mtgnav.sensors.scan import ObservationError, Scan, describe
from mtgnav.spec import LidarGeometry, SensorSpec

_RING_FIELDS = ("ring", "channel")
_SHARE_MIN_RANGE = 2.0  # [m] the off-ring share is measured beyond this range
_GROUND_PERCENTILE = 10.0  # the mount height estimate: this percentile of downward returns ...
_GROUND_REACH = (1.0, 15.0)  # ... at these horizontal distances [m]


class PointCloudError(ObservationError):
    """A point cloud that cannot be read or does not fit the sensor spec."""


@dataclass(frozen=True)
class CloudConfig:
    """How a cloud is checked and binned (angles [deg], lengths [m])."""

    ring_tolerance_deg: float = 0.4  # largest elevation error of a point still on a ring
    beam_offset: float = 0.0  # [m] beam origin off the optical centre: widens the tolerance nearby
    max_off_ring_share: float = 0.2  # more off-ring points beyond 2 m: another beam layout
    max_coordinate: float = 1e4  # larger |x|, |y|, |z| is an error (units?)
    mount_warn: float = 0.15  # estimated vs spec mount height: warning beyond this ...
    mount_error: float = 0.6  # ... error beyond this
    min_mount_points: int = 50  # downward returns the mount height estimate needs
    min_returns: int = 1500  # fewer filled cells flag the scan low_returns
    missing_intensity: int = 50  # intensity given to every return of a cloud without one

    def __post_init__(self) -> None:
        for name in ("ring_tolerance_deg", "max_coordinate", "mount_warn", "mount_error"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"CloudConfig.{name} must be finite and > 0, got {value!r}")
        if not self.beam_offset >= 0:
            raise ConfigError(f"CloudConfig.beam_offset must be >= 0, got {self.beam_offset!r}")
        if not 0 <= self.max_off_ring_share <= 1:
            raise ConfigError(
                f"CloudConfig.max_off_ring_share must lie in [0, 1], got {self.max_off_ring_share}"
            )
        if self.mount_error < self.mount_warn:
            raise ConfigError(
                f"CloudConfig.mount_error ({self.mount_error}) must be >= mount_warn "
                f"({self.mount_warn})"
            )
        for name in ("min_mount_points", "min_returns"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"CloudConfig.{name} must be an integer >= 0, got {value!r}")
        if not 0 <= self.missing_intensity <= 255:
            raise ConfigError(
                f"CloudConfig.missing_intensity must lie in [0, 255], got {self.missing_intensity}"
            )


class CloudArrays(NamedTuple):
    """A cloud's columns: xyz (N, 3) float64 [m], intensity (N,) float64 or None, ring (N,)
    int64 or None."""

    xyz: np.ndarray
    intensity: np.ndarray | None
    ring: np.ndarray | None


@dataclass
class CloudScan:
    """A cloud binned onto a sensor spec's range image, and what was found on the way.

    Attributes:
        scan: the organised scan (R, W).
        n_points: points in the input (NaN ones included).
        n_returns: filled cells of the range image.
        has_intensity: whether the cloud carried intensity (else ``missing_intensity``).
        ring_source: "field" or "elevation".
        mount_height: estimated height of the sensor above the ground [m], None when the
            downward rings have too few returns.
        warnings: short ``name: detail`` strings (intensity_missing, mount_height, few_returns,
            ring_order, off_ring).
        low_returns: fewer than ``min_returns`` filled cells.
    """

    scan: Scan
    n_points: int
    n_returns: int
    has_intensity: bool
    ring_source: str
    mount_height: float | None
    warnings: tuple[str, ...]
    low_returns: bool


def read_pcd(path: str | os.PathLike) -> np.ndarray:
    """The points of a PCD file (ASCII, binary or binary_compressed) as a structured array with
    the file's fields."""
    import pypcd4

    path = Path(path)
    if not path.is_file():
        raise PointCloudError(f"{path}: no such PCD file")
    try:
        pc = pypcd4.PointCloud.from_path(path)
        data = np.atleast_1d(pc.pc_data)
        declared = int(pc.metadata.points)
    except Exception as e:  # noqa: BLE001 - pypcd4 raises many kinds on a malformed file
        errors = getattr(e, "errors", None)  # pydantic's ValidationError of the header
        if callable(errors):
            try:
                fields = sorted({str(err["loc"][0]) for err in errors() if err.get("loc")})
            except Exception:  # noqa: BLE001 - fall back to the exception's own text
                fields = []
            if fields:
                reason = f"its header lacks or garbles {', '.join(f.upper() for f in fields)}"
                raise PointCloudError(f"{path}: not a readable PCD file: {reason}") from e
        raise PointCloudError(f"{path}: not a readable PCD file: {e}") from e
    if len(data) != declared:
        raise PointCloudError(
            f"{path}: not a readable PCD file: its header declares POINTS {declared} but it holds "
            f"{len(data)} (a truncated file?)"
        )
    return data


def as_points(cloud) -> CloudArrays:
    """The columns of a cloud given as a PCD path, a structured array or an N x 3/4/5 array."""
    if isinstance(cloud, str | os.PathLike):
        cloud = read_pcd(cloud)
    try:
        arr = np.asarray(cloud)
    except ValueError as e:  # a ragged list
        raise PointCloudError(f"a cloud must be an N x 3/4/5 array, got {describe(cloud)}") from e
    if arr.dtype.names is not None:
        names = arr.dtype.names
        missing = [f for f in ("x", "y", "z") if f not in names]
        if missing:
            raise PointCloudError(
                f"the cloud has no field(s) {missing} (fields: {list(names)}); x, y, z are needed"
            )
        used = [f for f in ("x", "y", "z", "intensity", *_RING_FIELDS) if f in names]
        odd = [f"{f} ({arr.dtype[f]})" for f in used if arr.dtype[f].kind not in "iuf"]
        if odd:
            raise PointCloudError(f"the cloud's field(s) {', '.join(odd)} must hold numbers")
        arr = arr.reshape(-1)
        xyz = np.stack([arr[f].astype(np.float64) for f in ("x", "y", "z")], axis=-1)
        inten = arr["intensity"].astype(np.float64) if "intensity" in names else None
        ring_field = next((f for f in _RING_FIELDS if f in names), None)
        ring = arr[ring_field] if ring_field else None
    else:
        if arr.ndim != 2 or arr.shape[1] not in (3, 4, 5):
            raise PointCloudError(
                f"a point array must be N x 3 (x, y, z), N x 4 (+ intensity) or N x 5 (+ ring), "
                f"got {describe(cloud) if arr.dtype.kind == 'O' else f'shape {arr.shape}'}"
            )
        if arr.dtype.kind not in "iuf":
            raise PointCloudError(f"a point array must be numeric, got dtype {arr.dtype}")
        arr = arr.astype(np.float64)
        xyz = arr[:, :3]
        inten = arr[:, 3] if arr.shape[1] >= 4 else None
        ring = arr[:, 4] if arr.shape[1] == 5 else None
    if ring is not None:
        ring = np.asarray(ring, dtype=np.float64)
        ok = np.isfinite(ring)
        if not np.all(ring[ok] == np.round(ring[ok])) or np.any(ring[ok] < 0):
            raise PointCloudError("the ring field must hold integers >= 0")
        ring = np.where(ok, ring, -1).astype(np.int64)
    return CloudArrays(xyz, inten, ring)


def ring_tolerance(ranges: np.ndarray, cfg: CloudConfig) -> np.ndarray:
    """Elevation tolerance [rad] (N,) of points at ``ranges`` (N,) [m]: ``ring_tolerance_deg``
    plus the angle a beam origin ``beam_offset`` off the optical centre subtends."""
    return np.deg2rad(cfg.ring_tolerance_deg) + np.arctan2(cfg.beam_offset, ranges)


def infer_rings(
    elevation: np.ndarray, ring_elevations: np.ndarray, tolerance: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest ring of each elevation (N,) [rad] among ``ring_elevations`` (R,) ascending [rad],
    and whether it lies within ``tolerance`` [rad] (scalar or (N,)) of it: (ring (N,) int64,
    on_ring (N,) bool)."""
    el = np.asarray(elevation, dtype=np.float64)
    rings = np.asarray(ring_elevations, dtype=np.float64)
    idx = np.clip(np.searchsorted(rings, el), 1, max(len(rings) - 1, 1))
    if len(rings) == 1:
        ring = np.zeros(len(el), np.int64)
    else:
        lower_nearer = np.abs(el - rings[idx - 1]) <= np.abs(el - rings[idx])
        ring = np.where(lower_nearer, idx - 1, idx).astype(np.int64)
    return ring, np.abs(el - rings[ring]) <= tolerance


def estimate_mount_height(
    xyz: np.ndarray,
    percentile: float = _GROUND_PERCENTILE,
    reach: tuple[float, float] = _GROUND_REACH,
    min_points: int = 50,
) -> float | None:
    """Height of the sensor above the ground [m] from returns xyz (N, 3) [m, sensor frame].

    Beams pointing down more than 3 degrees hit the ground wherever it is free and anything
    standing on it above the ground, so the ground lies at a low ``percentile`` of their heights;
    only returns at a horizontal distance within ``reach`` count (closer ones are mostly the
    robot itself). None with fewer than ``min_points`` such returns.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    return _mount_height(np.hypot(xyz[:, 0], xyz[:, 1]), xyz[:, 2], percentile, reach, min_points)


def _mount_height(
    horizontal: np.ndarray,
    z: np.ndarray,
    percentile: float,
    reach: tuple[float, float],
    min_points: int,
) -> float | None:
    """``estimate_mount_height`` of returns given by horizontal distance (N,) and height (N,)."""
    down = z < -np.tan(np.deg2rad(3.0)) * horizontal
    use = down & (horizontal >= reach[0]) & (horizontal <= reach[1])
    if use.sum() < max(min_points, 1):
        return None
    return float(-np.percentile(z[use], percentile))


def nearest_per_cell(
    cell: np.ndarray, rng: np.ndarray, n_cells: int
) -> tuple[np.ndarray, np.ndarray]:
    """The nearest return of every filled cell, without sorting.

    Args:
        cell: (N,) int64 flat cell index of each return, in [0, n_cells).
        rng: (N,) finite range [m] of each return.
        n_cells: number of cells.

    Returns:
        cells (M,) int64, the filled cells ascending, and pick (M,) int64, the index into
        ``cell`` / ``rng`` of each one's smallest range (the first such return on a tie): what
        ``np.lexsort((rng, cell))`` followed by ``np.unique(..., return_index=True)`` gives.
    """
    n = len(cell)
    best = np.full(n_cells, np.inf)
    np.minimum.at(best, cell, rng)
    nearest = np.flatnonzero(rng == best[cell])  # every return at its cell's smallest range
    first = np.full(n_cells, n, np.int64)
    np.minimum.at(first, cell[nearest], nearest)
    cells = np.flatnonzero(first < n)
    return cells, first[cells]


def _check_counts(
    n: int, n_inf: int, n_finite: int, n_nonzero: int, biggest: float, cfg: CloudConfig
) -> None:
    """Raise on infinite, absurd or no usable coordinates (counts from ``usable_points``)."""
    if n_inf:
        raise PointCloudError(
            f"the cloud has {n_inf} point(s) with infinite coordinates; drivers mark beams "
            "without a return with NaN, which is dropped"
        )
    if not n_finite:
        raise PointCloudError(f"all {n} points of the cloud are NaN (no returns)")
    if biggest > cfg.max_coordinate:
        raise PointCloudError(
            f"the cloud has a coordinate of {biggest:.3g} m, beyond max_coordinate "
            f"{cfg.max_coordinate:g} m (millimetres instead of metres?)"
        )
    if not n_nonzero:
        raise PointCloudError(f"all {n_finite} finite points lie at the origin (all zero)")


class _Workspace(threading.local):
    """Per-thread buffers of ``cloud_to_scan``, grown on demand and reused by every call."""

    def __init__(self) -> None:
        self.points = self.cells = -1

    def fit(self, n_points: int, n_cells: int) -> _Workspace:
        if n_points > self.points:
            self.points = max(n_points, 2 * self.points)
            self.src = np.empty(self.points, np.int64)
            self.rng = np.empty(self.points, np.float64)
            self.ring = np.empty(self.points, np.int64)
            self.ground = np.empty(self.points, np.float64)
            self.hist = np.empty(_PERCENTILE_BINS, np.int64)
        if n_cells != self.cells:
            self.cells = n_cells
            self.best = np.empty(n_cells, np.float64)
            self.pick = np.empty(n_cells, np.int64)
        return self


_WORKSPACE = _Workspace()
_PERCENTILE_BINS = 4096  # histogram of the compiled percentile (``_binning.percentile``)
_NO_INTENSITY = np.zeros(0, np.float64)


@functools.lru_cache(maxsize=16)
def shared_geometry(sensor: SensorSpec) -> LidarGeometry:
    """``sensor.geometry()``, built once per spec: every scan of a sensor shares it."""
    return sensor.geometry()


def _compiled():
    """The compiled kernels (``sensors._binning``), imported on first use: numba loads when the
    first cloud is binned, not when this module is imported."""
    from mtgnav.sensors import _binning

    return _binning


def _workspace(n_points: int, n_cells: int) -> _Workspace:
    return _WORKSPACE.fit(n_points, n_cells)


def _infer_cloud_rings(
    xyz: np.ndarray,
    src: np.ndarray,
    rng: np.ndarray,
    out: np.ndarray,
    sensor: SensorSpec,
    cfg: CloudConfig,
) -> np.ndarray:
    """Ring (n,) int64 of the in-range points ``src`` (n,) at ranges ``rng`` from their
    elevations, -1 off every ring; raises when too many far points are off-ring (another beam
    layout). Compiled (``_binning.infer_rings``) unless the tolerance varies with range or the
    rings' tolerance bands overlap."""
    elevations = shared_geometry(sensor).elevations
    tol = np.deg2rad(cfg.ring_tolerance_deg)
    gaps = np.diff(elevations)
    if cfg.beam_offset or (len(gaps) and 2 * tol >= gaps.min()):
        x, y, z = (xyz[src, i] for i in range(3))
        elevation = np.arctan2(z, np.hypot(x, y))
        tol = ring_tolerance(rng, cfg) if cfg.beam_offset else tol
        ring, on_ring = infer_rings(elevation, elevations, tol)
        out[:] = np.where(on_ring, ring, -1)
        far = rng >= _SHARE_MIN_RANGE
        n_far, n_far_off = int(far.sum()), int((~on_ring[far]).sum())
    else:
        bounds = np.tan(np.stack([elevations - tol, elevations + tol], axis=-1).ravel())
        n_far, n_far_off = _compiled().infer_rings(
            xyz, src, rng, len(src), elevations, tol, bounds, _SHARE_MIN_RANGE, out
        )
    share = n_far_off / n_far if n_far else 0.0
    if share > cfg.max_off_ring_share:
        x, y, z = (xyz[src, i] for i in range(3))
        lo, hi = np.rad2deg(np.percentile(np.arctan2(z, np.hypot(x, y)), [1, 99]))
        raise PointCloudError(
            f"{share:.0%} of the cloud's returns beyond {_SHARE_MIN_RANGE:g} m lie more than "
            f"{cfg.ring_tolerance_deg:g} deg from every ring of the sensor spec "
            f"({sensor.n_rings} rings, {sensor.elevation_min_deg:g} to "
            f"{sensor.elevation_max_deg:g} deg); the cloud's elevations span {lo:.1f} to "
            f"{hi:.1f} deg: another beam layout (more rings, another vertical field of view) "
            "or a tilted sensor"
        )
    return out


def _rings_from_field(
    ring: np.ndarray, elevation: np.ndarray, sensor: SensorSpec, cfg: CloudConfig
) -> tuple[np.ndarray, list[str]]:
    """Validate a ring field (N,) against the spec and the elevations; maybe flip it."""
    warnings: list[str] = []
    n_rings = sensor.n_rings
    top = int(ring.max(initial=-1))
    if top >= n_rings:
        raise PointCloudError(
            f"the cloud's ring field goes up to {top} ({top + 1} rings?) but the sensor spec has "
            f"{n_rings} rings"
        )
    spec_el = sensor.geometry().elevations
    valid = ring >= 0
    counts = np.bincount(ring[valid], minlength=n_rings)
    used = np.flatnonzero(counts >= 10)
    if len(used) >= 2:
        med = np.array([np.median(elevation[valid][ring[valid] == r]) for r in used])
        tol = np.deg2rad(2 * cfg.ring_tolerance_deg)
        if np.median(np.abs(med - spec_el[used])) > tol:
            if np.median(np.abs(med - spec_el[n_rings - 1 - used])) <= tol:
                warnings.append("ring_order: the ring field counts from the top; flipped")
                ring = np.where(valid, n_rings - 1 - ring, -1)
            else:
                got = ", ".join(f"{r}: {np.rad2deg(e):.1f}" for r, e in zip(used, med, strict=True))
                raise PointCloudError(
                    f"the cloud's rings lie at other elevations than the sensor spec's "
                    f"({sensor.elevation_min_deg:g} to {sensor.elevation_max_deg:g} deg, "
                    f"{n_rings} rings); median elevation per ring [deg]: {got}"
                )
    return ring, warnings


def trained_intensity(values: np.ndarray, cfg: CloudConfig) -> tuple[np.ndarray, list[str]]:
    """Intensities (M,) of a cloud's returns on the trained 0-255 scale, (M,) uint8, and the
    warnings of the repairs made (module docstring): non-finite -> ``missing_intensity``,
    all in [0, 1] with a fraction -> x 255, outside [0, 255] -> clipped."""
    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    notes = []
    if not finite.all():
        notes.append(
            f"intensity_nan: {int((~finite).sum())} of {len(values)} returns have a NaN or "
            f"infinite intensity; given missing_intensity {cfg.missing_intensity}"
        )
    vals = values[finite]
    if len(vals):
        lo, hi = float(vals.min()), float(vals.max())
        if lo >= 0 and hi <= 1 and np.any(vals != np.round(vals)):
            notes.append(
                f"intensity_scale: intensities lie in [{lo:.3g}, {hi:.3g}] (a driver that "
                "normalises to 0-1); rescaled by 255 to the trained 0-255 scale"
            )
            values = values * 255.0
        elif lo < 0 or hi > 255:
            outside = int(((vals < 0) | (vals > 255)).sum())
            notes.append(
                f"intensity_range: intensities span [{lo:.3g}, {hi:.3g}], outside the trained "
                f"0-255 scale; {outside} of {len(values)} clipped to it"
            )
    out = np.clip(np.rint(np.where(finite, values, cfg.missing_intensity)), 0, 255)
    return out.astype(np.uint8), notes


def cloud_to_scan(
    cloud, sensor: SensorSpec, stamp: float = 0.0, cfg: CloudConfig | None = None
) -> CloudScan:
    """Bin a cloud (anything ``as_points`` takes) onto ``sensor``'s range image; see the module
    docstring for the rules. Raises PointCloudError naming what does not fit."""
    cfg = cfg or CloudConfig()
    cols = as_points(cloud)
    xyz = cols.xyz
    n_points = len(xyz)
    if n_points == 0:
        raise PointCloudError("the cloud is empty (0 points)")
    geometry = shared_geometry(sensor)
    ws = _workspace(n_points, geometry.shape[0] * geometry.shape[1])
    src, rng = ws.src, ws.rng
    kernels = _compiled()
    n_in, n_inf, n_finite, n_nonzero, biggest = kernels.usable_points(
        xyz, float(sensor.min_range), float(sensor.max_range), src, rng
    )
    _check_counts(n_points, n_inf, n_finite, n_nonzero, biggest, cfg)
    if n_in == 0:
        raise PointCloudError(
            f"none of the cloud's {n_nonzero} points lies between the sensor spec's min_range "
            f"{sensor.min_range:g} m and max_range {sensor.max_range:g} m"
        )
    src, rng = src[:n_in], rng[:n_in]
    n_rings, n_cols = geometry.shape
    warnings: list[str] = []

    if cols.ring is not None:
        x, y, z = (xyz[src, i] for i in range(3))
        elevation = np.arctan2(z, np.hypot(x, y))
        ring, notes = _rings_from_field(cols.ring[src], elevation, sensor, cfg)
        warnings += notes
        ring_source = "field"
    else:
        ring = _infer_cloud_rings(xyz, src, rng, ws.ring[:n_in], sensor, cfg)
        n_off = int((ring < 0).sum())
        if n_off:
            warnings.append(f"off_ring: {n_off} points off every ring dropped")
        ring_source = "elevation"

    wrap = sensor.hfov_deg >= 360
    half_fov = float(np.deg2rad(sensor.hfov_deg) / 2)
    res = float(np.deg2rad(sensor.azimuth_resolution_deg))
    kernels.bin_cells(xyz, src, rng, ring, n_in, half_fov, res, n_cols, wrap, ws.best, ws.pick)
    ranges = np.empty(n_rings * n_cols, np.float32)
    intensity = np.empty(n_rings * n_cols, np.uint8)
    inten = _NO_INTENSITY
    if cols.intensity is not None:  # repaired to the trained scale before binning
        repaired, notes = trained_intensity(cols.intensity, cfg)
        inten = repaired.astype(np.float64)
        warnings += notes
    n_returns, n_ground = kernels.fill_scan(
        xyz, inten, src, rng, ws.best, ws.pick, cfg.missing_intensity, _GROUND_REACH,
        float(-np.tan(np.deg2rad(3.0))), ranges, intensity, ws.ground,
    )  # fmt: skip
    if cols.intensity is None:
        warnings.append(
            f"intensity_missing: every return given intensity {cfg.missing_intensity}; the model "
            "cannot tell surfaces of one height apart"
        )
    scan = Scan(
        ranges.reshape(n_rings, n_cols),
        intensity.reshape(n_rings, n_cols),
        geometry,
        float(stamp),
    )

    mount = None
    if n_ground >= max(cfg.min_mount_points, 1):
        # np.percentile's own value (bit-equal: tests/sensors/test_binning.py), by selection
        mount = -kernels.percentile(ws.ground, n_ground, float(_GROUND_PERCENTILE), ws.hist)
    if mount is None:
        warnings.append("mount_height: too few downward returns to estimate the ground")
    else:
        off = abs(mount - sensor.mount_height)
        detail = (
            f"the ground lies {mount:.2f} m below the sensor, the sensor spec's mount height is "
            f"{sensor.mount_height:g} m"
        )
        if off > cfg.mount_error:
            raise PointCloudError(
                f"{detail}: more than mount_error {cfg.mount_error:g} m apart; the model was "
                "trained at another mount height"
            )
        if off > cfg.mount_warn:
            warnings.append(f"mount_height: {detail}")
    low = n_returns < cfg.min_returns
    if low:
        warnings.append(f"few_returns: {n_returns} cells filled, fewer than {cfg.min_returns}")
    return CloudScan(
        scan, n_points, n_returns, cols.intensity is not None, ring_source, mount,
        tuple(warnings), low,
    )  # fmt: skip
