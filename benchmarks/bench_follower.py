"""Closed-loop follower accuracy: cross-track error and wall clearance on hand-made paths.

    .venv/bin/python benchmarks/bench_follower.py

Runs the follower the closed loop uses (``mtgnav.navigation.robot``: ``MotionConfig``'s
defaults, default process noise, 30 Hz, from rest) on a straight path started facing away
(90, 108 and 180 degrees: a turn in place first), an L-shaped path and an S-shaped one, and
down an L-shaped corridor whose walls lie 0.35 m from the path (a 0.3 m robot touches them
below 0.3 m). Only names that ``navigation.robot`` has always had are used, so a checkout
from before the shared vehicle runs it too (put it on PYTHONPATH to compare).
"""

from __future__ import annotations

import math

import numpy as np

from mtgnav.navigation.robot import MotionConfig, Pursuit, pursuit_command, step

DT = 1.0 / 30.0


def polyline(corners, spacing: float = 0.25) -> np.ndarray:
    """Points (P, 2) ``spacing`` m apart through ``corners``."""
    pts = np.asarray(corners, dtype=np.float64)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    q = np.linspace(0.0, s[-1], int(np.ceil(s[-1] / spacing)) + 1)
    return np.stack([np.interp(q, s, pts[:, 0]), np.interp(q, s, pts[:, 1])], axis=-1)


def distance(path: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Distance (N,) of points ``xy`` (N, 2) from the polyline ``path`` (P, 2)."""
    a, e = path[:-1], np.diff(path, axis=0)
    t = np.clip(((xy[:, None] - a[None]) * e[None]).sum(-1) / (e * e).sum(-1), 0.0, 1.0)
    return np.linalg.norm(xy[:, None] - (a[None] + t[..., None] * e[None]), axis=-1).min(axis=1)


def cross_track(path: np.ndarray, xy: np.ndarray) -> float:
    """Largest distance [m] from ``path`` extended by a metre at both ends."""
    head = path[0] - (path[1] - path[0]) / np.linalg.norm(path[1] - path[0])
    tail = path[-1] + (path[-1] - path[-2]) / np.linalg.norm(path[-1] - path[-2])
    return float(distance(np.vstack([head, path, tail]), xy).max())


def drive(path: np.ndarray, yaw: float, seed: int, seconds: float = 40.0) -> np.ndarray:
    cfg = MotionConfig()
    rng = np.random.default_rng(seed)
    pursuit, state = Pursuit.along(path), np.array([*path[0], yaw, 0.0, 0.0])
    states = [state]
    for _ in range(round(seconds / DT)):
        v, w, _ = pursuit_command(pursuit, state, cfg)
        noise = rng.standard_normal(2) * np.asarray(cfg.process_noise)
        state, _, _ = step(state, v, w, cfg, DT, noise)
        states.append(state)
    return np.array(states)


def main() -> None:
    straight = polyline([[0, 0], [10, 0]])
    ell = polyline([[0, 0], [4, 0], [4, 5]])
    x = np.linspace(0.0, 12.0, 241)
    ess = np.stack([x, np.sin(x / 1.5)], axis=-1)
    seeds = range(5)
    after_turn = [
        cross_track(straight, drive(straight, yaw, s)[:, :2])
        for yaw in (0.5 * math.pi, -0.6 * math.pi, math.pi)
        for s in seeds
    ]
    print(f"straight, after a turn in place: max cross-track {max(after_turn) * 100:.1f} cm")
    for name, path in (("L-shaped", ell), ("S-shaped", ess)):
        heading = math.atan2(path[1, 1] - path[0, 1], path[1, 0] - path[0, 0])
        runs = [drive(path, heading, s) for s in seeds]
        err = max(cross_track(path, r[:, :2]) for r in runs)
        end = np.hypot(*(runs[0][:, :2] - path[-1]).T) < 0.05
        took = np.argmax(end) * DT if end.any() else float("nan")
        length = float(np.hypot(*np.diff(path, axis=0).T).sum())
        print(
            f"{name} ({length:.1f} m): max cross-track {err * 100:.1f} cm, "
            f"at the end in {took:.1f} s"
        )
    h = 0.35
    walls = [
        np.array([[-1, h], [4 - h, h], [4 - h, 6]]),
        np.array([[-1, -h], [4 + h, -h], [4 + h, 6]]),
    ]
    clear = min(
        distance(w, drive(ell, yaw, s)[:, :2]).min()
        for w in walls
        for yaw in (0.0, 0.5 * math.pi, math.pi, -2.5)
        for s in seeds
    )
    print(f"L corridor, walls 0.35 m from the path: closest wall {clear:.3f} m (contact < 0.3)")


if __name__ == "__main__":
    main()
