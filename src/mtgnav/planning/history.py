"""The streaming form of the planner's input: scans and odometry at their own rates.

``ScanHistory`` keeps the recent scans (converted from point clouds on arrival) and odometry
readings, and assembles the ``Observation`` the model was trained with:

- **Scans**: the newest scan, at stamp t0, and for i = 1 .. n_scans - 1 the scan nearest to
  t0 - i * scan_period, within ``scan_tolerance`` (default half a period). A lidar faster than
  the trained period has its intermediate scans skipped; a slower one, or a missed scan,
  leaves a slot empty: "too_short".
- **Velocities**: (v, w) linearly interpolated between readings at t0 - j * velocity_period,
  j = n_velocities - 1 .. 0 (the newest velocity is at the newest scan, as in training). The
  readings must reach back to the oldest of these times ("too_short") and forward to within
  ``odometry_gap`` of t0 (else "stale"); the newest reading is held over that gap.
- **Stale**: the newest scan older than ``max_scan_age`` than ``now`` (given, or the newest
  stamp on either stream).
- **Out of order**: a stamp not after the previous one on its stream is refused on arrival.
"""

from __future__ import annotations

import os
from collections import deque
from dataclasses import dataclass

import numpy as np

from mtgnav.config import ConfigError
from mtgnav.errors import MtgnavError
from mtgnav.sensors.pointcloud import CloudConfig, PointCloudError, cloud_to_scan
from mtgnav.sensors.scan import Observation, ObservationError, Scan
from mtgnav.spec import SensorSpec


class HistoryError(MtgnavError, ValueError):
    """The history cannot make an observation; ``status`` is "too_short", "stale" or
    "out_of_order"."""

    def __init__(self, status: str, message: str) -> None:
        super().__init__(f"{status}: {message}")
        self.status = status


@dataclass(frozen=True)
class HistoryConfig:
    """Tolerances of the streaming history [s]; None means half the sensor's scan period."""

    scan_tolerance: float | None = None
    odometry_gap: float = 0.25
    max_scan_age: float = 1.0
    keep: float = 1.0  # extra seconds kept beyond the span the model needs

    def __post_init__(self) -> None:
        for name in ("odometry_gap", "max_scan_age", "keep"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"HistoryConfig.{name} must be finite and >= 0, got {value!r}")
        if self.scan_tolerance is not None and not self.scan_tolerance > 0:
            raise ConfigError(
                f"HistoryConfig.scan_tolerance must be > 0 or None, got {self.scan_tolerance!r}"
            )


@dataclass
class Sensed:
    """An observation and what its input said: warnings of its clouds, few returns."""

    observation: Observation
    stamp: float | None = None
    warnings: tuple[str, ...] = ()
    low_returns: bool = False


@dataclass
class _Entry:
    scan: Scan
    warnings: tuple[str, ...]
    low_returns: bool


def _stamp(value: float, what: str) -> float:
    stamp = float(value)
    if not np.isfinite(stamp):
        raise HistoryError("out_of_order", f"{what} stamp must be finite, got {value!r}")
    return stamp


