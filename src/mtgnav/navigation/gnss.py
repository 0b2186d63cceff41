"""A robot that knows its pose from a noisy GNSS receiver fused with wheel odometry.

**The receiver** (``Gnss``): fixes at ``rate_hz`` (1-10 Hz), each the true position plus a
slowly drifting bias (a first-order Gauss-Markov process per axis: stationary standard
deviation ``bias_std``, correlation time ``bias_tau``; multipath and atmosphere, what makes a
consumer receiver metres off for minutes) plus white noise ``noise_std``: a few metres in all.

**The filter** (``GnssLocalisation``, the ``localisation`` interface of
``navigation.loop.navigate``): an extended Kalman filter on (x, y, yaw) that predicts with the
odometry (unicycle, the measured speed and turn rate, their noise ``odom_std``) on every
odometry tick and corrects with each fix (its covariance the bias and white noise together,
since the bias cannot be told from the position by GNSS alone). It starts at the first fix with
the true heading plus ``initial_yaw_std_deg`` of error (a compass at start-up); the heading is
then observed through the motion. Odometry alone drifts without bound over a long drive; raw
fixes jump by their white noise at every fix; the fused estimate follows the fixes' slow bias
but not their jumps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mtgnav.config import ConfigError


@dataclass
class GnssConfig:
    """The receiver and the filter (SI units: m, s, deg)."""

    rate_hz: float = 5.0
    noise_std: float = 1.0  # white noise per axis [m]
    bias_std: float = 2.0  # stationary std of the drifting bias per axis [m]
    bias_tau: float = 120.0  # its correlation time [s]
    odom_std: tuple[float, float] = (0.05, 0.03)  # filter's odometry noise (v [m/s], w [rad/s])
    initial_yaw_std_deg: float = 5.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 0.1 <= self.rate_hz <= 20.0):
            raise ConfigError(f"GnssConfig.rate_hz must lie in [0.1, 20] Hz, got {self.rate_hz}")
        for name in ("noise_std", "bias_std", "initial_yaw_std_deg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"GnssConfig.{name} must be >= 0, got {value!r}")
        if not (math.isfinite(self.bias_tau) and self.bias_tau > 0):
            raise ConfigError(f"GnssConfig.bias_tau must be > 0 s, got {self.bias_tau}")
        if len(self.odom_std) != 2 or not all(math.isfinite(v) and v > 0 for v in self.odom_std):
            raise ConfigError(f"GnssConfig.odom_std must be two values > 0, got {self.odom_std}")


class Gnss:
    """The receiver: ``fix(t, xy)`` returns the measured position (2,) [m] at time ``t``."""

    def __init__(self, cfg: GnssConfig, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng
        self.bias = rng.standard_normal(2) * cfg.bias_std
        self.t: float | None = None

    def fix(self, t: float, xy: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        if self.t is not None and t > self.t:
            a = math.exp(-(t - self.t) / cfg.bias_tau)  # exact discretisation of the process
            self.bias = a * self.bias + math.sqrt(1 - a * a) * cfg.bias_std * (
                self.rng.standard_normal(2)
            )
        self.t = t
        return (
            np.asarray(xy, dtype=np.float64)[:2]
            + self.bias
            + self.rng.standard_normal(2) * (cfg.noise_std)
        )


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class GnssLocalisation:
    """GNSS fixes fused with odometry (module docstring). ``fixes`` keeps (t, x, y) of every
    fix of the current run for the recordings and tests."""

    def __init__(self, cfg: GnssConfig | None = None):
        self.cfg = cfg or GnssConfig()
        self.reset(0)

    def reset(self, seed: int) -> None:
        """A new run: a new receiver bias and noise stream (deterministic in ``seed``)."""
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0x6E55]))
        self.gnss = Gnss(self.cfg, self.rng)
        self.x: np.ndarray | None = None  # (3,) x, y, yaw
        self.P = np.zeros((3, 3))
        self.t_last = 0.0
        self.next_fix = 0.0
        self.fixes: list[tuple[float, float, float]] = []

    def update(self, t: float, true_pose: np.ndarray, v_meas: float, w_meas: float) -> np.ndarray:
        """The believed pose (3,) at time ``t`` [s] after odometry ``v_meas`` [m/s], ``w_meas``
        [rad/s] (held since the last call) and, when one is due, a fix of ``true_pose``."""
        cfg = self.cfg
        true_pose = np.asarray(true_pose, dtype=np.float64)
        if self.x is None:
            z = self.gnss.fix(t, true_pose[:2])
            self.fixes.append((t, float(z[0]), float(z[1])))
            yaw_std = math.radians(cfg.initial_yaw_std_deg)
            yaw = _wrap(true_pose[2] + self.rng.standard_normal() * yaw_std)
            self.x = np.array([z[0], z[1], yaw])
            r = cfg.noise_std**2 + cfg.bias_std**2
            self.P = np.diag([r, r, max(yaw_std, 1e-3) ** 2])
            self.t_last, self.next_fix = t, t + 1.0 / cfg.rate_hz
            return self.x.copy()
        dt = t - self.t_last
        if dt > 0:
            self._predict(dt, v_meas, w_meas)
            self.t_last = t
        if t >= self.next_fix - 1e-9:
            self.next_fix += 1.0 / cfg.rate_hz
            z = self.gnss.fix(t, true_pose[:2])
            self.fixes.append((t, float(z[0]), float(z[1])))
            self._correct(z)
        return self.x.copy()

    def _predict(self, dt: float, v: float, w: float) -> None:
        x, y, yaw = self.x
        mid = yaw + 0.5 * w * dt
        c, s = math.cos(mid), math.sin(mid)
        self.x = np.array([x + v * c * dt, y + v * s * dt, _wrap(yaw + w * dt)])
        f = np.array([[1.0, 0.0, -v * s * dt], [0.0, 1.0, v * c * dt], [0.0, 0.0, 1.0]])
        g = np.array([[c * dt, -0.5 * v * s * dt * dt], [s * dt, 0.5 * v * c * dt * dt],
                      [0.0, dt]])  # fmt: skip
        sv, sw = self.cfg.odom_std
        q = g @ np.diag([sv * sv, sw * sw]) @ g.T
        self.P = f @ self.P @ f.T + q

    def _correct(self, z: np.ndarray) -> None:
        h = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        r = (self.cfg.noise_std**2 + self.cfg.bias_std**2) * np.eye(2)
        s = h @ self.P @ h.T + r
        k = self.P @ h.T @ np.linalg.inv(s)
        self.x = self.x + k @ (z - self.x[:2])
        self.x[2] = _wrap(self.x[2])
        self.P = (np.eye(3) - k @ h) @ self.P
