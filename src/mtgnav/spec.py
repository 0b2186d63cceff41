"""The task and the sensor, defined once.

``TaskSpec`` says what is generated (K paths of T waypoints over a horizon, in a field of view,
for a robot profile and radius); ``SensorSpec`` says what the robot senses (the lidar's beam
layout, mount height and range, the scan and odometry periods, and how many of each the model
sees). A dataset's config produces both, its manifest stores them, a checkpoint carries the
ones it was trained with, and every consumer (ground truth, peers, figures, models, planner)
takes them as arguments instead of keeping defaults of its own.

``LidarGeometry`` is the beam directions of an organised scan, derived from a ``SensorSpec``
(or read off a dataset).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mtgnav.config import ConfigError, from_dict, to_dict

PROFILE_NAMES = ("sidewalk", "offroad", "legged")  # see world.classes.PROFILES


# Bounds of the sizes the specs may ask for: a spec is untrusted input (a config, a manifest, a
# checkpoint) and sizes every array a dataset, a model and the planner allocate, so it is
# checked before any of them is.
MAX_K = 256  # TaskSpec.k, trajectories per frame
MAX_WAYPOINTS = 1024  # TaskSpec.n_waypoints
MAX_HORIZON = 1000.0  # [m] TaskSpec.horizon
MAX_RINGS = 512  # SensorSpec.n_rings
MAX_COLUMNS = 36_000  # SensorSpec columns: hfov_deg / azimuth_resolution_deg (0.01 deg)
MAX_SCANS = 64  # SensorSpec.n_scans
MAX_VELOCITIES = 10_000  # SensorSpec.n_velocities
MAX_SCAN_VALUES = 16 * 1024 * 1024  # n_scans x n_rings x columns of one observation


def _at_most(obj: object, name: str, value: float, bound: float, what: str = "") -> None:
    if value > bound:
        label = f"{type(obj).__name__}.{name}"
        raise ConfigError(f"{label} {value:,}{what} exceeds the bound {bound:,}")


def _positive(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not (isinstance(value, int | float) and value > 0):
            raise ConfigError(f"{type(obj).__name__}.{name} must be > 0, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{type(obj).__name__}.{name} must be finite, got {value!r}")


def _positive_int(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise ConfigError(f"{type(obj).__name__}.{name} must be an integer >= 1, got {value!r}")


@dataclass(frozen=True)
class LidarGeometry:
    """Beam directions of an organised scan: elevations (R,) and azimuths (W,) [rad]."""

    elevations: np.ndarray
    azimuths: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.elevations), len(self.azimuths)

    def directions(self) -> np.ndarray:
        """Unit beam directions (R, W, 3) in the sensor frame."""
        el = self.elevations[:, None]
        az = self.azimuths[None, :]
        return np.stack(
            np.broadcast_arrays(np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)),
            axis=-1,
        )

    def same_as(self, other: LidarGeometry, atol: float = 1e-6) -> bool:
        """True when both have the same shape and beam directions (within ``atol`` rad)."""
        return self is other or (
            self.shape == other.shape
            and np.allclose(self.elevations, other.elevations, atol=atol)
            and np.allclose(self.azimuths, other.azimuths, atol=atol)
        )


@dataclass(frozen=True)
class TaskSpec:
    """What is generated: K trajectories of ``n_waypoints`` covering ``horizon`` metres,
    towards directions within +-``fov_deg``/2 of the heading, for a robot ``profile``
    (what is traversable) of footprint radius ``robot_radius`` [m]."""

    k: int = 5
    n_waypoints: int = 16
    horizon: float = 15.0  # [m] distance of the targets and arc length of the paths
    fov_deg: float = 120.0
    profile: str = "sidewalk"
    robot_radius: float = 0.3  # [m]

    def __post_init__(self) -> None:
        _positive_int(self, ("k",))
        _at_most(self, "k", self.k, MAX_K)
        if isinstance(self.n_waypoints, bool) or not isinstance(self.n_waypoints, int):
            raise ConfigError(f"TaskSpec.n_waypoints must be an integer, got {self.n_waypoints!r}")
        if self.n_waypoints < 2:
            raise ConfigError(f"TaskSpec.n_waypoints must be >= 2, got {self.n_waypoints}")
        _at_most(self, "n_waypoints", self.n_waypoints, MAX_WAYPOINTS)
        _positive(self, ("horizon", "fov_deg"))
        _at_most(self, "horizon", self.horizon, MAX_HORIZON, " m")
        if self.fov_deg > 360:
            raise ConfigError(f"TaskSpec.fov_deg must be <= 360, got {self.fov_deg}")
        if self.profile not in PROFILE_NAMES:
            raise ConfigError(
                f"TaskSpec.profile {self.profile!r} is unknown; choose one of {list(PROFILE_NAMES)}"
            )
        if not (isinstance(self.robot_radius, int | float) and 0 <= self.robot_radius < 10):
            raise ConfigError(
                f"TaskSpec.robot_radius must lie in [0, 10) m, got {self.robot_radius}"
            )

    @property
    def half_fov(self) -> float:
        """Half the field of view [rad]."""
        return math.radians(self.fov_deg) / 2

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "task") -> TaskSpec:
        return from_dict(cls, data, where=where)


@dataclass(frozen=True)
class SensorSpec:
    """What the robot senses (defaults: a Velodyne VLP-16 at 0.6 m, lidar at 3 Hz, odometry at
    10 Hz, the last 3 scans and 10 velocities).

    Columns are centred on straight ahead: azimuth_j = -hfov/2 + (j + 0.5) * resolution; rings
    are evenly spaced from ``elevation_min_deg`` (ring 0) to ``elevation_max_deg``.
    """

    n_rings: int = 16
    elevation_min_deg: float = -15.0
    elevation_max_deg: float = 15.0
    azimuth_resolution_deg: float = 0.2
    hfov_deg: float = 360.0
    mount_height: float = 0.6  # [m] sensor above the ground under the robot
    min_range: float = 0.4  # [m]
    max_range: float = 100.0  # [m]
    scan_period: float = 1.0 / 3.0  # [s] between the scans of the history
    velocity_period: float = 0.1  # [s] between odometry readings
    n_scans: int = 3
    n_velocities: int = 10

    def __post_init__(self) -> None:
        _positive_int(self, ("n_rings", "n_scans", "n_velocities"))
        _at_most(self, "n_rings", self.n_rings, MAX_RINGS)
        _at_most(self, "n_scans", self.n_scans, MAX_SCANS)
        _at_most(self, "n_velocities", self.n_velocities, MAX_VELOCITIES)
        lo, hi = self.elevation_min_deg, self.elevation_max_deg
        if not (-90 < lo <= hi < 90):
            raise ConfigError(
                "SensorSpec.elevation_min_deg and elevation_max_deg (the elevations) must satisfy "
                f"-90 < min <= max < 90 [deg], got {lo}, {hi}"
            )
        if (self.n_rings == 1) != (lo == hi):
            raise ConfigError(
                f"SensorSpec: elevation_min_deg == elevation_max_deg exactly when n_rings == 1, "
                f"got {lo}, {hi} with {self.n_rings} rings"
            )
        _positive(self, ("hfov_deg", "azimuth_resolution_deg", "mount_height", "max_range"))
        _positive(self, ("scan_period", "velocity_period"))
        if self.hfov_deg > 360:
            raise ConfigError(f"SensorSpec.hfov_deg must lie in (0, 360], got {self.hfov_deg}")
        if self.azimuth_resolution_deg > self.hfov_deg:
            raise ConfigError(
                f"SensorSpec.azimuth_resolution_deg {self.azimuth_resolution_deg} exceeds "
                f"hfov_deg {self.hfov_deg}"
            )
        cols = self.hfov_deg / self.azimuth_resolution_deg
        if cols > MAX_COLUMNS:
            raise ConfigError(
                f"SensorSpec.azimuth_resolution_deg {self.azimuth_resolution_deg:g} makes "
                f"{cols:.4g} columns over hfov_deg {self.hfov_deg:g}, more than the bound "
                f"{MAX_COLUMNS:,}"
            )
        values = self.n_scans * self.n_rings * round(cols)
        if values > MAX_SCAN_VALUES:
            raise ConfigError(
                f"SensorSpec: n_scans x n_rings x columns = {self.n_scans} x {self.n_rings} x "
                f"{round(cols)} = {values:,} range values per observation, more than the bound "
                f"{MAX_SCAN_VALUES:,}"
            )
        if abs(cols - round(cols)) > 1e-6:
            raise ConfigError(
                f"SensorSpec.hfov_deg ({self.hfov_deg}) must be a multiple of "
                f"azimuth_resolution_deg ({self.azimuth_resolution_deg})"
            )
        if self.mount_height >= 100:
            raise ConfigError(f"SensorSpec.mount_height must be < 100 m, got {self.mount_height}")
        if not (0 <= self.min_range < self.max_range < 1e4):
            raise ConfigError(
                f"SensorSpec ranges must satisfy 0 <= min_range < max_range < 1e4 [m], got "
                f"{self.min_range}, {self.max_range}"
            )
        history = (self.n_scans - 1) * self.scan_period
        if history > self.n_velocities * self.velocity_period + 1e-9:
            raise ConfigError(
                f"SensorSpec: the oldest scan ({history:.3f} s back) predates the velocity "
                f"history ({self.n_velocities} x {self.velocity_period} s) needed to "
                "motion-compensate it"
            )

    @property
    def n_columns(self) -> int:
        return round(self.hfov_deg / self.azimuth_resolution_deg)

    @property
    def shape(self) -> tuple[int, int]:
        """(rings, columns) of one range image."""
        return self.n_rings, self.n_columns

    def geometry(self) -> LidarGeometry:
        """Beam directions: R ascending elevations and W azimuths [rad]."""
        el = np.linspace(self.elevation_min_deg, self.elevation_max_deg, self.n_rings)
        res = self.azimuth_resolution_deg
        az = -self.hfov_deg / 2 + (np.arange(self.n_columns) + 0.5) * res
        return LidarGeometry(np.deg2rad(el), np.deg2rad(az))

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "sensor") -> SensorSpec:
        return from_dict(cls, data, where=where)


def spec_mismatch(expected: Any, found: Any, what: str) -> str | None:
    """One line naming every field in which two specs of the same type differ, or None.

    ``what`` names the two sides, e.g. ``"checkpoint vs dataset"``.
    """
    a, b = to_dict(expected), to_dict(found)
    diffs = []
    for key in a:
        x, y = a[key], b.get(key)
        same = (
            math.isclose(x, y, rel_tol=1e-6, abs_tol=1e-9)
            if isinstance(x, float) and isinstance(y, int | float)
            else x == y
        )
        if not same:
            diffs.append(f"{key} {x!r} vs {y!r}")
    if not diffs:
        return None
    return f"{type(expected).__name__} differs ({what}): " + ", ".join(diffs)
