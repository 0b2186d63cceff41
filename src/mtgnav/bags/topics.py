"""``Topics``: the input topics and frames of a bag, one set of defaults for every config that
reads or writes one (``data.from_bag.FromBagConfig``, ``planning.replay.ReplayConfig``,
``simulation.record.RecordConfig`` extend it)."""

from __future__ import annotations

from dataclasses import dataclass, fields

from mtgnav.config import ConfigError


@dataclass
class Topics:
    """Topic names and frame ids of a robot's bag (the defaults: a Velodyne robot's)."""

    cloud_topic: str = "/velodyne_points"  # sensor_msgs/PointCloud2
    odom_topic: str | None = "/odom"  # nav_msgs/Odometry or TwistStamped; None: none
    pose_topic: str | None = "/robot_pose"  # map-frame poses (POSE_TYPES or tf); None: none
    map_frame: str | None = "map"  # poses must be in this frame; None: not checked
    base_frame: str = "base_link"  # the robot's frame (child frame picked on a tf pose topic)

    def __post_init__(self) -> None:
        if not isinstance(self.base_frame, str) or not self.base_frame:
            raise ConfigError(f"{type(self).__name__}.base_frame must name a frame")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The field names ``Topics`` gives every config that extends it."""
        return tuple(f.name for f in fields(Topics))
