"""Foxglove messages and sinks shared by the closed-loop recordings (``navigation.foxglove``)
and ``mtgnav bag plan --live``: the ``foxglove-sdk``'s typed schemas on channels of a
``foxglove.Context`` of their own, and a live WebSocket server on it.

``BagLiveView`` serves a bag replay as it plans, in the frame of the bag's clouds:

- ``/lidar`` ``foxglove.PointCloud``: each cloud the planner took, x, y, z, intensity as float32
  (every n-th point, at most ``max_points``; intensity 0 where the cloud has none);
- ``/paths`` ``foxglove.SceneUpdate``: the K paths of each plan at ground height (blocked ones
  red), the chosen one thick;
- ``/plan`` ``foxglove.Log``: each plan's status, as text.

Log times are the clouds' stamps.
"""

from __future__ import annotations

import math

import foxglove
import numpy as np
from foxglove import channels as fc
from foxglove import messages as fm

from mtgnav.errors import MtgnavError
from mtgnav.sensors.pointcloud import as_points

FLOAT32, UINT8 = fm.PackedElementFieldNumericType.Float32, fm.PackedElementFieldNumericType.Uint8
CHANNELS = {
    "foxglove.Grid": fc.GridChannel,
    "foxglove.FrameTransform": fc.FrameTransformChannel,
    "foxglove.PoseInFrame": fc.PoseInFrameChannel,
    "foxglove.PosesInFrame": fc.PosesInFrameChannel,
    "foxglove.PointCloud": fc.PointCloudChannel,
    "foxglove.SceneUpdate": fc.SceneUpdateChannel,
    "foxglove.Log": fc.LogChannel,
}
BAG_TOPICS = {"/lidar": "foxglove.PointCloud", "/paths": "foxglove.SceneUpdate",
              "/plan": "foxglove.Log"}  # fmt: skip
DEFAULT_PORT = 8765  # Foxglove's default WebSocket port
Message = tuple[int, str, object]  # (log time [ns], topic, typed Foxglove message)
RED = fm.Color(r=0.85, g=0.3, b=0.3, a=0.8)
BLUE = fm.Color(r=0.2, g=0.5, b=0.9, a=0.8)
MAGENTA = fm.Color(r=1.0, g=0.0, b=1.0, a=1.0)


class LiveServerError(MtgnavError, OSError):
    """The live view's WebSocket server cannot start (a port taken or out of range)."""


def stamp(ns: int) -> fm.Timestamp:
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def quaternion(yaw: float) -> fm.Quaternion:
    """Rotation by ``yaw`` [rad] about z."""
    return fm.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def pose_msg(x: float, y: float, yaw: float, z: float = 0.0) -> fm.Pose:
    """A pose at (x, y, z) [m] turned by ``yaw`` [rad] about z."""
    return fm.Pose(position=fm.Vector3(x=x, y=y, z=z), orientation=quaternion(yaw))


def line(points: np.ndarray, color: fm.Color, thickness: float, z: float = 0.05):
    """A ``foxglove.LinePrimitive`` strip through ``points`` (N, 2) [m] at height ``z``."""
    return fm.LinePrimitive(
        type=fm.LinePrimitiveLineType.LineStrip,
        pose=pose_msg(0.0, 0.0, 0.0),
        thickness=thickness,
        scale_invariant=False,
        points=[fm.Point3(x=float(x), y=float(y), z=z) for x, y in points],
        color=color,
    )


def entity(eid: str, ns: int, frame: str = "map", **primitives: list) -> fm.SceneEntity:
    return fm.SceneEntity(
        timestamp=stamp(ns),
        frame_id=frame,
        id=eid,
        lifetime=fm.Duration(sec=0, nsec=0),
        frame_locked=False,
        **primitives,
    )


def path_lines(
    trajectories: np.ndarray, chosen: int | None, blocked: np.ndarray, to_frame, z: float = 0.05
) -> list[fm.LinePrimitive]:
    """The K paths (K, T, 2) robot frame, each from the robot, through ``to_frame`` (points
    (N, 2) -> (N, 2)): blocked ones red, the others blue, the chosen one thick and last."""
    lines = []
    for j, traj in enumerate(trajectories):
        if j != chosen:
            q = to_frame(np.vstack([np.zeros((1, 2)), traj]))
            lines.append(line(q, RED if blocked[j] else BLUE, 0.08, z))
    if chosen is not None:
        q = to_frame(np.vstack([np.zeros((1, 2)), trajectories[chosen]]))
        lines.append(line(q, MAGENTA, 0.2, z))
    return lines


