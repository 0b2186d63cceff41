"""The simulated robot's body and its path follower, shared by the data drives
(``simulation.drive``) and the closed loop (``navigation``).

**The unicycle.** State (x [m], y [m], yaw [rad], v [m/s], w [rad/s]) in the map frame,
stepped every ``dt``: the commands are clipped to ``[0, max_speed]`` and ``+-max_yaw_rate`` and
approached within ``max_accel`` and ``max_yaw_accel``; the executed velocities are those plus
process noise (v never below 0); the pose moves along the executed velocities at the tick's mid
heading. A robot at rest does not creep (noise only while it moves) unless ``noise_at_rest``.

**The follower** (pure pursuit, regulated). Each tick it finds the path point nearest the
robot within one lookahead (plus a metre) ahead of the last one, and steers along the arc to
the *target*: the path point ``L`` metres further on, ``L = clip(v * lookahead_time,
min_lookahead, lookahead)`` (short when slow, as after a turn in place beside a wall), measured
from the robot's projection on the path and interpolated (``from_projection``; else from the
nearest vertex, to the first vertex past it). It turns in place when the target lies more than
``turn_in_place_deg`` off its heading (``moving_turn_in_place_deg`` above ``slow_speed``) and
until it lies within ``align_deg``, slowing its spin so as to stop facing it (``spin_brake``).
Its speed is the cruise speed times cos(bearing of the target), capped so that the yaw rate
stays within its limit, braked ahead of turns (each path point's speed limit keeps the yaw
rate within its limit over a ``turn_chord`` chord) and braked to stop at the path's end and at
*corners*: points where the path turns by more than ``corner_deg`` over ``turn_chord`` (the
largest turn nearby). The target never passes the next corner, so the robot drives to it,
stops on it, turns in place and goes on: it cuts no corner, which is where a path that clears a
wall by a few centimetres more than the robot's radius passes the wall closest.

The data drive uses the follower with ``DATA_FOLLOWER`` (fixed 2 m lookahead from the nearest
vertex, no corner stops, full-rate spins: the drives every stored sample comes from); the
closed loop uses ``VehicleConfig``'s defaults (tight tracking). See ``docs/vehicle.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from mtgnav.config import ConfigError


@dataclass
class VehicleConfig:
    """The robot's motion limits, noise and follower (SI units: m, s; angles in deg)."""

    max_speed: float = 1.5  # [m/s], the middle of the training drives' cruise speeds
    max_accel: float = 1.0  # [m/s^2]
    max_yaw_rate: float = 1.0  # [rad/s]
    max_yaw_accel: float = 2.0  # [rad/s^2]
    process_noise: tuple[float, float] = (0.02, 0.02)  # executed-velocity std (v, w)
    odom_noise: tuple[float, float] = (0.02, 0.01)  # odometry measurement std (v, w)
    noise_at_rest: bool = False  # process noise also at rest (the data drives' robot creeps)
    lookahead: float = 1.0  # pure-pursuit lookahead at speed [m]
    min_lookahead: float = 0.3  # ... and at rest [m]
    lookahead_time: float = 0.6  # [s] of travel at the current speed, between the two
    from_projection: bool = True  # lookahead from the robot's projection, target interpolated
    turn_in_place_deg: float = 30.0  # spin in place when the target is this far off, slow
    moving_turn_in_place_deg: float = 90.0  # ... and when moving faster than slow_speed
    slow_speed: float = 0.3  # [m/s]
    align_deg: float = 4.0  # a spin in place ends with the target this close to the heading
    spin_brake: bool = True  # slow the spin so as to stop facing the target
    turn_chord: float = 0.5  # [m] the scale at which path turns are measured
    corner_deg: float = 60.0  # stop and turn in place where the path turns more (180: never)

    def __post_init__(self) -> None:
        positive = ("max_speed", "max_accel", "max_yaw_rate", "max_yaw_accel", "lookahead")
        positive += ("min_lookahead", "turn_chord", "align_deg")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"VehicleConfig.{name} must be > 0, got {value!r}")
        for name in ("lookahead_time", "slow_speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"VehicleConfig.{name} must be >= 0, got {value!r}")
        if self.min_lookahead > self.lookahead:
            raise ConfigError(
                f"VehicleConfig.min_lookahead {self.min_lookahead} must not exceed "
                f"lookahead {self.lookahead}"
            )
        for name in ("turn_in_place_deg", "moving_turn_in_place_deg", "corner_deg"):
            value = getattr(self, name)
            if not 0 < value <= 180:
                raise ConfigError(f"VehicleConfig.{name} must lie in (0, 180], got {value}")
        if not self.align_deg <= min(self.turn_in_place_deg, self.moving_turn_in_place_deg):
            raise ConfigError(
                f"VehicleConfig.align_deg {self.align_deg} must not exceed turn_in_place_deg "
                "or moving_turn_in_place_deg (a spin would never start or never end)"
            )
        if min(self.process_noise) < 0 or min(self.odom_noise) < 0:
            raise ConfigError("VehicleConfig.process_noise and odom_noise must be >= 0")

    def limits(self) -> np.ndarray:
        """(4,) max_speed, max_yaw_rate, max_accel, max_yaw_accel, for the numba kernels."""
        return np.array([self.max_speed, self.max_yaw_rate, self.max_accel, self.max_yaw_accel])

    def follower(self) -> np.ndarray:
        """(9,) the follower's settings (angles in rad, flags as 0/1), for the numba kernels."""
        return np.array(
            [
                self.lookahead,
                self.min_lookahead,
                self.lookahead_time,
                float(self.from_projection),
                math.radians(self.turn_in_place_deg),
                math.radians(self.moving_turn_in_place_deg),
                math.radians(self.align_deg),
                self.slow_speed,
                float(self.spin_brake),
            ]
        )


# The data drives' follower (what every stored sample was driven with): a fixed lookahead from
# the nearest route vertex, spins at full rate entered at 45 deg (90 deg when moving) and left at
# 27 deg, no corner stops, process noise at rest too. ``data_vehicle`` fills in the rest.
DATA_FOLLOWER = {
    "noise_at_rest": True,
    "lookahead_time": 0.0,
    "from_projection": False,
    "turn_in_place_deg": 45.0,
    "moving_turn_in_place_deg": 90.0,
    "slow_speed": 0.3,
    "align_deg": 27.0,
    "spin_brake": False,
    "corner_deg": 180.0,
}


def data_vehicle(**limits) -> VehicleConfig:
    """The data drives' vehicle: ``DATA_FOLLOWER`` with the given limits and noise, its
    lookahead also its minimum lookahead and the chord of its turn speed limits."""
    look = limits.get("lookahead", VehicleConfig.lookahead)
    base = {**DATA_FOLLOWER, "min_lookahead": look, "turn_chord": look}
    return VehicleConfig(**(base | limits))


def wrap(angle: float) -> float:
    """``angle`` [rad] wrapped to (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def arc_length(path: np.ndarray) -> np.ndarray:
    """Cumulative arc length (P,) [m] of a polyline (P, 2)."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])


def point_at(pts: np.ndarray, s: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Points (Q, 2) at arc lengths q (Q,) along a polyline (K, 2) with arc lengths s (K,)."""
    return np.stack([np.interp(q, s, pts[:, 0]), np.interp(q, s, pts[:, 1])], axis=-1)


def path_turns(path: np.ndarray, s: np.ndarray, chord: float) -> np.ndarray:
    """Heading change (P,) [rad] at each point of ``path`` (P, 2) between the chords to the
    points ``chord`` m before and after it (0 where a chord would be cut short by an end)."""
    before, after = point_at(path, s, s - chord), point_at(path, s, s + chord)
    h0 = np.arctan2(path[:, 1] - before[:, 1], path[:, 0] - before[:, 0])
    h1 = np.arctan2(after[:, 1] - path[:, 1], after[:, 0] - path[:, 0])
    turn = np.abs(np.angle(np.exp(1j * (h1 - h0))))
    turn[(s < chord) | (s > s[-1] - chord)] = 0.0
    return turn


def turn_speed_cap(path: np.ndarray, s: np.ndarray, chord: float, max_w: float) -> np.ndarray:
    """Speed limit (P,) [m/s] that keeps the yaw rate within ``max_w`` through the turns of
    ``path`` (P, 2): ``max_w`` x chord / the turn over the chord."""
    return max_w * chord / np.maximum(path_turns(path, s, chord), 1e-6)


def path_corners(path: np.ndarray, s: np.ndarray, chord: float, corner_deg: float) -> np.ndarray:
    """Arc lengths (C,) [m] of the corners of ``path`` (P, 2): points turning by more than
    ``corner_deg`` over ``chord`` that turn the most within ``chord`` either side."""
    if corner_deg >= 180.0 or len(path) < 3:
        return np.zeros(0)
    turn = path_turns(path, s, chord)
    sharp = np.flatnonzero(turn > math.radians(corner_deg))
    keep = []
    for i in sharp:
        near = np.abs(s - s[i]) <= chord
        first = int(np.flatnonzero(near)[np.argmax(turn[near])])
        if first == i:
            keep.append(s[i])
    return np.asarray(keep, dtype=np.float64)


@numba.njit(cache=True)
def _accelerate(v, v_cmd, max_v, max_acc, dt):
    """Speed after one tick towards ``v_cmd`` clipped to [0, max_v], within ``max_acc``."""
    v_cmd = min(max(v_cmd, 0.0), max_v)
    return v + min(max(v_cmd - v, -max_acc * dt), max_acc * dt)


@numba.njit(cache=True)
def _unicycle(x, y, yaw, v, w, v_cmd, w_cmd, lim, dt, nv, nw, noise_at_rest):
    """One tick; ``lim`` = (max_v, max_w, max_acc, max_alpha). Returns the new
    (x, y, yaw, v, w) and the executed (ve, we)."""
    v = _accelerate(v, v_cmd, lim[0], lim[2], dt)
    w_cmd = min(max(w_cmd, -lim[1]), lim[1])
    w += min(max(w_cmd - w, -lim[3] * dt), lim[3] * dt)
    if noise_at_rest:
        ve = max(v + nv, 0.0)
        we = w + nw
    else:
        ve = max(v + nv, 0.0) if abs(v) > 1e-3 else v
        we = w + nw if (abs(v) > 1e-3 or abs(w) > 1e-3) else w
    mid = yaw + 0.5 * we * dt
    x += ve * math.cos(mid) * dt
    y += ve * math.sin(mid) * dt
    yaw = math.atan2(math.sin(yaw + we * dt), math.cos(yaw + we * dt))
    return x, y, yaw, v, w, ve, we


@numba.njit(cache=True)
def _nearest(path, s, idx, x, y, window):
    """Index of the path point nearest (x, y) among those within ``window`` m (arc) from
    ``idx`` on (the first of equals)."""
    best = idx
    bd = np.inf
    j = idx
    while j < path.shape[0] and s[j] <= s[idx] + window:
        d = (path[j, 0] - x) ** 2 + (path[j, 1] - y) ** 2
        if d < bd:
            bd = d
            best = j
        j += 1
    return best


@numba.njit(cache=True)
def _projection(path, s, idx, x, y):
    """(arc length [m], distance [m]) of (x, y)'s projection on the path segments either side
    of ``idx``."""
    best_s = s[idx]
    best_d = (path[idx, 0] - x) ** 2 + (path[idx, 1] - y) ** 2
    for a in (idx - 1, idx):
        if a < 0 or a + 1 >= path.shape[0]:
            continue
        ex, ey = path[a + 1, 0] - path[a, 0], path[a + 1, 1] - path[a, 1]
        n2 = ex * ex + ey * ey
        if n2 < 1e-18:
            continue
        t = min(max(((x - path[a, 0]) * ex + (y - path[a, 1]) * ey) / n2, 0.0), 1.0)
        px, py = path[a, 0] + t * ex, path[a, 1] + t * ey
        d = (px - x) ** 2 + (py - y) ** 2
        if d < best_d:
            best_d, best_s = d, s[a] + t * (s[a + 1] - s[a])
    return best_s, math.sqrt(best_d)


@numba.njit(cache=True)
def _command(path, s, cap, idx, x, y, yaw, v, speed, turning, stop_rel, lim, fol, dt):
    """(v_cmd, w_cmd, turning) towards the path from the robot at (x, y, yaw) moving at v.

    ``speed``: the cruise speed; ``stop_rel``: how far [m] (arc) past point ``idx`` to stop
    and not aim past (inf: nowhere); ``cap`` (P,): each point's turn speed limit; ``lim`` =
    (max_v, max_w, max_acc, max_alpha); ``fol``: ``VehicleConfig.follower()``. The yaw rate
    command steers with the speed the robot has after this tick's acceleration.
    """
    p = path.shape[0]
    max_w, max_acc = lim[1], lim[2]
    look = min(max(v * fol[2], fol[1]), fol[0])
    if fol[3] > 0.5:
        s0 = _projection(path, s, idx, x, y)[0]
        a = min(s0 + look, s[idx] + stop_rel, s[p - 1])
        j = idx
        while j < p - 2 and s[j + 1] < a:
            j += 1
        seg = s[j + 1] - s[j]
        t = (a - s[j]) / seg if seg > 1e-12 else 0.0
        tx = path[j, 0] + t * (path[j + 1, 0] - path[j, 0])
        ty = path[j, 1] + t * (path[j + 1, 1] - path[j, 1])
    else:
        s0 = s[idx]
        j = idx
        while j < p - 1 and s[j] < s0 + look:
            j += 1
        tx, ty = path[j, 0], path[j, 1]
    dx = tx - x
    dy = ty - y
    lx = math.cos(yaw) * dx + math.sin(yaw) * dy
    ly = -math.sin(yaw) * dx + math.cos(yaw) * dy
    alpha = math.atan2(ly, lx)
    enter = fol[4] if v < fol[7] else fol[5]
    turning = abs(alpha) > (fol[6] if turning else enter)
    if turning:
        rate = max_w
        if fol[8] > 0.5:
            rate = min(max_w, math.sqrt(2.0 * lim[3] * max(abs(alpha) - 0.5 * fol[6], 0.0)))
        return 0.0, math.copysign(rate, alpha), True
    kappa = 2.0 * ly / max(lx * lx + ly * ly, 1e-6)
    v_cmd = speed * math.cos(alpha)
    if abs(kappa) > 1e-9:
        v_cmd = min(v_cmd, max_w / abs(kappa))
    j = idx
    while j < p and s[j] <= s0 + look + speed**2 / (2.0 * max_acc):
        ahead = max(s[j] - s0 - look, 0.0)
        v_cmd = min(v_cmd, math.sqrt(cap[j] ** 2 + 2.0 * max_acc * ahead))
        j += 1
    v_cmd = min(v_cmd, math.sqrt(2.0 * max_acc * max(stop_rel - (s0 - s[idx]), 0.0)))
    return v_cmd, _accelerate(v, v_cmd, lim[0], max_acc, dt) * kappa, False


def step(
    state: np.ndarray, v_cmd: float, w_cmd: float, cfg: VehicleConfig, dt: float, noise: np.ndarray
) -> tuple[np.ndarray, float, float]:
    """One tick of the unicycle: (new state (5,), executed v, executed w); ``noise`` (2,) is
    the process noise drawn for this tick (added only while the robot moves unless
    ``cfg.noise_at_rest``)."""
    x, y, yaw, v, w = (float(a) for a in state)
    out = _unicycle(
        x, y, yaw, v, w, float(v_cmd), float(w_cmd), cfg.limits(), dt,
        float(noise[0]), float(noise[1]), cfg.noise_at_rest,
    )  # fmt: skip
    return np.array(out[:5]), out[5], out[6]


@dataclass
class Pursuit:
    """A path being followed: points (P, 2) in the map frame, their arc lengths (P,), the index
    of the path point nearest the robot so far (it only moves forward), whether the robot is
    turning in place, and (filled in by the first command) each point's turn speed limit (P,)
    and the arc lengths of the corners not yet reached (C,)."""

    path: np.ndarray
    s: np.ndarray
    index: int = 0
    turning: bool = False
    cap: np.ndarray | None = None
    corners: np.ndarray | None = None

    @classmethod
    def along(cls, path: np.ndarray) -> Pursuit:
        path = np.asarray(path, dtype=np.float64)
        return cls(path, arc_length(path))

    @property
    def remaining(self) -> float:
        """Arc length [m] from the nearest point to the end."""
        return float(self.s[-1] - self.s[self.index])

    def prepare(self, cfg: VehicleConfig) -> None:
        """Compute the turn speed limits and corners for ``cfg`` (once: a path is followed
        with one config)."""
        if self.cap is None:
            self.cap = turn_speed_cap(self.path, self.s, cfg.turn_chord, cfg.max_yaw_rate)
            self.corners = path_corners(self.path, self.s, cfg.turn_chord, cfg.corner_deg)


_REACHED = 0.01  # [m] a corner (or the end) this close ahead counts as reached


def pursuit_command(
    pursuit: Pursuit,
    state: np.ndarray,
    cfg: VehicleConfig,
    speed: float | None = None,
    dt: float = 1.0 / 30.0,
) -> tuple[float, float, bool]:
    """(v_cmd [m/s], w_cmd [rad/s], spinning) to follow ``pursuit`` from ``state`` (5,) at
    cruise ``speed`` (``cfg.max_speed`` when None), stopping at the path's end; ``dt`` [s] is
    the tick the command is for (the speed it reaches in that tick steers).

    Advances ``pursuit.index`` to the nearest path point within one lookahead (plus a metre)
    ahead of the current one, and passes the corners reached.
    """
    pursuit.prepare(cfg)
    x, y, yaw, v = (float(a) for a in state[:4])
    p, s = pursuit.path, pursuit.s
    if len(p) < 2 or s[-1] < 1e-9:
        return 0.0, 0.0, False
    i = pursuit.index = int(_nearest(p, s, pursuit.index, x, y, cfg.lookahead + 1.0))
    s0 = float(_projection(p, s, i, x, y)[0]) if cfg.from_projection else float(s[i])
    corners = pursuit.corners
    ahead = (corners >= s0 + _REACHED) & ((corners >= s0 + 0.15) | (v >= 0.05))
    pursuit.corners = corners = corners[ahead]
    end = float(s[-1])
    if end - s0 < _REACHED:  # arrived: no spin on the spot at the very end
        pursuit.turning = False
        return 0.0, 0.0, False
    stop = float(corners[0]) if len(corners) else end
    # The stop is brought forward by this tick's travel: braking starts a tick late otherwise.
    v_cmd, w_cmd, turning = _command(
        p, s, pursuit.cap, i, x, y, yaw, v, cfg.max_speed if speed is None else speed,
        pursuit.turning, stop - float(s[i]) - v * dt, cfg.limits(), cfg.follower(), dt,
    )  # fmt: skip
    pursuit.turning = bool(turning)
    return float(v_cmd), float(w_cmd), pursuit.turning


def turn_command(state: np.ndarray, target_yaw: float, cfg: VehicleConfig) -> tuple[float, float]:
    """(0, w_cmd) turning in place towards ``target_yaw`` [rad], slowing so as to stop on it."""
    err = wrap(target_yaw - state[2])
    w = min(cfg.max_yaw_rate, math.sqrt(2.0 * cfg.max_yaw_accel * abs(err)))
    return 0.0, math.copysign(w, err)


@numba.njit(cache=True)
def follow_route(
    route, cap, stop_at_end, horizon, k, state, poses, vel, v_target, stopped, noise, dt, lim,
    fol, noise_at_rest, goal_tol,
):  # fmt: skip
    """Drive ``route`` (P, 2) from tick k with the per-tick cruise speeds ``v_target`` (N,),
    stop flags ``stopped`` (N,) and process noise ``noise`` (N, 2); fills ``poses`` (N, 3) and
    the executed ``vel`` (N, 2); ``state`` (5,) is updated in place. Returns (k, index of the
    route point nearest the robot).

    ``cap`` (P,) is the turn speed limit at each route point. Returns at the last tick, when a
    route that continues has <= ``horizon`` m left (so that the caller can append the next
    one), or when a route with ``stop_at_end`` is finished and the robot stands still at its
    end (within ``goal_tol``).
    """
    n_ticks = poses.shape[0]
    p = route.shape[0]
    s = np.zeros(p)
    for j in range(1, p):
        s[j] = s[j - 1] + math.hypot(route[j, 0] - route[j - 1, 0], route[j, 1] - route[j - 1, 1])
    x, y, yaw, v, w = state[0], state[1], state[2], state[3], state[4]
    idx = 0
    turning = False
    while k < n_ticks - 1:
        idx = _nearest(route, s, idx, x, y, fol[0] + 1.0)
        remaining = s[p - 1] - s[idx]
        if stop_at_end:
            if remaining < goal_tol and v < 0.05:
                break
        elif remaining <= horizon:
            break
        stop_rel = remaining - 0.5 * goal_tol if stop_at_end else np.inf
        v_cmd, w_cmd, turning = _command(
            route, s, cap, idx, x, y, yaw, v, v_target[k], turning, stop_rel, lim, fol, dt
        )
        if stopped[k] or (stop_at_end and remaining < goal_tol):
            v_cmd, w_cmd = 0.0, 0.0
        x, y, yaw, v, w, ve, we = _unicycle(
            x, y, yaw, v, w, v_cmd, w_cmd, lim, dt, noise[k, 0], noise[k, 1], noise_at_rest
        )
        vel[k, 0] = ve
        vel[k, 1] = we
        k += 1
        poses[k, 0] = x
        poses[k, 1] = y
        poses[k, 2] = yaw
    state[0], state[1], state[2], state[3], state[4] = x, y, yaw, v, w
    return k, idx
