"""A run in Foxglove: an MCAP recording to scrub through, or a live WebSocket view as it happens.

Messages are the ``foxglove-sdk``'s typed Foxglove schemas (protobuf encoding), logged on
channels of a ``foxglove.Context`` of their own; its sinks are an MCAP file (``write_mcap``,
after the run) or a WebSocket server (``LiveView``, during it). Channels:

- ``/map`` ``foxglove.Grid`` (once, frame ``map``): the true semantic map, decimated to
  ``map_resolution``, fields ``class`` (uint8 index, ``world.classes.Cls``) and ``red``,
  ``green``, ``blue``, ``alpha`` (the figures' class colours);
- ``/tf`` ``foxglove.FrameTransform``: ``map`` -> ``base_link`` (the true pose) at every
  recorded pose, ``base_link`` -> ``lidar`` (the mount height) once;
- ``/pose`` ``foxglove.PoseInFrame`` (``map``) and ``/route`` ``foxglove.PosesInFrame`` (the
  route driven so far, every ``pose_stride``-th pose, at every plan);
- ``/lidar`` ``foxglove.PointCloud`` (frame ``lidar``): each scan's returns, x, y, z, intensity
  as float32 (every n-th return, at most ``max_points``);
- ``/paths`` ``foxglove.SceneUpdate`` (``map``): the K paths of each plan (blocked ones red),
  the chosen one thick, and the goal;
- ``/people`` ``foxglove.SceneUpdate`` (``map``): the pedestrians near the robot as cylinders;
- ``/plan`` ``foxglove.Log``: each plan's status, as text.

Log times are the simulation's, from ``start_ns``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass

import foxglove
import numpy as np
from foxglove import messages as fm

from mtgnav._io import atomic_path
from mtgnav.config import ConfigError
from mtgnav.navigation.loop import NavRun, PlanRecord, ScanRecord
from mtgnav.navigation.world import NavWorld
from mtgnav.planning.foxglove import (
    DEFAULT_PORT,
    UINT8,
    FoxgloveLog,
    Message,
    entity,
    path_lines,
    point_cloud,
    pose_msg,
    stamp,
    status_log,
    transform,
)
from mtgnav.world.classes import CLASS_COLORS
from mtgnav.world.grid import to_map_frame


@dataclass
class McapConfig:
    """What goes into the recording: map cell size [m], at most ``max_points`` returns per cloud
    (every n-th), every n-th pose of the simulation's ticks, one route pose per
    ``route_period`` [s], the time of the run's start [ns]."""

    map_resolution: float = 0.5
    max_points: int = 4000
    pose_stride: int = 3
    route_period: float = 1.0
    start_ns: int = 1_700_000_000_000_000_000

    def __post_init__(self) -> None:
        if not (self.map_resolution > 0 and self.max_points >= 1 and self.pose_stride >= 1):
            raise ConfigError(
                "McapConfig: need map_resolution > 0, max_points and pose_stride >= 1"
            )
        if not self.route_period > 0:
            raise ConfigError(f"McapConfig.route_period must be > 0, got {self.route_period}")
        if self.start_ns < 0:
            raise ConfigError(f"McapConfig.start_ns must be >= 0, got {self.start_ns}")


TOPICS = {
    "/map": "foxglove.Grid",
    "/tf": "foxglove.FrameTransform",
    "/pose": "foxglove.PoseInFrame",
    "/route": "foxglove.PosesInFrame",
    "/lidar": "foxglove.PointCloud",
    "/paths": "foxglove.SceneUpdate",
    "/people": "foxglove.SceneUpdate",
    "/plan": "foxglove.Log",
}


def map_grid(world: NavWorld, resolution: float, ns: int) -> fm.Grid:
    """``foxglove.Grid`` of the map decimated to about ``resolution`` [m] (nearest cell)."""
    m = world.map
    step = max(1, round(resolution / m.resolution))
    classes = m.classes[::step, ::step]
    rgba = np.concatenate(
        [CLASS_COLORS[classes], np.full(classes.shape + (1,), 255, np.uint8)], axis=-1
    )
    cells = np.concatenate([classes[..., None], rgba], axis=-1).astype(np.uint8)  # (H, W, 5)
    names = ["class", "red", "green", "blue", "alpha"]
    return fm.Grid(
        timestamp=stamp(ns),
        frame_id="map",
        pose=pose_msg(float(m.origin[0]), float(m.origin[1]), 0.0),
        column_count=int(cells.shape[1]),
        cell_size=fm.Vector2(x=step * m.resolution, y=step * m.resolution),
        row_stride=int(cells.shape[1] * 5),
        cell_stride=5,
        fields=[fm.PackedElementField(name=n, offset=i, type=UINT8) for i, n in enumerate(names)],
        data=cells.tobytes(),
    )


