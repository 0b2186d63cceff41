"""Record a simulated drive as a ROS bag: lidar clouds, odometry and the true pose.

The robot drives through a world as for a dataset (``simulation.drive``); each lidar frame is
raycast by our lidar simulator and written as a ``sensor_msgs/PointCloud2`` in the lidar's
frame (x, y, z, and optionally intensity and ring, as a Velodyne driver publishes them), the
odometry as ``nav_msgs/Odometry`` (or ``TwistStamped``), and the true map-frame pose as one of
``bags.POSE_TYPES`` (or as a ``map -> base_link`` transform on a tf topic). Topics, frames,
the first stamp, the rates (those of the ``SensorSpec`` given) and the bag format are
configurable, so tests and demos can make the bags a user has.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mtgnav.bags import (
    BAG_FORMATS,
    CLOUD_TYPES,
    POSE_TYPES,
    BagWriter,
    encode_pointcloud2,
    odometry_msg,
    points_to_structured,
    pose_msg,
)
from mtgnav.bags.io import TF_TYPE
from mtgnav.bags.messages import header_msg
from mtgnav.bags.topics import Topics
from mtgnav.config import ConfigError
from mtgnav.sensors.lidar import Lidar, LidarConfig
from mtgnav.simulation.drive import Drive, RobotConfig, drive
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world.grid import SemanticMap
from mtgnav.world.people import Crowd, PeopleConfig
from mtgnav.world.scene import SceneConfig, build_scene


@dataclass
class RecordConfig(Topics):
    """What the recorded bag looks like: its ``Topics`` (odom_topic None: a lidar-only
    recording; pose_topic None: no poses), frames, message types, first stamp."""

    format: str = "ros2-mcap"  # one of bags.BAG_FORMATS
    odom_type: str = "nav_msgs/msg/Odometry"  # or geometry_msgs/msg/TwistStamped
    pose_type: str = "geometry_msgs/msg/PoseStamped"  # one of bags.POSE_TYPES, or TF_TYPE
    lidar_frame: str = "velodyne"
    odom_frame: str = "odom"
    map_frame: str = "map"  # the poses' frame (written, so never None here)
    start_ns: int = 1_700_000_000_000_000_000  # header stamp of the drive's time 0
    intensity: bool = True  # clouds carry an intensity field
    ring: bool = True  # clouds carry a ring field
    cloud_latency: float = 0.05  # [s] bag (receive) time of a cloud after its header stamp
    people: PeopleConfig = field(default_factory=PeopleConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.map_frame:
            raise ConfigError("RecordConfig.map_frame must name the poses' frame")
        if self.format not in BAG_FORMATS:
            raise ConfigError(f"RecordConfig.format {self.format!r} is not one of {BAG_FORMATS}")
        if self.odom_type not in ("nav_msgs/msg/Odometry", "geometry_msgs/msg/TwistStamped"):
            raise ConfigError(f"RecordConfig.odom_type {self.odom_type!r} is not supported")
        if self.pose_type not in (*POSE_TYPES, TF_TYPE):
            raise ConfigError(
                f"RecordConfig.pose_type {self.pose_type!r} is not in {(*POSE_TYPES, TF_TYPE)}"
            )
        if self.start_ns < 0 or self.cloud_latency < 0:
            raise ConfigError("RecordConfig.start_ns and cloud_latency must be >= 0")


@dataclass
class Recording:
    """What was written: the drive (times from 0 [s]) and the header stamps [ns] per topic."""

    path: Path
    drive: Drive
    cloud_stamp_ns: np.ndarray
    odom_stamp_ns: np.ndarray
    pose_stamp_ns: np.ndarray
    counts: dict[str, int]

    def lidar_velocities(self, stamps_ns: np.ndarray) -> np.ndarray:
        """(R, 2) true forward speed [m/s] and turn rate [rad/s] between consecutive lidar
        poses (at the middle of each pair), read at the header stamps ``stamps_ns`` (R,): what a
        lidar odometry of this recording should estimate."""
        poses, t = self.drive.lidar_poses, self.drive.lidar_t
        d = np.diff(poses, axis=0)
        forward = np.cos(poses[:-1, 2]) * d[:, 0] + np.sin(poses[:-1, 2]) * d[:, 1]
        turn = (d[:, 2] + np.pi) % (2 * np.pi) - np.pi
        mid = (t[:-1] + t[1:]) / 2
        at = (np.asarray(stamps_ns) - self.cloud_stamp_ns[0]) * 1e-9 + t[0]
        v, w = forward / np.diff(t), turn / np.diff(t)
        return np.stack([np.interp(at, mid, v), np.interp(at, mid, w)], axis=1)


def _ns(start_ns: int, t: np.ndarray) -> np.ndarray:
    return start_ns + np.rint(np.asarray(t) * 1e9).astype(np.int64)


def record_bag(
    world: SemanticMap,
    out: str | Path,
    n_frames: int,
    seed: int,
    sensor: SensorSpec | None = None,
    task: TaskSpec | None = None,
    robot: RobotConfig | None = None,
    cfg: RecordConfig | None = None,
    overwrite: bool = False,
) -> Recording:
    """Drive through ``world`` for ``n_frames`` lidar frames and write them as a bag at ``out``.

    Lidar frames come every ``sensor.scan_period``, odometry (and poses) every
    ``sensor.velocity_period``. Deterministic for a seed. The pose is the robot's (base frame)
    in ``cfg.map_frame``; the lidar frame is the base frame raised by ``sensor.mount_height``.
    """
    sensor = sensor or SensorSpec()
    task = task or TaskSpec()
    robot = robot or RobotConfig()
    cfg = cfg or RecordConfig()
    rng = np.random.default_rng(seed)
    seeds = rng.integers(0, 2**31 - 1, size=4)
    crowd = Crowd.spawn(world, cfg.people, int(seeds[0]))
    scene = build_scene(world, cfg.scene, int(seeds[1]))
    dr = drive(world, robot, sensor, task, n_frames, int(seeds[2]))
    lidar = Lidar(sensor, cfg.lidar)
    lidar_rng = np.random.default_rng(int(seeds[3]))

    cloud_ns = _ns(cfg.start_ns, dr.lidar_t)
    odom_ns = _ns(cfg.start_ns, dr.odom_t)
    odom_pose = dr.poses[np.clip(np.searchsorted(dr.t, dr.odom_t - 1e-9), 0, len(dr.t) - 1)]
    latency = int(round(cfg.cloud_latency * 1e9))
    # every message with its bag time, written in bag-time order as a recorder would
    events: list[tuple[int, int, str, int]] = [
        (int(t) + latency, 1, "cloud", i) for i, t in enumerate(cloud_ns)
    ]
    if cfg.odom_topic is not None:
        events += [(int(t), 0, "odom", i) for i, t in enumerate(odom_ns)]
    if cfg.pose_topic is not None:
        events += [(int(t), 0, "pose", i) for i, t in enumerate(odom_ns)]
    events.sort()
    with BagWriter(out, cfg.format, overwrite=overwrite) as w:
        ts = w.typestore
        for bag_ns, _, kind, i in events:
            if kind == "cloud":
                t = float(dr.lidar_t[i])
                scan = lidar.scan(scene, dr.lidar_poses[i], crowd.cylinders(t), lidar_rng, stamp=t)
                points = scan.points()
                cols = [0, 1, 2] + ([3] if cfg.intensity else []) + ([4] if cfg.ring else [])
                cloud = points_to_structured(points[:, cols], cfg.intensity, cfg.ring)
                msg = encode_pointcloud2(ts, cloud, int(cloud_ns[i]), cfg.lidar_frame)
                w.write(cfg.cloud_topic, CLOUD_TYPES[0], msg, bag_ns)
            elif kind == "odom":
                v, om = (float(x) for x in dr.odom[i])
                if cfg.odom_type == "nav_msgs/msg/Odometry":
                    msg = odometry_msg(ts, int(odom_ns[i]), cfg.odom_frame, cfg.base_frame, v, om)
                else:
                    vec = ts.types["geometry_msgs/msg/Vector3"]
                    msg = ts.types["geometry_msgs/msg/TwistStamped"](
                        header=header_msg(ts, int(odom_ns[i]), cfg.base_frame),
                        twist=ts.types["geometry_msgs/msg/Twist"](
                            linear=vec(x=v, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=om)
                        ),
                    )
                w.write(cfg.odom_topic, cfg.odom_type, msg, bag_ns)
            else:
                pose = tuple(float(x) for x in odom_pose[i])
                tf = cfg.pose_type == TF_TYPE
                kind = "geometry_msgs/msg/TransformStamped" if tf else cfg.pose_type
                msg = pose_msg(ts, kind, int(odom_ns[i]), cfg.map_frame, pose, cfg.base_frame)
                if tf:  # a map -> base transform among others, as a localiser publishes it
                    other = pose_msg(ts, kind, int(odom_ns[i]), "odom", (0.0, 0.0, 0.0), "x")
                    msg = ts.types[TF_TYPE](transforms=[other, msg])
                w.write(cfg.pose_topic, cfg.pose_type, msg, bag_ns)
        counts = dict(w.counts)
    return Recording(
        Path(out),
        dr,
        cloud_ns,
        odom_ns if cfg.odom_topic is not None else np.zeros(0, np.int64),
        odom_ns.copy() if cfg.pose_topic is not None else np.zeros(0, np.int64),
        counts,
    )
