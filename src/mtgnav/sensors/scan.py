"""A lidar scan as an organised range image, and the observation the models see.

Sensor frame: the robot frame (x forward, y left, z up) raised to the lidar's mount height, so
that the ground lies at about ``z = -mount_height``. Ring ``i`` has elevation
``elevations[i]`` (ring 0 is the lowest); column ``j`` has azimuth ``azimuths[j]``, increasing
counter-clockwise (from the robot's right to its left), zero straight ahead.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from mtgnav.errors import MtgnavError
from mtgnav.spec import LidarGeometry, SensorSpec

# Odometry beyond these is a sensor fault, not a robot moving (the models never saw it).
MAX_LINEAR_SPEED = 20.0  # [m/s]
MAX_ANGULAR_SPEED = 20.0  # [rad/s]


class ObservationError(MtgnavError, ValueError):
    """Sensor data is malformed (wrong shape, NaN, empty)."""


def describe(value) -> str:
    """A short account of a value for an error message: an array's shape and dtype, a list's
    length, else its repr (cut to 60 characters) and type."""
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    if isinstance(value, list | tuple):
        return f"a {type(value).__name__} of {len(value)} item(s)"
    text = repr(value)
    text = text if len(text) <= 60 else text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def real_number(value, what: str, error: type[MtgnavError] = ObservationError) -> float:
    """``value`` as a float when it is a real number (a Python or NumPy int or float, or a 0-d
    numeric array), else ``error`` naming ``what``, what was given and what is expected. Not
    checked for finiteness; booleans and strings are refused."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        return float(value)
    if isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_):
        return float(value)
    raise error(f"{what} must be a real number, got {describe(value)}")


def _check_array(value, what: str, expected: str) -> None:
    """ObservationError unless ``value`` is a numeric (not boolean) NumPy array."""
    if not isinstance(value, np.ndarray):
        raise ObservationError(
            f"{what} must be a NumPy array of numbers {expected}, got {describe(value)}"
        )
    if value.dtype.kind not in "iuf":
        raise ObservationError(f"{what} must be numbers {expected}, got dtype {value.dtype}")


@dataclass
class Scan:
    """One lidar sweep.

    Attributes:
        ranges: (R, W) float32 range [m]; 0 where the beam gave no return.
        intensity: (R, W) uint8 reflectivity, 0 where no return.
        geometry: beam directions.
        stamp: time [s].
    """

    ranges: np.ndarray
    intensity: np.ndarray
    geometry: LidarGeometry
    stamp: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.geometry, LidarGeometry):
            raise ObservationError(
                f"Scan.geometry must be a LidarGeometry, got {describe(self.geometry)}"
            )
        _check_array(self.ranges, "Scan.ranges", "[m] of shape (R, W)")
        _check_array(self.intensity, "Scan.intensity", "0-255 of shape (R, W)")
        if self.ranges.shape != self.geometry.shape or self.intensity.shape != self.ranges.shape:
            raise ObservationError(
                f"scan arrays {self.ranges.shape}/{self.intensity.shape} do not match the "
                f"lidar geometry {self.geometry.shape}"
            )

    def points(self) -> np.ndarray:
        """Returned points (N, 5): x, y, z [m] in the sensor frame, intensity, ring index."""
        valid = self.ranges > 0
        xyz = self.geometry.directions()[valid] * self.ranges[valid][:, None]
        ring = np.broadcast_to(np.arange(self.ranges.shape[0])[:, None], self.ranges.shape)
        return np.concatenate(
            [xyz, self.intensity[valid][:, None].astype(np.float64), ring[valid][:, None]], axis=1
        ).astype(np.float32)