def status_log(text: str, ns: int) -> fm.Log:
    return fm.Log(timestamp=stamp(ns), level=fm.LogLevel.Info, message=text, name="planner")


def point_cloud(points: np.ndarray, ns: int, frame: str = "lidar") -> fm.PointCloud:
    """``foxglove.PointCloud`` of (N, 4) float32 x, y, z, intensity in ``frame``."""
    data = np.ascontiguousarray(points, dtype="<f4")
    names = ["x", "y", "z", "intensity"]
    return fm.PointCloud(
        timestamp=stamp(ns),
        frame_id=frame,
        pose=pose_msg(0.0, 0.0, 0.0),
        point_stride=16,
        fields=[
            fm.PackedElementField(name=n, offset=4 * i, type=FLOAT32) for i, n in enumerate(names)
        ],
        data=data.tobytes(),
    )


def transform(
    parent: str, child: str, x: float, y: float, z: float, yaw: float, ns: int
) -> fm.FrameTransform:
    return fm.FrameTransform(
        timestamp=stamp(ns),
        parent_frame_id=parent,
        child_frame_id=child,
        translation=fm.Vector3(x=x, y=y, z=z),
        rotation=quaternion(yaw),
    )


class FoxgloveLog:
    """Typed channels ``topics`` (topic -> schema name) on a ``foxglove.Context`` of their own
    (sinks attach to it), with the count of messages logged per topic."""

    def __init__(self, topics: dict[str, str]) -> None:
        self.context = foxglove.Context()
        self.channels = {
            topic: CHANNELS[schema](topic, context=self.context) for topic, schema in topics.items()
        }
        self.counts = dict.fromkeys(topics, 0)

    def log(self, messages: list[Message]) -> None:
        for ns, topic, msg in messages:
            self.channels[topic].log(msg, log_time=ns)
            self.counts[topic] += 1

    def serve(self, port: int, host: str = "127.0.0.1") -> foxglove.WebSocketServer:
        """Start a Foxglove WebSocket server on ``host:port`` (0: any free port) for these
        channels; LiveServerError names a port out of range or taken."""
        if not 0 <= port <= 65535:
            raise LiveServerError(f"--live {port}: a port is 0 (any free one) to 65535")
        try:
            return foxglove.start_server(name="mtgnav", host=host, port=port, context=self.context)
        except RuntimeError as e:  # FoxgloveError: the port is taken or may not be bound
            raise LiveServerError(f"--live {port}: cannot serve on {host}:{port} ({e})") from e


class BagLiveView:
    """A bag replay (``replay_bag(..., live=view)``) served live to Foxglove while it plans;
    ``close()`` stops the server."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1", max_points: int = 4000):
        self.out = FoxgloveLog(BAG_TOPICS)
        self.server = self.out.serve(port, host)
        self.max_points = max_points

    @property
    def port(self) -> int:
        return self.server.port

    def on_cloud(self, points, ns: int, frame: str) -> None:
        """A cloud (as ``sensors.pointcloud.as_points`` takes it: a structured array or an
        N x 3/4/5 array, x, y, z [m]) in ``frame`` at ``ns``."""
        cloud = as_points(points)
        xyzi = np.zeros((len(cloud.xyz), 4), np.float32)
        xyzi[:, :3] = cloud.xyz
        if cloud.intensity is not None:
            xyzi[:, 3] = cloud.intensity
        stride = max(1, -(-len(xyzi) // self.max_points))
        self.out.log([(ns, "/lidar", point_cloud(xyzi[::stride], ns, frame))])

    def on_plan(
        self, trajectories: np.ndarray, chosen: int | None, blocked: np.ndarray, status: str,
        ns: int, frame: str, z: float,
    ) -> None:  # fmt: skip
        """A plan's paths (K, T, 2) in ``frame`` at height ``z`` [m] (the ground) and status."""
        lines = path_lines(trajectories, chosen, blocked, lambda q: q, z)
        update = fm.SceneUpdate(entities=[entity("paths", ns, frame, lines=lines)])
        text = f"t={ns * 1e-9:.3f}s {status} chosen={chosen}"
        self.out.log([(ns, "/paths", update), (ns, "/plan", status_log(text, ns))])

    def close(self) -> None:
        self.server.stop()

    def __enter__(self) -> BagLiveView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
