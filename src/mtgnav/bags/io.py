"""Reading and writing ROS 1 bags and ROS 2 bags (sqlite3 or MCAP) with ``rosbags``; no ROS.

Formats: ``ros1`` (a ``.bag`` file), ``ros2-sqlite3`` and ``ros2-mcap`` (a folder with
``metadata.yaml``; a lone ``.db3`` or ``.mcap`` file also reads). ``BagReader`` checks that a
topic exists and carries an accepted message type before reading it (``BagError`` names the
bag, the topic, the type found and the types accepted, and lists the bag's topics), and
returns clouds as structured arrays, odometry as (v, w) series and poses as (x, y, yaw)
series, all stamped with their headers' stamps in integer nanoseconds. ``BagWriter`` writes a
bag under a temporary name beside the target and renames it into place when done.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mtgnav._io import unwritable
from mtgnav.bags.errors import BagError
from mtgnav.bags.messages import (
    CLOUD_TYPES,
    ODOMETRY_TYPES,
    POSE_TYPES,
    decode_pointcloud2,
    pose_of,
    stamp_ns_of,
    velocity_of,
)

BAG_FORMATS = ("ros1", "ros2-sqlite3", "ros2-mcap")
TF_TYPE = "tf2_msgs/msg/TFMessage"


def bag_format(path: str | os.PathLike) -> str:
    """The format of an existing bag (one of ``BAG_FORMATS``); BagError when it is none."""
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such bag file or folder")
    if p.is_file():
        by_suffix = {".bag": "ros1", ".db3": "ros2-sqlite3", ".mcap": "ros2-mcap"}
        if p.suffix in by_suffix:
            return by_suffix[p.suffix]
        raise BagError(
            f"{p}: not a bag (a ROS 1 bag ends in .bag; a ROS 2 bag is a folder with "
            "metadata.yaml, or a .db3 or .mcap file)"
        )
    meta = p / "metadata.yaml"
    if not meta.exists():
        raise BagError(f"{p}: a folder without metadata.yaml is not a ROS 2 bag")
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        storage = str(info["storage_identifier"])
    except (yaml.YAMLError, KeyError, TypeError) as e:
        raise BagError(f"{meta}: unreadable ROS 2 bag metadata ({e})") from e
    if storage not in ("sqlite3", "mcap"):
        raise BagError(f"{meta}: unsupported storage {storage!r} (sqlite3 or mcap)")
    return f"ros2-{storage}"


def typestore_for(fmt: str) -> Any:
    """The ``rosbags`` typestore used to write ``fmt``: ROS 1 Noetic or ROS 2 Humble types."""
    from rosbags.typesys import Stores, get_typestore

    if fmt not in BAG_FORMATS:
        raise BagError(f"unknown bag format {fmt!r}; choose one of {list(BAG_FORMATS)}")
    if fmt != "ros1":
        return get_typestore(Stores.ROS2_HUMBLE)
    from rosbags.typesys import get_types_from_msg

    ts = get_typestore(Stores.ROS1_NOETIC)
    if TF_TYPE not in ts.types:  # rosbags' Noetic store lacks tf2_msgs
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF_TYPE))
    return ts


@dataclass(frozen=True)
class Topic:
    """A topic of a bag: its message type (None when it carries several) and message count."""

    name: str
    msgtype: str | None
    count: int


@dataclass
class Cloud:
    """One point cloud: ``points`` a structured array (N,) with at least x, y, z (float)."""

    stamp_ns: int
    frame_id: str
    points: np.ndarray

    @property
    def stamp(self) -> float:
        return self.stamp_ns * 1e-9


@dataclass
class Series:
    """A stamped series read from one topic.

    Attributes:
        stamp_ns: (M,) int64 header stamps [ns], ascending.
        values: (M, D) float64: (v [m/s], w [rad/s]) for odometry, (x, y, yaw) for poses.
        frame_id: the messages' header frame (the pose frame; for odometry the odom frame).
        topic: where it came from.
    """

    stamp_ns: np.ndarray
    values: np.ndarray
    frame_id: str
    topic: str

    @property
    def stamps(self) -> np.ndarray:
        """(M,) float64 [s]."""
        return self.stamp_ns.astype(np.float64) * 1e-9

    def __len__(self) -> int:
        return len(self.stamp_ns)


def interpolate_poses(
    poses: Series, t_ns: np.ndarray, max_gap_ns: int
) -> tuple[np.ndarray, np.ndarray]:
    """Poses (N, 3) at stamps ``t_ns`` (N,) and a mask (N,) of those bracketed by poses at most
    ``max_gap_ns`` apart (or matched exactly); x, y linear, yaw along the shorter arc."""
    st, xyz = poses.stamp_ns, poses.values
    out = np.zeros((len(t_ns), 3))
    ok = np.zeros(len(t_ns), bool)
    if len(st) == 0:
        return out, ok
    hi = np.searchsorted(st, t_ns, side="left")
    for k, (t, h) in enumerate(zip(t_ns, hi, strict=True)):
        if h < len(st) and st[h] == t:
            out[k], ok[k] = xyz[h], True
            continue
        if h == 0 or h == len(st) or st[h] - st[h - 1] > max_gap_ns:
            continue
        a, b = xyz[h - 1], xyz[h]
        f = (t - st[h - 1]) / (st[h] - st[h - 1])
        dyaw = (b[2] - a[2] + np.pi) % (2 * np.pi) - np.pi
        yaw = (a[2] + f * dyaw + np.pi) % (2 * np.pi) - np.pi
        out[k] = (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), yaw)
        ok[k] = True
    return out, ok


class BagReader:
    """Read clouds, odometry and poses from a bag; use as a context manager::

    with BagReader("drive.bag") as bag:
        bag.require("/velodyne_points", CLOUD_TYPES, "cloud")
        for cloud in bag.clouds("/velodyne_points"):
            ...
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.format = bag_format(self.path)
        self._reader: Any = None

    def __enter__(self) -> BagReader:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore

        store = Stores.ROS1_NOETIC if self.format == "ros1" else Stores.ROS2_HUMBLE
        try:
            reader = AnyReader([self.path], default_typestore=get_typestore(store))
            reader.open()
        except (AnyReaderError, OSError, ValueError, KeyError) as e:
            raise BagError(f"{self.path}: cannot open {self.format} bag ({e})") from e
        self._reader = reader
        return self

    def __exit__(self, *exc: object) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    @property
    def reader(self) -> Any:
        if self._reader is None:
            raise BagError(f"{self.path}: BagReader is not open (use it in a with block)")
        return self._reader

    @property
    def topics(self) -> dict[str, Topic]:
        return {
            name: Topic(name, info.msgtype, int(info.msgcount))
            for name, info in sorted(self.reader.topics.items())
        }

    def describe(self) -> str:
        """One line per topic: name, type, count."""
        return "\n".join(f"{t.name}  {t.msgtype}  {t.count}" for t in self.topics.values())

    def require(self, topic: str, accepted: tuple[str, ...], role: str) -> str:
        """The message type of ``topic`` after checking it exists, has messages and carries one
        of the ``accepted`` types; ``role`` (e.g. "--cloud-topic") names it in the error."""
        topics = self.topics
        listing = ", ".join(f"{t.name} ({t.msgtype})" for t in topics.values()) or "none"
        if topic not in topics:
            raise BagError(
                f"{self.path}: {role} {topic!r} is not in the bag (expected a topic of "
                + " or ".join(accepted)
                + f"); its topics: {listing}"
            )
        t = topics[topic]
        if t.msgtype not in accepted:
            found = t.msgtype or "several types"
            raise BagError(
                f"{self.path}: {role} {topic!r} carries {found}, not "
                + " or ".join(accepted)
                + f"; its topics: {listing}"
            )
        if t.count == 0:
            raise BagError(f"{self.path}: {role} {topic!r} has no messages")
        return t.msgtype

    def messages(self, topic: str) -> Iterator[tuple[int, Any, str]]:
        """(bag time [ns], message, type) of one topic, in bag order."""
        for _, t, msg, msgtype in self.stream([topic]):
            yield t, msg, msgtype

    def cloud_of(self, msg: Any, topic: str) -> Cloud:
        """A deserialised PointCloud2 of ``topic`` as a ``Cloud`` (BagError names the topic)."""
        stamp = stamp_ns_of(msg.header.stamp)
        try:
            points = decode_pointcloud2(msg)
        except BagError as e:
            raise BagError(f"{self.path}: {topic!r} at {stamp * 1e-9:.6f} s: {e}") from e
        return Cloud(stamp, str(msg.header.frame_id), points)

    def clouds(self, topic: str, role: str = "cloud topic") -> Iterator[Cloud]:
        """Every cloud of ``topic`` in bag order."""
        self.require(topic, CLOUD_TYPES, role)
        for _, msg, _ in self.messages(topic):
            yield self.cloud_of(msg, topic)

    def odometry(self, topic: str, role: str = "odometry topic") -> Series:
        """(v, w) readings of an Odometry or TwistStamped topic, sorted by header stamp."""
        msgtype = self.require(topic, ODOMETRY_TYPES, role)
        stamps, values, frames = [], [], set()
        for _, msg, _ in self.messages(topic):
            stamps.append(stamp_ns_of(msg.header.stamp))
            values.append(velocity_of(msg, msgtype))
            frames.add(str(msg.header.frame_id))
        return _series(stamps, values, frames, topic, 2)

    def poses(
        self,
        topic: str,
        role: str = "pose topic",
        parent_frame: str | None = None,
        child_frame: str | None = None,
    ) -> Series:
        """(x, y, yaw) of a pose topic (``POSE_TYPES``) or of the ``parent_frame`` ->
        ``child_frame`` transforms on a tf topic, sorted by header stamp.

        When ``parent_frame`` is given, every pose must be in that frame (BagError otherwise).
        """
        msgtype = self.require(topic, (*POSE_TYPES, TF_TYPE), role)
        if msgtype == TF_TYPE and not (parent_frame and child_frame):
            raise BagError(
                f"{self.path}: {role} {topic!r} is a tf topic; name the map frame and the "
                "robot's base frame to pick its transforms"
            )
        stamps, values, frames = [], [], set()
        for _, msg, _ in self.messages(topic):
            if msgtype == TF_TYPE:
                for tf in msg.transforms:
                    if tf.header.frame_id == parent_frame and tf.child_frame_id == child_frame:
                        stamps.append(stamp_ns_of(tf.header.stamp))
                        values.append(pose_of(tf, "geometry_msgs/msg/TransformStamped"))
                        frames.add(parent_frame)
                continue
            stamps.append(stamp_ns_of(msg.header.stamp))
            values.append(pose_of(msg, msgtype))
            frames.add(str(msg.header.frame_id))
        if msgtype == TF_TYPE and not stamps:
            raise BagError(
                f"{self.path}: {role} {topic!r} has no transform {parent_frame!r} -> "
                f"{child_frame!r} (only direct transforms are read, not chains)"
            )
        if parent_frame is not None and frames - {parent_frame}:
            raise BagError(
                f"{self.path}: {role} {topic!r} has poses in frame(s) {sorted(frames)}, "
                f"not the map frame {parent_frame!r}"
            )
        return _series(stamps, values, frames, topic, 3)

    def stream(self, topics: list[str]) -> Iterator[tuple[str, int, Any, str]]:
        """(topic, bag time [ns], message, type) of several topics merged in bag-time order:
        the order a robot would have received them."""
        from rosbags.highlevel import AnyReaderError

        conns = [c for c in self.reader.connections if c.topic in topics]
        for conn, t, raw in self.reader.messages(connections=conns):
            try:
                msg = self.reader.deserialize(raw, conn.msgtype)
            except AnyReaderError as e:
                raise BagError(
                    f"{self.path}: {conn.topic!r} holds a message that does not decode as "
                    f"{conn.msgtype} ({e})"
                ) from e
            yield conn.topic, t, msg, conn.msgtype