@dataclass
class Observation:
    """What the robot senses at one planning step: its last S scans and last V velocities
    (``SensorSpec.n_scans`` and ``n_velocities``: 3 and 10 by default).

    Attributes:
        ranges: (S, R, W) float32 range images of the last S scans, oldest first [m].
        intensity: (S, R, W) uint8.
        velocities: (V, 2) float32 (linear [m/s], angular [rad/s]) odometry, oldest first.
        geometry: beam directions shared by the scans.
    """

    ranges: np.ndarray
    intensity: np.ndarray
    velocities: np.ndarray
    geometry: LidarGeometry

    def __post_init__(self) -> None:
        self._check_types()

    def _check_types(self) -> None:
        """ObservationError unless every field has its type (arrays of numbers, a geometry);
        cheap, so every generator call gets the project's error for a list or None."""
        _check_array(self.ranges, "Observation.ranges", "[m] of shape (S, R, W)")
        _check_array(self.intensity, "Observation.intensity", "0-255 of shape (S, R, W)")
        _check_array(self.velocities, "Observation.velocities", "[m/s, rad/s] of shape (V, 2)")
        if not isinstance(self.geometry, LidarGeometry):
            raise ObservationError(
                f"Observation.geometry must be a LidarGeometry, got {describe(self.geometry)}"
            )

    def _check_ranges(self) -> None:
        """Raise ObservationError naming what is wrong with ranges."""
        if not np.all(np.isfinite(self.ranges)):
            raise ObservationError("ranges contain NaN or infinite values")
        if np.any(self.ranges < 0):
            raise ObservationError("ranges contain negative values")
        empty = ~np.any(self.ranges > 0, axis=(1, 2))
        if np.any(empty):
            raise ObservationError(
                f"ranges: scan(s) {np.flatnonzero(empty).tolist()} have no returns "
                "(all zero or NaN: a dead or blocked lidar)"
            )

    def validate(
        self, n_scans: int = SensorSpec.n_scans, n_velocities: int = SensorSpec.n_velocities
    ) -> Observation:
        """Raise ObservationError naming the problem; return self when the data is usable."""
        self._check_types()
        r, w = self.geometry.shape
        if self.ranges.shape != (n_scans, r, w):
            raise ObservationError(
                f"ranges must have shape ({n_scans}, {r}, {w}) (scans, rings, columns), "
                f"got {self.ranges.shape}"
            )
        if self.intensity.shape != self.ranges.shape:
            raise ObservationError(
                f"intensity shape {self.intensity.shape} differs from ranges {self.ranges.shape}"
            )
        # Two reductions decide the usual case: a NaN propagates into both, an infinity into
        # one; only a failing observation runs the checks that name its fault.
        lo, hi = self.ranges.min(), self.ranges.max(axis=(1, 2))
        if not (lo >= 0 and np.all(hi > 0) and np.all(hi < np.inf)):
            self._check_ranges()
        inten = self.intensity
        if inten.dtype != np.uint8 and (
            not np.all(np.isfinite(inten)) or inten.min() < 0 or inten.max() > 255
        ):
            raise ObservationError(
                f"intensity must lie in [0, 255] (uint8 reflectivity), got values in "
                f"[{np.nanmin(inten) if np.isfinite(inten).any() else 'nan'}, "
                f"{np.nanmax(inten) if np.isfinite(inten).any() else 'nan'}]"
            )
        if self.velocities.shape != (n_velocities, 2):
            raise ObservationError(
                f"velocities must have shape ({n_velocities}, 2) (linear, angular), "
                f"got {self.velocities.shape}"
            )
        if not np.all(np.isfinite(self.velocities)):
            raise ObservationError("velocities contain NaN or infinite values")
        for col, (what, unit, limit) in enumerate(
            (("linear", "m/s", MAX_LINEAR_SPEED), ("angular", "rad/s", MAX_ANGULAR_SPEED))
        ):
            worst = float(np.abs(self.velocities[:, col]).max())
            if worst > limit:
                raise ObservationError(
                    f"velocities[:, {col}] ({what}) reach {worst:g} {unit}, beyond the "
                    f"plausible +-{limit:g} {unit}: bad odometry"
                )
        return self