class ScanHistory:
    """Recent scans and odometry of one robot; see the module docstring."""

    def __init__(
        self,
        sensor: SensorSpec,
        cfg: HistoryConfig | None = None,
        cloud: CloudConfig | None = None,
    ) -> None:
        self.sensor = sensor
        self.cfg = cfg or HistoryConfig()
        self.cloud = cloud or CloudConfig()
        self._geometry = sensor.geometry()
        self._scans: deque[tuple[float, _Entry]] = deque()
        self._odom: deque[tuple[float, float, float]] = deque()  # (stamp, v, w)

    @property
    def tolerance(self) -> float:
        """Largest offset [s] of a history scan from its slot."""
        tol = self.cfg.scan_tolerance
        return 0.5 * self.sensor.scan_period if tol is None else tol

    def clear(self) -> None:
        """Forget every scan and odometry reading."""
        self._scans.clear()
        self._odom.clear()

    @property
    def newest_scan(self) -> Scan | None:
        """The newest scan (on the sensor's geometry), or None before the first."""
        return self._scans[-1][1].scan if self._scans else None

    def add_scan(self, cloud, stamp: float) -> None:
        """Add a sweep at ``stamp`` [s]: a ``Scan`` on the sensor's geometry or anything
        ``cloud_to_scan`` takes (raises PointCloudError on a bad cloud)."""
        stamp = _stamp(stamp, "scan")
        if self._scans and stamp <= self._scans[-1][0]:
            raise HistoryError(
                "out_of_order",
                f"scan stamp {stamp:.3f} s is not after the previous scan's "
                f"{self._scans[-1][0]:.3f} s",
            )
        if isinstance(cloud, Scan):
            if not cloud.geometry.same_as(self._geometry):
                raise ObservationError(
                    f"the scan's beam layout {cloud.geometry.shape} differs from the sensor "
                    f"spec's {self._geometry.shape} (or its beam directions do)"
                )
            entry = _Entry(cloud, (), False)
        else:
            binned = cloud_to_scan(cloud, self.sensor, stamp, self.cloud)
            entry = _Entry(binned.scan, binned.warnings, binned.low_returns)
        self._scans.append((stamp, entry))
        span = (self.sensor.n_scans - 1) * self.sensor.scan_period + self.tolerance + self.cfg.keep
        while self._scans[0][0] < stamp - span:
            self._scans.popleft()

    def add_odometry(self, v: float, w: float, stamp: float) -> None:
        """Add a velocity reading: linear v [m/s], angular w [rad/s] at ``stamp`` [s]."""
        stamp = _stamp(stamp, "odometry")
        if not (np.isfinite(v) and np.isfinite(w)):
            raise HistoryError("out_of_order", f"odometry must be finite, got v={v!r}, w={w!r}")
        if self._odom and stamp <= self._odom[-1][0]:
            raise HistoryError(
                "out_of_order",
                f"odometry stamp {stamp:.3f} s is not after the previous reading's "
                f"{self._odom[-1][0]:.3f} s",
            )
        self._odom.append((stamp, float(v), float(w)))
        span = self.sensor.n_velocities * self.sensor.velocity_period + self.cfg.keep
        span += self.cfg.odometry_gap + self.sensor.n_scans * self.sensor.scan_period
        while self._odom[0][0] < stamp - span:
            self._odom.popleft()

    def status(self, now: float | None = None) -> str:
        """ "ready", "too_short" or "stale" (what ``sensed`` would raise, without raising)."""
        try:
            self.sensed(now)
        except HistoryError as e:
            return e.status
        return "ready"

    def _pick_scans(self) -> list[_Entry]:
        s, period, tol = self.sensor.n_scans, self.sensor.scan_period, self.tolerance
        if not self._scans:
            raise HistoryError("too_short", f"no scan yet; the model needs {s}")
        stamps = np.array([t for t, _ in self._scans])
        t0 = stamps[-1]
        picked = []
        for i in range(s - 1, -1, -1):
            slot = t0 - i * period
            j = int(np.argmin(np.abs(stamps - slot)))
            if abs(stamps[j] - slot) > tol or (picked and self._scans[j][1] is picked[-1]):
                raise HistoryError(
                    "too_short",
                    f"no scan within {tol:.3f} s of {slot:.3f} s ({i} x {period:.3f} s before the "
                    f"newest); scans held from {stamps[0]:.3f} to {t0:.3f} s",
                )
            picked.append(self._scans[j][1])
        return picked

    def _velocities(self, t0: float) -> np.ndarray:
        n, period = self.sensor.n_velocities, self.sensor.velocity_period
        times = t0 - (n - 1 - np.arange(n)) * period  # (V,) oldest first
        if not self._odom:
            raise HistoryError("too_short", "no odometry yet")
        odom = np.array(self._odom)  # (M, 3)
        if odom[0, 0] > times[0] + 1e-9:
            raise HistoryError(
                "too_short",
                f"odometry starts at {odom[0, 0]:.3f} s; the model needs it from {times[0]:.3f} s "
                f"({n} readings {period:g} s apart up to the newest scan)",
            )
        if odom[-1, 0] < t0 - self.cfg.odometry_gap:
            raise HistoryError(
                "stale",
                f"the newest odometry ({odom[-1, 0]:.3f} s) is more than odometry_gap "
                f"{self.cfg.odometry_gap:g} s older than the newest scan ({t0:.3f} s)",
            )
        v = np.interp(times, odom[:, 0], odom[:, 1])
        w = np.interp(times, odom[:, 0], odom[:, 2])
        return np.stack([v, w], axis=-1).astype(np.float32)

    def sensed(self, now: float | None = None) -> Sensed:
        """The observation of the newest scan with its history; raises HistoryError."""
        if self._scans:
            t0 = self._scans[-1][0]
            latest = max(t0, self._odom[-1][0] if self._odom else t0)
            now = latest if now is None else float(now)
            if now - t0 > self.cfg.max_scan_age:
                raise HistoryError(
                    "stale",
                    f"the newest scan ({t0:.3f} s) is {now - t0:.3f} s old, more than "
                    f"max_scan_age {self.cfg.max_scan_age:g} s",
                )
        entries = self._pick_scans()
        t0 = self._scans[-1][0]
        obs = Observation(
            np.stack([e.scan.ranges for e in entries]),
            np.stack([e.scan.intensity for e in entries]),
            self._velocities(t0),
            self._geometry,
        ).validate(self.sensor.n_scans, self.sensor.n_velocities)
        warnings = tuple(dict.fromkeys(w for e in entries for w in e.warnings))
        return Sensed(obs, t0, warnings, any(e.low_returns for e in entries))