class RunMessages:
    """The Foxglove messages of a run's events, as ``(log time [ns], topic, message)``; the
    MCAP writer and the live view share them."""

    def __init__(self, world: NavWorld, goal: tuple[float, float], cfg: McapConfig) -> None:
        self.world, self.cfg = world, cfg
        self.goal_sphere = fm.SpherePrimitive(
            pose=pose_msg(float(goal[0]), float(goal[1]), 0.0, 0.5),
            size=fm.Vector3(x=1.0, y=1.0, z=1.0),
            color=fm.Color(r=1.0, g=0.8, b=0.0, a=1.0),
        )

    def ns(self, t: float) -> int:
        return self.cfg.start_ns + round(t * 1e9)

    def start(self) -> list[Message]:
        """The map and the lidar's mount, at the run's start."""
        t0, mount = self.cfg.start_ns, self.world.settings.sensor.mount_height
        return [
            (t0, "/map", map_grid(self.world, self.cfg.map_resolution, t0)),
            (t0, "/tf", transform("base_link", "lidar", 0, 0, mount, 0.0, t0)),
        ]

    def pose(self, t: float, pose: np.ndarray) -> list[Message]:
        """The true pose (3,) at ``t`` [s] as a transform and a pose."""
        ns, (x, y, yaw) = self.ns(t), (float(v) for v in pose)
        pose_in_frame = fm.PoseInFrame(
            timestamp=stamp(ns), frame_id="map", pose=pose_msg(x, y, yaw)
        )
        return [
            (ns, "/tf", transform("map", "base_link", x, y, 0, yaw, ns)),
            (ns, "/pose", pose_in_frame),
        ]

    def scan(self, s: ScanRecord) -> list[Message]:
        """A scan's returns (every n-th, at most ``max_points``) and the people near it."""
        ns = self.ns(s.t)
        stride = max(1, -(-len(s.points) // self.cfg.max_points))
        cylinders = [
            fm.CylinderPrimitive(
                pose=pose_msg(float(px), float(py), 0.0, 0.85),
                size=fm.Vector3(x=2 * float(r), y=2 * float(r), z=1.7),
                bottom_scale=1.0,
                top_scale=1.0,
                color=fm.Color(r=0.6, g=0.2, b=0.8, a=0.8),
            )
            for px, py, r in s.people
        ]
        people = fm.SceneUpdate(entities=[entity("people", ns, cylinders=cylinders)])
        return [(ns, "/lidar", point_cloud(s.points[::stride], ns)), (ns, "/people", people)]

    def plan(self, p: PlanRecord, route: np.ndarray) -> list[Message]:
        """A plan's paths in the map frame (the chosen one thick and last), the goal, the route
        driven so far (poses (N, 3)) and the plan's status line."""
        ns = self.ns(p.t)
        lines = path_lines(p.trajectories, p.chosen, p.blocked, lambda q: to_map_frame(q, p.pose))
        entities = [
            entity("paths", ns, lines=lines),
            entity("goal", ns, spheres=[self.goal_sphere]),
        ]
        poses = [pose_msg(float(x), float(y), float(yaw)) for x, y, yaw in route]
        text = f"t={p.t:.1f}s {p.status}" + (" (committed)" if p.committed else "")
        text += f" chosen={p.chosen} latency={p.latency_ms:.1f}ms"
        return [
            (ns, "/paths", fm.SceneUpdate(entities=entities)),
            (ns, "/route", fm.PosesInFrame(timestamp=stamp(ns), frame_id="map", poses=poses)),
            (ns, "/plan", status_log(text, ns)),
        ]


def run_messages(
    run: NavRun, world: NavWorld, goal: tuple[float, float], cfg: McapConfig
) -> Iterator[Message]:
    """Every message of a recorded run, in time order (a stable sort of the events)."""
    build = RunMessages(world, goal, cfg)
    messages = build.start()
    for t, p in zip(run.times[:: cfg.pose_stride], run.poses[:: cfg.pose_stride], strict=True):
        messages += build.pose(float(t), p)
    for s in run.scans:
        messages += build.scan(s)
    for p in run.plans:
        upto = run.poses[: int(np.searchsorted(run.times, p.t, side="right"))]
        messages += build.plan(p, upto[:: cfg.pose_stride])
    messages.sort(key=lambda m: m[0])
    yield from messages


def write_mcap(
    run: NavRun,
    world: NavWorld,
    goal: tuple[float, float],
    path: str | os.PathLike,
    cfg: McapConfig | None = None,
) -> dict[str, int]:
    """Write the recording of ``run`` (recorded) to ``path`` atomically; returns the message
    count per topic."""
    cfg = cfg or McapConfig()
    if not run.scans:
        raise ValueError("write_mcap needs a recorded run (navigate(..., record=True))")
    out = FoxgloveLog(TOPICS)
    with atomic_path(path) as tmp:
        writer = foxglove.open_mcap(tmp, allow_overwrite=True, context=out.context)
        try:
            out.log(list(run_messages(run, world, goal, cfg)))
        finally:
            writer.close()
    return out.counts


class LiveView:
    """A run served live to Foxglove (``ws://host:port``) while ``navigate`` drives it: pass it
    as ``navigate(..., listener=view)``; ``close()`` stops the server.

    The same messages as ``write_mcap``, logged as the events happen (log times are the
    simulation's, so a seek bar shows simulated time).
    """

    def __init__(
        self,
        world: NavWorld,
        goal: tuple[float, float],
        port: int = DEFAULT_PORT,
        host: str = "127.0.0.1",
        cfg: McapConfig | None = None,
    ) -> None:
        self.cfg = cfg or McapConfig()
        self.build = RunMessages(world, goal, self.cfg)
        self.out = FoxgloveLog(TOPICS)
        self.server = self.out.serve(port, host)
        self.poses: list[np.ndarray] = []
        self.out.log(self.build.start())

    @property
    def port(self) -> int:
        """The port the server listens on (the one asked for, or the system's pick for 0)."""
        return self.server.port

    def on_pose(self, t: float, pose: np.ndarray) -> None:
        if len(self.poses) % self.cfg.pose_stride == 0:
            self.out.log(self.build.pose(t, pose))
        self.poses.append(np.asarray(pose, dtype=np.float64).copy())

    def on_scan(self, scan: ScanRecord) -> None:
        self.out.log(self.build.scan(scan))

    def on_plan(self, plan: PlanRecord) -> None:
        self.out.log(self.build.plan(plan, np.asarray(self.poses)[:: self.cfg.pose_stride]))

    def close(self) -> None:
        self.server.stop()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
