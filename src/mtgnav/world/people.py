"""Pedestrians: dynamic obstacles that the lidar sees but the traversability map does not hold.

Each person walks a fixed piecewise-linear route back and forth at a constant speed (or stands
still), so where everyone is at time t is a closed-form, vectorised function of t: no state and
no integration, and any time can be queried in any order. Routes are drawn on the map: every leg
is checked cell by cell to stay on the classes that person may walk on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mtgnav.config import ConfigError
from mtgnav.world.classes import NUM_CLASSES, Cls
from mtgnav.world.grid import SemanticMap

Range = tuple[float, float]

PAVED = (Cls.SIDEWALK, Cls.CROSSWALK)
_STEP = 0.2  # spacing of the map checks along a candidate leg [m]
_DIRECTIONS = 24  # candidate headings per leg


@dataclass
class PeopleConfig:
    """How many pedestrians there are and how they look and move.

    ``density`` counts people per 10,000 m^2 of paved walkable area (sidewalk and crosswalk
    cells); ``count``, when given, overrides it. Shares are fractions of the people, rounded to
    whole people.
    """

    density: float = 20.0
    count: int | None = None
    speed: Range = (0.8, 1.6)  # walking speed [m/s]
    radius: Range = (0.25, 0.35)  # body radius [m]
    height: Range = (1.6, 1.9)  # [m]
    grass_share: float = 0.15  # people whose routes may cross lawns
    standing_share: float = 0.15  # people standing still somewhere on their route
    waypoints: int = 6  # route vertices, start included
    leg_length: Range = (3.0, 25.0)  # length of one straight leg [m]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.density) and self.density >= 0):
            raise ConfigError(
                f"PeopleConfig.density must be a finite count >= 0, got {self.density}"
            )
        if self.count is not None and self.count < 0:
            raise ConfigError(f"PeopleConfig.count must be >= 0 or None, got {self.count}")
        for name in ("speed", "radius", "height", "leg_length"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
                raise ConfigError(
                    f"PeopleConfig.{name} must be a range 0 < low <= high, got {(lo, hi)}"
                )
        for name in ("grass_share", "standing_share"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(
                    f"PeopleConfig.{name} must lie in [0, 1], got {getattr(self, name)}"
                )
        if self.waypoints < 2:
            raise ConfigError(f"PeopleConfig.waypoints must be at least 2, got {self.waypoints}")


def _lut(classes) -> np.ndarray:
    """Boolean lookup table (NUM_CLASSES,) that is True for ``classes``."""
    lut = np.zeros(NUM_CLASSES, dtype=bool)
    lut[[int(c) for c in classes]] = True
    return lut


@dataclass(eq=False)
class Crowd:
    """P people walking fixed routes of M waypoints back and forth (0 -> M-1 -> 0 -> ...).

    Attributes:
        waypoints: (P, M, 2) route vertices, map frame [m]; repeated vertices are allowed.
        speed: (P,) walking speed [m/s]; 0 for people standing still.
        radius: (P,) body radius [m].
        height: (P,) body height [m].
        phase: (P,) distance already walked along the back-and-forth route at t = 0 [m].
        on_grass: (P,) whether the route may cross lawns (else sidewalks and crosswalks only).
    """

    waypoints: np.ndarray
    speed: np.ndarray
    radius: np.ndarray
    height: np.ndarray
    phase: np.ndarray
    on_grass: np.ndarray
    _arc: np.ndarray = field(init=False, repr=False)  # (P, M) distance to each vertex [m]

    def __post_init__(self) -> None:
        w = np.asarray(self.waypoints, dtype=np.float64)
        if w.ndim != 3 or w.shape[1] < 2 or w.shape[2] != 2:
            raise ValueError(f"waypoints must have shape (P, M >= 2, 2), got {w.shape}")
        self.waypoints = w
        for name in ("speed", "radius", "height", "phase"):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != (len(w),):
                raise ValueError(f"{name} must have shape ({len(w)},), got {a.shape}")
            setattr(self, name, a)
        self.on_grass = np.asarray(self.on_grass, dtype=bool)
        legs = np.linalg.norm(np.diff(w, axis=1), axis=-1)
        self._arc = np.concatenate([np.zeros((len(w), 1)), np.cumsum(legs, axis=1)], axis=1)

    def __len__(self) -> int:
        return len(self.waypoints)

    @property
    def route_length(self) -> np.ndarray:
        """(P,) length of each route one way [m]."""
        return self._arc[:, -1]

    @classmethod
    def spawn(cls, m: SemanticMap, cfg: PeopleConfig, seed: int) -> Crowd:
        """Place people on ``m`` and draw their routes; deterministic in ``seed``.

        Routes start on a random walkable cell; each leg takes one of several headings
        (favouring going on straight) and runs as far as the map allows up to a random length.
        Where no heading allows a leg of the minimum length the leg is left out (zero length).
        A map without sidewalk or crosswalk cells gets an empty crowd.
        """
        rng = np.random.default_rng(seed)
        paved_lut, lawn_lut = _lut(PAVED), _lut((*PAVED, Cls.GRASS))
        paved = paved_lut[m.classes]
        if cfg.count is not None:
            n = cfg.count
        else:
            n = round(cfg.density * paved.sum() * m.resolution**2 / 1e4)
        if n == 0 or not paved.any():
            return cls.empty(cfg.waypoints)
        on_grass = np.zeros(n, dtype=bool)
        on_grass[: round(cfg.grass_share * n)] = True
        on_grass = rng.permutation(on_grass)
        standing = np.zeros(n, dtype=bool)
        standing[: round(cfg.standing_share * n)] = True
        standing = rng.permutation(standing)

        start = np.empty((n, 2))
        for flag, mask in ((False, paved), (True, lawn_lut[m.classes])):
            cells = np.flatnonzero(mask)
            pick = cells[rng.integers(len(cells), size=int((on_grass == flag).sum()))]
            rc = np.stack(np.unravel_index(pick, m.shape), axis=-1) + rng.random((len(pick), 2))
            start[on_grass == flag] = m.frame.from_grid(rc)
        allowed = np.where(on_grass[:, None], lawn_lut[None, :], paved_lut[None, :])  # (P, C)

        lo, hi = cfg.leg_length
        dist = np.arange(1, math.ceil(hi / _STEP) + 1) * _STEP  # (S,)
        route = np.empty((n, cfg.waypoints, 2))
        route[:, 0] = start
        heading = rng.uniform(0, 2 * np.pi, size=n)
        rows = np.arange(n)
        for k in range(1, cfg.waypoints):
            ang = heading[:, None] + rng.uniform(0, 2 * np.pi, size=(n, 1))
            ang = ang + np.arange(_DIRECTIONS) * (2 * np.pi / _DIRECTIONS)  # (P, D)
            unit = np.stack([np.cos(ang), np.sin(ang)], axis=-1)  # (P, D, 2)
            pts = route[:, k - 1, None, None, :] + dist[None, None, :, None] * unit[:, :, None]
            ok = allowed[rows[:, None, None], m.lookup(pts)]  # (P, D, S)
            reach = np.where(ok.all(axis=-1), len(dist), np.argmin(ok, axis=-1)) * _STEP
            turn = np.cos(ang - heading[:, None])
            weight = (reach >= lo) * (1.2 + turn)  # going on straight is likelier than turning
            total = weight.sum(axis=1)
            cum = np.cumsum(weight, axis=1) / np.where(total > 0, total, 1.0)[:, None]
            choice = np.minimum((cum < rng.random((n, 1))).sum(axis=1), _DIRECTIONS - 1)
            length = np.minimum(rng.uniform(lo, hi, size=n), reach[rows, choice])
            length = np.where(total > 0, length, 0.0)
            route[:, k] = route[:, k - 1] + length[:, None] * unit[rows, choice]
            heading = np.where(total > 0, ang[rows, choice], heading)

        speed = np.where(standing, 0.0, rng.uniform(*cfg.speed, size=n))
        legs = np.linalg.norm(np.diff(route, axis=1), axis=-1).sum(axis=1)
        return cls(
            waypoints=route,
            speed=speed,
            radius=rng.uniform(*cfg.radius, size=n),
            height=rng.uniform(*cfg.height, size=n),
            phase=rng.random(n) * 2 * legs,
            on_grass=on_grass,
        )

    @classmethod
    def empty(cls, waypoints: int = 2) -> Crowd:
        """A crowd of nobody."""
        z = np.zeros(0)
        return cls(np.zeros((0, waypoints, 2)), z, z, z, z, np.zeros(0, dtype=bool))

    def positions(self, t: float) -> np.ndarray:
        """(P, 2) map-frame positions [m] at time ``t`` [s]."""
        total = self.route_length
        s = self.phase + self.speed * t
        s = np.mod(s, np.where(total > 0, 2 * total, 1.0))
        s = np.where(s > total, 2 * total - s, s)  # walking back
        m = self._arc.shape[1]
        k = np.clip((self._arc <= s[:, None]).sum(axis=1) - 1, 0, m - 2)
        rows = np.arange(len(self))
        a0, a1 = self._arc[rows, k], self._arc[rows, k + 1]
        f = np.divide(s - a0, a1 - a0, out=np.zeros_like(s), where=a1 > a0).clip(0.0, 1.0)
        p0, p1 = self.waypoints[rows, k], self.waypoints[rows, k + 1]
        return p0 + f[:, None] * (p1 - p0)

    def cylinders(self, t: float) -> np.ndarray:
        """(P, 4) float64 rows of (x [m], y [m], radius [m], height [m]) at time ``t`` [s]."""
        return np.column_stack([self.positions(t), self.radius, self.height])

    def near(self, xy: np.ndarray, radius: float, t: float) -> np.ndarray:
        """(Q, 4) cylinders at time ``t`` that reach within ``radius`` [m] of point ``xy`` (2,)."""
        cyl = self.cylinders(t)
        d = np.hypot(cyl[:, 0] - xy[0], cyl[:, 1] - xy[1])
        return cyl[d <= radius + cyl[:, 2]]
