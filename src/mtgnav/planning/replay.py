"""Replay a bag through a planner and write what it planned as a bag to view (``mtgnav bag plan``).

The clouds and odometry of the input bag (ROS 1, or ROS 2 in sqlite3 or MCAP storage) are fed
to ``Planner.add_scan`` / ``add_odometry`` in bag-time order, as the robot received them;
after every cloud (once the history holds what the model needs) the planner plans. The output
bag has, per plan, at the cloud's header stamp and in the cloud's frame:

- ``path_topic`` (``nav_msgs/Path``): the chosen path; empty when none is chosen (status other
  than "ok": no clear path, goal behind ...), so a viewer never shows a stale one;
- ``markers_topic`` (``visualization_msgs/MarkerArray``): all K paths as line strips (the
  chosen one wider, blocked ones faded);
- ``status_topic`` (``std_msgs/String``): the plan as JSON (``Plan.to_json``);
- and a copy of the input clouds on their own topic, so RViz or Foxglove shows the paths over
  the points from this one bag.

Paths are drawn at ground height in the lidar frame (z = -mount height): the lidar is taken to
sit above the robot's origin. The goal is fixed in the robot frame (default: straight ahead at
the task's horizon), as a bag carries no goal; or, with ``goal_map`` (``--goal-map X,Y``), it is
a point in the map frame and the robot's poses come from ``pose_topic`` (as ``data from-bag``
reads them, interpolated at each cloud's stamp): the clouds, odometry and poses then drive a
``Navigator`` (``planning.navigator``), which plans at its own cadence, and ``path_topic``
carries the path it chose to follow (its critics, memory and rules, not the bare planner's
choice); the status JSON adds the navigator's status and reason.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mtgnav.bags import (
    BAG_FORMATS,
    CLOUD_TYPES,
    MARKERS_TYPE,
    PATH_TYPE,
    BagError,
    BagReader,
    BagWriter,
    encode_pointcloud2,
    markers_msg,
    path_msg,
)
from mtgnav.bags.io import interpolate_poses
from mtgnav.bags.messages import stamp_ns_of, velocity_of
from mtgnav.bags.topics import Topics
from mtgnav.config import ConfigError
from mtgnav.planning.history import HistoryError
from mtgnav.planning.navigator import Navigator
from mtgnav.planning.planner import Planner
from mtgnav.sensors.pointcloud import PointCloudError
from mtgnav.world.grid import to_robot_frame

if TYPE_CHECKING:
    from mtgnav.planning.foxglove import BagLiveView

STRING_TYPE = "std_msgs/msg/String"
LIDAR_ODOMETRY_WARNING = (
    "odometry_estimated: the velocities come from the clouds (scan-to-scan registration, "
    "--odom-source lidar), not from an odometry topic"
)


@dataclass
class ReplayConfig(Topics):
    """Topics in (``Topics``; odom_topic None with odom_source "lidar") and out, the goal, and
    the output format."""

    path_topic: str = "/mtgnav/path"
    markers_topic: str = "/mtgnav/trajectories"
    status_topic: str = "/mtgnav/plan"
    copy_clouds: bool = True  # write the input clouds too (on cloud_topic)
    goal: tuple[float, float] | None = None  # robot frame [m]; None: (horizon, 0)
    goal_map: tuple[float, float] | None = None  # map frame [m]: drive a Navigator to it
    pose_topic: str | None = None  # the robot's map-frame poses (needed with goal_map)
    max_pose_gap: float = 0.5  # [s] bracketing poses at most this far apart
    format: str | None = None  # output bag format; None: the input's
    max_bad_share: float = 0.5  # more clouds that do not fit the sensor spec: an error
    odom_source: str = "topic"  # "topic": odom_topic's twists; "lidar": estimated from the
    # clouds (lidar odometry), flagged in every plan's warnings

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.odom_source not in ("topic", "lidar"):
            raise ConfigError(
                f"ReplayConfig.odom_source {self.odom_source!r} is not 'topic' or 'lidar'"
            )
        for name in ("cloud_topic", "odom_topic", "path_topic", "markers_topic", "status_topic"):
            if name == "odom_topic" and self.odom_source == "lidar":
                continue
            if not getattr(self, name):
                raise ConfigError(f"ReplayConfig.{name} must name a topic")
        outs = [self.path_topic, self.markers_topic, self.status_topic]
        if len(set(outs)) < 3 or set(outs) & {self.cloud_topic, self.odom_topic}:
            raise ConfigError(
                f"ReplayConfig.path_topic, markers_topic, status_topic: output topics {outs} "
                "must be distinct from each other and from the inputs"
            )
        if self.goal_map is not None and not self.pose_topic:
            raise ConfigError("ReplayConfig.goal_map needs a pose_topic (--pose-topic)")
        if self.goal_map is not None and self.goal is not None:
            raise ConfigError("give a goal in the robot frame or in the map frame, not both")
        if self.format is not None and self.format not in BAG_FORMATS:
            raise ConfigError(f"ReplayConfig.format {self.format!r} is not one of {BAG_FORMATS}")


@dataclass
class ReplaySummary:
    """What a replay did: counts of clouds, plans, statuses and skipped inputs."""

    bag: Path
    out: Path
    format: str
    clouds: int = 0
    plans: int = 0
    statuses: Counter = field(default_factory=Counter)
    waiting: int = 0  # clouds before the history was long enough (or while it was stale)
    no_pose: int = 0  # clouds without a map-frame pose (with goal_map)
    navigator: Counter = field(default_factory=Counter)  # navigator statuses (with goal_map)
    bad_clouds: int = 0
    skipped_odometry: int = 0  # readings out of order (not after the previous one)
    first_error: str | None = None
    frames: set[str] = field(default_factory=set)

    def line(self) -> str:
        st = ", ".join(f"{k} {v}" for k, v in sorted(self.statuses.items())) or "none"
        line = (
            f"{self.out} ({self.format}): {self.plans} plans from {self.clouds} clouds "
            f"(statuses: {st}; {self.waiting} while the history filled, {self.bad_clouds} bad "
            f"clouds)"
        )
        if self.navigator:
            said = ", ".join(f"{k} {v}" for k, v in sorted(self.navigator.items()))
            line += f"; navigator: {said}; {self.no_pose} clouds without a pose"
        return line


def default_out_format(in_format: str, out: Path) -> str:
    """The output format: the input's, unless ``out``'s name says otherwise (``.bag`` is
    ROS 1; a ROS 1 input written to a name without ``.bag`` becomes ROS 2 MCAP)."""
    if out.suffix == ".bag":
        return "ros1"
    return "ros2-mcap" if in_format == "ros1" else in_format


def replay_bag(
    bag_path: str | os.PathLike,
    out: str | os.PathLike,
    planner: Planner,
    cfg: ReplayConfig | None = None,
    overwrite: bool = False,
    live: BagLiveView | None = None,
) -> ReplaySummary:
    """Replay ``bag_path`` through ``planner`` and write the plans to the bag ``out``; ``live``
    also serves each cloud and plan to Foxglove as it comes."""
    cfg = cfg or ReplayConfig()
    bag_path, out = Path(bag_path), Path(out)
    src, dst = bag_path.resolve(), out.resolve()
    if src == dst or src.is_relative_to(dst) or dst.is_relative_to(src):
        raise BagError(  # --overwrite would replace the recording with the plans
            f"--out {out}: is (or holds, or lies inside) the input bag {bag_path}; "
            "write the plans to another path"
        )
    goal = cfg.goal if cfg.goal is not None else (planner.task.horizon, 0.0)
    z = -planner.sensor.mount_height
    nav = None if cfg.goal_map is None else Navigator(planner)
    with BagReader(bag_path) as bag:
        bag.require(cfg.cloud_topic, CLOUD_TYPES, "--cloud-topic")
        topics, estimated, odom_type = [cfg.cloud_topic], None, ""
        if cfg.odom_source == "lidar":
            estimated = bag.lidar_odometry(cfg.cloud_topic, planner.sensor.mount_height)
        else:
            odom_type = bag.require_odometry(cfg.odom_topic)
            topics.append(cfg.odom_topic)
        fed = 0  # estimated readings given to the planner so far
        if nav is not None:
            poses = bag.poses(cfg.pose_topic, "--pose-topic", cfg.map_frame, cfg.base_frame)
            gap_ns = round(cfg.max_pose_gap * 1e9)
        fmt = cfg.format or default_out_format(bag.format, out)
        summary = ReplaySummary(bag_path, out, fmt)
        with BagWriter(out, fmt, overwrite=overwrite) as w:
            ts = w.typestore
            for topic, bag_ns, msg, _ in bag.stream(topics):
                if topic == cfg.odom_topic:
                    v, om = velocity_of(msg, odom_type)
                    stamp = stamp_ns_of(msg.header.stamp) * 1e-9
                    try:
                        (nav or planner).add_odometry(v, om, stamp)
                    except HistoryError:
                        summary.skipped_odometry += 1
                    continue
                cloud = bag.cloud_of(msg, topic)
                while estimated is not None and fed < len(estimated.stamp_ns):
                    if estimated.stamp_ns[fed] > cloud.stamp_ns:
                        break
                    v, om = estimated.values[fed]
                    stamp = int(estimated.stamp_ns[fed]) * 1e-9
                    (nav or planner).add_odometry(float(v), float(om), stamp)
                    fed += 1
                summary.clouds += 1
                summary.frames.add(cloud.frame_id)
                if cfg.copy_clouds:
                    copy = encode_pointcloud2(ts, cloud.points, cloud.stamp_ns, cloud.frame_id)
                    w.write(cfg.cloud_topic, CLOUD_TYPES[0], copy, bag_ns)
                try:
                    (nav or planner).add_scan(cloud.points, cloud.stamp)
                except PointCloudError as e:
                    summary.bad_clouds += 1
                    summary.first_error = summary.first_error or f"at {cloud.stamp:.3f} s: {e}"
                    continue
                except HistoryError:
                    summary.bad_clouds += 1  # a cloud not after the previous one
                    continue
                if live is not None:
                    live.on_cloud(cloud.points, cloud.stamp_ns, cloud.frame_id)
                info: dict = {}
                if nav is None:
                    try:
                        plan = planner.plan(goal=goal)
                    except HistoryError:
                        summary.waiting += 1
                        continue
                    chosen = plan.chosen_path
                else:
                    pose, ok = interpolate_poses(poses, np.array([cloud.stamp_ns]), gap_ns)
                    if not ok[0]:
                        summary.no_pose += 1
                        continue
                    cmd = nav.step(pose[0], cloud.stamp, cfg.goal_map)
                    summary.navigator[cmd.status] += 1
                    if cmd.plan is None:
                        summary.waiting += cmd.status == "waiting"
                        continue
                    plan = cmd.plan
                    chosen = to_robot_frame(cmd.path, pose[0]) if len(cmd.path) else None
                    said = {"status": cmd.status, "reason": cmd.reason, "chosen": cmd.chosen}
                    info = {"navigator": said | {"pose": pose[0].tolist()}}
                summary.plans += 1
                summary.statuses[plan.status if nav is None else cmd.plan_status] += 1
                path = path_msg(
                    ts, cloud.stamp_ns, cloud.frame_id, chosen if chosen is not None else [], z
                )
                w.write(cfg.path_topic, PATH_TYPE, path, bag_ns)
                markers = markers_msg(
                    ts,
                    cloud.stamp_ns,
                    cloud.frame_id,
                    plan.trajectories,
                    z,
                    plan.chosen if nav is None else cmd.chosen,
                    plan.blocked if nav is None else cmd.vetoed,
                )
                w.write(cfg.markers_topic, MARKERS_TYPE, markers, bag_ns)
                if live is not None:
                    live.on_plan(
                        plan.trajectories,
                        plan.chosen if nav is None else cmd.chosen,
                        plan.blocked if nav is None else cmd.vetoed,
                        plan.status if nav is None else cmd.status,
                        cloud.stamp_ns,
                        cloud.frame_id,
                        z,
                    )
                record = plan.to_json() | info
                if estimated is not None:
                    record["warnings"] = [*record["warnings"], LIDAR_ODOMETRY_WARNING]
                text = json.dumps(record, allow_nan=False)
                w.write(cfg.status_topic, STRING_TYPE, ts.types[STRING_TYPE](data=text), bag_ns)
            if summary.clouds and summary.bad_clouds > cfg.max_bad_share * summary.clouds:
                raise BagError(
                    f"{bag_path}: {summary.bad_clouds} of {summary.clouds} clouds on "
                    f"{cfg.cloud_topic!r} do not fit the planner's sensor spec; first "
                    f"{summary.first_error}"
                )
            if summary.plans == 0:
                raise BagError(
                    f"{bag_path}: no plan: the history never filled ({summary.clouds} clouds on "
                    f"{cfg.cloud_topic!r}, the model needs {planner.sensor.n_scans} scans "
                    f"{planner.sensor.scan_period:.3f} s apart and "
                    f"{planner.sensor.n_velocities} odometry readings on {cfg.odom_topic!r})"
                )
    return summary