def sensed_from_clouds(
    clouds: list,
    sensor: SensorSpec,
    velocity=(0.0, 0.0),
    cloud: CloudConfig | None = None,
) -> Sensed:
    """An observation from 1 .. n_scans clouds, oldest first, taken ``scan_period`` apart.

    ``velocity``: one (v, w) held over the whole history, or (n_velocities, 2) readings, oldest
    first. With fewer clouds than n_scans the oldest is repeated (what a robot standing still
    sees), with the warning ``repeated_scans``.
    """
    cloud = cloud or CloudConfig()
    s = sensor.n_scans
    if not 1 <= len(clouds) <= s:
        raise HistoryError("too_short", f"give 1 to {s} clouds (oldest first), got {len(clouds)}")
    binned = []
    for c in clouds:
        try:
            binned.append(cloud_to_scan(c, sensor, 0.0, cloud))
        except PointCloudError as e:  # name the file, as every CLI error does
            if isinstance(c, (str, os.PathLike)) and not str(e).startswith(os.fspath(c)):
                raise PointCloudError(f"{os.fspath(c)}: {e}") from e
            raise
    warnings = [w for b in binned for w in b.warnings]
    if len(binned) < s:
        warnings.append(
            f"repeated_scans: {len(binned)} cloud(s) for {s} scans; the oldest repeated"
        )
        binned = [binned[0]] * (s - len(binned)) + binned
    vel = np.asarray(velocity, dtype=np.float32)
    if vel.shape == (2,):
        vel = np.tile(vel, (sensor.n_velocities, 1))
    obs = Observation(
        np.stack([b.scan.ranges for b in binned]),
        np.stack([b.scan.intensity for b in binned]),
        vel,
        sensor.geometry(),
    ).validate(s, sensor.n_velocities)
    return Sensed(obs, None, tuple(dict.fromkeys(warnings)), any(b.low_returns for b in binned))