def _series(stamps: list[int], values: list, frames: set[str], topic: str, d: int) -> Series:
    st = np.array(stamps, np.int64)
    order = np.argsort(st, kind="stable")
    vals = np.array(values, np.float64).reshape(-1, d)[order]
    return Series(st[order], vals, ",".join(sorted(frames)), topic)


class BagWriter:
    """Write a bag atomically: the bag is built under a temporary name beside ``path`` and
    renamed onto it only when the ``with`` block succeeds.

    ``fmt`` is one of ``BAG_FORMATS``; a ROS 1 bag's path must end in ``.bag``, a ROS 2 bag
    (a folder) must not. An existing ``path`` is replaced only with ``overwrite``.
    Messages are built with ``self.typestore`` (see ``mtgnav.bags.messages``)::

        with BagWriter("out.bag", "ros1") as w:
            w.write("/path", PATH_TYPE, path_msg(w.typestore, stamp_ns, "velodyne", xy), stamp_ns)
    """

    def __init__(self, path: str | os.PathLike, fmt: str, overwrite: bool = False) -> None:
        self.path = Path(path)
        if fmt not in BAG_FORMATS:
            raise BagError(f"unknown bag format {fmt!r}; choose one of {list(BAG_FORMATS)}")
        if (fmt == "ros1") != (self.path.suffix == ".bag"):
            raise BagError(
                f"{self.path}: a ROS 1 bag's name ends in .bag and a ROS 2 bag's (a folder) "
                f"does not; got format {fmt}"
            )
        if self.path.exists() and not overwrite:
            raise BagError(f"{self.path} exists; remove it or pass --overwrite (overwrite=True)")
        self.format = fmt
        self.overwrite = overwrite
        self.typestore = typestore_for(fmt)
        self._writer: Any = None
        self._tmpdir: Path | None = None
        self._conns: dict[str, tuple[Any, str]] = {}
        self.counts: dict[str, int] = {}

    def __enter__(self) -> BagWriter:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._tmpdir = Path(
                tempfile.mkdtemp(prefix=f".tmp-{self.path.name}.", dir=self.path.parent)
            )
        except OSError as e:
            raise unwritable(self.path, e) from e
        inner = self._tmpdir / self.path.name
        if self.format == "ros1":
            from rosbags.rosbag1 import Writer

            self._writer = Writer(inner)
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer

            plugin = StoragePlugin.MCAP if self.format == "ros2-mcap" else StoragePlugin.SQLITE3
            self._writer = Writer(inner, version=8, storage_plugin=plugin)
        self._writer.open()
        return self

    def write(self, topic: str, msgtype: str, msg: Any, stamp_ns: int) -> None:
        """Append ``msg`` (a ``msgtype`` of ``self.typestore``) to ``topic`` at bag time
        ``stamp_ns``; a topic keeps the type of its first message."""
        if self._writer is None:
            raise BagError(f"{self.path}: BagWriter is not open (use it in a with block)")
        if topic not in self._conns:
            conn = self._writer.add_connection(topic, msgtype, typestore=self.typestore)
            self._conns[topic] = (conn, msgtype)
            self.counts[topic] = 0
        conn, have = self._conns[topic]
        if have != msgtype:
            raise BagError(f"{self.path}: topic {topic!r} already carries {have}, not {msgtype}")
        ts = self.typestore
        data = (
            ts.serialize_ros1(msg, msgtype)
            if self.format == "ros1"
            else ts.serialize_cdr(msg, msgtype)
        )
        self._writer.write(conn, int(stamp_ns), data)
        self.counts[topic] += 1

    def __exit__(self, exc_type: object, *exc: object) -> None:
        assert self._tmpdir is not None
        try:
            if self._writer is not None:
                self._writer.close()
            self._writer = None
            if exc_type is None:
                inner = self._tmpdir / self.path.name
                if self.path.is_dir() and not self.path.is_symlink():
                    # a folder cannot be replaced in one rename: move the old one aside first
                    os.replace(self.path, self._tmpdir / ".old")
                os.replace(inner, self.path)  # a file (ROS 1 bag) is replaced atomically
        finally:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
